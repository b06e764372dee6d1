//! `axlediag trend`: the history as plots (paper Fig. 17: vibration and noise level versus
//! meshing cycles; indicator and backlash trends with limits, alarms and class transitions), a
//! CSV export and an HTML page. Safe to run while a monitor writes.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use axlediag::monitor::store::{HistoryDb, Store};
use axlediag::monitor::trend::write_trend;

/// Flags of `trend`.
#[derive(Debug, Args)]
pub struct TrendArgs {
    /// The history written by `axlediag monitor`: an SQLite file or a PostgreSQL URL.
    #[arg(long, default_value = "history.sqlite", value_parser = crate::cli::monitor::parse_db)]
    pub db: HistoryDb,
    /// Only this axle serial (default: every axle).
    #[arg(long)]
    pub serial: Option<String>,
    /// Output folder.
    #[arg(long, default_value = "trend")]
    pub out: PathBuf,
}

/// Runs `trend`.
///
/// # Errors
/// A missing or unreadable history, an unknown serial, output errors.
pub fn run(a: &TrendArgs) -> anyhow::Result<ExitCode> {
    let store = Store::connect_existing(&a.db)?;
    let r = write_trend(&store, a.serial.as_deref(), &a.out)?;
    println!(
        "{:<12} {:>6} {:>7} {:>7} {:>8}",
        "axle", "ok", "failed", "alarms", "figures"
    );
    for (serial, ok, failed, alarms, figs) in &r.axles {
        println!("{serial:<12} {ok:>6} {failed:>7} {alarms:>7} {figs:>8}");
    }
    for f in &r.renamed {
        println!(
            "axle `{}`: figures in {}/ (the serial made a safe, unique folder name)",
            f.name.escape_debug(),
            f.file
        );
    }
    if !r.has_diagnoses {
        println!(
            "no diagnosis stored (the monitor ran analysis only): no wear class or backlash trend"
        );
    }
    println!(
        "wrote {} file(s) into {}: trend.csv, alarms.csv, limits.csv, one folder of figures per axle, {}",
        r.files.len(),
        a.out.display(),
        r.html.display()
    );
    Ok(ExitCode::SUCCESS)
}
