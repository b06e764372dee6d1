//! Nonlinear-dynamics descriptors of a run: Poincaré section strobed at the forcing period,
//! periodicity (period-n up to 64, tolerating slow drift, else aperiodic), time fractions
//! separated and on the back flank, the largest Lyapunov exponent, and RMS/peak levels; plus
//! parameter sweeps (bifurcation diagrams) run in parallel.
//!
//! One classifier names every run's regime, whichever command asks ([`case_descriptors`] for a
//! recorded run, [`analyse`] for a sweep point):
//!
//! | label | when |
//! |---|---|
//! | `period-n` | every section point within [`POINT_TOLERANCE`] of its class mod n, or the classes drift slowly by at most [`DRIFT_TOLERANCE`] ([`Descriptors::period_drift`]) |
//! | `aperiodic` | no period ≤ 64 and λ1 not computed |
//! | `quasi-periodic` / `chaotic` / `long-period/unsettled` | no period, λ1 ≈ 0 / > +threshold / < −threshold |
//! | `non-stationary` | the torque or speed changes inside the analysed window: no steady state to name |
//! | `too short to tell` | fewer than [`MIN_SECTION_POINTS`] section points |

use crate::error::ModelError;
use nalgebra::{Vector2, Vector4};
use rayon::prelude::*;
use serde::Serialize;

use crate::error::Result;
use crate::model::integrate::{self, ForcedSystem};
use crate::model::mesh::{Contact, Mesh};
use crate::model::params::GearModel;
use crate::model::schedule::{OperatingPoint, TorqueSchedule};
use crate::model::simulate::{self, PairSystem, ReducedSystem};

/// Longest period the regime classifier looks for, forcing periods.
pub const MAX_PERIOD: usize = 64;
/// Two Poincaré points are the same when their distance, relative to the attractor's extent in
/// x and ẋ, is below this. Fixed-step RK4 drops to order ~2 where the trajectory crosses the
/// dead zone's kinks, and where the kink falls within a step changes from period to period: at
/// 5 µs this jitters the section points of a settled orbit by up to ~2e-4 of the extent
/// (measured at 3135 rpm / 76.5 N·m, b = 1 mm: 1.1e-4 m/s of 0.57 m/s, falling ~3.5× per step
/// halving). The tolerance sits 5× above that.
pub const POINT_TOLERANCE: f64 = 1e-3;
/// Largest spread of a residue class mod n (relative to the attractor's extent) that still counts
/// as period n when the class moves slowly ([`SLOW_DRIFT`]): a period-4 orbit at 3686 rpm /
/// 96 N·m, b = 0.6 mm with contact-only damping wobbles by ~0.2 % of the extent over 48 periods,
/// which the exact test reads as period-48. 2 % keeps the four points of that orbit (7 % apart)
/// distinct classes.
pub const DRIFT_TOLERANCE: f64 = 0.02;
/// A class drifts slowly when its mean step between consecutive members is at most this fraction
/// of its spread (a linear drift over m members steps 1/m of it, a 12-period wobble ~0.26); a
/// period-2n orbit read at period n alternates and steps its full spread every time.
pub const SLOW_DRIFT: f64 = 0.5;
/// Fewer section points than this: `too short to tell` (periods up to 4 need 9).
pub const MIN_SECTION_POINTS: usize = 9;
/// Fewer section points than this leave periods above 16 untested: the descriptors carry a
/// warning ([`Descriptors::warning`]).
pub const WARN_BELOW_POINTS: usize = 33;

/// Steady-state regime of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Regime {
    /// Repeats every n forcing periods (n = 1 is the ellipse of the paper's Fig. 4).
    Periodic {
        /// Period, in forcing periods.
        n: usize,
    },
    /// No period ≤ the longest testable one and no largest Lyapunov exponent to tell
    /// quasi-periodic from chaotic.
    Aperiodic {
        /// Longest period tested.
        tested_up_to: usize,
    },
    /// No period ≤ the longest testable one, largest Lyapunov exponent ≈ 0.
    QuasiPeriodic {
        /// Longest period tested.
        tested_up_to: usize,
    },
    /// No period found and a positive largest Lyapunov exponent.
    Chaotic {
        /// Longest period tested.
        tested_up_to: usize,
    },
    /// No period found, but a clearly negative largest Lyapunov exponent: the attractor is a
    /// periodic orbit longer than the longest period tested, or the run ended before the
    /// transient died out (run longer).
    LongPeriodOrUnsettled {
        /// Longest period tested.
        tested_up_to: usize,
    },
    /// Too few post-transient forcing periods to say.
    Undetermined {
        /// Poincaré points available.
        points: usize,
    },
    /// The torque or the speed changes inside the analysed window (a drive → coast reversal, a
    /// run-up): a strobe across it mixes regimes, there is no steady state to name.
    NonStationary,
}

