//! The bench formats against their peers: TDMS and UFF 58 fixtures written by npTDMS 1.14.0 and
//! pyuff 2.5.8 (or byte by byte where the peer cannot write a feature), read here and compared
//! with what the peer reads (`tests/fixtures/formats/expected.json`, `tools/make_format_fixtures.py`);
//! files cut short or corrupted give typed errors.

use crate::peer_fixtures::{
    assert_blocks_of_7_equal_the_whole, assert_values, bytes, expected_in, fixture, read_bytes,
    with_sidecar,
};
use axlediag::error::IngestError;
use axlediag::ingest::LayoutSource;
use axlediag::read_recording_from;
use axlediag::{ChannelKind, Error, ReadOptions, Recording, Result, read_recording};
use serde_json::Value;
use std::io::Cursor;
use std::path::Path;

/// Values equal to round-off: the peers and axlediag decode the same binary numbers.
const VALUE_REL_TOL: f64 = 1e-12;

fn expected(name: &str) -> Value {
    expected_in("expected.json", name)
}

// ---------------------------------------------------------------- TDMS: peer files

/// Every numeric channel of `name` as npTDMS reads it: name, unit, rate, start time, values.
fn tdms_matches_peer(name: &str) -> Result<Recording> {
    let rec = read_recording(&fixture(name), &ReadOptions::default())?;
    let want = expected(name);
    let numeric: Vec<&Value> = want["channels"]
        .as_array()
        .expect("channel list")
        .iter()
        .filter(|c| c["numeric"].as_bool() == Some(true))
        .collect();
    assert_eq!(rec.channels.len(), numeric.len(), "{name}: channel count");
    for (c, w) in rec.channels.iter().zip(&numeric) {
        assert_eq!(
            c.spec.name,
            w["name"].as_str().unwrap_or_default(),
            "{name}"
        );
        assert_eq!(
            c.spec.unit,
            w["unit"].as_str().unwrap_or_default(),
            "{name}"
        );
        let rate = w["rate_hz"].as_f64().expect("rate");
        assert!(
            (rec.sample_rate_hz - rate).abs() <= 1e-9 * rate,
            "{name}: {} Hz vs peer {rate} Hz",
            rec.sample_rate_hz
        );
        assert_values(
            &format!("{name} {}", c.spec.name),
            &c.samples,
            w["values"].as_array().expect("values"),
            VALUE_REL_TOL,
        );
    }
    let first_start = numeric[0]["start_time"].as_str().map(str::to_string);
    assert_eq!(rec.start_time, first_start, "{name}: start time");
    assert_eq!(rec.layout, LayoutSource::FileNames);
    Ok(rec)
}

#[test]
fn tdms_contiguous_two_segments_match_nptdms_and_skip_the_string_channel() -> Result<()> {
    let rec = tdms_matches_peer("tdms_contiguous.tdms")?;
    let kinds: Vec<ChannelKind> = rec.channels.iter().map(|c| c.spec.kind).collect();
    assert_eq!(
        kinds,
        [
            ChannelKind::Acceleration,
            ChannelKind::Torque,
            ChannelKind::Sound,
            ChannelKind::Tacho
        ]
    );
    assert_eq!(rec.frames(), 200);
    Ok(())
}

#[test]
fn tdms_every_numeric_type_and_its_extremes_match_nptdms() -> Result<()> {
    let rec = tdms_matches_peer("tdms_types.tdms")?;
    assert_eq!(rec.channels.len(), 10);
    assert_eq!(
        rec.channel("acc_i64").map(|c| c.samples[0]),
        Some(i64::MIN as f64)
    );
    assert_eq!(
        rec.channel("acc_u64").map(|c| c.samples[1]),
        Some(u64::MAX as f64)
    );
    Ok(())
}

#[test]
fn tdms_interleaved_chunks_and_a_cut_last_chunk_match_nptdms() -> Result<()> {
    let rec = tdms_matches_peer("tdms_interleaved.tdms")?;
    // 2 chunks of 16, then a segment of unknown length holding 16 + 5 frames.
    assert_eq!(rec.frames(), 53);
    Ok(())
}

#[test]
fn tdms_reused_raw_data_index_new_object_lists_and_metadata_only_segments_match_nptdms()
-> Result<()> {
    let rec = tdms_matches_peer("tdms_segments.tdms")?;
    assert_eq!(rec.frames(), 210);
    Ok(())
}

