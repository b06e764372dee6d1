//! ASAM MDF4 against its peer: fixtures written by asammdf 8.8.35 (or byte by byte where it
//! writes no such file), read here and compared with what asammdf reads
//! (`tests/fixtures/formats/expected_mdf4.json`, `tools/make_format_fixtures.py`); files cut
//! short or corrupted give typed errors; `analyze --export mdf4` writes a file asammdf opens.

use crate::peer_fixtures::{
    assert_blocks_of_7_equal_the_whole, assert_values, bytes, expected_in, fixture, read_bytes,
    with_sidecar,
};
use axlediag::error::IngestError;
use axlediag::ingest::LayoutSource;
use axlediag::ingest::mdf4::{
    Mdf4Abscissa, Mdf4Column, Mdf4Group, Mdf4Header, Mdf4Master, Mdf4Storage, write_mdf4_to,
};
use axlediag::ingest::{WavSampleFormat, write_wav};
use axlediag::{
    ChannelKind, Error, ReadOptions, Recording, Result, read_recording, read_recording_from,
};
use serde_json::Value;
use std::io::Cursor;
use std::path::Path;

/// Values equal to round-off: asammdf and axlediag decode the same binary numbers (a rational
/// conversion may round its last bit differently: asammdf evaluates `x · P2/P6`).
const VALUE_REL_TOL: f64 = 1e-12;

fn expected(name: &str) -> Value {
    expected_in("expected_mdf4.json", name)
}

/// Byte offset of the `nth` block with id `id` (e.g. `##DG`) in `file`.
fn block_at(file: &[u8], id: &[u8; 4], nth: usize) -> usize {
    file.windows(4)
        .enumerate()
        .filter(|(_, w)| *w == id)
        .map(|(i, _)| i)
        .nth(nth)
        .unwrap_or_else(|| panic!("no block {} number {nth}", String::from_utf8_lossy(id)))
}

fn put_u64(file: &mut [u8], at: usize, v: u64) {
    file[at..at + 8].copy_from_slice(&v.to_le_bytes());
}

/// `file` with the u64 `offset` bytes into its `nth` block `id` set to `v`.
fn patched(file: &[u8], id: &[u8; 4], nth: usize, offset: usize, v: u64) -> Vec<u8> {
    let mut f = file.to_vec();
    put_u64(&mut f, block_at(file, id, nth) + offset, v);
    f
}

/// Recording of `name` read without a map against asammdf's group `group`: names, units (the
/// channels that asammdf gives none take the conversion's, `unit_from_conversion`), rate, start
/// time and every value.
fn matches_asammdf(name: &str, group: usize, unit_from_conversion: &[&str]) -> Result<Recording> {
    let rec = read_recording(&fixture(name), &ReadOptions::default())?;
    let want = expected(name);
    let g = want["groups"]
        .as_array()
        .expect("groups")
        .iter()
        .find(|g| g["index"].as_u64() == Some(group as u64))
        .expect("the group")
        .clone();
    let numeric: Vec<&Value> = g["channels"]
        .as_array()
        .expect("channels")
        .iter()
        .filter(|c| c["numeric"].as_bool() == Some(true))
        .collect();
    assert_eq!(rec.channels.len(), numeric.len(), "{name}: channel count");
    for (c, w) in rec.channels.iter().zip(&numeric) {
        let wname = w["name"].as_str().unwrap_or_default();
        assert_eq!(c.spec.name, wname, "{name}");
        if !unit_from_conversion.contains(&wname) {
            assert_eq!(
                c.spec.unit,
                w["unit"].as_str().unwrap_or_default(),
                "{name}"
            );
        }
        assert_values(
            &format!("{name} {}", c.spec.name),
            &c.samples,
            w["values"].as_array().expect("values"),
            VALUE_REL_TOL,
        );
    }
    let rate = g["rate_hz"].as_f64().expect("rate");
    assert!(
        (rec.sample_rate_hz - rate).abs() <= 1e-9 * rate,
        "{name}: {} Hz vs asammdf {rate} Hz",
        rec.sample_rate_hz
    );
    assert_eq!(
        rec.start_time.as_deref(),
        g["start_time"].as_str(),
        "{name}"
    );
    assert_eq!(rec.layout, LayoutSource::FileNames, "{name}");
    Ok(rec)
}

