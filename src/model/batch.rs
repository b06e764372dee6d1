//! Batched RK4: several draws of the 4-state model (same step, duration and operating point,
//! different stiffness, damping, error or backlash) integrated in lock-step, [`LANES`] draws per
//! group, the state held as struct-of-arrays.
//!
//! Each lane does what [`crate::model::simulate::run_with`] does for its draw, operation for
//! operation: the forcing of every half step is what the lane's own
//! [`Mesh::excitation_grid`](crate::model::mesh::Mesh::excitation_grid) gives over the same chunks
//! (at one constant speed the draws share the phasor rotations, and the next chunk's forcing is
//! produced between the steps of the current one; under a swept speed each lane's own grid), and
//! the right-hand side and the RK4 update keep the scalar path's order of floating-point
//! operations; where the scalar path branches (the backlash dead zone), a lane selects. No
//! multiply-add is fused (Rust never contracts `a * b + c`), so a lane's trajectory equals the
//! scalar one bit for bit on the same machine, and the tests hold it to round-off.
//!
//! The group's arithmetic is on `[f64; LANES]` arrays the compiler vectorizes; on x86-64 a copy
//! compiled for AVX2 is chosen at run time when the CPU has it. In that copy the lane arithmetic
//! compiles to packed instructions on 256-bit registers; no SIMD crate is needed.

use nalgebra::Vector4;

use crate::error::{Error, ModelError, Result};
use crate::model::integrate::CHUNK_STEPS;
use crate::model::mesh::{Excitation, LaneGrid, Mesh};
use crate::model::params::{DampingMode, GearModel, Integrator};
use crate::model::schedule::OperatingPoint;
use crate::model::simulate::{
    self, MAX_RUN_S, PairSystem, Trajectory, divergence_limit_m, equilibrium_state,
};

/// Draws integrated together in one group (four f64 lanes: one AVX2 register).
pub const LANES: usize = 4;

/// Four f64 lanes.
type V = [f64; LANES];

#[inline(always)]
fn splat(a: f64) -> V {
    [a; LANES]
}

#[inline(always)]
fn add(a: V, b: V) -> V {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3]]
}

#[inline(always)]
fn sub(a: V, b: V) -> V {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2], a[3] - b[3]]
}

#[inline(always)]
fn mul(a: V, b: V) -> V {
    [a[0] * b[0], a[1] * b[1], a[2] * b[2], a[3] * b[3]]
}

/// The group's forcing at one instant, one lane per draw (ë is not needed by the right-hand side).
#[derive(Clone, Copy, Default)]
struct ExcLanes {
    e: V,
    ed: V,
    k: V,
    tp: V,
    tg: V,
}

impl ExcLanes {
    /// The lanes from one instant's forcing of each draw.
    fn set(&mut self, g: &[Excitation; LANES]) {
        for (l, x) in g.iter().enumerate() {
            self.e[l] = x.e_m;
            self.ed[l] = x.edot_m_s;
            self.k[l] = x.k_n_per_m;
            self.tp[l] = x.tp_nm;
            self.tg[l] = x.tg_nm;
        }
    }
}

/// The per-lane constants of the right-hand side, as [`PairSystem::rhs`] uses them.
struct Lanes<'a> {
    sys: [&'a PairSystem; LANES],
    lambda_p: V,
    lambda_g: V,
    inv_jp: V,
    inv_jg: V,
    /// λp/Jp, grouped as the scalar right-hand side groups it.
    lp_inv_jp: V,
    /// λg/Jg.
    lg_inv_jg: V,
    half_b: V,
    neg_half_b: V,
    c: V,
    /// Whether any lane damps only in contact (then the damping is evaluated lane by lane).
    any_contact_only: bool,
}

