//! Trends out of the history: per axle serial, vibration and noise level versus meshing cycles
//! (paper Fig. 17), indicator trends with their learned limits, alarms and class transitions
//! marked, the backlash estimate when diagnoses are stored, a CSV export and an HTML page.
//!
//! Read-only: it runs beside a monitor that is writing (WAL lets readers see the last commit).

use crate::error::MonitorError;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::dsp::order::OrderName;
use crate::error::{Error, Result};
use crate::features::{FeatureId, GearMetric, Unit};
use crate::monitor::store::Store;
use crate::monitor::store::sql::{DbResult, Sql, vals};
use crate::report::html::{HtmlPage, Tone};
use crate::report::plot::{LinePlot, Marker, Series};
use crate::report::write::CsvTable;

/// One recording of an axle's history.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingRow {
    /// Row id.
    pub id: i64,
    /// File path as stored.
    pub path: String,
    /// Recording start, RFC 3339.
    pub recorded_at: String,
    /// `ok` or `failed`.
    pub status: String,
    /// Failure reason.
    pub error: Option<String>,
    /// Length, s.
    pub duration_s: Option<f64>,
    /// Mean pinion speed, rpm.
    pub speed_rpm_mean: Option<f64>,
    /// Mean input torque, N·m.
    pub torque_nm_mean: Option<f64>,
    /// Torque regime (`drive`, `coast`, `float`, `mixed`).
    pub regime: Option<String>,
    /// Meshing cycles of this recording.
    pub meshing_cycles: Option<f64>,
    /// Meshing cycles of the axle up to the end of this recording.
    pub meshing_cycles_total: Option<f64>,
    /// The operating point it was judged at or learned for (`operating_points.id`); `None`
    /// for a speed sweep, a failed recording or one stored before operating points were.
    pub operating_point_id: Option<i64>,
}

/// One stored diagnosis.
#[derive(Debug, Clone, PartialEq)]
pub struct DiagnosisPoint {
    /// Recording id.
    pub recording_id: i64,
    /// Wear class, when resolvable.
    pub class: Option<String>,
    /// Backlash estimate and interval, mm.
    pub backlash_mm: [Option<f64>; 3],
    /// Confidence.
    pub confidence: Option<f64>,
    /// Resolvable.
    pub resolvable: bool,
    /// Summary line.
    pub summary: String,
}

/// One stored alarm.
#[derive(Debug, Clone, PartialEq)]
pub struct AlarmRow {
    /// Recording that raised it.
    pub recording_id: i64,
    /// Rule (`limit`, `class_worsened`, `new_order_line`).
    pub kind: String,
    /// Channel.
    pub channel: Option<String>,
    /// Indicator.
    pub indicator: Option<String>,
    /// Value.
    pub value: Option<f64>,
    /// Limit.
    pub limit: Option<f64>,
    /// Text.
    pub detail: String,
    /// (channel, indicator) of each of its crossings or new lines.
    pub items: Vec<(String, String)>,
}

/// One learned limit.
#[derive(Debug, Clone, PartialEq)]
pub struct LimitRow {
    /// `axle` or `line`.
    pub scope: String,
    /// The operating point it belongs to (`operating_points.id`).
    pub operating_point_id: i64,
    /// That point, for people (`2304 rpm, mixed cycle (…), mean 30.6 N·m`).
    pub operating_point: String,
    /// `log` when learned on the indicator's logarithm, else `linear`.
    pub scale: String,
    /// Channel.
    pub channel: String,
    /// Indicator.
    pub indicator: String,
    /// Baseline median.
    pub median: f64,
    /// Scaled MAD.
    pub mad: f64,
    /// Multiplier.
    pub k: f64,
    /// Limit.
    pub limit: f64,
    /// Baseline size.
    pub n: i64,
}

/// Everything the history holds for one axle.
#[derive(Debug, Clone, PartialEq)]
pub struct AxleHistory {
    /// Serial.
    pub serial: String,
    /// Recordings in time order.
    pub recordings: Vec<RecordingRow>,
    /// (recording id, channel, channel kind, unit, indicator) → value.
    pub features: BTreeMap<(i64, String, String), f64>,
    /// Channel name → (kind, unit), in first-seen order.
    pub channels: Vec<(String, String, String)>,
    /// Diagnoses.
    pub diagnoses: Vec<DiagnosisPoint>,
    /// Alarms in time order.
    pub alarms: Vec<AlarmRow>,
    /// Limits that apply (the axle's own, or the line's), at every operating point.
    pub limits: Vec<LimitRow>,
    /// Recordings in the axle's baseline so far.
    pub baseline_count: i64,
}

