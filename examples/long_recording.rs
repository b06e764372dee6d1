//! Writes a long 11-channel, 4 kHz, 32-bit float WAV with its sidecar by tiling a 10 s synthesized
//! drive-coast-float recording — the input of the 1-hour memory check (tools/memory_1h.sh).
//!
//! `cargo run --release --example long_recording -- OUT.wav SECONDS`
use axlediag::{CycleKind, GearModel, Housing, SynthConfig, WearClass, WearModel, synthesize};
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let out = PathBuf::from(args.get(1).ok_or("usage: long_recording OUT.wav SECONDS")?);
    let seconds: f64 = args
        .get(2)
        .ok_or("usage: long_recording OUT.wav SECONDS")?
        .parse()?;
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let wear = WearModel::load(&root.join("models/wear.toml"))?;
    let level = wear.level(Some(WearClass::Moderate), None)?;
    let model = level.apply(
        &GearModel::load(&root.join("models/hypoid-9x43.toml"))?,
        &wear.base_error_profile,
    )?;
    let housing = Housing::load(&root.join("models/housing-9x43.toml"))?;
    let cfg = SynthConfig {
        speed_rpm: 2304.0,
        torque_nm: 153.0,
        cycle: CycleKind::DriveCoastFloat,
        duration_s: 10.0,
        seed: 7,
        ..SynthConfig::default()
    };
    let s = synthesize(&model, &housing, Some(&level), &cfg)?;
    let rec = &s.recording;
    let spec = hound::WavSpec {
        channels: rec.channels.len() as u16,
        sample_rate: rec.sample_rate_hz as u32,
        bits_per_sample: 32,
        sample_format: hound::SampleFormat::Float,
    };
    // Physical units stored directly (sensitivity 1, full scale 1) and described by the sidecar.
    let mut map = rec.channel_map();
    for c in &mut map.channels {
        c.sensitivity = 1.0;
        c.full_scale = 1.0;
    }
    map.write_sidecar(&out)?;
    let mut w = hound::WavWriter::create(&out, spec)?;
    let frames = rec.frames();
    let total = (seconds * rec.sample_rate_hz).round() as usize;
    for i in 0..total {
        let k = i % frames;
        for c in &rec.channels {
            w.write_sample(c.samples[k] as f32)?;
        }
    }
    w.finalize()?;
    println!(
        "wrote {} ({} s, {} channels)",
        out.display(),
        seconds,
        rec.channels.len()
    );
    Ok(())
}
