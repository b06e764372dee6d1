//! `axlediag analyze`: one recording → features.json, orders.csv, spectrum.csv, blocks.csv, plots,
//! and a short summary on the terminal. The file is read block by block (never whole).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;
use serde::Serialize;

use crate::dsp::features::{
    Analysis, BlockOptions, FeatureOptions, Features, Kinematics, SpeedSource, analyze_blocks,
};
use crate::dsp::order::OrderValue;
use crate::error::Error;
use crate::ingest::{ChannelKind, LayoutSource, ReadOptions, RecordingReader};
use crate::model::GearModel;
use crate::report::plot::{BarGroup, BarPlot, LinePlot, Marker, Series};
use crate::report::write::{self, CsvTable};

/// Flags of `analyze`.
#[derive(Debug, Args)]
pub struct AnalyzeArgs {
    /// Recording (.wav, .csv, .csv.gz), or a folder: then every recording in it, one row each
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
    /// Pinion speed hint, rpm, for recordings without a tacho (refined from the mesh peak ±10 %).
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
    /// Output folder.
    #[arg(long, default_value = "out/analyze")]
    pub out: PathBuf,
}

/// features.json.
#[derive(Debug, Serialize)]
struct FeaturesFile<'a> {
    axlediag_version: &'static str,
    recording: String,
    layout: String,
    layout_assumed: bool,
    block_s: f64,
    hop_s: f64,
    blocks: usize,
    conventions: &'static str,
    features: &'a Features,
}

const CONVENTIONS: &str = "speed: pinion rpm; orders re pinion (mesh = Z1); order amplitudes and spectra one-sided peak amplitude, Hann, in the channel unit; above_nyquist = order above 0.45 fs at the top speed; kurtosis Pearson (normal 3); TSA gear metrics: gear = pinion shaft (mesh order Z1), gear_shaft = gear shaft (mesh order Z2, null without Z2 or under 2 gear revs); wavelet db4 level 3 periodization frequency order, fractions of the total; see docs/analyze.md";

fn bad_flag(name: &str, value: impl ToString, allowed: &str) -> anyhow::Error {
    Error::InvalidArgument {
        name: name.into(),
        value: value.to_string(),
        allowed: allowed.into(),
    }
    .into()
}

fn kinematics(a: &AnalyzeArgs) -> anyhow::Result<Kinematics> {
    if a.pinion_teeth == Some(0) {
        return Err(bad_flag("--pinion-teeth", 0, ">= 1 teeth"));
    }
    if a.gear_teeth == Some(0) {
        return Err(bad_flag("--gear-teeth", 0, ">= 1 teeth"));
    }
    if a.pulses_per_rev == Some(0) {
        return Err(bad_flag("--pulses-per-rev", 0, ">= 1 pulse per revolution"));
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
    if let Some(s) = a.speed_rpm
        && !(s.is_finite() && s > 0.0)
    {
        return Err(bad_flag("--speed-rpm", s, "a finite speed > 0 rpm"));
    }
    if !(a.block_s.is_finite() && a.block_s > 0.0) {
        return Err(bad_flag("--block-s", a.block_s, "a finite length > 0 s"));
    }
    let hop_s = a.hop_s.unwrap_or(a.block_s);
    if !(hop_s.is_finite() && hop_s > 0.0 && hop_s <= a.block_s) {
        return Err(bad_flag(
            "--hop-s",
            hop_s,
            &format!("0 < hop <= --block-s ({} s)", a.block_s),
        ));
    }
    let kin = kinematics(a)?;
    if a.input.is_dir() {
        return run_folder(a, &kin, hop_s);
    }
    let an = analyze_one(a, &a.input, &a.out, &kin, hop_s)?;
    summary(&a.input, &a.out, &an.layout, &an.analysis);
    Ok(ExitCode::SUCCESS)
}

/// A recording analysed and written.
struct Analysed {
    layout: LayoutSource,
    analysis: Analysis,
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
    let layout = reader.info().layout.clone();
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
    let file = FeaturesFile {
        axlediag_version: env!("CARGO_PKG_VERSION"),
        recording: input.display().to_string(),
        layout: layout_text(&layout),
        layout_assumed: layout.is_assumed(),
        block_s: a.block_s,
        hop_s,
        blocks: analysis.blocks.len(),
        conventions: CONVENTIONS,
        features: &analysis.features,
    };
    write::json(&out.join("features.json"), &file, "features")?;
    write_orders(&out.join("orders.csv"), &analysis.features)?;
    write_spectrum(&out.join("spectrum.csv"), &analysis)?;
    write_blocks(&out.join("blocks.csv"), &analysis)?;
    if !a.no_plots {
        plots(out, &analysis)?;
    }
    Ok(Analysed { layout, analysis })
}

/// Recording files of a folder (.wav, .csv, .csv.gz), sorted by name.
pub(crate) fn recordings_in(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| Error::io(dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let n = p
                .file_name()
                .map(|n| n.to_string_lossy().to_lowercase())
                .unwrap_or_default();
            p.is_file()
                && (n.ends_with(".wav")
                    || n.ends_with(".csv.gz")
                    || (n.ends_with(".csv") && n != "manifest.csv"))
        })
        .collect();
    files.sort();
    Ok(files)
}

