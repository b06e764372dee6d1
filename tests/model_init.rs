//! `model init`: a model file for any hypoid pair. The paper's geometry gives back the bundled
//! model's mesh quantities; another pair loads, meshes at its own tooth count and simulates; the
//! command writes, refuses to overwrite and names a bad flag.

use std::path::Path;

use axlediag::dsp::{SpectrumOptions, amplitude_spectrum};
use axlediag::model::{Existing, GearModel, ModelInit, OperatingPoint, Origin, simulate};

use crate::common::{self, axlediag, text};

type TestResult = Result<(), Box<dyn std::error::Error>>;

/// `a` and `b` agree to `rel` of `b`.
fn close(what: &str, a: f64, b: f64, rel: f64) {
    assert!(
        (a - b).abs() <= rel * b.abs(),
        "{what}: {a} against {b} (relative {:.2e})",
        (a - b).abs() / b.abs()
    );
}

/// λp, λg, me and the mesh natural frequency of `m` equal those of the bundled model to 1e-9.
fn assert_mesh_quantities_of_bundled(m: &GearModel) {
    let paper = common::paper_model();
    close("λp", m.lambda_p_m(), paper.lambda_p_m(), 1e-9);
    close("λg", m.lambda_g_m(), paper.lambda_g_m(), 1e-9);
    close(
        "me",
        m.equivalent_mass_kg(),
        paper.equivalent_mass_kg(),
        1e-9,
    );
    close(
        "mesh natural frequency",
        m.mesh_natural_hz(),
        paper.mesh_natural_hz(),
        1e-9,
    );
}

#[test]
fn table1_geometry_gives_the_bundled_models_mesh_quantities() -> TestResult {
    // The geometry and inertias as models/hypoid-9x43.toml states them (Table 1).
    let text = std::fs::read_to_string(common::root().join("models/hypoid-9x43.toml"))?;
    let file: toml::Table = toml::from_str(&text)?;
    let num = |section: &str, key: &str| -> f64 {
        file[section][key]
            .as_float()
            .unwrap_or_else(|| panic!("{section}.{key} is a float"))
    };
    let init = ModelInit {
        pitch_radius_pinion_mm: Some(num("geometry", "pitch_radius_pinion_mm")),
        pitch_radius_gear_mm: Some(num("geometry", "pitch_radius_gear_mm")),
        offset_mm: Some(num("geometry", "offset_mm")),
        face_width_gear_mm: Some(num("geometry", "face_width_gear_mm")),
        module_mm: Some(num("geometry", "module_mm")),
        shaft_angle_deg: Some(num("geometry", "shaft_angle_deg")),
        normal_pressure_angle_deg: Some(num("geometry", "normal_pressure_angle_deg")),
        j_pinion_kg_m2: Some(num("inertia", "j_pinion_kg_m2")),
        j_gear_kg_m2: Some(num("inertia", "j_gear_kg_m2")),
        ..ModelInit::new(9, 43)
    };
    let m = GearModel::from_toml_str(&init.toml()?, Path::new("<init>"))?;
    assert_mesh_quantities_of_bundled(&m);
    // k0 is the ISO 6336-1 estimate, not copied: 20 N/(mm·µm) × 26 mm × (λp/r1)² = 2.04e8 → 2.0e8.
    assert_eq!(m.stiffness().k0_n_per_m, 2.0e8);
    let values = init.values()?;
    assert_eq!(values.pitch_radius_pinion_mm.origin, Origin::Given);
    assert!(matches!(values.k0_n_per_m.origin, Origin::Default(_)));
    Ok(())
}

#[test]
fn table1_teeth_alone_default_to_table1_geometry() -> TestResult {
    // Every default is scaled from Table 1, so Table 1's teeth alone give its pair back.
    let init = ModelInit::new(9, 43);
    let m = GearModel::from_toml_str(&init.toml()?, Path::new("<init>"))?;
    assert_mesh_quantities_of_bundled(&m);
    let v = init.values()?;
    assert_eq!(v.pitch_radius_pinion_mm.value, 20.823, "derived from β1");
    assert!(matches!(
        v.pitch_radius_pinion_mm.origin,
        Origin::Derived(_)
    ));
    assert_eq!(v.face_width_gear_mm.value, 26.0);
    Ok(())
}

