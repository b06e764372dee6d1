//! CSV files (`.csv`, `.csv.gz`): block-wise reading and [`write_csv`].
//!
//! The first line is a header of channel names; the delimiter (`,`, `;` or tab) is the one that
//! occurs most in it. With `;` or tab, decimal commas (`1,5`) are accepted. An optional time
//! column (any position; `time_s`, `time`, `t`, `Time [s]`, `time_ms`, `Time [ms]`, …:
//! [`TIME_COLUMNS`]) gives the rate: `1 / median(dt)` over the first 1024 steps, and every
//! step must agree with that median within 1e-6 relative plus the print resolution of the two
//! time cells. Without `time_s`, the rate comes from `--rate` or the map's `sample_rate_hz`.
//! Stored values are raw units: `physical = raw / sensitivity` (`full_scale` does not apply).
//!
//! A `.csv.gz` is inflated as it is read, never whole. What it may inflate to is bounded
//! ([`gzip_limit_bytes`]): [`GZIP_ALLOWANCE_BYTES`] plus [`GZIP_MAX_RATIO`] × the compressed
//! size. Numeric CSV deflates by 2–10×; a file that inflates past the bound (a "gzip bomb", e.g.
//! 4 MB expanding to 1.5 GB of text) is refused with [`IngestError::DecompressedTooLarge`].

use super::{ChannelSpec, Recording};
use crate::error::IngestError;
use crate::error::{Error, Result};
use std::collections::{HashSet, VecDeque};
use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Cursor, Read, Write};
use std::path::{Path, PathBuf};

/// Name of the time column `write_csv` writes, in s.
pub const TIME_COLUMN: &str = "time_s";

/// Header names read as the time column (compared ignoring case and spaces), with the factor to
/// seconds: what DAQ exports commonly write.
pub const TIME_COLUMNS: [(&str, f64); 12] = [
    ("time_s", 1.0),
    ("time", 1.0),
    ("t", 1.0),
    ("time[s]", 1.0),
    ("time(s)", 1.0),
    ("time/s", 1.0),
    ("t[s]", 1.0),
    ("zeit[s]", 1.0),
    ("time_ms", 1e-3),
    ("time[ms]", 1e-3),
    ("time(ms)", 1e-3),
    ("t[ms]", 1e-3),
];

/// The factor to seconds when `name` is a time column's name ([`TIME_COLUMNS`]).
pub fn time_column_scale(name: &str) -> Option<f64> {
    let key: String = name
        .chars()
        .filter(|c| !c.is_whitespace())
        .flat_map(char::to_lowercase)
        .collect();
    TIME_COLUMNS.iter().find(|(n, _)| *n == key).map(|t| t.1)
}

/// Time steps used to measure the median step.
const RATE_PROBE_STEPS: usize = 1024;

/// Relative tolerance of each time step against the median step.
const DT_REL_TOL: f64 = 1e-6;

/// Decompressed bytes every `.csv.gz` may inflate to regardless of its size (64 MiB).
pub const GZIP_ALLOWANCE_BYTES: u64 = 64 << 20;
/// Decompressed bytes a `.csv.gz` may inflate to per compressed byte, beyond the allowance.
pub const GZIP_MAX_RATIO: u64 = 100;

/// The most a `.csv.gz` of `compressed_bytes` may inflate to:
/// [`GZIP_ALLOWANCE_BYTES`] + [`GZIP_MAX_RATIO`] × `compressed_bytes`.
pub fn gzip_limit_bytes(compressed_bytes: u64) -> u64 {
    GZIP_ALLOWANCE_BYTES.saturating_add(GZIP_MAX_RATIO.saturating_mul(compressed_bytes))
}

/// The error a [`LimitedRead`] returns once its limit is passed (carried inside an
/// `io::Error`, turned back into [`IngestError::DecompressedTooLarge`] by [`csv_err`]).
#[derive(Debug)]
struct InflateLimit {
    limit_bytes: u64,
    read_bytes: u64,
}

