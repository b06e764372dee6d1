//! `paper`: the paper's simulated cases (Fig. 4–15) regenerated, plus the supplementary cases
//! that show where its claims hold (light load, contact-only damping, torque reversal), and a
//! markdown page that holds each claim against the numbers the model computes.
//!
//! Every verdict on the page is computed from the runs; none is written in advance.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::Serialize;

use crate::error::{Error, Result};
use crate::model::chaos::{self, Descriptors, Regime};
use crate::model::params::{DampingMode, GearModel};
use crate::model::schedule::{CycleKind, OperatingPoint, TorqueSchedule};
use crate::model::simulate::{self, Trajectory};
use crate::report::figures::{self, Case};
use crate::report::write::{self, CsvTable};

/// One case of the paper run.
#[derive(Debug, Clone, Serialize)]
pub struct PaperCase {
    /// File prefix and table key, e.g. `fig04-05`.
    pub id: String,
    /// The paper's figures this case regenerates (empty for supplementary cases).
    pub figures: String,
    /// Pinion speed, rpm.
    pub speed_rpm: f64,
    /// Drive torque, N·m.
    pub torque_nm: f64,
    /// Total backlash, mm.
    pub backlash_mm: f64,
    /// Damping mode.
    pub damping: DampingMode,
    /// Torque schedule kind.
    pub cycle: CycleKind,
}

/// The paper's six cases, then the supplementary ones.
pub fn cases() -> Vec<PaperCase> {
    let c = |id: &str,
             figures: &str,
             n: f64,
             t: f64,
             b: f64,
             damping: DampingMode,
             cycle: CycleKind| PaperCase {
        id: id.into(),
        figures: figures.into(),
        speed_rpm: n,
        torque_nm: t,
        backlash_mm: b,
        damping,
        cycle,
    };
    use CycleKind::{Constant, DriveCoast};
    use DampingMode::{Always, ContactOnly};
    vec![
        c(
            "fig04-05",
            "Fig. 4, 5",
            1311.0,
            284.0,
            0.01,
            Always,
            Constant,
        ),
        c(
            "fig06-07",
            "Fig. 6, 7",
            1311.0,
            284.0,
            0.1,
            Always,
            Constant,
        ),
        c(
            "fig08-09",
            "Fig. 8, 9",
            1311.0,
            284.0,
            1.0,
            Always,
            Constant,
        ),
        c(
            "fig10-11",
            "Fig. 10, 11",
            2304.0,
            76.5,
            1.0,
            Always,
            Constant,
        ),
        c(
            "fig12-13",
            "Fig. 12, 13",
            2304.0,
            153.0,
            1.0,
            Always,
            Constant,
        ),
        c(
            "fig14-15",
            "Fig. 14, 15",
            3686.0,
            96.0,
            0.6,
            Always,
            Constant,
        ),
        c("s1-light-b0.01", "", 2304.0, 76.5, 0.01, Always, Constant),
        c("s2-light-b0.1", "", 2304.0, 76.5, 0.1, Always, Constant),
        c(
            "s3-contact-only-b0.1",
            "",
            2304.0,
            76.5,
            0.1,
            ContactOnly,
            Constant,
        ),
        c(
            "s4-contact-only-b1.0",
            "",
            2304.0,
            76.5,
            1.0,
            ContactOnly,
            Constant,
        ),
        c(
            "s5-contact-only-3686",
            "",
            3686.0,
            96.0,
            0.6,
            ContactOnly,
            Constant,
        ),
        c(
            "s6-reversal-b0.01",
            "",
            2304.0,
            76.5,
            0.01,
            Always,
            DriveCoast,
        ),
        c(
            "s7-reversal-b1.0",
            "",
            2304.0,
            76.5,
            1.0,
            Always,
            DriveCoast,
        ),
    ]
}

/// Options of a paper run.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct PaperOptions {
    /// Simulated time per case, s.
    pub duration_s: f64,
    /// Transient skipped per constant-torque case, s.
    pub transient_s: f64,
    /// Write the figures (SVG + PNG).
    pub figures: bool,
}

impl Default for PaperOptions {
    fn default() -> Self {
        PaperOptions {
            duration_s: 1.0,
            transient_s: 0.5,
            figures: true,
        }
    }
}

