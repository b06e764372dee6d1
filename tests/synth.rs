//! Integration tests of `axlediag::bench::synth`, `model::wear` and `bench::dataset`: the
//! synthesized bench recording carries the mesh tones, the commanded speed and torques, reproduces
//! from its seed, reads back through ingest; the bundled data set lists files that exist and read.

use axlediag::error::{BenchError, ModelError};
use axlediag::{
    ChannelKind, CycleKind, Error, Housing, ReadOptions, Recording, Result, SynthConfig, Synthesis,
    TorqueSchedule, WearClass, WearModel, read_recording, synthesize, synthesize_schedule,
};
use std::path::{Path, PathBuf};

use axlediag::bench::dataset::read_manifest;
use axlediag::bench::{Sidecar, SpeedDrift, SynthFormat};
use axlediag::dsp::spectrum::{SpectrumOptions, amplitude_spectrum, peak_near};
use axlediag::dsp::tacho::{TachoOptions, analyze_tacho, mean_speed_rpm};

use axlediag::ingest::LayoutSource;
use axlediag::model::schedule::PhaseKind;

use tempfile::TempDir;

use crate::common::{paper_model, root};

fn housing() -> Housing {
    Housing::load(&root().join("models/housing-9x43.toml")).expect("bundled housing loads")
}

fn wear_model() -> WearModel {
    WearModel::load(&root().join("models/wear.toml")).expect("bundled wear mapping loads")
}

/// A synthesized recording of the paper's pair at `class` wear.
fn synth(class: WearClass, cfg: &SynthConfig) -> Result<Synthesis> {
    let wear = wear_model();
    let level = wear.level(Some(class), None)?;
    let model = level.apply(&paper_model(), &wear.base_error_profile)?;
    synthesize(&model, &housing(), Some(&level), cfg)
}

fn cfg(cycle: CycleKind, duration_s: f64, seed: u64) -> SynthConfig {
    SynthConfig {
        speed_rpm: 2304.0,
        torque_nm: 153.0,
        cycle,
        duration_s,
        seed,
        ..SynthConfig::default()
    }
}

fn channel<'a>(rec: &'a Recording, name: &str) -> &'a [f64] {
    &rec.channel(name)
        .unwrap_or_else(|| panic!("channel {name}"))
        .samples
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

fn tmp() -> TempDir {
    tempfile::tempdir().expect("tempdir")
}

#[test]
fn recording_has_the_paper_bench_layout_at_4_khz() -> Result<()> {
    let s = synth(WearClass::Moderate, &cfg(CycleKind::Constant, 0.5, 1))?;
    let rec = &s.recording;
    assert_eq!(rec.sample_rate_hz, 4000.0);
    assert_eq!(rec.frames(), 2000);
    let kinds: Vec<ChannelKind> = rec.channels.iter().map(|c| c.spec.kind).collect();
    use ChannelKind::*;
    assert_eq!(
        kinds,
        [
            Acceleration,
            Acceleration,
            Acceleration,
            Torque,
            Torque,
            Torque,
            Sound,
            Sound,
            Sound,
            Sound,
            Tacho
        ]
    );
    for c in &rec.channels {
        assert!(c.samples.iter().all(|x| x.is_finite()), "{}", c.spec.name);
        // Full scale leaves headroom over the peak: PCM16 never clips.
        let peak = c.samples.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        assert!(
            peak * c.spec.sensitivity <= c.spec.full_scale / 1.2,
            "{}: peak {peak} × sensitivity {} vs full scale {}",
            c.spec.name,
            c.spec.sensitivity,
            c.spec.full_scale
        );
        // ...and keeps resolution: the peak uses at least a tenth of the range.
        assert!(peak * c.spec.sensitivity >= c.spec.full_scale / 10.0);
    }
    Ok(())
}

