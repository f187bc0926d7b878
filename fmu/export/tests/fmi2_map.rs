//! fmi2.map, the linker version script of the FMU cdylibs (see cdylib_build.rs),
//! lists exactly the functions `export_fmi2!` defines: those the state machine
//! guards, plus the three that take no instance.

use std::collections::BTreeSet;

#[test]
fn the_version_script_lists_the_exported_functions() {
    let map = include_str!("../fmi2.map");
    let body = map.split("*/").last().unwrap();
    let global = body
        .split("global:")
        .nth(1)
        .unwrap()
        .split("local:")
        .next()
        .unwrap();
    let listed: BTreeSet<&str> = global
        .split(';')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .collect();
    let mut exported: BTreeSet<&str> = fmu_export::Function::ALL.iter().map(|f| f.name()).collect();
    exported.extend(["fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2Instantiate"]);
    assert_eq!(listed, exported);
    assert_eq!(listed.len(), 34);
}
