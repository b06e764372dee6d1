//! MDF4 conversion blocks (`##CC`): raw value → physical value.
//!
//! | cc_type | conversion | physical value |
//! |---|---|---|
//! | 0 | identity | `x` |
//! | 1 | linear | `P2·x + P1` |
//! | 2 | rational | `(P1·x² + P2·x + P3) / (P4·x² + P5·x + P6)` |
//! | 4 | table with interpolation | linear between the two neighbouring keys; the first or last value outside the keys |
//! | 5 | table without interpolation | the value of the nearest key (the lower one half-way between two keys, as asammdf) |
//! | 6 | range table | the value of the first range holding `x` (`lower ≤ x ≤ upper` for integer raw values, `lower ≤ x < upper` for floats), else the default |
//!
//! Value-to-text conversions (types 7, 8, 10, 11) make a channel that holds no numbers; an
//! algebraic conversion (type 3, a formula) and text-to-value (type 9) are not supported.

use super::blocks::{Block, FileBlocks, MAX_META_BLOCK_BYTES};
use crate::error::Result;

/// A raw → physical conversion of a numeric channel.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Conversion {
    /// `a·x + b` (identity: `a = 1, b = 0`).
    Linear { a: f64, b: f64 },
    /// `(p[0]·x² + p[1]·x + p[2]) / (p[3]·x² + p[4]·x + p[5])`.
    Rational([f64; 6]),
    /// Keys (non-decreasing) and values, interpolated linearly.
    TableInterpolated { keys: Vec<f64>, values: Vec<f64> },
    /// Keys (non-decreasing) and values, the nearest key's value.
    TableNearest { keys: Vec<f64>, values: Vec<f64> },
    /// `(lower, upper, value)` ranges and the default value.
    Ranges {
        ranges: Vec<(f64, f64, f64)>,
        default: f64,
        raw_is_float: bool,
    },
}

/// What a channel's conversion makes of it.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Converted {
    /// Numbers, through this conversion.
    Numeric(Conversion),
    /// Text or other non-numbers: the kind of conversion, e.g. `value-to-text conversion`.
    NotNumeric(String),
    /// A numeric conversion this reader does not implement.
    Unsupported(String),
}

/// A channel's conversion and the unit the conversion block states (empty when none).
pub(super) struct ChannelConversion {
    pub converted: Converted,
    pub unit: String,
}

impl Conversion {
    /// The identity.
    pub const IDENTITY: Conversion = Conversion::Linear { a: 1.0, b: 0.0 };

    /// The physical value of raw value `x`.
    #[inline]
    pub fn apply(&self, x: f64) -> f64 {
        match self {
            Conversion::Linear { a, b } => a * x + b,
            Conversion::Rational(p) => {
                (p[0] * x * x + p[1] * x + p[2]) / (p[3] * x * x + p[4] * x + p[5])
            }
            Conversion::TableInterpolated { keys, values } => {
                let n = keys.len();
                if x <= keys[0] {
                    return values[0];
                }
                if x >= keys[n - 1] {
                    return values[n - 1];
                }
                // keys[i - 1] <= x < keys[i], 1 <= i <= n - 1.
                let i = keys.partition_point(|&k| k <= x);
                let (k0, k1) = (keys[i - 1], keys[i]);
                let (v0, v1) = (values[i - 1], values[i]);
                v0 + (v1 - v0) * (x - k0) / (k1 - k0)
            }
            Conversion::TableNearest { keys, values } => {
                let n = keys.len();
                let hi = keys.partition_point(|&k| k < x).min(n - 1);
                let lo = hi.saturating_sub(1);
                if (x - keys[hi]).abs() >= (x - keys[lo]).abs() {
                    values[lo]
                } else {
                    values[hi]
                }
            }
            Conversion::Ranges {
                ranges,
                default,
                raw_is_float,
            } => ranges
                .iter()
                .find(|&&(lo, hi, _)| lo <= x && if *raw_is_float { x < hi } else { x <= hi })
                .map_or(*default, |r| r.2),
        }
    }

    /// True when the conversion is `a·x + b`; its `(a, b)`.
    pub fn linear(&self) -> Option<(f64, f64)> {
        match self {
            Conversion::Linear { a, b } => Some((*a, *b)),
            _ => None,
        }
    }
}