/// The serials in the history, with their row ids, by serial.
///
/// # Errors
/// [`MonitorError::Database`].
pub fn serials(store: &Store) -> Result<Vec<(i64, String)>> {
    store.transaction(false, "listing axles", &mut |tx| {
        tx.query("SELECT id, serial FROM axles ORDER BY serial", &[])?
            .iter()
            .map(|r| Ok((r.get(0)?, r.get(1)?)))
            .collect()
    })
}

/// Reads one axle's history.
///
/// # Errors
/// [`MonitorError::Database`].
pub fn axle_history(store: &Store, axle_id: i64, serial: &str) -> Result<AxleHistory> {
    // One read transaction: every query sees the same commit, even while a monitor writes.
    store.transaction(
        false,
        &format!("reading the history of axle {serial}"),
        &mut |tx| read_axle(tx, axle_id, serial),
    )
}

fn read_axle(tx: &mut dyn Sql, axle_id: i64, serial: &str) -> DbResult<AxleHistory> {
    let recordings: Vec<RecordingRow> = tx
        .query(
            "SELECT id, path, recorded_at, status, error, duration_s, speed_rpm_mean,
                torque_nm_mean, regime, meshing_cycles, meshing_cycles_total, operating_point_id
             FROM recordings WHERE axle_id = ?1 ORDER BY recorded_at_unix_s, path",
            vals![axle_id],
        )?
        .iter()
        .map(|r| {
            Ok(RecordingRow {
                id: r.get(0)?,
                path: r.get(1)?,
                recorded_at: r.get(2)?,
                status: r.get(3)?,
                error: r.get(4)?,
                duration_s: r.get(5)?,
                speed_rpm_mean: r.get(6)?,
                torque_nm_mean: r.get(7)?,
                regime: r.get(8)?,
                meshing_cycles: r.get(9)?,
                meshing_cycles_total: r.get(10)?,
                operating_point_id: r.get(11)?,
            })
        })
        .collect::<DbResult<_>>()?;
    let rows = tx.query(
        "SELECT c.recording_id, c.name, c.kind, c.unit, f.name, f.value
         FROM channels c JOIN recordings r ON r.id = c.recording_id
         JOIN features f ON f.channel_id = c.id
         WHERE r.axle_id = ?1 ORDER BY c.id, f.name",
        vals![axle_id],
    )?;
    let mut features = BTreeMap::new();
    let mut channels: Vec<(String, String, String)> = Vec::new();
    for r in rows {
        let (rid, ch, kind, unit, name, v): (i64, String, String, String, String, f64) = (
            r.get(0)?,
            r.get(1)?,
            r.get(2)?,
            r.get(3)?,
            r.get(4)?,
            r.get(5)?,
        );
        if !channels.iter().any(|c| c.0 == ch) {
            channels.push((ch.clone(), kind, unit));
        }
        features.insert((rid, ch, name), v);
    }
    let diagnoses = tx
        .query(
            "SELECT d.recording_id, d.class, d.backlash_mm, d.backlash_low_mm, d.backlash_high_mm,
                d.confidence, d.resolvable, d.summary
             FROM diagnoses d JOIN recordings r ON r.id = d.recording_id
             WHERE r.axle_id = ?1 ORDER BY r.recorded_at_unix_s, r.path",
            vals![axle_id],
        )?
        .iter()
        .map(|r| {
            Ok(DiagnosisPoint {
                recording_id: r.get(0)?,
                class: r.get(1)?,
                backlash_mm: [r.get(2)?, r.get(3)?, r.get(4)?],
                confidence: r.get(5)?,
                resolvable: r.get(6)?,
                summary: r.get(7)?,
            })
        })
        .collect::<DbResult<_>>()?;
    let mut alarms: Vec<(i64, AlarmRow)> = tx
        .query(
            "SELECT a.recording_id, a.kind, a.channel, a.indicator, a.value, a.limit_value, a.detail,
                a.id
             FROM alarms a JOIN recordings r ON r.id = a.recording_id
             WHERE a.axle_id = ?1 ORDER BY r.recorded_at_unix_s, r.path, a.id",
            vals![axle_id],
        )?
        .iter()
        .map(|r| {
            Ok((
                r.get(7)?,
                AlarmRow {
                    recording_id: r.get(0)?,
                    kind: r.get(1)?,
                    channel: r.get(2)?,
                    indicator: r.get(3)?,
                    value: r.get(4)?,
                    limit: r.get(5)?,
                    detail: r.get(6)?,
                    items: Vec::new(),
                },
            ))
        })
        .collect::<DbResult<_>>()?;
    // `rowid`: SQLite's implicit one, PostgreSQL's explicit identity (schema::postgres_dialect).
    let items: Vec<(i64, String, String)> = tx
        .query(
            "SELECT i.alarm_id, i.channel, i.indicator
             FROM alarm_items i JOIN alarms a ON a.id = i.alarm_id
             WHERE a.axle_id = ?1 ORDER BY i.alarm_id, i.rowid",
            vals![axle_id],
        )?
        .iter()
        .map(|r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)))
        .collect::<DbResult<_>>()?;
    let mut by_id: std::collections::HashMap<i64, usize> = Default::default();
    for (i, (id, _)) in alarms.iter().enumerate() {
        by_id.insert(*id, i);
    }
    for (id, ch, ind) in items {
        if let Some(&i) = by_id.get(&id) {
            alarms[i].1.items.push((ch, ind));
        }
    }
    let alarms: Vec<AlarmRow> = alarms.into_iter().map(|(_, a)| a).collect();
    let limits = tx
        .query(
            "SELECT l.scope, l.channel, l.indicator, l.median, l.mad, l.k, l.limit_value, l.n,
                l.operating_point_id, l.scale, o.speed_rpm, o.regime, o.torque_nm,
                o.drive_fraction, o.coast_fraction, o.float_fraction
             FROM limits l JOIN operating_points o ON o.id = l.operating_point_id
             WHERE (l.scope = 'axle' AND l.scope_key = ?1) OR (l.scope = 'line' AND l.scope_key = 0)
             ORDER BY l.operating_point_id, l.scope, l.channel, l.indicator",
            vals![axle_id],
        )?
        .iter()
        .map(|r| {
            let fr: [Option<f64>; 3] = [r.get(13)?, r.get(14)?, r.get(15)?];
            let point = crate::monitor::alarms::OperatingPoint {
                speed_rpm: r.get(10)?,
                regime: r.get(11)?,
                torque_nm: r.get(12)?,
                fractions: match fr {
                    [Some(d), Some(c), Some(f)] => Some([d, c, f]),
                    _ => None,
                },
            };
            Ok(LimitRow {
                scope: r.get(0)?,
                operating_point_id: r.get(8)?,
                operating_point: point.label(),
                scale: r.get(9)?,
                channel: r.get(1)?,
                indicator: r.get(2)?,
                median: r.get(3)?,
                mad: r.get(4)?,
                k: r.get(5)?,
                limit: r.get(6)?,
                n: r.get(7)?,
            })
        })
        .collect::<DbResult<_>>()?;
    let baseline_count: i64 = tx
        .query_one(
            "SELECT COUNT(*) FROM baselines WHERE scope = 'axle' AND scope_key = ?1",
            vals![axle_id],
        )?
        .get(0)?;
    Ok(AxleHistory {
        serial: serial.to_string(),
        recordings,
        features,
        channels,
        diagnoses,
        alarms,
        limits,
        baseline_count,
    })
}

