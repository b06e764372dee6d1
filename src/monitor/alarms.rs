//! Alarm rules of the monitoring history:
//!
//! 1. **Limit**: from the first `baseline_n` good (analysed) recordings of an axle — or of the
//!    whole line — each monitored indicator gets an upper limit median + k·MAD, the MAD scaled by
//!    1.4826 so that it estimates σ for normal data; k = 3.5 is Iglewicz & Hoaglin's (1993)
//!    outlier threshold for the modified z-score. Median and MAD ignore outliers in the baseline.
//!    A limit alarm is raised when a recording crosses the limit from below (once per crossing:
//!    a step change gives one alarm, not one per later recording); it re-arms when a recording
//!    falls back under the limit.
//! 2. **Class worsened**: a diagnosis whose wear class is worse than every earlier class of the
//!    axle (light < moderate < severe).
//! 3. **New order line**: a prominent line in an order spectrum (≥ `prominence` × the median of
//!    its one-order neighbourhood, and ≥ 10 % of the channel's strongest line) at an order where
//!    no baseline recording had one; one alarm per new order (whichever channels show it), once
//!    per axle.

use rusqlite::{OptionalExtension, Transaction, params};

use crate::dsp::order::OrderName;
use crate::features::{FeatureId, GearMetric};
use crate::ingest::ChannelKind;
use crate::monitor::FileOutcome;

/// Which recordings a limit is learned from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LimitScope {
    /// Each axle's own first recordings (an endurance bench).
    Axle,
    /// The first recordings of the whole line, applied to every axle (a production test line).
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
/// | `prominence` | 10 (20 dB) | a line stands this many times above the median of its ±0.5-order neighbourhood |
/// | `tolerance_orders` | 0.05 | a line within this many orders (or 1.5 bins, if wider) of a baseline line is not new |
/// | `min_order` | 0.5 | lines below this order are ignored (DC leakage) |
/// | `max_lines` | 40 | at most this many lines per channel are kept, strongest first |
/// | `relative_amplitude` | 0.1 | a new line must reach this fraction of the channel's strongest line (weak sidebands are not news) |
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrderLineOptions {
    /// Peak over neighbourhood median, dimensionless.
    pub prominence: f64,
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
            tolerance_orders: 0.05,
            min_order: 0.5,
            max_lines: 40,
            relative_amplitude: 0.1,
        }
    }
}

/// Alarm settings.
///
/// | field | default | purpose |
/// |---|---|---|
/// | `baseline_n` | 6 | good recordings a limit is learned from |
/// | `k` | 3.5 | limit = median + k · 1.4826 · MAD (Iglewicz & Hoaglin 1993) |
/// | `mad_floor_fraction` | 0.01 | the scaled MAD is at least this × abs(median), so a noise-free baseline does not alarm on rounding |
/// | `scope` | axle | learn per axle or per line |
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlarmOptions {
    /// Recordings in a baseline.
    pub baseline_n: usize,
    /// Multiplier of the scaled MAD.
    pub k: f64,
    /// Floor of the scaled MAD relative to the median.
    pub mad_floor_fraction: f64,
    /// Where limits come from.
    pub scope: LimitScope,
    /// Order-line detection.
    pub order_lines: OrderLineOptions,
}

