//! The feature schema: one identifier per feature ([`FeatureId`]) with its one stable name
//! ([`FeatureId::key`], also its `Display`, `FromStr` and serde form), a label for people, its
//! unit and what it measures, and how to read its value off a channel's [`ChannelFeatures`].
//!
//! ## Which output uses which name
//!
//! | name | method | used by |
//! |---|---|---|
//! | the key (`crest_factor`, `mesh_1x`, `mesh_1x_over_rms`, `gear_shaft_fm4`, `wavelet_band_3`, `spl_db`) | [`FeatureId::key`] | the history's `features` rows, `limits` and `alarms` indicators (`monitor`), trend CSV columns and figure names, `compare`'s `indicators.csv` and compare.json `indicators`, the `analyze` CSV headers (`blocks.csv`, `summary.csv`) and trend figure names |
//! | the comparator's name (`crest`, `mesh_1x/rms`, `wp3_band3`, `rms_part2/rms`) | [`FeatureId::vector_key`] | the comparator's feature vectors (`<channel>.<name>`): segment features in diagnosis.json and compare.json, the signature libraries and their cache |
//!
//! The two differ where the comparator spelled a feature its own way before there was a schema
//! (`crest` vs `crest_factor`, `wp3_band<i>` vs `wavelet_band_<i>`, `<order>/rms` vs
//! `<order>_over_rms`); both stay, so that no output changes. The comparator's window-level
//! features (level profile, bursts, level ratios) have no history counterpart; their keys follow
//! the key style (`rms_part2_over_rms`, `burst_rate_per_s`, `rms_over_rms_segment0`).

use std::borrow::Cow;
use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use super::types::{
    BlockOptions, ChannelFeatures, GearFeatures, MIN_SAMPLES_PER_REV, RegimeOptions,
    SPEED_SEARCH_FRACTION, WAVELET, WAVELET_LEVEL,
};
use crate::dsp::order::OrderName;
use crate::dsp::wavelet::band_edges_hz;
use crate::error::{Error, Result};
use crate::ingest::ChannelKind;

/// Sound pressure level reference, Pa (20 µPa, ISO 1683).
pub const SPL_REFERENCE_PA: f64 = 20e-6;

/// Number of wavelet-packet bands, 2^[`WAVELET_LEVEL`].
pub const WAVELET_BANDS: usize = 1 << WAVELET_LEVEL;

/// A TSA gear condition metric (a field of [`GearFeatures`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum GearMetric {
    /// FM0: peak-to-peak of the TSA over the sum of the mesh harmonic amplitudes.
    Fm0,
    /// FM4: Pearson kurtosis of the difference signal.
    Fm4,
    /// M6A: sixth normalized moment of the difference signal.
    M6a,
    /// M8A: eighth normalized moment of the difference signal.
    M8a,
    /// ER: energy ratio RMS(difference) / RMS(regular).
    Er,
    /// SLF: sideband level factor at the first mesh harmonic.
    Slf,
    /// NA4: kurtosis of the residual over the run's mean residual variance so far.
    Na4,
}

impl GearMetric {
    /// Every metric, in the order of [`GearFeatures`]' fields.
    pub const ALL: [GearMetric; 7] = [
        GearMetric::Fm0,
        GearMetric::Fm4,
        GearMetric::M6a,
        GearMetric::M8a,
        GearMetric::Er,
        GearMetric::Slf,
        GearMetric::Na4,
    ];

