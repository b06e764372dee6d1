//! `paper`: the paper's simulated cases (Fig. 4–15) regenerated, plus the supplementary cases
//! that show where its claims hold (light load, contact-only damping, torque reversal), and a
//! markdown page that holds each claim against the numbers the model computes.
//!
//! | file | owns |
//! |---|---|
//! | `cases.rs` | the cases, one run each, and the whole run |
//! | `evidence.rs` | the speed sweeps and the reversal series the claims also rest on |
//! | `claims.rs` | the claims and their verdicts |
//! | `page.rs` | cases.csv and paper.md |

mod cases;
mod claims;
mod evidence;
mod page;

pub use cases::{CaseResult, HARMONICS, PaperCase, PaperOptions, cases, run, run_case};
pub use claims::{Claim, PaperRun, SAME_RESPONSE, Verdict, claims, spearman};
pub use evidence::{
    Evidence, REVERSAL_BACKLASH_MM, REVERSAL_SPEED_RPM, REVERSAL_TORQUE_NM, ReversalImpacts,
    SPEED_SWEEPS, SpeedSweep, reversal_impacts,
};
