//! The nonlinear hypoid-gear vibration model of the paper (Eq. 1–4): parameters, mesh terms,
//! integrators, runs and nonlinear-dynamics descriptors.

pub mod chaos;
pub mod integrate;
pub mod mesh;
pub mod params;
pub mod schedule;
pub mod simulate;
pub mod wear;

pub use chaos::{AnalysisOptions, Descriptors, Regime, SweepParam};
pub use mesh::{Contact, Excitation, Mesh};
pub use params::{GearModel, Integrator};
pub use schedule::{CycleKind, OperatingPoint, PhaseKind, TorquePhase, TorqueSchedule};
pub use simulate::{Sample, Trajectory, simulate};
pub use wear::{WearClass, WearEffects, WearLevel, WearModel};
