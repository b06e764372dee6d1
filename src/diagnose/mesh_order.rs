//! Does the recording mesh where the model meshes? The strongest integer-order line of the first
//! accelerometer against the model's mesh order Z1 and its harmonics: a 23-tooth rig compared
//! with the 9-tooth model is an error to report, not a wear verdict.

use serde::{Deserialize, Serialize};

use crate::dsp::spectrum::{SpectrumOptions, amplitude_spectrum};
use crate::ingest::{ChannelKind, Recording};

/// Longest stretch transformed, samples (2^16: 16 s at 4 kHz, bins of 0.06 Hz).
pub(super) const MAX_SAMPLES: usize = 1 << 16;
/// Lowest integer order searched: orders 1 and 2 are the shaft's own (run-out, misalignment).
const MIN_ORDER: u32 = 3;
/// Highest integer order searched.
const MAX_ORDER: u32 = 200;
/// A line must stand this far above the spectrum's median to count as a line.
const LINE_OVER_FLOOR: f64 = 10.0;
/// A line that is not a mesh harmonic must be this much stronger than the strongest mesh
/// harmonic to say the recording meshes elsewhere (sidebands and shaft orders stay below it).
const MISMATCH_RATIO: f64 = 4.0;

/// The strongest integer-order line of a recording against the model's mesh order.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MeshOrderCheck {
    /// The model's mesh order (pinion teeth Z1).
    pub model_mesh_order: u32,
    /// The strongest integer order line (re pinion) between order 3 and the Nyquist limit.
    pub strongest_order: u32,
    /// Its amplitude, in the channel's unit.
    pub strongest_amplitude: f64,
    /// The strongest line at a multiple of the model's mesh order, in the channel's unit.
    pub mesh_amplitude: f64,
    /// True when the strongest line is a mesh harmonic, or not strong enough to say otherwise.
    pub matches: bool,
}

/// Checks `rec`'s first accelerometer at pinion speed `speed_rpm` against mesh order `z_pinion`.
/// `None` when there is no accelerometer, no usable speed, or no mesh harmonic below Nyquist.
pub fn mesh_order_check(rec: &Recording, speed_rpm: f64, z_pinion: u32) -> Option<MeshOrderCheck> {
    let ch = rec.first_of_kind(ChannelKind::Acceleration)?;
    mesh_order_check_samples(&ch.samples, rec.sample_rate_hz, speed_rpm, z_pinion)
}

/// As [`mesh_order_check`], on the first accelerometer's samples `x` at `fs` Hz (only the
/// first 2¹⁶ are transformed).
pub fn mesh_order_check_samples(
    x: &[f64],
    fs: f64,
    speed_rpm: f64,
    z_pinion: u32,
) -> Option<MeshOrderCheck> {
    let f_shaft = speed_rpm / 60.0;
    if !(f_shaft.is_finite() && f_shaft > 0.0 && z_pinion > 0) {
        return None;
    }
    let n = x.len().min(MAX_SAMPLES);
    let spec = amplitude_spectrum(&x[..n], fs, SpectrumOptions::default()).ok()?;
    let df = spec.resolution_hz();
    if df <= 0.0 {
        return None;
    }
    // The line's amplitude: the largest bin within ±0.5 % of its frequency (speed wanders).
    let line = |order: u32| -> Option<f64> {
        let f = f64::from(order) * f_shaft;
        if f >= 0.45 * fs {
            return None;
        }
        let half = (0.005 * f / df).ceil().max(2.0) as usize;
        let k = (f / df).round() as usize;
        let lo = k.saturating_sub(half);
        let hi = (k + half).min(spec.amplitude.len() - 1);
        spec.amplitude[lo..=hi].iter().copied().reduce(f64::max)
    };
    let mut sorted = spec.amplitude.clone();
    sorted.sort_by(f64::total_cmp);
    let floor = sorted[sorted.len() / 2];
    let mut strongest = (0u32, 0.0f64);
    let mut mesh = 0.0f64;
    for order in MIN_ORDER..=MAX_ORDER {
        let Some(a) = line(order) else { break };
        if a > strongest.1 {
            strongest = (order, a);
        }
        if order % z_pinion == 0 {
            mesh = mesh.max(a);
        }
    }
    if strongest.0 == 0 || line(z_pinion).is_none() {
        return None;
    }
    let is_mesh = strongest.0 % z_pinion == 0;
    let is_line = strongest.1 > LINE_OVER_FLOOR * floor;
    Some(MeshOrderCheck {
        model_mesh_order: z_pinion,
        strongest_order: strongest.0,
        strongest_amplitude: strongest.1,
        mesh_amplitude: mesh,
        matches: is_mesh || !is_line || strongest.1 < MISMATCH_RATIO * mesh,
    })
}
