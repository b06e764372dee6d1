//! Monitoring: the SQLite history, crash safety, bad files in a batch, watching, serials and times
//! that the files state, readers beside a writer, a 500-file batch, alarm limits, and the
//! diagnosis interface.

use axlediag::error::MonitorError;
use axlediag::{
    BlockOptions, FeatureOptions, Housing, Kinematics, Recording, Store, SynthConfig, WearClass,
    WearModel, synthesize,
};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use axlediag::Result;

use axlediag::ingest::{WavSampleFormat, write_wav};

use axlediag::monitor::store::schema_version;
use axlediag::monitor::trend::write_trend;
use axlediag::monitor::{
    self, AlarmKind, DiagnosedAgainst, DiagnosisRow, Event, FileOutcome, Job, MonitorOptions,
    Processor, SettleOptions, analysis_processor,
};

const T0_UNIX_S: f64 = 1_767_592_800.0; // 2026-01-05T06:00:00Z

/// A synthesized moderate-wear drive-coast-float recording of `duration_s` at 2304 rpm.
pub(crate) fn base_recording(duration_s: f64) -> Recording {
    let root = crate::common::root();
    let model = crate::common::paper_model();
    let housing = Housing::load(&root.join("models/housing-9x43.toml")).unwrap();
    let wear = WearModel::load(&root.join("models/wear.toml")).unwrap();
    let level = wear.level(Some(WearClass::Moderate), None).unwrap();
    let m = level.apply(&model, &wear.base_error_profile).unwrap();
    let cfg = SynthConfig {
        duration_s,
        seed: 11,
        ..SynthConfig::default()
    };
    synthesize(&m, &housing, Some(&level), &cfg)
        .unwrap()
        .recording
}

/// Writes recording `i` of a batch: `rec` with one sample nudged by i + 1 LSB (distinct
/// content), sidecar with `start_time` = T0 + 60 i s and `serial`.
pub(crate) fn write_one(dir: &Path, rec: &Recording, i: usize, serial: &str) -> PathBuf {
    let mut r = rec.clone();
    let c = &mut r.channels[0];
    let lsb = c.spec.full_scale / (c.spec.sensitivity * 32767.0);
    let k = i % c.samples.len();
    c.samples[k] += (i as f64 + 1.0) * lsb;
    r.start_time = Some(axlediag::ingest::time::format_rfc3339(
        T0_UNIX_S + 60.0 * i as f64,
    ));
    r.axle_serial = Some(serial.to_string());
    let path = dir.join(format!("{serial}_{i:04}.wav"));
    write_wav(&path, &r, WavSampleFormat::Pcm16).unwrap();
    r.channel_map().write_sidecar(&path).unwrap();
    path
}

pub(crate) fn write_batch(dir: &Path, rec: &Recording, n: usize, serials: &[&str]) -> Vec<PathBuf> {
    (0..n)
        .map(|i| write_one(dir, rec, i, serials[i % serials.len()]))
        .collect()
}

pub(crate) fn processor() -> Box<Processor> {
    analysis_processor(
        FeatureOptions::new(Kinematics::paper()),
        BlockOptions::default(),
        Default::default(),
    )
}

pub(crate) fn opts(jobs: usize) -> MonitorOptions {
    MonitorOptions {
        jobs,
        settle: SettleOptions {
            settle: Duration::ZERO,
            ..SettleOptions::default()
        },
        ..MonitorOptions::default()
    }
}

pub(crate) fn count(db: &Path, sql: &str) -> i64 {
    let c = rusqlite::Connection::open(db).unwrap();
    c.busy_timeout(Duration::from_secs(30)).unwrap();
    c.query_row(sql, [], |r| r.get(0)).unwrap()
}

