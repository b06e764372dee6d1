//! The bad-input corpus `tests/fixtures/bad/` (written by `tools/make_bad_inputs.py`): each file gives its typed error through the library, and through the `axlediag` binary
//! exit code 2 with the file, the channel or key and the expected vs actual value on stderr.
//! Detailed library checks of each format live in `ingest.rs` and `model.rs`; this file pins the
//! committed files and the command line.

use axlediag::error::{DspError, FeatureError, IngestError, ModelError};
use axlediag::{
    BlockOptions, Error, FeatureOptions, GearModel, Kinematics, ReadOptions, analyze_recording,
    read_recording,
};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// `tests/fixtures/bad/<name>`.
fn bad(name: &str) -> PathBuf {
    crate::common::root().join("tests/fixtures/bad").join(name)
}

/// Reads the recording and, if that works, analyses it with the paper's kinematics (10 s blocks).
fn library_error(name: &str) -> Error {
    let path = bad(name);
    let rec = match read_recording(&path, &ReadOptions::default()) {
        Ok(rec) => rec,
        Err(e) => return e,
    };
    match analyze_recording(
        &rec,
        &FeatureOptions::new(Kinematics::paper()),
        &BlockOptions::default(),
    ) {
        Ok(_) => panic!("{name}: expected an error, the analysis succeeded"),
        Err(e) => e,
    }
}

/// The error inside any [`FeatureError::InBlock`] / [`FeatureError::InChannel`] wrappers.
fn innermost(e: &Error) -> &Error {
    match e {
        Error::Features(FeatureError::InBlock { source, .. })
        | Error::Features(FeatureError::InChannel { source, .. }) => innermost(source),
        other => other,
    }
}

fn assert_contains(what: &str, text: &str, needles: &[&str]) {
    for n in needles {
        assert!(text.contains(n), "{what} `{text}` lacks `{n}`");
    }
}

fn run(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_axlediag"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("the binary runs")
}

