//! The runs the claims need beyond the cases: speed sweeps at fixed load and backlash (the
//! bifurcation diagrams the bifurcation, chaos, two-parabola and speed claims are judged on) and
//! a backlash series across a drive → coast reversal (the impact claim).

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::Serialize;

use super::cases::PaperOptions;
use crate::error::Result;
use crate::model::chaos::{self, AnalysisOptions, Descriptors, SweepParam, SweepPoint};
use crate::model::impacts::{self, BackFlankImpacts};
use crate::model::params::GearModel;
use crate::model::schedule::{
    CycleKind, OperatingPoint, RUNUP_FROM_RPM, RUNUP_TO_RPM, TorqueSchedule,
};
use crate::model::simulate;
use crate::report::plot::{LinePlot, ScatterPlot, Series};

/// (input torque N·m, backlash mm) of the speed sweeps, paper damping: light load (the paper's
/// Fig. 10 torque) at small, moderate and severe wear, and the rated torque at severe wear.
pub const SPEED_SWEEPS: [(f64, f64); 4] = [(76.5, 0.01), (76.5, 0.1), (76.5, 1.0), (284.0, 1.0)];

/// Backlash values of the reversal series, mm (the paper's Table 1 range).
pub const REVERSAL_BACKLASH_MM: [f64; 5] = [0.01, 0.03, 0.1, 0.3, 1.0];
/// Pinion speed of the reversal series, rpm: the bench test's (Fig. 18–19).
pub const REVERSAL_SPEED_RPM: f64 = 2304.0;
/// Drive torque of the reversal series, N·m: the bench test's (Fig. 18–19); coast is −0.4 of it.
pub const REVERSAL_TORQUE_NM: f64 = 153.0;

/// One speed sweep at fixed load and backlash.
#[derive(Debug, Clone, Serialize)]
pub struct SpeedSweep {
    /// Input torque, N·m.
    pub torque_nm: f64,
    /// Backlash, mm.
    pub backlash_mm: f64,
    /// The points, in speed order.
    pub points: Vec<SweepPoint>,
    /// Bifurcation diagram files.
    pub files: Vec<PathBuf>,
}

impl SpeedSweep {
    /// (speed rpm, descriptors) of the points that ran.
    pub fn ok(&self) -> Vec<(f64, &Descriptors)> {
        self.points
            .iter()
            .filter_map(|p| p.result.as_ref().ok().map(|d| (p.value, d)))
            .collect()
    }

    /// File stem: `sweep_T76.5_b1.0`.
    pub fn stem(&self) -> String {
        format!("sweep_T{}_b{}", self.torque_nm, self.backlash_mm)
    }
}

/// Back-flank strikes at one backlash across a drive → coast reversal.
#[derive(Debug, Clone, Serialize)]
pub struct ReversalImpacts {
    /// Backlash, mm.
    pub backlash_mm: f64,
    /// Strikes after the first tenth of the run.
    pub impacts: BackFlankImpacts,
}

/// Everything the claims are judged on besides the cases.
#[derive(Debug, Clone, Serialize)]
pub struct Evidence {
    /// The speed sweeps, in [`SPEED_SWEEPS`] order.
    pub sweeps: Vec<SpeedSweep>,
    /// The reversal series, in [`REVERSAL_BACKLASH_MM`] order.
    pub reversal: Vec<ReversalImpacts>,
    /// ẋ RMS against speed, one series per sweep.
    pub files: Vec<PathBuf>,
}

impl Evidence {
    /// Every plot file written.
    pub fn all_files(&self) -> impl Iterator<Item = &PathBuf> {
        self.sweeps
            .iter()
            .flat_map(|s| s.files.iter())
            .chain(self.files.iter())
    }

    /// The sweep at (torque, backlash), if run.
    pub fn sweep(&self, torque_nm: f64, backlash_mm: f64) -> Option<&SpeedSweep> {
        self.sweeps
            .iter()
            .find(|s| s.torque_nm == torque_nm && s.backlash_mm == backlash_mm)
    }
}

