//! WAV files: block-wise reading of 16/24/32-bit integer PCM and 32-bit float, any
//! channel count and rate, and [`write_wav`].
//!
//! Scaling: an integer code `c` of a `b`-bit file is the normalized value `c / 2^(b−1)`; a float
//! sample is its own normalized value. `raw = normalized × full_scale`, `physical = raw / sensitivity`.
//!
//! The header is walked here (RIFF chunks, the pad byte after an odd-sized chunk honoured) so
//! that every bad file gets a typed error: truncated header, zero channels, zero rate, an
//! unsupported format, a data chunk whose frames the file lacks, a file over 4 GiB. The data
//! chunk is then read in bulk; hound only writes.

use super::{ChannelSpec, Recording};
use crate::error::IngestError;
use crate::error::{Error, Result};
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// Largest WAV file: RIFF sizes are 32-bit, so 4 GiB.
const WAV_LIMIT_BYTES: u64 = 1 << 32;

/// Sample encoding written by [`write_wav`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WavSampleFormat {
    /// 16-bit integer PCM (normalized values clipped to [−1, 1 − 2⁻¹⁵]).
    Pcm16,
    /// 24-bit integer PCM.
    Pcm24,
    /// 32-bit integer PCM.
    Pcm32,
    /// 32-bit IEEE float (no clipping).
    Float32,
}

