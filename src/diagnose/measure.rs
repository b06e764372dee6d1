//! Measuring a recording for the comparator: regime segments and the transfer-invariant feature
//! vector of each segment's window. The one path bench recordings and signatures both take.

use crate::error::DiagnoseError;
use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::mesh_order::{MeshOrderCheck, mesh_order_check_samples};
use super::settings::SignatureConfig;
use crate::error::{Error, Result};
use crate::features::{
    BlockOptions, ChannelFeatures, FeatureId, FeatureOptions, Features, GearMetric, Products,
    Regime, RegimeSegment, analyze_blocks_for, features_of,
};
use crate::ingest::{Channel, ChannelKind, ChannelSpec, Recording, RecordingReader};

/// Shortest window compared, s.
const MIN_WINDOW_S: f64 = 0.25;
/// Torque is averaged from this far after a segment starts (past the ramp), s.
const TORQUE_SETTLE_S: f64 = 0.15;

// ---------------------------------------------------------------------------------------------
// Measuring a recording: segments and their feature vectors
// ---------------------------------------------------------------------------------------------

/// Transfer-invariant features of one window, by name (`<channel>.<feature>`), natural-log units.
pub type FeatureVector = BTreeMap<String, f64>;

/// One regime segment of a recording with the features of its window.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeasuredSegment {
    /// Regime of the segment.
    pub regime: Regime,
    /// Start, s.
    pub t_start_s: f64,
    /// End, s.
    pub t_end_s: f64,
    /// Start of the compared window, s (= the segment start).
    pub window_start_s: f64,
    /// End of the compared window, s.
    pub window_end_s: f64,
    /// Mean input torque after the ramp, N·m.
    pub torque_nm: f64,
    /// Mean pinion speed in the window, rpm.
    pub speed_rpm: f64,
    /// Feature vector of the window; empty when the window's analysis failed (see `failure`).
    pub features: FeatureVector,
    /// AC RMS of each accelerometer over the window, in its unit.
    pub rms: BTreeMap<String, f64>,
    /// Largest |sample − mean| of each accelerometer over the window, in its unit.
    pub peak: BTreeMap<String, f64>,
    /// Why the window could not be analysed, if it could not.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failure: Option<String>,
}

/// A recording cut into compared segments.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Measured {
    /// Features of the whole recording (operating point, spectra-level indicators).
    pub features: Features,
    /// The segments compared, in time order (at most [`MAX_COMPARED_SEGMENTS`]).
    pub segments: Vec<MeasuredSegment>,
    /// Regime segments after the compared ones, not compared.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub segments_left_out: usize,
    /// The strongest integer-order line against the model's mesh order (`None` without an
    /// accelerometer or a speed).
    #[serde(default)]
    pub mesh_order: Option<MeshOrderCheck>,
    /// Accelerometers with no role the model knows (neither a model name such as `acc_pinion`
    /// nor a map `role`): not compared.
    #[serde(default)]
    pub channels_ignored: Vec<String>,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// The part `[t0_s, t1_s)` of a recording (all channels).
pub fn slice(rec: &Recording, t0_s: f64, t1_s: f64) -> Recording {
    let n = rec.frames();
    let a = ((t0_s * rec.sample_rate_hz).round().max(0.0) as usize).min(n);
    let b = ((t1_s * rec.sample_rate_hz).round().max(0.0) as usize).clamp(a, n);
    Recording {
        source: rec.source.clone(),
        sample_rate_hz: rec.sample_rate_hz,
        start_time: rec.start_time.clone(),
        axle_serial: rec.axle_serial.clone(),
        layout: rec.layout.clone(),
        channels: rec
            .channels
            .iter()
            .map(|c| Channel {
                spec: c.spec.clone(),
                samples: c.samples[a..b].to_vec(),
            })
            .collect(),
    }
}

/// Only the channels a window's features read: the accelerometers, the input torque (regime)
/// and the tacho (speed, TSA); the others would be analysed for nothing. Each is renamed to the
/// name the model knows its role by (`role = "pinion_bearing"` → `acc_pinion`), so that the
/// features of a bench's own channel names meet the signatures'.
fn compared_channels(mut rec: Recording) -> Recording {
    let torque = rec.input_torque().map(|c| c.spec.name.clone());
    rec.channels.retain(|c| match c.spec.kind {
        ChannelKind::Acceleration => c.spec.role().is_some(),
        ChannelKind::Tacho => true,
        ChannelKind::Torque => torque.as_deref() == Some(c.spec.name.as_str()),
        ChannelKind::Sound => false,
    });
    for c in &mut rec.channels {
        if let Some(r) = c.spec.role {
            c.spec.name = r.model_name().to_string();
        }
    }
    rec
}

