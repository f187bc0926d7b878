//! The FMU under test: this package's cdylib (built by cargo before the tests)
//! laid out as an unpacked FMU with the generated modelDescription.xml.

#![allow(dead_code)]

use std::path::Path;
use std::sync::{Arc, OnceLock};

use fmu_export::conformance::{built_library, Subject};
use fmu_import::Fmu;

/// The unpacked FMU directory (made once per test binary).
pub fn fmu_dir() -> &'static Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| {
        let so = built_library("PendubotPlant");
        let md = fmu_models::plant::description();
        fmu_import::unpacked_from_library(&modeldesc::xml::write(&md), md.model_identifier, &so).unwrap()
    })
    .path()
}

/// The FMU, loaded through its C ABI.
pub fn fmu() -> Arc<Fmu> {
    Fmu::load(fmu_dir()).unwrap()
}

/// The plant FMU for the plumbing's conformance suite: it takes any step h > 0,
/// so it refuses only what every FMU refuses.
pub fn subject() -> Subject {
    Subject::new(fmu())
}
