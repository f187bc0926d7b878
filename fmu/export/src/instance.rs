//! One FMU instance: everything it is lives here (no globals).

use modeldesc::{ModelDescription, VarType};

use crate::fmi2;
use crate::logging::{self, Logger};
use crate::model::{Model, ModelError, Unavailable};
use crate::snapshot::Snapshot;
use crate::state::FmuState;
use crate::time::{Clock, Step};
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
    /// The time: fmi2SetupExperiment's startTime, the samples done, the time
    /// reached.
    pub(crate) clock: Clock,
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
            clock: Clock::new(0.0),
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
        self.clock = Clock::new(0.0);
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

    /// The time reached (fmi2LastSuccessfulTime).
    pub fn time(&self) -> f64 {
        self.clock.time
    }

    /// fmi2SetupExperiment's start time (the time before the first step).
    pub(crate) fn set_start_time(&mut self, start: f64) {
        self.clock = Clock::new(start);
    }

    /// Builds the model from the parameters if it is not built yet; the clock
    /// goes back to startTime with it (a model is built at its first sample).
    pub(crate) fn ensure_built(&mut self) -> Result<(), ModelError> {
        if !self.built {
            self.model.initialize(&self.values)?;
            self.clock = Clock::new(self.clock.start);
            self.built = true;
            self.outputs_stale = true;
        }
        Ok(())
    }

    /// fmi2DoStep(`t`, `h`) on the built model: [`run_step`].
    #[inline]
    pub(crate) fn step(&mut self, t: f64, h: f64) -> Result<(), ModelError> {
        self.ensure_built()?;
        // Whatever happens, outputs are computed afresh from the state.
        self.outputs_stale = true;
        run_step(
            &mut self.model,
            &self.values,
            &mut self.clock,
            self.stop_time,
            t,
            h,
        )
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
            clock: self.clock,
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
        let Clock { start, time, .. } = snapshot.clock;
        if !(start.is_finite() && time.is_finite()) {
            return Err(ModelError(format!(
                "the FMU state's time is not finite (startTime {start}, time {time})"
            )));
        }
        let mut model = M::new();
        if snapshot.built {
            model.initialize(&snapshot.values)?;
        }
        model.restore(&snapshot.values, &snapshot.model)?;
        self.model = model;
        self.values = snapshot.values.clone();
        self.state = snapshot.state;
        self.clock = snapshot.clock;
        self.built = snapshot.built;
        self.outputs_stale = true;
        Ok(())
    }
}

