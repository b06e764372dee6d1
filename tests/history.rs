//! The history never drops a recording: a full disk stops the batch without marking anything
//! failed, a file that vanishes or changes while it is read is read again when it is back, an
//! unreadable file is reported and counted, a watched file is read once it is complete (a CSV's
//! last line, a sidecar that comes late), and monitors creating one new history at once all start.

use axlediag::Store;
use axlediag::monitor::{self, Event, Job, Processor};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use crate::monitor::{
    base_recording, count, opts, processor, spawn_monitor, stored, wait_for, write_batch,
};

/// A tmpfs of `size` mounted at `at`, unmounted on drop; `None` (with the reason printed) where
/// mounting is not allowed (not root, or a container without the capability).
struct SmallDisk(PathBuf);

impl SmallDisk {
    fn mount(at: &Path, size: &str) -> Option<SmallDisk> {
        std::fs::create_dir_all(at).unwrap();
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(at)
            .output()
            .is_ok_and(|o| o.status.success());
        if !ok {
            println!("skipped: cannot mount a small tmpfs here (needs root and mount rights)");
            return None;
        }
        Some(SmallDisk(at.to_path_buf()))
    }

    fn grow(&self, size: &str) {
        let st = Command::new("mount")
            .args(["-o", &format!("remount,size={size}")])
            .arg(&self.0)
            .status()
            .unwrap();
        assert!(st.success(), "remounting {} at {size}", self.0.display());
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

/// `SELECT path, meshing_cycles_total` of every ok recording, by time.
fn totals(db: &Path) -> Vec<(String, f64)> {
    let c = rusqlite::Connection::open(db).unwrap();
    let mut st = c
        .prepare(
            "SELECT path, meshing_cycles_total FROM recordings WHERE status = 'ok'
             ORDER BY recorded_at_unix_s",
        )
        .unwrap();
    st.query_map([], |r| Ok((r.get::<_, String>(0)?, r.get::<_, f64>(1)?)))
        .unwrap()
        .map(|r| r.unwrap())
        .collect()
}

#[test]
fn a_full_disk_stops_the_batch_marks_nothing_failed_and_a_rerun_stores_the_rest() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rec");
    std::fs::create_dir_all(&dir).unwrap();
    let n = 12;
    write_batch(&dir, &base_recording(0.5), n, &["AX-1"]);
    // The same batch into a history with room: the meshing cycles every row must end up with.
    let roomy = tmp.path().join("roomy.sqlite");
    let out = spawn_monitor(&dir, &roomy, &["--settle-s", "0", "--analysis-only"])
        .wait_with_output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    let want = totals(&roomy);
    assert_eq!(want.len(), n);

    let Some(disk) = SmallDisk::mount(&tmp.path().join("disk"), "160k") else {
        return;
    };
    let db = disk.0.join("h.sqlite");
    let out = spawn_monitor(
        &dir,
        &db,
        &["--settle-s", "0", "--jobs", "1", "--analysis-only"],
    )
    .wait_with_output()
    .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("database or disk is full") && err.contains("nothing of this recording"),
        "{err}"
    );
    assert!(
        !err.contains("FAILED"),
        "no file is blamed for the disk: {err}"
    );
    let before = stored(&db);
    assert!(before < n as i64, "the disk was not full ({before} stored)");
    assert_eq!(
        count(
            &db,
            "SELECT COUNT(*) FROM recordings WHERE status = 'failed'"
        ),
        0
    );
    // With room again, a rerun stores the rest, with the same meshing cycles as the roomy run.
    disk.grow("20m");
    let out = spawn_monitor(&dir, &db, &["--settle-s", "0", "--analysis-only"])
        .wait_with_output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert_eq!(out.status.code(), Some(0), "{text}");
    assert!(text.contains(&format!("{before} already stored")), "{text}");
    let got = totals(&db);
    assert_eq!(got.len(), n);
    for ((p, a), (q, b)) in got.iter().zip(&want) {
        assert_eq!(p, q);
        assert!((a - b).abs() <= 1e-9 * b, "{p}: {a} vs {b}");
    }
}

