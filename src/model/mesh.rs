//! The mesh: time-varying stiffness k_m(t), composite error e(t) with ė(t) and ë(t), the backlash
//! dead zone f(x), damping, and the input/load torques — everything Eq. 4 evaluates per instant.

use std::f64::consts::PI;

use serde::Serialize;

use crate::model::params::{DampingMode, GearModel, LoadMode, StiffnessForm};
use crate::model::schedule::{OperatingPoint, SpeedProfile, TorqueSchedule};

/// The forcing of Eq. 4 at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Excitation {
    /// Composite error e(t), m.
    pub e_m: f64,
    /// ė(t), m/s.
    pub edot_m_s: f64,
    /// ë(t), m/s².
    pub eddot_m_s2: f64,
    /// Mesh stiffness k_m(t), N/m.
    pub k_n_per_m: f64,
    /// Input torque Tp(t), N·m.
    pub tp_nm: f64,
    /// Load torque Tg(t), N·m.
    pub tg_nm: f64,
}

/// Which flank carries the load.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Contact {
    /// x > b/2: drive flank in contact.
    Drive,
    /// |x| ≤ b/2: teeth separated inside the backlash.
    Separated,
    /// x < −b/2: back (coast) flank in contact.
    Back,
}

impl Contact {
    /// Integer code for CSV output: 1 drive, 0 separated, −1 back flank.
    pub fn code(self) -> i8 {
        match self {
            Contact::Drive => 1,
            Contact::Separated => 0,
            Contact::Back => -1,
        }
    }
}

/// cos/sin of ω(t0 + k·dt) for every k: one exact evaluation, then rotations.
fn rotate_fill(omega: f64, t0_s: f64, dt_s: f64, c: &mut [f64], s: &mut [f64]) {
    let (s0, c0) = (omega * t0_s).sin_cos();
    let (sr, cr) = (omega * dt_s).sin_cos();
    let (mut cc, mut ss) = (c0, s0);
    for (ck, sk) in c.iter_mut().zip(s.iter_mut()) {
        *ck = cc;
        *sk = ss;
        let c_next = cc * cr - ss * sr;
        ss = ss * cr + cc * sr;
        cc = c_next;
    }
}

/// (cos nθ, sin nθ) from (cos θ, sin θ) by binary powering of the unit phasor.
#[inline]
fn phasor_power(c: f64, s: f64, mut n: u32) -> (f64, f64) {
    let (mut rc, mut rs) = (1.0, 0.0);
    let (mut bc, mut bs) = (c, s);
    while n > 0 {
        if n & 1 == 1 {
            (rc, rs) = (rc * bc - rs * bs, rc * bs + rs * bc);
        }
        (bc, bs) = (bc * bc - bs * bs, 2.0 * bc * bs);
        n >>= 1;
    }
    (rc, rs)
}

/// Evaluates the mesh terms of one model at one operating point; built once per run.
#[derive(Debug, Clone)]
pub struct Mesh {
    /// Mesh angular frequency ωm = Z1 Ωp, rad/s.
    pub omega_mesh_rad_s: f64,
    /// Pinion angular speed Ωp, rad/s.
    pub omega_pinion_rad_s: f64,
    /// Half the total backlash b/2, m.
    pub half_backlash_m: f64,
    /// Mean stiffness k0, N/m.
    pub k0_n_per_m: f64,
    /// Damping coefficient c_m, N·s/m.
    pub c_n_s_per_m: f64,
    harm_cos: Vec<f64>,
    harm_sin: Vec<f64>,
    form: StiffnessForm,
    pairs_low: f64,
    frac_high: f64,
    ramp: f64,
    k_pair: f64,
    sine_alpha: f64,
    gamma: f64,
    beta: f64,
    runout: [(f64, f64); 2],
    shaft_on: bool,
    schedule: TorqueSchedule,
    profile: Option<SpeedProfile>,
    z_pinion: f64,
    load_ratio: Option<f64>,
    load_fixed_nm: f64,
    contact_only: bool,
    smoothing_m: f64,
}

