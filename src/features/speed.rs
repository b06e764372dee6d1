//! The pinion speed of one block: revolution start times and the speed description, from a tacho
//! channel or estimated from the vibration around the speed hint ([`block_speed`]).

use super::types::{FeatureOptions, SPEED_RANGE_RPM, SpeedSource};
use crate::dsp::mesh_family::speed_from_mesh_family;
use crate::dsp::order::ShaftAngle;
use crate::dsp::tacho::{TachoOptions, analyze_tacho};
use crate::error::{DspError, FeatureError};
use crate::error::{Error, Result};
use crate::ingest::{ChannelKind, ChannelSpec, Shaft};

/// Pinion revolution start times (s, relative to the block) and the speed description.
pub(super) struct BlockSpeed {
    pub(super) rev_times_s: Vec<f64>,
    pub(super) per_rev: Vec<(f64, f64)>,
    pub(super) mean: f64,
    pub(super) min: f64,
    pub(super) max: f64,
    pub(super) estimated: bool,
    pub(super) source: SpeedSource,
}

/// The pinion speed of one block: from the first tacho channel (a gear-shaft tacho converted with
/// Z2/Z1), else estimated from the vibration near the mesh order around the speed hint, else the
/// hint itself (conventions in the module docs).
pub(super) fn block_speed(
    data: &[&[f64]],
    specs: &[ChannelSpec],
    fs: f64,
    opts: &FeatureOptions,
    path: &std::path::Path,
) -> Result<BlockSpeed> {
    let k = &opts.kinematics;
    let z = f64::from(k.z_pinion);
    let duration = data.first().map_or(0, |c| c.len()) as f64 / fs;
    // A tacho that gives no speed (no pulses, < 2 revolutions) falls back to the vibration
    // estimate when the user gave a speed hint; the reason travels with the speed source.
    let mut tacho_unusable: Option<String> = None;
    'tacho: {
        let Some(i) = specs.iter().position(|s| s.kind == ChannelKind::Tacho) else {
            break 'tacho;
        };
        {
            let spec = &specs[i];
            let ppr = k.pulses_per_rev.or(spec.pulses_per_rev).unwrap_or(1);
            let shaft = spec.shaft.unwrap_or(Shaft::Pinion);
            let topts = TachoOptions {
                pulses_per_rev: ppr,
                channel: spec.name.clone(),
                ..TachoOptions::default()
            };
            let wrap = |e| {
                Error::Features(FeatureError::InChannel {
                    channel: spec.name.clone(),
                    source: Box::new(e),
                })
            };
            let t = match analyze_tacho(data[i], fs, &topts) {
                Ok(t) => t,
                Err(
                    e @ (Error::Dsp(DspError::NoTachoPulses { .. })
                    | Error::Dsp(DspError::TooFewRevolutions { .. })),
                ) if opts.speed_rpm_hint.is_some() => {
                    tacho_unusable = Some(format!("tacho `{}`: {e}", spec.name));
                    break 'tacho;
                }
                Err(e) => return Err(wrap(e)),
            };
            let (rev_times_s, ratio) = match shaft {
                Shaft::Pinion => (t.rev_times_s.clone(), 1.0),
                Shaft::Gear => {
                    let zg = k.z_gear.ok_or_else(|| Error::InvalidArgument {
                        name: format!("gear teeth (tacho `{}` is on the gear shaft)", spec.name),
                        value: "unknown".into(),
                        allowed: "a gear tooth count (--gear-teeth or a model file)".into(),
                    })?;
                    let ratio = f64::from(zg) / z;
                    let curve = ShaftAngle::from_rev_times(&t.rev_times_s).map_err(wrap)?;
                    let pinion_revs = (curve.end_revs() - curve.start_revs()) * ratio;
                    let times = (0..=pinion_revs.floor() as usize)
                        .map(|r| curve.time_at(curve.start_revs() + r as f64 / ratio))
                        .collect();
                    (times, ratio)
                }
            };
            let per_rev: Vec<(f64, f64)> = t
                .speed_rpm_per_rev
                .iter()
                .map(|&(tm, rpm)| (tm, rpm * ratio))
                .collect();
            let mean = match (rev_times_s.first(), rev_times_s.last()) {
                (Some(&a), Some(&b)) if rev_times_s.len() >= 2 && b > a => {
                    60.0 * (rev_times_s.len() - 1) as f64 / (b - a)
                }
                _ => {
                    return Err(wrap(Error::Dsp(DspError::TooFewRevolutions {
                        needed: 2,
                        got: rev_times_s.len().saturating_sub(1),
                    })));
                }
            };
            plausible_speed(path, mean, &format!("tacho `{}`", spec.name))?;
            let min = per_rev.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
            let max = per_rev.iter().map(|p| p.1).fold(0.0, f64::max);
            return Ok(BlockSpeed {
                rev_times_s,
                mean,
                min: if min.is_finite() { min } else { mean },
                max: max.max(mean),
                per_rev,
                estimated: false,
                source: SpeedSource::Tacho {
                    channel: spec.name.clone(),
                    pulses_per_rev: ppr,
                    shaft,
                },
            });
        }
    }
    let Some(hint) = opts.speed_rpm_hint else {
        return Err(Error::Features(FeatureError::NoSpeedSource {
            path: path.to_path_buf(),
            detail: "the channel map has no tacho channel and no speed hint was given".into(),
        }));
    };
    let vib = specs
        .iter()
        .position(|s| s.kind == ChannelKind::Acceleration)
        .or_else(|| specs.iter().position(|s| s.kind != ChannelKind::Tacho));
    let (rpm, source) = match vib {
        Some(i) => match speed_from_mesh_family(data[i], fs, z, hint, opts.speed_search_fraction) {
            Ok((e, _)) => (
                e.speed_rpm,
                SpeedSource::Vibration {
                    channel: specs[i].name.clone(),
                    peak_hz: e.peak_hz,
                    tacho_unusable: tacho_unusable.clone(),
                },
            ),
            Err(Error::Dsp(DspError::NoSpectralPeak { .. })) => (hint, SpeedSource::Given),
            Err(e) => {
                return Err(Error::Features(FeatureError::InChannel {
                    channel: specs[i].name.clone(),
                    source: Box::new(e),
                }));
            }
        },
        None => (hint, SpeedSource::Given),
    };
    plausible_speed(path, rpm, "the mesh peak or the speed hint")?;
    let period = 60.0 / rpm;
    let last = (data.first().map_or(0, |c| c.len()).saturating_sub(1)) as f64 / fs;
    let revs = (last / period).floor() as usize;
    let rev_times_s: Vec<f64> = (0..=revs).map(|r| r as f64 * period).collect();
    Ok(BlockSpeed {
        rev_times_s,
        per_rev: vec![(0.5 * duration, rpm)],
        mean: rpm,
        min: rpm,
        max: rpm,
        estimated: true,
        source,
    })
}

/// `rpm` if it lies in [`SPEED_RANGE_RPM`].
///
/// # Errors
/// [`FeatureError::SpeedOutOfRange`] naming the speed and `what` gave it.
fn plausible_speed(path: &std::path::Path, rpm: f64, what: &str) -> Result<f64> {
    let (min_rpm, max_rpm) = SPEED_RANGE_RPM;
    if rpm.is_finite() && (min_rpm..=max_rpm).contains(&rpm) {
        Ok(rpm)
    } else {
        Err(Error::Features(FeatureError::SpeedOutOfRange {
            path: path.to_path_buf(),
            speed_rpm: rpm,
            what: what.to_string(),
            min_rpm,
            max_rpm,
        }))
    }
}
