//! Features and the `analyze` command on synthetic recordings with known content, and on the
//! SpectraQuest real-rig data when it is present.

use axlediag::error::FeatureError;
use axlediag::{
    BlockOptions, Channel, ChannelKind, ChannelMap, FeatureOptions, Kinematics, ReadOptions,
    Recording, Regime, analyze_recording, features_of, read_recording,
};
use std::f64::consts::PI;
use std::path::PathBuf;
use std::process::Command;

use axlediag::dsp::order::OrderValue;
use axlediag::features::SpeedSource;
use axlediag::ingest::{ChannelSpec, LayoutSource, WavSampleFormat, write_wav};
use axlediag::{Error, Result};
use proptest::prelude::*;

/// Small deterministic generator (xorshift64*), uniform and Box–Muller normal.
struct Rng(u64);

impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let u = self.uniform().max(1e-300);
        (-2.0 * u.ln()).sqrt() * (2.0 * PI * self.uniform()).cos()
    }
}

/// A TTL tacho, 1 pulse per revolution at constant `rpm`, 5 V high for a quarter revolution; the
/// rising edge passes 2.5 V exactly at each whole revolution (linear over one sample).
fn ttl(rpm: f64, fs: f64, n: usize) -> Vec<f64> {
    let f = rpm / 60.0;
    (0..n)
        .map(|i| {
            let revs = i as f64 / fs * f;
            let p = revs - revs.floor();
            let since = p / f * fs; // samples since the last edge
            let until = (1.0 - p) / f * fs; // samples to the next edge
            if p < 0.25 {
                5.0 * (since + 0.5).clamp(0.0, 1.0)
            } else {
                5.0 * (0.5 - until).clamp(0.0, 1.0)
            }
        })
        .collect()
}

/// Sum of order components (order, amplitude, phase) at constant `rpm` plus Gaussian noise.
fn orders_signal(
    rpm: f64,
    fs: f64,
    n: usize,
    comps: &[(f64, f64, f64)],
    noise: f64,
    seed: u64,
) -> Vec<f64> {
    let f = rpm / 60.0;
    let mut rng = Rng(seed);
    (0..n)
        .map(|i| {
            let t = i as f64 / fs;
            comps
                .iter()
                .map(|&(o, a, ph)| a * (2.0 * PI * o * f * t + ph).sin())
                .sum::<f64>()
                + noise * rng.normal()
        })
        .collect()
}

const FS: f64 = 4000.0;
const A_MESH: f64 = 1.0;
const A_MESH2: f64 = 0.4;
const A_PINION: f64 = 0.2;

/// The paper's 11-channel bench layout, with known orders on the accelerometers, a torque
/// schedule (drive / coast / float thirds) on `torque_in`, and a TTL tacho.
fn bench_recording(rpm: f64, dur_s: f64) -> Recording {
    let n = (dur_s * FS).round() as usize;
    let map = ChannelMap::paper_bench();
    let mut rng = Rng(7);
    let channels = map
        .channels
        .iter()
        .enumerate()
        .map(|(k, spec)| {
            let samples = match spec.kind {
                ChannelKind::Acceleration => orders_signal(
                    rpm,
                    FS,
                    n,
                    &[
                        (9.0, A_MESH, 0.3),
                        (18.0, A_MESH2, 1.1),
                        (1.0, A_PINION, 2.0),
                    ],
                    0.01,
                    100 + k as u64,
                ),
                ChannelKind::Torque => (0..n)
                    .map(|i| {
                        let t = i as f64 / FS;
                        let base = if t < dur_s / 3.0 {
                            200.0
                        } else if t < 2.0 * dur_s / 3.0 {
                            -80.0
                        } else {
                            0.0
                        };
                        base + 0.5 * rng.normal()
                    })
                    .collect(),
                ChannelKind::Sound => {
                    orders_signal(rpm, FS, n, &[(9.0, 0.05, 0.0)], 0.002, 200 + k as u64)
                }
                ChannelKind::Tacho => ttl(rpm, FS, n),
            };
            Channel {
                spec: spec.clone(),
                samples,
            }
        })
        .collect();
    Recording {
        source: PathBuf::from("<synthetic bench>"),
        sample_rate_hz: FS,
        start_time: None,
        axle_serial: None,
        layout: LayoutSource::AssumedPaperBench,
        channels,
    }
}

