//! Building a signature library: the model at each wear level × nuisance draw, synthesized through
//! the virtual bench and measured by the same code as the bench recording.

use crate::error::DiagnoseError;
use std::collections::BTreeMap;
use std::path::Path;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::cache::Library;
use super::draws::Draw;
use super::key::LibraryKey;
use super::measure::FeatureVector;
use super::measure::measure;
use super::settings::SignatureConfig;
use crate::bench::{Housing, Rendered, SynthConfig, synthesize_batch, synthesize_schedule};
use crate::error::{Error, Result};
use crate::features::{FeatureOptions, Kinematics, Regime};
use crate::identify::AxleModel;
use crate::ingest::Recording;
use crate::model::batch::LANES;
use crate::model::params::GearModel;
use crate::model::schedule::TorqueSchedule;
use crate::model::wear::{WearClass, WearModel};
use crate::progress::{Progress, ProgressEvent};

/// Everything a library is built from.
#[derive(Debug, Clone)]
pub struct LibraryContext {
    /// The gear model (wear not applied).
    pub model: GearModel,
    /// The housing and sensors.
    pub housing: Housing,
    /// The wear path.
    pub wear: WearModel,
    /// The library settings.
    pub config: SignatureConfig,
    /// The identified model of the axle being diagnosed (`diagnose --axle`): its libraries draw
    /// the nuisance parameters from the axle's identified ranges instead of the population's.
    pub axle: Option<AxleModel>,
}

impl LibraryContext {
    /// The bundled files of a `models/` folder: `hypoid-9x43.toml`, `housing-9x43.toml`,
    /// `wear.toml` and `signature.toml`.
    ///
    /// # Errors
    /// Each file's load and validation errors, naming the file.
    pub fn load_dir(models: &Path) -> Result<LibraryContext> {
        Ok(LibraryContext {
            model: GearModel::load(&models.join("hypoid-9x43.toml"))?,
            housing: Housing::load(&models.join("housing-9x43.toml"))?,
            wear: WearModel::load(&models.join("wear.toml"))?,
            config: SignatureConfig::load(&models.join("signature.toml"))?,
            axle: None,
        })
    }

    /// Feature options of the signatures (the model's teeth; pulses per rev from the channel map).
    pub fn feature_options(&self) -> FeatureOptions {
        FeatureOptions::new(Kinematics {
            z_pinion: self.model.z_pinion(),
            z_gear: Some(self.model.z_gear()),
            pulses_per_rev: None,
        })
    }

    /// Synthesizes the signature recording of wear level `backlash_mm` and draw `draw` for `key`,
    /// `extra_s` longer in its last phase, with the contact statistics of each phase.
    ///
    /// # Errors
    /// The model's and the synthesis's errors.
    pub fn synthesize(
        &self,
        key: &LibraryKey,
        backlash_mm: f64,
        draw: &Draw,
        extra_s: f64,
    ) -> Result<(Recording, crate::bench::GroundTruth)> {
        let model = draw.model(&self.model, &self.wear, backlash_mm, self.config.step_s)?;
        let (cfg, schedule) = self.signature_run(key, draw, extra_s);
        let housing = draw.housing(&self.housing);
        let s = synthesize_schedule(&model, &housing, None, &cfg, &schedule, Rendered::Lean)?;
        Ok((s.recording, s.truth))
    }

    /// As [`LibraryContext::synthesize`] for several wear levels of one draw at once: they share
    /// the draw's housing, noise and phase timing, so they are integrated in lock-step
    /// ([`synthesize_batch`]); each entry equals what [`LibraryContext::synthesize`] gives.
    ///
    /// # Errors
    /// The synthesis's errors for the whole request (the outer `Result`); each level's model and
    /// run errors in its entry.
    pub fn synthesize_levels(
        &self,
        key: &LibraryKey,
        levels_mm: &[f64],
        draw: &Draw,
    ) -> Result<Vec<Result<(Recording, crate::bench::GroundTruth)>>> {
        let (cfg, schedule) = self.signature_run(key, draw, 0.0);
        let housing = draw.housing(&self.housing);
        let models: Vec<Result<GearModel>> = levels_mm
            .iter()
            .map(|&b| draw.model(&self.model, &self.wear, b, self.config.step_s))
            .collect();
        let ok: Vec<GearModel> = models
            .iter()
            .filter_map(|m| m.as_ref().ok().cloned())
            .collect();
        let mut runs =
            synthesize_batch(&ok, &housing, &cfg, &schedule, Rendered::Lean)?.into_iter();
        Ok(models
            .into_iter()
            .map(|m| {
                m?;
                let s = runs.next().ok_or_else(|| Error::InvalidArgument {
                    name: "levels_mm".into(),
                    value: format!("{levels_mm:?}"),
                    allowed: "one synthesis per model".into(),
                })??;
                Ok((s.recording, s.truth))
            })
            .collect())
    }

    /// The synthesis request and torque schedule of draw `draw`'s signature for `key`, `extra_s`
    /// longer in its last phase.
    fn signature_run(
        &self,
        key: &LibraryKey,
        draw: &Draw,
        extra_s: f64,
    ) -> (SynthConfig, TorqueSchedule) {
        let mut schedule = key.schedule();
        let mut duration_s = 0.0;
        if let TorqueSchedule::Cycle { phases, .. } = &mut schedule {
            let n = phases.len();
            for (i, p) in phases.iter_mut().enumerate() {
                // The state at a reversal depends on how long the phase before it ran (impact
                // regimes at large backlash are history-sensitive): each draw varies it.
                if i + 1 < n {
                    p.duration_s += draw.phase_extra_s[i % draw.phase_extra_s.len()];
                } else {
                    p.duration_s += extra_s;
                }
                duration_s += p.duration_s;
            }
        }
        let cfg = SynthConfig {
            speed_rpm: key.speed_rpm,
            torque_nm: key.segments[0].torque_nm,
            duration_s,
            seed: draw.synth_seed,
            sample_rate_hz: key.sample_rate_hz,
            noise_scale: draw.noise_factor,
            ..SynthConfig::default()
        };
        (cfg, schedule)
    }
}

