//! Wavelet packet energy fractions of one 60 s channel at 4 kHz (240 000 samples), as the
//! feature pipeline computes them: db4, periodization, level 3, frequency order.
//! Old path: the whole tree ([`WaveletPacket`]) then its energies; new path:
//! [`packet_energy_fractions`]; and one [`dwt`] level (both filters) for the convolution alone.
//! `cargo bench --bench wavelet`.

// The binary's allocator (src/main.rs), so the figures are what the command line gets.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

use std::hint::black_box;

use axlediag::dsp::{Mode, Order, Wavelet, WaveletPacket, dwt, packet_energy_fractions};

use criterion::{Criterion, criterion_group, criterion_main};

const N: usize = 240_000;
const LEVEL: usize = 3;

/// Deterministic zero-mean pseudo-random signal (64-bit LCG, top 53 bits → [−0.5, 0.5)).
fn signal(n: usize) -> Vec<f64> {
    let mut state: u64 = 0x2545_F491_4F6C_DD1D;
    (0..n)
        .map(|_| {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let x = signal(N);
    let mut g = c.benchmark_group("wavelet");
    g.sample_size(20);
    g.bench_function("packet_tree_energy_fractions_db4_per_l3_240k", |b| {
        b.iter(|| {
            WaveletPacket::new(black_box(&x), Wavelet::Db4, Mode::Periodization, LEVEL)
                .and_then(|wp| wp.energy_fractions(LEVEL, Order::Frequency))
        })
    });
    g.bench_function("packet_energy_fractions_db4_per_l3_240k", |b| {
        b.iter(|| {
            packet_energy_fractions(
                black_box(&x),
                Wavelet::Db4,
                Mode::Periodization,
                LEVEL,
                Order::Frequency,
            )
        })
    });
    g.bench_function("dwt_db4_per_240k", |b| {
        b.iter(|| dwt(black_box(&x), Wavelet::Db4, Mode::Periodization))
    });
    g.bench_function("dwt_db4_sym_240k", |b| {
        b.iter(|| dwt(black_box(&x), Wavelet::Db4, Mode::Symmetric))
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
