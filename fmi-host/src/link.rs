//! A controller FMU as the plant's [`ControllerLink`]: the lockstep of the
//! controller FMU's documented semantics, one sample per exchange (set θ, get τ,
//! step).

use std::sync::Arc;

use adrc::{Measurement, Sample};
use modeldesc::Start;
use plant::{ControllerLink, LinkError};

use crate::instance::Instance;
use crate::load::Fmu;

/// The variables the link uses, by name (those of `PendubotADRC`; any FMU with
/// the same names works).
const INPUTS: [&str; 2] = ["theta1", "theta2"];
const OUTPUTS: [&str; 5] = [
    "tau1",
    "flat_output",
    "flat_reference",
    "tracking_error",
    "disturbance_estimate",
];

/// A controller FMU, initialised and driven in lockstep at one sample per call.
#[derive(Debug)]
pub struct ControllerFmu {
    instance: Instance,
    inputs: [u32; 2],
    outputs: [u32; 5],
    sample_time: f64,
    next: u64,
}

fn missing(name: &str) -> LinkError {
    format!("the FMU has no Real variable `{name}`").into()
}

impl ControllerFmu {
    /// Instantiates `fmu`, sets `parameters` (by name) and initialises it at t = 0;
    /// each [`ControllerLink::exchange`] is then one sample of `sample_time`.
    pub fn new(fmu: &Arc<Fmu>, parameters: &[(&str, Start)], sample_time: f64) -> Result<Self, LinkError> {
        let resolve = |names: &[&str]| -> Result<Vec<u32>, LinkError> {
            names
                .iter()
                .map(|n| fmu.real_vr(n).ok_or_else(|| missing(n)))
                .collect()
        };
        let inputs: [u32; 2] = resolve(&INPUTS)?.try_into().expect("2 names");
        let outputs: [u32; 5] = resolve(&OUTPUTS)?.try_into().expect("5 names");
        let mut instance = fmu.instantiate("controller", false)?;
        instance.setup_experiment(0.0, None)?;
        instance.enter_initialization_mode()?;
        for (name, value) in parameters {
            let unknown =
                || -> LinkError { format!("the FMU has no parameter `{name}` of that type").into() };
            match *value {
                Start::Real(v) => instance.set_real(&[fmu.real_vr(name).ok_or_else(unknown)?], &[v])?,
                Start::Integer(v) => {
                    instance.set_integer(&[fmu.integer_vr(name).ok_or_else(unknown)?], &[v])?
                }
                Start::Boolean(v) => {
                    instance.set_boolean(&[fmu.boolean_vr(name).ok_or_else(unknown)?], &[v])?
                }
                Start::RealCalculated => return Err(unknown()),
            }
        }
        instance.exit_initialization_mode()?;
        Ok(Self {
            instance,
            inputs,
            outputs,
            sample_time,
            next: 0,
        })
    }

    /// The instance.
    pub fn instance(&mut self) -> &mut Instance {
        &mut self.instance
    }
}

impl ControllerLink for ControllerFmu {
    fn exchange(&mut self, k: u64, t: f64, m: Measurement) -> Result<Sample, LinkError> {
        if k != self.next {
            return Err(format!("sample {k} out of sequence: the FMU is at {}", self.next).into());
        }
        self.instance.set_real(&self.inputs, &[m.theta1, m.theta2])?;
        let mut y = [0.0; 5];
        self.instance.get_real(&self.outputs, &mut y)?;
        self.instance.do_step(t, self.sample_time)?;
        self.next += 1;
        Ok(Sample {
            tau1: y[0],
            flat_output: y[1],
            flat_reference: y[2],
            tracking_error: y[3],
            disturbance_estimate: y[4],
        })
    }
}