/// Reads the conversion block at `at` (NIL: identity) of channel `channel`, whose raw values are
/// floats when `raw_is_float`.
///
/// # Errors
/// As [`FileBlocks::block`]; [`crate::error::IngestError::Mdf4Format`] for a parameter count that
/// does not fit the type or table keys that decrease.
pub(super) fn read_conversion(
    fb: &mut FileBlocks,
    at: u64,
    channel: &str,
    raw_is_float: bool,
) -> Result<ChannelConversion> {
    if at == 0 {
        return Ok(ChannelConversion {
            converted: Converted::Numeric(Conversion::IDENTITY),
            unit: String::new(),
        });
    }
    let from = format!("##CN of channel `{channel}`");
    let b = fb.block(at, &[b"##CC"], &from, MAX_META_BLOCK_BYTES)?;
    let unit = fb.text(
        b.link(1),
        &format!("##CC of channel `{channel}` (cc_md_unit)"),
    )?;
    let path = fb.path.clone();
    let cc_type = b.u8(&path, 0, "cc_type")?;
    let n = usize::from(b.u16(&path, 6, "cc_val_count")?);
    let vals: Vec<f64> = (0..n)
        .map(|i| b.f64(&path, 24 + 8 * i, "cc_val"))
        .collect::<Result<_>>()?;
    let count_bad = |expected: &str| {
        fb.bad(
            "##CC",
            b.at,
            format!("cc_val_count of channel `{channel}` (cc_type {cc_type})"),
            expected,
            n.to_string(),
        )
    };
    let converted = match cc_type {
        0 => Converted::Numeric(Conversion::IDENTITY),
        1 => {
            if n != 2 {
                return Err(count_bad("2 (P1, P2)"));
            }
            Converted::Numeric(Conversion::Linear {
                a: vals[1],
                b: vals[0],
            })
        }
        2 => {
            if n != 6 {
                return Err(count_bad("6 (P1 … P6)"));
            }
            let mut p = [0.0; 6];
            p.copy_from_slice(&vals);
            Converted::Numeric(Conversion::Rational(p))
        }
        4 | 5 => {
            if n < 2 || n % 2 != 0 {
                return Err(count_bad("an even number ≥ 2 (key, value pairs)"));
            }
            let keys: Vec<f64> = vals.iter().step_by(2).copied().collect();
            let values: Vec<f64> = vals.iter().skip(1).step_by(2).copied().collect();
            check_keys(fb, &b, channel, &keys)?;
            Converted::Numeric(if cc_type == 4 {
                Conversion::TableInterpolated { keys, values }
            } else {
                Conversion::TableNearest { keys, values }
            })
        }
        6 => {
            if n < 1 || n % 3 != 1 {
                return Err(count_bad(
                    "3 per range (lower, upper, value) and a default value",
                ));
            }
            let ranges = vals[..n - 1]
                .chunks_exact(3)
                .map(|c| (c[0], c[1], c[2]))
                .collect();
            Converted::Numeric(Conversion::Ranges {
                ranges,
                default: vals[n - 1],
                raw_is_float,
            })
        }
        3 => Converted::Unsupported("algebraic conversion (cc_type 3, a formula)".to_string()),
        9 => Converted::NotNumeric("text-to-value conversion (cc_type 9)".to_string()),
        7 | 8 | 10 | 11 => {
            Converted::NotNumeric(format!("value-to-text conversion (cc_type {cc_type})"))
        }
        other => {
            return Err(fb.bad(
                "##CC",
                b.at,
                format!("cc_type of channel `{channel}`"),
                "0 … 11",
                other.to_string(),
            ));
        }
    };
    Ok(ChannelConversion { converted, unit })
}

/// Table keys must be finite and non-decreasing.
fn check_keys(fb: &FileBlocks, b: &Block, channel: &str, keys: &[f64]) -> Result<()> {
    for (i, w) in keys.windows(2).enumerate() {
        if !(w[0].is_finite() && w[1].is_finite() && w[1] >= w[0]) {
            return Err(fb.bad(
                "##CC",
                b.at,
                format!("table key {} of channel `{channel}`", i + 1),
                format!("a finite key ≥ the key before it ({})", w[0]),
                w[1].to_string(),
            ));
        }
    }
    if keys.first().is_some_and(|k| !k.is_finite()) {
        return Err(fb.bad(
            "##CC",
            b.at,
            format!("table key 0 of channel `{channel}`"),
            "a finite key",
            keys[0].to_string(),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolated_table_clamps_outside_and_interpolates_inside() {
        let c = Conversion::TableInterpolated {
            keys: vec![0.0, 10.0, 20.0],
            values: vec![0.0, 100.0, 150.0],
        };
        let got: Vec<f64> = [-5.0, 0.0, 5.0, 10.0, 15.0, 25.0]
            .map(|x| c.apply(x))
            .to_vec();
        assert_eq!(got, [0.0, 0.0, 50.0, 100.0, 125.0, 150.0]);
    }

    #[test]
    fn nearest_table_takes_the_lower_key_half_way_as_asammdf() {
        // asammdf 8.8.35 ChannelConversion(TAB).convert([-5, 0, 4, 5, 6, 10, 15, 25]).
        let c = Conversion::TableNearest {
            keys: vec![0.0, 10.0, 20.0],
            values: vec![0.0, 100.0, 150.0],
        };
        let got: Vec<f64> = [-5.0, 0.0, 4.0, 5.0, 6.0, 10.0, 15.0, 25.0]
            .map(|x| c.apply(x))
            .to_vec();
        assert_eq!(got, [0.0, 0.0, 0.0, 0.0, 100.0, 100.0, 100.0, 150.0]);
    }

    #[test]
    fn range_table_closes_integer_ranges_and_half_opens_float_ones() {
        let ranges = vec![(0.0, 10.0, 1.0), (10.0, 20.0, 2.0)];
        let float = Conversion::Ranges {
            ranges: ranges.clone(),
            default: -1.0,
            raw_is_float: true,
        };
        let int = Conversion::Ranges {
            ranges,
            default: -1.0,
            raw_is_float: false,
        };
        let xs = [0.0, 5.0, 10.0, 15.0, 20.0, 25.0];
        assert_eq!(xs.map(|x| float.apply(x)), [1.0, 1.0, 2.0, 2.0, -1.0, -1.0]);
        assert_eq!(xs.map(|x| int.apply(x)), [1.0, 1.0, 1.0, 2.0, 2.0, -1.0]);
    }

    #[test]
    fn rational_with_only_p2_and_p6_is_a_gain() {
        let c = Conversion::Rational([0.0, 3.0, 0.0, 0.0, 0.0, 2.0]);
        assert_eq!(c.apply(4.0), 6.0);
    }
}
