//! # service — the ADRC as a lockstep service (protocol v1, docs/PROTOCOL.md)
//!
//! A plant sends the measurement of sample k, the controller answers the torque of
//! sample k, over zenoh (network) or iceoryx2 (zero-copy, same host). Both servers
//! hand every request to the one transport-independent `session::Instance`, which
//! calls [`adrc::Controller::step`] exactly as in process: the same inputs give
//! the same torques to the bit whichever way the controller is reached.
//!
//! What both sides share:
//! - [`wire`]: the 32-byte step request, the 56-byte step reply, the reset reply
//!   and the names of the endpoints;
//! - [`status`]: the status codes;
//! - [`reset`]: the reset payload (session parameters);
//! - [`zenoh_config`], [`iox`]: how to reach each transport;
//! - [`stats`]: round-trip statistics;
//! - [`pacing`]: waiting for the next slot of a loop paced at the sample rate.
//!
//! Behind cargo features, so that a client links no server code (`pendubot` takes
//! `client`, `lockstep` and `cli` only):
//! - `server` (default): `session`, the lockstep session of one instance, and the
//!   servers `zenoh_server`, `iceoryx2_server`;
//! - `client` (default): `client`, the client library over both transports
//!   (`zenoh_client`, `iceoryx2_client`);
//! - `lockstep`: `link`, a session as the plant's `lockstep::ControllerLink`;
//! - `cli`: `args`, the transports' command-line flags (clap) that the programs
//!   share, and `realtime`, the real-time knobs (`--cpu`, `--rt-priority`,
//!   `--mlockall`).
//!
//! The programs `pendubot-adrc-service` and `service-bench` are the package
//! `service-programs` (service/programs).

#[cfg(feature = "cli")]
pub mod args;
#[cfg(feature = "client")]
pub mod client;
#[cfg(feature = "client")]
pub mod iceoryx2_client;
#[cfg(feature = "server")]
pub mod iceoryx2_server;
pub mod iox;
#[cfg(feature = "lockstep")]
pub mod link;
pub mod pacing;
#[cfg(feature = "cli")]
pub mod realtime;
pub mod reset;
#[cfg(feature = "server")]
pub mod session;
pub mod stats;
pub mod status;
pub mod wire;
#[cfg(feature = "client")]
pub mod zenoh_client;
pub mod zenoh_config;
#[cfg(feature = "server")]
pub mod zenoh_server;

#[cfg(feature = "client")]
pub use client::{ClientError, ServiceClient, Transport};
pub use reset::ResetParameters;
#[cfg(feature = "server")]
pub use session::Instance;
pub use stats::{RoundTripSummary, RoundTrips};
pub use status::Status;
pub use wire::{ResetReply, StepReply, StepRequest};
