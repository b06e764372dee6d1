//! Writing one recording — its row, features, order lines, diagnosis, axle model, then the
//! limits it completes and the alarms it raises — inside one transaction of either backend.

use crate::monitor::alarms::{self, AlarmOptions, LimitScope};
use crate::monitor::scan::Candidate;
use crate::monitor::store::Stored;
use crate::monitor::store::sql::{DbError, DbResult, Sql, Value, vals};
use crate::monitor::{FileOutcome, feature_rows, order_lines_of};

/// Writes one recording in `tx` (the caller commits). `outcome` is the processing result, or
/// the failure's text. A content hash already stored (by any bench) writes nothing.
///
/// # Errors
/// [`DbError`] (the caller rolls the transaction back: nothing of this recording is kept).
pub(super) fn write_recording(
    tx: &mut dyn Sql,
    cand: &Candidate,
    content_hash: &str,
    outcome: std::result::Result<&FileOutcome, &str>,
    opts: &AlarmOptions,
) -> DbResult<Stored> {
    // Everything a recording reads to judge itself belongs to its axle (meshing cycles, class,
    // order lines, its own limits) or, with line limits, to the whole line: writers of one
    // axle queue here, writers of other axles go on. The line lock is always taken first, so
    // two writers never wait on each other in a circle.
    if opts.scope == LimitScope::Line {
        tx.lock("limits of the line")?;
    }
    tx.lock(&format!("axle {}", cand.serial))?;
    if tx
        .query_opt(
            "SELECT id FROM recordings WHERE content_hash = ?1",
            vals![content_hash],
        )?
        .is_some()
    {
        return Ok(Stored::AlreadyStored);
    }
    let axle_id = axle_id(tx, &cand.serial, &cand.recorded_at)?;
    let now = crate::monitor::scan::format_rfc3339(crate::monitor::scan::system_time_unix_s(
        std::time::SystemTime::now(),
    ));
    match outcome {
        Ok(out) => {
            let (id, total) = insert_ok(tx, cand, content_hash, axle_id, out, &now, opts)?;
            let alarms = alarms::evaluate(tx, id, axle_id, out, opts)?;
            Ok(Stored::Recording {
                id,
                alarms,
                meshing_cycles_total: Some(total),
            })
        }
        Err(msg) => {
            let id = tx.insert_id(
                "INSERT INTO recordings (axle_id, path, content_hash, size_bytes, recorded_at,
                    recorded_at_unix_s, time_source, serial_source, status, error, processed_at,
                    tool_version)
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, 'failed', ?9, ?10, ?11)
                 RETURNING id",
                vals![
                    axle_id,
                    cand.path.display().to_string(),
                    content_hash,
                    size_of(cand)?,
                    cand.recorded_at.as_str(),
                    cand.recorded_at_unix_s,
                    cand.time_source.as_str(),
                    cand.serial_source.as_str(),
                    msg,
                    now,
                    env!("CARGO_PKG_VERSION"),
                ],
            )?;
            Ok(Stored::Recording {
                id,
                alarms: Vec::new(),
                meshing_cycles_total: None,
            })
        }
    }
}

