//! The zenoh server: per instance and protocol served (v1, v2), the queryables
//! `pendubot/adrc/vN/<instance>/step` and `.../reset` and the liveliness token
//! `.../alive`, all on one zenoh session.
//! Each query is handed to the transport-independent [`Instance`]: a step on
//! zenoh's own thread (microseconds), a reset on the instance's reset thread,
//! which builds the controller with a [`ResetBuilder`] (off zenoh's threads, so
//! that no reset, however slow, keeps zenoh from answering the other queries).

use std::borrow::Cow;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use zenoh::liveliness::LivelinessToken;
use zenoh::query::{Query, Queryable};
use zenoh::{Session, Wait};

use crate::session::{self, Instance, ResetBuilder};
use crate::wire::names::{self, InvalidInstances};
use crate::wire::Protocol;
use crate::zenoh_config::{ZenohConfigError, ZenohOptions};

/// An error of the zenoh server.
#[derive(Debug, thiserror::Error)]
pub enum ZenohServerError {
    /// A bad instance name, or one given twice.
    #[error(transparent)]
    InvalidInstances(#[from] InvalidInstances),
    /// A bad zenoh configuration.
    #[error(transparent)]
    Config(#[from] ZenohConfigError),
    /// zenoh refused something.
    #[error("zenoh: {0}")]
    Zenoh(String),
}

fn zerr(e: impl std::fmt::Display) -> ZenohServerError {
    ZenohServerError::Zenoh(e.to_string())
}

struct Served {
    instance: Arc<Mutex<Instance>>,
    /// Per protocol: the step and reset queryables and the liveliness token.
    doors: Vec<(Queryable<()>, Queryable<()>, LivelinessToken)>,
    /// The thread that answers the instance's resets.
    resets: JoinHandle<()>,
}

/// A running zenoh server for one or more instances.
pub struct ZenohServer {
    session: Session,
    served: Vec<Served>,
    stop: Arc<AtomicBool>,
}

/// How often a reset thread looks whether the server is shutting down.
const RESET_TICK: Duration = Duration::from_millis(50);

/// The reset thread of an instance: builds each reset's controller off zenoh's
/// threads and outside the instance's lock ([`ResetBuilder`]), so that a slow
/// reset holds up neither the other instances nor this instance's steps.
fn serve_resets(
    name: String,
    instance: Arc<Mutex<Instance>>,
    queries: mpsc::Receiver<(Query, Protocol)>,
    stop: Arc<AtomicBool>,
) {
    let mut builder = ResetBuilder::new(&name);
    while !stop.load(Ordering::Relaxed) {
        let (query, protocol) = match queries.recv_timeout(RESET_TICK) {
            Ok(q) => q,
            Err(mpsc::RecvTimeoutError::Timeout) => continue,
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        };
        let bytes = payload_of(&query).into_owned();
        let prepared = builder.prepare_for(&bytes, protocol);
        let now = Instant::now();
        let encoded = match (prepared, protocol) {
            (Ok(prepared), Protocol::V1) => session::lock(&instance).start(prepared, now).encode(),
            (Ok(prepared), Protocol::V2) => session::lock(&instance).start_v2(prepared, now).encode(),
            (Err(refused), Protocol::V1) => refused.encode(),
            (Err(refused), Protocol::V2) => crate::wire::ResetReplyV2::new(refused, 0).encode(),
        };
        reply(&query, encoded);
    }
}

/// The query's payload, borrowed when zenoh holds it in one piece (a step's 32
/// bytes always are), copied only otherwise.
fn payload_of(query: &Query) -> Cow<'_, [u8]> {
    query.payload().map_or(Cow::Borrowed(&[]), |p| p.to_bytes())
}

fn reply(query: &Query, bytes: Vec<u8>) {
    if let Err(e) = query.reply(query.key_expr().clone(), bytes).express(true).wait() {
        tracing::warn!(key = %query.key_expr(), "cannot send a reply: {e}");
    }
}

impl ZenohServer {
    /// Opens a zenoh session (peer mode) and serves `instances` over both
    /// protocols, each with its own session state; a session silent for
    /// `session_timeout` is freed.
    pub fn start(
        options: &ZenohOptions,
        instances: &[String],
        session_timeout: Duration,
    ) -> Result<Self, ZenohServerError> {
        Self::start_with(options, instances, session_timeout, &Protocol::ALL)
    }

