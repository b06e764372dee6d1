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
    let Some(path) = common::reference_file(file) else {
        eprintln!("skipping: reference trajectory {file} not found (set AXLEDIAG_REFERENCE)");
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
        (m.lambda_p_m() * 1e3 - 13.029).abs() < 0.0015,
        "λp = {}",
        m.lambda_p_m()
    );
    assert!(
        (m.lambda_g_m() * 1e3 - 62.248).abs() < 0.0015,
        "λg = {}",
        m.lambda_g_m()
    );
    assert!((m.lambda_g_m() / m.lambda_p_m() - 43.0 / 9.0).abs() < 1e-12);
    assert!((m.equivalent_mass_kg() - 1.540).abs() < 0.0005);
    assert!((m.mesh_natural_hz() - 1814.0).abs() < 0.5);
    assert!((m.spiral_pinion_rad().unwrap().to_degrees() - 48.25).abs() < 0.005);
    assert!((m.spiral_gear_rad().unwrap().to_degrees() - 23.77).abs() < 0.01);
}

mod closed_forms {
    use axlediag::model::integrate::{self, ForcedSystem};
    use axlediag::model::params::Integrator;
    use nalgebra::Vector2;

    /// ẍ + ω² x = 0.
    struct Oscillator {
        omega: f64,
    }

    impl ForcedSystem<2> for Oscillator {
        type Exc = ();
        fn excitation(&self, _t: f64) {}
        fn rhs(&self, y: &Vector2<f64>, _e: &()) -> Vector2<f64> {
            Vector2::new(y[1], -self.omega * self.omega * y[0])
        }
    }

    fn error_at_1s(method: Integrator, h: f64) -> f64 {
        let sys = Oscillator {
            omega: 2.0 * std::f64::consts::PI * 5.0,
        };
        let n = (1.0 / h).round() as usize;
        let y = integrate::integrate(
            method,
            &sys,
            0.0,
            Vector2::new(1.0, 0.0),
            h,
            n,
            |_, _, _, _| true,
        );
        let t = n as f64 * h;
        ((y[0] - (sys.omega * t).cos()).powi(2)
            + (y[1] / sys.omega + (sys.omega * t).sin()).powi(2))
        .sqrt()
    }

    #[test]
    fn rk4_error_falls_16x_when_step_halves() {
        let (e1, e2) = (
            error_at_1s(Integrator::Rk4, 2e-3),
            error_at_1s(Integrator::Rk4, 1e-3),
        );
        let ratio = e1 / e2;
        eprintln!("RK4 error {e1:.3e} → {e2:.3e}, ratio {ratio:.2}");
        assert!((14.0..18.0).contains(&ratio), "ratio {ratio}");
    }

    #[test]
    fn gill_error_falls_16x_when_step_halves() {
        let (e1, e2) = (
            error_at_1s(Integrator::Gill, 2e-3),
            error_at_1s(Integrator::Gill, 1e-3),
        );
        let ratio = e1 / e2;
        assert!((14.0..18.0).contains(&ratio), "ratio {ratio}");
        // Same order, same stability polynomial on a linear problem: errors agree closely.
        let r = error_at_1s(Integrator::Rk4, 1e-3);
        assert!((e2 / r - 1.0).abs() < 0.05, "gill {e2:e} vs rk4 {r:e}");
    }

    #[test]
    fn rk4_stability_limit_is_2_sqrt2_over_omega_undamped() {
        let w = 1234.5;
        let h = integrate::rk4_max_stable_step(w, 0.0);
        assert!((h * w - 8f64.sqrt()).abs() < 1e-9, "h ω = {}", h * w);
        // Damping widens it (the region bulges left of the imaginary axis).
        assert!(integrate::rk4_max_stable_step(w, 0.05) > h);
    }
}

mod physics {
    use axlediag::model::integrate;
    use axlediag::model::params::{
        Damping, ErrorProfile, GearModel, ShaftTerms, Stiffness, StiffnessForm,
    };
    use axlediag::model::simulate::{self, PairSystem};
    use axlediag::model::{OperatingPoint, chaos};
    use nalgebra::Vector4;
    use std::f64::consts::PI;

    use crate::common;

