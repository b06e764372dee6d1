//! What `analyze --export uff58` writes: universal-file datasets 58 (ASCII), the exchange format
//! NVH tools read.
//!
//! **`spectrum.uff`**: the mean spectra of spectrum.csv, function type 12 (spectrum), one dataset
//! per channel. ID line 1 the channel name, ID line 2 `one-sided amplitude, Hann`; record 7 real
//! double values (type 4), even abscissa from the first bin with the bin spacing; record 8
//! frequency (specific data type 18) in `Hz`.
//!
//! **`order_cuts.uff`** (run-ups): the order cuts of order_cuts.csv, one dataset per channel and
//! tracked order (an order without any speed bin is left out). Function type 27, the table's
//! "order function": an order cut is a function of the speed, not of the frequency, so type 12
//! (spectrum) would tell a reader the wrong abscissa, and type 1 (time response) would make it a
//! recording channel. Record 8 states the abscissa as specific data type 19 (rpm) in `rpm`, the
//! speed bin centres. ID line 1 `<channel> order <order>` (the order re pinion, as in
//! order_cuts.csv), ID line 2 the order's name and what the values are. The values are complex
//! double (type 6), amplitude × e^(i·phase): the peak amplitude and the phase re the shaft angle of
//! order_cuts.csv in one number, as order tracks are exchanged. The abscissa is even (first bin
//! centre and the bin width) when `min + k × increment`, as printed, gives every bin centre back;
//! else (an order missing in some bins) uneven, an `(rpm, re, im)` triple per line.
//!
//! Both files: ID line 4 the recording, ID line 5 the writer; record 6 response node = the
//! channel's position among the spectra (1, 2, …), scalar direction; record 9 the channel's unit
//! (specific data type 12 for m/s², 15 for Pa, 1 otherwise). Abscissa numbers are printed `E13.5`
//! (the format's 6 digits), values `E20.12` (12 significant digits), as the format prescribes.

use std::io::Write;
use std::path::Path;

use crate::dsp::order_cut::OrderCut;
use crate::error::{Error, Result};
use crate::features::{Analysis, RunUp};
use crate::ingest::uff58::FUNCTION_SPECTRUM;

/// Function type of an order function (record 6 field 1): an order cut against speed.
pub const FUNCTION_ORDER: u32 = 27;
/// Abscissa specific data type (record 8 field 1) of a frequency.
const DATA_FREQUENCY: u32 = 18;
/// Abscissa specific data type of a speed in rpm.
const DATA_RPM: u32 = 19;
/// Ordinate data types (record 7 field 1): real and complex double.
const REAL_DOUBLE: u32 = 4;
const COMPLEX_DOUBLE: u32 = 6;

/// A number in Fortran `Ew.d` form: `d` digits after the point, a two- or three-digit exponent,
/// right-aligned in `width` columns (`1.5` as `E13.5` is `  1.50000E+00`).
fn fortran_e(x: f64, width: usize, digits: usize) -> String {
    let s = format!("{x:.digits$e}");
    let (mantissa, exp) = s.split_once('e').unwrap_or((&s, "0"));
    let exp: i32 = exp.parse().unwrap_or(0);
    let sign = if exp < 0 { '-' } else { '+' };
    format!("{:>width$}", format!("{mantissa}E{sign}{:02}", exp.abs()))
}

/// An abscissa number as `E13.5`.
fn e13(x: f64) -> String {
    fortran_e(x, 13, 5)
}

