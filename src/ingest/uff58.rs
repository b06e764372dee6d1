//! Universal files, dataset 58 (`.uff`, `.unv`, `.uf`): "function at nodal DOF", ASCII (58) and
//! binary (58b), the exchange format of NVH data.
//!
//! [`read_uff58`] parses every dataset 58 of a file (other datasets, e.g. 151 or 164, are
//! skipped): ID lines, records 6–11 by their fixed columns, and the values, real or complex,
//! even or uneven abscissa; ASCII values are read as whitespace-separated numbers (Fortran `D`
//! exponents allowed), binary ones as IEEE 754 floats of the stated byte order.
//!
//! As a recording, each dataset of function type 1 (time response) is one channel: its name is
//! ID line 1 (or `<node><direction>`, e.g. `101+Z`, when that line is `NONE`; the map may use
//! either), its unit the ordinate units label (record 9), its rate `1 / abscissa increment`. The
//! increment is printed with 6 digits (`E13.5`), so a rate within that print resolution of a
//! whole number of Hz is taken as that number (`4.88281E-04` s → 2048 Hz). Every channel must
//! share rate and length. Files are read whole when opened: UFF has no blocks to seek to.

use super::ChannelSpec;
use super::file_channels::FileChannel;
use crate::error::{Error, IngestError, Result};
use std::io::Read;
use std::path::{Path, PathBuf};

/// Function type of a time response.
pub const FUNCTION_TIME_RESPONSE: u32 = 1;
/// Function type of a spectrum.
pub const FUNCTION_SPECTRUM: u32 = 12;

/// The abscissa of a dataset.
#[derive(Debug, Clone, PartialEq)]
pub enum Abscissa {
    /// Evenly spaced: `x_k = min + k × increment`, in the abscissa unit.
    Even {
        /// First abscissa value.
        min: f64,
        /// Spacing.
        increment: f64,
        /// One unit in the last printed digit of the increment (what the file can say of it).
        increment_resolution: f64,
    },
    /// One abscissa value per ordinate value.
    Uneven(Vec<f64>),
}

/// The ordinate values of a dataset.
#[derive(Debug, Clone, PartialEq)]
pub enum Ordinate {
    /// Real values.
    Real(Vec<f64>),
    /// Complex values as (real, imaginary).
    Complex(Vec<(f64, f64)>),
}

impl Ordinate {
    /// Number of values.
    pub fn len(&self) -> usize {
        match self {
            Ordinate::Real(v) => v.len(),
            Ordinate::Complex(v) => v.len(),
        }
    }

    /// True when there are no values.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// One dataset 58: what axlediag reads of it.
#[derive(Debug, Clone, PartialEq)]
pub struct Uff58Dataset {
    /// One-based position among all datasets of the file.
    pub index: usize,
    /// ID line 1 (function description), trimmed.
    pub id1: String,
    /// ID line 2, trimmed.
    pub id2: String,
    /// Function type (record 6 field 1): 1 time response, 12 spectrum, ….
    pub function_type: u32,
    /// Response node (record 6 field 6).
    pub node: i64,
    /// Response direction (record 6 field 7): 0 scalar, ±1..±3 translation, ±4..±6 rotation.
    pub direction: i64,
    /// Abscissa units label (record 8 field 6), empty for `NONE`.
    pub abscissa_unit: String,
    /// Ordinate units label (record 9 field 6), empty for `NONE`.
    pub unit: String,
    /// Abscissa values.
    pub abscissa: Abscissa,
    /// Ordinate values.
    pub ordinate: Ordinate,
}

impl Uff58Dataset {
    /// `<node><direction>`, e.g. `101+Z`, `7-RY`, `3S` (scalar).
    pub fn dof_label(&self) -> String {
        let d = match self.direction.abs() {
            1 => "X",
            2 => "Y",
            3 => "Z",
            4 => "RX",
            5 => "RY",
            6 => "RZ",
            _ => "S",
        };
        let sign = match self.direction {
            0 => "",
            d if d < 0 => "-",
            _ => "+",
        };
        format!("{}{sign}{d}", self.node)
    }
}

/// One line of the file: its text (without the line end) and its one-based number.
struct Lines<'a> {
    bytes: &'a [u8],
    at: usize,
    line: u64,
}

