//! The evidence a diagnosis report shows beyond the diagnosis itself: the nearest signature
//! re-synthesized (the library keeps features, not signals) and analysed beside the recording,
//! and a stretch of its model trajectory. Computed here so that `report` only presents.

use crate::diagnose::{Diagnosis, Library, LibraryContext, SegmentResult};
use crate::error::Result;
use crate::features::{Analysis, BlockOptions, FeatureOptions, Regime, analyze_recording};
use crate::ingest::Recording;
use crate::model::OperatingPoint;
use crate::model::simulate;

/// Longest stretch of trajectory kept for the phase plane and 3-D plots, s.
const TRAJECTORY_S: f64 = 0.05;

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
    /// The nearest signature's whole-file analysis.
    pub signature: Analysis,
    /// Its model trajectory right after the most telling segment starts (none when no segment
    /// was compared).
    pub trajectory: Option<TrajectoryStretch>,
}

/// Re-synthesizes the nearest signature of `d`, analyses it and `rec` by the same code (with
/// `opts`, those `rec` was measured with), and
/// simulates its model over the first [`TRAJECTORY_S`] of the segment that tells the wear levels
/// apart most.
///
/// # Errors
/// The synthesis's, the analysis's and the model's errors.
pub fn report_evidence(
    d: &Diagnosis,
    rec: &Recording,
    lib: &Library,
    ctx: &LibraryContext,
    opts: &FeatureOptions,
) -> Result<ReportEvidence> {
    let (g, r) = d.nearest;
    let b = lib.grid_backlash_mm[g];
    let draw = &lib.draws[r];
    let (sig_rec, _) = ctx.synthesize(&lib.key, b, draw, 0.0)?;
    let sig_model = draw.model(&ctx.model, &ctx.wear, b, ctx.config.step_s)?;
    let measured = analyze_recording(rec, opts, &BlockOptions::default())?;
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
            let t0 = seg.window_s.0;
            let t1 = (t0 + TRAJECTORY_S).min(seg.window_s.1.max(t0 + 0.01));
            let traj = simulate::simulate(&sig_model, &op, t1 + 0.001, 1)?;
            let points: Vec<(f64, f64, f64)> = traj
                .t_s
                .iter()
                .zip(&traj.x_m)
                .zip(&traj.xdot_m_s)
                .filter(|((t, _), _)| **t >= t0 && **t <= t1)
                .map(|((t, x), v)| (x * 1e3, *v, *t))
                .collect();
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
        signature,
        trajectory,
    })
}