impl<'a> Lanes<'a> {
    fn new(sys: [&'a PairSystem; LANES], models: [&GearModel; LANES]) -> Lanes<'a> {
        let lambda_p = models.map(|m| m.lambda_p_m());
        let lambda_g = models.map(|m| m.lambda_g_m());
        let inv_jp = models.map(|m| 1.0 / m.j_p_kg_m2());
        let inv_jg = models.map(|m| 1.0 / m.j_g_kg_m2());
        let half_b = sys.map(|s| s.mesh.half_backlash_m);
        Lanes {
            sys,
            lambda_p,
            lambda_g,
            inv_jp,
            inv_jg,
            lp_inv_jp: mul(lambda_p, inv_jp),
            lg_inv_jg: mul(lambda_g, inv_jg),
            half_b,
            neg_half_b: half_b.map(|h| -h),
            c: sys.map(|s| s.mesh.c_n_s_per_m),
            any_contact_only: models
                .iter()
                .any(|m| m.damping().mode == DampingMode::ContactOnly),
        }
    }

    /// [`PairSystem::rhs`] in every lane.
    #[inline(always)]
    fn rhs(&self, y: &[V; 4], exc: &ExcLanes) -> [V; 4] {
        let x = sub(
            sub(mul(self.lambda_p, y[0]), mul(self.lambda_g, y[2])),
            exc.e,
        );
        let xd = sub(
            sub(mul(self.lambda_p, y[1]), mul(self.lambda_g, y[3])),
            exc.ed,
        );
        // Mesh::dead_zone with selects: x − b/2 above b/2, x + b/2 below −b/2, else 0.
        let above = sub(x, self.half_b);
        let below = add(x, self.half_b);
        let mut dz: V = [0.0; LANES];
        for i in 0..LANES {
            dz[i] = if x[i] > self.half_b[i] {
                above[i]
            } else if x[i] < self.neg_half_b[i] {
                below[i]
            } else {
                0.0
            };
        }
        let mut c = self.c;
        if self.any_contact_only {
            for (ci, (s, &xi)) in c.iter_mut().zip(self.sys.iter().zip(&x)) {
                *ci = s.mesh.damping_at(xi);
            }
        }
        let f = add(mul(exc.k, dz), mul(c, xd));
        [
            y[1],
            sub(mul(exc.tp, self.inv_jp), mul(f, self.lp_inv_jp)),
            y[3],
            sub(mul(f, self.lg_inv_jg), mul(exc.tg, self.inv_jg)),
        ]
    }

    /// [`crate::model::integrate::rk4_step`] in every lane.
    #[inline(always)]
    fn rk4_step(&self, y: &[V; 4], h: f64, exc: [&ExcLanes; 3]) -> [V; 4] {
        let axpy = |y: &[V; 4], k: &[V; 4], s: f64| -> [V; 4] {
            let s = splat(s);
            [
                add(y[0], mul(k[0], s)),
                add(y[1], mul(k[1], s)),
                add(y[2], mul(k[2], s)),
                add(y[3], mul(k[3], s)),
            ]
        };
        let k1 = self.rhs(y, exc[0]);
        let k2 = self.rhs(&axpy(y, &k1, 0.5 * h), exc[1]);
        let k3 = self.rhs(&axpy(y, &k2, 0.5 * h), exc[1]);
        let k4 = self.rhs(&axpy(y, &k3, h), exc[2]);
        let two = splat(2.0);
        let w = splat(h / 6.0);
        let row = |r: usize| {
            add(
                y[r],
                mul(add(add(k1[r], mul(add(k2[r], k3[r]), two)), k4[r]), w),
            )
        };
        [row(0), row(1), row(2), row(3)]
    }
}

/// What the group's observer sees at a step boundary: the step index, the time, the state of
/// every lane (rows θp, θ̇p, θg, θ̇g) and each lane's forcing.
type GroupObserver<'o> = dyn FnMut(usize, f64, &[V; 4], [&Excitation; LANES]) -> bool + 'o;

/// The group's forcing over one chunk: per instant, each lane's [`Excitation`] (for the
/// observer) and the same values as lanes (for the right-hand side).
struct ChunkGrid {
    lanes: Vec<[Excitation; LANES]>,
    soa: Vec<ExcLanes>,
}

impl ChunkGrid {
    fn new() -> ChunkGrid {
        ChunkGrid {
            lanes: vec![[Excitation::default(); LANES]; 2 * CHUNK_STEPS + 1],
            soa: vec![ExcLanes::default(); 2 * CHUNK_STEPS + 1],
        }
    }

    #[inline(always)]
    fn fill_from(&mut self, k: usize, grid: &mut LaneGrid<LANES>) {
        let g = &mut self.lanes[k];
        grid.next(g);
        self.soa[k].set(g);
    }

    /// Every instant of a chunk from each lane's own [`Mesh::excitation_grid`].
    fn fill_per_lane(&mut self, meshes: [&Mesh; LANES], t0_s: f64, dt_s: f64, n: usize) {
        let mut lane = vec![Excitation::default(); n];
        for (l, mesh) in meshes.iter().enumerate() {
            mesh.excitation_grid(t0_s, dt_s, &mut lane);
            for (g, x) in self.lanes.iter_mut().zip(&lane) {
                g[l] = *x;
            }
        }
        for (o, g) in self.soa.iter_mut().zip(&self.lanes[..n]) {
            o.set(g);
        }
    }
}

/// Integrates one group from t = 0 over `n_steps` steps of size h, as
/// [`crate::model::integrate::integrate`] does each lane (the forcing of each chunk of
/// [`CHUNK_STEPS`] steps on its own grid of half steps), calling `observe` at every step
/// boundary and stopping when it returns `false`. At one constant speed the next chunk's
/// forcing is produced two instants per step of the current one.
#[inline(always)]
fn integrate_group_impl(
    lanes: &Lanes,
    y0: [Vector4<f64>; LANES],
    h: f64,
    n_steps: usize,
    observe: &mut GroupObserver,
) {
    let mut y: [V; 4] = std::array::from_fn(|r| std::array::from_fn(|l| y0[l][r]));
    let meshes = lanes.sys.map(|s| &s.mesh);
    let e0: [Excitation; LANES] = meshes.map(|m| m.excitation(0.0));
    if !observe(0, 0.0, &y, [&e0[0], &e0[1], &e0[2], &e0[3]]) {
        return;
    }
    let mut shared = LaneGrid::new(meshes);
    let mut bufs = [ChunkGrid::new(), ChunkGrid::new()];
    let chunk_len = |i: usize| CHUNK_STEPS.min(n_steps - i);
    if n_steps > 0 {
        let n0 = 2 * chunk_len(0) + 1;
        match &mut shared {
            Some(grid) => {
                grid.start(0.0, 0.5 * h);
                for k in 0..n0 {
                    bufs[0].fill_from(k, grid);
                }
            }
            None => bufs[0].fill_per_lane(meshes, 0.0, 0.5 * h, n0),
        }
    }
    let mut i = 0;
    let mut cur = 0;
    while i < n_steps {
        let m = chunk_len(i);
        let i_next = i + m;
        let n_next = if i_next < n_steps {
            2 * chunk_len(i_next) + 1
        } else {
            0
        };
        let [b0, b1] = &mut bufs;
        let (now, next) = if cur == 0 { (b0, b1) } else { (b1, b0) };
        let mut k_next = 0;
        if n_next > 0 {
            match &mut shared {
                Some(grid) => grid.start(i_next as f64 * h, 0.5 * h),
                None => next.fill_per_lane(meshes, i_next as f64 * h, 0.5 * h, n_next),
            }
        }
        let mut pipelined = shared.as_mut().filter(|_| n_next > 0);
        for j in 0..m {
            if let Some(grid) = pipelined.as_deref_mut() {
                for _ in 0..2 {
                    if k_next < n_next {
                        next.fill_from(k_next, grid);
                        k_next += 1;
                    }
                }
            }
            let s = &now.soa;
            y = lanes.rk4_step(&y, h, [&s[2 * j], &s[2 * j + 1], &s[2 * j + 2]]);
            let t1 = (i + j + 1) as f64 * h;
            let g = &now.lanes[2 * j + 2];
            if !observe(i + j + 1, t1, &y, [&g[0], &g[1], &g[2], &g[3]]) {
                return;
            }
        }
        if let Some(grid) = pipelined {
            while k_next < n_next {
                next.fill_from(k_next, grid);
                k_next += 1;
            }
        }
        i = i_next;
        cur = 1 - cur;
    }
}

/// The group integration compiled for AVX2 (and FMA, which is never used to fuse: results are
/// those of the portable copy).
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn integrate_group_avx2(
    lanes: &Lanes,
    y0: [Vector4<f64>; LANES],
    h: f64,
    n_steps: usize,
    observe: &mut GroupObserver,
) {
    integrate_group_impl(lanes, y0, h, n_steps, observe);
}

fn integrate_group(
    lanes: &Lanes,
    y0: [Vector4<f64>; LANES],
    h: f64,
    n_steps: usize,
    observe: &mut GroupObserver,
) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU was just checked for AVX2 and FMA.
        unsafe { integrate_group_avx2(lanes, y0, h, n_steps, observe) };
        return;
    }
    integrate_group_impl(lanes, y0, h, n_steps, observe);
}