/// `axlediag analyze <file>` exits with 2 and says every needle (and the file name) on stderr.
fn assert_cli_analyze(name: &str, needles: &[&str]) {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = bad(name);
    let o = run(
        &[
            "analyze",
            path.to_str().expect("UTF-8 path"),
            "--no-plots",
            "--out",
            "out",
        ],
        dir.path(),
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{name}: {stderr}");
    assert_contains("stderr", &stderr, &[name]);
    assert_contains("stderr", &stderr, needles);
    assert!(!stderr.contains("panicked"), "{stderr}");
}

/// Library error (message with every needle and the file stem) and CLI exit 2 with the same needles.
fn check_recording(name: &str, is_expected: impl Fn(&Error) -> bool, needles: &[&str]) {
    let e = library_error(name);
    assert!(is_expected(innermost(&e)), "{name}: unexpected error {e:?}");
    let msg = e.to_string();
    // The stem: a sidecar error names `<stem>.toml`, the file at fault.
    let stem = name.rsplit_once('.').map_or(name, |(s, _)| s);
    assert_contains("message", &msg, &[stem]);
    assert_contains("message", &msg, needles);
    assert_cli_analyze(name, needles);
}

/// Model file: library error from `GearModel::load`, CLI `simulate --model` exit 2.
fn check_model(name: &str, is_expected: impl Fn(&Error) -> bool, needles: &[&str]) {
    let path = bad(name);
    let e = GearModel::load(&path).expect_err("a bad model must not load");
    assert!(is_expected(&e), "{name}: unexpected error {e:?}");
    let file = path.file_name().and_then(|f| f.to_str()).unwrap_or(name);
    assert_contains("message", &e.to_string(), &[file]);
    assert_contains("message", &e.to_string(), needles);
    let dir = tempfile::tempdir().expect("tempdir");
    let o = run(
        &[
            "simulate",
            "--model",
            path.to_str().expect("UTF-8 path"),
            "--duration-s",
            "0.01",
            "--out",
            "out",
        ],
        dir.path(),
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{name}: {stderr}");
    assert_contains("stderr", &stderr, &[file]);
    assert_contains("stderr", &stderr, needles);
}

// ---------------------------------------------------------------- WAV header and format

#[test]
fn truncated_wav_header_names_file_length_and_the_bytes_needed() {
    check_recording(
        "truncated_header.wav",
        |e| {
            matches!(
                e,
                Error::Ingest(IngestError::WavHeaderTruncated {
                    file_bytes: 20,
                    needed_bytes: 36,
                    ..
                })
            )
        },
        &["20 bytes", "fmt chunk", "needs 36 bytes"],
    );
}

#[test]
fn data_chunk_longer_than_file_names_promised_and_present_frames() {
    check_recording(
        "data_longer_than_file.wav",
        |e| {
            matches!(
                e,
                Error::Ingest(IngestError::Truncated {
                    expected_frames: 1000,
                    actual_frames: 4,
                    ..
                })
            )
        },
        &["promises 1000 frames", "holds 4"],
    );
}

#[test]
fn eight_bit_wav_is_an_unsupported_sample_format() {
    check_recording(
        "pcm8.wav",
        |e| {
            matches!(
                e,
                Error::Ingest(IngestError::UnsupportedSampleFormat { bits: 8, .. })
            )
        },
        &["8-bit integer PCM", "supported: 16-, 24-, 32-bit"],
    );
}

#[test]
fn sixty_four_bit_float_wav_is_an_unsupported_sample_format() {
    check_recording(
        "float64.wav",
        |e| {
            matches!(
                e,
                Error::Ingest(IngestError::UnsupportedSampleFormat { bits: 64, .. })
            )
        },
        &["64-bit IEEE float", "32-bit IEEE float"],
    );
}

#[test]
fn zero_channel_wav_says_expected_at_least_one() {
    check_recording(
        "zero_channels.wav",
        |e| matches!(e, Error::Ingest(IngestError::ZeroChannels { .. })),
        &["0 channels", "expected at least 1"],
    );
}

#[test]
fn zero_rate_wav_says_expected_above_zero() {
    check_recording(
        "zero_rate.wav",
        |e| matches!(e, Error::Ingest(IngestError::ZeroSampleRate { .. })),
        &["0 Hz", "expected > 0"],
    );
}

// ---------------------------------------------------------------- non-finite samples

#[test]
fn nan_in_float_wav_names_channel_and_sample() {
    check_recording(
        "nan.wav",
        |e| {
            matches!(e, Error::Ingest(IngestError::NonFiniteSample { channel, index: 1, value, .. })
                if channel == "mic_front" && value.is_nan())
        },
        &["`mic_front`", "sample 1", "NaN", "expected a finite number"],
    );
}

#[test]
fn inf_in_float_wav_names_channel_and_sample() {
    check_recording(
        "inf.wav",
        |e| {
            matches!(e, Error::Ingest(IngestError::NonFiniteSample { channel, index: 1, value, .. })
                if channel == "acc_pinion" && *value == f64::INFINITY)
        },
        &[
            "`acc_pinion`",
            "sample 1",
            "inf",
            "expected a finite number",
        ],
    );
}

#[test]
fn nan_csv_cell_names_channel_and_sample() {
    check_recording(
        "nan_cell.csv",
        |e| {
            matches!(e, Error::Ingest(IngestError::NonFiniteSample { channel, index: 2, value, .. })
                if channel == "acc_x" && value.is_nan())
        },
        &["`acc_x`", "sample 2", "NaN", "expected a finite number"],
    );
}

#[test]
fn inf_csv_cell_names_channel_and_sample() {
    check_recording(
        "inf_cell.csv",
        |e| {
            matches!(e, Error::Ingest(IngestError::NonFiniteSample { channel, index: 1, value, .. })
                if channel == "acc_x" && *value == f64::NEG_INFINITY)
        },
        &["`acc_x`", "sample 1", "-inf", "expected a finite number"],
    );
}

// ---------------------------------------------------------------- CSV structure

#[test]
fn ragged_csv_row_names_line_and_field_counts() {
    check_recording(
        "ragged.csv",
        |e| {
            matches!(
                e,
                Error::Ingest(IngestError::CsvRagged {
                    line: 3,
                    expected_fields: 3,
                    actual_fields: 2,
                    ..
                })
            )
        },
        &["line 3", "has 2 fields", "expected 3"],
    );
}

#[test]
fn non_numeric_csv_cell_names_line_column_and_text() {
    check_recording(
        "non_numeric.csv",
        |e| {
            matches!(e, Error::Ingest(IngestError::CsvNonNumeric { line: 3, column, value, .. })
                if column == "acc_x" && value == "abc")
        },
        &["line 3", "column `acc_x`", "`abc` is not a number"],
    );
}

#[test]
fn non_uniform_time_column_names_line_and_both_steps() {
    check_recording(
        "non_uniform_time.csv",
        |e| {
            matches!(
                e,
                Error::Ingest(IngestError::NonUniformTime { line: 5, .. })
            )
        },
        &["line 5", "`time_s`", "0.005 s", "expected 0.001 s"],
    );
}

#[test]
fn duplicate_csv_header_name_is_duplicate_channel() {
    check_recording(
        "duplicate_header.csv",
        |e| matches!(e, Error::Ingest(IngestError::DuplicateChannel { name, .. }) if name == "acc_x"),
        &["`acc_x`", "more than once", "expected unique names"],
    );
}

// ---------------------------------------------------------------- channel maps

#[test]
fn sidecar_naming_a_missing_channel_lists_what_the_file_has() {
    check_recording(
        "sidecar_missing_channel.csv",
        |e| matches!(e, Error::Ingest(IngestError::MapChannelMissing { channel, .. }) if channel == "acc_pinion"),
        &["`acc_pinion`", "available: acc_x"],
    );
}

#[test]
fn duplicate_names_in_a_sidecar_name_the_sidecar_and_the_name() {
    check_recording(
        "duplicate_map_names.csv",
        |e| {
            matches!(e, Error::Ingest(IngestError::DuplicateChannel { path, name })
                if name == "acc_a" && path.ends_with("duplicate_map_names.toml"))
        },
        &[
            "duplicate_map_names.toml",
            "`acc_a`",
            "more than once",
            "expected unique names",
        ],
    );
}

// ---------------------------------------------------------------- analysis

#[test]
fn flat_tacho_channel_is_no_tacho_pulses_with_its_signal_range() {
    check_recording(
        "flat_tacho.wav",
        |e| {
            matches!(e, Error::Dsp(DspError::NoTachoPulses { channel, min, max, .. })
            if channel == "tacho" && min == max)
        },
        &[
            "channel `tacho`",
            "no tacho pulses",
            "signal range 0 .. 0",
            "--speed-rpm",
        ],
    );
}

#[test]
fn flat_tacho_with_a_speed_hint_falls_back_to_the_mesh_peak_and_says_why() {
    let dir = tempfile::tempdir().unwrap();
    let file = crate::common::root().join("tests/fixtures/bad/flat_tacho.wav");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_axlediag"))
        .args([
            "analyze",
            file.to_str().unwrap(),
            "--speed-rpm",
            "1250",
            "--no-plots",
            "--out",
        ])
        .arg(dir.path())
        .output()
        .unwrap();
    let out = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(o.status.success(), "{out}");
    assert!(
        out.contains("ESTIMATED") && out.contains("no tacho pulses"),
        "{out}"
    );
    let f: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("features.json")).unwrap())
            .unwrap();
    assert_eq!(f["features"]["operating_point"]["speed_estimated"], true);
    assert!(
        f["features"]["operating_point"]["speed_source"]["tacho_unusable"]
            .as_str()
            .unwrap()
            .contains("tacho")
    );
}

