//! Hostile and careless files: names from data never escape or collide as file names, every CSV output
//! reads back column-true and defuses spreadsheet formulas, sidecars and recordings that are not
//! regular files are errors (never a hang or a silently assumed layout), sample-rate statements
//! are checked against each other, and WAV pad bytes and partial last frames are read.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use axlediag::error::IngestError;
use axlediag::{Error, ReadOptions, read_recording};

use crate::common::{axlediag, text};

/// Channel names of the hostile corpus, by the synthesized bench channel they replace. The four
/// microphones become accelerometers, so that seven channels get spectrum plots.
const HOSTILE: [(&str, &str); 11] = [
    ("acc_pinion", "../../../../../ESCAPED"),
    ("acc_ring", "acc.pinion"),
    ("acc_diff", "acc_pinion"),
    ("mic_front", "/abs"),
    ("mic_rear", "a/b"),
    ("mic_left", ".."),
    ("mic_right", "nul\0byte"),
    ("torque_in", "CON"),
    ("torque_out_left", "=HYPERLINK(\"http://x\"),\"q\"\nnext"),
    ("torque_out_right", "+ünï©ødé @ 1,5"),
    ("tacho", "."),
];

/// A 300-byte name (over the 255-byte file-name limit), for one more channel.
fn long_name() -> String {
    "é".repeat(150)
}

/// `axlediag synth` of a 2 s recording `<dir>/<stem>.wav` with its sidecar.
fn synth(dir: &Path, stem: &str) -> PathBuf {
    let wav = dir.join(format!("{stem}.wav"));
    let o = axlediag(
        &[
            "synth",
            "--duration-s",
            "2",
            "--out",
            wav.to_str().expect("UTF-8 path"),
        ],
        &crate::common::root(),
    );
    assert!(o.status.success(), "{}", text(&o));
    wav
}

/// Rewrites the sidecar of `wav`: channel names (and the microphones' kind) as in [`HOSTILE`],
/// the long name on `acc_ring` instead of `acc.pinion` when `long` is set.
fn hostile_sidecar(wav: &Path, long: bool) {
    let side = wav.with_extension("toml");
    let mut doc: toml::Table = std::fs::read_to_string(&side)
        .expect("sidecar")
        .parse()
        .expect("TOML");
    let channels = doc
        .get_mut("channel")
        .and_then(|c| c.as_array_mut())
        .expect("[[channel]]");
    for c in channels {
        let t = c.as_table_mut().expect("table");
        let old = t["name"].as_str().expect("name").to_string();
        let (_, new) = HOSTILE.iter().find(|(o, _)| *o == old).expect("known");
        let new = if long && old == "acc_ring" {
            long_name()
        } else {
            (*new).to_string()
        };
        t.insert("name".into(), toml::Value::String(new));
        if old.starts_with("mic_") {
            t.insert("kind".into(), "acceleration".into());
        }
    }
    std::fs::write(&side, toml::to_string(&doc).expect("TOML out")).expect("write sidecar");
}

/// The hostile names as the recording carries them.
fn hostile_names(long: bool) -> Vec<String> {
    HOSTILE
        .iter()
        .map(|(old, new)| {
            if long && *old == "acc_ring" {
                long_name()
            } else {
                (*new).to_string()
            }
        })
        .collect()
}

/// A CSV cell as the outputs write text: a formula lead gets `'`.
fn neutral(s: &str) -> String {
    let lead = s
        .chars()
        .next()
        .is_some_and(|c| matches!(c, '=' | '+' | '-' | '@' | '\t' | '\r'));
    if lead && s.trim().parse::<f64>().is_err() {
        format!("'{s}")
    } else {
        s.to_string()
    }
}