impl std::fmt::Display for InflateLimit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "inflated past {} bytes ({} read)",
            self.limit_bytes, self.read_bytes
        )
    }
}

impl std::error::Error for InflateLimit {}

/// A reader that fails once more than `limit_bytes` came through it.
struct LimitedRead<R> {
    inner: R,
    limit_bytes: u64,
    read_bytes: u64,
}

impl<R: Read> Read for LimitedRead<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.read_bytes += n as u64;
        if self.read_bytes > self.limit_bytes {
            return Err(std::io::Error::other(InflateLimit {
                limit_bytes: self.limit_bytes,
                read_bytes: self.read_bytes,
            }));
        }
        Ok(n)
    }
}

/// The file error of an I/O failure, or [`IngestError::DecompressedTooLarge`] when it is a
/// [`LimitedRead`]'s.
fn io_error(path: &Path, source: std::io::Error) -> Error {
    if let Some(l) = source
        .get_ref()
        .and_then(|e| e.downcast_ref::<InflateLimit>())
    {
        return Error::Ingest(IngestError::DecompressedTooLarge {
            path: path.to_path_buf(),
            limit_bytes: l.limit_bytes,
            read_bytes: l.read_bytes,
        });
    }
    Error::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| io_error(path, source)
}

/// Resolution (one unit in the last printed digit) of a decimal number's text.
fn print_resolution(text: &str) -> f64 {
    let (mantissa, exp) = match text.find(['e', 'E']) {
        Some(i) => (&text[..i], text[i + 1..].parse::<i32>().unwrap_or(0)),
        None => (text, 0),
    };
    let decimals = mantissa
        .find(['.', ','])
        .map_or(0, |i| mantissa.len() - i - 1) as i32;
    10f64.powi(exp - decimals)
}

/// One parsed data row.
struct Row {
    line: u64,
    values: Vec<f64>,
    time: Option<(f64, f64)>,
}

/// An open CSV file delivering physical samples block by block.
pub(crate) struct CsvSource {
    path: PathBuf,
    reader: ::csv::Reader<Box<dyn Read>>,
    record: ::csv::ByteRecord,
    header: Vec<String>,
    names: Vec<String>,
    time_col: Option<usize>,
    /// Factor from the time column's unit to s.
    time_scale: f64,
    /// For each output channel, its field index.
    columns: Vec<usize>,
    gains: Vec<f64>,
    decimal_comma: bool,
    pending: VecDeque<Row>,
    dt_ref: Option<f64>,
    prev_time: Option<(f64, f64)>,
    frame: u64,
}

impl CsvSource {
    /// Opens the file, detects the delimiter and reads the header.
    pub(crate) fn open(path: &Path, gz: bool) -> Result<Self> {
        let file = File::open(path).map_err(io_err(path))?;
        let bytes = file.metadata().map_err(io_err(path))?.len();
        Self::from_reader(Box::new(file), bytes, path, gz)
    }

