//! The plant backend: one PostgreSQL database shared by many benches (the sync `postgres`
//! client, no TLS: the history is meant for the plant's own network).
//!
//! The schema is the SQLite one ([`schema::postgres_dialect`]), its version kept in the
//! one-row table `axlediag_schema`; migrations run under an advisory lock, so monitors that
//! start together on a new database create it once.
//!
//! Many writers: a recording's transaction (PostgreSQL's default READ COMMITTED) first takes
//! the advisory locks of its axle (and, with line limits, of the line) — [`Sql::lock`] — so
//! the writers of one axle queue as SQLite's writers do, while other axles are written at the
//! same time. The content hash is unique across the plant: two benches storing the same file
//! at once meet on that constraint, and the loser's retry finds it stored. A transaction that
//! fails for a reason that passes (a serialization failure, a deadlock, that unique race, a
//! dropped connection or a restarting server) is rolled back whole and run again after a pause
//! that doubles from [`FIRST_PAUSE`] to [`LONGEST_PAUSE`], reconnecting when the connection
//! is gone, for up to [`RETRY_WINDOW`]; then the store fails (`MonitorError::Storage`) and
//! nothing of the recording is kept.

use std::collections::HashMap;
use std::error::Error as StdError;
use std::str::FromStr;
use std::time::{Duration, Instant};

use bytes::BytesMut;
use postgres::error::SqlState;
use postgres::types::{FromSql, IsNull, ToSql, Type, to_sql_checked};
use postgres::{Client, Config, IsolationLevel, NoTls, Statement};
use sha2::{Digest, Sha256};

use crate::error::{Error, MonitorError, Result};
use crate::monitor::store::schema::{MIGRATIONS, postgres_dialect, schema_version};
use crate::monitor::store::sql::{DbError, DbErrorKind, DbResult, Row, Sql, Value};

/// First pause before a transaction is run again.
pub const FIRST_PAUSE: Duration = Duration::from_millis(20);
/// Longest pause between two attempts.
pub const LONGEST_PAUSE: Duration = Duration::from_secs(2);
/// How long a transaction is retried (a server restart, a failover) before the store fails.
pub const RETRY_WINDOW: Duration = Duration::from_secs(60);

/// Prepared statements kept per connection before the cache is emptied (multi-row inserts
/// of every length are distinct statements).
const STATEMENT_CACHE: usize = 2000;

/// An open PostgreSQL history.
pub(super) struct PgDb {
    config: Config,
    /// The URL without its password, for messages.
    shown: String,
    client: Option<Client>,
    statements: HashMap<String, Statement>,
}

impl std::fmt::Debug for PgDb {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PgDb").field("url", &self.shown).finish()
    }
}

impl Drop for PgDb {
    fn drop(&mut self) {
        // Closing writes a goodbye to a server that may be gone.
        let _no_sigpipe = crate::monitor::net::NoSigpipe::new();
        self.statements.clear();
        self.client = None;
    }
}

/// `url` with the password of its user part left out.
pub fn without_password(url: &str) -> String {
    let Some((scheme, rest)) = url.split_once("://") else {
        return url.to_string();
    };
    let (auth, host) = match rest.rsplit_once('@') {
        Some((a, h)) if !a.contains('/') => (a, h),
        _ => return url.to_string(),
    };
    let user = auth.split_once(':').map_or(auth, |(u, _)| u);
    format!("{scheme}://{user}@{host}")
}

impl PgDb {
    /// Connects to `url` (retrying while the server is not up yet, for up to
    /// [`RETRY_WINDOW`]) and migrates the database to the current schema.
    pub(super) fn connect(url: &str) -> Result<PgDb> {
        let shown = without_password(url);
        let mut config = Config::from_str(url).map_err(|e| {
            Error::Monitor(MonitorError::Database {
                path: shown.clone().into(),
                what: "reading the PostgreSQL URL".into(),
                detail: format!("{e}: expected postgres://user[:password]@host[:port]/database"),
            })
        })?;
        config.connect_timeout(Duration::from_secs(5));
        config.application_name("axlediag");
        let mut db = PgDb {
            config,
            shown,
            client: None,
            statements: HashMap::new(),
        };
        db.migrate()?;
        Ok(db)
    }

