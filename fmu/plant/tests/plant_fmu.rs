//! The plant FMU through its C ABI steps exactly as the plant crate does.

use std::sync::OnceLock;

use fmu_import::Fmu;
use plant::{Friction, Plant, PlantConfig};

fn fmu_dir() -> &'static std::path::Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| {
        let deps = std::env::current_exe().unwrap().parent().unwrap().to_owned();
        let so = deps.join("libPendubotPlant.so");
        let md = fmu_models::plant::description();
        fmu_import::unpacked_from_library(&modeldesc::xml::write(&md), md.model_identifier, &so).unwrap()
    })
    .path()
}

#[test]
fn steps_equal_the_plant_crate_to_the_bit_with_friction_and_a_torque_limit() {
    let fmu = Fmu::load(fmu_dir()).unwrap();
    let mut c = fmu.instantiate("plant", false).unwrap();
    c.setup_experiment(0.0, None).unwrap();
    c.enter_initialization_mode().unwrap();
    let set = |c: &mut fmu_import::Instance, name: &str, v: f64| {
        c.set_real(&[fmu.real_vr(name).unwrap()], &[v]).unwrap()
    };
    set(&mut c, "viscous1", 0.01);
    set(&mut c, "coulomb2", 0.002);
    set(&mut c, "torque_limit", 0.3);
    set(&mut c, "theta1_initial", 1.4);
    c.set_integer(&[fmu.integer_vr("substeps").unwrap()], &[7])
        .unwrap();
    c.exit_initialization_mode().unwrap();

    let mut initial_state = PlantConfig::default().initial_state;
    initial_state[0] = 1.4;
    let config = PlantConfig {
        friction: Friction {
            viscous: [0.01, 0.0],
            coulomb: [0.0, 0.002],
            ..Friction::default()
        },
        torque_limit: Some(0.3),
        initial_state,
        substeps: 7,
        ..PlantConfig::default()
    };
    let mut reference = Plant::new(config).unwrap();

    let inputs = [
        fmu.real_vr("tau1").unwrap(),
        fmu.real_vr("tau2_disturbance").unwrap(),
    ];
    let outputs: Vec<u32> = ["theta1", "theta2", "omega1", "omega2", "energy"]
        .iter()
        .map(|n| fmu.real_vr(n).unwrap())
        .collect();
    let mut y = [0.0; 5];
    for k in 0..5000u64 {
        let (tau1, tau2) = (
            0.5 * ((k as f64) * 0.003).sin(),
            if k % 1000 < 200 { 0.05 } else { 0.0 },
        );
        c.set_real(&inputs, &[tau1, tau2]).unwrap();
        c.do_step(adrc::sample_instant(k, 1e-3), 1e-3).unwrap();
        reference.advance(tau1, tau2, 1e-3);
        c.get_real(&outputs, &mut y).unwrap();
        let x = reference.state();
        assert_eq!(
            y.map(f64::to_bits),
            [x[0], x[1], x[2], x[3], reference.energy()].map(f64::to_bits),
            "k = {k}"
        );
    }
}

#[test]
fn non_finite_inputs_and_bad_parameters_are_refused() {
    let fmu = Fmu::load(fmu_dir()).unwrap();
    let mut c = fmu.instantiate("nan", false).unwrap();
    c.enter_initialization_mode().unwrap();
    c.exit_initialization_mode().unwrap();
    c.set_real(&[fmu.real_vr("tau1").unwrap()], &[f64::NAN]).unwrap();
    let err = c.do_step(0.0, 1e-3).unwrap_err();
    assert!(err.message.contains("`tau1` is not finite"), "{}", err.message);

    for bad in [0, -3, 1001, i32::MAX] {
        let mut c = fmu.instantiate("param", false).unwrap();
        c.enter_initialization_mode().unwrap();
        c.set_integer(&[fmu.integer_vr("substeps").unwrap()], &[bad])
            .unwrap();
        let err = c.exit_initialization_mode().unwrap_err();
        assert!(
            err.message.contains("`substeps` must be from 1 to 1000"),
            "{bad}: {}",
            err.message
        );
    }
    let mut c = fmu.instantiate("param", false).unwrap();
    c.enter_initialization_mode().unwrap();
    c.set_integer(&[fmu.integer_vr("substeps").unwrap()], &[1000])
        .unwrap();
    c.exit_initialization_mode().unwrap();
}
