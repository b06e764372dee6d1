//! Integration tests of `axlediag::ingest`: round trips, scaling, map lookup, block reading,
//! one test per bad input, fuzzing with arbitrary bytes, and the SpectraQuest real data.

use axlediag::error::IngestError;
use axlediag::{
    Channel, ChannelKind, ChannelMap, Error, ReadOptions, Recording, RecordingReader, Result,
    read_recording, read_recording_from,
};

use axlediag::ingest::{ChannelSpec, LayoutSource, Shaft, WavSampleFormat, write_csv, write_wav};
use proptest::prelude::*;
use std::io::Write;
use std::path::{Path, PathBuf};
use tempfile::TempDir;

// ---------------------------------------------------------------- helpers

fn tmp() -> TempDir {
    tempfile::tempdir().expect("tempdir")
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    std::fs::write(path, bytes).map_err(io(path))
}

/// Writes integer codes (frames × channels) with hound.
fn write_codes(path: &Path, rate: u32, bits: u16, frames: &[Vec<i32>]) {
    let spec = hound::WavSpec {
        channels: frames[0].len() as u16,
        sample_rate: rate,
        bits_per_sample: bits,
        sample_format: hound::SampleFormat::Int,
    };
    let mut w = hound::WavWriter::create(path, spec).expect("create wav");
    for f in frames {
        for &c in f {
            w.write_sample(c).expect("write sample");
        }
    }
    w.finalize().expect("finalize");
}

fn read_codes(path: &Path) -> Vec<i32> {
    let mut r = hound::WavReader::open(path).expect("open wav");
    r.samples::<i32>().map(|s| s.expect("sample")).collect()
}

/// A minimal WAV file built byte by byte: fmt chunk (16 bytes) + data chunk.
fn raw_wav(tag: u16, channels: u16, rate: u32, bits: u16, data: &[u8], data_len: u32) -> Vec<u8> {
    let block_align = channels.wrapping_mul(bits / 8);
    let byte_rate = u32::from(block_align).wrapping_mul(rate);
    let mut v = Vec::new();
    v.extend_from_slice(b"RIFF");
    v.extend_from_slice(&(36 + data.len() as u32).to_le_bytes());
    v.extend_from_slice(b"WAVEfmt ");
    v.extend_from_slice(&16u32.to_le_bytes());
    v.extend_from_slice(&tag.to_le_bytes());
    v.extend_from_slice(&channels.to_le_bytes());
    v.extend_from_slice(&rate.to_le_bytes());
    v.extend_from_slice(&byte_rate.to_le_bytes());
    v.extend_from_slice(&block_align.to_le_bytes());
    v.extend_from_slice(&bits.to_le_bytes());
    v.extend_from_slice(b"data");
    v.extend_from_slice(&data_len.to_le_bytes());
    v.extend_from_slice(data);
    v
}

fn spec(name: &str, kind: ChannelKind, sensitivity: f64, full_scale: f64) -> ChannelSpec {
    let mut s = ChannelSpec::new(name, kind, kind.default_unit());
    s.sensitivity = sensitivity;
    s.full_scale = full_scale;
    if kind == ChannelKind::Tacho {
        s.pulses_per_rev = Some(1);
        s.shaft = Some(Shaft::Pinion);
    }
    s
}

fn map_of(specs: Vec<ChannelSpec>) -> ChannelMap {
    ChannelMap {
        channels: specs,
        sample_rate_hz: None,
        start_time: None,
        axle_serial: None,
        unstated_sensitivity: Vec::new(),
    }
}

fn recording(rate: f64, channels: Vec<(ChannelSpec, Vec<f64>)>) -> Recording {
    Recording {
        source: PathBuf::new(),
        sample_rate_hz: rate,
        start_time: None,
        axle_serial: None,
        layout: LayoutSource::HeaderNames,
        channels: channels
            .into_iter()
            .map(|(spec, samples)| Channel { spec, samples })
            .collect(),
    }
}

/// Three channels with scaling that is not 1, 200 frames of a deterministic pattern.
fn three_channel_recording() -> Recording {
    let n = 200;
    let acc: Vec<f64> = (0..n).map(|i| ((i as f64) * 0.1).sin() * 3.0).collect();
    let mic: Vec<f64> = (0..n).map(|i| ((i as f64) * 0.37).cos() * 0.5).collect();
    let tacho: Vec<f64> = (0..n).map(|i| if i % 20 < 3 { 5.0 } else { 0.0 }).collect();
    recording(
        4000.0,
        vec![
            (
                spec("acc_pinion", ChannelKind::Acceleration, 0.01, 10.0),
                acc,
            ),
            (spec("mic_front", ChannelKind::Sound, 0.0125, 2.0), mic),
            (spec("tacho", ChannelKind::Tacho, 1.0, 10.0), tacho),
        ],
    )
}

fn opts() -> ReadOptions {
    ReadOptions::default()
}

fn assert_close(a: &[f64], b: &[f64], rel: f64) {
    assert_eq!(a.len(), b.len(), "lengths differ");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= rel * x.abs().max(y.abs()).max(1e-300),
            "sample {i}: {x} vs {y}"
        );
    }
}

/// Asserts that the message names the file and contains every `needle`.
fn assert_names(err: &Error, file: &str, needles: &[&str]) {
    let msg = err.to_string();
    assert!(
        msg.contains(file),
        "message `{msg}` lacks file name `{file}`"
    );
    for n in needles {
        assert!(msg.contains(n), "message `{msg}` lacks `{n}`");
    }
}

// ---------------------------------------------------------------- WAV round trips

fn pcm_round_trip(bits: u16, format: WavSampleFormat) -> Result<()> {
    let dir = tmp();
    let src = dir.path().join("src.wav");
    let max = (1i64 << (bits - 1)) - 1;
    let min = -(1i64 << (bits - 1));
    let frames: Vec<Vec<i32>> = (0..300i64)
        .map(|i| {
            let a = match i {
                0 => max,
                1 => min,
                _ => (i * 7919 * (max / 1000 + 1)) % max,
            };
            vec![a as i32, (-(a / 3)) as i32, ((i % 5) - 2) as i32]
        })
        .collect();
    write_codes(&src, 4000, bits, &frames);
    let map = map_of(vec![
        spec("acc_pinion", ChannelKind::Acceleration, 0.01, 5.0),
        spec("torque_in", ChannelKind::Torque, 0.002, 10.0),
        spec("mic_front", ChannelKind::Sound, 0.0125, 1.0),
    ]);
    map.write_sidecar(&src)?;
    let rec = read_recording(&src, &opts())?;
    assert_eq!(rec.frames(), 300);
    let out = dir.path().join("out.wav");
    write_wav(&out, &rec, format)?;
    let expected: Vec<i32> = frames.concat();
    assert_eq!(read_codes(&out), expected);
    Ok(())
}

