//! `simulate`: one run of the gear model, as `axlediag simulate` runs it — the time history
//! (timeseries.csv's columns, as arrays) and the summary (summary.json's keys: the model as
//! used, the operating point, the steady-state descriptors with the regime, Poincaré points and
//! largest Lyapunov exponent).

use std::path::PathBuf;

use axlediag::model::chaos::{self, Lyapunov};
use axlediag::model::stream::simulate_streamed;
use axlediag::model::{CycleKind, GearModel, OperatingPoint, Sample, TorqueSchedule};
use numpy::PyArray1;
use numpy::ndarray::Array2;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert;
use crate::errors::{OrPyErr, invalid};
use crate::files;

/// A library enum from its serde name (`drive-coast-float`, `moderate`): the message lists the
/// names there are.
pub fn parse_name<T: serde::de::DeserializeOwned>(what: &str, name: &str) -> PyResult<T> {
    serde_json::from_value(serde_json::Value::String(name.into()))
        .map_err(|e| invalid(what, format!("{name:?}"), &e.to_string()))
}

/// The time-history columns of a run, filled row by row.
#[derive(Default)]
struct Columns {
    t_s: Vec<f64>,
    theta_p_rad: Vec<f64>,
    thetadot_p_rad_s: Vec<f64>,
    theta_g_rad: Vec<f64>,
    thetadot_g_rad_s: Vec<f64>,
    x_m: Vec<f64>,
    xdot_m_s: Vec<f64>,
    xddot_m_s2: Vec<f64>,
    force_n: Vec<f64>,
    contact: Vec<i8>,
    torque_in_nm: Vec<f64>,
}

impl Columns {
    fn with_capacity(rows: usize) -> Columns {
        let v = || Vec::with_capacity(rows);
        Columns {
            t_s: v(),
            theta_p_rad: v(),
            thetadot_p_rad_s: v(),
            theta_g_rad: v(),
            thetadot_g_rad_s: v(),
            x_m: v(),
            xdot_m_s: v(),
            xddot_m_s2: v(),
            force_n: v(),
            contact: Vec::with_capacity(rows),
            torque_in_nm: v(),
        }
    }

    fn push(&mut self, s: &Sample) {
        self.t_s.push(s.t_s);
        self.theta_p_rad.push(s.theta_p_rad);
        self.thetadot_p_rad_s.push(s.thetadot_p_rad_s);
        self.theta_g_rad.push(s.theta_g_rad);
        self.thetadot_g_rad_s.push(s.thetadot_g_rad_s);
        self.x_m.push(s.x_m);
        self.xdot_m_s.push(s.xdot_m_s);
        self.xddot_m_s2.push(s.xddot_m_s2);
        self.force_n.push(s.force_n);
        self.contact.push(s.contact.code());
        self.torque_in_nm.push(s.torque_in_nm);
    }

    /// Into `d` under timeseries.csv's column names; `contact` is 1 drive, 0 separated, −1 back.
    fn into_dict(self, d: &Bound<'_, PyDict>) -> PyResult<()> {
        let py = d.py();
        for (name, v) in [
            ("t_s", self.t_s),
            ("theta_p_rad", self.theta_p_rad),
            ("thetadot_p_rad_s", self.thetadot_p_rad_s),
            ("theta_g_rad", self.theta_g_rad),
            ("thetadot_g_rad_s", self.thetadot_g_rad_s),
            ("x_m", self.x_m),
            ("xdot_m_s", self.xdot_m_s),
            ("xddot_m_s2", self.xddot_m_s2),
            ("force_n", self.force_n),
            ("torque_in_nm", self.torque_in_nm),
        ] {
            d.set_item(name, convert::column(py, v))?;
        }
        d.set_item("contact", PyArray1::from_vec(py, self.contact))?;
        Ok(())
    }
}

/// The model of a call: the file (or the bundled model) with the backlash and error profile
/// overrides of `axlediag simulate --backlash-mm --error-profile`.
pub fn model_with(
    model: Option<PathBuf>,
    backlash_mm: Option<f64>,
    error_profile: Option<&str>,
) -> PyResult<GearModel> {
    let mut m = files::gear_model(model.as_deref()).py()?;
    if let Some(b) = backlash_mm {
        m = m.with_backlash_m(b * 1e-3).py()?;
    }
    if let Some(p) = error_profile {
        m = m.with_error_profile(p).py()?;
    }
    Ok(m)
}

