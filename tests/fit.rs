//! The fit check: recordings the model can produce are explained; recordings it cannot — a sine
//! plus noise, two channels swapped, a 10× sensitivity error, another gear pair — are not, and get
//! no class probabilities.

use axlediag::error::DiagnoseError;
use axlediag::{
    ChannelKind, CycleKind, DiagnoseOptions, Diagnosis, Error, GearModel, LibraryContext,
    ReadOptions, Recording, Result, SynthConfig, diagnose, diagnose_measured, read_recording,
    synthesize,
};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use axlediag::diagnose::measure;

use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

use crate::common::root;

/// One cache folder for the fit tests, so each library is built once per run.
fn cache() -> &'static Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| tempfile::tempdir().expect("tempdir"))
        .path()
}

fn ctx() -> LibraryContext {
    LibraryContext::load_dir(&root().join("models")).expect("bundled model files")
}

fn opts() -> DiagnoseOptions {
    DiagnoseOptions {
        cache_dir: Some(cache().to_path_buf()),
        progress: axlediag::progress::Progress::none(),
    }
}

fn bundled(name: &str) -> Recording {
    read_recording(&root().join("data").join(name), &ReadOptions::default())
        .expect("bundled recording")
}

fn diagnosed(rec: &Recording) -> Result<Diagnosis> {
    diagnose(rec, &ctx(), &opts())
}

fn acc_indices(rec: &Recording) -> Vec<usize> {
    rec.channels
        .iter()
        .enumerate()
        .filter(|(_, c)| c.spec.kind == ChannelKind::Acceleration)
        .map(|(i, _)| i)
        .collect()
}

fn print_fit(what: &str, d: &Diagnosis) {
    let f = &d.verdict.fit;
    eprintln!(
        "{what}: explained {} p = {:.2e} statistic {:.1} (reference max {:.1}), levels outside {}; {}",
        f.explained,
        f.p_value,
        f.statistic,
        f.reference_max,
        f.level_excursions.len(),
        d.verdict.summary
    );
}

fn assert_not_explained(what: &str, d: &Diagnosis) {
    print_fit(what, d);
    let v = &d.verdict;
    assert!(!v.fit.explained, "{what}: {:?}", v.fit);
    assert_eq!(v.class, None, "{what}");
    assert_eq!(v.class_probability, None, "{what}: no probabilities");
    assert_eq!(v.bound, None, "{what}: no bound");
    assert!(v.possible_classes.is_empty(), "{what}");
    assert!(
        v.summary.starts_with("not explained by the model"),
        "{}",
        v.summary
    );
    assert!(
        !v.fit.likely_causes.is_empty(),
        "{what}: names likely causes"
    );
}

const BASE: &str = "moderate_2304rpm_76nm_dcf.wav";

#[test]
fn bundled_recordings_are_explained_by_the_model() -> Result<()> {
    for name in [
        BASE,
        "light_1311rpm_284nm_dcf.wav",
        "severe_3686rpm_96nm_dcf.wav",
    ] {
        let d = diagnosed(&bundled(name))?;
        print_fit(name, &d);
        assert!(d.verdict.fit.explained, "{name}: {:?}", d.verdict.fit);
        assert!(d.verdict.class_probability.is_some(), "{name}");
    }
    Ok(())
}

#[test]
fn a_sine_plus_noise_is_not_explained() -> Result<()> {
    // The case: a pure 345.6 Hz sine plus white noise on every accelerometer, with the
    // recording's own stepped torque and tacho.
    let mut rec = bundled(BASE);
    let fs = rec.sample_rate_hz;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let noise = Normal::new(0.0, 0.3).expect("normal");
    for i in acc_indices(&rec) {
        let c = &mut rec.channels[i];
        for (k, x) in c.samples.iter_mut().enumerate() {
            let t = k as f64 / fs;
            *x = (2.0 * std::f64::consts::PI * 345.6 * t).sin() + noise.sample(&mut rng);
        }
    }
    assert_not_explained("sine + noise", &diagnosed(&rec)?);
    Ok(())
}