    /// As [`Self::start`], serving only `protocols` (`--protocols`).
    pub fn start_with(
        options: &ZenohOptions,
        instances: &[String],
        session_timeout: Duration,
        protocols: &[Protocol],
    ) -> Result<Self, ZenohServerError> {
        names::validate_instances(instances)?;
        if protocols.is_empty() {
            return Err(ZenohServerError::Zenoh("no protocol to serve".into()));
        }
        let config = options.config("peer")?;
        let session = zenoh::open(config).wait().map_err(zerr)?;
        let stop = Arc::new(AtomicBool::new(false));
        let mut served = Vec::new();
        for name in instances {
            let instance = Arc::new(Mutex::new(Instance::new(name, session_timeout)));
            let (queries, pending) = mpsc::channel();
            let resets = {
                let (name, instance, stop) = (name.clone(), instance.clone(), stop.clone());
                std::thread::Builder::new()
                    .name(format!("zenoh-reset-{name}"))
                    .spawn(move || serve_resets(name, instance, pending, stop))
                    .map_err(|e| ZenohServerError::Zenoh(format!("cannot start a thread: {e}")))?
            };
            let mut doors = Vec::new();
            for &protocol in protocols {
                let inst = instance.clone();
                let step = session
                    .declare_queryable(protocol.step(name))
                    .callback(move |query: Query| {
                        let bytes = payload_of(&query);
                        let now = Instant::now();
                        let encoded = match protocol {
                            Protocol::V1 => session::lock(&inst).step_bytes(&bytes, now).encode().to_vec(),
                            Protocol::V2 => session::lock(&inst).step_v2_bytes(&bytes, now).encode().to_vec(),
                        };
                        reply(&query, encoded);
                    })
                    .wait()
                    .map_err(zerr)?;
                let queries = queries.clone();
                let reset = session
                    .declare_queryable(protocol.reset(name))
                    .callback(move |query: Query| {
                        // Answered by the instance's reset thread; it is gone only
                        // when the server shuts down.
                        let _ = queries.send((query, protocol));
                    })
                    .wait()
                    .map_err(zerr)?;
                let token = session
                    .liveliness()
                    .declare_token(protocol.alive(name))
                    .wait()
                    .map_err(zerr)?;
                tracing::info!(instance = %name, key = %protocol.step(name), "zenoh instance serving");
                doors.push((step, reset, token));
            }
            served.push(Served {
                instance,
                doors,
                resets,
            });
        }
        Ok(Self {
            session,
            served,
            stop,
        })
    }

    /// This session's zenoh id.
    pub fn zid(&self) -> String {
        self.session.zid().to_string()
    }

    /// Frees the sessions whose clients went silent; call it now and then.
    pub fn housekeeping(&self) {
        let now = Instant::now();
        for s in &self.served {
            session::lock(&s.instance).expire(now);
        }
    }

    /// Withdraws the liveliness tokens and queryables, ends the reset threads
    /// and closes the session.
    pub fn shutdown(self) -> Result<(), ZenohServerError> {
        self.stop.store(true, Ordering::Relaxed);
        for s in self.served {
            for (step, reset, token) in s.doors {
                token.undeclare().wait().map_err(zerr)?;
                step.undeclare().wait().map_err(zerr)?;
                reset.undeclare().wait().map_err(zerr)?;
            }
            if s.resets.join().is_err() {
                tracing::error!("a reset thread panicked");
            }
        }
        self.session.close().wait().map_err(zerr)?;
        tracing::info!("zenoh server closed");
        Ok(())
    }
}
