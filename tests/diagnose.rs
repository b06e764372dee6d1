//! Signature library and comparator: configuration checks, transfer invariance of the compared
//! features, the cache (hit, stale, corrupt), the diagnosis of bundled recordings, and the CLI.

use axlediag::{
    ChannelKind, DiagnoseOptions, LibraryContext, ReadOptions, SignatureConfig, WearClass,
    diagnose_measured, read_recording,
};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use axlediag::diagnose::{CacheStatus, LibraryKey, library, measure};

use crate::common::{axlediag, root, text};

fn bundled_config() -> SignatureConfig {
    SignatureConfig::load(&root().join("models/signature.toml")).expect("bundled settings load")
}

fn context(config: SignatureConfig) -> LibraryContext {
    LibraryContext {
        config,
        ..LibraryContext::load_dir(&root().join("models")).expect("bundled model files")
    }
}

/// A small library (3 levels × 2 draws, 0.5 s windows) for the cache tests: fast in debug builds.
fn small_config() -> SignatureConfig {
    let text = std::fs::read_to_string(root().join("models/signature.toml"))
        .unwrap()
        .replace(
            "backlash_mm = [0.01, 0.02, 0.04, 0.07, 0.13, 0.22, 0.4, 0.7, 1.0]",
            "backlash_mm = [0.02, 0.13, 0.7]",
        )
        .replace("realizations = 6", "realizations = 2")
        .replace("length_s = 1.0", "length_s = 0.5");
    SignatureConfig::from_toml_str(&text, Path::new("small.toml")).expect("small settings")
}

/// One cache folder for every test of the run, so that the libraries of the bundled recordings
/// are built once.
pub(crate) fn shared_cache() -> &'static Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| tempfile::tempdir().expect("tempdir"))
        .path()
}

fn data(name: &str) -> PathBuf {
    root().join("data").join(name)
}

#[test]
fn settings_out_of_range_name_the_key() {
    let text = std::fs::read_to_string(root().join("models/signature.toml")).unwrap();
    for (from, to, key) in [
        ("realizations = 6", "realizations = 1", "grid.realizations"),
        (
            "backlash_mm = [0.01, 0.02,",
            "backlash_mm = [0.02, 0.01,",
            "grid.backlash_mm[1]",
        ),
        ("length_s = 1.0", "length_s = 0.01", "window.length_s"),
        (
            "resolvable_accuracy = 0.8",
            "resolvable_accuracy = 1.5",
            "compare.resolvable_accuracy",
        ),
    ] {
        assert!(
            text.contains(from),
            "fixture text `{from}` in signature.toml"
        );
        let bad = text.replace(from, to);
        let e = SignatureConfig::from_toml_str(&bad, Path::new("bad.toml")).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains(key) && msg.contains("bad.toml"),
            "{key}: {msg}"
        );
    }
    let unknown = format!("{text}\n[extra]\nx = 1\n");
    assert!(SignatureConfig::from_toml_str(&unknown, Path::new("u.toml")).is_err());
}

#[test]
fn compared_features_do_not_depend_on_the_transfer_gain() {
    // Every compared feature is a ratio within one channel (or between segments of one
    // channel), so scaling each accelerometer by its own gain must leave all of them unchanged.
    let cfg = bundled_config();
    let ctx = context(cfg.clone());
    let rec = read_recording(
        &data("severe_2304rpm_76nm_dcf.wav"),
        &ReadOptions::default(),
    )
    .expect("bundled recording");
    let base = measure(&rec, &ctx.feature_options(), &cfg).expect("measure");
    let mut scaled = rec.clone();
    for (i, c) in scaled.channels.iter_mut().enumerate() {
        if c.spec.kind == ChannelKind::Acceleration {
            let g = 0.37 * (i as f64 + 1.0).powi(2);
            for x in &mut c.samples {
                *x *= g;
            }
        }
    }
    let other = measure(&scaled, &ctx.feature_options(), &cfg).expect("measure scaled");
    assert_eq!(base.segments.len(), 3, "drive, coast, float");
    assert_eq!(other.segments.len(), base.segments.len());
    for (a, b) in base.segments.iter().zip(&other.segments) {
        assert!(a.features.len() > 50, "{} features", a.features.len());
        assert_eq!(
            a.features.keys().collect::<Vec<_>>(),
            b.features.keys().collect::<Vec<_>>()
        );
        for (k, v) in &a.features {
            let w = b.features[k];
            assert!(
                (v - w).abs() <= 1e-6 * (1.0 + v.abs()),
                "{k}: {v} vs {w} after scaling the gains"
            );
        }
    }
}

