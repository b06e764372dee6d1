//! Input checks shared by the dsp modules (crate-private): finiteness, lengths, rates.

use crate::error::{Error, Result};

/// Error unless every sample of `x` is finite; `what` names the signal in the error.
pub(crate) fn finite(x: &[f64], what: &str) -> Result<()> {
    match x.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(Error::NonFinite {
            what: what.to_string(),
            index,
            value: x[index],
        }),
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
