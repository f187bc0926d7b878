//! The plumbing's model-independent conformance suite (`fmu_export::conformance`:
//! the state machine, argument checking, FMU states, time) on the pushes FMU
//! through its C ABI — the same checks as on the controller and plant FMUs.

mod common;

fmu_export::conformance_tests!(common::subject());
