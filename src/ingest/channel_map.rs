//! Channel maps: the sidecar TOML that names and scales a recording's channels.
//!
//! # Sidecar format
//!
//! A recording `run.wav` (or `run.csv`, `run.csv.gz`) may have a sidecar `run.toml` beside it;
//! `--channels map.toml` names one explicitly and wins over the sidecar.
//!
//! ```toml
//! sample_rate_hz = 4000.0                # optional; needed for CSV without a time_s column
//! start_time = "2024-05-01T08:30:00Z"    # optional, RFC 3339
//! axle_serial = "AX-0042"                # optional
//!
//! [[channel]]
//! name = "acc_pinion"                    # required, unique
//! kind = "acceleration"                  # required: acceleration | torque | sound | tacho
//! unit = "m/s^2"                         # physical unit; default m/s^2, N*m, Pa, V by kind
//! sensitivity = 10.0                     # raw units per physical unit, finite > 0; default 1
//! full_scale = 1000.0                    # raw units at digital full scale (WAV only), finite > 0; default 1
//! position = "pinion bearing, vertical"  # optional, free text
//!
//! [[channel]]
//! name = "tacho"
//! kind = "tacho"
//! unit = "V"
//! pulses_per_rev = 1                     # required for tacho (>= 1), rejected on other kinds
//! shaft = "pinion"                       # optional: pinion | gear
//! source = "Tacho 1"                     # optional: the channel's name in the file (CSV, TDMS, UFF)
//!
//! [[channel]]
//! name = "acc_z"                         # the bench's own name
//! kind = "acceleration"
//! role = "pinion_bearing"                # optional: where it sits in the model's terms
//! ```
//!
//! `role` tells the comparator which of the model's sensors a channel is, whatever its name:
//! `pinion_bearing`, `ring_gear_bearing`, `differential` (accelerometers; the model's
//! `acc_pinion`, `acc_ring`, `acc_diff`), `input_torque`, `output_torque_left`,
//! `output_torque_right` (torque; `torque_in`, `torque_out_left`, `torque_out_right`). A channel
//! named as the model names it has that role without saying so. A role on the wrong kind, two
//! channels in one role, or a role whose model name another channel already uses is an error.
//!
//! Channels are matched to a WAV file by order and to a CSV file by header name (`source` when
//! given, else `name`); the map must list exactly as many channels as the file has (besides
//! `time_s`). Files that name and describe their own channels (TDMS, UFF) are matched by name
//! too, and there the map may list a subset: only its channels are read (see
//! the reader of each such format).
//! Unknown keys, a misspelt kind, a non-positive sensitivity or full scale, duplicate names and a
//! tacho without `pulses_per_rev` are errors naming the map file and the key.
//!
//! # Which map is used
//!
//! 1. `ReadOptions::channel_map` (`--channels`): [`LayoutSource::Explicit`];
//! 2. the sidecar `<stem>.toml`: [`LayoutSource::Sidecar`];
//! 3. with 11 channels (and, for CSV, the bench's channel names), [`ChannelMap::paper_bench`]:
//!    [`LayoutSource::AssumedPaperBench`];
//! 4. for CSV, the header names with kinds guessed from the prefixes `acc`, `torque`, `mic`, `tacho`
//!    (unit as for the kind, sensitivity 1): [`LayoutSource::HeaderNames`];
//! 5. when no name says a kind (a WAV of other than 11 channels, CSV columns `a1,a2,…`), every
//!    channel an accelerometer in the file's units: [`LayoutSource::AssumedAccelerometers`];
//! 6. otherwise (some CSV names say a kind, some do not) an [`IngestError::ChannelMap`] saying
//!    that a map is needed.

