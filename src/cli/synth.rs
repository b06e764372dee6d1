//! `axlediag synth`: a bench-like 11-channel recording from the gear model, with its sidecar and
//! ground truth; `--dataset spec.toml` generates a whole labelled data set instead.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::{Args, ValueEnum};

use crate::cli::ModelArgs;
use crate::cli::simulate::CycleFlag;
use axlediag::bench::dataset::DatasetSpec;
use axlediag::bench::endurance::EnduranceSpec;
use axlediag::bench::{
    Housing, Sidecar, SpeedDrift, SynthConfig, SynthFormat, real_time_factor, synthesize,
};
use axlediag::model::schedule::CycleKind;
use axlediag::model::wear::{WearClass, WearModel};

/// The bundled housing model, used when `--housing` is not given and the default path is absent.
const BUNDLED_HOUSING: &str = include_str!("../../models/housing-9x43.toml");
/// Where the bundled housing model lives in a checkout.
pub const DEFAULT_HOUSING_PATH: &str = "models/housing-9x43.toml";
/// The bundled wear mapping.
const BUNDLED_WEAR: &str = include_str!("../../models/wear.toml");
/// Where the bundled wear mapping lives in a checkout.
pub const DEFAULT_WEAR_PATH: &str = "models/wear.toml";

/// Wear class flag.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum WearFlag {
    /// b ≤ 0.05 mm.
    Light,
    /// 0.05 < b ≤ 0.3 mm.
    Moderate,
    /// b > 0.3 mm.
    Severe,
}

impl WearFlag {
    pub(crate) fn class(self) -> WearClass {
        match self {
            WearFlag::Light => WearClass::Light,
            WearFlag::Moderate => WearClass::Moderate,
            WearFlag::Severe => WearClass::Severe,
        }
    }
}

/// Output format flag.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FormatFlag {
    /// 16-bit PCM WAV.
    Pcm16,
    /// 32-bit float WAV.
    Float32,
    /// CSV with a time_s column.
    Csv,
}

/// Flags of `synth`.
#[derive(Debug, Args)]
pub struct SynthArgs {
    /// Model and overrides (`--backlash-mm` sets the wear level's backlash).
    #[command(flatten)]
    pub model: ModelArgs,
    /// Housing transfer-path and sensor model (TOML). Default: models/housing-9x43.toml or the built-in copy.
    #[arg(long)]
    pub housing: Option<PathBuf>,
    /// Wear mapping (TOML). Default: models/wear.toml or the built-in copy.
    #[arg(long)]
    pub wear_model: Option<PathBuf>,
    /// Wear class: its representative level (with `--backlash-mm`, that backlash instead). With
    /// `--endurance`: every recording at this class's level (no wear growth along the run).
    #[arg(long, value_enum)]
    pub wear: Option<WearFlag>,
    /// Pinion speed, rpm.
    #[arg(long, default_value_t = 2304.0)]
    pub speed_rpm: f64,
    /// Drive input torque, N·m (coast −0.4×, float 0).
    #[arg(long, default_value_t = 153.0)]
    pub torque_nm: f64,
    /// Test cycle.
    #[arg(long, value_enum, default_value_t = CycleFlag::DriveCoastFloat)]
    pub cycle: CycleFlag,
    /// Recording length, s (default 10; 4 with `--endurance`).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Seed of every random draw.
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    /// Output sample rate of one recording, Hz (the paper's bench: 4000; benches record at
    /// 10 000–51 200; data sets and endurance runs use their own). The
    /// model step is shortened where it does not divide the sample period.
    #[arg(long, default_value_t = 4000.0)]
    pub rate_hz: f64,
    /// Slow speed drift amplitude, % of the nominal speed.
    #[arg(long, default_value_t = 0.0)]
    pub drift_percent: f64,
    /// Speed drift period, s.
    #[arg(long, default_value_t = 4.0)]
    pub drift_period_s: f64,
    /// Factor on every sensor noise level.
    #[arg(long, default_value_t = 1.0)]
    pub noise_scale: f64,
    /// Input torque ripple β at 2× shaft speed (default: the housing file's bench value).
    #[arg(long)]
    pub torque_ripple_beta: Option<f64>,
    /// Output format (default: csv for a .csv name, else pcm16).
    #[arg(long, value_enum)]
    pub format: Option<FormatFlag>,
    /// Do not write the sidecar (then float32 or csv: the reader assumes the paper layout).
    #[arg(long)]
    pub no_sidecar: bool,
    /// Generate the data set described by this spec instead of one recording (`--out` is the folder).
    #[arg(long)]
    pub dataset: Option<PathBuf>,
    /// Generate an endurance run instead of one recording: `--axles` axles, `--recordings` each,
    /// wear growing along the run (held at `--wear`'s level when given), sidecars with `axle_serial` and `start_time` (`--out` is the folder).
    #[arg(long, conflicts_with = "dataset")]
    pub endurance: bool,
    /// Endurance run: axles on the bench.
    #[arg(long, default_value_t = 2, requires = "endurance")]
    pub axles: usize,
    /// Endurance run: recordings per axle.
    #[arg(long, default_value_t = 12, requires = "endurance")]
    pub recordings: usize,
    /// Endurance run: time between an axle's recordings, s.
    #[arg(long, default_value_t = 7200.0, requires = "endurance")]
    pub interval_s: f64,
    /// Output recording (`run.wav`, `run.csv`), or the folder with `--dataset` or `--endurance`.
    #[arg(long)]
    pub out: PathBuf,
}

