//! The history database: an embedded SQLite file (rusqlite, bundled SQLite, WAL journal) holding
//! axles, recordings, their features, diagnoses, learned limits and alarms.
//!
//! The schema is versioned by `PRAGMA user_version` and brought up to date by [`MIGRATIONS`] when
//! a file is opened. Each recording is stored in **one transaction** ([`Store::store_recording`]):
//! its row, its features, its order lines, its diagnosis, the limits it completes and the alarms
//! it raises are committed together or not at all, so a crash, `kill -9` or Ctrl-C leaves every
//! committed recording whole and nothing half-written, and a rerun resumes where it stopped.
//!
//! `synchronous = NORMAL` in WAL mode: a committed recording survives a crash of the process; a
//! power cut may lose the last few commits (never the file's consistency) and a rerun redoes them.

use crate::error::MonitorError;
use std::collections::{HashMap, HashSet};

use crate::identify::AxleModel;
use std::path::{Path, PathBuf};
use std::time::Duration;

use rusqlite::{Connection, OptionalExtension, Transaction, TransactionBehavior, params};

use crate::error::{Error, Result};
use crate::monitor::alarms::{self, Alarm, AlarmOptions};
use crate::monitor::scan::Candidate;
use crate::monitor::{FileOutcome, feature_rows, order_lines_of};