#[test]
fn pcm16_round_trip_is_bit_exact() -> Result<()> {
    pcm_round_trip(16, WavSampleFormat::Pcm16)
}

#[test]
fn pcm24_round_trip_is_bit_exact() -> Result<()> {
    pcm_round_trip(24, WavSampleFormat::Pcm24)
}

#[test]
fn pcm32_round_trip_is_bit_exact() -> Result<()> {
    pcm_round_trip(32, WavSampleFormat::Pcm32)
}

#[test]
fn float32_round_trip_keeps_every_f32_sample() -> Result<()> {
    let dir = tmp();
    let path = dir.path().join("f.wav");
    let mut rec = three_channel_recording();
    // Make every physical value exactly representable after the f32 step.
    for c in &mut rec.channels {
        let g = c.spec.sensitivity / c.spec.full_scale;
        for x in &mut c.samples {
            *x = f64::from((*x * g) as f32) / g;
        }
    }
    write_wav(&path, &rec, WavSampleFormat::Float32)?;
    rec.channel_map().write_sidecar(&path)?;
    let back = read_recording(&path, &opts())?;
    assert_eq!(back.sample_rate_hz, 4000.0);
    assert_eq!(back.frames(), rec.frames());
    for (a, b) in rec.channels.iter().zip(&back.channels) {
        assert_eq!(a.spec, b.spec);
        assert_close(&a.samples, &b.samples, 1e-15);
    }
    Ok(())
}

#[test]
fn pcm_write_clips_beyond_full_scale() -> Result<()> {
    let dir = tmp();
    let path = dir.path().join("clip.wav");
    let rec = recording(
        1000.0,
        vec![(
            spec("acc", ChannelKind::Acceleration, 1.0, 1.0),
            vec![2.0, -2.0, 0.5],
        )],
    );
    write_wav(&path, &rec, WavSampleFormat::Pcm16)?;
    assert_eq!(read_codes(&path), vec![32767, -32768, 16384]);
    Ok(())
}

// ---------------------------------------------------------------- scaling

#[test]
fn wav_code_maps_to_physical_through_full_scale_and_sensitivity() -> Result<()> {
    // 16-bit code 16384 = 0.5 of full scale; full scale 0.2 V → 0.1 V;
    // 10 mV/(m/s²) → 10 m/s².
    let dir = tmp();
    let path = dir.path().join("acc.wav");
    write_codes(&path, 4000, 16, &[vec![16384], vec![-16384]]);
    map_of(vec![spec(
        "acc_pinion",
        ChannelKind::Acceleration,
        0.01,
        0.2,
    )])
    .write_sidecar(&path)?;
    let rec = read_recording(&path, &opts())?;
    let acc = rec
        .channel("acc_pinion")
        .map(|c| c.samples.clone())
        .unwrap_or_default();
    assert_close(&acc, &[10.0, -10.0], 1e-12);
    Ok(())
}

#[test]
fn csv_raw_value_is_divided_by_sensitivity() -> Result<()> {
    // 0.1 V at 10 mV/(m/s²) → 10 m/s²; 0.0125 V at 12.5 mV/Pa (B&K 4197) → 1 Pa.
    let dir = tmp();
    let path = dir.path().join("scaled.csv");
    write_file(&path, b"acc_pinion,mic_front\n0.1,0.0125\n-0.2,0.025\n")?;
    let mut map = map_of(vec![
        spec("acc_pinion", ChannelKind::Acceleration, 0.01, 99.0),
        spec("mic_front", ChannelKind::Sound, 0.0125, 99.0),
    ]);
    map.sample_rate_hz = Some(4000.0);
    map.write_sidecar(&path)?;
    let rec = read_recording(&path, &opts())?;
    assert_close(&rec.channels[0].samples, &[10.0, -20.0], 1e-12);
    assert_close(&rec.channels[1].samples, &[1.0, 2.0], 1e-12);
    assert_eq!(rec.sample_rate_hz, 4000.0);
    Ok(())
}

// ---------------------------------------------------------------- CSV round trips

fn csv_round_trip(name: &str, with_time: bool) -> Result<()> {
    let dir = tmp();
    let path = dir.path().join(name);
    let rec = three_channel_recording();
    write_csv(&path, &rec, with_time)?;
    let mut map = rec.channel_map();
    map.sample_rate_hz = None;
    map.write_sidecar(&path)?;
    let o = ReadOptions {
        channel_map: None,
        rate_hz: if with_time { None } else { Some(4000.0) },
    };
    let back = read_recording(&path, &o)?;
    assert!(
        (back.sample_rate_hz - 4000.0).abs() < 4000.0 * 1e-9,
        "rate {}",
        back.sample_rate_hz
    );
    assert_eq!(back.frames(), rec.frames());
    assert_eq!(
        back.layout,
        LayoutSource::Sidecar(ChannelMap::sidecar_path_for(&path))
    );
    for (a, b) in rec.channels.iter().zip(&back.channels) {
        assert_eq!(a.spec.name, b.spec.name);
        assert_close(&a.samples, &b.samples, 1e-14);
    }
    Ok(())
}

#[test]
fn csv_round_trip_with_time_column_recovers_rate_and_samples() -> Result<()> {
    csv_round_trip("t.csv", true)
}

#[test]
fn csv_round_trip_without_time_column_uses_given_rate() -> Result<()> {
    csv_round_trip("nt.csv", false)
}

#[test]
fn gzip_csv_round_trip_matches() -> Result<()> {
    csv_round_trip("g.csv.gz", true)
}

#[test]
fn semicolon_delimiter_with_decimal_comma_is_read() -> Result<()> {
    let dir = tmp();
    let path = dir.path().join("semi.csv");
    write_file(
        &path,
        b"time_s;acc_x;mic_1\n0;1,5;-2\n0,0025;2,5;3\n0,005;-0,5;4\n",
    )?;
    let rec = read_recording(&path, &opts())?;
    assert_eq!(rec.layout, LayoutSource::HeaderNames);
    assert_eq!(rec.sample_rate_hz, 400.0);
    assert_eq!(rec.channels[0].samples, vec![1.5, 2.5, -0.5]);
    assert_eq!(rec.channels[1].spec.kind, ChannelKind::Sound);
    assert_eq!(rec.channels[1].samples, vec![-2.0, 3.0, 4.0]);
    Ok(())
}