fn amp(v: &OrderValue) -> Option<f64> {
    match v {
        OrderValue::Amplitude(a) => Some(*a),
        OrderValue::AboveNyquist { .. } => None,
    }
}

#[test]
fn mesh_order_amplitudes_come_back_within_1_percent_and_speed_within_0p1_percent() -> Result<()> {
    let rpm = 2000.0;
    let rec = bench_recording(rpm, 12.0);
    let f = features_of(&rec, &FeatureOptions::new(Kinematics::paper()))?;
    let op = &f.operating_point;
    assert!(!op.speed_estimated);
    assert!(matches!(op.speed_source, SpeedSource::Tacho { .. }));
    for s in [op.speed_rpm_mean, op.speed_rpm_min, op.speed_rpm_max] {
        assert!((s - rpm).abs() / rpm < 1e-3, "speed {s} rpm vs {rpm}");
    }
    let acc = f.channel("acc_pinion").expect("acc_pinion analysed");
    for (name, want) in [
        ("mesh_1x", A_MESH),
        ("mesh_2x", A_MESH2),
        ("pinion_1x", A_PINION),
    ] {
        let got = acc
            .order(name)
            .and_then(|o| amp(&o.value))
            .expect("a number");
        assert!((got - want).abs() / want < 0.01, "{name}: {got} vs {want}");
    }
    // The RMS-normalized amplitude is the amplitude over the AC RMS.
    let o = acc.order("mesh_1x").expect("mesh_1x");
    let ratio = o.amplitude_over_rms.expect("finite ratio");
    let a = amp(&o.value).expect("a number");
    assert!((ratio - a / acc.rms_ac).abs() < 1e-12 * ratio);
    // Features of the tacho channel are not computed.
    assert!(f.channel("tacho").is_none());
    assert_eq!(f.channels.len(), 10);
    Ok(())
}

#[test]
fn regime_reads_drive_coast_float_thirds_from_the_torque_channel() -> Result<()> {
    let rec = bench_recording(1500.0, 30.0);
    let an = analyze_recording(
        &rec,
        &FeatureOptions::new(Kinematics::paper()),
        &BlockOptions::default(),
    )?;
    let regimes: Vec<Regime> = an
        .blocks
        .iter()
        .map(|b| {
            b.features
                .operating_point
                .torque
                .as_ref()
                .expect("torque")
                .regime
        })
        .collect();
    assert_eq!(regimes, vec![Regime::Drive, Regime::Coast, Regime::Float]);
    let t = an.features.operating_point.torque.as_ref().expect("torque");
    let segs: Vec<(Regime, f64, f64)> = t
        .segments
        .iter()
        .map(|s| (s.regime, s.t_start_s, s.t_end_s))
        .collect();
    assert_eq!(segs.len(), 3, "{segs:?}");
    assert_eq!(segs[0].0, Regime::Drive);
    assert_eq!(segs[1].0, Regime::Coast);
    assert_eq!(segs[2].0, Regime::Float);
    assert!(
        (segs[1].1 - 10.0).abs() < 0.1 && (segs[2].1 - 20.0).abs() < 0.1,
        "{segs:?}"
    );
    assert!((t.regime_fractions.drive - 1.0 / 3.0).abs() < 0.01);
    // Deadband: 5 % of 200 N·m.
    assert!((t.deadband_nm - 10.0).abs() < 0.2, "{}", t.deadband_nm);
    Ok(())
}

