//! The zenoh server: per instance, the queryables `pendubot/adrc/v1/<instance>/step`
//! and `.../reset` and the liveliness token `.../alive`, all on one zenoh session.
//! Each query is handed to the transport-independent [`Instance`].

use std::borrow::Cow;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use zenoh::liveliness::LivelinessToken;
use zenoh::query::{Query, Queryable};
use zenoh::{Session, Wait};

use crate::session::Instance;
use crate::wire::names::{self, InvalidInstanceName};
use crate::zenoh_config::{ZenohConfigError, ZenohOptions};

/// An error of the zenoh server.
#[derive(Debug, thiserror::Error)]
pub enum ZenohServerError {
    /// A bad instance name.
    #[error(transparent)]
    InvalidInstance(#[from] InvalidInstanceName),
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
}

/// A running zenoh server for one or more instances.
pub struct ZenohServer {
    session: Session,
    served: Vec<Served>,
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
        for name in instances {
            names::validate_instance(name)?;
        }
        let config = options.config("peer")?;
        let session = zenoh::open(config).wait().map_err(zerr)?;
        let mut served = Vec::new();
        for name in instances {
            let instance = Arc::new(Mutex::new(Instance::new(name, session_timeout)));
            let inst = instance.clone();
            let step = session
                .declare_queryable(names::step(name))
                .callback(move |query: Query| {
                    let bytes = payload_of(&query);
                    let r = inst
                        .lock()
                        .expect("instance lock")
                        .step_bytes(&bytes, Instant::now());
                    reply(&query, r.encode().to_vec());
                })
                .wait()
                .map_err(zerr)?;
            let inst = instance.clone();
            let reset = session
                .declare_queryable(names::reset(name))
                .callback(move |query: Query| {
                    let bytes = payload_of(&query);
                    let r = inst.lock().expect("instance lock").reset(&bytes, Instant::now());
                    reply(&query, r.encode());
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
            });
        }
        Ok(Self { session, served })
    }

    /// This session's zenoh id.
    pub fn zid(&self) -> String {
        self.session.zid().to_string()
    }

    /// Frees the sessions whose clients went silent; call it now and then.
    pub fn housekeeping(&self) {
        let now = Instant::now();
        for s in &self.served {
            s.instance.lock().expect("instance lock").expire(now);
        }
    }

    /// Withdraws the liveliness tokens and queryables and closes the session.
    pub fn shutdown(self) -> Result<(), ZenohServerError> {
        for s in self.served {
            s.token.undeclare().wait().map_err(zerr)?;
            s._step.undeclare().wait().map_err(zerr)?;
            s._reset.undeclare().wait().map_err(zerr)?;
        }
        self.session.close().wait().map_err(zerr)?;
        tracing::info!("zenoh server closed");
        Ok(())
    }
}
