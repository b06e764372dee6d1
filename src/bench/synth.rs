//! Bench-like recordings from the gear model: the dynamic mesh force through housing transfer
//! modes to accelerometers and microphones, torque sensors, a TTL tachometer, sensor noise, and
//! the DAQ's anti-alias + decimate chain — an 11-channel [`Recording`] in the paper bench layout
//! ([`ChannelMap::paper_bench`]) with its [`GroundTruth`].
//!
//! # Signal chain (every step of the model, 5 µs by default)
//!
//! | channel | signal at the model rate | source of the numbers |
//! |---|---|---|
//! | `acc_*` | Σ_r φ_sr · H_r(τ_b (F − F̄)), τ_b the bearing transmissibility, H_r = s²/(m_r(s² + 2ζ_rω_r s + ω_r²)) | `models/housing-9x43.toml` `[[mode]]`, `[[accelerometer]]` |
//! | `mic_*` | g · v(t − r/c), v = Σ_r ψ_mr · s/(m_r(…)) (F − F̄), c = 343 m/s | `[[microphone]]` |
//! | `torque_in` | LP₂(Tp(t)(1 + β sin 2Ωp t) + κ (F − F̄) λp) | `[torque_input]` |
//! | `torque_out_*` | LP₂(Tg(t)/2 + κ (F − F̄) λg / 2) | `[torque_output]` |
//! | `tacho` | 0/5 V pulses at `pulses_per_rev` per revolution of Ωp t + the pinion's vibration in θp, edge jitter | `[tacho]` |
//!
//! F is the mesh force, F̄ = Fm_eff(t) = me(λp Tp/Jp + λg Tg/Jg) its quasi-static part (Tp/λp for the
//! balanced load). Modes and the torque low-pass are biquads discretized by the bilinear transform
//! pre-warped at their characteristic frequency; the tacho is rendered as the box average of the
//! ideal pulse train over each step (so sub-step edge times survive). Every channel then goes
//! through [`AntiAliasFir`] and 50:1 decimation, streamed (nothing is kept at the model rate), and
//! white sensor noise is added at the output rate (white noise after the DAQ filter). A
//! [`Rendered::Lean`] synthesis decimates its accelerometers and input torque through the
//! cheaper [`TwoStageFir`] (gain within 1e-7 of the single stage in the kept band); its tacho,
//! and every channel of [`Rendered::All`], take the single stage.
//!
//! # Speed drift
//! A slow sinusoidal drift n(t) = n₀(1 + A sin(2πt/P + φ)) is a time warp: the model runs at the
//! constant nominal speed in model time τ, and the bench sample at time t reads the model at
//! τ(t) = ∫₀ᵗ (1 + A sin(2πu/P + φ)) du (linear interpolation between model steps). Kinematics —
//! shaft angle, mesh phase, tacho — follow the drifting speed exactly; the mesh dynamics are those of
//! the nominal speed (a ±1 % drift moves the mesh resonance relative to the orders by ±1 %, which the
//! warp also does, while the housing modes stay fixed in bench time as they should).

use std::cell::Cell;
use std::collections::VecDeque;
use std::f64::consts::PI;
use std::path::PathBuf;
use std::rc::Rc;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use crate::bench::chain::{CH_ACC, CH_MIC, CH_TACHO, CH_TORQUE, Chain, N_CH, Quantities};
use crate::bench::housing::{Housing, SPEED_OF_SOUND_M_S};
use crate::bench::spool::Spool;
use crate::bench::tacho::TachoRenderer;
use crate::dsp::filter::{
    CascadeDecimator, Decimator, DelayLine, StreamDecimator, butterworth_lowpass, mode_filter,
};
use crate::dsp::resample::{AntiAliasFir, TwoStageFir};
use crate::error::Result;
use crate::error::check_range;
use crate::ingest::{
    Channel, ChannelKind, ChannelMap, ChannelSpec, LayoutSource, Recording, Shaft,
};
use crate::model::batch;
use crate::model::mesh::Excitation;
use crate::model::params::Integrator;
use crate::model::params::{GearModel, ShaftTerms};
use crate::model::schedule::{
    CALIBRATION_FIXED_S, CycleKind, OperatingPoint, PhaseKind, RUNUP_HOLD_S, RUNUP_MIN_RAMP_S,
    SpeedProfile, TorqueSchedule,
};
use crate::model::simulate::{PairSystem, run_unchecked};
use crate::model::wear::WearLevel;
use nalgebra::Vector4;

/// Output sample rate of the paper's bench, Hz (paper §7: 4 kHz sampling).
pub const BENCH_RATE_HZ: f64 = 4000.0;

/// Slow sinusoidal speed drift n(t) = n₀ (1 + A sin(2πt/P + φ)), φ drawn from the seed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SpeedDrift {
    /// Amplitude A, % of the nominal speed (0 = no drift).
    pub amplitude_percent: f64,
    /// Period P, s.
    pub period_s: f64,
}

impl Default for SpeedDrift {
    fn default() -> Self {
        SpeedDrift {
            amplitude_percent: 0.0,
            period_s: 4.0,
        }
    }
}

