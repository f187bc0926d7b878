//! The plan through stick and slip (`adrc::preview::Planner`, default weights): the
//! schedule's first move (6 s, 6 000 samples) with 0.038 N·m of Coulomb friction on
//! joint 2, from the frictionless inversion, to convergence. The work is the same at
//! every run (the plan is deterministic); the bench prints the iterations it takes.
//! Twice: a plan step a sample (the default), and plan steps of 10 samples
//! (`PlanTuning::stride`). Then 30 iterations of plan steps of 10 samples, none
//! stopping early, on the told model and on it with `Trigonometry::SumIdentities`:
//! the same work with the two trigonometries.

use std::hint::black_box;

use adrc::model::{Friction, Pendubot, Trigonometry};
use adrc::preview::{stable_inversion, PlanTuning, Planner};
use adrc::{Linearization, PhysicalParams, Schedule};
use criterion::{criterion_group, criterion_main, Criterion};

fn plan(c: &mut Criterion) {
    let params = PhysicalParams::default();
    let schedule = Schedule::paper(&params.betas());
    let smooth = Friction {
        coulomb_velocity: 0.01,
        ..Friction::default()
    };
    let guess = stable_inversion(&params, smooth, &schedule, 1e-3, 6.0).unwrap();
    let told = Pendubot::new(
        &params,
        Friction {
            coulomb: [0.0, 0.038],
            ..smooth
        },
    );
    let c_f1 = Linearization::new(&params).unwrap().flat_theta1_coefficient();
    let every_sample = Planner::new(&told, c_f1, 1e-3, Some(5.5));
    let ten_samples = Planner {
        tuning: PlanTuning {
            stride: 10,
            ..every_sample.tuning
        },
        ..every_sample
    };
    // The two trigonometries at the same work: 30 iterations, none stopping early
    // (FDDP's path, and so its iterations to convergence, moves with the last
    // bits of the model).
    let by_sums = told.with_trigonometry(Trigonometry::SumIdentities);
    let thirty = PlanTuning {
        iterations: 30,
        tolerance: 0.0,
        ..ten_samples.tuning
    };
    let thirty_exact = Planner {
        tuning: thirty,
        ..ten_samples
    };
    let thirty_by_sums = Planner {
        model: &by_sums,
        ..thirty_exact
    };
    let mut group = c.benchmark_group("plan");
    group.sample_size(10);
    for (name, planner) in [
        ("first move, 6 000 samples, coulomb 0.038", every_sample),
        ("first move, 600 steps of 10 samples, coulomb 0.038", ten_samples),
        ("first move, 600 steps of 10 samples, 30 iterations", thirty_exact),
        (
            "first move, 600 steps of 10 samples, 30 iterations, sum identities",
            thirty_by_sums,
        ),
    ] {
        let once = planner.plan(&guess).unwrap();
        println!(
            "{name}: {} accepted FDDP iterations (at most {}), max |e_f| {:.5} rad, cost {:.3}",
            once.accepted,
            planner.tuning.iterations,
            once.reference.max_flat_error(c_f1),
            once.cost
        );
        group.bench_function(name, |b| {
            b.iter(|| black_box(planner.plan(black_box(&guess)).unwrap()))
        });
    }
    group.finish();
}

criterion_group!(benches, plan);
criterion_main!(benches);
