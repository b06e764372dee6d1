//! `axlediag import`: a bench's history copied into another — typically its SQLite file into
//! the plant's PostgreSQL — in one transaction; recordings the target holds (by content hash)
//! are not copied again, so it can be run again safely.

use std::process::ExitCode;

use clap::Args;

use axlediag::monitor::store::{HistoryDb, Store, import};

/// Flags of `import`.
#[derive(Debug, Args)]
pub struct ImportArgs {
    /// The history to copy from: an SQLite file or a PostgreSQL URL.
    #[arg(value_parser = crate::cli::monitor::parse_db)]
    pub from: HistoryDb,
    /// The history to copy into (created if missing), e.g. `postgres://user@host/plant`.
    #[arg(long, value_parser = crate::cli::monitor::parse_db)]
    pub db: HistoryDb,
}

/// Runs `import`.
///
/// # Errors
/// A missing or unreadable source, an unusable target (nothing is copied then).
pub fn run(a: &ImportArgs) -> anyhow::Result<ExitCode> {
    if a.from == a.db {
        return Err(crate::cli::bad_flag(
            "--db",
            &a.db,
            "another history than the one imported",
        ));
    }
    let from = Store::connect_existing(&a.from)?;
    let into = Store::connect(&a.db)?;
    let s = import(&from, &into)?;
    println!(
        "import: {} recording(s) copied, {} already in the history, {} new axle(s); {} → {}",
        s.copied, s.already_stored, s.new_axles, a.from, a.db
    );
    Ok(ExitCode::SUCCESS)
}
