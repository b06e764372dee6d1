//! A synthesis streamed to a WAV file: the decimated channels as the model produces them, their
//! sensor noise, peak and mean, spooled frame by frame to a raw file beside the output; then the
//! WAV written from the spool once the peaks (hence the full scales) are known, with the RMS.
//! Memory is a chunk of frames, whatever the duration; the file is the one
//! [`crate::ingest::write_wav`] writes of the synthesis in memory, bit for bit.

use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::error::{Error, IngestError, Result};
use crate::ingest::{ChannelSpec, WavFrameWriter, WavSampleFormat};

/// The output of a synthesis on its way to disk.
pub(super) struct Spool {
    path: PathBuf,
    out: BufWriter<File>,
    names: Vec<String>,
    /// Per channel, outputs not yet spooled.
    pub(super) pending: Vec<Vec<f64>>,
    /// Frames spooled.
    written: usize,
    n_out: usize,
    /// Per channel: the noise RMS and its generator (positioned where the channel's noise
    /// starts in the in-memory synthesis, which draws channel after channel).
    noise: Vec<(f64, ChaCha8Rng)>,
    peak: Vec<f64>,
    sum: Vec<f64>,
}

impl Spool {
    /// A spool of `n_out` frames of `names.len()` channels at `path`; `noise_rms[ch]` is the
    /// noise added to channel ch, drawn from `rng` as the in-memory synthesis draws it.
    pub(super) fn create(
        path: &Path,
        names: Vec<String>,
        n_out: usize,
        noise_rms: &[f64],
        mut rng: ChaCha8Rng,
    ) -> Result<Spool> {
        let noise = noise_rms
            .iter()
            .map(|&s| {
                let start = rng.clone();
                if s > 0.0 {
                    for _ in 0..n_out {
                        let _: f64 = rng.sample(StandardNormal);
                    }
                }
                (s, start)
            })
            .collect();
        let file = File::create(path).map_err(|e| Error::io(path, e))?;
        let n = names.len();
        Ok(Spool {
            path: path.to_path_buf(),
            out: BufWriter::with_capacity(1 << 20, file),
            names,
            pending: vec![Vec::new(); n],
            written: 0,
            n_out,
            noise,
            peak: vec![0.0; n],
            sum: vec![-0.0; n],
        })
    }

    /// Spools the frames every channel has (all pending ones, padded with zeros, when `last`).
    pub(super) fn flush(&mut self, last: bool) -> Result<()> {
        if last {
            let left = self.n_out - self.written;
            for p in &mut self.pending {
                p.resize(left, 0.0);
            }
        }
        let ready = self
            .pending
            .iter()
            .map(Vec::len)
            .min()
            .unwrap_or(0)
            .min(self.n_out - self.written);
        if ready == 0 {
            return Ok(());
        }
        for (ch, p) in self.pending.iter_mut().enumerate() {
            let (s, rng) = &mut self.noise[ch];
            for (i, x) in p[..ready].iter_mut().enumerate() {
                if *s > 0.0 {
                    let z: f64 = rng.sample(StandardNormal);
                    *x += *s * z;
                }
                if !x.is_finite() {
                    return Err(Error::Ingest(IngestError::NonFiniteSample {
                        path: self.path.clone(),
                        channel: self.names[ch].clone(),
                        index: (self.written + i) as u64,
                        value: *x,
                    }));
                }
                self.peak[ch] = self.peak[ch].max(x.abs());
                self.sum[ch] += *x;
            }
        }
        let mut bytes = Vec::with_capacity(ready * self.pending.len() * 8);
        for i in 0..ready {
            for p in &self.pending {
                bytes.extend_from_slice(&p[i].to_le_bytes());
            }
        }
        self.out
            .write_all(&bytes)
            .map_err(|e| Error::io(&self.path, e))?;
        for p in &mut self.pending {
            p.drain(..ready);
        }
        self.written += ready;
        Ok(())
    }

    /// Largest |sample| of each channel, noise included.
    pub(super) fn peaks(&self) -> &[f64] {
        &self.peak
    }

    /// Writes the WAV at `wav` from the spool with `specs` (their full scales set from
    /// [`Self::peaks`]) and removes the spool; returns each channel's AC RMS.
    pub(super) fn write_wav(
        self,
        wav: &Path,
        rate_hz: f64,
        specs: &[ChannelSpec],
        format: WavSampleFormat,
    ) -> Result<Vec<f64>> {
        let (result, spool) = self.write_wav_inner(wav, rate_hz, specs, format);
        match result {
            Ok(rms) => {
                std::fs::remove_file(&spool).map_err(|e| Error::io(&spool, e))?;
                Ok(rms)
            }
            Err(e) => {
                // Best effort: the error that stopped the write is the one to report.
                std::fs::remove_file(&spool).ok();
                Err(e)
            }
        }
    }

    fn write_wav_inner(
        self,
        wav: &Path,
        rate_hz: f64,
        specs: &[ChannelSpec],
        format: WavSampleFormat,
    ) -> (Result<Vec<f64>>, PathBuf) {
        let path = self.path.clone();
        let run = || -> Result<Vec<f64>> {
            let Spool {
                out,
                n_out,
                sum,
                path,
                ..
            } = self;
            out.into_inner()
                .map_err(|e| Error::io(&path, e.into_error()))?;
            let n = sum.len();
            let len = n_out.max(1) as f64;
            let mean: Vec<f64> = sum.iter().map(|s| s / len).collect();
            let mut sq = vec![-0.0; n];
            let mut w = WavFrameWriter::create(wav, rate_hz, specs, n_out, format)?;
            let mut r = BufReader::with_capacity(
                1 << 20,
                File::open(&path).map_err(|e| Error::io(&path, e))?,
            );
            let mut frame = vec![0.0; n];
            let mut raw = vec![0u8; 8 * n];
            for _ in 0..n_out {
                r.read_exact(&mut raw).map_err(|e| Error::io(&path, e))?;
                for (ch, x) in frame.iter_mut().enumerate() {
                    let mut b = [0u8; 8];
                    b.copy_from_slice(&raw[8 * ch..8 * ch + 8]);
                    *x = f64::from_le_bytes(b);
                    sq[ch] += (*x - mean[ch]).powi(2);
                }
                w.write_frame(&frame)?;
            }
            w.finish()?;
            Ok(sq.iter().map(|s| (s / len).sqrt()).collect())
        };
        (run(), path)
    }
}
