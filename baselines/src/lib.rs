//! # baselines — controllers to compare the ADRC with
//!
//! Every controller of `pendubot robustness` behind the same seam as the ADRC,
//! [`lockstep::ControllerLink`], with the same positions-only measurement:
//!
//! - `adrc`: the paper's ADRC (`adrc::Controller`), paper tuning, explicit Euler;
//! - `adrc-zoh`: the same with the exact zero-order-hold observers;
//! - `lqr`: flatness feed-forward + LQR with a Kalman-gain velocity estimator
//!   ([`lqr`], whose docs give the equations and the tuning);
//! - `preview`: the controller's preview variant (`[controller] variant =
//!   "preview"`, [`adrc::preview`]): a probe that finds the joint-2 viscous
//!   coefficient, then the stable inversion of the nonlinear model along the
//!   schedule tracked by a time-varying LQR (docs/FRICTION.md);
//! - `replanning`: the replanning controller ([`adrc::preview::replanning`]): a
//!   probe that tells viscous from Coulomb friction on joint 2, then for a viscous
//!   joint the preview's tracker, for a Coulomb joint the schedule's plan through
//!   stick and slip and a replan back onto it after every slip
//!   (docs/FRICTION.md). Every plan is made in the sample that decides it: exact
//!   in lockstep, slow in wall-clock time.
//!
//! [`adrc::riccati`] is the discrete Riccati solver, written once for every LQR gain.

pub mod lqr;

use adrc::preview::{Replanning, ReplanningTuning};
use adrc::{Discretisation, Measurement, Sample, Variant};
use lockstep::{check_sequence, ControllerLink, ExperimentConfig, InProcess, LinkError};

pub use lqr::{Lqr, LqrError, LqrTuning};

/// Why a controller of the suite cannot be made.
#[derive(Debug, thiserror::Error)]
pub enum BaselineError {
    /// The name is none of [`CONTROLLERS`].
    #[error("unknown controller {:?}: the controllers are {}", .0, CONTROLLERS.join(", "))]
    Unknown(String),
    /// The ADRC of the configuration cannot be built.
    #[error(transparent)]
    Adrc(#[from] adrc::ControllerError),
    /// The LQR cannot be built.
    #[error(transparent)]
    Lqr(#[from] LqrError),
    /// The replanning controller cannot be built.
    #[error(transparent)]
    Replanning(#[from] adrc::preview::ReplanningError),
    /// The replanning controller needs a command limit.
    #[error("the replanning controller needs controller.torque_limit")]
    NoTorqueLimit,
}

/// The controllers of the suite, by name.
pub const CONTROLLERS: [&str; 5] = ["adrc", "adrc-zoh", "lqr", "preview", "replanning"];

/// Whether `name` is a controller of the suite.
pub fn is_controller(name: &str) -> bool {
    CONTROLLERS.contains(&name)
}

/// Sets what `name` needs in `config`: the controller's variant and
/// discretisation (`adrc`: the paper's, forward Euler; `adrc-zoh`: the paper's,
/// zero-order hold; `preview`: the preview variant); nothing for `lqr` and
/// `replanning`, which read the model, sample time, torque limit and schedule from
/// `config` as the ADRC does.
pub fn configure(name: &str, config: &mut ExperimentConfig) -> Result<(), BaselineError> {
    let c = &mut config.controller;
    match name {
        "adrc" => (c.variant, c.discretisation) = (Variant::Paper, Discretisation::ForwardEuler),
        "adrc-zoh" => (c.variant, c.discretisation) = (Variant::Paper, Discretisation::ZeroOrderHold),
        "preview" => c.variant = Variant::Preview,
        "lqr" | "replanning" => {}
        other => return Err(BaselineError::Unknown(other.to_owned())),
    }
    Ok(())
}

/// The controller `name` for `config`, in this process, behind the seam. `adrc`,
/// `adrc-zoh` and `preview` are the controller of `config.controller` (as
/// [`configure`] left it).
pub fn link(name: &str, config: &ExperimentConfig) -> Result<Box<dyn ControllerLink + Send>, BaselineError> {
    match name {
        "adrc" | "adrc-zoh" | "preview" => Ok(Box::new(InProcess(config.controller()?))),
        "lqr" => {
            let c = &config.controller;
            let lqr = Lqr::new(
                &c.model,
                config.schedule(),
                c.sample_time,
                c.torque_limit,
                &LqrTuning::default(),
            )?;
            Ok(Box::new(lqr))
        }
        "replanning" => {
            let c = &config.controller;
            let limit = c.torque_limit.ok_or(BaselineError::NoTorqueLimit)?;
            let controller = Replanning::new(
                &c.model,
                config.schedule(),
                c.sample_time,
                limit,
                ReplanningTuning::default(),
            )?;
            Ok(Box::new(ReplanningLink(controller)))
        }
        other => Err(BaselineError::Unknown(other.to_owned())),
    }
}

/// The replanning controller behind the seam.
#[derive(Debug, Clone)]
pub struct ReplanningLink(pub Replanning);

impl ControllerLink for ReplanningLink {
    fn exchange(&mut self, k: u64, _t: f64, measurement: Measurement) -> Result<Sample, LinkError> {
        check_sequence(k, self.0.sample_index(), "the replanning controller")?;
        Ok(self.0.step(measurement)?)
    }

    fn report(&self) -> Vec<(String, String)> {
        vec![
            (
                "joint-2 friction taken as".to_owned(),
                match self.0.takes_coulomb() {
                    None => "not yet decided",
                    Some(true) => "Coulomb (plan through stick and slip, replans)",
                    Some(false) => "viscous (preview tracker for b̂)",
                }
                .to_owned(),
            ),
            (
                "joint-2 Coulomb estimate".to_owned(),
                self.0
                    .coulomb_estimate()
                    .map_or("none yet".to_owned(), |c| format!("{c:.5} N·m")),
            ),
            (
                "joint-2 viscous estimate".to_owned(),
                self.0
                    .viscous_estimate()
                    .map_or("none yet".to_owned(), |b| format!("{b:.5} N·m·s/rad")),
            ),
            ("replans".to_owned(), self.0.replans().to_string()),
        ]
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_unknown_name_error_lists_the_controllers() {
        let e = super::configure("pid", &mut lockstep::ExperimentConfig::default()).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!(
                "unknown controller \"pid\": the controllers are {}",
                super::CONTROLLERS.join(", ")
            )
        );
    }
}
