//! Helpers of the service's integration tests: server processes on loopback
//! ports and unique iceoryx2 prefixes, so tests run in parallel and leave nothing.
#![allow(dead_code)]

pub mod lab;

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::mpsc;
use std::time::Duration;

use adrc::Measurement;
use lockstep::{ControllerLink, LinkError};
use service::client::{Iceoryx2Transport, ZenohTransport};
use service::iox::Iceoryx2Options;
use service::zenoh_config::ZenohOptions;
use service::{ServiceClient, Transport};

static COUNTER: AtomicU32 = AtomicU32::new(0);

/// A free TCP port on 127.0.0.1.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A prefix no other test uses.
pub fn unique_prefix() -> String {
    format!(
        "adrct{}x{}_",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::SeqCst)
    )
}

/// Where a server can be reached.
#[derive(Debug, Clone)]
pub enum Target {
    /// zenoh on `tcp/127.0.0.1:<port>`.
    Zenoh(String),
    /// iceoryx2 with this prefix.
    Iceoryx2(String),
}

impl Target {
    pub fn zenoh() -> Self {
        Target::Zenoh(format!("tcp/127.0.0.1:{}", free_port()))
    }
    pub fn transport(&self, instance: &str, timeout: Duration) -> Result<Box<dyn Transport + Send>, String> {
        self.transport_polling(instance, timeout, false)
    }
    /// A transport that spins on its replies with `busy_poll`.
    pub fn transport_polling(
        &self,
        instance: &str,
        timeout: Duration,
        busy_poll: bool,
    ) -> Result<Box<dyn Transport + Send>, String> {
        match self {
            Target::Zenoh(endpoint) => {
                let options = ZenohOptions {
                    connect: vec![endpoint.clone()],
                    busy_poll,
                    ..ZenohOptions::default()
                };
                ZenohTransport::connect(&options, instance, timeout)
                    .map(|t| Box::new(t) as Box<dyn Transport + Send>)
                    .map_err(|e| e.to_string())
            }
            Target::Iceoryx2(prefix) => {
                let options = Iceoryx2Options {
                    prefix: Some(prefix.clone()),
                    busy_poll,
                };
                Iceoryx2Transport::connect(&options, instance, timeout)
                    .map(|t| Box::new(t) as Box<dyn Transport + Send>)
                    .map_err(|e| e.to_string())
            }
        }
    }
    pub fn client(&self, instance: &str, timeout: Duration) -> ServiceClient {
        ServiceClient::new(self.transport(instance, timeout).expect("connect"))
    }
    pub fn server_args(&self) -> Vec<String> {
        match self {
            Target::Zenoh(endpoint) => vec![
                "--transport".into(),
                "zenoh".into(),
                "--listen".into(),
                endpoint.clone(),
            ],
            Target::Iceoryx2(prefix) => vec![
                "--transport".into(),
                "iceoryx2".into(),
                "--iceoryx2-prefix".into(),
                prefix.clone(),
            ],
        }
    }
}

/// A `pendubot-adrc-service` process, killed when dropped.
pub struct Server {
    pub child: Child,
    pub stdout: mpsc::Receiver<String>,
}

impl Server {
    /// Starts the server for `instances` and waits until it serves.
    pub fn start(target: &Target, instances: &[&str], extra: &[&str]) -> Server {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_pendubot-adrc-service"));
        cmd.args(target.server_args());
        for i in instances {
            cmd.args(["--instance", i]);
        }
        cmd.args(extra).stdout(Stdio::piped()).stderr(Stdio::inherit());
        let mut child = cmd.spawn().expect("spawn pendubot-adrc-service");
        let out = child.stdout.take().unwrap();
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(out).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        let line = rx
            .recv_timeout(Duration::from_secs(30))
            .expect("the server did not start");
        assert!(line.contains("serving"), "unexpected first line: {line}");
        Server { child, stdout: rx }
    }

    /// SIGTERM, then the exit status and the remaining stdout: every line up to the
    /// end of the pipe. (The reader thread may still be passing on the last lines
    /// when the process has exited; taking only what has arrived lost the server's
    /// last line now and then.)
    pub fn terminate(mut self) -> (std::process::ExitStatus, Vec<String>) {
        signal(self.child.id(), "TERM");
        let status =
            wait_timeout(&mut self.child, Duration::from_secs(20)).expect("server did not stop on SIGTERM");
        let deadline = std::time::Instant::now() + Duration::from_secs(10);
        let mut rest = Vec::new();
        // Until the reader thread ends at the end of the pipe (disconnected), or
        // the deadline.
        while let Ok(line) = self
            .stdout
            .recv_timeout(deadline.saturating_duration_since(std::time::Instant::now()))
        {
            rest.push(line);
        }
        (status, rest)
    }

    /// SIGKILL (a crash).
    pub fn kill(mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Sends a signal with kill(1).
pub fn signal(pid: u32, name: &str) {
    let ok = Command::new("kill")
        .arg(format!("-{name}"))
        .arg(pid.to_string())
        .status()
        .unwrap();
    assert!(ok.success());
}

/// Waits for a child with a timeout.
pub fn wait_timeout(child: &mut Child, timeout: Duration) -> Option<std::process::ExitStatus> {
    let start = std::time::Instant::now();
    while start.elapsed() < timeout {
        if let Some(s) = child.try_wait().unwrap() {
            return Some(s);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    None
}

/// The bundled plant's link to a service client.
pub struct Link(pub ServiceClient);

impl ControllerLink for Link {
    fn exchange(&mut self, k: u64, t: f64, m: Measurement) -> Result<adrc::Sample, LinkError> {
        Ok(self.0.step(k, t, m.theta1, m.theta2)?.sample())
    }
}

/// Files whose name starts with `prefix` under iceoryx2's directories.
pub fn iceoryx2_leftovers(prefix: &str) -> Vec<String> {
    let mut found = Vec::new();
    for dir in ["/dev/shm", "/tmp/iceoryx2"] {
        let mut stack = vec![std::path::PathBuf::from(dir)];
        while let Some(d) = stack.pop() {
            let Ok(entries) = std::fs::read_dir(&d) else {
                continue;
            };
            for e in entries.flatten() {
                let p = e.path();
                if p.is_dir() {
                    stack.push(p.clone());
                }
                if e.file_name().to_string_lossy().starts_with(prefix) {
                    found.push(p.display().to_string());
                }
            }
        }
    }
    found
}

/// Runs `test` against a fresh iceoryx2 target (a prefix of its own), then checks
/// that it left nothing behind.
pub fn on_iceoryx2(test: impl FnOnce(Target)) {
    let prefix = unique_prefix();
    test(Target::Iceoryx2(prefix.clone()));
    assert_iceoryx2_clean(&prefix);
}

/// Asserts that a finished iceoryx2 test left only the domain segment, then
/// removes it and asserts that nothing at all is left.
pub fn assert_iceoryx2_clean(prefix: &str) {
    let left: Vec<_> = iceoryx2_leftovers(prefix)
        .into_iter()
        .filter(|f| !f.ends_with(".global_mgmt"))
        .collect();
    assert!(left.is_empty(), "iceoryx2 files left behind: {left:?}");
    let options = Iceoryx2Options {
        prefix: Some(prefix.to_owned()),
        busy_poll: false,
    };
    // SAFETY: the prefix is this test's own and its processes have ended.
    unsafe { service::iox::remove_domain_segment(&options) }.unwrap();
    let left = iceoryx2_leftovers(prefix);
    assert!(left.is_empty(), "iceoryx2 files left behind: {left:?}");
}
