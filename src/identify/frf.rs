//! Stage 1 of identification: the housing's transfer path from the run-up. The input torque
//! flange sees the dynamic mesh force F through κλp and its 2nd-order low-pass; each accelerometer
//! sees τ_b Σ_m g_sm H_m(ω) F. Their ratio at the mesh harmonics, swept through 195–1800 Hz by the
//! run-up, is an FRF that holds only housing parameters:
//!
//! acc_s / T_in = τ_b/(κ λp) · Σ_m g_sm · (−ω²)/(m_m(ω_m² − ω² + 2jζ_m ω_m ω)) / LP(jω)
//!
//! (the DAQ's anti-alias filter and the tacho's phase are common to both channels and cancel). It
//! is fitted by variable projection: the mode frequencies and damping ratios by Levenberg–Marquardt,
//! the real mode gains g_sm by linear least squares inside every evaluation.

use nalgebra::{DMatrix, DVector};
use rustfft::num_complex::Complex64;

use super::lm::{self, LmOptions};
use crate::bench::Housing;
use crate::dsp::order_cut::OrderTrack;

/// Width of the rpm bins in which window values are averaged into one FRF point, rpm.
pub const FRF_BIN_RPM: f64 = 100.0;
/// Lowest coherence γ² of an FRF point that is fitted (below it, noise dominates the torque).
pub const MIN_COHERENCE: f64 = 0.5;
/// Floor of an FRF point's relative standard error: the model's own error (the bench chain is
/// not exactly the analogue FRF) is never taken as smaller than this.
pub const REL_ERROR_FLOOR: f64 = 0.01;
/// Search range of each mode-frequency factor (ln), and of each damping factor.
const LN_FREQ_BOUND: f64 = 0.3;
const LN_DAMPING_BOUNDS: (f64, f64) = (-1.6, 1.6);

/// One measured FRF point: accelerometer `sensor` per input torque at `freq_hz`.
#[derive(Debug, Clone, Copy)]
pub struct FrfPoint {
    /// Accelerometer index (housing order).
    pub sensor: usize,
    /// Mesh harmonic h (order h·Z1).
    pub harmonic: usize,
    /// Frequency, Hz (the windows' mean, weighted by the accelerometer's power).
    pub freq_hz: f64,
    /// H2 estimate Σ|X|² / ΣT·X̄, (m/s²)/(N·m): the torque flange is the noisy channel (its
    /// noise is ~1 N·m against a mesh-order torque of ~0.1 N·m per window), and H2 is unbiased by
    /// noise on the reference where H1 = ΣX·T̄/Σ|T|² falls by the torque's noise-to-signal ratio.
    pub h: Complex64,
    /// Relative standard error of |H| (Bendat & Piersol: √((1−γ²)/(2nγ²))), floored.
    pub rel_error: f64,
}

/// H2 estimates of every accelerometer against the torque channel, per mesh harmonic and rpm bin.
/// `acc` and `torque` index the channels of `track`; its orders are h·Z1 for h = 1, 2, ….
pub fn measure_frf(track: &OrderTrack, acc: &[usize], torque: usize) -> Vec<FrfPoint> {
    let mut out = Vec::new();
    for (oi, &order) in track.orders.iter().enumerate() {
        for (s, &ch) in acc.iter().enumerate() {
            // Group window indices by rpm bin.
            let mut bins: std::collections::BTreeMap<i64, Vec<usize>> = Default::default();
            for (w, win) in track.windows.iter().enumerate() {
                bins.entry((win.speed_rpm / FRF_BIN_RPM).floor() as i64)
                    .or_default()
                    .push(w);
            }
            for ws in bins.values() {
                let (mut sxt, mut stt, mut sxx, mut sf, mut n) =
                    (Complex64::new(0.0, 0.0), 0.0, 0.0, 0.0, 0usize);
                for &w in ws {
                    let (Some(x), Some(t)) = (track.values[ch][oi][w], track.values[torque][oi][w])
                    else {
                        continue;
                    };
                    sxt += x * t.conj();
                    stt += t.norm_sqr();
                    sxx += x.norm_sqr();
                    sf += order * track.windows[w].speed_rpm / 60.0 * x.norm_sqr();
                    n += 1;
                }
                if n < 2 || stt <= 0.0 || sxx <= 0.0 {
                    continue;
                }
                let coh = sxt.norm_sqr() / (sxx * stt);
                if coh < MIN_COHERENCE {
                    continue;
                }
                let rel = ((1.0 - coh) / (2.0 * n as f64 * coh))
                    .sqrt()
                    .max(REL_ERROR_FLOOR);
                out.push(FrfPoint {
                    sensor: s,
                    harmonic: oi + 1,
                    freq_hz: sf / sxx,
                    h: sxx / sxt.conj(),
                    rel_error: rel,
                });
            }
        }
    }
    out
}

