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

use std::collections::VecDeque;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};
use std::rc::Rc;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use crate::dsp::resample::{AntiAliasFir, TwoStageFir};
use crate::error::{Error, Result};
use crate::hash::fnv1a64;
use crate::ingest::{
    Channel, ChannelKind, ChannelMap, LayoutSource, Recording, Shaft, WavSampleFormat, write_csv,
    write_wav,
};
use crate::model::params::check as hparam;
use crate::model::params::{
    CycleKind, GearModel, OperatingPoint, PhaseKind, TorqueSchedule, arg_range,
};
use crate::model::simulate::{mean_mesh_force_n, run_with};
use crate::model::wear::WearLevel;

/// Speed of sound in air at 20 °C, m/s.
pub const SPEED_OF_SOUND_M_S: f64 = 343.0;
/// Output sample rate of the paper's bench, Hz (paper §7: 4 kHz sampling).
pub const BENCH_RATE_HZ: f64 = 4000.0;
/// Tacho edges are rendered this many model steps late, so a jittered edge may move up to
/// (delay − ½) steps either way.
const TACHO_RENDER_DELAY: usize = 2;

// ---------------------------------------------------------------------------------------------
// Housing file
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct HousingFile {
    name: String,
    mode: Vec<HousingMode>,
    accelerometer: Vec<Accelerometer>,
    microphone: Vec<Microphone>,
    torque_input: TorqueInput,
    torque_output: TorqueOutput,
    tacho: TachoSensor,
    bench: BenchFile,
    transfer: TransferFile,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TransferFile {
    bearing_transmissibility: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct BenchFile {
    torque_ripple_beta: f64,
    headroom: f64,
}

/// One structural mode of the housing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HousingMode {
    /// What moves (free text).
    pub name: String,
    /// Natural frequency, Hz.
    pub frequency_hz: f64,
    /// Damping ratio ζ, dimensionless.
    pub damping_ratio: f64,
    /// Modal mass seen from the mesh, kg (sets the accelerance level 1/m above resonance).
    pub modal_mass_kg: f64,
}

/// An accelerometer: mode shape at its position, sensitivity, noise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Accelerometer {
    /// Channel name (paper bench layout).
    pub name: String,
    /// Mounting position (free text).
    pub position: String,
    /// Mode shape at the sensor, one signed participation per mode, dimensionless.
    pub mode_gains: Vec<f64>,
    /// Raw units per m/s² (10 pC/(m/s²) for a BZ1113).
    pub sensitivity: f64,
    /// Sensor noise, m/s² RMS at the output rate.
    pub noise_rms: f64,
}

/// A microphone: distance, radiation gain, mode shape of the facing surface, noise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Microphone {
    /// Channel name (paper bench layout).
    pub name: String,
    /// Position (free text).
    pub position: String,
    /// Distance to the radiating surface, m (propagation delay distance / 343 m/s).
    pub distance_m: f64,
    /// Sound pressure per surface normal velocity, Pa/(m/s).
    pub radiation_gain_pa_per_m_s: f64,
    /// Mode shape of the radiating surface, one per mode, dimensionless.
    pub mode_gains: Vec<f64>,
    /// Raw units per Pa (0.0125 V/Pa for a B&K 4197).
    pub sensitivity: f64,
    /// Room noise, Pa RMS at the output rate.
    pub noise_rms: f64,
}

/// The input torque flange.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TorqueInput {
    /// Channel name.
    pub name: String,
    /// Position (free text).
    pub position: String,
    /// Fraction κ of the dynamic mesh torque (F − F̄)·λp seen by the flange, dimensionless.
    pub mesh_transmissibility: f64,
    /// −3 dB bandwidth of the flange and amplifier (2nd-order Butterworth), Hz.
    pub bandwidth_hz: f64,
    /// Raw units per N·m.
    pub sensitivity: f64,
    /// Noise, N·m RMS at the output rate.
    pub noise_rms: f64,
}

/// The two half-shaft torque flanges.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TorqueOutput {
    /// Channel names, left then right.
    pub names: [String; 2],
    /// Positions (free text).
    pub positions: [String; 2],
    /// Fraction κ of the dynamic gear-side mesh torque (F − F̄)·λg / 2 seen per flange.
    pub mesh_transmissibility: f64,
    /// −3 dB bandwidth (2nd-order Butterworth), Hz.
    pub bandwidth_hz: f64,
    /// Raw units per N·m.
    pub sensitivity: f64,
    /// Noise, N·m RMS at the output rate.
    pub noise_rms: f64,
}

/// The TTL tachometer on the pinion shaft.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TachoSensor {
    /// Channel name.
    pub name: String,
    /// Position (free text).
    pub position: String,
    /// Pulses per pinion revolution.
    pub pulses_per_rev: u32,
    /// Fraction of a pulse period at the high level.
    pub duty: f64,
    /// High level, V (low is 0 V).
    pub high_v: f64,
    /// Edge-time jitter, µs RMS (Gaussian, truncated at ±7.5 µs).
    pub jitter_rms_us: f64,
    /// Pick-up noise, V RMS at the output rate.
    pub noise_rms_v: f64,
}

/// A validated housing transfer-path and sensor model (`models/housing-*.toml`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Housing {
    /// Name from the file.
    pub name: String,
    /// File it was read from.
    pub source: PathBuf,
    /// Fraction of the dynamic mesh force reaching the housing through shafts and bearings.
    pub bearing_transmissibility: f64,
    /// Structural modes.
    pub modes: Vec<HousingMode>,
    /// The three accelerometers, paper bench order.
    pub accelerometers: Vec<Accelerometer>,
    /// The four microphones, paper bench order.
    pub microphones: Vec<Microphone>,
    /// Input torque flange.
    pub torque_input: TorqueInput,
    /// Output torque flanges.
    pub torque_output: TorqueOutput,
    /// Tachometer.
    pub tacho: TachoSensor,
    /// Default input torque ripple β of the bench drive, dimensionless.
    pub torque_ripple_beta: f64,
    /// Full scale = peak × headroom (then rounded up to a 1–2–5 range), dimensionless ≥ 1.
    pub headroom: f64,
    /// FNV-1a hash of the file's bytes.
    pub file_hash: u64,
}

/// One modal gain per housing mode, each within ±100 (dimensionless).
fn check_mode_gains(path: &Path, key: &str, gains: &[f64], modes: usize) -> Result<()> {
    if gains.len() != modes {
        return Err(Error::ModelParam {
            path: path.to_path_buf(),
            key: key.to_string(),
            value: format!("{} values", gains.len()),
            allowed: format!("{modes} values, one per [[mode]]"),
        });
    }
    for (j, &g) in gains.iter().enumerate() {
        hparam(path, &format!("{key}[{j}]"), g, -100.0, 100.0, "")?;
    }
    Ok(())
}

