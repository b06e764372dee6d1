//! The paper's claims, each held against the numbers the model computes; every verdict is
//! computed from the runs, none is written in advance.

use serde::Serialize;

use super::cases::CaseResult;
use super::evidence::{Evidence, REVERSAL_SPEED_RPM, REVERSAL_TORQUE_NM, SpeedSweep};
use crate::error::{Error, Result};
use crate::model::chaos::{self, Descriptors, Regime};
use crate::model::shape::ELLIPSE_FUNDAMENTAL_FRACTION;

/// The whole paper run: every case in parallel, then the table and the claims page.
#[derive(Debug, Clone, Serialize)]
pub struct PaperRun {
    /// Per-case results, in [`cases`] order.
    pub results: Vec<CaseResult>,
    /// The speed sweeps and the reversal series.
    pub evidence: Evidence,
    /// The claims, each with its verdict.
    pub claims: Vec<Claim>,
}

impl PaperRun {
    /// Every plot file the run wrote (cases, sweeps, RMS plot).
    pub fn plot_files(&self) -> Vec<&std::path::PathBuf> {
        self.results
            .iter()
            .flat_map(|r| r.files.iter())
            .chain(self.evidence.all_files())
            .collect()
    }
}

/// Verdict on one claim.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    /// The model shows it at the paper's operating point.
    Holds,
    /// The model shows it only under the stated condition.
    HoldsOnlyWhen,
    /// The model does not show it.
    DoesNotHold,
}

impl Verdict {
    pub(super) fn text(self) -> &'static str {
        match self {
            Verdict::Holds => "holds",
            Verdict::HoldsOnlyWhen => "holds only with",
            Verdict::DoesNotHold => "does not hold",
        }
    }
}

/// One of the paper's claims, held against the model.
#[derive(Debug, Clone, Serialize)]
pub struct Claim {
    /// Where the paper says it.
    pub source: String,
    /// What the paper says.
    pub claim: String,
    /// The verdict.
    pub verdict: Verdict,
    /// The numbers behind the verdict.
    pub evidence: String,
}

fn get<'a>(rs: &'a [CaseResult], id: &str) -> Result<&'a Descriptors> {
    rs.iter()
        .find(|r| r.case.id == id)
        .map(|r| &r.descriptors)
        .ok_or_else(|| Error::InvalidArgument {
            name: "paper case".into(),
            value: id.into(),
            allowed: "a case of paper::cases()".into(),
        })
}

fn rel_diff(a: f64, b: f64) -> f64 {
    let s = a.abs().max(b.abs());
    if s == 0.0 { 0.0 } else { (a - b).abs() / s }
}

/// Two responses count as the same when their ẋ RMS and peak differ by less than this.
pub const SAME_RESPONSE: f64 = 1e-6;

