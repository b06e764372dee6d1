//! What `compare` writes: orders.csv, indicators.csv, compare.json and report.html, from a
//! [`Comparison`] computed by [`crate::diagnose::compare_to_model`].

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::diagnose::{Comparison, IndicatorRow, OrderRow, SegmentCompare};
use crate::error::{Error, Result};
use crate::features::Analysis;
use crate::ingest::ChannelKind;
use crate::model::schedule::TorqueSchedule;
use crate::report::html::{HtmlPage, Tone};
use crate::report::plot::{LinePlot, Marker, Series, with_ext};
use crate::report::write::{self, CsvTable};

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
    segments: &'a [SegmentCompare],
}

/// Writes orders.csv, indicators.csv, compare.json and report.html of `cmp` (the model beside the
/// recording `input`) into `out`, which is created. Returns the report's path.
///
/// # Errors
/// [`Error::Io`], [`Error::Serialize`] and [`Error::Plot`] naming the file.
pub fn write_comparison(out: &Path, input: &Path, cmp: &Comparison) -> Result<PathBuf> {
    let (orders, inds, level) = (&cmp.orders, &cmp.indicators, &cmp.level);
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let opt = |x: Option<f64>| x.map_or(String::new(), |v| format!("{v:.6e}"));
    let mut t = CsvTable::create(
        &out.join("orders.csv"),
        &[
            "channel",
            "order_name",
            "order",
            "bench",
            "model",
            "model_over_bench_db",
        ],
    )?;
    for r in orders {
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
        &out.join("indicators.csv"),
        &["channel", "indicator", "bench", "model"],
    )?;
    for r in inds {
        t.row(&[
            r.channel.clone(),
            r.indicator.clone(),
            opt(r.bench),
            opt(r.model),
        ])?;
    }
    t.finish()?;
    write::json(
        &out.join("compare.json"),
        &CompareFile {
            axlediag_version: env!("CARGO_PKG_VERSION"),
            recording: input.display().to_string(),
            wear_class: level.class.as_str().to_string(),
            backlash_mm: level.effects.backlash_mm,
            speed_rpm: cmp.speed_rpm,
            schedule: &cmp.schedule,
            orders,
            indicators: inds,
            segments: &cmp.segments,
        },
        "comparison",
    )?;
    report(
        out,
        input,
        cmp.z_pinion,
        level,
        cmp.speed_rpm,
        &cmp.bench,
        &cmp.model,
        orders,
        inds,
        &cmp.bench_measured,
        &cmp.model_measured,
    )
}

#[allow(clippy::too_many_arguments)]
fn report(
    out: &Path,
    input: &Path,
    z_pinion: u32,
    level: &crate::model::wear::WearLevel,
    speed: f64,
    bench: &Analysis,
    model: &Analysis,
    orders: &[OrderRow],
    inds: &[IndicatorRow],
    bench_m: &crate::diagnose::Measured,
    model_m: &crate::diagnose::Measured,
) -> Result<PathBuf> {
    let name = input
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
    // Channel names come from the recording: each plot's file name made safe and unique.
    let mut names = crate::files::OutputNames::new();
    for fixed in ["orders", "indicators", "compare", "report"] {
        names.reserve(fixed);
    }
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
        let stem = out.join(names.claim("spectrum_", &c.channel));
        plot.write(&stem)?;
        page.figure(
            &with_ext(&stem, "svg"),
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
    let path = out.join("report.html");
    page.write(&path)?;
    Ok(path)
}
