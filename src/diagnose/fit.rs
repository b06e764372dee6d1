//! The fit check, before any probability: is the recording inside what the signature library can
//! produce? A recording the model does not explain gets no class probabilities and no bound; it
//! is told which features and channels deviate, by how much, and what that likely means.
//!
//! Two tests, each against the library itself:
//! - **Distance.** The recording's squared standardized distance to its nearest wear level,
//!   summed over the compared segments, against the same distance of the library's own signatures
//!   with their draw left out (each a fresh axle the library has not seen). Those reference
//!   distances are fitted by a scaled χ² (Satterthwaite: mean and variance matched, so
//!   the effective number of features ν = 2m²/v comes from the library, not from the feature
//!   count), and the recording's p-value is its upper tail. Each segment is checked the same way,
//!   at the threshold divided by the number of segments.
//! - **Levels.** The accelerometers' RMS levels (ln) and their ratios to the first
//!   accelerometer, against the range the library's draws span (housing gains, sensor spread,
//!   wear): a channel more than [`LEVEL_MARGIN`] outside it reads wrong — a sensitivity or unit
//!   error, a swapped or misplaced channel — since the comparator's own features are
//!   transfer-invariant and cannot see it.
//! - **Reach.** Each compared feature against the range of every signature of the library: one
//!   more than [`RANGE_MARGIN_SPREADS`] spreads outside it is a feature no axle of the library
//!   produces (a swapped or misplaced channel moves single features out of reach while the
//!   summed distance stays typical).

use serde::Serialize;
use statrs::distribution::{ChiSquared, ContinuousCDF};

use crate::diagnose::{FeatureVector, Library, Measured};

/// A recording whose distance has an upper-tail p-value below this is not explained.
pub const FIT_P_MIN: f64 = 1e-3;
/// A level (or level ratio) this far outside the library's range is not explained: a factor 2.5.
/// Held-out axles (their own stiffness, damping, errors and housing, none of the library's draws)
/// reach up to 2.2× outside it (ln 0.79, 48 recordings of `examples/validate_diagnosis.rs`); one
/// accelerometer read 10× high lands 3.1× outside.
pub const LEVEL_MARGIN: f64 = 0.916_290_731_874_155; // ln 2.5
/// Swapped channels: the recording's accelerometers are not explained when assigning them to the
/// library's channels in another order brings their summed distance below this share of the
/// distance as mapped.
pub const SWAP_SHARE: f64 = 0.5;
/// A compared feature this many spreads outside the range of every signature of the library is
/// listed as out of reach. It does not decide the check alone: held-out axles put single features
/// up to 12.8 spreads outside the library's range (median 2.5) while their distance is typical.
pub const RANGE_MARGIN_SPREADS: f64 = 2.0;
/// Deviating features named.
const WORST: usize = 6;

/// A feature or level of the recording against the library.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Deviation {
    /// Segment index.
    pub segment: usize,
    /// The accelerometer it belongs to.
    pub channel: String,
    /// The feature (`<channel>.<feature>`, natural-log units), or `<channel>.level` (ln RMS in the
    /// channel's unit) and `<channel>.level/<first channel>.level`.
    pub feature: String,
    /// The recording's value.
    pub measured: f64,
    /// Lowest value over the library's signatures.
    pub library_low: f64,
    /// Highest value over the library's signatures.
    pub library_high: f64,
    /// (measured − the nearest level's mean) / the feature's spread; for levels, the distance
    /// outside the library's range in ln units (0 inside).
    pub deviation: f64,
}

/// Accelerometers that look like other positions than the channel map says.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ChannelSwap {
    /// Pairs (recording channel, the library channel it looks like).
    pub looks_like: Vec<(String, String)>,
    /// Summed squared distance of the per-channel features as mapped.
    pub distance_as_mapped: f64,
    /// The same with the channels reassigned.
    pub distance_reassigned: f64,
}

/// The distance test of one segment.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SegmentFit {
    /// Segment index.
    pub index: usize,
    /// Squared standardized distance to the nearest wear level.
    pub distance2: f64,
    /// Median of the library's own left-out distances.
    pub reference_median: f64,
    /// Upper-tail p-value of `distance2` under the fitted scaled χ².
    pub p_value: f64,
}

