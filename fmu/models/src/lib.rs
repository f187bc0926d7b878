//! # fmu-models — what the project's FMUs are, apart from how FMI is spoken
//!
//! Each model derives its variables (a [`modeldesc::ModelDescription`]) from the
//! interface table of its core crate and implements [`fmu_export::Model`] over
//! it; the `fmu-export` plumbing does the rest.
//!
//! - [`controller`]: `PendubotADRC`, the controller of the `adrc` crate;
//! - [`plant`]: `PendubotPlant`, the bundled Pendubot of the `plant` crate;
//! - [`pushes`]: `PendubotPushes`, the pushes on link 2 (torque pulses of
//!   `plant::disturbance`) as a signal source for systems of FMUs (the SSP);
//! - [`table`]: variables and values from the interface tables of `adrc` and
//!   `plant`, which declare each parameter and signal once.

pub mod controller;
pub mod plant;
pub mod pushes;
pub mod table;
pub mod units;
