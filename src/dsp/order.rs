//! Order analysis on the pinion shaft: the shaft-angle curve from revolution (or pulse) times,
//! angular resampling of a time signal onto an equal-angle grid and back, the amplitude-calibrated
//! order spectrum, and the named orders of a gear pair with their amplitudes (or `above_nyquist`).
//!
//! Conventions (crate-wide, see the crate docs): orders are relative to the pinion shaft; the mesh order is
//! Z1; the gear shaft order is Z1/Z2; spectra are one-sided and amplitude-calibrated (a sine of
//! amplitude A at an order that falls on a bin peaks at A; Hann coherent gain corrected); any order
//! whose frequency at the segment's top speed exceeds 0.45·fs is [`OrderValue::AboveNyquist`].
//!
//! Angle interpolation: the shaft angle θ(t) is a monotone piecewise-cubic Hermite curve through
//! the known (t_k, θ_k) nodes, with node slopes from the three-point (parabolic) formula clamped by
//! the Fritsch–Carlson bounds. It reproduces a quadratic θ(t), i.e. a linear speed ramp, exactly.
//! Signal interpolation: 6-point (quintic) Lagrange on the time samples. Its mean gain is
//! 0.9999970 at 0.05·fs, 0.99873 at 0.14·fs and 0.9695 at 0.25·fs (4-point cubic Lagrange:
//! 0.99985, 0.9916, 0.928; computed over 101 fractional offsets), which is why it was preferred
//! over a cubic.

use crate::error::DspError;
use rayon::prelude::*;
use rustfft::num_complex::Complex;
use serde::{Deserialize, Serialize};

use crate::dsp::validate;
use crate::error::{Error, Result};

/// Fraction of the sample rate above which an order is not measurable.
pub const NYQUIST_FRACTION: f64 = 0.45;

/// Shaft angle (in revolutions) as a function of time (in s): a monotone cubic Hermite curve
/// through known (time, angle) nodes.
#[derive(Debug, Clone, PartialEq)]
pub struct ShaftAngle {
    t_s: Vec<f64>,
    revs: Vec<f64>,
    slope_rev_per_s: Vec<f64>,
}

impl ShaftAngle {
    /// Curve through nodes (`times_s[k]`, `revs[k]`); both strictly increasing, at least 2 nodes.
    ///
    /// # Errors
    /// [`Error::TooShort`] for fewer than 2 nodes, [`Error::InvalidArgument`] when the lengths differ
    /// or either list is not finite and strictly increasing.
    pub fn new(times_s: &[f64], revs: &[f64]) -> Result<Self> {
        if times_s.len() != revs.len() {
            return Err(Error::InvalidArgument {
                name: "revs".into(),
                value: format!("{} nodes", revs.len()),
                allowed: format!("as many nodes as times_s ({})", times_s.len()),
            });
        }
        if times_s.len() < 2 {
            return Err(Error::TooShort {
                what: "shaft-angle nodes".into(),
                needed: 2,
                got: times_s.len(),
            });
        }
        check_increasing("times_s", times_s)?;
        check_increasing("revs", revs)?;
        let n = times_s.len();
        let h: Vec<f64> = times_s.windows(2).map(|w| w[1] - w[0]).collect();
        let s: Vec<f64> = revs
            .windows(2)
            .zip(&h)
            .map(|(w, hi)| (w[1] - w[0]) / hi)
            .collect();
        let mut m = vec![0.0; n];
        if n == 2 {
            m[0] = s[0];
            m[1] = s[0];
        } else {
            m[0] = ((2.0 * h[0] + h[1]) * s[0] - h[0] * s[1]) / (h[0] + h[1]);
            let (a, b) = (n - 2, n - 3);
            m[n - 1] = ((2.0 * h[a] + h[b]) * s[a] - h[a] * s[b]) / (h[a] + h[b]);
            for i in 1..n - 1 {
                m[i] = (h[i] * s[i - 1] + h[i - 1] * s[i]) / (h[i - 1] + h[i]);
            }
        }
        // Fritsch–Carlson: 0 <= m <= 3·(adjacent secants) keeps every segment monotone.
        for (i, mi) in m.iter_mut().enumerate() {
            let left = if i > 0 { s[i - 1] } else { s[0] };
            let right = if i < n - 1 { s[i] } else { s[n - 2] };
            *mi = mi.clamp(0.0, 3.0 * left.min(right));
        }
        Ok(Self {
            t_s: times_s.to_vec(),
            revs: revs.to_vec(),
            slope_rev_per_s: m,
        })
    }

    /// Curve through revolution start times: node k is (`rev_times_s[k]`, k revolutions).
    ///
    /// # Errors
    /// As [`ShaftAngle::new`].
    pub fn from_rev_times(rev_times_s: &[f64]) -> Result<Self> {
        let revs: Vec<f64> = (0..rev_times_s.len()).map(|k| k as f64).collect();
        Self::new(rev_times_s, &revs)
    }

    /// First node time, in s.
    pub fn start_s(&self) -> f64 {
        self.t_s[0]
    }

    /// Last node time, in s.
    pub fn end_s(&self) -> f64 {
        self.t_s[self.t_s.len() - 1]
    }

    /// Angle at the first node, in revolutions.
    pub fn start_revs(&self) -> f64 {
        self.revs[0]
    }

    /// Angle at the last node, in revolutions.
    pub fn end_revs(&self) -> f64 {
        self.revs[self.revs.len() - 1]
    }

    /// Lowest shaft rate on the curve (node slopes and segment averages), in rev/s.
    pub fn min_rate_hz(&self) -> f64 {
        self.rates().fold(f64::INFINITY, f64::min)
    }

