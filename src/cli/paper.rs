//! `axlediag paper`: regenerate the paper's cases and its claims page.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use crate::cli::ModelArgs;
use axlediag::paper::{self, PaperOptions};

/// Flags of `paper`.
#[derive(Debug, Args)]
pub struct PaperArgs {
    /// Model and overrides (backlash is set per case).
    #[command(flatten)]
    pub model: ModelArgs,
    /// Simulated time per case, s.
    #[arg(long, default_value_t = 2.0)]
    pub duration_s: f64,
    /// Transient skipped per case, s (default: half the run).
    #[arg(long)]
    pub transient_s: Option<f64>,
    /// Speeds per sweep (1300 → 3900 rpm) for the bifurcation, speed and two-loop claims.
    #[arg(long, default_value_t = 27)]
    pub sweep_steps: usize,
    /// Skip the figures (table and claims only).
    #[arg(long)]
    pub no_plots: bool,
    /// Output folder.
    #[arg(long, default_value = "paper")]
    pub out: PathBuf,
}

/// Runs `paper`.
///
/// # Errors
/// Bad flags, model errors, output errors.
pub fn run(a: &PaperArgs) -> anyhow::Result<ExitCode> {
    let model = a.model.load()?;
    crate::cli::arg_range("duration-s", a.duration_s, 0.01, 100.0, "s")?;
    let transient_s = crate::cli::transient_s(a.transient_s, a.duration_s)?;
    let opts = PaperOptions {
        duration_s: a.duration_s,
        transient_s,
        figures: !a.no_plots,
        sweep_steps: a.sweep_steps,
    };
    crate::cli::arg_range("sweep-steps", a.sweep_steps as f64, 2.0, 1000.0, "")?;
    let run = paper::run(&model, &opts, &a.out)?;
    println!(
        "{:<22} {:>6} {:>6} {:>5} {:<13} {:<16} {:>9} {:>9} {:>10}",
        "case", "rpm", "N·m", "b mm", "damping", "regime", "separated", "ẋ RMS", "λ1 1/s"
    );
    for r in &run.results {
        let d = &r.descriptors;
        println!(
            "{:<22} {:>6} {:>6} {:>5} {:<13} {:<16} {:>8.1}% {:>9.4} {:>10}",
            r.case.id,
            r.case.speed_rpm,
            r.case.torque_nm,
            r.case.backlash_mm,
            format!("{:?}", r.case.damping),
            d.regime.label(),
            100.0 * d.separated_fraction,
            d.xdot_rms_m_s,
            d.lyapunov_per_s.map_or("–".into(), |l| format!("{l:.1}"))
        );
    }
    for r in &run.results {
        if let Some(w) = r.descriptors.warning() {
            eprintln!("warning: {}: {w}", r.case.id);
        }
    }
    println!();
    for c in &run.claims {
        println!("[{:?}] {}\n    {}", c.verdict, c.claim, c.evidence);
    }
    println!(
        "\nwrote {}/paper.md, cases.csv, paper.json and {} plot files",
        a.out.display(),
        run.plot_files().len()
    );
    Ok(ExitCode::SUCCESS)
}