/// What one case produced.
#[derive(Debug, Clone, Serialize)]
pub struct CaseResult {
    /// The case.
    pub case: PaperCase,
    /// Descriptors of the analysed window (steady state; the whole run after 0.1 s for a
    /// torque-reversal case, so the reversal is inside it).
    pub descriptors: Descriptors,
    /// Dominant frequency of ẋ after the transient, Hz.
    pub dominant_hz: f64,
    /// Mesh frequency, Hz.
    pub mesh_hz: f64,
    /// Figure files written.
    pub files: Vec<PathBuf>,
}

fn dominant_hz(traj: &Trajectory, transient_s: f64) -> Result<f64> {
    let spec = figures::xdot_spectrum(traj, transient_s)?;
    Ok(spec
        .iter()
        .skip(1)
        .fold(
            (0.0, 0.0),
            |(bf, ba), &(f, a)| if a > ba { (f, a) } else { (bf, ba) },
        )
        .0)
}

/// Runs one case.
///
/// # Errors
/// Model or output errors.
pub fn run_case(
    base: &GearModel,
    pc: &PaperCase,
    opts: &PaperOptions,
    out: &Path,
) -> Result<CaseResult> {
    let model = base
        .with_backlash_m(pc.backlash_mm * 1e-3)?
        .with_damping_mode(pc.damping);
    let op = OperatingPoint::new(
        pc.speed_rpm,
        TorqueSchedule::named(pc.cycle, pc.torque_nm, opts.duration_s),
    )?;
    let transient_s = if pc.cycle == CycleKind::Constant {
        opts.transient_s
    } else {
        0.1 * opts.duration_s
    };
    let traj = simulate::simulate(&model, &op, opts.duration_s, 1)?;
    let mut desc = chaos::descriptors_of(&traj, &model, &op, transient_s);
    if pc.cycle == CycleKind::Constant {
        desc = chaos::with_lyapunov(
            desc,
            chaos::largest_lyapunov_per_s(&model, &op, transient_s, opts.duration_s)?,
        );
    } else {
        // A strobe across a torque reversal mixes two regimes: there is no steady state to name.
        desc.regime = Regime::Undetermined {
            points: desc.poincare.len(),
        };
    }
    let mesh_hz = f64::from(model.z_pinion()) * op.pinion_hz();
    let mut files = Vec::new();
    if opts.figures {
        let damping = match pc.damping {
            DampingMode::Always => "",
            DampingMode::ContactOnly => ", contact-only damping",
        };
        let cycle = match pc.cycle {
            CycleKind::Constant => String::new(),
            _ => ", drive → coast".into(),
        };
        let case = Case {
            title: format!(
                "n = {} rpm, Tp = {} N·m, b = {} mm{damping}{cycle}",
                pc.speed_rpm, pc.torque_nm, pc.backlash_mm
            ),
            mesh_hz,
            transient_s,
        };
        files = figures::run_figures(&traj, &desc, &case, out, &format!("{}_", pc.id))?;
    }
    Ok(CaseResult {
        case: pc.clone(),
        dominant_hz: dominant_hz(&traj, transient_s)?,
        mesh_hz,
        descriptors: desc,
        files,
    })
}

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
    fn text(self) -> &'static str {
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

fn lyap(d: &Descriptors) -> String {
    d.lyapunov_per_s.map_or("–".into(), |l| format!("{l:.0}/s"))
}

/// Runs every case (in parallel) and writes table, claims page and figures under `out`.
///
/// # Errors
/// Model or output errors, naming the case.
pub fn run(base: &GearModel, opts: &PaperOptions, out: &Path) -> Result<PaperRun> {
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let results: Vec<CaseResult> = cases()
        .par_iter()
        .map(|c| run_case(base, c, opts, out))
        .collect::<Result<_>>()?;
    let claims = claims(&results)?;
    write_table(&out.join("cases.csv"), &results)?;
    std::fs::write(
        out.join("paper.md"),
        markdown(base, opts, &results, &claims),
    )
    .map_err(|e| Error::io(out.join("paper.md"), e))?;
    let run = PaperRun { results, claims };
    write::json(&out.join("paper.json"), &run, "paper run")?;
    Ok(run)
}

