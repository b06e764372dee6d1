//! The SQL both history backends speak: [`Value`]s, [`Row`]s and the [`Sql`] trait a
//! transaction of either backend implements, so the writing of a recording and the alarm rules
//! are written once.
//!
//! Statements are written in the dialect SQLite and PostgreSQL share: numbered placeholders
//! `?1, ?2, …` (PostgreSQL's backend turns them into `$1, $2, …`), `INSERT … ON CONFLICT`,
//! `RETURNING id`. Integers are 64-bit, reals are IEEE doubles in both, so a value written
//! through one backend reads back bit for bit through the other.

/// One SQL value.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// NULL.
    Null,
    /// A 64-bit integer (also booleans, as 0 and 1, as SQLite stores them).
    Int(i64),
    /// A double.
    Real(f64),
    /// Text.
    Text(String),
}

impl From<i64> for Value {
    fn from(v: i64) -> Self {
        Value::Int(v)
    }
}

impl From<bool> for Value {
    fn from(v: bool) -> Self {
        Value::Int(i64::from(v))
    }
}

impl From<f64> for Value {
    fn from(v: f64) -> Self {
        Value::Real(v)
    }
}

impl From<&str> for Value {
    fn from(v: &str) -> Self {
        Value::Text(v.to_string())
    }
}

impl From<String> for Value {
    fn from(v: String) -> Self {
        Value::Text(v)
    }
}

impl From<&String> for Value {
    fn from(v: &String) -> Self {
        Value::Text(v.clone())
    }
}

impl<T: Into<Value>> From<Option<T>> for Value {
    fn from(v: Option<T>) -> Self {
        v.map_or(Value::Null, Into::into)
    }
}

/// The parameters of a statement: `vals![a, b, c]`.
macro_rules! vals {
    ($($v:expr),* $(,)?) => { &[$($crate::monitor::store::sql::Value::from($v)),*] };
}
pub(crate) use vals;

/// A value read back as a Rust type.
pub trait FromValue: Sized {
    /// The value, or what it was instead.
    fn from_value(v: &Value) -> std::result::Result<Self, String>;
}

impl FromValue for i64 {
    fn from_value(v: &Value) -> std::result::Result<Self, String> {
        match v {
            Value::Int(i) => Ok(*i),
            other => Err(format!("expected an integer, got {other:?}")),
        }
    }
}

impl FromValue for bool {
    fn from_value(v: &Value) -> std::result::Result<Self, String> {
        i64::from_value(v).map(|i| i != 0)
    }
}

impl FromValue for f64 {
    fn from_value(v: &Value) -> std::result::Result<Self, String> {
        match v {
            Value::Real(x) => Ok(*x),
            // SQLite hands back an integral expression (`COALESCE(SUM(x), 0)` over no rows) as
            // an integer; rusqlite reads it as a double too.
            Value::Int(i) => Ok(*i as f64),
            other => Err(format!("expected a number, got {other:?}")),
        }
    }
}

impl FromValue for String {
    fn from_value(v: &Value) -> std::result::Result<Self, String> {
        match v {
            Value::Text(s) => Ok(s.clone()),
            other => Err(format!("expected text, got {other:?}")),
        }
    }
}

impl<T: FromValue> FromValue for Option<T> {
    fn from_value(v: &Value) -> std::result::Result<Self, String> {
        match v {
            Value::Null => Ok(None),
            v => T::from_value(v).map(Some),
        }
    }
}

/// One result row.
#[derive(Debug, Clone, PartialEq)]
pub struct Row(pub Vec<Value>);

impl Row {
    /// Column `i` as `T`.
    ///
    /// # Errors
    /// [`DbError`] of kind [`DbErrorKind::Data`] when the column is missing or of another type.
    pub fn get<T: FromValue>(&self, i: usize) -> DbResult<T> {
        let v = self.0.get(i).ok_or_else(|| {
            DbError::data(format!(
                "column {i} of a row of {} columns requested",
                self.0.len()
            ))
        })?;
        T::from_value(v).map_err(|e| DbError::data(format!("column {i}: {e}")))
    }
}

