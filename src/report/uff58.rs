//! What `analyze --export uff58` writes: the mean spectra of spectrum.csv as universal-file
//! datasets 58 (ASCII), function type 12 (spectrum), one dataset per channel.
//!
//! Each dataset: ID line 1 the channel name, ID line 2 `one-sided amplitude, Hann`, ID line 4 the
//! recording, ID line 5 the writer; record 6 response node = channel position (1, 2, …), scalar
//! direction; record 7 real double values (type 4), even abscissa from the first bin with the bin
//! spacing (both printed `E13.5`, the format's 6 digits); record 8 frequency in `Hz`, record 9 the
//! channel's unit (specific data type 12 for m/s², 15 for Pa, 1 otherwise); values `4E20.12`.

use std::io::Write;
use std::path::Path;

use crate::error::{Error, Result};
use crate::features::Analysis;
use crate::ingest::uff58::FUNCTION_SPECTRUM;

/// A number in Fortran `Ew.d` form: `d` digits after the point, a two- or three-digit exponent,
/// right-aligned in `width` columns (`1.5` as `E13.5` is `  1.50000E+00`).
fn fortran_e(x: f64, width: usize, digits: usize) -> String {
    let s = format!("{x:.digits$e}");
    let (mantissa, exp) = s.split_once('e').unwrap_or((&s, "0"));
    let exp: i32 = exp.parse().unwrap_or(0);
    let sign = if exp < 0 { '-' } else { '+' };
    format!("{:>width$}", format!("{mantissa}E{sign}{:02}", exp.abs()))
}

/// Specific data type of record 9 for a unit: 12 acceleration, 15 pressure, 1 general.
fn specific_data_type(unit: &str) -> u32 {
    match unit {
        "m/s^2" | "m/s²" | "m/s2" | "g" => 12,
        "Pa" => 15,
        _ => 1,
    }
}

/// A record-1…5 ID line: the text, or `NONE` when empty (the format forbids blank ID lines).
fn id_line(text: &str) -> String {
    let t: String = text.chars().filter(|c| !c.is_control()).take(80).collect();
    if t.trim().is_empty() {
        "NONE".to_string()
    } else {
        t
    }
}

/// A units label field (20 columns), `NONE` when empty.
fn label(text: &str) -> String {
    let t: String = text.chars().filter(|c| !c.is_control()).take(20).collect();
    if t.is_empty() { "NONE".to_string() } else { t }
}

/// Writes the spectra of `analysis` to `path` as datasets 58 of function type 12.
///
/// # Errors
/// [`Error::Io`] naming the file; [`Error::InvalidArgument`] when the spectra have fewer than two
/// bins (no spacing to state).
pub fn write_spectra_uff58(path: &Path, recording: &Path, analysis: &Analysis) -> Result<()> {
    let f = &analysis.spectrum_freq_hz;
    if f.len() < 2 {
        return Err(Error::InvalidArgument {
            name: "spectrum bins".to_string(),
            value: f.len().to_string(),
            allowed: "at least 2 bins for a universal-file spectrum".to_string(),
        });
    }
    let (min_hz, step_hz) = (f[0], f[1] - f[0]);
    crate::files::ensure_parent(path)?;
    let file = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
    let mut w = std::io::BufWriter::new(file);
    let mut text = String::new();
    for (i, s) in analysis.spectra.iter().enumerate() {
        let e13 = |x: f64| fortran_e(x, 13, 5);
        text.push_str("    -1\n    58\n");
        for id in [
            s.channel.as_str(),
            "one-sided amplitude, Hann",
            "NONE",
            &recording.display().to_string(),
            &format!("axlediag {}", env!("CARGO_PKG_VERSION")),
        ] {
            text.push_str(&format!("{:<80}\n", id_line(id)));
        }
        text.push_str(&format!(
            "{:>5}{:>10}{:>5}{:>10} {:>10}{:>10}{:>4} {:>10}{:>10}{:>4}\n",
            FUNCTION_SPECTRUM,
            0,
            0,
            0,
            "NONE",
            i + 1,
            0,
            "NONE",
            0,
            0
        ));
        text.push_str(&format!(
            "{:>10}{:>10}{:>10}{}{}{}\n",
            4,
            s.amplitude.len(),
            1,
            e13(min_hz),
            e13(step_hz),
            e13(0.0)
        ));
        for (spec, unit) in [
            (18, "Hz"),
            (specific_data_type(&s.unit), s.unit.as_str()),
            (0, ""),
            (0, ""),
        ] {
            text.push_str(&format!(
                "{spec:>10}{:>5}{:>5}{:>5} {:<20} {:<20}\n",
                0,
                0,
                0,
                "NONE",
                label(unit)
            ));
        }
        for row in s.amplitude.chunks(4) {
            for x in row {
                text.push_str(&fortran_e(*x, 20, 11));
            }
            text.push('\n');
        }
        text.push_str("    -1\n");
        w.write_all(text.as_bytes())
            .map_err(|e| Error::io(path, e))?;
        text.clear();
    }
    w.flush().map_err(|e| Error::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fortran_e_pads_the_exponent_and_right_aligns() {
        assert_eq!(fortran_e(1.5, 13, 5), "  1.50000E+00");
        assert_eq!(fortran_e(-4.88281e-4, 13, 5), " -4.88281E-04");
        assert_eq!(fortran_e(0.0, 13, 5), "  0.00000E+00");
        assert_eq!(fortran_e(1.0e-120, 20, 11), "  1.00000000000E-120");
    }
}
