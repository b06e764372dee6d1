//! `analyze`: a recording's features (the `features` object of the CLI's features.json, key
//! for key), per-block features (blocks.csv's rows), and the mean spectra and order spectra as
//! numpy arrays. The kinematics are found as `axlediag analyze` finds them.

use std::path::PathBuf;

use axlediag::features::{Analysis, TEETH_RANGE};
use axlediag::{BlockOptions, FeatureOptions, Kinematics, analyze_recording};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert;
use crate::errors::{OrPyErr, invalid};
use crate::files;
use crate::recording::PyRecording;

/// Teeth counts and tacho pulses: the model's teeth (`model`, else the bundled model), each
/// overridden by `pinion_teeth`/`gear_teeth`; with `pinion_teeth` and no model, Z2 unknown
/// unless given (as `axlediag analyze --pinion-teeth`).
fn kinematics(
    model: Option<PathBuf>,
    pinion_teeth: Option<u32>,
    gear_teeth: Option<u32>,
    pulses_per_rev: Option<u32>,
) -> PyResult<Kinematics> {
    let (lo, hi) = TEETH_RANGE;
    for (name, z) in [("pinion_teeth", pinion_teeth), ("gear_teeth", gear_teeth)] {
        if let Some(z) = z
            && !(lo..=hi).contains(&z)
        {
            return Err(invalid(name, z, &format!("{lo} ≤ teeth ≤ {hi}")));
        }
    }
    if pulses_per_rev == Some(0) {
        return Err(invalid("pulses_per_rev", 0, ">= 1 pulse per revolution"));
    }
    let (zp, zg) = match (&model, pinion_teeth) {
        (None, Some(z)) => (z, None),
        _ => {
            let m = files::gear_model(model.as_deref()).py()?;
            (m.z_pinion(), Some(m.z_gear()))
        }
    };
    Ok(Kinematics {
        z_pinion: pinion_teeth.unwrap_or(zp),
        z_gear: gear_teeth.or(zg),
        pulses_per_rev,
    })
}

/// The options of one `analyze` call.
fn options(
    model: Option<PathBuf>,
    teeth: (Option<u32>, Option<u32>),
    pulses_per_rev: Option<u32>,
    speed_rpm: Option<f64>,
    (block_s, hop_s): (f64, Option<f64>),
) -> PyResult<(FeatureOptions, BlockOptions)> {
    let kin = kinematics(model, teeth.0, teeth.1, pulses_per_rev)?;
    Ok((
        FeatureOptions {
            speed_rpm_hint: speed_rpm,
            ..FeatureOptions::new(kin)
        },
        BlockOptions {
            block_s,
            hop_s: hop_s.unwrap_or(block_s),
        },
    ))
}

/// The analysis as a dict: `features`, `blocks`, `spectrum_freq_hz`, `spectra`,
/// `spectrum_units`, `order_spectra`, `speed_profile_t_s`, `speed_profile_rpm`, `run_up`,
/// `spectrum_frame_len`. The arrays take the analysis' buffers (no copy).
fn to_dict(py: Python<'_>, a: Analysis) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("features", convert::serialized(py, &a.features)?)?;
    d.set_item("blocks", convert::serialized(py, &a.blocks)?)?;
    d.set_item("run_up", convert::serialized(py, &a.run_up)?)?;
    d.set_item("spectrum_frame_len", a.spectrum_frame_len)?;
    d.set_item("spectrum_freq_hz", convert::column(py, a.spectrum_freq_hz))?;
    let (spectra, units) = (PyDict::new(py), PyDict::new(py));
    for s in a.spectra {
        units.set_item(&s.channel, s.unit)?;
        spectra.set_item(s.channel, convert::column(py, s.amplitude))?;
    }
    d.set_item("spectra", spectra)?;
    d.set_item("spectrum_units", units)?;
    let orders = PyDict::new(py);
    for s in a.order_spectra {
        let o = PyDict::new(py);
        o.set_item("order", convert::column(py, s.order))?;
        o.set_item("amplitude", convert::column(py, s.amplitude))?;
        orders.set_item(s.channel, o)?;
    }
    d.set_item("order_spectra", orders)?;
    let (t, rpm): (Vec<f64>, Vec<f64>) = a.speed_profile_rpm.into_iter().unzip();
    d.set_item("speed_profile_t_s", convert::column(py, t))?;
    d.set_item("speed_profile_rpm", convert::column(py, rpm))?;
    Ok(d)
}

/// Analyses a recording block by block (the GIL released meanwhile); see `axlediag.analyze`.
#[pyfunction]
#[pyo3(signature = (rec, model=None, pinion_teeth=None, gear_teeth=None, pulses_per_rev=None, speed_rpm=None, block_s=10.0, hop_s=None))]
#[allow(clippy::too_many_arguments)]
pub fn analyze<'py>(
    py: Python<'py>,
    rec: &Bound<'py, PyRecording>,
    model: Option<PathBuf>,
    pinion_teeth: Option<u32>,
    gear_teeth: Option<u32>,
    pulses_per_rev: Option<u32>,
    speed_rpm: Option<f64>,
    block_s: f64,
    hop_s: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let (fopts, bopts) = options(
        model,
        (pinion_teeth, gear_teeth),
        pulses_per_rev,
        speed_rpm,
        (block_s, hop_s),
    )?;
    let r = &rec.get().rec;
    let a = py.detach(|| analyze_recording(r, &fopts, &bopts)).py()?;
    to_dict(py, a)
}

/// Wall-clock seconds of `repeats` calls of the library's `analyze_recording` on `rec` with
/// `analyze`'s default options, timed inside Rust (no Python in the loop): the reference of
/// the bindings' overhead (`tools/python_overhead.py`).
#[pyfunction]
#[pyo3(name = "_analyze_rust_seconds", signature = (rec, repeats))]
pub fn bench_analyze_rust_s(
    py: Python<'_>,
    rec: &Bound<'_, PyRecording>,
    repeats: usize,
) -> PyResult<Vec<f64>> {
    let (fopts, bopts) = options(None, (None, None), None, None, (10.0, None))?;
    let r = &rec.get().rec;
    py.detach(|| {
        (0..repeats)
            .map(|_| {
                let t0 = std::time::Instant::now();
                let a = analyze_recording(r, &fopts, &bopts)?;
                // Dropping the result is part of a call's cost from Python too.
                drop(std::hint::black_box(a));
                Ok(t0.elapsed().as_secs_f64())
            })
            .collect::<axlediag::Result<Vec<f64>>>()
    })
    .py()
}
