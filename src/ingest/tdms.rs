//! NI TDMS files (`.tdms`), read to NI's published description of the format ("TDMS File Format
//! Internal Structure"): segment by segment, lead-in, metadata, raw data index, raw data.
//!
//! Opening a file walks every segment's lead-in and metadata and seeks over the raw data, so that
//! each channel knows where its values lie (a list of runs of equally spaced values); samples are
//! then read block by block. What is read:
//!
//! | part | supported |
//! |---|---|
//! | lead-in | tag `TDSm`, versions 4712 and 4713, little-endian; the big-endian flag is a [`IngestError::TdmsUnsupported`] |
//! | objects | paths `/'group'/'channel'` (`''` is a quote inside a name); root and group objects carry no samples |
//! | properties | all types are parsed; used: `wf_increment` (s, → rate), `wf_start_time` (→ start time), `unit_string`, `NI_ChannelName` (another name a map may use); a root (file) property naming the unit's serial (`serial`, `Serial Number`, `UUT_serial`, `DUT serial`, `axle_serial`, …: any case, separators ignored) → axle serial, unless the map gives one |
//! | raw data index | new index, "same as the previous segment" (`0x00000000`), "no data here" (`0xFFFFFFFF`); DAQmx indexes are a [`IngestError::TdmsUnsupported`] |
//! | object list | `kTocNewObjList` replaces the list, its absence keeps the previous segment's list and updates or appends; a segment without metadata repeats the previous layout |
//! | raw data | contiguous and interleaved, several chunks per segment, a last chunk cut short (as a writer that stopped leaves it), a last segment whose length is unknown (`0xFFFFFFFFFFFFFFFF`) |
//! | data types | i8, i16, i32, i64, u8, u16, u32, u64, f32, f64 (also "with unit"); strings, booleans, timestamps, complex and extended floats are skipped over, and a map naming such a channel gets [`IngestError::ChannelNotNumeric`] |
//!
//! A next-segment offset past the end of the file is a [`IngestError::TdmsTruncated`]. Samples
//! are the stored values: `physical = stored / sensitivity` (`full_scale` does not apply); NI
//! scaling properties (`NI_Scale[…]`) are not applied.

use super::ChannelSpec;
use super::file_channels::FileChannel;
use super::serial::FileSerial;
use super::wav::ReadSeek;
use crate::error::{Error, IngestError, Result};
use std::collections::HashMap;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// Lead-in length, bytes.
const LEAD_IN_BYTES: u64 = 28;
/// ToC flag: the segment has metadata.
const TOC_META_DATA: u32 = 1 << 1;
/// ToC flag: the segment's object list replaces the previous one.
const TOC_NEW_OBJ_LIST: u32 = 1 << 2;
/// ToC flag: the segment has raw data.
const TOC_RAW_DATA: u32 = 1 << 3;
/// ToC flag: raw data are interleaved (value by value) rather than contiguous (channel by channel).
const TOC_INTERLEAVED: u32 = 1 << 5;
/// ToC flag: numbers are big-endian.
const TOC_BIG_ENDIAN: u32 = 1 << 6;
/// ToC flag: the segment holds DAQmx raw data.
const TOC_DAQMX_RAW_DATA: u32 = 1 << 7;
/// Raw data index: the object has no raw data in this segment.
const INDEX_NO_DATA: u32 = 0xFFFF_FFFF;
/// Raw data index: as in the previous segment holding the object.
const INDEX_AS_BEFORE: u32 = 0x0000_0000;
/// Raw data index: DAQmx format changing scaler.
const INDEX_DAQMX_FORMAT_CHANGING: u32 = 0x6912_0000;
/// Raw data index: DAQmx digital line scaler.
const INDEX_DAQMX_DIGITAL_LINE: u32 = 0x6913_0000;
/// Next-segment offset of a segment whose writer stopped before it set the length.
const LENGTH_UNKNOWN: u64 = u64::MAX;
/// Seconds from the TDMS epoch (1904-01-01T00:00:00Z) to the Unix epoch.
const TDMS_EPOCH_BEFORE_UNIX_S: f64 = 2_082_844_800.0;
/// Buffer of the sample reader: seeks within it cost nothing (interleaved data, small chunks).
const READ_BUFFER_BYTES: usize = 1 << 16;

/// Stored numeric types.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Numeric {
    I8,
    I16,
    I32,
    I64,
    U8,
    U16,
    U32,
    U64,
    F32,
    F64,
}