    /// As [`Self::open`], over any byte source of `bytes` bytes (gzip-compressed when `gz`: then
    /// inflated to at most [`gzip_limit_bytes`]`(bytes)`); `path` names it in messages.
    pub(crate) fn from_reader(
        source: Box<dyn Read>,
        bytes: u64,
        path: &Path,
        gz: bool,
    ) -> Result<Self> {
        let raw: Box<dyn Read> = if gz {
            Box::new(LimitedRead {
                inner: flate2::read::MultiGzDecoder::new(BufReader::new(source)),
                limit_bytes: gzip_limit_bytes(bytes),
                read_bytes: 0,
            })
        } else {
            source
        };
        let mut buffered = BufReader::with_capacity(1 << 16, raw);
        let mut first = Vec::new();
        buffered
            .read_until(b'\n', &mut first)
            .map_err(io_err(path))?;
        if first.starts_with(&[0xEF, 0xBB, 0xBF]) {
            first.drain(..3);
        }
        if first.iter().all(u8::is_ascii_whitespace) {
            return Err(Error::Ingest(IngestError::CsvFormat {
                path: path.to_path_buf(),
                line: 1,
                detail: "empty header line, expected channel names".to_string(),
            }));
        }
        let delimiter = detect_delimiter(&first);
        let chained: Box<dyn Read> = Box::new(Cursor::new(first).chain(buffered));
        let mut reader = ::csv::ReaderBuilder::new()
            .delimiter(delimiter)
            .has_headers(true)
            .flexible(true)
            .trim(::csv::Trim::All)
            .from_reader(chained);
        let header_rec = reader.byte_headers().map_err(|e| csv_err(path, e))?.clone();
        let mut header = Vec::with_capacity(header_rec.len());
        for (i, field) in header_rec.iter().enumerate() {
            let name = std::str::from_utf8(field)
                .map_err(|_| {
                    Error::Ingest(IngestError::CsvFormat {
                        path: path.to_path_buf(),
                        line: 1,
                        detail: format!("header column {} is not UTF-8", i + 1),
                    })
                })?
                .trim()
                .to_string();
            if name.is_empty() {
                return Err(Error::Ingest(IngestError::CsvFormat {
                    path: path.to_path_buf(),
                    line: 1,
                    detail: format!("header column {} has an empty name", i + 1),
                }));
            }
            header.push(name);
        }
        let mut seen = HashSet::new();
        for name in &header {
            if !seen.insert(name.as_str()) {
                return Err(Error::Ingest(IngestError::DuplicateChannel {
                    path: path.to_path_buf(),
                    name: name.clone(),
                }));
            }
        }
        // The first column with a time name is the time; another one is a data column.
        let time_col = header.iter().position(|h| time_column_scale(h).is_some());
        let time_scale = time_col
            .and_then(|i| time_column_scale(&header[i]))
            .unwrap_or(1.0);
        let names: Vec<String> = header
            .iter()
            .enumerate()
            .filter(|(i, _)| Some(*i) != time_col)
            .map(|(_, h)| h.clone())
            .collect();
        if names.is_empty() {
            return Err(Error::Ingest(IngestError::ZeroChannels {
                path: path.to_path_buf(),
            }));
        }
        let columns = (0..header.len()).filter(|&i| Some(i) != time_col).collect();
        let gains = vec![1.0; names.len()];
        Ok(CsvSource {
            path: path.to_path_buf(),
            reader,
            record: ::csv::ByteRecord::new(),
            header,
            names,
            time_col,
            time_scale,
            columns,
            gains,
            decimal_comma: delimiter != b',',
            pending: VecDeque::new(),
            dt_ref: None,
            prev_time: None,
            frame: 0,
        })
    }

    /// The time column's header name, when there is one.
    pub(crate) fn time_column_name(&self) -> Option<&str> {
        self.time_col.map(|i| self.header[i].as_str())
    }

    /// Channel names of the header, without the time column.
    pub(crate) fn channel_names(&self) -> &[String] {
        &self.names
    }

    /// Matches map channels to header columns by name; sets `physical = raw / sensitivity`.
    pub(crate) fn set_specs(&mut self, specs: &[ChannelSpec]) -> Result<()> {
        let mut columns = Vec::with_capacity(specs.len());
        for s in specs {
            let col = self
                .header
                .iter()
                .enumerate()
                .position(|(i, h)| h == s.file_name() && Some(i) != self.time_col)
                .ok_or_else(|| {
                    Error::Ingest(IngestError::MapChannelMissing {
                        path: self.path.clone(),
                        channel: s.file_name().to_string(),
                        available: self.names.join(", "),
                    })
                })?;
            columns.push(col);
        }
        if specs.len() != self.names.len() {
            return Err(Error::Ingest(IngestError::ChannelCountMismatch {
                path: self.path.clone(),
                expected: specs.len(),
                actual: self.names.len(),
            }));
        }
        self.columns = columns;
        self.names = specs.iter().map(|s| s.name.clone()).collect();
        self.gains = specs.iter().map(|s| 1.0 / s.sensitivity).collect();
        Ok(())
    }

