//! `axlediag simulate`: one model run → time-history CSV, JSON summary, plots.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Args, ValueEnum};
use serde::Serialize;

use crate::cli::ModelArgs;
use axlediag::model::chaos::{self, Descriptors};
use axlediag::model::params::GearModel;
use axlediag::model::schedule::{CycleKind, OperatingPoint, TorqueSchedule};
use axlediag::model::simulate;
use axlediag::report::figures::{self, Case};
use axlediag::report::write::{self, CsvTable};

/// Test cycle flag.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CycleFlag {
    /// Constant torque.
    Constant,
    /// Drive, coast (−0.4 Tp), float (0 N·m), a third each.
    DriveCoastFloat,
    /// Drive then float.
    DriveFloat,
    /// Drive then coast.
    DriveCoast,
    /// Run-up 1300 → 3900 rpm under the drive torque (1 s holds at each end).
    RunUp,
    /// Calibration: the run-up, a 2 s ramp down to `--speed-rpm`, then drive, coast, drive and
    /// float for 3 s each (36 s by default).
    Calibration,
}

impl CycleFlag {
    /// The library's cycle kind.
    pub fn kind(self) -> CycleKind {
        match self {
            CycleFlag::Constant => CycleKind::Constant,
            CycleFlag::DriveCoastFloat => CycleKind::DriveCoastFloat,
            CycleFlag::DriveFloat => CycleKind::DriveFloat,
            CycleFlag::DriveCoast => CycleKind::DriveCoast,
            CycleFlag::RunUp => CycleKind::RunUp,
            CycleFlag::Calibration => CycleKind::Calibration,
        }
    }
}

/// Flags of `simulate`.
#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct SimulateArgs {
    /// Model and overrides.
    #[command(flatten)]
    pub model: ModelArgs,
    /// Pinion speed, rpm.
    #[arg(long, default_value_t = 1311.0)]
    pub speed_rpm: f64,
    /// Input (pinion) torque, N·m; the drive level of a cycle.
    #[arg(long, default_value_t = 284.0)]
    pub torque_nm: f64,
    /// Torque schedule.
    #[arg(long, value_enum, default_value_t = CycleFlag::Constant)]
    pub cycle: CycleFlag,
    /// Simulated time, s.
    #[arg(long, default_value_t = 1.0)]
    pub duration_s: f64,
    /// Time skipped before descriptors and plots, s (default: half the run).
    #[arg(long)]
    pub transient_s: Option<f64>,
    /// Rate of the time-history CSV, Hz, reached by anti-aliased decimation of the integration
    /// rate (1 / step, divided by an integer); 0 writes every integration step. Default: the
    /// highest such rate up to 20 000 Hz (20 000 Hz at the 5 µs step).
    #[arg(long)]
    pub sample_rate_hz: Option<f64>,
    /// Skip the largest Lyapunov exponent (halves the run time).
    #[arg(long)]
    pub no_lyapunov: bool,
    /// Output folder.
    #[arg(long, default_value = "runs/simulate")]
    pub out: PathBuf,
}

/// The JSON summary of a run.
#[derive(Debug, Serialize)]
pub struct RunSummary<'a> {
    /// Tool version.
    pub axlediag_version: &'static str,
    /// The model as used (SI).
    pub model: &'a GearModel,
    /// Operating point.
    pub operating_point: &'a OperatingPoint,
    /// Simulated time, s.
    pub duration_s: f64,
    /// Transient skipped, s.
    pub transient_s: f64,
    /// Mesh frequency Z1·n/60, Hz.
    pub mesh_hz: f64,
    /// Equivalent mass me, kg.
    pub equivalent_mass_kg: f64,
    /// Mesh natural frequency at k0, Hz.
    pub mesh_natural_hz: f64,
    /// Largest stable RK4 step, µs.
    pub max_stable_step_us: f64,
    /// Descriptors of the steady state.
    pub descriptors: &'a Descriptors,
}

