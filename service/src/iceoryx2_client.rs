//! The iceoryx2 side of the client: request-response ports on `step` and
//! `reset`, blocking on the reply events (or spinning with `busy_poll`).

use std::time::{Duration, Instant};

use iceoryx2::prelude::*;

use crate::client::{ClientError, Transport};
use crate::iox::{
    reply_event, service_name, wait_events, Iceoryx2Options, IoxListener, IoxNotifier, ResetClientPort,
    StepClientPort, MAX_RESET_LEN,
};
use crate::wire::{names, ResetReply, StepReply, StepRequest};

/// An iceoryx2 connection to one instance.
pub struct Iceoryx2Transport {
    step: StepClientPort,
    reset: ResetClientPort,
    step_notifier: IoxNotifier,
    reset_notifier: IoxNotifier,
    step_replies: IoxListener,
    reset_replies: IoxListener,
    step_key: String,
    reset_key: String,
    timeout: Duration,
    busy_poll: bool,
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
        let reset_key = names::reset(instance);
        let absent = |name: &str, e: &dyn std::fmt::Debug| {
            ClientError::NoServer(format!(
                "iceoryx2 service {name} cannot be opened ({e:?}): is `pendubot-adrc-service --transport iceoryx2 --instance {instance}` running{}?",
                options.prefix.as_ref().map_or(String::new(), |p| format!(" with prefix {p}"))
            ))
        };
        let sname = |n: &str| service_name(n).map_err(|e| ClientError::Transport(e.to_string()));
        let step = node
            .service_builder(&sname(&step_key)?)
            .request_response::<StepRequest, StepReply>()
            .open()
            .map_err(|e| absent(&step_key, &e))?
            .client_builder()
            .create()
            .map_err(|e| terr("step client")(&e))?;
        let reset = node
            .service_builder(&sname(&reset_key)?)
            .request_response::<[u8], [u8]>()
            .open()
            .map_err(|e| absent(&reset_key, &e))?
            .client_builder()
            .initial_max_slice_len(4096)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .create()
            .map_err(|e| terr("reset client")(&e))?;
        let event = |name: &str| {
            node.service_builder(&sname(name)?)
                .event()
                .open()
                .map_err(|e| absent(name, &e))
        };
        Ok(Self {
            step_notifier: event(&step_key)?
                .notifier_builder()
                .create()
                .map_err(|e| terr("notifier")(&e))?,
            reset_notifier: event(&reset_key)?
                .notifier_builder()
                .create()
                .map_err(|e| terr("notifier")(&e))?,
            step_replies: event(&reply_event(&step_key))?
                .listener_builder()
                .create()
                .map_err(|e| terr("listener")(&e))?,
            reset_replies: event(&reply_event(&reset_key))?
                .listener_builder()
                .create()
                .map_err(|e| terr("listener")(&e))?,
            step,
            reset,
            step_key,
            reset_key,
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
        mut ready: impl FnMut() -> Result<Option<T>, ClientError>,
    ) -> Result<T, ClientError> {
        let deadline = Instant::now() + self.timeout;
        loop {
            if let Some(v) = ready()? {
                return Ok(v);
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(ClientError::Timeout {
                    what: what.to_owned(),
                    timeout: self.timeout,
                });
            }
            if self.busy_poll {
                crate::pacing::spin_once();
            } else {
                wait_events(listener, deadline - now).map_err(|e| ClientError::Transport(e.to_string()))?;
            }
        }
    }
}

impl Transport for Iceoryx2Transport {
    fn reset(&mut self, payload: &[u8]) -> Result<ResetReply, ClientError> {
        if payload.len() > MAX_RESET_LEN {
            return Err(ClientError::Transport(format!(
                "reset payload of {} bytes exceeds {MAX_RESET_LEN}",
                payload.len()
            )));
        }
        let request = self
            .reset
            .loan_slice_uninit(payload.len())
            .map_err(|e| terr("reset loan")(&e))?;
        let pending = request
            .write_from_slice(payload)
            .send()
            .map_err(|e| terr("reset send")(&e))?;
        self.reset_notifier.notify().map_err(|e| terr("notify")(&e))?;
        let key = self.reset_key.clone();
        let bytes = self.wait_for(&self.reset_replies, &key, || {
            Ok(pending
                .receive()
                .map_err(|e| terr("reset receive")(&e))?
                .map(|r| r.payload().to_vec()))
        })?;
        ResetReply::decode(&bytes).ok_or_else(|| ClientError::BadReply {
            what: key,
            detail: format!("{} bytes, not a reset reply", bytes.len()),
        })
    }

    fn step(&mut self, request: &StepRequest) -> Result<StepReply, ClientError> {
        let pending = self.step.send_copy(*request).map_err(|e| terr("step send")(&e))?;
        self.step_notifier.notify().map_err(|e| terr("notify")(&e))?;
        self.wait_for(&self.step_replies, &self.step_key, || {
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
}