impl Numeric {
    fn bytes(self) -> u64 {
        match self {
            Numeric::I8 | Numeric::U8 => 1,
            Numeric::I16 | Numeric::U16 => 2,
            Numeric::I32 | Numeric::U32 | Numeric::F32 => 4,
            Numeric::I64 | Numeric::U64 | Numeric::F64 => 8,
        }
    }

    fn is_float(self) -> bool {
        matches!(self, Numeric::F32 | Numeric::F64)
    }

    /// Decodes one little-endian value from the start of `b` (at least [`Self::bytes`] long).
    fn decode(self, b: &[u8]) -> f64 {
        let a = |n: usize| -> [u8; 8] {
            let mut x = [0u8; 8];
            x[..n].copy_from_slice(&b[..n]);
            x
        };
        match self {
            Numeric::I8 => f64::from(b[0] as i8),
            Numeric::U8 => f64::from(b[0]),
            Numeric::I16 => f64::from(i16::from_le_bytes([b[0], b[1]])),
            Numeric::U16 => f64::from(u16::from_le_bytes([b[0], b[1]])),
            Numeric::I32 => f64::from(i32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            Numeric::U32 => f64::from(u32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            Numeric::F32 => f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            Numeric::I64 => i64::from_le_bytes(a(8)) as f64,
            Numeric::U64 => u64::from_le_bytes(a(8)) as f64,
            Numeric::F64 => f64::from_le_bytes(a(8)),
        }
    }
}

/// A TDMS data type: numeric (readable as samples) or another one (skipped over).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum DataType {
    Numeric(Numeric),
    /// Fixed-size type that is not a sample (boolean, timestamp, complex, extended float).
    Other {
        name: &'static str,
        bytes: u64,
    },
    /// Strings: the index gives their total size.
    String,
}

impl DataType {
    /// The type of a TDMS type code; `None` for codes the format does not define.
    fn from_code(code: u32) -> Option<DataType> {
        use Numeric::*;
        let n = DataType::Numeric;
        Some(match code {
            0x01 => n(I8),
            0x02 => n(I16),
            0x03 => n(I32),
            0x04 => n(I64),
            0x05 => n(U8),
            0x06 => n(U16),
            0x07 => n(U32),
            0x08 => n(U64),
            0x09 | 0x19 => n(F32),
            0x0A | 0x1A => n(F64),
            0x00 => DataType::Other {
                name: "void",
                bytes: 0,
            },
            0x0B | 0x1B => DataType::Other {
                name: "extended float",
                bytes: 16,
            },
            0x20 => DataType::String,
            0x21 => DataType::Other {
                name: "boolean",
                bytes: 1,
            },
            0x44 => DataType::Other {
                name: "timestamp",
                bytes: 16,
            },
            0x08_000C => DataType::Other {
                name: "complex single float",
                bytes: 8,
            },
            0x10_000D => DataType::Other {
                name: "complex double float",
                bytes: 16,
            },
            _ => return None,
        })
    }

    fn name(self) -> &'static str {
        match self {
            DataType::Numeric(n) => match n {
                Numeric::I8 => "i8",
                Numeric::I16 => "i16",
                Numeric::I32 => "i32",
                Numeric::I64 => "i64",
                Numeric::U8 => "u8",
                Numeric::U16 => "u16",
                Numeric::U32 => "u32",
                Numeric::U64 => "u64",
                Numeric::F32 => "f32",
                Numeric::F64 => "f64",
            },
            DataType::Other { name, .. } => name,
            DataType::String => "string",
        }
    }

    /// Bytes per value; `None` for strings.
    fn fixed_bytes(self) -> Option<u64> {
        match self {
            DataType::Numeric(n) => Some(n.bytes()),
            DataType::Other { bytes, .. } => Some(bytes),
            DataType::String => None,
        }
    }
}

/// An object's raw data index: what one chunk of a segment holds of it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct RawIndex {
    data_type: DataType,
    /// Values per chunk.
    values: u64,
    /// Bytes per chunk.
    bytes: u64,
}

/// Values of a channel that lie evenly spaced in the file: `chunks` chunks `chunk_step` bytes
/// apart, each with `per_chunk` values `stride` bytes apart, the first at `start`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Run {
    segment: usize,
    start: u64,
    chunk_step: u64,
    chunks: u64,
    per_chunk: u64,
    stride: u64,
}

impl Run {
    fn values(&self) -> u64 {
        self.chunks * self.per_chunk
    }
}