    /// Highest shaft rate on the curve (node slopes and segment averages), in rev/s.
    pub fn max_rate_hz(&self) -> f64 {
        self.rates().fold(0.0, f64::max)
    }

    fn rates(&self) -> impl Iterator<Item = f64> + '_ {
        let secants = self
            .t_s
            .windows(2)
            .zip(self.revs.windows(2))
            .map(|(t, r)| (r[1] - r[0]) / (t[1] - t[0]));
        self.slope_rev_per_s.iter().copied().chain(secants)
    }

    /// Angle at time `t_s` (s), in revolutions; linear extrapolation with the end slopes outside.
    pub fn revs_at(&self, t_s: f64) -> f64 {
        let n = self.t_s.len();
        if t_s <= self.t_s[0] {
            return self.revs[0] + self.slope_rev_per_s[0] * (t_s - self.t_s[0]);
        }
        if t_s >= self.t_s[n - 1] {
            return self.revs[n - 1] + self.slope_rev_per_s[n - 1] * (t_s - self.t_s[n - 1]);
        }
        let i = self.t_s.partition_point(|&tk| tk <= t_s) - 1;
        let h = self.t_s[i + 1] - self.t_s[i];
        self.hermite(i, (t_s - self.t_s[i]) / h).0
    }

    /// Hermite value and d(value)/du on segment `i` at local coordinate `u` in [0, 1].
    fn hermite(&self, i: usize, u: f64) -> (f64, f64) {
        let h = self.t_s[i + 1] - self.t_s[i];
        let (y0, y1) = (self.revs[i], self.revs[i + 1]);
        let (m0, m1) = (self.slope_rev_per_s[i] * h, self.slope_rev_per_s[i + 1] * h);
        let u2 = u * u;
        let u3 = u2 * u;
        let v = (2.0 * u3 - 3.0 * u2 + 1.0) * y0
            + (u3 - 2.0 * u2 + u) * m0
            + (-2.0 * u3 + 3.0 * u2) * y1
            + (u3 - u2) * m1;
        let dv = (6.0 * u2 - 6.0 * u) * y0
            + (3.0 * u2 - 4.0 * u + 1.0) * m0
            + (-6.0 * u2 + 6.0 * u) * y1
            + (3.0 * u2 - 2.0 * u) * m1;
        (v, dv)
    }

    /// Time (s) at which the shaft reaches angle `revs` (revolutions): the inverse of
    /// [`ShaftAngle::revs_at`], by safeguarded Newton iteration inside the bracketing segment.
    pub fn time_at(&self, revs: f64) -> f64 {
        let n = self.revs.len();
        if revs <= self.revs[0] {
            let m = self.slope_rev_per_s[0].max(self.first_secant());
            return self.t_s[0] + (revs - self.revs[0]) / m;
        }
        if revs >= self.revs[n - 1] {
            let m = self.slope_rev_per_s[n - 1].max(self.last_secant());
            return self.t_s[n - 1] + (revs - self.revs[n - 1]) / m;
        }
        let i = self.revs.partition_point(|&r| r <= revs) - 1;
        self.time_in_segment(i, revs)
    }

    /// [`ShaftAngle::time_at`] for angles visited in increasing order: `seg` (start at 0) is the
    /// bracketing segment of the previous call and only moves forward, so there is no search.
    fn time_at_increasing(&self, revs: f64, seg: &mut usize) -> f64 {
        let n = self.revs.len();
        if revs <= self.revs[0] || revs >= self.revs[n - 1] {
            return self.time_at(revs);
        }
        while self.revs[*seg + 1] <= revs {
            *seg += 1;
        }
        self.time_in_segment(*seg, revs)
    }

    /// Newton solve of revs_at(t) = `revs` inside segment `i` (revs[i] <= revs < revs[i + 1]).
    fn time_in_segment(&self, i: usize, revs: f64) -> f64 {
        let (y0, y1) = (self.revs[i], self.revs[i + 1]);
        let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
        let mut u = (revs - y0) / (y1 - y0);
        for _ in 0..60 {
            let (v, dv) = self.hermite(i, u);
            let f = v - revs;
            if f.abs() <= 1e-15 * revs.abs().max(1.0) {
                break;
            }
            if f > 0.0 {
                hi = u;
            } else {
                lo = u;
            }
            let newton = u - f / dv;
            u = if dv > 0.0 && newton > lo && newton < hi {
                newton
            } else {
                0.5 * (lo + hi)
            };
            if hi - lo < 1e-16 {
                break;
            }
        }
        self.t_s[i] + u * (self.t_s[i + 1] - self.t_s[i])
    }

    fn first_secant(&self) -> f64 {
        (self.revs[1] - self.revs[0]) / (self.t_s[1] - self.t_s[0])
    }

    fn last_secant(&self) -> f64 {
        let n = self.revs.len();
        (self.revs[n - 1] - self.revs[n - 2]) / (self.t_s[n - 1] - self.t_s[n - 2])
    }
}

fn check_increasing(name: &str, v: &[f64]) -> Result<()> {
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(Error::Dsp(DspError::NonFinite {
            what: name.into(),
            index: i,
            value: v[i],
        }));
    }
    if let Some(i) = v.windows(2).position(|w| w[1] <= w[0]) {
        return Err(Error::InvalidArgument {
            name: format!("{name}[{}]", i + 1),
            value: format!("{} after {}", v[i + 1], v[i]),
            allowed: "strictly increasing values".into(),
        });
    }
    Ok(())
}