/// The analogue FRF terms of the housing: mode m's accelerance per input torque at f, without
/// its gain (τ_b/(κλp) · (−ω²)/(m_m(ω_m² − ω² + 2jζ_mω_mω)) / LP(jω)).
fn mode_term(
    housing: &Housing,
    lambda_p_m: f64,
    m: usize,
    f_m: f64,
    zeta_m: f64,
    f: f64,
) -> Complex64 {
    let mode = &housing.modes[m];
    let w = 2.0 * std::f64::consts::PI * f;
    let wm = 2.0 * std::f64::consts::PI * f_m;
    let wc = 2.0 * std::f64::consts::PI * housing.torque_input.bandwidth_hz;
    let acc = Complex64::new(-w * w, 0.0)
        / (mode.modal_mass_kg * Complex64::new(wm * wm - w * w, 2.0 * zeta_m * wm * w));
    let lp = Complex64::new(wc * wc, 0.0)
        / Complex64::new(wc * wc - w * w, std::f64::consts::SQRT_2 * wc * w);
    let c = housing.bearing_transmissibility
        / (housing.torque_input.mesh_transmissibility * lambda_p_m);
    acc * c / lp
}

/// The fitted housing path.
#[derive(Debug, Clone)]
pub struct HousingFit {
    /// Factor on each mode's frequency, with its standard error.
    pub frequency_factor: Vec<(f64, f64)>,
    /// Factor on each mode's damping ratio, with its standard error.
    pub damping_factor: Vec<(f64, f64)>,
    /// Factor on each (accelerometer, mode) gain, with its standard error.
    pub gain_factor: Vec<Vec<(f64, f64)>>,
    /// RMS of the normalized residuals (≈ 1 when the model explains the points to their noise).
    pub residual_rms: f64,
    /// Points fitted.
    pub points: usize,
    /// Lowest and highest frequency fitted, Hz.
    pub band_hz: (f64, f64),
}

/// A uniform population range as a Gaussian prior (its mean and standard deviation).
#[derive(Debug, Clone, Copy)]
pub struct Prior {
    /// Mean.
    pub mean: f64,
    /// Standard deviation.
    pub sd: f64,
}

impl Prior {
    /// The prior of a uniform range [a, b] (mean, width/√12).
    pub fn uniform(r: [f64; 2]) -> Prior {
        Prior {
            mean: 0.5 * (r[0] + r[1]),
            sd: (r[1] - r[0]) / 12f64.sqrt(),
        }
    }

    /// The prior of ln x for x uniform on [a, b] > 0 (moments of ln x by the range's ends).
    pub fn uniform_ln(r: [f64; 2]) -> Prior {
        Prior {
            mean: 0.5 * (r[0].ln() + r[1].ln()),
            sd: (r[1].ln() - r[0].ln()) / 12f64.sqrt(),
        }
    }
}

