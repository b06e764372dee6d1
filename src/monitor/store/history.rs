//! [`Store`]: the history of one bench (an SQLite file) or of a plant (a PostgreSQL
//! database), behind one interface; [`HistoryDb`] says which.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use crate::error::{Error, MonitorError, Result};
use crate::identify::AxleModel;
use crate::monitor::FileOutcome;
use crate::monitor::alarms::{Alarm, AlarmOptions};
use crate::monitor::scan::Candidate;
use crate::monitor::store::postgres::PgDb;
use crate::monitor::store::sql::{DbError, DbErrorKind, DbResult, Sql};
use crate::monitor::store::sqlite::SqliteDb;
use crate::monitor::store::write::write_recording;

/// Where a history lives: what `--db` names.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum HistoryDb {
    /// An SQLite file (one bench).
    File(PathBuf),
    /// A PostgreSQL database, `postgres://user[:password]@host[:port]/database` (a plant).
    Postgres(String),
}

impl HistoryDb {
    /// A `postgres://` or `postgresql://` URL is a PostgreSQL database; anything else is a file.
    pub fn parse(s: &str) -> HistoryDb {
        if s.starts_with("postgres://") || s.starts_with("postgresql://") {
            HistoryDb::Postgres(s.to_string())
        } else {
            HistoryDb::File(PathBuf::from(s))
        }
    }
}

impl std::fmt::Display for HistoryDb {
    /// The file, or the URL without its password.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            HistoryDb::File(p) => write!(f, "{}", p.display()),
            HistoryDb::Postgres(u) => f.write_str(&super::postgres::without_password(u)),
        }
    }
}

/// An open history.
#[derive(Debug)]
pub struct Store {
    backend: Backend,
    /// The file, or the URL without its password: what messages name.
    path: PathBuf,
}

#[derive(Debug)]
enum Backend {
    Sqlite(SqliteDb),
    // A PostgreSQL client queries through `&mut`; the store's readers take `&self`. Boxed:
    // the client is large beside an SQLite connection.
    Postgres(Box<Mutex<PgDb>>),
}

/// How a recording ended up in the history.
#[derive(Debug, Clone, PartialEq)]
pub enum Stored {
    /// Stored (ok or failed) as recording `id`, with the alarms it raised.
    Recording {
        /// Row id in `recordings`.
        id: i64,
        /// Alarms raised by this recording.
        alarms: Vec<Alarm>,
        /// Meshing cycles of the axle up to the end of this recording (ok recordings only).
        meshing_cycles_total: Option<f64>,
    },
    /// Its content hash was already stored (by another run, process or bench): nothing written.
    AlreadyStored,
}

/// The error of a store operation: [`MonitorError::Storage`] when the store failed,
/// [`MonitorError::Database`] when what was written or read was refused.
pub(super) fn store_err(path: &Path, what: &str, e: DbError) -> Error {
    let (path, what, detail) = (path.to_path_buf(), what.to_string(), e.detail);
    match e.kind {
        DbErrorKind::Data => Error::Monitor(MonitorError::Database { path, what, detail }),
        DbErrorKind::Storage | DbErrorKind::Transient { .. } => {
            Error::Monitor(MonitorError::Storage { path, what, detail })
        }
    }
}

/// The connection, unless a thread panicked while using it.
fn locked<'a>(
    m: &'a Mutex<PgDb>,
    path: &Path,
    what: &str,
) -> Result<std::sync::MutexGuard<'a, PgDb>> {
    m.lock().map_err(|_| {
        store_err(
            path,
            what,
            DbError {
                kind: DbErrorKind::Storage,
                detail: "a thread using this connection panicked".into(),
            },
        )
    })
}

impl Store {
    /// Opens (or creates) the SQLite history at `path` and migrates it to the current schema.
    ///
    /// # Errors
    /// [`MonitorError::Database`] when SQLite fails, [`MonitorError::SchemaVersion`] for a newer schema.
    pub fn open(path: &Path) -> Result<Store> {
        Ok(Store {
            backend: Backend::Sqlite(SqliteDb::open(path)?),
            path: path.to_path_buf(),
        })
    }

    /// Opens an existing SQLite history for reading (trend); it must exist.
    ///
    /// # Errors
    /// [`MonitorError::HistoryQuery`] when the file does not exist; as [`Store::open`].
    pub fn open_existing(path: &Path) -> Result<Store> {
        if !path.is_file() {
            return Err(Error::Monitor(MonitorError::HistoryQuery {
                path: path.to_path_buf(),
                what: "history database".into(),
                expected: "an existing file written by `axlediag monitor`".into(),
                got: "no such file".into(),
            }));
        }
        Store::open(path)
    }

    /// Opens (or creates) the history `db` of either backend, migrated to the current schema.
    ///
    /// # Errors
    /// As [`Store::open`]; [`MonitorError::Storage`] when the server cannot be reached.
    pub fn connect(db: &HistoryDb) -> Result<Store> {
        match db {
            HistoryDb::File(p) => Store::open(p),
            HistoryDb::Postgres(url) => {
                let pg = PgDb::connect(url)?;
                Ok(Store {
                    path: PathBuf::from(pg.shown()),
                    backend: Backend::Postgres(Box::new(Mutex::new(pg))),
                })
            }
        }
    }