pub(crate) fn check_positive(name: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(Error::InvalidArgument {
            name: name.into(),
            value: v.to_string(),
            allowed: "a finite value > 0".into(),
        })
    }
}

/// 6-point Lagrange interpolation of `x` at fractional index `p`; indices clamped to the ends.
fn lagrange6(x: &[f64], p: f64) -> f64 {
    let n = x.len() as isize;
    let (base, w) = lagrange6_weights(p);
    let mut acc = 0.0;
    for (k, wk) in w.iter().enumerate() {
        let idx = (base + k as isize - 2).clamp(0, n - 1) as usize;
        acc += wk * x[idx];
    }
    acc
}

/// Base index and the 6 Lagrange weights (nodes base−2 … base+3) at fractional index `p`.
///
/// w_j = Π_{m≠j} (μ − m) / Π_{m≠j} (j − m): the numerators from prefix and suffix products of
/// the six factors μ − m, the denominators the exact integers −120, 24, −12, 12, −24, 120.
fn lagrange6_weights(p: f64) -> (isize, [f64; 6]) {
    const DENOM: [f64; 6] = [-120.0, 24.0, -12.0, 12.0, -24.0, 120.0];
    let base = p.floor();
    let mu = p - base;
    let a = [mu + 2.0, mu + 1.0, mu, mu - 1.0, mu - 2.0, mu - 3.0];
    let mut pre = [1.0; 6];
    for k in 1..6 {
        pre[k] = pre[k - 1] * a[k - 1];
    }
    let mut suf = [1.0; 6];
    for k in (0..5).rev() {
        suf[k] = suf[k + 1] * a[k + 1];
    }
    let mut w = [0.0; 6];
    for k in 0..6 {
        w[k] = pre[k] * suf[k] / DENOM[k];
    }
    (base as isize, w)
}

/// Fractional offsets averaged by [`lagrange6_mean_gain`]: midpoints of 64 equal steps. H is
/// smooth in μ, so the midpoint rule's relative error falls as 1/steps²: against 2048 steps it is
/// 1.3e-7 at 0.14·fs, 2.8e-6 at 0.25·fs and 3.3e-5 at 0.45·fs.
const GAIN_OFFSETS: usize = 64;

/// Mean complex gain of the 6-point Lagrange interpolation of [`lagrange6`] for a tone at
/// `freq_over_fs` (frequency over the sample rate, 0 ..= 0.5), averaged over the fractional offset.
///
/// A tone e^{iωn} interpolated at p = base + μ reads e^{iωp}·H(μ), H(μ) = Σ_j w_j(μ)·e^{iω(j−2−μ)}.
/// An angle grid visits every μ evenly (its samples advance by less than one time sample, at
/// positions incommensurate with the time grid), so a DFT over many grid samples sees the mean of
/// H: this is the factor that order tracking divides by (|H| is 0.99873 at 0.14·fs, see the module
/// docs). The scatter of H about its mean lands in other orders as a small noise floor.
pub(crate) fn lagrange6_mean_gain(freq_over_fs: f64) -> Complex<f64> {
    let omega = 2.0 * std::f64::consts::PI * freq_over_fs;
    // e^{iω(j−2)} for the six nodes, and e^{−iωμ} stepped from offset to offset.
    let nodes: [Complex<f64>; 6] =
        std::array::from_fn(|j| Complex::from_polar(1.0, omega * (j as f64 - 2.0)));
    let step = Complex::from_polar(1.0, -omega / GAIN_OFFSETS as f64);
    let mut shift = Complex::from_polar(1.0, -0.5 * omega / GAIN_OFFSETS as f64);
    let mut acc = Complex::new(0.0, 0.0);
    for m in 0..GAIN_OFFSETS {
        let mu = (m as f64 + 0.5) / GAIN_OFFSETS as f64;
        let (_, w) = lagrange6_weights(mu);
        let h: Complex<f64> = w.iter().zip(&nodes).map(|(wj, e)| e * *wj).sum();
        acc += h * shift;
        shift *= step;
    }
    acc / GAIN_OFFSETS as f64
}

/// A signal sampled at equal shaft angles: `samples_per_rev` samples per pinion revolution over
/// `revs` whole revolutions (sample j is at angle j / `samples_per_rev` rev from the first node).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AngleSignal {
    /// Samples per shaft revolution.
    pub samples_per_rev: usize,
    /// Whole revolutions covered.
    pub revs: usize,
    /// Samples, in the unit of the input signal; length `samples_per_rev × revs`.
    pub data: Vec<f64>,
}

/// Smallest samples-per-revolution that resamples `rev_times_s` at `fs_hz` without aliasing
/// (angular rate at the slowest speed ≥ fs), rounded up to a power of two.
///
/// # Errors
/// As [`ShaftAngle::from_rev_times`]; [`Error::InvalidArgument`] for a bad `fs_hz`.
pub fn min_samples_per_rev(fs_hz: f64, rev_times_s: &[f64]) -> Result<usize> {
    check_positive("fs_hz", fs_hz)?;
    let curve = ShaftAngle::from_rev_times(rev_times_s)?;
    Ok(needed_spr(fs_hz, curve.min_rate_hz()).next_power_of_two())
}

fn needed_spr(fs_hz: f64, min_rate_hz: f64) -> usize {
    if min_rate_hz > 0.0 {
        (fs_hz / min_rate_hz).ceil().max(4.0) as usize
    } else {
        usize::MAX
    }
}