#[test]
fn common_time_column_names_give_the_rate_in_seconds_or_milliseconds() -> Result<()> {
    let dir = tmp();
    for (header, step) in [
        ("Time [s]", "0.00025"),
        ("time", "0.00025"),
        ("t", "0.00025"),
        ("TIME (s)", "0.00025"),
        ("time_ms", "0.25"),
        ("Time [ms]", "0.25"),
    ] {
        let path = dir.path().join("t.csv");
        let rows: String = (0..8)
            .map(|i| {
                let t: f64 = step.parse::<f64>().unwrap() * i as f64;
                format!("{t},{}\n", i as f64 * 0.5)
            })
            .collect();
        write_file(&path, format!("{header},acc_x\n{rows}").as_bytes())?;
        let rec = read_recording(&path, &opts())?;
        assert!(
            (rec.sample_rate_hz - 4000.0).abs() < 1e-6,
            "{header}: {} Hz",
            rec.sample_rate_hz
        );
        assert_eq!(rec.channels.len(), 1, "{header}: the time is not a channel");
        assert_eq!(rec.channels[0].spec.name, "acc_x");
    }
    Ok(())
}

#[test]
fn tab_delimiter_is_read() -> Result<()> {
    let dir = tmp();
    let path = dir.path().join("tab.csv");
    write_file(&path, b"acc_a\ttorque_in\ttacho\n1\t2\t0\n3\t4\t5\n")?;
    let rec = read_recording(
        &path,
        &ReadOptions {
            channel_map: None,
            rate_hz: Some(100.0),
        },
    )?;
    assert_eq!(rec.channels.len(), 3);
    assert_eq!(rec.channels[1].samples, vec![2.0, 4.0]);
    assert_eq!(rec.channels[1].spec.kind, ChannelKind::Torque);
    assert_eq!(rec.channels[2].spec.kind, ChannelKind::Tacho);
    assert_eq!(rec.duration_s(), 0.02);
    Ok(())
}

#[test]
fn csv_map_matches_columns_by_name_not_order() -> Result<()> {
    let dir = tmp();
    let path = dir.path().join("order.csv");
    write_file(&path, b"b,time_s,a\n1,0,10\n2,0.005,20\n")?;
    map_of(vec![
        spec("a", ChannelKind::Acceleration, 1.0, 1.0),
        spec("b", ChannelKind::Torque, 2.0, 1.0),
    ])
    .write_sidecar(&path)?;
    let rec = read_recording(&path, &opts())?;
    assert_eq!(rec.channels[0].spec.name, "a");
    assert_eq!(rec.channels[0].samples, vec![10.0, 20.0]);
    assert_eq!(rec.channels[1].samples, vec![0.5, 1.0]);
    assert_eq!(rec.sample_rate_hz, 200.0);
    Ok(())
}

#[test]
fn time_column_printed_to_six_decimals_is_accepted_at_12800_hz() -> Result<()> {
    // 12.8 kHz: dt = 78.125 µs, printed 0.000078 / 0.000156 / 0.000234 …: steps alternate.
    let dir = tmp();
    let path = dir.path().join("coarse.csv");
    let mut text = String::from("time_s,acc_1\n");
    for i in 0..2000 {
        text.push_str(&format!("{:.6},{}\n", i as f64 / 12800.0, i % 7));
    }
    write_file(&path, text.as_bytes())?;
    let rec = read_recording(
        &path,
        &ReadOptions {
            channel_map: None,
            rate_hz: Some(12800.0),
        },
    )?;
    assert_eq!(rec.sample_rate_hz, 12800.0);
    assert_eq!(rec.frames(), 2000);
    Ok(())
}

// ---------------------------------------------------------------- map lookup

#[test]
fn eleven_channel_wav_without_sidecar_reports_assumed_paper_bench() -> Result<()> {
    let dir = tmp();
    let path = dir.path().join("bench.wav");
    let frames: Vec<Vec<i32>> = (0..10)
        .map(|i| (0..11).map(|c| i * 100 + c).collect())
        .collect();
    write_codes(&path, 4000, 16, &frames);
    let rec = read_recording(&path, &opts())?;
    assert_eq!(rec.layout, LayoutSource::AssumedPaperBench);
    assert!(rec.layout.is_assumed());
    assert_eq!(rec.channels.len(), 11);
    assert_eq!(rec.channels[0].spec.name, "acc_pinion");
    let tacho = rec
        .first_of_kind(ChannelKind::Tacho)
        .map(|c| c.spec.clone());
    assert_eq!(tacho.as_ref().map(|t| t.name.as_str()), Some("tacho"));
    assert_eq!(tacho.and_then(|t| t.pulses_per_rev), Some(1));
    assert_eq!(rec.channels_of_kind(ChannelKind::Sound).count(), 4);
    // Values are taken as physical units: code / 2^15.
    assert_eq!(rec.channels[3].samples[1], 103.0 / 32768.0);
    Ok(())
}

#[test]
fn explicit_map_wins_over_sidecar() -> Result<()> {
    let dir = tmp();
    let path = dir.path().join("run.wav");
    write_codes(&path, 4000, 16, &[vec![100, 200]]);
    let sidecar = map_of(vec![
        spec("side_a", ChannelKind::Acceleration, 1.0, 1.0),
        spec("side_b", ChannelKind::Acceleration, 1.0, 1.0),
    ]);
    sidecar.write_sidecar(&path)?;
    let explicit_path = dir.path().join("explicit.toml");
    map_of(vec![
        spec("exp_a", ChannelKind::Torque, 1.0, 1.0),
        spec("exp_b", ChannelKind::Sound, 1.0, 1.0),
    ])
    .save(&explicit_path)?;

    let via_sidecar = read_recording(&path, &opts())?;
    assert_eq!(
        via_sidecar.layout,
        LayoutSource::Sidecar(dir.path().join("run.toml"))
    );
    assert_eq!(via_sidecar.channels[0].spec.name, "side_a");

    let o = ReadOptions {
        channel_map: Some(explicit_path.clone()),
        rate_hz: None,
    };
    let via_explicit = read_recording(&path, &o)?;
    assert_eq!(via_explicit.layout, LayoutSource::Explicit(explicit_path));
    assert_eq!(via_explicit.channels[0].spec.name, "exp_a");
    assert_eq!(via_explicit.channels[1].spec.kind, ChannelKind::Sound);
    Ok(())
}

