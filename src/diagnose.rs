//! The comparator (DESIGN §7): a measured recording against its signature library.
//!
//! Per segment, each feature is standardized by its spread over the library's nuisance draws
//! (pooled over the wear grid, floored), and the squared distance to every wear level's mean
//! signature is summed. The distances become a likelihood with the features' effective number of
//! independent directions (participation ratio of their within-draw correlation), so that
//! correlated features are not counted as independent evidence. Segments multiply (their noise
//! is independent); a flat prior over the grid gives the posterior, whose median is the backlash
//! estimate and whose central mass the interval.
//!
//! **Observability** is measured on the library itself: each signature is classified, with its own
//! draw left out of the means and spreads, and two classes count as resolvable in a segment when
//! this tells them apart at least `resolvable_accuracy` of the time. Where the recording's best
//! class is not resolvable from a neighbour, the verdict says so, gives the bound it can state, and
//! names the test phase that would resolve it — never a guessed class.

use std::path::{Path, PathBuf};

use nalgebra::DMatrix;
use serde::Serialize;

use crate::dsp::features::Regime;
use crate::error::{Error, Result};
use crate::ingest::Recording;
use crate::model::wear::WearClass;
use crate::signature::{
    CacheStatus, FeatureVector, Library, LibraryContext, LibraryKey, Measured, library, measure,
};

/// How many features the evidence list names per segment.
const EVIDENCE_FEATURES: usize = 5;

/// Options of a diagnosis.
#[derive(Debug, Clone)]
pub struct DiagnoseOptions {
    /// Cache folder of signature libraries (`None`: build every time, store nothing).
    pub cache_dir: Option<PathBuf>,
    /// Progress bar while a library is built.
    pub progress: bool,
}

/// Separability of two classes in the library.
#[derive(Debug, Clone, Serialize)]
pub struct PairObservability {
    /// Milder class.
    pub a: WearClass,
    /// Worse class.
    pub b: WearClass,
    /// Leave-one-draw-out accuracy telling `a` from `b` (dimensionless, 0.5 = chance).
    pub accuracy: f64,
    /// Lower end of its one-sided 90 % Wilson interval: what the few draws vouch for.
    pub accuracy_low: f64,
    /// True when `accuracy_low` ≥ the configured threshold.
    pub resolvable: bool,
}

/// One feature's share of the evidence.
#[derive(Debug, Clone, Serialize)]
pub struct FeatureEvidence {
    /// Feature name `<channel>.<feature>`.
    pub feature: String,
    /// Measured value (natural-log units).
    pub measured: f64,
    /// Mean of the best wear level's signatures.
    pub best_mean: f64,
    /// Spread used to standardize it.
    pub spread: f64,
    /// This feature's share of the squared distance to the best wear level (z_j (P z)_j; the
    /// shares of all features sum to the distance).
    pub share_best: f64,
    /// Its share of the squared distance to the most likely level of the runner-up class.
    pub share_alternative: f64,
}

/// The comparison of one segment.
#[derive(Debug, Clone, Serialize)]
pub struct SegmentResult {
    /// Index of the segment.
    pub index: usize,
    /// Regime.
    pub regime: Regime,
    /// Start, s.
    pub t_start_s: f64,
    /// End, s.
    pub t_end_s: f64,
    /// Compared window, s.
    pub window_s: (f64, f64),
    /// Mean torque, N·m.
    pub torque_nm: f64,
    /// Mean pinion speed, rpm.
    pub speed_rpm: f64,
    /// Features compared (present in the recording and in every signature).
    pub features_used: usize,
    /// Effective number of independent features.
    pub effective_features: f64,
    /// Variance inflation of the likelihood, from leave-one-draw-out (≥ 1).
    pub temperature: f64,
    /// The tempered log-likelihood is divided by this (≥ 1) before this segment's posterior:
    /// fitted on the library's left-out signatures so that their class probabilities score best
    /// ([`likelihood_scale`]).
    pub likelihood_scale: f64,
    /// Squared standardized distance to each wear level's mean (sum over features).
    pub distance2: Vec<f64>,
    /// Tempered log-likelihood of each wear level (up to a constant), before the likelihood scale.
    pub log_likelihood: Vec<f64>,
    /// Posterior over the grid from this segment alone.
    pub posterior: Vec<f64>,
    /// Separability of each pair of classes here.
    pub observability: Vec<PairObservability>,
    /// Share of the time the teeth leave the drive flank in the library at this segment (min, max over the grid).
    pub separated_fraction_range: (f64, f64),
    /// The features that weigh most for the best level against the runner-up class.
    pub evidence: Vec<FeatureEvidence>,
    /// Why the segment was not compared, if it was not.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub skipped: Option<String>,
}

/// The verdict.
#[derive(Debug, Clone, Serialize)]
pub struct Verdict {
    /// Wear class; `None` when the recording cannot resolve it.
    pub class: Option<WearClass>,
    /// The class the posterior favours (also when not resolvable).
    pub most_likely_class: WearClass,
    /// Posterior mass of each class: light, moderate, severe.
    pub class_probability: [f64; 3],
    /// Posterior mass of the verdict's class (or of the still-possible classes when unresolved).
    pub confidence: f64,
    /// Backlash estimate (posterior median), mm; `None` when not resolvable.
    pub backlash_mm: Option<f64>,
    /// Central posterior interval of the backlash, mm; `None` when not resolvable.
    pub backlash_interval_mm: Option<(f64, f64)>,
    /// The bound the recording can state when it cannot resolve the class (e.g. `b > 0.05 mm`).
    pub bound: Option<String>,
    /// Classes still possible (all three = nothing known).
    pub possible_classes: Vec<WearClass>,
    /// One-line summary for the terminal and the report.
    pub summary: String,
    /// What to run to resolve what this recording cannot.
    pub advice: Option<String>,
}