impl<'a> Lines<'a> {
    fn next_line(&mut self) -> Option<(&'a [u8], u64)> {
        if self.at >= self.bytes.len() {
            return None;
        }
        let rest = &self.bytes[self.at..];
        let end = rest.iter().position(|&b| b == b'\n').unwrap_or(rest.len());
        self.at += (end + 1).min(rest.len());
        self.line += 1;
        let mut text = &rest[..end];
        if text.last() == Some(&b'\r') {
            text = &text[..text.len() - 1];
        }
        Some((text, self.line))
    }
}

fn is_delimiter(line: &[u8]) -> bool {
    line.trim_ascii() == b"-1"
}

/// Columns `from..to` of a fixed-format line, trimmed (empty past the end of the line).
fn cols(line: &str, from: usize, to: usize) -> &str {
    line.get(from.min(line.len())..to.min(line.len()))
        .unwrap_or("")
        .trim()
}

/// One unit in the last printed digit of a number's text (`4.88281E-04` → 1e-9).
fn print_resolution(text: &str) -> f64 {
    let t = text.trim();
    let (mantissa, exp) = match t.find(['e', 'E', 'd', 'D']) {
        Some(i) => (&t[..i], t[i + 1..].parse::<i32>().unwrap_or(0)),
        None => (t, 0),
    };
    let decimals = mantissa.find('.').map_or(0, |i| mantissa.len() - i - 1) as i32;
    10f64.powi(exp - decimals)
}

fn parse_f64(text: &str) -> Option<f64> {
    let t = text.trim();
    t.parse::<f64>()
        .ok()
        .or_else(|| t.replace(['D', 'd'], "E").parse::<f64>().ok())
}

/// The parser's context for one dataset, for messages.
struct At<'a> {
    path: &'a Path,
    dataset: usize,
}

impl At<'_> {
    fn bad(&self, line: u64, what: &str, expected: &str, actual: impl Into<String>) -> Error {
        Error::Ingest(IngestError::UffFormat {
            path: self.path.to_path_buf(),
            dataset: self.dataset,
            line,
            what: what.to_string(),
            expected: expected.to_string(),
            actual: actual.into(),
        })
    }

    fn int(&self, text: &str, line: u64, what: &str) -> Result<i64> {
        text.parse::<i64>()
            .map_err(|_| self.bad(line, what, "an integer", format!("`{text}`")))
    }

    fn float(&self, text: &str, line: u64, what: &str) -> Result<f64> {
        parse_f64(text)
            .filter(|x| x.is_finite())
            .ok_or_else(|| self.bad(line, what, "a finite number", format!("`{text}`")))
    }
}

/// Reads every dataset 58 of a universal file (see the [module docs](self)).
///
/// # Errors
/// [`Error::Io`]; [`IngestError::UffFormat`] naming the dataset, the line, the field, expected and
/// found.
pub fn read_uff58(source: &mut impl Read, path: &Path) -> Result<Vec<Uff58Dataset>> {
    Ok(parse(source, path)?.0)
}

/// How many datasets of each type (`58`, `151`, …) a file holds, for messages.
type DatasetCounts = Vec<(String, usize)>;

