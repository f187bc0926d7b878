//! # fmu — the FMI 2.0 Co-Simulation C API over any [`Model`]
//!
//! The plumbing shared by every FMU of the project, in the spirit of
//! modelica/Reference-FMUs: the model (its variable table and its physics or
//! control law) lives apart, behind the [`Model`] trait; this crate
//!
//! - guards the FMI 2.0 state machine in ONE place for every function
//!   ([`state::Function::allowed_in`]): a call in the wrong state returns
//!   `fmi2Error` and logs "illegal call sequence";
//! - keeps each instance's state in the instance (no globals), so instances in one
//!   process and in different threads never interfere;
//! - owns the variable values, checks value references and who may set what when,
//!   and computes outputs lazily;
//! - implements FMU states: get/set/free, and a versioned, checked serialization;
//! - logs through the master's logger with a fixed `"%s"` format, honouring the
//!   declared log categories;
//! - exports every fmi2 function of the common and Co-Simulation API with the
//!   official C types (fmi-sys), once, in [`export_fmi2!`].

pub mod api;
mod export;
pub mod instance;
pub mod logging;
pub mod model;
pub mod snapshot;
pub mod state;
pub mod values;

pub use api::TIME_TOLERANCE;
pub use fmi_sys::fmi2;
pub use instance::Instance;
pub use logging::LOG_CATEGORIES;
pub use model::{Model, ModelError, Unavailable};
pub use state::{FmuState, Function};
pub use values::Values;