#[test]
fn cache_hits_and_rebuilds_stale_or_corrupt_entries() {
    let cfg = small_config();
    let ctx = context(cfg.clone());
    let rec = read_recording(&data("light_2304rpm_76nm_dcf.wav"), &ReadOptions::default())
        .expect("bundled recording");
    let m = measure(&rec, &ctx.feature_options(), &cfg).expect("measure");
    let key = LibraryKey::for_recording(&rec.source, &m, &ctx).expect("key");
    let dir = tempfile::tempdir().unwrap();
    let (lib, s1) = library(
        &ctx,
        &key,
        Some(dir.path()),
        &axlediag::progress::Progress::none(),
    )
    .expect("build");
    assert_eq!(lib.signatures.len(), 3 * 2);
    let path = match &s1 {
        CacheStatus::Built {
            reason,
            path: Some(p),
        } => {
            assert!(reason.contains("no cache entry"), "{reason}");
            p.clone()
        }
        other => panic!("first call builds and stores: {other:?}"),
    };
    let (again, s2) = library(
        &ctx,
        &key,
        Some(dir.path()),
        &axlediag::progress::Progress::none(),
    )
    .expect("read");
    assert!(matches!(s2, CacheStatus::Hit { .. }), "{s2:?}");
    assert_eq!(again, lib, "the cached library is the one built");

    // Corrupt: cut the file.
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    let (_, s3) = library(
        &ctx,
        &key,
        Some(dir.path()),
        &axlediag::progress::Progress::none(),
    )
    .expect("rebuild");
    match s3 {
        CacheStatus::Built { reason, .. } => assert!(reason.contains("corrupt"), "{reason}"),
        other => panic!("a cut file is rebuilt: {other:?}"),
    }
    // Corrupt payload with intact JSON: a feature value changed by hand.
    let text = std::fs::read_to_string(&path).unwrap();
    let tampered = text.replacen("\"backlash_mm\":0.13", "\"backlash_mm\":0.14", 1);
    assert_ne!(tampered, text, "fixture: the cache file names b = 0.13 mm");
    std::fs::write(&path, tampered).unwrap();
    let (_, s4) = library(
        &ctx,
        &key,
        Some(dir.path()),
        &axlediag::progress::Progress::none(),
    )
    .expect("rebuild");
    match s4 {
        CacheStatus::Built { reason, .. } => {
            assert!(reason.contains("payload hash mismatch"), "{reason}")
        }
        other => panic!("a tampered payload is rebuilt: {other:?}"),
    }
    // Stale: an entry written by another code version.
    let text = std::fs::read_to_string(&path).unwrap();
    let old = format!("\"code_version\":{}", axlediag::diagnose::CODE_VERSION);
    assert!(text.contains(&old));
    std::fs::write(&path, text.replacen(&old, "\"code_version\":0", 1)).unwrap();
    let (_, s5) = library(
        &ctx,
        &key,
        Some(dir.path()),
        &axlediag::progress::Progress::none(),
    )
    .expect("rebuild");
    match s5 {
        CacheStatus::Built { reason, .. } => assert!(reason.contains("stale"), "{reason}"),
        other => panic!("an old code version is rebuilt: {other:?}"),
    }
    // Another settings file is another key, hence another file.
    let other_cfg = SignatureConfig {
        file_hash: cfg.file_hash ^ 1,
        ..cfg
    };
    let other_key = LibraryKey::for_recording(&rec.source, &m, &context(other_cfg)).unwrap();
    assert_ne!(other_key.digest(), key.digest());
}

fn diagnose_bundled(name: &str) -> axlediag::diagnose::Diagnosis {
    let ctx = context(bundled_config());
    let rec = read_recording(&data(name), &ReadOptions::default()).expect("bundled recording");
    let m = measure(&rec, &ctx.feature_options(), &ctx.config).expect("measure");
    let opts = DiagnoseOptions {
        cache_dir: Some(shared_cache().to_path_buf()),
        progress: axlediag::progress::Progress::none(),
    };
    diagnose_measured(&rec.source, &m, &ctx, &opts)
        .expect("diagnosis")
        .0
}

#[test]
fn drive_only_at_high_load_does_not_resolve_moderate_from_severe() {
    // While the teeth stay on the drive flank the backlash leaves no
    // trace; the diagnosis must say so rather than guess.
    let d = diagnose_bundled("severe_2304rpm_153nm_drive.wav");
    assert_eq!(d.segments.len(), 1, "one drive segment");
    let pair = d.segments[0]
        .observability
        .iter()
        .find(|o| o.a == WearClass::Moderate && o.b == WearClass::Severe)
        .expect("moderate/severe pair");
    assert!(!pair.resolvable, "{pair:?}");
    assert_eq!(d.verdict.class, None, "{:?}", d.verdict);
    assert!(d.verdict.backlash_mm.is_none() && d.verdict.backlash_interval_mm.is_none());
    assert!(
        d.verdict.possible_classes.contains(&WearClass::Moderate)
            && d.verdict.possible_classes.contains(&WearClass::Severe),
        "{:?}",
        d.verdict.possible_classes
    );
    let advice = d.verdict.advice.as_deref().unwrap_or("");
    assert!(advice.contains("coast or float"), "{advice}");
}

#[test]
fn severe_wear_with_a_reversal_is_told_what_separates_moderate_from_severe() {
    // data/severe_2304rpm_76nm_dcf.wav: b = 1.0 mm, drive-coast-float; the verdict leaves moderate
    // and severe (README table). Between them only the flight across the gap at the drive→coast
    // reversal differs (tests/model.rs), so the advice says so and names the baseline.
    let d = diagnose_bundled("severe_2304rpm_76nm_dcf.wav");
    let v = &d.verdict;
    assert_eq!(v.class, None, "{v:?}");
    assert_eq!(
        v.possible_classes,
        [WearClass::Moderate, WearClass::Severe],
        "{v:?}"
    );
    let advice = v.advice.as_deref().unwrap_or("");
    assert!(
        advice.contains("drive→coast reversal") && advice.contains("baseline"),
        "{advice}"
    );
    assert!(!advice.contains("float phase (≈ 0 N·m)"), "{advice}");
}

