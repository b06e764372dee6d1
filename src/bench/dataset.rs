//! A labelled set of synthesized recordings from one spec file (`data/dataset.toml`), written in
//! parallel (rayon) with a `manifest.csv` of the ground truth.
//!
//! # Spec format
//!
//! ```toml
//! # Paths are relative to the spec file.
//! model = "../models/hypoid-9x43.toml"
//! housing = "../models/housing-9x43.toml"
//! wear = "../models/wear.toml"
//! duration_s = 8.0                 # default for every recording, s
//! axle_serial = "AX-0001"          # optional: written into every sidecar
//! start_time = "2026-01-05T06:00:00Z"  # optional: recordings follow one another, `gap_s` apart
//! gap_s = 60.0                     # optional, s (default 60)
//!
//! [[recording]]
//! file = "moderate_2304rpm_153nm_dcf.wav"   # .wav (pcm16 unless format = "float32") or .csv
//! wear = "moderate"                # light | moderate | severe, and/or backlash_mm
//! speed_rpm = 2304.0
//! torque_nm = 153.0
//! cycle = "drive-coast-float"      # constant | drive-coast-float | drive-float | drive-coast | run-up | calibration
//! seed = 7
//! # optional: backlash_mm, duration_s, format = "pcm16" | "float32" | "csv",
//! #           sidecar = "write" | "omit", drift_percent, drift_period_s, noise_scale,
//! #           axle_serial, start_time (RFC 3339; overrides the spec's sequence)
//! ```
//!
//! The manifest has one row per recording: `file, wear_class, backlash_mm, speed_rpm, torque_nm,
//! cycle, seed, duration_s, format, sidecar`.

use crate::error::BenchError;
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::bench::{
    Housing, Sidecar, SpeedDrift, SynthConfig, SynthFormat, WrittenFiles, real_time_factor,
    synthesize,
};
use crate::error::{Error, Result};
use crate::ingest::ChannelMap;
use crate::model::params::GearModel;
use crate::model::schedule::CycleKind;
use crate::model::wear::{WearClass, WearModel};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SpecFile {
    model: PathBuf,
    housing: PathBuf,
    wear: PathBuf,
    duration_s: f64,
    /// Axle serial written into every sidecar (an entry's own wins).
    #[serde(default)]
    axle_serial: Option<String>,
    /// Start of the first recording (RFC 3339); each next one starts `gap_s` after the previous
    /// one ends, as a bench writes them, and every sidecar carries its `start_time`.
    #[serde(default)]
    start_time: Option<String>,
    /// Pause between recordings, s.
    #[serde(default = "default_gap_s")]
    gap_s: f64,
    recording: Vec<EntryFile>,
}

fn default_gap_s() -> f64 {
    60.0
}

/// One recording of a data-set spec.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetEntry {
    /// File name inside the output folder.
    pub file: String,
    /// Wear class (its representative level).
    #[serde(default)]
    pub wear: Option<WearClass>,
    /// Total backlash, mm (overrides the class's).
    #[serde(default)]
    pub backlash_mm: Option<f64>,
    /// Pinion speed, rpm.
    pub speed_rpm: f64,
    /// Drive input torque, N·m.
    pub torque_nm: f64,
    /// Test cycle.
    pub cycle: CycleKind,
    /// Seed.
    pub seed: u64,
    /// Length, s (default: the spec's `duration_s`).
    #[serde(default)]
    pub duration_s: Option<f64>,
    /// Format (default: csv for `.csv`, pcm16 for `.wav`).
    #[serde(default)]
    pub format: Option<SynthFormat>,
    /// Sidecar (default write).
    #[serde(default)]
    pub sidecar: Option<Sidecar>,
    /// Speed drift amplitude, % (default 0).
    #[serde(default)]
    pub drift_percent: Option<f64>,
    /// Speed drift period, s (default 4).
    #[serde(default)]
    pub drift_period_s: Option<f64>,
    /// Noise scale (default 1).
    #[serde(default)]
    pub noise_scale: Option<f64>,
    /// Axle serial in the sidecar (default: the spec's `axle_serial`, else none).
    #[serde(default)]
    pub axle_serial: Option<String>,
    /// Start of the recording in its sidecar, RFC 3339 (default: from the spec's `start_time`
    /// and `gap_s`, else none).
    #[serde(default)]
    pub start_time: Option<String>,
}

type EntryFile = DatasetEntry;

/// A data-set spec, loaded with its model files.
#[derive(Debug, Clone)]
pub struct DatasetSpec {
    /// The spec file.
    pub source: PathBuf,
    /// Base gear model.
    pub model: GearModel,
    /// Housing and sensors.
    pub housing: Housing,
    /// Wear mapping.
    pub wear: WearModel,
    /// Default recording length, s.
    pub duration_s: f64,
    /// Default axle serial of the sidecars.
    pub axle_serial: Option<String>,
    /// The recordings.
    pub entries: Vec<DatasetEntry>,
}