#[test]
fn accelerometer_spectrum_peaks_at_mesh_frequency_and_harmonics() -> Result<()> {
    let c = cfg(CycleKind::Constant, 1.0, 3);
    let s = synth(WearClass::Moderate, &c)?;
    let mesh_hz = 9.0 * c.speed_rpm / 60.0; // Z1·n/60 = 345.6 Hz
    assert!((s.truth.mesh_hz - mesh_hz).abs() < 1e-9);
    for name in ["acc_pinion", "acc_ring", "acc_diff"] {
        let x = channel(&s.recording, name);
        let sp = amplitude_spectrum(x, 4000.0, SpectrumOptions::default())?;
        let mut band: Vec<f64> = sp
            .freq_hz
            .iter()
            .zip(&sp.amplitude)
            .filter(|(f, _)| **f > 20.0 && **f < 1800.0)
            .map(|(_, a)| *a)
            .collect();
        band.sort_by(f64::total_cmp);
        let floor = band[band.len() / 2];
        // Every mesh harmonic below 0.45 fs (5 × 345.6 = 1728 Hz): a peak within one bin of k·f_mesh,
        // at least 10 times (20 dB over) the median spectral level.
        for k in 1..=5 {
            let f = k as f64 * mesh_hz;
            let (fp, a) = peak_near(&sp, f, 3.0)?;
            assert!(
                (fp - f).abs() <= sp.resolution_hz() * 1.01,
                "{name}: harmonic {k} at {fp} Hz, expected {f}"
            );
            assert!(
                a > 10.0 * floor,
                "{name}: harmonic {k} amplitude {a} vs floor {floor}"
            );
        }
        // The largest line of the band is a mesh harmonic.
        let (f_max, _) = sp
            .freq_hz
            .iter()
            .zip(&sp.amplitude)
            .filter(|(f, _)| **f > 20.0 && **f < 1800.0)
            .fold((0.0, 0.0), |b, (f, a)| if *a > b.1 { (*f, *a) } else { b });
        let k = (f_max / mesh_hz).round();
        assert!(
            k >= 1.0 && (f_max - k * mesh_hz).abs() <= 1.01,
            "{name}: largest line at {f_max} Hz"
        );
    }
    Ok(())
}

#[test]
fn tacho_gives_back_the_commanded_speed_within_0_1_percent() -> Result<()> {
    for (speed, torque) in [(1311.0, 284.0), (3686.0, 96.0)] {
        let c = SynthConfig {
            speed_rpm: speed,
            torque_nm: torque,
            ..cfg(CycleKind::DriveCoastFloat, 1.5, 5)
        };
        let s = synth(WearClass::Light, &c)?;
        let tacho = s
            .recording
            .first_of_kind(ChannelKind::Tacho)
            .expect("tacho");
        let opts = TachoOptions {
            pulses_per_rev: tacho.spec.pulses_per_rev.unwrap_or(1),
            ..TachoOptions::default()
        };
        let t = analyze_tacho(&tacho.samples, 4000.0, &opts)?;
        let n = mean_speed_rpm(&t)?;
        assert!(
            (n / speed - 1.0).abs() < 1e-3,
            "{speed} rpm commanded, tacho reads {n} rpm"
        );
        assert!(t.missing_pulses.is_empty() && t.glitches.is_empty());
    }
    Ok(())
}

#[test]
fn speed_drift_moves_the_tacho_speed_by_its_amplitude() -> Result<()> {
    let c = SynthConfig {
        drift: SpeedDrift {
            amplitude_percent: 1.0,
            period_s: 1.0,
        },
        ..cfg(CycleKind::Constant, 2.0, 9)
    };
    let s = synth(WearClass::Moderate, &c)?;
    let tacho = s
        .recording
        .first_of_kind(ChannelKind::Tacho)
        .expect("tacho");
    let t = analyze_tacho(&tacho.samples, 4000.0, &TachoOptions::default())?;
    let (lo, hi) = t
        .speed_rpm_per_rev
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &(_, n)| {
            (a.min(n), b.max(n))
        });
    // Per-revolution means of a ±1 % sine (26 ms revolutions, 1 s period) reach ±0.98 %.
    assert!(hi / 2304.0 > 1.008 && hi / 2304.0 < 1.011, "max {hi} rpm");
    assert!(lo / 2304.0 < 0.992 && lo / 2304.0 > 0.989, "min {lo} rpm");
    Ok(())
}

