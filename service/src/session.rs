//! The lockstep session of one instance, independent of the transport: both
//! servers hand their requests to [`Instance`], so they give the same torques to
//! the bit. A step is the same computation as [`adrc::Controller::step`] in
//! process ([`adrc::Controller::prepare`] then [`adrc::Controller::commit`], which
//! is what `step` is made of), at the sample index the protocol carries, with t
//! checked against [`adrc::sample_instant`].
//!
//! Hostile input never poisons an instance: every refusal changes nothing, a
//! reply with status 0 carries only finite reals (a last guard between computing
//! a sample and committing it), and a panic of the controller core — a bug, which
//! the core's own checks should make impossible — is caught: it answers
//! `controller_fault` (a step, and the session is ended, since its state can no
//! longer be trusted) or `invalid_parameters` (a reset, the previous session kept),
//! and the instance goes on serving. A reset's controller is built by
//! [`Instance::prepare_reset`], which needs no instance: the servers run it on a
//! thread of its own with a time limit ([`ResetBuilder`]), outside the instance's
//! lock, so that not even a build that never ends (a bug of the core) holds up
//! the transport, the other instances or this instance's running session.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::{mpsc, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

use adrc::interface::OUTPUTS;
use adrc::{sample_instant, Controller, Measurement, PendingSample, Sample, StepError};

use crate::reset::ResetParameters;
use crate::status::Status;
use crate::wire::{
    Protocol, ResetReply, ResetReplyV2, StepReply, StepReplyV2, StepRequest, StepRequestV2, SEQ_UNKNOWN,
};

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
    /// The id a v2 client holds (random, 1 to 2^53 − 1).
    id: u64,
    /// The protocol whose reset started it: only its steps are served.
    protocol: Protocol,
    /// v2: the sample answered last, not yet committed: step k + 1 commits it
    /// with the torque the rig applied (docs/PROTOCOL.md §8.7).
    pending: Option<PendingSample>,
    /// v2: the last answered request and its reply (safe retry).
    last_v2: Option<(StepRequestV2, StepReplyV2)>,
    last_activity: Instant,
}

