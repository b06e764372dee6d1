//! The walk over an MDF4 file's metadata: identification, header, data groups, channel groups,
//! channels and their conversions, and where each data group's records lie.

use super::blocks::FileBlocks;
use super::conversion::{Conversion, Converted, read_conversion};
use super::decode::{Decode, Field, Layout, data_type_name, layout};
use super::stream::{Fragment, fragments};
use crate::error::{Error, IngestError, Result};
use crate::ingest::serial::FileSerial;
use std::collections::{HashMap, HashSet};

/// Length of the identification block, bytes.
const ID_BYTES: u64 = 64;
/// Where the header block starts.
const HD_AT: u64 = 64;
/// `hd_time_flags`: the start time is local time (no UTC offset known).
const HD_LOCAL_TIME: u8 = 1;
/// The header's link to its comment (`hd_md_comment`).
const HD_MD_COMMENT: usize = 5;
/// `cg_flags`: the group holds variable-length signal data.
const CG_VLSD: u16 = 1;
/// `cg_flags`: the group's master lies in another group (MDF 4.2).
const CG_REMOTE_MASTER: u16 = 1 << 3;
/// `cn_type` of a master and of a virtual master channel.
const CN_MASTER: u8 = 2;
const CN_VIRTUAL_MASTER: u8 = 3;
/// `cn_type` of a virtual data channel.
const CN_VIRTUAL: u8 = 6;
/// `cn_sync_type` of a time master.
const SYNC_TIME: u8 = 1;
/// Largest record (data and invalidation bytes) read, bytes: real records are a few kB.
const MAX_RECORD_BYTES: usize = 16 << 20;
/// Most channels (and channel groups) read from one file.
const MAX_CHANNELS: usize = 1 << 20;

/// What a channel is to this reader.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Status {
    /// Numbers: the raw value's field and its conversion.
    Numeric {
        field: Field,
        conversion: Conversion,
    },
    /// Not numbers: what it holds instead (e.g. `UTF-8 string`).
    NotNumeric(String),
    /// Numbers in a form this reader does not implement.
    Unsupported(String),
}

/// One channel of a channel group.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct ChannelDesc {
    pub name: String,
    pub unit: String,
    /// Where its `##CN` block starts.
    pub at: u64,
    /// A master or virtual master channel (`cn_type` 2 or 3).
    pub is_master: bool,
    pub status: Status,
}

/// The size of one record of a channel group, after its record ID.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum RecordSize {
    /// Data bytes plus invalidation bytes.
    Fixed(usize),
    /// A variable-length signal data record: a 4-byte length, then that many bytes.
    Variable,
}

/// One data group: its records' ID length and data blocks.
#[derive(Debug, Clone)]
pub(super) struct DataGroup {
    pub at: u64,
    /// Bytes of the record ID before each record (0: sorted, one group per record stream).
    pub record_id_len: usize,
    pub fragments: Vec<Fragment>,
    /// Record sizes by record ID (for data groups with record IDs).
    pub record_sizes: HashMap<u64, RecordSize>,
}

/// One channel group (not a variable-length signal data group).
#[derive(Debug, Clone)]
pub(super) struct Group {
    /// Zero-based index among the file's channel groups, as asammdf counts them.
    pub index: usize,
    /// `cg_acq_name`, possibly empty.
    pub acq_name: String,
    pub at: u64,
    /// Index of its data group.
    pub dg: usize,
    pub record_id: u64,
    /// Bytes of one record after its ID (data and invalidation bytes).
    pub record_bytes: usize,
    /// Records the group states it holds (`cg_cycle_count`).
    pub cycles: u64,
    pub channels: Vec<ChannelDesc>,
    /// Index in `channels` of the time master, if any.
    pub master: Option<usize>,
    /// Why the group has no usable time master when it has a master of another kind.
    pub master_note: Option<String>,
}

impl Group {
    /// `cg_acq_name`, or `group <index>` when it has none.
    pub fn label(&self) -> String {
        if self.acq_name.is_empty() {
            format!("group {}", self.index)
        } else {
            self.acq_name.clone()
        }
    }
}

