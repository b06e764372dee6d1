//! Identification: the axle's own model from its calibration recording (a run-up under drive
//! torque, then drive/coast/float at the test speed). Two stages, each a least-squares fit with a
//! Jacobian-based covariance:
//!
//! 1. [`frf`]: the housing path — every accelerometer per input torque at the mesh harmonics
//!    through the sweep gives the housing modes' frequencies, damping ratios and gains;
//! 2. [`gear`]: the gear pair — the input torque's mesh-harmonic order cuts against the model run
//!    over the recording's own speed profile give the mesh stiffness, the damping ratio and the
//!    profile-error harmonics.
//!
//! What the recording cannot pin (a standard error above half the population's own spread) stays a
//! nuisance over its population range, and the axle model file says so ([`axle`]).

pub mod axle;
pub mod frf;
pub mod gear;
pub mod lm;

pub use axle::{AxleModel, AxleParameter};

use crate::diagnose::LibraryContext;
use crate::dsp::order_cut::{OrderTrack, track_orders};
use crate::dsp::tacho::{TachoOptions, TachoResult, analyze_tacho};
use crate::error::{DiagnoseError, Error, Result};
use crate::ingest::{Channel, ChannelKind, Recording, RecordingReader};
use crate::model::schedule::SpeedProfile;
use crate::progress::Progress;

/// Revolutions per tracking window: 8 revolutions at 1300–3900 rpm are 0.12–0.37 s, short enough
/// that the speed changes by < 3 % inside one at the run-up's 130 rpm/s.
pub const WINDOW_REVS: usize = 8;
/// Mesh harmonics tracked (orders h·Z1): the 4th reaches the 4 kHz band edge at 3000 rpm.
pub const HARMONICS: usize = 4;
/// Smallest speed rise that counts as a run-up (max/min − 1 of the sweep).
pub const MIN_RUNUP_RISE: f64 = 0.3;
/// Settling time simulated before the run-up starts, s (the model starts from static
/// equilibrium; its transients die out within ~0.3 s).
pub const SETTLE_S: f64 = 0.6;
/// Spacing of the speed-profile knots read off the tacho for the model run, s.
pub const PROFILE_KNOT_S: f64 = 0.25;

/// Options of an identification.
#[derive(Debug, Clone, Default)]
pub struct IdentifyOptions {
    /// Total backlash measured at assembly, mm (None: the light class's middle level, ±its range).
    pub backlash_mm: Option<f64>,
    /// Progress reports.
    pub progress: Progress,
}

/// The run-up of a calibration recording, tracked.
#[derive(Debug, Clone)]
pub struct RunUp {
    /// Start and end of the sweep, s.
    pub start_s: f64,
    /// End of the sweep, s.
    pub end_s: f64,
    /// Speed at the start and the end, rpm.
    pub rpm: (f64, f64),
    /// Mean input torque over the sweep, N·m.
    pub torque_nm: f64,
    /// Order track of the accelerometers then the input torque (last), orders h·Z1.
    pub track: OrderTrack,
    /// Accelerometer names, in housing order (channels 0… of `track`).
    pub accelerometers: Vec<String>,
    /// Pinion speed from [`SETTLE_S`] before the sweep to its end, time from that instant.
    pub profile: SpeedProfile,
    /// Recording time of the profile's t = 0, s.
    pub profile_start_s: f64,
}

fn not_calibration(rec: &Recording, what: &str, expected: &str, got: String) -> Error {
    Error::Diagnose(DiagnoseError::NotDiagnosable {
        path: rec.source.clone(),
        what: format!("calibration: {what}"),
        expected: expected.into(),
        got,
    })
}

/// The input-torque channel: the housing's named one, else the first torque channel.
fn torque_channel<'a>(
    rec: &'a Recording,
    ctx: &LibraryContext,
) -> Option<&'a crate::ingest::Channel> {
    rec.channel(&ctx.housing.torque_input.name)
        .or_else(|| rec.first_of_kind(ChannelKind::Torque))
}