// ---------------------------------------------------------------- peer files

#[test]
fn mdf4_plain_file_matches_asammdf_names_units_values_rate_and_start_time() -> Result<()> {
    let rec = matches_asammdf("mdf4_plain.mf4", 0, &[])?;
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
    assert_eq!(
        (rec.frames(), rec.start_time.as_deref()),
        (200, Some("2024-05-01T08:30:00.250Z"))
    );
    Ok(())
}

#[test]
fn mdf4_deflate_and_transposed_deflate_match_asammdf_and_the_plain_file() -> Result<()> {
    let plain = read_recording(&fixture("mdf4_plain.mf4"), &ReadOptions::default())?;
    for name in ["mdf4_deflate.mf4", "mdf4_transposed.mf4"] {
        let rec = matches_asammdf(name, 0, &[])?;
        let file = bytes(name);
        // 1 KiB fragments: a list of several compressed blocks under a header list.
        assert!(block_at(&file, b"##HL", 0) > 0 && block_at(&file, b"##DZ", 3) > 0);
        for (a, b) in rec.channels.iter().zip(&plain.channels) {
            assert_eq!(a.samples, b.samples, "{name} {}", a.spec.name);
        }
    }
    Ok(())
}

#[test]
fn mdf4_conversions_match_asammdf_and_the_text_channel_is_left_out() -> Result<()> {
    let rec = matches_asammdf("mdf4_conversions.mf4", 0, &[])?;
    assert!(rec.channel("status").is_none());
    // The table without interpolation takes the lower key half-way (raw 5 → key 0, 15 → 10).
    let tab = &rec.channel("torque_tab").expect("torque_tab").samples;
    assert_eq!(
        (tab[5], tab[15], tab[16], tab[40]),
        (0.0, 100.0, 150.0, 160.0)
    );
    // The range table: [0, 1) → 1, [1, 2) → 2, [2, 3) → 3, else -1; raw = i/16 - 0.5.
    let rtab = &rec.channel("mic_rtab").expect("mic_rtab").samples;
    assert_eq!(
        (rtab[7], rtab[8], rtab[24], rtab[55], rtab[56]),
        (-1.0, 1.0, 2.0, 3.0, -1.0)
    );
    Ok(())
}

#[test]
fn mdf4_unsorted_record_ids_bit_fields_and_big_endian_values_match_asammdf() -> Result<()> {
    // asammdf 8.8.35 gives `acc_bits` no unit; the MDF 4 standard gives it the conversion's
    // (cc_md_unit applies when cn_md_unit is NIL).
    let rec = matches_asammdf("mdf4_unsorted.mf4", 0, &["acc_bits"])?;
    assert_eq!(
        rec.channel("acc_bits").map(|c| c.spec.unit.as_str()),
        Some("m/s^2")
    );
    // The 1000 Hz group's master is u32 ticks of 1 µs starting at 5000: the start time is 5 ms on.
    assert_eq!(rec.start_time.as_deref(), Some("2024-05-01T08:30:00.255Z"));
    assert_eq!(rec.frames(), 40);
    Ok(())
}

#[test]
fn mdf4_two_rates_without_a_map_reads_the_vibration_group() -> Result<()> {
    let rec = matches_asammdf("mdf4_two_rates.mf4", 1, &[])?;
    assert_eq!((rec.sample_rate_hz, rec.frames()), (4000.0, 240));
    Ok(())
}

#[test]
fn mdf4_read_in_blocks_of_7_frames_equals_the_whole_file() -> Result<()> {
    for name in [
        "mdf4_plain.mf4",
        "mdf4_deflate.mf4",
        "mdf4_transposed.mf4",
        "mdf4_two_rates.mf4",
        "mdf4_unsorted.mf4",
    ] {
        assert_blocks_of_7_equal_the_whole(name)?;
    }
    Ok(())
}

