//! An endurance run as a folder of recordings: one or more axles, each recorded at regular
//! intervals while its wear grows, every recording a synthesized drive/coast/float test cycle
//! with a sidecar naming the axle (`axle_serial`) and the time (`start_time`). It is the
//! demonstration input of `axlediag monitor` and `trend`.
//!
//! Wear path (a demonstration choice, not a measured law): axle `a` (from 0) goes from the light
//! class's representative backlash b₀ to b₀ + (b_severe − b₀)/(1 + a) along a quadratic in the
//! recording index (wear that accelerates, as flank wear does once pitting starts); every other
//! effect follows the backlash through [`WearModel::effects_at_backlash_mm`] (`models/wear.toml`).
//! So the first axle ends at 0.6 mm (severe), the second at 0.315 mm (just severe), the third at
//! 0.22 mm (moderate). With `constant_wear` set, every recording of every axle is at that class's
//! representative level instead (healthy axles, or a run at one wear state: the input of a
//! false-alarm check).

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::Serialize;

use crate::bench::{Housing, Sidecar, SynthConfig, SynthFormat, synthesize};
use crate::error::check_range;
use crate::error::{Error, Result};
use crate::ingest::time::format_rfc3339;
use crate::model::params::GearModel;
use crate::model::schedule::CycleKind;
use crate::model::wear::{WearClass, WearLevel, WearModel};

/// An endurance run to generate.
///
/// | field | default | purpose |
/// |---|---|---|
/// | `axles` | 2 | axles on the bench, serials `AX-1001`, `AX-1002`, … |
/// | `recordings` | 12 | recordings per axle |
/// | `duration_s` | 4 | length of each recording, s (a 4 s cycle gives 1.3 s per phase) |
/// | `speed_rpm`, `torque_nm` | 2304, 153 | the paper's bench point (Fig. 12–13) |
/// | `cycle` | drive-coast-float | backlash shows only where the mesh force reverses |
/// | `interval_s` | 7200 | time between an axle's recordings, s |
/// | `start_unix_s` | 2026-01-05T06:00:00Z | time of the first recording |
/// | `seed` | 7 | recording (a, i) uses seed + 1000 a + i |
/// | `constant_wear` | none | hold every recording at this class's representative level (no wear growth) |
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EnduranceSpec {
    /// Axles, ≥ 1.
    pub axles: usize,
    /// Recordings per axle, ≥ 2.
    pub recordings: usize,
    /// Recording length, s.
    pub duration_s: f64,
    /// Pinion speed, rpm.
    pub speed_rpm: f64,
    /// Drive torque, N·m.
    pub torque_nm: f64,
    /// Test cycle.
    pub cycle: CycleKind,
    /// Time between an axle's recordings, s.
    pub interval_s: f64,
    /// First recording's time, s since the Unix epoch.
    pub start_unix_s: f64,
    /// Base seed.
    pub seed: u64,
    /// Wear held at this class's representative level along the whole run; `None`: wear grows.
    pub constant_wear: Option<WearClass>,
}

impl Default for EnduranceSpec {
    fn default() -> Self {
        EnduranceSpec {
            axles: 2,
            recordings: 12,
            duration_s: 4.0,
            speed_rpm: 2304.0,
            torque_nm: 153.0,
            cycle: CycleKind::DriveCoastFloat,
            interval_s: 7200.0,
            // 2026-01-05T06:00:00Z
            start_unix_s: 1_767_592_800.0,
            seed: 7,
            constant_wear: None,
        }
    }
}

/// One generated recording (a row of the run's `manifest.csv`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EnduranceRow {
    /// File name in the output folder.
    pub file: String,
    /// Axle serial.
    pub axle_serial: String,
    /// Index of the recording on its axle, from 0.
    pub index: usize,
    /// Start time, RFC 3339.
    pub start_time: String,
    /// Wear class of the backlash.
    pub wear_class: WearClass,
    /// Total backlash, mm.
    pub backlash_mm: f64,
    /// Seed.
    pub seed: u64,
    /// Length, s.
    pub duration_s: f64,
}

/// The serial of axle `a` (from 0).
pub fn serial_of(a: usize) -> String {
    format!("AX-{}", 1001 + a)
}

/// Backlash of recording `i` of `n` on axle `a`, mm (module docs).
pub fn backlash_mm_at(wear: &WearModel, a: usize, i: usize, n: usize) -> f64 {
    let b0 = wear.effects(WearClass::Light).backlash_mm;
    let b1 = wear.effects(WearClass::Severe).backlash_mm;
    let u = if n > 1 {
        i as f64 / (n - 1) as f64
    } else {
        0.0
    };
    b0 + (b1 - b0) / (1.0 + a as f64) * u * u
}