    /// The bundled model with constant stiffness and one error harmonic.
    fn linear_model(backlash_mm: f64, zeta: f64, error_um: f64) -> GearModel {
        let m = common::paper_model()
            .with_backlash_m(backlash_mm * 1e-3)
            .unwrap();
        let stiffness = Stiffness {
            form: StiffnessForm::Sine,
            sine_alpha: 0.0,
            ..*m.stiffness()
        };
        let damping = Damping {
            zeta,
            ..*m.damping()
        };
        let error = ErrorProfile {
            amplitudes_m: vec![error_um * 1e-6],
            phases_rad: vec![0.0],
            ..m.error().clone()
        };
        m.with_dynamics(stiffness, damping, *m.shaft_terms(), m.step_s())
            .unwrap()
            .with_error(error)
            .unwrap()
    }

    #[test]
    fn linear_forced_response_matches_closed_form_amplitude_and_phase() {
        // b = 0, constant k0: me ẍ + c ẋ + k0 x = Fm − me ë with e = a cos ωt.
        let m = linear_model(0.0, 0.05, 10.0);
        let op = OperatingPoint::constant(1311.0, 284.0).unwrap();
        let traj = simulate::simulate(&m, &op, 0.3, 1).unwrap();
        let w = 9.0 * op.pinion_rad_s();
        let (me, k, c, a) = (
            m.equivalent_mass_kg(),
            m.stiffness().k0_n_per_m,
            m.damping_n_s_per_m(),
            10e-6,
        );
        let den = ((k - me * w * w).powi(2) + (c * w).powi(2)).sqrt();
        let amp = me * w * w * a / den;
        let phase = -(c * w).atan2(k - me * w * w);
        // Least-squares fit x ≈ c0 + A cos ωt + B sin ωt over the last 40 forcing periods.
        let period = 2.0 * PI / w;
        let t0 = 0.3 - 40.0 * period;
        let mut ata = nalgebra::Matrix3::<f64>::zeros();
        let mut atb = nalgebra::Vector3::<f64>::zeros();
        for i in 0..traj.len() {
            let t = traj.t_s[i];
            if t >= t0 {
                let r = nalgebra::Vector3::new(1.0, (w * t).cos(), (w * t).sin());
                ata += r * r.transpose();
                atb += r * traj.x_m[i];
            }
        }
        let sol = ata.lu().solve(&atb).unwrap();
        let (s0, ac, as_) = (sol[0], sol[1], sol[2]);
        let got_amp = (ac * ac + as_ * as_).sqrt();
        let got_phase = (-as_).atan2(ac);
        let fm = 284.0 / m.lambda_p_m();
        eprintln!("amplitude {got_amp:.6e} vs {amp:.6e}, phase {got_phase:.6} vs {phase:.6}");
        // RK4 at 5 µs resolves the forced line to far better than these tolerances.
        assert!(
            (got_amp / amp - 1.0).abs() < 1e-6,
            "amplitude {got_amp} vs {amp}"
        );
        assert!(
            (got_phase - phase).abs() < 1e-6,
            "phase {got_phase} vs {phase}"
        );
        assert!((s0 / (fm / k) - 1.0).abs() < 1e-9, "static deflection");
    }

    #[test]
    fn undamped_unforced_pair_conserves_energy_across_the_dead_zone() {
        let m = linear_model(0.1, 0.0, 0.0);
        let op = OperatingPoint::constant(1311.0, 0.0).unwrap();
        let sys = PairSystem::new(&m, &op);
        // Start 0.15 mm into the drive flank: the teeth fly across the 0.1 mm gap and back.
        let x0 = 0.05e-3 + 0.15e-3;
        let y0 = Vector4::new(
            x0 / m.lambda_p_m(),
            100.0,
            0.0,
            100.0 * m.lambda_p_m() / m.lambda_g_m(),
        );
        let energy = |y: &Vector4<f64>| {
            let x = m.lambda_p_m() * y[0] - m.lambda_g_m() * y[2];
            let f = sys.mesh.dead_zone(x);
            0.5 * m.j_p_kg_m2() * y[1] * y[1]
                + 0.5 * m.j_g_kg_m2() * y[3] * y[3]
                + 0.5 * m.stiffness().k0_n_per_m * f * f
        };
        let e0 = energy(&y0);
        let mut worst: f64 = 0.0;
        let mut back = false;
        integrate::integrate(
            m.integrator(),
            &sys,
            0.0,
            y0,
            1e-6,
            200_000,
            |_, _, y, _| {
                worst = worst.max((energy(y) / e0 - 1.0).abs());
                back |= m.lambda_p_m() * y[0] - m.lambda_g_m() * y[2] < -0.05e-3;
                true
            },
        );
        eprintln!("energy drift over 0.2 s: {worst:.2e}");
        assert!(back, "the motion must reach the back flank");
        // RK4 drops to order ~1.5 across the kinks; 1 µs steps keep the drift near 1e-5.
        assert!(worst < 2e-5, "energy drift {worst}");
    }

