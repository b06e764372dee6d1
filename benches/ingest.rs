//! Read throughput of a 60 s, 11-channel, 4 kHz recording (the paper's bench layout) as PCM16
//! WAV, float32 WAV and CSV with a `time_s` column, each with its sidecar, read whole
//! ([`read_recording`]) and in 10 s blocks ([`RecordingReader::next_block_into`]); and the speed
//! of [`synthesize`] on 2 s of a drive-coast-float run (real-time factor = 2 s / median time).
//!
//! Run: `cargo bench --bench ingest`. Throughput is in samples (frames × channels) per second.

// The binary's allocator (src/main.rs), so the figures are what the command line gets.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

use axlediag::{
    CycleKind, GearModel, Housing, ReadOptions, Recording, RecordingReader, SynthConfig, WearClass,
    WearModel, read_recording, synthesize,
};
use std::path::Path;

use axlediag::ingest::{LayoutSource, WavSampleFormat, write_csv, write_wav};

mod common;
use common::FS;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};

const DUR_S: f64 = 60.0;
const BLOCK_S: f64 = 10.0;
const RPM: f64 = 2304.0;
const SYNTH_S: f64 = 2.0;

fn recording() -> Recording {
    common::bench_recording(DUR_S, RPM, 153.0)
}

/// Reads `path` in 10 s blocks into reused buffers; returns the frames read.
fn read_blocks(path: &Path, bufs: &mut [Vec<f64>]) -> usize {
    let mut reader = RecordingReader::open(path, &ReadOptions::default()).expect("open");
    let block = (BLOCK_S * FS) as usize;
    let mut frames = 0;
    loop {
        for b in bufs.iter_mut() {
            b.clear();
        }
        let n = reader.next_block_into(bufs, block).expect("block");
        if n == 0 {
            return frames;
        }
        frames += n;
    }
}

fn read(c: &mut Criterion) {
    let rec = recording();
    let dir = tempfile::tempdir().expect("tempdir");
    let samples = (rec.frames() * rec.channels.len()) as u64;
    let files = [
        ("pcm16_wav", dir.path().join("run16.wav")),
        ("float32_wav", dir.path().join("runf.wav")),
        ("csv_time_s", dir.path().join("run.csv")),
    ];
    write_wav(&files[0].1, &rec, WavSampleFormat::Pcm16).expect("write pcm16");
    write_wav(&files[1].1, &rec, WavSampleFormat::Float32).expect("write float32");
    write_csv(&files[2].1, &rec, true).expect("write csv");
    for (_, p) in &files {
        rec.channel_map().write_sidecar(p).expect("write sidecar");
    }
    let mut g = c.benchmark_group("ingest_60s_11ch_4kHz");
    g.throughput(Throughput::Elements(samples));
    g.sample_size(10);
    for (name, path) in &files {
        // Sanity: the file reads back whole with its sidecar.
        let back = read_recording(path, &ReadOptions::default()).expect("read");
        assert_eq!(back.frames(), rec.frames(), "{name}");
        assert!(matches!(back.layout, LayoutSource::Sidecar(_)), "{name}");
        g.bench_function(format!("{name}/read_recording"), |b| {
            b.iter(|| {
                read_recording(path, &ReadOptions::default())
                    .expect("read")
                    .frames()
            })
        });
        let block = (BLOCK_S * FS) as usize;
        let mut bufs: Vec<Vec<f64>> = (0..rec.channels.len())
            .map(|_| Vec::with_capacity(block))
            .collect();
        g.bench_function(format!("{name}/next_block_into_10s"), |b| {
            b.iter(|| read_blocks(path, &mut bufs))
        });
    }
    g.finish();
}

fn synth(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let base = GearModel::load(&root.join("models/hypoid-9x43.toml")).expect("bundled model");
    let housing = Housing::load(&root.join("models/housing-9x43.toml")).expect("bundled housing");
    let wear = WearModel::load(&root.join("models/wear.toml")).expect("bundled wear mapping");
    let level = wear
        .level(Some(WearClass::Moderate), None)
        .expect("moderate level");
    let model = level
        .apply(&base, &wear.base_error_profile)
        .expect("wear applies");
    let cfg = SynthConfig {
        speed_rpm: RPM,
        torque_nm: 153.0,
        cycle: CycleKind::DriveCoastFloat,
        duration_s: SYNTH_S,
        seed: 7,
        ..SynthConfig::default()
    };
    let mut g = c.benchmark_group("synth");
    g.sample_size(10);
    // Real-time factor = 2 s / the median time.
    g.bench_function("2s_drive_coast_float_2304rpm_moderate", |b| {
        b.iter(|| {
            synthesize(&model, &housing, Some(&level), &cfg)
                .expect("synthesize")
                .recording
                .frames()
        })
    });
    g.finish();
}

criterion_group! {
    name = benches;
    // No criterion plots: they need system fonts, which the bench machine may lack.
    config = Criterion::default().without_plots();
    targets = read, synth
}
criterion_main!(benches);
