//! The verdict: the class (or the classes still possible and why), the backlash estimate, the
//! advice naming the test phase that would resolve what the recording cannot.

use super::observability::resolvable;
use super::posterior::PosteriorCdf;
use super::posterior::class_index;
use super::posterior::class_range_text;
use super::result::PairObservability;
use super::result::Verdict;
use crate::diagnose::FitCheck;
use crate::diagnose::{LibraryContext, Measured};
use crate::features::Regime;
use crate::model::wear::WearClass;

pub(super) fn verdict(
    ctx: &LibraryContext,
    grid: &[f64],
    post: &[f64],
    obs: &[PairObservability],
    best: WearClass,
    measured: &Measured,
    fit: FitCheck,
) -> Verdict {
    if !fit.explained {
        return not_explained(fit);
    }
    let w = &ctx.wear;
    let pc = PosteriorCdf::new(grid, post);
    let mass = pc.class_mass(w.light_max_backlash_mm, w.moderate_max_backlash_mm);
    // Classes still possible: those the library cannot tell from the best one at this operating
    // point, and those the posterior does not rule out; contiguous (light and severe → moderate).
    let doubt = 1.0 - ctx.config.min_confidence;
    let mut possible: Vec<WearClass> = WearClass::ALL
        .iter()
        .copied()
        .filter(|&c| c == best || !resolvable(obs, best, c) || mass[class_index(c)] > doubt)
        .collect();
    if possible.contains(&WearClass::Light) && possible.contains(&WearClass::Severe) {
        possible = WearClass::ALL.to_vec();
    }
    let regimes: Vec<Regime> = measured.segments.iter().map(|s| s.regime).collect();
    let op = format!(
        "{:.0} rpm / {}",
        measured.features.operating_point.speed_rpm_mean,
        regimes
            .iter()
            .map(|r| r.as_str())
            .collect::<Vec<_>>()
            .join("-")
    );
    if possible.len() == 1 {
        let lo = pc.quantile_mm(0.5 * (1.0 - ctx.config.interval_mass));
        let hi = pc.quantile_mm(0.5 * (1.0 + ctx.config.interval_mass));
        let est = pc.quantile_mm(0.5);
        let conf = mass[class_index(best)];
        return Verdict {
            fit,
            class: Some(best),
            most_likely_class: Some(best),
            class_probability: Some(mass),
            confidence: Some(conf),
            possible_classes_probability: Some(conf),
            backlash_mm: Some(est),
            backlash_interval_mm: Some((lo, hi)),
            bound: None,
            possible_classes: possible,
            summary: format!(
                "{best} wear: backlash {est:.3} mm ({:.0} % interval {lo:.3}–{hi:.3} mm), P = {conf:.2}",
                100.0 * ctx.config.interval_mass
            ),
            advice: None,
        };
    }
    let conf: f64 = possible.iter().map(|c| mass[class_index(*c)]).sum();
    let bound = class_range_text(
        &possible,
        w.light_max_backlash_mm,
        w.moderate_max_backlash_mm,
    );
    let names: Vec<&str> = possible.iter().map(|c| c.as_str()).collect();
    let has_reversal = regimes
        .iter()
        .any(|r| matches!(r, Regime::Float | Regime::Coast));
    let advice = if has_reversal {
        // Light vs moderate: whether the teeth still touch both flanks while floating.
        // Moderate vs severe: only the flight across the gap at a drive→coast reversal, a few ms
        // per reversal (tests/model.rs, `moderate_and_severe_backlash_differ_only_in_the_flight…`).
        let mut ways = Vec::new();
        if possible.contains(&WearClass::Light) {
            ways.push(
                "run a float phase (≈ 0 N·m) at a higher speed or after a drive→float reversal",
            );
        }
        if possible.contains(&WearClass::Severe) {
            // More reversals were tried on the held-out set: two cycles instead of one moved the
            // libraries' own moderate/severe separation from 74 % to 77 %; a baseline raised it
            // to 87 % (docs/validation.md).
            ways.push(
                "between moderate and severe the backlash shows only in the teeth's few-ms flight \
                 across the gap at a drive→coast reversal, which the spread of mesh stiffness and \
                 damping between axles blurs; a baseline recording of this axle when it was good \
                 (--baseline) is what helps",
            );
        }
        format!(
            "the coast/float phases of this cycle do not separate these classes at this speed and \
             load: {}",
            ways.join("; ")
        )
    } else {
        "the teeth stay on the drive flank, where the backlash leaves no trace: run a test cycle \
         with a coast or float phase (torque reversal)"
            .to_string()
    };
    Verdict {
        fit,
        class: None,
        most_likely_class: Some(best),
        class_probability: Some(mass),
        confidence: None,
        possible_classes_probability: Some(conf),
        backlash_mm: None,
        backlash_interval_mm: None,
        summary: format!(
            "not resolvable between {} at {op}{}",
            names.join(" and "),
            bound.as_ref().map(|b| format!("; {b}")).unwrap_or_default()
        ),
        bound,
        possible_classes: possible,
        advice: Some(advice),
    }
}

/// The verdict on a recording the library cannot produce: what deviates and what it likely
/// means, never a class.
fn not_explained(fit: FitCheck) -> Verdict {
    let what = if let Some(d) = fit.level_excursions.first() {
        format!(
            "{} is {:.1}× outside the library's range",
            d.feature,
            d.deviation.abs().exp()
        )
    } else if let Some(sw) = &fit.swapped_channels {
        format!(
            "the accelerometers look swapped ({})",
            sw.looks_like
                .iter()
                .map(|(a, b)| format!("{a} reads like {b}"))
                .collect::<Vec<_>>()
                .join(", ")
        )
    } else {
        let worst = fit
            .worst_features
            .first()
            .map(|d| format!("; most off: {} ({:+.1} spreads)", d.feature, d.deviation))
            .unwrap_or_default();
        format!(
            "distance {:.0} to the nearest wear level where the library's own reach {:.0} (p = {:.1e}){worst}",
            fit.statistic, fit.reference_max, fit.p_value
        )
    };
    Verdict {
        summary: format!("not explained by the model: {what}"),
        advice: Some(fit.likely_causes.join("; ")),
        fit,
        class: None,
        most_likely_class: None,
        class_probability: None,
        confidence: None,
        possible_classes_probability: None,
        backlash_mm: None,
        backlash_interval_mm: None,
        bound: None,
        possible_classes: Vec::new(),
    }
}
