//! What a user states about a recording that has no channel to measure it: the pinion speed
//! (no tachometer) and the input torque (no torque flange). `diagnose`, `compare` and `monitor`
//! take them as `--speed-rpm`, `--torque-nm` and `--torque-schedule`.
//!
//! A stated torque becomes a channel `torque_in` of the recording (role input torque), sampled
//! from the schedule, so the run is cut into drive, coast and float by the same code as a
//! measured torque; a stated speed is the centre of the search for the mesh line in the
//! vibration (as `analyze --speed-rpm`), refined there.

use crate::error::{Error, Result};
use crate::features::{FeatureOptions, SPEED_RANGE_RPM};
use crate::ingest::{Channel, ChannelKind, ChannelSpec, Recording, RecordingReader, SensorRole};
use crate::model::schedule::{CYCLE_TRANSITION_S, PhaseKind, TorquePhase, TorqueSchedule};

/// Largest stated torque, N·m (as the model's operating point).
pub const TORQUE_LIMIT_NM: f64 = 1e5;

/// A stated operating point.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Stated {
    /// Pinion speed, rpm: a hint refined from the mesh family (±20 %); a tacho wins.
    pub speed_rpm: Option<f64>,
    /// Input torque over the recording.
    pub torque: Option<TorqueSchedule>,
}

fn bad(name: &str, value: impl ToString, allowed: impl Into<String>) -> Error {
    Error::InvalidArgument {
        name: name.into(),
        value: value.to_string(),
        allowed: allowed.into(),
    }
}

fn check_torque(name: &str, t: f64) -> Result<f64> {
    if t.is_finite() && t.abs() <= TORQUE_LIMIT_NM {
        Ok(t)
    } else {
        Err(bad(
            name,
            crate::error::fmt_num(t),
            format!("a torque within ±{TORQUE_LIMIT_NM:.0} N·m"),
        ))
    }
}

impl Stated {
    /// From the flags: `--speed-rpm`, `--torque-nm` (constant), `--torque-schedule` (see
    /// [`Stated::parse_schedule`]); the two torque flags exclude each other.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for a speed outside 1–30 000 rpm, a torque beyond ±1e5 N·m, a
    /// malformed schedule, or both torque flags.
    pub fn from_flags(
        speed_rpm: Option<f64>,
        torque_nm: Option<f64>,
        torque_schedule: Option<&str>,
    ) -> Result<Stated> {
        let (lo, hi) = SPEED_RANGE_RPM;
        if let Some(n) = speed_rpm
            && !(n.is_finite() && (lo..=hi).contains(&n))
        {
            return Err(bad(
                "--speed-rpm",
                crate::error::fmt_num(n),
                format!("{lo} ≤ speed ≤ {hi} rpm"),
            ));
        }
        let torque = match (torque_nm, torque_schedule) {
            (Some(_), Some(_)) => {
                return Err(bad(
                    "--torque-schedule",
                    "with --torque-nm",
                    "one of --torque-nm (constant) and --torque-schedule",
                ));
            }
            (Some(t), None) => Some(TorqueSchedule::Constant(check_torque("--torque-nm", t)?)),
            (None, Some(s)) => Some(Self::parse_schedule(s)?),
            (None, None) => None,
        };
        Ok(Stated { speed_rpm, torque })
    }

