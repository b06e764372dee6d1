//! `axlediag analyze`: one recording → features.json, orders.csv, spectrum.csv, blocks.csv, plots
//! (for a speed sweep also order_cuts.csv and the Campbell maps), and a short summary on the
//! terminal. The file is read block by block (never whole).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;

use axlediag::dsp::order::{OrderName, OrderValue};
use axlediag::error::Error;
use axlediag::features::{
    Analysis, BlockOptions, FeatureOptions, Kinematics, MAX_BLOCK_S, MIN_HOP_FRACTION,
    RUNUP_SPEED_VARIATION, SPEED_RANGE_RPM, SpeedSource, TEETH_RANGE, analyze_blocks,
};
use axlediag::files::{OutputNames, RenamedFile};
use axlediag::ingest::{ChannelKind, LayoutSource, ReadOptions, RecordingReader};
use axlediag::model::GearModel;
use axlediag::report::analysis::{RUN_UP_OUTPUTS, SummaryTable, layout_text};

/// An extra output format of `analyze`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Export {
    /// The spectra as universal-file datasets 58 (function type 12), spectrum.uff; run-ups also
    /// the order cuts (function type 27, abscissa rpm), order_cuts.uff.
    Uff58,
    /// Spectra, order spectra and order cuts as ASAM MDF 4 channel groups, analysis.mf4.
    Mdf4,
}

/// Flags of `analyze`.
#[derive(Debug, Args)]
pub struct AnalyzeArgs {
    /// Recording (.wav, .csv, .csv.gz, .tdms, .uff/.unv/.uf, .mf4/.mdf), or a folder: then every recording in it, one row each
    /// (a bad file is reported and the batch goes on; exit code 1). Its channel map is the sidecar `<stem>.toml`, `--channels`,
    /// or the paper's 11-channel bench layout (reported as assumed).
    pub input: PathBuf,
    /// Gear model file for the teeth counts (default: models/hypoid-9x43.toml or the built-in copy).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Channel map (TOML) instead of the sidecar.
    #[arg(long)]
    pub channels: Option<PathBuf>,
    /// Sample rate, Hz (CSV without a time_s column; checked against the file otherwise).
    #[arg(long)]
    pub rate_hz: Option<f64>,
    /// Pinion teeth Z1 (overrides the model).
    #[arg(long)]
    pub pinion_teeth: Option<u32>,
    /// Gear teeth Z2 (overrides the model; without a model and without this flag, unknown).
    #[arg(long)]
    pub gear_teeth: Option<u32>,
    /// Tacho pulses per revolution (overrides the channel map).
    #[arg(long)]
    pub pulses_per_rev: Option<u32>,
    /// Pinion speed hint, rpm, for recordings without a tacho (refined from the mesh family, ±20 %).
    #[arg(long)]
    pub speed_rpm: Option<f64>,
    /// Block length, s.
    #[arg(long, default_value_t = 10.0)]
    pub block_s: f64,
    /// Hop between blocks, s (default: the block length).
    #[arg(long)]
    pub hop_s: Option<f64>,
    /// Skip the plots.
    #[arg(long)]
    pub no_plots: bool,
    /// Top of the spectrum plots' frequency axis, Hz (default: 10 × the mesh frequency, at most
    /// half the sample rate; spectrum.csv holds every bin).
    #[arg(long)]
    pub spectrum_max_hz: Option<f64>,
    /// Spectrum plots with a logarithmic frequency axis.
    #[arg(long)]
    pub spectrum_log_freq: bool,
    /// Spectrum plots in dB re 1 unit of the channel (20 log10 A) on a linear axis.
    #[arg(long)]
    pub spectrum_db: bool,
    /// Extra output formats: `uff58` writes the spectra (spectrum.csv's content) as universal-file
    /// datasets 58, function type 12, to spectrum.uff, and for a run-up the order cuts
    /// (order_cuts.csv's content) as datasets 58 of function type 27 against rpm to order_cuts.uff;
    /// `mdf4` writes the spectra, order spectra and (run-ups) order cuts as ASAM MDF 4 channel
    /// groups to analysis.mf4. Repeat the flag or separate with commas.
    #[arg(long, value_enum, value_delimiter = ',')]
    pub export: Vec<Export>,
    /// Output folder.
    #[arg(long, default_value = "out/analyze")]
    pub out: PathBuf,
}

