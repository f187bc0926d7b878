//! `PendubotADRC.so`: the controller FMU. The whole FMI side is the `fmu` crate;
//! the model is `fmu_models::controller`. This crate only exports the two joined.
#![allow(non_snake_case)]

fmu_export::export_fmi2!(fmu_models::controller::AdrcModel);