/// Everything known about one object path.
#[derive(Debug, Clone, Default)]
struct Object {
    path: String,
    /// `(group, channel)` for a channel path.
    channel: Option<(String, String)>,
    last_index: Option<RawIndex>,
    data_type: Option<DataType>,
    runs: Vec<Run>,
    values: u64,
    unit: String,
    increment_s: Option<f64>,
    start_unix_s: Option<f64>,
    ni_name: Option<String>,
}

/// The TDMS epoch timestamp `(fractions of 2⁻⁶⁴ s, seconds)` as seconds since the Unix epoch.
fn unix_s(fraction: u64, seconds: i64) -> f64 {
    seconds as f64 - TDMS_EPOCH_BEFORE_UNIX_S + fraction as f64 / 18_446_744_073_709_551_616.0
}

/// The rate of a time step `dt_s`: `1 / dt`, or the whole number of Hz it is within 1e-9
/// relative (a step stored as f64 of `1 / rate` does not invert exactly).
pub(crate) fn rate_of_increment(dt_s: f64) -> f64 {
    let rate = 1.0 / dt_s;
    let whole = rate.round();
    if whole > 0.0 && (rate - whole).abs() <= 1e-9 * rate {
        whole
    } else {
        rate
    }
}

/// Splits `/'group'/'channel'` into its names; `None` for anything else (root, group, bad quoting).
fn channel_of(path: &str) -> Option<(String, String)> {
    let mut names = Vec::new();
    let mut rest = path;
    while !rest.is_empty() {
        rest = rest.strip_prefix("/'")?;
        let mut name = String::new();
        loop {
            let q = rest.find('\'')?;
            name.push_str(&rest[..q]);
            rest = &rest[q + 1..];
            if let Some(r) = rest.strip_prefix('\'') {
                name.push('\'');
                rest = r;
            } else {
                break;
            }
        }
        names.push(name);
    }
    match <[String; 2]>::try_from(names) {
        Ok([g, c]) => Some((g, c)),
        Err(_) => None,
    }
}

/// A cursor over one segment's metadata that reports overruns and bad values as typed errors.
struct Meta<'a> {
    path: &'a Path,
    segment: usize,
    base: u64,
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Meta<'a> {
    fn offset(&self) -> u64 {
        self.base + self.at as u64
    }

    fn bad(
        &self,
        what: impl Into<String>,
        expected: impl Into<String>,
        actual: impl Into<String>,
    ) -> Error {
        Error::Ingest(IngestError::TdmsFormat {
            path: self.path.to_path_buf(),
            segment: self.segment,
            offset: self.offset(),
            what: what.into(),
            expected: expected.into(),
            actual: actual.into(),
        })
    }

    fn take(&mut self, n: u64, what: &str) -> Result<&'a [u8]> {
        let left = (self.bytes.len() - self.at) as u64;
        if n > left {
            return Err(self.bad(
                what,
                format!("{n} bytes within the metadata"),
                format!("{left} bytes left of the segment's metadata"),
            ));
        }
        let s = &self.bytes[self.at..self.at + n as usize];
        self.at += n as usize;
        Ok(s)
    }

    fn u32(&mut self, what: &str) -> Result<u32> {
        let b = self.take(4, what)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    fn u64(&mut self, what: &str) -> Result<u64> {
        let b = self.take(8, what)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(u64::from_le_bytes(a))
    }

    fn string(&mut self, what: &str) -> Result<String> {
        let n = self.u32(what)?;
        let at = self.offset();
        let b = self.take(u64::from(n), what)?;
        String::from_utf8(b.to_vec()).map_err(|_| {
            Error::Ingest(IngestError::TdmsFormat {
                path: self.path.to_path_buf(),
                segment: self.segment,
                offset: at,
                what: what.to_string(),
                expected: "UTF-8 text".to_string(),
                actual: format!("{n} bytes that are not UTF-8"),
            })
        })
    }
}

/// A property value, as far as the reader uses it.
enum Value {
    Number(f64),
    Text(String),
    Time(f64),
    Ignored,
}