/// What to synthesize.
///
/// | field | default | purpose | range |
/// |---|---|---|---|
/// | `speed_rpm` | 2304 | nominal pinion speed | (0, 20000] rpm |
/// | `torque_nm` | 153 | drive input torque (coast −0.4×, float 0) | ≤ 1e5 N·m |
/// | `cycle` | drive-coast-float | test cycle | |
/// | `duration_s` | 10 | recording length | 0.05–3600 s |
/// | `seed` | 7 | every random draw (noise, jitter, drift phase) | |
/// | `sample_rate_hz` | 4000 | output rate; model rate / output rate must be an integer | |
/// | `drift` | none | slow speed drift | A 0–10 % |
/// | `noise_scale` | 1 | factor on every sensor noise level | 0–100 |
/// | `torque_ripple_beta` | housing `[bench]` (0.01) | 2× input torque ripple in the model | 0–0.5 |
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SynthConfig {
    /// Nominal pinion speed, rpm.
    pub speed_rpm: f64,
    /// Drive input torque, N·m.
    pub torque_nm: f64,
    /// Test cycle.
    pub cycle: CycleKind,
    /// Recording length, s.
    pub duration_s: f64,
    /// Seed of the ChaCha8 generator.
    pub seed: u64,
    /// Output sample rate, Hz.
    pub sample_rate_hz: f64,
    /// Speed drift.
    pub drift: SpeedDrift,
    /// Factor on every sensor noise level, dimensionless.
    pub noise_scale: f64,
    /// Input torque ripple β at 2× shaft speed, seen by the input torque sensor (not fed into the
    /// model, whose rigid-body rotation has no motor inertia); `None` = the housing's bench value.
    pub torque_ripple_beta: Option<f64>,
    /// Pinion speed over time in place of `speed_rpm` (`None`: the cycle's own profile — the
    /// run-up and calibration cycles sweep the speed — or `speed_rpm` throughout).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_profile: Option<SpeedProfile>,
}

impl SynthConfig {
    /// The speed profile the synthesis follows: the explicit one, else the cycle's.
    pub fn effective_speed_profile(&self) -> Option<SpeedProfile> {
        self.speed_profile
            .clone()
            .or_else(|| self.cycle.speed_profile(self.speed_rpm, self.duration_s))
    }
}

impl Default for SynthConfig {
    fn default() -> Self {
        SynthConfig {
            speed_rpm: 2304.0,
            torque_nm: 153.0,
            cycle: CycleKind::DriveCoastFloat,
            duration_s: 10.0,
            seed: 7,
            sample_rate_hz: BENCH_RATE_HZ,
            drift: SpeedDrift::default(),
            noise_scale: 1.0,
            torque_ripple_beta: None,
            speed_profile: None,
        }
    }
}

/// One phase of the cycle as it appears in the recording.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PhaseTruth {
    /// Kind of phase.
    pub kind: PhaseKind,
    /// Start, s.
    pub start_s: f64,
    /// End, s.
    pub end_s: f64,
    /// Commanded input torque, N·m.
    pub torque_in_nm: f64,
    /// Commanded torque per half-shaft, N·m.
    pub torque_out_each_nm: f64,
    /// Fraction of the phase's samples with the teeth separated inside the backlash.
    pub separated_fraction: f64,
    /// Fraction of the phase's samples on the back (coast) flank.
    pub back_flank_fraction: f64,
}

/// Per-channel scaling as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChannelTruth {
    /// Channel name.
    pub name: String,
    /// Physical unit.
    pub unit: String,
    /// Raw units per physical unit.
    pub sensitivity: f64,
    /// Raw units at digital full scale.
    pub full_scale: f64,
    /// Largest |sample| before quantization, physical unit.
    pub peak: f64,
    /// RMS about the mean, physical unit.
    pub rms: f64,
}

/// Everything that made a synthesized recording: parameters, the worn model, the seed.
#[derive(Debug, Clone, Serialize)]
pub struct GroundTruth {
    /// Tool version that wrote it.
    pub axlediag_version: String,
    /// The request.
    pub config: SynthConfig,
    /// Wear level applied, if it came from a wear model.
    pub wear: Option<WearLevel>,
    /// Wear class label (from the wear level; absent without one).
    pub wear_class: Option<String>,
    /// Total backlash of the run, mm.
    pub backlash_mm: f64,
    /// Input torque ripple β used, dimensionless.
    pub torque_ripple_beta: f64,
    /// Drift phase φ, rad.
    pub drift_phase_rad: f64,
    /// Nominal mesh frequency Z1·n/60, Hz.
    pub mesh_hz: f64,
    /// Ring-gear torque per input torque (model load), dimensionless.
    pub load_ratio: f64,
    /// Phases with their contact statistics.
    pub phases: Vec<PhaseTruth>,
    /// Channel scaling.
    pub channels: Vec<ChannelTruth>,
    /// The model as run (wear applied), SI.
    pub model: GearModel,
    /// The housing and sensor model.
    pub housing: Housing,
    /// Wall-clock time of the synthesis, s (not part of the reproducible content).
    #[serde(skip)]
    pub elapsed_s: f64,
}

