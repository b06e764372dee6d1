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

    /// A decimation fed one sample at a time: the outputs of [`Self::decimate`] on everything
    /// pushed, bit for bit, holding only the filter's span.
    pub fn stream(&self) -> DecimateStream<'_> {
        DecimateStream {
            fir: self,
            buf: Vec::new(),
            base: 0,
            first: None,
            pushed: 0,
            next_out: 0,
        }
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

/// [`AntiAliasFir::decimate`] one sample at a time ([`AntiAliasFir::stream`]).
#[derive(Debug, Clone)]
pub struct DecimateStream<'a> {
    fir: &'a AntiAliasFir,
    /// Inputs from absolute index `base` on.
    buf: Vec<f64>,
    base: usize,
    /// The first input (the start edge is extended with it).
    first: Option<f64>,
    pushed: usize,
    next_out: usize,
}

impl DecimateStream<'_> {
    /// Output k of `n` inputs (indices past the end read the last one).
    fn output(&self, k: usize, n: usize) -> f64 {
        let half = (self.fir.taps.len() - 1) / 2;
        let c = k * self.fir.factor;
        let first = self.first.unwrap_or(0.0);
        let mut acc = 0.0;
        for (j, t) in self.fir.taps.iter().enumerate() {
            let idx = (c + j).saturating_sub(half).min(n - 1);
            let v = if idx < self.base {
                first
            } else {
                self.buf[idx - self.base]
            };
            acc += t * v;
        }
        acc
    }

    /// Adds one input; returns the output it completes, if any.
    pub fn push(&mut self, x: f64) -> Option<f64> {
        self.first.get_or_insert(x);
        self.buf.push(x);
        self.pushed += 1;
        let half = (self.fir.taps.len() - 1) / 2;
        let c = self.next_out * self.fir.factor;
        if c + half >= self.pushed {
            return None;
        }
        let y = self.output(self.next_out, usize::MAX);
        self.next_out += 1;
        // Keep from the next output's first input on (index 0 stays in `first`).
        let keep_from = (self.next_out * self.fir.factor).saturating_sub(half);
        if keep_from > self.base + self.buf.len() / 2 && keep_from > self.base {
            self.buf.drain(..keep_from - self.base);
            self.base = keep_from;
        }
        Some(y)
    }

    /// The outputs left once every input was pushed (their ends read the last input).
    pub fn finish(self) -> Vec<f64> {
        let n = self.pushed;
        if n == 0 {
            return Vec::new();
        }
        (self.next_out..n.div_ceil(self.fir.factor))
            .map(|k| self.output(k, n))
            .collect()
    }
}

/// Stopband attenuation of the first stage of a [`TwoStageFir`], dB. Its passband ripple (the
/// same δ = 10^(−160/20) = 1e-8) bounds how far the cascade departs from the single-stage filter
/// in the band the output keeps: measured ≤ 1e-7 up to 0.55 × the output rate (see the tests).
pub const FIRST_STAGE_DB: f64 = 160.0;

/// Taps added on each side of the second stage beyond the single stage's span: the band-limited
/// resampling spreads a little past it (with none the passband match is 3e-6, with 8 it is 5e-8).
const SECOND_STAGE_EXTRA_TAPS: usize = 8;

/// Decimation by `D = D1·D2` in two stages, close to [`AntiAliasFir::for_factor`]`(D)` but
/// several times cheaper.
///
/// - `first`: a short Kaiser low-pass at the input rate, decimating by D1. Its passband reaches the
///   single-stage stopband edge (0.55 × the output rate) and its stopband starts where that band's
///   images around the intermediate rate begin (intermediate rate − 0.55 × the output rate), at
///   [`FIRST_STAGE_DB`]; everything it lets alias lands where the second stage stops it.
/// - `second`: the single-stage filter resampled to the intermediate rate (band-limited, so its
///   response up to half the intermediate rate is the single stage's to ~5e-8), renormalized to
///   unit DC gain, decimating by D2. Its transition band is the single-stage one, so a tone at
///   0.45–0.55 × the output rate comes out as it does through the single stage.
///
/// The cascade's gain is within 1e-7 of the single stage's up to 0.55 × the output rate and
/// within 1e-6 at every frequency (the single stage's far stopband is ~5e-7, the cascade's lower).
#[derive(Debug, Clone)]
pub struct TwoStageFir {
    /// First stage, at the input rate (factor D1).
    pub first: AntiAliasFir,
    /// Second stage, at the intermediate rate (factor D2).
    pub second: AntiAliasFir,
}

