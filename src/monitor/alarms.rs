//! Alarm rules of the monitoring history (the table in `docs/monitor.md`):
//!
//! 0. **Operating points.** Baselines and limits belong to an operating point of an axle (or of
//!    the whole line): a pinion speed within ±[`OperatingPointOptions::speed_tolerance`] (10 %)
//!    of the point's, the same regime (drive, coast, float, a mixed cycle whose drive, coast and
//!    float fractions are each within ±0.1 of the point's, or no torque known), and a mean input
//!    torque within ±10 % of the point's (at least ±5 N·m). A point's values are those of the
//!    recording that opened it; a recording that matches no point opens one, and its first
//!    `baseline_n` good recordings are that point's baseline: nothing is held against limits or
//!    order lines at a point before its baseline is full.
//! 1. **Limit**: each monitored indicator of a channel gets an upper limit from its point's
//!    baseline: median + k_n · s, on the indicator's logarithm (every one but the SPL, which is
//!    already in dB), with s = the larger of the channel's own scaled MAD and the MAD pooled
//!    over the channels of that indicator (the baseline's spread, shared by the sensors of one
//!    axle, is estimated from all of them), both times the finite-sample bias factor of the MAD
//!    ([`mad_bias_factor`]), and s ≥ `mad_floor_fraction` (2 %); k_n = k · √(1 + π/(2n)) adds
//!    the uncertainty of a median of n recordings. k = 3.5 is Iglewicz & Hoaglin's (1993)
//!    outlier threshold for the modified z-score. A limit alarm is raised when a recording
//!    crosses a limit from below, once: it re-arms only when a recording is back at or under the
//!    baseline median (a value hovering at its limit alarms once, not at every other
//!    recording). Every crossing of one indicator family ([`indicator_family`]) in one
//!    recording is one alarm listing its channels.
//! 2. **Class worsened**: a diagnosis whose wear class is worse than every earlier class of the
//!    axle (light < moderate < severe).
//! 3. **New order line**: a prominent line in an order spectrum (≥ `prominence`, 20 dB, over the
//!    median of its one-order neighbourhood, and ≥ 10 % of the channel's strongest line) at an
//!    order where no baseline recording of its point had even a `store_prominence` (14 dB) line
//!    on that channel, once per axle and order. A line of the named families
//!    ([`line_family`]: mesh harmonics, shaft orders, mesh sidebands, half mesh orders) alarms at
//!    once; any other line only once it has stood in [`PERSISTENT_LINE_RECORDINGS`] consecutive
//!    recordings of the axle. All the new lines of one recording are one alarm.

use rusqlite::{OptionalExtension, Transaction, params};

use crate::dsp::order::OrderName;
use crate::features::{FeatureId, GearMetric, Kinematics, OperatingPointFeatures, TorqueFeatures};
use crate::ingest::ChannelKind;
use crate::monitor::FileOutcome;

/// Consecutive recordings of an axle in which a line outside the named families must stand
/// before it alarms. One recording's stray line (a bench resonance excited once, a noise peak,
/// an electrical line at one speed) is not news; a line that stays over three recordings —
/// hours of running on an endurance bench — is, whatever its source. Three is the smallest run
/// that a single outlier recording and its neighbour cannot make by chance.
pub const PERSISTENT_LINE_RECORDINGS: usize = 3;

/// Harmonics of each shaft (1×, 2×, 3×) in the shaft-order family: unbalance, misalignment and
/// a bent or eccentric shaft show in the first three.
pub const SHAFT_HARMONICS: u32 = 3;

/// Sidebands on each side of a mesh harmonic (±1, ±2, ±3 shaft orders), of either shaft: the
/// modulation of the mesh by a worn, eccentric or cracked wheel.
pub const MESH_SIDEBANDS: u32 = 3;

/// Which recordings a limit is learned from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LimitScope {
    /// Each axle's own first recordings at each operating point (an endurance bench).
    Axle,
    /// The first recordings of the whole line at each operating point, applied to every axle (a
    /// production test line).
    Line,
}

impl LimitScope {
    /// `axle` or `line`, as stored.
    pub fn as_str(self) -> &'static str {
        match self {
            LimitScope::Axle => "axle",
            LimitScope::Line => "line",
        }
    }
}

/// Order-line detection.
///
/// | field | default | purpose |
/// |---|---|---|
/// | `prominence` | 10 (20 dB) | a new line stands this many times above the median of its ±0.5-order neighbourhood |
/// | `store_prominence` | 5.01 (14 dB) | lines this prominent are stored; one in a baseline recording makes its order known on that channel (6 dB of hysteresis, half the amplitude: a line that flickers around 20 dB is not new) |
/// | `tolerance_orders` | 0.05 | a line within this many orders (or 1.5 bins, if wider) of another is the same line |
/// | `min_order` | 0.5 | lines below this order are ignored (DC leakage) |
/// | `max_lines` | 500 | at most this many lines per channel are stored, strongest first (a real gearbox's order spectrum holds a few hundred 14 dB lines up to order 190) |
/// | `relative_amplitude` | 0.1 | a new line must reach this fraction of the channel's strongest line (weak sidebands are not news) |
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrderLineOptions {
    /// Peak over neighbourhood median of a new line, dimensionless.
    pub prominence: f64,
    /// Peak over neighbourhood median of a stored line, dimensionless.
    pub store_prominence: f64,
    /// Matching tolerance, orders re pinion.
    pub tolerance_orders: f64,
    /// Lowest order considered.
    pub min_order: f64,
    /// Most lines kept per channel.
    pub max_lines: usize,
    /// Smallest new line relative to the channel's strongest, dimensionless.
    pub relative_amplitude: f64,
}

impl Default for OrderLineOptions {
    fn default() -> Self {
        OrderLineOptions {
            prominence: 10.0,
            store_prominence: 10f64.powf(14.0 / 20.0),
            tolerance_orders: 0.05,
            min_order: 0.5,
            max_lines: 500,
            relative_amplitude: 0.1,
        }
    }
}

impl OrderLineOptions {
    /// The options lines are stored with: `store_prominence` as the threshold.
    pub fn for_storage(&self) -> OrderLineOptions {
        OrderLineOptions {
            prominence: self.store_prominence.min(self.prominence),
            ..*self
        }
    }
}

/// When two recordings are at the same operating point.
///
/// | field | default | purpose |
/// |---|---|---|
/// | `speed_tolerance` | 0.10 | pinion speeds within ±10 % of the point's |
/// | `torque_tolerance` | 0.10 | mean input torques within ±10 % of the point's… |
/// | `torque_floor_nm` | 5 | …or within ±5 N·m, whichever is wider (float, light loads) |
/// | `fraction_tolerance` | 0.10 | a mixed cycle's drive, coast and float fractions each within ±0.1 |
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatingPointOptions {
    /// Relative speed band.
    pub speed_tolerance: f64,
    /// Relative torque band.
    pub torque_tolerance: f64,
    /// Narrowest torque band, N·m.
    pub torque_floor_nm: f64,
    /// Regime fraction band.
    pub fraction_tolerance: f64,
}

impl Default for OperatingPointOptions {
    fn default() -> Self {
        OperatingPointOptions {
            speed_tolerance: 0.10,
            torque_tolerance: 0.10,
            torque_floor_nm: 5.0,
            fraction_tolerance: 0.10,
        }
    }
}