/// One row of `manifest.csv`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManifestRow {
    /// File name inside the data folder.
    pub file: String,
    /// Wear class label.
    pub wear_class: WearClass,
    /// Total backlash, mm.
    pub backlash_mm: f64,
    /// Pinion speed, rpm.
    pub speed_rpm: f64,
    /// Drive input torque, N·m.
    pub torque_nm: f64,
    /// Test cycle.
    pub cycle: CycleKind,
    /// Seed.
    pub seed: u64,
    /// Length, s.
    pub duration_s: f64,
    /// Format written.
    pub format: SynthFormat,
    /// Whether a sidecar was written.
    pub sidecar: Sidecar,
}

/// What one generated recording cost and produced.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Generated {
    /// Its manifest row.
    pub row: ManifestRow,
    /// Files written.
    pub files: WrittenFiles,
    /// Real-time factor of its synthesis (recorded s per wall-clock s).
    pub real_time_factor: f64,
}

fn spec_err(path: &Path, key: impl Into<String>, detail: impl Into<String>) -> Error {
    Error::Bench(BenchError::DatasetSpec {
        path: path.to_path_buf(),
        key: key.into(),
        detail: detail.into(),
    })
}

impl DatasetSpec {
    /// Reads a spec and the model, housing and wear files it names (relative to the spec).
    ///
    /// # Errors
    /// [`Error::Io`], [`BenchError::DatasetSpec`] for bad TOML, a duplicate or unsafe file name, a file
    /// extension that does not fit the format, an entry with neither wear nor backlash; the model,
    /// housing and wear loaders' errors.
    pub fn load(path: &Path) -> Result<DatasetSpec> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let f: SpecFile =
            toml::from_str(&text).map_err(|e| spec_err(path, "toml", e.to_string()))?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let model = GearModel::load(&dir.join(&f.model))?;
        let housing = Housing::load(&dir.join(&f.housing))?;
        let wear = WearModel::load(&dir.join(&f.wear))?;
        if !(f.duration_s.is_finite() && f.duration_s > 0.0) {
            return Err(spec_err(
                path,
                "duration_s",
                format!("{} s, expected > 0", f.duration_s),
            ));
        }
        let mut seen = std::collections::HashSet::new();
        for (i, e) in f.recording.iter().enumerate() {
            let key = format!("recording[{i}].file");
            if e.file.is_empty()
                || e.file.contains('/')
                || e.file.contains('\\')
                || e.file.starts_with('.')
            {
                return Err(spec_err(
                    path,
                    key,
                    format!("`{}` must be a plain file name", e.file),
                ));
            }
            // The sidecar and truth files are named by the stem: stems must differ too.
            let stem = ChannelMap::sidecar_path_for(Path::new(&e.file));
            if !seen.insert(stem) {
                return Err(spec_err(
                    path,
                    key,
                    format!(
                        "`{}` has the same stem as an earlier file (their sidecars would collide)",
                        e.file
                    ),
                ));
            }
            format_of(path, i, e)?;
            if e.wear.is_none() && e.backlash_mm.is_none() {
                return Err(spec_err(
                    path,
                    format!("recording[{i}]"),
                    format!("`{}` needs wear and/or backlash_mm", e.file),
                ));
            }
        }
        let mut entries = f.recording;
        for (i, e) in entries.iter().enumerate() {
            if let Some(t) = &e.start_time
                && crate::ingest::time::parse_rfc3339(t).is_none()
            {
                return Err(spec_err(
                    path,
                    format!("recording[{i}].start_time"),
                    format!("`{t}` is not an RFC 3339 time such as 2026-01-05T06:00:00Z"),
                ));
            }
        }
        if let Some(t) = &f.start_time {
            let t0 = crate::ingest::time::parse_rfc3339(t).ok_or_else(|| {
                spec_err(
                    path,
                    "start_time",
                    format!("`{t}` is not an RFC 3339 time such as 2026-01-05T06:00:00Z"),
                )
            })?;
            if !(f.gap_s.is_finite() && f.gap_s >= 0.0) {
                return Err(spec_err(
                    path,
                    "gap_s",
                    format!("{} s, expected ≥ 0", f.gap_s),
                ));
            }
            // One after the other, in the spec's order.
            let mut at = t0;
            for e in &mut entries {
                e.start_time
                    .get_or_insert_with(|| crate::ingest::time::format_rfc3339(at));
                at += e.duration_s.unwrap_or(f.duration_s) + f.gap_s;
            }
        }
        Ok(DatasetSpec {
            source: path.to_path_buf(),
            model,
            housing,
            wear,
            duration_s: f.duration_s,
            axle_serial: f.axle_serial,
            entries,
        })
    }

    /// Synthesizes every recording into `out_dir` (in parallel) and writes `manifest.csv` there.
    ///
    /// # Errors
    /// The first failing recording's error (others may have been written), [`Error::Io`] and
    /// [`Error::Serialize`] for the manifest.
    pub fn generate(&self, out_dir: &Path) -> Result<Vec<Generated>> {
        std::fs::create_dir_all(out_dir).map_err(|e| Error::io(out_dir, e))?;
        let results: Vec<Result<Generated>> = self
            .entries
            .par_iter()
            .enumerate()
            .map(|(i, e)| self.generate_one(i, e, out_dir))
            .collect();
        let generated: Vec<Generated> = results.into_iter().collect::<Result<_>>()?;
        let manifest = out_dir.join("manifest.csv");
        write_manifest(&manifest, generated.iter().map(|g| &g.row))?;
        Ok(generated)
    }

    fn generate_one(&self, i: usize, e: &DatasetEntry, out_dir: &Path) -> Result<Generated> {
        let format = format_of(&self.source, i, e)?;
        let level = self.wear.level(e.wear, e.backlash_mm)?;
        let model = level.apply(&self.model, &self.wear.base_error_profile)?;
        let duration_s = e.duration_s.unwrap_or(self.duration_s);
        let cfg = SynthConfig {
            speed_rpm: e.speed_rpm,
            torque_nm: e.torque_nm,
            cycle: e.cycle,
            duration_s,
            seed: e.seed,
            drift: SpeedDrift {
                amplitude_percent: e.drift_percent.unwrap_or(0.0),
                period_s: e.drift_period_s.unwrap_or(SpeedDrift::default().period_s),
            },
            noise_scale: e.noise_scale.unwrap_or(1.0),
            ..SynthConfig::default()
        };
        let mut synth = synthesize(&model, &self.housing, Some(&level), &cfg)?;
        synth.recording.axle_serial = e.axle_serial.clone().or_else(|| self.axle_serial.clone());
        synth.recording.start_time.clone_from(&e.start_time);
        let sidecar = e.sidecar.unwrap_or(Sidecar::Write);
        let files = synth.write(&out_dir.join(&e.file), format, sidecar)?;
        Ok(Generated {
            row: ManifestRow {
                file: e.file.clone(),
                wear_class: level.class,
                backlash_mm: level.effects.backlash_mm,
                speed_rpm: e.speed_rpm,
                torque_nm: e.torque_nm,
                cycle: e.cycle,
                seed: e.seed,
                duration_s,
                format,
                sidecar,
            },
            files,
            real_time_factor: real_time_factor(&synth.truth),
        })
    }
}

