//! `axlediag diagnose`: a recording (or a folder of them) → wear class, backlash estimate with an
//! interval, the evidence, diagnosis.json and report.html.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;

use axlediag::diagnose::{
    Baseline, DiagnoseOptions, Diagnosis, diagnose_calibrated, diagnose_measured,
};
use axlediag::diagnose::{LibraryContext, SignatureConfig, default_cache_dir, measure_file};
use axlediag::error::Error;
use axlediag::features::{BlockOptions, analyze_blocks};
use axlediag::ingest::{ReadOptions, Recording, RecordingReader};
use axlediag::model::wear::WearClass;
use axlediag::report::write::{self, CsvTable};

/// Where the bundled signature settings live in a checkout.
pub const DEFAULT_SIGNATURE_PATH: &str = "models/signature.toml";

/// Exit-code bit: a recording could not be read or diagnosed.
pub const EXIT_FAILED: u8 = 1;
/// Exit-code bit: a recording was diagnosed severe.
pub const EXIT_SEVERE: u8 = 4;
/// Exit-code bit: a recording is not explained by the model (the fit check failed).
pub const EXIT_NOT_EXPLAINED: u8 = 8;

/// The housing, wear and signature files and the cache of a diagnosis (shared by `diagnose`,
/// `compare` and `monitor`; the gear model comes with each command's own `--model`).
#[derive(Debug, Clone, Args)]
pub struct SignatureFlags {
    /// Housing transfer-path and sensor model (default: models/housing-9x43.toml or the built-in copy).
    #[arg(long)]
    pub housing: Option<PathBuf>,
    /// Wear mapping (default: models/wear.toml or the built-in copy).
    #[arg(long)]
    pub wear_model: Option<PathBuf>,
    /// Signature library settings (default: models/signature.toml or the built-in copy).
    #[arg(long)]
    pub signatures: Option<PathBuf>,
    /// Folder of cached signature libraries (default: $AXLEDIAG_CACHE, else ~/.cache/axlediag).
    #[arg(long)]
    pub cache: Option<PathBuf>,
    /// Build every library afresh and store none.
    #[arg(long)]
    pub no_cache: bool,
}

/// The model, housing, wear and signature files every diagnosis runs on.
#[derive(Debug, Clone, Args)]
pub struct LibraryArgs {
    /// Gear model file (default: models/hypoid-9x43.toml or the built-in copy).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Housing, wear, signature settings and cache.
    #[command(flatten)]
    pub files: SignatureFlags,
    /// The axle's identified model (`axlediag identify` writes it): its signature libraries
    /// draw the axle's parameters from their identified ranges, not the population's.
    #[arg(long)]
    pub axle: Option<PathBuf>,
}

impl LibraryArgs {
    /// Loads the four files into a library context.
    ///
    /// # Errors
    /// Each file's load and validation errors, naming the file.
    pub fn context(&self) -> axlediag::Result<LibraryContext> {
        let model = crate::cli::ModelArgs {
            model: self.model.clone(),
            ..crate::cli::ModelArgs::default()
        }
        .load()?;
        let housing = crate::cli::synth::load_housing(self.files.housing.as_deref())?;
        let wear = crate::cli::synth::load_wear(self.files.wear_model.as_deref())?;
        let config = match &self.files.signatures {
            Some(p) => SignatureConfig::load(p)?,
            None if Path::new(DEFAULT_SIGNATURE_PATH).exists() => {
                SignatureConfig::load(Path::new(DEFAULT_SIGNATURE_PATH))?
            }
            None => SignatureConfig::from_toml_str(
                axlediag::diagnose::BUNDLED_CONFIG,
                Path::new("<built-in signature.toml>"),
            )?,
        };
        let axle = match &self.axle {
            Some(p) => Some(axlediag::identify::AxleModel::load(p)?),
            None => None,
        };
        Ok(LibraryContext {
            model,
            housing,
            wear,
            config,
            axle,
        })
    }