fn kinematics(a: &AnalyzeArgs) -> anyhow::Result<Kinematics> {
    let (lo, hi) = TEETH_RANGE;
    for (flag, z) in [
        ("--pinion-teeth", a.pinion_teeth),
        ("--gear-teeth", a.gear_teeth),
    ] {
        if let Some(z) = z
            && !(lo..=hi).contains(&z)
        {
            return Err(crate::cli::bad_flag(
                flag,
                z,
                &format!("{lo} ≤ teeth ≤ {hi}"),
            ));
        }
    }
    if a.pulses_per_rev == Some(0) {
        return Err(crate::cli::bad_flag(
            "--pulses-per-rev",
            0,
            ">= 1 pulse per revolution",
        ));
    }
    let (zp, zg) = match (&a.model, a.pinion_teeth) {
        (Some(p), _) => {
            let m = GearModel::load(p)?;
            (m.z_pinion(), Some(m.z_gear()))
        }
        (None, Some(z)) => (z, None),
        (None, None) => {
            let m = crate::cli::ModelArgs::default().load()?;
            (m.z_pinion(), Some(m.z_gear()))
        }
    };
    Ok(Kinematics {
        z_pinion: a.pinion_teeth.unwrap_or(zp),
        z_gear: a.gear_teeth.or(zg),
        pulses_per_rev: a.pulses_per_rev,
    })
}

/// Runs `analyze`.
///
/// # Errors
/// Bad flags, unreadable recordings, analysis failures and output errors, each naming the file.
pub fn run(a: &AnalyzeArgs) -> anyhow::Result<ExitCode> {
    if let Some(m) = a.spectrum_max_hz
        && !(m.is_finite() && m > 0.0)
    {
        return Err(crate::cli::bad_flag(
            "--spectrum-max-hz",
            axlediag::error::fmt_num(m),
            "a frequency > 0 Hz",
        ));
    }
    use axlediag::error::fmt_num;
    if let Some(s) = a.speed_rpm {
        let (lo, hi) = SPEED_RANGE_RPM;
        if !(s.is_finite() && (lo..=hi).contains(&s)) {
            return Err(crate::cli::bad_flag(
                "--speed-rpm",
                fmt_num(s),
                &format!("{lo} ≤ --speed-rpm ≤ {hi} rpm"),
            ));
        }
    }
    if !(a.block_s.is_finite() && a.block_s > 0.0 && a.block_s <= MAX_BLOCK_S) {
        return Err(crate::cli::bad_flag(
            "--block-s",
            fmt_num(a.block_s),
            &format!("0 < --block-s ≤ {MAX_BLOCK_S} s"),
        ));
    }
    let hop_s = a.hop_s.unwrap_or(a.block_s);
    let min_hop = MIN_HOP_FRACTION * a.block_s;
    if !(hop_s.is_finite() && hop_s >= min_hop * (1.0 - 1e-12) && hop_s <= a.block_s) {
        return Err(crate::cli::bad_flag(
            "--hop-s",
            fmt_num(hop_s),
            &format!(
                "{} s ≤ --hop-s ≤ --block-s ({} s): at most {:.0} % overlap, each sample in at most {:.0} blocks",
                fmt_num(min_hop),
                fmt_num(a.block_s),
                100.0 * (1.0 - MIN_HOP_FRACTION),
                1.0 / MIN_HOP_FRACTION
            ),
        ));
    }
    let kin = kinematics(a)?;
    if a.input.is_dir() {
        return run_folder(a, &kin, hop_s);
    }
    let an = analyze_one(a, &a.input, &a.out, &kin, hop_s)?;
    summary(
        &a.input,
        &a.out,
        &an.layout,
        &an.analysis,
        &run_up_outputs(a),
    );
    print_renamed(&an.renamed);
    Ok(ExitCode::SUCCESS)
}

/// A recording analysed and written.
struct Analysed {
    layout: LayoutSource,
    analysis: Analysis,
    /// Channel names changed on their way into plot file names.
    renamed: Vec<RenamedFile>,
}

