//! Meshing impacts on the back flank: every time the relative displacement x passes beyond the
//! dead zone on the back side (x < −b/2 after |x| ≤ b/2 or x > b/2) the teeth strike the back
//! flank. Counted with the kinetic energy of the relative motion at the strike, ½·me·ẋ².

use serde::Serialize;

use crate::model::mesh::Contact;
use crate::model::simulate::Trajectory;

/// One back-flank strike.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Impact {
    /// Time of the strike, s.
    pub t_s: f64,
    /// Relative velocity ẋ at the strike, m/s.
    pub xdot_m_s: f64,
    /// ½·me·ẋ² at the strike, J.
    pub energy_j: f64,
}

/// The back-flank strikes of a run after a start time.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BackFlankImpacts {
    /// Strikes counted from this time on, s.
    pub from_s: f64,
    /// Number of strikes.
    pub count: usize,
    /// Sum of their energies, J.
    pub energy_j: f64,
    /// The first strike once the input torque has turned negative (the reversal's impact), if
    /// the torque reverses.
    pub at_reversal: Option<Impact>,
}

/// Back-flank strikes of `traj` from `from_s` on, with `equivalent_mass_kg` (me) for their
/// energy. The trajectory must hold every integration step, or strikes between kept rows are
/// missed.
pub fn back_flank_impacts(
    traj: &Trajectory,
    equivalent_mass_kg: f64,
    from_s: f64,
) -> BackFlankImpacts {
    let reversal_s = traj
        .t_s
        .iter()
        .zip(&traj.torque_in_nm)
        .find(|(_, tq)| **tq < 0.0)
        .map(|(t, _)| *t);
    let mut out = BackFlankImpacts {
        from_s,
        count: 0,
        energy_j: 0.0,
        at_reversal: None,
    };
    for i in 1..traj.len() {
        if traj.contact[i] != Contact::Back || traj.contact[i - 1] == Contact::Back {
            continue;
        }
        let v = traj.xdot_m_s[i];
        let hit = Impact {
            t_s: traj.t_s[i],
            xdot_m_s: v,
            energy_j: 0.5 * equivalent_mass_kg * v * v,
        };
        if out.at_reversal.is_none() && reversal_s.is_some_and(|r| hit.t_s >= r) {
            out.at_reversal = Some(hit);
        }
        if hit.t_s >= from_s {
            out.count += 1;
            out.energy_j += hit.energy_j;
        }
    }
    out
}
