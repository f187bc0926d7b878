//! The plumbing's model-independent conformance suite (`fmu_export::conformance`:
//! the state machine, argument checking, FMU states, time) on the controller FMU
//! through its C ABI. The controller's own checks are in illegal.rs and time.rs.

mod common;

fmu_export::conformance_tests!(common::subject());
