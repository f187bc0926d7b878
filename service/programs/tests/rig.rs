//! Rig mode against the real server over both transports (protocol v2): the
//! plant in wall-clock time does not wait; up to its first miss the trace is the
//! lockstep run's to the bit, a reply that comes too late is not applied, and
//! too many misses in a row stop the rig with zero torque and its trace kept.

mod common;

use std::time::Duration;

use common::{on_iceoryx2, Server, Target};
use lockstep::{ExperimentConfig, OnMiss, RigError, RigOptions};
use service::link::{Pacing, ServiceLink};

const TIMEOUT: Duration = Duration::from_secs(5);

fn experiment(seconds: f64) -> ExperimentConfig {
    let mut config = ExperimentConfig::default();
    config.experiment.duration = seconds;
    config
}

fn link(target: &Target, instance: &str, config: &ExperimentConfig) -> ServiceLink {
    let transport = target.transport(instance, TIMEOUT).unwrap();
    ServiceLink::start(transport, "test", instance, config, Pacing::default()).unwrap()
}

/// Runs 3 s as a rig: every row up to the first miss is the lockstep run's, to
/// the bit; every miss is a fallback row (held torque, no outputs).
fn rig_follows_lockstep_until_its_first_miss(target: Target) {
    let config = experiment(3.0);
    let lockstep = lockstep::run(&config, &mut lockstep::InProcess(config.controller().unwrap())).unwrap();
    let server = Server::start(&target, &["rig"], &[]);
    // Misses are counted, never a stop: this test is about the rows, and a loaded
    // host may miss many in a row.
    let options = RigOptions {
        max_consecutive_misses: u64::MAX,
        ..RigOptions::for_sample_time(1e-3)
    };
    let rig = lockstep::run_rig(&config, &mut link(&target, "rig", &config), options).unwrap();
    assert!(rig.stopped.is_none(), "{:?}", rig.stopped);
    assert_eq!(rig.trace.rows.len(), 3000);
    let first_miss = rig.trace.rows.iter().position(|r| !r.applied).unwrap_or(3000);
    for (a, b) in rig.trace.rows.iter().zip(&lockstep.trace.rows).take(first_miss) {
        assert_eq!(
            a.values().map(f64::to_bits),
            b.values().map(f64::to_bits),
            "t = {}",
            a.t
        );
    }
    let stats = rig.metrics.realtime.expect("a rig's metrics have its deadlines");
    let misses = rig.trace.rows.iter().filter(|r| !r.applied).count() as u64;
    assert_eq!((stats.deadline_misses, stats.fallback_steps), (misses, misses));
    for (k, r) in rig.trace.rows.iter().enumerate().filter(|(_, r)| !r.applied) {
        // A miss holds the torque of the sample before; before the first sample
        // the rig has applied zero (a loaded host can miss sample 0).
        let held = if k == 0 {
            0.0
        } else {
            rig.trace.rows[k - 1].sample.tau1
        };
        assert_eq!(r.sample.tau1.to_bits(), held.to_bits(), "sample {k}");
        assert!(r.sample.tracking_error.is_nan());
    }
    assert!(stats.rtt_p50_us > 0.0 && stats.rtt_max_us >= stats.rtt_p99_us);
    println!("{target:?}: {misses} misses of 3000, first at {first_miss}, {stats:?}");
    let (status, _) = server.terminate();
    assert!(status.success());
}

#[test]
fn zenoh_rig_follows_lockstep_until_its_first_miss() {
    rig_follows_lockstep_until_its_first_miss(Target::zenoh());
}

#[test]
fn iceoryx2_rig_follows_lockstep_until_its_first_miss() {
    on_iceoryx2(rig_follows_lockstep_until_its_first_miss);
}

/// A deadline no reply can meet (0.1 µs): every sample is a miss, and after
/// `max_consecutive_misses` the rig applies zero and stops; the session it
/// leaves is released for the next client at once.
fn an_impossible_deadline_stops_the_rig_safely(target: Target) {
    let config = experiment(2.0);
    let server = Server::start(&target, &["rig"], &[]);
    let options = RigOptions {
        deadline: Duration::from_nanos(100),
        on_miss: OnMiss::Zero,
        max_consecutive_misses: 7,
        busy_poll: false,
    };
    let rig = lockstep::run_rig(&config, &mut link(&target, "rig", &config), options).unwrap();
    let stopped = rig.stopped.expect("the rig stops");
    assert!(
        matches!(
            stopped,
            RigError::TooManyMisses {
                misses: 7,
                first: 0,
                k: 6,
                ..
            }
        ),
        "{stopped}"
    );
    assert_eq!(rig.trace.rows.len(), 7);
    assert!(rig.trace.rows.iter().all(|r| !r.applied && r.sample.tau1 == 0.0));
    assert_eq!(rig.metrics.realtime.unwrap().max_consecutive_misses, 7);
    // The link released its session when it was dropped: a new client starts at once.
    let mut next = link(&target, "rig", &config);
    assert!(lockstep::ControllerLink::exchange(
        &mut next,
        0,
        0.0,
        adrc::Measurement {
            theta1: std::f64::consts::FRAC_PI_2,
            theta2: 0.0
        }
    )
    .is_ok());
    drop(next);
    let (status, _) = server.terminate();
    assert!(status.success());
}

#[test]
fn zenoh_impossible_deadline_stops_the_rig_safely() {
    an_impossible_deadline_stops_the_rig_safely(Target::zenoh());
}

#[test]
fn iceoryx2_impossible_deadline_stops_the_rig_safely() {
    on_iceoryx2(an_impossible_deadline_stops_the_rig_safely);
}