/// Reads one property value of type `code`.
fn property_value(m: &mut Meta, code: u32, name: &str) -> Result<Value> {
    let what = format!("value of property `{name}`");
    let data_type = DataType::from_code(code).ok_or_else(|| {
        m.bad(
            format!("type of property `{name}`"),
            "a TDMS data type code",
            format!("0x{code:08X}"),
        )
    })?;
    Ok(match data_type {
        DataType::Numeric(n) => Value::Number(n.decode(m.take(n.bytes(), &what)?)),
        DataType::String => Value::Text(m.string(&what)?),
        DataType::Other {
            name: "timestamp", ..
        } => {
            let fraction = m.u64(&what)?;
            let seconds = m.u64(&what)? as i64;
            Value::Time(unix_s(fraction, seconds))
        }
        DataType::Other { bytes, .. } => {
            m.take(bytes, &what)?;
            Value::Ignored
        }
    })
}

/// The file's structure after the walk over all segments.
struct Layout {
    objects: Vec<Object>,
    /// The axle serial among the root (file) properties, the last one written.
    serial: Option<FileSerial>,
}

/// Walks every segment of the file (see the [module docs](self)).
fn walk(r: &mut dyn ReadSeek, file_bytes: u64, path: &Path) -> Result<Layout> {
    let mut objects: Vec<Object> = Vec::new();
    let mut by_path: HashMap<String, usize> = HashMap::new();
    // The current object list: object id and its index in this segment (None: no data here).
    let mut list: Vec<(usize, Option<RawIndex>)> = Vec::new();
    let mut pos: u64 = 0;
    let mut segment = 0usize;
    let mut serial = None;
    let truncated = |segment: usize, part: &str, needed_bytes: u64| {
        Error::Ingest(IngestError::TdmsTruncated {
            path: path.to_path_buf(),
            segment,
            part: part.to_string(),
            needed_bytes,
            file_bytes,
        })
    };
    let io = |e: std::io::Error| Error::io(path, e);
    while pos < file_bytes {
        if file_bytes - pos < LEAD_IN_BYTES {
            return Err(truncated(segment, "lead-in", pos + LEAD_IN_BYTES));
        }
        let mut lead = [0u8; LEAD_IN_BYTES as usize];
        r.seek(SeekFrom::Start(pos)).map_err(io)?;
        r.read_exact(&mut lead).map_err(io)?;
        let bad = |offset: u64, what: &str, expected: &str, actual: String| {
            Error::Ingest(IngestError::TdmsFormat {
                path: path.to_path_buf(),
                segment,
                offset,
                what: what.to_string(),
                expected: expected.to_string(),
                actual,
            })
        };
        if &lead[0..4] != b"TDSm" {
            let actual = if &lead[0..4] == b"TDSh" {
                "`TDSh` (this is a .tdms_index file; open the .tdms file)".to_string()
            } else {
                format!("{:?}", String::from_utf8_lossy(&lead[0..4]))
            };
            return Err(bad(pos, "lead-in tag", "`TDSm`", actual));
        }
        let le32 = |i: usize| u32::from_le_bytes([lead[i], lead[i + 1], lead[i + 2], lead[i + 3]]);
        let le64 = |i: usize| {
            let mut a = [0u8; 8];
            a.copy_from_slice(&lead[i..i + 8]);
            u64::from_le_bytes(a)
        };
        let toc = le32(4);
        if toc & TOC_BIG_ENDIAN != 0 {
            return Err(Error::Ingest(IngestError::TdmsUnsupported {
                path: path.to_path_buf(),
                segment,
                object: "(segment)".to_string(),
                feature: "big-endian data (kTocBigEndian)".to_string(),
            }));
        }
        if toc & TOC_DAQMX_RAW_DATA != 0 {
            return Err(Error::Ingest(IngestError::TdmsUnsupported {
                path: path.to_path_buf(),
                segment,
                object: "(segment)".to_string(),
                feature: "DAQmx raw data (kTocDAQmxRawData)".to_string(),
            }));
        }
        let version = le32(8);
        if version != 4712 && version != 4713 {
            return Err(bad(
                pos + 8,
                "version number",
                "4712 or 4713",
                version.to_string(),
            ));
        }
        let next = le64(12);
        let raw_offset = le64(20);
        let body = pos + LEAD_IN_BYTES;
        let end = if next == LENGTH_UNKNOWN {
            file_bytes
        } else {
            match body.checked_add(next) {
                Some(e) if e <= file_bytes => e,
                _ => {
                    return Err(truncated(segment, "raw data", body.saturating_add(next)));
                }
            }
        };
        if raw_offset > end - body {
            return Err(bad(
                pos + 20,
                "raw data offset",
                &format!("at most the segment length {} bytes", end - body),
                raw_offset.to_string(),
            ));
        }
        if toc & TOC_META_DATA != 0 {
            let mut bytes = vec![0u8; raw_offset as usize];
            r.read_exact(&mut bytes).map_err(io)?;
            let mut m = Meta {
                path,
                segment,
                base: body,
                bytes: &bytes,
                at: 0,
            };
            if toc & TOC_NEW_OBJ_LIST != 0 {
                list.clear();
            }
            let count = m.u32("number of objects")?;
            for _ in 0..count {
                let object_path = m.string("object path")?;
                let id = match by_path.get(&object_path) {
                    Some(&id) => id,
                    None => {
                        let id = objects.len();
                        objects.push(Object {
                            channel: channel_of(&object_path),
                            path: object_path.clone(),
                            ..Object::default()
                        });
                        by_path.insert(object_path.clone(), id);
                        id
                    }
                };
                let index_at = m.offset();
                let index_len = m.u32(&format!("raw data index of {object_path}"))?;
                let index = match index_len {
                    INDEX_NO_DATA => None,
                    INDEX_AS_BEFORE => Some(objects[id].last_index.ok_or_else(|| {
                        bad(
                            index_at,
                            &format!("raw data index of {object_path}"),
                            "a full index (the object has none before this segment)",
                            "0x00000000 (same as the previous segment)".to_string(),
                        )
                    })?),
                    INDEX_DAQMX_FORMAT_CHANGING | INDEX_DAQMX_DIGITAL_LINE => {
                        return Err(Error::Ingest(IngestError::TdmsUnsupported {
                            path: path.to_path_buf(),
                            segment,
                            object: object_path,
                            feature: format!("DAQmx raw data (index 0x{index_len:08X})"),
                        }));
                    }
                    _ => Some(raw_index(&mut m, &object_path, index_len)?),
                };
                if let Some(ix) = index {
                    if let Some(t) = objects[id].data_type
                        && t != ix.data_type
                    {
                        return Err(bad(
                            index_at,
                            &format!("data type of {object_path}"),
                            t.name(),
                            ix.data_type.name().to_string(),
                        ));
                    }
                    objects[id].data_type = Some(ix.data_type);
                    objects[id].last_index = Some(ix);
                }
                match list.iter_mut().find(|(o, _)| *o == id) {
                    Some(entry) => entry.1 = index,
                    None => list.push((id, index)),
                }
                let props = m.u32(&format!("number of properties of {object_path}"))?;
                for _ in 0..props {
                    let name = m.string("property name")?;
                    let code = m.u32(&format!("type of property `{name}`"))?;
                    let value_at = m.offset();
                    let value = property_value(&mut m, code, &name)?;
                    let o = &mut objects[id];
                    match (name.as_str(), value) {
                        ("wf_increment", Value::Number(x)) => {
                            if !(x.is_finite() && x > 0.0) {
                                return Err(bad(
                                    value_at,
                                    &format!("property wf_increment of {object_path}"),
                                    "a finite time step > 0 s",
                                    x.to_string(),
                                ));
                            }
                            o.increment_s = Some(x);
                        }
                        ("wf_start_time", Value::Time(t)) => o.start_unix_s = Some(t),
                        ("unit_string", Value::Text(u)) => o.unit = u,
                        ("NI_ChannelName", Value::Text(n)) => o.ni_name = Some(n),
                        // Bench software names the unit under test in the file's properties.
                        (key, Value::Text(v)) if o.path == "/" => {
                            serial = FileSerial::of(key, &v).or(serial.take());
                        }
                        _ => {}
                    }
                }
            }
        }
        if toc & TOC_RAW_DATA != 0 {
            let data_start = body + raw_offset;
            place_raw_data(&mut objects, &list, data_start, end, toc, path, segment)?;
        }
        pos = end;
        segment += 1;
        if next == LENGTH_UNKNOWN {
            break;
        }
    }
    Ok(Layout { objects, serial })
}