/// A new session id: 53 random bits (so that a JSON number of any language
/// holds it exactly), never 0. From the standard library's randomly keyed
/// SipHash of the session's number; a handle, not a secret (docs/PROTOCOL.md §8.5).
fn new_session_id(number: u64) -> u64 {
    use std::hash::{BuildHasher, Hasher};
    let mut hasher = std::collections::hash_map::RandomState::new().build_hasher();
    hasher.write_u64(number);
    let id = hasher.finish() & ((1 << 53) - 1);
    id.max(1)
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
    /// session (if any) is left as it was. [`Instance::prepare_reset`] then
    /// [`Instance::start`]; the servers build on a thread of their own instead
    /// ([`ResetBuilder`]), outside the instance's lock.
    pub fn reset(&mut self, payload: &[u8], now: Instant) -> ResetReply {
        match Self::prepare_reset(&self.name, payload) {
            Ok(prepared) => self.start(prepared, now),
            Err(reply) => reply,
        }
    }

    /// The first half of a reset, which needs no instance: decodes the payload of
    /// a reset of instance `name` and builds its controller. The error is the
    /// reply. A panic of the controller core is caught and refused.
    pub fn prepare_reset(name: &str, payload: &[u8]) -> Result<PreparedReset, ResetReply> {
        Self::prepare_reset_for(name, payload, Protocol::V1)
    }

    /// As [`Instance::prepare_reset`], for a payload sent under `protocol`'s key.
    pub fn prepare_reset_for(
        name: &str,
        payload: &[u8],
        protocol: Protocol,
    ) -> Result<PreparedReset, ResetReply> {
        let params = ResetParameters::decode_for(payload, protocol).map_err(|e| {
            tracing::warn!(instance = %name, status = %e.status, "reset refused: {}", e.message);
            ResetReply::new(e.status, e.message)
        })?;
        let (config, schedule) = params.resolve();
        let Ok(built) = catch_unwind(|| Controller::new(&config, schedule)) else {
            tracing::error!(instance = %name, "reset refused: the controller core panicked (a bug)");
            return Err(ResetReply::new(
                Status::InvalidParameters,
                "invalid configuration: the controller cannot be built from these parameters (an internal \
                 error of the controller core, logged by the server)",
            ));
        };
        let (session, takeover, release) =
            (params.session, params.takes_over(), params.release == Some(true));
        built
            .map(|controller| PreparedReset {
                controller,
                session,
                takeover,
                release,
            })
            .map_err(|e| {
                tracing::warn!(instance = %name, "reset refused: {e}");
                ResetReply::new(Status::InvalidParameters, e.to_string())
            })
    }

    /// The second half of a v1 reset: the prepared controller's session replaces
    /// any previous one.
    pub fn start(&mut self, prepared: PreparedReset, now: Instant) -> ResetReply {
        self.start_session(prepared.controller, Protocol::V1, now).0
    }

    /// The second half of a v2 reset (docs/PROTOCOL.md §8.7, rule 1): a new
    /// session unless another client's is live, in which case the reset must
    /// carry that session's id or `takeover` (logged); otherwise `busy` or
    /// `wrong_session`, and the live session goes on.
    pub fn start_v2(&mut self, prepared: PreparedReset, now: Instant) -> ResetReplyV2 {
        self.expire(now);
        if let Some(live) = &self.session {
            let own = prepared.session == Some(live.id);
            if !own && !prepared.takeover {
                let (status, why) = match prepared.session {
                    Some(_) => (Status::WrongSession, "its session id is not the live session's"),
                    None => (
                        Status::Busy,
                        "another client's session is live (give its session id, or takeover: true)",
                    ),
                };
                tracing::warn!(instance = %self.name, session = live.number, %status, "v2 reset refused: {why}");
                return ResetReplyV2::new(
                    ResetReply::new(
                        status,
                        format!(
                            "reset refused: {why}; session {} of instance {} goes on",
                            live.number, self.name
                        ),
                    ),
                    0,
                );
            }
            if prepared.takeover && !own {
                tracing::warn!(
                    instance = %self.name,
                    replaced = live.number,
                    replaced_protocol = live.protocol.tag(),
                    "takeover: a v2 reset with takeover replaces the live session"
                );
            }
        }
        if prepared.release {
            return self.release(prepared.session);
        }
        let (reply, id) = self.start_session(prepared.controller, Protocol::V2, now);
        ResetReplyV2::new(reply, id)
    }

    /// `release: true` (checked above to be the live session's, if one is live):
    /// ends it and starts none.
    fn release(&mut self, id: Option<u64>) -> ResetReplyV2 {
        let reply = match (self.session.take(), id) {
            (Some(s), Some(id)) if s.id == id => {
                tracing::info!(instance = %self.name, session = s.number, "session released by its client");
                ResetReply::new(
                    Status::Ok,
                    format!("session {} of instance {} released", s.number, self.name),
                )
            }
            (live, _) => {
                self.session = live;
                ResetReply::new(
                    Status::WrongSession,
                    "release refused: it must carry the id of the live session",
                )
            }
        };
        ResetReplyV2::new(reply, 0)
    }

    /// A new session of `protocol` with `controller`, replacing any; its reply
    /// and id.
    fn start_session(
        &mut self,
        controller: Controller,
        protocol: Protocol,
        now: Instant,
    ) -> (ResetReply, u64) {
        let sample_time = controller.config().sample_time;
        self.sessions_started += 1;
        let number = self.sessions_started;
        let id = new_session_id(number);
        let replaced = self.session.is_some();
        self.session = Some(Session {
            controller,
            number,
            id,
            protocol,
            pending: None,
            last_v2: None,
            last_activity: now,
        });
        tracing::info!(instance = %self.name, session = number, protocol = protocol.tag(), replaced, "session started");
        let reply = ResetReply::new(
            Status::Ok,
            format!(
                "session {number} of instance {} started; send seq 0, 1, 2, ... with t = seq x {sample_time} s",
                self.name
            ),
        );
        (reply, id)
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
        if session.protocol != Protocol::V1 {
            tracing::debug!(instance = %self.name, seq, "v1 step refused: the live session is v2's");
            return StepReply::error(seq, Status::Busy);
        }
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
        let controller = &mut session.controller;
        match catch_unwind(AssertUnwindSafe(|| advance(controller, m))) {
            Ok(Ok(s)) => {
                session.last_activity = now;
                StepReply::ok(seq, &s)
            }
            Ok(Err(Refusal::Step(e))) => {
                let status = step_error_status(&e);
                if status == Status::ControllerFault {
                    tracing::warn!(instance = %self.name, seq, "step failed: {e}");
                } else {
                    tracing::debug!(instance = %self.name, seq, "step refused: {e}");
                }
                StepReply::error(seq, status)
            }
            Ok(Err(Refusal::NonFiniteOutput(name))) => {
                tracing::error!(
                    instance = %self.name,
                    seq,
                    "step refused: output {name} is not finite (the core let it through: a bug)"
                );
                StepReply::error(seq, Status::ControllerFault)
            }
            Err(_) => {
                let s = self.session.take().expect("the session stepped");
                tracing::error!(
                    instance = %self.name,
                    session = s.number,
                    seq,
                    "the controller core panicked (a bug): the session is ended"
                );
                StepReply::error(seq, Status::ControllerFault)
            }
        }
    }
}

