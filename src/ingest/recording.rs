//! Opening a recording of any supported format: the block-wise [`RecordingReader`], the
//! whole-file [`read_recording`], and the [`Recording`] accessors.

use super::channel_map::resolve;
use super::csv::CsvSource;
use super::file_channels::select;
use super::mdf4::Mdf4Source;
use super::serial;
use super::tdms::TdmsSource;
use super::time::format_rfc3339;
use super::uff58::UffSource;
use super::wav::{ReadSeek, WavSource};
use super::{Channel, ChannelKind, ChannelMap, ChannelSpec, LayoutSource, Recording};
use crate::error::IngestError;
use crate::error::{Error, Result};
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// Frames per block used by [`read_recording`].
const READ_BLOCK_FRAMES: usize = 65_536;

/// Relative tolerance for two statements of one sample rate to agree.
const RATE_REL_TOL: f64 = 1e-6;

/// How to read a recording; `Default` means: find the map beside the file, rate from the file.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReadOptions {
    /// Channel map to use instead of the sidecar (`--channels`).
    pub channel_map: Option<PathBuf>,
    /// Sample rate in Hz for CSV files without a `time_s` column (`--rate`); checked against the
    /// file's own rate otherwise.
    pub rate_hz: Option<f64>,
}

/// What is known about a recording once it is opened, before its samples are read.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingInfo {
    /// File being read.
    pub source: PathBuf,
    /// Sample rate in Hz.
    pub sample_rate_hz: f64,
    /// Channel descriptions, in the order blocks deliver them.
    pub channels: Vec<ChannelSpec>,
    /// Frames (samples per channel) in the file, when the format says so (WAV); `None` for CSV.
    pub total_frames: Option<u64>,
    /// Where the channel layout came from.
    pub layout: LayoutSource,
    /// Recording start time, RFC 3339: the map's, else the file's (TDMS `wf_start_time`, MDF4
    /// header start time).
    pub start_time: Option<String>,
    /// Axle serial number: the map's, else the file's (a TDMS root property, the MDF4 header
    /// comment; names in [`crate::ingest::tdms`] and [`crate::ingest::mdf4`]).
    pub axle_serial: Option<String>,
    /// What the reader noticed and did not refuse, one sentence each (e.g. a map serial that
    /// differs from the file's); the commands print them.
    pub warnings: Vec<String>,
}

enum Source {
    Wav(WavSource),
    Csv(CsvSource),
    Tdms(TdmsSource),
    Uff(UffSource),
    Mdf4(Mdf4Source),
}

/// Block-wise reader of a recording: samples come out in physical units, one `Vec` per channel.
pub struct RecordingReader {
    info: RecordingInfo,
    source: Source,
    frames_read: u64,
    /// Channels computed from the time rather than read (after the file's own, in `info`).
    computed: Vec<ComputedChannel>,
}

/// A channel's samples as a function of the time from the start, s.
pub type ChannelFn = Box<dyn Fn(f64) -> f64 + Send>;

