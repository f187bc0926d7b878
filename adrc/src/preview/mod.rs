//! The preview variant of the controller (`[controller] variant = "preview"`):
//! flatness-based like the paper's ADRC, positions only, 1 ms, but it uses the
//! schedule's future. docs/FRICTION.md gives the cause it is designed from (the
//! zeros of τ1 → f that joint-2 friction and the tilted rests put in the right
//! half-plane) and what it passes.
//!
//! - [`tracker`]: the stable inversion of the nonlinear model (1) along the
//!   schedule, tracked by a time-varying LQR with a Kalman-gain estimator of the
//!   rates and of a joint-1 torque disturbance (an ESO's extended state);
//! - [`identify`]: the probe of the flat output in the first rest, and the
//!   modulating-function estimate of the joint-2 viscous coefficient b from it, and
//!   of a Coulomb friction c from the windows in which joint 2 slides;
//! - [`plan`]: the plan through stick and slip (FDDP) for a joint-2 Coulomb
//!   friction the tracker is told, which [`PreviewLqr::along`] tracks;
//! - [`probing`]: the variant itself: the probe, then the tracker for b̂, built in
//!   pieces so that no sample waits for it;
//! - [`guessed`]: the probe tracked on a guess of a stuck or a free joint 2;
//! - [`replanning`]: the replanning controller for a joint-2 Coulomb friction it
//!   is not told: the probe on a stuck guess, ĉ, the schedule's plan for it, and
//!   replans after every slip.

pub mod guessed;
pub mod identify;
pub mod plan;
pub mod probing;
pub mod replanning;
pub mod tracker;

pub use guessed::{GuessError, GuessedProbe};
pub use identify::{CoulombEstimator, CoulombSums, Probe, ViscousEstimator, WindowSums};
pub use plan::{Plan, PlanError, PlanSearch, PlanTuning, Planner};
pub use probing::{PreviewState, ProbingPreview};
pub use replanning::{Replanning, ReplanningError, ReplanningTuning, RestGains};
pub use tracker::{
    stable_inversion, Estimate, InversionJob, PreviewError, PreviewLqr, PreviewTuning, Reference, TrackerJob,
    TrackerSpec, Tracking,
};

/// The paper's model and schedule, for the tests of the preview modules.
#[cfg(test)]
fn paper() -> (crate::PhysicalParams, crate::Schedule) {
    let params = crate::PhysicalParams::default();
    let schedule = crate::Schedule::paper(&params.betas());
    (params, schedule)
}