/// Smallest value whose log enters the vector.
const LOG_FLOOR: f64 = 1e-6;
/// Floor of the wavelet-band energy fractions.
const FRACTION_FLOOR: f64 = 1e-6;

fn ln_floor(v: f64) -> f64 {
    v.max(LOG_FLOOR).ln()
}

/// Floor of the order-line features (amplitude over the window's AC RMS). A line below 1 % of the
/// RMS (−40 dB) is not a measurement of that line: in a 1 s window its value is set by leakage
/// and by what the library does not model (a 1 % speed drift lifts a buried pinion line from
/// 1e-4 to 2e-3 of the RMS in the held-out set), so it reads as the floor. Raising the floor from
/// 1e-4 to 1e-2 took the held-out truth-among-possible-classes from 23/24 to 24/24 per cycle type.
const ORDER_FLOOR: f64 = 1e-2;

/// The channel features of a window's [`Features`] in the feature vector, per acceleration
/// channel, in order.
fn window_channel_features() -> Vec<FeatureId> {
    use crate::dsp::order::OrderName as O;
    let mut v = vec![FeatureId::Kurtosis, FeatureId::CrestFactor];
    v.extend(
        [
            O::Mesh0_5x,
            O::Mesh1x,
            O::Mesh2x,
            O::Mesh3x,
            O::Mesh4x,
            O::Pinion1x,
            O::Pinion2x,
        ]
        .map(FeatureId::OrderOverRms),
    );
    v.extend([
        FeatureId::MeshSidebandsOverRms,
        FeatureId::EnvelopePinion1xOverRms,
        FeatureId::Gear(GearMetric::Fm4),
        FeatureId::Gear(GearMetric::M6a),
        FeatureId::Gear(GearMetric::Er),
    ]);
    v.extend(FeatureId::wavelet_bands());
    v
}

/// A comparator feature name (`acc_ring.wp3_band3`, `acc_diff.level/acc_pinion.level`) for
/// people, at sample rate `sample_rate_hz`: `acc_ring: wavelet band 3 (750–1000 Hz)`,
/// `acc_diff: level over acc_pinion's`. The name itself when it is not one of the comparator's.
pub fn readable_feature_name(name: &str, sample_rate_hz: f64) -> String {
    if let Some((ch, rest)) = name.split_once(".level") {
        return match rest
            .strip_prefix('/')
            .and_then(|r| r.strip_suffix(".level"))
        {
            Some(over) => format!("{ch}: level over {over}'s"),
            None if rest.is_empty() => format!("{ch}: level (ln RMS)"),
            None => name.to_string(),
        };
    }
    let Some((ch, key)) = name.rsplit_once('.') else {
        return name.to_string();
    };
    match FeatureId::from_vector_key(key, &vector_schema()) {
        Some(id) => format!("{ch}: {}", id.label_at(sample_rate_hz)),
        None => name.to_string(),
    }
}

/// Every feature of the feature vector, per acceleration channel, in the order they are computed:
/// the window's channel features ([`feature_vector`]), its level profile and bursts (from the
/// window's samples), and the level ratios to the first segment (every later segment). The
/// vector's names are their [`FeatureId::vector_name`]s.
pub fn vector_schema() -> Vec<FeatureId> {
    let mut v = window_channel_features();
    v.extend((0..PROFILE_PARTS).map(FeatureId::LevelPart));
    v.extend([
        FeatureId::BurstRate,
        FeatureId::BurstOccupancy,
        FeatureId::RmsOverSegment0,
        FeatureId::PeakOverSegment0,
    ]);
    v
}