pub(crate) fn spawn_monitor(dir: &Path, db: &Path, extra: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_axlediag"))
        .arg("monitor")
        .arg(dir)
        .arg("--db")
        .arg(db)
        .args(extra)
        // Signature libraries of the diagnosis go beside the database, not into $HOME.
        .env("AXLEDIAG_CACHE", db.with_extension("cache"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("binary runs")
}

/// Waits (bounded) until `cond` holds; panics with `what` after 60 s.
pub(crate) fn wait_for(what: &str, mut cond: impl FnMut() -> bool) {
    let start = Instant::now();
    while !cond() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "timed out waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

pub(crate) fn stored(db: &Path) -> i64 {
    if !db.exists() {
        return 0;
    }
    let c = match rusqlite::Connection::open(db) {
        Ok(c) => c,
        Err(_) => return 0,
    };
    let _ = c.busy_timeout(Duration::from_secs(30));
    c.query_row("SELECT COUNT(*) FROM recordings", [], |r| r.get(0))
        .unwrap_or(0)
}

/// Every stored row is whole: one row per file and hash, ok rows with channels and features.
fn assert_history_whole(db: &Path, files: usize) {
    assert_eq!(count(db, "SELECT COUNT(*) FROM recordings"), files as i64);
    assert_eq!(
        count(db, "SELECT COUNT(DISTINCT content_hash) FROM recordings"),
        files as i64
    );
    assert_eq!(
        count(db, "SELECT COUNT(DISTINCT path) FROM recordings"),
        files as i64
    );
    // 10 analysed channels (every one but the tacho) with features, for every ok recording.
    assert_eq!(
        count(
            db,
            "SELECT COUNT(*) FROM recordings r WHERE r.status = 'ok' AND
               (SELECT COUNT(*) FROM channels c WHERE c.recording_id = r.id) != 10"
        ),
        0
    );
    assert_eq!(
        count(
            db,
            "SELECT COUNT(*) FROM channels c WHERE NOT EXISTS
               (SELECT 1 FROM features f WHERE f.channel_id = c.id)"
        ),
        0
    );
    let s = Store::open(db).unwrap();
    assert_eq!(s.integrity_check().unwrap(), "ok");
    let fk: i64 = s
        .sqlite_conn()
        .unwrap()
        .query_row("SELECT COUNT(*) FROM pragma_foreign_key_check", [], |r| {
            r.get(0)
        })
        .unwrap();
    assert_eq!(fk, 0);
}

#[test]
fn each_file_is_stored_once_a_rerun_skips_it_and_a_changed_file_is_new() -> Result<()> {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rec");
    std::fs::create_dir_all(&dir).unwrap();
    let rec = base_recording(0.5);
    let files = write_batch(&dir, &rec, 6, &["AX-1", "AX-2"]);
    let db = tmp.path().join("h.sqlite");
    let mut store = Store::open(&db)?;
    assert_eq!(store.user_version()?, schema_version());
    let p = processor();
    let stop = AtomicBool::new(false);
    let mut order = Vec::new();
    let s = monitor::run_batch(&dir, &mut store, &*p, &opts(2), &stop, &mut |e| {
        if let Event::Stored { path, .. } = e {
            order.push(path.clone());
        }
    })?;
    assert_eq!((s.found, s.ok, s.failed, s.already_stored), (6, 6, 0, 0));
    // Time order (sidecar start times increase with the index).
    assert_eq!(order, files);
    // Both shafts' gear metrics are stored (0.5 s at 2304 rpm holds 4 gear revolutions).
    for name in ["fm4", "gear_shaft_fm4", "gear_shaft_na4"] {
        let n = count(
            &db,
            &format!(
                "SELECT COUNT(*) FROM features f JOIN channels c ON c.id = f.channel_id
                 WHERE f.name = '{name}' AND c.name = 'acc_pinion'"
            ),
        );
        assert_eq!(n, 6, "{name} of acc_pinion in each recording");
    }
    let s2 = monitor::run_batch(&dir, &mut store, &*p, &opts(2), &stop, &mut |_| {})?;
    assert_eq!((s2.ok, s2.already_stored), (0, 6));
    // A changed file is a new recording; a copy of a stored one is not.
    write_one(&dir, &rec, 100, "AX-1");
    std::fs::rename(dir.join("AX-1_0100.wav"), &files[0]).unwrap();
    std::fs::copy(&files[1], dir.join("copy.wav")).unwrap();
    std::fs::copy(dir.join("AX-2_0001.toml"), dir.join("copy.toml")).unwrap();
    let s3 = monitor::run_batch(&dir, &mut store, &*p, &opts(1), &stop, &mut |_| {})?;
    assert_eq!((s3.ok, s3.already_stored), (1, 6), "{s3:?}");
    // Meshing cycles accumulate per axle, in time order.
    let totals: Vec<f64> = {
        let mut st = store
            .sqlite_conn()
            .unwrap()
            .prepare(
                "SELECT meshing_cycles_total FROM recordings r JOIN axles a ON a.id = r.axle_id
                 WHERE a.serial = 'AX-2' ORDER BY recorded_at_unix_s",
            )
            .unwrap();
        st.query_map([], |r| r.get(0))
            .unwrap()
            .map(|r| r.unwrap())
            .collect()
    };
    assert_eq!(totals.len(), 3);
    assert!(totals.windows(2).all(|w| w[1] > w[0]), "{totals:?}");
    // 0.5 s at 2304 rpm, Z1 = 9: 172.8 meshing cycles per recording.
    assert!((totals[0] - 172.8).abs() < 2.0, "{totals:?}");
    // The trend without any diagnosis says so and draws no backlash trend.
    let out = tmp.path().join("trend");
    let r = write_trend(&store, None, &out)?;
    assert!(!r.has_diagnoses);
    let html = std::fs::read_to_string(out.join("trend.html")).unwrap();
    assert!(html.contains("no diagnosis stored"));
    assert!(!out.join("AX-1/trend_backlash.svg").exists());
    assert!(out.join("AX-1/vibration_level.png").exists());
    let csv = std::fs::read_to_string(out.join("trend.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 7);
    assert!(write_trend(&store, Some("NOPE"), &out).is_err());
    Ok(())
}

#[test]
fn kill_9_mid_batch_then_rerun_stores_every_file_exactly_once() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rec");
    std::fs::create_dir_all(&dir).unwrap();
    let n = 120;
    write_batch(&dir, &base_recording(1.0), n, &["AX-1", "AX-2", "AX-3"]);
    let db = tmp.path().join("h.sqlite");
    let mut child = spawn_monitor(&dir, &db, &["--settle-s", "0", "--jobs", "2"]);
    wait_for("the first commits", || stored(&db) >= 3);
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let at_kill = stored(&db);
    assert!(
        at_kill < n as i64,
        "the batch finished before the kill ({at_kill} stored): nothing was interrupted"
    );
    // The file is consistent right after the kill, then a rerun resumes.
    assert_eq!(Store::open(&db).unwrap().integrity_check().unwrap(), "ok");
    let out = spawn_monitor(&dir, &db, &["--settle-s", "0", "--jobs", "2"])
        .wait_with_output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert_eq!(out.status.code(), Some(0), "{text}");
    assert!(
        text.contains(&format!("{at_kill} already stored")),
        "{text}"
    );
    assert_history_whole(&db, n);
}

#[test]
fn corrupt_and_truncated_files_are_stored_as_failed_and_the_batch_goes_on() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rec");
    std::fs::create_dir_all(&dir).unwrap();
    let files = write_batch(&dir, &base_recording(0.5), 4, &["AX-1"]);
    let bytes = std::fs::read(&files[0]).unwrap();
    std::fs::write(dir.join("truncated.wav"), &bytes[..bytes.len() / 2]).unwrap();
    let junk: Vec<u8> = (0..5000u32)
        .map(|i| (i.wrapping_mul(2654435761) >> 13) as u8)
        .collect();
    std::fs::write(dir.join("corrupt.wav"), junk).unwrap();
    let db = tmp.path().join("h.sqlite");
    let out = spawn_monitor(&dir, &db, &["--settle-s", "0"])
        .wait_with_output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("FAILED") && err.contains("truncated.wav"),
        "{err}"
    );
    assert!(err.contains("corrupt.wav"), "{err}");
    assert_eq!(
        count(&db, "SELECT COUNT(*) FROM recordings WHERE status = 'ok'"),
        4
    );
    assert_eq!(
        count(
            &db,
            "SELECT COUNT(*) FROM recordings WHERE status = 'failed'"
        ),
        2
    );
    let c = rusqlite::Connection::open(&db).unwrap();
    let why: String = c
        .query_row(
            "SELECT error FROM recordings WHERE path LIKE '%truncated.wav'",
            [],
            |r| r.get(0),
        )
        .unwrap();
    assert!(why.contains("truncated") && why.contains("frames"), "{why}");
    // A rerun skips the failed files too (a fixed file has new content, hence a new hash).
    let again = spawn_monitor(&dir, &db, &["--settle-s", "0"])
        .wait_with_output()
        .unwrap();
    assert_eq!(again.status.code(), Some(0));
    assert_eq!(count(&db, "SELECT COUNT(*) FROM recordings"), 6);
}

#[test]
fn watch_picks_up_a_copied_file_and_ignores_one_still_being_written() {
    let tmp = tempfile::tempdir().unwrap();
    let src = tmp.path().join("src");
    let dir = tmp.path().join("rec");
    std::fs::create_dir_all(&src).unwrap();
    std::fs::create_dir_all(&dir).unwrap();
    let rec = base_recording(0.5);
    let files = write_batch(&src, &rec, 3, &["AX-1"]);
    let copy_in = |i: usize| {
        let f = &files[i];
        let side = f.with_extension("toml");
        std::fs::copy(&side, dir.join(side.file_name().unwrap())).unwrap();
        std::fs::copy(f, dir.join(f.file_name().unwrap())).unwrap();
    };
    copy_in(0);
    let db = tmp.path().join("h.sqlite");
    let mut child = spawn_monitor(
        &dir,
        &db,
        &[
            "--watch",
            "--settle-s",
            "0.3",
            "--poll-s",
            "0.05",
            "--stale-s",
            "600",
        ],
    );
    wait_for("the first file", || stored(&db) == 1);
    // A file being written: its sidecar and the first half of its bytes (header announces all).
    let partial = &files[2];
    let bytes = std::fs::read(partial).unwrap();
    std::fs::copy(
        partial.with_extension("toml"),
        dir.join(partial.with_extension("toml").file_name().unwrap()),
    )
    .unwrap();
    let target = dir.join(partial.file_name().unwrap());
    std::fs::write(&target, &bytes[..bytes.len() / 2]).unwrap();
    // A file copied in after the start.
    copy_in(1);
    wait_for("the copied file", || stored(&db) == 2);
    // Give the partial file several settle times: it must still be waiting.
    std::thread::sleep(Duration::from_millis(1200));
    assert_eq!(stored(&db), 2);
    let c = rusqlite::Connection::open(&db).unwrap();
    let names: Vec<String> = c
        .prepare("SELECT path FROM recordings ORDER BY id")
        .unwrap()
        .query_map([], |r| r.get(0))
        .unwrap()
        .map(|r| r.unwrap())
        .collect();
    assert!(names[1].ends_with("AX-1_0001.wav"), "{names:?}");
    // The writer finishes: now it is read, and stored as ok.
    std::fs::write(&target, &bytes).unwrap();
    wait_for("the completed file", || stored(&db) == 3);
    // SAFETY: sending SIGINT to our own child process.
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGINT);
    }
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(0), "a Ctrl-C'd watch ends cleanly");
    assert_eq!(
        count(&db, "SELECT COUNT(*) FROM recordings WHERE status = 'ok'"),
        3
    );
}

