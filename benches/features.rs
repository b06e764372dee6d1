//! Whole feature set of a 60 s, 11-channel, 4 kHz recording (the paper's bench layout):
//! `cargo bench --bench features`. Peer: `tools/peer_features.py` (numpy + scipy + PyWavelets).

// The binary's allocator (src/main.rs), so the figures are what the command line gets.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

mod common;

use axlediag::{BlockOptions, FeatureOptions, Kinematics, Recording, analyze_recording};
use criterion::{Criterion, criterion_group, criterion_main};

const DUR_S: f64 = 60.0;
const RPM: f64 = 2000.0;

fn recording() -> Recording {
    common::bench_recording(DUR_S, RPM, 200.0)
}

fn bench(c: &mut Criterion) {
    let rec = recording();
    let opts = FeatureOptions::new(Kinematics::paper());
    let mut g = c.benchmark_group("features");
    g.sample_size(10);
    g.bench_function("60s_11ch_4kHz_one_block", |b| {
        let blocks = BlockOptions {
            block_s: DUR_S,
            hop_s: DUR_S,
        };
        b.iter(|| analyze_recording(&rec, &opts, &blocks).map(|a| a.features.channels.len()))
    });
    g.bench_function("60s_11ch_4kHz_10s_blocks", |b| {
        b.iter(|| analyze_recording(&rec, &opts, &BlockOptions::default()).map(|a| a.blocks.len()))
    });
    g.finish();
}

criterion_group! {
    name = benches;
    // No criterion plots: they need system fonts, which the bench machine may lack.
    config = Criterion::default().without_plots();
    targets = bench
}
criterion_main!(benches);