/// Schema migrations: entry i brings `user_version` from i to i + 1.
pub const MIGRATIONS: &[&str] = &[
    // 0 → 1: the first schema.
    "CREATE TABLE axles (
        id INTEGER PRIMARY KEY,
        serial TEXT NOT NULL UNIQUE,
        first_seen_at TEXT NOT NULL
    );
    CREATE TABLE recordings (
        id INTEGER PRIMARY KEY,
        axle_id INTEGER NOT NULL REFERENCES axles(id),
        path TEXT NOT NULL,
        content_hash TEXT NOT NULL UNIQUE,
        size_bytes INTEGER NOT NULL,
        recorded_at TEXT NOT NULL,
        recorded_at_unix_s REAL NOT NULL,
        time_source TEXT NOT NULL,
        serial_source TEXT NOT NULL,
        status TEXT NOT NULL CHECK (status IN ('ok', 'failed')),
        error TEXT,
        layout TEXT,
        duration_s REAL,
        sample_rate_hz REAL,
        speed_rpm_mean REAL,
        speed_rpm_min REAL,
        speed_rpm_max REAL,
        speed_estimated INTEGER,
        torque_nm_mean REAL,
        regime TEXT,
        drive_fraction REAL,
        coast_fraction REAL,
        float_fraction REAL,
        meshing_cycles REAL,
        meshing_cycles_total REAL,
        processed_at TEXT NOT NULL,
        tool_version TEXT NOT NULL,
        CHECK ((status = 'ok') = (error IS NULL))
    );
    CREATE INDEX recordings_axle_time ON recordings(axle_id, recorded_at_unix_s);
    CREATE TABLE channels (
        id INTEGER PRIMARY KEY,
        recording_id INTEGER NOT NULL REFERENCES recordings(id),
        name TEXT NOT NULL,
        kind TEXT NOT NULL,
        unit TEXT NOT NULL,
        UNIQUE (recording_id, name)
    );
    CREATE TABLE features (
        channel_id INTEGER NOT NULL REFERENCES channels(id),
        name TEXT NOT NULL,
        value REAL NOT NULL,
        PRIMARY KEY (channel_id, name)
    ) WITHOUT ROWID;
    CREATE TABLE order_lines (
        channel_id INTEGER NOT NULL REFERENCES channels(id),
        order_re_pinion REAL NOT NULL,
        amplitude REAL NOT NULL,
        prominence REAL NOT NULL
    );
    CREATE INDEX order_lines_channel ON order_lines(channel_id);
    CREATE TABLE diagnoses (
        recording_id INTEGER PRIMARY KEY REFERENCES recordings(id),
        class TEXT CHECK (class IS NULL OR class IN ('light', 'moderate', 'severe')),
        backlash_mm REAL,
        backlash_low_mm REAL,
        backlash_high_mm REAL,
        confidence REAL,
        resolvable INTEGER NOT NULL,
        summary TEXT NOT NULL
    );
    CREATE TABLE baselines (
        scope TEXT NOT NULL,
        scope_key INTEGER NOT NULL,
        recording_id INTEGER NOT NULL REFERENCES recordings(id),
        PRIMARY KEY (scope, scope_key, recording_id)
    );
    CREATE TABLE limits (
        scope TEXT NOT NULL,
        scope_key INTEGER NOT NULL,
        channel TEXT NOT NULL,
        indicator TEXT NOT NULL,
        median REAL NOT NULL,
        mad REAL NOT NULL,
        k REAL NOT NULL,
        limit_value REAL NOT NULL,
        n INTEGER NOT NULL,
        learned_at_recording_id INTEGER NOT NULL REFERENCES recordings(id),
        PRIMARY KEY (scope, scope_key, channel, indicator)
    );
    CREATE TABLE alarm_state (
        scope TEXT NOT NULL,
        scope_key INTEGER NOT NULL,
        axle_id INTEGER NOT NULL REFERENCES axles(id),
        channel TEXT NOT NULL,
        indicator TEXT NOT NULL,
        active INTEGER NOT NULL,
        PRIMARY KEY (scope, scope_key, axle_id, channel, indicator)
    );
    CREATE TABLE alarms (
        id INTEGER PRIMARY KEY,
        recording_id INTEGER NOT NULL REFERENCES recordings(id),
        axle_id INTEGER NOT NULL REFERENCES axles(id),
        kind TEXT NOT NULL CHECK (kind IN ('limit', 'class_worsened', 'new_order_line')),
        channel TEXT,
        indicator TEXT,
        value REAL,
        limit_value REAL,
        detail TEXT NOT NULL
    );
    CREATE INDEX alarms_axle ON alarms(axle_id);",
    // 1 → 2: each axle's own model, identified from its first calibration recording, and what
    // each diagnosis was made against.
    "CREATE TABLE axle_models (
        axle_id INTEGER PRIMARY KEY REFERENCES axles(id),
        recording_id INTEGER NOT NULL REFERENCES recordings(id),
        identified_at TEXT NOT NULL,
        source_hash TEXT NOT NULL,
        parameters_identified INTEGER NOT NULL,
        parameters_total INTEGER NOT NULL,
        model_toml TEXT NOT NULL
    );
    ALTER TABLE diagnoses ADD COLUMN against TEXT
        CHECK (against IS NULL OR against IN ('population', 'axle_model'));",
    // 2 → 3: baselines, limits and alarm state per operating point; each recording's operating
    // point; the channels and order lines of each alarm; whether a limit was learned on the
    // logarithm. Each baseline of schema 2 becomes one operating point, at the values of its
    // first recording, and keeps its recordings, limits and alarm state; every ok recording of
    // schema 2 that was not a speed sweep was judged against its axle's (else the line's)
    // baseline and is marked as at that point; every alarm keeps its row and gets its channel
    // (and order) as an item. (0.03: `features::RUNUP_SPEED_VARIATION`, the sweep threshold.)
    "CREATE TABLE operating_points (
        id INTEGER PRIMARY KEY,
        scope TEXT NOT NULL,
        scope_key INTEGER NOT NULL,
        speed_rpm REAL NOT NULL,
        regime TEXT,
        torque_nm REAL,
        drive_fraction REAL,
        coast_fraction REAL,
        float_fraction REAL,
        opened_by_recording_id INTEGER NOT NULL REFERENCES recordings(id)
    );
    CREATE INDEX operating_points_scope ON operating_points(scope, scope_key);
    INSERT INTO operating_points (scope, scope_key, speed_rpm, regime, torque_nm, drive_fraction,
        coast_fraction, float_fraction, opened_by_recording_id)
    SELECT b.scope, b.scope_key, COALESCE(r.speed_rpm_mean, 0), r.regime, r.torque_nm_mean,
        r.drive_fraction, r.coast_fraction, r.float_fraction, r.id
    FROM (SELECT scope, scope_key, MIN(recording_id) AS first FROM baselines
          GROUP BY scope, scope_key) b
    JOIN recordings r ON r.id = b.first
    ORDER BY b.scope, b.scope_key;
    CREATE TABLE baselines_v3 (
        operating_point_id INTEGER NOT NULL REFERENCES operating_points(id),
        scope TEXT NOT NULL,
        scope_key INTEGER NOT NULL,
        recording_id INTEGER NOT NULL REFERENCES recordings(id),
        PRIMARY KEY (operating_point_id, recording_id)
    );
    INSERT INTO baselines_v3 (operating_point_id, scope, scope_key, recording_id)
    SELECT o.id, b.scope, b.scope_key, b.recording_id FROM baselines b
    JOIN operating_points o ON o.scope = b.scope AND o.scope_key = b.scope_key;
    DROP TABLE baselines;
    ALTER TABLE baselines_v3 RENAME TO baselines;
    CREATE TABLE limits_v3 (
        operating_point_id INTEGER NOT NULL REFERENCES operating_points(id),
        scope TEXT NOT NULL,
        scope_key INTEGER NOT NULL,
        channel TEXT NOT NULL,
        indicator TEXT NOT NULL,
        median REAL NOT NULL,
        mad REAL NOT NULL,
        k REAL NOT NULL,
        limit_value REAL NOT NULL,
        n INTEGER NOT NULL,
        learned_at_recording_id INTEGER NOT NULL REFERENCES recordings(id),
        scale TEXT NOT NULL DEFAULT 'linear' CHECK (scale IN ('linear', 'log')),
        PRIMARY KEY (operating_point_id, channel, indicator)
    );
    INSERT INTO limits_v3 (operating_point_id, scope, scope_key, channel, indicator, median, mad,
        k, limit_value, n, learned_at_recording_id, scale)
    SELECT o.id, l.scope, l.scope_key, l.channel, l.indicator, l.median, l.mad, l.k,
        l.limit_value, l.n, l.learned_at_recording_id, 'linear'
    FROM limits l JOIN operating_points o ON o.scope = l.scope AND o.scope_key = l.scope_key;
    DROP TABLE limits;
    ALTER TABLE limits_v3 RENAME TO limits;
    CREATE TABLE alarm_state_v3 (
        operating_point_id INTEGER NOT NULL REFERENCES operating_points(id),
        axle_id INTEGER NOT NULL REFERENCES axles(id),
        channel TEXT NOT NULL,
        indicator TEXT NOT NULL,
        active INTEGER NOT NULL,
        PRIMARY KEY (operating_point_id, axle_id, channel, indicator)
    );
    INSERT INTO alarm_state_v3 (operating_point_id, axle_id, channel, indicator, active)
    SELECT o.id, s.axle_id, s.channel, s.indicator, s.active
    FROM alarm_state s JOIN operating_points o ON o.scope = s.scope AND o.scope_key = s.scope_key;
    DROP TABLE alarm_state;
    ALTER TABLE alarm_state_v3 RENAME TO alarm_state;
    ALTER TABLE recordings ADD COLUMN operating_point_id INTEGER REFERENCES operating_points(id);
    UPDATE recordings SET operating_point_id = COALESCE(
        (SELECT b.operating_point_id FROM baselines b WHERE b.recording_id = recordings.id
         ORDER BY b.operating_point_id LIMIT 1),
        CASE WHEN status = 'ok' AND speed_rpm_mean > 0
            AND (speed_rpm_max - speed_rpm_min) / speed_rpm_mean <= 0.03 THEN COALESCE(
            (SELECT o.id FROM operating_points o
             WHERE o.scope = 'axle' AND o.scope_key = recordings.axle_id),
            (SELECT o.id FROM operating_points o WHERE o.scope = 'line' AND o.scope_key = 0))
        END);
    ALTER TABLE alarms ADD COLUMN operating_point_id INTEGER REFERENCES operating_points(id);
    CREATE TABLE alarm_items (
        alarm_id INTEGER NOT NULL REFERENCES alarms(id),
        channel TEXT NOT NULL,
        indicator TEXT NOT NULL,
        order_re_pinion REAL,
        family TEXT NOT NULL,
        value REAL NOT NULL,
        limit_value REAL
    );
    CREATE INDEX alarm_items_alarm ON alarm_items(alarm_id);
    INSERT INTO alarm_items (alarm_id, channel, indicator, order_re_pinion, family, value,
        limit_value)
    SELECT id, channel, indicator,
        CASE kind WHEN 'new_order_line' THEN CAST(substr(indicator, 7) AS REAL) END,
        CASE WHEN kind = 'new_order_line' THEN 'stored before operating points'
            WHEN indicator = 'rms' THEN 'vibration level'
            WHEN indicator = 'spl_db' THEN 'noise level'
            WHEN indicator IN ('kurtosis', 'crest_factor') THEN 'impulsiveness'
            WHEN indicator IN ('mesh_1x', 'mesh_2x') THEN 'mesh amplitude'
            WHEN indicator = 'envelope_pinion_1x' THEN 'envelope at pinion 1×'
            WHEN indicator = 'fm4' THEN 'FM4'
            ELSE indicator END,
        value, limit_value
    FROM alarms
    WHERE kind IN ('limit', 'new_order_line') AND channel IS NOT NULL AND indicator IS NOT NULL
        AND value IS NOT NULL
    ORDER BY id;",
];