#[test]
fn torque_means_match_the_commanded_torque_per_cycle_phase() -> Result<()> {
    // Tolerance: 1 % of the drive torque on the input, 1 % of Tg/2 on each half-shaft.
    let c = cfg(CycleKind::DriveCoastFloat, 1.5, 11);
    let s = synth(WearClass::Severe, &c)?;
    let ratio = 43.0 / 9.0; // Tg/Tp = λg/λp = Z2/Z1 with the projected radii
    assert!((s.truth.load_ratio - ratio).abs() < 1e-3);
    let fs = 4000.0;
    let kinds: Vec<PhaseKind> = s.truth.phases.iter().map(|p| p.kind).collect();
    assert_eq!(
        kinds,
        [PhaseKind::Drive, PhaseKind::Coast, PhaseKind::Float]
    );
    for p in &s.truth.phases {
        let expected_in = match p.kind {
            PhaseKind::Drive => 153.0,
            PhaseKind::Coast => -0.4 * 153.0,
            PhaseKind::Float => 0.0,
        };
        assert!((p.torque_in_nm - expected_in).abs() < 1e-9);
        // Inside the phase, clear of the 0.1 s ramps.
        let (a, b) = (
            ((p.start_s + 0.1) * fs) as usize,
            ((p.end_s - 0.1) * fs) as usize,
        );
        let t_in = mean(&channel(&s.recording, "torque_in")[a..b]);
        assert!(
            (t_in - expected_in).abs() <= 0.01 * 153.0,
            "{:?}: torque_in mean {t_in}, expected {expected_in}",
            p.kind
        );
        for side in ["torque_out_left", "torque_out_right"] {
            let t = mean(&channel(&s.recording, side)[a..b]);
            let e = 0.5 * expected_in * ratio;
            assert!(
                (t - e).abs() <= 0.01 * 0.5 * 153.0 * ratio,
                "{:?}: {side} mean {t}, expected {e}",
                p.kind
            );
        }
    }
    // Backlash is visible where the mesh force reverses: the float phase separates most.
    assert!(s.truth.phases[2].separated_fraction > 0.5);
    assert!(s.truth.phases[2].separated_fraction > s.truth.phases[0].separated_fraction);
    Ok(())
}

fn write_once(dir: &Path, name: &str, seed: u64) -> Result<PathBuf> {
    let mut s = synth(
        WearClass::Moderate,
        &cfg(CycleKind::DriveCoastFloat, 0.6, seed),
    )?;
    let p = dir.join(name);
    s.write(&p, SynthFormat::Pcm16, Sidecar::Write)?;
    Ok(p)
}

fn bytes(p: &Path) -> Vec<u8> {
    std::fs::read(p).expect("read back")
}

#[test]
fn same_seed_reproduces_the_file_bit_for_bit_and_another_seed_does_not() -> Result<()> {
    let d = tmp();
    let a = write_once(d.path(), "a.wav", 7)?;
    let b = write_once(d.path(), "b.wav", 7)?;
    let c = write_once(d.path(), "c.wav", 8)?;
    assert_eq!(bytes(&a), bytes(&b));
    assert_ne!(bytes(&a), bytes(&c));
    assert_eq!(
        bytes(&d.path().join("a.truth.json")),
        bytes(&d.path().join("b.truth.json"))
    );
    Ok(())
}