/// A synthesized recording and its ground truth.
#[derive(Debug, Clone)]
pub struct Synthesis {
    /// The 11-channel recording, physical units.
    pub recording: Recording,
    /// Its ground truth.
    pub truth: GroundTruth,
}

/// Rounds up to 1, 2 or 5 × 10^k.
fn nice_ceil(x: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return 1.0;
    }
    let e = x.log10().floor();
    let base = 10f64.powf(e);
    for m in [1.0, 2.0, 5.0, 10.0] {
        if m * base >= x * (1.0 - 1e-12) {
            return m * base;
        }
    }
    10.0 * base
}

fn phase_list(schedule: &TorqueSchedule, duration_s: f64) -> Vec<(PhaseKind, f64, f64, f64)> {
    match schedule {
        TorqueSchedule::Constant(tq) => vec![(schedule.phase_at(0.0), 0.0, duration_s, *tq)],
        TorqueSchedule::Cycle { phases, .. } => {
            let mut t = 0.0;
            let n = phases.len();
            phases
                .iter()
                .enumerate()
                .map(|(i, p)| {
                    let end = if i + 1 == n {
                        duration_s
                    } else {
                        t + p.duration_s
                    };
                    let r = (p.kind, t, end, p.torque_nm);
                    t += p.duration_s;
                    r
                })
                .collect()
        }
    }
}

/// Synthesizes a bench recording of `model` (wear already applied, see [`WearLevel::apply`])
/// through `housing`; `wear` is recorded in the ground truth.
///
/// # Errors
/// [`Error::InvalidArgument`] for a configuration out of range; [`ModelError::Diverged`] and the
/// model's own errors. The model step is shortened where it does not divide the output period
/// (see [`output_factor`]).
pub fn synthesize(
    model: &GearModel,
    housing: &Housing,
    wear: Option<&WearLevel>,
    cfg: &SynthConfig,
) -> Result<Synthesis> {
    let schedule = TorqueSchedule::named(cfg.cycle, cfg.torque_nm, cfg.duration_s);
    synthesize_schedule(model, housing, wear, cfg, &schedule, Rendered::All)
}

/// Which channels a synthesis renders.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rendered {
    /// All 11 channels.
    All,
    /// Accelerometers, input torque and tacho only; the microphones and output torques are zero.
    /// For signatures, whose features read only those channels (about 0.6 × the cost of `All`).
    Lean,
}

/// Decimation factor from the model step to the output rate, and the step that makes it exact:
/// the model's own step when it divides the output period (5 µs into 250 µs at 4 kHz), else the
/// largest step below it that does (5 µs at 25.6 kHz: 8 steps of 4.883 µs per sample). A shorter
/// step only makes the RK4 solution more accurate, so every sample rate a bench uses (10, 12.8,
/// 25.6, 48, 51.2 kHz) gets signatures at its own rate, with no resampling of the output.
pub fn output_factor(step_s: f64, sample_rate_hz: f64) -> (usize, f64) {
    let ratio = 1.0 / (step_s * sample_rate_hz);
    let nearest = ratio.round();
    if nearest >= 2.0 && (ratio - nearest).abs() < 1e-6 * nearest {
        return (nearest as usize, step_s);
    }
    let factor = (ratio.ceil() as usize).max(2);
    (factor, 1.0 / (factor as f64 * sample_rate_hz))
}

/// As [`synthesize`], with an explicit input-torque schedule in place of `cfg.cycle` and
/// `cfg.torque_nm` (e.g. a recording's own drive/coast/float sequence, for its signatures), and
/// a choice of the channels rendered.
///
/// # Errors
/// As [`synthesize`].
pub fn synthesize_schedule(
    model: &GearModel,
    housing: &Housing,
    wear: Option<&WearLevel>,
    cfg: &SynthConfig,
    schedule: &TorqueSchedule,
    rendered: Rendered,
) -> Result<Synthesis> {
    synthesize_into(model, housing, wear, cfg, (schedule, rendered), None)
}

/// As [`synthesize`], written to the WAV file `path` in `format` as it is synthesized: memory
/// does not grow with the duration (the channels go through a raw spool `<path>.spool` beside
/// it, removed afterwards). The file is the one [`crate::ingest::write_wav`] writes of
/// [`synthesize`]'s recording, bit for bit; the returned recording has the channels' specs and
/// no samples.
///
/// # Errors
/// As [`synthesize`]; the writer's and the spool's I/O errors, naming the file.
pub fn synthesize_wav(
    model: &GearModel,
    housing: &Housing,
    wear: Option<&WearLevel>,
    cfg: &SynthConfig,
    path: &std::path::Path,
    format: crate::ingest::WavSampleFormat,
) -> Result<Synthesis> {
    let schedule = TorqueSchedule::named(cfg.cycle, cfg.torque_nm, cfg.duration_s);
    synthesize_into(
        model,
        housing,
        wear,
        cfg,
        (&schedule, Rendered::All),
        Some((path, format)),
    )
}

