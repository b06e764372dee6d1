//! Command line: clap arguments → typed configurations → library calls. The only place that
//! prints to the terminal or uses `anyhow`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand, ValueEnum};

use axlediag::model::params::{DampingMode, GearModel, Integrator, StiffnessForm};

mod analyze;
mod compare;
pub mod diagnose;
mod identify;
mod import;
mod model;
mod monitor;
mod paper;
mod simulate;
mod sweep;
pub(crate) mod synth;
mod trend;

/// The bundled model, used when `--model` is not given and models/hypoid-9x43.toml is not in the
/// working directory (so the binary works from any folder).
const BUNDLED_MODEL: &str = include_str!("../../models/hypoid-9x43.toml");
/// Where the bundled model lives in a checkout.
pub const DEFAULT_MODEL_PATH: &str = "models/hypoid-9x43.toml";

/// axlediag — drive-axle hypoid gear vibration: model, bench recordings, diagnosis.
#[derive(Debug, Parser)]
#[command(name = "axlediag", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run the gear model at one operating point: time histories, descriptors, plots.
    Simulate(simulate::SimulateArgs),
    /// Sweep backlash, speed or torque: bifurcation diagram and regime table.
    Sweep(sweep::SweepArgs),
    /// Regenerate the paper's simulated cases (Fig. 4–15) and check its claims.
    Paper(paper::PaperArgs),
    /// Synthesize a bench-like 11-channel recording (or a data set) from the model.
    Synth(synth::SynthArgs),
    /// Analyze a recording: operating point, spectra, orders, kurtosis, TSA metrics, wavelet energies.
    Analyze(analyze::AnalyzeArgs),
    /// Diagnose wear: class, backlash estimate with an interval, evidence, report.html.
    Diagnose(diagnose::DiagnoseArgs),
    /// Identify an axle's own model (stiffness, damping, error, housing path) from its calibration recording.
    Identify(identify::IdentifyArgs),
    /// The model at a recording's own operating point beside the bench: spectra, orders, indicators.
    Compare(compare::CompareArgs),
    /// Monitor a folder of recordings into a history (SQLite, or a plant's PostgreSQL): each analysed once, with alarms.
    Monitor(monitor::MonitorArgs),
    /// Copy a bench's history (SQLite) into another (the plant's PostgreSQL), without duplicates.
    Import(import::ImportArgs),
    /// Trends of the history: levels and indicators versus meshing cycles, CSV, HTML.
    Trend(trend::TrendArgs),
    /// Gear-model files: `model init` writes one for any hypoid pair from its teeth and geometry.
    Model(model::ModelCmdArgs),
}

/// Runs the parsed command line.
///
/// # Errors
/// Any library error, with context naming the command.
pub fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Simulate(a) => simulate::run(&a),
        Command::Identify(a) => identify::run(&a),
        Command::Sweep(a) => sweep::run(&a),
        Command::Paper(a) => paper::run(&a),
        Command::Synth(a) => synth::run(&a),
        Command::Analyze(a) => analyze::run(&a),
        Command::Diagnose(a) => diagnose::run(&a),
        Command::Compare(a) => compare::run(&a),
        Command::Monitor(a) => monitor::run(&a),
        Command::Trend(a) => trend::run(&a),
        Command::Import(a) => import::run(&a),
        Command::Model(a) => model::run(&a),
    }
}

/// The flag that sets each library parameter whose range the library checks, so that an
/// out-of-range message names what the user typed (the library names its own fields).
const FLAG_OF: &[(&str, &str)] = &[
    ("speed_rpm", "speed-rpm"),
    ("torque_nm", "torque-nm"),
    ("duration_s", "duration-s"),
    ("backlash_mm", "backlash-mm"),
    ("noise_scale", "noise-scale"),
    ("drift.amplitude_percent", "drift-percent"),
    ("drift.period_s", "drift-period-s"),
    ("sample_rate_hz", "sample-rate-hz"),
    ("torque_ripple_beta", "torque-ripple-beta"),
    ("interval_s", "interval-s"),
];

/// A library error's text, with a parameter named by its flag.
fn cause_text(cause: &(dyn std::error::Error + 'static)) -> String {
    if let Some(axlediag::Error::InvalidArgument {
        name,
        value,
        allowed,
    }) = cause.downcast_ref::<axlediag::Error>()
        && let Some((_, flag)) = FLAG_OF.iter().find(|(field, _)| field == name)
    {
        return format!(
            "invalid {flag} = {value}: expected {}",
            allowed.replace(name.as_str(), flag)
        );
    }
    cause.to_string()
}

/// Checks a flag's value against a closed range.
///
/// # Errors
/// [`axlediag::Error::InvalidArgument`] naming the flag, the value and the range.
pub fn arg_range(flag: &str, value: f64, lo: f64, hi: f64, unit: &str) -> axlediag::Result<f64> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(value)
    } else {
        Err(axlediag::Error::InvalidArgument {
            name: flag.to_string(),
            value: axlediag::error::fmt_num(value),
            allowed: format!(
                "{} ≤ {flag} ≤ {} {unit}",
                axlediag::error::fmt_num(lo),
                axlediag::error::fmt_num(hi)
            ),
        })
    }
}

