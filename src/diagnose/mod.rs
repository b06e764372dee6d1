//! Diagnosis (wear class, backlash estimate, evidence) of a recording against a signature library
//! simulated by the gear model through the virtual bench.
//!
//! The signature library (settings, key, draws, build, cache): the model at a recording's own
//! operating point and torque sequence, over a wear grid × nuisance draws, synthesized into
//! recordings and analysed by the same feature code as the bench recording.
//! - [`measure`] turns any recording (bench or synthesized) into regime segments, each with the
//!   feature vector of its first `window.length_s`. It is the one path both sides take.
//! - [`LibraryKey::for_recording`] fixes what a library depends on: the model, housing, wear and
//!   signature files (by hash), the code version (derived from the feature schema and constants,
//!   [`CODE_VERSION`]), the speed and the segment sequence (rounded so that recordings of the
//!   same test cycle share a library).
//! - [`library`] returns the library for a key, from the on-disk cache when a valid entry exists,
//!   else built in parallel (rayon) and stored. A cache entry that is stale (other key or code
//!   version) or corrupt (unparseable, payload hash mismatch) is rebuilt, never trusted.
//!
//! Feature vectors hold transfer-invariant quantities only, in natural-log units: kurtosis and
//! crest factor, order amplitudes over the channel RMS, wavelet-packet energy fractions, TSA
//! metrics FM4, M6A and ER, and the envelope line at pinion order 1 over the RMS.
//!
//! The comparator (compare, segment statistics, observability, posterior, verdict, baseline): per
//! segment, each feature is standardized by its spread over the library's nuisance draws (pooled
//! over the wear grid, floored), and the squared distance to every wear level's mean signature is
//! summed. The distances become a likelihood with the features' effective number of independent
//! directions (participation ratio of their within-draw correlation), so that correlated features
//! are not counted as independent evidence. Segments multiply (their noise is independent); a flat
//! prior over the grid gives the posterior, whose median is the backlash estimate and whose central
//! mass the interval.
//!
//! **Observability** is measured on the library itself: each signature is classified, with its own
//! draw left out of the means and spreads, and two classes count as resolvable in a segment when
//! this tells them apart at least `resolvable_accuracy` of the time. Where the recording's best
//! class is not resolvable from a neighbour, the verdict says so, gives the bound it can state, and
//! names the test phase that would resolve it — never a guessed class.
//!
//! | file | owns |
//! |---|---|
//! | `settings.rs` | `models/signature.toml`: grid, nuisance ranges, windows, tuning |
//! | `measure.rs` | recording → regime segments with window feature vectors |
//! | `key.rs` | what a library depends on |
//! | `draws.rs` | nuisance draws (axle-to-axle spread) |
//! | `build.rs` | the library's signatures, built in parallel |
//! | `cache.rs` | on-disk cache and in-process memo |
//! | `result.rs` | the result types |
//! | `segment_stats.rs` | a library segment's means, spreads, correlation |
//! | `observability.rs` | leave-one-out separability and the likelihood scale |
//! | `posterior.rs` | posterior, class masses, estimate and interval |
//! | `compare.rs` | the comparator |
//! | `verdict.rs` | class, bound, advice |
//! | `run.rs` | measure → library → compare |
//! | `baseline.rs` | diagnosis against a baseline recording |
//! | `fit.rs` | the fit check: is the recording inside what the library can produce? |
//! | `mesh_order.rs` | does the recording mesh at the model's mesh order? |
//! | `evidence.rs` | what a report shows of the nearest signature (re-synthesized, analysed) |
//! | `bench_compare.rs` | the model at a recording's operating point beside the bench |

mod baseline;
mod bench_compare;
mod build;
mod cache;
mod compare;
mod draws;
mod evidence;
mod fit;
pub(crate) mod key;
mod measure;
mod mesh_order;
mod observability;
mod posterior;
mod result;
mod run;
mod segment_stats;
mod settings;
mod stated;
#[cfg(test)]
mod tests;
mod verdict;

pub use baseline::{Baseline, diagnose_calibrated};
pub use bench_compare::{Comparison, IndicatorRow, OrderRow, SegmentCompare, compare_to_model};
pub use build::{LibraryContext, Signature, SignatureSegment, build};
pub use cache::{CACHE_FORMAT, CacheStatus, Library, default_cache_dir, library};
pub use compare::compare;
pub use draws::Draw;
pub use evidence::{
    ReportEvidence, TRAJECTORY_S, TrajectoryStretch, report_evidence, trajectory_window,
};
pub use fit::{
    ChannelSwap, Deviation, FIT_P_MIN, FitCheck, LEVEL_MARGIN, RANGE_MARGIN_SPREADS, SegmentFit,
};
pub use key::{CODE_VERSION, CodeVersion, LibraryKey, SegmentPlan, TRANSITION_S, phase_kind};
pub use measure::{
    FeatureVector, MAX_COMPARED_SEGMENTS, Measured, MeasuredSegment, compared_segments,
    feature_vector, measure, measure_file, measure_file_with, measure_with, readable_feature_name,
    slice, vector_schema,
};
pub use mesh_order::{MeshOrderCheck, mesh_order_check, mesh_order_check_samples};
pub use result::{
    BaselineUse, DiagnoseOptions, Diagnosis, FeatureEvidence, PairObservability, SegmentResult,
    Verdict,
};
pub use run::{diagnose, diagnose_measured};
pub use settings::{BUNDLED_CONFIG, Nuisance, SignatureConfig};
pub use stated::{Stated, TORQUE_LIMIT_NM};