/// Finds and tracks the run-up of a calibration recording.
///
/// # Errors
/// [`DiagnoseError::NotDiagnosable`] without a tacho, a torque channel, the housing's
/// accelerometers, or a speed sweep of at least [`MIN_RUNUP_RISE`]; the DSP's errors.
pub fn track_run_up(rec: &Recording, ctx: &LibraryContext) -> Result<RunUp> {
    let fs = rec.sample_rate_hz;
    let tacho = rec.first_of_kind(ChannelKind::Tacho).ok_or_else(|| {
        not_calibration(
            rec,
            "tacho",
            "a tacho channel (the run-up is order-tracked)",
            "none".into(),
        )
    })?;
    let torque = torque_channel(rec, ctx)
        .ok_or_else(|| not_calibration(rec, "input torque", "a torque channel", "none".into()))?;
    let mut acc_names = Vec::new();
    let mut acc = Vec::new();
    for a in &ctx.housing.accelerometers {
        match rec.channel(&a.name) {
            Some(c) if c.spec.kind == ChannelKind::Acceleration => {
                acc_names.push(a.name.clone());
                acc.push(c.samples.as_slice());
            }
            _ => {
                return Err(not_calibration(
                    rec,
                    "accelerometers",
                    &format!("the housing model's accelerometer `{}`", a.name),
                    "no such acceleration channel".into(),
                ));
            }
        }
    }
    let t = tacho_speed(tacho, fs)?;
    let smooth = smoothed_speeds(&t);
    let (i_max, &(_, n_max)) = smooth
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.1.total_cmp(&b.1.1))
        .ok_or_else(|| not_calibration(rec, "speed", "revolutions", "none".into()))?;
    // Walk back from the top speed while the speed keeps falling (0.2 % slack for ripple), then
    // forward to the last revolution within 1 % of the lowest speed: the sweep's own start.
    let mut i0 = i_max;
    while i0 > 0 && smooth[i0 - 1].1 <= smooth[i0].1 * 1.002 {
        i0 -= 1;
    }
    let floor = smooth[i0..=i_max]
        .iter()
        .map(|x| x.1)
        .fold(f64::INFINITY, f64::min);
    while i0 < i_max && smooth[i0 + 1].1 <= floor * 1.01 {
        i0 += 1;
    }
    let n_min = smooth[i0].1;
    if n_max / n_min - 1.0 < MIN_RUNUP_RISE {
        return Err(not_calibration(
            rec,
            "run-up",
            &format!(
                "a speed sweep rising by ≥ {:.0} % (a calibration cycle)",
                100.0 * MIN_RUNUP_RISE
            ),
            format!("{n_min:.0} → {n_max:.0} rpm"),
        ));
    }
    // The sweep's revolutions (rev k spans rev_times[k]..rev_times[k+1]).
    let revs = &t.rev_times_s[i0..=(i_max + 1).min(t.rev_times_s.len() - 1)];
    let (start_s, end_s) = (revs[0], revs[revs.len() - 1]);
    let mut channels: Vec<&[f64]> = acc.clone();
    channels.push(&torque.samples);
    let orders: Vec<f64> = (1..=HARMONICS)
        .map(|h| (h as u32 * ctx.model.z_pinion()) as f64)
        .collect();
    let track = track_orders(&channels, fs, revs, &orders, WINDOW_REVS)?;
    let (a, b) = (
        (start_s * fs) as usize,
        ((end_s * fs) as usize).min(torque.samples.len()),
    );
    let torque_nm = torque.samples[a..b].iter().sum::<f64>() / (b - a).max(1) as f64;
    // The speed profile of the model run: knots every PROFILE_KNOT_S from the smoothed speeds.
    let profile_start_s = (start_s - SETTLE_S).max(0.0);
    let speed_at = |time: f64| -> f64 {
        let k = smooth.partition_point(|x| x.0 < time).min(smooth.len() - 1);
        if k == 0 {
            return smooth[0].1;
        }
        let (t0, n0) = smooth[k - 1];
        let (t1, n1) = smooth[k];
        n0 + (n1 - n0) * ((time - t0) / (t1 - t0)).clamp(0.0, 1.0)
    };
    let mut knots = Vec::new();
    let mut tk = profile_start_s;
    while tk < end_s + PROFILE_KNOT_S {
        knots.push((tk - profile_start_s, speed_at(tk)));
        tk += PROFILE_KNOT_S;
    }
    let profile = SpeedProfile::new(&knots)?;
    Ok(RunUp {
        start_s,
        end_s,
        rpm: (n_min, n_max),
        torque_nm,
        track,
        accelerometers: acc_names,
        profile,
        profile_start_s,
    })
}

