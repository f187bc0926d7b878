//! `impairment-proxy`: a TCP proxy for the tests that delays what it forwards, in
//! user space (no netem needed): every connection accepted on `--listen` is joined
//! to a new connection to `--upstream`, and the bytes of each direction are
//! delivered in chunks, each one `--delay-ms` plus a uniform jitter in
//! [0, `--jitter-ms`] after it was read, but never before the chunk before it (TCP's
//! order is kept: a chunk whose own deadline is earlier waits for its
//! predecessor). The jitter draws come from `--seed`, one stream per connection and
//! direction.
//!
//! Loss as TCP shows it to the application: TCP loses no bytes, but a lost segment
//! holds everything behind it until the retransmission arrives. With
//! `--stall-probability p --stall-ms X` each chunk is, with probability p, held X ms
//! longer (a retransmission after a lost segment); the order is kept, so the chunks
//! read behind it wait for it (head-of-line blocking). The stall draws come from
//! their own stream of `--seed`, so that adding them leaves the jitter draws as
//! they were.
//!
//! Threads only: an acceptor, and per connection a reader and a writer in each
//! direction. It prints `impairment-proxy: listening on ADDR` on stdout once it
//! accepts (so `--listen 127.0.0.1:0` can be used), a line per closed connection,
//! and the counts (connections, bytes and chunks each way, the mean hold time) on
//! stderr at exit (SIGINT or SIGTERM).

use std::io::{Read, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::process::ExitCode;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

use anyhow::{anyhow, Context};
use clap::Parser;

/// Forwards TCP both ways, each chunk after a delay plus a uniform jitter, in order.
#[derive(Debug, Parser)]
#[command(name = "impairment-proxy", version)]
struct Args {
    /// Address to accept connections on (e.g. 127.0.0.1:17447; port 0: any free one,
    /// printed on stdout).
    #[arg(long)]
    listen: SocketAddr,
    /// Address every accepted connection is forwarded to.
    #[arg(long)]
    upstream: SocketAddr,
    /// Delay added to every chunk, each direction (ms, 0 to 60000).
    #[arg(long, default_value_t = 0.0, value_parser = |s: &str| millis(s))]
    delay_ms: f64,
    /// Largest extra delay, drawn uniformly in [0, J] for each chunk (ms, 0 to 60000).
    #[arg(long, default_value_t = 0.0, value_parser = |s: &str| millis(s))]
    jitter_ms: f64,
    /// Seed of the jitter draws.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Probability that a chunk is stalled, each chunk and direction (0 to 1; models a
    /// lost segment that TCP retransmits).
    #[arg(long, default_value_t = 0.0, value_parser = |s: &str| probability(s))]
    stall_probability: f64,
    /// How much longer a stalled chunk is held (ms, 0 to 60000), on top of
    /// `--delay-ms` and the jitter.
    #[arg(long, default_value_t = 0.0, value_parser = |s: &str| millis(s))]
    stall_ms: f64,
}

/// A probability from 0 to 1.
fn probability(text: &str) -> Result<f64, String> {
    let value: f64 = text
        .trim()
        .parse()
        .map_err(|_| format!("must be a probability, got {text:?}"))?;
    if (0.0..=1.0).contains(&value) {
        Ok(value)
    } else {
        Err(format!("must be from 0 to 1, got {value:?}"))
    }
}

/// A number of milliseconds from 0 to 60000 (one minute).
fn millis(text: &str) -> Result<f64, String> {
    let value: f64 = text
        .trim()
        .parse()
        .map_err(|_| format!("must be a number of milliseconds, got {text:?}"))?;
    if (0.0..=60_000.0).contains(&value) {
        Ok(value)
    } else {
        Err(format!("must be from 0 to 60000 ms, got {value:?}"))
    }
}

/// The counts of one direction, over all connections.
#[derive(Default)]
struct Counts {
    bytes: AtomicU64,
    chunks: AtomicU64,
    /// Sum of the time each chunk was held (read to written), ns.
    held_ns: AtomicU64,
    /// Chunks that drew a stall.
    stalls: AtomicU64,
}

/// Downstream (the accepting side) to upstream, and back.
static TO_UPSTREAM: Counts = Counts {
    bytes: AtomicU64::new(0),
    chunks: AtomicU64::new(0),
    held_ns: AtomicU64::new(0),
    stalls: AtomicU64::new(0),
};
static TO_DOWNSTREAM: Counts = Counts {
    bytes: AtomicU64::new(0),
    chunks: AtomicU64::new(0),
    held_ns: AtomicU64::new(0),
    stalls: AtomicU64::new(0),
};
static CONNECTIONS: AtomicU64 = AtomicU64::new(0);

impl Counts {
    fn line(&self, name: &str) -> String {
        let chunks = self.chunks.load(Ordering::Relaxed);
        let held = self.held_ns.load(Ordering::Relaxed) as f64 / chunks.max(1) as f64 / 1e6;
        format!(
            "{name}: {} bytes in {chunks} chunks ({} stalled), mean hold {held:.3} ms",
            self.bytes.load(Ordering::Relaxed),
            self.stalls.load(Ordering::Relaxed)
        )
    }
}

fn report() -> String {
    format!(
        "impairment-proxy: {} connections; {}; {}",
        CONNECTIONS.load(Ordering::Relaxed),
        TO_UPSTREAM.line("to upstream"),
        TO_DOWNSTREAM.line("to downstream")
    )
}

/// splitmix64: a small, well-mixed generator; std has none.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1].
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / ((1u64 << 53) - 1) as f64
    }
}