#[test]
fn mesh_4x_at_3686_rpm_and_4_khz_is_above_nyquist() -> Result<()> {
    let rec = bench_recording(3686.0, 4.0);
    let f = features_of(&rec, &FeatureOptions::new(Kinematics::paper()))?;
    let acc = f.channel("acc_ring").expect("acc_ring");
    match acc.order("mesh_4x").expect("mesh_4x").value {
        OrderValue::AboveNyquist { freq_hz, limit_hz } => {
            assert!((freq_hz - 2211.6).abs() < 2.0, "{freq_hz}");
            assert!((limit_hz - 1800.0).abs() < 1e-9);
        }
        OrderValue::Amplitude(a) => panic!("mesh_4x must not be a number, got {a}"),
    }
    assert!(
        acc.order("mesh_4x")
            .expect("mesh_4x")
            .amplitude_over_rms
            .is_none()
    );
    assert!(amp(&acc.order("mesh_3x").expect("mesh_3x").value).is_some());
    // And in JSON it is a tagged value, never a bare number.
    let json = serde_json::to_value(acc.order("mesh_4x")).map_err(|e| Error::InvalidArgument {
        name: "json".into(),
        value: e.to_string(),
        allowed: String::new(),
    })?;
    assert_eq!(json["value"]["kind"], "above_nyquist");
    Ok(())
}

#[test]
fn n_block_recording_gives_n_rows_and_meshing_cycles_accumulate() -> Result<()> {
    let rpm = 1500.0;
    let rec = bench_recording(rpm, 40.0);
    let opts = FeatureOptions::new(Kinematics::paper());
    let per_s = 9.0 * rpm / 60.0;
    let an = analyze_recording(&rec, &opts, &BlockOptions::default())?;
    assert_eq!(an.blocks.len(), 4);
    for (k, b) in an.blocks.iter().enumerate() {
        let want = per_s * 10.0 * (k + 1) as f64;
        assert!(
            (b.meshing_cycles - want).abs() / want < 1e-3,
            "block {k}: {} vs {want}",
            b.meshing_cycles
        );
        assert!((b.t_start_s - 10.0 * k as f64).abs() < 1e-9);
    }
    let total = an.features.operating_point.meshing_cycles;
    assert!((total - per_s * 40.0).abs() / (per_s * 40.0) < 1e-3);
    // Overlapping blocks: 10 s every 5 s over 40 s gives 7 blocks; cycles counted once.
    let an = analyze_recording(
        &rec,
        &opts,
        &BlockOptions {
            block_s: 10.0,
            hop_s: 5.0,
        },
    )?;
    assert_eq!(an.blocks.len(), 7);
    for (k, b) in an.blocks.iter().enumerate() {
        let want = per_s * (5.0 * k as f64 + 10.0);
        assert!(
            (b.meshing_cycles - want).abs() / want < 1e-3,
            "hop block {k}: {} vs {want}",
            b.meshing_cycles
        );
    }
    // Aggregate statistics are exact over all samples, whatever the blocks.
    let acc = rec.channel("acc_pinion").expect("acc_pinion");
    let st = axlediag::dsp::Stats::of(&acc.samples)?;
    let agg = an.features.channel("acc_pinion").expect("acc_pinion");
    assert!((agg.stats.rms - st.rms).abs() < 1e-9 * st.rms);
    let (ka, kb) = (agg.stats.kurtosis.expect("k"), st.kurtosis.expect("k"));
    assert!((ka - kb).abs() < 1e-9 * kb, "{ka} vs {kb}");
    // NA4 trend exists on every block.
    assert!(
        an.blocks
            .iter()
            .all(|b| b.features.channels[0].gear.na4.is_some())
    );
    Ok(())
}

/// `bench_recording` with `acc_pinion` replaced by `f(t)`.
fn with_acc_pinion(mut rec: Recording, f: impl Fn(f64, &mut Rng) -> f64) -> Recording {
    let mut rng = Rng(99);
    let fs = rec.sample_rate_hz;
    let c = rec
        .channels
        .iter_mut()
        .find(|c| c.spec.name == "acc_pinion")
        .expect("acc_pinion");
    for (i, x) in c.samples.iter_mut().enumerate() {
        *x = f(i as f64 / fs, &mut rng);
    }
    rec
}

