//! Finding recordings in a folder: which files are recordings, when each was recorded (sidecar
//! `start_time`, else the start time a TDMS or MDF4 file states, else the file's modification
//! time), which axle it belongs to (sidecar `axle_serial`, else the serial a TDMS or MDF4 file
//! states, else a file-name pattern), its content hash (its identity in the history), and
//! whether it is complete enough to read (a file still being written is left alone).

use crate::error::MonitorError;
use std::collections::HashMap;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use sha2::{Digest, Sha256};

use crate::error::{Error, Result};
pub use crate::ingest::time::{format_rfc3339, parse_rfc3339};
use crate::ingest::{ChannelMap, ReadOptions, RecordingReader};

/// Where a recording's time came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeSource {
    /// The sidecar's `start_time`.
    Sidecar,
    /// The start time the file states (TDMS `wf_start_time`, MDF4 header start time).
    FileMetadata,
    /// The recording file's modification time.
    FileTime,
}

impl TimeSource {
    /// `sidecar`, `file_metadata` or `file_time`, as stored in the history.
    pub fn as_str(self) -> &'static str {
        match self {
            TimeSource::Sidecar => "sidecar",
            TimeSource::FileMetadata => "file_metadata",
            TimeSource::FileTime => "file_time",
        }
    }
}

/// Where a recording's axle serial came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SerialSource {
    /// The sidecar's `axle_serial`.
    Sidecar,
    /// The serial the file states (a TDMS root property, the MDF4 header comment).
    FileMetadata,
    /// The file name, through the serial pattern.
    FileName,
    /// None of these: the recording is filed under [`UNKNOWN_SERIAL`].
    Unknown,
}

impl SerialSource {
    /// `sidecar`, `file_metadata`, `file_name` or `unknown`, as stored in the history.
    pub fn as_str(self) -> &'static str {
        match self {
            SerialSource::Sidecar => "sidecar",
            SerialSource::FileMetadata => "file_metadata",
            SerialSource::FileName => "file_name",
            SerialSource::Unknown => "unknown",
        }
    }
}

/// The axle serial of recordings that name none (no sidecar serial, no pattern match).
pub const UNKNOWN_SERIAL: &str = "unknown";

/// A recording found in the folder, before it is read.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    /// The recording file.
    pub path: PathBuf,
    /// Its sidecar `<stem>.toml`, when present.
    pub sidecar: Option<PathBuf>,
    /// Recording start, s since 1970-01-01T00:00:00Z.
    pub recorded_at_unix_s: f64,
    /// Recording start, RFC 3339 in UTC.
    pub recorded_at: String,
    /// Where the time came from.
    pub time_source: TimeSource,
    /// Axle serial ([`UNKNOWN_SERIAL`] when none is known).
    pub serial: String,
    /// Where the serial came from.
    pub serial_source: SerialSource,
    /// Size of the recording file, bytes.
    pub size_bytes: u64,
}

/// True for a recording's file name: one of the formats the readers know (`.wav`, `.csv`,
/// `.csv.gz`, `.tdms`, …), not hidden, and not a data set's `manifest.csv`.
pub fn is_recording_name(name: &str) -> bool {
    let n = name.to_ascii_lowercase();
    !n.starts_with('.') && n != "manifest.csv" && crate::ingest::is_recording_file_name(&n)
}

/// The recordings of `dir`, sorted by path; with `recursive`, also those of its sub-folders
/// (hidden folders and symlinked folders are not entered, so a link loop cannot recurse).
///
/// # Errors
/// [`Error::Io`] when a folder cannot be listed.
pub fn list_recordings(dir: &Path, recursive: bool) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let mut folders = vec![dir.to_path_buf()];
    while let Some(folder) = folders.pop() {
        for e in std::fs::read_dir(&folder).map_err(|e| Error::io(&folder, e))? {
            let e = e.map_err(|e| Error::io(&folder, e))?;
            let p = e.path();
            let name = e.file_name().to_string_lossy().into_owned();
            let real_dir = e.file_type().is_ok_and(|t| t.is_dir());
            if recursive && real_dir && !name.starts_with('.') {
                folders.push(p);
            } else if is_recording_name(&name) && p.is_file() {
                out.push(p);
            }
        }
    }
    out.sort();
    Ok(out)
}