/// Alarm settings.
///
/// | field | default | purpose |
/// |---|---|---|
/// | `baseline_n` | 6 | good recordings a limit is learned from, per operating point |
/// | `k` | 3.5 | limit = median + k · √(1 + π/(2n)) · s (Iglewicz & Hoaglin 1993; module docs) |
/// | `mad_floor_fraction` | 0.02 | s is at least 2 % (of the median, on a linear indicator): a noise-free baseline does not alarm on rounding, and no limit sits closer than +8 % (0.7 dB) to the median of a 6-recording baseline, about the repeatability of a level between two runs on one bench |
/// | `scope` | axle | learn per axle or per line |
/// | `operating_points` | see [`OperatingPointOptions`] | which recordings share a baseline |
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlarmOptions {
    /// Recordings in a baseline.
    pub baseline_n: usize,
    /// Multiplier of the spread.
    pub k: f64,
    /// Floor of the spread.
    pub mad_floor_fraction: f64,
    /// Where limits come from.
    pub scope: LimitScope,
    /// Order-line detection.
    pub order_lines: OrderLineOptions,
    /// Operating-point bands.
    pub operating_points: OperatingPointOptions,
}

impl Default for AlarmOptions {
    fn default() -> Self {
        AlarmOptions {
            baseline_n: 6,
            k: 3.5,
            mad_floor_fraction: 0.02,
            scope: LimitScope::Axle,
            order_lines: OrderLineOptions::default(),
            operating_points: OperatingPointOptions::default(),
        }
    }
}

/// The indicators that get limits, per channel kind (stored under their [`FeatureId::key`]).
pub const LIMIT_INDICATORS: &[(ChannelKind, &[FeatureId])] = &[
    (
        ChannelKind::Acceleration,
        &[
            FeatureId::Rms,
            FeatureId::Kurtosis,
            FeatureId::CrestFactor,
            FeatureId::Order(OrderName::Mesh1x),
            FeatureId::Order(OrderName::Mesh2x),
            FeatureId::EnvelopePinion1x,
            FeatureId::Gear(GearMetric::Fm4),
        ],
    ),
    (ChannelKind::Sound, &[FeatureId::SplDb]),
];

/// The family of a monitored indicator: the crossings of one family in one recording are one
/// alarm. `vibration level` (rms), `noise level` (spl_db), `impulsiveness` (kurtosis,
/// crest_factor), `mesh amplitude` (mesh_1x, mesh_2x), `envelope at pinion 1×`
/// (envelope_pinion_1x), `FM4` (fm4); any other indicator is its own family.
pub fn indicator_family(indicator: &str) -> &str {
    match indicator {
        "rms" => "vibration level",
        "spl_db" => "noise level",
        "kurtosis" | "crest_factor" => "impulsiveness",
        "mesh_1x" | "mesh_2x" => "mesh amplitude",
        "envelope_pinion_1x" => "envelope at pinion 1×",
        "fm4" => "FM4",
        other => other,
    }
}

/// Whether an indicator's limit is learned on its logarithm: every positive amplitude or shape
/// statistic (their spread is proportional to their level and skewed upwards); not the SPL,
/// which is a logarithm already.
pub fn judged_on_log(indicator: &str) -> bool {
    indicator != "spl_db"
}

/// What raised an alarm.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AlarmKind {
    /// Indicators crossed their learned limits.
    Limit,
    /// The wear class got worse.
    ClassWorsened,
    /// New lines appeared in order spectra.
    NewOrderLine,
}

impl AlarmKind {
    /// `limit`, `class_worsened` or `new_order_line`, as stored.
    pub fn as_str(self) -> &'static str {
        match self {
            AlarmKind::Limit => "limit",
            AlarmKind::ClassWorsened => "class_worsened",
            AlarmKind::NewOrderLine => "new_order_line",
        }
    }
}

/// One channel's crossing, or one new line, of an alarm (stored in `alarm_items`).
#[derive(Debug, Clone, PartialEq)]
pub struct AlarmItem {
    /// Channel.
    pub channel: String,
    /// Indicator (limit) or `order_<order>` (order line).
    pub indicator: String,
    /// Order re pinion (order lines).
    pub order: Option<f64>,
    /// The line's family ([`LineFamily::label`]) or `outside the named families` (order lines);
    /// the indicator family (limits).
    pub family: String,
    /// Value (indicator value; line amplitude).
    pub value: f64,
    /// The limit crossed (limits).
    pub limit: Option<f64>,
}

/// One alarm.
#[derive(Debug, Clone, PartialEq)]
pub struct Alarm {
    /// Rule.
    pub kind: AlarmKind,
    /// Channel, for limit and order-line alarms: the one furthest past its limit, or with the
    /// strongest new line.
    pub channel: Option<String>,
    /// Indicator name (limit) or `order_<order>` (order line) of that channel.
    pub indicator: Option<String>,
    /// Its value (indicator value; order-line amplitude).
    pub value: Option<f64>,
    /// Its limit (limit alarms).
    pub limit: Option<f64>,
    /// One line for the log and the report.
    pub detail: String,
    /// Every crossing or new line of the alarm.
    pub items: Vec<AlarmItem>,
    /// The operating point whose baseline it was judged against (`operating_points.id`).
    pub operating_point: Option<i64>,
}

/// A robust upper limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobustLimit {
    /// Median of the baseline (the indicator's unit).
    pub median: f64,
    /// Spread s: the scaled MAD (of the logarithm when `log`), floored.
    pub mad_scaled: f64,
    /// The limit (the indicator's unit).
    pub limit: f64,
    /// Whether it was learned on the logarithm.
    pub log: bool,
}

/// Median of finite values (`None` when there are none).
pub fn median(values: &[f64]) -> Option<f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    // Selection, not a sort: the order-line floors take a median of every one-order segment of
    // every channel, and the single database writer does it.
    let n = v.len();
    let (below, &mut upper, _) = v.select_nth_unstable_by(n / 2, f64::total_cmp);
    Some(if n % 2 == 1 {
        upper
    } else {
        let lower = below.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        0.5 * (lower + upper)
    })
}

/// median + k · 1.4826 · MAD of `values` (finite ones), the scaled MAD floored at
/// `floor_fraction` × abs(median); `None` without finite values. The plain rule, with no
/// small-sample terms (see [`indicator_limit`] for what the monitor learns).
pub fn robust_limit(values: &[f64], k: f64, floor_fraction: f64) -> Option<RobustLimit> {
    let m = median(values)?;
    let dev: Vec<f64> = values
        .iter()
        .filter(|x| x.is_finite())
        .map(|x| (x - m).abs())
        .collect();
    let mad = median(&dev)? * 1.4826;
    let mad_scaled = mad.max(floor_fraction * m.abs());
    Some(RobustLimit {
        median: m,
        mad_scaled,
        limit: m + k * mad_scaled,
        log: false,
    })
}

/// Finite-sample bias factor of the scaled MAD of `n` normal values (1.4826 · MAD is
/// consistent only as n → ∞ and underestimates σ in small samples, by 16 % at n = 6): the
/// simulated factors for n = 2…9 (1.196, 1.487, 1.360, 1.217, 1.189, 1.137, 1.127, 1.100; 4·10⁵
/// samples each, as tabulated by Hayes 2014), n/(n − 0.8) above (Croux & Rousseeuw 1992).
pub fn mad_bias_factor(n: usize) -> f64 {
    const SMALL: [f64; 8] = [1.196, 1.487, 1.360, 1.217, 1.189, 1.137, 1.127, 1.100];
    match n {
        0 | 1 => 1.0,
        2..=9 => SMALL[n - 2],
        _ => n as f64 / (n as f64 - 0.8),
    }
}