/// fmi2DoStep(`t`, `h`) of a built `model`: the times checked against `clock`
/// and `stop` ([`Clock::check`]), then one step of a variable-step model, or the
/// n samples of a step of n periods with the inputs of `values` held. If sample
/// i > 0 fails, the model is rolled back to the state before the step (and if
/// even that fails, the error says so: the model's state is then lost, the
/// instance goes to state Error, and fmi2Reset or fmi2SetFMUstate bring it
/// back). The clock moves only when the whole step succeeded.
#[inline]
pub(crate) fn run_step<M: Model>(
    model: &mut M,
    values: &Values,
    clock: &mut Clock,
    stop: Option<f64>,
    t: f64,
    h: f64,
) -> Result<(), ModelError> {
    let step = clock.check(t, h, model.sample_period(), stop)?;
    match step {
        Step::Variable { h, .. } => model.do_step(values, h)?,
        Step::Samples { n: 1, period } => model.do_step(values, period)?,
        Step::Samples { n, period } => {
            let before = model.save();
            for i in 0..n {
                if let Err(ModelError(why)) = model.do_step(values, period) {
                    if i == 0 {
                        return Err(ModelError(why));
                    }
                    let sample = i + 1;
                    return Err(ModelError(match model.restore(values, &before) {
                        Ok(()) => format!(
                            "{why} (at sample {sample} of the {n} of this step, which is undone: the \
                             FMU is at t = {} s as before it)",
                            clock.time
                        ),
                        Err(ModelError(undo)) => format!(
                            "{why} (at sample {sample} of the {n} of this step), and undoing the step \
                             failed: {undo}; the model's state is lost (fmi2Reset or fmi2SetFMUstate \
                             bring the instance back)"
                        ),
                    }));
                }
            }
        }
    }
    clock.advance(step);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use modeldesc::{Capabilities, DefaultExperiment};

    /// A model that counts its samples, and fails where it is told to.
    struct Counter {
        samples: u64,
        period: Option<f64>,
        fail_at: Option<u64>,
        restore_fails: bool,
        steps: Vec<f64>,
    }

    impl Model for Counter {
        type State = u64;
        const STATE_VERSION: u32 = 1;

        fn description() -> ModelDescription {
            ModelDescription {
                model_name: "counter",
                model_identifier: "counter",
                description: "",
                units: vec![],
                log_categories: vec![],
                default_experiment: DefaultExperiment {
                    start_time: 0.0,
                    stop_time: 1.0,
                    step_size: 1e-3,
                },
                capabilities: Capabilities {
                    can_get_and_set_fmu_state: true,
                    can_serialize_fmu_state: true,
                    can_handle_variable_communication_step_size: true,
                },
                variables: vec![],
                documentation: String::new(),
            }
        }

        fn new() -> Self {
            Self {
                samples: 0,
                period: Some(1e-3),
                fail_at: None,
                restore_fails: false,
                steps: Vec::new(),
            }
        }

        fn initialize(&mut self, _: &Values) -> Result<(), ModelError> {
            Ok(())
        }

        fn sample_period(&self) -> Option<f64> {
            self.period
        }

        fn calculate_outputs(&mut self, _: &mut Values) -> Result<(), Unavailable> {
            Ok(())
        }

        fn do_step(&mut self, _: &Values, h: f64) -> Result<(), ModelError> {
            if self.fail_at == Some(self.samples) {
                return Err(ModelError(format!("sample {} fails", self.samples)));
            }
            self.steps.push(h);
            self.samples += 1;
            Ok(())
        }

        fn save(&self) -> u64 {
            self.samples
        }

        fn restore(&mut self, _: &Values, state: &u64) -> Result<(), ModelError> {
            if self.restore_fails {
                return Err(ModelError("the counter cannot go back".into()));
            }
            self.samples = *state;
            Ok(())
        }
    }

    fn none() -> Values {
        Values::start(&Counter::description())
    }

    #[test]
    fn a_step_of_n_periods_runs_n_samples_and_moves_the_clock() {
        let (mut m, mut clock) = (Counter::new(), Clock::new(1.0));
        run_step(&mut m, &none(), &mut clock, None, 1.0, 5e-3).unwrap();
        assert_eq!(m.steps, vec![1e-3; 5]);
        assert_eq!((clock.samples, clock.time), (5, 1.0 + 5.0 * 1e-3));
        let t = clock.time;
        run_step(&mut m, &none(), &mut clock, None, t, 1e-3).unwrap();
        assert_eq!((m.samples, clock.samples), (6, 6));
    }

    #[test]
    fn a_refused_time_never_reaches_the_model() {
        let (mut m, mut clock) = (Counter::new(), Clock::new(0.0));
        for (t, h) in [
            (0.0, 0.5e-3),
            (0.5e-3, 1e-3),
            (0.0, 1e9),
            (0.0, -1e-3),
            (f64::NAN, 1e-3),
        ] {
            assert!(run_step(&mut m, &none(), &mut clock, None, t, h).is_err());
        }
        assert!(run_step(&mut m, &none(), &mut clock, Some(2e-3), 0.0, 3e-3).is_err());
        assert!(m.steps.is_empty());
        assert_eq!(clock, Clock::new(0.0));
    }

    #[test]
    fn a_failing_sample_undoes_the_whole_step() {
        let (mut m, mut clock) = (Counter::new(), Clock::new(0.0));
        run_step(&mut m, &none(), &mut clock, None, 0.0, 2e-3).unwrap();
        m.fail_at = Some(4);
        let saved = clock;
        let err = run_step(&mut m, &none(), &mut clock, None, 2e-3, 5e-3).unwrap_err();
        assert!(
            err.0
                .starts_with("sample 4 fails (at sample 3 of the 5 of this step, which is undone"),
            "{}",
            err.0
        );
        assert_eq!((m.samples, clock), (2, saved));
        // The first sample failing: the model's own error, nothing to undo.
        m.fail_at = Some(2);
        let err = run_step(&mut m, &none(), &mut clock, None, 2e-3, 5e-3).unwrap_err();
        assert_eq!(err.0, "sample 2 fails");
        assert_eq!((m.samples, clock), (2, saved));
    }

    #[test]
    fn a_failing_rollback_is_an_error_not_a_panic() {
        let (mut m, mut clock) = (Counter::new(), Clock::new(0.0));
        m.fail_at = Some(3);
        m.restore_fails = true;
        let err = run_step(&mut m, &none(), &mut clock, None, 0.0, 5e-3).unwrap_err();
        assert!(
            err.0
                .contains("undoing the step failed: the counter cannot go back"),
            "{}",
            err.0
        );
        assert_eq!(clock, Clock::new(0.0));
    }

    #[test]
    fn a_variable_step_model_takes_the_step_whole() {
        let (mut m, mut clock) = (Counter::new(), Clock::new(0.0));
        m.period = None;
        run_step(&mut m, &none(), &mut clock, None, 0.0, 0.123).unwrap();
        run_step(&mut m, &none(), &mut clock, Some(1.0), 0.123, 0.5e-3).unwrap();
        assert_eq!(m.steps, vec![0.123, 0.5e-3]);
        assert_eq!((clock.samples, clock.time), (0, 0.123 + 0.5e-3));
    }
}
