//! `PendubotPlant.so`: the plant FMU. The same `fmu` plumbing as the controller
//! FMU over a second model, `fmu_models::plant`; this crate only exports the two
//! joined.
#![allow(non_snake_case)]

fmu_export::export_fmi2!(fmu_models::plant::PlantModel);