impl Instance {
    /// Handles a v2 step request as received over the wire (any length).
    pub fn step_v2_bytes(&mut self, bytes: &[u8], now: Instant) -> StepReplyV2 {
        match StepRequestV2::decode(bytes) {
            Ok(request) => self.step_v2(&request, now),
            Err(status) => {
                tracing::debug!(instance = %self.name, len = bytes.len(), "v2 step refused: bad length");
                StepReplyV2::error(0, SEQ_UNKNOWN, status)
            }
        }
    }

    /// Handles a decoded v2 step request (docs/PROTOCOL.md §8.7): commits the
    /// sample answered last with the torque the rig applied, then answers this
    /// one. A request identical to the last answered one gets its reply again;
    /// every refusal changes nothing.
    pub fn step_v2(&mut self, request: &StepRequestV2, now: Instant) -> StepReplyV2 {
        self.expire(now);
        let (id, seq) = (request.session, request.seq);
        let refuse = |status| StepReplyV2::error(id, seq, status);
        let Some(session) = self.session.as_mut() else {
            return refuse(Status::NoSession);
        };
        if session.protocol != Protocol::V2 {
            tracing::debug!(instance = %self.name, seq, "v2 step refused: the live session is v1's");
            return refuse(Status::Busy);
        }
        if id != session.id {
            tracing::warn!(instance = %self.name, session = session.number, seq, "v2 step refused: wrong session id");
            return refuse(Status::WrongSession);
        }
        if let Some((last, reply)) = &session.last_v2 {
            if last.same_bits(request) {
                tracing::debug!(instance = %self.name, seq, "v2 step repeated: the same reply again");
                session.last_activity = now;
                return *reply;
            }
        }
        let expected = session.controller.sample_index() + u64::from(session.pending.is_some());
        if seq != expected {
            tracing::debug!(instance = %self.name, seq, expected, "v2 step refused: out of sequence");
            return refuse(Status::OutOfSequence);
        }
        if !request.t.is_finite() {
            return refuse(Status::NonFiniteInput);
        }
        let t_k = sample_instant(seq, session.controller.config().sample_time);
        if (request.t - t_k).abs() > STEP_TIME_TOLERANCE_S {
            tracing::debug!(instance = %self.name, seq, t = request.t, t_k, "v2 step refused: bad time");
            return refuse(Status::BadTime);
        }
        if !request.applied_tau1.is_finite() {
            tracing::warn!(
                instance = %self.name,
                seq,
                applied_tau1 = request.applied_tau1,
                "v2 step refused: the applied torque is not finite"
            );
            return refuse(Status::BadAppliedTorque);
        }
        let m = Measurement {
            theta1: request.theta1,
            theta2: request.theta2,
        };
        let (controller, pending) = (&mut session.controller, session.pending.as_ref());
        let applied = request.applied_tau1;
        match catch_unwind(AssertUnwindSafe(|| advance_v2(controller, pending, applied, m))) {
            Ok(Ok(next)) => {
                let reply = StepReplyV2::ok(request, &next.sample);
                session.pending = Some(next);
                session.last_v2 = Some((*request, reply));
                session.last_activity = now;
                reply
            }
            Ok(Err(Refusal::Step(e))) => {
                let status = step_error_status(&e);
                tracing::debug!(instance = %self.name, seq, %status, "v2 step refused: {e}");
                refuse(status)
            }
            Ok(Err(Refusal::NonFiniteOutput(name))) => {
                tracing::error!(
                    instance = %self.name,
                    seq,
                    "v2 step refused: output {name} is not finite (the core let it through: a bug)"
                );
                refuse(Status::ControllerFault)
            }
            Err(_) => {
                let s = self.session.take().expect("the session stepped");
                tracing::error!(
                    instance = %self.name,
                    session = s.number,
                    seq,
                    "the controller core panicked (a bug): the session is ended"
                );
                refuse(Status::ControllerFault)
            }
        }
    }
}

/// One v2 sample: the one answered last (if any) committed with the applied
/// torque, then this one computed and checked finite; on any refusal the
/// controller is put back as it was.
fn advance_v2(
    controller: &mut Controller,
    pending: Option<&PendingSample>,
    applied_tau1: f64,
    m: Measurement,
) -> Result<PendingSample, Refusal> {
    let before = controller.state().clone();
    if let Some(p) = pending {
        controller
            .commit_with_torque(p, applied_tau1)
            .map_err(Refusal::Step)?;
    }
    let refused = |controller: &mut Controller, why| {
        // The state it had a moment ago: always one it accepts.
        let restored = controller.set_state(before);
        debug_assert!(restored.is_ok());
        Err(why)
    };
    match controller.prepare(m) {
        Ok(next) => match non_finite_output(&next.sample) {
            Some(name) => refused(controller, Refusal::NonFiniteOutput(name)),
            None => Ok(next),
        },
        Err(e) => refused(controller, Refusal::Step(e)),
    }
}