    #[test]
    fn four_state_and_reduced_forms_agree_on_x() {
        // An impacting case: separation and back-flank hits.
        let m = common::paper_model().with_backlash_m(0.01e-3).unwrap();
        let op = OperatingPoint::constant(2304.0, 76.5).unwrap();
        let traj = simulate::simulate(&m, &op, 0.2, 1).unwrap();
        let mut xs = Vec::new();
        simulate::run_reduced_with(&m, &op, 0.2, |_, y, _| xs.push(y[0])).unwrap();
        let pp = traj.x_m.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b))
            - traj.x_m.iter().fold(f64::INFINITY, |a, &b| a.min(b));
        let worst = traj
            .x_m
            .iter()
            .zip(&xs)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        eprintln!("4-state vs reduced: {:.2e} of p2p", worst / pp);
        assert_eq!(xs.len(), traj.len());
        // The 4-state form carries x as a difference of two large angles (round-off ~1e-16 × λθ
        // ≈ 1e-16 m per step), and the impacts amplify it: 1.5e-6 of p2p seen over 0.2 s.
        assert!(worst / pp < 1e-5, "{}", worst / pp);
    }

    fn spectrum_peak_hz(traj: &simulate::Trajectory, from_s: f64) -> f64 {
        use axlediag::dsp::spectrum::{SpectrumOptions, amplitude_spectrum};
        let i0 = traj.t_s.iter().position(|&t| t >= from_s).unwrap();
        let s = amplitude_spectrum(
            &traj.xdot_m_s[i0..],
            traj.sample_rate_hz,
            SpectrumOptions::default(),
        )
        .unwrap();
        let (i, _) = s
            .amplitude
            .iter()
            .enumerate()
            .skip(1)
            .fold(
                (0, 0.0),
                |(bi, ba), (i, &a)| if a > ba { (i, a) } else { (bi, ba) },
            );
        s.freq_hz[i]
    }

    #[test]
    fn dominant_line_of_xdot_sits_at_teeth_times_shaft_hz() {
        // The reference configuration (sine stiffness, e_n = 24/n µm, n ≤ 4) at 1311 rpm.
        let m = common::reference_model(0.1);
        let op = OperatingPoint::constant(1311.0, 284.0).unwrap();
        let traj = simulate::simulate(&m, &op, 1.0, 1).unwrap();
        let f = spectrum_peak_hz(&traj, 0.5);
        let fm = 9.0 * 1311.0 / 60.0;
        assert!(
            (f - fm).abs() <= 2.0,
            "dominant {f} Hz vs Z1 n/60 = {fm} Hz (resolution 2 Hz)"
        );
    }

    #[test]
    fn every_line_of_the_bundled_model_sits_on_a_mesh_harmonic() {
        let m = common::paper_model();
        let op = OperatingPoint::constant(1311.0, 284.0).unwrap();
        let traj = simulate::simulate(&m, &op, 1.0, 1).unwrap();
        let f = spectrum_peak_hz(&traj, 0.5);
        let fm = 9.0 * 1311.0 / 60.0;
        let h = (f / fm).round();
        assert!(
            h >= 1.0 && (f - h * fm).abs() <= 2.0,
            "dominant {f} Hz is not a multiple of {fm} Hz"
        );
    }

    #[test]
    fn at_1311_rpm_284_nm_the_regime_is_period_1_and_backlash_changes_nothing() {
        let op = OperatingPoint::constant(1311.0, 284.0).unwrap();
        let mut runs = Vec::new();
        for b in [0.01, 0.1, 1.0] {
            let m = common::paper_model().with_backlash_m(b * 1e-3).unwrap();
            let d = chaos::analyse(
                &m,
                &op,
                1.0,
                &chaos::AnalysisOptions {
                    transient_s: 0.5,
                    lyapunov: false,
                },
            )
            .unwrap();
            assert_eq!(d.regime, chaos::Regime::Periodic { n: 1 }, "b = {b} mm");
            assert_eq!(
                d.separated_fraction, 0.0,
                "b = {b} mm: the teeth never separate"
            );
            let traj = simulate::simulate(&m, &op, 0.2, 1).unwrap();
            runs.push((b, traj));
        }
        let (b0, ref t0) = runs[0];
        for (b, t) in &runs[1..] {
            // x − b/2 is the same signal: the equation does not contain b while in contact.
            let worst = t0
                .x_m
                .iter()
                .zip(&t.x_m)
                .map(|(x0, x1)| ((x1 - b * 0.5e-3) - (x0 - b0 * 0.5e-3)).abs())
                .fold(0.0, f64::max);
            let worst_v = t0
                .xdot_m_s
                .iter()
                .zip(&t.xdot_m_s)
                .map(|(a, c)| (a - c).abs())
                .fold(0.0, f64::max);
            assert!(
                worst < 1e-12 && worst_v < 1e-9,
                "b = {b}: Δ(x − b/2) = {worst:e} m, Δẋ = {worst_v:e} m/s"
            );
        }
    }

    #[test]
    fn shaft_order_terms_strobe_once_per_pinion_revolution() {
        let base = common::paper_model();
        let m = base
            .with_shaft_terms(ShaftTerms {
                runout_m: [5e-6, 2e-6],
                stiffness_mod_gamma: 0.05,
                ..*base.shaft_terms()
            })
            .unwrap();
        let op = OperatingPoint::constant(1311.0, 284.0).unwrap();
        let d = chaos::analyse(
            &m,
            &op,
            2.0,
            &chaos::AnalysisOptions {
                transient_s: 1.0,
                lyapunov: false,
            },
        )
        .unwrap();
        assert!(
            (d.forcing_period_s - 60.0 / 1311.0).abs() < 1e-12,
            "strobe at the pinion revolution"
        );
        assert_eq!(d.regime, chaos::Regime::Periodic { n: 1 });
        // Strobed per mesh period instead, the run-out would move x from one strobe to the next:
        // that is why the section must wait a whole revolution.
        let traj = simulate::simulate(&m, &op, 1.0, 1).unwrap();
        let per_mesh = {
            let mm = m.with_shaft_terms(ShaftTerms::default()).unwrap();
            let mesh = axlediag::model::Mesh::new(&mm, &op);
            mesh.forcing_period_s()
        };
        assert!((per_mesh - 60.0 / 1311.0 / 9.0).abs() < 1e-12);
        let xs: Vec<f64> = (0..9)
            .map(|k| {
                let t = 0.9 + k as f64 * per_mesh;
                let i = (t * traj.sample_rate_hz).round() as usize;
                traj.x_m[i]
            })
            .collect();
        let spread = xs.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b))
            - xs.iter().fold(f64::INFINITY, |a, &b| a.min(b));
        assert!(
            spread > 0.5e-6,
            "run-out modulates x from one mesh period to the next: {spread:e} m"
        );
    }

    #[test]
    fn with_torque_reversal_at_2304_rpm_backlash_changes_the_response() {
        use axlediag::model::schedule::{CycleKind, TorqueSchedule};
        let op = OperatingPoint::new(
            2304.0,
            TorqueSchedule::named(CycleKind::DriveCoast, 76.5, 0.6),
        )
        .unwrap();
        let peak = |b: f64| {
            let m = common::paper_model().with_backlash_m(b * 1e-3).unwrap();
            let t = simulate::simulate(&m, &op, 0.6, 1).unwrap();
            // The reversal ramp is centred on 0.3 s; look at 0.2–0.5 s.
            let back = t
                .contact
                .iter()
                .zip(&t.t_s)
                .filter(|(c, s)| **s > 0.45 && **c == axlediag::model::Contact::Back)
                .count();
            let pk = t
                .xdot_m_s
                .iter()
                .zip(&t.t_s)
                .filter(|(_, s)| **s > 0.2 && **s < 0.5)
                .map(|(v, _)| v.abs())
                .fold(0.0, f64::max);
            (pk, back)
        };
        let (p_small, back_small) = peak(0.01);
        let (p_large, back_large) = peak(1.0);
        eprintln!(
            "peak ẋ across the reversal: b = 0.01 mm {p_small:.4} m/s, b = 1.0 mm {p_large:.4} m/s"
        );
        assert!(
            back_small > 0 && back_large > 0,
            "coast phase rides the back flank"
        );
        assert!(
            (p_large / p_small - 1.0).abs() > 0.05,
            "backlash must matter across a reversal"
        );
    }

    /// DESIGN §7: once the backlash exceeds what the teeth swing through, it shows only while they
    /// cross it. Between moderate (0.15 mm) and severe (0.6 mm) the steady drive and coast
    /// responses are the same; what differs is the flight from the drive flank to the back flank
    /// at the reversal: a few ms, growing about as √b (a flight from rest under a force ramp
    /// against the damping takes t ≈ √(2 c b / F′)). Measured (RK4, 5 µs, 0.1 s ramp): 1.8, 2.0,
    /// 3.1, 4.0, 4.9, 6.4 ms at b = 0.1, 0.15, 0.22, 0.4, 0.6, 1.0 mm — one event of a few ms per
    /// reversal, and its length also depends on where in its mesh-period bounce the flight starts.
    #[test]
    fn moderate_and_severe_backlash_differ_only_in_the_flight_across_the_gap() {
        use axlediag::model::Contact;
        use axlediag::model::schedule::{CycleKind, TorqueSchedule};
        let op = OperatingPoint::new(
            2304.0,
            TorqueSchedule::named(CycleKind::DriveCoast, 76.5, 1.2),
        )
        .unwrap();
        let run = |b: f64| {
            let m = common::paper_model().with_backlash_m(b * 1e-3).unwrap();
            simulate::simulate(&m, &op, 1.2, 1).unwrap()
        };
        let rms_over = |t: &simulate::Trajectory, a: f64, b: f64| {
            let v: Vec<f64> = t
                .force_n
                .iter()
                .zip(&t.t_s)
                .filter(|(_, s)| **s >= a && **s < b)
                .map(|(f, _)| *f)
                .collect();
            let m = v.iter().sum::<f64>() / v.len() as f64;
            (v.iter().map(|f| (f - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
        };
        // Flight: from the last drive-flank contact to the first back-flank contact after the
        // start-up (the model starts from static equilibrium; the ramp starts at 0.25 s), s.
        let flight = |t: &simulate::Trajectory| {
            let first_back = (0..t.t_s.len())
                .find(|&i| t.t_s[i] > 0.2 && t.contact[i] == Contact::Back)
                .unwrap();
            let last_drive = t.contact[..first_back]
                .iter()
                .rposition(|c| *c == Contact::Drive)
                .unwrap();
            t.t_s[first_back] - t.t_s[last_drive]
        };
        let (moderate, severe) = (run(0.15), run(0.6));
        for (a, b, phase) in [(0.1, 0.2, "drive"), (0.45, 0.6, "coast")] {
            let (fm, fs) = (rms_over(&moderate, a, b), rms_over(&severe, a, b));
            assert!(
                (fs / fm - 1.0).abs() < 0.01,
                "steady {phase}: dynamic force RMS {fm:.1} N (0.15 mm) vs {fs:.1} N (0.6 mm)"
            );
        }
        let (tm, ts) = (flight(&moderate), flight(&severe));
        eprintln!(
            "flight across the gap: 0.15 mm {:.2} ms, 0.6 mm {:.2} ms",
            tm * 1e3,
            ts * 1e3
        );
        assert!(tm > 1e-3 && ts < 10e-3, "flights {tm} s, {ts} s");
        assert!(
            ts / tm > 1.5 && ts / tm < 3.0,
            "flight ratio {} (√4 = 2)",
            ts / tm
        );
        // Longer with every step of the gap across the moderate and severe classes.
        let flights: Vec<f64> = [0.1, 0.22, 0.4, 1.0].map(|b| flight(&run(b))).to_vec();
        assert!(flights.windows(2).all(|w| w[1] > w[0]), "{flights:?}");
    }
}

mod validation {
    use axlediag::error::ModelError;
    use std::path::Path;

    use axlediag::Error;
    use axlediag::model::GearModel;
    use axlediag::model::schedule::{CycleKind, TorqueSchedule};

    fn bundled_text() -> String {
        std::fs::read_to_string(crate::common::root().join("models/hypoid-9x43.toml")).unwrap()
    }

    #[test]
    fn negative_inertia_is_rejected_with_key_value_and_range() {
        let text = bundled_text().replace("j_pinion_kg_m2 = 0.0005", "j_pinion_kg_m2 = -0.0005");
        let e = GearModel::from_toml_str(&text, Path::new("bad.toml")).unwrap_err();
        assert!(
            matches!(e, Error::Model(ModelError::ModelParam { ref key, .. }) if key == "inertia.j_pinion_kg_m2"),
            "{e}"
        );
        let msg = e.to_string();
        assert!(
            msg.contains("bad.toml") && msg.contains("-0.0005") && msg.contains("kg·m²"),
            "{msg}"
        );
    }

    #[test]
    fn zero_stiffness_is_rejected() {
        let text = bundled_text().replace("k0_n_per_m = 2.0e8", "k0_n_per_m = 0.0");
        let e = GearModel::from_toml_str(&text, Path::new("bad.toml")).unwrap_err();
        assert!(
            matches!(e, Error::Model(ModelError::ModelParam { ref key, .. }) if key == "mesh.k0_n_per_m"),
            "{e}"
        );
    }

    #[test]
    fn unknown_key_is_a_syntax_error_naming_it() {
        let text = bundled_text().replace("zeta = 0.05", "zeta = 0.05\nzetta = 0.1");
        let e = GearModel::from_toml_str(&text, Path::new("bad.toml")).unwrap_err();
        assert!(
            matches!(e, Error::Model(ModelError::ModelSyntax { .. }))
                && e.to_string().contains("zetta"),
            "{e}"
        );
    }

    #[test]
    fn rk4_unstable_step_is_rejected_with_the_stable_limit() {
        let text = bundled_text().replace("step_us = 5.0", "step_us = 300.0");
        let e = GearModel::from_toml_str(&text, Path::new("bad.toml")).unwrap_err();
        match e {
            Error::Model(ModelError::UnstableStep {
                step_us,
                max_stable_us,
                ..
            }) => {
                assert_eq!(step_us, 300.0);
                // 2√2 / ω at peak stiffness 1.25 k0: ≈ 198 µs with ζ = 0.05.
                assert!((150.0..250.0).contains(&max_stable_us), "{max_stable_us}");
            }
            other => panic!("expected UnstableStep, got {other}"),
        }
    }

    #[test]
    fn drive_coast_float_cycle_has_its_levels_and_smooth_ramps() {
        let s = TorqueSchedule::named(CycleKind::DriveCoastFloat, 100.0, 3.0);
        assert_eq!(s.torque_nm(0.0), 100.0);
        assert_eq!(s.torque_nm(0.5), 100.0);
        assert!((s.torque_nm(1.5) + 40.0).abs() < 1e-12);
        assert!(s.torque_nm(2.5).abs() < 1e-12);
        assert_eq!(s.torque_nm(10.0), s.torque_nm(2.9), "the last phase holds");
        // Continuity: no jump larger than the ramp slope allows over 1 µs.
        let mut worst: f64 = 0.0;
        for i in 0..3_000_000 {
            let t = i as f64 * 1e-6;
            worst = worst.max((s.torque_nm(t + 1e-6) - s.torque_nm(t)).abs());
        }
        assert!(
            worst < 140.0 * std::f64::consts::PI / 2.0 / 0.1 * 1e-6 * 1.01,
            "largest 1 µs step {worst} N·m"
        );
    }

    #[test]
    fn anti_alias_filter_meets_its_band_edges() {
        use axlediag::dsp::resample::AntiAliasFir;
        let fir = AntiAliasFir::for_factor(50);
        let fs_out = 4000.0;
        let fs_in = 200_000.0;
        for f in [10.0, 500.0, 1000.0, 1500.0, 1800.0] {
            let g = fir.gain_at(f / fs_in);
            assert!((20.0 * g.log10()).abs() < 0.01, "passband {f} Hz: {g}");
        }
        for f in [0.55 * fs_out, 3000.0, 4000.0, 10_000.0, 50_000.0] {
            let g = fir.gain_at(f / fs_in);
            assert!(
                20.0 * g.log10() < -85.0,
                "stopband {f} Hz: {} dB",
                20.0 * g.log10()
            );
        }
    }
}

#[test]
fn a_streamed_run_hands_on_the_rows_of_the_run_in_memory_bit_for_bit() -> axlediag::Result<()> {
    use axlediag::model::chaos::descriptors_of;
    use axlediag::model::stream::simulate_streamed;
    let model = common::paper_model();
    let op = OperatingPoint::constant(1311.0, 284.0)?;
    let (duration_s, transient_s) = (0.05, 0.02);
    let full = simulate::simulate(&model, &op, duration_s, 1)?;
    for factor in [1usize, 10] {
        let mut rows = Vec::new();
        let run = simulate_streamed(&model, &op, (duration_s, transient_s), factor, |s| {
            rows.push(*s);
            Ok(())
        })?;
        let dec = full.decimated(factor);
        assert_eq!(rows.len(), dec.len(), "factor {factor}");
        assert_eq!(run.rows, dec.len());
        for (i, r) in rows.iter().enumerate() {
            let want = [
                dec.t_s[i],
                dec.theta_p_rad[i],
                dec.thetadot_p_rad_s[i],
                dec.theta_g_rad[i],
                dec.thetadot_g_rad_s[i],
                dec.x_m[i],
                dec.xdot_m_s[i],
                dec.xddot_m_s2[i],
                dec.force_n[i],
                dec.torque_in_nm[i],
            ];
            let got = [
                r.t_s,
                r.theta_p_rad,
                r.thetadot_p_rad_s,
                r.theta_g_rad,
                r.thetadot_g_rad_s,
                r.x_m,
                r.xdot_m_s,
                r.xddot_m_s2,
                r.force_n,
                r.torque_in_nm,
            ];
            assert_eq!(got, want, "factor {factor}, row {i}");
            assert_eq!(r.contact, dec.contact[i]);
        }
        // Shorter than the kept tail: the tail is the whole run, the descriptors the same.
        assert_eq!(run.tail.x_m, full.x_m);
        let d = descriptors_of(&full, &model, &op, transient_s);
        assert_eq!(format!("{:?}", run.descriptors), format!("{d:?}"));
    }
    Ok(())
}

#[test]
fn a_run_of_more_than_max_recorded_steps_is_refused_naming_the_limit() {
    use axlediag::model::stream::{MAX_RECORDED_STEPS, check_recorded_steps};
    // 1 s at 0.001 µs is 10⁹ steps.
    let e = check_recorded_steps(1.0, 1e-9).expect_err("too many steps");
    let msg = e.to_string();
    assert!(
        msg.contains("1000000000 steps") && msg.contains(&MAX_RECORDED_STEPS.to_string()),
        "{msg}"
    );
    assert_eq!(check_recorded_steps(500.0, 5e-6).ok(), Some(100_000_000));
    let dir = tempfile::tempdir().expect("tempdir");
    let o = common::axlediag(
        &[
            "simulate",
            "--step-us",
            "0.001",
            "--duration-s",
            "1",
            "--out",
            dir.path().join("run").to_str().expect("utf-8 path"),
        ],
        dir.path(),
    );
    let t = common::text(&o);
    assert_eq!(o.status.code(), Some(2), "{t}");
    assert!(t.contains(&MAX_RECORDED_STEPS.to_string()), "{t}");
    assert!(
        !dir.path().join("run").exists(),
        "refused before writing anything"
    );
}
