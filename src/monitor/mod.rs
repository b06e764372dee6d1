//! Batch and online monitoring: every recording of a folder — and, watching, every
//! one that arrives later — is processed once (identity = content hash), in time order, and
//! stored with its features, diagnosis and alarms in a history ([`store`]: an SQLite file, or
//! a plant's PostgreSQL database), and published over MQTT when asked ([`mqtt`]); trends and
//! alarm limits come from that history ([`trend`], [`alarms`]).
//!
//! What processing one file means is pluggable: a [`Processor`] turns a path into a
//! [`FileOutcome`] (the analysis, and a [`DiagnosisRow`] once a diagnosis is plugged in).
//! [`analysis_processor`] is the analysis-only one. Files are processed in parallel (`jobs`
//! workers); one writer commits them in time order, one transaction each. A file that fails is
//! stored as failed with its reason and the batch goes on.

//!
//! | file | owns |
//! |---|---|
//! | `process.rs` | what is done to each file: processors, the stored diagnosis row, feature rows, order lines |
//! | `axles.rs` | each axle's own model: its first calibration identified, its later recordings diagnosed against it |
//! | `batch.rs` | a batch or a watch: parallel workers, one writer in time order, events, the summary |
//! | `scan.rs` | discovery, order, content hashes, when a file is complete |
//! | `store/` | the history (SQLite or PostgreSQL) and its migrations |
//! | `mqtt.rs` | results published over MQTT as they are stored |
//! | `net.rs` | network writes without SIGPIPE |
//! | `alarms.rs` | limits learned from good recordings, class and order-line alarms |
//! | `trend.rs` | trends of the history: CSV, figures, HTML |

pub mod alarms;
pub mod axles;
mod batch;
pub mod mqtt;
mod net;
mod process;
pub mod scan;
pub mod store;
pub mod trend;

pub use crate::features::SPL_REFERENCE_PA;
pub use alarms::{Alarm, AlarmKind, AlarmOptions, LimitScope};
pub use axles::{AxleRole, Job};
pub use batch::{BatchSummary, Event, FileStatus, MonitorOptions, run_batch, watch};
pub use process::{
    DiagnosedAgainst, DiagnosisRow, FileOutcome, Processor, ReadPlan, analysis_processor,
    diagnosis_processor, feature_rows, order_lines_of,
};
pub use scan::{Candidate, Readiness, SerialPattern, SettleOptions};
pub use store::{Store, Stored};