/// The delay of each chunk of one direction.
struct Impairment {
    delay: Duration,
    jitter_s: f64,
    rng: SplitMix64,
    /// Probability that a chunk is stalled, and by how much.
    stall_probability: f64,
    stall: Duration,
    /// The stall draws: a stream of their own, so that the jitter draws do not
    /// depend on whether stalls are on.
    stall_rng: SplitMix64,
}

impl Impairment {
    /// A chunk's hold time and whether it drew a stall.
    fn next(&mut self) -> (Duration, bool) {
        let mut hold = self.delay + Duration::from_secs_f64(self.jitter_s * self.rng.unit());
        // `unit` is in [0, 1]: `<` keeps p = 0 from ever stalling.
        let stalled = self.stall_probability > 0.0 && self.stall_rng.unit() < self.stall_probability;
        if stalled {
            hold += self.stall;
        }
        (hold, stalled)
    }
}

/// Sleeps until `due`: the last stretch spinning, so that a sub-millisecond delay
/// is not rounded up by the scheduler's wake-up latency.
fn sleep_until(due: Instant) {
    const SPIN: Duration = Duration::from_micros(100);
    loop {
        let now = Instant::now();
        if now >= due {
            return;
        }
        let left = due - now;
        if left > SPIN {
            std::thread::sleep(left - SPIN);
        } else {
            std::hint::spin_loop();
        }
    }
}

/// One chunk: the bytes, when they were read, when they are due.
struct Chunk {
    bytes: Vec<u8>,
    read_at: Instant,
    due: Instant,
}

