//! The embedded backend: one SQLite file (rusqlite, bundled SQLite, WAL journal), for a
//! single bench.
//!
//! The schema is versioned by `PRAGMA user_version`. A write transaction is `BEGIN
//! IMMEDIATE`: it holds the file's one write lock, so writers on one machine queue for it (up
//! to [`LOCK_WAIT`]) and nothing needs to be retried.
//!
//! `synchronous = NORMAL` in WAL mode: a committed recording survives a crash of the process; a
//! power cut may lose the last few commits (never the file's consistency) and a rerun redoes them.

use std::path::{Path, PathBuf};
use std::time::Duration;

use rusqlite::types::{ToSqlOutput, ValueRef};
use rusqlite::{Connection, Transaction, TransactionBehavior};

use crate::error::{Error, MonitorError, Result};
use crate::monitor::store::schema::{MIGRATIONS, schema_version};
use crate::monitor::store::sql::{DbError, DbErrorKind, DbResult, Row, Sql, Value};

/// An open SQLite history.
#[derive(Debug)]
pub(super) struct SqliteDb {
    pub(super) conn: Connection,
    path: PathBuf,
}

impl SqliteDb {
    /// Opens (or creates) the file and migrates it to the current schema.
    pub(super) fn open(path: &Path) -> Result<SqliteDb> {
        if let Some(dir) = path.parent()
            && !dir.as_os_str().is_empty()
        {
            std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        }
        let conn = Connection::open(path).map_err(|e| db_err(path, "opening", e))?;
        let mut s = SqliteDb {
            conn,
            path: path.to_path_buf(),
        };
        s.configure()?;
        s.migrate()?;
        Ok(s)
    }

    fn configure(&mut self) -> Result<()> {
        let path = self.path.clone();
        self.conn
            .busy_timeout(LOCK_WAIT)
            .map_err(|e| db_err(&path, "setting the busy timeout", e))?;
        // A second process creating the same new history can hold the lock the switch needs in
        // a way SQLite reports at once as busy, without waiting: retry for as long as the timeout.
        let mode: String = retry_busy(|| {
            self.conn
                .query_row("PRAGMA journal_mode = WAL", [], |r| r.get(0))
        })
        .map_err(|e| db_err(&path, "switching to WAL", e))?;
        if !mode.eq_ignore_ascii_case("wal") {
            return Err(Error::Monitor(MonitorError::Database {
                path,
                what: "switching to WAL".into(),
                detail: format!("journal mode is `{mode}`, expected `wal`"),
            }));
        }
        self.conn
            .execute_batch("PRAGMA synchronous = NORMAL; PRAGMA foreign_keys = ON;")
            .map_err(|e| db_err(&path, "setting pragmas", e))
    }

    fn migrate(&mut self) -> Result<()> {
        let path = self.path.clone();
        // Up to date: no write lock needed (a trend beside a running monitor never waits here).
        if self.user_version()? == schema_version() {
            return Ok(());
        }
        let conn = &self.conn;
        let tx =
            retry_busy(move || Transaction::new_unchecked(conn, TransactionBehavior::Immediate))
                .map_err(|e| db_err(&path, "starting the schema migration", e))?;
        let v: i64 = tx
            .query_row("PRAGMA user_version", [], |r| r.get(0))
            .map_err(|e| db_err(&path, "reading the schema version", e))?;
        if v > schema_version() {
            return Err(Error::Monitor(MonitorError::SchemaVersion {
                path,
                expected: schema_version(),
                got: v,
            }));
        }
        for (i, sql) in MIGRATIONS.iter().enumerate().skip(v as usize) {
            tx.execute_batch(sql)
                .map_err(|e| db_err(&path, &format!("migrating schema {i} → {}", i + 1), e))?;
            tx.pragma_update(None, "user_version", (i + 1) as i64)
                .map_err(|e| db_err(&path, "writing the schema version", e))?;
        }
        tx.commit()
            .map_err(|e| db_err(&path, "committing the schema migration", e))
    }

    /// The schema version of the file.
    pub(super) fn user_version(&self) -> Result<i64> {
        self.conn
            .query_row("PRAGMA user_version", [], |r| r.get(0))
            .map_err(|e| db_err(&self.path, "reading the schema version", e))
    }

    /// `PRAGMA integrity_check`: `ok`, or SQLite's list of problems.
    pub(super) fn integrity_check(&self) -> DbResult<String> {
        let rows = SqliteSql(&self.conn).query("PRAGMA integrity_check", &[])?;
        let lines: Vec<String> = rows.iter().map(|r| r.get(0)).collect::<DbResult<_>>()?;
        Ok(lines.join("\n"))
    }