/// The population priors of the housing factors: every estimate is a maximum a posteriori one,
/// so a parameter the recording cannot see (a mode above the band) stays at its prior, with the
/// prior's spread, instead of running off along a direction the data do not constrain.
#[derive(Debug, Clone, Copy)]
pub struct HousingPriors {
    /// ln of the mode-frequency factor.
    pub ln_frequency: Prior,
    /// ln of the mode-damping factor.
    pub ln_damping: Prior,
    /// The mode-gain factor.
    pub gain: Prior,
}

struct Problem<'a> {
    housing: &'a Housing,
    lambda_p_m: f64,
    points: &'a [FrfPoint],
    sensors: usize,
    priors: HousingPriors,
}

impl Problem<'_> {
    fn modes(&self) -> usize {
        self.housing.modes.len()
    }

    /// (f_m, ζ_m) of parameter vector φ = (ln frequency factor…, ln damping factor…).
    fn mode_params(&self, phi: &[f64]) -> Vec<(f64, f64)> {
        let m = self.modes();
        (0..m)
            .map(|i| {
                let mode = &self.housing.modes[i];
                (
                    mode.frequency_hz * phi[i].exp(),
                    (mode.damping_ratio * phi[m + i].exp()).min(0.5),
                )
            })
            .collect()
    }

    /// Normalized residuals (Re, Im per point) for mode parameters φ and gains g[s][m].
    fn residuals(&self, phi: &[f64], gains: &[Vec<f64>]) -> Vec<f64> {
        let mp = self.mode_params(phi);
        let mut r = Vec::with_capacity(2 * self.points.len());
        for p in self.points {
            let mut model = Complex64::new(0.0, 0.0);
            for (m, &(f_m, z_m)) in mp.iter().enumerate() {
                model += gains[p.sensor][m]
                    * mode_term(self.housing, self.lambda_p_m, m, f_m, z_m, p.freq_hz);
            }
            let d = (model - p.h) / (p.h.norm() * p.rel_error);
            r.push(d.re);
            r.push(d.im);
        }
        let m = self.modes();
        let pr = &self.priors;
        for i in 0..m {
            r.push((phi[i] - pr.ln_frequency.mean) / pr.ln_frequency.sd);
            r.push((phi[m + i] - pr.ln_damping.mean) / pr.ln_damping.sd);
        }
        for (s, g) in gains.iter().enumerate() {
            for (j, gj) in g.iter().enumerate() {
                let nominal = self.housing.accelerometers[s].mode_gains[j];
                r.push((gj / nominal - pr.gain.mean) / pr.gain.sd);
            }
        }
        r
    }

    /// The gains that best fit the points at φ (linear least squares per sensor).
    fn gains(&self, phi: &[f64]) -> Option<Vec<Vec<f64>>> {
        let mp = self.mode_params(phi);
        let m = self.modes();
        (0..self.sensors)
            .map(|s| {
                let pts: Vec<&FrfPoint> = self.points.iter().filter(|p| p.sensor == s).collect();
                if pts.len() < m {
                    return None;
                }
                let rows = 2 * pts.len();
                let mut a = DMatrix::zeros(rows + m, m);
                let mut b = DVector::zeros(rows + m);
                // The gain prior: (g/g_nominal − mean)/sd, linear in g.
                for j in 0..m {
                    let nominal = self.housing.accelerometers[s].mode_gains[j];
                    a[(rows + j, j)] = 1.0 / (nominal * self.priors.gain.sd);
                    b[rows + j] = self.priors.gain.mean / self.priors.gain.sd;
                }
                for (i, p) in pts.iter().enumerate() {
                    let scale = 1.0 / (p.h.norm() * p.rel_error);
                    for (j, &(f_m, z_m)) in mp.iter().enumerate() {
                        let t = mode_term(self.housing, self.lambda_p_m, j, f_m, z_m, p.freq_hz)
                            * scale;
                        a[(2 * i, j)] = t.re;
                        a[(2 * i + 1, j)] = t.im;
                    }
                    b[2 * i] = p.h.re * scale;
                    b[2 * i + 1] = p.h.im * scale;
                }
                let g = a.svd(true, true).solve(&b, 1e-12).ok()?;
                Some(g.iter().copied().collect())
            })
            .collect()
    }

    fn projected(&self, phi: &[f64]) -> Option<Vec<f64>> {
        let g = self.gains(phi)?;
        Some(self.residuals(phi, &g))
    }
}

