//! The operating point of a run: pinion speed and the input torque schedule, a constant torque or
//! a test cycle of drive, coast and float phases joined by raised-cosine ramps.

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

use crate::error::check_range;
use crate::error::{Error, Result};

/// Kind of a test-cycle phase, by the sign of the input torque.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PhaseKind {
    /// Positive torque: the pinion drives (drive flank).
    Drive,
    /// Negative torque: the wheels drive the pinion (coast flank).
    Coast,
    /// Torque near zero: the teeth float inside the backlash.
    Float,
}

/// One phase of a torque schedule.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TorquePhase {
    /// Kind of phase.
    pub kind: PhaseKind,
    /// Duration, s.
    pub duration_s: f64,
    /// Input torque during the phase, N·m.
    pub torque_nm: f64,
}

/// Input torque Tp as a function of time.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum TorqueSchedule {
    /// Constant torque, N·m.
    Constant(f64),
    /// Phases in order, joined by raised-cosine ramps; the last phase holds after its end.
    Cycle {
        /// The phases.
        phases: Vec<TorquePhase>,
        /// Duration of each ramp between phases, s (centred on the boundary).
        transition_s: f64,
    },
}

/// Named test cycles for `--cycle`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CycleKind {
    /// Constant drive torque.
    Constant,
    /// Drive, then coast, then float, each a third of the run.
    DriveCoastFloat,
    /// Drive, then float, halves.
    DriveFloat,
    /// Drive, then coast, halves.
    DriveCoast,
    /// A run-up under constant drive torque: the pinion held at [`RUNUP_FROM_RPM`] for 1 s,
    /// ramped linearly to [`RUNUP_TO_RPM`], held there for the last 1 s.
    RunUp,
    /// What a bench runs once on a new axle: the run-up, a 2 s ramp down to the test speed,
    /// then drive, coast, drive and float for [`CALIBRATION_PHASE_S`] each at that speed.
    Calibration,
}

/// Start of a run-up, pinion rpm: just under the paper's slowest case (1311 rpm).
pub const RUNUP_FROM_RPM: f64 = 1300.0;
/// End of a run-up, pinion rpm: above the paper's fastest case (3686 rpm); the 3rd mesh harmonic
/// reaches 1755 Hz there, inside a 4 kHz DAQ's 1.8 kHz passband and near the mesh resonance.
pub const RUNUP_TO_RPM: f64 = 3900.0;
/// Hold at each end of a run-up, s.
pub const RUNUP_HOLD_S: f64 = 1.0;
/// Ramp from the run-up's top speed down to the test speed in a calibration cycle, s.
pub const CALIBRATION_RAMP_DOWN_S: f64 = 2.0;
/// Length of each stationary phase of a calibration cycle (drive, coast, drive, float), s.
pub const CALIBRATION_PHASE_S: f64 = 3.0;
/// The calibration cycle's length outside its run-up ramp, s.
pub const CALIBRATION_FIXED_S: f64 =
    2.0 * RUNUP_HOLD_S + CALIBRATION_RAMP_DOWN_S + 4.0 * CALIBRATION_PHASE_S;
/// Shortest run-up ramp, s (below it a sweep over 2600 rpm is too fast to track in rpm bins).
pub const RUNUP_MIN_RAMP_S: f64 = 4.0;

impl CycleKind {
    /// Length of the run-up ramp of a run-up or calibration cycle lasting `duration_s`, s.
    pub fn runup_ramp_s(self, duration_s: f64) -> f64 {
        let fixed = match self {
            CycleKind::RunUp => 2.0 * RUNUP_HOLD_S,
            CycleKind::Calibration => CALIBRATION_FIXED_S,
            _ => return 0.0,
        };
        (duration_s - fixed).max(RUNUP_MIN_RAMP_S)
    }

    /// The pinion speed profile of the cycle at test speed `speed_rpm` over `duration_s`, or None
    /// for the cycles that hold `speed_rpm` throughout.
    pub fn speed_profile(self, speed_rpm: f64, duration_s: f64) -> Option<SpeedProfile> {
        let ramp = self.runup_ramp_s(duration_s);
        let top = RUNUP_HOLD_S + ramp;
        let mut knots = vec![
            (0.0, RUNUP_FROM_RPM),
            (RUNUP_HOLD_S, RUNUP_FROM_RPM),
            (top, RUNUP_TO_RPM),
            (top + RUNUP_HOLD_S, RUNUP_TO_RPM),
        ];
        match self {
            CycleKind::RunUp => {}
            CycleKind::Calibration => {
                knots.push((top + RUNUP_HOLD_S + CALIBRATION_RAMP_DOWN_S, speed_rpm));
            }
            _ => return None,
        }
        SpeedProfile::new(&knots).ok()
    }