impl AxleHistory {
    /// Ok recordings.
    pub fn ok(&self) -> impl Iterator<Item = &RecordingRow> {
        self.recordings.iter().filter(|r| r.status == "ok")
    }

    /// (meshing cycles so far, value) of `indicator` on `channel`, over the ok recordings.
    pub fn trend(&self, channel: &str, indicator: &str) -> Vec<(f64, f64)> {
        self.ok()
            .filter_map(|r| {
                let x = r.meshing_cycles_total?;
                let v = self
                    .features
                    .get(&(r.id, channel.to_string(), indicator.to_string()))?;
                Some((x, *v))
            })
            .collect()
    }

    fn x_of(&self, recording_id: i64) -> Option<f64> {
        self.recordings
            .iter()
            .find(|r| r.id == recording_id)
            .and_then(|r| r.meshing_cycles_total)
    }

    /// Class transitions: (meshing cycles, from, to), first class included (from = None).
    pub fn class_transitions(&self) -> Vec<(f64, Option<String>, String)> {
        let mut out = Vec::new();
        let mut last: Option<String> = None;
        for d in &self.diagnoses {
            let (Some(c), Some(x)) = (&d.class, self.x_of(d.recording_id)) else {
                continue;
            };
            if last.as_deref() != Some(c.as_str()) {
                out.push((x, last.clone(), c.clone()));
                last = Some(c.clone());
            }
        }
        out
    }

