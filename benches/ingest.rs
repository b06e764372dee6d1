//! Read throughput of a 60 s, 11-channel, 4 kHz recording (the paper's bench layout) as PCM16
//! WAV, float32 WAV, CSV with a `time_s` column, NI TDMS (one segment, f64 channels) and ASAM
//! MDF4 (one sorted group, f64 time master; f64 values, and 16-bit integers with a linear
//! conversion), each with its sidecar, read whole ([`read_recording`]) and in 10 s blocks
//! ([`RecordingReader::next_block_into`]); and the speed of [`synthesize`] on 2 s of a
//! drive-coast-float run (real-time factor = 2 s / median time).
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

use axlediag::ingest::mdf4::{
    Mdf4Abscissa, Mdf4Column, Mdf4Group, Mdf4Header, Mdf4Master, Mdf4Storage, write_mdf4_groups,
};
use axlediag::ingest::{ChannelSpec, LayoutSource, WavSampleFormat, write_csv, write_wav};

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

/// Stored values of a channel: `physical × sensitivity`, as the CSV writer stores them.
fn stored(rec: &Recording) -> Vec<Vec<f64>> {
    rec.channels
        .iter()
        .map(|c| c.samples.iter().map(|x| x * c.spec.sensitivity).collect())
        .collect()
}

/// `rec` as one TDMS segment: root, group `bench`, one f64 channel each with `wf_increment` and
/// `unit_string`, raw data contiguous.
fn write_tdms(path: &Path, rec: &Recording) {
    let string = |s: &str| [&(s.len() as u32).to_le_bytes()[..], s.as_bytes()].concat();
    let n = rec.frames() as u64;
    let mut meta = ((rec.channels.len() + 2) as u32).to_le_bytes().to_vec();
    for p in ["/", "/'bench'"] {
        meta.extend(string(p));
        meta.extend(0xFFFF_FFFFu32.to_le_bytes());
        meta.extend(0u32.to_le_bytes());
    }
    for c in &rec.channels {
        meta.extend(string(&format!("/'bench'/'{}'", c.spec.name)));
        meta.extend([20u32, 0x0A, 1].iter().flat_map(|x| x.to_le_bytes()));
        meta.extend(n.to_le_bytes());
        meta.extend(2u32.to_le_bytes());
        meta.extend(string("wf_increment"));
        meta.extend(0x0Au32.to_le_bytes());
        meta.extend((1.0 / rec.sample_rate_hz).to_le_bytes());
        meta.extend(string("unit_string"));
        meta.extend(0x20u32.to_le_bytes());
        meta.extend(string(&c.spec.unit));
    }
    let raw: Vec<u8> = stored(rec)
        .iter()
        .flat_map(|v| v.iter().flat_map(|x| x.to_le_bytes()))
        .collect();
    let mut file = b"TDSm".to_vec();
    file.extend(((1u32 << 1) | (1 << 2) | (1 << 3)).to_le_bytes());
    file.extend(4713u32.to_le_bytes());
    file.extend(((meta.len() + raw.len()) as u64).to_le_bytes());
    file.extend((meta.len() as u64).to_le_bytes());
    file.extend(meta);
    file.extend(raw);
    std::fs::write(path, file).expect("write tdms");
}

/// `rec` as one MDF4 channel group with an f64 time master, each channel stored as `storage`
/// says for it.
fn write_mdf4(path: &Path, rec: &Recording, storage: impl Fn(&ChannelSpec) -> Mdf4Storage) {
    let t: Vec<f64> = (0..rec.frames())
        .map(|i| i as f64 / rec.sample_rate_hz)
        .collect();
    let values = stored(rec);
    let columns = rec
        .channels
        .iter()
        .zip(&values)
        .map(|(c, v)| Mdf4Column {
            name: &c.spec.name,
            unit: &c.spec.unit,
            storage: storage(&c.spec),
            values: v,
        })
        .collect();
    let group = Mdf4Group {
        name: "bench",
        comment: "",
        master: Mdf4Master {
            name: "time",
            unit: "s",
            abscissa: Mdf4Abscissa::Time,
            values: &t,
        },
        columns,
    };
    let header = Mdf4Header {
        start_unix_s: None,
        comment: "",
        history: "benches/ingest.rs",
    };
    write_mdf4_groups(path, &[group], &header).expect("write mdf4");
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
        ("tdms_f64", dir.path().join("run.tdms")),
        ("mdf4_f64", dir.path().join("run64.mf4")),
        ("mdf4_i16_linear", dir.path().join("run16.mf4")),
    ];
    write_wav(&files[0].1, &rec, WavSampleFormat::Pcm16).expect("write pcm16");
    write_wav(&files[1].1, &rec, WavSampleFormat::Float32).expect("write float32");
    write_csv(&files[2].1, &rec, true).expect("write csv");
    write_tdms(&files[3].1, &rec);
    write_mdf4(&files[4].1, &rec, |_| Mdf4Storage::Float64);
    // One count = full scale / 32767, as a DAQ front end stores its samples.
    write_mdf4(&files[5].1, &rec, |s| Mdf4Storage::Int16 {
        factor: s.full_scale * s.sensitivity / 32767.0,
    });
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
