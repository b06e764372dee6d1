//! JSON and CSV writers with errors that name the file.

use std::io::Write;
use std::path::Path;

use serde::Serialize;

use crate::error::{Error, Result};
pub use crate::files::ensure_parent;

/// Writes `value` as pretty JSON to `path` (creating the folder).
///
/// # Errors
/// [`Error::Io`] or [`Error::Serialize`] naming the file.
pub fn json(path: &Path, value: &impl Serialize, what: &str) -> Result<()> {
    ensure_parent(path)?;
    let text = serde_json::to_string_pretty(value).map_err(|e| Error::Serialize {
        path: path.to_path_buf(),
        what: what.to_string(),
        detail: e.to_string(),
    })?;
    std::fs::write(path, text + "\n").map_err(|e| Error::io(path, e))
}

/// A CSV table written row by row; the header names carry units.
pub struct CsvTable {
    path: std::path::PathBuf,
    out: std::io::BufWriter<std::fs::File>,
}

impl CsvTable {
    /// Creates `path` and writes the header.
    ///
    /// # Errors
    /// [`Error::Io`] naming the file.
    pub fn create(path: &Path, header: &[&str]) -> Result<CsvTable> {
        ensure_parent(path)?;
        let f = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
        let mut t = CsvTable {
            path: path.to_path_buf(),
            out: std::io::BufWriter::new(f),
        };
        t.row_str(header)?;
        Ok(t)
    }

    /// Writes one row of already formatted cells.
    ///
    /// # Errors
    /// [`Error::Io`] naming the file.
    pub fn row_str(&mut self, cells: &[&str]) -> Result<()> {
        let line = cells.join(",");
        writeln!(self.out, "{line}").map_err(|e| Error::io(&self.path, e))
    }

    /// Writes one row of owned cells.
    ///
    /// # Errors
    /// [`Error::Io`] naming the file.
    pub fn row(&mut self, cells: &[String]) -> Result<()> {
        let refs: Vec<&str> = cells.iter().map(String::as_str).collect();
        self.row_str(&refs)
    }

    /// Flushes and closes the file.
    ///
    /// # Errors
    /// [`Error::Io`] naming the file.
    pub fn finish(mut self) -> Result<()> {
        self.out.flush().map_err(|e| Error::io(&self.path, e))
    }
}
