//! The variable table and the rest of a model description.

use std::fmt::Write as _;

/// The FMI 2.0 base type of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum VarType {
    /// `<Real>`.
    Real,
    /// `<Integer>`.
    Integer,
    /// `<Boolean>`.
    Boolean,
}

impl VarType {
    /// The element name in modelDescription.xml.
    pub fn element(self) -> &'static str {
        match self {
            VarType::Real => "Real",
            VarType::Integer => "Integer",
            VarType::Boolean => "Boolean",
        }
    }
}

/// FMI 2.0 causality.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    /// Set before initialisation; a fixed or tunable value.
    Parameter,
    /// Computed from parameters.
    CalculatedParameter,
    /// Set by the master at communication points.
    Input,
    /// Computed by the FMU.
    Output,
    /// Internal.
    Local,
}

impl Causality {
    /// The attribute value.
    pub fn as_str(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::CalculatedParameter => "calculatedParameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Local => "local",
        }
    }
}

/// FMI 2.0 variability.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variability {
    /// Never changes.
    Constant,
    /// Fixed after initialisation.
    Fixed,
    /// Changes only at event instants by the master.
    Tunable,
    /// Changes only at discrete instants.
    Discrete,
    /// May change at any time.
    Continuous,
}

impl Variability {
    /// The attribute value.
    pub fn as_str(self) -> &'static str {
        match self {
            Variability::Constant => "constant",
            Variability::Fixed => "fixed",
            Variability::Tunable => "tunable",
            Variability::Discrete => "discrete",
            Variability::Continuous => "continuous",
        }
    }
}

/// FMI 2.0 `initial`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Initial {
    /// Initialised with the start value.
    Exact,
    /// Start value is a guess.
    Approx,
    /// Computed by the FMU; no start value.
    Calculated,
}

impl Initial {
    /// The attribute value.
    pub fn as_str(self) -> &'static str {
        match self {
            Initial::Exact => "exact",
            Initial::Approx => "approx",
            Initial::Calculated => "calculated",
        }
    }
}

/// A start value; its kind fixes the variable's [`VarType`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Start {
    /// A Real start value.
    Real(f64),
    /// An Integer start value.
    Integer(i32),
    /// A Boolean start value.
    Boolean(bool),
    /// A Real without start value (initial = calculated).
    RealCalculated,
}

impl Start {
    /// The base type.
    pub fn var_type(self) -> VarType {
        match self {
            Start::Real(_) | Start::RealCalculated => VarType::Real,
            Start::Integer(_) => VarType::Integer,
            Start::Boolean(_) => VarType::Boolean,
        }
    }

    /// The start attribute's text, if there is one. Reals are written in Rust's
    /// shortest round-trip form, so they read back to the same bits.
    pub fn attribute(self) -> Option<String> {
        match self {
            Start::Real(v) => Some(format_real(v)),
            Start::Integer(v) => Some(v.to_string()),
            Start::Boolean(v) => Some(v.to_string()),
            Start::RealCalculated => None,
        }
    }
}

/// A Real in a form that reads back to the same bits (and that xs:double accepts).
pub fn format_real(v: f64) -> String {
    if v.is_finite() {
        let s = format!("{v:?}");
        s
    } else if v.is_nan() {
        "NaN".into()
    } else if v > 0.0 {
        "INF".into()
    } else {
        "-INF".into()
    }
}

/// One row of the variable table.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    /// The FMU's public name.
    pub name: &'static str,
    /// Value reference, unique among the variables of the same [`VarType`].
    pub value_reference: u32,
    /// Causality.
    pub causality: Causality,
    /// Variability.
    pub variability: Variability,
    /// `initial`; `None` leaves the attribute out (its default applies).
    pub initial: Option<Initial>,
    /// Start value, and with it the base type.
    pub start: Start,
    /// Unit name (one of the description's [`Unit`]s).
    pub unit: Option<&'static str>,
    /// One line for the XML and the documentation.
    pub description: String,
    /// For outputs: the inputs (by name) it depends on directly (direct
    /// feedthrough). Empty: it depends on no input.
    pub depends_on: Vec<&'static str>,
    /// The declared range, if any: FMI's `min` and `max` (Real and Integer).
    pub bounds: Option<Bounds>,
}

/// A variable's declared range.
#[derive(Debug, Clone, PartialEq)]
pub struct Bounds {
    /// The XML's `min` (inclusive in FMI).
    pub min: f64,
    /// The XML's `max`.
    pub max: f64,
    /// The range in words for the documentation (e.g. `in (0, 100]`, where the
    /// model refuses the bound itself).
    pub text: String,
}

impl Variable {
    fn new(
        name: &'static str,
        vr: u32,
        causality: Causality,
        variability: Variability,
        start: Start,
    ) -> Self {
        Self {
            name,
            value_reference: vr,
            causality,
            variability,
            initial: None,
            start,
            unit: None,
            description: String::new(),
            depends_on: Vec::new(),
            bounds: None,
        }
    }