/// Runs the sweeps and the reversal series; writes their plots under `out` when asked.
///
/// # Errors
/// Model or output errors (a sweep point that diverges is kept as its error).
pub fn run(base: &GearModel, opts: &PaperOptions, out: &Path) -> Result<Evidence> {
    let speeds = chaos::sweep_values(RUNUP_FROM_RPM, RUNUP_TO_RPM, opts.sweep_steps, false)?;
    let aopts = AnalysisOptions {
        transient_s: opts.transient_s,
        lyapunov: true,
    };
    let mut sweeps = Vec::new();
    for &(torque_nm, backlash_mm) in &SPEED_SWEEPS {
        let model = base.with_backlash_m(backlash_mm * 1e-3)?;
        let op = OperatingPoint::constant(RUNUP_FROM_RPM, torque_nm)?;
        let points = chaos::sweep(
            &model,
            &op,
            SweepParam::SpeedRpm,
            &speeds,
            opts.duration_s,
            &aopts,
            &|| {},
        );
        let mut s = SpeedSweep {
            torque_nm,
            backlash_mm,
            points,
            files: Vec::new(),
        };
        if opts.figures {
            s.files = bifurcation_plot(&s, &out.join(format!("{}_bifurcation", s.stem())))?;
        }
        sweeps.push(s);
    }
    let reversal = REVERSAL_BACKLASH_MM
        .par_iter()
        .map(|&b| reversal_impacts(base, b, opts.duration_s))
        .collect::<Result<Vec<_>>>()?;
    let mut ev = Evidence {
        sweeps,
        reversal,
        files: Vec::new(),
    };
    if opts.figures {
        ev.files = rms_plot(&ev, &out.join("sweep_xdot_rms"))?;
    }
    Ok(ev)
}

/// Back-flank strikes at `backlash_mm` over a drive → coast run at the bench point.
///
/// # Errors
/// Model errors.
pub fn reversal_impacts(
    base: &GearModel,
    backlash_mm: f64,
    duration_s: f64,
) -> Result<ReversalImpacts> {
    let model = base.with_backlash_m(backlash_mm * 1e-3)?;
    let op = OperatingPoint::new(
        REVERSAL_SPEED_RPM,
        TorqueSchedule::named(CycleKind::DriveCoast, REVERSAL_TORQUE_NM, duration_s),
    )?;
    let traj = simulate::simulate(&model, &op, duration_s, 1)?;
    Ok(ReversalImpacts {
        backlash_mm,
        impacts: impacts::back_flank_impacts(&traj, model.equivalent_mass_kg(), 0.1 * duration_s),
    })
}

fn bifurcation_plot(s: &SpeedSweep, stem: &Path) -> Result<Vec<PathBuf>> {
    let half_b = 0.5 * s.backlash_mm * 1e-3;
    ScatterPlot {
        title: format!(
            "Bifurcation diagram — Poincaré x − b/2 vs speed (Tp = {} N·m, b = {} mm)",
            s.torque_nm, s.backlash_mm
        ),
        x_label: "pinion speed (rpm)".into(),
        y_label: "Poincaré section x − b/2 (µm; < 0: separated)".into(),
        groups: vec![Series {
            name: String::new(),
            points: s
                .ok()
                .iter()
                .flat_map(|(v, d)| d.poincare.iter().map(move |q| (*v, (q[0] - half_b) * 1e6)))
                .collect(),
        }],
        log_x: false,
        radius: 2,
    }
    .write(stem)
}

fn rms_plot(ev: &Evidence, stem: &Path) -> Result<Vec<PathBuf>> {
    LinePlot {
        title: "ẋ RMS against pinion speed at fixed load and backlash (paper damping)".into(),
        x_label: "pinion speed (rpm)".into(),
        y_label: "ẋ RMS (m/s)".into(),
        series: ev
            .sweeps
            .iter()
            .map(|s| Series {
                name: format!("Tp = {} N·m, b = {} mm", s.torque_nm, s.backlash_mm),
                points: s.ok().iter().map(|(v, d)| (*v, d.xdot_rms_m_s)).collect(),
            })
            .collect(),
        ..LinePlot::default()
    }
    .write(stem)
}