    fn channels_of(&self, kind: &str) -> Vec<(String, String)> {
        self.channels
            .iter()
            .filter(|c| c.1 == kind)
            .map(|c| (c.0.clone(), c.2.clone()))
            .collect()
    }

    fn limit(&self, channel: &str, indicator: &str) -> Option<&LimitRow> {
        self.limits
            .iter()
            .find(|l| l.channel == channel && l.indicator == indicator)
    }

    /// The limit of `indicator` on `channel` in force at each ok recording with one (that of
    /// its operating point), as (meshing cycles so far, limit).
    pub fn limit_trend(&self, channel: &str, indicator: &str) -> Vec<(f64, f64)> {
        self.ok()
            .filter_map(|r| {
                let x = r.meshing_cycles_total?;
                let op = r.operating_point_id?;
                let l = self.limits.iter().find(|l| {
                    l.operating_point_id == op && l.channel == channel && l.indicator == indicator
                })?;
                Some((x, l.limit))
            })
            .collect()
    }

    /// Operating points with learned limits.
    pub fn operating_points_with_limits(&self) -> usize {
        let mut ids: Vec<i64> = self.limits.iter().map(|l| l.operating_point_id).collect();
        ids.sort_unstable();
        ids.dedup();
        ids.len()
    }
}

/// What [`write_trend`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct TrendReport {
    /// Per axle: serial, ok recordings, failed recordings, alarms, figures written.
    pub axles: Vec<(String, usize, usize, usize, usize)>,
    /// Files written (CSV, HTML, figures' SVG and PNG).
    pub files: Vec<PathBuf>,
    /// The HTML page.
    pub html: PathBuf,
    /// Whether any diagnosis was stored (else the backlash trend is absent).
    pub has_diagnoses: bool,
    /// Serials whose figure folder is not the serial itself (made safe, or made unique:
    /// `AX.9` and `AX_9` get `AX_9/` and `AX_9_2/`).
    pub renamed: Vec<crate::files::RenamedFile>,
}

/// Indicators of accelerometers exported (columns `<channel>_<key>`) and plotted
/// (`trend_<key>`, titled by the label).
const ACC_INDICATORS: [FeatureId; 8] = [
    FeatureId::Rms,
    FeatureId::Kurtosis,
    FeatureId::CrestFactor,
    FeatureId::Order(OrderName::Mesh1x),
    FeatureId::Order(OrderName::Mesh2x),
    FeatureId::EnvelopePinion1x,
    FeatureId::Gear(GearMetric::Fm4),
    FeatureId::Gear(GearMetric::Na4),
];

/// A count of meshing cycles as a whole number (`16589`, not `1.6589e4`).
pub fn cycles_text(x: f64) -> String {
    format!("{:.0}", x.round())
}

fn num(v: Option<f64>) -> String {
    v.map_or(String::new(), |x| format!("{x:.6e}"))
}

