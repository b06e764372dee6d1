//! The paper's simulated cases (Fig. 4–15) and the supplementary ones that show where its claims
//! hold (light load, contact-only damping, torque reversal): their definitions and runs.

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::Serialize;

use super::claims::PaperRun;
use super::claims::claims;
use super::evidence;
use super::page::markdown;
use super::page::write_table;
use crate::error::{Error, Result};
use crate::model::chaos::{self, Descriptors};
use crate::model::params::{DampingMode, GearModel, StiffnessForm};
use crate::model::schedule::{CycleKind, OperatingPoint, TorqueSchedule};
use crate::model::shape;
use crate::model::simulate::{self, Trajectory};
use crate::report::figures::{self, Case};
use crate::report::write::{self};

/// One case of the paper run.
#[derive(Debug, Clone, Serialize)]
pub struct PaperCase {
    /// File prefix and table key, e.g. `fig04-05`.
    pub id: String,
    /// The paper's figures this case regenerates (empty for supplementary cases).
    pub figures: String,
    /// Pinion speed, rpm.
    pub speed_rpm: f64,
    /// Drive torque, N·m.
    pub torque_nm: f64,
    /// Total backlash, mm.
    pub backlash_mm: f64,
    /// Damping mode.
    pub damping: DampingMode,
    /// Torque schedule kind.
    pub cycle: CycleKind,
    /// Mesh stiffness form, when not the model file's.
    pub stiffness: Option<StiffnessForm>,
}

/// The paper's six cases, then the supplementary ones.
pub fn cases() -> Vec<PaperCase> {
    let c = |id: &str,
             figures: &str,
             n: f64,
             t: f64,
             b: f64,
             damping: DampingMode,
             cycle: CycleKind| PaperCase {
        id: id.into(),
        figures: figures.into(),
        speed_rpm: n,
        torque_nm: t,
        backlash_mm: b,
        damping,
        cycle,
        stiffness: None,
    };
    use CycleKind::{Constant, DriveCoast};
    use DampingMode::{Always, ContactOnly};
    let sine = |pc: PaperCase| PaperCase {
        stiffness: Some(StiffnessForm::Sine),
        ..pc
    };
    vec![
        c(
            "fig04-05",
            "Fig. 4, 5",
            1311.0,
            284.0,
            0.01,
            Always,
            Constant,
        ),
        c(
            "fig06-07",
            "Fig. 6, 7",
            1311.0,
            284.0,
            0.1,
            Always,
            Constant,
        ),
        c(
            "fig08-09",
            "Fig. 8, 9",
            1311.0,
            284.0,
            1.0,
            Always,
            Constant,
        ),
        c(
            "fig10-11",
            "Fig. 10, 11",
            2304.0,
            76.5,
            1.0,
            Always,
            Constant,
        ),
        c(
            "fig12-13",
            "Fig. 12, 13",
            2304.0,
            153.0,
            1.0,
            Always,
            Constant,
        ),
        c(
            "fig14-15",
            "Fig. 14, 15",
            3686.0,
            96.0,
            0.6,
            Always,
            Constant,
        ),
        c("s1-light-b0.01", "", 2304.0, 76.5, 0.01, Always, Constant),
        c("s2-light-b0.1", "", 2304.0, 76.5, 0.1, Always, Constant),
        c(
            "s3-contact-only-b0.1",
            "",
            2304.0,
            76.5,
            0.1,
            ContactOnly,
            Constant,
        ),
        c(
            "s4-contact-only-b1.0",
            "",
            2304.0,
            76.5,
            1.0,
            ContactOnly,
            Constant,
        ),
        c(
            "s5-contact-only-3686",
            "",
            3686.0,
            96.0,
            0.6,
            ContactOnly,
            Constant,
        ),
        c(
            "s6-reversal-b0.01",
            "",
            2304.0,
            76.5,
            0.01,
            Always,
            DriveCoast,
        ),
        c(
            "s7-reversal-b1.0",
            "",
            2304.0,
            76.5,
            1.0,
            Always,
            DriveCoast,
        ),
        sine(c(
            "s8-sine-b0.01",
            "",
            1311.0,
            284.0,
            0.01,
            Always,
            Constant,
        )),
    ]
}

/// Options of a paper run.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct PaperOptions {
    /// Simulated time per case, s.
    pub duration_s: f64,
    /// Transient skipped per constant-torque case, s.
    pub transient_s: f64,
    /// Write the figures (SVG + PNG).
    pub figures: bool,
    /// Speeds per sweep, from 1300 to 3900 rpm.
    pub sweep_steps: usize,
}