#[test]
fn written_files_read_back_through_ingest() -> Result<()> {
    let d = tmp();
    let mut s = synth(WearClass::Light, &cfg(CycleKind::DriveCoast, 0.5, 21))?;
    // PCM16 with its sidecar: within half a code of full scale.
    let wav = d.path().join("run.wav");
    let files = s.write(&wav, SynthFormat::Pcm16, Sidecar::Write)?;
    assert_eq!(files.sidecar, Some(d.path().join("run.toml")));
    assert!(files.truth.ends_with("run.truth.json"));
    let back = read_recording(&wav, &ReadOptions::default())?;
    assert_eq!(
        back.layout,
        LayoutSource::Sidecar(d.path().join("run.toml"))
    );
    assert_eq!(back.channels.len(), 11);
    assert_eq!(back.frames(), s.recording.frames());
    for (c0, c1) in s.recording.channels.iter().zip(&back.channels) {
        assert_eq!(c0.spec, c1.spec);
        let q = c0.spec.full_scale / c0.spec.sensitivity / 32768.0;
        for (x, y) in c0.samples.iter().zip(&c1.samples) {
            assert!((x - y).abs() <= q, "{}: {x} vs {y}", c0.spec.name);
        }
    }
    // Float32 without a sidecar: the assumed paper layout, physical units to f32 precision.
    let f32p = d.path().join("bare.wav");
    let before = s.recording.clone();
    let files = s.write(&f32p, SynthFormat::Float32, Sidecar::Omit)?;
    assert_eq!(files.sidecar, None);
    // Written in place, never copied: the synthesis is as it was (scaling and source restored).
    assert_eq!(s.recording, before);
    let back = read_recording(&f32p, &ReadOptions::default())?;
    assert_eq!(back.layout, LayoutSource::AssumedPaperBench);
    for (c0, c1) in s.recording.channels.iter().zip(&back.channels) {
        assert_eq!(c0.spec.name, c1.spec.name);
        for (x, y) in c0.samples.iter().zip(&c1.samples) {
            assert!(
                (x - y).abs() <= 1e-6 * x.abs().max(1e-3),
                "{}",
                c0.spec.name
            );
        }
    }
    // CSV with its sidecar: exact.
    let csv = d.path().join("run2.csv");
    s.write(&csv, SynthFormat::Csv, Sidecar::Write)?;
    let back = read_recording(&csv, &ReadOptions::default())?;
    assert_eq!(back.sample_rate_hz, 4000.0);
    for (c0, c1) in s.recording.channels.iter().zip(&back.channels) {
        for (x, y) in c0.samples.iter().zip(&c1.samples) {
            assert!(
                (x - y).abs() <= 1e-12 * x.abs().max(1.0),
                "{}",
                c0.spec.name
            );
        }
    }
    // PCM16 without a sidecar would clip: refused.
    let err = s.write(&d.path().join("x.wav"), SynthFormat::Pcm16, Sidecar::Omit);
    assert!(matches!(err, Err(Error::InvalidArgument { .. })));
    Ok(())
}

#[test]
fn wear_classes_follow_the_backlash_thresholds() -> Result<()> {
    let w = wear_model();
    assert_eq!(w.classify(0.05), WearClass::Light);
    assert_eq!(w.classify(0.0501), WearClass::Moderate);
    assert_eq!(w.classify(0.3), WearClass::Moderate);
    assert_eq!(w.classify(0.31), WearClass::Severe);
    for c in WearClass::ALL {
        let l = w.level(Some(c), None)?;
        assert_eq!(l.class, c, "the representative level lies in its class");
    }
    // A backlash alone interpolates the other effects between the anchors.
    let m = w.effects(WearClass::Moderate);
    let s = w.effects(WearClass::Severe);
    let mid = w.effects_at_backlash_mm(0.5 * (m.backlash_mm + s.backlash_mm))?;
    assert!((mid.k0_factor - 0.5 * (m.k0_factor + s.k0_factor)).abs() < 1e-12);
    // --wear light --backlash-mm 0.6: class effects, that backlash, labelled by the thresholds.
    let l = w.level(Some(WearClass::Light), Some(0.6))?;
    assert_eq!(l.class, WearClass::Severe);
    assert_eq!(
        l.effects.error_scale,
        w.effects(WearClass::Light).error_scale
    );
    assert!(matches!(
        w.effects_at_backlash_mm(2.0),
        Err(Error::InvalidArgument { .. })
    ));
    // Applied to the model: backlash, e_n, k0, run-out, γ.
    let base = paper_model();
    let sev = w
        .level(Some(WearClass::Severe), None)?
        .apply(&base, "worn")?;
    assert!((sev.backlash_m() - 0.6e-3).abs() < 1e-15);
    assert!((sev.error().amplitudes_m[0] - 1.6 * 24e-6).abs() < 1e-15);
    assert!((sev.stiffness().k0_n_per_m - 0.85 * base.stiffness().k0_n_per_m).abs() < 1.0);
    assert!(sev.shaft_terms().stiffness_mod_gamma > 0.0);
    Ok(())
}