    /// The URL without its password.
    pub(super) fn shown(&self) -> &str {
        &self.shown
    }

    fn migrate(&mut self) -> Result<()> {
        let shown = self.shown.clone();
        let current = schema_version();
        let found = self
            .transaction(true, &mut |tx| {
                tx.lock("schema")?;
                tx.execute(
                    "CREATE TABLE IF NOT EXISTS axlediag_schema (version BIGINT NOT NULL)",
                    &[],
                )?;
                let v: i64 = match tx.query_opt("SELECT version FROM axlediag_schema", &[])? {
                    Some(r) => r.get(0)?,
                    None => {
                        tx.execute("INSERT INTO axlediag_schema (version) VALUES (0)", &[])?;
                        0
                    }
                };
                if v > current {
                    return Ok(Err(v));
                }
                for (i, sql) in MIGRATIONS.iter().enumerate().skip(v as usize) {
                    tx.execute_batch(&postgres_dialect(sql))
                        .map_err(|e| DbError {
                            detail: format!("migrating schema {i} → {}: {}", i + 1, e.detail),
                            ..e
                        })?;
                    tx.execute(
                        "UPDATE axlediag_schema SET version = ?1",
                        &[Value::Int(i as i64 + 1)],
                    )?;
                }
                Ok(Ok(()))
            })
            .map_err(|e| super::history::store_err(shown.as_ref(), "migrating the schema", e))?;
        found.map_err(|got| {
            Error::Monitor(MonitorError::SchemaVersion {
                path: shown.into(),
                expected: current,
                got,
            })
        })
    }

    /// The schema version of the database.
    pub(super) fn user_version(&mut self) -> DbResult<i64> {
        self.transaction(false, &mut |tx| {
            tx.query_one("SELECT version FROM axlediag_schema", &[])?
                .get(0)
        })
    }

    fn client(&mut self) -> DbResult<&mut Client> {
        if self.client.as_ref().is_none_or(Client::is_closed) {
            self.statements.clear();
            self.client = None;
            let c = self.config.connect(NoTls).map_err(|e| DbError {
                kind: DbErrorKind::Transient { reconnect: true },
                detail: format!("connecting: {e}"),
            })?;
            self.client = Some(c);
        }
        self.client.as_mut().ok_or_else(|| DbError {
            kind: DbErrorKind::Transient { reconnect: true },
            detail: "no connection".into(),
        })
    }

    /// Runs `f` in one transaction, committed when it succeeds; run again whole (after a
    /// rollback, and a reconnect when the connection is gone) while it fails for a reason that
    /// passes (module docs). A read transaction is REPEATABLE READ, READ ONLY: every query of
    /// a trend sees the same commit.
    pub(super) fn transaction<T>(
        &mut self,
        write: bool,
        f: &mut dyn FnMut(&mut PgSql) -> DbResult<T>,
    ) -> DbResult<T> {
        let _no_sigpipe = crate::monitor::net::NoSigpipe::new();
        let start = Instant::now();
        let mut pause = FIRST_PAUSE;
        loop {
            let e = match self.attempt(write, f) {
                Ok(v) => return Ok(v),
                Err(e) => e,
            };
            let DbErrorKind::Transient { reconnect } = e.kind else {
                return Err(e);
            };
            if start.elapsed() + pause > RETRY_WINDOW {
                return Err(DbError {
                    kind: DbErrorKind::Storage,
                    detail: format!(
                        "{} (still failing after {:.0} s of retries)",
                        e.detail,
                        start.elapsed().as_secs_f64()
                    ),
                });
            }
            if reconnect {
                self.client = None;
            }
            std::thread::sleep(pause);
            pause = (pause * 2).min(LONGEST_PAUSE);
        }
    }