/// Identifies the axle of calibration recording `rec` against the bundled models of `ctx`.
///
/// # Errors
/// [`track_run_up`]'s errors; [`DiagnoseError::NotDiagnosable`] when a fit cannot be made.
pub fn identify(
    rec: &Recording,
    ctx: &LibraryContext,
    opts: &IdentifyOptions,
) -> Result<AxleModel> {
    let started = std::time::Instant::now();
    let run = track_run_up(rec, ctx)?;
    let n_acc = run.accelerometers.len();
    let acc: Vec<usize> = (0..n_acc).collect();
    let points = frf::measure_frf(&run.track, &acc, n_acc);
    let n = ctx.config.nuisance;
    let priors = frf::HousingPriors {
        ln_frequency: frf::Prior::uniform_ln(n.mode_frequency_factor),
        ln_damping: frf::Prior::uniform_ln(n.mode_damping_factor),
        gain: frf::Prior::uniform(n.mode_gain_factor),
    };
    let housing = frf::fit_housing(&ctx.housing, ctx.model.lambda_p_m(), &points, priors)
        .ok_or_else(|| {
            not_calibration(
                rec,
                "housing FRF",
                "coherent accelerometer/torque points at every accelerometer",
                format!("{} points", points.len()),
            )
        })?;
    let gear = gear::fit_gear(rec, ctx, &run, opts)?;
    Ok(AxleModel::from_fits(
        rec,
        ctx,
        opts,
        &run,
        &housing,
        &gear,
        started.elapsed().as_secs_f64(),
    ))
}

/// [`identify`], remembered in `cache_dir` (under `axles/`) when one is given: the same
/// recording, models, options and code give the same model, so a rerun reads it instead of
/// fitting again. Returns the model and whether it came from the cache. A cached file that cannot
/// be read is identified again and rewritten.
///
/// # Errors
/// As [`identify`]; [`Error::Io`] when the cache cannot be written.
pub fn identify_cached(
    rec: &Recording,
    ctx: &LibraryContext,
    opts: &IdentifyOptions,
    cache_dir: Option<&std::path::Path>,
) -> Result<(AxleModel, bool)> {
    let Some(dir) = cache_dir else {
        return Ok((identify(rec, ctx, opts)?, false));
    };
    let key = format!(
        "axle model {} | code {} {} | validated {:?} | models {:016x} {:016x} {:016x} {:016x} | recording {} | backlash {:?}",
        axle::AXLE_FORMAT,
        env!("CARGO_PKG_VERSION"),
        crate::diagnose::CODE_VERSION.get(),
        axle::VALIDATED,
        ctx.model.file_hash(),
        ctx.housing.file_hash,
        ctx.wear.file_hash,
        ctx.config.file_hash,
        axle::recording_hash(rec),
        opts.backlash_mm.map(f64::to_bits),
    );
    let path = dir.join("axles").join(format!(
        "{:016x}.toml",
        crate::hash::fnv1a64(key.as_bytes())
    ));
    if let Ok(mut m) = AxleModel::load(&path) {
        // Same samples; the sidecar (serial) and the file's place may have changed.
        m.serial.clone_from(&rec.axle_serial);
        m.source.clone_from(&rec.source);
        return Ok((m, true));
    }
    let m = identify(rec, ctx, opts)?;
    m.save(&path)?;
    Ok((m, false))
}

/// The pinion timing of a tacho channel, with its own pulses per revolution.
///
/// # Errors
/// The tacho analysis's errors.
pub(crate) fn tacho_speed(tacho: &Channel, fs_hz: f64) -> Result<TachoResult> {
    let opts = TachoOptions {
        pulses_per_rev: tacho.spec.pulses_per_rev.unwrap_or(1),
        ..TachoOptions::default()
    };
    analyze_tacho(&tacho.samples, fs_hz, &opts)
}

