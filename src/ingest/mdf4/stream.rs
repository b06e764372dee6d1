//! A data group's records as one byte stream over its data blocks: `##DT` blocks read in
//! pieces straight from the file, `##DZ` blocks inflated (and un-transposed) one at a time, so at
//! most one block and one piece are in memory whatever the length of the recording.

use super::blocks::{FileBlocks, MAX_META_BLOCK_BYTES};
use crate::error::{Error, IngestError, Result};
use crate::ingest::wav::ReadSeek;
use flate2::bufread::ZlibDecoder;
use std::collections::HashSet;
use std::io::{Read, SeekFrom};
use std::path::Path;

/// Largest inflated `##DZ` block, bytes (writers use 4 MiB; a corrupt length could ask for 2⁶⁴).
pub(super) const MAX_DZ_BYTES: u64 = 256 << 20;

/// Most data blocks of one data group (a 1-hour file in asammdf's 4 MiB blocks has ~500).
const MAX_FRAGMENTS: usize = 1 << 20;

/// Bytes read from the file at a time from a `##DT` block.
const READ_PIECE_BYTES: u64 = 1 << 20;

/// How a data block stores its bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Storage {
    /// As they are (`##DT`).
    Plain,
    /// zlib-deflated (`##DZ`), `zip_bytes` long; `columns` for transposed deflate.
    Deflate {
        zip_bytes: u64,
        columns: Option<u32>,
    },
}

/// One data block of a data group.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Fragment {
    /// Where the block starts.
    pub block_at: u64,
    /// Where its (stored) data start.
    pub data_at: u64,
    /// Bytes of records it holds (inflated).
    pub bytes: u64,
    pub storage: Storage,
}

impl Fragment {
    fn block_name(&self) -> &'static str {
        match self.storage {
            Storage::Plain => "##DT",
            Storage::Deflate { .. } => "##DZ",
        }
    }
}

/// The data blocks linked from a data group's `dg_data` (`##DT`, `##DZ`, `##DL` chains, `##HL`),
/// in order.
///
/// # Errors
/// [`IngestError::Mdf4Truncated`] for a block or its data past the end of the file;
/// [`IngestError::Mdf4Format`] for another block id, a link cycle, a bad `##DZ` header;
/// [`IngestError::Mdf4Unsupported`] for column-oriented data (`##DV`, `##DI`), `##LD` lists and
/// zstd or LZ4 compression.
pub(super) fn fragments(fb: &mut FileBlocks, at: u64, group: &str) -> Result<Vec<Fragment>> {
    let mut out = Vec::new();
    if at == 0 {
        return Ok(out);
    }
    let from = format!("##DG of {group}");
    let ids: [&[u8; 4]; 7] = [
        b"##DT", b"##DZ", b"##DL", b"##HL", b"##DV", b"##DI", b"##LD",
    ];
    let head = fb.block(at, &ids, &from, 0)?;
    match &head.id {
        b"##HL" => {
            let hl = fb.block(at, &[b"##HL"], &from, 8)?;
            data_list(fb, hl.link(0), &format!("##HL of {group}"), group, &mut out)?;
        }
        b"##DL" => data_list(fb, at, &from, group, &mut out)?,
        _ => out.push(data_block(fb, at, &from, group)?),
    }
    Ok(out)
}

/// Appends the fragments of the `##DL` chain starting at `at`.
fn data_list(
    fb: &mut FileBlocks,
    mut at: u64,
    from: &str,
    group: &str,
    out: &mut Vec<Fragment>,
) -> Result<()> {
    let mut seen = HashSet::new();
    let mut from = from.to_string();
    while at != 0 {
        if !seen.insert(at) {
            return Err(fb.bad(
                "##DL",
                at,
                format!("dl_dl_next of {group}"),
                "a chain of data lists without cycles",
                "a link back to an earlier data list",
            ));
        }
        let dl = fb.block(at, &[b"##DL"], &from, MAX_META_BLOCK_BYTES)?;
        for (k, &link) in dl.links.iter().enumerate().skip(1) {
            if out.len() >= MAX_FRAGMENTS {
                return Err(fb.bad(
                    "##DL",
                    at,
                    format!("data blocks of {group}"),
                    format!("at most {MAX_FRAGMENTS}"),
                    format!("more than {MAX_FRAGMENTS}"),
                ));
            }
            if link != 0 {
                let from = format!("##DL at byte {at} (link {k})");
                out.push(data_block(fb, link, &from, group)?);
            }
        }
        from = format!("##DL at byte {at} (dl_dl_next)");
        at = dl.link(0);
    }
    Ok(())
}

