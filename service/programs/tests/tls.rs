//! Secured (issue 12): TLS with mutual authentication and access control, the lab
//! of docs/DEPLOYMENT.md run as it is written there, on one host against
//! 127.0.0.1 (a free port). The certificates are made by the guide's `openssl`
//! blocks, the router is zenohd 1.10.2 with docs/examples/zenohd-acl.json5 (its
//! placeholders `${LISTEN}` and `${CERTS}` replaced), the service and the rig run
//! the guide's command lines with its `service.json5` and `rig1.json5` (`${ROUTER}`
//! and `${CERTS}` replaced): every block the guide shows is read from it (a
//! `<!-- tls.rs: NAME -->` line before it), so what it shows is what runs here.
//!
//! - rig1's lockstep run through TLS and the router gives the trace of
//!   `--controller inproc` to the bit; the real-time rig run (`--rig`) and the
//!   guide's custom Python rig (protocol v2) succeed too;
//! - rig1's certificate on instance rig2 is refused by access control: the run
//!   fails with a clear error within the service timeout and the service never
//!   starts a session for rig2 (rig2's own certificate does);
//! - a client whose certificate is from another authority (with CN=rig1), and a
//!   client without a certificate, cannot even connect;
//! - rig1's certificate cannot pose as the service: the token and queryables it
//!   declares never pass the router.
//!
//! Needs root (the real-time knobs of the guide: SCHED_FIFO, mlockall), 2 CPUs,
//! `openssl` 3, zenohd 1.10.2 (scripts/setup.sh), the venv's Python (eclipse-zenoh)
//! and `pendubot` built beside this package's programs: `cargo build --release -p
//! pendubot-cli -p service-programs` first. The two tests take turns.

mod common;

use std::fs;
use std::path::PathBuf;
use std::process::{Command, ExitStatus};
use std::time::Duration;

use common::free_port;
use common::lab::{
    metric, next_number, pendubot_with_clients, repo, require_root, turn, venv_python, zenohd, Proc,
};

/// The service timeout of `pendubot run` (its default; the guide gives none).
const SERVICE_TIMEOUT: Duration = Duration::from_secs(2);

/// The block of docs/DEPLOYMENT.md after its line `<!-- tls.rs: NAME -->`: the
/// lines between the fences.
fn block(name: &str) -> String {
    let guide = fs::read_to_string(repo().join("docs/DEPLOYMENT.md")).unwrap();
    let marker = format!("<!-- tls.rs: {name} -->");
    let mut lines = guide.lines().skip_while(|l| l.trim() != marker);
    assert!(lines.next().is_some(), "docs/DEPLOYMENT.md has no {marker} line");
    let fence = lines.next().unwrap_or_default();
    assert!(
        fence.starts_with("```"),
        "docs/DEPLOYMENT.md: {marker} is not followed by a code block"
    );
    let body: Vec<&str> = lines.take_while(|l| !l.starts_with("```")).collect();
    body.join("\n") + "\n"
}

/// The command lines of a shell block of the guide: `\`-continued lines joined,
/// comments and blank lines left out, split at blanks (the guide's command lines
/// quote nothing).
fn commands(name: &str) -> Vec<Vec<String>> {
    let text = block(name).replace("\\\n", " ");
    let found: Vec<Vec<String>> = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .map(|l| {
            assert!(
                !l.contains(['"', '\'', '$', '|', '>', ';', '&']),
                "the {name} block: {l} is more than a plain command line"
            );
            l.split_whitespace().map(str::to_owned).collect()
        })
        .collect();
    assert!(!found.is_empty(), "the {name} block has no command");
    found
}

/// The guide's only command line of block `name`.
fn command(name: &str) -> Vec<String> {
    let mut all = commands(name);
    assert_eq!(all.len(), 1, "the {name} block has one command line");
    all.remove(0)
}

/// `cmd` with the value after `flag` replaced by `value`.
fn with_flag(cmd: &[String], flag: &str, value: &str) -> Vec<String> {
    let at = cmd
        .iter()
        .position(|a| a == flag)
        .unwrap_or_else(|| panic!("{} has no {flag}", cmd.join(" ")));
    let mut out = cmd.to_vec();
    out[at + 1] = value.to_owned();
    out
}

/// What the tests need: root, 2 CPUs, `openssl`, the router, `pendubot`, the
/// venv's Python.
struct Tools {
    zenohd: PathBuf,
    pendubot: PathBuf,
    service: PathBuf,
    python: PathBuf,
}