/// The schema version this build writes.
pub fn schema_version() -> i64 {
    MIGRATIONS.len() as i64
}

/// An open history database.
#[derive(Debug)]
pub struct Store {
    conn: Connection,
    path: PathBuf,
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
    /// Its content hash was already stored (by another run or process): nothing written.
    AlreadyStored,
}

impl Store {
    /// Opens (or creates) the history at `path` and migrates it to the current schema.
    ///
    /// # Errors
    /// [`MonitorError::Database`] when SQLite fails, [`MonitorError::SchemaVersion`] for a newer schema.
    pub fn open(path: &Path) -> Result<Store> {
        if let Some(dir) = path.parent()
            && !dir.as_os_str().is_empty()
        {
            std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        }
        let conn = Connection::open(path).map_err(|e| db_err(path, "opening", e))?;
        let mut s = Store {
            conn,
            path: path.to_path_buf(),
        };
        s.configure()?;
        s.migrate()?;
        Ok(s)
    }

    /// Opens an existing history for reading (trend); it must exist.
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

    /// The database file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The connection, for queries (trend) and tests.
    pub fn conn(&self) -> &Connection {
        &self.conn
    }

    /// The schema version of the open file.
    ///
    /// # Errors
    /// [`MonitorError::Database`].
    pub fn user_version(&self) -> Result<i64> {
        self.conn
            .query_row("PRAGMA user_version", [], |r| r.get(0))
            .map_err(|e| db_err(&self.path, "reading the schema version", e))
    }

