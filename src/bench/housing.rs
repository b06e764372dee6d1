//! The bench's housing and sensor model (`models/housing-*.toml`): the housing's structural
//! modes and transfer path, the accelerometers, microphones, torque flanges and tachometer in the
//! paper bench layout; the file schema and its validation.

use crate::error::{BenchError, ModelError};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::hash::fnv1a64;
use crate::ingest::{ChannelKind, ChannelMap};
use crate::model::params::file::check as hparam;

/// Speed of sound in air at 20 °C, m/s.
pub const SPEED_OF_SOUND_M_S: f64 = 343.0;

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
        return Err(Error::Model(ModelError::ModelParam {
            path: path.to_path_buf(),
            key: key.to_string(),
            value: format!("{} values", gains.len()),
            allowed: format!("{modes} values, one per [[mode]]"),
        }));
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
    /// [`Error::Io`], [`ModelError::ModelSyntax`] for bad TOML or unknown keys, [`ModelError::ModelParam`]
    /// for a value out of range, [`BenchError::HousingLayout`] when the sensors do not match the paper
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
        let f: HousingFile = toml::from_str(text).map_err(|e| {
            Error::Model(ModelError::ModelSyntax {
                path: path.to_path_buf(),
                detail: e.to_string(),
            })
        })?;
        if f.mode.is_empty() || f.mode.len() > 16 {
            return Err(Error::Model(ModelError::ModelParam {
                path: path.to_path_buf(),
                key: "mode".into(),
                value: format!("{} modes", f.mode.len()),
                allowed: "1 to 16 [[mode]] tables".into(),
            }));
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
                Err(Error::Bench(BenchError::HousingLayout {
                    path: path.to_path_buf(),
                    what: what.to_string(),
                    expected: expected.join(", "),
                    got: got.join(", "),
                }))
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