    /// Whether the cycle sweeps the speed.
    pub fn varies_speed(self) -> bool {
        matches!(self, CycleKind::RunUp | CycleKind::Calibration)
    }
}

/// A pinion speed that follows straight lines between knots (t, rpm) and holds the last knot's
/// speed after it: a bench motor's speed profile. Angle and acceleration are exact integrals and
/// derivatives of the lines, so the mesh phase of a run-up is never integrated numerically.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpeedProfile {
    /// Knot times, s, from 0, strictly increasing.
    times_s: Vec<f64>,
    /// Pinion speed at each knot, rad/s.
    rad_s: Vec<f64>,
    /// Pinion angle at each knot, rad (0 at t = 0).
    angle_rad: Vec<f64>,
}

impl SpeedProfile {
    /// The profile through `knots` (t s, rpm), the first at t = 0.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for no knot, a first knot not at 0, times not increasing, or a
    /// speed outside (0, 20000] rpm.
    pub fn new(knots: &[(f64, f64)]) -> Result<SpeedProfile> {
        let bad = |value: String, allowed: &str| Error::InvalidArgument {
            name: "speed_profile".into(),
            value,
            allowed: allowed.into(),
        };
        if knots.first().is_none_or(|k| k.0 != 0.0) {
            return Err(bad(
                format!("{knots:?}"),
                "knots (t s, rpm) starting at t = 0",
            ));
        }
        for (i, &(t, rpm)) in knots.iter().enumerate() {
            check_range("speed_profile rpm", rpm, 1e-9, 20_000.0, "rpm")?;
            if i > 0 && !(t > knots[i - 1].0 && t.is_finite()) {
                return Err(bad(format!("{knots:?}"), "strictly increasing knot times"));
            }
        }
        let times_s: Vec<f64> = knots.iter().map(|k| k.0).collect();
        let rad_s: Vec<f64> = knots.iter().map(|k| k.1 * 2.0 * PI / 60.0).collect();
        let mut angle_rad = vec![0.0; knots.len()];
        for i in 1..knots.len() {
            let dt = times_s[i] - times_s[i - 1];
            angle_rad[i] = angle_rad[i - 1] + 0.5 * (rad_s[i] + rad_s[i - 1]) * dt;
        }
        Ok(SpeedProfile {
            times_s,
            rad_s,
            angle_rad,
        })
    }

    /// Index of the knot at or before t (0 before the first).
    #[inline]
    fn knot(&self, t_s: f64) -> usize {
        self.times_s
            .partition_point(|&tk| tk <= t_s)
            .saturating_sub(1)
    }

    /// Pinion angle θp(t) = ∫₀ᵗ Ωp dt, its speed Ωp and acceleration Ω̇p at t: (rad, rad/s, rad/s²).
    #[inline]
    pub fn state(&self, t_s: f64) -> (f64, f64, f64) {
        self.state_at_knot(t_s, self.knot(t_s))
    }

    /// As [`SpeedProfile::state`], with the knot searched from `hint` (the last call's knot:
    /// an integration walks forward in time, so the knot is almost always the same or the next).
    #[inline]
    pub fn state_hinted(&self, t_s: f64, hint: &mut usize) -> (f64, f64, f64) {
        let n = self.times_s.len();
        let mut i = (*hint).min(n - 1);
        if self.times_s[i] > t_s {
            i = self.knot(t_s);
        } else {
            while i + 1 < n && self.times_s[i + 1] <= t_s {
                i += 1;
            }
        }
        *hint = i;
        self.state_at_knot(t_s, i)
    }

    #[inline]
    fn state_at_knot(&self, t_s: f64, i: usize) -> (f64, f64, f64) {
        let dt = t_s - self.times_s[i];
        let alpha = if i + 1 < self.times_s.len() {
            (self.rad_s[i + 1] - self.rad_s[i]) / (self.times_s[i + 1] - self.times_s[i])
        } else {
            0.0
        };
        (
            self.angle_rad[i] + self.rad_s[i] * dt + 0.5 * alpha * dt * dt,
            self.rad_s[i] + alpha * dt,
            alpha,
        )
    }

