//! An open MDF4 file as a recording source: its channels for [`super::super::file_channels`],
//! each group's time base, and the selected channels' samples block by block.

use super::blocks::FileBlocks;
use super::conversion::Conversion;
use super::decode::{Decode, Field, raw_values};
use super::layout::{DataGroup, FileLayout, Group, RecordSize, Status, walk};
use super::stream::{ByteStream, MAX_DZ_BYTES};
use crate::error::{Error, IngestError, Result};
use crate::ingest::ChannelSpec;
use crate::ingest::file_channels::{FileChannel, guess};
use crate::ingest::tdms::rate_of_increment;
use crate::ingest::wav::ReadSeek;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Records decoded at a time: about this many bytes of them, so a chunk stays in cache.
const CHUNK_BYTES: usize = 256 << 10;

/// Relative tolerance of one master step against the group's step.
const STEP_REL_TOL: f64 = 1e-6;

/// What is known of a group's time base at opening.
#[derive(Debug, Clone, Copy, Default)]
struct TimeBase {
    /// Time of the first record, s.
    t0_s: Option<f64>,
    /// `(records − 1) / (t_last − t_first)`, Hz, when that is finite and > 0.
    rate_hz: Option<f64>,
}

/// The records of one channel group, one after the other.
enum Records {
    /// A data group without record IDs: its byte stream is the group's records.
    Sorted(ByteStream),
    /// A data group with record IDs: every record is walked, this group's ones copied out.
    Unsorted(Walker),
}

/// Walks the records of a data group with record IDs.
struct Walker {
    stream: ByteStream,
    id_len: usize,
    /// Bytes of the data group's data consumed so far.
    pos: u64,
}

impl Walker {
    /// The next record: its ID and payload length; the payload is
    /// `self.stream.available()[self.id_len..][..len]`. `None` at the end of the data.
    fn next(
        &mut self,
        r: &mut dyn ReadSeek,
        path: &Path,
        dg: &DataGroup,
    ) -> Result<Option<(u64, usize)>> {
        let have = self.stream.fill(r, path, self.id_len)?;
        if have == 0 {
            return Ok(None);
        }
        let cut = |what: &str, needed: usize, have: usize| {
            Error::Ingest(IngestError::Mdf4Format {
                path: path.to_path_buf(),
                block: "##DG",
                offset: dg.at,
                what: format!("{what} at byte {} of its data", self.pos),
                expected: format!("{needed} bytes"),
                actual: format!("{have} bytes before the end of the data"),
            })
        };
        if have < self.id_len {
            return Err(cut("record ID", self.id_len, have));
        }
        let b = self.stream.available();
        let mut id = [0u8; 8];
        id[..self.id_len].copy_from_slice(&b[..self.id_len]);
        let id = u64::from_le_bytes(id);
        let len = match dg.record_sizes.get(&id) {
            Some(RecordSize::Fixed(n)) => *n,
            Some(RecordSize::Variable) => {
                let have = self.stream.fill(r, path, self.id_len + 4)?;
                if have < self.id_len + 4 {
                    return Err(cut("signal data length", self.id_len + 4, have));
                }
                let b = &self.stream.available()[self.id_len..];
                let n = u64::from(u32::from_le_bytes([b[0], b[1], b[2], b[3]]));
                if n > MAX_DZ_BYTES {
                    return Err(Error::Ingest(IngestError::Mdf4Format {
                        path: path.to_path_buf(),
                        block: "##DG",
                        offset: dg.at,
                        what: format!("signal data length at byte {} of its data", self.pos),
                        expected: format!("at most {MAX_DZ_BYTES} bytes"),
                        actual: n.to_string(),
                    }));
                }
                4 + n as usize
            }
            None => {
                let mut ids: Vec<u64> = dg.record_sizes.keys().copied().collect();
                ids.sort_unstable();
                return Err(Error::Ingest(IngestError::Mdf4Format {
                    path: path.to_path_buf(),
                    block: "##DG",
                    offset: dg.at,
                    what: format!("record ID at byte {} of its data", self.pos),
                    expected: format!("one of its channel groups' IDs {ids:?}"),
                    actual: id.to_string(),
                }));
            }
        };
        let have = self.stream.fill(r, path, self.id_len + len)?;
        if have < self.id_len + len {
            return Err(cut(&format!("record {id}"), self.id_len + len, have));
        }
        Ok(Some((id, len)))
    }