/// Holds each claim against the case results.
///
/// # Errors
/// When a case the claims need is missing.
pub fn claims(rs: &[CaseResult], ev: &Evidence) -> Result<Vec<Claim>> {
    let mut out = Vec::new();
    let f4 = get(rs, "fig04-05")?;
    let f6 = get(rs, "fig06-07")?;
    let f8 = get(rs, "fig08-09")?;
    let f10 = get(rs, "fig10-11")?;
    let f12 = get(rs, "fig12-13")?;
    let f14 = get(rs, "fig14-15")?;
    let s1 = get(rs, "s1-light-b0.01")?;
    let s2 = get(rs, "s2-light-b0.1")?;
    let s3 = get(rs, "s3-contact-only-b0.1")?;
    let s4 = get(rs, "s4-contact-only-b1.0")?;
    let s5 = get(rs, "s5-contact-only-3686")?;

    // 1. Small wear: an ellipse is a period-1 orbit whose ẋ is one sinusoid at the forcing
    // frequency; judged by the share of ẋ's power at that fundamental.
    let frac = |id: &str| -> Result<(f64, usize, f64)> {
        let r = result(rs, id)?;
        let f = &r.xdot_harmonic_fractions;
        let (h, top) = f
            .iter()
            .enumerate()
            .fold((0, 0.0), |b, (i, &v)| if v > b.1 { (i + 1, v) } else { b });
        Ok((f.first().copied().unwrap_or(0.0), h, top))
    };
    let (f4_fund, f4_h, f4_top) = frac("fig04-05")?;
    let s8 = get(rs, "s8-sine-b0.01")?;
    let (s8_fund, s8_h, s8_top) = frac("s8-sine-b0.01")?;
    let ellipse = |d: &Descriptors, fund: f64| {
        matches!(d.regime, Regime::Periodic { n: 1 }) && fund >= ELLIPSE_FUNDAMENTAL_FRACTION
    };
    out.push(Claim {
        source: "§5, Fig. 4".into(),
        claim: "Small wear (b = 0.01 mm, 1311 rpm, 284 N·m): the phase trace is close to an ellipse, the 3-D trajectory a cylinder.".into(),
        verdict: if ellipse(f4, f4_fund) {
            Verdict::Holds
        } else if ellipse(s8, s8_fund) {
            Verdict::HoldsOnlyWhen
        } else {
            Verdict::DoesNotHold
        },
        evidence: format!(
            "criterion: a period-1 orbit with ≥ {:.0} % of ẋ's AC power at the forcing (mesh) frequency (an ellipse has 100 %). \
             Model stiffness (rectangular): {}, fundamental {:.1} % of ẋ power, the largest share {:.1} % at {}× mesh — a period-1 orbit with small loops, the mesh mode ringing after each 2 ↔ 3 pair switch. \
             Sine stiffness at the same point: {}, fundamental {:.1} % (largest {:.1} % at {}×).",
            100.0 * ELLIPSE_FUNDAMENTAL_FRACTION,
            f4.regime.label(),
            100.0 * f4_fund,
            100.0 * f4_top,
            f4_h,
            s8.regime.label(),
            100.0 * s8_fund,
            100.0 * s8_top,
            s8_h
        ),
    });

    // 2. Moderate wear at the same point: the response changes a lot.
    let d46 = rel_diff(f4.xdot_rms_m_s, f6.xdot_rms_m_s)
        .max(rel_diff(f4.xdot_peak_m_s, f6.xdot_peak_m_s));
    let d_light = rel_diff(s1.xdot_rms_m_s, s2.xdot_rms_m_s)
        .max(rel_diff(s1.xdot_peak_m_s, s2.xdot_peak_m_s));
    let changes_at_paper_point = d46 > SAME_RESPONSE;
    out.push(Claim {
        source: "§5, Fig. 6–7".into(),
        claim: "Moderate wear (b = 0.1 mm, 1311 rpm, 284 N·m): the velocity waveform changes a lot, beats and bifurcation appear.".into(),
        verdict: if changes_at_paper_point {
            Verdict::Holds
        } else if d_light > SAME_RESPONSE {
            Verdict::HoldsOnlyWhen
        } else {
            Verdict::DoesNotHold
        },
        evidence: format!(
            "at 1311 rpm / 284 N·m the teeth never separate (separated {:.1} %), so x − b/2 obeys a b-free equation: ẋ RMS {:.4} vs {:.4} m/s for b = 0.01 / 0.1 mm (relative difference {:.1e}). \
             With light load (2304 rpm, 76.5 N·m) b = 0.01 → 0.1 mm changes ẋ RMS {:.4} → {:.4} m/s and the regime {} → {} (difference {:.1} %): the claim holds only where the teeth reach the back flank (b = 0.01 mm: back flank {:.1} % of the time).",
            100.0 * f6.separated_fraction,
            f4.xdot_rms_m_s,
            f6.xdot_rms_m_s,
            d46,
            s1.xdot_rms_m_s,
            s2.xdot_rms_m_s,
            s1.regime.label(),
            s2.regime.label(),
            100.0 * d_light,
            100.0 * s1.back_flank_fraction
        ),
    });

    // 3. Severe wear: bifurcation, judged on the bifurcation diagram (speed sweeps at fixed load
    // and backlash): windows of period ≥ 2 at severe wear that small wear does not show.
    let sw = |t: f64, b: f64| {
        ev.sweep(t, b).ok_or_else(|| Error::InvalidArgument {
            name: "paper sweep".into(),
            value: format!("{t} N·m, {b} mm"),
            allowed: "a sweep of paper::SPEED_SWEEPS".into(),
        })
    };
    let (light_small, light_mod, light_severe, rated_severe) = (
        sw(76.5, 0.01)?,
        sw(76.5, 0.1)?,
        sw(76.5, 1.0)?,
        sw(284.0, 1.0)?,
    );
    let severe_windows = windows(light_severe);
    let small_windows = windows(light_small);
    out.push(Claim {
        source: "§5, Fig. 8–11, conclusion 2".into(),
        claim: "Severe wear (b = 1.0 mm) brings bifurcation: the phase trace oscillates among multiple horn-type curves.".into(),
        verdict: if !period1(f8) {
            Verdict::Holds
        } else if !severe_windows.is_empty() && small_windows.is_empty() {
            Verdict::HoldsOnlyWhen
        } else {
            Verdict::DoesNotHold
        },
        evidence: format!(
            "at the paper's point (1311 rpm / 284 N·m, b = 1.0 mm) {} (the teeth never separate). Speed sweeps {:.0}–{:.0} rpm, paper damping: 76.5 N·m b = 1.0 mm → {}; b = 0.1 mm → {}; b = 0.01 mm → {}; 284 N·m b = 1.0 mm → {}. \
             So at light load the larger backlash brings period doubling in speed windows that the small backlash lacks; at the rated torque it does not. Contact-only damping, 3686 rpm / 96 N·m b = 0.6 mm → {} (drift {:.2} % of the extent).",
            f8.regime.label(),
            first_speed(light_severe),
            last_speed(light_severe),
            describe(&severe_windows),
            describe(&windows(light_mod)),
            describe(&small_windows),
            describe(&windows(rated_severe)),
            s5.regime.label(),
            100.0 * s5.period_drift
        ),
    });
    let chaotic_points: usize = ev
        .sweeps
        .iter()
        .map(|s| s.ok().iter().filter(|(_, d)| chaotic(d)).count())
        .sum();
    let sweep_points: usize = ev.sweeps.iter().map(|s| s.ok().len()).sum();
    let max_l = ev
        .sweeps
        .iter()
        .flat_map(|s| s.ok().into_iter().filter_map(|(_, d)| d.lyapunov_per_s))
        .fold(f64::NEG_INFINITY, f64::max);
    out.push(Claim {
        source: "§5, conclusion 2".into(),
        claim: "Severe wear makes the vibration chaotic.".into(),
        verdict: if [f8, f10, f14].iter().any(|d| chaotic(d)) || chaotic_points > 0 {
            Verdict::Holds
        } else if [s3, s4, s5].iter().any(|d| chaotic(d)) {
            Verdict::HoldsOnlyWhen
        } else {
            Verdict::DoesNotHold
        },
        evidence: format!(
            "largest Lyapunov exponents, paper damping: 1311 rpm b = 1.0 → {}, 2304 rpm / 76.5 N·m b = 1.0 → {}, 3686 rpm b = 0.6 → {}; contact-only damping: 2304 rpm b = 0.1 → {} ({}), b = 1.0 → {} ({}), 3686 rpm b = 0.6 → {} ({}). \
             Speed sweeps: {chaotic_points} of {sweep_points} points chaotic, largest λ1 {:.0}/s. Chaos needs λ1 > {:.0}/s at 2304 rpm (2 % of the forcing frequency).",
            lyap(f8),
            lyap(f10),
            lyap(f14),
            lyap(s3),
            s3.regime.label(),
            lyap(s4),
            s4.regime.label(),
            lyap(s5),
            s5.regime.label(),
            max_l,
            chaos::chaos_threshold_per_s(f10.forcing_period_s)
        ),
    });

    // 5. Impacts: back-flank strikes across a drive → coast reversal at fixed speed and load,
    // for several backlash values; "raised" = the reversal's strike carries more energy as b rises.
    let rev = &ev.reversal;
    let e_rev: Vec<f64> = rev
        .iter()
        .map(|r| r.impacts.at_reversal.map_or(0.0, |i| i.energy_j))
        .collect();
    // Longest tail of backlash values over which the reversal energy rises at every step.
    let mut tail = e_rev.len().saturating_sub(1);
    while tail > 0 && e_rev[tail - 1] < e_rev[tail] {
        tail -= 1;
    }
    let rising_all = tail == 0 && e_rev.len() > 1;
    let rising_tail = e_rev.len() >= 3 && tail + 3 <= e_rev.len();
    out.push(Claim {
        source: "§5 and §6 (\"the backlash … increase and the meshing impacts naturally are raised\")".into(),
        claim: "Larger backlash raises the meshing impacts.".into(),
        verdict: if rising_all {
            Verdict::Holds
        } else if rising_tail {
            Verdict::HoldsOnlyWhen
        } else {
            Verdict::DoesNotHold
        },
        evidence: format!(
            "impacts = back-flank strikes (x passes beyond the dead zone on the back side), energy ½·me·ẋ² at the strike. Drive → coast at {} rpm / {} N·m (coast −0.4 of it), paper damping: {}. {}\
             Under steady drive the back flank is reached only at light load with the smallest b (2304 rpm / 76.5 N·m: b = 0.01 mm back flank {:.1} %, b = 0.1 and 1.0 mm {:.1} %, same response to {:.1e}).",
            REVERSAL_SPEED_RPM,
            REVERSAL_TORQUE_NM,
            rev.iter()
                .map(|r| format!(
                    "b = {} mm → reversal strike {}, {} strikes after the first tenth carrying {:.2} J",
                    r.backlash_mm,
                    r.impacts.at_reversal.map_or("none".into(), |i| format!(
                        "{:.3} J (ẋ {:.3} m/s at {:.3} s)",
                        i.energy_j, i.xdot_m_s, i.t_s
                    )),
                    r.impacts.count,
                    r.impacts.energy_j
                ))
                .collect::<Vec<_>>()
                .join("; "),
            if rising_all {
                "The reversal strike's energy rises with every backlash step. ".to_string()
            } else if rising_tail {
                format!(
                    "The reversal strike's energy rises with backlash only from b = {} mm up. ",
                    rev[tail].backlash_mm
                )
            } else {
                "The reversal strike's energy does not rise steadily with backlash. ".to_string()
            },
            100.0 * s1.back_flank_fraction,
            100.0 * f10.back_flank_fraction,
            rel_diff(f10.xdot_rms_m_s, s2.xdot_rms_m_s)
        ),
    });

    // 6. Speed at fixed load and backlash: the speed sweeps at b = 1.0 mm.
    let mut speed_ev = Vec::new();
    let mut verdicts = Vec::new();
    for sweep in [light_severe, rated_severe] {
        let pts = sweep.ok();
        let rms: Vec<f64> = pts.iter().map(|(_, d)| d.xdot_rms_m_s).collect();
        let speeds: Vec<f64> = pts.iter().map(|(v, _)| *v).collect();
        let steps = rms.len().saturating_sub(1);
        let falls = rms.windows(2).filter(|w| w[1] < w[0]).count();
        let rho = spearman(&speeds, &rms);
        verdicts.push(if falls * 10 <= steps && rho >= 0.9 {
            Verdict::Holds
        } else if rho > 0.5 {
            Verdict::HoldsOnlyWhen
        } else {
            Verdict::DoesNotHold
        });
        speed_ev.push(format!(
            "{} N·m, b = {} mm: ẋ RMS {:.3} m/s at {:.0} rpm → {:.3} m/s at {:.0} rpm, falls in {falls} of {steps} steps, rank correlation with speed {rho:.2}",
            sweep.torque_nm,
            sweep.backlash_mm,
            rms.first().copied().unwrap_or(0.0),
            first_speed(sweep),
            rms.last().copied().unwrap_or(0.0),
            last_speed(sweep),
        ));
    }
    let verdict = if verdicts.iter().all(|v| *v == Verdict::Holds) {
        Verdict::Holds
    } else if verdicts.iter().all(|v| *v != Verdict::DoesNotHold) {
        Verdict::HoldsOnlyWhen
    } else {
        Verdict::DoesNotHold
    };
    out.push(Claim {
        source: "conclusion 3".into(),
        claim: "The higher the working speed, the larger the vibration velocity.".into(),
        verdict,
        evidence: format!(
            "speed sweeps at fixed load and backlash, paper damping: {}. Criterion: holds when ẋ RMS falls in at most 1 step in 10 and the rank correlation is ≥ 0.9; holds only as a trend over the whole range (not step by step) when the correlation is above 0.5.",
            speed_ev.join("; ")
        ),
    });

    // 6. Load: small influence on frequencies and velocity amplitude.
    let r10 = rs.iter().find(|r| r.case.id == "fig10-11");
    let r12 = rs.iter().find(|r| r.case.id == "fig12-13");
    let (dom10, dom12) = (
        r10.map_or(0.0, |r| r.dominant_hz),
        r12.map_or(0.0, |r| r.dominant_hz),
    );
    let d_load = rel_diff(f10.xdot_rms_m_s, f12.xdot_rms_m_s);
    let same_freq = (dom10 - dom12).abs() < 1.0;
    out.push(Claim {
        source: "conclusion 4".into(),
        claim: "The load amplitude has a small influence on the vibration frequencies and velocity amplitudes.".into(),
        verdict: if same_freq && d_load < 0.25 { Verdict::Holds } else { Verdict::DoesNotHold },
        evidence: format!(
            "2304 rpm, b = 1.0 mm: 76.5 vs 153 N·m → dominant ẋ line {:.1} vs {:.1} Hz, ẋ RMS {:.4} vs {:.4} m/s ({:.0} % apart); separated {:.1} % vs {:.1} %",
            dom10,
            dom12,
            f10.xdot_rms_m_s,
            f12.xdot_rms_m_s,
            100.0 * d_load,
            100.0 * f10.separated_fraction,
            100.0 * f12.separated_fraction
        ),
    });

    // 8. Two parabolas in the 3-D trajectory from moderate wear up: read as "more than one loop"
    // (a period ≥ 2 orbit), judged on the sweeps at moderate and severe wear.
    let paper_two = [f6, f8].iter().all(|d| d.distinct_points >= 2);
    let mod_w = windows(light_mod);
    out.push(Claim {
        source: "§5, conclusion 5".into(),
        claim: "From moderate wear up the 3-D trajectory forms two parabolas, one large, one small (read here as: a period ≥ 2 orbit, more than one distinct Poincaré point).".into(),
        verdict: if paper_two {
            Verdict::Holds
        } else if !mod_w.is_empty() && !severe_windows.is_empty() {
            Verdict::HoldsOnlyWhen
        } else {
            Verdict::DoesNotHold
        },
        evidence: format!(
            "at the paper's points (1311 rpm / 284 N·m) b = 0.1 → {}, b = 1.0 → {}. Speed sweeps at 76.5 N·m: b = 0.1 mm → {}; b = 1.0 mm → {}; b = 0.01 mm → {}; 284 N·m b = 1.0 mm → {}.",
            f6.regime.label(),
            f8.regime.label(),
            describe(&mod_w),
            describe(&severe_windows),
            describe(&small_windows),
            describe(&windows(rated_severe)),
        ),
    });
    Ok(out)
}

