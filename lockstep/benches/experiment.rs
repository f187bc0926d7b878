//! The whole 50 s experiment in process, and what the plant's sub-stepping costs.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use lockstep::{run, ExperimentConfig, InProcess};
use plant::{Plant, PlantConfig};

fn experiment(c: &mut Criterion) {
    let mut group = c.benchmark_group("experiment_50s");
    group.sample_size(20);
    for substeps in [1u32, 4, 10] {
        let mut config = ExperimentConfig::default();
        config.plant.substeps = substeps;
        group.bench_function(format!("inproc, {substeps} RK4 sub-steps"), |b| {
            b.iter(|| {
                let controller = config.controller().unwrap();
                black_box(run(&config, &mut InProcess(controller)).unwrap().metrics)
            })
        });
    }
    group.finish();

    let mut group = c.benchmark_group("plant_sample");
    for substeps in [1u32, 4, 10] {
        let mut plant = Plant::new(PlantConfig {
            substeps,
            initial_state: [1.2, 0.3, 0.1, -0.2],
            ..PlantConfig::default()
        })
        .unwrap();
        group.bench_function(format!("advance 1 ms, {substeps} RK4 sub-steps"), |b| {
            b.iter(|| {
                plant.advance(black_box(0.01), 0.0, 1e-3);
                if plant.state()[0].abs() > 100.0 {
                    plant.set_state([1.2, 0.3, 0.1, -0.2]);
                }
            })
        });
    }
    group.finish();
}

criterion_group!(benches, experiment);
criterion_main!(benches);