/// The fragment of the `##DT` or `##DZ` block at `at`.
fn data_block(fb: &mut FileBlocks, at: u64, from: &str, group: &str) -> Result<Fragment> {
    let ids: [&[u8; 4]; 5] = [b"##DT", b"##DZ", b"##DV", b"##DI", b"##LD"];
    let b = fb.block(at, &ids, from, 24)?;
    let path = fb.path.clone();
    let links_bytes = 8 * b.links.len() as u64;
    let data_at = at + 24 + links_bytes;
    match &b.id {
        b"##DT" => Ok(Fragment {
            block_at: at,
            data_at,
            bytes: b.len - 24 - links_bytes,
            storage: Storage::Plain,
        }),
        b"##DZ" => {
            let original = [
                b.u8(&path, 0, "dz_org_block_type")?,
                b.u8(&path, 1, "dz_org_block_type")?,
            ];
            let zip_type = b.u8(&path, 2, "dz_zip_type")?;
            let columns = b.u32(&path, 4, "dz_zip_parameter")?;
            let bytes = b.u64(&path, 8, "dz_org_data_length")?;
            let zip_bytes = b.u64(&path, 16, "dz_data_length")?;
            if &original != b"DT" {
                return Err(fb.bad(
                    "##DZ",
                    at,
                    format!("dz_org_block_type in the data of {group}"),
                    "DT",
                    super::blocks::id_text(&original),
                ));
            }
            let columns = match zip_type {
                0 => None,
                1 if columns > 0 => Some(columns),
                1 => {
                    return Err(fb.bad(
                        "##DZ",
                        at,
                        "dz_zip_parameter (columns of the transposition)",
                        "at least 1",
                        "0",
                    ));
                }
                2..=5 => {
                    return Err(Error::Ingest(IngestError::Mdf4Unsupported {
                        path,
                        object: format!("##DZ block at byte {at} ({group})"),
                        feature: format!(
                            "{} compression (dz_zip_type {zip_type})",
                            if zip_type <= 3 { "zstd" } else { "LZ4" }
                        ),
                    }));
                }
                other => {
                    return Err(fb.bad(
                        "##DZ",
                        at,
                        "dz_zip_type",
                        "0 (deflate) or 1 (transposed deflate)",
                        other.to_string(),
                    ));
                }
            };
            if bytes > MAX_DZ_BYTES {
                return Err(fb.bad(
                    "##DZ",
                    at,
                    "dz_org_data_length",
                    format!("at most {MAX_DZ_BYTES} bytes"),
                    bytes.to_string(),
                ));
            }
            let room = b.len - 24 - links_bytes;
            // Deflate grows incompressible data by 5 bytes per 16 KiB stored block.
            let worst = bytes + bytes / 1024 + 64;
            if zip_bytes > worst {
                return Err(fb.bad(
                    "##DZ",
                    at,
                    "dz_data_length",
                    format!("at most {worst} bytes for {bytes} bytes deflated"),
                    zip_bytes.to_string(),
                ));
            }
            if zip_bytes > room.saturating_sub(24) {
                return Err(fb.bad(
                    "##DZ",
                    at,
                    "dz_data_length",
                    format!(
                        "at most {} bytes (the block is {} bytes long)",
                        room.saturating_sub(24),
                        b.len
                    ),
                    zip_bytes.to_string(),
                ));
            }
            Ok(Fragment {
                block_at: at,
                data_at: data_at + 24,
                bytes,
                storage: Storage::Deflate { zip_bytes, columns },
            })
        }
        other => Err(Error::Ingest(IngestError::Mdf4Unsupported {
            path,
            object: format!("{} block at byte {at} ({group})", b.name()),
            feature: match other {
                b"##LD" => "list data blocks (##LD, MDF 4.2)".to_string(),
                _ => "column-oriented data (##DV/##DI, MDF 4.2)".to_string(),
            },
        })),
    }
}

/// Inverse of the MDF transposition of `data` into `columns` columns: the first
/// `rows × columns` bytes were stored column by column, the rest as they are.
fn untranspose(data: &mut [u8], columns: usize) {
    let rows = data.len() / columns;
    if rows < 2 || columns < 2 {
        return;
    }
    let stored = data[..rows * columns].to_vec();
    for (c, col) in stored.chunks_exact(rows).enumerate() {
        for (r, &b) in col.iter().enumerate() {
            data[r * columns + c] = b;
        }
    }
}

/// A data group's bytes, delivered in order across its fragments.
#[derive(Debug, Clone)]
pub(super) struct ByteStream {
    fragments: Vec<Fragment>,
    /// The next fragment to open.
    next: usize,
    /// Of the open plain fragment: where its unread bytes start, and how many.
    plain_at: u64,
    plain_left: u64,
    buf: Vec<u8>,
    /// Bytes of `buf` already consumed.
    start: usize,
}

impl ByteStream {
    pub fn new(fragments: Vec<Fragment>) -> Self {
        ByteStream {
            fragments,
            next: 0,
            plain_at: 0,
            plain_left: 0,
            buf: Vec::new(),
            start: 0,
        }
    }

    /// Bytes of records the fragments hold.
    pub fn total_bytes(&self) -> u64 {
        self.fragments.iter().map(|f| f.bytes).sum()
    }

