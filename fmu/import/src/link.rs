//! A controller FMU as the plant's [`ControllerLink`] (feature `lockstep`): the
//! lockstep of the controller FMU's documented semantics, one sample per exchange
//! (set θ, get the outputs, step), with its parameters set from an experiment's
//! `[controller]` and `[trajectory]` by the names of `adrc::interface`.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use adrc::interface::{self, Setup, Value, MEASUREMENTS, OUTPUTS, OUTPUT_COUNT};
use adrc::{Measurement, Sample};
use lockstep::{ControllerLink, ExperimentConfig, LinkError};

use crate::instance::Instance;
use crate::load::Fmu;

/// A controller FMU with the variables of `adrc::interface` (those of
/// `PendubotADRC`), initialised and driven in lockstep at one sample per call.
#[derive(Debug)]
pub struct ControllerFmu {
    instance: Instance,
    inputs: [u32; 2],
    outputs: [u32; OUTPUT_COUNT],
    sample_time: f64,
    next: u64,
    path: PathBuf,
}

fn missing(name: &str) -> LinkError {
    format!("the FMU has no Real variable `{name}`").into()
}

impl ControllerFmu {
    /// Loads the .fmu (or unpacked FMU directory) at `path` and makes it the
    /// controller of `config` (its `[controller]` and `[trajectory]` become the
    /// FMU's parameters).
    pub fn open(path: &Path, config: &ExperimentConfig) -> Result<Self, LinkError> {
        if !path.exists() {
            return Err(format!(
                "{}: no such FMU (build it with `cargo run -p fmu-package --release`, or give --fmu PATH)",
                path.display()
            )
            .into());
        }
        let fmu = Fmu::load(path)?;
        let setup = Setup {
            config: config.controller.clone(),
            schedule: config.schedule(),
        };
        let parameters = interface::parameter_values(&setup)?;
        let parameters: Vec<_> = parameters.iter().map(|(p, v)| (p.name, *v)).collect();
        let mut link = Self::new(&fmu, &parameters, config.controller.sample_time)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        link.path = path.to_owned();
        Ok(link)
    }

    /// Instantiates `fmu`, sets `parameters` (by name) and initialises it at t = 0;
    /// each [`ControllerLink::exchange`] is then one sample of `sample_time`.
    pub fn new(fmu: &Arc<Fmu>, parameters: &[(&str, Value)], sample_time: f64) -> Result<Self, LinkError> {
        let vr = |name: &str| fmu.real_vr(name).ok_or_else(|| missing(name));
        let inputs = [vr(MEASUREMENTS[0].name)?, vr(MEASUREMENTS[1].name)?];
        let mut outputs = [0; OUTPUT_COUNT];
        for (slot, signal) in outputs.iter_mut().zip(&OUTPUTS) {
            *slot = vr(signal.name)?;
        }
        let mut instance = fmu.instantiate("controller", false)?;
        instance.setup_experiment(0.0, None)?;
        instance.enter_initialization_mode()?;
        for (name, value) in parameters {
            let unknown =
                || -> LinkError { format!("the FMU has no parameter `{name}` of that type").into() };
            match *value {
                Value::Real(v) => instance.set_real(&[fmu.real_vr(name).ok_or_else(unknown)?], &[v])?,
                Value::Integer(v) => {
                    instance.set_integer(&[fmu.integer_vr(name).ok_or_else(unknown)?], &[v])?
                }
                Value::Boolean(v) => {
                    instance.set_boolean(&[fmu.boolean_vr(name).ok_or_else(unknown)?], &[v])?
                }
            }
        }
        instance.exit_initialization_mode()?;
        Ok(Self {
            instance,
            inputs,
            outputs,
            sample_time,
            next: 0,
            path: PathBuf::new(),
        })
    }

    /// The instance.
    pub fn instance(&mut self) -> &mut Instance {
        &mut self.instance
    }
}

impl ControllerLink for ControllerFmu {
    fn exchange(&mut self, k: u64, t: f64, m: Measurement) -> Result<Sample, LinkError> {
        lockstep::check_sequence(k, self.next, "the FMU")?;
        self.instance.set_real(&self.inputs, &m.to_array())?;
        let mut y = [0.0; OUTPUT_COUNT];
        self.instance.get_real(&self.outputs, &mut y)?;
        self.instance.do_step(t, self.sample_time)?;
        self.next += 1;
        Ok(Sample::from_array(y))
    }

    fn report(&self) -> Vec<(String, String)> {
        vec![("FMU".into(), self.path.display().to_string())]
    }
}