impl Tools {
    fn find() -> Tools {
        require_root(
            "tls.rs",
            "docs/DEPLOYMENT.md runs the service and the rig with --rt-priority and --mlockall",
        );
        let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
        assert!(
            cpus >= 2,
            "service/programs/tests/tls.rs needs 2 CPUs: docs/DEPLOYMENT.md pins the service to CPU 1 \
             and the rig to CPU 0 ({cpus} here)"
        );
        let openssl = Command::new("openssl").arg("version").output();
        assert!(
            matches!(&openssl, Ok(o) if String::from_utf8_lossy(&o.stdout).starts_with("OpenSSL 3")),
            "service/programs/tests/tls.rs needs openssl 3 (Debian package openssl), for the \
             certificates of docs/DEPLOYMENT.md: {openssl:?}"
        );
        Tools {
            zenohd: zenohd(),
            pendubot: pendubot_with_clients("--zenoh-config"),
            service: env!("CARGO_BIN_EXE_pendubot-adrc-service").into(),
            python: venv_python(),
        }
    }

    /// A word of a command line of the guide, with the programs it names (as the
    /// command, or as the argument of `chrt`) found: those of this build, the
    /// router found above.
    fn word(&self, word: &str) -> String {
        match word {
            "zenohd" => self.zenohd.display().to_string(),
            "pendubot" => self.pendubot.display().to_string(),
            "pendubot-adrc-service" => self.service.display().to_string(),
            other => other.to_owned(),
        }
    }
}

/// The lab on this host: a directory with the certificates (`certs/`) and the
/// configurations, where every command runs; removed on drop.
struct Lab {
    dir: PathBuf,
    certs: PathBuf,
    /// The router's endpoint: `tls/127.0.0.1:PORT`.
    endpoint: String,
}

impl Lab {
    /// Makes the certificates with the guide's block and writes the router's,
    /// the service's and rig1's configurations.
    fn new() -> Lab {
        let n = next_number();
        let dir = std::env::temp_dir().join(format!("adrc-tls-{}x{n}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        let certs = dir.join("certs");
        fs::create_dir_all(&certs).unwrap();
        let lab = Lab {
            endpoint: format!("tls/127.0.0.1:{}", free_port()),
            dir,
            certs,
        };
        lab.shell("certs", &[("ROUTER_SAN", "IP:127.0.0.1")]);
        for name in ["ca", "router", "adrc-service", "rig1", "rig2"] {
            for ext in ["pem", "key"] {
                assert!(
                    lab.certs.join(format!("{name}.{ext}")).is_file(),
                    "no {name}.{ext}"
                );
            }
        }
        let example = fs::read_to_string(repo().join("docs/examples/zenohd-acl.json5")).unwrap();
        lab.render("zenohd.json5", &example);
        lab.render("service.json5", &block("service.json5"));
        lab.render("rig1.json5", &block("rig1.json5"));
        lab
    }

    /// Runs a shell block of the guide in `certs/` (`sh -eu`), with `env`.
    fn shell(&self, name: &str, env: &[(&str, &str)]) {
        let out = Command::new("sh")
            .args(["-eu", "-c", &block(name)])
            .current_dir(&self.certs)
            .envs(env.iter().copied())
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "the {name} block of docs/DEPLOYMENT.md failed: {}\n{}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
    }

    /// Writes `text` with its placeholders replaced into the lab as `name`.
    fn render(&self, name: &str, text: &str) -> PathBuf {
        let text = text
            .replace("${LISTEN}", &self.endpoint)
            .replace("${ROUTER}", &self.endpoint)
            .replace("${CERTS}", self.certs.to_str().unwrap());
        assert!(!text.contains("${"), "{name}: a placeholder is left\n{text}");
        self.write(name, &text)
    }

    fn write(&self, name: &str, text: &str) -> PathBuf {
        let path = self.dir.join(name);
        fs::write(&path, text).unwrap();
        path
    }

    fn read(&self, name: &str) -> String {
        fs::read_to_string(self.dir.join(name)).unwrap()
    }

    /// rig1.json5 with the pair `name`.pem / `name`.key in place of rig1's.
    fn client_config(&self, name: &str) -> String {
        let rig1 = self.read("rig1.json5");
        let text = rig1
            .replace("/rig1.pem\"", &format!("/{name}.pem\""))
            .replace("/rig1.key\"", &format!("/{name}.key\""));
        assert_eq!(
            text.matches(&format!("/{name}.")).count(),
            2,
            "rig1.json5 names rig1.pem and rig1.key once each\n{rig1}"
        );
        let file = format!("{name}.json5");
        self.write(&file, &text);
        file
    }

    /// Starts the router with the example configuration; returns once it listens.
    fn router(&self, tools: &Tools) -> Proc {
        let mut router = start(self, tools, "zenohd", &command("router"), &[]);
        router.wait_for(
            &format!("Zenoh can be reached at: {}", self.endpoint),
            Duration::from_secs(30),
        );
        router
    }

    /// Starts the service as the guide does; returns once it serves.
    fn service(&self, tools: &Tools) -> Proc {
        let mut service = start(self, tools, "service", &command("service"), &[]);
        service.wait_for("pendubot-adrc-service: serving", Duration::from_secs(30));
        service
    }
}

impl Drop for Lab {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.dir);
    }
}

