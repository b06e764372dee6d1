//! Channels that a file names and describes itself (TDMS, UFF 58, MDF4): which of them make the
//! recording, what each is, and the one rate and length they must share.
//!
//! With a channel map (`--channels` or the sidecar `<stem>.toml`), the map's channels are looked
//! up by name (the map's `source` when it renames, else its `name`) among the file's names and
//! aliases (TDMS: `channel`, `group/channel` and `NI_ChannelName`); only those channels are read,
//! in the map's order, with the map's kinds, units and sensitivities. Without a map every numeric
//! channel the reader marks `read_without_map` is read (all of them for TDMS and UFF, the chosen
//! channel group's for MDF4): the paper bench layout when the file holds exactly its 11 names, else each
//! channel's kind is guessed from its name prefix (`acc`, `torque`, `mic`, `tacho`, as for CSV
//! headers) or, failing that, from its unit:
//!
//! | unit in the file | kind | physical unit |
//! |---|---|---|
//! | `m/s^2`, `m/s²`, `m/s2` | acceleration | as in the file |
//! | `g` | acceleration | `m/s^2` (× 9.80665, standard gravity) |
//! | `N*m`, `N·m`, `Nm`, `N m` | torque | as in the file |
//! | `Pa` | sound | as in the file |
//!
//! A guessed tacho has 1 pulse per revolution. The rate is the file's; all channels read must share
//! it (within 1e-6 relative), then their sample count.

use super::channel_map::sidecar_or_explicit;
use super::{ChannelKind, ChannelMap, ChannelSpec, LayoutSource};
use crate::error::{Error, IngestError, Result};
use std::path::Path;

/// Standard gravity, m/s² per g (3rd CGPM, 1901).
const STANDARD_GRAVITY_M_PER_S2: f64 = 9.806_65;

/// Relative tolerance for two channels' rates to count as one rate.
const RATE_REL_TOL: f64 = 1e-6;

/// A channel as the file states it.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct FileChannel {
    /// Name used in messages and, without a map, as the channel name; unique within the file.
    pub name: String,
    /// Other names a map may use for it (e.g. `group/channel`).
    pub aliases: Vec<String>,
    /// Unit stated by the file, possibly empty.
    pub unit: String,
    /// Sample rate stated by the file, Hz.
    pub sample_rate_hz: Option<f64>,
    /// Samples in the file.
    pub frames: u64,
    /// Stored data type when it cannot be read as samples (e.g. `string`); `None` when numeric.
    pub not_numeric: Option<String>,
    /// Whether the channel is read when there is no map (MDF4: only the chosen group's channels).
    pub read_without_map: bool,
}

impl FileChannel {
    fn answers_to(&self, name: &str) -> bool {
        self.name == name || self.aliases.iter().any(|a| a == name)
    }
}

/// The channels chosen for a recording.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Selection {
    /// The map describing the chosen channels, in recording order.
    pub map: ChannelMap,
    /// Where the layout came from.
    pub layout: LayoutSource,
    /// For each channel of `map`, its index among the file's channels.
    pub indices: Vec<usize>,
    /// The rate the chosen channels share, Hz (`None` when the file states none).
    pub file_rate_hz: Option<f64>,
    /// The sample count the chosen channels share.
    pub frames: u64,
}

/// Kind and physical unit guessed for a file channel, and the factor raw → physical.
pub(crate) fn guess(c: &FileChannel) -> Option<(ChannelKind, String, f64)> {
    let lower = c.name.to_ascii_lowercase();
    let by_name = [
        ("acc", ChannelKind::Acceleration),
        ("torque", ChannelKind::Torque),
        ("mic", ChannelKind::Sound),
        ("tacho", ChannelKind::Tacho),
    ]
    .into_iter()
    .find(|(p, _)| lower.starts_with(p))
    .map(|(_, k)| k);
    let unit = c.unit.trim();
    let by_unit = match unit {
        "m/s^2" | "m/s²" | "m/s2" => Some((ChannelKind::Acceleration, 1.0)),
        "g" => Some((ChannelKind::Acceleration, STANDARD_GRAVITY_M_PER_S2)),
        "N*m" | "N·m" | "Nm" | "N m" => Some((ChannelKind::Torque, 1.0)),
        "Pa" => Some((ChannelKind::Sound, 1.0)),
        _ => None,
    };
    let kind = by_name.or(by_unit.map(|(k, _)| k))?;
    match by_unit {
        Some((k, factor)) if k == kind && factor != 1.0 => {
            Some((kind, kind.default_unit().to_string(), factor))
        }
        _ if unit.is_empty() => Some((kind, kind.default_unit().to_string(), 1.0)),
        _ => Some((kind, unit.to_string(), 1.0)),
    }
}

/// The paper bench map, when the file's names are exactly its 11 channels (in any order).
fn paper_bench_fit(file: &[FileChannel]) -> Option<(ChannelMap, Vec<usize>)> {
    let bench = ChannelMap::paper_bench();
    if file.len() != bench.channels.len() {
        return None;
    }
    let indices: Option<Vec<usize>> = bench
        .channels
        .iter()
        .map(|s| file.iter().position(|c| c.name == s.name))
        .collect();
    indices.map(|i| (bench, i))
}

