//! Fixed-step integrators: classical RK4 and Runge–Kutta–Gill, for systems whose forcing is
//! evaluated once per distinct stage time (t, t + h/2, t + h) and reused across stages.
//!
//! States are `nalgebra::SVector`s on the stack: a step allocates nothing.

use nalgebra::SVector;

use crate::model::params::Integrator;

/// A forced ODE ẏ = f(y, exc(t)) whose time dependence enters only through an excitation value.
///
/// Splitting the forcing out lets a step evaluate it three times (t, t + h/2, t + h) instead of
/// four, and the `t + h` value is reused as the next step's `t` value.
pub trait ForcedSystem<const N: usize> {
    /// The forcing at one instant.
    type Exc: Copy;
    /// The forcing at time t, s.
    fn excitation(&self, t_s: f64) -> Self::Exc;
    /// The derivative ẏ at state y under forcing `exc`.
    fn rhs(&self, y: &SVector<f64, N>, exc: &Self::Exc) -> SVector<f64, N>;
    /// The forcing at t0 + k·dt for k = 0 … out.len() − 1. The default calls [`excitation`]
    /// per instant; a system can do it faster in bulk (e.g. rotating phasors).
    ///
    /// [`excitation`]: ForcedSystem::excitation
    fn excitation_grid(&self, t0_s: f64, dt_s: f64, out: &mut [Self::Exc]) {
        for (k, o) in out.iter_mut().enumerate() {
            *o = self.excitation(t0_s + k as f64 * dt_s);
        }
    }
}

/// Steps integrated per batch of forcing evaluations (the grid holds 2·CHUNK + 1 instants).
pub const CHUNK_STEPS: usize = 128;

/// One classical RK4 step of size h from y, given the forcing at t, t + h/2 and t + h.
#[inline]
pub fn rk4_step<S: ForcedSystem<N>, const N: usize>(
    sys: &S,
    y: &SVector<f64, N>,
    h: f64,
    exc: [&S::Exc; 3],
) -> SVector<f64, N> {
    let k1 = sys.rhs(y, exc[0]);
    let k2 = sys.rhs(&(y + k1 * (0.5 * h)), exc[1]);
    let k3 = sys.rhs(&(y + k2 * (0.5 * h)), exc[1]);
    let k4 = sys.rhs(&(y + k3 * h), exc[2]);
    y + (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0)
}

/// One Runge–Kutta–Gill step of size h (Gill 1951), given the forcing at t, t + h/2 and t + h.
#[inline]
pub fn gill_step<S: ForcedSystem<N>, const N: usize>(
    sys: &S,
    y: &SVector<f64, N>,
    h: f64,
    exc: [&S::Exc; 3],
) -> SVector<f64, N> {
    let r = std::f64::consts::FRAC_1_SQRT_2;
    let k1 = sys.rhs(y, exc[0]) * h;
    let k2 = sys.rhs(&(y + k1 * 0.5), exc[1]) * h;
    let k3 = sys.rhs(&(y + k1 * (r - 0.5) + k2 * (1.0 - r)), exc[1]) * h;
    let k4 = sys.rhs(&(y - k2 * r + k3 * (1.0 + r)), exc[2]) * h;
    y + (k1 + k2 * (2.0 - 2.0 * r) + k3 * (2.0 + 2.0 * r) + k4) / 6.0
}

/// One step of the chosen method.
#[inline]
pub fn step<S: ForcedSystem<N>, const N: usize>(
    method: Integrator,
    sys: &S,
    y: &SVector<f64, N>,
    h: f64,
    exc: [&S::Exc; 3],
) -> SVector<f64, N> {
    match method {
        Integrator::Rk4 => rk4_step(sys, y, h, exc),
        Integrator::Gill => gill_step(sys, y, h, exc),
    }
}

/// Integrates from t0 over `n_steps` steps of size h, calling `observe(i, t, y, exc)` at every
/// step boundary (i = 0 … n_steps) and stopping early when it returns `false`.
///
/// Stage times are computed as t0 + i·h (no accumulated round-off in t).
pub fn integrate<S: ForcedSystem<N>, const N: usize>(
    method: Integrator,
    sys: &S,
    t0_s: f64,
    y0: SVector<f64, N>,
    h: f64,
    n_steps: usize,
    mut observe: impl FnMut(usize, f64, &SVector<f64, N>, &S::Exc) -> bool,
) -> SVector<f64, N> {
    let mut y = y0;
    let e0 = sys.excitation(t0_s);
    if !observe(0, t0_s, &y, &e0) {
        return y;
    }
    // Forcing at every half step of a chunk, computed in one batch, in a stack buffer.
    let mut grid = [e0; 2 * CHUNK_STEPS + 1];
    let mut i = 0;
    while i < n_steps {
        let m = CHUNK_STEPS.min(n_steps - i);
        let g = &mut grid[..2 * m + 1];
        sys.excitation_grid(t0_s + i as f64 * h, 0.5 * h, g);
        for j in 0..m {
            y = step(
                method,
                sys,
                &y,
                h,
                [&g[2 * j], &g[2 * j + 1], &g[2 * j + 2]],
            );
            let t1 = t0_s + (i + j + 1) as f64 * h;
            if !observe(i + j + 1, t1, &y, &g[2 * j + 2]) {
                return y;
            }
        }
        i += m;
    }
    y
}

/// RK4's stability polynomial R(z) = 1 + z + z²/2 + z³/6 + z⁴/24, magnitude at z = (re, im).
fn rk4_amplification(re: f64, im: f64) -> f64 {
    // Horner in complex arithmetic.
    let coeffs = [1.0 / 24.0, 1.0 / 6.0, 0.5, 1.0, 1.0];
    let (mut pr, mut pi) = (0.0, 0.0);
    for c in coeffs {
        let nr = pr * re - pi * im + c;
        let ni = pr * im + pi * re;
        pr = nr;
        pi = ni;
    }
    (pr * pr + pi * pi).sqrt()
}

/// Largest step h for which RK4 (and RK-Gill, same polynomial on linear problems) is stable on
/// a damped oscillator of natural angular frequency `omega_n_rad_s` and damping ratio `zeta`, s.
pub fn rk4_max_stable_step(omega_n_rad_s: f64, zeta: f64) -> f64 {
    let zeta = zeta.clamp(0.0, 1.0);
    let (lr, li) = (
        -zeta * omega_n_rad_s,
        (1.0 - zeta * zeta).sqrt() * omega_n_rad_s,
    );
    let unstable = |h: f64| rk4_amplification(lr * h, li * h) > 1.0 + 1e-12;
    // Scan for the first unstable step, then bisect: the stable set along the ray is [0, h*].
    let h_scan = 4.0 / omega_n_rad_s;
    let n = 4000;
    let mut lo = 0.0;
    let mut hi = h_scan;
    for i in 1..=n {
        let h = h_scan * i as f64 / n as f64;
        if unstable(h) {
            hi = h;
            break;
        }
        lo = h;
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if unstable(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    lo
}