/// The limit of one channel's indicator from its `n` baseline values (module docs, rule 1):
/// on the logarithm when `log` (and every value is positive), median + k · √(1 + π/(2n)) · s with
/// s = max(own scaled MAD, `pooled_dev`'s) × [`mad_bias_factor`] (n), floored at
/// `floor_fraction` (on the logarithm) or `floor_fraction` × abs(median) (linear).
/// `pooled_dev`: absolute deviations from their own channel's median of every channel of this
/// indicator, in the same domain. `None` without finite values.
pub fn indicator_limit(
    values: &[f64],
    pooled_dev: Option<&[f64]>,
    k: f64,
    floor_fraction: f64,
    log: bool,
) -> Option<RobustLimit> {
    let (x, log) = domain(values, log);
    let n = x.len();
    let m = median(&x)?;
    let dev: Vec<f64> = x.iter().map(|v| (v - m).abs()).collect();
    let b = mad_bias_factor(n);
    let own = median(&dev)? * 1.4826 * b;
    let pooled = pooled_dev.and_then(median).map_or(0.0, |p| p * 1.4826 * b);
    let floor = if log {
        floor_fraction
    } else {
        floor_fraction * m.abs()
    };
    let s = own.max(pooled).max(floor);
    let lim = m + k * (1.0 + std::f64::consts::PI / (2.0 * n as f64)).sqrt() * s;
    Some(if log {
        RobustLimit {
            median: m.exp(),
            mad_scaled: s,
            limit: lim.exp(),
            log,
        }
    } else {
        RobustLimit {
            median: m,
            mad_scaled: s,
            limit: lim,
            log,
        }
    })
}

/// The finite values in the domain a limit is learned in: their logarithms when `log` and all
/// are positive, else the values (and `false`).
fn domain(values: &[f64], log: bool) -> (Vec<f64>, bool) {
    let finite: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if log && !finite.is_empty() && finite.iter().all(|&x| x > 0.0) {
        (finite.iter().map(|x| x.ln()).collect(), true)
    } else {
        (finite, false)
    }
}

/// Rank of a wear class name (light 0, moderate 1, severe 2).
pub fn class_rank(class: &str) -> Option<u8> {
    match class {
        "light" => Some(0),
        "moderate" => Some(1),
        "severe" => Some(2),
        _ => None,
    }
}

/// A line of an order spectrum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrderLine {
    /// Order re pinion.
    pub order: f64,
    /// Amplitude, channel unit.
    pub amplitude: f64,
    /// Amplitude over the median of its neighbourhood.
    pub prominence: f64,
}
/// Prominent lines of an order spectrum up to `max_order`, strongest first: local maxima (over
/// ±2 bins) standing `opts.prominence` times above the median of their one-order-wide segment.
pub fn find_order_lines(
    order: &[f64],
    amplitude: &[f64],
    max_order: f64,
    opts: &OrderLineOptions,
) -> Vec<OrderLine> {
    let n = order.len().min(amplitude.len());
    if n < 5 {
        return Vec::new();
    }
    // Median per one-order segment (segment s covers [s - 0.5, s + 0.5)).
    let seg_of = |o: f64| (o + 0.5).floor().max(0.0) as usize;
    let segs = order[..n].iter().map(|&o| seg_of(o)).max().unwrap_or(0) + 1;
    let floors: Vec<Option<f64>> = if order[..n].windows(2).all(|w| w[0] <= w[1]) {
        // An order grid: each segment is one run of bins, its median taken in place.
        let mut floors = vec![None; segs];
        let mut start = 0;
        while start < n {
            let s = seg_of(order[start]);
            let len = order[start..n].partition_point(|&o| seg_of(o) == s);
            floors[s] = median(&amplitude[start..start + len]);
            start += len;
        }
        floors
    } else {
        let mut buckets: Vec<Vec<f64>> = vec![Vec::new(); segs];
        for i in 0..n {
            buckets[seg_of(order[i])].push(amplitude[i]);
        }
        buckets.iter().map(|b| median(b)).collect()
    };
    let mut lines = Vec::new();
    for i in 2..n - 2 {
        let (o, a) = (order[i], amplitude[i]);
        if o < opts.min_order || o > max_order || !(a.is_finite() && a > 0.0) {
            continue;
        }
        // The cheap test first: most bins stand nowhere near the prominence above the floor.
        let Some(Some(floor)) = floors.get(seg_of(o)) else {
            continue;
        };
        if !(*floor > 0.0 && a >= opts.prominence * floor) {
            continue;
        }
        let peak =
            (i - 2..=i + 2).all(|j| j == i || amplitude[j] < a || (j > i && amplitude[j] <= a));
        if peak {
            lines.push(OrderLine {
                order: o,
                amplitude: a,
                prominence: a / floor,
            });
        }
    }
    lines.sort_by(|x, y| y.amplitude.total_cmp(&x.amplitude));
    lines.truncate(opts.max_lines);
    lines
}

/// The named family of an order line (orders re pinion shaft; Z1 = the pinion's teeth, the gear
/// shaft at order Z1/Z2).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LineFamily {
    /// A mesh harmonic k·Z1, k ≥ 1.
    Mesh {
        /// Harmonic.
        k: u32,
    },
    /// A half mesh order (k + ½)·Z1, k ≥ 0 (a hunting or assembly-phase pattern, a tooth every
    /// other revolution).
    HalfMesh {
        /// Whole part.
        k: u32,
    },
    /// A pinion shaft harmonic n, 1 ≤ n ≤ [`SHAFT_HARMONICS`].
    PinionShaft {
        /// Harmonic.
        n: u32,
    },
    /// A gear shaft harmonic n·Z1/Z2, 1 ≤ n ≤ [`SHAFT_HARMONICS`].
    GearShaft {
        /// Harmonic.
        n: u32,
    },
    /// A sideband k·Z1 + j of the mesh at pinion shaft orders, 1 ≤ |j| ≤ [`MESH_SIDEBANDS`].
    PinionSideband {
        /// Mesh harmonic.
        k: u32,
        /// Sideband, pinion shaft orders.
        j: i32,
    },
    /// A sideband k·Z1 + j·Z1/Z2 of the mesh at gear shaft orders, 1 ≤ |j| ≤ [`MESH_SIDEBANDS`].
    GearSideband {
        /// Mesh harmonic.
        k: u32,
        /// Sideband, gear shaft orders.
        j: i32,
    },
}

impl LineFamily {
    /// `mesh 2×`, `half mesh 0.5×`, `pinion shaft 1×`, `gear shaft 2×`, `mesh 1× −2 pinion`,
    /// `mesh 1× +1 gear`.
    pub fn label(&self) -> String {
        let sb = |j: i32| {
            if j < 0 {
                format!("−{}", -j)
            } else {
                format!("+{j}")
            }
        };
        match *self {
            LineFamily::Mesh { k } => format!("mesh {k}×"),
            LineFamily::HalfMesh { k } => format!("half mesh {}×", f64::from(k) + 0.5),
            LineFamily::PinionShaft { n } => format!("pinion shaft {n}×"),
            LineFamily::GearShaft { n } => format!("gear shaft {n}×"),
            LineFamily::PinionSideband { k, j } => format!("mesh {k}× {} pinion", sb(j)),
            LineFamily::GearSideband { k, j } => format!("mesh {k}× {} gear", sb(j)),
        }
    }
}