/// Resample `x` (sample i at t = i / `fs_hz` s) onto an equal-angle grid of `samples_per_rev`
/// samples per revolution between the first and last of `rev_times_s` (s, start of each revolution).
///
/// Anti-aliasing: no low-pass is applied; instead the call fails when the angle grid would be
/// coarser than the time grid anywhere (samples_per_rev × slowest shaft rate < fs), because content
/// between the angular Nyquist and fs/2 would fold into the order spectrum. Raise `samples_per_rev`
/// (see [`min_samples_per_rev`]) or split the record. A grid finer than the time grid is allowed:
/// orders above 0.45·fs at the top speed carry no information and
/// [`order_amplitudes`] reports them as [`OrderValue::AboveNyquist`].
///
/// # Errors
/// [`DspError::TooFewRevolutions`] for fewer than 2 revolutions, [`DspError::AngularAliasing`],
/// [`Error::InvalidArgument`] for bad rates, grids or revolution times outside the record,
/// [`DspError::NonFinite`] for NaN/inf samples.
pub fn angular_resample(
    x: &[f64],
    fs_hz: f64,
    rev_times_s: &[f64],
    samples_per_rev: usize,
) -> Result<AngleSignal> {
    AngleGrid::new(x.len(), fs_hz, rev_times_s, samples_per_rev)?.resample(x)
}

/// The equal-angle grid of [`angular_resample`] for records of one length, with its interpolation
/// weights precomputed: resampling several channels of one record costs one weighted sum per
/// output sample each (same values as [`angular_resample`], bit for bit).
#[derive(Debug, Clone, PartialEq)]
pub struct AngleGrid {
    len: usize,
    samples_per_rev: usize,
    revs: usize,
    base: Vec<isize>,
    weights: Vec<[f64; 6]>,
}

impl AngleGrid {
    /// Grid for records of `len` samples at `fs_hz` (Hz) whose pinion revolutions start at
    /// `rev_times_s` (s), `samples_per_rev` samples per revolution.
    ///
    /// # Errors
    /// As [`angular_resample`] (except the non-finite-sample check, done by [`AngleGrid::resample`]).
    pub fn new(
        len: usize,
        fs_hz: f64,
        rev_times_s: &[f64],
        samples_per_rev: usize,
    ) -> Result<Self> {
        check_positive("fs_hz", fs_hz)?;
        if samples_per_rev < 4 {
            return Err(Error::InvalidArgument {
                name: "samples_per_rev".into(),
                value: samples_per_rev.to_string(),
                allowed: ">= 4".into(),
            });
        }
        if len < 6 {
            return Err(Error::TooShort {
                what: "signal samples".into(),
                needed: 6,
                got: len,
            });
        }
        if rev_times_s.len() < 3 {
            return Err(Error::Dsp(DspError::TooFewRevolutions {
                needed: 2,
                got: rev_times_s.len().saturating_sub(1),
            }));
        }
        let curve = ShaftAngle::from_rev_times(rev_times_s)?;
        let t_last = (len - 1) as f64 / fs_hz;
        if curve.start_s() < 0.0 || curve.end_s() > t_last {
            return Err(Error::InvalidArgument {
                name: "rev_times_s".into(),
                value: format!("{} .. {} s", curve.start_s(), curve.end_s()),
                allowed: format!("inside the record, 0 .. {t_last} s"),
            });
        }
        let min_rate = curve.min_rate_hz();
        let angular_rate_hz = samples_per_rev as f64 * min_rate;
        if angular_rate_hz < fs_hz {
            return Err(Error::Dsp(DspError::AngularAliasing {
                samples_per_rev,
                needed_samples_per_rev: needed_spr(fs_hz, min_rate),
                min_speed_rpm: min_rate * 60.0,
                angular_rate_hz,
                sample_rate_hz: fs_hz,
            }));
        }
        let revs = rev_times_s.len() - 1;
        let n = revs * samples_per_rev;
        let mut base = vec![0isize; n];
        let mut weights = vec![[0.0; 6]; n];
        // Chunks in parallel; each finds its first bracketing revolution, then walks forward.
        base.par_chunks_mut(GRID_CHUNK)
            .zip(weights.par_chunks_mut(GRID_CHUNK))
            .enumerate()
            .for_each(|(c, (b, w))| {
                let j0 = c * GRID_CHUNK;
                let r0 = j0 as f64 / samples_per_rev as f64;
                let mut seg = curve.revs.partition_point(|&r| r <= r0).saturating_sub(1);
                for (k, (bk, wk)) in b.iter_mut().zip(w.iter_mut()).enumerate() {
                    let angle = (j0 + k) as f64 / samples_per_rev as f64;
                    let t = curve.time_at_increasing(angle, &mut seg);
                    (*bk, *wk) = lagrange6_weights(t * fs_hz);
                }
            });
        Ok(AngleGrid {
            len,
            samples_per_rev,
            revs,
            base,
            weights,
        })
    }

    /// Resamples `x` (which must have the grid's record length) onto the grid.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for another length, [`DspError::NonFinite`] for NaN/inf samples.
    pub fn resample(&self, x: &[f64]) -> Result<AngleSignal> {
        let mut one = self.resample_many(&[x])?;
        Ok(one.remove(0))
    }

    /// Resamples several signals of the grid's record length onto the grid at once, the same
    /// values as [`AngleGrid::resample`] of each: output chunks in parallel, and within a chunk
    /// every signal in turn, so each chunk's weights are read from memory once for all signals.
    ///
    /// # Errors
    /// As [`AngleGrid::resample`], for the first signal that fails.
    pub fn resample_many(&self, xs: &[&[f64]]) -> Result<Vec<AngleSignal>> {
        for x in xs {
            if x.len() != self.len {
                return Err(Error::InvalidArgument {
                    name: "signal length".into(),
                    value: x.len().to_string(),
                    allowed: format!("{} samples, as the angle grid", self.len),
                });
            }
            validate::finite(x, "signal samples")?;
        }
        Ok(self.resample_many_finite(xs))
    }

