//! The reproductions of the issue "Hostile input never hangs, panics or poisons"
//! against the controller FMU through its C ABI: each is refused at once with
//! fmi2Error and a logged reason naming the variable (never fmi2Fatal, never a
//! hang), no fmi2OK output is non-finite, and after a refused sample the master
//! can go on (from an FMU state taken before it) bit-identically to a run that
//! never saw it.

mod common;

use std::f64::consts::FRAC_PI_2;
use std::sync::mpsc;
use std::time::Duration;

use fmu_export::conformance::last_message;
use fmu_import::{Instance, Status};

/// Runs `f` on a thread and fails if it takes longer than 20 s (a hang).
fn within_watchdog<T: Send + 'static>(what: &str, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(Duration::from_secs(20))
        .unwrap_or_else(|_| panic!("{what}: no answer within 20 s (a hang)"))
}

fn vr(c: &Instance, name: &str) -> u32 {
    c.fmu().real_vr(name).unwrap()
}

/// Instantiates, sets the Reals `params` in initialization mode, and returns the
/// instance with the result of fmi2ExitInitializationMode and its last message.
fn with_parameters(params: &'static [(&'static str, f64)]) -> (Result<(), Status>, String) {
    within_watchdog("exit initialization", move || {
        let mut c = common::fmu().instantiate("hostile", false).unwrap();
        c.setup_experiment(0.0, None).unwrap();
        c.enter_initialization_mode().unwrap();
        for (name, v) in params {
            c.set_real(&[vr(&c, name)], &[*v]).unwrap();
        }
        let r = c.exit_initialization_mode().map_err(|e| e.status);
        (r, last_message(&c))
    })
}

#[test]
fn absurd_parameters_are_refused_at_once_naming_the_variable() {
    for (params, name) in [
        (&[("g", 1e308)][..], "`g`"),
        (&[("l1", 1e200), ("lc1", 1e200)][..], "`l1`"),
        (&[("sample_time", 1e-300)][..], "`sample_time`"),
        (&[("sample_time", 1e300)][..], "`sample_time`"),
        (&[("omega_c", 1e100)][..], "`omega_c`"),
        (&[("omega_o", 1e200)][..], "`omega_o`"),
        (&[("omega_o", 5000.0)][..], "`omega_o`"),
        (&[("segment1_end", 3.5 + 1e-9)][..], "`segment1_end`"),
    ] {
        let (result, message) = with_parameters(params);
        assert_eq!(result, Err(Status::Error), "{params:?}");
        assert!(message.contains(name), "{params:?}: {message}");
    }
}

#[test]
fn an_output_read_in_initialization_mode_with_absurd_parameters_is_an_error() {
    let message = within_watchdog("get in initialization mode", || {
        let mut c = common::fmu().instantiate("init-get", false).unwrap();
        c.setup_experiment(0.0, None).unwrap();
        c.enter_initialization_mode().unwrap();
        c.set_real(&[vr(&c, "l1"), vr(&c, "lc1")], &[1e200, 1e200])
            .unwrap();
        let mut y = [0.0];
        let err = c.get_real(&[vr(&c, "tau1")], &mut y).unwrap_err();
        assert_eq!(err.status, Status::Error);
        last_message(&c)
    });
    assert!(message.contains("`l1`"), "{message}");
}

fn started(name: &str, torque_limit: f64) -> Instance {
    let mut c = common::fmu().instantiate(name, false).unwrap();
    c.setup_experiment(0.0, None).unwrap();
    c.enter_initialization_mode().unwrap();
    c.set_real(&[vr(&c, "torque_limit")], &[torque_limit]).unwrap();
    c.exit_initialization_mode().unwrap();
    c
}

fn honest(k: u64) -> [f64; 2] {
    [
        FRAC_PI_2 + 1e-3 * (k as f64 * 0.01).sin(),
        1e-3 * (k as f64 * 0.02).cos(),
    ]
}

/// One sample: set θ, read the five outputs, step. The outputs' bits.
fn sample(c: &mut Instance, k: u64, theta: [f64; 2]) -> Result<[u64; 5], Status> {
    let inputs = [vr(c, "theta1"), vr(c, "theta2")];
    let outputs = adrc::interface::OUTPUTS.map(|s| vr(c, s.name));
    c.set_real(&inputs, &theta).map_err(|e| e.status)?;
    let mut y = [0.0; 5];
    c.get_real(&outputs, &mut y).map_err(|e| e.status)?;
    assert!(
        y.iter().all(|v| v.is_finite()),
        "fmi2OK with a non-finite output: {y:?}"
    );
    c.do_step(k as f64 * 1e-3, 1e-3).map_err(|e| e.status)?;
    Ok(y.map(f64::to_bits))
}

/// θ = 1e300 or 1e308 (with and without a torque limit) is refused with
/// fmi2Error — never fmi2Fatal, never a non-finite fmi2OK output — and after
/// fmi2SetFMUstate to the state before it, every sample equals a clean run's.
#[test]
fn an_absurd_measurement_is_refused_and_poisons_nothing() {
    for limit in [0.0, 2.0] {
        for bad in [[1e300, honest(3)[1]], [1e308, 1e308], [honest(3)[0], -1e300]] {
            let mut hostile = started("hostile", limit);
            let mut clean = started("clean", limit);
            for k in 0..3 {
                assert_eq!(
                    sample(&mut hostile, k, honest(k)),
                    sample(&mut clean, k, honest(k))
                );
            }
            let before = hostile.get_state().unwrap();
            for _ in 0..3 {
                let r = within_watchdog("a refused sample", {
                    // The instance is moved into the watchdog and back.
                    let mut c = std::mem::replace(&mut hostile, started("spare", limit));
                    move || {
                        let r = sample(&mut c, 3, bad);
                        (r, c)
                    }
                });
                hostile = r.1;
                assert_eq!(r.0, Err(Status::Error), "{bad:?}");
                assert!(
                    last_message(&hostile).contains("four turns"),
                    "{}",
                    last_message(&hostile)
                );
                hostile.set_state(&before).unwrap();
            }
            for k in 3..2000 {
                assert_eq!(
                    sample(&mut hostile, k, honest(k)),
                    sample(&mut clean, k, honest(k)),
                    "sample {k}"
                );
            }
            hostile.free_state(before).unwrap();
        }
    }
}