    /// With a `time_s` column: reads ahead up to 1024 steps, checks they are uniform and returns
    /// `(rate_hz, relative uncertainty)` from the median step (or, for coarsely printed times, the
    /// span of the probe); `None` without the column or with fewer than 2 rows.
    pub(crate) fn measure_rate(&mut self) -> Result<Option<(f64, f64)>> {
        if self.time_col.is_none() {
            return Ok(None);
        }
        while self.pending.len() <= RATE_PROBE_STEPS {
            match self.parse_next()? {
                Some(row) => self.pending.push_back(row),
                None => break,
            }
        }
        let times: Vec<(f64, f64)> = self.pending.iter().filter_map(|r| r.time).collect();
        if times.len() < 2 {
            return Ok(None);
        }
        let mut dts: Vec<f64> = times.windows(2).map(|w| w[1].0 - w[0].0).collect();
        dts.sort_by(f64::total_cmp);
        let median = dts[dts.len() / 2];
        if median.is_nan() || median <= 0.0 {
            // Report the first step that is not positive.
            let line = self
                .pending
                .iter()
                .zip(self.pending.iter().skip(1))
                .find(|(a, b)| b.time.map_or(0.0, |t| t.0) <= a.time.map_or(0.0, |t| t.0))
                .map_or(0, |(_, b)| b.line);
            let positive: Vec<f64> = dts.iter().copied().filter(|d| *d > 0.0).collect();
            return Err(Error::Ingest(IngestError::NonUniformTime {
                path: self.path.clone(),
                line,
                expected_dt_s: positive.get(positive.len() / 2).copied().unwrap_or(0.0),
                actual_dt_s: median,
            }));
        }
        self.dt_ref = Some(median);
        for i in 0..self.pending.len() {
            let (line, time) = (self.pending[i].line, self.pending[i].time);
            self.check_time(line, time)?;
        }
        // The steps are uniform: the rate over the whole probe is known to within the print
        // resolution of its two ends over its span. The resolution is the column's finest (`0`
        // and `1` print no decimals but are as exact as their neighbours), at most half a step.
        let res = times
            .iter()
            .map(|t| t.1.min(0.5 * median))
            .fold(f64::INFINITY, f64::min);
        let span = times[times.len() - 1].0 - times[0].0;
        let rate_span = (times.len() - 1) as f64 / span;
        let span_tol = 2.0 * res / span;
        // 1 / median is exact for finely printed times; coarsely printed ones (`%.4f` at 4 kHz)
        // make the median step one print unit off, and the span's rate is the better one.
        let rate_median = 1.0 / median;
        let rate = if (rate_median - rate_span).abs() <= span_tol * rate_span {
            rate_median
        } else {
            rate_span
        };
        let rate = snap_rate(rate, 2.0 * span_tol);
        self.dt_ref = Some(1.0 / rate);
        Ok(Some((rate, 2.0 * span_tol)))
    }

    /// Checks one time value against the previous one and the median step.
    fn check_time(&mut self, line: u64, time: Option<(f64, f64)>) -> Result<()> {
        let (Some(dt_ref), Some((t, res))) = (self.dt_ref, time) else {
            return Ok(());
        };
        if let Some((t0, res0)) = self.prev_time {
            let dt = t - t0;
            // A cell's print resolution counts up to half a step: a huge cell (`1e308`) cannot
            // widen the tolerance until any step passes.
            let (r, r0) = (res.min(0.5 * dt_ref), res0.min(0.5 * dt_ref));
            let tol = DT_REL_TOL * dt_ref + r + r0 + 4.0 * f64::EPSILON * t.abs().max(t0.abs());
            if (dt - dt_ref).abs() > tol || dt.is_nan() {
                return Err(Error::Ingest(IngestError::NonUniformTime {
                    path: self.path.clone(),
                    line,
                    expected_dt_s: dt_ref,
                    actual_dt_s: dt,
                }));
            }
        }
        self.prev_time = Some((t, res));
        Ok(())
    }

