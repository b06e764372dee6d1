//! `axlediag identify`: an axle's own model from its calibration recording (run-up, reversals,
//! float) → an axle model file for `diagnose --axle`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Args;

use crate::cli::diagnose::LibraryArgs;
use axlediag::identify::{AxleModel, IdentifyOptions, identify};
use axlediag::ingest::ReadOptions;

/// Flags of `identify`.
#[derive(Debug, Args)]
pub struct IdentifyArgs {
    /// Calibration recording (`synth --cycle calibration` writes one): a run-up under drive
    /// torque with a tacho, the input torque and the housing's accelerometers.
    pub input: PathBuf,
    /// Model, housing, wear and signature settings.
    #[command(flatten)]
    pub library: LibraryArgs,
    /// Channel map (TOML) instead of the sidecar.
    #[arg(long)]
    pub channels: Option<PathBuf>,
    /// Total backlash measured at assembly, mm (build records carry it); without it the
    /// calibration is taken at the light class's middle level.
    #[arg(long)]
    pub backlash_mm: Option<f64>,
    /// Axle model file to write (default: axles/<serial>.toml, or axles/<recording stem>.toml).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Where the axle model of `rec_path` goes by default.
pub fn default_axle_path(serial: Option<&str>, rec_path: &Path) -> PathBuf {
    let stem = serial.map(str::to_string).unwrap_or_else(|| {
        rec_path
            .file_stem()
            .map_or("axle".into(), |s| s.to_string_lossy().into_owned())
    });
    // A serial comes from the data (a sidecar): never a path of its own.
    PathBuf::from("axles").join(format!(
        "{}.toml",
        axlediag::files::OutputNames::new().claim("", &stem)
    ))
}

/// Prints the identified parameters as a table.
pub fn print_axle(m: &AxleModel) {
    println!(
        "  run-up {:.0}–{:.0} rpm at {:.1} N·m; housing fit {} points {:.0}–{:.0} Hz, residual {:.2}; gear fit {} points, residual {:.2}; {:.1} s",
        m.run_up_rpm[0],
        m.run_up_rpm[1],
        m.torque_nm,
        m.housing_points,
        m.housing_band_hz[0],
        m.housing_band_hz[1],
        m.housing_residual_rms,
        m.gear_points,
        m.gear_residual_rms,
        m.elapsed_s
    );
    println!(
        "  {:<34} {:>9} {:>9}  {:<21} status",
        "parameter", "value", "± σ", "library draws"
    );
    for p in &m.parameters {
        let status = &p.status;
        println!(
            "  {:<34} {:>9.4} {:>9.4}  [{:>8.4}, {:>8.4}]  {status}",
            p.name, p.value, p.sigma, p.draw_range[0], p.draw_range[1]
        );
    }
}

/// Runs `identify`.
///
/// # Errors
/// Reading, identification and writing errors, naming the file.
pub fn run(a: &IdentifyArgs) -> anyhow::Result<ExitCode> {
    if a.library.axle.is_some() {
        anyhow::bail!(
            "identify writes an axle model (--out); --axle reads one, for diagnose and compare"
        );
    }
    let ctx = a.library.context()?;
    let rec = crate::cli::read_recording(
        &a.input,
        &ReadOptions {
            channel_map: a.channels.clone(),
            rate_hz: None,
        },
    )?;
    if let Some(b) = a.backlash_mm {
        crate::cli::arg_range("--backlash-mm", b, 1e-3, 1.0, "mm")?;
    }
    let opts = IdentifyOptions {
        backlash_mm: a.backlash_mm,
        ..IdentifyOptions::default()
    };
    let m = identify(&rec, &ctx, &opts)?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| default_axle_path(m.serial.as_deref(), &a.input));
    m.save(&out)?;
    println!(
        "identify: {} → {} (axle {})",
        a.input.display(),
        out.display(),
        m.serial.as_deref().unwrap_or("without serial")
    );
    print_axle(&m);
    Ok(ExitCode::SUCCESS)
}
