//! Where a channel's raw value lies in a record and how its bits become a number: integers of
//! 1..64 bits at any bit offset, IEEE floats of 16, 32 and 64 bits, either byte order.

/// How the raw value of one channel is stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Decode {
    U8,
    I8,
    U16 {
        be: bool,
    },
    I16 {
        be: bool,
    },
    U32 {
        be: bool,
    },
    I32 {
        be: bool,
    },
    U64 {
        be: bool,
    },
    I64 {
        be: bool,
    },
    F16 {
        be: bool,
    },
    F32 {
        be: bool,
    },
    F64 {
        be: bool,
    },
    /// `bits` bits `shift` bits into `bytes` bytes (an integer that does not fill whole bytes).
    Bits {
        bytes: u8,
        shift: u8,
        bits: u8,
        signed: bool,
        be: bool,
    },
    /// No bytes: the raw value is the record index (virtual channels).
    Index,
}

/// A channel's raw value in a record: `decode` at `byte_offset` bytes into the record's data.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Field {
    pub byte_offset: usize,
    pub decode: Decode,
}

/// What a channel's data type and bit layout make of it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) enum Layout {
    /// A number, decoded so.
    Numeric(Decode),
    /// Not a number: the type's name (e.g. `UTF-8 string`).
    NotNumeric(String),
    /// A numeric layout this reader does not implement.
    Unsupported(String),
}

/// The MDF4 data type names (cn_data_type 0..17), for messages.
pub(super) fn data_type_name(t: u8) -> String {
    match t {
        0 => "unsigned integer (little-endian)",
        1 => "unsigned integer (big-endian)",
        2 => "signed integer (little-endian)",
        3 => "signed integer (big-endian)",
        4 => "IEEE float (little-endian)",
        5 => "IEEE float (big-endian)",
        6 => "ISO-8859-1 string",
        7 => "UTF-8 string",
        8 => "UTF-16 LE string",
        9 => "UTF-16 BE string",
        10 => "byte array",
        11 => "MIME sample",
        12 => "MIME stream",
        13 => "CANopen date",
        14 => "CANopen time",
        15 => "complex (little-endian)",
        16 => "complex (big-endian)",
        17 => "string with BOM",
        _ => return format!("data type {t}"),
    }
    .to_string()
}

/// The decoding of data type `data_type` with `bit_count` bits at `bit_offset` (0..7).
pub(super) fn layout(data_type: u8, bit_offset: u8, bit_count: u32) -> Layout {
    let be = matches!(data_type, 1 | 3 | 5);
    match data_type {
        0..=3 => {
            if !(1..=64).contains(&bit_count) {
                return Layout::Unsupported(format!(
                    "an integer of {bit_count} bits (1..64 are read)"
                ));
            }
            let signed = data_type >= 2;
            let aligned = bit_offset == 0;
            let d = match (bit_count, signed) {
                (8, false) if aligned => Decode::U8,
                (8, true) if aligned => Decode::I8,
                (16, false) if aligned => Decode::U16 { be },
                (16, true) if aligned => Decode::I16 { be },
                (32, false) if aligned => Decode::U32 { be },
                (32, true) if aligned => Decode::I32 { be },
                (64, false) if aligned => Decode::U64 { be },
                (64, true) if aligned => Decode::I64 { be },
                _ => Decode::Bits {
                    bytes: (u32::from(bit_offset) + bit_count).div_ceil(8) as u8,
                    shift: bit_offset,
                    bits: bit_count as u8,
                    signed,
                    be,
                },
            };
            Layout::Numeric(d)
        }
        4 | 5 => match (bit_count, bit_offset) {
            (16, 0) => Layout::Numeric(Decode::F16 { be }),
            (32, 0) => Layout::Numeric(Decode::F32 { be }),
            (64, 0) => Layout::Numeric(Decode::F64 { be }),
            _ => Layout::Unsupported(format!(
                "an IEEE float of {bit_count} bits at bit offset {bit_offset} (16, 32 and 64 bits at bit offset 0 are read)"
            )),
        },
        t => Layout::NotNumeric(data_type_name(t)),
    }
}

