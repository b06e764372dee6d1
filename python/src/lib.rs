//! `import axlediag`: the library's front door for Python, with numpy arrays.
//!
//! A thin layer: every number comes from the `axlediag` crate's public functions, called as the
//! command line calls them, so a value read here equals the one in the CLI's JSON files. The
//! package `python/axlediag/` around this extension adds the `Features` mapping, the stubs and
//! the docstrings an editor shows.
//!
//! | file | owns |
//! |---|---|
//! | `errors.rs` | library errors → `OSError` / `ValueError`, the message as the CLI prints it |
//! | `convert.rs` | Rust values → Python objects: JSON-shaped values, numpy arrays without copies |
//! | `files.rs` | the model files a call uses: a path, or the copy bundled with the package |
//! | `recording.rs` | `Recording`, `read_recording`, `Recording.from_arrays` |
//! | `analyze.rs` | `analyze`: features, spectra, order spectra |
//! | `simulate.rs` | `simulate`: the gear model's time history and its descriptors |
//! | `synth.rs` | `synth`: the virtual bench's recording and its ground truth |
//! | `diagnose.rs` | `diagnose` and `identify` |
//!
//! Heavy calls run with the GIL released (`Python::detach`); their inputs are borrowed from
//! frozen (immutable) objects, so another Python thread cannot change them meanwhile.

// The system allocator, not the binary's mimalloc: mimalloc's initial-exec thread-local
// storage cannot be loaded into a running interpreter by dlopen ("cannot allocate memory in
// static TLS block"), and its dynamic-TLS build would change the binary's allocator too.

mod analyze;
mod convert;
mod diagnose;
mod errors;
mod files;
mod recording;
mod simulate;
mod synth;

use pyo3::prelude::*;

/// The extension module `axlediag._axlediag`; `axlediag/__init__.py` re-exports it.
#[pymodule]
fn _axlediag(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<recording::PyRecording>()?;
    m.add_function(wrap_pyfunction!(recording::read_recording, m)?)?;
    m.add_function(wrap_pyfunction!(analyze::analyze, m)?)?;
    m.add_function(wrap_pyfunction!(analyze::bench_analyze_rust_s, m)?)?;
    m.add_function(wrap_pyfunction!(simulate::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(synth::synth, m)?)?;
    m.add_function(wrap_pyfunction!(diagnose::diagnose, m)?)?;
    m.add_function(wrap_pyfunction!(diagnose::identify, m)?)?;
    Ok(())
}