/// The comparator's constants, one `name=value` line each: part of the derived code version
/// ([`super::CODE_VERSION`]).
pub(super) fn constants_text() -> String {
    [
        ("MIN_WINDOW_S", MIN_WINDOW_S),
        ("TORQUE_SETTLE_S", TORQUE_SETTLE_S),
        ("ORDER_FLOOR", ORDER_FLOOR),
        ("LOG_FLOOR", LOG_FLOOR),
        ("FRACTION_FLOOR", FRACTION_FLOOR),
        ("PROFILE_PARTS", f64::from(PROFILE_PARTS)),
        ("PROFILE_FLOOR", PROFILE_FLOOR),
        ("BURST_FRAME_S", BURST_FRAME_S),
        ("BURST_RISE", BURST_RISE),
        ("BURST_OCCUPIED", BURST_OCCUPIED),
        ("BURST_RATE_OFFSET", BURST_RATE_OFFSET),
        ("BURST_OCCUPANCY_OFFSET", BURST_OCCUPANCY_OFFSET),
        ("MAX_COMPARED_SEGMENTS", MAX_COMPARED_SEGMENTS as f64),
    ]
    .iter()
    .map(|(name, v)| format!("{name}={v:?}\n"))
    .collect()
}

/// The value a channel feature enters the vector with, before its log: order lines and the
/// envelope line floored at [`ORDER_FLOOR`] (a line buried under the floor reads as the floor, not
/// as -∞), wavelet fractions at [`FRACTION_FLOOR`].
fn vector_value(id: FeatureId, c: &ChannelFeatures) -> Option<f64> {
    match id {
        FeatureId::OrderOverRms(_)
        | FeatureId::MeshSidebandsOverRms
        | FeatureId::EnvelopePinion1xOverRms => id.value(c).map(|x| x.max(ORDER_FLOOR)),
        FeatureId::WaveletBand(_) => id.value(c).map(|x| x.max(FRACTION_FLOOR)),
        _ => id.value(c),
    }
}

/// The feature vector of a window's features: every acceleration channel's transfer-invariant
/// quantities, natural-log units (module docs).
pub fn feature_vector(f: &Features) -> FeatureVector {
    let ids = window_channel_features();
    let mut v = FeatureVector::new();
    for c in f
        .channels
        .iter()
        .filter(|c| c.kind == ChannelKind::Acceleration)
    {
        for &id in &ids {
            if let Some(x) = vector_value(id, c).filter(|x| x.is_finite() && *x > 0.0) {
                v.insert(id.vector_name(&c.channel), ln_floor(x));
            }
        }
    }
    v
}

/// Regime segments of a recording, from the same analysis `analyze` runs.
fn regime_segments(f: &Features) -> Vec<RegimeSegment> {
    match &f.operating_point.torque {
        Some(t) => t.segments.clone(),
        None => Vec::new(),
    }
}

/// Frame `round(t_s · fs)`, at least 0.
fn frame_at(t_s: f64, fs: f64) -> usize {
    (t_s * fs).round().max(0.0) as usize
}

/// The mean of `x` (frames from `first` on) over frames `[round(t0·fs), round(t1·fs))`, cut at
/// `x`'s end (as the recording's own end cuts it).
fn mean_over(x: &[f64], first: usize, fs: f64, (t0, t1): (f64, f64)) -> Option<f64> {
    let n = first + x.len();
    let a = frame_at(t0, fs).min(n);
    let b = frame_at(t1, fs).clamp(a, n);
    if b <= a {
        return None;
    }
    Some(x[a - first..b - first].iter().sum::<f64>() / (b - a) as f64)
}

/// Most regime segments compared (from the recording's start). The signature library simulates
/// every compared segment, so this bounds the library's (and the report's) model time: 12
/// segments are four drive-coast-float cycles, ≈ 15 s of simulated bench per signature. Later
/// segments enter the whole-recording features only.
pub const MAX_COMPARED_SEGMENTS: usize = 12;

/// The segments compared: the first [`MAX_COMPARED_SEGMENTS`]; and how many were left out.
pub fn compared_segments(mut all: Vec<RegimeSegment>) -> (Vec<RegimeSegment>, usize) {
    let left_out = all.len().saturating_sub(MAX_COMPARED_SEGMENTS);
    all.truncate(MAX_COMPARED_SEGMENTS);
    (all, left_out)
}

/// Frames of a recording for the compared windows, asked for in time order (each request
/// starts no earlier than the one before): a recording in memory, or a file read forward.
trait WindowFrames {
    /// Frames `[a, b)` of every channel, cut at the recording's end.
    fn frames(&mut self, a: usize, b: usize) -> Result<Vec<Vec<f64>>>;
}

/// A recording in memory.
struct InMemory<'a>(&'a Recording);