    fn payload(&self, len: usize) -> &[u8] {
        &self.stream.available()[self.id_len..self.id_len + len]
    }

    fn advance(&mut self, len: usize) {
        self.stream.consume(self.id_len + len);
        self.pos += (self.id_len + len) as u64;
    }
}

/// The selected channels of one group and where its reading stands.
struct GroupReader {
    group: usize,
    records: Records,
    staging: Vec<u8>,
    /// Index of the next record.
    next_index: u64,
    /// Time of the previous record, s, for the step check.
    prev_t_s: Option<f64>,
}

impl GroupReader {
    /// `k` records of the group, `record_bytes` apart.
    fn chunk(
        &mut self,
        r: &mut dyn ReadSeek,
        path: &Path,
        dg: &DataGroup,
        g: &Group,
        k: usize,
    ) -> Result<&[u8]> {
        let want = k * g.record_bytes;
        match &mut self.records {
            Records::Sorted(s) => {
                let have = s.fill(r, path, want)?;
                if have < want {
                    return Err(short_data(
                        path,
                        dg,
                        g,
                        self.next_index + (have / g.record_bytes.max(1)) as u64,
                    ));
                }
                Ok(&s.available()[..want])
            }
            Records::Unsorted(w) => {
                self.staging.clear();
                while self.staging.len() < want {
                    let Some((id, len)) = w.next(r, path, dg)? else {
                        let got =
                            self.next_index + (self.staging.len() / g.record_bytes.max(1)) as u64;
                        return Err(short_data(path, dg, g, got));
                    };
                    if id == g.record_id {
                        self.staging.extend_from_slice(w.payload(len));
                    }
                    w.advance(len);
                }
                Ok(&self.staging)
            }
        }
    }

    /// Marks `k` records as read.
    fn done(&mut self, k: usize, record_bytes: usize) {
        if let Records::Sorted(s) = &mut self.records {
            s.consume(k * record_bytes);
        }
        self.next_index += k as u64;
    }
}

/// The error for a group whose data hold fewer records than `cg_cycle_count`.
fn short_data(path: &Path, dg: &DataGroup, g: &Group, records: u64) -> Error {
    Error::Ingest(IngestError::Mdf4Format {
        path: path.to_path_buf(),
        block: "##DG",
        offset: dg.at,
        what: format!("records of {}", g.label()),
        expected: format!(
            "{} records of {} bytes (cg_cycle_count)",
            g.cycles, g.record_bytes
        ),
        actual: format!("{records} records in its data blocks"),
    })
}

/// One output channel: its group reader, its channel within the group, its gain.
struct Output {
    reader: usize,
    channel: usize,
    gain: f64,
    name: String,
}

/// An open MDF4 file delivering the selected channels' samples block by block.
pub(crate) struct Mdf4Source {
    path: PathBuf,
    reader: Box<dyn ReadSeek>,
    layout: FileLayout,
    time: Vec<TimeBase>,
    /// Records each group's data hold.
    records: Vec<u64>,
    file_channels: Vec<FileChannel>,
    /// `(group, channel)` of each file channel.
    refs: Vec<(usize, usize)>,
    readers: Vec<GroupReader>,
    outputs: Vec<Output>,
    /// The step the time masters must keep, s.
    dt_s: f64,
    frames_read: u64,
    total_frames: u64,
    scratch: Vec<f64>,
}

/// The physical value of a group's master at the start of `recs` (record `index`).
fn master_value(g: &Group, recs: &[u8], index: u64) -> Option<f64> {
    let m = g.master?;
    let Status::Numeric { field, conversion } = &g.channels[m].status else {
        return None;
    };
    let mut v = Vec::with_capacity(1);
    if field.decode != Decode::Index && recs.len() < field.byte_offset + field.decode.bytes() {
        return None;
    }
    raw_values(recs, g.record_bytes.max(1), 1, *field, index, &mut v);
    v.first().map(|&x| conversion.apply(x))
}

