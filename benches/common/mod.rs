//! The synthetic bench recording shared by the `features` and `ingest` benches.

use axlediag::{Channel, ChannelKind, ChannelMap, Recording};
use std::f64::consts::PI;
use std::path::PathBuf;

use axlediag::ingest::LayoutSource;

/// Sample rate of the bench recordings, Hz.
pub const FS: f64 = 4000.0;

/// An 11-channel recording in the paper's bench layout: accelerometers and microphones carry mesh
/// orders 9, 18, 27 and pinion order 1 plus deterministic noise; torque `torque_nm` with 2 %
/// ripple; a 1 pulse/rev TTL tacho. Full scales leave headroom so 16-bit PCM does not clip.
pub fn bench_recording(duration_s: f64, speed_rpm: f64, torque_nm: f64) -> Recording {
    let n = (FS * duration_s) as usize;
    let f = speed_rpm / 60.0;
    let mut state = 0x9E37_79B9_7F4A_7C15_u64;
    let mut noise = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let channels = ChannelMap::paper_bench()
        .channels
        .into_iter()
        .map(|mut spec| {
            spec.full_scale = match spec.kind {
                ChannelKind::Torque => 2.5 * torque_nm.abs().max(1.0),
                ChannelKind::Tacho => 10.0,
                _ => 5.0,
            };
            let samples = (0..n)
                .map(|i| {
                    let t = i as f64 / FS;
                    let ph = 2.0 * PI * f * t;
                    match spec.kind {
                        ChannelKind::Tacho => {
                            if (f * t).fract() < 0.25 {
                                5.0
                            } else {
                                0.0
                            }
                        }
                        ChannelKind::Torque => {
                            torque_nm * (1.0 + 0.02 * (2.0 * ph).sin()) + noise()
                        }
                        _ => {
                            (9.0 * ph).sin()
                                + 0.4 * (18.0 * ph + 1.0).sin()
                                + 0.1 * (27.0 * ph).sin()
                                + 0.2 * (ph + 2.0).sin()
                                + 0.1 * noise()
                        }
                    }
                })
                .collect();
            Channel { spec, samples }
        })
        .collect();
    Recording {
        source: PathBuf::from("<bench>"),
        sample_rate_hz: FS,
        start_time: None,
        axle_serial: None,
        layout: LayoutSource::AssumedPaperBench,
        channels,
    }
}