/// A diagnosis of one recording.
#[derive(Debug, Clone, Serialize)]
pub struct Diagnosis {
    /// The recording.
    pub source: PathBuf,
    /// Tool version.
    pub axlediag_version: String,
    /// Pinion speed, rpm (mean over the recording).
    pub speed_rpm: f64,
    /// The library's key (operating point and segment sequence as simulated).
    pub library_key: LibraryKey,
    /// Where the library came from.
    pub library_cache: CacheStatus,
    /// Time to build the library, s (0 when read from the cache).
    pub library_build_s: f64,
    /// Wear grid, mm.
    pub grid_backlash_mm: Vec<f64>,
    /// Class of each grid level.
    pub grid_class: Vec<WearClass>,
    /// Per-segment comparisons.
    pub segments: Vec<SegmentResult>,
    /// Combined posterior over the grid.
    pub posterior: Vec<f64>,
    /// The segments' summed tempered log-likelihood is divided by this (≥ 1) before the
    /// combined posterior ([`likelihood_scale`] of every compared segment together).
    pub likelihood_scale: f64,
    /// Separability of each pair of classes with every segment combined.
    pub observability: Vec<PairObservability>,
    /// The nearest signature (grid index, draw) of the combined comparison.
    pub nearest: (usize, usize),
    /// The verdict.
    pub verdict: Verdict,
    /// The baseline the features were calibrated with (`--baseline`), if any.
    pub baseline: Option<BaselineUse>,
}

/// How a baseline recording calibrated a diagnosis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BaselineUse {
    /// The baseline recording.
    pub source: PathBuf,
    /// Wear level its reference signatures assume (a known-good axle), mm.
    pub reference_backlash_mm: f64,
    /// For each segment of the recording, the baseline segment it was calibrated with (`None`:
    /// no baseline segment of its regime; compared uncalibrated).
    pub pairs: Vec<Option<usize>>,
    /// Where the reference signatures came from.
    pub reference_cache: CacheStatus,
}

/// Settings of the distance.
#[derive(Debug, Clone, Copy)]
struct Tuning {
    /// Spread floor, natural-log units.
    floor: f64,
    /// Shrinkage of the feature correlation toward the identity (0–1).
    shrinkage: f64,
}

impl Tuning {
    fn of(cfg: &crate::signature::SignatureConfig) -> Tuning {
        Tuning {
            floor: cfg.spread_floor,
            shrinkage: cfg.shrinkage,
        }
    }
}

/// Per-segment statistics of the library: means per grid level, pooled spreads, and the data
/// needed for leave-one-draw-out.
struct SegmentStats {
    names: Vec<String>,
    /// values[g][r][j]
    values: Vec<Vec<Vec<f64>>>,
    /// Spread per feature (pooled within-level SD, floored), inflated for the mean's own error.
    spread: Vec<f64>,
    /// Effective number of independent features.
    p_eff: f64,
    /// Inverse of the shrunk correlation of the standardized features.
    precision: DMatrix<f64>,
}

fn segment_stats(
    lib: &Library,
    seg: usize,
    measured: Option<&FeatureVector>,
    tuning: &Tuning,
    leave_out: Option<usize>,
) -> Option<SegmentStats> {
    let floor = tuning.floor;
    let n_g = lib.grid_backlash_mm.len();
    let n_r = lib.draws.len();
    let draws: Vec<usize> = (0..n_r).filter(|&r| Some(r) != leave_out).collect();
    if draws.len() < 2 {
        return None;
    }
    // Features present in every used signature (and in the measurement, if given).
    let first = &lib.get(0, draws[0]).segments.get(seg)?.features;
    let names: Vec<String> = first
        .keys()
        .filter(|k| measured.is_none_or(|m| m.contains_key(*k)))
        .filter(|k| {
            (0..n_g).all(|g| {
                draws
                    .iter()
                    .all(|&r| lib.get(g, r).segments[seg].features.contains_key(*k))
            })
        })
        .cloned()
        .collect();
    if names.is_empty() {
        return None;
    }
    let values: Vec<Vec<Vec<f64>>> = (0..n_g)
        .map(|g| {
            draws
                .iter()
                .map(|&r| {
                    let f = &lib.get(g, r).segments[seg].features;
                    names.iter().map(|k| f[k]).collect()
                })
                .collect()
        })
        .collect();
    let p = names.len();
    let nr = draws.len() as f64;
    // Pooled within-level residuals → variances and the correlation's participation ratio.
    let mut resid = DMatrix::<f64>::zeros(n_g * draws.len(), p);
    let mut row = 0;
    for lvl in &values {
        let mean: Vec<f64> = (0..p)
            .map(|j| lvl.iter().map(|v| v[j]).sum::<f64>() / nr)
            .collect();
        for v in lvl {
            for j in 0..p {
                resid[(row, j)] = v[j] - mean[j];
            }
            row += 1;
        }
    }
    let dof = (n_g as f64 * (nr - 1.0)).max(1.0);
    let var: Vec<f64> = (0..p)
        .map(|j| resid.column(j).iter().map(|x| x * x).sum::<f64>() / dof)
        .collect();
    let spread: Vec<f64> = var
        .iter()
        .map(|v| (v + floor * floor).sqrt() * (1.0 + 1.0 / nr).sqrt())
        .collect();
    // Correlation of the standardized residuals.
    for j in 0..p {
        let s = spread[j];
        for i in 0..resid.nrows() {
            resid[(i, j)] /= s;
        }
    }
    let cov = resid.transpose() * &resid / dof;
    // Shrink toward the identity: more features than draws make the sample correlation singular.
    let a = tuning.shrinkage;
    let shrunk = &cov * (1.0 - a) + DMatrix::<f64>::identity(p, p) * a;
    // The shrunk correlation is symmetric positive definite: Cholesky inverts it.
    let precision = shrunk
        .cholesky()
        .map(|c| c.inverse())
        .unwrap_or_else(|| DMatrix::<f64>::identity(p, p));
    // Participation ratio (Σλ)² / Σλ² of the correlation's eigenvalues = (tr C)² / ‖C‖²_F.
    let trace = cov.trace();
    let frob2 = cov.norm_squared();
    let p_eff = if frob2 > 0.0 {
        (trace * trace / frob2).clamp(1.0, p as f64)
    } else {
        1.0
    };
    Some(SegmentStats {
        names,
        values,
        spread,
        p_eff,
        precision,
    })
}

