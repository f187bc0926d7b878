//! The controller's interface, declared once, as data.
//!
//! Every face of the controller (in process, the FMU, the lockstep service, the
//! `--config` file, trace.csv, the documentation) is derived from the tables of
//! this module or checked against them by a test:
//!
//! - [`MEASUREMENTS`] and [`OUTPUTS`]: the two measured angles the controller
//!   takes and the five signals it gives at each sample, with the field of
//!   [`Measurement`] and [`Sample`] each one is (both structs are generated from the
//!   same list, [`signals!`](crate::signals));
//! - [`PARAMETERS`]: every parameter of the controller and its schedule, with its
//!   configuration key, its FMU variable name, its type, unit, declared range and
//!   description, and how it is read from and written into a [`Setup`].
//!
//! The types here ([`Parameter`], [`Signal`], [`Range`], [`Value`]) are generic:
//! the plant declares its own table with them.
//!
//! Nothing here knows of FMI or of a transport: a variable name is a name, and
//! the FMU crates turn these rows into model variables and value references.

use crate::controller::{ControllerConfig, Discretisation, Variant};
use crate::trajectory::{Schedule, Segment};
use crate::ConfigError;

/// A value of a parameter: the three scalar types parameters have.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    /// A real number.
    Real(f64),
    /// An integer.
    Integer(i32),
    /// A flag.
    Boolean(bool),
}

/// The scalar type of a parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// [`Value::Real`].
    Real,
    /// [`Value::Integer`].
    Integer,
    /// [`Value::Boolean`].
    Boolean,
}

impl Value {
    /// The value's type.
    pub fn kind(self) -> Kind {
        match self {
            Value::Real(_) => Kind::Real,
            Value::Integer(_) => Kind::Integer,
            Value::Boolean(_) => Kind::Boolean,
        }
    }

    /// The real number, if it is one.
    pub fn real(self) -> Option<f64> {
        match self {
            Value::Real(v) => Some(v),
            _ => None,
        }
    }

    /// The integer, if it is one.
    pub fn integer(self) -> Option<i32> {
        match self {
            Value::Integer(v) => Some(v),
            _ => None,
        }
    }

    /// The flag, if it is one.
    pub fn boolean(self) -> Option<bool> {
        match self {
            Value::Boolean(v) => Some(v),
            _ => None,
        }
    }

    /// As a number (a flag is 0 or 1), for messages.
    pub fn as_f64(self) -> f64 {
        match self {
            Value::Real(v) => v,
            Value::Integer(v) => v as f64,
            Value::Boolean(v) => v as u8 as f64,
        }
    }
}

/// The declared range of a parameter: what the configuration checks accept, what
/// the FMU declares as `min`/`max` and what the documentation lists. Every range
/// is bounded: physical values within what a Pendubot can have, numerical ones
/// within what the controller can compute in floating point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Range {
    /// A finite real from `min` (excluded when `open_min`) to `max` (included).
    Real {
        /// The lower bound.
        min: f64,
        /// Whether `min` itself is refused (a value that must be positive).
        open_min: bool,
        /// The upper bound, included.
        max: f64,
    },
    /// An integer from `min` to `max`, both included.
    Integers {
        /// The smallest accepted.
        min: i32,
        /// The largest accepted.
        max: i32,
    },
    /// false or true.
    Flag,
}

impl Range {
    /// A real in (0, `max`].
    pub const fn positive(max: f64) -> Self {
        Range::Real {
            min: 0.0,
            open_min: true,
            max,
        }
    }

    /// A real in (`min`, `max`].
    pub const fn above(min: f64, max: f64) -> Self {
        Range::Real {
            min,
            open_min: true,
            max,
        }
    }

    /// A real in [`min`, `max`].
    pub const fn closed(min: f64, max: f64) -> Self {
        Range::Real {
            min,
            open_min: false,
            max,
        }
    }

    /// Whether the real `v` lies in the range (false for a range of another type).
    pub fn contains_real(self, v: f64) -> bool {
        match self {
            Range::Real { min, open_min, max } => {
                v.is_finite() && v <= max && if open_min { v > min } else { v >= min }
            }
            _ => false,
        }
    }

