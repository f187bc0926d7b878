//! The units the models' variables use, with their SI base-unit exponents
//! (kg, m, s, A, K, mol, cd, rad).

use modeldesc::Unit;

/// Radian.
pub const RAD: Unit = Unit {
    name: "rad",
    base: [0, 0, 0, 0, 0, 0, 0, 1],
};
/// Radian per second.
pub const RAD_PER_S: Unit = Unit {
    name: "rad/s",
    base: [0, 0, -1, 0, 0, 0, 0, 1],
};
/// Radian per second squared.
pub const RAD_PER_S2: Unit = Unit {
    name: "rad/s2",
    base: [0, 0, -2, 0, 0, 0, 0, 1],
};
/// Radian per second to the fourth (the total disturbance ψ of (23)).
pub const RAD_PER_S4: Unit = Unit {
    name: "rad/s4",
    base: [0, 0, -4, 0, 0, 0, 0, 1],
};
/// Newton metre.
pub const N_M: Unit = Unit {
    name: "N.m",
    base: [1, 2, -2, 0, 0, 0, 0, 0],
};
/// Newton metre second per radian (viscous friction).
pub const N_M_S_PER_RAD: Unit = Unit {
    name: "N.m.s/rad",
    base: [1, 2, -1, 0, 0, 0, 0, -1],
};
/// Joule.
pub const J: Unit = Unit {
    name: "J",
    base: [1, 2, -2, 0, 0, 0, 0, 0],
};
/// Second.
pub const S: Unit = Unit {
    name: "s",
    base: [0, 0, 1, 0, 0, 0, 0, 0],
};
/// Kilogram.
pub const KG: Unit = Unit {
    name: "kg",
    base: [1, 0, 0, 0, 0, 0, 0, 0],
};
/// Metre.
pub const M: Unit = Unit {
    name: "m",
    base: [0, 1, 0, 0, 0, 0, 0, 0],
};
/// Kilogram square metre.
pub const KG_M2: Unit = Unit {
    name: "kg.m2",
    base: [1, 2, 0, 0, 0, 0, 0, 0],
};
/// Metre per second squared.
pub const M_PER_S2: Unit = Unit {
    name: "m/s2",
    base: [0, 1, -2, 0, 0, 0, 0, 0],
};