impl Housing {
    /// Reads and validates a housing file.
    ///
    /// # Errors
    /// [`Error::Io`], [`Error::ModelSyntax`] for bad TOML or unknown keys, [`Error::ModelParam`]
    /// for a value out of range, [`Error::HousingLayout`] when the sensors do not match the paper
    /// bench layout.
    pub fn load(path: &Path) -> Result<Housing> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::from_toml_str(&text, path)
    }

    /// Parses and validates housing TOML text; `path` is used in error messages.
    ///
    /// # Errors
    /// As [`Housing::load`], without the I/O error.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Housing> {
        let f: HousingFile = toml::from_str(text).map_err(|e| Error::ModelSyntax {
            path: path.to_path_buf(),
            detail: e.to_string(),
        })?;
        if f.mode.is_empty() || f.mode.len() > 16 {
            return Err(Error::ModelParam {
                path: path.to_path_buf(),
                key: "mode".into(),
                value: format!("{} modes", f.mode.len()),
                allowed: "1 to 16 [[mode]] tables".into(),
            });
        }
        for (i, m) in f.mode.iter().enumerate() {
            hparam(
                path,
                &format!("mode[{i}].frequency_hz"),
                m.frequency_hz,
                10.0,
                20_000.0,
                "Hz",
            )?;
            hparam(
                path,
                &format!("mode[{i}].damping_ratio"),
                m.damping_ratio,
                1e-4,
                0.5,
                "",
            )?;
            hparam(
                path,
                &format!("mode[{i}].modal_mass_kg"),
                m.modal_mass_kg,
                1e-3,
                1e5,
                "kg",
            )?;
        }
        let bench = ChannelMap::paper_bench();
        let names_of = |kind: ChannelKind| -> Vec<String> {
            bench
                .channels
                .iter()
                .filter(|c| c.kind == kind)
                .map(|c| c.name.clone())
                .collect()
        };
        let layout = |what: &str, expected: Vec<String>, got: Vec<String>| -> Result<()> {
            if expected == got {
                Ok(())
            } else {
                Err(Error::HousingLayout {
                    path: path.to_path_buf(),
                    what: what.to_string(),
                    expected: expected.join(", "),
                    got: got.join(", "),
                })
            }
        };
        layout(
            "accelerometer names",
            names_of(ChannelKind::Acceleration),
            f.accelerometer.iter().map(|a| a.name.clone()).collect(),
        )?;
        layout(
            "microphone names",
            names_of(ChannelKind::Sound),
            f.microphone.iter().map(|m| m.name.clone()).collect(),
        )?;
        let mut torque_names = vec![f.torque_input.name.clone()];
        torque_names.extend(f.torque_output.names.iter().cloned());
        layout("torque names", names_of(ChannelKind::Torque), torque_names)?;
        layout(
            "tacho name",
            names_of(ChannelKind::Tacho),
            vec![f.tacho.name.clone()],
        )?;
        let nm = f.mode.len();
        for (i, a) in f.accelerometer.iter().enumerate() {
            let key = |k: &str| format!("accelerometer[{i}].{k}");
            check_mode_gains(path, &key("mode_gains"), &a.mode_gains, nm)?;
            hparam(path, &key("sensitivity"), a.sensitivity, 1e-9, 1e9, "")?;
            hparam(path, &key("noise_rms"), a.noise_rms, 0.0, 1e4, "m/s²")?;
        }
        for (i, m) in f.microphone.iter().enumerate() {
            let key = |k: &str| format!("microphone[{i}].{k}");
            check_mode_gains(path, &key("mode_gains"), &m.mode_gains, nm)?;
            hparam(path, &key("distance_m"), m.distance_m, 0.0, 100.0, "m")?;
            hparam(
                path,
                &key("radiation_gain_pa_per_m_s"),
                m.radiation_gain_pa_per_m_s,
                0.0,
                1e5,
                "Pa/(m/s)",
            )?;
            hparam(path, &key("sensitivity"), m.sensitivity, 1e-9, 1e9, "")?;
            hparam(path, &key("noise_rms"), m.noise_rms, 0.0, 1e3, "Pa")?;
        }
        let ti = &f.torque_input;
        hparam(
            path,
            "torque_input.mesh_transmissibility",
            ti.mesh_transmissibility,
            0.0,
            1.0,
            "",
        )?;
        hparam(
            path,
            "torque_input.bandwidth_hz",
            ti.bandwidth_hz,
            10.0,
            50_000.0,
            "Hz",
        )?;
        hparam(
            path,
            "torque_input.sensitivity",
            ti.sensitivity,
            1e-9,
            1e9,
            "",
        )?;
        hparam(
            path,
            "torque_input.noise_rms",
            ti.noise_rms,
            0.0,
            1e4,
            "N·m",
        )?;
        let to = &f.torque_output;
        hparam(
            path,
            "torque_output.mesh_transmissibility",
            to.mesh_transmissibility,
            0.0,
            1.0,
            "",
        )?;
        hparam(
            path,
            "torque_output.bandwidth_hz",
            to.bandwidth_hz,
            10.0,
            50_000.0,
            "Hz",
        )?;
        hparam(
            path,
            "torque_output.sensitivity",
            to.sensitivity,
            1e-9,
            1e9,
            "",
        )?;
        hparam(
            path,
            "torque_output.noise_rms",
            to.noise_rms,
            0.0,
            1e4,
            "N·m",
        )?;
        let t = &f.tacho;
        hparam(
            path,
            "tacho.pulses_per_rev",
            f64::from(t.pulses_per_rev),
            1.0,
            1024.0,
            "pulses",
        )?;
        hparam(path, "tacho.duty", t.duty, 0.05, 0.95, "")?;
        hparam(path, "tacho.high_v", t.high_v, 0.1, 100.0, "V")?;
        hparam(
            path,
            "tacho.jitter_rms_us",
            t.jitter_rms_us,
            0.0,
            100.0,
            "µs",
        )?;
        hparam(path, "tacho.noise_rms_v", t.noise_rms_v, 0.0, 10.0, "V")?;
        hparam(
            path,
            "bench.torque_ripple_beta",
            f.bench.torque_ripple_beta,
            0.0,
            0.5,
            "",
        )?;
        hparam(path, "bench.headroom", f.bench.headroom, 1.0, 10.0, "")?;
        hparam(
            path,
            "transfer.bearing_transmissibility",
            f.transfer.bearing_transmissibility,
            0.0,
            1.0,
            "",
        )?;
        Ok(Housing {
            name: f.name,
            source: path.to_path_buf(),
            bearing_transmissibility: f.transfer.bearing_transmissibility,
            modes: f.mode,
            accelerometers: f.accelerometer,
            microphones: f.microphone,
            torque_input: f.torque_input,
            torque_output: f.torque_output,
            tacho: f.tacho,
            torque_ripple_beta: f.bench.torque_ripple_beta,
            headroom: f.bench.headroom,
            file_hash: fnv1a64(text.as_bytes()),
        })
    }
}

// ---------------------------------------------------------------------------------------------
// Options and ground truth
// ---------------------------------------------------------------------------------------------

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