    /// The bytes available now (after [`Self::fill`]).
    pub fn available(&self) -> &[u8] {
        &self.buf[self.start..]
    }

    /// Marks `n` available bytes as used.
    pub fn consume(&mut self, n: usize) {
        self.start = (self.start + n).min(self.buf.len());
    }

    /// Makes at least `n` bytes available, fewer only at the end of the data; returns how many.
    ///
    /// # Errors
    /// [`Error::Io`]; [`IngestError::Mdf4Format`] for a `##DZ` block that does not inflate to its
    /// stated length.
    pub fn fill(&mut self, r: &mut dyn ReadSeek, path: &Path, n: usize) -> Result<usize> {
        if self.buf.len() - self.start >= n {
            return Ok(self.buf.len() - self.start);
        }
        if self.start > 0 {
            self.buf.drain(..self.start);
            self.start = 0;
        }
        while self.buf.len() < n {
            if self.plain_left > 0 {
                let want = ((n - self.buf.len()) as u64)
                    .max(READ_PIECE_BYTES)
                    .min(self.plain_left);
                let old = self.buf.len();
                self.buf.resize(old + want as usize, 0);
                r.seek(SeekFrom::Start(self.plain_at))
                    .and_then(|_| r.read_exact(&mut self.buf[old..]))
                    .map_err(|e| Error::io(path, e))?;
                self.plain_at += want;
                self.plain_left -= want;
                continue;
            }
            let Some(f) = self.fragments.get(self.next).copied() else {
                break;
            };
            self.next += 1;
            match f.storage {
                Storage::Plain => {
                    self.plain_at = f.data_at;
                    self.plain_left = f.bytes;
                }
                Storage::Deflate { zip_bytes, columns } => {
                    self.inflate(r, path, f, zip_bytes, columns)?;
                }
            }
        }
        Ok(self.buf.len())
    }

    /// Appends the inflated bytes of `##DZ` fragment `f`.
    fn inflate(
        &mut self,
        r: &mut dyn ReadSeek,
        path: &Path,
        f: Fragment,
        zip_bytes: u64,
        columns: Option<u32>,
    ) -> Result<()> {
        let mut zipped = vec![0u8; zip_bytes as usize];
        r.seek(SeekFrom::Start(f.data_at))
            .and_then(|_| r.read_exact(&mut zipped))
            .map_err(|e| Error::io(path, e))?;
        let old = self.buf.len();
        self.buf.reserve(f.bytes as usize);
        let got = ZlibDecoder::new(&zipped[..])
            .take(f.bytes + 1)
            .read_to_end(&mut self.buf);
        let inflated = self.buf.len() - old;
        if got.is_err() || inflated as u64 != f.bytes {
            self.buf.truncate(old);
            return Err(Error::Ingest(IngestError::Mdf4Format {
                path: path.to_path_buf(),
                block: f.block_name(),
                offset: f.block_at,
                what: "deflated data".to_string(),
                expected: format!("a zlib stream of {} bytes (dz_org_data_length)", f.bytes),
                actual: match got {
                    Err(e) => format!("{e} after {inflated} bytes"),
                    Ok(_) => format!("{inflated} bytes"),
                },
            }));
        }
        if let Some(c) = columns {
            untranspose(&mut self.buf[old..], c as usize);
        }
        Ok(())
    }

    /// Skips `n` bytes, passing over whole fragments without reading them.
    ///
    /// # Errors
    /// As [`Self::fill`].
    pub fn skip(&mut self, r: &mut dyn ReadSeek, path: &Path, mut n: u64) -> Result<()> {
        let have = (self.buf.len() - self.start) as u64;
        if n <= have {
            self.start += n as usize;
            return Ok(());
        }
        n -= have;
        self.buf.clear();
        self.start = 0;
        let plain = n.min(self.plain_left);
        self.plain_at += plain;
        self.plain_left -= plain;
        n -= plain;
        while n > 0 {
            let Some(f) = self.fragments.get(self.next).copied() else {
                return Ok(());
            };
            self.next += 1;
            if f.bytes <= n {
                n -= f.bytes;
                continue;
            }
            match f.storage {
                Storage::Plain => {
                    self.plain_at = f.data_at + n;
                    self.plain_left = f.bytes - n;
                }
                Storage::Deflate { zip_bytes, columns } => {
                    self.inflate(r, path, f, zip_bytes, columns)?;
                    self.start = n as usize;
                }
            }
            return Ok(());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn untranspose_restores_rows_and_keeps_the_tail() {
        // Rows [1 2 3] [4 5 6], then a tail byte 7, stored column by column: 1 4 2 5 3 6 7.
        let mut d = vec![1, 4, 2, 5, 3, 6, 7];
        untranspose(&mut d, 3);
        assert_eq!(d, [1, 2, 3, 4, 5, 6, 7]);
    }
}