    fn attempt<T>(
        &mut self,
        write: bool,
        f: &mut dyn FnMut(&mut PgSql) -> DbResult<T>,
    ) -> DbResult<T> {
        if self.statements.len() > STATEMENT_CACHE {
            self.statements.clear();
        }
        let mut statements = std::mem::take(&mut self.statements);
        let client = self.client()?;
        let r = (|| {
            let tx = if write {
                client.transaction()
            } else {
                client
                    .build_transaction()
                    .isolation_level(IsolationLevel::RepeatableRead)
                    .read_only(true)
                    .start()
            }
            .map_err(classify)?;
            let mut sql = PgSql {
                tx,
                statements: &mut statements,
            };
            let out = f(&mut sql)?;
            sql.tx.commit().map_err(classify)?;
            Ok(out)
        })();
        self.statements = statements;
        r
    }
}

/// A statement runner inside a PostgreSQL transaction, with the connection's prepared
/// statements.
pub(super) struct PgSql<'a> {
    tx: postgres::Transaction<'a>,
    statements: &'a mut HashMap<String, Statement>,
}

impl PgSql<'_> {
    fn statement(&mut self, sql: &str) -> DbResult<Statement> {
        if let Some(s) = self.statements.get(sql) {
            return Ok(s.clone());
        }
        let s = self.tx.prepare(&placeholders(sql)).map_err(classify)?;
        self.statements.insert(sql.to_string(), s.clone());
        Ok(s)
    }

    /// Runs several statements (a migration) without parameters.
    fn execute_batch(&mut self, sql: &str) -> DbResult<()> {
        self.tx.batch_execute(sql).map_err(classify)
    }
}

impl Sql for PgSql<'_> {
    fn execute(&mut self, sql: &str, params: &[Value]) -> DbResult<u64> {
        let st = self.statement(sql)?;
        let p: Vec<&(dyn ToSql + Sync)> = params.iter().map(|v| v as _).collect();
        self.tx.execute(&st, &p).map_err(classify)
    }

    fn query(&mut self, sql: &str, params: &[Value]) -> DbResult<Vec<Row>> {
        let st = self.statement(sql)?;
        let p: Vec<&(dyn ToSql + Sync)> = params.iter().map(|v| v as _).collect();
        let rows = self.tx.query(&st, &p).map_err(classify)?;
        rows.iter()
            .map(|r| {
                (0..r.len())
                    .map(|i| r.try_get::<_, Value>(i).map_err(classify))
                    .collect::<DbResult<Vec<Value>>>()
                    .map(Row)
            })
            .collect()
    }

    fn lock(&mut self, key: &str) -> DbResult<()> {
        let d = Sha256::digest(format!("axlediag {key}").as_bytes());
        let mut k = [0u8; 8];
        k.copy_from_slice(&d[..8]);
        self.query(
            "SELECT pg_advisory_xact_lock(?1)",
            &[Value::Int(i64::from_be_bytes(k))],
        )
        .map(drop)
    }
}

/// `?1, ?2, …` → `$1, $2, …` (no statement of ours has a `?` inside a literal).
fn placeholders(sql: &str) -> String {
    let mut out = String::with_capacity(sql.len());
    let mut it = sql.chars().peekable();
    while let Some(c) = it.next() {
        if c == '?' && it.peek().is_some_and(char::is_ascii_digit) {
            out.push('$');
        } else {
            out.push(c);
        }
    }
    out
}