impl Regime {
    /// Short label for tables: `period-1`, `aperiodic`, `quasi-periodic`, `chaotic`,
    /// `long-period/unsettled`, `non-stationary`, `too short to tell`.
    pub fn label(&self) -> String {
        match self {
            Regime::Periodic { n } => format!("period-{n}"),
            Regime::Aperiodic { .. } => "aperiodic".into(),
            Regime::QuasiPeriodic { .. } => "quasi-periodic".into(),
            Regime::Chaotic { .. } => "chaotic".into(),
            Regime::LongPeriodOrUnsettled { .. } => "long-period/unsettled".into(),
            Regime::Undetermined { .. } => "too short to tell".into(),
            Regime::NonStationary => "non-stationary".into(),
        }
    }
}

/// What a run's steady state looks like, in SI units.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Descriptors {
    /// Steady-state regime.
    pub regime: Regime,
    /// Distinct Poincaré points (capped at MAX_PERIOD + 1).
    pub distinct_points: usize,
    /// For a periodic regime: the largest distance of a section point from the last point of its
    /// class mod n, relative to the attractor's extent (below [`POINT_TOLERANCE`]: exact; up to
    /// [`DRIFT_TOLERANCE`]: a slowly drifting orbit). 0 otherwise.
    pub period_drift: f64,
    /// Longest period the section was long enough to test.
    pub tested_up_to: usize,
    /// Forcing period the section is strobed at, s.
    pub forcing_period_s: f64,
    /// Time analysed after the transient, s.
    pub analysed_s: f64,
    /// Fraction of time with the teeth separated (|x| ≤ b/2).
    pub separated_fraction: f64,
    /// Fraction of time on the back flank (x < −b/2).
    pub back_flank_fraction: f64,
    /// Largest Lyapunov exponent, 1/s (None when not computed).
    pub lyapunov_per_s: Option<f64>,
    /// Mean of x, m.
    pub x_mean_m: f64,
    /// Standard deviation of x, m.
    pub x_std_m: f64,
    /// Peak-to-peak of x, m.
    pub x_peak_to_peak_m: f64,
    /// RMS of ẋ, m/s.
    pub xdot_rms_m_s: f64,
    /// Peak |ẋ|, m/s.
    pub xdot_peak_m_s: f64,
    /// RMS of F/Fm (Fm = mean mesh force at the mean input torque).
    pub force_ratio_rms: f64,
    /// Peak |F/Fm|.
    pub force_ratio_peak: f64,
    /// Mean mesh force Fm used for the ratios, N.
    pub mean_mesh_force_n: f64,
    /// Poincaré section points (x m, ẋ m/s), post-transient.
    pub poincare: Vec<[f64; 2]>,
}

/// Options of the descriptor analysis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AnalysisOptions {
    /// Time skipped before analysis, s (default: half the run).
    pub transient_s: f64,
    /// Compute the largest Lyapunov exponent (doubles the cost of a run).
    pub lyapunov: bool,
}

/// Streaming accumulator fed every step after the transient.
#[derive(Debug, Clone)]
struct Accumulator {
    transient_s: f64,
    period_s: f64,
    half_b: f64,
    next_strobe: u64,
    strobe_offset_s: f64,
    prev_t: Option<f64>,
    n: u64,
    sep: u64,
    back: u64,
    sum_x: f64,
    sum_x2: f64,
    x_min: f64,
    x_max: f64,
    sum_v2: f64,
    v_peak: f64,
    sum_f2: f64,
    f_peak: f64,
    fm: f64,
    t_first: f64,
    t_last: f64,
    points: Vec<[f64; 2]>,
}

impl Accumulator {
    fn new(transient_s: f64, period_s: f64, strobe_offset_s: f64, half_b: f64, fm: f64) -> Self {
        Accumulator {
            transient_s,
            period_s,
            half_b,
            next_strobe: ((transient_s - strobe_offset_s) / period_s).ceil().max(0.0) as u64,
            strobe_offset_s,
            prev_t: None,
            n: 0,
            sep: 0,
            back: 0,
            sum_x: 0.0,
            sum_x2: 0.0,
            x_min: f64::INFINITY,
            x_max: f64::NEG_INFINITY,
            sum_v2: 0.0,
            v_peak: 0.0,
            sum_f2: 0.0,
            f_peak: 0.0,
            fm,
            t_first: f64::NAN,
            t_last: f64::NAN,
            points: Vec::new(),
        }
    }