/// Says which plot files hold a channel whose name could not be its file name as it is.
fn print_renamed(renamed: &[RenamedFile]) {
    let mut done: Vec<&str> = Vec::new();
    for r in renamed {
        if done.contains(&r.name.as_str()) {
            continue;
        }
        done.push(&r.name);
        let files: Vec<&str> = renamed
            .iter()
            .filter(|o| o.name == r.name)
            .map(|o| o.file.as_str())
            .collect();
        println!(
            "  channel `{}`: plots {}.svg/.png (the name made a safe, unique file name)",
            r.name.escape_debug(),
            files.join(".svg/.png, ")
        );
    }
}

/// Analyses one recording into `out`.
fn analyze_one(
    a: &AnalyzeArgs,
    input: &Path,
    out: &Path,
    kin: &Kinematics,
    hop_s: f64,
) -> anyhow::Result<Analysed> {
    let ropts = ReadOptions {
        channel_map: a.channels.clone(),
        rate_hz: a.rate_hz,
    };
    let mut reader = RecordingReader::open(input, &ropts)
        .with_context(|| format!("opening {}", input.display()))?;
    crate::cli::warn_about_recording(input, reader.info());
    let layout = reader.info().layout.clone();
    let start_time = reader.info().start_time.clone();
    let opts = FeatureOptions {
        speed_rpm_hint: a.speed_rpm,
        ..FeatureOptions::new(*kin)
    };
    let bopts = BlockOptions {
        block_s: a.block_s,
        hop_s,
    };
    let analysis = analyze_blocks(&mut reader, &opts, &bopts)
        .with_context(|| format!("analyzing {}", input.display()))?;
    std::fs::create_dir_all(out)
        .map_err(|e| Error::io(out, e))
        .with_context(|| "creating the output folder")?;
    let view = axlediag::report::analysis::SpectrumView {
        max_hz: a.spectrum_max_hz,
        log_freq: a.spectrum_log_freq,
        db: a.spectrum_db,
    };
    let renamed = axlediag::report::analysis::write_analysis(
        out,
        input,
        &layout,
        &analysis,
        (a.block_s, hop_s),
        (!a.no_plots).then_some(&view),
    )?;
    if a.export.contains(&Export::Uff58) {
        axlediag::report::uff58::write_spectra_uff58(&out.join("spectrum.uff"), input, &analysis)?;
        if let Some(r) = &analysis.run_up {
            axlediag::report::uff58::write_order_cuts_uff58(
                &out.join("order_cuts.uff"),
                input,
                &analysis,
                r,
            )?;
        }
    }
    if a.export.contains(&Export::Mdf4) {
        axlediag::report::mdf4::write_analysis_mdf4(
            &out.join("analysis.mf4"),
            input,
            start_time.as_deref(),
            &analysis,
        )?;
    }
    Ok(Analysed {
        layout,
        analysis,
        renamed,
    })
}

/// Recording files of a folder (the formats the readers know), sorted by name. An entry with a
/// recording's name that is not a regular file (a FIFO, a directory, a broken link) is skipped
/// and reported on stderr: reading a FIFO would block the batch.
pub(crate) fn recordings_in(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| Error::io(dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let n = p
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            axlediag::monitor::scan::is_recording_name(&n)
        })
        .collect();
    entries.sort();
    for p in entries {
        match axlediag::files::check_regular_file(&p, "recording") {
            Ok(()) => files.push(p),
            Err(e) => eprintln!("skipped {}", e),
        }
    }
    Ok(files)
}

/// `<out>/<stem>/` for one recording of a folder.
pub(crate) fn stem_of(p: &Path) -> String {
    let n = p
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    axlediag::ingest::ChannelMap::sidecar_path_for(Path::new(&n))
        .file_stem()
        .map_or(n.clone(), |s| s.to_string_lossy().into_owned())
}

