//! What `analyze --export mdf4` writes: the analysed results of a recording as an ASAM MDF 4.10
//! file (`analysis.mf4`), one channel group per curve, each with its abscissa as the master:
//!
//! | group | master | channels |
//! |---|---|---|
//! | `spectrum <channel>`, one per channel (not tachos) | `frequency`, Hz | `<channel>`: mean one-sided peak amplitude, Hann window, in the channel's unit (spectrum.csv) |
//! | `order spectrum <channel>`, one per channel (not tachos) | `order`, re pinion | `<channel>`: mean order-spectrum amplitude, the channel's unit |
//! | `order cuts <channel>`, run-ups only, one per channel (`order cuts <channel>, <orders>` for orders seen in fewer speed bins) | `speed`, rpm (bin centres) | `<channel> <order>`: amplitude, the channel's unit; `<channel> <order> phase`: rad (order_cuts.csv) |
//!
//! Masters are f64 with sync type index (MDF 4 has no sync type for frequency, order or speed);
//! values are f64, uncompressed, sorted. The header comment names the recording, the file
//! history names axlediag and its version, the start time is the recording's when known.

use std::path::Path;

use crate::error::Result;
use crate::features::{Analysis, RunUp};
use crate::ingest::mdf4::{
    Mdf4Abscissa, Mdf4Column, Mdf4Group, Mdf4Header, Mdf4Master, Mdf4Storage, write_mdf4_groups,
};
use crate::ingest::time::parse_rfc3339;

/// The order cuts of one channel that share a speed axis: one group of the file.
struct CutGroup<'a> {
    label: String,
    rpm: &'a [f64],
    columns: Vec<CutColumns>,
}

/// The amplitude and phase channel names of cut `cut` of [`RunUp::cuts`].
struct CutColumns {
    amplitude: String,
    phase: String,
    cut: usize,
}

/// The name of tracked order `order` (`mesh_1x`), else `order <value>`.
pub(super) fn order_name(r: &RunUp, order: f64) -> String {
    r.orders
        .iter()
        .find(|o| o.order == order)
        .map_or_else(|| format!("order {order}"), |o| o.name.clone())
}

/// The unit of channel `name`'s amplitudes: its spectrum's unit, else empty.
pub(super) fn unit_of<'a>(analysis: &'a Analysis, name: &str) -> &'a str {
    analysis
        .spectra
        .iter()
        .find(|s| s.channel == name)
        .map_or("", |s| s.unit.as_str())
}

/// Writes the results of `analysis` (of the recording `recording`) to `path` (see the
/// [module docs](self)).
///
/// # Errors
/// [`crate::Error::Io`] naming the file.
pub fn write_analysis_mdf4(
    path: &Path,
    recording: &Path,
    start_time: Option<&str>,
    analysis: &Analysis,
) -> Result<()> {
    let spectrum_names: Vec<String> = analysis
        .spectra
        .iter()
        .map(|s| format!("spectrum {}", s.channel))
        .collect();
    let frame_note = format!(
        "mean one-sided peak amplitude spectrum, Hann window, {}-sample frames",
        analysis.spectrum_frame_len
    );
    let mut groups: Vec<Mdf4Group> = Vec::new();
    for (s, name) in analysis.spectra.iter().zip(&spectrum_names) {
        let n = s.amplitude.len().min(analysis.spectrum_freq_hz.len());
        groups.push(Mdf4Group {
            name,
            comment: &frame_note,
            master: Mdf4Master {
                name: "frequency",
                unit: "Hz",
                abscissa: Mdf4Abscissa::Other,
                values: &analysis.spectrum_freq_hz[..n],
            },
            columns: vec![Mdf4Column {
                name: &s.channel,
                unit: &s.unit,
                storage: Mdf4Storage::Float64,
                values: &s.amplitude[..n],
            }],
        });
    }
    let order_names: Vec<String> = analysis
        .order_spectra
        .iter()
        .map(|s| format!("order spectrum {}", s.channel))
        .collect();
    for (s, name) in analysis.order_spectra.iter().zip(&order_names) {
        let n = s.amplitude.len().min(s.order.len());
        groups.push(Mdf4Group {
            name,
            comment: "mean order spectrum, orders re pinion",
            master: Mdf4Master {
                name: "order",
                unit: "",
                abscissa: Mdf4Abscissa::Other,
                values: &s.order[..n],
            },
            columns: vec![Mdf4Column {
                name: &s.channel,
                unit: unit_of(analysis, &s.channel),
                storage: Mdf4Storage::Float64,
                values: &s.amplitude[..n],
            }],
        });
    }
    // Order cuts: one group per channel and speed axis (the cuts of a channel share their bins
    // unless an order saw fewer windows), amplitude and phase per order.
    let mut cut_groups: Vec<CutGroup> = Vec::new();
    if let Some(r) = &analysis.run_up {
        for (k, cut) in r.cuts.iter().enumerate() {
            let order = order_name(r, cut.order);
            let label = format!("order cuts {}", cut.channel);
            let column = CutColumns {
                amplitude: format!("{} {order}", cut.channel),
                phase: format!("{} {order} phase", cut.channel),
                cut: k,
            };
            match cut_groups
                .iter_mut()
                .find(|g| g.label == label && g.rpm == cut.rpm_centres.as_slice())
            {
                Some(g) => g.columns.push(column),
                None => cut_groups.push(CutGroup {
                    label,
                    rpm: &cut.rpm_centres,
                    columns: vec![column],
                }),
            }
        }
        // A channel's second speed axis (an order with fewer bins) gets its orders in the name.
        for i in 0..cut_groups.len() {
            if cut_groups[..i]
                .iter()
                .any(|g| g.label == cut_groups[i].label)
            {
                let orders: Vec<String> = cut_groups[i]
                    .columns
                    .iter()
                    .map(|c| order_name(r, r.cuts[c.cut].order))
                    .collect();
                cut_groups[i].label = format!("{}, {}", cut_groups[i].label, orders.join(", "));
            }
        }
        for g in &cut_groups {
            let mut columns = Vec::with_capacity(2 * g.columns.len());
            for c in &g.columns {
                let cut = &r.cuts[c.cut];
                columns.push(Mdf4Column {
                    name: &c.amplitude,
                    unit: unit_of(analysis, &cut.channel),
                    storage: Mdf4Storage::Float64,
                    values: &cut.amplitude,
                });
                columns.push(Mdf4Column {
                    name: &c.phase,
                    unit: "rad",
                    storage: Mdf4Storage::Float64,
                    values: &cut.phase_rad,
                });
            }
            groups.push(Mdf4Group {
                name: &g.label,
                comment: "order cuts: amplitude (peak) and phase of the coherent mean per speed bin",
                master: Mdf4Master {
                    name: "speed",
                    unit: "rpm",
                    abscissa: Mdf4Abscissa::Other,
                    values: g.rpm,
                },
                columns,
            });
        }
    }
    let comment = format!("analysis of {}", recording.display());
    write_mdf4_groups(
        path,
        &groups,
        &Mdf4Header {
            start_unix_s: start_time.and_then(parse_rfc3339),
            comment: &comment,
            history: "axlediag analyze --export mdf4",
        },
    )
}
