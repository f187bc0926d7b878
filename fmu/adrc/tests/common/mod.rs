//! The FMU under test: this package's cdylib (built by cargo before the tests)
//! laid out as an unpacked FMU with the generated modelDescription.xml.

use std::path::PathBuf;
use std::sync::{Arc, OnceLock};

use fmu_import::Fmu;

/// The unpacked FMU directory (made once per test binary).
pub fn fmu_dir() -> &'static PathBuf {
    static DIR: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    &DIR.get_or_init(|| {
        let exe = std::env::current_exe().unwrap();
        let deps = exe.parent().unwrap();
        let so = [
            deps.join("libPendubotADRC.so"),
            deps.join("../libPendubotADRC.so"),
        ]
        .into_iter()
        .find(|p| p.exists())
        .expect("libPendubotADRC.so next to the test binary");
        let md = fmu_models::controller::description();
        let dir =
            fmu_import::unpacked_from_library(&modeldesc::xml::write(&md), md.model_identifier, &so).unwrap();
        let path = dir.path().to_owned();
        (dir, path)
    })
    .1
}

/// The FMU, loaded through its C ABI.
pub fn fmu() -> Arc<Fmu> {
    Fmu::load(fmu_dir()).unwrap()
}