/// asammdf's values of channel `channel` of group `group` of `name`.
fn peer_values(name: &str, group: u64, channel: &str) -> Vec<Value> {
    expected(name)["groups"]
        .as_array()
        .expect("groups")
        .iter()
        .find(|g| g["index"].as_u64() == Some(group))
        .and_then(|g| {
            g["channels"]
                .as_array()
                .expect("channels")
                .iter()
                .find(|c| c["name"] == channel)
                .map(|c| c["values"].as_array().expect("values").clone())
        })
        .expect("the channel")
}

#[test]
fn mdf4_header_comment_serial_number_is_the_axle_serial_and_the_daq_tree_serial_is_not()
-> Result<()> {
    // asammdf wrote the header comment: `<tree name="DAQ"><e name="serial">NI-4711</e></tree>`,
    // then `<e name="serial_number">AX-0213</e>`, in its common_properties.
    let rec = read_recording(&fixture("mdf4_serial.mf4"), &ReadOptions::default())?;
    assert_eq!(rec.axle_serial.as_deref(), Some("AX-0213"));
    assert_eq!(rec.start_time.as_deref(), Some("2024-05-01T08:30:00.250Z"));
    assert_eq!(rec.frames(), 64);
    // The files without a serial in their header comment state none.
    let plain = read_recording(&fixture("mdf4_plain.mf4"), &ReadOptions::default())?;
    assert_eq!(plain.axle_serial, None);
    // A map's serial wins; a different one is a warning naming both.
    let (_dir, p) = with_sidecar(
        "mdf4_serial.mf4",
        "axle_serial = \"AX-0214\"\n[[channel]]\nname = \"acc_pinion\"\nkind = \"acceleration\"\n",
    );
    let r = axlediag::RecordingReader::open(&p, &ReadOptions::default())?;
    assert_eq!(r.info().axle_serial.as_deref(), Some("AX-0214"));
    let w = r.info().warnings.join("\n");
    assert!(
        w.contains("`AX-0214`") && w.contains("`AX-0213`") && w.contains("serial_number"),
        "{w}"
    );
    Ok(())
}

#[test]
fn mdf4_map_picks_the_slow_group_by_name_and_by_group_name_and_scales() -> Result<()> {
    let (_dir, p) = with_sidecar(
        "mdf4_two_rates.mf4",
        r#"
[[channel]]
name = "torque_mean"
kind = "torque"
unit = "N*m"
[[channel]]
name = "oil"
source = "slow/oil_temp"
kind = "acceleration"
unit = "degC"
sensitivity = 2.0
"#,
    );
    let rec = read_recording(&p, &ReadOptions::default())?;
    assert!(matches!(rec.layout, LayoutSource::Sidecar(_)));
    assert_eq!((rec.sample_rate_hz, rec.frames()), (100.0, 10));
    assert_values(
        "torque_mean",
        &rec.channels[0].samples,
        &peer_values("mdf4_two_rates.mf4", 0, "torque_mean"),
        VALUE_REL_TOL,
    );
    let halved: Vec<Value> = peer_values("mdf4_two_rates.mf4", 0, "oil_temp")
        .iter()
        .map(|v| Value::from(v.as_f64().unwrap_or(f64::NAN) / 2.0))
        .collect();
    assert_values("oil", &rec.channels[1].samples, &halved, VALUE_REL_TOL);
    Ok(())
}

#[test]
fn mdf4_map_naming_channels_of_both_rates_names_both_channels_and_rates() {
    let (_dir, p) = with_sidecar(
        "mdf4_two_rates.mf4",
        "[[channel]]\nname = \"acc_pinion\"\nkind = \"acceleration\"\n\
         [[channel]]\nname = \"torque_mean\"\nkind = \"torque\"\n",
    );
    let e = read_recording(&p, &ReadOptions::default()).expect_err("two rates");
    assert!(
        matches!(
            &e,
            Error::Ingest(IngestError::ChannelRatesDiffer { first_channel, first_rate_hz: 4000.0, channel, rate_hz: 100.0, .. })
                if first_channel == "acc_pinion" && channel == "torque_mean"
        ),
        "{e:?}"
    );
}

