//! The reproductions of "hostile input never hangs, panics or poisons" on the
//! service's side, against the `pendubot-adrc-service` binary over both
//! transports: absurd reset parameters are refused at once naming the key (and
//! leave every instance served), and no refused step poisons a session: the next
//! honest step gives the bits of a session that never saw the bad one.

mod common;

use std::f64::consts::FRAC_PI_2;
use std::time::{Duration, Instant};

use adrc::interface::{MAX_ABS_ANGLE, OUTPUT_COUNT};
use adrc::{sample_instant, Controller, ControllerConfig, Measurement, Schedule};
use common::{on_iceoryx2, Server, Target};
use service::wire::StepRequest;
use service::{ResetParameters, ServiceClient, Status};

const TIMEOUT: Duration = Duration::from_secs(2);

/// The reset of the issue: a gravity of 1e308.
const HUGE_GRAVITY: &[u8] = br#"{"controller":{"model":{"g":1e308}}}"#;

/// The bits of a reply's five reals.
fn bits(r: &service::StepReply) -> [u64; OUTPUT_COUNT] {
    r.signals().map(f64::to_bits)
}

/// An honest session of `steps` on `instance`, checked bit for bit against the
/// controller in process.
fn honest(target: &Target, instance: &str, steps: u64) {
    let mut client = target.client(instance, TIMEOUT);
    client.reset(&ResetParameters::default()).unwrap();
    let c = ControllerConfig::default();
    let mut reference = Controller::new(&c, Schedule::paper(&c.model.betas())).unwrap();
    for k in 0..steps {
        let (a, b) = (FRAC_PI_2 + 0.01 * (k as f64 * 0.01).sin(), 0.002);
        let got = client.step(k, sample_instant(k, 1e-3), a, b).unwrap();
        let want = reference.step(Measurement { theta1: a, theta2: b }).unwrap();
        assert_eq!(
            bits(&got),
            want.to_array().map(f64::to_bits),
            "{instance}, k = {k}"
        );
    }
}

/// Two resets with g = 1e308 from two connections at once: each is answered at
/// once with invalid_parameters naming controller.model.g, and afterwards the
/// server answers every instance.
fn two_huge_gravities(target: Target) {
    let server = Server::start(&target, &["a", "b", "c"], &[]);
    let refusals: Vec<_> = ["a", "b"]
        .into_iter()
        .map(|instance| {
            let target = target.clone();
            std::thread::spawn(move || {
                let mut t = target.transport(instance, TIMEOUT).unwrap();
                let started = Instant::now();
                let r = t.reset(HUGE_GRAVITY).expect("a reply within the timeout");
                (instance, r, started.elapsed())
            })
        })
        .collect();
    for handle in refusals {
        let (instance, r, took) = handle.join().unwrap();
        assert_eq!(
            Status::from_code(r.status),
            Some(Status::InvalidParameters),
            "{instance}: {r:?}"
        );
        assert!(
            r.message.contains("controller.model.g"),
            "{instance}: {}",
            r.message
        );
        assert!(took < Duration::from_secs(1), "{instance}: took {took:?}");
    }
    for instance in ["a", "b", "c"] {
        honest(&target, instance, 300);
    }
    let (status, _) = server.terminate();
    assert!(status.success(), "{status}");
}

#[test]
fn zenoh_two_huge_gravities_leave_every_instance_served() {
    two_huge_gravities(Target::zenoh());
}

#[test]
fn iceoryx2_two_huge_gravities_leave_every_instance_served() {
    on_iceoryx2(two_huge_gravities);
}

