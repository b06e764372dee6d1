//! Input checks shared by the dsp modules (crate-private): finiteness, lengths, rates.

use crate::error::DspError;
use crate::error::{Error, Result};

/// Error unless every sample of `x` is finite; `what` names the signal in the error.
pub(crate) fn finite(x: &[f64], what: &str) -> Result<()> {
    // Chunks tested without an early exit inside (that loop vectorises); then the first bad one.
    const CHUNK: usize = 64;
    let first_bad_chunk = x
        .chunks(CHUNK)
        .position(|c| c.iter().fold(false, |bad, v| bad | !v.is_finite()));
    let first_bad = first_bad_chunk.and_then(|k| {
        let start = k * CHUNK;
        x[start..]
            .iter()
            .position(|v| !v.is_finite())
            .map(|i| start + i)
    });
    match first_bad {
        Some(index) => Err(Error::Dsp(DspError::NonFinite {
            what: what.to_string(),
            index,
            value: x[index],
        })),
        None => Ok(()),
    }
}

/// Error unless `x` holds at least `needed` samples.
pub(crate) fn min_len(x: &[f64], needed: usize, what: &str) -> Result<()> {
    if x.len() < needed {
        return Err(Error::TooShort {
            what: what.to_string(),
            needed,
            got: x.len(),
        });
    }
    Ok(())
}

/// Error unless the sample rate is finite and positive (Hz).
pub(crate) fn sample_rate(sample_rate_hz: f64) -> Result<()> {
    if !(sample_rate_hz.is_finite() && sample_rate_hz > 0.0) {
        return Err(Error::InvalidArgument {
            name: "sample_rate_hz".to_string(),
            value: sample_rate_hz.to_string(),
            allowed: "a finite value > 0 Hz".to_string(),
        });
    }
    Ok(())
}
