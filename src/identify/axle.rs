//! The axle model file (`axles/AX-0042.toml`): the nuisance parameters of one axle as its
//! calibration recording identified them, each with its standard error, the range its signature
//! library draws from, and whether the recording could pin it at all; plus where it came from.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::frf::HousingFit;
use super::gear::{GEAR_PARAMS, GearFit};
use super::{IdentifyOptions, RunUp};
use crate::diagnose::LibraryContext;
use crate::error::{Error, ModelError, Result};
use crate::hash::fnv1a64;
use crate::ingest::Recording;

/// Format version of the axle model file.
pub const AXLE_FORMAT: u32 = 1;
/// A parameter counts as identified when its standard error is below this share of the
/// population's own spread (the standard deviation of its uniform range, width/√12): the
/// recording then narrows the library's draws at least twofold.
pub const IDENTIFIED_SHARE: f64 = 0.5;
/// Half-width of an identified parameter's draw range, in standard errors.
pub const DRAW_SIGMAS: f64 = 2.0;

/// The parameters whose estimates held up on held-out axles (`examples/validate_identify`, axles
/// drawn over the population: bias within its spread), each with the lowest sample rate it was
/// validated at and the floor of its draw range's half-width relative to the value — about twice
/// the spread of (estimate − truth)/truth measured there plus the bias, so that the range holds
/// the axle itself and not only the fit's own σ (whose z-scores scatter 1.3–3× wider than 1).
///
/// | parameter | from | bias, spread at 4 kHz | at 10 kHz | floor |
/// |---|---|---|---|---|
/// | k0_factor | 4 kHz | −0.3 %, 3.5 % | −0.6 %, 1.6 % | 7 % |
/// | mode_frequency_factor.mode1 | 4 kHz | +1.9 %, 4.9 % | +0.6 %, 1.1 % | 10 % |
/// | mode_frequency_factor.mode2 | 4 kHz | +0.9 %, 2.3 % | +0.2 %, 0.3 % | 5 % |
/// | mode_frequency_factor.mode3 | 10 kHz | above the band | −0.1 %, 0.2 % | 2 % |
/// | mode_damping_factor.mode1 | 10 kHz | scattered | +2.1 %, 15.5 % | 20 % |
/// | mode_damping_factor.mode2 | 10 kHz | scattered | +4.0 %, 8.5 % | 12 % |
/// | error_factor.h2 | 10 kHz | +17 to +27 % | +7.5 %, 15.8 % | 25 % |
/// | error_factor.h3 | 10 kHz | (biased) | +0.6 %, 11.9 % | 25 % |
///
/// The others are estimated and written, but their libraries keep the population range. At 4 kHz
/// the mesh resonance (~1.8 kHz) straddles the DAQ's passband edge: ζ and the error harmonics came
/// out +17–27 % high, the mode gains 13–38 % low (z −3 to −9: the torque flange's noise biases the
/// FRF's level), the modes' damping scattered by 12–28 %. At 10 kHz (20 axles; the floors were set
/// on a first 8 of them, and held the truth in 19 or 20 of the 20) ζ is +9 % ± 13 % (a range wide
/// enough to hold it is barely narrower than the population's), e_4 +14 % ± 16 %, and the mode
/// gains stay 3–44 % low.
///
/// The 25.6 kHz tier, where the mesh resonance (~1.8 kHz) and the first three housing modes sit
/// well inside the passband: k0, the first two modes' frequencies, the first mode's damping and
/// e_2, e_3 tighter than at 10 kHz, and the third mode's damping and the second modes' gains
/// narrowed too. Floors set on the first 9 held-out axles (largest error there, with a margin):
/// ζ came out +16 % ± 26 % (one axle +80 %), e_4 +12 % ± 17 % and the first mode's gains
/// −4 to −10 % ± 3–8 % (to −28 %), so those keep the population range (docs/identify.md). Over
/// all 20 held-out axles at 25.6 kHz each narrowed range held the truth in 19 or 20 of 20.
pub const VALIDATED: [(&str, f64, f64); 19] = [
    ("k0_factor", 4000.0, 0.07),
    ("mode_frequency_factor.mode1", 4000.0, 0.10),
    ("mode_frequency_factor.mode2", 4000.0, 0.05),
    ("mode_frequency_factor.mode3", 10_000.0, 0.02),
    ("mode_damping_factor.mode1", 10_000.0, 0.20),
    ("mode_damping_factor.mode2", 10_000.0, 0.12),
    ("error_factor.h2", 10_000.0, 0.25),
    ("error_factor.h3", 10_000.0, 0.25),
    ("k0_factor", 25_600.0, 0.05),
    ("mode_frequency_factor.mode1", 25_600.0, 0.03),
    ("mode_frequency_factor.mode2", 25_600.0, 0.02),
    ("mode_damping_factor.mode1", 25_600.0, 0.12),
    ("mode_damping_factor.mode3", 25_600.0, 0.20),
    ("error_factor.h2", 25_600.0, 0.20),
    ("error_factor.h3", 25_600.0, 0.15),
    ("mode_gain_factor.acc_pinion.mode2", 25_600.0, 0.15),
    ("mode_gain_factor.acc_ring.mode2", 25_600.0, 0.15),
    ("mode_gain_factor.acc_diff.mode2", 25_600.0, 0.15),
    ("mode_gain_factor.acc_ring.mode3", 25_600.0, 0.15),
];