/// Output file format of [`Synthesis::write`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SynthFormat {
    /// 16-bit PCM WAV.
    Pcm16,
    /// 32-bit float WAV.
    Float32,
    /// CSV with a `time_s` column, raw units.
    Csv,
}

/// Whether the channel map is written beside the recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Sidecar {
    /// Write `<stem>.toml`.
    Write,
    /// No sidecar: the recording is written with sensitivity 1 and full scale 1, so a reader that
    /// assumes the paper bench layout gets physical units (use float32 or CSV).
    Omit,
}

/// Files written by [`Synthesis::write`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WrittenFiles {
    /// The recording.
    pub recording: PathBuf,
    /// The sidecar, if written.
    pub sidecar: Option<PathBuf>,
    /// The ground truth JSON `<stem>.truth.json`.
    pub truth: PathBuf,
}

// ---------------------------------------------------------------------------------------------
// Filters
// ---------------------------------------------------------------------------------------------

/// A second-order section with one denominator and several numerators (direct form II, shared
/// state): y_k = Σ b_k,i w_{n−i}, w_n = x_n − a1 w_{n−1} − a2 w_{n−2}.
#[derive(Debug, Clone)]
struct Biquad<const K: usize> {
    a1: f64,
    a2: f64,
    b: [[f64; 3]; K],
    w1: f64,
    w2: f64,
}

impl<const K: usize> Biquad<K> {
    #[inline]
    fn step(&mut self, x: f64) -> [f64; K] {
        let w0 = x - self.a1 * self.w1 - self.a2 * self.w2;
        let mut y = [0.0; K];
        for (yk, b) in y.iter_mut().zip(&self.b) {
            *yk = b[0] * w0 + b[1] * self.w1 + b[2] * self.w2;
        }
        self.w2 = self.w1;
        self.w1 = w0;
        y
    }
}

/// Bilinear transform of 1/(s² + 2ζω s + ω²) pre-warped at ω, step h: returns (a1, a2, a0) and
/// the z-polynomials of s², s and 1 over a0 (numerators for acceleration, velocity, displacement).
fn bilinear_mode(f_hz: f64, zeta: f64, h: f64) -> (f64, f64, [[f64; 3]; 3]) {
    let w = 2.0 * PI * f_hz;
    let k = w / (w * h / 2.0).tan();
    let a0 = k * k + 2.0 * zeta * w * k + w * w;
    let a1 = (2.0 * w * w - 2.0 * k * k) / a0;
    let a2 = (k * k - 2.0 * zeta * w * k + w * w) / a0;
    let s2 = [k * k / a0, -2.0 * k * k / a0, k * k / a0];
    let s1 = [k / a0, 0.0, -k / a0];
    let s0 = [1.0 / a0, 2.0 / a0, 1.0 / a0];
    (a1, a2, [s2, s1, s0])
}

/// A housing mode: F → (acceleration, velocity) of unit mode shape, m/s² and m/s per N.
fn mode_filter(m: &HousingMode, h: f64) -> Biquad<2> {
    let (a1, a2, [s2, s1, _]) = bilinear_mode(m.frequency_hz, m.damping_ratio, h);
    let g = 1.0 / m.modal_mass_kg;
    Biquad {
        a1,
        a2,
        b: [s2.map(|c| c * g), s1.map(|c| c * g)],
        w1: 0.0,
        w2: 0.0,
    }
}

/// Second-order Butterworth low-pass at `f_hz` (unit DC gain), state set to a steady input `x0`.
fn butterworth_lowpass(f_hz: f64, h: f64, x0: f64) -> Biquad<1> {
    let w = 2.0 * PI * f_hz;
    let zeta = std::f64::consts::FRAC_1_SQRT_2;
    let (a1, a2, [_, _, s0]) = bilinear_mode(f_hz, zeta, h);
    let b = s0.map(|c| c * w * w);
    // Steady state of w for a constant input x0: w = x0 / (1 + a1 + a2).
    let w0 = x0 / (1.0 + a1 + a2);
    Biquad {
        a1,
        a2,
        b: [b],
        w1: w0,
        w2: w0,
    }
}

/// Outputs computed together in one pass over the taps: independent accumulator chains, so the
/// dot products run at the multiply-add throughput instead of the add latency.
const DEC_BATCH: usize = 4;
/// Outputs' worth of input kept beyond one window before the buffer is compacted (one copy of a
/// window per this many outputs).
const DEC_SLACK_OUTPUTS: usize = 64;

/// Streaming anti-alias decimator: the output is the same as [`AntiAliasFir::decimate`] on the
/// whole signal (edges extended with the first and last sample), computed as samples arrive.
/// Each output is exactly [`dot`] of the taps with its window, whatever the batching.
#[derive(Debug, Clone)]
struct StreamDecimator {
    taps: Rc<[f64]>,
    factor: usize,
    half: usize,
    /// Output k is centred on input k·factor + `centre` (0 for a single stage).
    centre: isize,
    /// Inputs from the oldest window still needed; `buf[i]` is padded-signal index `base + i`
    /// (index 0 is the first sample, negative indices the left edge extension).
    buf: Vec<f64>,
    base: isize,
    /// Left edge extension value; `None` = the first sample.
    fill: Option<f64>,
    /// `buf.len()` at which the next batch of outputs has its windows complete.
    ready_len: usize,
    /// Compact `buf` before it would grow beyond this.
    cap: usize,
    pushed: usize,
    last: f64,
    /// Outputs emitted so far (`out` may have been drained by a consumer).
    emitted: usize,
    out: Vec<f64>,
    /// For a mostly-zero input (the tacho's low level): the padded-signal index ranges
    /// [start, end) of its non-zero samples still in a window, so zero chunks are skipped.
    nonzero: Option<VecDeque<(isize, isize)>>,
}

impl StreamDecimator {
    fn new(taps: Rc<[f64]>, factor: usize, centre: isize, capacity: usize) -> StreamDecimator {
        let len = taps.len();
        let half = (len - 1) / 2;
        let cap = len + DEC_SLACK_OUTPUTS * factor;
        StreamDecimator {
            taps,
            factor,
            half,
            centre,
            buf: Vec::with_capacity(cap),
            base: (centre - half as isize).min(0),
            fill: None,
            ready_len: 0,
            cap,
            pushed: 0,
            last: 0.0,
            emitted: 0,
            out: Vec::with_capacity(capacity),
            nonzero: None,
        }
    }

    /// Index in `buf` of the first input of output k's window (k·factor + centre − half).
    #[inline]
    fn window_start(&self, k: usize) -> usize {
        ((k * self.factor) as isize + self.centre - self.half as isize - self.base) as usize
    }

    /// `buf.len()` at which outputs `k … k + DEC_BATCH − 1` all have their windows.
    #[inline]
    fn ready_len_for(&self, k: usize) -> usize {
        self.window_start(k + DEC_BATCH - 1) + self.taps.len()
    }

