//! The client library: one [`ServiceClient`] over either transport, with
//! timeouts and round-trip statistics. The bundled plant (`pendubot run
//! --controller zenoh|iceoryx2`) wraps it into its controller link.

use std::time::{Duration, Instant};

use crate::reset::ResetParameters;
use crate::stats::RoundTrips;
use crate::status::Status;
use crate::wire::names::InvalidInstanceName;
use crate::wire::{ResetReply, ResetReplyV2, StepReply, StepReplyV2, StepRequest, StepRequestV2};

pub use crate::iceoryx2_client::Iceoryx2Transport;
pub use crate::zenoh_client::ZenohTransport;

/// Why a client call failed.
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    /// No reply within the timeout.
    #[error("no reply to {what} within {timeout:?}: the server is gone or unreachable")]
    Timeout {
        /// The request.
        what: String,
        /// The timeout.
        timeout: Duration,
    },
    /// The server is not there.
    #[error("{0}")]
    NoServer(String),
    /// The instance name cannot be one (so no server can serve it).
    #[error(transparent)]
    InvalidInstance(#[from] InvalidInstanceName),
    /// The server answered with an error status.
    #[error("the server refused {what}: status {} ({code}){}", Status::name_of(*.code), if .message.is_empty() { String::new() } else { format!(": {}", .message) })]
    Refused {
        /// The request.
        what: String,
        /// The status code.
        code: u64,
        /// The server's message (reset) or empty.
        message: String,
    },
    /// The reply does not follow the protocol.
    #[error("malformed reply to {what}: {detail}")]
    BadReply {
        /// The request.
        what: String,
        /// What is wrong.
        detail: String,
    },
    /// The transport failed.
    #[error("{0}")]
    Transport(String),
}

/// One request-reply transport of protocols v1 and v2.
pub trait Transport {
    /// Sends a reset payload, returns the reply.
    fn reset(&mut self, payload: &[u8]) -> Result<ResetReply, ClientError>;
    /// Sends a step request, returns the reply as received.
    fn step(&mut self, request: &StepRequest) -> Result<StepReply, ClientError>;
    /// Sends raw bytes as a step request (to test servers with bad input); returns
    /// the raw reply. Transports with typed payloads may refuse.
    fn step_raw(&mut self, bytes: &[u8]) -> Result<Vec<u8>, ClientError>;

    /// v2: sends a reset payload under `pendubot/adrc/v2/...`, returns the reply.
    fn reset_v2(&mut self, payload: &[u8]) -> Result<ResetReplyV2, ClientError>;
    /// v2: sends a step request and returns at once; its reply is taken by
    /// [`Transport::receive_step_v2`]. A reply to an earlier request that has not
    /// come yet is dropped.
    fn send_step_v2(&mut self, request: &StepRequestV2) -> Result<(), ClientError>;
    /// v2: the reply to the request sent last if it comes by `deadline`; `None`
    /// if it does not (or no request is pending, or its query ended without one).
    fn receive_step_v2(&mut self, deadline: Instant) -> Result<Option<StepReplyV2>, ClientError>;
    /// How long a request may wait for its reply.
    fn step_timeout(&self) -> Duration;

    /// v2: one step, waiting for its reply up to the timeout. A query that ends
    /// early without a reply is sent again, the same bytes, every
    /// [`EARLY_END_PAUSE`] until the timeout: v2's safe retry (docs/PROTOCOL.md §8)
    /// answers a repeat of the last answered request with the same reply and
    /// advances nothing, so a reply lost on the way costs no bits. Through a zenoh
    /// router such early ends come now and then for a few milliseconds with the
    /// server serving (the TLS test's commissioning run lost step 276 so, 0.9 ms
    /// after sending it, and step 421 four times in 2.3 ms).
    fn step_v2(&mut self, request: &StepRequestV2) -> Result<StepReplyV2, ClientError> {
        let timeout = self.step_timeout();
        let sent = Instant::now();
        let mut tries = 0u32;
        loop {
            self.send_step_v2(request)?;
            tries += 1;
            if let Some(reply) = self.receive_step_v2(sent + timeout)? {
                return Ok(reply);
            }
            if sent.elapsed() >= timeout {
                break;
            }
            std::thread::sleep(EARLY_END_PAUSE);
        }
        if tries == 1 {
            return Err(ClientError::Timeout {
                what: format!("v2 step {}", request.seq),
                timeout,
            });
        }
        // The tries ended early without a reply until the timeout: the transport
        // lost the way to the server (e.g. the router or the server went away).
        Err(ClientError::NoServer(format!(
            "v2 step {} ended without a reply {tries} times within the {timeout:?} timeout: \
             the connection to the server or the router was lost",
            request.seq
        )))
    }
}

/// How long [`Transport::step_v2`] waits before it sends a step again whose query
/// ended early without a reply.
pub const EARLY_END_PAUSE: Duration = Duration::from_millis(1);