impl WavSampleFormat {
    fn bits(self) -> u16 {
        match self {
            WavSampleFormat::Pcm16 => 16,
            WavSampleFormat::Pcm24 => 24,
            WavSampleFormat::Pcm32 => 32,
            WavSampleFormat::Float32 => 32,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Encoding {
    Int { bits: u16 },
    Float,
}

/// What the header walk found.
#[derive(Debug, Clone, Copy)]
struct Header {
    channels: u16,
    sample_rate: u32,
    encoding: Encoding,
    /// Bytes per sample in the file (block align / channels).
    container_bytes: u16,
    /// Byte offset of the first sample.
    data_start: u64,
    /// Complete frames in the data chunk.
    frames: u64,
}

fn wav_err(path: &Path, detail: impl Into<String>) -> Error {
    Error::Ingest(IngestError::WavFormat {
        path: path.to_path_buf(),
        detail: detail.into(),
    })
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Reads exactly `buf.len()` bytes at offset `at`, or reports the header part `what` as truncated.
fn read_part(
    r: &mut impl Read,
    buf: &mut [u8],
    path: &Path,
    (at, file_bytes): (u64, u64),
    what: &str,
) -> Result<()> {
    r.read_exact(buf).map_err(|e| {
        if e.kind() == std::io::ErrorKind::UnexpectedEof {
            Error::Ingest(IngestError::WavHeaderTruncated {
                path: path.to_path_buf(),
                file_bytes,
                needed_bytes: at + buf.len() as u64,
                missing: what.to_string(),
            })
        } else {
            Error::Io {
                path: path.to_path_buf(),
                source: e,
            }
        }
    })
}

fn u16_at(b: &[u8], i: usize) -> u16 {
    u16::from_le_bytes([b[i], b[i + 1]])
}

fn u32_at(b: &[u8], i: usize) -> u32 {
    u32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]])
}

/// A byte source a WAV reader can seek in (a file, an `io::Cursor` over bytes).
pub trait ReadSeek: Read + Seek + Send {}

impl<T: Read + Seek + Send> ReadSeek for T {}

/// Walks RIFF → fmt → data (skipping other chunks and the pad byte after an odd size) and
/// checks the format; returns it with the data chunk's offset and whole frames.
/// `path` names the source in messages; `file_bytes` is its length.
fn probe(source: &mut dyn ReadSeek, file_bytes: u64, path: &Path) -> Result<Header> {
    if file_bytes > WAV_LIMIT_BYTES {
        return Err(Error::Ingest(IngestError::FileTooLarge {
            path: path.to_path_buf(),
            bytes: file_bytes,
            limit_bytes: WAV_LIMIT_BYTES,
        }));
    }
    let mut r = BufReader::new(source);
    let mut riff = [0u8; 12];
    read_part(
        &mut r,
        &mut riff,
        path,
        (0, file_bytes),
        "RIFF header (12 bytes)",
    )?;
    if &riff[0..4] != b"RIFF" || &riff[8..12] != b"WAVE" {
        return Err(wav_err(
            path,
            format!(
                "expected `RIFF....WAVE` at the start, found {:?}",
                String::from_utf8_lossy(&riff)
            ),
        ));
    }
    let mut pos: u64 = 12;
    let mut fmt: Option<(Header, u16)> = None;
    loop {
        let mut ch = [0u8; 8];
        read_part(
            &mut r,
            &mut ch,
            path,
            (pos, file_bytes),
            "chunk header before the data chunk",
        )?;
        pos += 8;
        let len = u32_at(&ch, 4);
        match &ch[0..4] {
            b"fmt " => {
                if len < 16 {
                    return Err(wav_err(
                        path,
                        format!("fmt chunk is {len} bytes, expected >= 16"),
                    ));
                }
                let take = len.min(40) as usize;
                let mut body = vec![0u8; take];
                read_part(&mut r, &mut body, path, (pos, file_bytes), "fmt chunk")?;
                // An odd-sized chunk is followed by one pad byte (RIFF).
                let skip = u64::from(len) + u64::from(len & 1) - take as u64;
                if skip > 0 {
                    r.seek(SeekFrom::Current(skip as i64))
                        .map_err(io_err(path))?;
                }
                pos += u64::from(len) + u64::from(len & 1);
                let tag = u16_at(&body, 0);
                let channels = u16_at(&body, 2);
                let sample_rate = u32_at(&body, 4);
                let block_align = u16_at(&body, 12);
                let mut bits = u16_at(&body, 14);
                if channels == 0 {
                    return Err(Error::Ingest(IngestError::ZeroChannels {
                        path: path.to_path_buf(),
                    }));
                }
                if sample_rate == 0 {
                    return Err(Error::Ingest(IngestError::ZeroSampleRate {
                        path: path.to_path_buf(),
                    }));
                }
                let mut code = tag;
                if tag == 0xFFFE {
                    if body.len() < 40 {
                        return Err(wav_err(
                            path,
                            format!("WAVE_FORMAT_EXTENSIBLE fmt chunk is {len} bytes, expected 40"),
                        ));
                    }
                    let valid = u16_at(&body, 18);
                    if valid > 0 {
                        bits = valid;
                    }
                    code = u16_at(&body, 24);
                }
                let container = block_align / channels;
                let encoding = match (code, bits) {
                    (1, 16 | 24 | 32) => Encoding::Int { bits },
                    (3, 32) => Encoding::Float,
                    (1, _) => {
                        return Err(Error::Ingest(IngestError::UnsupportedSampleFormat {
                            path: path.to_path_buf(),
                            bits,
                            format: "integer PCM".to_string(),
                        }));
                    }
                    (3, _) => {
                        return Err(Error::Ingest(IngestError::UnsupportedSampleFormat {
                            path: path.to_path_buf(),
                            bits,
                            format: "IEEE float".to_string(),
                        }));
                    }
                    (c, _) => {
                        return Err(Error::Ingest(IngestError::UnsupportedSampleFormat {
                            path: path.to_path_buf(),
                            bits,
                            format: format!("format tag 0x{c:04x}"),
                        }));
                    }
                };
                let container_ok = matches!(
                    (encoding, container),
                    (Encoding::Int { bits: 16 }, 2)
                        | (Encoding::Int { bits: 24 }, 3 | 4)
                        | (Encoding::Int { bits: 32 }, 4)
                        | (Encoding::Float, 4)
                );
                if !container_ok {
                    return Err(wav_err(
                        path,
                        format!(
                            "block align {block_align} for {channels} channels gives {container}-byte samples, \
                             which cannot hold {bits}-bit samples"
                        ),
                    ));
                }
                fmt = Some((
                    Header {
                        channels,
                        sample_rate,
                        encoding,
                        container_bytes: container,
                        data_start: 0,
                        frames: 0,
                    },
                    block_align,
                ));
            }
            b"data" => {
                let Some((header, block_align)) = fmt else {
                    return Err(wav_err(path, "data chunk before the fmt chunk"));
                };
                let available = file_bytes.saturating_sub(pos);
                let block = u64::from(block_align);
                let frames = u64::from(len) / block;
                // Only whole frames count: a data chunk one partial frame longer than the file
                // (or than its frames) still holds every frame it promises.
                if available / block < frames {
                    return Err(Error::Ingest(IngestError::Truncated {
                        path: path.to_path_buf(),
                        expected_frames: frames,
                        actual_frames: available / block,
                    }));
                }
                return Ok(Header {
                    data_start: pos,
                    frames,
                    ..header
                });
            }
            _ => {
                // Unknown chunk (LIST, fact, …): skip it and, after an odd size, its pad byte.
                let end = pos + u64::from(len) + u64::from(len & 1);
                if end > file_bytes {
                    return Err(Error::Ingest(IngestError::WavHeaderTruncated {
                        path: path.to_path_buf(),
                        file_bytes,
                        needed_bytes: end,
                        missing: format!(
                            "`{}` chunk of {len} bytes before the data chunk",
                            String::from_utf8_lossy(&ch[0..4])
                        ),
                    }));
                }
                r.seek(SeekFrom::Start(end)).map_err(io_err(path))?;
                pos = end;
            }
        }
    }
}

fn hound_err(path: &Path, e: hound::Error) -> Error {
    match e {
        hound::Error::IoError(source) => Error::Io {
            path: path.to_path_buf(),
            source,
        },
        other => wav_err(path, other.to_string()),
    }
}

/// An open WAV file delivering physical samples block by block.
pub(crate) struct WavSource {
    path: PathBuf,
    /// The data chunk, read in bulk and decoded here (sample by sample through hound costs
    /// ~13 ns a sample, an eighth of a monitor's time per file): signed little-endian integers,
    /// 24-bit sign-extended (also in 4-byte containers, from their low 3 bytes, as hound does);
    /// IEEE float little-endian.
    reader: BufReader<Box<dyn ReadSeek>>,
    scratch: Vec<u8>,
    header: Header,
    names: Vec<String>,
    gains: Vec<f64>,
    total_frames: u64,
    frames_read: u64,
}

impl WavSource {
    /// Probes the header and positions the file at the data; gains are 1 until [`Self::set_specs`].
    pub(crate) fn open(path: &Path) -> Result<Self> {
        let file = File::open(path).map_err(io_err(path))?;
        let file_bytes = file.metadata().map_err(io_err(path))?.len();
        Self::from_reader(Box::new(file), file_bytes, path)
    }

