//! Frame sources of the block-wise analysis: where a block's frames come from — a file read
//! block by block into buffers ([`Buffered`]) or a recording in memory ([`MemorySource`], slices,
//! never copies).

use crate::error::Result;
use crate::ingest::{Recording, RecordingReader};

/// Where blocks come from: a file reader (frames buffered as they are read) or a recording in
/// memory (blocks are slices of its channels, never copied). Frame indices are absolute.
pub(super) trait FrameSource {
    /// Makes frames up to `end` available, fewer at the end of the data; returns the end of
    /// what is available.
    fn fill(&mut self, end: usize) -> Result<usize>;
    /// Frames `start..end` of every channel; all must be available and not yet released.
    fn frames(&self, start: usize, end: usize) -> Vec<&[f64]>;
    /// Frames before `start` are no longer needed.
    fn release(&mut self, start: usize);
}

/// A file read block by block into one buffer per channel.
pub(super) struct Buffered<'a> {
    pub(super) reader: &'a mut RecordingReader,
    pub(super) buf: Vec<Vec<f64>>,
    /// Absolute index of `buf[_][0]`.
    pub(super) first: usize,
    pub(super) eof: bool,
}

impl FrameSource for Buffered<'_> {
    fn fill(&mut self, end: usize) -> Result<usize> {
        while !self.eof && self.first + self.buf[0].len() < end {
            let want = end - self.first - self.buf[0].len();
            if self.reader.next_block_into(&mut self.buf, want)? == 0 {
                self.eof = true;
            }
        }
        Ok(self.first + self.buf[0].len())
    }

    fn frames(&self, start: usize, end: usize) -> Vec<&[f64]> {
        self.buf
            .iter()
            .map(|c| &c[start - self.first..end - self.first])
            .collect()
    }

    fn release(&mut self, start: usize) {
        let drain = start.saturating_sub(self.first).min(self.buf[0].len());
        for c in &mut self.buf {
            c.drain(..drain);
        }
        self.first += drain;
    }
}

/// A recording in memory: blocks are slices of its channels.
pub(super) struct MemorySource<'a> {
    pub(super) rec: &'a Recording,
}

impl FrameSource for MemorySource<'_> {
    fn fill(&mut self, end: usize) -> Result<usize> {
        Ok(end.min(self.rec.frames()))
    }

    fn frames(&self, start: usize, end: usize) -> Vec<&[f64]> {
        self.rec
            .channels
            .iter()
            .map(|c| &c.samples[start..end])
            .collect()
    }

    fn release(&mut self, _start: usize) {}
}