/// A model run with its figures.
pub struct CaseRun {
    /// Full-rate trajectory.
    pub traj: simulate::Trajectory,
    /// Descriptors of the steady state.
    pub desc: Descriptors,
    /// Titles and kinematics for plots.
    pub case: Case,
}

/// `n = 1311 rpm, Tp = 284 N·m, b = 0.1 mm`.
pub fn case_title(model: &GearModel, op: &OperatingPoint) -> String {
    let tq = match &op.torque {
        TorqueSchedule::Constant(t) => format!("Tp = {} N·m", trim(*t)),
        TorqueSchedule::Cycle { phases, .. } => format!(
            "Tp = {} N·m cycle",
            trim(phases.first().map_or(0.0, |p| p.torque_nm))
        ),
    };
    let damping = match model.damping().mode {
        axlediag::model::params::DampingMode::Always => "",
        axlediag::model::params::DampingMode::ContactOnly => ", contact-only damping",
    };
    format!(
        "n = {} rpm, {tq}, b = {} mm{damping}",
        trim(op.speed_rpm),
        trim(model.backlash_m() * 1e3)
    )
}

fn trim(v: f64) -> String {
    let s = format!("{v:.4}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// The time-history CSV's columns, with their units.
const TIMESERIES_COLUMNS: [&str; 11] = [
    "t_s",
    "theta_p_rad",
    "thetadot_p_rad_s",
    "theta_g_rad",
    "thetadot_g_rad_s",
    "x_m",
    "xdot_m_s",
    "xddot_m_s2",
    "force_n",
    "contact",
    "torque_in_nm",
];

/// One time-history CSV row.
///
/// Numbers are written in the shortest form that reads back to the same `f64` (up to 17
/// significant digits): x sits on a ~100 µm static deflection, and fewer digits would hide
/// differences of a nanometre in its vibration.
fn timeseries_row(s: &simulate::Sample) -> [String; 11] {
    [
        format!("{:e}", s.t_s),
        format!("{:e}", s.theta_p_rad),
        format!("{:e}", s.thetadot_p_rad_s),
        format!("{:e}", s.theta_g_rad),
        format!("{:e}", s.thetadot_g_rad_s),
        format!("{:e}", s.x_m),
        format!("{:e}", s.xdot_m_s),
        format!("{:e}", s.xddot_m_s2),
        format!("{:e}", s.force_n),
        s.contact.code().to_string(),
        format!("{:e}", s.torque_in_nm),
    ]
}

/// Runs `simulate`.
///
/// # Errors
/// Bad flags, model errors, output errors.
pub fn run(a: &SimulateArgs) -> anyhow::Result<ExitCode> {
    let model = a.model.load()?;
    crate::cli::warn_about(&model);
    let op = OperatingPoint::new(
        a.speed_rpm,
        TorqueSchedule::named(a.cycle.kind(), a.torque_nm, a.duration_s),
    )?
    .with_speed_profile(a.cycle.kind().speed_profile(a.speed_rpm, a.duration_s));
    let transient_s = crate::cli::transient_s(a.transient_s, a.duration_s)?;
    let factor = match a.sample_rate_hz {
        Some(r) => decimation_factor(r, model.step_s())?,
        None => default_decimation(model.step_s()),
    };
    // Refused before anything is written or run.
    axlediag::model::stream::check_recorded_steps(a.duration_s, model.step_s())?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let csv = a.out.join("timeseries.csv");
    // The time history goes to disk as it is integrated; the figures see the run's last
    // `TAIL_STEPS` steps.
    let mut table = CsvTable::create(&csv, &TIMESERIES_COLUMNS)?;
    let streamed = axlediag::model::stream::simulate_streamed(
        &model,
        &op,
        (a.duration_s, transient_s),
        factor,
        |s| table.row(&timeseries_row(s)),
    )?;
    table.finish()?;
    // The one way every command names a regime (λ1 only where the window is steady).
    let desc = chaos::finish_case(
        streamed.descriptors,
        &model,
        &op,
        (transient_s, a.duration_s),
        if a.no_lyapunov {
            chaos::Lyapunov::Skip
        } else {
            chaos::Lyapunov::Compute
        },
    )?;
    let run = CaseRun {
        traj: streamed.tail,
        desc,
        case: Case {
            title: case_title(&model, &op),
            mesh_hz: f64::from(model.z_pinion()) * op.pinion_hz(),
            transient_s,
        },
    };
    let summary = RunSummary {
        axlediag_version: env!("CARGO_PKG_VERSION"),
        model: &model,
        operating_point: &op,
        duration_s: a.duration_s,
        transient_s,
        mesh_hz: run.case.mesh_hz,
        equivalent_mass_kg: model.equivalent_mass_kg(),
        mesh_natural_hz: model.mesh_natural_hz(),
        max_stable_step_us: model.max_stable_step_s() * 1e6,
        descriptors: &run.desc,
    };
    write::json(&a.out.join("summary.json"), &summary, "run summary")?;
    let files = figures::run_figures(&run.traj, &run.desc, &run.case, &a.out, "")?;
    print_descriptors(&run.case.title, &run.desc);
    if let Some(w) = run.desc.warning() {
        eprintln!("warning: {w}");
    }
    println!(
        "wrote {} ({} rows at {:.0} Hz), summary.json and {} plot files to {}",
        csv.display(),
        streamed.rows,
        1.0 / model.step_s() / factor as f64,
        files.len(),
        a.out.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// The time-history CSV's rate when none is asked for: at most this, Hz.
const DEFAULT_CSV_RATE_HZ: f64 = 20_000.0;

/// The smallest decimation factor that brings the integration rate to at most
/// [`DEFAULT_CSV_RATE_HZ`] (1 when the integration rate is already at or below it).
fn default_decimation(step_s: f64) -> usize {
    let full = 1.0 / step_s;
    ((full / DEFAULT_CSV_RATE_HZ) * (1.0 - 1e-9))
        .ceil()
        .max(1.0) as usize
}

/// Decimation factor that reaches `rate_hz` from the integration rate (0 → 1).
///
/// # Errors
/// [`axlediag::Error::InvalidArgument`] when the rate is not an integer divisor of 1/step.
pub fn decimation_factor(rate_hz: f64, step_s: f64) -> axlediag::Result<usize> {
    if rate_hz == 0.0 {
        return Ok(1);
    }
    let full = 1.0 / step_s;
    let f = (full / rate_hz).round();
    if !(rate_hz.is_finite()
        && rate_hz > 0.0
        && f >= 1.0
        && (full / f - rate_hz).abs() <= 1e-6 * rate_hz)
    {
        return Err(axlediag::Error::InvalidArgument {
            name: "--sample-rate-hz".into(),
            value: axlediag::error::fmt_num(rate_hz),
            allowed: format!(
                "0 (every step) or the integration rate {} Hz divided by an integer (e.g. {}, {}, {})",
                axlediag::error::fmt_num(full),
                axlediag::error::fmt_num(full),
                axlediag::error::fmt_num(full / 2.0),
                axlediag::error::fmt_num(full / 4.0)
            ),
        });
    }
    Ok(f as usize)
}

/// Prints the descriptors as a short human summary.
pub fn print_descriptors(title: &str, d: &Descriptors) {
    println!("{title}");
    println!(
        "  regime {:<16} Poincaré points {} (distinct {}), separated {:.1} %, back flank {:.1} %",
        d.regime.label(),
        d.poincare.len(),
        d.distinct_points,
        100.0 * d.separated_fraction,
        100.0 * d.back_flank_fraction
    );
    println!(
        "  ẋ RMS {:.4} m/s, peak {:.4} m/s; x mean {:.2} µm, std {:.3} µm; F/Fm RMS {:.3}, peak {:.3}; λ1 {}",
        d.xdot_rms_m_s,
        d.xdot_peak_m_s,
        d.x_mean_m * 1e6,
        d.x_std_m * 1e6,
        d.force_ratio_rms,
        d.force_ratio_peak,
        d.lyapunov_per_s
            .map_or("not computed".into(), |l| format!("{l:.1} 1/s"))
    );
}
