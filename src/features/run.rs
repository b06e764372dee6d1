//! The drivers of the block-wise analysis: the block loop over a frame source, and the public
//! entry points for a file read block by block ([`analyze_blocks`]), a recording in memory
//! ([`analyze_recording`]) and a recording's aggregate features ([`features_of`]).

use super::aggregate::{Reducer, finish};
use super::block::analyze_block;
use super::regime::TorqueTrack;
use super::runup::RunUpContext;
use super::source::{Buffered, FrameSource, MemorySource};
use super::types::{
    Analysis, BlockOptions, FeatureOptions, Features, MAX_BLOCK_S, MIN_HOP_FRACTION, Products,
    SPEED_RANGE_RPM, spectrum_frame_len,
};
use crate::dsp::stats::Moments;
use crate::error::{Error, Result};
use crate::error::{FeatureError, IngestError};
use crate::ingest::{ChannelKind, ChannelSpec, Recording, RecordingReader};

fn check_block_options(b: &BlockOptions) -> Result<()> {
    use crate::error::fmt_num;
    if !(b.block_s.is_finite() && b.block_s > 0.0 && b.block_s <= MAX_BLOCK_S) {
        return Err(Error::InvalidArgument {
            name: "block length (block_s)".into(),
            value: fmt_num(b.block_s),
            allowed: format!("0 < block_s ≤ {MAX_BLOCK_S} s"),
        });
    }
    let min_hop = MIN_HOP_FRACTION * b.block_s;
    if !(b.hop_s.is_finite() && b.hop_s >= min_hop * (1.0 - 1e-12) && b.hop_s <= b.block_s) {
        return Err(Error::InvalidArgument {
            name: "block hop (hop_s)".into(),
            value: fmt_num(b.hop_s),
            allowed: format!(
                "{} s ≤ hop ≤ block length {} s (at most {:.0} % overlap: each sample in at most {:.0} blocks)",
                fmt_num(min_hop),
                fmt_num(b.block_s),
                100.0 * (1.0 - MIN_HOP_FRACTION),
                1.0 / MIN_HOP_FRACTION
            ),
        });
    }
    Ok(())
}

/// The block loop over any frame source: reads up to one and a half blocks ahead, feeds the
/// running moments and the torque track once per frame, analyses each block and folds it in.
#[allow(clippy::too_many_lines)]
fn run_blocks(
    src: &mut dyn FrameSource,
    specs: &[ChannelSpec],
    fs: f64,
    path: &std::path::Path,
    opts: &FeatureOptions,
    (bopts, products): (&BlockOptions, Products),
) -> Result<Analysis> {
    opts.kinematics.check()?;
    check_block_options(bopts)?;
    if let Some(h) = opts.speed_rpm_hint {
        let (lo, hi) = SPEED_RANGE_RPM;
        if !(h.is_finite() && (lo..=hi).contains(&h)) {
            return Err(Error::InvalidArgument {
                name: "speed hint (speed_rpm)".into(),
                value: crate::error::fmt_num(h),
                allowed: format!("{lo} ≤ speed_rpm ≤ {hi} rpm"),
            });
        }
    }
    if specs.is_empty() {
        return Err(Error::Ingest(IngestError::ZeroChannels {
            path: path.to_path_buf(),
        }));
    }
    if opts.speed_rpm_hint.is_none() && !specs.iter().any(|s| s.kind == ChannelKind::Tacho) {
        return Err(Error::Features(FeatureError::NoSpeedSource {
            path: path.to_path_buf(),
            detail: "the channel map has no tacho channel and no speed hint was given".into(),
        }));
    }
    let b = ((bopts.block_s * fs).round() as usize).max(16);
    let h = ((bopts.hop_s * fs).round() as usize).clamp(1, b);
    let limit = b + b / 2;
    // Blocks that neither overlap nor leave gaps: block k is frames [k·b, (k+1)·b), the last
    // one up to 1.5·b.
    let partition = h == b;
    let torque_idx = crate::ingest::input_torque_index(specs);
    let mut moments = vec![Moments::default(); specs.len()];
    let mut track = TorqueTrack::new(((opts.regime.smoothing_s * fs).round() as usize).max(1));
    let mut start_frame = 0usize;
    let mut available = 0usize;
    let mut analyzed_until = 0usize;
    let mut frame_len: Option<usize> = None;
    let mut reducer = Reducer::new(products);
    let mut revs_before = 0.0;
    let mut cum_cycles = Vec::new();
    let z = f64::from(opts.kinematics.z_pinion);
    loop {
        let want = start_frame + limit;
        let now = src.fill(want)?;
        let eof = now < want;
        if now > available {
            // Each frame feeds the running moments (unless the blocks partition the recording:
            // then the blocks' own moments are merged) and the torque track once, on arrival.
            for (c, f) in src.frames(available, now).iter().enumerate() {
                if !partition {
                    moments[c] = moments[c].merge(Moments::of(f));
                }
                if Some(c) == torque_idx {
                    track.push(f, fs);
                }
            }
            available = now;
        }
        let len = available - start_frame;
        if len == 0 || (eof && available <= analyzed_until) {
            break;
        }
        let take = if eof && len <= limit { len } else { b.min(len) };
        let fl = *frame_len.get_or_insert_with(|| spectrum_frame_len(fs, take));
        let block_fl = (products == Products::All).then_some(fl);
        let block = src.frames(start_frame, start_frame + take);
        let t0 = start_frame as f64 / fs;
        // Each block owns the run-up windows and frames that start before the next block does.
        let is_last = take == len && eof;
        let runup = (products == Products::All).then_some(RunUpContext {
            first_sample: start_frame,
            own_end_sample: if is_last {
                usize::MAX
            } else {
                start_frame + h.min(len)
            },
        });
        let out = analyze_block(
            &block,
            specs,
            fs,
            t0,
            h as f64 / fs,
            opts,
            (block_fl, runup),
            path,
        )
        .map_err(|e| {
            Error::Features(FeatureError::InBlock {
                path: path.to_path_buf(),
                t_start_s: t0,
                source: Box::new(e),
            })
        })?;
        if partition {
            for &(c, m) in &out.moments {
                moments[c] = moments[c].merge(m);
            }
        }
        let total_revs = out.features.operating_point.pinion_revs;
        cum_cycles.push((revs_before + total_revs) * z);
        revs_before += out.revs_first_hop;
        analyzed_until = start_frame + take;
        reducer.add(out)?;
        if take == len && eof {
            break;
        }
        start_frame += h.min(len);
        src.release(start_frame);
    }
    track.emit(fs);
    finish(
        path, specs, fs, opts, reducer, cum_cycles, &moments, &track, frame_len,
    )
}