/// One nuisance parameter of the axle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AxleParameter {
    /// Name: a signature-settings nuisance key, with `.h<n>` for one error harmonic, `.mode<m>`
    /// for one housing mode, `.<sensor>.mode<m>` for one mode gain.
    pub name: String,
    /// What it is, for a reader.
    pub meaning: String,
    /// Identified value (the population's middle when not identified).
    pub value: f64,
    /// Standard error of the value (infinite when not identified).
    pub sigma: f64,
    /// The population range of the signature settings.
    pub population: [f64; 2],
    /// Whether the calibration recording pins it (see [`IDENTIFIED_SHARE`]) and the estimate held
    /// up on held-out axles ([`VALIDATED`]): only then is its draw range narrowed.
    pub identified: bool,
    /// Why it is or is not narrowed.
    pub status: String,
    /// The range the axle's signature library draws it from.
    pub draw_range: [f64; 2],
}

/// The identified model of one axle.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct AxleModel {
    /// [`AXLE_FORMAT`].
    pub format: u32,
    /// Axle serial, from the calibration recording's channel map.
    pub serial: Option<String>,
    /// The calibration recording.
    pub source: PathBuf,
    /// FNV-1a hash of the recording's samples and rate (hex).
    pub source_hash: String,
    /// When it was identified, RFC 3339 UTC.
    pub identified_at: String,
    /// The tool version that identified it.
    pub axlediag_version: String,
    /// Backlash the calibration was run at, mm.
    pub backlash_mm: f64,
    /// Whether that backlash was measured at assembly (`--backlash-mm`) or assumed.
    pub backlash_measured: bool,
    /// The run-up: start and end speed, rpm.
    pub run_up_rpm: [f64; 2],
    /// Mean input torque over the run-up, N·m.
    pub torque_nm: f64,
    /// RMS of the housing fit's normalized residuals (≈ 1: explained to the noise).
    pub housing_residual_rms: f64,
    /// FRF points fitted.
    pub housing_points: usize,
    /// Band of the FRF points, Hz.
    pub housing_band_hz: [f64; 2],
    /// RMS of the gear fit's normalized residuals.
    pub gear_residual_rms: f64,
    /// Torque order-cut points fitted.
    pub gear_points: usize,
    /// Wall-clock time of the identification, s.
    pub elapsed_s: f64,
    /// Every nuisance parameter of the signature library.
    pub parameters: Vec<AxleParameter>,
}

fn population_sd(r: [f64; 2]) -> f64 {
    (r[1] - r[0]) / 12f64.sqrt()
}