#[test]
fn light_wear_with_a_reversal_is_most_likely_light_and_rules_out_severe() {
    // data/light_2304rpm_76nm_dcf.wav: b = 0.02 mm (its .truth.json), drive-coast-float. Six
    // draws cannot vouch for light against moderate here (leave-one-draw-out), so no class is
    // claimed; severe is ruled out and light is the most likely. (The class probabilities are
    // calibrated on the library's left-out signatures; P(light) is 0.80 here, P(severe) 0.01.)
    let d = diagnose_bundled("light_2304rpm_76nm_dcf.wav");
    let v = &d.verdict;
    assert!(v.fit.explained, "{:?}", v.fit);
    assert_eq!(v.most_likely_class, Some(WearClass::Light), "{v:?}");
    let p = v
        .class_probability
        .expect("an explained recording has class probabilities");
    assert!(p[0] >= 0.7, "{v:?}");
    assert!(p[2] < 0.05, "{v:?}");
    // The scale that calibrates them flattens the tempered likelihood, never sharpens it.
    assert!(d.likelihood_scale >= 1.0 && d.segments.iter().all(|s| s.likelihood_scale >= 1.0));
    assert!(v.possible_classes.contains(&WearClass::Light), "{v:?}");
    assert!(!v.possible_classes.contains(&WearClass::Severe), "{v:?}");
    assert_eq!(v.bound.as_deref(), Some("b ≤ 0.3 mm"));
    // Light is still possible: the advice is about the float phase, not the reversal flight.
    let advice = v.advice.as_deref().unwrap_or("");
    assert!(
        advice.contains("float phase") && !advice.contains("flight"),
        "{advice}"
    );
    // A claimed class comes with an estimate inside its interval; an unresolved one with none.
    match (v.class, v.backlash_mm, v.backlash_interval_mm) {
        (Some(_), Some(b), Some((lo, hi))) => {
            assert!(lo <= b && b <= hi);
            assert!(lo <= 0.02 && 0.02 <= hi, "truth 0.02 mm in [{lo}, {hi}]");
        }
        (None, None, None) => {}
        other => panic!("estimate without a class or the reverse: {other:?}"),
    }
    // The posterior sums to 1 and the evidence names features of accelerometers.
    let total: f64 = d.posterior.iter().sum();
    assert!((total - 1.0).abs() < 1e-9);
    assert!(
        d.segments
            .iter()
            .flat_map(|s| &s.evidence)
            .all(|e| e.feature.starts_with("acc_"))
    );
}

#[test]
fn cli_diagnose_writes_json_and_a_self_contained_report() {
    let dir = tempfile::tempdir().unwrap();
    let cache = shared_cache().display().to_string();
    let input = data("light_2304rpm_76nm_dcf.wav").display().to_string();
    // Run from the crate root (models/ there); output under the temp folder.
    let out = dir.path().join("res");
    let out_s = out.display().to_string();
    let o = axlediag(
        &["diagnose", &input, "--cache", &cache, "--out", &out_s],
        &root(),
    );
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(text(&o).contains("b ≤ 0.3 mm"), "{}", text(&o));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("diagnosis.json")).unwrap())
            .unwrap();
    assert_eq!(json["diagnosis"]["verdict"]["most_likely_class"], "light");
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>"));
    assert!(html.contains("light or moderate possible, most likely light"));
    assert!(html.matches("<svg").count() >= 5, "five inline figures");
    assert!(!html.contains("src=\""), "no external resources");
    for f in [
        "spectrum_vs_signature.png",
        "distance_vs_wear.png",
        "posterior_vs_wear.png",
        "signature_phase_plane.png",
        "signature_trajectory_3d.png",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
}

#[test]
fn cli_diagnose_folder_goes_on_past_a_bad_file() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in");
    std::fs::create_dir_all(&input).unwrap();
    for ext in ["wav", "toml"] {
        std::fs::copy(
            data(&format!("light_2304rpm_76nm_dcf.{ext}")),
            input.join(format!("light_2304rpm_76nm_dcf.{ext}")),
        )
        .unwrap();
    }
    let bytes = std::fs::read(data("light_2304rpm_76nm_dcf.wav")).unwrap();
    std::fs::write(input.join("broken.wav"), &bytes[..bytes.len() / 3]).unwrap();
    let cache = shared_cache().display().to_string();
    let (in_s, out_s) = (
        input.display().to_string(),
        dir.path().join("res").display().to_string(),
    );
    let o = axlediag(
        &["diagnose", &in_s, "--cache", &cache, "--out", &out_s],
        &root(),
    );
    let t = text(&o);
    assert_eq!(o.status.code(), Some(1), "a failed file sets bit 1: {t}");
    assert!(t.contains("broken.wav") && t.contains("FAILED"), "{t}");
    assert!(t.contains("2 recording(s), 1 failed"), "{t}");
    let csv = std::fs::read_to_string(dir.path().join("res/diagnoses.csv")).unwrap();
    assert!(
        csv.lines()
            .any(|l| l.starts_with("light_2304rpm_76nm_dcf.wav,ok,,light/moderate,")),
        "{csv}"
    );
    assert!(
        csv.lines().any(|l| l.starts_with("broken.wav,failed,")),
        "{csv}"
    );
}