/// The smallest step a master can resolve, s: one raw count for integers.
fn master_resolution_s(field: Field, conversion: &Conversion) -> f64 {
    if !field.decode.is_integer() {
        return 0.0;
    }
    conversion.linear().map_or(0.0, |(a, _)| a.abs())
}

impl Mdf4Source {
    /// Walks the file's metadata, counts each group's records and reads its first and last time
    /// stamps; no channel is selected until [`Self::set_specs`].
    ///
    /// # Errors
    /// As [`walk`]; the record errors of data groups with record IDs.
    pub(crate) fn from_reader(
        mut source: Box<dyn ReadSeek>,
        file_bytes: u64,
        path: &Path,
    ) -> Result<Self> {
        let layout = {
            let mut fb = FileBlocks {
                r: &mut *source,
                file_bytes,
                path: path.to_path_buf(),
            };
            walk(&mut fb)?
        };
        let mut records = vec![0u64; layout.groups.len()];
        let mut first_last: Vec<(Vec<u8>, Vec<u8>)> = vec![Default::default(); layout.groups.len()];
        let mut members_of: Vec<Vec<usize>> = vec![Vec::new(); layout.data_groups.len()];
        for (gi, g) in layout.groups.iter().enumerate() {
            members_of[g.dg].push(gi);
        }
        for (dg, members) in layout.data_groups.iter().zip(&members_of) {
            if dg.record_id_len == 0 {
                for &gi in members {
                    let g = &layout.groups[gi];
                    let s = ByteStream::new(dg.fragments.clone());
                    records[gi] = s.total_bytes() / g.record_bytes.max(1) as u64;
                    let n = records[gi].min(g.cycles);
                    if n > 0 && g.record_bytes > 0 && g.master.is_some() {
                        first_last[gi] =
                            sorted_first_last(&mut *source, path, s, g.record_bytes, n)?;
                    }
                }
            } else {
                let by_id: HashMap<u64, usize> = members
                    .iter()
                    .map(|&g| (layout.groups[g].record_id, g))
                    .collect();
                let mut w = Walker {
                    stream: ByteStream::new(dg.fragments.clone()),
                    id_len: dg.record_id_len,
                    pos: 0,
                };
                while let Some((id, len)) = w.next(&mut *source, path, dg)? {
                    if let Some(&gi) = by_id.get(&id) {
                        records[gi] += 1;
                        if layout.groups[gi].master.is_some()
                            && records[gi] <= layout.groups[gi].cycles
                        {
                            let fl = &mut first_last[gi];
                            if records[gi] == 1 {
                                fl.0 = w.payload(len).to_vec();
                            }
                            fl.1.clear();
                            fl.1.extend_from_slice(w.payload(len));
                        }
                    }
                    w.advance(len);
                }
            }
        }
        let time = layout
            .groups
            .iter()
            .enumerate()
            .map(|(gi, g)| {
                let n = records[gi].min(g.cycles);
                time_base(g, n, &first_last[gi])
            })
            .collect();
        let mut s = Mdf4Source {
            path: path.to_path_buf(),
            reader: source,
            layout,
            time,
            records,
            file_channels: Vec::new(),
            refs: Vec::new(),
            readers: Vec::new(),
            outputs: Vec::new(),
            dt_s: 0.0,
            frames_read: 0,
            total_frames: 0,
            scratch: Vec::new(),
        };
        s.list_channels();
        Ok(s)
    }

