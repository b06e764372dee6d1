//! A recorded model run streamed: every step goes to the steady-state descriptors, to a
//! decimating row sink (e.g. a CSV file) and to a bounded tail kept for the figures, so memory
//! does not grow with the duration. The step count is bounded ([`MAX_RECORDED_STEPS`]).
//!
//! | constant | value | purpose |
//! |---|---|---|
//! | [`MAX_RECORDED_STEPS`] | 10⁸ | most steps of a recorded run (500 s at the model's 5 µs; ~7 s of RK4 on one core) |
//! | [`TAIL_STEPS`] | 2¹⁹ | full-rate steps kept for the figures (2.6 s at 5 µs, ≤ 92 MB) |

use nalgebra::Vector4;

use crate::dsp::resample::AntiAliasFir;
use crate::error::{Error, ModelError, Result};
use crate::model::chaos::{DescriptorStream, Descriptors};
use crate::model::params::GearModel;
use crate::model::schedule::OperatingPoint;
use crate::model::simulate::{self, Sample, Trajectory};

/// Most integration steps of a recorded run (`simulate`): 10⁸, 500 s at the bundled model's
/// 5 µs step, ≈ 7 s of RK4 on one core at the measured 15 M steps/s.
pub const MAX_RECORDED_STEPS: u64 = 100_000_000;

/// Full-rate steps of a streamed run kept for its figures (the last ones): 2¹⁹ = 524 288, 2.6 s
/// at 5 µs. The figures show the last 20–40 mesh periods and the spectrum of ẋ after the
/// transient, over this tail.
pub const TAIL_STEPS: usize = 1 << 19;

/// The steps of a run of `duration_s` at `step_s` (as [`simulate::steps_for`]).
///
/// # Errors
/// [`ModelError::TooManySteps`] past [`MAX_RECORDED_STEPS`].
pub fn check_recorded_steps(duration_s: f64, step_s: f64) -> Result<usize> {
    let steps = simulate::steps_for(duration_s, step_s);
    if steps as u64 > MAX_RECORDED_STEPS {
        return Err(Error::Model(ModelError::TooManySteps {
            duration_s,
            step_us: step_s * 1e6,
            steps: steps as u64,
            max_steps: MAX_RECORDED_STEPS,
        }));
    }
    Ok(steps)
}

/// What a streamed run keeps.
#[derive(Debug, Clone)]
pub struct StreamedRun {
    /// The last [`TAIL_STEPS`] steps at the full rate (the whole run when shorter).
    pub tail: Trajectory,
    /// Descriptors of the steady state (no Lyapunov exponent).
    pub descriptors: Descriptors,
    /// Rows handed to the sink.
    pub rows: usize,
}

/// The decimation of a run's columns, step by step: continuous columns through
/// [`AntiAliasFir::decimate`]'s filter, angles, time and contact sampled (as
/// [`Trajectory::decimated`]).
struct RowDecimator<'a> {
    /// ẋ-like columns: θ̇p, θ̇g, x, ẋ, ẍ, F, Tp.
    streams: Vec<crate::dsp::resample::DecimateStream<'a>>,
    factor: usize,
    /// Sampled rows waiting for their filtered columns.
    picked: std::collections::VecDeque<Sample>,
    seen: usize,
}

impl<'a> RowDecimator<'a> {
    fn new(fir: &'a AntiAliasFir) -> Self {
        RowDecimator {
            streams: (0..7).map(|_| fir.stream()).collect(),
            factor: fir.factor,
            picked: Default::default(),
            seen: 0,
        }
    }

    fn columns(s: &Sample) -> [f64; 7] {
        [
            s.thetadot_p_rad_s,
            s.thetadot_g_rad_s,
            s.x_m,
            s.xdot_m_s,
            s.xddot_m_s2,
            s.force_n,
            s.torque_in_nm,
        ]
    }