/// The named family of a line at `order` (re pinion), within `tol` orders: the nearest of the
/// mesh harmonics, half mesh orders, shaft harmonics and mesh sidebands of `kin` (the gear's
/// only when Z2 is known); `None` for a line outside them.
pub fn line_family(order: f64, kin: &Kinematics, tol: f64) -> Option<LineFamily> {
    let z = f64::from(kin.z_pinion);
    if !(order.is_finite() && z > 0.0) {
        return None;
    }
    let g = kin.z_gear.filter(|&z2| z2 > 0).map(|z2| z / f64::from(z2));
    let k_max = ((order + tol) / z).floor() as u32 + 1;
    let mut cands: Vec<(f64, LineFamily)> = Vec::new();
    for k in 1..=k_max {
        cands.push((f64::from(k) * z, LineFamily::Mesh { k }));
    }
    for k in 0..=k_max {
        cands.push(((f64::from(k) + 0.5) * z, LineFamily::HalfMesh { k }));
    }
    for n in 1..=SHAFT_HARMONICS {
        cands.push((f64::from(n), LineFamily::PinionShaft { n }));
        if let Some(g) = g {
            cands.push((f64::from(n) * g, LineFamily::GearShaft { n }));
        }
    }
    let sidebands = (1..=MESH_SIDEBANDS as i32).flat_map(|j| [-j, j]);
    for k in 1..=k_max {
        let mesh = f64::from(k) * z;
        for j in sidebands.clone() {
            cands.push((mesh + f64::from(j), LineFamily::PinionSideband { k, j }));
            if let Some(g) = g {
                cands.push((mesh + f64::from(j) * g, LineFamily::GearSideband { k, j }));
            }
        }
    }
    // The nearest; on a tie the first (mesh before half mesh before shafts before sidebands).
    let mut best: Option<(f64, LineFamily)> = None;
    for (at, fam) in cands {
        let d = (order - at).abs();
        if at > 0.0 && d <= tol && best.is_none_or(|(bd, _)| d < bd) {
            best = Some((d, fam));
        }
    }
    best.map(|(_, f)| f)
}

/// The regime of a recording as stored: its dominant regime (`drive`, `coast`, `float`) when it
/// holds ≥ 80 % of the time, else `mixed` (a test cycle).
pub fn regime_label(t: &TorqueFeatures) -> &'static str {
    let f = &t.regime_fractions;
    if f.drive.max(f.coast).max(f.float) < 0.8 {
        "mixed"
    } else {
        t.regime.as_str()
    }
}

/// Where a recording ran, as the alarm rules compare it (rule 0 of the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct OperatingPoint {
    /// Mean pinion speed, rpm.
    pub speed_rpm: f64,
    /// [`regime_label`]; `None` without a torque channel or a stated torque.
    pub regime: Option<String>,
    /// Mean input torque, N·m.
    pub torque_nm: Option<f64>,
    /// Drive, coast and float fractions.
    pub fractions: Option<[f64; 3]>,
}

impl OperatingPoint {
    /// The operating point of a recording's features.
    pub fn of(op: &OperatingPointFeatures) -> OperatingPoint {
        let t = op.torque.as_ref();
        OperatingPoint {
            speed_rpm: op.speed_rpm_mean,
            regime: t.map(|t| regime_label(t).to_string()),
            torque_nm: t.map(|t| t.torque_nm_mean),
            fractions: t.map(|t| {
                let f = &t.regime_fractions;
                [f.drive, f.coast, f.float]
            }),
        }
    }

    /// How far `self` is from `point`, as a fraction of the widest band it uses (≤ 1); `None`
    /// when it is not at that point: another regime, a speed or torque outside the bands, a
    /// torque on one side only.
    pub fn distance(&self, point: &OperatingPoint, o: &OperatingPointOptions) -> Option<f64> {
        if self.regime != point.regime {
            return None;
        }
        let speed_band = o.speed_tolerance * point.speed_rpm.abs();
        let mut d = if speed_band > 0.0 {
            (self.speed_rpm - point.speed_rpm).abs() / speed_band
        } else if self.speed_rpm == point.speed_rpm {
            0.0
        } else {
            f64::INFINITY
        };
        match (self.torque_nm, point.torque_nm) {
            (None, None) => {}
            (Some(t), Some(tp)) => {
                let band = (o.torque_tolerance * tp.abs()).max(o.torque_floor_nm);
                d = d.max((t - tp).abs() / band);
            }
            _ => return None,
        }
        if self.regime.as_deref() == Some("mixed")
            && let (Some(f), Some(fp)) = (self.fractions, point.fractions)
        {
            for (a, b) in f.iter().zip(&fp) {
                d = d.max((a - b).abs() / o.fraction_tolerance);
            }
        }
        (d <= 1.0).then_some(d)
    }

    /// `2304 rpm, mixed cycle (drive 34 %, coast 33 %, float 33 %), mean 30.6 N·m`,
    /// `1311 rpm, drive, mean 284.0 N·m`, `1790 rpm, no torque`.
    pub fn label(&self) -> String {
        let mut s = format!("{:.0} rpm", self.speed_rpm);
        match (&self.regime, self.torque_nm) {
            (Some(r), Some(t)) if r == "mixed" => {
                if let Some([d, c, f]) = self.fractions {
                    s += &format!(
                        ", mixed cycle (drive {:.0} %, coast {:.0} %, float {:.0} %)",
                        100.0 * d,
                        100.0 * c,
                        100.0 * f
                    );
                } else {
                    s += ", mixed cycle";
                }
                s += &format!(", mean {t:.1} N·m");
            }
            (Some(r), Some(t)) => s += &format!(", {r}, mean {t:.1} N·m"),
            _ => s += ", no torque",
        }
        s
    }
}

/// The operating point of `scope`/`key` that `here` belongs to (the nearest that matches), or
/// a new one opened by recording `rec_id`: its id and values.
fn operating_point_for(
    tx: &Transaction,
    scope: &str,
    key: i64,
    rec_id: i64,
    here: &OperatingPoint,
    o: &OperatingPointOptions,
) -> rusqlite::Result<(i64, OperatingPoint)> {
    let mut st = tx.prepare_cached(
        "SELECT id, speed_rpm, regime, torque_nm, drive_fraction, coast_fraction, float_fraction
         FROM operating_points WHERE scope = ?1 AND scope_key = ?2 ORDER BY id",
    )?;
    let points: Vec<(i64, OperatingPoint)> = st
        .query_map(params![scope, key], |r| {
            let fr: (Option<f64>, Option<f64>, Option<f64>) = (r.get(4)?, r.get(5)?, r.get(6)?);
            Ok((
                r.get(0)?,
                OperatingPoint {
                    speed_rpm: r.get(1)?,
                    regime: r.get(2)?,
                    torque_nm: r.get(3)?,
                    fractions: match fr {
                        (Some(d), Some(c), Some(f)) => Some([d, c, f]),
                        _ => None,
                    },
                },
            ))
        })?
        .collect::<rusqlite::Result<_>>()?;
    let mut best: Option<(f64, usize)> = None;
    for (i, (_, p)) in points.iter().enumerate() {
        if let Some(d) = here.distance(p, o)
            && best.is_none_or(|(bd, _)| d < bd)
        {
            best = Some((d, i));
        }
    }
    if let Some((_, i)) = best {
        return Ok(points[i].clone());
    }
    let fr = here.fractions;
    tx.execute(
        "INSERT INTO operating_points (scope, scope_key, speed_rpm, regime, torque_nm,
            drive_fraction, coast_fraction, float_fraction, opened_by_recording_id)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9)",
        params![
            scope,
            key,
            here.speed_rpm,
            here.regime,
            here.torque_nm,
            fr.map(|f| f[0]),
            fr.map(|f| f[1]),
            fr.map(|f| f[2]),
            rec_id
        ],
    )?;
    Ok((tx.last_insert_rowid(), here.clone()))
}

