//! Anti-aliasing low-pass and integer decimation — the chain a DAQ applies before it stores a
//! sample (and the one the model's 200 kHz integration goes through to become a 4 kHz recording).
//!
//! The filter is a linear-phase Kaiser-window FIR: passband up to 0.45 × the output rate,
//! stopband from 0.55 × the output rate at 90 dB, so nothing above 0.55·fs_out folds into the
//! band [0, 0.45·fs_out] that every analysis reads. Its delay is compensated: output sample k is
//! centred on input sample k·factor.

use std::f64::consts::PI;

/// Passband edge, as a fraction of the output sample rate.
pub const PASSBAND_EDGE: f64 = 0.45;
/// Stopband edge, as a fraction of the output sample rate.
pub const STOPBAND_EDGE: f64 = 0.55;
/// Stopband attenuation, dB.
pub const STOPBAND_DB: f64 = 90.0;

/// A linear-phase low-pass FIR designed for decimation by one integer factor.
#[derive(Debug, Clone)]
pub struct AntiAliasFir {
    /// Decimation factor.
    pub factor: usize,
    /// Filter taps (odd count, symmetric, unit DC gain).
    pub taps: Vec<f64>,
}

/// Zeroth-order modified Bessel function of the first kind (power series).
fn bessel_i0(x: f64) -> f64 {
    let mut sum = 1.0;
    let mut term = 1.0;
    let q = 0.25 * x * x;
    for k in 1..200 {
        term *= q / (k as f64 * k as f64);
        sum += term;
        if term < 1e-17 * sum {
            break;
        }
    }
    sum
}

/// Kaiser-window low-pass FIR with passband edge `pass` and stopband edge `stop` (fractions of
/// the sampling rate) and `atten_db` stopband attenuation (Kaiser's length and shape formulas);
/// odd length, symmetric, unit DC gain.
fn kaiser_lowpass(pass: f64, stop: f64, atten_db: f64) -> Vec<f64> {
    let cutoff = 0.5 * (pass + stop);
    let dw = 2.0 * PI * (stop - pass);
    let a = atten_db;
    let n = ((a - 8.0) / (2.285 * dw)).ceil() as usize + 1;
    let n = n | 1;
    let beta = 0.1102 * (a - 8.7);
    let m = (n - 1) as f64 / 2.0;
    let i0b = bessel_i0(beta);
    let mut taps: Vec<f64> = (0..n)
        .map(|i| {
            let k = i as f64 - m;
            let sinc = if k == 0.0 {
                2.0 * cutoff
            } else {
                (2.0 * PI * cutoff * k).sin() / (PI * k)
            };
            let r = k / m;
            sinc * bessel_i0(beta * (1.0 - r * r).max(0.0).sqrt()) / i0b
        })
        .collect();
    let dc: f64 = taps.iter().sum();
    for t in &mut taps {
        *t /= dc;
    }
    taps
}

impl AntiAliasFir {
    /// The filter for decimation by `factor` (≥ 2), with the edges and attenuation above.
    pub fn for_factor(factor: usize) -> AntiAliasFir {
        let factor = factor.max(2);
        let f = factor as f64;
        // Edges relative to the input rate.
        AntiAliasFir {
            factor,
            taps: kaiser_lowpass(PASSBAND_EDGE / f, STOPBAND_EDGE / f, STOPBAND_DB),
        }
    }

    /// Filters and keeps every `factor`-th sample: output k is centred on input k·factor; the
    /// edges are extended with the first and last sample so a DC offset does not ring.
    pub fn decimate(&self, x: &[f64]) -> Vec<f64> {
        let n = x.len();
        if n == 0 {
            return Vec::new();
        }
        let half = (self.taps.len() - 1) / 2;
        let out_len = n.div_ceil(self.factor);
        let mut out = Vec::with_capacity(out_len);
        for k in 0..out_len {
            let c = k * self.factor;
            let mut acc = 0.0;
            if c >= half && c + half < n {
                // Interior: a plain dot product, which the compiler vectorizes.
                let seg = &x[c - half..=c + half];
                for (t, v) in self.taps.iter().zip(seg) {
                    acc += t * v;
                }
            } else {
                for (j, t) in self.taps.iter().enumerate() {
                    let idx = (c + j).saturating_sub(half).min(n - 1);
                    acc += t * x[idx];
                }
            }
            out.push(acc);
        }
        out
    }

    /// Filter gain at frequency `f_rel` (fraction of the input rate), linear.
    pub fn gain_at(&self, f_rel: f64) -> f64 {
        let m = (self.taps.len() - 1) as f64 / 2.0;
        let (mut re, mut im) = (0.0, 0.0);
        for (i, t) in self.taps.iter().enumerate() {
            let ph = 2.0 * PI * f_rel * (i as f64 - m);
            re += t * ph.cos();
            im += t * ph.sin();
        }
        (re * re + im * im).sqrt()
    }
}