    /// Diagnosis options: the cache folder and a progress bar on a terminal.
    pub fn options(&self) -> DiagnoseOptions {
        DiagnoseOptions {
            cache_dir: if self.files.no_cache {
                None
            } else {
                Some(self.files.cache.clone().unwrap_or_else(default_cache_dir))
            },
            progress: if std::io::stderr().is_terminal() {
                crate::cli::progress_bar("{what} {bar:30} {pos}/{len} [{elapsed_precise} < {eta}]")
            } else {
                axlediag::progress::Progress::none()
            },
        }
    }
}

/// Flags of `diagnose`.
#[derive(Debug, Args)]
pub struct DiagnoseArgs {
    /// Recording (.wav, .csv, .csv.gz), or a folder: then every recording in it, one row each
    /// (a bad file is reported and the batch goes on).
    pub input: PathBuf,
    /// Model, housing, wear, signature settings and cache.
    #[command(flatten)]
    pub library: LibraryArgs,
    /// Channel map (TOML) instead of the sidecar.
    #[arg(long)]
    pub channels: Option<PathBuf>,
    /// Sample rate, Hz (CSV without a time_s column).
    #[arg(long)]
    pub rate_hz: Option<f64>,
    /// Speed and torque for recordings without a tacho or a torque channel.
    #[command(flatten)]
    pub stated: crate::cli::StatedArgs,
    /// Folder mode: also write each recording's report.html (slower: re-synthesizes the nearest signature).
    #[arg(long)]
    pub reports: bool,
    /// Single file: skip report.html and its plots.
    #[arg(long)]
    pub no_report: bool,
    /// A recording of the same axle when it was known to be good: each segment is compared on
    /// its difference to the baseline's segment of the same regime, which cancels the axle's own
    /// transfer path and build (see docs/diagnose.md).
    #[arg(long)]
    pub baseline: Option<PathBuf>,
    /// Output folder.
    #[arg(long, default_value = "out/diagnose")]
    pub out: PathBuf,
}

/// diagnosis.json.
#[derive(Debug, serde::Serialize)]
struct DiagnosisFile<'a> {
    conventions: &'static str,
    diagnosis: &'a Diagnosis,
}

const CONVENTIONS: &str = "classes by total backlash b: light ≤ 0.05 mm < moderate ≤ 0.3 mm < severe (models/wear.toml); backlash_mm = posterior median over the wear grid, backlash_interval_mm = central interval (models/signature.toml interval_mass); class = null when the recording cannot resolve it (then bound and advice say what it can state); features are natural logs of transfer-invariant quantities; see docs/diagnose.md";

struct Done {
    diagnosis: Diagnosis,
    report: Option<PathBuf>,
}

/// A `diagnoses.csv` row with only the recording, its status and the summary (the 12 verdict
/// columns between them empty).
fn status_row(table: &mut CsvTable, name: &str, status: &str, summary: &str) -> anyhow::Result<()> {
    let mut cells = [""; 15];
    (cells[0], cells[1], cells[14]) = (name, status, summary);
    Ok(table.row_str(&cells)?)
}

fn read(a: &DiagnoseArgs, path: &Path) -> anyhow::Result<Recording> {
    crate::cli::read_stated(path, &read_options(a), &a.stated.stated()?)
}

fn read_options(a: &DiagnoseArgs) -> ReadOptions {
    ReadOptions {
        channel_map: a.channels.clone(),
        rate_hz: a.rate_hz,
    }
}

/// Opens `path` block by block, with the stated torque as a computed channel when it has none;
/// says what was stated (once: `noted`).
fn open_stated(
    a: &DiagnoseArgs,
    path: &Path,
    noted: &std::cell::Cell<bool>,
) -> axlediag::Result<RecordingReader> {
    let mut reader = RecordingReader::open(path, &read_options(a))?;
    let note = a.stated.stated()?.apply_to_reader(&mut reader)?;
    if !noted.replace(true) {
        crate::cli::warn_about_recording(path, reader.info());
        if let Some(note) = note {
            eprintln!("note: {}: {note}", path.display());
        }
    }
    Ok(reader)
}

