//! # fmu-models — what the project's FMUs are, apart from how FMI is spoken
//!
//! Each model declares its variables once (a [`modeldesc::ModelDescription`]) and
//! implements [`fmu::Model`] over the core crates; the `fmu` crate does the rest.
//!
//! - [`controller`]: `PendubotADRC`, the controller of the `adrc` crate;
//! - [`plant`]: `PendubotPlant`, the bundled Pendubot of the `plant` crate;
//! - [`physical`]: the physical parameters both declare.

pub mod controller;
pub mod physical;
pub mod plant;
pub mod units;
