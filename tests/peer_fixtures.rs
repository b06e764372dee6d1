//! What the format tests against peer readers share: the fixture folder, the peers' expected
//! values, comparison to round-off, reading from memory, a fixture with a sidecar, and the
//! block-wise read that must equal the whole file.

use axlediag::{
    ReadOptions, Recording, RecordingReader, Result, read_recording, read_recording_from,
};
use serde_json::Value;
use std::io::Cursor;
use std::path::{Path, PathBuf};

/// `tests/fixtures/formats/<name>`.
pub(crate) fn fixture(name: &str) -> PathBuf {
    crate::common::root()
        .join("tests/fixtures/formats")
        .join(name)
}

/// What a peer read of fixture `name`, from the expected-values file `json` in the fixtures.
pub(crate) fn expected_in(json: &str, name: &str) -> Value {
    let text = std::fs::read_to_string(fixture(json))
        .unwrap_or_else(|e| panic!("{json} is readable: {e}"));
    let all: Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{json} is JSON: {e}"));
    all["files"][name].clone()
}

/// `got` equals the peer's `want` within `rel` (relative, at least absolute for |w| < 1).
pub(crate) fn assert_values(what: &str, got: &[f64], want: &[Value], rel: f64) {
    assert_eq!(got.len(), want.len(), "{what}: sample count");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        let w = w.as_f64().expect("numeric value");
        assert!(
            (g - w).abs() <= rel * w.abs().max(1.0),
            "{what}[{i}]: {g} vs peer {w}"
        );
    }
}

/// The bytes of fixture `name`.
pub(crate) fn bytes(name: &str) -> Vec<u8> {
    std::fs::read(fixture(name)).expect("fixture is readable")
}

/// Reads `data` as a file called `name`, from memory (no sidecar can exist for it).
pub(crate) fn read_bytes(data: Vec<u8>, name: &str) -> Result<Recording> {
    read_recording_from(Cursor::new(data), Path::new(name), &ReadOptions::default())
}

/// `name` copied into a fresh folder with `sidecar` as its `<stem>.toml`.
pub(crate) fn with_sidecar(name: &str, sidecar: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = dir.path().join(name);
    std::fs::copy(fixture(name), &p).expect("copy fixture");
    let stem = name.rsplit_once('.').map_or(name, |(s, _)| s);
    std::fs::write(dir.path().join(format!("{stem}.toml")), sidecar).expect("write sidecar");
    (dir, p)
}

/// Fixture `name` read in blocks of 7 frames equals the whole file, channel by channel.
pub(crate) fn assert_blocks_of_7_equal_the_whole(name: &str) -> Result<()> {
    let whole = read_recording(&fixture(name), &ReadOptions::default())?;
    let mut r = RecordingReader::open(&fixture(name), &ReadOptions::default())?;
    assert_eq!(r.info().total_frames, Some(whole.frames() as u64));
    let mut got = vec![Vec::new(); whole.channels.len()];
    while let Some(block) = r.next_block(7)? {
        assert!(block[0].len() <= 7);
        for (g, b) in got.iter_mut().zip(block) {
            g.extend(b);
        }
    }
    for (g, c) in got.iter().zip(&whole.channels) {
        assert_eq!(g, &c.samples, "{name} {}", c.spec.name);
    }
    Ok(())
}