#[test]
fn mdf4_unsorted_map_reads_the_virtual_master_group_at_100_hz() -> Result<()> {
    let (_dir, p) = with_sidecar(
        "mdf4_unsorted.mf4",
        "[[channel]]\nname = \"torque_out\"\nkind = \"torque\"\n",
    );
    let rec = read_recording(&p, &ReadOptions::default())?;
    assert_eq!(rec.sample_rate_hz, 100.0);
    assert_eq!(rec.channels[0].samples, [140.0, 143.0, 146.0, 149.0]);
    assert_eq!(rec.start_time.as_deref(), Some("2024-05-01T08:30:00.250Z"));
    Ok(())
}

#[test]
fn mdf4_map_naming_a_text_channel_is_channel_not_numeric() {
    for (name, channel, found) in [
        (
            "mdf4_conversions.mf4",
            "status",
            "value-to-text conversion (cc_type 7)",
        ),
        (
            "mdf4_unsorted.mf4",
            "note",
            "variable-length signal data (cn_type 1)",
        ),
    ] {
        let (_dir, p) = with_sidecar(
            name,
            &format!("[[channel]]\nname = \"{channel}\"\nkind = \"acceleration\"\n"),
        );
        let e = read_recording(&p, &ReadOptions::default()).expect_err("not numbers");
        assert!(
            matches!(&e, Error::Ingest(IngestError::ChannelNotNumeric { found: f, .. }) if f == found),
            "{e:?}"
        );
    }
}

#[test]
fn mdf4_map_naming_a_missing_channel_lists_the_available_ones() {
    let (_dir, p) = with_sidecar(
        "mdf4_plain.mf4",
        "[[channel]]\nname = \"acc_ring\"\nkind = \"acceleration\"\n",
    );
    let e = read_recording(&p, &ReadOptions::default()).expect_err("no acc_ring");
    assert!(
        matches!(e, Error::Ingest(IngestError::MapChannelMissing { .. })),
        "{e:?}"
    );
    assert!(
        e.to_string()
            .contains("acc_pinion, torque_in, mic_front, tacho"),
        "{e}"
    );
}