#[test]
fn trend_reads_a_consistent_history_while_monitor_writes() -> Result<()> {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rec");
    std::fs::create_dir_all(&dir).unwrap();
    let n = 80;
    write_batch(&dir, &base_recording(1.0), n, &["AX-1", "AX-2"]);
    let db = tmp.path().join("h.sqlite");
    let mut child = spawn_monitor(&dir, &db, &["--settle-s", "0", "--jobs", "1"]);
    wait_for("the first commit", || stored(&db) >= 1);
    let mut reads_during_write = 0;
    let mut last_rows = 0;
    loop {
        let running = child.try_wait().unwrap().is_none();
        let store = Store::open_existing(&db)?;
        let out = tmp.path().join("trend");
        write_trend(&store, None, &out)?;
        let rows = std::fs::read_to_string(out.join("trend.csv"))
            .unwrap()
            .lines()
            .count()
            - 1;
        assert!(
            rows >= last_rows,
            "the history shrank: {rows} < {last_rows}"
        );
        last_rows = rows;
        if running {
            reads_during_write += 1;
        } else {
            break;
        }
    }
    assert!(child.wait().unwrap().success());
    assert!(reads_during_write >= 1, "no read overlapped the writer");
    assert_eq!(last_rows, n);
    Ok(())
}

#[test]
fn a_500_file_batch_of_short_recordings_is_stored_whole() -> Result<()> {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rec");
    std::fs::create_dir_all(&dir).unwrap();
    let n = 500;
    write_batch(&dir, &base_recording(0.3), n, &["AX-1", "AX-2"]);
    let db = tmp.path().join("h.sqlite");
    let mut store = Store::open(&db)?;
    let stop = AtomicBool::new(false);
    let s = monitor::run_batch(
        &dir,
        &mut store,
        &*processor(),
        &opts(2),
        &stop,
        &mut |_| {},
    )?;
    assert_eq!((s.found, s.ok, s.failed), (n, n, 0), "{s:?}");
    drop(store);
    assert_history_whole(&db, n);
    Ok(())
}

/// A processor double: the real analysis, with acc_pinion's kurtosis raised 50 % from recording
/// `step_at` on (by the index in the file name).
fn stepping_processor(step_at: usize) -> Box<Processor> {
    let real = processor();
    Box::new(move |job: &Job| {
        let path = job.path;
        let mut out = real(job)?;
        let idx: usize = path.file_stem().unwrap().to_string_lossy()[5..]
            .parse()
            .unwrap();
        if idx >= step_at {
            let c = out
                .analysis
                .features
                .channels
                .iter_mut()
                .find(|c| c.channel == "acc_pinion")
                .unwrap();
            c.stats.kurtosis = c.stats.kurtosis.map(|k| 1.5 * k);
        }
        Ok(out)
    })
}

#[test]
fn a_step_in_one_indicator_raises_exactly_one_alarm_at_the_step() -> Result<()> {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rec");
    std::fs::create_dir_all(&dir).unwrap();
    write_batch(&dir, &base_recording(0.5), 12, &["AX-1"]);
    let db = tmp.path().join("h.sqlite");
    let mut store = Store::open(&db)?;
    let stop = AtomicBool::new(false);
    let mut alarms = Vec::new();
    let s = monitor::run_batch(
        &dir,
        &mut store,
        &*stepping_processor(8),
        &opts(2),
        &stop,
        &mut |e| {
            if let Event::Stored {
                path, alarms: a, ..
            } = e
            {
                for al in a {
                    alarms.push((path.clone(), al.clone()));
                }
            }
        },
    )?;
    assert_eq!(s.ok, 12);
    assert_eq!(alarms.len(), 1, "{alarms:#?}");
    let (path, a) = &alarms[0];
    assert!(path.ends_with("AX-1_0008.wav"), "{path:?}");
    assert_eq!(a.kind, AlarmKind::Limit);
    assert_eq!(a.channel.as_deref(), Some("acc_pinion"));
    assert_eq!(a.indicator.as_deref(), Some("kurtosis"));
    assert_eq!(s.alarms, 1);
    // Limits were learned from the first 6 recordings (the default baseline).
    let n: i64 = store
        .sqlite_conn()
        .unwrap()
        .query_row("SELECT DISTINCT n FROM limits", [], |r| r.get(0))
        .unwrap();
    assert_eq!(n, 6);
    Ok(())
}

/// A processor double returning fabricated diagnoses by recording index.
fn diagnosing_processor(classes: Vec<Option<&'static str>>) -> Box<Processor> {
    let real = processor();
    Box::new(move |job: &Job| {
        let path = job.path;
        let out = real(job)?;
        let idx: usize = path.file_stem().unwrap().to_string_lossy()[5..]
            .parse()
            .unwrap();
        let class = classes[idx];
        let b = match class {
            Some("light") => Some(0.03),
            Some("moderate") => Some(0.15),
            Some("severe") => Some(0.6),
            _ => None,
        };
        Ok(FileOutcome {
            diagnosis: Some(DiagnosisRow {
                class: class.map(str::to_string),
                backlash_mm: b,
                backlash_low_mm: b.map(|x| 0.8 * x),
                backlash_high_mm: b.map(|x| 1.2 * x),
                confidence: b.map(|_| 0.9),
                resolvable: class.is_some(),
                summary: match class {
                    Some(c) => format!("fabricated: {c}"),
                    None => "not resolvable: run a coast phase".into(),
                },
                against: Some(DiagnosedAgainst::Population),
            }),
            ..out
        })
    })
}

