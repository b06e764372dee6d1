//! MDF4 blocks as they lie in the file: the common header (`##XX`, length, link count), the
//! links and the data section, read with every offset and length checked against the file.

use crate::error::{Error, IngestError, Result};
use crate::ingest::wav::ReadSeek;
use std::io::SeekFrom;
use std::path::{Path, PathBuf};

/// Length of the common block header (id, reserved, length, link count), bytes.
pub(super) const HEADER_BYTES: u64 = 24;

/// Largest metadata block read (HD, DG, CG, CN, CC, TX, MD, DL, HL), bytes: far above any real
/// block (a CC table of 65 535 pairs is 1 MiB), far below what a corrupt length could ask for.
pub(super) const MAX_META_BLOCK_BYTES: u64 = 16 << 20;

/// One block: its id, where it starts, its links and its data section.
#[derive(Debug, Clone)]
pub(super) struct Block {
    /// The four-character id, e.g. `##CN`.
    pub id: [u8; 4],
    /// Byte offset of the block in the file.
    pub at: u64,
    /// Block length from the header, bytes.
    pub len: u64,
    /// The links, in file order.
    pub links: Vec<u64>,
    /// The data section (after the links), as far as it was read.
    pub data: Vec<u8>,
}

/// The id as text, for messages (`##CN`, or the bytes escaped).
pub(super) fn id_text(id: &[u8]) -> String {
    id.iter()
        .map(|&b| {
            if b.is_ascii_graphic() {
                (b as char).to_string()
            } else {
                format!("\\x{b:02X}")
            }
        })
        .collect()
}

/// The ids of the MDF 4 block types, for errors that name a block.
const BLOCK_IDS: [&str; 25] = [
    "##HD", "##FH", "##CH", "##AT", "##EV", "##DG", "##CG", "##SI", "##CN", "##CC", "##CA", "##DT",
    "##SR", "##RD", "##SD", "##DL", "##LD", "##DZ", "##HL", "##DV", "##DI", "##RV", "##RI", "##TX",
    "##MD",
];

/// The id `id` as a static name (`unknown block` for an id the standard does not define).
pub(super) fn static_name(id: &[u8]) -> &'static str {
    BLOCK_IDS
        .iter()
        .find(|b| b.as_bytes() == id)
        .copied()
        .unwrap_or("unknown")
}

impl Block {
    /// The id as text.
    pub fn name(&self) -> &'static str {
        static_name(&self.id)
    }

    /// Link `i`, 0 (NIL) when the block has fewer links.
    pub fn link(&self, i: usize) -> u64 {
        self.links.get(i).copied().unwrap_or(0)
    }

    /// The data section's bytes `at..at + n`, or a typed error naming `what`.
    fn bytes(&self, path: &Path, at: usize, n: usize, what: &str) -> Result<&[u8]> {
        self.data.get(at..at + n).ok_or_else(|| {
            Error::Ingest(IngestError::Mdf4Format {
                path: path.to_path_buf(),
                block: self.name(),
                offset: self.at,
                what: what.to_string(),
                expected: format!(
                    "a data section of at least {} bytes after {} links",
                    at + n,
                    self.links.len()
                ),
                actual: format!("{} bytes", self.data.len()),
            })
        })
    }

    pub fn u8(&self, path: &Path, at: usize, what: &str) -> Result<u8> {
        Ok(self.bytes(path, at, 1, what)?[0])
    }

    pub fn u16(&self, path: &Path, at: usize, what: &str) -> Result<u16> {
        let b = self.bytes(path, at, 2, what)?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    }

    pub fn u32(&self, path: &Path, at: usize, what: &str) -> Result<u32> {
        let b = self.bytes(path, at, 4, what)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    pub fn u64(&self, path: &Path, at: usize, what: &str) -> Result<u64> {
        let b = self.bytes(path, at, 8, what)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(u64::from_le_bytes(a))
    }

    pub fn f64(&self, path: &Path, at: usize, what: &str) -> Result<f64> {
        Ok(f64::from_bits(self.u64(path, at, what)?))
    }
}