    /// `fm0`, `fm4`, `m6a`, `m8a`, `er`, `slf` or `na4` (the field name).
    pub const fn key(self) -> &'static str {
        match self {
            GearMetric::Fm0 => "fm0",
            GearMetric::Fm4 => "fm4",
            GearMetric::M6a => "m6a",
            GearMetric::M8a => "m8a",
            GearMetric::Er => "er",
            GearMetric::Slf => "slf",
            GearMetric::Na4 => "na4",
        }
    }

    /// `FM0`, `FM4`, `M6A`, `M8A`, `ER`, `SLF` or `NA4`.
    pub const fn label(self) -> &'static str {
        match self {
            GearMetric::Fm0 => "FM0",
            GearMetric::Fm4 => "FM4",
            GearMetric::M6a => "M6A",
            GearMetric::M8a => "M8A",
            GearMetric::Er => "ER",
            GearMetric::Slf => "SLF",
            GearMetric::Na4 => "NA4",
        }
    }

    /// The metric's value in `g`.
    pub fn of(self, g: &GearFeatures) -> Option<f64> {
        match self {
            GearMetric::Fm0 => g.fm0,
            GearMetric::Fm4 => g.fm4,
            GearMetric::M6a => g.m6a,
            GearMetric::M8a => g.m8a,
            GearMetric::Er => g.er,
            GearMetric::Slf => g.slf,
            GearMetric::Na4 => g.na4,
        }
    }

    fn from_key(s: &str) -> Option<GearMetric> {
        GearMetric::ALL.into_iter().find(|m| m.key() == s)
    }
}

/// The unit of a feature's value (before the comparator takes its natural log).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unit {
    /// The channel's unit (`m/s^2`, `Pa`, …).
    Channel,
    /// Dimensionless (ratios, moments, shares).
    Dimensionless,
    /// dB re 20 µPa.
    DbSpl,
    /// Events per second.
    PerSecond,
}

impl Unit {
    /// `channel unit`, `dimensionless`, `dB re 20 µPa` or `1/s`.
    pub const fn as_str(self) -> &'static str {
        match self {
            Unit::Channel => "channel unit",
            Unit::Dimensionless => "dimensionless",
            Unit::DbSpl => "dB re 20 µPa",
            Unit::PerSecond => "1/s",
        }
    }
}

/// One feature of one channel.
///
/// Channel features ([`FeatureId::value`] reads them off [`ChannelFeatures`]) and the
/// comparator's window features computed from a window's samples (`LevelPart`, `BurstRate`,
/// `BurstOccupancy`) or across segments (`RmsOverSegment0`, `PeakOverSegment0`), for which
/// `value` is `None`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum FeatureId {
    /// RMS including the mean, channel unit.
    Rms,
    /// Mean, channel unit.
    Mean,
    /// Largest |sample|, channel unit.
    Peak,
    /// max − min, channel unit.
    PeakToPeak,
    /// AC RMS (standard deviation, population), channel unit.
    RmsAc,
    /// Peak over RMS.
    CrestFactor,
    /// Population skewness.
    Skewness,
    /// Pearson kurtosis (normal = 3).
    Kurtosis,
    /// A named order's amplitude (one-sided peak, Hann), channel unit.
    Order(OrderName),
    /// A named order's amplitude over the AC RMS.
    OrderOverRms(OrderName),
    /// Sum of the four first-mesh-harmonic sidebands' amplitudes over the AC RMS.
    MeshSidebandsOverRms,
    /// Envelope-spectrum amplitude at pinion order 1 of the band around the mesh order, channel
    /// unit.
    EnvelopePinion1x,
    /// [`FeatureId::EnvelopePinion1x`] over the AC RMS.
    EnvelopePinion1xOverRms,
    /// A TSA metric on the pinion shaft.
    Gear(GearMetric),
    /// A TSA metric on the gear shaft.
    GearShaft(GearMetric),
    /// Wavelet-packet energy fraction of band `i` (0-based, frequency order).
    WaveletBand(u8),
    /// Sound pressure level of a microphone (its AC RMS re 20 µPa).
    SplDb,
    /// AC RMS of the `k`-th fifth of a window over the window's AC RMS.
    LevelPart(u8),
    /// Rising crossings of 3 × the median of a window's 5 ms difference envelope per second, plus
    /// one.
    BurstRate,
    /// Share of a window's 5 ms frames above 2 × the median, plus 0.01.
    BurstOccupancy,
    /// A later segment's window AC RMS over the first segment's.
    RmsOverSegment0,
    /// A later segment's window peak |sample − mean| over the first segment's AC RMS.
    PeakOverSegment0,
}

