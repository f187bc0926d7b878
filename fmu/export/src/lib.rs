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
//! - owns time ([`time`]): the start time, the samples done by a fixed-period
//!   model, and every check of fmi2DoStep's communication point, step size and
//!   stop time, in one place with one tolerance ([`TIME_TOLERANCE`]);
//! - implements FMU states: get/set/free, and a versioned, checked serialization;
//! - logs through the master's logger with a fixed `"%s"` format, honouring the
//!   declared log categories;
//! - exports every fmi2 function of the common and Co-Simulation API with the
//!   official C types (fmi-sys), once, in [`export_fmi2!`].
//!
//! With the feature `conformance`, the module `conformance` is the model-independent test
//! suite of the state machine and of argument checking, run by the tests of
//! every FMU of the project through its C ABI.

pub mod api;
#[cfg(feature = "conformance")]
pub mod conformance;
mod export;
pub mod instance;
pub mod logging;
pub mod model;
pub mod snapshot;
pub mod state;
pub mod time;
pub mod values;

pub use fmi_sys::fmi2;
pub use instance::Instance;
pub use logging::LOG_CATEGORIES;
pub use model::{Model, ModelError, Unavailable};
pub use state::{FmuState, Function};
pub use time::{Clock, MAX_SAMPLES_PER_STEP, TIME_TOLERANCE};
pub use values::Values;