    fn parse_cell(&self, line: u64, col: usize, index: u64, name: &str) -> Result<(f64, f64)> {
        let bytes = self.record.get(col).unwrap_or(&[]);
        let non_numeric = || {
            Error::Ingest(IngestError::CsvNonNumeric {
                path: self.path.clone(),
                line,
                column: self.header.get(col).cloned().unwrap_or_default(),
                value: String::from_utf8_lossy(bytes).into_owned(),
            })
        };
        let text = std::str::from_utf8(bytes)
            .map_err(|_| non_numeric())?
            .trim();
        let value = match text.parse::<f64>() {
            Ok(v) => v,
            Err(_) if self.decimal_comma && text.contains(',') => text
                .replace(',', ".")
                .parse::<f64>()
                .map_err(|_| non_numeric())?,
            Err(_) => return Err(non_numeric()),
        };
        if !value.is_finite() {
            return Err(Error::Ingest(IngestError::NonFiniteSample {
                path: self.path.clone(),
                channel: name.to_string(),
                index,
                value,
            }));
        }
        Ok((value, print_resolution(text)))
    }

    /// Reads and parses the next data row from the file (not the read-ahead buffer).
    fn parse_next(&mut self) -> Result<Option<Row>> {
        let more = self
            .reader
            .read_byte_record(&mut self.record)
            .map_err(|e| csv_err(&self.path, e))?;
        if !more {
            return Ok(None);
        }
        let line = self.record.position().map_or(0, |p| p.line());
        if self.record.len() != self.header.len() {
            return Err(Error::Ingest(IngestError::CsvRagged {
                path: self.path.clone(),
                line,
                expected_fields: self.header.len(),
                actual_fields: self.record.len(),
            }));
        }
        let index = self.frame + self.pending.len() as u64;
        let mut values = Vec::with_capacity(self.columns.len());
        for (k, &col) in self.columns.iter().enumerate() {
            let (v, _) = self.parse_cell(line, col, index, &self.names[k])?;
            values.push(v * self.gains[k]);
        }
        let time = match self.time_col {
            Some(col) => {
                let name = self.header[col].clone();
                let (t, res) = self.parse_cell(line, col, index, &name)?;
                Some((t * self.time_scale, res * self.time_scale))
            }
            None => None,
        };
        Ok(Some(Row { line, values, time }))
    }

    /// Appends up to `max_frames` frames to `out`; returns the frames appended.
    pub(crate) fn read_into(&mut self, out: &mut [Vec<f64>], max_frames: usize) -> Result<usize> {
        let mut n = 0;
        while n < max_frames {
            let row = match self.pending.pop_front() {
                Some(row) => row,
                None => match self.parse_next()? {
                    Some(row) => {
                        self.check_time(row.line, row.time)?;
                        row
                    }
                    None => break,
                },
            };
            for (o, v) in out.iter_mut().zip(row.values) {
                o.push(v);
            }
            self.frame += 1;
            n += 1;
        }
        Ok(n)
    }
}

fn csv_err(path: &Path, e: ::csv::Error) -> Error {
    let line = e.position().map_or(0, |p| p.line());
    if e.is_io_error() {
        if let ::csv::ErrorKind::Io(source) = e.into_kind() {
            return io_error(path, source);
        }
        return Error::Ingest(IngestError::CsvFormat {
            path: path.to_path_buf(),
            line,
            detail: "I/O error".to_string(),
        });
    }
    Error::Ingest(IngestError::CsvFormat {
        path: path.to_path_buf(),
        line,
        detail: e.to_string(),
    })
}

/// The delimiter among `,` `;` tab occurring most in the header line (outside quotes); `,` if none.
fn detect_delimiter(line: &[u8]) -> u8 {
    let mut counts = [0usize; 3];
    let mut quoted = false;
    for &b in line {
        match b {
            b'"' => quoted = !quoted,
            b',' if !quoted => counts[0] += 1,
            b';' if !quoted => counts[1] += 1,
            b'\t' if !quoted => counts[2] += 1,
            _ => {}
        }
    }
    let best = (0..3).max_by_key(|&i| (counts[i], 3 - i)).unwrap_or(0);
    if counts[best] == 0 {
        b','
    } else {
        [b',', b';', b'\t'][best]
    }
}

