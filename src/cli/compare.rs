//! `axlediag compare`: the model at a recording's own operating point and torque sequence, at a
//! chosen wear level, synthesized through the housing and analysed by the same code, side by side
//! with the bench: spectra overlay, order table, indicator table, segment features, report.html.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;
use serde::Serialize;

use crate::bench::{Rendered, SynthConfig, synthesize_schedule};
use crate::cli::diagnose::LibraryArgs;
use crate::cli::synth::WearFlag;
use crate::dsp::features::{Analysis, BlockOptions, ChannelFeatures, analyze_recording};
use crate::dsp::order::OrderValue;
use crate::error::Error;
use crate::ingest::{ChannelKind, ReadOptions, read_recording};
use crate::model::schedule::{TorquePhase, TorqueSchedule};
use crate::report::html::{HtmlPage, Tone};
use crate::report::plot::{LinePlot, Marker, Series};
use crate::report::write::{self, CsvTable};
use crate::signature::{Measured, TRANSITION_S, measure, phase_kind};

/// Flags of `compare`.
#[derive(Debug, Args)]
pub struct CompareArgs {
    /// The bench recording (.wav, .csv, .csv.gz).
    pub input: PathBuf,
    /// Total backlash of the model, mm (the other wear effects follow models/wear.toml).
    #[arg(long)]
    pub backlash_mm: Option<f64>,
    /// Wear class of the model (its representative level in models/wear.toml).
    #[arg(long, value_enum)]
    pub wear: Option<WearFlag>,
    /// Model, housing, wear and signature settings (the cache flags are not used here).
    #[command(flatten)]
    pub library: LibraryArgs,
    /// Channel map (TOML) instead of the sidecar.
    #[arg(long)]
    pub channels: Option<PathBuf>,
    /// Seed of the model recording's sensor noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder.
    #[arg(long, default_value = "out/compare")]
    pub out: PathBuf,
}

/// One row of the order table.
#[derive(Debug, Serialize)]
struct OrderRow {
    channel: String,
    order_name: String,
    order: f64,
    bench: Option<f64>,
    model: Option<f64>,
    model_over_bench_db: Option<f64>,
}

/// One row of the indicator table.
#[derive(Debug, Serialize)]
struct IndicatorRow {
    channel: String,
    indicator: String,
    bench: Option<f64>,
    model: Option<f64>,
}

#[derive(Debug, Serialize)]
struct CompareFile<'a> {
    axlediag_version: &'static str,
    recording: String,
    wear_class: String,
    backlash_mm: f64,
    speed_rpm: f64,
    schedule: &'a TorqueSchedule,
    orders: &'a [OrderRow],
    indicators: &'a [IndicatorRow],
    segments: Vec<SegmentCompare>,
}

#[derive(Debug, Serialize)]
struct SegmentCompare {
    index: usize,
    regime: String,
    bench: crate::signature::FeatureVector,
    model: crate::signature::FeatureVector,
}

fn amp(v: &OrderValue) -> Option<f64> {
    match v {
        OrderValue::Amplitude(a) => Some(*a),
        OrderValue::AboveNyquist { .. } => None,
    }
}

fn indicators(c: &ChannelFeatures) -> Vec<(&'static str, Option<f64>)> {
    vec![
        ("rms_ac", Some(c.rms_ac)),
        ("kurtosis", c.stats.kurtosis),
        ("crest_factor", c.stats.crest_factor),
        ("fm0", c.gear.fm0),
        ("fm4", c.gear.fm4),
        ("m6a", c.gear.m6a),
        ("er", c.gear.er),
        ("slf", c.gear.slf),
        ("gear_shaft_fm4", c.gear_shaft.and_then(|g| g.fm4)),
        ("gear_shaft_er", c.gear_shaft.and_then(|g| g.er)),
        ("envelope_pinion_1x", c.envelope_pinion_1x),
    ]
}