/// Writes the trend of one axle (`serial`) or of every axle into `out`: `trend.csv` (one row per
/// recording), `alarms.csv`, `limits.csv`, per axle `<serial>/…{svg,png}` and `trend.html`.
///
/// # Errors
/// [`MonitorError::HistoryQuery`] for an unknown serial or an empty history; [`MonitorError::Database`],
/// [`Error::Io`], [`Error::Plot`].
pub fn write_trend(store: &Store, serial: Option<&str>, out: &Path) -> Result<TrendReport> {
    let all = serials(store)?;
    let chosen: Vec<(i64, String)> = match serial {
        Some(s) => {
            let v: Vec<_> = all.iter().filter(|a| a.1 == s).cloned().collect();
            if v.is_empty() {
                return Err(Error::Monitor(MonitorError::HistoryQuery {
                    path: store.path().to_path_buf(),
                    what: "axle serial".into(),
                    expected: if all.is_empty() {
                        "a serial in the history (it holds none yet)".into()
                    } else {
                        format!(
                            "one of {}",
                            all.iter()
                                .map(|a| a.1.as_str())
                                .collect::<Vec<_>>()
                                .join(", ")
                        )
                    },
                    got: s.to_string(),
                }));
            }
            v
        }
        None if all.is_empty() => {
            return Err(Error::Monitor(MonitorError::HistoryQuery {
                path: store.path().to_path_buf(),
                what: "recordings".into(),
                expected: "at least one stored recording".into(),
                got: "an empty history".into(),
            }));
        }
        None => all,
    };
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let histories: Vec<AxleHistory> = chosen
        .iter()
        .map(|(id, s)| axle_history(store, *id, s))
        .collect::<Result<_>>()?;
    let mut files = Vec::new();
    files.push(write_csv(&histories, &out.join("trend.csv"))?);
    files.push(write_alarms_csv(&histories, &out.join("alarms.csv"))?);
    files.push(write_limits_csv(&histories, &out.join("limits.csv"))?);
    let has_diagnoses = histories.iter().any(|h| !h.diagnoses.is_empty());
    let mut page = HtmlPage::new("axlediag — axle trends");
    page.note(&format!(
        "History {}: {} axle(s). x axis: meshing cycles of the axle so far (pinion revolutions × Z1, summed over its recordings, paper Fig. 17). \
         Limits: learned per operating point from its first good recordings (docs/monitor.md, alarm rules); alarms are raised when a recording crosses a limit.",
        store.path().display(),
        histories.len()
    ));
    let mut axles = Vec::new();
    let mut folders = crate::files::OutputNames::new();
    for h in &histories {
        let dir = out.join(folders.claim("", &h.serial));
        let figs = axle_figures(h, &dir)?;
        let n_ok = h.ok().count();
        let n_failed = h.recordings.len() - n_ok;
        section(&mut page, h, &figs)?;
        axles.push((h.serial.clone(), n_ok, n_failed, h.alarms.len(), figs.len()));
        for (stem, _) in &figs {
            files.push(crate::report::plot::with_ext(stem, "svg"));
            files.push(crate::report::plot::with_ext(stem, "png"));
        }
    }
    let html = out.join("trend.html");
    page.write(&html)?;
    files.push(html.clone());
    Ok(TrendReport {
        axles,
        files,
        html,
        has_diagnoses,
        renamed: folders.renamed().to_vec(),
    })
}

