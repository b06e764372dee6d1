//! End to end: a recording synthesized by `axlediag::bench::synth`, written as PCM16 WAV with its
//! sidecar, read back block by block and analysed by `axlediag::features::analyze_blocks`
//! (as `axlediag analyze` does) gives back the ground truth: the commanded speed, the cycle's
//! torque phases and their torques, mesh orders where the mesh harmonics are.

use axlediag::{
    Analysis, BlockOptions, ChannelKind, CycleKind, FeatureOptions, Housing, Kinematics,
    ReadOptions, RecordingReader, Regime, Result, SynthConfig, Synthesis, WearClass, WearModel,
    analyze_blocks, read_recording, synthesize,
};
use std::path::Path;

use axlediag::bench::{Sidecar, SynthFormat};
use axlediag::dsp::order::OrderValue;

use axlediag::model::schedule::PhaseKind;

use tempfile::TempDir;

use crate::common::{paper_model, root};

/// Drive torque of the run, N·m (coast −0.4×, float 0).
const DRIVE_NM: f64 = 153.0;
/// Speed mean within this fraction of the commanded speed.
const SPEED_TOL: f64 = 0.001;
/// Regime boundaries within this of the truth phase times, s.
const BOUNDARY_TOL_S: f64 = 0.3;
/// Segment mean torques within this fraction of the commanded (of the drive torque for float).
const TORQUE_TOL: f64 = 0.02;
/// Samples skipped at each end of a segment for its mean torque, s: the 0.1 s raised-cosine ramp
/// between phases is centred on the boundary, plus the torque sensor's low-pass settling.
const TORQUE_TRIM_S: f64 = 0.15;
/// Half-width of the band searched for each mesh harmonic's peak, in units of fm. It spans the
/// shaft sidebands (±38.4 Hz at 2304 rpm) but stops short of the half-mesh orders (h ± ½)·fm:
/// this recording carries half-mesh-order content, and the carrier-torsion mode at 1250 Hz lifts
/// 3.5·fm = 1209.6 Hz above 3·fm on `acc_diff`.
const PEAK_BAND_FM: f64 = 0.25;

/// A moderately worn paper pair synthesized at `speed_rpm` / 153 N·m, seed 7.
fn synth(speed_rpm: f64, cycle: CycleKind, duration_s: f64) -> Result<Synthesis> {
    let wear = WearModel::load(&root().join("models/wear.toml"))?;
    let level = wear.level(Some(WearClass::Moderate), None)?;
    let model = level.apply(&paper_model(), &wear.base_error_profile)?;
    let housing = Housing::load(&root().join("models/housing-9x43.toml"))?;
    let cfg = SynthConfig {
        speed_rpm,
        torque_nm: DRIVE_NM,
        cycle,
        duration_s,
        seed: 7,
        ..SynthConfig::default()
    };
    synthesize(&model, &housing, Some(&level), &cfg)
}

/// Writes `s` as PCM16 WAV + sidecar and analyses the file as `axlediag analyze` does
/// (paper kinematics from the model, tacho pulses from the sidecar, default 10 s blocks).
fn write_and_analyze(
    s: &mut Synthesis,
    dir: &TempDir,
    name: &str,
) -> Result<(Analysis, std::path::PathBuf)> {
    let path = dir.path().join(name);
    let files = s.write(&path, SynthFormat::Pcm16, Sidecar::Write)?;
    assert!(files.sidecar.as_deref().is_some_and(Path::is_file));
    let model = paper_model();
    let kin = Kinematics {
        z_pinion: model.z_pinion(),
        z_gear: Some(model.z_gear()),
        pulses_per_rev: None,
    };
    let mut reader = RecordingReader::open(&path, &ReadOptions::default())?;
    let analysis = analyze_blocks(
        &mut reader,
        &FeatureOptions::new(kin),
        &BlockOptions::default(),
    )?;
    Ok((analysis, path))
}

fn regime_of(k: PhaseKind) -> Regime {
    match k {
        PhaseKind::Drive => Regime::Drive,
        PhaseKind::Coast => Regime::Coast,
        PhaseKind::Float => Regime::Float,
    }
}