#[test]
fn a_worsening_class_raises_one_alarm_per_step_and_the_backlash_trend_is_drawn() -> Result<()> {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rec");
    std::fs::create_dir_all(&dir).unwrap();
    write_batch(&dir, &base_recording(0.5), 8, &["AX-1"]);
    let classes = vec![
        Some("light"),
        Some("light"),
        Some("light"),
        None,
        Some("moderate"),
        Some("moderate"),
        Some("light"),
        Some("severe"),
    ];
    let db = tmp.path().join("h.sqlite");
    let mut store = Store::open(&db)?;
    let stop = AtomicBool::new(false);
    let mut labels = std::collections::BTreeMap::new();
    let s = monitor::run_batch(
        &dir,
        &mut store,
        &*diagnosing_processor(classes),
        &opts(2),
        &stop,
        &mut |e| {
            if let Event::Stored {
                path,
                diagnosis: Some(d),
                ..
            } = e
            {
                labels.insert(path.file_name().unwrap().to_owned(), d.label());
            }
        },
    )?;
    assert_eq!(s.ok, 8);
    // What the log line of each file says about its diagnosis.
    assert_eq!(labels.len(), 8);
    assert_eq!(
        labels[std::ffi::OsStr::new("AX-1_0004.wav")],
        "moderate 0.150 mm (0.120–0.180)"
    );
    assert_eq!(labels[std::ffi::OsStr::new("AX-1_0003.wav")], "unresolved");
    let mut st = store
        .sqlite_conn()
        .unwrap()
        .prepare(
            "SELECT r.path, a.detail FROM alarms a JOIN recordings r ON r.id = a.recording_id
             WHERE a.kind = 'class_worsened' ORDER BY r.recorded_at_unix_s",
        )
        .unwrap();
    let got: Vec<(String, String)> = st
        .query_map([], |r| Ok((r.get(0)?, r.get(1)?)))
        .unwrap()
        .map(|r| r.unwrap())
        .collect();
    assert_eq!(got.len(), 2, "{got:?}");
    assert!(got[0].0.ends_with("AX-1_0004.wav") && got[0].1.contains("light → moderate"));
    assert!(got[1].0.ends_with("AX-1_0007.wav") && got[1].1.contains("moderate → severe"));
    assert_eq!(count(&db, "SELECT COUNT(*) FROM diagnoses"), 8);
    assert_eq!(
        count(
            &db,
            "SELECT COUNT(*) FROM diagnoses WHERE resolvable = 0 AND class IS NULL"
        ),
        1
    );
    let out = tmp.path().join("trend");
    let r = write_trend(&store, Some("AX-1"), &out)?;
    assert!(r.has_diagnoses);
    assert!(out.join("AX-1/trend_backlash.svg").exists());
    let html = std::fs::read_to_string(out.join("trend.html")).unwrap();
    assert!(html.contains("moderate→severe") || html.contains("latest wear class: severe"));
    let csv = std::fs::read_to_string(out.join("trend.csv")).unwrap();
    assert!(csv.contains("not resolvable: run a coast phase"));
    Ok(())
}

#[test]
fn a_history_from_a_newer_axlediag_is_refused_by_its_version() -> Result<()> {
    let tmp = tempfile::tempdir().unwrap();
    let db = tmp.path().join("h.sqlite");
    drop(Store::open(&db)?);
    rusqlite::Connection::open(&db)
        .unwrap()
        .pragma_update(None, "user_version", 99)
        .unwrap();
    let e = Store::open(&db).unwrap_err();
    assert!(
        matches!(
            e,
            axlediag::Error::Monitor(MonitorError::SchemaVersion { got: 99, .. })
        ),
        "{e}"
    );
    assert!(e.to_string().contains("h.sqlite"));
    Ok(())
}

#[test]
fn an_incomplete_wav_is_told_apart_from_a_complete_one() {
    use axlediag::monitor::scan::{WavCompleteness, wav_completeness};
    let tmp = tempfile::tempdir().unwrap();
    let f = write_one(tmp.path(), &base_recording(0.2), 0, "AX-1");
    assert_eq!(wav_completeness(&f).unwrap(), WavCompleteness::Complete);
    let bytes = std::fs::read(&f).unwrap();
    let half = tmp.path().join("half.wav");
    std::fs::write(&half, &bytes[..bytes.len() / 2]).unwrap();
    assert!(matches!(
        wav_completeness(&half).unwrap(),
        WavCompleteness::Incomplete { declared_bytes, file_bytes }
            if declared_bytes == bytes.len() as u64 && file_bytes == (bytes.len() / 2) as u64
    ));
}

#[test]
fn synth_endurance_writes_serials_times_and_growing_wear() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("endurance");
    let o = Command::new(env!("CARGO_BIN_EXE_axlediag"))
        .args([
            "synth",
            "--endurance",
            "--axles",
            "2",
            "--recordings",
            "3",
            "--duration-s",
            "0.5",
            "--out",
        ])
        .arg(&out)
        .current_dir(crate::common::root())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let side = std::fs::read_to_string(out.join("AX-1002_002.toml")).unwrap();
    assert!(side.contains("axle_serial = \"AX-1002\""), "{side}");
    assert!(
        side.contains("start_time = \"2026-01-05T10:01:00Z\""),
        "{side}"
    );
    let manifest = std::fs::read_to_string(out.join("manifest.csv")).unwrap();
    assert_eq!(manifest.lines().count(), 1 + 6);
    assert!(
        manifest.contains("AX-1001_002.wav,AX-1001,2,2026-01-05T10:00:00Z,severe,"),
        "{manifest}"
    );
}

/// Copies bundled `data/<stem>.{wav,toml}` into `dir`.
fn copy_bundled(dir: &Path, stem: &str) {
    let data = crate::common::root().join("data");
    for ext in ["wav", "toml"] {
        let name = format!("{stem}.{ext}");
        std::fs::copy(data.join(&name), dir.join(&name)).unwrap();
    }
}

#[test]
fn each_axle_is_identified_from_its_first_calibration_and_diagnosed_against_it() -> Result<()> {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rec");
    std::fs::create_dir_all(&dir).unwrap();
    // Same serial (AX-0001, from the sidecars); the calibration sorts first.
    copy_bundled(&dir, "calibration_AX-0001");
    copy_bundled(&dir, "moderate_2304rpm_153nm_dcf");
    let ctx = axlediag::diagnose::LibraryContext::load_dir(&crate::common::root().join("models"))?;
    let dopts = axlediag::DiagnoseOptions {
        cache_dir: Some(tmp.path().join("cache")),
        progress: axlediag::progress::Progress::none(),
    };
    let processor = monitor::diagnosis_processor(
        std::sync::Arc::new(ctx),
        dopts,
        BlockOptions::default(),
        Default::default(),
    );
    let db = tmp.path().join("h.sqlite");
    let mut store = Store::open(&db)?;
    let stop = AtomicBool::new(false);
    type Labels = std::collections::BTreeMap<std::ffi::OsString, String>;
    let mut labels = Labels::new();
    let run = |store: &mut Store, labels: &mut Labels| {
        monitor::run_batch(&dir, store, &*processor, &opts(2), &stop, &mut |e| {
            if let Event::Stored {
                path,
                diagnosis: Some(d),
                ..
            } = e
            {
                labels.insert(path.file_name().unwrap().to_owned(), d.label());
            }
        })
    };
    let s = run(&mut store, &mut labels)?;
    assert_eq!((s.ok, s.failed), (2, 0), "{s:?}");
    let label = |labels: &Labels, n: &str| labels[std::ffi::OsStr::new(n)].clone();
    let cal = label(&labels, "calibration_AX-0001.wav");
    assert!(
        cal.starts_with("calibration: axle AX-0001 identified"),
        "{cal}"
    );
    let later = label(&labels, "moderate_2304rpm_153nm_dcf.wav");
    assert!(later.ends_with("(own axle model)"), "{later}");
    // The model is in the history, tied to its calibration recording, and reads back.
    let (text, from, n_id): (String, String, i64) = store
        .sqlite_conn()
        .unwrap()
        .query_row(
            "SELECT m.model_toml, r.path, m.parameters_identified FROM axle_models m
             JOIN recordings r ON r.id = m.recording_id",
            [],
            |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)),
        )
        .unwrap();
    assert!(from.ends_with("calibration_AX-0001.wav"), "{from}");
    assert!(n_id >= 3, "{n_id} parameters identified");
    let m = axlediag::identify::AxleModel::parse(&text, Path::new("history"))?;
    assert_eq!(m.serial.as_deref(), Some("AX-0001"));
    assert!(m.get("k0_factor").is_some_and(|p| p.identified));
    assert_eq!(
        count(
            &db,
            "SELECT COUNT(*) FROM diagnoses WHERE against = 'axle_model'"
        ),
        1
    );
    // A later batch: the stored model is used at once, not identified again.
    copy_bundled(&dir, "light_2304rpm_153nm_dcf");
    let s = run(&mut store, &mut labels)?;
    assert_eq!((s.ok, s.already_stored), (1, 2), "{s:?}");
    assert_eq!(count(&db, "SELECT COUNT(*) FROM axle_models"), 1);
    assert_eq!(
        count(
            &db,
            "SELECT COUNT(*) FROM diagnoses WHERE against = 'axle_model'"
        ),
        2
    );
    let light = label(&labels, "light_2304rpm_153nm_dcf.wav");
    assert!(light.ends_with("(own axle model)"), "{light}");
    Ok(())
}