    /// Whether `value` lies in the range (and is of its type).
    pub fn contains(self, value: Value) -> bool {
        match (self, value) {
            (Range::Real { .. }, Value::Real(v)) => self.contains_real(v),
            (Range::Integers { min, max }, Value::Integer(v)) => (min..=max).contains(&v),
            (Range::Flag, Value::Boolean(_)) => true,
            _ => false,
        }
    }

    /// The bounds as FMI's inclusive `min` and `max` attributes.
    pub fn bounds(self) -> Option<(f64, f64)> {
        match self {
            Range::Real { min, max, .. } => Some((min, max)),
            Range::Integers { min, max } => Some((min as f64, max as f64)),
            Range::Flag => None,
        }
    }

    /// Values just outside the range (and of no value of its type, the
    /// non-finite ones), which every check of the parameter must refuse; for tests
    /// and fuzzing.
    pub fn violations(self) -> Vec<Value> {
        match self {
            Range::Real { min, open_min, max } => {
                let below = if open_min {
                    min
                } else {
                    min - min.abs().max(1.0) * 1e-9
                };
                [
                    below,
                    min - 1.0,
                    max + max.abs().max(1.0) * 1e-9,
                    2.0 * max + 1.0,
                    1e308,
                    -1e308,
                ]
                .into_iter()
                .chain([f64::NAN, f64::INFINITY, f64::NEG_INFINITY])
                .map(Value::Real)
                .collect()
            }
            Range::Integers { min, max } => [
                min.checked_sub(1),
                max.checked_add(1),
                Some(i32::MIN),
                Some(i32::MAX),
            ]
            .into_iter()
            .flatten()
            .filter(|v| !(min..=max).contains(v))
            .map(Value::Integer)
            .collect(),
            Range::Flag => vec![],
        }
    }

    /// The range in words, for messages and the documentation tables (e.g.
    /// `in (0, 100]`, `from 1 to 14`).
    pub fn describe(self) -> String {
        match self {
            Range::Real { min, open_min, max } => {
                format!("in {}{min}, {max}]", if open_min { "(" } else { "[" })
            }
            Range::Integers { min, max } => format!("from {min} to {max}"),
            Range::Flag => "false or true".into(),
        }
    }

    /// Checks `value` of the parameter `key`; the error says what the range is.
    pub fn check(self, key: &str, value: Value) -> Result<(), ConfigError> {
        if self.contains(value) {
            Ok(())
        } else {
            Err(ConfigError::new(
                key,
                &format!("must be {}", self.describe()),
                value.as_f64(),
            ))
        }
    }
}

/// The range of a link's mass (kg): grams to a hundred kilograms.
pub const MASS: Range = Range::positive(100.0);
/// The range of a length or a distance to a centre of mass (m).
pub const LENGTH: Range = Range::positive(10.0);
/// The range of a moment of inertia about a centre of mass (kg·m²); zero is a
/// point mass.
pub const INERTIA: Range = Range::closed(0.0, 100.0);
/// The range of the gravitational acceleration (m/s²): from a small moon's to
/// ten times the Earth's.
pub const GRAVITY: Range = Range::closed(0.1, 100.0);
/// The range of the sample period (s): 1 µs to 1 s.
pub const SAMPLE_TIME: Range = Range::closed(1e-6, 1.0);
/// The range of a damping ratio ζ (observer or control law).
pub const DAMPING: Range = Range::positive(100.0);
/// The range of a natural frequency ω (rad/s); whether the observers stay stable
/// when discretised at the sample time is checked with the other parameters
/// ([`crate::Controller::new`]).
pub const FREQUENCY: Range = Range::positive(1e4);
/// The range of the ESO's generalised time constant T (s).
pub const ESO_T: Range = Range::positive(1e4);
/// The range of the ESO's coefficient a0.
pub const ESO_A0: Range = Range::positive(1e6);
/// The range of the first characteristic ratio α1 (> 2 for a stable CRA
/// polynomial).
pub const ESO_ALPHA1: Range = Range::above(2.0, 100.0);
/// The range of a torque limit (N·m); 0 is no limit.
pub const TORQUE_LIMIT: Range = Range::closed(0.0, 1e4);
/// The range of a value of the flat output's reference f* (rad).
pub const FLAT_REFERENCE: Range = Range::closed(-20.0, 20.0);
/// The range of the times of a schedule's segments (s from the start): up to
/// about 115 days.
pub const SCHEDULE_TIME: Range = Range::closed(0.0, 1e7);
/// The largest |θ1| or |θ2| (rad) a measurement may have: four turns. A larger
/// finite angle is no measurement of a Pendubot, and is refused like a
/// non-finite one.
pub const MAX_ABS_ANGLE: f64 = 8.0 * std::f64::consts::PI;