impl FeatureId {
    /// The first-mesh-harmonic sidebands, as [`FeatureId::MeshSidebandsOverRms`] sums them.
    pub const MESH_1X_SIDEBANDS: [OrderName; 4] = OrderName::MESH_1X_SIDEBANDS;

    /// The wavelet-packet bands, lowest first.
    pub fn wavelet_bands() -> impl Iterator<Item = FeatureId> {
        (0..WAVELET_BANDS).filter_map(|i| u8::try_from(i).ok().map(FeatureId::WaveletBand))
    }

    /// The feature's one stable name (module docs: which outputs use it).
    pub fn key(&self) -> Cow<'static, str> {
        match *self {
            FeatureId::Rms => "rms".into(),
            FeatureId::Mean => "mean".into(),
            FeatureId::Peak => "peak".into(),
            FeatureId::PeakToPeak => "peak_to_peak".into(),
            FeatureId::RmsAc => "rms_ac".into(),
            FeatureId::CrestFactor => "crest_factor".into(),
            FeatureId::Skewness => "skewness".into(),
            FeatureId::Kurtosis => "kurtosis".into(),
            FeatureId::Order(o) => o.as_str().into(),
            FeatureId::OrderOverRms(o) => format!("{o}_over_rms").into(),
            FeatureId::MeshSidebandsOverRms => "mesh_1x_sidebands_over_rms".into(),
            FeatureId::EnvelopePinion1x => "envelope_pinion_1x".into(),
            FeatureId::EnvelopePinion1xOverRms => "envelope_pinion_1x_over_rms".into(),
            FeatureId::Gear(m) => m.key().into(),
            FeatureId::GearShaft(m) => format!("gear_shaft_{}", m.key()).into(),
            FeatureId::WaveletBand(i) => format!("wavelet_band_{i}").into(),
            FeatureId::SplDb => "spl_db".into(),
            FeatureId::LevelPart(k) => format!("rms_part{k}_over_rms").into(),
            FeatureId::BurstRate => "burst_rate_per_s".into(),
            FeatureId::BurstOccupancy => "burst_occupancy".into(),
            FeatureId::RmsOverSegment0 => "rms_over_rms_segment0".into(),
            FeatureId::PeakOverSegment0 => "peak_over_rms_segment0".into(),
        }
    }

    /// The feature's name in the comparator's feature vectors (`<channel>.<name>`, module docs):
    /// `crest` for the crest factor, `<order>/rms` for an order over the RMS, `wp3_band<i>` for a
    /// wavelet band (3 = [`WAVELET_LEVEL`]), `rms_part<k>/rms`, `rms/rms_segment0`,
    /// `peak/rms_segment0`, `mesh_1x_sidebands/rms`, `envelope_pinion_1x/rms`; every other
    /// feature under its [`key`](FeatureId::key).
    pub fn vector_key(&self) -> Cow<'static, str> {
        match *self {
            FeatureId::CrestFactor => "crest".into(),
            FeatureId::OrderOverRms(o) => format!("{o}/rms").into(),
            FeatureId::MeshSidebandsOverRms => "mesh_1x_sidebands/rms".into(),
            FeatureId::EnvelopePinion1xOverRms => "envelope_pinion_1x/rms".into(),
            FeatureId::WaveletBand(i) => format!("wp{WAVELET_LEVEL}_band{i}").into(),
            FeatureId::LevelPart(k) => format!("rms_part{k}/rms").into(),
            FeatureId::RmsOverSegment0 => "rms/rms_segment0".into(),
            FeatureId::PeakOverSegment0 => "peak/rms_segment0".into(),
            _ => self.key(),
        }
    }

    /// The comparator's name of this feature of `channel`: `<channel>.<vector_key>`.
    pub fn vector_name(&self, channel: &str) -> String {
        format!("{channel}.{}", self.vector_key())
    }

    /// The feature a comparator vector key names (`wp3_band3` → `WaveletBand(3)`), among
    /// `candidates`; `None` for a key none of them has.
    pub fn from_vector_key(key: &str, candidates: &[FeatureId]) -> Option<FeatureId> {
        candidates.iter().copied().find(|id| id.vector_key() == key)
    }

    /// For people: `crest factor`, `mesh 1× amplitude`, `gear-shaft FM4`, `wavelet band 3 of 8`, ….
    pub fn label(&self) -> String {
        match *self {
            FeatureId::Rms => "RMS".into(),
            FeatureId::Mean => "mean".into(),
            FeatureId::Peak => "peak".into(),
            FeatureId::PeakToPeak => "peak-to-peak".into(),
            FeatureId::RmsAc => "AC RMS".into(),
            FeatureId::CrestFactor => "crest factor".into(),
            FeatureId::Skewness => "skewness".into(),
            FeatureId::Kurtosis => "kurtosis (Pearson)".into(),
            FeatureId::Order(o) => format!("{} amplitude", o.label()),
            FeatureId::OrderOverRms(o) => format!("{} amplitude over AC RMS", o.label()),
            FeatureId::MeshSidebandsOverRms => "mesh 1× sidebands over AC RMS".into(),
            FeatureId::EnvelopePinion1x => "envelope at pinion 1×".into(),
            FeatureId::EnvelopePinion1xOverRms => "envelope at pinion 1× over AC RMS".into(),
            FeatureId::Gear(m) => m.label().into(),
            FeatureId::GearShaft(m) => format!("gear-shaft {}", m.label()),
            FeatureId::WaveletBand(i) => format!("wavelet band {i} of {WAVELET_BANDS}"),
            FeatureId::SplDb => "sound pressure level".into(),
            FeatureId::LevelPart(k) => format!("level of window part {k} over the whole window's"),
            FeatureId::BurstRate => "burst rate".into(),
            FeatureId::BurstOccupancy => "burst occupancy".into(),
            FeatureId::RmsOverSegment0 => "level over the first segment's".into(),
            FeatureId::PeakOverSegment0 => "peak over the first segment's level".into(),
        }
    }

    /// As [`label`](FeatureId::label), with a wavelet band's edges at sample rate
    /// `sample_rate_hz`: `wavelet band 3 (750–1000 Hz)`.
    pub fn label_at(&self, sample_rate_hz: f64) -> String {
        match self.band_hz(sample_rate_hz) {
            Some((lo, hi)) => format!("wavelet band {} ({lo:.0}–{hi:.0} Hz)", self.band_index()),
            None => self.label(),
        }
    }

    /// Edges of a wavelet band at sample rate `sample_rate_hz`, Hz (as the analysis gives them,
    /// [`crate::dsp::wavelet::band_edges_hz`]); `None` for other features.
    pub fn band_hz(&self, sample_rate_hz: f64) -> Option<(f64, f64)> {
        match *self {
            FeatureId::WaveletBand(i) => band_edges_hz(WAVELET_LEVEL, sample_rate_hz)
                .get(usize::from(i))
                .copied(),
            _ => None,
        }
    }

    fn band_index(&self) -> u8 {
        match *self {
            FeatureId::WaveletBand(i) => i,
            _ => 0,
        }
    }

    /// The unit of the value.
    pub fn unit(&self) -> Unit {
        match self {
            FeatureId::Rms
            | FeatureId::Mean
            | FeatureId::Peak
            | FeatureId::PeakToPeak
            | FeatureId::RmsAc
            | FeatureId::Order(_)
            | FeatureId::EnvelopePinion1x => Unit::Channel,
            FeatureId::SplDb => Unit::DbSpl,
            FeatureId::BurstRate => Unit::PerSecond,
            _ => Unit::Dimensionless,
        }
    }

    /// What the feature measures, in a line.
    pub fn what(&self) -> &'static str {
        match self {
            FeatureId::Rms => "root mean square including the mean",
            FeatureId::Mean => "arithmetic mean",
            FeatureId::Peak => "largest absolute sample",
            FeatureId::PeakToPeak => "largest minus smallest sample",
            FeatureId::RmsAc => "standard deviation (population)",
            FeatureId::CrestFactor => "peak over RMS",
            FeatureId::Skewness => "population skewness m3/m2^1.5",
            FeatureId::Kurtosis => "Pearson kurtosis m4/m2² (normal = 3)",
            FeatureId::Order(_) => "order amplitude, one-sided peak, Hann",
            FeatureId::OrderOverRms(_) => "order amplitude over the AC RMS",
            FeatureId::MeshSidebandsOverRms => "mesh 1× sidebands ±1, ±2 summed, over the AC RMS",
            FeatureId::EnvelopePinion1x => {
                "envelope spectrum of the mesh band at pinion order 1 (bearing/eccentricity)"
            }
            FeatureId::EnvelopePinion1xOverRms => "envelope line at pinion 1× over the AC RMS",
            FeatureId::Gear(_) => "TSA gear metric, pinion shaft (mesh order Z1)",
            FeatureId::GearShaft(_) => "TSA gear metric, gear shaft (mesh order Z2)",
            FeatureId::WaveletBand(_) => {
                "wavelet-packet energy fraction (db4, periodization, frequency order)"
            }
            FeatureId::SplDb => "microphone AC RMS re 20 µPa, dB",
            FeatureId::LevelPart(_) => "AC RMS of a fifth of the window over the window's",
            FeatureId::BurstRate => "impacts per second in the 5 ms difference envelope, plus one",
            FeatureId::BurstOccupancy => "share of 5 ms frames above twice the median, plus 0.01",
            FeatureId::RmsOverSegment0 => "window AC RMS over the first segment's",
            FeatureId::PeakOverSegment0 => "window peak over the first segment's AC RMS",
        }
    }

    /// The feature's value in `c`, as the analysis gives it (no floor, no log; `None` where
    /// undefined, above Nyquist, or for the comparator's window features).
    pub fn value(&self, c: &ChannelFeatures) -> Option<f64> {
        let s = &c.stats;
        match *self {
            FeatureId::Rms => Some(s.rms),
            FeatureId::Mean => Some(s.mean),
            FeatureId::Peak => Some(s.peak),
            FeatureId::PeakToPeak => Some(s.peak_to_peak),
            FeatureId::RmsAc => Some(c.rms_ac),
            FeatureId::CrestFactor => s.crest_factor,
            FeatureId::Skewness => s.skewness,
            FeatureId::Kurtosis => s.kurtosis,
            FeatureId::Order(o) => c.order(o.as_str()).and_then(|o| o.amplitude()),
            FeatureId::OrderOverRms(o) => c.order(o.as_str()).and_then(|o| o.amplitude_over_rms),
            FeatureId::MeshSidebandsOverRms => FeatureId::MESH_1X_SIDEBANDS
                .iter()
                .map(|n| c.order(n.as_str()).and_then(|o| o.amplitude_over_rms))
                .sum(),
            FeatureId::EnvelopePinion1x => c.envelope_pinion_1x,
            FeatureId::EnvelopePinion1xOverRms => {
                if c.rms_ac > 0.0 {
                    c.envelope_pinion_1x.map(|x| x / c.rms_ac)
                } else {
                    None
                }
            }
            FeatureId::Gear(m) => m.of(&c.gear),
            FeatureId::GearShaft(m) => c.gear_shaft.and_then(|g| m.of(&g)),
            FeatureId::WaveletBand(i) => c
                .wavelet_bands
                .as_ref()
                .and_then(|b| b.get(usize::from(i)))
                .map(|b| b.fraction),
            FeatureId::SplDb => (c.kind == ChannelKind::Sound && c.rms_ac > 0.0)
                .then(|| 20.0 * (c.rms_ac / SPL_REFERENCE_PA).log10()),
            FeatureId::LevelPart(_)
            | FeatureId::BurstRate
            | FeatureId::BurstOccupancy
            | FeatureId::RmsOverSegment0
            | FeatureId::PeakOverSegment0 => None,
        }
    }
}