/// The file's metadata.
#[derive(Debug, Clone)]
pub(super) struct FileLayout {
    /// `hd_start_time_ns` as s since the Unix epoch, when given in UTC and not zero.
    pub start_unix_s: Option<f64>,
    /// The axle serial in the header comment's `common_properties`.
    pub serial: Option<FileSerial>,
    pub data_groups: Vec<DataGroup>,
    pub groups: Vec<Group>,
}

/// Walks the file (see the [module docs](self)).
///
/// # Errors
/// [`IngestError::Mdf4Truncated`], [`IngestError::Mdf4Format`] for structural faults;
/// [`IngestError::Mdf4Unsupported`] for unfinalized files, MDF 3 and versions after 4.x.
pub(super) fn walk(fb: &mut FileBlocks) -> Result<FileLayout> {
    if fb.file_bytes < ID_BYTES {
        return Err(fb.truncated("identification block", 0, ID_BYTES));
    }
    let id = fb.read_at(0, ID_BYTES as usize)?;
    let unsupported = |fb: &FileBlocks, feature: String| {
        Error::Ingest(IngestError::Mdf4Unsupported {
            path: fb.path.clone(),
            object: "file".to_string(),
            feature,
        })
    };
    match &id[0..8] {
        b"MDF     " => {}
        b"UnFinMF " => {
            return Err(unsupported(
                fb,
                "an unfinalized file (identifier `UnFinMF `); finalize it with the recorder's tools or asammdf first"
                    .to_string(),
            ));
        }
        other => {
            return Err(fb.bad(
                "identification",
                0,
                "file identifier",
                "`MDF     `",
                format!("`{}`", String::from_utf8_lossy(other).escape_debug()),
            ));
        }
    }
    let version = u16::from_le_bytes([id[28], id[29]]);
    if !(400..500).contains(&version) {
        return Err(unsupported(
            fb,
            format!(
                "MDF version {}.{:02} (id_ver {version}); convert it to MDF 4 first (e.g. asammdf's `MDF.convert`)",
                version / 100,
                version % 100
            ),
        ));
    }
    let hd = fb.block(HD_AT, &[b"##HD"], "the identification block", 32)?;
    let path = fb.path.clone();
    let start_ns = hd.u64(&path, 0, "hd_start_time_ns")?;
    let time_flags = hd.u8(&path, 12, "hd_time_flags")?;
    let start_unix_s =
        (start_ns != 0 && time_flags & HD_LOCAL_TIME == 0).then_some(start_ns as f64 * 1e-9);
    // The comment holds no samples: one that cannot be read gives no serial, never an error.
    let serial = match fb.raw_text(hd.link(HD_MD_COMMENT), "##HD (hd_md_comment)") {
        Ok((xml, true)) => xml_serial(&xml),
        _ => None,
    };
    let mut data_groups = Vec::new();
    let mut groups = Vec::new();
    let mut seen = HashSet::new();
    let mut dg_at = hd.link(0);
    let mut from = "##HD (hd_dg_first)".to_string();
    while dg_at != 0 {
        if !seen.insert(dg_at) {
            return Err(fb.bad(
                "##DG",
                dg_at,
                "dg_dg_next",
                "a chain of data groups without cycles",
                "a link back to an earlier data group",
            ));
        }
        let dg = fb.block(dg_at, &[b"##DG"], &from, 8)?;
        let record_id_len = usize::from(dg.u8(&path, 0, "dg_rec_id_size")?);
        if ![0, 1, 2, 4, 8].contains(&record_id_len) {
            return Err(fb.bad(
                "##DG",
                dg_at,
                "dg_rec_id_size",
                "0, 1, 2, 4 or 8",
                record_id_len.to_string(),
            ));
        }
        let dg_index = data_groups.len();
        let first_group = groups.len();
        let mut record_sizes = HashMap::new();
        channel_groups(
            fb,
            dg.link(1),
            dg_index,
            &mut groups,
            &mut record_sizes,
            record_id_len,
        )?;
        let label = groups
            .get(first_group)
            .map_or(format!("data group {dg_index}"), |g: &Group| g.label());
        let frags = fragments(fb, dg.link(2), &label)?;
        data_groups.push(DataGroup {
            at: dg_at,
            record_id_len,
            fragments: frags,
            record_sizes,
        });
        from = format!("##DG at byte {dg_at} (dg_dg_next)");
        dg_at = dg.link(0);
    }
    Ok(FileLayout {
        start_unix_s,
        serial,
        data_groups,
        groups,
    })
}