/// Copies `from` to `to` in one direction: the reader stamps each chunk with its
/// deadline, the writer (another thread) delivers it then. At the end of `from`,
/// everything read is still delivered, then `to` is shut down for writing; when
/// `to` cannot be written, `from` is shut down, which ends the reader.
fn pipe(
    from: TcpStream,
    mut to: TcpStream,
    mut impairment: Impairment,
    counts: &'static Counts,
) -> std::io::Result<std::thread::JoinHandle<()>> {
    let (send, recv) = mpsc::channel::<Chunk>();
    let source = from.try_clone()?;
    let writer = std::thread::spawn(move || {
        for chunk in recv {
            sleep_until(chunk.due);
            if to.write_all(&chunk.bytes).is_err() {
                let _ = source.shutdown(Shutdown::Both);
                break;
            }
            let held = chunk.read_at.elapsed().as_nanos() as u64;
            counts
                .bytes
                .fetch_add(chunk.bytes.len() as u64, Ordering::Relaxed);
            counts.chunks.fetch_add(1, Ordering::Relaxed);
            counts.held_ns.fetch_add(held, Ordering::Relaxed);
        }
        let _ = to.shutdown(Shutdown::Write);
    });
    Ok(std::thread::spawn(move || {
        let mut from = from;
        let mut buf = vec![0u8; 64 * 1024];
        let mut last_due: Option<Instant> = None;
        loop {
            let n = match from.read(&mut buf) {
                Ok(0) | Err(_) => break,
                Ok(n) => n,
            };
            let read_at = Instant::now();
            let (hold, stalled) = impairment.next();
            if stalled {
                counts.stalls.fetch_add(1, Ordering::Relaxed);
            }
            let mut due = read_at + hold;
            if let Some(last) = last_due {
                due = due.max(last);
            }
            last_due = Some(due);
            let chunk = Chunk {
                bytes: buf[..n].to_vec(),
                read_at,
                due,
            };
            if send.send(chunk).is_err() {
                break;
            }
        }
        drop(send);
        let _ = writer.join();
        let _ = from.shutdown(Shutdown::Read);
    }))
}

/// Joins one accepted connection to a new one to the upstream, until both
/// directions end.
fn serve(downstream: TcpStream, args: &Args, index: u64) -> anyhow::Result<()> {
    let peer = downstream.peer_addr()?;
    let upstream =
        TcpStream::connect(args.upstream).with_context(|| format!("cannot connect to {}", args.upstream))?;
    for s in [&downstream, &upstream] {
        s.set_nodelay(true)?;
    }
    let impairment = |direction: u64| {
        let stream = ((index << 1) | direction).wrapping_mul(0xD134_2543_DE82_EF95);
        Impairment {
            delay: Duration::from_secs_f64(args.delay_ms / 1e3),
            jitter_s: args.jitter_ms / 1e3,
            rng: SplitMix64(args.seed ^ stream),
            stall_probability: args.stall_probability,
            stall: Duration::from_secs_f64(args.stall_ms / 1e3),
            stall_rng: SplitMix64(args.seed ^ stream ^ 0x5157_A11E_D5EE_D5A1),
        }
    };
    let up = pipe(
        downstream.try_clone()?,
        upstream.try_clone()?,
        impairment(0),
        &TO_UPSTREAM,
    )?;
    let down = pipe(upstream, downstream, impairment(1), &TO_DOWNSTREAM)?;
    let _ = up.join();
    let _ = down.join();
    eprintln!("impairment-proxy: connection {index} from {peer} closed");
    Ok(())
}

fn run(args: Args) -> anyhow::Result<()> {
    let listener =
        TcpListener::bind(args.listen).with_context(|| format!("cannot listen on {}", args.listen))?;
    ctrlc::set_handler(|| {
        eprintln!("{}", report());
        std::process::exit(0);
    })
    .map_err(|e| anyhow!("cannot install the signal handler: {e}"))?;
    println!(
        "impairment-proxy: listening on {} -> {} (delay {} ms + jitter [0, {}] ms, stall {} ms with p {}, seed {})",
        listener.local_addr()?,
        args.upstream,
        args.delay_ms,
        args.jitter_ms,
        args.stall_ms,
        args.stall_probability,
        args.seed
    );
    std::io::stdout().flush()?;
    let args = Arc::new(args);
    for (index, stream) in listener.incoming().enumerate() {
        let downstream = stream.context("accept")?;
        CONNECTIONS.fetch_add(1, Ordering::Relaxed);
        let args = args.clone();
        std::thread::spawn(move || {
            if let Err(e) = serve(downstream, &args, index as u64) {
                eprintln!("impairment-proxy: connection {index}: {e:#}");
            }
        });
    }
    Ok(())
}

