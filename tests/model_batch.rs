//! The batched integrator against the scalar one: every lane's trajectory equals the draw's own
//! `simulate` run to round-off, across the backlash and through a drive → coast reversal.

use axlediag::model::batch::{self, LANES};
use axlediag::model::params::{DampingMode, Integrator, ShaftTerms};
use axlediag::model::schedule::{PhaseKind, SpeedProfile, TorquePhase};
use axlediag::model::simulate;
use axlediag::model::{Contact, GearModel, OperatingPoint, TorqueSchedule, Trajectory};
use axlediag::{Error, Result};

use crate::common;

/// Largest deviation of a lane from the scalar run allowed, relative to each column's
/// peak-to-peak over the run.
const TOLERANCE_OF_P2P: f64 = 1e-12;

/// `n` draws of the bundled pair: backlash 0.01–0.3 mm, k0 × 0.8–1.22, ζ 0.02–0.092, the worn
/// and the healthy error profile alternating, one draw damped only in contact.
fn draws(n: usize) -> Result<Vec<GearModel>> {
    let base = common::paper_model();
    let backlash_mm = [0.01, 0.05, 0.1, 0.3, 0.02, 0.2, 0.08];
    (0..n)
        .map(|d| {
            let m = base.with_backlash_m(backlash_mm[d % backlash_mm.len()] * 1e-3)?;
            let m = if d % 2 == 1 {
                m.with_error_profile("healthy")?
            } else {
                m
            };
            let mut stiffness = *m.stiffness();
            stiffness.k0_n_per_m *= 0.8 + 0.07 * d as f64;
            let mut damping = *m.damping();
            damping.zeta = 0.02 + 0.012 * d as f64;
            let m = m.with_dynamics(stiffness, damping, *m.shaft_terms(), m.step_s())?;
            Ok(if d == 5 {
                m.with_damping_mode(DampingMode::ContactOnly)
            } else {
                m
            })
        })
        .collect()
}

/// 15 ms of drive at 100 N·m, a 4 ms raised-cosine reversal, then coast at −60 N·m.
fn drive_coast() -> Result<OperatingPoint> {
    let phase = |kind, torque_nm| TorquePhase {
        kind,
        duration_s: 0.015,
        torque_nm,
    };
    OperatingPoint::new(
        2304.0,
        TorqueSchedule::Cycle {
            phases: vec![
                phase(PhaseKind::Drive, 100.0),
                phase(PhaseKind::Coast, -60.0),
            ],
            transition_s: 0.004,
        },
    )
}

/// Largest deviation of `b` from `a` over every column, relative to that column's peak-to-peak in `a`.
fn deviation_of_p2p(a: &Trajectory, b: &Trajectory) -> f64 {
    assert_eq!(a.len(), b.len(), "row counts");
    assert_eq!(a.t_s, b.t_s, "times");
    assert_eq!(a.contact, b.contact, "contact states");
    let mut worst = 0.0f64;
    for (u, v) in [
        (&a.theta_p_rad, &b.theta_p_rad),
        (&a.thetadot_p_rad_s, &b.thetadot_p_rad_s),
        (&a.theta_g_rad, &b.theta_g_rad),
        (&a.thetadot_g_rad_s, &b.thetadot_g_rad_s),
        (&a.x_m, &b.x_m),
        (&a.xdot_m_s, &b.xdot_m_s),
        (&a.xddot_m_s2, &b.xddot_m_s2),
        (&a.force_n, &b.force_n),
        (&a.torque_in_nm, &b.torque_in_nm),
    ] {
        let lo = u.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = u.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let p2p = (hi - lo).max(f64::MIN_POSITIVE);
        let d = u
            .iter()
            .zip(v)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        worst = worst.max(d / p2p);
    }
    worst
}

/// Runs `models` batched and one by one at `op`; returns the worst lane's deviation and every
/// contact state the scalar runs pass through.
fn compare(
    models: &[GearModel],
    op: &OperatingPoint,
    duration_s: f64,
) -> Result<(f64, Vec<Contact>)> {
    let batched = batch::simulate_batch(models, op, duration_s, 1)?;
    assert_eq!(batched.len(), models.len());
    let mut worst = 0.0f64;
    let mut seen = Vec::new();
    for (d, (m, b)) in models.iter().zip(batched).enumerate() {
        let scalar = simulate::simulate(m, op, duration_s, 1)?;
        let dev = deviation_of_p2p(&scalar, &b?);
        eprintln!("draw {d}: max deviation {dev:.1e} of p2p");
        assert!(dev <= TOLERANCE_OF_P2P, "draw {d}: {dev:e} of p2p");
        worst = worst.max(dev);
        for c in [Contact::Drive, Contact::Separated, Contact::Back] {
            if !seen.contains(&c) && scalar.contact.contains(&c) {
                seen.push(c);
            }
        }
    }
    Ok((worst, seen))
}