/// A value as `E20.12`.
fn e20(x: f64) -> String {
    fortran_e(x, 20, 11)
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

/// Records 1–11 of one dataset 58.
struct Header<'a> {
    /// ID lines 1 and 2.
    id1: &'a str,
    id2: &'a str,
    recording: &'a Path,
    function_type: u32,
    /// Response node: the channel's position (1, 2, …).
    node: usize,
    /// Record 7 field 1, e.g. [`REAL_DOUBLE`].
    ordinate_type: u32,
    /// Number of values (of pairs or triples for an uneven abscissa).
    values: usize,
    /// Even abscissa: first value and increment; `None` for an uneven one (values hold it).
    even: Option<(f64, f64)>,
    /// Record 8 (abscissa) and record 9 (ordinate): specific data type and units label.
    abscissa: (u32, &'a str),
    ordinate: (u32, &'a str),
}

impl Header<'_> {
    /// Appends the dataset's opening `-1`, its number and records 1–11 to `text`.
    fn push(&self, text: &mut String) {
        text.push_str("    -1\n    58\n");
        for id in [
            self.id1,
            self.id2,
            "NONE",
            &self.recording.display().to_string(),
            &format!("axlediag {}", env!("CARGO_PKG_VERSION")),
        ] {
            text.push_str(&format!("{:<80}\n", id_line(id)));
        }
        text.push_str(&format!(
            "{:>5}{:>10}{:>5}{:>10} {:>10}{:>10}{:>4} {:>10}{:>10}{:>4}\n",
            self.function_type, 0, 0, 0, "NONE", self.node, 0, "NONE", 0, 0
        ));
        let (spacing, (min, step)) = match self.even {
            Some(m) => (1, m),
            None => (0, (0.0, 0.0)),
        };
        text.push_str(&format!(
            "{:>10}{:>10}{:>10}{}{}{}\n",
            self.ordinate_type,
            self.values,
            spacing,
            e13(min),
            e13(step),
            e13(0.0)
        ));
        for (spec, unit) in [self.abscissa, self.ordinate, (0, ""), (0, "")] {
            text.push_str(&format!(
                "{spec:>10}{:>5}{:>5}{:>5} {:<20} {:<20}\n",
                0,
                0,
                0,
                "NONE",
                label(unit)
            ));
        }
    }
}

/// Appends `values` four to a line (`4E20.12`: real values, or complex ones as re, im pairs,
/// with an even abscissa) and the closing `-1`.
fn push_values(text: &mut String, values: &[f64]) {
    for row in values.chunks(4) {
        for x in row {
            text.push_str(&e20(*x));
        }
        text.push('\n');
    }
    text.push_str("    -1\n");
}

/// Writes `datasets` (the text of one dataset each) to `path`.
fn write_datasets(path: &Path, datasets: impl Iterator<Item = String>) -> Result<()> {
    crate::files::ensure_parent(path)?;
    let file = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
    let mut w = std::io::BufWriter::new(file);
    for text in datasets {
        w.write_all(text.as_bytes())
            .map_err(|e| Error::io(path, e))?;
    }
    w.flush().map_err(|e| Error::io(path, e))
}

/// The response node of channel `name`: its position among the spectra (1, 2, …), 0 if none.
fn node_of(analysis: &Analysis, name: &str) -> usize {
    analysis
        .spectra
        .iter()
        .position(|s| s.channel == name)
        .map_or(0, |i| i + 1)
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
    let datasets = analysis.spectra.iter().enumerate().map(|(i, s)| {
        let mut text = String::new();
        Header {
            id1: &s.channel,
            id2: "one-sided amplitude, Hann",
            recording,
            function_type: FUNCTION_SPECTRUM,
            node: i + 1,
            ordinate_type: REAL_DOUBLE,
            values: s.amplitude.len(),
            even: Some((f[0], f[1] - f[0])),
            abscissa: (DATA_FREQUENCY, "Hz"),
            ordinate: (specific_data_type(&s.unit), &s.unit),
        }
        .push(&mut text);
        push_values(&mut text, &s.amplitude);
        text
    });
    write_datasets(path, datasets)
}

/// The even abscissa `(min, increment)` of `x` as the file prints them, when
/// `min + k × increment` gives back every value (to round-off); `None` otherwise (then the
/// values are written as pairs with their abscissa).
fn even_abscissa(x: &[f64]) -> Option<(f64, f64)> {
    let printed = |v: f64| e13(v).trim().parse::<f64>().ok();
    let (min, step) = (printed(*x.first()?)?, printed(x.get(1)? - x[0])?);
    x.iter()
        .enumerate()
        .all(|(k, &v)| (min + k as f64 * step - v).abs() <= 1e-9 * v.abs().max(1.0))
        .then_some((min, step))
}

/// An order as a short number: `9`, `0.209302` (order_cuts.csv's 6 decimals, trailing zeros
/// left out).
fn order_text(order: f64) -> String {
    let s = format!("{order:.6}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// The text of one dataset of function type 27: order cut `cut` (order called `name`) of the
/// channel at response node `node`, in `unit`, the bins `bin_width_rpm` wide.
fn order_cut_dataset(
    cut: &OrderCut,
    name: &str,
    (node, unit): (usize, &str),
    bin_width_rpm: f64,
    recording: &Path,
) -> String {
    let id1 = format!("{} order {}", cut.channel, order_text(cut.order));
    let id2 = format!(
        "{name}: peak amplitude, phase re shaft angle, {} rpm bins",
        order_text(bin_width_rpm)
    );
    let even = even_abscissa(&cut.rpm_centres);
    let mut text = String::new();
    Header {
        id1: &id1,
        id2: &id2,
        recording,
        function_type: FUNCTION_ORDER,
        node,
        ordinate_type: COMPLEX_DOUBLE,
        values: cut.rpm_centres.len(),
        even,
        abscissa: (DATA_RPM, "rpm"),
        ordinate: (specific_data_type(unit), unit),
    }
    .push(&mut text);
    let complex = cut
        .amplitude
        .iter()
        .zip(&cut.phase_rad)
        .map(|(a, p)| (a * p.cos(), a * p.sin()));
    if even.is_some() {
        let flat: Vec<f64> = complex.flat_map(|(re, im)| [re, im]).collect();
        push_values(&mut text, &flat);
    } else {
        // Uneven complex double: `E13.5, 2E20.12`, one bin per line.
        for (rpm, (re, im)) in cut.rpm_centres.iter().zip(complex) {
            text.push_str(&format!("{}{}{}\n", e13(*rpm), e20(re), e20(im)));
        }
        text.push_str("    -1\n");
    }
    text
}

/// Writes the order cuts of run-up `r` (of `analysis`) to `path` as datasets 58 of function type
/// 27 (see the [module docs](self)).
///
/// # Errors
/// [`Error::Io`] naming the file.
pub fn write_order_cuts_uff58(
    path: &Path,
    recording: &Path,
    analysis: &Analysis,
    r: &RunUp,
) -> Result<()> {
    use super::mdf4::{order_name, unit_of};
    let datasets = r
        .cuts
        .iter()
        .filter(|cut| !cut.rpm_centres.is_empty())
        .map(|cut| {
            let channel = (
                node_of(analysis, &cut.channel),
                unit_of(analysis, &cut.channel),
            );
            let name = order_name(r, cut.order);
            order_cut_dataset(cut, &name, channel, r.bin_width_rpm, recording)
        });
    write_datasets(path, datasets)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ingest::uff58::{Abscissa, Ordinate, read_uff58};

    #[test]
    fn fortran_e_pads_the_exponent_and_right_aligns() {
        assert_eq!(fortran_e(1.5, 13, 5), "  1.50000E+00");
        assert_eq!(fortran_e(-4.88281e-4, 13, 5), " -4.88281E-04");
        assert_eq!(fortran_e(0.0, 13, 5), "  0.00000E+00");
        assert_eq!(fortran_e(1.0e-120, 20, 11), "  1.00000000000E-120");
    }

    #[test]
    fn order_cut_with_a_missing_bin_has_an_uneven_abscissa_that_reads_back() -> Result<()> {
        let cut = OrderCut {
            channel: "acc_ring".into(),
            order: 43.0 / 9.0,
            // 1125 rpm has no window: the bins are not evenly spaced.
            rpm_centres: vec![1025.0, 1075.0, 1175.0],
            amplitude: vec![0.5, 1.25e-3, 2.0],
            phase_rad: vec![0.3, -3.1, std::f64::consts::PI],
            windows: vec![3, 1, 2],
        };
        let even = OrderCut {
            rpm_centres: vec![1025.0, 1075.0, 1125.0],
            ..cut.clone()
        };
        let text: String = [&cut, &even]
            .iter()
            .map(|c| order_cut_dataset(c, "gear_1x", (2, "m/s^2"), 50.0, Path::new("r.wav")))
            .collect();
        let sets = read_uff58(&mut text.as_bytes(), Path::new("order_cuts.uff"))?;
        assert_eq!(sets.len(), 2);
        assert_eq!(sets[0].abscissa, Abscissa::Uneven(cut.rpm_centres.clone()));
        assert!(matches!(
            sets[1].abscissa,
            Abscissa::Even {
                min: 1025.0,
                increment: 50.0,
                ..
            }
        ));
        for s in &sets {
            assert_eq!(
                (s.function_type, s.node, s.abscissa_unit.as_str()),
                (27, 2, "rpm")
            );
            assert_eq!(s.id1, "acc_ring order 4.777778");
            let Ordinate::Complex(v) = &s.ordinate else {
                panic!("complex values expected")
            };
            for (k, (re, im)) in v.iter().enumerate() {
                let (a, p) = (re.hypot(*im), im.atan2(*re));
                assert!((a - cut.amplitude[k]).abs() <= 1e-11 * cut.amplitude[k]);
                assert!((p - cut.phase_rad[k]).abs() <= 1e-11, "{p}");
            }
        }
        Ok(())
    }

    #[test]
    fn orders_print_without_trailing_zeros() {
        assert_eq!(order_text(9.0), "9");
        assert_eq!(order_text(9.0 / 43.0), "0.209302");
        assert_eq!(order_text(4.5), "4.5");
    }
}