/// `xml` with its `<…>` tags left out, trimmed.
fn without_tags(xml: &str) -> String {
    let mut out = String::with_capacity(xml.len());
    let mut in_tag = false;
    for c in xml.chars() {
        match c {
            '<' => in_tag = true,
            '>' => in_tag = false,
            c if !in_tag => out.push(c),
            _ => {}
        }
    }
    out.trim().to_string()
}

/// The file being walked: a seekable source, its length and its name for messages.
pub(super) struct FileBlocks<'a> {
    pub r: &'a mut dyn ReadSeek,
    pub file_bytes: u64,
    pub path: PathBuf,
}

impl FileBlocks<'_> {
    /// A [`IngestError::Mdf4Format`] about block `block` at `offset`.
    pub fn bad(
        &self,
        block: &'static str,
        offset: u64,
        what: impl Into<String>,
        expected: impl Into<String>,
        actual: impl Into<String>,
    ) -> Error {
        Error::Ingest(IngestError::Mdf4Format {
            path: self.path.clone(),
            block,
            offset,
            what: what.into(),
            expected: expected.into(),
            actual: actual.into(),
        })
    }

    /// A [`IngestError::Mdf4Truncated`] about `block` at `offset` that needs `needed_bytes`.
    pub fn truncated(&self, block: impl Into<String>, offset: u64, needed_bytes: u64) -> Error {
        Error::Ingest(IngestError::Mdf4Truncated {
            path: self.path.clone(),
            block: block.into(),
            offset,
            needed_bytes,
            file_bytes: self.file_bytes,
        })
    }

    /// Reads `n` bytes at `at`, which the caller has checked lie within the file.
    pub fn read_at(&mut self, at: u64, n: usize) -> Result<Vec<u8>> {
        let mut buf = vec![0u8; n];
        self.r
            .seek(SeekFrom::Start(at))
            .and_then(|_| self.r.read_exact(&mut buf))
            .map_err(|e| Error::io(&self.path, e))?;
        Ok(buf)
    }

    /// Reads the block at `at`, which `from` links to; its id must be one of `expect`. The data
    /// section is read up to `max_data` bytes (the rest of a data block stays in the file).
    ///
    /// # Errors
    /// [`IngestError::Mdf4Truncated`] for a block past the end of the file;
    /// [`IngestError::Mdf4Format`] for another id, a length shorter than its links or longer
    /// than [`MAX_META_BLOCK_BYTES`] (for metadata), or a link count that does not fit.
    pub fn block(
        &mut self,
        at: u64,
        expect: &[&[u8; 4]],
        from: &str,
        max_data: u64,
    ) -> Result<Block> {
        let expected_ids = || {
            expect
                .iter()
                .map(|e| id_text(&e[..]))
                .collect::<Vec<_>>()
                .join(" or ")
        };
        let what = format!("{} block linked from {from}", expected_ids());
        let header_end = at.saturating_add(HEADER_BYTES);
        if header_end > self.file_bytes {
            return Err(self.truncated(what, at, header_end));
        }
        let head = self.read_at(at, HEADER_BYTES as usize)?;
        let mut id = [0u8; 4];
        id.copy_from_slice(&head[0..4]);
        if !expect.iter().any(|e| **e == id) {
            return Err(self.bad(
                expect.first().map_or("unknown", |e| static_name(&e[..])),
                at,
                format!("block id (linked from {from})"),
                expected_ids(),
                id_text(&id),
            ));
        }
        let name = static_name(&id);
        let u64_at = |i: usize| {
            let mut a = [0u8; 8];
            a.copy_from_slice(&head[i..i + 8]);
            u64::from_le_bytes(a)
        };
        let len = u64_at(8);
        let links_nr = u64_at(16);
        let links_bytes = links_nr.saturating_mul(8);
        if len < HEADER_BYTES || links_bytes > len - HEADER_BYTES {
            return Err(self.bad(
                name,
                at,
                "block length",
                format!(
                    "at least {} bytes (the header and {links_nr} links)",
                    HEADER_BYTES.saturating_add(links_bytes)
                ),
                len.to_string(),
            ));
        }
        let end = at.saturating_add(len);
        if end > self.file_bytes {
            return Err(self.truncated(format!("{name} block linked from {from}"), at, end));
        }
        let data_len = len - HEADER_BYTES - links_bytes;
        let read_data = data_len.min(max_data);
        if links_bytes + read_data > MAX_META_BLOCK_BYTES {
            return Err(self.bad(
                name,
                at,
                "block length",
                format!("at most {MAX_META_BLOCK_BYTES} bytes for a metadata block"),
                len.to_string(),
            ));
        }
        let body = self.read_at(at + HEADER_BYTES, (links_bytes + read_data) as usize)?;
        let links = body[..links_bytes as usize]
            .chunks_exact(8)
            .map(|c| {
                let mut a = [0u8; 8];
                a.copy_from_slice(c);
                u64::from_le_bytes(a)
            })
            .collect();
        Ok(Block {
            id,
            at,
            len,
            links,
            data: body[links_bytes as usize..].to_vec(),
        })
    }

    /// The text of a `##TX` or `##MD` block at `at` (empty for NIL), up to its first NUL; for
    /// `##MD`, the content of its first `<TX>` element, else its text without tags.
    pub fn text(&mut self, at: u64, from: &str) -> Result<String> {
        let (text, is_md) = self.raw_text(at, from)?;
        if is_md {
            return Ok(match (text.find("<TX>"), text.find("</TX>")) {
                (Some(s), Some(e)) if e >= s + 4 => text[s + 4..e].trim().to_string(),
                _ => without_tags(&text),
            });
        }
        Ok(text)
    }

    /// The text of a `##TX` or `##MD` block at `at` (empty for NIL) up to its first NUL, as
    /// stored (XML for `##MD`), and whether it is an `##MD` block.
    pub fn raw_text(&mut self, at: u64, from: &str) -> Result<(String, bool)> {
        if at == 0 {
            return Ok((String::new(), false));
        }
        let b = self.block(at, &[b"##TX", b"##MD"], from, MAX_META_BLOCK_BYTES)?;
        let end = b.data.iter().position(|&c| c == 0).unwrap_or(b.data.len());
        let text = String::from_utf8_lossy(&b.data[..end]).into_owned();
        Ok((text, &b.id == b"##MD"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    fn tx(text: &str) -> Vec<u8> {
        let mut data = text.as_bytes().to_vec();
        data.push(0);
        while data.len() % 8 != 0 {
            data.push(0);
        }
        let mut b = b"##TX".to_vec();
        b.extend(0u32.to_le_bytes());
        b.extend(((24 + data.len()) as u64).to_le_bytes());
        b.extend(0u64.to_le_bytes());
        b.extend(data);
        b
    }

    #[test]
    fn text_blocks_end_at_the_first_nul_and_md_gives_its_tx_element() -> Result<()> {
        // Offset 0 is the identification block in a real file: a link 0 is NIL.
        let mut file = vec![0u8; 8];
        file.extend(tx("acc_pinion"));
        let md_at = file.len() as u64;
        let mut md = tx("<CNcomment><TX>m/s^2</TX></CNcomment>");
        md[0..4].copy_from_slice(b"##MD");
        file.extend(md);
        let n = file.len() as u64;
        let mut c = Cursor::new(file);
        let mut fb = FileBlocks {
            r: &mut c,
            file_bytes: n,
            path: PathBuf::from("t.mf4"),
        };
        assert_eq!(fb.text(8, "test")?, "acc_pinion");
        assert_eq!(fb.text(md_at, "test")?, "m/s^2");
        assert_eq!(fb.text(0, "test")?, "");
        assert_eq!(without_tags("<CNunit> N*m <x/></CNunit>"), "N*m");
        Ok(())
    }

    #[test]
    fn a_link_past_the_end_and_a_wrong_id_are_typed_errors() {
        let file = tx("x");
        let n = file.len() as u64;
        let mut c = Cursor::new(file);
        let mut fb = FileBlocks {
            r: &mut c,
            file_bytes: n,
            path: PathBuf::from("t.mf4"),
        };
        let e = fb
            .block(n - 8, &[b"##TX"], "test", 0)
            .expect_err("past end");
        assert!(
            matches!(e, Error::Ingest(IngestError::Mdf4Truncated { .. })),
            "{e:?}"
        );
        let e = fb.block(0, &[b"##CN"], "test", 0).expect_err("wrong id");
        assert!(
            matches!(&e, Error::Ingest(IngestError::Mdf4Format { actual, .. }) if actual == "##TX"),
            "{e:?}"
        );
    }
}