#[test]
fn sidecar_of_csv_gz_is_stem_dot_toml() {
    assert_eq!(
        ChannelMap::sidecar_path_for(Path::new("/d/x.csv.gz")),
        PathBuf::from("/d/x.toml")
    );
    assert_eq!(
        ChannelMap::sidecar_path_for(Path::new("/d/run.1.wav")),
        PathBuf::from("/d/run.1.toml")
    );
    assert_eq!(
        ChannelMap::sidecar_path_for(Path::new("a.CSV")),
        PathBuf::from("a.toml")
    );
}

#[test]
fn channel_map_toml_round_trip_is_lossless() -> Result<()> {
    let mut map = ChannelMap::paper_bench();
    map.sample_rate_hz = Some(4000.0);
    map.start_time = Some("2024-05-01T08:30:00.5+02:00".to_string());
    map.axle_serial = Some("AX \"42\"\\7".to_string());
    map.channels[0].sensitivity = 1.0e-5;
    map.channels[0].full_scale = 12.5;
    map.channels[0].position = Some("pinion bearing, vertical".to_string());
    map.channels[10].shaft = Some(Shaft::Gear);
    let text = map.to_toml_string();
    let back = ChannelMap::from_toml_str(&text, Path::new("rt.toml"))?;
    assert_eq!(back, map);
    Ok(())
}

#[test]
fn files_whose_names_say_no_kind_are_read_as_accelerometers_and_reported_as_assumed() -> Result<()>
{
    // A bench that records vibration only: CSV columns `a1,a2`, a mono WAV. No map: every channel
    // an accelerometer in the file's own units, sensitivity 1, and the layout says it is assumed.
    let dir = tmp();
    let path = dir.path().join("anon.csv");
    write_file(&path, b"a1,a2\n1,2\n3,4\n")?;
    let rec = read_recording(
        &path,
        &ReadOptions {
            channel_map: None,
            rate_hz: Some(1000.0),
        },
    )?;
    assert_eq!(rec.layout, LayoutSource::AssumedAccelerometers);
    assert!(rec.layout.is_assumed());
    let names: Vec<&str> = rec.channels.iter().map(|c| c.spec.name.as_str()).collect();
    assert_eq!(names, ["a1", "a2"]);
    assert!(
        rec.channels
            .iter()
            .all(|c| c.spec.kind == ChannelKind::Acceleration
                && c.spec.sensitivity == 1.0
                && c.spec.role.is_none())
    );
    assert_eq!(rec.channels[1].samples, [2.0, 4.0]);
    let wav = dir.path().join("mono.wav");
    write_codes(&wav, 25_600, 16, &[vec![16384], vec![-16384]]);
    let rec = read_recording(&wav, &ReadOptions::default())?;
    assert_eq!(rec.layout, LayoutSource::AssumedAccelerometers);
    assert_eq!(rec.channels.len(), 1);
    assert_eq!(rec.channels[0].spec.name, "acc_1");
    assert_eq!(rec.channels[0].samples, [0.5, -0.5]);
    // Some names saying a kind and some not is ambiguous: a map is needed, and the error says so.
    let mixed = dir.path().join("mixed.csv");
    write_file(&mixed, b"torque_in,a2\n1,2\n")?;
    let err = read_recording(
        &mixed,
        &ReadOptions {
            channel_map: None,
            rate_hz: Some(1000.0),
        },
    )
    .expect_err("a map is needed");
    assert!(
        matches!(err, Error::Ingest(IngestError::ChannelMap { .. })),
        "{err:?}"
    );
    assert_names(
        &err,
        "mixed.csv",
        &["torque_in, a2", "channel map is needed"],
    );
    Ok(())
}

#[test]
fn a_map_without_sensitivity_is_read_as_recorded_with_a_warning_naming_the_channels() -> Result<()>
{
    let dir = tmp();
    let path = dir.path().join("run.csv");
    write_file(&path, b"acc_pinion,tacho\n1,0\n2,5\n")?;
    let map = dir.path().join("map.toml");
    let text = "sample_rate_hz = 1000.0\n[[channel]]\nname = \"acc_pinion\"\nkind = \"acceleration\"\n\
                [[channel]]\nname = \"tacho\"\nkind = \"tacho\"\npulses_per_rev = 1\n";
    write_file(&map, text.as_bytes())?;
    let opts = ReadOptions {
        channel_map: Some(map.clone()),
        rate_hz: None,
    };
    let reader = axlediag::ingest::RecordingReader::open(&path, &opts)?;
    let w = &reader.info().warnings;
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(
        w[0].contains("`acc_pinion`") && !w[0].contains("`tacho`"),
        "{w:?}"
    );
    assert_eq!(reader.into_recording()?.channels[0].samples, [1.0, 2.0]);
    // Stated, no warning.
    write_file(
        &map,
        text.replace(
            "kind = \"acceleration\"",
            "kind = \"acceleration\"\nsensitivity = 10.0",
        )
        .as_bytes(),
    )?;
    let reader = axlediag::ingest::RecordingReader::open(&path, &opts)?;
    assert!(reader.info().warnings.is_empty());
    assert_eq!(reader.into_recording()?.channels[0].samples, [0.1, 0.2]);
    Ok(())
}

#[test]
fn map_rate_disagreeing_with_wav_header_is_rate_mismatch() -> Result<()> {
    let dir = tmp();
    let path = dir.path().join("rate.wav");
    write_codes(&path, 4000, 16, &[vec![1]]);
    let mut map = map_of(vec![spec("acc", ChannelKind::Acceleration, 1.0, 1.0)]);
    map.sample_rate_hz = Some(48000.0);
    map.write_sidecar(&path)?;
    let err = read_recording(&path, &opts()).expect_err("mismatch");
    assert!(
        matches!(err, Error::Ingest(IngestError::SampleRateMismatch { .. })),
        "{err:?}"
    );
    assert_names(&err, "rate.wav", &["48000", "4000"]);
    Ok(())
}

// ---------------------------------------------------------------- block reader

fn blocks_equal_whole(path: &Path, o: &ReadOptions) -> Result<()> {
    let whole = read_recording(path, o)?;
    let mut reader = RecordingReader::open(path, o)?;
    assert_eq!(reader.info().sample_rate_hz, whole.sample_rate_hz);
    let mut got: Vec<Vec<f64>> = vec![Vec::new(); whole.channels.len()];
    while let Some(block) = reader.next_block(7)? {
        assert!(block[0].len() <= 7);
        for (g, b) in got.iter_mut().zip(block) {
            g.extend(b);
        }
    }
    assert_eq!(reader.frames_read(), whole.frames() as u64);
    for (g, c) in got.iter().zip(&whole.channels) {
        assert_eq!(g, &c.samples);
    }
    Ok(())
}