    /// [`AngleGrid::resample_many`] of signals already checked: the grid's length, finite.
    pub(crate) fn resample_many_finite(&self, xs: &[&[f64]]) -> Vec<AngleSignal> {
        debug_assert!(xs.iter().all(|x| x.len() == self.len));
        let n_out = self.base.len();
        let mut outs: Vec<Vec<f64>> = xs.iter().map(|_| vec![0.0; n_out]).collect();
        let mut jobs: Vec<Vec<&mut [f64]>> = (0..n_out.div_ceil(GRID_CHUNK))
            .map(|_| Vec::with_capacity(xs.len()))
            .collect();
        for out in &mut outs {
            for (job, chunk) in jobs.iter_mut().zip(out.chunks_mut(GRID_CHUNK)) {
                job.push(chunk);
            }
        }
        jobs.into_par_iter()
            .enumerate()
            .for_each(|(c, mut chunks)| {
                let j0 = c * GRID_CHUNK;
                for (x, out) in xs.iter().zip(chunks.iter_mut()) {
                    let j1 = j0 + out.len();
                    interpolate(x, &self.base[j0..j1], &self.weights[j0..j1], out);
                }
            });
        outs.into_iter()
            .map(|data| AngleSignal {
                samples_per_rev: self.samples_per_rev,
                revs: self.revs,
                data,
            })
            .collect()
    }
}

/// Output points per parallel chunk of the angle grid (its weights, 56 bytes a point, stay in
/// cache while every channel is interpolated).
const GRID_CHUNK: usize = 4096;

/// out[j] = Σ_k weights[j][k] · x[base[j] + k − 2], k ascending, indices clamped to the record.
fn interpolate(x: &[f64], base: &[isize], weights: &[[f64; 6]], out: &mut [f64]) {
    let n = x.len() as isize;
    for ((o, &b), w) in out.iter_mut().zip(base).zip(weights) {
        *o = if b >= 2 && b + 3 < n {
            // Interior: no clamping; the sum in the same order as the clamped loop below.
            let s = &x[(b - 2) as usize..(b + 4) as usize];
            let mut acc = w[0] * s[0];
            acc += w[1] * s[1];
            acc += w[2] * s[2];
            acc += w[3] * s[3];
            acc += w[4] * s[4];
            acc += w[5] * s[5];
            acc
        } else {
            let mut acc = 0.0;
            for (k, wk) in w.iter().enumerate() {
                let idx = (b + k as isize - 2).clamp(0, n - 1) as usize;
                acc += wk * x[idx];
            }
            acc
        };
    }
}

/// A stretch of time samples: sample k of `data` is sample `first_sample + k` of the record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TimeSegment {
    /// Index of the first sample in the record's time grid (t = index / fs).
    pub first_sample: usize,
    /// Samples, in the unit of the angle signal.
    pub data: Vec<f64>,
}

/// Resample an [`AngleSignal`] back to the time grid (t = i / `fs_hz` s) for every sample time
/// inside [first, last] of `rev_times_s`: the inverse of [`angular_resample`].
///
/// # Errors
/// As [`ShaftAngle::from_rev_times`]; [`Error::InvalidArgument`] when `rev_times_s` does not
/// match the angle signal's revolutions.
pub fn time_resample(angle: &AngleSignal, fs_hz: f64, rev_times_s: &[f64]) -> Result<TimeSegment> {
    check_positive("fs_hz", fs_hz)?;
    if angle.samples_per_rev < 4 {
        return Err(Error::InvalidArgument {
            name: "angle.samples_per_rev".into(),
            value: angle.samples_per_rev.to_string(),
            allowed: ">= 4".into(),
        });
    }
    if rev_times_s.len() != angle.revs + 1 || angle.data.len() != angle.revs * angle.samples_per_rev
    {
        return Err(Error::InvalidArgument {
            name: "rev_times_s".into(),
            value: format!("{} times", rev_times_s.len()),
            allowed: format!("revs + 1 = {} times", angle.revs + 1),
        });
    }
    let curve = ShaftAngle::from_rev_times(rev_times_s)?;
    let first = (curve.start_s() * fs_hz).ceil().max(0.0) as usize;
    let last = (curve.end_s() * fs_hz).floor().max(0.0) as usize;
    let spr = angle.samples_per_rev as f64;
    let data = (first..=last)
        .map(|i| lagrange6(&angle.data, curve.revs_at(i as f64 / fs_hz) * spr))
        .collect();
    Ok(TimeSegment {
        first_sample: first,
        data,
    })
}

/// Window for the order spectrum.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OrderWindow {
    /// No window (exact only for orders on bins; strong leakage otherwise).
    Rectangular,
    /// Periodic Hann window, coherent gain 0.5 corrected.
    Hann,
}

/// Periodic (DFT-even) Hann window of length `n`, 0.5 − 0.5·cos(2πi/n) (shared from the window
/// cache, [`crate::dsp::window::Window::cached`]).
pub(crate) fn hann_periodic(n: usize) -> std::sync::Arc<[f64]> {
    crate::dsp::window::Window::Hann.cached(n)
}

/// Forward real FFT (unnormalized) of `x`: `x.len() / 2 + 1` bins.
pub(crate) fn real_fft(x: &[f64]) -> Result<Vec<Complex<f64>>> {
    real_fft_owned(x.to_vec())
}

