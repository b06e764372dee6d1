//! Stage 2 of identification: the gear pair from the input torque's mesh-harmonic order cuts.
//! The flange reads the dynamic mesh force, which below the mesh resonance follows the mass line
//! mₑω²e_h (the profile-error harmonic e_h sets its level) and rises toward the resonance
//! √(k0/mₑ) with an amplification the damping ratio bounds. The model is run through the bench
//! chain over the recording's own speed profile and torque — the same synthesis and order
//! tracking as the recording — and its cuts are fitted to the recording's by Levenberg–Marquardt.

use std::collections::BTreeMap;

use super::frf::Prior;
use super::lm::{self, LmFit, LmOptions};
use super::{HARMONICS, IdentifyOptions, RunUp, WINDOW_REVS};
use crate::bench::{Rendered, SynthConfig, Synthesis, synthesize_batch};
use crate::diagnose::Draw;
use crate::diagnose::LibraryContext;
use crate::dsp::order_cut::{OrderTrack, track_orders};
use crate::error::{DiagnoseError, Error, Result};
use crate::ingest::{ChannelKind, Recording};
use crate::model::GearModel;
use crate::model::batch::LANES;
use crate::model::schedule::{CycleKind, TorqueSchedule};
use rayon::prelude::*;
use rustfft::num_complex::Complex64;

/// Width of the rpm bins of the torque order cuts, rpm.
pub const CUT_BIN_RPM: f64 = 100.0;
/// Floor of a cut point's standard error in ln amplitude: the bench chain and the recording's
/// window placement differ from the model run's by this much at least.
pub const LN_ERROR_FLOOR: f64 = 0.02;
/// Lowest coherence of a cut point with its best accelerometer: below it the coherent power is
/// biased up by noise (by ~(1 − γ²)/(nγ²) of itself).
pub const MIN_CUT_COHERENCE: f64 = 0.5;
/// Sensor noise of the model runs, × the housing's: the recording's cut levels carry its noise's
/// bias at low coherence, so the model's are made with the same noise (common random numbers: the
/// same seed in every run, so the fit sees a smooth function of the parameters).
pub const MODEL_NOISE_SCALE: f64 = 1.0;
/// Fewest windows in an rpm bin for it to be fitted.
pub const MIN_BIN_WINDOWS: usize = 3;

/// The names of the gear fit's parameters, in order.
pub const GEAR_PARAMS: [&str; 2 + HARMONICS] = [
    "k0_factor",
    "zeta",
    "error_factor_h1",
    "error_factor_h2",
    "error_factor_h3",
    "error_factor_h4",
];

/// The fitted gear parameters.
#[derive(Debug, Clone)]
pub struct GearFit {
    /// (value, standard error) of each of [`GEAR_PARAMS`].
    pub params: Vec<(f64, f64)>,
    /// RMS of the normalized residuals.
    pub residual_rms: f64,
    /// Cut points fitted.
    pub points: usize,
    /// Backlash the model was run at, mm.
    pub backlash_mm: f64,
    /// Model runs made.
    pub evaluations: usize,
}

/// The input torque's mesh-order amplitude and the standard error of its ln, per (harmonic, rpm
/// bin): the coherent output power |S_xt|²/S_xx against the accelerometer that explains the most
/// of it. The flange's own noise (~1 N·m) is of the order of the mesh torque in one window, and
/// an RMS of |T| would read noise as force; the accelerometers carry the same force with little
/// noise, so their coherent part of the torque is the force's.
fn cut_levels(
    track: &OrderTrack,
    acc: &[usize],
    torque: usize,
    min_coherence: f64,
) -> BTreeMap<(usize, i64), (f64, f64)> {
    let mut bins: BTreeMap<(usize, i64), Vec<usize>> = BTreeMap::new();
    for oi in 0..track.orders.len() {
        for (w, win) in track.windows.iter().enumerate() {
            if track.values[torque][oi][w].is_some() {
                bins.entry((oi, (win.speed_rpm / CUT_BIN_RPM).floor() as i64))
                    .or_default()
                    .push(w);
            }
        }
    }
    bins.into_iter()
        .filter(|(_, ws)| ws.len() >= MIN_BIN_WINDOWS)
        .filter_map(|((oi, bin), ws)| {
            let n = ws.len() as f64;
            let mut best: Option<(f64, f64)> = None;
            for &ch in acc {
                let (mut sxt, mut sxx, mut stt) = (Complex64::new(0.0, 0.0), 0.0, 0.0);
                for &w in &ws {
                    let (Some(x), Some(t)) = (track.values[ch][oi][w], track.values[torque][oi][w])
                    else {
                        continue;
                    };
                    sxt += x * t.conj();
                    sxx += x.norm_sqr();
                    stt += t.norm_sqr();
                }
                if sxx <= 0.0 || stt <= 0.0 {
                    continue;
                }
                let power = sxt.norm_sqr() / (sxx * n);
                let coh = sxt.norm_sqr() / (sxx * stt);
                if best.is_none_or(|b| coh > b.1) {
                    best = Some((power, coh));
                }
            }
            let (power, coh) = best?;
            if coh < min_coherence {
                return None;
            }
            // Standard error of ln|H|-type estimates: √((1−γ²)/(2nγ²)) (Bendat & Piersol).
            let se = ((1.0 - coh).max(0.0) / (2.0 * n * coh.max(1e-12)))
                .sqrt()
                .max(LN_ERROR_FLOOR);
            (power > 0.0).then(|| ((oi, bin), (power.sqrt(), se)))
        })
        .collect()
}

