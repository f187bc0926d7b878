//! The zenoh server: per instance, the queryables `pendubot/adrc/v1/<instance>/step`
//! and `.../reset` and the liveliness token `.../alive`, all on one zenoh session.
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
    _step: Queryable<()>,
    _reset: Queryable<()>,
    token: LivelinessToken,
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
    queries: mpsc::Receiver<Query>,
    stop: Arc<AtomicBool>,
) {
    let mut builder = ResetBuilder::new(&name);
    while !stop.load(Ordering::Relaxed) {
        let query = match queries.recv_timeout(RESET_TICK) {
            Ok(q) => q,
            Err(mpsc::RecvTimeoutError::Timeout) => continue,
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        };
        let bytes = payload_of(&query).into_owned();
        let r = match builder.prepare(&bytes) {
            Ok(prepared) => session::lock(&instance).start(prepared, Instant::now()),
            Err(refused) => refused,
        };
        reply(&query, r.encode());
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
    /// Opens a zenoh session (peer mode) and serves `instances`, each with its own
    /// session state; a session silent for `session_timeout` is freed.
    pub fn start(
        options: &ZenohOptions,
        instances: &[String],
        session_timeout: Duration,
    ) -> Result<Self, ZenohServerError> {
        names::validate_instances(instances)?;
        let config = options.config("peer")?;
        let session = zenoh::open(config).wait().map_err(zerr)?;
        let stop = Arc::new(AtomicBool::new(false));
        let mut served = Vec::new();
        for name in instances {
            let instance = Arc::new(Mutex::new(Instance::new(name, session_timeout)));
            let inst = instance.clone();
            let step = session
                .declare_queryable(names::step(name))
                .callback(move |query: Query| {
                    let bytes = payload_of(&query);
                    let r = session::lock(&inst).step_bytes(&bytes, Instant::now());
                    reply(&query, r.encode().to_vec());
                })
                .wait()
                .map_err(zerr)?;
            let (queries, pending) = mpsc::channel();
            let resets = {
                let (name, instance, stop) = (name.clone(), instance.clone(), stop.clone());
                std::thread::Builder::new()
                    .name(format!("zenoh-reset-{name}"))
                    .spawn(move || serve_resets(name, instance, pending, stop))
                    .map_err(|e| ZenohServerError::Zenoh(format!("cannot start a thread: {e}")))?
            };
            let reset = session
                .declare_queryable(names::reset(name))
                .callback(move |query: Query| {
                    // Answered by the instance's reset thread; it is gone only
                    // when the server shuts down.
                    let _ = queries.send(query);
                })
                .wait()
                .map_err(zerr)?;
            let token = session
                .liveliness()
                .declare_token(names::alive(name))
                .wait()
                .map_err(zerr)?;
            tracing::info!(instance = %name, key = %names::step(name), "zenoh instance serving");
            served.push(Served {
                instance,
                _step: step,
                _reset: reset,
                token,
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
            s.token.undeclare().wait().map_err(zerr)?;
            s._step.undeclare().wait().map_err(zerr)?;
            s._reset.undeclare().wait().map_err(zerr)?;
            if s.resets.join().is_err() {
                tracing::error!("a reset thread panicked");
            }
        }
        self.session.close().wait().map_err(zerr)?;
        tracing::info!("zenoh server closed");
        Ok(())
    }
}
