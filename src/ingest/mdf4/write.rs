//! A small MDF 4.10 writer: one data group per channel group, sorted and uncompressed records,
//! a stored f64 master per group, columns as f64, f32 or 16-bit integers with a linear
//! conversion; a file history entry naming axlediag. What `analyze --export mdf4` and the
//! benches write.

use crate::error::{Error, Result};
use std::io::Write;
use std::path::Path;

/// `cn_type` of a master channel.
const CN_MASTER: u8 = 2;
/// `cn_sync_type` of a time master.
const SYNC_TIME: u8 = 1;
/// `cn_sync_type` of an index master (the abscissa of spectra, order spectra and order cuts:
/// MDF 4 has no sync type for frequency, order or speed).
const SYNC_INDEX: u8 = 4;
/// `cn_data_type`: signed integer, little-endian.
const DT_SIGNED_LE: u8 = 2;
/// `cn_data_type`: IEEE float, little-endian.
const DT_FLOAT_LE: u8 = 4;
/// Rows of records written at a time.
const WRITE_ROWS: usize = 4096;

/// How a column's values are stored.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mdf4Storage {
    /// IEEE 754 double, 8 bytes: exact.
    Float64,
    /// IEEE 754 single, 4 bytes: 24-bit mantissa.
    Float32,
    /// 16-bit signed integer `raw = round(value / factor)` (clamped to ±32767) with the linear
    /// conversion `value = factor × raw`, as DAQ front ends store samples.
    Int16 {
        /// Physical units per raw count.
        factor: f64,
    },
}

impl Mdf4Storage {
    fn bytes(self) -> usize {
        match self {
            Mdf4Storage::Float64 => 8,
            Mdf4Storage::Float32 => 4,
            Mdf4Storage::Int16 { .. } => 2,
        }
    }
}

/// What a group's master channel measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mdf4Abscissa {
    /// Time, s (`cn_sync_type` time).
    Time,
    /// Another abscissa (frequency, order, speed): `cn_sync_type` index, the unit says which.
    Other,
}

/// A group's master channel: stored as f64.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mdf4Master<'a> {
    /// Channel name, e.g. `time` or `frequency`.
    pub name: &'a str,
    /// Unit, e.g. `s` or `Hz`.
    pub unit: &'a str,
    /// What it measures.
    pub abscissa: Mdf4Abscissa,
    /// One value per record.
    pub values: &'a [f64],
}

/// A value channel of a group.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mdf4Column<'a> {
    /// Channel name.
    pub name: &'a str,
    /// Physical unit.
    pub unit: &'a str,
    /// How the values are stored.
    pub storage: Mdf4Storage,
    /// One value per record, as many as the master has.
    pub values: &'a [f64],
}

/// One channel group: a master and its columns, written as one data group.
#[derive(Debug, Clone, PartialEq)]
pub struct Mdf4Group<'a> {
    /// Acquisition name (`cg_tx_acq_name`), e.g. `spectrum acc_pinion`.
    pub name: &'a str,
    /// Comment (`cg_md_comment`), empty for none.
    pub comment: &'a str,
    /// The master channel.
    pub master: Mdf4Master<'a>,
    /// The value channels.
    pub columns: Vec<Mdf4Column<'a>>,
}

/// What the file says about itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mdf4Header<'a> {
    /// Start of the measurement, s since the Unix epoch (UTC); `None` writes 0.
    pub start_unix_s: Option<f64>,
    /// Header comment (`hd_md_comment`), e.g. the recording the data come from.
    pub comment: &'a str,
    /// File history comment: what wrote the file (e.g. `axlediag analyze --export mdf4`).
    pub history: &'a str,
}

/// Text with `&`, `<`, `>` escaped for an XML element.
fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// The metadata blocks of a file being laid out in memory.
struct Meta {
    bytes: Vec<u8>,
}

impl Meta {
    /// Appends a block (8-byte aligned) and returns its address.
    fn block(&mut self, id: &[u8; 4], links: &[u64], data: &[u8]) -> u64 {
        while self.bytes.len() % 8 != 0 {
            self.bytes.push(0);
        }
        let at = self.bytes.len() as u64;
        let len = 24 + 8 * links.len() + data.len();
        self.bytes.extend_from_slice(id);
        self.bytes.extend(0u32.to_le_bytes());
        self.bytes.extend((len as u64).to_le_bytes());
        self.bytes.extend((links.len() as u64).to_le_bytes());
        for l in links {
            self.bytes.extend(l.to_le_bytes());
        }
        self.bytes.extend_from_slice(data);
        at
    }

    /// A `##TX` (or `##MD` for `md`) block of `text`, NUL-terminated and padded to 8 bytes;
    /// 0 (NIL) for empty text.
    fn text(&mut self, text: &str, md: bool) -> u64 {
        if text.is_empty() {
            return 0;
        }
        let mut data = text.as_bytes().to_vec();
        data.push(0);
        while data.len() % 8 != 0 {
            data.push(0);
        }
        self.block(if md { b"##MD" } else { b"##TX" }, &[], &data)
    }