#[test]
fn cli_compare_puts_the_model_beside_the_bench() {
    // data/moderate_2304rpm_76nm_dcf.wav was made by the same model at b = 0.1 mm: at that wear
    // level the model's mesh 2× line must agree with the bench to within 1 dB (the noise and the
    // seed differ), and the tables must name every accelerometer.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cmp");
    let input = data("moderate_2304rpm_76nm_dcf.wav").display().to_string();
    let o = axlediag(
        &[
            "compare",
            &input,
            "--backlash-mm",
            "0.1",
            "--out",
            &out.display().to_string(),
        ],
        &root(),
    );
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let orders = std::fs::read_to_string(out.join("orders.csv")).unwrap();
    let row = orders
        .lines()
        .find(|l| l.starts_with("acc_pinion,mesh_2x,"))
        .expect("mesh 2x row");
    let db: f64 = row.rsplit(',').next().unwrap().parse().unwrap();
    assert!(db.abs() < 1.0, "model/bench {db} dB: {row}");
    for ch in ["acc_pinion", "acc_ring", "acc_diff"] {
        assert!(orders.contains(&format!("{ch},mesh_1x,")), "{ch}");
    }
    // The indicator table has both shafts' gear metrics.
    let ind = std::fs::read_to_string(out.join("indicators.csv")).unwrap();
    assert!(
        ind.contains("acc_pinion,fm4,") && ind.contains("acc_pinion,gear_shaft_fm4,"),
        "{ind}"
    );
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("<svg") && html.contains("model/bench, dB"));
    // A wear level outside the wear file's range is refused with the range.
    let o = axlediag(&["compare", &input, "--backlash-mm", "3"], &root());
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).contains("backlash-mm"), "{}", text(&o));
}

#[test]
fn a_baseline_recording_keeps_the_axle_and_renews_noise_and_timing() {
    // The reference signatures of `--baseline` are the same axle recorded again.
    let cfg = bundled_config();
    let ctx = context(cfg.clone());
    for r in 0..cfg.realizations {
        let d = axlediag::diagnose::Draw::new(&cfg, &ctx.housing, r);
        let again = d.recorded_again(&cfg);
        assert_eq!(again.index, d.index);
        assert_eq!(again.k0_factor, d.k0_factor);
        assert_eq!(again.zeta, d.zeta);
        assert_eq!(again.error_factor, d.error_factor);
        assert_eq!(again.mode_frequency_factor, d.mode_frequency_factor);
        assert_eq!(again.mode_gain_factor, d.mode_gain_factor);
        assert_eq!(again.noise_factor, d.noise_factor);
        assert_ne!(
            again.synth_seed, d.synth_seed,
            "draw {r}: fresh sensor noise"
        );
        assert_ne!(
            again.phase_extra_s, d.phase_extra_s,
            "draw {r}: fresh phase timing"
        );
        let lo = cfg.nuisance.phase_extra_s[0];
        let hi = cfg.nuisance.phase_extra_s[1];
        assert!(again.phase_extra_s.iter().all(|x| (lo..=hi).contains(x)));
        // Drawn again, the same values: a baseline's reference library is reproducible.
        assert_eq!(d.recorded_again(&cfg), again);
    }
}

#[test]
fn a_baseline_of_the_same_cycle_calibrates_every_segment() -> axlediag::Result<()> {
    // data/severe_2304rpm_76nm_dcf.wav (b = 1.0 mm) against data/light_2304rpm_76nm_dcf.wav
    // (b = 0.02 mm) of the same bench: drive, coast and float pair one to one, and the
    // calibrated comparison keeps the truth possible and most likely.
    let ctx = context(bundled_config());
    let opts = DiagnoseOptions {
        cache_dir: Some(shared_cache().to_path_buf()),
        progress: axlediag::progress::Progress::none(),
    };
    let read = |n: &str| read_recording(&data(n), &ReadOptions::default());
    let rec = read("severe_2304rpm_76nm_dcf.wav")?;
    let base = axlediag::diagnose::Baseline::of(&read("light_2304rpm_76nm_dcf.wav")?, &ctx)?;
    let m = measure(&rec, &ctx.feature_options(), &ctx.config)?;
    let (d, _) = axlediag::diagnose::diagnose_calibrated(&rec.source, &m, &base, &ctx, &opts)?;
    let b = d
        .baseline
        .as_ref()
        .expect("baseline recorded in the diagnosis");
    assert_eq!(b.pairs, vec![Some(0), Some(1), Some(2)]);
    assert_eq!(b.reference_backlash_mm, 0.02);
    assert!(
        d.verdict.possible_classes.contains(&WearClass::Severe),
        "{:?}",
        d.verdict
    );
    assert_eq!(
        d.verdict.most_likely_class,
        Some(WearClass::Severe),
        "{:?}",
        d.verdict
    );
    // The compared features are differences: the drive segment's kurtosis difference is the
    // measured one minus the baseline's.
    let k = "acc_pinion.kurtosis";
    let diff = m.segments[0].features[k] - base.measured.segments[0].features[k];
    let ev = d.segments[0].evidence.iter().find(|e| e.feature == k);
    if let Some(e) = ev {
        assert!(
            (e.measured - diff).abs() < 1e-12,
            "{} vs {diff}",
            e.measured
        );
    }
    Ok(())
}