/// The baseline an alarm is judged against, for its text.
struct Judged<'a> {
    op_id: i64,
    scope: &'a str,
    point: String,
    n: i64,
}

/// Evaluates the alarm rules for recording `rec_id` of axle `axle_id`, just inserted in `tx`
/// with its features and order lines: finds its operating point (or opens one), joins the
/// point's baseline (learning the limits when it is full) or checks the limits and order lines,
/// and checks the class. Records the alarms, their items and the alarm state in `tx`.
///
/// # Errors
/// SQLite errors (the caller's transaction is then rolled back).
pub fn evaluate(
    tx: &Transaction,
    rec_id: i64,
    axle_id: i64,
    out: &FileOutcome,
    opts: &AlarmOptions,
) -> rusqlite::Result<Vec<Alarm>> {
    let scope = opts.scope.as_str();
    let key = match opts.scope {
        LimitScope::Axle => axle_id,
        LimitScope::Line => 0,
    };
    let mut alarms = Vec::new();
    // A speed sweep (a calibration run-up) mixes operating points in every indicator and smears
    // its orders: it neither joins a baseline nor is held against limits or order lines.
    let sweep = out.analysis.features.operating_point.speed_spread()
        > crate::features::RUNUP_SPEED_VARIATION;
    if sweep {
        check_class(tx, rec_id, axle_id, out, &mut alarms)?;
        return store_alarms(tx, rec_id, axle_id, alarms);
    }
    let here = OperatingPoint::of(&out.analysis.features.operating_point);
    let (op_id, point) =
        operating_point_for(tx, scope, key, rec_id, &here, &opts.operating_points)?;
    tx.execute(
        "UPDATE recordings SET operating_point_id = ?1 WHERE id = ?2",
        params![op_id, rec_id],
    )?;
    let in_baseline: i64 = tx.query_row(
        "SELECT COUNT(*) FROM baselines WHERE operating_point_id = ?1",
        [op_id],
        |r| r.get(0),
    )?;
    let n = opts.baseline_n.max(1) as i64;
    if in_baseline < n {
        tx.execute(
            "INSERT INTO baselines (operating_point_id, scope, scope_key, recording_id)
             VALUES (?1, ?2, ?3, ?4)",
            params![op_id, scope, key, rec_id],
        )?;
        if in_baseline + 1 == n {
            learn_limits(tx, op_id, scope, key, rec_id, opts)?;
        }
    } else {
        let judged = Judged {
            op_id,
            scope,
            point: point.label(),
            n: in_baseline,
        };
        check_limits(tx, &judged, rec_id, axle_id, opts, &mut alarms)?;
        check_order_lines(tx, &judged, rec_id, axle_id, out, opts, &mut alarms)?;
    }
    check_class(tx, rec_id, axle_id, out, &mut alarms)?;
    store_alarms(tx, rec_id, axle_id, alarms)
}

/// Records `alarms` of recording `rec_id` with their items, and hands them back.
fn store_alarms(
    tx: &Transaction,
    rec_id: i64,
    axle_id: i64,
    alarms: Vec<Alarm>,
) -> rusqlite::Result<Vec<Alarm>> {
    let mut ins = tx.prepare_cached(
        "INSERT INTO alarms (recording_id, axle_id, kind, channel, indicator, value, limit_value,
            detail, operating_point_id)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9)",
    )?;
    let mut item = tx.prepare_cached(
        "INSERT INTO alarm_items (alarm_id, channel, indicator, order_re_pinion, family, value,
            limit_value)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)",
    )?;
    for a in &alarms {
        ins.execute(params![
            rec_id,
            axle_id,
            a.kind.as_str(),
            a.channel,
            a.indicator,
            a.value,
            a.limit,
            a.detail,
            a.operating_point,
        ])?;
        let id = tx.last_insert_rowid();
        for i in &a.items {
            item.execute(params![
                id,
                i.channel,
                i.indicator,
                i.order,
                i.family,
                i.value,
                i.limit
            ])?;
        }
    }
    Ok(alarms)
}

fn monitored(kind: &str, indicator: &str) -> bool {
    LIMIT_INDICATORS
        .iter()
        .any(|(k, ids)| k.as_str() == kind && ids.iter().any(|id| id.key() == indicator))
}

fn learn_limits(
    tx: &Transaction,
    op_id: i64,
    scope: &str,
    key: i64,
    rec_id: i64,
    opts: &AlarmOptions,
) -> rusqlite::Result<()> {
    let mut st = tx.prepare(
        "SELECT c.name, c.kind, f.name, f.value FROM baselines b
         JOIN channels c ON c.recording_id = b.recording_id
         JOIN features f ON f.channel_id = c.id
         WHERE b.operating_point_id = ?1
         ORDER BY c.name, f.name",
    )?;
    let rows = st.query_map([op_id], |r| {
        Ok((
            r.get::<_, String>(0)?,
            r.get::<_, String>(1)?,
            r.get::<_, String>(2)?,
            r.get::<_, f64>(3)?,
        ))
    })?;
    let mut groups: std::collections::BTreeMap<(String, String), Vec<f64>> = Default::default();
    for row in rows {
        let (ch, kind, name, v) = row?;
        if monitored(&kind, &name) {
            groups.entry((ch, name)).or_default().push(v);
        }
    }
    // Deviations from their own channel's median, pooled per indicator and domain.
    let mut pooled: std::collections::HashMap<(String, bool), (usize, Vec<f64>)> =
        Default::default();
    for ((_, name), values) in &groups {
        let (x, log) = domain(values, judged_on_log(name));
        if let Some(m) = median(&x) {
            let e = pooled.entry((name.clone(), log)).or_default();
            e.0 += 1;
            e.1.extend(x.iter().map(|v| (v - m).abs()));
        }
    }
    let mut ins = tx.prepare_cached(
        "INSERT INTO limits (operating_point_id, scope, scope_key, channel, indicator, median,
            mad, k, limit_value, n, learned_at_recording_id, scale)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12)",
    )?;
    for ((ch, name), values) in &groups {
        let log = domain(values, judged_on_log(name)).1;
        let pool = pooled
            .get(&(name.clone(), log))
            .filter(|(channels, _)| *channels > 1)
            .map(|(_, d)| d.as_slice());
        if let Some(l) = indicator_limit(
            values,
            pool,
            opts.k,
            opts.mad_floor_fraction,
            judged_on_log(name),
        ) {
            ins.execute(params![
                op_id,
                scope,
                key,
                ch,
                name,
                l.median,
                l.mad_scaled,
                opts.k,
                l.limit,
                values.len() as i64,
                rec_id,
                if l.log { "log" } else { "linear" }
            ])?;
        }
    }
    Ok(())
}

/// Up to four significant digits, for alarm texts.
fn num(v: f64) -> String {
    if v != 0.0 && v.abs() < 0.01 {
        format!("{v:.3e}")
    } else {
        format!("{v:.4}")
    }
}

