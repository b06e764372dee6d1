//! Filesystem helpers shared by every layer: the folder of an output, the regular-file check
//! before a file is opened, and file names made from names found in data.
//!
//! A name found in data (a channel name from a sidecar or a CSV header, an axle serial, a
//! recording's stem) never goes into a path as it is: [`OutputNames::claim`] turns it into one
//! file-name component that
//!
//! | property | how |
//! |---|---|
//! | has no separator, `.`/`..`, NUL or control character | every character other than a letter, a digit, `-` or `_` becomes `_` (so `.` too), a leading `-` too |
//! | is bounded | at most [`MAX_COMPONENT_BYTES`] bytes of the name (cut at a character boundary) |
//! | is not a reserved device name | `CON`, `PRN`, `AUX`, `NUL`, `COM0`–`COM9`, `LPT0`–`LPT9` (any case) get a trailing `_` |
//! | is unique in its folder | compared case-insensitively; a repeat gets `_2`, `_3`, … |
//!
//! and reports each name it had to change ([`OutputNames::renamed`]), so a run can say which
//! file holds which channel. The empty name becomes `_`.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::{Error, Result};

/// Longest file-name component made from a name, in bytes (before a prefix, a `_<n>` suffix and
/// the extension: file systems allow 255).
pub const MAX_COMPONENT_BYTES: usize = 96;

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

/// What sits at `path` when it is not a regular file, in words (`a directory`, `a FIFO`, …);
/// `Ok(None)` for a regular file (a symbolic link to one included).
///
/// # Errors
/// [`Error::Io`] naming the path when it cannot be examined (it does not exist, a symbolic-link
/// loop, a dangling link, no permission).
pub fn non_regular_kind(path: &Path) -> Result<Option<&'static str>> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    let t = meta.file_type();
    if t.is_file() {
        return Ok(None);
    }
    Ok(Some(if t.is_dir() {
        "a directory"
    } else {
        special_kind(&t)
    }))
}

#[cfg(unix)]
fn special_kind(t: &std::fs::FileType) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    if t.is_fifo() {
        "a FIFO (named pipe)"
    } else if t.is_socket() {
        "a socket"
    } else if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else {
        "not a regular file"
    }
}

#[cfg(not(unix))]
fn special_kind(_: &std::fs::FileType) -> &'static str {
    "not a regular file"
}

/// Checks that `path` is a regular file (or a symbolic link to one) before it is opened: a FIFO
/// would block the reader, a directory would fail later with a vaguer message. `what` names the
/// file's role in the message (`recording`, `sidecar channel map`).
///
/// # Errors
/// [`Error::NotRegularFile`] naming the path and what is there; [`Error::Io`] when it cannot be
/// examined.
pub fn check_regular_file(path: &Path, what: &str) -> Result<()> {
    match non_regular_kind(path)? {
        None => Ok(()),
        Some(found) => Err(Error::NotRegularFile {
            path: path.to_path_buf(),
            what: what.to_string(),
            found: found.to_string(),
        }),
    }
}

/// `Ok(Some(path))` when something exists at `path` (following links) and is a regular file,
/// `Ok(None)` when nothing is there (not even a dangling link).
///
/// # Errors
/// [`Error::NotRegularFile`] when something else is there (a directory, a FIFO, a link loop or a
/// dangling link: then `found` says so); [`Error::Io`] when it cannot be examined.
pub fn optional_regular_file(path: &Path, what: &str) -> Result<Option<PathBuf>> {
    match std::fs::symlink_metadata(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(Error::io(path, e)),
        Ok(_) => {}
    }
    let found = match std::fs::metadata(path) {
        Ok(m) if m.is_file() => return Ok(Some(path.to_path_buf())),
        Ok(m) if m.is_dir() => "a directory".to_string(),
        Ok(m) => special_kind(&m.file_type()).to_string(),
        // The link itself exists, its target cannot be reached.
        Err(e) => format!("a symbolic link that cannot be followed ({e})"),
    };
    Err(Error::NotRegularFile {
        path: path.to_path_buf(),
        what: what.to_string(),
        found,
    })
}

/// A data-derived name changed on its way into a file name.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct RenamedFile {
    /// The name as the data give it (a channel name, a serial).
    pub name: String,
    /// The file name (without extension) or folder it was written under.
    pub file: String,
}

/// The file names handed out in one output folder: each name found in data gets a safe, unique
/// component (see the module doc).
#[derive(Debug, Clone, Default)]
pub struct OutputNames {
    /// Names taken, lowercase (case-insensitive file systems).
    taken: HashSet<String>,
    renamed: Vec<RenamedFile>,
}

impl OutputNames {
    /// No name taken yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Marks a fixed name (written by the program, e.g. `speed_profile`) as taken.
    pub fn reserve(&mut self, fixed: &str) {
        self.taken.insert(fixed.to_lowercase());
    }