struct ComputedChannel {
    f: ChannelFn,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Format {
    Wav,
    Csv { gz: bool },
    Tdms,
    Uff,
    Mdf4,
}

/// The recording formats by file-name ending (lowercase), the one list the readers, the folder
/// scans and the messages use.
const FORMATS: [(&str, Format); 9] = [
    (".wav", Format::Wav),
    (".csv", Format::Csv { gz: false }),
    (".csv.gz", Format::Csv { gz: true }),
    (".tdms", Format::Tdms),
    (".uff", Format::Uff),
    (".unv", Format::Uff),
    (".uf", Format::Uff),
    (".mf4", Format::Mdf4),
    (".mdf", Format::Mdf4),
];

/// The endings of [`FORMATS`], for messages: `.wav, .csv, …`.
pub(crate) fn recording_endings() -> String {
    FORMATS.map(|(e, _)| e).join(", ")
}

/// True when `file_name` ends in a recording format's ending (any case).
pub fn is_recording_file_name(file_name: &str) -> bool {
    format_of_name(file_name).is_some()
}

/// True when a file of this name may state its own start time and axle serial (TDMS, MDF4), so
/// that opening it can tell what its map does not.
pub fn states_own_metadata(path: &Path) -> bool {
    matches!(format_of(path), Ok(Format::Tdms | Format::Mdf4))
}

/// Whether the format of `path` names no channel kinds or units itself (WAV, CSV), so that its
/// layout comes from a sidecar map (or is assumed when there is none).
pub fn layout_needs_sidecar(path: &Path) -> bool {
    matches!(format_of(path), Ok(Format::Wav | Format::Csv { .. }))
}

fn format_of_name(file_name: &str) -> Option<Format> {
    let name = file_name.to_ascii_lowercase();
    FORMATS
        .into_iter()
        .find(|(ending, _)| name.ends_with(ending))
        .map(|(_, f)| f)
}

fn format_of(path: &Path) -> Result<Format> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    format_of_name(&name).ok_or_else(|| Error::InvalidArgument {
        name: "recording file extension".to_string(),
        value: path.display().to_string(),
        allowed: recording_endings(),
    })
}

/// Sample rates a bench recording can have, Hz: a file (or a given rate) outside is refused
/// (docs/recordings.md). 100 Hz resolves the first mesh order of a slow axle; 1 MHz is above
/// any vibration or acoustic acquisition.
pub const SAMPLE_RATE_RANGE_HZ: (f64, f64) = (100.0, 1e6);

/// A sample rate stated outside the file, with where it comes from.
struct GivenRate {
    hz: f64,
    source: String,
}

/// Where a map came from, for messages.
fn map_source(layout: &LayoutSource) -> String {
    match layout {
        LayoutSource::Sidecar(p) => format!("the sidecar {}", p.display()),
        LayoutSource::Explicit(p) => format!("the channel map {}", p.display()),
        _ => "the channel map".to_string(),
    }
}

/// Rate given by the caller or the map, after checking it; the two must agree when both are given.
fn given_rate(
    path: &Path,
    opts: &ReadOptions,
    map: &ChannelMap,
    layout: &LayoutSource,
) -> Result<Option<GivenRate>> {
    let from_map = map.sample_rate_hz.map(|hz| GivenRate {
        hz,
        source: format!("`sample_rate_hz` of {}", map_source(layout)),
    });
    let Some(r) = opts.rate_hz else {
        return Ok(from_map);
    };
    if !(r.is_finite() && r > 0.0) {
        return Err(Error::InvalidArgument {
            name: "rate_hz".to_string(),
            value: crate::error::fmt_num(r),
            allowed: "a finite sample rate > 0 Hz".to_string(),
        });
    }
    let given = GivenRate {
        hz: r,
        source: "the rate given (--rate-hz)".to_string(),
    };
    if let Some(m) = &from_map {
        check_rate(path, (m.hz, &m.source), 0.0, &given)?;
    }
    Ok(Some(given))
}

/// Checks a given rate against a stated one (`own_hz` from `own_source`, known to within
/// `own_rel_tol`).
fn check_rate(
    path: &Path,
    (own_hz, own_source): (f64, &str),
    own_rel_tol: f64,
    given: &GivenRate,
) -> Result<()> {
    let rel_tol = own_rel_tol + RATE_REL_TOL;
    if (given.hz - own_hz).abs() > rel_tol * own_hz {
        return Err(Error::Ingest(IngestError::SampleRateMismatch {
            path: path.to_path_buf(),
            expected_hz: given.hz,
            expected_source: given.source.clone(),
            actual_hz: own_hz,
            actual_source: own_source.to_string(),
            rel_tol,
        }));
    }
    Ok(())
}

