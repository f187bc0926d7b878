//! # adrc — the controller core
//!
//! The flatness-based, cascade Extended State Observer ADRC for the Pendubot of
//! Ramírez-Neria et al., "Active Disturbance Rejection Control for Reference
//! Trajectory Tracking Tasks in the Pendubot System", IEEE Access 2021, read with
//! the project's ERRATA.md. Pure computation: no I/O, no allocation per sample (the
//! preview variant allocates only while it builds its tracker, in a few of the
//! samples between its probe's decision and the takeover, [`preview::probing`]).
//!
//! - [`params`]: physical parameters and β1..β5 (Section II-A);
//! - [`linearization`]: A, b, C_K, c_f and Γ of (4)–(20), computed numerically;
//! - [`cra`]: characteristic ratio assignment (32)–(37);
//! - [`observer`]: the Luenberger observer and the ESO of (28);
//! - [`control`]: the gains (40) and the control law (38);
//! - [`trajectory`]: rest-to-rest reference schedules (Section V);
//! - [`controller`]: the sampled controller that ties them together;
//! - [`interface`]: the controller's parameters and signals, declared once;
//! - [`discrete`]: the exact zero-order-hold discretisation offered as an option;
//! - [`stability`]: the spectral radius of a discretised observer, bounded in work;
//! - [`linear`]: the controller as a linear system, to close around a linear plant model;
//! - [`model`]: the nonlinear model (1), with joint friction (the plant integrates it);
//! - [`preview`]: the preview variant, for friction on the passive joint;
//! - [`riccati`]: the discrete Riccati equation, for the preview variant's gains.
//!
//! ```
//! use adrc::{Controller, ControllerConfig, Measurement, Schedule};
//! let config = ControllerConfig::default();
//! let schedule = Schedule::paper(&config.model.betas());
//! let mut controller = Controller::new(&config, schedule).unwrap();
//! let sample = controller
//!     .step(Measurement { theta1: std::f64::consts::FRAC_PI_2, theta2: 0.0 })
//!     .unwrap();
//! assert_eq!(sample.tau1, 0.0); // at rest on the reference
//! ```

pub mod control;
pub mod controller;
pub mod cra;
pub mod discrete;
pub mod finite;
pub mod interface;
pub mod linear;
pub mod linearization;
pub mod model;
pub mod observer;
pub mod params;
pub mod preview;
pub mod riccati;
pub mod stability;
pub mod trajectory;

pub use control::{ControlGains, ControlTuning};
pub use controller::{
    sample_instant, Controller, ControllerConfig, ControllerState, Discretisation, Measurement,
    PendingSample, Sample, Variant,
};
pub use cra::CraPolynomial;
pub use linear::LinearRealisation;
pub use linearization::Linearization;
pub use observer::{Eso, EsoTuning, Luenberger, LuenbergerTuning, MAX_ESO_ORDER};
pub use params::{Betas, PhysicalParams};
pub use trajectory::{ReferencePoint, Schedule, Segment};

/// A configuration value that cannot be used; `key` names it (e.g.
/// `controller.eso.alpha1`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{key}: {message} (got {value})")]
pub struct ConfigError {
    /// Dotted path of the offending key.
    pub key: String,
    /// What is wrong with it.
    pub message: String,
    /// The value that was given.
    pub value: f64,
}

impl ConfigError {
    /// An error about `key`.
    pub fn new(key: impl Into<String>, message: &str, value: f64) -> Self {
        Self {
            key: key.into(),
            message: message.to_owned(),
            value,
        }
    }

    /// Checks that each `(name, value)` is finite and positive; the error's key is
    /// `path.name`.
    pub fn require_positive(path: &str, values: &[(&str, f64)]) -> Result<(), Self> {
        match values.iter().find(|(_, v)| !(v.is_finite() && *v > 0.0)) {
            Some((name, v)) => Err(Self::new(
                format!("{path}.{name}"),
                "must be positive and finite",
                *v,
            )),
            None => Ok(()),
        }
    }

