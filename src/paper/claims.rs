//! The paper's claims, each held against the numbers the model computes; every verdict is
//! computed from the runs, none is written in advance.

use serde::Serialize;

use super::cases::CaseResult;
use crate::error::{Error, Result};
use crate::model::chaos::{self, Descriptors, Regime};

/// The whole paper run: every case in parallel, then the table and the claims page.
#[derive(Debug, Clone, Serialize)]
pub struct PaperRun {
    /// Per-case results, in [`cases`] order.
    pub results: Vec<CaseResult>,
    /// The claims, each with its verdict.
    pub claims: Vec<Claim>,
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
pub fn claims(rs: &[CaseResult]) -> Result<Vec<Claim>> {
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
    let s6 = get(rs, "s6-reversal-b0.01")?;
    let s7 = get(rs, "s7-reversal-b1.0")?;

    // 1. Small wear: ellipse / cylinder = a period-1 orbit that never separates.
    let ok = matches!(f4.regime, Regime::Periodic { n: 1 }) && f4.separated_fraction == 0.0;
    out.push(Claim {
        source: "§5, Fig. 4".into(),
        claim: "Small wear (b = 0.01 mm, 1311 rpm, 284 N·m): the phase trace is close to an ellipse, the 3-D trajectory a cylinder.".into(),
        verdict: if ok { Verdict::Holds } else { Verdict::DoesNotHold },
        evidence: format!("regime {}, {} distinct Poincaré point(s), separated {:.1} % of the time: one closed orbit per mesh period (with the rectangular stiffness the closed curve carries small loops — the mesh mode ringing after each 2 ↔ 3 pair switch; the sine form gives a near-ellipse)", f4.regime.label(), f4.distinct_points, 100.0 * f4.separated_fraction),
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

    // 3. Severe wear: bifurcation (a response that repeats only over several forcing periods,
    // or not at all) and chaos (positive largest Lyapunov exponent).
    let period1 = |d: &Descriptors| matches!(d.regime, Regime::Periodic { n: 1 });
    let chaotic = |d: &Descriptors| matches!(d.regime, Regime::Chaotic { .. });
    out.push(Claim {
        source: "§5, Fig. 8–11, conclusion 2".into(),
        claim: "Severe wear (b = 1.0 mm) brings bifurcation: the phase trace oscillates among multiple horn-type curves.".into(),
        verdict: if !period1(f8) {
            Verdict::Holds
        } else if [f10, f14, s3, s4, s5].iter().any(|d| !period1(d)) {
            Verdict::HoldsOnlyWhen
        } else {
            Verdict::DoesNotHold
        },
        evidence: format!(
            "1311 rpm / 284 N·m b = 1.0 → {} (the teeth never separate); light load at higher speed: 2304 rpm / 76.5 N·m b = 1.0 → {} (separated {:.1} %), 3686 rpm / 96 N·m b = 0.6 → {} (separated {:.1} %); with contact-only damping 2304 rpm b = 0.1 / 1.0 → {} / {}, 3686 rpm b = 0.6 → {} ({} distinct Poincaré points)",
            f8.regime.label(),
            f10.regime.label(),
            100.0 * f10.separated_fraction,
            f14.regime.label(),
            100.0 * f14.separated_fraction,
            s3.regime.label(),
            s4.regime.label(),
            s5.regime.label(),
            s5.distinct_points
        ),
    });
    out.push(Claim {
        source: "§5, conclusion 2".into(),
        claim: "Severe wear makes the vibration chaotic.".into(),
        verdict: if [f8, f10, f14].iter().any(|d| chaotic(d)) {
            Verdict::Holds
        } else if [s3, s4, s5].iter().any(|d| chaotic(d)) {
            Verdict::HoldsOnlyWhen
        } else {
            Verdict::DoesNotHold
        },
        evidence: format!(
            "largest Lyapunov exponents, paper damping: 1311 rpm b = 1.0 → {}, 2304 rpm / 76.5 N·m b = 1.0 → {}, 3686 rpm b = 0.6 → {}; contact-only damping: 2304 rpm b = 0.1 → {} ({}), b = 1.0 → {} ({}), 3686 rpm b = 0.6 → {} ({}). \
             Chaos needs λ1 > {:.0}/s here (2 % of the forcing frequency).",
            lyap(f8),
            lyap(f10),
            lyap(f14),
            lyap(s3),
            s3.regime.label(),
            lyap(s4),
            s4.regime.label(),
            lyap(s5),
            s5.regime.label(),
            chaos::chaos_threshold_per_s(f10.forcing_period_s)
        ),
    });

    // 4. Backlash only matters where the mesh force reverses.
    let d_rev = rel_diff(s6.xdot_peak_m_s, s7.xdot_peak_m_s)
        .max(rel_diff(s6.force_ratio_peak, s7.force_ratio_peak));
    let d_10_s2 = rel_diff(f10.xdot_rms_m_s, s2.xdot_rms_m_s);
    out.push(Claim {
        source: "§5 and §6 (\"the backlash … increase and the meshing impacts naturally are raised\")".into(),
        claim: "Larger backlash raises the meshing impacts.".into(),
        // "Raised": the larger backlash must give larger peaks, not merely different ones.
        verdict: if d_rev > 0.01 && (s7.xdot_peak_m_s > 1.01 * s6.xdot_peak_m_s || s7.force_ratio_peak > 1.01 * s6.force_ratio_peak) { Verdict::HoldsOnlyWhen } else { Verdict::DoesNotHold },
        evidence: format!(
            "with torque reversal (2304 rpm, 76.5 N·m drive → coast) b = 0.01 → 1.0 mm changes the peak ẋ {:.3} → {:.3} m/s and the peak F/Fm {:.2} → {:.2}; \
             under steady drive at 2304 rpm / 76.5 N·m, b = 0.1 and 1.0 mm give the same response (ẋ RMS relative difference {:.1e}) because the teeth separate but never reach the back flank (back flank {:.1} %).",
            s6.xdot_peak_m_s,
            s7.xdot_peak_m_s,
            s6.force_ratio_peak,
            s7.force_ratio_peak,
            d_10_s2,
            100.0 * f10.back_flank_fraction
        ),
    });

    // 5. Speed: higher speeds → larger vibration velocity.
    let speeds = [(1311.0, f8), (2304.0, f10), (3686.0, f14)];
    let rising = speeds
        .windows(2)
        .all(|w| w[1].1.xdot_rms_m_s > w[0].1.xdot_rms_m_s);
    out.push(Claim {
        source: "conclusion 3".into(),
        claim: "The higher the working speed, the larger the vibration velocity.".into(),
        verdict: if rising {
            Verdict::Holds
        } else {
            Verdict::DoesNotHold
        },
        evidence: speeds
            .iter()
            .map(|(n, d)| format!("{n} rpm: ẋ RMS {:.4} m/s", d.xdot_rms_m_s))
            .collect::<Vec<_>>()
            .join("; "),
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

    // 7. Two parabolas in the 3-D trajectory from moderate wear up: read as "more than one loop"
    // (a period ≥ 2 orbit), the only quantitative reading the figure allows.
    let loops = |d: &Descriptors| d.distinct_points >= 2;
    let paper_two = [f6, f8].iter().all(|d| loops(d));
    let elsewhere_two = [f10, f14, s3, s4, s5].iter().any(|d| loops(d));
    out.push(Claim {
        source: "§5, conclusion 5".into(),
        claim: "From moderate wear up the 3-D trajectory forms two parabolas, one large, one small (read here as: more than one distinct Poincaré point).".into(),
        verdict: if paper_two {
            Verdict::Holds
        } else if elsewhere_two {
            Verdict::HoldsOnlyWhen
        } else {
            Verdict::DoesNotHold
        },
        evidence: format!(
            "distinct Poincaré points: 1311 rpm b = 0.1 → {}, b = 1.0 → {}; 2304 rpm / 76.5 N·m b = 1.0 → {}; 3686 rpm b = 0.6 → {}; contact-only 2304 rpm b = 0.1 → {}, contact-only 3686 rpm b = 0.6 → {}",
            f6.distinct_points, f8.distinct_points, f10.distinct_points, f14.distinct_points, s3.distinct_points, s5.distinct_points
        ),
    });
    Ok(out)
}

pub(super) fn lyap(d: &Descriptors) -> String {
    d.lyapunov_per_s.map_or("–".into(), |l| format!("{l:.0}/s"))
}