/// `rate_hz` (from `source`) if it lies in [`SAMPLE_RATE_RANGE_HZ`].
///
/// # Errors
/// [`IngestError::SampleRateOutOfRange`] naming the rate and its source.
fn plausible_rate(path: &Path, rate_hz: f64, source: &str) -> Result<f64> {
    let (min_hz, max_hz) = SAMPLE_RATE_RANGE_HZ;
    if rate_hz.is_finite() && (min_hz..=max_hz).contains(&rate_hz) {
        Ok(rate_hz)
    } else {
        Err(Error::Ingest(IngestError::SampleRateOutOfRange {
            path: path.to_path_buf(),
            rate_hz,
            source_of_rate: source.to_string(),
            min_hz,
            max_hz,
        }))
    }
}

impl RecordingReader {
    /// Opens `path` (`.wav`, `.csv`, `.csv.gz`, `.tdms`, `.uff`/`.unv`/`.uf`, `.mf4`/`.mdf`), finds its channel map and sample rate, and reads
    /// the header (for a CSV with `time_s`, also the first 1024 rows to measure the time step).
    ///
    /// # Errors
    /// Any [`Error`] variant about the file, its map or its rate; see the format modules.
    pub fn open(path: &Path, opts: &ReadOptions) -> Result<Self> {
        let format = format_of(path)?;
        // A FIFO would block the reader, a directory fail with a vaguer message.
        crate::files::check_regular_file(path, "recording")?;
        match format {
            Format::Wav => Self::from_wav(WavSource::open(path)?, path, opts),
            Format::Csv { gz } => Self::from_csv(CsvSource::open(path, gz)?, path, opts),
            Format::Tdms | Format::Uff | Format::Mdf4 => {
                let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
                Self::from_reader(file, path, opts)
            }
        }
    }

    /// As [`RecordingReader::open`], over bytes from any seekable source (a file, an
    /// `io::Cursor`); `name` gives the format by its extension, names the source in messages, and
    /// locates a sidecar `<stem>.toml` beside it when one exists on disk.
    ///
    /// # Errors
    /// As [`RecordingReader::open`].
    pub fn from_reader(
        source: impl Read + Seek + Send + 'static,
        name: &Path,
        opts: &ReadOptions,
    ) -> Result<Self> {
        let mut source: Box<dyn ReadSeek> = Box::new(source);
        let file_bytes = source
            .seek(SeekFrom::End(0))
            .and_then(|n| source.seek(SeekFrom::Start(0)).map(|_| n))
            .map_err(|e| Error::io(name, e))?;
        match format_of(name)? {
            Format::Wav => {
                let wav = WavSource::from_reader(source, file_bytes, name)?;
                Self::from_wav(wav, name, opts)
            }
            Format::Csv { gz } => Self::from_csv(
                CsvSource::from_reader(Box::new(source), file_bytes, name, gz)?,
                name,
                opts,
            ),
            Format::Tdms => Self::from_tdms(
                TdmsSource::from_reader(source, file_bytes, name)?,
                name,
                opts,
            ),
            Format::Uff => Self::from_uff(UffSource::from_reader(&mut source, name)?, name, opts),
            Format::Mdf4 => Self::from_mdf4(
                Mdf4Source::from_reader(source, file_bytes, name)?,
                name,
                opts,
            ),
        }
    }

    /// The rate of a file that states it per channel (`own_hz`, the file's `property`),
    /// checked against the given ones, else the given rate, else
    /// [`IngestError::ChannelRateMissing`] naming `property`; then checked to be plausible.
    fn stated_rate(
        path: &Path,
        own_hz: Option<f64>,
        opts: &ReadOptions,
        (map, layout): (&ChannelMap, &LayoutSource),
        property: &str,
    ) -> Result<f64> {
        let given = given_rate(path, opts, map, layout)?;
        let own_source = format!("the file's {property}");
        match (own_hz, given) {
            (Some(own), given) => {
                if let Some(g) = &given {
                    check_rate(path, (own, &own_source), 0.0, g)?;
                }
                plausible_rate(path, own, &own_source)
            }
            (None, Some(g)) => plausible_rate(path, g.hz, &g.source),
            (None, None) => Err(Error::Ingest(IngestError::ChannelRateMissing {
                path: path.to_path_buf(),
                channel: map
                    .channels
                    .first()
                    .map(|c| c.name.clone())
                    .unwrap_or_default(),
                property: property.to_string(),
            })),
        }
    }