/// The recording's own torque sequence: one phase per measured segment, its mean torque, its
/// full length (the last phase to the end of the recording).
fn own_schedule(m: &Measured) -> TorqueSchedule {
    TorqueSchedule::Cycle {
        phases: m
            .segments
            .iter()
            .map(|s| TorquePhase {
                kind: phase_kind(s.regime),
                duration_s: s.t_end_s - s.t_start_s,
                torque_nm: s.torque_nm,
            })
            .collect(),
        transition_s: TRANSITION_S,
    }
}

/// Runs `compare`.
///
/// # Errors
/// Bad flags, unreadable files, model and analysis failures, output errors.
pub fn run(a: &CompareArgs) -> anyhow::Result<ExitCode> {
    let ctx = a.library.context()?;
    let level = ctx.wear.level(a.wear.map(WearFlag::class), a.backlash_mm)?;
    let model = level.apply(&ctx.model, &ctx.wear.base_error_profile)?;
    let rec = read_recording(
        &a.input,
        &ReadOptions {
            channel_map: a.channels.clone(),
            rate_hz: None,
        },
    )
    .with_context(|| format!("reading {}", a.input.display()))?;
    let fopts = ctx.feature_options();
    let bench_m = measure(&rec, &fopts, &ctx.config)
        .with_context(|| format!("analyzing {}", a.input.display()))?;
    if bench_m.segments.iter().any(|s| !s.torque_nm.is_finite()) {
        return Err(Error::NotDiagnosable {
            path: a.input.clone(),
            what: "segment torque".into(),
            expected: "a finite mean torque in every segment".into(),
            got: "a segment without one".into(),
        }
        .into());
    }
    let speed = bench_m.features.operating_point.speed_rpm_mean;
    let schedule = own_schedule(&bench_m);
    let cfg = SynthConfig {
        speed_rpm: speed,
        torque_nm: bench_m.segments.first().map_or(0.0, |s| s.torque_nm),
        duration_s: rec.duration_s(),
        seed: a.seed,
        sample_rate_hz: rec.sample_rate_hz,
        ..SynthConfig::default()
    };
    let syn = synthesize_schedule(
        &model,
        &ctx.housing,
        Some(&level),
        &cfg,
        &schedule,
        Rendered::All,
    )
    .context("synthesizing the model recording")?;
    let model_m = measure(&syn.recording, &fopts, &ctx.config).context("analyzing the model")?;
    let blocks = BlockOptions::default();
    let bench_an = analyze_recording(&rec, &fopts, &blocks)?;
    let model_an = analyze_recording(&syn.recording, &fopts, &blocks)?;

    // Tables: every channel the two have in common (by name).
    let mut orders = Vec::new();
    let mut inds = Vec::new();
    for bc in &bench_an.features.channels {
        let Some(mc) = model_an.features.channel(&bc.channel) else {
            continue;
        };
        for bo in &bc.orders {
            let mo = mc.order(&bo.name);
            let (b, m) = (amp(&bo.value), mo.and_then(|o| amp(&o.value)));
            orders.push(OrderRow {
                channel: bc.channel.clone(),
                order_name: bo.name.clone(),
                order: bo.order,
                bench: b,
                model: m,
                model_over_bench_db: match (b, m) {
                    (Some(b), Some(m)) if b > 0.0 && m > 0.0 => Some(20.0 * (m / b).log10()),
                    _ => None,
                },
            });
        }
        for ((name, b), (_, m)) in indicators(bc).into_iter().zip(indicators(mc)) {
            inds.push(IndicatorRow {
                channel: bc.channel.clone(),
                indicator: name.to_string(),
                bench: b,
                model: m,
            });
        }
    }
    std::fs::create_dir_all(&a.out).map_err(|e| Error::io(&a.out, e))?;
    let opt = |x: Option<f64>| x.map_or(String::new(), |v| format!("{v:.6e}"));
    let mut t = CsvTable::create(
        &a.out.join("orders.csv"),
        &[
            "channel",
            "order_name",
            "order",
            "bench",
            "model",
            "model_over_bench_db",
        ],
    )?;
    for r in &orders {
        t.row(&[
            r.channel.clone(),
            r.order_name.clone(),
            format!("{}", r.order),
            opt(r.bench),
            opt(r.model),
            r.model_over_bench_db
                .map_or(String::new(), |v| format!("{v:.2}")),
        ])?;
    }
    t.finish()?;
    let mut t = CsvTable::create(
        &a.out.join("indicators.csv"),
        &["channel", "indicator", "bench", "model"],
    )?;
    for r in &inds {
        t.row(&[
            r.channel.clone(),
            r.indicator.clone(),
            opt(r.bench),
            opt(r.model),
        ])?;
    }
    t.finish()?;
    let segments: Vec<SegmentCompare> = bench_m
        .segments
        .iter()
        .enumerate()
        .map(|(i, s)| SegmentCompare {
            index: i,
            regime: s.regime.as_str().to_string(),
            bench: s.features.clone(),
            model: model_m
                .segments
                .get(i)
                .map(|m| m.features.clone())
                .unwrap_or_default(),
        })
        .collect();
    write::json(
        &a.out.join("compare.json"),
        &CompareFile {
            axlediag_version: env!("CARGO_PKG_VERSION"),
            recording: a.input.display().to_string(),
            wear_class: level.class.as_str().to_string(),
            backlash_mm: level.effects.backlash_mm,
            speed_rpm: speed,
            schedule: &schedule,
            orders: &orders,
            indicators: &inds,
            segments,
        },
        "comparison",
    )?;
    let report = report(
        a,
        model.z_pinion(),
        &level,
        speed,
        &bench_an,
        &model_an,
        &orders,
        &inds,
        &bench_m,
        &model_m,
    )?;
    println!(
        "compare {}: model at {:.0} rpm, {} segment(s) ({}), wear {} (b = {:.3} mm)",
        a.input.display(),
        speed,
        bench_m.segments.len(),
        bench_m
            .segments
            .iter()
            .map(|s| s.regime.as_str())
            .collect::<Vec<_>>()
            .join("-"),
        level.class,
        level.effects.backlash_mm
    );
    if let Some(c) = bench_an
        .features
        .channels
        .iter()
        .find(|c| c.kind == ChannelKind::Acceleration)
    {
        for n in ["mesh_1x", "mesh_2x", "mesh_0.5x"] {
            if let Some(r) = orders
                .iter()
                .find(|r| r.channel == c.channel && r.order_name == n)
            {
                println!(
                    "  {} {:<10} bench {:>11}  model {:>11}  model/bench {}",
                    r.channel,
                    n,
                    opt(r.bench),
                    opt(r.model),
                    r.model_over_bench_db
                        .map_or("—".into(), |v| format!("{v:+.1} dB"))
                );
            }
        }
    }
    println!("  wrote {}", a.out.join("compare.json").display());
    println!("  wrote {}", report.display());
    Ok(ExitCode::SUCCESS)
}