#[test]
fn mdf4_given_rate_that_disagrees_with_the_master_is_rate_mismatch() {
    let opts = ReadOptions {
        rate_hz: Some(4000.0),
        ..ReadOptions::default()
    };
    let e = read_recording(&fixture("mdf4_plain.mf4"), &opts).expect_err("2000 Hz in the file");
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

#[test]
fn mdf4_dot_mdf_is_read_when_version_4_and_mdf_3_is_unsupported() -> Result<()> {
    let plain = read_recording(&fixture("mdf4_plain.mf4"), &ReadOptions::default())?;
    let rec = read_bytes(bytes("mdf4_plain.mf4"), "run.mdf")?;
    assert_eq!(rec.channels[0].samples, plain.channels[0].samples);
    let mut v3 = bytes("mdf4_plain.mf4");
    v3[8..16].copy_from_slice(b"3.30    ");
    v3[28..30].copy_from_slice(&330u16.to_le_bytes());
    let e = read_bytes(v3, "run.mdf").expect_err("MDF 3");
    assert!(
        matches!(&e, Error::Ingest(IngestError::Mdf4Unsupported { feature, .. }) if feature.contains("3.30")),
        "{e:?}"
    );
    let mut unfinished = bytes("mdf4_plain.mf4");
    unfinished[0..8].copy_from_slice(b"UnFinMF ");
    let e = read_bytes(unfinished, "run.mf4").expect_err("unfinalized");
    assert!(e.to_string().contains("unfinalized"), "{e}");
    Ok(())
}

#[test]
fn mdf4_algebraic_conversion_is_left_out_without_a_map_and_unsupported_with_one() -> Result<()> {
    // The only linear conversion block (2 parameters) is acc_lin's: make it algebraic.
    let mut file = bytes("mdf4_conversions.mf4");
    let mut patched = 0;
    for n in 0.. {
        let Some(at) = file
            .windows(4)
            .enumerate()
            .filter(|(_, w)| *w == b"##CC")
            .map(|(i, _)| i)
            .nth(n)
        else {
            break;
        };
        let links = u64::from_le_bytes(file[at + 16..at + 24].try_into().expect("8 bytes"));
        let data = at + 24 + 8 * links as usize;
        if file[data] == 1 {
            file[data] = 3;
            patched += 1;
        }
    }
    assert_eq!(patched, 1);
    let rec = read_bytes(file.clone(), "alg.mf4")?;
    assert!(rec.channel("acc_lin").is_none() && rec.channel("acc_rat").is_some());
    let dir = tempfile::tempdir().map_err(|e| Error::io("tempdir", e))?;
    let map = dir.path().join("map.toml");
    std::fs::write(
        &map,
        "[[channel]]\nname = \"acc_lin\"\nkind = \"acceleration\"\n",
    )
    .map_err(|e| Error::io(&map, e))?;
    let opts = ReadOptions {
        channel_map: Some(map),
        ..ReadOptions::default()
    };
    let e =
        read_recording_from(Cursor::new(file), Path::new("alg.mf4"), &opts).expect_err("algebraic");
    assert!(
        matches!(&e, Error::Ingest(IngestError::Mdf4Unsupported { object, feature, .. })
            if object.contains("acc_lin") && feature.contains("algebraic")),
        "{e:?}"
    );
    Ok(())
}

// ---------------------------------------------------------------- bad inputs

#[test]
fn mdf4_bad_block_id_is_mdf4_format_naming_block_offset_expected_and_found() {
    let mut file = bytes("mdf4_plain.mf4");
    let dg = block_at(&file, b"##DG", 0);
    file[dg..dg + 4].copy_from_slice(b"##XX");
    let e = read_bytes(file, "bad_id.mf4").expect_err("bad id");
    match &e {
        Error::Ingest(IngestError::Mdf4Format {
            block,
            offset,
            expected,
            actual,
            ..
        }) => {
            assert_eq!(
                (*block, *offset, expected.as_str(), actual.as_str()),
                ("##DG", dg as u64, "##DG", "##XX")
            );
        }
        other => panic!("{other:?}"),
    }
    assert!(e.to_string().contains(&format!("at byte {dg}")), "{e}");
}

#[test]
fn mdf4_link_past_the_end_is_mdf4_truncated_with_the_length_needed() {
    let mut file = bytes("mdf4_plain.mf4");
    let len = file.len() as u64;
    // hd_dg_first: the header's first link.
    put_u64(&mut file, 64 + 24, len + 64);
    let e = read_bytes(file, "past_end.mf4").expect_err("past the end");
    assert!(
        matches!(
            e,
            Error::Ingest(IngestError::Mdf4Truncated { offset, needed_bytes, file_bytes, .. })
                if offset == len + 64 && needed_bytes == len + 88 && file_bytes == len
        ),
        "{e:?}"
    );
}

#[test]
fn mdf4_absurd_lengths_and_counts_are_typed_errors() {
    let plain = bytes("mdf4_plain.mf4");
    let deflate = bytes("mdf4_deflate.mf4");
    let cases: Vec<(&str, Vec<u8>)> = vec![
        (
            "channel block length 2^62",
            patched(&plain, b"##CN", 0, 8, 1 << 62),
        ),
        (
            "channel link count 2^61",
            patched(&plain, b"##CN", 0, 16, 1 << 61),
        ),
        (
            "block length below the header",
            patched(&plain, b"##CG", 0, 8, 8),
        ),
        (
            "data block past the end",
            patched(&plain, b"##DT", 0, 8, 1 << 40),
        ),
        (
            "inflated length 2^40",
            patched(&deflate, b"##DZ", 0, 32, 1 << 40),
        ),
        ("inflated length one byte short", {
            let mut f = deflate.clone();
            let at = block_at(&f, b"##DZ", 0) + 32;
            let n = u64::from_le_bytes(f[at..at + 8].try_into().expect("8 bytes"));
            put_u64(&mut f, at, n - 1);
            f
        }),
        (
            "compressed length 2^40",
            patched(&deflate, b"##DZ", 0, 40, 1 << 40),
        ),
        (
            "cycle count 2^40",
            patched(&plain, b"##CG", 0, 24 + 48 + 8, 1 << 40),
        ),
    ];
    for (what, file) in cases {
        match read_bytes(file, "absurd.mf4") {
            Err(Error::Ingest(
                IngestError::Mdf4Format { .. } | IngestError::Mdf4Truncated { .. },
            )) => {}
            other => panic!("{what}: {other:?}"),
        }
    }
}

#[test]
fn mdf4_corrupt_deflate_data_is_mdf4_format_naming_the_block() {
    let mut file = bytes("mdf4_deflate.mf4");
    let dz = block_at(&file, b"##DZ", 2);
    for b in &mut file[dz + 48..dz + 64] {
        *b ^= 0x5A;
    }
    let e = read_bytes(file, "corrupt.mf4").expect_err("corrupt");
    assert!(
        matches!(&e, Error::Ingest(IngestError::Mdf4Format { block, offset, .. })
            if *block == "##DZ" && *offset == dz as u64),
        "{e:?}"
    );
}

#[test]
fn mdf4_cut_at_every_length_is_a_typed_error_or_the_whole_file() -> Result<()> {
    for name in ["mdf4_plain.mf4", "mdf4_deflate.mf4", "mdf4_unsorted.mf4"] {
        let full = bytes(name);
        let whole = read_bytes(full.clone(), name)?;
        for len in 0..full.len() {
            match read_bytes(full[..len].to_vec(), name) {
                Ok(rec) => assert_eq!(rec, whole, "{name} cut at {len}"),
                Err(Error::Ingest(
                    IngestError::Mdf4Truncated { .. } | IngestError::Mdf4Format { .. },
                )) => {}
                Err(e) => panic!("{name} cut at {len}: unexpected {e:?}"),
            }
        }
    }
    Ok(())
}

// ---------------------------------------------------------------- the writer

/// A one-group file of `t` and three columns, as [`write_mdf4_to`] writes it.
fn written(t: &[f64], a: &[f64], b: &[f64], c: &[f64]) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    write_mdf4_to(
        &mut out,
        Path::new("mem.mf4"),
        &[Mdf4Group {
            name: "bench",
            comment: "written here",
            master: Mdf4Master {
                name: "time",
                unit: "s",
                abscissa: Mdf4Abscissa::Time,
                values: t,
            },
            columns: vec![
                Mdf4Column {
                    name: "acc_a",
                    unit: "m/s^2",
                    storage: Mdf4Storage::Float64,
                    values: a,
                },
                Mdf4Column {
                    name: "acc_b",
                    unit: "m/s^2",
                    storage: Mdf4Storage::Float32,
                    values: b,
                },
                Mdf4Column {
                    name: "mic_c",
                    unit: "Pa",
                    storage: Mdf4Storage::Int16 { factor: 0.001 },
                    values: c,
                },
            ],
        }],
        &Mdf4Header {
            start_unix_s: Some(1_714_552_200.25),
            comment: "round trip",
            history: "tests/mdf4.rs",
        },
    )?;
    Ok(out)
}

