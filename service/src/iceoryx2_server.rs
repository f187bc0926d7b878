//! The iceoryx2 server: one thread per instance, each with its own node, serving
//! the services of [`crate::iox`] and handing every request to the
//! transport-independent [`Instance`]. It blocks on the request events (or spins
//! with `busy_poll`), frees silent sessions and removes what dead nodes left.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;

use iceoryx2::port::server::Server;

use crate::iox::{
    ierr, reply_event, service_name, wait_events, Iceoryx2Options, IoxError, IoxListener, IoxNotifier,
    ResetServer,
};
use crate::session::{self, Instance, ResetBuilder};
use crate::wire::{names, Protocol, ResetReplyV2, StepReply, StepReplyV2, StepRequest, StepRequestV2};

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

/// A typed step server of one protocol: its request and reply structs.
type TypedStepServer<Req, Rep> = Server<ipc::Service, Req, (), Rep, ()>;

fn step_side<Req, Rep>(
    node: &Node<ipc::Service>,
    name: &str,
    active_requests: usize,
) -> Result<Side<TypedStepServer<Req, Rep>>, IoxError>
where
    Req: std::fmt::Debug + ZeroCopySend + Copy + 'static,
    Rep: std::fmt::Debug + ZeroCopySend + Copy + 'static,
{
    let server = node
        .service_builder(&service_name(name)?)
        .request_response::<Req, Rep>()
        .max_active_requests_per_client(active_requests)
        .open_or_create()
        .map_err(|e| ierr(name)(&e))?
        .server_builder()
        .create()
        .map_err(|e| ierr("step server")(&e))?;
    Side::new(node, name, server)
}

