//! Time-synchronous average on the gear (output) shaft, computed from the pinion-angle signal.
//!
//! One gear revolution is Z2/Z1 pinion revolutions (43/9 = 4.78 for the paper's pair), not a whole
//! number of pinion-grid samples, so the uniform pinion-angle signal ([`AngleSignal`],
//! `samples_per_rev` samples per pinion revolution) is interpolated onto a uniform gear-angle grid
//! and the complete gear revolutions are averaged. In the result (a [`Tsa`] whose revolution is
//! the gear's) bin k of the FFT is gear order k and the mesh order is Z2, so
//! [`crate::dsp::tsa::gear_signals`] and [`crate::dsp::tsa::gear_metrics`] apply unchanged with
//! `z_mesh` = Z2.
//!
//! **Grid.** [`gear_shaft_samples_per_rev`]: `samples_per_rev` · ⌈4·Z2/Z1⌉ / 4 (rounded up), the
//! first quarter-step multiple of the pinion grid at or above `samples_per_rev`·Z2/Z1 (640 for
//! 128 samples per pinion rev and 43/9, 4.6 % above 611.6): the gear grid is at least as fine as
//! the pinion grid. Its Nyquist order is then at least the pinion grid's Nyquist in gear orders
//! (`samples_per_rev`/2 · Z2/Z1), so nothing the pinion signal carries is folded, and every gear
//! mesh harmonic h·Z2 whose pinion counterpart h·Z1 is below the pinion TSA's Nyquist is below the
//! gear TSA's too (at 128 samples per pinion rev: pinion harmonics 1–7 of order 9 below 64, gear
//! harmonics 1–7 of order 43 below 320). The band between the two Nyquist orders is the
//! interpolator's stop band: empty, not aliased content. The quarter steps keep the pattern of
//! fractional offsets of the gear grid on the pinion grid short (45 distinct offsets for 128 and
//! 43/9; at most 4·Z2 + Z1 when `samples_per_rev` is a multiple of 4), so each offset's weights
//! are computed once; a power of two (1024 here) would cost 60 % more interpolation for nothing.
//!
//! **Interpolator.** A Kaiser-windowed sinc of [`SINC_HALF_WIDTH`] = 24 taps a side, β =
//! [`KAISER_BETA`] = 10, on the pinion samples. Its worst-case complex error (|interpolated −
//! true| for a unit complex tone, maximized over the fractional offset) is ≤ 2e-5 for content up to
//! 0.42 cycles per pinion sample and 1e-2 at 0.45 (`numpy`, 200 offsets per sample); through
//! [`tsa_gear_shaft`] (unit sine, 128 samples/rev, 100 gear revs, largest error over the 640
//! samples) it measured 4e-7 at gear order 43, 1.0e-5 at 0.42, 7e-4 at 0.44 and 5e-3 at 0.45. For
//! comparison the crate's 6-point Lagrange (used for time → angle) reaches 2e-3 at 0.14 and 0.46 at
//! 0.40: the pinion-angle signal of a recording carries content up to 0.45·fs, i.e. up to about
//! 0.45 cycles per pinion sample, which a short kernel would attenuate. The gear mesh order (pinion
//! order Z1, 0.07 cycles per sample at 128 samples/rev) is far inside the flat band.
//!
//! **Cost.** The fractional offset of gear revolution r on the pinion grid repeats every
//! q = Z1/gcd(Z1, `samples_per_rev`·Z2) gear revolutions (q = 9 for 43/9), and revolution r + q
//! lies a whole number of pinion samples after r. So the revolutions are summed in q classes with
//! plain additions (one pass over the data), and only the q class sums are interpolated: q ×
//! samples per gear rev × 48 multiply-adds (9 × 640 × 48 for the paper's pair), independent of the
//! record length. The 48 weights of each distinct fractional offset are computed once per
//! process (a small cache keyed by the offset pattern), not per channel or block.
//!
//! **Origin.** Gear revolution 0 starts at pinion sample [`SINC_HALF_WIDTH`] − 1 (not 0), so that
//! the kernel never reads outside the data; revolutions are counted while the kernel of their last
//! sample stays inside it. Without a gear tacho the gear phase is arbitrary anyway.

use crate::error::DspError;
use std::sync::{Arc, Mutex};

use serde::{Deserialize, Serialize};

use crate::dsp::order::AngleSignal;
use crate::dsp::tsa::Tsa;
use crate::error::{Error, Result};

/// Half-width of the windowed-sinc interpolator, pinion samples (2 × 24 = 48 taps).
pub const SINC_HALF_WIDTH: usize = 24;
/// Kaiser window shape parameter β of the interpolator (see the module docs for its error).
pub const KAISER_BETA: f64 = 10.0;
/// Fewest complete gear revolutions for a gear-shaft TSA.
pub const MIN_GEAR_REVS: usize = 2;

const TAPS: usize = 2 * SINC_HALF_WIDTH;