#[test]
fn swapped_accelerometers_are_not_explained() -> Result<()> {
    let mut rec = bundled(BASE);
    let acc = acc_indices(&rec);
    let (a, b) = (acc[0], acc[1]);
    let sa = std::mem::take(&mut rec.channels[a].samples);
    let sb = std::mem::replace(&mut rec.channels[b].samples, sa);
    rec.channels[a].samples = sb;
    let d = diagnosed(&rec)?;
    assert_not_explained("acc channels 0 and 1 swapped", &d);
    let sw = d
        .verdict
        .fit
        .swapped_channels
        .as_ref()
        .expect("named as swapped");
    let (na, nb) = (&rec.channels[a].spec.name, &rec.channels[b].spec.name);
    assert!(
        sw.looks_like.contains(&(na.clone(), nb.clone()))
            && sw.looks_like.contains(&(nb.clone(), na.clone())),
        "{sw:?}"
    );
    Ok(())
}

#[test]
fn a_tenfold_sensitivity_error_is_not_explained() -> Result<()> {
    // A map that gives one accelerometer a sensitivity 10× too low reads it 10× too high; the
    // compared features are ratios and cannot see it, the level test does.
    let mut rec = bundled(BASE);
    let i = acc_indices(&rec)[1];
    for x in &mut rec.channels[i].samples {
        *x *= 10.0;
    }
    let d = diagnosed(&rec)?;
    assert_not_explained("acc_ring ×10", &d);
    let ch = &rec.channels[i].spec.name;
    assert!(
        d.verdict
            .fit
            .level_excursions
            .iter()
            .any(|e| &e.channel == ch),
        "{:?}",
        d.verdict.fit.level_excursions
    );
    assert!(
        d.verdict.fit.likely_causes[0].contains("sensitivity"),
        "{:?}",
        d.verdict.fit.likely_causes
    );
    Ok(())
}

/// The bundled model with other tooth counts, as another gear pair.
fn other_pair(z_pinion: u32, z_gear: u32) -> GearModel {
    let text = std::fs::read_to_string(root().join("models/hypoid-9x43.toml"))
        .expect("bundled model")
        .replace("z_pinion = 9 ", &format!("z_pinion = {z_pinion} "))
        .replace("z_gear = 43 ", &format!("z_gear = {z_gear} "))
        // Table 1's radii do not solve for the spiral angles of another tooth count: use them as
        // the rotation radii directly (the paper-literal option).
        .replace("radii = \"projected\"", "radii = \"pitch\"");
    match GearModel::from_toml_str(&text, &PathBuf::from("other-pair.toml")) {
        Ok(m) => m,
        Err(e) => panic!("other pair: {e}"),
    }
}

#[test]
fn another_gear_pair_is_an_error_naming_its_mesh_order() -> Result<()> {
    // A 23 × 67 pair on the same bench, against the 9 × 43 model: the recording meshes at order
    // 23, not at a multiple of 9 — a clear error, not a wear verdict.
    let ctx = ctx();
    let model = other_pair(23, 67);
    let cfg = SynthConfig {
        speed_rpm: 1311.0,
        torque_nm: 76.5,
        cycle: CycleKind::DriveCoastFloat,
        duration_s: 6.0,
        seed: 3,
        ..SynthConfig::default()
    };
    let level = ctx.wear.level(None, Some(0.1))?;
    let syn = synthesize(&model, &ctx.housing, Some(&level), &cfg)?;
    let m = measure(&syn.recording, &ctx.feature_options(), &ctx.config)?;
    let check = m.mesh_order.expect("a mesh-order check");
    eprintln!("23-tooth pair against the 9-tooth model: {check:?}");
    assert!(!check.matches, "{check:?}");
    assert_eq!(check.strongest_order % 23, 0, "{check:?}");
    match diagnose_measured(&syn.recording.source, &m, &ctx, &opts()) {
        Err(Error::Diagnose(DiagnoseError::NotDiagnosable { what, got, .. })) => {
            assert_eq!(what, "mesh order");
            let named = format!("order {} at", check.strongest_order);
            assert!(got.contains(&named), "{got}");
        }
        other => panic!(
            "expected a mesh-order error, got {:?}",
            other.map(|d| d.0.verdict)
        ),
    }
    // The bundled 9-tooth recordings mesh where the model does.
    let rec = bundled(BASE);
    let own = measure(&rec, &ctx.feature_options(), &ctx.config)?;
    assert!(
        own.mesh_order.is_some_and(|c| c.matches),
        "{:?}",
        own.mesh_order
    );
    Ok(())
}
