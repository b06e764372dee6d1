//! Time-domain statistics of a signal: mean, RMS, peak, peak-to-peak, crest factor, skewness, kurtosis.
//!
//! Moments are **population** moments (divide by N), computed in two passes (mean first, with a
//! compensation step, then scaled central sums), so a large offset does not swamp the variance.
//! - skewness = m3 / m2^1.5 = `scipy.stats.skew(x, bias=True)`;
//! - kurtosis = m4 / m2² (**Pearson**, normal = 3) = `scipy.stats.kurtosis(x, fisher=False, bias=True)`
//!   = MATLAB `kurtosis(x)`.
//!
//! Undefined values are `None`, never NaN: skewness and kurtosis are `None` when the variance is zero
//! (scipy's test: m2 ≤ (1e-15·|mean|)², which a constant signal meets even after round-off), and
//! the crest factor is `None` when the RMS is zero (an all-zero signal).
//!
//! Also the chunked, mergeable streaming moments (`Moments`) the feature extraction's block and
//! recording statistics come from (see the note above them).

use serde::{Deserialize, Serialize};

use super::validate;
use crate::error::Result;

/// scipy's `np.finfo(float64).resolution`, below which (relative to the mean) the variance counts as zero.
const ZERO_VARIANCE_RESOLUTION: f64 = 1e-15;

/// Summary statistics of one signal; all values in the signal's unit unless said otherwise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    /// Arithmetic mean (signal unit).
    pub mean: f64,
    /// Root mean square including the mean (signal unit).
    pub rms: f64,
    /// Largest absolute value, max |x| (signal unit).
    pub peak: f64,
    /// max(x) − min(x) (signal unit).
    pub peak_to_peak: f64,
    /// peak / rms (dimensionless); `None` when rms = 0.
    pub crest_factor: Option<f64>,
    /// Population skewness m3/m2^1.5 (dimensionless); `None` for zero variance.
    pub skewness: Option<f64>,
    /// Pearson kurtosis m4/m2² (dimensionless, normal = 3); `None` for zero variance.
    pub kurtosis: Option<f64>,
}

impl Stats {
    /// Statistics of `x` (any unit).
    ///
    /// # Errors
    /// [`crate::error::Error::TooShort`] for an empty `x`; [`DspError::NonFinite`].
    pub fn of(x: &[f64]) -> Result<Stats> {
        validate::min_len(x, 1, "signal for stats")?;
        let n = x.len() as f64;

        // Pass 1: sum and extremes, four interleaved lanes (independent chains). A non-finite
        // sample makes the sum non-finite; only then is the signal scanned for it.
        let mut sum = [0.0f64; 4];
        let (mut lo4, mut hi4) = ([f64::INFINITY; 4], [f64::NEG_INFINITY; 4]);
        let chunks = x.chunks_exact(4);
        let rest = chunks.remainder();
        for c in chunks {
            for l in 0..4 {
                sum[l] += c[l];
                lo4[l] = lo4[l].min(c[l]);
                hi4[l] = hi4[l].max(c[l]);
            }
        }
        for &v in rest {
            sum[0] += v;
            lo4[0] = lo4[0].min(v);
            hi4[0] = hi4[0].max(v);
        }
        let total = (sum[0] + sum[1]) + (sum[2] + sum[3]);
        if !total.is_finite() {
            validate::finite(x, "signal for stats")?;
        }
        let lo = lo4.iter().fold(f64::INFINITY, |a, &b| a.min(b));
        let hi = hi4.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b));
        let peak = lo.abs().max(hi.abs());

        // Pass 2: mean, refined by the mean residual (compensates the summation round-off).
        let rough = total / n;
        let mean = rough + lanes_sum(x, |v| v - rough) / n;

        // Pass 3: central moments and mean square, scaled by the largest deviation / peak so
        // that neither overflows for large finite inputs (by a reciprocal while it is normal).
        let spread = (hi - mean).max(mean - lo);
        let scale = |s: f64| {
            let r = 1.0 / s;
            if s > 0.0 && r.is_normal() { r } else { 0.0 }
        };
        let (inv_spread, inv_peak) = (scale(spread), scale(peak));
        let (mut m2, mut m3, mut m4, mut ms) = (0.0, 0.0, 0.0, 0.0);
        if inv_spread > 0.0 && inv_peak > 0.0 {
            let mut acc = [[0.0f64; 4]; 4];
            let chunks = x.chunks_exact(4);
            let rest = chunks.remainder();
            let mut add = |l: usize, v: f64| {
                let d = (v - mean) * inv_spread;
                let d2 = d * d;
                let r = v * inv_peak;
                acc[l][0] += d2;
                acc[l][1] += d2 * d;
                acc[l][2] += d2 * d2;
                acc[l][3] += r * r;
            };
            for c in chunks {
                for (l, &v) in c.iter().enumerate() {
                    add(l, v);
                }
            }
            for &v in rest {
                add(0, v);
            }
            let f = |k: usize| (acc[0][k] + acc[1][k]) + (acc[2][k] + acc[3][k]);
            (m2, m3, m4, ms) = (f(0), f(1), f(2), f(3));
        } else {
            for &v in x {
                if spread > 0.0 {
                    let d = (v - mean) / spread;
                    let d2 = d * d;
                    m2 += d2;
                    m3 += d2 * d;
                    m4 += d2 * d2;
                }
                if peak > 0.0 {
                    let r = v / peak;
                    ms += r * r;
                }
            }
        }
        let (m2, m3, m4) = (m2 / n, m3 / n, m4 / n);
        let rms = peak * (ms / n).sqrt();
        // scipy's zero-variance test m2 <= (resolution * mean)^2, in the scaled units.
        let zero_variance =
            spread == 0.0 || m2 <= (ZERO_VARIANCE_RESOLUTION * mean.abs() / spread).powi(2);
        let (skewness, kurtosis) = if zero_variance {
            (None, None)
        } else {
            (Some(m3 / m2.powf(1.5)), Some(m4 / (m2 * m2)))
        };
        let crest_factor = if rms > 0.0 { Some(peak / rms) } else { None };
        Ok(Stats {
            mean,
            rms,
            peak,
            peak_to_peak: hi - lo,
            crest_factor,
            skewness,
            kurtosis,
        })
    }
}

