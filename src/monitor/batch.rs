//! Running a monitor: a batch over a folder or a watch of it, files processed in parallel and
//! committed in time order by one writer (one transaction each), events for log lines and a
//! progress bar, and the summary.

use super::{
    Alarm, AlarmOptions, Candidate, Readiness, SerialPattern, SettleOptions, Store, Stored,
    alarms::OperatingPoint, scan,
};
use crate::error::MonitorError;
use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant, SystemTime};

use super::process::DiagnosisRow;
use super::process::FileOutcome;
use super::process::Processor;
use crate::error::{Error, Result};

/// How to run a batch or a watch.
///
/// | field | default | purpose |
/// |---|---|---|
/// | `jobs` | 2 | files processed in parallel (one writer) |
/// | `settle` | 2 s / 60 s | see [`SettleOptions`] |
/// | `serial_pattern` | none | file-name pattern for the axle serial when the sidecar has none |
/// | `alarms` | see [`AlarmOptions`] | limits and alarm rules |
/// | `poll` | 1 s | watching: time between looks at the folder |
/// | `recursive` | false | also the recordings of sub-folders (not hidden ones, no symlinked folders) |
#[derive(Debug, Clone)]
pub struct MonitorOptions {
    /// Parallel workers, ≥ 1.
    pub jobs: usize,
    /// When a file counts as complete.
    pub settle: SettleOptions,
    /// Serial from the file name.
    pub serial_pattern: Option<SerialPattern>,
    /// Alarm rules.
    pub alarms: AlarmOptions,
    /// Watch poll interval.
    pub poll: Duration,
    /// Also scan sub-folders.
    pub recursive: bool,
}

impl Default for MonitorOptions {
    fn default() -> Self {
        MonitorOptions {
            jobs: 2,
            settle: SettleOptions::default(),
            serial_pattern: None,
            alarms: AlarmOptions::default(),
            poll: Duration::from_secs(1),
            recursive: false,
        }
    }
}

/// How one file ended.
#[derive(Debug, Clone, PartialEq)]
pub enum FileStatus {
    /// Analysed and stored.
    Ok,
    /// Stored as failed, with the reason.
    Failed(String),
}

/// What the monitor reports as it goes (for log lines or a progress bar).
#[derive(Debug, Clone, PartialEq)]
// A few events per recording: their size does not matter, and boxing the stored row would only
// make every handler dereference it.
#[allow(clippy::large_enum_variant)]
pub enum Event {
    /// A look at the folder found `found` recordings: `stored_before` already in the history,
    /// `to_process` new and complete, `waiting` still being written.
    Scanned {
        /// Recordings in the folder.
        found: usize,
        /// Already stored (skipped).
        stored_before: usize,
        /// To process now.
        to_process: usize,
        /// Not complete yet.
        waiting: usize,
    },
    /// A file is left alone for now (first time only per file).
    Waiting {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// A file cannot be read (no permission, an I/O error): not stored, counted, told once; it is
    /// looked at again while watching.
    Unreadable {
        /// The file (the recording, or the sidecar that cannot be read).
        path: PathBuf,
        /// The operating system's reason.
        reason: String,
    },
    /// A file (or its sidecar) vanished or changed while it was read: nothing is stored for it,
    /// and it is read again once it is back and settled.
    Changed {
        /// The recording.
        path: PathBuf,
        /// What happened.
        reason: String,
    },
    /// A file has the same content as another one of this batch (stored once).
    Duplicate {
        /// The file skipped.
        path: PathBuf,
        /// The file stored.
        of: PathBuf,
    },
    /// A file was stored.
    Stored {
        /// The file.
        path: PathBuf,
        /// Its axle serial.
        serial: String,
        /// Ok or failed.
        status: FileStatus,
        /// Alarms it raised.
        alarms: Vec<Alarm>,
        /// Axle meshing cycles up to the end of it.
        meshing_cycles_total: Option<f64>,
        /// Its diagnosis, when one is plugged in and the file was read.
        diagnosis: Option<DiagnosisRow>,
        /// What the reader noticed and read past.
        warnings: Vec<String>,
        /// Its operating point (speed, regime, torque), when the file was read.
        operating_point: Option<OperatingPoint>,
    },
}

/// Counts of a batch (or of a whole watch).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BatchSummary {
    /// Recordings seen in the folder.
    pub found: usize,
    /// Already in the history, skipped.
    pub already_stored: usize,
    /// Stored as ok.
    pub ok: usize,
    /// Stored as failed.
    pub failed: usize,
    /// Same content as another file.
    pub duplicates: usize,
    /// Still being written when the batch ended (not stored).
    pub not_ready: usize,
    /// Cannot be read (not stored; the command's exit code says so).
    pub unreadable: usize,
    /// Vanished or changed while being read (not stored, read again when back).
    pub changed: usize,
    /// Alarms raised.
    pub alarms: usize,
}