#[test]
fn cli_diagnose_with_a_drive_only_baseline_leaves_coast_and_float_uncalibrated() {
    let dir = tempfile::tempdir().unwrap();
    let cache = shared_cache().display().to_string();
    let input = data("severe_2304rpm_153nm_dcf.wav").display().to_string();
    let base = data("moderate_2304rpm_153nm_drive.wav")
        .display()
        .to_string();
    let out = dir.path().join("res");
    let out_s = out.display().to_string();
    let o = axlediag(
        &[
            "diagnose",
            &input,
            "--baseline",
            &base,
            "--cache",
            &cache,
            "--out",
            &out_s,
        ],
        &root(),
    );
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let t = text(&o);
    assert!(
        t.contains("segments 0→0, 1→— (uncalibrated), 2→— (uncalibrated)"),
        "{t}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("diagnosis.json")).unwrap())
            .unwrap();
    let b = &json["diagnosis"]["baseline"];
    assert_eq!(b["pairs"], serde_json::json!([0, null, null]));
    assert!(
        b["source"]
            .as_str()
            .unwrap()
            .ends_with("moderate_2304rpm_153nm_drive.wav")
    );
    let possible = json["diagnosis"]["verdict"]["possible_classes"].to_string();
    assert!(possible.contains("severe"), "{possible}");
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(
        html.contains("Calibrated by the baseline"),
        "report names the baseline"
    );
    // A baseline that cannot be read stops the run before any recording, naming the file.
    let o = axlediag(
        &[
            "diagnose",
            &input,
            "--baseline",
            "no/such.wav",
            "--cache",
            &cache,
            "--out",
            &out_s,
        ],
        &root(),
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("no/such.wav"), "{}", text(&o));
}

#[test]
fn any_bench_sample_rate_gives_the_same_verdict() {
    // One axle at 0.4 mm (severe) on a drive-coast-float cycle, recorded at the paper's 4 kHz and
    // at the common 25.6 and 48 kHz: the signatures are synthesized at the recording's own rate
    // (the model step shortened to divide the sample period), so every rate is diagnosed, and
    // the diagnoses agree. A small library (3 levels × 3 draws) keeps this fast in a debug build;
    // the full library at 4–51.2 kHz is measured in docs/diagnose.md.
    let ctx = context(SignatureConfig {
        realizations: 3,
        grid_backlash_mm: vec![0.02, 0.13, 0.7],
        ..bundled_config()
    });
    let level = ctx
        .wear
        .level(Some(WearClass::Severe), Some(0.4))
        .expect("wear level");
    let model = level
        .apply(&ctx.model, &ctx.wear.base_error_profile)
        .expect("worn model");
    let opts = DiagnoseOptions {
        cache_dir: None,
        progress: axlediag::progress::Progress::none(),
    };
    let mut verdicts = Vec::new();
    for rate_hz in [4000.0, 25_600.0, 48_000.0] {
        let cfg = axlediag::SynthConfig {
            speed_rpm: 2304.0,
            torque_nm: 153.0,
            duration_s: 6.0,
            sample_rate_hz: rate_hz,
            ..axlediag::SynthConfig::default()
        };
        let rec = axlediag::synthesize(&model, &ctx.housing, Some(&level), &cfg)
            .expect("synthesis at any rate")
            .recording;
        assert_eq!(rec.sample_rate_hz, rate_hz);
        assert_eq!(rec.frames(), (6.0 * rate_hz) as usize);
        let m = measure(&rec, &ctx.feature_options(), &ctx.config).expect("measure");
        let (d, lib) = diagnose_measured(&rec.source, &m, &ctx, &opts).expect("diagnosis");
        assert_eq!(
            lib.key.sample_rate_hz, rate_hz,
            "signatures at the recording's rate"
        );
        let v = d.verdict;
        assert!(v.fit.explained, "{rate_hz} Hz: {:?}", v.fit);
        let p = v.class_probability.expect("probabilities");
        assert!(
            v.possible_classes.contains(&WearClass::Severe),
            "{rate_hz} Hz: {v:?}"
        );
        verdicts.push((rate_hz, v.most_likely_class, p));
    }
    eprintln!("(rate, most likely class, class probabilities): {verdicts:?}");
    let (_, first, p0) = verdicts[0];
    for (rate_hz, most_likely, p) in &verdicts[1..] {
        assert_eq!(*most_likely, first, "{verdicts:?}");
        for c in 0..3 {
            assert!(
                (p[c] - p0[c]).abs() <= 0.1,
                "{rate_hz} Hz: class probabilities {p:?} against {p0:?} at 4 kHz"
            );
        }
    }
}

/// `data/<name>` read with its sidecar edited by `edit` (a bench's own channel names and roles).
fn with_edited_map(name: &str, edit: &[(&str, &str)]) -> axlediag::Result<axlediag::Recording> {
    let stem = name.trim_end_matches(".wav");
    let mut map = std::fs::read_to_string(data(&format!("{stem}.toml"))).unwrap();
    for (from, to) in edit {
        assert!(map.contains(from), "fixture text `{from}` in the sidecar");
        map = map.replacen(from, to, 1);
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("map.toml");
    std::fs::write(&path, map).unwrap();
    read_recording(
        &data(name),
        &ReadOptions {
            channel_map: Some(path),
            ..ReadOptions::default()
        },
    )
}

#[test]
fn channels_are_compared_by_role_whatever_the_bench_calls_them() {
    // The same recording with every compared channel renamed as a bench might name it, each with
    // its role in the map: the same diagnosis, to round-off.
    let name = "light_2304rpm_76nm_dcf.wav";
    let ctx = context(bundled_config());
    let opts = DiagnoseOptions {
        cache_dir: Some(shared_cache().to_path_buf()),
        progress: axlediag::progress::Progress::none(),
    };
    let diagnose = |rec: &axlediag::Recording| {
        let m = measure(rec, &ctx.feature_options(), &ctx.config).expect("measure");
        diagnose_measured(&rec.source, &m, &ctx, &opts)
            .expect("diagnosis")
            .0
    };
    let own = diagnose(&read_recording(&data(name), &ReadOptions::default()).unwrap());
    let renamed = with_edited_map(
        name,
        &[
            (
                "name = \"acc_pinion\"",
                "name = \"AI0 Z\"\nrole = \"pinion_bearing\"",
            ),
            (
                "name = \"acc_ring\"",
                "name = \"AI1 Y\"\nrole = \"ring_gear_bearing\"",
            ),
            (
                "name = \"acc_diff\"",
                "name = \"AI2 X\"\nrole = \"differential\"",
            ),
            (
                "name = \"torque_in\"",
                "name = \"T1\"\nrole = \"input_torque\"",
            ),
        ],
    )
    .expect("a map with roles reads");
    assert_eq!(renamed.channels[0].spec.name, "AI0 Z");
    let by_role = diagnose(&renamed);
    assert!(by_role.channels_ignored.is_empty());
    // The same numbers up to the order of a few sums (channels sorted by another name).
    let close = |a: &[f64], b: &[f64]| {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-12)
    };
    assert!(
        close(&by_role.posterior, &own.posterior),
        "{:?} against {:?}",
        by_role.posterior,
        own.posterior
    );
    assert!(close(
        &by_role.verdict.class_probability.unwrap(),
        &own.verdict.class_probability.unwrap()
    ));
    assert_eq!(by_role.verdict.class, own.verdict.class);
    // An accelerometer with a name the model does not know and no role is left out and listed.
    let unknown = with_edited_map(name, &[("name = \"acc_diff\"", "name = \"acc_z\"")]).unwrap();
    let d = diagnose(&unknown);
    assert_eq!(d.channels_ignored, vec!["acc_z".to_string()]);
    assert!(
        d.segments
            .iter()
            .all(|s| s.evidence.iter().all(|e| !e.feature.starts_with("acc_z")))
    );
    // None known: a clear error naming the channels and the roles, not "no feature in common".
    let none = with_edited_map(
        name,
        &[
            ("name = \"acc_pinion\"", "name = \"a1\""),
            ("name = \"acc_ring\"", "name = \"a2\""),
            ("name = \"acc_diff\"", "name = \"a3\""),
        ],
    )
    .unwrap();
    let err = measure(&none, &ctx.feature_options(), &ctx.config).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("a1, a2, a3 (no role)") && text.contains("pinion_bearing"),
        "{text}"
    );
    // A role on the wrong kind of channel, or taken twice, is an error naming the key.
    for (edit, key) in [
        (
            (
                "name = \"torque_in\"",
                "name = \"torque_in\"\nrole = \"differential\"",
            ),
            "role",
        ),
        (
            (
                "name = \"acc_diff\"",
                "name = \"acc_z\"\nrole = \"pinion_bearing\"",
            ),
            "already has",
        ),
    ] {
        let err = with_edited_map(name, &[edit]).unwrap_err().to_string();
        assert!(err.contains(key), "{err}");
    }
}

