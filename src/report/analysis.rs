//! What `analyze` writes for one recording: features.json, orders.csv, spectrum.csv, blocks.csv
//! and the spectrum, order-spectrum, speed and indicator plots; for a speed sweep also
//! order_cuts.csv, the Campbell maps and the order-cut plot (presentation only: the analysis is
//! computed by [`crate::features`] before it comes here).

use std::path::Path;

use serde::Serialize;

use crate::dsp::order::OrderName;
use crate::dsp::order::OrderValue;
use crate::error::Result;
use crate::features::{Analysis, ChannelFeatures, FeatureId, Features, GearMetric, RunUp, Unit};
use crate::files::{OutputNames, RenamedFile};
use crate::ingest::{ChannelKind, LayoutSource};
use crate::report::plot::{BarGroup, BarPlot, LinePlot, Marker, Series};
use crate::report::runup::{CampbellPlot, CutPanel, OrderCutPlot, OrderLine};
use crate::report::write::{self, CsvTable};

/// The files `write_analysis` writes under fixed names (without extension; also `trend_<key>`
/// of [`TREND_FEATURES`]).
const FIXED_STEMS: [&str; 7] = [
    "features",
    "orders",
    "spectrum",
    "blocks",
    "order_cuts",
    "speed_profile",
    "wavelet_energy",
];

/// The file names of a recording's per-channel plots: channel names come from the data, so each
/// goes through [`OutputNames`] (safe, unique in the folder).
struct PlotFiles {
    /// Per shown channel (index into the features' channels): `spectrum_…`, `order_spectrum_…`.
    spectra: Vec<(usize, String, String)>,
    /// Per Campbell map of a sweep: `campbell_…`.
    campbell: Vec<String>,
    names: OutputNames,
}

impl PlotFiles {
    fn new(a: &Analysis, plots: bool) -> PlotFiles {
        let mut names = OutputNames::new();
        for f in FIXED_STEMS {
            names.reserve(f);
        }
        for id in TREND_FEATURES {
            names.reserve(&format!("trend_{id}"));
        }
        let (mut spectra, mut campbell) = (Vec::new(), Vec::new());
        if plots {
            for i in shown_channels(&a.features) {
                let s = names.claim("spectrum_", &a.spectra[i].channel);
                let o = names.claim("order_spectrum_", &a.order_spectra[i].channel);
                spectra.push((i, s, o));
            }
            for c in a.run_up.iter().flat_map(|r| &r.campbell) {
                campbell.push(names.claim("campbell_", &c.channel));
            }
        }
        PlotFiles {
            spectra,
            campbell,
            names,
        }
    }
}

/// The channels with spectrum plots: the accelerometers, else the first three.
fn shown_channels(f: &Features) -> Vec<usize> {
    let accel: Vec<usize> = f
        .channels
        .iter()
        .enumerate()
        .filter(|(_, c)| c.kind == ChannelKind::Acceleration)
        .map(|(i, _)| i)
        .collect();
    if accel.is_empty() {
        (0..f.channels.len().min(3)).collect()
    } else {
        accel
    }
}

/// Writes everything `analyze` writes for one analysed recording into `out` (which must exist):
/// features.json, orders.csv, spectrum.csv, blocks.csv and, when `plots`, the plots; for a
/// sweep ([`Analysis::run_up`]) also order_cuts.csv and, when `plots`, `campbell_<channel>` and
/// `order_cuts`. A plot named after a channel has the channel's name made safe and unique
/// ([`OutputNames`]); the names changed are returned (and listed in features.json,
/// `renamed_files`).
///
/// # Errors
/// [`crate::Error::Io`], [`crate::Error::Serialize`] and [`crate::Error::Plot`] naming the file.
pub fn write_analysis(
    out: &Path,
    input: &Path,
    layout: &LayoutSource,
    analysis: &Analysis,
    (block_s, hop_s): (f64, f64),
    plots: Option<&SpectrumView>,
) -> Result<Vec<RenamedFile>> {
    let files = PlotFiles::new(analysis, plots.is_some());
    let file = FeaturesFile {
        axlediag_version: env!("CARGO_PKG_VERSION"),
        recording: input.display().to_string(),
        layout: layout_text(layout),
        layout_assumed: layout.is_assumed(),
        block_s,
        hop_s,
        blocks: analysis.blocks.len(),
        conventions: CONVENTIONS,
        renamed_files: files.names.renamed(),
        features: &analysis.features,
    };
    write::json(&out.join("features.json"), &file, "features")?;
    write_orders(&out.join("orders.csv"), &analysis.features)?;
    write_spectrum(&out.join("spectrum.csv"), analysis)?;
    write_blocks(&out.join("blocks.csv"), analysis)?;
    if let Some(view) = plots {
        write_plots(out, analysis, &files.spectra, view)?;
    }
    if let Some(r) = &analysis.run_up {
        write_order_cuts(&out.join("order_cuts.csv"), r)?;
        if plots.is_some() {
            write_runup_plots(out, analysis, r, &files.campbell)?;
        }
    }
    Ok(files.names.renamed().to_vec())
}