/// Checks that every draw can share one lock-step run: at least one draw, all with RK4 at one step.
fn check_batch(models: &[GearModel]) -> Result<f64> {
    let Some(first) = models.first() else {
        return Err(Error::InvalidArgument {
            name: "models".into(),
            value: "0 draws".into(),
            allowed: "at least one draw".into(),
        });
    };
    let h = first.step_s();
    for (i, m) in models.iter().enumerate() {
        if m.integrator() != Integrator::Rk4 {
            return Err(Error::InvalidArgument {
                name: format!("models[{i}].integrator"),
                value: format!("{:?}", m.integrator()),
                allowed: "Rk4 (the batched integrator is classical RK4 only)".into(),
            });
        }
        if m.step_s() != h {
            return Err(Error::InvalidArgument {
                name: format!("models[{i}].step_s"),
                value: crate::error::fmt_num(m.step_s()),
                allowed: format!(
                    "the step of models[0], {} s (draws run in lock-step)",
                    crate::error::fmt_num(h)
                ),
            });
        }
    }
    Ok(h)
}

/// Runs every draw of `models` at `op` for `duration_s` from its static equilibrium, [`LANES`]
/// at a time, calling `observe(draw, system, t, state, forcing)` at every step of every draw
/// (t = 0 included), as [`simulate::run_with`] does for one draw. Returns one result per draw: a
/// draw that diverges stops being observed and gets its [`ModelError::Diverged`]; the others go on.
///
/// # Errors
/// [`Error::InvalidArgument`] for a duration out of range, no draws, a draw not on RK4, or draws
/// whose steps differ (the outer `Result`).
pub fn run_batch_with(
    models: &[GearModel],
    op: &OperatingPoint,
    duration_s: f64,
    observe: impl FnMut(usize, &PairSystem, f64, &Vector4<f64>, &Excitation),
) -> Result<Vec<Result<()>>> {
    crate::error::check_range("duration_s", duration_s, 1e-6, MAX_RUN_S, "s")?;
    run_batch_unchecked(models, op, duration_s, observe)
}