#[test]
fn block_reader_gives_same_samples_as_whole_file_read() -> Result<()> {
    let dir = tmp();
    let rec = three_channel_recording();
    let wav = dir.path().join("b.wav");
    write_wav(&wav, &rec, WavSampleFormat::Pcm24)?;
    rec.channel_map().write_sidecar(&wav)?;
    let info_frames = RecordingReader::open(&wav, &opts())?.info().total_frames;
    assert_eq!(info_frames, Some(200));
    blocks_equal_whole(&wav, &opts())?;
    let csv = dir.path().join("c.csv.gz");
    write_csv(&csv, &rec, true)?;
    blocks_equal_whole(&csv, &opts())
}

// ---------------------------------------------------------------- bad WAV input

fn read_err(path: &Path) -> Error {
    read_recording(path, &opts()).expect_err("bad input must be an error")
}

#[test]
fn truncated_wav_header_is_wav_header_truncated() -> Result<()> {
    let dir = tmp();
    let path = dir.path().join("cut.wav");
    let full = raw_wav(1, 1, 4000, 16, &[0; 8], 8);
    write_file(&path, &full[..20])?;
    let err = read_err(&path);
    assert!(
        matches!(
            err,
            Error::Ingest(IngestError::WavHeaderTruncated { file_bytes: 20, .. })
        ),
        "{err:?}"
    );
    assert_names(&err, "cut.wav", &["20 bytes", "fmt chunk"]);
    Ok(())
}

#[test]
fn data_chunk_longer_than_file_is_truncated() -> Result<()> {
    let dir = tmp();
    let path = dir.path().join("long.wav");
    // Header promises 1000 frames of 2 bytes; the file holds 4.
    write_file(&path, &raw_wav(1, 1, 4000, 16, &[0; 8], 2000))?;
    map_of(vec![spec("acc", ChannelKind::Acceleration, 1.0, 1.0)]).write_sidecar(&path)?;
    let err = read_err(&path);
    assert!(
        matches!(
            err,
            Error::Ingest(IngestError::Truncated {
                expected_frames: 1000,
                actual_frames: 4,
                ..
            })
        ),
        "{err:?}"
    );
    assert_names(&err, "long.wav", &["1000", "holds 4"]);
    Ok(())
}

#[test]
fn eight_bit_pcm_is_unsupported_sample_format() -> Result<()> {
    let dir = tmp();
    let path = dir.path().join("u8.wav");
    write_file(&path, &raw_wav(1, 1, 4000, 8, &[128; 4], 4))?;
    let err = read_err(&path);
    assert!(
        matches!(
            err,
            Error::Ingest(IngestError::UnsupportedSampleFormat { bits: 8, .. })
        ),
        "{err:?}"
    );
    assert_names(&err, "u8.wav", &["8-bit integer PCM"]);
    Ok(())
}

#[test]
fn float64_wav_is_unsupported_sample_format() -> Result<()> {
    let dir = tmp();
    let path = dir.path().join("f64.wav");
    write_file(&path, &raw_wav(3, 1, 4000, 64, &[0; 16], 16))?;
    let err = read_err(&path);
    assert!(
        matches!(
            err,
            Error::Ingest(IngestError::UnsupportedSampleFormat { bits: 64, .. })
        ),
        "{err:?}"
    );
    assert_names(&err, "f64.wav", &["64-bit IEEE float"]);
    Ok(())
}

#[test]
fn zero_channel_wav_is_zero_channels() -> Result<()> {
    let dir = tmp();
    let path = dir.path().join("noch.wav");
    write_file(&path, &raw_wav(1, 0, 4000, 16, &[0; 4], 4))?;
    let err = read_err(&path);
    assert!(
        matches!(err, Error::Ingest(IngestError::ZeroChannels { .. })),
        "{err:?}"
    );
    assert_names(&err, "noch.wav", &["0 channels"]);
    Ok(())
}

#[test]
fn zero_rate_wav_is_zero_sample_rate() -> Result<()> {
    let dir = tmp();
    let path = dir.path().join("norate.wav");
    write_file(&path, &raw_wav(1, 1, 0, 16, &[0; 4], 4))?;
    let err = read_err(&path);
    assert!(
        matches!(err, Error::Ingest(IngestError::ZeroSampleRate { .. })),
        "{err:?}"
    );
    assert_names(&err, "norate.wav", &["0 Hz"]);
    Ok(())
}

/// A 32-bit float WAV of interleaved (acc_pinion, mic_front) frames at 4 kHz, with its sidecar.
fn write_pinion_mic_float_wav(path: &Path, interleaved: &[f32]) -> Result<()> {
    let data: Vec<u8> = interleaved.iter().flat_map(|x| x.to_le_bytes()).collect();
    let data_len = u32::try_from(data.len()).expect("a small test file");
    write_file(path, &raw_wav(3, 2, 4000, 32, &data, data_len))?;
    map_of(vec![
        spec("acc_pinion", ChannelKind::Acceleration, 1.0, 1.0),
        spec("mic_front", ChannelKind::Sound, 1.0, 1.0),
    ])
    .write_sidecar(path)?;
    Ok(())
}

#[test]
fn nan_in_float_wav_is_non_finite_sample_with_channel_and_index() -> Result<()> {
    let dir = tmp();
    let path = dir.path().join("nan.wav");
    write_pinion_mic_float_wav(&path, &[0.5, 0.25, -0.5, f32::NAN])?;
    let err = read_err(&path);
    assert!(
        matches!(&err, Error::Ingest(IngestError::NonFiniteSample { channel, index: 1, value, .. })
            if channel == "mic_front" && value.is_nan()),
        "{err:?}"
    );
    assert_names(&err, "nan.wav", &["mic_front", "sample 1", "NaN"]);
    Ok(())
}

#[test]
fn the_first_bad_float_sample_in_file_order_is_reported() -> Result<()> {
    // Frames of (acc_pinion, mic_front): an infinity in mic_front at frame 1 comes before a NaN
    // in acc_pinion at frame 2, although acc_pinion is the first channel.
    let dir = tmp();
    let path = dir.path().join("two_bad.wav");
    write_pinion_mic_float_wav(&path, &[0.5, 0.25, -0.5, f32::INFINITY, f32::NAN, 0.1])?;
    let err = read_err(&path);
    assert!(
        matches!(&err, Error::Ingest(IngestError::NonFiniteSample { channel, index: 1, value, .. })
            if channel == "mic_front" && value.is_infinite()),
        "{err:?}"
    );
    Ok(())
}