/// A file-name pattern that names the axle serial: literal text, `*` (any run of characters) and
/// exactly one `{serial}` (one or more characters, captured), matched against the whole file name.
/// E.g. `{serial}_*.wav` reads `AX-0042` from `AX-0042_run3.wav`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SerialPattern {
    text: String,
    tokens: Vec<Token>,
}

#[derive(Debug, Clone, PartialEq, Eq)]
enum Token {
    Lit(char),
    Any,
    Serial,
}

impl SerialPattern {
    /// Parses a pattern.
    ///
    /// # Errors
    /// [`MonitorError::SerialPattern`] when the pattern does not hold exactly one `{serial}`.
    pub fn parse(text: &str) -> Result<SerialPattern> {
        let bad = |got: String| {
            Error::Monitor(MonitorError::SerialPattern {
                pattern: text.to_string(),
                expected:
                    "text with `*` wildcards and exactly one `{serial}`, e.g. `{serial}_*.wav`"
                        .into(),
                got,
            })
        };
        let mut tokens = Vec::new();
        let mut rest = text;
        let mut serials = 0;
        while let Some(c) = rest.chars().next() {
            if let Some(r) = rest.strip_prefix("{serial}") {
                tokens.push(Token::Serial);
                serials += 1;
                rest = r;
            } else {
                tokens.push(if c == '*' { Token::Any } else { Token::Lit(c) });
                rest = &rest[c.len_utf8()..];
            }
        }
        if serials != 1 {
            return Err(bad(format!("{serials} `{{serial}}` placeholders")));
        }
        Ok(SerialPattern {
            text: text.to_string(),
            tokens,
        })
    }

    /// The pattern as written.
    pub fn as_str(&self) -> &str {
        &self.text
    }

    /// The serial in `file_name`, or `None` when the name does not match.
    pub fn serial_of(&self, file_name: &str) -> Option<String> {
        let chars: Vec<char> = file_name.chars().collect();
        let mut capture = None;
        if match_from(&self.tokens, &chars, &mut capture) {
            capture.map(|(a, b)| chars[a..b].iter().collect())
        } else {
            None
        }
    }
}

/// Backtracking match of `tokens` against all of `s`; `capture` gets the `{serial}` span
/// (shortest first, so `{serial}_*` stops at the first `_`).
fn match_from(tokens: &[Token], s: &[char], capture: &mut Option<(usize, usize)>) -> bool {
    fn go(t: &[Token], s: &[char], pos: usize, cap: &mut Option<(usize, usize)>) -> bool {
        match t.first() {
            None => pos == s.len(),
            Some(Token::Lit(c)) => s.get(pos) == Some(c) && go(&t[1..], s, pos + 1, cap),
            Some(Token::Any) => (pos..=s.len()).any(|p| go(&t[1..], s, p, cap)),
            Some(Token::Serial) => {
                for end in pos + 1..=s.len() {
                    if go(&t[1..], s, end, cap) {
                        *cap = Some((pos, end));
                        return true;
                    }
                }
                false
            }
        }
    }
    go(tokens, s, 0, capture)
}

/// Describes a recording: its time, serial and size. The sidecar is read leniently here (an
/// unreadable sidecar gives the file time and no serial); reading the recording reports it. A
/// TDMS or MDF4 file is opened (its metadata walked) when the sidecar lacks the time or the
/// serial, since the file may state them; one that cannot be opened states none here.
///
/// # Errors
/// [`Error::Io`] when the file's metadata cannot be read.
pub fn describe(path: &Path, pattern: Option<&SerialPattern>) -> Result<Candidate> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    let side = ChannelMap::sidecar_path_for(path);
    let sidecar = side.is_file().then_some(side);
    let map = sidecar.as_deref().and_then(|s| ChannelMap::load(s).ok());
    let sidecar_time = map
        .as_ref()
        .and_then(|m| m.start_time.as_deref())
        .and_then(parse_rfc3339);
    let sidecar_serial = map
        .as_ref()
        .and_then(|m| m.axle_serial.clone())
        .filter(|s| !s.trim().is_empty());
    // The reader gives the map's time and serial first, so what it adds is the file's.
    let (file_time, file_serial) = match (&sidecar_time, &sidecar_serial) {
        (None, _) | (_, None) if crate::ingest::states_own_metadata(path) => {
            match RecordingReader::open(path, &ReadOptions::default()) {
                Ok(r) => (
                    r.info().start_time.as_deref().and_then(parse_rfc3339),
                    r.info().axle_serial.clone(),
                ),
                Err(_) => (None, None),
            }
        }
        _ => (None, None),
    };
    let (recorded_at_unix_s, time_source) = match (sidecar_time, file_time) {
        (Some(t), _) => (t, TimeSource::Sidecar),
        (None, Some(t)) => (t, TimeSource::FileMetadata),
        (None, None) => (
            meta.modified().ok().map_or(0.0, system_time_unix_s),
            TimeSource::FileTime,
        ),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let (serial, serial_source) = match (sidecar_serial, file_serial) {
        (Some(s), _) => (s, SerialSource::Sidecar),
        (None, Some(s)) => (s, SerialSource::FileMetadata),
        (None, None) => match pattern.and_then(|p| p.serial_of(&name)) {
            Some(s) => (s, SerialSource::FileName),
            None => (UNKNOWN_SERIAL.to_string(), SerialSource::Unknown),
        },
    };
    Ok(Candidate {
        path: path.to_path_buf(),
        sidecar,
        recorded_at_unix_s,
        recorded_at: format_rfc3339(recorded_at_unix_s),
        time_source,
        serial,
        serial_source,
        size_bytes: meta.len(),
    })
}

