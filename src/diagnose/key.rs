//! What a signature library depends on ([`LibraryKey`]): the files by hash, the code version
//! (derived from the feature schema and constants, [`CODE_VERSION`]), the speed and the
//! recording's segment sequence, rounded so that runs of one test cycle share a library.

use crate::error::DiagnoseError;
use std::fmt;
use std::path::Path;
use std::sync::OnceLock;

use serde::{Deserialize, Serialize};

use super::build::LibraryContext;
use super::measure::{Measured, vector_schema};
use super::settings::SignatureConfig;
use crate::error::{Error, Result};
use crate::features::Regime;
use crate::hash::fnv1a64;
use crate::identify::AxleModel;
use crate::model::schedule::{PhaseKind, TorquePhase, TorqueSchedule};

/// Version of the signature code: part of every library key ([`LibraryKey::code_version`]) and
/// cache file, so that an entry built by other code is rebuilt, never trusted. Derived, never
/// bumped by hand: [`CodeVersion::get`] (its `Display` prints it).
pub const CODE_VERSION: CodeVersion = CodeVersion;

/// The derived code version ([`CODE_VERSION`]): the FNV-1a hash, folded to 32 bits, of
/// [`CodeVersion::inputs`] — the text of what a signature's feature vector depends on besides the
/// model, housing, wear and settings files (those are in the key by their own hashes):
/// - the crate version (`CARGO_PKG_VERSION`): each release rebuilds the caches once;
/// - the feature vector's schema, [`vector_schema`]: the comparator's feature names
///   ([`crate::features::FeatureId::vector_key`]) in order, so a feature added, dropped, renamed
///   or moved changes it;
/// - the feature constants (wavelet and level, angle grid, speed search, envelope rate, moment
///   chunk, Nyquist fraction, the default regime, block and TSA-metric options the signatures
///   are analysed with, where each named order lies);
/// - the comparator's window constants (shortest window, torque settling, floors, level-profile
///   parts, burst frame and thresholds);
/// - the signature schedule's constants outside the model (transition ramp, window margin,
///   phase-length draws) and how the nuisance draws are seeded
///   ([`super::draws::DRAW_SEEDING`]).
///
/// The old hand-bumped number was meant to change with the synthesis of a signature or the
/// feature vector; this one changes by itself whenever such a change shows in a feature name or
/// order, a constant or an option default, and with every version. A change inside an algorithm
/// that keeps all of them (another formula, another rounding), or inside the model's synthesis
/// code, is caught by the version bump of the release that carries it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CodeVersion;

impl CodeVersion {
    /// The version (computed once per process).
    pub fn get(self) -> u32 {
        static VERSION: OnceLock<u32> = OnceLock::new();
        *VERSION.get_or_init(|| {
            let h = fnv1a64(self.inputs().as_bytes());
            (h ^ (h >> 32)) as u32
        })
    }

    /// What the version is the hash of, one item a line (the type's docs).
    pub fn inputs(self) -> String {
        let vector: Vec<String> = vector_schema()
            .iter()
            .map(|id| id.vector_key().into_owned())
            .collect();
        format!(
            "axlediag {}\nvector={}\n{}{}TRANSITION_S={TRANSITION_S:?}\n\
             WINDOW_MARGIN_S={WINDOW_MARGIN_S:?}\nPHASE_EXTRAS={PHASE_EXTRAS}\n\
             DRAW_SEEDING={}\n",
            env!("CARGO_PKG_VERSION"),
            vector.join(" "),
            crate::features::constants_text(),
            super::measure::constants_text(),
            super::draws::DRAW_SEEDING,
        )
    }
}

impl fmt::Display for CodeVersion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(&self.get(), f)
    }
}

impl From<CodeVersion> for u32 {
    fn from(v: CodeVersion) -> u32 {
        v.get()
    }
}
/// Ramp between the phases of a signature's torque schedule, s (a dynamometer torque step).
pub const TRANSITION_S: f64 = crate::model::schedule::CYCLE_TRANSITION_S;
/// Simulated time kept after a segment's window before the next phase's ramp begins, s.
const WINDOW_MARGIN_S: f64 = 0.25;
/// Number of phase-length draws per nuisance draw (cycled over a longer schedule).
pub(crate) const PHASE_EXTRAS: usize = 16;
// ---------------------------------------------------------------------------------------------
// Library key
// ---------------------------------------------------------------------------------------------

/// One phase of a signature's torque schedule.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SegmentPlan {
    /// Regime.
    pub regime: Regime,
    /// Input torque, N·m (rounded to 1 N·m).
    pub torque_nm: f64,
    /// Simulated duration of the phase, s (rounded to 0.05 s).
    pub duration_s: f64,
}