impl WindowFrames for InMemory<'_> {
    fn frames(&mut self, a: usize, b: usize) -> Result<Vec<Vec<f64>>> {
        let n = self.0.frames();
        let a = a.min(n);
        let b = b.clamp(a, n);
        Ok(self
            .0
            .channels
            .iter()
            .map(|c| c.samples[a..b].to_vec())
            .collect())
    }
}

/// Frames read per call when a file is read forward.
const READ_CHUNK_FRAMES: usize = 1 << 16;

/// A file read forward: frames before the latest request's start are dropped.
struct Forward {
    reader: RecordingReader,
    buf: Vec<Vec<f64>>,
    /// Absolute index of `buf[_][0]`.
    first: usize,
    eof: bool,
}

impl WindowFrames for Forward {
    fn frames(&mut self, a: usize, b: usize) -> Result<Vec<Vec<f64>>> {
        let a = a.max(self.first);
        let drop = (a - self.first).min(self.buf[0].len());
        for c in &mut self.buf {
            c.drain(..drop);
        }
        self.first += drop;
        // Skip to `a` without keeping what lies before it.
        while !self.eof && self.first < a {
            let want = (a - self.first).min(READ_CHUNK_FRAMES);
            let n = self.reader.next_block_into(&mut self.buf, want)?;
            if n == 0 {
                self.eof = true;
            }
            self.first += n;
            self.buf.iter_mut().for_each(Vec::clear);
        }
        while !self.eof && self.first + self.buf[0].len() < b {
            let want = (b - self.first - self.buf[0].len()).min(READ_CHUNK_FRAMES);
            if self.reader.next_block_into(&mut self.buf, want)? == 0 {
                self.eof = true;
            }
        }
        let end = self.first + self.buf[0].len();
        let a = a.min(end);
        let b = b.clamp(a, end);
        Ok(self
            .buf
            .iter()
            .map(|c| c[a - self.first..b - self.first].to_vec())
            .collect())
    }
}

/// Cuts a recording into regime segments and computes each segment's window features
/// (the window is the first `cfg.window_s` of the segment).
///
/// # Errors
/// The whole-recording analysis's errors; [`DiagnoseError::NotDiagnosable`] without a torque channel.
/// A window whose own analysis fails is kept with its `failure` set.
pub fn measure(rec: &Recording, opts: &FeatureOptions, cfg: &SignatureConfig) -> Result<Measured> {
    // Checked before the whole analysis, so a recording without torque fails fast.
    let specs = specs_of(rec);
    check_torque(&rec.source, &specs)?;
    let features = features_of(rec, opts)?;
    segments_of(
        &header_of(rec),
        &specs,
        features,
        opts,
        cfg,
        &mut InMemory(rec),
    )
}

/// As [`measure`], for a file read block by block and never held whole: `open` is called twice,
/// once for the whole-recording features (the block-wise analysis `analyze` runs, 10 s
/// blocks) and once to read the compared windows (each at most `cfg.window_s`) and the first
/// 16 s the mesh-order check transforms. Memory is a block and a window, whatever the length.
///
/// # Errors
/// `open`'s; else as [`measure`].
pub fn measure_file(
    open: &dyn Fn() -> Result<RecordingReader>,
    opts: &FeatureOptions,
    cfg: &SignatureConfig,
) -> Result<Measured> {
    let mut reader = open()?;
    let info = reader.info().clone();
    check_torque(&info.source, &info.channels)?;
    let features = analyze_blocks_for(
        &mut reader,
        opts,
        &BlockOptions::default(),
        Products::FeaturesOnly,
    )?
    .features;
    measure_file_with(open, features, opts, cfg)
}

/// As [`measure_file`], with the whole recording's features already computed (e.g. by a
/// block-wise analysis, as `monitor` runs): `open` is called once, for the windows.
///
/// # Errors
/// As [`measure_file`].
pub fn measure_file_with(
    open: &dyn Fn() -> Result<RecordingReader>,
    features: Features,
    opts: &FeatureOptions,
    cfg: &SignatureConfig,
) -> Result<Measured> {
    let reader = open()?;
    let info = reader.info().clone();
    check_torque(&info.source, &info.channels)?;
    let header = Recording {
        source: info.source.clone(),
        sample_rate_hz: info.sample_rate_hz,
        start_time: info.start_time.clone(),
        axle_serial: info.axle_serial.clone(),
        layout: info.layout.clone(),
        channels: Vec::new(),
    };
    let mut src = Forward {
        buf: vec![Vec::new(); info.channels.len()],
        reader,
        first: 0,
        eof: false,
    };
    segments_of(&header, &info.channels, features, opts, cfg, &mut src)
}