/// One signal of a face: a measured input or an output of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Signal {
    /// The name: the struct field, the FMU variable, the trace.csv column.
    pub name: &'static str,
    /// The unit, in the FMI unit syntax (`rad`, `N.m`, `rad/s4`).
    pub unit: &'static str,
    /// One line for people.
    pub description: &'static str,
}

/// One parameter of a configuration `C`.
pub struct Parameter<C> {
    /// The dotted key of the `--config` file and of the errors of the checks
    /// (e.g. `controller.eso.T`).
    pub key: &'static str,
    /// Other keys the checks may name this parameter by.
    pub aliases: &'static [&'static str],
    /// The FMU variable (e.g. `eso_T`).
    pub name: &'static str,
    /// The scalar type.
    pub kind: Kind,
    /// The unit, in the FMI unit syntax; `None` for a pure number.
    pub unit: Option<&'static str>,
    /// What the checks accept.
    pub range: Range,
    /// One line for people.
    pub description: &'static str,
    /// The parameter's value in a configuration.
    pub get: fn(&C) -> Value,
    /// Writes the value into a configuration. Fails only where the value cannot be
    /// represented there (a count out of range, a negative "0 means none"); every
    /// other check is the configuration's own.
    pub set: fn(&mut C, Value) -> Result<(), ConfigError>,
}

impl<C> Clone for Parameter<C> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<C> Copy for Parameter<C> {}

impl<C> std::fmt::Debug for Parameter<C> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Parameter")
            .field("key", &self.key)
            .field("name", &self.name)
            .field("kind", &self.kind)
            .finish_non_exhaustive()
    }
}

impl<C> Parameter<C> {
    /// Whether a check that failed with `key` is about this parameter.
    pub fn answers_to(&self, key: &str) -> bool {
        self.key == key || self.aliases.contains(&key)
    }
}

/// The `(parameter, value)` pairs of `config`, in table order.
pub fn values_of<'t, C>(table: &'t [Parameter<C>], config: &C) -> Vec<(&'t Parameter<C>, Value)> {
    table.iter().map(|p| (p, (p.get)(config))).collect()
}

/// A configuration from `C::default()` with every parameter set to what `value`
/// gives for it, in table order. The error names the parameter's key.
pub fn from_values<C: Default>(
    table: &[Parameter<C>],
    mut value: impl FnMut(&Parameter<C>) -> Value,
) -> Result<C, ConfigError> {
    let mut config = C::default();
    for p in table {
        let v = value(p);
        if v.kind() != p.kind {
            return Err(ConfigError::new(p.key, "has the wrong type", v.as_f64()));
        }
        (p.set)(&mut config, v)?;
    }
    Ok(config)
}

/// Checks every parameter of `config` against its declared range, in table
/// order; the error names the first one outside.
pub fn check<C>(table: &[Parameter<C>], config: &C) -> Result<(), ConfigError> {
    table
        .iter()
        .try_for_each(|p| p.range.check(p.key, (p.get)(config)))
}

/// The parameter a check's error key names, if any.
pub fn parameter_for_key<'t, C>(table: &'t [Parameter<C>], key: &str) -> Option<&'t Parameter<C>> {
    table.iter().find(|p| p.answers_to(key))
}

