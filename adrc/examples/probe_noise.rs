//! The replanning controller's probe (`adrc::preview::replanning`) through noisy
//! angles: on the model with a joint-2 Coulomb friction C or viscous friction B it
//! is not told, with Gaussian noise of standard deviation SIGMA (rad) on each
//! measured angle (ChaCha8, seeds 1..=SEEDS), it runs the probe to its end and
//! prints the friction its windows decide, without the plan that would follow.
//!
//! ```text
//! cargo run --release -p adrc --example probe_noise -- C B SIGMA [SEEDS]
//! ```

use std::f64::consts::FRAC_PI_2;

use adrc::model::{rk4, Friction, Pendubot};
use adrc::preview::replanning::{ReplanningLaw, ReplanningState, TakenFriction};
use adrc::preview::ReplanningTuning;
use adrc::{Measurement, PhysicalParams, Schedule};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

const TS: f64 = 1e-3;
const LIMIT: f64 = 5.5;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let arg = |i: usize, default: f64| std::env::args().nth(i).map_or(Ok(default), |s| s.parse::<f64>());
    let (c, b, sigma) = (arg(1, 0.0152)?, arg(2, 0.0)?, arg(3, 0.0)?);
    let seeds = arg(4, 4.0)? as u64;
    let params = PhysicalParams::default();
    let plant = Pendubot::new(
        &params,
        Friction {
            coulomb: [0.0, c],
            viscous: [0.0, b],
            coulomb_velocity: 0.01,
        },
    );
    let law = ReplanningLaw::new(
        &params,
        Schedule::paper(&params.betas()),
        TS,
        LIMIT,
        ReplanningTuning::default(),
    )?;
    let noise = Normal::new(0.0, sigma.max(f64::MIN_POSITIVE))?;
    for seed in 1..=seeds {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut state = ReplanningState::initial();
        let mut x = [FRAC_PI_2, 0.0, 0.0, 0.0];
        let mut k = 0;
        while !law.probe_ended(k, &state) {
            let mut measured = |v: f64| {
                if sigma > 0.0 {
                    v + noise.sample(&mut rng)
                } else {
                    v
                }
            };
            let m = Measurement {
                theta1: measured(x[0]),
                theta2: measured(x[1]),
            };
            let (sample, prepared) = law.prepare(k, &state, m)?;
            state = law.commit(k, prepared, sample.tau1)?;
            rk4(&plant, &mut x, sample.tau1, 0.0, TS, 4);
            k += 1;
        }
        let taken = match law.decision(&state) {
            TakenFriction::Coulomb(c) => format!("Coulomb, ĉ {c:.5} N·m"),
            TakenFriction::Viscous(b) => format!("viscous, b̂ {b:.5} N·m·s/rad"),
        };
        println!(
            "c = {c}, b = {b}, σ = {sigma} rad, seed {seed}: the probe ended at {:.3} s; {taken}",
            k as f64 * TS
        );
    }
    Ok(())
}