#[test]
fn wav_file_with_map_of_wrong_channel_count_is_count_mismatch() -> Result<()> {
    let dir = tmp();
    let path = dir.path().join("three.wav");
    write_codes(&path, 4000, 16, &[vec![1, 2, 3]]);
    map_of(vec![
        spec("a", ChannelKind::Acceleration, 1.0, 1.0),
        spec("b", ChannelKind::Acceleration, 1.0, 1.0),
    ])
    .write_sidecar(&path)?;
    let err = read_err(&path);
    assert!(
        matches!(
            err,
            Error::Ingest(IngestError::ChannelCountMismatch {
                expected: 2,
                actual: 3,
                ..
            })
        ),
        "{err:?}"
    );
    assert_names(&err, "three.wav", &["lists 2 channels", "has 3"]);
    Ok(())
}

#[test]
fn non_wav_bytes_are_wav_format_error() -> Result<()> {
    let dir = tmp();
    let path = dir.path().join("text.wav");
    write_file(&path, b"this is not a wave file at all")?;
    let err = read_err(&path);
    assert!(
        matches!(err, Error::Ingest(IngestError::WavFormat { .. })),
        "{err:?}"
    );
    assert_names(&err, "text.wav", &["RIFF"]);
    Ok(())
}

// ---------------------------------------------------------------- bad CSV input

fn write_csv_text(dir: &TempDir, name: &str, text: &str) -> Result<PathBuf> {
    let path = dir.path().join(name);
    write_file(&path, text.as_bytes())?;
    Ok(path)
}

#[test]
fn ragged_csv_row_is_csv_ragged_with_line() -> Result<()> {
    let dir = tmp();
    let path = write_csv_text(&dir, "ragged.csv", "time_s,acc_x\n0,1\n0.5,2,7\n1,3\n")?;
    let err = read_err(&path);
    assert!(
        matches!(
            err,
            Error::Ingest(IngestError::CsvRagged {
                line: 3,
                expected_fields: 2,
                actual_fields: 3,
                ..
            })
        ),
        "{err:?}"
    );
    assert_names(&err, "ragged.csv", &["line 3", "3 fields", "expected 2"]);
    Ok(())
}

#[test]
fn non_numeric_csv_cell_is_named_with_line_and_column() -> Result<()> {
    let dir = tmp();
    let path = write_csv_text(&dir, "text.csv", "time_s,acc_x,mic_1\n0,1,2\n0.5,abc,3\n")?;
    let err = read_err(&path);
    assert!(
        matches!(&err, Error::Ingest(IngestError::CsvNonNumeric { line: 3, column, value, .. })
        if column == "acc_x" && value == "abc"),
        "{err:?}"
    );
    assert_names(&err, "text.csv", &["line 3", "acc_x", "`abc`"]);
    Ok(())
}

#[test]
fn infinite_csv_value_is_non_finite_sample() -> Result<()> {
    let dir = tmp();
    let path = write_csv_text(&dir, "inf.csv", "acc_x\n1\n2\ninf\n")?;
    let err = read_recording(
        &path,
        &ReadOptions {
            channel_map: None,
            rate_hz: Some(1000.0),
        },
    )
    .expect_err("inf");
    assert!(
        matches!(
            err,
            Error::Ingest(IngestError::NonFiniteSample { index: 2, .. })
        ),
        "{err:?}"
    );
    assert_names(&err, "inf.csv", &["acc_x", "sample 2", "inf"]);
    Ok(())
}

#[test]
fn non_uniform_time_column_is_rejected_with_line() -> Result<()> {
    let dir = tmp();
    let path = write_csv_text(
        &dir,
        "jitter.csv",
        "time_s,acc_x\n0.00000,1\n0.00025,1\n0.00050,1\n0.00090,1\n0.00115,1\n",
    )?;
    let err = read_err(&path);
    assert!(
        matches!(
            err,
            Error::Ingest(IngestError::NonUniformTime { line: 5, .. })
        ),
        "{err:?}"
    );
    assert_names(&err, "jitter.csv", &["line 5", "0.0004", "0.00025"]);
    Ok(())
}

#[test]
fn csv_without_time_column_or_rate_is_missing_sample_rate() -> Result<()> {
    let dir = tmp();
    let path = write_csv_text(&dir, "norate.csv", "acc_x,mic_1\n1,2\n")?;
    let err = read_err(&path);
    assert!(
        matches!(err, Error::Ingest(IngestError::MissingSampleRate { .. })),
        "{err:?}"
    );
    assert_names(&err, "norate.csv", &["time_s", "--rate"]);
    Ok(())
}

#[test]
fn duplicate_csv_header_name_is_duplicate_channel() -> Result<()> {
    let dir = tmp();
    let path = write_csv_text(&dir, "dup.csv", "acc_x,acc_x\n1,2\n")?;
    let err = read_err(&path);
    assert!(
        matches!(&err, Error::Ingest(IngestError::DuplicateChannel { name, .. }) if name == "acc_x"),
        "{err:?}"
    );
    assert_names(&err, "dup.csv", &["acc_x"]);
    Ok(())
}

#[test]
fn empty_csv_file_is_csv_format_error() -> Result<()> {
    let dir = tmp();
    let path = write_csv_text(&dir, "empty.csv", "")?;
    let err = read_err(&path);
    assert!(
        matches!(err, Error::Ingest(IngestError::CsvFormat { line: 1, .. })),
        "{err:?}"
    );
    assert_names(&err, "empty.csv", &["header"]);
    Ok(())
}

#[test]
fn unknown_extension_is_invalid_argument() {
    let err = read_recording(Path::new("/nowhere/run.mp3"), &opts()).expect_err("mp3");
    assert!(matches!(err, Error::InvalidArgument { .. }), "{err:?}");
    assert_names(&err, "run.mp3", &[".wav, .csv, .csv.gz"]);
}

#[test]
fn bad_rate_option_is_invalid_argument() -> Result<()> {
    let dir = tmp();
    let path = write_csv_text(&dir, "neg.csv", "acc_x\n1\n")?;
    let err = read_recording(
        &path,
        &ReadOptions {
            channel_map: None,
            rate_hz: Some(-4000.0),
        },
    )
    .expect_err("negative rate");
    assert!(matches!(err, Error::InvalidArgument { .. }), "{err:?}");
    assert!(err.to_string().contains("-4000"), "{err}");
    Ok(())
}

// ---------------------------------------------------------------- bad maps