/// A reset whose payload is decoded and whose controller is built
/// ([`Instance::prepare_reset`]): what [`Instance::start`] makes a session of.
#[derive(Debug)]
pub struct PreparedReset {
    controller: Controller,
    /// v2: the session id the reset carries.
    session: Option<u64>,
    /// v2: `takeover: true`.
    takeover: bool,
    /// v2: `release: true`.
    release: bool,
}

/// The longest a server waits for the controller of a reset to be built; a
/// build that takes longer (which the controller core's own bounds should make
/// impossible) is refused.
pub const RESET_BUILD_TIMEOUT: Duration = Duration::from_secs(2);

/// How a server prepares the resets of one instance: each controller is built on
/// a thread of its own, within [`RESET_BUILD_TIMEOUT`], so that no reset,
/// however hostile, blocks the server's transport threads or the instance's
/// running session. A build that does not end in time is refused
/// (`invalid_parameters`) and left to end on its own thread; until it has, the
/// instance refuses its resets at once (so a build that never ends costs one
/// thread per instance, never more).
#[derive(Debug)]
pub struct ResetBuilder {
    name: String,
    timeout: Duration,
    /// The build that overran its time, if it has not ended yet.
    overrun: Option<mpsc::Receiver<Result<PreparedReset, ResetReply>>>,
    /// What builds: [`Instance::prepare_reset`] (a slower one in the tests).
    build: fn(&str, &[u8], Protocol) -> Result<PreparedReset, ResetReply>,
}

impl ResetBuilder {
    /// The builder of instance `name`'s resets, with [`RESET_BUILD_TIMEOUT`].
    pub fn new(name: &str) -> Self {
        Self::with_timeout(name, RESET_BUILD_TIMEOUT)
    }

    /// As [`ResetBuilder::new`], with another time limit.
    pub fn with_timeout(name: &str, timeout: Duration) -> Self {
        Self {
            name: name.to_owned(),
            timeout,
            overrun: None,
            build: Instance::prepare_reset_for,
        }
    }

    /// [`Instance::prepare_reset`] of `payload` on a thread of its own, within the
    /// time limit; the error is the reply.
    pub fn prepare(&mut self, payload: &[u8]) -> Result<PreparedReset, ResetReply> {
        self.prepare_for(payload, Protocol::V1)
    }

    /// As [`Self::prepare`], for a payload sent under `protocol`'s key.
    pub fn prepare_for(&mut self, payload: &[u8], protocol: Protocol) -> Result<PreparedReset, ResetReply> {
        if let Some(previous) = &self.overrun {
            match previous.try_recv() {
                Err(mpsc::TryRecvError::Empty) => {
                    tracing::warn!(instance = %self.name, "reset refused: an earlier build has not ended");
                    return Err(ResetReply::new(
                        Status::InvalidParameters,
                        format!(
                            "the controller of an earlier reset of instance {} is still being built (it took \
                             longer than {:?}, an internal error of the controller core): this instance \
                             takes a reset again once that build has ended",
                            self.name, self.timeout
                        ),
                    ));
                }
                // Ended late (its result is dropped), or its thread is gone.
                Ok(_) | Err(mpsc::TryRecvError::Disconnected) => self.overrun = None,
            }
        }
        let (tx, rx) = mpsc::channel();
        let (name, bytes, build) = (self.name.clone(), payload.to_vec(), self.build);
        let spawned = std::thread::Builder::new()
            .name(format!("reset-{}", self.name))
            .spawn(move || {
                let _ = tx.send(build(&name, &bytes, protocol));
            });
        if let Err(e) = spawned {
            tracing::error!(instance = %self.name, "reset refused: cannot start a thread: {e}");
            return Err(ResetReply::new(
                Status::InvalidParameters,
                format!("the server cannot build a controller now (no thread: {e})"),
            ));
        }
        match rx.recv_timeout(self.timeout) {
            Ok(result) => result,
            Err(mpsc::RecvTimeoutError::Timeout) => {
                tracing::error!(
                    instance = %self.name,
                    "reset refused: its controller was not built within {:?} (a bug of the controller core)",
                    self.timeout
                );
                self.overrun = Some(rx);
                Err(ResetReply::new(
                    Status::InvalidParameters,
                    format!(
                        "invalid configuration: the controller was not built within {:?}: these parameters \
                         are refused (an internal error of the controller core, logged by the server)",
                        self.timeout
                    ),
                ))
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => Err(ResetReply::new(
                Status::InvalidParameters,
                "invalid configuration: the controller cannot be built from these parameters (an internal \
                 error of the server)",
            )),
        }
    }
}

/// The status of a step the controller core refused: a measurement it cannot use
/// is `non_finite_input`, anything else `controller_fault`.
pub fn step_error_status(e: &StepError) -> Status {
    match e {
        StepError::NonFiniteMeasurement { .. }
        | StepError::ImplausibleMeasurement { .. }
        | StepError::NonFiniteReference { .. } => Status::NonFiniteInput,
        StepError::NonFiniteAppliedTorque { .. } => Status::BadAppliedTorque,
        StepError::NonFiniteTorque
        | StepError::NoPlan
        | StepError::NonFiniteOutput { .. }
        | StepError::NonFiniteState
        | StepError::StaleSample { .. }
        | StepError::InvalidState
        // The service steps on the schedule only: never given an external reference.
        | StepError::ExternalReference => Status::ControllerFault,
    }
}

/// Why a step gave no sample.
enum Refusal {
    /// The controller core refused it.
    Step(StepError),
    /// The core computed a sample with this non-finite output (the last guard).
    NonFiniteOutput(&'static str),
}

/// The first output of `sample` that is not finite, if any.
fn non_finite_output(sample: &Sample) -> Option<&'static str> {
    OUTPUTS
        .iter()
        .zip(sample.to_array())
        .find(|(_, v)| !v.is_finite())
        .map(|(signal, _)| signal.name)
}

/// One sample: computed, checked finite, then committed; on any refusal the
/// controller is as it was.
fn advance(controller: &mut Controller, m: Measurement) -> Result<Sample, Refusal> {
    let pending = controller.prepare(m).map_err(Refusal::Step)?;
    if let Some(name) = non_finite_output(&pending.sample) {
        return Err(Refusal::NonFiniteOutput(name));
    }
    controller.commit(&pending).map_err(Refusal::Step)
}

/// Locks an instance shared between a server's threads. A panic while the lock
/// was held (which [`Instance`] itself catches, so only a bug of this crate
/// could cause) does not make the instance unusable: its state is consistent
/// between requests, so the lock is taken over.
pub fn lock(instance: &Mutex<Instance>) -> MutexGuard<'_, Instance> {
    instance.lock().unwrap_or_else(PoisonError::into_inner)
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