/// Tooth counts of a gear pair (named, because the two counts are easily swapped by position).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct GearTeeth {
    /// Pinion (input shaft) teeth Z1, ≥ 1.
    pub pinion: u32,
    /// Gear (output shaft) teeth Z2, ≥ 1.
    pub gear: u32,
}

/// Samples per gear revolution of the gear-shaft TSA for a pinion grid of
/// `samples_per_pinion_rev`: `samples_per_pinion_rev` · ⌈4·Z2/Z1⌉ / 4, rounded up (module docs:
/// why). Teeth counts of 0 are taken as 1.
pub fn gear_shaft_samples_per_rev(samples_per_pinion_rev: usize, teeth: GearTeeth) -> usize {
    let (z1, z2) = (teeth.pinion.max(1) as usize, teeth.gear.max(1) as usize);
    (samples_per_pinion_rev * (4 * z2).div_ceil(z1)).div_ceil(4)
}

fn gcd(mut a: u128, mut b: u128) -> u128 {
    while b != 0 {
        (a, b) = (b, a % b);
    }
    a
}

/// Terms of the I0 power series below: at x = β = 10 term 30 is 4e-27 of the sum.
const I0_TERMS: usize = 30;

/// Modified Bessel function of the first kind, order 0, for 0 ≤ x ≤ [`KAISER_BETA`]: the power
/// series Σ (x²/4)^k / (k!)², first [`I0_TERMS`] terms, by Horner's rule.
fn bessel_i0(x: f64) -> f64 {
    let y = 0.25 * x * x;
    let mut acc = 1.0;
    for k in (1..I0_TERMS).rev() {
        acc = 1.0 + acc * y / (k * k) as f64;
    }
    acc
}

/// Weights of nodes floor(P) − W + 1 … floor(P) + W for a point at fractional offset `mu` in
/// [0, 1) after floor(P): sinc(t)·I0(β√(1 − (t/W)²))/I0(β), t = node − P.
fn sinc_weights(mu: f64) -> [f64; TAPS] {
    use std::f64::consts::PI;
    let half = SINC_HALF_WIDTH as f64;
    let norm = 1.0 / bessel_i0(KAISER_BETA);
    // sin(πt) at t = i − (W − 1) − μ is ±sin(πμ): one sine per offset.
    let sin_mu = (PI * mu).sin();
    let mut w = [0.0; TAPS];
    for (i, wi) in w.iter_mut().enumerate() {
        let t = i as f64 - (half - 1.0) - mu;
        let u = t / half;
        if u.abs() >= 1.0 {
            continue;
        }
        let sinc = if t.abs() < 1e-12 {
            1.0
        } else {
            let sign = if (i + SINC_HALF_WIDTH) % 2 == 0 {
                1.0
            } else {
                -1.0
            };
            sign * sin_mu / (PI * t)
        };
        *wi = sinc * bessel_i0(KAISER_BETA * (1.0 - u * u).sqrt()) * norm;
    }
    w
}

/// Largest offset denominator d whose weights are tabulated (d × 48 weights, ≤ 1.5 MB).
const MAX_TABLE: usize = 1 << 12;

/// The weights of the d fractional offsets k/d, k = 0..d, shared from a small process-wide cache
/// (the last few d): every channel and block of one angle grid computes them once.
fn weight_table(d: usize) -> Arc<[[f64; TAPS]]> {
    type Entry = (usize, Arc<[[f64; TAPS]]>);
    static CACHE: Mutex<Vec<Entry>> = Mutex::new(Vec::new());
    const KEEP: usize = 4;
    if let Ok(c) = CACHE.lock()
        && let Some((_, t)) = c.iter().find(|(k, _)| *k == d)
    {
        return Arc::clone(t);
    }
    let t: Arc<[[f64; TAPS]]> = (0..d).map(|k| sinc_weights(k as f64 / d as f64)).collect();
    if let Ok(mut c) = CACHE.lock()
        && !c.iter().any(|(k, _)| *k == d)
    {
        if c.len() >= KEEP {
            c.remove(0);
        }
        c.push((d, Arc::clone(&t)));
    }
    t
}