fn size_of(cand: &Candidate) -> DbResult<i64> {
    i64::try_from(cand.size_bytes).map_err(|_| {
        DbError::data(format!(
            "{}: size {} bytes: expected at most {} bytes",
            cand.path.display(),
            cand.size_bytes,
            i64::MAX
        ))
    })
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

/// The axle's row id, inserting the axle on first sight (by whichever bench sees it first).
fn axle_id(tx: &mut dyn Sql, serial: &str, seen_at: &str) -> DbResult<i64> {
    tx.execute(
        "INSERT INTO axles (serial, first_seen_at) VALUES (?1, ?2) ON CONFLICT (serial) DO NOTHING",
        vals![serial, seen_at],
    )?;
    tx.query_one("SELECT id FROM axles WHERE serial = ?1", vals![serial])?
        .get(0)
}

/// Inserts an ok recording with its channels, features, order lines, diagnosis and axle
/// model: its id and the axle's meshing cycles up to its end.
fn insert_ok(
    tx: &mut dyn Sql,
    cand: &Candidate,
    hash: &str,
    axle_id: i64,
    out: &FileOutcome,
    now: &str,
    opts: &AlarmOptions,
) -> DbResult<(i64, f64)> {
    let f = &out.analysis.features;
    let op = &f.operating_point;
    let torque = op.torque.as_ref();
    let cycles = op.meshing_cycles;
    // Meshing cycles of this axle's ok recordings up to this one (ties in time count as
    // earlier), summed here in time order rather than by the engine's SUM: SQLite and
    // PostgreSQL sum doubles differently, and both backends must store the same total.
    let earlier = tx.query(
        "SELECT meshing_cycles FROM recordings
         WHERE axle_id = ?1 AND status = 'ok' AND recorded_at_unix_s <= ?2
         ORDER BY recorded_at_unix_s, id",
        vals![axle_id, cand.recorded_at_unix_s],
    )?;
    let mut before = 0.0;
    for r in &earlier {
        before += r.get::<Option<f64>>(0)?.unwrap_or(0.0);
    }
    // A recording that arrives out of time order moves the later ones' totals on.
    tx.execute(
        "UPDATE recordings SET meshing_cycles_total = meshing_cycles_total + ?1
         WHERE axle_id = ?2 AND status = 'ok' AND recorded_at_unix_s > ?3",
        vals![cycles, axle_id, cand.recorded_at_unix_s],
    )?;
    let regime = torque.map(alarms::regime_label);
    let id = tx.insert_id(
        "INSERT INTO recordings (axle_id, path, content_hash, size_bytes, recorded_at,
            recorded_at_unix_s, time_source, serial_source, status, error, layout, duration_s,
            sample_rate_hz, speed_rpm_mean, speed_rpm_min, speed_rpm_max, speed_estimated,
            torque_nm_mean, regime, drive_fraction, coast_fraction, float_fraction,
            meshing_cycles, meshing_cycles_total, processed_at, tool_version)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, 'ok', NULL, ?9, ?10, ?11, ?12, ?13, ?14, ?15,
            ?16, ?17, ?18, ?19, ?20, ?21, ?22, ?23, ?24)
         RETURNING id",
        vals![
            axle_id,
            cand.path.display().to_string(),
            hash,
            size_of(cand)?,
            cand.recorded_at.as_str(),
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
    let lines = order_lines_of(&out.analysis, &opts.order_lines.for_storage());
    let (mut feats, mut line_rows) = (Vec::new(), Vec::new());
    for c in &f.channels {
        let cid = tx.insert_id(
            "INSERT INTO channels (recording_id, name, kind, unit) VALUES (?1, ?2, ?3, ?4)
             RETURNING id",
            vals![id, c.channel.as_str(), c.kind.as_str(), c.unit.as_str()],
        )?;
        for (name, value) in feature_rows(c) {
            feats.extend([Value::Int(cid), Value::Text(name), Value::Real(value)]);
        }
        for l in lines.iter().filter(|l| l.0 == c.channel).flat_map(|l| &l.1) {
            line_rows.extend([
                Value::Int(cid),
                Value::Real(l.order),
                Value::Real(l.amplitude),
                Value::Real(l.prominence),
            ]);
        }
    }
    tx.insert_rows("features", &["channel_id", "name", "value"], &feats)?;
    tx.insert_rows(
        "order_lines",
        &["channel_id", "order_re_pinion", "amplitude", "prominence"],
        &line_rows,
    )?;
    if let Some(d) = &out.diagnosis {
        tx.execute(
            "INSERT INTO diagnoses (recording_id, class, backlash_mm, backlash_low_mm,
                backlash_high_mm, confidence, resolvable, summary, against)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9)",
            vals![
                id,
                d.class.as_deref(),
                d.backlash_mm,
                d.backlash_low_mm,
                d.backlash_high_mm,
                d.confidence,
                d.resolvable,
                d.summary.as_str(),
                d.against.map(|a| a.as_str()),
            ],
        )?;
    }
    if let Some(m) = &out.identified_axle {
        // Only an axle with no usable model is identified (see `monitor::axles`): this is its
        // first calibration, or it replaces a model this build cannot read.
        let text = m
            .to_toml(&cand.path)
            .map_err(|e| DbError::data(e.to_string()))?;
        tx.execute(
            "INSERT INTO axle_models (axle_id, recording_id, identified_at, source_hash,
                parameters_identified, parameters_total, model_toml)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)
             ON CONFLICT (axle_id) DO UPDATE SET recording_id = excluded.recording_id,
                identified_at = excluded.identified_at, source_hash = excluded.source_hash,
                parameters_identified = excluded.parameters_identified,
                parameters_total = excluded.parameters_total, model_toml = excluded.model_toml",
            vals![
                axle_id,
                id,
                m.identified_at.as_str(),
                m.source_hash.as_str(),
                m.parameters.iter().filter(|p| p.identified).count() as i64,
                m.parameters.len() as i64,
                text,
            ],
        )?;
    }
    Ok((id, before + cycles))
}
