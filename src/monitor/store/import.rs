//! Copying a history into another — a bench's SQLite file into the plant's PostgreSQL — in
//! one transaction, without duplicates: a recording whose content hash the target holds is
//! not copied again, so an import run twice (or after the bench's monitor already wrote some
//! of its recordings to the plant) copies each recording once.
//!
//! Rows get the target's ids. An axle is matched by serial and an operating point by the
//! content hash of the recording that opened it, so the baselines, limits and alarm state of
//! a point come along once, however often the import runs; a target's own limits, alarm
//! state and axle model of the same point or axle are kept. An axle that already had
//! recordings in the target gets its meshing-cycle totals summed again over all of its
//! recordings, in time order.

use std::collections::{BTreeSet, HashMap};

use crate::error::Result;
use crate::monitor::alarms::ALARM_ITEM_COLUMNS;
use crate::monitor::store::Store;
use crate::monitor::store::sql::{DbError, DbResult, Row, Sql, Value, vals};

/// What an import did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ImportSummary {
    /// Recordings copied.
    pub copied: usize,
    /// Recordings the target already held (by content hash).
    pub already_stored: usize,
    /// Axles new to the target.
    pub new_axles: usize,
}

/// The recording columns copied as they are (all but `id`, `axle_id`, `operating_point_id`).
const RECORDING_COLUMNS: &[&str] = &[
    "path",
    "content_hash",
    "size_bytes",
    "recorded_at",
    "recorded_at_unix_s",
    "time_source",
    "serial_source",
    "status",
    "error",
    "layout",
    "duration_s",
    "sample_rate_hz",
    "speed_rpm_mean",
    "speed_rpm_min",
    "speed_rpm_max",
    "speed_estimated",
    "torque_nm_mean",
    "regime",
    "drive_fraction",
    "coast_fraction",
    "float_fraction",
    "meshing_cycles",
    "meshing_cycles_total",
    "processed_at",
    "tool_version",
];

/// Everything of the source, read in one read transaction.
struct Source {
    axles: Vec<Row>,
    recordings: Vec<Row>,
    channels: Vec<Row>,
    features: Vec<Row>,
    order_lines: Vec<Row>,
    diagnoses: Vec<Row>,
    axle_models: Vec<Row>,
    operating_points: Vec<Row>,
    baselines: Vec<Row>,
    limits: Vec<Row>,
    alarm_state: Vec<Row>,
    alarms: Vec<Row>,
    alarm_items: Vec<Row>,
}

fn read_source(tx: &mut dyn Sql) -> DbResult<Source> {
    let rec_cols = RECORDING_COLUMNS.join(", ");
    Ok(Source {
        axles: tx.query(
            "SELECT id, serial, first_seen_at FROM axles ORDER BY id",
            &[],
        )?,
        recordings: tx.query(
            &format!(
                "SELECT id, axle_id, operating_point_id, {rec_cols} FROM recordings ORDER BY id"
            ),
            &[],
        )?,
        channels: tx.query(
            "SELECT id, recording_id, name, kind, unit FROM channels ORDER BY id",
            &[],
        )?,
        features: tx.query(
            "SELECT channel_id, name, value FROM features ORDER BY channel_id, name",
            &[],
        )?,
        order_lines: tx.query(
            "SELECT channel_id, order_re_pinion, amplitude, prominence FROM order_lines
             ORDER BY channel_id, rowid",
            &[],
        )?,
        diagnoses: tx.query(
            "SELECT recording_id, class, backlash_mm, backlash_low_mm, backlash_high_mm,
                confidence, resolvable, summary, against FROM diagnoses ORDER BY recording_id",
            &[],
        )?,
        axle_models: tx.query(
            "SELECT axle_id, recording_id, identified_at, source_hash, parameters_identified,
                parameters_total, model_toml FROM axle_models ORDER BY axle_id",
            &[],
        )?,
        operating_points: tx.query(
            "SELECT id, scope, scope_key, speed_rpm, regime, torque_nm, drive_fraction,
                coast_fraction, float_fraction, opened_by_recording_id
             FROM operating_points ORDER BY id",
            &[],
        )?,
        baselines: tx.query(
            "SELECT operating_point_id, scope, scope_key, recording_id FROM baselines
             ORDER BY rowid",
            &[],
        )?,
        limits: tx.query(
            "SELECT operating_point_id, scope, scope_key, channel, indicator, median, mad, k,
                limit_value, n, learned_at_recording_id, scale FROM limits ORDER BY rowid",
            &[],
        )?,
        alarm_state: tx.query(
            "SELECT operating_point_id, axle_id, channel, indicator, active FROM alarm_state
             ORDER BY rowid",
            &[],
        )?,
        alarms: tx.query(
            "SELECT id, recording_id, axle_id, kind, channel, indicator, value, limit_value,
                detail, operating_point_id FROM alarms ORDER BY id",
            &[],
        )?,
        alarm_items: tx.query(
            &format!(
                "SELECT {} FROM alarm_items ORDER BY alarm_id, rowid",
                ALARM_ITEM_COLUMNS.join(", ")
            ),
            &[],
        )?,
    })
}

