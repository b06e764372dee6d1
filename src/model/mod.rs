//! The nonlinear hypoid-gear vibration model of the paper (Eq. 1–4): parameters, mesh terms,
//! integrators, runs and nonlinear-dynamics descriptors. The gear dynamics only: the virtual
//! bench that turns a run into a recording is [`crate::bench`].
//!
//! - `params.rs`: the validated gear-pair model [`GearModel`]; `params/file.rs` its model file.
//! - `init.rs`: a new model file for any hypoid pair from its teeth and known geometry ([`ModelInit`]).
//! - `schedule.rs`: the operating point, torque schedules and test cycles.
//! - `mesh.rs`: the mesh terms Eq. 4 evaluates per instant (stiffness, error, backlash, torques).
//! - `integrate.rs`: fixed-step RK4 and Runge–Kutta–Gill.
//! - `batch.rs`: RK4 over several draws of the model at once, four SIMD lanes per group.
//! - `simulate.rs`: Eq. 4 in state space, its initial state, and runs.
//! - `chaos.rs`: nonlinear-dynamics descriptors of a run and parameter sweeps.
//! - `shape.rs`: the phase-plane shape of a steady orbit (ẋ power per forcing harmonic).
//! - `impacts.rs`: back-flank strikes of a run, counted with their energy.
//! - `wear.rs`: wear classes and what a wear level does to the model.

pub mod batch;
pub mod chaos;
pub mod impacts;
pub mod init;
pub mod integrate;
pub mod mesh;
pub mod params;
pub mod schedule;
pub mod shape;
pub mod simulate;
pub mod stream;
pub mod wear;

pub use batch::{run_batch_with, simulate_batch};
pub use chaos::{AnalysisOptions, Descriptors, Regime, SweepParam};
pub use init::{Existing, InitValues, ModelInit, Origin, Sourced};
pub use mesh::{Contact, Excitation, Mesh};
pub use params::{GearModel, Integrator};
pub use schedule::{CycleKind, OperatingPoint, PhaseKind, TorquePhase, TorqueSchedule};
pub use simulate::{Sample, Trajectory, simulate};
pub use wear::{WearClass, WearEffects, WearLevel, WearModel};