/// One parameter of a recording at `rate_hz`: narrowed when pinned and validated at that rate.
fn param(
    rate_hz: f64,
    name: String,
    meaning: String,
    est: Option<(f64, f64)>,
    population: [f64; 2],
) -> AxleParameter {
    // 1 % below the validated rate still counts (a 9.9 kHz bench is a 10 kHz bench); of the
    // tiers a rate reaches, the highest applies.
    let floor = VALIDATED
        .iter()
        .filter(|v| v.0 == name && rate_hz >= 0.99 * v.1)
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|v| v.2);
    let pinned = est.is_some_and(|(_, sigma)| {
        sigma.is_finite() && sigma < IDENTIFIED_SHARE * population_sd(population)
    });
    match (est, floor) {
        (Some((value, sigma)), Some(floor)) if pinned => {
            let half = (DRAW_SIGMAS * sigma).max(floor * value.abs());
            AxleParameter {
                name,
                meaning,
                value,
                sigma,
                population,
                identified: true,
                status: format!("identified (draws ± {:.1} %)", 100.0 * half / value.abs()),
                draw_range: [(value - half).max(1e-6), value + half],
            }
        }
        (est, floor) => AxleParameter {
            name,
            meaning,
            value: est.map_or(0.5 * (population[0] + population[1]), |e| e.0),
            sigma: est.map_or(f64::INFINITY, |e| e.1),
            population,
            identified: false,
            status: match (est.is_some(), pinned, floor.is_some()) {
                (false, _, _) => "not observable in a calibration run".into(),
                (true, false, _) => "not pinned by this recording".into(),
                (true, true, false) => format!(
                    "estimated; biased or scattered on held-out axles at {:.0} Hz, not used",
                    rate_hz
                ),
                (true, true, true) => "identified".into(),
            },
            draw_range: population,
        },
    }
}

/// A content hash of a recording: rate, channel names and every sample's bits.
pub fn recording_hash(rec: &Recording) -> String {
    let mut bytes = rec.sample_rate_hz.to_le_bytes().to_vec();
    for c in &rec.channels {
        bytes.extend(c.spec.name.as_bytes());
        for x in &c.samples {
            bytes.extend(x.to_le_bytes());
        }
    }
    format!("{:016x}", fnv1a64(&bytes))
}