fn check_limits(
    tx: &Transaction,
    judged: &Judged,
    rec_id: i64,
    axle_id: i64,
    opts: &AlarmOptions,
    alarms: &mut Vec<Alarm>,
) -> rusqlite::Result<()> {
    let mut st = tx.prepare_cached(
        "SELECT l.channel, l.indicator, l.limit_value, l.median, f.value, COALESCE(s.active, 0)
         FROM limits l
         JOIN channels c ON c.recording_id = ?2 AND c.name = l.channel
         JOIN features f ON f.channel_id = c.id AND f.name = l.indicator
         LEFT JOIN alarm_state s ON s.operating_point_id = l.operating_point_id
            AND s.axle_id = ?3 AND s.channel = l.channel AND s.indicator = l.indicator
         WHERE l.operating_point_id = ?1
         ORDER BY l.channel, l.indicator",
    )?;
    let rows: Vec<(String, String, f64, f64, f64, bool)> = st
        .query_map(params![judged.op_id, rec_id, axle_id], |r| {
            Ok((
                r.get(0)?,
                r.get(1)?,
                r.get(2)?,
                r.get(3)?,
                r.get(4)?,
                r.get(5)?,
            ))
        })?
        .collect::<rusqlite::Result<_>>()?;
    let mut set = tx.prepare_cached(
        "INSERT INTO alarm_state (operating_point_id, axle_id, channel, indicator, active)
         VALUES (?1, ?2, ?3, ?4, ?5)
         ON CONFLICT (operating_point_id, axle_id, channel, indicator) DO UPDATE SET active = ?5",
    )?;
    // New crossings, by indicator family in first-seen order: (item, baseline median).
    let mut families: Vec<(String, Vec<(AlarmItem, f64)>)> = Vec::new();
    for (ch, ind, limit, med, value, active) in rows {
        let above = value > limit;
        if above && !active {
            let fam = indicator_family(&ind).to_string();
            let item = AlarmItem {
                channel: ch.clone(),
                indicator: ind.clone(),
                order: None,
                family: fam.clone(),
                value,
                limit: Some(limit),
            };
            match families.iter_mut().find(|(f, _)| *f == fam) {
                Some((_, v)) => v.push((item, med)),
                None => families.push((fam, vec![(item, med)])),
            }
        }
        // Hysteresis: an alarm stays raised until a recording is back at the baseline median,
        // so a value hovering at its limit alarms once.
        let still = above || (active && value > med);
        if still != active {
            set.execute(params![judged.op_id, axle_id, ch, ind, still])?;
        }
    }
    for (fam, crossed) in families {
        // The channel furthest past its limit, in limit widths above the median.
        let past = |(i, m): &(AlarmItem, f64)| {
            let l = i.limit.unwrap_or(f64::INFINITY);
            if l > *m {
                (i.value - m) / (l - m)
            } else {
                f64::INFINITY
            }
        };
        let Some((worst, _)) = crossed.iter().max_by(|a, b| past(a).total_cmp(&past(b))) else {
            continue;
        };
        let channels = once_each(crossed.iter().map(|(i, _)| i.channel.as_str()));
        let each: Vec<String> = crossed
            .iter()
            .map(|(i, m)| {
                format!(
                    "{} {} = {} above its limit {} (baseline median {})",
                    i.channel,
                    i.indicator,
                    num(i.value),
                    num(i.limit.unwrap_or(f64::NAN)),
                    num(*m)
                )
            })
            .collect();
        alarms.push(Alarm {
            kind: AlarmKind::Limit,
            channel: Some(worst.channel.clone()),
            indicator: Some(worst.indicator.clone()),
            value: Some(worst.value),
            limit: worst.limit,
            detail: format!(
                "{fam} above its limit on {}: {}; {} limits from {} recordings at {}, k = {}",
                channels.join(", "),
                each.join("; "),
                judged.scope,
                judged.n,
                judged.point,
                opts.k
            ),
            items: crossed.into_iter().map(|(i, _)| i).collect(),
            operating_point: Some(judged.op_id),
        });
    }
    Ok(())
}

/// One new line, on one channel.
struct NewLine {
    channel: String,
    order: f64,
    amplitude: f64,
    prominence: f64,
}

#[allow(clippy::too_many_arguments)]
fn check_order_lines(
    tx: &Transaction,
    judged: &Judged,
    rec_id: i64,
    axle_id: i64,
    out: &FileOutcome,
    opts: &AlarmOptions,
    alarms: &mut Vec<Alarm>,
) -> rusqlite::Result<()> {
    let lo = &opts.order_lines;
    let bin = out
        .analysis
        .order_spectra
        .first()
        .and_then(|s| Some(s.order.get(1)? - s.order.first()?))
        .unwrap_or(0.0);
    let tol = lo.tolerance_orders.max(1.5 * bin);
    let kin = out.analysis.features.kinematics;
    let mut cur = tx.prepare_cached(
        "SELECT c.name, o.order_re_pinion, o.amplitude, o.prominence FROM order_lines o
         JOIN channels c ON c.id = o.channel_id WHERE c.recording_id = ?1",
    )?;
    let lines: Vec<(String, f64, f64, f64)> = cur
        .query_map([rec_id], |r| {
            Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?))
        })?
        .collect::<rusqlite::Result<_>>()?;
    let mut base = tx.prepare_cached(
        "SELECT 1 FROM baselines b JOIN channels c ON c.recording_id = b.recording_id
         JOIN order_lines o ON o.channel_id = c.id
         WHERE b.operating_point_id = ?1 AND c.name = ?2
           AND o.order_re_pinion BETWEEN ?3 AND ?4 LIMIT 1",
    )?;
    let mut seen = tx.prepare_cached(
        "SELECT 1 FROM alarm_items i JOIN alarms a ON a.id = i.alarm_id
         WHERE a.axle_id = ?1 AND a.kind = 'new_order_line'
           AND i.order_re_pinion BETWEEN ?2 AND ?3 LIMIT 1",
    )?;
    // Strongest line per channel: a new line must reach `relative_amplitude` of it.
    let mut strongest: std::collections::HashMap<String, f64> = Default::default();
    for (ch, _, amp, _) in &lines {
        let e = strongest.entry(ch.clone()).or_insert(0.0);
        *e = e.max(*amp);
    }
    let mut new_lines: Vec<NewLine> = Vec::new();
    for (ch, order, amp, prom) in lines {
        if prom < lo.prominence
            || amp < lo.relative_amplitude * strongest.get(&ch).copied().unwrap_or(0.0)
        {
            continue;
        }
        let known = base
            .query_row(params![judged.op_id, ch, order - tol, order + tol], |_| {
                Ok(())
            })
            .optional()?
            .is_some();
        if !known {
            new_lines.push(NewLine {
                channel: ch,
                order,
                amplitude: amp,
                prominence: prom,
            });
        }
    }
    // One line per order (seen on one channel or several).
    new_lines.sort_by(|a, b| a.order.total_cmp(&b.order));
    let mut groups: Vec<Vec<NewLine>> = Vec::new();
    for l in new_lines {
        match groups.last_mut() {
            Some(g) if (l.order - g[0].order).abs() <= tol => g.push(l),
            _ => groups.push(vec![l]),
        }
    }
    // (group, its top line's index, family label, why)
    let mut report: Vec<(Vec<NewLine>, usize, String)> = Vec::new();
    for g in groups {
        let Some(top) = (0..g.len()).max_by(|&a, &b| g[a].prominence.total_cmp(&g[b].prominence))
        else {
            continue;
        };
        let order = g[top].order;
        let already = seen
            .query_row(params![axle_id, order - tol, order + tol], |_| Ok(()))
            .optional()?
            .is_some();
        if already {
            continue;
        }
        let family = match line_family(order, &kin, tol) {
            Some(f) => f.label(),
            None => {
                let channels: Vec<&str> = once_each(g.iter().map(|l| l.channel.as_str()));
                if !persists(tx, rec_id, axle_id, &channels, order, tol)? {
                    continue;
                }
                format!(
                    "outside the named families, in {PERSISTENT_LINE_RECORDINGS} consecutive recordings"
                )
            }
        };
        report.push((g, top, family));
    }
    let Some(main) = (0..report.len()).max_by(|&a, &b| {
        let (ga, ta, _) = &report[a];
        let (gb, tb, _) = &report[b];
        ga[*ta].prominence.total_cmp(&gb[*tb].prominence)
    }) else {
        return Ok(());
    };
    let each: Vec<String> = report
        .iter()
        .map(|(g, top, family)| {
            let t = &g[*top];
            format!(
                "{:.3} ({family}) on {} (strongest on {}: amplitude {}, {:.0} dB above its neighbourhood)",
                t.order,
                once_each(g.iter().map(|l| l.channel.as_str())).join(", "),
                t.channel,
                num(t.amplitude),
                20.0 * t.prominence.log10()
            )
        })
        .collect();
    let (mg, mt, _) = &report[main];
    let top = &mg[*mt];
    let detail = format!(
        "{} new order line{} re pinion: {}; no {} baseline recording at {} had a line within ±{tol:.3} orders",
        report.len(),
        if report.len() == 1 { "" } else { "s" },
        each.join("; "),
        judged.scope,
        judged.point,
    );
    let (channel, indicator, value) = (
        top.channel.clone(),
        format!("order_{:.3}", top.order),
        top.amplitude,
    );
    let items = report
        .iter()
        .flat_map(|(g, _, family)| {
            g.iter().map(move |l| AlarmItem {
                channel: l.channel.clone(),
                indicator: format!("order_{:.3}", l.order),
                order: Some(l.order),
                family: family.clone(),
                value: l.amplitude,
                limit: None,
            })
        })
        .collect();
    alarms.push(Alarm {
        kind: AlarmKind::NewOrderLine,
        channel: Some(channel),
        indicator: Some(indicator),
        value: Some(value),
        limit: None,
        detail,
        items,
        operating_point: Some(judged.op_id),
    });
    Ok(())
}