#[test]
fn tdms_and_mdf4_files_without_a_sidecar_serial_are_stored_under_the_serial_they_state()
-> Result<()> {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rec");
    std::fs::create_dir_all(&dir).unwrap();
    let fixtures = crate::common::root().join("tests/fixtures/formats");
    for f in ["tdms_serial.tdms", "mdf4_serial.mf4"] {
        std::fs::copy(fixtures.join(f), dir.join(f)).unwrap();
    }
    // A sidecar without a serial: the time and the serial still come from the file.
    std::fs::write(
        dir.join("mdf4_serial.toml"),
        "[[channel]]\nname = \"acc_pinion\"\nkind = \"acceleration\"\n",
    )
    .unwrap();
    write_one(&dir, &base_recording(0.3), 0, "AX-1");
    let db = tmp.path().join("h.sqlite");
    let mut store = Store::open(&db)?;
    let stop = AtomicBool::new(false);
    let s = monitor::run_batch(
        &dir,
        &mut store,
        &*processor(),
        &opts(2),
        &stop,
        &mut |_| {},
    )?;
    // The MDF4 file (64 samples, no tacho) cannot be analysed: it is stored as failed, still
    // under its axle.
    assert_eq!((s.found, s.ok, s.failed), (3, 2, 1), "{s:?}");
    let row = |file: &str| -> (String, String, String, String, String) {
        store
            .sqlite_conn()
            .unwrap()
            .query_row(
                "SELECT a.serial, r.serial_source, r.recorded_at, r.time_source, r.status
                 FROM recordings r JOIN axles a ON a.id = r.axle_id WHERE r.path LIKE ?1",
                [format!("%{file}")],
                |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?, r.get(4)?)),
            )
            .unwrap()
    };
    let stated = |serial: &str, status: &str| {
        (
            serial.to_string(),
            "file_metadata".to_string(),
            "2024-05-01T08:30:00.250Z".to_string(),
            "file_metadata".to_string(),
            status.to_string(),
        )
    };
    assert_eq!(row("tdms_serial.tdms"), stated("AX-0107", "ok"));
    assert_eq!(row("mdf4_serial.mf4"), stated("AX-0213", "failed"));
    assert_eq!(row("AX-1_0000.wav").1, "sidecar");
    Ok(())
}

#[test]
fn a_bench_without_tacho_or_torque_is_monitored_from_one_map_and_the_stated_operating_point()
-> Result<()> {
    // A bench that records three accelerometers only, as bare CSV with no sidecars: one map for
    // the folder, the speed and the torque cycle stated. A recording of the same folder that has
    // its own sidecar, tacho and torque keeps them.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rec");
    std::fs::create_dir_all(&dir).unwrap();
    let data = crate::common::root().join("data");
    let stem = "moderate_1311rpm_284nm_b025_dcf";
    let csv = std::fs::read_to_string(data.join(format!("{stem}.csv"))).unwrap();
    let bare: String = csv
        .lines()
        .map(|l| l.splitn(5, ',').take(4).collect::<Vec<_>>().join(",") + "\n")
        .collect();
    assert!(bare.starts_with("time_s,acc_pinion,acc_ring,acc_diff\n"));
    std::fs::write(dir.join("AX-7_bare.csv"), &bare).unwrap();
    for ext in ["csv", "toml"] {
        std::fs::copy(
            data.join(format!("{stem}.{ext}")),
            dir.join(format!("AX-8_full.{ext}")),
        )
        .unwrap();
    }
    let sidecar = std::fs::read_to_string(data.join(format!("{stem}.toml"))).unwrap();
    let channels: Vec<&str> = sidecar.split("[[channel]]").collect();
    let map = tmp.path().join("bench.toml");
    std::fs::write(
        &map,
        format!(
            "[[channel]]{}[[channel]]{}[[channel]]{}",
            channels[1], channels[2], channels[3]
        ),
    )
    .unwrap();
    let ctx = axlediag::diagnose::LibraryContext::load_dir(&crate::common::root().join("models"))?;
    let dopts = axlediag::DiagnoseOptions {
        cache_dir: Some(tmp.path().join("cache")),
        progress: axlediag::progress::Progress::none(),
    };
    let plan = monitor::ReadPlan {
        channel_map: Some(map),
        rate_hz: None,
        stated: axlediag::diagnose::Stated::from_flags(
            Some(1250.0),
            None,
            Some("0:284,1:-113.6,2:0"),
        )?,
    };
    let processor = monitor::diagnosis_processor(
        std::sync::Arc::new(ctx),
        dopts,
        BlockOptions::default(),
        plan,
    );
    let db = tmp.path().join("h.sqlite");
    let mut store = Store::open(&db)?;
    let stop = AtomicBool::new(false);
    let mut rows = std::collections::BTreeMap::new();
    let s = monitor::run_batch(&dir, &mut store, &*processor, &opts(2), &stop, &mut |e| {
        if let Event::Stored {
            path,
            diagnosis: Some(d),
            ..
        } = e
        {
            rows.insert(path.file_name().unwrap().to_owned(), d.clone());
        }
    })?;
    assert_eq!((s.ok, s.failed), (2, 0), "{s:?}");
    let row = |n: &str| rows[std::ffi::OsStr::new(n)].clone();
    let (bare_row, full_row) = (row("AX-7_bare.csv"), row("AX-8_full.csv"));
    assert_eq!(
        bare_row.against,
        Some(DiagnosedAgainst::Population),
        "{bare_row:?}"
    );
    assert_eq!(full_row.against, Some(DiagnosedAgainst::Population));
    // The speed the history holds is the mesh line's, not the stated 1250 rpm.
    let speed: f64 = store
        .sqlite_conn()
        .unwrap()
        .query_row(
            "SELECT speed_rpm_mean FROM recordings WHERE path LIKE '%AX-7_bare.csv'",
            [],
            |r| r.get(0),
        )
        .unwrap();
    assert!((speed - 1311.0).abs() < 5.0, "{speed} rpm");
    Ok(())
}

