//! Speed of `diagnose` on a 10 s drive-coast-float recording (targets on 2 cores): cold
//! (the signature library built: 9 wear levels × 6 draws, synthesized and analysed) ≤ 3 s, and
//! warm (the library read from the cache) ≤ 100 ms. Both include reading nothing from disk but the
//! cache: the recording is synthesized once, in memory, before timing.
//!
//! Run: `cargo bench --bench diagnose`.

// The binary's allocator (src/main.rs), so the figures are what the command line gets.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

use axlediag::{
    CycleKind, DiagnoseOptions, LibraryContext, SynthConfig, WearClass, diagnose, synthesize,
};
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};

fn context() -> LibraryContext {
    LibraryContext::load_dir(&Path::new(env!("CARGO_MANIFEST_DIR")).join("models"))
        .expect("bundled model files")
}

fn diagnose_10s(c: &mut Criterion) {
    let ctx = context();
    let level = ctx
        .wear
        .level(Some(WearClass::Moderate), None)
        .expect("level");
    let model = level
        .apply(&ctx.model, &ctx.wear.base_error_profile)
        .expect("model");
    let cfg = SynthConfig {
        speed_rpm: 2304.0,
        torque_nm: 76.5,
        cycle: CycleKind::DriveCoastFloat,
        duration_s: 10.0,
        seed: 4242,
        ..SynthConfig::default()
    };
    let rec = synthesize(&model, &ctx.housing, Some(&level), &cfg)
        .expect("synth")
        .recording;
    let cache = tempfile::tempdir().expect("tempdir");
    let mut g = c.benchmark_group("diagnose 10 s drive-coast-float, 2304 rpm / 76.5 N·m");
    g.sample_size(10);
    g.bench_function("cold (library built, no cache)", |b| {
        let opts = DiagnoseOptions {
            cache_dir: None,
            progress: axlediag::progress::Progress::none(),
        };
        b.iter(|| diagnose(&rec, &ctx, &opts).expect("diagnosis"))
    });
    let warm = DiagnoseOptions {
        cache_dir: Some(cache.path().to_path_buf()),
        progress: axlediag::progress::Progress::none(),
    };
    diagnose(&rec, &ctx, &warm).expect("fills the cache");
    g.bench_function("warm (library from the cache)", |b| {
        b.iter(|| diagnose(&rec, &ctx, &warm).expect("diagnosis"))
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().without_plots();
    targets = diagnose_10s
}
criterion_main!(benches);
