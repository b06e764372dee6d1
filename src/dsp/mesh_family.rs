//! Pinion speed from the whole mesh family of a vibration spectrum, for recordings without a
//! tacho. Every line in the search band (at the mesh frequency or its second harmonic) is a
//! candidate speed; each is scored by how far its family — the mesh harmonics and their
//! pinion-shaft sidebands — stands out of the spectrum's local floor. The nearest or the largest
//! peak alone locks onto a sideband or another stage's line when the hint is a few per cent off;
//! a whole family of lines at the right spacing does not. Two candidates that score alike are an
//! error listing both, never a silent pick.

use crate::dsp::order::{NYQUIST_FRACTION, hann_periodic, real_fft};
use crate::dsp::tacho::{SpeedEstimate, check_speed_search};
use crate::error::{DspError, Error, Result};

/// Mesh harmonics scored (those below 0.45·fs).
pub const FAMILY_HARMONICS: usize = 4;
/// Weight of each of a harmonic's two pinion-shaft sidebands against the harmonic in the score.
const SIDEBAND_WEIGHT: f64 = 0.5;
/// A line's prominence counts up to this, dB, so one huge line cannot outvote a family.
const PROMINENCE_CAP_DB: f64 = 30.0;
/// A candidate line must stand this far above its local floor, dB.
const CANDIDATE_MIN_DB: f64 = 6.0;
/// Candidates kept per harmonic band (the strongest lines), which bounds the cost.
const CANDIDATES_PER_BAND: usize = 40;
/// The runner-up is an ambiguity when its score is at least this fraction of the best's.
pub const AMBIGUITY_RATIO: f64 = 0.8;
/// Candidates closer than this (relative), or than two bins of the record at the mesh
/// frequency (a Hann window's main lobe), are the same line.
const SAME_SPEED_FRACTION: f64 = 0.003;

/// The magnitude spectrum of one record, zero-padded, with the lookups the score needs.
struct Spectrum {
    mag: Vec<f64>,
    /// Bin spacing of the padded spectrum, Hz.
    df_hz: f64,
    /// Resolution of the record itself (fs / n), Hz.
    raw_bin_hz: f64,
}

impl Spectrum {
    fn bin(&self, f_hz: f64) -> usize {
        ((f_hz / self.df_hz).round().max(0.0) as usize).min(self.mag.len() - 1)
    }

    /// Largest magnitude within `f_hz` ± `tol_hz`, and its bin.
    fn peak_near(&self, f_hz: f64, tol_hz: f64) -> (usize, f64) {
        let (lo, hi) = (self.bin(f_hz - tol_hz), self.bin(f_hz + tol_hz));
        (lo..=hi)
            .map(|k| (k, self.mag[k]))
            .fold((lo, 0.0), |best, c| if c.1 > best.1 { c } else { best })
    }

    /// Median magnitude within `f_hz` ± `half_width_hz`: the floor a line stands out of.
    fn floor(&self, f_hz: f64, half_width_hz: f64) -> f64 {
        let (lo, hi) = (
            self.bin(f_hz - half_width_hz),
            self.bin(f_hz + half_width_hz),
        );
        let mut w = self.mag[lo..=hi].to_vec();
        let mid = w.len() / 2;
        *w.select_nth_unstable_by(mid, f64::total_cmp).1
    }

    /// Prominence of the line near `f_hz`, dB over the local floor, 0 … cap.
    fn prominence_db(&self, f_hz: f64, tol_hz: f64, floor_half_width_hz: f64) -> f64 {
        let (_, peak) = self.peak_near(f_hz, tol_hz);
        let floor = self.floor(f_hz, floor_half_width_hz);
        if peak > 0.0 && floor > 0.0 {
            (20.0 * (peak / floor).log10()).clamp(0.0, PROMINENCE_CAP_DB)
        } else {
            0.0
        }
    }