    /// Every content hash stored (ok and failed).
    ///
    /// # Errors
    /// [`MonitorError::Database`].
    pub fn stored_hashes(&self) -> Result<HashSet<String>> {
        let mut st = self
            .conn
            .prepare("SELECT content_hash FROM recordings")
            .map_err(|e| db_err(&self.path, "reading stored hashes", e))?;
        let rows = st
            .query_map([], |r| r.get::<_, String>(0))
            .map_err(|e| db_err(&self.path, "reading stored hashes", e))?;
        rows.collect::<std::result::Result<_, _>>()
            .map_err(|e| db_err(&self.path, "reading stored hashes", e))
    }

    /// The axle models stored, by serial. A stored model this build cannot read (another
    /// format) is not used: the axle's next calibration recording is identified and replaces it.
    ///
    /// # Errors
    /// [`MonitorError::Database`].
    pub fn axle_models(&self) -> Result<HashMap<String, AxleModel>> {
        let what = "reading axle models";
        let mut st = self
            .conn
            .prepare(
                "SELECT a.serial, m.model_toml FROM axle_models m JOIN axles a ON a.id = m.axle_id",
            )
            .map_err(|e| db_err(&self.path, what, e))?;
        let rows = st
            .query_map([], |r| Ok((r.get::<_, String>(0)?, r.get::<_, String>(1)?)))
            .map_err(|e| db_err(&self.path, what, e))?;
        let mut out = HashMap::new();
        for row in rows {
            let (serial, text) = row.map_err(|e| db_err(&self.path, what, e))?;
            let origin = PathBuf::from(format!("{} (axle model of {serial})", self.path.display()));
            if let Ok(m) = AxleModel::parse(&text, &origin) {
                out.insert(serial, m);
            }
        }
        Ok(out)
    }