    fn from_uff(mut uff: UffSource, path: &Path, opts: &ReadOptions) -> Result<Self> {
        let sel = select(path, opts.channel_map.as_deref(), uff.file_channels())?;
        let rate = Self::stated_rate(
            path,
            sel.file_rate_hz,
            opts,
            (&sel.map, &sel.layout),
            "abscissa increment",
        )?;
        uff.set_specs(&sel.map.channels, &sel.indices);
        Ok(RecordingReader {
            info: RecordingInfo {
                source: path.to_path_buf(),
                sample_rate_hz: rate,
                total_frames: Some(uff.total_frames()),
                channels: sel.map.channels,
                layout: sel.layout,
                start_time: sel.map.start_time,
                axle_serial: sel.map.axle_serial,
                warnings: Vec::new(),
            },
            source: Source::Uff(uff),
            frames_read: 0,
            computed: Vec::new(),
        })
    }

    fn from_tdms(mut tdms: TdmsSource, path: &Path, opts: &ReadOptions) -> Result<Self> {
        let sel = select(path, opts.channel_map.as_deref(), tdms.file_channels())?;
        let rate = Self::stated_rate(
            path,
            sel.file_rate_hz,
            opts,
            (&sel.map, &sel.layout),
            "wf_increment",
        )?;
        tdms.set_specs(&sel.map.channels, &sel.indices);
        let start_time = sel.map.start_time.clone().or_else(|| {
            sel.indices
                .first()
                .and_then(|&i| tdms.start_unix_s(i))
                .map(format_rfc3339)
        });
        let mut warnings = Vec::new();
        let axle_serial = serial::merge(sel.map.axle_serial, tdms.serial(), &mut warnings);
        Ok(RecordingReader {
            info: RecordingInfo {
                source: path.to_path_buf(),
                sample_rate_hz: rate,
                total_frames: Some(tdms.total_frames()),
                channels: sel.map.channels,
                layout: sel.layout,
                start_time,
                axle_serial,
                warnings,
            },
            source: Source::Tdms(tdms),
            frames_read: 0,
            computed: Vec::new(),
        })
    }

    fn from_mdf4(mut mdf: Mdf4Source, path: &Path, opts: &ReadOptions) -> Result<Self> {
        let sel = select(path, opts.channel_map.as_deref(), mdf.file_channels())?;
        let property = mdf.rate_property(sel.indices.first().copied().unwrap_or(0));
        let rate = Self::stated_rate(
            path,
            sel.file_rate_hz,
            opts,
            (&sel.map, &sel.layout),
            &property,
        )?;
        mdf.set_specs(&sel.map.channels, &sel.indices, rate)?;
        let start_time = sel.map.start_time.clone().or_else(|| {
            sel.indices
                .first()
                .and_then(|&i| mdf.start_unix_s(i))
                .map(format_rfc3339)
        });
        let mut warnings = Vec::new();
        let axle_serial = serial::merge(sel.map.axle_serial, mdf.serial(), &mut warnings);
        Ok(RecordingReader {
            info: RecordingInfo {
                source: path.to_path_buf(),
                sample_rate_hz: rate,
                total_frames: Some(mdf.total_frames()),
                channels: sel.map.channels,
                layout: sel.layout,
                start_time,
                axle_serial,
                warnings,
            },
            source: Source::Mdf4(mdf),
            frames_read: 0,
            computed: Vec::new(),
        })
    }