    /// Feeds one step; `strobe(ts)` returns (x, ẋ) at a strobe time ts inside (previous t, t],
    /// integrated exactly from the previous step's state.
    fn push(
        &mut self,
        t: f64,
        x: f64,
        v: f64,
        force: f64,
        strobe: &mut dyn FnMut(f64) -> [f64; 2],
    ) {
        if t + 1e-12 < self.transient_s {
            self.prev_t = Some(t);
            return;
        }
        if self.n == 0 {
            self.t_first = t;
        }
        self.t_last = t;
        self.n += 1;
        if x.abs() <= self.half_b {
            self.sep += 1;
        } else if x < -self.half_b {
            self.back += 1;
        }
        self.sum_x += x;
        self.sum_x2 += x * x;
        self.x_min = self.x_min.min(x);
        self.x_max = self.x_max.max(x);
        self.sum_v2 += v * v;
        self.v_peak = self.v_peak.max(v.abs());
        let r = if self.fm != 0.0 { force / self.fm } else { 0.0 };
        self.sum_f2 += r * r;
        self.f_peak = self.f_peak.max(r.abs());
        // Strobe: a partial RK step from the previous state to each strobe time (interpolating
        // between steps would blur the section where the field has kinks — stiffness switches,
        // contact loss — and turn a period-1 orbit into a fake long period).
        if let Some(t0) = self.prev_t {
            loop {
                let ts = self.next_strobe as f64 * self.period_s + self.strobe_offset_s;
                if ts > t + 1e-12 {
                    break;
                }
                if ts + 1e-12 >= t0 {
                    self.points.push(strobe(ts));
                }
                self.next_strobe += 1;
            }
        }
        self.prev_t = Some(t);
    }

    fn finish(self, steady: Steadiness, lyapunov_per_s: Option<f64>) -> Descriptors {
        let n = self.n.max(1) as f64;
        let mean = self.sum_x / n;
        let var = (self.sum_x2 / n - mean * mean).max(0.0);
        let c = classify(&self.points, self.x_max - self.x_min, self.v_peak);
        let regime = match (steady, lyapunov_per_s) {
            (Steadiness::Changing, _) => Regime::NonStationary,
            (Steadiness::Steady, Some(l)) => refine(c.regime, c.drift, l, self.period_s),
            (Steadiness::Steady, None) => c.regime,
        };
        Descriptors {
            regime,
            distinct_points: c.distinct_points,
            period_drift: c.drift,
            tested_up_to: c.tested_up_to,
            forcing_period_s: self.period_s,
            analysed_s: if self.n > 0 {
                self.t_last - self.t_first
            } else {
                0.0
            },
            separated_fraction: self.sep as f64 / n,
            back_flank_fraction: self.back as f64 / n,
            lyapunov_per_s,
            x_mean_m: mean,
            x_std_m: var.sqrt(),
            x_peak_to_peak_m: if self.n > 0 {
                self.x_max - self.x_min
            } else {
                0.0
            },
            xdot_rms_m_s: (self.sum_v2 / n).sqrt(),
            xdot_peak_m_s: self.v_peak,
            force_ratio_rms: (self.sum_f2 / n).sqrt(),
            force_ratio_peak: self.f_peak,
            mean_mesh_force_n: self.fm,
            poincare: self.points,
        }
    }
}

/// An exponent counts as non-zero beyond ±2 % of the forcing frequency: numerical noise on a
/// quasi-periodic orbit stays far below that, while the chaotic windows of this model show
/// exponents of tens to hundreds per second.
pub fn chaos_threshold_per_s(forcing_period_s: f64) -> f64 {
    0.02 / forcing_period_s
}

/// The descriptors with a largest Lyapunov exponent added; an aperiodic regime becomes chaotic
/// when the exponent is above [`chaos_threshold_per_s`].
pub fn with_lyapunov(mut d: Descriptors, lyapunov_per_s: f64) -> Descriptors {
    d.lyapunov_per_s = Some(lyapunov_per_s);
    d.regime = refine(d.regime, d.period_drift, lyapunov_per_s, d.forcing_period_s);
    d
}

/// An aperiodic section read with the largest Lyapunov exponent: above +threshold chaotic,
/// below −threshold a long-period or unsettled orbit, in between quasi-periodic. A drifting
/// (not exact) period with a positive exponent is chaotic too.
fn refine(r: Regime, drift: f64, lyapunov_per_s: f64, forcing_period_s: f64) -> Regime {
    let th = chaos_threshold_per_s(forcing_period_s);
    match r {
        Regime::Aperiodic { tested_up_to } if lyapunov_per_s > th => {
            Regime::Chaotic { tested_up_to }
        }
        Regime::Aperiodic { tested_up_to } if lyapunov_per_s < -th => {
            Regime::LongPeriodOrUnsettled { tested_up_to }
        }
        Regime::Aperiodic { tested_up_to } => Regime::QuasiPeriodic { tested_up_to },
        Regime::Periodic { .. } if drift >= POINT_TOLERANCE && lyapunov_per_s > th => {
            Regime::Chaotic {
                tested_up_to: MAX_PERIOD,
            }
        }
        r => r,
    }
}