pub(crate) fn load_housing(p: Option<&Path>) -> axlediag::Result<Housing> {
    match p {
        Some(p) => Housing::load(p),
        None if Path::new(DEFAULT_HOUSING_PATH).exists() => {
            Housing::load(Path::new(DEFAULT_HOUSING_PATH))
        }
        None => Housing::from_toml_str(BUNDLED_HOUSING, Path::new("<built-in housing-9x43.toml>")),
    }
}

pub(crate) fn load_wear(p: Option<&Path>) -> axlediag::Result<WearModel> {
    match p {
        Some(p) => WearModel::load(p),
        None if Path::new(DEFAULT_WEAR_PATH).exists() => {
            WearModel::load(Path::new(DEFAULT_WEAR_PATH))
        }
        None => WearModel::from_toml_str(BUNDLED_WEAR, Path::new("<built-in wear.toml>")),
    }
}

/// Runs `synth`.
///
/// # Errors
/// Any library error, with the file involved.
pub fn run(a: &SynthArgs) -> anyhow::Result<ExitCode> {
    if let Some(spec) = &a.dataset {
        return run_dataset(spec, &a.out);
    }
    if a.endurance {
        return run_endurance(a);
    }
    let base = a.model.load()?;
    crate::cli::warn_about(&base);
    let housing = load_housing(a.housing.as_deref())?;
    let wear = load_wear(a.wear_model.as_deref())?;
    let level = wear.level(a.wear.map(WearFlag::class), a.model.backlash_mm)?;
    if let Some(req) = level.requested_class
        && req != level.class
    {
        eprintln!(
            "warning: --wear {req} with --backlash-mm {} mm: the recording is labelled {} by the thresholds",
            level.effects.backlash_mm, level.class
        );
    }
    let model = level.apply(&base, &wear.base_error_profile)?;
    let cfg = SynthConfig {
        speed_rpm: a.speed_rpm,
        torque_nm: a.torque_nm,
        cycle: a.cycle.kind(),
        duration_s: a.duration_s.unwrap_or(match a.cycle.kind() {
            CycleKind::RunUp => 22.0,
            CycleKind::Calibration => 36.0,
            _ => 10.0,
        }),
        seed: a.seed,
        drift: SpeedDrift {
            amplitude_percent: a.drift_percent,
            period_s: a.drift_period_s,
        },
        noise_scale: a.noise_scale,
        torque_ripple_beta: a.torque_ripple_beta,
        sample_rate_hz: a.rate_hz,
        ..SynthConfig::default()
    };
    let is_csv = a
        .out
        .file_name()
        .is_some_and(|n| n.to_string_lossy().to_ascii_lowercase().ends_with(".csv"));
    let format = match a.format {
        Some(FormatFlag::Pcm16) => SynthFormat::Pcm16,
        Some(FormatFlag::Float32) => SynthFormat::Float32,
        Some(FormatFlag::Csv) => SynthFormat::Csv,
        None if is_csv => SynthFormat::Csv,
        None => SynthFormat::Pcm16,
    };
    let sidecar = if a.no_sidecar {
        Sidecar::Omit
    } else {
        Sidecar::Write
    };
    if let Some(dir) = a.out.parent()
        && !dir.as_os_str().is_empty()
    {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    // A WAV with its sidecar is written as it is synthesized (memory does not grow with the
    // duration); CSV and a WAV without a sidecar are written from the recording in memory.
    let wav_format = match (format, sidecar) {
        (SynthFormat::Pcm16, Sidecar::Write) => Some(axlediag::ingest::WavSampleFormat::Pcm16),
        (SynthFormat::Float32, Sidecar::Write) => Some(axlediag::ingest::WavSampleFormat::Float32),
        _ => None,
    };
    let (synth, files) = match wav_format {
        Some(f) => {
            let mut s =
                axlediag::bench::synthesize_wav(&model, &housing, Some(&level), &cfg, &a.out, f)
                    .with_context(|| format!("writing {}", a.out.display()))?;
            s.recording.source = a.out.clone();
            let files = s
                .write_beside(&a.out, sidecar)
                .with_context(|| format!("writing {}", a.out.display()))?;
            (s, files)
        }
        None => {
            let mut s = synthesize(&model, &housing, Some(&level), &cfg)?;
            let files = s
                .write(&a.out, format, sidecar)
                .with_context(|| format!("writing {}", a.out.display()))?;
            (s, files)
        }
    };
    let t = &synth.truth;
    println!(
        "synth: {} — wear {} (b = {:.3} mm), {:.0} rpm, {:.1} N·m, {:?}, {:.2} s, seed {}",
        files.recording.display(),
        level.class,
        t.backlash_mm,
        cfg.speed_rpm,
        cfg.torque_nm,
        cfg.cycle,
        cfg.duration_s,
        cfg.seed
    );
    if let Some(p) = cfg.effective_speed_profile() {
        let (lo, hi) = p.rpm_range();
        let knots: Vec<String> = p
            .knots()
            .iter()
            .map(|(t, n)| format!("{n:.0} rpm at {t:.1} s"))
            .collect();
        println!(
            "  speed swept {lo:.0}–{hi:.0} rpm: {} (the --speed-rpm is the test speed after the run-up)",
            knots.join(", ")
        );
    }
    println!(
        "  mesh {:.1} Hz; synthesized in {:.2} s (real-time factor {:.1})",
        t.mesh_hz,
        t.elapsed_s,
        real_time_factor(t)
    );
    for p in &t.phases {
        println!(
            "  phase {:?} {:.2}–{:.2} s: Tp {:.1} N·m, separated {:.1} %, back flank {:.1} %",
            p.kind,
            p.start_s,
            p.end_s,
            p.torque_in_nm,
            100.0 * p.separated_fraction,
            100.0 * p.back_flank_fraction
        );
    }
    for c in &t.channels {
        println!(
            "  {:<17} peak {:>10.4} {:<6} rms {:>10.4}  full scale {} raw",
            c.name, c.peak, c.unit, c.rms, c.full_scale
        );
    }
    if let Some(s) = &files.sidecar {
        println!("  sidecar {}", s.display());
    }
    println!("  truth   {}", files.truth.display());
    Ok(ExitCode::SUCCESS)
}

fn run_dataset(spec: &Path, out: &Path) -> anyhow::Result<ExitCode> {
    let started = std::time::Instant::now();
    let spec = DatasetSpec::load(spec)?;
    let generated = spec.generate(out)?;
    let mut bytes = 0u64;
    for g in &generated {
        let mut size = 0u64;
        for p in [
            Some(&g.files.recording),
            g.files.sidecar.as_ref(),
            Some(&g.files.truth),
        ]
        .into_iter()
        .flatten()
        {
            size += std::fs::metadata(p).map(|m| m.len()).unwrap_or(0);
        }
        bytes += size;
        println!(
            "  {:<40} {:<8} b = {:.3} mm  {:>5.0} rpm {:>6.1} N·m  {:?}  {:.0} kB  rtf {:.1}",
            g.row.file,
            g.row.wear_class.as_str(),
            g.row.backlash_mm,
            g.row.speed_rpm,
            g.row.torque_nm,
            g.row.cycle,
            size as f64 / 1e3,
            g.real_time_factor
        );
    }
    println!(
        "data set: {} recordings, {:.2} MB in {}, manifest {}; {:.1} s",
        generated.len(),
        bytes as f64 / 1e6,
        out.display(),
        out.join("manifest.csv").display(),
        started.elapsed().as_secs_f64()
    );
    Ok(ExitCode::SUCCESS)
}

fn run_endurance(a: &SynthArgs) -> anyhow::Result<ExitCode> {
    let started = std::time::Instant::now();
    let base = a.model.load()?;
    crate::cli::warn_about(&base);
    let housing = load_housing(a.housing.as_deref())?;
    let wear = load_wear(a.wear_model.as_deref())?;
    let spec = EnduranceSpec {
        axles: a.axles,
        recordings: a.recordings,
        duration_s: a.duration_s.unwrap_or(EnduranceSpec::default().duration_s),
        speed_rpm: a.speed_rpm,
        torque_nm: a.torque_nm,
        cycle: a.cycle.kind(),
        interval_s: a.interval_s,
        seed: a.seed,
        constant_wear: a.wear.map(WearFlag::class),
        ..EnduranceSpec::default()
    };
    let rows = spec.generate(&base, &housing, &wear, &a.out)?;
    for r in &rows {
        println!(
            "  {:<18} {:<8} {}  b = {:.3} mm  {:<8}",
            r.file, r.axle_serial, r.start_time, r.backlash_mm, r.wear_class
        );
    }
    println!(
        "endurance run: {} axle(s) × {} recordings of {} s in {}, manifest {}; {:.1} s",
        spec.axles,
        spec.recordings,
        spec.duration_s,
        a.out.display(),
        a.out.join("manifest.csv").display(),
        started.elapsed().as_secs_f64()
    );
    Ok(ExitCode::SUCCESS)
}