/// Whether each of the axle's [`PERSISTENT_LINE_RECORDINGS`] − 1 ok recordings before
/// `rec_id` (in time order; speed sweeps left out) has a stored line within `tol` of `order` on
/// one of `channels`.
fn persists(
    tx: &Transaction,
    rec_id: i64,
    axle_id: i64,
    channels: &[&str],
    order: f64,
    tol: f64,
) -> rusqlite::Result<bool> {
    let want = PERSISTENT_LINE_RECORDINGS.saturating_sub(1);
    let mut prev = tx.prepare_cached(
        "SELECT r.id FROM recordings r
         WHERE r.axle_id = ?1 AND r.id != ?2 AND r.status = 'ok' AND r.speed_rpm_mean > 0
           AND (r.speed_rpm_max - r.speed_rpm_min) / r.speed_rpm_mean <= ?3
           AND r.recorded_at_unix_s <= (SELECT recorded_at_unix_s FROM recordings WHERE id = ?2)
         ORDER BY r.recorded_at_unix_s DESC, r.id DESC LIMIT ?4",
    )?;
    let ids: Vec<i64> = prev
        .query_map(
            params![
                axle_id,
                rec_id,
                crate::features::RUNUP_SPEED_VARIATION,
                want as i64
            ],
            |r| r.get(0),
        )?
        .collect::<rusqlite::Result<_>>()?;
    if ids.len() < want {
        return Ok(false);
    }
    let mut has = tx.prepare_cached(
        "SELECT 1 FROM order_lines o JOIN channels c ON c.id = o.channel_id
         WHERE c.recording_id = ?1 AND c.name = ?2 AND o.order_re_pinion BETWEEN ?3 AND ?4
         LIMIT 1",
    )?;
    for id in ids {
        let mut found = false;
        for ch in channels {
            if has
                .query_row(params![id, ch, order - tol, order + tol], |_| Ok(()))
                .optional()?
                .is_some()
            {
                found = true;
                break;
            }
        }
        if !found {
            return Ok(false);
        }
    }
    Ok(true)
}

/// Each name once, in the order first seen: a group of lines is sorted by order, so one
/// channel's lines need not be neighbours (`dedup` would list it twice).
fn once_each<'a>(names: impl Iterator<Item = &'a str>) -> Vec<&'a str> {
    let mut out: Vec<&str> = Vec::new();
    for n in names {
        if !out.contains(&n) {
            out.push(n);
        }
    }
    out
}

