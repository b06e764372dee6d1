//! The run-up products of a block-wise analysis: each block's order track and short-time spectra
//! ([`block_runup`]), folded into order cuts and Campbell maps as the blocks arrive
//! ([`RunUpReducer`]), and kept in the [`Analysis`](super::Analysis) when the speed varies by more
//! than [`RUNUP_SPEED_VARIATION`].
//!
//! | constant | value | purpose |
//! |---|---|---|
//! | [`RUNUP_SPEED_VARIATION`] | 0.03 | (max − min) / mean speed above which a recording is a sweep |
//! | [`RUNUP_WINDOW_REVS`] | 16 | pinion revolutions per tracking window (half-window hop) |
//! | [`RUNUP_BIN_WIDTH_RPM`] | 50 | rpm bins of the order cuts and the Campbell maps |
//! | [`RUNUP_ORDERS`] | pinion 1×, gear 1×, mesh 1×–4× | the orders tracked |
//!
//! Blocks share one time and one angle scale: a block keeps the windows and frames that start
//! before the next block's start (all of them in the last block), so overlapping blocks count
//! nothing twice; and each block's angle origin (its first revolution) gets its revolution count
//! on the recording's scale — matched to the previous block's revolution times — so that order
//! phases, the gear order's too, stay continuous across blocks. Phases are referenced to the
//! first revolution start the tacho gives; with more than one pulse per revolution that start is
//! not one fixed mark of the shaft from block to block.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::types::Kinematics;
use crate::dsp::campbell::{CAMPBELL_BIN_WIDTH_RPM, CampbellBins, CampbellMap, CampbellOptions};
use crate::dsp::order::{NamedOrder, OrderName, ShaftAngle};
use crate::dsp::order_cut::{CutBins, OrderCut, OrderTrack, track_angle_signals};
use crate::error::Result;
use crate::ingest::{ChannelKind, ChannelSpec};

/// Speed spread (max − min) / mean above which `analyze` treats a block or a recording as a
/// sweep and adds order cuts and Campbell maps: a 3 % swing spreads the mesh line of the mean
/// spectrum over 0.03·fm (12 bins of `spectrum.csv`'s ≈ 1 Hz at fm = 390 Hz) and moves it across
/// a whole structural resonance of damping ratio 1.5 % (half-power bandwidth 2ζ·f = 3 %), so one
/// mean per block no longer describes the block.
pub const RUNUP_SPEED_VARIATION: f64 = 0.03;

/// Pinion revolutions per tracking window: order resolution 1/16, so the gear order Z1/Z2 = 9/43
/// sits 6.7 bins from its own negative-frequency image (Hann leakage 8.8e-4) and 12.6 bins from
/// pinion order 1 (1.5e-4); 0.74 s at 1300 rpm, 0.25 s at 3900 rpm.
pub const RUNUP_WINDOW_REVS: usize = 16;

/// Width of the rpm bins of the order cuts and Campbell maps, rpm.
pub const RUNUP_BIN_WIDTH_RPM: f64 = CAMPBELL_BIN_WIDTH_RPM;

/// The orders tracked through a sweep: the shaft orders and the mesh harmonics (the lines an
/// NVH engineer reads on a Campbell map). `gear_1x` only when Z2 is known.
pub const RUNUP_ORDERS: [OrderName; 6] = [
    OrderName::Pinion1x,
    OrderName::Gear1x,
    OrderName::Mesh1x,
    OrderName::Mesh2x,
    OrderName::Mesh3x,
    OrderName::Mesh4x,
];

/// The Campbell map of one channel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChannelCampbell {
    /// Channel name.
    pub channel: String,
    /// Unit of the amplitudes.
    pub unit: String,
    /// The map.
    pub map: CampbellMap,
}

/// Order cuts and Campbell maps of a recording whose speed varies.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunUp {
    /// Largest speed spread (max − min) / mean of the recording or of one of its blocks.
    pub speed_variation: f64,
    /// Revolutions per tracking window.
    pub window_revs: usize,
    /// Width of the rpm bins, rpm.
    pub bin_width_rpm: f64,
    /// Samples per frame of the Campbell maps.
    pub campbell_frame_len: usize,
    /// The orders tracked, in the order of the cuts of each channel.
    pub orders: Vec<NamedOrder>,
    /// Order cuts, channel after channel (every channel but tachos), `orders` within each.
    pub cuts: Vec<OrderCut>,
    /// Campbell maps of the accelerometers (without any: of the first three other channels).
    pub campbell: Vec<ChannelCampbell>,
}

