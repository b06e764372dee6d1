//! Whole feature set of a 60 s, 11-channel, 4 kHz recording (the paper's bench layout):
//! `cargo bench --bench features`. Peer: `tools/peer_features.py` (numpy + scipy + PyWavelets).

use std::f64::consts::PI;
use std::path::PathBuf;

use axlediag::dsp::features::{BlockOptions, FeatureOptions, Kinematics, analyze_recording};
use axlediag::ingest::{Channel, ChannelKind, ChannelMap, LayoutSource, Recording};
use criterion::{Criterion, criterion_group, criterion_main};

const FS: f64 = 4000.0;
const DUR_S: f64 = 60.0;
const RPM: f64 = 2000.0;

/// Accelerometers and microphones: mesh orders 9, 18, 27 and pinion order 1 plus deterministic
/// noise; torque 200 N·m with 2 % ripple; a 1 pulse/rev TTL tacho.
fn recording() -> Recording {
    let n = (FS * DUR_S) as usize;
    let f = RPM / 60.0;
    let mut state = 0x9E37_79B9_7F4A_7C15_u64;
    let mut noise = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let channels = ChannelMap::paper_bench()
        .channels
        .into_iter()
        .map(|spec| {
            let samples = (0..n)
                .map(|i| {
                    let t = i as f64 / FS;
                    let ph = 2.0 * PI * f * t;
                    match spec.kind {
                        ChannelKind::Tacho => {
                            if (f * t).fract() < 0.25 {
                                5.0
                            } else {
                                0.0
                            }
                        }
                        ChannelKind::Torque => 200.0 + 4.0 * (2.0 * ph).sin() + noise(),
                        _ => {
                            (9.0 * ph).sin()
                                + 0.4 * (18.0 * ph + 1.0).sin()
                                + 0.1 * (27.0 * ph).sin()
                                + 0.2 * (ph + 2.0).sin()
                                + 0.1 * noise()
                        }
                    }
                })
                .collect();
            Channel { spec, samples }
        })
        .collect();
    Recording {
        source: PathBuf::from("<bench>"),
        sample_rate_hz: FS,
        start_time: None,
        axle_serial: None,
        layout: LayoutSource::AssumedPaperBench,
        channels,
    }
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
