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

impl AntiAliasFir {
    /// The filter for decimation by `factor` (≥ 2), with the edges and attenuation above.
    pub fn for_factor(factor: usize) -> AntiAliasFir {
        let factor = factor.max(2);
        let f = factor as f64;
        // Edges relative to the input rate.
        let pass = PASSBAND_EDGE / f;
        let stop = STOPBAND_EDGE / f;
        let cutoff = 0.5 * (pass + stop);
        let dw = 2.0 * PI * (stop - pass);
        // Kaiser's formulas for length and shape.
        let a = STOPBAND_DB;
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
        AntiAliasFir { factor, taps }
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

/// Decimates `x` by `factor` through the anti-aliasing filter (factor ≤ 1 returns a copy).
pub fn decimate(x: &[f64], factor: usize) -> Vec<f64> {
    if factor <= 1 {
        return x.to_vec();
    }
    AntiAliasFir::for_factor(factor).decimate(x)
}
