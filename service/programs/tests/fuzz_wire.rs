//! A fuzzer of the service's wire: random and mutated step and reset payloads
//! against a running server, over zenoh and over iceoryx2 (the servers of the
//! service library, started in this process, as `pendubot-adrc-service` starts
//! them).
//!
//! The server serves two instances. On `fuzz`, one thread sends a seeded
//! sequence of requests ([`ZENOH_REQUESTS`], [`ICEORYX2_REQUESTS`]): resets
//! whose payload is random bytes, random UTF-8, the paper's setup with a few
//! parameters anywhere in their declared ranges, or the JSON of a valid
//! configuration mutated (numbers replaced
//! by 1e308, 1e309, -0, NaN, 1e-400, huge integers; values of the wrong type;
//! keys removed, unknown keys added; deep nesting; strings of up to 70 KB; cut
//! anywhere), and steps that are the next honest sample, mutations of it (seq,
//! t and θ among NaN, ±∞, ±1e308, 8π + ε, subnormals, random bit patterns), or
//! (zenoh) random bytes of random lengths. On `honest`, another thread runs a
//! session of the paper's controller at the same time, with requests that must
//! be refused between its samples (a repeat, a gap, NaN, θ beyond four turns, a
//! wrong t), and checks every sample against the controller in process, to the
//! bit.
//!
//! What must hold:
//! - every request gets its reply within [`TIMEOUT`] (a client timeout fails the
//!   test, naming the request);
//! - every step reply with status 0 carries only finite reals; every error reply
//!   carries five zeros;
//! - every reply is the one a [`service::Instance`] in this process gives to the
//!   same bytes (the server adds nothing and loses nothing: same status, same
//!   reals to the bit, same reset message);
//! - the honest session is never disturbed, and the server still serves at the
//!   end.
//!
//! The generator is a seeded ChaCha8 (`rand_chacha`, already used by these tests):
//! portable and stable across versions, so a seed is the same sequence
//! everywhere; a failure names the seed and the request number. proptest's
//! shrinking would re-run a long stateful exchange with a server many times; a
//! printed tail of the requests serves better. `FUZZ_WIRE_SEED=<seed>` runs the
//! sequence of that seed (on both transports), `FUZZ_WIRE_ECHO=1` prints every
//! request (with `--nocapture`), `FUZZ_WIRE_REQUESTS=<n>` changes its length.
//! A panic in the server (a bug of the service or of the controller core, which
//! the service catches and answers as an error) fails the sequence at the
//! request that caused it; only the panic the core catches itself on purpose
//! (nalgebra's matrix exponential, in `adrc::discrete`) is let through.

mod common;

use std::f64::consts::FRAC_PI_2;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use adrc::interface::{MAX_ABS_ANGLE, OUTPUT_COUNT};
use adrc::{sample_instant, Controller, ControllerConfig, Measurement, Schedule};
use common::{on_iceoryx2, Target};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use service::iceoryx2_server::Iceoryx2Server;
use service::iox::Iceoryx2Options;
use service::session::ResetBuilder;
use service::wire::{StepReply, StepRequest, MAX_RESET_LEN, SEQ_UNKNOWN};
use service::zenoh_config::ZenohOptions;
use service::zenoh_server::ZenohServer;
use service::{Instance, ResetParameters, Status, Transport};

/// Requests of the zenoh fuzzing sequence in a release build (a debug build
/// sends a fifth): about 20 s on the 2-core development machine.
const ZENOH_REQUESTS: usize = 90_000;
/// Requests of the iceoryx2 sequence (faster round trips): about 20 s.
const ICEORYX2_REQUESTS: usize = 250_000;
/// The longest a request may wait for its reply.
const TIMEOUT: Duration = Duration::from_secs(5);
/// The seed of the zenoh sequence; iceoryx2's is the next one.
const SEED: u64 = 0x5E_4B1C_E0F2;
/// How many requests before a failure its message lists.
const TRACE_TAIL: usize = 25;
/// The sessions never expire during a run.
const SESSION_TIMEOUT: Duration = Duration::from_secs(86_400);