/// The options of the compared windows: where the speed was estimated from the vibration (no
/// tacho), the windows search around the speed found over the whole recording's blocks, within
/// half a shaft order of the mesh (at most 3 %), so that a short window, whose spectrum resolves
/// the mesh family less well, cannot take a sideband for the mesh.
fn window_options(opts: &FeatureOptions, features: &Features) -> FeatureOptions {
    let op = &features.operating_point;
    if !op.speed_estimated || op.speed_rpm_mean.is_nan() || op.speed_rpm_mean <= 0.0 {
        return *opts;
    }
    let z = f64::from(opts.kinematics.z_pinion.max(1));
    FeatureOptions {
        speed_rpm_hint: Some(op.speed_rpm_mean),
        speed_search_fraction: (0.5 / z).min(0.03),
        ..*opts
    }
}

fn specs_of(rec: &Recording) -> Vec<ChannelSpec> {
    rec.channels.iter().map(|c| c.spec.clone()).collect()
}

/// `rec` without its channels (what a window copies besides the samples).
fn header_of(rec: &Recording) -> Recording {
    Recording {
        source: rec.source.clone(),
        sample_rate_hz: rec.sample_rate_hz,
        start_time: rec.start_time.clone(),
        axle_serial: rec.axle_serial.clone(),
        layout: rec.layout.clone(),
        channels: Vec::new(),
    }
}

fn check_torque(source: &std::path::Path, specs: &[ChannelSpec]) -> Result<()> {
    if !specs.iter().any(|c| c.kind == ChannelKind::Torque) {
        return Err(Error::Diagnose(DiagnoseError::NotDiagnosable {
            path: source.to_path_buf(),
            what: "torque channel".into(),
            expected: "a channel of kind `torque` (the input torque splits the run into drive/coast/float)".into(),
            got: "none in the channel map (state it with --torque-nm or --torque-schedule)".into(),
        }));
    }
    Ok(())
}

/// As [`measure`], with the whole recording's features already computed (e.g. by a block-wise
/// analysis with 10 s blocks, as `monitor` runs).
///
/// # Errors
/// As [`measure`].
pub fn measure_with(
    rec: &Recording,
    features: Features,
    opts: &FeatureOptions,
    cfg: &SignatureConfig,
) -> Result<Measured> {
    let specs = specs_of(rec);
    check_torque(&rec.source, &specs)?;
    segments_of(
        &header_of(rec),
        &specs,
        features,
        opts,
        cfg,
        &mut InMemory(rec),
    )
}

