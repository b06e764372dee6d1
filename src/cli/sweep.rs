//! `axlediag sweep`: a parameter sweep in parallel → bifurcation diagram and regime table.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, ValueEnum};

use crate::cli::ModelArgs;
use axlediag::model::chaos::{self, AnalysisOptions, SweepParam};
use axlediag::model::schedule::OperatingPoint;
use axlediag::report::plot::{ScatterPlot, Series};
use axlediag::report::write::CsvTable;

/// Parameter flag.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ParamFlag {
    /// Total backlash, mm.
    BacklashMm,
    /// Pinion speed, rpm.
    SpeedRpm,
    /// Input torque, N·m.
    TorqueNm,
}

/// Flags of `sweep`.
#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct SweepArgs {
    /// Model and overrides.
    #[command(flatten)]
    pub model: ModelArgs,
    /// Parameter to vary.
    #[arg(long, value_enum)]
    pub param: ParamFlag,
    /// First value, in the parameter's unit.
    #[arg(long)]
    pub from: f64,
    /// Last value.
    #[arg(long)]
    pub to: f64,
    /// Number of values.
    #[arg(long, default_value_t = 50)]
    pub steps: usize,
    /// Log-spaced values.
    #[arg(long)]
    pub log: bool,
    /// Pinion speed, rpm (fixed unless swept).
    #[arg(long, default_value_t = 2304.0)]
    pub speed_rpm: f64,
    /// Input torque, N·m (fixed unless swept).
    #[arg(long, default_value_t = 76.5)]
    pub torque_nm: f64,
    /// Simulated time per point, s.
    #[arg(long, default_value_t = 1.0)]
    pub duration_s: f64,
    /// Transient skipped per point, s (default: half the run).
    #[arg(long)]
    pub transient_s: Option<f64>,
    /// Skip the Lyapunov exponent (halves the time; a point without a period is then `aperiodic`).
    #[arg(long)]
    pub no_lyapunov: bool,
    /// Output folder.
    #[arg(long, default_value = "runs/sweep")]
    pub out: PathBuf,
}

/// Runs `sweep`.
///
/// # Errors
/// Bad flags, model errors, output errors. A point whose run diverges is a row with its error.
pub fn run(a: &SweepArgs) -> anyhow::Result<ExitCode> {
    let model = a.model.load()?;
    crate::cli::warn_about(&model);
    let param = match a.param {
        ParamFlag::BacklashMm => SweepParam::BacklashMm,
        ParamFlag::SpeedRpm => SweepParam::SpeedRpm,
        ParamFlag::TorqueNm => SweepParam::TorqueNm,
    };
    let op = OperatingPoint::constant(a.speed_rpm, a.torque_nm)?;
    let values = chaos::sweep_values(a.from, a.to, a.steps, a.log)?;
    let transient_s = crate::cli::transient_s(a.transient_s, a.duration_s)?;
    let opts = AnalysisOptions {
        transient_s,
        lyapunov: !a.no_lyapunov,
    };
    let bar = indicatif::ProgressBar::new(values.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} points, {elapsed} elapsed, ~{eta} left",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let points = chaos::sweep(&model, &op, param, &values, a.duration_s, &opts, &|| {
        bar.inc(1)
    });
    bar.finish_and_clear();

    std::fs::create_dir_all(&a.out).map_err(|e| axlediag::Error::io(&a.out, e))?;
    let csv = a.out.join("regimes.csv");
    let mut t = CsvTable::create(
        &csv,
        &[
            param.name(),
            "regime",
            "period",
            "distinct_points",
            "separated_fraction",
            "back_flank_fraction",
            "lyapunov_per_s",
            "xdot_rms_m_s",
            "force_ratio_peak",
            "error",
        ],
    )?;
    let mut scatter = Vec::new();
    let mut failed = 0;
    let mut counts = std::collections::BTreeMap::<String, usize>::new();
    for p in &points {
        match &p.result {
            Ok(d) => {
                *counts.entry(d.regime.label()).or_default() += 1;
                let period = match d.regime {
                    chaos::Regime::Periodic { n } => n.to_string(),
                    _ => String::new(),
                };
                t.row(&[
                    format!("{}", p.value),
                    d.regime.label(),
                    period,
                    d.distinct_points.to_string(),
                    format!("{:.5}", d.separated_fraction),
                    format!("{:.5}", d.back_flank_fraction),
                    d.lyapunov_per_s
                        .map_or(String::new(), |l| format!("{l:.3}")),
                    format!("{:.6}", d.xdot_rms_m_s),
                    format!("{:.5}", d.force_ratio_peak),
                    String::new(),
                ])?;
                // x − b/2: the drive-flank deflection, so a backlash sweep does not just show b/2.
                let half_b = 0.5
                    * if param == SweepParam::BacklashMm {
                        p.value * 1e-3
                    } else {
                        model.backlash_m()
                    };
                scatter.extend(d.poincare.iter().map(|q| (p.value, (q[0] - half_b) * 1e6)));
            }
            Err(e) => {
                failed += 1;
                eprintln!("{} = {}: {e}", param.name(), p.value);
                t.row(&[
                    format!("{}", p.value),
                    "failed".into(),
                    String::new(),
                    String::new(),
                    String::new(),
                    String::new(),
                    String::new(),
                    String::new(),
                    String::new(),
                    e.clone(),
                ])?;
            }
        }
    }
    t.finish()?;
    let fixed = match param {
        SweepParam::BacklashMm => format!("n = {} rpm, Tp = {} N·m", a.speed_rpm, a.torque_nm),
        SweepParam::SpeedRpm => format!(
            "Tp = {} N·m, b = {} mm",
            a.torque_nm,
            model.backlash_m() * 1e3
        ),
        SweepParam::TorqueNm => {
            format!(
                "n = {} rpm, b = {} mm",
                a.speed_rpm,
                model.backlash_m() * 1e3
            )
        }
    };
    let files = ScatterPlot {
        title: format!(
            "Bifurcation diagram — Poincaré x − b/2 vs {} ({fixed})",
            // The axis name without its unit: `pinion speed`, not the flag's `speed-rpm`.
            param
                .axis_label()
                .split(" (")
                .next()
                .unwrap_or(param.name())
        ),
        x_label: param.axis_label().into(),
        y_label: "Poincaré section x − b/2 (µm; < 0: separated)".into(),
        groups: vec![Series {
            name: String::new(),
            points: scatter,
        }],
        log_x: a.log,
        radius: 2,
    }
    .write(&a.out.join("bifurcation"))?;
    let summary: Vec<String> = counts.iter().map(|(k, v)| format!("{k}: {v}")).collect();
    println!(
        "{} points ({}); {failed} failed",
        points.len(),
        summary.join(", ")
    );
    println!(
        "wrote {} and {} plot files to {}",
        csv.display(),
        files.len(),
        a.out.display()
    );
    Ok(if failed > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}
