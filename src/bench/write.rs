//! Writing a synthesis to disk: the recording (16-bit PCM or float WAV, or CSV), its channel-map
//! sidecar and its ground truth `<stem>.truth.json`.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::bench::synth::Synthesis;
use crate::error::{Error, Result};
use crate::ingest::{ChannelMap, WavSampleFormat, write_csv, write_wav};

/// Output file format of [`Synthesis::write`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SynthFormat {
    /// 16-bit PCM WAV.
    Pcm16,
    /// 32-bit float WAV.
    Float32,
    /// CSV with a `time_s` column, raw units.
    Csv,
}

/// Whether the channel map is written beside the recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Sidecar {
    /// Write `<stem>.toml`.
    Write,
    /// No sidecar: the recording is written with sensitivity 1 and full scale 1, so a reader that
    /// assumes the paper bench layout gets physical units (use float32 or CSV).
    Omit,
}

/// Files written by [`Synthesis::write`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WrittenFiles {
    /// The recording.
    pub recording: PathBuf,
    /// The sidecar, if written.
    pub sidecar: Option<PathBuf>,
    /// The ground truth JSON `<stem>.truth.json`.
    pub truth: PathBuf,
}

impl Synthesis {
    /// Writes the recording to `path` in `format`, its sidecar `<stem>.toml` (unless
    /// [`Sidecar::Omit`]) and the ground truth `<stem>.truth.json`.
    ///
    /// Borrows the synthesis mutably so that the samples are written where they are, never
    /// copied (an hour of 11 channels is 1.3 GB): the recording's source and, without a sidecar,
    /// its channels' scaling are set for the file and restored afterwards.
    ///
    /// # Errors
    /// [`Error::Io`] and the writers' errors; [`Error::InvalidArgument`] for [`Sidecar::Omit`] with
    /// PCM16 (no sidecar means no scaling, so the samples would clip at ±1) or with a tacho that is
    /// not 1 pulse/rev (the assumed layout says 1).
    pub fn write(
        &mut self,
        path: &Path,
        format: SynthFormat,
        sidecar: Sidecar,
    ) -> Result<WrittenFiles> {
        if sidecar == Sidecar::Omit {
            if format == SynthFormat::Pcm16 {
                return Err(Error::InvalidArgument {
                    name: "format without sidecar".into(),
                    value: "pcm16".into(),
                    allowed: "float32 or csv (the assumed layout has full scale 1)".into(),
                });
            }
            if self.truth.housing.tacho.pulses_per_rev != 1 {
                return Err(Error::InvalidArgument {
                    name: "tacho.pulses_per_rev without sidecar".into(),
                    value: self.truth.housing.tacho.pulses_per_rev.to_string(),
                    allowed: "1 (the assumed paper bench layout)".into(),
                });
            }
        }
        let saved_source = std::mem::replace(&mut self.recording.source, path.to_path_buf());
        let saved_scaling: Vec<(f64, f64)> = self
            .recording
            .channels
            .iter()
            .map(|c| (c.spec.sensitivity, c.spec.full_scale))
            .collect();
        if sidecar == Sidecar::Omit {
            for c in &mut self.recording.channels {
                c.spec.sensitivity = 1.0;
                c.spec.full_scale = 1.0;
            }
        }
        let written = self.write_files(path, format, sidecar);
        self.recording.source = saved_source;
        for (c, (s, f)) in self.recording.channels.iter_mut().zip(saved_scaling) {
            c.spec.sensitivity = s;
            c.spec.full_scale = f;
        }
        written
    }

    /// The files of [`Self::write`], from `self.recording` as it is.
    fn write_files(
        &self,
        path: &Path,
        format: SynthFormat,
        sidecar: Sidecar,
    ) -> Result<WrittenFiles> {
        let rec = &self.recording;
        match format {
            SynthFormat::Pcm16 => write_wav(path, rec, WavSampleFormat::Pcm16)?,
            SynthFormat::Float32 => write_wav(path, rec, WavSampleFormat::Float32)?,
            SynthFormat::Csv => write_csv(path, rec, true)?,
        }
        self.write_beside(path, sidecar)
    }

    /// Writes what goes beside a recording already at `path`: its sidecar `<stem>.toml` (unless
    /// [`Sidecar::Omit`]) and the ground truth `<stem>.truth.json` (for a recording streamed to
    /// disk by [`crate::bench::synthesize_wav`]).
    ///
    /// # Errors
    /// [`Error::Io`] and [`Error::Serialize`] naming the file.
    pub fn write_beside(&self, path: &Path, sidecar: Sidecar) -> Result<WrittenFiles> {
        let rec = &self.recording;
        let sidecar_path = match sidecar {
            Sidecar::Write => Some(rec.channel_map().write_sidecar(path)?),
            Sidecar::Omit => None,
        };
        let truth_path = truth_path_for(path);
        let json = serde_json::to_string_pretty(&self.truth).map_err(|e| Error::Serialize {
            path: truth_path.clone(),
            what: "ground truth".into(),
            detail: e.to_string(),
        })?;
        std::fs::write(&truth_path, json + "\n").map_err(|e| Error::io(&truth_path, e))?;
        Ok(WrittenFiles {
            recording: path.to_path_buf(),
            sidecar: sidecar_path,
            truth: truth_path,
        })
    }
}

/// `<stem>.truth.json` beside a recording.
pub fn truth_path_for(recording: &Path) -> PathBuf {
    let side = ChannelMap::sidecar_path_for(recording);
    side.with_extension("truth.json")
}