/// Block-wise analysis of a recording read through `reader` (never loaded whole): per-block
/// features and the aggregate (conventions in the module docs).
///
/// # Errors
/// Reader errors; [`Error::InvalidArgument`] for bad kinematics or block options;
/// [`FeatureError::InBlock`] wrapping any analysis failure, with [`FeatureError::InChannel`] inside naming the
/// channel; [`FeatureError::NoSpeedSource`] when there is neither a tacho nor a speed hint.
pub fn analyze_blocks(
    reader: &mut RecordingReader,
    opts: &FeatureOptions,
    blocks: &BlockOptions,
) -> Result<Analysis> {
    analyze_blocks_for(reader, opts, blocks, Products::All)
}

/// As [`analyze_blocks`], computing only `products` besides the features (the spectra left out
/// are empty in the result).
///
/// # Errors
/// As [`analyze_blocks`].
pub fn analyze_blocks_for(
    reader: &mut RecordingReader,
    opts: &FeatureOptions,
    blocks: &BlockOptions,
    products: Products,
) -> Result<Analysis> {
    let info = reader.info().clone();
    // Room for one block and a half (run_blocks' read limit); the options are checked there, so
    // the capacity is only a hint, capped.
    let b = (blocks.block_s.max(0.0) * info.sample_rate_hz).round() as usize;
    let mut src = Buffered {
        reader,
        buf: vec![Vec::with_capacity((b + b / 2).clamp(16, 1 << 22)); info.channels.len()],
        first: 0,
        eof: false,
    };
    run_blocks(
        &mut src,
        &info.channels,
        info.sample_rate_hz,
        &info.source,
        opts,
        (blocks, products),
    )
}

/// Block-wise analysis of a recording in memory (the same code path as [`analyze_blocks`]).
///
/// # Errors
/// As [`analyze_blocks`].
pub fn analyze_recording(
    rec: &Recording,
    opts: &FeatureOptions,
    blocks: &BlockOptions,
) -> Result<Analysis> {
    analyze_in_memory(rec, opts, (blocks, Products::All))
}

/// As [`analyze_recording`], computing only `products` besides the features.
///
/// # Errors
/// As [`analyze_blocks`].
pub fn analyze_recording_for(
    rec: &Recording,
    opts: &FeatureOptions,
    blocks: &BlockOptions,
    products: Products,
) -> Result<Analysis> {
    analyze_in_memory(rec, opts, (blocks, products))
}

fn analyze_in_memory(
    rec: &Recording,
    opts: &FeatureOptions,
    what: (&BlockOptions, Products),
) -> Result<Analysis> {
    let specs: Vec<ChannelSpec> = rec.channels.iter().map(|c| c.spec.clone()).collect();
    let mut src = MemorySource { rec };
    run_blocks(
        &mut src,
        &specs,
        rec.sample_rate_hz,
        &rec.source,
        opts,
        what,
    )
}

/// Aggregate features of a recording in memory, with default 10 s blocks: the features of
/// [`analyze_recording`], without its spectra.
///
/// # Errors
/// As [`analyze_blocks`].
pub fn features_of(rec: &Recording, opts: &FeatureOptions) -> Result<Features> {
    Ok(analyze_in_memory(
        rec,
        opts,
        (&BlockOptions::default(), Products::FeaturesOnly),
    )?
    .features)
}
