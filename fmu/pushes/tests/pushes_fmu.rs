//! The pushes FMU through its C ABI gives `plant::disturbance::torque_at` at its
//! time to the bit.

mod common;

use plant::disturbance::{paper_pulses, torque_at, Pulse};

/// 50 s at 1 ms as a master steps it (t += h, the FMU's time checked against
/// the sample instants): after initialisation the pushes at 0, after each step
/// those at its end, t_k = `adrc::sample_instant(k, 1e-3)`, which is the FMU's
/// time (fmi2GetRealStatus's last successful time) to the bit.
#[test]
fn the_output_is_torque_at_of_the_paper_pulses_at_the_fmus_time() {
    let fmu = common::fmu();
    let mut c = fmu.instantiate("pushes", false).unwrap();
    c.setup_experiment(0.0, Some(50.0)).unwrap();
    c.enter_initialization_mode().unwrap();
    c.exit_initialization_mode().unwrap();
    let out = [fmu.real_vr("tau2_disturbance").unwrap()];
    let pulses = paper_pulses();
    let mut y = [f64::NAN];
    let (mut t, mut active) = (0.0, 0u32);
    for k in 0..=50_000u64 {
        c.get_real(&out, &mut y).unwrap();
        let t_k = adrc::sample_instant(k, 1e-3);
        assert_eq!(y[0].to_bits(), torque_at(&pulses, t_k).to_bits(), "k = {k}");
        if k > 0 {
            let time = fmu_export::conformance::last_successful_time(&c).unwrap();
            assert_eq!(time.to_bits(), t_k.to_bits(), "k = {k}");
        }
        active += u32::from(y[0] != 0.0);
        if k < 50_000 {
            c.do_step(t, 1e-3).unwrap();
            t += 1e-3;
        }
    }
    // Two pulses of 0.2 s at 1 ms.
    assert_eq!(active, 400);
    assert_eq!(torque_at(&pulses, 0.0).to_bits(), (-0.0f64).to_bits());
}

/// Other pulses, a scale, a step of several samples and an FMU state.
#[test]
fn parameters_scale_multi_sample_steps_and_states() {
    let fmu = common::fmu();
    let mut c = fmu.instantiate("params", false).unwrap();
    c.setup_experiment(0.0, None).unwrap();
    c.enter_initialization_mode().unwrap();
    let pulses = [
        Pulse {
            start: 0.0,
            duration: 0.0105,
            torque: 0.3,
        },
        Pulse {
            start: 0.005,
            duration: 0.02,
            torque: -0.125,
        },
    ];
    for (i, p) in pulses.iter().enumerate() {
        for (field, v) in [("start", p.start), ("duration", p.duration), ("torque", p.torque)] {
            let name = format!("pulse{}_{field}", i + 1);
            c.set_real(&[fmu.real_vr(&name).unwrap()], &[v]).unwrap();
        }
    }
    c.exit_initialization_mode().unwrap();
    let (scale, out) = (
        fmu.real_vr("scale").unwrap(),
        fmu.real_vr("tau2_disturbance").unwrap(),
    );
    c.set_real(&[scale], &[0.5]).unwrap();
    let mut y = [0.0];
    let mut k = 0u64;
    let mut saved = None;
    for n in [1u64, 3, 2, 7, 1, 20] {
        c.get_real(&[out], &mut y).unwrap();
        let want = 0.5 * torque_at(&pulses, adrc::sample_instant(k, 1e-3));
        assert_eq!(y[0].to_bits(), want.to_bits(), "k = {k}");
        if k == 4 {
            saved = Some(c.get_state().unwrap());
        }
        c.do_step(adrc::sample_instant(k, 1e-3), n as f64 * 1e-3).unwrap();
        k += n;
    }
    c.set_state(saved.as_ref().unwrap()).unwrap();
    c.get_real(&[out], &mut y).unwrap();
    assert_eq!(y[0].to_bits(), (0.5 * torque_at(&pulses, 4e-3)).to_bits());
    c.set_real(&[scale], &[f64::NAN]).unwrap();
    let err = c.get_real(&[out], &mut y).unwrap_err();
    assert!(err.message.contains("`scale` is not finite"), "{}", err.message);
}

#[test]
fn bad_pulses_are_refused_naming_the_variable() {
    let fmu = common::fmu();
    for (name, bad) in [
        ("pulse1_duration", 0.0),
        ("pulse2_start", f64::NAN),
        ("sample_time", -1.0),
    ] {
        let mut c = fmu.instantiate("bad", false).unwrap();
        c.enter_initialization_mode().unwrap();
        c.set_real(&[fmu.real_vr(name).unwrap()], &[bad]).unwrap();
        assert!(c.exit_initialization_mode().is_err(), "{name}");
        let message = fmu_export::conformance::last_message(&c);
        assert!(message.contains(&format!("`{name}`")), "{name}: {message}");
    }
}