    /// Pinion speed at t, rpm.
    pub fn rpm_at(&self, t_s: f64) -> f64 {
        self.state(t_s).1 * 60.0 / (2.0 * PI)
    }

    /// Slowest and fastest speed of the profile, rpm.
    pub fn rpm_range(&self) -> (f64, f64) {
        let f = 60.0 / (2.0 * PI);
        let lo = self.rad_s.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = self.rad_s.iter().copied().fold(0.0, f64::max);
        (lo * f, hi * f)
    }

    /// The knots (t s, rpm).
    pub fn knots(&self) -> Vec<(f64, f64)> {
        let f = 60.0 / (2.0 * PI);
        self.times_s
            .iter()
            .zip(&self.rad_s)
            .map(|(&t, &w)| (t, w * f))
            .collect()
    }
}

/// Coast torque as a fraction of the drive torque: engine braking on a bench is typically
/// a third to a half of the drive torque (the loading motor back-drives the axle).
pub const COAST_TORQUE_FRACTION: f64 = -0.4;
/// Float torque as a fraction of the drive torque: the bench holds ≈ 0 N·m, with residual drag.
pub const FLOAT_TORQUE_FRACTION: f64 = 0.0;
/// Ramp between cycle phases, s: a dynamometer torque step takes ~0.1 s.
pub const CYCLE_TRANSITION_S: f64 = 0.1;

impl TorqueSchedule {
    /// The schedule of a named cycle over `duration_s` at drive torque `torque_nm`.
    pub fn named(kind: CycleKind, torque_nm: f64, duration_s: f64) -> TorqueSchedule {
        let drive = TorquePhase {
            kind: PhaseKind::Drive,
            duration_s: 0.0,
            torque_nm,
        };
        let coast = TorquePhase {
            kind: PhaseKind::Coast,
            duration_s: 0.0,
            torque_nm: torque_nm * COAST_TORQUE_FRACTION,
        };
        let float = TorquePhase {
            kind: PhaseKind::Float,
            duration_s: 0.0,
            torque_nm: torque_nm * FLOAT_TORQUE_FRACTION,
        };
        let phases: Vec<TorquePhase> = match kind {
            CycleKind::Constant | CycleKind::RunUp => return TorqueSchedule::Constant(torque_nm),
            CycleKind::Calibration => {
                // Drive through the run-up and the ramp down, then the stationary phases.
                let sweep = duration_s - 4.0 * CALIBRATION_PHASE_S;
                let at = |p: TorquePhase, d: f64| TorquePhase { duration_s: d, ..p };
                return TorqueSchedule::Cycle {
                    phases: vec![
                        at(drive, sweep + CALIBRATION_PHASE_S),
                        at(coast, CALIBRATION_PHASE_S),
                        at(drive, CALIBRATION_PHASE_S),
                        at(float, CALIBRATION_PHASE_S),
                    ],
                    transition_s: CYCLE_TRANSITION_S,
                };
            }
            CycleKind::DriveCoastFloat => vec![drive, coast, float],
            CycleKind::DriveFloat => vec![drive, float],
            CycleKind::DriveCoast => vec![drive, coast],
        };
        let each = duration_s / phases.len() as f64;
        TorqueSchedule::Cycle {
            phases: phases
                .into_iter()
                .map(|p| TorquePhase {
                    duration_s: each,
                    ..p
                })
                .collect(),
            transition_s: CYCLE_TRANSITION_S.min(each / 4.0),
        }
    }