    /// The file name (without extension) `<prefix><name, made safe>`, unique in the folder;
    /// `prefix` is the program's own text (e.g. `spectrum_`). The same data name claimed twice
    /// gets two names.
    pub fn claim(&mut self, prefix: &str, name: &str) -> String {
        let component = safe_component(name);
        let base = format!("{prefix}{component}");
        let base = if is_reserved_device(&base) {
            format!("{base}_")
        } else {
            base
        };
        let mut stem = base.clone();
        let mut n = 1;
        while self.taken.contains(&stem.to_lowercase()) {
            n += 1;
            stem = format!("{base}_{n}");
        }
        self.taken.insert(stem.to_lowercase());
        if stem != format!("{prefix}{name}") {
            self.renamed.push(RenamedFile {
                name: name.to_string(),
                file: stem.clone(),
            });
        }
        stem
    }

    /// The names that were changed (made safe or made unique), in the order claimed.
    pub fn renamed(&self) -> &[RenamedFile] {
        &self.renamed
    }
}

/// `name` made safe as a file-name component, not yet unique (see the module doc).
pub fn safe_component(name: &str) -> String {
    let mut out = String::with_capacity(name.len().min(MAX_COMPONENT_BYTES));
    for (i, c) in name.chars().enumerate() {
        let keep = (c.is_alphanumeric() && !c.is_control()) || c == '_' || (c == '-' && i > 0);
        let c = if keep { c } else { '_' };
        if out.len() + c.len_utf8() > MAX_COMPONENT_BYTES {
            break;
        }
        out.push(c);
    }
    if out.is_empty() {
        out.push('_');
    }
    out
}

/// True for a file name given by a user (e.g. a data-set entry) that stays in its folder: letters,
/// digits, `-`, `_` and `.`, not starting with `.` or `-`, at most 255 bytes, not a device name.
pub fn is_plain_file_name(name: &str) -> bool {
    !name.is_empty()
        && name.len() <= 255
        && !name.starts_with(['.', '-'])
        && name
            .chars()
            .all(|c| (c.is_alphanumeric() && !c.is_control()) || matches!(c, '-' | '_' | '.'))
        && !is_reserved_device(name)
}

/// True for the device names Windows reserves (also with an extension).
fn is_reserved_device(stem: &str) -> bool {
    let base = stem.split('.').next().unwrap_or(stem).to_ascii_uppercase();
    matches!(base.as_str(), "CON" | "PRN" | "AUX" | "NUL")
        || ((base.starts_with("COM") || base.starts_with("LPT"))
            && base.len() == 4
            && base.as_bytes()[3].is_ascii_digit())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hostile_names_become_one_bounded_component_each() {
        let long = "x".repeat(300);
        let mut names = OutputNames::new();
        for name in [
            "../x",
            "/abs",
            "a/b",
            "a\\b",
            "..",
            ".",
            "a\0b",
            "tab\there",
            long.as_str(),
            "ü-ß",
            "CON",
            "con",
            "",
            "-rf",
        ] {
            let stem = names.claim("", name);
            assert!(!stem.is_empty(), "{name:?}");
            assert!(stem.len() <= MAX_COMPONENT_BYTES + 3, "{name:?} → {stem}");
            assert!(
                !stem.contains(['/', '\\', '.', '\0']) && !stem.chars().any(char::is_control),
                "{name:?} → {stem:?}"
            );
            assert!(!stem.starts_with('-'), "{stem}");
            assert!(!is_reserved_device(&stem), "{stem}");
            let p = Path::new("out").join(&stem);
            assert_eq!(p.parent(), Some(Path::new("out")), "{name:?}");
        }
        assert_eq!(names.claim("", "ü-ß_"), "ü-ß_");
    }

    #[test]
    fn plain_file_names_stay_in_their_folder() {
        for ok in ["run_001.wav", "AX-0001.csv", "mesure_é.wav"] {
            assert!(is_plain_file_name(ok), "{ok}");
        }
        for bad in [
            "../x.wav",
            "/abs.wav",
            "a/b.wav",
            "..",
            ".",
            ".hidden.wav",
            "",
            "CON.wav",
            "-rf.wav",
            "a\0b.wav",
        ] {
            assert!(!is_plain_file_name(bad), "{bad:?}");
        }
    }

    #[test]
    fn names_differing_only_in_punctuation_or_case_get_suffixes() {
        let mut names = OutputNames::new();
        names.reserve("speed_profile");
        assert_eq!(
            names.claim("spectrum_", "acc_pinion"),
            "spectrum_acc_pinion"
        );
        assert_eq!(
            names.claim("spectrum_", "acc.pinion"),
            "spectrum_acc_pinion_2"
        );
        assert_eq!(
            names.claim("spectrum_", "ACC_PINION"),
            "spectrum_ACC_PINION_3"
        );
        assert_eq!(names.claim("speed_", "profile"), "speed_profile_2");
        assert_eq!(names.claim("", "AX.9"), "AX_9");
        assert_eq!(names.claim("", "AX_9"), "AX_9_2");
        let renamed: Vec<&str> = names.renamed().iter().map(|r| r.name.as_str()).collect();
        assert_eq!(
            renamed,
            ["acc.pinion", "ACC_PINION", "profile", "AX.9", "AX_9"]
        );
    }
}