fn reset_side(node: &Node<ipc::Service>, name: &str) -> Result<Side<ResetServer>, IoxError> {
    let server = node
        .service_builder(&service_name(name)?)
        .request_response::<[u8], [u8]>()
        .open_or_create()
        .map_err(|e| ierr(name)(&e))?
        .server_builder()
        .initial_max_slice_len(4096)
        .allocation_strategy(AllocationStrategy::PowerOfTwo)
        .create()
        .map_err(|e| ierr("reset server")(&e))?;
    Side::new(node, name, server)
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

/// Answers every waiting step request with `step`; returns whether there were any.
fn answer_steps<Req, Rep>(
    side: &Side<TypedStepServer<Req, Rep>>,
    instance: &Shared,
    step: fn(&mut Instance, &Req, Instant) -> Rep,
) -> Result<bool, IoxError>
where
    Req: std::fmt::Debug + ZeroCopySend + Copy + 'static,
    Rep: std::fmt::Debug + ZeroCopySend + Copy + 'static,
{
    let mut answered = false;
    while let Some(active) = side.server.receive().map_err(|e| ierr("step receive")(&e))? {
        let reply = step(&mut session::lock(instance), active.payload(), Instant::now());
        // A client that has stopped waiting (a rig past its deadline drops the
        // request it sent before) or is gone cannot take its reply: that is the
        // client's loss, not a reason to stop serving.
        if let Err(e) = active.send_copy(reply) {
            tracing::debug!("a step reply could not be delivered: {e:?}");
        }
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
    protocol: Protocol,
) -> Result<(), IoxError> {
    let mut answered = false;
    while let Some(active) = side.server.receive().map_err(|e| ierr("reset receive")(&e))? {
        let now = Instant::now();
        let bytes = match (builder.prepare_for(active.payload(), protocol), protocol) {
            (Ok(prepared), Protocol::V1) => session::lock(instance).start(prepared, now).encode(),
            (Ok(prepared), Protocol::V2) => session::lock(instance).start_v2(prepared, now).encode(),
            (Err(refused), Protocol::V1) => refused.encode(),
            (Err(refused), Protocol::V2) => ResetReplyV2::new(refused, 0).encode(),
        };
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

/// The step thread of an instance for one protocol: blocks on the step-request
/// event (or spins), then answers. Nothing else runs here, for the lowest latency.
fn serve_steps(
    options: &Iceoryx2Options,
    name: &str,
    instance: Shared,
    stop: &AtomicBool,
    ready: mpsc::Sender<Result<(), String>>,
    protocol: Protocol,
) -> Result<(), IoxError> {
    match protocol {
        Protocol::V1 => serve_typed_steps::<StepRequest, StepReply>(
            options,
            name,
            instance,
            stop,
            ready,
            protocol,
            Instance::step,
        ),
        Protocol::V2 => serve_typed_steps::<StepRequestV2, StepReplyV2>(
            options,
            name,
            instance,
            stop,
            ready,
            protocol,
            Instance::step_v2,
        ),
    }
}

#[allow(clippy::too_many_arguments)]
fn serve_typed_steps<Req, Rep>(
    options: &Iceoryx2Options,
    name: &str,
    instance: Shared,
    stop: &AtomicBool,
    ready: mpsc::Sender<Result<(), String>>,
    protocol: Protocol,
    step: fn(&mut Instance, &Req, Instant) -> Rep,
) -> Result<(), IoxError>
where
    Req: std::fmt::Debug + ZeroCopySend + Copy + 'static,
    Rep: std::fmt::Debug + ZeroCopySend + Copy + 'static,
{
    let setup = options.node("pendubot-adrc-service").and_then(|node| {
        let active = match protocol {
            Protocol::V1 => 4,
            Protocol::V2 => crate::iox::V2_MAX_ACTIVE_REQUESTS,
        };
        step_side::<Req, Rep>(&node, &protocol.step(name), active).map(|side| (node, side))
    });
    let (_node, side) = report_ready(setup, &ready)?;
    while !stop.load(Ordering::Relaxed) {
        if !options.busy_poll {
            wait_events(&side.requests, TICK)?;
            answer_steps(&side, &instance, step)?;
        } else if !answer_steps(&side, &instance, step)? {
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
    protocol: Protocol,
) -> Result<(), IoxError> {
    let setup = options.node("pendubot-adrc-service").and_then(|node| {
        cleanup_dead_nodes(&node);
        reset_side(&node, &protocol.reset(name)).map(|side| (node, side))
    });
    let (node, side) = report_ready(setup, &ready)?;
    let mut builder = ResetBuilder::new(name);
    let mut last_cleanup = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        wait_events(&side.requests, TICK)?;
        answer_resets(&side, &instance, &mut builder, protocol)?;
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
    /// Serves `instances` over both protocols, each instance with its own
    /// session state and threads; a session silent for `session_timeout` is
    /// freed. Returns once all serve.
    pub fn start(
        options: &Iceoryx2Options,
        instances: &[String],
        session_timeout: Duration,
    ) -> Result<Self, IoxError> {
        Self::start_with(options, instances, session_timeout, &Protocol::ALL)
    }

    /// As [`Self::start`], serving only `protocols` (`--protocols`).
    pub fn start_with(
        options: &Iceoryx2Options,
        instances: &[String],
        session_timeout: Duration,
        protocols: &[Protocol],
    ) -> Result<Self, IoxError> {
        names::validate_instances(instances).map_err(|e| IoxError(e.to_string()))?;
        if protocols.is_empty() {
            return Err(IoxError("no protocol to serve".into()));
        }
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
                Protocol,
            ) -> Result<(), IoxError>;
            for &protocol in protocols {
                for (role, serve) in [("reset", serve_resets as Serve), ("step", serve_steps as Serve)] {
                    let (tx, rx) = mpsc::channel();
                    let (options, name2, stop, instance) =
                        (options.clone(), name.clone(), stop.clone(), instance.clone());
                    let handle = std::thread::Builder::new()
                        .name(format!("iox2-{role}-{}-{name}", protocol.tag()))
                        .spawn(move || serve(&options, &name2, instance, &stop, tx, protocol))
                        .map_err(|e| IoxError(format!("cannot start a thread: {e}")))?;
                    server
                        .threads
                        .push((format!("{name} ({role}, {})", protocol.tag()), handle));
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
                tracing::info!(instance = %name, service = %protocol.step(name), busy_poll = options.busy_poll, "iceoryx2 instance serving");
            }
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