/// Whether the torque and the speed stay put over the analysed window.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Steadiness {
    /// Constant torque and speed from the end of the transient to the end of the run.
    Steady,
    /// The torque or the speed changes inside the window.
    Changing,
}

/// Whether `op`'s torque and speed stay constant over [t0_s, t1_s] (sampled at a quarter of the
/// schedule's transition time or finer, so no torque change is stepped over).
pub fn steadiness(op: &OperatingPoint, t0_s: f64, t1_s: f64) -> Steadiness {
    let span = (t1_s - t0_s).max(0.0);
    let fine = match &op.torque {
        TorqueSchedule::Cycle { transition_s, .. } if *transition_s > 0.0 => 0.25 * transition_s,
        _ => span,
    };
    let step = fine.min(span / 1000.0);
    let n = if step > 0.0 {
        ((span / step).ceil() as usize).min(1_000_000)
    } else {
        1
    };
    let at = |k: usize| t0_s + span * k as f64 / n.max(1) as f64;
    let tq0 = op.torque.torque_nm(t0_s);
    let rpm = |t: f64| {
        op.speed_profile
            .as_ref()
            .map_or(op.speed_rpm, |p| p.rpm_at(t))
    };
    let rpm0 = rpm(t0_s);
    let moved = (0..=n).any(|k| {
        let t = at(k);
        (op.torque.torque_nm(t) - tq0).abs() > 1e-9 * tq0.abs().max(1.0)
            || (rpm(t) - rpm0).abs() > 1e-9 * rpm0.abs().max(1.0)
    });
    if moved {
        Steadiness::Changing
    } else {
        Steadiness::Steady
    }
}

/// Whether [`case_descriptors`] computes the largest Lyapunov exponent (it doubles the cost).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lyapunov {
    /// Compute it (only over a steady window: across a torque change it means nothing).
    Compute,
    /// Skip it: an aperiodic section is then labelled `aperiodic`.
    Skip,
}

/// The descriptors of a recorded full-rate run, the one way `simulate` and `paper` name a
/// regime: [`descriptors_of`], then the largest Lyapunov exponent when asked and the window is
/// steady.
///
/// # Errors
/// As [`largest_lyapunov_per_s`].
pub fn case_descriptors(
    traj: &simulate::Trajectory,
    model: &GearModel,
    op: &OperatingPoint,
    transient_s: f64,
    lyapunov: Lyapunov,
) -> Result<Descriptors> {
    let d = descriptors_of(traj, model, op, transient_s);
    let duration_s = traj.t_s.last().copied().unwrap_or(0.0);
    finish_case(d, model, op, (transient_s, duration_s), lyapunov)
}

/// The rest of [`case_descriptors`] for descriptors computed as the run went
/// ([`DescriptorStream`]): the largest Lyapunov exponent when asked and the window after
/// `transient_s` (of `duration_s`) is steady.
///
/// # Errors
/// As [`largest_lyapunov_per_s`].
pub fn finish_case(
    d: Descriptors,
    model: &GearModel,
    op: &OperatingPoint,
    (transient_s, duration_s): (f64, f64),
    lyapunov: Lyapunov,
) -> Result<Descriptors> {
    let skip = matches!(
        d.regime,
        Regime::NonStationary | Regime::Undetermined { .. }
    );
    if lyapunov == Lyapunov::Compute && !skip {
        let l = largest_lyapunov_per_s(model, op, transient_s, duration_s)?;
        return Ok(with_lyapunov(d, l));
    }
    Ok(d)
}

impl Descriptors {
    /// A warning for people when the section is too short to test every period, else None.
    pub fn warning(&self) -> Option<String> {
        let points = self.poincare.len();
        match self.regime {
            Regime::NonStationary => None,
            Regime::Undetermined { .. } => Some(format!(
                "too short to tell: {points} Poincaré points after the transient, at least {MIN_SECTION_POINTS} needed ({:.3} s more of steady run)",
                (MIN_SECTION_POINTS - points.min(MIN_SECTION_POINTS)) as f64
                    * self.forcing_period_s
            )),
            _ if points < WARN_BELOW_POINTS => Some(format!(
                "only {points} Poincaré points after the transient: periods tested up to {} of {MAX_PERIOD}; a run {:.3} s longer tests up to 16",
                self.tested_up_to,
                (WARN_BELOW_POINTS - points) as f64 * self.forcing_period_s
            )),
            _ => None,
        }
    }
}