/// The orders of [`RUNUP_ORDERS`] for `k` (gear 1× left out without Z2).
pub(super) fn tracked_orders(k: &Kinematics) -> Vec<NamedOrder> {
    RUNUP_ORDERS
        .into_iter()
        .filter_map(|n| {
            n.order(k.z_pinion, k.z_gear).map(|order| NamedOrder {
                name: n.as_str().into(),
                order,
            })
        })
        .collect()
}

/// The channels (indices into `specs`) that get a Campbell map: the accelerometers, or without
/// any the first three channels that are not tachos (as the spectrum plots of `analyze`).
pub(super) fn campbell_channels(specs: &[ChannelSpec]) -> Vec<usize> {
    let acc: Vec<usize> = (0..specs.len())
        .filter(|&i| specs[i].kind == ChannelKind::Acceleration)
        .collect();
    if acc.is_empty() {
        (0..specs.len())
            .filter(|&i| specs[i].kind != ChannelKind::Tacho)
            .take(3)
            .collect()
    } else {
        acc
    }
}

/// Where a block sits in the record: its first sample, and the record sample before which its
/// windows and frames must start (`usize::MAX` for the last block).
#[derive(Debug, Clone, Copy)]
pub(super) struct RunUpContext {
    pub(super) first_sample: usize,
    pub(super) own_end_sample: usize,
}

/// What one block yields for the run-up products.
pub(super) struct BlockRunUp {
    /// The block's windows that it owns, times from the start of the recording.
    track: OrderTrack,
    /// The block's revolution start times, s from the start of the recording.
    rev_times_s: Vec<f64>,
    /// Short-time spectra of the channels of [`campbell_channels`], binned.
    campbell: Vec<CampbellBins>,
}

