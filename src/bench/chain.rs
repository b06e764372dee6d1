//! The bench's sensor chain at the model rate: the quantities of one model step that the sensors
//! read, the speed-drift time warp from model to bench time, and each channel's path (housing
//! modes, torque low-passes, microphone delays, tacho) into its decimator; the channel order of
//! the paper bench layout.

use crate::bench::housing::Housing;
use crate::bench::tacho::TachoRenderer;
use crate::dsp::filter::{Biquad, Decimator, DelayLine};

/// The quantities of one model step that the sensors read.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Quantities {
    pub(super) f_dyn_n: f64,
    pub(super) tp_nm: f64,
    pub(super) tg_nm: f64,
    pub(super) theta_rel_rad: f64,
    pub(super) contact: f64,
}

impl Quantities {
    fn lerp(a: &Quantities, b: &Quantities, u: f64) -> Quantities {
        let l = |x: f64, y: f64| x + u * (y - x);
        Quantities {
            f_dyn_n: l(a.f_dyn_n, b.f_dyn_n),
            tp_nm: l(a.tp_nm, b.tp_nm),
            tg_nm: l(a.tg_nm, b.tg_nm),
            theta_rel_rad: l(a.theta_rel_rad, b.theta_rel_rad),
            contact: if u < 0.5 { a.contact } else { b.contact },
        }
    }
}

/// Channel order of the paper bench layout.
pub(super) const N_CH: usize = 11;
pub(super) const CH_ACC: usize = 0;
pub(super) const CH_TORQUE: usize = 3;
pub(super) const CH_MIC: usize = 6;
pub(super) const CH_TACHO: usize = 10;

/// Per-phase contact counters: (samples, separated, back).
pub(super) type ContactCount = (u64, u64, u64);

/// One synthesis's sensor chain: each model step, warped to bench time, through the housing
/// modes, torque low-passes, microphone delays and tacho into the channels' decimators, with the
/// per-phase contact counts.
pub(super) struct Chain<'a> {
    pub(super) housing: &'a Housing,
    pub(super) h: f64,
    pub(super) lambda_p: f64,
    pub(super) lambda_g: f64,
    pub(super) modes: Vec<Biquad<2>>,
    pub(super) torque_lp: [Biquad<1>; 3],
    pub(super) mic_delay: Vec<DelayLine>,
    pub(super) tacho: TachoRenderer,
    pub(super) dec: Vec<Decimator>,
    pub(super) phase_bounds: Vec<(f64, f64)>,
    pub(super) contacts: Vec<ContactCount>,
    // Warp.
    pub(super) n_out: usize,
    pub(super) next_j: usize,
    pub(super) drift_a: f64,
    pub(super) drift_w: f64,
    pub(super) drift_phi: f64,
    pub(super) prev: Option<(f64, Quantities)>,
    pub(super) acc_r: Vec<f64>,
    pub(super) vel_r: Vec<f64>,
    pub(super) lean: bool,
}

impl Chain<'_> {
    /// Model time of bench time t: τ(t) = t + (A/ω)(cos φ − cos(ωt + φ)).
    pub(super) fn tau(&self, t: f64) -> f64 {
        if self.drift_a == 0.0 {
            t
        } else {
            t + self.drift_a / self.drift_w
                * (self.drift_phi.cos() - (self.drift_w * t + self.drift_phi).cos())
        }
    }

    pub(super) fn on_model(&mut self, tau_k: f64, q: Quantities) {
        while self.next_j < self.n_out {
            let tau_j = self.tau(self.next_j as f64 * self.h);
            if tau_j > tau_k {
                break;
            }
            let s = match &self.prev {
                Some((tp, qp)) if tau_j > *tp => {
                    Quantities::lerp(qp, &q, (tau_j - tp) / (tau_k - tp))
                }
                Some((_, qp)) if tau_j < tau_k => *qp,
                _ => q,
            };
            self.bench_sample(self.next_j, tau_j, &s);
            self.next_j += 1;
        }
        self.prev = Some((tau_k, q));
    }

    fn bench_sample(&mut self, j: usize, tau: f64, q: &Quantities) {
        let f_housing = self.housing.bearing_transmissibility * q.f_dyn_n;
        for (r, m) in self.modes.iter_mut().enumerate() {
            let [a, v] = m.step(f_housing);
            self.acc_r[r] = a;
            self.vel_r[r] = v;
        }
        let hs = self.housing;
        for (i, s) in hs.accelerometers.iter().enumerate() {
            let a: f64 = s
                .mode_gains
                .iter()
                .zip(&self.acc_r)
                .map(|(g, a)| g * a)
                .sum();
            self.dec[CH_ACC + i].push(a);
        }
        let ti = &hs.torque_input;
        let to = &hs.torque_output;
        let t_in = q.tp_nm + ti.mesh_transmissibility * q.f_dyn_n * self.lambda_p;
        let t_out = 0.5 * (q.tg_nm + to.mesh_transmissibility * q.f_dyn_n * self.lambda_g);
        let n_torque = if self.lean { 1 } else { 3 };
        for (c, x) in [t_in, t_out, t_out].into_iter().enumerate().take(n_torque) {
            let [y] = self.torque_lp[c].step(x);
            self.dec[CH_TORQUE + c].push(y);
        }
        let mics = if self.lean { 0 } else { hs.microphones.len() };
        for (i, m) in hs.microphones.iter().enumerate().take(mics) {
            let v: f64 = m
                .mode_gains
                .iter()
                .zip(&self.vel_r)
                .map(|(g, v)| g * v)
                .sum();
            let p = m.radiation_gain_pa_per_m_s * self.mic_delay[i].step(v);
            self.dec[CH_MIC + i].push(p);
        }
        if let Some(v) = self.tacho.step(j, q.theta_rel_rad) {
            self.dec[CH_TACHO].push(v);
        }
        // Contact statistics per phase (phase bounds in model time).
        if let Some(p) = self
            .phase_bounds
            .iter()
            .position(|&(a, b)| tau >= a && tau < b)
        {
            let c = &mut self.contacts[p];
            c.0 += 1;
            if q.contact == 0.0 {
                c.1 += 1;
            } else if q.contact < 0.0 {
                c.2 += 1;
            }
        }
    }
}