impl Default for AlarmOptions {
    fn default() -> Self {
        AlarmOptions {
            baseline_n: 6,
            k: 3.5,
            mad_floor_fraction: 0.01,
            scope: LimitScope::Axle,
            order_lines: OrderLineOptions::default(),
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

/// What raised an alarm.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AlarmKind {
    /// An indicator crossed its learned limit.
    Limit,
    /// The wear class got worse.
    ClassWorsened,
    /// A new line appeared in an order spectrum.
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

/// One alarm.
#[derive(Debug, Clone, PartialEq)]
pub struct Alarm {
    /// Rule.
    pub kind: AlarmKind,
    /// Channel, for limit and order-line alarms.
    pub channel: Option<String>,
    /// Indicator name (limit) or `order_<order>` (order line).
    pub indicator: Option<String>,
    /// The recording's value (indicator value; order-line amplitude).
    pub value: Option<f64>,
    /// The limit crossed (limit alarms).
    pub limit: Option<f64>,
    /// One line for the log and the report.
    pub detail: String,
}

/// A robust upper limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobustLimit {
    /// Median of the baseline.
    pub median: f64,
    /// MAD × 1.4826, floored at `mad_floor_fraction` × abs(median).
    pub mad_scaled: f64,
    /// median + k · mad_scaled.
    pub limit: f64,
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
/// `floor_fraction` × abs(median); `None` without finite values.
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
    })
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

/// Evaluates the alarm rules for recording `rec_id` of axle `axle_id`, just inserted in `tx`
/// with its features and order lines: joins a baseline (learning the limits when it is full) or
/// checks the limits, order lines and class. Records alarms and alarm state in `tx`.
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
    let in_baseline: i64 = tx.query_row(
        "SELECT COUNT(*) FROM baselines WHERE scope = ?1 AND scope_key = ?2",
        params![scope, key],
        |r| r.get(0),
    )?;
    let n = opts.baseline_n.max(1) as i64;
    if in_baseline < n {
        tx.execute(
            "INSERT INTO baselines (scope, scope_key, recording_id) VALUES (?1, ?2, ?3)",
            params![scope, key, rec_id],
        )?;
        if in_baseline + 1 == n {
            learn_limits(tx, scope, key, rec_id, opts)?;
        }
    } else {
        check_limits(tx, scope, key, rec_id, axle_id, opts, &mut alarms)?;
        check_order_lines(tx, scope, key, rec_id, axle_id, out, opts, &mut alarms)?;
    }
    check_class(tx, rec_id, axle_id, out, &mut alarms)?;
    store_alarms(tx, rec_id, axle_id, alarms)
}

/// Records `alarms` of recording `rec_id` and hands them back.
fn store_alarms(
    tx: &Transaction,
    rec_id: i64,
    axle_id: i64,
    alarms: Vec<Alarm>,
) -> rusqlite::Result<Vec<Alarm>> {
    let mut ins = tx.prepare_cached(
        "INSERT INTO alarms (recording_id, axle_id, kind, channel, indicator, value, limit_value, detail)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)",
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
            a.detail
        ])?;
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
    scope: &str,
    key: i64,
    rec_id: i64,
    opts: &AlarmOptions,
) -> rusqlite::Result<()> {
    let mut st = tx.prepare(
        "SELECT c.name, c.kind, f.name, f.value FROM baselines b
         JOIN channels c ON c.recording_id = b.recording_id
         JOIN features f ON f.channel_id = c.id
         WHERE b.scope = ?1 AND b.scope_key = ?2
         ORDER BY c.name, f.name",
    )?;
    let rows = st.query_map(params![scope, key], |r| {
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
    let mut ins = tx.prepare_cached(
        "INSERT INTO limits (scope, scope_key, channel, indicator, median, mad, k, limit_value, n,
            learned_at_recording_id) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10)",
    )?;
    for ((ch, name), values) in groups {
        if let Some(l) = robust_limit(&values, opts.k, opts.mad_floor_fraction) {
            ins.execute(params![
                scope,
                key,
                ch,
                name,
                l.median,
                l.mad_scaled,
                opts.k,
                l.limit,
                values.len() as i64,
                rec_id
            ])?;
        }
    }
    Ok(())
}

