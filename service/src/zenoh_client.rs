//! The zenoh side of the client: queriers on `step` and `reset`, client mode;
//! blocking on the reply (or spinning on it with `busy_poll`).

use std::time::{Duration, Instant};

use zenoh::handlers::FifoChannelHandler;
use zenoh::query::{ConsolidationMode, Querier, QueryTarget, Reply};
use zenoh::{Session, Wait};

use crate::client::{ClientError, Transport};
use crate::wire::{
    names, Protocol, ResetReply, ResetReplyV2, StepReply, StepReplyV2, StepRequest, StepRequestV2,
};
use crate::zenoh_config::ZenohOptions;

/// A zenoh connection to one instance.
pub struct ZenohTransport {
    _session: Session,
    step: Querier<'static>,
    reset: Querier<'static>,
    step_v2: Querier<'static>,
    reset_v2: Querier<'static>,
    step_key: String,
    reset_key: String,
    instance: String,
    /// The replies of the v2 step sent last, until the next is sent.
    pending_v2: Option<FifoChannelHandler<Reply>>,
    timeout: Duration,
    busy_poll: bool,
}

fn terr(e: impl std::fmt::Display) -> ClientError {
    ClientError::Transport(format!("zenoh: {e}"))
}

impl ZenohTransport {
    /// Opens a zenoh session in client mode (`options.connect`, default
    /// [`crate::zenoh_config::DEFAULT_ENDPOINT`]), checks that `instance` is
    /// alive, and waits (up to `timeout`) until the queriers of one protocol know
    /// of its queryables; every request then fails after `timeout` without a reply.
    pub fn connect(options: &ZenohOptions, instance: &str, timeout: Duration) -> Result<Self, ClientError> {
        names::validate_instance(instance)?;
        let mut options = options.clone();
        if options.connect.is_empty() && options.config_file.is_none() {
            options.connect = vec![crate::zenoh_config::DEFAULT_ENDPOINT.to_owned()];
        }
        let config = options
            .config("client")
            .map_err(|e| ClientError::Transport(e.to_string()))?;
        let session = zenoh::open(config).wait().map_err(|e| {
            ClientError::NoServer(format!(
                "cannot open a zenoh session to {:?}: {e} (is pendubot-adrc-service running there?)",
                options.connect
            ))
        })?;
        // Either protocol's token: a server may serve v1, v2 or both.
        let alive = format!("pendubot/adrc/*/{instance}/alive");
        let replies = session
            .liveliness()
            .get(&alive)
            .timeout(timeout)
            .wait()
            .map_err(terr)?;
        if replies.recv().is_err() {
            return Err(ClientError::NoServer(format!(
                "no liveliness token {alive} within {timeout:?}: instance {instance} is not served at {:?}",
                options.connect
            )));
        }
        let querier = |key: &str| {
            session
                .declare_querier(key.to_owned())
                .target(QueryTarget::BestMatching)
                .consolidation(ConsolidationMode::None)
                .express(true)
                .timeout(timeout)
                .wait()
                .map_err(terr)
        };
        let (step, reset) = (
            querier(&names::step(instance))?,
            querier(&names::reset(instance))?,
        );
        let (step_v2, reset_v2) = (
            querier(&Protocol::V2.step(instance))?,
            querier(&Protocol::V2.reset(instance))?,
        );
        wait_for_queryables(
            &[[&step, &reset], [&step_v2, &reset_v2]],
            Instant::now() + timeout,
        )?;
        Ok(Self {
            step,
            reset,
            step_v2,
            reset_v2,
            step_key: names::step(instance),
            reset_key: names::reset(instance),
            instance: instance.to_owned(),
            pending_v2: None,
            _session: session,
            timeout,
            busy_poll: options.busy_poll,
        })
    }

    fn ask(&self, reset: bool, payload: Vec<u8>) -> Result<Vec<u8>, ClientError> {
        let (querier, key) = if reset {
            (&self.reset, &self.reset_key)
        } else {
            (&self.step, &self.step_key)
        };
        self.ask_on(querier, key, payload)
    }

    fn ask_on(
        &self,
        querier: &Querier<'static>,
        key: &str,
        payload: Vec<u8>,
    ) -> Result<Vec<u8>, ClientError> {
        let sent = Instant::now();
        let replies = querier.get().payload(payload).wait().map_err(terr)?;
        match self.first_reply(&replies) {
            Some(reply) => reply_bytes(reply, key),
            None if sent.elapsed() < self.timeout => Err(ClientError::NoServer(format!(
                "no reply to {key}: the query ended after {:?}, before the {:?} timeout: \
                 the connection to the server or the router was lost",
                sent.elapsed(),
                self.timeout
            ))),
            None => Err(ClientError::Timeout {
                what: key.to_owned(),
                timeout: self.timeout,
            }),
        }
    }
}