/// Poincaré points the classifier reads: the last ones of the run, enough for two full periods
/// of the longest period tested.
pub const CLASSIFY_WINDOW: usize = 2 * MAX_PERIOD + 1;

/// What [`classify`] reads from a Poincaré section.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Classification {
    /// Regime before the Lyapunov refinement (`aperiodic` when no period is found).
    pub regime: Regime,
    /// Distinct points at [`POINT_TOLERANCE`] (at most n for period n).
    pub distinct_points: usize,
    /// For period n: largest distance of a point from the last of its class, relative; else 0.
    pub drift: f64,
    /// Longest period tested.
    pub tested_up_to: usize,
}

/// Regime from Poincaré points (before the Lyapunov refinement).
///
/// Only the last [`CLASSIFY_WINDOW`] points are read, each coordinate relative to the
/// attractor's extent. Period n, for the smallest n, when every point lies within
/// [`POINT_TOLERANCE`] of the last point of its residue class mod n, or when every class stays
/// within [`DRIFT_TOLERANCE`] and moves slowly ([`SLOW_DRIFT`]): a period-n orbit whose points
/// wander by a fraction of a percent is period n with that drift, not a period-12n one.
pub fn classify(points: &[[f64; 2]], x_extent_m: f64, v_extent_m_s: f64) -> Classification {
    let sx = if x_extent_m > 0.0 { x_extent_m } else { 1.0 };
    let sv = if v_extent_m_s > 0.0 {
        v_extent_m_s
    } else {
        1.0
    };
    let dist = |a: &[f64; 2], b: &[f64; 2]| {
        (((a[0] - b[0]) / sx).powi(2) + ((a[1] - b[1]) / sv).powi(2)).sqrt()
    };
    let w = &points[points.len().saturating_sub(CLASSIFY_WINDOW)..];
    // Distinct points, greedy clustering, capped.
    let mut reps: Vec<[f64; 2]> = Vec::new();
    for p in w {
        if !reps.iter().any(|r| dist(r, p) < POINT_TOLERANCE) {
            reps.push(*p);
            if reps.len() > MAX_PERIOD {
                break;
            }
        }
    }
    let distinct = reps.len();
    let tested_up_to = MAX_PERIOD.min(w.len().saturating_sub(1) / 2);
    if w.len() < MIN_SECTION_POINTS {
        return Classification {
            regime: Regime::Undetermined { points: w.len() },
            distinct_points: distinct,
            drift: 0.0,
            tested_up_to,
        };
    }
    let last = w.len() - 1;
    for n in 1..=tested_up_to {
        // Last index of each residue class mod n is in (last − n, last].
        let spread = (0..w.len())
            .map(|k| dist(&w[k], &w[last - ((last - k) % n)]))
            .fold(0.0, f64::max);
        let periodic = spread < POINT_TOLERANCE || {
            let steps = w.len() - n;
            let step = (0..steps).map(|k| dist(&w[k], &w[k + n])).sum::<f64>() / steps as f64;
            spread <= DRIFT_TOLERANCE && step <= SLOW_DRIFT * spread
        };
        if periodic {
            return Classification {
                regime: Regime::Periodic { n },
                distinct_points: distinct.min(n),
                drift: spread,
                tested_up_to,
            };
        }
    }
    Classification {
        regime: Regime::Aperiodic { tested_up_to },
        distinct_points: distinct,
        drift: 0.0,
        tested_up_to,
    }
}