/// The synthesis, in memory (`wav` = `None`) or streamed to a WAV file.
fn synthesize_into(
    model: &GearModel,
    housing: &Housing,
    wear: Option<&WearLevel>,
    cfg: &SynthConfig,
    (schedule, rendered): (&TorqueSchedule, Rendered),
    wav: Option<(&std::path::Path, crate::ingest::WavSampleFormat)>,
) -> Result<Synthesis> {
    let started = std::time::Instant::now();
    let plan = Plan::new(housing, cfg, schedule, rendered)?;
    let mut render = Render::new(&plan, model, wav)?;
    let (model, op) = (render.model.clone(), plan.op.clone());
    run_unchecked(&model, &op, render.tau_end, |sys, tk, y, exc| {
        render.observe(sys, tk, y, exc);
    })?;
    render.finish(wear, started)
}

/// As [`synthesize_schedule`] for several models at once (e.g. the wear levels of one nuisance
/// draw of a signature library: one housing, one request, one schedule), in memory: the models
/// are integrated in lock-step, [`batch::LANES`] at a time ([`batch::run_batch_with`]), each
/// through its own sensor chain. Each entry is what [`synthesize_schedule`] returns for that model,
/// bit for bit (the batched integrator keeps the scalar one's operations): a model that diverges
/// gets its own error and the others go on. Models not on RK4 are synthesized one by one.
///
/// # Errors
/// [`Error::InvalidArgument`](crate::error::Error::InvalidArgument) for a request out of range
/// (the outer `Result`, as [`synthesize`]); a model's own failure is its entry.
pub fn synthesize_batch(
    models: &[GearModel],
    housing: &Housing,
    cfg: &SynthConfig,
    schedule: &TorqueSchedule,
    rendered: Rendered,
) -> Result<Vec<Result<Synthesis>>> {
    let started = std::time::Instant::now();
    let plan = Plan::new(housing, cfg, schedule, rendered)?;
    let mut renders: Vec<Result<Render>> =
        models.iter().map(|m| Render::new(&plan, m, None)).collect();
    let lanes: Vec<usize> = (0..models.len())
        .filter(|&i| {
            renders[i]
                .as_ref()
                .is_ok_and(|r| r.model.integrator() == Integrator::Rk4)
        })
        .collect();
    let mut done: Vec<Option<Result<()>>> = (0..models.len()).map(|_| None).collect();
    if let Some(&first) = lanes.first() {
        let tau_end = renders[first].as_ref().map_or(0.0, |r| r.tau_end);
        let batch_models: Vec<GearModel> = lanes
            .iter()
            .filter_map(|&i| renders[i].as_ref().ok().map(|r| r.model.clone()))
            .collect();
        let mut lane_renders: Vec<&mut Render> = renders
            .iter_mut()
            .enumerate()
            .filter(|(i, _)| lanes.contains(i))
            .filter_map(|(_, r)| r.as_mut().ok())
            .collect();
        let results =
            batch::run_batch_unchecked(&batch_models, &plan.op, tau_end, |d, sys, t, y, exc| {
                lane_renders[d].observe(sys, t, y, exc);
            })?;
        for (&i, r) in lanes.iter().zip(results) {
            done[i] = Some(r);
        }
    }
    Ok(renders
        .into_iter()
        .zip(done)
        .map(|(render, ran)| {
            let mut render = render?;
            match ran {
                Some(r) => r?,
                None => {
                    let (model, op) = (render.model.clone(), plan.op.clone());
                    run_unchecked(&model, &op, render.tau_end, |sys, tk, y, exc| {
                        render.observe(sys, tk, y, exc);
                    })?;
                }
            }
            render.finish(None, started)
        })
        .collect())
}

/// What every run of one synthesis request shares: the checked request, the operating point
/// and the cycle's phases.
struct Plan<'a> {
    housing: &'a Housing,
    cfg: &'a SynthConfig,
    rendered: Rendered,
    /// Input torque ripple β seen by the torque sensor.
    beta: f64,
    op: OperatingPoint,
    schedule: &'a TorqueSchedule,
    phases: Vec<(PhaseKind, f64, f64, f64)>,
    n_out_frames: usize,
    /// The last instant's time-only terms (model time bits, θp of the profile, sin 2θp).
    instant: Cell<(u64, f64, f64)>,
}