/// Writes `rec` as CSV at `path` (gzip-compressed if it ends in `.gz`).
///
/// Header: channel names, preceded by `time_s` when `with_time` (time of frame i is i / rate, s).
/// Values are raw units, `physical × sensitivity`, printed with the shortest exact digits.
///
/// # Errors
/// [`IngestError::ZeroChannels`], [`Error::InvalidArgument`] for unequal lengths or a bad rate,
/// [`Error::Io`] when writing fails.
pub fn write_csv(path: &Path, rec: &Recording, with_time: bool) -> Result<()> {
    rec.check_writable(path)?;
    let file = File::create(path).map_err(io_err(path))?;
    let gz = path
        .file_name()
        .is_some_and(|n| n.to_string_lossy().to_ascii_lowercase().ends_with(".gz"));
    if gz {
        let enc =
            flate2::write::GzEncoder::new(BufWriter::new(file), flate2::Compression::default());
        let enc = write_rows(path, enc, rec, with_time)?;
        let mut inner = enc.finish().map_err(io_err(path))?;
        inner.flush().map_err(io_err(path))
    } else {
        let mut inner = write_rows(path, BufWriter::new(file), rec, with_time)?;
        inner.flush().map_err(io_err(path))
    }
}

fn write_rows<W: Write>(path: &Path, sink: W, rec: &Recording, with_time: bool) -> Result<W> {
    let mut w = ::csv::WriterBuilder::new().from_writer(sink);
    let write_err = |e: ::csv::Error| csv_err(path, e);
    let mut head: Vec<&str> = Vec::with_capacity(rec.channels.len() + 1);
    if with_time {
        head.push(TIME_COLUMN);
    }
    head.extend(rec.channels.iter().map(|c| c.spec.name.as_str()));
    w.write_record(&head).map_err(write_err)?;
    let mut fields: Vec<String> = Vec::with_capacity(head.len());
    for f in 0..rec.frames() {
        fields.clear();
        if with_time {
            fields.push(format!("{}", f as f64 / rec.sample_rate_hz));
        }
        for c in &rec.channels {
            fields.push(format!("{}", c.samples[f] * c.spec.sensitivity));
        }
        w.write_record(&fields).map_err(write_err)?;
    }
    w.into_inner()
        .map_err(|e| io_err(path)(std::io::Error::other(e.to_string())))
}

/// The rate with the fewest significant digits within what the time column can tell (its
/// relative uncertainty `rel_unc`, and never more than 1e-9 of it): `1 / 0.00025` computed as
/// 3999.9999999999964 Hz is 4000 Hz, and a rate the column states more finely than that stays.
fn snap_rate(rate_hz: f64, rel_unc: f64) -> f64 {
    let tol = rate_hz * rel_unc.clamp(4.0 * f64::EPSILON, 1e-9);
    (1..=15)
        .map(|digits| {
            let scale = 10f64.powi(digits - 1 - rate_hz.abs().log10().floor() as i32);
            (rate_hz * scale).round() / scale
        })
        .find(|r| (r - rate_hz).abs() <= tol)
        .unwrap_or(rate_hz)
}

#[cfg(test)]
mod rate_tests {
    use super::snap_rate;

    #[test]
    fn a_rate_off_by_round_off_snaps_to_its_short_value_and_a_fine_rate_stays() {
        assert_eq!(snap_rate(1.0 / 0.00025, 1e-6), 4000.0);
        assert_eq!(snap_rate(3999.9999999999964, 1e-12), 4000.0);
        assert_eq!(snap_rate(12_799.999_999_9, 1e-6), 12_800.0);
        // A rate the column knows to 1e-12 and that is not round stays as it is.
        assert_eq!(snap_rate(4_000.000_123_4, 1e-12), 4_000.000_123_4);
        assert_eq!(snap_rate(25_600.0, 1e-3), 25_600.0);
    }
}
