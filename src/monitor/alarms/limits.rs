//! Robust limits learned from a baseline: median, scaled MAD with its small-sample factor, on
//! the logarithm where an indicator is judged so.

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
pub(super) fn domain(values: &[f64], log: bool) -> (Vec<f64>, bool) {
    let finite: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if log && !finite.is_empty() && finite.iter().all(|&x| x > 0.0) {
        (finite.iter().map(|x| x.ln()).collect(), true)
    } else {
        (finite, false)
    }
}