impl Mesh {
    /// Adds the shaft orders (run-out at 1× and 2× the pinion, the once-per-revolution stiffness
    /// and torque modulation) to `o`, at pinion phasor `(cos, sin)` of rate `wp` rad/s: the one
    /// formula of the grids, scalar and batched.
    pub(crate) fn add_shaft_orders(&self, o: &mut Excitation, (c, s): (f64, f64), wp: f64) {
        let (s2, c2) = (2.0 * s * c, c * c - s * s);
        for (hh, (cc, ss), (a, b)) in [
            (1.0, (c, s), self.runout[0]),
            (2.0, (c2, s2), self.runout[1]),
        ] {
            let hw = hh * wp;
            let v = a * cc - b * ss;
            o.e_m += v;
            o.edot_m_s -= hw * (a * ss + b * cc);
            o.eddot_m_s2 -= hw * hw * v;
        }
        o.k_n_per_m *= 1.0 + self.gamma * c;
        o.tp_nm *= 1.0 + self.beta * s2;
    }

    /// Precomputes the mesh terms of `model` at `op`.
    pub fn new(model: &GearModel, op: &OperatingPoint) -> Mesh {
        let wp = op.pinion_rad_s();
        let wm = f64::from(model.z_pinion()) * wp;
        let p = model.error();
        let harm_cos = p
            .amplitudes_m
            .iter()
            .zip(&p.phases_rad)
            .map(|(a, ph)| a * ph.cos())
            .collect();
        let harm_sin = p
            .amplitudes_m
            .iter()
            .zip(&p.phases_rad)
            .map(|(a, ph)| a * ph.sin())
            .collect();
        let s = model.stiffness();
        let st = model.shaft_terms();
        Mesh {
            omega_mesh_rad_s: wm,
            omega_pinion_rad_s: wp,
            half_backlash_m: 0.5 * model.backlash_m(),
            k0_n_per_m: s.k0_n_per_m,
            c_n_s_per_m: model.damping_n_s_per_m(),
            harm_cos,
            harm_sin,
            form: s.form,
            pairs_low: s.contact_ratio.floor(),
            frac_high: s.contact_ratio.fract(),
            ramp: s.ramp_fraction,
            k_pair: s.k0_n_per_m / s.contact_ratio,
            sine_alpha: s.sine_alpha,
            gamma: st.stiffness_mod_gamma,
            beta: st.torque_ripple_beta,
            runout: [
                (
                    st.runout_m[0] * st.runout_phase_rad[0].cos(),
                    st.runout_m[0] * st.runout_phase_rad[0].sin(),
                ),
                (
                    st.runout_m[1] * st.runout_phase_rad[1].cos(),
                    st.runout_m[1] * st.runout_phase_rad[1].sin(),
                ),
            ],
            shaft_on: st.any(),
            schedule: op.torque.clone(),
            profile: op.speed_profile.clone(),
            z_pinion: f64::from(model.z_pinion()),
            load_ratio: match model.load_mode() {
                LoadMode::Balanced => Some(model.lambda_g_m() / model.lambda_p_m()),
                LoadMode::Fixed => None,
            },
            load_fixed_nm: model.load_torque_nm(),
            contact_only: model.damping().mode == DampingMode::ContactOnly,
            smoothing_m: model.damping().contact_smoothing_m,
        }
    }

    /// Mesh period 2π/ωm, s.
    pub fn mesh_period_s(&self) -> f64 {
        2.0 * PI / self.omega_mesh_rad_s
    }

    /// The forcing period: a pinion revolution when shaft-order terms are on, else a mesh period, s.
    pub fn forcing_period_s(&self) -> f64 {
        if self.shaft_on {
            2.0 * PI / self.omega_pinion_rad_s
        } else {
            self.mesh_period_s()
        }
    }

    /// When in the forcing period the Poincaré section is strobed, s after each period start: the
    /// middle of the ⌊ε⌋-pair interval, as far as possible from the stiffness switches, where
    /// the field has kinks and interpolating between integration steps would blur the section.
    pub fn strobe_offset_s(&self) -> f64 {
        match self.form {
            StiffnessForm::Rectangular => 0.5 * (self.frac_high + 1.0) * self.mesh_period_s(),
            StiffnessForm::Sine => 0.0,
        }
    }