fn check_limits(
    tx: &Transaction,
    scope: &str,
    key: i64,
    rec_id: i64,
    axle_id: i64,
    opts: &AlarmOptions,
    alarms: &mut Vec<Alarm>,
) -> rusqlite::Result<()> {
    let mut st = tx.prepare_cached(
        "SELECT l.channel, l.indicator, l.limit_value, l.median, f.value,
            COALESCE(s.active, 0)
         FROM limits l
         JOIN channels c ON c.recording_id = ?3 AND c.name = l.channel
         JOIN features f ON f.channel_id = c.id AND f.name = l.indicator
         LEFT JOIN alarm_state s ON s.scope = l.scope AND s.scope_key = l.scope_key
            AND s.axle_id = ?4 AND s.channel = l.channel AND s.indicator = l.indicator
         WHERE l.scope = ?1 AND l.scope_key = ?2",
    )?;
    let rows: Vec<(String, String, f64, f64, f64, bool)> = st
        .query_map(params![scope, key, rec_id, axle_id], |r| {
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
        "INSERT INTO alarm_state (scope, scope_key, axle_id, channel, indicator, active)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6)
         ON CONFLICT (scope, scope_key, axle_id, channel, indicator) DO UPDATE SET active = ?6",
    )?;
    for (ch, ind, limit, med, value, active) in rows {
        let above = value > limit;
        if above && !active {
            alarms.push(Alarm {
                kind: AlarmKind::Limit,
                channel: Some(ch.clone()),
                indicator: Some(ind.clone()),
                value: Some(value),
                limit: Some(limit),
                detail: format!(
                    "{ch} {ind} = {value:.4} above its limit {limit:.4} (baseline median {med:.4}, \
                     {} limit from {} recordings, k = {})",
                    scope, opts.baseline_n, opts.k
                ),
            });
        }
        if above != active {
            set.execute(params![scope, key, axle_id, ch, ind, above])?;
        }
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn check_order_lines(
    tx: &Transaction,
    scope: &str,
    key: i64,
    rec_id: i64,
    axle_id: i64,
    out: &FileOutcome,
    opts: &AlarmOptions,
    alarms: &mut Vec<Alarm>,
) -> rusqlite::Result<()> {
    let bin = out
        .analysis
        .order_spectra
        .first()
        .and_then(|s| Some(s.order.get(1)? - s.order.first()?))
        .unwrap_or(0.0);
    let tol = opts.order_lines.tolerance_orders.max(1.5 * bin);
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
         WHERE b.scope = ?1 AND b.scope_key = ?2 AND c.name = ?3
           AND o.order_re_pinion BETWEEN ?4 AND ?5 LIMIT 1",
    )?;
    let mut seen = tx.prepare_cached(
        "SELECT 1 FROM alarms WHERE axle_id = ?1 AND kind = 'new_order_line'
           AND CAST(substr(indicator, 7) AS REAL) BETWEEN ?2 AND ?3 LIMIT 1",
    )?;
    // Strongest line per channel: a new line must reach `relative_amplitude` of it.
    let mut strongest: std::collections::HashMap<String, f64> = Default::default();
    for (ch, _, amp, _) in &lines {
        let e = strongest.entry(ch.clone()).or_insert(0.0);
        *e = e.max(*amp);
    }
    let mut new_lines: Vec<(String, f64, f64, f64)> = Vec::new();
    for (ch, order, amp, prom) in lines {
        if prom < opts.order_lines.prominence
            || amp
                < opts.order_lines.relative_amplitude * strongest.get(&ch).copied().unwrap_or(0.0)
        {
            continue;
        }
        let known = base
            .query_row(
                params![scope, key, ch, order - tol, order + tol],
                |_| Ok(()),
            )
            .optional()?
            .is_some();
        if !known {
            new_lines.push((ch, order, amp, prom));
        }
    }
    // One alarm per new order (seen on one channel or several), once per axle.
    new_lines.sort_by(|a, b| a.1.total_cmp(&b.1));
    let mut groups: Vec<Vec<(String, f64, f64, f64)>> = Vec::new();
    for l in new_lines {
        match groups.last_mut() {
            Some(g) if (l.1 - g[0].1).abs() <= tol => g.push(l),
            _ => groups.push(vec![l]),
        }
    }
    for g in groups {
        let Some(top) = g.iter().max_by(|a, b| a.3.total_cmp(&b.3)) else {
            continue;
        };
        let order = top.1;
        let already = seen
            .query_row(params![axle_id, order - tol, order + tol], |_| Ok(()))
            .optional()?
            .is_some();
        if already {
            continue;
        }
        let chans = once_each(g.iter().map(|l| l.0.as_str()));
        alarms.push(Alarm {
            kind: AlarmKind::NewOrderLine,
            channel: Some(top.0.clone()),
            indicator: Some(format!("order_{order:.3}")),
            value: Some(top.2),
            limit: None,
            detail: format!(
                "new line at order {order:.3} re pinion on {} (strongest on {}: amplitude {:.4}, {:.0} dB above its neighbourhood); \
                 no {scope} baseline recording had a line within ±{tol:.3} orders",
                chans.join(", "),
                top.0,
                top.2,
                20.0 * top.3.log10()
            ),
        });
    }
    Ok(())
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
    fn class_ranks_order_light_moderate_severe() {
        assert!(class_rank("light") < class_rank("moderate"));
        assert!(class_rank("moderate") < class_rank("severe"));
        assert_eq!(class_rank("unknown"), None);
    }
}