/// As [`run_batch_with`], for a caller that checked its own duration (the virtual bench runs
/// the model a few steps past the recording it was asked for, as
/// [`simulate::run_unchecked`] does).
///
/// # Errors
/// As [`run_batch_with`], but for the duration.
pub(crate) fn run_batch_unchecked(
    models: &[GearModel],
    op: &OperatingPoint,
    duration_s: f64,
    mut observe: impl FnMut(usize, &PairSystem, f64, &Vector4<f64>, &Excitation),
) -> Result<Vec<Result<()>>> {
    let h = check_batch(models)?;
    let n_steps = simulate::steps_for(duration_s, h);
    let systems: Vec<PairSystem> = models.iter().map(|m| PairSystem::new(m, op)).collect();
    let mut results: Vec<Result<()>> = Vec::with_capacity(models.len());
    for start in (0..models.len()).step_by(LANES) {
        let used = LANES.min(models.len() - start);
        // A short last group repeats its last draw in the spare lanes, unobserved.
        let idx: [usize; LANES] = std::array::from_fn(|l| start + l.min(used - 1));
        let lanes = Lanes::new(idx.map(|d| &systems[d]), idx.map(|d| &models[d]));
        let y0 = idx.map(|d| equilibrium_state(&models[d], op, &systems[d]));
        let limit = idx.map(|d| divergence_limit_m(&models[d], op));
        let mut failure: [Option<Error>; LANES] = Default::default();
        let mut live = used;
        integrate_group(&lanes, y0, h, n_steps, &mut |_, t, y, exc| {
            for l in 0..used {
                if failure[l].is_some() {
                    continue;
                }
                let s = lanes.sys[l];
                let yl = Vector4::new(y[0][l], y[1][l], y[2][l], y[3][l]);
                let (x, xd) = s.relative(&yl, exc[l]);
                if !(x.is_finite() && xd.is_finite() && yl[1].is_finite() && yl[3].is_finite())
                    || x.abs() > limit[l]
                {
                    failure[l] = Some(Error::Model(ModelError::Diverged {
                        t_s: t,
                        detail: format!(
                            "x = {x:e} m, ẋ = {xd:e} m/s (bound |x| ≤ {:e} m)",
                            limit[l]
                        ),
                    }));
                    live -= 1;
                    continue;
                }
                observe(start + l, s, t, &yl, exc[l]);
            }
            live > 0
        });
        results.extend(failure.into_iter().take(used).map(|f| match f {
            Some(e) => Err(e),
            None => Ok(()),
        }));
    }
    Ok(results)
}