#[test]
fn recursive_scans_sub_folders_and_skips_hidden_ones() -> Result<()> {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rec");
    for sub in ["", "day1", "day1/bench2", ".trash"] {
        std::fs::create_dir_all(dir.join(sub)).unwrap();
    }
    let rec = base_recording(0.3);
    write_one(&dir, &rec, 0, "AX-1");
    write_one(&dir.join("day1"), &rec, 1, "AX-1");
    write_one(&dir.join("day1/bench2"), &rec, 2, "AX-2");
    write_one(&dir.join(".trash"), &rec, 3, "AX-3");
    let stop = AtomicBool::new(false);
    let run = |recursive: bool, db: &str| -> Result<monitor::BatchSummary> {
        let mut store = Store::open(&tmp.path().join(db))?;
        let o = MonitorOptions {
            recursive,
            ..opts(2)
        };
        monitor::run_batch(&dir, &mut store, &*processor(), &o, &stop, &mut |_| {})
    };
    let flat = run(false, "flat.sqlite")?;
    assert_eq!((flat.found, flat.ok), (1, 1), "{flat:?}");
    let deep = run(true, "deep.sqlite")?;
    assert_eq!((deep.found, deep.ok), (3, 3), "{deep:?}");
    assert_eq!(
        count(
            &tmp.path().join("deep.sqlite"),
            "SELECT COUNT(*) FROM axles"
        ),
        2
    );
    Ok(())
}

// ------------------------------------------------------------------ alarm rules

/// A light-wear (healthy) recording of `duration_s` at `speed_rpm` / `torque_nm` with `cycle`,
/// noise drawn from `seed`.
fn healthy_recording(
    speed_rpm: f64,
    torque_nm: f64,
    cycle: axlediag::CycleKind,
    duration_s: f64,
    seed: u64,
) -> Recording {
    let root = crate::common::root();
    let model = crate::common::paper_model();
    let housing = Housing::load(&root.join("models/housing-9x43.toml")).unwrap();
    let wear = WearModel::load(&root.join("models/wear.toml")).unwrap();
    let level = wear.level(Some(WearClass::Light), None).unwrap();
    let m = level.apply(&model, &wear.base_error_profile).unwrap();
    let cfg = SynthConfig {
        speed_rpm,
        torque_nm,
        cycle,
        duration_s,
        seed,
        ..SynthConfig::default()
    };
    synthesize(&m, &housing, Some(&level), &cfg)
        .unwrap()
        .recording
}

/// Writes `rec` as recording `i` of `serial` (no nudge: its own noise makes it distinct), with
/// `start_time` = T0 + 60 i s.
fn write_at(dir: &Path, rec: &Recording, i: usize, serial: &str) -> PathBuf {
    let mut r = rec.clone();
    r.start_time = Some(axlediag::ingest::time::format_rfc3339(
        T0_UNIX_S + 60.0 * i as f64,
    ));
    r.axle_serial = Some(serial.to_string());
    let path = dir.join(format!("{serial}_{i:04}.wav"));
    write_wav(&path, &r, WavSampleFormat::Pcm16).unwrap();
    r.channel_map().write_sidecar(&path).unwrap();
    path
}

/// Every alarm of a batch, with the file that raised it.
fn run_collecting(
    dir: &Path,
    store: &mut Store,
    p: &Processor,
) -> Result<(monitor::BatchSummary, Vec<(PathBuf, monitor::Alarm)>)> {
    let stop = AtomicBool::new(false);
    let mut alarms = Vec::new();
    let s = monitor::run_batch(dir, store, p, &opts(2), &stop, &mut |e| {
        if let Event::Stored {
            path, alarms: a, ..
        } = e
        {
            for al in a {
                alarms.push((path.clone(), al.clone()));
            }
        }
    })?;
    Ok((s, alarms))
}

/// The recording index in a `AX-1_0008.wav` name.
fn index_of(path: &Path) -> usize {
    path.file_stem().unwrap().to_string_lossy()[5..]
        .parse()
        .unwrap()
}

/// Raises the bin of `channel`'s order spectrum nearest `order` to `rel` × the spectrum's
/// largest amplitude: a new line there.
fn inject_line(out: &mut FileOutcome, channel: &str, order: f64, rel: f64) {
    let s = out
        .analysis
        .order_spectra
        .iter_mut()
        .find(|s| s.channel == channel)
        .unwrap();
    let top = s.amplitude.iter().copied().fold(0.0, f64::max);
    let i = s
        .order
        .iter()
        .enumerate()
        .min_by(|a, b| (a.1 - order).abs().total_cmp(&(b.1 - order).abs()))
        .unwrap()
        .0;
    s.amplitude[i] = rel * top;
}

#[test]
fn a_healthy_endurance_sequence_at_two_operating_points_alarms_on_at_most_5_percent() -> Result<()>
{
    // One axle alternating between two operating points (the bench's drive-coast-float cycle
    // at 2304 rpm, a constant drive at 1311 rpm / 284 N·m), light wear throughout: every
    // recording after its point's baseline is a held-out healthy one.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rec");
    std::fs::create_dir_all(&dir).unwrap();
    let per_point = 22;
    let recs: Vec<Recording> = {
        use rayon::prelude::*;
        (0..2 * per_point)
            .into_par_iter()
            .map(|i| {
                let seed = 500 + i as u64;
                if i % 2 == 0 {
                    healthy_recording(
                        2304.0,
                        153.0,
                        axlediag::CycleKind::DriveCoastFloat,
                        0.4,
                        seed,
                    )
                } else {
                    healthy_recording(1311.0, 284.0, axlediag::CycleKind::Constant, 0.4, seed)
                }
            })
            .collect()
    };
    for (i, r) in recs.iter().enumerate() {
        write_at(&dir, r, i, "AX-1");
    }
    let db = tmp.path().join("h.sqlite");
    let mut store = Store::open(&db)?;
    let (s, alarms) = run_collecting(&dir, &mut store, &*processor())?;
    assert_eq!(s.ok, 2 * per_point);
    assert_eq!(count(&db, "SELECT COUNT(*) FROM operating_points"), 2);
    let judged = count(
        &db,
        "SELECT COUNT(*) FROM recordings WHERE operating_point_id IS NOT NULL
           AND id NOT IN (SELECT recording_id FROM baselines)",
    );
    assert_eq!(judged, 2 * (per_point as i64 - 6));
    let mut alarmed: Vec<&PathBuf> = alarms.iter().map(|(p, _)| p).collect();
    alarmed.dedup();
    let texts: Vec<&str> = alarms.iter().map(|(_, a)| a.detail.as_str()).collect();
    println!(
        "healthy sequence: {} of {judged} judged recordings alarm: {texts:#?}",
        alarmed.len()
    );
    assert!(
        alarmed.len() as f64 <= 0.05 * judged as f64,
        "{} of {judged} healthy recordings alarm: {texts:#?}",
        alarmed.len()
    );
    Ok(())
}

/// A processor double: the real analysis, and from recording `at` on (by the index in the
/// file name) every accelerometer's RMS raised 40 % and a half-mesh line (order 13.5 =
/// 1.5 × Z1) added to acc_pinion's order spectrum.
fn worsening_processor(at: usize) -> Box<Processor> {
    let real = processor();
    Box::new(move |job: &Job| {
        let mut out = real(job)?;
        if index_of(job.path) >= at {
            for c in out.analysis.features.channels.iter_mut() {
                if c.kind == axlediag::ChannelKind::Acceleration {
                    c.stats.rms *= 1.4;
                }
            }
            inject_line(&mut out, "acc_pinion", 13.5, 0.5);
        }
        Ok(out)
    })
}

