//! A plant's shared history on a real PostgreSQL server (tests/servers.rs starts a private
//! one; without a server binary each test says why it is skipped): the schema and its
//! version, rows identical to SQLite's, many writers, killed writers, a restarted server.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use axlediag::error::MonitorError;
use axlediag::monitor::store::{HistoryDb, Store, schema_version};
use axlediag::monitor::{self};
use rand::{RngExt, SeedableRng};

use crate::monitor::{base_recording, opts, processor, write_batch, write_one};
use crate::servers::PgServer;

fn pg(url: &str) -> postgres::Client {
    postgres::Client::connect(url, postgres::NoTls).expect("connect to the test server")
}

fn pg_count(url: &str, sql: &str) -> i64 {
    pg(url).query_one(sql, &[]).expect(sql).get(0)
}

/// `axlediag monitor DIR --db URL --settle-s 0 --analysis-only` plus `extra`.
fn spawn_monitor(dir: &Path, url: &str, extra: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_axlediag"))
        .arg("monitor")
        .arg(dir)
        .args(["--db", url, "--settle-s", "0", "--analysis-only"])
        .args(extra)
        .env("AXLEDIAG_CACHE", dir.with_extension("cache"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("binary runs")
}

fn finish(c: Child, what: &str) {
    let out = c.wait_with_output().expect("monitor ends");
    assert_eq!(
        out.status.code(),
        Some(0),
        "{what}: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Every file once and whole: `files` recordings with distinct hashes, 10 analysed channels
/// with features each, every axle's meshing-cycle totals the running sum of its recordings.
fn assert_plant_whole(url: &str, files: i64) {
    assert_eq!(pg_count(url, "SELECT COUNT(*) FROM recordings"), files);
    assert_eq!(
        pg_count(url, "SELECT COUNT(DISTINCT content_hash) FROM recordings"),
        files
    );
    assert_eq!(
        pg_count(
            url,
            "SELECT COUNT(*) FROM recordings r WHERE r.status != 'ok' OR
               (SELECT COUNT(*) FROM channels c WHERE c.recording_id = r.id) != 10"
        ),
        0
    );
    assert_eq!(
        pg_count(
            url,
            "SELECT COUNT(*) FROM channels c WHERE NOT EXISTS
               (SELECT 1 FROM features f WHERE f.channel_id = c.id)"
        ),
        0
    );
    let mut c = pg(url);
    let rows = c
        .query(
            "SELECT axle_id, meshing_cycles, meshing_cycles_total FROM recordings
             ORDER BY axle_id, recorded_at_unix_s, id",
            &[],
        )
        .unwrap();
    let mut last: Option<(i64, f64)> = None;
    for r in rows {
        let (axle, cycles, total): (i64, f64, f64) = (r.get(0), r.get(1), r.get(2));
        let sum = match last {
            Some((a, s)) if a == axle => s + cycles,
            _ => cycles,
        };
        assert!(
            (total - sum).abs() <= 1e-9 * sum,
            "axle {axle}: total {total}, expected {sum}"
        );
        last = Some((axle, sum));
    }
    // Each operating point's baseline holds at most `baseline_n` (6) recordings, and a point
    // has limits only once its baseline is full: no two writers filled one baseline twice.
    assert_eq!(
        pg_count(
            url,
            "SELECT COUNT(*) FROM (SELECT operating_point_id FROM baselines
               GROUP BY operating_point_id HAVING COUNT(*) > 6) x"
        ),
        0
    );
    assert_eq!(
        pg_count(
            url,
            "SELECT COUNT(DISTINCT l.operating_point_id) FROM limits l
             WHERE (SELECT COUNT(*) FROM baselines b
                    WHERE b.operating_point_id = l.operating_point_id) != 6"
        ),
        0
    );
}

#[test]
fn a_new_database_gets_the_sqlite_schema_and_a_newer_one_is_refused_naming_both_versions() {
    let Some(server) = PgServer::start() else {
        return;
    };
    let url = server.database("schema");
    let store = Store::connect(&HistoryDb::parse(&url)).unwrap();
    assert_eq!(store.user_version().unwrap(), schema_version());
    // Same tables and columns, in the same order, as a new SQLite history.
    let tmp = tempfile::tempdir().unwrap();
    let lite = Store::open(&tmp.path().join("h.sqlite")).unwrap();
    let c = lite.sqlite_conn().unwrap();
    let mut st = c
        .prepare(
            "SELECT m.name, p.name FROM sqlite_master m, pragma_table_info(m.name) p
             WHERE m.type = 'table' ORDER BY m.name, p.cid",
        )
        .unwrap();
    let sqlite: Vec<(String, String)> = st
        .query_map([], |r| Ok((r.get(0)?, r.get(1)?)))
        .unwrap()
        .map(|r| r.unwrap())
        .collect();
    let postgres: Vec<(String, String)> = pg(&url)
        .query(
            "SELECT table_name::text, column_name::text FROM information_schema.columns
             WHERE table_schema = 'public' AND table_name != 'axlediag_schema'
               AND column_name != 'rowid'
             ORDER BY table_name COLLATE \"C\", ordinal_position",
            &[],
        )
        .unwrap()
        .iter()
        .map(|r| (r.get(0), r.get(1)))
        .collect();
    assert_eq!(postgres, sqlite);
    // Opening again migrates nothing; a newer schema is refused with both versions named.
    drop(store);
    Store::connect(&HistoryDb::parse(&url)).unwrap();
    pg(&url)
        .batch_execute("UPDATE axlediag_schema SET version = 99")
        .unwrap();
    let e = Store::connect(&HistoryDb::parse(&url)).unwrap_err();
    assert!(
        matches!(
            e,
            axlediag::Error::Monitor(MonitorError::SchemaVersion { got: 99, .. })
        ),
        "{e}"
    );
    let msg = e.to_string();
    assert!(msg.contains(&url), "{msg}");
    assert!(
        msg.contains("version 99") && msg.contains(&format!("at most {}", schema_version())),
        "{msg}"
    );
}

/// Every row of every table (but the wall-clock `processed_at`), as text, sorted: what two
/// histories must share to be the same history.
pub(crate) fn all_rows(store: &Store, tables: &[(String, Vec<String>)]) -> Vec<String> {
    let mut out = Vec::new();
    for (table, cols) in tables {
        let sql = format!("SELECT {} FROM {table}", cols.join(", "));
        let rows = store
            .transaction(false, "dumping", &mut |tx| tx.query(&sql, &[]))
            .unwrap();
        for r in rows {
            let vals: Vec<String> =
                r.0.iter()
                    .map(|v| match v {
                        axlediag::monitor::store::sql::Value::Real(x) => {
                            format!("{:016x}", x.to_bits())
                        }
                        other => format!("{other:?}"),
                    })
                    .collect();
            out.push(format!("{table}: {}", vals.join(" | ")));
        }
    }
    out.sort();
    out
}

/// The tables of a history and their columns (from a fresh SQLite file's schema).
pub(crate) fn history_tables() -> Vec<(String, Vec<String>)> {
    let tmp = tempfile::tempdir().unwrap();
    let lite = Store::open(&tmp.path().join("h.sqlite")).unwrap();
    let c = lite.sqlite_conn().unwrap();
    let mut st = c
        .prepare(
            "SELECT m.name, p.name FROM sqlite_master m, pragma_table_info(m.name) p
             WHERE m.type = 'table' AND p.name != 'processed_at' ORDER BY m.name, p.cid",
        )
        .unwrap();
    let mut tables: Vec<(String, Vec<String>)> = Vec::new();
    for r in st.query_map([], |r| Ok((r.get(0)?, r.get(1)?))).unwrap() {
        let (t, col): (String, String) = r.unwrap();
        match tables.last_mut() {
            Some((last, cols)) if *last == t => cols.push(col),
            _ => tables.push((t, vec![col])),
        }
    }
    tables
}

#[test]
fn the_same_batch_into_sqlite_and_postgres_gives_identical_rows() -> axlediag::Result<()> {
    let Some(server) = PgServer::start() else {
        return Ok(());
    };
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rec");
    std::fs::create_dir_all(&dir).unwrap();
    // 16 files on two axles: each axle's 6-recording baseline fills and its limits are learned,
    // and the recordings after it are judged (a louder one alarms).
    let rec = base_recording(0.25);
    write_batch(&dir, &rec, 14, &["AX-1", "AX-2"]);
    // Louder accelerometers, same speed and torque (the same operating point).
    let mut loud = rec.clone();
    for c in loud
        .channels
        .iter_mut()
        .filter(|c| c.spec.name.starts_with("acc"))
    {
        for s in &mut c.samples {
            *s *= 3.0;
        }
    }
    write_one(&dir, &loud, 14, "AX-1");
    write_one(&dir, &loud, 15, "AX-2");
    let p = processor();
    let stop = AtomicBool::new(false);
    let mut lite = Store::open(&tmp.path().join("h.sqlite"))?;
    let a = monitor::run_batch(&dir, &mut lite, &*p, &opts(2), &stop, &mut |_| {})?;
    let url = server.database("same");
    let mut plant = Store::connect(&HistoryDb::parse(&url))?;
    let b = monitor::run_batch(&dir, &mut plant, &*p, &opts(2), &stop, &mut |_| {})?;
    assert_eq!((a.ok, a.alarms), (b.ok, b.alarms));
    assert_eq!(a.ok, 16);
    assert!(a.alarms >= 2, "{a:?}");
    let tables = history_tables();
    let (x, y) = (all_rows(&lite, &tables), all_rows(&plant, &tables));
    assert!(x.len() > 1000, "{} rows", x.len());
    for t in [
        "limits:",
        "alarms:",
        "alarm_items:",
        "alarm_state:",
        "order_lines:",
    ] {
        assert!(x.iter().any(|r| r.starts_with(t)), "no {t} rows");
    }
    if let Some(i) = (0..x.len().min(y.len())).find(|&i| x[i] != y[i]) {
        panic!("first difference:\nsqlite   {}\npostgres {}", x[i], y[i]);
    }
    assert_eq!(x.len(), y.len());
    Ok(())
}

#[test]
fn four_monitors_on_overlapping_folders_store_every_recording_exactly_once() {
    let Some(server) = PgServer::start() else {
        return;
    };
    let url = server.database("four");
    let tmp = tempfile::tempdir().unwrap();
    let all = tmp.path().join("all");
    std::fs::create_dir_all(&all).unwrap();
    let n = 16;
    let files = write_batch(&all, &base_recording(0.25), n, &["AX-1", "AX-2", "AX-3"]);
    // Bench folders 0..3 hold files [4b, 4b + 8): each file is in two folders (the last
    // wraps round), so every file is offered to two writers at once.
    let dirs: Vec<PathBuf> = (0..4)
        .map(|b| {
            let d = tmp.path().join(format!("bench{b}"));
            std::fs::create_dir_all(&d).unwrap();
            for k in 0..8 {
                let f = &files[(4 * b + k) % n];
                for ext in ["wav", "toml"] {
                    let src = f.with_extension(ext);
                    std::fs::copy(&src, d.join(src.file_name().unwrap())).unwrap();
                }
            }
            d
        })
        .collect();
    let children: Vec<Child> = dirs
        .iter()
        .map(|d| spawn_monitor(d, &url, &["--jobs", "1"]))
        .collect();
    for (i, c) in children.into_iter().enumerate() {
        finish(c, &format!("monitor {i}"));
    }
    assert_plant_whole(&url, n as i64);
}

#[test]
fn a_writer_killed_at_random_points_ten_times_then_a_rerun_loses_and_duplicates_nothing() {
    let Some(server) = PgServer::start() else {
        return;
    };
    let url = server.database("killed");
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rec");
    std::fs::create_dir_all(&dir).unwrap();
    let n = 40;
    write_batch(&dir, &base_recording(0.25), n, &["AX-1", "AX-2"]);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(19);
    let mut watcher: Option<postgres::Client> = None;
    let count = |w: &mut Option<postgres::Client>| -> i64 {
        // Until the first monitor has created the schema there is no table to count.
        let c = w.get_or_insert_with(|| pg(&url));
        c.query_one("SELECT COUNT(*) FROM recordings", &[])
            .map_or(0, |r| r.get(0))
    };
    let mut seen = Vec::new();
    for _ in 0..10 {
        // A random point of the batch: once 1–3 more recordings are committed, and 0–15 ms
        // later (mid-transaction, mid-analysis or between the two).
        let target = count(&mut watcher) + rng.random_range(1..=3);
        let mut c = spawn_monitor(&dir, &url, &["--jobs", "2"]);
        let start = Instant::now();
        while count(&mut watcher) < target && start.elapsed() < Duration::from_secs(60) {
            std::thread::sleep(Duration::from_millis(2));
        }
        std::thread::sleep(Duration::from_millis(rng.random_range(0..15)));
        c.kill().unwrap();
        c.wait().unwrap();
        seen.push(count(&mut watcher));
    }
    // Every kill fell mid-batch, so the rerun had something to finish.
    assert!(
        seen.iter().all(|&s| s > 0 && s < n as i64),
        "stored after each kill: {seen:?}"
    );
    finish(spawn_monitor(&dir, &url, &[]), "the rerun");
    assert_plant_whole(&url, n as i64);
}

#[test]
fn writers_reconnect_and_finish_when_the_server_restarts_mid_batch() {
    let Some(server) = PgServer::start() else {
        return;
    };
    let url = server.database("restart");
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rec");
    std::fs::create_dir_all(&dir).unwrap();
    let n = 48;
    write_batch(&dir, &base_recording(0.25), n, &["AX-1", "AX-2"]);
    let children: Vec<Child> = (0..2)
        .map(|_| spawn_monitor(&dir, &url, &["--jobs", "1"]))
        .collect();
    let start = Instant::now();
    let mut before = 0;
    while before < 3 {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no recording stored"
        );
        std::thread::sleep(Duration::from_millis(20));
        // Until a monitor has created the schema there is no table to count.
        before = pg(&url)
            .query_one("SELECT COUNT(*) FROM recordings", &[])
            .map_or(0, |r| r.get(0));
    }
    server.stop();
    std::thread::sleep(Duration::from_millis(1500));
    server.restart();
    assert!(before < n as i64, "the batch was over before the restart");
    for (i, c) in children.into_iter().enumerate() {
        finish(c, &format!("monitor {i}"));
    }
    assert_plant_whole(&url, n as i64);
}

#[test]
fn a_bench_history_imported_twice_into_postgres_is_there_once_with_the_same_rows() {
    let Some(server) = PgServer::start() else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rec");
    std::fs::create_dir_all(&dir).unwrap();
    write_batch(&dir, &base_recording(0.25), 10, &["AX-1", "AX-2"]);
    let db = tmp.path().join("bench.sqlite");
    let mut lite = Store::open(&db).unwrap();
    let p = processor();
    let stop = AtomicBool::new(false);
    monitor::run_batch(&dir, &mut lite, &*p, &opts(2), &stop, &mut |_| {}).unwrap();
    let url = server.database("imported");
    let run = || {
        let out = Command::new(env!("CARGO_BIN_EXE_axlediag"))
            .arg("import")
            .arg(&db)
            .args(["--db", &url])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    let first = run();
    assert!(
        first.contains("10 recording(s) copied, 0 already"),
        "{first}"
    );
    let second = run();
    assert!(
        second.contains("0 recording(s) copied, 10 already"),
        "{second}"
    );
    // Into an empty database the copy is the bench's history row for row (ids included).
    let plant = Store::connect(&HistoryDb::parse(&url)).unwrap();
    let tables = history_tables();
    assert_eq!(all_rows(&plant, &tables), all_rows(&lite, &tables));
    // The plant's monitor then finds every file stored.
    let s = {
        let mut plant = plant;
        monitor::run_batch(&dir, &mut plant, &*p, &opts(1), &stop, &mut |_| {}).unwrap()
    };
    assert_eq!((s.ok, s.already_stored), (0, 10));
}

/// Collects every message on `topic` for a persistent session `id` (QoS 1): what the broker
/// queued while the subscriber was away arrives when it connects.
fn subscribe(port: u16, id: &str, topic: &str) -> std::sync::mpsc::Receiver<(String, Vec<u8>)> {
    let mut o = rumqttc::MqttOptions::new(id, "127.0.0.1", port);
    o.set_clean_session(false);
    let (client, mut conn) = rumqttc::Client::new(o, 100);
    client.subscribe(topic, rumqttc::QoS::AtLeastOnce).unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _client = client;
        for e in conn.iter() {
            match e {
                Ok(rumqttc::Event::Incoming(rumqttc::Packet::Publish(p))) => {
                    if tx.send((p.topic.clone(), p.payload.to_vec())).is_err() {
                        return;
                    }
                }
                Ok(_) => {}
                Err(_) => std::thread::sleep(Duration::from_millis(50)),
            }
        }
    });
    rx
}

#[test]
fn monitor_publishes_each_recording_and_alarm_and_catches_up_after_the_broker_was_down() {
    let Some(mut broker) = crate::servers::MqttBroker::start() else {
        return;
    };
    let port = broker.port();
    // A subscriber's session, kept by the broker across its restart: subscribed, then away.
    {
        let mut o = rumqttc::MqttOptions::new("plant-quality", "127.0.0.1", port);
        o.set_clean_session(false);
        let (client, mut conn) = rumqttc::Client::new(o, 10);
        client
            .subscribe("plant/line1/#", rumqttc::QoS::AtLeastOnce)
            .unwrap();
        for e in conn.iter() {
            match e.unwrap() {
                rumqttc::Event::Incoming(rumqttc::Packet::SubAck(_)) => {
                    client.disconnect().unwrap()
                }
                rumqttc::Event::Outgoing(rumqttc::Outgoing::Disconnect) => break,
                _ => {}
            }
        }
    }
    broker.stop();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rec");
    std::fs::create_dir_all(&dir).unwrap();
    let rec = base_recording(0.25);
    write_batch(&dir, &rec, 7, &["AX-7"]);
    let mut loud = rec.clone();
    for c in loud
        .channels
        .iter_mut()
        .filter(|c| c.spec.name.starts_with("acc"))
    {
        for s in &mut c.samples {
            *s *= 3.0;
        }
    }
    write_one(&dir, &loud, 7, "AX-7");
    let db = tmp.path().join("h.sqlite");
    let mqtt = format!("mqtt://127.0.0.1:{port}/plant/line1");
    let child = Command::new(env!("CARGO_BIN_EXE_axlediag"))
        .arg("monitor")
        .arg(&dir)
        .arg("--db")
        .arg(&db)
        .args(["--settle-s", "0", "--analysis-only", "--jobs", "1"])
        .args(["--mqtt", &mqtt, "--bench", "bench-3"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Everything stored while the broker is away; then it comes back.
    crate::monitor::wait_for("all 8 recordings stored", || {
        crate::monitor::stored(&db) == 8
    });
    broker.restart();
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(4), "alarms: {err}");
    assert_eq!(err.matches("unreachable").count(), 1, "{err}");
    assert!(err.contains("reachable again"), "{err}");
    let rx = subscribe(port, "plant-quality", "plant/line1/#");
    let mut got = Vec::new();
    let start = Instant::now();
    // 8 recordings and the loud one's alarms (one per indicator family: vibration level,
    // mesh amplitude, envelope).
    while got.len() < 11 && start.elapsed() < Duration::from_secs(20) {
        if let Ok(m) = rx.recv_timeout(Duration::from_millis(100)) {
            got.push(m);
        }
    }
    let recordings: Vec<serde_json::Value> = got
        .iter()
        .filter(|(t, _)| t == "plant/line1/bench-3/recording")
        .map(|(_, p)| serde_json::from_slice(p).unwrap())
        .collect();
    let alarms: Vec<serde_json::Value> = got
        .iter()
        .filter(|(t, _)| t == "plant/line1/bench-3/alarm")
        .map(|(_, p)| serde_json::from_slice(p).unwrap())
        .collect();
    assert_eq!((recordings.len(), alarms.len()), (8, 3), "{got:?}");
    for r in &recordings {
        assert_eq!(r["bench"], "bench-3");
        assert_eq!(r["axle"], "AX-7");
        assert_eq!(r["status"], "ok");
        let speed = r["operating_point"]["speed_rpm"].as_f64().unwrap();
        assert!((speed - 2304.0).abs() < 50.0, "{r}");
    }
    // In the order stored: the loud one last, with its alarm inside and on its own.
    assert_eq!(recordings[7]["alarms"].as_array().unwrap().len(), 3);
    assert!(
        recordings[..7]
            .iter()
            .all(|r| r["alarms"].as_array().unwrap().is_empty())
    );
    for a in &alarms {
        assert_eq!(
            (&a["kind"], &a["axle"], &a["bench"]),
            (&"limit".into(), &"AX-7".into(), &"bench-3".into())
        );
    }
    // Results, never samples: each message is small.
    assert!(
        got.iter().all(|(_, p)| p.len() < 8192),
        "a message of {} bytes",
        got.iter().map(|(_, p)| p.len()).max().unwrap_or(0)
    );
}
