//! The lockstep session of one instance, independent of the transport: both
//! servers hand their requests to [`Instance`], so they give the same torques to
//! the bit. A step is the same call of [`adrc::Controller::step`] as in process,
//! at the sample index the protocol carries, with t checked against
//! [`adrc::sample_instant`].

use std::time::{Duration, Instant};

use adrc::{sample_instant, Controller, Measurement, StepError};

use crate::reset::ResetParameters;
use crate::status::Status;
use crate::wire::{ResetReply, StepReply, StepRequest, SEQ_UNKNOWN};

/// The largest |t − seq × sample_time| a step request may have, in seconds: an
/// absolute tolerance (unlike `fmu_export::TIME_TOLERANCE`, which is relative). A
/// client computing `t` as `seq * sample_time` in binary64 is always within it.
pub const STEP_TIME_TOLERANCE_S: f64 = 1e-9;

/// The running session of an instance.
#[derive(Debug)]
struct Session {
    controller: Controller,
    /// Number of the session since the server started (for the logs).
    number: u64,
    last_activity: Instant,
}

/// One controller instance: at most one session at a time. A reset always starts
/// a new session (ending any previous one); a session silent for longer than the
/// timeout is freed.
#[derive(Debug)]
pub struct Instance {
    name: String,
    timeout: Duration,
    session: Option<Session>,
    sessions_started: u64,
}

impl Instance {
    /// An instance without a session; sessions silent for `timeout` are freed.
    pub fn new(name: &str, timeout: Duration) -> Self {
        Self {
            name: name.to_owned(),
            timeout,
            session: None,
            sessions_started: 0,
        }
    }

    /// The instance's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Whether a session is running.
    pub fn has_session(&self) -> bool {
        self.session.is_some()
    }

    /// Frees the session if its client has been silent for longer than the
    /// timeout; returns true if it did.
    pub fn expire(&mut self, now: Instant) -> bool {
        let silent = self
            .session
            .as_ref()
            .is_some_and(|s| now.saturating_duration_since(s.last_activity) > self.timeout);
        if silent {
            let s = self.session.take().expect("checked");
            tracing::info!(
                instance = %self.name,
                session = s.number,
                next_seq = s.controller.sample_index(),
                "session freed: its client was silent for more than {:?}",
                self.timeout
            );
        }
        silent
    }

    /// Handles a reset payload: a new session on success; on error the previous
    /// session (if any) is left as it was.
    pub fn reset(&mut self, payload: &[u8], now: Instant) -> ResetReply {
        let params = match ResetParameters::decode(payload) {
            Ok(p) => p,
            Err(e) => {
                tracing::warn!(instance = %self.name, status = %e.status, "reset refused: {}", e.message);
                return ResetReply::new(e.status, e.message);
            }
        };
        let (config, schedule) = params.resolve();
        match Controller::new(&config, schedule) {
            Ok(controller) => {
                self.sessions_started += 1;
                let number = self.sessions_started;
                let replaced = self.session.is_some();
                self.session = Some(Session {
                    controller,
                    number,
                    last_activity: now,
                });
                tracing::info!(instance = %self.name, session = number, replaced, "session started");
                ResetReply::new(
                    Status::Ok,
                    format!(
                        "session {number} of instance {} started; send seq 0, 1, 2, ... with t = seq x {} s",
                        self.name, config.sample_time
                    ),
                )
            }
            Err(e) => {
                tracing::warn!(instance = %self.name, "reset refused: {e}");
                ResetReply::new(Status::InvalidParameters, e.to_string())
            }
        }
    }

    /// Handles a step request as received over the wire (any length).
    pub fn step_bytes(&mut self, bytes: &[u8], now: Instant) -> StepReply {
        match StepRequest::decode(bytes) {
            Ok(request) => self.step(&request, now),
            Err(status) => {
                tracing::debug!(instance = %self.name, len = bytes.len(), "step refused: bad length");
                StepReply::error(SEQ_UNKNOWN, status)
            }
        }
    }