    #[inline]
    fn push(&mut self, x: f64) {
        if self.pushed == 0 {
            self.start(x);
        }
        if x != 0.0
            && let Some(runs) = &mut self.nonzero
        {
            let v = self.base + self.buf.len() as isize;
            match runs.back_mut() {
                Some(r) if r.1 == v => r.1 += 1,
                _ => runs.push_back((v, v + 1)),
            }
        }
        self.buf.push(x);
        self.pushed += 1;
        self.last = x;
        if self.buf.len() == self.ready_len {
            self.emit_batch();
        }
    }

    /// Fills the left edge extension before the first sample.
    #[cold]
    fn start(&mut self, x: f64) {
        let e = self.fill.unwrap_or(x);
        self.buf
            .extend(std::iter::repeat_n(e, (-self.base) as usize));
        if e != 0.0
            && let Some(runs) = &mut self.nonzero
        {
            runs.push_back((self.base, 0));
        }
        self.ready_len = self.ready_len_for(0);
    }

    /// Emits the next `DEC_BATCH` outputs (their windows are in `buf`).
    #[inline(never)]
    fn emit_batch(&mut self) {
        let k = self.emitted;
        let s = self.window_start(k);
        let nc = self.taps.len() / 4;
        let y = match &mut self.nonzero {
            None => dot_batch(&self.taps, &self.buf[s..], self.factor, &[(0, nc)]),
            Some(runs) => {
                // Chunks that meet a non-zero run in any of the four windows.
                let a0 = self.base + s as isize;
                while runs.front().is_some_and(|r| r.1 <= a0) {
                    runs.pop_front();
                }
                let span = 3 * self.factor as isize;
                let mut ranges: Vec<(usize, usize)> = Vec::with_capacity(runs.len());
                for &(r0, r1) in runs.iter() {
                    let lo = ((r0 - a0 - span - 4).div_euclid(4) + 1).max(0) as usize;
                    let hi = ((r1 - a0 + 3).div_euclid(4)).clamp(0, nc as isize) as usize;
                    if lo >= hi {
                        continue;
                    }
                    match ranges.last_mut() {
                        Some(last) if lo <= last.1 => last.1 = last.1.max(hi),
                        _ => ranges.push((lo, hi)),
                    }
                }
                dot_batch(&self.taps, &self.buf[s..], self.factor, &ranges)
            }
        };
        self.out.extend_from_slice(&y);
        let k = k + DEC_BATCH;
        self.emitted = k;
        let mut ready = self.ready_len_for(k);
        if ready > self.cap {
            let drop = self.window_start(k);
            self.buf.drain(..drop);
            self.base += drop as isize;
            ready -= drop;
        }
        self.ready_len = ready;
    }

    /// Pads with the last sample and emits one output (its window may need padding).
    fn emit_one_padded(&mut self) {
        let s = self.window_start(self.emitted);
        let end = s + self.taps.len();
        while self.buf.len() < end {
            self.buf.push(self.last);
        }
        let y = dot(&self.taps, &self.buf[s..end]);
        self.out.push(y);
        self.emitted += 1;
    }

    /// Pads with the last sample until every output centred inside the signal is emitted.
    fn finish(mut self) -> Vec<f64> {
        let n = self.pushed;
        if n == 0 {
            return Vec::new();
        }
        let want = n.div_ceil(self.factor);
        while self.emitted < want {
            self.emit_one_padded();
        }
        self.out.truncate(want);
        self.out
    }
}

/// Two-stage streaming decimator ([`TwoStageFir`]) of the edge-extended signal: the first
/// stage also emits the intermediate samples left of the start whose windows reach the signal,
/// those further left are the extension value through the first stage; at the end the input is
/// extended with its last sample.
#[derive(Debug, Clone)]
struct CascadeDecimator {
    first: StreamDecimator,
    second: StreamDecimator,
    factor: usize,
}

impl CascadeDecimator {
    fn new(fir: &TwoStageFir, capacity: usize) -> CascadeDecimator {
        let (f1, f2) = (&fir.first, &fir.second);
        // Intermediate samples m ≥ −m0 have windows that reach input 0.
        let m0 = ((f1.taps.len() - 1) / 2 / f1.factor) as isize;
        CascadeDecimator {
            first: StreamDecimator::new(
                f1.taps.as_slice().into(),
                f1.factor,
                -m0 * f1.factor as isize,
                2 * DEC_BATCH,
            ),
            second: StreamDecimator::new(f2.taps.as_slice().into(), f2.factor, m0, capacity),
            factor: fir.factor(),
        }
    }

    #[inline]
    fn push(&mut self, x: f64) {
        if self.first.pushed == 0 {
            // The intermediate value of a window wholly in the left extension.
            let w = vec![x; self.first.taps.len()];
            self.second.fill = Some(dot(&self.first.taps, &w));
        }
        self.first.push(x);
        if !self.first.out.is_empty() {
            for i in 0..self.first.out.len() {
                let v = self.first.out[i];
                self.second.push(v);
            }
            self.first.out.clear();
        }
    }

    fn finish(mut self) -> Vec<f64> {
        let n = self.first.pushed;
        if n == 0 {
            return Vec::new();
        }
        let want = n.div_ceil(self.factor);
        while self.second.emitted < want {
            self.first.emit_one_padded();
            for i in 0..self.first.out.len() {
                let v = self.first.out[i];
                self.second.push(v);
            }
            self.first.out.clear();
        }
        self.second.out.truncate(want);
        self.second.out
    }
}

/// One channel's decimator: the exact single stage, or the cheaper cascade (lean signatures).
#[derive(Debug, Clone)]
enum Decimator {
    Single(StreamDecimator),
    Cascade(Box<CascadeDecimator>),
}

impl Decimator {
    #[inline]
    fn push(&mut self, x: f64) {
        match self {
            Decimator::Single(d) => d.push(x),
            Decimator::Cascade(d) => d.push(x),
        }
    }

    fn finish(self) -> Vec<f64> {
        match self {
            Decimator::Single(d) => d.finish(),
            Decimator::Cascade(d) => d.finish(),
        }
    }
}

/// Four dot products of `taps` with the windows `x[b·stride ..][.. taps.len()]`, b = 0 … 3, each
/// with exactly the arithmetic of [`dot`] (four lane sums in order, then the remainder); the 16
/// lane sums are independent chains. Only the 4-tap chunks in `chunk_ranges` (ascending,
/// disjoint) are summed: a chunk left out must be zero in all four windows, whose products
/// (±0) would leave every lane sum as it is (a lane sum that starts at +0 is never −0).
#[inline]
fn dot_batch(
    taps: &[f64],
    x: &[f64],
    stride: usize,
    chunk_ranges: &[(usize, usize)],
) -> [f64; DEC_BATCH] {
    let n = taps.len();
    let w0 = &x[..n];
    let w1 = &x[stride..stride + n];
    let w2 = &x[2 * stride..2 * stride + n];
    let w3 = &x[3 * stride..3 * stride + n];
    let mut acc = [[0.0f64; 4]; DEC_BATCH];
    for &(j0, j1) in chunk_ranges {
        let r = 4 * j0..4 * j1;
        let chunks = taps[r.clone()]
            .chunks_exact(4)
            .zip(w0[r.clone()].chunks_exact(4))
            .zip(w1[r.clone()].chunks_exact(4))
            .zip(w2[r.clone()].chunks_exact(4))
            .zip(w3[r].chunks_exact(4));
        for ((((t, v0), v1), v2), v3) in chunks {
            for l in 0..4 {
                acc[0][l] += t[l] * v0[l];
                acc[1][l] += t[l] * v1[l];
                acc[2][l] += t[l] * v2[l];
                acc[3][l] += t[l] * v3[l];
            }
        }
    }
    let nc = 4 * (n / 4);
    let w = [w0, w1, w2, w3];
    std::array::from_fn(|b| {
        let a = &acc[b];
        let mut s = (a[0] + a[1]) + (a[2] + a[3]);
        for (t, v) in taps[nc..].iter().zip(&w[b][nc..]) {
            s += t * v;
        }
        s
    })
}