/// The model's draw for gear parameters p (ln k0 factor, ζ, ln error factors), every housing
/// and sensor factor at 1.
fn draw_of(ctx: &LibraryContext, p: &[f64]) -> Draw {
    let modes = ctx.housing.modes.len();
    let sensors = ctx.housing.accelerometers.len() + ctx.housing.microphones.len();
    Draw {
        index: 0,
        k0_factor: p[0].exp(),
        zeta: p[1],
        error_factor: 1.0,
        error_harmonic_factor: p[2..].iter().map(|x| x.exp()).collect(),
        runout_factor: 1.0,
        gamma_factor: 1.0,
        mode_frequency_factor: vec![1.0; modes],
        mode_damping_factor: vec![1.0; modes],
        mode_gain_factor: vec![vec![1.0; modes]; sensors],
        noise_factor: 0.0,
        phase_extra_s: vec![0.0; crate::diagnose::key::PHASE_EXTRAS],
        synth_seed: 1,
    }
}

/// Cut levels of one model run: rpm bin per (harmonic, bin) → (amplitude, standard error).
type CutLevels = BTreeMap<(usize, i64), (f64, f64)>;

/// The input torque's cut levels of the model runs at gear parameters `ps` over the run-up, one
/// entry per point (None where the model cannot be run or tracked). The runs share the run-up's
/// speed profile and torque, so they are integrated [`LANES`] at a time in lock-step
/// ([`synthesize_batch`]), the groups and the order tracking in parallel.
fn model_levels(
    ctx: &LibraryContext,
    run: &RunUp,
    fs_hz: f64,
    backlash_mm: f64,
    ps: &[Vec<f64>],
) -> Vec<Option<CutLevels>> {
    let duration_s = run.end_s - run.profile_start_s;
    let cfg = SynthConfig {
        speed_rpm: run.profile.rpm_at(0.0),
        torque_nm: run.torque_nm,
        cycle: CycleKind::Constant,
        duration_s,
        seed: 1,
        sample_rate_hz: fs_hz,
        noise_scale: MODEL_NOISE_SCALE,
        speed_profile: Some(run.profile.clone()),
        ..SynthConfig::default()
    };
    let schedule = TorqueSchedule::Constant(run.torque_nm);
    // As few groups as the lanes allow, but one per worker thread where there are points
    // enough: a 6-point Jacobian on 2 threads runs as 3 + 3, not 4 + 2.
    let n_groups = ps
        .len()
        .div_ceil(LANES)
        .max(rayon::current_num_threads().min(ps.len()))
        .max(1);
    let groups: Vec<Vec<Option<CutLevels>>> = ps
        .par_chunks(ps.len().div_ceil(n_groups).max(1))
        .map(|group| {
            let models: Vec<Option<GearModel>> = group
                .iter()
                .map(|p| {
                    draw_of(ctx, p)
                        .model(&ctx.model, &ctx.wear, backlash_mm, ctx.config.step_s)
                        .ok()
                })
                .collect();
            let ok: Vec<GearModel> = models.iter().flatten().cloned().collect();
            let mut runs =
                match synthesize_batch(&ok, &ctx.housing, &cfg, &schedule, Rendered::Lean) {
                    Ok(runs) => runs.into_iter(),
                    Err(_) => return vec![None; group.len()],
                };
            let syntheses: Vec<Option<Synthesis>> = models
                .iter()
                .map(|m| m.as_ref().and_then(|_| runs.next()?.ok()))
                .collect();
            syntheses
                .par_iter()
                .map(|s| levels_of_run(ctx, run, fs_hz, &s.as_ref()?.recording))
                .collect()
        })
        .collect();
    groups.into_iter().flatten().collect()
}

