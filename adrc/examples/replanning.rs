//! The replanning controller (`adrc::preview::replanning`) on the model with a
//! joint-2 Coulomb friction C and viscous friction B (N·m·s/rad, default 0) it is
//! not told, and with the plant's β_BETA scaled by SCALE, through the paper's
//! experiment: 50 s,
//! exact angles, the pushes on link 2 at 22 s and 30 s, RK4 with 4 sub-steps a
//! sample. It prints what the probe found, the replans, and the suite's e_f
//! windows and final state, in the last line's form of `plan_recovery`.
//!
//! ```text
//! cargo run --release -p adrc --example replanning -- [C] [B] [BETA SCALE]
//! ```

use std::f64::consts::FRAC_PI_2;

use adrc::model::{rk4, Friction, Pendubot};
use adrc::preview::replanning::ReplanningLaw;
use adrc::preview::{Replanning, ReplanningTuning};
use adrc::{Measurement, PhysicalParams, Schedule};

const TS: f64 = 1e-3;
const LIMIT: f64 = 5.5;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let c: f64 = std::env::args().nth(1).map_or(Ok(0.0152), |s| s.parse())?;
    let b: f64 = std::env::args().nth(2).map_or(Ok(0.0), |s| s.parse())?;
    let params = PhysicalParams::default();
    let schedule = Schedule::paper(&params.betas());
    // A β of the plant scaled: BETA (1–5) and SCALE.
    let beta: usize = std::env::args().nth(3).map_or(Ok(0), |s| s.parse())?;
    let scale: f64 = std::env::args().nth(4).map_or(Ok(1.0), |s| s.parse())?;
    let mut betas = params.betas();
    match beta {
        1 => betas.b1 *= scale,
        2 => betas.b2 *= scale,
        3 => betas.b3 *= scale,
        4 => betas.b4 *= scale,
        5 => betas.b5 *= scale,
        _ => {}
    }
    let plant = Pendubot::from_betas(
        betas,
        params.g,
        Friction {
            coulomb: [0.0, c],
            viscous: [0.0, b],
            coulomb_velocity: 0.01,
        },
    );
    let mut controller = Replanning::new(ReplanningLaw::new(
        &params,
        schedule,
        TS,
        LIMIT,
        ReplanningTuning::default(),
    )?);
    let c_f1 = adrc::Linearization::new(&params)?.flat_theta1_coefficient();
    let mut x = [FRAC_PI_2, 0.0, 0.0, 0.0];
    let mut max_ef = [0.0f64; 3];
    let began = std::time::Instant::now();
    for k in 0..50_000u64 {
        let t = k as f64 * TS;
        let sample = controller.step(Measurement {
            theta1: x[0],
            theta2: x[1],
        })?;
        let push = if (22.0..22.2).contains(&t) {
            0.05
        } else if (30.0..30.2).contains(&t) {
            -0.05
        } else {
            0.0
        };
        let e_f = (c_f1 * (x[0] - FRAC_PI_2) + x[1] - sample.flat_reference).abs();
        let window = usize::from(t >= 22.0);
        max_ef[window] = max_ef[window].max(e_f);
        if t >= 45.0 {
            max_ef[2] = max_ef[2].max(e_f);
        }
        rk4(&plant, &mut x, sample.tau1, push, TS, 4);
        if (x[0] - FRAC_PI_2).abs() >= FRAC_PI_2 || x[1].abs() >= FRAC_PI_2 {
            println!("c = {c}: fell at {:.3} s", t + TS);
            return Ok(());
        }
    }
    println!(
        "probe ended at {:.3} s, ĉ {:.5} N·m, b̂ {:.5} N·m·s/rad; {:.1} s of wall time",
        controller.state().probe_end().unwrap_or(0) as f64 * TS,
        controller.state().coulomb_estimate().unwrap_or(0.0),
        controller.state().viscous_estimate().unwrap_or(0.0),
        began.elapsed().as_secs_f64()
    );
    println!(
        "c = {c}, {} plans: max |e_f| before 22 s {:.4}, from 22 s {:.4}, last 5 s {:.4} rad; final angles {:.4}, {:.4} rad, rates {:.4}, {:.4} rad/s",
        controller.state().replans(),
        max_ef[0],
        max_ef[1],
        max_ef[2],
        x[0] - FRAC_PI_2,
        x[1],
        x[2],
        x[3]
    );
    Ok(())
}
