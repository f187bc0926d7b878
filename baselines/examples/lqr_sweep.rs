//! How the LQR baseline's Q and R were chosen: the nominal run of the robustness
//! suite (the paper's 50 s schedule, ±5.5 N·m limits) for q_θ = 1, 10, …, 10⁴ with
//! q_ω = q_θ/100 and R = 1, against the ADRC's max |e_f| before 22 s.
//!
//! `cargo run --release -p baselines --example lqr_sweep`

use baselines::{Lqr, LqrTuning};
use lockstep::ExperimentConfig;

fn nominal() -> ExperimentConfig {
    let mut c = ExperimentConfig::default();
    c.plant.torque_limit = Some(5.5);
    c.controller.torque_limit = Some(5.5);
    c
}

fn main() {
    let config = nominal();
    let adrc = lockstep::run(&config, &mut lockstep::InProcess(config.controller().unwrap())).unwrap();
    println!(
        "adrc: max |e_f| before 22 s {:.5} rad, max |tau1| {:.3} N·m",
        adrc.metrics.max_abs_tracking_error_before_disturbance, adrc.metrics.max_abs_torque
    );
    println!("q_angle  q_rate   R   max|e_f|<22s  max|e_f|  max|tau1|  <= adrc");
    for q_angle in [1.0, 10.0, 100.0, 1000.0, 10000.0] {
        let tuning = LqrTuning {
            q_angle,
            q_rate: q_angle / 100.0,
            r: 1.0,
            ..LqrTuning::default()
        };
        let c = &config.controller;
        let mut lqr = Lqr::new(
            &c.model,
            config.schedule(),
            c.sample_time,
            c.torque_limit,
            &tuning,
        )
        .unwrap();
        let (reg, est) = lqr.closed_loop();
        let slowest = |m: nalgebra::Matrix4<f64>| {
            let r = m
                .complex_eigenvalues()
                .iter()
                .map(|l| l.norm())
                .fold(0.0, f64::max);
            -r.ln() / c.sample_time
        };
        println!(
            "        slowest pole (|ln|λ||/T_s): regulator {:.2} 1/s, estimator {:.2} 1/s",
            slowest(reg),
            slowest(est)
        );
        match lockstep::run(&config, &mut lqr) {
            Ok(out) => {
                let m = out.metrics;
                println!(
                    "{q_angle:>7} {:>7} {:>3} {:>13.5} {:>9.5} {:>10.3}  {}",
                    q_angle / 100.0,
                    1,
                    m.max_abs_tracking_error_before_disturbance,
                    m.max_abs_tracking_error,
                    m.max_abs_torque,
                    m.max_abs_tracking_error_before_disturbance
                        <= adrc.metrics.max_abs_tracking_error_before_disturbance
                );
            }
            Err(e) => println!("{q_angle:>7}: {e}"),
        }
    }
}
