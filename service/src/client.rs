//! The client library: one [`ServiceClient`] over either transport, with
//! timeouts and round-trip statistics. The bundled plant (`pendubot run
//! --controller zenoh|iceoryx2`) wraps it into its controller link.

use std::time::{Duration, Instant};

use crate::reset::ResetParameters;
use crate::stats::RoundTrips;
use crate::status::Status;
use crate::wire::names::InvalidInstanceName;
use crate::wire::{ResetReply, StepReply, StepRequest};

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

/// One request-reply transport of protocol v1.
pub trait Transport {
    /// Sends a reset payload, returns the reply.
    fn reset(&mut self, payload: &[u8]) -> Result<ResetReply, ClientError>;
    /// Sends a step request, returns the reply as received.
    fn step(&mut self, request: &StepRequest) -> Result<StepReply, ClientError>;
    /// Sends raw bytes as a step request (to test servers with bad input); returns
    /// the raw reply. Transports with typed payloads may refuse.
    fn step_raw(&mut self, bytes: &[u8]) -> Result<Vec<u8>, ClientError>;
}

/// A lockstep client: reset, then steps 0, 1, 2, ...
pub struct ServiceClient {
    transport: Box<dyn Transport + Send>,
    sample_time: f64,
    round_trips: RoundTrips,
}

impl ServiceClient {
    /// A client over `transport`.
    pub fn new(transport: Box<dyn Transport + Send>) -> Self {
        Self {
            transport,
            sample_time: adrc::ControllerConfig::default().sample_time,
            round_trips: RoundTrips::with_capacity(60_000),
        }
    }

    /// Starts a session with `params`; returns the server's message.
    pub fn reset(&mut self, params: &ResetParameters) -> Result<String, ClientError> {
        let reply = self.transport.reset(&params.encode())?;
        if reply.status != Status::Ok.code() {
            return Err(ClientError::Refused {
                what: "reset".into(),
                code: reply.status,
                message: reply.message,
            });
        }
        self.sample_time = params
            .controller
            .as_ref()
            .map_or(self.sample_time, |c| c.sample_time);
        self.round_trips = RoundTrips::with_capacity(60_000);
        Ok(reply.message)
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
