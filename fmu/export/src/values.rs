//! The variable values of an instance, indexed by value reference, and the rules
//! of who may set what when (from the table's causality and variability).

use modeldesc::{Causality, ModelDescription, Start, VarType, Variability};
use serde::{Deserialize, Serialize};

use crate::state::FmuState;

/// The values of every Real, Integer and Boolean variable, indexed by value
/// reference (value references are dense per type from 0).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Values {
    /// Reals.
    pub real: Vec<f64>,
    /// Integers.
    pub integer: Vec<i32>,
    /// Booleans.
    pub boolean: Vec<bool>,
}

impl Values {
    /// The start values of the table (outputs start at 0 until computed).
    pub fn start(md: &ModelDescription) -> Self {
        let count = |ty| {
            md.variables
                .iter()
                .filter(|v| v.var_type() == ty)
                .map(|v| v.value_reference as usize + 1)
                .max()
                .unwrap_or(0)
        };
        let mut values = Self {
            real: vec![0.0; count(VarType::Real)],
            integer: vec![0; count(VarType::Integer)],
            boolean: vec![false; count(VarType::Boolean)],
        };
        for v in &md.variables {
            let i = v.value_reference as usize;
            match v.start {
                Start::Real(x) => values.real[i] = x,
                Start::Integer(x) => values.integer[i] = x,
                Start::Boolean(x) => values.boolean[i] = x,
                Start::RealCalculated => {}
            }
        }
        values
    }

    /// Whether these values have the shape of `md`'s table.
    pub fn fits(&self, md: &ModelDescription) -> bool {
        let s = Self::start(md);
        s.real.len() == self.real.len()
            && s.integer.len() == self.integer.len()
            && s.boolean.len() == self.boolean.len()
    }
}

/// What the plumbing needs to know of one variable, by type and value reference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Access {
    /// Index into the description's variables.
    pub index: usize,
    /// Causality.
    pub causality: Causality,
    /// Variability.
    pub variability: Variability,
}

/// Per type, per value reference: the variable's [`Access`].
#[derive(Debug, Clone)]
pub struct AccessTable {
    real: Vec<Option<Access>>,
    integer: Vec<Option<Access>>,
    boolean: Vec<Option<Access>>,
}

impl AccessTable {
    /// From the table.
    pub fn new(md: &ModelDescription) -> Self {
        let mut t = Self {
            real: Vec::new(),
            integer: Vec::new(),
            boolean: Vec::new(),
        };
        for (index, v) in md.variables.iter().enumerate() {
            let list = match v.var_type() {
                VarType::Real => &mut t.real,
                VarType::Integer => &mut t.integer,
                VarType::Boolean => &mut t.boolean,
            };
            let i = v.value_reference as usize;
            if list.len() <= i {
                list.resize(i + 1, None);
            }
            list[i] = Some(Access {
                index,
                causality: v.causality,
                variability: v.variability,
            });
        }
        t
    }

    /// The variable of type `ty` with value reference `vr`.
    #[inline]
    pub fn get(&self, ty: VarType, vr: u32) -> Option<Access> {
        let list = match ty {
            VarType::Real => &self.real,
            VarType::Integer => &self.integer,
            VarType::Boolean => &self.boolean,
        };
        list.get(vr as usize).copied().flatten()
    }
}

impl Access {
    /// Why the master may not set this variable in `state`, if it may not.
    /// FMI 2.0: before fmi2ExitInitializationMode inputs and parameters (and
    /// variables with a start value); in step mode only inputs and tunable
    /// parameters; outputs never.
    #[inline]
    pub fn refuse_set(&self, state: FmuState) -> Option<&'static str> {
        match (self.causality, state) {
            (Causality::Input, _) => None,
            (Causality::Output | Causality::CalculatedParameter | Causality::Local, _) => {
                Some("is computed by the FMU and cannot be set")
            }
            (Causality::Parameter, FmuState::Instantiated | FmuState::InitializationMode) => None,
            (Causality::Parameter, _) if self.variability == Variability::Tunable => None,
            (Causality::Parameter, _) => {
                Some("is a fixed parameter: it can only be set before fmi2ExitInitializationMode")
            }
        }
    }

    /// Whether reading it needs the outputs to be up to date.
    #[inline]
    pub fn is_computed(&self) -> bool {
        matches!(self.causality, Causality::Output | Causality::Local)
    }
}