#[test]
fn tacho_faster_than_the_sample_rate_allows_is_speed_too_high() {
    check_recording(
        "speed_too_high.wav",
        |e| {
            matches!(e, Error::Dsp(DspError::SpeedTooHigh { speed_rpm, max_rpm, sample_rate_hz, .. })
                if (speed_rpm - 120_000.0).abs() < 1e-6 && *max_rpm == 60_000.0 && *sample_rate_hz == 4000.0)
        },
        &[
            "`tacho`",
            "speed 120000 rpm",
            "sample rate 4000 Hz",
            "max 60000 rpm",
        ],
    );
}

// ---------------------------------------------------------------- model files

#[test]
fn negative_inertia_model_names_key_value_and_range() {
    check_model(
        "model/negative_inertia.toml",
        |e| matches!(e, Error::Model(ModelError::ModelParam { key, .. }) if key == "inertia.j_pinion_kg_m2"),
        &["inertia.j_pinion_kg_m2", "-0.0005", "expected", "kg·m²"],
    );
}

#[test]
fn zero_stiffness_model_names_key_value_and_range() {
    check_model(
        "model/zero_stiffness.toml",
        |e| matches!(e, Error::Model(ModelError::ModelParam { key, value, .. }) if key == "mesh.k0_n_per_m" && value == "0"),
        &["mesh.k0_n_per_m = 0", "expected", "N/m"],
    );
}

#[test]
fn rk4_unstable_step_model_names_key_step_and_stable_limit() {
    check_model(
        "model/unstable_step.toml",
        |e| {
            matches!(e, Error::Model(ModelError::UnstableStep { step_us, max_stable_us, .. })
                if *step_us == 300.0 && *max_stable_us < 300.0)
        },
        &[
            "integrator.step_us = 300 µs",
            "unstable",
            "expected a step ≤",
        ],
    );
}

// ---------------------------------------------------------------- TDMS

#[test]
fn tdms_segment_longer_than_the_file_names_segment_and_bytes_needed() {
    check_recording(
        "tdms_truncated.tdms",
        |e| {
            matches!(
                e,
                Error::Ingest(IngestError::TdmsTruncated {
                    segment: 0,
                    file_bytes: 125,
                    needed_bytes: 141,
                    ..
                })
            )
        },
        &["125 bytes", "raw data of segment 0", "needs 141 bytes"],
    );
}

