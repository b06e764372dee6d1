//! `axlediag monitor`: every recording of a folder (and, with `--watch`, every one that arrives)
//! analysed once and stored in the history (an SQLite file, or a plant's PostgreSQL database), with alarms. Exit code: 0 all stored and no
//! alarm, 1 some file failed, 4 some alarm was raised, 5 both, 2 the command itself failed.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use clap::{Args, ValueEnum};

use axlediag::features::{BlockOptions, FeatureOptions, Kinematics};
use axlediag::model::GearModel;
use axlediag::monitor::mqtt::{MqttTarget, Publisher};
use axlediag::monitor::store::HistoryDb;
use axlediag::monitor::{
    self, AlarmOptions, BatchSummary, Event, FileStatus, LimitScope, MonitorOptions, ReadPlan,
    SerialPattern, SettleOptions, Store,
};

/// Where alarm limits are learned.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LimitsFlag {
    /// From each axle's own first good recordings at each operating point (endurance bench).
    Axle,
    /// From the line's first good recordings at each operating point, for every axle
    /// (production test line).
    Line,
}

/// Flags of `monitor`.
#[derive(Debug, Args)]
pub struct MonitorArgs {
    /// Folder of recordings (.wav, .csv, .csv.gz with their sidecars).
    pub dir: PathBuf,
    /// The history: an SQLite file (one bench; created if missing) or a PostgreSQL database
    /// shared by a plant's benches, `postgres://user[:password]@host[:port]/database`.
    #[arg(long, default_value = "history.sqlite", value_parser = parse_db)]
    pub db: HistoryDb,
    /// Publish each stored recording and each alarm over MQTT (QoS 1), e.g.
    /// `mqtt://broker:1883/plant/axles`; monitoring goes on while the broker is away.
    #[arg(long)]
    pub mqtt: Option<String>,
    /// This bench's name in MQTT topics and messages (default: the host name).
    #[arg(long)]
    pub bench: Option<String>,
    /// Keep watching the folder for new recordings until Ctrl-C.
    #[arg(long)]
    pub watch: bool,
    /// Also the recordings in sub-folders (e.g. one folder per day or per axle).
    #[arg(long)]
    pub recursive: bool,
    /// Files processed in parallel (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// A file is read once it (and its sidecar) has been unchanged this long, s.
    #[arg(long, default_value_t = 2.0)]
    pub settle_s: f64,
    /// Watching: a file still unfinished (a WAV short of its header's size, a CSV without a final
    /// line break, a WAV or CSV without its sidecar) is read anyway once unchanged this long, s.
    #[arg(long, default_value_t = 60.0)]
    pub stale_s: f64,
    /// Watching: time between looks at the folder, s.
    #[arg(long, default_value_t = 1.0)]
    pub poll_s: f64,
    /// Axle serial from the file name when the sidecar has none, e.g. `{serial}_*.wav`.
    #[arg(long)]
    pub serial_pattern: Option<String>,
    /// Good recordings a limit is learned from, at each operating point (speed ±10 %, same
    /// regime, torque ±10 % or ±5 N·m); nothing alarms at a point before its baseline is full.
    #[arg(long, default_value_t = 6)]
    pub baseline: usize,
    /// Limit = median + k · √(1 + π/(2n)) · s of the n baseline recordings, s the
    /// bias-corrected scaled MAD of the indicator's logarithm (docs/monitor.md).
    #[arg(long, default_value_t = 3.5)]
    pub k: f64,
    /// Learn limits per axle or per line (at each operating point).
    #[arg(long, value_enum, default_value_t = LimitsFlag::Axle)]
    pub limits: LimitsFlag,
    /// Gear model for the teeth counts (default: models/hypoid-9x43.toml or the built-in copy).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Analysis block length, s.
    #[arg(long, default_value_t = 10.0)]
    pub block_s: f64,
    /// Analyse only: store features and alarms, no diagnosis.
    #[arg(long)]
    pub analysis_only: bool,
    /// Channel map (TOML) for the files that have no sidecar of their own; it states no serial
    /// or start time (those are each file's).
    #[arg(long)]
    pub channels: Option<PathBuf>,
    /// Sample rate, Hz (CSV without a time_s column).
    #[arg(long)]
    pub rate_hz: Option<f64>,
    /// Speed and torque for recordings without a tacho or a torque channel (a recording that
    /// measured them keeps its own).
    #[command(flatten)]
    pub stated: crate::cli::StatedArgs,
    /// Housing, wear, signature settings and cache of the diagnosis.
    #[command(flatten)]
    pub signatures: crate::cli::diagnose::SignatureFlags,
}

/// How long a finished monitor waits for the MQTT broker to take what is still queued.
const MQTT_FINISH_WAIT: Duration = Duration::from_secs(10);

/// The machine's name (`/proc/sys/kernel/hostname`, else `$HOSTNAME`), else `bench`.
fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty() && !s.contains(['/', '+', '#']))
        .unwrap_or_else(|| "bench".into())
}

/// `--db`: a PostgreSQL URL or a file.
pub fn parse_db(s: &str) -> Result<HistoryDb, String> {
    Ok(HistoryDb::parse(s))
}

