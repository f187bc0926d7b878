//! The build script of the FMU cdylibs (fmu-adrc, fmu-plant): the shared library
//! exports the 34 fmi2 functions of `export_fmi2!` and nothing else.
//!
//! rustc exports every `#[no_mangle]` function of every crate linked in, fmi-sys'
//! importer-side `callback_log` among them. Two linker arguments hide the rest:
//! - `--version-script=fmi2.map` (the 34 names global, everything else local):
//!   lld, the linker of zig (cargo-zigbuild, the packaged FMUs), merges it with
//!   rustc's own script and keeps only what both export;
//! - `--exclude-libs=ALL` (the symbols of the linked static archives, every
//!   dependency's rlib, local): GNU ld, the default linker, needs it, because it
//!   lets rustc's explicit list win; zig's linker driver does not take it.
//!
//! For Windows neither applies: rustc hands the linker a .def file of exports, and
//! the linker of the win64 builds, `fmu/export/mingw-link`, cuts it to the names of
//! fmi2.map.

use std::path::Path;

fn main() {
    let map =
        Path::new(&std::env::var("CARGO_MANIFEST_DIR").expect("set by cargo")).join("../export/fmi2.map");
    let map = map.canonicalize().expect("fmu/export/fmi2.map exists");
    println!("cargo:rerun-if-changed={}", map.display());
    println!("cargo:rerun-if-env-changed=RUSTC_LINKER");
    if std::env::var("CARGO_CFG_TARGET_OS").as_deref() == Ok("windows") {
        return;
    }
    println!(
        "cargo:rustc-cdylib-link-arg=-Wl,--version-script={}",
        map.display()
    );
    let zig = std::env::var("RUSTC_LINKER").is_ok_and(|l| l.contains("zig"));
    if !zig {
        println!("cargo:rustc-cdylib-link-arg=-Wl,--exclude-libs=ALL");
    }
}