    fn from_wav(mut wav: WavSource, path: &Path, opts: &ReadOptions) -> Result<Self> {
        let explicit = opts.channel_map.as_deref();
        let (map, layout) = resolve(path, explicit, wav.channel_count(), None)?;
        if map.channels.len() != wav.channel_count() {
            return Err(Error::Ingest(IngestError::ChannelCountMismatch {
                path: path.to_path_buf(),
                expected: map.channels.len(),
                actual: wav.channel_count(),
            }));
        }
        let own = f64::from(wav.sample_rate_hz());
        if let Some(g) = given_rate(path, opts, &map, &layout)? {
            check_rate(path, (own, "the WAV header"), 0.0, &g)?;
        }
        plausible_rate(path, own, "the WAV header")?;
        wav.set_specs(&map.channels);
        let total_frames = Some(wav.total_frames());
        Ok(RecordingReader {
            info: RecordingInfo {
                source: path.to_path_buf(),
                sample_rate_hz: own,
                channels: map.channels,
                total_frames,
                layout,
                start_time: map.start_time,
                axle_serial: map.axle_serial,
                warnings: unstated_sensitivity_warnings(&map.unstated_sensitivity),
            },
            source: Source::Wav(wav),
            frames_read: 0,
            computed: Vec::new(),
        })
    }

    fn from_csv(mut csv: CsvSource, path: &Path, opts: &ReadOptions) -> Result<Self> {
        let explicit = opts.channel_map.as_deref();
        let names = csv.channel_names().to_vec();
        let (map, layout) = resolve(path, explicit, names.len(), Some(&names))?;
        csv.set_specs(&map.channels)?;
        let given = given_rate(path, opts, &map, &layout)?;
        let own_source = format!(
            "the `{}` column",
            csv.time_column_name().unwrap_or("time_s")
        );
        let own_source = own_source.as_str();
        let rate = match (csv.measure_rate()?, given) {
            (Some((own, rel_tol)), given) => {
                plausible_rate(path, own, own_source)?;
                match given {
                    Some(g) => {
                        check_rate(path, (own, own_source), rel_tol, &g)?;
                        // A given rate that agrees is exact where the printed times are not.
                        g.hz
                    }
                    None => own,
                }
            }
            (None, Some(g)) => plausible_rate(path, g.hz, &g.source)?,
            (None, None) => {
                return Err(Error::Ingest(IngestError::MissingSampleRate {
                    path: path.to_path_buf(),
                }));
            }
        };
        Ok(RecordingReader {
            info: RecordingInfo {
                source: path.to_path_buf(),
                sample_rate_hz: rate,
                channels: map.channels,
                total_frames: None,
                layout,
                start_time: map.start_time,
                axle_serial: map.axle_serial,
                warnings: unstated_sensitivity_warnings(&map.unstated_sensitivity),
            },
            source: Source::Csv(csv),
            frames_read: 0,
            computed: Vec::new(),
        })
    }

    /// Rate, channel descriptions, frame count (if known) and layout source.
    pub fn info(&self) -> &RecordingInfo {
        &self.info
    }

    /// Reads the rest of the file into a [`Recording`] (as [`read_recording`], after the caller
    /// has looked at [`Self::info`], e.g. to print its warnings).
    ///
    /// # Errors
    /// As [`RecordingReader::next_block`].
    pub fn into_recording(self) -> Result<Recording> {
        read_all(self)
    }

    /// Frames delivered so far.
    pub fn frames_read(&self) -> u64 {
        self.frames_read
    }

    /// Reads up to `max_frames` frames; `Ok(None)` at the end of the file.
    ///
    /// Returns one `Vec` per channel (in [`RecordingInfo::channels`] order), physical units.
    ///
    /// # Errors
    /// Errors of the format (truncation, non-finite or non-numeric samples, ragged rows, …).
    pub fn next_block(&mut self, max_frames: usize) -> Result<Option<Vec<Vec<f64>>>> {
        let cap = match self.info.total_frames {
            Some(total) => {
                max_frames.min(usize::try_from(total - self.frames_read).unwrap_or(max_frames))
            }
            None => max_frames.min(READ_BLOCK_FRAMES),
        };
        let mut out = vec![Vec::with_capacity(cap); self.info.channels.len()];
        let n = self.next_block_into(&mut out, max_frames)?;
        Ok(if n == 0 { None } else { Some(out) })
    }