#[test]
fn housing_with_wrong_sensor_names_is_rejected_naming_them() {
    let text = std::fs::read_to_string(root().join("models/housing-9x43.toml"))
        .expect("read housing")
        .replace("\"acc_ring\"", "\"acc_gear\"");
    let err = Housing::from_toml_str(&text, Path::new("bad-housing.toml"))
        .expect_err("wrong names rejected");
    let msg = err.to_string();
    assert!(
        matches!(err, Error::Bench(BenchError::HousingLayout { .. })),
        "{msg}"
    );
    assert!(
        msg.contains("bad-housing.toml") && msg.contains("acc_gear"),
        "{msg}"
    );
    let text = std::fs::read_to_string(root().join("models/housing-9x43.toml"))
        .expect("read housing")
        .replace("damping_ratio = 0.035", "damping_ratio = -0.1");
    let err = Housing::from_toml_str(&text, Path::new("h.toml")).expect_err("negative damping");
    assert!(err.to_string().contains("mode[0].damping_ratio"), "{err}");
}

#[test]
fn bundled_manifest_lists_files_that_exist_and_read() -> Result<()> {
    let dir = root().join("data");
    let rows = read_manifest(&dir.join("manifest.csv"))?;
    assert!(rows.len() >= 8);
    let mut classes = std::collections::BTreeSet::new();
    let (mut csv, mut bare) = (0, 0);
    for r in &rows {
        let p = dir.join(&r.file);
        assert!(p.is_file(), "{} listed but missing", p.display());
        let rec = read_recording(&p, &ReadOptions::default())?;
        assert_eq!(rec.channels.len(), 11, "{}", r.file);
        assert_eq!(rec.sample_rate_hz, 4000.0);
        assert!((rec.duration_s() - r.duration_s).abs() < 1e-9, "{}", r.file);
        assert_eq!(r.wear_class, wear_model().classify(r.backlash_mm));
        classes.insert(r.wear_class);
        if r.file.ends_with(".csv") {
            csv += 1;
        }
        if rec.layout == LayoutSource::AssumedPaperBench {
            bare += 1;
            assert_eq!(r.sidecar, Sidecar::Omit);
        }
        assert!(
            dir.join(
                r.file
                    .replace(".wav", ".truth.json")
                    .replace(".csv", ".truth.json")
            )
            .is_file()
        );
    }
    assert_eq!(classes.len(), 3);
    assert!(csv >= 1 && bare >= 1);
    let total: u64 = std::fs::read_dir(&dir)
        .map_err(|e| Error::io(&dir, e))?
        .filter_map(|e| e.ok())
        .filter_map(|e| e.metadata().ok())
        .map(|m| m.len())
        .sum();
    assert!(total < 20_000_000, "data/ holds {total} bytes");
    Ok(())
}

#[test]
fn synth_command_writes_recording_sidecar_and_truth() {
    let d = tmp();
    let out = d.path().join("cli.wav");
    let model = root().join("models/hypoid-9x43.toml");
    let housing = root().join("models/housing-9x43.toml");
    let wear = root().join("models/wear.toml");
    let args = [
        "axlediag",
        "synth",
        "--model",
        model.to_str().expect("utf-8 path"),
        "--housing",
        housing.to_str().expect("utf-8 path"),
        "--wear-model",
        wear.to_str().expect("utf-8 path"),
        "--backlash-mm",
        "0.3",
        "--speed-rpm",
        "2304",
        "--torque-nm",
        "153",
        "--cycle",
        "drive-coast-float",
        "--duration-s",
        "0.3",
        "--seed",
        "7",
        "--out",
        out.to_str().expect("utf-8 path"),
    ];
    let run = crate::common::axlediag(&args[1..], d.path());
    assert!(run.status.success(), "{}", crate::common::text(&run));
    assert!(out.is_file() && d.path().join("cli.toml").is_file());
    let truth: serde_json::Value =
        serde_json::from_slice(&bytes(&d.path().join("cli.truth.json"))).expect("truth is JSON");
    assert_eq!(truth["config"]["seed"], 7);
    assert_eq!(truth["wear_class"], "moderate");
    assert!((truth["backlash_mm"].as_f64().expect("number") - 0.3).abs() < 1e-12);
}