fn main() -> ExitCode {
    match run(Args::parse()) {
        Ok(()) => {
            eprintln!("{}", report());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("impairment-proxy: {e:#}");
            eprintln!("{}", report());
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn impairment(delay_ms: u64, jitter_s: f64, stall_probability: f64, stall_ms: u64) -> Impairment {
        Impairment {
            delay: Duration::from_millis(delay_ms),
            jitter_s,
            rng: SplitMix64(7),
            stall_probability,
            stall: Duration::from_millis(stall_ms),
            stall_rng: SplitMix64(11),
        }
    }

    #[test]
    fn jitter_is_uniform_in_its_range_and_seeded() {
        let mut a = impairment(2, 0.004, 0.0, 0);
        let mut b = impairment(2, 0.004, 0.0, 0);
        let draws: Vec<Duration> = (0..10_000).map(|_| a.next().0).collect();
        assert!(draws.iter().zip((0..).map(|_| b.next().0)).all(|(x, y)| *x == y));
        assert!(draws
            .iter()
            .all(|d| *d >= Duration::from_millis(2) && *d <= Duration::from_millis(6)));
        let mean = draws.iter().map(Duration::as_secs_f64).sum::<f64>() / draws.len() as f64;
        assert!((mean - 0.004).abs() < 1e-4, "{mean}");
    }

    #[test]
    fn stalls_come_with_their_probability_add_their_time_and_leave_the_jitter_alone() {
        let n = 200_000;
        // No stalls at p = 0, whatever the stall time.
        let mut never = impairment(1, 0.0, 0.0, 5);
        assert!((0..n).all(|_| never.next() == (Duration::from_millis(1), false)));
        // p = 1: every chunk is held the stall time longer.
        let mut always = impairment(1, 0.0, 1.0, 5);
        assert!((0..1000).all(|_| always.next() == (Duration::from_millis(6), true)));
        // p = 0.01: about 1 % of the chunks, each exactly 5 ms longer than its jitter
        // draw, which is the draw of the run without stalls (the streams are apart).
        let mut plain = impairment(1, 0.002, 0.0, 0);
        let mut lossy = impairment(1, 0.002, 0.01, 5);
        let mut stalls = 0u32;
        for _ in 0..n {
            let (base, base_stalled) = plain.next();
            let (hold, stalled) = lossy.next();
            assert!(!base_stalled);
            if stalled {
                stalls += 1;
                assert_eq!(hold, base + Duration::from_millis(5));
            } else {
                assert_eq!(hold, base);
            }
        }
        // Binomial(200000, 0.01): mean 2000, sd 44.5; 5 sd either side.
        assert!((1778..=2222).contains(&stalls), "{stalls}");
        // Seeded: the same seeds draw the same stalls.
        let mut a = impairment(0, 0.0, 0.3, 5);
        let mut b = impairment(0, 0.0, 0.3, 5);
        assert!((0..10_000).all(|_| a.next() == b.next()));
    }

    #[test]
    fn probability_refuses_what_is_not_one() {
        assert_eq!(probability("0.001"), Ok(0.001));
        assert_eq!(probability("0"), Ok(0.0));
        assert_eq!(probability("1"), Ok(1.0));
        for bad in ["-0.1", "1.5", "NaN", "inf", "x", ""] {
            assert!(probability(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn millis_refuse_absurd_values() {
        assert_eq!(millis("0.2"), Ok(0.2));
        assert_eq!(millis("0"), Ok(0.0));
        for bad in ["-1", "NaN", "inf", "60001", "x", ""] {
            assert!(millis(bad).is_err(), "{bad}");
        }
    }
}
