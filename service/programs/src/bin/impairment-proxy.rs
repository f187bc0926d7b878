//! `impairment-proxy`: a TCP proxy for the tests that delays what it forwards, in
//! user space (no netem needed): every connection accepted on `--listen` is joined
//! to a new connection to `--upstream`, and the bytes of each direction are
//! delivered in chunks, each one `--delay-ms` plus a uniform jitter in
//! [0, `--jitter-ms`] after it was read, but never before the chunk before it (TCP's
//! order is kept: a chunk whose own deadline is earlier waits for its
//! predecessor). The jitter draws come from `--seed`, one stream per connection and
//! direction.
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
}

/// Downstream (the accepting side) to upstream, and back.
static TO_UPSTREAM: Counts = Counts {
    bytes: AtomicU64::new(0),
    chunks: AtomicU64::new(0),
    held_ns: AtomicU64::new(0),
};
static TO_DOWNSTREAM: Counts = Counts {
    bytes: AtomicU64::new(0),
    chunks: AtomicU64::new(0),
    held_ns: AtomicU64::new(0),
};
static CONNECTIONS: AtomicU64 = AtomicU64::new(0);

impl Counts {
    fn line(&self, name: &str) -> String {
        let chunks = self.chunks.load(Ordering::Relaxed);
        let held = self.held_ns.load(Ordering::Relaxed) as f64 / chunks.max(1) as f64 / 1e6;
        format!(
            "{name}: {} bytes in {chunks} chunks, mean hold {held:.3} ms",
            self.bytes.load(Ordering::Relaxed)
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
}

impl Impairment {
    fn next(&mut self) -> Duration {
        self.delay + Duration::from_secs_f64(self.jitter_s * self.rng.unit())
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
            let mut due = read_at + impairment.next();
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
    let impairment = |direction: u64| Impairment {
        delay: Duration::from_secs_f64(args.delay_ms / 1e3),
        jitter_s: args.jitter_ms / 1e3,
        rng: SplitMix64(args.seed ^ ((index << 1) | direction).wrapping_mul(0xD134_2543_DE82_EF95)),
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
        "impairment-proxy: listening on {} -> {} (delay {} ms + jitter [0, {}] ms, seed {})",
        listener.local_addr()?,
        args.upstream,
        args.delay_ms,
        args.jitter_ms,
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

    #[test]
    fn jitter_is_uniform_in_its_range_and_seeded() {
        let mut a = Impairment {
            delay: Duration::from_millis(2),
            jitter_s: 0.004,
            rng: SplitMix64(7),
        };
        let mut b = Impairment {
            delay: Duration::from_millis(2),
            jitter_s: 0.004,
            rng: SplitMix64(7),
        };
        let draws: Vec<Duration> = (0..10_000).map(|_| a.next()).collect();
        assert!(draws.iter().zip((0..).map(|_| b.next())).all(|(x, y)| *x == y));
        assert!(draws
            .iter()
            .all(|d| *d >= Duration::from_millis(2) && *d <= Duration::from_millis(6)));
        let mean = draws.iter().map(Duration::as_secs_f64).sum::<f64>() / draws.len() as f64;
        assert!((mean - 0.004).abs() < 1e-4, "{mean}");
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