#[test]
fn four_lanes_equal_the_scalar_runs_across_the_backlash() -> Result<()> {
    // 76.5 N·m at 2304 rpm: the small-backlash draws strike the back flank (the paper's case).
    let op = OperatingPoint::constant(2304.0, 76.5)?;
    let (worst, seen) = compare(&draws(LANES)?, &op, 0.02)?;
    eprintln!("4 draws, constant torque: worst {worst:.1e} of p2p");
    assert!(
        seen.contains(&Contact::Separated) && seen.contains(&Contact::Back),
        "{seen:?}"
    );
    Ok(())
}

#[test]
fn seven_draws_equal_the_scalar_runs_through_a_drive_coast_reversal() -> Result<()> {
    // 7 is not a multiple of the lane count: the last group runs 3 draws and a spare lane.
    let (worst, seen) = compare(&draws(7)?, &drive_coast()?, 0.035)?;
    eprintln!("7 draws, drive → coast: worst {worst:.1e} of p2p");
    assert_eq!(
        seen.len(),
        3,
        "drive, float and coast contact all met: {seen:?}"
    );
    Ok(())
}

#[test]
fn run_batch_observes_every_step_of_every_draw_in_order() -> Result<()> {
    let models = draws(5)?;
    let op = OperatingPoint::constant(1311.0, 284.0)?;
    let n = simulate::steps_for(0.001, models[0].step_s());
    let mut steps = vec![0usize; models.len()];
    let results = batch::run_batch_with(&models, &op, 0.001, |d, _, t, _, _| {
        assert!((t - steps[d] as f64 * models[d].step_s()).abs() < 1e-15);
        steps[d] += 1;
    })?;
    assert!(results.iter().all(|r| r.is_ok()));
    assert_eq!(steps, vec![n + 1; models.len()]);
    Ok(())
}

#[test]
fn integrate_lanes_ends_where_the_scalar_run_ends() -> Result<()> {
    let models = draws(LANES)?;
    let op = drive_coast()?;
    let n = 3000;
    let last = batch::integrate_lanes(&[0, 1, 2, 3].map(|l| models[l].clone()), &op, n)?;
    for (m, y) in models.iter().zip(last) {
        let mut end = None;
        simulate::run_with(m, &op, n as f64 * m.step_s(), |_, _, y, _| end = Some(*y))?;
        assert_eq!(end, Some(y));
    }
    Ok(())
}

#[test]
fn draws_with_different_steps_or_integrators_are_refused() -> Result<()> {
    let op = OperatingPoint::constant(2304.0, 76.5)?;
    let m = common::paper_model();
    let finer = m.with_integrator(Integrator::Rk4, 2.5e-6)?;
    let gill = m.with_integrator(Integrator::Gill, m.step_s())?;
    for models in [vec![m.clone(), finer], vec![m.clone(), gill], vec![]] {
        match batch::simulate_batch(&models, &op, 0.001, 1) {
            Err(Error::InvalidArgument { .. }) => {}
            other => panic!("expected InvalidArgument, got {other:?}"),
        }
    }
    Ok(())
}

#[test]
fn lanes_with_shaft_order_terms_equal_the_scalar_runs() -> Result<()> {
    // Run-out, once-per-rev stiffness and torque ripple on two of the four draws only.
    let models = draws(LANES)?
        .into_iter()
        .enumerate()
        .map(|(d, m)| {
            if d % 2 == 0 {
                return Ok(m);
            }
            let st = ShaftTerms {
                runout_m: [3e-6, 1e-6],
                stiffness_mod_gamma: 0.05,
                torque_ripple_beta: 0.1,
                ..*m.shaft_terms()
            };
            m.with_shaft_terms(st)
        })
        .collect::<Result<Vec<_>>>()?;
    let op = OperatingPoint::constant(2304.0, 76.5)?;
    compare(&models, &op, 0.01)?;
    Ok(())
}

#[test]
fn lanes_under_a_swept_speed_equal_the_scalar_runs() -> Result<()> {
    let op = OperatingPoint::constant(1300.0, 100.0)?
        .with_speed_profile(Some(SpeedProfile::new(&[(0.0, 1300.0), (0.05, 3900.0)])?));
    compare(&draws(5)?, &op, 0.01)?;
    Ok(())
}