impl SegmentStats {
    fn mean(&self, g: usize) -> Vec<f64> {
        let lvl = &self.values[g];
        let n = lvl.len() as f64;
        (0..self.names.len())
            .map(|j| lvl.iter().map(|v| v[j]).sum::<f64>() / n)
            .collect()
    }

    /// Per-feature shares of the squared Mahalanobis distance of `x` to each level: [g][j]
    /// (z_j (P z)_j, summing to d²).
    fn contributions(&self, x: &[f64]) -> Vec<Vec<f64>> {
        (0..self.values.len())
            .map(|g| {
                let m = self.mean(g);
                let z = nalgebra::DVector::from_iterator(
                    x.len(),
                    (0..x.len()).map(|j| (x[j] - m[j]) / self.spread[j]),
                );
                let pz = &self.precision * &z;
                (0..x.len()).map(|j| z[j] * pz[j]).collect()
            })
            .collect()
    }

    /// Squared distance and log-likelihood (−½ d²) of each level for `x`.
    fn log_likelihood(&self, x: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let d2: Vec<f64> = self
            .contributions(x)
            .iter()
            .map(|z| z.iter().sum())
            .collect();
        let ll = d2.iter().map(|d| -0.5 * d).collect();
        (d2, ll)
    }
}

fn normalize(ll: &[f64]) -> Vec<f64> {
    let m = ll.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !m.is_finite() {
        return vec![1.0 / ll.len() as f64; ll.len()];
    }
    let w: Vec<f64> = ll.iter().map(|l| (l - m).exp()).collect();
    let s: f64 = w.iter().sum();
    w.iter().map(|x| x / s).collect()
}

fn class_mass(post: &[f64], classes: &[WearClass]) -> [f64; 3] {
    let mut m = [0.0; 3];
    for (p, c) in post.iter().zip(classes) {
        m[class_index(*c)] += p;
    }
    m
}

fn class_index(c: WearClass) -> usize {
    WearClass::ALL.iter().position(|x| *x == c).unwrap_or(0)
}

/// Leave-one-draw-out comparisons of the library's own signatures for one segment.
#[derive(Clone)]
struct LooSegment {
    /// Untempered log-likelihood `ll[r][g_true][g]` of signature (g_true, r) at level g, with
    /// draw r left out of the means, spreads and correlation.
    ll: Vec<Vec<Vec<f64>>>,
    /// Variance inflation: mean squared distance of a left-out draw to its own level over the
    /// number of features (≥ 1). Dividing the log-likelihood by it makes a fresh draw's distance
    /// to its true level typical, which the few draws alone would understate.
    temperature: f64,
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
    const fn new() -> Self {
        Memo(std::sync::OnceLock::new())
    }