/// The analysis processor, with `before_read` run on the job's file first (as another process
/// could, between the monitor's hash and its read).
fn meddling(before_read: impl Fn(&Path) + Send + Sync + 'static) -> Box<Processor> {
    let inner = processor();
    Box::new(move |job: &Job| {
        before_read(job.path);
        inner(job)
    })
}

fn run(dir: &Path, store: &mut Store, p: &Processor) -> (monitor::BatchSummary, Vec<Event>) {
    let stop = AtomicBool::new(false);
    let mut events = Vec::new();
    let mut o = opts(1);
    // Bounds the batch's wait for a file that is gone for good.
    o.settle.stale = Duration::from_millis(300);
    let s = monitor::run_batch(dir, store, p, &o, &stop, &mut |e| events.push(e.clone())).unwrap();
    (s, events)
}

#[test]
fn a_sidecar_removed_between_hash_and_read_is_read_again_and_stored_under_what_was_read() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rec");
    std::fs::create_dir_all(&dir).unwrap();
    let files = write_batch(&dir, &base_recording(0.5), 3, &["AX-1"]);
    let side = files[1].with_extension("toml");
    let kept = tmp.path().join("kept.toml");
    let db = tmp.path().join("h.sqlite");
    let mut store = Store::open(&db).unwrap();
    let (victim, parked) = (side.clone(), kept.clone());
    let p = meddling(move |path| {
        if path.with_extension("toml") == victim && victim.exists() {
            std::fs::rename(&victim, &parked).unwrap();
        }
    });
    let (s, events) = run(&dir, &mut store, &*p);
    // The first read saw the sidecar vanish: nothing stored; the batch read the file again as it
    // now is (no sidecar: the assumed layout) and stored it under the hash of those bytes.
    assert_eq!((s.ok, s.failed, s.changed), (3, 0, 1), "{s:?}");
    assert!(
        events
            .iter()
            .any(|e| matches!(e, Event::Changed { path, .. } if *path == files[1])),
        "{events:?}"
    );
    let row = |sql: &str| -> (String, String) {
        let c = rusqlite::Connection::open(&db).unwrap();
        c.query_row(sql, [], |r| Ok((r.get(0)?, r.get(1)?)))
            .unwrap()
    };
    let (layout, hash) =
        row("SELECT layout, content_hash FROM recordings WHERE path LIKE '%AX-1_0001.wav'");
    assert_eq!(layout, "assumed_paper_bench");
    assert_eq!(hash, monitor::scan::content_hash(&files[1], None).unwrap());
    // The sidecar is back: that is other content, stored once more, with the sidecar's layout.
    std::fs::rename(&kept, &side).unwrap();
    let (s, _) = run(&dir, &mut store, &*processor());
    assert_eq!((s.ok, s.already_stored, s.changed), (1, 2, 0), "{s:?}");
    let (layout, hash) = row(
        "SELECT layout, content_hash FROM recordings WHERE path LIKE '%AX-1_0001.wav' ORDER BY id DESC",
    );
    assert_eq!(layout, "sidecar");
    assert_eq!(
        hash,
        monitor::scan::content_hash(&files[1], Some(&side)).unwrap()
    );
}

#[test]
fn a_file_that_vanishes_mid_run_is_not_stored_failed_and_is_stored_when_it_returns() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rec");
    std::fs::create_dir_all(&dir).unwrap();
    let files = write_batch(&dir, &base_recording(0.5), 3, &["AX-1"]);
    let away = tmp.path().join("away.wav");
    let (victim, parked) = (files[2].clone(), away.clone());
    let p = meddling(move |path| {
        if path == victim {
            std::fs::rename(&victim, &parked).unwrap();
        }
    });
    let db = tmp.path().join("h.sqlite");
    let mut store = Store::open(&db).unwrap();
    let (s, _) = run(&dir, &mut store, &*p);
    assert_eq!((s.ok, s.failed, s.changed), (2, 0, 1), "{s:?}");
    assert_eq!(count(&db, "SELECT COUNT(*) FROM recordings"), 2);
    std::fs::rename(&away, &files[2]).unwrap();
    let (s, _) = run(&dir, &mut store, &*processor());
    assert_eq!((s.ok, s.already_stored, s.failed), (1, 2, 0), "{s:?}");
}