#[test]
fn a_step_in_level_and_a_new_family_line_raise_one_alarm_each_at_the_step() -> Result<()> {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rec");
    std::fs::create_dir_all(&dir).unwrap();
    write_batch(&dir, &base_recording(0.5), 12, &["AX-1"]);
    let db = tmp.path().join("h.sqlite");
    let mut store = Store::open(&db)?;
    let (s, alarms) = run_collecting(&dir, &mut store, &*worsening_processor(8))?;
    assert_eq!(s.ok, 12);
    assert_eq!(alarms.len(), 2, "{alarms:#?}");
    assert!(alarms.iter().all(|(p, _)| index_of(p) == 8), "{alarms:#?}");
    // The RMS of three accelerometers: one alarm naming each with its value and limit.
    let level = alarms
        .iter()
        .map(|(_, a)| a)
        .find(|a| a.kind == AlarmKind::Limit)
        .unwrap();
    assert_eq!(level.items.len(), 3, "{level:#?}");
    assert!(level.items.iter().all(|i| i.indicator == "rms"));
    for ch in ["acc_pinion", "acc_ring", "acc_diff"] {
        assert!(
            level.detail.contains(&format!("{ch} rms = ")),
            "{}",
            level.detail
        );
    }
    assert!(
        level
            .detail
            .starts_with("vibration level above its limit on "),
        "{}",
        level.detail
    );
    // The half-mesh line: one alarm naming its family.
    let line = alarms
        .iter()
        .map(|(_, a)| a)
        .find(|a| a.kind == AlarmKind::NewOrderLine)
        .unwrap();
    assert!(line.detail.contains("half mesh 1.5×"), "{}", line.detail);
    assert_eq!(line.channel.as_deref(), Some("acc_pinion"));
    assert_eq!(s.alarms, 2);
    Ok(())
}

#[test]
fn a_line_outside_the_families_alarms_once_it_has_stood_in_3_consecutive_recordings() -> Result<()>
{
    // Order 4.0 (Z1 = 9, Z2 = 43): no mesh harmonic, half mesh, shaft order 1–3× or mesh
    // sideband ±1–3 of either shaft is within the matching tolerance.
    let kin = Kinematics::paper();
    assert_eq!(monitor::alarms::line_family(4.0, &kin, 0.1), None);
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rec");
    std::fs::create_dir_all(&dir).unwrap();
    write_batch(&dir, &base_recording(0.5), 14, &["AX-1"]);
    let real = processor();
    let p: Box<Processor> = Box::new(move |job: &Job| {
        let mut out = real(job)?;
        let i = index_of(job.path);
        // A one-off stray line at order 5.0 in recording 7, and one that stays from 9 on.
        if i == 7 {
            inject_line(&mut out, "acc_ring", 5.0, 0.5);
        }
        if i >= 9 {
            inject_line(&mut out, "acc_ring", 4.0, 0.5);
        }
        Ok(out)
    });
    let db = tmp.path().join("h.sqlite");
    let mut store = Store::open(&db)?;
    let (s, alarms) = run_collecting(&dir, &mut store, &*p)?;
    assert_eq!(s.ok, 14);
    assert_eq!(alarms.len(), 1, "{alarms:#?}");
    let (path, a) = &alarms[0];
    assert_eq!(
        index_of(path),
        11,
        "the third recording in a row with the line"
    );
    assert_eq!(a.kind, AlarmKind::NewOrderLine);
    assert!(
        a.detail
            .contains("outside the named families, in 3 consecutive recordings"),
        "{}",
        a.detail
    );
    assert!(a.items.iter().all(|i| (i.order.unwrap() - 4.0).abs() < 0.1));
    Ok(())
}

#[test]
fn a_new_operating_point_learns_its_own_baseline_and_raises_no_alarm() -> Result<()> {
    // 0–6 at 2304 rpm (drive-coast-float), 7–14 at 1311 rpm / 284 N·m constant drive, 15–16 back
    // at 2304 rpm: the second point learns its own limits from 7–12, and 15–16 are judged
    // against the first point's limits again.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rec");
    std::fs::create_dir_all(&dir).unwrap();
    let a = base_recording(0.5);
    let b = healthy_recording(1311.0, 284.0, axlediag::CycleKind::Constant, 0.5, 11);
    for i in 0..17 {
        write_one(&dir, if (7..15).contains(&i) { &b } else { &a }, i, "AX-1");
    }
    let db = tmp.path().join("h.sqlite");
    let mut store = Store::open(&db)?;
    let (s, alarms) = run_collecting(&dir, &mut store, &*processor())?;
    assert_eq!(s.ok, 17);
    assert!(alarms.is_empty(), "{alarms:#?}");
    assert_eq!(count(&db, "SELECT COUNT(*) FROM operating_points"), 2);
    // Each point's baseline: 6 recordings; both have limits.
    assert_eq!(
        count(
            &db,
            "SELECT COUNT(*) FROM (SELECT operating_point_id FROM baselines
               GROUP BY operating_point_id HAVING COUNT(*) = 6)"
        ),
        2
    );
    assert_eq!(
        count(&db, "SELECT COUNT(DISTINCT operating_point_id) FROM limits"),
        2
    );
    let (speed, regime): (f64, Option<String>) = store
        .sqlite_conn()
        .unwrap()
        .query_row(
            "SELECT speed_rpm, regime FROM operating_points ORDER BY id DESC LIMIT 1",
            [],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )
        .unwrap();
    assert!((speed - 1311.0).abs() < 5.0, "{speed}");
    assert_eq!(regime.as_deref(), Some("drive"));
    // 6 is judged at the first point, 13 and 14 at the second, 15 and 16 at the first again.
    let judged: Vec<(String, i64)> = store
        .sqlite_conn()
        .unwrap()
        .prepare(
            "SELECT path, operating_point_id FROM recordings
             WHERE id NOT IN (SELECT recording_id FROM baselines) ORDER BY recorded_at_unix_s",
        )
        .unwrap()
        .query_map([], |r| Ok((r.get(0)?, r.get(1)?)))
        .unwrap()
        .map(|r| r.unwrap())
        .collect();
    let points: Vec<i64> = judged.iter().map(|j| j.1).collect();
    assert_eq!(points, [1, 2, 2, 1, 1], "{judged:?}");
    Ok(())
}

