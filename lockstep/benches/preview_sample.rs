//! What one sample of the controller costs, sample by sample, for the paper's
//! variant and for `preview` (whose tracker for b̂ is built in pieces between the
//! decision at 2.8 s and the takeover at 3.2 s): the median, the largest in that
//! window and the largest elsewhere, over five runs of the 50 s experiment; for
//! `preview` with joint-2 viscous friction 0.012 N·m·s/rad in the plant (so that b̂
//! is not 0 and a tracker is built), for the paper's without (with it, the paper's
//! falls). A rig's 1 ms budget is what the largest must stay well inside.
//!
//! `cargo bench -p lockstep --bench preview_sample`

use std::time::{Duration, Instant};

use adrc::{Measurement, Sample, Variant};
use lockstep::{run, ControllerLink, ExperimentConfig, InProcess, LinkError};

/// The controller in this process, each exchange timed.
struct Timed {
    link: InProcess,
    took: Vec<Duration>,
}

impl ControllerLink for Timed {
    fn exchange(&mut self, k: u64, t: f64, m: Measurement) -> Result<Sample, LinkError> {
        let started = Instant::now();
        let sample = self.link.exchange(k, t, m);
        self.took.push(started.elapsed());
        sample
    }
}

fn config(variant: Variant) -> ExperimentConfig {
    let mut c = ExperimentConfig::default();
    c.controller.variant = variant;
    c.controller.torque_limit = Some(5.5);
    c.plant.torque_limit = Some(5.5);
    if variant == Variant::Preview {
        c.plant.friction.viscous[1] = 0.012;
    }
    c.plant.friction.coulomb_velocity = 0.01;
    c
}

fn micros(d: Duration) -> f64 {
    d.as_secs_f64() * 1e6
}

fn main() {
    // `cargo test --benches` runs bench binaries with no arguments of cargo bench's;
    // one run is enough there.
    let runs = if std::env::args().any(|a| a == "--bench") {
        5
    } else {
        1
    };
    println!("per-sample time of the controller in process ({runs} runs of 50 000 samples; µs)");
    println!(
        "{:<8} {:>12} {:>9} {:>9} {:>22} {:>16}",
        "variant", "build (ms)", "median", "p99.9", "max in 2.8–3.2 s", "max elsewhere"
    );
    for variant in [Variant::Paper, Variant::Preview] {
        let c = config(variant);
        let mut builds = Vec::new();
        let mut all = Vec::new();
        let (mut window, mut elsewhere) = (Duration::ZERO, Duration::ZERO);
        for _ in 0..runs {
            let started = Instant::now();
            let controller = c.controller().unwrap();
            builds.push(started.elapsed());
            let mut timed = Timed {
                link: InProcess(controller),
                took: Vec::with_capacity(50_000),
            };
            run(&c, &mut timed).unwrap();
            for (k, d) in timed.took.iter().enumerate() {
                if (2800..3200).contains(&k) {
                    window = window.max(*d);
                } else {
                    elsewhere = elsewhere.max(*d);
                }
            }
            all.extend(timed.took);
        }
        all.sort_unstable();
        builds.sort_unstable();
        let at = |q: f64| micros(all[((all.len() - 1) as f64 * q) as usize]);
        println!(
            "{:<8} {:>12.1} {:>9.2} {:>9.2} {:>22.1} {:>16.1}",
            format!("{variant:?}").to_lowercase(),
            builds[builds.len() / 2].as_secs_f64() * 1e3,
            at(0.5),
            at(0.999),
            micros(window),
            micros(elsewhere)
        );
    }
}
