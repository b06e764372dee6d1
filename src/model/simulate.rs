//! Eq. 4 of the paper in state space: the 4-state torsional model (θp, θ̇p, θg, θ̇g), its
//! reduced 2-state form (x, ẋ), the static-equilibrium initial state, and runs that stream
//! every step to an observer or collect a (decimated) trajectory.

use crate::error::ModelError;
use nalgebra::{SVector, Vector2, Vector4};
use serde::Serialize;

use crate::dsp::resample;
use crate::error::{Error, Result};
use crate::model::integrate::{self, ForcedSystem};
use crate::model::mesh::{Contact, Excitation, Mesh};
use crate::model::params::GearModel;
use crate::model::schedule::OperatingPoint;

/// The 4-state model: Y = (θp, θ̇p, θg, θ̇g), total angles (nominal rotation included).
#[derive(Debug, Clone)]
pub struct PairSystem {
    /// Mesh terms at the operating point.
    pub mesh: Mesh,
    lambda_p: f64,
    lambda_g: f64,
    inv_jp: f64,
    inv_jg: f64,
}

impl PairSystem {
    /// Builds the system of `model` at `op`.
    pub fn new(model: &GearModel, op: &OperatingPoint) -> PairSystem {
        PairSystem {
            mesh: Mesh::new(model, op),
            lambda_p: model.lambda_p_m(),
            lambda_g: model.lambda_g_m(),
            inv_jp: 1.0 / model.j_p_kg_m2(),
            inv_jg: 1.0 / model.j_g_kg_m2(),
        }
    }

    /// Dynamic transmission error x = λp θp − λg θg − e(t) and its rate ẋ, m and m/s.
    #[inline]
    pub fn relative(&self, y: &Vector4<f64>, exc: &Excitation) -> (f64, f64) {
        (
            self.lambda_p * y[0] - self.lambda_g * y[2] - exc.e_m,
            self.lambda_p * y[1] - self.lambda_g * y[3] - exc.edot_m_s,
        )
    }

    /// Everything a run reports at one instant.
    pub fn sample(&self, t_s: f64, y: &Vector4<f64>, exc: &Excitation) -> Sample {
        let (x, xd) = self.relative(y, exc);
        let dy = self.rhs(y, exc);
        Sample {
            t_s,
            theta_p_rad: y[0],
            thetadot_p_rad_s: y[1],
            theta_g_rad: y[2],
            thetadot_g_rad_s: y[3],
            x_m: x,
            xdot_m_s: xd,
            xddot_m_s2: self.lambda_p * dy[1] - self.lambda_g * dy[3] - exc.eddot_m_s2,
            force_n: self.mesh.force_n(x, xd, exc),
            contact: self.mesh.contact(x),
            torque_in_nm: exc.tp_nm,
        }
    }
}

impl ForcedSystem<4> for PairSystem {
    type Exc = Excitation;

    #[inline]
    fn excitation(&self, t_s: f64) -> Excitation {
        self.mesh.excitation(t_s)
    }

    fn excitation_grid(&self, t0_s: f64, dt_s: f64, out: &mut [Excitation]) {
        self.mesh.excitation_grid(t0_s, dt_s, out);
    }

    #[inline]
    fn rhs(&self, y: &Vector4<f64>, exc: &Excitation) -> Vector4<f64> {
        let (x, xd) = self.relative(y, exc);
        let f = self.mesh.force_n(x, xd, exc);
        // Products with 1/J grouped so the force-dependent chain is one multiply-add long.
        Vector4::new(
            y[1],
            exc.tp_nm * self.inv_jp - f * (self.lambda_p * self.inv_jp),
            y[3],
            f * (self.lambda_g * self.inv_jg) - exc.tg_nm * self.inv_jg,
        )
    }
}

/// The reduced form me ẍ + c ẋ + k_m f(x) = Fm_eff(t) − me ë, state (x, ẋ).
#[derive(Debug, Clone)]
pub struct ReducedSystem {
    /// Mesh terms at the operating point.
    pub mesh: Mesh,
    me: f64,
    lp_over_jp: f64,
    lg_over_jg: f64,
}

impl ReducedSystem {
    /// Builds the reduced system of `model` at `op`.
    pub fn new(model: &GearModel, op: &OperatingPoint) -> ReducedSystem {
        ReducedSystem {
            mesh: Mesh::new(model, op),
            me: model.equivalent_mass_kg(),
            lp_over_jp: model.lambda_p_m() / model.j_p_kg_m2(),
            lg_over_jg: model.lambda_g_m() / model.j_g_kg_m2(),
        }
    }
}

impl ForcedSystem<2> for ReducedSystem {
    type Exc = Excitation;

