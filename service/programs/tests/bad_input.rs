//! Bad input gets its error reply, changes nothing, and the server keeps serving
//! a good session beside the bad one correctly.

mod common;

use std::time::Duration;

use adrc::interface::OUTPUT_COUNT;
use adrc::{sample_instant, Controller, ControllerConfig, Measurement, Schedule};
use common::{on_iceoryx2, Server, Target};
use rand::{RngExt, SeedableRng};
use service::wire::{StepReply, StepRequest, SEQ_UNKNOWN};
use service::{ResetParameters, Status};

const TIMEOUT: Duration = Duration::from_secs(5);

fn angles(k: u64) -> (f64, f64) {
    (
        std::f64::consts::FRAC_PI_2 + 0.02 * (k as f64 * 3e-3).sin(),
        0.01 * (k as f64 * 5e-3).cos(),
    )
}

/// The bits of the five signals, to compare them exactly.
fn bits(signals: [f64; OUTPUT_COUNT]) -> [u64; OUTPUT_COUNT] {
    signals.map(f64::to_bits)
}

fn reference() -> Controller {
    let c = ControllerConfig::default();
    Controller::new(&c, Schedule::paper(&c.model.betas())).unwrap()
}

/// A good session of `steps` samples on `instance`, checked bit for bit.
fn good_session(target: &Target, instance: &str, steps: u64) {
    let mut client = target.client(instance, TIMEOUT);
    client.reset(&ResetParameters::default()).unwrap();
    let mut reference = reference();
    for k in 0..steps {
        let (a, b) = angles(k);
        let r = client.step(k, sample_instant(k, 1e-3), a, b).unwrap();
        let want = reference.step(Measurement { theta1: a, theta2: b }).unwrap();
        assert_eq!(bits(r.signals()), bits(want.to_array()), "good session, k = {k}");
    }
}

fn expect(reply: StepReply, seq: u64, status: Status) {
    assert_eq!(reply.status(), Some(status), "{reply:?}");
    assert_eq!(reply.seq, seq);
    assert_eq!(reply.signals(), [0.0; OUTPUT_COUNT], "an error carries no signal");
}

fn bad_session(target: &Target, raw_bytes: bool) {
    let mut client = target.client("bad", TIMEOUT);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
    let req = |seq: u64, theta1: f64, theta2: f64| StepRequest {
        seq,
        t: sample_instant(seq, 1e-3),
        theta1,
        theta2,
    };
    // Before any reset: no session.
    expect(
        client.step_unchecked(&req(0, 1.57, 0.0)).unwrap(),
        0,
        Status::NoSession,
    );
    // Bad resets.
    let t = client.transport_mut();
    for (payload, status) in [
        (b"{\"version\": 2}".to_vec(), Status::UnsupportedVersion),
        (b"not json".to_vec(), Status::MalformedReset),
        (vec![0xff, 0x00, 0x13], Status::MalformedReset),
        (
            b"{\"controller\": {\"eso\": {\"alpha1\": 1.5}}}".to_vec(),
            Status::InvalidParameters,
        ),
        (
            b"{\"trajectory\": {\"segments\": 3}}".to_vec(),
            Status::MalformedReset,
        ),
    ] {
        let r = t.reset(&payload).unwrap();
        assert_eq!(Status::from_code(r.status), Some(status), "{payload:?}: {r:?}");
        assert!(!r.message.is_empty());
    }
    // Random reset payloads.
    for _ in 0..20 {
        let n = rng.random_range(1..200);
        let payload: Vec<u8> = (0..n).map(|_| rng.random()).collect();
        let r = t.reset(&payload).unwrap();
        assert_ne!(r.status, 0, "{payload:?}");
    }
    client.reset(&ResetParameters::default()).unwrap();
    let mut reference = reference();
    let mut k = 0u64;
    let mut good = |client: &mut service::ServiceClient, k: &mut u64| {
        let (a, b) = angles(*k);
        let r = client.step(*k, sample_instant(*k, 1e-3), a, b).unwrap();
        let want = reference.step(Measurement { theta1: a, theta2: b }).unwrap();
        assert_eq!(bits(r.signals()), bits(want.to_array()), "bad session, k = {k}");
        *k += 1;
    };
    for round in 0..300 {
        good(&mut client, &mut k);
        good(&mut client, &mut k);
        // A repeat, a gap, a far gap, NaNs, infinities and wrong times.
        expect(
            client.step_unchecked(&req(k - 1, 1.57, 0.0)).unwrap(),
            k - 1,
            Status::OutOfSequence,
        );
        expect(
            client.step_unchecked(&req(k + 1, 1.57, 0.0)).unwrap(),
            k + 1,
            Status::OutOfSequence,
        );
        expect(
            client.step_unchecked(&req(u64::MAX - 1, 1.57, 0.0)).unwrap(),
            u64::MAX - 1,
            Status::OutOfSequence,
        );
        expect(
            client.step_unchecked(&req(k, f64::NAN, 0.0)).unwrap(),
            k,
            Status::NonFiniteInput,
        );
        expect(
            client.step_unchecked(&req(k, 1.57, f64::NEG_INFINITY)).unwrap(),
            k,
            Status::NonFiniteInput,
        );
        let late = StepRequest {
            t: sample_instant(k, 1e-3) + 1e-6,
            ..req(k, 1.57, 0.0)
        };
        expect(client.step_unchecked(&late).unwrap(), k, Status::BadTime);
        let nan_t = StepRequest {
            t: f64::NAN,
            ..req(k, 1.57, 0.0)
        };
        expect(client.step_unchecked(&nan_t).unwrap(), k, Status::NonFiniteInput);
        if raw_bytes {
            let t = client.transport_mut();
            // Short and long payloads, empty, and random bytes.
            for n in [0usize, 1, 8, 31, 33, 56, 64, 1000] {
                let bytes: Vec<u8> = (0..n).map(|_| rng.random()).collect();
                let reply = StepReply::decode(&t.step_raw(&bytes).unwrap()).expect("a 56-byte reply");
                expect(reply, SEQ_UNKNOWN, Status::BadLength);
            }
            // 32 random bytes decode to some request, never the expected next one.
            let mut bytes = [0u8; 32];
            rng.fill(&mut bytes[..]);
            bytes[..8].copy_from_slice(&(k + 1 + round).to_le_bytes());
            let reply = StepReply::decode(&t.step_raw(&bytes).unwrap()).unwrap();
            assert_ne!(reply.status, 0);
        }
    }
}

fn good_beside_bad(target: Target) {
    let server = Server::start(&target, &["good", "bad"], &[]);
    let t2 = target.clone();
    let good = std::thread::spawn(move || good_session(&t2, "good", 4000));
    bad_session(&target, matches!(target, Target::Zenoh(_)));
    good.join().expect("the good session failed");
    // The server still serves after all that.
    good_session(&target, "bad", 200);
    let (status, _) = server.terminate();
    assert!(status.success());
}

#[test]
fn zenoh_bad_input_beside_a_good_session() {
    good_beside_bad(Target::zenoh());
}

#[test]
fn iceoryx2_bad_input_beside_a_good_session() {
    on_iceoryx2(good_beside_bad);
}
