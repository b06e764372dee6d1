//! What a diagnosis returns: options, per-segment results, evidence, observability, the verdict.

use std::path::PathBuf;

use serde::Serialize;

use crate::diagnose::{CacheStatus, FitCheck, LibraryKey};
use crate::features::Regime;
use crate::model::wear::WearClass;

/// Options of a diagnosis.
#[derive(Debug, Clone)]
pub struct DiagnoseOptions {
    /// Cache folder of signature libraries (`None`: build every time, store nothing).
    pub cache_dir: Option<PathBuf>,
    /// Told of each signature while a library is built.
    pub progress: crate::progress::Progress,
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
    /// The fit check: whether the library can produce this recording at all. When it cannot,
    /// the verdict is "not explained by the model": no class, no probabilities, no bound.
    pub fit: FitCheck,
    /// Wear class; `None` when the recording cannot resolve it or the model does not explain it.
    pub class: Option<WearClass>,
    /// The class the posterior favours (also when not resolvable); `None` when not explained.
    pub most_likely_class: Option<WearClass>,
    /// Posterior mass of each class: light, moderate, severe; `None` when not explained.
    pub class_probability: Option<[f64; 3]>,
    /// Posterior mass of the verdict's class; `None` when no class is named (unresolved or not
    /// explained).
    pub confidence: Option<f64>,
    /// Posterior mass of the classes still possible (the verdict's class alone when one is
    /// named); `None` when not explained.
    pub possible_classes_probability: Option<f64>,
    /// Backlash estimate (posterior median), mm; `None` when not resolvable.
    pub backlash_mm: Option<f64>,
    /// Central posterior interval of the backlash, mm; `None` when not resolvable.
    pub backlash_interval_mm: Option<(f64, f64)>,
    /// The bound the recording can state when it cannot resolve the class (e.g. `b > 0.05 mm`).
    pub bound: Option<String>,
    /// Classes still possible (all three = nothing known; none when not explained).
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
    /// Accelerometers not compared: no role the model knows (see the channel map's `role`).
    pub channels_ignored: Vec<String>,
    /// Regime segments after the first [`crate::diagnose::MAX_COMPARED_SEGMENTS`], not compared
    /// (they enter the whole-recording features only).
    #[serde(skip_serializing_if = "is_zero")]
    pub segments_left_out: usize,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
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