#[test]
fn na4_does_not_depend_on_a_short_tail_block() -> Result<()> {
    // Gaussian noise: 20 s in two 10 s blocks, and the same 20 s followed by a 5 s tail.
    let opts = FeatureOptions::new(Kinematics::paper());
    let noise = |_: f64, r: &mut Rng| r.normal();
    let whole = analyze_recording(
        &with_acc_pinion(bench_recording(1500.0, 20.0), noise),
        &opts,
        &BlockOptions::default(),
    )?;
    let tailed = analyze_recording(
        &with_acc_pinion(bench_recording(1500.0, 25.0), noise),
        &opts,
        &BlockOptions::default(),
    )?;
    assert_eq!(tailed.blocks.len(), 3);
    // The tail's time-synchronous average is over half the revolutions: its residual variance is
    // twice the others' from noise alone, so it gets no NA4 ...
    assert_eq!(tailed.blocks[2].features.channels[0].gear.na4, None);
    // ... and the recording's NA4 is the trend's value at the last full block.
    let na4 = |a: &axlediag::Analysis| {
        a.features
            .channel("acc_pinion")
            .and_then(|c| c.gear.na4)
            .expect("NA4")
    };
    assert!(
        (na4(&whole) - na4(&tailed)).abs() < 1e-12,
        "{} vs {}",
        na4(&whole),
        na4(&tailed)
    );
    // Gaussian residuals: NA4 near the normal kurtosis 3 (a half-length tail gave 5.6).
    assert!((2.0..4.5).contains(&na4(&tailed)), "{}", na4(&tailed));
    Ok(())
}

#[test]
fn means_over_blocks_weight_a_short_tail_by_its_duration() -> Result<()> {
    // The mesh line at amplitude 1 for 20 s, then 3 for a 5 s tail: the recording's mesh_1x is the
    // time-weighted mean 1.4 (an equal weight per block would give 1.67).
    let rpm = 1500.0;
    let f_mesh = 9.0 * rpm / 60.0;
    let rec = with_acc_pinion(bench_recording(rpm, 25.0), |t, r| {
        let a = if t < 20.0 { 1.0 } else { 3.0 };
        a * (2.0 * PI * f_mesh * t).sin() + 0.01 * r.normal()
    });
    let an = analyze_recording(
        &rec,
        &FeatureOptions::new(Kinematics::paper()),
        &BlockOptions::default(),
    )?;
    let acc = an.features.channel("acc_pinion").expect("acc_pinion");
    let got = acc
        .order("mesh_1x")
        .and_then(|o| amp(&o.value))
        .expect("mesh_1x");
    assert!((got - 1.4).abs() < 0.02, "mesh_1x {got}");
    // The mean spectrum weights the blocks the same way: its peak near the mesh frequency.
    let sp = &an
        .spectra
        .iter()
        .find(|s| s.channel == "acc_pinion")
        .expect("spectrum");
    let k = an
        .spectrum_freq_hz
        .iter()
        .position(|&f| f >= f_mesh)
        .expect("mesh bin");
    let peak = sp.amplitude[k.saturating_sub(2)..k + 3]
        .iter()
        .fold(0.0f64, |m, &v| m.max(v));
    let ratio = peak / sp.amplitude[..].iter().fold(0.0f64, |m, &v| m.max(v));
    assert!(
        (ratio - 1.0).abs() < 1e-12,
        "the mesh line is the spectrum's peak"
    );
    // Equal weights would put the peak at (1 + 1 + 3)/3 of the 20 s level; time weights at 1.4.
    let head = analyze_recording(
        &with_acc_pinion(bench_recording(rpm, 20.0), |t, r| {
            (2.0 * PI * f_mesh * t).sin() + 0.01 * r.normal()
        }),
        &FeatureOptions::new(Kinematics::paper()),
        &BlockOptions::default(),
    )?;
    let sp0 = head
        .spectra
        .iter()
        .find(|s| s.channel == "acc_pinion")
        .expect("spectrum");
    let peak0 = sp0.amplitude[k.saturating_sub(2)..k + 3]
        .iter()
        .fold(0.0f64, |m, &v| m.max(v));
    assert!(
        (peak / peak0 - 1.4).abs() < 0.03,
        "spectrum peak {peak} vs {peak0} at 20 s"
    );
    Ok(())
}

#[test]
fn short_recording_is_one_block() -> Result<()> {
    let rec = bench_recording(2000.0, 3.0);
    let an = analyze_recording(
        &rec,
        &FeatureOptions::new(Kinematics::paper()),
        &BlockOptions::default(),
    )?;
    assert_eq!(an.blocks.len(), 1);
    assert!((an.blocks[0].features.duration_s - 3.0).abs() < 1e-9);
    Ok(())
}