/// Largest Lyapunov exponent of the reduced model (Benettin two-trajectory renormalization), 1/s.
///
/// A reference and a perturbed trajectory are integrated side by side; every forcing period the
/// separation is measured in (x/x_s, ẋ/v_s) units and rescaled back to d0 along its current
/// direction. Only trajectories are differenced, never a Jacobian, so the estimate stays valid
/// across the dead zone's kinks.
///
/// # Errors
/// [`ModelError::Diverged`] when either trajectory diverges.
pub fn largest_lyapunov_per_s(
    model: &GearModel,
    op: &OperatingPoint,
    transient_s: f64,
    duration_s: f64,
) -> Result<f64> {
    let sys = ReducedSystem::new(model, op);
    let period = sys.mesh.forcing_period_s();
    let h = model.step_s();
    // Settle on the attractor first.
    let mut y = simulate::equilibrium_reduced(model, &sys);
    let n_tr = simulate::steps_for(transient_s, h);
    let mut ok = true;
    y = integrate::integrate(
        model.integrator(),
        &sys,
        0.0,
        y,
        h,
        n_tr,
        |_, _, y: &Vector2<f64>, _| {
            ok = y[0].is_finite() && y[1].is_finite();
            ok
        },
    );
    if !ok {
        return Err(crate::error::Error::Model(ModelError::Diverged {
            t_s: transient_s,
            detail: "reduced model state non-finite during the Lyapunov transient".into(),
        }));
    }
    let x_s = (model.backlash_m() + model.error().amplitudes_m.iter().sum::<f64>()).max(1e-9);
    let v_s = x_s * 2.0 * std::f64::consts::PI * model.mesh_natural_hz();
    let d0 = 1e-8;
    let norm = |d: &Vector2<f64>| ((d[0] / x_s).powi(2) + (d[1] / v_s).powi(2)).sqrt();
    let yp = y + Vector2::new(
        d0 * x_s / std::f64::consts::SQRT_2,
        d0 * v_s / std::f64::consts::SQRT_2,
    );
    let steps_per = ((period / h).round() as usize).max(1);
    let renorm_dt = steps_per as f64 * h;
    let n_renorm = ((duration_s - transient_s) / renorm_dt).floor().max(1.0) as usize;
    let twin = Twin { sys: &sys };
    let mut z = Vector4::new(y[0], y[1], yp[0], yp[1]);
    let mut sum_log = 0.0;
    for r in 0..n_renorm {
        let t = (n_tr + r * steps_per) as f64 * h;
        z = integrate::integrate(
            model.integrator(),
            &twin,
            t,
            z,
            h,
            steps_per,
            |_, _, _, _| true,
        );
        let d = Vector2::new(z[2] - z[0], z[3] - z[1]);
        let dn = norm(&d);
        if !(dn.is_finite() && dn > 0.0) {
            return Err(crate::error::Error::Model(ModelError::Diverged {
                t_s: t + renorm_dt,
                detail: format!("Lyapunov separation became {dn}"),
            }));
        }
        sum_log += (dn / d0).ln();
        let back = d * (d0 / dn);
        z[2] = z[0] + back[0];
        z[3] = z[1] + back[1];
    }
    Ok(sum_log / (n_renorm as f64 * renorm_dt))
}

/// Reference and perturbed copies of the reduced model, integrated as one 4-state system so the
/// forcing is evaluated once per stage time for both.
struct Twin<'a> {
    sys: &'a ReducedSystem,
}

impl ForcedSystem<4> for Twin<'_> {
    type Exc = crate::model::mesh::Excitation;

    fn excitation(&self, t_s: f64) -> Self::Exc {
        self.sys.excitation(t_s)
    }

    fn excitation_grid(&self, t0_s: f64, dt_s: f64, out: &mut [Self::Exc]) {
        self.sys.excitation_grid(t0_s, dt_s, out);
    }

    #[inline]
    fn rhs(&self, z: &Vector4<f64>, exc: &Self::Exc) -> Vector4<f64> {
        let a = self.sys.rhs(&Vector2::new(z[0], z[1]), exc);
        let b = self.sys.rhs(&Vector2::new(z[2], z[3]), exc);
        Vector4::new(a[0], a[1], b[0], b[1])
    }
}

/// Mean mesh force Tp/λp-equivalent of the schedule's drive level, N (for the F/Fm ratios).
fn reference_mesh_force(model: &GearModel, mesh: &Mesh, op: &OperatingPoint) -> f64 {
    let tp = match &op.torque {
        TorqueSchedule::Constant(t) => *t,
        TorqueSchedule::Cycle { phases, .. } => phases.first().map_or(0.0, |p| p.torque_nm),
    };
    let exc = crate::model::mesh::Excitation {
        tp_nm: tp,
        tg_nm: mesh.excitation(0.0).tg_nm
            * if op.torque.torque_nm(0.0) != 0.0 {
                tp / op.torque.torque_nm(0.0)
            } else {
                0.0
            },
        ..Default::default()
    };
    let f = simulate::mean_mesh_force_n(model, &exc);
    if f != 0.0 { f } else { tp / model.lambda_p_m() }
}

