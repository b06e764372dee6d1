//! The comparator: a measured recording against its signature library, segment by segment.

use crate::error::DiagnoseError;
use std::path::Path;

use super::fit::{FitInput, fit_check};
use super::observability::LooSegment;
use super::observability::combined_loo;
use super::observability::likelihood_scale;
use super::observability::observability;
use super::observability::scaled_posterior;
use super::observability::segment_memo;
use super::posterior::PosteriorCdf;
use super::posterior::class_index;
use super::result::Diagnosis;
use super::result::FeatureEvidence;
use super::result::SegmentResult;
use super::segment_stats::SegmentStats;
use super::segment_stats::Tuning;
use super::verdict::verdict;
use crate::diagnose::{CacheStatus, Library, LibraryContext, Measured};
use crate::error::{Error, Result};
use crate::model::wear::WearClass;

/// How many features the evidence list names per segment.
const EVIDENCE_FEATURES: usize = 5;

/// Compares a measured recording with its library.
///
/// # Errors
/// [`DiagnoseError::NotDiagnosable`] when no segment can be compared.
pub fn compare(
    source: &Path,
    measured: &Measured,
    lib: &Library,
    ctx: &LibraryContext,
    cache: CacheStatus,
) -> Result<Diagnosis> {
    if let Some(m) = measured.mesh_order.filter(|m| !m.matches) {
        return Err(Error::Diagnose(DiagnoseError::NotDiagnosable {
            path: source.to_path_buf(),
            what: "mesh order".into(),
            expected: format!(
                "the strongest order line at a multiple of the model's mesh order {} (its pinion \
                 teeth)",
                m.model_mesh_order
            ),
            got: format!(
                "order {} at {:.1}× the strongest mesh harmonic: another gear pair, or a wrong \
                 tacho pulses-per-revolution; diagnose it against a model of its own gear pair \
                 (--model)",
                m.strongest_order,
                m.strongest_amplitude / m.mesh_amplitude.max(f64::MIN_POSITIVE)
            ),
        }));
    }
    let cfg = &ctx.config;
    let tuning = Tuning::of(cfg);
    let grid = &lib.grid_backlash_mm;
    let classes: Vec<WearClass> = grid.iter().map(|&b| ctx.wear.classify(b)).collect();
    let n_g = grid.len();
    let mut segments = Vec::new();
    let mut total_ll = vec![0.0; n_g];
    let mut used_segs = Vec::new();
    let mut loos: Vec<LooSegment> = Vec::new();
    // The compared segments: index, library statistics, measured feature values.
    let mut compared: Vec<Compared> = Vec::new();
    for (i, m) in measured.segments.iter().enumerate() {
        let base = |skipped: Option<String>| SegmentResult {
            index: i,
            regime: m.regime,
            t_start_s: m.t_start_s,
            t_end_s: m.t_end_s,
            window_s: (m.window_start_s, m.window_end_s),
            torque_nm: m.torque_nm,
            speed_rpm: m.speed_rpm,
            features_used: 0,
            effective_features: 0.0,
            temperature: 1.0,
            likelihood_scale: 1.0,
            distance2: Vec::new(),
            log_likelihood: Vec::new(),
            posterior: Vec::new(),
            observability: Vec::new(),
            separated_fraction_range: separated_range(lib, i),
            evidence: Vec::new(),
            skipped,
        };
        if let Some(f) = &m.failure {
            segments.push(base(Some(format!("window analysis failed: {f}"))));
            continue;
        }
        let (stats, loo) = segment_memo(lib, i, Some(&m.features), &tuning);
        let Some(st) = stats else {
            segments.push(base(Some(
                "no feature common to the recording and every signature".into(),
            )));
            continue;
        };
        let x: Vec<f64> = st.names.iter().map(|k| m.features[k]).collect();
        let Some(loo) = loo else {
            segments.push(base(Some(
                "too few complete signatures for the spread".into(),
            )));
            continue;
        };
        let (d2, raw) = st.log_likelihood(&x);
        let ll: Vec<f64> = raw.iter().map(|l| l / loo.temperature).collect();
        for (a, b) in total_ll.iter_mut().zip(&ll) {
            *a += b;
        }
        used_segs.push(i);
        let own = combined_loo(&[&loo]);
        let scale = likelihood_scale(&own, &classes);
        let obs = observability(&own, scale, cfg.resolvable_accuracy, &classes);
        loos.push(loo);
        let mut r = base(None);
        r.features_used = st.names.len();
        r.effective_features = st.p_eff;
        r.temperature = loos.last().map_or(1.0, |l| l.temperature);
        r.likelihood_scale = scale;
        r.posterior = scaled_posterior(&ll, scale);
        r.distance2 = d2;
        r.log_likelihood = ll;
        r.observability = obs;
        compared.push(Compared {
            seg: i,
            stats: st,
            x,
        });
        segments.push(r);
    }
    if used_segs.is_empty() {
        return Err(Error::Diagnose(DiagnoseError::NotDiagnosable {
            path: source.to_path_buf(),
            what: "comparable segments".into(),
            expected: "at least one segment whose window could be analysed".into(),
            got: segments
                .iter()
                .filter_map(|s| s.skipped.clone())
                .collect::<Vec<_>>()
                .join("; "),
        }));
    }
    let all = combined_loo(&loos.iter().collect::<Vec<_>>());
    let scale = likelihood_scale(&all, &classes);
    let posterior = scaled_posterior(&total_ll, scale);
    let obs_all = observability(&all, scale, cfg.resolvable_accuracy, &classes);
    let w = &ctx.wear;
    let mass = PosteriorCdf::new(grid, &posterior)
        .class_mass(w.light_max_backlash_mm, w.moderate_max_backlash_mm);
    let best_class = WearClass::ALL[argmax(&mass)];
    let best_g = argmax(&posterior);
    // Runner-up class: the most probable other class.
    let alt_class = WearClass::ALL
        .iter()
        .copied()
        .filter(|c| *c != best_class)
        .max_by(|a, b| mass[class_index(*a)].total_cmp(&mass[class_index(*b)]))
        .unwrap_or(best_class);
    let alt_g = (0..n_g)
        .filter(|&g| classes[g] == alt_class)
        .max_by(|&a, &b| posterior[a].total_cmp(&posterior[b]))
        .unwrap_or(best_g);
    // Evidence per segment: the features whose share of the distance favours the best level
    // over the runner-up class's most likely level most.
    for c in &compared {
        let shares = c.stats.contributions(&c.x);
        let m_best = c.stats.mean(best_g);
        let mut ev: Vec<FeatureEvidence> = c
            .stats
            .names
            .iter()
            .enumerate()
            .map(|(j, n)| FeatureEvidence {
                feature: n.clone(),
                measured: c.x[j],
                best_mean: m_best[j],
                spread: c.stats.spread[j],
                share_best: shares[best_g][j],
                share_alternative: shares[alt_g][j],
            })
            .collect();
        ev.sort_by(|a, b| {
            (b.share_alternative - b.share_best).total_cmp(&(a.share_alternative - a.share_best))
        });
        ev.truncate(EVIDENCE_FEATURES);
        if let Some(s) = segments.iter_mut().find(|s| s.index == c.seg) {
            s.evidence = ev;
        }
    }
    // Nearest single signature (for plots): the draw closest to the measurement at the best level.
    let nearest_r = (0..lib.draws.len())
        .min_by(|&a, &b| {
            draw_distance(lib, best_g, a, &compared)
                .total_cmp(&draw_distance(lib, best_g, b, &compared))
        })
        .unwrap_or(0);
    let inputs: Vec<FitInput<'_>> = compared
        .iter()
        .zip(&loos)
        .map(|(c, loo)| FitInput {
            seg: c.seg,
            names: &c.stats.names,
            x: &c.x,
            distance2: segments
                .iter()
                .find(|s| s.index == c.seg)
                .map_or(&[][..], |s| &s.distance2[..]),
            loo_ll: &loo.ll,
            means: (0..n_g).map(|g| c.stats.mean(g)).collect(),
            spread: &c.stats.spread,
        })
        .collect();
    let fit = fit_check(&inputs, measured, lib);
    let verdict = verdict(ctx, grid, &posterior, &obs_all, best_class, measured, fit);
    Ok(Diagnosis {
        source: source.to_path_buf(),
        axlediag_version: env!("CARGO_PKG_VERSION").to_string(),
        speed_rpm: measured.features.operating_point.speed_rpm_mean,
        library_key: lib.key.clone(),
        library_build_s: match cache {
            CacheStatus::Hit { .. } => 0.0,
            CacheStatus::Built { .. } => lib.build_s,
        },
        library_cache: cache,
        grid_backlash_mm: grid.clone(),
        grid_class: classes,
        segments,
        posterior,
        likelihood_scale: scale,
        observability: obs_all,
        nearest: (best_g, nearest_r),
        verdict,
        baseline: None,
        channels_ignored: measured.channels_ignored.clone(),
        segments_left_out: measured.segments_left_out,
    })
}

/// A compared segment.
pub(super) struct Compared {
    pub(super) seg: usize,
    pub(super) stats: std::sync::Arc<SegmentStats>,
    pub(super) x: Vec<f64>,
}

/// Standardized squared distance of the measurement to one signature (grid level g, draw r).
fn draw_distance(lib: &Library, g: usize, r: usize, compared: &[Compared]) -> f64 {
    let mut d = 0.0;
    for c in compared {
        let f = &lib.get(g, r).segments[c.seg].features;
        for (j, n) in c.stats.names.iter().enumerate() {
            if let Some(v) = f.get(n) {
                d += ((c.x[j] - v) / c.stats.spread[j]).powi(2);
            }
        }
    }
    d
}

fn separated_range(lib: &Library, seg: usize) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = 0.0f64;
    for s in &lib.signatures {
        if let Some(x) = s.segments.get(seg) {
            lo = lo.min(x.separated_fraction + x.back_flank_fraction);
            hi = hi.max(x.separated_fraction + x.back_flank_fraction);
        }
    }
    (if lo.is_finite() { lo } else { 0.0 }, hi)
}

fn argmax(v: &[f64]) -> usize {
    v.iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map_or(0, |(i, _)| i)
}