/// What a library depends on; equal keys give identical libraries.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LibraryKey {
    /// [`CODE_VERSION`]: derived from the feature schema and constants ([`CodeVersion`]).
    pub code_version: u32,
    /// Gear model file hash (FNV-1a of its bytes).
    pub model_hash: u64,
    /// Housing file hash.
    pub housing_hash: u64,
    /// Wear file hash.
    pub wear_hash: u64,
    /// Signature settings file hash.
    pub config_hash: u64,
    /// Output sample rate, Hz.
    pub sample_rate_hz: f64,
    /// Pinion speed, rpm (rounded to 5 rpm).
    pub speed_rpm: f64,
    /// The torque sequence.
    pub segments: Vec<SegmentPlan>,
    /// `Some(b)`: the reference signatures of a baseline recording (`diagnose --baseline`): the
    /// one wear level b, with the library's nuisance draws of the axle (stiffness, damping, error,
    /// housing) and fresh sensor noise and phase timing, as a second recording of the same axle.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub baseline_reference_mm: Option<f64>,
    /// A library calibrated by a baseline (built in memory, never cached): the reference
    /// library's digest and the segment pairing.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub calibrated_by: Option<String>,
    /// The content hash of the identified axle model the library draws from (`--axle`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axle_hash: Option<u64>,
}

/// The model's phase kind of a measured regime.
pub fn phase_kind(r: Regime) -> PhaseKind {
    match r {
        Regime::Drive => PhaseKind::Drive,
        Regime::Coast => PhaseKind::Coast,
        Regime::Float => PhaseKind::Float,
    }
}

fn round_to(x: f64, step: f64) -> f64 {
    (x / step).round() * step
}

impl LibraryKey {
    /// The key for a measured recording: its mean speed and its segment sequence, rounded.
    ///
    /// # Errors
    /// [`DiagnoseError::NotDiagnosable`] when the recording has no segment or no finite torque/speed.
    pub fn for_recording(rec_path: &Path, m: &Measured, ctx: &LibraryContext) -> Result<Self> {
        let speed = m.features.operating_point.speed_rpm_mean;
        if m.segments.is_empty() || !speed.is_finite() || speed <= 0.0 {
            return Err(Error::Diagnose(DiagnoseError::NotDiagnosable {
                path: rec_path.to_path_buf(),
                what: "regime segments".into(),
                expected: "at least one drive, coast or float segment and a finite speed".into(),
                got: format!("{} segments, speed {speed} rpm", m.segments.len()),
            }));
        }
        let last = m.segments.len() - 1;
        let mut segments = Vec::with_capacity(m.segments.len());
        for (i, s) in m.segments.iter().enumerate() {
            if !s.torque_nm.is_finite() {
                return Err(Error::Diagnose(DiagnoseError::NotDiagnosable {
                    path: rec_path.to_path_buf(),
                    what: format!("torque of segment {i} ({})", s.regime.as_str()),
                    expected: "a finite mean torque".into(),
                    got: format!("{}", s.torque_nm),
                }));
            }
            let len = s.t_end_s - s.t_start_s;
            // Simulate up to the window's end (plus a margin before the next ramp).
            let keep =
                (s.window_end_s - s.t_start_s) + if i == last { 0.0 } else { WINDOW_MARGIN_S };
            segments.push(SegmentPlan {
                regime: s.regime,
                torque_nm: round_to(s.torque_nm, 1.0),
                duration_s: round_to(len.min(keep), 0.05).max(0.05),
            });
        }
        Ok(LibraryKey {
            code_version: CODE_VERSION.get(),
            model_hash: ctx.model.file_hash(),
            housing_hash: ctx.housing.file_hash,
            wear_hash: ctx.wear.file_hash,
            config_hash: ctx.config.file_hash,
            sample_rate_hz: m.features.sample_rate_hz,
            speed_rpm: round_to(speed, 5.0).max(5.0),
            segments,
            baseline_reference_mm: None,
            calibrated_by: None,
            axle_hash: ctx.axle.as_ref().map(AxleModel::content_hash),
        })
    }

    /// The key of the reference signatures of a baseline recording with this key: wear level
    /// `backlash_mm` only, fresh noise and phase timing.
    pub fn baseline_reference(&self, backlash_mm: f64) -> LibraryKey {
        LibraryKey {
            baseline_reference_mm: Some(backlash_mm),
            calibrated_by: None,
            ..self.clone()
        }
    }

    /// The wear levels this key asks for: the grid, or the baseline's one level.
    pub fn levels_mm(&self, cfg: &SignatureConfig) -> Vec<f64> {
        self.baseline_reference_mm
            .map_or_else(|| cfg.grid_backlash_mm.clone(), |b| vec![b])
    }

    /// A short hex digest of the key (the cache file name).
    pub fn digest(&self) -> String {
        let text = serde_json::to_string(self).unwrap_or_default();
        format!("{:016x}", fnv1a64(text.as_bytes()))
    }

    /// The torque schedule of a signature.
    pub fn schedule(&self) -> TorqueSchedule {
        let phases = self
            .segments
            .iter()
            .map(|s| TorquePhase {
                kind: phase_kind(s.regime),
                duration_s: s.duration_s,
                torque_nm: s.torque_nm,
            })
            .collect();
        TorqueSchedule::Cycle {
            phases,
            transition_s: TRANSITION_S,
        }
    }
}
