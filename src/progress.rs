//! Progress of a long computation (a signature library's build), reported by the library through a
//! callback. The library never draws on the terminal; the binary turns the events into a bar.

use std::fmt;
use std::sync::Arc;

/// One progress event.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProgressEvent<'a> {
    /// Work of `total` steps begins; `what` names it.
    Start {
        /// What is being computed.
        what: &'a str,
        /// Number of steps.
        total: u64,
    },
    /// One step is done (called from worker threads).
    Advance,
    /// The work is over.
    Finish,
}

/// Callback type behind [`Progress`].
type Callback = dyn Fn(ProgressEvent<'_>) + Send + Sync;

/// A progress callback, or none ([`Progress::none`], the default).
#[derive(Clone, Default)]
pub struct Progress(Option<Arc<Callback>>);

impl Progress {
    /// No progress reporting.
    pub fn none() -> Progress {
        Progress(None)
    }

    /// Reports every event to `f` (from any thread).
    pub fn new(f: impl Fn(ProgressEvent<'_>) + Send + Sync + 'static) -> Progress {
        Progress(Some(Arc::new(f)))
    }

    /// Sends `event` to the callback, if any.
    pub(crate) fn emit(&self, event: ProgressEvent<'_>) {
        if let Some(f) = &self.0 {
            f(event);
        }
    }
}

impl fmt::Debug for Progress {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(if self.0.is_some() {
            "Progress(callback)"
        } else {
            "Progress(none)"
        })
    }
}