/// A program started in the lab's directory, its output in files; killed on drop.
/// Starts the command line `cmd` of the guide in the lab, with `env` added; its
/// output in the lab's directory.
fn start(lab: &Lab, tools: &Tools, what: &str, cmd: &[String], env: &[(&str, String)]) -> Proc {
    let words: Vec<String> = cmd.iter().map(|w| tools.word(w)).collect();
    let mut command = Command::new(&words[0]);
    command
        .args(&words[1..])
        .current_dir(&lab.dir)
        .envs(env.iter().map(|(k, v)| (k, v)));
    Proc::spawn(command, &lab.dir, what, format!("{what} ({})", cmd.join(" ")))
}

/// Waits for `p` to end (killed, and a panic, after `timeout`): its exit status
/// and how long it ran.
fn finish(p: &mut Proc, timeout: Duration) -> (ExitStatus, Duration) {
    let status = p.finish(timeout);
    (status, p.ran_for())
}

/// Runs a command line of the guide in the lab to its end; it must succeed. A
/// failure shows what the program and each of `witnesses` (the router, the
/// service) said, which the lab's directory does not keep.
fn run_ok(lab: &Lab, tools: &Tools, what: &str, cmd: &[String], witnesses: &[&Proc]) -> Proc {
    let mut p = start(lab, tools, what, cmd, &[]);
    let (status, took) = finish(&mut p, Duration::from_secs(120));
    println!("{what}: {status} in {took:.1?}: {}", cmd.join(" "));
    assert!(
        status.success(),
        "{what} failed: {status}\n{}{}",
        p.said(),
        witnesses.iter().map(|w| w.said()).collect::<String>()
    );
    p
}

/// Runs a client that must be refused: it fails with the program's own error
/// (`pendubot: ...`, no panic); what it said on stderr, and how long it took.
fn run_refused(lab: &Lab, tools: &Tools, what: &str, cmd: &[String]) -> (String, Duration) {
    let mut p = start(lab, tools, what, cmd, &[]);
    let (status, took) = finish(&mut p, Duration::from_secs(60));
    let said = p.stderr();
    println!(
        "{what}: {status} after {took:.1?}: {}\n  it said: {}",
        cmd.join(" "),
        said.trim().replace('\n', "\n           ")
    );
    assert!(!status.success(), "{what} was not refused\n{}", p.said());
    assert!(
        said.lines().any(|l| l.starts_with("pendubot: ")) && !said.contains("panicked"),
        "{what}: {status}, not a clear error\n{}",
        p.said()
    );
    (said, took)
}

/// The lines of the service's log that say a session started on `instance`.
fn sessions(service: &Proc, instance: &str) -> Vec<String> {
    service
        .stderr()
        .lines()
        .filter(|l| l.contains("session started") && l.contains(&format!("instance={instance} ")))
        .map(str::to_owned)
        .collect()
}

/// A client that poses as the service with a rig's certificate (`argv[1]`, its
/// zenoh configuration): declares instance rig1's liveliness token and queryables
/// (v2), answers every query with forged bytes and prints what it heard once the
/// file `argv[2]` exists.
const IMPOSTOR: &str = r#"
import os, sys, time
import zenoh

config, stop = sys.argv[1], sys.argv[2]
heard = []
with zenoh.open(zenoh.Config.from_file(config)) as session:
    prefix = "pendubot/adrc/v2/rig1"
    def answer(query):
        heard.append(str(query.key_expr))
        query.reply(query.key_expr, b"forged")
    queryables = [session.declare_queryable(f"{prefix}/{what}", answer) for what in ("step", "reset")]
    token = session.liveliness().declare_token(f"{prefix}/alive")
    print("declared", flush=True)
    deadline = time.monotonic() + 60
    while not os.path.exists(stop) and time.monotonic() < deadline:
        time.sleep(0.02)