    /// The same error with `path.` put before its key.
    pub fn within(mut self, path: &str) -> Self {
        self.key = format!("{path}.{}", self.key);
        self
    }
}

/// The model cannot be linearised into a flat system.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// The mass matrix at the equilibrium is singular.
    #[error("the mass matrix M(q̄) is singular for these parameters")]
    SingularMassMatrix,
    /// The linearisation's numbers overflowed or could not be decomposed (the
    /// parameters are far outside any Pendubot's).
    #[error("the linearisation of (4) is not finite for these parameters")]
    NotFinite,
    /// The pair (A, b) of (4) is not controllable, so (4) has no flat output.
    #[error("the linearised Pendubot is not controllable (reciprocal condition number of C_K {reciprocal_condition:e})")]
    NotControllable {
        /// σ_min/σ_max of C_K.
        reciprocal_condition: f64,
    },
}

/// The controller could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControllerError {
    /// A configuration value is out of range.
    #[error("invalid configuration: {0}")]
    Config(#[from] ConfigError),
    /// The model has no flat tangent linearisation.
    #[error(transparent)]
    Model(#[from] ModelError),
}

/// A sample was refused; the controller's state is as it was.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    /// A measured angle is NaN or infinite.
    #[error("measurement {name} is not finite ({value})")]
    NonFiniteMeasurement {
        /// `theta1` or `theta2`.
        name: &'static str,
        /// The value received.
        value: f64,
    },
    /// An externally given reference is NaN or infinite.
    #[error("reference {name} is not finite ({value})")]
    NonFiniteReference {
        /// `flat_reference` or `flat_reference_ddot`.
        name: &'static str,
        /// The value received.
        value: f64,
    },
    /// A measured angle is finite but no angle of a Pendubot: beyond
    /// [`interface::MAX_ABS_ANGLE`] (four turns).
    #[error(
        "measurement {name} = {value} rad is beyond ±{} rad (four turns): no measurement of a Pendubot",
        interface::MAX_ABS_ANGLE
    )]
    ImplausibleMeasurement {
        /// `theta1` or `theta2`.
        name: &'static str,
        /// The value received.
        value: f64,
    },
    /// The control law gave a non-finite torque (the estimates have diverged).
    #[error("the control law produced a non-finite torque; no torque is applied")]
    NonFiniteTorque,
    /// The replanning variant could not plan the schedule for the friction its
    /// probe estimated (`preview::replanning`).
    #[error("no plan of the schedule for the estimated friction; no torque is applied")]
    NoPlan,
    /// An output of the sample other than the torque is not finite.
    #[error("output {name} of this sample is not finite; the sample is refused")]
    NonFiniteOutput {
        /// The output's name (`adrc::interface::OUTPUTS`).
        name: &'static str,
    },
    /// Advancing the observers would make their state non-finite; nothing changed.
    #[error("advancing the observers would make their state non-finite; the sample is refused")]
    NonFiniteState,
    /// The torque a caller says it applied over the sample is not finite; nothing
    /// changed.
    #[error("the applied torque {value} is not finite; the observers do not advance")]
    NonFiniteAppliedTorque {
        /// The torque given.
        value: f64,
    },
    /// A sample prepared at another sample index was committed.
    #[error("the sample was prepared at sample {prepared}, the controller is at {current}")]
    StaleSample {
        /// The index it was prepared at.
        prepared: u64,
        /// The controller's index.
        current: u64,
    },
    /// A state handed to `set_state` is not one this controller can take.
    #[error("the controller state is not finite or does not fit this controller's ESO order or variant")]
    InvalidState,
    /// The preview variant was given an external reference: it follows the
    /// schedule it was built for, whose future it has inverted.
    #[error("the preview variant follows its own schedule: an external reference is not supported")]
    ExternalReference,
}