    /// A continuous Real input with its start value.
    pub fn real_input(name: &'static str, vr: u32, start: f64) -> Self {
        Self::new(
            name,
            vr,
            Causality::Input,
            Variability::Continuous,
            Start::Real(start),
        )
    }

    /// A continuous Real output, computed by the FMU (initial = calculated), that
    /// depends directly on the inputs `depends_on`.
    pub fn real_output(name: &'static str, vr: u32, depends_on: &[&'static str]) -> Self {
        let mut v = Self::new(
            name,
            vr,
            Causality::Output,
            Variability::Continuous,
            Start::RealCalculated,
        );
        v.initial = Some(Initial::Calculated);
        v.depends_on = depends_on.to_vec();
        v
    }

    /// A fixed parameter (set before initialisation, exact start value).
    pub fn parameter(name: &'static str, vr: u32, start: Start) -> Self {
        let mut v = Self::new(name, vr, Causality::Parameter, Variability::Fixed, start);
        v.initial = Some(Initial::Exact);
        v
    }

    /// The same variable with a unit.
    pub fn unit(mut self, unit: &'static str) -> Self {
        self.unit = Some(unit);
        self
    }

    /// The same variable with a description.
    /// With a declared range: `min` and `max` in the XML, `text` in the
    /// documentation.
    pub fn bounded(mut self, min: f64, max: f64, text: impl Into<String>) -> Self {
        self.bounds = Some(Bounds {
            min,
            max,
            text: text.into(),
        });
        self
    }

    /// With a description.
    pub fn describe(mut self, description: impl Into<String>) -> Self {
        self.description = description.into();
        self
    }

    /// The base type.
    pub fn var_type(&self) -> VarType {
        self.start.var_type()
    }
}

/// A unit with its SI base-unit exponents.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Unit {
    /// Name used by variables' `unit` attribute.
    pub name: &'static str,
    /// Exponents of kg, m, s, A, K, mol, cd, rad (0 entries are left out).
    pub base: [i32; 8],
}

impl Unit {
    /// The names of the `<BaseUnit>` attributes, in [`Unit::base`] order.
    pub const BASE_NAMES: [&'static str; 8] = ["kg", "m", "s", "A", "K", "mol", "cd", "rad"];
}

/// A log category the FMU can be asked to log with fmi2SetDebugLogging.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LogCategory {
    /// Name.
    pub name: &'static str,
    /// What is logged under it.
    pub description: &'static str,
}

/// `<DefaultExperiment>`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DefaultExperiment {
    /// startTime (s).
    pub start_time: f64,
    /// stopTime (s).
    pub stop_time: f64,
    /// stepSize (s).
    pub step_size: f64,
}

/// The Co-Simulation capability flags written into the XML.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Capabilities {
    /// canGetAndSetFMUstate.
    pub can_get_and_set_fmu_state: bool,
    /// canSerializeFMUstate.
    pub can_serialize_fmu_state: bool,
    /// canHandleVariableCommunicationStepSize.
    pub can_handle_variable_communication_step_size: bool,
}