impl Default for PaperOptions {
    fn default() -> Self {
        PaperOptions {
            duration_s: 1.0,
            transient_s: 0.5,
            figures: true,
            sweep_steps: 27,
        }
    }
}

/// What one case produced.
#[derive(Debug, Clone, Serialize)]
pub struct CaseResult {
    /// The case.
    pub case: PaperCase,
    /// Descriptors of the analysed window (steady state; the whole run after 0.1 s for a
    /// torque-reversal case, so the reversal is inside it).
    pub descriptors: Descriptors,
    /// Dominant frequency of ẋ after the transient, Hz.
    pub dominant_hz: f64,
    /// Mesh frequency, Hz.
    pub mesh_hz: f64,
    /// Fraction of ẋ's AC power at harmonics 1..=10 of the forcing frequency, after the
    /// transient (element 0: the fundamental; 1.0 for an ellipse).
    pub xdot_harmonic_fractions: Vec<f64>,
    /// Figure files written.
    pub files: Vec<PathBuf>,
}

fn dominant_hz(traj: &Trajectory, transient_s: f64) -> Result<f64> {
    let spec = figures::xdot_spectrum(traj, transient_s)?;
    Ok(spec
        .iter()
        .skip(1)
        .fold(
            (0.0, 0.0),
            |(bf, ba), &(f, a)| if a > ba { (f, a) } else { (bf, ba) },
        )
        .0)
}

/// Harmonics of the forcing frequency whose share of ẋ's power a case reports.
pub const HARMONICS: usize = 10;

/// Runs one case.
///
/// # Errors
/// Model or output errors.
pub fn run_case(
    base: &GearModel,
    pc: &PaperCase,
    opts: &PaperOptions,
    out: &Path,
) -> Result<CaseResult> {
    let mut model = base
        .with_backlash_m(pc.backlash_mm * 1e-3)?
        .with_damping_mode(pc.damping);
    if let Some(form) = pc.stiffness {
        model = model.with_stiffness_form(form)?;
    }
    let op = OperatingPoint::new(
        pc.speed_rpm,
        TorqueSchedule::named(pc.cycle, pc.torque_nm, opts.duration_s),
    )?;
    let transient_s = if pc.cycle == CycleKind::Constant {
        opts.transient_s
    } else {
        0.1 * opts.duration_s
    };
    let traj = simulate::simulate(&model, &op, opts.duration_s, 1)?;
    let desc = chaos::case_descriptors(&traj, &model, &op, transient_s, chaos::Lyapunov::Compute)?;
    let mesh_hz = f64::from(model.z_pinion()) * op.pinion_hz();
    let mut files = Vec::new();
    if opts.figures {
        let damping = match (pc.damping, pc.stiffness) {
            (DampingMode::ContactOnly, _) => ", contact-only damping",
            (_, Some(StiffnessForm::Sine)) => ", sine stiffness",
            _ => "",
        };
        let cycle = match pc.cycle {
            CycleKind::Constant => String::new(),
            _ => ", drive → coast".into(),
        };
        let case = Case {
            title: format!(
                "n = {} rpm, Tp = {} N·m, b = {} mm{damping}{cycle}",
                pc.speed_rpm, pc.torque_nm, pc.backlash_mm
            ),
            mesh_hz,
            transient_s,
        };
        files = figures::run_figures(&traj, &desc, &case, out, &format!("{}_", pc.id))?;
    }
    let xdot_harmonic_fractions =
        shape::xdot_harmonic_fractions(&traj, transient_s, 1.0 / desc.forcing_period_s, HARMONICS)
            .unwrap_or_default();
    Ok(CaseResult {
        case: pc.clone(),
        xdot_harmonic_fractions,
        dominant_hz: dominant_hz(&traj, transient_s)?,
        mesh_hz,
        descriptors: desc,
        files,
    })
}

/// Runs every case (in parallel) and writes table, claims page and figures under `out`.
///
/// # Errors
/// Model or output errors, naming the case.
pub fn run(base: &GearModel, opts: &PaperOptions, out: &Path) -> Result<PaperRun> {
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let results: Vec<CaseResult> = cases()
        .par_iter()
        .map(|c| run_case(base, c, opts, out))
        .collect::<Result<_>>()?;
    let evidence = evidence::run(base, opts, out)?;
    let claims = claims(&results, &evidence)?;
    write_table(&out.join("cases.csv"), &results)?;
    std::fs::write(
        out.join("paper.md"),
        markdown(base, opts, &results, &evidence, &claims),
    )
    .map_err(|e| Error::io(out.join("paper.md"), e))?;
    let run = PaperRun {
        results,
        evidence,
        claims,
    };
    write::json(&out.join("paper.json"), &run, "paper run")?;
    Ok(run)
}