    /// A `##CN` block.
    #[allow(clippy::too_many_arguments)]
    fn channel(
        &mut self,
        next: u64,
        name: u64,
        conversion: u64,
        unit: u64,
        cn_type: u8,
        sync: u8,
        data_type: u8,
        byte_offset: u32,
        bits: u32,
    ) -> u64 {
        let mut d = vec![cn_type, sync, data_type, 0];
        d.extend(byte_offset.to_le_bytes());
        d.extend(bits.to_le_bytes());
        d.extend(0u32.to_le_bytes()); // cn_flags
        d.extend(0u32.to_le_bytes()); // cn_inval_bit_pos
        d.extend([0u8, 0]); // cn_precision, reserved
        d.extend(0u16.to_le_bytes()); // cn_attachment_count
        d.extend([0u8; 48]); // raw range, limits, extended limits
        self.block(b"##CN", &[next, 0, name, 0, conversion, 0, unit, 0], &d)
    }
}

/// The bytes of the identification block.
fn identification() -> Vec<u8> {
    let mut id = Vec::with_capacity(64);
    id.extend_from_slice(b"MDF     4.10    axlediag");
    id.extend([0u8; 4]);
    id.extend(410u16.to_le_bytes());
    id.extend([0u8; 30]);
    id.extend([0u8; 4]);
    id
}

/// Checks that every column has as many values as its group's master.
fn check_lengths(groups: &[Mdf4Group]) -> Result<()> {
    for g in groups {
        for c in &g.columns {
            if c.values.len() != g.master.values.len() {
                return Err(Error::InvalidArgument {
                    name: format!("values of MDF4 column `{}` of group `{}`", c.name, g.name),
                    value: c.values.len().to_string(),
                    allowed: format!(
                        "{} values, as its master `{}`",
                        g.master.values.len(),
                        g.master.name
                    ),
                });
            }
        }
    }
    Ok(())
}