/// Every record of a CSV file, read by the csv crate with the header's width enforced.
fn read_csv(path: &Path) -> Vec<Vec<String>> {
    let mut r = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(false)
        .from_path(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let rows: Vec<Vec<String>> = r
        .records()
        .map(|rec| {
            rec.unwrap_or_else(|e| panic!("{}: not column-true: {e}", path.display()))
                .iter()
                .map(str::to_string)
                .collect()
        })
        .collect();
    assert!(rows.len() >= 2, "{}: header and rows", path.display());
    for (i, row) in rows.iter().enumerate() {
        for cell in row {
            assert!(
                neutral(cell) == *cell,
                "{} row {i}: formula-leading text cell {cell:?}",
                path.display()
            );
        }
    }
    rows
}

/// The column `name` of a CSV read by [`read_csv`].
fn column<'a>(rows: &'a [Vec<String>], name: &str) -> Vec<&'a str> {
    let i = rows[0]
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name}: {:?}", rows[0]));
    rows[1..].iter().map(|r| r[i].as_str()).collect()
}

/// Every file under `dir`, recursively.
fn files_under(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p);
            }
        }
    }
    out
}

#[test]
fn hostile_channel_names_write_every_plot_inside_out_under_its_own_name() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in");
    std::fs::create_dir_all(&input).unwrap();
    let wav = synth(&input, "run");
    hostile_sidecar(&wav, false);
    let out = dir.path().join("deep/out");
    let o = axlediag(
        &[
            "analyze",
            wav.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    // Nothing outside --out: the input folder holds only its two inputs (and synth's truth),
    // no ESCAPED.* anywhere up the tree.
    let inputs: BTreeSet<PathBuf> = files_under(&input).into_iter().collect();
    assert_eq!(inputs.len(), 3, "{inputs:?}");
    let outside: Vec<PathBuf> = files_under(dir.path())
        .into_iter()
        .filter(|p| !p.starts_with(&out) && !p.starts_with(&input))
        .collect();
    assert!(outside.is_empty(), "written outside --out: {outside:?}");
    for a in out.ancestors() {
        for ext in ["svg", "png"] {
            assert!(
                !a.join(format!("ESCAPED.{ext}")).exists(),
                "{}",
                a.display()
            );
        }
    }
    // Seven accelerometers, seven spectrum plots and seven order-spectrum plots, all distinct.
    let names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    let spectra: BTreeSet<&String> = names
        .iter()
        .filter(|n| n.starts_with("spectrum_") && n.ends_with(".svg"))
        .collect();
    assert_eq!(spectra.len(), 7, "{names:?}");
    let orders = names
        .iter()
        .filter(|n| n.starts_with("order_spectrum_") && n.ends_with(".png"))
        .count();
    assert_eq!(orders, 7, "{names:?}");
    assert!(names.contains(&"spectrum_acc_pinion.svg".to_string()));
    assert!(names.contains(&"spectrum_acc_pinion_2.svg".to_string()));
    // features.json says which file holds which renamed channel; each file exists.
    let f: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("features.json")).unwrap()).unwrap();
    let renamed = f["renamed_files"].as_array().expect("renamed_files");
    let renamed_names: BTreeSet<&str> = renamed.iter().filter_map(|r| r["name"].as_str()).collect();
    for n in [
        "../../../../../ESCAPED",
        "acc_pinion",
        "/abs",
        "a/b",
        "..",
        "nul\0byte",
    ] {
        assert!(renamed_names.contains(n), "{n:?} not in {renamed:?}");
    }
    for r in renamed {
        let file = r["file"].as_str().unwrap();
        assert!(out.join(format!("{file}.svg")).is_file(), "{file}");
    }
    assert!(
        text(&o).contains("spectrum_acc_pinion_2"),
        "the run says where the renamed channel went: {}",
        text(&o)
    );
}

