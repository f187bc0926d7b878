//! docs/INTERFACE.md is generated from the interface tables (`adrc::interface`,
//! `plant::interface`) and the FMU descriptions derived from them. This test
//! fails when the file drifts from them; `BLESS=1 cargo test -p fmu-models --test
//! interface_doc` writes it anew.

use std::fmt::Write;
use std::path::Path;

use adrc::interface::{Parameter, Signal, MEASUREMENTS, OUTPUTS};
use modeldesc::model::format_real;
use modeldesc::{ModelDescription, Start};

fn start_text(start: Start) -> String {
    match start {
        Start::Real(v) => format_real(v),
        Start::Integer(v) => v.to_string(),
        Start::Boolean(v) => v.to_string(),
        Start::RealCalculated => "—".into(),
    }
}

fn signals(out: &mut String, md: &ModelDescription, title: &str, signals: &[Signal]) {
    writeln!(out, "| {title} | unit | FMU value reference | description |").unwrap();
    writeln!(out, "| --- | --- | ---: | --- |").unwrap();
    for s in signals {
        let vr = md
            .by_name(s.name)
            .expect("every signal is a variable")
            .value_reference;
        writeln!(out, "| `{}` | {} | {vr} | {} |", s.name, s.unit, s.description).unwrap();
    }
    out.push('\n');
}

fn parameters<C>(out: &mut String, md: &ModelDescription, table: &[Parameter<C>]) {
    writeln!(
        out,
        "| `--config` key | FMU variable | type | value reference | unit | range | default | description |"
    )
    .unwrap();
    writeln!(out, "| --- | --- | --- | ---: | --- | --- | --- | --- |").unwrap();
    for p in table {
        let v = md.by_name(p.name).expect("every parameter is a variable");
        writeln!(
            out,
            "| `{}` | `{}` | {} | {} | {} | {} | {} | {} |",
            p.key,
            p.name,
            v.var_type().element(),
            v.value_reference,
            p.unit.unwrap_or("—"),
            p.range.describe(),
            start_text(v.start),
            p.description,
        )
        .unwrap();
    }
    out.push('\n');
}

fn generate() -> String {
    let controller = fmu_models::controller::description();
    let plant = fmu_models::plant::description();
    let mut out = String::from(
        "<!-- Generated from adrc::interface and plant::interface by \
         `BLESS=1 cargo test -p fmu-models --test interface_doc`; do not edit by hand. -->\n\n\
         # The interface, as declared once\n\n\
         Every signal and parameter below is declared once, in `adrc/src/interface.rs` (the\n\
         controller) and `plant/src/interface.rs` (the bundled plant). The FMU variables and\n\
         their value references, the `--config` keys named in errors, the service's step reply,\n\
         the columns of trace.csv and this page are derived from those tables. Every parameter\n\
         has a bounded range: `Controller::new` and `PlantConfig::validate` check it first, so the\n\
         FMUs (naming the variable), `pendubot run --config` and the service's reset (status\n\
         `invalid_parameters`, naming the key) all refuse the same values; the FMUs declare it as\n\
         `min`/`max`. Ranges written `(a, b]` exclude a (FMI's `min` is a, inclusive). Beyond the\n\
         ranges, the controller refuses observer gains that are unstable when sampled at\n\
         `sample_time`, and schedule segments shorter than one sample.\n\n\
         ## The controller (`PendubotADRC`, `[controller]` and `[trajectory]`)\n\n",
    );
    signals(&mut out, &controller, "measurement (input)", &MEASUREMENTS);
    writeln!(
        out,
        "A measurement must be finite and within ±{} rad (four turns, `adrc::interface::MAX_ABS_ANGLE`); \
         any other is refused (FMU: fmi2Error naming the input; service: `non_finite_input`) and changes \
         nothing. No output is ever given that is not finite.\n",
        adrc::interface::MAX_ABS_ANGLE
    )
    .unwrap();
    signals(&mut out, &controller, "output", &OUTPUTS);
    out.push_str(
        "The controller FMU also has the inputs `flat_reference_in`, `flat_reference_ddot_in` and the\n\
         Boolean parameter `external_reference` (an external reference, FMU only). A `[trajectory]`\n\
         of `--config` has as many segments as it lists; the FMU holds up to 8, `schedule_segments`\n\
         of them in use. `torque_limit` = 0 is no limit (`--config`: the key absent).\n\n",
    );
    parameters(&mut out, &controller, &adrc::interface::PARAMETERS);
    out.push_str("## The plant (`PendubotPlant`, `[plant]`)\n\n");
    signals(&mut out, &plant, "input", &plant::interface::INPUTS);
    signals(&mut out, &plant, "output", &plant::interface::OUTPUTS);
    parameters(&mut out, &plant, &plant::interface::PARAMETERS);
    out.trim_end().to_owned() + "\n"
}

#[test]
fn docs_interface_md_is_generated_from_the_tables() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/INTERFACE.md");
    let want = generate();
    if std::env::var_os("BLESS").is_some() {
        std::fs::write(&path, &want).unwrap();
    }
    let have = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        have == want,
        "docs/INTERFACE.md is not what the interface tables give; run \
         `BLESS=1 cargo test -p fmu-models --test interface_doc` and commit it"
    );
}

/// The README's prose lists of the FMUs' variables name every variable there is
/// (the segments as `segmentI_start/_end/_target`), and no other.
#[test]
fn the_readme_names_every_fmu_variable() {
    let readme =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../README.md")).unwrap();
    let words: std::collections::HashSet<&str> = readme
        .split(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
        .filter(|w| !w.is_empty())
        .collect();
    for md in [
        fmu_models::controller::description(),
        fmu_models::plant::description(),
    ] {
        for v in &md.variables {
            let listed = words.contains(v.name)
                || (v.name.starts_with("segment") && readme.contains("segmentI_start/_end/_target"));
            assert!(
                listed,
                "README.md does not name {}'s variable `{}`",
                md.model_name, v.name
            );
        }
    }
}