    /// Frequency of the peak at bin `k`, by parabolic interpolation of the log-magnitude.
    fn interpolated_hz(&self, k: usize) -> f64 {
        if k == 0 || k + 1 >= self.mag.len() {
            return k as f64 * self.df_hz;
        }
        let (a, b, c) = (self.mag[k - 1], self.mag[k], self.mag[k + 1]);
        let delta = if a > 0.0 && b > 0.0 && c > 0.0 {
            let (la, lb, lc) = (a.ln(), b.ln(), c.ln());
            let den = la - 2.0 * lb + lc;
            if den < 0.0 {
                0.5 * (la - lc) / den
            } else {
                0.0
            }
        } else {
            0.0
        };
        (k as f64 + delta.clamp(-0.5, 0.5)) * self.df_hz
    }
}

/// One scored speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FamilyCandidate {
    /// Speed, rpm.
    pub speed_rpm: f64,
    /// Summed prominence of its family's lines, dB (each harmonic, plus its weaker sideband
    /// counted twice at weight 0.5).
    pub score_db: f64,
}

/// Pinion speed from the mesh family of order `mesh_order` (Z1) within `expected_rpm` × (1 ±
/// `search_frac`): the candidate whose harmonics and pinion-shaft sidebands stand out most (see
/// the module notes), refined on its most prominent harmonic (Hann window, zero-padded to ≥ 8×
/// the record, parabolic interpolation of the log-magnitude). Also returns the candidates scored,
/// best first.
///
/// # Errors
/// [`DspError::AmbiguousSpeed`] when the runner-up (a different speed) scores at least
/// [`AMBIGUITY_RATIO`] of the best; [`DspError::NoSpectralPeak`] when no line in the band stands
/// [`CANDIDATE_MIN_DB`] out of its floor; [`DspError::SpeedTooHigh`] when the band reaches above
/// 0.45·fs; [`Error::InvalidArgument`], [`Error::TooShort`] (< 16 samples),
/// [`DspError::NonFinite`].
pub fn speed_from_mesh_family(
    x: &[f64],
    fs_hz: f64,
    mesh_order: f64,
    expected_rpm: f64,
    search_frac: f64,
) -> Result<(SpeedEstimate, Vec<FamilyCandidate>)> {
    check_speed_search(x, fs_hz, mesh_order, expected_rpm, search_frac)?;
    let (lo_rpm, hi_rpm) = (
        expected_rpm * (1.0 - search_frac),
        expected_rpm * (1.0 + search_frac),
    );
    let limit_hz = NYQUIST_FRACTION * fs_hz;
    let mesh_hz = |rpm: f64| mesh_order * rpm / 60.0;
    if mesh_hz(hi_rpm) > limit_hz {
        return Err(Error::Dsp(DspError::SpeedTooHigh {
            speed_rpm: hi_rpm,
            max_rpm: limit_hz * 60.0 / mesh_order,
            sample_rate_hz: fs_hz,
            reason: format!(
                "mesh order {mesh_order} search band reaches {} Hz above 0.45·fs = {limit_hz} Hz",
                mesh_hz(hi_rpm)
            ),
        }));
    }
    let spec = spectrum(x, fs_hz)?;
    let raw = spec.raw_bin_hz;
    // A line's tolerance grows with its harmonic number (the candidate speed is known to a
    // fraction of a bin at the line it came from); its floor is the median over ± half a shaft
    // order (at least ±10 bins), wide enough to hold no other line of the family.
    let tol_hz = |h: f64| raw * (1.0 + 0.5 * h);
    let floor_hw = |rpm: f64| (0.5 * rpm / 60.0).max(10.0 * raw);
    let score = |rpm: f64| -> f64 {
        let (fm, fr) = (mesh_hz(rpm), rpm / 60.0);
        (1..=FAMILY_HARMONICS)
            .map(|h| h as f64)
            .take_while(|h| h * fm + fr < limit_hz)
            .map(|h| {
                let at = |f: f64| spec.prominence_db(f, tol_hz(h), floor_hw(rpm));
                // The lesser of the pair: a mesh line has sidebands on both sides, while a
                // sideband taken for the mesh has the mesh on one side and a weaker line on
                // the other.
                at(h * fm) + 2.0 * SIDEBAND_WEIGHT * at(h * fm - fr).min(at(h * fm + fr))
            })
            .sum()
    };

    // Candidates: the strongest local maxima of the first and second harmonic's bands.
    let pad = (raw / spec.df_hz).round().max(1.0) as usize;
    let mut candidates: Vec<f64> = Vec::new();
    for h in [1.0, 2.0] {
        let (lo, hi) = (h * mesh_hz(lo_rpm), h * mesh_hz(hi_rpm));
        if hi + hi_rpm / 60.0 >= limit_hz {
            continue;
        }
        let (k_lo, k_hi) = (spec.bin(lo) + 1, spec.bin(hi).saturating_sub(1));
        let mut maxima: Vec<usize> = (k_lo.max(pad)..=k_hi)
            .filter(|&k| {
                let m = spec.mag[k];
                m > 0.0
                    && (k - pad..=k + pad)
                        .filter(|&j| j != k && j < spec.mag.len())
                        .all(|j| spec.mag[j] < m || (spec.mag[j] == m && j > k))
            })
            .collect();
        maxima.sort_by(|&a, &b| spec.mag[b].total_cmp(&spec.mag[a]));
        for k in maxima.into_iter().take(CANDIDATES_PER_BAND) {
            let f = spec.interpolated_hz(k);
            let rpm = f * 60.0 / (h * mesh_order);
            let prominent = spec.prominence_db(f, 0.5 * raw, floor_hw(rpm)) >= CANDIDATE_MIN_DB;
            if prominent && rpm > lo_rpm && rpm < hi_rpm {
                candidates.push(rpm);
            }
        }
    }
    let mut scored: Vec<FamilyCandidate> = Vec::new();
    candidates.sort_by(f64::total_cmp);
    let same_rpm = |rpm: f64| (SAME_SPEED_FRACTION * rpm).max(2.0 * raw * 60.0 / mesh_order);
    for rpm in candidates {
        let s = score(rpm);
        match scored
            .iter_mut()
            .find(|c| (c.speed_rpm - rpm).abs() <= same_rpm(rpm))
        {
            Some(c) if c.score_db >= s => {}
            Some(c) => {
                *c = FamilyCandidate {
                    speed_rpm: rpm,
                    score_db: s,
                }
            }
            None => scored.push(FamilyCandidate {
                speed_rpm: rpm,
                score_db: s,
            }),
        }
    }
    scored.sort_by(|a, b| b.score_db.total_cmp(&a.score_db));
    let what = format!("the mesh family of order {mesh_order}");
    let Some(&best) = scored.first() else {
        return Err(Error::Dsp(DspError::NoSpectralPeak {
            what,
            low_hz: mesh_hz(lo_rpm),
            high_hz: mesh_hz(hi_rpm),
            reason: format!("no line stands {CANDIDATE_MIN_DB} dB out of the spectrum's floor"),
        }));
    };
    if let Some(&second) = scored.get(1)
        && second.score_db >= AMBIGUITY_RATIO * best.score_db
    {
        return Err(Error::Dsp(DspError::AmbiguousSpeed {
            what,
            first_rpm: best.speed_rpm,
            first_score: best.score_db,
            second_rpm: second.speed_rpm,
            second_score: second.score_db,
            low_rpm: lo_rpm,
            high_rpm: hi_rpm,
        }));
    }

    // Refined on the family's most prominent harmonic, where a bin is the smallest share of it.
    let fm = mesh_hz(best.speed_rpm);
    let floor = floor_hw(best.speed_rpm);
    let h = (1..=FAMILY_HARMONICS)
        .map(|h| h as f64)
        .take_while(|h| h * fm + best.speed_rpm / 60.0 < limit_hz)
        .max_by(|a, b| {
            let p = |h: f64| spec.prominence_db(h * fm, tol_hz(h), floor);
            p(*a).total_cmp(&p(*b))
        })
        .unwrap_or(1.0);
    let (k, _) = spec.peak_near(h * fm, tol_hz(h));
    let speed_rpm = spec.interpolated_hz(k) * 60.0 / (h * mesh_order);
    let (k1, peak) = spec.peak_near(mesh_hz(speed_rpm), tol_hz(1.0));
    let gain: f64 = hann_periodic(x.len()).iter().sum();
    Ok((
        SpeedEstimate {
            speed_rpm,
            estimated: true,
            peak_hz: spec.interpolated_hz(k1),
            peak_amplitude: 2.0 * peak / gain,
        },
        scored,
    ))
}