/// Waits until every querier of one of `protocols` (its step and reset) knows of a
/// matching queryable, or until `deadline`. A querier declared a moment ago may not
/// know yet of the queryables its router has: a query it sends then ends at once
/// without a reply (eclipse-zenoh/zenoh#2767, seen here as a reset refused 30 ms
/// after the connection, through a router). Past the deadline it returns all the
/// same, and a request fails with its own error.
fn wait_for_queryables(protocols: &[[&Querier<'static>; 2]], deadline: Instant) -> Result<(), ClientError> {
    loop {
        for queriers in protocols {
            let mut matching = true;
            for querier in queriers {
                matching &= querier.matching_status().wait().map_err(terr)?.matching();
            }
            if matching {
                return Ok(());
            }
        }
        if Instant::now() >= deadline {
            return Ok(());
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// The payload of a reply; a zenoh error reply is an error.
fn reply_bytes(reply: Reply, key: &str) -> Result<Vec<u8>, ClientError> {
    match reply.result() {
        Ok(sample) => Ok(sample.payload().to_bytes().into_owned()),
        Err(e) => Err(ClientError::BadReply {
            what: key.to_owned(),
            detail: format!(
                "zenoh error reply: {}",
                String::from_utf8_lossy(&e.payload().to_bytes())
            ),
        }),
    }
}

impl ZenohTransport {
    /// The first reply, or `None` once the query has ended without one (zenoh
    /// ends it after the querier's timeout). Spinning keeps this thread awake
    /// for the reply instead of having it woken, which is slow on a VM.
    fn first_reply(&self, replies: &FifoChannelHandler<Reply>) -> Option<Reply> {
        if !self.busy_poll {
            return replies.recv().ok();
        }
        // zenoh ends the query after the timeout; the deadline here only guards
        // against a query that never ends.
        let deadline = Instant::now() + 2 * self.timeout;
        loop {
            match replies.try_recv() {
                Ok(Some(reply)) => return Some(reply),
                Ok(None) if Instant::now() < deadline => crate::pacing::spin_once(),
                Ok(None) | Err(_) => return None,
            }
        }
    }
}

impl Transport for ZenohTransport {
    fn reset(&mut self, payload: &[u8]) -> Result<ResetReply, ClientError> {
        let bytes = self.ask(true, payload.to_vec())?;
        ResetReply::decode(&bytes).ok_or_else(|| ClientError::BadReply {
            what: self.reset_key.clone(),
            detail: format!("{} bytes, not a reset reply", bytes.len()),
        })
    }

    fn step(&mut self, request: &StepRequest) -> Result<StepReply, ClientError> {
        let bytes = self.ask(false, request.encode().to_vec())?;
        StepReply::decode(&bytes).ok_or_else(|| ClientError::BadReply {
            what: self.step_key.clone(),
            detail: format!("{} bytes instead of 56", bytes.len()),
        })
    }

    fn step_raw(&mut self, bytes: &[u8]) -> Result<Vec<u8>, ClientError> {
        self.ask(false, bytes.to_vec())
    }

    fn reset_v2(&mut self, payload: &[u8]) -> Result<ResetReplyV2, ClientError> {
        let key = Protocol::V2.reset(&self.instance);
        let bytes = self.ask_on(&self.reset_v2, &key, payload.to_vec())?;
        ResetReplyV2::decode(&bytes).ok_or_else(|| ClientError::BadReply {
            what: key,
            detail: format!("{} bytes, not a v2 reset reply", bytes.len()),
        })
    }

    fn send_step_v2(&mut self, request: &StepRequestV2) -> Result<(), ClientError> {
        // The replies of the previous request, if any are still to come, are
        // dropped with its handler: a late reply is never taken for this one.
        self.pending_v2 = None;
        let replies = self
            .step_v2
            .get()
            .payload(request.encode().to_vec())
            .wait()
            .map_err(terr)?;
        self.pending_v2 = Some(replies);
        Ok(())
    }

    fn receive_step_v2(&mut self, deadline: Instant) -> Result<Option<StepReplyV2>, ClientError> {
        let Some(replies) = &self.pending_v2 else {
            return Ok(None);
        };
        let reply = if self.busy_poll {
            loop {
                match replies.try_recv() {
                    Ok(Some(reply)) => break Some(reply),
                    Ok(None) if Instant::now() < deadline => crate::pacing::spin_once(),
                    Ok(None) | Err(_) => break None,
                }
            }
        } else {
            // Err: the query ended without a reply (zenoh's own timeout).
            replies.recv_deadline(deadline).ok().flatten()
        };
        let Some(reply) = reply else {
            return Ok(None);
        };
        self.pending_v2 = None;
        let key = Protocol::V2.step(&self.instance);
        let bytes = reply_bytes(reply, &key)?;
        StepReplyV2::decode(&bytes)
            .map(Some)
            .ok_or_else(|| ClientError::BadReply {
                what: key,
                detail: format!("{} bytes instead of 64", bytes.len()),
            })
    }

    fn step_timeout(&self) -> Duration {
        self.timeout
    }
}