/// Processes every complete recording of `dir` not yet in `store`, in time order, and returns
/// the counts. Files still being written are waited for (up to `settle.stale`), then left for
/// the next run. Stops early (after the files in flight) when `stop` is set.
///
/// # Errors
/// [`Error::Io`] when the folder cannot be listed, [`Error::InvalidArgument`] for `jobs` = 0,
/// [`MonitorError::Storage`] when the history cannot be written (a full disk, an I/O error): the
/// batch stops, what was committed stays, and the recording being stored is not marked failed (a
/// rerun stores it); [`MonitorError::Database`] for other history errors.
pub fn run_batch(
    dir: &Path,
    store: &mut Store,
    processor: &Processor,
    opts: &MonitorOptions,
    stop: &AtomicBool,
    on_event: &mut dyn FnMut(&Event),
) -> Result<BatchSummary> {
    let settle = SettleOptions {
        watching: false,
        ..opts.settle
    };
    let mut state = WatchState::new(store)?;
    let mut summary = BatchSummary::default();
    let started = Instant::now();
    let mut first = true;
    loop {
        let waiting = state.look(
            dir,
            store,
            processor,
            opts,
            &settle,
            stop,
            on_event,
            &mut summary,
            first,
        )?;
        first = false;
        if waiting == 0 || stop.load(Ordering::Relaxed) {
            break;
        }
        if started.elapsed() >= settle.stale.max(settle.settle) {
            summary.not_ready = waiting;
            break;
        }
        std::thread::sleep(
            opts.poll
                .min(Duration::from_millis(200))
                .max(Duration::from_millis(20)),
        );
    }
    Ok(summary)
}

/// Processes `dir` like [`run_batch`], then keeps looking every `opts.poll` for recordings that
/// appear or change, until `stop` is set; returns the counts of the whole watch.
///
/// # Errors
/// As [`run_batch`].
pub fn watch(
    dir: &Path,
    store: &mut Store,
    processor: &Processor,
    opts: &MonitorOptions,
    stop: &AtomicBool,
    on_event: &mut dyn FnMut(&Event),
) -> Result<BatchSummary> {
    let settle = SettleOptions {
        watching: true,
        ..opts.settle
    };
    let mut state = WatchState::new(store)?;
    let mut summary = BatchSummary::default();
    let mut first = true;
    while !stop.load(Ordering::Relaxed) {
        state.look(
            dir,
            store,
            processor,
            opts,
            &settle,
            stop,
            on_event,
            &mut summary,
            first,
        )?;
        first = false;
        let until = Instant::now() + opts.poll;
        while Instant::now() < until && !stop.load(Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(20).min(opts.poll));
        }
    }
    Ok(summary)
}

/// A file's identity between looks: path, size and modification time.
type FileKey = (PathBuf, u64, Option<SystemTime>);

/// What a monitor remembers between looks at the folder.
struct WatchState {
    hashes: HashSet<String>,
    /// Files already dealt with (stored, skipped or duplicate), by path, size and time.
    done: HashSet<FileKey>,
    settler: scan::Settler,
    waiting_told: HashMap<PathBuf, String>,
    /// Files that cannot be read now, with the reason told.
    unreadable: HashMap<PathBuf, String>,
    counted: HashSet<PathBuf>,
    /// Worker pool (`jobs` threads), built on the first look.
    pool: Option<rayon::ThreadPool>,
}

fn file_key(p: &Path) -> Option<FileKey> {
    let m = std::fs::metadata(p).ok()?;
    Some((p.to_path_buf(), m.len(), m.modified().ok()))
}

