//! # lockstep — the seam between a plant and a controller
//!
//! Every way of reaching the controller (in process, the controller FMU, the
//! service over zenoh or iceoryx2) is a [`ControllerLink`]; the bundled plant
//! drives any of them with the same loop, [`run`], one sample at a time, as
//! double_pendulum's controller seam lets its simulator, hardware loop and
//! benchmark treat every controller alike.
//!
//! - [`experiment`]: [`ControllerLink`], [`InProcess`], the loop and
//!   [`ExperimentConfig`] (the `--config` TOML file);
//! - [`trace`]: `trace.csv` and `metrics.json`;
//! - [`rig`]: rig mode, the plant in wall-clock time that does not wait for the
//!   controller ([`RigLink`], [`run_rig`]).
//!
//! The adapters live beside what they adapt: the FMU link in the importer
//! (`fmu-import`), the service link in the service's client library.

pub mod experiment;
pub mod rig;
pub mod trace;

pub use experiment::{
    check_sequence, run, run_observed, ControllerLink, ExperimentConfig, InProcess, LinkError,
    RobustnessCase, RunConfig, RunError, RunOutput, StepView, PAPER_DISTURBANCE_ONSET,
};
pub use rig::{run_rig, OnMiss, RigError, RigLink, RigOptions, RigRun};
pub use trace::{Metrics, RealtimeStats, Trace, TraceRow, TRACE_COLUMNS};
