//! # plant — the bundled Pendubot: physics only
//!
//! - [`model`]: the nonlinear model (1) with the Coriolis matrix of ERRATA.md,
//!   energy, and optional friction;
//! - [`integrator`]: RK4 with sub-steps, the input held over each sample;
//! - [`plant`]: a simulated Pendubot with its actuator limit;
//! - [`sensor`]: encoder quantisation and seeded Gaussian noise;
//! - [`disturbance`]: torque pulses on joint 2;
//! - [`interface`]: the plant's parameters and signals, declared once.
//!
//! The lockstep loop that drives a controller with this plant, its
//! configuration and its outputs are the `lockstep` crate's.

pub mod disturbance;
pub mod integrator;
pub mod interface;
pub mod model;
pub mod plant;
pub mod sensor;

pub use model::{Friction, Pendubot, State};
pub use plant::{Plant, PlantConfig, DEFAULT_SUBSTEPS, MAX_SUBSTEPS};
