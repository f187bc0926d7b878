//! One controller sample: measurement in, torque out, both observers advanced.

use std::f64::consts::FRAC_PI_2;
use std::hint::black_box;

use adrc::{Controller, ControllerConfig, Measurement, Schedule};
use criterion::{criterion_group, criterion_main, Criterion};

fn controller_sample(c: &mut Criterion) {
    let config = ControllerConfig::default();
    let mut controller = Controller::new(&config, Schedule::paper(&config.model.betas())).unwrap();
    // Move into the first segment so that the reference polynomial is evaluated too.
    let start = controller.clone();
    let m = Measurement {
        theta1: FRAC_PI_2 + 0.01,
        theta2: -0.005,
    };
    c.bench_function("controller_sample (step, paper tuning, n = 8)", |b| {
        b.iter(|| {
            if controller.sample_index() > 8_000 {
                controller = start.clone();
                // Rewind into the first move: samples 3500..5500 are inside it.
                controller
                    .set_state(adrc::ControllerState {
                        sample: 3_600,
                        ..start.state().clone()
                    })
                    .unwrap();
            }
            black_box(controller.step(black_box(m)).unwrap())
        })
    });
    c.bench_function("controller_evaluate (tau only, no advance)", |b| {
        b.iter(|| black_box(controller.evaluate(black_box(m)).unwrap()))
    });
    let zoh_config = ControllerConfig {
        discretisation: adrc::Discretisation::ZeroOrderHold,
        ..ControllerConfig::default()
    };
    let mut zoh = Controller::new(&zoh_config, Schedule::constant(0.0)).unwrap();
    c.bench_function("controller_sample (step, zero-order hold option)", |b| {
        b.iter(|| {
            // Without a plant the estimates grow without bound: start again now and then.
            if zoh.sample_index() > 5_000 {
                zoh.reset();
            }
            black_box(zoh.step(black_box(m)).unwrap())
        })
    });
}

criterion_group!(benches, controller_sample);
criterion_main!(benches);