#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let ca = a.chunks_exact(4);
    let cb = b.chunks_exact(4);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        acc[0] += x[0] * y[0];
        acc[1] += x[1] * y[1];
        acc[2] += x[2] * y[2];
        acc[3] += x[3] * y[3];
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

/// A fractional delay line at the model rate (linear interpolation); zero before the start.
#[derive(Debug, Clone)]
struct DelayLine {
    buf: Vec<f64>,
    pos: usize,
    whole: usize,
    frac: f64,
    pushed: usize,
}

impl DelayLine {
    fn new(delay_steps: f64) -> DelayLine {
        let whole = delay_steps.floor() as usize;
        DelayLine {
            buf: vec![0.0; whole + 2],
            pos: 0,
            whole,
            frac: delay_steps - whole as f64,
            pushed: 0,
        }
    }

    /// Pushes x(n) and returns x(n − delay).
    #[inline]
    fn step(&mut self, x: f64) -> f64 {
        let n = self.buf.len();
        self.buf[self.pos] = x;
        // back ≤ whole + 1 < n: one conditional wrap instead of an integer division.
        let at = |back: usize, buf: &[f64], pos: usize, pushed: usize| -> f64 {
            if back > pushed {
                0.0
            } else if pos >= back {
                buf[pos - back]
            } else {
                buf[pos + n - back]
            }
        };
        let a = at(self.whole, &self.buf, self.pos, self.pushed);
        let b = at(self.whole + 1, &self.buf, self.pos, self.pushed);
        self.pos += 1;
        if self.pos == n {
            self.pos = 0;
        }
        self.pushed += 1;
        a + self.frac * (b - a)
    }
}

// ---------------------------------------------------------------------------------------------
// Tacho
// ---------------------------------------------------------------------------------------------

/// Renders a jittered TTL pulse train from the shaft angle, as box averages over each step.
struct TachoRenderer {
    ppr: f64,
    duty: f64,
    high: f64,
    jitter_s: f64,
    clamp_s: f64,
    h: f64,
    phase0: f64,
    prev_cycles: Option<f64>,
    /// Pending edges (time s, level after), time-ordered.
    edges: VecDeque<(f64, f64)>,
    level: f64,
    rendered: usize,
    rng: ChaCha8Rng,
}

impl TachoRenderer {
    fn cycles(&self, theta_rel: f64) -> f64 {
        theta_rel / (2.0 * PI) * self.ppr + self.phase0
    }

    fn level_at_cycles(&self, c: f64) -> f64 {
        if c.rem_euclid(1.0) < self.duty {
            self.high
        } else {
            0.0
        }
    }

    fn jitter(&mut self) -> f64 {
        if self.jitter_s <= 0.0 {
            return 0.0;
        }
        let z: f64 = self.rng.sample(StandardNormal);
        (z * self.jitter_s).clamp(-self.clamp_s, self.clamp_s)
    }

    fn insert(&mut self, t: f64, level: f64) {
        let i = self.edges.iter().position(|&(te, _)| te > t);
        match i {
            Some(i) => self.edges.insert(i, (t, level)),
            None => self.edges.push_back((t, level)),
        }
    }

    /// Feeds the angle at bench sample j (time j·h); returns the rendered value of sample
    /// j − TACHO_RENDER_DELAY once available.
    fn step(&mut self, j: usize, theta_rel: f64) -> Option<f64> {
        let c = self.cycles(theta_rel);
        match self.prev_cycles {
            None => self.level = self.level_at_cycles(c),
            Some(cp) if c > cp => {
                let t_prev = (j - 1) as f64 * self.h;
                // Rising edges at integers, falling edges at integer + duty.
                for (offset, level) in [(0.0, self.high), (self.duty, 0.0)] {
                    let (a, b) = (cp - offset, c - offset);
                    let mut m = a.floor() + 1.0;
                    while m <= b {
                        let frac = (m - a) / (b - a);
                        let t = t_prev + frac * self.h + self.jitter();
                        self.insert(t, level);
                        m += 1.0;
                    }
                }
            }
            Some(_) => {}
        }
        self.prev_cycles = Some(c);
        if j >= TACHO_RENDER_DELAY {
            Some(self.render_next())
        } else {
            None
        }
    }

    /// Box average over [t_i − h/2, t_i + h/2] of sample i = `rendered`.
    fn render_next(&mut self) -> f64 {
        let t_i = self.rendered as f64 * self.h;
        let (lo, hi) = (t_i - 0.5 * self.h, t_i + 0.5 * self.h);
        let mut acc = 0.0;
        let mut t = lo;
        while let Some(&(te, lv)) = self.edges.front() {
            if te > hi {
                break;
            }
            let te_c = te.max(lo);
            acc += self.level * (te_c - t);
            t = te_c;
            self.level = lv;
            self.edges.pop_front();
        }
        acc += self.level * (hi - t);
        self.rendered += 1;
        acc / self.h
    }
}

// ---------------------------------------------------------------------------------------------
// Synthesis
// ---------------------------------------------------------------------------------------------

/// The quantities of one model step that the sensors read.
#[derive(Debug, Clone, Copy, Default)]
struct Quantities {
    f_dyn_n: f64,
    tp_nm: f64,
    tg_nm: f64,
    theta_rel_rad: f64,
    contact: f64,
}

impl Quantities {
    fn lerp(a: &Quantities, b: &Quantities, u: f64) -> Quantities {
        let l = |x: f64, y: f64| x + u * (y - x);
        Quantities {
            f_dyn_n: l(a.f_dyn_n, b.f_dyn_n),
            tp_nm: l(a.tp_nm, b.tp_nm),
            tg_nm: l(a.tg_nm, b.tg_nm),
            theta_rel_rad: l(a.theta_rel_rad, b.theta_rel_rad),
            contact: if u < 0.5 { a.contact } else { b.contact },
        }
    }
}

/// Channel order of the paper bench layout.
const N_CH: usize = 11;
const CH_ACC: usize = 0;
const CH_TORQUE: usize = 3;
const CH_MIC: usize = 6;
const CH_TACHO: usize = 10;