fn spectrum(x: &[f64], fs_hz: f64) -> Result<Spectrum> {
    let n = x.len();
    let mean = x.iter().sum::<f64>() / n as f64;
    let w = hann_periodic(n);
    let nfft = (8 * n).next_power_of_two();
    let mut buf = vec![0.0; nfft];
    for (b, (xi, wi)) in buf.iter_mut().zip(x.iter().zip(w.iter())) {
        *b = (xi - mean) * wi;
    }
    let mag = real_fft(&buf)?
        .iter()
        .map(|&c| crate::dsp::fft::mag(c))
        .collect();
    Ok(Spectrum {
        mag,
        df_hz: fs_hz / nfft as f64,
        raw_bin_hz: fs_hz / n as f64,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::TAU;

    const FS: f64 = 25_600.0;

    /// A mesh family at `rpm` for a `z`-tooth pinion: harmonics 1–4 with pinion sidebands, in
    /// a little white noise, plus `extra` lines (Hz, amplitude).
    fn family(rpm: f64, z: f64, seconds: f64, extra: &[(f64, f64)]) -> Vec<f64> {
        let n = (seconds * FS) as usize;
        let (fm, fr) = (z * rpm / 60.0, rpm / 60.0);
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        (0..n)
            .map(|i| {
                let t = i as f64 / FS;
                let mut v = 0.0;
                for h in 1..=4 {
                    let a = 1.0 / h as f64;
                    let f = h as f64 * fm;
                    v += a * (TAU * f * t).sin()
                        + 0.2 * a * ((TAU * (f - fr) * t).sin() + (TAU * (f + fr) * t).sin());
                }
                for &(f, a) in extra {
                    v += a * (TAU * f * t).sin();
                }
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                v + 0.05 * ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5)
            })
            .collect()
    }

    #[test]
    fn the_family_wins_over_a_stronger_single_line_nearer_the_hint() {
        // 23-tooth pinion at 2000 rpm (mesh 766.7 Hz); a lone line 3× the mesh amplitude at
        // 700 Hz (1826 rpm), nearer a hint of 1800 rpm than the mesh is.
        let x = family(2000.0, 23.0, 2.0, &[(700.0, 3.0)]);
        for hint in [1700.0, 1800.0, 2100.0, 2300.0] {
            let (e, c) = speed_from_mesh_family(&x, FS, 23.0, hint, 0.2).unwrap();
            assert!(
                (e.speed_rpm - 2000.0).abs() < 0.5,
                "hint {hint}: {e:?} {c:?}"
            );
            assert!((e.peak_amplitude - 1.0).abs() < 0.05, "{e:?}");
        }
    }

    #[test]
    fn two_families_alike_are_an_error_naming_both_speeds() {
        // A second, equally strong family at 2150 rpm: no silent pick.
        let a = family(2000.0, 23.0, 2.0, &[]);
        let b = family(2150.0, 23.0, 2.0, &[]);
        let x: Vec<f64> = a.iter().zip(&b).map(|(p, q)| p + q).collect();
        let err = speed_from_mesh_family(&x, FS, 23.0, 2075.0, 0.2).unwrap_err();
        let text = err.to_string();
        assert!(
            matches!(err, Error::Dsp(DspError::AmbiguousSpeed { .. }))
                && text.contains("2000.0 rpm")
                && text.contains("2150.0 rpm"),
            "{text}"
        );
    }

    #[test]
    fn noise_alone_has_no_family() {
        let mut state = 0x9e37_79b9_7f4a_7c15_u64;
        let noise: Vec<f64> = (0..25_600)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            })
            .collect();
        // Either no line stands out, or what stands out is no family (and ambiguous).
        let r = speed_from_mesh_family(&noise, FS, 23.0, 2000.0, 0.2);
        assert!(r.is_err(), "{r:?}");
    }
}