#[test]
fn pair_23x67_loads_back_meshes_at_23_per_rev_and_simulates() -> TestResult {
    let dir = tempfile::tempdir()?;
    let path = dir.path().join("my-axle.toml");
    let (values, written) = ModelInit::new(23, 67).write(&path, Existing::Keep)?;
    let m = GearModel::load(&path)?;
    assert_eq!(m, written);
    assert_eq!((m.z_pinion(), m.z_gear()), (23, 67));
    assert_eq!(m.name(), "hypoid-23x67");
    close("λg/λp", m.lambda_g_m() / m.lambda_p_m(), 67.0 / 23.0, 1e-12);
    assert!(matches!(
        values.pitch_radius_gear_mm.origin,
        Origin::Default(_)
    ));

    // A short run: the mesh force's lines sit at multiples of 23 × rpm / 60 (the strongest, at
    // 1500 rpm the 3rd harmonic next to the 1497 Hz mesh resonance), the fundamental strongest
    // around it. With 9 teeth they would be multiples of 225 Hz, and 575 Hz is none.
    let speed_rpm = 1500.0;
    let op = OperatingPoint::constant(speed_rpm, 200.0)?;
    let traj = simulate::simulate(&m, &op, 0.3, 1)?;
    let settled = traj.force_n.len() / 3;
    let s = amplitude_spectrum(
        &traj.force_n[settled..],
        traj.sample_rate_hz,
        SpectrumOptions::default(),
    )?;
    let strongest_in = |lo_hz: f64, hi_hz: f64| {
        s.freq_hz
            .iter()
            .zip(&s.amplitude)
            .filter(|(f, _)| (lo_hz..hi_hz).contains(*f))
            .fold(
                (0.0, 0.0),
                |best, (&f, &a)| if a > best.1 { (f, a) } else { best },
            )
            .0
    };
    let mesh_hz = 23.0 * speed_rpm / 60.0;
    let bin_hz = s.resolution_hz();
    let fundamental_hz = strongest_in(0.5 * mesh_hz, 1.5 * mesh_hz);
    assert!(
        (fundamental_hz - mesh_hz).abs() <= bin_hz,
        "strongest line near the mesh {fundamental_hz} Hz, mesh {mesh_hz} Hz (bin {bin_hz} Hz)"
    );
    let peak_hz = strongest_in(50.0, 20_000.0);
    let harmonic = (peak_hz / mesh_hz).round();
    assert!(
        harmonic >= 1.0 && (peak_hz - harmonic * mesh_hz).abs() <= bin_hz,
        "strongest line {peak_hz} Hz is no multiple of the mesh {mesh_hz} Hz"
    );
    Ok(())
}

#[test]
fn bad_values_name_the_field_value_and_range() {
    let bad = [
        ("z_pinion", ModelInit::new(2, 43)),
        ("z_gear", ModelInit::new(9, 5)),
        (
            "offset_mm",
            ModelInit {
                offset_mm: Some(f64::NAN),
                ..ModelInit::new(9, 43)
            },
        ),
        (
            "pitch_radius_pinion_mm",
            ModelInit {
                pitch_radius_pinion_mm: Some(80.0),
                ..ModelInit::new(9, 43)
            },
        ),
        (
            "face_width_gear_mm",
            ModelInit {
                face_width_gear_mm: Some(-26.0),
                ..ModelInit::new(9, 43)
            },
        ),
        (
            "ring_gear_diameter_mm",
            ModelInit {
                ring_gear_diameter_mm: Some(f64::INFINITY),
                ..ModelInit::new(9, 43)
            },
        ),
    ];
    for (field, init) in bad {
        match init.values() {
            Err(axlediag::Error::InvalidArgument { name, allowed, .. }) => {
                assert_eq!(name, field);
                assert!(allowed.contains(field), "{field}: {allowed}");
            }
            other => panic!("{field}: expected InvalidArgument, got {other:?}"),
        }
    }
}

#[test]
fn cli_model_init_writes_refuses_to_overwrite_and_names_bad_teeth() -> TestResult {
    let dir = tempfile::tempdir()?;
    let args = [
        "model",
        "init",
        "--pinion-teeth",
        "23",
        "--gear-teeth",
        "67",
        "--offset-mm",
        "35",
        "--out",
        "my-axle.toml",
    ];
    let o = axlediag(&args, dir.path());
    assert!(o.status.success(), "{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("383.33 Hz per 1000 rpm"), "{out}");
    assert!(out.contains("mesh natural frequency"), "{out}");
    let path = dir.path().join("my-axle.toml");
    let first = std::fs::read_to_string(&path)?;
    assert!(first.contains("offset_mm = 35.0                  # given: E"));
    assert!(first.contains("axlediag identify calibration.wav"));
    assert_eq!(GearModel::load(&path)?.z_pinion(), 23);

    let o = axlediag(&args, dir.path());
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("my-axle.toml exists; --force replaces it"));
    let mut forced = args.to_vec();
    forced[7] = "40";
    forced.push("--force");
    let o = axlediag(&forced, dir.path());
    assert!(o.status.success(), "{}", text(&o));
    assert!(std::fs::read_to_string(&path)?.contains("offset_mm = 40.0"));

    let o = axlediag(
        &[
            "model",
            "init",
            "--pinion-teeth",
            "2",
            "--gear-teeth",
            "67",
            "--out",
            "bad.toml",
        ],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("invalid --pinion-teeth = 2: expected 3 ≤ --pinion-teeth ≤ 200 teeth"),
        "{}",
        text(&o)
    );
    assert!(!dir.path().join("bad.toml").exists());

    // A pair whose derived inertia the model refuses (r2 = 5 mm: Jg < 1e-7 kg·m²) leaves no file.
    let o = axlediag(
        &[
            "model",
            "init",
            "--pinion-teeth",
            "9",
            "--gear-teeth",
            "43",
            "--pitch-radius-gear-mm",
            "5",
            "--out",
            "tiny.toml",
        ],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains(
            "--j-pinion-kg-m2 was not given and its default is outside the model's range"
        ),
        "{}",
        text(&o)
    );
    assert!(!dir.path().join("tiny.toml").exists());
    Ok(())
}
