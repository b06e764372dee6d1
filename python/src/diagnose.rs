//! `diagnose` and `identify`: a recording against the signature libraries of the model (the
//! population's, or an identified axle's), and an axle's own model from its calibration run —
//! what `axlediag diagnose` writes to diagnosis.json (its `diagnosis` object) and what
//! `axlediag identify` writes to the axle model file.

use std::path::PathBuf;

use axlediag::diagnose::{DiagnoseOptions, default_cache_dir};
use axlediag::identify::IdentifyOptions;
use axlediag::progress::Progress;
use pyo3::prelude::*;

use crate::convert;
use crate::errors::{OrPyErr, invalid};
use crate::files::LibraryFiles;
use crate::recording::PyRecording;

/// Diagnoses a recording (the GIL released meanwhile); see `axlediag.diagnose`.
#[pyfunction]
#[pyo3(signature = (rec, axle=None, model=None, housing=None, wear_model=None, signatures=None, cache_dir=None, cache=true))]
#[allow(clippy::too_many_arguments)]
pub fn diagnose<'py>(
    py: Python<'py>,
    rec: &Bound<'py, PyRecording>,
    axle: Option<PathBuf>,
    model: Option<PathBuf>,
    housing: Option<PathBuf>,
    wear_model: Option<PathBuf>,
    signatures: Option<PathBuf>,
    cache_dir: Option<PathBuf>,
    cache: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let files = LibraryFiles {
        model,
        housing,
        wear: wear_model,
        signatures,
        axle,
    };
    let opts = DiagnoseOptions {
        // The CLI's cache (`AXLEDIAG_CACHE`, else the user's cache folder): libraries built
        // by either are read by the other.
        cache_dir: cache.then(|| cache_dir.unwrap_or_else(default_cache_dir)),
        progress: Progress::none(),
    };
    let r = &rec.get().rec;
    let d = py
        .detach(|| {
            let ctx = files.context()?;
            axlediag::diagnose(r, &ctx, &opts)
        })
        .py()?;
    convert::serialized(py, &d)
}

/// Identifies an axle's model from its calibration recording (the GIL released meanwhile);
/// see `axlediag.identify`.
#[pyfunction]
#[pyo3(signature = (rec, backlash_mm=None, out=None, model=None, housing=None, wear_model=None, signatures=None))]
#[allow(clippy::too_many_arguments)]
pub fn identify<'py>(
    py: Python<'py>,
    rec: &Bound<'py, PyRecording>,
    backlash_mm: Option<f64>,
    out: Option<PathBuf>,
    model: Option<PathBuf>,
    housing: Option<PathBuf>,
    wear_model: Option<PathBuf>,
    signatures: Option<PathBuf>,
) -> PyResult<Bound<'py, PyAny>> {
    // `axlediag identify --backlash-mm`'s range.
    if let Some(b) = backlash_mm
        && !(b.is_finite() && (1e-3..=1.0).contains(&b))
    {
        return Err(invalid(
            "backlash_mm",
            axlediag::error::fmt_num(b),
            "0.001 ≤ backlash_mm ≤ 1 mm",
        ));
    }
    let files = LibraryFiles {
        model,
        housing,
        wear: wear_model,
        signatures,
        axle: None,
    };
    let opts = IdentifyOptions {
        backlash_mm,
        ..IdentifyOptions::default()
    };
    let r = &rec.get().rec;
    let m = py
        .detach(|| {
            let ctx = files.context()?;
            let m = axlediag::identify::identify(r, &ctx, &opts)?;
            if let Some(p) = &out {
                m.save(p)?;
            }
            Ok(m)
        })
        .py()?;
    convert::serialized(py, &m)
}
