//! `identify`: the axle's own model from the bundled calibration recording, and a diagnosis
//! against it.

use axlediag::diagnose::{DiagnoseOptions, LibraryContext, diagnose};
use axlediag::identify::{AxleModel, IdentifyOptions, identify, is_calibration};
use axlediag::ingest::{ReadOptions, read_recording};

use crate::common::root;

fn ctx() -> LibraryContext {
    LibraryContext::load_dir(&root().join("models")).expect("bundled models")
}

fn data(name: &str) -> axlediag::ingest::Recording {
    read_recording(&root().join("data").join(name), &ReadOptions::default()).expect("bundled")
}

#[test]
fn bundled_calibration_identifies_the_nominal_axle_and_diagnoses_against_it() {
    let ctx = ctx();
    let cal = data("calibration_AX-0001.wav");
    assert!(is_calibration(&cal));
    let m = identify(
        &cal,
        &ctx,
        &IdentifyOptions {
            backlash_mm: Some(0.03),
            ..IdentifyOptions::default()
        },
    )
    .expect("identify");
    assert_eq!(m.serial.as_deref(), Some("AX-0001"));
    // The bundled axle is the nominal model: every factor is 1 and ζ = 0.05. What held up on
    // held-out axles is within its validated spread (k0 3.5 %, mode frequencies 2–5 %).
    let v = |n: &str| m.get(n).expect(n);
    assert!(
        (v("k0_factor").value - 1.0).abs() < 0.035,
        "{:?}",
        v("k0_factor")
    );
    assert!(v("k0_factor").identified);
    for mode in ["mode1", "mode2"] {
        let p = v(&format!("mode_frequency_factor.{mode}"));
        assert!((p.value - 1.0).abs() < 0.03 && p.identified, "{p:?}");
        assert!(p.draw_range[0] <= 1.0 && p.draw_range[1] >= 1.0, "{p:?}");
    }
    // What the recording cannot see keeps the population range.
    for n in [
        "runout_factor",
        "gamma_factor",
        "noise_factor",
        "mode_frequency_factor.mode4",
    ] {
        assert!(!v(n).identified, "{n}: {:?}", v(n));
        assert_eq!(v(n).draw_range, v(n).population, "{n}");
    }
    // The file round-trips.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("axles/AX-0001.toml");
    m.save(&path).unwrap();
    let back = AxleModel::load(&path).unwrap();
    assert_eq!(back, m);
    // A recording of the same axle, diagnosed against its own model: explained, the truth among
    // the possible classes and the most likely one.
    let rec = data("moderate_2304rpm_153nm_dcf.wav");
    let mut c = ctx.clone();
    c.axle = Some(back);
    let d = diagnose(
        &rec,
        &c,
        &DiagnoseOptions {
            cache_dir: None,
            progress: axlediag::progress::Progress::none(),
        },
    )
    .expect("diagnose");
    assert!(d.library_key.axle_hash.is_some());
    assert!(d.verdict.fit.explained, "{}", d.verdict.summary);
    let v = &d.verdict;
    assert!(
        v.possible_classes.contains(&axlediag::WearClass::Moderate),
        "{}",
        v.summary
    );
    assert_eq!(
        v.most_likely_class,
        Some(axlediag::WearClass::Moderate),
        "{}",
        v.summary
    );
    assert!(
        v.class.is_none_or(|c| c == axlediag::WearClass::Moderate),
        "{}",
        v.summary
    );
}

#[test]
fn a_recording_without_a_run_up_is_refused_naming_it() {
    let ctx = ctx();
    let rec = data("light_2304rpm_76nm_dcf.wav");
    assert!(!is_calibration(&rec));
    let e = identify(&rec, &ctx, &IdentifyOptions::default()).expect_err("no run-up");
    let t = e.to_string();
    assert!(
        t.contains("light_2304rpm_76nm_dcf.wav") && t.contains("run-up"),
        "{t}"
    );
}
