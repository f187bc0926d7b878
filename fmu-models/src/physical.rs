//! The nine physical parameters of the Pendubot as FMU parameters, shared by both
//! models: their names, units and descriptions, and the packing of
//! [`adrc::PhysicalParams`] into consecutive value references.

use adrc::PhysicalParams;
use modeldesc::{Start, Variable};

/// Name, unit and description of each physical parameter, in value-reference order.
pub const PHYSICAL: [(&str, &str, &str); 9] = [
    ("m1", "kg", "Mass of link 1"),
    ("l1", "m", "Length of link 1"),
    (
        "lc1",
        "m",
        "Distance from joint 1 to the centre of mass of link 1",
    ),
    (
        "I1",
        "kg.m2",
        "Moment of inertia of link 1 about its centre of mass",
    ),
    ("m2", "kg", "Mass of link 2"),
    ("l2", "m", "Length of link 2"),
    (
        "lc2",
        "m",
        "Distance from joint 2 to the centre of mass of link 2",
    ),
    (
        "I2",
        "kg.m2",
        "Moment of inertia of link 2 about its centre of mass",
    ),
    ("g", "m/s2", "Gravitational acceleration"),
];

/// The values of `p` in [`PHYSICAL`] order.
pub fn values(p: &PhysicalParams) -> [f64; 9] {
    [p.m1, p.l1, p.lc1, p.i1, p.m2, p.l2, p.lc2, p.i2, p.g]
}

/// The parameters from nine values in [`PHYSICAL`] order.
pub fn from_values(v: &[f64]) -> PhysicalParams {
    PhysicalParams {
        m1: v[0],
        l1: v[1],
        lc1: v[2],
        i1: v[3],
        m2: v[4],
        l2: v[5],
        lc2: v[6],
        i2: v[7],
        g: v[8],
    }
}

/// The nine parameters as variables from value reference `first`, with start
/// values `p`; `whose` is appended to each description (e.g. " (controller's model)").
pub fn variables(first: u32, p: &PhysicalParams, whose: &str) -> Vec<Variable> {
    PHYSICAL
        .iter()
        .zip(values(p))
        .enumerate()
        .map(|(i, ((name, unit, text), value))| {
            Variable::parameter(name, first + i as u32, Start::Real(value))
                .unit(unit)
                .describe(format!("{text}{whose}"))
        })
        .collect()
}