    #[inline]
    fn excitation(&self, t_s: f64) -> Excitation {
        self.mesh.excitation(t_s)
    }

    fn excitation_grid(&self, t0_s: f64, dt_s: f64, out: &mut [Excitation]) {
        self.mesh.excitation_grid(t0_s, dt_s, out);
    }

    #[inline]
    fn rhs(&self, y: &Vector2<f64>, exc: &Excitation) -> Vector2<f64> {
        let fm = self.me * (self.lp_over_jp * exc.tp_nm + self.lg_over_jg * exc.tg_nm);
        let f = self.mesh.force_n(y[0], y[1], exc);
        Vector2::new(y[1], (fm - f) / self.me - exc.eddot_m_s2)
    }
}

/// One instant of a run, every quantity in SI units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Sample {
    /// Time, s.
    pub t_s: f64,
    /// Pinion angle θp (total), rad.
    pub theta_p_rad: f64,
    /// Pinion speed θ̇p, rad/s.
    pub thetadot_p_rad_s: f64,
    /// Gear angle θg (total), rad.
    pub theta_g_rad: f64,
    /// Gear speed θ̇g, rad/s.
    pub thetadot_g_rad_s: f64,
    /// Dynamic transmission error x, m.
    pub x_m: f64,
    /// ẋ, m/s.
    pub xdot_m_s: f64,
    /// ẍ, m/s².
    pub xddot_m_s2: f64,
    /// Mesh force F = k_m f(x) + c ẋ, N.
    pub force_n: f64,
    /// Which flank is in contact.
    pub contact: Contact,
    /// Input torque Tp(t), N·m.
    pub torque_in_nm: f64,
}

/// Mean mesh force Fm_eff = me (λp Tp/Jp + λg Tg/Jg) at time t, N.
pub fn mean_mesh_force_n(model: &GearModel, exc: &Excitation) -> f64 {
    model.equivalent_mass_kg()
        * (model.lambda_p_m() * exc.tp_nm / model.j_p_kg_m2()
            + model.lambda_g_m() * exc.tg_nm / model.j_g_kg_m2())
}

/// Static equilibrium at t = 0: x0 = ±b/2 + Fm/k0 on the loaded flank, ẋ0 = 0, θg = 0,
/// θ̇p = Ωp, θ̇g = (λp Ωp − ė(0))/λg (as the independent reference solution the tests compare with does).
pub fn equilibrium_state(model: &GearModel, op: &OperatingPoint, sys: &PairSystem) -> Vector4<f64> {
    let exc = sys.mesh.excitation(0.0);
    let x0 = equilibrium_x(model, &exc, sys.mesh.half_backlash_m);
    let wp = op.pinion_rad_s();
    Vector4::new(
        (x0 + exc.e_m) / model.lambda_p_m(),
        wp,
        0.0,
        (model.lambda_p_m() * wp - exc.edot_m_s) / model.lambda_g_m(),
    )
}

fn equilibrium_x(model: &GearModel, exc: &Excitation, half_b: f64) -> f64 {
    let fm = mean_mesh_force_n(model, exc);
    let k0 = model.stiffness().k0_n_per_m;
    if fm > 0.0 {
        half_b + fm / k0
    } else if fm < 0.0 {
        -half_b + fm / k0
    } else {
        0.0
    }
}

/// Reduced-form equilibrium (x0, ẋ0 = 0).
pub fn equilibrium_reduced(model: &GearModel, sys: &ReducedSystem) -> Vector2<f64> {
    let exc = sys.mesh.excitation(0.0);
    Vector2::new(equilibrium_x(model, &exc, sys.mesh.half_backlash_m), 0.0)
}

/// Bound on |x| beyond which a run is declared diverged: a hundred times every length the model
/// knows (backlash, static deflection, error amplitudes), m.
pub(crate) fn divergence_limit_m(model: &GearModel, op: &OperatingPoint) -> f64 {
    let fm = op.torque.peak_abs_nm() / model.lambda_p_m();
    let k_min = model.stiffness().k0_n_per_m * 0.1;
    let e: f64 = model.error().amplitudes_m.iter().sum::<f64>()
        + model.shaft_terms().runout_m.iter().sum::<f64>();
    100.0 * (model.backlash_m() + fm / k_min + e) + 1e-3
}

/// Number of steps of size h that cover `duration_s`.
pub fn steps_for(duration_s: f64, step_s: f64) -> usize {
    (duration_s / step_s).round().max(0.0) as usize
}