impl<'a> Plan<'a> {
    fn new(
        housing: &'a Housing,
        cfg: &'a SynthConfig,
        schedule: &'a TorqueSchedule,
        rendered: Rendered,
    ) -> Result<Plan<'a>> {
        check_range("duration_s", cfg.duration_s, 0.05, 3600.0, "s")?;
        check_range("noise_scale", cfg.noise_scale, 0.0, 100.0, "")?;
        check_range(
            "drift.amplitude_percent",
            cfg.drift.amplitude_percent,
            0.0,
            10.0,
            "%",
        )?;
        check_range("drift.period_s", cfg.drift.period_s, 0.1, 1e4, "s")?;
        check_range("sample_rate_hz", cfg.sample_rate_hz, 100.0, 1e5, "Hz")?;
        let beta = cfg.torque_ripple_beta.unwrap_or(housing.torque_ripple_beta);
        check_range("torque_ripple_beta", beta, 0.0, 0.5, "")?;
        if cfg.cycle.varies_speed() && cfg.speed_profile.is_none() {
            let min = match cfg.cycle {
                CycleKind::Calibration => CALIBRATION_FIXED_S,
                _ => 2.0 * RUNUP_HOLD_S,
            } + RUNUP_MIN_RAMP_S;
            check_range("duration_s", cfg.duration_s, min, 3600.0, "s")?;
        }
        let op = OperatingPoint::new(cfg.speed_rpm, schedule.clone())?
            .with_speed_profile(cfg.effective_speed_profile());
        Ok(Plan {
            housing,
            cfg,
            rendered,
            beta,
            op,
            schedule,
            phases: phase_list(schedule, cfg.duration_s),
            n_out_frames: (cfg.duration_s * cfg.sample_rate_hz).round() as usize,
            instant: Cell::new((f64::NAN.to_bits(), 0.0, 0.0)),
        })
    }

    /// The time-only terms at model time `tk`: remembered from the last call at the same
    /// instant, else computed by `terms`. Every run of the plan shares the time axis and the
    /// speed profile, so the value does not depend on which run asks.
    #[inline]
    fn at_instant(&self, tk: f64, terms: impl FnOnce() -> (f64, f64)) -> (f64, f64) {
        let (bits, a, b) = self.instant.get();
        if bits == tk.to_bits() {
            return (a, b);
        }
        let (a, b) = terms();
        self.instant.set((tk.to_bits(), a, b));
        (a, b)
    }
}

/// One model's run through the virtual bench: its model at the output-dividing step, its
/// sensor chain and generators, fed every model step by [`Render::observe`].
struct Render<'a> {
    plan: &'a Plan<'a>,
    /// The model as run (step dividing the output period, no ripple in the dynamics).
    model: GearModel,
    /// Model time the run must reach, s.
    tau_end: f64,
    chain: Chain<'a>,
    spool: Option<Spool>,
    rng_noise: ChaCha8Rng,
    noise_rms: [f64; N_CH],
    drift_phi: f64,
    tg_ratio: f64,
    /// Rigid-body start angle and mean speed of the model's free rotation (first step).
    rigid: Option<(f64, f64)>,
    steps: usize,
    spool_failure: Option<crate::error::Error>,
    /// The WAV file a streamed run writes, and its sample format.
    wav: Option<(&'a std::path::Path, crate::ingest::WavSampleFormat)>,
    /// Nominal pinion speed Ωp, rad/s.
    omega_p: f64,
    /// Whether the speed follows a profile.
    swept: bool,
    /// The model's equivalent mass mₑ, kg.
    me_kg: f64,
    /// Steps observed and not yet through the chain: (model time, what the sensors read).
    pending: Vec<(f64, Quantities)>,
}