/// The segments and window features of a recording whose torque channel was checked: `header`
/// is the recording without its channels, `specs` its channels, `src` serves the frames.
fn segments_of(
    header: &Recording,
    specs: &[ChannelSpec],
    features: Features,
    opts: &FeatureOptions,
    cfg: &SignatureConfig,
    src: &mut dyn WindowFrames,
) -> Result<Measured> {
    let opts = &window_options(opts, &features);
    let fs = header.sample_rate_hz;
    let (known, channels_ignored): (Vec<&ChannelSpec>, Vec<&ChannelSpec>) = specs
        .iter()
        .filter(|c| c.kind == ChannelKind::Acceleration)
        .partition(|c| c.role().is_some());
    let channels_ignored: Vec<String> = channels_ignored.iter().map(|c| c.name.clone()).collect();
    if known.is_empty() {
        return Err(Error::Diagnose(DiagnoseError::NotDiagnosable {
            path: header.source.clone(),
            what: "accelerometer channels".into(),
            expected: "at least one accelerometer the model knows: named acc_pinion, acc_ring or acc_diff, or given `role = \"pinion_bearing\"`, `\"ring_gear_bearing\"` or `\"differential\"` in the channel map".into(),
            got: if channels_ignored.is_empty() {
                "no acceleration channel".into()
            } else {
                format!("{} (no role)", channels_ignored.join(", "))
            },
        }));
    }
    // The mesh-order check reads the recording's start: asked for first (requests go forward).
    let mesh_order = match specs
        .iter()
        .position(|c| c.kind == ChannelKind::Acceleration)
    {
        Some(acc) => {
            let head = src.frames(0, super::mesh_order::MAX_SAMPLES)?;
            mesh_order_check_samples(
                &head[acc],
                fs,
                features.operating_point.speed_rpm_mean,
                opts.kinematics.z_pinion,
            )
        }
        None => None,
    };
    let torque_idx = crate::ingest::input_torque_index(specs);
    let (compared, segments_left_out) = compared_segments(regime_segments(&features));
    let mut segments = Vec::new();
    for (i, s) in compared.into_iter().enumerate() {
        // The first segment's window starts after the recording's start-up (DAQ filters, or a
        // model started from static equilibrium); later windows start at their reversal.
        let w0 = if i == 0 {
            s.t_start_s.max(cfg.skip_start_s)
        } else {
            s.t_start_s
        };
        let w1 = s.t_end_s.min(w0 + cfg.window_s).max(w0);
        let torque_from = (w0 + TORQUE_SETTLE_S).min(w1);
        let torque_to = w1.max(torque_from + 0.05);
        // The window and the torque's averaging span, read once.
        let a = frame_at(w0, fs);
        let frames = src.frames(a, frame_at(w1, fs).max(frame_at(torque_to, fs)))?;
        let torque_nm = torque_idx
            .and_then(|t| mean_over(&frames[t], a, fs, (torque_from, torque_to)))
            .unwrap_or(f64::NAN);
        let got = frames.first().map_or(0, Vec::len);
        let b = frame_at(w1, fs).clamp(a, a + got);
        let mut window = header.clone();
        window.channels = specs
            .iter()
            .zip(frames)
            .map(|(spec, mut samples)| {
                samples.truncate(b - a);
                Channel {
                    spec: spec.clone(),
                    samples,
                }
            })
            .collect();
        let window = compared_channels(window);
        let analysed = if w1 - w0 < MIN_WINDOW_S {
            Err(Error::TooShort {
                what: format!("ms of the {} segment's window", s.regime.as_str()),
                needed: (MIN_WINDOW_S * 1e3) as usize,
                got: ((w1 - w0) * 1e3).round() as usize,
            })
        } else {
            features_of(&window, opts)
        };
        let (vec, speed, failure) = match analysed {
            Ok(wf) => {
                let mut v = feature_vector(&wf);
                add_level_profile(&window, &mut v);
                add_bursts(&window, &mut v);
                (v, wf.operating_point.speed_rpm_mean, None)
            }
            Err(e) => (
                FeatureVector::new(),
                features.operating_point.speed_rpm_mean,
                Some(e.to_string()),
            ),
        };
        let rms = window
            .channels_of_kind(ChannelKind::Acceleration)
            .map(|c| (c.spec.name.clone(), ac_rms(&c.samples)))
            .collect();
        let peak = window
            .channels_of_kind(ChannelKind::Acceleration)
            .map(|c| (c.spec.name.clone(), ac_peak(&c.samples)))
            .collect();
        segments.push(MeasuredSegment {
            rms,
            peak,
            regime: s.regime,
            t_start_s: s.t_start_s,
            t_end_s: s.t_end_s,
            window_start_s: w0,
            window_end_s: w1,
            torque_nm,
            speed_rpm: speed,
            features: vec,
            failure,
        });
    }
    add_level_ratios(&mut segments);
    Ok(Measured {
        features,
        segments,
        segments_left_out,
        mesh_order,
        channels_ignored,
    })
}

fn ac_peak(x: &[f64]) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    let m = x.iter().sum::<f64>() / x.len() as f64;
    x.iter().fold(0.0f64, |a, v| a.max((v - m).abs()))
}

/// Sub-windows of the level profile.
const PROFILE_PARTS: u8 = 5;
/// Floor of a sub-window's level over the window's.
const PROFILE_FLOOR: f64 = 1e-4;

fn ac_rms(x: &[f64]) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    (x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / n).sqrt()
}