/// A variable table that FMI 2.0 does not allow (what [`ModelDescription::check`]
/// finds).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DescriptionError {
    /// Two variables have the same name.
    #[error("variable name `{0}` is declared twice")]
    DuplicateName(&'static str),
    /// Two variables of one type have the same value reference.
    #[error("`{first}` and `{second}` share the {var_type} value reference {value_reference}")]
    SharedValueReference {
        /// The one declared first.
        first: &'static str,
        /// The other.
        second: &'static str,
        /// Their type's element name (`Real`, ...).
        var_type: &'static str,
        /// The value reference.
        value_reference: u32,
    },
    /// A variable's unit is not among the unit definitions.
    #[error("`{variable}` uses the undeclared unit `{unit}`")]
    UndeclaredUnit {
        /// The variable.
        variable: &'static str,
        /// Its unit.
        unit: &'static str,
    },
    /// An output depends on something that is not an input.
    #[error("`{variable}` depends on `{dependency}`, which is not an input")]
    DependencyNotAnInput {
        /// The output.
        variable: &'static str,
        /// What it names.
        dependency: &'static str,
    },
    /// A start value is missing, or given where initial is calculated.
    #[error("`{0}`: a start value is required unless initial is calculated")]
    StartValue(&'static str),
    /// An output is not `initial = calculated`.
    #[error("output `{0}` must be initial = calculated")]
    OutputNotCalculated(&'static str),
}

/// Everything modelDescription.xml and the documentation are made of.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelDescription {
    /// modelName.
    pub model_name: &'static str,
    /// modelIdentifier: the shared library's file name without extension.
    pub model_identifier: &'static str,
    /// One line.
    pub description: &'static str,
    /// The units used by the variables.
    pub units: Vec<Unit>,
    /// Log categories.
    pub log_categories: Vec<LogCategory>,
    /// The default experiment.
    pub default_experiment: DefaultExperiment,
    /// Capability flags.
    pub capabilities: Capabilities,
    /// The variable table, in XML order.
    pub variables: Vec<Variable>,
    /// HTML fragment for the documentation (the model's semantics).
    pub documentation: String,
}

impl ModelDescription {
    /// The variable of type `ty` with value reference `vr`.
    pub fn variable(&self, ty: VarType, vr: u32) -> Option<&Variable> {
        self.variables
            .iter()
            .find(|v| v.var_type() == ty && v.value_reference == vr)
    }

    /// The variable named `name`.
    pub fn by_name(&self, name: &str) -> Option<&Variable> {
        self.variables.iter().find(|v| v.name == name)
    }

    /// 1-based index of `name` in the ModelVariables list.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.variables.iter().position(|v| v.name == name).map(|i| i + 1)
    }

    /// Checks what no schema checks: value references unique per type, names
    /// unique, units declared, dependencies naming inputs, start values where
    /// FMI 2.0 requires or forbids them.
    pub fn check(&self) -> Result<(), DescriptionError> {
        use DescriptionError as E;
        for (i, a) in self.variables.iter().enumerate() {
            for b in &self.variables[..i] {
                if a.name == b.name {
                    return Err(E::DuplicateName(a.name));
                }
                if a.var_type() == b.var_type() && a.value_reference == b.value_reference {
                    return Err(E::SharedValueReference {
                        first: b.name,
                        second: a.name,
                        var_type: a.var_type().element(),
                        value_reference: a.value_reference,
                    });
                }
            }
            if let Some(unit) = a.unit {
                if !self.units.iter().any(|u| u.name == unit) {
                    return Err(E::UndeclaredUnit {
                        variable: a.name,
                        unit,
                    });
                }
            }
            for dep in &a.depends_on {
                match self.by_name(dep) {
                    Some(d) if d.causality == Causality::Input => {}
                    _ => {
                        return Err(E::DependencyNotAnInput {
                            variable: a.name,
                            dependency: dep,
                        })
                    }
                }
            }
            let calculated = a.initial == Some(Initial::Calculated);
            if calculated != matches!(a.start, Start::RealCalculated) {
                return Err(E::StartValue(a.name));
            }
            if a.causality == Causality::Output && !calculated {
                return Err(E::OutputNotCalculated(a.name));
            }
        }
        Ok(())
    }

    /// The GUID: a 128-bit FNV-1a hash of the interface (names, types, value
    /// references, causality, variability, start values), written as
    /// `{xxxxxxxx-xxxx-xxxx-xxxx-xxxxxxxxxxxx}`. Any change to the table changes it.
    pub fn guid(&self) -> String {
        let mut text = format!("{}|{}|", self.model_name, self.model_identifier);
        for v in &self.variables {
            let _ = write!(
                text,
                "{}:{}:{}:{}:{}:{:?};",
                v.name,
                v.var_type().element(),
                v.value_reference,
                v.causality.as_str(),
                v.variability.as_str(),
                v.start
            );
        }
        let h = fnv1a_128(text.as_bytes());
        let hex = format!("{h:032x}");
        format!(
            "{{{}-{}-{}-{}-{}}}",
            &hex[0..8],
            &hex[8..12],
            &hex[12..16],
            &hex[16..20],
            &hex[20..32]
        )
    }
}

fn fnv1a_128(bytes: &[u8]) -> u128 {
    const OFFSET: u128 = 0x6c62272e07bb014262b821756295c58d;
    const PRIME: u128 = 0x0000000001000000000000000000013B;
    bytes
        .iter()
        .fold(OFFSET, |h, b| (h ^ u128::from(*b)).wrapping_mul(PRIME))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reals_round_trip_to_the_bit() {
        for v in [0.1, std::f64::consts::FRAC_PI_2, 1e-300, -3.25e17, 0.0] {
            assert_eq!(format_real(v).parse::<f64>().unwrap().to_bits(), v.to_bits());
        }
    }

    #[test]
    fn duplicate_value_references_are_found() {
        let md = ModelDescription {
            model_name: "m",
            model_identifier: "m",
            description: "",
            units: vec![],
            log_categories: vec![],
            default_experiment: DefaultExperiment {
                start_time: 0.0,
                stop_time: 1.0,
                step_size: 0.1,
            },
            capabilities: Capabilities {
                can_get_and_set_fmu_state: true,
                can_serialize_fmu_state: true,
                can_handle_variable_communication_step_size: true,
            },
            variables: vec![
                Variable::real_input("a", 0, 0.0),
                Variable::real_output("b", 0, &["a"]),
                Variable::parameter("c", 0, Start::Integer(1)),
            ],
            documentation: String::new(),
        };
        let err = md.check().unwrap_err().to_string();
        assert!(
            err.contains("`a` and `b` share the Real value reference 0"),
            "{err}"
        );
        let mut ok = md.clone();
        ok.variables[1].value_reference = 1;
        assert_eq!(ok.check(), Ok(()));
        let mut bad_dep = ok.clone();
        bad_dep.variables[1].depends_on = vec!["c"];
        assert!(bad_dep.check().is_err());
        assert_ne!(ok.guid(), md.guid());
    }
}