/// The input torque's cut levels of one model run over the run-up: its tacho's revolutions in
/// the sweep, the recording's orders tracked in the model's accelerometers and torque.
fn levels_of_run(
    ctx: &LibraryContext,
    run: &RunUp,
    fs_hz: f64,
    rec: &Recording,
) -> Option<CutLevels> {
    let tacho = rec.first_of_kind(ChannelKind::Tacho)?;
    let t = super::tacho_speed(tacho, fs_hz).ok()?;
    let sweep_start = run.start_s - run.profile_start_s;
    let revs: Vec<f64> = t
        .rev_times_s
        .iter()
        .copied()
        .filter(|&x| x >= sweep_start)
        .collect();
    let torque = rec
        .channel(&ctx.housing.torque_input.name)
        .or_else(|| rec.first_of_kind(ChannelKind::Torque))?;
    let mut channels = Vec::new();
    for a in &run.accelerometers {
        channels.push(rec.channel(a)?.samples.as_slice());
    }
    channels.push(torque.samples.as_slice());
    let track = track_orders(&channels, fs_hz, &revs, &run.track.orders, WINDOW_REVS).ok()?;
    let n = run.accelerometers.len();
    // Every bin of the model run is kept: the recording's coherence decides which are fitted.
    Some(cut_levels(&track, &(0..n).collect::<Vec<_>>(), n, 0.0))
}

/// Fits the gear parameters to the run-up's input-torque cuts.
///
/// # Errors
/// [`DiagnoseError::NotDiagnosable`] when the model cannot be run at the start point or the fit
/// fails.
pub fn fit_gear(
    rec: &Recording,
    ctx: &LibraryContext,
    run: &RunUp,
    opts: &IdentifyOptions,
) -> Result<GearFit> {
    let fs = rec.sample_rate_hz;
    let backlash_mm = opts.backlash_mm.unwrap_or(ctx.config.baseline_backlash_mm);
    let n_acc = run.accelerometers.len();
    let measured = cut_levels(
        &run.track,
        &(0..n_acc).collect::<Vec<_>>(),
        n_acc,
        MIN_CUT_COHERENCE,
    );
    let fail = |what: &str, got: String| {
        Error::Diagnose(DiagnoseError::NotDiagnosable {
            path: rec.source.clone(),
            what: format!("calibration: {what}"),
            expected: "a model run that reproduces the run-up's torque order cuts".into(),
            got,
        })
    };
    // Population priors (maximum a posteriori, as the housing fit): ln k0 factor, ζ, ln e_h.
    let n = ctx.config.nuisance;
    let mut priors = vec![Prior::uniform_ln(n.k0_factor), Prior::uniform(n.zeta)];
    priors.extend(std::iter::repeat_n(
        Prior::uniform_ln(n.error_factor),
        HARMONICS,
    ));
    let start: Vec<f64> = priors.iter().map(|p| p.mean).collect();
    let first = model_levels(ctx, run, fs, backlash_mm, std::slice::from_ref(&start))
        .pop()
        .flatten()
        .ok_or_else(|| {
            fail(
                "model run",
                "the model run at the start point failed".into(),
            )
        })?;
    let keys: Vec<(usize, i64)> = measured
        .keys()
        .filter(|k| first.contains_key(k))
        .copied()
        .collect();
    if keys.len() < 2 * GEAR_PARAMS.len() {
        return Err(fail(
            "torque order cuts",
            format!(
                "{} rpm bins common to the recording and the model run",
                keys.len()
            ),
        ));
    }
    let evaluations = std::sync::atomic::AtomicUsize::new(0);
    let resid = |ps: &[Vec<f64>]| -> Vec<Option<Vec<f64>>> {
        evaluations.fetch_add(ps.len(), std::sync::atomic::Ordering::Relaxed);
        model_levels(ctx, run, fs, backlash_mm, ps)
            .into_iter()
            .zip(ps)
            .map(|(lv, p)| {
                let lv = lv?;
                let mut r: Vec<f64> = keys
                    .iter()
                    .map(|k| {
                        let (m, se) = measured[k];
                        let (s, _) = *lv.get(k)?;
                        Some((s.max(1e-300).ln() - m.ln()) / se)
                    })
                    .collect::<Option<_>>()?;
                r.extend(p.iter().zip(&priors).map(|(x, pr)| (x - pr.mean) / pr.sd));
                Some(r)
            })
            .collect()
    };
    let mut bounds = vec![(0.7f64.ln(), 1.4f64.ln()), (0.01, 0.2)];
    bounds.extend(std::iter::repeat_n((0.1f64.ln(), 10f64.ln()), HARMONICS));
    let mut step = vec![0.01, 0.002];
    step.extend(std::iter::repeat_n(0.02, HARMONICS));
    let lm_opts = LmOptions {
        step,
        bounds,
        max_iterations: 6,
        tolerance: 1e-2,
        central: false,
    };
    let fit: LmFit = lm::fit_batched(resid, &start, &lm_opts)
        .ok_or_else(|| fail("gear fit", "the least-squares fit failed".into()))?;
    let params = fit
        .params
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            let s = fit.sigma(i);
            if i == 1 {
                (v, s)
            } else {
                (v.exp(), v.exp() * s)
            }
        })
        .collect();
    Ok(GearFit {
        params,
        residual_rms: (fit.residuals[..keys.len()]
            .iter()
            .map(|x| x * x)
            .sum::<f64>()
            / keys.len() as f64)
            .sqrt(),
        points: keys.len(),
        backlash_mm,
        evaluations: evaluations.load(std::sync::atomic::Ordering::Relaxed),
    })
}