/// The datasets 58 and a count of every dataset type found.
fn parse(source: &mut impl Read, path: &Path) -> Result<(Vec<Uff58Dataset>, DatasetCounts)> {
    let mut bytes = Vec::new();
    source
        .read_to_end(&mut bytes)
        .map_err(|e| Error::io(path, e))?;
    let mut lines = Lines {
        bytes: &bytes,
        at: 0,
        line: 0,
    };
    let mut out = Vec::new();
    let mut found: Vec<(String, usize)> = Vec::new();
    let mut dataset = 0usize;
    while let Some((line, n)) = lines.next_line() {
        if line.trim_ascii().is_empty() {
            continue;
        }
        if !is_delimiter(line) {
            return Err(Error::Ingest(IngestError::UffFormat {
                path: path.to_path_buf(),
                dataset: dataset + 1,
                line: n,
                what: "dataset start".to_string(),
                expected: "a line `    -1`".to_string(),
                actual: format!("`{}`", String::from_utf8_lossy(line).trim()),
            }));
        }
        dataset += 1;
        let at = At { path, dataset };
        let Some((head, head_line)) = lines.next_line() else {
            return Err(at.bad(
                n + 1,
                "dataset number",
                "a number after `-1`",
                "the end of the file",
            ));
        };
        let head = String::from_utf8_lossy(head).into_owned();
        let kind = head.split_whitespace().next().unwrap_or("").to_string();
        let label = if kind.eq_ignore_ascii_case("58b") {
            "58".to_string()
        } else {
            kind.clone()
        };
        match found.iter_mut().find(|(k, _)| *k == label) {
            Some(entry) => entry.1 += 1,
            None => found.push((label.clone(), 1)),
        }
        if label == "58" {
            out.push(dataset58(&mut lines, &head, head_line, &at)?);
        } else {
            // Another dataset: skip to its closing `-1`.
            loop {
                match lines.next_line() {
                    Some((l, _)) if is_delimiter(l) => break,
                    Some(_) => {}
                    None => {
                        return Err(at.bad(
                            lines.line,
                            &format!("dataset {kind}"),
                            "a closing line `    -1`",
                            "the end of the file",
                        ));
                    }
                }
            }
        }
    }
    Ok((out, found))
}