#[test]
fn speed_is_estimated_from_vibration_without_a_tacho() -> Result<()> {
    let rpm = 2000.0;
    let mut rec = bench_recording(rpm, 6.0);
    rec.channels.retain(|c| c.spec.kind != ChannelKind::Tacho);
    let mut opts = FeatureOptions::new(Kinematics::paper());
    assert!(matches!(
        features_of(&rec, &opts),
        Err(Error::Features(FeatureError::NoSpeedSource { .. }))
    ));
    opts.speed_rpm_hint = Some(1900.0);
    let f = features_of(&rec, &opts)?;
    assert!(f.operating_point.speed_estimated);
    assert!((f.operating_point.speed_rpm_mean - rpm).abs() / rpm < 1e-3);
    let mesh = f
        .channel("acc_pinion")
        .and_then(|c| c.order("mesh_1x"))
        .and_then(|o| amp(&o.value));
    assert!(mesh.is_some_and(|a| (a - A_MESH).abs() < 0.02), "{mesh:?}");
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, .. ProptestConfig::default() })]
    #[test]
    fn features_of_any_finite_input_are_finite(
        acc in proptest::collection::vec(-1e3f64..1e3, 2000),
        zero in any::<bool>(),
        offset in -1e4f64..1e4,
        rpm in 600.0f64..1200.0,
    ) {
        let fs = 1000.0;
        let samples: Vec<f64> = if zero { vec![offset; 2000] } else { acc };
        let mut a = ChannelSpec::new("acc", ChannelKind::Acceleration, "m/s^2");
        a.position = None;
        let mut t = ChannelSpec::new("tacho", ChannelKind::Tacho, "V");
        t.pulses_per_rev = Some(1);
        let rec = Recording {
            source: PathBuf::new(),
            sample_rate_hz: fs,
            start_time: None,
            axle_serial: None,
            layout: LayoutSource::HeaderNames,
            channels: vec![
                Channel { spec: a, samples },
                Channel { spec: ChannelSpec::new("torque", ChannelKind::Torque, "N*m"), samples: vec![offset; 2000] },
                Channel { spec: t, samples: ttl(rpm, fs, 2000) },
            ],
        };
        let f = features_of(&rec, &FeatureOptions::new(Kinematics::paper()))
            .map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert!(f.numbers().iter().all(|v| v.is_finite()));
    }
}

// ------------------------------------------------------------------ CLI

fn axlediag(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_axlediag"))
        .args(args)
        .output()
        .expect("the built binary runs")
}