#[allow(clippy::too_many_arguments)]
fn report(
    a: &CompareArgs,
    z_pinion: u32,
    level: &crate::model::wear::WearLevel,
    speed: f64,
    bench: &Analysis,
    model: &Analysis,
    orders: &[OrderRow],
    inds: &[IndicatorRow],
    bench_m: &Measured,
    model_m: &Measured,
) -> anyhow::Result<PathBuf> {
    let name = a
        .input
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut page = HtmlPage::new(&format!("axlediag compare — {name}"));
    page.verdict(
        Tone::Neutral,
        &format!(
            "Model at {} wear (b = {:.3} mm) beside the bench",
            level.class, level.effects.backlash_mm
        ),
        &[
            format!("pinion speed {speed:.0} rpm, the recording's own torque sequence"),
            format!(
                "segments: {}",
                bench_m
                    .segments
                    .iter()
                    .map(|s| format!(
                        "{} {:.1} N·m ({:.2}–{:.2} s)",
                        s.regime.as_str(),
                        s.torque_nm,
                        s.t_start_s,
                        s.t_end_s
                    ))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ],
    );
    page.note("The model recording is synthesized through the housing and sensor model (models/housing-9x43.toml) and analysed by the same code as the bench. Absolute levels depend on the transfer path; the ratios compared by `diagnose` do not.");
    page.heading("Spectra");
    let mesh_hz = f64::from(z_pinion) * speed / 60.0;
    for c in bench
        .spectra
        .iter()
        .filter(|s| {
            bench.features.channel(&s.channel).is_some_and(|f| {
                f.kind == ChannelKind::Acceleration || f.kind == ChannelKind::Sound
            })
        })
        .take(2)
    {
        let Some(mc) = model.spectra.iter().find(|m| m.channel == c.channel) else {
            continue;
        };
        let pts = |an: &Analysis, amp: &[f64]| -> Vec<(f64, f64)> {
            an.spectrum_freq_hz
                .iter()
                .zip(amp)
                .map(|(f, a)| (*f, *a))
                .collect()
        };
        let plot = LinePlot {
            title: format!("{}: bench vs model", c.channel),
            x_label: "frequency, Hz".into(),
            y_label: format!("amplitude (one-sided peak, Hann), {}", c.unit),
            series: vec![
                Series {
                    name: "bench".into(),
                    points: pts(bench, &c.amplitude),
                },
                Series {
                    name: "model".into(),
                    points: pts(model, &mc.amplitude),
                },
            ],
            markers: (1..=4)
                .map(|h| h as f64 * mesh_hz)
                .filter(|f| *f < 0.45 * bench.features.sample_rate_hz)
                .enumerate()
                .map(|(i, f)| Marker {
                    x: f,
                    label: format!("{}× mesh", i + 1),
                })
                .collect(),
            log_y: true,
            log_x: false,
        };
        let stem = a.out.join(format!("spectrum_{}", c.channel));
        plot.write(&stem)?;
        page.figure(
            &stem.with_extension("svg"),
            &format!("{}: mean amplitude spectra.", c.channel),
        )?;
    }
    page.heading("Orders");
    let f = |x: Option<f64>| x.map_or("above Nyquist".to_string(), |v| format!("{v:.4e}"));
    let rows: Vec<Vec<String>> = orders
        .iter()
        .filter(|r| r.channel.starts_with("acc_"))
        .map(|r| {
            vec![
                r.channel.clone(),
                r.order_name.clone(),
                format!("{:.3}", r.order),
                f(r.bench),
                f(r.model),
                r.model_over_bench_db
                    .map_or("—".into(), |v| format!("{v:+.1}")),
            ]
        })
        .collect();
    page.table(
        &[
            "channel",
            "order",
            "order re pinion",
            "bench",
            "model",
            "model/bench, dB",
        ],
        &rows,
    );
    page.heading("Indicators");
    let g = |x: Option<f64>| x.map_or("—".to_string(), |v| format!("{v:.4}"));
    let rows: Vec<Vec<String>> = inds
        .iter()
        .map(|r| {
            vec![
                r.channel.clone(),
                r.indicator.clone(),
                g(r.bench),
                g(r.model),
            ]
        })
        .collect();
    page.table(&["channel", "indicator", "bench", "model"], &rows);
    page.heading("Segment features (compared by diagnose)");
    for (i, s) in bench_m.segments.iter().enumerate() {
        let Some(ms) = model_m.segments.get(i) else {
            continue;
        };
        page.paragraph(&format!("segment {i}: {}", s.regime.as_str()));
        let rows: Vec<Vec<String>> = s
            .features
            .iter()
            .filter(|(k, _)| k.starts_with("acc_pinion."))
            .map(|(k, v)| {
                vec![
                    k.clone(),
                    format!("{v:.3}"),
                    ms.features.get(k).map_or("—".into(), |m| format!("{m:.3}")),
                ]
            })
            .collect();
        page.table(&["feature (natural log)", "bench", "model"], &rows);
    }
    let path = a.out.join("report.html");
    page.write(&path)?;
    Ok(path)
}