impl AxleModel {
    /// Assembles the model from the two fits.
    pub(super) fn from_fits(
        rec: &Recording,
        ctx: &LibraryContext,
        opts: &IdentifyOptions,
        run: &RunUp,
        housing: &HousingFit,
        gear: &GearFit,
        elapsed_s: f64,
    ) -> AxleModel {
        let n = ctx.config.nuisance;
        let mut ps = Vec::new();
        ps.push(param(
            rec.sample_rate_hz,
            "k0_factor".into(),
            "factor on the mean mesh stiffness k0".into(),
            Some(gear.params[0]),
            n.k0_factor,
        ));
        ps.push(param(
            rec.sample_rate_hz,
            "zeta".into(),
            "mesh damping ratio".into(),
            Some(gear.params[1]),
            n.zeta,
        ));
        for h in 0..GEAR_PARAMS.len() - 2 {
            ps.push(param(
                rec.sample_rate_hz,
                format!("error_factor.h{}", h + 1),
                format!(
                    "factor on profile-error harmonic {} (order {})",
                    h + 1,
                    (h as u32 + 1) * ctx.model.z_pinion()
                ),
                Some(gear.params[2 + h]),
                n.error_factor,
            ));
        }
        ps.push(param(
            rec.sample_rate_hz,
            "error_factor".into(),
            "factor on the higher profile-error harmonics (above the band)".into(),
            None,
            n.error_factor,
        ));
        ps.push(param(
            rec.sample_rate_hz,
            "runout_factor".into(),
            "factor on the pinion run-out (1×, 2×: below the housing's band)".into(),
            None,
            n.runout_factor,
        ));
        ps.push(param(
            rec.sample_rate_hz,
            "gamma_factor".into(),
            "factor on the once-per-rev stiffness modulation (nil on a new axle)".into(),
            None,
            n.gamma_factor,
        ));
        ps.push(param(
            rec.sample_rate_hz,
            "noise_factor".into(),
            "factor on the sensor noise (a property of each recording)".into(),
            None,
            n.noise_factor,
        ));
        for (m, mode) in ctx.housing.modes.iter().enumerate() {
            ps.push(param(
                rec.sample_rate_hz,
                format!("mode_frequency_factor.mode{}", m + 1),
                format!(
                    "factor on the frequency of `{}` ({:.0} Hz)",
                    mode.name, mode.frequency_hz
                ),
                Some(housing.frequency_factor[m]),
                n.mode_frequency_factor,
            ));
            ps.push(param(
                rec.sample_rate_hz,
                format!("mode_damping_factor.mode{}", m + 1),
                format!(
                    "factor on the damping ratio of `{}` ({})",
                    mode.name, mode.damping_ratio
                ),
                Some(housing.damping_factor[m]),
                n.mode_damping_factor,
            ));
        }
        for (s, a) in ctx.housing.accelerometers.iter().enumerate() {
            for (m, mode) in ctx.housing.modes.iter().enumerate() {
                ps.push(param(
                    rec.sample_rate_hz,
                    format!("mode_gain_factor.{}.mode{}", a.name, m + 1),
                    format!(
                        "factor on `{}`'s gain of `{}` ({})",
                        a.name, mode.name, a.mode_gains[m]
                    ),
                    Some(housing.gain_factor[s][m]),
                    n.mode_gain_factor,
                ));
            }
        }
        AxleModel {
            format: AXLE_FORMAT,
            serial: rec.axle_serial.clone(),
            source: rec.source.clone(),
            source_hash: recording_hash(rec),
            identified_at: crate::ingest::time::format_rfc3339(
                std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map_or(0.0, |d| d.as_secs_f64().floor()),
            ),
            axlediag_version: env!("CARGO_PKG_VERSION").into(),
            backlash_mm: gear.backlash_mm,
            backlash_measured: opts.backlash_mm.is_some(),
            run_up_rpm: [run.rpm.0, run.rpm.1],
            torque_nm: run.torque_nm,
            housing_residual_rms: housing.residual_rms,
            housing_points: housing.points,
            housing_band_hz: [housing.band_hz.0, housing.band_hz.1],
            gear_residual_rms: gear.residual_rms,
            gear_points: gear.points,
            elapsed_s,
            parameters: ps,
        }
    }

    /// The parameter named `name`.
    pub fn get(&self, name: &str) -> Option<&AxleParameter> {
        self.parameters.iter().find(|p| p.name == name)
    }

    /// The draw range of `name`, or `population` when the file does not hold it.
    pub fn range(&self, name: &str, population: [f64; 2]) -> [f64; 2] {
        self.get(name).map_or(population, |p| p.draw_range)
    }

    /// A hash of what an axle library draws from — each parameter's name and draw range, nothing
    /// else (not the wording of its status, not when it was identified): the seed of the
    /// library's draws, so equal ranges give equal libraries.
    pub fn draw_hash(&self) -> u64 {
        let mut bytes = Vec::new();
        for p in &self.parameters {
            bytes.extend(p.name.as_bytes());
            bytes.push(0);
            for x in p.draw_range {
                bytes.extend(x.to_bits().to_le_bytes());
            }
        }
        fnv1a64(&bytes)
    }

    /// A stable hash of the model's content (for library cache keys).
    pub fn content_hash(&self) -> u64 {
        let mut m = self.clone();
        // When and how fast it was identified does not change the library it builds.
        m.identified_at.clear();
        m.elapsed_s = 0.0;
        fnv1a64(toml::to_string(&m).unwrap_or_default().as_bytes())
    }