/// Reads a full raw data index of `len` bytes (after its length field).
fn raw_index(m: &mut Meta, object_path: &str, len: u32) -> Result<RawIndex> {
    let what = format!("raw data index of {object_path}");
    let code_at = m.offset();
    let code = m.u32(&what)?;
    if code == 0xFFFF_FFFF {
        return Err(Error::Ingest(IngestError::TdmsUnsupported {
            path: m.path.to_path_buf(),
            segment: m.segment,
            object: object_path.to_string(),
            feature: "DAQmx raw data (data type 0xFFFFFFFF)".to_string(),
        }));
    }
    let data_type = DataType::from_code(code).ok_or_else(|| {
        Error::Ingest(IngestError::TdmsFormat {
            path: m.path.to_path_buf(),
            segment: m.segment,
            offset: code_at,
            what: format!("data type of {object_path}"),
            expected: "a TDMS data type code".to_string(),
            actual: format!("0x{code:08X}"),
        })
    })?;
    let expected_len = if data_type == DataType::String {
        28
    } else {
        20
    };
    if len != expected_len {
        return Err(m.bad(
            format!("length of the raw data index of {object_path}"),
            format!("{expected_len} bytes for type {}", data_type.name()),
            len.to_string(),
        ));
    }
    let dim = m.u32(&what)?;
    if dim != 1 {
        return Err(m.bad(
            format!("array dimension of {object_path}"),
            "1",
            dim.to_string(),
        ));
    }
    let values = m.u64(&what)?;
    let bytes = match data_type.fixed_bytes() {
        Some(b) => values.checked_mul(b).ok_or_else(|| {
            m.bad(
                format!("number of values of {object_path}"),
                "a size that fits in 64 bits",
                values.to_string(),
            )
        })?,
        None => m.u64(&what)?,
    };
    Ok(RawIndex {
        data_type,
        values,
        bytes,
    })
}