/// Reals no server should be thrown by.
const HOSTILE: [f64; 22] = [
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    1e308,
    -1e308,
    f64::MAX,
    f64::MIN,
    1e300,
    -1e300,
    1e30,
    -1.0,
    0.0,
    -0.0,
    1e-300,
    -1e-300,
    f64::MIN_POSITIVE,
    5e-324,
    FRAC_PI_2,
    8.0 * std::f64::consts::PI,
    8.0 * std::f64::consts::PI * (1.0 + 1e-12),
    -8.0 * std::f64::consts::PI * (1.0 + 1e-12),
    1e-9,
];

/// Number literals for the JSON of a reset: hostile, out of range, not JSON.
const NUMBERS: [&str; 26] = [
    "1e308",
    "-1e308",
    "1e309",
    "-1e309",
    "1e300",
    "1e-300",
    "1e-400",
    "-0",
    "0",
    "-0.0",
    "1",
    "-1",
    "2",
    "1e100",
    "1e200",
    "4.9e-324",
    "123456789012345678901234567890",
    "-123456789012345678901234567890",
    "18446744073709551616",
    "NaN",
    "Infinity",
    "-Infinity",
    "0x10",
    "1.",
    ".5",
    "1e",
];

/// Values of the wrong type, or of no type at all.
const WRONG: [&str; 14] = [
    "null",
    "true",
    "false",
    "\"1.0\"",
    "\"\"",
    "[]",
    "{}",
    "[1, 2, 3]",
    "{\"a\": 1}",
    "\"forward_euler\"",
    "\"zero_order_hold\"",
    "\"\\u0000\"",
    "\"\\ud800\"",
    "[[[[[[[[[[]]]]]]]]]]",
];

/// The keys of a reset, for mutations that add or rename them.
const KEYS: [&str; 30] = [
    "version",
    "controller",
    "trajectory",
    "model",
    "m1",
    "l1",
    "lc1",
    "I1",
    "m2",
    "l2",
    "lc2",
    "I2",
    "g",
    "sample_time",
    "luenberger",
    "zeta_o",
    "omega_o",
    "eso",
    "extended_states",
    "T",
    "a0",
    "alpha1",
    "control",
    "zeta_c",
    "omega_c",
    "torque_limit",
    "discretisation",
    "initial",
    "segments",
    "target",
];

/// One request of the sequence.
#[derive(Debug, Clone)]
enum Request {
    Reset(Vec<u8>),
    Step(StepRequest),
    /// Bytes sent as a step payload (zenoh only: iceoryx2 carries typed structs).
    StepRaw(Vec<u8>),
}

impl Request {
    fn describe(&self) -> String {
        match self {
            Request::Reset(p) => {
                let text = String::from_utf8_lossy(p);
                let shown: String = text.chars().take(300).collect();
                format!("reset of {} bytes: {shown:?}", p.len())
            }
            Request::Step(r) => format!("step {r:?}"),
            Request::StepRaw(b) => format!("step of {} raw bytes", b.len()),
        }
    }
}

/// The sequence's generator and what it knows of the `fuzz` session.
struct Generator {
    rng: ChaCha8Rng,
    /// A valid reset, to mutate.
    valid: String,
    /// The sample time of the session the last successful reset started.
    sample_time: Option<f64>,
    /// The next sample index of that session.
    next: u64,
    raw: bool,
}

