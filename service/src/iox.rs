//! What the iceoryx2 server and client share: the configuration (a prefix that
//! keeps one set of services apart from another), the service names and the
//! port types.
//!
//! Per instance, protocol v1 uses these iceoryx2 services:
//! - request-response `pendubot/adrc/v1/<instance>/step`: [`StepRequest`] →
//!   [`StepReply`], zero-copy, type names `pendubot_adrc_v1::StepRequest` /
//!   `pendubot_adrc_v1::StepReply`;
//! - request-response `pendubot/adrc/v1/<instance>/reset`: `[u8]` → `[u8]`, the
//!   same bytes as over zenoh;
//! - event services of the same two names: a client notifies one after sending a
//!   request, so the server can block;
//! - event services `<name>/reply`: the server notifies one after answering, so
//!   the client can block.

use std::time::Duration;

use iceoryx2::port::client::Client;
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::server::Server;
use iceoryx2::prelude::*;

use crate::wire::{StepReply, StepReplyV2, StepRequest, StepRequestV2};

/// The server's step port.
pub type StepServer = Server<ipc::Service, StepRequest, (), StepReply, ()>;
/// The server's reset port.
pub type ResetServer = Server<ipc::Service, [u8], (), [u8], ()>;
/// The client's step port.
pub type StepClientPort = Client<ipc::Service, StepRequest, (), StepReply, ()>;
/// The client's v2 step port.
pub type StepClientPortV2 = Client<ipc::Service, StepRequestV2, (), StepReplyV2, ()>;
/// The client's reset port.
pub type ResetClientPort = Client<ipc::Service, [u8], (), [u8], ()>;
/// An event listener.
pub type IoxListener = Listener<ipc::Service>;
/// An event notifier.
pub type IoxNotifier = Notifier<ipc::Service>;

/// The requests a client of the v2 step service may have in flight: a rig
/// sends on while the reply of a late step has not come (the v1 service keeps
/// iceoryx2's default, 4; lockstep has one in flight).
pub const V2_MAX_ACTIVE_REQUESTS: usize = 64;

/// Largest reset payload and reset reply (bytes), as for zenoh.
pub use crate::wire::MAX_RESET_LEN;

/// How to reach iceoryx2.
#[derive(Debug, Clone, Default)]
pub struct Iceoryx2Options {
    /// Prefix of every iceoryx2 file (default: iceoryx2's own `iox2_`); give
    /// processes that must meet the same prefix, and unrelated ones different
    /// prefixes.
    pub prefix: Option<String>,
    /// Spin instead of blocking on events (lowest latency, one core busy).
    pub busy_poll: bool,
}

/// An iceoryx2 error, with what was being done.
#[derive(Debug, thiserror::Error)]
#[error("iceoryx2: {0}")]
pub struct IoxError(pub String);

/// `context: error`.
pub fn ierr(context: &str) -> impl Fn(&dyn std::fmt::Debug) -> IoxError + '_ {
    move |e| IoxError(format!("{context}: {e:?}"))
}

impl Iceoryx2Options {
    /// The iceoryx2 configuration.
    pub fn config(&self) -> Result<Config, IoxError> {
        let mut config = Config::default();
        if let Some(prefix) = &self.prefix {
            config.global.prefix = FileName::new(prefix.as_bytes())
                .map_err(|e| IoxError(format!("invalid iceoryx2 prefix {prefix:?}: {e:?}")))?;
        }
        Ok(config)
    }

    /// A node with this configuration; signals are left to the program.
    pub fn node(&self, name: &str) -> Result<Node<ipc::Service>, IoxError> {
        let config = self.config()?;
        let node_name = NodeName::new(name).map_err(|e| IoxError(format!("node name {name}: {e:?}")))?;
        NodeBuilder::new()
            .name(&node_name)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| IoxError(format!("cannot create node: {e:?}")))
    }
}

/// Blocks on `listener` for up to `timeout`, taking every pending event. A signal
/// that interrupts the wait (SIGCONT after a job-control stop, a handled SIGINT or
/// SIGTERM) is a spurious wake-up, not an error: every caller re-checks what it
/// waits for.
pub fn wait_events(listener: &IoxListener, timeout: Duration) -> Result<(), IoxError> {
    match listener.timed_wait(|_| {}, timeout) {
        Ok(_) | Err(ListenerWaitError::InterruptSignal) => Ok(()),
        Err(e) => Err(ierr("event wait")(&e)),
    }
}

/// An iceoryx2 service name.
pub fn service_name(name: &str) -> Result<ServiceName, IoxError> {
    ServiceName::new(name).map_err(|e| IoxError(format!("service name {name}: {e:?}")))
}

/// The name of the reply-event service of a request-response service.
pub fn reply_event(name: &str) -> String {
    format!("{name}/reply")
}

/// Removes the domain-wide management segment iceoryx2 keeps per prefix (a node
/// counter that outlives every node by design). Tests call it at their end so
/// that their unique prefix leaves nothing behind.
///
/// # Safety
///
/// No process may be using this prefix, now or while the call runs.
pub unsafe fn remove_domain_segment(options: &Iceoryx2Options) -> Result<bool, IoxError> {
    let config = options.config()?;
    // SAFETY: forwarded to the caller.
    unsafe { iceoryx2::testing::remove_global_mgmt_segment::<ipc::Service>(&config) }
        .map_err(|e| IoxError(format!("cannot remove the domain segment: {e:?}")))
}
