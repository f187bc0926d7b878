//! From an interface table (`adrc::interface`) to FMU variables, and between a
//! configuration and the FMU's values: what both models derive from their tables.
//!
//! Value references are dense per type from 0, in the order variables are
//! added: a [`VariableTable`] hands them out, so a model's variable list is its
//! value-reference list.

use adrc::interface::{Kind, Parameter, Signal, Value};
use adrc::ConfigError;
use fmu_export::{ModelError, Values};
use modeldesc::{ModelDescription, Start, VarType, Variable};

/// The variables of a model, built in value-reference order.
#[derive(Debug, Default)]
pub struct VariableTable {
    variables: Vec<Variable>,
    next: [u32; 3],
}

fn slot(ty: VarType) -> usize {
    match ty {
        VarType::Real => 0,
        VarType::Integer => 1,
        VarType::Boolean => 2,
    }
}

impl VariableTable {
    /// An empty table.
    pub fn new() -> Self {
        Self::default()
    }

    fn next_vr(&mut self, ty: VarType) -> u32 {
        let vr = self.next[slot(ty)];
        self.next[slot(ty)] += 1;
        vr
    }

    /// Adds a variable made by `make` from the next value reference of type `ty`.
    pub fn push(&mut self, ty: VarType, make: impl FnOnce(u32) -> Variable) -> u32 {
        let vr = self.next_vr(ty);
        let v = make(vr);
        debug_assert_eq!(v.var_type(), ty, "{}", v.name);
        self.variables.push(v);
        vr
    }

    /// A Real input for `signal`, starting at `start`.
    pub fn input(&mut self, signal: &Signal, start: f64) -> u32 {
        self.push(VarType::Real, |vr| {
            Variable::real_input(signal.name, vr, start)
                .unit(signal.unit)
                .describe(signal.description)
        })
    }

    /// A Real output for `signal`, depending on the inputs `depends_on`.
    pub fn output(&mut self, signal: &Signal, depends_on: &[&'static str]) -> u32 {
        self.push(VarType::Real, |vr| {
            Variable::real_output(signal.name, vr, depends_on)
                .unit(signal.unit)
                .describe(signal.description)
        })
    }

    /// A parameter for each row of `table`, starting at its value in `defaults`.
    pub fn parameters<C>(&mut self, table: &[Parameter<C>], defaults: &C) {
        for p in table {
            let start = start_of((p.get)(defaults));
            let ty = start.var_type();
            self.push(ty, |vr| {
                let mut v = Variable::parameter(p.name, vr, start).describe(p.description);
                if let Some(unit) = p.unit {
                    v = v.unit(unit);
                }
                if let Some((min, max)) = p.range.bounds() {
                    v = v.bounded(min, max, p.range.describe());
                }
                v
            });
        }
    }

    /// The variables, in value-reference order.
    pub fn into_variables(self) -> Vec<Variable> {
        self.variables
    }
}

/// A parameter value as a start value.
pub fn start_of(value: Value) -> Start {
    match value {
        Value::Real(v) => Start::Real(v),
        Value::Integer(v) => Start::Integer(v),
        Value::Boolean(v) => Start::Boolean(v),
    }
}

fn var_type(kind: Kind) -> VarType {
    match kind {
        Kind::Real => VarType::Real,
        Kind::Integer => VarType::Integer,
        Kind::Boolean => VarType::Boolean,
    }
}

/// The value of parameter `p` in `values` (by its variable in `md`).
pub fn value_of<C>(md: &ModelDescription, values: &Values, p: &Parameter<C>) -> Value {
    let Some(v) = md.by_name(p.name) else {
        // Every row is a variable: the description is built from the same table.
        return match p.kind {
            Kind::Real => Value::Real(f64::NAN),
            Kind::Integer => Value::Integer(i32::MIN),
            Kind::Boolean => Value::Boolean(false),
        };
    };
    let i = v.value_reference as usize;
    match var_type(p.kind) {
        VarType::Real => Value::Real(values.real[i]),
        VarType::Integer => Value::Integer(values.integer[i]),
        VarType::Boolean => Value::Boolean(values.boolean[i]),
    }
}

/// The configuration of the parameter values in `values`; an error names the
/// variable.
pub fn config_from<C: Default>(
    table: &[Parameter<C>],
    md: &ModelDescription,
    values: &Values,
) -> Result<C, ModelError> {
    adrc::interface::from_values(table, |p| value_of(md, values, p)).map_err(|e| named(table, &e))
}

/// The FMU variable a check's error is about: the row whose key it names, or
/// the last part of the key when no row has it.
pub fn variable_for_key<'t, C>(table: &'t [Parameter<C>], key: &'t str) -> &'t str {
    adrc::interface::parameter_for_key(table, key)
        .map(|p| p.name)
        .unwrap_or_else(|| key.rsplit('.').next().unwrap_or(key))
}

/// A configuration error as the FMU reports it: naming the variable.
pub fn named<C>(table: &[Parameter<C>], e: &ConfigError) -> ModelError {
    ModelError(format!(
        "parameter `{}` {} (got {})",
        variable_for_key(table, &e.key),
        e.message,
        e.value
    ))
}

/// The parameter values of `config` by variable name, as a master sets them.
pub fn parameters_of<C>(table: &[Parameter<C>], config: &C) -> Vec<(&'static str, Value)> {
    table.iter().map(|p| (p.name, (p.get)(config))).collect()
}
