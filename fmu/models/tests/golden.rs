//! The modelDescription.xml of both FMUs is what users' tools and scripts were
//! written against: it stays byte for byte as recorded in tests/golden (value
//! references, names, start values, units, descriptions, and so the GUID). A
//! deliberate change of the interface updates the golden file in the same commit
//! (`BLESS=1 cargo test -p fmu-models --test golden` writes them).

fn check(md: &modeldesc::ModelDescription, golden: &str) {
    let written = modeldesc::xml::write(md);
    if std::env::var_os("BLESS").is_some() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/golden")
            .join(format!("{}.xml", md.model_identifier));
        std::fs::write(path, &written).unwrap();
        return;
    }
    if written != golden {
        let line = written
            .lines()
            .zip(golden.lines())
            .position(|(a, b)| a != b)
            .map_or("the length".to_owned(), |i| format!("line {}", i + 1));
        panic!(
            "{}'s modelDescription.xml differs from tests/golden at {line}:\n{written}",
            md.model_name
        );
    }
}

#[test]
fn the_controller_fmu_description_is_unchanged() {
    check(
        &fmu_models::controller::description(),
        include_str!("golden/PendubotADRC.xml"),
    );
}

#[test]
fn the_plant_fmu_description_is_unchanged() {
    check(
        &fmu_models::plant::description(),
        include_str!("golden/PendubotPlant.xml"),
    );
}