/// `<out>/<stem>/` for one recording of a folder.
pub(crate) fn stem_of(p: &Path) -> String {
    let n = p
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    n.trim_end_matches(".gz")
        .trim_end_matches(".csv")
        .trim_end_matches(".wav")
        .to_string()
}

/// Analyses every recording of a folder; a bad file is reported and the batch goes on.
fn run_folder(a: &AnalyzeArgs, kin: &Kinematics, hop_s: f64) -> anyhow::Result<ExitCode> {
    let files = recordings_in(&a.input)?;
    if files.is_empty() {
        return Err(bad_flag(
            "input",
            a.input.display(),
            "a recording (.wav, .csv, .csv.gz) or a folder holding some",
        ));
    }
    std::fs::create_dir_all(&a.out).map_err(|e| Error::io(&a.out, e))?;
    let mut table = CsvTable::create(
        &a.out.join("summary.csv"),
        &[
            "file",
            "status",
            "layout",
            "duration_s",
            "speed_rpm_mean",
            "torque_nm_mean",
            "regime",
            "channel",
            "rms",
            "kurtosis",
            "crest_factor",
            "mesh_1x",
            "mesh_2x",
            "fm4",
            "gear_shaft_fm4",
            "error",
        ],
    )?;
    println!(
        "{:<38} {:>8} {:>8} {:<8} {:>9} {:>6} {:>6} {:>9} {:>6} {:>10}",
        "recording", "rpm", "N·m", "regime", "rms", "kurt", "crest", "mesh_1x", "FM4", "gear FM4"
    );
    let mut failed = 0usize;
    for f in &files {
        let name = f
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        match analyze_one(a, f, &a.out.join(stem_of(f)), kin, hop_s) {
            Ok(an) => {
                let op = &an.analysis.features.operating_point;
                let (tq, regime) = op.torque.as_ref().map_or((f64::NAN, "—".to_string()), |t| {
                    let share = t
                        .regime_fractions
                        .drive
                        .max(t.regime_fractions.coast)
                        .max(t.regime_fractions.float);
                    (
                        t.torque_nm_mean,
                        if share < 0.8 {
                            "mixed".into()
                        } else {
                            t.regime.as_str().to_string()
                        },
                    )
                });
                let acc = an
                    .analysis
                    .features
                    .channels
                    .iter()
                    .find(|c| c.kind == ChannelKind::Acceleration);
                let order = |c: &crate::dsp::features::ChannelFeatures, n: &str| {
                    c.orders
                        .iter()
                        .find(|o| o.name == n)
                        .map_or(String::new(), |o| order_cell(&o.value))
                };
                if let Some(c) = acc {
                    println!(
                        "{:<38} {:>8.1} {:>8.1} {:<8} {:>9.4} {:>6.2} {:>6.2} {:>9.4} {:>6.2} {:>10.2}{}",
                        name,
                        op.speed_rpm_mean,
                        tq,
                        regime,
                        c.stats.rms,
                        c.stats.kurtosis.unwrap_or(f64::NAN),
                        c.stats.crest_factor.unwrap_or(f64::NAN),
                        match c
                            .orders
                            .iter()
                            .find(|o| o.name == "mesh_1x")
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
                for c in an
                    .analysis
                    .features
                    .channels
                    .iter()
                    .filter(|c| c.kind == ChannelKind::Acceleration)
                {
                    table.row(&[
                        name.clone(),
                        "ok".into(),
                        format!("\"{}\"", layout_text(&an.layout)),
                        format!("{:.3}", an.analysis.features.duration_s),
                        format!("{:.3}", op.speed_rpm_mean),
                        format!("{tq:.3}"),
                        regime.clone(),
                        c.channel.clone(),
                        format!("{:.6e}", c.stats.rms),
                        num(c.stats.kurtosis),
                        num(c.stats.crest_factor),
                        order(c, "mesh_1x"),
                        order(c, "mesh_2x"),
                        num(c.gear.fm4),
                        num(c.gear_shaft.and_then(|g| g.fm4)),
                        String::new(),
                    ])?;
                }
            }
            Err(e) => {
                failed += 1;
                let text = crate::cli::error_text(&e);
                eprintln!("{}: {text}", f.display());
                let msg = text.replace('"', "'");
                table.row(&[
                    name.clone(),
                    "failed".into(),
                    String::new(),
                    String::new(),
                    String::new(),
                    String::new(),
                    String::new(),
                    String::new(),
                    String::new(),
                    String::new(),
                    String::new(),
                    String::new(),
                    String::new(),
                    String::new(),
                    String::new(),
                    format!("\"{msg}\""),
                ])?;
            }
        }
    }
    table.finish()?;
    println!(
        "{} recording(s), {} failed; wrote {}/summary.csv and one folder per recording (features.json, orders.csv, spectrum.csv, blocks.csv, plots)",
        files.len(),
        failed,
        a.out.display()
    );
    Ok(if failed > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

fn layout_text(l: &LayoutSource) -> String {
    match l {
        LayoutSource::Sidecar(p) => format!("sidecar {}", p.display()),
        LayoutSource::Explicit(p) => format!("channel map {}", p.display()),
        LayoutSource::AssumedPaperBench => {
            "assumed: the paper's 11-channel bench (3 acc, 3 torque, 4 mic, 1 tacho 1 pulse/rev)"
                .into()
        }
        LayoutSource::HeaderNames => "assumed: kinds guessed from CSV header names".into(),
    }
}

fn num(v: Option<f64>) -> String {
    v.map_or(String::new(), |x| format!("{x:.9e}"))
}

fn order_cell(v: &OrderValue) -> String {
    match v {
        OrderValue::Amplitude(a) => format!("{a:.9e}"),
        OrderValue::AboveNyquist { .. } => "above_nyquist".into(),
    }
}

fn write_orders(path: &Path, f: &Features) -> crate::Result<()> {
    let mut t = CsvTable::create(
        path,
        &[
            "channel",
            "unit",
            "order_name",
            "order",
            "amplitude",
            "amplitude_over_rms",
        ],
    )?;
    for c in &f.channels {
        for o in &c.orders {
            t.row(&[
                c.channel.clone(),
                c.unit.clone(),
                o.name.clone(),
                format!("{:.6}", o.order),
                order_cell(&o.value),
                num(o.amplitude_over_rms),
            ])?;
        }
    }
    t.finish()
}

fn write_spectrum(path: &Path, a: &Analysis) -> crate::Result<()> {
    let mut header = vec!["freq_hz".to_string()];
    for s in &a.spectra {
        header.push(format!(
            "{} [{}] one-sided amplitude Hann",
            s.channel, s.unit
        ));
    }
    let refs: Vec<&str> = header.iter().map(String::as_str).collect();
    let mut t = CsvTable::create(path, &refs)?;
    for (k, f) in a.spectrum_freq_hz.iter().enumerate() {
        let mut row = vec![format!("{f:.6}")];
        for s in &a.spectra {
            row.push(format!(
                "{:.6e}",
                s.amplitude.get(k).copied().unwrap_or(0.0)
            ));
        }
        t.row(&row)?;
    }
    t.finish()
}

const BLOCK_ORDERS: [&str; 4] = ["mesh_1x", "mesh_2x", "mesh_3x", "mesh_4x"];

fn write_blocks(path: &Path, a: &Analysis) -> crate::Result<()> {
    let mut header: Vec<String> = [
        "index",
        "t_start_s",
        "duration_s",
        "meshing_cycles",
        "speed_rpm_mean",
        "speed_rpm_min",
        "speed_rpm_max",
        "speed_estimated",
        "torque_nm_mean",
        "regime",
    ]
    .iter()
    .map(|s| (*s).to_string())
    .collect();
    for c in &a.features.channels {
        let (n, u) = (&c.channel, &c.unit);
        header.push(format!("{n}_rms_{u}"));
        header.push(format!("{n}_kurtosis"));
        header.push(format!("{n}_crest_factor"));
        for o in BLOCK_ORDERS {
            header.push(format!("{n}_{o}_{u}"));
        }
        header.push(format!("{n}_fm4"));
        header.push(format!("{n}_na4"));
        header.push(format!("{n}_gear_shaft_fm4"));
        header.push(format!("{n}_gear_shaft_na4"));
    }
    let refs: Vec<&str> = header.iter().map(String::as_str).collect();
    let mut t = CsvTable::create(path, &refs)?;
    for b in &a.blocks {
        let f = &b.features;
        let op = &f.operating_point;
        let mut row = vec![
            b.index.to_string(),
            format!("{:.6}", b.t_start_s),
            format!("{:.6}", f.duration_s),
            format!("{:.3}", b.meshing_cycles),
            format!("{:.4}", op.speed_rpm_mean),
            format!("{:.4}", op.speed_rpm_min),
            format!("{:.4}", op.speed_rpm_max),
            op.speed_estimated.to_string(),
            num(op.torque.as_ref().map(|t| t.torque_nm_mean)),
            op.torque
                .as_ref()
                .map_or(String::new(), |t| t.regime.as_str().to_string()),
        ];
        for c in &f.channels {
            row.push(num(Some(c.stats.rms)));
            row.push(num(c.stats.kurtosis));
            row.push(num(c.stats.crest_factor));
            for o in BLOCK_ORDERS {
                row.push(c.order(o).map_or(String::new(), |o| order_cell(&o.value)));
            }
            row.push(num(c.gear.fm4));
            row.push(num(c.gear.na4));
            row.push(num(c.gear_shaft.and_then(|g| g.fm4)));
            row.push(num(c.gear_shaft.and_then(|g| g.na4)));
        }
        t.row(&row)?;
    }
    t.finish()
}

fn plots(out: &Path, a: &Analysis) -> crate::Result<()> {
    let f = &a.features;
    let z = f64::from(f.kinematics.z_pinion);
    let shaft_hz = f.operating_point.speed_rpm_mean / 60.0;
    let fs = f.sample_rate_hz;
    let accel: Vec<usize> = f
        .channels
        .iter()
        .enumerate()
        .filter(|(_, c)| c.kind == ChannelKind::Acceleration)
        .map(|(i, _)| i)
        .collect();
    let shown: Vec<usize> = if accel.is_empty() {
        (0..f.channels.len().min(3)).collect()
    } else {
        accel
    };
    // Spectrum with mesh harmonics and shaft orders marked (paper Fig. 18-19).
    let mut markers = Vec::new();
    for h in 1..=8 {
        let x = f64::from(h) * z * shaft_hz;
        if x < fs / 2.0 {
            markers.push(Marker {
                x,
                label: format!("{h}fm"),
            });
        }
    }
    markers.push(Marker {
        x: shaft_hz,
        label: "1xP".into(),
    });
    markers.push(Marker {
        x: 2.0 * shaft_hz,
        label: "2xP".into(),
    });
    if let Some(zg) = f.kinematics.z_gear {
        markers.push(Marker {
            x: z / f64::from(zg) * shaft_hz,
            label: "1xG".into(),
        });
    }
    for &i in &shown {
        let s = &a.spectra[i];
        LinePlot {
            title: format!(
                "{}: spectrum at {:.0} rpm (fm = {:.1} Hz)",
                s.channel,
                f.operating_point.speed_rpm_mean,
                z * shaft_hz
            ),
            x_label: "frequency, Hz".into(),
            y_label: format!("amplitude (one-sided, Hann), {}", s.unit),
            series: vec![Series {
                name: String::new(),
                points: a
                    .spectrum_freq_hz
                    .iter()
                    .copied()
                    .zip(s.amplitude.iter().copied())
                    .skip(1)
                    .collect(),
            }],
            markers: markers.clone(),
            log_y: true,
            log_x: false,
        }
        .write(&out.join(format!("spectrum_{}", s.channel)))?;
        let os = &a.order_spectra[i];
        let top = 4.5 * z;
        let mut om: Vec<Marker> = (1..=4)
            .map(|h| Marker {
                x: f64::from(h) * z,
                label: format!("{h}x mesh"),
            })
            .collect();
        om.push(Marker {
            x: 1.0,
            label: "1xP".into(),
        });
        LinePlot {
            title: format!("{}: order spectrum (re pinion)", os.channel),
            x_label: "order (re pinion shaft)".into(),
            y_label: format!("amplitude (one-sided, Hann), {}", s.unit),
            series: vec![Series {
                name: String::new(),
                points: os
                    .order
                    .iter()
                    .copied()
                    .zip(os.amplitude.iter().copied())
                    .filter(|(o, _)| *o > 0.0 && *o <= top)
                    .collect(),
            }],
            markers: om,
            log_y: true,
            log_x: false,
        }
        .write(&out.join(format!("order_spectrum_{}", os.channel)))?;
    }
    LinePlot {
        title: format!(
            "pinion speed{}",
            if f.operating_point.speed_estimated {
                " (estimated)"
            } else {
                ""
            }
        ),
        x_label: "time, s".into(),
        y_label: "speed, rpm".into(),
        series: vec![Series {
            name: String::new(),
            points: a.speed_profile_rpm.clone(),
        }],
        ..LinePlot::default()
    }
    .write(&out.join("speed_profile"))?;
    let with_bands: Vec<&crate::dsp::features::ChannelFeatures> = shown
        .iter()
        .map(|&i| &f.channels[i])
        .filter(|c| c.wavelet_bands.is_some())
        .collect();
    if let Some(first) = with_bands.first().and_then(|c| c.wavelet_bands.as_ref()) {
        BarPlot {
            title: "wavelet-packet energy (db4, level 3)".into(),
            x_label: "band, Hz".into(),
            y_label: "energy fraction".into(),
            categories: first
                .iter()
                .map(|b| format!("{:.0}-{:.0}", b.low_hz, b.high_hz))
                .collect(),
            groups: with_bands
                .iter()
                .map(|c| BarGroup {
                    name: c.channel.clone(),
                    values: c
                        .wavelet_bands
                        .iter()
                        .flatten()
                        .map(|b| b.fraction)
                        .collect(),
                })
                .collect(),
        }
        .write(&out.join("wavelet_energy"))?;
    }
    type Pick = fn(&crate::dsp::features::ChannelFeatures) -> Option<f64>;
    let trends: [(&str, &str, Pick); 3] = [
        ("trend_rms", "RMS, channel unit", |c| Some(c.stats.rms)),
        ("trend_kurtosis", "kurtosis (Pearson)", |c| c.stats.kurtosis),
        ("trend_fm4", "FM4", |c| c.gear.fm4),
    ];
    for (stem, label, pick) in trends {
        LinePlot {
            title: format!("{label} over the run"),
            x_label: "meshing cycles".into(),
            y_label: label.into(),
            series: shown
                .iter()
                .map(|&i| Series {
                    name: f.channels[i].channel.clone(),
                    points: a
                        .blocks
                        .iter()
                        .filter_map(|b| {
                            b.features
                                .channels
                                .get(i)
                                .and_then(pick)
                                .map(|v| (b.meshing_cycles, v))
                        })
                        .collect(),
                })
                .collect(),
            ..LinePlot::default()
        }
        .write(&out.join(stem))?;
    }
    Ok(())
}

fn summary(input: &Path, out: &Path, layout: &LayoutSource, an: &Analysis) {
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
                "ESTIMATED from the mesh peak on `{channel}` — the tacho gave no speed ({why})"
            ),
            None => format!("ESTIMATED from the mesh peak on `{channel}`"),
        },
        SpeedSource::Given => "GIVEN (--speed-rpm, no mesh peak found)".into(),
    };
    println!(
        "speed: {:.1} rpm (min {:.1}, max {:.1}), {src}; Z1 = {}{}, mesh {:.1} Hz, {:.0} meshing cycles",
        op.speed_rpm_mean,
        op.speed_rpm_min,
        op.speed_rpm_max,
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
        let mesh = match c.order("mesh_1x").map(|o| o.value) {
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
    println!("wrote {}", out.display());
}
