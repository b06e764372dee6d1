//! The evidence a diagnosis report shows beyond the diagnosis itself: the nearest signature
//! re-synthesized (the library keeps features, not signals) and analysed beside the recording,
//! and a stretch of its model trajectory. Computed here so that `report` only presents.

use crate::diagnose::{Diagnosis, Library, LibraryContext, SegmentResult};
use crate::error::Result;
use crate::features::{Analysis, BlockOptions, FeatureOptions, Regime, analyze_recording};
use crate::model::OperatingPoint;
use crate::model::simulate;

/// Longest stretch of trajectory kept for the phase plane and 3-D plots, s.
pub const TRAJECTORY_S: f64 = 0.05;

/// The stretch of model trajectory a report shows for a compared window `window_s` = (start,
/// end), s: from the window's start, [`TRAJECTORY_S`] long (at least 10 ms, never past the
/// window's end unless it is shorter than that).
pub fn trajectory_window(window_s: (f64, f64)) -> (f64, f64) {
    let t0 = window_s.0;
    (t0, (t0 + TRAJECTORY_S).min(window_s.1.max(t0 + 0.01)))
}

/// A stretch of the nearest signature's model trajectory.
#[derive(Debug, Clone)]
pub struct TrajectoryStretch {
    /// Index of the segment it starts in (the segment whose likelihood spreads most).
    pub segment: usize,
    /// Regime of that segment.
    pub regime: Regime,
    /// Start, s.
    pub t0_s: f64,
    /// End, s.
    pub t1_s: f64,
    /// (x in mm, ẋ in m/s, t in s) at every model step in [t0, t1].
    pub points: Vec<(f64, f64, f64)>,
}

/// What a diagnosis report shows of the nearest signature.
#[derive(Debug, Clone)]
pub struct ReportEvidence {
    /// Backlash of the nearest signature, mm.
    pub backlash_mm: f64,
    /// Wear levels in the library.
    pub grid_levels: usize,
    /// Nuisance draws per wear level.
    pub draws: usize,
    /// Pinion teeth of the model.
    pub z_pinion: u32,
    /// Largest backlash of a light wear class, mm.
    pub light_max_backlash_mm: f64,
    /// Largest backlash of a moderate wear class, mm.
    pub moderate_max_backlash_mm: f64,
    /// The recording's whole-file analysis.
    pub measured: Analysis,
    /// What the nearest signature was re-synthesized over: its simulated length, s (the
    /// compared segments' schedule, at most
    /// [`crate::diagnose::MAX_COMPARED_SEGMENTS`] segments; the library's own signatures are as
    /// long).
    pub signature_s: f64,
    /// The recording's span the compared segments cover, s: (first start, last end).
    pub compared_span_s: (f64, f64),
    /// Regime segments after the compared ones, not compared.
    pub segments_left_out: usize,
    /// The nearest signature's whole-file analysis.
    pub signature: Analysis,
    /// Its model trajectory right after the most telling segment starts (none when no segment
    /// was compared).
    pub trajectory: Option<TrajectoryStretch>,
}

/// Re-synthesizes the nearest signature of `d` (over the compared segments' schedule, as the
/// library built it: bounded by [`crate::diagnose::MAX_COMPARED_SEGMENTS`], whatever the
/// recording's length), analyses it by the same code as the recording (`measured`, analysed
/// with `opts`), and simulates its model up to [`trajectory_window`] of the segment that tells
/// the wear levels apart most, keeping only that stretch.
///
/// # Errors
/// The synthesis's, the analysis's and the model's errors.
pub fn report_evidence(
    d: &Diagnosis,
    measured: Analysis,
    lib: &Library,
    ctx: &LibraryContext,
    opts: &FeatureOptions,
) -> Result<ReportEvidence> {
    let (g, r) = d.nearest;
    let b = lib.grid_backlash_mm[g];
    let draw = &lib.draws[r];
    let (sig_rec, _) = ctx.synthesize(&lib.key, b, draw, 0.0)?;
    let signature_s = sig_rec.duration_s();
    let sig_model = draw.model(&ctx.model, &ctx.wear, b, ctx.config.step_s)?;
    let signature = analyze_recording(&sig_rec, opts, &BlockOptions::default())?;
    let spread = |s: &SegmentResult| {
        let lo = s
            .log_likelihood
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        let hi = s
            .log_likelihood
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        hi - lo
    };
    let seg = d
        .segments
        .iter()
        .filter(|s| s.skipped.is_none())
        .max_by(|a, b| spread(a).total_cmp(&spread(b)));
    let trajectory = match seg {
        Some(seg) => {
            // Simulate the same schedule up to the end of this segment's window.
            let op = OperatingPoint::new(lib.key.speed_rpm, lib.key.schedule())?;
            let (t0, t1) = trajectory_window(seg.window_s);
            // Only the stretch is kept: the run before it is integrated, not stored.
            let mut points: Vec<(f64, f64, f64)> = Vec::new();
            simulate::run_with(&sig_model, &op, t1 + 0.001, |sys, t, y, exc| {
                if t >= t0 && t <= t1 {
                    let (x, v) = sys.relative(y, exc);
                    points.push((x * 1e3, v, t));
                }
            })?;
            Some(TrajectoryStretch {
                segment: seg.index,
                regime: seg.regime,
                t0_s: t0,
                t1_s: t1,
                points,
            })
        }
        None => None,
    };
    Ok(ReportEvidence {
        backlash_mm: b,
        grid_levels: lib.grid_backlash_mm.len(),
        draws: lib.draws.len(),
        z_pinion: ctx.model.z_pinion(),
        light_max_backlash_mm: ctx.wear.light_max_backlash_mm,
        moderate_max_backlash_mm: ctx.wear.moderate_max_backlash_mm,
        measured,
        signature_s,
        compared_span_s: (
            d.segments.first().map_or(0.0, |s| s.t_start_s),
            d.segments.last().map_or(0.0, |s| s.t_end_s),
        ),
        segments_left_out: d.segments_left_out,
        signature,
        trajectory,
    })
}