impl<'a> Render<'a> {
    fn new(
        plan: &'a Plan<'a>,
        model: &GearModel,
        wav: Option<(&'a std::path::Path, crate::ingest::WavSampleFormat)>,
    ) -> Result<Render<'a>> {
        let (housing, cfg, schedule) = (plan.housing, plan.cfg, plan.schedule);
        let (factor, h) = output_factor(model.step_s(), cfg.sample_rate_hz);
        // The ripple is measured, not fed into Eq. 4: the model has no drive-motor inertia, so a 2×
        // torque ripple would swing its free rigid-body rotation by ~7 % of the speed per 1 % of
        // ripple (effective inertia ≈ 1e-3 kg·m² at the pinion), which a speed-controlled bench
        // (motor inertia 0.1–1 kg·m²) does not do.
        let model = model.with_dynamics(
            *model.stiffness(),
            *model.damping(),
            ShaftTerms {
                torque_ripple_beta: 0.0,
                ..*model.shaft_terms()
            },
            h,
        )?;
        let n_out_frames = plan.n_out_frames;
        let n_bench = n_out_frames * factor;
        let fir = AntiAliasFir::for_factor(factor);
        let taps: Rc<[f64]> = fir.taps.as_slice().into();
        // Lean renders go through the two-stage filter; `All` stays on the single stage bit for bit.
        let cascade = match plan.rendered {
            Rendered::Lean => TwoStageFir::for_factor(factor),
            Rendered::All => None,
        };
        let mut rng_drift = ChaCha8Rng::seed_from_u64(cfg.seed);
        rng_drift.set_stream(1);
        let mut rng_tacho = ChaCha8Rng::seed_from_u64(cfg.seed);
        rng_tacho.set_stream(2);
        let mut rng_noise = ChaCha8Rng::seed_from_u64(cfg.seed);
        rng_noise.set_stream(3);
        let drift_phi = rng_drift.random::<f64>() * 2.0 * PI;
        let tacho_phase0 = rng_drift.random::<f64>();

        let tp0 = schedule.torque_nm(0.0);
        let tg_ratio = match model.load_mode() {
            crate::model::params::LoadMode::Balanced => model.lambda_g_m() / model.lambda_p_m(),
            crate::model::params::LoadMode::Fixed => f64::NAN,
        };
        let tg0 = if tg_ratio.is_finite() {
            tp0 * tg_ratio
        } else {
            model.load_torque_nm()
        };
        let ti = &housing.torque_input;
        let to = &housing.torque_output;
        let t = &housing.tacho;
        // Sensor noise at the output rate.
        let mut noise_rms = [0.0; N_CH];
        for (i, a) in housing.accelerometers.iter().enumerate() {
            noise_rms[CH_ACC + i] = a.noise_rms;
        }
        noise_rms[CH_TORQUE] = ti.noise_rms;
        noise_rms[CH_TORQUE + 1] = to.noise_rms;
        noise_rms[CH_TORQUE + 2] = to.noise_rms;
        for (i, m) in housing.microphones.iter().enumerate() {
            noise_rms[CH_MIC + i] = m.noise_rms;
        }
        noise_rms[CH_TACHO] = t.noise_rms_v;
        let bench = ChannelMap::paper_bench();
        // Streamed: the channels' outputs are spooled as they come (the decimators keep a chunk).
        let spool = match wav {
            Some((path, _)) => Some(Spool::create(
                &spool_path(path),
                bench.channels.iter().map(|c| c.name.clone()).collect(),
                n_out_frames,
                &noise_rms.map(|r| r * cfg.noise_scale),
                rng_noise.clone(),
            )?),
            None => None,
        };
        let dec_capacity = if spool.is_some() {
            SPOOL_CHUNK_STEPS
        } else {
            n_out_frames + 1
        };
        let chain = Chain {
            housing,
            h,
            lambda_p: model.lambda_p_m(),
            lambda_g: model.lambda_g_m(),
            modes: housing
                .modes
                .iter()
                .map(|m| mode_filter(m.frequency_hz, m.damping_ratio, m.modal_mass_kg, h))
                .collect(),
            torque_lp: [
                butterworth_lowpass(ti.bandwidth_hz, h, tp0),
                butterworth_lowpass(to.bandwidth_hz, h, 0.5 * tg0),
                butterworth_lowpass(to.bandwidth_hz, h, 0.5 * tg0),
            ],
            mic_delay: housing
                .microphones
                .iter()
                .map(|m| DelayLine::new(m.distance_m / SPEED_OF_SOUND_M_S / h))
                .collect(),
            tacho: TachoRenderer::new(t, h, tacho_phase0, rng_tacho),
            dec: (0..N_CH)
                .map(|ch| match &cascade {
                    // The tacho stays on the single stage in both modes (its edges are read to
                    // sub-sample precision, and it must not depend on the channel set).
                    Some(c) if ch != CH_TACHO => {
                        Decimator::Cascade(Box::new(CascadeDecimator::new(c, dec_capacity)))
                    }
                    _ => {
                        let mut d = StreamDecimator::new(taps.clone(), fir.factor, 0, dec_capacity);
                        if ch == CH_TACHO {
                            // The low half of the pulse train is exactly 0 V: skip its zero chunks.
                            d.nonzero = Some(VecDeque::new());
                        }
                        Decimator::Single(d)
                    }
                })
                .collect(),
            phase_bounds: plan.phases.iter().map(|p| (p.1, p.2)).collect(),
            contacts: vec![(0, 0, 0); plan.phases.len()],
            n_out: n_bench,
            next_j: 0,
            drift_a: cfg.drift.amplitude_percent / 100.0,
            drift_w: 2.0 * PI / cfg.drift.period_s,
            drift_phi,
            prev: None,
            acc_r: vec![0.0; housing.modes.len()],
            vel_r: vec![0.0; housing.modes.len()],
            lean: plan.rendered == Rendered::Lean,
        };
        let me_kg = model.equivalent_mass_kg();
        // `cfg.duration_s` is checked (≤ 3600 s); the model runs a few steps past it.
        let tau_end = chain.tau(n_bench.saturating_sub(1) as f64 * h) + 3.0 * h;
        Ok(Render {
            plan,
            model,
            tau_end,
            chain,
            spool,
            rng_noise,
            noise_rms,
            drift_phi,
            tg_ratio,
            rigid: None,
            steps: 0,
            spool_failure: None,
            wav,
            omega_p: plan.op.pinion_rad_s(),
            swept: plan.op.speed_profile.is_some(),
            me_kg,
            pending: Vec::with_capacity(RENDER_CHUNK_STEPS),
        })
    }