#[test]
fn a_recording_without_tacho_or_torque_is_diagnosed_from_the_stated_speed_and_torque() {
    // The bench recording with its tacho and its torque flanges taken away, its speed stated 5 %
    // off and its torque stated as the cycle the bench ran: the mesh line gives the speed back,
    // the stated torque cuts the run into the same phases, and the verdict is the same.
    let name = "light_2304rpm_76nm_dcf.wav";
    let ctx = context(bundled_config());
    let opts = DiagnoseOptions {
        cache_dir: Some(shared_cache().to_path_buf()),
        progress: axlediag::progress::Progress::none(),
    };
    let rec = read_recording(&data(name), &ReadOptions::default()).unwrap();
    let m_own = measure(&rec, &ctx.feature_options(), &ctx.config).expect("measure");
    let own = diagnose_measured(&rec.source, &m_own, &ctx, &opts)
        .expect("diagnosis")
        .0;

    let mut bare = rec.clone();
    bare.channels
        .retain(|c| !matches!(c.spec.kind, ChannelKind::Tacho | ChannelKind::Torque));
    assert!(
        measure(&bare, &ctx.feature_options(), &ctx.config).is_err(),
        "no tacho and no stated speed: refused"
    );
    // 8 s of drive 76.5 N·m, coast −40 % and float, thirds.
    let stated = axlediag::diagnose::Stated::from_flags(
        Some(2304.0 * 1.05),
        None,
        Some("0:76.5,2.6667:-30.6,5.3333:0"),
    )
    .unwrap();
    let note = stated
        .apply(&mut bare)
        .unwrap()
        .expect("a note of what was stated");
    assert!(
        note.contains("refined") && note.contains("coast -30.6"),
        "{note}"
    );
    let m = measure(
        &bare,
        &stated.feature_options(ctx.feature_options()),
        &ctx.config,
    )
    .expect("measure with stated speed and torque");
    assert_eq!(m.segments.len(), m_own.segments.len());
    for (s, s0) in m.segments.iter().zip(&m_own.segments) {
        assert_eq!(s.regime, s0.regime);
        assert!(
            (s.speed_rpm - s0.speed_rpm).abs() < 0.005 * s0.speed_rpm,
            "speed {} from the mesh line against the tacho's {}",
            s.speed_rpm,
            s0.speed_rpm
        );
        assert!((s.torque_nm - s0.torque_nm).abs() < 0.05 * 76.5 + 1.0);
    }
    let d = diagnose_measured(&bare.source, &m, &ctx, &opts)
        .expect("diagnosis")
        .0;
    eprintln!(
        "stated: {:?} {:?}; measured: {:?} {:?}",
        d.verdict.most_likely_class,
        d.verdict.class_probability,
        own.verdict.most_likely_class,
        own.verdict.class_probability
    );
    assert!(d.verdict.fit.explained, "{:?}", d.verdict.fit);
    assert_eq!(d.verdict.most_likely_class, own.verdict.most_likely_class);
    assert_eq!(d.verdict.class, own.verdict.class);
    let (p, p0) = (
        d.verdict.class_probability.unwrap(),
        own.verdict.class_probability.unwrap(),
    );
    for c in 0..3 {
        assert!(
            (p[c] - p0[c]).abs() <= 0.1,
            "stated {p:?} against measured {p0:?}"
        );
    }
    // A stated torque where the bench measured one is refused, naming the channel.
    let mut measured = rec.clone();
    let err = stated.apply(&mut measured).unwrap_err().to_string();
    assert!(err.contains("torque_in"), "{err}");
}