#[test]
fn synthesized_drive_coast_float_run_analyzes_back_to_its_ground_truth() -> Result<()> {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut s = synth(2304.0, CycleKind::DriveCoastFloat, 6.0)?;
    let (an, path) = write_and_analyze(&mut s, &dir, "dcf.wav")?;
    let truth = &s.truth;
    let f = &an.features;
    let op = &f.operating_point;

    // Speed: from the tacho, the commanded 2304 rpm within 0.1 %.
    assert!(!op.speed_estimated);
    let rpm = truth.config.speed_rpm;
    assert!(
        (op.speed_rpm_mean - rpm).abs() <= SPEED_TOL * rpm,
        "speed mean {} vs {rpm} rpm",
        op.speed_rpm_mean
    );

    // Torque: drive → coast → float, boundaries at the truth phase times.
    let kinds: Vec<PhaseKind> = truth.phases.iter().map(|p| p.kind).collect();
    assert_eq!(
        kinds,
        [PhaseKind::Drive, PhaseKind::Coast, PhaseKind::Float]
    );
    let tq = op.torque.as_ref().expect("torque features");
    let regimes: Vec<Regime> = tq.segments.iter().map(|g| g.regime).collect();
    assert_eq!(
        regimes,
        [Regime::Drive, Regime::Coast, Regime::Float],
        "{:?}",
        tq.segments
    );
    let back = read_recording(&path, &ReadOptions::default())?;
    let torque_in = back
        .first_of_kind(ChannelKind::Torque)
        .expect("torque channel");
    assert_eq!(torque_in.spec.name, tq.channel);
    let fs = back.sample_rate_hz;
    for (seg, ph) in tq.segments.iter().zip(&truth.phases) {
        assert_eq!(seg.regime, regime_of(ph.kind));
        for (found, want) in [(seg.t_start_s, ph.start_s), (seg.t_end_s, ph.end_s)] {
            assert!(
                (found - want).abs() <= BOUNDARY_TOL_S,
                "{:?}: boundary {found} s vs truth {want} s",
                seg.regime
            );
        }
        let commanded = match ph.kind {
            PhaseKind::Drive => DRIVE_NM,
            PhaseKind::Coast => -0.4 * DRIVE_NM,
            PhaseKind::Float => 0.0,
        };
        assert!((ph.torque_in_nm - commanded).abs() < 1e-9, "{ph:?}");
        let i0 = ((seg.t_start_s + TORQUE_TRIM_S) * fs).ceil() as usize;
        let i1 = (((seg.t_end_s - TORQUE_TRIM_S) * fs).floor() as usize).min(back.frames());
        let x = &torque_in.samples[i0..i1];
        let mean = x.iter().sum::<f64>() / x.len() as f64;
        let tol = TORQUE_TOL
            * if commanded == 0.0 {
                DRIVE_NM
            } else {
                commanded.abs()
            };
        assert!(
            (mean - commanded).abs() <= tol,
            "{:?}: mean torque {mean} N·m vs commanded {commanded} N·m (± {tol})",
            seg.regime
        );
    }

    // Mesh orders 1×–3× are numbers on every accelerometer, and the accelerometer spectra peak at
    // h·Z1·n/60 (within one bin) in the band ±fm/4 around each harmonic.
    let mesh_hz = f64::from(truth.model.z_pinion()) * rpm / 60.0;
    assert!((truth.mesh_hz - mesh_hz).abs() < 1e-9);
    let df = an.spectrum_freq_hz[1] - an.spectrum_freq_hz[0];
    let accs: Vec<_> = f
        .channels
        .iter()
        .filter(|c| c.kind == ChannelKind::Acceleration)
        .collect();
    assert_eq!(accs.len(), 3);
    for c in accs {
        for name in ["mesh_1x", "mesh_2x", "mesh_3x"] {
            let o = c
                .order(name)
                .unwrap_or_else(|| panic!("{}: no {name}", c.channel));
            match o.value {
                OrderValue::Amplitude(a) => {
                    assert!(a.is_finite() && a > 0.0, "{}: {name} = {a}", c.channel)
                }
                OrderValue::AboveNyquist { .. } => panic!("{}: {name} above Nyquist", c.channel),
            }
        }
        let sp = an
            .spectra
            .iter()
            .find(|s| s.channel == c.channel)
            .expect("spectrum of the accelerometer");
        for h in 1..=3 {
            let centre = f64::from(h) * mesh_hz;
            let (f_peak, _) = an
                .spectrum_freq_hz
                .iter()
                .zip(&sp.amplitude)
                .filter(|(fr, _)| (**fr - centre).abs() <= PEAK_BAND_FM * mesh_hz)
                .max_by(|a, b| a.1.total_cmp(b.1))
                .expect("bins near the harmonic");
            assert!(
                (f_peak - centre).abs() <= df,
                "{}: largest peak near {h}·fm at {f_peak} Hz, expected {centre} Hz (bin {df} Hz)",
                c.channel
            );
        }
    }
    Ok(())
}

#[test]
fn mesh_4x_at_3686_rpm_is_above_nyquist() -> Result<()> {
    // 4 × 9 × 3686 / 60 = 2211.6 Hz > 0.45 × 4000 Hz = 1800 Hz; 3× = 1658.7 Hz is still measurable.
    let dir = tempfile::tempdir().expect("tempdir");
    let mut s = synth(3686.0, CycleKind::Constant, 1.0)?;
    let (an, _) = write_and_analyze(&mut s, &dir, "fast.wav")?;
    let mut accs = 0;
    for c in an
        .features
        .channels
        .iter()
        .filter(|c| c.kind == ChannelKind::Acceleration)
    {
        accs += 1;
        let v = |name: &str| {
            c.order(name)
                .unwrap_or_else(|| panic!("{}: no {name}", c.channel))
                .value
        };
        assert!(
            matches!(v("mesh_4x"), OrderValue::AboveNyquist { freq_hz, limit_hz } if freq_hz > limit_hz),
            "{}: mesh_4x = {:?}",
            c.channel,
            v("mesh_4x")
        );
        assert!(
            matches!(v("mesh_3x"), OrderValue::Amplitude(_)),
            "{}: mesh_3x = {:?}",
            c.channel,
            v("mesh_3x")
        );
    }
    assert_eq!(accs, 3);
    Ok(())
}
