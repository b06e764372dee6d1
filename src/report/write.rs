//! JSON and CSV writers with errors that name the file.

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

/// A CSV table written row by row through the `csv` crate; the header names carry units.
///
/// Every cell is quoted as RFC 4180 needs (a `,`, `"` or line break in a channel name or a
/// message stays in its column), and a text cell that a spreadsheet would run as a formula (it
/// starts with `=`, `+`, `-`, `@`, a tab or a carriage return and is not a plain number) is
/// written with a leading `'` ([`neutralize_cell`]). Numbers such as `-1.5` stay numbers.
pub struct CsvTable {
    path: std::path::PathBuf,
    out: csv::Writer<std::io::BufWriter<std::fs::File>>,
}

/// `cell` as written to a CSV output: a text cell that a spreadsheet would evaluate as a formula
/// gets a leading `'`; numbers (`-1.5`, `+3e-4`, `-inf`) and every other text stay as they are.
pub fn neutralize_cell(cell: &str) -> std::borrow::Cow<'_, str> {
    let formula_lead = cell
        .chars()
        .next()
        .is_some_and(|c| matches!(c, '=' | '+' | '-' | '@' | '\t' | '\r'));
    if formula_lead && cell.trim().parse::<f64>().is_err() {
        format!("'{cell}").into()
    } else {
        cell.into()
    }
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
            out: csv::WriterBuilder::new()
                .flexible(true)
                .from_writer(std::io::BufWriter::new(f)),
        };
        t.row_str(header)?;
        Ok(t)
    }

    /// Writes one row of already formatted cells (quoted and neutralized here).
    ///
    /// # Errors
    /// [`Error::Io`] naming the file.
    pub fn row_str(&mut self, cells: &[&str]) -> Result<()> {
        for c in cells {
            let r = match neutralize_cell(c) {
                std::borrow::Cow::Borrowed(b) => self.out.write_field(b),
                std::borrow::Cow::Owned(o) => self.out.write_field(o),
            };
            r.map_err(|e| csv_io(&self.path, e))?;
        }
        self.out
            .write_record(None::<&[u8]>)
            .map_err(|e| csv_io(&self.path, e))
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

/// A CSV writer's error as [`Error::Io`] (it only fails on I/O) or [`Error::Serialize`].
fn csv_io(path: &Path, e: csv::Error) -> Error {
    match e.into_kind() {
        csv::ErrorKind::Io(source) => Error::io(path, source),
        other => Error::Serialize {
            path: path.to_path_buf(),
            what: "CSV".to_string(),
            detail: format!("{other:?}"),
        },
    }
}
