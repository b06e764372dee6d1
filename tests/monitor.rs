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
fn base_recording(duration_s: f64) -> Recording {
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
fn write_one(dir: &Path, rec: &Recording, i: usize, serial: &str) -> PathBuf {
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

fn write_batch(dir: &Path, rec: &Recording, n: usize, serials: &[&str]) -> Vec<PathBuf> {
    (0..n)
        .map(|i| write_one(dir, rec, i, serials[i % serials.len()]))
        .collect()
}

fn processor() -> Box<Processor> {
    analysis_processor(
        FeatureOptions::new(Kinematics::paper()),
        BlockOptions::default(),
        Default::default(),
    )
}

fn opts(jobs: usize) -> MonitorOptions {
    MonitorOptions {
        jobs,
        settle: SettleOptions {
            settle: Duration::ZERO,
            ..SettleOptions::default()
        },
        ..MonitorOptions::default()
    }
}

fn count(db: &Path, sql: &str) -> i64 {
    let c = rusqlite::Connection::open(db).unwrap();
    c.busy_timeout(Duration::from_secs(30)).unwrap();
    c.query_row(sql, [], |r| r.get(0)).unwrap()
}

fn spawn_monitor(dir: &Path, db: &Path, extra: &[&str]) -> Child {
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
fn wait_for(what: &str, mut cond: impl FnMut() -> bool) {
    let start = Instant::now();
    while !cond() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "timed out waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn stored(db: &Path) -> i64 {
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
        .conn()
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
            .conn()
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
        .conn()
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
        .conn()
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
        .conn()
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
            .conn()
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
        .conn()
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