    /// One model step: what the sensors read of it, into the chain (and the spool).
    #[inline]
    fn observe(&mut self, sys: &PairSystem, tk: f64, y: &Vector4<f64>, exc: &Excitation) {
        let model = &self.model;
        // The bench motor holds the pinion speed; the model's free rigid-body rotation keeps the
        // mean speed its initial state gives (Jp θ̇p/λp + Jg θ̇g/λg is conserved under a balanced
        // load), which differs from Ωp by ~Jg ė(0)/λg² / (Jp/λp + Jg λp/λg²). The tacho reads the
        // nominal rotation Ωp τ plus the pinion's vibration about the rigid-body rotation.
        let (lp, lg) = (model.lambda_p_m(), model.lambda_g_m());
        let (jp, jg) = (model.j_p_kg_m2(), model.j_g_kg_m2());
        let (omega_p, wp2) = (self.omega_p, 2.0 * self.omega_p);
        let swept = self.swept;
        let beta = self.plan.beta;
        let (x, xd) = sys.relative(y, exc);
        let f = sys.mesh.force_n(x, xd, exc);
        let (th0, w_mean) = *self.rigid.get_or_insert_with(|| {
            let c = jp * y[1] / lp + jg * y[3] / lg;
            (y[0], c / (jp / lp + jg * lp / (lg * lg)))
        });
        // The profile's angle and the ripple's phase term depend on the time only: once per
        // instant for every run of the plan (runs in lock-step observe one instant in turn).
        let (theta_p, ripple_sin) = self.plan.at_instant(tk, || {
            if swept {
                let theta_p = sys.mesh.pinion_angle_rad(tk);
                (theta_p, (2.0 * theta_p).sin())
            } else {
                (0.0, (wp2 * tk).sin())
            }
        });
        let q = Quantities {
            // mean_mesh_force_n with the equivalent mass computed once per run (same value).
            f_dyn_n: f - self.me_kg * (lp * exc.tp_nm / jp + lg * exc.tg_nm / jg),
            tp_nm: exc.tp_nm * (1.0 + beta * ripple_sin),
            tg_nm: exc.tg_nm,
            theta_rel_rad: if swept {
                y[0] - th0 - w_mean * tk + theta_p
            } else {
                y[0] - th0 - (w_mean - omega_p) * tk
            },
            contact: f64::from(sys.mesh.contact(x).code()),
        };
        self.pending.push((tk, q));
        if self.pending.len() == RENDER_CHUNK_STEPS {
            self.render_pending();
        }
    }

    /// The steps observed since the last call, through the sensor chain (and the spool). A
    /// chunk at a time, so that one chain's filters and buffers stay in cache while several
    /// runs are observed step by step in lock-step.
    fn render_pending(&mut self) {
        for &(tk, q) in &self.pending {
            self.chain.on_model(tk, q);
            self.steps += 1;
            if self.steps % SPOOL_CHUNK_STEPS == 0
                && self.spool_failure.is_none()
                && let Some(sp) = &mut self.spool
            {
                for (d, p) in self.chain.dec.iter_mut().zip(&mut sp.pending) {
                    d.drain_out(p);
                }
                if let Err(e) = sp.flush(false) {
                    self.spool_failure = Some(e);
                }
            }
        }
        self.pending.clear();
    }