/// The resets of the issue that are far outside any Pendubot: each refused at
/// once with invalid_parameters naming the key, the running session kept.
fn absurd_resets(target: Target) {
    let server = Server::start(&target, &["rig"], &[]);
    let mut client = target.client("rig", TIMEOUT);
    client.reset(&ResetParameters::default()).unwrap();
    client.step(0, 0.0, FRAC_PI_2, 0.0).unwrap();
    let t = client.transport_mut();
    for (payload, key) in [
        (HUGE_GRAVITY, "controller.model.g"),
        (br#"{"controller":{"sample_time":1e300}}"#.as_slice(), "controller.sample_time"),
        (br#"{"controller":{"control":{"omega_c":1e100}}}"#, "controller.control.omega_c"),
        (br#"{"controller":{"luenberger":{"omega_o":1e200}}}"#, "controller.luenberger.omega_o"),
        (
            br#"{"controller":{"discretisation":"zero_order_hold","sample_time":1e100}}"#,
            "controller.sample_time",
        ),
        (
            br#"{"trajectory":{"initial":0,"segments":[{"start":0,"end":1e-300,"target":-0.3}]}}"#,
            "trajectory.segments[0]",
        ),
        (br#"{"controller":{"model":{"l1":1e200,"lc1":1e200}}}"#, "controller.model.l1"),
        // In range, but the core panics building it (reported): still a refusal,
        // and the instance serves on.
        (
            br#"{"controller":{"discretisation":"zero_order_hold","eso":{"alpha1":100,"extended_states":12}}}"#,
            "controller",
        ),
    ] {
        let started = Instant::now();
        let r = t.reset(payload).unwrap();
        let took = started.elapsed();
        let text = String::from_utf8_lossy(payload);
        assert_eq!(Status::from_code(r.status), Some(Status::InvalidParameters), "{text}: {r:?}");
        assert!(r.message.contains(key), "{text}: {}", r.message);
        // At once (a panic's backtrace, when RUST_BACKTRACE asks for one, takes
        // a while to print in a debug build).
        assert!(took < Duration::from_secs(3), "{text}: took {took:?}");
    }
    // The session before them goes on.
    assert_eq!(client.step(1, 1e-3, FRAC_PI_2, 0.0).unwrap().status, 0);
    drop(client);
    let (status, _) = server.terminate();
    assert!(status.success(), "{status}");
}

#[test]
fn zenoh_absurd_resets_are_refused_naming_the_key() {
    absurd_resets(Target::zenoh());
}

#[test]
fn iceoryx2_absurd_resets_are_refused_naming_the_key() {
    on_iceoryx2(absurd_resets);
}

/// Every kind of refused step, with the status it must get. `k` is the expected
/// sample index, `t` its time.
fn bad_steps(k: u64) -> Vec<(StepRequest, Status)> {
    let t = sample_instant(k, 1e-3);
    let at = |theta1: f64, theta2: f64| StepRequest {
        seq: k,
        t,
        theta1,
        theta2,
    };
    let beyond = MAX_ABS_ANGLE * (1.0 + 1e-12);
    vec![
        (at(1e308, 1e308), Status::NonFiniteInput),
        (at(1e300, 0.0), Status::NonFiniteInput),
        (at(FRAC_PI_2, -1e300), Status::NonFiniteInput),
        (at(beyond, 0.0), Status::NonFiniteInput),
        (at(FRAC_PI_2, -beyond), Status::NonFiniteInput),
        (at(f64::MAX, f64::MIN), Status::NonFiniteInput),
        (at(f64::NAN, 0.0), Status::NonFiniteInput),
        (at(FRAC_PI_2, f64::NEG_INFINITY), Status::NonFiniteInput),
        (
            StepRequest {
                t: f64::NAN,
                ..at(FRAC_PI_2, 0.0)
            },
            Status::NonFiniteInput,
        ),
        (
            StepRequest {
                t: f64::INFINITY,
                ..at(FRAC_PI_2, 0.0)
            },
            Status::NonFiniteInput,
        ),
        (
            StepRequest {
                t: 1e300,
                ..at(FRAC_PI_2, 0.0)
            },
            Status::BadTime,
        ),
        (
            StepRequest {
                t: -t - 1.0,
                ..at(FRAC_PI_2, 0.0)
            },
            Status::BadTime,
        ),
        (
            StepRequest {
                seq: k + 1,
                ..at(FRAC_PI_2, 0.0)
            },
            Status::OutOfSequence,
        ),
        (
            StepRequest {
                seq: u64::MAX,
                ..at(1e308, 1e308)
            },
            Status::OutOfSequence,
        ),
    ]
}

/// A session with a torque limit of 2 N·m: honest steps 0–2 upright, then at
/// every sample from 3 on each kind of refused step before the honest one. Every
/// refusal has its status and no signal; every honest step has the bits of the
/// controller in process that saw only the honest steps. Hostile resets in
/// between are refused and keep the session too.
fn no_poison(target: Target) {
    let server = Server::start(&target, &["rig"], &[]);
    let mut client: ServiceClient = target.client("rig", TIMEOUT);
    let config = ControllerConfig {
        torque_limit: Some(2.0),
        ..ControllerConfig::default()
    };
    client
        .reset(&ResetParameters {
            controller: Some(config.clone()),
            ..ResetParameters::default()
        })
        .unwrap();
    let mut reference = Controller::new(&config, Schedule::paper(&config.model.betas())).unwrap();
    let mut honest_step = |client: &mut ServiceClient, k: u64| {
        let (a, b) = if k < 3 {
            (FRAC_PI_2, 0.0)
        } else {
            (FRAC_PI_2 + 0.05 * (k as f64 * 0.02).sin(), -0.01)
        };
        let got = client.step(k, sample_instant(k, 1e-3), a, b).unwrap();
        let want = reference.step(Measurement { theta1: a, theta2: b }).unwrap();
        assert_eq!(bits(&got), want.to_array().map(f64::to_bits), "k = {k}");
    };
    for k in 0..3 {
        honest_step(&mut client, k);
    }
    for k in 3..60 {
        for (bad, status) in bad_steps(k) {
            let r = client.step_unchecked(&bad).unwrap();
            assert_eq!(r.status(), Some(status), "k = {k}: {bad:?}");
            assert_eq!(r.seq, bad.seq);
            assert_eq!(r.signals(), [0.0; OUTPUT_COUNT], "k = {k}: {bad:?}");
        }
        if k % 10 == 0 {
            let r = client.transport_mut().reset(HUGE_GRAVITY).unwrap();
            assert_eq!(Status::from_code(r.status), Some(Status::InvalidParameters));
        }
        honest_step(&mut client, k);
    }
    drop(client);
    let (status, _) = server.terminate();
    assert!(status.success(), "{status}");
}

#[test]
fn zenoh_a_session_cannot_be_poisoned() {
    no_poison(Target::zenoh());
}

#[test]
fn iceoryx2_a_session_cannot_be_poisoned() {
    on_iceoryx2(no_poison);
}

/// iceoryx2 clients that send a request and vanish before the reply (killed,
/// or dropping their ports): the server's reply has no one to go to, and it
/// must go on serving every other client.
#[test]
fn iceoryx2_clients_that_vanish_leave_the_server_serving() {
    use iceoryx2::prelude::*;
    use service::iox::{service_name, Iceoryx2Options, ResetClientPort, StepClientPort};
    use service::wire::names;

    on_iceoryx2(|target| {
        let Target::Iceoryx2(prefix) = &target else {
            unreachable!()
        };
        let server = Server::start(&target, &["rig"], &[]);
        let options = Iceoryx2Options {
            prefix: Some(prefix.clone()),
            busy_poll: false,
        };
        for round in 0..40 {
            let node = options.node("vanishing-client").unwrap();
            let notify = |name: &str| {
                let n = node
                    .service_builder(&service_name(name).unwrap())
                    .event()
                    .open()
                    .unwrap()
                    .notifier_builder()
                    .create()
                    .unwrap();
                n.notify().unwrap();
            };
            if round % 2 == 0 {
                let step: StepClientPort = node
                    .service_builder(&service_name(&names::step("rig")).unwrap())
                    .request_response::<StepRequest, service::StepReply>()
                    .open()
                    .unwrap()
                    .client_builder()
                    .create()
                    .unwrap();
                for seq in 0..3 {
                    let pending = step
                        .send_copy(StepRequest {
                            seq,
                            t: sample_instant(seq, 1e-3),
                            theta1: FRAC_PI_2,
                            theta2: 0.0,
                        })
                        .unwrap();
                    drop(pending);
                }
                notify(&names::step("rig"));
            } else {
                let reset: ResetClientPort = node
                    .service_builder(&service_name(&names::reset("rig")).unwrap())
                    .request_response::<[u8], [u8]>()
                    .open()
                    .unwrap()
                    .client_builder()
                    .initial_max_slice_len(4096)
                    .allocation_strategy(AllocationStrategy::PowerOfTwo)
                    .create()
                    .unwrap();
                let payload = HUGE_GRAVITY;
                let request = reset.loan_slice_uninit(payload.len()).unwrap();
                let pending = request.write_from_slice(payload).send().unwrap();
                drop(pending);
                notify(&names::reset("rig"));
            }
            // Gone: ports and node dropped, the request unanswered.
        }
        std::thread::sleep(Duration::from_millis(200));
        honest(&target, "rig", 300);
        let (status, _) = server.terminate();
        assert!(status.success(), "{status}");
    });
}

/// A reset the controller core does not return from (reported: nalgebra's
/// matrix exponential, for the exact discretisation of an ESO whose gains
/// overflow, squares u64::MAX times), sent to two instances from two
/// connections: each is refused once its build has run for
/// `session::RESET_BUILD_TIMEOUT`, and meanwhile the server answers every other
/// instance and the running session of the instance itself. Until the stuck
/// build ends (here: never), that instance refuses its resets at once.
fn a_reset_that_never_returns(target: Target) {
    let server = Server::start(&target, &["a", "b", "c"], &[]);
    // A session on `a`, 10 samples in.
    let mut a = target.client("a", TIMEOUT);
    a.reset(&ResetParameters::default()).unwrap();
    let c = ControllerConfig::default();
    let mut reference = Controller::new(&c, Schedule::paper(&c.model.betas())).unwrap();
    let mut step_a = |client: &mut ServiceClient, k: u64| {
        let (x, y) = (FRAC_PI_2 + 0.01 * (k as f64).sin(), 0.0);
        let got = client.step(k, sample_instant(k, 1e-3), x, y).unwrap();
        let want = reference.step(Measurement { theta1: x, theta2: y }).unwrap();
        assert_eq!(bits(&got), want.to_array().map(f64::to_bits), "a, k = {k}");
    };
    for k in 0..10 {
        step_a(&mut a, k);
    }
    let hanging: Vec<_> = ["a", "b"]
        .into_iter()
        .map(|instance| {
            let target = target.clone();
            std::thread::spawn(move || {
                let mut t = target.transport(instance, Duration::from_secs(20)).unwrap();
                let started = Instant::now();
                let r = t.reset(HANGING_RESET).expect("a reply");
                (instance, r, started.elapsed())
            })
        })
        .collect();
    std::thread::sleep(Duration::from_millis(200));
    // Meanwhile: another instance, and the session of `a`.
    let started = Instant::now();
    honest(&target, "c", 300);
    for k in 10..60 {
        step_a(&mut a, k);
    }
    assert!(
        started.elapsed() < service::session::RESET_BUILD_TIMEOUT,
        "the other requests waited for the stuck resets: {:?}",
        started.elapsed()
    );
    let mut stuck = false;
    for handle in hanging {
        let (instance, r, took) = handle.join().unwrap();
        assert_eq!(
            Status::from_code(r.status),
            Some(Status::InvalidParameters),
            "{instance}: {r:?}"
        );
        assert!(
            took < service::session::RESET_BUILD_TIMEOUT + Duration::from_secs(2),
            "{instance}: took {took:?}"
        );
        stuck |= r.message.contains("not built within");
    }
    if stuck {
        // The stuck build still runs: `a` refuses its next reset at once, keeps
        // its session; `c` takes resets as ever.
        let started = Instant::now();
        let r = a.transport_mut().reset(b"").unwrap();
        assert_eq!(
            Status::from_code(r.status),
            Some(Status::InvalidParameters),
            "{r:?}"
        );
        assert!(r.message.contains("still being built"), "{}", r.message);
        assert!(started.elapsed() < Duration::from_secs(1));
    } else {
        eprintln!("the controller core no longer hangs on HANGING_RESET: the hang case of this test is moot");
    }
    for k in 60..70 {
        step_a(&mut a, k);
    }
    honest(&target, "c", 10);
    drop(a);
    let (status, _) = server.terminate();
    assert!(status.success(), "{status}");
}

#[test]
fn zenoh_a_reset_that_never_returns_holds_up_nothing_else() {
    a_reset_that_never_returns(Target::zenoh());
}

#[test]
fn iceoryx2_a_reset_that_never_returns_holds_up_nothing_else() {
    on_iceoryx2(a_reset_that_never_returns);
}

/// In range, but `adrc::Controller::new` does not return (reported).
const HANGING_RESET: &[u8] = br#"{"controller":{"sample_time":0.3545258910473927,"discretisation":"zero_order_hold","eso":{"alpha1":100,"extended_states":14}}}"#;
