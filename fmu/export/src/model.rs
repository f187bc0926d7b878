//! What a model provides to the plumbing.

use modeldesc::ModelDescription;
use serde::{de::DeserializeOwned, Serialize};

use crate::values::Values;

/// A model refused a request; the message names the variable or value at fault
/// and is logged by the plumbing, which returns fmi2Error.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelError(pub String);

impl<T: std::fmt::Display> From<T> for ModelError {
    fn from(e: T) -> Self {
        ModelError(e.to_string())
    }
}

/// Outputs that could not be computed, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Unavailable {
    /// Why (logged when one of them is read).
    pub message: String,
    /// The Real value references concerned.
    pub outputs: Vec<u32>,
}

/// A model behind the FMI plumbing: its variable table, and what it does with
/// the values the plumbing keeps for it. The plumbing guarantees the FMI state
/// machine: `initialize` runs before `sample_period`, `calculate_outputs` and
/// `do_step`, and the values only change through the master's set calls
/// (checked against the table) and through `calculate_outputs`.
///
/// The plumbing owns time ([`crate::time`]): a model neither keeps nor checks
/// it. It declares its fixed sample period, if it has one
/// ([`Self::sample_period`]), and makes one step at a time ([`Self::do_step`]);
/// the plumbing checks fmi2DoStep's arguments against its own clock, runs the n
/// samples of a step of n periods, and undoes the step if one of them fails.
pub trait Model: Send + Sized + 'static {
    /// The dynamic state saved by fmi2GetFMUstate (the values and the time are
    /// saved by the plumbing).
    type State: Clone + Serialize + DeserializeOwned + Send;

    /// Version of [`Self::State`]'s serialized form; a blob of another version is
    /// refused.
    const STATE_VERSION: u32;

    /// The model's description: its variable table and the rest of the XML.
    fn description() -> ModelDescription;

    /// A model with nothing built yet (what fmi2Instantiate and fmi2Reset make).
    fn new() -> Self;

    /// Builds the model from the parameters in `values` (at
    /// fmi2ExitInitializationMode, and in initialization mode before outputs are
    /// computed), at its first sample. An invalid value is an error naming the
    /// variable.
    fn initialize(&mut self, values: &Values) -> Result<(), ModelError>;

    /// The built model's fixed sample period T_s (s, positive and finite):
    /// `Some(T_s)` for a sampled model, which then steps one sample at a time and
    /// accepts only steps of n · T_s; `None` for a model that takes any step
    /// h > 0 in one [`Self::do_step`].
    fn sample_period(&self) -> Option<f64>;

    /// Computes the outputs into `values` from the model's state and the inputs.
    /// Outputs that cannot be computed (e.g. from a non-finite input) are named in
    /// the error; reading one of them is then fmi2Error with its message, while
    /// the other outputs read as computed.
    fn calculate_outputs(&mut self, values: &mut Values) -> Result<(), Unavailable>;

    /// One step with the inputs in `values` held: one sample (`h` is then the
    /// sample period) for a fixed-period model, the step of `h` s for a
    /// variable-step one. The plumbing has checked the time; on error the state
    /// is unchanged.
    fn do_step(&mut self, values: &Values, h: f64) -> Result<(), ModelError>;

    /// The dynamic state.
    fn save(&self) -> Self::State;

    /// Restores a state saved by [`Self::save`], with the values saved with it
    /// (already restored in `values`). On error nothing changes.
    fn restore(&mut self, values: &Values, state: &Self::State) -> Result<(), ModelError>;
}