/// What a failed statement means for the caller: see the module docs.
fn classify(e: postgres::Error) -> DbError {
    let detail = e.to_string();
    let detail = match e.as_db_error() {
        Some(db) => format!("{}: {}", db.code().code(), db.message()),
        None => match e.source() {
            Some(s) => format!("{detail}: {s}"),
            None => detail,
        },
    };
    let kind = match e.code() {
        Some(c)
            if *c == SqlState::T_R_SERIALIZATION_FAILURE
                || *c == SqlState::T_R_DEADLOCK_DETECTED
                || *c == SqlState::UNIQUE_VIOLATION
                || *c == SqlState::LOCK_NOT_AVAILABLE =>
        {
            DbErrorKind::Transient { reconnect: false }
        }
        Some(c)
            if *c == SqlState::ADMIN_SHUTDOWN
                || *c == SqlState::CRASH_SHUTDOWN
                || *c == SqlState::CANNOT_CONNECT_NOW
                || c.code().starts_with("08") =>
        {
            DbErrorKind::Transient { reconnect: true }
        }
        // Insufficient resources (disk full, out of memory, too many connections), a
        // read-only server, missing privileges: the store, not the recording.
        Some(c)
            if c.code().starts_with("53")
                || *c == SqlState::READ_ONLY_SQL_TRANSACTION
                || *c == SqlState::INSUFFICIENT_PRIVILEGE =>
        {
            DbErrorKind::Storage
        }
        Some(_) => DbErrorKind::Data,
        // No server error: the connection (closed, reset, timed out), or a value that could
        // not be converted (a Data error that names its column).
        None if e.is_closed() || e.source().is_some_and(|s| s.is::<std::io::Error>()) => {
            DbErrorKind::Transient { reconnect: true }
        }
        None if detail.contains("connection") => DbErrorKind::Transient { reconnect: true },
        None => DbErrorKind::Data,
    };
    DbError { kind, detail }
}

impl ToSql for Value {
    fn to_sql(
        &self,
        ty: &Type,
        out: &mut BytesMut,
    ) -> std::result::Result<IsNull, Box<dyn StdError + Sync + Send>> {
        match self {
            Value::Null => Ok(IsNull::Yes),
            Value::Int(v) => match *ty {
                Type::INT8 => v.to_sql(ty, out),
                Type::INT4 => i32::try_from(*v)?.to_sql(ty, out),
                Type::INT2 => i16::try_from(*v)?.to_sql(ty, out),
                Type::FLOAT8 => (*v as f64).to_sql(ty, out),
                Type::BOOL => (*v != 0).to_sql(ty, out),
                _ => Err(format!("an integer for a parameter of type {ty}").into()),
            },
            // SQLite stores a NaN as NULL; so does this backend, so both keep the same rows.
            Value::Real(v) if v.is_nan() => Ok(IsNull::Yes),
            Value::Real(v) => match *ty {
                Type::FLOAT8 => v.to_sql(ty, out),
                _ => Err(format!("a double for a parameter of type {ty}").into()),
            },
            Value::Text(s) => match *ty {
                Type::TEXT | Type::VARCHAR | Type::BPCHAR | Type::NAME | Type::UNKNOWN => {
                    s.as_str().to_sql(ty, out)
                }
                _ => Err(format!("text for a parameter of type {ty}").into()),
            },
        }
    }

    fn accepts(_: &Type) -> bool {
        true
    }

    to_sql_checked!();
}

impl<'a> FromSql<'a> for Value {
    fn from_sql(
        ty: &Type,
        raw: &'a [u8],
    ) -> std::result::Result<Self, Box<dyn StdError + Sync + Send>> {
        Ok(match *ty {
            Type::INT8 => Value::Int(i64::from_sql(ty, raw)?),
            Type::INT4 => Value::Int(i32::from_sql(ty, raw)?.into()),
            Type::INT2 => Value::Int(i16::from_sql(ty, raw)?.into()),
            Type::BOOL => Value::Int(bool::from_sql(ty, raw)?.into()),
            Type::FLOAT8 => Value::Real(f64::from_sql(ty, raw)?),
            Type::FLOAT4 => Value::Real(f32::from_sql(ty, raw)?.into()),
            Type::TEXT | Type::VARCHAR | Type::BPCHAR | Type::NAME => {
                Value::Text(String::from_sql(ty, raw)?)
            }
            // `pg_advisory_xact_lock` returns void.
            Type::VOID => Value::Null,
            _ => return Err(format!("a column of type {ty}").into()),
        })
    }

    fn from_sql_null(_: &Type) -> std::result::Result<Self, Box<dyn StdError + Sync + Send>> {
        Ok(Value::Null)
    }

    fn accepts(_: &Type) -> bool {
        true
    }
}
