//! The signature libraries' on-disk cache (one JSON file per key, written beside and renamed) and
//! the in-process memo a monitor reuses for every recording of one test cycle.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::build::LibraryContext;
use super::build::Signature;
use super::build::build;
use super::draws::Draw;
use super::key::CODE_VERSION;
use super::key::LibraryKey;
use crate::error::{Error, Result};
use crate::hash::fnv1a64;
use crate::progress::Progress;

/// Layout version of a cache file.
pub const CACHE_FORMAT: u32 = 1;

// ---------------------------------------------------------------------------------------------
// The library and its cache
// ---------------------------------------------------------------------------------------------

/// A signature library for one key.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Library {
    /// What it was built for.
    pub key: LibraryKey,
    /// Wear grid, mm.
    pub grid_backlash_mm: Vec<f64>,
    /// The nuisance draws.
    pub draws: Vec<Draw>,
    /// Every signature, grid-major (grid index, then draw).
    pub signatures: Vec<Signature>,
    /// Wall time of the build, s.
    pub build_s: f64,
}

impl Library {
    /// The signature of grid point `g` and draw `r`.
    pub fn get(&self, g: usize, r: usize) -> &Signature {
        &self.signatures[g * self.draws.len() + r]
    }
}

/// Where a library came from.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum CacheStatus {
    /// Read from a valid cache file.
    Hit {
        /// The file.
        path: PathBuf,
    },
    /// Built now (and stored, when a cache folder was given).
    Built {
        /// Why it was built: no entry, stale, corrupt, or no cache.
        reason: String,
        /// The file written, if any.
        path: Option<PathBuf>,
    },
}

#[derive(Serialize, Deserialize)]
struct CacheFile {
    format: u32,
    code_version: u32,
    axlediag_version: String,
    key: LibraryKey,
    payload_hash: String,
    library: Library,
}

fn payload_hash(lib: &Library) -> String {
    let text = serde_json::to_string(lib).unwrap_or_default();
    format!("{:016x}", fnv1a64(text.as_bytes()))
}

/// The default cache folder: `$AXLEDIAG_CACHE`, else `$XDG_CACHE_HOME/axlediag`, else
/// `$HOME/.cache/axlediag`, else `.axlediag-cache` in the working folder.
pub fn default_cache_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("AXLEDIAG_CACHE") {
        return PathBuf::from(d);
    }
    if let Some(d) = std::env::var_os("XDG_CACHE_HOME") {
        return PathBuf::from(d).join("axlediag");
    }
    if let Some(d) = std::env::var_os("HOME") {
        return PathBuf::from(d).join(".cache").join("axlediag");
    }
    PathBuf::from(".axlediag-cache")
}

/// A library already read or built by this process, with the state of its cache file then.
type MemoEntry = (
    std::sync::Arc<Library>,
    Option<(std::time::SystemTime, u64)>,
);

/// Libraries already read or built by this process, by cache file.
fn memo() -> &'static std::sync::Mutex<std::collections::HashMap<PathBuf, MemoEntry>> {
    static MEMO: std::sync::OnceLock<
        std::sync::Mutex<std::collections::HashMap<PathBuf, MemoEntry>>,
    > = std::sync::OnceLock::new();
    MEMO.get_or_init(Default::default)
}

/// Modification time and length of the cache file: a file changed since it was read is read
/// (and checked) again, never answered from memory.
fn file_state(path: &Path) -> Option<(std::time::SystemTime, u64)> {
    let m = std::fs::metadata(path).ok()?;
    Some((m.modified().ok()?, m.len()))
}

fn memo_get(path: &Path, key: &LibraryKey) -> Option<std::sync::Arc<Library>> {
    let m = memo().lock().ok()?;
    let (lib, state) = m.get(path)?;
    (&lib.key == key && state.is_some() && *state == file_state(path)).then(|| lib.clone())
}

fn memo_put(path: &Path, lib: &std::sync::Arc<Library>) {
    if let Ok(mut m) = memo().lock() {
        m.insert(path.to_path_buf(), (lib.clone(), file_state(path)));
    }
}

/// Reads the cache entry at `path` for `key`: `Ok(lib)` when valid, `Err(reason)` otherwise.
fn read_cache(path: &Path, key: &LibraryKey) -> std::result::Result<Library, String> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Err("no cache entry".into()),
        Err(e) => return Err(format!("cache entry unreadable ({e})")),
    };
    let f: CacheFile = serde_json::from_str(&text)
        .map_err(|e| format!("corrupt cache entry {} ({e})", path.display()))?;
    if f.format != CACHE_FORMAT || f.code_version != CODE_VERSION.get() {
        return Err(format!(
            "stale cache entry (format {}, code version {}; expected {CACHE_FORMAT}, {CODE_VERSION})",
            f.format, f.code_version
        ));
    }
    if &f.key != key || &f.library.key != key {
        return Err("stale cache entry (built for another key)".into());
    }
    if payload_hash(&f.library) != f.payload_hash {
        return Err(format!(
            "corrupt cache entry {} (payload hash mismatch)",
            path.display()
        ));
    }
    Ok(f.library)
}

fn write_cache(path: &Path, lib: &Library) -> Result<()> {
    crate::files::ensure_parent(path)?;
    let file = CacheFile {
        format: CACHE_FORMAT,
        code_version: CODE_VERSION.get(),
        axlediag_version: env!("CARGO_PKG_VERSION").to_string(),
        key: lib.key.clone(),
        payload_hash: payload_hash(lib),
        library: lib.clone(),
    };
    let text = serde_json::to_string(&file).map_err(|e| Error::Serialize {
        path: path.to_path_buf(),
        what: "signature library".into(),
        detail: e.to_string(),
    })?;
    // Write beside and rename: a reader never sees half a file, a crash leaves the old entry.
    let tmp = path.with_extension(format!("tmp{}", std::process::id()));
    std::fs::write(&tmp, text).map_err(|e| Error::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

/// The library for `key`: from `cache_dir` when a valid entry is there, else built (and stored
/// there when a folder is given; a failure to store is reported in the status, not fatal).
///
/// # Errors
/// As [`build`].
pub fn library(
    ctx: &LibraryContext,
    key: &LibraryKey,
    cache_dir: Option<&Path>,
    progress: &Progress,
) -> Result<(std::sync::Arc<Library>, CacheStatus)> {
    let Some(dir) = cache_dir else {
        let lib = std::sync::Arc::new(build(ctx, key, progress)?);
        return Ok((
            lib,
            CacheStatus::Built {
                reason: "no cache folder".into(),
                path: None,
            },
        ));
    };
    let path = dir.join(format!("signatures-{}.json", key.digest()));
    // A library read or built once in this process is kept in memory (a monitor diagnoses many
    // recordings of one test cycle): its key fixes its content, so the copy is as good as the file.
    if let Some(lib) = memo_get(&path, key) {
        return Ok((lib, CacheStatus::Hit { path }));
    }
    let reason = match read_cache(&path, key) {
        Ok(lib) => {
            let lib = std::sync::Arc::new(lib);
            memo_put(&path, &lib);
            return Ok((lib, CacheStatus::Hit { path }));
        }
        Err(reason) => reason,
    };
    let lib = std::sync::Arc::new(build(ctx, key, progress)?);
    let status = match write_cache(&path, &lib) {
        Ok(()) => {
            memo_put(&path, &lib);
            CacheStatus::Built {
                reason,
                path: Some(path),
            }
        }
        Err(e) => CacheStatus::Built {
            reason: format!("{reason}; not stored: {e}"),
            path: None,
        },
    };
    Ok((lib, status))
}