/// Writes `toml` as the sidecar of a 2-column CSV and returns the read error.
fn map_err_for(dir: &TempDir, csv_name: &str, toml: &str) -> Result<Error> {
    let path = write_csv_text(dir, csv_name, "time_s,acc_a,acc_b\n0,1,2\n1,3,4\n")?;
    let sidecar = ChannelMap::sidecar_path_for(&path);
    write_file(&sidecar, toml.as_bytes())?;
    Ok(read_err(&path))
}

const GOOD_B: &str = "[[channel]]\nname = \"acc_b\"\nkind = \"acceleration\"\n";

#[test]
fn sidecar_naming_a_missing_channel_is_map_channel_missing() -> Result<()> {
    let dir = tmp();
    let toml = format!("[[channel]]\nname = \"acc_z\"\nkind = \"acceleration\"\n{GOOD_B}");
    let err = map_err_for(&dir, "miss.csv", &toml)?;
    assert!(
        matches!(&err, Error::Ingest(IngestError::MapChannelMissing { channel, .. }) if channel == "acc_z"),
        "{err:?}"
    );
    assert_names(&err, "miss.csv", &["acc_z", "available: acc_a, acc_b"]);
    Ok(())
}

#[test]
fn duplicate_names_in_map_are_duplicate_channel() -> Result<()> {
    let dir = tmp();
    let err = map_err_for(&dir, "dupmap.csv", &format!("{GOOD_B}{GOOD_B}"))?;
    assert!(
        matches!(&err, Error::Ingest(IngestError::DuplicateChannel { name, .. }) if name == "acc_b"),
        "{err:?}"
    );
    assert_names(&err, "dupmap.toml", &["acc_b"]);
    Ok(())
}

#[test]
fn csv_map_with_fewer_channels_than_file_is_count_mismatch() -> Result<()> {
    let dir = tmp();
    let err = map_err_for(&dir, "few.csv", GOOD_B)?;
    assert!(
        matches!(
            err,
            Error::Ingest(IngestError::ChannelCountMismatch {
                expected: 1,
                actual: 2,
                ..
            })
        ),
        "{err:?}"
    );
    assert_names(&err, "few.csv", &["1 channels", "has 2"]);
    Ok(())
}

#[test]
fn misspelt_kind_lists_the_allowed_kinds() -> Result<()> {
    let dir = tmp();
    let toml = format!("[[channel]]\nname = \"acc_a\"\nkind = \"accel\"\n{GOOD_B}");
    let err = map_err_for(&dir, "kind.csv", &toml)?;
    assert!(
        matches!(&err, Error::Ingest(IngestError::ChannelMap { key, .. }) if key == "channel[0].kind"),
        "{err:?}"
    );
    assert_names(
        &err,
        "kind.toml",
        &["`accel`", "acceleration, torque, sound, tacho"],
    );
    Ok(())
}

#[test]
fn non_positive_sensitivity_is_rejected() -> Result<()> {
    let dir = tmp();
    let toml = format!(
        "[[channel]]\nname = \"acc_a\"\nkind = \"acceleration\"\nsensitivity = -10.0\n{GOOD_B}"
    );
    let err = map_err_for(&dir, "sens.csv", &toml)?;
    assert!(
        matches!(&err, Error::Ingest(IngestError::ChannelMap { key, .. }) if key == "channel[0].sensitivity"),
        "{err:?}"
    );
    assert_names(&err, "sens.toml", &["-10", "acc_a", "> 0"]);
    Ok(())
}

#[test]
fn unknown_key_in_map_is_named() -> Result<()> {
    let dir = tmp();
    let toml = format!("{GOOD_B}sensitivty = 2.0\n");
    let err = map_err_for(&dir, "typo.csv", &toml)?;
    assert!(
        matches!(&err, Error::Ingest(IngestError::ChannelMap { key, .. }) if key == "channel[0].sensitivty"),
        "{err:?}"
    );
    assert_names(&err, "typo.toml", &["sensitivty"]);
    Ok(())
}

#[test]
fn tacho_without_pulses_per_rev_is_rejected() -> Result<()> {
    let dir = tmp();
    let toml = format!("[[channel]]\nname = \"acc_a\"\nkind = \"tacho\"\n{GOOD_B}");
    let err = map_err_for(&dir, "tacho.csv", &toml)?;
    assert!(
        matches!(&err, Error::Ingest(IngestError::ChannelMap { key, .. }) if key == "channel[0].pulses_per_rev"),
        "{err:?}"
    );
    assert_names(&err, "tacho.toml", &["acc_a", "pulses_per_rev"]);
    Ok(())
}

#[test]
fn bad_start_time_is_rejected() -> Result<()> {
    let dir = tmp();
    let toml = format!("start_time = \"yesterday\"\n{GOOD_B}");
    let err = map_err_for(&dir, "when.csv", &toml)?;
    assert!(
        matches!(&err, Error::Ingest(IngestError::ChannelMap { key, .. }) if key == "start_time"),
        "{err:?}"
    );
    assert_names(&err, "when.toml", &["yesterday"]);
    Ok(())
}

#[test]
fn missing_explicit_map_is_io_error_naming_it() {
    let o = ReadOptions {
        channel_map: Some(PathBuf::from("/nowhere/map.toml")),
        rate_hz: None,
    };
    let dir = tmp();
    let path = dir.path().join("x.csv");
    std::fs::write(&path, "acc_x\n1\n").expect("write");
    let err = read_recording(&path, &o).expect_err("missing map");
    assert!(matches!(err, Error::Io { .. }), "{err:?}");
    assert_names(&err, "map.toml", &[]);
}

// ---------------------------------------------------------------- fuzzing

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        let dir = tmp();
        for name in ["f.wav", "f.csv", "f.csv.gz"] {
            let path = dir.path().join(name);
            std::fs::write(&path, &bytes).expect("write");
            let _outcome: Result<Recording> = read_recording(&path, &ReadOptions { channel_map: None, rate_hz: Some(100.0) });
        }
    }

    #[test]
    fn mutated_valid_wav_never_panics(
        edits in proptest::collection::vec((0usize..140, any::<u8>()), 1..6),
        cut in 0usize..160,
    ) {
        let dir = tmp();
        let path = dir.path().join("m.wav");
        let mut data = Vec::new();
        for i in 0..24u16 {
            data.extend_from_slice(&(i * 1000).to_le_bytes());
        }
        let mut bytes = raw_wav(1, 2, 4000, 16, &data, data.len() as u32);
        for (at, b) in edits {
            if at < bytes.len() {
                bytes[at] = b;
            }
        }
        bytes.truncate(cut.max(1));
        std::fs::write(&path, &bytes).expect("write");
        let _outcome: Result<Recording> = read_recording(&path, &ReadOptions::default());
    }

    #[test]
    fn mutated_csv_never_panics(text in "[a-z_0-9,;\t.\n eE+-]{0,200}") {
        let dir = tmp();
        let path = dir.path().join("m.csv");
        std::fs::write(&path, format!("time_s,acc_x\n{text}")).expect("write");
        let _outcome: Result<Recording> = read_recording(&path, &ReadOptions::default());
    }
}