/// Σ w·v over the taps with four partial sums (independent chains, so the loop pipelines).
fn dot(w: &[f64; TAPS], v: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    for (wc, vc) in w.chunks_exact(4).zip(v.chunks_exact(4)) {
        for l in 0..4 {
            acc[l] += wc[l] * vc[l];
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

/// Complete gear revolutions that [`tsa_gear_shaft`] can average in a pinion-angle signal of
/// `samples` samples at `samples_per_pinion_rev` (see the module docs: origin and kernel margin).
pub fn gear_shaft_revs(samples: usize, samples_per_pinion_rev: usize, teeth: GearTeeth) -> usize {
    if teeth.pinion == 0 || teeth.gear == 0 || samples_per_pinion_rev == 0 {
        return 0;
    }
    let m = gear_shaft_samples_per_rev(samples_per_pinion_rev, teeth);
    let (a, d) = step(samples_per_pinion_rev, teeth, m);
    revs_fitting(samples, m, a, d)
}

/// Gear-grid step on the pinion grid as a reduced fraction a/d of a pinion sample.
fn step(spr: usize, teeth: GearTeeth, m: usize) -> (u128, u128) {
    let num = spr as u128 * u128::from(teeth.gear);
    let den = u128::from(teeth.pinion) * m as u128;
    let g = gcd(num, den);
    (num / g, den / g)
}

/// Largest R such that gear sample R·m − 1, at pinion position P0 + k·a/d, has floor(P) + W within
/// the data (k·a < (n − W − P0)·d with P0 = W − 1).
fn revs_fitting(n: usize, m: usize, a: u128, d: u128) -> usize {
    let w = SINC_HALF_WIDTH;
    if n < 2 * w || m == 0 {
        return 0;
    }
    let span = (n - 2 * w + 1) as u128;
    let k_max = (span * d - 1) / a;
    ((k_max + 1) / m as u128).try_into().unwrap_or(usize::MAX)
}

/// TSA on the gear shaft of a pinion-angle signal: the pinion grid interpolated onto
/// [`gear_shaft_samples_per_rev`] samples per gear revolution (Kaiser-windowed sinc), averaged
/// over the complete gear revolutions (module docs: grid, accuracy, origin). In the result
/// `samples_per_rev` is per gear revolution, `revs_averaged` counts gear revolutions, and the mesh
/// order is Z2.
///
/// # Errors
/// [`Error::InvalidArgument`] for a zero tooth count, fewer than 4 samples per pinion revolution
/// or data whose length is not `revs × samples_per_rev`; [`DspError::TooFewRevolutions`] (counted
/// in gear revolutions, `needed` = [`MIN_GEAR_REVS`]) when fewer than 2 complete gear
/// revolutions fit.
pub fn tsa_gear_shaft(angle: &AngleSignal, teeth: GearTeeth) -> Result<Tsa> {
    for (name, v) in [
        ("pinion teeth (z_pinion)", teeth.pinion),
        ("gear teeth (z_gear)", teeth.gear),
    ] {
        if v == 0 {
            return Err(Error::InvalidArgument {
                name: name.into(),
                value: "0".into(),
                allowed: ">= 1 teeth".into(),
            });
        }
    }
    let spr = angle.samples_per_rev;
    if spr < 4 {
        return Err(Error::InvalidArgument {
            name: "angle.samples_per_rev".into(),
            value: spr.to_string(),
            allowed: ">= 4".into(),
        });
    }
    let x = &angle.data;
    if x.len() != angle.revs * spr {
        return Err(Error::InvalidArgument {
            name: "angle.data".into(),
            value: format!("{} samples", x.len()),
            allowed: format!("revs × samples_per_rev = {}", angle.revs * spr),
        });
    }
    let m = gear_shaft_samples_per_rev(spr, teeth);
    let (a, d) = step(spr, teeth, m);
    let revs = revs_fitting(x.len(), m, a, d);
    if revs < MIN_GEAR_REVS {
        return Err(Error::Dsp(DspError::TooFewRevolutions {
            needed: MIN_GEAR_REVS,
            got: revs,
        }));
    }
    let w = SINC_HALF_WIDTH;
    let p0 = (w - 1) as u128;
    // Integer part and fractional numerator (over d) of gear sample k's pinion position.
    let pos = |k: usize| -> (usize, usize) {
        let num = k as u128 * a;
        ((p0 + num / d) as usize, (num % d) as usize)
    };
    // Revolution r + q sits `shift` whole pinion samples after revolution r.
    let q = (d / gcd(d, m as u128)) as usize;
    let shift = (q as u128 * m as u128 * a / d) as usize;
    let table = (d <= MAX_TABLE as u128).then(|| weight_table(d as usize));
    let mut out = vec![0.0; m];
    let mut class_sum = Vec::new();
    for c in 0..q.min(revs) {
        let k0 = c * m;
        let base = pos(k0).0 + 1 - w;
        let len = pos(k0 + m - 1).0 + w + 1 - base;
        class_sum.clear();
        class_sum.resize(len, 0.0);
        let mut start = base;
        for _ in (c..revs).step_by(q) {
            for (s, v) in class_sum.iter_mut().zip(&x[start..start + len]) {
                *s += v;
            }
            start += shift;
        }
        // Walk the positions k0, k0 + 1, … by adding a/d (≤ 1 sample: the gear grid is finer).
        let (mut idx, mut frac) = {
            let (int, frac) = pos(k0);
            (int + 1 - w - base, frac)
        };
        let (step_num, den) = (a as usize, d as usize);
        for o in out.iter_mut() {
            let inline;
            let wt = match &table {
                Some(t) => &t[frac],
                None => {
                    inline = sinc_weights(frac as f64 / d as f64);
                    &inline
                }
            };
            *o += dot(wt, &class_sum[idx..idx + TAPS]);
            frac += step_num;
            if frac >= den {
                frac -= den;
                idx += 1;
            }
        }
    }
    let inv = 1.0 / revs as f64;
    out.iter_mut().for_each(|v| *v *= inv);
    Ok(Tsa {
        samples_per_rev: m,
        revs_averaged: revs,
        signal: out,
    })
}