static STOP: AtomicBool = AtomicBool::new(false);

#[cfg(unix)]
extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::SeqCst);
    // A second Ctrl-C ends the process at once (what is committed stays committed).
    // SAFETY: signal() is async-signal-safe; SIG_DFL is a valid disposition.
    unsafe {
        libc::signal(libc::SIGINT, libc::SIG_DFL);
        libc::signal(libc::SIGTERM, libc::SIG_DFL);
    }
}

fn install_stop_handler() {
    #[cfg(unix)]
    // SAFETY: the handler only stores to an atomic and resets dispositions (async-signal-safe).
    unsafe {
        let h = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
        libc::signal(libc::SIGINT, h);
        libc::signal(libc::SIGTERM, h);
    }
}

fn seconds(name: &str, v: f64, min: f64) -> anyhow::Result<Duration> {
    if !(v.is_finite() && v >= min && v <= 86_400.0) {
        return Err(crate::cli::bad_flag(name, v, &format!("{min} ..= 86400 s")));
    }
    Ok(Duration::from_secs_f64(v))
}

fn kinematics(model: Option<&Path>) -> anyhow::Result<Kinematics> {
    let m = match model {
        Some(p) => GearModel::load(p)?,
        None => crate::cli::ModelArgs::default().load()?,
    };
    Ok(Kinematics {
        z_pinion: m.z_pinion(),
        z_gear: Some(m.z_gear()),
        pulses_per_rev: None,
    })
}

/// How the folder's files are read: `--channels`, `--rate-hz` and the stated speed and torque.
fn read_plan(a: &MonitorArgs) -> anyhow::Result<ReadPlan> {
    if let Some(path) = &a.channels {
        let map = axlediag::ingest::ChannelMap::load(path)?;
        if let Some(key) = [
            map.axle_serial.as_ref().map(|_| "axle_serial"),
            map.start_time.as_ref().map(|_| "start_time"),
        ]
        .into_iter()
        .flatten()
        .next()
        {
            return Err(crate::cli::bad_flag(
                "--channels",
                format!("{} (states {key})", path.display()),
                "a map of the channels only: each file's serial and start time are its own (sidecar, file metadata or --serial-pattern)",
            ));
        }
    }
    Ok(ReadPlan {
        channel_map: a.channels.clone(),
        rate_hz: a.rate_hz,
        stated: a.stated.stated()?,
    })
}