    /// Parses `t0:T0,t1:T1,…`: from t_i s on the input torque is T_i N·m (t0 = 0, increasing),
    /// with the bench's 0.1 s ramps between. E.g. `0:153,3.33:-61.2,6.67:0` is a drive, coast,
    /// float cycle of thirds of a 10 s recording.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] naming what is wrong.
    pub fn parse_schedule(text: &str) -> Result<TorqueSchedule> {
        let allowed = "comma-separated `time_s:torque_nm` steps from 0 s on, times increasing (e.g. 0:153,3.33:-61.2,6.67:0)";
        let mut steps: Vec<(f64, f64)> = Vec::new();
        for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (t, tq) = part
                .split_once(':')
                .and_then(|(t, q)| Some((t.trim().parse::<f64>().ok()?, q.trim().parse().ok()?)))
                .ok_or_else(|| bad("--torque-schedule", part, allowed))?;
            let last = steps.last().map_or(-1.0, |s| s.0);
            if !(t.is_finite() && t > last && (steps.is_empty() == (t == 0.0))) {
                return Err(bad("--torque-schedule", part, allowed));
            }
            steps.push((t, check_torque("--torque-schedule", tq)?));
        }
        if steps.is_empty() {
            return Err(bad("--torque-schedule", text, allowed));
        }
        if steps.len() == 1 {
            return Ok(TorqueSchedule::Constant(steps[0].1));
        }
        let peak = steps.iter().map(|s| s.1.abs()).fold(0.0, f64::max);
        let phases = steps
            .iter()
            .enumerate()
            .map(|(i, &(t, tq))| TorquePhase {
                // A torque within 5 % of the peak is the float phase's "≈ 0 N·m".
                kind: if tq.abs() <= 0.05 * peak {
                    PhaseKind::Float
                } else if tq > 0.0 {
                    PhaseKind::Drive
                } else {
                    PhaseKind::Coast
                },
                // The last phase lasts to the end of any recording.
                duration_s: steps.get(i + 1).map_or(f64::MAX / 4.0, |n| n.0 - t),
                torque_nm: tq,
            })
            .collect();
        Ok(TorqueSchedule::Cycle {
            phases,
            transition_s: CYCLE_TRANSITION_S,
        })
    }

    /// The feature options with the stated speed as the hint.
    pub fn feature_options(&self, base: FeatureOptions) -> FeatureOptions {
        FeatureOptions {
            speed_rpm_hint: self.speed_rpm.or(base.speed_rpm_hint),
            ..base
        }
    }

    /// Adds the stated torque to `rec` as channel `torque_in`, and returns what was stated, for
    /// the terminal (`None` when nothing is).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] when the recording has a torque channel of its own (the
    /// measured torque is what the run did; a stated one would hide it).
    pub fn apply(&self, rec: &mut Recording) -> Result<Option<String>> {
        let specs: Vec<ChannelSpec> = rec.channels.iter().map(|c| c.spec.clone()).collect();
        let (said, torque) = self.plan(&rec.source, &specs)?;
        if let Some((spec, schedule)) = torque {
            let fs = rec.sample_rate_hz;
            let samples: Vec<f64> = (0..rec.frames())
                .map(|i| schedule.torque_nm(i as f64 / fs))
                .collect();
            rec.channels.push(Channel { spec, samples });
        }
        Ok(said)
    }

    /// As [`Self::apply`], for a recording read block by block: the stated torque becomes a
    /// computed channel of the reader (the same samples [`Self::apply`] adds).
    ///
    /// # Errors
    /// As [`Self::apply`].
    pub fn apply_to_reader(&self, reader: &mut RecordingReader) -> Result<Option<String>> {
        let info = reader.info();
        let (said, torque) = self.plan(&info.source, &info.channels)?;
        if let Some((spec, schedule)) = torque {
            reader.add_computed_channel(spec, Box::new(move |t| schedule.torque_nm(t)));
        }
        Ok(said)
    }

    /// What is stated for a recording of `channels` (for the terminal), and the torque channel to
    /// add.
    fn plan(
        &self,
        source: &std::path::Path,
        channels: &[ChannelSpec],
    ) -> Result<(Option<String>, StatedTorque)> {
        let mut said = Vec::new();
        let has_kind = |k: ChannelKind| channels.iter().any(|c| c.kind == k);
        if let Some(n) = self.speed_rpm {
            said.push(if has_kind(ChannelKind::Tacho) {
                format!("speed {n} rpm stated, the tacho measured it")
            } else {
                format!("speed stated {n} rpm (refined from the mesh family)")
            });
        }
        let mut torque = None;
        if let Some(schedule) = &self.torque {
            if let Some(t) = channels.iter().find(|c| c.kind == ChannelKind::Torque) {
                return Err(bad(
                    "--torque-nm/--torque-schedule",
                    format!("given for {}", source.display()),
                    format!(
                        "a recording without a torque channel (this one has `{}`)",
                        t.name
                    ),
                ));
            }
            if channels
                .iter()
                .any(|c| c.name == SensorRole::InputTorque.model_name())
            {
                return Err(bad(
                    "--torque-nm/--torque-schedule",
                    format!("given for {}", source.display()),
                    "a recording with no channel named torque_in",
                ));
            }
            let mut spec = ChannelSpec::new(
                SensorRole::InputTorque.model_name(),
                ChannelKind::Torque,
                "N*m",
            );
            spec.role = Some(SensorRole::InputTorque);
            spec.position = Some("stated (no torque channel recorded)".into());
            said.push(match schedule {
                TorqueSchedule::Constant(t) => format!("input torque stated {t} N·m"),
                TorqueSchedule::Cycle { phases, .. } => format!(
                    "input torque stated: {}",
                    phases
                        .iter()
                        .map(|p| format!(
                            "{} {} N·m",
                            format!("{:?}", p.kind).to_lowercase(),
                            p.torque_nm
                        ))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            });
            torque = Some((spec, schedule.clone()));
        }
        Ok(((!said.is_empty()).then(|| said.join("; ")), torque))
    }
}

/// A torque channel to add: its description and the schedule its samples follow.
type StatedTorque = Option<(ChannelSpec, TorqueSchedule)>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_schedule_reads_as_steps_with_the_bench_ramps() {
        let s = Stated::parse_schedule("0:153, 3.33:-61.2, 6.67:0").unwrap();
        assert_eq!(s.torque_nm(1.0), 153.0);
        assert_eq!(s.torque_nm(5.0), -61.2);
        assert_eq!(s.torque_nm(9.0), 0.0);
        // Half-way through the ramp centred on the reversal.
        assert!((s.torque_nm(3.33) - 0.5 * (153.0 - 61.2)).abs() < 1e-6);
        assert_eq!(s.phase_at(8.0), PhaseKind::Float);
        assert_eq!(s.phase_at(4.0), PhaseKind::Coast);
        assert_eq!(
            Stated::parse_schedule("0:76.5").unwrap(),
            TorqueSchedule::Constant(76.5)
        );
        for bad in [
            "",
            "1:153",
            "0:153,0:10",
            "0:153,2:x",
            "0:1e9",
            "0:1,3:2,2:1",
        ] {
            assert!(Stated::parse_schedule(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn flags_are_bounded_and_exclusive() {
        assert!(Stated::from_flags(Some(0.0), None, None).is_err());
        assert!(Stated::from_flags(None, Some(f64::NAN), None).is_err());
        assert!(Stated::from_flags(None, Some(1.0), Some("0:1")).is_err());
        let s = Stated::from_flags(Some(2000.0), Some(76.5), None).unwrap();
        assert_eq!(s.torque, Some(TorqueSchedule::Constant(76.5)));
    }
}
