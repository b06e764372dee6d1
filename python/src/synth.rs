//! `synth`: the virtual bench — a bench-like 11-channel recording from the gear model, with its
//! ground truth (truth.json's keys), as `axlediag synth` makes one (in memory: float samples,
//! not a 16-bit file's).

use std::path::PathBuf;

use axlediag::bench::{SpeedDrift, SynthConfig, synthesize};
use axlediag::model::{CycleKind, WearClass};
use pyo3::prelude::*;

use crate::convert;
use crate::errors::OrPyErr;
use crate::files;
use crate::recording::PyRecording;
use crate::simulate::{model_with, parse_name};

/// Synthesizes one bench recording (the GIL released meanwhile); see `axlediag.synth`.
#[pyfunction]
#[pyo3(signature = (speed_rpm=2304.0, torque_nm=153.0, cycle="drive-coast-float", duration_s=None, wear=None, backlash_mm=None, seed=7, rate_hz=4000.0, drift_percent=0.0, drift_period_s=4.0, noise_scale=1.0, torque_ripple_beta=None, model=None, housing=None, wear_model=None))]
#[allow(clippy::too_many_arguments)]
pub fn synth<'py>(
    py: Python<'py>,
    speed_rpm: f64,
    torque_nm: f64,
    cycle: &str,
    duration_s: Option<f64>,
    wear: Option<&str>,
    backlash_mm: Option<f64>,
    seed: u64,
    rate_hz: f64,
    drift_percent: f64,
    drift_period_s: f64,
    noise_scale: f64,
    torque_ripple_beta: Option<f64>,
    model: Option<PathBuf>,
    housing: Option<PathBuf>,
    wear_model: Option<PathBuf>,
) -> PyResult<(PyRecording, Bound<'py, PyAny>)> {
    let base = model_with(model, backlash_mm, None)?;
    let housing = files::housing(housing.as_deref()).py()?;
    let wear_model = files::wear(wear_model.as_deref()).py()?;
    let class: Option<WearClass> = wear.map(|w| parse_name("wear", w)).transpose()?;
    let cycle: CycleKind = parse_name("cycle", cycle)?;
    let level = wear_model.level(class, backlash_mm).py()?;
    let model = level.apply(&base, &wear_model.base_error_profile).py()?;
    let cfg = SynthConfig {
        speed_rpm,
        torque_nm,
        cycle,
        // `axlediag synth`'s default lengths.
        duration_s: duration_s.unwrap_or(match cycle {
            CycleKind::RunUp => 22.0,
            CycleKind::Calibration => 36.0,
            _ => 10.0,
        }),
        seed,
        drift: SpeedDrift {
            amplitude_percent: drift_percent,
            period_s: drift_period_s,
        },
        noise_scale,
        torque_ripple_beta,
        sample_rate_hz: rate_hz,
        ..SynthConfig::default()
    };
    let s = py
        .detach(|| synthesize(&model, &housing, Some(&level), &cfg))
        .py()?;
    let truth = convert::serialized(py, &s.truth)?;
    Ok((PyRecording { rec: s.recording }, truth))
}