/// Per-phase contact counters: (samples, separated, back).
type ContactCount = (u64, u64, u64);

struct Chain<'a> {
    housing: &'a Housing,
    h: f64,
    lambda_p: f64,
    lambda_g: f64,
    modes: Vec<Biquad<2>>,
    torque_lp: [Biquad<1>; 3],
    mic_delay: Vec<DelayLine>,
    tacho: TachoRenderer,
    dec: Vec<Decimator>,
    phase_bounds: Vec<(f64, f64)>,
    contacts: Vec<ContactCount>,
    // Warp.
    n_out: usize,
    next_j: usize,
    drift_a: f64,
    drift_w: f64,
    drift_phi: f64,
    prev: Option<(f64, Quantities)>,
    acc_r: Vec<f64>,
    vel_r: Vec<f64>,
    lean: bool,
}

impl Chain<'_> {
    /// Model time of bench time t: τ(t) = t + (A/ω)(cos φ − cos(ωt + φ)).
    fn tau(&self, t: f64) -> f64 {
        if self.drift_a == 0.0 {
            t
        } else {
            t + self.drift_a / self.drift_w
                * (self.drift_phi.cos() - (self.drift_w * t + self.drift_phi).cos())
        }
    }

    fn on_model(&mut self, tau_k: f64, q: Quantities) {
        while self.next_j < self.n_out {
            let tau_j = self.tau(self.next_j as f64 * self.h);
            if tau_j > tau_k {
                break;
            }
            let s = match &self.prev {
                Some((tp, qp)) if tau_j > *tp => {
                    Quantities::lerp(qp, &q, (tau_j - tp) / (tau_k - tp))
                }
                Some((_, qp)) if tau_j < tau_k => *qp,
                _ => q,
            };
            self.bench_sample(self.next_j, tau_j, &s);
            self.next_j += 1;
        }
        self.prev = Some((tau_k, q));
    }

    fn bench_sample(&mut self, j: usize, tau: f64, q: &Quantities) {
        let f_housing = self.housing.bearing_transmissibility * q.f_dyn_n;
        for (r, m) in self.modes.iter_mut().enumerate() {
            let [a, v] = m.step(f_housing);
            self.acc_r[r] = a;
            self.vel_r[r] = v;
        }
        let hs = self.housing;
        for (i, s) in hs.accelerometers.iter().enumerate() {
            let a: f64 = s
                .mode_gains
                .iter()
                .zip(&self.acc_r)
                .map(|(g, a)| g * a)
                .sum();
            self.dec[CH_ACC + i].push(a);
        }
        let ti = &hs.torque_input;
        let to = &hs.torque_output;
        let t_in = q.tp_nm + ti.mesh_transmissibility * q.f_dyn_n * self.lambda_p;
        let t_out = 0.5 * (q.tg_nm + to.mesh_transmissibility * q.f_dyn_n * self.lambda_g);
        let n_torque = if self.lean { 1 } else { 3 };
        for (c, x) in [t_in, t_out, t_out].into_iter().enumerate().take(n_torque) {
            let [y] = self.torque_lp[c].step(x);
            self.dec[CH_TORQUE + c].push(y);
        }
        let mics = if self.lean { 0 } else { hs.microphones.len() };
        for (i, m) in hs.microphones.iter().enumerate().take(mics) {
            let v: f64 = m
                .mode_gains
                .iter()
                .zip(&self.vel_r)
                .map(|(g, v)| g * v)
                .sum();
            let p = m.radiation_gain_pa_per_m_s * self.mic_delay[i].step(v);
            self.dec[CH_MIC + i].push(p);
        }
        if let Some(v) = self.tacho.step(j, q.theta_rel_rad) {
            self.dec[CH_TACHO].push(v);
        }
        // Contact statistics per phase (phase bounds in model time).
        if let Some(p) = self
            .phase_bounds
            .iter()
            .position(|&(a, b)| tau >= a && tau < b)
        {
            let c = &mut self.contacts[p];
            c.0 += 1;
            if q.contact == 0.0 {
                c.1 += 1;
            } else if q.contact < 0.0 {
                c.2 += 1;
            }
        }
    }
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
/// [`Error::InvalidArgument`] for a configuration out of range or a model step that is not an
/// integer fraction of the output period; [`Error::Diverged`] and the model's own errors.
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
    let started = std::time::Instant::now();
    arg_range("duration-s", cfg.duration_s, 0.05, 3600.0, "s")?;
    arg_range("noise-scale", cfg.noise_scale, 0.0, 100.0, "")?;
    arg_range("drift-percent", cfg.drift.amplitude_percent, 0.0, 10.0, "%")?;
    arg_range("drift-period-s", cfg.drift.period_s, 0.1, 1e4, "s")?;
    arg_range("sample-rate-hz", cfg.sample_rate_hz, 100.0, 1e5, "Hz")?;
    let beta = cfg.torque_ripple_beta.unwrap_or(housing.torque_ripple_beta);
    arg_range("torque-ripple-beta", beta, 0.0, 0.5, "")?;
    let h = model.step_s;
    let ratio = 1.0 / (h * cfg.sample_rate_hz);
    let factor = ratio.round();
    if !(factor >= 2.0 && (ratio - factor).abs() < 1e-6 * factor) {
        return Err(Error::SynthRate {
            step_us: h * 1e6,
            sample_rate_hz: cfg.sample_rate_hz,
            ratio,
        });
    }
    let factor = factor as usize;
    // The ripple is measured, not fed into Eq. 4: the model has no drive-motor inertia, so a 2×
    // torque ripple would swing its free rigid-body rotation by ~7 % of the speed per 1 % of
    // ripple (effective inertia ≈ 1e-3 kg·m² at the pinion), which a speed-controlled bench
    // (motor inertia 0.1–1 kg·m²) does not do.
    let mut model = model.clone();
    model.shaft_terms.torque_ripple_beta = 0.0;
    model.check_step()?;
    let op = OperatingPoint::new(cfg.speed_rpm, schedule.clone())?;

    let n_out_frames = (cfg.duration_s * cfg.sample_rate_hz).round() as usize;
    let n_bench = n_out_frames * factor;
    let fir = AntiAliasFir::for_factor(factor);
    let taps: Rc<[f64]> = fir.taps.as_slice().into();
    // Lean renders go through the two-stage filter; `All` stays on the single stage bit for bit.
    let cascade = match rendered {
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
    let phases = phase_list(schedule, cfg.duration_s);

    let tp0 = schedule.torque_nm(0.0);
    let tg_ratio = match model.load {
        crate::model::params::LoadMode::Balanced => model.lambda_g_m / model.lambda_p_m,
        crate::model::params::LoadMode::Fixed => f64::NAN,
    };
    let tg0 = if tg_ratio.is_finite() {
        tp0 * tg_ratio
    } else {
        model.load_torque_nm
    };
    let ti = &housing.torque_input;
    let to = &housing.torque_output;
    let t = &housing.tacho;
    let mut chain = Chain {
        housing,
        h,
        lambda_p: model.lambda_p_m,
        lambda_g: model.lambda_g_m,
        modes: housing.modes.iter().map(|m| mode_filter(m, h)).collect(),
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
        tacho: TachoRenderer {
            ppr: f64::from(t.pulses_per_rev),
            duty: t.duty,
            high: t.high_v,
            jitter_s: t.jitter_rms_us * 1e-6,
            clamp_s: (TACHO_RENDER_DELAY as f64 - 0.5) * h,
            h,
            phase0: tacho_phase0,
            prev_cycles: None,
            edges: VecDeque::new(),
            level: 0.0,
            rendered: 0,
            rng: rng_tacho,
        },
        dec: (0..N_CH)
            .map(|ch| match &cascade {
                // The tacho stays on the single stage in both modes (its edges are read to
                // sub-sample precision, and it must not depend on the channel set).
                Some(c) if ch != CH_TACHO => {
                    Decimator::Cascade(Box::new(CascadeDecimator::new(c, n_out_frames + 1)))
                }
                _ => {
                    let mut d = StreamDecimator::new(taps.clone(), fir.factor, 0, n_out_frames + 1);
                    if ch == CH_TACHO {
                        // The low half of the pulse train is exactly 0 V: skip its zero chunks.
                        d.nonzero = Some(VecDeque::new());
                    }
                    Decimator::Single(d)
                }
            })
            .collect(),
        phase_bounds: phases.iter().map(|p| (p.1, p.2)).collect(),
        contacts: vec![(0, 0, 0); phases.len()],
        n_out: n_bench,
        next_j: 0,
        drift_a: cfg.drift.amplitude_percent / 100.0,
        drift_w: 2.0 * PI / cfg.drift.period_s,
        drift_phi,
        prev: None,
        acc_r: vec![0.0; housing.modes.len()],
        vel_r: vec![0.0; housing.modes.len()],
        lean: rendered == Rendered::Lean,
    };
    let tau_end = chain.tau(n_bench.saturating_sub(1) as f64 * h) + 3.0 * h;
    // The bench motor holds the pinion speed; the model's free rigid-body rotation keeps the
    // mean speed its initial state gives (Jp θ̇p/λp + Jg θ̇g/λg is conserved under a balanced load),
    // which differs from Ωp by ~Jg ė(0)/λg² / (Jp/λp + Jg λp/λg²). The tacho reads the nominal
    // rotation Ωp τ plus the pinion's vibration about the rigid-body rotation.
    let (lp, lg) = (model.lambda_p_m, model.lambda_g_m);
    let (jp, jg) = (model.j_p_kg_m2, model.j_g_kg_m2);
    let omega_p = op.pinion_rad_s();
    let wp2 = 2.0 * omega_p;
    let mut rigid: Option<(f64, f64)> = None;
    run_with(&model, &op, tau_end, |sys, tk, y, exc| {
        let (x, xd) = sys.relative(y, exc);
        let f = sys.mesh.force_n(x, xd, exc);
        let (th0, w_mean) = *rigid.get_or_insert_with(|| {
            let c = jp * y[1] / lp + jg * y[3] / lg;
            (y[0], c / (jp / lp + jg * lp / (lg * lg)))
        });
        let q = Quantities {
            f_dyn_n: f - mean_mesh_force_n(&model, exc),
            tp_nm: exc.tp_nm * (1.0 + beta * (wp2 * tk).sin()),
            tg_nm: exc.tg_nm,
            theta_rel_rad: y[0] - th0 - (w_mean - omega_p) * tk,
            contact: f64::from(sys.mesh.contact(x).code()),
        };
        chain.on_model(tk, q);
    })?;
    // Flush the tacho's last rendered samples.
    while chain.tacho.rendered < chain.next_j {
        let v = chain.tacho.render_next();
        chain.dec[CH_TACHO].push(v);
    }
    let contacts = chain.contacts.clone();
    let mut data: Vec<Vec<f64>> = chain
        .dec
        .into_iter()
        .map(|d| {
            let mut v = d.finish();
            // A channel not rendered (lean) finishes empty: it reads as zero.
            v.resize(n_out_frames, 0.0);
            v
        })
        .collect();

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
    for (ch, v) in data.iter_mut().enumerate() {
        let s = noise_rms[ch] * cfg.noise_scale;
        if s > 0.0 {
            for x in v.iter_mut() {
                let z: f64 = rng_noise.sample(StandardNormal);
                *x += s * z;
            }
        }
    }

    // Channel specs: paper bench names and kinds, the housing's positions and sensitivities,
    // full scale from the peak with headroom.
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
    let mut channels = Vec::with_capacity(N_CH);
    let mut channel_truth = Vec::with_capacity(N_CH);
    for (ch, (spec0, samples)) in bench.channels.iter().zip(data).enumerate() {
        let peak = samples.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let mean = samples.iter().sum::<f64>() / samples.len().max(1) as f64;
        let rms = (samples.iter().map(|x| (x - mean).powi(2)).sum::<f64>()
            / samples.len().max(1) as f64)
            .sqrt();
        let mut spec = spec0.clone();
        spec.sensitivity = sens[ch];
        spec.full_scale = nice_ceil(peak * housing.headroom * sens[ch]);
        spec.position = Some(positions[ch].clone());
        if spec.kind == ChannelKind::Tacho {
            spec.pulses_per_rev = Some(t.pulses_per_rev);
            spec.shaft = Some(Shaft::Pinion);
        }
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
    let load_ratio = if tg_ratio.is_finite() {
        tg_ratio
    } else {
        f64::NAN
    };
    let phases = phases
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
                    0.5 * model.load_torque_nm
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
        backlash_mm: model.backlash_m * 1e3,
        torque_ripple_beta: beta,
        drift_phase_rad: drift_phi,
        mesh_hz: f64::from(model.z_pinion) * cfg.speed_rpm / 60.0,
        load_ratio,
        phases,
        channels: channel_truth,
        model,
        housing: housing.clone(),
        elapsed_s: started.elapsed().as_secs_f64(),
    };
    Ok(Synthesis { recording, truth })
}

