//! `Recording`: a recording held by the library (samples in physical SI units), read from a
//! file by `read_recording` or built from numpy arrays by `Recording.from_arrays`. Its channels
//! are shown to Python as read-only float64 views of the library's own buffers (no copy); the
//! object is immutable, so a view never outlives or races the memory it shows.

use std::path::{Path, PathBuf};

use axlediag::ingest::{ChannelMap, ChannelSpec, LayoutSource, SAMPLE_RATE_RANGE_HZ};
use axlediag::{Channel, ChannelKind, ReadOptions, Recording};
use numpy::ndarray::ArrayView1;
use numpy::{AllowTypeChange, PyArray1, PyArrayLike1};
use pyo3::exceptions::PyKeyError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::convert;
use crate::errors::{OrPyErr, invalid};

/// A multi-channel recording with uniform sampling, in physical units.
#[pyclass(frozen, name = "Recording", module = "axlediag")]
pub struct PyRecording {
    /// The library's recording; never changed once built (the class is frozen).
    pub rec: Recording,
}

impl PyRecording {
    fn index(&self, name: &str) -> PyResult<usize> {
        self.rec
            .channels
            .iter()
            .position(|c| c.spec.name == name)
            .ok_or_else(|| {
                PyKeyError::new_err(format!(
                    "no channel `{name}`; the recording has {}",
                    self.names().join(", ")
                ))
            })
    }

    fn names(&self) -> Vec<String> {
        self.rec
            .channels
            .iter()
            .map(|c| c.spec.name.clone())
            .collect()
    }
}

/// Channel `i` of `slf` as a read-only float64 array over the recording's own buffer.
fn view<'py>(slf: &Bound<'py, PyRecording>, i: usize) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let samples = slf.get().rec.channels[i].samples.as_slice();
    let v = ArrayView1::from(samples);
    // SAFETY: the buffer belongs to the frozen `slf`, which the array holds as its base object,
    // so it lives as long as the array and is never moved, resized or written by Rust; the
    // array is made read-only before Python sees it, so Python cannot write it either.
    let a = unsafe { PyArray1::borrow_from_array(&v, slf.clone().into_any()) };
    let kwargs = PyDict::new(slf.py());
    kwargs.set_item("write", false)?;
    a.call_method("setflags", (), Some(&kwargs))?;
    Ok(a)
}

