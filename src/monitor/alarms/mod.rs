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

use crate::dsp::order::OrderName;
use crate::features::{FeatureId, GearMetric, Kinematics, OperatingPointFeatures, TorqueFeatures};
use crate::ingest::ChannelKind;
use crate::monitor::FileOutcome;
use crate::monitor::store::sql::{DbResult, Sql, Value, vals};

mod limits;
mod lines;
mod operating_point;

pub use limits::*;
pub use lines::*;
pub use operating_point::*;

/// The columns of an `alarm_items` row, in the order its writers (the alarm rules and the
/// history import) give them.
pub(crate) const ALARM_ITEM_COLUMNS: [&str; 7] = [
    "alarm_id",
    "channel",
    "indicator",
    "order_re_pinion",
    "family",
    "value",
    "limit_value",
];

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

/// Rank of a wear class name (light 0, moderate 1, severe 2).
pub fn class_rank(class: &str) -> Option<u8> {
    match class {
        "light" => Some(0),
        "moderate" => Some(1),
        "severe" => Some(2),
        _ => None,
    }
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
/// [`crate::monitor::store::sql::DbError`] (the caller's transaction is then rolled back).
pub fn evaluate(
    tx: &mut dyn Sql,
    rec_id: i64,
    axle_id: i64,
    out: &FileOutcome,
    opts: &AlarmOptions,
) -> DbResult<Vec<Alarm>> {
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
        vals![op_id, rec_id],
    )?;
    let in_baseline: i64 = tx
        .query_one(
            "SELECT COUNT(*) FROM baselines WHERE operating_point_id = ?1",
            vals![op_id],
        )?
        .get(0)?;
    let n = opts.baseline_n.max(1) as i64;
    if in_baseline < n {
        tx.execute(
            "INSERT INTO baselines (operating_point_id, scope, scope_key, recording_id)
             VALUES (?1, ?2, ?3, ?4)",
            vals![op_id, scope, key, rec_id],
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
    tx: &mut dyn Sql,
    rec_id: i64,
    axle_id: i64,
    alarms: Vec<Alarm>,
) -> DbResult<Vec<Alarm>> {
    for a in &alarms {
        let id = tx.insert_id(
            "INSERT INTO alarms (recording_id, axle_id, kind, channel, indicator, value,
                limit_value, detail, operating_point_id)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9)
             RETURNING id",
            vals![
                rec_id,
                axle_id,
                a.kind.as_str(),
                a.channel.as_deref(),
                a.indicator.as_deref(),
                a.value,
                a.limit,
                a.detail.as_str(),
                a.operating_point,
            ],
        )?;
        let mut items = Vec::with_capacity(7 * a.items.len());
        for i in &a.items {
            items.extend([
                Value::Int(id),
                Value::from(&i.channel),
                Value::from(&i.indicator),
                Value::from(i.order),
                Value::from(&i.family),
                Value::Real(i.value),
                Value::from(i.limit),
            ]);
        }
        tx.insert_rows("alarm_items", &ALARM_ITEM_COLUMNS, &items)?;
    }
    Ok(alarms)
}

fn monitored(kind: &str, indicator: &str) -> bool {
    LIMIT_INDICATORS
        .iter()
        .any(|(k, ids)| k.as_str() == kind && ids.iter().any(|id| id.key() == indicator))
}