    /// Fills `file_channels` and `refs`, and marks the group read without a map.
    fn list_channels(&mut self) {
        let mut count: HashMap<&str, usize> = HashMap::new();
        for g in &self.layout.groups {
            for c in g.channels.iter().filter(|c| !c.is_master) {
                *count.entry(c.name.as_str()).or_default() += 1;
            }
        }
        let mut channels = Vec::new();
        let mut refs = Vec::new();
        for (gi, g) in self.layout.groups.iter().enumerate() {
            let label = g.label();
            for (ci, c) in g.channels.iter().enumerate().filter(|(_, c)| !c.is_master) {
                let full = format!("{label}/{}", c.name);
                let mut aliases = vec![full.clone()];
                let by_index = format!("group {}/{}", g.index, c.name);
                if by_index != full {
                    aliases.push(by_index);
                }
                channels.push(FileChannel {
                    name: if count[c.name.as_str()] > 1 {
                        full
                    } else {
                        c.name.clone()
                    },
                    aliases,
                    unit: c.unit.clone(),
                    sample_rate_hz: self.time[gi].rate_hz,
                    frames: g.cycles,
                    not_numeric: match &c.status {
                        Status::NotNumeric(what) => Some(what.clone()),
                        _ => None,
                    },
                    read_without_map: false,
                });
                refs.push((gi, ci));
            }
        }
        // Without a map: the group with the most channels whose kind can be guessed (vibration,
        // torque, sound, tacho); then the higher rate; then the more numeric channels; then the first.
        let groups = &self.layout.groups;
        let is_numeric = |&(g, c): &(usize, usize)| {
            matches!(groups[g].channels[c].status, Status::Numeric { .. })
        };
        // Per group: channels of a guessable kind, numeric channels.
        let mut counts = vec![(0usize, 0usize); groups.len()];
        for (fc, r) in channels.iter().zip(&refs).filter(|(_, r)| is_numeric(r)) {
            counts[r.0].0 += usize::from(guess(fc).is_some());
            counts[r.0].1 += 1;
        }
        let mut best: Option<(usize, (usize, f64, usize))> = None;
        for (gi, &(guessed, numeric)) in counts.iter().enumerate() {
            if numeric == 0 {
                continue;
            }
            let score = (guessed, self.time[gi].rate_hz.unwrap_or(0.0), numeric);
            if best.is_none_or(|(_, b)| score > b) {
                best = Some((gi, score));
            }
        }
        if let Some((gi, _)) = best {
            for (fc, r) in channels.iter_mut().zip(&refs) {
                fc.read_without_map = r.0 == gi && is_numeric(r);
            }
        }
        self.file_channels = channels;
        self.refs = refs;
    }

    /// The file's channels (masters left out), group after group.
    pub(crate) fn file_channels(&self) -> &[FileChannel] {
        &self.file_channels
    }

    /// Start of the recording, s since the Unix epoch: the header's start time plus the first
    /// time stamp of file channel `index`'s group; `None` when the header gives no UTC time.
    pub(crate) fn start_unix_s(&self, index: usize) -> Option<f64> {
        let (g, _) = *self.refs.get(index)?;
        Some(self.layout.start_unix_s? + self.time[g].t0_s.unwrap_or(0.0))
    }

    /// The axle serial in the header comment's `common_properties`.
    pub(crate) fn serial(&self) -> Option<&crate::ingest::serial::FileSerial> {
        self.layout.serial.as_ref()
    }

    /// What would give file channel `index` its rate: `time master channel`, and why its group's
    /// master is none when it has a master of another kind.
    pub(crate) fn rate_property(&self, index: usize) -> String {
        let note = self
            .refs
            .get(index)
            .and_then(|&(g, _)| self.layout.groups[g].master_note.clone());
        match note {
            Some(n) => format!("time master channel ({n})"),
            None => "time master channel".to_string(),
        }
    }