/// Sorts candidates into time order (ties by path).
pub fn sort_by_time(c: &mut [Candidate]) {
    c.sort_by(|a, b| {
        a.recorded_at_unix_s
            .total_cmp(&b.recorded_at_unix_s)
            .then_with(|| a.path.cmp(&b.path))
    });
}

/// The identity of a recording: SHA-256, hex, of a version tag, the recording's bytes and its
/// sidecar's bytes (a corrected sidecar changes the physical values, so it is a new recording).
///
/// # Errors
/// [`Error::Io`] naming the file that cannot be read.
pub fn content_hash(path: &Path, sidecar: Option<&Path>) -> Result<String> {
    let mut h = Sha256::new();
    h.update(b"axlediag-recording-v1\0");
    for (i, p) in std::iter::once(path).chain(sidecar).enumerate() {
        let mut f = std::fs::File::open(p).map_err(|e| Error::io(p, e))?;
        let len = f.metadata().map_err(|e| Error::io(p, e))?.len();
        h.update([i as u8]);
        h.update(len.to_le_bytes());
        let mut buf = vec![0u8; 1 << 16];
        loop {
            let n = f.read(&mut buf).map_err(|e| Error::io(p, e))?;
            if n == 0 {
                break;
            }
            h.update(&buf[..n]);
        }
    }
    let digest = h.finalize();
    Ok(digest.iter().map(|b| format!("{b:02x}")).collect())
}

/// [`content_hash`] of `path` and the sidecar beside it now, if there is one: after a read, the
/// same value as before it says the reader saw the bytes that were hashed (a file or sidecar that
/// vanished, appeared or changed in between gives another value or an error).
///
/// # Errors
/// [`Error::Io`] when a file cannot be read (a vanished file: `NotFound`).
pub fn content_hash_now(path: &Path) -> Result<String> {
    let side = ChannelMap::sidecar_path_for(path);
    content_hash(path, side.is_file().then_some(side.as_path()))
}

/// Whether an error says a file is not there (any more): it vanished, it is not unreadable.
pub fn is_vanished(e: &Error) -> bool {
    matches!(e, Error::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound)
}

/// Whether a WAV file holds all the bytes its header announces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WavCompleteness {
    /// Not a WAV file (CSV): only the file's stability tells.
    NotWav,
    /// RIFF and data chunk sizes agree with the file length.
    Complete,
    /// The header and the file length disagree (being written, or truncated).
    Incomplete {
        /// File length the header announces, bytes (0 when not yet known).
        declared_bytes: u64,
        /// File length now, bytes.
        file_bytes: u64,
    },
}