/// Runs the binary as user `nobody` (when this test runs as root, which reads any file) or as
/// the user it is; `None` when neither can make a file unreadable.
fn monitor_as_unprivileged(dir: &Path, db: &Path) -> Option<std::process::Output> {
    let bin = env!("CARGO_BIN_EXE_axlediag");
    // SAFETY: geteuid has no preconditions.
    let root = unsafe { libc::geteuid() } == 0;
    let mut cmd = if root {
        let mut c = Command::new("setpriv");
        c.args(["--reuid=65534", "--regid=65534", "--clear-groups", bin]);
        c
    } else {
        Command::new(bin)
    };
    let out = cmd
        .arg("monitor")
        .arg(dir)
        .arg("--db")
        .arg(db)
        .args(["--settle-s", "0", "--analysis-only"])
        .output();
    match out {
        Ok(o) if !String::from_utf8_lossy(&o.stderr).contains("setpriv:") => Some(o),
        _ => {
            println!("skipped: cannot run the binary as an unprivileged user (setpriv)");
            None
        }
    }
}

#[test]
fn an_unreadable_recording_or_sidecar_is_reported_counted_and_the_exit_code_says_so() {
    use std::os::unix::fs::PermissionsExt;
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rec");
    std::fs::create_dir_all(&dir).unwrap();
    let files = write_batch(&dir, &base_recording(0.5), 3, &["AX-1"]);
    for d in [tmp.path(), dir.as_path()] {
        std::fs::set_permissions(d, std::fs::Permissions::from_mode(0o777)).unwrap();
    }
    let no_read = std::fs::Permissions::from_mode(0o000);
    std::fs::set_permissions(&files[0], no_read.clone()).unwrap();
    std::fs::set_permissions(files[2].with_extension("toml"), no_read).unwrap();
    let db = tmp.path().join("h.sqlite");
    let Some(out) = monitor_as_unprivileged(&dir, &db) else {
        return;
    };
    let (text, err) = (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    );
    assert_eq!(out.status.code(), Some(1), "{text}{err}");
    assert!(
        text.contains("3 recording(s) seen") && text.contains("1 stored ok"),
        "{text}"
    );
    assert!(text.contains("2 unreadable (not stored)"), "{text}");
    assert!(
        err.contains("UNREADABLE") && err.contains("AX-1_0000.wav") && err.contains("denied"),
        "{err}"
    );
    // The unreadable sidecar is named, not the recording beside it.
    assert!(err.contains("AX-1_0002.toml"), "{err}");
    assert_eq!(count(&db, "SELECT COUNT(*) FROM recordings"), 1);
}

/// Lets a watching monitor look once more, stops it with Ctrl-C and returns its stderr; it must
/// end cleanly.
fn stop_watch(child: std::process::Child) -> String {
    std::thread::sleep(Duration::from_millis(500));
    // SAFETY: sending SIGINT to our own child process.
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGINT);
    }
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(0), "{err}");
    err
}

#[test]
fn watching_a_csv_whose_writer_pauses_is_stored_once_when_its_last_line_is_done() {
    let tmp = tempfile::tempdir().unwrap();
    let (src, dir) = (tmp.path().join("src"), tmp.path().join("rec"));
    std::fs::create_dir_all(&src).unwrap();
    std::fs::create_dir_all(&dir).unwrap();
    let rec = base_recording(0.5);
    let full = src.join("AX-1_0000.csv");
    axlediag::ingest::write_csv(&full, &rec, true).unwrap();
    let bytes = std::fs::read(&full).unwrap();
    let target = dir.join("AX-1_0000.csv");
    rec.channel_map().write_sidecar(&target).unwrap();
    // The writer stops in the middle of a line, for many settle times.
    let cut = bytes.len() / 2;
    let cut = cut + bytes[cut..].iter().position(|&b| b == b',').unwrap();
    std::fs::write(&target, &bytes[..cut]).unwrap();
    let db = tmp.path().join("h.sqlite");
    let child = spawn_monitor(
        &dir,
        &db,
        &[
            "--watch",
            "--settle-s",
            "0.2",
            "--poll-s",
            "0.05",
            "--stale-s",
            "600",
            "--analysis-only",
        ],
    );
    std::thread::sleep(Duration::from_millis(1500));
    assert_eq!(stored(&db), 0, "a CSV cut mid-line is not read");
    std::fs::write(&target, &bytes).unwrap();
    wait_for("the finished CSV", || stored(&db) == 1);
    let err = stop_watch(child);
    assert!(err.contains("incomplete CSV"), "{err}");
    assert_eq!(
        count(&db, "SELECT COUNT(*) FROM recordings WHERE status = 'ok'"),
        1
    );
    assert_eq!(count(&db, "SELECT COUNT(*) FROM recordings"), 1);
}

