//! The iceoryx2 side of the client: request-response ports on `step` and
//! `reset`, blocking on the reply events (or spinning with `busy_poll`).

use std::time::{Duration, Instant};

use iceoryx2::prelude::*;

use crate::client::{ClientError, Transport};
use iceoryx2::pending_response::PendingResponse;

use crate::iox::{
    reply_event, service_name, wait_events, Iceoryx2Options, IoxListener, IoxNotifier, ResetClientPort,
    StepClientPort, StepClientPortV2, MAX_RESET_LEN,
};
use crate::wire::{
    names, Protocol, ResetReply, ResetReplyV2, StepReply, StepReplyV2, StepRequest, StepRequestV2,
};

/// How opening a port failed: `service` for a service that cannot be opened
/// (its kind and its name), `port` for a port that cannot be created.
struct OpenErrors<'a> {
    service: &'a dyn Fn(&'static str, &str, &dyn std::fmt::Debug) -> ClientError,
    port: &'a dyn Fn(&'static str, &dyn std::fmt::Debug) -> ClientError,
}

/// The events of one service: the notifier that says a request is there, and
/// the listener of its reply event.
struct Events {
    notifier: IoxNotifier,
    replies: IoxListener,
}

impl Events {
    fn open(node: &Node<ipc::Service>, key: &str, errors: &OpenErrors<'_>) -> Result<Self, ClientError> {
        let event = |name: &str| {
            node.service_builder(&iox_name(name)?)
                .event()
                .open()
                .map_err(|e| (errors.service)("event service", name, &e))
        };
        Ok(Self {
            notifier: event(key)?
                .notifier_builder()
                .create()
                .map_err(|e| (errors.port)("notifier", &e))?,
            replies: event(&reply_event(key))?
                .listener_builder()
                .create()
                .map_err(|e| (errors.port)("listener", &e))?,
        })
    }
}

/// The reset service of one protocol: its client port, its events, its key.
struct ResetChannel {
    port: ResetClientPort,
    events: Events,
    key: String,
}

impl ResetChannel {
    fn open(node: &Node<ipc::Service>, key: String, errors: &OpenErrors<'_>) -> Result<Self, ClientError> {
        let port = node
            .service_builder(&iox_name(&key)?)
            .request_response::<[u8], [u8]>()
            .open()
            .map_err(|e| (errors.service)("reset service", &key, &e))?
            .client_builder()
            .initial_max_slice_len(4096)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .create()
            .map_err(|e| (errors.port)("reset client", &e))?;
        Ok(Self {
            port,
            events: Events::open(node, &key, errors)?,
            key,
        })
    }

    /// Sends `payload` and waits (or spins) for the reply's bytes, at most
    /// `timeout`.
    fn exchange(&self, payload: &[u8], timeout: Duration, busy_poll: bool) -> Result<Vec<u8>, ClientError> {
        if payload.len() > MAX_RESET_LEN {
            return Err(ClientError::Transport(format!(
                "reset payload of {} bytes exceeds {MAX_RESET_LEN}",
                payload.len()
            )));
        }
        let request = self
            .port
            .loan_slice_uninit(payload.len())
            .map_err(|e| terr("reset loan")(&e))?;
        let pending = request
            .write_from_slice(payload)
            .send()
            .map_err(|e| terr("reset send")(&e))?;
        self.events.notifier.notify().map_err(|e| terr("notify")(&e))?;
        wait_until(&self.events.replies, Instant::now() + timeout, busy_poll, || {
            Ok(pending
                .receive()
                .map_err(|e| terr("reset receive")(&e))?
                .map(|r| r.payload().to_vec()))
        })?
        .ok_or_else(|| ClientError::Timeout {
            what: self.key.clone(),
            timeout,
        })
    }
}

/// `name` as an iceoryx2 service name.
fn iox_name(name: &str) -> Result<ServiceName, ClientError> {
    service_name(name).map_err(|e| ClientError::Transport(e.to_string()))
}

/// The v2 ports of an instance (present when the server serves v2).
struct V2Ports {
    step: StepClientPortV2,
    step_events: Events,
    reset: ResetChannel,
    /// The request sent last, until its reply is taken or the next is sent.
    pending: Option<V2Pending>,
    /// Requests sent before it whose replies came too late to be taken: kept
    /// until their reply is there, because iceoryx2 withdraws a request whose
    /// pending response is dropped before the server has taken it, and a v2
    /// session must see every step (a lost one is a gap: out of sequence).
    late: std::collections::VecDeque<V2Pending>,
}