#[test]
fn tdms_read_in_blocks_of_7_frames_equals_the_whole_file() -> Result<()> {
    for name in [
        "tdms_segments.tdms",
        "tdms_interleaved.tdms",
        "tdms_contiguous.tdms",
    ] {
        assert_blocks_of_7_equal_the_whole(name)?;
    }
    Ok(())
}

#[test]
fn tdms_sidecar_renames_by_ni_channel_name_selects_a_subset_and_scales() -> Result<()> {
    let (_dir, p) = with_sidecar(
        "tdms_segments.tdms",
        r#"
axle_serial = "AX-0042"
[[channel]]
name = "shaft_tacho"
source = "Tacho 1"
kind = "tacho"
unit = "V"
sensitivity = 1000.0
pulses_per_rev = 2
"#,
    );
    let rec = read_recording(&p, &ReadOptions::default())?;
    assert!(matches!(rec.layout, LayoutSource::Sidecar(_)));
    assert_eq!(rec.channels.len(), 1);
    let c = &rec.channels[0];
    assert_eq!(c.spec.name, "shaft_tacho");
    assert_eq!(c.spec.pulses_per_rev, Some(2));
    let want = expected("tdms_segments.tdms");
    let raw: Vec<f64> = want["channels"][1]["values"]
        .as_array()
        .expect("values")
        .iter()
        .map(|v| v.as_f64().unwrap_or(f64::NAN) / 1000.0)
        .collect();
    assert_eq!(c.samples, raw);
    assert_eq!(rec.axle_serial.as_deref(), Some("AX-0042"));
    Ok(())
}

#[test]
fn tdms_root_property_uut_serial_is_the_axle_serial_and_a_differing_map_serial_wins_with_a_warning()
-> Result<()> {
    // npTDMS wrote `UUT Serial` (and `axle`, which names no serial) as root properties.
    let rec = read_recording(&fixture("tdms_serial.tdms"), &ReadOptions::default())?;
    assert_eq!(rec.axle_serial.as_deref(), Some("AX-0107"));
    assert_eq!(rec.start_time.as_deref(), Some("2024-05-01T08:30:00.250Z"));
    let map = "[[channel]]\nname = \"acc_pinion\"\nkind = \"acceleration\"\n\n[[channel]]\nname = \"tacho\"\nkind = \"tacho\"\npulses_per_rev = 1\n";
    // The map's serial, when it names one, is the engineer's word for this recording.
    let (dir, p) = with_sidecar(
        "tdms_serial.tdms",
        &format!("axle_serial = \"AX-0107\"\n{map}"),
    );
    let r = axlediag::RecordingReader::open(&p, &ReadOptions::default())?;
    assert_eq!(r.info().axle_serial.as_deref(), Some("AX-0107"));
    assert!(r.info().warnings.is_empty(), "{:?}", r.info().warnings);
    std::fs::write(
        dir.path().join("tdms_serial.toml"),
        format!("axle_serial = \"AX-9\"\n{map}"),
    )
    .map_err(|e| Error::io(&p, e))?;
    let r = axlediag::RecordingReader::open(&p, &ReadOptions::default())?;
    assert_eq!(r.info().axle_serial.as_deref(), Some("AX-9"));
    assert_eq!(r.info().warnings.len(), 1);
    let w = &r.info().warnings[0];
    assert!(
        w.contains("`AX-9`") && w.contains("`AX-0107`") && w.contains("UUT Serial"),
        "{w}"
    );
    // analyze prints it and goes on.
    let o = crate::common::axlediag(
        &["analyze", "tdms_serial.tdms", "--no-plots", "--out", "out"],
        dir.path(),
    );
    let text = crate::common::text(&o);
    assert!(o.status.success(), "{text}");
    assert!(
        text.contains("warning: tdms_serial.tdms: axle serial `AX-9`"),
        "{text}"
    );
    Ok(())
}

#[test]
fn tdms_map_naming_a_channel_the_file_lacks_lists_the_available_ones() {
    let (_dir, p) = with_sidecar(
        "tdms_segments.tdms",
        "[[channel]]\nname = \"acc_ring\"\nkind = \"acceleration\"\n",
    );
    let e = read_recording(&p, &ReadOptions::default()).expect_err("acc_ring is not in the file");
    assert!(
        matches!(e, Error::Ingest(IngestError::MapChannelMissing { .. })),
        "{e:?}"
    );
    let msg = e.to_string();
    assert!(
        msg.contains("acc_ring") && msg.contains("acc_pinion, tacho"),
        "{msg}"
    );
}