impl Generator {
    fn new(seed: u64, raw: bool) -> Self {
        let config = ControllerConfig::default();
        let schedule = Schedule::paper(&config.model.betas());
        let valid = ResetParameters {
            version: Some(1),
            controller: Some(config),
            trajectory: Some(schedule),
            ..ResetParameters::default()
        }
        .encode();
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
            valid: String::from_utf8(valid).unwrap(),
            sample_time: None,
            next: 0,
            raw,
        }
    }

    fn real(&mut self) -> f64 {
        match self.rng.random_range(0..4) {
            0 => f64::from_bits(self.rng.random()),
            _ => HOSTILE[self.rng.random_range(0..HOSTILE.len())],
        }
    }

    fn next_request(&mut self) -> Request {
        match self.rng.random_range(0..100) {
            0..=14 => Request::Reset(self.reset_payload()),
            15..=54 => Request::Step(self.honest_step()),
            55..=89 => Request::Step(self.mutated_step()),
            _ if self.raw => Request::StepRaw(self.raw_bytes()),
            _ => Request::Step(StepRequest {
                seq: self.rng.random(),
                t: f64::from_bits(self.rng.random()),
                theta1: f64::from_bits(self.rng.random()),
                theta2: f64::from_bits(self.rng.random()),
            }),
        }
    }

    /// The next sample of the session, with angles a Pendubot could have.
    fn honest_step(&mut self) -> StepRequest {
        let ts = self.sample_time.unwrap_or(1e-3);
        let r = &mut self.rng;
        StepRequest {
            seq: self.next,
            t: sample_instant(self.next, ts),
            theta1: FRAC_PI_2 + r.random_range(-0.3..0.3),
            theta2: if r.random_range(0..20) == 0 {
                r.random_range(-MAX_ABS_ANGLE..=MAX_ABS_ANGLE)
            } else {
                r.random_range(-0.3..0.3)
            },
        }
    }

    /// The next sample with one to three fields made hostile.
    fn mutated_step(&mut self) -> StepRequest {
        let mut s = self.honest_step();
        for _ in 0..self.rng.random_range(1..=3) {
            match self.rng.random_range(0..6) {
                0 => {
                    s.seq = match self.rng.random_range(0..5) {
                        0 => s.seq.wrapping_add(1),
                        1 => s.seq.wrapping_sub(1),
                        2 => u64::MAX,
                        3 => 0,
                        _ => self.rng.random(),
                    }
                }
                1 => {
                    let tol = service::session::STEP_TIME_TOLERANCE_S;
                    s.t = match self.rng.random_range(0..4) {
                        0 => s.t + tol * self.rng.random_range(-3.0..3.0),
                        1 => -s.t - 1e-3,
                        _ => self.real(),
                    }
                }
                2 | 3 => s.theta1 = self.real(),
                _ => s.theta2 = self.real(),
            }
        }
        s
    }

    fn raw_bytes(&mut self) -> Vec<u8> {
        let n = match self.rng.random_range(0..6) {
            0 => 32,
            1 => [0, 1, 31, 33, 56, 64][self.rng.random_range(0..6)],
            2 => self.rng.random_range(0..4096),
            _ => self.rng.random_range(0..100),
        };
        let mut bytes: Vec<u8> = (0..n).map(|_| self.rng.random()).collect();
        if n == 32 && self.rng.random_bool(0.5) {
            // The next seq, so that the rest decides.
            bytes[..8].copy_from_slice(&self.next.to_le_bytes());
        }
        bytes
    }

    fn reset_payload(&mut self) -> Vec<u8> {
        match self.rng.random_range(0..20) {
            0 => Vec::new(),
            1 => (0..self.rng.random_range(1..300))
                .map(|_| self.rng.random())
                .collect(),
            2 => {
                let n = self.rng.random_range(1..200);
                (0..n)
                    .map(|_| char::from_u32(self.rng.random_range(0..0x11_0000)).unwrap_or('?'))
                    .collect::<String>()
                    .into_bytes()
            }
            3 => self.valid.clone().into_bytes(),
            4 | 5 => self.in_range(),
            6 => self.deep(),
            7 => self.huge_string(),
            _ => {
                let mut text = self.valid.clone();
                for _ in 0..self.rng.random_range(1..=3) {
                    text = self.mutate(&text);
                }
                text.into_bytes()
            }
        }
    }

    /// The paper's setup with one to four parameters of `adrc::interface` set to
    /// a value of their declared range (its ends, log-uniform, near the default),
    /// the discretisation either: what the core must build or refuse, never
    /// panic on or hang.
    fn in_range(&mut self) -> Vec<u8> {
        use adrc::interface::{from_values, values_of, Range, Setup, Value, PARAMETERS};
        let defaults = values_of(&PARAMETERS, &Setup::default());
        let n = defaults.len();
        let chosen: Vec<usize> = (0..self.rng.random_range(1..=4))
            .map(|_| self.rng.random_range(0..n))
            .collect();
        let mut values: Vec<Value> = defaults.iter().map(|(_, v)| *v).collect();
        for &i in &chosen {
            let p = defaults[i].0;
            values[i] = match (p.range, values[i]) {
                (Range::Real { min, open_min, max }, Value::Real(d)) => {
                    let low = if open_min {
                        min.max(f64::MIN_POSITIVE).max(max * 1e-12)
                    } else {
                        min
                    };
                    Value::Real(match self.rng.random_range(0..5) {
                        0 => low,
                        1 => max,
                        2 if low > 0.0 => (low.ln() + (max.ln() - low.ln()) * self.rng.random::<f64>()).exp(),
                        3 => (d * self.rng.random_range(0.25..4.0)).clamp(low, max),
                        _ => low + (max - low) * self.rng.random::<f64>(),
                    })
                }
                (Range::Integers { min, max }, _) => Value::Integer(self.rng.random_range(min..=max)),
                (Range::Flag, _) => Value::Boolean(self.rng.random()),
                (_, v) => v,
            };
        }
        let mut k = 0;
        let setup = from_values(&PARAMETERS, |_| {
            k += 1;
            values[k - 1]
        });
        let Ok(setup) = setup else {
            return self.valid.clone().into_bytes();
        };
        ResetParameters {
            version: None,
            controller: Some(setup.config),
            trajectory: Some(setup.schedule),
            ..ResetParameters::default()
        }
        .encode()
    }

    /// Nesting deeper than any parser should follow, within the size bound.
    fn deep(&mut self) -> Vec<u8> {
        let depth = self.rng.random_range(100..30_000);
        let (open, close) = match self.rng.random_range(0..3) {
            0 => ("[", "]"),
            1 => ("{\"a\":", "}"),
            _ => ("{\"controller\":", "}"),
        };
        let mut s = String::from("{\"trajectory\":");
        for _ in 0..depth {
            s.push_str(open);
        }
        s.push('1');
        for _ in 0..depth {
            s.push_str(close);
        }
        s.push('}');
        s.truncate(MAX_RESET_LEN + 1000);
        s.into_bytes()
    }

    /// A key or a value that is a string of up to 70 KB (around the 64 KiB bound).
    fn huge_string(&mut self) -> Vec<u8> {
        let n = [1000, 60_000, MAX_RESET_LEN - 20, MAX_RESET_LEN, 70_000][self.rng.random_range(0..5)];
        let body = "x".repeat(n);
        match self.rng.random_range(0..3) {
            0 => format!("{{\"{body}\": 1}}"),
            1 => format!("{{\"controller\": {{\"discretisation\": \"{body}\"}}}}"),
            _ => format!("{{\"version\": 1, \"trajectory\": {{\"initial\": \"{body}\"}}}}"),
        }
        .into_bytes()
    }

    /// One mutation of a JSON text.
    fn mutate(&mut self, text: &str) -> String {
        let numbers = number_spans(text);
        match self.rng.random_range(0..10) {
            0..=3 if !numbers.is_empty() => {
                // A number replaced: hostile, or the same scaled a little (often
                // still valid, so that sessions start with other parameters).
                let (a, b) = numbers[self.rng.random_range(0..numbers.len())];
                let new = match self.rng.random_range(0..3) {
                    0 => match text[a..b].parse::<f64>() {
                        Ok(v) => format!("{:?}", v * self.rng.random_range(0.5..2.0)),
                        Err(_) => "1".into(),
                    },
                    _ => NUMBERS[self.rng.random_range(0..NUMBERS.len())].into(),
                };
                format!("{}{new}{}", &text[..a], &text[b..])
            }
            4 if !numbers.is_empty() => {
                let (a, b) = numbers[self.rng.random_range(0..numbers.len())];
                let new = WRONG[self.rng.random_range(0..WRONG.len())];
                format!("{}{new}{}", &text[..a], &text[b..])
            }
            5 if text.contains('{') => {
                // An unknown or repeated key after an opening brace.
                let braces: Vec<usize> = text.match_indices('{').map(|(i, _)| i).collect();
                let at = braces[self.rng.random_range(0..braces.len())] + 1;
                let key = if self.rng.random_bool(0.5) {
                    KEYS[self.rng.random_range(0..KEYS.len())].to_owned()
                } else {
                    format!("{}_", KEYS[self.rng.random_range(0..KEYS.len())])
                };
                let value = NUMBERS[self.rng.random_range(0..NUMBERS.len())];
                format!("{}\"{key}\": {value}, {}", &text[..at], &text[at..])
            }
            6 => {
                // A key renamed.
                let key = KEYS[self.rng.random_range(0..KEYS.len())];
                text.replacen(&format!("\"{key}\""), &format!("\"{key}x\""), 1)
            }
            7 => {
                // Cut anywhere (at a character boundary).
                let mut at = self.rng.random_range(0..=text.len());
                while !text.is_char_boundary(at) {
                    at -= 1;
                }
                text[..at].to_owned()
            }
            8 => {
                // A segment list made long, empty, or out of order.
                match self.rng.random_range(0..3) {
                    0 => text.replacen("\"segments\":[", "\"segments\":[],\"x\":[", 1),
                    1 => {
                        let seg =
                            r#"{"start":1.0,"end":1.5,"target":0.1},"#.repeat(self.rng.random_range(1..50));
                        text.replacen("\"segments\":[", &format!("\"segments\":[{seg}"), 1)
                    }
                    _ => text.replacen(
                        "\"segments\":[",
                        r#""segments":[{"start":9.0,"end":9.5,"target":0.1},"#,
                        1,
                    ),
                }
            }
            _ => {
                let values = [
                    "\"discretisation\":\"zero_order_hold\"",
                    "\"discretisation\":\"exact\"",
                    "\"torque_limit\":null",
                    "\"torque_limit\":2.0",
                    "\"version\":2",
                    "\"version\":-1",
                ];
                let v = values[self.rng.random_range(0..values.len())];
                let key = &v[..v.find(':').unwrap()];
                match text.find(key) {
                    Some(i) => {
                        let end = text[i..].find([',', '}']).map_or(text.len(), |e| i + e);
                        format!("{}{v}{}", &text[..i], &text[end..])
                    }
                    None => text.replacen('{', &format!("{{{v},"), 1),
                }
            }
        }
    }
}