/// Adds the runs of one segment's raw data (`data_start..end`) to its objects.
fn place_raw_data(
    objects: &mut [Object],
    list: &[(usize, Option<RawIndex>)],
    data_start: u64,
    end: u64,
    toc: u32,
    path: &Path,
    segment: usize,
) -> Result<()> {
    let with_data: Vec<(usize, RawIndex)> = list
        .iter()
        .filter_map(|&(id, ix)| ix.map(|ix| (id, ix)))
        .filter(|(_, ix)| ix.bytes > 0)
        .collect();
    let chunk_bytes: u64 = with_data
        .iter()
        .try_fold(0u64, |acc, (_, ix)| acc.checked_add(ix.bytes))
        .ok_or_else(|| {
            Error::Ingest(IngestError::TdmsFormat {
                path: path.to_path_buf(),
                segment,
                offset: data_start,
                what: "chunk size".to_string(),
                expected: "a size that fits in 64 bits".to_string(),
                actual: "the sum of the objects' sizes overflows".to_string(),
            })
        })?;
    if chunk_bytes == 0 {
        return Ok(());
    }
    let data_bytes = end - data_start;
    let chunks = data_bytes / chunk_bytes;
    let rest = data_bytes % chunk_bytes;
    let tail = data_start + chunks * chunk_bytes;
    if toc & TOC_INTERLEAVED != 0 {
        let values = with_data[0].1.values;
        let mut stride = 0u64;
        for &(id, ix) in &with_data {
            let fixed = ix.data_type.fixed_bytes();
            if fixed.is_none() || ix.values != values {
                return Err(Error::Ingest(IngestError::TdmsFormat {
                    path: path.to_path_buf(),
                    segment,
                    offset: data_start,
                    what: format!("interleaved raw data of {}", objects[id].path),
                    expected: format!("{values} fixed-size values per chunk, as every object"),
                    actual: format!("{} values of type {}", ix.values, ix.data_type.name()),
                }));
            }
            stride += fixed.unwrap_or(0);
        }
        let cut = rest / stride;
        let mut offset = 0u64;
        for &(id, ix) in &with_data {
            let o = &mut objects[id];
            let size = ix.data_type.fixed_bytes().unwrap_or(0);
            let whole = Place {
                segment,
                start: data_start + offset,
                chunk_step: chunk_bytes,
            };
            let last = Place {
                segment,
                start: tail + offset,
                chunk_step: 0,
            };
            push_run(o, whole, chunks, values, stride);
            push_run(o, last, 1, cut, stride);
            offset += size;
        }
    } else {
        let mut offset = 0u64;
        let mut left = rest;
        for &(id, ix) in &with_data {
            let o = &mut objects[id];
            let stride = ix.data_type.fixed_bytes().unwrap_or(0);
            let whole = Place {
                segment,
                start: data_start + offset,
                chunk_step: chunk_bytes,
            };
            push_run(o, whole, chunks, ix.values, stride);
            // A last chunk cut short holds the leading objects' values, as many as fit.
            let cut = match stride {
                0 if left >= ix.bytes => ix.values,
                0 => 0,
                s => ix.values.min(left / s),
            };
            let used = if stride == 0 {
                ix.bytes.min(left)
            } else {
                cut * stride
            };
            let last = Place {
                segment,
                start: tail + (rest - left),
                chunk_step: 0,
            };
            push_run(o, last, 1, cut, stride);
            left -= used;
            offset += ix.bytes;
        }
    }
    Ok(())
}