#[test]
fn a_schema_2_history_migrates_keeping_its_baseline_limits_and_alarms() -> Result<()> {
    // Written by the schema-2 build (tests/fixtures/monitor/README.md): one axle, 7 recordings,
    // a baseline of 6, 25 limits, one alarm.
    let tmp = tempfile::tempdir().unwrap();
    let db = tmp.path().join("h.sqlite");
    std::fs::copy(
        crate::common::root().join("tests/fixtures/monitor/history_v2.sqlite"),
        &db,
    )
    .unwrap();
    let before = |sql: &str| count(&db, sql);
    assert_eq!(before("SELECT COUNT(*) FROM pragma_user_version"), 1);
    let v2_limits: Vec<(String, String, f64)> = {
        let c = rusqlite::Connection::open(&db).unwrap();
        assert_eq!(
            c.query_row("PRAGMA user_version", [], |r| r.get::<_, i64>(0))
                .unwrap(),
            2
        );
        c.prepare("SELECT channel, indicator, limit_value FROM limits ORDER BY channel, indicator")
            .unwrap()
            .query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)))
            .unwrap()
            .map(|r| r.unwrap())
            .collect()
    };
    assert_eq!(v2_limits.len(), 25);
    let mut store = Store::open(&db)?;
    assert_eq!(store.user_version()?, schema_version());
    assert_eq!(store.integrity_check()?, "ok");
    let fk: i64 = store
        .sqlite_conn()
        .unwrap()
        .query_row("SELECT COUNT(*) FROM pragma_foreign_key_check", [], |r| {
            r.get(0)
        })
        .unwrap();
    assert_eq!(fk, 0);
    // The baseline became one operating point, at its first recording's speed and regime.
    let (speed, regime): (f64, String) = store
        .sqlite_conn()
        .unwrap()
        .query_row("SELECT speed_rpm, regime FROM operating_points", [], |r| {
            Ok((r.get(0)?, r.get(1)?))
        })
        .unwrap();
    assert!((speed - 2304.0).abs() < 5.0, "{speed}");
    assert_eq!(regime, "mixed");
    assert_eq!(count(&db, "SELECT COUNT(*) FROM recordings"), 7);
    assert_eq!(
        count(
            &db,
            "SELECT COUNT(*) FROM recordings WHERE operating_point_id = 1"
        ),
        7
    );
    assert_eq!(
        count(
            &db,
            "SELECT COUNT(*) FROM baselines WHERE operating_point_id = 1"
        ),
        6
    );
    let v3_limits: Vec<(String, String, f64)> = store
        .sqlite_conn()
        .unwrap()
        .prepare(
            "SELECT channel, indicator, limit_value FROM limits
             WHERE operating_point_id = 1 AND scale = 'linear' ORDER BY channel, indicator",
        )
        .unwrap()
        .query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)))
        .unwrap()
        .map(|r| r.unwrap())
        .collect();
    assert_eq!(v3_limits, v2_limits);
    // The alarm keeps its row and text and gets its channel as an item.
    let (detail, ch, ind): (String, String, String) = store
        .sqlite_conn()
        .unwrap()
        .query_row(
            "SELECT a.detail, i.channel, i.indicator FROM alarms a
             JOIN alarm_items i ON i.alarm_id = a.id",
            [],
            |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)),
        )
        .unwrap();
    assert!(detail.starts_with("acc_ring mesh_1x = "), "{detail}");
    assert_eq!((ch.as_str(), ind.as_str()), ("acc_ring", "mesh_1x"));
    // The same run, synthesized again: the 7 stored files are known by their content, and the
    // 8th is judged against the migrated baseline (no new operating point, no new baseline).
    let dir = tmp.path().join("rec");
    let root = crate::common::root();
    axlediag::bench::endurance::EnduranceSpec {
        axles: 1,
        recordings: 8,
        duration_s: 0.3,
        ..Default::default()
    }
    .generate(
        &crate::common::paper_model(),
        &Housing::load(&root.join("models/housing-9x43.toml"))?,
        &WearModel::load(&root.join("models/wear.toml"))?,
        &dir,
    )?;
    let (s, alarms) = run_collecting(&dir, &mut store, &*processor())?;
    assert_eq!((s.already_stored, s.ok), (7, 1), "{s:?}");
    assert_eq!(count(&db, "SELECT COUNT(*) FROM operating_points"), 1);
    assert_eq!(count(&db, "SELECT COUNT(*) FROM baselines"), 6);
    assert_eq!(
        count(
            &db,
            "SELECT operating_point_id FROM recordings WHERE path LIKE '%AX-1001_007.wav'"
        ),
        1
    );
    assert!(
        alarms
            .iter()
            .all(|(_, a)| a.operating_point == Some(1) || a.kind == AlarmKind::ClassWorsened),
        "{alarms:#?}"
    );
    // The trend reads the migrated history.
    write_trend(&store, None, &tmp.path().join("trend"))?;
    Ok(())
}

/// The SpectraQuest recordings copied into `dir` in the order given, their modification times
/// one minute apart (the monitor orders files without a sidecar by it).
fn copy_in_order(src: &Path, dir: &Path, names: &[String]) {
    std::fs::create_dir_all(dir).unwrap();
    for (i, n) in names.iter().enumerate() {
        let to = dir.join(n);
        std::fs::copy(src.join(n), &to).unwrap();
        let t = std::time::UNIX_EPOCH + Duration::from_secs(1_767_592_800 + 60 * i as u64);
        std::fs::File::options()
            .write(true)
            .open(&to)
            .unwrap()
            .set_modified(t)
            .unwrap();
    }
}

#[test]
fn spectraquest_held_out_healthy_recordings_raise_no_alarm_against_neighbouring_loads() -> Result<()>
{
    // Reference: the healthy recordings at 0, 20, 40, 60, 80 % load (the baseline: 5); held
    // out: the healthy ones at 10, 30, 50, 70, 90 %. 4 accelerometers, no tacho, no torque; the
    // speed is found at the mesh line (Z1 = 32) near the stated 1790 rpm.
    let Some(src) =
        crate::common::realdata("spectraquest-gfd").filter(|p| p.join("h30hz0.csv.gz").is_file())
    else {
        println!("skipped: the spectraquest-gfd recordings were not found (set AXLEDIAG_REALDATA)");
        return Ok(());
    };
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rec");
    let names: Vec<String> = [0, 20, 40, 60, 80, 10, 30, 50, 70, 90]
        .iter()
        .map(|l| format!("h30hz{l}.csv.gz"))
        .collect();
    copy_in_order(&src, &dir, &names);
    let map = tmp.path().join("gfd.toml");
    let text: String = ["a1", "a2", "a3", "a4"]
        .iter()
        .map(|n| {
            format!("[[channel]]\nname = \"{n}\"\nkind = \"acceleration\"\nunit = \"arb\"\n\n")
        })
        .collect();
    std::fs::write(&map, text).unwrap();
    let plan = monitor::ReadPlan {
        channel_map: Some(map),
        rate_hz: Some(12_800.0),
        stated: axlediag::diagnose::Stated::from_flags(Some(1790.0), None, None)?,
    };
    let p = analysis_processor(
        FeatureOptions::new(Kinematics {
            z_pinion: 32,
            z_gear: Some(80),
            pulses_per_rev: None,
        }),
        BlockOptions::default(),
        plan,
    );
    let db = tmp.path().join("h.sqlite");
    let mut store = Store::open(&db)?;
    let stop = AtomicBool::new(false);
    let mut o = opts(2);
    o.alarms.baseline_n = 5;
    let mut alarms: Vec<(PathBuf, String)> = Vec::new();
    let s = monitor::run_batch(&dir, &mut store, &*p, &o, &stop, &mut |e| {
        if let Event::Stored {
            path, alarms: a, ..
        } = e
        {
            alarms.extend(a.iter().map(|al| (path.clone(), al.detail.clone())));
        }
    })?;
    assert_eq!((s.ok, s.failed), (10, 0), "{s:?}");
    assert_eq!(count(&db, "SELECT COUNT(*) FROM operating_points"), 1);
    let judged = count(
        &db,
        "SELECT COUNT(*) FROM recordings WHERE id NOT IN (SELECT recording_id FROM baselines)",
    );
    assert_eq!(judged, 5);
    println!(
        "spectraquest held-out healthy: {} alarm(s): {alarms:#?}",
        alarms.len()
    );
    // Measured: 0 of 5 (docs/monitor.md); ≤ 5 % of 5 is none.
    assert!(alarms.is_empty(), "{alarms:#?}");
    Ok(())
}