    /// The reset reply to `payload` on a fresh instance, and how long it took.
    fn reset_reply(payload: &str) -> (ResetReply, Duration) {
        let mut inst = Instance::new("t", Duration::from_secs(5));
        let started = Instant::now();
        let r = inst.reset(payload.as_bytes(), started);
        (r, started.elapsed())
    }

    #[test]
    fn a_gravity_of_1e308_is_refused_at_once_naming_the_key() {
        let (r, took) = reset_reply(r#"{"controller":{"model":{"g":1e308}}}"#);
        assert_eq!(r.status, Status::InvalidParameters.code(), "{}", r.message);
        assert!(r.message.contains("controller.model.g"), "{}", r.message);
        assert!(took < Duration::from_secs(1), "took {took:?}");
    }

    #[test]
    fn hostile_parameters_are_refused_naming_the_key() {
        for (payload, key) in [
            (
                r#"{"controller":{"sample_time":1e300}}"#,
                "controller.sample_time",
            ),
            (
                r#"{"controller":{"control":{"omega_c":1e100}}}"#,
                "controller.control.omega_c",
            ),
            (
                r#"{"controller":{"luenberger":{"omega_o":1e200}}}"#,
                "controller.luenberger.omega_o",
            ),
            (
                r#"{"controller":{"discretisation":"zero_order_hold","sample_time":1e100}}"#,
                "controller.sample_time",
            ),
            (
                r#"{"trajectory":{"initial":0,"segments":[{"start":0,"end":1e-300,"target":-0.3}]}}"#,
                "trajectory.segments[0]",
            ),
            (
                r#"{"controller":{"model":{"l1":1e200,"lc1":1e200}}}"#,
                "controller.model.l1",
            ),
            (r#"{"controller":{"torque_limit":-1}}"#, "controller.torque_limit"),
            (
                r#"{"controller":{"eso":{"extended_states":1000000}}}"#,
                "controller.eso.extended_states",
            ),
        ] {
            let (r, took) = reset_reply(payload);
            assert_eq!(
                r.status,
                Status::InvalidParameters.code(),
                "{payload}: {}",
                r.message
            );
            assert!(r.message.contains(key), "{payload}: {}", r.message);
            assert!(took < Duration::from_secs(1), "{payload} took {took:?}");
        }
    }

    /// A configuration in range on which the core panicked (nalgebra's matrix
    /// exponential, for the exact discretisation of a fast ESO; found by the FMU
    /// fuzzer): whether the core refuses it or panics, the reset is refused, the
    /// session before it kept, and the instance serves on.
    #[test]
    fn a_panic_of_the_core_is_a_refused_reset() {
        let (mut inst, now) = started();
        assert_eq!(inst.step(&request(0, FRAC_PI_2, 0.0), now).status, 0);
        let payload =
            br#"{"controller":{"discretisation":"zero_order_hold","eso":{"alpha1":100,"extended_states":12}}}"#;
        let r = inst.reset(payload, now);
        assert_eq!(
            Status::from_code(r.status),
            Some(Status::InvalidParameters),
            "{}",
            r.message
        );
        assert!(r.message.contains("controller"), "{}", r.message);
        assert_eq!(inst.step(&request(1, FRAC_PI_2, 0.0), now).status, 0);
        assert_eq!(inst.reset(b"", now).status, 0);
        assert_eq!(inst.step(&request(0, FRAC_PI_2, 0.0), now).status, 0);
    }

    #[test]
    fn the_builder_gives_the_replies_of_the_instance() {
        let mut builder = ResetBuilder::new("t");
        for payload in [
            &b""[..],
            br#"{"controller":{"torque_limit":2.0}}"#,
            br#"{"controller":{"model":{"g":1e308}}}"#,
            b"{not json",
            br#"{"version":7}"#,
        ] {
            let now = Instant::now();
            let mut a = Instance::new("t", Duration::from_secs(5));
            let mut b = Instance::new("t", Duration::from_secs(5));
            let direct = a.reset(payload, now);
            let built = match builder.prepare(payload) {
                Ok(p) => b.start(p, now),
                Err(r) => r,
            };
            assert_eq!(direct, built, "{}", String::from_utf8_lossy(payload));
            assert_eq!(
                a.step(&request(0, FRAC_PI_2, 0.1), now),
                b.step(&request(0, FRAC_PI_2, 0.1), now)
            );
        }
    }

    #[test]
    fn a_build_over_its_time_is_refused_and_holds_off_the_next_until_it_ends() {
        let mut builder = ResetBuilder::with_timeout("t", Duration::from_millis(50));
        builder.build = |name, payload, protocol| {
            std::thread::sleep(Duration::from_millis(400));
            Instance::prepare_reset_for(name, payload, protocol)
        };
        let r = builder.prepare(b"").unwrap_err();
        assert_eq!(Status::from_code(r.status), Some(Status::InvalidParameters));
        assert!(r.message.contains("not built within 50ms"), "{}", r.message);
        // Until the late build has ended, every reset is refused at once.
        let started = Instant::now();
        let r = builder.prepare(b"").unwrap_err();
        assert!(r.message.contains("still being built"), "{}", r.message);
        assert!(started.elapsed() < Duration::from_millis(40));
        // Then they are taken again.
        std::thread::sleep(Duration::from_millis(500));
        builder.build = Instance::prepare_reset_for;
        builder.timeout = Duration::from_secs(5);
        let mut inst = Instance::new("t", Duration::from_secs(5));
        let prepared = builder.prepare(b"").expect("a build after the late one ended");
        assert_eq!(inst.start(prepared, Instant::now()).status, 0);
    }

    /// A session with a torque limit of 2 N·m, at rest upright for steps 0..3.
    fn limited() -> (Instance, Instant) {
        let now = Instant::now();
        let mut inst = Instance::new("t", Duration::from_secs(5));
        let r = inst.reset(br#"{"controller":{"torque_limit":2.0}}"#, now);
        assert_eq!(r.status, 0, "{}", r.message);
        for k in 0..3 {
            assert_eq!(inst.step(&request(k, FRAC_PI_2, 0.0), now).status, 0);
        }
        (inst, now)
    }

    #[test]
    fn implausible_angles_are_non_finite_input_and_poison_nothing() {
        for (theta1, theta2) in [
            (1e308, 1e308),
            (1e300, 0.0),
            (FRAC_PI_2, -1e300),
            (adrc::interface::MAX_ABS_ANGLE * (1.0 + 1e-15), 0.0),
            (f64::MAX, f64::MIN),
        ] {
            let (mut inst, now) = limited();
            let r = inst.step(&request(3, theta1, theta2), now);
            assert_eq!(r.status(), Some(Status::NonFiniteInput), "({theta1}, {theta2})");
            assert_eq!(r.signals(), [0.0; OUTPUT_COUNT]);
            let (mut clean, _) = limited();
            for k in 3..400 {
                let (a, b) = (FRAC_PI_2 + 0.01 * (k as f64 * 0.01).sin(), 0.0);
                let got = inst.step(&request(k, a, b), now);
                let want = clean.step(&request(k, a, b), now);
                assert_eq!(got.status, 0, "k = {k}");
                assert_eq!(
                    got.encode(),
                    want.encode(),
                    "({theta1}, {theta2}) poisoned the session at k = {k}"
                );
            }
        }
        // Exactly four turns is still a measurement.
        let (mut inst, now) = limited();
        let edge = inst.step(&request(3, adrc::interface::MAX_ABS_ANGLE, 0.0), now);
        assert_eq!(edge.status, 0);
    }

    #[test]
    fn every_step_error_has_its_status() {
        let name = "theta1";
        for (e, status) in [
            (
                StepError::NonFiniteMeasurement {
                    name,
                    value: f64::NAN,
                },
                Status::NonFiniteInput,
            ),
            (
                StepError::ImplausibleMeasurement { name, value: 1e300 },
                Status::NonFiniteInput,
            ),
            (
                StepError::NonFiniteReference {
                    name,
                    value: f64::NAN,
                },
                Status::NonFiniteInput,
            ),
            (StepError::NonFiniteTorque, Status::ControllerFault),
            (StepError::NoPlan, Status::ControllerFault),
            (
                StepError::NonFiniteOutput { name: "tau1" },
                Status::ControllerFault,
            ),
            (StepError::NonFiniteState, Status::ControllerFault),
            (
                StepError::StaleSample {
                    prepared: 0,
                    current: 1,
                },
                Status::ControllerFault,
            ),
            (StepError::InvalidState, Status::ControllerFault),
        ] {
            assert_eq!(step_error_status(&e), status, "{e}");
        }
    }

    #[test]
    fn the_last_guard_sees_every_non_finite_output() {
        assert_eq!(non_finite_output(&Sample::default()), None);
        for (i, signal) in OUTPUTS.iter().enumerate() {
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let mut values = [0.5; OUTPUT_COUNT];
                values[i] = bad;
                assert_eq!(non_finite_output(&Sample::from_array(values)), Some(signal.name));
            }
        }
    }

    #[test]
    fn a_poisoned_lock_is_taken_over() {
        let shared = std::sync::Arc::new(Mutex::new(Instance::new("t", Duration::from_secs(5))));
        let s = shared.clone();
        let _ = std::thread::spawn(move || {
            let _guard = s.lock().unwrap();
            panic!("poison the lock (expected in this test)");
        })
        .join();
        assert!(shared.is_poisoned());
        let now = Instant::now();
        assert_eq!(lock(&shared).reset(b"", now).status, 0);
        assert_eq!(lock(&shared).step(&request(0, FRAC_PI_2, 0.0), now).status, 0);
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

    fn started_v2(inst: &mut Instance, payload: &[u8], now: Instant) -> ResetReplyV2 {
        match Instance::prepare_reset_for("t", payload, Protocol::V2) {
            Ok(prepared) => inst.start_v2(prepared, now),
            Err(reply) => ResetReplyV2::new(reply, 0),
        }
    }

    fn request_v2(session: u64, seq: u64, theta: (f64, f64), applied: f64) -> StepRequestV2 {
        StepRequestV2 {
            session,
            seq,
            t: sample_instant(seq, 1e-3),
            theta1: theta.0,
            theta2: theta.1,
            applied_tau1: applied,
        }
    }

    fn angles(k: u64) -> (f64, f64) {
        (
            FRAC_PI_2 + 1e-3 * (k as f64 * 0.01).sin(),
            1e-3 * (k as f64 * 0.02).cos(),
        )
    }

    /// v2 with every τ_k applied gives the bits of the controller in process; with
    /// another applied torque, the bits of `commit_with_torque` with it.
    #[test]
    fn v2_advances_with_the_applied_torque() {
        let config = ControllerConfig::default();
        let schedule = Schedule::paper(&config.model.betas());
        let mut same = Controller::new(&config, schedule.clone()).unwrap();
        let mut held = Controller::new(&config, schedule).unwrap();
        let now = Instant::now();
        let mut inst = Instance::new("t", Duration::from_secs(5));
        let id = started_v2(&mut inst, b"", now).session;
        assert_ne!(id, 0);
        let mut other = Instance::new("u", Duration::from_secs(5));
        let other_id = started_v2(&mut other, b"", now).session;
        let (mut applied_same, mut applied_held) = (0.0, 0.0);
        let mut pending_held: Option<PendingSample> = None;
        for k in 0..6000u64 {
            let m = angles(k);
            let want = same
                .step(Measurement {
                    theta1: m.0,
                    theta2: m.1,
                })
                .unwrap();
            let got = inst.step_v2(&request_v2(id, k, m, applied_same), now);
            assert_eq!((got.status, got.seq, got.session), (0, k, id));
            assert_eq!(
                got.sample().to_array().map(f64::to_bits),
                want.to_array().map(f64::to_bits)
            );
            applied_same = got.tau1;
            // A rig that holds every other torque: the reference commits with what it held.
            if let Some(p) = pending_held {
                held.commit_with_torque(&p, applied_held).unwrap();
            }
            let p = held
                .prepare(Measurement {
                    theta1: m.0,
                    theta2: m.1,
                })
                .unwrap();
            let got = other.step_v2(&request_v2(other_id, k, m, applied_held), now);
            assert_eq!(got.tau1.to_bits(), p.sample.tau1.to_bits(), "sample {k}");
            pending_held = Some(p);
            if k % 2 == 0 {
                applied_held = got.tau1;
            }
        }
        assert_ne!(applied_held, applied_same);
    }

    #[test]
    fn a_live_v2_session_belongs_to_its_client() {
        let now = Instant::now();
        let mut inst = Instance::new("t", Duration::from_secs(5));
        let first = started_v2(&mut inst, b"", now);
        assert_eq!(first.status, 0);
        let m = angles(0);
        assert_eq!(inst.step_v2(&request_v2(first.session, 0, m, 0.0), now).status, 0);
        // Another client: busy; another id: wrong_session; neither touches the session.
        let busy = started_v2(&mut inst, b"", now);
        assert_eq!(
            (Status::from_code(busy.status), busy.session),
            (Some(Status::Busy), 0)
        );
        let wrong = started_v2(
            &mut inst,
            format!(r#"{{"session": {}}}"#, first.session ^ 1).as_bytes(),
            now,
        );
        assert_eq!(Status::from_code(wrong.status), Some(Status::WrongSession));
        let r = inst.step_v2(&request_v2(first.session ^ 1, 1, angles(1), 0.0), now);
        assert_eq!(Status::from_code(r.status), Some(Status::WrongSession));
        // A v1 step cannot drive it either.
        assert_eq!(
            Status::from_code(inst.step(&request(1, 1.5, 0.0), now).status),
            Some(Status::Busy)
        );
        let ok = inst.step_v2(&request_v2(first.session, 1, angles(1), 0.0), now);
        assert_eq!((ok.status, ok.seq), (0, 1));
        // Its own id restarts it; a takeover replaces it.
        let own = started_v2(
            &mut inst,
            format!(r#"{{"session": {}}}"#, first.session).as_bytes(),
            now,
        );
        assert_eq!(own.status, 0);
        assert_ne!(own.session, first.session);
        let taken = started_v2(&mut inst, br#"{"takeover": true}"#, now);
        assert_eq!(taken.status, 0);
        let stale = inst.step_v2(&request_v2(own.session, 0, m, 0.0), now);
        assert_eq!(Status::from_code(stale.status), Some(Status::WrongSession));
        // Once the live session has expired, anyone may start one.
        let later = now + Duration::from_secs(6);
        assert_eq!(started_v2(&mut inst, b"", later).status, 0);
    }

    #[test]
    fn v2_retry_repeats_the_reply_and_refusals_change_nothing() {
        let now = Instant::now();
        let (mut inst, mut twin) = (
            Instance::new("t", Duration::from_secs(5)),
            Instance::new("u", Duration::from_secs(5)),
        );
        let id = started_v2(&mut inst, b"", now).session;
        let twin_id = started_v2(&mut twin, b"", now).session;
        let mut applied = 0.0;
        for k in 0..50u64 {
            let r = request_v2(id, k, angles(k), applied);
            let reply = inst.step_v2(&r, now);
            assert_eq!(reply.status, 0);
            // The same request again: the same reply, nothing advanced.
            assert_eq!(inst.step_v2(&r, now).encode(), reply.encode());
            // The same seq with other bits, a gap, a NaN torque, a wrong time.
            let mut other = r;
            other.theta2 += 1e-9;
            assert_eq!(
                Status::from_code(inst.step_v2(&other, now).status),
                Some(Status::OutOfSequence)
            );
            let gap = request_v2(id, k + 2, angles(k + 2), reply.tau1);
            assert_eq!(
                Status::from_code(inst.step_v2(&gap, now).status),
                Some(Status::OutOfSequence)
            );
            let mut nan = request_v2(id, k + 1, angles(k + 1), f64::NAN);
            assert_eq!(
                Status::from_code(inst.step_v2(&nan, now).status),
                Some(Status::BadAppliedTorque)
            );
            nan.applied_tau1 = f64::INFINITY;
            assert_eq!(
                Status::from_code(inst.step_v2(&nan, now).status),
                Some(Status::BadAppliedTorque)
            );
            let mut late = request_v2(id, k + 1, angles(k + 1), reply.tau1);
            late.t += 1e-6;
            assert_eq!(
                Status::from_code(inst.step_v2(&late, now).status),
                Some(Status::BadTime)
            );
            let mut wild = request_v2(id, k + 1, angles(k + 1), reply.tau1);
            wild.theta1 = 1e9;
            assert_eq!(
                Status::from_code(inst.step_v2(&wild, now).status),
                Some(Status::NonFiniteInput)
            );
            // The twin saw none of the refused requests: the same bits.
            let t = twin.step_v2(&request_v2(twin_id, k, angles(k), applied), now);
            assert_eq!(t.tau1.to_bits(), reply.tau1.to_bits(), "sample {k}");
            applied = reply.tau1;
        }
        assert_eq!(
            inst.step_v2_bytes(&[0u8; 47], now),
            StepReplyV2::error(0, SEQ_UNKNOWN, Status::BadLength)
        );
    }
}