    /// Appends up to `max_frames` frames to `out` (one `Vec` per channel); returns the number of
    /// frames appended, 0 at the end of the file. The allocation-free twin of [`Self::next_block`].
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] if `out.len()` differs from the channel count; else as `next_block`.
    pub fn next_block_into(&mut self, out: &mut [Vec<f64>], max_frames: usize) -> Result<usize> {
        if out.len() != self.info.channels.len() {
            return Err(Error::InvalidArgument {
                name: "out (channel buffers)".to_string(),
                value: out.len().to_string(),
                allowed: format!("{} buffers, one per channel", self.info.channels.len()),
            });
        }
        let (own, extra) = out.split_at_mut(out.len() - self.computed.len());
        let n = match &mut self.source {
            Source::Wav(w) => w.read_into(own, max_frames)?,
            Source::Csv(c) => c.read_into(own, max_frames)?,
            Source::Tdms(t) => t.read_into(own, max_frames)?,
            Source::Uff(u) => u.read_into(own, max_frames)?,
            Source::Mdf4(m) => m.read_into(own, max_frames)?,
        };
        let fs = self.info.sample_rate_hz;
        for (c, v) in self.computed.iter().zip(extra) {
            let i0 = self.frames_read;
            v.extend((0..n as u64).map(|i| (c.f)((i0 + i) as f64 / fs)));
        }
        self.frames_read += n as u64;
        Ok(n)
    }

    /// Adds a channel computed from the time from the start (s), after the file's own channels:
    /// e.g. a stated torque schedule for a recording without a torque channel. Its samples are
    /// those a whole-file read with the channel pushed afterwards would hold, `f(i / fs)`.
    pub fn add_computed_channel(&mut self, spec: ChannelSpec, f: ChannelFn) {
        self.info.channels.push(spec);
        self.computed.push(ComputedChannel { f });
    }
}

/// Reads a whole recording (`.wav`, `.csv`, `.csv.gz`, `.tdms`, `.uff`/`.unv`/`.uf`, `.mf4`/`.mdf`) into physical units.
///
/// The channel map is `opts.channel_map`, else the sidecar `<stem>.toml`, else an assumed layout
/// (see [`super::channel_map`]); [`Recording::layout`] says which.
///
/// # Errors
/// As [`RecordingReader::open`] and [`RecordingReader::next_block`].
pub fn read_recording(path: &Path, opts: &ReadOptions) -> Result<Recording> {
    read_all(RecordingReader::open(path, opts)?)
}

/// Reads a whole recording from any seekable byte source; see [`RecordingReader::from_reader`].
///
/// # Errors
/// As [`RecordingReader::from_reader`] and [`RecordingReader::next_block`].
pub fn read_recording_from(
    source: impl Read + Seek + Send + 'static,
    name: &Path,
    opts: &ReadOptions,
) -> Result<Recording> {
    read_all(RecordingReader::from_reader(source, name, opts)?)
}

fn read_all(mut reader: RecordingReader) -> Result<Recording> {
    let reserve = reader
        .info
        .total_frames
        .and_then(|t| usize::try_from(t).ok())
        .unwrap_or(0);
    let mut data: Vec<Vec<f64>> = (0..reader.info.channels.len())
        .map(|_| Vec::with_capacity(reserve))
        .collect();
    while reader.next_block_into(&mut data, READ_BLOCK_FRAMES)? > 0 {}
    let info = reader.info;
    Ok(Recording {
        source: info.source,
        sample_rate_hz: info.sample_rate_hz,
        start_time: info.start_time,
        axle_serial: info.axle_serial,
        layout: info.layout,
        channels: info
            .channels
            .into_iter()
            .zip(data)
            .map(|(spec, samples)| Channel { spec, samples })
            .collect(),
    })
}