/// Figures of one axle: (stem, caption).
fn axle_figures(h: &AxleHistory, dir: &Path) -> Result<Vec<(PathBuf, String)>> {
    let mut figs = Vec::new();
    let transitions: Vec<Marker> = h
        .class_transitions()
        .into_iter()
        .map(|(x, from, to)| Marker {
            x,
            label: match from {
                Some(f) => format!("{f}→{to}"),
                None => to,
            },
        })
        .collect();
    let x_range = {
        let xs: Vec<f64> = h.ok().filter_map(|r| r.meshing_cycles_total).collect();
        let lo = xs.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        (lo.is_finite() && hi.is_finite()).then_some((lo, hi))
    };
    if x_range.is_none() {
        return Ok(figs);
    }
    // Channels and their limit lines share the 7-colour palette: a figure shows at most 3
    // channels with their limits; more channels are split over numbered figures.
    let mut plot = |stem: &str,
                    title: String,
                    y_label: String,
                    channels: &[(String, String)],
                    indicator: &str,
                    caption: &str|
     -> Result<()> {
        let with_data: Vec<&(String, String)> = channels
            .iter()
            .filter(|(ch, _)| !h.trend(ch, indicator).is_empty())
            .collect();
        if with_data.is_empty() {
            return Ok(());
        }
        let parts = with_data.len().div_ceil(3);
        let per = with_data.len().div_ceil(parts);
        for (part, group) in with_data.chunks(per).enumerate() {
            let mut series = Vec::new();
            let mut markers = transitions.clone();
            for (ch, _) in group {
                series.push(Series {
                    name: ch.clone(),
                    points: h.trend(ch, indicator),
                });
            }
            for (ch, _) in group {
                // The limit of each recording's operating point; a history whose recordings
                // name none (stored before operating points) draws its one limit flat.
                let points = h.limit_trend(ch, indicator);
                let points = match (h.limit(ch, indicator), x_range) {
                    (Some(l), Some((lo, hi))) if points.is_empty() => {
                        vec![(lo, l.limit), (hi, l.limit)]
                    }
                    _ => points,
                };
                if !points.is_empty() {
                    series.push(Series {
                        name: format!("limit {ch}"),
                        points,
                    });
                }
            }
            // One marker per alarmed recording, its alarmed channels in one label.
            let mut alarmed: Vec<(f64, Vec<&str>)> = Vec::new();
            for a in h.alarms.iter().filter(|a| a.kind == "limit") {
                let Some(x) = h.x_of(a.recording_id) else {
                    continue;
                };
                for (ch, ind) in &a.items {
                    if ind != indicator || !group.iter().any(|(g, _)| g == ch) {
                        continue;
                    }
                    match alarmed.iter_mut().find(|(ax, _)| *ax == x) {
                        Some((_, chs)) if !chs.contains(&ch.as_str()) => chs.push(ch),
                        Some(_) => {}
                        None => alarmed.push((x, vec![ch])),
                    }
                }
            }
            markers.extend(alarmed.into_iter().map(|(x, chs)| Marker {
                x,
                label: format!("alarm {}", chs.join(", ")),
            }));
            let (stem, title) = if parts > 1 {
                (
                    dir.join(format!("{stem}_{}", part + 1)),
                    format!("{title} ({}/{parts})", part + 1),
                )
            } else {
                (dir.join(stem), title.clone())
            };
            LinePlot {
                title,
                x_label: "meshing cycles".into(),
                y_label: y_label.clone(),
                series,
                markers,
                log_y: false,
                log_x: false,
            }
            .write(&stem)?;
            figs.push((stem, caption.to_string()));
        }
        Ok(())
    };
    let acc = h.channels_of("acceleration");
    let mic = h.channels_of("sound");
    let acc_unit = acc.first().map_or("m/s^2".to_string(), |c| c.1.clone());
    plot(
        "vibration_level",
        format!("{}: vibration level versus meshing cycles", h.serial),
        format!("acceleration RMS, {acc_unit}"),
        &acc,
        &FeatureId::Rms.key(),
        "Vibration level (RMS of each accelerometer) versus meshing cycles, as paper Fig. 17; horizontal lines are the learned limits, vertical lines alarms and class transitions.",
    )?;
    plot(
        "noise_level",
        format!("{}: noise level versus meshing cycles", h.serial),
        "sound pressure level, dB re 20 µPa".into(),
        &mic,
        &FeatureId::SplDb.key(),
        "Noise level (SPL of each microphone) versus meshing cycles, as paper Fig. 17.",
    )?;
    for id in ACC_INDICATORS.iter().skip(1) {
        if matches!(
            id,
            FeatureId::CrestFactor | FeatureId::Gear(GearMetric::Na4)
        ) {
            continue;
        }
        let (ind, label) = (id.key(), id.label());
        plot(
            &format!("trend_{ind}"),
            format!("{}: {label} versus meshing cycles", h.serial),
            if id.unit() == Unit::Channel {
                format!("{label}, {acc_unit}")
            } else {
                label.clone()
            },
            &acc,
            &ind,
            &format!("{label} of each accelerometer with its limit."),
        )?;
    }
    // Backlash: the estimate where a diagnosis gave one, and the interval (or, unresolved, the
    // range of the classes still possible) wherever a diagnosis stated one.
    let est: Vec<(f64, [Option<f64>; 3])> = h
        .diagnoses
        .iter()
        .filter_map(|d| Some((h.x_of(d.recording_id)?, d.backlash_mm)))
        .filter(|(_, b)| b.iter().any(Option::is_some))
        .collect();
    if !est.is_empty() {
        let pick = |i: usize| -> Vec<(f64, f64)> {
            est.iter().filter_map(|(x, b)| Some((*x, b[i]?))).collect()
        };
        let mut series = vec![Series {
            name: "backlash estimate".into(),
            points: pick(0),
        }];
        for (i, n) in [
            (1, "lower bound (interval or possible classes)"),
            (2, "upper bound (interval or possible classes)"),
        ] {
            let p = pick(i);
            if !p.is_empty() {
                series.push(Series {
                    name: n.into(),
                    points: p,
                });
            }
        }
        let stem = dir.join("trend_backlash");
        LinePlot {
            title: format!("{}: backlash estimate versus meshing cycles", h.serial),
            x_label: "meshing cycles".into(),
            y_label: "total backlash, mm (log)".into(),
            series,
            markers: transitions.clone(),
            // The wear grid and the class limits (0.05, 0.3 mm) are log-spaced over 0.01–1 mm.
            log_y: true,
            log_x: false,
        }
        .write(&stem)?;
        figs.push((
            stem,
            "Backlash estimate of the diagnosis where it resolved the class, with its interval; where it could not, the bounds are the backlash range of the classes still possible. Vertical lines mark class transitions."
                .into(),
        ));
    }
    Ok(figs)
}

