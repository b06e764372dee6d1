//! Monitoring throughput: files per second of `monitor::run_batch` on 2 workers over 10 s,
//! 11-channel, 4 kHz recordings (16-bit WAV + sidecar, a synthesized drive-coast-float cycle),
//! each analysed and stored in a fresh SQLite history: `cargo bench --bench monitor`. Two cases:
//! analysis only (`--analysis-only`), and analysis plus diagnosis against a warm signature cache
//! (the library built once before timing), target ≥ 50 files/s. A third case stores the
//! analysis-only batch into a fresh database of a private PostgreSQL server (tests/servers.rs;
//! fsync on, as a plant's server runs) beside the SQLite case, target ≥ 50 files/s; it is
//! skipped, saying why, where no PostgreSQL server binary is installed.

// The binary's allocator (src/main.rs), so the figures are what the command line gets.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

use axlediag::{
    BlockOptions, FeatureOptions, GearModel, Housing, Kinematics, Store, SynthConfig, WearClass,
    WearModel, synthesize,
};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use axlediag::ingest::{WavSampleFormat, write_wav};

use axlediag::monitor::store::HistoryDb;
use axlediag::monitor::{self, MonitorOptions, SettleOptions, analysis_processor};

#[path = "../tests/servers.rs"]
#[allow(dead_code)]
mod servers;
use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};

const FILES: usize = 40;
const DUR_S: f64 = 10.0;

fn write_files(dir: &Path) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let model = GearModel::load(&root.join("models/hypoid-9x43.toml")).expect("model");
    let housing = Housing::load(&root.join("models/housing-9x43.toml")).expect("housing");
    let wear = WearModel::load(&root.join("models/wear.toml")).expect("wear");
    let level = wear.level(Some(WearClass::Moderate), None).expect("level");
    let m = level
        .apply(&model, &wear.base_error_profile)
        .expect("worn model");
    let cfg = SynthConfig {
        duration_s: DUR_S,
        ..SynthConfig::default()
    };
    let rec = synthesize(&m, &housing, Some(&level), &cfg)
        .expect("synth")
        .recording;
    for i in 0..FILES {
        let mut r = rec.clone();
        let c = &mut r.channels[0];
        let lsb = c.spec.full_scale / (c.spec.sensitivity * 32767.0);
        c.samples[i] += (i as f64 + 1.0) * lsb;
        r.axle_serial = Some(format!("AX-{}", i % 4));
        r.start_time = Some(axlediag::ingest::time::format_rfc3339(
            1.767e9 + 60.0 * i as f64,
        ));
        let p = dir.join(format!("run_{i:03}.wav"));
        write_wav(&p, &r, WavSampleFormat::Pcm16).expect("wav");
        r.channel_map().write_sidecar(&p).expect("sidecar");
    }
}

fn bench(c: &mut Criterion) {
    let tmp = tempfile::tempdir().expect("tempdir");
    let dir = tmp.path().join("rec");
    std::fs::create_dir_all(&dir).expect("dir");
    write_files(&dir);
    let processor = analysis_processor(
        FeatureOptions::new(Kinematics::paper()),
        BlockOptions::default(),
        Default::default(),
    );
    let opts = MonitorOptions {
        jobs: 2,
        settle: SettleOptions {
            settle: Duration::ZERO,
            ..SettleOptions::default()
        },
        ..MonitorOptions::default()
    };
    let stop = AtomicBool::new(false);
    let mut run = 0usize;
    let mut g = c.benchmark_group("monitor");
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(15));
    g.throughput(Throughput::Elements(FILES as u64));
    // One batch into a fresh history per iteration.
    let server = servers::PgServer::start_with(true);
    let mut batch = |name: &str, processor: &monitor::Processor, postgres: bool| {
        if postgres && server.is_none() {
            return;
        }
        g.bench_function(name, |b| {
            b.iter_batched(
                || {
                    run += 1;
                    match (&server, postgres) {
                        (Some(s), true) => {
                            let url = s.database(&format!("h{run}"));
                            Store::connect(&HistoryDb::parse(&url)).expect("postgres db")
                        }
                        _ => {
                            let db: PathBuf = tmp.path().join(format!("h{run}.sqlite"));
                            Store::open(&db).expect("db")
                        }
                    }
                },
                |mut store| {
                    let s =
                        monitor::run_batch(&dir, &mut store, processor, &opts, &stop, &mut |_| {})
                            .expect("batch");
                    assert_eq!(s.ok, FILES);
                    s.ok
                },
                BatchSize::PerIteration,
            )
        });
    };
    batch("40_files_10s_11ch_jobs2", &*processor, false);
    batch("40_files_10s_11ch_jobs2_postgres", &*processor, true);
    // The same batch diagnosed against a warm signature library (built once before timing).
    let ctx = std::sync::Arc::new(
        axlediag::diagnose::LibraryContext::load_dir(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join("models"),
        )
        .expect("bundled model files"),
    );
    let dopts = axlediag::diagnose::DiagnoseOptions {
        cache_dir: Some(tmp.path().join("cache")),
        progress: axlediag::progress::Progress::none(),
    };
    let diagnosing =
        monitor::diagnosis_processor(ctx, dopts, BlockOptions::default(), Default::default());
    // Warm the cache: one file through the processor.
    diagnosing(&monitor::Job::alone(&dir.join("run_000.wav"), "AX-1")).expect("warm-up diagnosis");
    batch(
        "40_files_10s_11ch_jobs2_diagnosed_warm_cache",
        &*diagnosing,
        false,
    );
    g.finish();
}

criterion_group! {
    name = benches;
    // No criterion plots: they need system fonts, which the bench machine may lack.
    config = Criterion::default().without_plots();
    targets = bench
}
criterion_main!(benches);