    fn with_columns(mut s: Sample, c: [f64; 7]) -> Sample {
        s.thetadot_p_rad_s = c[0];
        s.thetadot_g_rad_s = c[1];
        s.x_m = c[2];
        s.xdot_m_s = c[3];
        s.xddot_m_s2 = c[4];
        s.force_n = c[5];
        s.torque_in_nm = c[6];
        s
    }

    /// Adds a step; returns the decimated row it completes, if any.
    fn push(&mut self, s: &Sample) -> Option<Sample> {
        if self.seen % self.factor == 0 {
            self.picked.push_back(*s);
        }
        self.seen += 1;
        let mut out = [0.0; 7];
        let mut done = false;
        for (k, (st, v)) in self.streams.iter_mut().zip(Self::columns(s)).enumerate() {
            if let Some(y) = st.push(v) {
                out[k] = y;
                done = true;
            }
        }
        // The streams run in lockstep: all complete a row on the same step.
        if done {
            self.picked.pop_front().map(|p| Self::with_columns(p, out))
        } else {
            None
        }
    }

    fn finish(self) -> Vec<Sample> {
        let tails: Vec<Vec<f64>> = self.streams.into_iter().map(|s| s.finish()).collect();
        self.picked
            .into_iter()
            .enumerate()
            .map(|(i, p)| {
                let mut c = [0.0; 7];
                for (k, t) in tails.iter().enumerate() {
                    c[k] = t[i];
                }
                Self::with_columns(p, c)
            })
            .collect()
    }
}

/// Runs the 4-state model for `duration_s` and streams it: each row at 1/`decimate` of the
/// integration rate (every step when `decimate` ≤ 1) goes to `row` as it is complete — the rows
/// of [`simulate::simulate`]`(…, decimate)`, bit for bit — while the descriptors after
/// `transient_s` and the last [`TAIL_STEPS`] full-rate steps are kept.
///
/// # Errors
/// [`check_recorded_steps`]'s, [`simulate::run_with`]'s, and the first error `row` returns
/// (the run then stops handing rows on).
pub fn simulate_streamed(
    model: &GearModel,
    op: &OperatingPoint,
    (duration_s, transient_s): (f64, f64),
    decimate: usize,
    mut row: impl FnMut(&Sample) -> Result<()>,
) -> Result<StreamedRun> {
    check_recorded_steps(duration_s, model.step_s())?;
    let fir = AntiAliasFir::for_factor(decimate.max(2));
    let mut dec = (decimate > 1).then(|| RowDecimator::new(&fir));
    let mut desc = DescriptorStream::new(model, op, transient_s);
    let mut tail = Trajectory {
        sample_rate_hz: 1.0 / model.step_s(),
        ..Trajectory::default()
    };
    let mut rows = 0usize;
    let mut failure: Option<Error> = None;
    let mut emit = |s: &Sample, rows: &mut usize| {
        if failure.is_none() {
            match row(s) {
                Ok(()) => *rows += 1,
                Err(e) => failure = Some(e),
            }
        }
    };
    simulate::run_with(model, op, duration_s, |sys, t, y, exc| {
        let s = sys.sample(t, y, exc);
        desc.push(
            s.t_s,
            (s.x_m, s.xdot_m_s, s.force_n),
            Vector4::new(
                s.theta_p_rad,
                s.thetadot_p_rad_s,
                s.theta_g_rad,
                s.thetadot_g_rad_s,
            ),
        );
        tail.push(&s);
        if tail.len() >= 2 * TAIL_STEPS {
            tail.drop_front(tail.len() - TAIL_STEPS);
        }
        match &mut dec {
            Some(d) => {
                if let Some(r) = d.push(&s) {
                    emit(&r, &mut rows);
                }
            }
            None => emit(&s, &mut rows),
        }
    })?;
    if let Some(d) = dec {
        for r in d.finish() {
            emit(&r, &mut rows);
        }
    }
    if let Some(e) = failure {
        return Err(e);
    }
    if tail.len() > TAIL_STEPS {
        tail.drop_front(tail.len() - TAIL_STEPS);
    }
    Ok(StreamedRun {
        tail,
        descriptors: desc.finish(None),
        rows,
    })
}