/// Chooses the channels of `file` for the recording `path` (see the [module docs](self)).
///
/// # Errors
/// As [`ChannelMap::load`] for the map; [`IngestError::MapChannelMissing`] for a map channel the
/// file lacks; [`IngestError::ChannelNotNumeric`]; [`IngestError::ZeroChannels`];
/// [`IngestError::ChannelMap`] when, without a map, a channel's kind cannot be guessed;
/// [`IngestError::ChannelRatesDiffer`], then [`IngestError::ChannelLengthsDiffer`].
pub(crate) fn select(
    path: &Path,
    explicit: Option<&Path>,
    file: &[FileChannel],
) -> Result<Selection> {
    let (map, layout, indices) = match sidecar_or_explicit(path, explicit)? {
        Some((map, layout)) => {
            let mut indices = Vec::with_capacity(map.channels.len());
            for s in &map.channels {
                let i = file
                    .iter()
                    .position(|c| c.answers_to(s.file_name()))
                    .ok_or_else(|| {
                        Error::Ingest(IngestError::MapChannelMissing {
                            path: path.to_path_buf(),
                            channel: s.file_name().to_string(),
                            available: file
                                .iter()
                                .map(|c| c.name.as_str())
                                .collect::<Vec<_>>()
                                .join(", "),
                        })
                    })?;
                indices.push(i);
            }
            (map, layout, indices)
        }
        None => {
            let numeric: Vec<usize> = (0..file.len())
                .filter(|&i| file[i].not_numeric.is_none() && file[i].read_without_map)
                .collect();
            let numeric_channels: Vec<FileChannel> =
                numeric.iter().map(|&i| file[i].clone()).collect();
            if let Some((bench, idx)) = paper_bench_fit(&numeric_channels) {
                let idx = idx.into_iter().map(|i| numeric[i]).collect();
                (bench, LayoutSource::AssumedPaperBench, idx)
            } else {
                let mut channels = Vec::with_capacity(numeric.len());
                for &i in &numeric {
                    let c = &file[i];
                    let (kind, unit, factor) = guess(c).ok_or_else(|| {
                        Error::Ingest(IngestError::ChannelMap {
                            path: path.to_path_buf(),
                            key: "channel".to_string(),
                            detail: format!(
                                "channel `{}` (unit `{}`) has no known name prefix (acc, torque, mic, \
                                 tacho) nor a known unit (m/s^2, g, N*m, Pa), and there is no sidecar {} \
                                 and no --channels map; a channel map is needed",
                                c.name,
                                c.unit,
                                ChannelMap::sidecar_path_for(path).display()
                            ),
                        })
                    })?;
                    let mut spec = ChannelSpec::new(c.name.clone(), kind, unit);
                    spec.sensitivity = 1.0 / factor;
                    if kind == ChannelKind::Tacho {
                        spec.pulses_per_rev = Some(1);
                    }
                    channels.push(spec);
                }
                let map = ChannelMap {
                    channels,
                    sample_rate_hz: None,
                    start_time: None,
                    axle_serial: None,
                    unstated_sensitivity: Vec::new(),
                };
                (map, LayoutSource::FileNames, numeric)
            }
        }
    };
    let Some(&first) = indices.first() else {
        return Err(Error::Ingest(IngestError::ZeroChannels {
            path: path.to_path_buf(),
        }));
    };
    let mut file_rate_hz: Option<(usize, f64)> = None;
    for &i in &indices {
        let c = &file[i];
        if let Some(found) = &c.not_numeric {
            return Err(Error::Ingest(IngestError::ChannelNotNumeric {
                path: path.to_path_buf(),
                channel: c.name.clone(),
                found: found.clone(),
            }));
        }
        match (file_rate_hz, c.sample_rate_hz) {
            (None, Some(r)) => file_rate_hz = Some((i, r)),
            (Some((j, r0)), Some(r)) if (r - r0).abs() > RATE_REL_TOL * r0 => {
                return Err(Error::Ingest(IngestError::ChannelRatesDiffer {
                    path: path.to_path_buf(),
                    first_channel: file[j].name.clone(),
                    first_rate_hz: r0,
                    channel: c.name.clone(),
                    rate_hz: r,
                }));
            }
            _ => {}
        }
        // After the rates: channels at two rates mostly differ in length too.
        if c.frames != file[first].frames {
            return Err(Error::Ingest(IngestError::ChannelLengthsDiffer {
                path: path.to_path_buf(),
                first_channel: file[first].name.clone(),
                first_frames: file[first].frames,
                channel: c.name.clone(),
                frames: c.frames,
            }));
        }
    }
    Ok(Selection {
        map,
        layout,
        file_rate_hz: file_rate_hz.map(|(_, r)| r),
        frames: file[first].frames,
        indices,
    })
}
