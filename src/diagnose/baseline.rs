//! Diagnosis against a baseline recording of the same axle: segments compared on their
//! differences to the baseline's, which cancels the axle's own transfer path and build.

use std::path::{Path, PathBuf};

use super::compare::compare;
use super::result::BaselineUse;
use super::result::DiagnoseOptions;
use super::result::Diagnosis;
use crate::diagnose::{
    FeatureVector, Library, LibraryContext, LibraryKey, Measured, library, measure,
};
use crate::error::Result;
use crate::ingest::Recording;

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
    let (lib, status) = library(ctx, &key, opts.cache_dir.as_deref(), &opts.progress)?;
    let b = ctx.config.baseline_backlash_mm;
    let base_key =
        LibraryKey::for_recording(&baseline.source, &baseline.measured, ctx)?.baseline_reference(b);
    let (reference, ref_status) =
        library(ctx, &base_key, opts.cache_dir.as_deref(), &opts.progress)?;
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
