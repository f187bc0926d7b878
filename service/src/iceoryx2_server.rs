//! The iceoryx2 server: one thread per instance, each with its own node, serving
//! the services of [`crate::iox`] and handing every request to the
//! transport-independent [`Instance`]. It blocks on the request events (or spins
//! with `busy_poll`), frees silent sessions and removes what dead nodes left.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;

use crate::iox::{
    ierr, reply_event, service_name, wait_events, Iceoryx2Options, IoxError, IoxListener, IoxNotifier,
    ResetServer, StepServer,
};
use crate::session::{self, Instance, ResetBuilder};
use crate::wire::{names, StepReply, StepRequest};

/// How often a blocked server wakes to check for shutdown and silent sessions.
const TICK: Duration = Duration::from_millis(50);
/// How often dead nodes' leftovers are looked for while serving.
const CLEANUP_EVERY: Duration = Duration::from_secs(1);

/// A running iceoryx2 server for one or more instances.
pub struct Iceoryx2Server {
    stop: Arc<AtomicBool>,
    threads: Vec<(String, JoinHandle<Result<(), IoxError>>)>,
}

/// The ports of one side (step or reset) of an instance.
struct Side<S> {
    server: S,
    requests: IoxListener,
    replies: IoxNotifier,
}

impl<S> Side<S> {
    /// `server` with the event ports of service `name`: a listener for the
    /// clients' request events, a notifier of `<name>/reply`.
    fn new(node: &Node<ipc::Service>, name: &str, server: S) -> Result<Self, IoxError> {
        let event = |name: &str| {
            node.service_builder(&service_name(name)?)
                .event()
                .open_or_create()
                .map_err(|e| ierr(name)(&e))
        };
        Ok(Self {
            server,
            requests: event(name)?
                .listener_builder()
                .create()
                .map_err(|e| ierr("listener")(&e))?,
            replies: event(&reply_event(name))?
                .notifier_builder()
                .create()
                .map_err(|e| ierr("notifier")(&e))?,
        })
    }
}

fn step_side(node: &Node<ipc::Service>, instance: &str) -> Result<Side<StepServer>, IoxError> {
    let name = names::step(instance);
    let server = node
        .service_builder(&service_name(&name)?)
        .request_response::<StepRequest, StepReply>()
        .open_or_create()
        .map_err(|e| ierr(&name)(&e))?
        .server_builder()
        .create()
        .map_err(|e| ierr("step server")(&e))?;
    Side::new(node, &name, server)
}

fn reset_side(node: &Node<ipc::Service>, instance: &str) -> Result<Side<ResetServer>, IoxError> {
    let name = names::reset(instance);
    let server = node
        .service_builder(&service_name(&name)?)
        .request_response::<[u8], [u8]>()
        .open_or_create()
        .map_err(|e| ierr(&name)(&e))?
        .server_builder()
        .initial_max_slice_len(4096)
        .allocation_strategy(AllocationStrategy::PowerOfTwo)
        .create()
        .map_err(|e| ierr("reset server")(&e))?;
    Side::new(node, &name, server)
}

/// Removes the resources of dead iceoryx2 nodes (of this prefix).
pub fn cleanup_dead_nodes(node: &Node<ipc::Service>) {
    let state = node.try_cleanup_dead_nodes();
    if state.cleanups > 0 || state.failed_cleanups > 0 {
        tracing::info!(
            cleaned = state.cleanups,
            failed = state.failed_cleanups,
            "removed the iceoryx2 resources of dead nodes"
        );
    }
}

type Shared = Arc<Mutex<Instance>>;

/// Answers every waiting step request; returns whether there were any.
fn answer_steps(side: &Side<StepServer>, instance: &Shared) -> Result<bool, IoxError> {
    let mut answered = false;
    while let Some(active) = side.server.receive().map_err(|e| ierr("step receive")(&e))? {
        let reply = session::lock(instance).step(active.payload(), Instant::now());
        active.send_copy(reply).map_err(|e| ierr("step reply")(&e))?;
        answered = true;
    }
    if answered {
        side.replies.notify().map_err(|e| ierr("step notify")(&e))?;
    }
    Ok(answered)
}

/// Answers every waiting reset request, building each controller with
/// `builder` outside the instance's lock (the step thread goes on meanwhile).
fn answer_resets(
    side: &Side<ResetServer>,
    instance: &Shared,
    builder: &mut ResetBuilder,
) -> Result<(), IoxError> {
    let mut answered = false;
    while let Some(active) = side.server.receive().map_err(|e| ierr("reset receive")(&e))? {
        let bytes = match builder.prepare(active.payload()) {
            Ok(prepared) => session::lock(instance).start(prepared, Instant::now()),
            Err(refused) => refused,
        }
        .encode();
        let response = active
            .loan_slice_uninit(bytes.len())
            .map_err(|e| ierr("reset loan")(&e))?;
        response
            .write_from_slice(&bytes)
            .send()
            .map_err(|e| ierr("reset reply")(&e))?;
        answered = true;
    }
    if answered {
        side.replies.notify().map_err(|e| ierr("reset notify")(&e))?;
    }
    Ok(())
}

