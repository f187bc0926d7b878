//! The zenoh side of the client: queriers on `step` and `reset`, client mode;
//! blocking on the reply (or spinning on it with `busy_poll`).

use std::time::{Duration, Instant};

use zenoh::handlers::FifoChannelHandler;
use zenoh::query::{ConsolidationMode, Querier, QueryTarget, Reply};
use zenoh::{Session, Wait};

use crate::client::{ClientError, Transport};
use crate::wire::{names, ResetReply, StepReply, StepRequest};
use crate::zenoh_config::ZenohOptions;

/// A zenoh connection to one instance.
pub struct ZenohTransport {
    _session: Session,
    step: Querier<'static>,
    reset: Querier<'static>,
    step_key: String,
    reset_key: String,
    timeout: Duration,
    busy_poll: bool,
}

fn terr(e: impl std::fmt::Display) -> ClientError {
    ClientError::Transport(format!("zenoh: {e}"))
}

impl ZenohTransport {
    /// Opens a zenoh session in client mode (`options.connect`, default
    /// [`crate::zenoh_config::DEFAULT_ENDPOINT`]) and checks that `instance` is
    /// alive; every request then fails after `timeout` without a reply.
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
        let alive = names::alive(instance);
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
        Ok(Self {
            step: querier(&names::step(instance))?,
            reset: querier(&names::reset(instance))?,
            step_key: names::step(instance),
            reset_key: names::reset(instance),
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
        let replies = querier.get().payload(payload).wait().map_err(terr)?;
        match self.first_reply(&replies) {
            Some(reply) => match reply.result() {
                Ok(sample) => Ok(sample.payload().to_bytes().into_owned()),
                Err(e) => Err(ClientError::BadReply {
                    what: key.clone(),
                    detail: format!(
                        "zenoh error reply: {}",
                        String::from_utf8_lossy(&e.payload().to_bytes())
                    ),
                }),
            },
            None => Err(ClientError::Timeout {
                what: key.clone(),
                timeout: self.timeout,
            }),
        }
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
}