fn learn_limits(
    tx: &mut dyn Sql,
    op_id: i64,
    scope: &str,
    key: i64,
    rec_id: i64,
    opts: &AlarmOptions,
) -> DbResult<()> {
    // In baseline order within each group: the median does not depend on it, but the order
    // of the values is the same in both backends.
    let rows = tx.query(
        "SELECT c.name, c.kind, f.name, f.value FROM baselines b
         JOIN channels c ON c.recording_id = b.recording_id
         JOIN features f ON f.channel_id = c.id
         WHERE b.operating_point_id = ?1
         ORDER BY c.name, f.name, b.recording_id",
        vals![op_id],
    )?;
    let mut groups: std::collections::BTreeMap<(String, String), Vec<f64>> = Default::default();
    for r in rows {
        let (ch, kind, name, v): (String, String, String, f64) =
            (r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?);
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
            tx.execute(
                "INSERT INTO limits (operating_point_id, scope, scope_key, channel, indicator,
                    median, mad, k, limit_value, n, learned_at_recording_id, scale)
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12)",
                vals![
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
                ],
            )?;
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
    tx: &mut dyn Sql,
    judged: &Judged,
    rec_id: i64,
    axle_id: i64,
    opts: &AlarmOptions,
    alarms: &mut Vec<Alarm>,
) -> DbResult<()> {
    let rows = tx.query(
        "SELECT l.channel, l.indicator, l.limit_value, l.median, f.value, COALESCE(s.active, 0)
         FROM limits l
         JOIN channels c ON c.recording_id = ?2 AND c.name = l.channel
         JOIN features f ON f.channel_id = c.id AND f.name = l.indicator
         LEFT JOIN alarm_state s ON s.operating_point_id = l.operating_point_id
            AND s.axle_id = ?3 AND s.channel = l.channel AND s.indicator = l.indicator
         WHERE l.operating_point_id = ?1
         ORDER BY l.channel, l.indicator",
        vals![judged.op_id, rec_id, axle_id],
    )?;
    let rows: Vec<(String, String, f64, f64, f64, bool)> = rows
        .iter()
        .map(|r| {
            Ok((
                r.get(0)?,
                r.get(1)?,
                r.get(2)?,
                r.get(3)?,
                r.get(4)?,
                r.get(5)?,
            ))
        })
        .collect::<DbResult<_>>()?;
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
            tx.execute(
                "INSERT INTO alarm_state (operating_point_id, axle_id, channel, indicator, active)
                 VALUES (?1, ?2, ?3, ?4, ?5)
                 ON CONFLICT (operating_point_id, axle_id, channel, indicator)
                 DO UPDATE SET active = ?5",
                vals![judged.op_id, axle_id, ch.as_str(), ind.as_str(), still],
            )?;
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
    tx: &mut dyn Sql,
    judged: &Judged,
    rec_id: i64,
    axle_id: i64,
    out: &FileOutcome,
    opts: &AlarmOptions,
    alarms: &mut Vec<Alarm>,
) -> DbResult<()> {
    let lo = &opts.order_lines;
    let bin = out
        .analysis
        .order_spectra
        .first()
        .and_then(|s| Some(s.order.get(1)? - s.order.first()?))
        .unwrap_or(0.0);
    let tol = lo.tolerance_orders.max(1.5 * bin);
    let kin = out.analysis.features.kinematics;
    // Channel by channel, each in the order its lines were stored: the grouping below keeps
    // the first of equal orders, so both backends must hand the lines over alike.
    let lines: Vec<(String, f64, f64, f64)> = tx
        .query(
            "SELECT c.name, o.order_re_pinion, o.amplitude, o.prominence FROM order_lines o
             JOIN channels c ON c.id = o.channel_id WHERE c.recording_id = ?1
             ORDER BY c.name, o.rowid",
            vals![rec_id],
        )?
        .iter()
        .map(|r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?)))
        .collect::<DbResult<_>>()?;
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
        let known = tx
            .query_opt(
                "SELECT 1 FROM baselines b JOIN channels c ON c.recording_id = b.recording_id
                 JOIN order_lines o ON o.channel_id = c.id
                 WHERE b.operating_point_id = ?1 AND c.name = ?2
                   AND o.order_re_pinion BETWEEN ?3 AND ?4 LIMIT 1",
                vals![judged.op_id, ch.as_str(), order - tol, order + tol],
            )?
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
        let already = tx
            .query_opt(
                "SELECT 1 FROM alarm_items i JOIN alarms a ON a.id = i.alarm_id
                 WHERE a.axle_id = ?1 AND a.kind = 'new_order_line'
                   AND i.order_re_pinion BETWEEN ?2 AND ?3 LIMIT 1",
                vals![axle_id, order - tol, order + tol],
            )?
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
    tx: &mut dyn Sql,
    rec_id: i64,
    axle_id: i64,
    channels: &[&str],
    order: f64,
    tol: f64,
) -> DbResult<bool> {
    let want = PERSISTENT_LINE_RECORDINGS.saturating_sub(1);
    let ids: Vec<i64> = tx
        .query(
            "SELECT r.id FROM recordings r
         WHERE r.axle_id = ?1 AND r.id != ?2 AND r.status = 'ok' AND r.speed_rpm_mean > 0
           AND (r.speed_rpm_max - r.speed_rpm_min) / r.speed_rpm_mean <= ?3
           AND r.recorded_at_unix_s <= (SELECT recorded_at_unix_s FROM recordings WHERE id = ?2)
         ORDER BY r.recorded_at_unix_s DESC, r.id DESC LIMIT ?4",
            vals![
                axle_id,
                rec_id,
                crate::features::RUNUP_SPEED_VARIATION,
                want as i64
            ],
        )?
        .iter()
        .map(|r| r.get(0))
        .collect::<DbResult<_>>()?;
    if ids.len() < want {
        return Ok(false);
    }
    for id in ids {
        let mut found = false;
        for ch in channels {
            if tx
                .query_opt(
                    "SELECT 1 FROM order_lines o JOIN channels c ON c.id = o.channel_id
                     WHERE c.recording_id = ?1 AND c.name = ?2
                       AND o.order_re_pinion BETWEEN ?3 AND ?4
                     LIMIT 1",
                    vals![id, *ch, order - tol, order + tol],
                )?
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
    tx: &mut dyn Sql,
    rec_id: i64,
    axle_id: i64,
    out: &FileOutcome,
    alarms: &mut Vec<Alarm>,
) -> DbResult<()> {
    let Some(class) = out.diagnosis.as_ref().and_then(|d| d.class.as_deref()) else {
        return Ok(());
    };
    let Some(rank) = class_rank(class) else {
        return Ok(());
    };
    let worst: Option<(i64, String)> = tx
        .query_opt(
            "SELECT CASE d.class WHEN 'light' THEN 0 WHEN 'moderate' THEN 1 ELSE 2 END AS r, d.class
             FROM diagnoses d JOIN recordings r ON r.id = d.recording_id
             WHERE r.axle_id = ?1 AND r.id != ?2 AND d.class IS NOT NULL
             ORDER BY r DESC LIMIT 1",
            vals![axle_id, rec_id],
        )?
        .map(|r| Ok::<_, crate::monitor::store::sql::DbError>((r.get(0)?, r.get(1)?)))
        .transpose()?;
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
mod tests;