/// `text` with the five predefined XML entities replaced (`&amp;` last, so `&amp;lt;` stays
/// `&lt;`).
fn xml_unescape(text: &str) -> String {
    text.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&amp;", "&")
}

/// The value of attribute `key` among a tag's attributes `attrs` (`name="serial" type="string"`).
fn xml_attribute(attrs: &str, key: &str) -> Option<String> {
    let mut rest = attrs;
    loop {
        let (k, v) = rest.split_once('=')?;
        let v = v.trim_start();
        let quote = v.chars().next().filter(|q| *q == '"' || *q == '\'')?;
        let (value, after) = v[1..].split_once(quote)?;
        if k.trim() == key {
            return Some(xml_unescape(value));
        }
        rest = after;
    }
}

/// The axle serial of a header comment (`<HDcomment>` XML): the first `<e name="…">` whose name,
/// after the names of the `<tree>`s around it, says serial (`serial`, `axle_serial`, a `serial`
/// in a tree `DUT` or `UUT`, …; see [`crate::ingest::serial::is_serial_key`]), as asammdf and bench software write the
/// `common_properties`. A `serial` in another tree (e.g. `DAQ`) is the hardware's, not the axle's.
fn xml_serial(xml: &str) -> Option<FileSerial> {
    let mut trees: Vec<String> = Vec::new();
    let mut rest = xml;
    while let Some((_, after)) = rest.split_once('<') {
        let (tag, after) = after.split_once('>')?;
        rest = after;
        let (element, attrs) = tag.split_once(char::is_whitespace).unwrap_or((tag, ""));
        let empty = attrs.trim_end().ends_with('/');
        match element {
            "tree" if !empty => trees.push(xml_attribute(attrs, "name").unwrap_or_default()),
            "/tree" => {
                trees.pop();
            }
            "e" if !empty => {
                let Some(name) = xml_attribute(attrs, "name") else {
                    continue;
                };
                let (text, _) = rest.split_once('<')?;
                let key = trees
                    .iter()
                    .chain(std::iter::once(&name))
                    .cloned()
                    .collect::<Vec<_>>()
                    .join(" ");
                if let Some(s) = FileSerial::of(&key, &xml_unescape(text)) {
                    return Some(s);
                }
            }
            _ => {}
        }
    }
    None
}