/// [`real_fft`] of a signal the caller no longer needs: the FFT uses its buffer as scratch.
pub(crate) fn real_fft_owned(mut x: Vec<f64>) -> Result<Vec<Complex<f64>>> {
    let fft = crate::dsp::fft::real_forward(x.len());
    let mut out = fft.make_output_vec();
    fft.process(&mut x, &mut out)
        .map_err(|e| Error::InvalidArgument {
            name: "fft length".into(),
            value: x.len().to_string(),
            allowed: format!("a length the FFT accepts ({e})"),
        })?;
    Ok(out)
}

/// Inverse real FFT of `spec` to `n` samples, normalized by 1/n (so it inverts [`real_fft`]).
pub(crate) fn real_ifft(spec: &[Complex<f64>], n: usize) -> Result<Vec<f64>> {
    let fft = crate::dsp::fft::real_inverse(n);
    let mut input = spec.to_vec();
    // The DC and (even n) Nyquist bins of a real signal are real; drop round-off imaginary parts.
    if let Some(c) = input.first_mut() {
        c.im = 0.0;
    }
    if n % 2 == 0 {
        if let Some(c) = input.last_mut() {
            c.im = 0.0;
        }
    }
    let mut out = fft.make_output_vec();
    fft.process(&mut input, &mut out)
        .map_err(|e| Error::InvalidArgument {
            name: "inverse fft length".into(),
            value: n.to_string(),
            allowed: format!("a length the FFT accepts ({e})"),
        })?;
    let scale = 1.0 / n as f64;
    Ok(out.into_iter().map(|v| v * scale).collect())
}

/// One-sided amplitude-calibrated order spectrum of an [`AngleSignal`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OrderSpectrum {
    /// Order of each bin, in multiples of the pinion shaft speed (resolution 1 / `revs`).
    pub order: Vec<f64>,
    /// Peak amplitude per bin, in the unit of the signal (a sine of amplitude A on a bin reads A).
    pub amplitude: Vec<f64>,
    /// Window used.
    pub window: OrderWindow,
    /// Whole revolutions analysed (bins per order).
    pub revs: usize,
}

/// Order spectrum of the whole angle signal in one FFT (order resolution 1 / revs; integer orders
/// fall on bins exactly).
///
/// # Errors
/// [`Error::TooShort`] for fewer than 8 samples or no whole revolution.
pub fn order_spectrum(angle: &AngleSignal, window: OrderWindow) -> Result<OrderSpectrum> {
    let n = angle.data.len();
    if n < 8 || angle.revs == 0 {
        return Err(Error::TooShort {
            what: "angle signal samples".into(),
            needed: 8,
            got: n,
        });
    }
    validate::finite(&angle.data, "angle signal samples")?;
    let (windowed, gain_sum) = match window {
        OrderWindow::Rectangular => (angle.data.clone(), n as f64),
        OrderWindow::Hann => {
            let w = hann_periodic(n);
            let sum: f64 = w.iter().sum();
            (
                angle
                    .data
                    .iter()
                    .zip(w.iter())
                    .map(|(a, b)| a * b)
                    .collect(),
                sum,
            )
        }
    };
    let spec = real_fft(&windowed)?;
    let amplitude = spec
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let one_sided = if k == 0 || (n % 2 == 0 && k == n / 2) {
                1.0
            } else {
                2.0
            };
            one_sided * crate::dsp::fft::mag(*c) / gain_sum
        })
        .collect();
    let order = (0..spec.len())
        .map(|k| k as f64 / angle.revs as f64)
        .collect();
    Ok(OrderSpectrum {
        order,
        amplitude,
        window,
        revs: angle.revs,
    })
}

/// Hann order spectrum of `n` angle samples over `revs` revolutions from the forward real FFT
/// `spec` of the **unwindowed** samples (n/2 + 1 bins): the periodic Hann window applied in the
/// frequency domain, X_w[k] = ½X[k] − ¼(X[k−1] + X[k+1]) (X[−k] = conj X[k], X[n−k] = conj X[k]),
/// so that the same FFT also serves the envelope. Equal to [`order_spectrum`] with
/// [`OrderWindow::Hann`] up to round-off.
pub(crate) fn hann_order_spectrum_from_fft(
    spec: &[Complex<f64>],
    n: usize,
    revs: usize,
) -> OrderSpectrum {
    let last = spec.len() - 1;
    let at = |m: usize| -> Complex<f64> {
        if m <= last {
            spec[m]
        } else {
            spec[n - m].conj()
        }
    };
    let gain_sum = 0.5 * n as f64;
    let amplitude = (0..spec.len())
        .map(|k| {
            let left = if k == 0 { spec[1].conj() } else { spec[k - 1] };
            let c = spec[k] * 0.5 - (left + at(k + 1)) * 0.25;
            let one_sided = if k == 0 || (n % 2 == 0 && k == n / 2) {
                1.0
            } else {
                2.0
            };
            one_sided * crate::dsp::fft::mag(c) / gain_sum
        })
        .collect();
    let order = (0..spec.len()).map(|k| k as f64 / revs as f64).collect();
    OrderSpectrum {
        order,
        amplitude,
        window: OrderWindow::Hann,
        revs,
    }
}

/// Normalized amplitude response of the window at `delta` bins off centre (|delta| ≤ 0.5).
fn window_response(window: OrderWindow, delta: f64) -> f64 {
    if delta.abs() < 1e-12 {
        return 1.0;
    }
    let x = std::f64::consts::PI * delta;
    let sinc = x.sin() / x;
    match window {
        OrderWindow::Rectangular => sinc.abs(),
        OrderWindow::Hann => (sinc / (1.0 - delta * delta)).abs(),
    }
}