/// Declares a struct of `f64` signals and its table of [`Signal`]s from one list;
/// the struct gets `to_array` and `from_array` in the table's order.
#[macro_export]
macro_rules! signals {
    (
        $(#[$meta:meta])*
        pub struct $name:ident, table $table:ident, count $count:ident {
            $( $(#[$fmeta:meta])* $field:ident : $unit:literal, $description:literal; )*
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Default)]
        pub struct $name {
            $( $(#[$fmeta])* pub $field: f64, )*
        }

        /// The number of signals of the struct of the same list.
        pub const $count: usize = [$(stringify!($field)),*].len();

        /// The signals of the struct of the same list, in field order.
        pub const $table: [$crate::interface::Signal; $count] = [
            $( $crate::interface::Signal {
                name: stringify!($field),
                unit: $unit,
                description: $description,
            }, )*
        ];

        impl $name {
            /// The values in the order of the table.
            #[inline]
            pub fn to_array(&self) -> [f64; $count] {
                [$(self.$field),*]
            }

            /// From values in the order of the table.
            #[inline]
            pub fn from_array(values: [f64; $count]) -> Self {
                let [$($field),*] = values;
                Self { $($field),* }
            }
        }
    };
}

signals! {
    /// The measured angles at one sample (rad): θ1 from the horizontal, θ2 of link 2
    /// relative to link 1 (ERRATA.md, "angles").
    pub struct Measurement, table MEASUREMENTS, count MEASUREMENT_COUNT {
        /// θ1 (rad); upright is π/2.
        theta1: "rad", "Measured angle of link 1 from the horizontal (upright: pi/2)";
        /// θ2 (rad); upright is 0.
        theta2: "rad", "Measured angle of link 2 relative to link 1 (upright: 0)";
    }
}

signals! {
    /// What the controller produces at one sample.
    pub struct Sample, table OUTPUTS, count OUTPUT_COUNT {
        /// Torque τ1 on joint 1, after the torque limit (N·m).
        tau1: "N.m", "Torque on joint 1 for this sample, after the torque limit (38)";
        /// Flat output f_δ (6) from the measured angles (rad).
        flat_output: "rad", "Flat output f_delta (6) from the measured angles";
        /// Reference f*(t_k) (rad).
        flat_reference: "rad", "Reference f* in force for this sample";
        /// Tracking error e_f0 = f_δ − f* (21) (rad).
        tracking_error: "rad", "Tracking error e_f0 = f_delta - f* (21)";
        /// ẑ_1, the ESO's estimate of the total disturbance ψ (23), as used for τ_k
        /// (rad/s⁴).
        disturbance_estimate: "rad/s4", "ESO estimate z1 of the total disturbance (23), as used for tau1";
    }
}

/// Everything a controller instance is built from: the configuration and the
/// reference schedule (what `[controller]` and `[trajectory]` of `--config`, the
/// FMU's parameters and the service's reset give).
#[derive(Debug, Clone, PartialEq)]
pub struct Setup {
    /// The controller.
    pub config: ControllerConfig,
    /// The reference schedule.
    pub schedule: Schedule,
}

impl Default for Setup {
    /// The paper's controller and schedule.
    fn default() -> Self {
        let config = ControllerConfig::default();
        let schedule = Schedule::paper(&config.model.betas());
        Self { config, schedule }
    }
}

/// The most rest-to-rest segments the schedule parameters hold.
pub const MAX_SEGMENTS: usize = 8;

/// The values of the Integer parameter `discretisation`, by index, with their
/// meaning.
pub const DISCRETISATIONS: [(Discretisation, &str); 2] = [
    (
        Discretisation::ForwardEuler,
        "forward Euler, ERRATA.md's reading (the default)",
    ),
    (
        Discretisation::ZeroOrderHold,
        "exact zero-order hold of the linear observers (not the paper's)",
    ),
];

/// The values of the Integer parameter `variant`, by index, with their meaning.
pub const VARIANTS: [(Variant, &str); 3] = [
    (
        Variant::Paper,
        "paper, the paper's cascade-ESO ADRC (the default)",
    ),
    (
        Variant::Preview,
        "preview, the stable inversion of the model along the schedule tracked by a TV-LQR, \
         after a probe that finds joint-2 viscous friction (docs/FRICTION.md; not the paper's)",
    ),
    (
        Variant::Replanning,
        "replanning, the preview family for joint-2 friction it is not told: a probe tells viscous \
         from Coulomb friction, then the preview's tracker for b̂, or the plan through stick and slip \
         for ĉ and a replan after every slip; needs torque_limit (docs/FRICTION.md; not the paper's)",
    ),
];

/// The index of `v` in [`VARIANTS`].
pub fn variant_index(v: Variant) -> i32 {
    index_in(&VARIANTS, v)
}

/// The index of `d` in [`DISCRETISATIONS`].
pub fn discretisation_index(d: Discretisation) -> i32 {
    index_in(&DISCRETISATIONS, d)
}

/// The index of `x` in a table of an Integer parameter's values (0 if it is not
/// there).
fn index_in<T: PartialEq>(table: &[(T, &str)], x: T) -> i32 {
    table.iter().position(|(y, _)| *y == x).map_or(0, |i| i as i32)
}

/// The value at index `i` of a table of an Integer parameter's values, or an error
/// about `key`.
fn choice<T: Copy>(table: &[(T, &str)], key: &str, i: i32) -> Result<T, ConfigError> {
    usize::try_from(i)
        .ok()
        .and_then(|i| table.get(i))
        .map(|(x, _)| *x)
        .ok_or_else(|| {
            ConfigError::new(
                key,
                &format!("must be between 0 and {}", table.len() - 1),
                i as f64,
            )
        })
}

fn real(v: Value) -> f64 {
    v.real().unwrap_or(f64::NAN)
}

fn integer(v: Value) -> i32 {
    v.integer().unwrap_or(i32::MIN)
}

/// Segment `i` of the schedule, the schedule grown with empty segments to reach it.
fn segment_mut(schedule: &mut Schedule, i: usize) -> &mut Segment {
    if schedule.segments.len() <= i {
        schedule.segments.resize(
            i + 1,
            Segment {
                start: 0.0,
                end: 0.0,
                target: 0.0,
            },
        );
    }
    &mut schedule.segments[i]
}

fn segment_field(schedule: &Schedule, i: usize, field: fn(&Segment) -> f64) -> Value {
    Value::Real(schedule.segments.get(i).map_or(0.0, field))
}

/// Rows of the nine physical parameters of [`crate::PhysicalParams`] for a
/// configuration `$c` whose parameters sit at `$place` (an expression of `$x`,
/// the configuration); `$key` is the dotted key of that place, and `$whose` is
/// appended to each description.
#[macro_export]
macro_rules! physical_parameter_rows {
    ($c:ty, $key:literal, $whose:literal, |$x:ident| $place:expr) => {
        $crate::physical_parameter_rows!(@rows $c, $key, $whose, |$x| $place;
            m1, "m1", "kg", MASS, "Mass of link 1";
            l1, "l1", "m", LENGTH, "Length of link 1";
            lc1, "lc1", "m", LENGTH, "Distance from joint 1 to the centre of mass of link 1";
            // Inertias about the centre of mass may be zero (point masses).
            i1, "I1", "kg.m2", INERTIA, "Moment of inertia of link 1 about its centre of mass";
            m2, "m2", "kg", MASS, "Mass of link 2";
            l2, "l2", "m", LENGTH, "Length of link 2";
            lc2, "lc2", "m", LENGTH, "Distance from joint 2 to the centre of mass of link 2";
            i2, "I2", "kg.m2", INERTIA, "Moment of inertia of link 2 about its centre of mass";
            g, "g", "m/s2", GRAVITY, "Gravitational acceleration";
        )
    };
    (@rows $c:ty, $key:literal, $whose:literal, |$x:ident| $place:expr;
        $($(#[$doc:meta])* $field:ident, $name:literal, $unit:literal, $range:ident, $text:literal;)*) => {
        [$(
            $crate::interface::Parameter::<$c> {
                key: concat!($key, ".", $name),
                aliases: &[],
                name: $name,
                kind: $crate::interface::Kind::Real,
                unit: Some($unit),
                range: $crate::interface::$range,
                description: concat!($text, $whose),
                get: |$x: &$c| $crate::interface::Value::Real($place.$field),
                set: |$x: &mut $c, v| {
                    $place.$field = v.real().unwrap_or(f64::NAN);
                    Ok(())
                },
            },
        )*]
    };
}

/// A Real parameter row of [`Setup`] at `setup.$path`.
macro_rules! real_row {
    ($key:literal, $name:literal, $unit:expr, $range:expr, $text:literal, |$x:ident| $($path:ident).+) => {
        Parameter::<Setup> {
            key: $key,
            aliases: &[],
            name: $name,
            kind: Kind::Real,
            unit: $unit,
            range: $range,
            description: $text,
            get: |$x: &Setup| Value::Real($x.$($path).+),
            set: |$x: &mut Setup, v| {
                $x.$($path).+ = real(v);
                Ok(())
            },
        }
    };
}

/// The three rows (start, end, target) of schedule segment `$i` (0-based), named
/// `segment$n_*` with `$n` = `$i` + 1.
macro_rules! segment_rows {
    ($($i:literal => $n:literal),*) => {
        [$(
            Parameter::<Setup> {
                key: concat!("trajectory.segments[", $i, "].start"),
                aliases: &[],
                name: concat!("segment", $n, "_start"),
                kind: Kind::Real,
                unit: Some("s"),
                range: SCHEDULE_TIME,
                description: concat!("Start of rest-to-rest segment ", $n),
                get: |s: &Setup| segment_field(&s.schedule, $i, |g| g.start),
                set: |s: &mut Setup, v| {
                    segment_mut(&mut s.schedule, $i).start = real(v);
                    Ok(())
                },
            },
            Parameter::<Setup> {
                key: concat!("trajectory.segments[", $i, "].end"),
                aliases: &[],
                name: concat!("segment", $n, "_end"),
                kind: Kind::Real,
                unit: Some("s"),
                range: SCHEDULE_TIME,
                description: concat!("End of rest-to-rest segment ", $n),
                get: |s: &Setup| segment_field(&s.schedule, $i, |g| g.end),
                set: |s: &mut Setup, v| {
                    segment_mut(&mut s.schedule, $i).end = real(v);
                    Ok(())
                },
            },
            Parameter::<Setup> {
                key: concat!("trajectory.segments[", $i, "].target"),
                aliases: &[],
                name: concat!("segment", $n, "_target"),
                kind: Kind::Real,
                unit: Some("rad"),
                range: FLAT_REFERENCE,
                description: concat!("f* at the end of segment ", $n),
                get: |s: &Setup| segment_field(&s.schedule, $i, |g| g.target),
                set: |s: &mut Setup, v| {
                    segment_mut(&mut s.schedule, $i).target = real(v);
                    Ok(())
                },
            },
        )*]
    };
}

const PHYSICAL: [Parameter<Setup>; 9] =
    physical_parameter_rows!(Setup, "controller.model", " (controller's model)", |s| s
        .config
        .model);

const TUNING: [Parameter<Setup>; 10] = [
    real_row!(
        "controller.sample_time",
        "sample_time",
        Some("s"),
        SAMPLE_TIME,
        "Sample period T_s of the controller",
        |s| config.sample_time
    ),
    real_row!(
        "controller.luenberger.zeta_o",
        "zeta_o",
        None,
        DAMPING,
        "Luenberger observer damping zeta_o (30)",
        |s| config.luenberger.zeta_o
    ),
    real_row!(
        "controller.luenberger.omega_o",
        "omega_o",
        Some("rad/s"),
        FREQUENCY,
        "Luenberger observer natural frequency omega_o (30)",
        |s| config.luenberger.omega_o
    ),
    real_row!(
        "controller.eso.T",
        "eso_T",
        Some("s"),
        ESO_T,
        "ESO generalised time constant T = a1/a0 (35)",
        |s| config.eso.t
    ),
    real_row!(
        "controller.eso.a0",
        "eso_a0",
        None,
        ESO_A0,
        "ESO coefficient a0 (35)",
        |s| config.eso.a0
    ),
    real_row!(
        "controller.eso.alpha1",
        "eso_alpha1",
        None,
        ESO_ALPHA1,
        "ESO first characteristic ratio alpha1 > 2 (33)",
        |s| config.eso.alpha1
    ),
    real_row!(
        "controller.control.zeta_c",
        "zeta_c",
        None,
        DAMPING,
        "Control-law damping zeta_c (40)",
        |s| config.control.zeta_c
    ),
    real_row!(
        "controller.control.omega_c",
        "omega_c",
        Some("rad/s"),
        FREQUENCY,
        "Control-law natural frequency omega_c (40)",
        |s| config.control.omega_c
    ),
    Parameter {
        key: "controller.torque_limit",
        aliases: &[],
        name: "torque_limit",
        kind: Kind::Real,
        unit: Some("N.m"),
        range: TORQUE_LIMIT,
        description: "Symmetric torque limit |tau1| <= torque_limit; 0: no limit",
        get: |s| Value::Real(s.config.torque_limit.unwrap_or(0.0)),
        set: |s, v| {
            let limit = real(v);
            TORQUE_LIMIT.check("controller.torque_limit", v)?;
            s.config.torque_limit = (limit > 0.0).then_some(limit);
            Ok(())
        },
    },
    real_row!(
        "trajectory.initial",
        "schedule_initial",
        Some("rad"),
        FLAT_REFERENCE,
        "f* before the first segment",
        |s| schedule.initial
    ),
];

const SEGMENTS: [Parameter<Setup>; 3 * MAX_SEGMENTS] =
    segment_rows!(0 => 1, 1 => 2, 2 => 3, 3 => 4, 4 => 5, 5 => 6, 6 => 7, 7 => 8);

const COUNTS: [Parameter<Setup>; 4] = [
    Parameter {
        key: "controller.eso.extended_states",
        aliases: &["controller.eso.order"],
        name: "eso_extended_states",
        kind: Kind::Integer,
        unit: None,
        range: Range::Integers {
            min: 1,
            max: crate::MAX_ESO_ORDER as i32 - 2,
        },
        description: "Number of extended states of the ESO (the paper's 6: an 8th-order ESO)",
        get: |s| Value::Integer(s.config.eso.extended_states as i32),
        set: |s, v| {
            let n = integer(v);
            if n < 1 {
                return Err(ConfigError::new(
                    "controller.eso.extended_states",
                    "must be at least 1",
                    n as f64,
                ));
            }
            s.config.eso.extended_states = n as usize;
            Ok(())
        },
    },
    // After the segment rows: it cuts the schedule to the segments in use.
    Parameter {
        key: "trajectory.segments",
        aliases: &[],
        name: "schedule_segments",
        kind: Kind::Integer,
        unit: None,
        range: Range::Integers {
            min: 0,
            max: MAX_SEGMENTS as i32,
        },
        description: "Number of schedule segments in use (0..=8)",
        get: |s| Value::Integer(s.schedule.segments.len() as i32),
        set: |s, v| {
            let n = integer(v);
            if !(0..=MAX_SEGMENTS as i32).contains(&n) {
                return Err(ConfigError::new(
                    "trajectory.segments",
                    "must be between 0 and 8",
                    n as f64,
                ));
            }
            segment_mut(&mut s.schedule, MAX_SEGMENTS - 1);
            s.schedule.segments.truncate(n as usize);
            Ok(())
        },
    },
    Parameter {
        key: "controller.discretisation",
        aliases: &[],
        name: "discretisation",
        kind: Kind::Integer,
        unit: None,
        range: Range::Integers {
            min: 0,
            max: DISCRETISATIONS.len() as i32 - 1,
        },
        description:
            "Discretisation of the observers: 0 = forward Euler, ERRATA.md's reading (the default); \
                      1 = exact zero-order hold of the linear observers (not the paper's)",
        get: |s| Value::Integer(discretisation_index(s.config.discretisation)),
        set: |s, v| {
            s.config.discretisation = choice(&DISCRETISATIONS, "controller.discretisation", integer(v))?;
            Ok(())
        },
    },
    Parameter {
        key: "controller.variant",
        aliases: &[],
        name: "variant",
        kind: Kind::Integer,
        unit: None,
        range: Range::Integers {
            min: 0,
            max: VARIANTS.len() as i32 - 1,
        },
        description: "Controller variant: 0 = paper, the paper's cascade-ESO ADRC (the default); \
                      1 = preview, the stable inversion of the model along the schedule tracked by a TV-LQR, \
                      after a probe that finds joint-2 viscous friction (docs/FRICTION.md; not the paper's); \
                      2 = replanning, the preview family for joint-2 friction it is not told: a probe tells viscous \
                      from Coulomb friction, then the preview's tracker for b̂, or the plan through stick and slip \
                      for ĉ and a replan after every slip; needs torque_limit (docs/FRICTION.md; not the paper's)",
        get: |s| Value::Integer(variant_index(s.config.variant)),
        set: |s, v| {
            s.config.variant = choice(&VARIANTS, "controller.variant", integer(v))?;
            Ok(())
        },
    },
];

/// The number of parameters in [`PARAMETERS`].
pub const PARAMETER_COUNT: usize = PHYSICAL.len() + TUNING.len() + SEGMENTS.len() + COUNTS.len();

/// Every parameter of the controller and its schedule, in the order of the FMU's
/// value references (Reals, then Integers).
pub static PARAMETERS: [Parameter<Setup>; PARAMETER_COUNT] = {
    let mut out = [PHYSICAL[0]; PARAMETER_COUNT];
    let groups: [&[Parameter<Setup>]; 4] = [&PHYSICAL, &TUNING, &SEGMENTS, &COUNTS];
    let (mut i, mut g) = (0, 0);
    while g < groups.len() {
        let mut j = 0;
        while j < groups[g].len() {
            out[i] = groups[g][j];
            i += 1;
            j += 1;
        }
        g += 1;
    }
    out
};

/// The setup of the parameter values `value` gives, from the paper's defaults.
/// The error names the parameter's key; the setup is not yet checked as a whole
/// ([`crate::Controller::new`] does that).
pub fn setup_from(value: impl FnMut(&Parameter<Setup>) -> Value) -> Result<Setup, ConfigError> {
    from_values(&PARAMETERS, value)
}

/// The parameter values of `setup`, by parameter. A schedule of more than
/// [`MAX_SEGMENTS`] segments is refused.
pub fn parameter_values(setup: &Setup) -> Result<Vec<(&'static Parameter<Setup>, Value)>, ConfigError> {
    if setup.schedule.segments.len() > MAX_SEGMENTS {
        return Err(ConfigError::new(
            "trajectory.segments",
            "has more segments than the 8 the parameters hold",
            setup.schedule.segments.len() as f64,
        ));
    }
    Ok(values_of(&PARAMETERS, setup))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_keys_are_unique() {
        let mut names: Vec<_> = PARAMETERS.iter().map(|p| p.name).collect();
        names.extend(MEASUREMENTS.iter().chain(&OUTPUTS).map(|s| s.name));
        let n = names.len();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), n);
        let mut keys: Vec<_> = PARAMETERS.iter().map(|p| p.key).collect();
        keys.sort_unstable();
        keys.dedup();
        assert_eq!(keys.len(), PARAMETERS.len());
    }

    #[test]
    fn values_round_trip() {
        let mut setup = Setup {
            schedule: Schedule::constant(0.1),
            ..Setup::default()
        };
        setup.config.eso.alpha1 = 5.0;
        setup.config.torque_limit = Some(0.7);
        setup.config.discretisation = Discretisation::ZeroOrderHold;
        let values = parameter_values(&setup).unwrap();
        let back = setup_from(|p| values.iter().find(|(q, _)| q.name == p.name).unwrap().1).unwrap();
        assert_eq!(back, setup);
        let defaults = setup_from(|p| (p.get)(&Setup::default())).unwrap();
        assert_eq!(defaults, Setup::default());
    }

    #[test]
    fn every_default_is_in_its_declared_range() {
        let setup = Setup::default();
        for p in &PARAMETERS {
            let v = (p.get)(&setup);
            assert_eq!(v.kind(), p.kind, "{}", p.name);
            assert!(p.range.contains(v), "{} = {v:?} not in {:?}", p.name, p.range);
        }
    }

    /// Every declared range is what the checks do: a value just outside it is
    /// refused, by the row's `set` or by `Controller::new`, with an error naming
    /// the row.
    #[test]
    fn the_declared_ranges_are_the_checks() {
        // Eight segments in use, so that every segment row is checked.
        let full = Setup {
            schedule: Schedule {
                initial: 0.0,
                segments: (0..MAX_SEGMENTS)
                    .map(|i| Segment {
                        start: i as f64,
                        end: i as f64 + 0.5,
                        target: 0.01,
                    })
                    .collect(),
            },
            ..Setup::default()
        };
        crate::Controller::new(&full.config, full.schedule.clone()).unwrap();
        for p in &PARAMETERS {
            for bad in p.range.violations() {
                let mut setup = full.clone();
                let key = match (p.set)(&mut setup, bad) {
                    Err(e) => e.key,
                    Ok(()) => match crate::Controller::new(&setup.config, setup.schedule.clone()) {
                        Err(crate::ControllerError::Config(e)) => e.key,
                        other => panic!("{} = {bad:?} accepted: {other:?}", p.name),
                    },
                };
                assert!(p.answers_to(&key), "{} = {bad:?} refused as {key}", p.name);
            }
        }
    }

    #[test]
    fn signals_convert_in_table_order() {
        let s = Sample::from_array([1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(s.tau1, 1.0);
        assert_eq!(s.disturbance_estimate, 5.0);
        assert_eq!(s.to_array(), [1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(OUTPUTS[4].name, "disturbance_estimate");
        assert_eq!(MEASUREMENTS.map(|m| m.name), ["theta1", "theta2"]);
    }
}
