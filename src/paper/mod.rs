//! `paper`: the paper's simulated cases (Fig. 4–15) regenerated, plus the supplementary cases
//! that show where its claims hold (light load, contact-only damping, torque reversal), and a
//! markdown page that holds each claim against the numbers the model computes.
//!
//! | file | owns |
//! |---|---|
//! | `cases.rs` | the cases, one run each, and the whole run |
//! | `claims.rs` | the claims and their verdicts |
//! | `page.rs` | cases.csv and paper.md |

mod cases;
mod claims;
mod page;

pub use cases::{CaseResult, PaperCase, PaperOptions, cases, run, run_case};
pub use claims::{Claim, PaperRun, SAME_RESPONSE, Verdict, claims};
