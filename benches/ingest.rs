//! Read throughput of a 60 s, 11-channel, 4 kHz recording (the paper's bench layout) as PCM16
//! WAV, float32 WAV and CSV with a `time_s` column, each with its sidecar, read whole
//! ([`read_recording`]) and in 10 s blocks ([`RecordingReader::next_block_into`]); and the speed
//! of [`synthesize`] on 2 s of a drive-coast-float run (real-time factor = 2 s / median time).
//!
//! Run: `cargo bench --bench ingest`. Throughput is in samples (frames × channels) per second.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use axlediag::ingest::{
    Channel, ChannelKind, ChannelMap, LayoutSource, ReadOptions, Recording, RecordingReader,
    WavSampleFormat, read_recording, write_csv, write_wav,
};
use axlediag::model::params::{CycleKind, GearModel};
use axlediag::model::synth::{Housing, SynthConfig, synthesize};
use axlediag::model::wear::{WearClass, WearModel};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};

const FS: f64 = 4000.0;
const DUR_S: f64 = 60.0;
const BLOCK_S: f64 = 10.0;
const RPM: f64 = 2304.0;
const SYNTH_S: f64 = 2.0;

/// Accelerometers and microphones: mesh orders 9, 18, 27 and pinion order 1 plus deterministic
/// noise; torque 153 N·m with 2 % ripple; a 1 pulse/rev TTL tacho. Full scales leave headroom so
/// PCM16 does not clip.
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
        .map(|mut spec| {
            spec.full_scale = match spec.kind {
                ChannelKind::Torque => 500.0,
                ChannelKind::Tacho => 10.0,
                _ => 5.0,
            };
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
                        ChannelKind::Torque => 153.0 + 3.0 * (2.0 * ph).sin() + noise(),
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
        source: PathBuf::new(),
        sample_rate_hz: FS,
        start_time: None,
        axle_serial: None,
        layout: LayoutSource::AssumedPaperBench,
        channels,
    }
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
