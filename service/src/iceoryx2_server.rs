//! The iceoryx2 server: one thread per instance, each with its own node, serving
//! the services of [`crate::iox`] and handing every request to the
//! transport-independent [`Instance`]. It blocks on the request events (or spins
//! with `busy_poll`), frees silent sessions and removes what dead nodes left.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;

use crate::iox::{
    ierr, reply_event, service_name, Iceoryx2Options, IoxError, IoxListener, IoxNotifier, ResetServer,
    StepServer,
};
use crate::session::Instance;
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

struct Ports {
    step: StepServer,
    reset: ResetServer,
    step_requests: IoxListener,
    reset_requests: IoxListener,
    step_replies: IoxNotifier,
    reset_replies: IoxNotifier,
}

fn open_ports(node: &Node<ipc::Service>, instance: &str) -> Result<Ports, IoxError> {
    let step_name = names::step(instance);
    let reset_name = names::reset(instance);
    let step = node
        .service_builder(&service_name(&step_name)?)
        .request_response::<StepRequest, StepReply>()
        .open_or_create()
        .map_err(|e| ierr(&step_name)(&e))?
        .server_builder()
        .create()
        .map_err(|e| ierr("step server")(&e))?;
    let reset = node
        .service_builder(&service_name(&reset_name)?)
        .request_response::<[u8], [u8]>()
        .open_or_create()
        .map_err(|e| ierr(&reset_name)(&e))?
        .server_builder()
        .initial_max_slice_len(4096)
        .allocation_strategy(AllocationStrategy::PowerOfTwo)
        .create()
        .map_err(|e| ierr("reset server")(&e))?;
    let event = |name: &str| {
        node.service_builder(&service_name(name)?)
            .event()
            .open_or_create()
            .map_err(|e| ierr(name)(&e))
    };
    Ok(Ports {
        step_requests: event(&step_name)?
            .listener_builder()
            .create()
            .map_err(|e| ierr("step listener")(&e))?,
        reset_requests: event(&reset_name)?
            .listener_builder()
            .create()
            .map_err(|e| ierr("reset listener")(&e))?,
        step_replies: event(&reply_event(&step_name))?
            .notifier_builder()
            .create()
            .map_err(|e| ierr("step notifier")(&e))?,
        reset_replies: event(&reply_event(&reset_name))?
            .notifier_builder()
            .create()
            .map_err(|e| ierr("reset notifier")(&e))?,
        step,
        reset,
    })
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

/// Answers every waiting request; returns whether there were any.
fn serve_pending(ports: &Ports, instance: &mut Instance) -> Result<bool, IoxError> {
    let mut answered = false;
    while let Some(active) = ports.step.receive().map_err(|e| ierr("step receive")(&e))? {
        let reply = instance.step(active.payload(), Instant::now());
        active.send_copy(reply).map_err(|e| ierr("step reply")(&e))?;
        answered = true;
    }
    if answered {
        ports.step_replies.notify().map_err(|e| ierr("step notify")(&e))?;
    }
    let mut reset_answered = false;
    while let Some(active) = ports.reset.receive().map_err(|e| ierr("reset receive")(&e))? {
        let bytes = instance.reset(active.payload(), Instant::now()).encode();
        let response = active
            .loan_slice_uninit(bytes.len())
            .map_err(|e| ierr("reset loan")(&e))?;
        response
            .write_from_slice(&bytes)
            .send()
            .map_err(|e| ierr("reset reply")(&e))?;
        reset_answered = true;
    }
    if reset_answered {
        ports
            .reset_replies
            .notify()
            .map_err(|e| ierr("reset notify")(&e))?;
    }
    Ok(answered || reset_answered)
}

fn serve(
    options: &Iceoryx2Options,
    name: &str,
    session_timeout: Duration,
    stop: &AtomicBool,
    ready: mpsc::Sender<Result<(), String>>,
) -> Result<(), IoxError> {
    let setup = (|| {
        let node = options.node("pendubot-adrc-service")?;
        cleanup_dead_nodes(&node);
        let ports = open_ports(&node, name)?;
        Ok::<_, IoxError>((node, ports))
    })();
    let (node, ports) = match setup {
        Ok(v) => {
            let _ = ready.send(Ok(()));
            v
        }
        Err(e) => {
            let _ = ready.send(Err(e.to_string()));
            return Err(e);
        }
    };
    tracing::info!(instance = %name, service = %names::step(name), busy_poll = options.busy_poll, "iceoryx2 instance serving");
    let mut instance = Instance::new(name, session_timeout);
    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| ierr("waitset")(&e))?;
    let _step_guard = waitset
        .attach_notification(&ports.step_requests)
        .map_err(|e| ierr("waitset attach")(&e))?;
    let _reset_guard = waitset
        .attach_notification(&ports.reset_requests)
        .map_err(|e| ierr("waitset attach")(&e))?;
    let mut last_housekeeping = Instant::now();
    let mut spins: u32 = 0;
    while !stop.load(Ordering::Relaxed) {
        if !options.busy_poll {
            waitset
                .wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, TICK)
                .map_err(|e| ierr("waitset wait")(&e))?;
        }
        // Drain the events before answering, so that a request arriving later
        // leaves its event for the next wait.
        ports
            .step_requests
            .try_wait(|_| {})
            .map_err(|e| ierr("listener")(&e))?;
        ports
            .reset_requests
            .try_wait(|_| {})
            .map_err(|e| ierr("listener")(&e))?;
        let worked = serve_pending(&ports, &mut instance)?;
        spins = if worked { 0 } else { spins.wrapping_add(1) };
        if !options.busy_poll || spins % 4096 == 0 {
            let now = Instant::now();
            if now.duration_since(last_housekeeping) >= CLEANUP_EVERY {
                instance.expire(now);
                cleanup_dead_nodes(&node);
                last_housekeeping = now;
            }
        }
        if options.busy_poll && !worked {
            std::hint::spin_loop();
        }
    }
    tracing::info!(instance = %name, "iceoryx2 instance closing");
    // Guards, waitset, ports and node are dropped here in that order, which
    // removes this node's iceoryx2 resources.
    Ok(())
}

impl Iceoryx2Server {
    /// Serves `instances`, each on its own thread with its own session state; a
    /// session silent for `session_timeout` is freed. Returns once all serve.
    pub fn start(
        options: &Iceoryx2Options,
        instances: &[String],
        session_timeout: Duration,
    ) -> Result<Self, IoxError> {
        let stop = Arc::new(AtomicBool::new(false));
        let mut server = Self {
            stop: stop.clone(),
            threads: Vec::new(),
        };
        for name in instances {
            names::validate_instance(name).map_err(IoxError)?;
            let (tx, rx) = mpsc::channel();
            let (options, name2, stop) = (options.clone(), name.clone(), stop.clone());
            let handle = std::thread::Builder::new()
                .name(format!("iox2-{name}"))
                .spawn(move || serve(&options, &name2, session_timeout, &stop, tx))
                .map_err(|e| IoxError(format!("cannot start a thread: {e}")))?;
            server.threads.push((name.clone(), handle));
            match rx.recv() {
                Ok(Ok(())) => {}
                Ok(Err(msg)) => {
                    server.shutdown_inner();
                    return Err(IoxError(format!("instance {name}: {msg}")));
                }
                Err(_) => {
                    server.shutdown_inner();
                    return Err(IoxError(format!("instance {name}: the server thread ended")));
                }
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