/// The byte spans of the number literals of a JSON text.
fn number_spans(text: &str) -> Vec<(usize, usize)> {
    let bytes = text.as_bytes();
    let mut spans = Vec::new();
    let mut i = 0;
    let mut in_string = false;
    while i < bytes.len() {
        let b = bytes[i];
        if in_string {
            if b == b'\\' {
                i += 1;
            } else if b == b'"' {
                in_string = false;
            }
            i += 1;
            continue;
        }
        if b == b'"' {
            in_string = true;
            i += 1;
            continue;
        }
        if b == b'-' || b.is_ascii_digit() {
            let start = i;
            while i < bytes.len() && matches!(bytes[i], b'0'..=b'9' | b'-' | b'+' | b'.' | b'e' | b'E') {
                i += 1;
            }
            spans.push((start, i));
            continue;
        }
        i += 1;
    }
    spans
}

/// Panics of code other than these tests' (the server's, the controller
/// core's): the service catches them and answers with an error, but each is a bug.
static CORE_PANICS: AtomicUsize = AtomicUsize::new(0);

/// Installs (once) a panic hook that counts [`CORE_PANICS`], then reports as
/// usual.
fn count_core_panics() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let report = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            // These tests' own assertions, and the one panic the core catches
            // itself on purpose (nalgebra's matrix exponential, in
            // adrc::discrete::ZohStep::new), are not counted.
            let ours = info.location().is_some_and(|l| {
                l.file().contains("programs/tests/")
                    || (l.file().contains("nalgebra") && l.file().ends_with("linalg/exp.rs"))
            });
            if !ours {
                CORE_PANICS.fetch_add(1, Ordering::SeqCst);
            }
            report(info);
        }));
    });
}