/// Runs the 4-state model and computes the descriptors of its steady state.
///
/// # Errors
/// As [`simulate::run_with`].
pub fn analyse(
    model: &GearModel,
    op: &OperatingPoint,
    duration_s: f64,
    opts: &AnalysisOptions,
) -> Result<Descriptors> {
    let mesh = Mesh::new(model, op);
    let fm = reference_mesh_force(model, &mesh, op);
    let mut acc = Accumulator::new(
        opts.transient_s,
        mesh.forcing_period_s(),
        mesh.strobe_offset_s(),
        mesh.half_backlash_m,
        fm,
    );
    let mut prev: Option<(f64, Vector4<f64>)> = None;
    simulate::run_with(model, op, duration_s, |sys, t, y, exc| {
        let (x, xd) = sys.relative(y, exc);
        let force = sys.mesh.force_n(x, xd, exc);
        let mut strobe = |ts: f64| exact_point(sys, model.integrator(), prev, ts, (x, xd));
        acc.push(t, x, xd, force, &mut strobe);
        prev = Some((t, *y));
    })?;
    let steady = steadiness(op, opts.transient_s, duration_s);
    let lyap = if opts.lyapunov && steady == Steadiness::Steady {
        Some(largest_lyapunov_per_s(
            model,
            op,
            opts.transient_s,
            duration_s,
        )?)
    } else {
        None
    };
    Ok(acc.finish(steady, lyap))
}

/// (x, ẋ) at time ts, one partial integration step from `prev` = (t0, state); falls back to
/// `at_step` (the values at the current step) when there is no previous state.
fn exact_point(
    sys: &PairSystem,
    method: crate::model::params::Integrator,
    prev: Option<(f64, Vector4<f64>)>,
    ts: f64,
    at_step: (f64, f64),
) -> [f64; 2] {
    match prev {
        Some((t0, y0)) if ts > t0 => {
            let dt = ts - t0;
            let (e0, eh, e1) = (
                sys.excitation(t0),
                sys.excitation(t0 + 0.5 * dt),
                sys.excitation(ts),
            );
            let y = integrate::step(method, sys, &y0, dt, [&e0, &eh, &e1]);
            let (x, xd) = sys.relative(&y, &e1);
            [x, xd]
        }
        Some((t0, y0)) => {
            let (x, xd) = sys.relative(&y0, &sys.excitation(t0));
            [x, xd]
        }
        None => [at_step.0, at_step.1],
    }
}

/// Descriptors of an already recorded full-rate trajectory of `model` at `op` (no Lyapunov
/// exponent: see [`case_descriptors`]). The trajectory must hold every integration step
/// (decimate afterwards).
pub fn descriptors_of(
    traj: &simulate::Trajectory,
    model: &GearModel,
    op: &OperatingPoint,
    transient_s: f64,
) -> Descriptors {
    let mut stream = DescriptorStream::new(model, op, transient_s);
    for i in 0..traj.len() {
        stream.push(
            traj.t_s[i],
            (traj.x_m[i], traj.xdot_m_s[i], traj.force_n[i]),
            Vector4::new(
                traj.theta_p_rad[i],
                traj.thetadot_p_rad_s[i],
                traj.theta_g_rad[i],
                traj.thetadot_g_rad_s[i],
            ),
        );
    }
    stream.finish(None)
}

/// The descriptors of a run fed one integration step at a time, holding no trajectory (what
/// [`descriptors_of`] computes from a recorded one, bit for bit).
pub struct DescriptorStream<'a> {
    model: &'a GearModel,
    op: &'a OperatingPoint,
    transient_s: f64,
    sys: PairSystem,
    acc: Accumulator,
    prev: Option<(f64, Vector4<f64>)>,
}

impl<'a> DescriptorStream<'a> {
    /// Descriptors of `model` at `op`, of the steady state after `transient_s`.
    pub fn new(model: &'a GearModel, op: &'a OperatingPoint, transient_s: f64) -> Self {
        let sys = PairSystem::new(model, op);
        let fm = reference_mesh_force(model, &sys.mesh, op);
        let acc = Accumulator::new(
            transient_s,
            sys.mesh.forcing_period_s(),
            sys.mesh.strobe_offset_s(),
            sys.mesh.half_backlash_m,
            fm,
        );
        DescriptorStream {
            model,
            op,
            transient_s,
            sys,
            acc,
            prev: None,
        }
    }

    /// The step at `t_s`: (x in m, ẋ in m/s, mesh force in N) and the state (θp, θ̇p, θg, θ̇g).
    pub fn push(&mut self, t_s: f64, (x, xd, force_n): (f64, f64, f64), state: Vector4<f64>) {
        let (sys, prev, method) = (&self.sys, self.prev, self.model.integrator());
        let mut strobe = |ts: f64| exact_point(sys, method, prev, ts, (x, xd));
        self.acc.push(t_s, x, xd, force_n, &mut strobe);
        self.prev = Some((t_s, state));
    }