// ---------------------------------------------------------------- real data

/// SpectraQuest gearbox data (its README in the spectraquest-gfd folder): header a1..a4,
/// row totals healthy 1,015,808 and broken 1,005,311 (as the upstream README states).
#[test]
fn spectraquest_files_have_documented_row_totals() -> Result<()> {
    let Some(folder) = crate::common::realdata("spectraquest-gfd") else {
        eprintln!(
            "skipping: the spectraquest-gfd recordings were not found (set AXLEDIAG_REALDATA)"
        );
        return Ok(());
    };
    let dir = tmp();
    let map_path = dir.path().join("gfd.toml");
    let mut text = String::new();
    for n in ["a1", "a2", "a3", "a4"] {
        text.push_str(&format!(
            "[[channel]]\nname = \"{n}\"\nkind = \"acceleration\"\nunit = \"1\"\n"
        ));
    }
    let mut f = std::fs::File::create(&map_path).map_err(io(&map_path))?;
    f.write_all(text.as_bytes()).map_err(io(&map_path))?;
    // The sample rate is undocumented and does not matter for counting rows; 1 kHz lies in the
    // plausible range of a bench recording (docs/recordings.md).
    let o = ReadOptions {
        channel_map: Some(map_path),
        rate_hz: Some(1000.0),
    };
    let (mut healthy, mut broken, mut files) = (0usize, 0usize, 0);
    let mut entries: Vec<PathBuf> = std::fs::read_dir(&folder)
        .map_err(io(&folder))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.to_string_lossy().ends_with(".csv.gz"))
        .collect();
    entries.sort();
    for path in entries {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let mut reader = RecordingReader::open(&path, &o)?;
        let names: Vec<&str> = reader
            .info()
            .channels
            .iter()
            .map(|c| c.name.as_str())
            .collect();
        assert_eq!(names, ["a1", "a2", "a3", "a4"], "{name}");
        let mut rows = 0;
        while let Some(block) = reader.next_block(1 << 16)? {
            rows += block[0].len();
        }
        files += 1;
        if name.starts_with("h30hz") {
            healthy += rows;
        } else if name.starts_with("b30hz") {
            broken += rows;
        }
    }
    assert_eq!(files, 20);
    assert_eq!(healthy, 1_015_808);
    assert_eq!(broken, 1_005_311);
    Ok(())
}

#[test]
fn crlf_line_endings_and_trailing_blank_lines_are_accepted() -> Result<()> {
    let dir = tmp();
    let path = write_csv_text(
        &dir,
        "crlf.csv",
        "time_s,acc_x\r\n0,1\r\n0.005,2\r\n\r\n\r\n",
    )?;
    let rec = read_recording(&path, &opts())?;
    assert_eq!(rec.channels[0].samples, vec![1.0, 2.0]);
    assert_eq!(rec.sample_rate_hz, 200.0);
    Ok(())
}

#[test]
fn header_only_csv_gives_zero_frames() -> Result<()> {
    let dir = tmp();
    let path = write_csv_text(&dir, "hdr.csv", "acc_x,mic_1\n")?;
    let rec = read_recording(
        &path,
        &ReadOptions {
            channel_map: None,
            rate_hz: Some(4000.0),
        },
    )?;
    assert_eq!(rec.frames(), 0);
    assert_eq!(rec.duration_s(), 0.0);
    Ok(())
}

#[test]
fn wav_over_4_gib_is_file_too_large() -> Result<()> {
    // A sparse file: a valid header, then a hole up to 4 GiB + 1 byte (no disk space used).
    let dir = tmp();
    let path = dir.path().join("huge.wav");
    write_file(&path, &raw_wav(1, 1, 4000, 16, &[0; 4], 4))?;
    let f = std::fs::OpenOptions::new()
        .write(true)
        .open(&path)
        .map_err(io(&path))?;
    f.set_len((1u64 << 32) + 1).map_err(io(&path))?;
    drop(f);
    let err = read_err(&path);
    assert!(
        matches!(
            err,
            Error::Ingest(IngestError::FileTooLarge {
                bytes: 4_294_967_297,
                ..
            })
        ),
        "{err:?}"
    );
    assert_names(&err, "huge.wav", &["4294967297", "4294967296"]);
    Ok(())
}

#[test]
fn readers_over_io_read_give_what_the_file_readers_give() -> Result<()> {
    for name in [
        "data/moderate_2304rpm_76nm_dcf.wav",
        "data/moderate_1311rpm_284nm_b025_dcf.csv",
    ] {
        let path = crate::common::root().join(name);
        let opts = ReadOptions::default();
        let from_file = read_recording(&path, &opts)?;
        let bytes = std::fs::read(&path).map_err(|e| Error::io(&path, e))?;
        // Named by its real path, the in-memory copy finds the same sidecar.
        let from_bytes = read_recording_from(std::io::Cursor::new(bytes.clone()), &path, &opts)?;
        assert_eq!(
            from_bytes.sample_rate_hz, from_file.sample_rate_hz,
            "{name}"
        );
        assert_eq!(
            from_bytes.channels.len(),
            from_file.channels.len(),
            "{name}"
        );
        for (a, b) in from_bytes.channels.iter().zip(&from_file.channels) {
            assert_eq!(a.spec.name, b.spec.name, "{name}");
            assert_eq!(a.samples, b.samples, "{name}: channel {}", a.spec.name);
        }
        // A truncated copy fails the same way from memory as from disk.
        let cut = &bytes[..bytes.len() / 2];
        let dir = tempfile::tempdir().map_err(|e| Error::io("tempdir", e))?;
        let on_disk = dir.path().join(path.file_name().expect("file name"));
        std::fs::write(&on_disk, cut).map_err(|e| Error::io(&on_disk, e))?;
        let disk_err = read_recording(&on_disk, &opts).err().map(|e| e.to_string());
        let mem_err = read_recording_from(std::io::Cursor::new(cut.to_vec()), &on_disk, &opts)
            .err()
            .map(|e| e.to_string());
        assert_eq!(mem_err, disk_err, "{name}");
    }
    Ok(())
}