/// Analyses every recording of a folder; a bad file is reported and the batch goes on.
fn run_folder(a: &AnalyzeArgs, kin: &Kinematics, hop_s: f64) -> anyhow::Result<ExitCode> {
    let files = recordings_in(&a.input)?;
    if files.is_empty() {
        return Err(crate::cli::bad_flag(
            "input",
            a.input.display(),
            "a recording (.wav, .csv, .csv.gz, .tdms, .uff, .mf4) or a folder holding some",
        ));
    }
    std::fs::create_dir_all(&a.out).map_err(|e| Error::io(&a.out, e))?;
    let mut table = SummaryTable::create(&a.out.join("summary.csv"))?;
    // One folder per recording, named after its stem made safe and unique (`a.wav` and `a.csv`
    // get `a/` and `a_2/`).
    let mut folders = OutputNames::new();
    folders.reserve("summary");
    println!(
        "{:<38} {:>8} {:>8} {:<8} {:>9} {:>6} {:>6} {:>9} {:>6} {:>10}",
        "recording", "rpm", "N·m", "regime", "rms", "kurt", "crest", "mesh_1x", "FM4", "gear FM4"
    );
    let mut failed = 0usize;
    let mut runups = 0usize;
    for f in &files {
        let name = f
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let before = folders.renamed().len();
        let folder = folders.claim("", &stem_of(f));
        if folders.renamed().len() > before {
            println!(
                "{name}: written into {}/ (the stem made a safe, unique folder name)",
                folder
            );
        }
        match analyze_one(a, f, &a.out.join(&folder), kin, hop_s) {
            Ok(an) => {
                print_renamed(&an.renamed);
                let op = &an.analysis.features.operating_point;
                let (tq, regime) = axlediag::report::analysis::torque_and_regime(op);
                let acc = an
                    .analysis
                    .features
                    .channels
                    .iter()
                    .find(|c| c.kind == ChannelKind::Acceleration);
                // A sweep shows its speed range, never only the mean.
                let rpm = if an.analysis.run_up.is_some() {
                    format!("{:.0}-{:.0}", op.speed_rpm_min, op.speed_rpm_max)
                } else {
                    format!("{:.1}", op.speed_rpm_mean)
                };
                if let Some(c) = acc {
                    println!(
                        "{:<38} {:>8} {:>8.1} {:<8} {:>9.4} {:>6.2} {:>6.2} {:>9.4} {:>6.2} {:>10.2}{}",
                        name,
                        rpm,
                        tq,
                        regime,
                        c.stats.rms,
                        c.stats.kurtosis.unwrap_or(f64::NAN),
                        c.stats.crest_factor.unwrap_or(f64::NAN),
                        match c
                            .orders
                            .iter()
                            .find(|o| o.name == OrderName::Mesh1x.as_str())
                            .map(|o| &o.value)
                        {
                            Some(OrderValue::Amplitude(v)) => *v,
                            _ => f64::NAN,
                        },
                        c.gear.fm4.unwrap_or(f64::NAN),
                        c.gear_shaft.and_then(|g| g.fm4).unwrap_or(f64::NAN),
                        if an.layout.is_assumed() {
                            "  (layout assumed)"
                        } else {
                            ""
                        }
                    );
                }
                runups += usize::from(an.analysis.run_up.is_some());
                table.ok(&name, &an.layout, &an.analysis)?;
            }
            Err(e) => {
                failed += 1;
                let text = crate::cli::error_text(&e);
                eprintln!("{}: {text}", f.display());
                table.failed(&name, &text)?;
            }
        }
    }
    table.finish()?;
    println!(
        "{} recording(s), {} failed; wrote {}/summary.csv and one folder per recording (features.json, orders.csv, spectrum.csv, blocks.csv, plots{})",
        files.len(),
        failed,
        a.out.display(),
        if runups > 0 {
            format!("; {runups} run-up(s) also {}", run_up_outputs(a))
        } else {
            String::new()
        }
    );
    Ok(if failed > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

/// The files a run-up adds, with the export's order_cuts.uff when `--export uff58` asks for it.
fn run_up_outputs(a: &AnalyzeArgs) -> String {
    if a.export.contains(&Export::Uff58) {
        format!("{RUN_UP_OUTPUTS}, order_cuts.uff")
    } else {
        RUN_UP_OUTPUTS.to_string()
    }
}

fn summary(input: &Path, out: &Path, layout: &LayoutSource, an: &Analysis, run_up_outputs: &str) {
    let f = &an.features;
    let op = &f.operating_point;
    println!(
        "{}: {:.1} s at {} Hz, {} block(s)",
        input.display(),
        f.duration_s,
        f.sample_rate_hz,
        an.blocks.len()
    );
    if layout.is_assumed() {
        println!("layout: {}", layout_text(layout));
    }
    let src = match &op.speed_source {
        SpeedSource::Tacho { channel, .. } => format!("tacho `{channel}`"),
        SpeedSource::Vibration {
            channel,
            tacho_unusable,
            ..
        } => match tacho_unusable {
            Some(why) => format!(
                "ESTIMATED from the mesh family on `{channel}` — the tacho gave no speed ({why})"
            ),
            None => format!("ESTIMATED from the mesh family on `{channel}`"),
        },
        SpeedSource::Given => "GIVEN (--speed-rpm, no mesh peak found)".into(),
    };
    let speed = match &an.run_up {
        // A sweep: the range first, the mean only beside it.
        Some(r) => format!(
            "{:.1}-{:.1} rpm run-up (mean {:.1}, spread {:.0} %)",
            op.speed_rpm_min,
            op.speed_rpm_max,
            op.speed_rpm_mean,
            100.0 * r.speed_variation
        ),
        None => format!(
            "{:.1} rpm (min {:.1}, max {:.1})",
            op.speed_rpm_mean, op.speed_rpm_min, op.speed_rpm_max
        ),
    };
    println!(
        "speed: {speed}, {src}; Z1 = {}{}, mesh {:.1} Hz, {:.0} meshing cycles",
        f.kinematics.z_pinion,
        f.kinematics
            .z_gear
            .map_or(String::new(), |z| format!(", Z2 = {z}")),
        op.mesh_hz_mean,
        op.meshing_cycles
    );
    match &op.torque {
        Some(t) => {
            let share = t
                .regime_fractions
                .drive
                .max(t.regime_fractions.coast)
                .max(t.regime_fractions.float);
            println!(
                "torque `{}`: mean {:.1} N·m, ripple {:.1} N·m rms, deadband ±{:.1} N·m, regime {} (drive {:.0} %, coast {:.0} %, float {:.0} %)",
                t.channel,
                t.torque_nm_mean,
                t.torque_nm_ripple_rms,
                t.deadband_nm,
                if share < 0.8 {
                    "mixed"
                } else {
                    t.regime.as_str()
                },
                100.0 * t.regime_fractions.drive,
                100.0 * t.regime_fractions.coast,
                100.0 * t.regime_fractions.float
            );
            if t.segments.len() > 1 {
                let segs: Vec<String> = t
                    .segments
                    .iter()
                    .map(|s| {
                        format!(
                            "{} {:.1}-{:.1} s",
                            s.regime.as_str(),
                            s.t_start_s,
                            s.t_end_s
                        )
                    })
                    .collect();
                println!("  segments: {}", segs.join(", "));
            }
        }
        None => println!("torque: no torque channel"),
    }
    for c in f
        .channels
        .iter()
        .filter(|c| c.kind == ChannelKind::Acceleration)
    {
        let mesh = match c.order(OrderName::Mesh1x.as_str()).map(|o| o.value) {
            Some(OrderValue::Amplitude(a)) => format!("{a:.4} {}", c.unit),
            Some(OrderValue::AboveNyquist { .. }) => "above_nyquist".into(),
            None => "-".into(),
        };
        let opt = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.2}"));
        println!(
            "  {:<12} rms {:.4} {}  kurtosis {}  crest {}  mesh_1x {}  FM4 {}  NA4 {}  gear shaft FM4 {}  NA4 {}",
            c.channel,
            c.stats.rms,
            c.unit,
            opt(c.stats.kurtosis),
            opt(c.stats.crest_factor),
            mesh,
            opt(c.gear.fm4),
            opt(c.gear.na4),
            opt(c.gear_shaft.and_then(|g| g.fm4)),
            opt(c.gear_shaft.and_then(|g| g.na4))
        );
    }
    if let Some(r) = &an.run_up {
        if an.blocks.len() > 1 {
            let ranges: Vec<String> = an
                .blocks
                .iter()
                .map(|b| {
                    let o = &b.features.operating_point;
                    format!(
                        "{:.1}-{:.1} s {:.0}-{:.0} rpm",
                        b.t_start_s,
                        b.t_start_s + b.features.duration_s,
                        o.speed_rpm_min,
                        o.speed_rpm_max
                    )
                })
                .collect();
            println!("  blocks: {}", ranges.join(", "));
        }
        println!(
            "run-up: speed spread {:.0} % > {:.0} %: order cuts of {} orders in {}-revolution windows, {:.0} rpm bins; {}",
            100.0 * r.speed_variation,
            100.0 * RUNUP_SPEED_VARIATION,
            r.orders.len(),
            r.window_revs,
            r.bin_width_rpm,
            run_up_outputs
        );
    }
    println!("wrote {}", out.display());
}
