//! Library errors as Python exceptions: `OSError` when a file could not be opened, read or
//! written (an `io::Error` anywhere in the chain, or a path that is not a regular file),
//! `ValueError` for everything else (bad arguments, bad file contents, failed analyses). The
//! message is the error chain as the CLI prints it, naming the file, channel and values.

use pyo3::PyErr;
use pyo3::exceptions::{PyOSError, PyValueError};

/// The chain of `e` joined by `: `, each cause once (a cause whose text already ends the message
/// is left out, as the CLI's `error_text` does).
fn chain_text(e: &(dyn std::error::Error + 'static)) -> String {
    let mut out = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        let s = c.to_string();
        if !out.ends_with(&s) {
            out.push_str(": ");
            out.push_str(&s);
        }
        cause = c.source();
    }
    out
}

/// Whether `e` is about the file system rather than about values.
fn is_os_error(e: &axlediag::Error) -> bool {
    if matches!(
        e,
        axlediag::Error::Io { .. } | axlediag::Error::NotRegularFile { .. }
    ) {
        return true;
    }
    let mut cause: Option<&(dyn std::error::Error + 'static)> = std::error::Error::source(e);
    while let Some(c) = cause {
        if c.is::<std::io::Error>() {
            return true;
        }
        cause = c.source();
    }
    false
}

/// The Python exception of a library error.
pub fn to_py(e: axlediag::Error) -> PyErr {
    let text = chain_text(&e);
    if is_os_error(&e) {
        PyOSError::new_err(text)
    } else {
        PyValueError::new_err(text)
    }
}

/// A `ValueError` worded as the library's [`axlediag::Error::InvalidArgument`]: `invalid
/// {name} = {value}: expected {allowed}`.
pub fn invalid(name: &str, value: impl std::fmt::Display, allowed: &str) -> PyErr {
    to_py(axlediag::Error::InvalidArgument {
        name: name.into(),
        value: value.to_string(),
        allowed: allowed.into(),
    })
}

/// `Result` of the library → `PyResult`.
pub trait OrPyErr<T> {
    /// Maps the error with [`to_py`].
    fn py(self) -> pyo3::PyResult<T>;
}

impl<T> OrPyErr<T> for axlediag::Result<T> {
    fn py(self) -> pyo3::PyResult<T> {
        self.map_err(to_py)
    }
}