    /// Input torque at time t, N·m.
    #[inline]
    pub fn torque_nm(&self, t_s: f64) -> f64 {
        match self {
            TorqueSchedule::Constant(tq) => *tq,
            TorqueSchedule::Cycle {
                phases,
                transition_s,
            } => {
                let Some((i, start, _)) = locate_phase(phases, t_s) else {
                    return 0.0;
                };
                let n = phases.len();
                let p = &phases[i];
                let half = 0.5 * transition_s;
                let end = start + p.duration_s;
                // Each boundary between two phases is a raised-cosine ramp centred on it.
                if half > 0.0 && i + 1 < n && t_s > end - half {
                    let next = &phases[i + 1];
                    let s = raised_cosine((t_s - (end - half)) / transition_s);
                    return p.torque_nm + s * (next.torque_nm - p.torque_nm);
                }
                if half > 0.0 && i > 0 && t_s < start + half {
                    let prev = &phases[i - 1];
                    let s = raised_cosine((t_s - (start - half)) / transition_s);
                    return prev.torque_nm + s * (p.torque_nm - prev.torque_nm);
                }
                p.torque_nm
            }
        }
    }

    /// Phase kind at time t (the phase whose interval holds t).
    pub fn phase_at(&self, t_s: f64) -> PhaseKind {
        match self {
            TorqueSchedule::Constant(tq) => kind_of_torque(*tq),
            TorqueSchedule::Cycle { phases, .. } => match locate_phase(phases, t_s) {
                Some((i, _, _)) => phases[i].kind,
                None => PhaseKind::Float,
            },
        }
    }

    /// The torque of largest magnitude, with its sign, N·m (NaN when any torque is NaN).
    pub fn peak_signed_nm(&self) -> f64 {
        match self {
            TorqueSchedule::Constant(tq) => *tq,
            TorqueSchedule::Cycle { phases, .. } => {
                phases.iter().map(|p| p.torque_nm).fold(0.0, |m: f64, t| {
                    if t.is_nan() || m.is_nan() {
                        f64::NAN
                    } else if t.abs() > m.abs() {
                        t
                    } else {
                        m
                    }
                })
            }
        }
    }

    /// Largest |torque| of the schedule, N·m.
    pub fn peak_abs_nm(&self) -> f64 {
        match self {
            TorqueSchedule::Constant(tq) => tq.abs(),
            TorqueSchedule::Cycle { phases, .. } => {
                phases.iter().map(|p| p.torque_nm.abs()).fold(0.0, f64::max)
            }
        }
    }
}

/// The phase holding t: (index, start time, cycle length), or None for an empty cycle. Times
/// after the cycle's end belong to the last phase.
fn locate_phase(phases: &[TorquePhase], t_s: f64) -> Option<(usize, f64, f64)> {
    let period: f64 = phases.iter().map(|p| p.duration_s).sum();
    if phases.is_empty() || period.is_nan() || period <= 0.0 {
        return None;
    }
    let mut start = 0.0;
    for (i, p) in phases.iter().enumerate() {
        if t_s < start + p.duration_s {
            return Some((i, start, period));
        }
        start += p.duration_s;
    }
    Some((
        phases.len() - 1,
        start - phases[phases.len() - 1].duration_s,
        period,
    ))
}

fn kind_of_torque(tq: f64) -> PhaseKind {
    if tq > 0.0 {
        PhaseKind::Drive
    } else if tq < 0.0 {
        PhaseKind::Coast
    } else {
        PhaseKind::Float
    }
}

/// 0 → 1 raised-cosine ramp for u in [0, 1] (clamped outside).
#[inline]
fn raised_cosine(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    0.5 - 0.5 * (PI * u).cos()
}

/// Where and how the pair runs: pinion speed and input torque schedule.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OperatingPoint {
    /// Pinion (input) speed, rpm (at t = 0 when a speed profile is set).
    pub speed_rpm: f64,
    /// Input torque schedule.
    pub torque: TorqueSchedule,
    /// Pinion speed over time (a run-up); None holds `speed_rpm`.
    pub speed_profile: Option<SpeedProfile>,
}

impl OperatingPoint {
    /// A constant-torque operating point.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for a speed outside (0, 20000] rpm or |torque| > 1e5 N·m.
    pub fn constant(speed_rpm: f64, torque_nm: f64) -> Result<OperatingPoint> {
        Self::new(speed_rpm, TorqueSchedule::Constant(torque_nm))
    }