type V2Pending = PendingResponse<ipc::Service, StepRequestV2, (), StepReplyV2, ()>;

/// The most late requests kept waiting for their replies (the oldest is given
/// up beyond; a rig stops long before with its default of 20 misses in a row).
const MAX_LATE: usize = crate::iox::V2_MAX_ACTIVE_REQUESTS - 2;

impl V2Ports {
    /// Drops the late requests the server is done with (its active request is
    /// gone: answered, or the server is gone).
    fn forget_answered(&mut self) {
        self.late.retain(|p| p.is_connected());
    }
}

/// An iceoryx2 connection to one instance.
pub struct Iceoryx2Transport {
    step: StepClientPort,
    step_events: Events,
    reset: ResetChannel,
    step_key: String,
    timeout: Duration,
    busy_poll: bool,
    /// v2's ports, if the server serves v2 (`--protocols`).
    v2: Option<V2Ports>,
    // Dropped last: the ports above belong to it.
    _node: Node<ipc::Service>,
}

// SAFETY: every port and the node are used only through `&mut self`, by one
// thread at a time; iceoryx2's ipc ports are not Sync but do not depend on the
// thread that created them.
unsafe impl Send for Iceoryx2Transport {}

fn terr(context: &str) -> impl Fn(&dyn std::fmt::Debug) -> ClientError + '_ {
    move |e| ClientError::Transport(format!("iceoryx2 {context}: {e:?}"))
}

/// Opens the v2 services of `instance`; an error if the server does not serve them.
fn open_v2(node: &Node<ipc::Service>, instance: &str) -> Result<V2Ports, ClientError> {
    let fail =
        |what: &str, e: &dyn std::fmt::Debug| ClientError::Transport(format!("iceoryx2 v2 {what}: {e:?}"));
    let errors = OpenErrors {
        service: &|kind, _name, e| fail(kind, e),
        port: &|what, e| fail(what, e),
    };
    let (step_key, reset_key) = (Protocol::V2.step(instance), Protocol::V2.reset(instance));
    let step = node
        .service_builder(&iox_name(&step_key)?)
        .request_response::<StepRequestV2, StepReplyV2>()
        .max_active_requests_per_client(crate::iox::V2_MAX_ACTIVE_REQUESTS)
        .open()
        .map_err(|e| fail("step service", &e))?
        .client_builder()
        .create()
        .map_err(|e| fail("step client", &e))?;
    Ok(V2Ports {
        step,
        step_events: Events::open(node, &step_key, &errors)?,
        reset: ResetChannel::open(node, reset_key, &errors)?,
        pending: None,
        late: std::collections::VecDeque::new(),
    })
}

impl Iceoryx2Transport {
    /// Opens the services of `instance`; fails at once when no server has created
    /// them. Every request then fails after `timeout` without a reply.
    pub fn connect(
        options: &Iceoryx2Options,
        instance: &str,
        timeout: Duration,
    ) -> Result<Self, ClientError> {
        names::validate_instance(instance)?;
        let node = options
            .node("pendubot-adrc-client")
            .map_err(|e| ClientError::Transport(e.to_string()))?;
        let step_key = names::step(instance);
        let absent = |name: &str, e: &dyn std::fmt::Debug| {
            ClientError::NoServer(format!(
                "iceoryx2 service {name} cannot be opened ({e:?}): is `pendubot-adrc-service --transport iceoryx2 --instance {instance}` running{}?",
                options.prefix.as_ref().map_or(String::new(), |p| format!(" with prefix {p}"))
            ))
        };
        let errors = OpenErrors {
            service: &|_kind, name, e| absent(name, e),
            port: &|what, e| terr(what)(e),
        };
        let step = node
            .service_builder(&iox_name(&step_key)?)
            .request_response::<StepRequest, StepReply>()
            .open()
            .map_err(|e| absent(&step_key, &e))?
            .client_builder()
            .create()
            .map_err(|e| terr("step client")(&e))?;
        let step_events = Events::open(&node, &step_key, &errors)?;
        let reset = ResetChannel::open(&node, names::reset(instance), &errors)?;
        let v2 = open_v2(&node, instance).ok();
        Ok(Self {
            v2,
            step,
            step_events,
            reset,
            step_key,
            timeout,
            busy_poll: options.busy_poll,
            _node: node,
        })
    }