fn section(page: &mut HtmlPage, h: &AxleHistory, figs: &[(PathBuf, String)]) -> Result<()> {
    let n_ok = h.ok().count();
    let n_failed = h.recordings.len() - n_ok;
    let last_total = h.ok().filter_map(|r| r.meshing_cycles_total).last();
    page.heading(&format!("Axle {}", h.serial));
    let mut lines = vec![format!(
        "{} recording(s): {n_ok} analysed, {n_failed} failed; {} meshing cycles so far",
        h.recordings.len(),
        last_total.map_or("no".into(), cycles_text)
    )];
    let limit_scope = h.limits.first().map(|l| l.scope.clone());
    lines.push(match &limit_scope {
        Some(s) => format!(
            "{} limits learned at {} operating point(s) ({s} baselines of {} recordings)",
            h.limits.len(),
            h.operating_points_with_limits(),
            h.limits.first().map_or(0, |l| l.n)
        ),
        None => format!(
            "no limits yet: the baseline holds {} good recording(s)",
            h.baseline_count
        ),
    });
    let transitions = h.class_transitions();
    if h.diagnoses.is_empty() {
        lines.push(
            "no diagnosis stored (the monitor ran analysis only): no wear class or backlash trend"
                .into(),
        );
    } else if let Some((_, _, last)) = transitions.last() {
        lines.push(format!("latest wear class: {last}"));
    }
    let (tone, headline) = if !h.alarms.is_empty() {
        (Tone::Bad, format!("{} alarm(s)", h.alarms.len()))
    } else if limit_scope.is_none() {
        (
            Tone::Neutral,
            "baseline not complete: no alarms possible yet".into(),
        )
    } else {
        (Tone::Good, "no alarms".into())
    };
    page.verdict(tone, &headline, &lines);
    // The figures first: the alarms and class changes they mark follow as tables.
    for (stem, caption) in figs {
        page.figure(&crate::report::plot::with_ext(stem, "svg"), caption)?;
    }
    if !h.alarms.is_empty() {
        let rows: Vec<Vec<String>> = h
            .alarms
            .iter()
            .map(|a| {
                let r = h.recordings.iter().find(|r| r.id == a.recording_id);
                vec![
                    r.map_or(String::new(), |r| r.recorded_at.clone()),
                    r.map_or(String::new(), |r| file_name(&r.path)),
                    h.x_of(a.recording_id).map_or(String::new(), cycles_text),
                    a.kind.clone(),
                    a.detail.clone(),
                ]
            })
            .collect();
        page.table(
            &["recorded at", "file", "meshing cycles", "rule", "detail"],
            &rows,
        );
    }
    if !transitions.is_empty() {
        let rows: Vec<Vec<String>> = transitions
            .iter()
            .map(|(x, f, t)| {
                vec![
                    cycles_text(*x),
                    f.clone().unwrap_or_else(|| "—".into()),
                    t.clone(),
                ]
            })
            .collect();
        page.table(&["meshing cycles", "from", "to"], &rows);
    }
    if h.diagnoses.is_empty() {
        page.note("Backlash trend: not shown — no diagnosis is stored for this axle, and no number is made up in its place.");
    }
    let failed: Vec<Vec<String>> = h
        .recordings
        .iter()
        .filter(|r| r.status != "ok")
        .map(|r| {
            vec![
                file_name(&r.path),
                r.recorded_at.clone(),
                r.error.clone().unwrap_or_default(),
            ]
        })
        .collect();
    if !failed.is_empty() {
        page.table(&["failed file", "recorded at", "reason"], &failed);
    }
    Ok(())
}

fn file_name(p: &str) -> String {
    Path::new(p)
        .file_name()
        .map_or(p.to_string(), |n| n.to_string_lossy().into_owned())
}