/// Parses one dataset 58 after its number line `head` (which says whether it is binary).
fn dataset58(lines: &mut Lines, head: &str, head_line: u64, at: &At) -> Result<Uff58Dataset> {
    let binary = head.trim_start().to_ascii_lowercase().starts_with("58b");
    let (little_endian, data_bytes) = if binary {
        let f: Vec<&str> = head.split_whitespace().skip(1).collect();
        let field = |i: usize, what: &str| -> Result<i64> {
            at.int(f.get(i).copied().unwrap_or(""), head_line, what)
        };
        let order = field(0, "58b byte ordering")?;
        let fp = field(1, "58b floating-point format")?;
        let ascii_lines = field(2, "58b number of ASCII lines")?;
        let n_bytes = field(3, "58b number of bytes")?;
        if order != 1 && order != 2 {
            return Err(at.bad(
                head_line,
                "58b byte ordering",
                "1 (little-endian) or 2 (big-endian)",
                order.to_string(),
            ));
        }
        if fp != 2 {
            return Err(at.bad(
                head_line,
                "58b floating-point format",
                "2 (IEEE 754)",
                fp.to_string(),
            ));
        }
        if ascii_lines != 11 {
            return Err(at.bad(
                head_line,
                "58b number of ASCII lines",
                "11",
                ascii_lines.to_string(),
            ));
        }
        let n_bytes = u64::try_from(n_bytes).map_err(|_| {
            at.bad(
                head_line,
                "58b number of bytes",
                "a count >= 0",
                n_bytes.to_string(),
            )
        })?;
        (order == 1, Some(n_bytes))
    } else {
        (true, None)
    };
    let mut records = Vec::with_capacity(11);
    for r in 1..=11 {
        match lines.next_line() {
            Some((l, n)) if !is_delimiter(l) => {
                records.push((String::from_utf8_lossy(l).into_owned(), n))
            }
            Some((_, n)) => {
                return Err(at.bad(
                    n,
                    &format!("record {r}"),
                    "11 header records",
                    format!("`-1` after {} records", r - 1),
                ));
            }
            None => {
                return Err(at.bad(
                    lines.line,
                    &format!("record {r}"),
                    "11 header records",
                    format!("the end of the file after {} records", r - 1),
                ));
            }
        }
    }
    let label = |s: &str| {
        if s.eq_ignore_ascii_case("NONE") {
            String::new()
        } else {
            s.to_string()
        }
    };
    let (r6, l6) = (&records[5].0, records[5].1);
    let function_type = at.int(cols(r6, 0, 5), l6, "record 6 field 1 (function type)")?;
    let function_type = u32::try_from(function_type).map_err(|_| {
        at.bad(
            l6,
            "record 6 field 1 (function type)",
            "0..27",
            function_type.to_string(),
        )
    })?;
    let node = at.int(cols(r6, 41, 51), l6, "record 6 field 6 (response node)")?;
    let direction = at.int(
        cols(r6, 51, 55),
        l6,
        "record 6 field 7 (response direction)",
    )?;
    let (r7, l7) = (&records[6].0, records[6].1);
    let ord_type = at.int(cols(r7, 0, 10), l7, "record 7 field 1 (ordinate data type)")?;
    let num_pts = at.int(cols(r7, 10, 20), l7, "record 7 field 2 (number of values)")?;
    let spacing = at.int(cols(r7, 20, 30), l7, "record 7 field 3 (abscissa spacing)")?;
    let min_text = cols(r7, 30, 43);
    let inc_text = cols(r7, 43, 56);
    let (complex, double) = match ord_type {
        2 => (false, false),
        4 => (false, true),
        5 => (true, false),
        6 => (true, true),
        t => {
            return Err(at.bad(
                l7,
                "record 7 field 1 (ordinate data type)",
                "2, 4 (real) or 5, 6 (complex)",
                t.to_string(),
            ));
        }
    };
    let even = match spacing {
        1 => true,
        0 => false,
        s => {
            return Err(at.bad(
                l7,
                "record 7 field 3 (abscissa spacing)",
                "0 (uneven) or 1 (even)",
                s.to_string(),
            ));
        }
    };
    let num_pts = usize::try_from(num_pts).map_err(|_| {
        at.bad(
            l7,
            "record 7 field 2 (number of values)",
            "a count >= 0",
            num_pts.to_string(),
        )
    })?;
    let per_value = usize::from(complex) + 1 + usize::from(!even);
    let want = num_pts.checked_mul(per_value).ok_or_else(|| {
        at.bad(
            l7,
            "record 7 field 2 (number of values)",
            "a count that fits in memory",
            num_pts.to_string(),
        )
    })?;
    let abscissa_unit = label(cols(&records[7].0, 47, 67));
    let unit = label(cols(&records[8].0, 47, 67));
    let data_line = lines.line + 1;
    let numbers: Vec<f64> = match data_bytes {
        Some(n_bytes) => {
            let width = if double { 8 } else { 4 };
            let need = (want as u64).saturating_mul(width);
            if n_bytes < need {
                return Err(at.bad(
                    data_line,
                    "58b number of bytes",
                    &format!("{need} for {num_pts} values"),
                    n_bytes.to_string(),
                ));
            }
            let left = (lines.bytes.len() - lines.at) as u64;
            if n_bytes > left {
                return Err(at.bad(
                    data_line,
                    "58b binary data",
                    &format!("{n_bytes} bytes"),
                    format!("{left} bytes before the end of the file"),
                ));
            }
            let data = &lines.bytes[lines.at..lines.at + need as usize];
            lines.at += n_bytes as usize;
            data.chunks_exact(width as usize)
                .map(|c| match (double, little_endian) {
                    (true, true) => f64::from_le_bytes(c.try_into().unwrap_or([0; 8])),
                    (true, false) => f64::from_be_bytes(c.try_into().unwrap_or([0; 8])),
                    (false, true) => f64::from(f32::from_le_bytes(c.try_into().unwrap_or([0; 4]))),
                    (false, false) => f64::from(f32::from_be_bytes(c.try_into().unwrap_or([0; 4]))),
                })
                .collect()
        }
        None => {
            let mut v = Vec::with_capacity(want.min(1 << 24));
            loop {
                match lines.next_line() {
                    Some((l, _)) if is_delimiter(l) => break,
                    Some((l, n)) => {
                        let text = String::from_utf8_lossy(l);
                        for tok in text.split_whitespace() {
                            v.push(at.float(tok, n, "a data value")?);
                        }
                    }
                    None => {
                        return Err(at.bad(
                            lines.line,
                            "data values",
                            "a closing line `    -1`",
                            "the end of the file",
                        ));
                    }
                }
            }
            if v.len() != want {
                return Err(at.bad(
                    data_line,
                    "number of data values",
                    &format!("{want} ({num_pts} values per record 7)"),
                    v.len().to_string(),
                ));
            }
            v
        }
    };
    if let Some(i) = numbers.iter().position(|x| !x.is_finite()) {
        return Err(at.bad(
            data_line,
            "a data value",
            "a finite number",
            format!("{} at value {i}", numbers[i]),
        ));
    }
    if binary {
        // The closing `-1`, possibly after a line end that ends the binary block.
        match lines.next_line() {
            Some((l, _)) if is_delimiter(l) => {}
            Some((l, _)) if l.trim_ascii().is_empty() => match lines.next_line() {
                Some((l, _)) if is_delimiter(l) => {}
                _ => {
                    return Err(at.bad(
                        lines.line,
                        "end of 58b dataset",
                        "a closing line `    -1`",
                        "other text",
                    ));
                }
            },
            _ => {
                return Err(at.bad(
                    lines.line,
                    "end of 58b dataset",
                    "a closing line `    -1` after the binary data",
                    "other text or the end of the file",
                ));
            }
        }
    }
    let abscissa = if even {
        Abscissa::Even {
            min: at.float(min_text, l7, "record 7 field 4 (abscissa minimum)")?,
            increment: at.float(inc_text, l7, "record 7 field 5 (abscissa increment)")?,
            increment_resolution: print_resolution(inc_text),
        }
    } else {
        Abscissa::Uneven(numbers.iter().step_by(per_value).copied().collect())
    };
    let skip = usize::from(!even);
    let ordinate = if complex {
        Ordinate::Complex(
            numbers
                .chunks_exact(per_value)
                .map(|c| (c[skip], c[skip + 1]))
                .collect(),
        )
    } else {
        Ordinate::Real(numbers.chunks_exact(per_value).map(|c| c[skip]).collect())
    };
    Ok(Uff58Dataset {
        index: at.dataset,
        id1: records[0].0.trim().to_string(),
        id2: records[1].0.trim().to_string(),
        function_type,
        node,
        direction,
        abscissa_unit,
        unit,
        abscissa,
        ordinate,
    })
}