fn write_table(path: &Path, rs: &[CaseResult]) -> Result<()> {
    let mut t = CsvTable::create(
        path,
        &[
            "case",
            "paper_figures",
            "speed_rpm",
            "torque_nm",
            "backlash_mm",
            "damping",
            "cycle",
            "regime",
            "distinct_points",
            "separated_fraction",
            "back_flank_fraction",
            "lyapunov_per_s",
            "xdot_rms_m_s",
            "xdot_peak_m_s",
            "x_std_um",
            "force_ratio_peak",
            "dominant_hz",
            "mesh_hz",
        ],
    )?;
    for r in rs {
        let d = &r.descriptors;
        t.row(&[
            r.case.id.clone(),
            format!("\"{}\"", r.case.figures),
            format!("{}", r.case.speed_rpm),
            format!("{}", r.case.torque_nm),
            format!("{}", r.case.backlash_mm),
            format!("{:?}", r.case.damping).to_lowercase(),
            format!("{:?}", r.case.cycle).to_lowercase(),
            d.regime.label(),
            d.distinct_points.to_string(),
            format!("{:.4}", d.separated_fraction),
            format!("{:.4}", d.back_flank_fraction),
            d.lyapunov_per_s
                .map_or(String::new(), |l| format!("{l:.1}")),
            format!("{:.5}", d.xdot_rms_m_s),
            format!("{:.5}", d.xdot_peak_m_s),
            format!("{:.4}", d.x_std_m * 1e6),
            format!("{:.4}", d.force_ratio_peak),
            format!("{:.2}", r.dominant_hz),
            format!("{:.2}", r.mesh_hz),
        ])?;
    }
    t.finish()
}

fn markdown(model: &GearModel, opts: &PaperOptions, rs: &[CaseResult], claims: &[Claim]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# The paper's simulated cases, regenerated by axlediag {}\n",
        env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(
        s,
        "Model `{}` ({}): λp = {:.3} mm, λg = {:.3} mm ({:?} radii), me = {:.3} kg, k0 = {:.2e} N/m ({:?}), ζ = {}, \
         error profile `{}`, RK4 step {} µs; {} s per case, descriptors after {} s (torque-reversal cases: after {} s, so the reversal is inside the window). \
         Regenerate with `axlediag paper --out paper/`.\n",
        model.name(),
        model.source().display(),
        model.lambda_p_m() * 1e3,
        model.lambda_g_m() * 1e3,
        model.radii(),
        model.equivalent_mass_kg(),
        model.stiffness().k0_n_per_m,
        model.stiffness().form,
        model.damping().zeta,
        model.error().name,
        model.step_s() * 1e6,
        opts.duration_s,
        opts.transient_s,
        0.1 * opts.duration_s
    );
    let _ = writeln!(s, "## Cases\n");
    let _ = writeln!(
        s,
        "| case | paper | n (rpm) | Tp (N·m) | b (mm) | damping | cycle | regime | distinct pts | separated | back flank | λ1 (1/s) | ẋ RMS (m/s) | ẋ peak (m/s) | F/Fm peak | plots |"
    );
    let _ = writeln!(
        s,
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for r in rs {
        let d = &r.descriptors;
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {:?} | {:?} | {} | {} | {:.1} % | {:.1} % | {} | {:.4} | {:.4} | {:.2} | [phase plane]({id}_phase_plane.svg), [3-D]({id}_trajectory_3d.svg), [ẋ(t)]({id}_xdot_time.svg), [spectrum]({id}_xdot_spectrum.svg) |",
            r.case.id,
            if r.case.figures.is_empty() {
                "—"
            } else {
                r.case.figures.as_str()
            },
            r.case.speed_rpm,
            r.case.torque_nm,
            r.case.backlash_mm,
            r.case.damping,
            r.case.cycle,
            d.regime.label(),
            d.distinct_points,
            100.0 * d.separated_fraction,
            100.0 * d.back_flank_fraction,
            lyap(d),
            d.xdot_rms_m_s,
            d.xdot_peak_m_s,
            d.force_ratio_peak,
            id = r.case.id
        );
    }
    let _ = writeln!(s, "\n## The paper's claims against the model\n");
    for c in claims {
        let _ = writeln!(
            s,
            "- **{}** ({}) — **{}**. {}",
            c.claim,
            c.source,
            c.verdict.text(),
            c.evidence
        );
    }
    let _ = writeln!(
        s,
        "\nWhy: while the teeth stay on the drive flank, x − b/2 obeys an equation without b, so the response is exactly independent of the backlash (DESIGN §7). \
         Backlash shows only where the mesh force reverses or the teeth separate far enough to hit the back flank: light load at high speed with small b, coast/float phases, torque reversal."
    );
    s
}