/// Amplitude of an isolated component at `order`, read from the spectrum.
///
/// On a bin (order × revs an integer, e.g. the gear order 9/43 when revs is a multiple of 43) the
/// bin is read exactly; otherwise the nearest bin is divided by the window's response at the
/// known fractional offset (scalloping correction), exact for an isolated component.
/// `None` when the order is outside the spectrum.
pub fn amplitude_at_order(spec: &OrderSpectrum, order: f64) -> Option<f64> {
    let b = order * spec.revs as f64;
    if !b.is_finite() || b < 0.0 {
        return None;
    }
    let k = b.round();
    let delta = b - k;
    let k = k as usize;
    let a = *spec.amplitude.get(k)?;
    if delta.abs() <= 1e-9 {
        Some(a)
    } else {
        Some(a / window_response(spec.window, delta))
    }
}

/// A gear pair whose named orders are read from an order spectrum (teeth counts).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct OrderSet {
    /// Pinion teeth Z1 (the mesh order).
    pub z_pinion: u32,
    /// Gear teeth Z2, when known (gives the gear shaft order Z1/Z2).
    pub z_gear: Option<u32>,
}

/// The named orders of a gear pair: one spelling of each (`mesh_1x`, …, as [`NamedOrder::name`],
/// `orders[].name` in features.json and the history's feature names) and where it lies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum OrderName {
    /// `pinion_1x`: pinion shaft order 1.
    Pinion1x,
    /// `pinion_2x`: pinion shaft order 2.
    Pinion2x,
    /// `gear_1x`: gear shaft order 1 (Z1/Z2; only when Z2 is known).
    Gear1x,
    /// `mesh_0.5x`: half the mesh order (Z1/2).
    Mesh0_5x,
    /// `mesh_1x`: the mesh order Z1.
    Mesh1x,
    /// `mesh_2x`: 2·Z1.
    Mesh2x,
    /// `mesh_3x`: 3·Z1.
    Mesh3x,
    /// `mesh_4x`: 4·Z1.
    Mesh4x,
    /// `mesh_1x_sb-2`: Z1 − 2 (left out when ≤ 0).
    Mesh1xSbMinus2,
    /// `mesh_1x_sb-1`: Z1 − 1 (left out when ≤ 0).
    Mesh1xSbMinus1,
    /// `mesh_1x_sb+1`: Z1 + 1.
    Mesh1xSbPlus1,
    /// `mesh_1x_sb+2`: Z1 + 2.
    Mesh1xSbPlus2,
}

impl OrderName {
    /// Every named order, in the order of [`OrderSet::named_orders`].
    pub const ALL: [OrderName; 12] = [
        OrderName::Pinion1x,
        OrderName::Pinion2x,
        OrderName::Gear1x,
        OrderName::Mesh0_5x,
        OrderName::Mesh1x,
        OrderName::Mesh2x,
        OrderName::Mesh3x,
        OrderName::Mesh4x,
        OrderName::Mesh1xSbMinus2,
        OrderName::Mesh1xSbMinus1,
        OrderName::Mesh1xSbPlus1,
        OrderName::Mesh1xSbPlus2,
    ];

    /// The first mesh harmonic's sidebands, ±1 and ±2 pinion orders.
    pub const MESH_1X_SIDEBANDS: [OrderName; 4] = [
        OrderName::Mesh1xSbMinus2,
        OrderName::Mesh1xSbMinus1,
        OrderName::Mesh1xSbPlus1,
        OrderName::Mesh1xSbPlus2,
    ];

    /// The name (`mesh_1x`, `mesh_1x_sb-1`, `gear_1x`, …).
    pub const fn as_str(self) -> &'static str {
        match self {
            OrderName::Pinion1x => "pinion_1x",
            OrderName::Pinion2x => "pinion_2x",
            OrderName::Gear1x => "gear_1x",
            OrderName::Mesh0_5x => "mesh_0.5x",
            OrderName::Mesh1x => "mesh_1x",
            OrderName::Mesh2x => "mesh_2x",
            OrderName::Mesh3x => "mesh_3x",
            OrderName::Mesh4x => "mesh_4x",
            OrderName::Mesh1xSbMinus2 => "mesh_1x_sb-2",
            OrderName::Mesh1xSbMinus1 => "mesh_1x_sb-1",
            OrderName::Mesh1xSbPlus1 => "mesh_1x_sb+1",
            OrderName::Mesh1xSbPlus2 => "mesh_1x_sb+2",
        }
    }

    /// For people: `mesh 1×`, `pinion 2×`, `mesh 1× sideband −1`, ….
    pub const fn label(self) -> &'static str {
        match self {
            OrderName::Pinion1x => "pinion 1×",
            OrderName::Pinion2x => "pinion 2×",
            OrderName::Gear1x => "gear 1×",
            OrderName::Mesh0_5x => "mesh 0.5×",
            OrderName::Mesh1x => "mesh 1×",
            OrderName::Mesh2x => "mesh 2×",
            OrderName::Mesh3x => "mesh 3×",
            OrderName::Mesh4x => "mesh 4×",
            OrderName::Mesh1xSbMinus2 => "mesh 1× sideband −2",
            OrderName::Mesh1xSbMinus1 => "mesh 1× sideband −1",
            OrderName::Mesh1xSbPlus1 => "mesh 1× sideband +1",
            OrderName::Mesh1xSbPlus2 => "mesh 1× sideband +2",
        }
    }

    /// The order re pinion for a pair of `z_pinion` and `z_gear` teeth; `None` for `gear_1x`
    /// without Z2. (Not checked for being > 0: [`OrderSet::named_orders`] leaves those out.)
    pub fn order(self, z_pinion: u32, z_gear: Option<u32>) -> Option<f64> {
        let z = f64::from(z_pinion);
        Some(match self {
            OrderName::Pinion1x => 1.0,
            OrderName::Pinion2x => 2.0,
            OrderName::Gear1x => z / f64::from(z_gear?),
            OrderName::Mesh0_5x => 0.5 * z,
            OrderName::Mesh1x => z,
            OrderName::Mesh2x => 2.0 * z,
            OrderName::Mesh3x => 3.0 * z,
            OrderName::Mesh4x => 4.0 * z,
            OrderName::Mesh1xSbMinus2 => z - 2.0,
            OrderName::Mesh1xSbMinus1 => z - 1.0,
            OrderName::Mesh1xSbPlus1 => z + 1.0,
            OrderName::Mesh1xSbPlus2 => z + 2.0,
        })
    }
}

