//! The history: axles, recordings, their features, diagnoses, learned limits and alarms, in
//! an embedded SQLite file (one bench, the default) or a PostgreSQL database (a plant).
//!
//! Both hold the same schema, brought up to date by the same versioned [`MIGRATIONS`] when a
//! history is opened; a history of a newer schema is refused. Each recording is stored in
//! **one transaction** ([`Store::store_recording`]): its row, its features, its order lines,
//! its diagnosis, the limits it completes and the alarms it raises are committed together or
//! not at all, so a crash, `kill -9` or Ctrl-C leaves every committed recording whole and
//! nothing half-written, and a rerun resumes where it stopped.
//!
//! | file | owns |
//! |---|---|
//! | `history.rs` | [`Store`], [`HistoryDb`]: one interface over both backends |
//! | `schema.rs` | the migrations, and their PostgreSQL dialect |
//! | `sql.rs` | values, rows and the statement trait both backends implement |
//! | `write.rs` | writing one recording inside a transaction |
//! | `sqlite.rs` | the SQLite backend |
//! | `postgres.rs` | the PostgreSQL backend: many writers, retries, reconnects |
//! | `import.rs` | copying one history into another |

mod history;
mod import;

pub mod postgres;
pub mod schema;
pub mod sql;
mod sqlite;
mod write;

pub use history::{HistoryDb, Store, Stored};
pub use import::{ImportSummary, import};

pub use schema::{MIGRATIONS, schema_version};