/// Band-limited resampling of the symmetric taps `h` (odd length, centre m) at every `d1`-th
/// input: the least-squares fit of their response over [0, 1/(2·d1)] of the input rate by a
/// filter at the rate 1/d1, c_p = Σ_k h_k sinc(k/d1 − p) (sinc x = sin πx/πx), for
/// |p| ≤ m/d1 + [`SECOND_STAGE_EXTRA_TAPS`].
fn resampled_taps(h: &[f64], d1: usize) -> Vec<f64> {
    let m = (h.len() - 1) / 2;
    let p_max = m / d1 + SECOND_STAGE_EXTRA_TAPS;
    let d = d1 as isize;
    // sin(π(k/d1 − p)) = (−1)^(⌊k/d1⌋ − p) sin(π (k mod d1)/d1), and 1/(π(k/d1 − p)) from a
    // table indexed by k − p·d1.
    let sin_r: Vec<f64> = (0..d1).map(|r| (PI * r as f64 / d1 as f64).sin()).collect();
    let span = (m + p_max * d1) as isize;
    let recip: Vec<f64> = (-span..=span)
        .map(|j| {
            if j == 0 {
                0.0
            } else {
                d1 as f64 / (PI * j as f64)
            }
        })
        .collect();
    (0..=2 * p_max)
        .map(|jp| {
            let p = jp as isize - p_max as isize;
            let mut acc = 0.0;
            for (i, &hk) in h.iter().enumerate() {
                let k = i as isize - m as isize;
                let num = k - p * d;
                if num == 0 {
                    acc += hk;
                } else {
                    let q = k.div_euclid(d) - p;
                    let s = sin_r[k.rem_euclid(d) as usize];
                    let s = if q % 2 == 0 { s } else { -s };
                    acc += hk * s * recip[(num + span) as usize];
                }
            }
            acc
        })
        .collect()
}

impl TwoStageFir {
    /// The cheapest split of `factor` into D1·D2 (multiply-adds per output), or `None` when no
    /// split is cheaper than the single stage (e.g. a prime factor).
    pub fn for_factor(factor: usize) -> Option<TwoStageFir> {
        let single = AntiAliasFir::for_factor(factor);
        let d = single.factor;
        let m = (single.taps.len() - 1) / 2;
        let f = d as f64;
        // (cost, D1, first-stage taps) of each split; the second stage has 2(m/D1 + extra) + 1.
        let (cost, d1, first) = (2..d)
            .filter(|&d2| d % d2 == 0 && d / d2 >= 2)
            .map(|d2| {
                let d1 = d / d2;
                let first = kaiser_lowpass(
                    STOPBAND_EDGE / f,
                    (d2 as f64 - STOPBAND_EDGE) / f,
                    FIRST_STAGE_DB,
                );
                let cost = d2 * first.len() + 2 * (m / d1 + SECOND_STAGE_EXTRA_TAPS) + 1;
                (cost, d1, first)
            })
            .min_by_key(|c| c.0)?;
        if cost >= single.taps.len() {
            return None;
        }
        let mut taps = resampled_taps(&single.taps, d1);
        let dc: f64 = taps.iter().sum();
        for t in &mut taps {
            *t /= dc;
        }
        Some(TwoStageFir {
            first: AntiAliasFir {
                factor: d1,
                taps: first,
            },
            second: AntiAliasFir {
                factor: d / d1,
                taps,
            },
        })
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
mod tests {
    use super::*;

    #[test]
    fn two_stage_gain_is_within_1e_7_of_the_single_stage_in_the_kept_band() {
        for factor in [25usize, 50] {
            let single = AntiAliasFir::for_factor(factor);
            let two = TwoStageFir::for_factor(factor).expect("composite factor");
            assert_eq!(two.factor(), factor);
            let f = factor as f64;
            for i in 0..=2000 {
                // f_rel over [0, 0.5] of the input rate.
                let f_rel = 0.5 * i as f64 / 2000.0;
                let d = (two.gain_at(f_rel) - single.gain_at(f_rel)).abs();
                let bound = if f_rel <= STOPBAND_EDGE / f {
                    1e-7
                } else {
                    1.5e-6
                };
                assert!(d <= bound, "factor {factor}, f_rel {f_rel}: {d:e}");
            }
        }
    }

    #[test]
    fn two_stage_is_cheaper_and_prime_factors_have_none() {
        let single = AntiAliasFir::for_factor(25);
        let two = TwoStageFir::for_factor(25).expect("25 = 5 × 5");
        let cost = two.second.factor * two.first.taps.len() + two.second.taps.len();
        assert!(
            3 * cost < 2 * single.taps.len(),
            "{cost} vs {}",
            single.taps.len()
        );
        assert!(TwoStageFir::for_factor(7).is_none());
    }

    #[test]
    fn streamed_decimation_equals_the_whole_signal_one_bit_for_bit() {
        for factor in [2usize, 10, 25] {
            let fir = AntiAliasFir::for_factor(factor);
            // Shorter than the filter, about its length, and many times it.
            for n in [1usize, 7, fir.taps.len(), 3 * fir.taps.len() + 5, 5000] {
                let x: Vec<f64> = (0..n)
                    .map(|i| (0.37 * i as f64).sin() + 0.01 * (i % 13) as f64 + 2.0)
                    .collect();
                let mut s = fir.stream();
                let mut y: Vec<f64> = x.iter().filter_map(|&v| s.push(v)).collect();
                y.extend(s.finish());
                assert_eq!(y, fir.decimate(&x), "factor {factor}, n {n}");
            }
        }
    }
}