#[test]
fn mdf4_writer_round_trips_f64_exactly_f32_and_i16_to_their_resolution() -> Result<()> {
    let n = 500;
    let t: Vec<f64> = (0..n).map(|i| i as f64 / 500.0).collect();
    let a: Vec<f64> = t.iter().map(|t| (40.0 * t).sin() * 3.0).collect();
    let b: Vec<f64> = t.iter().map(|t| (7.0 * t).cos()).collect();
    let c: Vec<f64> = t.iter().map(|t| 20.0 * (3.0 * t).sin()).collect();
    let rec = read_bytes(written(&t, &a, &b, &c)?, "mem.mf4")?;
    assert_eq!((rec.sample_rate_hz, rec.frames()), (500.0, n));
    assert_eq!(rec.start_time.as_deref(), Some("2024-05-01T08:30:00.250Z"));
    assert_eq!(rec.channels[0].samples, a);
    for (got, want) in rec.channels[1].samples.iter().zip(&b) {
        assert_eq!(*got, f64::from(*want as f32));
    }
    for (got, want) in rec.channels[2].samples.iter().zip(&c) {
        assert!((got - want).abs() <= 0.0005 + 1e-12, "{got} vs {want}");
    }
    assert_eq!(rec.channels[2].spec.kind, ChannelKind::Sound);
    Ok(())
}