#[pymethods]
impl PyRecording {
    /// Builds a recording from arrays a caller already holds (one copy into the recording).
    #[staticmethod]
    #[pyo3(signature = (arrays, rate_hz, kinds=None, units=None, pulses_per_rev=None, axle_serial=None, start_time=None))]
    #[allow(clippy::too_many_arguments)]
    fn from_arrays(
        py: Python<'_>,
        arrays: &Bound<'_, PyAny>,
        rate_hz: f64,
        kinds: Option<&Bound<'_, PyDict>>,
        units: Option<&Bound<'_, PyDict>>,
        pulses_per_rev: Option<&Bound<'_, PyDict>>,
        axle_serial: Option<String>,
        start_time: Option<String>,
    ) -> PyResult<PyRecording> {
        let (lo, hi) = SAMPLE_RATE_RANGE_HZ;
        if !(rate_hz.is_finite() && (lo..=hi).contains(&rate_hz)) {
            return Err(invalid(
                "rate_hz",
                axlediag::error::fmt_num(rate_hz),
                &format!("{lo} ≤ rate_hz ≤ {hi} Hz"),
            ));
        }
        let mut specs = Vec::new();
        let mut columns = Vec::new();
        for item in arrays.call_method0("items")?.try_iter()? {
            let (name, data): (String, Bound<'_, PyAny>) = item?.extract()?;
            let kind = match kinds.map(|k| k.get_item(&name)).transpose()?.flatten() {
                Some(k) => {
                    let k: String = k.extract()?;
                    ChannelKind::from_name(&k).ok_or_else(|| {
                        invalid(
                            &format!("kinds[{name:?}]"),
                            format!("{k:?}"),
                            "acceleration, torque, sound or tacho",
                        )
                    })?
                }
                // A channel of unstated kind is an accelerometer, as in a file without a map.
                None => ChannelKind::Acceleration,
            };
            let unit = match units.map(|u| u.get_item(&name)).transpose()?.flatten() {
                Some(u) => u.extract::<String>()?,
                None => kind.default_unit().to_string(),
            };
            let mut spec = ChannelSpec::new(name.clone(), kind, unit);
            spec.pulses_per_rev = pulses_per_rev
                .map(|p| p.get_item(&name))
                .transpose()?
                .flatten()
                .map(|p| p.extract::<u32>())
                .transpose()?;
            let arr: PyArrayLike1<'_, f64, AllowTypeChange> = data.extract().map_err(|_| {
                invalid(
                    &format!("arrays[{name:?}]"),
                    data.get_type().name().map_or("?".into(), |n| n.to_string()),
                    "a 1-D array of numbers",
                )
            })?;
            columns.push(arr.as_array().to_vec());
            specs.push(spec);
        }
        if let Some((first, rest)) = columns.split_first()
            && let Some(bad) = rest.iter().position(|c| c.len() != first.len())
        {
            return Err(invalid(
                &format!("arrays[{:?}]", specs[bad + 1].name),
                format!("{} samples", rest[bad].len()),
                &format!(
                    "as many samples as `{}` ({}): the channels share one clock",
                    specs[0].name,
                    first.len()
                ),
            ));
        }
        if columns.first().is_none_or(|c| c.is_empty()) {
            return Err(invalid(
                "arrays",
                format!("{} channels", columns.len()),
                "at least one channel with at least one sample",
            ));
        }
        let source = PathBuf::from("<arrays>");
        let map = ChannelMap {
            channels: specs,
            sample_rate_hz: Some(rate_hz),
            start_time: start_time.clone(),
            axle_serial: axle_serial.clone(),
            unstated_sensitivity: Vec::new(),
        };
        // The checks a channel map file gets: names, tacho pulses, roles, start time.
        py.detach(|| map.validate(&source)).py()?;
        Ok(PyRecording {
            rec: Recording {
                source: source.clone(),
                sample_rate_hz: rate_hz,
                start_time,
                axle_serial,
                // As the virtual bench labels its recordings: the caller stated the layout.
                layout: LayoutSource::Explicit(source),
                channels: map
                    .channels
                    .into_iter()
                    .zip(columns)
                    .map(|(spec, samples)| Channel { spec, samples })
                    .collect(),
            },
        })
    }

    /// Sample rate, Hz.
    #[getter]
    fn sample_rate_hz(&self) -> f64 {
        self.rec.sample_rate_hz
    }

    /// Samples per channel.
    #[getter]
    fn frames(&self) -> usize {
        self.rec.frames()
    }

    /// Duration, s (frames / rate).
    #[getter]
    fn duration_s(&self) -> f64 {
        self.rec.duration_s()
    }

    /// Channel names, in file order.
    #[getter(names)]
    fn py_names(&self) -> Vec<String> {
        self.names()
    }

    /// Channel kinds (`acceleration`, `torque`, `sound`, `tacho`), in file order.
    #[getter]
    fn kinds(&self) -> Vec<&'static str> {
        self.rec
            .channels
            .iter()
            .map(|c| c.spec.kind.as_str())
            .collect()
    }

    /// Physical units of the channels, in file order.
    #[getter]
    fn units(&self) -> Vec<String> {
        self.rec
            .channels
            .iter()
            .map(|c| c.spec.unit.clone())
            .collect()
    }

    /// File the recording was read from (`<arrays>` for `from_arrays`, empty for `synth`'s).
    #[getter]
    fn source(&self) -> String {
        self.rec.source.display().to_string()
    }

    /// Recording start time, RFC 3339, if known.
    #[getter]
    fn start_time(&self) -> Option<String> {
        self.rec.start_time.clone()
    }

    /// Serial number of the axle under test, if known.
    #[getter]
    fn axle_serial(&self) -> Option<String> {
        self.rec.axle_serial.clone()
    }

    /// Where the channel layout came from, as `analyze` reports it in features.json.
    #[getter]
    fn layout(&self) -> String {
        axlediag::report::analysis::layout_text(&self.rec.layout)
    }

    /// True when the layout was guessed rather than read from a channel map.
    #[getter]
    fn layout_assumed(&self) -> bool {
        self.rec.layout.is_assumed()
    }

    /// Each channel's description as its channel map states it: name, kind, unit, sensitivity,
    /// full_scale, position, pulses_per_rev, shaft, role.
    #[getter]
    fn specs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let specs = self
            .rec
            .channels
            .iter()
            .map(|c| convert::serialized(py, &c.spec))
            .collect::<PyResult<Vec<_>>>()?;
        PyList::new(py, specs)
    }

    /// The recording's channel map (what a sidecar TOML would hold), as a dict.
    #[getter]
    fn metadata<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        convert::serialized(py, &self.rec.channel_map())
    }

    /// Every channel by name: read-only float64 views of the samples (no copy).
    #[getter]
    fn channels<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(slf.py());
        for (i, c) in slf.get().rec.channels.iter().enumerate() {
            d.set_item(&c.spec.name, view(slf, i)?)?;
        }
        Ok(d)
    }

    /// Channel names (as a mapping's keys).
    fn keys(&self) -> Vec<String> {
        self.names()
    }

    fn __getitem__<'py>(slf: &Bound<'py, Self>, name: &str) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let i = slf.get().index(name)?;
        view(slf, i)
    }

    fn __contains__(&self, name: &str) -> bool {
        self.rec.channel(name).is_some()
    }

    fn __len__(&self) -> usize {
        self.rec.channels.len()
    }

    fn __iter__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(PyList::new(py, self.names())?.try_iter()?.into_any())
    }

    fn __repr__(&self) -> String {
        format!(
            "Recording({:?}, {} channels × {} samples at {} Hz, {:.3} s)",
            self.rec.source.display().to_string(),
            self.rec.channels.len(),
            self.rec.frames(),
            self.rec.sample_rate_hz,
            self.rec.duration_s()
        )
    }
}

/// Reads a whole recording (WAV, CSV, CSV.GZ, TDMS, UFF58, MDF4) into physical units.
#[pyfunction]
#[pyo3(signature = (path, channels=None, rate_hz=None))]
pub fn read_recording(
    py: Python<'_>,
    path: PathBuf,
    channels: Option<PathBuf>,
    rate_hz: Option<f64>,
) -> PyResult<PyRecording> {
    let opts = ReadOptions {
        channel_map: channels,
        rate_hz,
    };
    let rec = py
        .detach(|| axlediag::read_recording(Path::new(&path), &opts))
        .py()?;
    Ok(PyRecording { rec })
}