    /// An operating point with any schedule.
    ///
    /// # Errors
    /// As [`OperatingPoint::constant`].
    pub fn new(speed_rpm: f64, torque: TorqueSchedule) -> Result<OperatingPoint> {
        if !(speed_rpm.is_finite() && speed_rpm > 0.0 && speed_rpm <= 20_000.0) {
            return Err(Error::InvalidArgument {
                name: "speed_rpm".into(),
                value: crate::error::fmt_num(speed_rpm),
                allowed: "0 < speed_rpm ≤ 20000 rpm".into(),
            });
        }
        // The signed torque of largest magnitude, so that a message shows `-1e9`, not `1e9`.
        check_range("torque_nm", torque.peak_signed_nm(), -1e5, 1e5, "N·m")?;
        Ok(OperatingPoint {
            speed_rpm,
            torque,
            speed_profile: None,
        })
    }

    /// The same point with the pinion speed following `profile` (its speed at t = 0 becomes
    /// `speed_rpm`).
    pub fn with_speed_profile(self, profile: Option<SpeedProfile>) -> OperatingPoint {
        match profile {
            Some(p) => OperatingPoint {
                speed_rpm: p.rpm_at(0.0),
                speed_profile: Some(p),
                ..self
            },
            None => self,
        }
    }

    /// Pinion angular speed Ωp, rad/s.
    pub fn pinion_rad_s(&self) -> f64 {
        self.speed_rpm * 2.0 * PI / 60.0
    }

    /// Pinion shaft frequency, Hz.
    pub fn pinion_hz(&self) -> f64 {
        self.speed_rpm / 60.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn profile_angle_is_the_exact_integral_of_the_speed_lines() {
        let p = SpeedProfile::new(&[(0.0, 1200.0), (2.0, 1200.0), (12.0, 3600.0)]).unwrap();
        let w = |rpm: f64| rpm * 2.0 * PI / 60.0;
        // Hold: Ω t; ramp: quadratic; after the last knot: linear at the last speed.
        let (a, s, acc) = p.state(1.5);
        assert_eq!((a, s, acc), (w(1200.0) * 1.5, w(1200.0), 0.0));
        let alpha = (w(3600.0) - w(1200.0)) / 10.0;
        let (a, s, acc) = p.state(7.0);
        let want = w(1200.0) * 7.0 + 0.5 * alpha * 25.0;
        assert!((a - want).abs() < 1e-12 * want, "{a} vs {want}");
        assert!((s - (w(1200.0) + 5.0 * alpha)).abs() < 1e-12 * s);
        assert!((acc - alpha).abs() < 1e-12 * alpha);
        let (a, s, _) = p.state(14.0);
        let at12 = w(1200.0) * 12.0 + 0.5 * alpha * 100.0;
        assert!((a - (at12 + 2.0 * w(3600.0))).abs() < 1e-12 * a);
        assert_eq!(s, w(3600.0));
        assert_eq!(p.rpm_range(), (1200.0, 3600.0));
    }

    #[test]
    fn profiles_that_cannot_be_run_are_refused() {
        assert!(SpeedProfile::new(&[]).is_err());
        assert!(SpeedProfile::new(&[(1.0, 1000.0)]).is_err());
        assert!(SpeedProfile::new(&[(0.0, 1000.0), (0.0, 2000.0)]).is_err());
        assert!(SpeedProfile::new(&[(0.0, 1000.0), (1.0, 0.0)]).is_err());
    }

    #[test]
    fn calibration_cycle_phases_and_speed_profile_line_up() {
        let d = 36.0;
        let p = CycleKind::Calibration.speed_profile(2304.0, d).unwrap();
        assert_eq!(CycleKind::Calibration.runup_ramp_s(d), 20.0);
        assert!((p.rpm_at(0.5) - RUNUP_FROM_RPM).abs() < 1e-9);
        assert!((p.rpm_at(11.0) - 2600.0).abs() < 1e-9);
        assert!((p.rpm_at(21.5) - RUNUP_TO_RPM).abs() < 1e-9);
        assert!((p.rpm_at(24.0) - 2304.0).abs() < 1e-9);
        let s = TorqueSchedule::named(CycleKind::Calibration, 100.0, d);
        // The first reversal comes after 3 s of drive at the test speed (the ramp down ends at 24 s).
        assert_eq!(s.phase_at(26.9), PhaseKind::Drive);
        assert_eq!(s.phase_at(27.1), PhaseKind::Coast);
        assert_eq!(s.phase_at(31.0), PhaseKind::Drive);
        assert_eq!(s.phase_at(35.0), PhaseKind::Float);
        assert!(CycleKind::DriveCoast.speed_profile(2304.0, d).is_none());
    }
}