#[test]
fn mdf4_time_master_that_jumps_is_time_not_uniform_naming_the_sample() -> Result<()> {
    let mut t: Vec<f64> = (0..10).map(|i| i as f64 * 0.001).collect();
    t[3] = 0.0035;
    let z = vec![0.0; 10];
    let e = read_bytes(written(&t, &z, &z, &z)?, "jump.mf4").expect_err("not uniform");
    match e {
        Error::Ingest(IngestError::Mdf4TimeNotUniform {
            index,
            expected_dt_s,
            actual_dt_s,
            ref master,
            ..
        }) => {
            assert_eq!((index, master.as_str()), (3, "time"));
            assert!((expected_dt_s - 0.001).abs() < 1e-15);
            assert!((actual_dt_s - 0.0015).abs() < 1e-12);
        }
        other => panic!("{other:?}"),
    }
    Ok(())
}

#[test]
fn mdf4_writer_refuses_a_column_longer_than_its_master() {
    let t = [0.0, 0.1];
    let e = written(&t, &[1.0, 2.0, 3.0], &[0.0; 2], &[0.0; 2]).expect_err("lengths");
    assert!(matches!(e, Error::InvalidArgument { .. }), "{e:?}");
}

// ---------------------------------------------------------------- analyze --export mdf4

/// The groups of an MDF4 file as asammdf reads them, as JSON; `None` (and why) without asammdf.
fn asammdf_groups(file: &Path) -> std::result::Result<Value, String> {
    let script = r#"
import json, sys
from asammdf import MDF
m = MDF(sys.argv[1])
out = []
for gi, g in enumerate(m.groups):
    master = m.masters_db.get(gi)
    t = m.get_master(gi)
    chans = []
    for ci, c in enumerate(g.channels):
        if ci == master:
            continue
        s = m.get(group=gi, index=ci)
        chans.append({"name": c.name, "unit": s.unit, "values": [float(v) for v in s.samples]})
    out.append({"name": g.channel_group.acq_name, "master": g.channels[master].name,
                "master_unit": g.channels[master].unit, "abscissa": [float(v) for v in t],
                "channels": chans})
print(json.dumps({"version": m.version, "groups": out}))
"#;
    match std::process::Command::new("python3")
        .args(["-c", script, file.to_str().unwrap_or("")])
        .output()
    {
        Ok(o) if o.status.success() => {
            serde_json::from_slice(&o.stdout).map_err(|e| format!("asammdf printed no JSON: {e}"))
        }
        Ok(o) => Err(format!(
            "python3 with asammdf not usable ({})",
            String::from_utf8_lossy(&o.stderr)
                .lines()
                .last()
                .unwrap_or("")
        )),
        Err(e) => Err(format!("no python3 ({e})")),
    }
}