#[test]
fn analyze_cli_writes_every_output_and_features_json_parses() -> Result<()> {
    let dir = tempfile::tempdir().map_err(|e| Error::io("tempdir", e))?;
    let wav = dir.path().join("run.wav");
    write_wav(
        &wav,
        &bench_recording(2000.0, 5.0),
        WavSampleFormat::Float32,
    )?;
    let out = dir.path().join("out");
    let o = axlediag(&[
        "analyze",
        wav.to_str().expect("utf-8 path"),
        "--block-s",
        "10",
        "--out",
        out.to_str().expect("utf-8 path"),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(stdout.contains("assumed"), "{stdout}");
    assert!(stdout.contains("acc_pinion"), "{stdout}");
    for f in [
        "features.json",
        "orders.csv",
        "spectrum.csv",
        "blocks.csv",
        "spectrum_acc_pinion.svg",
        "spectrum_acc_pinion.png",
        "order_spectrum_acc_ring.svg",
        "speed_profile.svg",
        "wavelet_energy.svg",
        "trend_rms.svg",
        "trend_kurtosis.png",
        "trend_fm4.svg",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let text = std::fs::read_to_string(out.join("features.json"))
        .map_err(|e| Error::io("features.json", e))?;
    let v: serde_json::Value = serde_json::from_str(&text).expect("features.json is JSON");
    let speed = v["features"]["operating_point"]["speed_rpm_mean"]
        .as_f64()
        .expect("a number");
    assert!((speed - 2000.0).abs() < 2.0);
    assert_eq!(v["layout_assumed"], true);
    let orders =
        std::fs::read_to_string(out.join("orders.csv")).map_err(|e| Error::io("orders.csv", e))?;
    assert!(orders.starts_with("channel,unit,order_name,order,amplitude,amplitude_over_rms"));
    let spectrum = std::fs::read_to_string(out.join("spectrum.csv"))
        .map_err(|e| Error::io("spectrum.csv", e))?;
    assert!(
        spectrum
            .lines()
            .next()
            .is_some_and(|h| h.contains("one-sided amplitude Hann"))
    );
    Ok(())
}

#[test]
fn analyze_cli_rejects_zero_pinion_teeth_and_missing_files_by_name() {
    let o = axlediag(&["analyze", "nowhere/run.wav", "--pinion-teeth", "0"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--pinion-teeth") && err.contains('0'), "{err}");
    let o = axlediag(&["analyze", "nowhere/missing-run.wav"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("missing-run.wav"), "{err}");
}

// ------------------------------------------------------------------ real data

fn spectraquest() -> Option<PathBuf> {
    crate::common::realdata("spectraquest-gfd").filter(|p| p.join("h30hz0.csv.gz").is_file())
}

/// SpectraQuest README: mesh at 0.07440 cycles/sample = 32 × the input shaft; fs undocumented.
/// With an assumed fs of 12.8 kHz the shaft is 0.07440/32 × 12800 × 60 ≈ 1786 rpm.
#[test]
fn spectraquest_mesh_family_sits_at_order_32_of_the_input_shaft() -> Result<()> {
    let Some(dir) = spectraquest() else {
        println!("skipped: the spectraquest-gfd recordings were not found (set AXLEDIAG_REALDATA)");
        return Ok(());
    };
    let tmp = tempfile::tempdir().map_err(|e| Error::io("tempdir", e))?;
    let map_path = tmp.path().join("gfd.toml");
    let map: String = ["a1", "a2", "a3", "a4"]
        .iter()
        .map(|n| {
            format!("[[channel]]\nname = \"{n}\"\nkind = \"acceleration\"\nunit = \"arb\"\n\n")
        })
        .collect();
    std::fs::write(&map_path, map).map_err(|e| Error::io(&map_path, e))?;
    let fs = 12_800.0;
    let rec = read_recording(
        &dir.join("h30hz0.csv.gz"),
        &ReadOptions {
            channel_map: Some(map_path),
            rate_hz: Some(fs),
        },
    )?;
    let opts = FeatureOptions {
        speed_rpm_hint: Some(0.07440 / 32.0 * fs * 60.0),
        ..FeatureOptions::new(Kinematics {
            z_pinion: 32,
            z_gear: None,
            pulses_per_rev: None,
        })
    };
    let an = analyze_recording(
        &rec,
        &opts,
        &BlockOptions {
            block_s: 100.0,
            hop_s: 100.0,
        },
    )?;
    assert!(an.features.operating_point.speed_estimated);
    let os = &an.order_spectra[0];
    let at = |o: f64| {
        os.order
            .iter()
            .zip(&os.amplitude)
            .filter(|(x, _)| (**x - o).abs() <= 0.1)
            .map(|(_, a)| *a)
            .fold(0.0, f64::max)
    };
    // A clear peak over the neighbouring orders, for the mesh and its second harmonic.
    let peak_ratio = |centre: f64| {
        let mut nb: Vec<f64> = (-6..=6)
            .filter(|k: &i32| k.abs() >= 2)
            .map(|k| at(centre + f64::from(k) + 0.5))
            .collect();
        nb.sort_by(f64::total_cmp);
        (at(centre), nb[nb.len() / 2])
    };
    let (mesh, median) = peak_ratio(32.0);
    let (mesh2, median2) = peak_ratio(64.0);
    println!(
        "spectraquest h30hz0 a1: order 32 amplitude {mesh:.4} (neighbour median {median:.4}), \
         order 64 amplitude {mesh2:.4} (neighbour median {median2:.4})"
    );
    assert!(mesh > 5.0 * median, "mesh {mesh} vs neighbours {median}");
    assert!(
        mesh2 > 5.0 * median2,
        "mesh 2x {mesh2} vs neighbours {median2}"
    );
    let m1 = an.features.channels[0]
        .order("mesh_1x")
        .and_then(|o| amp(&o.value))
        .expect("mesh_1x");
    assert!(
        m1 > 0.5 * mesh,
        "mesh_1x feature {m1} vs spectrum peak {mesh}"
    );
    Ok(())
}

// ------------------------------------------------------------------ gear-shaft TSA metrics

/// One accelerometer and a 1/rev tacho at `rpm`: the mesh tone (order 9), Gaussian noise of
/// `noise`, and with `spot` a Gaussian bump (σ = 0.5 ms) once per gear revolution (Z2/Z1 = 43/9
/// pinion revs), half a gear revolution after the first tacho pulse.
fn gear_spot_recording(rpm: f64, dur_s: f64, spot: f64, noise: f64) -> Recording {
    let n = (dur_s * FS).round() as usize;
    let f = rpm / 60.0;
    let gear_period_s = 43.0 / 9.0 / f;
    let mut rng = Rng(31);
    let acc: Vec<f64> = (0..n)
        .map(|i| {
            let t = i as f64 / FS;
            let from_centre = t - ((t / gear_period_s).floor() + 0.5) * gear_period_s;
            (2.0 * PI * 9.0 * f * t).sin()
                + noise * rng.normal()
                + spot * (-0.5 * (from_centre / 0.5e-3).powi(2)).exp()
        })
        .collect();
    let mut tacho = ChannelSpec::new("tacho", ChannelKind::Tacho, "V");
    tacho.pulses_per_rev = Some(1);
    Recording {
        source: PathBuf::from("<gear spot>"),
        sample_rate_hz: FS,
        start_time: None,
        axle_serial: None,
        layout: LayoutSource::HeaderNames,
        channels: vec![
            Channel {
                spec: ChannelSpec::new("acc", ChannelKind::Acceleration, "m/s^2"),
                samples: acc,
            },
            Channel {
                spec: tacho,
                samples: ttl(rpm, FS, n),
            },
        ],
    }
}

#[test]
fn gear_tooth_spot_shows_in_gear_shaft_fm4_and_not_in_pinion_fm4() -> Result<()> {
    // 10 s at 2000 rpm: 333 pinion revs, 69 gear revs. The spot lands at 9 pinion positions one
    // tooth apart, 7 or 8 times each: in the pinion TSA nearly pure mesh harmonics (removed from
    // the difference signal); the uneven remainder is ~1/333 of the spot, below the TSA noise.
    let opts = FeatureOptions::new(Kinematics::paper());
    let clean = features_of(&gear_spot_recording(2000.0, 10.0, 0.0, 0.2), &opts)?;
    let spotted = features_of(&gear_spot_recording(2000.0, 10.0, 1.0, 0.2), &opts)?;
    let (c, s) = (&clean.channels[0], &spotted.channels[0]);
    let pin = |f: &axlediag::features::ChannelFeatures| f.gear.fm4.unwrap_or(f64::NAN);
    let gs = |f: &axlediag::features::ChannelFeatures| {
        f.gear_shaft.and_then(|g| g.fm4).unwrap_or(f64::NAN)
    };
    assert!(
        (pin(s) - pin(c)).abs() < 0.1,
        "pinion FM4 {} with spot, {} without",
        pin(s),
        pin(c)
    );
    // Gear-shaft FM4 of the noise alone is ≈ 3 (Gaussian; 640 samples per gear rev, spread
    // ≈ 0.22); with the spot the difference signal is dominated by one bump per gear revolution.
    assert!(
        (gs(c) - 3.0).abs() < 0.8,
        "gear-shaft FM4 without spot {}",
        gs(c)
    );
    assert!(gs(s) > 10.0, "gear-shaft FM4 with spot {}", gs(s));
    assert!(
        s.gear_shaft.and_then(|g| g.na4).is_some(),
        "gear-shaft NA4 over the run"
    );
    Ok(())
}

#[test]
fn gear_shaft_features_are_none_without_gear_teeth_or_under_2_gear_revs() -> Result<()> {
    let rec = gear_spot_recording(2000.0, 3.0, 0.0, 0.2);
    let paper = FeatureOptions::new(Kinematics::paper());
    let f = features_of(&rec, &paper)?;
    assert!(f.channels[0].gear_shaft.is_some_and(|g| g.fm4.is_some()));
    let no_z2 = FeatureOptions::new(Kinematics {
        z_gear: None,
        ..Kinematics::paper()
    });
    let f = features_of(&rec, &no_z2)?;
    assert!(f.channels[0].gear_shaft.is_none());
    assert!(f.channels[0].gear.fm4.is_some());
    // 0.25 s at 2000 rpm: 7 whole pinion revs = 1.5 gear revs. The pinion TSA still works.
    let short = gear_spot_recording(2000.0, 0.25, 0.0, 0.2);
    let an = analyze_recording(&short, &paper, &BlockOptions::default())?;
    assert!(an.features.channels[0].gear_shaft.is_none());
    assert!(an.blocks[0].features.channels[0].gear_shaft.is_none());
    assert!(an.features.channels[0].gear.fm4.is_some());
    Ok(())
}

#[test]
fn the_mesh_family_gives_the_speed_back_from_hints_off_by_5_10_and_15_percent() -> Result<()> {
    // Bundled bench recordings (Z1 = 9: the pinion-shaft sidebands sit ±11 % from the mesh, so
    // the nearest peak to a hint 10–15 % off is a sideband) with their tacho taken away.
    for (name, rpm) in [
        ("moderate_2304rpm_153nm_drive.wav", 2304.0),
        ("light_1311rpm_284nm_dcf.wav", 1311.0),
        ("severe_3686rpm_96nm_dcf.wav", 3686.0),
    ] {
        let mut rec = read_recording(
            &crate::common::root().join("data").join(name),
            &ReadOptions::default(),
        )?;
        rec.channels.retain(|c| c.spec.kind != ChannelKind::Tacho);
        for off in [-0.15, -0.10, -0.05, 0.05, 0.10, 0.15] {
            let opts = FeatureOptions {
                speed_rpm_hint: Some(rpm * (1.0 + off)),
                ..FeatureOptions::new(Kinematics::paper())
            };
            let an = analyze_recording(&rec, &opts, &BlockOptions::default())?;
            let op = &an.features.operating_point;
            assert!(op.speed_estimated);
            assert!(
                (op.speed_rpm_mean - rpm).abs() < 0.002 * rpm,
                "{name}, hint {:+.0} %: {} rpm",
                100.0 * off,
                op.speed_rpm_mean
            );
        }
    }
    Ok(())
}

#[test]
fn spectraquest_reads_without_a_map_and_any_hint_within_15_percent_finds_the_same_speed()
-> Result<()> {
    let Some(dir) = spectraquest() else {
        println!("skipped: the spectraquest-gfd recordings were not found (set AXLEDIAG_REALDATA)");
        return Ok(());
    };
    // Columns a1..a4 say no kind: four accelerometers, assumed; no tacho, no torque.
    let rec = read_recording(
        &dir.join("b30hz50.csv.gz"),
        &ReadOptions {
            channel_map: None,
            rate_hz: Some(12_800.0),
        },
    )?;
    assert_eq!(rec.layout, LayoutSource::AssumedAccelerometers);
    assert_eq!(rec.channels.len(), 4);
    let speed = |hint: f64| -> Result<f64> {
        let opts = FeatureOptions {
            speed_rpm_hint: Some(hint),
            ..FeatureOptions::new(Kinematics {
                z_pinion: 32,
                z_gear: None,
                pulses_per_rev: None,
            })
        };
        let an = analyze_recording(
            &rec,
            &opts,
            &BlockOptions {
                block_s: 100.0,
                hop_s: 100.0,
            },
        )?;
        Ok(an.features.operating_point.speed_rpm_mean)
    };
    // The mesh line (README of the set: 0.0740–0.0744 cycles/sample) at an assumed 12.8 kHz.
    let centre = 0.0742 / 32.0 * 12_800.0 * 60.0;
    let reference = speed(centre)?;
    assert!(
        (reference - centre).abs() < 0.01 * centre,
        "{reference} rpm"
    );
    for off in [-0.15, -0.10, -0.05, 0.05, 0.10, 0.15] {
        let s = speed(centre * (1.0 + off))?;
        assert!(
            (s - reference).abs() < 1e-3 * reference,
            "hint {:+.0} %: {s} rpm against {reference}",
            100.0 * off
        );
    }
    Ok(())
}
