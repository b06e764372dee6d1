//! Nuisance draws: the axle-to-axle spread (stiffness, damping, error, run-out, housing, sensors,
//! phase lengths) that each wear level of a library is simulated over.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::key::PHASE_EXTRAS;
use super::settings::SignatureConfig;
use crate::bench::Housing;
use crate::error::Result;
use crate::identify::AxleModel;
use crate::model::params::{Damping, GearModel, Stiffness};
use crate::model::wear::WearModel;

// ---------------------------------------------------------------------------------------------
// Nuisance draws and one signature
// ---------------------------------------------------------------------------------------------

/// One draw of the nuisance parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Draw {
    /// Index of the draw.
    pub index: usize,
    /// Factor on k0.
    pub k0_factor: f64,
    /// Mesh damping ratio.
    pub zeta: f64,
    /// Factor on the composite error amplitudes.
    pub error_factor: f64,
    /// Further factor on each of the first error harmonics (an identified axle's own e_n; empty
    /// for a population draw: every harmonic follows `error_factor` alone).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub error_harmonic_factor: Vec<f64>,
    /// Factor on the run-out.
    pub runout_factor: f64,
    /// Factor on γ.
    pub gamma_factor: f64,
    /// Factor on each housing mode's frequency.
    pub mode_frequency_factor: Vec<f64>,
    /// Factor on each housing mode's damping ratio.
    pub mode_damping_factor: Vec<f64>,
    /// Factor on each (sensor, mode) gain: accelerometers then microphones, row per sensor.
    pub mode_gain_factor: Vec<Vec<f64>>,
    /// Factor on the sensor noise.
    pub noise_factor: f64,
    /// Extra time in phase i (cycled) before the next ramp, s.
    pub phase_extra_s: Vec<f64>,
    /// Seed of the synthesis (sensor noise, tacho jitter).
    pub synth_seed: u64,
}

/// How the draws of a library are seeded — part of the signature code version, so libraries
/// drawn under another scheme are rebuilt, never reused.
pub const DRAW_SEEDING: &str = "population: settings seed, stream = draw index + 1; axle: settings seed ^ hash of the draw ranges";

impl Draw {
    /// Draw `index` of the nuisance ranges for `housing` (same index → same draw).
    pub fn new(cfg: &SignatureConfig, housing: &Housing, index: usize) -> Draw {
        Self::drawn(
            cfg,
            housing,
            index,
            cfg.seed,
            &|_, population| population,
            0,
        )
    }

    /// Draw `index` for an identified axle: every parameter the axle model holds is drawn from its
    /// `draw_range` (its identified value ± its uncertainty, or the population range where the
    /// calibration could not pin it); the per-harmonic error factors multiply so that harmonic h's
    /// total factor is the one identified for it.
    pub fn for_axle(
        cfg: &SignatureConfig,
        housing: &Housing,
        axle: &AxleModel,
        index: usize,
    ) -> Draw {
        let harmonics = (1..)
            .take_while(|h| axle.get(&format!("error_factor.h{h}")).is_some())
            .count();
        Self::drawn(
            cfg,
            housing,
            index,
            cfg.seed ^ axle.draw_hash(),
            &|name, population| axle.range(name, population),
            harmonics,
        )
    }

