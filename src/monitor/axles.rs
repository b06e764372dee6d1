//! Each axle's own model in a monitored folder: the first calibration recording of a serial is
//! identified (`identify`), and every later recording of that serial is diagnosed against the
//! identified model instead of the population.
//!
//! Files are processed in parallel but the rule is about time order, so the workers meet on an
//! [`AxleBoard`]: one slot per file of the batch (in commit order). A worker tells the board
//! whether its file is a calibration recording; a later file of the same serial waits until every
//! earlier one of that serial has said what it is, and for an identification in flight. Results
//! therefore never depend on which worker was faster. A serial whose model is already in the
//! history is diagnosed against it at once (the first calibration wins; later ones are analysed
//! and diagnosed like any recording).

use std::collections::HashMap;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};

use crate::identify::AxleModel;

/// What one file of the batch is, as far as its axle's model goes.
#[derive(Debug, Clone)]
enum Slot {
    /// Not read yet.
    Unread,
    /// Not the serial's first calibration recording.
    Plain,
    /// Its serial's first calibration recording, being identified.
    Identifying,
    /// Identified (`None`: the identification failed; a later calibration may try again).
    Identified(Option<Arc<AxleModel>>),
}

/// What a worker does with its file.
#[derive(Debug, Clone)]
pub enum AxleRole {
    /// Identify the axle from this calibration recording, then tell [`Job::identified`].
    Identify,
    /// Diagnose against this axle model (`None`: the population).
    DiagnoseAgainst(Option<Arc<AxleModel>>),
}

/// The batch's axle models: those in the history, and those identified as the batch goes.
#[derive(Debug)]
pub struct AxleBoard {
    stored: HashMap<String, Arc<AxleModel>>,
    serials: Vec<String>,
    slots: Mutex<Vec<Slot>>,
    changed: Condvar,
}

impl AxleBoard {
    /// A board for files of `serials` (in commit order), with the models already `stored`.
    pub fn new(stored: HashMap<String, AxleModel>, serials: Vec<String>) -> AxleBoard {
        let n = serials.len();
        AxleBoard {
            stored: stored.into_iter().map(|(s, m)| (s, Arc::new(m))).collect(),
            serials,
            slots: Mutex::new(vec![Slot::Unread; n]),
            changed: Condvar::new(),
        }
    }

    fn lock(&self) -> MutexGuard<'_, Vec<Slot>> {
        // A worker that panicked while holding the lock left the slots consistent (every write
        // is one assignment), so the poison is cleared rather than spread.
        self.slots.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn set(&self, i: usize, slot: Slot) {
        let mut s = self.lock();
        if let Some(x) = s.get_mut(i) {
            *x = slot;
        }
        drop(s);
        self.changed.notify_all();
    }

    /// What file `i` is to do, given whether it is a calibration recording. Waits for the
    /// earlier files of its serial (see the module's rule).
    fn role(&self, i: usize, is_calibration: bool) -> AxleRole {
        let Some(serial) = self.serials.get(i) else {
            return AxleRole::DiagnoseAgainst(None);
        };
        if let Some(m) = self.stored.get(serial) {
            self.set(i, Slot::Plain);
            return AxleRole::DiagnoseAgainst(Some(m.clone()));
        }
        let mut slots = self.lock();
        loop {
            let earlier: Vec<&Slot> = (0..i)
                .filter(|&j| self.serials[j] == *serial)
                .map(|j| &slots[j])
                .collect();
            if earlier
                .iter()
                .all(|s| matches!(s, Slot::Plain | Slot::Identified(_)))
            {
                let model = earlier.iter().find_map(|s| match s {
                    Slot::Identified(Some(m)) => Some(m.clone()),
                    _ => None,
                });
                let (slot, role) = match model {
                    Some(m) => (Slot::Plain, AxleRole::DiagnoseAgainst(Some(m))),
                    None if is_calibration => (Slot::Identifying, AxleRole::Identify),
                    None => (Slot::Plain, AxleRole::DiagnoseAgainst(None)),
                };
                slots[i] = slot;
                drop(slots);
                self.changed.notify_all();
                return role;
            }
            slots = self.changed.wait(slots).unwrap_or_else(|p| p.into_inner());
        }
    }

    /// File `i` is done: whatever it did not say is settled (not a calibration, or an
    /// identification that failed), so no later file waits for it forever.
    pub fn finish(&self, i: usize) {
        let mut s = self.lock();
        if let Some(x) = s.get_mut(i) {
            match x {
                Slot::Unread => *x = Slot::Plain,
                Slot::Identifying => *x = Slot::Identified(None),
                Slot::Plain | Slot::Identified(_) => {}
            }
        }
        drop(s);
        self.changed.notify_all();
    }
}