/// The whole error chain on one line, `outer: inner: …`, leaving out a cause whose text the line
/// already ends with (library errors that wrap another print it in their own message).
pub fn error_text(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let mut s = cause_text(cause);
        if out.ends_with(&s) {
            continue;
        }
        // `opening run.wav` then `run.wav: No such file…`: the path once.
        if let Some((head, rest)) = s.split_once(": ")
            && !head.is_empty()
            && out.ends_with(head)
        {
            s = rest.to_string();
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&s);
    }
    out
}

/// Damping mode flag.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum DampingFlag {
    /// At all times (the paper's Eq. 4).
    Always,
    /// Only while the teeth touch (smoothed).
    ContactOnly,
}

/// Stiffness form flag.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum StiffnessFlag {
    /// 2 ↔ 3 pairs, trapezoid ramps.
    Rectangular,
    /// k0 (1 + α cos ωm t).
    Sine,
}

/// Integrator flag.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum IntegratorFlag {
    /// Classical RK4.
    Rk4,
    /// Runge–Kutta–Gill.
    Gill,
}

/// Flags shared by every command that runs the model (`Default`: the bundled model, no overrides).
#[derive(Debug, Clone, Default, Args)]
pub struct ModelArgs {
    /// Gear model file (TOML). Default: models/hypoid-9x43.toml, or the copy built into the binary.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Total backlash b, mm (overrides the model file).
    #[arg(long)]
    pub backlash_mm: Option<f64>,
    /// Composite error profile defined in the model file (e.g. worn, healthy).
    #[arg(long)]
    pub error_profile: Option<String>,
    /// When the mesh damping acts.
    #[arg(long, value_enum)]
    pub damping: Option<DampingFlag>,
    /// Mesh stiffness form.
    #[arg(long, value_enum)]
    pub stiffness: Option<StiffnessFlag>,
    /// Integration method.
    #[arg(long, value_enum)]
    pub integrator: Option<IntegratorFlag>,
    /// Fixed integration step, µs (default from the model file, 5 µs).
    #[arg(long)]
    pub step_us: Option<f64>,
}

impl ModelArgs {
    /// Loads the model and applies the overrides.
    ///
    /// # Errors
    /// Model file errors and out-of-range overrides, naming the value and the range.
    pub fn load(&self) -> axlediag::Result<GearModel> {
        let mut model = match &self.model {
            Some(p) => GearModel::load(p)?,
            None if Path::new(DEFAULT_MODEL_PATH).exists() => {
                GearModel::load(Path::new(DEFAULT_MODEL_PATH))?
            }
            None => {
                GearModel::from_toml_str(BUNDLED_MODEL, Path::new("<built-in hypoid-9x43.toml>"))?
            }
        };
        if let Some(b) = self.backlash_mm {
            model = model.with_backlash_m(b * 1e-3)?;
        }
        if let Some(p) = &self.error_profile {
            model = model.with_error_profile(p)?;
        }
        if let Some(d) = self.damping {
            model = model.with_damping_mode(match d {
                DampingFlag::Always => DampingMode::Always,
                DampingFlag::ContactOnly => DampingMode::ContactOnly,
            });
        }
        if let Some(s) = self.stiffness {
            model = model.with_stiffness_form(match s {
                StiffnessFlag::Rectangular => StiffnessForm::Rectangular,
                StiffnessFlag::Sine => StiffnessForm::Sine,
            })?;
        }
        let method = match self.integrator {
            Some(IntegratorFlag::Rk4) => Integrator::Rk4,
            Some(IntegratorFlag::Gill) => Integrator::Gill,
            None => model.integrator(),
        };
        let step_s = match self.step_us {
            Some(us) => {
                arg_range("step-us", us, 1e-3, 10_000.0, "µs")?;
                us * 1e-6
            }
            None => model.step_s(),
        };
        model.with_integrator(method, step_s)
    }
}

/// `--transient-s`, defaulting to half of `--duration-s`, checked to lie inside the run.
///
/// # Errors
/// [`axlediag::Error::InvalidArgument`] naming `--duration-s` outside (0, 3600] s, else
/// `--transient-s` outside [0, duration].
pub fn transient_s(transient_s: Option<f64>, duration_s: f64) -> axlediag::Result<f64> {
    // The duration first: a bad --duration-s must not be blamed on the transient derived from it.
    arg_range("duration-s", duration_s, 1e-6, 3600.0, "s")?;
    let t = transient_s.unwrap_or(0.5 * duration_s);
    arg_range("transient-s", t, 0.0, duration_s, "s (below --duration-s)")
}