fn check_class(
    tx: &Transaction,
    rec_id: i64,
    axle_id: i64,
    out: &FileOutcome,
    alarms: &mut Vec<Alarm>,
) -> rusqlite::Result<()> {
    let Some(class) = out.diagnosis.as_ref().and_then(|d| d.class.as_deref()) else {
        return Ok(());
    };
    let Some(rank) = class_rank(class) else {
        return Ok(());
    };
    let worst: Option<(i64, String)> = tx
        .query_row(
            "SELECT CASE d.class WHEN 'light' THEN 0 WHEN 'moderate' THEN 1 ELSE 2 END AS r, d.class
             FROM diagnoses d JOIN recordings r ON r.id = d.recording_id
             WHERE r.axle_id = ?1 AND r.id != ?2 AND d.class IS NOT NULL
             ORDER BY r DESC LIMIT 1",
            params![axle_id, rec_id],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )
        .optional()?;
    if let Some((w, wname)) = worst
        && i64::from(rank) > w
    {
        alarms.push(Alarm {
            kind: AlarmKind::ClassWorsened,
            channel: None,
            indicator: Some("class".into()),
            value: None,
            limit: None,
            detail: format!("wear class worsened: {wname} → {class}"),
            items: Vec::new(),
            operating_point: None,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_odd_and_even_counts_skips_non_finite_values() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), Some(2.5));
        assert_eq!(median(&[f64::NAN, 5.0, 1.0, f64::INFINITY]), Some(3.0));
        assert_eq!(median(&[7.0]), Some(7.0));
        assert_eq!(median(&[f64::NAN]), None);
        // Against a sort, on values with ties.
        let v: Vec<f64> = (0..101).map(|i| f64::from((i * 37) % 17)).collect();
        let mut s = v.clone();
        s.sort_by(f64::total_cmp);
        assert_eq!(median(&v), Some(s[50]));
        let mut t = v[..100].to_vec();
        t.sort_by(f64::total_cmp);
        assert_eq!(median(&v[..100]), Some(0.5 * (t[49] + t[50])));
    }

    #[test]
    fn robust_limit_ignores_one_outlier_in_the_baseline() {
        let clean = [1.0, 1.1, 0.9, 1.05, 0.95, 1.0];
        let mut dirty = clean;
        dirty[2] = 50.0;
        let a = robust_limit(&clean, 3.5, 0.0).unwrap();
        let b = robust_limit(&dirty, 3.5, 0.0).unwrap();
        assert!((a.median - 1.0).abs() < 1e-12);
        // One wild value moves the median and MAD by a step of the sorted data, not by 49.
        assert!(b.limit < 1.5, "limit {}", b.limit);
        // Mean + 3.5 σ would be pulled far up by the outlier.
        let mean = dirty.iter().sum::<f64>() / 6.0;
        let sd = (dirty.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 5.0).sqrt();
        assert!(mean + 3.5 * sd > 50.0);
    }

    #[test]
    fn mad_floor_keeps_a_constant_baseline_from_alarming_on_rounding() {
        let l = robust_limit(&[2.0; 6], 3.5, 0.01).unwrap();
        assert!((l.limit - (2.0 + 3.5 * 0.02)).abs() < 1e-12);
    }

    #[test]
    fn a_line_over_a_flat_floor_is_found_at_its_order() {
        let order: Vec<f64> = (0..2000).map(|i| i as f64 * 0.01).collect();
        let mut amp = vec![0.01; 2000];
        for (i, a) in amp.iter_mut().enumerate() {
            *a *= 1.0 + 0.3 * ((i * 7919) % 13) as f64 / 13.0;
        }
        amp[900] = 1.0; // order 9
        amp[477] = 0.05; // order 4.77, only ~4× the floor: not prominent
        let lines = find_order_lines(&order, &amp, 19.0, &OrderLineOptions::default());
        assert_eq!(lines.len(), 1);
        assert!((lines[0].order - 9.0).abs() < 1e-12);
    }

    #[test]
    fn alarm_text_names_each_channel_once() {
        let lines = ["acc_a", "acc_b", "acc_a", "acc_b", "acc_c"];
        assert_eq!(once_each(lines.into_iter()), ["acc_a", "acc_b", "acc_c"]);
    }

    #[test]
    fn lines_are_named_by_their_family_and_others_are_not() {
        let kin = Kinematics::paper(); // Z1 = 9, Z2 = 43: gear shaft at order 0.2093
        let fam = |o: f64| line_family(o, &kin, 0.05).map(|f| f.label());
        assert_eq!(fam(18.0).as_deref(), Some("mesh 2×"));
        assert_eq!(fam(18.03).as_deref(), Some("mesh 2×"));
        assert_eq!(fam(4.5).as_deref(), Some("half mesh 0.5×"));
        assert_eq!(fam(13.5).as_deref(), Some("half mesh 1.5×"));
        assert_eq!(fam(2.0).as_deref(), Some("pinion shaft 2×"));
        assert_eq!(fam(9.0 / 43.0).as_deref(), Some("gear shaft 1×"));
        assert_eq!(fam(7.0).as_deref(), Some("mesh 1× −2 pinion"));
        assert_eq!(fam(30.0).as_deref(), Some("mesh 3× +3 pinion"));
        assert_eq!(
            fam(18.0 + 2.0 * 9.0 / 43.0).as_deref(),
            Some("mesh 2× +2 gear")
        );
        // Not a family: a 4th shaft harmonic far from any mesh, a 4th sideband, a stray order.
        for o in [4.0, 5.0, 13.0, 22.0, 14.25] {
            assert_eq!(fam(o), None, "order {o}");
        }
        // Without Z2, no gear-shaft family.
        let no_gear = Kinematics {
            z_gear: None,
            ..kin
        };
        assert_eq!(line_family(9.0 / 43.0, &no_gear, 0.05), None);
        assert_eq!(line_family(9.0 + 9.0 / 43.0, &no_gear, 0.05), None);
    }

    #[test]
    fn operating_points_match_within_their_bands() {
        let at = |s: f64, r: Option<&str>, t: Option<f64>, f: Option<[f64; 3]>| OperatingPoint {
            speed_rpm: s,
            regime: r.map(str::to_string),
            torque_nm: t,
            fractions: f,
        };
        let o = OperatingPointOptions::default();
        let p = at(2304.0, Some("drive"), Some(153.0), Some([1.0, 0.0, 0.0]));
        assert_eq!(p.distance(&p, &o), Some(0.0));
        assert!(
            at(2500.0, Some("drive"), Some(153.0), None)
                .distance(&p, &o)
                .is_some()
        );
        assert!(
            at(2550.0, Some("drive"), Some(153.0), None)
                .distance(&p, &o)
                .is_none()
        );
        assert!(
            at(2304.0, Some("drive"), Some(166.0), None)
                .distance(&p, &o)
                .is_some()
        );
        assert!(
            at(2304.0, Some("drive"), Some(170.0), None)
                .distance(&p, &o)
                .is_none()
        );
        assert!(
            at(2304.0, Some("coast"), Some(153.0), None)
                .distance(&p, &o)
                .is_none()
        );
        assert!(at(2304.0, None, None, None).distance(&p, &o).is_none());
        // Float: the 5 N·m floor of the torque band.
        let f = at(2304.0, Some("float"), Some(0.5), None);
        assert!(
            at(2304.0, Some("float"), Some(-4.0), None)
                .distance(&f, &o)
                .is_some()
        );
        // A mixed cycle: the same fractions, within 0.1.
        let dcf = at(2304.0, Some("mixed"), Some(30.6), Some([0.34, 0.34, 0.32]));
        let df = at(2304.0, Some("mixed"), Some(30.6), Some([0.5, 0.0, 0.5]));
        assert!(df.distance(&dcf, &o).is_none());
        // No torque on either side: speed alone.
        let bare = at(1785.0, None, None, None);
        assert!(at(1790.0, None, None, None).distance(&bare, &o).is_some());
        assert_eq!(
            dcf.label(),
            "2304 rpm, mixed cycle (drive 34 %, coast 34 %, float 32 %), mean 30.6 N·m"
        );
        assert_eq!(bare.label(), "1785 rpm, no torque");
    }

    #[test]
    fn mad_bias_factor_follows_the_table_then_n_over_n_minus_0_8() {
        assert_eq!(mad_bias_factor(6), 1.189);
        assert!((mad_bias_factor(20) - 20.0 / 19.2).abs() < 1e-12);
        assert!(mad_bias_factor(1000) < 1.001);
    }

    #[test]
    fn a_limit_is_learned_on_the_logarithm_with_the_spread_pooled_over_channels() {
        let v = [1.0, 1.1, 0.9, 1.05, 0.95, 1.0];
        let own = indicator_limit(&v, None, 3.5, 0.01, true).unwrap();
        assert!(own.log);
        assert!((own.median - 1.0).abs() < 1e-12);
        // A multiplicative limit: median · exp(k_n · s).
        let k_n = 3.5 * (1.0 + std::f64::consts::PI / 12.0).sqrt();
        assert!((own.limit - (k_n * own.mad_scaled).exp()).abs() < 1e-12);
        // A channel whose own baseline happens to be tight gets the spread of its siblings.
        let tight = [1.0, 1.001, 0.999, 1.0, 1.0005, 0.9995];
        let pooled: Vec<f64> = v.iter().map(|x: &f64| x.ln().abs()).collect();
        let alone = indicator_limit(&tight, None, 3.5, 0.01, true).unwrap();
        let shared = indicator_limit(&tight, Some(&pooled), 3.5, 0.01, true).unwrap();
        assert!(shared.limit > alone.limit);
        assert!((alone.mad_scaled - 0.01).abs() < 1e-12, "floored at 1 %");
        // The SPL (dB) stays linear, and so does anything with a value ≤ 0.
        assert!(
            !indicator_limit(&[80.0, 81.0, 79.5], None, 3.5, 0.01, false)
                .unwrap()
                .log
        );
        assert!(
            !indicator_limit(&[0.0, 1.0, 2.0], None, 3.5, 0.01, true)
                .unwrap()
                .log
        );
    }

    #[test]
    fn indicator_families_group_the_limits_of_one_alarm() {
        assert_eq!(
            indicator_family("kurtosis"),
            indicator_family("crest_factor")
        );
        assert_eq!(indicator_family("mesh_1x"), indicator_family("mesh_2x"));
        assert_ne!(indicator_family("rms"), indicator_family("spl_db"));
        assert_eq!(indicator_family("other"), "other");
    }

    #[test]
    fn class_ranks_order_light_moderate_severe() {
        assert!(class_rank("light") < class_rank("moderate"));
        assert!(class_rank("moderate") < class_rank("severe"));
        assert_eq!(class_rank("unknown"), None);
    }
}