/// Appends the channel groups of the `##CG` chain at `at` of data group `dg`.
fn channel_groups(
    fb: &mut FileBlocks,
    mut at: u64,
    dg: usize,
    groups: &mut Vec<Group>,
    record_sizes: &mut HashMap<u64, RecordSize>,
    record_id_len: usize,
) -> Result<()> {
    let path = fb.path.clone();
    let mut seen = HashSet::new();
    let mut from = format!("##DG {dg} (dg_cg_first)");
    let mut in_dg = 0usize;
    while at != 0 {
        if !seen.insert(at) {
            return Err(fb.bad(
                "##CG",
                at,
                "cg_cg_next",
                "a chain of channel groups without cycles",
                "a link back to an earlier channel group",
            ));
        }
        let cg = fb.block(at, &[b"##CG"], &from, 32)?;
        let record_id = cg.u64(&path, 0, "cg_record_id")?;
        let cycles = cg.u64(&path, 8, "cg_cycle_count")?;
        let flags = cg.u16(&path, 16, "cg_flags")?;
        let data_bytes = cg.u32(&path, 24, "cg_data_bytes")?;
        let inval_bytes = cg.u32(&path, 28, "cg_inval_bytes")?;
        let record_bytes =
            usize::try_from(u64::from(data_bytes) + u64::from(inval_bytes)).unwrap_or(usize::MAX);
        if flags & CG_VLSD == 0 && record_bytes > MAX_RECORD_BYTES {
            return Err(fb.bad(
                "##CG",
                at,
                "cg_data_bytes + cg_inval_bytes",
                format!("at most {MAX_RECORD_BYTES} bytes per record"),
                record_bytes.to_string(),
            ));
        }
        if groups.len() >= MAX_CHANNELS {
            return Err(fb.bad(
                "##CG",
                at,
                "number of channel groups",
                format!("at most {MAX_CHANNELS}"),
                format!("more than {MAX_CHANNELS}"),
            ));
        }
        if in_dg > 0 && record_id_len == 0 {
            return Err(fb.bad(
                "##CG",
                at,
                "second channel group of a data group with dg_rec_id_size 0",
                "record IDs (dg_rec_id_size 1, 2, 4 or 8) for several channel groups in one data group",
                "dg_rec_id_size 0",
            ));
        }
        let size = if flags & CG_VLSD != 0 {
            RecordSize::Variable
        } else {
            RecordSize::Fixed(record_bytes)
        };
        if record_sizes.insert(record_id, size).is_some() {
            return Err(fb.bad(
                "##CG",
                at,
                "cg_record_id",
                "a record ID unique within its data group",
                record_id.to_string(),
            ));
        }
        if flags & CG_VLSD == 0 {
            let index = groups.len();
            let acq_name = fb.text(cg.link(2), &format!("##CG at byte {at} (cg_tx_acq_name)"))?;
            let mut g = Group {
                index,
                acq_name,
                at,
                dg,
                record_id,
                record_bytes,
                cycles,
                channels: Vec::new(),
                master: None,
                master_note: None,
            };
            channels(fb, cg.link(1), &mut g, data_bytes as usize)?;
            if record_bytes == 0 && cycles > 0 {
                // Only virtual channels: nothing in the file bounds the record count.
                for c in &mut g.channels {
                    c.status = Status::Unsupported(
                        "a channel group that stores no bytes (cg_data_bytes 0)".to_string(),
                    );
                }
                g.master = None;
            }
            if flags & CG_REMOTE_MASTER != 0 {
                for c in &mut g.channels {
                    c.status = Status::Unsupported(
                        "a channel group whose master lies in another group (cg_cg_master, MDF 4.2)"
                            .to_string(),
                    );
                }
                g.master = None;
            }
            groups.push(g);
        }
        in_dg += 1;
        from = format!("##CG at byte {at} (cg_cg_next)");
        at = cg.link(0);
    }
    Ok(())
}

