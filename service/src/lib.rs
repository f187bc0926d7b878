//! # service — the ADRC as a lockstep service (protocol v1, docs/PROTOCOL.md)
//!
//! A plant sends the measurement of sample k, the controller answers the torque of
//! sample k, over zenoh (network) or iceoryx2 (zero-copy, same host). Both servers
//! hand every request to the one transport-independent [`session::Instance`], which
//! calls [`adrc::Controller::step`] exactly as in process: the same inputs give
//! the same torques to the bit whichever way the controller is reached.
//!
//! - [`wire`]: the 32-byte step request, the 56-byte step reply, the reset reply
//!   and the names of the endpoints;
//! - [`status`]: the status codes;
//! - [`reset`]: the reset payload (session parameters);
//! - [`session`]: the lockstep session of one instance;
//! - [`zenoh_server`], [`iceoryx2_server`]: the servers;
//! - [`client`]: the client library over both transports;
//! - `link` (feature `lockstep`): a session as the plant's `lockstep::ControllerLink`;
//! - [`stats`]: round-trip statistics;
//! - [`pacing`]: waiting for the next slot of a loop paced at the sample rate.

pub mod client;
pub mod iceoryx2_client;
pub mod iceoryx2_server;
pub mod iox;
#[cfg(feature = "lockstep")]
pub mod link;
pub mod pacing;
pub mod reset;
pub mod session;
pub mod stats;
pub mod status;
pub mod wire;
pub mod zenoh_client;
pub mod zenoh_config;
pub mod zenoh_server;

pub use client::{ClientError, ServiceClient, Transport};
pub use reset::ResetParameters;
pub use session::Instance;
pub use stats::{RoundTripSummary, RoundTrips};
pub use status::Status;
pub use wire::{ResetReply, StepReply, StepRequest};