    /// As [`Self::open`], over any seekable byte source of `file_bytes` bytes, positioned at its
    /// start; `path` names it in messages.
    pub(crate) fn from_reader(
        mut source: Box<dyn ReadSeek>,
        file_bytes: u64,
        path: &Path,
    ) -> Result<Self> {
        // The header walk gives the data chunk; hound is not used to read (it neither skips the
        // pad byte after an odd-sized chunk nor accepts a partial last frame).
        let header = probe(&mut source, file_bytes, path)?;
        source
            .seek(SeekFrom::Start(header.data_start))
            .map_err(io_err(path))?;
        let n = usize::from(header.channels);
        Ok(WavSource {
            path: path.to_path_buf(),
            total_frames: header.frames,
            reader: BufReader::with_capacity(1 << 16, source),
            scratch: Vec::new(),
            header,
            names: (0..n).map(|i| format!("channel {i}")).collect(),
            gains: vec![1.0; n],
            frames_read: 0,
        })
    }

    pub(crate) fn channel_count(&self) -> usize {
        usize::from(self.header.channels)
    }

    pub(crate) fn sample_rate_hz(&self) -> u32 {
        self.header.sample_rate
    }

    pub(crate) fn total_frames(&self) -> u64 {
        self.total_frames
    }

    /// Sets the per-channel scaling `physical = code / 2^(b−1) × full_scale / sensitivity`.
    pub(crate) fn set_specs(&mut self, specs: &[ChannelSpec]) {
        let norm = match self.header.encoding {
            Encoding::Int { bits } => 1.0 / f64::from(1u32 << (bits - 1)),
            Encoding::Float => 1.0,
        };
        self.names = specs.iter().map(|s| s.name.clone()).collect();
        self.gains = specs
            .iter()
            .map(|s| norm * s.full_scale / s.sensitivity)
            .collect();
    }

    fn truncated(&self, frames: u64) -> Error {
        Error::Ingest(IngestError::Truncated {
            path: self.path.clone(),
            expected_frames: self.total_frames,
            actual_frames: frames,
        })
    }

