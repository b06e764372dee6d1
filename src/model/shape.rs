//! The shape of a steady orbit in the phase plane, read from its spectrum: the fraction of ẋ's
//! AC power at each harmonic of the forcing frequency. A period-1 ellipse (x and ẋ sinusoids at
//! the forcing frequency) puts all of it at the fundamental; every loop the orbit adds carries
//! power at a higher harmonic.

use crate::model::simulate::Trajectory;

/// An orbit counts as "close to an ellipse" when at least this fraction of ẋ's AC power sits at
/// the fundamental. With x = cos ωt + a cos 2ωt the fraction is 1/(1 + 4a²): 0.9 allows a ≈ 0.17,
/// a visibly egg-shaped but single, convex loop; a = 0.5 (50 %) already draws a second loop.
pub const ELLIPSE_FUNDAMENTAL_FRACTION: f64 = 0.9;

/// Fractions of ẋ's AC power at harmonics 1..=`harmonics` of `fundamental_hz`, over the samples
/// at t ≥ `from_s`, trimmed to a whole number of fundamental periods (so each harmonic falls on
/// a DFT bin). Element 0 is the fundamental. None when less than one period is left or ẋ is
/// constant.
pub fn harmonic_power_fractions(
    t_s: &[f64],
    xdot_m_s: &[f64],
    from_s: f64,
    fundamental_hz: f64,
    harmonics: usize,
) -> Option<Vec<f64>> {
    let first = t_s.iter().position(|&t| t >= from_s)?;
    let span = t_s.last()? - t_s[first];
    let periods = (span * fundamental_hz).floor();
    if periods < 1.0 || fundamental_hz <= 0.0 {
        return None;
    }
    let end_t = t_s[first] + periods / fundamental_hz;
    // Half-open window [t0, t0 + whole periods).
    let last = t_s.iter().rposition(|&t| t < end_t - 1e-12)?;
    let (t, v) = (&t_s[first..=last], &xdot_m_s[first..=last]);
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
    if var <= 0.0 {
        return None;
    }
    let t0 = t[0];
    Some(
        (1..=harmonics)
            .map(|h| {
                let w = 2.0 * std::f64::consts::PI * h as f64 * fundamental_hz;
                let (mut c, mut s) = (0.0, 0.0);
                for (ti, vi) in t.iter().zip(v) {
                    let (sn, cs) = (w * (ti - t0)).sin_cos();
                    c += (vi - mean) * cs;
                    s += (vi - mean) * sn;
                }
                // A sinusoid of amplitude A has power A²/2 and |Σ| = N·A/2.
                let amp2 = (2.0 * c / n).powi(2) + (2.0 * s / n).powi(2);
                0.5 * amp2 / var
            })
            .collect(),
    )
}

/// [`harmonic_power_fractions`] of a run's ẋ after `from_s`.
pub fn xdot_harmonic_fractions(
    traj: &Trajectory,
    from_s: f64,
    fundamental_hz: f64,
    harmonics: usize,
) -> Option<Vec<f64>> {
    harmonic_power_fractions(&traj.t_s, &traj.xdot_m_s, from_s, fundamental_hz, harmonics)
}
