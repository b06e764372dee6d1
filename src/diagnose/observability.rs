//! Observability, measured on the library itself: leave-one-draw-out classification of its own
//! signatures, the likelihood scale that calibrates the class probabilities, and which class pairs
//! a segment (or the segments combined) can tell apart. Memoized per library segment.

use super::posterior::class_index;
use super::posterior::class_mass;
use super::posterior::normalize;
use super::result::PairObservability;
use super::segment_stats::SegmentStats;
use super::segment_stats::Tuning;
use super::segment_stats::segment_stats;
use crate::diagnose::{FeatureVector, Library};
use crate::model::wear::WearClass;

/// Leave-one-draw-out comparisons of the library's own signatures for one segment.
#[derive(Clone)]
pub(super) struct LooSegment {
    /// Untempered log-likelihood `ll[r][g_true][g]` of signature (g_true, r) at level g, with
    /// draw r left out of the means, spreads and correlation.
    pub(super) ll: Vec<Vec<Vec<f64>>>,
    /// Variance inflation: mean squared distance of a left-out draw to its own level over the
    /// number of features (≥ 1). Dividing the log-likelihood by it makes a fresh draw's distance
    /// to its true level typical, which the few draws alone would understate.
    pub(super) temperature: f64,
}

/// The memo key of a library segment's statistics: library, segment, compared feature set and
/// tuning. Those fix the statistics, and a monitor meets the same ones for every recording of a
/// test cycle.
fn stats_memo_key(
    lib: &Library,
    seg: usize,
    measured: Option<&FeatureVector>,
    tuning: &Tuning,
) -> Option<String> {
    let names: Vec<&str> = lib
        .get(0, 0)
        .segments
        .get(seg)?
        .features
        .keys()
        .filter(|k| measured.is_none_or(|m| m.contains_key(*k)))
        .map(String::as_str)
        .collect();
    Some(format!(
        "{}/{}/{:016x}/{}/{}",
        lib.key.digest(),
        seg,
        crate::hash::fnv1a64(names.join("|").as_bytes()),
        tuning.floor,
        tuning.shrinkage
    ))
}

/// Results already computed in this process, by [`stats_memo_key`].
struct Memo<T>(std::sync::OnceLock<std::sync::Mutex<std::collections::HashMap<String, T>>>);

impl<T: Clone> Memo<T> {
    pub(super) const fn new() -> Self {
        Memo(std::sync::OnceLock::new())
    }

    pub(super) fn get_or(
        &self,
        key: Option<String>,
        make: impl FnOnce() -> Option<T>,
    ) -> Option<T> {
        let map = self.0.get_or_init(Default::default);
        if let Some(k) = &key
            && let Some(hit) = map.lock().ok().and_then(|m| m.get(k).cloned())
        {
            return Some(hit);
        }
        let out = make()?;
        if let (Some(k), Ok(mut m)) = (key, map.lock()) {
            m.insert(k, out.clone());
        }
        Some(out)
    }
}

static LOO_MEMO: Memo<LooSegment> = Memo::new();
static STATS_MEMO: Memo<std::sync::Arc<SegmentStats>> = Memo::new();

/// The statistics of a library segment with every draw and, when there are any, its
/// leave-one-draw-out results; both memoized under one [`stats_memo_key`].
pub(super) fn segment_memo(
    lib: &Library,
    seg: usize,
    measured: Option<&FeatureVector>,
    tuning: &Tuning,
) -> (Option<std::sync::Arc<SegmentStats>>, Option<LooSegment>) {
    let key = stats_memo_key(lib, seg, measured, tuning);
    let stats = STATS_MEMO.get_or(key.clone(), || {
        segment_stats(lib, seg, measured, tuning, None).map(std::sync::Arc::new)
    });
    let loo = stats
        .as_ref()
        .and_then(|_| LOO_MEMO.get_or(key, || loo_segment_uncached(lib, seg, measured, tuning)));
    (stats, loo)
}

fn loo_segment_uncached(
    lib: &Library,
    seg: usize,
    measured: Option<&FeatureVector>,
    tuning: &Tuning,
) -> Option<LooSegment> {
    let n_g = lib.grid_backlash_mm.len();
    let n_r = lib.draws.len();
    let mut ll = Vec::with_capacity(n_r);
    let mut own = 0.0f64;
    let mut count = 0.0f64;
    let mut p = 0.0f64;
    for r in 0..n_r {
        let st = segment_stats(lib, seg, measured, tuning, Some(r))?;
        p = st.names.len() as f64;
        let mut per_g = Vec::with_capacity(n_g);
        for g in 0..n_g {
            let f = &lib.get(g, r).segments[seg].features;
            let x: Option<Vec<f64>> = st.names.iter().map(|k| f.get(k).copied()).collect();
            let (d2, l) = st.log_likelihood(&x?);
            own += d2[g];
            count += 1.0;
            per_g.push(l);
        }
        ll.push(per_g);
    }
    let temperature = (own / count.max(1.0) / p.max(1.0)).max(1.0);
    Some(LooSegment { ll, temperature })
}

/// The left-out signatures' log-likelihood `ll[r][g_true][g]` with some segments combined.
type CombinedLoo = Vec<Vec<Vec<f64>>>;

/// The posterior of a tempered log-likelihood divided by a likelihood scale.
pub(super) fn scaled_posterior(ll: &[f64], scale: f64) -> Vec<f64> {
    normalize(&ll.iter().map(|l| l / scale).collect::<Vec<_>>())
}