#[test]
fn nul_and_300_byte_channel_names_work_in_analyze() {
    let dir = tempfile::tempdir().unwrap();
    let wav = synth(dir.path(), "long");
    hostile_sidecar(&wav, true);
    let o = axlediag(
        &["analyze", wav.to_str().unwrap(), "--out", "out"],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    for p in files_under(&dir.path().join("out")) {
        let n = p.file_name().unwrap().len();
        assert!(n <= 255, "{} is {n} bytes", p.display());
    }
    let rows = read_csv(&dir.path().join("out/orders.csv"));
    assert!(column(&rows, "channel").contains(&long_name().as_str()));
    assert!(column(&rows, "channel").contains(&"nul\0byte"));
}

#[test]
fn analyze_csv_outputs_read_back_column_true_with_hostile_names() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in");
    std::fs::create_dir_all(&input).unwrap();
    let wav = synth(&input, "=cmd|' ,\"x\"");
    hostile_sidecar(&wav, false);
    let o = axlediag(
        &["analyze", input.to_str().unwrap(), "--out", "out"],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let out = dir.path().join("out");
    let names = hostile_names(false);
    let expected: BTreeSet<String> = names.iter().map(|n| neutral(n)).collect();
    // summary.csv: one row per accelerometer, the file and layout cells whole.
    let summary = read_csv(&out.join("summary.csv"));
    assert_eq!(summary.len(), 1 + 7, "{summary:?}");
    for f in column(&summary, "file") {
        assert_eq!(f, "'=cmd|' ,\"x\".wav");
    }
    for l in column(&summary, "layout") {
        assert!(l.starts_with("sidecar ") && l.ends_with(".toml"), "{l}");
    }
    let acc: BTreeSet<String> = column(&summary, "channel")
        .into_iter()
        .map(str::to_string)
        .collect();
    assert_eq!(acc.len(), 7);
    assert!(acc.is_subset(&expected), "{acc:?}");
    // The recording's folder: its stem made safe.
    let folders: Vec<PathBuf> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_dir())
        .collect();
    assert_eq!(folders.len(), 1, "{folders:?}");
    let rec = &folders[0];
    // orders.csv: every channel name whole, in the channel column.
    let orders = read_csv(&rec.join("orders.csv"));
    let chans: BTreeSet<String> = column(&orders, "channel")
        .into_iter()
        .map(str::to_string)
        .collect();
    assert!(chans.len() >= 7 && chans.is_subset(&expected), "{chans:?}");
    // spectrum.csv: one column per spectrum, each headed by its channel.
    let spectrum = read_csv(&rec.join("spectrum.csv"));
    for h in &spectrum[0][1..] {
        assert!(
            expected
                .iter()
                .any(|n| h.starts_with(&format!("{n} [")) || h.starts_with(&format!("'{n} ["))),
            "{h:?}"
        );
    }
    // blocks.csv: 10 lead columns and 11 per channel, a channel's name whole in its headers.
    let blocks = read_csv(&rec.join("blocks.csv"));
    assert_eq!((blocks[0].len() - 10) % 11, 0, "{:?}", blocks[0]);
    assert!(
        blocks[0]
            .iter()
            .any(|h| h.starts_with("'=HYPERLINK(\"http://x\"),\"q\"\nnext_rms")),
        "{:?}",
        blocks[0]
    );
}