/// Measures `path` block by block (never loaded whole): the whole-recording features, then
/// the compared windows.
fn measure_path(
    a: &DiagnoseArgs,
    path: &Path,
    fopts: &axlediag::features::FeatureOptions,
    cfg: &SignatureConfig,
) -> anyhow::Result<axlediag::diagnose::Measured> {
    let noted = std::cell::Cell::new(false);
    Ok(measure_file(&|| open_stated(a, path, &noted), fopts, cfg)?)
}

fn diagnose_one(
    a: &DiagnoseArgs,
    ctx: &LibraryContext,
    opts: &DiagnoseOptions,
    (path, baseline): (&Path, Option<&Baseline>),
    out: &Path,
    report: bool,
) -> anyhow::Result<Done> {
    let fopts = a.stated.stated()?.feature_options(ctx.feature_options());
    let measured = measure_path(a, path, &fopts, &ctx.config)
        .with_context(|| format!("analyzing {}", path.display()))?;
    let (d, lib) = match baseline {
        Some(b) => diagnose_calibrated(path, &measured, b, ctx, opts),
        None => diagnose_measured(path, &measured, ctx, opts),
    }
    .with_context(|| format!("diagnosing {}", path.display()))?;
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    write::json(
        &out.join("diagnosis.json"),
        &DiagnosisFile {
            conventions: CONVENTIONS,
            diagnosis: &d,
        },
        "diagnosis",
    )?;
    let report = if report {
        // The recording's spectra for the report: the block-wise analysis `analyze` runs.
        let noted = std::cell::Cell::new(true);
        Some(
            open_stated(a, path, &noted)
                .and_then(|mut r| analyze_blocks(&mut r, &fopts, &BlockOptions::default()))
                .and_then(|an| axlediag::diagnose::report_evidence(&d, an, &lib, ctx, &fopts))
                .and_then(|ev| axlediag::report::diagnosis::write(out, &d, &ev))
                .with_context(|| format!("writing the report of {}", path.display()))?,
        )
    } else {
        None
    };
    Ok(Done {
        diagnosis: d,
        report,
    })
}

/// Width of the folder table's class column: its longest cell, `unresolved (light/moderate/severe)`.
const CLASS_W: usize = 34;

fn class_cell(d: &Diagnosis) -> String {
    if !d.verdict.fit.explained {
        return "NOT EXPLAINED".to_string();
    }
    match d.verdict.class {
        Some(c) => c.as_str().to_string(),
        None => format!(
            "unresolved ({})",
            d.verdict
                .possible_classes
                .iter()
                .map(|c| c.as_str())
                .collect::<Vec<_>>()
                .join("/")
        ),
    }
}

fn estimate_cell(d: &Diagnosis) -> String {
    match (d.verdict.backlash_mm, d.verdict.backlash_interval_mm) {
        (Some(b), Some((lo, hi))) => format!("{b:.3} [{lo:.3}, {hi:.3}]"),
        _ => d.verdict.bound.clone().unwrap_or_else(|| "—".into()),
    }
}

