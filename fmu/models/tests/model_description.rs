//! modelDescription.xml read back agrees with the variable table it came from.

use modeldesc::{xml, Causality, ModelDescription, Start, VarType};

fn check_round_trip(md: &ModelDescription) {
    md.check().unwrap();
    let text = xml::write(md);
    let read = xml::read(&text).unwrap();
    assert_eq!(read.fmi_version, "2.0");
    assert_eq!(read.model_name, md.model_name);
    assert_eq!(read.model_identifier, md.model_identifier);
    assert_eq!(read.guid, md.guid());
    assert_eq!(read.variables.len(), md.variables.len());
    for (v, r) in md.variables.iter().zip(&read.variables) {
        assert_eq!(r.name, v.name);
        assert_eq!(r.value_reference, v.value_reference, "{}", v.name);
        assert_eq!(r.var_type, v.var_type().element(), "{}", v.name);
        assert_eq!(r.causality, v.causality.as_str(), "{}", v.name);
        assert_eq!(r.variability, v.variability.as_str(), "{}", v.name);
        assert_eq!(r.initial.as_deref(), v.initial.map(|i| i.as_str()), "{}", v.name);
        assert_eq!(r.unit.as_deref(), v.unit, "{}", v.name);
        match &v.bounds {
            Some(b) => {
                let min: f64 = r.min.as_ref().unwrap().parse().unwrap();
                let max: f64 = r.max.as_ref().unwrap().parse().unwrap();
                assert_eq!((min, max), (b.min, b.max), "{}", v.name);
            }
            None => assert_eq!((&r.min, &r.max), (&None, &None), "{}", v.name),
        }
        match v.start {
            Start::Real(x) => {
                let back: f64 = r.start.as_ref().unwrap().parse().unwrap();
                assert_eq!(back.to_bits(), x.to_bits(), "{}", v.name);
            }
            Start::Integer(x) => assert_eq!(r.start.as_ref().unwrap(), &x.to_string()),
            Start::Boolean(x) => assert_eq!(r.start.as_ref().unwrap(), &x.to_string()),
            Start::RealCalculated => assert_eq!(r.start, None, "{}", v.name),
        }
        if let Some(unit) = &r.unit {
            assert!(read.units.contains(unit), "unit {unit} declared");
        }
    }
    // Value references are unique per type (no validator checks that).
    for ty in ["Real", "Integer", "Boolean"] {
        let mut vrs: Vec<u32> = read
            .variables
            .iter()
            .filter(|v| v.var_type == ty)
            .map(|v| v.value_reference)
            .collect();
        let n = vrs.len();
        vrs.sort_unstable();
        vrs.dedup();
        assert_eq!(vrs.len(), n, "{ty} value references unique");
    }
    // ModelStructure: every output, in order, with the indices of its inputs.
    let outputs: Vec<_> = md
        .variables
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Output)
        .collect();
    assert_eq!(read.outputs.len(), outputs.len());
    for ((i, v), u) in outputs.iter().zip(&read.outputs) {
        assert_eq!(u.index, i + 1);
        let deps: Vec<&str> = u
            .dependencies
            .as_ref()
            .unwrap()
            .iter()
            .map(|d| read.variables[d - 1].name.as_str())
            .collect();
        assert_eq!(deps, v.depends_on, "{}", v.name);
        for d in u.dependencies.as_ref().unwrap() {
            assert_eq!(read.variables[d - 1].causality, "input");
        }
    }
    let initial: Vec<usize> = read.initial_unknowns.iter().map(|u| u.index).collect();
    assert_eq!(initial, outputs.iter().map(|(i, _)| i + 1).collect::<Vec<_>>());
    assert_eq!(
        read.log_categories,
        fmu_export::LOG_CATEGORIES
            .iter()
            .map(|c| c.name.to_string())
            .collect::<Vec<_>>()
    );
    let de = md.default_experiment;
    assert_eq!(
        read.default_experiment,
        Some((de.start_time, de.stop_time, de.step_size))
    );
}

#[test]
fn the_controller_description_reads_back_as_its_table() {
    let md = fmu_models::controller::description();
    check_round_trip(&md);
    assert_eq!(md.default_experiment.stop_time, 50.0);
    assert_eq!(md.default_experiment.step_size, 0.001);
    let read = xml::read(&xml::write(&md)).unwrap();
    let tau1 = read
        .outputs
        .iter()
        .find(|u| read.variables[u.index - 1].name == "tau1")
        .unwrap();
    let names: Vec<&str> = tau1
        .dependencies
        .as_ref()
        .unwrap()
        .iter()
        .map(|d| read.variables[d - 1].name.as_str())
        .collect();
    assert!(names.contains(&"theta1") && names.contains(&"theta2"));
    for name in ["theta1", "theta2"] {
        assert_eq!(md.by_name(name).unwrap().causality, Causality::Input);
    }
    for name in [
        "tau1",
        "flat_output",
        "flat_reference",
        "tracking_error",
        "disturbance_estimate",
    ] {
        assert_eq!(md.by_name(name).unwrap().causality, Causality::Output);
    }
    assert_eq!(
        md.by_name("eso_extended_states").unwrap().var_type(),
        VarType::Integer
    );
    assert_eq!(
        md.by_name("external_reference").unwrap().var_type(),
        VarType::Boolean
    );
}

#[test]
fn the_plant_description_reads_back_as_its_table() {
    let md = fmu_models::plant::description();
    check_round_trip(&md);
    for name in ["tau1", "tau2_disturbance"] {
        assert_eq!(md.by_name(name).unwrap().causality, Causality::Input);
    }
    for name in ["theta1", "theta2", "omega1", "omega2", "energy"] {
        let v = md.by_name(name).unwrap();
        assert_eq!(v.causality, Causality::Output);
        assert!(v.depends_on.is_empty(), "{name} has no direct feedthrough");
    }
    assert_eq!(md.by_name("substeps").unwrap().var_type(), VarType::Integer);
}

#[test]
fn the_documentation_lists_every_variable_and_the_semantics() {
    let md = fmu_models::controller::description();
    let html = modeldesc::html::write(&md);
    for v in &md.variables {
        assert!(html.contains(&format!("<code>{}</code>", v.name)), "{}", v.name);
    }
    assert!(html.contains("Lockstep semantics"));
    assert!(html.contains(&md.guid()));
    // Both FMUs document state Error from the guard's own table.
    let plant = modeldesc::html::write(&fmu_models::plant::description());
    for html in [&html, &plant] {
        assert!(html.contains(&fmu_export::state::error_state_documentation()));
    }
}