#[test]
fn tdms_big_endian_segment_is_unsupported_naming_the_flag() {
    check_recording(
        "tdms_big_endian.tdms",
        |e| {
            matches!(
                e,
                Error::Ingest(IngestError::TdmsUnsupported { segment: 0, .. })
            )
        },
        &[
            "segment 0",
            "big-endian",
            "kTocBigEndian",
            "supported: little-endian",
        ],
    );
}

#[test]
fn tdms_daqmx_raw_data_is_unsupported_naming_the_channel() {
    check_recording(
        "tdms_daqmx.tdms",
        |e| {
            matches!(
                e,
                Error::Ingest(IngestError::TdmsUnsupported { segment: 0, .. })
            )
        },
        &["/'bench'/'acc_pinion'", "DAQmx raw data", "0x69120000"],
    );
}

#[test]
fn tdms_channels_at_two_rates_name_both() {
    check_recording(
        "tdms_two_rates.tdms",
        |e| matches!(e, Error::Ingest(IngestError::ChannelRatesDiffer { .. })),
        &["`acc_ring`", "2000 Hz", "`acc_pinion` at 4000 Hz"],
    );
}

// ---------------------------------------------------------------- plausibility

#[test]
fn wav_at_195_mhz_is_sample_rate_out_of_range() {
    check_recording(
        "rate_195mhz.wav",
        |e| {
            matches!(e, Error::Ingest(IngestError::SampleRateOutOfRange { rate_hz, .. })
                if *rate_hz == 195e6)
        },
        &["195000000 Hz", "the WAV header", "100 Hz … 1000000 Hz"],
    );
}

#[test]
fn csv_time_step_of_1e_300_s_is_sample_rate_out_of_range_in_compact_form() {
    check_recording(
        "tiny_time_step.csv",
        |e| matches!(e, Error::Ingest(IngestError::SampleRateOutOfRange { .. })),
        &["1e300 Hz", "`time_s` column", "100 Hz … 1000000 Hz"],
    );
}

#[test]
fn csv_time_cell_of_1e308_is_non_uniform_time_in_compact_form() {
    check_recording(
        "huge_time_cell.csv",
        |e| {
            matches!(
                e,
                Error::Ingest(IngestError::NonUniformTime { line: 5, .. })
            )
        },
        &["line 5", "time step is 1e308 s", "expected 0.001 s"],
    );
}

// ---------------------------------------------------------------- MDF4

#[test]
fn mdf4_data_block_longer_than_the_file_names_block_offset_and_bytes_needed() {
    check_recording(
        "mdf4_truncated.mf4",
        |e| {
            matches!(
                e,
                Error::Ingest(IngestError::Mdf4Truncated {
                    offset: 792,
                    needed_bytes: 944,
                    file_bytes: 912,
                    ..
                })
            )
        },
        &[
            "912 bytes long",
            "##DT block",
            "at byte 792",
            "needs 944 bytes",
        ],
    );
}

#[test]
fn mdf4_bad_block_id_names_block_offset_expected_and_found() {
    check_recording(
        "mdf4_bad_block_id.mf4",
        |e| {
            matches!(
                e,
                Error::Ingest(IngestError::Mdf4Format { offset: 728, .. })
            )
        },
        &["##DG block at byte 728", "expected ##DG", "found ##XX"],
    );
}

#[test]
fn mdf4_channels_of_two_groups_at_two_rates_name_both() {
    check_recording(
        "mdf4_two_rates.mf4",
        |e| matches!(e, Error::Ingest(IngestError::ChannelRatesDiffer { .. })),
        &["`acc_ring`", "2000 Hz", "`acc_pinion` at 4000 Hz"],
    );
}

// ---------------------------------------------------------------- the corpus as a batch

#[test]
fn analyze_of_the_corpus_folder_reports_every_file_and_exits_1() {
    let dir = tempfile::tempdir().expect("tempdir");
    let folder = bad("");
    let o = run(
        &[
            "analyze",
            folder.to_str().expect("UTF-8 path"),
            "--no-plots",
            "--out",
            "out",
        ],
        dir.path(),
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "{stdout}{stderr}");
    let recordings: Vec<String> = std::fs::read_dir(&folder)
        .expect("corpus folder")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| axlediag::monitor::scan::is_recording_name(n))
        .collect();
    assert!(recordings.len() >= 18, "{recordings:?}");
    for r in &recordings {
        assert!(
            stderr.contains(r.as_str()),
            "stderr does not report {r}: {stderr}"
        );
    }
    let n = recordings.len();
    assert!(
        stdout.contains(&format!("{n} recording(s), {n} failed")),
        "{stdout}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
}
