//! The service gives the in-process torques to the bit, over both transports,
//! for several instances of one server at once.

mod common;

use std::time::Duration;

use adrc::{ControllerConfig, Schedule};
use common::{on_iceoryx2, Link, Server, Target};
use lockstep::ExperimentConfig;
use service::{ResetParameters, ServiceClient};

const TIMEOUT: Duration = Duration::from_secs(5);

fn short_experiment(seconds: f64) -> ExperimentConfig {
    let mut config = ExperimentConfig::default();
    config.experiment.duration = seconds;
    config
}

fn assert_same_trace(a: &lockstep::Trace, b: &lockstep::Trace) {
    assert_eq!(a.rows.len(), b.rows.len());
    for (x, y) in a.rows.iter().zip(&b.rows) {
        assert_eq!(format!("{x:?}"), format!("{y:?}"));
        assert_eq!(
            x.values().map(f64::to_bits),
            y.values().map(f64::to_bits),
            "t = {}",
            x.t
        );
    }
}

fn experiment_matches_inproc(target: Target) {
    experiment_matches_inproc_polling(target, 8.0, false);
}

/// With `busy_poll`, the client spins on its replies and an iceoryx2 server
/// spins on its requests.
fn experiment_matches_inproc_polling(target: Target, seconds: f64, busy_poll: bool) {
    let config = short_experiment(seconds);
    let inproc = lockstep::run(&config, &mut lockstep::InProcess(config.controller().unwrap())).unwrap();
    let spin_server = busy_poll && matches!(target, Target::Iceoryx2(_));
    let server = Server::start(
        &target,
        &["rig"],
        if spin_server { &["--busy-poll"] } else { &[] },
    );
    let mut client = ServiceClient::new(target.transport_polling("rig", TIMEOUT, busy_poll).unwrap());
    client.reset(&ResetParameters::default()).unwrap();
    let remote = lockstep::run(&config, &mut Link(client)).unwrap();
    assert_same_trace(&inproc.trace, &remote.trace);
    let (status, rest) = server.terminate();
    assert!(status.success(), "{status:?}");
    assert!(rest.iter().any(|l| l.contains("closed")), "{rest:?}");
}

#[test]
fn zenoh_experiment_is_bit_identical_to_inproc() {
    experiment_matches_inproc(Target::zenoh());
}

#[test]
fn iceoryx2_experiment_is_bit_identical_to_inproc() {
    on_iceoryx2(experiment_matches_inproc);
}

#[test]
fn busy_poll_experiments_are_bit_identical_to_inproc() {
    experiment_matches_inproc_polling(Target::zenoh(), 3.0, true);
    on_iceoryx2(|target| experiment_matches_inproc_polling(target, 3.0, true));
}

/// Two instances of one server, with different parameters, stepped alternately:
/// each gives its own in-process controller's torques.
fn instances_never_mix(target: Target) {
    let server = Server::start(&target, &["a", "b"], &[]);
    let mut config_b = ControllerConfig::default();
    config_b.control.omega_c = 5.0;
    let schedule_b = Schedule::constant(0.05);
    let params_b = ResetParameters {
        version: Some(1),
        controller: Some(config_b.clone()),
        trajectory: Some(schedule_b.clone()),
        ..ResetParameters::default()
    };
    let default = ControllerConfig::default();
    let mut ref_a = adrc::Controller::new(&default, Schedule::paper(&default.model.betas())).unwrap();
    let mut ref_b = adrc::Controller::new(&config_b, schedule_b).unwrap();
    let mut a = target.client("a", TIMEOUT);
    let mut b = target.client("b", TIMEOUT);
    a.reset(&ResetParameters::default()).unwrap();
    b.reset(&params_b).unwrap();
    for k in 0..2000u64 {
        let t = adrc::sample_instant(k, 1e-3);
        let (th1, th2) = (
            1.57 + 0.01 * (k as f64 * 1e-3).sin(),
            0.02 * (k as f64 * 2e-3).cos(),
        );
        let m = adrc::Measurement {
            theta1: th1,
            theta2: th2,
        };
        let ra = a.step(k, t, th1, th2).unwrap();
        let rb = b.step(k, t, th1, th2).unwrap();
        let bits = |signals: [f64; adrc::interface::OUTPUT_COUNT]| signals.map(f64::to_bits);
        assert_eq!(
            bits(ra.signals()),
            bits(ref_a.step(m).unwrap().to_array()),
            "a, k = {k}"
        );
        assert_eq!(
            bits(rb.signals()),
            bits(ref_b.step(m).unwrap().to_array()),
            "b, k = {k}"
        );
    }
    let (status, _) = server.terminate();
    assert!(status.success());
}

#[test]
fn zenoh_instances_never_mix() {
    instances_never_mix(Target::zenoh());
}

#[test]
fn iceoryx2_instances_never_mix() {
    on_iceoryx2(instances_never_mix);
}

#[test]
fn zenoh_liveliness_token_while_serving_and_withdrawn_at_shutdown() {
    use zenoh::sample::SampleKind;
    use zenoh::Wait;
    let target = Target::zenoh();
    let server = Server::start(&target, &["rig"], &[]);
    let Target::Zenoh(endpoint) = &target else {
        unreachable!()
    };
    let options = service::zenoh_config::ZenohOptions {
        connect: vec![endpoint.clone()],
        ..Default::default()
    };
    let session = zenoh::open(options.config("client").unwrap()).wait().unwrap();
    let key = service::wire::names::alive("rig");
    let alive: Vec<_> = session
        .liveliness()
        .get(&key)
        .timeout(TIMEOUT)
        .wait()
        .unwrap()
        .iter()
        .collect();
    assert_eq!(alive.len(), 1, "one token {key} while serving");
    let subscriber = session.liveliness().declare_subscriber(&key).wait().unwrap();
    let (status, _) = server.terminate();
    assert!(status.success());
    let sample = subscriber
        .recv_timeout(TIMEOUT)
        .unwrap()
        .expect("the token was not withdrawn");
    assert_eq!(sample.kind(), SampleKind::Delete);
    assert_eq!(sample.key_expr().as_str(), key);
}

#[test]
fn zenoh_over_a_unix_socket() {
    let path = std::env::temp_dir().join(format!(
        "adrc-{}-{}.sock",
        std::process::id(),
        common::free_port()
    ));
    instances_never_mix(Target::Zenoh(format!("unixsock-stream/{}", path.display())));
    assert!(!path.exists(), "{} left behind", path.display());
}