/// Runs `diagnose`.
///
/// # Errors
/// Bad flags and model files; in single-file mode, the recording's errors.
pub fn run(a: &DiagnoseArgs) -> anyhow::Result<ExitCode> {
    let ctx = a.library.context()?;
    let opts = a.library.options();
    let baseline = match &a.baseline {
        Some(p) => Some(Baseline {
            source: p.clone(),
            measured: measure_path(a, p, &ctx.feature_options(), &ctx.config)
                .with_context(|| format!("analyzing the baseline {}", p.display()))?,
        }),
        None => None,
    };
    if a.input.is_dir() {
        return run_folder(a, &ctx, &opts, baseline.as_ref());
    }
    let done = diagnose_one(
        a,
        &ctx,
        &opts,
        (&a.input, baseline.as_ref()),
        &a.out,
        !a.no_report,
    )?;
    let d = &done.diagnosis;
    println!("{}: {}", a.input.display(), d.verdict.summary);
    if let Some(b) = &d.baseline {
        println!("  baseline: {}", baseline_text(b));
    }
    for s in &d.segments {
        let pairs: Vec<String> = s
            .observability
            .iter()
            .map(|o| {
                format!(
                    "{}/{} {}",
                    o.a,
                    o.b,
                    if o.resolvable {
                        "resolvable"
                    } else {
                        "not resolvable"
                    }
                )
            })
            .collect();
        println!(
            "  segment {} {:<5} {:5.2}–{:5.2} s  {:7.1} N·m  {}{}",
            s.index,
            s.regime.as_str(),
            s.t_start_s,
            s.t_end_s,
            s.torque_nm,
            pairs.join(", "),
            s.skipped
                .as_ref()
                .map(|r| format!(" (skipped: {r})"))
                .unwrap_or_default()
        );
    }
    if d.segments_left_out > 0 {
        println!(
            "  {} later segment(s) not compared (at most {} are; they enter the whole-recording features only)",
            d.segments_left_out,
            axlediag::diagnose::MAX_COMPARED_SEGMENTS
        );
    }
    if !d.channels_ignored.is_empty() {
        println!(
            "  not compared (no role the model knows; give `role` in the channel map): {}",
            d.channels_ignored.join(", ")
        );
    }
    let fit = &d.verdict.fit;
    println!(
        "  fit check: {} (distance {:.1}, p = {:.2e}, threshold {:.0e}; the library's own reach {:.1})",
        if fit.explained {
            "explained"
        } else {
            "NOT EXPLAINED by the model"
        },
        fit.statistic,
        fit.p_value,
        fit.threshold,
        fit.reference_max
    );
    if !fit.explained {
        for dev in fit
            .level_excursions
            .iter()
            .chain(&fit.worst_features)
            .take(6)
        {
            println!(
                "    segment {} {:<40} {:>9.3}  library {:.3} … {:.3}  ({:+.2})",
                dev.segment,
                dev.feature,
                dev.measured,
                dev.library_low,
                dev.library_high,
                dev.deviation
            );
        }
    }
    if let Some(p) = d.verdict.class_probability {
        println!(
            "  class probabilities: light {:.2}, moderate {:.2}, severe {:.2}",
            p[0], p[1], p[2]
        );
    }
    if let Some(adv) = &d.verdict.advice {
        if fit.explained {
            println!("  advice: {adv}");
        } else {
            println!("  likely causes: {adv}");
        }
    }
    println!(
        "  library: {} ({:.2} s)",
        match &d.library_cache {
            axlediag::diagnose::CacheStatus::Hit { path } => format!("cache {}", path.display()),
            axlediag::diagnose::CacheStatus::Built { reason, .. } => format!("built ({reason})"),
        },
        d.library_build_s
    );
    println!("  wrote {}", a.out.join("diagnosis.json").display());
    if let Some(r) = &done.report {
        println!("  wrote {}", r.display());
    }
    let code = if d.verdict.class == Some(WearClass::Severe) {
        EXIT_SEVERE
    } else if !d.verdict.fit.explained {
        EXIT_NOT_EXPLAINED
    } else {
        0
    };
    Ok(ExitCode::from(code))
}

/// `good.wav, reference b = 0.020 mm; segments 0→0, 1→1, 2→— (uncalibrated)`.
fn baseline_text(b: &axlediag::diagnose::BaselineUse) -> String {
    let pairs: Vec<String> = b
        .pairs
        .iter()
        .enumerate()
        .map(|(i, p)| match p {
            Some(j) => format!("{i}→{j}"),
            None => format!("{i}→— (uncalibrated)"),
        })
        .collect();
    format!(
        "{}, reference b = {:.3} mm; segments {}",
        b.source.display(),
        b.reference_backlash_mm,
        pairs.join(", ")
    )
}