#[test]
fn trend_csvs_read_back_column_true_and_serials_get_their_own_folders() -> axlediag::Result<()> {
    use axlediag::Store;
    use axlediag::ingest::{WavSampleFormat, write_wav};
    use axlediag::monitor::{self, MonitorOptions, SettleOptions, analysis_processor};
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rec");
    std::fs::create_dir_all(&dir).unwrap();
    let model = crate::common::paper_model();
    let housing = axlediag::Housing::load(&crate::common::root().join("models/housing-9x43.toml"))?;
    let cfg = axlediag::SynthConfig {
        duration_s: 0.5,
        ..axlediag::SynthConfig::default()
    };
    let base = axlediag::synthesize(&model, &housing, None, &cfg)?.recording;
    let serials = [
        "AX.9",
        "AX_9",
        "../../../../ESCAPED",
        "=cmd|' /C calc'!A0",
        "a,b\"c\nd",
    ];
    for (i, s) in serials.iter().enumerate() {
        let mut r = base.clone();
        r.channels[0].samples[i] += 0.01 * (i as f64 + 1.0);
        r.axle_serial = Some((*s).to_string());
        let path = dir.join(format!("run_{i}.wav"));
        write_wav(&path, &r, WavSampleFormat::Pcm16)?;
        r.channel_map().write_sidecar(&path)?;
    }
    let db = tmp.path().join("h.sqlite");
    let mut store = Store::open(&db)?;
    let p = analysis_processor(
        axlediag::FeatureOptions::new(axlediag::Kinematics::paper()),
        axlediag::BlockOptions::default(),
        Default::default(),
    );
    let opts = MonitorOptions {
        jobs: 1,
        settle: SettleOptions {
            settle: Duration::ZERO,
            ..SettleOptions::default()
        },
        ..MonitorOptions::default()
    };
    let stop = std::sync::atomic::AtomicBool::new(false);
    let s = monitor::run_batch(&dir, &mut store, &*p, &opts, &stop, &mut |_| {})?;
    assert_eq!(s.ok, serials.len(), "{s:?}");
    let out = tmp.path().join("trend");
    let r = monitor::trend::write_trend(&store, None, &out)?;
    // Five serials, five folders, all inside out; AX.9 and AX_9 apart.
    let folders: BTreeSet<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap())
        .filter(|e| e.path().is_dir())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(folders.len(), serials.len(), "{folders:?}");
    assert!(
        folders.contains("AX_9") && folders.contains("AX_9_2"),
        "{folders:?}"
    );
    let outside: Vec<PathBuf> = files_under(tmp.path())
        .into_iter()
        .filter(|p| !p.starts_with(&out) && !p.starts_with(&dir) && !p.starts_with(&db))
        .filter(|p| !p.to_string_lossy().contains("h.sqlite"))
        .collect();
    assert!(outside.is_empty(), "{outside:?}");
    assert!(!r.renamed.is_empty());
    for f in &r.renamed {
        assert!(out.join(&f.file).is_dir(), "{f:?}");
    }
    let expected: BTreeSet<String> = serials.iter().map(|s| neutral(s)).collect();
    let trend = read_csv(&out.join("trend.csv"));
    let got: BTreeSet<String> = column(&trend, "serial")
        .into_iter()
        .map(str::to_string)
        .collect();
    assert_eq!(got, expected);
    for name in ["alarms.csv", "limits.csv"] {
        let path = out.join(name);
        let mut rd = csv::ReaderBuilder::new()
            .flexible(false)
            .from_path(&path)
            .unwrap();
        for rec in rd.records() {
            let rec = rec.unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(expected.contains(&rec[0]), "{name}: {rec:?}");
        }
    }
    Ok(())
}

#[test]
fn diagnose_csv_reads_back_column_true_with_a_hostile_file_name_and_channel_names() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in");
    std::fs::create_dir_all(&input).unwrap();
    let stem = "=HYPERLINK(\"x\"),y";
    let data = crate::common::root().join("data");
    std::fs::copy(
        data.join("light_2304rpm_76nm_dcf.wav"),
        input.join(format!("{stem}.wav")),
    )
    .unwrap();
    // The microphones (not read by the diagnosis) get a NUL name and a 300-byte name.
    let side = std::fs::read_to_string(data.join("light_2304rpm_76nm_dcf.toml")).unwrap();
    let side = side
        .replace("\"mic_front\"", "\"nul\\u0000byte\"")
        .replace("\"mic_rear\"", &format!("\"{}\"", long_name()));
    std::fs::write(input.join(format!("{stem}.toml")), side).unwrap();
    let cache = crate::diagnose::shared_cache().display().to_string();
    let out = dir.path().join("res");
    let o = axlediag(
        &[
            "diagnose",
            input.to_str().unwrap(),
            "--cache",
            &cache,
            "--out",
            out.to_str().unwrap(),
        ],
        &crate::common::root(),
    );
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let rows = read_csv(&out.join("diagnoses.csv"));
    assert_eq!(column(&rows, "file"), [neutral(&format!("{stem}.wav"))]);
    assert_eq!(column(&rows, "status"), ["ok"]);
    let outside: Vec<PathBuf> = files_under(dir.path())
        .into_iter()
        .filter(|p| !p.starts_with(&out) && !p.starts_with(&input))
        .collect();
    assert!(outside.is_empty(), "{outside:?}");
}

// ---------------------------------------------------------------- non-regular files