    /// Handles a decoded step request. Anything but the next sample with its exact
    /// time and finite angles gets an error reply and changes nothing.
    pub fn step(&mut self, request: &StepRequest, now: Instant) -> StepReply {
        self.expire(now);
        let seq = request.seq;
        let Some(session) = self.session.as_mut() else {
            return StepReply::error(seq, Status::NoSession);
        };
        let expected = session.controller.sample_index();
        if seq != expected {
            tracing::debug!(instance = %self.name, seq, expected, "step refused: out of sequence");
            return StepReply::error(seq, Status::OutOfSequence);
        }
        if !request.t.is_finite() {
            return StepReply::error(seq, Status::NonFiniteInput);
        }
        let t_k = sample_instant(seq, session.controller.config().sample_time);
        if (request.t - t_k).abs() > STEP_TIME_TOLERANCE_S {
            tracing::debug!(instance = %self.name, seq, t = request.t, t_k, "step refused: bad time");
            return StepReply::error(seq, Status::BadTime);
        }
        let m = Measurement {
            theta1: request.theta1,
            theta2: request.theta2,
        };
        match session.controller.step(m) {
            Ok(s) => {
                session.last_activity = now;
                StepReply::ok(seq, &s)
            }
            Err(StepError::NonFiniteMeasurement { .. }) | Err(StepError::NonFiniteReference { .. }) => {
                StepReply::error(seq, Status::NonFiniteInput)
            }
            Err(e) => {
                tracing::warn!(instance = %self.name, seq, "step failed: {e}");
                StepReply::error(seq, Status::ControllerFault)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use adrc::interface::OUTPUT_COUNT;
    use adrc::{ControllerConfig, Schedule};
    use std::f64::consts::FRAC_PI_2;

    fn request(seq: u64, theta1: f64, theta2: f64) -> StepRequest {
        StepRequest {
            seq,
            t: sample_instant(seq, 1e-3),
            theta1,
            theta2,
        }
    }

    fn started() -> (Instance, Instant) {
        let now = Instant::now();
        let mut inst = Instance::new("t", Duration::from_secs(5));
        assert_eq!(inst.reset(b"", now).status, 0);
        (inst, now)
    }

    #[test]
    fn same_torques_as_in_process() {
        let config = ControllerConfig::default();
        let mut reference = Controller::new(&config, Schedule::paper(&config.model.betas())).unwrap();
        let (mut inst, now) = started();
        for k in 0..6000u64 {
            let (a, b) = (
                FRAC_PI_2 + 1e-3 * (k as f64 * 0.01).sin(),
                1e-3 * (k as f64 * 0.02).cos(),
            );
            let want = reference.step(Measurement { theta1: a, theta2: b }).unwrap();
            let got = inst.step(&request(k, a, b), now);
            assert_eq!(got.status, 0);
            assert_eq!(got.seq, k);
            assert_eq!(
                got.signals().map(f64::to_bits),
                want.to_array().map(f64::to_bits),
                "k = {k}"
            );
        }
    }

    #[test]
    fn errors_change_no_state() {
        let (mut inst, now) = started();
        let good0 = inst.step(&request(0, 1.6, 0.01), now);
        assert_eq!(good0.status, 0);
        for (bad, status) in [
            (request(0, 1.6, 0.0), Status::OutOfSequence),
            (request(2, 1.6, 0.0), Status::OutOfSequence),
            (request(1, f64::NAN, 0.0), Status::NonFiniteInput),
            (request(1, 1.6, f64::INFINITY), Status::NonFiniteInput),
            (
                StepRequest {
                    t: 0.0011,
                    ..request(1, 1.6, 0.0)
                },
                Status::BadTime,
            ),
            (
                StepRequest {
                    t: 0.001 + 2.0 * STEP_TIME_TOLERANCE_S,
                    ..request(1, 1.6, 0.0)
                },
                Status::BadTime,
            ),
            (
                StepRequest {
                    t: f64::NAN,
                    ..request(1, 1.6, 0.0)
                },
                Status::NonFiniteInput,
            ),
        ] {
            let r = inst.step(&bad, now);
            assert_eq!(r.status(), Some(status), "{bad:?}");
            assert_eq!(r.signals(), [0.0; OUTPUT_COUNT], "{bad:?}");
        }
        assert_eq!(inst.step_bytes(&[0u8; 31], now).status(), Some(Status::BadLength));
        // The session goes on exactly as a fresh one that saw only the good steps.
        let (mut fresh, _) = started();
        fresh.step(&request(0, 1.6, 0.01), now);
        let a = inst.step(&request(1, 1.61, 0.02), now);
        let b = fresh.step(&request(1, 1.61, 0.02), now);
        assert_eq!(a.status, 0);
        assert_eq!(a, b);
        // t within the tolerance is accepted.
        let near = StepRequest {
            t: 0.002 + STEP_TIME_TOLERANCE_S / 2.0,
            ..request(2, 1.6, 0.0)
        };
        assert_eq!(inst.step(&near, now).status, 0);
    }

    #[test]
    fn no_session_and_timeout() {
        let now = Instant::now();
        let mut inst = Instance::new("t", Duration::from_millis(100));
        assert_eq!(
            inst.step(&request(0, 1.6, 0.0), now).status(),
            Some(Status::NoSession)
        );
        assert_eq!(inst.reset(b"", now).status, 0);
        assert_eq!(inst.step(&request(0, 1.6, 0.0), now).status, 0);
        let later = now + Duration::from_millis(150);
        assert_eq!(
            inst.step(&request(1, 1.6, 0.0), later).status(),
            Some(Status::NoSession)
        );
        assert!(!inst.has_session());
    }

    #[test]
    fn bad_reset_keeps_the_session() {
        let (mut inst, now) = started();
        assert_eq!(inst.step(&request(0, 1.6, 0.0), now).status, 0);
        let r = inst.reset(br#"{"controller": {"eso": {"alpha1": 1.0}}}"#, now);
        assert_eq!(Status::from_code(r.status), Some(Status::InvalidParameters));
        assert!(r.message.contains("alpha1"), "{}", r.message);
        assert_eq!(inst.step(&request(1, 1.6, 0.0), now).status, 0);
    }
}
