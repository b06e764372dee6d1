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
            CycleKind::Constant => return TorqueSchedule::Constant(torque_nm),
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
    /// Pinion (input) speed, rpm.
    pub speed_rpm: f64,
    /// Input torque schedule.
    pub torque: TorqueSchedule,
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
                value: format!("{speed_rpm}"),
                allowed: "0 < speed_rpm ≤ 20000 rpm".into(),
            });
        }
        check_range("torque_nm", torque.peak_abs_nm(), 0.0, 1e5, "N·m")?;
        Ok(OperatingPoint { speed_rpm, torque })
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