fn period1(d: &Descriptors) -> bool {
    matches!(d.regime, Regime::Periodic { n: 1 })
}

fn chaotic(d: &Descriptors) -> bool {
    matches!(d.regime, Regime::Chaotic { .. })
}

fn result<'a>(rs: &'a [CaseResult], id: &str) -> Result<&'a CaseResult> {
    rs.iter()
        .find(|r| r.case.id == id)
        .ok_or_else(|| Error::InvalidArgument {
            name: "paper case".into(),
            value: id.into(),
            allowed: "a case of paper::cases()".into(),
        })
}

fn first_speed(s: &SpeedSweep) -> f64 {
    s.points.first().map_or(0.0, |p| p.value)
}

fn last_speed(s: &SpeedSweep) -> f64 {
    s.points.last().map_or(0.0, |p| p.value)
}

/// Runs of consecutive sweep points with the same regime other than period-1:
/// (first rpm, last rpm, label).
fn windows(s: &SpeedSweep) -> Vec<(f64, f64, String)> {
    let mut out: Vec<(f64, f64, String)> = Vec::new();
    let mut prev_in = false;
    for (v, d) in s.ok() {
        if period1(d) {
            prev_in = false;
            continue;
        }
        let label = d.regime.label();
        match out.last_mut() {
            Some(w) if prev_in && w.2 == label => w.1 = v,
            _ => out.push((v, v, label)),
        }
        prev_in = true;
    }
    out
}