impl WatchState {
    fn new(store: &Store) -> Result<WatchState> {
        Ok(WatchState {
            hashes: store.stored_hashes()?,
            done: HashSet::new(),
            settler: scan::Settler::new(),
            waiting_told: HashMap::new(),
            unreadable: HashMap::new(),
            counted: HashSet::new(),
            pool: None,
        })
    }

    /// One look at the folder: processes what is new and complete; returns how many files wait
    /// (still being written, or changed while they were read).
    #[allow(clippy::too_many_arguments)]
    fn look(
        &mut self,
        dir: &Path,
        store: &mut Store,
        processor: &Processor,
        opts: &MonitorOptions,
        settle: &SettleOptions,
        stop: &AtomicBool,
        on_event: &mut dyn FnMut(&Event),
        summary: &mut BatchSummary,
        report_scan: bool,
    ) -> Result<usize> {
        if opts.jobs == 0 {
            return Err(Error::InvalidArgument {
                name: "--jobs".into(),
                value: "0".into(),
                allowed: ">= 1 worker".into(),
            });
        }
        let files = scan::list_recordings(dir, opts.recursive)?;
        let mut ready = Vec::new();
        let mut waiting = 0usize;
        for p in files {
            let Some(key) = file_key(&p) else { continue };
            if self.done.contains(&key) {
                continue;
            }
            if self.counted.insert(p.clone()) {
                summary.found += 1;
            }
            match self.settler.check(&p, settle) {
                Ok(Readiness::Ready) => ready.push((p, key)),
                Ok(Readiness::Wait(reason)) => {
                    waiting += 1;
                    if self.waiting_told.get(&p) != Some(&reason)
                        && !reason.starts_with("still changing")
                    {
                        on_event(&Event::Waiting {
                            path: p.clone(),
                            reason: reason.clone(),
                        });
                    }
                    self.waiting_told.insert(p, reason);
                }
                // Vanished between listing and looking: it is not there to read.
                Err(e) if scan::is_vanished(&e) => continue,
                Err(e) => tell_unreadable(&mut self.unreadable, &p, &e, on_event),
            }
        }
        // Identity and order: describe and hash in parallel.
        if self
            .pool
            .as_ref()
            .is_none_or(|p| p.current_num_threads() != opts.jobs)
        {
            self.pool = Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(opts.jobs)
                    .build()
                    .map_err(|e| Error::InvalidArgument {
                        name: "--jobs".into(),
                        value: opts.jobs.to_string(),
                        allowed: format!("a worker count the system can start ({e})"),
                    })?,
            );
        }
        let Some(pool) = self.pool.as_ref() else {
            return Ok(waiting);
        };
        let pattern = opts.serial_pattern.as_ref();
        let described: Vec<(FileKey, Result<(Candidate, String)>)> = pool.install(|| {
            use rayon::prelude::*;
            ready
                .into_par_iter()
                .map(|(p, key)| {
                    let r = scan::describe(&p, pattern).and_then(|c| {
                        let h = scan::content_hash(&c.path, c.sidecar.as_deref())?;
                        Ok((c, h))
                    });
                    (key, r)
                })
                .collect()
        });
        let mut todo: Vec<(Candidate, String)> = Vec::new();
        let mut batch_hashes: HashMap<String, PathBuf> = HashMap::new();
        let mut stored_before = 0usize;
        for (key, r) in described {
            let (c, h) = match r {
                Ok(ch) => ch,
                Err(e) => {
                    if !scan::is_vanished(&e) {
                        tell_unreadable(&mut self.unreadable, &key.0, &e, on_event);
                    }
                    continue;
                }
            };
            self.unreadable.remove(&c.path);
            self.settler.forget(&c.path);
            self.waiting_told.remove(&c.path);
            self.done.insert(key);
            if self.hashes.contains(&h) {
                stored_before += 1;
                continue;
            }
            if let Some(of) = batch_hashes.get(&h) {
                summary.duplicates += 1;
                on_event(&Event::Duplicate {
                    path: c.path.clone(),
                    of: of.clone(),
                });
                continue;
            }
            batch_hashes.insert(h.clone(), c.path.clone());
            todo.push((c, h));
        }
        summary.already_stored += stored_before;
        todo.sort_by(|a, b| {
            a.0.recorded_at_unix_s
                .total_cmp(&b.0.recorded_at_unix_s)
                .then_with(|| a.0.path.cmp(&b.0.path))
        });
        if report_scan || !todo.is_empty() {
            on_event(&Event::Scanned {
                found: summary.found,
                stored_before,
                to_process: todo.len(),
                waiting,
            });
        }
        let mut changed = HashSet::new();
        if !todo.is_empty() {
            changed = process_in_order(
                &todo,
                store,
                processor,
                opts,
                pool,
                stop,
                on_event,
                summary,
                &mut self.hashes,
            )?;
            // Looked at again: read once it is back and settled.
            self.done.retain(|(p, _, _)| !changed.contains(p));
        }
        summary.unreadable = self.unreadable.len();
        // A file that changed while it was read is waited for like one being written.
        Ok(waiting + changed.len())
    }
}