/// Runs the binary with `args` in `cwd`; kills it after `limit` (a hang) and says so.
fn run_bounded(args: &[&str], cwd: &Path, limit: Duration) -> Option<Output> {
    let mut child = Command::new(env!("CARGO_BIN_EXE_axlediag"))
        .args(args)
        .current_dir(cwd)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("binary runs");
    let start = Instant::now();
    loop {
        if child.try_wait().expect("wait").is_some() {
            return Some(child.wait_with_output().expect("output"));
        }
        if start.elapsed() > limit {
            child.kill().expect("kill");
            child.wait().expect("reap");
            return None;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[cfg(unix)]
fn mkfifo(path: &Path) {
    let st = Command::new("mkfifo").arg(path).status().expect("mkfifo");
    assert!(st.success());
}

#[cfg(unix)]
#[test]
fn a_fifo_named_wav_is_refused_and_a_folder_scan_skips_it_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in");
    std::fs::create_dir_all(&input).unwrap();
    mkfifo(&input.join("pipe.wav"));
    let fifo = input.join("pipe.wav");
    let o = run_bounded(
        &[
            "analyze",
            fifo.to_str().unwrap(),
            "--no-plots",
            "--out",
            "o1",
        ],
        dir.path(),
        Duration::from_secs(20),
    )
    .expect("analyze of a FIFO must not hang");
    let t = text(&o);
    assert_eq!(o.status.code(), Some(2), "{t}");
    assert!(
        t.contains("pipe.wav") && t.contains("FIFO") && t.contains("expected a regular file"),
        "{t}"
    );
    let e = read_recording(&fifo, &ReadOptions::default()).expect_err("a FIFO");
    assert!(matches!(e, Error::NotRegularFile { .. }), "{e:?}");
    // In a folder: the FIFO is skipped and reported, the good recording analysed.
    synth(&input, "good");
    let o = run_bounded(
        &[
            "analyze",
            input.to_str().unwrap(),
            "--no-plots",
            "--out",
            "o2",
        ],
        dir.path(),
        Duration::from_secs(60),
    )
    .expect("a folder with a FIFO must not hang");
    let t = text(&o);
    assert_eq!(o.status.code(), Some(0), "{t}");
    assert!(t.contains("skipped") && t.contains("pipe.wav"), "{t}");
    assert!(t.contains("1 recording(s), 0 failed"), "{t}");
}

/// Makes something at a path.
#[cfg(unix)]
type MakeAt = dyn Fn(&Path);

#[cfg(unix)]
#[test]
fn a_sidecar_that_is_a_directory_fifo_or_link_loop_is_an_error_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let wav = synth(dir.path(), "run");
    let side = wav.with_extension("toml");
    std::fs::remove_file(&side).unwrap();
    let make: [(&str, &MakeAt); 4] = [
        ("a directory", &|p| std::fs::create_dir(p).unwrap()),
        ("FIFO", &|p| mkfifo(p)),
        ("cannot be followed", &|p| {
            let other = p.with_extension("loop");
            std::os::unix::fs::symlink(&other, p).unwrap();
            std::os::unix::fs::symlink(p, &other).unwrap();
        }),
        ("cannot be followed", &|p| {
            std::os::unix::fs::symlink(p.with_extension("gone"), p).unwrap()
        }),
    ];
    for (found, make) in make {
        make(&side);
        let e = read_recording(&wav, &ReadOptions::default()).expect_err(found);
        assert!(
            matches!(&e, Error::NotRegularFile { path, .. } if *path == side),
            "{found}: {e:?}"
        );
        let msg = e.to_string();
        assert!(
            msg.contains("run.toml") && msg.contains("sidecar") && msg.contains(found),
            "{msg}"
        );
        let o = run_bounded(
            &["analyze", wav.to_str().unwrap(), "--no-plots", "--out", "o"],
            dir.path(),
            Duration::from_secs(20),
        )
        .expect("no hang");
        let t = text(&o);
        assert_eq!(o.status.code(), Some(2), "{found}: {t}");
        assert!(t.contains("run.toml") && !t.contains("assumed"), "{t}");
        let other = side.with_extension("loop");
        if std::fs::symlink_metadata(&other).is_ok() {
            std::fs::remove_file(&other).unwrap();
        }
        if side.is_dir() {
            std::fs::remove_dir(&side).unwrap();
        } else {
            std::fs::remove_file(&side).unwrap();
        }
    }
}

// ---------------------------------------------------------------- sample rates

fn write(path: &Path, bytes: &[u8]) {
    std::fs::write(path, bytes).unwrap();
}

/// A 4 kHz CSV with a `time_s` column, 2048 rows, and a sidecar stating `map_rate` (if any).
fn csv_4khz(dir: &Path, with_time: bool, map_rate: Option<f64>) -> PathBuf {
    let path = dir.join("r4k.csv");
    let mut s = String::from(if with_time {
        "time_s,acc_x\n"
    } else {
        "acc_x\n"
    });
    for i in 0..2048 {
        let x = (i as f64 * 0.3).sin();
        if with_time {
            s.push_str(&format!("{},{x}\n", i as f64 / 4000.0));
        } else {
            s.push_str(&format!("{x}\n"));
        }
    }
    write(&path, s.as_bytes());
    let mut side = String::new();
    if let Some(r) = map_rate {
        side.push_str(&format!("sample_rate_hz = {r:.1}\n"));
    }
    side.push_str("[[channel]]\nname = \"acc_x\"\nkind = \"acceleration\"\n");
    write(&dir.join("r4k.toml"), side.as_bytes());
    path
}

fn rate(o: Option<f64>) -> ReadOptions {
    ReadOptions {
        channel_map: None,
        rate_hz: o,
    }
}

#[test]
fn a_rate_option_conflicting_with_time_column_or_sidecar_names_both_rates_and_sources() {
    let dir = tempfile::tempdir().unwrap();
    // time_s and sidecar say 4 kHz, the option 8 kHz.
    let p = csv_4khz(dir.path(), true, Some(4000.0));
    let e = read_recording(&p, &rate(Some(8000.0))).expect_err("8000 vs 4000");
    assert!(
        matches!(
            e,
            Error::Ingest(IngestError::SampleRateMismatch {
                expected_hz: 8000.0,
                ..
            })
        ),
        "{e:?}"
    );
    let msg = e.to_string();
    for n in ["8000 Hz", "4000 Hz", "--rate-hz", "r4k.toml"] {
        assert!(msg.contains(n), "`{msg}` lacks {n}");
    }
    // time_s alone against the option: the time column is named.
    let p = csv_4khz(dir.path(), true, None);
    let msg = read_recording(&p, &rate(Some(8000.0)))
        .expect_err("8000 vs time_s")
        .to_string();
    assert!(
        msg.contains("`time_s` column") && msg.contains("8000 Hz"),
        "{msg}"
    );
    // A tight tolerance: 0.5 % off is refused, the exact rate accepted and used.
    assert!(read_recording(&p, &rate(Some(4020.0))).is_err());
    assert_eq!(
        read_recording(&p, &rate(Some(4000.0)))
            .unwrap()
            .sample_rate_hz,
        4000.0
    );
    // No time column: the sidecar and the option must agree with each other.
    let p = csv_4khz(dir.path(), false, Some(4000.0));
    let msg = read_recording(&p, &rate(Some(8000.0)))
        .expect_err("8000 vs sidecar")
        .to_string();
    assert!(
        msg.contains("sample_rate_hz") && msg.contains("--rate-hz"),
        "{msg}"
    );
    // Through the binary: exit 2 with both rates.
    let o = axlediag(
        &[
            "analyze",
            p.to_str().unwrap(),
            "--rate-hz",
            "8000",
            "--speed-rpm",
            "2304",
            "--no-plots",
            "--out",
            "out",
        ],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("8000 Hz") && text(&o).contains("4000 Hz"));
}

#[test]
fn a_rate_option_outside_100_hz_to_1_mhz_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = csv_4khz(dir.path(), false, None);
    for bad in [1.0, 50.0, 2e6, 1e300] {
        let e = read_recording(&p, &rate(Some(bad))).expect_err("implausible");
        assert!(
            matches!(e, Error::Ingest(IngestError::SampleRateOutOfRange { .. })),
            "{bad}: {e:?}"
        );
        assert!(e.to_string().contains("100 Hz … 1000000 Hz"), "{e}");
        assert!(e.to_string().len() < 400, "compact: {e}");
    }
}