/// Fits the housing path to the FRF points; None when there are too few points per sensor.
pub fn fit_housing(
    housing: &Housing,
    lambda_p_m: f64,
    points: &[FrfPoint],
    priors: HousingPriors,
) -> Option<HousingFit> {
    let sensors = housing.accelerometers.len();
    let prob = Problem {
        housing,
        lambda_p_m,
        points,
        sensors,
        priors,
    };
    let m = prob.modes();
    // Coarse start: the in-band modes' frequency factors on a grid (a mode 10 % off puts the
    // start on the wrong side of a resonance, where the complex residual is not convex).
    let band_hi = points.iter().map(|p| p.freq_hz).fold(0.0, f64::max);
    let in_band: Vec<usize> = (0..m)
        .filter(|&i| housing.modes[i].frequency_hz < band_hi)
        .collect();
    let grid: Vec<f64> = (-6..=6).map(|i| f64::from(i) * 0.025).collect();
    let mut best: Option<(f64, Vec<f64>)> = None;
    let mut centre = vec![priors.ln_frequency.mean; m];
    centre.extend(vec![priors.ln_damping.mean; m]);
    let mut starts: Vec<Vec<f64>> = vec![centre];
    for &i in &in_band {
        starts = starts
            .iter()
            .flat_map(|s| {
                grid.iter().map(move |&g| {
                    let mut s = s.clone();
                    s[i] = priors.ln_frequency.mean + g;
                    s
                })
            })
            .collect();
    }
    for s in starts {
        if let Some(r) = prob.projected(&s) {
            let c: f64 = r.iter().map(|x| x * x).sum();
            if best.as_ref().is_none_or(|(b, _)| c < *b) {
                best = Some((c, s));
            }
        }
    }
    let (_, start) = best?;
    let mut bounds = vec![(-LN_FREQ_BOUND, LN_FREQ_BOUND); m];
    bounds.extend(vec![LN_DAMPING_BOUNDS; m]);
    let opts = LmOptions {
        step: vec![1e-4; 2 * m],
        bounds,
        max_iterations: 60,
        tolerance: 1e-10,
        central: true,
    };
    let fit = lm::fit(|p: &[f64]| prob.projected(p), &start, &opts)?;
    let phi = fit.params.clone();
    let gains = prob.gains(&phi)?;
    // Covariance of every parameter together (mode parameters and gains): the full Jacobian.
    let mut flat: Vec<f64> = phi.clone();
    for g in &gains {
        flat.extend(g);
    }
    let unflat = |p: &[f64]| -> Option<Vec<f64>> {
        let g: Vec<Vec<f64>> = (0..sensors)
            .map(|s| p[2 * m + s * m..2 * m + (s + 1) * m].to_vec())
            .collect();
        Some(prob.residuals(&p[..2 * m], &g))
    };
    let mut full_bounds = opts.bounds.clone();
    full_bounds.extend(vec![(f64::NEG_INFINITY, f64::INFINITY); sensors * m]);
    let mut steps = opts.step.clone();
    steps.extend(flat[2 * m..].iter().map(|g| 1e-6 * g.abs().max(1e-3)));
    let full_opts = LmOptions {
        step: steps,
        bounds: full_bounds,
        ..opts
    };
    let r = fit.residuals.len();
    let r0 = unflat(&flat)?;
    let jac = lm::jacobian(&unflat, &flat, &r0, &full_opts)?;
    let dof = r.saturating_sub(flat.len()).max(1) as f64;
    let cov = (jac.transpose() * &jac)
        .try_inverse()
        .map(|inv| inv * (fit.rss / dof));
    let sd = |i: usize| {
        cov.as_ref()
            .map_or(f64::INFINITY, |c| c[(i, i)].max(0.0).sqrt())
    };
    let frequency_factor = (0..m)
        .map(|i| (phi[i].exp(), phi[i].exp() * sd(i)))
        .collect();
    let damping_factor = (0..m)
        .map(|i| (phi[m + i].exp(), phi[m + i].exp() * sd(m + i)))
        .collect();
    let gain_factor = (0..sensors)
        .map(|s| {
            (0..m)
                .map(|j| {
                    let nominal = housing.accelerometers[s].mode_gains[j];
                    let k = 2 * m + s * m + j;
                    (gains[s][j] / nominal, sd(k) / nominal.abs())
                })
                .collect()
        })
        .collect();
    let lo = points
        .iter()
        .map(|p| p.freq_hz)
        .fold(f64::INFINITY, f64::min);
    Some(HousingFit {
        frequency_factor,
        damping_factor,
        gain_factor,
        residual_rms: (fit.residuals[..2 * points.len()]
            .iter()
            .map(|x| x * x)
            .sum::<f64>()
            / (2 * points.len()) as f64)
            .sqrt(),
        points: points.len(),
        band_hz: (lo, band_hi),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn housing() -> Housing {
        Housing::from_toml_str(
            include_str!("../../models/housing-9x43.toml"),
            std::path::Path::new("housing-9x43.toml"),
        )
        .unwrap()
    }

    #[test]
    #[allow(clippy::needless_range_loop)] // sensor × mode tables indexed together
    fn recovers_mode_frequencies_and_gains_from_exact_frf_points() {
        // Points of the analogue FRF itself at known factors (no noise): the fit returns them.
        let h = housing();
        let lambda_p = 0.02;
        let (ff, df) = ([0.95, 1.06, 1.0, 1.0], [1.2, 0.8, 1.0, 1.0]);
        let gf = [
            [1.1, 0.9, 1.0, 1.0],
            [0.8, 1.2, 1.0, 1.0],
            [1.0, 1.0, 1.0, 1.0],
        ];
        let mut points = Vec::new();
        for s in 0..3 {
            for k in 0..160 {
                let f = 200.0 + 10.0 * f64::from(k);
                let mut v = Complex64::new(0.0, 0.0);
                for m in 0..4 {
                    let mode = &h.modes[m];
                    v += h.accelerometers[s].mode_gains[m]
                        * gf[s][m]
                        * mode_term(
                            &h,
                            lambda_p,
                            m,
                            mode.frequency_hz * ff[m],
                            mode.damping_ratio * df[m],
                            f,
                        );
                }
                points.push(FrfPoint {
                    sensor: s,
                    harmonic: 1,
                    freq_hz: f,
                    h: v,
                    rel_error: REL_ERROR_FLOOR,
                });
            }
        }
        let priors = HousingPriors {
            ln_frequency: Prior::uniform_ln([0.9, 1.1]),
            ln_damping: Prior::uniform_ln([0.7, 1.4]),
            gain: Prior::uniform([0.7, 1.4]),
        };
        let fit = fit_housing(&h, lambda_p, &points, priors).expect("fit");
        for m in 0..2 {
            assert!(
                (fit.frequency_factor[m].0 - ff[m]).abs() < 1e-3,
                "{:?}",
                fit.frequency_factor
            );
            assert!(
                (fit.damping_factor[m].0 - df[m]).abs() < 2e-2,
                "{:?}",
                fit.damping_factor
            );
            for s in 0..3 {
                assert!(
                    (fit.gain_factor[s][m].0 - gf[s][m]).abs() < 2e-2,
                    "sensor {s} mode {m}: {:?}",
                    fit.gain_factor[s][m]
                );
            }
        }
        // The in-band modes are pinned far tighter than the population spread (σ ≪ 5.8 %).
        assert!(fit.frequency_factor[0].1 < 0.005 && fit.frequency_factor[1].1 < 0.005);
    }
}