/// Counts a file that cannot be read and tells it once per reason (the recording's path, the
/// message naming the file that failed: it or its sidecar).
fn tell_unreadable(
    told: &mut HashMap<PathBuf, String>,
    path: &Path,
    e: &Error,
    on_event: &mut dyn FnMut(&Event),
) {
    let reason = e.to_string();
    if told.get(path) != Some(&reason) {
        on_event(&Event::Unreadable {
            path: path.to_path_buf(),
            reason: reason.clone(),
        });
    }
    told.insert(path.to_path_buf(), reason);
}

/// What a worker made of one file.
enum Work {
    /// Read from bytes that stayed as hashed: analysed, or failed with the reason.
    Read(std::result::Result<Box<FileOutcome>, String>),
    /// The file or its sidecar vanished or changed while it was read: nothing to store.
    Changed(String),
}

/// The bytes read were the bytes hashed: the file and its sidecar hash the same after the read
/// as before it (else the reason).
fn unchanged_since_hashed(path: &Path, hash: &str) -> std::result::Result<(), String> {
    match scan::content_hash_now(path) {
        Ok(h) if h == hash => Ok(()),
        Ok(_) => Err("the file or its sidecar changed while it was read".into()),
        Err(e) if scan::is_vanished(&e) => Err(format!("vanished while it was read: {e}")),
        Err(e) => Err(format!("could not be read again after the analysis: {e}")),
    }
}