/// Runs the 4-state model for `duration_s` from static equilibrium, calling `observe` with the
/// system, time, state and excitation at every step (t = 0 included).
///
/// # Errors
/// [`Error::InvalidArgument`] for a non-positive or absurd duration, [`ModelError::Diverged`] naming
/// the time when the state becomes non-finite or |x| leaves every physical bound.
pub fn run_with(
    model: &GearModel,
    op: &OperatingPoint,
    duration_s: f64,
    observe: impl FnMut(&PairSystem, f64, &Vector4<f64>, &Excitation),
) -> Result<()> {
    crate::error::check_range("duration_s", duration_s, 1e-6, MAX_RUN_S, "s")?;
    run_unchecked(model, op, duration_s, observe)
}

/// Longest run of the model, s (an hour of bench time).
pub const MAX_RUN_S: f64 = 3600.0;

/// As [`run_with`], for a caller that checked its own duration: the virtual bench runs the
/// model a few steps (and the drift's time warp) past the recording it was asked for, which may
/// be the full [`MAX_RUN_S`].
pub(crate) fn run_unchecked(
    model: &GearModel,
    op: &OperatingPoint,
    duration_s: f64,
    mut observe: impl FnMut(&PairSystem, f64, &Vector4<f64>, &Excitation),
) -> Result<()> {
    let sys = PairSystem::new(model, op);
    let y0 = equilibrium_state(model, op, &sys);
    let limit = divergence_limit_m(model, op);
    let mut failure: Option<Error> = None;
    integrate::integrate(
        model.integrator(),
        &sys,
        0.0,
        y0,
        model.step_s(),
        steps_for(duration_s, model.step_s()),
        |_, t, y, exc| {
            let (x, xd) = sys.relative(y, exc);
            if !(x.is_finite() && xd.is_finite() && y[1].is_finite() && y[3].is_finite())
                || x.abs() > limit
            {
                failure = Some(Error::Model(ModelError::Diverged {
                    t_s: t,
                    detail: format!("x = {x:e} m, ẋ = {xd:e} m/s (bound |x| ≤ {limit:e} m)"),
                }));
                return false;
            }
            observe(&sys, t, y, exc);
            true
        },
    );
    match failure {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

/// Runs the reduced 2-state model from equilibrium, observing every step.
///
/// # Errors
/// As [`run_with`].
pub fn run_reduced_with(
    model: &GearModel,
    op: &OperatingPoint,
    duration_s: f64,
    mut observe: impl FnMut(f64, &Vector2<f64>, &Excitation),
) -> Result<()> {
    crate::error::check_range("duration_s", duration_s, 1e-6, MAX_RUN_S, "s")?;
    let sys = ReducedSystem::new(model, op);
    let y0 = equilibrium_reduced(model, &sys);
    let limit = divergence_limit_m(model, op);
    let mut failure: Option<Error> = None;
    integrate::integrate(
        model.integrator(),
        &sys,
        0.0,
        y0,
        model.step_s(),
        steps_for(duration_s, model.step_s()),
        |_, t, y: &SVector<f64, 2>, exc| {
            if !(y[0].is_finite() && y[1].is_finite()) || y[0].abs() > limit {
                failure = Some(Error::Model(ModelError::Diverged {
                    t_s: t,
                    detail: format!(
                        "x = {:e} m, ẋ = {:e} m/s (bound |x| ≤ {limit:e} m)",
                        y[0], y[1]
                    ),
                }));
                return false;
            }
            observe(t, y, exc);
            true
        },
    );
    match failure {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

/// A recorded run: one column per quantity, at `sample_rate_hz`.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Trajectory {
    /// Rate of the columns, Hz (1/step when not decimated).
    pub sample_rate_hz: f64,
    /// Time, s.
    pub t_s: Vec<f64>,
    /// θp, rad.
    pub theta_p_rad: Vec<f64>,
    /// θ̇p, rad/s.
    pub thetadot_p_rad_s: Vec<f64>,
    /// θg, rad.
    pub theta_g_rad: Vec<f64>,
    /// θ̇g, rad/s.
    pub thetadot_g_rad_s: Vec<f64>,
    /// x, m.
    pub x_m: Vec<f64>,
    /// ẋ, m/s.
    pub xdot_m_s: Vec<f64>,
    /// ẍ, m/s².
    pub xddot_m_s2: Vec<f64>,
    /// Mesh force, N.
    pub force_n: Vec<f64>,
    /// Contact state (sampled, not filtered).
    pub contact: Vec<Contact>,
    /// Input torque, N·m.
    pub torque_in_nm: Vec<f64>,
}

impl Trajectory {
    /// An empty trajectory at `sample_rate_hz` with room for `rows` rows.
    pub(crate) fn with_capacity(sample_rate_hz: f64, rows: usize) -> Trajectory {
        let mut traj = Trajectory {
            sample_rate_hz,
            ..Trajectory::default()
        };
        for v in [
            &mut traj.t_s,
            &mut traj.theta_p_rad,
            &mut traj.thetadot_p_rad_s,
            &mut traj.theta_g_rad,
            &mut traj.thetadot_g_rad_s,
            &mut traj.x_m,
            &mut traj.xdot_m_s,
            &mut traj.xddot_m_s2,
            &mut traj.force_n,
            &mut traj.torque_in_nm,
        ] {
            v.reserve_exact(rows);
        }
        traj.contact.reserve_exact(rows);
        traj
    }

    pub(crate) fn push(&mut self, s: &Sample) {
        self.t_s.push(s.t_s);
        self.theta_p_rad.push(s.theta_p_rad);
        self.thetadot_p_rad_s.push(s.thetadot_p_rad_s);
        self.theta_g_rad.push(s.theta_g_rad);
        self.thetadot_g_rad_s.push(s.thetadot_g_rad_s);
        self.x_m.push(s.x_m);
        self.xdot_m_s.push(s.xdot_m_s);
        self.xddot_m_s2.push(s.xddot_m_s2);
        self.force_n.push(s.force_n);
        self.contact.push(s.contact);
        self.torque_in_nm.push(s.torque_in_nm);
    }

    /// Drops the first `n` rows.
    pub(crate) fn drop_front(&mut self, n: usize) {
        for v in [
            &mut self.t_s,
            &mut self.theta_p_rad,
            &mut self.thetadot_p_rad_s,
            &mut self.theta_g_rad,
            &mut self.thetadot_g_rad_s,
            &mut self.x_m,
            &mut self.xdot_m_s,
            &mut self.xddot_m_s2,
            &mut self.force_n,
            &mut self.torque_in_nm,
        ] {
            v.drain(..n.min(v.len()));
        }
        self.contact.drain(..n.min(self.contact.len()));
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    /// The same run at 1/`factor` of the rate: continuous columns through an anti-aliasing
    /// low-pass (linear phase, delay compensated), angles and the contact state sampled.
    pub fn decimated(&self, factor: usize) -> Trajectory {
        if factor <= 1 {
            return self.clone();
        }
        let fir = resample::AntiAliasFir::for_factor(factor);
        let pick = |v: &Vec<f64>| v.iter().step_by(factor).copied().collect::<Vec<f64>>();
        Trajectory {
            sample_rate_hz: self.sample_rate_hz / factor as f64,
            t_s: pick(&self.t_s),
            // Total angles grow without bound; filtering them is pointless — sample them.
            theta_p_rad: pick(&self.theta_p_rad),
            thetadot_p_rad_s: fir.decimate(&self.thetadot_p_rad_s),
            theta_g_rad: pick(&self.theta_g_rad),
            thetadot_g_rad_s: fir.decimate(&self.thetadot_g_rad_s),
            x_m: fir.decimate(&self.x_m),
            xdot_m_s: fir.decimate(&self.xdot_m_s),
            xddot_m_s2: fir.decimate(&self.xddot_m_s2),
            force_n: fir.decimate(&self.force_n),
            contact: self.contact.iter().step_by(factor).copied().collect(),
            torque_in_nm: fir.decimate(&self.torque_in_nm),
        }
    }
}

/// Runs the model and records every step (then decimates by `decimate` when > 1).
///
/// # Errors
/// As [`run_with`].
pub fn simulate(
    model: &GearModel,
    op: &OperatingPoint,
    duration_s: f64,
    decimate: usize,
) -> Result<Trajectory> {
    let n = crate::model::stream::check_recorded_steps(duration_s, model.step_s())? + 1;
    let mut traj = Trajectory::with_capacity(1.0 / model.step_s(), n);
    run_with(model, op, duration_s, |sys, t, y, exc| {
        traj.push(&sys.sample(t, y, exc))
    })?;
    Ok(traj.decimated(decimate))
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    #[test]
    fn a_diverging_integration_is_an_error_naming_the_time() {
        // Bypass the load-time step check on purpose: 400 µs is twice RK4's stability limit here
        // (a model with an unstable step can only be built inside the crate's own tests).
        let m = GearModel::load(Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/models/hypoid-9x43.toml"
        )))
        .expect("bundled model loads")
        .with_step_unchecked(400e-6);
        let op = OperatingPoint::constant(1311.0, 284.0).expect("paper operating point");
        let e = simulate(&m, &op, 1.0, 1).expect_err("diverges");
        match &e {
            Error::Model(ModelError::Diverged { t_s, detail }) => {
                assert!(*t_s > 0.0 && *t_s < 1.0, "t = {t_s}");
                assert!(detail.contains("x ="), "{detail}");
                assert!(e.to_string().contains("diverged at t ="), "{e}");
            }
            other => panic!("expected Diverged, got {other}"),
        }
    }
}