/// The fit check of a recording against its library.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FitCheck {
    /// True when the library can produce the recording: the distance's p-value is at least
    /// `threshold` (each segment's at least `threshold / segments`) and no level is outside.
    pub explained: bool,
    /// Summed squared distance of the compared segments to their nearest wear level.
    pub statistic: f64,
    /// Its upper-tail p-value.
    pub p_value: f64,
    /// The p-value below which a recording is not explained ([`FIT_P_MIN`]).
    pub threshold: f64,
    /// Effective number of features ν of the fitted scaled χ² (c·χ²_ν).
    pub effective_features: f64,
    /// Scale c of the fitted scaled χ².
    pub scale: f64,
    /// Number of left-out signatures the reference was fitted on.
    pub reference_signatures: usize,
    /// Largest left-out distance of the library's own signatures.
    pub reference_max: f64,
    /// Per-segment distance tests.
    pub segments: Vec<SegmentFit>,
    /// The features that deviate most from the nearest wear level.
    pub worst_features: Vec<Deviation>,
    /// Levels outside the library's range by more than [`LEVEL_MARGIN`].
    pub level_excursions: Vec<Deviation>,
    /// Compared features outside the range of every signature by more than
    /// [`RANGE_MARGIN_SPREADS`] spreads (`deviation` in spreads beyond the range).
    pub range_excursions: Vec<Deviation>,
    /// The largest distance of a compared feature outside the library's range, in spreads.
    pub range_excursion_max: f64,
    /// The largest distance of a level (or level ratio) outside the library's range, ln units.
    pub level_excursion_max: f64,
    /// The accelerometers look swapped: each recording channel's features sit nearer another
    /// library channel's (`None` when the channel map's order fits best).
    pub swapped_channels: Option<ChannelSwap>,
    /// The best reassignment's per-channel distance over the distance as mapped (1 when the
    /// channel map's order fits best; below [`SWAP_SHARE`] the channels look swapped).
    pub reassignment_share: f64,
    /// What the deviations likely mean (empty when explained).
    pub likely_causes: Vec<String>,
}

/// One compared segment, as the fit check needs it.
pub(super) struct FitInput<'a> {
    /// Segment index.
    pub(super) seg: usize,
    /// Compared feature names.
    pub(super) names: &'a [String],
    /// The recording's values of them.
    pub(super) x: &'a [f64],
    /// Squared distance of the recording to each wear level.
    pub(super) distance2: &'a [f64],
    /// Untempered left-out log-likelihood `ll[r][g_true][g]` (−½ d²) of the library.
    pub(super) loo_ll: &'a [Vec<Vec<f64>>],
    /// Means per wear level, `[g][j]`.
    pub(super) means: Vec<Vec<f64>>,
    /// Spread per feature.
    pub(super) spread: &'a [f64],
}

/// Nearest-level distance of each left-out signature, in `(r, g_true)` order.
fn reference_distances(loo_ll: &[Vec<Vec<f64>>]) -> Vec<f64> {
    loo_ll
        .iter()
        .flat_map(|per_true| {
            per_true
                .iter()
                .map(|ll| ll.iter().map(|l| -2.0 * l).fold(f64::INFINITY, f64::min))
        })
        .collect()
}

/// Upper-tail p-value of `d` under the scaled χ² whose mean and variance are those of `reference`;
/// returns (p, ν, c).
fn scaled_chi2_p(d: f64, reference: &[f64]) -> (f64, f64, f64) {
    let n = reference.len() as f64;
    if reference.is_empty() {
        return (1.0, 0.0, 0.0);
    }
    let m = reference.iter().sum::<f64>() / n;
    let v = reference.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    if !(m > 0.0 && v > 0.0) {
        return (if d <= m { 1.0 } else { 0.0 }, 0.0, 0.0);
    }
    let nu = 2.0 * m * m / v;
    let c = v / (2.0 * m);
    let p = ChiSquared::new(nu).map_or(if d <= m { 1.0 } else { 0.0 }, |chi| chi.sf(d / c));
    (p, nu, c)
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    match s.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => s[n / 2],
        n => 0.5 * (s[n / 2 - 1] + s[n / 2]),
    }
}

fn argmin(v: &[f64]) -> usize {
    v.iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .map_or(0, |(i, _)| i)
}

fn channel_of(feature: &str) -> String {
    feature.split('.').next().unwrap_or(feature).to_string()
}