/// A lockstep client: reset, then steps 0, 1, 2, ...
pub struct ServiceClient {
    transport: Box<dyn Transport + Send>,
    sample_time: f64,
    round_trips: RoundTrips,
    /// The v2 session id (0 before a v2 reset).
    session: u64,
    /// When the v2 step in flight was sent.
    sent_at: Option<Instant>,
}

impl ServiceClient {
    /// A client over `transport`.
    pub fn new(transport: Box<dyn Transport + Send>) -> Self {
        Self {
            transport,
            sample_time: adrc::ControllerConfig::default().sample_time,
            round_trips: RoundTrips::with_capacity(60_000),
            session: 0,
            sent_at: None,
        }
    }

    /// Starts a session with `params`; returns the server's message.
    pub fn reset(&mut self, params: &ResetParameters) -> Result<String, ClientError> {
        let reply = self.transport.reset(&params.encode())?;
        self.started("reset", params, reply.status, reply.message)
    }

    /// After a reset's reply: a refusal is an error; a new session starts its
    /// sample time and round trips afresh. The server's message.
    fn started(
        &mut self,
        what: &str,
        params: &ResetParameters,
        status: u64,
        message: String,
    ) -> Result<String, ClientError> {
        if status != Status::Ok.code() {
            return Err(ClientError::Refused {
                what: what.into(),
                code: status,
                message,
            });
        }
        self.sample_time = params
            .controller
            .as_ref()
            .map_or(self.sample_time, |c| c.sample_time);
        self.round_trips = RoundTrips::with_capacity(60_000);
        Ok(message)
    }

    /// Starts a v2 session with `params` (which may carry `session` or
    /// `takeover`); returns the server's message. The session id is kept for the
    /// steps.
    pub fn reset_v2(&mut self, params: &ResetParameters) -> Result<String, ClientError> {
        let reply = self.transport.reset_v2(&params.encode())?;
        let message = self.started("v2 reset", params, reply.status, reply.message)?;
        self.session = reply.session;
        Ok(message)
    }

    /// Ends the v2 session (`release: true`), so that the instance is free for
    /// the next client at once rather than after the server's session timeout.
    pub fn release_v2(&mut self) -> Result<String, ClientError> {
        let params = ResetParameters {
            session: Some(self.session),
            release: Some(true),
            ..ResetParameters::default()
        };
        let reply = self.transport.reset_v2(&params.encode())?;
        if reply.status != Status::Ok.code() {
            return Err(ClientError::Refused {
                what: "v2 release".into(),
                code: reply.status,
                message: reply.message,
            });
        }
        self.session = 0;
        Ok(reply.message)
    }

    /// The v2 session id (0 before a v2 reset).
    pub fn session(&self) -> u64 {
        self.session
    }

    fn request_v2(&self, seq: u64, t: f64, theta1: f64, theta2: f64, applied_tau1: f64) -> StepRequestV2 {
        StepRequestV2 {
            session: self.session,
            seq,
            t,
            theta1,
            theta2,
            applied_tau1,
        }
    }

    /// One v2 step, waiting for its reply; an error status or a reply to another
    /// seq or session is an error.
    pub fn step_v2(
        &mut self,
        seq: u64,
        t: f64,
        theta1: f64,
        theta2: f64,
        applied_tau1: f64,
    ) -> Result<StepReplyV2, ClientError> {
        let request = self.request_v2(seq, t, theta1, theta2, applied_tau1);
        let started = Instant::now();
        let reply = self.transport.step_v2(&request)?;
        self.round_trips.record(started.elapsed());
        self.checked_v2(seq, reply)
    }

    /// Sends a v2 step without waiting ([`Self::receive_v2`] takes its reply).
    pub fn send_v2(
        &mut self,
        seq: u64,
        t: f64,
        theta1: f64,
        theta2: f64,
        applied_tau1: f64,
    ) -> Result<(), ClientError> {
        let request = self.request_v2(seq, t, theta1, theta2, applied_tau1);
        self.sent_at = Some(Instant::now());
        self.transport.send_step_v2(&request)
    }

    /// The reply to the v2 step `seq` sent last, if it comes by `deadline`; an
    /// error status or a reply to another seq or session is an error.
    pub fn receive_v2(&mut self, seq: u64, deadline: Instant) -> Result<Option<StepReplyV2>, ClientError> {
        let Some(reply) = self.transport.receive_step_v2(deadline)? else {
            return Ok(None);
        };
        if let Some(sent) = self.sent_at.take() {
            self.round_trips.record(sent.elapsed());
        }
        self.checked_v2(seq, reply).map(Some)
    }

