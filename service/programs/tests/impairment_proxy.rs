//! `impairment-proxy` on loopback, in front of an echo server: the delay it adds is
//! about `--delay-ms` plus half `--jitter-ms` each way (a generous band, not a
//! timing bound), and the bytes come back complete and in order however the jitter
//! falls.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// An echo server on 127.0.0.1: every connection gets back what it sends.
fn echo_server() -> std::net::SocketAddr {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    std::thread::spawn(move || {
        for stream in listener.incoming() {
            let Ok(mut stream) = stream else { return };
            std::thread::spawn(move || {
                stream.set_nodelay(true).unwrap();
                let mut buf = [0u8; 4096];
                loop {
                    match stream.read(&mut buf) {
                        Ok(0) | Err(_) => return,
                        Ok(n) => {
                            if stream.write_all(&buf[..n]).is_err() {
                                return;
                            }
                        }
                    }
                }
            });
        }
    });
    addr
}

/// The proxy, killed on drop.
struct Proxy {
    child: Child,
    addr: String,
}

impl Proxy {
    fn start(upstream: std::net::SocketAddr, delay_ms: f64, jitter_ms: f64) -> Proxy {
        let mut child = Command::new(env!("CARGO_BIN_EXE_impairment-proxy"))
            .args(["--listen", "127.0.0.1:0", "--upstream", &upstream.to_string()])
            .args([
                "--delay-ms",
                &delay_ms.to_string(),
                "--jitter-ms",
                &jitter_ms.to_string(),
            ])
            .args(["--seed", "12"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        let addr = line
            .strip_prefix("impairment-proxy: listening on ")
            .and_then(|rest| rest.split_whitespace().next())
            .unwrap_or_else(|| panic!("no address in {line:?}"))
            .to_owned();
        Proxy { child, addr }
    }

    /// Stops it with SIGTERM; what it said on stderr (the counts).
    fn stop(mut self) -> String {
        unsafe { libc::kill(self.child.id() as i32, libc::SIGTERM) };
        let mut err = String::new();
        self.child
            .stderr
            .take()
            .unwrap()
            .read_to_string(&mut err)
            .unwrap();
        let status = self.child.wait().unwrap();
        assert!(status.success(), "{status}: {err}");
        err
    }
}

impl Drop for Proxy {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The mean round trip of `n` 32-byte messages, one at a time.
fn mean_round_trip(addr: &str, n: usize) -> Duration {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_nodelay(true).unwrap();
    let mut back = [0u8; 32];
    let start = Instant::now();
    for i in 0..n {
        let msg = [i as u8; 32];
        s.write_all(&msg).unwrap();
        s.read_exact(&mut back).unwrap();
        assert_eq!(back, msg);
    }
    start.elapsed() / n as u32
}

#[test]
fn the_added_delay_is_delay_plus_half_the_jitter_each_way() {
    let (delay_ms, jitter_ms) = (5.0, 4.0);
    let echo = echo_server();
    let direct = mean_round_trip(&echo.to_string(), 50);
    let proxy = Proxy::start(echo, delay_ms, jitter_ms);
    let through = mean_round_trip(&proxy.addr, 100);
    let added_ms = (through.as_secs_f64() - direct.as_secs_f64()) * 1e3 / 2.0;
    let want_ms = delay_ms + jitter_ms / 2.0;
    let report = proxy.stop();
    println!(
        "direct {direct:?}, through the proxy {through:?}: {added_ms:.3} ms added each way (want about {want_ms} ms)\n{report}"
    );
    // Each chunk waits for its predecessor too, so the mean is a little above
    // D + J/2; a loaded machine adds its own latency. The band only catches a
    // proxy that does not delay, or delays by the wrong unit.
    assert!(
        added_ms > 0.8 * want_ms && added_ms < 2.0 * want_ms,
        "{added_ms} ms added each way, want about {want_ms} ms"
    );
    assert!(
        report.contains("1 connections; to upstream: 3200 bytes in 100 chunks"),
        "{report}"
    );
}

#[test]
fn the_bytes_arrive_complete_and_in_order() {
    let echo = echo_server();
    let proxy = Proxy::start(echo, 0.5, 3.0);
    let mut s = TcpStream::connect(&proxy.addr).unwrap();
    s.set_nodelay(true).unwrap();
    let sent: Vec<u8> = (0..200_000u32).flat_map(|i| i.to_le_bytes()).collect();
    let writer = {
        let mut s = s.try_clone().unwrap();
        let sent = sent.clone();
        std::thread::spawn(move || {
            // Many small writes, spaced by less than the jitter: many chunks, each
            // with its own deadline, many of them earlier than their predecessor's.
            for piece in sent.chunks(4000) {
                s.write_all(piece).unwrap();
                std::thread::sleep(Duration::from_micros(300));
            }
            s.shutdown(std::net::Shutdown::Write).unwrap();
        })
    };
    let mut back = Vec::new();
    s.read_to_end(&mut back).unwrap();
    writer.join().unwrap();
    assert!(back == sent, "{} bytes back of {}", back.len(), sent.len());
    let report = proxy.stop();
    println!("{report}");
    assert!(report.contains("to upstream: 800000 bytes"), "{report}");
    let chunks: u64 = report
        .split("to upstream: 800000 bytes in ")
        .nth(1)
        .and_then(|rest| rest.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{report}"));
    assert!(chunks >= 50, "only {chunks} chunks: {report}");
}
