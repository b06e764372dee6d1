//! The crate's one error type: every variant names what went wrong, where, and the expected vs
//! actual value, so a message alone is enough to fix the input.

use std::path::PathBuf;

/// Everything that can go wrong in axlediag's library code.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be opened, read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file involved.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },

    /// An argument (CLI flag or API parameter) is outside its allowed range.
    #[error("invalid {name} = {value}: expected {allowed}")]
    InvalidArgument {
        /// Name of the argument, as the user wrote it (e.g. `--speed-rpm`).
        name: String,
        /// The value given.
        value: String,
        /// What is allowed.
        allowed: String,
    },

    /// A model file could not be parsed as TOML or has an unknown key.
    #[error("{}: {detail}", path.display())]
    ModelSyntax {
        /// The model file.
        path: PathBuf,
        /// The parser's message (names the key and line).
        detail: String,
    },

    /// A model parameter is outside its physical range.
    #[error("{}: {key} = {value} is out of range: expected {allowed}", path.display())]
    ModelParam {
        /// The model file (or `<overrides>` for values set on the command line).
        path: PathBuf,
        /// The TOML key, dotted (e.g. `inertia.j_pinion_kg_m2`).
        key: String,
        /// The value found.
        value: String,
        /// The allowed range, with units.
        allowed: String,
    },

    /// The requested fixed integration step is outside RK4's stability region for this model.
    #[error(
        "integration step {step_us} µs is unstable for RK4 at the mesh natural frequency \
         {natural_hz:.0} Hz (stiffest point): expected a step ≤ {max_stable_us:.1} µs \
         (default 5 µs)"
    )]
    UnstableStep {
        /// The requested step, µs.
        step_us: f64,
        /// The largest stable step for this model, µs.
        max_stable_us: f64,
        /// The mesh natural frequency at peak stiffness, Hz.
        natural_hz: f64,
    },

    /// The integration produced a non-finite or runaway state.
    #[error("integration diverged at t = {t_s:.6} s: {detail}")]
    Diverged {
        /// Simulated time of the failure, s.
        t_s: f64,
        /// What was seen (which state, which value).
        detail: String,
    },

    /// An input is too short for the requested analysis.
    #[error("{what}: need at least {needed}, got {got}")]
    TooShort {
        /// What is too short, with its unit (e.g. `Poincaré points after transient`).
        what: String,
        /// The minimum needed.
        needed: usize,
        /// What was there.
        got: usize,
    },

    /// A plot could not be drawn or encoded.
    #[error("{}: plotting failed: {detail}", path.display())]
    Plot {
        /// The plot file.
        path: PathBuf,
        /// The backend's message.
        detail: String,
    },

    /// A JSON or CSV output could not be serialized.
    #[error("{}: could not write {what}: {detail}", path.display())]
    Serialize {
        /// The output file.
        path: PathBuf,
        /// What was being written.
        what: String,
        /// The serializer's message.
        detail: String,
    },
}

/// Result with the crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// Wraps an I/O error with the path it concerns.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}