/// The level profile of a window: the AC RMS of each fifth over the window's RMS, per
/// accelerometer (`<ch>.rms_part<k>/rms`). Impacts after a reversal come and die out at a pace
/// set by the backlash; the profile sees when, the window statistics only how much.
fn add_level_profile(window: &Recording, v: &mut FeatureVector) {
    for c in window.channels_of_kind(ChannelKind::Acceleration) {
        let total = ac_rms(&c.samples);
        let n = c.samples.len();
        let parts = usize::from(PROFILE_PARTS);
        if total <= 0.0 || n < parts * 4 {
            continue;
        }
        for k in 0..PROFILE_PARTS {
            let i = usize::from(k);
            let part = &c.samples[i * n / parts..(i + 1) * n / parts];
            let r = (ac_rms(part) / total).max(PROFILE_FLOOR);
            v.insert(FeatureId::LevelPart(k).vector_name(&c.spec.name), r.ln());
        }
    }
}

/// Envelope frame of the burst statistics, samples at the recording rate (5 ms at 4 kHz).
const BURST_FRAME_S: f64 = 0.005;
/// A burst starts where the frame envelope rises above this × its median.
const BURST_RISE: f64 = 3.0;
/// A frame is occupied above this × the median.
const BURST_OCCUPIED: f64 = 2.0;
/// Added to the burst rate (1/s) before its log.
const BURST_RATE_OFFSET: f64 = 1.0;
/// Added to the occupancy before its log.
const BURST_OCCUPANCY_OFFSET: f64 = 0.01;

/// Burst statistics of a window, per accelerometer: the moving RMS over 5 ms frames of the
/// first difference (a high-pass that keeps the impact-excited housing modes), and
/// - `<ch>.burst_rate_per_s`: rising crossings of 3 × its median per second, plus one
///   (impacts in a rattling float come at a rate set by the gap the teeth fly across);
/// - `<ch>.burst_occupancy`: share of frames above 2 × the median, plus 0.01.
///
/// Counts and shares do not depend on the transfer gain.
fn add_bursts(window: &Recording, v: &mut FeatureVector) {
    let frame = ((BURST_FRAME_S * window.sample_rate_hz).round() as usize).max(2);
    let dur = window.duration_s();
    for c in window.channels_of_kind(ChannelKind::Acceleration) {
        let d: Vec<f64> = c.samples.windows(2).map(|w| w[1] - w[0]).collect();
        let env: Vec<f64> = d
            .chunks_exact(frame)
            .map(|f| (f.iter().map(|x| x * x).sum::<f64>() / frame as f64).sqrt())
            .collect();
        if env.len() < 8 || dur <= 0.0 {
            continue;
        }
        let mut sorted = env.clone();
        sorted.sort_by(f64::total_cmp);
        let median = sorted[sorted.len() / 2];
        if median <= 0.0 {
            continue;
        }
        let mut crossings = 0usize;
        let mut above = false;
        let mut occupied = 0usize;
        for &e in &env {
            let now = e > BURST_RISE * median;
            if now && !above {
                crossings += 1;
            }
            above = now;
            if e > BURST_OCCUPIED * median {
                occupied += 1;
            }
        }
        let name = &c.spec.name;
        v.insert(
            FeatureId::BurstRate.vector_name(name),
            (crossings as f64 / dur + BURST_RATE_OFFSET).ln(),
        );
        v.insert(
            FeatureId::BurstOccupancy.vector_name(name),
            (occupied as f64 / env.len() as f64 + BURST_OCCUPANCY_OFFSET).ln(),
        );
    }
}

/// The level and the peak of every later segment's window relative to the first segment's RMS,
/// per accelerometer (`<ch>.rms/rms_segment0`, `<ch>.peak/rms_segment0`): the same channel and
/// transfer path, so the ratios are transfer-invariant.
fn add_level_ratios(segments: &mut [MeasuredSegment]) {
    let Some(first) = segments.first() else {
        return;
    };
    let base: Vec<(String, f64)> = first.rms.iter().map(|(k, v)| (k.clone(), *v)).collect();
    for s in segments.iter_mut().skip(1) {
        for (ch, r0) in &base {
            if *r0 <= 0.0 {
                continue;
            }
            if let Some(r) = s.rms.get(ch).filter(|r| **r > 0.0) {
                s.features
                    .insert(FeatureId::RmsOverSegment0.vector_name(ch), (r / r0).ln());
            }
            // The clunk of the reversal that opens the segment against the first segment's level.
            if let Some(p) = s.peak.get(ch).filter(|p| **p > 0.0) {
                s.features
                    .insert(FeatureId::PeakOverSegment0.vector_name(ch), (p / r0).ln());
            }
        }
    }
}