/// Fails with the seed and the requests before.
fn fail(transport: &str, seed: u64, trace: &[String], what: &str) -> ! {
    let tail = &trace[trace.len().saturating_sub(TRACE_TAIL)..];
    panic!(
        "{transport}: {what}\n  seed {seed} (rerun: FUZZ_WIRE_SEED={seed} cargo test --release -p service-programs \
         --test fuzz_wire -- --nocapture)\n  the last requests:\n    {}",
        tail.join("\n    ")
    );
}

fn check_step_reply(transport: &str, seed: u64, trace: &[String], reply: &StepReply) {
    match reply.status() {
        Some(Status::Ok) => {
            if let Some(v) = reply.signals().iter().find(|v| !v.is_finite()) {
                fail(
                    transport,
                    seed,
                    trace,
                    &format!("a step reply with status 0 carries {v}: {reply:?}"),
                );
            }
        }
        Some(_) => {
            if reply.signals() != [0.0; OUTPUT_COUNT] {
                fail(
                    transport,
                    seed,
                    trace,
                    &format!("an error reply carries signals: {reply:?}"),
                );
            }
        }
        None => fail(transport, seed, trace, &format!("unknown status: {reply:?}")),
    }
}

/// The fuzzing sequence on instance `fuzz`; returns the tally of statuses.
fn fuzz_sequence(
    name: &str,
    transport: &mut dyn Transport,
    raw: bool,
    seed: u64,
    requests: usize,
    echo: bool,
) -> std::collections::BTreeMap<String, u64> {
    let mut generator = Generator::new(seed, raw);
    let mut mirror = Instance::new("fuzz", SESSION_TIMEOUT);
    let mut mirror_builder = ResetBuilder::new("fuzz");
    let mut trace = Vec::new();
    let mut tally = std::collections::BTreeMap::<String, u64>::new();
    let now = Instant::now();
    for n in 0..requests {
        let request = generator.next_request();
        let line = format!("#{n} {}", request.describe());
        if echo {
            eprintln!("{line}");
        }
        trace.push(line);
        if trace.len() > 4 * TRACE_TAIL {
            trace.drain(..trace.len() - TRACE_TAIL);
        }
        let started = Instant::now();
        let panics = CORE_PANICS.load(Ordering::SeqCst);
        let timed_out = |e: &dyn std::fmt::Display, trace: &[String]| -> ! {
            fail(
                name,
                seed,
                trace,
                &format!("no reply after {:?}: {e}", started.elapsed()),
            )
        };
        match &request {
            Request::Reset(payload) => {
                if !raw && payload.len() > MAX_RESET_LEN {
                    // The iceoryx2 client refuses it itself.
                    assert!(transport.reset(payload).is_err());
                    continue;
                }
                let reply = transport.reset(payload).unwrap_or_else(|e| timed_out(&e, &trace));
                let want = match mirror_builder.prepare(payload) {
                    Ok(prepared) => mirror.start(prepared, now),
                    Err(refused) => refused,
                };
                if want.message.contains("not built within") {
                    fail(
                        name,
                        seed,
                        &trace,
                        &format!(
                            "the controller core did not build this reset within {:?} (a hang)",
                            service::session::RESET_BUILD_TIMEOUT
                        ),
                    );
                }
                if reply != want {
                    fail(
                        name,
                        seed,
                        &trace,
                        &format!("reset reply {reply:?}, in process {want:?}"),
                    );
                }
                if reply.message.len() > service::wire::MAX_RESET_MESSAGE_LEN {
                    fail(name, seed, &trace, "a reset message longer than its bound");
                }
                let status = Status::from_code(reply.status)
                    .unwrap_or_else(|| fail(name, seed, &trace, &format!("unknown status {}", reply.status)));
                *tally.entry(format!("reset {}", status.name())).or_default() += 1;
                if status == Status::Ok {
                    let params = ResetParameters::decode(payload).unwrap();
                    generator.sample_time = Some(params.resolve().0.sample_time);
                    generator.next = 0;
                }
            }
            Request::Step(r) => {
                let reply = transport.step(r).unwrap_or_else(|e| timed_out(&e, &trace));
                let want = mirror.step(r, now);
                if reply.encode() != want.encode() {
                    fail(
                        name,
                        seed,
                        &trace,
                        &format!("step reply {reply:?}, in process {want:?}"),
                    );
                }
                check_step_reply(name, seed, &trace, &reply);
                if reply.seq != r.seq {
                    fail(name, seed, &trace, &format!("the reply is for seq {}", reply.seq));
                }
                let status = reply.status().unwrap();
                *tally.entry(format!("step {}", status.name())).or_default() += 1;
                if status == Status::Ok {
                    generator.next += 1;
                }
            }
            Request::StepRaw(bytes) => {
                let got = transport
                    .step_raw(bytes)
                    .unwrap_or_else(|e| timed_out(&e, &trace));
                let reply = StepReply::decode(&got)
                    .unwrap_or_else(|| fail(name, seed, &trace, &format!("a reply of {} bytes", got.len())));
                let want = mirror.step_bytes(bytes, now);
                if reply.encode() != want.encode() {
                    fail(
                        name,
                        seed,
                        &trace,
                        &format!("step reply {reply:?}, in process {want:?}"),
                    );
                }
                check_step_reply(name, seed, &trace, &reply);
                if bytes.len() != 32
                    && (reply.seq != SEQ_UNKNOWN || reply.status() != Some(Status::BadLength))
                {
                    fail(
                        name,
                        seed,
                        &trace,
                        &format!("{} bytes got {reply:?}", bytes.len()),
                    );
                }
                let status = reply.status().unwrap();
                *tally.entry(format!("raw step {}", status.name())).or_default() += 1;
                if status == Status::Ok {
                    generator.next += 1;
                }
            }
        }
        if CORE_PANICS.load(Ordering::SeqCst) != panics {
            fail(
                name,
                seed,
                &trace,
                "the server (or the controller core) panicked on this request: the service caught it and \
                 answered, but it is a bug (the panic is above)",
            );
        }
    }
    tally
}