impl EnduranceSpec {
    fn check(&self) -> Result<()> {
        check_range("axles", self.axles as f64, 1.0, 100.0, "axles")?;
        check_range(
            "recordings",
            self.recordings as f64,
            2.0,
            10_000.0,
            "per axle",
        )?;
        check_range("interval_s", self.interval_s, 1.0, 1e7, "s")?;
        Ok(())
    }

    /// Synthesizes every recording (in parallel) into `out_dir` as 16-bit PCM WAV with sidecar
    /// and ground truth, and writes `manifest.csv`; returns the rows in time order.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for a spec out of range; synthesis and write errors.
    pub fn generate(
        &self,
        model: &GearModel,
        housing: &Housing,
        wear: &WearModel,
        out_dir: &Path,
    ) -> Result<Vec<EnduranceRow>> {
        self.check()?;
        std::fs::create_dir_all(out_dir).map_err(|e| Error::io(out_dir, e))?;
        let jobs: Vec<(usize, usize)> = (0..self.axles)
            .flat_map(|a| (0..self.recordings).map(move |i| (a, i)))
            .collect();
        let rows: Vec<Result<EnduranceRow>> = jobs
            .par_iter()
            .map(|&(a, i)| self.one(model, housing, wear, out_dir, a, i))
            .collect();
        let mut rows: Vec<EnduranceRow> = rows.into_iter().collect::<Result<_>>()?;
        rows.sort_by(|x, y| x.start_time.cmp(&y.start_time).then(x.file.cmp(&y.file)));
        write_manifest(&out_dir.join("manifest.csv"), &rows)?;
        Ok(rows)
    }

    fn one(
        &self,
        model: &GearModel,
        housing: &Housing,
        wear: &WearModel,
        out_dir: &Path,
        a: usize,
        i: usize,
    ) -> Result<EnduranceRow> {
        let level = match self.constant_wear {
            Some(c) => wear.level(Some(c), None)?,
            None => {
                let b = backlash_mm_at(wear, a, i, self.recordings);
                WearLevel {
                    requested_class: None,
                    class: wear.classify(b),
                    effects: wear.effects_at_backlash_mm(b)?,
                }
            }
        };
        let b = level.effects.backlash_mm;
        let worn = level.apply(model, &wear.base_error_profile)?;
        let seed = self.seed + 1000 * a as u64 + i as u64;
        let cfg = SynthConfig {
            speed_rpm: self.speed_rpm,
            torque_nm: self.torque_nm,
            cycle: self.cycle,
            duration_s: self.duration_s,
            seed,
            ..SynthConfig::default()
        };
        let mut synth = synthesize(&worn, housing, Some(&level), &cfg)?;
        let serial = serial_of(a);
        // Axles are recorded one after the other, a minute apart, at each interval.
        let t = self.start_unix_s + i as f64 * self.interval_s + 60.0 * a as f64;
        let start_time = format_rfc3339(t);
        synth.recording.start_time = Some(start_time.clone());
        synth.recording.axle_serial = Some(serial.clone());
        let file = format!("{serial}_{i:03}.wav");
        let path: PathBuf = out_dir.join(&file);
        synth.write(&path, SynthFormat::Pcm16, Sidecar::Write)?;
        Ok(EnduranceRow {
            file,
            axle_serial: serial,
            index: i,
            start_time,
            wear_class: level.class,
            backlash_mm: b,
            seed,
            duration_s: self.duration_s,
        })
    }
}

fn write_manifest(path: &Path, rows: &[EnduranceRow]) -> Result<()> {
    let ser = |e: csv::Error| Error::Serialize {
        path: path.to_path_buf(),
        what: "endurance manifest".into(),
        detail: e.to_string(),
    };
    let mut w = csv::Writer::from_path(path).map_err(ser)?;
    for r in rows {
        w.serialize(r).map_err(ser)?;
    }
    w.flush().map_err(|e| Error::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wear_grows_from_light_and_the_first_axle_ends_severe() -> Result<()> {
        let wear = WearModel::from_toml_str(
            include_str!("../../models/wear.toml"),
            Path::new("models/wear.toml"),
        )?;
        let n = 12;
        assert_eq!(backlash_mm_at(&wear, 0, 0, n), 0.03);
        assert!((backlash_mm_at(&wear, 0, n - 1, n) - 0.6).abs() < 1e-12);
        assert_eq!(
            wear.classify(backlash_mm_at(&wear, 0, n - 1, n)),
            WearClass::Severe
        );
        assert_eq!(
            wear.classify(backlash_mm_at(&wear, 1, n - 1, n)),
            WearClass::Severe
        );
        assert_eq!(
            wear.classify(backlash_mm_at(&wear, 2, n - 1, n)),
            WearClass::Moderate
        );
        for i in 1..n {
            assert!(backlash_mm_at(&wear, 0, i, n) > backlash_mm_at(&wear, 0, i - 1, n));
        }
        Ok(())
    }
}
