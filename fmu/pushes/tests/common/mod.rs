//! The FMU under test: this package's cdylib (built by cargo before the tests)
//! laid out as an unpacked FMU with the generated modelDescription.xml, or the
//! packaged FMU's own binary where `PENDUBOT_UNPACKED_FMUS` is set
//! ([`fmu_export::conformance::unpacked_fmu`]).

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

use fmu_export::conformance::{unpacked_fmu, Subject};
use fmu_import::Fmu;

/// The unpacked FMU under test ([`unpacked_fmu`]), made once per test binary.
pub fn fmu_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        unpacked_fmu(
            &fmu_models::pushes::description(),
            Path::new(env!("CARGO_TARGET_TMPDIR")),
        )
    })
}

/// The FMU, loaded through its C ABI.
pub fn fmu() -> Arc<Fmu> {
    Fmu::load(fmu_dir()).unwrap()
}

/// The pushes FMU for the plumbing's conformance suite: sampled at 1 ms, so it
/// also refuses steps that are not a whole number of periods (as the controller
/// FMU).
pub fn subject() -> Subject {
    Subject::new(fmu()).refusing_steps(&[0.5e-3, 1.5e-3, 1e-3 * (1.0 + 1e-6)])
}
