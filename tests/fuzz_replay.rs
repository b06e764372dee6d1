//! The fuzz targets on stable Rust: every saved input under `tests/fixtures/fuzz/<target>/`
//! (crash files found by `cargo fuzz`, see docs/hardening.md) is replayed, then each target gets
//! seeded random mutations of the corpus files (fixed seed; `AXLEDIAG_FUZZ_ITERS` per target,
//! default 150): byte and bit flips, cuts, inserted characters, 32-bit fields and 8-byte-aligned
//! 64-bit fields set to extremes. A panic anywhere fails the test.

use std::path::{Path, PathBuf};

use axlediag::fuzzing::TARGETS;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn files_in(dir: &Path, ext: &[&str]) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|rd| rd.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    v.retain(|p| {
        p.is_file()
            && (ext.is_empty()
                || p.extension()
                    .is_some_and(|e| ext.iter().any(|x| e.eq_ignore_ascii_case(x))))
    });
    v.sort();
    v
}

/// Seed inputs of a target: the bad-input corpus and the bundled files of its format.
fn seeds(target: &str) -> Vec<Vec<u8>> {
    let root = crate::common::root();
    let bad = root.join("tests/fixtures/bad");
    let paths = match target {
        "wav" => files_in(&bad, &["wav"]),
        "csv" => files_in(&bad, &["csv"]),
        "tdms" => [
            files_in(&bad, &["tdms"]),
            files_in(&root.join("tests/fixtures/formats"), &["tdms"]),
        ]
        .concat(),
        "uff" => files_in(&root.join("tests/fixtures/formats"), &["uff"]),
        "mdf4" => [
            files_in(&bad, &["mf4"]),
            files_in(&root.join("tests/fixtures/formats"), &["mf4"]),
        ]
        .concat(),
        "channel_map" => files_in(&bad, &["toml"]),
        "model" => [
            files_in(&root.join("models"), &["toml"]),
            files_in(&bad.join("model"), &[]),
        ]
        .concat(),
        _ => [files_in(&bad, &["wav"]), files_in(&bad, &["csv"])].concat(),
    };
    paths
        .iter()
        .filter_map(|p| std::fs::read(p).ok())
        .map(|b| {
            if target == "analyze" {
                // First byte picks the format: even = WAV, odd = CSV (axlediag::fuzzing::analyze).
                let is_wav = b.starts_with(b"RIFF");
                [vec![u8::from(!is_wav)], b].concat()
            } else {
                b
            }
        })
        .collect()
}

fn mutate(rng: &mut ChaCha8Rng, seed: &[u8]) -> Vec<u8> {
    let mut b = seed.to_vec();
    for _ in 0..rng.random_range(1..8) {
        let len = b.len();
        match rng.random_range(0..6) {
            0 if len > 0 => {
                let i = rng.random_range(0..len);
                b[i] = rng.random();
            }
            1 if len > 0 => {
                let i = rng.random_range(0..len);
                b[i] ^= 1 << rng.random_range(0..8);
            }
            2 if len > 0 => b.truncate(rng.random_range(0..len)),
            3 => {
                let i = rng.random_range(0..=len);
                let byte = *[b'0', b'-', b'.', b',', b'\n', b'e', 0xFF, 0x00]
                    .get(rng.random_range(0..8))
                    .unwrap_or(&0);
                b.insert(i, byte);
            }
            4 if len >= 16 => {
                // A 64-bit little-endian field on an 8-byte boundary (MDF4 links, lengths,
                // counts) set to an extreme value.
                let i = 8 * rng.random_range(0..len / 8 - 1);
                let v: u64 = *[0, 1, 24, u64::MAX, 1 << 32, 1 << 62]
                    .get(rng.random_range(0..6))
                    .unwrap_or(&0);
                b[i..i + 8].copy_from_slice(&v.to_le_bytes());
            }
            _ if len >= 8 => {
                // A 32-bit little-endian field set to an extreme value (sizes, rates, counts).
                let i = rng.random_range(0..len - 4);
                let v: u32 = *[0, 1, u32::MAX, 0x8000_0000, 65_535]
                    .get(rng.random_range(0..5))
                    .unwrap_or(&0);
                b[i..i + 4].copy_from_slice(&v.to_le_bytes());
            }
            _ => b.push(rng.random()),
        }
    }
    b
}

#[test]
fn saved_fuzz_inputs_replay_without_panic() {
    let dir = crate::common::root().join("tests/fixtures/fuzz");
    for (name, run) in TARGETS {
        for f in files_in(&dir.join(name), &[]) {
            let bytes = std::fs::read(&f).expect("saved fuzz input is readable");
            eprintln!("replaying {}", f.display());
            run(&bytes);
        }
    }
}

#[test]
fn seeded_mutations_of_the_corpus_never_panic() {
    let iters: usize = std::env::var("AXLEDIAG_FUZZ_ITERS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(150);
    for (k, (name, run)) in TARGETS.iter().enumerate() {
        let seeds = seeds(name);
        assert!(!seeds.is_empty(), "no seeds for target {name}");
        let mut rng = ChaCha8Rng::seed_from_u64(0x5EED_0000 + k as u64);
        for _ in 0..iters {
            let seed = &seeds[rng.random_range(0..seeds.len())];
            run(&mutate(&mut rng, seed));
        }
    }
}