/// The step thread of an instance: blocks on the step-request event (or spins),
/// then answers. Nothing else runs here, for the lowest latency.
fn serve_steps(
    options: &Iceoryx2Options,
    name: &str,
    instance: Shared,
    stop: &AtomicBool,
    ready: mpsc::Sender<Result<(), String>>,
) -> Result<(), IoxError> {
    let setup = options
        .node("pendubot-adrc-service")
        .and_then(|node| step_side(&node, name).map(|side| (node, side)));
    let (_node, side) = report_ready(setup, &ready)?;
    while !stop.load(Ordering::Relaxed) {
        if !options.busy_poll {
            wait_events(&side.requests, TICK)?;
            answer_steps(&side, &instance)?;
        } else if !answer_steps(&side, &instance)? {
            // Spinning needs no events, and the listener is never drained on
            // purpose: iceoryx2 sends an event's wake-up only when the previous
            // one has been taken, so with the listener left full every client
            // notify is an atomic operation instead of a system call on each side.
            crate::pacing::spin_once();
        }
    }
    Ok(())
}

/// The reset thread of an instance: answers resets (each controller built with a
/// [`ResetBuilder`], within its time limit), frees silent sessions and removes
/// what dead nodes left behind.
fn serve_resets(
    options: &Iceoryx2Options,
    name: &str,
    instance: Shared,
    stop: &AtomicBool,
    ready: mpsc::Sender<Result<(), String>>,
) -> Result<(), IoxError> {
    let setup = options.node("pendubot-adrc-service").and_then(|node| {
        cleanup_dead_nodes(&node);
        reset_side(&node, name).map(|side| (node, side))
    });
    let (node, side) = report_ready(setup, &ready)?;
    let mut builder = ResetBuilder::new(name);
    let mut last_cleanup = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        wait_events(&side.requests, TICK)?;
        answer_resets(&side, &instance, &mut builder)?;
        let now = Instant::now();
        session::lock(&instance).expire(now);
        if now.duration_since(last_cleanup) >= CLEANUP_EVERY {
            cleanup_dead_nodes(&node);
            last_cleanup = now;
        }
    }
    tracing::info!(instance = %name, "iceoryx2 instance closing");
    Ok(())
}

fn report_ready<T>(
    setup: Result<T, IoxError>,
    ready: &mpsc::Sender<Result<(), String>>,
) -> Result<T, IoxError> {
    match setup {
        Ok(v) => {
            let _ = ready.send(Ok(()));
            Ok(v)
        }
        Err(e) => {
            let _ = ready.send(Err(e.to_string()));
            Err(e)
        }
    }
}

impl Iceoryx2Server {
    /// Serves `instances`, each on its own thread with its own session state; a
    /// session silent for `session_timeout` is freed. Returns once all serve.
    pub fn start(
        options: &Iceoryx2Options,
        instances: &[String],
        session_timeout: Duration,
    ) -> Result<Self, IoxError> {
        names::validate_instances(instances).map_err(|e| IoxError(e.to_string()))?;
        let stop = Arc::new(AtomicBool::new(false));
        let mut server = Self {
            stop: stop.clone(),
            threads: Vec::new(),
        };
        for name in instances {
            let instance: Shared = Arc::new(Mutex::new(Instance::new(name, session_timeout)));
            type Serve = fn(
                &Iceoryx2Options,
                &str,
                Shared,
                &AtomicBool,
                mpsc::Sender<Result<(), String>>,
            ) -> Result<(), IoxError>;
            for (role, serve) in [("reset", serve_resets as Serve), ("step", serve_steps as Serve)] {
                let (tx, rx) = mpsc::channel();
                let (options, name2, stop, instance) =
                    (options.clone(), name.clone(), stop.clone(), instance.clone());
                let handle = std::thread::Builder::new()
                    .name(format!("iox2-{role}-{name}"))
                    .spawn(move || serve(&options, &name2, instance, &stop, tx))
                    .map_err(|e| IoxError(format!("cannot start a thread: {e}")))?;
                server.threads.push((format!("{name} ({role})"), handle));
                let failure = match rx.recv() {
                    Ok(Ok(())) => None,
                    Ok(Err(msg)) => Some(msg),
                    Err(_) => Some("the server thread ended".to_owned()),
                };
                if let Some(msg) = failure {
                    server.shutdown_inner();
                    return Err(IoxError(format!("instance {name}: {msg}")));
                }
            }
            tracing::info!(instance = %name, service = %names::step(name), busy_poll = options.busy_poll, "iceoryx2 instance serving");
        }
        Ok(server)
    }

    fn shutdown_inner(&mut self) -> Vec<String> {
        self.stop.store(true, Ordering::Relaxed);
        let mut errors = Vec::new();
        for (name, handle) in self.threads.drain(..) {
            match handle.join() {
                Ok(Ok(())) => {}
                Ok(Err(e)) => errors.push(format!("instance {name}: {e}")),
                Err(_) => errors.push(format!("instance {name}: the server thread panicked")),
            }
        }
        errors
    }

    /// Whether every instance thread still serves.
    pub fn is_serving(&self) -> bool {
        self.threads.iter().all(|(_, h)| !h.is_finished())
    }

    /// Stops every instance and removes its iceoryx2 resources.
    pub fn shutdown(mut self) -> Result<(), IoxError> {
        let errors = self.shutdown_inner();
        if errors.is_empty() {
            tracing::info!("iceoryx2 server closed");
            Ok(())
        } else {
            Err(IoxError(errors.join("; ")))
        }
    }
}

impl Drop for Iceoryx2Server {
    fn drop(&mut self) {
        self.shutdown_inner();
    }
}