fn run_folder(
    a: &DiagnoseArgs,
    ctx: &LibraryContext,
    opts: &DiagnoseOptions,
    baseline: Option<&Baseline>,
) -> anyhow::Result<ExitCode> {
    let files = crate::cli::analyze::recordings_in(&a.input)?;
    if files.is_empty() {
        return Err(Error::InvalidArgument {
            name: "input".into(),
            value: a.input.display().to_string(),
            allowed: "a recording (.wav, .csv, .csv.gz) or a folder holding some".into(),
        }
        .into());
    }
    std::fs::create_dir_all(&a.out).map_err(|e| Error::io(&a.out, e))?;
    let csv_path = a.out.join("diagnoses.csv");
    let mut table = CsvTable::create(
        &csv_path,
        &[
            "file",
            "status",
            "class",
            "possible_classes",
            "p_light",
            "p_moderate",
            "p_severe",
            "backlash_mm",
            "backlash_low_mm",
            "backlash_high_mm",
            "bound",
            "speed_rpm",
            "segments",
            "library",
            "summary",
        ],
    )?;
    if let Some(b) = baseline {
        println!("calibrated by the baseline {}", b.source.display());
    }
    // Columns as wide as their longest cell: every file name, and the longest class cell
    // ("unresolved (light/moderate/severe)").
    let name_w = files
        .iter()
        .filter_map(|f| f.file_name())
        .map(|n| n.to_string_lossy().chars().count())
        .max()
        .unwrap_or(0)
        .max(40);
    println!(
        "{:<name_w$} {:<CLASS_W$} {:>5} {:>5} {:>5}  {:<24} {:>6}  segments",
        "recording", "class", "P(l)", "P(m)", "P(s)", "backlash mm [interval]", "rpm"
    );
    let mut code = 0u8;
    let mut failed = 0usize;
    // Calibration recordings first: each identifies its axle, whose other recordings (same
    // serial) are then diagnosed against the axle's own model.
    let mut axles: std::collections::BTreeMap<String, axlediag::identify::AxleModel> =
        Default::default();
    let mut serials: std::collections::BTreeMap<PathBuf, Option<String>> = Default::default();
    let mut calibrations = Vec::new();
    // Serials and stems come from the data: each becomes a safe, unique file or folder name.
    let mut axle_files = axlediag::files::OutputNames::new();
    let mut folders = axlediag::files::OutputNames::new();
    folders.reserve("diagnoses");
    folders.reserve("axles");
    if ctx.axle.is_none() {
        for f in &files {
            // The serial from the header; a file is read whole only to identify its axle.
            let quiet = std::cell::Cell::new(true);
            let Ok(reader) = open_stated(a, f, &quiet) else {
                continue;
            };
            serials.insert(f.clone(), reader.info().axle_serial.clone());
            drop(reader);
            let calibration =
                axlediag::identify::is_calibration_file(&|| open_stated(a, f, &quiet))
                    .unwrap_or(false);
            if calibration {
                let Ok(rec) = read(a, f) else { continue };
                calibrations.push(f.clone());
                let name = f
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default();
                match axlediag::identify::identify_cached(
                    &rec,
                    ctx,
                    &Default::default(),
                    opts.cache_dir.as_deref(),
                ) {
                    Ok((m, cached)) => {
                        let serial = m.serial.clone().unwrap_or_else(|| name.clone());
                        let path = a
                            .out
                            .join("axles")
                            .join(format!("{}.toml", axle_files.claim("", &serial)));
                        m.save(&path)?;
                        let n_id = m.parameters.iter().filter(|p| p.identified).count();
                        println!(
                            "{name:<name_w$} calibration of axle {serial}: {n_id} of {} parameters identified {} → {}",
                            m.parameters.len(),
                            if cached {
                                "(cached)".to_string()
                            } else {
                                format!("in {:.1} s", m.elapsed_s)
                            },
                            path.display()
                        );
                        status_row(
                            &mut table,
                            &name,
                            "calibration",
                            &format!("identified axle {serial}: {}", path.display()),
                        )?;
                        axles.insert(serial, m);
                    }
                    Err(e) => {
                        let msg = crate::cli::error_text(&e.into());
                        println!("{name:<name_w$} calibration FAILED: {msg}");
                        code |= EXIT_FAILED;
                        failed += 1;
                        status_row(&mut table, &name, "failed", &msg)?;
                    }
                }
            }
        }
    }
    for f in &files {
        if calibrations.contains(f) {
            continue;
        }
        let name = f
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let before = folders.renamed().len();
        let folder = folders.claim("", &crate::cli::analyze::stem_of(f));
        if folders.renamed().len() > before {
            println!("{name}: written into {folder}/ (the stem made a safe, unique folder name)");
        }
        let out = a.out.join(folder);
        let own = serials
            .get(f)
            .cloned()
            .flatten()
            .and_then(|s| axles.get(&s).cloned());
        let against = own.as_ref().map(|m| {
            let mut c = ctx.clone();
            c.axle = Some(m.clone());
            c
        });
        match diagnose_one(
            a,
            against.as_ref().unwrap_or(ctx),
            opts,
            (f, baseline),
            &out,
            a.reports,
        ) {
            Ok(done) => {
                let d = &done.diagnosis;
                let v = &d.verdict;
                let segs: Vec<&str> = d.segments.iter().map(|s| s.regime.as_str()).collect();
                let p = |i: usize| {
                    v.class_probability
                        .map_or("—".to_string(), |p| format!("{:.2}", p[i]))
                };
                println!(
                    "{:<name_w$} {:<CLASS_W$} {:>5} {:>5} {:>5}  {:<24} {:>6.0}  {}",
                    name,
                    class_cell(d),
                    p(0),
                    p(1),
                    p(2),
                    estimate_cell(d),
                    d.speed_rpm,
                    segs.join("-")
                );
                if v.class == Some(WearClass::Severe) {
                    code |= EXIT_SEVERE;
                }
                if !v.fit.explained {
                    code |= EXIT_NOT_EXPLAINED;
                }
                let prob = |i: usize| {
                    v.class_probability
                        .map_or(String::new(), |p| format!("{:.4}", p[i]))
                };
                let opt = |x: Option<f64>| x.map_or(String::new(), |v| format!("{v:.4}"));
                table.row_str(&[
                    &name,
                    "ok",
                    v.class.map_or("", |c| c.as_str()),
                    &v.possible_classes
                        .iter()
                        .map(|c| c.as_str())
                        .collect::<Vec<_>>()
                        .join("/"),
                    &prob(0),
                    &prob(1),
                    &prob(2),
                    &opt(v.backlash_mm),
                    &opt(v.backlash_interval_mm.map(|i| i.0)),
                    &opt(v.backlash_interval_mm.map(|i| i.1)),
                    v.bound.as_deref().unwrap_or(""),
                    &format!("{:.1}", d.speed_rpm),
                    &segs.join("-"),
                    match &d.library_cache {
                        axlediag::diagnose::CacheStatus::Hit { .. } => "cache",
                        axlediag::diagnose::CacheStatus::Built { .. } => "built",
                    },
                    &v.summary,
                ])?;
            }
            Err(e) => {
                let msg = crate::cli::error_text(&e);
                println!("{name:<name_w$} FAILED: {msg}");
                code |= EXIT_FAILED;
                failed += 1;
                status_row(&mut table, &name, "failed", &msg)?;
            }
        }
    }
    table.finish()?;
    println!(
        "{} recording(s), {failed} failed; wrote {}",
        files.len(),
        csv_path.display()
    );
    Ok(ExitCode::from(code))
}