    /// The run's recording and ground truth (`format`: the WAV written from the spool).
    #[allow(clippy::too_many_lines)]
    fn finish(
        mut self,
        wear: Option<&WearLevel>,
        started: std::time::Instant,
    ) -> Result<Synthesis> {
        self.render_pending();
        if let Some(e) = self.spool_failure.take() {
            return Err(e);
        }
        let (housing, cfg) = (self.plan.housing, self.plan.cfg);
        let n_out_frames = self.plan.n_out_frames;
        let mut chain = self.chain;
        // Flush the tacho's last rendered samples.
        while chain.tacho.rendered() < chain.next_j {
            let v = chain.tacho.render_next();
            chain.dec[CH_TACHO].push(v);
        }
        let contacts = chain.contacts.clone();
        let mut data: Vec<Vec<f64>>;
        let peaks: Vec<f64>;
        match &mut self.spool {
            Some(sp) => {
                for (d, p) in chain.dec.into_iter().zip(&mut sp.pending) {
                    p.extend(d.finish());
                }
                sp.flush(true)?;
                peaks = sp.peaks().to_vec();
                data = vec![Vec::new(); N_CH];
            }
            None => {
                data = chain
                    .dec
                    .into_iter()
                    .map(|d| {
                        let mut v = d.finish();
                        // A channel not rendered (lean) finishes empty: it reads as zero.
                        v.resize(n_out_frames, 0.0);
                        v
                    })
                    .collect();
                for (ch, v) in data.iter_mut().enumerate() {
                    let s = self.noise_rms[ch] * cfg.noise_scale;
                    if s > 0.0 {
                        for x in v.iter_mut() {
                            let z: f64 = self.rng_noise.sample(StandardNormal);
                            *x += s * z;
                        }
                    }
                }
                peaks = data
                    .iter()
                    .map(|v| v.iter().fold(0.0f64, |m, x| m.max(x.abs())))
                    .collect();
            }
        }

        // Channel specs: paper bench names and kinds, the housing's positions and sensitivities,
        // full scale from the peak with headroom.
        let (ti, to, t) = (
            &housing.torque_input,
            &housing.torque_output,
            &housing.tacho,
        );
        let bench = ChannelMap::paper_bench();
        let mut sens = [1.0; N_CH];
        let mut positions: Vec<String> = vec![String::new(); N_CH];
        for (i, a) in housing.accelerometers.iter().enumerate() {
            sens[CH_ACC + i] = a.sensitivity;
            positions[CH_ACC + i] = a.position.clone();
        }
        sens[CH_TORQUE] = ti.sensitivity;
        positions[CH_TORQUE] = ti.position.clone();
        for k in 0..2 {
            sens[CH_TORQUE + 1 + k] = to.sensitivity;
            positions[CH_TORQUE + 1 + k] = to.positions[k].clone();
        }
        for (i, m) in housing.microphones.iter().enumerate() {
            sens[CH_MIC + i] = m.sensitivity;
            positions[CH_MIC + i] = m.position.clone();
        }
        positions[CH_TACHO] = t.position.clone();
        let specs: Vec<ChannelSpec> = bench
            .channels
            .iter()
            .enumerate()
            .map(|(ch, spec0)| {
                let mut spec = spec0.clone();
                spec.sensitivity = sens[ch];
                spec.full_scale = nice_ceil(peaks[ch] * housing.headroom * sens[ch]);
                spec.position = Some(positions[ch].clone());
                if spec.kind == ChannelKind::Tacho {
                    spec.pulses_per_rev = Some(t.pulses_per_rev);
                    spec.shaft = Some(Shaft::Pinion);
                }
                spec
            })
            .collect();
        let rms: Vec<f64> = match (self.spool, self.wav) {
            (Some(sp), Some((path, format))) => {
                sp.write_wav(path, cfg.sample_rate_hz, &specs, format)?
            }
            _ => data
                .iter()
                .map(|samples| {
                    let mean = samples.iter().sum::<f64>() / samples.len().max(1) as f64;
                    (samples.iter().map(|x| (x - mean).powi(2)).sum::<f64>()
                        / samples.len().max(1) as f64)
                        .sqrt()
                })
                .collect(),
        };
        let mut channels = Vec::with_capacity(N_CH);
        let mut channel_truth = Vec::with_capacity(N_CH);
        for ((spec, samples), (peak, rms)) in specs
            .into_iter()
            .zip(data.drain(..))
            .zip(peaks.into_iter().zip(rms))
        {
            channel_truth.push(ChannelTruth {
                name: spec.name.clone(),
                unit: spec.unit.clone(),
                sensitivity: spec.sensitivity,
                full_scale: spec.full_scale,
                peak,
                rms,
            });
            channels.push(Channel { spec, samples });
        }
        let recording = Recording {
            source: PathBuf::new(),
            sample_rate_hz: cfg.sample_rate_hz,
            start_time: None,
            axle_serial: None,
            layout: LayoutSource::Explicit(PathBuf::from("<synth>")),
            channels,
        };
        let model = self.model;
        let load_ratio = if self.tg_ratio.is_finite() {
            self.tg_ratio
        } else {
            f64::NAN
        };
        let phases = self
            .plan
            .phases
            .iter()
            .zip(&contacts)
            .map(|(&(kind, start_s, end_s, tq), &(n, sep, back))| {
                let nf = n.max(1) as f64;
                PhaseTruth {
                    kind,
                    start_s,
                    end_s,
                    torque_in_nm: tq,
                    torque_out_each_nm: if load_ratio.is_finite() {
                        0.5 * tq * load_ratio
                    } else {
                        0.5 * model.load_torque_nm()
                    },
                    separated_fraction: sep as f64 / nf,
                    back_flank_fraction: back as f64 / nf,
                }
            })
            .collect();
        let truth = GroundTruth {
            axlediag_version: env!("CARGO_PKG_VERSION").to_string(),
            config: cfg.clone(),
            wear: wear.copied(),
            wear_class: wear.map(|w| w.class.as_str().to_string()),
            backlash_mm: model.backlash_m() * 1e3,
            torque_ripple_beta: self.plan.beta,
            drift_phase_rad: self.drift_phi,
            mesh_hz: f64::from(model.z_pinion()) * cfg.speed_rpm / 60.0,
            load_ratio,
            phases,
            channels: channel_truth,
            model,
            housing: housing.clone(),
            elapsed_s: started.elapsed().as_secs_f64(),
        };
        Ok(Synthesis { recording, truth })
    }
}

/// Model steps observed before they go through the sensor chain together.
const RENDER_CHUNK_STEPS: usize = 1024;

/// Model steps between two spoolings of a streamed synthesis (0.16 s of output at 5 µs and
/// 4 kHz: 11 channels × 650 samples in memory).
const SPOOL_CHUNK_STEPS: usize = 1 << 15;

/// The raw spool of a streamed synthesis beside its WAV: `<path>.spool`.
fn spool_path(path: &std::path::Path) -> PathBuf {
    let mut p = path.as_os_str().to_owned();
    p.push(".spool");
    PathBuf::from(p)
}

/// Real-time factor of a synthesis: recorded seconds per wall-clock second.
pub fn real_time_factor(truth: &GroundTruth) -> f64 {
    if truth.elapsed_s > 0.0 {
        truth.config.duration_s / truth.elapsed_s
    } else {
        f64::INFINITY
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nice_ceil_rounds_up_to_1_2_5() {
        assert_eq!(nice_ceil(0.9), 1.0);
        assert_eq!(nice_ceil(1.0), 1.0);
        assert_eq!(nice_ceil(1.01), 2.0);
        assert_eq!(nice_ceil(3.0), 5.0);
        assert_eq!(nice_ceil(7.0), 10.0);
        assert_eq!(nice_ceil(0.012), 0.02);
    }
}