/// The honest session on instance `honest` until `stop`, with requests that must
/// be refused between its samples; returns the samples it ran.
fn honest_session(target: &Target, seed: u64, stop: &AtomicBool) -> u64 {
    let mut client = target.client("honest", TIMEOUT);
    client.reset(&ResetParameters::default()).unwrap();
    let config = ControllerConfig::default();
    let mut reference = Controller::new(&config, Schedule::paper(&config.model.betas())).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xA5A5);
    let mut k = 0u64;
    while !stop.load(Ordering::SeqCst) || k < 100 {
        let t = sample_instant(k, 1e-3);
        // Refused, whatever the server has seen before.
        for _ in 0..rng.random_range(0..3) {
            let bad = match rng.random_range(0..6) {
                0 => StepRequest {
                    seq: k + 1 + rng.random_range(0..1000),
                    t,
                    theta1: FRAC_PI_2,
                    theta2: 0.0,
                },
                1 if k > 0 => StepRequest {
                    seq: k - 1,
                    t: sample_instant(k - 1, 1e-3),
                    theta1: FRAC_PI_2,
                    theta2: 0.0,
                },
                2 => StepRequest {
                    seq: k,
                    t,
                    theta1: f64::NAN,
                    theta2: 0.0,
                },
                3 => StepRequest {
                    seq: k,
                    t,
                    theta1: FRAC_PI_2,
                    theta2: 1e308,
                },
                4 => StepRequest {
                    seq: k,
                    t: t + 1e-6,
                    theta1: FRAC_PI_2,
                    theta2: 0.0,
                },
                _ => StepRequest {
                    seq: k,
                    t,
                    theta1: -MAX_ABS_ANGLE * 1.5,
                    theta2: 0.0,
                },
            };
            let r = client.step_unchecked(&bad).expect("a reply to a refused step");
            assert_ne!(r.status, 0, "honest session: {bad:?} was accepted");
            assert_eq!(r.signals(), [0.0; OUTPUT_COUNT]);
        }
        let (a, b) = (
            FRAC_PI_2 + 0.05 * (k as f64 * 2e-3).sin(),
            0.02 * (k as f64 * 3e-3).cos(),
        );
        let got = client.step(k, t, a, b).expect("the honest step");
        let want = reference.step(Measurement { theta1: a, theta2: b }).unwrap();
        assert_eq!(
            got.signals().map(f64::to_bits),
            want.to_array().map(f64::to_bits),
            "the honest session was disturbed at k = {k}"
        );
        k += 1;
    }
    k
}