    /// Waits on `listener` until `ready` gives a value or the timeout passes.
    fn wait_for<T>(
        &self,
        listener: &IoxListener,
        what: &str,
        ready: impl FnMut() -> Result<Option<T>, ClientError>,
    ) -> Result<T, ClientError> {
        wait_until(listener, Instant::now() + self.timeout, self.busy_poll, ready)?.ok_or_else(|| {
            ClientError::Timeout {
                what: what.to_owned(),
                timeout: self.timeout,
            }
        })
    }

    fn v2(&mut self) -> Result<&mut V2Ports, ClientError> {
        self.v2.as_mut().ok_or_else(|| {
            ClientError::NoServer(format!(
                "the server of {} does not serve protocol v2 (pendubot-adrc-service --protocols v1)",
                self.step_key
            ))
        })
    }
}

/// Waits on `listener` (or spins) until `ready` gives a value or `deadline`
/// passes (`None`).
fn wait_until<T>(
    listener: &IoxListener,
    deadline: Instant,
    busy_poll: bool,
    mut ready: impl FnMut() -> Result<Option<T>, ClientError>,
) -> Result<Option<T>, ClientError> {
    loop {
        if let Some(v) = ready()? {
            return Ok(Some(v));
        }
        let now = Instant::now();
        if now >= deadline {
            return Ok(None);
        }
        if busy_poll {
            crate::pacing::spin_once();
        } else {
            wait_events(listener, deadline - now).map_err(|e| ClientError::Transport(e.to_string()))?;
        }
    }
}

impl Transport for Iceoryx2Transport {
    fn reset(&mut self, payload: &[u8]) -> Result<ResetReply, ClientError> {
        let bytes = self.reset.exchange(payload, self.timeout, self.busy_poll)?;
        ResetReply::decode(&bytes).ok_or_else(|| ClientError::BadReply {
            what: self.reset.key.clone(),
            detail: format!("{} bytes, not a reset reply", bytes.len()),
        })
    }

    fn step(&mut self, request: &StepRequest) -> Result<StepReply, ClientError> {
        let pending = self.step.send_copy(*request).map_err(|e| terr("step send")(&e))?;
        self.step_events
            .notifier
            .notify()
            .map_err(|e| terr("notify")(&e))?;
        self.wait_for(&self.step_events.replies, &self.step_key, || {
            Ok(pending
                .receive()
                .map_err(|e| terr("step receive")(&e))?
                .map(|r| *r.payload()))
        })
    }

    fn step_raw(&mut self, _bytes: &[u8]) -> Result<Vec<u8>, ClientError> {
        Err(ClientError::Transport(
            "iceoryx2 carries typed StepRequest structs; raw bytes cannot be sent".into(),
        ))
    }

    fn reset_v2(&mut self, payload: &[u8]) -> Result<ResetReplyV2, ClientError> {
        let (timeout, busy_poll) = (self.timeout, self.busy_poll);
        let reset = &self.v2()?.reset;
        let bytes = reset.exchange(payload, timeout, busy_poll)?;
        ResetReplyV2::decode(&bytes).ok_or_else(|| ClientError::BadReply {
            what: reset.key.clone(),
            detail: format!("{} bytes, not a v2 reset reply", bytes.len()),
        })
    }

    fn send_step_v2(&mut self, request: &StepRequestV2) -> Result<(), ClientError> {
        let v2 = self.v2()?;
        // A reply to the previous request still to come will not be taken; the
        // request is kept until it has come (see `late`).
        if let Some(previous) = v2.pending.take() {
            v2.late.push_back(previous);
            if v2.late.len() > MAX_LATE {
                v2.late.pop_front();
            }
        }
        v2.forget_answered();
        v2.pending = Some(v2.step.send_copy(*request).map_err(|e| terr("step send")(&e))?);
        v2.step_events.notifier.notify().map_err(|e| terr("notify")(&e))?;
        Ok(())
    }

    fn receive_step_v2(&mut self, deadline: Instant) -> Result<Option<StepReplyV2>, ClientError> {
        let busy_poll = self.busy_poll;
        let v2 = self.v2()?;
        let Some(pending) = &v2.pending else {
            return Ok(None);
        };
        let reply = wait_until(&v2.step_events.replies, deadline, busy_poll, || {
            Ok(pending
                .receive()
                .map_err(|e| terr("step receive")(&e))?
                .map(|r| *r.payload()))
        })?;
        if reply.is_some() {
            v2.pending = None;
        }
        Ok(reply)
    }

    fn step_timeout(&self) -> Duration {
        self.timeout
    }
}