    /// `PRAGMA integrity_check`: `ok`, or SQLite's list of problems.
    ///
    /// # Errors
    /// [`MonitorError::Database`].
    pub fn integrity_check(&self) -> Result<String> {
        let mut st = self
            .conn
            .prepare("PRAGMA integrity_check")
            .map_err(|e| db_err(&self.path, "checking integrity", e))?;
        let rows = st
            .query_map([], |r| r.get::<_, String>(0))
            .map_err(|e| db_err(&self.path, "checking integrity", e))?;
        let lines: Vec<String> = rows
            .collect::<std::result::Result<_, _>>()
            .map_err(|e| db_err(&self.path, "checking integrity", e))?;
        Ok(lines.join("\n"))
    }

    /// Stores one recording — its row, features, order lines, diagnosis, then the limits it
    /// completes and the alarms it raises — in one transaction. `outcome` is the processing
    /// result, or the failure's text.
    ///
    /// # Errors
    /// [`MonitorError::Database`] (the transaction is rolled back: nothing of this recording is kept).
    pub fn store_recording(
        &mut self,
        cand: &Candidate,
        content_hash: &str,
        outcome: std::result::Result<&FileOutcome, &str>,
        opts: &AlarmOptions,
    ) -> Result<Stored> {
        let path = self.path.clone();
        let what = format!("storing {}", cand.path.display());
        let e = |e: rusqlite::Error| db_err(&path, &what, e);
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)
            .map_err(e)?;
        let exists: Option<i64> = tx
            .query_row(
                "SELECT id FROM recordings WHERE content_hash = ?1",
                [content_hash],
                |r| r.get(0),
            )
            .optional()
            .map_err(e)?;
        if exists.is_some() {
            return Ok(Stored::AlreadyStored);
        }
        let axle_id = axle_id(&tx, &cand.serial, &cand.recorded_at).map_err(e)?;
        let now = crate::monitor::scan::format_rfc3339(crate::monitor::scan::system_time_unix_s(
            std::time::SystemTime::now(),
        ));
        let result = match outcome {
            Ok(out) => {
                let id = insert_ok(
                    &tx,
                    cand,
                    content_hash,
                    axle_id,
                    out,
                    &now,
                    &opts.order_lines,
                )
                .map_err(e)?;
                let total: Option<f64> = tx
                    .query_row(
                        "SELECT meshing_cycles_total FROM recordings WHERE id = ?1",
                        [id],
                        |r| r.get(0),
                    )
                    .map_err(e)?;
                let alarms = alarms::evaluate(&tx, id, axle_id, out, opts).map_err(e)?;
                Stored::Recording {
                    id,
                    alarms,
                    meshing_cycles_total: total,
                }
            }
            Err(msg) => {
                tx.execute(
                    "INSERT INTO recordings (axle_id, path, content_hash, size_bytes, recorded_at,
                        recorded_at_unix_s, time_source, serial_source, status, error, processed_at,
                        tool_version)
                     VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, 'failed', ?9, ?10, ?11)",
                    params![
                        axle_id,
                        cand.path.display().to_string(),
                        content_hash,
                        cand.size_bytes as i64,
                        cand.recorded_at,
                        cand.recorded_at_unix_s,
                        cand.time_source.as_str(),
                        cand.serial_source.as_str(),
                        msg,
                        now,
                        env!("CARGO_PKG_VERSION"),
                    ],
                )
                .map_err(e)?;
                Stored::Recording {
                    id: tx.last_insert_rowid(),
                    alarms: Vec::new(),
                    meshing_cycles_total: None,
                }
            }
        };
        tx.commit().map_err(e)?;
        Ok(result)
    }
}

