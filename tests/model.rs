//! The gear model: integrators against closed forms, Eq. 4 against an independent implementation,
//! and the physics the paper and DESIGN §6 state.

use axlediag::model::simulate;
use axlediag::model::{GearModel, OperatingPoint};

use crate::common;

/// Reads a reference CSV: rows of (t, x_rk4, xdot_rk4, force_rk4, x_dop853, xdot_dop853).
fn read_reference(path: &std::path::Path) -> Vec<[f64; 6]> {
    let text = std::fs::read_to_string(path).expect("reference file readable");
    text.lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|c| c.parse().expect("number")).collect();
            [v[0], v[1], v[2], v[3], v[4], v[5]]
        })
        .collect()
}

fn check_reference(file: &str, speed_rpm: f64, torque_nm: f64, backlash_mm: f64) {
    let Some(path) = common::shared(&format!("reference/{file}")) else {
        eprintln!("skipping: ../shared/reference/{file} not found");
        return;
    };
    let rows = read_reference(&path);
    let model = common::reference_model(backlash_mm);
    let op = OperatingPoint::constant(speed_rpm, torque_nm).unwrap();
    let duration = rows.last().unwrap()[0];
    let traj = simulate::simulate(&model, &op, duration, 1).unwrap();
    assert_eq!(traj.len(), rows.len(), "one row per 5 µs step");
    let p2p = |col: &dyn Fn(&[f64; 6]) -> f64| {
        let (lo, hi) = rows
            .iter()
            .map(col)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
        hi - lo
    };
    let x_pp = p2p(&|r| r[1]);
    let v_pp = p2p(&|r| r[2]);
    let f_pp = p2p(&|r| r[3]);
    let (mut ex, mut ev, mut ef, mut edx, mut edv) = (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for (i, r) in rows.iter().enumerate() {
        assert!((traj.t_s[i] - r[0]).abs() < 1e-12);
        ex = ex.max((traj.x_m[i] - r[1]).abs());
        ev = ev.max((traj.xdot_m_s[i] - r[2]).abs());
        ef = ef.max((traj.force_n[i] - r[3]).abs());
        edx = edx.max((traj.x_m[i] - r[4]).abs());
        edv = edv.max((traj.xdot_m_s[i] - r[5]).abs());
    }
    eprintln!(
        "{file}: vs RK4 x {:.2e}, xdot {:.2e}, F {:.2e}; vs DOP853 x {:.2e}, xdot {:.2e} (of p2p)",
        ex / x_pp,
        ev / v_pp,
        ef / f_pp,
        edx / x_pp,
        edv / v_pp
    );
    // Same RK4: round-off only (README: ≲ 1e-9 of peak-to-peak over 20 mesh periods).
    assert!(ex / x_pp < 1e-9, "x vs RK4 reference: {}", ex / x_pp);
    assert!(ev / v_pp < 1e-8, "xdot vs RK4 reference: {}", ev / v_pp);
    assert!(
        ef / f_pp < 1e-8,
        "force vs RK4 reference (printed to 10 digits): {}",
        ef / f_pp
    );
    // Tight DOP853: RK4 truncation error, about 2.4e-7 of p2p (README); allow 4x.
    assert!(edx / x_pp < 1e-6, "x vs DOP853 reference: {}", edx / x_pp);
}

#[test]
fn eq4_reproduces_independent_rk4_in_contact_case() {
    check_reference("eq4-sine-1311rpm-284Nm-b0.1mm.csv", 1311.0, 284.0, 0.1);
}

#[test]
fn eq4_reproduces_independent_rk4_with_back_flank_impacts() {
    check_reference("eq4-sine-2304rpm-76.5Nm-b0.01mm.csv", 2304.0, 76.5, 0.01);
}

#[test]
fn bundled_model_has_design_radii_and_mass() {
    let m: GearModel = common::paper_model();
    // DESIGN §6: λp = 13.029 mm, λg = 62.248 mm, ratio 4.7778, me = 1.540 kg, fn = 1814 Hz.
    assert!(
        (m.lambda_p_m * 1e3 - 13.029).abs() < 0.0015,
        "λp = {}",
        m.lambda_p_m
    );
    assert!(
        (m.lambda_g_m * 1e3 - 62.248).abs() < 0.0015,
        "λg = {}",
        m.lambda_g_m
    );
    assert!((m.lambda_g_m / m.lambda_p_m - 43.0 / 9.0).abs() < 1e-12);
    assert!((m.equivalent_mass_kg() - 1.540).abs() < 0.0005);
    assert!((m.mesh_natural_hz() - 1814.0).abs() < 0.5);
    assert!((m.spiral_pinion_rad.unwrap().to_degrees() - 48.25).abs() < 0.005);
    assert!((m.spiral_gear_rad.unwrap().to_degrees() - 23.77).abs() < 0.01);
}