/// Runs the gear model (the GIL released meanwhile); see `axlediag.simulate`.
#[pyfunction]
#[pyo3(signature = (model=None, speed_rpm=1311.0, torque_nm=284.0, backlash_mm=None, duration_s=1.0, cycle="constant", transient_s=None, decimate=1, lyapunov=true, error_profile=None))]
#[allow(clippy::too_many_arguments)]
pub fn simulate<'py>(
    py: Python<'py>,
    model: Option<PathBuf>,
    speed_rpm: f64,
    torque_nm: f64,
    backlash_mm: Option<f64>,
    duration_s: f64,
    cycle: &str,
    transient_s: Option<f64>,
    decimate: usize,
    lyapunov: bool,
    error_profile: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    let model = model_with(model, backlash_mm, error_profile)?;
    let kind: CycleKind = parse_name("cycle", cycle)?;
    // The CLI's bounds on --duration-s and --transient-s.
    if !(duration_s.is_finite() && duration_s > 0.0 && duration_s <= 3600.0) {
        return Err(invalid(
            "duration_s",
            axlediag::error::fmt_num(duration_s),
            "0 < duration_s ≤ 3600 s",
        ));
    }
    let transient_s = transient_s.unwrap_or(0.5 * duration_s);
    if !(transient_s.is_finite() && (0.0..=duration_s).contains(&transient_s)) {
        return Err(invalid(
            "transient_s",
            axlediag::error::fmt_num(transient_s),
            "0 ≤ transient_s ≤ duration_s s",
        ));
    }
    if decimate == 0 {
        return Err(invalid(
            "decimate",
            0,
            "a factor >= 1 (1: every integration step)",
        ));
    }
    let op = OperatingPoint::new(
        speed_rpm,
        TorqueSchedule::named(kind, torque_nm, duration_s),
    )
    .py()?
    .with_speed_profile(kind.speed_profile(speed_rpm, duration_s));
    let steps = axlediag::model::stream::check_recorded_steps(duration_s, model.step_s()).py()?;
    let (cols, desc) = py
        .detach(|| {
            let mut cols = Columns::with_capacity(steps / decimate + 2);
            let run = simulate_streamed(&model, &op, (duration_s, transient_s), decimate, |s| {
                cols.push(s);
                Ok(())
            })?;
            let desc = chaos::finish_case(
                run.descriptors,
                &model,
                &op,
                (transient_s, duration_s),
                if lyapunov {
                    Lyapunov::Compute
                } else {
                    Lyapunov::Skip
                },
            )?;
            Ok((cols, desc))
        })
        .py()?;
    let d = PyDict::new(py);
    cols.into_dict(&d)?;
    d.set_item("sample_rate_hz", 1.0 / model.step_s() / decimate as f64)?;
    // summary.json's keys.
    d.set_item("axlediag_version", axlediag_version())?;
    d.set_item("model", convert::serialized(py, &model)?)?;
    d.set_item("operating_point", convert::serialized(py, &op)?)?;
    d.set_item("duration_s", duration_s)?;
    d.set_item("transient_s", transient_s)?;
    d.set_item("mesh_hz", f64::from(model.z_pinion()) * op.pinion_hz())?;
    d.set_item("equivalent_mass_kg", model.equivalent_mass_kg())?;
    d.set_item("mesh_natural_hz", model.mesh_natural_hz())?;
    d.set_item("max_stable_step_us", model.max_stable_step_s() * 1e6)?;
    let descriptors = convert::serialized(py, &desc)?;
    descriptors.set_item("regime_label", desc.regime.label())?;
    let points: Vec<f64> = desc.poincare.iter().flatten().copied().collect();
    let points = Array2::from_shape_vec((desc.poincare.len(), 2), points)
        .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?;
    descriptors.set_item("poincare", numpy::PyArray2::from_owned_array(py, points))?;
    d.set_item("descriptors", descriptors)?;
    Ok(d)
}

/// The library's version, as the CLI's JSON files state it.
pub fn axlediag_version() -> &'static str {
    // The bindings are versioned with the library (python/Cargo.toml follows Cargo.toml).
    env!("CARGO_PKG_VERSION")
}
