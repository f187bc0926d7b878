//! The harness of the tests that run the built programs as a lab runs them
//! (netns.rs, tls.rs): the router of Cargo.lock's zenoh, `pendubot` with its
//! service clients, the venv's Python, and processes whose output goes to files.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

static TURN: Mutex<()> = Mutex::new(());
static COUNTER: AtomicU32 = AtomicU32::new(0);

/// One test at a time (a failed one does not stop the others).
pub fn turn() -> MutexGuard<'static, ()> {
    TURN.lock().unwrap_or_else(|e| e.into_inner())
}

/// A number no other caller in this process gets (for file and directory names).
pub fn next_number() -> u32 {
    COUNTER.fetch_add(1, Ordering::SeqCst)
}

/// The repository's root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The version of zenoh in Cargo.lock.
pub fn locked_zenoh_version() -> String {
    let lock = fs::read_to_string(repo().join("Cargo.lock")).unwrap();
    let mut lines = lock.lines();
    while let Some(line) = lines.next() {
        if line == "name = \"zenoh\"" {
            let version = lines.next().unwrap();
            return version
                .strip_prefix("version = \"")
                .and_then(|v| v.strip_suffix('"'))
                .unwrap_or_else(|| panic!("Cargo.lock: {version}"))
                .to_owned();
        }
    }
    panic!("no zenoh in Cargo.lock")
}

/// Without colours in the logs (tracing's), for the files and the messages.
pub fn plain(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut chars = text.chars();
    while let Some(c) = chars.next() {
        if c == '\u{1b}' {
            for c in chars.by_ref() {
                if c.is_ascii_alphabetic() {
                    break;
                }
            }
        } else {
            out.push(c);
        }
    }
    out
}

/// The number after `"key":` in a metrics.json text.
pub fn metric(json: &str, key: &str) -> f64 {
    let at = json
        .find(&format!("\"{key}\":"))
        .unwrap_or_else(|| panic!("no {key} in {json}"));
    json[at + key.len() + 3..]
        .split([',', '\n', '}'])
        .next()
        .unwrap()
        .trim()
        .parse()
        .unwrap()
}

/// Panics, saying why `test` needs root, unless this process is root.
pub fn require_root(test: &str, why: &str) {
    // SAFETY: geteuid has no preconditions.
    let euid = unsafe { libc::geteuid() };
    assert_eq!(
        euid, 0,
        "service/programs/tests/{test} needs root: {why}; run it as root, as CI does (euid here: {euid})"
    );
}

/// zenohd, on PATH or in cargo's bin directory, and the version of Cargo.lock's
/// zenoh (scripts/setup.sh installs it).
pub fn zenohd() -> PathBuf {
    let version = locked_zenoh_version();
    let home = std::env::var_os("CARGO_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cargo")));
    let zenohd = std::env::var_os("PATH")
        .into_iter()
        .flat_map(|p| std::env::split_paths(&p).collect::<Vec<_>>())
        .chain(home.map(|h| h.join("bin")))
        .map(|dir| dir.join("zenohd"))
        .find(|p| p.is_file())
        .unwrap_or_else(|| {
            panic!(
                "no zenohd on PATH nor in cargo's bin directory: scripts/setup.sh installs it \
                 (cargo install zenohd --version ={version} --locked)"
            )
        });
    let out = Command::new(&zenohd).arg("--version").output().unwrap();
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(
        said.contains(&format!("zenohd v{version} ")),
        "{} is not zenohd {version}, the zenoh of Cargo.lock (scripts/setup.sh installs it): {said}",
        zenohd.display()
    );
    zenohd
}

/// The `pendubot` of this build, with its service clients (its `run --help`
/// lists `flag`).
pub fn pendubot_with_clients(flag: &str) -> PathBuf {
    let bin_dir = Path::new(env!("CARGO_BIN_EXE_pendubot-adrc-service"))
        .parent()
        .unwrap();
    let pendubot = bin_dir.join("pendubot");
    let help = Command::new(&pendubot).args(["run", "--help"]).output();
    assert!(
        matches!(&help, Ok(o) if String::from_utf8_lossy(&o.stdout).contains(flag)),
        "{} is missing or was built without its service clients (run-experiment.sh builds it \
         so): cargo build --release -p pendubot-cli -p service-programs first",
        pendubot.display()
    );
    pendubot
}