    /// Relative trapezoid pulse in [0, 1]: 1 while ⌈ε⌉ pairs carry the load.
    #[inline]
    fn pulse(&self, u: f64) -> f64 {
        // u in [0, 1): ⌈ε⌉ pairs on [0, frac), ⌊ε⌋ on [frac, 1); ramps of width `ramp` centred on
        // both switches, so the mean of the pulse stays exactly `frac`.
        let h = 0.5 * self.ramp;
        let f = self.frac_high;
        if u < h {
            0.5 + 0.5 * u / h
        } else if u < f - h {
            1.0
        } else if u < f + h {
            0.5 - 0.5 * (u - f) / h
        } else if u < 1.0 - h {
            0.0
        } else {
            0.5 * (u - (1.0 - h)) / h
        }
    }

    /// Mesh stiffness at mesh phase `u` (periods, in [0, 1)) with cos of the mesh angle `c1`.
    #[inline]
    fn stiffness_at(&self, u: f64, c1: f64) -> f64 {
        match self.form {
            StiffnessForm::Rectangular => self.k_pair * (self.pairs_low + self.pulse(u)),
            StiffnessForm::Sine => self.k0_n_per_m * (1.0 + self.sine_alpha * c1),
        }
    }

    /// Output (gear) torque Tg for input torque `tp_nm` of the schedule.
    #[inline]
    fn gear_torque_nm(&self, tp_nm: f64) -> f64 {
        match self.load_ratio {
            Some(r) => tp_nm * r,
            None => self.load_fixed_nm,
        }
    }

    /// The full excitation at time t.
    #[inline]
    pub fn excitation(&self, t_s: f64) -> Excitation {
        if let Some(p) = &self.profile {
            return self.excitation_swept(t_s, p, &mut 0);
        }
        let wm = self.omega_mesh_rad_s;
        let (s1, c1) = (wm * t_s).sin_cos();
        let (mut e, mut ed, mut edd) = (0.0, 0.0, 0.0);
        let (mut cn, mut sn) = (c1, s1);
        for (n, (&a, &b)) in self.harm_cos.iter().zip(&self.harm_sin).enumerate() {
            let nw = (n as f64 + 1.0) * wm;
            // a_n cos(nθ + φ) = A cos nθ − B sin nθ with A = a cos φ, B = a sin φ.
            let v = a * cn - b * sn;
            e += v;
            ed -= nw * (a * sn + b * cn);
            edd -= nw * nw * v;
            let c_next = cn * c1 - sn * s1;
            sn = sn * c1 + cn * s1;
            cn = c_next;
        }
        let mut k = self.stiffness_at((t_s * wm / (2.0 * PI)).rem_euclid(1.0), c1);
        let base = self.schedule.torque_nm(t_s);
        let mut tp = base;
        if self.shaft_on {
            let wp = self.omega_pinion_rad_s;
            let (sp, cp) = (wp * t_s).sin_cos();
            let (sp2, cp2) = (2.0 * sp * cp, cp * cp - sp * sp);
            for (h, (c, s), (a, b)) in [
                (1.0, (cp, sp), self.runout[0]),
                (2.0, (cp2, sp2), self.runout[1]),
            ] {
                let hw = h * wp;
                let v = a * c - b * s;
                e += v;
                ed -= hw * (a * s + b * c);
                edd -= hw * hw * v;
            }
            k *= 1.0 + self.gamma * cp;
            tp *= 1.0 + self.beta * sp2;
        }
        Excitation {
            e_m: e,
            edot_m_s: ed,
            eddot_m_s2: edd,
            k_n_per_m: k,
            tp_nm: tp,
            tg_nm: self.gear_torque_nm(base),
        }
    }