impl Synthesis {
    /// Writes the recording to `path` in `format`, its sidecar `<stem>.toml` (unless
    /// [`Sidecar::Omit`]) and the ground truth `<stem>.truth.json`.
    ///
    /// # Errors
    /// [`Error::Io`] and the writers' errors; [`Error::InvalidArgument`] for [`Sidecar::Omit`] with
    /// PCM16 (no sidecar means no scaling, so the samples would clip at ±1) or with a tacho that is
    /// not 1 pulse/rev (the assumed layout says 1).
    pub fn write(
        &self,
        path: &Path,
        format: SynthFormat,
        sidecar: Sidecar,
    ) -> Result<WrittenFiles> {
        let mut rec = self.recording.clone();
        rec.source = path.to_path_buf();
        if sidecar == Sidecar::Omit {
            if format == SynthFormat::Pcm16 {
                return Err(Error::InvalidArgument {
                    name: "format without sidecar".into(),
                    value: "pcm16".into(),
                    allowed: "float32 or csv (the assumed layout has full scale 1)".into(),
                });
            }
            if self.truth.housing.tacho.pulses_per_rev != 1 {
                return Err(Error::InvalidArgument {
                    name: "tacho.pulses_per_rev without sidecar".into(),
                    value: self.truth.housing.tacho.pulses_per_rev.to_string(),
                    allowed: "1 (the assumed paper bench layout)".into(),
                });
            }
            for c in &mut rec.channels {
                c.spec.sensitivity = 1.0;
                c.spec.full_scale = 1.0;
            }
        }
        match format {
            SynthFormat::Pcm16 => write_wav(path, &rec, WavSampleFormat::Pcm16)?,
            SynthFormat::Float32 => write_wav(path, &rec, WavSampleFormat::Float32)?,
            SynthFormat::Csv => write_csv(path, &rec, true)?,
        }
        let sidecar_path = match sidecar {
            Sidecar::Write => Some(rec.channel_map().write_sidecar(path)?),
            Sidecar::Omit => None,
        };
        let truth_path = truth_path_for(path);
        let json = serde_json::to_string_pretty(&self.truth).map_err(|e| Error::Serialize {
            path: truth_path.clone(),
            what: "ground truth".into(),
            detail: e.to_string(),
        })?;
        std::fs::write(&truth_path, json + "\n").map_err(|e| Error::io(&truth_path, e))?;
        Ok(WrittenFiles {
            recording: path.to_path_buf(),
            sidecar: sidecar_path,
            truth: truth_path,
        })
    }
}