print("heard", heard, flush=True)
"#;

#[test]
fn through_tls_and_access_control_the_guides_rig_runs_bit_identical() {
    let _turn = turn();
    let tools = Tools::find();
    let lab = Lab::new();
    let mut router = lab.router(&tools);
    let mut service = lab.service(&tools);
    assert!(
        service.stderr().contains(
            "pendubot-adrc-service: real-time: CPU 1, SCHED_FIFO priority 10, memory locked (mlockall)"
        ),
        "{}",
        service.said()
    );
    // The commissioning run, the reference, and `cmp`.
    let [through, inproc, cmp] = <[Vec<String>; 3]>::try_from(commands("commissioning")).unwrap();
    let rig1 = run_ok(&lab, &tools, "commissioning", &through, &[&router, &service]);
    run_ok(&lab, &tools, "inproc", &inproc, &[]);
    run_ok(&lab, &tools, "cmp", &cmp, &[]);
    let out = |cmd: &[String]| {
        lab.dir
            .join(&cmd[cmd.iter().position(|a| a == "--out").unwrap() + 1])
    };
    let trace = fs::read(out(&through).join("trace.csv")).unwrap();
    let reference = fs::read(out(&inproc).join("trace.csv")).unwrap();
    assert!(
        trace.len() > 1000 && trace == reference,
        "trace.csv through TLS and the router ({} bytes) differs from --controller inproc's ({} bytes)",
        trace.len(),
        reference.len()
    );
    let metrics = rig1.stdout();
    assert_eq!(metric(&metrics, "steps"), 2000.0, "{metrics}");
    println!(
        "lockstep through TLS and the router: {} steps in {} s, trace.csv identical to inproc's ({} bytes)",
        metric(&metrics, "steps"),
        metric(&metrics, "wall_time_s"),
        trace.len()
    );
    // The rig in real time, under SCHED_FIFO. It runs to its end, or (a host
    // too loaded to answer 20 samples in a row in time) stops safely with the
    // rig's own error and its metrics written: either way it has run through TLS.
    let mut rig = start(&lab, &tools, "rig", &command("rig"), &[]);
    let (status, took) = finish(&mut rig, Duration::from_secs(120));
    println!("rig: {status} in {took:.1?}");
    assert!(
        rig.stderr()
            .contains("pendubot: real-time: CPU 0, SCHED_FIFO priority 10, memory locked (mlockall)"),
        "{}",
        rig.said()
    );
    let metrics = rig.stdout();
    if status.success() {
        assert_eq!(metric(&metrics, "steps"), 2000.0, "{metrics}");
    } else {
        assert!(
            rig.stderr().contains("replies in a row came after their") && metric(&metrics, "steps") < 2000.0,
            "the rig failed otherwise than by its deadlines\n{}",
            rig.said()
        );
    }
    println!("the rig through TLS and the router: {}", metrics.trim());
    // The custom rig (protocol v2, Python).
    lab.write("custom_rig.py", &block("custom_rig.py"));
    let python = vec![tools.python.display().to_string(), "custom_rig.py".to_owned()];
    let path = ("PYTHONPATH", repo().join("tests/python").display().to_string());
    let mut custom = start(&lab, &tools, "custom rig", &python, &[path]);
    let (status, took) = finish(&mut custom, Duration::from_secs(120));
    println!("custom rig: {status} in {took:.1?}: {}", custom.stdout().trim());
    assert!(status.success(), "the custom rig failed\n{}", custom.said());
    assert!(
        custom.stdout().contains(": 1000 steps, last torque"),
        "{}",
        custom.said()
    );
    // Three sessions on rig1 (each released by its client), none on rig2.
    let started = sessions(&service, "rig1");
    assert_eq!(started.len(), 3, "{}", service.said());
    let released = service
        .stderr()
        .lines()
        .filter(|l| l.contains("session released by its client") && l.contains("instance=rig1 "))
        .count();
    assert_eq!(released, 3, "{}", service.said());
    assert!(sessions(&service, "rig2").is_empty(), "{}", service.said());
    assert!(service.terminate().success(), "{}", service.said());
    assert!(
        router.wait(Duration::ZERO).is_none(),
        "the router ended\n{}",
        router.said()
    );
}