// ---------------------------------------------------------------- WAV chunks

/// A 1-channel 16-bit 4 kHz WAV: `extra` chunks before the data chunk, `data_len` as stated.
fn wav_with(extra: &[u8], data: &[u8], data_len: u32) -> Vec<u8> {
    let mut body = Vec::new();
    body.extend_from_slice(b"WAVEfmt ");
    body.extend_from_slice(&16u32.to_le_bytes());
    body.extend_from_slice(&1u16.to_le_bytes());
    body.extend_from_slice(&1u16.to_le_bytes());
    body.extend_from_slice(&4000u32.to_le_bytes());
    body.extend_from_slice(&8000u32.to_le_bytes());
    body.extend_from_slice(&2u16.to_le_bytes());
    body.extend_from_slice(&16u16.to_le_bytes());
    body.extend_from_slice(extra);
    body.extend_from_slice(b"data");
    body.extend_from_slice(&data_len.to_le_bytes());
    body.extend_from_slice(data);
    let mut v = b"RIFF".to_vec();
    v.extend_from_slice(&(body.len() as u32).to_le_bytes());
    v.extend_from_slice(&body);
    v
}

fn one_channel_map(dir: &Path, stem: &str) {
    write(
        &dir.join(format!("{stem}.toml")),
        b"[[channel]]\nname = \"acc_x\"\nkind = \"acceleration\"\n",
    );
}