impl std::fmt::Display for OrderName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self.as_str())
    }
}

impl std::str::FromStr for OrderName {
    type Err = Error;

    fn from_str(s: &str) -> Result<OrderName> {
        OrderName::ALL
            .into_iter()
            .find(|n| n.as_str() == s)
            .ok_or_else(|| Error::InvalidArgument {
                name: "order name".into(),
                value: s.into(),
                allowed: OrderName::ALL.map(OrderName::as_str).join(", "),
            })
    }
}

/// A named order (in multiples of pinion shaft speed).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NamedOrder {
    /// Name, e.g. `mesh_1x`, `mesh_1x_sb-1`, `gear_1x`.
    pub name: String,
    /// Order re pinion shaft.
    pub order: f64,
}

impl OrderSet {
    /// The pair's named orders: `pinion_1x`, `pinion_2x`, `gear_1x` (Z1/Z2, when Z2 is known),
    /// `mesh_0.5x`, `mesh_1x`..`mesh_4x`, `mesh_1x_sb-2`, `mesh_1x_sb-1`, `mesh_1x_sb+1`,
    /// `mesh_1x_sb+2`; sidebands at orders ≤ 0 are left out.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] when a teeth count is 0.
    pub fn named_orders(&self) -> Result<Vec<NamedOrder>> {
        if self.z_pinion == 0 {
            return Err(Error::InvalidArgument {
                name: "z_pinion".into(),
                value: "0".into(),
                allowed: ">= 1 teeth".into(),
            });
        }
        if self.z_gear == Some(0) {
            return Err(Error::InvalidArgument {
                name: "z_gear".into(),
                value: "0".into(),
                allowed: ">= 1 teeth".into(),
            });
        }
        Ok(OrderName::ALL
            .into_iter()
            .filter_map(|name| {
                let order = name.order(self.z_pinion, self.z_gear)?;
                (order > 0.0).then(|| NamedOrder {
                    name: name.as_str().into(),
                    order,
                })
            })
            .collect())
    }
}

/// Value of a named order: a measured amplitude, or not measurable at this speed and sample rate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", content = "value", rename_all = "snake_case")]
pub enum OrderValue {
    /// Peak amplitude, in the unit of the signal.
    Amplitude(f64),
    /// The order's frequency at the top speed (`freq_hz`) exceeds the measurable limit (`limit_hz`).
    AboveNyquist {
        /// Frequency of the order at the segment's top speed, in Hz.
        freq_hz: f64,
        /// Measurable limit, in Hz (0.45·fs, or the angle grid's limit if lower).
        limit_hz: f64,
    },
}

/// A named order with its value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OrderAmplitude {
    /// Name, e.g. `mesh_1x`.
    pub name: String,
    /// Order re pinion shaft.
    pub order: f64,
    /// Amplitude, or `above_nyquist`.
    pub value: OrderValue,
}

/// Amplitudes of the named orders of `set` read from `spec` (see [`amplitude_at_order`]).
///
/// An order whose frequency at `max_speed_rpm` (the segment's top speed, rpm) exceeds
/// 0.45·`fs_hz` is [`OrderValue::AboveNyquist`], never a number; so is an order whose window main
/// lobe does not fit below the angle grid's Nyquist order (then `limit_hz` is that order's frequency).
///
/// # Errors
/// [`Error::InvalidArgument`] for a non-positive speed or rate or a zero teeth count.
pub fn order_amplitudes(
    spec: &OrderSpectrum,
    set: &OrderSet,
    max_speed_rpm: f64,
    fs_hz: f64,
) -> Result<Vec<OrderAmplitude>> {
    check_positive("max_speed_rpm", max_speed_rpm)?;
    check_positive("fs_hz", fs_hz)?;
    let shaft_hz = max_speed_rpm / 60.0;
    let limit_hz = NYQUIST_FRACTION * fs_hz;
    let top_order = spec.order.last().copied().unwrap_or(0.0);
    let lobe = 2.0 / spec.revs.max(1) as f64;
    let out = set
        .named_orders()?
        .into_iter()
        .map(|no| {
            let freq_hz = no.order * shaft_hz;
            let value = if freq_hz > limit_hz {
                OrderValue::AboveNyquist { freq_hz, limit_hz }
            } else {
                match amplitude_at_order(spec, no.order) {
                    Some(a) if no.order + lobe <= top_order => OrderValue::Amplitude(a),
                    _ => OrderValue::AboveNyquist {
                        freq_hz,
                        limit_hz: (top_order - lobe).max(0.0) * shaft_hz,
                    },
                }
            };
            OrderAmplitude {
                name: no.name,
                order: no.order,
                value,
            }
        })
        .collect();
    Ok(out)
}