fn format_of(path: &Path, i: usize, e: &DatasetEntry) -> Result<SynthFormat> {
    // The file goes into the output folder: a plain file name, never a path out of it.
    if !crate::files::is_plain_file_name(&e.file) {
        return Err(spec_err(
            path,
            format!("recording[{i}].file"),
            format!(
                "`{}` must be a plain file name (letters, digits, `-`, `_`, `.`; no folder, no leading `.`)",
                e.file.escape_debug()
            ),
        ));
    }
    let lower = e.file.to_ascii_lowercase();
    let key = format!("recording[{i}].format");
    let by_ext = if lower.ends_with(".csv") {
        SynthFormat::Csv
    } else if lower.ends_with(".wav") {
        SynthFormat::Pcm16
    } else {
        return Err(spec_err(
            path,
            format!("recording[{i}].file"),
            format!("`{}` must end in .wav or .csv", e.file),
        ));
    };
    match (e.format, by_ext) {
        (None, f) => Ok(f),
        (Some(SynthFormat::Csv), SynthFormat::Csv) => Ok(SynthFormat::Csv),
        (Some(f @ (SynthFormat::Pcm16 | SynthFormat::Float32)), SynthFormat::Pcm16) => Ok(f),
        (Some(f), _) => Err(spec_err(
            path,
            key,
            format!("format {f:?} does not fit the file name `{}`", e.file),
        )),
    }
}

/// Writes manifest rows as CSV (header: the [`ManifestRow`] field names).
///
/// # Errors
/// [`Error::Io`] / [`Error::Serialize`].
pub fn write_manifest<'a>(
    path: &Path,
    rows: impl IntoIterator<Item = &'a ManifestRow>,
) -> Result<()> {
    let ser = |e: csv::Error| Error::Serialize {
        path: path.to_path_buf(),
        what: "manifest".into(),
        detail: e.to_string(),
    };
    let mut w = csv::Writer::from_path(path).map_err(ser)?;
    for r in rows {
        w.serialize(r).map_err(ser)?;
    }
    w.flush().map_err(|e| Error::io(path, e))
}

/// Reads `manifest.csv`.
///
/// # Errors
/// [`Error::Io`] when unreadable, [`BenchError::DatasetSpec`] naming the row for a bad row.
pub fn read_manifest(path: &Path) -> Result<Vec<ManifestRow>> {
    let mut r = csv::Reader::from_path(path).map_err(|e| spec_err(path, "file", e.to_string()))?;
    let mut rows = Vec::new();
    for (i, row) in r.deserialize().enumerate() {
        rows.push(
            row.map_err(|e: csv::Error| spec_err(path, format!("row {}", i + 1), e.to_string()))?,
        );
    }
    Ok(rows)
}