    /// Selects the file channels `indices` for output, `physical = converted value / sensitivity`;
    /// the groups' time masters must step by `1 / rate_hz`.
    ///
    /// # Errors
    /// [`IngestError::Mdf4Unsupported`] for a channel of an unsupported form or channels of groups
    /// that start at different times; [`IngestError::Mdf4Format`] for a group whose data hold fewer
    /// records than it states.
    pub(crate) fn set_specs(
        &mut self,
        specs: &[ChannelSpec],
        indices: &[usize],
        rate_hz: f64,
    ) -> Result<()> {
        self.dt_s = 1.0 / rate_hz;
        let mut readers: Vec<GroupReader> = Vec::new();
        let mut outputs = Vec::with_capacity(specs.len());
        let mut first: Option<(usize, usize)> = None;
        for (s, &i) in specs.iter().zip(indices) {
            let (gi, ci) = self.refs[i];
            let g = &self.layout.groups[gi];
            let c = &g.channels[ci];
            if let Status::Unsupported(feature) = &c.status {
                return Err(Error::Ingest(IngestError::Mdf4Unsupported {
                    path: self.path.clone(),
                    object: format!("channel `{}` ({})", c.name, g.label()),
                    feature: feature.clone(),
                }));
            }
            let reader = match readers.iter().position(|r| r.group == gi) {
                Some(r) => r,
                None => {
                    let dg = &self.layout.data_groups[g.dg];
                    if self.records[gi] < g.cycles {
                        return Err(short_data(&self.path, dg, g, self.records[gi]));
                    }
                    match first {
                        None => first = Some((gi, ci)),
                        Some((g0, c0)) => {
                            let (a, b) = (
                                self.time[g0].t0_s.unwrap_or(0.0),
                                self.time[gi].t0_s.unwrap_or(0.0),
                            );
                            if (a - b).abs() > 0.5 * self.dt_s {
                                let g0d = &self.layout.groups[g0];
                                return Err(Error::Ingest(IngestError::Mdf4Unsupported {
                                    path: self.path.clone(),
                                    object: format!(
                                        "channels `{}` ({}) and `{}` ({})",
                                        g0d.channels[c0].name,
                                        g0d.label(),
                                        c.name,
                                        g.label()
                                    ),
                                    feature: format!(
                                        "one recording from groups that start at different times ({a} s and {b} s)"
                                    ),
                                }));
                            }
                        }
                    }
                    let records = if dg.record_id_len == 0 {
                        Records::Sorted(ByteStream::new(dg.fragments.clone()))
                    } else {
                        Records::Unsorted(Walker {
                            stream: ByteStream::new(dg.fragments.clone()),
                            id_len: dg.record_id_len,
                            pos: 0,
                        })
                    };
                    readers.push(GroupReader {
                        group: gi,
                        records,
                        staging: Vec::new(),
                        next_index: 0,
                        prev_t_s: None,
                    });
                    readers.len() - 1
                }
            };
            outputs.push(Output {
                reader,
                channel: ci,
                gain: 1.0 / s.sensitivity,
                name: s.name.clone(),
            });
        }
        self.total_frames = readers
            .first()
            .map_or(0, |r| self.layout.groups[r.group].cycles);
        self.readers = readers;
        self.outputs = outputs;
        Ok(())
    }

    /// Number of frames the selected channels hold.
    pub(crate) fn total_frames(&self) -> u64 {
        self.total_frames
    }