/// Runs the fuzzing sequence and the honest session against a server of `target`.
fn fuzz(target: &Target, seed: u64, release_requests: usize) {
    let name = match target {
        Target::Zenoh(_) => "zenoh",
        Target::Iceoryx2(_) => "iceoryx2",
    };
    let only: Option<u64> = std::env::var("FUZZ_WIRE_SEED")
        .ok()
        .map(|s| s.parse().expect("a seed"));
    let seed = only.unwrap_or(seed);
    let echo = std::env::var_os("FUZZ_WIRE_ECHO").is_some();
    count_core_panics();
    let requests = std::env::var("FUZZ_WIRE_REQUESTS")
        .ok()
        .map(|s| s.parse().expect("a number of requests"))
        .unwrap_or(if cfg!(debug_assertions) {
            release_requests / 5
        } else {
            release_requests
        });
    let stop = Arc::new(AtomicBool::new(false));
    let honest = {
        let (target, stop) = (target.clone(), stop.clone());
        std::thread::spawn(move || honest_session(&target, seed, &stop))
    };
    let started = Instant::now();
    let mut transport = target.transport("fuzz", TIMEOUT).unwrap();
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        fuzz_sequence(
            name,
            transport.as_mut(),
            matches!(target, Target::Zenoh(_)),
            seed,
            requests,
            echo,
        )
    }));
    stop.store(true, Ordering::SeqCst);
    let samples = honest.join();
    let tally = result.unwrap_or_else(|p| std::panic::resume_unwind(p));
    let samples = samples.unwrap_or_else(|p| std::panic::resume_unwind(p));
    eprintln!(
        "{name}: {requests} fuzzing requests (seed {seed}) beside {samples} honest samples in {:.1} s:",
        started.elapsed().as_secs_f64()
    );
    for (what, n) in tally {
        eprintln!("  {what:32} {n}");
    }
}