    /// The excitation at time t under a speed profile: every phase is the profile's exact angle
    /// θp(t), and the derivatives of e(t) carry the chain rule's Ω̇p term (ë = −n²ω²v − nω̇ s).
    fn excitation_swept(&self, t_s: f64, p: &SpeedProfile, hint: &mut usize) -> Excitation {
        let (theta_p, wp, ap) = p.state_hinted(t_s, hint);
        let (theta_m, wm, am) = (
            self.z_pinion * theta_p,
            self.z_pinion * wp,
            self.z_pinion * ap,
        );
        // The mesh phasor is the shaft phasor to the power Z1 (one sin_cos per instant, not two).
        let (sp, cp) = theta_p.sin_cos();
        let (c1, s1) = phasor_power(cp, sp, self.z_pinion as u32);
        let (mut e, mut ed, mut edd) = (0.0, 0.0, 0.0);
        // One harmonic h of angle θ at rate ω, acceleration ω̇: v = a cos hθ − b sin hθ.
        let mut add = |h: f64, (c, s): (f64, f64), (a, b): (f64, f64), w: f64, acc: f64| {
            let v = a * c - b * s;
            let q = a * s + b * c;
            e += v;
            ed -= h * w * q;
            edd -= h * h * w * w * v + h * acc * q;
        };
        let (mut cn, mut sn) = (c1, s1);
        for (n, (&a, &b)) in self.harm_cos.iter().zip(&self.harm_sin).enumerate() {
            add(n as f64 + 1.0, (cn, sn), (a, b), wm, am);
            let c_next = cn * c1 - sn * s1;
            sn = sn * c1 + cn * s1;
            cn = c_next;
        }
        let mut k = self.stiffness_at((theta_m / (2.0 * PI)).rem_euclid(1.0), c1);
        let base = self.schedule.torque_nm(t_s);
        let mut tp = base;
        if self.shaft_on {
            let (sp2, cp2) = (2.0 * sp * cp, cp * cp - sp * sp);
            add(1.0, (cp, sp), self.runout[0], wp, ap);
            add(2.0, (cp2, sp2), self.runout[1], wp, ap);
            k *= 1.0 + self.gamma * cp;
            tp *= 1.0 + self.beta * sp2;
        }
        Excitation {
            e_m: e,
            edot_m_s: ed,
            eddot_m_s2: edd,
            k_n_per_m: k,
            tp_nm: tp,
            tg_nm: self.gear_torque_nm(base),
        }
    }

    /// Pinion angle θp(t) of the operating point (Ωp·t without a speed profile), rad.
    #[inline]
    pub fn pinion_angle_rad(&self, t_s: f64) -> f64 {
        match &self.profile {
            Some(p) => p.state(t_s).0,
            None => self.omega_pinion_rad_s * t_s,
        }
    }

    /// The excitation at t0 + k·dt for every k of `out`, in bulk: the mesh and shaft phasors are
    /// rotated by exp(iω·dt) from one exact evaluation at t0 (≤ 2·CHUNK_STEPS rotations, so the
    /// phase error stays ~1e-14 rad), and each harmonic loop runs over all instants at once.
    pub fn excitation_grid(&self, t0_s: f64, dt_s: f64, out: &mut [Excitation]) {
        const MAX: usize = 2 * crate::model::integrate::CHUNK_STEPS + 1;
        // A swept speed has no constant phasor step: each instant is evaluated on its own.
        if let Some(p) = &self.profile {
            let mut hint = 0;
            for (k, o) in out.iter_mut().enumerate() {
                *o = self.excitation_swept(t0_s + k as f64 * dt_s, p, &mut hint);
            }
            return;
        }
        if out.len() > MAX {
            for (k, o) in out.iter_mut().enumerate() {
                *o = self.excitation(t0_s + k as f64 * dt_s);
            }
            return;
        }
        let n = out.len();
        let wm = self.omega_mesh_rad_s;
        let mut c1 = [0.0; MAX];
        let mut s1 = [0.0; MAX];
        rotate_fill(wm, t0_s, dt_s, &mut c1[..n], &mut s1[..n]);
        let mut cn = c1;
        let mut sn = s1;
        let mut e = [0.0; MAX];
        let mut ed = [0.0; MAX];
        let mut edd = [0.0; MAX];
        for (h, (&a, &b)) in self.harm_cos.iter().zip(&self.harm_sin).enumerate() {
            let nw = (h as f64 + 1.0) * wm;
            let nw2 = nw * nw;
            for k in 0..n {
                let v = a * cn[k] - b * sn[k];
                e[k] += v;
                ed[k] -= nw * (a * sn[k] + b * cn[k]);
                edd[k] -= nw2 * v;
                let c_next = cn[k] * c1[k] - sn[k] * s1[k];
                sn[k] = sn[k] * c1[k] + cn[k] * s1[k];
                cn[k] = c_next;
            }
        }
        // Mesh phase in periods, advanced incrementally (fmod per instant cost a fifth of a step).
        let fm = wm / (2.0 * PI);
        let mut u = (t0_s * fm).rem_euclid(1.0);
        let du = (dt_s * fm).rem_euclid(1.0);
        for (k, o) in out.iter_mut().enumerate() {
            let t = t0_s + k as f64 * dt_s;
            let k_m = match self.form {
                StiffnessForm::Rectangular => {
                    let k_m = self.k_pair * (self.pairs_low + self.pulse(u));
                    u += du;
                    if u >= 1.0 {
                        u -= 1.0;
                    }
                    k_m
                }
                StiffnessForm::Sine => self.k0_n_per_m * (1.0 + self.sine_alpha * c1[k]),
            };
            let base = self.schedule.torque_nm(t);
            *o = Excitation {
                e_m: e[k],
                edot_m_s: ed[k],
                eddot_m_s2: edd[k],
                k_n_per_m: k_m,
                tp_nm: base,
                tg_nm: self.gear_torque_nm(base),
            };
        }
        if self.shaft_on {
            let wp = self.omega_pinion_rad_s;
            let mut cp = [0.0; MAX];
            let mut sp = [0.0; MAX];
            rotate_fill(wp, t0_s, dt_s, &mut cp[..n], &mut sp[..n]);
            for (k, o) in out.iter_mut().enumerate() {
                self.add_shaft_orders(o, (cp[k], sp[k]), wp);
            }
        }
    }