/// Speed per revolution (mid-time s, rpm), smoothed over 9 revolutions: edge jitter and the
/// pinion's torsional vibration scatter single revolutions by ±0.15 %.
fn smoothed_speeds(t: &TachoResult) -> Vec<(f64, f64)> {
    let sp = &t.speed_rpm_per_rev;
    (0..sp.len())
        .map(|i| {
            let (a, b) = (i.saturating_sub(4), (i + 5).min(sp.len()));
            let m = sp[a..b].iter().map(|x| x.1).sum::<f64>() / (b - a) as f64;
            (sp[i].0, m)
        })
        .collect()
}

/// Tacho read per screening chunk by [`is_calibration_file`], s.
const SCREEN_CHUNK_S: f64 = 60.0;

/// [`is_calibration`] of a file read block by block (`open` may be called twice), holding its
/// tacho channel whole only when a screen allows a run-up: the per-revolution speeds of each
/// minute of tacho, analysed alone, must span at least half [`MIN_RUNUP_RISE`] over the
/// recording (the smoothed speeds [`is_calibration`] compares are means of per-revolution
/// speeds, so they span no more). A chunk whose tacho cannot be analysed alone sends the
/// recording to the exact test.
///
/// # Errors
/// The reader's errors.
pub fn is_calibration_file(open: &dyn Fn() -> Result<RecordingReader>) -> Result<bool> {
    let mut reader = open()?;
    let info = reader.info().clone();
    let Some(k) = info
        .channels
        .iter()
        .position(|c| c.kind == ChannelKind::Tacho)
    else {
        return Ok(false);
    };
    let fs = info.sample_rate_hz;
    let chunk = ((SCREEN_CHUNK_S * fs).round() as usize).max(1);
    let mut buf = vec![Vec::new(); info.channels.len()];
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    let mut screened = true;
    loop {
        buf.iter_mut().for_each(Vec::clear);
        let mut n = 0;
        while n < chunk {
            let got = reader.next_block_into(&mut buf, chunk - n)?;
            if got == 0 {
                break;
            }
            n += got;
        }
        if n == 0 {
            break;
        }
        let tacho = Channel {
            spec: info.channels[k].clone(),
            samples: std::mem::take(&mut buf[k]),
        };
        match tacho_speed(&tacho, fs) {
            Ok(t) => {
                for &(_, v) in &t.speed_rpm_per_rev {
                    lo = lo.min(v);
                    hi = hi.max(v);
                }
            }
            Err(_) => screened = false,
        }
        buf[k] = tacho.samples;
    }
    if screened && lo > 0.0 && hi.is_finite() && hi / lo - 1.0 < 0.5 * MIN_RUNUP_RISE {
        return Ok(false);
    }
    // The exact test, on the whole tacho channel.
    let mut reader = open()?;
    let mut tacho = Vec::with_capacity(
        info.total_frames
            .and_then(|t| usize::try_from(t).ok())
            .unwrap_or(0),
    );
    buf.iter_mut().for_each(Vec::clear);
    while reader.next_block_into(&mut buf, 1 << 16)? > 0 {
        tacho.extend_from_slice(&buf[k]);
        buf.iter_mut().for_each(Vec::clear);
    }
    let rec = Recording {
        source: info.source,
        sample_rate_hz: fs,
        start_time: info.start_time,
        axle_serial: info.axle_serial,
        layout: info.layout,
        channels: vec![Channel {
            spec: info.channels[k].clone(),
            samples: tacho,
        }],
    };
    Ok(is_calibration(&rec))
}

/// Whether `rec` holds a run-up (a tacho whose smoothed speed rises by at least
/// [`MIN_RUNUP_RISE`]): a calibration recording, for `identify` rather than `diagnose`.
pub fn is_calibration(rec: &Recording) -> bool {
    let Some(tacho) = rec.first_of_kind(ChannelKind::Tacho) else {
        return false;
    };
    let Ok(t) = tacho_speed(tacho, rec.sample_rate_hz) else {
        return false;
    };
    let smooth = smoothed_speeds(&t);
    let lo = smooth.iter().map(|x| x.1).fold(f64::INFINITY, f64::min);
    let hi = smooth.iter().map(|x| x.1).fold(0.0, f64::max);
    smooth.len() >= 9 && hi / lo - 1.0 >= MIN_RUNUP_RISE
}