/// Σ f(x_i) in four interleaved lanes (independent add chains), combined pairwise.
/// Σ f(x) over four interleaved lanes (independent add chains, combined pairwise).
#[inline]
pub(crate) fn lanes_sum(x: &[f64], f: impl Fn(f64) -> f64) -> f64 {
    let mut acc = [0.0f64; 4];
    let chunks = x.chunks_exact(4);
    let rest = chunks.remainder();
    for c in chunks {
        for l in 0..4 {
            acc[l] += f(c[l]);
        }
    }
    for &v in rest {
        acc[0] += f(v);
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

/// Pearson kurtosis of `x` (dimensionless, normal = 3); `Ok(None)` for zero variance.
///
/// # Errors
/// As [`Stats::of`].
pub fn kurtosis(x: &[f64]) -> Result<Option<f64>> {
    Ok(Stats::of(x)?.kurtosis)
}

/// Population skewness of `x` (dimensionless); `Ok(None)` for zero variance.
///
/// # Errors
/// As [`Stats::of`].
pub fn skewness(x: &[f64]) -> Result<Option<f64>> {
    Ok(Stats::of(x)?.skewness)
}

/// Root mean square of `x` (x's unit).
///
/// # Errors
/// As [`Stats::of`].
pub fn rms(x: &[f64]) -> Result<f64> {
    validate::min_len(x, 1, "signal for rms")?;
    validate::finite(x, "signal for rms")?;
    Ok((x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt())
}

// ---------------------------------------------------------------- streaming moments

// The feature extraction's statistics come from these mergeable moments, not from [`Stats::of`]:
// a block's moments are merged into the recording's (each sample read once, even for a recording
// read block by block), which `Stats::of`'s three passes over the whole slice (compensated mean,
// then central sums scaled by the spread) cannot do. The two round differently, so moving the
// features to `Stats::of` would change their last digits: both stay, side by side.

/// Central moments merged chunk by chunk (Pébay 2008), each sample seen once.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Moments {
    n: f64,
    mean: f64,
    m2: f64,
    m3: f64,
    m4: f64,
    /// Smallest sample.
    pub(crate) min: f64,
    /// Largest sample.
    pub(crate) max: f64,
}

/// Samples per chunk of [`Moments::of`]: small enough that a chunk's second pass reads it from
/// cache, so a long signal is read from memory once.
pub(crate) const MOMENT_CHUNK: usize = 2048;

impl Moments {
    /// Moments of `x`, chunk by chunk (two passes over each cached chunk), merged.
    pub(crate) fn of(x: &[f64]) -> Moments {
        x.chunks(MOMENT_CHUNK)
            .map(Moments::of_chunk)
            .fold(Moments::default(), Moments::merge)
    }

    /// Two-pass moments of one chunk: the mean, then central sums about it.
    fn of_chunk(x: &[f64]) -> Moments {
        let n = x.len() as f64;
        if x.is_empty() {
            return Moments::default();
        }
        // Four interleaved lanes: independent add chains, combined pairwise.
        let chunks = x.chunks_exact(4);
        let rest = chunks.remainder();
        let mut s = [0.0f64; 4];
        for c in chunks.clone() {
            for l in 0..4 {
                s[l] += c[l];
            }
        }
        for &v in rest {
            s[0] += v;
        }
        let mean = ((s[0] + s[1]) + (s[2] + s[3])) / n;
        let mut acc = [[0.0f64; 3]; 4];
        let (mut lo, mut hi) = ([f64::INFINITY; 4], [f64::NEG_INFINITY; 4]);
        let mut add = |l: usize, v: f64| {
            let d = v - mean;
            let d2 = d * d;
            acc[l][0] += d2;
            acc[l][1] += d2 * d;
            acc[l][2] += d2 * d2;
            lo[l] = lo[l].min(v);
            hi[l] = hi[l].max(v);
        };
        for c in chunks {
            for (l, &v) in c.iter().enumerate() {
                add(l, v);
            }
        }
        for &v in rest {
            add(0, v);
        }
        let f = |k: usize| (acc[0][k] + acc[1][k]) + (acc[2][k] + acc[3][k]);
        Moments {
            n,
            mean,
            m2: f(0),
            m3: f(1),
            m4: f(2),
            min: lo.iter().fold(f64::INFINITY, |a, &b| a.min(b)),
            max: hi.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b)),
        }
    }

    /// The moments of the two sample sets together (Pébay 2008, eqs. 3.1–3.3).
    pub(crate) fn merge(self, b: Moments) -> Moments {
        if self.n == 0.0 {
            return b;
        }
        if b.n == 0.0 {
            return self;
        }
        let (na, nb) = (self.n, b.n);
        let n = na + nb;
        let d = b.mean - self.mean;
        let d2 = d * d;
        let mean = self.mean + d * nb / n;
        let m2 = self.m2 + b.m2 + d2 * na * nb / n;
        let m3 = self.m3
            + b.m3
            + d2 * d * na * nb * (na - nb) / (n * n)
            + 3.0 * d * (na * b.m2 - nb * self.m2) / n;
        let m4 = self.m4
            + b.m4
            + d2 * d2 * na * nb * (na * na - na * nb + nb * nb) / (n * n * n)
            + 6.0 * d2 * (na * na * b.m2 + nb * nb * self.m2) / (n * n)
            + 4.0 * d * (na * b.m3 - nb * self.m3) / n;
        Moments {
            n,
            mean,
            m2,
            m3,
            m4,
            min: self.min.min(b.min),
            max: self.max.max(b.max),
        }
    }

    /// (Stats, AC RMS); the same zero-variance rule as [`Stats::of`].
    pub(crate) fn stats(&self) -> (Stats, f64) {
        let n = self.n.max(1.0);
        let var = (self.m2 / n).max(0.0);
        let rms = (var + self.mean * self.mean).sqrt();
        let peak = self.min.abs().max(self.max.abs());
        let zero_var = var <= (1e-15 * self.mean.abs()).powi(2) || var == 0.0;
        let skewness = (!zero_var)
            .then(|| (self.m3 / n) / var.powf(1.5))
            .filter(|v| v.is_finite());
        let kurtosis = (!zero_var)
            .then(|| (self.m4 / n) / (var * var))
            .filter(|v| v.is_finite());
        let crest_factor = (rms > 0.0).then(|| peak / rms).filter(|v| v.is_finite());
        (
            Stats {
                mean: self.mean,
                rms,
                peak,
                peak_to_peak: self.max - self.min,
                crest_factor,
                skewness,
                kurtosis,
            },
            var.sqrt(),
        )
    }
}