/// The output files of a sweep, for the lists `analyze` prints.
pub const RUN_UP_OUTPUTS: &str = "order_cuts.csv, campbell_<channel>.svg/.png, order_cuts.svg/.png";

/// The name of the tracked order `order` (`mesh_1x`, …), from the run-up's list.
fn order_name(r: &RunUp, order: f64) -> &str {
    r.orders
        .iter()
        .find(|o| o.order == order)
        .map_or("", |o| o.name.as_str())
}

/// The label of a named order for people (`mesh 1×`), else its name.
fn order_label(name: &str) -> String {
    name.parse::<OrderName>()
        .map_or_else(|_| name.to_string(), |n| n.label().to_string())
}

fn write_order_cuts(path: &Path, r: &RunUp) -> Result<()> {
    let mut t = CsvTable::create(
        path,
        &[
            "channel",
            "order",
            "order_name",
            "rpm_centre",
            "amplitude",
            "phase_rad",
            "windows",
        ],
    )?;
    for cut in &r.cuts {
        let name = order_name(r, cut.order);
        for (((c, a), p), n) in cut
            .rpm_centres
            .iter()
            .zip(&cut.amplitude)
            .zip(&cut.phase_rad)
            .zip(&cut.windows)
        {
            t.row(&[
                cut.channel.clone(),
                format!("{:.6}", cut.order),
                name.to_string(),
                format!("{c:.1}"),
                format!("{a:.9e}"),
                format!("{p:.6}"),
                n.to_string(),
            ])?;
        }
    }
    t.finish()
}

fn write_runup_plots(out: &Path, a: &Analysis, r: &RunUp, campbell: &[String]) -> Result<()> {
    let k = &a.features.kinematics;
    let lines: Vec<OrderLine> = [
        OrderName::Pinion1x,
        OrderName::Mesh1x,
        OrderName::Mesh2x,
        OrderName::Mesh3x,
        OrderName::Mesh4x,
    ]
    .into_iter()
    .filter_map(|n| {
        n.order(k.z_pinion, k.z_gear).map(|order| OrderLine {
            order,
            label: n.label().to_string(),
        })
    })
    .collect();
    let op = &a.features.operating_point;
    for (c, stem) in r.campbell.iter().zip(campbell) {
        CampbellPlot {
            title: format!(
                "{}: Campbell map, {:.0}-{:.0} rpm (Hann, {} samples, {:.0} rpm bins)",
                c.channel,
                op.speed_rpm_min,
                op.speed_rpm_max,
                r.campbell_frame_len,
                r.bin_width_rpm
            ),
            map: &c.map,
            unit: c.unit.clone(),
            bin_width_rpm: r.bin_width_rpm,
            lines: lines.clone(),
        }
        .write(&out.join(stem))?;
    }
    let panels = r
        .campbell
        .iter()
        .map(|c| {
            let cuts = r
                .cuts
                .iter()
                .filter(|cut| cut.channel == c.channel && !cut.rpm_centres.is_empty())
                .map(|cut| {
                    let name = order_name(r, cut.order);
                    (
                        cut,
                        format!("{} (order {})", order_label(name), fmt_order(cut.order)),
                    )
                })
                .collect();
            CutPanel {
                channel: c.channel.clone(),
                unit: c.unit.clone(),
                cuts,
            }
        })
        .collect();
    OrderCutPlot {
        title: format!(
            "order cuts, {} revolutions per window, {:.0} rpm bins",
            r.window_revs, r.bin_width_rpm
        ),
        panels,
    }
    .write(&out.join("order_cuts"))?;
    Ok(())
}