/// An id of the source mapped to the target's.
fn mapped(map: &HashMap<i64, i64>, id: i64, what: &str) -> DbResult<i64> {
    map.get(&id)
        .copied()
        .ok_or_else(|| DbError::data(format!("{what} {id} of the source is not in the target")))
}

/// `Some(id)` mapped, `None` kept.
fn mapped_opt(map: &HashMap<i64, i64>, id: Option<i64>, what: &str) -> DbResult<Value> {
    Ok(match id {
        Some(i) => Value::Int(mapped(map, i, what)?),
        None => Value::Null,
    })
}

/// Copies every recording of `from` that `into` does not hold, with its channels, features,
/// order lines, diagnosis and alarms, and the axles, axle models, operating points,
/// baselines, limits and alarm state they belong to, in one transaction of `into`.
///
/// # Errors
/// [`crate::error::MonitorError::Database`], [`crate::error::MonitorError::Storage`] of
/// either history (nothing is copied then).
pub fn import(from: &Store, into: &Store) -> Result<ImportSummary> {
    let src = from.transaction(false, "reading the history to import", &mut read_source)?;
    let what = format!("importing {}", from.path().display());
    into.transaction(true, &what, &mut |tx| copy(tx, &src))
}

fn copy(tx: &mut dyn Sql, src: &Source) -> DbResult<ImportSummary> {
    let mut summary = ImportSummary::default();
    // The locks a monitor takes for these axles (line first), so no monitor writes them
    // meanwhile.
    tx.lock("limits of the line")?;
    let serials: BTreeSet<String> = src
        .axles
        .iter()
        .map(|r| r.get(1))
        .collect::<DbResult<_>>()?;
    for s in &serials {
        tx.lock(&format!("axle {s}"))?;
    }
    let mut axles: HashMap<i64, i64> = HashMap::new();
    let mut axles_with_history: BTreeSet<i64> = BTreeSet::new();
    for r in &src.axles {
        let (id, serial, seen): (i64, String, String) = (r.get(0)?, r.get(1)?, r.get(2)?);
        let n = tx.execute(
            "INSERT INTO axles (serial, first_seen_at) VALUES (?1, ?2)
             ON CONFLICT (serial) DO NOTHING",
            vals![serial.as_str(), seen],
        )?;
        let dst: i64 = tx
            .query_one("SELECT id FROM axles WHERE serial = ?1", vals![serial])?
            .get(0)?;
        if n == 0 {
            let had: i64 = tx
                .query_one(
                    "SELECT COUNT(*) FROM recordings WHERE axle_id = ?1",
                    vals![dst],
                )?
                .get(0)?;
            if had > 0 {
                axles_with_history.insert(dst);
            }
        } else {
            summary.new_axles += 1;
        }
        axles.insert(id, dst);
    }
    // Recordings, in the source's order (so an empty target numbers them alike).
    let mut recs: HashMap<i64, i64> = HashMap::new();
    let mut new_recs: Vec<(i64, Option<i64>)> = Vec::new();
    let placeholders: Vec<String> = (1..=RECORDING_COLUMNS.len() + 1)
        .map(|i| format!("?{i}"))
        .collect();
    let insert_rec = format!(
        "INSERT INTO recordings (axle_id, {}) VALUES ({}) RETURNING id",
        RECORDING_COLUMNS.join(", "),
        placeholders.join(", ")
    );
    for r in &src.recordings {
        let (id, axle, op): (i64, i64, Option<i64>) = (r.get(0)?, r.get(1)?, r.get(2)?);
        let hash: String = r.get(4)?;
        if let Some(have) = tx.query_opt(
            "SELECT id FROM recordings WHERE content_hash = ?1",
            vals![hash],
        )? {
            recs.insert(id, have.get(0)?);
            summary.already_stored += 1;
            continue;
        }
        let mut values = vec![Value::Int(mapped(&axles, axle, "axle")?)];
        values.extend(r.0[3..].iter().cloned());
        let dst = tx.insert_id(&insert_rec, &values)?;
        recs.insert(id, dst);
        new_recs.push((id, op));
        summary.copied += 1;
    }
    // Operating points: one per opening recording, whichever history it was opened in.
    let mut ops: HashMap<i64, i64> = HashMap::new();
    for r in &src.operating_points {
        let (id, scope, key, opener): (i64, String, i64, i64) =
            (r.get(0)?, r.get(1)?, r.get(2)?, r.get(9)?);
        let opener = mapped(&recs, opener, "recording")?;
        let have = tx.query_opt(
            "SELECT id FROM operating_points WHERE opened_by_recording_id = ?1 AND scope = ?2",
            vals![opener, scope.as_str()],
        )?;
        let dst = match have {
            Some(h) => h.get(0)?,
            None => {
                let key = if scope == "axle" {
                    mapped(&axles, key, "axle")?
                } else {
                    key
                };
                let mut values = vec![Value::from(scope), Value::Int(key)];
                values.extend(r.0[3..9].iter().cloned());
                values.push(Value::Int(opener));
                tx.insert_id(
                    "INSERT INTO operating_points (scope, scope_key, speed_rpm, regime,
                        torque_nm, drive_fraction, coast_fraction, float_fraction,
                        opened_by_recording_id)
                     VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9) RETURNING id",
                    &values,
                )?
            }
        };
        ops.insert(id, dst);
    }
    for (id, op) in &new_recs {
        if let Some(op) = op {
            tx.execute(
                "UPDATE recordings SET operating_point_id = ?1 WHERE id = ?2",
                vals![
                    mapped(&ops, *op, "operating point")?,
                    mapped(&recs, *id, "recording")?
                ],
            )?;
        }
    }
    let is_new: BTreeSet<i64> = new_recs.iter().map(|(id, _)| *id).collect();
    // Channels, features and order lines of the copied recordings.
    let mut chans: HashMap<i64, i64> = HashMap::new();
    for r in &src.channels {
        let (id, rec): (i64, i64) = (r.get(0)?, r.get(1)?);
        if !is_new.contains(&rec) {
            continue;
        }
        let dst = tx.insert_id(
            "INSERT INTO channels (recording_id, name, kind, unit) VALUES (?1, ?2, ?3, ?4)
             RETURNING id",
            &[
                Value::Int(mapped(&recs, rec, "recording")?),
                r.0[2].clone(),
                r.0[3].clone(),
                r.0[4].clone(),
            ],
        )?;
        chans.insert(id, dst);
    }
    let rows_of = |rows: &[Row], width: usize| -> DbResult<Vec<Value>> {
        let mut out = Vec::new();
        for r in rows {
            let ch: i64 = r.get(0)?;
            if let Some(&dst) = chans.get(&ch) {
                out.push(Value::Int(dst));
                out.extend(r.0[1..width].iter().cloned());
            }
        }
        Ok(out)
    };
    let features = rows_of(&src.features, 3)?;
    tx.insert_rows("features", &["channel_id", "name", "value"], &features)?;
    let lines = rows_of(&src.order_lines, 4)?;
    tx.insert_rows(
        "order_lines",
        &["channel_id", "order_re_pinion", "amplitude", "prominence"],
        &lines,
    )?;
    for r in &src.diagnoses {
        let rec: i64 = r.get(0)?;
        if !is_new.contains(&rec) {
            continue;
        }
        let mut values = vec![Value::Int(mapped(&recs, rec, "recording")?)];
        values.extend(r.0[1..].iter().cloned());
        tx.execute(
            "INSERT INTO diagnoses (recording_id, class, backlash_mm, backlash_low_mm,
                backlash_high_mm, confidence, resolvable, summary, against)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9)",
            &values,
        )?;
    }
    for r in &src.axle_models {
        let (axle, rec): (i64, i64) = (r.get(0)?, r.get(1)?);
        let mut values = vec![
            Value::Int(mapped(&axles, axle, "axle")?),
            Value::Int(mapped(&recs, rec, "recording")?),
        ];
        values.extend(r.0[2..].iter().cloned());
        tx.execute(
            "INSERT INTO axle_models (axle_id, recording_id, identified_at, source_hash,
                parameters_identified, parameters_total, model_toml)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7) ON CONFLICT (axle_id) DO NOTHING",
            &values,
        )?;
    }
    let scope_key = |scope: &str, key: i64| -> DbResult<i64> {
        if scope == "axle" {
            mapped(&axles, key, "axle")
        } else {
            Ok(key)
        }
    };
    for r in &src.baselines {
        let (op, scope, key, rec): (i64, String, i64, i64) =
            (r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?);
        tx.execute(
            "INSERT INTO baselines (operating_point_id, scope, scope_key, recording_id)
             VALUES (?1, ?2, ?3, ?4) ON CONFLICT (operating_point_id, recording_id) DO NOTHING",
            vals![
                mapped(&ops, op, "operating point")?,
                scope.as_str(),
                scope_key(&scope, key)?,
                mapped(&recs, rec, "recording")?
            ],
        )?;
    }
    for r in &src.limits {
        let (op, scope, key, learned): (i64, String, i64, i64) =
            (r.get(0)?, r.get(1)?, r.get(2)?, r.get(10)?);
        let mut values = vec![
            Value::Int(mapped(&ops, op, "operating point")?),
            Value::from(scope.as_str()),
            Value::Int(scope_key(&scope, key)?),
        ];
        values.extend(r.0[3..10].iter().cloned());
        values.push(Value::Int(mapped(&recs, learned, "recording")?));
        values.push(r.0[11].clone());
        tx.execute(
            "INSERT INTO limits (operating_point_id, scope, scope_key, channel, indicator,
                median, mad, k, limit_value, n, learned_at_recording_id, scale)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12)
             ON CONFLICT (operating_point_id, channel, indicator) DO NOTHING",
            &values,
        )?;
    }
    for r in &src.alarm_state {
        let (op, axle): (i64, i64) = (r.get(0)?, r.get(1)?);
        let mut values = vec![
            Value::Int(mapped(&ops, op, "operating point")?),
            Value::Int(mapped(&axles, axle, "axle")?),
        ];
        values.extend(r.0[2..].iter().cloned());
        tx.execute(
            "INSERT INTO alarm_state (operating_point_id, axle_id, channel, indicator, active)
             VALUES (?1, ?2, ?3, ?4, ?5)
             ON CONFLICT (operating_point_id, axle_id, channel, indicator) DO NOTHING",
            &values,
        )?;
    }
    let mut alarms: HashMap<i64, i64> = HashMap::new();
    for r in &src.alarms {
        let (id, rec, axle, op): (i64, i64, i64, Option<i64>) =
            (r.get(0)?, r.get(1)?, r.get(2)?, r.get(9)?);
        if !is_new.contains(&rec) {
            continue;
        }
        let mut values = vec![
            Value::Int(mapped(&recs, rec, "recording")?),
            Value::Int(mapped(&axles, axle, "axle")?),
        ];
        values.extend(r.0[3..9].iter().cloned());
        values.push(mapped_opt(&ops, op, "operating point")?);
        let dst = tx.insert_id(
            "INSERT INTO alarms (recording_id, axle_id, kind, channel, indicator, value,
                limit_value, detail, operating_point_id)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9) RETURNING id",
            &values,
        )?;
        alarms.insert(id, dst);
    }
    let mut items = Vec::new();
    for r in &src.alarm_items {
        let a: i64 = r.get(0)?;
        if let Some(&dst) = alarms.get(&a) {
            items.push(Value::Int(dst));
            items.extend(r.0[1..].iter().cloned());
        }
    }
    tx.insert_rows("alarm_items", &ALARM_ITEM_COLUMNS, &items)?;
    for axle in axles_with_history {
        resum_meshing_cycles(tx, axle)?;
    }
    Ok(summary)
}

/// An axle's meshing-cycle totals summed again over its ok recordings in time order (ties
/// in the order they were stored), as [`super::write`] sums them.
fn resum_meshing_cycles(tx: &mut dyn Sql, axle: i64) -> DbResult<()> {
    let rows = tx.query(
        "SELECT id, meshing_cycles FROM recordings WHERE axle_id = ?1 AND status = 'ok'
         ORDER BY recorded_at_unix_s, id",
        vals![axle],
    )?;
    let mut total = 0.0;
    for r in rows {
        let (id, cycles): (i64, Option<f64>) = (r.get(0)?, r.get(1)?);
        total += cycles.unwrap_or(0.0);
        tx.execute(
            "UPDATE recordings SET meshing_cycles_total = ?1 WHERE id = ?2",
            vals![total, id],
        )?;
    }
    Ok(())
}