/// One segment of a signature.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SignatureSegment {
    /// Regime found in the signature recording.
    pub regime: Regime,
    /// Feature vector of the window (empty if the segment did not match the key's or failed).
    pub features: FeatureVector,
    /// Share of the phase's time with the teeth apart inside the backlash (model truth).
    pub separated_fraction: f64,
    /// Share of the phase's time on the back flank (model truth).
    pub back_flank_fraction: f64,
    /// ln of each accelerometer's AC RMS over the window, in its unit (for the fit check's
    /// level test; the compared features are transfer-invariant and cannot see levels).
    #[serde(default)]
    pub levels_ln: BTreeMap<String, f64>,
}

/// One signature: a wear level × a draw.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Signature {
    /// Index into the grid.
    pub grid_index: usize,
    /// Total backlash, mm.
    pub backlash_mm: f64,
    /// Class of the backlash.
    pub class: WearClass,
    /// Draw index.
    pub realization: usize,
    /// One entry per segment of the key.
    pub segments: Vec<SignatureSegment>,
}

/// The signature of wear level `b` (grid index `grid_index`) and draw `draw` from its synthesized
/// run: the run measured by the bench recording's code.
fn make_signature(
    ctx: &LibraryContext,
    key: &LibraryKey,
    (grid_index, b): (usize, f64),
    draw: &Draw,
    run: Result<(Recording, crate::bench::GroundTruth)>,
) -> Result<Signature> {
    let wrap = |e: Error| {
        Error::Diagnose(DiagnoseError::Signature {
            backlash_mm: b,
            realization: draw.index,
            source: Box::new(e),
        })
    };
    let (rec, truth) = run.map_err(wrap)?;
    let measured = measure(&rec, &ctx.feature_options(), &ctx.config).map_err(wrap)?;
    let matched = measured.segments.len() == key.segments.len()
        && measured
            .segments
            .iter()
            .zip(&key.segments)
            .all(|(m, k)| m.regime == k.regime);
    let segments = key
        .segments
        .iter()
        .enumerate()
        .map(|(i, k)| {
            let phase = truth.phases.get(i);
            let (features, levels_ln) = if matched {
                let m = &measured.segments[i];
                let levels = m
                    .rms
                    .iter()
                    .filter(|(_, r)| **r > 0.0)
                    .map(|(c, r)| (c.clone(), r.ln()))
                    .collect();
                (m.features.clone(), levels)
            } else {
                (FeatureVector::new(), BTreeMap::new())
            };
            SignatureSegment {
                regime: k.regime,
                features,
                separated_fraction: phase.map_or(0.0, |p| p.separated_fraction),
                back_flank_fraction: phase.map_or(0.0, |p| p.back_flank_fraction),
                levels_ln,
            }
        })
        .collect();
    Ok(Signature {
        grid_index,
        backlash_mm: b,
        class: ctx.wear.classify(b),
        realization: draw.index,
        segments,
    })
}

/// Builds the library for `key` (parallel over wear levels × draws), reporting each signature to
/// `progress`.
///
/// # Errors
/// [`DiagnoseError::Signature`] naming the first signature that failed.
pub fn build(ctx: &LibraryContext, key: &LibraryKey, progress: &Progress) -> Result<Library> {
    let started = std::time::Instant::now();
    let cfg = &ctx.config;
    let draws: Vec<Draw> = (0..cfg.realizations)
        .map(|r| {
            let d = match &ctx.axle {
                Some(axle) => Draw::for_axle(cfg, &ctx.housing, axle, r),
                None => Draw::new(cfg, &ctx.housing, r),
            };
            if key.baseline_reference_mm.is_some() {
                d.recorded_again(cfg)
            } else {
                d
            }
        })
        .collect();
    let levels = key.levels_mm(cfg);
    // A job is up to LANES wear levels of one draw, integrated in lock-step (they share the
    // draw's housing, noise and phase timing); the jobs run in parallel.
    let n_levels = levels.len();
    let jobs: Vec<(usize, std::ops::Range<usize>)> = (0..draws.len())
        .flat_map(|r| {
            (0..n_levels)
                .step_by(LANES)
                .map(move |g| (r, g..(g + LANES).min(n_levels)))
        })
        .collect();
    progress.emit(ProgressEvent::Start {
        what: "signatures",
        total: (levels.len() * draws.len()) as u64,
    });
    let groups = jobs
        .par_iter()
        .map(|(r, gs)| {
            let draw = &draws[*r];
            let runs = ctx.synthesize_levels(key, &levels[gs.clone()], draw)?;
            gs.clone()
                .zip(runs)
                .map(|(g, run)| {
                    let s = make_signature(ctx, key, (g, levels[g]), draw, run);
                    progress.emit(ProgressEvent::Advance);
                    s
                })
                .collect::<Result<Vec<_>>>()
        })
        .collect::<Result<Vec<_>>>()?;
    // In the order of the grid, draw by draw within each level (as the library always lists them).
    let mut signatures: Vec<Signature> = groups.into_iter().flatten().collect();
    signatures.sort_by_key(|s| (s.grid_index, s.realization));
    progress.emit(ProgressEvent::Finish);
    Ok(Library {
        key: key.clone(),
        grid_backlash_mm: levels,
        draws,
        signatures,
        build_s: started.elapsed().as_secs_f64(),
    })
}