/// Where a run lies: its segment, its first value's offset and the spacing of its chunks.
#[derive(Debug, Clone, Copy)]
struct Place {
    segment: usize,
    start: u64,
    chunk_step: u64,
}

fn push_run(o: &mut Object, at: Place, chunks: u64, per_chunk: u64, stride: u64) {
    let run = Run {
        segment: at.segment,
        start: at.start,
        chunk_step: at.chunk_step,
        chunks,
        per_chunk,
        stride,
    };
    if run.values() > 0 {
        o.values += run.values();
        o.runs.push(run);
    }
}

/// An open TDMS file delivering the selected channels' samples block by block.
pub(crate) struct TdmsSource {
    path: PathBuf,
    reader: BufReader<Box<dyn ReadSeek>>,
    /// Where `reader` stands, bytes from the start of the file.
    at: u64,
    file_bytes: u64,
    objects: Vec<Object>,
    /// Object id of each file channel (the order of [`Self::file_channels`]).
    channel_ids: Vec<usize>,
    file_channels: Vec<FileChannel>,
    /// For each output channel: object id, gain, name, and where its next value is.
    outputs: Vec<Output>,
    frames_read: u64,
    scratch: Vec<u8>,
    serial: Option<FileSerial>,
}

struct Output {
    object: usize,
    gain: f64,
    name: String,
    run: usize,
    in_run: u64,
}

impl TdmsSource {
    /// Walks the file's segments; no channel is selected until [`Self::set_specs`].
    pub(crate) fn from_reader(
        mut source: Box<dyn ReadSeek>,
        file_bytes: u64,
        path: &Path,
    ) -> Result<Self> {
        let layout = walk(&mut source, file_bytes, path)?;
        let objects = layout.objects;
        let channel_ids: Vec<usize> = (0..objects.len())
            .filter(|&i| objects[i].channel.is_some() && objects[i].data_type.is_some())
            .collect();
        let mut file_channels = Vec::with_capacity(channel_ids.len());
        for &i in &channel_ids {
            let o = &objects[i];
            let Some((group, name)) = o.channel.clone() else {
                continue;
            };
            let shared = channel_ids
                .iter()
                .filter(|&&j| objects[j].channel.as_ref().is_some_and(|(_, n)| *n == name))
                .count()
                > 1;
            let full = format!("{group}/{name}");
            let mut aliases = vec![full.clone()];
            if let Some(ni) = &o.ni_name
                && *ni != name
            {
                aliases.push(ni.clone());
            }
            file_channels.push(FileChannel {
                name: if shared { full } else { name },
                aliases,
                unit: o.unit.clone(),
                sample_rate_hz: o.increment_s.map(rate_of_increment),
                frames: o.values,
                not_numeric: match o.data_type {
                    Some(DataType::Numeric(_)) => None,
                    Some(t) => Some(t.name().to_string()),
                    None => None,
                },
                read_without_map: true,
            });
        }
        Ok(TdmsSource {
            path: path.to_path_buf(),
            reader: BufReader::with_capacity(READ_BUFFER_BYTES, source),
            at: u64::MAX,
            file_bytes,
            objects,
            channel_ids,
            file_channels,
            outputs: Vec::new(),
            frames_read: 0,
            scratch: Vec::new(),
            serial: layout.serial,
        })
    }

    /// The axle serial among the file's root properties ([`super::serial::is_serial_key`]).
    pub(crate) fn serial(&self) -> Option<&FileSerial> {
        self.serial.as_ref()
    }

    /// The file's channels with data, in the order the file first lists them.
    pub(crate) fn file_channels(&self) -> &[FileChannel] {
        &self.file_channels
    }

    /// Start time of file channel `index` (its `wf_start_time`), s since the Unix epoch.
    pub(crate) fn start_unix_s(&self, index: usize) -> Option<f64> {
        self.channel_ids
            .get(index)
            .and_then(|&id| self.objects[id].start_unix_s)
    }