/// Reads the `##CN` chain at `at` into `g`; raw values must lie within `data_bytes`.
fn channels(fb: &mut FileBlocks, mut at: u64, g: &mut Group, data_bytes: usize) -> Result<()> {
    let path = fb.path.clone();
    let mut seen = HashSet::new();
    let mut from = format!("##CG at byte {} (cg_cn_first)", g.at);
    while at != 0 {
        if !seen.insert(at) {
            return Err(fb.bad(
                "##CN",
                at,
                "cn_cn_next",
                "a chain of channels without cycles",
                "a link back to an earlier channel",
            ));
        }
        if g.channels.len() >= MAX_CHANNELS {
            return Err(fb.bad(
                "##CN",
                at,
                format!("number of channels of {}", g.label()),
                format!("at most {MAX_CHANNELS}"),
                format!("more than {MAX_CHANNELS}"),
            ));
        }
        let cn = fb.block(at, &[b"##CN"], &from, 24)?;
        let name = fb.text(cn.link(2), &format!("##CN at byte {at} (cn_tx_name)"))?;
        let name = if name.is_empty() {
            format!("channel {}", g.channels.len())
        } else {
            name
        };
        let cn_type = cn.u8(&path, 0, "cn_type")?;
        let sync_type = cn.u8(&path, 1, "cn_sync_type")?;
        let data_type = cn.u8(&path, 2, "cn_data_type")?;
        let bit_offset = cn.u8(&path, 3, "cn_bit_offset")?;
        let byte_offset = cn.u32(&path, 4, "cn_byte_offset")?;
        let bit_count = cn.u32(&path, 8, "cn_bit_count")?;
        if bit_offset > 7 {
            return Err(fb.bad(
                "##CN",
                at,
                format!("cn_bit_offset of channel `{name}`"),
                "0 … 7",
                bit_offset.to_string(),
            ));
        }
        let virtual_channel = matches!(cn_type, CN_VIRTUAL_MASTER | CN_VIRTUAL);
        let layout = match cn_type {
            0 | CN_MASTER | 4 if cn.link(1) != 0 => {
                Layout::NotNumeric("a composed channel (array or structure, cn_composition)".into())
            }
            0 | CN_MASTER | 4 => layout(data_type, bit_offset, bit_count),
            CN_VIRTUAL_MASTER | CN_VIRTUAL => Layout::Numeric(Decode::Index),
            1 => Layout::NotNumeric("variable-length signal data (cn_type 1)".into()),
            5 => Layout::NotNumeric("maximum-length signal data (cn_type 5)".into()),
            7 => Layout::NotNumeric("variable-length signal data (cn_type 7)".into()),
            other => {
                return Err(fb.bad(
                    "##CN",
                    at,
                    format!("cn_type of channel `{name}`"),
                    "0 … 7",
                    other.to_string(),
                ));
            }
        };
        let mut unit = fb.text(cn.link(6), &format!("##CN at byte {at} (cn_md_unit)"))?;
        let status = match layout {
            Layout::Numeric(decode) => {
                let end = (byte_offset as usize).saturating_add(decode.bytes());
                if !virtual_channel && end > data_bytes {
                    return Err(fb.bad(
                        "##CN",
                        at,
                        format!(
                            "cn_byte_offset + bytes of channel `{name}` ({} of {})",
                            byte_offset,
                            data_type_name(data_type)
                        ),
                        format!("at most cg_data_bytes = {data_bytes}"),
                        end.to_string(),
                    ));
                }
                let cc = read_conversion(fb, cn.link(4), &name, decode.is_float())?;
                if unit.is_empty() {
                    unit = cc.unit;
                }
                match cc.converted {
                    Converted::Numeric(conversion) => Status::Numeric {
                        field: Field {
                            byte_offset: byte_offset as usize,
                            decode,
                        },
                        conversion,
                    },
                    Converted::NotNumeric(what) => Status::NotNumeric(what),
                    Converted::Unsupported(what) => Status::Unsupported(what),
                }
            }
            Layout::NotNumeric(what) => Status::NotNumeric(what),
            Layout::Unsupported(what) => Status::Unsupported(what),
        };
        if matches!(cn_type, CN_MASTER | CN_VIRTUAL_MASTER) {
            if matches!(sync_type, 0 | SYNC_TIME) && matches!(status, Status::Numeric { .. }) {
                if g.master.is_none() {
                    g.master = Some(g.channels.len());
                }
            } else if g.master_note.is_none() {
                g.master_note = Some(format!(
                    "its master `{name}` is not a numeric time channel (cn_sync_type {sync_type})"
                ));
            }
        }
        g.channels.push(ChannelDesc {
            name,
            unit,
            at,
            is_master: matches!(cn_type, CN_MASTER | CN_VIRTUAL_MASTER),
            status,
        });
        from = format!("##CN at byte {at} (cn_cn_next)");
        at = cn.link(0);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_comment_serial_is_an_e_element_named_serial_alone_or_in_a_unit_tree() {
        let serial = |xml: &str| xml_serial(xml).map(|s| (s.property, s.value));
        let asammdf = "<HDcomment>\n<TX>run 7</TX>\n<common_properties>\n<e name=\"author\">bench</e>\n<e name=\"serial_number\">AX-0213</e>\n</common_properties>\n</HDcomment>";
        assert_eq!(
            serial(asammdf),
            Some(("serial_number".into(), "AX-0213".into()))
        );
        let trees = r#"<HDcomment><common_properties><tree name="DAQ"><e name="serial">NI-77</e></tree><tree name='UUT'><e type="string" name='Serial'>A&amp;B 9</e></tree></common_properties></HDcomment>"#;
        assert_eq!(serial(trees), Some(("UUT Serial".into(), "A&B 9".into())));
        for none in [
            "<HDcomment><TX>serial AX-1</TX></HDcomment>",
            "<HDcomment><common_properties><e name=\"serial\"/><e name=\"serial\">  </e></common_properties></HDcomment>",
            "<HDcomment><common_properties><e name=\"serial\">AX",
        ] {
            assert_eq!(serial(none), None, "{none}");
        }
    }
}