/// Why a statement failed, as far as the caller must act on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DbErrorKind {
    /// The statement or its values were refused (a constraint, a type): a property of what
    /// was written.
    Data,
    /// The store failed (disk, I/O, permissions, a lock held too long): nothing about the values.
    Storage,
    /// Worth running the whole transaction again: a serialization failure, a deadlock, a
    /// concurrent writer's row, a dropped connection (then `reconnect`).
    Transient {
        /// The connection is gone: open a new one before the next attempt.
        reconnect: bool,
    },
}

/// A failed statement: its kind and the server's (or library's) message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DbError {
    /// What to do about it.
    pub kind: DbErrorKind,
    /// The message.
    pub detail: String,
}

impl DbError {
    /// A [`DbErrorKind::Data`] error.
    pub fn data(detail: impl Into<String>) -> DbError {
        DbError {
            kind: DbErrorKind::Data,
            detail: detail.into(),
        }
    }
}

impl std::fmt::Display for DbError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.detail)
    }
}

/// Result of a statement.
pub type DbResult<T> = std::result::Result<T, DbError>;

/// Most rows one multi-row `INSERT` carries: well under both engines' limit on bound
/// parameters (SQLite 32766, PostgreSQL 65535) for the widest table written in bulk.
const ROWS_PER_INSERT: usize = 500;

/// A transaction of either backend.
pub trait Sql {
    /// Runs a statement; the number of rows it changed.
    ///
    /// # Errors
    /// [`DbError`].
    fn execute(&mut self, sql: &str, params: &[Value]) -> DbResult<u64>;

    /// Runs a query; its rows.
    ///
    /// # Errors
    /// [`DbError`].
    fn query(&mut self, sql: &str, params: &[Value]) -> DbResult<Vec<Row>>;

    /// Holds the lock named `key` until the transaction ends: writers of one axle (or of one
    /// line's limits) queue on it. SQLite's write transaction already excludes every other
    /// writer, so there it does nothing.
    ///
    /// # Errors
    /// [`DbError`].
    fn lock(&mut self, key: &str) -> DbResult<()>;

    /// The first row of a query, if any.
    ///
    /// # Errors
    /// [`DbError`].
    fn query_opt(&mut self, sql: &str, params: &[Value]) -> DbResult<Option<Row>> {
        Ok(self.query(sql, params)?.into_iter().next())
    }

    /// The one row of a query.
    ///
    /// # Errors
    /// [`DbError`], of kind [`DbErrorKind::Data`] when it returned no row.
    fn query_one(&mut self, sql: &str, params: &[Value]) -> DbResult<Row> {
        self.query_opt(sql, params)?
            .ok_or_else(|| DbError::data(format!("no row from `{}`", first_line(sql))))
    }

    /// Runs an `INSERT … RETURNING id`; the new row's id.
    ///
    /// # Errors
    /// [`DbError`].
    fn insert_id(&mut self, sql: &str, params: &[Value]) -> DbResult<i64> {
        self.query_one(sql, params)?.get(0)
    }

    /// Inserts `values` (rows of `columns.len()` values, flattened) into `table`, many rows a
    /// statement: one round trip per few hundred rows to a server, not one per row.
    ///
    /// # Errors
    /// [`DbError`]; of kind [`DbErrorKind::Data`] when `values` is not whole rows.
    fn insert_rows(&mut self, table: &str, columns: &[&str], values: &[Value]) -> DbResult<()> {
        let w = columns.len();
        if w == 0 || values.len() % w != 0 {
            return Err(DbError::data(format!(
                "{} values for rows of {w} columns of {table}",
                values.len()
            )));
        }
        for chunk in values.chunks(w * ROWS_PER_INSERT) {
            let mut sql = format!("INSERT INTO {table} ({}) VALUES ", columns.join(", "));
            for r in 0..chunk.len() / w {
                sql.push_str(if r == 0 { "(" } else { ", (" });
                for c in 0..w {
                    if c > 0 {
                        sql.push_str(", ");
                    }
                    sql.push_str(&format!("?{}", r * w + c + 1));
                }
                sql.push(')');
            }
            self.execute(&sql, chunk)?;
        }
        Ok(())
    }
}

/// The first line of a statement, for messages.
fn first_line(sql: &str) -> &str {
    sql.lines().next().unwrap_or(sql).trim()
}