    /// Selects the file channels `indices` for output, scaled `physical = stored / sensitivity`.
    pub(crate) fn set_specs(&mut self, specs: &[ChannelSpec], indices: &[usize]) {
        self.outputs = specs
            .iter()
            .zip(indices)
            .map(|(s, &i)| Output {
                object: self.channel_ids[i],
                gain: 1.0 / s.sensitivity,
                name: s.name.clone(),
                run: 0,
                in_run: 0,
            })
            .collect();
    }

    fn seek_to(&mut self, target: u64) -> Result<()> {
        if self.at != target {
            let moved = if self.at != u64::MAX
                && target > self.at
                && target - self.at < READ_BUFFER_BYTES as u64
            {
                self.reader.seek_relative((target - self.at) as i64)
            } else {
                self.reader.seek(SeekFrom::Start(target)).map(|_| ())
            };
            moved.map_err(|e| Error::io(&self.path, e))?;
            self.at = target;
        }
        Ok(())
    }

    /// Appends up to `max_frames` frames to `out`; returns the frames appended.
    pub(crate) fn read_into(&mut self, out: &mut [Vec<f64>], max_frames: usize) -> Result<usize> {
        let Some(first) = self.outputs.first() else {
            return Ok(0);
        };
        let total = self.objects[first.object].values;
        let left = total - self.frames_read;
        let n = usize::try_from(left).map_or(max_frames, |l| l.min(max_frames));
        for k in 0..self.outputs.len().min(out.len()) {
            let mut need = n as u64;
            let object = self.outputs[k].object;
            let Some(DataType::Numeric(t)) = self.objects[object].data_type else {
                continue;
            };
            let size = t.bytes();
            out[k].reserve(n);
            while need > 0 {
                let (ri, v) = (self.outputs[k].run, self.outputs[k].in_run);
                let Some(run) = self.objects[object].runs.get(ri).copied() else {
                    break;
                };
                if v >= run.values() {
                    self.outputs[k].run += 1;
                    self.outputs[k].in_run = 0;
                    continue;
                }
                let (chunk, within) = (v / run.per_chunk, v % run.per_chunk);
                let take = (run.per_chunk - within).min(need);
                let offset = run.start + chunk * run.chunk_step + within * run.stride;
                let len = (take - 1) * run.stride + size;
                self.seek_to(offset)?;
                self.scratch.resize(len as usize, 0);
                if let Err(e) = self.reader.read_exact(&mut self.scratch) {
                    self.at = u64::MAX;
                    return Err(if e.kind() == std::io::ErrorKind::UnexpectedEof {
                        Error::Ingest(IngestError::TdmsTruncated {
                            path: self.path.clone(),
                            segment: run.segment,
                            part: format!("raw data of `{}`", self.outputs[k].name),
                            needed_bytes: offset + len,
                            file_bytes: self.file_bytes,
                        })
                    } else {
                        Error::io(&self.path, e)
                    });
                }
                self.at = offset + len;
                let gain = self.outputs[k].gain;
                let produced = n as u64 - need;
                for j in 0..take {
                    let at = (j * run.stride) as usize;
                    let x = t.decode(&self.scratch[at..at + size as usize]);
                    if t.is_float() && !x.is_finite() {
                        return Err(Error::Ingest(IngestError::NonFiniteSample {
                            path: self.path.clone(),
                            channel: self.outputs[k].name.clone(),
                            index: self.frames_read + produced + j,
                            value: x,
                        }));
                    }
                    out[k].push(x * gain);
                }
                need -= take;
                self.outputs[k].in_run += take;
            }
        }
        self.frames_read += n as u64;
        Ok(n)
    }

    /// Number of frames the selected channels hold.
    pub(crate) fn total_frames(&self) -> u64 {
        self.outputs
            .first()
            .map_or(0, |o| self.objects[o.object].values)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn channel_paths_split_into_group_and_channel_with_doubled_quotes() {
        assert_eq!(
            channel_of("/'bench'/'acc ''A'''"),
            Some(("bench".to_string(), "acc 'A'".to_string()))
        );
        assert_eq!(channel_of("/'bench'"), None);
        assert_eq!(channel_of("/"), None);
        assert_eq!(channel_of("/'a'/'b'/'c'"), None);
        assert_eq!(channel_of("/'unterminated"), None);
    }

    #[test]
    fn tdms_epoch_is_1904() {
        // 1970-01-01T00:00:00Z is 2 082 844 800 s after 1904-01-01T00:00:00Z; half a second as 2⁶³.
        assert_eq!(unix_s(1 << 63, 2_082_844_800), 0.5);
    }
}