/// The rate of an abscissa increment printed with `resolution_s`: the whole number of Hz
/// within that print resolution when there is one, else `1 / increment`.
fn rate_of_increment(increment_s: f64, resolution_s: f64) -> f64 {
    let rate = 1.0 / increment_s;
    let whole = rate.round();
    if whole > 0.0 && (whole - rate).abs() <= rate * 0.5 * resolution_s / increment_s {
        whole
    } else {
        rate
    }
}

/// The time responses of a universal file as recording channels, held in memory.
pub(crate) struct UffSource {
    path: PathBuf,
    datasets: Vec<Uff58Dataset>,
    file_channels: Vec<FileChannel>,
    /// For each output channel: dataset index and gain.
    outputs: Vec<(usize, f64)>,
    frames: u64,
    frames_read: u64,
}

impl UffSource {
    /// Parses the file and lists its time responses.
    ///
    /// # Errors
    /// As [`read_uff58`]; [`IngestError::UffNoDataset`] without a time response;
    /// [`IngestError::UffFormat`] for a time response with uneven abscissa, complex values or an
    /// increment that is not > 0.
    pub(crate) fn from_reader(source: &mut impl Read, path: &Path) -> Result<Self> {
        let (all, found) = parse(source, path)?;
        let datasets: Vec<Uff58Dataset> = all
            .into_iter()
            .filter(|d| d.function_type == FUNCTION_TIME_RESPONSE)
            .collect();
        if datasets.is_empty() {
            return Err(Error::Ingest(IngestError::UffNoDataset {
                path: path.to_path_buf(),
                function_type: FUNCTION_TIME_RESPONSE,
                what: "time response".to_string(),
                found: if found.is_empty() {
                    "no datasets".to_string()
                } else {
                    found
                        .iter()
                        .map(|(k, n)| format!("{n} × {k}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                },
            }));
        }
        let mut file_channels = Vec::with_capacity(datasets.len());
        for d in &datasets {
            let at = At {
                path,
                dataset: d.index,
            };
            let rate = match &d.abscissa {
                Abscissa::Even {
                    increment,
                    increment_resolution,
                    ..
                } if *increment > 0.0 => rate_of_increment(*increment, *increment_resolution),
                Abscissa::Even { increment, .. } => {
                    return Err(at.bad(
                        0,
                        "record 7 field 5 (abscissa increment) of a time response",
                        "a time step > 0 s",
                        increment.to_string(),
                    ));
                }
                Abscissa::Uneven(_) => {
                    return Err(at.bad(
                        0,
                        "record 7 field 3 (abscissa spacing) of a time response",
                        "1 (even)",
                        "0 (uneven)",
                    ));
                }
            };
            if matches!(d.ordinate, Ordinate::Complex(_)) {
                return Err(at.bad(
                    0,
                    "record 7 field 1 (ordinate data type) of a time response",
                    "2 or 4 (real)",
                    "complex",
                ));
            }
            let dof = d.dof_label();
            let id = if d.id1.is_empty() || d.id1.eq_ignore_ascii_case("NONE") {
                dof.clone()
            } else {
                d.id1.clone()
            };
            let shared = datasets.iter().filter(|e| e.id1 == d.id1).count() > 1;
            file_channels.push(FileChannel {
                name: if shared { format!("{id} {dof}") } else { id },
                aliases: vec![dof],
                unit: d.unit.clone(),
                sample_rate_hz: Some(rate),
                frames: d.ordinate.len() as u64,
                not_numeric: None,
                read_without_map: true,
            });
        }
        Ok(UffSource {
            path: path.to_path_buf(),
            datasets,
            file_channels,
            outputs: Vec::new(),
            frames: 0,
            frames_read: 0,
        })
    }

    /// The file's time responses, in file order.
    pub(crate) fn file_channels(&self) -> &[FileChannel] {
        &self.file_channels
    }

    /// Selects the time responses `indices`, scaled `physical = stored / sensitivity`.
    pub(crate) fn set_specs(&mut self, specs: &[ChannelSpec], indices: &[usize]) {
        self.outputs = specs
            .iter()
            .zip(indices)
            .map(|(s, &i)| (i, 1.0 / s.sensitivity))
            .collect();
        self.frames = indices
            .first()
            .map_or(0, |&i| self.datasets[i].ordinate.len() as u64);
    }

    /// Frames of the selected channels.
    pub(crate) fn total_frames(&self) -> u64 {
        self.frames
    }

    /// Appends up to `max_frames` frames to `out`; returns the frames appended.
    pub(crate) fn read_into(&mut self, out: &mut [Vec<f64>], max_frames: usize) -> Result<usize> {
        let from = usize::try_from(self.frames_read).unwrap_or(usize::MAX);
        let to = usize::try_from(self.frames)
            .unwrap_or(usize::MAX)
            .min(from.saturating_add(max_frames));
        for (o, &(i, gain)) in out.iter_mut().zip(&self.outputs) {
            if let Ordinate::Real(v) = &self.datasets[i].ordinate {
                let part = v.get(from..to).ok_or_else(|| {
                    Error::Ingest(IngestError::Truncated {
                        path: self.path.clone(),
                        expected_frames: self.frames,
                        actual_frames: v.len() as u64,
                    })
                })?;
                o.extend(part.iter().map(|x| x * gain));
            }
        }
        let n = to.saturating_sub(from);
        self.frames_read += n as u64;
        Ok(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn printed_increment_of_2048_hz_gives_2048_hz_and_a_fractional_rate_stays() {
        assert_eq!(
            rate_of_increment(4.88281e-4, print_resolution("4.88281e-04")),
            2048.0
        );
        let r = rate_of_increment(3.0e-4, print_resolution("3.00000e-04"));
        assert!((r - 3_333.333_333).abs() < 1e-3, "{r}");
    }

    #[test]
    fn dof_labels_name_node_sign_and_axis() {
        let mut d = Uff58Dataset {
            index: 1,
            id1: String::new(),
            id2: String::new(),
            function_type: 1,
            node: 101,
            direction: 3,
            abscissa_unit: String::new(),
            unit: String::new(),
            abscissa: Abscissa::Uneven(Vec::new()),
            ordinate: Ordinate::Real(Vec::new()),
        };
        assert_eq!(d.dof_label(), "101+Z");
        d.direction = -5;
        assert_eq!(d.dof_label(), "101-RY");
        d.direction = 0;
        assert_eq!(d.dof_label(), "101S");
    }
}