#[test]
fn tdms_map_naming_the_string_channel_is_channel_not_numeric() {
    let (_dir, p) = with_sidecar(
        "tdms_contiguous.tdms",
        "[[channel]]\nname = \"comment\"\nkind = \"acceleration\"\n",
    );
    let e = read_recording(&p, &ReadOptions::default()).expect_err("strings are not samples");
    assert!(
        matches!(&e, Error::Ingest(IngestError::ChannelNotNumeric { found, .. }) if found == "string"),
        "{e:?}"
    );
}

#[test]
fn tdms_given_rate_that_disagrees_with_wf_increment_is_rate_mismatch() {
    let opts = ReadOptions {
        rate_hz: Some(4000.0),
        ..ReadOptions::default()
    };
    let e =
        read_recording(&fixture("tdms_contiguous.tdms"), &opts).expect_err("2000 Hz in the file");
    assert!(
        matches!(
            e,
            Error::Ingest(IngestError::SampleRateMismatch {
                expected_hz: 4000.0,
                actual_hz: 2000.0,
                ..
            })
        ),
        "{e:?}"
    );
}

// ---------------------------------------------------------------- TDMS: files built here

/// An object of [`segment`]: path, raw index `(type code, values)` or `None`, f64 properties.
type TestObject<'a> = (&'a str, Option<(u32, u64)>, &'a [(&'a str, f64)]);

/// One TDMS segment, little-endian, version 4713: `objects` are (path, raw index as
/// `(type code, values)` or `None` for none, f64 properties), `raw` the raw data.
fn segment(toc: u32, objects: &[TestObject], raw: &[u8]) -> Vec<u8> {
    let string = |s: &str| [&(s.len() as u32).to_le_bytes()[..], s.as_bytes()].concat();
    let mut meta = (objects.len() as u32).to_le_bytes().to_vec();
    for (path, index, props) in objects {
        meta.extend(string(path));
        match index {
            None => meta.extend(0xFFFF_FFFFu32.to_le_bytes()),
            Some((code, n)) => {
                meta.extend(20u32.to_le_bytes());
                meta.extend(code.to_le_bytes());
                meta.extend(1u32.to_le_bytes());
                meta.extend(n.to_le_bytes());
            }
        }
        meta.extend((props.len() as u32).to_le_bytes());
        for (k, v) in *props {
            meta.extend(string(k));
            meta.extend(10u32.to_le_bytes());
            meta.extend(v.to_le_bytes());
        }
    }
    let mut out = b"TDSm".to_vec();
    out.extend(toc.to_le_bytes());
    out.extend(4713u32.to_le_bytes());
    out.extend(((meta.len() + raw.len()) as u64).to_le_bytes());
    out.extend((meta.len() as u64).to_le_bytes());
    out.extend(meta);
    out.extend(raw);
    out
}

/// kTocMetaData | kTocNewObjList | kTocRawData.
const TOC_META_NEW_RAW: u32 = (1 << 1) | (1 << 2) | (1 << 3);