    fn get_or(&self, key: Option<String>, make: impl FnOnce() -> Option<T>) -> Option<T> {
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
fn segment_memo(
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
fn scaled_posterior(ll: &[f64], scale: f64) -> Vec<f64> {
    normalize(&ll.iter().map(|l| l / scale).collect::<Vec<_>>())
}

/// The left-out signatures' combined log-likelihood `ll[r][g_true][g]`: each segment's tempered
/// by its own temperature, summed over the segments `loo`.
fn combined_loo(loo: &[&LooSegment]) -> CombinedLoo {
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
fn likelihood_scale(total: &CombinedLoo, classes: &[WearClass]) -> f64 {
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
fn observability(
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
fn wilson_lower(hit: usize, n: usize) -> f64 {
    if n == 0 {
        return 0.0;
    }
    let (p, n) = (hit as f64 / n as f64, n as f64);
    let z2 = WILSON_Z * WILSON_Z;
    let centre = p + z2 / (2.0 * n);
    let half = WILSON_Z * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    ((centre - half) / (1.0 + z2 / n)).max(0.0)
}

fn resolvable(obs: &[PairObservability], x: WearClass, y: WearClass) -> bool {
    // A pair that no grid level represents cannot be confused: count it as resolvable.
    obs.iter()
        .find(|o| (o.a == x && o.b == y) || (o.a == y && o.b == x))
        .is_none_or(|o| o.resolvable)
}

/// Points of the numerical posterior CDF across the grid (in log b).
const CDF_POINTS: usize = 2000;

/// The posterior as a distribution of log b. The grid samples a continuous wear level: between
/// levels the posterior is interpolated linearly in log b, i.e. each level's mass is spread as a
/// tent reaching its neighbours (cut at the ends of the grid, which the estimate never leaves).
/// Class probabilities and the backlash quantiles both come from it, so they agree.
struct PosteriorCdf {
    /// log b at the points.
    u: Vec<f64>,
    /// Cumulative probability at the points (0 … 1).
    cdf: Vec<f64>,
}

impl PosteriorCdf {
    fn new(grid: &[f64], post: &[f64]) -> PosteriorCdf {
        let n = grid.len();
        let lg: Vec<f64> = grid.iter().map(|b| b.ln()).collect();
        let (lo, hi) = (lg[0], lg[n - 1]);
        // Tent g: rises from lg[g-1] to lg[g], falls to lg[g+1]; normalized over its part inside.
        let tent = |g: usize, u: f64| -> f64 {
            let left = if g > 0 { lg[g - 1] } else { lg[0] };
            let right = if g + 1 < n { lg[g + 1] } else { lg[n - 1] };
            let h = if u <= lg[g] {
                if lg[g] > left {
                    (u - left) / (lg[g] - left)
                } else {
                    0.0
                }
            } else if right > lg[g] {
                (right - u) / (right - lg[g])
            } else {
                0.0
            };
            let area = 0.5 * ((lg[g] - left) + (right - lg[g]));
            if area > 0.0 { h.max(0.0) / area } else { 0.0 }
        };
        let du = (hi - lo) / CDF_POINTS as f64;
        let mut u = Vec::with_capacity(CDF_POINTS + 1);
        let mut cdf = Vec::with_capacity(CDF_POINTS + 1);
        let mut acc = 0.0;
        let mut prev = 0.0;
        for k in 0..=CDF_POINTS {
            let x = lo + k as f64 * du;
            let d: f64 = post.iter().enumerate().map(|(g, w)| w * tent(g, x)).sum();
            if k > 0 {
                acc += 0.5 * (d + prev) * du;
            }
            prev = d;
            u.push(x);
            cdf.push(acc);
        }
        // Normalize away the quadrature error.
        if acc > 0.0 {
            for c in &mut cdf {
                *c /= acc;
            }
        }
        PosteriorCdf { u, cdf }
    }

    /// Cumulative probability of b ≤ `b_mm`.
    fn at(&self, b_mm: f64) -> f64 {
        let x = b_mm.ln();
        let n = self.u.len();
        if x <= self.u[0] {
            return 0.0;
        }
        if x >= self.u[n - 1] {
            return 1.0;
        }
        let k = self.u.partition_point(|&v| v <= x).clamp(1, n - 1);
        let f = (x - self.u[k - 1]) / (self.u[k] - self.u[k - 1]);
        self.cdf[k - 1] + f * (self.cdf[k] - self.cdf[k - 1])
    }

    /// The backlash (mm) at cumulative probability `q`.
    fn quantile_mm(&self, q: f64) -> f64 {
        let n = self.u.len();
        let k = self.cdf.partition_point(|&c| c < q).clamp(1, n - 1);
        let (c0, c1) = (self.cdf[k - 1], self.cdf[k]);
        let f = if c1 > c0 { (q - c0) / (c1 - c0) } else { 0.0 };
        (self.u[k - 1] + f * (self.u[k] - self.u[k - 1])).exp()
    }

    /// Probability of each class: light, moderate, severe.
    fn class_mass(&self, light_max_mm: f64, moderate_max_mm: f64) -> [f64; 3] {
        let a = self.at(light_max_mm);
        let b = self.at(moderate_max_mm);
        [a, (b - a).max(0.0), (1.0 - b).max(0.0)]
    }
}

#[cfg(test)]
fn quantile_mm(grid: &[f64], post: &[f64], q: f64) -> f64 {
    PosteriorCdf::new(grid, post).quantile_mm(q)
}

fn class_range_text(classes: &[WearClass], light_max: f64, moderate_max: f64) -> Option<String> {
    let has = |c| classes.contains(&c);
    match (
        has(WearClass::Light),
        has(WearClass::Moderate),
        has(WearClass::Severe),
    ) {
        (true, true, true) => None,
        (false, true, true) => Some(format!("b > {light_max} mm")),
        (true, true, false) => Some(format!("b ≤ {moderate_max} mm")),
        (true, false, false) => Some(format!("b ≤ {light_max} mm")),
        (false, false, true) => Some(format!("b > {moderate_max} mm")),
        (false, true, false) => Some(format!("{light_max} < b ≤ {moderate_max} mm")),
        (true, false, true) => None,
        (false, false, false) => None,
    }
}

/// Compares a measured recording with its library.
///
/// # Errors
/// [`Error::NotDiagnosable`] when no segment can be compared.
pub fn compare(
    source: &Path,
    measured: &Measured,
    lib: &Library,
    ctx: &LibraryContext,
    cache: CacheStatus,
) -> Result<Diagnosis> {
    let cfg = &ctx.config;
    let tuning = Tuning::of(cfg);
    let grid = &lib.grid_backlash_mm;
    let classes: Vec<WearClass> = grid.iter().map(|&b| ctx.wear.classify(b)).collect();
    let n_g = grid.len();
    let mut segments = Vec::new();
    let mut total_ll = vec![0.0; n_g];
    let mut used_segs = Vec::new();
    let mut loos: Vec<LooSegment> = Vec::new();
    // The compared segments: index, library statistics, measured feature values.
    let mut compared: Vec<Compared> = Vec::new();
    for (i, m) in measured.segments.iter().enumerate() {
        let base = |skipped: Option<String>| SegmentResult {
            index: i,
            regime: m.regime,
            t_start_s: m.t_start_s,
            t_end_s: m.t_end_s,
            window_s: (m.window_start_s, m.window_end_s),
            torque_nm: m.torque_nm,
            speed_rpm: m.speed_rpm,
            features_used: 0,
            effective_features: 0.0,
            temperature: 1.0,
            likelihood_scale: 1.0,
            distance2: Vec::new(),
            log_likelihood: Vec::new(),
            posterior: Vec::new(),
            observability: Vec::new(),
            separated_fraction_range: separated_range(lib, i),
            evidence: Vec::new(),
            skipped,
        };
        if let Some(f) = &m.failure {
            segments.push(base(Some(format!("window analysis failed: {f}"))));
            continue;
        }
        let (stats, loo) = segment_memo(lib, i, Some(&m.features), &tuning);
        let Some(st) = stats else {
            segments.push(base(Some(
                "no feature common to the recording and every signature".into(),
            )));
            continue;
        };
        let x: Vec<f64> = st.names.iter().map(|k| m.features[k]).collect();
        let Some(loo) = loo else {
            segments.push(base(Some(
                "too few complete signatures for the spread".into(),
            )));
            continue;
        };
        let (d2, raw) = st.log_likelihood(&x);
        let ll: Vec<f64> = raw.iter().map(|l| l / loo.temperature).collect();
        for (a, b) in total_ll.iter_mut().zip(&ll) {
            *a += b;
        }
        used_segs.push(i);
        let own = combined_loo(&[&loo]);
        let scale = likelihood_scale(&own, &classes);
        let obs = observability(&own, scale, cfg.resolvable_accuracy, &classes);
        loos.push(loo);
        let mut r = base(None);
        r.features_used = st.names.len();
        r.effective_features = st.p_eff;
        r.temperature = loos.last().map_or(1.0, |l| l.temperature);
        r.likelihood_scale = scale;
        r.posterior = scaled_posterior(&ll, scale);
        r.distance2 = d2;
        r.log_likelihood = ll;
        r.observability = obs;
        compared.push(Compared {
            seg: i,
            stats: st,
            x,
        });
        segments.push(r);
    }
    if used_segs.is_empty() {
        return Err(Error::NotDiagnosable {
            path: source.to_path_buf(),
            what: "comparable segments".into(),
            expected: "at least one segment whose window could be analysed".into(),
            got: segments
                .iter()
                .filter_map(|s| s.skipped.clone())
                .collect::<Vec<_>>()
                .join("; "),
        });
    }
    let all = combined_loo(&loos.iter().collect::<Vec<_>>());
    let scale = likelihood_scale(&all, &classes);
    let posterior = scaled_posterior(&total_ll, scale);
    let obs_all = observability(&all, scale, cfg.resolvable_accuracy, &classes);
    let w = &ctx.wear;
    let mass = PosteriorCdf::new(grid, &posterior)
        .class_mass(w.light_max_backlash_mm, w.moderate_max_backlash_mm);
    let best_class = WearClass::ALL[argmax(&mass)];
    let best_g = argmax(&posterior);
    // Runner-up class: the most probable other class.
    let alt_class = WearClass::ALL
        .iter()
        .copied()
        .filter(|c| *c != best_class)
        .max_by(|a, b| mass[class_index(*a)].total_cmp(&mass[class_index(*b)]))
        .unwrap_or(best_class);
    let alt_g = (0..n_g)
        .filter(|&g| classes[g] == alt_class)
        .max_by(|&a, &b| posterior[a].total_cmp(&posterior[b]))
        .unwrap_or(best_g);
    // Evidence per segment: the features whose share of the distance favours the best level
    // over the runner-up class's most likely level most.
    for c in &compared {
        let shares = c.stats.contributions(&c.x);
        let m_best = c.stats.mean(best_g);
        let mut ev: Vec<FeatureEvidence> = c
            .stats
            .names
            .iter()
            .enumerate()
            .map(|(j, n)| FeatureEvidence {
                feature: n.clone(),
                measured: c.x[j],
                best_mean: m_best[j],
                spread: c.stats.spread[j],
                share_best: shares[best_g][j],
                share_alternative: shares[alt_g][j],
            })
            .collect();
        ev.sort_by(|a, b| {
            (b.share_alternative - b.share_best).total_cmp(&(a.share_alternative - a.share_best))
        });
        ev.truncate(EVIDENCE_FEATURES);
        if let Some(s) = segments.iter_mut().find(|s| s.index == c.seg) {
            s.evidence = ev;
        }
    }
    // Nearest single signature (for plots): the draw closest to the measurement at the best level.
    let nearest_r = (0..lib.draws.len())
        .min_by(|&a, &b| {
            draw_distance(lib, best_g, a, &compared)
                .total_cmp(&draw_distance(lib, best_g, b, &compared))
        })
        .unwrap_or(0);
    let verdict = verdict(ctx, grid, &posterior, &obs_all, best_class, measured);
    Ok(Diagnosis {
        source: source.to_path_buf(),
        axlediag_version: env!("CARGO_PKG_VERSION").to_string(),
        speed_rpm: measured.features.operating_point.speed_rpm_mean,
        library_key: lib.key.clone(),
        library_build_s: match cache {
            CacheStatus::Hit { .. } => 0.0,
            CacheStatus::Built { .. } => lib.build_s,
        },
        library_cache: cache,
        grid_backlash_mm: grid.clone(),
        grid_class: classes,
        segments,
        posterior,
        likelihood_scale: scale,
        observability: obs_all,
        nearest: (best_g, nearest_r),
        verdict,
        baseline: None,
    })
}

/// A compared segment.
struct Compared {
    seg: usize,
    stats: std::sync::Arc<SegmentStats>,
    x: Vec<f64>,
}

/// Standardized squared distance of the measurement to one signature (grid level g, draw r).
fn draw_distance(lib: &Library, g: usize, r: usize, compared: &[Compared]) -> f64 {
    let mut d = 0.0;
    for c in compared {
        let f = &lib.get(g, r).segments[c.seg].features;
        for (j, n) in c.stats.names.iter().enumerate() {
            if let Some(v) = f.get(n) {
                d += ((c.x[j] - v) / c.stats.spread[j]).powi(2);
            }
        }
    }
    d
}

fn separated_range(lib: &Library, seg: usize) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = 0.0f64;
    for s in &lib.signatures {
        if let Some(x) = s.segments.get(seg) {
            lo = lo.min(x.separated_fraction + x.back_flank_fraction);
            hi = hi.max(x.separated_fraction + x.back_flank_fraction);
        }
    }
    (if lo.is_finite() { lo } else { 0.0 }, hi)
}

fn argmax(v: &[f64]) -> usize {
    v.iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map_or(0, |(i, _)| i)
}

fn verdict(
    ctx: &LibraryContext,
    grid: &[f64],
    post: &[f64],
    obs: &[PairObservability],
    best: WearClass,
    measured: &Measured,
) -> Verdict {
    let w = &ctx.wear;
    let pc = PosteriorCdf::new(grid, post);
    let mass = pc.class_mass(w.light_max_backlash_mm, w.moderate_max_backlash_mm);
    // Classes still possible: those the library cannot tell from the best one at this operating
    // point, and those the posterior does not rule out; contiguous (light and severe → moderate).
    let doubt = 1.0 - ctx.config.min_confidence;
    let mut possible: Vec<WearClass> = WearClass::ALL
        .iter()
        .copied()
        .filter(|&c| c == best || !resolvable(obs, best, c) || mass[class_index(c)] > doubt)
        .collect();
    if possible.contains(&WearClass::Light) && possible.contains(&WearClass::Severe) {
        possible = WearClass::ALL.to_vec();
    }
    let regimes: Vec<Regime> = measured.segments.iter().map(|s| s.regime).collect();
    let op = format!(
        "{:.0} rpm / {}",
        measured.features.operating_point.speed_rpm_mean,
        regimes
            .iter()
            .map(|r| r.as_str())
            .collect::<Vec<_>>()
            .join("-")
    );
    if possible.len() == 1 {
        let lo = pc.quantile_mm(0.5 * (1.0 - ctx.config.interval_mass));
        let hi = pc.quantile_mm(0.5 * (1.0 + ctx.config.interval_mass));
        let est = pc.quantile_mm(0.5);
        let conf = mass[class_index(best)];
        return Verdict {
            class: Some(best),
            most_likely_class: best,
            class_probability: mass,
            confidence: conf,
            backlash_mm: Some(est),
            backlash_interval_mm: Some((lo, hi)),
            bound: None,
            possible_classes: possible,
            summary: format!(
                "{best} wear: backlash {est:.3} mm ({:.0} % interval {lo:.3}–{hi:.3} mm), P = {conf:.2}",
                100.0 * ctx.config.interval_mass
            ),
            advice: None,
        };
    }
    let conf: f64 = possible.iter().map(|c| mass[class_index(*c)]).sum();
    let bound = class_range_text(
        &possible,
        w.light_max_backlash_mm,
        w.moderate_max_backlash_mm,
    );
    let names: Vec<&str> = possible.iter().map(|c| c.as_str()).collect();
    let has_reversal = regimes
        .iter()
        .any(|r| matches!(r, Regime::Float | Regime::Coast));
    let advice = if has_reversal {
        // Light vs moderate: whether the teeth still touch both flanks while floating.
        // Moderate vs severe: only the flight across the gap at a drive→coast reversal, a few ms
        // per reversal (tests/model.rs, `moderate_and_severe_backlash_differ_only_in_the_flight…`).
        let mut ways = Vec::new();
        if possible.contains(&WearClass::Light) {
            ways.push(
                "run a float phase (≈ 0 N·m) at a higher speed or after a drive→float reversal",
            );
        }
        if possible.contains(&WearClass::Severe) {
            // More reversals were tried on the held-out set: two cycles instead of one moved the
            // libraries' own moderate/severe separation from 74 % to 77 %; a baseline raised it
            // to 87 % (README, "Diagnosis: validation").
            ways.push(
                "between moderate and severe the backlash shows only in the teeth's few-ms flight \
                 across the gap at a drive→coast reversal, which the spread of mesh stiffness and \
                 damping between axles blurs; a baseline recording of this axle when it was good \
                 (--baseline) is what helps",
            );
        }
        format!(
            "the coast/float phases of this cycle do not separate these classes at this speed and \
             load: {}",
            ways.join("; ")
        )
    } else {
        "the teeth stay on the drive flank, where the backlash leaves no trace: run a test cycle \
         with a coast or float phase (torque reversal)"
            .to_string()
    };
    Verdict {
        class: None,
        most_likely_class: best,
        class_probability: mass,
        confidence: conf,
        backlash_mm: None,
        backlash_interval_mm: None,
        summary: format!(
            "not resolvable between {} at {op}{}",
            names.join(" and "),
            bound.as_ref().map(|b| format!("; {b}")).unwrap_or_default()
        ),
        bound,
        possible_classes: possible,
        advice: Some(advice),
    }
}

/// Diagnoses a recording: measure → library (cached) → compare.
///
/// # Errors
/// The measurement's, the library's and [`compare`]'s errors.
pub fn diagnose(
    rec: &Recording,
    ctx: &LibraryContext,
    opts: &DiagnoseOptions,
) -> Result<Diagnosis> {
    let measured = measure(rec, &ctx.feature_options(), &ctx.config)?;
    Ok(diagnose_measured(&rec.source, &measured, ctx, opts)?.0)
}

/// As [`diagnose`], for a recording already measured; also returns the library (for reports).
///
/// # Errors
/// As [`diagnose`].
pub fn diagnose_measured(
    source: &Path,
    measured: &Measured,
    ctx: &LibraryContext,
    opts: &DiagnoseOptions,
) -> Result<(Diagnosis, std::sync::Arc<Library>)> {
    let key = LibraryKey::for_recording(source, measured, ctx)?;
    let (lib, status) = library(ctx, &key, opts.cache_dir.as_deref(), opts.progress)?;
    let d = compare(source, measured, &lib, ctx, status)?;
    Ok((d, lib))
}

/// A baseline: a recording of the same axle when it was known to be good, measured.
#[derive(Debug, Clone)]
pub struct Baseline {
    /// The recording.
    pub source: PathBuf,
    /// Its segments and window features.
    pub measured: Measured,
}

impl Baseline {
    /// Measures a baseline recording.
    ///
    /// # Errors
    /// As [`measure`].
    pub fn of(rec: &Recording, ctx: &LibraryContext) -> Result<Baseline> {
        Ok(Baseline {
            source: rec.source.clone(),
            measured: measure(rec, &ctx.feature_options(), &ctx.config)?,
        })
    }
}

/// As [`diagnose_measured`], with the transfer path calibrated by `baseline` (`--baseline`).
///
/// Each segment is paired with a baseline segment of the same regime (the nearest in torque) and
/// compared on differences: recording − baseline, feature by feature. The library's side is the
/// same difference per nuisance draw: the draw's signature minus the reference signature of the
/// same draw — the same axle (stiffness, damping, error, housing modes and gains) at the
/// baseline's operating point and the good-axle wear level `baseline.backlash_mm` of
/// models/signature.toml, with fresh sensor noise and phase timing. What the axle's own transfer
/// path and build add to both recordings cancels; the spread that is left is what the baseline
/// cannot calibrate. A segment with no baseline segment of its regime is compared uncalibrated.
///
/// # Errors
/// As [`diagnose`], for either recording.
pub fn diagnose_calibrated(
    source: &Path,
    measured: &Measured,
    baseline: &Baseline,
    ctx: &LibraryContext,
    opts: &DiagnoseOptions,
) -> Result<(Diagnosis, std::sync::Arc<Library>)> {
    let key = LibraryKey::for_recording(source, measured, ctx)?;
    let (lib, status) = library(ctx, &key, opts.cache_dir.as_deref(), opts.progress)?;
    let b = ctx.config.baseline_backlash_mm;
    let base_key =
        LibraryKey::for_recording(&baseline.source, &baseline.measured, ctx)?.baseline_reference(b);
    let (reference, ref_status) =
        library(ctx, &base_key, opts.cache_dir.as_deref(), opts.progress)?;
    let pairs = pair_segments(measured, &baseline.measured, &reference);
    let (cal_lib, cal_measured) = calibrate(&lib, measured, &reference, &baseline.measured, &pairs);
    let mut d = compare(source, &cal_measured, &cal_lib, ctx, status)?;
    d.baseline = Some(BaselineUse {
        source: baseline.source.clone(),
        reference_backlash_mm: b,
        pairs,
        reference_cache: ref_status,
    });
    Ok((d, lib))
}

/// For each recording segment, the baseline segment of the same regime nearest in torque (ties:
/// the nearest index) whose window was analysed and whose reference signatures have features.
fn pair_segments(measured: &Measured, base: &Measured, reference: &Library) -> Vec<Option<usize>> {
    measured
        .segments
        .iter()
        .enumerate()
        .map(|(i, m)| {
            base.segments
                .iter()
                .enumerate()
                .filter(|(j, b)| {
                    b.regime == m.regime
                        && b.failure.is_none()
                        && reference
                            .signatures
                            .iter()
                            .all(|s| s.segments.get(*j).is_some_and(|x| !x.features.is_empty()))
                })
                .min_by(|(j, a), (k, b)| {
                    let da = (a.torque_nm - m.torque_nm).abs();
                    let db = (b.torque_nm - m.torque_nm).abs();
                    da.total_cmp(&db).then(j.abs_diff(i).cmp(&k.abs_diff(i)))
                })
                .map(|(j, _)| j)
        })
        .collect()
}

/// `a − b` over the features both have.
fn difference(a: &FeatureVector, b: &FeatureVector) -> FeatureVector {
    a.iter()
        .filter_map(|(k, v)| b.get(k).map(|w| (k.clone(), v - w)))
        .collect()
}

/// The calibrated library and measurement: each paired segment's features minus its baseline
/// segment's (per draw on the library's side).
fn calibrate(
    lib: &Library,
    measured: &Measured,
    reference: &Library,
    base: &Measured,
    pairs: &[Option<usize>],
) -> (Library, Measured) {
    let mut cal = lib.clone();
    cal.key.calibrated_by = Some(format!("{}:{pairs:?}", reference.key.digest()));
    for s in &mut cal.signatures {
        let r = reference.get(0, s.realization);
        for (i, seg) in s.segments.iter_mut().enumerate() {
            if let Some(Some(j)) = pairs.get(i) {
                seg.features = difference(&seg.features, &r.segments[*j].features);
            }
        }
    }
    let mut m = measured.clone();
    for (i, seg) in m.segments.iter_mut().enumerate() {
        if let Some(Some(j)) = pairs.get(i) {
            seg.features = difference(&seg.features, &base.segments[*j].features);
        }
    }
    (cal, m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn posterior_quantiles_interpolate_between_levels() {
        let grid = [0.01, 0.02, 0.04, 0.08];
        // All mass on 0.02: median there, the tent reaches the neighbours 0.01 and 0.04.
        let post = [0.0, 1.0, 0.0, 0.0];
        assert!((quantile_mm(&grid, &post, 0.5) - 0.02).abs() < 1e-4);
        let (lo, hi) = (
            quantile_mm(&grid, &post, 0.05),
            quantile_mm(&grid, &post, 0.95),
        );
        assert!(lo > 0.01 && lo < 0.013, "{lo}");
        assert!(hi > 0.03 && hi < 0.04, "{hi}");
        // Symmetric in log b: the 5 % and 95 % points are mirror images about 0.02.
        assert!(((lo / 0.02).ln() + (hi / 0.02).ln()).abs() < 1e-3);
        // Equal mass on two levels: the median lies between them.
        let m = quantile_mm(&grid, &[0.0, 0.5, 0.5, 0.0], 0.5);
        assert!((m - (0.02f64 * 0.04).sqrt()).abs() < 1e-4, "{m}");
        // Class masses come from the same interpolated density: a level next to a threshold
        // lends part of its mass to the neighbouring class.
        let pc = PosteriorCdf::new(&grid, &[0.0, 0.0, 1.0, 0.0]);
        let m = pc.class_mass(0.05, 0.3);
        // Tent over [0.02, 0.08] in log b; 0.05 sits 32 % up its right half: 0.5 + 0.5·(1 − 0.68²).
        assert!((m[0] - 0.77).abs() < 0.01 && m[2] == 0.0, "{m:?}");
        assert!((m.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        let far = PosteriorCdf::new(&grid, &[1.0, 0.0, 0.0, 0.0]).class_mass(0.05, 0.3);
        assert!((far[0] - 1.0).abs() < 1e-9, "{far:?}");
        // Wilson: 12 of 12 vouches for 0.88, 11 of 12 only for 0.76.
        assert!((wilson_lower(12, 12) - 0.880).abs() < 0.005);
        assert!((wilson_lower(11, 12) - 0.758).abs() < 0.005);
        // Quantiles never leave the grid.
        assert!(quantile_mm(&grid, &[1.0, 0.0, 0.0, 0.0], 0.0001) >= 0.01);
        assert!(quantile_mm(&grid, &[0.0, 0.0, 0.0, 1.0], 0.9999) <= 0.08);
    }

    /// Left-out comparisons of a one-feature model whose likelihood is exact: level g has mean g
    /// (unit spread), a signature of level g_true is g_true + N(0, 1), its log-likelihood at g is
    /// −½ (x − g)² × `overconfidence`.
    fn gaussian_loo(overconfidence: f64, draws: usize) -> LooSegment {
        let mut state = 0x2545_F491_4F6C_DD1D_u64;
        let mut uniform = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let ll = (0..draws)
            .map(|_| {
                (0..9)
                    .map(|g_true| {
                        // Box–Muller.
                        let z = (-2.0 * uniform().ln()).sqrt()
                            * (std::f64::consts::TAU * uniform()).cos();
                        let x = g_true as f64 + z;
                        (0..9)
                            .map(|g| -0.5 * (x - g as f64).powi(2) * overconfidence)
                            .collect()
                    })
                    .collect()
            })
            .collect();
        LooSegment {
            ll,
            temperature: 1.0,
        }
    }

    #[test]
    fn likelihood_scale_recovers_how_overconfident_a_likelihood_is() {
        let classes: Vec<WearClass> = (0..9).map(|g| WearClass::ALL[g / 3]).collect();
        // The exact likelihood needs no flattening: the best scale is 1 (the grid's first step
        // is 10^(1/20) = 1.12).
        let exact = likelihood_scale(&combined_loo(&[&gaussian_loo(1.0, 400)]), &classes);
        assert!(exact < 1.2, "{exact}");
        // Ten times too sharp: the scale finds the factor to within the sampling of 400 draws.
        let sharp = likelihood_scale(&combined_loo(&[&gaussian_loo(10.0, 400)]), &classes);
        assert!((sharp / 10.0 - 1.0).abs() < 0.3, "{sharp}");
        // The same evidence counted twice (two segments that repeat each other) is twice as
        // sharp again: the scale doubles, so repeating a segment cannot buy confidence.
        let a = gaussian_loo(10.0, 400);
        let both = likelihood_scale(&combined_loo(&[&a, &a]), &classes);
        assert!((both / sharp - 2.0).abs() < 0.15, "{both} vs {sharp}");
        eprintln!("likelihood scales: exact {exact:.3}, 10× sharp {sharp:.2}, doubled {both:.2}");
    }
}