impl Decode {
    /// Bytes of the record the value occupies from its byte offset.
    pub fn bytes(self) -> usize {
        match self {
            Decode::U8 | Decode::I8 => 1,
            Decode::U16 { .. } | Decode::I16 { .. } | Decode::F16 { .. } => 2,
            Decode::U32 { .. } | Decode::I32 { .. } | Decode::F32 { .. } => 4,
            Decode::U64 { .. } | Decode::I64 { .. } | Decode::F64 { .. } => 8,
            Decode::Bits { bytes, .. } => usize::from(bytes),
            Decode::Index => 0,
        }
    }

    /// True for IEEE floats (whose raw values may be NaN or infinite).
    pub fn is_float(self) -> bool {
        matches!(
            self,
            Decode::F16 { .. } | Decode::F32 { .. } | Decode::F64 { .. }
        )
    }

    /// True for integers (whose raw values are exact in steps of 1).
    pub fn is_integer(self) -> bool {
        !self.is_float() && self != Decode::Index
    }
}

/// IEEE 754 binary16 → f64.
fn f16_to_f64(h: u16) -> f64 {
    let sign = if h & 0x8000 != 0 { -1.0 } else { 1.0 };
    let exp = i32::from((h >> 10) & 0x1F);
    let frac = f64::from(h & 0x3FF);
    match exp {
        0 => sign * frac * 2f64.powi(-24),
        31 if frac == 0.0 => sign * f64::INFINITY,
        31 => f64::NAN,
        _ => sign * (1.0 + frac / 1024.0) * 2f64.powi(exp - 15),
    }
}

/// `N` bytes of `b` at `at` (the caller has checked the record holds them).
#[inline(always)]
fn arr<const N: usize>(b: &[u8], at: usize) -> [u8; N] {
    let mut a = [0u8; N];
    a.copy_from_slice(&b[at..at + N]);
    a
}