    /// Appends up to `max_frames` frames to `out`; returns the frames appended.
    ///
    /// # Errors
    /// [`Error::Io`]; [`IngestError::Mdf4Format`] for data that end early or do not inflate;
    /// [`IngestError::Mdf4TimeNotUniform`]; [`IngestError::NonFiniteSample`].
    pub(crate) fn read_into(&mut self, out: &mut [Vec<f64>], max_frames: usize) -> Result<usize> {
        let left = self.total_frames - self.frames_read;
        let n = usize::try_from(left).map_or(max_frames, |l| l.min(max_frames));
        if n == 0 || self.outputs.is_empty() {
            return Ok(0);
        }
        let Mdf4Source {
            path,
            reader,
            layout,
            readers,
            outputs,
            scratch,
            dt_s,
            frames_read,
            ..
        } = self;
        for (ri, gr) in readers.iter_mut().enumerate() {
            let g = &layout.groups[gr.group];
            let dg = &layout.data_groups[g.dg];
            let stride = g.record_bytes;
            let per_chunk = (CHUNK_BYTES / stride.max(1)).max(1);
            let mut done = 0usize;
            while done < n {
                let k = (n - done).min(per_chunk);
                let index = gr.next_index;
                let mut prev = gr.prev_t_s;
                let recs = gr.chunk(&mut **reader, path, dg, g, k)?;
                if let Some(m) = g.master
                    && let Status::Numeric { field, conversion } = &g.channels[m].status
                {
                    scratch.clear();
                    raw_values(recs, stride, k, *field, index, scratch);
                    let res = master_resolution_s(*field, conversion);
                    let eps = if matches!(field.decode, Decode::F32 { .. } | Decode::F16 { .. }) {
                        f64::from(f32::EPSILON)
                    } else {
                        f64::EPSILON
                    };
                    for (j, x) in scratch.iter().enumerate() {
                        let t = conversion.apply(*x);
                        if let Some(p) = prev {
                            let step = t - p;
                            let tol = STEP_REL_TOL * *dt_s + res + 4.0 * eps * t.abs().max(p.abs());
                            if step.is_nan() || (step - *dt_s).abs() > tol {
                                return Err(Error::Ingest(IngestError::Mdf4TimeNotUniform {
                                    path: path.clone(),
                                    group: g.label(),
                                    master: g.channels[m].name.clone(),
                                    index: index + j as u64,
                                    expected_dt_s: *dt_s,
                                    actual_dt_s: step,
                                }));
                            }
                        }
                        prev = Some(t);
                    }
                }
                for (o, dst) in outputs
                    .iter()
                    .zip(out.iter_mut())
                    .filter(|(o, _)| o.reader == ri)
                {
                    let Status::Numeric { field, conversion } = &g.channels[o.channel].status
                    else {
                        continue;
                    };
                    let from = dst.len();
                    raw_values(recs, stride, k, *field, index, dst);
                    let new = &mut dst[from..];
                    // Integers of at most 64 bits through finite `a·x + b` stay finite.
                    let mut surely_finite = false;
                    match conversion.linear() {
                        Some((a, b)) => {
                            let (a, b) = (a * o.gain, b * o.gain);
                            new.iter_mut().for_each(|x| *x = a * *x + b);
                            surely_finite = field.decode.is_integer()
                                && (a.abs() * 2f64.powi(64) + b.abs()).is_finite();
                        }
                        None => new
                            .iter_mut()
                            .for_each(|x| *x = conversion.apply(*x) * o.gain),
                    }
                    if surely_finite {
                        continue;
                    }
                    if let Some(j) = new.iter().position(|x| !x.is_finite()) {
                        return Err(Error::Ingest(IngestError::NonFiniteSample {
                            path: path.clone(),
                            channel: o.name.clone(),
                            index: *frames_read + (done + j) as u64,
                            value: new[j],
                        }));
                    }
                }
                gr.prev_t_s = prev;
                gr.done(k, stride);
                done += k;
            }
        }
        self.frames_read += n as u64;
        Ok(n)
    }
}

/// The first and the `n`-th record of a group without record IDs.
fn sorted_first_last(
    r: &mut dyn ReadSeek,
    path: &Path,
    mut s: ByteStream,
    record_bytes: usize,
    n: u64,
) -> Result<(Vec<u8>, Vec<u8>)> {
    s.fill(r, path, record_bytes)?;
    let first = s.available()[..record_bytes.min(s.available().len())].to_vec();
    s.skip(r, path, (n - 1) * record_bytes as u64)?;
    s.fill(r, path, record_bytes)?;
    let last = s.available()[..record_bytes.min(s.available().len())].to_vec();
    Ok((first, last))
}

/// The time base of a group of `n` records whose first and last records are `first_last`.
fn time_base(g: &Group, n: u64, first_last: &(Vec<u8>, Vec<u8>)) -> TimeBase {
    if n == 0 {
        return TimeBase::default();
    }
    let t0 = master_value(g, &first_last.0, 0);
    let t1 = master_value(g, &first_last.1, n - 1);
    let rate_hz = match (t0, t1) {
        (Some(a), Some(b)) if n >= 2 => {
            let dt = (b - a) / (n - 1) as f64;
            (dt.is_finite() && dt > 0.0).then(|| rate_of_increment(dt))
        }
        _ => None,
    };
    TimeBase { t0_s: t0, rate_hz }
}