fn write_csv(histories: &[AxleHistory], path: &Path) -> Result<PathBuf> {
    // Feature columns: every accelerometer's ACC_INDICATORS and every microphone's SPL.
    let mut cols: Vec<(String, String)> = Vec::new();
    for h in histories {
        for (ch, kind, _) in &h.channels {
            let inds: Vec<FeatureId> = match kind.as_str() {
                "acceleration" => ACC_INDICATORS.to_vec(),
                "sound" => vec![FeatureId::SplDb, FeatureId::Rms],
                _ => continue,
            };
            for i in inds {
                let c = (ch.clone(), i.to_string());
                if !cols.contains(&c) {
                    cols.push(c);
                }
            }
        }
    }
    let mut header: Vec<String> = [
        "serial",
        "recording_id",
        "recorded_at",
        "file",
        "status",
        "error",
        "duration_s",
        "speed_rpm_mean",
        "torque_nm_mean",
        "regime",
        "operating_point_id",
        "meshing_cycles",
        "meshing_cycles_total",
    ]
    .iter()
    .map(|s| (*s).to_string())
    .collect();
    header.extend(cols.iter().map(|(c, i)| format!("{c}_{i}")));
    header.extend(
        [
            "class",
            "backlash_mm",
            "backlash_low_mm",
            "backlash_high_mm",
            "confidence",
            "resolvable",
            "diagnosis_summary",
            "alarms",
        ]
        .iter()
        .map(|s| (*s).to_string()),
    );
    let refs: Vec<&str> = header.iter().map(String::as_str).collect();
    let mut t = CsvTable::create(path, &refs)?;
    for h in histories {
        for r in &h.recordings {
            let mut row = vec![
                h.serial.clone(),
                r.id.to_string(),
                r.recorded_at.clone(),
                r.path.clone(),
                r.status.clone(),
                r.error.clone().unwrap_or_default(),
                num(r.duration_s),
                num(r.speed_rpm_mean),
                num(r.torque_nm_mean),
                r.regime.clone().unwrap_or_default(),
                r.operating_point_id
                    .map_or(String::new(), |i| i.to_string()),
                num(r.meshing_cycles),
                num(r.meshing_cycles_total),
            ];
            for (c, i) in &cols {
                row.push(num(h.features.get(&(r.id, c.clone(), i.clone())).copied()));
            }
            let d = h.diagnoses.iter().find(|d| d.recording_id == r.id);
            row.push(d.and_then(|d| d.class.clone()).unwrap_or_default());
            for i in 0..3 {
                row.push(num(d.and_then(|d| d.backlash_mm[i])));
            }
            row.push(num(d.and_then(|d| d.confidence)));
            row.push(d.map_or(String::new(), |d| d.resolvable.to_string()));
            row.push(d.map_or(String::new(), |d| d.summary.clone()));
            let kinds: Vec<&str> = h
                .alarms
                .iter()
                .filter(|a| a.recording_id == r.id)
                .map(|a| a.kind.as_str())
                .collect();
            row.push(kinds.join(" "));
            t.row(&row)?;
        }
    }
    t.finish()?;
    Ok(path.to_path_buf())
}

fn write_alarms_csv(histories: &[AxleHistory], path: &Path) -> Result<PathBuf> {
    let mut t = CsvTable::create(
        path,
        &[
            "serial",
            "recording_id",
            "recorded_at",
            "file",
            "meshing_cycles_total",
            "kind",
            "channel",
            "indicator",
            "value",
            "limit",
            "detail",
        ],
    )?;
    for h in histories {
        for a in &h.alarms {
            let r = h.recordings.iter().find(|r| r.id == a.recording_id);
            t.row(&[
                h.serial.clone(),
                a.recording_id.to_string(),
                r.map_or(String::new(), |r| r.recorded_at.clone()),
                r.map_or(String::new(), |r| r.path.clone()),
                num(r.and_then(|r| r.meshing_cycles_total)),
                a.kind.clone(),
                a.channel.clone().unwrap_or_default(),
                a.indicator.clone().unwrap_or_default(),
                num(a.value),
                num(a.limit),
                a.detail.clone(),
            ])?;
        }
    }
    t.finish()?;
    Ok(path.to_path_buf())
}

fn write_limits_csv(histories: &[AxleHistory], path: &Path) -> Result<PathBuf> {
    let mut t = CsvTable::create(
        path,
        &[
            "serial",
            "scope",
            "operating_point_id",
            "operating_point",
            "scale",
            "channel",
            "indicator",
            "median",
            "mad_scaled",
            "k",
            "limit",
            "n",
        ],
    )?;
    for h in histories {
        for l in &h.limits {
            t.row(&[
                h.serial.clone(),
                l.scope.clone(),
                l.operating_point_id.to_string(),
                l.operating_point.clone(),
                l.scale.clone(),
                l.channel.clone(),
                l.indicator.clone(),
                num(Some(l.median)),
                num(Some(l.mad)),
                format!("{}", l.k),
                num(Some(l.limit)),
                l.n.to_string(),
            ])?;
        }
    }
    t.finish()?;
    Ok(path.to_path_buf())
}