#[test]
fn dataset_spec_rejects_files_whose_sidecars_would_collide() {
    use axlediag::bench::dataset::DatasetSpec;
    let d = tmp();
    let models = root().join("models");
    let spec = format!(
        r#"
model = "{m}/hypoid-9x43.toml"
housing = "{m}/housing-9x43.toml"
wear = "{m}/wear.toml"
duration_s = 0.2
[[recording]]
file = "a.wav"
wear = "light"
speed_rpm = 2304.0
torque_nm = 153.0
cycle = "constant"
seed = 1
[[recording]]
file = "a.csv"
wear = "light"
speed_rpm = 2304.0
torque_nm = 153.0
cycle = "constant"
seed = 2
"#,
        m = models.display()
    );
    let p = d.path().join("dataset.toml");
    std::fs::write(&p, spec).expect("write spec");
    let err = DatasetSpec::load(&p).expect_err("same stem rejected");
    let msg = err.to_string();
    assert!(
        matches!(err, Error::Bench(BenchError::DatasetSpec { .. })),
        "{msg}"
    );
    assert!(
        msg.contains("recording[1].file") && msg.contains("a.csv"),
        "{msg}"
    );
}

#[test]
fn dataset_spec_rejects_a_file_name_that_would_leave_the_output_folder() {
    use axlediag::bench::dataset::DatasetSpec;
    let d = tmp();
    let models = root().join("models");
    for bad in ["../../escaped.wav", "/abs.wav", "sub/a.wav", ".hidden.wav"] {
        let spec = format!(
            r#"
model = "{m}/hypoid-9x43.toml"
housing = "{m}/housing-9x43.toml"
wear = "{m}/wear.toml"
duration_s = 0.2
[[recording]]
file = "{bad}"
wear = "light"
speed_rpm = 2304.0
torque_nm = 153.0
cycle = "constant"
seed = 1
"#,
            m = models.display()
        );
        let p = d.path().join("dataset.toml");
        std::fs::write(&p, spec).expect("write spec");
        let err = DatasetSpec::load(&p).expect_err("a path, not a file name");
        let msg = err.to_string();
        assert!(
            matches!(err, Error::Bench(BenchError::DatasetSpec { .. })),
            "{msg}"
        );
        assert!(
            msg.contains("recording[0].file") && msg.contains("plain file name"),
            "{msg}"
        );
    }
}

#[test]
fn wear_file_with_a_class_anchor_outside_its_class_is_rejected_naming_the_key() {
    let text = std::fs::read_to_string(root().join("models/wear.toml"))
        .expect("read wear")
        .replace("backlash_mm = 0.15", "backlash_mm = 0.45");
    let err = WearModel::from_toml_str(&text, Path::new("bad-wear.toml"))
        .expect_err("moderate anchor at 0.45 mm rejected");
    let msg = err.to_string();
    assert!(
        matches!(err, Error::Model(ModelError::ModelParam { .. })),
        "{msg}"
    );
    assert!(
        msg.contains("bad-wear.toml")
            && msg.contains("class.moderate.backlash_mm")
            && msg.contains("0.45"),
        "{msg}"
    );
}

/// Largest |lean − all| over the RMS of `all` about its mean, for one channel.
fn lean_error_over_rms(lean: &[f64], all: &[f64]) -> f64 {
    let m = mean(all);
    let rms = (all.iter().map(|x| (x - m).powi(2)).sum::<f64>() / all.len() as f64).sqrt();
    let err = lean
        .iter()
        .zip(all)
        .fold(0.0f64, |e, (a, b)| e.max((a - b).abs()));
    err / rms
}