/// Runs every draw of `models` at `op` for `duration_s` and records every step of each (then
/// decimates by `decimate` when > 1), as [`simulate::simulate`] does for one draw: one
/// trajectory, or the draw's divergence, per draw.
///
/// # Errors
/// As [`run_batch_with`] (the outer `Result`); a draw's own failure is its entry.
pub fn simulate_batch(
    models: &[GearModel],
    op: &OperatingPoint,
    duration_s: f64,
    decimate: usize,
) -> Result<Vec<Result<Trajectory>>> {
    let h = check_batch(models)?;
    let n = crate::model::stream::check_recorded_steps(duration_s, h)? + 1;
    let mut trajs: Vec<Trajectory> = models
        .iter()
        .map(|_| Trajectory::with_capacity(1.0 / h, n))
        .collect();
    let results = run_batch_with(models, op, duration_s, |d, sys, t, y, exc| {
        trajs[d].push(&sys.sample(t, y, exc));
    })?;
    Ok(results
        .into_iter()
        .zip(trajs)
        .map(|(r, tr)| r.map(|()| tr.decimated(decimate)))
        .collect())
}

/// Integrates [`LANES`] draws at `op` for `n_steps` RK4 steps from their static equilibria,
/// observing nothing, and returns each draw's final state (θp, θ̇p, θg, θ̇g): the batched
/// counterpart of [`crate::model::integrate::integrate`] with an observer that does nothing, for
/// timing the integrator alone.
///
/// # Errors
/// As [`run_batch_with`] for the draws.
pub fn integrate_lanes(
    models: &[GearModel; LANES],
    op: &OperatingPoint,
    n_steps: usize,
) -> Result<[Vector4<f64>; LANES]> {
    let h = check_batch(models)?;
    let systems: [PairSystem; LANES] = std::array::from_fn(|l| PairSystem::new(&models[l], op));
    let lanes = Lanes::new(
        std::array::from_fn(|l| &systems[l]),
        std::array::from_fn(|l| &models[l]),
    );
    let y0 = std::array::from_fn(|l| equilibrium_state(&models[l], op, &systems[l]));
    let mut last = [[0.0; LANES]; 4];
    integrate_group(&lanes, y0, h, n_steps, &mut |i, _, y, _| {
        if i == n_steps {
            last = *y;
        }
        true
    });
    Ok(std::array::from_fn(|l| {
        Vector4::new(last[0][l], last[1][l], last[2][l], last[3][l])
    }))
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    #[test]
    fn a_diverging_draw_gets_the_scalar_runs_error_at_the_same_time() {
        // 400 µs is twice RK4's stability limit here (as in simulate's own divergence test); a
        // larger backlash only shifts when each draw leaves its bound.
        let m = GearModel::load(Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/models/hypoid-9x43.toml"
        )))
        .expect("bundled model loads");
        let models: Vec<GearModel> = [0.1e-3, 0.3e-3]
            .iter()
            .map(|&b| {
                m.with_backlash_m(b)
                    .expect("backlash in range")
                    .with_step_unchecked(400e-6)
            })
            .collect();
        let op = OperatingPoint::constant(1311.0, 284.0).expect("paper operating point");
        let batched = run_batch_with(&models, &op, 1.0, |_, _, _, _, _| {}).expect("valid batch");
        for (m, r) in models.iter().zip(&batched) {
            let scalar = simulate::run_with(m, &op, 1.0, |_, _, _, _| {});
            match (r, &scalar) {
                (
                    Err(Error::Model(ModelError::Diverged { t_s, .. })),
                    Err(Error::Model(ModelError::Diverged { t_s: t_scalar, .. })),
                ) => assert_eq!(t_s, t_scalar),
                other => panic!("expected two divergences, got {other:?}"),
            }
        }
    }
}