/// An order as people write it: `9`, `0.209`.
fn fmt_order(o: f64) -> String {
    if o.fract() == 0.0 {
        format!("{o:.0}")
    } else {
        format!("{o:.3}")
    }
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
    /// Channel names changed on their way into plot file names: `{name, file}`.
    renamed_files: &'a [RenamedFile],
    features: &'a Features,
}

const CONVENTIONS: &str = "speed: pinion rpm; orders re pinion (mesh = Z1); order amplitudes and spectra one-sided peak amplitude, Hann, in the channel unit; above_nyquist = order above 0.45 fs at the top speed; kurtosis Pearson (normal 3); TSA gear metrics: gear = pinion shaft (mesh order Z1), gear_shaft = gear shaft (mesh order Z2, null without Z2 or under 2 gear revs); wavelet db4 level 3 periodization frequency order, fractions of the total; see docs/conventions.md";

/// How the channel layout was found, in words.
pub fn layout_text(l: &LayoutSource) -> String {
    match l {
        LayoutSource::Sidecar(p) => format!("sidecar {}", p.display()),
        LayoutSource::Explicit(p) => format!("channel map {}", p.display()),
        LayoutSource::AssumedPaperBench => {
            "assumed: the paper's 11-channel bench (3 acc, 3 torque, 4 mic, 1 tacho 1 pulse/rev)"
                .into()
        }
        LayoutSource::HeaderNames => "assumed: kinds guessed from CSV header names".into(),
        LayoutSource::FileNames => {
            "assumed: the file's channel names and units, kinds guessed from names or units".into()
        }
        LayoutSource::AssumedAccelerometers => {
            "assumed: every channel an accelerometer in the file's own units (sensitivity 1, no role)"
                .into()
        }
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

fn write_orders(path: &Path, f: &Features) -> Result<()> {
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

fn write_spectrum(path: &Path, a: &Analysis) -> Result<()> {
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

/// Per-channel columns of blocks.csv: `<channel>_<key>`, `_<unit>` appended for the features in
/// the channel's unit.
const BLOCK_COLUMNS: [FeatureId; 11] = [
    FeatureId::Rms,
    FeatureId::Kurtosis,
    FeatureId::CrestFactor,
    FeatureId::Order(OrderName::Mesh1x),
    FeatureId::Order(OrderName::Mesh2x),
    FeatureId::Order(OrderName::Mesh3x),
    FeatureId::Order(OrderName::Mesh4x),
    FeatureId::Gear(GearMetric::Fm4),
    FeatureId::Gear(GearMetric::Na4),
    FeatureId::GearShaft(GearMetric::Fm4),
    FeatureId::GearShaft(GearMetric::Na4),
];

/// The CSV cell of feature `id` of channel `c`: an order's amplitude or `above_nyquist`, else
/// the value (empty where undefined).
fn feature_cell(id: FeatureId, c: &ChannelFeatures) -> String {
    match id {
        FeatureId::Order(o) => c
            .order(o.as_str())
            .map_or(String::new(), |o| order_cell(&o.value)),
        _ => num(id.value(c)),
    }
}

fn write_blocks(path: &Path, a: &Analysis) -> Result<()> {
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
        for id in BLOCK_COLUMNS {
            header.push(if id.unit() == Unit::Channel {
                format!("{n}_{id}_{u}")
            } else {
                format!("{n}_{id}")
            });
        }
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
            row.extend(BLOCK_COLUMNS.map(|id| feature_cell(id, c)));
        }
        t.row(&row)?;
    }
    t.finish()
}

/// How the spectrum plots show the spectrum (`analyze --spectrum-max-hz`, `--spectrum-log-freq`,
/// `--spectrum-db`); `spectrum.csv` always holds every bin.
///
/// | field | default | purpose |
/// |---|---|---|
/// | `max_hz` | 10 × the mesh frequency, at most fs/2 | top of the frequency axis (at 48 kHz a 0–24 kHz axis would squeeze every order marker into its left tenth) |
/// | `log_freq` | false | logarithmic frequency axis (from the first bin) |
/// | `db` | false | amplitude in dB re 1 unit of the channel (20 log10 A) on a linear axis, instead of A on a log axis |
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SpectrumView {
    /// Top of the frequency axis, Hz; `None`: 10 × the mesh frequency, at most fs/2.
    pub max_hz: Option<f64>,
    /// Logarithmic frequency axis.
    pub log_freq: bool,
    /// Amplitude in dB re 1 channel unit.
    pub db: bool,
}

impl SpectrumView {
    /// The top of the frequency axis for mesh frequency `mesh_hz` at sample rate `fs`.
    pub fn top_hz(&self, mesh_hz: f64, fs: f64) -> f64 {
        let nyquist = fs / 2.0;
        match self.max_hz {
            Some(m) => m.min(nyquist),
            None if mesh_hz.is_finite() && mesh_hz > 0.0 => (10.0 * mesh_hz).min(nyquist),
            None => nyquist,
        }
    }
}

fn write_plots(
    out: &Path,
    a: &Analysis,
    spectra: &[(usize, String, String)],
    view: &SpectrumView,
) -> Result<()> {
    let f = &a.features;
    let z = f64::from(f.kinematics.z_pinion);
    let shaft_hz = f.operating_point.speed_rpm_mean / 60.0;
    let fs = f.sample_rate_hz;
    let top_hz = view.top_hz(z * shaft_hz, fs);
    let shown: Vec<usize> = spectra.iter().map(|(i, _, _)| *i).collect();
    // Spectrum with mesh harmonics and shaft orders marked (paper Fig. 18-19).
    let mut markers = Vec::new();
    for h in 1..=8 {
        let x = f64::from(h) * z * shaft_hz;
        if x < top_hz {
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
    for (i, spectrum_stem, order_stem) in spectra {
        let i = *i;
        let s = &a.spectra[i];
        LinePlot {
            title: format!(
                "{}: spectrum at {:.0} rpm (fm = {:.1} Hz)",
                s.channel,
                f.operating_point.speed_rpm_mean,
                z * shaft_hz
            ),
            x_label: if top_hz < fs / 2.0 {
                format!(
                    "frequency, Hz (0–{} of {} Hz; --spectrum-max-hz)",
                    crate::error::fmt_num(top_hz.round()),
                    crate::error::fmt_num(fs / 2.0)
                )
            } else {
                "frequency, Hz".into()
            },
            y_label: if view.db {
                format!("amplitude (one-sided, Hann), dB re 1 {}", s.unit)
            } else {
                format!("amplitude (one-sided, Hann), {}", s.unit)
            },
            series: vec![Series {
                name: String::new(),
                points: a
                    .spectrum_freq_hz
                    .iter()
                    .copied()
                    .zip(s.amplitude.iter().copied())
                    .skip(1)
                    .take_while(|(f, _)| *f <= top_hz)
                    .filter_map(|(f, v)| {
                        if view.db {
                            // Exact zeros (a silent bin) have no level; they are left out.
                            (v > 0.0).then(|| (f, 20.0 * v.log10()))
                        } else {
                            Some((f, v))
                        }
                    })
                    .collect(),
            }],
            markers: markers.clone(),
            log_y: !view.db,
            log_x: view.log_freq,
        }
        .write(&out.join(spectrum_stem))?;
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
        .write(&out.join(order_stem))?;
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
    let with_bands: Vec<&ChannelFeatures> = shown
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
    for id in TREND_FEATURES {
        let label = axis_label(id);
        LinePlot {
            title: format!("{label} over the run"),
            x_label: "meshing cycles".into(),
            y_label: label,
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
                                .and_then(|c| id.value(c))
                                .map(|v| (b.meshing_cycles, v))
                        })
                        .collect(),
                })
                .collect(),
            ..LinePlot::default()
        }
        .write(&out.join(format!("trend_{id}")))?;
    }
    Ok(())
}

/// The per-block indicators plotted over the run, `trend_<key>`.
const TREND_FEATURES: [FeatureId; 3] = [
    FeatureId::Rms,
    FeatureId::Kurtosis,
    FeatureId::Gear(GearMetric::Fm4),
];

/// A feature's label with its unit where it has one (`RMS, channel unit`, `FM4`).
fn axis_label(id: FeatureId) -> String {
    match id.unit() {
        Unit::Dimensionless => id.label(),
        unit => format!("{}, {}", id.label(), unit.as_str()),
    }
}

/// The feature columns of summary.csv, under their keys.
const SUMMARY_COLUMNS: [FeatureId; 7] = [
    FeatureId::Rms,
    FeatureId::Kurtosis,
    FeatureId::CrestFactor,
    FeatureId::Order(OrderName::Mesh1x),
    FeatureId::Order(OrderName::Mesh2x),
    FeatureId::Gear(GearMetric::Fm4),
    FeatureId::GearShaft(GearMetric::Fm4),
];

/// The columns of summary.csv before the features.
const SUMMARY_LEAD: [&str; 8] = [
    "file",
    "status",
    "layout",
    "duration_s",
    "speed_rpm_mean",
    "torque_nm_mean",
    "regime",
    "channel",
];

/// summary.csv of `analyze` on a folder: one row per acceleration channel of each recording, one
/// row with the reason for each recording that failed.
pub struct SummaryTable {
    table: CsvTable,
}

impl SummaryTable {
    /// Creates the file and writes the header.
    ///
    /// # Errors
    /// [`crate::Error::Io`] naming the file.
    pub fn create(path: &Path) -> Result<SummaryTable> {
        let keys = SUMMARY_COLUMNS.map(|id| id.key());
        let header: Vec<&str> = SUMMARY_LEAD
            .into_iter()
            .chain(keys.iter().map(|k| k.as_ref()))
            .chain(["error"])
            .collect();
        let table = CsvTable::create(path, &header)?;
        Ok(SummaryTable { table })
    }

    /// The rows of a recording analysed.
    ///
    /// # Errors
    /// [`crate::Error::Io`] naming the file.
    pub fn ok(&mut self, name: &str, layout: &LayoutSource, an: &Analysis) -> Result<()> {
        let op = &an.features.operating_point;
        let (tq, regime) = torque_and_regime(op);
        for c in an
            .features
            .channels
            .iter()
            .filter(|c| c.kind == ChannelKind::Acceleration)
        {
            let mut row = vec![
                name.to_string(),
                "ok".into(),
                layout_text(layout),
                format!("{:.3}", an.features.duration_s),
                format!("{:.3}", op.speed_rpm_mean),
                format!("{tq:.3}"),
                regime.clone(),
                c.channel.clone(),
            ];
            row.extend(SUMMARY_COLUMNS.map(|id| match id {
                // The level with 7 significant digits, as summary.csv always gave it.
                FeatureId::Rms => format!("{:.6e}", c.stats.rms),
                _ => feature_cell(id, c),
            }));
            row.push(String::new());
            self.table.row(&row)?;
        }
        Ok(())
    }

    /// The row of a recording that failed, with the reason.
    ///
    /// # Errors
    /// [`crate::Error::Io`] naming the file.
    pub fn failed(&mut self, name: &str, reason: &str) -> Result<()> {
        let mut row = vec![name.to_string(), "failed".into()];
        row.extend(std::iter::repeat_n(
            String::new(),
            SUMMARY_LEAD.len() - 2 + SUMMARY_COLUMNS.len(),
        ));
        row.push(reason.to_string());
        self.table.row(&row)
    }

    /// Flushes the file.
    ///
    /// # Errors
    /// [`crate::Error::Io`] naming the file.
    pub fn finish(self) -> Result<()> {
        self.table.finish()
    }
}

/// Mean input torque, N·m (NaN without a torque channel), and the regime's name — `mixed` when no
/// regime holds 80 % of the time, `—` without a torque channel.
pub fn torque_and_regime(op: &crate::features::OperatingPointFeatures) -> (f64, String) {
    op.torque.as_ref().map_or((f64::NAN, "—".to_string()), |t| {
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
    })
}