    /// Appends up to `max_frames` frames to `out`; returns the frames appended.
    pub(crate) fn read_into(&mut self, out: &mut [Vec<f64>], max_frames: usize) -> Result<usize> {
        let left = self.total_frames - self.frames_read;
        let n = usize::try_from(left).map_or(max_frames, |l| l.min(max_frames));
        let ch = out.len().min(self.gains.len());
        for (o, _) in out.iter_mut().zip(0..ch) {
            o.reserve(n);
        }
        let start = self.frames_read;
        let bytes = usize::from(self.header.container_bytes);
        let frame_bytes = bytes * usize::from(self.header.channels);
        self.scratch.resize(n * frame_bytes, 0);
        let got = fill(&mut self.reader, &mut self.scratch).map_err(io_err(&self.path))?;
        let frames = got / frame_bytes;
        let decoded = decode_frames(
            &self.scratch[..frames * frame_bytes],
            frame_bytes,
            self.header.encoding,
            bytes,
            &self.gains,
            out,
            ch,
        );
        if let Err((f, c, value)) = decoded {
            return Err(Error::Ingest(IngestError::NonFiniteSample {
                path: self.path.clone(),
                channel: self.names[c].clone(),
                index: start + f as u64,
                value,
            }));
        }
        if frames < n {
            return Err(self.truncated(start + frames as u64));
        }
        self.frames_read += n as u64;
        Ok(n)
    }
}

/// Reads into `buf` until it is full or the file ends; returns the bytes read.
fn fill(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut got = 0;
    while got < buf.len() {
        match r.read(&mut buf[got..]) {
            Ok(0) => break,
            Ok(k) => got += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(got)
}

/// Decodes whole frames of `bytes`-byte samples into the first `ch` channels of `out`, scaled by
/// `gains`. A non-finite float sample stops it: `Err((frame, channel, value))`.
fn decode_frames(
    data: &[u8],
    frame_bytes: usize,
    encoding: Encoding,
    bytes: usize,
    gains: &[f64],
    out: &mut [Vec<f64>],
    ch: usize,
) -> std::result::Result<(), (usize, usize, f64)> {
    if encoding == Encoding::Float {
        // The first bad sample in file order (frame, then channel), as a sample reader meets it.
        for (i, f) in data.chunks_exact(frame_bytes).enumerate() {
            for c in 0..ch {
                let at = c * bytes;
                let x = f32::from_le_bytes([f[at], f[at + 1], f[at + 2], f[at + 3]]);
                if !x.is_finite() {
                    return Err((i, c, f64::from(x)));
                }
            }
        }
    }
    for (c, o) in out.iter_mut().enumerate().take(ch) {
        let g = gains[c];
        let at = c * bytes;
        let frames = data.chunks_exact(frame_bytes);
        match (encoding, bytes) {
            (Encoding::Int { .. }, 2) => {
                o.extend(frames.map(|f| f64::from(i16::from_le_bytes([f[at], f[at + 1]])) * g))
            }
            (Encoding::Int { .. }, 3) | (Encoding::Int { bits: 24 }, 4) => {
                o.extend(frames.map(|f| {
                    // Sign-extend: the 24 bits go to the top of an i32, then shift back.
                    let v = i32::from_le_bytes([0, f[at], f[at + 1], f[at + 2]]) >> 8;
                    f64::from(v) * g
                }))
            }
            (Encoding::Int { .. }, _) => o.extend(frames.map(|f| {
                f64::from(i32::from_le_bytes([f[at], f[at + 1], f[at + 2], f[at + 3]])) * g
            })),
            (Encoding::Float, _) => o.extend(frames.map(|f| {
                f64::from(f32::from_le_bytes([f[at], f[at + 1], f[at + 2], f[at + 3]])) * g
            })),
        }
    }
    Ok(())
}

/// Writes `rec` as a WAV file at `path`.
///
/// Integer PCM stores `round(physical × sensitivity / full_scale × 2^(b−1))`, clipped to the
/// code range; `Float32` stores `physical × sensitivity / full_scale`. The sample rate must be an
/// integer number of Hz. Write the map with [`Recording::channel_map`] to keep the scaling.
///
/// # Errors
/// [`Error::InvalidArgument`] for a non-integer rate, unequal channel lengths or more than
/// 65535 channels; [`IngestError::ZeroChannels`]; [`IngestError::NonFiniteSample`]; [`IngestError::FileTooLarge`]
/// past 4 GiB; [`Error::Io`] / [`IngestError::WavFormat`] from writing.
pub fn write_wav(path: &Path, rec: &Recording, format: WavSampleFormat) -> Result<()> {
    rec.check_writable(path)?;
    for c in &rec.channels {
        if let Some((i, &x)) = c.samples.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(Error::Ingest(IngestError::NonFiniteSample {
                path: path.to_path_buf(),
                channel: c.spec.name.clone(),
                index: i as u64,
                value: x,
            }));
        }
    }
    let specs: Vec<ChannelSpec> = rec.channels.iter().map(|c| c.spec.clone()).collect();
    let mut w = WavFrameWriter::create(path, rec.sample_rate_hz, &specs, rec.frames(), format)?;
    let mut frame = vec![0.0; specs.len()];
    for f in 0..rec.frames() {
        for (x, c) in frame.iter_mut().zip(&rec.channels) {
            *x = c.samples[f];
        }
        w.write_frame(&frame)?;
    }
    w.finish()
}

/// A WAV file written one frame at a time: the samples [`write_wav`] writes, scaled by each
/// channel's sensitivity / full scale (and to integer codes for PCM), for a recording that is
/// not held in memory. The frame count is stated up front (it bounds the file size).
pub struct WavFrameWriter {
    path: std::path::PathBuf,
    w: hound::WavWriter<std::io::BufWriter<std::fs::File>>,
    gains: Vec<f64>,
    /// Integer code range for PCM, `None` for float.
    codes: Option<(f64, f64)>,
}

impl WavFrameWriter {
    /// Creates `path` for `frames` frames of `specs` at `rate_hz` in `format`.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for a rate that is not a whole number of Hz or more than 65535
    /// channels; [`IngestError::FileTooLarge`] past the 4 GiB WAV limit; I/O errors.
    pub fn create(
        path: &Path,
        rate_hz: f64,
        specs: &[ChannelSpec],
        frames: usize,
        format: WavSampleFormat,
    ) -> Result<Self> {
        if specs.is_empty() {
            return Err(Error::Ingest(IngestError::ZeroChannels {
                path: path.to_path_buf(),
            }));
        }
        let rate = rate_hz;
        if rate.fract() != 0.0 || rate > f64::from(u32::MAX) {
            return Err(Error::InvalidArgument {
                name: "sample_rate_hz (WAV)".to_string(),
                value: rate.to_string(),
                allowed: "an integer number of Hz from 1 to 4294967295".to_string(),
            });
        }
        let channels = u16::try_from(specs.len()).map_err(|_| Error::InvalidArgument {
            name: "channel count (WAV)".to_string(),
            value: specs.len().to_string(),
            allowed: "1 to 65535".to_string(),
        })?;
        let bits = format.bits();
        let bytes = frames as u64 * u64::from(channels) * u64::from(bits / 8) + 80;
        if bytes > WAV_LIMIT_BYTES - 1 {
            return Err(Error::Ingest(IngestError::FileTooLarge {
                path: path.to_path_buf(),
                bytes,
                limit_bytes: WAV_LIMIT_BYTES,
            }));
        }
        let spec = hound::WavSpec {
            channels,
            sample_rate: rate as u32,
            bits_per_sample: bits,
            sample_format: match format {
                WavSampleFormat::Float32 => hound::SampleFormat::Float,
                _ => hound::SampleFormat::Int,
            },
        };
        let w = hound::WavWriter::create(path, spec).map_err(|e| hound_err(path, e))?;
        let scale = |s: &ChannelSpec| s.sensitivity / s.full_scale;
        let (gains, codes) = match format {
            WavSampleFormat::Float32 => (specs.iter().map(scale).collect(), None),
            _ => {
                let full = f64::from(1u32 << (bits - 1));
                (
                    specs.iter().map(|s| scale(s) * full).collect(),
                    Some((-full, full - 1.0)),
                )
            }
        };
        Ok(WavFrameWriter {
            path: path.to_path_buf(),
            w,
            gains,
            codes,
        })
    }

    /// Writes one frame, a sample per channel in physical units.
    ///
    /// # Errors
    /// I/O errors naming the file.
    pub fn write_frame(&mut self, frame: &[f64]) -> Result<()> {
        let path = &self.path;
        for (x, g) in frame.iter().zip(&self.gains) {
            match self.codes {
                None => self.w.write_sample((x * g) as f32),
                Some((lo, hi)) => self.w.write_sample((x * g).round().clamp(lo, hi) as i32),
            }
            .map_err(|e| hound_err(path, e))?;
        }
        Ok(())
    }

    /// Completes the header.
    ///
    /// # Errors
    /// I/O errors naming the file.
    pub fn finish(self) -> Result<()> {
        let path = self.path;
        self.w.finalize().map_err(|e| hound_err(&path, e))
    }
}
