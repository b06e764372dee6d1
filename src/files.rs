//! Filesystem helpers shared by every layer that writes files.

use std::path::Path;

use crate::error::{Error, Result};

/// Creates the folder that will hold `path`.
///
/// # Errors
/// [`Error::Io`] naming the folder.
pub fn ensure_parent(path: &Path) -> Result<()> {
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => {
            std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))
        }
        _ => Ok(()),
    }
}
