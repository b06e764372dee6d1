//! The history's schema: one list of migrations for both backends, written in SQLite's
//! dialect and translated for PostgreSQL by [`postgres_dialect`].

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

/// A migration of [`MIGRATIONS`] in PostgreSQL's dialect: 64-bit integers and doubles (what
/// SQLite stores), `id` columns generated as identities, text compared byte by byte (`C`
/// collation, SQLite's order, whatever the server's locale), and an explicit `rowid` identity
/// on every table that has SQLite's implicit one and no key of its own, so a query ordering by
/// insertion (`ORDER BY … rowid`) reads the same from both.
pub fn postgres_dialect(sqlite: &str) -> String {
    let mut out = String::new();
    for stmt in sqlite.split_inclusive(';') {
        let mut s = stmt.to_string();
        let trimmed = s.trim_start();
        if trimmed.starts_with("CREATE TABLE")
            && !s.contains("INTEGER PRIMARY KEY")
            && !s.contains("WITHOUT ROWID")
            && let Some(open) = s.find('(')
        {
            s.insert_str(
                open + 1,
                "\n        rowid BIGINT GENERATED ALWAYS AS IDENTITY,",
            );
        }
        out.push_str(&s);
    }
    // Only a table's own `id` is generated; `axle_id INTEGER PRIMARY KEY` (a key taken from
    // another table) stays a plain key.
    let out: String = out
        .split_inclusive('\n')
        .map(
            |line| match line.trim_start().strip_prefix("id INTEGER PRIMARY KEY") {
                Some(rest) => format!(
                    "{}id BIGINT GENERATED BY DEFAULT AS IDENTITY PRIMARY KEY{rest}",
                    &line[..line.len() - line.trim_start().len()]
                ),
                None => line.to_string(),
            },
        )
        .collect::<String>()
        .replace(" WITHOUT ROWID", "");
    let mut s = String::with_capacity(out.len());
    for word in out.split_inclusive(|c: char| !c.is_ascii_alphanumeric() && c != '_') {
        let end = word
            .find(|c: char| !c.is_ascii_alphanumeric() && c != '_')
            .unwrap_or(word.len());
        let (w, sep) = word.split_at(end);
        s.push_str(match w {
            "INTEGER" => "BIGINT",
            "REAL" => "DOUBLE PRECISION",
            "TEXT" => "TEXT COLLATE \"C\"",
            other => other,
        });
        s.push_str(sep);
    }
    s
}