use super::{ChannelKind, ChannelMap, ChannelSpec, LayoutSource, SensorRole, Shaft};
use crate::error::IngestError;
use crate::error::{Error, Result};
use serde::Deserialize;
use std::collections::HashSet;
use std::path::{Path, PathBuf};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMap {
    sample_rate_hz: Option<f64>,
    start_time: Option<String>,
    axle_serial: Option<String>,
    #[serde(default)]
    channel: Vec<RawChannel>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawChannel {
    name: String,
    kind: String,
    unit: Option<String>,
    sensitivity: Option<f64>,
    full_scale: Option<f64>,
    position: Option<String>,
    pulses_per_rev: Option<i64>,
    shaft: Option<String>,
    source: Option<String>,
    role: Option<String>,
}

const KIND_LIST: &str = "acceleration, torque, sound, tacho";

fn map_err(path: &Path, key: impl Into<String>, detail: impl Into<String>) -> Error {
    Error::Ingest(IngestError::ChannelMap {
        path: path.to_path_buf(),
        key: key.into(),
        detail: detail.into(),
    })
}

/// Finds the key a TOML error is about: the `key = ` on the error's line, else a back-quoted name.
fn toml_error_key(text: &str, err: &toml::de::Error) -> String {
    let mut prefix = String::new();
    if let Some(span) = err.span() {
        let start = span.start.min(text.len());
        let before = text.get(..start).unwrap_or("");
        let tables = before.matches("[[channel]]").count();
        if tables > 0 {
            prefix = format!("channel[{}].", tables - 1);
        }
        let line_start = before.rfind('\n').map_or(0, |i| i + 1);
        let line_end = text
            .get(start..)
            .and_then(|rest| rest.find('\n'))
            .map_or(text.len(), |i| start + i);
        if let Some(line) = text.get(line_start..line_end)
            && let Some((key, _)) = line.split_once('=')
        {
            let key = key.trim();
            if !key.is_empty() && !key.starts_with('[') {
                return format!("{prefix}{key}");
            }
        }
    }
    let msg = err.message();
    if let Some(a) = msg.find('`')
        && let Some(len) = msg[a + 1..].find('`')
    {
        return format!("{prefix}{}", &msg[a + 1..a + 1 + len]);
    }
    if prefix.is_empty() {
        "(document)".to_string()
    } else {
        prefix.trim_end_matches('.').to_string()
    }
}

/// Checks the shape `YYYY-MM-DDTHH:MM:SS[.frac](Z|±HH:MM)` of an RFC 3339 timestamp.
fn is_rfc3339(s: &str) -> bool {
    let b = s.as_bytes();
    let digits =
        |r: std::ops::Range<usize>| b.get(r).is_some_and(|d| d.iter().all(u8::is_ascii_digit));
    if b.len() < 20
        || !digits(0..4)
        || b[4] != b'-'
        || !digits(5..7)
        || b[7] != b'-'
        || !digits(8..10)
        || !matches!(b[10], b'T' | b't' | b' ')
        || !digits(11..13)
        || b[13] != b':'
        || !digits(14..16)
        || b[16] != b':'
        || !digits(17..19)
    {
        return false;
    }
    let num =
        |r: std::ops::Range<usize>| s.get(r).and_then(|t| t.parse::<u32>().ok()).unwrap_or(99);
    if !(1..=12).contains(&num(5..7))
        || !(1..=31).contains(&num(8..10))
        || num(11..13) > 23
        || num(14..16) > 59
        || num(17..19) > 60
    {
        return false;
    }
    let mut i = 19;
    if b[i] == b'.' {
        i += 1;
        let start = i;
        while i < b.len() && b[i].is_ascii_digit() {
            i += 1;
        }
        if i == start {
            return false;
        }
    }
    match b.get(i) {
        Some(b'Z' | b'z') => i + 1 == b.len(),
        Some(b'+' | b'-') => {
            i + 6 == b.len() && digits(i + 1..i + 3) && b[i + 3] == b':' && digits(i + 4..i + 6)
        }
        _ => false,
    }
}

/// Writes `s` as a TOML basic string.
fn toml_string(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\t' => out.push_str("\\t"),
            '\r' => out.push_str("\\r"),
            c if c.is_control() => out.push_str(&format!("\\u{:04X}", c as u32)),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// Writes a finite f64 so that TOML reads it back as the same float.
fn toml_float(x: f64) -> String {
    let s = format!("{x:?}");
    if s.contains('.') || s.contains('e') || s.contains("inf") || s.contains("NaN") {
        s
    } else {
        format!("{s}.0")
    }
}

impl ChannelMap {
    /// Reads and validates a channel map TOML file (format in the [module docs](self)).
    ///
    /// # Errors
    /// [`Error::Io`] if unreadable; [`IngestError::ChannelMap`] for bad syntax, unknown keys, bad values;
    /// [`IngestError::DuplicateChannel`] for a repeated name.
    pub fn load(path: &Path) -> Result<Self> {
        crate::files::check_regular_file(path, "channel map")?;
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml_str(&text, path)
    }

    /// Parses and validates channel-map TOML text; `path` is only used in error messages.
    ///
    /// # Errors
    /// As [`ChannelMap::load`].
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Self> {
        let raw: RawMap = toml::from_str(text).map_err(|e| {
            let key = toml_error_key(text, &e);
            map_err(path, key, e.to_string().trim_end().replace('\n', " | "))
        })?;
        let mut channels = Vec::with_capacity(raw.channel.len());
        let mut unstated_sensitivity = Vec::new();
        for (i, c) in raw.channel.into_iter().enumerate() {
            let key = |k: &str| format!("channel[{i}].{k}");
            let kind = ChannelKind::from_name(c.kind.trim()).ok_or_else(|| {
                map_err(
                    path,
                    key("kind"),
                    format!(
                        "channel `{}`: kind `{}` is not one of {KIND_LIST}",
                        c.name, c.kind
                    ),
                )
            })?;
            let pulses_per_rev = match c.pulses_per_rev {
                None => None,
                Some(p) => Some(u32::try_from(p).map_err(|_| {
                    map_err(
                        path,
                        key("pulses_per_rev"),
                        format!(
                            "channel `{}`: pulses_per_rev is {p}, expected an integer >= 1",
                            c.name
                        ),
                    )
                })?),
            };
            let shaft = match c.shaft.as_deref().map(str::trim) {
                None => None,
                Some("pinion") => Some(Shaft::Pinion),
                Some("gear") => Some(Shaft::Gear),
                Some(other) => {
                    return Err(map_err(
                        path,
                        key("shaft"),
                        format!(
                            "channel `{}`: shaft `{other}` is not one of pinion, gear",
                            c.name
                        ),
                    ));
                }
            };
            let role = match c.role.as_deref().map(str::trim) {
                None => None,
                Some(r) => Some(SensorRole::from_name(r).ok_or_else(|| {
                    map_err(
                        path,
                        key("role"),
                        format!(
                            "channel `{}`: role `{r}` is not one of {}",
                            c.name,
                            SensorRole::ALL.map(SensorRole::as_str).join(", ")
                        ),
                    )
                })?),
            };
            if c.sensitivity.is_none() && kind != ChannelKind::Tacho {
                unstated_sensitivity.push(c.name.trim().to_string());
            }
            channels.push(ChannelSpec {
                name: c.name.trim().to_string(),
                kind,
                unit: c.unit.unwrap_or_else(|| kind.default_unit().to_string()),
                sensitivity: c.sensitivity.unwrap_or(1.0),
                full_scale: c.full_scale.unwrap_or(1.0),
                position: c.position,
                pulses_per_rev,
                shaft,
                source: c.source.map(|s| s.trim().to_string()),
                role,
            });
        }
        let map = ChannelMap {
            channels,
            sample_rate_hz: raw.sample_rate_hz,
            start_time: raw.start_time,
            axle_serial: raw.axle_serial,
            unstated_sensitivity,
        };
        map.validate(path)?;
        Ok(map)
    }

    /// Checks the map's values; `path` is only used in error messages.
    ///
    /// # Errors
    /// [`IngestError::ChannelMap`] naming the key (sensitivity/full_scale not finite > 0, empty or
    /// reserved name, tacho without `pulses_per_rev` ≥ 1, bad rate or start time);
    /// [`IngestError::DuplicateChannel`] for a repeated name.
    pub fn validate(&self, path: &Path) -> Result<()> {
        if let Some(rate) = self.sample_rate_hz
            && !(rate.is_finite() && rate > 0.0)
        {
            return Err(map_err(
                path,
                "sample_rate_hz",
                format!("sample_rate_hz is {rate}, expected a finite number > 0 Hz"),
            ));
        }
        if let Some(t) = &self.start_time
            && !is_rfc3339(t)
        {
            return Err(map_err(
                path,
                "start_time",
                format!("start_time `{t}` is not an RFC 3339 time such as 2024-05-01T08:30:00Z"),
            ));
        }
        let mut seen = HashSet::new();
        for (i, c) in self.channels.iter().enumerate() {
            let key = |k: &str| format!("channel[{i}].{k}");
            if c.name.is_empty() {
                return Err(map_err(path, key("name"), "channel name is empty"));
            }
            if crate::ingest::csv::time_column_scale(&c.name).is_some() {
                return Err(map_err(
                    path,
                    key("name"),
                    format!(
                        "`{}` is a time column's name in a CSV file (time_s, time, t, Time [s], …): name the channel otherwise",
                        c.name
                    ),
                ));
            }
            if !seen.insert(c.name.as_str()) {
                return Err(Error::Ingest(IngestError::DuplicateChannel {
                    path: path.to_path_buf(),
                    name: c.name.clone(),
                }));
            }
            for (field, value) in [("sensitivity", c.sensitivity), ("full_scale", c.full_scale)] {
                if !(value.is_finite() && value > 0.0) {
                    return Err(map_err(
                        path,
                        key(field),
                        format!(
                            "channel `{}`: {field} is {value}, expected a finite number > 0",
                            c.name
                        ),
                    ));
                }
            }
            if let Some(r) = c.role {
                if r.kind() != c.kind {
                    return Err(map_err(
                        path,
                        key("role"),
                        format!(
                            "channel `{}` is {}, but role `{r}` is a {} channel's",
                            c.name,
                            c.kind,
                            r.kind()
                        ),
                    ));
                }
                if let Some(other) = self.channels.iter().find(|o| {
                    !std::ptr::eq(*o, c) && (o.role() == Some(r) || o.name == r.model_name())
                }) {
                    return Err(map_err(
                        path,
                        key("role"),
                        format!(
                            "channel `{}` has role `{r}`, which channel `{}` already has (as `{}`)",
                            c.name,
                            other.name,
                            r.model_name()
                        ),
                    ));
                }
            }
            match (c.kind, c.pulses_per_rev) {
                (ChannelKind::Tacho, None) => {
                    return Err(map_err(
                        path,
                        key("pulses_per_rev"),
                        format!("tacho channel `{}` needs pulses_per_rev (>= 1)", c.name),
                    ));
                }
                (ChannelKind::Tacho, Some(0)) => {
                    return Err(map_err(
                        path,
                        key("pulses_per_rev"),
                        format!(
                            "tacho channel `{}`: pulses_per_rev is 0, expected >= 1",
                            c.name
                        ),
                    ));
                }
                (kind, Some(p)) if kind != ChannelKind::Tacho => {
                    return Err(map_err(
                        path,
                        key("pulses_per_rev"),
                        format!(
                            "channel `{}` is {kind}, but pulses_per_rev = {p} only applies to tacho channels",
                            c.name
                        ),
                    ));
                }
                _ => {}
            }
        }
        Ok(())
    }

    /// The map as sidecar TOML text (the format in the [module docs](self)); `load` reads it back.
    pub fn to_toml_string(&self) -> String {
        let mut out = String::new();
        if let Some(rate) = self.sample_rate_hz {
            out.push_str(&format!("sample_rate_hz = {}\n", toml_float(rate)));
        }
        if let Some(t) = &self.start_time {
            out.push_str(&format!("start_time = {}\n", toml_string(t)));
        }
        if let Some(s) = &self.axle_serial {
            out.push_str(&format!("axle_serial = {}\n", toml_string(s)));
        }
        for c in &self.channels {
            out.push_str("\n[[channel]]\n");
            out.push_str(&format!("name = {}\n", toml_string(&c.name)));
            out.push_str(&format!("kind = {}\n", toml_string(c.kind.as_str())));
            out.push_str(&format!("unit = {}\n", toml_string(&c.unit)));
            out.push_str(&format!("sensitivity = {}\n", toml_float(c.sensitivity)));
            out.push_str(&format!("full_scale = {}\n", toml_float(c.full_scale)));
            if let Some(p) = &c.position {
                out.push_str(&format!("position = {}\n", toml_string(p)));
            }
            if let Some(p) = c.pulses_per_rev {
                out.push_str(&format!("pulses_per_rev = {p}\n"));
            }
            if let Some(s) = c.shaft {
                out.push_str(&format!("shaft = {}\n", toml_string(s.as_str())));
            }
            if let Some(s) = &c.source {
                out.push_str(&format!("source = {}\n", toml_string(s)));
            }
            if let Some(r) = c.role {
                out.push_str(&format!("role = {}\n", toml_string(r.as_str())));
            }
        }
        out
    }

    /// Validates the map and writes it as TOML to exactly `path`.
    ///
    /// # Errors
    /// As [`ChannelMap::validate`]; [`Error::Io`] if the file cannot be written.
    pub fn save(&self, path: &Path) -> Result<()> {
        self.validate(path)?;
        std::fs::write(path, self.to_toml_string()).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })
    }

    /// Writes the map as the sidecar of `recording` (see [`ChannelMap::sidecar_path_for`]) and
    /// returns the sidecar's path.
    ///
    /// # Errors
    /// As [`ChannelMap::save`].
    pub fn write_sidecar(&self, recording: &Path) -> Result<PathBuf> {
        let sidecar = Self::sidecar_path_for(recording);
        self.save(&sidecar)?;
        Ok(sidecar)
    }

    /// The sidecar path of a recording: `<stem>.toml` beside it (`x.csv.gz` → `x.toml`).
    pub fn sidecar_path_for(recording: &Path) -> PathBuf {
        let name = recording
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let lower = name.to_ascii_lowercase();
        let mut stem = name.as_str();
        if lower.ends_with(".gz") {
            stem = &stem[..stem.len() - 3];
        }
        if let Some(dot) = stem.rfind('.')
            && dot > 0
        {
            stem = &stem[..dot];
        }
        recording.with_file_name(format!("{stem}.toml"))
    }

    /// The paper's 11-channel bench (Fig. 16–19): 3 accelerometers, 3 torque sensors,
    /// 4 microphones, 1 tachometer (1 pulse/rev on the pinion); all sensitivity 1 and full scale 1,
    /// i.e. the stored values are taken as physical units. No sample rate (the file's is used).
    pub fn paper_bench() -> Self {
        use ChannelKind::*;
        let mut channels: Vec<ChannelSpec> = [
            ("acc_pinion", Acceleration),
            ("acc_ring", Acceleration),
            ("acc_diff", Acceleration),
            ("torque_in", Torque),
            ("torque_out_left", Torque),
            ("torque_out_right", Torque),
            ("mic_front", Sound),
            ("mic_rear", Sound),
            ("mic_left", Sound),
            ("mic_right", Sound),
            ("tacho", Tacho),
        ]
        .into_iter()
        .map(|(name, kind)| ChannelSpec::new(name, kind, kind.default_unit()))
        .collect();
        if let Some(t) = channels.last_mut() {
            t.pulses_per_rev = Some(1);
            t.shaft = Some(Shaft::Pinion);
        }
        ChannelMap {
            channels,
            sample_rate_hz: None,
            start_time: None,
            axle_serial: None,
            unstated_sensitivity: Vec::new(),
        }
    }

    /// A map guessed from CSV header names: kind from the prefixes `acc`, `torque`, `mic`, `tacho`
    /// (case-insensitive), unit as for the kind, sensitivity 1; `None` if any name has no known prefix.
    pub fn from_header_names(names: &[String]) -> Option<Self> {
        let mut channels = Vec::with_capacity(names.len());
        for name in names {
            let lower = name.to_ascii_lowercase();
            let kind = [
                ("acc", ChannelKind::Acceleration),
                ("torque", ChannelKind::Torque),
                ("mic", ChannelKind::Sound),
                ("tacho", ChannelKind::Tacho),
            ]
            .into_iter()
            .find(|(p, _)| lower.starts_with(p))
            .map(|(_, k)| k)?;
            let mut spec = ChannelSpec::new(name.clone(), kind, kind.default_unit());
            if kind == ChannelKind::Tacho {
                spec.pulses_per_rev = Some(1);
            }
            channels.push(spec);
        }
        Some(ChannelMap {
            channels,
            sample_rate_hz: None,
            start_time: None,
            axle_serial: None,
            unstated_sensitivity: Vec::new(),
        })
    }
}