impl fmt::Display for FeatureId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(&self.key())
    }
}

/// A number written exactly as `{n}` writes it (no sign, no leading zero), so that names round-trip.
fn index(s: &str) -> Option<u8> {
    s.parse::<u8>().ok().filter(|n| n.to_string() == s)
}

impl FeatureId {
    /// The features without a parameter (an order, a metric, a band or a part): the ones
    /// [`FromStr`] finds by their key alone.
    pub const PLAIN: [FeatureId; 16] = [
        FeatureId::Rms,
        FeatureId::Mean,
        FeatureId::Peak,
        FeatureId::PeakToPeak,
        FeatureId::RmsAc,
        FeatureId::CrestFactor,
        FeatureId::Skewness,
        FeatureId::Kurtosis,
        FeatureId::MeshSidebandsOverRms,
        FeatureId::EnvelopePinion1x,
        FeatureId::EnvelopePinion1xOverRms,
        FeatureId::SplDb,
        FeatureId::BurstRate,
        FeatureId::BurstOccupancy,
        FeatureId::RmsOverSegment0,
        FeatureId::PeakOverSegment0,
    ];
}

impl FromStr for FeatureId {
    type Err = Error;

    /// The feature of a [`key`](FeatureId::key).
    fn from_str(s: &str) -> Result<FeatureId> {
        let found = FeatureId::PLAIN
            .into_iter()
            .find(|id| id.key() == s)
            .or_else(|| s.parse::<OrderName>().ok().map(FeatureId::Order))
            .or_else(|| {
                let o = s.strip_suffix("_over_rms")?;
                match o.strip_prefix("rms_part") {
                    Some(k) => index(k).map(FeatureId::LevelPart),
                    None => o.parse::<OrderName>().ok().map(FeatureId::OrderOverRms),
                }
            })
            .or_else(|| GearMetric::from_key(s).map(FeatureId::Gear))
            .or_else(|| {
                GearMetric::from_key(s.strip_prefix("gear_shaft_")?).map(FeatureId::GearShaft)
            })
            .or_else(|| index(s.strip_prefix("wavelet_band_")?).map(FeatureId::WaveletBand));
        found.ok_or_else(|| Error::InvalidArgument {
            name: "feature name".into(),
            value: s.into(),
            allowed: "a feature key (axlediag::features::FeatureId::key)".into(),
        })
    }
}

