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
//! **Grid.** [`gear_shaft_samples_per_rev`]: the power of two at or above `samples_per_rev`·Z2/Z1,
//! i.e. the gear grid is at least as fine as the pinion grid. Its Nyquist order is then at least
//! the pinion grid's Nyquist expressed in gear orders (`samples_per_rev`/2 · Z2/Z1), so nothing the
//! pinion signal carries is folded, and every gear mesh harmonic h·Z2 whose pinion counterpart
//! h·Z1 is below the pinion TSA's Nyquist is below the gear TSA's too (with the ≥ 8·Z1 + 16
//! samples per pinion rev of the feature extraction: at least mesh harmonics 1–4, e.g. Z2 = 43 at
//! 1024 samples per gear rev, Nyquist 512). The band between the two Nyquist orders is empty (the
//! interpolator's stop band), not aliased content.
//!
//! **Interpolator.** A Kaiser-windowed sinc of [`SINC_HALF_WIDTH`] = 24 taps a side, β =
//! [`KAISER_BETA`] = 10, on the pinion samples. Its worst-case complex error (|interpolated −
//! true| for a unit complex tone, maximized over the fractional offset) is ≤ 2e-5 for content up to
//! 0.42 cycles per pinion sample and 1e-2 at 0.45 (`numpy`, 200 offsets per sample). For
//! comparison the crate's 6-point Lagrange (used for time → angle) reaches 2e-3 at 0.14 and 0.46 at
//! 0.40: the pinion-angle signal of a recording carries content up to 0.45·fs, i.e. up to about
//! 0.45 cycles per pinion sample, which a short kernel would attenuate. The gear mesh order (pinion
//! order Z1, 0.07 cycles per sample at 128 samples/rev) is far inside the flat band.
//!
//! **Cost.** The fractional offset of gear revolution r on the pinion grid repeats every
//! q = Z1/gcd(Z1, `samples_per_rev`·Z2) gear revolutions (q = 9 for 43/9), and revolution r + q
//! lies a whole number of pinion samples after r. So the revolutions are summed in q classes with
//! plain additions (one pass over the data), and only the q class sums are interpolated: q ×
//! samples per gear rev × 48 multiply-adds, independent of the record length. Each distinct
//! fractional offset's 48 weights are computed once.
//!
//! **Origin.** Gear revolution 0 starts at pinion sample [`SINC_HALF_WIDTH`] − 1 (not 0), so that
//! the kernel never reads outside the data; revolutions are counted while the kernel of their last
//! sample stays inside it. Without a gear tacho the gear phase is arbitrary anyway.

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
/// `samples_per_pinion_rev`: the power of two at or above `samples_per_pinion_rev`·Z2/Z1
/// (module docs: why). Teeth counts of 0 are taken as 1.
pub fn gear_shaft_samples_per_rev(samples_per_pinion_rev: usize, teeth: GearTeeth) -> usize {
    let (z1, z2) = (teeth.pinion.max(1) as usize, teeth.gear.max(1) as usize);
    (samples_per_pinion_rev * z2)
        .div_ceil(z1)
        .next_power_of_two()
}

fn gcd(mut a: u128, mut b: u128) -> u128 {
    while b != 0 {
        (a, b) = (b, a % b);
    }
    a
}

/// Modified Bessel function of the first kind, order 0, by its power series (x ≤ 20 here).
fn bessel_i0(x: f64) -> f64 {
    let q = 0.25 * x * x;
    let (mut term, mut sum) = (1.0, 1.0);
    for k in 1..200 {
        term *= q / (k * k) as f64;
        sum += term;
        if term < 1e-17 * sum {
            break;
        }
    }
    sum
}

/// Weights of nodes floor(P) − W + 1 … floor(P) + W for a point at fractional offset `mu` in
/// [0, 1) after floor(P): sinc(t)·I0(β√(1 − (t/W)²))/I0(β), t = node − P.
fn sinc_weights(mu: f64) -> [f64; TAPS] {
    let half = SINC_HALF_WIDTH as f64;
    let norm = 1.0 / bessel_i0(KAISER_BETA);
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
            let x = std::f64::consts::PI * t;
            x.sin() / x
        };
        *wi = sinc * bessel_i0(KAISER_BETA * (1.0 - u * u).sqrt()) * norm;
    }
    w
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
/// or data whose length is not `revs × samples_per_rev`; [`Error::TooFewRevolutions`] (counted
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
        return Err(Error::TooFewRevolutions {
            needed: MIN_GEAR_REVS,
            got: revs,
        });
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
    let mut weights: Vec<Option<[f64; TAPS]>> = if d <= 1 << 12 {
        vec![None; d as usize]
    } else {
        Vec::new()
    };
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
        for (j, o) in out.iter_mut().enumerate() {
            let (int, frac) = pos(k0 + j);
            let idx = int + 1 - w - base;
            let wt = match weights.get_mut(frac) {
                Some(slot) => *slot.get_or_insert_with(|| sinc_weights(frac as f64 / d as f64)),
                None => sinc_weights(frac as f64 / d as f64),
            };
            *o += wt
                .iter()
                .zip(&class_sum[idx..idx + TAPS])
                .map(|(wi, v)| wi * v)
                .sum::<f64>();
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