/// Warns on the terminal about model choices that break the mean force balance.
pub fn warn_about(model: &GearModel) {
    if model.load_mode() == axlediag::model::params::LoadMode::Fixed {
        eprintln!(
            "warning: load.mode = \"fixed\" (Tg = {} N·m) does not balance the input torque: the pair accelerates",
            model.load_torque_nm()
        );
    }
}

/// What a user states about recordings without a tacho or a torque channel.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct StatedArgs {
    /// Pinion speed, rpm, for recordings without a tacho: the centre of the search for the mesh
    /// family in the vibration (refined, ±20 %); a tacho, where there is one, measures it.
    #[arg(long)]
    pub speed_rpm: Option<f64>,
    /// Input torque, N·m, for recordings without a torque channel: constant over the recording.
    #[arg(long, conflicts_with = "torque_schedule")]
    pub torque_nm: Option<f64>,
    /// Input torque, for recordings without a torque channel: `time_s:torque_nm` steps, e.g.
    /// `0:153,3.33:-61.2,6.67:0` (drive, coast, float), with 0.1 s ramps between.
    #[arg(long)]
    pub torque_schedule: Option<String>,
}

impl StatedArgs {
    /// The stated operating point.
    ///
    /// # Errors
    /// [`axlediag::Error::InvalidArgument`] for values out of range or a malformed schedule.
    pub fn stated(&self) -> axlediag::Result<axlediag::diagnose::Stated> {
        axlediag::diagnose::Stated::from_flags(
            self.speed_rpm,
            self.torque_nm,
            self.torque_schedule.as_deref(),
        )
    }
}

/// Reads a whole recording ([`read_recording`]) and adds what the user stated about it (a torque
/// channel from `--torque-nm`), saying so on the terminal.
///
/// # Errors
/// The reader's errors, and a stated torque for a recording that has a torque channel.
pub fn read_stated(
    path: &Path,
    opts: &axlediag::ingest::ReadOptions,
    stated: &axlediag::diagnose::Stated,
) -> anyhow::Result<axlediag::Recording> {
    let mut rec = read_recording(path, opts)?;
    if let Some(note) = stated.apply(&mut rec)? {
        eprintln!("note: {}: {note}", path.display());
    }
    Ok(rec)
}

/// Warns on the terminal about what the reader of `path` noticed and did not refuse (e.g. an
/// axle serial of the map that differs from the file's).
pub fn warn_about_recording(path: &Path, info: &axlediag::ingest::RecordingInfo) {
    for w in &info.warnings {
        eprintln!("warning: {}: {w}", path.display());
    }
}

/// Reads a whole recording as [`axlediag::read_recording`] does, warning about what the reader
/// noticed ([`warn_about_recording`]).
///
/// # Errors
/// The reader's errors, naming the file.
pub fn read_recording(
    path: &Path,
    opts: &axlediag::ingest::ReadOptions,
) -> anyhow::Result<axlediag::Recording> {
    use anyhow::Context;
    let reader = axlediag::RecordingReader::open(path, opts)
        .with_context(|| format!("reading {}", path.display()))?;
    warn_about_recording(path, reader.info());
    reader
        .into_recording()
        .with_context(|| format!("reading {}", path.display()))
}

/// A progress bar on stderr for the library's progress events; `template` is an indicatif
/// template, where `{what}` becomes the name the library gives the work.
pub fn progress_bar(template: &'static str) -> axlediag::progress::Progress {
    use axlediag::progress::{Progress, ProgressEvent};
    let slot: std::sync::Mutex<Option<indicatif::ProgressBar>> = std::sync::Mutex::new(None);
    Progress::new(move |event| {
        let Ok(mut bar) = slot.lock() else {
            return;
        };
        match event {
            ProgressEvent::Start { what, total } => {
                let b = indicatif::ProgressBar::new(total);
                b.set_style(
                    indicatif::ProgressStyle::with_template(&template.replace("{what}", what))
                        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
                );
                *bar = Some(b);
            }
            ProgressEvent::Advance => {
                if let Some(b) = bar.as_ref() {
                    b.inc(1);
                }
            }
            ProgressEvent::Finish => {
                if let Some(b) = bar.take() {
                    b.finish_and_clear();
                }
            }
        }
    })
}

/// A flag's value refused: the flag, the value given and what is allowed (exit code 2).
pub(crate) fn bad_flag(name: &str, value: impl ToString, allowed: &str) -> anyhow::Error {
    axlediag::Error::InvalidArgument {
        name: name.into(),
        value: value.to_string(),
        allowed: allowed.into(),
    }
    .into()
}