/// The explicit map if given, else the sidecar `<stem>.toml` if it exists, else `None`.
///
/// # Errors
/// As [`ChannelMap::load`]; [`Error::NotRegularFile`] when something that is not a regular file
/// sits at the sidecar's path.
pub(crate) fn sidecar_or_explicit(
    recording: &Path,
    explicit: Option<&Path>,
) -> Result<Option<(ChannelMap, LayoutSource)>> {
    if let Some(p) = explicit {
        return Ok(Some((
            ChannelMap::load(p)?,
            LayoutSource::Explicit(p.to_path_buf()),
        )));
    }
    let sidecar = ChannelMap::sidecar_path_for(recording);
    // A sidecar that exists but is not a readable regular file (a directory, a FIFO, a link
    // loop) is an error naming it, never a silently assumed layout.
    if let Some(sidecar) = crate::files::optional_regular_file(&sidecar, "sidecar channel map")? {
        let map = ChannelMap::load(&sidecar)?;
        return Ok(Some((map, LayoutSource::Sidecar(sidecar))));
    }
    Ok(None)
}

/// Finds the channel map for a recording with `file_channels` channels (CSV: `header` names).
///
/// Order: explicit map, sidecar, paper bench (11 channels; for CSV only if the names match),
/// CSV header names; else [`IngestError::ChannelMap`].
pub(crate) fn resolve(
    recording: &Path,
    explicit: Option<&Path>,
    file_channels: usize,
    header: Option<&[String]>,
) -> Result<(ChannelMap, LayoutSource)> {
    if let Some(found) = sidecar_or_explicit(recording, explicit)? {
        return Ok(found);
    }
    let sidecar = ChannelMap::sidecar_path_for(recording);
    if file_channels == 11 {
        let bench = ChannelMap::paper_bench();
        let fits = match header {
            None => true,
            Some(names) => bench.channels.iter().all(|c| names.contains(&c.name)),
        };
        if fits {
            return Ok((bench, LayoutSource::AssumedPaperBench));
        }
    }
    if let Some(names) = header
        && let Some(map) = ChannelMap::from_header_names(names)
    {
        return Ok((map, LayoutSource::HeaderNames));
    }
    // No name says a kind: a bench that records vibration only (a mono WAV, `a1,a2,…` columns).
    // A name that says one kind beside names that say none is ambiguous, and needs a map.
    let says_a_kind = |n: &String| ChannelMap::from_header_names(std::slice::from_ref(n)).is_some();
    if file_channels > 0 && !header.is_some_and(|h| h.iter().any(says_a_kind)) {
        let names: Vec<String> = match header {
            Some(h) => h.to_vec(),
            None => (1..=file_channels).map(|i| format!("acc_{i}")).collect(),
        };
        let channels = names
            .into_iter()
            .map(|n| ChannelSpec::new(n, ChannelKind::Acceleration, "as recorded"))
            .collect();
        let map = ChannelMap {
            channels,
            sample_rate_hz: None,
            start_time: None,
            axle_serial: None,
            unstated_sensitivity: Vec::new(),
        };
        return Ok((map, LayoutSource::AssumedAccelerometers));
    }
    Err(map_err(
        recording,
        "channel",
        format!(
            "the file has {file_channels} channels{}, no sidecar {} and no --channels map; \
             some names say a kind (acc, torque, mic, tacho) and some do not, so a channel map is needed",
            header.map_or(String::new(), |h| format!(" ({})", h.join(", "))),
            sidecar.display()
        ),
    ))
}