/// Writes `groups` as an MDF 4.10 file to `w`: one data group per group, records sorted and
/// uncompressed, each group's master first in its records, a file history entry naming axlediag.
///
/// # Errors
/// [`Error::InvalidArgument`] for a column whose length differs from its master's; the
/// writer's I/O errors as [`Error::Io`] naming `name`.
pub fn write_mdf4_to(
    mut w: impl Write,
    name: &Path,
    groups: &[Mdf4Group],
    header: &Mdf4Header,
) -> Result<()> {
    check_lengths(groups)?;
    let mut meta = Meta {
        bytes: identification(),
    };
    // The header block comes right after the identification; its links are set at the end.
    let hd_at = meta.block(b"##HD", &[0; 6], &[0u8; 32]);
    let start_ns = header
        .start_unix_s
        .filter(|t| t.is_finite() && *t >= 0.0)
        .map_or(0u64, |t| (t * 1e9).round() as u64);
    let fh_md = meta.text(
        &format!(
            "<FHcomment><TX>{}</TX><tool_id>axlediag</tool_id><tool_vendor>axlediag</tool_vendor><tool_version>{}</tool_version></FHcomment>",
            xml_escape(header.history),
            env!("CARGO_PKG_VERSION")
        ),
        true,
    );
    let mut fh = start_ns.to_le_bytes().to_vec();
    fh.extend([0u8; 8]); // tz offset, DST offset, time flags, reserved
    let fh_at = meta.block(b"##FH", &[0, fh_md], &fh);
    let hd_md = if header.comment.is_empty() {
        0
    } else {
        meta.text(
            &format!(
                "<HDcomment><TX>{}</TX></HDcomment>",
                xml_escape(header.comment)
            ),
            true,
        )
    };
    // Data groups from the last to the first, so each one's next link is known.
    let mut next_dg = 0u64;
    let mut data_links = Vec::with_capacity(groups.len());
    for g in groups.iter().rev() {
        let mut next_cn = 0u64;
        let mut offset: u32 = 8 + g
            .columns
            .iter()
            .map(|c| c.storage.bytes() as u32)
            .sum::<u32>();
        for c in g.columns.iter().rev() {
            offset -= c.storage.bytes() as u32;
            let name = meta.text(c.name, false);
            let unit = meta.text(c.unit, false);
            let (data_type, conversion) = match c.storage {
                Mdf4Storage::Float64 | Mdf4Storage::Float32 => (DT_FLOAT_LE, 0),
                Mdf4Storage::Int16 { factor } => {
                    let mut d = vec![1u8, 0]; // cc_type linear, precision
                    d.extend(0u16.to_le_bytes()); // cc_flags
                    d.extend(0u16.to_le_bytes()); // cc_ref_count
                    d.extend(2u16.to_le_bytes()); // cc_val_count
                    d.extend([0u8; 16]); // physical range
                    d.extend(0f64.to_le_bytes()); // P1 (offset)
                    d.extend(factor.to_le_bytes()); // P2 (factor)
                    (DT_SIGNED_LE, meta.block(b"##CC", &[0, 0, 0, 0], &d))
                }
            };
            let bits = 8 * c.storage.bytes() as u32;
            next_cn = meta.channel(
                next_cn, name, conversion, unit, 0, 0, data_type, offset, bits,
            );
        }
        let m = &g.master;
        let name = meta.text(m.name, false);
        let unit = meta.text(m.unit, false);
        let sync = match m.abscissa {
            Mdf4Abscissa::Time => SYNC_TIME,
            Mdf4Abscissa::Other => SYNC_INDEX,
        };
        let first_cn = meta.channel(next_cn, name, 0, unit, CN_MASTER, sync, DT_FLOAT_LE, 0, 64);
        let acq = meta.text(g.name, false);
        let comment = meta.text(g.comment, false);
        let record_bytes: u32 = 8 + g
            .columns
            .iter()
            .map(|c| c.storage.bytes() as u32)
            .sum::<u32>();
        let mut cg = 0u64.to_le_bytes().to_vec(); // cg_record_id
        cg.extend((m.values.len() as u64).to_le_bytes());
        cg.extend([0u8; 8]); // flags, path separator, reserved
        cg.extend(record_bytes.to_le_bytes());
        cg.extend(0u32.to_le_bytes()); // cg_inval_bytes
        let cg_at = meta.block(b"##CG", &[0, first_cn, acq, 0, 0, comment], &cg);
        let dg_at = meta.block(b"##DG", &[next_dg, cg_at, 0, 0], &[0u8; 8]);
        // dg_data is the third link: 24 header bytes + 2 links in.
        data_links.push(dg_at as usize + 24 + 16);
        next_dg = dg_at;
    }
    data_links.reverse();
    let patch = |meta: &mut Meta, at: usize, v: u64| {
        meta.bytes[at..at + 8].copy_from_slice(&v.to_le_bytes())
    };
    let hd_links = hd_at as usize + 24;
    patch(&mut meta, hd_links, next_dg);
    patch(&mut meta, hd_links + 8, fh_at);
    patch(&mut meta, hd_links + 40, hd_md);
    let hd_data = hd_links + 48;
    meta.bytes[hd_data..hd_data + 8].copy_from_slice(&start_ns.to_le_bytes());
    // The data blocks follow the metadata, each 8-byte aligned.
    let mut at = meta.bytes.len().next_multiple_of(8) as u64;
    let mut dt_at = Vec::with_capacity(groups.len());
    for (g, &link) in groups.iter().zip(&data_links) {
        let record_bytes = 8 + g.columns.iter().map(|c| c.storage.bytes()).sum::<usize>();
        let bytes = (record_bytes * g.master.values.len()) as u64;
        if bytes > 0 {
            patch(&mut meta, link, at);
        }
        dt_at.push((at, bytes));
        at = (at + 24 + bytes).next_multiple_of(8);
    }
    let io = |e: std::io::Error| Error::io(name, e);
    meta.bytes.resize(meta.bytes.len().next_multiple_of(8), 0);
    w.write_all(&meta.bytes).map_err(io)?;
    let mut written = meta.bytes.len() as u64;
    let mut rows = Vec::new();
    for (g, &(at, bytes)) in groups.iter().zip(&dt_at) {
        if bytes == 0 {
            continue;
        }
        debug_assert_eq!(written, at);
        let mut head = b"##DT".to_vec();
        head.extend(0u32.to_le_bytes());
        head.extend((24 + bytes).to_le_bytes());
        head.extend(0u64.to_le_bytes());
        w.write_all(&head).map_err(io)?;
        let n = g.master.values.len();
        for start in (0..n).step_by(WRITE_ROWS) {
            rows.clear();
            for i in start..(start + WRITE_ROWS).min(n) {
                rows.extend(g.master.values[i].to_le_bytes());
                for c in &g.columns {
                    let v = c.values[i];
                    match c.storage {
                        Mdf4Storage::Float64 => rows.extend(v.to_le_bytes()),
                        Mdf4Storage::Float32 => rows.extend((v as f32).to_le_bytes()),
                        Mdf4Storage::Int16 { factor } => {
                            let raw = (v / factor).round().clamp(-32767.0, 32767.0) as i16;
                            rows.extend(raw.to_le_bytes());
                        }
                    }
                }
            }
            w.write_all(&rows).map_err(io)?;
        }
        let end = at + 24 + bytes;
        let pad = end.next_multiple_of(8) - end;
        w.write_all(&[0u8; 8][..pad as usize]).map_err(io)?;
        written = end + pad;
    }
    w.flush().map_err(io)
}

/// Writes `groups` as an MDF 4.10 file at `path` (see [`write_mdf4_to`]).
///
/// # Errors
/// As [`write_mdf4_to`], and [`Error::Io`] when the file cannot be created.
pub fn write_mdf4_groups(path: &Path, groups: &[Mdf4Group], header: &Mdf4Header) -> Result<()> {
    crate::files::ensure_parent(path)?;
    let file = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
    write_mdf4_to(std::io::BufWriter::new(file), path, groups, header)
}