#[test]
fn an_odd_sized_chunk_and_its_pad_byte_are_skipped() -> axlediag::Result<()> {
    let dir = tempfile::tempdir().unwrap();
    // A 3-byte LIST chunk and its pad byte, as RIFF requires, before the data.
    let mut list = b"LIST".to_vec();
    list.extend_from_slice(&3u32.to_le_bytes());
    list.extend_from_slice(b"abc\0");
    let data: Vec<u8> = [100i16, -200, 300, -400]
        .iter()
        .flat_map(|c| c.to_le_bytes())
        .collect();
    let path = dir.path().join("pad.wav");
    write(&path, &wav_with(&list, &data, 8));
    one_channel_map(dir.path(), "pad");
    let rec = read_recording(&path, &ReadOptions::default())?;
    let s = &rec.channels[0].samples;
    assert_eq!(s.len(), 4);
    assert_eq!(s[1], -200.0 / 32768.0);
    Ok(())
}

#[test]
fn a_data_chunk_one_partial_frame_longer_than_the_file_reads_every_whole_frame()
-> axlediag::Result<()> {
    let dir = tempfile::tempdir().unwrap();
    // 4 frames of 2 bytes; the header says 9 bytes (4 frames and one byte), the file holds 8:
    // every frame it promises is there (once "promises 4 frames but the file holds 4").
    let data: Vec<u8> = [1i16, 2, 3, 4]
        .iter()
        .flat_map(|c| c.to_le_bytes())
        .collect();
    let path = dir.path().join("partial.wav");
    write(&path, &wav_with(&[], &data, 9));
    one_channel_map(dir.path(), "partial");
    let rec = read_recording(&path, &ReadOptions::default())?;
    assert_eq!(rec.channels[0].samples.len(), 4);
    // Truly missing frames still name two different counts.
    let path = dir.path().join("short.wav");
    write(&path, &wav_with(&[], &data, 13));
    one_channel_map(dir.path(), "short");
    let e = read_recording(&path, &ReadOptions::default()).expect_err("6 promised, 4 held");
    assert!(
        matches!(
            e,
            Error::Ingest(IngestError::Truncated {
                expected_frames: 6,
                actual_frames: 4,
                ..
            })
        ),
        "{e:?}"
    );
    Ok(())
}