/// How the layout is stored: `sidecar`, `channel_map`, `assumed_paper_bench`,
/// `assumed_header_names`, `assumed_file_names`, `assumed_accelerometers`.
fn layout_text(l: &crate::ingest::LayoutSource) -> &'static str {
    use crate::ingest::LayoutSource as L;
    match l {
        L::Sidecar(_) => "sidecar",
        L::Explicit(_) => "channel_map",
        L::AssumedPaperBench => "assumed_paper_bench",
        L::HeaderNames => "assumed_header_names",
        L::FileNames => "assumed_file_names",
        L::AssumedAccelerometers => "assumed_accelerometers",
    }
}

fn db_err(path: &Path, what: &str, e: rusqlite::Error) -> Error {
    let (path, what, detail) = (path.to_path_buf(), what.to_string(), e.to_string());
    if is_storage_failure(&e) {
        Error::Monitor(MonitorError::Storage { path, what, detail })
    } else {
        Error::Monitor(MonitorError::Database { path, what, detail })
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

/// The axle's row id, inserting the axle on first sight.
fn axle_id(tx: &Transaction, serial: &str, seen_at: &str) -> rusqlite::Result<i64> {
    tx.execute(
        "INSERT OR IGNORE INTO axles (serial, first_seen_at) VALUES (?1, ?2)",
        params![serial, seen_at],
    )?;
    tx.query_row("SELECT id FROM axles WHERE serial = ?1", [serial], |r| {
        r.get(0)
    })
}

fn insert_ok(
    tx: &Transaction,
    cand: &Candidate,
    hash: &str,
    axle_id: i64,
    out: &FileOutcome,
    now: &str,
    line_opts: &alarms::OrderLineOptions,
) -> rusqlite::Result<i64> {
    let f = &out.analysis.features;
    let op = &f.operating_point;
    let torque = op.torque.as_ref();
    let cycles = op.meshing_cycles;
    // Meshing cycles of this axle's ok recordings up to this one (ties in time count as earlier).
    let before: f64 = tx.query_row(
        "SELECT COALESCE(SUM(meshing_cycles), 0) FROM recordings
         WHERE axle_id = ?1 AND status = 'ok' AND recorded_at_unix_s <= ?2",
        params![axle_id, cand.recorded_at_unix_s],
        |r| r.get(0),
    )?;
    // A recording that arrives out of time order moves the later ones' totals on.
    tx.execute(
        "UPDATE recordings SET meshing_cycles_total = meshing_cycles_total + ?1
         WHERE axle_id = ?2 AND status = 'ok' AND recorded_at_unix_s > ?3",
        params![cycles, axle_id, cand.recorded_at_unix_s],
    )?;
    let regime = torque.map(alarms::regime_label);
    tx.execute(
        "INSERT INTO recordings (axle_id, path, content_hash, size_bytes, recorded_at,
            recorded_at_unix_s, time_source, serial_source, status, error, layout, duration_s,
            sample_rate_hz, speed_rpm_mean, speed_rpm_min, speed_rpm_max, speed_estimated,
            torque_nm_mean, regime, drive_fraction, coast_fraction, float_fraction,
            meshing_cycles, meshing_cycles_total, processed_at, tool_version)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, 'ok', NULL, ?9, ?10, ?11, ?12, ?13, ?14, ?15,
            ?16, ?17, ?18, ?19, ?20, ?21, ?22, ?23, ?24)",
        params![
            axle_id,
            cand.path.display().to_string(),
            hash,
            cand.size_bytes as i64,
            cand.recorded_at,
            cand.recorded_at_unix_s,
            cand.time_source.as_str(),
            cand.serial_source.as_str(),
            layout_text(&out.layout),
            f.duration_s,
            f.sample_rate_hz,
            op.speed_rpm_mean,
            op.speed_rpm_min,
            op.speed_rpm_max,
            op.speed_estimated,
            torque.map(|t| t.torque_nm_mean),
            regime,
            torque.map(|t| t.regime_fractions.drive),
            torque.map(|t| t.regime_fractions.coast),
            torque.map(|t| t.regime_fractions.float),
            cycles,
            before + cycles,
            now,
            env!("CARGO_PKG_VERSION"),
        ],
    )?;
    let id = tx.last_insert_rowid();
    let mut ch = tx.prepare_cached(
        "INSERT INTO channels (recording_id, name, kind, unit) VALUES (?1, ?2, ?3, ?4)",
    )?;
    let mut feat =
        tx.prepare_cached("INSERT INTO features (channel_id, name, value) VALUES (?1, ?2, ?3)")?;
    let mut line = tx.prepare_cached(
        "INSERT INTO order_lines (channel_id, order_re_pinion, amplitude, prominence)
         VALUES (?1, ?2, ?3, ?4)",
    )?;
    let lines = order_lines_of(&out.analysis, &line_opts.for_storage());
    for c in &f.channels {
        ch.execute(params![id, c.channel, c.kind.as_str(), c.unit])?;
        let cid = tx.last_insert_rowid();
        for (name, value) in feature_rows(c) {
            feat.execute(params![cid, name, value])?;
        }
        for l in lines.iter().filter(|l| l.0 == c.channel).flat_map(|l| &l.1) {
            line.execute(params![cid, l.order, l.amplitude, l.prominence])?;
        }
    }
    if let Some(d) = &out.diagnosis {
        tx.execute(
            "INSERT INTO diagnoses (recording_id, class, backlash_mm, backlash_low_mm,
                backlash_high_mm, confidence, resolvable, summary, against)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9)",
            params![
                id,
                d.class,
                d.backlash_mm,
                d.backlash_low_mm,
                d.backlash_high_mm,
                d.confidence,
                d.resolvable,
                d.summary,
                d.against.map(|a| a.as_str()),
            ],
        )?;
    }
    if let Some(m) = &out.identified_axle {
        // Only an axle with no usable model is identified (see `monitor::axles`): this is its
        // first calibration, or it replaces a model this build cannot read.
        let text = m
            .to_toml(&cand.path)
            .map_err(|e| rusqlite::Error::ToSqlConversionFailure(Box::new(e)))?;
        tx.execute(
            "INSERT OR REPLACE INTO axle_models (axle_id, recording_id, identified_at, source_hash,
                parameters_identified, parameters_total, model_toml)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)",
            params![
                axle_id,
                id,
                m.identified_at,
                m.source_hash,
                m.parameters.iter().filter(|p| p.identified).count() as i64,
                m.parameters.len() as i64,
                text,
            ],
        )?;
    }
    Ok(id)
}