/// One file for a [`crate::monitor::Processor`]: its path and serial, its place on the batch's
/// axle board, and the batch's worker pool.
///
/// A processor waits on the board ([`Job::axle_role`]) on its own thread and runs its heavy work
/// in the pool ([`Job::install`]). Never the other way round: a pool thread blocked on the board
/// could be the one that, stealing work while it waits inside an identification, would have to
/// finish it — a deadlock.
#[derive(Debug, Clone, Copy)]
pub struct Job<'a> {
    /// The recording.
    pub path: &'a std::path::Path,
    /// Its axle serial.
    pub serial: &'a str,
    board: Option<(&'a AxleBoard, usize)>,
    pool: Option<&'a rayon::ThreadPool>,
}

impl<'a> Job<'a> {
    /// A file processed on its own (no board: diagnosed against the population).
    pub fn alone(path: &'a std::path::Path, serial: &'a str) -> Job<'a> {
        Job {
            path,
            serial,
            board: None,
            pool: None,
        }
    }

    /// File `index` of a batch whose axles meet on `board` and whose work runs in `pool`.
    pub fn on_board(
        path: &'a std::path::Path,
        serial: &'a str,
        board: &'a AxleBoard,
        index: usize,
        pool: &'a rayon::ThreadPool,
    ) -> Job<'a> {
        Job {
            path,
            serial,
            board: Some((board, index)),
            pool: Some(pool),
        }
    }

    /// Runs `work` in the batch's pool (its parallel parts on the batch's `jobs` threads), or
    /// here when the job has no pool.
    pub fn install<R: Send>(&self, work: impl FnOnce() -> R + Send) -> R {
        match self.pool {
            Some(p) => p.install(work),
            None => work(),
        }
    }

    /// Whether to identify this file's axle or which model to diagnose it against (waits for the
    /// earlier files of its serial: call it outside [`Job::install`]).
    pub fn axle_role(&self, is_calibration: bool) -> AxleRole {
        match self.board {
            Some((b, i)) => b.role(i, is_calibration),
            None => AxleRole::DiagnoseAgainst(None),
        }
    }

    /// The identification this file's [`AxleRole::Identify`] asked for ended (`None`: failed).
    pub fn identified(&self, model: Option<AxleModel>) {
        if let Some((b, i)) = self.board {
            b.set(i, Slot::Identified(model.map(Arc::new)));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(serial: &str) -> AxleModel {
        AxleModel {
            serial: Some(serial.into()),
            ..AxleModel::default()
        }
    }

    fn against(r: &AxleRole) -> Option<Option<String>> {
        match r {
            AxleRole::DiagnoseAgainst(m) => Some(m.as_ref().and_then(|m| m.serial.clone())),
            AxleRole::Identify => None,
        }
    }

    #[test]
    fn a_later_file_waits_for_the_identification_of_an_earlier_calibration() {
        let board = AxleBoard::new(HashMap::new(), vec!["A".into(), "A".into(), "B".into()]);
        std::thread::scope(|s| {
            // File 1 asks first, on another thread: it must wait for file 0.
            let later = s.spawn(|| board.role(1, false));
            let other = board.role(2, false);
            assert_eq!(against(&other), Some(None), "serial B has no calibration");
            std::thread::sleep(std::time::Duration::from_millis(50));
            assert!(
                !later.is_finished(),
                "file 1 went on before file 0 said what it is"
            );
            assert!(matches!(board.role(0, true), AxleRole::Identify));
            std::thread::sleep(std::time::Duration::from_millis(50));
            assert!(
                !later.is_finished(),
                "file 1 went on during the identification"
            );
            board.set(0, Slot::Identified(Some(Arc::new(model("A")))));
            let r = later.join().expect("no panic");
            assert_eq!(against(&r), Some(Some("A".into())));
        });
    }

    #[test]
    fn a_failed_identification_lets_the_next_calibration_try_and_a_stored_model_wins() {
        let board = AxleBoard::new(
            [("S".to_string(), model("S"))].into(),
            vec!["A".into(), "A".into(), "A".into(), "S".into()],
        );
        assert!(matches!(board.role(0, true), AxleRole::Identify));
        board.finish(0); // failed without telling
        assert!(matches!(board.role(1, true), AxleRole::Identify));
        board.set(1, Slot::Identified(Some(Arc::new(model("A")))));
        // A second calibration of an identified axle is diagnosed against the first model.
        assert_eq!(against(&board.role(2, true)), Some(Some("A".into())));
        assert_eq!(against(&board.role(3, true)), Some(Some("S".into())));
    }
}
