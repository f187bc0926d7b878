//! The FMU under test: this package's cdylib (built by cargo before the tests)
//! laid out as an unpacked FMU with the generated modelDescription.xml.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

use fmu_export::conformance::{built_library, Subject};
use fmu_import::Fmu;

/// The unpacked FMU directory, made once per test binary under cargo's
/// `CARGO_TARGET_TMPDIR` (afresh at each run, so nothing piles up).
pub fn fmu_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let so = built_library("PendubotPlant");
        let md = fmu_models::plant::description();
        let binary = std::env::current_exe().unwrap();
        let name = binary.file_stem().unwrap().to_string_lossy().into_owned();
        let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("unpacked-{name}"));
        fmu_import::write_unpacked(&dir, &modeldesc::xml::write(&md), md.model_identifier, &so).unwrap();
        dir
    })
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