    /// Runs `f` in one transaction: a write transaction (`BEGIN IMMEDIATE`, the file's write
    /// lock) or a read one (`BEGIN DEFERRED`: every query sees the same commit, even while a
    /// monitor writes). Committed when `f` succeeds, rolled back otherwise.
    pub(super) fn transaction<T>(
        &self,
        write: bool,
        f: &mut dyn FnMut(&mut dyn Sql) -> DbResult<T>,
    ) -> DbResult<T> {
        let behavior = if write {
            TransactionBehavior::Immediate
        } else {
            TransactionBehavior::Deferred
        };
        let tx = Transaction::new_unchecked(&self.conn, behavior).map_err(classify)?;
        let out = f(&mut SqliteSql(&tx))?;
        tx.commit().map_err(classify)?;
        Ok(out)
    }
}

/// A statement runner on a connection inside a transaction.
struct SqliteSql<'a>(&'a Connection);

impl Sql for SqliteSql<'_> {
    fn execute(&mut self, sql: &str, params: &[Value]) -> DbResult<u64> {
        let mut st = self.0.prepare_cached(sql).map_err(classify)?;
        let n = st
            .execute(rusqlite::params_from_iter(params))
            .map_err(classify)?;
        Ok(n as u64)
    }

    fn query(&mut self, sql: &str, params: &[Value]) -> DbResult<Vec<Row>> {
        let mut st = self.0.prepare_cached(sql).map_err(classify)?;
        let width = st.column_count();
        let mut rows = st
            .query(rusqlite::params_from_iter(params))
            .map_err(classify)?;
        let mut out = Vec::new();
        while let Some(r) = rows.next().map_err(classify)? {
            let mut row = Vec::with_capacity(width);
            for i in 0..width {
                row.push(match r.get_ref(i).map_err(classify)? {
                    ValueRef::Null => Value::Null,
                    ValueRef::Integer(v) => Value::Int(v),
                    ValueRef::Real(v) => Value::Real(v),
                    ValueRef::Text(t) => Value::Text(String::from_utf8_lossy(t).into_owned()),
                    ValueRef::Blob(_) => {
                        return Err(DbError::data(format!("column {i} holds a blob")));
                    }
                });
            }
            out.push(Row(row));
        }
        Ok(out)
    }

    fn lock(&mut self, _key: &str) -> DbResult<()> {
        Ok(())
    }
}

impl rusqlite::ToSql for Value {
    fn to_sql(&self) -> rusqlite::Result<ToSqlOutput<'_>> {
        Ok(match self {
            Value::Null => ToSqlOutput::Borrowed(ValueRef::Null),
            Value::Int(v) => ToSqlOutput::Borrowed(ValueRef::Integer(*v)),
            Value::Real(v) => ToSqlOutput::Borrowed(ValueRef::Real(*v)),
            Value::Text(s) => ToSqlOutput::Borrowed(ValueRef::Text(s.as_bytes())),
        })
    }
}

/// The error of a store operation on the file at `path`.
pub(super) fn db_err(path: &Path, what: &str, e: rusqlite::Error) -> Error {
    super::history::store_err(path, what, classify(e))
}

fn classify(e: rusqlite::Error) -> DbError {
    DbError {
        kind: if is_storage_failure(&e) {
            DbErrorKind::Storage
        } else {
            DbErrorKind::Data
        },
        detail: e.to_string(),
    }
}

/// How long a history waits for another process's lock (busy timeout and schema-setup retries).
const LOCK_WAIT: Duration = Duration::from_secs(30);

/// Runs `f` again while SQLite says the database is busy or locked, up to [`LOCK_WAIT`].
fn retry_busy<T>(mut f: impl FnMut() -> rusqlite::Result<T>) -> rusqlite::Result<T> {
    let start = std::time::Instant::now();
    let mut pause = Duration::from_millis(5);
    loop {
        match f() {
            Err(rusqlite::Error::SqliteFailure(e, m))
                if matches!(
                    e.code,
                    rusqlite::ErrorCode::DatabaseBusy | rusqlite::ErrorCode::DatabaseLocked
                ) =>
            {
                if start.elapsed() >= LOCK_WAIT {
                    return Err(rusqlite::Error::SqliteFailure(e, m));
                }
                std::thread::sleep(pause);
                pause = (pause * 2).min(Duration::from_millis(200));
            }
            r => return r,
        }
    }
}

/// Whether SQLite failed for a reason of the store, not of the values written: a full disk, an
/// I/O error, a locked, busy or read-only file. Such a failure says nothing about the recording,
/// so it must never be stored as the recording's failure.
fn is_storage_failure(e: &rusqlite::Error) -> bool {
    use rusqlite::ErrorCode as C;
    matches!(
        e,
        rusqlite::Error::SqliteFailure(f, _) if matches!(
            f.code,
            C::DiskFull
                | C::SystemIoFailure
                | C::DatabaseBusy
                | C::DatabaseLocked
                | C::ReadOnly
                | C::CannotOpen
                | C::PermissionDenied
                | C::OutOfMemory
                | C::FileLockingProtocolFailed
                | C::NoLargeFileSupport
                | C::OperationInterrupted
        )
    )
}