/// Range of feature `name` over every signature's segment `seg`.
fn library_range(
    lib: &Library,
    seg: usize,
    get: impl Fn(&FeatureVector) -> Option<f64>,
) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for s in &lib.signatures {
        if let Some(v) = s.segments.get(seg).and_then(|x| get(&x.features)) {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    (lo, hi)
}

/// The fit check of the compared segments `inputs` of `measured` against `lib`.
pub(super) fn fit_check(inputs: &[FitInput<'_>], measured: &Measured, lib: &Library) -> FitCheck {
    let mut statistic = 0.0;
    let mut combined_ref: Vec<f64> = Vec::new();
    let mut segments = Vec::new();
    let mut worst: Vec<Deviation> = Vec::new();
    let mut range_excursions: Vec<Deviation> = Vec::new();
    let mut range_excursion_max = 0.0f64;
    let n_seg = inputs.len().max(1) as f64;
    let mut segments_ok = true;
    for inp in inputs {
        let g = argmin(inp.distance2);
        let d = inp.distance2[g];
        statistic += d;
        let reference = reference_distances(inp.loo_ll);
        if combined_ref.is_empty() {
            combined_ref = reference.clone();
        } else {
            for (a, b) in combined_ref.iter_mut().zip(&reference) {
                *a += b;
            }
        }
        let (p, _, _) = scaled_chi2_p(d, &reference);
        segments_ok &= p >= FIT_P_MIN / n_seg;
        segments.push(SegmentFit {
            index: inp.seg,
            distance2: d,
            reference_median: median(&reference),
            p_value: p,
        });
        for (j, name) in inp.names.iter().enumerate() {
            let z = (inp.x[j] - inp.means[g][j]) / inp.spread[j];
            let (lo, hi) = library_range(lib, inp.seg, |f| f.get(name).copied());
            let beyond = (lo - inp.x[j]).max(inp.x[j] - hi).max(0.0) / inp.spread[j];
            range_excursion_max = range_excursion_max.max(beyond);
            let dev = Deviation {
                segment: inp.seg,
                channel: channel_of(name),
                feature: name.clone(),
                measured: inp.x[j],
                library_low: lo,
                library_high: hi,
                deviation: z,
            };
            if beyond > RANGE_MARGIN_SPREADS {
                range_excursions.push(Deviation {
                    deviation: if inp.x[j] > hi { beyond } else { -beyond },
                    ..dev.clone()
                });
            }
            worst.push(dev);
        }
    }
    worst.sort_by(|a, b| b.deviation.abs().total_cmp(&a.deviation.abs()));
    worst.truncate(WORST);
    let (p_value, nu, c) = scaled_chi2_p(statistic, &combined_ref);
    let (mut level_excursions, level_excursion_max) = level_excursions(measured, lib);
    level_excursions.sort_by(|a, b| b.deviation.abs().total_cmp(&a.deviation.abs()));
    range_excursions.sort_by(|a, b| b.deviation.abs().total_cmp(&a.deviation.abs()));
    let (swapped_channels, reassignment_share) = channel_swap(inputs);
    let explained = p_value >= FIT_P_MIN
        && segments_ok
        && level_excursions.is_empty()
        && swapped_channels.is_none();
    let mut check = FitCheck {
        explained,
        statistic,
        p_value,
        threshold: FIT_P_MIN,
        effective_features: nu,
        scale: c,
        reference_signatures: combined_ref.len(),
        reference_max: combined_ref.iter().copied().fold(0.0, f64::max),
        segments,
        worst_features: worst,
        level_excursions,
        range_excursions,
        range_excursion_max,
        level_excursion_max,
        swapped_channels,
        reassignment_share,
        likely_causes: Vec::new(),
    };
    if !check.explained {
        check.likely_causes = likely_causes(&check, measured);
    }
    check
}

/// Every ordering of the accelerometers: the one whose per-channel features sit nearest the
/// library's channels (at each segment's nearest level, diagonal distance), when it is not the
/// channel map's and brings the distance below [`SWAP_SHARE`] of it.
fn channel_swap(inputs: &[FitInput<'_>]) -> (Option<ChannelSwap>, f64) {
    let mut channels: Vec<String> = inputs
        .iter()
        .flat_map(|i| i.names.iter().map(|n| channel_of(n)))
        .collect();
    channels.sort();
    channels.dedup();
    let n = channels.len();
    if !(2..=4).contains(&n) {
        return (None, 1.0);
    }
    // cost[a][b]: recording channel a's features against library channel b's.
    let mut cost = vec![vec![0.0f64; n]; n];
    for inp in inputs {
        let g = argmin(inp.distance2);
        for (j, name) in inp.names.iter().enumerate() {
            let Some((ch, rest)) = name.split_once('.') else {
                continue;
            };
            let Some(a) = channels.iter().position(|c| c == ch) else {
                continue;
            };
            for (b, other) in channels.iter().enumerate() {
                let key = format!("{other}.{rest}");
                if let Some(k) = inp.names.iter().position(|m| *m == key) {
                    cost[a][b] += ((inp.x[j] - inp.means[g][k]) / inp.spread[k]).powi(2);
                } else {
                    cost[a][b] += f64::INFINITY;
                }
            }
        }
    }
    let identity: f64 = (0..n).map(|a| cost[a][a]).sum();
    let mut best: Option<(f64, Vec<usize>)> = None;
    permutations(n, &mut |perm| {
        let d: f64 = perm.iter().enumerate().map(|(a, &b)| cost[a][b]).sum();
        if best.as_ref().is_none_or(|(bd, _)| d < *bd) {
            best = Some((d, perm.to_vec()));
        }
    });
    let Some((d, perm)) = best else {
        return (None, 1.0);
    };
    let share = if identity > 0.0 { d / identity } else { 1.0 };
    let moved = perm.iter().enumerate().any(|(a, &b)| a != b);
    let swap = (moved && d.is_finite() && d < SWAP_SHARE * identity).then(|| ChannelSwap {
        looks_like: perm
            .iter()
            .enumerate()
            .filter(|(a, b)| a != *b)
            .map(|(a, &b)| (channels[a].clone(), channels[b].clone()))
            .collect(),
        distance_as_mapped: identity,
        distance_reassigned: d,
    });
    (swap, share)
}

/// Calls `f` with every permutation of 0..n (Heap's algorithm).
fn permutations(n: usize, f: &mut impl FnMut(&[usize])) {
    fn heap(k: usize, a: &mut Vec<usize>, f: &mut impl FnMut(&[usize])) {
        if k <= 1 {
            f(a);
            return;
        }
        for i in 0..k {
            heap(k - 1, a, f);
            let j = if k % 2 == 0 { i } else { 0 };
            a.swap(j, k - 1);
        }
    }
    let mut a: Vec<usize> = (0..n).collect();
    heap(n, &mut a, f);
}

/// Accelerometer levels (ln RMS) and level ratios outside the library's range by more than
/// [`LEVEL_MARGIN`].
fn level_excursions(measured: &Measured, lib: &Library) -> (Vec<Deviation>, f64) {
    let mut out = Vec::new();
    let mut largest = 0.0f64;
    for (i, m) in measured.segments.iter().enumerate() {
        let Some(first) = m.rms.keys().next().cloned() else {
            continue;
        };
        let first_ln = m.rms.get(&first).filter(|r| **r > 0.0).map(|r| r.ln());
        for (ch, rms) in &m.rms {
            if *rms <= 0.0 {
                continue;
            }
            let level = rms.ln();
            let mut checks = vec![(format!("{ch}.level"), level, None)];
            if ch != &first
                && let Some(f) = first_ln
            {
                checks.push((
                    format!("{ch}.level/{first}.level"),
                    level - f,
                    Some(first.clone()),
                ));
            }
            for (name, value, over) in checks {
                let (lo, hi) = level_range(lib, i, ch, over.as_deref());
                if !(lo.is_finite() && hi.is_finite()) {
                    continue;
                }
                let outside = (lo - value).max(value - hi).max(0.0);
                largest = largest.max(outside);
                if outside > LEVEL_MARGIN {
                    out.push(Deviation {
                        segment: i,
                        channel: ch.clone(),
                        feature: name,
                        measured: value,
                        library_low: lo,
                        library_high: hi,
                        deviation: if value > hi { outside } else { -outside },
                    });
                }
            }
        }
    }
    (out, largest)
}

/// Range over the library's signatures of channel `ch`'s ln level in segment `seg` (over `over`'s
/// level when given).
fn level_range(lib: &Library, seg: usize, ch: &str, over: Option<&str>) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for s in &lib.signatures {
        let Some(levels) = s.segments.get(seg).map(|x| &x.levels_ln) else {
            continue;
        };
        let Some(v) = levels.get(ch) else { continue };
        let v = match over {
            Some(o) => match levels.get(o) {
                Some(w) => v - w,
                None => continue,
            },
            None => *v,
        };
        lo = lo.min(v);
        hi = hi.max(v);
    }
    (lo, hi)
}

/// The channels of `devs`, sorted, each once.
fn channels_of(devs: &[Deviation]) -> Vec<String> {
    let mut out: Vec<String> = devs.iter().map(|d| d.channel.clone()).collect();
    out.sort();
    out.dedup();
    out
}

/// What a failed fit check likely means, most specific first.
fn likely_causes(check: &FitCheck, measured: &Measured) -> Vec<String> {
    let mut causes = Vec::new();
    let channels: Vec<&String> = measured
        .segments
        .first()
        .map(|s| s.rms.keys().collect())
        .unwrap_or_default();
    let off = channels_of(&check.level_excursions);
    if !off.is_empty() {
        let all_up = check.level_excursions.iter().all(|d| d.deviation > 0.0);
        let all_down = check.level_excursions.iter().all(|d| d.deviation < 0.0);
        let factor = check
            .level_excursions
            .iter()
            .map(|d| d.deviation.abs().exp())
            .fold(1.0, f64::max);
        if off.len() == channels.len() && (all_up || all_down) {
            causes.push(format!(
                "every accelerometer reads at least {factor:.1}× {} the levels the model gives here: \
                 a common sensitivity or unit error in the channel map, or a housing and transfer \
                 path other than the model's",
                if all_up { "above" } else { "below" }
            ));
        } else {
            causes.push(format!(
                "{} read{} outside the level range the model gives (up to {factor:.1}× beyond it): \
                 a wrong sensitivity in the channel map, or channels swapped or on other positions",
                off.join(", "),
                if off.len() == 1 { "s" } else { "" }
            ));
        }
    }
    if let Some(sw) = &check.swapped_channels {
        causes.push(format!(
            "the accelerometers look swapped in the channel map: {} (their features sit {:.1}× \
             nearer the model that way)",
            sw.looks_like
                .iter()
                .map(|(a, b)| format!("{a} reads like {b}"))
                .collect::<Vec<_>>()
                .join(", "),
            sw.distance_as_mapped / sw.distance_reassigned.max(f64::MIN_POSITIVE)
        ));
    }
    let distance_off = check.p_value < check.threshold
        || check.segments.iter().any(|s| s.p_value < check.threshold);
    if distance_off {
        let out_of_reach = channels_of(&check.range_excursions);
        if !out_of_reach.is_empty() {
            causes.push(format!(
                "{} show{} features no signature reaches ({})",
                out_of_reach.join(", "),
                if out_of_reach.len() == 1 { "s" } else { "" },
                check
                    .range_excursions
                    .iter()
                    .take(3)
                    .map(|d| format!("{} {:+.1} spreads", d.feature, d.deviation))
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
        let mesh_low = check
            .worst_features
            .iter()
            .filter(|d| d.feature.contains(".mesh_") && d.deviation < 0.0)
            .count();
        if mesh_low * 2 >= check.worst_features.len().max(1) {
            causes.push(
                "the mesh lines are weaker than any signature: check the gear pair (the model's \
                 pinion teeth), the speed source and the tacho's pulses per revolution"
                    .into(),
            );
        }
        let mut by_channel: Vec<(String, f64)> = Vec::new();
        for d in &check.worst_features {
            match by_channel.iter_mut().find(|(c, _)| *c == d.channel) {
                Some((_, s)) => *s += d.deviation * d.deviation,
                None => by_channel.push((d.channel.clone(), d.deviation * d.deviation)),
            }
        }
        let total: f64 = by_channel.iter().map(|(_, s)| s).sum();
        by_channel.sort_by(|a, b| b.1.total_cmp(&a.1));
        if let Some((ch, s)) = by_channel.first()
            && channels.len() > 1
            && *s > 0.6 * total
        {
            causes.push(format!(
                "{ch} deviates most: a sensor on another position, a swapped channel, or a fault \
                 near it that the model does not contain"
            ));
        }
        causes.push(
            "a fault or a transfer path the model does not contain (e.g. a cracked or pitted \
             tooth, bearing damage, another housing), or a recording of another machine"
                .into(),
        );
    }
    causes
}
