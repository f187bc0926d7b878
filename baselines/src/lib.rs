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
//! - `replanning`: the controller's replanning variant (`[controller] variant =
//!   "replanning"`, [`adrc::preview::replanning`]): a probe that tells viscous
//!   from Coulomb friction on joint 2, then for a viscous joint the preview's
//!   tracker, for a Coulomb joint the schedule's plan through stick and slip and a
//!   replan back onto it after every slip (docs/FRICTION.md). Every plan is made
//!   in the sample that decides it: exact in lockstep, slow in wall-clock time.
//!
//! [`adrc::riccati`] is the discrete Riccati solver, written once for every LQR gain.

pub mod lqr;

use adrc::{Discretisation, Variant};
use lockstep::{ControllerLink, ExperimentConfig, InProcess};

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
}

/// The controllers of the suite, by name.
pub const CONTROLLERS: [&str; 5] = ["adrc", "adrc-zoh", "lqr", "preview", "replanning"];

/// Whether `name` is a controller of the suite.
pub fn is_controller(name: &str) -> bool {
    CONTROLLERS.contains(&name)
}

/// Sets what `name` needs in `config`: the controller's variant and
/// discretisation (`adrc`: the paper's, forward Euler; `adrc-zoh`: the paper's,
/// zero-order hold; `preview` and `replanning`: those variants); nothing for
/// `lqr`, which reads the model, sample time, torque limit and schedule from
/// `config` as the ADRC does.
pub fn configure(name: &str, config: &mut ExperimentConfig) -> Result<(), BaselineError> {
    let c = &mut config.controller;
    match name {
        "adrc" => (c.variant, c.discretisation) = (Variant::Paper, Discretisation::ForwardEuler),
        "adrc-zoh" => (c.variant, c.discretisation) = (Variant::Paper, Discretisation::ZeroOrderHold),
        "preview" => c.variant = Variant::Preview,
        "replanning" => c.variant = Variant::Replanning,
        "lqr" => {}
        other => return Err(BaselineError::Unknown(other.to_owned())),
    }
    Ok(())
}

/// The controller `name` for `config`, in this process, behind the seam. `adrc`,
/// `adrc-zoh`, `preview` and `replanning` are the controller of
/// `config.controller` as [`configure`] sets it for `name`: the name decides the
/// variant and the discretisation, whatever `config` says (a reproduce file of a
/// row written before `replanning` was a variant says `variant = "paper"`).
pub fn link(name: &str, config: &ExperimentConfig) -> Result<Box<dyn ControllerLink + Send>, BaselineError> {
    match name {
        "adrc" | "adrc-zoh" | "preview" | "replanning" => {
            let mut config = config.clone();
            configure(name, &mut config)?;
            Ok(Box::new(InProcess(config.controller()?)))
        }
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
        other => Err(BaselineError::Unknown(other.to_owned())),
    }
}

#[cfg(test)]
mod tests {
    /// A row's name decides its controller: `replanning` on a configuration whose
    /// `variant` is the paper's runs the replanning variant.
    #[test]
    fn the_name_decides_the_variant() {
        let mut config = lockstep::ExperimentConfig::default();
        config.controller.torque_limit = Some(5.5);
        let mut link = super::link("replanning", &config).unwrap();
        let m = adrc::Measurement {
            theta1: std::f64::consts::FRAC_PI_2,
            theta2: 0.0,
        };
        link.exchange(0, 0.0, m).unwrap();
        let report = link.report();
        assert!(
            report.iter().any(|(name, _)| name == "joint-2 friction taken as"),
            "{report:?}"
        );
        let mut paper = super::link("adrc", &config).unwrap();
        paper.exchange(0, 0.0, m).unwrap();
        assert!(paper.report().is_empty());
    }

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