/// The lean render's accelerometers and input torque differ from the full render's only by the
/// anti-alias filter (two-stage cascade against the single stage), whose gains agree within 1e-7
/// up to 0.55 × 4 kHz and within 1.5e-6 beyond (`dsp::resample` tests). The accelerometers carry
/// more power above the output band (housing modes at 2.15 and 3.3 kHz, impacts) than in it, so
/// their bound is 1e-6 of the output RMS (measured 1.6e-7); the torque, band-limited at the
/// sensor, matches to 4e-9 (bound 1e-7). The sensor noise (0.05 m/s², ~1e-2 of the RMS) is the
/// same draw in both. The tacho takes the single stage in both: identical.
#[test]
fn lean_render_matches_all_channels_through_the_two_stage_filter() -> Result<()> {
    use axlediag::bench::Rendered;

    let wear = wear_model();
    for (class, step_s) in [(WearClass::Severe, 10e-6), (WearClass::Moderate, 5e-6)] {
        let level = wear.level(Some(class), None)?;
        let worn = level.apply(&paper_model(), &wear.base_error_profile)?;
        let model = worn.with_integrator(worn.integrator(), step_s)?;
        let c = cfg(CycleKind::DriveCoastFloat, 0.6, 11);
        let schedule = TorqueSchedule::named(c.cycle, c.torque_nm, c.duration_s);
        let run = |r| synthesize_schedule(&model, &housing(), None, &c, &schedule, r);
        let (lean, all) = (run(Rendered::Lean)?, run(Rendered::All)?);
        for (name, bound) in [
            ("acc_pinion", 1e-6),
            ("acc_ring", 1e-6),
            ("acc_diff", 1e-6),
            ("torque_in", 1e-7),
        ] {
            let (l, a) = (
                channel(&lean.recording, name),
                channel(&all.recording, name),
            );
            assert_eq!(l.len(), a.len());
            let e = lean_error_over_rms(l, a);
            assert!(e <= bound, "step {step_s} s, {name}: {e:e} of the RMS");
        }
        assert_eq!(
            channel(&lean.recording, "tacho"),
            channel(&all.recording, "tacho")
        );
        // Not rendered: zero plus the same sensor noise.
        assert_ne!(
            channel(&lean.recording, "mic_front"),
            channel(&all.recording, "mic_front")
        );
    }
    Ok(())
}

#[test]
fn bundled_recordings_are_what_the_code_makes_now() {
    // data/ is regenerated bit for bit by `synth --dataset data/dataset.toml --out data/`; this
    // holds two of its entries (the 3 s CSV and the drive-only WAV) to it, so a change to the
    // model or the synthesis that alters the bundled data fails here until data/ is regenerated.
    let root = crate::common::root();
    let mut spec = axlediag::bench::dataset::DatasetSpec::load(&root.join("data/dataset.toml"))
        .expect("bundled spec");
    spec.entries.retain(|e| {
        e.file == "moderate_1311rpm_284nm_b025_dcf.csv"
            || e.file == "moderate_2304rpm_153nm_drive.wav"
    });
    assert_eq!(spec.entries.len(), 2);
    let dir = tempfile::tempdir().unwrap();
    spec.generate(dir.path()).expect("generate");
    for f in [
        "moderate_1311rpm_284nm_b025_dcf.csv",
        "moderate_1311rpm_284nm_b025_dcf.toml",
        "moderate_2304rpm_153nm_drive.wav",
        "moderate_2304rpm_153nm_drive.toml",
    ] {
        let now = std::fs::read(dir.path().join(f)).unwrap();
        let bundled = std::fs::read(root.join("data").join(f)).unwrap();
        assert!(
            now == bundled,
            "{f} differs from data/{f}: regenerate data/ (see data/dataset.toml)"
        );
    }
}

