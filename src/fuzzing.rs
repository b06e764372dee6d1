//! Entry points shared by the cargo-fuzz targets (`fuzz/`) and the stable replay test
//! (`tests/fuzz_replay.rs`): each takes arbitrary bytes and must return, never panic.
//! Not part of the public API.

use std::path::Path;

use crate::error::Result;
use crate::features::{BlockOptions, FeatureOptions, Kinematics, analyze_recording};
use crate::ingest::{ChannelMap, ReadOptions, Recording, read_recording_from};
use crate::model::GearModel;

/// Reads `bytes` as a recording named `name` (CSV: 100 Hz if no `time_s`), from memory.
fn read_as(bytes: &[u8], name: &str) -> Result<Recording> {
    let opts = ReadOptions {
        channel_map: None,
        rate_hz: name.ends_with(".csv").then_some(100.0),
    };
    read_recording_from(std::io::Cursor::new(bytes.to_vec()), Path::new(name), &opts)
}

/// WAV parsing of arbitrary bytes.
pub fn wav(bytes: &[u8]) {
    let _outcome: Result<Recording> = read_as(bytes, "f.wav");
}

/// CSV parsing of arbitrary bytes.
pub fn csv(bytes: &[u8]) {
    let _outcome: Result<Recording> = read_as(bytes, "f.csv");
}

/// TDMS parsing of arbitrary bytes.
pub fn tdms(bytes: &[u8]) {
    let _outcome: Result<Recording> = read_as(bytes, "f.tdms");
}

/// ASAM MDF4 parsing of arbitrary bytes.
pub fn mdf4(bytes: &[u8]) {
    let _outcome: Result<Recording> = read_as(bytes, "f.mf4");
}

/// Universal-file (dataset 58) parsing of arbitrary bytes.
pub fn uff(bytes: &[u8]) {
    let _outcome: Result<Recording> = read_as(bytes, "f.uff");
}

/// Channel-map TOML parsing and validation of arbitrary text.
pub fn channel_map(bytes: &[u8]) {
    if let Ok(text) = std::str::from_utf8(bytes) {
        let _outcome: Result<ChannelMap> = ChannelMap::from_toml_str(text, Path::new("fuzz.toml"));
    }
}

/// Model TOML parsing and validation of arbitrary text.
pub fn model(bytes: &[u8]) {
    if let Ok(text) = std::str::from_utf8(bytes) {
        let _outcome: Result<GearModel> = GearModel::from_toml_str(text, Path::new("fuzz.toml"));
    }
}

/// The whole analyze path: the bytes as a WAV (first byte even) or CSV file, read, then analysed
/// with the paper's kinematics, 10 s blocks and a 1311 rpm speed hint.
pub fn analyze(bytes: &[u8]) {
    let name = if bytes.first().is_some_and(|b| b % 2 == 0) {
        "f.wav"
    } else {
        "f.csv"
    };
    let Ok(rec) = read_as(bytes.get(1..).unwrap_or(&[]), name) else {
        return;
    };
    let opts = FeatureOptions {
        speed_rpm_hint: Some(1311.0),
        ..FeatureOptions::new(Kinematics::paper())
    };
    let _outcome = analyze_recording(&rec, &opts, &BlockOptions::default());
}

/// A fuzz target: arbitrary bytes in, nothing out, never a panic.
pub type Target = fn(&[u8]);

/// The targets by name, as the fuzz crate and `tests/fixtures/fuzz/<target>/` name them.
pub const TARGETS: [(&str, Target); 8] = [
    ("wav", wav),
    ("csv", csv),
    ("tdms", tdms),
    ("uff", uff),
    ("mdf4", mdf4),
    ("channel_map", channel_map),
    ("model", model),
    ("analyze", analyze),
];