/// Compares a WAV's RIFF size and data chunk size with its length.
///
/// # Errors
/// [`Error::Io`] when the file cannot be read.
pub fn wav_completeness(path: &Path) -> Result<WavCompleteness> {
    let is_wav = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("wav"));
    if !is_wav {
        return Ok(WavCompleteness::NotWav);
    }
    let mut f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let file_bytes = f.metadata().map_err(|e| Error::io(path, e))?.len();
    let mut head = vec![0u8; 4096.min(file_bytes as usize)];
    f.read_exact(&mut head).map_err(|e| Error::io(path, e))?;
    let incomplete = |declared_bytes| WavCompleteness::Incomplete {
        declared_bytes,
        file_bytes,
    };
    if head.len() < 12 || &head[0..4] != b"RIFF" || &head[8..12] != b"WAVE" {
        // Not a RIFF file at all: reading it reports why; nothing to wait for.
        return Ok(if head.len() < 12 {
            incomplete(0)
        } else {
            WavCompleteness::Complete
        });
    }
    let riff_total = u64::from(u32::from_le_bytes([head[4], head[5], head[6], head[7]])) + 8;
    let mut pos = 12usize;
    while pos + 8 <= head.len() {
        let id = &head[pos..pos + 4];
        let size = u64::from(u32::from_le_bytes([
            head[pos + 4],
            head[pos + 5],
            head[pos + 6],
            head[pos + 7],
        ]));
        if id == b"data" {
            let declared = (pos as u64 + 8 + size).max(riff_total);
            let padded = declared + (size & 1);
            return Ok(
                if size == 0 || (file_bytes != declared && file_bytes != padded) {
                    incomplete(declared)
                } else {
                    WavCompleteness::Complete
                },
            );
        }
        pos += 8 + size as usize + (size as usize & 1);
    }
    Ok(incomplete(riff_total))
}

/// Whether a plain CSV file ends in a line break (a writer between two writes usually leaves a
/// line cut short). `None` for other files (a `.csv.gz` included: its end is inside the stream).
///
/// # Errors
/// [`Error::Io`] when the file cannot be read.
pub fn csv_ends_in_newline(path: &Path) -> Result<Option<bool>> {
    let is_csv = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("csv"));
    if !is_csv {
        return Ok(None);
    }
    let mut f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let len = f.metadata().map_err(|e| Error::io(path, e))?.len();
    if len == 0 {
        return Ok(Some(false));
    }
    f.seek(SeekFrom::Start(len - 1))
        .map_err(|e| Error::io(path, e))?;
    let mut last = [0u8; 1];
    f.read_exact(&mut last).map_err(|e| Error::io(path, e))?;
    Ok(Some(last[0] == b'\n'))
}

/// What the readiness check saw of a file (and its sidecar).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Observation {
    size: u64,
    mtime: Option<SystemTime>,
    sidecar: Option<(u64, Option<SystemTime>)>,
    wav: WavCompleteness,
    /// Plain CSV: whether its last line is finished.
    csv_newline: Option<bool>,
}

fn observe(path: &Path) -> Result<Observation> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    let side = ChannelMap::sidecar_path_for(path);
    let sidecar = std::fs::metadata(&side)
        .ok()
        .filter(std::fs::Metadata::is_file)
        .map(|m| (m.len(), m.modified().ok()));
    Ok(Observation {
        size: meta.len(),
        mtime: meta.modified().ok(),
        sidecar,
        wav: wav_completeness(path)?,
        csv_newline: csv_ends_in_newline(path)?,
    })
}

/// Whether a file may be read now.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Readiness {
    /// Read it.
    Ready,
    /// Leave it for now; the reason says why (for the log).
    Wait(String),
}

/// When a file counts as complete: how long it must stay unchanged, and, watching, what its format
/// must show.
///
/// | field | default | purpose |
/// |---|---|---|
/// | `settle` | 2 s | a file (and its sidecar) is read only once its size and modification time have stayed the same this long |
/// | `stale` | 60 s | watching: a file its format shows unfinished (a WAV whose header announces more or fewer bytes than it holds, a CSV whose last line has no line break) or a WAV or CSV still without its sidecar waits until it is complete, or unchanged this long (then it is read as it is: a truncated file is reported, a file without sidecar gets the assumed layout) |
/// | `watching` | false | one batch over a closed folder reads every file once it has settled |
/// | `sidecar_expected` | true | watching: a WAV or CSV waits for its sidecar (false when every file's layout comes from elsewhere, `--channels`) |
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SettleOptions {
    /// Time a file must stay unchanged before it is read.
    pub settle: Duration,
    /// Watching: time an unfinished file must stay unchanged before it is read anyway.
    pub stale: Duration,
    /// Whether the folder is being watched (files may still be arriving).
    pub watching: bool,
    /// Watching: whether a WAV or CSV without a sidecar waits for one.
    pub sidecar_expected: bool,
}

impl Default for SettleOptions {
    fn default() -> Self {
        SettleOptions {
            settle: Duration::from_secs(2),
            stale: Duration::from_secs(60),
            watching: false,
            sidecar_expected: true,
        }
    }
}