#[test]
fn analyze_export_mdf4_writes_spectra_order_spectra_and_order_cuts_that_read_back() -> Result<()> {
    let rec = crate::runup::runup_recording(&[(9.0, 1.0, 0.3), (18.0, 0.4, -1.1)], 0.05);
    let dir = tempfile::tempdir().map_err(|e| Error::io("tempdir", e))?;
    let wav = dir.path().join("runup.wav");
    write_wav(&wav, &rec, WavSampleFormat::Float32)?;
    rec.channel_map().write_sidecar(&wav)?;
    let o = crate::common::axlediag(
        &[
            "analyze",
            wav.to_str().expect("UTF-8 path"),
            "--no-plots",
            "--export",
            "mdf4",
            "--out",
            "out",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", crate::common::text(&o));
    let mf4 = dir.path().join("out/analysis.mf4");
    let csv = std::fs::read_to_string(dir.path().join("out/spectrum.csv")).expect("spectrum.csv");
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().expect("number")).collect())
        .collect();
    // Read back here: the spectrum group's channel, by its group-qualified name, at any rate
    // (the master is a frequency, not a time base).
    let map = dir.path().join("map.toml");
    std::fs::write(
        &map,
        "[[channel]]\nname = \"acc\"\nsource = \"spectrum acc_pinion/acc_pinion\"\nkind = \"acceleration\"\n",
    )
    .map_err(|e| Error::io(&map, e))?;
    let e = read_recording(
        &mf4,
        &ReadOptions {
            channel_map: Some(map.clone()),
            ..ReadOptions::default()
        },
    )
    .expect_err("no time base");
    assert!(
        matches!(&e, Error::Ingest(IngestError::ChannelRateMissing { property, .. }) if property.contains("`frequency`")),
        "{e:?}"
    );
    let back = read_recording(
        &mf4,
        &ReadOptions {
            channel_map: Some(map),
            // Any plausible rate: the samples are spectrum bins, read back one per frame.
            rate_hz: Some(1000.0),
        },
    )?;
    assert_eq!(back.frames(), rows.len());
    for (i, row) in rows.iter().enumerate() {
        // spectrum.csv prints 7 significant digits, the MDF4 file holds the f64.
        let (got, want) = (back.channels[0].samples[i], row[1]);
        assert!(
            (got - want).abs() <= 1e-6 * want.abs() + 1e-300,
            "bin {i}: {got} vs {want}"
        );
    }
    // asammdf, when installed, reads every group with its abscissa and units.
    match asammdf_groups(&mf4) {
        Ok(v) => {
            assert_eq!(v["version"], "4.10");
            let groups = v["groups"].as_array().expect("groups");
            let names: Vec<&str> = groups
                .iter()
                .map(|g| g["name"].as_str().unwrap_or(""))
                .collect();
            assert_eq!(
                names,
                [
                    "spectrum acc_pinion",
                    "order spectrum acc_pinion",
                    "order cuts acc_pinion",
                    // mesh 4× lies above 0.45 fs at the top speeds: fewer bins, a group of its own.
                    "order cuts acc_pinion, mesh_4x"
                ],
                "{v}"
            );
            let spectrum = &groups[0];
            assert_eq!(
                (&spectrum["master"], &spectrum["master_unit"]),
                (&"frequency".into(), &"Hz".into())
            );
            let f = spectrum["abscissa"].as_array().expect("frequencies");
            let amp = spectrum["channels"][0]["values"]
                .as_array()
                .expect("values");
            assert_eq!(spectrum["channels"][0]["unit"], "m/s^2");
            assert_eq!((f.len(), amp.len()), (rows.len(), rows.len()));
            for (i, row) in rows.iter().enumerate() {
                assert!((f[i].as_f64().unwrap_or(f64::NAN) - row[0]).abs() < 1e-6);
                assert_eq!(amp[i].as_f64(), Some(back.channels[0].samples[i]));
            }
            let cuts = &groups[2];
            assert_eq!(
                (&cuts["master"], &cuts["master_unit"]),
                (&"speed".into(), &"rpm".into())
            );
            let cut_names: Vec<&str> = cuts["channels"]
                .as_array()
                .expect("channels")
                .iter()
                .map(|c| c["name"].as_str().unwrap_or(""))
                .collect();
            assert!(cut_names.contains(&"acc_pinion mesh_1x"), "{cut_names:?}");
            assert!(
                cut_names.contains(&"acc_pinion mesh_1x phase"),
                "{cut_names:?}"
            );
            // The mesh order cut holds the tone of amplitude 1 (order 9) in every speed bin.
            let k = cut_names
                .iter()
                .position(|n| *n == "acc_pinion mesh_1x")
                .unwrap_or(0);
            for a in cuts["channels"][k]["values"].as_array().expect("values") {
                let a = a.as_f64().unwrap_or(f64::NAN);
                assert!((a - 1.0).abs() < 0.05, "mesh_1x cut amplitude {a}");
            }
        }
        Err(why) => println!("skipping the asammdf check: {why}"),
    }
    Ok(())
}