/// The block's order track (on its angle signals `angles`, one per non-tacho channel, at
/// `samples_per_rev`) and Campbell bins (of `data[i]` for `i` in `campbell_idx`); `rev_times_s`
/// and `curve` in the block's time.
#[allow(clippy::too_many_arguments)]
pub(super) fn block_runup(
    ctx: RunUpContext,
    data: &[&[f64]],
    campbell_idx: &[usize],
    angles: &[&[f64]],
    samples_per_rev: usize,
    fs: f64,
    rev_times_s: &[f64],
    curve: &ShaftAngle,
    orders: &[f64],
) -> Result<BlockRunUp> {
    let t0 = ctx.first_sample as f64 / fs;
    let own_end_s = if ctx.own_end_sample == usize::MAX {
        f64::INFINITY
    } else {
        ctx.own_end_sample as f64 / fs
    };
    let mut track = track_angle_signals(
        angles,
        samples_per_rev,
        fs,
        rev_times_s,
        orders,
        RUNUP_WINDOW_REVS,
    )?;
    let own: Vec<bool> = track
        .windows
        .iter()
        .map(|w| w.start_s + t0 < own_end_s)
        .collect();
    track.windows = owned(std::mem::take(&mut track.windows), &own);
    for w in &mut track.windows {
        w.start_s += t0;
        w.end_s += t0;
    }
    for by_order in &mut track.values {
        for vals in by_order {
            *vals = owned(std::mem::take(vals), &own);
        }
    }
    let copts = CampbellOptions {
        bin_width_rpm: RUNUP_BIN_WIDTH_RPM,
        ..CampbellOptions::for_rate(fs)
    };
    let campbell = campbell_idx
        .par_iter()
        .map(|&i| {
            let mut bins = CampbellBins::new(&copts, fs)?;
            bins.add_frames(data[i], curve, ctx.first_sample, ctx.own_end_sample)?;
            Ok(bins)
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(BlockRunUp {
        track,
        rev_times_s: rev_times_s.iter().map(|t| t + t0).collect(),
        campbell,
    })
}

/// The items of `v` whose flag in `own` is set.
fn owned<T>(v: Vec<T>, own: &[bool]) -> Vec<T> {
    v.into_iter()
        .zip(own)
        .filter(|(_, keep)| **keep)
        .map(|(x, _)| x)
        .collect()
}

/// Folds the blocks' run-up products as they arrive (memory: the rpm bins and one block's
/// revolution times).
#[derive(Debug, Default)]
pub(super) struct RunUpReducer {
    cuts: Option<CutBins>,
    campbell: Vec<CampbellBins>,
    prev_rev_times_s: Vec<f64>,
    prev_first_rev: i64,
}

impl RunUpReducer {
    /// Folds one block in.
    pub(super) fn add(&mut self, b: BlockRunUp) {
        let first = match b.rev_times_s.first() {
            Some(&t) => revolution_index(&self.prev_rev_times_s, self.prev_first_rev, t),
            None => self.prev_first_rev,
        };
        let cuts = self.cuts.get_or_insert_with(|| {
            CutBins::new(RUNUP_BIN_WIDTH_RPM, &b.track.orders, b.track.values.len())
        });
        cuts.add(&b.track, first as f64);
        if self.campbell.is_empty() {
            self.campbell = b.campbell;
        } else {
            for (acc, bins) in self.campbell.iter_mut().zip(b.campbell) {
                acc.merge(bins);
            }
        }
        if !b.rev_times_s.is_empty() {
            self.prev_rev_times_s = b.rev_times_s;
            self.prev_first_rev = first;
        }
    }

    /// The run-up products: cuts named after the non-tacho channels of `specs`, maps after
    /// the channels of [`campbell_channels`].
    pub(super) fn finish(
        self,
        specs: &[ChannelSpec],
        kinematics: &Kinematics,
        fs: f64,
        speed_variation: f64,
    ) -> RunUp {
        let names: Vec<String> = specs
            .iter()
            .filter(|s| s.kind != ChannelKind::Tacho)
            .map(|s| s.name.clone())
            .collect();
        let cuts = self.cuts.map(|c| c.finish(&names)).unwrap_or_default();
        let campbell = campbell_channels(specs)
            .into_iter()
            .zip(self.campbell)
            .map(|(i, bins)| ChannelCampbell {
                channel: specs[i].name.clone(),
                unit: specs[i].unit.clone(),
                map: bins.finish(),
            })
            .collect();
        RunUp {
            speed_variation,
            window_revs: RUNUP_WINDOW_REVS,
            bin_width_rpm: RUNUP_BIN_WIDTH_RPM,
            campbell_frame_len: CampbellOptions::for_rate(fs).frame_len,
            orders: tracked_orders(kinematics),
            cuts,
            campbell,
        }
    }
}

/// The recording-scale count of the revolution that starts at `t_s` (s), from the previous
/// block's revolution times `prev` (whose first is revolution `prev_first`): the nearest of them
/// when `t_s` lies among them (overlapping blocks see the same tacho edges), else the last one
/// plus the whole periods to `t_s` at the last period (a block joint spans under two revolutions,
/// so the rounding has half a revolution of margin).
fn revolution_index(prev: &[f64], prev_first: i64, t_s: f64) -> i64 {
    let n = prev.len();
    if n < 2 {
        return prev_first;
    }
    let last = prev[n - 1];
    let period = last - prev[n - 2];
    if t_s <= last + 0.5 * period {
        let j = prev.partition_point(|&p| p < t_s);
        let nearest = if j == 0 {
            0
        } else if j >= n || (t_s - prev[j - 1]) < (prev[j] - t_s) {
            j - 1
        } else {
            j
        };
        prev_first + nearest as i64
    } else {
        prev_first + (n - 1) as i64 + ((t_s - last) / period).round() as i64
    }
}

#[cfg(test)]
mod tests {
    use super::revolution_index;

    #[test]
    fn revolution_index_counts_across_a_block_joint_and_inside_an_overlap() {
        // Revolutions every 20 ms, the previous block's first being revolution 100.
        let prev: Vec<f64> = (0..50).map(|k| 1.0 + 0.02 * k as f64).collect();
        // Overlap: the edge of revolution 110 seen again, to round-off.
        assert_eq!(revolution_index(&prev, 100, 1.2 + 1e-9), 110);
        // Joint: the next block's first edge two periods after the last (revolution 149).
        assert_eq!(revolution_index(&prev, 100, 1.98 + 0.04), 151);
        assert_eq!(revolution_index(&[], 7, 3.0), 7);
    }
}