fn f64_bytes(v: &[f64]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

#[test]
fn tdms_channels_at_two_rates_name_both_channels_and_rates() {
    let file = segment(
        TOC_META_NEW_RAW,
        &[
            ("/'g'/'acc_a'", Some((10, 2)), &[("wf_increment", 0.001)]),
            ("/'g'/'acc_b'", Some((10, 2)), &[("wf_increment", 0.0005)]),
        ],
        &f64_bytes(&[1.0, 2.0, 3.0, 4.0]),
    );
    let e = read_bytes(file, "two_rates.tdms").expect_err("two rates");
    assert!(
        matches!(
            &e,
            Error::Ingest(IngestError::ChannelRatesDiffer { first_rate_hz: 1000.0, rate_hz: 2000.0, channel, .. })
                if channel == "acc_b"
        ),
        "{e:?}"
    );
}

#[test]
fn tdms_channels_of_two_lengths_are_channel_lengths_differ() {
    let file = segment(
        TOC_META_NEW_RAW,
        &[
            ("/'g'/'acc_a'", Some((10, 3)), &[("wf_increment", 0.001)]),
            ("/'g'/'acc_b'", Some((10, 1)), &[("wf_increment", 0.001)]),
        ],
        &f64_bytes(&[1.0, 2.0, 3.0, 4.0]),
    );
    let e = read_bytes(file, "two_lengths.tdms").expect_err("two lengths");
    assert!(
        matches!(
            e,
            Error::Ingest(IngestError::ChannelLengthsDiffer {
                first_frames: 3,
                frames: 1,
                ..
            })
        ),
        "{e:?}"
    );
}

#[test]
fn tdms_without_wf_increment_needs_a_rate_and_takes_a_given_one() -> Result<()> {
    let file = segment(
        TOC_META_NEW_RAW,
        &[("/'g'/'acc_a'", Some((10, 2)), &[])],
        &f64_bytes(&[1.0, 2.0]),
    );
    let e = read_bytes(file.clone(), "no_rate.tdms").expect_err("no rate");
    assert!(
        matches!(&e, Error::Ingest(IngestError::ChannelRateMissing { property, .. }) if property == "wf_increment"),
        "{e:?}"
    );
    let opts = ReadOptions {
        rate_hz: Some(500.0),
        ..ReadOptions::default()
    };
    let rec = read_recording_from(Cursor::new(file), Path::new("no_rate.tdms"), &opts)?;
    assert_eq!(
        (rec.sample_rate_hz, rec.channels[0].samples.clone()),
        (500.0, vec![1.0, 2.0])
    );
    Ok(())
}

#[test]
fn tdms_g_unit_is_converted_to_metres_per_second_squared() -> Result<()> {
    let string = |s: &str| [&(s.len() as u32).to_le_bytes()[..], s.as_bytes()].concat();
    // One channel named `housing` (no known prefix) whose unit_string is `g`.
    let mut meta = 1u32.to_le_bytes().to_vec();
    meta.extend(string("/'g'/'housing'"));
    meta.extend([20u32, 10, 1].iter().flat_map(|x| x.to_le_bytes()));
    meta.extend(1u64.to_le_bytes());
    meta.extend(1u32.to_le_bytes());
    meta.extend(string("unit_string"));
    meta.extend(0x20u32.to_le_bytes());
    meta.extend(string("g"));
    let mut file = b"TDSm".to_vec();
    file.extend(TOC_META_NEW_RAW.to_le_bytes());
    file.extend(4712u32.to_le_bytes());
    file.extend(((meta.len() + 8) as u64).to_le_bytes());
    file.extend((meta.len() as u64).to_le_bytes());
    file.extend(meta);
    file.extend(2.0f64.to_le_bytes());
    let opts = ReadOptions {
        rate_hz: Some(100.0),
        ..ReadOptions::default()
    };
    let rec = read_recording_from(Cursor::new(file), Path::new("g.tdms"), &opts)?;
    let c = &rec.channels[0];
    assert_eq!(
        (c.spec.kind, c.spec.unit.as_str()),
        (ChannelKind::Acceleration, "m/s^2")
    );
    assert!((c.samples[0] - 2.0 * 9.806_65).abs() < 1e-12);
    Ok(())
}

#[test]
fn tdms_big_endian_and_daqmx_segments_are_unsupported_with_the_flag_named() {
    for (bit, needle) in [(6, "big-endian"), (7, "DAQmx")] {
        let mut file = bytes("tdms_contiguous.tdms");
        file[4] |= 1 << bit;
        let e = read_bytes(file, "flagged.tdms").expect_err("unsupported flag");
        assert!(
            matches!(
                e,
                Error::Ingest(IngestError::TdmsUnsupported { segment: 0, .. })
            ),
            "{e:?}"
        );
        assert!(e.to_string().contains(needle), "{e}");
    }
}

#[test]
fn tdms_daqmx_raw_data_index_is_unsupported_naming_the_object() {
    let mut file = segment(
        TOC_META_NEW_RAW,
        &[("/'g'/'acc_a'", Some((10, 1)), &[])],
        &f64_bytes(&[1.0]),
    );
    // The raw data index length field follows the 4-byte count and the 18-byte path string.
    let at = 28 + 4 + 4 + "/'g'/'acc_a'".len();
    file[at..at + 4].copy_from_slice(&0x6912_0000u32.to_le_bytes());
    let e = read_bytes(file, "daqmx.tdms").expect_err("DAQmx");
    assert!(
        matches!(&e, Error::Ingest(IngestError::TdmsUnsupported { object, .. }) if object == "/'g'/'acc_a'"),
        "{e:?}"
    );
}

#[test]
fn tdms_cut_at_every_length_is_a_typed_error_or_fewer_whole_segments() {
    let full = bytes("tdms_segments.tdms");
    for len in 0..full.len() {
        match read_bytes(full[..len].to_vec(), "cut.tdms") {
            Ok(rec) => assert!(rec.frames() < 210, "cut at {len}: {} frames", rec.frames()),
            Err(Error::Ingest(
                IngestError::TdmsTruncated { .. }
                | IngestError::TdmsFormat { .. }
                | IngestError::ZeroChannels { .. },
            )) => {}
            Err(e) => panic!("cut at {len}: unexpected {e:?}"),
        }
    }
}

#[test]
fn tdms_cut_inside_the_raw_data_names_segment_and_bytes_needed() {
    let full = bytes("tdms_contiguous.tdms");
    let e = read_bytes(full[..full.len() - 10].to_vec(), "cut.tdms").expect_err("cut");
    match &e {
        Error::Ingest(IngestError::TdmsTruncated {
            segment: 1,
            part,
            needed_bytes,
            file_bytes,
            ..
        }) => {
            assert_eq!(part, "raw data");
            assert_eq!(
                (*needed_bytes, *file_bytes),
                (full.len() as u64, full.len() as u64 - 10)
            );
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn tdms_bad_tag_and_version_are_tdms_format_with_expected_and_found() {
    let mut file = bytes("tdms_types.tdms");
    file[0..4].copy_from_slice(b"TDSh");
    let e = read_bytes(file, "index.tdms").expect_err("index file");
    assert!(e.to_string().contains("tdms_index"), "{e}");
    let mut file = bytes("tdms_types.tdms");
    file[8..12].copy_from_slice(&4711u32.to_le_bytes());
    let e = read_bytes(file, "version.tdms").expect_err("version");
    assert!(
        matches!(&e, Error::Ingest(IngestError::TdmsFormat { offset: 8, actual, .. }) if actual == "4711"),
        "{e:?}"
    );
}

// ---------------------------------------------------------------- UFF 58

#[test]
fn uff58_ascii_and_binary_time_responses_match_pyuff() -> Result<()> {
    for name in ["uff_ascii.uff", "uff_binary.uff"] {
        let rec = read_recording(&fixture(name), &ReadOptions::default())?;
        let want = expected(name);
        let chans = want["channels"].as_array().expect("channels");
        assert_eq!(rec.channels.len(), chans.len(), "{name}");
        // pyuff reads the increment 4.88281e-04 s; its print resolution holds 2048 Hz exactly.
        let inc = chans[0]["abscissa_inc"].as_f64().expect("increment");
        assert!((1.0 / inc - 2048.0).abs() < 2048.0 * 1e-5);
        assert_eq!(rec.sample_rate_hz, 2048.0, "{name}");
        for (c, w) in rec.channels.iter().zip(chans) {
            assert_eq!(c.spec.name, w["name"].as_str().unwrap_or_default());
            assert_eq!(c.spec.unit, w["unit"].as_str().unwrap_or_default());
            assert_values(
                &format!("{name} {}", c.spec.name),
                &c.samples,
                w["values"].as_array().expect("values"),
                VALUE_REL_TOL,
            );
        }
        assert_eq!(rec.channels[2].spec.kind, ChannelKind::Sound);
    }
    Ok(())
}

#[test]
fn uff58_map_may_name_a_channel_by_node_and_direction() -> Result<()> {
    let (_dir, p) = with_sidecar(
        "uff_binary.uff",
        "[[channel]]\nname = \"ring\"\nsource = \"102+Z\"\nkind = \"acceleration\"\n",
    );
    let rec = read_recording(&p, &ReadOptions::default())?;
    let want = expected("uff_binary.uff");
    assert_eq!(rec.channels[0].spec.name, "ring");
    assert_values(
        "ring",
        &rec.channels[0].samples,
        want["channels"][1]["values"].as_array().expect("values"),
        VALUE_REL_TOL,
    );
    Ok(())
}

#[test]
fn uff58_binary_cut_short_is_uff_format_naming_the_dataset() {
    let full = bytes("uff_binary.uff");
    for len in (0..full.len()).step_by(97) {
        match read_bytes(full[..len].to_vec(), "cut.uff") {
            Err(Error::Ingest(
                IngestError::UffFormat { .. } | IngestError::UffNoDataset { .. },
            )) => {}
            Ok(rec) => assert!(rec.channels.len() < 3, "cut at {len}"),
            Err(e) => panic!("cut at {len}: {e:?}"),
        }
    }
    let e = read_bytes(full[..full.len() - 100].to_vec(), "cut.uff").expect_err("cut");
    assert!(
        matches!(e, Error::Ingest(IngestError::UffFormat { dataset: 3, .. })),
        "{e:?}"
    );
}

#[test]
fn uff58_ascii_value_that_is_not_a_number_names_line_and_text() {
    let text = String::from_utf8(bytes("uff_ascii.uff")).expect("ASCII");
    let bad = text.replacen("e-01 ", "e-0x ", 1);
    assert_ne!(bad, text);
    let e = read_bytes(bad.into_bytes(), "bad.uff").expect_err("bad value");
    assert!(
        matches!(e, Error::Ingest(IngestError::UffFormat { .. })),
        "{e:?}"
    );
    assert!(e.to_string().contains("0x"), "{e}");
}

#[test]
fn analyze_export_uff58_writes_the_spectra_as_type_12_datasets_that_read_back() -> Result<()> {
    use axlediag::ingest::uff58::{Abscissa, Ordinate, read_uff58};
    let dir = tempfile::tempdir().expect("tempdir");
    let wav = crate::common::root().join("tests/fixtures/bad/flat_tacho.wav");
    let o = crate::common::axlediag(
        &[
            "analyze",
            wav.to_str().expect("UTF-8 path"),
            "--speed-rpm",
            "1311",
            "--no-plots",
            "--export",
            "uff58",
            "--out",
            "out",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", crate::common::text(&o));
    let uff = dir.path().join("out/spectrum.uff");
    let mut f = std::fs::File::open(&uff).map_err(|e| Error::io(&uff, e))?;
    let sets = read_uff58(&mut f, &uff)?;
    let csv = std::fs::read_to_string(dir.path().join("out/spectrum.csv")).expect("spectrum.csv");
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().expect("number")).collect())
        .collect();
    assert_eq!(
        sets.len(),
        rows[0].len() - 1,
        "one dataset per spectrum column"
    );
    for (k, s) in sets.iter().enumerate() {
        assert_eq!((s.function_type, s.abscissa_unit.as_str()), (12, "Hz"));
        let Abscissa::Even { min, increment, .. } = s.abscissa else {
            panic!("even abscissa expected")
        };
        let step = rows[1][0] - rows[0][0];
        assert!(
            min == 0.0 && (increment - step).abs() <= 5e-6 * step,
            "{increment} vs {step}"
        );
        let Ordinate::Real(v) = &s.ordinate else {
            panic!("real values expected")
        };
        assert_eq!(v.len(), rows.len());
        for (i, row) in rows.iter().enumerate() {
            // spectrum.csv prints 7 significant digits, the UFF 12.
            assert!(
                (v[i] - row[k + 1]).abs() <= 1e-6 * row[k + 1].abs() + 1e-300,
                "{i}"
            );
        }
    }
    // A file of spectra holds no time response: as a recording it is UffNoDataset.
    let e = read_recording(&uff, &ReadOptions::default()).expect_err("no time response");
    assert!(
        matches!(e, Error::Ingest(IngestError::UffNoDataset { .. })),
        "{e:?}"
    );
    // pyuff, when installed, reads the same datasets.
    let script = "import sys, pyuff\nfor d in pyuff.UFF(sys.argv[1]).read_sets():\n    print(d['func_type'], len(d['data']), repr(float(d['data'][3])), d['id1'].strip())\n";
    match std::process::Command::new("python3")
        .args(["-c", script, uff.to_str().unwrap_or("")])
        .output()
    {
        Ok(out) if out.status.success() => {
            let text = String::from_utf8_lossy(&out.stdout);
            let lines: Vec<&str> = text.lines().collect();
            assert_eq!(lines.len(), sets.len(), "{text}");
            for (line, s) in lines.iter().zip(&sets) {
                let f: Vec<&str> = line.splitn(4, ' ').collect();
                let Ordinate::Real(v) = &s.ordinate else {
                    unreachable!()
                };
                assert_eq!(
                    (f[0], f[1].parse::<usize>().ok()),
                    ("12", Some(v.len())),
                    "{line}"
                );
                assert_eq!(f[2].parse::<f64>().ok(), Some(v[3]), "{line}");
                assert_eq!(f[3], s.id1);
            }
        }
        Ok(out) => println!(
            "skipping the pyuff check: python3 with pyuff not usable ({})",
            String::from_utf8_lossy(&out.stderr)
                .lines()
                .last()
                .unwrap_or("")
        ),
        Err(e) => println!("skipping the pyuff check: no python3 ({e})"),
    }
    Ok(())
}

/// Runs `analyze --export uff58` on run-up `wav` (with its sidecar) in `dir` and checks
/// order_cuts.uff against order_cuts.csv, and against pyuff when installed; returns how many
/// datasets have an even abscissa and how many in all.
fn check_order_cuts_uff(dir: &Path, wav: &str) -> Result<(usize, usize)> {
    use axlediag::ingest::uff58::{Abscissa, Ordinate, read_uff58};
    let out = format!("out_{wav}");
    let o = crate::common::axlediag(
        &[
            "analyze",
            wav,
            "--no-plots",
            "--export",
            "uff58",
            "--out",
            &out,
        ],
        dir,
    );
    let stdout = crate::common::text(&o);
    assert!(o.status.success(), "{stdout}");
    assert!(stdout.contains("order_cuts.uff"), "{stdout}");
    let map = axlediag::ChannelMap::load(&dir.join(wav).with_extension("toml"))?;
    let uff = dir.join(&out).join("order_cuts.uff");
    let mut f = std::fs::File::open(&uff).map_err(|e| Error::io(&uff, e))?;
    let sets = read_uff58(&mut f, &uff)?;
    // order_cuts.csv, one dataset per (channel, order) in its row order.
    let rows = crate::runup::read_cuts(&dir.join(&out).join("order_cuts.csv"));
    let mut cuts: Vec<Vec<&crate::runup::CutRow>> = Vec::new();
    for r in &rows {
        match cuts.last_mut() {
            Some(c) if c[0].0 == r.0 && c[0].1 == r.1 => c.push(r),
            _ => cuts.push(vec![r]),
        }
    }
    assert_eq!(
        sets.len(),
        cuts.len(),
        "{wav}: one dataset per channel and order"
    );
    for (s, cut) in sets.iter().zip(&cuts) {
        let (channel, order, name) = (&cut[0].0, cut[0].1, &cut[0].2);
        let unit = map
            .channels
            .iter()
            .find(|c| &c.name == channel)
            .map(|c| c.unit.as_str());
        assert_eq!(
            (
                s.function_type,
                s.abscissa_unit.as_str(),
                Some(s.unit.as_str())
            ),
            (27, "rpm", unit)
        );
        let (ch, k) = s
            .id1
            .split_once(" order ")
            .expect("`<channel> order <order>`");
        assert_eq!(ch, channel);
        assert!(
            (k.parse::<f64>().unwrap_or(f64::NAN) - order).abs() <= 5e-7,
            "{}",
            s.id1
        );
        assert!(s.id2.starts_with(name.as_str()), "{}", s.id2);
        let Ordinate::Complex(v) = &s.ordinate else {
            panic!("complex values expected")
        };
        assert_eq!(v.len(), cut.len(), "{}", s.id1);
        let rpm: Vec<f64> = match &s.abscissa {
            Abscissa::Even { min, increment, .. } => {
                (0..v.len()).map(|k| min + k as f64 * increment).collect()
            }
            Abscissa::Uneven(x) => x.clone(),
        };
        // The CSV prints rpm to 0.1, amplitude to 10 digits and phase to 1e-6 rad; the UFF the
        // bin centres to 6 digits and the complex values to 12.
        for ((x, (re, im)), r) in rpm.iter().zip(v).zip(cut) {
            assert!(
                (x - r.3).abs() <= 0.05 + 1e-9,
                "{}: {x} vs {} rpm",
                s.id1,
                r.3
            );
            let (a, p) = (re.hypot(*im), im.atan2(*re));
            assert!(
                (a - r.4).abs() <= 5e-10 * r.4 + 1e-300,
                "{}: {a} vs {}",
                s.id1,
                r.4
            );
            assert!(
                crate::runup::wrap(p - r.5).abs() <= 5e-7 + 1e-9,
                "{}: {p} vs {}",
                s.id1,
                r.5
            );
        }
    }
    // pyuff, when installed, reads the same function type, abscissa and values.
    let script = "import sys, json, pyuff\nprint(json.dumps([{'func_type': int(d['func_type']), 'abscissa': int(d['abscissa_spec_data_type']), 'units': d['abscissa_axis_units_lab'].strip(), 'x': [float(x) for x in d['x']], 're': [float(z.real) for z in d['data']], 'im': [float(z.imag) for z in d['data']]} for d in pyuff.UFF(sys.argv[1]).read_sets()]))\n";
    match std::process::Command::new("python3")
        .args(["-c", script, uff.to_str().unwrap_or("")])
        .output()
    {
        Ok(out) if out.status.success() => {
            let got: Value = serde_json::from_slice(&out.stdout).expect("pyuff printed JSON");
            let got = got.as_array().expect("datasets");
            assert_eq!(got.len(), sets.len());
            for (d, s) in got.iter().zip(&sets) {
                assert_eq!(
                    (
                        d["func_type"].as_u64(),
                        d["abscissa"].as_u64(),
                        d["units"].as_str()
                    ),
                    (Some(27), Some(19), Some("rpm"))
                );
                let Ordinate::Complex(v) = &s.ordinate else {
                    unreachable!()
                };
                let num = |k: &str, i: usize| d[k][i].as_f64().unwrap_or(f64::NAN);
                assert_eq!(d["x"].as_array().map(Vec::len), Some(v.len()));
                for (i, (re, im)) in v.iter().enumerate() {
                    let x = match &s.abscissa {
                        Abscissa::Even { min, increment, .. } => min + i as f64 * increment,
                        Abscissa::Uneven(x) => x[i],
                    };
                    assert!((num("x", i) - x).abs() <= 1e-9 * x, "{}: bin {i}", s.id1);
                    assert_eq!(
                        (num("re", i), num("im", i)),
                        (*re, *im),
                        "{}: bin {i}",
                        s.id1
                    );
                }
            }
        }
        Ok(out) => println!(
            "skipping the pyuff check: python3 with pyuff not usable ({})",
            String::from_utf8_lossy(&out.stderr)
                .lines()
                .last()
                .unwrap_or("")
        ),
        Err(e) => println!("skipping the pyuff check: no python3 ({e})"),
    }
    let even = sets
        .iter()
        .filter(|s| matches!(s.abscissa, Abscissa::Even { .. }))
        .count();
    Ok((even, sets.len()))
}

#[test]
fn analyze_export_uff58_writes_the_order_cuts_of_a_run_up_as_order_functions_against_rpm()
-> Result<()> {
    use axlediag::ingest::{WavSampleFormat, write_wav};
    let dir = tempfile::tempdir().map_err(|e| Error::io("tempdir", e))?;
    // A 20 s sweep of two tones: every order has a window in each bin it reaches (even abscissa).
    let rec = crate::runup::runup_recording(&[(9.0, 1.0, 0.3), (18.0, 0.4, -1.1)], 0.05);
    let wav = dir.path().join("runup.wav");
    write_wav(&wav, &rec, WavSampleFormat::Float32)?;
    rec.channel_map().write_sidecar(&wav)?;
    let (even, all) = check_order_cuts_uff(dir.path(), "runup.wav")?;
    assert!(all >= 5 && even == all, "{even} of {all} even");
    // The shortest synthesized run-up (6 s, 11 channels): its windows miss some 50 rpm bins
    // (uneven abscissa).
    let o = crate::common::axlediag(
        &[
            "synth",
            "--cycle",
            "run-up",
            "--duration-s",
            "6",
            "--out",
            "synth.wav",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", crate::common::text(&o));
    let (even, all) = check_order_cuts_uff(dir.path(), "synth.wav")?;
    assert!(all > 6 && even < all, "{even} of {all} even");
    println!(
        "synthesized run-up: {all} order cuts, {} with an uneven abscissa",
        all - even
    );
    Ok(())
}