fn describe(w: &[(f64, f64, String)]) -> String {
    if w.is_empty() {
        return "period-1 at every speed".into();
    }
    w.iter()
        .map(|(a, b, l)| {
            if a == b {
                format!("{l} at {a:.0} rpm")
            } else {
                format!("{l} at {a:.0}–{b:.0} rpm")
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
        + " (period-1 elsewhere)"
}

/// Spearman rank correlation of two equally long samples (ties get their mean rank); 0 for
/// fewer than two values or a constant sample.
pub fn spearman(a: &[f64], b: &[f64]) -> f64 {
    let rank = |v: &[f64]| -> Vec<f64> {
        let mut idx: Vec<usize> = (0..v.len()).collect();
        idx.sort_by(|&i, &j| v[i].total_cmp(&v[j]));
        let mut r = vec![0.0; v.len()];
        let mut i = 0;
        while i < idx.len() {
            let mut j = i;
            while j + 1 < idx.len() && v[idx[j + 1]] == v[idx[i]] {
                j += 1;
            }
            for &k in &idx[i..=j] {
                r[k] = 0.5 * (i + j) as f64;
            }
            i = j + 1;
        }
        r
    };
    let n = a.len().min(b.len());
    if n < 2 {
        return 0.0;
    }
    let (ra, rb) = (rank(&a[..n]), rank(&b[..n]));
    let m = 0.5 * (n - 1) as f64;
    let cov: f64 = ra.iter().zip(&rb).map(|(x, y)| (x - m) * (y - m)).sum();
    let va: f64 = ra.iter().map(|x| (x - m).powi(2)).sum();
    let vb: f64 = rb.iter().map(|y| (y - m).powi(2)).sum();
    if va == 0.0 || vb == 0.0 {
        0.0
    } else {
        cov / (va * vb).sqrt()
    }
}

pub(super) fn lyap(d: &Descriptors) -> String {
    d.lyapunov_per_s.map_or("–".into(), |l| format!("{l:.0}/s"))
}