    /// The descriptors, with the largest Lyapunov exponent when one was computed, 1/s.
    /// Whether the torque or speed moved after the transient is judged up to the last step.
    pub fn finish(self, lyapunov_per_s: Option<f64>) -> Descriptors {
        let end_s = self.prev.map_or(0.0, |p| p.0);
        let steady = steadiness(self.op, self.transient_s, end_s);
        self.acc.finish(steady, lyapunov_per_s)
    }
}

/// Mean mesh force used for F/Fm ratios at this operating point, N.
pub fn mesh_force_reference_n(model: &GearModel, op: &OperatingPoint) -> f64 {
    reference_mesh_force(model, &Mesh::new(model, op), op)
}

/// Fraction of samples in each contact state (drive, separated, back).
pub fn contact_fractions(contact: &[Contact]) -> [f64; 3] {
    let n = contact.len().max(1) as f64;
    let mut c = [0usize; 3];
    for s in contact {
        match s {
            Contact::Drive => c[0] += 1,
            Contact::Separated => c[1] += 1,
            Contact::Back => c[2] += 1,
        }
    }
    [c[0] as f64 / n, c[1] as f64 / n, c[2] as f64 / n]
}

/// The parameter a sweep varies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SweepParam {
    /// Total backlash, mm.
    BacklashMm,
    /// Pinion speed, rpm.
    SpeedRpm,
    /// Input torque, N·m.
    TorqueNm,
}

impl SweepParam {
    /// Flag-style name with unit, e.g. `backlash-mm`.
    pub fn name(self) -> &'static str {
        match self {
            SweepParam::BacklashMm => "backlash-mm",
            SweepParam::SpeedRpm => "speed-rpm",
            SweepParam::TorqueNm => "torque-nm",
        }
    }

    /// Axis label with unit.
    pub fn axis_label(self) -> &'static str {
        match self {
            SweepParam::BacklashMm => "backlash b (mm)",
            SweepParam::SpeedRpm => "pinion speed (rpm)",
            SweepParam::TorqueNm => "input torque Tp (N·m)",
        }
    }
}

/// One point of a sweep.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepPoint {
    /// Parameter value, in the parameter's unit.
    pub value: f64,
    /// Descriptors at this value (or the error message when the run failed).
    pub result: std::result::Result<Descriptors, String>,
}

/// Runs the model at every parameter value in parallel (rayon), calling `progress` after each.
///
/// A failed point (diverged run) is recorded with its message; the sweep goes on.
pub fn sweep(
    model: &GearModel,
    op: &OperatingPoint,
    param: SweepParam,
    values: &[f64],
    duration_s: f64,
    opts: &AnalysisOptions,
    progress: &(dyn Fn() + Sync),
) -> Vec<SweepPoint> {
    values
        .par_iter()
        .map(|&v| {
            let run = || -> Result<Descriptors> {
                let (m, o) = match param {
                    SweepParam::BacklashMm => (model.with_backlash_m(v * 1e-3)?, op.clone()),
                    SweepParam::SpeedRpm => {
                        (model.clone(), OperatingPoint::new(v, op.torque.clone())?)
                    }
                    SweepParam::TorqueNm => {
                        (model.clone(), OperatingPoint::constant(op.speed_rpm, v)?)
                    }
                };
                analyse(&m, &o, duration_s, opts)
            };
            let result = run().map_err(|e| e.to_string());
            progress();
            SweepPoint { value: v, result }
        })
        .collect()
}

/// `steps` values from `from` to `to`, evenly spaced or log-spaced.
///
/// # Errors
/// [`crate::Error::InvalidArgument`] for fewer than 1 step, a non-finite bound, or a log range
/// that includes zero or negatives.
pub fn sweep_values(from: f64, to: f64, steps: usize, log: bool) -> Result<Vec<f64>> {
    if steps == 0 || steps > 100_000 {
        return Err(crate::error::Error::InvalidArgument {
            name: "steps".into(),
            value: steps.to_string(),
            allowed: "1 ≤ steps ≤ 100000".into(),
        });
    }
    if !(from.is_finite() && to.is_finite()) || (log && (from <= 0.0 || to <= 0.0)) {
        return Err(crate::error::Error::InvalidArgument {
            name: "from/to".into(),
            value: format!("{from} .. {to}"),
            allowed: if log {
                "finite values > 0 with --log".into()
            } else {
                "finite values".into()
            },
        });
    }
    if steps == 1 {
        return Ok(vec![from]);
    }
    Ok((0..steps)
        .map(|i| {
            let u = i as f64 / (steps - 1) as f64;
            if log {
                (from.ln() + u * (to.ln() - from.ln())).exp()
            } else {
                from + u * (to - from)
            }
        })
        .collect())
}