    /// One draw: each parameter uniform on `range(name, population range)`, in a fixed order
    /// (the population draw's sequence is the one libraries have always used; the error
    /// harmonics of an identified axle come last).
    fn drawn(
        cfg: &SignatureConfig,
        housing: &Housing,
        index: usize,
        seed: u64,
        range: &dyn Fn(&str, [f64; 2]) -> [f64; 2],
        harmonics: usize,
    ) -> Draw {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(index as u64 + 1);
        let mut u = |name: &str, population: [f64; 2]| {
            let r = range(name, population);
            r[0] + (r[1] - r[0]) * rng.random::<f64>()
        };
        let n = cfg.nuisance;
        let k0_factor = u("k0_factor", n.k0_factor);
        let zeta = u("zeta", n.zeta);
        let error_factor = u("error_factor", n.error_factor);
        let runout_factor = u("runout_factor", n.runout_factor);
        let gamma_factor = u("gamma_factor", n.gamma_factor);
        let noise_factor = u("noise_factor", n.noise_factor);
        let modes = housing.modes.len();
        let mode_frequency_factor = (1..=modes)
            .map(|m| {
                u(
                    &format!("mode_frequency_factor.mode{m}"),
                    n.mode_frequency_factor,
                )
            })
            .collect();
        let mode_damping_factor = (1..=modes)
            .map(|m| {
                u(
                    &format!("mode_damping_factor.mode{m}"),
                    n.mode_damping_factor,
                )
            })
            .collect();
        let sensors: Vec<&str> = housing
            .accelerometers
            .iter()
            .map(|a| a.name.as_str())
            .chain(housing.microphones.iter().map(|m| m.name.as_str()))
            .collect();
        let mode_gain_factor = sensors
            .iter()
            .map(|s| {
                (1..=modes)
                    .map(|m| u(&format!("mode_gain_factor.{s}.mode{m}"), n.mode_gain_factor))
                    .collect()
            })
            .collect();
        let phase_extra_s = (0..PHASE_EXTRAS)
            .map(|_| u("phase_extra_s", n.phase_extra_s))
            .collect();
        let error_harmonic_factor = (1..=harmonics)
            .map(|h| u(&format!("error_factor.h{h}"), n.error_factor) / error_factor)
            .collect();
        Draw {
            index,
            k0_factor,
            zeta,
            error_factor,
            error_harmonic_factor,
            runout_factor,
            gamma_factor,
            mode_frequency_factor,
            mode_damping_factor,
            mode_gain_factor,
            noise_factor,
            phase_extra_s,
            synth_seed: cfg.seed.wrapping_add(1000 + index as u64),
        }
    }

    /// The same axle recorded again: the axle's draws kept, the sensor noise and the phase
    /// timing drawn afresh (from a stream of their own).
    pub fn recorded_again(&self, cfg: &SignatureConfig) -> Draw {
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ 0xBA5E_11E5);
        rng.set_stream(self.index as u64 + 1);
        let r = cfg.nuisance.phase_extra_s;
        Draw {
            phase_extra_s: (0..PHASE_EXTRAS)
                .map(|_| r[0] + (r[1] - r[0]) * rng.random::<f64>())
                .collect(),
            synth_seed: rng.random(),
            ..self.clone()
        }
    }

    /// The housing with this draw's modes and gains.
    pub fn housing(&self, h: &Housing) -> Housing {
        let mut h = h.clone();
        for (i, m) in h.modes.iter_mut().enumerate() {
            m.frequency_hz *= self.mode_frequency_factor[i];
            m.damping_ratio = (m.damping_ratio * self.mode_damping_factor[i]).min(0.5);
        }
        let n_acc = h.accelerometers.len();
        for (s, a) in h.accelerometers.iter_mut().enumerate() {
            for (g, f) in a.mode_gains.iter_mut().zip(&self.mode_gain_factor[s]) {
                *g *= f;
            }
        }
        for (s, m) in h.microphones.iter_mut().enumerate() {
            for (g, f) in m
                .mode_gains
                .iter_mut()
                .zip(&self.mode_gain_factor[n_acc + s])
            {
                *g *= f;
            }
        }
        h
    }

    /// The gear model at `backlash_mm` of the wear path with this draw applied, stepped at `step_s`.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for a backlash outside the wear range; [`ModelError::UnstableStep`].
    pub fn model(
        &self,
        base: &GearModel,
        wear: &WearModel,
        backlash_mm: f64,
        step_s: f64,
    ) -> Result<GearModel> {
        let level = wear.level(None, Some(backlash_mm))?;
        let m = level.apply(base, &wear.base_error_profile)?;
        let stiffness = Stiffness {
            k0_n_per_m: m.stiffness().k0_n_per_m * self.k0_factor,
            ..*m.stiffness()
        };
        let damping = Damping {
            zeta: self.zeta,
            ..*m.damping()
        };
        let mut error = m.error().clone();
        for (n, a) in error.amplitudes_m.iter_mut().enumerate() {
            *a *= self.error_factor * self.error_harmonic_factor.get(n).copied().unwrap_or(1.0);
        }
        let mut shaft_terms = *m.shaft_terms();
        for r in &mut shaft_terms.runout_m {
            *r *= self.runout_factor;
        }
        shaft_terms.stiffness_mod_gamma *= self.gamma_factor;
        m.with_error(error)?
            .with_dynamics(stiffness, damping, shaft_terms, step_s)
    }
}