#[test]
fn run_up_tacho_follows_the_commanded_speed_ramp() -> Result<()> {
    use axlediag::model::schedule::{RUNUP_FROM_RPM, RUNUP_TO_RPM};
    let c = SynthConfig {
        torque_nm: 153.0,
        ..cfg(CycleKind::RunUp, 8.0, 3)
    };
    let profile = c
        .effective_speed_profile()
        .expect("a run-up sweeps the speed");
    let s = synth(WearClass::Light, &c)?;
    let tacho = s
        .recording
        .first_of_kind(ChannelKind::Tacho)
        .expect("tacho");
    let opts = TachoOptions {
        pulses_per_rev: tacho.spec.pulses_per_rev.unwrap_or(1),
        ..TachoOptions::default()
    };
    let t = analyze_tacho(&tacho.samples, 4000.0, &opts)?;
    assert!(t.missing_pulses.is_empty() && t.glitches.is_empty());
    // The k-th revolution after the first starts where the profile's angle has grown by 2πk:
    // within 0.01 rev over the whole sweep (the tacho reads the nominal angle plus the pinion's
    // torsional vibration and edge jitter, a few µs).
    let a0 = profile.state(t.rev_times_s[0]).0;
    let mut worst = 0.0f64;
    for (k, &tk) in t.rev_times_s.iter().enumerate() {
        let revs = (profile.state(tk).0 - a0) / (2.0 * std::f64::consts::PI);
        worst = worst.max((revs - k as f64).abs());
    }
    assert!(
        worst < 0.01,
        "tacho revolutions off the profile's angle by {worst} rev"
    );
    let (lo, hi) = t
        .speed_rpm_per_rev
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &(_, n)| {
            (a.min(n), b.max(n))
        });
    assert!((lo / RUNUP_FROM_RPM - 1.0).abs() < 2e-3, "lowest {lo} rpm");
    assert!((hi / RUNUP_TO_RPM - 1.0).abs() < 2e-3, "highest {hi} rpm");
    // The mesh tone sweeps with the speed: near the end it sits at Z1·n/60.
    let acc = channel(&s.recording, "acc_pinion");
    let fs = 4000.0;
    let tail = &acc[acc.len() - 4000..];
    let spec = amplitude_spectrum(tail, fs, SpectrumOptions::default())?;
    let f_mesh = 9.0 * RUNUP_TO_RPM / 60.0;
    let (f_peak, _) = peak_near(&spec, f_mesh, 10.0)?;
    assert!(
        (f_peak - f_mesh).abs() < 2.0,
        "mesh peak at {f_peak} Hz, want {f_mesh}"
    );
    Ok(())
}

#[test]
fn a_wav_synthesized_to_disk_is_the_one_written_from_memory_byte_for_byte() -> Result<()> {
    // `synth` streams a WAV to disk through a spool (memory independent of the duration): the
    // same file, sidecar and ground truth (but the time it took) as the synthesis in memory.
    let d = tmp();
    let wear = wear_model();
    let level = wear.level(Some(WearClass::Moderate), None)?;
    let model = level.apply(&paper_model(), &wear.base_error_profile)?;
    let mut c = cfg(CycleKind::DriveCoastFloat, 1.3, 17);
    c.drift = SpeedDrift {
        amplitude_percent: 1.0,
        period_s: 0.7,
    };
    for (format, wav_format) in [
        (SynthFormat::Pcm16, axlediag::ingest::WavSampleFormat::Pcm16),
        (
            SynthFormat::Float32,
            axlediag::ingest::WavSampleFormat::Float32,
        ),
    ] {
        let mem_path = d.path().join("memory.wav");
        let mut mem = synthesize(&model, &housing(), Some(&level), &c)?;
        mem.write(&mem_path, format, Sidecar::Write)?;
        let disk_path = d.path().join("disk.wav");
        let disk = axlediag::bench::synthesize_wav(
            &model,
            &housing(),
            Some(&level),
            &c,
            &disk_path,
            wav_format,
        )?;
        disk.write_beside(&disk_path, Sidecar::Write)?;
        let bytes = |p: &Path| std::fs::read(p).expect("written");
        assert!(
            bytes(&disk_path) == bytes(&mem_path),
            "{format:?}: the WAV files differ"
        );
        assert_eq!(
            bytes(&d.path().join("disk.toml")),
            bytes(&d.path().join("memory.toml"))
        );
        let mut truth = disk.truth.clone();
        truth.elapsed_s = mem.truth.elapsed_s;
        assert_eq!(
            serde_json::to_string(&truth).expect("json"),
            serde_json::to_string(&mem.truth).expect("json")
        );
        assert!(
            !d.path().join("disk.wav.spool").exists(),
            "the spool is removed"
        );
        assert!(
            disk.recording
                .channels
                .iter()
                .all(|ch| ch.samples.is_empty())
        );
    }
    Ok(())
}
