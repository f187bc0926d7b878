//! `PendubotPushes.so`: the FMU of the pushes on link 2. The same `fmu`
//! plumbing as the controller and plant FMUs over a third model,
//! `fmu_models::pushes`; this crate only exports the two joined.
#![allow(non_snake_case)]

fmu_export::export_fmi2!(fmu_models::pushes::PushesModel);
