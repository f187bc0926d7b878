//! The plant FMU through its C ABI steps exactly as the plant crate does.

mod common;

use fmu_import::Fmu;
use plant::{Friction, Plant, PlantConfig};

fn fmu_dir() -> &'static std::path::Path {
    common::fmu_dir()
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

#[test]
fn any_positive_step_is_taken_whole_and_the_time_is_t_plus_h() {
    let fmu = Fmu::load(fmu_dir()).unwrap();
    let mut c = fmu.instantiate("variable", false).unwrap();
    c.setup_experiment(1.0, None).unwrap();
    c.enter_initialization_mode().unwrap();
    c.exit_initialization_mode().unwrap();
    let mut reference = Plant::new(PlantConfig::default()).unwrap();
    let tau1 = fmu.real_vr("tau1").unwrap();
    let outputs: Vec<u32> = ["theta1", "theta2", "omega1", "omega2"]
        .iter()
        .map(|n| fmu.real_vr(n).unwrap())
        .collect();
    let mut t = 1.0;
    for (i, h) in [1e-3, 0.5e-3, 1.5e-3, 0.0123, 1e-3 * (1.0 + 1e-6)]
        .into_iter()
        .enumerate()
    {
        let u = 0.1 * (i as f64 + 1.0);
        c.set_real(&[tau1], &[u]).unwrap();
        c.do_step(t, h).unwrap();
        reference.advance(u, 0.0, h);
        t += h;
        let mut y = [0.0; 4];
        c.get_real(&outputs, &mut y).unwrap();
        assert_eq!(
            y.map(f64::to_bits),
            reference.state().map(f64::to_bits),
            "h = {h}"
        );
        assert_eq!(
            fmu_export::conformance::last_successful_time(&c)
                .unwrap()
                .to_bits(),
            t.to_bits()
        );
    }
}

/// Parameters and initial states that would give non-finite outputs (the
/// issue's lc2 = 1e200: energy NaN; omega1_initial = 1e200: energy infinite) are
/// refused at fmi2ExitInitializationMode, naming the variable; the largest ones in
/// range give finite outputs.
#[test]
fn parameters_that_would_give_non_finite_outputs_are_refused() {
    let fmu = Fmu::load(fmu_dir()).unwrap();
    for (name, v) in [
        ("lc2", 1e200),
        ("omega1_initial", 1e200),
        ("m2", 1e308),
        ("coulomb_velocity", 0.0),
    ] {
        let mut c = fmu.instantiate("absurd", false).unwrap();
        c.setup_experiment(0.0, None).unwrap();
        c.enter_initialization_mode().unwrap();
        c.set_real(&[fmu.real_vr(name).unwrap()], &[v]).unwrap();
        assert!(c.exit_initialization_mode().is_err(), "{name} = {v}");
        let message = fmu_export::conformance::last_message(&c);
        assert!(message.contains(&format!("`{name}`")), "{name}: {message}");
    }
    let mut c = fmu.instantiate("edge", false).unwrap();
    c.setup_experiment(0.0, None).unwrap();
    c.enter_initialization_mode().unwrap();
    for p in &plant::interface::PARAMETERS {
        if let Some((_, max)) = p.range.bounds() {
            if p.kind == adrc::interface::Kind::Real {
                c.set_real(&[fmu.real_vr(p.name).unwrap()], &[max]).unwrap();
            }
        }
    }
    c.exit_initialization_mode().unwrap();
    let outputs: Vec<u32> = plant::interface::OUTPUTS
        .iter()
        .map(|s| fmu.real_vr(s.name).unwrap())
        .collect();
    let mut y = [0.0; 5];
    c.get_real(&outputs, &mut y).unwrap();
    assert!(y.iter().all(|v| v.is_finite()), "{y:?}");
}