impl Recording {
    /// Number of frames (samples per channel).
    pub fn frames(&self) -> usize {
        self.channels.first().map_or(0, |c| c.samples.len())
    }

    /// Duration in s (frames / sample rate).
    pub fn duration_s(&self) -> f64 {
        if self.sample_rate_hz > 0.0 {
            self.frames() as f64 / self.sample_rate_hz
        } else {
            0.0
        }
    }

    /// The channel called `name`, else the channel whose role the model calls `name` (a map's
    /// `role = "pinion_bearing"` answers to `acc_pinion`).
    pub fn channel(&self, name: &str) -> Option<&Channel> {
        self.channels
            .iter()
            .find(|c| c.spec.name == name)
            .or_else(|| self.channels.iter().find(|c| c.spec.model_name() == name))
    }

    /// The input torque channel (see [`super::input_torque_index`]).
    pub fn input_torque(&self) -> Option<&Channel> {
        let specs: Vec<ChannelSpec> = self.channels.iter().map(|c| c.spec.clone()).collect();
        super::input_torque_index(&specs).map(|i| &self.channels[i])
    }

    /// The first channel of `kind` in file order.
    pub fn first_of_kind(&self, kind: ChannelKind) -> Option<&Channel> {
        self.channels.iter().find(|c| c.spec.kind == kind)
    }

    /// All channels of `kind`, in file order.
    pub fn channels_of_kind(&self, kind: ChannelKind) -> impl Iterator<Item = &Channel> {
        self.channels.iter().filter(move |c| c.spec.kind == kind)
    }

    /// The channel map that describes this recording (e.g. to write as a sidecar), with its rate in Hz.
    pub fn channel_map(&self) -> ChannelMap {
        ChannelMap {
            channels: self.channels.iter().map(|c| c.spec.clone()).collect(),
            sample_rate_hz: Some(self.sample_rate_hz),
            start_time: self.start_time.clone(),
            axle_serial: self.axle_serial.clone(),
            unstated_sensitivity: Vec::new(),
        }
    }

    /// Checks that the recording can be written: ≥ 1 channel, equal lengths, rate finite > 0.
    pub(crate) fn check_writable(&self, path: &Path) -> Result<()> {
        if self.channels.is_empty() {
            return Err(Error::Ingest(IngestError::ZeroChannels {
                path: path.to_path_buf(),
            }));
        }
        if !(self.sample_rate_hz.is_finite() && self.sample_rate_hz > 0.0) {
            return Err(Error::InvalidArgument {
                name: "sample_rate_hz".to_string(),
                value: self.sample_rate_hz.to_string(),
                allowed: "a finite rate > 0 Hz".to_string(),
            });
        }
        let frames = self.frames();
        for c in &self.channels {
            if c.samples.len() != frames {
                return Err(Error::InvalidArgument {
                    name: format!("length of channel `{}`", c.spec.name),
                    value: c.samples.len().to_string(),
                    allowed: format!("{frames} samples, as the first channel"),
                });
            }
        }
        Ok(())
    }
}

/// What a WAV or CSV reader says of map channels without a `sensitivity` (their samples are raw
/// units, e.g. volts or pC; TDMS, UFF and MDF4 files hold engineering units and are not warned).
fn unstated_sensitivity_warnings(names: &[String]) -> Vec<String> {
    if names.is_empty() {
        return Vec::new();
    }
    vec![format!(
        "the channel map states no sensitivity for {}: their values are read as recorded \
         (sensitivity 1); give `sensitivity` (raw units per physical unit) where the file holds raw units",
        names
            .iter()
            .map(|n| format!("`{n}`"))
            .collect::<Vec<_>>()
            .join(", ")
    )]
}
