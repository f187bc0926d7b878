//! # plant — the bundled Pendubot and the paper's experiment
//!
//! - [`model`]: the nonlinear model (1) with the Coriolis matrix of ERRATA.md,
//!   energy, and optional friction;
//! - [`integrator`]: RK4 with sub-steps, the input held over each sample;
//! - [`plant`]: a simulated Pendubot with its actuator limit;
//! - [`sensor`]: encoder quantisation and seeded Gaussian noise;
//! - [`disturbance`]: torque pulses on joint 2;
//! - [`experiment`]: the lockstep loop that drives a controller, and its
//!   configuration;
//! - [`trace`]: `trace.csv` and `metrics.json`.

pub mod disturbance;
pub mod experiment;
pub mod integrator;
pub mod model;
pub mod plant;
pub mod sensor;
pub mod trace;

pub use experiment::{
    run, ControllerLink, ExperimentConfig, InProcess, LinkError, RunConfig, RunError, RunOutput,
};
pub use model::{Friction, Pendubot, State};
pub use plant::{Plant, PlantConfig, DEFAULT_SUBSTEPS, MAX_SUBSTEPS};
pub use trace::{Metrics, Trace, TraceRow, TRACE_COLUMNS};