// ---------------------------------------------------------------- synth at its maximum

#[test]
fn synth_accepts_the_documented_maximum_of_3600_s() {
    let dir = tempfile::tempdir().unwrap();
    // Refused, it exits at once ("duration_s = 3600.0000099999997"); accepted, it is still
    // integrating after a few seconds and is stopped here (its buffers are reserved, not
    // touched, so this costs little memory).
    let o = run_bounded(
        &[
            "synth",
            "--duration-s",
            "3600",
            "--out",
            dir.path().join("hour.wav").to_str().unwrap(),
        ],
        &crate::common::root(),
        Duration::from_secs(4),
    );
    if let Some(o) = o {
        panic!("synth --duration-s 3600 ended: {}", text(&o));
    }
}

/// Writes `<dir>/bomb.csv.gz`: a one-channel CSV (no time column) of `rows` rows of 1 KiB each
/// (a zero padded with blanks, which the reader trims), deflated at the best level: ~1000:1.
fn gzip_bomb(dir: &Path, rows: usize) -> PathBuf {
    use std::io::Write;
    let path = dir.join("bomb.csv.gz");
    let file = std::fs::File::create(&path).expect("create the bomb");
    let mut gz = flate2::write::GzEncoder::new(file, flate2::Compression::best());
    gz.write_all(b"acc_pinion\n").expect("header");
    let row = format!("0{}\n", " ".repeat(1022));
    for _ in 0..rows {
        gz.write_all(row.as_bytes()).expect("row");
    }
    gz.finish().expect("finish the bomb");
    path
}

#[test]
fn csv_gz_inflating_past_the_limit_is_refused_naming_file_limit_and_bytes_read() {
    let dir = tempfile::tempdir().expect("tempdir");
    // 100 MiB of text in ~100 kB: past the 64 MiB allowance plus 100× the compressed size.
    let path = gzip_bomb(dir.path(), 100 << 10);
    let compressed = std::fs::metadata(&path).expect("size").len();
    let limit = axlediag::ingest::csv::gzip_limit_bytes(compressed);
    assert!(
        limit < 100 << 20,
        "the bomb must inflate past {limit} bytes"
    );
    let opts = ReadOptions {
        rate_hz: Some(4000.0),
        ..ReadOptions::default()
    };
    let e = read_recording(&path, &opts).expect_err("a gzip bomb is refused");
    match &e {
        Error::Ingest(IngestError::DecompressedTooLarge {
            path: p,
            limit_bytes,
            read_bytes,
        }) => {
            assert_eq!(p, &path);
            assert_eq!(*limit_bytes, limit);
            assert!(
                *read_bytes > limit && *read_bytes < limit + (1 << 20),
                "{read_bytes}"
            );
        }
        other => panic!("expected DecompressedTooLarge, got {other}"),
    }
    let msg = e.to_string();
    assert!(
        msg.contains("bomb.csv.gz") && msg.contains(&limit.to_string()),
        "{msg}"
    );
    assert!(msg.contains("bytes read"), "{msg}");
    // The binary: `diagnose` streams the file like `analyze` and stops at the same limit.
    let o = axlediag(
        &[
            "diagnose",
            path.to_str().expect("utf-8 path"),
            "--rate-hz",
            "4000",
            "--speed-rpm",
            "2304",
            "--torque-nm",
            "153",
            "--no-report",
            "--no-cache",
            "--out",
            dir.path().join("out").to_str().expect("utf-8 path"),
        ],
        dir.path(),
    );
    let t = text(&o);
    assert_eq!(o.status.code(), Some(2), "{t}");
    assert!(
        t.contains("bomb.csv.gz") && t.contains(&limit.to_string()),
        "{t}"
    );
}

#[test]
fn csv_gz_within_the_allowance_reads_whole() -> axlediag::Result<()> {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = gzip_bomb(dir.path(), 1000);
    let opts = ReadOptions {
        rate_hz: Some(4000.0),
        ..ReadOptions::default()
    };
    let rec = read_recording(&path, &opts)?;
    assert_eq!(rec.frames(), 1000);
    Ok(())
}