/// The venv's Python (scripts/setup.sh makes it, with eclipse-zenoh).
pub fn venv_python() -> PathBuf {
    let python = repo().join(".venv/bin/python");
    assert!(
        python.is_file(),
        "no {}: scripts/setup.sh makes it (with eclipse-zenoh)",
        python.display()
    );
    python
}

/// A program the test started, its stdout and stderr in files; killed on drop.
pub struct Proc {
    what: String,
    child: Child,
    stdout: PathBuf,
    stderr: PathBuf,
    started: Instant,
}

impl Proc {
    /// Starts `command` (without colours, no stdin), its output in files of `dir`
    /// named after `name`; `what` names it in messages.
    pub fn spawn(mut command: Command, dir: &Path, name: &str, what: String) -> Proc {
        let n = next_number();
        let stdout = dir.join(format!("{name}-{n}.out"));
        let stderr = dir.join(format!("{name}-{n}.err"));
        let child = command
            .env("NO_COLOR", "1")
            .stdin(Stdio::null())
            .stdout(fs::File::create(&stdout).unwrap())
            .stderr(fs::File::create(&stderr).unwrap())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {what}: {e}"));
        Proc {
            what,
            child,
            stdout,
            stderr,
            started: Instant::now(),
        }
    }

    /// What it wrote on stdout so far.
    pub fn stdout(&self) -> String {
        plain(&fs::read_to_string(&self.stdout).unwrap_or_default())
    }

    /// What it wrote on stderr so far.
    pub fn stderr(&self) -> String {
        plain(&fs::read_to_string(&self.stderr).unwrap_or_default())
    }

    /// All it said, for a failure message.
    pub fn said(&self) -> String {
        format!(
            "--- {} stdout\n{}--- {} stderr\n{}",
            self.what,
            self.stdout(),
            self.what,
            self.stderr()
        )
    }

    /// How long since it was started.
    pub fn ran_for(&self) -> Duration {
        self.started.elapsed()
    }

    /// The line that says `needle`, once it is in its stdout or stderr; panics if
    /// it ends first or after `timeout`.
    pub fn wait_for(&mut self, needle: &str, timeout: Duration) -> String {
        let start = Instant::now();
        loop {
            let text = self.stdout() + &self.stderr();
            if let Some(line) = text.lines().find(|l| l.contains(needle)) {
                return line.to_owned();
            }
            if let Some(status) = self.child.try_wait().unwrap() {
                panic!(
                    "{} ended ({status}) before saying {needle:?}\n{}",
                    self.what,
                    self.said()
                );
            }
            assert!(
                start.elapsed() < timeout,
                "{} did not say {needle:?} within {timeout:?}\n{}",
                self.what,
                self.said()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Its exit status if it ends within `timeout`.
    pub fn wait(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let start = Instant::now();
        loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                return Some(status);
            }
            if start.elapsed() >= timeout {
                return None;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Waits for it to end; kills it and panics after `timeout`.
    pub fn finish(&mut self, timeout: Duration) -> ExitStatus {
        match self.wait(timeout) {
            Some(status) => status,
            None => {
                self.kill();
                panic!(
                    "{} did not end within {timeout:?}: killed\n{}",
                    self.what,
                    self.said()
                )
            }
        }
    }

    /// SIGTERM, and its exit status (SIGKILL after 20 s).
    pub fn terminate(&mut self) -> ExitStatus {
        // SAFETY: kill has no memory preconditions; the pid is our child's.
        unsafe { libc::kill(self.child.id() as i32, libc::SIGTERM) };
        self.finish(Duration::from_secs(20))
    }

    /// SIGKILL, and reaped.
    pub fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.kill();
    }
}