#[test]
fn watching_a_wav_whose_sidecar_comes_late_is_stored_once_with_the_sidecars_layout() {
    let tmp = tempfile::tempdir().unwrap();
    let (src, dir) = (tmp.path().join("src"), tmp.path().join("rec"));
    std::fs::create_dir_all(&src).unwrap();
    std::fs::create_dir_all(&dir).unwrap();
    let files = write_batch(&src, &base_recording(0.5), 1, &["AX-1"]);
    let wav = dir.join(files[0].file_name().unwrap());
    std::fs::copy(&files[0], &wav).unwrap();
    let db = tmp.path().join("h.sqlite");
    let child = spawn_monitor(
        &dir,
        &db,
        &[
            "--watch",
            "--settle-s",
            "0.2",
            "--poll-s",
            "0.05",
            "--stale-s",
            "600",
            "--analysis-only",
        ],
    );
    // The sidecar arrives after 10 settle times.
    std::thread::sleep(Duration::from_millis(2000));
    assert_eq!(stored(&db), 0, "a WAV without its sidecar waits for it");
    std::fs::copy(files[0].with_extension("toml"), wav.with_extension("toml")).unwrap();
    wait_for("the WAV with its sidecar", || stored(&db) == 1);
    let err = stop_watch(child);
    assert!(err.contains("no sidecar AX-1_0000.toml yet"), "{err}");
    assert_eq!(count(&db, "SELECT COUNT(*) FROM recordings"), 1);
    assert_eq!(
        count(
            &db,
            "SELECT COUNT(*) FROM recordings WHERE layout = 'sidecar' AND status = 'ok'"
        ),
        1
    );
}

#[test]
fn four_monitors_creating_one_new_history_at_once_all_start_and_store_each_file_once() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rec");
    std::fs::create_dir_all(&dir).unwrap();
    let n = 4;
    write_batch(&dir, &base_recording(0.25), n, &["AX-1"]);
    for attempt in 0..6 {
        let db = tmp.path().join(format!("h{attempt}.sqlite"));
        let children: Vec<_> = (0..4)
            .map(|_| spawn_monitor(&dir, &db, &["--settle-s", "0", "--analysis-only"]))
            .collect();
        for c in children {
            let out = c.wait_with_output().unwrap();
            let err = String::from_utf8_lossy(&out.stderr).into_owned();
            assert_eq!(out.status.code(), Some(0), "attempt {attempt}: {err}");
        }
        assert_eq!(count(&db, "SELECT COUNT(*) FROM recordings"), n as i64);
    }
}

#[test]
fn monitor_logs_what_the_reader_noticed_about_a_file() {
    // A sidecar whose accelerometer states no sensitivity: read as recorded, and said so.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rec");
    std::fs::create_dir_all(&dir).unwrap();
    let files = write_batch(&dir, &base_recording(0.5), 1, &["AX-1"]);
    let side = files[0].with_extension("toml");
    let text = std::fs::read_to_string(&side).unwrap();
    let first = text.find("sensitivity = ").expect("a sensitivity line");
    let end = first + text[first..].find('\n').unwrap() + 1;
    std::fs::write(&side, format!("{}{}", &text[..first], &text[end..])).unwrap();
    let db = tmp.path().join("h.sqlite");
    let out = spawn_monitor(&dir, &db, &["--settle-s", "0", "--analysis-only"])
        .wait_with_output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(
        err.contains("warning:") && err.contains("AX-1_0000.wav") && err.contains("no sensitivity"),
        "{err}"
    );
}