impl Serialize for FeatureId {
    fn serialize<S: Serializer>(&self, ser: S) -> std::result::Result<S::Ok, S::Error> {
        ser.serialize_str(&self.key())
    }
}

impl<'de> Deserialize<'de> for FeatureId {
    fn deserialize<D: Deserializer<'de>>(de: D) -> std::result::Result<FeatureId, D::Error> {
        let s = Cow::<str>::deserialize(de)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

/// The constants the features depend on, one `name=value` line each: part of the signature
/// cache's derived code version ([`crate::diagnose::CODE_VERSION`]).
pub(crate) fn constants_text() -> String {
    let mut lines: Vec<(String, String)> = vec![
        ("WAVELET".into(), format!("{:?}", WAVELET)),
        ("WAVELET_LEVEL".into(), WAVELET_LEVEL.to_string()),
        (
            "MIN_SAMPLES_PER_REV".into(),
            MIN_SAMPLES_PER_REV.to_string(),
        ),
        (
            "SPEED_SEARCH_FRACTION".into(),
            format!("{SPEED_SEARCH_FRACTION:?}"),
        ),
        (
            "ENVELOPE_SAMPLES_PER_REV".into(),
            super::channel::ENVELOPE_SAMPLES_PER_REV.to_string(),
        ),
        (
            "MOMENT_CHUNK".into(),
            crate::dsp::stats::MOMENT_CHUNK.to_string(),
        ),
        (
            "NYQUIST_FRACTION".into(),
            format!("{:?}", crate::dsp::order::NYQUIST_FRACTION),
        ),
        (
            "RegimeOptions".into(),
            format!("{:?}", RegimeOptions::default()),
        ),
        (
            "BlockOptions".into(),
            format!("{:?}", BlockOptions::default()),
        ),
        (
            "GearMetricsOptions".into(),
            format!("{:?}", crate::dsp::tsa::GearMetricsOptions::default()),
        ),
    ];
    // Where each named order lies, at the paper's pair (9 × 43 teeth).
    lines.extend(OrderName::ALL.map(|o| {
        (
            o.as_str().to_string(),
            format!("{:?}", o.order(9, Some(43))),
        )
    }));
    lines
        .into_iter()
        .map(|(name, value)| format!("{name}={value}\n"))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn every() -> Vec<FeatureId> {
        let mut v = FeatureId::PLAIN.to_vec();
        for o in OrderName::ALL {
            v.extend([FeatureId::Order(o), FeatureId::OrderOverRms(o)]);
        }
        for m in GearMetric::ALL {
            v.extend([FeatureId::Gear(m), FeatureId::GearShaft(m)]);
        }
        v.extend(FeatureId::wavelet_bands());
        v.extend((0..5).map(FeatureId::LevelPart));
        v
    }

    #[test]
    fn every_key_and_vector_key_is_unique_and_keys_round_trip() {
        let all = every();
        let keys: std::collections::BTreeSet<String> =
            all.iter().map(|id| id.key().into_owned()).collect();
        let vkeys: std::collections::BTreeSet<String> =
            all.iter().map(|id| id.vector_key().into_owned()).collect();
        assert_eq!(keys.len(), all.len());
        assert_eq!(vkeys.len(), all.len());
        for id in &all {
            assert_eq!(id.key().parse::<FeatureId>().ok(), Some(*id), "{id}");
            let json = serde_json::to_string(id).expect("serializes");
            assert_eq!(json, format!("\"{}\"", id.key()));
            assert_eq!(serde_json::from_str::<FeatureId>(&json).ok(), Some(*id));
        }
        for bad in [
            "crest",
            "wavelet_band_03",
            "gear_shaft_",
            "mesh_9x",
            "rms_part+1_over_rms",
        ] {
            assert!(bad.parse::<FeatureId>().is_err(), "{bad}");
        }
    }

    #[test]
    fn names_are_the_ones_the_outputs_use() {
        use FeatureId as F;
        assert_eq!(F::CrestFactor.key(), "crest_factor");
        assert_eq!(F::CrestFactor.vector_key(), "crest");
        assert_eq!(F::WaveletBand(3).key(), "wavelet_band_3");
        assert_eq!(F::WaveletBand(3).vector_key(), "wp3_band3");
        assert_eq!(
            F::OrderOverRms(OrderName::Mesh0_5x).key(),
            "mesh_0.5x_over_rms"
        );
        assert_eq!(
            F::OrderOverRms(OrderName::Mesh0_5x).vector_key(),
            "mesh_0.5x/rms"
        );
        assert_eq!(F::GearShaft(GearMetric::Fm4).key(), "gear_shaft_fm4");
        assert_eq!(F::LevelPart(2).vector_name("acc_1"), "acc_1.rms_part2/rms");
        assert_eq!(F::Gear(GearMetric::Fm4).label(), "FM4");
        assert_eq!(F::WaveletBand(3).label(), "wavelet band 3 of 8");
        assert_eq!(F::WaveletBand(3).band_hz(4000.0), Some((750.0, 1000.0)));
        assert_eq!(
            F::WaveletBand(3).label_at(4000.0),
            "wavelet band 3 (750–1000 Hz)"
        );
        assert_eq!(FeatureId::wavelet_bands().count(), WAVELET_BANDS);
    }
}