/// Runs `monitor`.
///
/// # Errors
/// Bad flags, an unreadable folder or an unusable history database.
pub fn run(a: &MonitorArgs) -> anyhow::Result<ExitCode> {
    if !a.dir.is_dir() {
        return Err(crate::cli::bad_flag(
            "dir",
            a.dir.display(),
            "a folder holding recordings",
        ));
    }
    let jobs = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if jobs == 0 || jobs > 256 {
        return Err(crate::cli::bad_flag("--jobs", jobs, "1 ..= 256 workers"));
    }
    if a.baseline == 0 || a.baseline > 10_000 {
        return Err(crate::cli::bad_flag(
            "--baseline",
            a.baseline,
            "1 ..= 10000 recordings",
        ));
    }
    if !(a.k.is_finite() && a.k > 0.0) {
        return Err(crate::cli::bad_flag("--k", a.k, "a finite multiplier > 0"));
    }
    if !(a.block_s.is_finite() && a.block_s > 0.0) {
        return Err(crate::cli::bad_flag(
            "--block-s",
            a.block_s,
            "a finite length > 0 s",
        ));
    }
    let opts = MonitorOptions {
        jobs,
        settle: SettleOptions {
            settle: seconds("--settle-s", a.settle_s, 0.0)?,
            stale: seconds("--stale-s", a.stale_s, 0.0)?,
            watching: a.watch,
            sidecar_expected: a.channels.is_none(),
        },
        serial_pattern: a
            .serial_pattern
            .as_deref()
            .map(SerialPattern::parse)
            .transpose()?,
        alarms: AlarmOptions {
            baseline_n: a.baseline,
            k: a.k,
            scope: match a.limits {
                LimitsFlag::Axle => LimitScope::Axle,
                LimitsFlag::Line => LimitScope::Line,
            },
            ..AlarmOptions::default()
        },
        poll: seconds("--poll-s", a.poll_s, 0.01)?,
        recursive: a.recursive,
    };
    let blocks = BlockOptions {
        block_s: a.block_s,
        hop_s: a.block_s,
    };
    let plan = read_plan(a)?;
    let processor = if a.analysis_only {
        monitor::analysis_processor(
            FeatureOptions::new(kinematics(a.model.as_deref())?),
            blocks,
            plan,
        )
    } else {
        let lib = crate::cli::diagnose::LibraryArgs {
            model: a.model.clone(),
            files: a.signatures.clone(),
            axle: None,
        };
        let mut dopts = lib.options();
        // The monitor draws its own progress bar.
        dopts.progress = axlediag::progress::Progress::none();
        monitor::diagnosis_processor(std::sync::Arc::new(lib.context()?), dopts, blocks, plan)
    };
    let mqtt = a
        .mqtt
        .as_deref()
        .map(MqttTarget::parse)
        .transpose()?
        .map(|t| {
            let bench = a.bench.clone().unwrap_or_else(host_name);
            Publisher::start(&t, &bench, Box::new(|line: &str| eprintln!("{line}")))
        });
    let mut store = Store::connect(&a.db)?;
    install_stop_handler();
    let tty = std::io::stderr().is_terminal();
    let bar = if tty {
        let b = indicatif::ProgressBar::new(0);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {pos}/{len} recordings, {per_sec}, {elapsed} elapsed, ~{eta} left",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        Some(b)
    } else {
        None
    };
    let say = |line: String| match &bar {
        Some(b) => b.println(line),
        None => eprintln!("{line}"),
    };
    let mut on_event = |e: &Event| match e {
        Event::Scanned {
            found,
            stored_before,
            to_process,
            waiting,
        } => {
            if let Some(b) = &bar {
                b.inc_length(*to_process as u64);
            }
            say(format!(
                "scan: {found} recording(s) seen, {stored_before} already stored, {to_process} to process{}",
                if *waiting > 0 {
                    format!(", {waiting} still being written")
                } else {
                    String::new()
                }
            ));
        }
        Event::Waiting { path, reason } => say(format!("waiting: {}: {reason}", path.display())),
        Event::Unreadable { path, reason } => say(format!(
            "UNREADABLE {}: {reason} (not stored)",
            path.display()
        )),
        Event::Changed { path, reason } => say(format!(
            "changed  {}: {reason}; not stored, read again once it is back and settled",
            path.display()
        )),
        Event::Duplicate { path, of } => say(format!(
            "duplicate: {} has the same content as {} (stored once)",
            path.display(),
            of.display()
        )),
        Event::Stored {
            path,
            serial,
            status,
            alarms,
            meshing_cycles_total,
            diagnosis,
            warnings,
            operating_point,
        } => {
            if let Some(p) = &mqtt {
                p.recording(
                    path,
                    serial,
                    status,
                    operating_point.as_ref(),
                    diagnosis.as_ref(),
                    *meshing_cycles_total,
                    alarms,
                );
            }
            for w in warnings {
                say(format!("warning: {}: {w}", path.display()));
            }
            match status {
                FileStatus::Ok => {
                    if bar.is_none() {
                        say(format!(
                            "ok      {serial:<10} {}  meshing cycles {}{}{}",
                            path.display(),
                            meshing_cycles_total
                                .map_or("-".into(), axlediag::monitor::trend::cycles_text),
                            diagnosis
                                .as_ref()
                                .map_or(String::new(), |d| format!("  {}", d.label())),
                            if alarms.is_empty() {
                                String::new()
                            } else {
                                format!("  {} alarm(s)", alarms.len())
                            }
                        ));
                    }
                }
                FileStatus::Failed(why) => say(format!("FAILED  {}: {why}", path.display())),
            }
            for al in alarms {
                say(format!(
                    "ALARM   {serial:<10} {}: {}",
                    path.file_name()
                        .map_or(String::new(), |n| n.to_string_lossy().into_owned()),
                    al.detail
                ));
            }
            if let Some(b) = &bar {
                b.inc(1);
            }
        }
    };
    let summary: BatchSummary = if a.watch {
        eprintln!(
            "watching {} (every {} s; Ctrl-C to stop)",
            a.dir.display(),
            a.poll_s
        );
        monitor::watch(&a.dir, &mut store, &*processor, &opts, &STOP, &mut on_event)?
    } else {
        monitor::run_batch(&a.dir, &mut store, &*processor, &opts, &STOP, &mut on_event)?
    };
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    if let Some(p) = mqtt {
        let m = p.finish(MQTT_FINISH_WAIT);
        if m.undelivered + m.dropped > 0 {
            eprintln!(
                "mqtt: {} message(s) delivered, {} not delivered (broker unreachable), {} dropped (outbox full); the history holds every result",
                m.delivered, m.undelivered, m.dropped
            );
        }
    }
    println!(
        "monitor: {} recording(s) seen, {} already stored, {} stored ok, {} failed, {} duplicate(s){}{}{}, {} alarm(s){}; history {}",
        summary.found,
        summary.already_stored,
        summary.ok,
        summary.failed,
        summary.duplicates,
        if summary.not_ready > 0 {
            format!(", {} still being written (not read)", summary.not_ready)
        } else {
            String::new()
        },
        if summary.unreadable > 0 {
            format!(", {} unreadable (not stored)", summary.unreadable)
        } else {
            String::new()
        },
        if summary.changed > 0 {
            format!(
                ", {} vanished or changed while read (not stored)",
                summary.changed
            )
        } else {
            String::new()
        },
        summary.alarms,
        if STOP.load(Ordering::SeqCst) {
            " (stopped)"
        } else {
            ""
        },
        a.db
    );
    let code =
        u8::from(summary.failed + summary.unreadable > 0) | (u8::from(summary.alarms > 0) << 2);
    Ok(ExitCode::from(code))
}