    /// Opens the history `db` for reading: a file must exist (a database is created empty).
    ///
    /// # Errors
    /// As [`Store::open_existing`] and [`Store::connect`].
    pub fn connect_existing(db: &HistoryDb) -> Result<Store> {
        match db {
            HistoryDb::File(p) => Store::open_existing(p),
            HistoryDb::Postgres(_) => Store::connect(db),
        }
    }

    /// The database file, or the PostgreSQL URL without its password.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The SQLite connection, for tests and tools that query the file directly; `None` for
    /// PostgreSQL.
    pub fn sqlite_conn(&self) -> Option<&rusqlite::Connection> {
        match &self.backend {
            Backend::Sqlite(s) => Some(&s.conn),
            Backend::Postgres(_) => None,
        }
    }

    /// Runs `f` in one transaction of the history: a write transaction when `write` (one
    /// recording, an import), else a read transaction that sees one commit throughout.
    /// PostgreSQL runs `f` again when the transaction fails for a reason that passes, so `f`
    /// must do nothing but SQL. `what` names the work in errors.
    ///
    /// # Errors
    /// [`MonitorError::Database`], [`MonitorError::Storage`].
    pub fn transaction<T>(
        &self,
        write: bool,
        what: &str,
        f: &mut dyn FnMut(&mut dyn Sql) -> DbResult<T>,
    ) -> Result<T> {
        let r = match &self.backend {
            Backend::Sqlite(s) => s.transaction(write, f),
            Backend::Postgres(m) => {
                locked(m, &self.path, what)?.transaction(write, &mut |tx| f(tx))
            }
        };
        r.map_err(|e| store_err(&self.path, what, e))
    }

    /// The schema version of the open history.
    ///
    /// # Errors
    /// [`MonitorError::Database`].
    pub fn user_version(&self) -> Result<i64> {
        match &self.backend {
            Backend::Sqlite(s) => s.user_version(),
            Backend::Postgres(m) => {
                let what = "reading the schema version";
                locked(m, &self.path, what)?
                    .user_version()
                    .map_err(|e| store_err(&self.path, what, e))
            }
        }
    }

    /// Every content hash stored (ok and failed).
    ///
    /// # Errors
    /// [`MonitorError::Database`].
    pub fn stored_hashes(&self) -> Result<HashSet<String>> {
        self.transaction(false, "reading stored hashes", &mut |tx| {
            tx.query("SELECT content_hash FROM recordings", &[])?
                .iter()
                .map(|r| r.get(0))
                .collect()
        })
    }

    /// The axle models stored, by serial. A stored model this build cannot read (another
    /// format) is not used: the axle's next calibration recording is identified and replaces it.
    ///
    /// # Errors
    /// [`MonitorError::Database`].
    pub fn axle_models(&self) -> Result<HashMap<String, AxleModel>> {
        let rows: Vec<(String, String)> =
            self.transaction(false, "reading axle models", &mut |tx| {
                tx.query(
                "SELECT a.serial, m.model_toml FROM axle_models m JOIN axles a ON a.id = m.axle_id",
                &[],
            )?
            .iter()
            .map(|r| Ok((r.get(0)?, r.get(1)?)))
            .collect()
            })?;
        let mut out = HashMap::new();
        for (serial, text) in rows {
            let origin = PathBuf::from(format!("{} (axle model of {serial})", self.path.display()));
            if let Ok(m) = AxleModel::parse(&text, &origin) {
                out.insert(serial, m);
            }
        }
        Ok(out)
    }

    /// SQLite's `PRAGMA integrity_check` (`ok`, or its list of problems); `ok` for PostgreSQL,
    /// which checks its pages itself.
    ///
    /// # Errors
    /// [`MonitorError::Database`].
    pub fn integrity_check(&self) -> Result<String> {
        match &self.backend {
            Backend::Sqlite(s) => s
                .integrity_check()
                .map_err(|e| store_err(&self.path, "checking integrity", e)),
            Backend::Postgres(_) => Ok("ok".into()),
        }
    }

    /// Stores one recording — its row, features, order lines, diagnosis, then the limits it
    /// completes and the alarms it raises — in one transaction. `outcome` is the processing
    /// result, or the failure's text.
    ///
    /// # Errors
    /// [`MonitorError::Database`] (the transaction is rolled back: nothing of this recording
    /// is kept), [`MonitorError::Storage`].
    pub fn store_recording(
        &mut self,
        cand: &Candidate,
        content_hash: &str,
        outcome: std::result::Result<&FileOutcome, &str>,
        opts: &AlarmOptions,
    ) -> Result<Stored> {
        let what = format!("storing {}", cand.path.display());
        self.transaction(true, &what, &mut |tx| {
            write_recording(tx, cand, content_hash, outcome, opts)
        })
    }
}