/// `<stem>.truth.json` beside a recording.
pub fn truth_path_for(recording: &Path) -> PathBuf {
    let side = ChannelMap::sidecar_path_for(recording);
    side.with_extension("truth.json")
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
    fn streaming_decimator_matches_whole_signal_decimate() {
        let fir = AntiAliasFir::for_factor(50);
        for n in [1usize, 49, 50, 51, 3000, 12_345] {
            let x: Vec<f64> = (0..n)
                .map(|i| (i as f64 * 0.013).sin() + 0.3 * (i as f64 * 0.41).cos() + 2.0)
                .collect();
            let want = fir.decimate(&x);
            let mut d = StreamDecimator::new(fir.taps.as_slice().into(), fir.factor, 0, want.len());
            for &v in &x {
                d.push(v);
            }
            let got = d.finish();
            assert_eq!(got.len(), want.len(), "n = {n}");
            for (a, b) in got.iter().zip(&want) {
                assert!((a - b).abs() < 1e-12, "n = {n}: {a} vs {b}");
            }
        }
    }

    /// The decimator before batching: one [`dot`] per output over the edge-extended signal.
    fn reference_decimate(taps: &[f64], factor: usize, x: &[f64]) -> Vec<f64> {
        let half = (taps.len() - 1) / 2;
        let at = |i: isize| x[i.clamp(0, x.len() as isize - 1) as usize];
        (0..x.len().div_ceil(factor))
            .map(|k| {
                let c = (k * factor) as isize;
                let w: Vec<f64> = (c - half as isize..=c + half as isize).map(at).collect();
                dot(taps, &w)
            })
            .collect()
    }

    #[test]
    fn batched_decimator_is_bit_identical_to_one_dot_per_output() {
        for factor in [25usize, 50] {
            let fir = AntiAliasFir::for_factor(factor);
            for n in [1usize, 24, 25, 26, 3000, 12_345, 40_000] {
                let smooth: Vec<f64> = (0..n)
                    .map(|i| (i as f64 * 0.0137).sin() + 0.3 * (i as f64 * 0.41).cos() + 2.0)
                    .collect();
                // A pulse train with exact zeros (the tacho's skip path), starting high or low.
                let pulses = |phase: usize| -> Vec<f64> {
                    (0..n)
                        .map(|i| match (i + phase) % 1000 {
                            0..=399 => 5.0 - 1e-3 * (i % 7) as f64,
                            400 => 2.5,
                            _ => 0.0,
                        })
                        .collect()
                };
                for (x, sparse) in [(smooth, false), (pulses(0), true), (pulses(500), true)] {
                    let mut d = StreamDecimator::new(fir.taps.as_slice().into(), factor, 0, 0);
                    if sparse {
                        d.nonzero = Some(VecDeque::new());
                    }
                    for &v in &x {
                        d.push(v);
                    }
                    let got = d.finish();
                    let want = reference_decimate(&fir.taps, factor, &x);
                    assert_eq!(got.len(), want.len(), "n = {n}");
                    for (k, (a, b)) in got.iter().zip(&want).enumerate() {
                        assert_eq!(a.to_bits(), b.to_bits(), "{factor}, n = {n}, k = {k}");
                    }
                }
            }
        }
    }

    #[test]
    fn cascade_decimator_follows_the_single_stage_to_its_passband_match() {
        // A 300 Hz + 1.5 kHz tone pair at 100 kHz, decimated by 25: the cascade and the single
        // stage differ by their gain difference there (≤ 4e-6, see TwoStageFir), edges included.
        let (factor, fs) = (25usize, 100_000.0);
        let fir = AntiAliasFir::for_factor(factor);
        let two = TwoStageFir::for_factor(factor).expect("25 = 5 × 5");
        let x: Vec<f64> = (0..60_000)
            .map(|i| {
                let t = i as f64 / fs;
                1.0 + (2.0 * PI * 300.0 * t).sin() + 0.5 * (2.0 * PI * 1500.0 * t).cos()
            })
            .collect();
        let want = reference_decimate(&fir.taps, factor, &x);
        let mut d = CascadeDecimator::new(&two, 0);
        for &v in &x {
            d.push(v);
        }
        let got = d.finish();
        assert_eq!(got.len(), want.len());
        let err = got
            .iter()
            .zip(&want)
            .fold(0.0f64, |e, (a, b)| e.max((a - b).abs()));
        assert!(err < 1e-5, "{err:e}");
    }

    #[test]
    fn delay_line_delays_by_a_fractional_number_of_steps() {
        let mut d = DelayLine::new(2.25);
        let out: Vec<f64> = (0..8).map(|i| d.step(i as f64)).collect();
        // x(n) = n, so x(n − 2.25) = n − 2.25 once the signal has arrived; zero before the start.
        assert_eq!(out[0], 0.0);
        for (n, y) in out.iter().enumerate().skip(3) {
            assert!((y - (n as f64 - 2.25)).abs() < 1e-12, "{n}: {y}");
        }
    }

    #[test]
    fn mode_filter_accelerance_tends_to_one_over_modal_mass() {
        // Far above resonance a/F → 1/m: a step in F gives an acceleration jump of 1/m.
        let m = HousingMode {
            name: "t".into(),
            frequency_hz: 1000.0,
            damping_ratio: 0.03,
            modal_mass_kg: 4.0,
        };
        let mut f = mode_filter(&m, 5e-6);
        let [a, _] = f.step(1.0);
        assert!((a - 0.25).abs() < 0.01, "{a}");
    }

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