#[test]
fn zenoh_server_survives_hostile_payloads() {
    let target = Target::zenoh();
    let Target::Zenoh(endpoint) = &target else {
        unreachable!()
    };
    let options = ZenohOptions {
        listen: vec![endpoint.clone()],
        ..ZenohOptions::default()
    };
    let instances = ["fuzz".to_owned(), "honest".to_owned()];
    let server = ZenohServer::start(&options, &instances, SESSION_TIMEOUT).unwrap();
    fuzz(&target, SEED, ZENOH_REQUESTS);
    // Still serving, a new session from scratch.
    assert_new_session(&target);
    server.shutdown().unwrap();
}

#[test]
fn iceoryx2_server_survives_hostile_payloads() {
    on_iceoryx2(|target| {
        let Target::Iceoryx2(prefix) = &target else {
            unreachable!()
        };
        let options = Iceoryx2Options {
            prefix: Some(prefix.clone()),
            busy_poll: false,
        };
        let instances = ["fuzz".to_owned(), "honest".to_owned()];
        let server = Iceoryx2Server::start(&options, &instances, SESSION_TIMEOUT).unwrap();
        fuzz(&target, SEED + 1, ICEORYX2_REQUESTS);
        assert!(server.is_serving(), "an iceoryx2 server thread ended");
        assert_new_session(&target);
        server.shutdown().unwrap();
    });
}

/// A new client of `fuzz` starts a session and gets the in-process torques.
fn assert_new_session(target: &Target) {
    let mut client = target.client("fuzz", TIMEOUT);
    client.reset(&ResetParameters::default()).unwrap();
    let config = ControllerConfig::default();
    let mut reference = Controller::new(&config, Schedule::paper(&config.model.betas())).unwrap();
    for k in 0..100 {
        let got = client.step(k, sample_instant(k, 1e-3), FRAC_PI_2, 0.001).unwrap();
        let want = reference
            .step(Measurement {
                theta1: FRAC_PI_2,
                theta2: 0.001,
            })
            .unwrap();
        assert_eq!(got.signals().map(f64::to_bits), want.to_array().map(f64::to_bits));
    }
}