/// Stopband attenuation of the first stage of a [`TwoStageFir`], dB. Its passband ripple (the
/// same δ = 10^(−140/20) = 1e-7) and its stopband bound how far the cascade departs from the
/// single-stage filter: ≤ ~1e-7 of the signal in the band the output keeps.
pub const FIRST_STAGE_DB: f64 = 140.0;

/// Decimation by `D = D1·D2` in two stages, close to [`AntiAliasFir::for_factor`]`(D)` but
/// several times cheaper.
///
/// - `first`: a short Kaiser low-pass at the input rate, decimating by D1. Its passband reaches the
///   single-stage stopband edge (0.55 × the output rate) and its stopband starts where that band's
///   images around the intermediate rate begin (intermediate rate − 0.55 × the output rate), at
///   [`FIRST_STAGE_DB`]; everything it lets alias lands where the second stage stops it.
/// - `second`: every D1-th tap of the single-stage filter (the same sinc × Kaiser prototype, in
///   seconds, sampled at the intermediate rate), renormalized to unit DC gain, decimating by D2.
///   Its transition band is the single-stage one, so a tone at 0.45–0.55 × the output rate comes
///   out as it does through the single stage.
#[derive(Debug, Clone)]
pub struct TwoStageFir {
    /// First stage, at the input rate (factor D1).
    pub first: AntiAliasFir,
    /// Second stage, at the intermediate rate (factor D2).
    pub second: AntiAliasFir,
}

impl TwoStageFir {
    /// The cheapest split of `factor` into D1·D2 (multiply-adds per output), or `None` when no
    /// split is cheaper than the single stage (e.g. a prime factor).
    pub fn for_factor(factor: usize) -> Option<TwoStageFir> {
        let single = AntiAliasFir::for_factor(factor);
        let d = single.factor;
        let mut best: Option<(usize, TwoStageFir)> = None;
        for d2 in 2..d {
            if d % d2 != 0 || d / d2 < 2 {
                continue;
            }
            let d1 = d / d2;
            let f = d as f64;
            let first = AntiAliasFir {
                factor: d1,
                taps: kaiser_lowpass(
                    STOPBAND_EDGE / f,
                    (d2 as f64 - STOPBAND_EDGE) / f,
                    FIRST_STAGE_DB,
                ),
            };
            let m = (single.taps.len() - 1) / 2;
            let p = m / d1;
            let mut taps: Vec<f64> = (0..=2 * p).map(|i| single.taps[m - p * d1 + i * d1]).collect();
            let dc: f64 = taps.iter().sum();
            for t in &mut taps {
                *t /= dc;
            }
            let second = AntiAliasFir { factor: d2, taps };
            let cost = d2 * first.taps.len() + second.taps.len();
            if best.as_ref().is_none_or(|(c, _)| cost < *c) {
                best = Some((cost, TwoStageFir { first, second }));
            }
        }
        best.filter(|(c, _)| *c < single.taps.len()).map(|(_, t)| t)
    }

    /// Overall decimation factor D1·D2.
    pub fn factor(&self) -> usize {
        self.first.factor * self.second.factor
    }

    /// Cascade gain at `f_rel` (fraction of the input rate), linear: first-stage gain × the
    /// second stage's gain at the same frequency seen at the intermediate rate.
    pub fn gain_at(&self, f_rel: f64) -> f64 {
        self.first.gain_at(f_rel) * self.second.gain_at(f_rel * self.first.factor as f64)
    }
}

/// Decimates `x` by `factor` through the anti-aliasing filter (factor ≤ 1 returns a copy).
pub fn decimate(x: &[f64], factor: usize) -> Vec<f64> {
    if factor <= 1 {
        return x.to_vec();
    }
    AntiAliasFir::for_factor(factor).decimate(x)
}

#[cfg(test)]
mod probe {
    use super::*;
    #[test]
    fn probe_gains() {
        for d in [25usize, 50] {
            let s = AntiAliasFir::for_factor(d);
            let c = TwoStageFir::for_factor(d).unwrap();
            eprintln!("D={d}: single {} taps, first {}x{} taps, second {}x{} taps", s.taps.len(), c.first.factor, c.first.taps.len(), c.second.factor, c.second.taps.len());
            let fs_out = 4000.0;
            let fs_in = fs_out * d as f64;
            for f in [0.0, 500.0, 1000.0, 1700.0, 1800.0, 1900.0, 2000.0, 2100.0, 2150.0, 2200.0, 2500.0, 3300.0, 5000.0, 8000.0, 10000.0, 12000.0, 15000.0, 16700.0, 17800.0, 19000.0, 20000.0, 21000.0, 23000.0, 30000.0, 37000.0, 40000.0] {
                let a = s.gain_at(f / fs_in);
                let b = c.gain_at(f / fs_in);
                eprintln!("{f:8} single {a:.3e} cascade {b:.3e} diff {:.3e}", (a - b).abs());
            }
        }
    }
}
