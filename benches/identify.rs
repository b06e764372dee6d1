//! Speed of `identify` and of a diagnosis against the identified axle (2 cores): identifying the
//! bundled 36 s calibration recording ≤ 30 s, and a calibrated `diagnose` of a bundled recording
//! with its library in the cache ≤ 100 ms. The recordings are read before timing.
//!
//! Run: `cargo bench --bench identify` (about 6 minutes: ten identifications).

// The binary's allocator (src/main.rs), so the figures are what the command line gets.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

use axlediag::identify::{IdentifyOptions, identify};
use axlediag::ingest::{ReadOptions, read_recording};
use axlediag::{DiagnoseOptions, LibraryContext, diagnose};
use std::path::Path;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};

fn identify_bundled(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let ctx = LibraryContext::load_dir(&root.join("models")).expect("bundled model files");
    let read = |name: &str| {
        read_recording(&root.join("data").join(name), &ReadOptions::default()).expect(name)
    };
    let cal = read("calibration_AX-0001.wav");
    let opts = IdentifyOptions {
        backlash_mm: Some(0.03),
        ..IdentifyOptions::default()
    };
    let mut g = c.benchmark_group("identify");
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(300));
    g.bench_function("calibration_AX-0001.wav (36 s, 4 kHz, 11 channels)", |b| {
        b.iter(|| identify(&cal, &ctx, &opts).expect("identify"))
    });
    g.finish();

    let mut calibrated = ctx.clone();
    calibrated.axle = Some(identify(&cal, &ctx, &opts).expect("identify"));
    let rec = read("moderate_2304rpm_153nm_dcf.wav");
    let cache = tempfile::tempdir().expect("tempdir");
    let warm = DiagnoseOptions {
        cache_dir: Some(cache.path().to_path_buf()),
        progress: axlediag::progress::Progress::none(),
    };
    diagnose(&rec, &calibrated, &warm).expect("fills the cache");
    let mut g = c.benchmark_group("diagnose against the identified axle");
    g.sample_size(20);
    g.bench_function(
        "moderate_2304rpm_153nm_dcf.wav, warm (library from the cache)",
        |b| b.iter(|| diagnose(&rec, &calibrated, &warm).expect("diagnosis")),
    );
    g.bench_function("same recording, population library, warm", |b| {
        b.iter(|| diagnose(&rec, &ctx, &warm).expect("diagnosis"))
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().without_plots();
    targets = identify_bundled
}
criterion_main!(benches);