    /// Backlash dead zone f(x): x − b/2 above b/2, 0 inside, x + b/2 below −b/2, m.
    #[inline]
    pub fn dead_zone(&self, x_m: f64) -> f64 {
        let h = self.half_backlash_m;
        if x_m > h {
            x_m - h
        } else if x_m < -h {
            x_m + h
        } else {
            0.0
        }
    }

    /// Damping coefficient acting at x: c_m always, or c_m times a smoothed contact indicator.
    #[inline]
    pub fn damping_at(&self, x_m: f64) -> f64 {
        if self.contact_only {
            let h = self.half_backlash_m;
            let d = self.smoothing_m;
            self.c_n_s_per_m
                * (0.5 * (1.0 + ((x_m - h) / d).tanh()) + 0.5 * (1.0 - ((x_m + h) / d).tanh()))
        } else {
            self.c_n_s_per_m
        }
    }

    /// Mesh force F = k_m f(x) + c ẋ, N.
    #[inline]
    pub fn force_n(&self, x_m: f64, xdot_m_s: f64, exc: &Excitation) -> f64 {
        exc.k_n_per_m * self.dead_zone(x_m) + self.damping_at(x_m) * xdot_m_s
    }

    /// Which flank is in contact at x.
    #[inline]
    pub fn contact(&self, x_m: f64) -> Contact {
        if x_m > self.half_backlash_m {
            Contact::Drive
        } else if x_m < -self.half_backlash_m {
            Contact::Back
        } else {
            Contact::Separated
        }
    }
}

/// The forcing of several meshes of one operating point, one instant at a time on the grid
/// t0 + k·dt: what [`Mesh::excitation_grid`] gives each mesh over that grid, value for value.
/// The meshes share the mesh and shaft phasors (one rotation sequence from one exact
/// evaluation at t0, not one per mesh) and the input torque; each mesh's own terms are the
/// scalar grid's operations in its order. Producing the next chunk's instants between the
/// steps of the current one lets them fill the integrator's latency.
pub(crate) struct LaneGrid<'a, const L: usize> {
    meshes: [&'a Mesh; L],
    /// Per harmonic: each mesh's A and B, which meshes have it, and nωm.
    harmonics: Vec<LaneHarmonic<L>>,
    /// Whether every mesh has every harmonic.
    all_on: bool,
    any_shaft: bool,
    t0_s: f64,
    dt_s: f64,
    k: usize,
    mesh_phasor: Rotation,
    shaft_phasor: Rotation,
    u: f64,
    du: f64,
    /// The speed profile's knot at the last instant (swept grids).
    hint: usize,
}

/// One error harmonic across the meshes.
struct LaneHarmonic<const L: usize> {
    a: [f64; L],
    b: [f64; L],
    on: [bool; L],
    nw: f64,
}