/// Text of a panic payload.
fn panic_text(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| (*s).to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// Processes `todo` on `opts.jobs` workers; this thread is the one writer and commits the
/// results in `todo`'s order, one transaction each. Returns the files that vanished or changed
/// while they were read (not stored).
#[allow(clippy::too_many_arguments)]
fn process_in_order(
    todo: &[(Candidate, String)],
    store: &mut Store,
    processor: &Processor,
    opts: &MonitorOptions,
    pool: &rayon::ThreadPool,
    stop: &AtomicBool,
    on_event: &mut dyn FnMut(&Event),
    summary: &mut BatchSummary,
    hashes: &mut HashSet<String>,
) -> Result<HashSet<PathBuf>> {
    let next = AtomicUsize::new(0);
    let committed = AtomicUsize::new(0);
    let board = super::axles::AxleBoard::new(
        store.axle_models()?,
        todo.iter().map(|(c, _)| c.serial.clone()).collect(),
    );
    let board = &board;
    // Workers run at most this far ahead of the writer (bounds the results held in memory).
    let window = 4 * opts.jobs + 4;
    let abort = AtomicBool::new(false);
    std::thread::scope(|s| -> Result<HashSet<PathBuf>> {
        let (tx, rx) = mpsc::channel::<(usize, Work)>();
        for _ in 0..opts.jobs {
            let tx = tx.clone();
            let (next, committed, abort) = (&next, &committed, &abort);
            s.spawn(move || {
                loop {
                    if stop.load(Ordering::Relaxed) || abort.load(Ordering::Relaxed) {
                        break;
                    }
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    if i >= todo.len() {
                        break;
                    }
                    while i >= committed.load(Ordering::SeqCst) + window
                        && !abort.load(Ordering::Relaxed)
                    {
                        std::thread::sleep(Duration::from_millis(2));
                    }
                    let cand = &todo[i].0;
                    let job = super::axles::Job::on_board(&cand.path, &cand.serial, board, i, pool);
                    let r =
                        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| processor(&job)));
                    board.finish(i);
                    let r = match unchanged_since_hashed(&cand.path, &todo[i].1) {
                        Err(why) => Work::Changed(why),
                        Ok(()) => Work::Read(match r {
                            Ok(Ok(out)) => Ok(Box::new(out)),
                            Ok(Err(e)) => Err(e.to_string()),
                            Err(p) => Err(format!(
                                "internal error while processing: {}",
                                panic_text(&*p)
                            )),
                        }),
                    };
                    if tx.send((i, r)).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        let mut pending: BTreeMap<usize, Work> = BTreeMap::new();
        let mut want = 0usize;
        let mut result = Ok(());
        let mut changed = HashSet::new();
        let mut commit = |i: usize, w: Work, result: &mut Result<()>| {
            if result.is_err() {
                return;
            }
            match w {
                Work::Read(r) => {
                    let r = r.map(|b| *b);
                    if let Err(e) = commit_one(&todo[i], r, store, opts, on_event, summary, hashes)
                    {
                        abort.store(true, Ordering::Relaxed);
                        *result = Err(e);
                    }
                }
                Work::Changed(reason) => {
                    summary.changed += 1;
                    changed.insert(todo[i].0.path.clone());
                    on_event(&Event::Changed {
                        path: todo[i].0.path.clone(),
                        reason,
                    });
                }
            }
        };
        for (i, w) in rx {
            pending.insert(i, w);
            // Commit every result that is next in line; a gap left by a stop is skipped at the end.
            while let Some(w) = pending.remove(&want) {
                commit(want, w, &mut result);
                want += 1;
                committed.store(want, Ordering::SeqCst);
            }
        }
        // After a stop, results beyond a gap are still whole: commit them too (in order).
        for (i, w) in std::mem::take(&mut pending) {
            commit(i, w, &mut result);
        }
        result.map(|()| changed)
    })
}

fn commit_one(
    item: &(Candidate, String),
    r: std::result::Result<FileOutcome, String>,
    store: &mut Store,
    opts: &MonitorOptions,
    on_event: &mut dyn FnMut(&Event),
    summary: &mut BatchSummary,
    hashes: &mut HashSet<String>,
) -> Result<()> {
    let (cand, hash) = item;
    let (stored, status) = match &r {
        Ok(out) => match store.store_recording(cand, hash, Ok(out), &opts.alarms) {
            Ok(s) => (s, FileStatus::Ok),
            // The outcome itself could not be stored (e.g. a diagnosis field out of range): the
            // file is stored as failed with that reason, and the batch goes on. A failure of the
            // store (`MonitorError::Storage`: disk full, I/O) says nothing of the file: it stops
            // the batch and nothing is stored for the file, so a rerun stores it.
            Err(e @ Error::Monitor(MonitorError::Database { .. })) => {
                let msg = format!("could not store the result: {e}");
                let s = store.store_recording(cand, hash, Err(&msg), &opts.alarms)?;
                (s, FileStatus::Failed(msg))
            }
            Err(e) => return Err(e),
        },
        Err(msg) => (
            store.store_recording(cand, hash, Err(msg), &opts.alarms)?,
            FileStatus::Failed(msg.clone()),
        ),
    };
    hashes.insert(hash.clone());
    match stored {
        Stored::AlreadyStored => summary.already_stored += 1,
        Stored::Recording {
            alarms,
            meshing_cycles_total,
            ..
        } => {
            match status {
                FileStatus::Ok => summary.ok += 1,
                FileStatus::Failed(_) => summary.failed += 1,
            }
            summary.alarms += alarms.len();
            on_event(&Event::Stored {
                path: cand.path.clone(),
                serial: cand.serial.clone(),
                status,
                alarms,
                meshing_cycles_total,
                diagnosis: r.as_ref().ok().and_then(|o| o.diagnosis.clone()),
                warnings: r.as_ref().map_or(Vec::new(), |o| o.warnings.clone()),
                operating_point: r
                    .as_ref()
                    .ok()
                    .map(|o| OperatingPoint::of(&o.analysis.features.operating_point)),
            });
        }
    }
    Ok(())
}
