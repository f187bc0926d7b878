//! One FMU instance: everything it is lives here (no globals).

use modeldesc::{ModelDescription, VarType};

use crate::fmi2;
use crate::logging::{self, Logger};
use crate::model::{Model, ModelError, Unavailable};
use crate::snapshot::Snapshot;
use crate::state::FmuState;
use crate::values::{AccessTable, Values};

/// An instance of model `M`.
#[derive(Debug)]
pub struct Instance<M: Model> {
    pub(crate) description: ModelDescription,
    pub(crate) guid: String,
    pub(crate) access: AccessTable,
    pub(crate) logger: Logger,
    pub(crate) state: FmuState,
    pub(crate) values: Values,
    pub(crate) model: M,
    pub(crate) start_time: f64,
    /// fmi2SetupExperiment's stopTime, if defined: fmi2DoStep may not go past it.
    pub(crate) stop_time: Option<f64>,
    /// The model has been built from the current parameters.
    pub(crate) built: bool,
    /// An input or the model's state changed since the outputs were computed.
    pub(crate) outputs_stale: bool,
    /// Outputs the last computation could not give.
    pub(crate) unavailable: Option<Unavailable>,
}

impl<M: Model> Instance<M> {
    /// A new instance at the start values, in state Instantiated.
    pub fn new(description: ModelDescription, guid: String, logger: Logger) -> Self {
        let values = Values::start(&description);
        let access = AccessTable::new(&description);
        Self {
            description,
            guid,
            access,
            logger,
            state: FmuState::Instantiated,
            values,
            model: M::new(),
            start_time: 0.0,
            stop_time: None,
            built: false,
            outputs_stale: true,
            unavailable: None,
        }
    }

    /// The state machine's state.
    pub fn state(&self) -> FmuState {
        self.state
    }

    /// Back to the start values, in state Instantiated (fmi2Reset).
    pub fn reset(&mut self) {
        self.values = Values::start(&self.description);
        self.model = M::new();
        self.state = FmuState::Instantiated;
        self.start_time = 0.0;
        self.stop_time = None;
        self.built = false;
        self.outputs_stale = true;
    }

    /// Logs an error (category logStatusError).
    pub fn log_error(&self, message: &str) {
        self.logger
            .log(fmi2::fmi2Status_fmi2Error, logging::ERROR, message);
    }

    /// Logs a call (category logCalls), building the message only when that
    /// category is on.
    #[inline]
    pub fn log_call(&self, message: impl FnOnce() -> String) {
        if self.logger.enabled(logging::CALLS) {
            self.logger
                .log(fmi2::fmi2Status_fmi2OK, logging::CALLS, &message());
        }
    }

    /// Builds the model from the parameters if it is not built yet.
    pub(crate) fn ensure_built(&mut self) -> Result<(), ModelError> {
        if !self.built {
            self.model.initialize(&self.values, self.start_time)?;
            self.built = true;
            self.outputs_stale = true;
        }
        Ok(())
    }

    /// Brings the outputs up to date; an error if the Real output `vr` (if any)
    /// could not be computed.
    #[inline]
    pub(crate) fn ensure_outputs(&mut self, vr: Option<u32>) -> Result<(), ModelError> {
        self.ensure_built()?;
        if self.outputs_stale {
            self.unavailable = self.model.calculate_outputs(&mut self.values).err();
            self.outputs_stale = false;
        }
        match (&self.unavailable, vr) {
            (Some(u), Some(vr)) if u.outputs.contains(&vr) => Err(ModelError(u.message.clone())),
            _ => Ok(()),
        }
    }

    /// The name of the variable of type `ty` with value reference `vr`.
    pub(crate) fn name_of(&self, ty: VarType, vr: u32) -> &str {
        self.access
            .get(ty, vr)
            .map(|a| self.description.variables[a.index].name)
            .unwrap_or("?")
    }

    /// What fmi2GetFMUstate saves.
    pub(crate) fn snapshot(&self) -> Snapshot<M::State> {
        Snapshot {
            state: self.state,
            start_time: self.start_time,
            built: self.built,
            values: self.values.clone(),
            model: self.model.save(),
        }
    }

    /// fmi2SetFMUstate: everything as saved, or on error nothing changed.
    pub(crate) fn restore(&mut self, snapshot: &Snapshot<M::State>) -> Result<(), ModelError> {
        if !snapshot.values.fits(&self.description) {
            return Err(ModelError(
                "the FMU state does not fit this FMU's variables".into(),
            ));
        }
        if matches!(snapshot.state, FmuState::Fatal) {
            return Err(ModelError("the FMU state was taken in state fatal".into()));
        }
        let mut model = M::new();
        if snapshot.built {
            model.initialize(&snapshot.values, snapshot.start_time)?;
        }
        model.restore(&snapshot.values, &snapshot.model)?;
        self.model = model;
        self.values = snapshot.values.clone();
        self.state = snapshot.state;
        self.start_time = snapshot.start_time;
        self.built = snapshot.built;
        self.outputs_stale = true;
        Ok(())
    }
}