/// The left-out signatures' combined log-likelihood `ll[r][g_true][g]`: each segment's tempered
/// by its own temperature, summed over the segments `loo`.
pub(super) fn combined_loo(loo: &[&LooSegment]) -> CombinedLoo {
    let Some(first) = loo.first() else {
        return Vec::new();
    };
    let mut total: Vec<Vec<Vec<f64>>> = first
        .ll
        .iter()
        .map(|per_g| per_g.iter().map(|l| vec![0.0; l.len()]).collect())
        .collect();
    for s in loo {
        for (t_r, s_r) in total.iter_mut().zip(&s.ll) {
            for (t_g, s_g) in t_r.iter_mut().zip(s_r) {
                for (a, b) in t_g.iter_mut().zip(s_g) {
                    *a += b / s.temperature;
                }
            }
        }
    }
    total
}

/// Candidate likelihood scales: 1 to 1000, log-spaced by 10^(1/20) (≈ 12 %).
const SCALE_STEPS: usize = 61;

/// How much flatter than the tempered likelihood the posterior must be for its class
/// probabilities to mean what they say: the scale s ≥ 1 (log-likelihood ÷ s) that minimizes the
/// mean log score −ln P(true class) of the library's own left-out signatures, at every level and
/// draw. The temperature makes a fresh draw's distance to its own level typical; it does not make
/// the *differences* between levels, summed over ~90 correlated features, honest — without this,
/// held-out recordings got P(true class) < 1e-4 in 3 of 48 cycles with a reversal, and a mean log
/// score worse than saying ⅓ to each class. Fitted on the library alone, as the observability is.
pub(super) fn likelihood_scale(total: &CombinedLoo, classes: &[WearClass]) -> f64 {
    if total.is_empty() {
        return 1.0;
    }
    let score = |scale: f64| {
        let mut sum = 0.0;
        let mut n = 0usize;
        for per_g in total {
            for (g, ll) in per_g.iter().enumerate() {
                let mass = class_mass(&scaled_posterior(ll, scale), classes);
                sum -= mass[class_index(classes[g])].max(1e-300).ln();
                n += 1;
            }
        }
        sum / n.max(1) as f64
    };
    (0..SCALE_STEPS)
        .map(|k| 10f64.powf(k as f64 / 20.0))
        .map(|s| (s, score(s)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map_or(1.0, |(s, _)| s)
}

/// Leave-one-draw-out separability of each class pair, for the segments `loo` combined (each
/// tempered by its own temperature) with the log-likelihood divided by `scale`, as the
/// recording's posterior is.
pub(super) fn observability(
    total: &CombinedLoo,
    scale: f64,
    threshold: f64,
    classes: &[WearClass],
) -> Vec<PairObservability> {
    let Some(first) = total.first() else {
        return Vec::new();
    };
    let n_g = first.len();
    // The typical level of each class: its middle grid level. Observability asks whether a
    // typical axle of one class can be told from a typical axle of the other; levels next to a
    // threshold are confusable by construction (nothing separates 0.29 from 0.31 mm).
    let typical: Vec<usize> = WearClass::ALL
        .iter()
        .filter_map(|c| {
            let idx: Vec<usize> = (0..n_g).filter(|&g| classes[g] == *c).collect();
            idx.get(idx.len() / 2).copied()
        })
        .collect();
    // tally[a][b] = (correct, total) for a true class in {a, b}, decided between a and b.
    let mut tally = [[(0usize, 0usize); 3]; 3];
    for per_g in total {
        for &g in &typical {
            let mass = class_mass(&scaled_posterior(&per_g[g], scale), classes);
            let truth = class_index(classes[g]);
            for other in 0..3 {
                if other == truth {
                    continue;
                }
                let (a, b) = (truth.min(other), truth.max(other));
                let t = &mut tally[a][b];
                t.1 += 1;
                if mass[truth] > mass[other] {
                    t.0 += 1;
                }
            }
        }
    }
    let mut out = Vec::new();
    for (a, row) in tally.iter().enumerate() {
        for (b, &(hit, n)) in row.iter().enumerate().skip(a + 1) {
            if n == 0 {
                continue;
            }
            let accuracy = hit as f64 / n as f64;
            let accuracy_low = wilson_lower(hit, n);
            out.push(PairObservability {
                a: WearClass::ALL[a],
                b: WearClass::ALL[b],
                accuracy,
                accuracy_low,
                resolvable: accuracy_low >= threshold,
            });
        }
    }
    out
}

/// z of the one-sided 90 % normal quantile.
const WILSON_Z: f64 = 1.2816;

/// Lower end of the Wilson score interval of `hit` successes in `n` trials (one-sided, z = 1.28).
pub(super) fn wilson_lower(hit: usize, n: usize) -> f64 {
    if n == 0 {
        return 0.0;
    }
    let (p, n) = (hit as f64 / n as f64, n as f64);
    let z2 = WILSON_Z * WILSON_Z;
    let centre = p + z2 / (2.0 * n);
    let half = WILSON_Z * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    ((centre - half) / (1.0 + z2 / n)).max(0.0)
}

pub(super) fn resolvable(obs: &[PairObservability], x: WearClass, y: WearClass) -> bool {
    // A pair that no grid level represents cannot be confused: count it as resolvable.
    obs.iter()
        .find(|o| (o.a == x && o.b == y) || (o.a == y && o.b == x))
        .is_none_or(|o| o.resolvable)
}