/// Appends the raw values of `field` in `n` records of `stride` bytes starting at `recs[0]`;
/// `first_index` is the index of the first record (for [`Decode::Index`]).
///
/// The caller guarantees `recs.len() >= (n - 1) * stride + field.byte_offset + field.decode.bytes()`.
pub(super) fn raw_values(
    recs: &[u8],
    stride: usize,
    n: usize,
    field: Field,
    first_index: u64,
    out: &mut Vec<f64>,
) {
    let stride = stride.max(1);
    let off = field.byte_offset;
    let width = field.decode.bytes();
    macro_rules! each {
        ($f:expr) => {{
            let f = $f;
            out.extend((0..n).map(|i| {
                let at = i * stride + off;
                f(&recs[at..at + width])
            }))
        }};
    }
    macro_rules! num {
        ($t:ty, $n:expr, $be:expr) => {
            if $be {
                each!(|r: &[u8]| <$t>::from_be_bytes(arr::<$n>(r, 0)) as f64)
            } else {
                each!(|r: &[u8]| <$t>::from_le_bytes(arr::<$n>(r, 0)) as f64)
            }
        };
    }
    match field.decode {
        Decode::U8 => each!(|r: &[u8]| f64::from(r[0])),
        Decode::I8 => each!(|r: &[u8]| f64::from(r[0] as i8)),
        Decode::U16 { be } => num!(u16, 2, be),
        Decode::I16 { be } => num!(i16, 2, be),
        Decode::U32 { be } => num!(u32, 4, be),
        Decode::I32 { be } => num!(i32, 4, be),
        Decode::U64 { be } => num!(u64, 8, be),
        Decode::I64 { be } => num!(i64, 8, be),
        Decode::F32 { be } => num!(f32, 4, be),
        Decode::F64 { be } => num!(f64, 8, be),
        Decode::F16 { be } => {
            if be {
                each!(|r: &[u8]| f16_to_f64(u16::from_be_bytes(arr::<2>(r, 0))))
            } else {
                each!(|r: &[u8]| f16_to_f64(u16::from_le_bytes(arr::<2>(r, 0))))
            }
        }
        Decode::Bits {
            bytes,
            shift,
            bits,
            signed,
            be,
        } => {
            let nb = usize::from(bytes);
            let mask = if bits >= 64 {
                u128::from(u64::MAX)
            } else {
                (1u128 << bits) - 1
            };
            each!(|r: &[u8]| {
                let mut v = 0u128;
                for k in 0..nb {
                    let byte = u128::from(if be { r[k] } else { r[nb - 1 - k] });
                    v = (v << 8) | byte;
                }
                let u = (v >> shift) & mask;
                if signed {
                    let s = 128 - u32::from(bits);
                    (((u << s) as i128) >> s) as f64
                } else {
                    u as f64
                }
            })
        }
        Decode::Index => out.extend((0..n as u64).map(|i| (first_index + i) as f64)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one(bytes: &[u8], data_type: u8, bit_offset: u8, bit_count: u32) -> f64 {
        let Layout::Numeric(decode) = layout(data_type, bit_offset, bit_count) else {
            panic!("not numeric")
        };
        let mut out = Vec::new();
        raw_values(
            bytes,
            bytes.len(),
            1,
            Field {
                byte_offset: 0,
                decode,
            },
            0,
            &mut out,
        );
        out[0]
    }

    #[test]
    fn bit_fields_shift_mask_and_sign_extend_in_either_byte_order() {
        // 12 bits at bit offset 4 of 0xABC5 (LE bytes C5 AB): 0xABC; signed it is -0x544.
        assert_eq!(one(&[0xC5, 0xAB], 0, 4, 12), f64::from(0xABC));
        assert_eq!(one(&[0xC5, 0xAB], 2, 4, 12), -f64::from(0x544));
        // Big-endian: bytes AB C5 read as 0xABC5, then >> 4.
        assert_eq!(one(&[0xAB, 0xC5], 1, 4, 12), f64::from(0xABC));
        // 24-bit little-endian integers, and a 64-bit field at bit offset 3 (9 bytes).
        assert_eq!(one(&[0xFF, 0xFF, 0xFF], 2, 0, 24), -1.0);
        assert_eq!(one(&[0x01, 0x02, 0x03], 0, 0, 24), f64::from(0x030201));
        let v = u64::MAX - 5;
        let wide = (u128::from(v) << 3).to_le_bytes();
        assert_eq!(one(&wide[..9], 0, 3, 64), v as f64);
    }

    #[test]
    fn whole_width_types_and_half_floats_decode() {
        assert_eq!(one(&(-2i16).to_be_bytes(), 3, 0, 16), -2.0);
        assert_eq!(one(&1.5f64.to_be_bytes(), 5, 0, 64), 1.5);
        assert_eq!(one(&(-0.25f32).to_le_bytes(), 4, 0, 32), -0.25);
        // binary16 0x3E00 = 1.5, 0xC000 = -2, 0x0001 = 2^-24, 0x7C00 = inf.
        assert_eq!(one(&0x3E00u16.to_le_bytes(), 4, 0, 16), 1.5);
        assert_eq!(one(&0xC000u16.to_le_bytes(), 4, 0, 16), -2.0);
        assert_eq!(one(&0x0001u16.to_le_bytes(), 4, 0, 16), 2f64.powi(-24));
        assert_eq!(one(&0x7C00u16.to_le_bytes(), 4, 0, 16), f64::INFINITY);
    }

    #[test]
    fn strings_are_not_numeric_and_odd_floats_unsupported() {
        assert_eq!(layout(7, 0, 64), Layout::NotNumeric("UTF-8 string".into()));
        assert!(matches!(layout(4, 0, 24), Layout::Unsupported(_)));
        assert!(matches!(layout(0, 0, 0), Layout::Unsupported(_)));
    }
}