/// A phasor advanced by a fixed rotation, as [`rotate_fill`] advances it.
#[derive(Default, Clone, Copy)]
struct Rotation {
    c: f64,
    s: f64,
    cr: f64,
    sr: f64,
}

impl Rotation {
    fn start(omega: f64, t0_s: f64, dt_s: f64) -> Rotation {
        let (s0, c0) = (omega * t0_s).sin_cos();
        let (sr, cr) = (omega * dt_s).sin_cos();
        Rotation {
            c: c0,
            s: s0,
            cr,
            sr,
        }
    }

    /// The current (cos, sin); then one rotation on.
    #[inline(always)]
    fn next(&mut self) -> (f64, f64) {
        let out = (self.c, self.s);
        let c_next = self.c * self.cr - self.s * self.sr;
        self.s = self.s * self.cr + self.c * self.sr;
        self.c = c_next;
        out
    }
}

impl<'a, const L: usize> LaneGrid<'a, L> {
    /// The shared grid of `meshes`, or None unless they all run at one speed (constant, or one
    /// speed profile with one tooth count) under one torque schedule.
    pub(crate) fn new(meshes: [&'a Mesh; L]) -> Option<LaneGrid<'a, L>> {
        let m0 = meshes[0];
        if meshes.iter().any(|m| {
            m.profile != m0.profile
                || m.z_pinion.to_bits() != m0.z_pinion.to_bits()
                || m.omega_mesh_rad_s.to_bits() != m0.omega_mesh_rad_s.to_bits()
                || m.omega_pinion_rad_s.to_bits() != m0.omega_pinion_rad_s.to_bits()
                || m.schedule != m0.schedule
        }) {
            return None;
        }
        let wm = m0.omega_mesh_rad_s;
        let n_harm = meshes.iter().map(|m| m.harm_cos.len()).max().unwrap_or(0);
        let harmonics: Vec<LaneHarmonic<L>> = (0..n_harm)
            .map(|h| LaneHarmonic {
                a: meshes.map(|m| m.harm_cos.get(h).copied().unwrap_or(0.0)),
                b: meshes.map(|m| m.harm_sin.get(h).copied().unwrap_or(0.0)),
                on: meshes.map(|m| h < m.harm_cos.len()),
                nw: (h as f64 + 1.0) * wm,
            })
            .collect();
        Some(LaneGrid {
            meshes,
            all_on: harmonics.iter().all(|h| h.on.iter().all(|&o| o)),
            harmonics,
            any_shaft: meshes.iter().any(|m| m.shaft_on),
            t0_s: 0.0,
            dt_s: 0.0,
            k: 0,
            mesh_phasor: Rotation::default(),
            shaft_phasor: Rotation::default(),
            u: 0.0,
            du: 0.0,
            hint: 0,
        })
    }

    /// Starts a grid at t0 with spacing dt (as one [`Mesh::excitation_grid`] call does).
    pub(crate) fn start(&mut self, t0_s: f64, dt_s: f64) {
        let m0 = self.meshes[0];
        let fm = m0.omega_mesh_rad_s / (2.0 * PI);
        self.t0_s = t0_s;
        self.dt_s = dt_s;
        self.k = 0;
        self.mesh_phasor = Rotation::start(m0.omega_mesh_rad_s, t0_s, dt_s);
        if self.any_shaft {
            self.shaft_phasor = Rotation::start(m0.omega_pinion_rad_s, t0_s, dt_s);
        }
        self.u = (t0_s * fm).rem_euclid(1.0);
        self.du = (dt_s * fm).rem_euclid(1.0);
    }

    /// The forcing of every mesh at the grid's next instant.
    #[inline(always)]
    pub(crate) fn next(&mut self, out: &mut [Excitation; L]) {
        if let Some(p) = &self.meshes[0].profile {
            self.next_swept(p, out);
            return;
        }
        let (c1, s1) = self.mesh_phasor.next();
        // The harmonics rotated up from the mesh phasor.
        let (mut c, mut s) = (c1, s1);
        let (mut e, mut ed, mut edd) = ([0.0; L], [0.0; L], [0.0; L]);
        // Each harmonic of every mesh: v = A cos nθ − B sin nθ into e, ė and ë, as in the
        // scalar grid; a mesh with fewer harmonics keeps its sums past its last one (a select,
        // not an added zero).
        let all_on = self.all_on;
        for hm in &self.harmonics {
            let (nw, nw2) = (hm.nw, hm.nw * hm.nw);
            for l in 0..L {
                let v = hm.a[l] * c - hm.b[l] * s;
                let q = hm.a[l] * s + hm.b[l] * c;
                let (e1, ed1, edd1) = (e[l] + v, ed[l] - nw * q, edd[l] - nw2 * v);
                let on = all_on || hm.on[l];
                e[l] = if on { e1 } else { e[l] };
                ed[l] = if on { ed1 } else { ed[l] };
                edd[l] = if on { edd1 } else { edd[l] };
            }
            let c_next = c * c1 - s * s1;
            s = s * c1 + c * s1;
            c = c_next;
        }
        let t = self.t0_s + self.k as f64 * self.dt_s;
        let base = self.meshes[0].schedule.torque_nm(t);
        let u = self.u;
        for (l, (o, ms)) in out.iter_mut().zip(self.meshes).enumerate() {
            let k_m = match ms.form {
                StiffnessForm::Rectangular => ms.k_pair * (ms.pairs_low + ms.pulse(u)),
                StiffnessForm::Sine => ms.k0_n_per_m * (1.0 + ms.sine_alpha * c1),
            };
            *o = Excitation {
                e_m: e[l],
                edot_m_s: ed[l],
                eddot_m_s2: edd[l],
                k_n_per_m: k_m,
                tp_nm: base,
                tg_nm: ms.gear_torque_nm(base),
            };
        }
        self.u += self.du;
        if self.u >= 1.0 {
            self.u -= 1.0;
        }
        self.k += 1;
        if self.any_shaft {
            let (cp, sp) = self.shaft_phasor.next();
            let wp = self.meshes[0].omega_pinion_rad_s;
            for (o, ms) in out.iter_mut().zip(self.meshes).filter(|(_, m)| m.shaft_on) {
                ms.add_shaft_orders(o, (cp, sp), wp);
            }
        }
    }

    /// The forcing of every mesh at the grid's next instant under their shared speed profile:
    /// the profile's state, the shaft and mesh phasors, the stiffness phase and the torque once
    /// for all meshes; each mesh's harmonics as [`Mesh::excitation_swept`] sums them.
    #[inline(always)]
    fn next_swept(&mut self, p: &SpeedProfile, out: &mut [Excitation; L]) {
        let m0 = self.meshes[0];
        let t = self.t0_s + self.k as f64 * self.dt_s;
        self.k += 1;
        let (theta_p, wp, ap) = p.state_hinted(t, &mut self.hint);
        let z = m0.z_pinion;
        let (theta_m, wm, am) = (z * theta_p, z * wp, z * ap);
        let (sp, cp) = theta_p.sin_cos();
        let (c1, s1) = phasor_power(cp, sp, z as u32);
        let (mut e, mut ed, mut edd) = ([0.0; L], [0.0; L], [0.0; L]);
        // One harmonic h of angle θ at rate ω, acceleration ω̇, as excitation_swept's `add`.
        let add = |l: usize,
                   (e, ed, edd): (&mut [f64; L], &mut [f64; L], &mut [f64; L]),
                   h: f64,
                   (c, s): (f64, f64),
                   (a, b): (f64, f64),
                   w: f64,
                   acc: f64| {
            let v = a * c - b * s;
            let q = a * s + b * c;
            e[l] += v;
            ed[l] -= h * w * q;
            edd[l] -= h * h * w * w * v + h * acc * q;
        };
        let (mut cn, mut sn) = (c1, s1);
        for (n, hm) in self.harmonics.iter().enumerate() {
            for l in 0..L {
                if hm.on[l] {
                    let ab = (hm.a[l], hm.b[l]);
                    add(
                        l,
                        (&mut e, &mut ed, &mut edd),
                        n as f64 + 1.0,
                        (cn, sn),
                        ab,
                        wm,
                        am,
                    );
                }
            }
            let c_next = cn * c1 - sn * s1;
            sn = sn * c1 + cn * s1;
            cn = c_next;
        }
        let u = (theta_m / (2.0 * PI)).rem_euclid(1.0);
        let base = m0.schedule.torque_nm(t);
        let (sp2, cp2) = (2.0 * sp * cp, cp * cp - sp * sp);
        for (l, (o, ms)) in out.iter_mut().zip(self.meshes).enumerate() {
            let mut k = ms.stiffness_at(u, c1);
            let mut tp = base;
            if ms.shaft_on {
                add(
                    l,
                    (&mut e, &mut ed, &mut edd),
                    1.0,
                    (cp, sp),
                    ms.runout[0],
                    wp,
                    ap,
                );
                add(
                    l,
                    (&mut e, &mut ed, &mut edd),
                    2.0,
                    (cp2, sp2),
                    ms.runout[1],
                    wp,
                    ap,
                );
                k *= 1.0 + ms.gamma * cp;
                tp *= 1.0 + ms.beta * sp2;
            }
            *o = Excitation {
                e_m: e[l],
                edot_m_s: ed[l],
                eddot_m_s2: edd[l],
                k_n_per_m: k,
                tp_nm: tp,
                tg_nm: ms.gear_torque_nm(base),
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::params::ShaftTerms;

    fn model() -> GearModel {
        let m = GearModel::from_toml_str(
            include_str!("../../models/hypoid-9x43.toml"),
            std::path::Path::new("hypoid-9x43.toml"),
        )
        .unwrap();
        m.with_shaft_terms(ShaftTerms {
            runout_m: [3e-6, 1e-6],
            stiffness_mod_gamma: 0.05,
            ..*m.shaft_terms()
        })
        .unwrap()
    }

    #[test]
    fn a_profile_that_holds_its_speed_gives_the_constant_speed_excitation() {
        let m = model();
        let op = OperatingPoint::constant(2304.0, 100.0).unwrap();
        let flat = op
            .clone()
            .with_speed_profile(Some(SpeedProfile::new(&[(0.0, 2304.0)]).unwrap()));
        let (a, b) = (Mesh::new(&m, &op), Mesh::new(&m, &flat));
        for t in [0.0, 1e-4, 0.0371, 0.5, 2.0] {
            let (x, y) = (a.excitation(t), b.excitation(t));
            for (u, v, scale) in [
                (x.e_m, y.e_m, 1e-4),
                (x.edot_m_s, y.edot_m_s, 1.0),
                (x.eddot_m_s2, y.eddot_m_s2, 1e4),
                (x.k_n_per_m, y.k_n_per_m, 1e8),
                (x.tp_nm, y.tp_nm, 100.0),
            ] {
                assert!((u - v).abs() < 1e-9 * scale, "t = {t}: {u} vs {v}");
            }
        }
    }

    #[test]
    fn swept_excitation_derivatives_are_those_of_its_error() {
        // ė and ë must be the time derivatives of e along a ramp, including the Ω̇ term (a ramp
        // this steep, 2600 rpm in 50 ms, makes that term ~1.5 % of ë: its loss fails the check).
        let m = model();
        let p = SpeedProfile::new(&[(0.0, 1300.0), (0.05, 3900.0)]).unwrap();
        let op = OperatingPoint::constant(1300.0, 100.0)
            .unwrap()
            .with_speed_profile(Some(p));
        let mesh = Mesh::new(&m, &op);
        let h = 1e-7;
        for t in [0.01, 0.0277, 0.044] {
            let (a, b, c) = (
                mesh.excitation(t - h),
                mesh.excitation(t),
                mesh.excitation(t + h),
            );
            let ed = (c.e_m - a.e_m) / (2.0 * h);
            let edd = (c.edot_m_s - a.edot_m_s) / (2.0 * h);
            assert!(
                (ed - b.edot_m_s).abs() < 1e-5 * b.edot_m_s.abs().max(1e-3),
                "t = {t}: ė {} vs finite difference {ed}",
                b.edot_m_s
            );
            assert!(
                (edd - b.eddot_m_s2).abs() < 1e-4 * b.eddot_m_s2.abs().max(10.0),
                "t = {t}: ë {} vs finite difference {edd}",
                b.eddot_m_s2
            );
        }
    }
}