    fn checked_v2(&self, seq: u64, reply: StepReplyV2) -> Result<StepReplyV2, ClientError> {
        if reply.status != Status::Ok.code() {
            return Err(ClientError::Refused {
                what: format!("v2 step {seq}"),
                code: reply.status,
                message: String::new(),
            });
        }
        if reply.seq != seq || reply.session != self.session {
            return Err(ClientError::BadReply {
                what: format!("v2 step {seq}"),
                detail: format!("the reply is for seq {} of session {}", reply.seq, reply.session),
            });
        }
        Ok(reply)
    }

    /// The session's sample time (s).
    pub fn sample_time(&self) -> f64 {
        self.sample_time
    }

    /// One step; an error status or a reply to another seq is an error.
    pub fn step(&mut self, seq: u64, t: f64, theta1: f64, theta2: f64) -> Result<StepReply, ClientError> {
        let request = StepRequest {
            seq,
            t,
            theta1,
            theta2,
        };
        let started = Instant::now();
        let reply = self.transport.step(&request)?;
        self.round_trips.record(started.elapsed());
        if reply.status != Status::Ok.code() {
            return Err(ClientError::Refused {
                what: format!("step {seq}"),
                code: reply.status,
                message: String::new(),
            });
        }
        if reply.seq != seq {
            return Err(ClientError::BadReply {
                what: format!("step {seq}"),
                detail: format!("the reply is for seq {}", reply.seq),
            });
        }
        Ok(reply)
    }

    /// A step request whose reply is returned whatever its status.
    pub fn step_unchecked(&mut self, request: &StepRequest) -> Result<StepReply, ClientError> {
        self.transport.step(request)
    }

    /// The transport, for raw requests.
    pub fn transport_mut(&mut self) -> &mut (dyn Transport + Send) {
        self.transport.as_mut()
    }

    /// The round trips of the steps since the last reset.
    pub fn round_trips(&self) -> &RoundTrips {
        &self.round_trips
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEST_TIMEOUT: Duration = Duration::from_millis(50);

    /// A transport whose first `early` step queries end at once without a reply,
    /// and which answers the next one; it counts what it is sent.
    struct EarlyEnds {
        early: u32,
        sent: Vec<StepRequestV2>,
    }

    impl Transport for EarlyEnds {
        fn reset(&mut self, _: &[u8]) -> Result<ResetReply, ClientError> {
            unreachable!("not a v1 client")
        }
        fn step(&mut self, _: &StepRequest) -> Result<StepReply, ClientError> {
            unreachable!("not a v1 client")
        }
        fn step_raw(&mut self, _: &[u8]) -> Result<Vec<u8>, ClientError> {
            unreachable!("not a raw client")
        }
        fn reset_v2(&mut self, _: &[u8]) -> Result<ResetReplyV2, ClientError> {
            unreachable!("the test steps only")
        }
        fn send_step_v2(&mut self, request: &StepRequestV2) -> Result<(), ClientError> {
            self.sent.push(*request);
            Ok(())
        }
        fn receive_step_v2(&mut self, _: Instant) -> Result<Option<StepReplyV2>, ClientError> {
            if self.sent.len() as u32 <= self.early {
                return Ok(None);
            }
            let last = self.sent.last().expect("a request");
            Ok(Some(StepReplyV2 {
                session: last.session,
                seq: last.seq,
                ..StepReplyV2::default()
            }))
        }
        fn step_timeout(&self) -> Duration {
            TEST_TIMEOUT
        }
    }

    fn request() -> StepRequestV2 {
        StepRequestV2 {
            session: 7,
            seq: 276,
            t: 0.276,
            theta1: 1.5,
            theta2: 0.01,
            applied_tau1: 0.3,
        }
    }

    /// A step whose query ends early is sent again, the same request, and its
    /// reply taken.
    #[test]
    fn a_step_that_ends_early_is_sent_again_unchanged() {
        let mut t = EarlyEnds {
            early: 3,
            sent: Vec::new(),
        };
        let reply = t.step_v2(&request()).unwrap();
        assert_eq!((reply.session, reply.seq), (7, 276));
        assert_eq!(t.sent.len(), 4);
        assert!(t.sent.iter().all(|r| r == &request()));
    }

    /// When every try ends early, the step fails at the timeout, saying that the
    /// way to the server was lost.
    #[test]
    fn a_step_that_always_ends_early_fails_at_the_timeout() {
        let mut t = EarlyEnds {
            early: u32::MAX,
            sent: Vec::new(),
        };
        let started = Instant::now();
        let err = t.step_v2(&request()).unwrap_err();
        assert!(started.elapsed() >= TEST_TIMEOUT);
        assert!(matches!(err, ClientError::NoServer(_)), "{err}");
        assert!(
            err.to_string().contains("v2 step 276 ended without a reply"),
            "{err}"
        );
        assert!(t.sent.len() > 1 && t.sent.iter().all(|r| r == &request()));
    }
}