#[test]
fn the_router_refuses_another_instance_another_authority_no_certificate_and_an_impostor() {
    let _turn = turn();
    let tools = Tools::find();
    let lab = Lab::new();
    let mut router = lab.router(&tools);
    let through = commands("commissioning").remove(0);

    // Before the service starts: rig1's certificate posing as the service, for
    // its own instance: its token and queryables never pass the router, so rig1
    // finds no instance and no query reaches the impostor.
    lab.write("impostor.py", IMPOSTOR);
    let python = [
        &tools.python.display().to_string(),
        "impostor.py",
        "rig1.json5",
        "stop",
    ]
    .map(String::from);
    let mut impostor = start(&lab, &tools, "impostor", &python, &[]);
    impostor.wait_for("declared", Duration::from_secs(30));
    let cmd = with_flag(&through, "--out", "refused-impostor");
    let (said, _) = run_refused(&lab, &tools, "rig1 with an impostor's instance", &cmd);
    assert!(
        said.contains("pendubot: no liveliness token pendubot/adrc/*/rig1/alive"),
        "{said}"
    );
    lab.write("stop", "");
    let (status, _) = finish(&mut impostor, Duration::from_secs(30));
    assert!(status.success(), "{}", impostor.said());
    let heard = impostor.wait_for("heard", Duration::ZERO);
    println!("  the impostor (CN=rig1, declaring rig1's token and queryables): {heard}");
    assert_eq!(heard, "heard []", "{}", impostor.said());

    let service = lab.service(&tools);

    // (b) rig1's certificate on instance rig2: admitted by TLS, refused by access
    // control (the liveliness query, and every step and reset, are dropped).
    let cmd = with_flag(
        &with_flag(&through, "--instance", "rig2"),
        "--out",
        "refused-rig2",
    );
    let (said, took) = run_refused(&lab, &tools, "rig1 on rig2", &cmd);
    assert!(
        said.contains(
            "pendubot: no liveliness token pendubot/adrc/*/rig2/alive within 2s: instance rig2 is not served"
        ),
        "{said}"
    );
    // The router answers what it drops with an empty final at once (zenoh's
    // interceptors do, so that no query waits for its timeout): no longer than the
    // service timeout, with the program's start.
    assert!(
        took < SERVICE_TIMEOUT + Duration::from_secs(5),
        "refused after {took:?}, not within the service timeout ({SERVICE_TIMEOUT:?})"
    );
    let heard = service.stderr();
    assert!(
        sessions(&service, "rig2").is_empty() && !heard.contains("refused"),
        "the service heard of rig1's attempt on rig2\n{heard}"
    );
    // rig2's own certificate reaches it (so the silence above is the router's).
    let rig2 = lab.client_config("rig2");
    let cmd = with_flag(&with_flag(&cmd, "--zenoh-config", &rig2), "--out", "rig2");
    let cmd = with_flag(&cmd, "--duration", "0.1");
    run_ok(&lab, &tools, "rig2 on rig2", &cmd, &[&router, &service]);
    assert_eq!(sessions(&service, "rig2").len(), 1, "{}", service.said());

    // (c) A certificate of another authority, with CN=rig1: refused in the handshake.
    lab.shell("stranger", &[]);
    let stranger = lab.client_config("stranger");
    let cmd = with_flag(
        &with_flag(&through, "--zenoh-config", &stranger),
        "--out",
        "refused-stranger",
    );
    let (said, _) = run_refused(&lab, &tools, "another authority", &cmd);
    assert!(said.contains("pendubot: cannot open a zenoh session"), "{said}");
    let line = router.wait_for("invalid peer certificate: UnknownIssuer", Duration::from_secs(10));
    println!("  the router: {line}");

    // (d) No certificate at all.
    let rig1 = lab.read("rig1.json5");
    let anonymous: Vec<&str> = rig1
        .lines()
        .filter(|l| {
            !["enable_mtls", "connect_certificate", "connect_private_key"]
                .iter()
                .any(|k| l.contains(k))
        })
        .collect();
    assert_eq!(anonymous.len() + 3, rig1.lines().count(), "{rig1}");
    lab.write("anonymous.json5", &anonymous.join("\n"));
    let cmd = with_flag(
        &with_flag(&through, "--zenoh-config", "anonymous.json5"),
        "--out",
        "refused-anonymous",
    );
    let (said, _) = run_refused(&lab, &tools, "no certificate", &cmd);
    assert!(said.contains("pendubot: cannot open a zenoh session"), "{said}");
    let line = router.wait_for("peer sent no certificates", Duration::from_secs(10));
    println!("  the router: {line}");

    // Neither started a session on rig1.
    assert!(sessions(&service, "rig1").is_empty(), "{}", service.said());
    println!("the service's log:\n{}", service.stderr());
}