/// Tracks files between looks at the folder to tell finished files from ones being written.
#[derive(Debug, Default)]
pub struct Settler {
    seen: HashMap<PathBuf, (Observation, Instant)>,
}

impl Settler {
    /// A tracker with no history.
    pub fn new() -> Settler {
        Settler::default()
    }

    /// Looks at `path` now and says whether it may be read.
    ///
    /// # Errors
    /// [`Error::Io`] when the file vanished or cannot be read.
    pub fn check(&mut self, path: &Path, opts: &SettleOptions) -> Result<Readiness> {
        let obs = observe(path)?;
        let now = Instant::now();
        let since = match self.seen.get(path) {
            Some((prev, t)) if *prev == obs => *t,
            _ => {
                self.seen.insert(path.to_path_buf(), (obs, now));
                now
            }
        };
        let unchanged_for = now.duration_since(since).max(mtime_age(&obs));
        if unchanged_for < opts.settle {
            return Ok(Readiness::Wait(format!(
                "still changing (unchanged for {:.1} s, waiting for {:.1} s)",
                unchanged_for.as_secs_f64(),
                opts.settle.as_secs_f64()
            )));
        }
        if !opts.watching || unchanged_for >= opts.stale {
            return Ok(Readiness::Ready);
        }
        let stale_s = opts.stale.as_secs_f64();
        if let WavCompleteness::Incomplete {
            declared_bytes,
            file_bytes,
        } = obs.wav
        {
            return Ok(Readiness::Wait(format!(
                "incomplete WAV: the header announces {declared_bytes} bytes, the file has {file_bytes}; \
                 read when complete or unchanged for {stale_s:.0} s"
            )));
        }
        if obs.csv_newline == Some(false) {
            return Ok(Readiness::Wait(format!(
                "incomplete CSV: the last line has no line break; read when it has or unchanged for {stale_s:.0} s"
            )));
        }
        if opts.sidecar_expected
            && obs.sidecar.is_none()
            && crate::ingest::layout_needs_sidecar(path)
        {
            return Ok(Readiness::Wait(format!(
                "no sidecar {} yet; read when it arrives, or unchanged for {stale_s:.0} s with the assumed layout",
                ChannelMap::sidecar_path_for(path)
                    .file_name()
                    .map_or(String::new(), |n| n.to_string_lossy().into_owned())
            )));
        }
        Ok(Readiness::Ready)
    }

    /// Forgets a file (after it was read).
    pub fn forget(&mut self, path: &Path) {
        self.seen.remove(path);
    }
}

/// Time since the newest modification of the file or its sidecar (zero for a future time).
fn mtime_age(o: &Observation) -> Duration {
    let newest = [o.mtime, o.sidecar.and_then(|s| s.1)]
        .into_iter()
        .flatten()
        .max();
    match newest {
        Some(t) => SystemTime::now()
            .duration_since(t)
            .unwrap_or(Duration::ZERO),
        None => Duration::ZERO,
    }
}

/// Seconds since the Unix epoch of a system time (negative before 1970).
pub fn system_time_unix_s(t: SystemTime) -> f64 {
    match t.duration_since(UNIX_EPOCH) {
        Ok(d) => d.as_secs_f64(),
        Err(e) => -e.duration().as_secs_f64(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn serial_pattern_captures_the_shortest_serial() -> Result<()> {
        let p = SerialPattern::parse("{serial}_*.wav")?;
        assert_eq!(p.serial_of("AX-0042_run_3.wav").as_deref(), Some("AX-0042"));
        assert_eq!(p.serial_of("AX-0042.wav"), None);
        let q = SerialPattern::parse("run*-{serial}.csv")?;
        assert_eq!(q.serial_of("run12-S7.csv").as_deref(), Some("S7"));
        assert!(SerialPattern::parse("no placeholder").is_err());
        assert!(SerialPattern::parse("{serial}{serial}").is_err());
        Ok(())
    }

    #[test]
    fn recording_names_exclude_manifest_and_sidecars() {
        assert!(is_recording_name("a.wav"));
        assert!(is_recording_name("A.WAV"));
        assert!(is_recording_name("b.csv.gz"));
        assert!(is_recording_name("bench_run.TDMS"));
        assert!(!is_recording_name("manifest.csv"));
        assert!(!is_recording_name("a.toml"));
        assert!(!is_recording_name("a.truth.json"));
        assert!(!is_recording_name(".partial.wav"));
    }
}