#[test]
fn a_real_four_accelerometer_rig_without_tacho_or_torque_gets_a_verdict_or_not_explained() {
    // SpectraQuest gearbox recordings (32-tooth pinion, ~12.8 kHz, four accelerometers named
    // a1..a4, no tacho, no torque): with a model of its pair, a map of roles and the stated
    // speed and torque, `diagnose` reads every one and answers — a verdict or the fit check's
    // "not explained" — never a refusal about the rate, the names or the channels.
    let Some(dir) = crate::common::realdata("spectraquest-gfd") else {
        println!("skipped: the spectraquest-gfd recordings were not found (set AXLEDIAG_REALDATA)");
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let o = axlediag(
        &[
            "model",
            "init",
            "--pinion-teeth",
            "32",
            "--gear-teeth",
            "80",
            "--out",
            "rig.toml",
        ],
        tmp.path(),
    );
    assert!(o.status.success(), "{}", text(&o));
    let map: String = [
        ("a1", "pinion_bearing"),
        ("a2", "ring_gear_bearing"),
        ("a3", "differential"),
    ]
    .iter()
    .map(|(n, r)| {
        format!("[[channel]]\nname = \"{n}\"\nkind = \"acceleration\"\nrole = \"{r}\"\n\n")
    })
    .chain(["[[channel]]\nname = \"a4\"\nkind = \"acceleration\"\n".to_string()])
    .collect();
    std::fs::write(tmp.path().join("rig-map.toml"), map).unwrap();
    // A small library (3 levels × 3 draws, 0.5 s windows) keeps a debug build fast.
    let settings = std::fs::read_to_string(root().join("models/signature.toml"))
        .unwrap()
        .replace(
            "backlash_mm = [0.01, 0.02, 0.04, 0.07, 0.13, 0.22, 0.4, 0.7, 1.0]",
            "backlash_mm = [0.02, 0.13, 0.7]",
        )
        .replace("realizations = 6", "realizations = 3")
        .replace("length_s = 1.0", "length_s = 0.5");
    std::fs::write(tmp.path().join("small.toml"), settings).unwrap();
    for file in ["h30hz0.csv.gz", "b30hz50.csv.gz"] {
        let path = dir.join(file);
        let o = axlediag(
            &[
                "diagnose",
                path.to_str().unwrap(),
                "--model",
                "rig.toml",
                "--signatures",
                "small.toml",
                "--channels",
                "rig-map.toml",
                "--rate-hz",
                "12800",
                "--speed-rpm",
                "1786",
                "--torque-nm",
                "20",
                "--no-report",
                "--cache",
                "cache",
                "--out",
                "out",
            ],
            tmp.path(),
        );
        let out = text(&o);
        let code = o.status.code().unwrap_or(-1);
        assert!(
            !out.contains("error:") && [0, 4, 8].contains(&code),
            "{file}: exit {code}: {out}"
        );
        assert!(
            out.contains("not explained by the model")
                || out.contains("not resolvable")
                || out.contains(" wear"),
            "{file}: {out}"
        );
        assert!(
            out.contains("ESTIMATED") || out.contains("1785") || out.contains("178"),
            "{file}: {out}"
        );
    }
}

#[test]
fn a_file_measured_block_by_block_equals_the_recording_in_memory() -> axlediag::Result<()> {
    // `diagnose` and `monitor` read a file forward, never whole: the same segments, windows,
    // torques and features as a measurement of the whole recording, to round-off (the parallel
    // passes over the channels may sum in another order from run to run).
    let ctx = context(bundled_config());
    let path = data("moderate_2304rpm_153nm_dcf.wav");
    let rec = read_recording(&path, &ReadOptions::default())?;
    let whole = measure(&rec, &ctx.feature_options(), &ctx.config)?;
    let open = || axlediag::RecordingReader::open(&path, &ReadOptions::default());
    let streamed = axlediag::diagnose::measure_file(&open, &ctx.feature_options(), &ctx.config)?;
    assert!(!whole.segments.is_empty());
    let (a, b) = (
        serde_json::to_value(&streamed).expect("serializes"),
        serde_json::to_value(&whole).expect("serializes"),
    );
    assert_same_to_round_off(&a, &b, "measured");
    Ok(())
}

/// `a` and `b` have the same structure, strings and flags, and numbers within 1e-12 (relative,
/// absolute near zero).
fn assert_same_to_round_off(a: &serde_json::Value, b: &serde_json::Value, at: &str) {
    use serde_json::Value as V;
    match (a, b) {
        (V::Number(x), V::Number(y)) => {
            let (x, y) = (
                x.as_f64().unwrap_or(f64::NAN),
                y.as_f64().unwrap_or(f64::NAN),
            );
            assert!(
                (x - y).abs() <= 1e-12 * x.abs().max(y.abs()).max(1.0),
                "{at}: {x} vs {y}"
            );
        }
        (V::Array(x), V::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{at}: lengths");
            for (i, (p, q)) in x.iter().zip(y).enumerate() {
                assert_same_to_round_off(p, q, &format!("{at}[{i}]"));
            }
        }
        (V::Object(x), V::Object(y)) => {
            assert_eq!(
                x.keys().collect::<Vec<_>>(),
                y.keys().collect::<Vec<_>>(),
                "{at}: keys"
            );
            for (k, p) in x {
                assert_same_to_round_off(p, &y[k], &format!("{at}.{k}"));
            }
        }
        _ => assert_eq!(a, b, "{at}"),
    }
}

#[test]
fn a_stated_torque_read_block_by_block_equals_the_one_added_to_the_whole_recording()
-> axlediag::Result<()> {
    // The stated torque as a computed channel of the reader holds the samples `apply` adds.
    let stated =
        axlediag::diagnose::Stated::from_flags(None, None, Some("0:76.5,2.6667:-30.6,5.3333:0"))?;
    let dir = tempfile::tempdir().expect("tempdir");
    let mut rec = read_recording(&data("light_2304rpm_76nm_dcf.wav"), &ReadOptions::default())?;
    rec.channels.retain(|c| c.spec.kind != ChannelKind::Torque);
    let csv = dir.path().join("bare.csv");
    axlediag::ingest::write_csv(&csv, &rec, true)?;
    rec.channel_map().write_sidecar(&csv)?;
    let mut whole = read_recording(&csv, &ReadOptions::default())?;
    stated.apply(&mut whole)?;
    let mut reader = axlediag::RecordingReader::open(&csv, &ReadOptions::default())?;
    stated.apply_to_reader(&mut reader)?;
    let streamed = reader.into_recording()?;
    assert_eq!(streamed.channels, whole.channels);
    Ok(())
}

#[test]
fn at_most_max_compared_segments_are_compared_and_the_rest_counted() {
    use axlediag::diagnose::{MAX_COMPARED_SEGMENTS, compared_segments};
    use axlediag::features::{Regime, RegimeSegment};
    // A 1-hour drive-coast-float recording has 1080 segments: the library simulates only the
    // first MAX_COMPARED_SEGMENTS, so its (and the report's) model time does not grow with it.
    let all: Vec<RegimeSegment> = (0..1080)
        .map(|i| RegimeSegment {
            regime: [Regime::Drive, Regime::Coast, Regime::Float][i % 3],
            t_start_s: i as f64 * 10.0 / 3.0,
            t_end_s: (i + 1) as f64 * 10.0 / 3.0,
        })
        .collect();
    let (kept, left_out) = compared_segments(all.clone());
    assert_eq!(kept.len(), MAX_COMPARED_SEGMENTS);
    assert_eq!(left_out, 1080 - MAX_COMPARED_SEGMENTS);
    assert_eq!(kept[..], all[..MAX_COMPARED_SEGMENTS]);
    let (few, none_left) = compared_segments(all[..3].to_vec());
    assert_eq!((few.len(), none_left), (3, 0));
}

#[test]
fn the_reports_trajectory_window_is_at_most_trajectory_s_long() {
    use axlediag::diagnose::{TRAJECTORY_S, trajectory_window};
    for w in [(0.5, 1.5), (3000.0, 3001.0), (2.0, 2.004), (10.0, 10.0)] {
        let (t0, t1) = trajectory_window(w);
        assert_eq!(t0, w.0);
        assert!(
            t1 > t0 && t1 - t0 <= TRAJECTORY_S + 1e-12,
            "{w:?} → {t0}–{t1}"
        );
    }
    assert_eq!(trajectory_window((0.5, 1.5)), (0.5, 0.5 + TRAJECTORY_S));
}