    /// The file's text (a commented header, then the TOML); `path` names it in errors.
    ///
    /// # Errors
    /// [`Error::Serialize`] if the model cannot be written as TOML.
    pub fn to_toml(&self, path: &Path) -> Result<String> {
        let body = toml::to_string(self).map_err(|e| Error::Serialize {
            path: path.to_path_buf(),
            what: "axle model".into(),
            detail: e.to_string(),
        })?;
        Ok(format!(
            "# Axle model written by `axlediag identify` from a calibration recording.\n\
             # Each [[parameters]] entry: the identified value and its standard error; `identified`\n\
             # is false where the recording cannot pin the parameter (its library draws then keep\n\
             # the population range); `draw_range` is what `diagnose --axle` draws from.\n{body}"
        ))
    }

    /// Writes the file.
    ///
    /// # Errors
    /// [`Error::Io`] naming the file.
    pub fn save(&self, path: &Path) -> Result<()> {
        if let Some(dir) = path.parent()
            && !dir.as_os_str().is_empty()
        {
            std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        }
        std::fs::write(path, self.to_toml(path)?).map_err(|e| Error::io(path, e))
    }

    /// Reads an axle model file.
    ///
    /// # Errors
    /// [`Error::Io`]; [`ModelError::ModelSyntax`] for bad TOML, a wrong format version or a
    /// draw range that is not increasing.
    pub fn load(path: &Path) -> Result<AxleModel> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        AxleModel::parse(&text, path)
    }

    /// Parses an axle model's text (a file's, or one stored in a monitor's history); `origin`
    /// names it in errors.
    ///
    /// # Errors
    /// As [`AxleModel::load`], without the I/O.
    pub fn parse(text: &str, origin: &Path) -> Result<AxleModel> {
        let path = origin;
        let syntax = |detail: String| {
            Error::Model(ModelError::ModelSyntax {
                path: path.to_path_buf(),
                detail,
            })
        };
        let m: AxleModel = toml::from_str(text).map_err(|e| syntax(e.to_string()))?;
        if m.format != AXLE_FORMAT {
            return Err(syntax(format!(
                "format {}: expected {AXLE_FORMAT}",
                m.format
            )));
        }
        for p in &m.parameters {
            let [a, b] = p.draw_range;
            if !(a.is_finite() && b.is_finite() && a <= b) {
                return Err(syntax(format!(
                    "parameter `{}`: draw_range [{a}, {b}] is not an increasing pair of numbers",
                    p.name
                )));
            }
        }
        Ok(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_parameter_is_narrowed_only_at_a_rate_it_was_validated_at() {
        let est = Some((1.2, 0.01));
        let population = [0.5, 2.0];
        let at =
            |rate_hz: f64, name: &str| param(rate_hz, name.into(), String::new(), est, population);
        // The error harmonic h2 held up at 10 kHz, not at 4 kHz.
        let low = at(4000.0, "error_factor.h2");
        assert!(!low.identified && low.draw_range == population, "{low:?}");
        assert!(low.status.contains("4000 Hz"), "{}", low.status);
        let high = at(10_000.0, "error_factor.h2");
        assert!(high.identified, "{high:?}");
        // The floor (25 %) sets the width, not the fit's 2σ = 0.02.
        assert!((high.draw_range[0] - 0.9).abs() < 1e-12, "{high:?}");
        assert!((high.draw_range[1] - 1.5).abs() < 1e-12, "{high:?}");
        // A 9.9 kHz bench counts as 10 kHz; k0 holds from 4 kHz on.
        assert!(at(9900.0, "error_factor.h2").identified);
        assert!(at(4000.0, "k0_factor").identified);
        // ζ is never narrowed; a parameter the fit could not pin is not either.
        assert!(!at(25_600.0, "zeta").identified);
        let loose = param(
            10_000.0,
            "error_factor.h2".into(),
            String::new(),
            Some((1.2, 1.0)),
            population,
        );
        assert_eq!(loose.status, "not pinned by this recording");
    }
}
