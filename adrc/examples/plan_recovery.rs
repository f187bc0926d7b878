//! The push recovery experiments of docs/FRICTION.md ("Catching and replanning
//! after a push"): the plan of `adrc::preview::plan` tracked along the schedule on
//! the model it was told (joint-2 Coulomb friction c, exact angles, the paper's two
//! pushes on link 2 at 22 s and 30 s), with a recovery when the estimated θ̇2
//! leaves the tracked plan's by more than `SLIP` rad/s (default 0.3):
//!
//! 1. catch: the frictionless LQR of the final rest holds the Pendubot for
//!    `CATCH_S` seconds (0: no catch);
//! 2. replan: FDDP (`plan_from`) from the predicted next state back to the rest over
//!    `HORIZON_S` seconds, `ITERATIONS` at most, starting from a rollout of the
//!    catch law (or, when replanning, from the last plan's remainder, and from the
//!    catch law's rollout if that fails); the tracker
//!    then follows that plan, and holds its last point;
//! 3. with `EVERY_S` > 0 it replans every `EVERY_S` seconds (a receding horizon)
//!    until the estimate is within 0.003 of the rest; with 0, once;
//! 4. with `Q_PUSH` > 0 the estimator also estimates a torque d2 on joint 2 (a
//!    random walk of that process noise), and each replan holds it over its
//!    horizon (`Planner::joint2_torque`);
//! 5. `Q_RATE2` is the weight on δθ̇2 of the tracker along the schedule's plan
//!    (default `PreviewTuning::default()`'s, 1); the trackers along the recovery
//!    plans keep the default. A heavy weight (10⁵) holds a stuck joint 2 stuck
//!    through a push that does not exceed its friction;
//! 6. `PLANT_C` is the plant's joint-2 Coulomb friction (default C): with another
//!    value, every plan, estimate and recovery is for C and the plant has PLANT_C,
//!    which shows how well C must be known;
//! 7. with `PROBE` > 0 the run is told nothing: it starts with the preview's probe
//!    guessing a stuck joint of friction `PROBE` and handing over to the free guess
//!    at a δθ̇2 of `PROBE_SLIDE` rad/s (default 0.025; `adrc::preview::guessed`), on the
//!    plant of PLANT_C. At the takeover (3.2 s) it estimates c from the windows in
//!    which joint 2 slid (`CoulombEstimator`), and every plan, estimate and recovery
//!    after is for that ĉ (C is then unused). No window: ĉ = 0;
//! 8. `STRIDE` is the samples a step of the schedule's plan spans (default 1;
//!    `PlanTuning::stride`, with 4 RK4 sub-steps a plan step when it is above 1),
//!    and `RECOVERY_STRIDE` that of the recovery plans (default STRIDE). A schedule's
//!    plan of coarse steps whose rollout diverges is made again a step a sample;
//! 9. `PUSH_DECAY_S` > 0 is the time constant over which each replan lets the
//!    estimated push d2 decay (`Planner::joint2_time_constant`; default: held);
//! 10. with `BOTH_STARTS` = 1 each replan plans from every start (the last plan's
//!     remainder, with REJOIN the target itself, and the catch law's rollout) and
//!     follows the cheapest plan; with 2, the first of them in that order whose
//!     plan `MAX_DEFECT` does not refuse (the later starts are planned only if the
//!     earlier are refused); with 3, every start `SCREEN_ITERATIONS` FDDP
//!     iterations (default 5), then the one of the lowest merit to the end (the next
//!     if its rollout is not finite); with 0, the first whose rollout is finite;
//! 11. with `REJOIN` > 0 a recovery plans back onto the schedule's plan (its
//!     remainder from the next sample, the final rest held after it) instead of to
//!     the final rest, that remainder from the start being one more start, and once
//!     the estimate is within 0.003 of the schedule's plan its tracker takes over
//!     again;
//! 12. with `PROBE_CUT_S` > 0 the probe ends that long after its handover to the
//!     free law (ĉ from the windows so far), and the schedule's tracker takes over
//!     there; with REJOIN, a recovery catches it onto the schedule's plan;
//! 13. with `MAX_DEFECT` > 0 a replan whose FDDP ended with a defect above it (a
//!     plan made feasible only by its final rollout) is refused, and the current law
//!     goes on until the next replan;
//! 14. `LATENCY_S` is the time a replan takes to hand over (default, and at least,
//!     one sample: the plan of sample k acts from sample k + 1). A replan decided at
//!     sample k plans from the state predicted at sample k + L under the current law
//!     (the estimate rolled forward with its d̂1 and d̂2 held), and its tracker takes
//!     over at k + L: a planner that runs beside the 1 ms loop and hands over at a
//!     fixed sample. No replan is decided while one is pending;
//! 15. `SUBSTEPS` and `STRIDE_SUBSTEPS` are the recovery plans' RK4 sub-steps a
//!     sample (final rollout) and a plan step of several samples (FDDP): by default
//!     `PlanTuning::default()`'s, 2 and 4;
//! 16. `TOLERANCE` is the recovery plans' FDDP tolerance (`PlanTuning::tolerance`,
//!     default 1e-6): a feasible plan whose last step gained less than that
//!     fraction of its merit is taken;
//! 17. with `SUM_IDENTITIES` > 0 every plan (the schedule's and the recoveries') is
//!     made on the told model with `Trigonometry::SumIdentities`: a sincos of each
//!     angle and the sum's by the identities. The estimator, the prediction of the
//!     handover state and the plant keep the exact trigonometry;
//! 18. with `CATCH_ON_REFUSAL` > 0 a replan that is refused or fails hands the
//!     loop to the catch law, and the replans that follow plan as a recovery's
//!     first does (from the next sample on, the catch law's rollout a start), until
//!     one is taken;
//! 19. `SCHEDULE_TOLERANCE` is the FDDP tolerance of the schedule's plan (default
//!     1e-6, as `TOLERANCE`'s);
//! 20. with `PLANNER_BUSY` > 0 every replan, taken or refused, keeps the planner
//!     busy for `LATENCY_S`: no replan is decided before then. Without it a refused
//!     replan frees the planner at once, and while the catch law holds the Pendubot
//!     a replan is tried at every sample, more than a planner beside the loop could
//!     make. With `CATCH_ON_REFUSAL` too, a refused replan hands the loop to the
//!     catch law at its handover, when a planner beside the loop would tell of it.
//!
//! With the environment variable `ALL_PLANS` set, the schedule's plan is printed
//! with its iterations and wall time, and every replan with its cost, accepted
//! iterations, largest defect, d̂2 and the estimate's distance from the final rest
//! (else every tenth replan, with its cost).
//!
//! The estimator is the model itself with the told friction (RK4), corrected by the
//! steady-state Kalman gain of the frictionless rest. Every plan is computed at
//! once (up to seconds each; `LATENCY_S` only delays its handover): an experiment,
//! not a controller.
//!
//! ```text
//! cargo run --release -p adrc --example plan_recovery -- C CATCH_S HORIZON_S EVERY_S [ITERATIONS] [Q_FLAT] [Q_PUSH] [Q_RATE2] [SLIP] [PLANT_C] [PROBE] [PROBE_SLIDE] [STRIDE] [RECOVERY_STRIDE] [PUSH_DECAY_S] [BOTH_STARTS] [REJOIN] [PROBE_CUT_S] [MAX_DEFECT] [LATENCY_S] [SUBSTEPS] [STRIDE_SUBSTEPS] [TOLERANCE] [SUM_IDENTITIES] [SCREEN_ITERATIONS] [CATCH_ON_REFUSAL] [SCHEDULE_TOLERANCE] [PLANNER_BUSY]
//! cargo run --release -p adrc --example plan_recovery -- 0.0152 2 6 0      # catch, then one plan
//! cargo run --release -p adrc --example plan_recovery -- 0.0152 0 3 0.1 20        # receding horizon
//! cargo run --release -p adrc --example plan_recovery -- 0.0152 0 3 0.1 20 10 1e-3 # and d2
//! cargo run --release -p adrc --example plan_recovery -- 0.0152 0 3 0.1 20 10 1e-3 1e5 0.1 # stuck, early
//! cargo run --release -p adrc --example plan_recovery -- 0 0 3 0.1 20 10 1e-3 1e5 0.1 0.0152 0.019 # not told
//! cargo run --release -p adrc --example plan_recovery -- 0 0 3 0.1 20 10 1e-3 1e5 0.1 0.0152 0.019 0.025 10 # plan steps of 10 ms
//! cargo run --release -p adrc --example plan_recovery -- 0 0 3 0.1 100 10 1e-3 1e5 0.1 0.0076 0.019 0.025 10 10 0 1 1 0.2 # 21 of 21
//! cargo run --release -p adrc --example plan_recovery -- 0 0 2.5 0.1 100 10 1e-3 1e5 0.1 0.0076 0.019 0.025 10 20 0 1 1 0.2 1e-2 0.02 1 2 # handed over 20 ms late
//! ```

use std::f64::consts::FRAC_PI_2;

use adrc::model::{rk4, Friction, Pendubot, State, Trigonometry};
use adrc::preview::replanning::{screened, tracked_torque, RestGains};
use adrc::preview::GuessedProbe;
use adrc::preview::{
    stable_inversion, CoulombEstimator, CoulombSums, PlanTuning, Planner, PreviewLqr, PreviewTuning,
    Reference, TrackerSpec,
};
use nalgebra::Vector4;

const TS: f64 = 1e-3;
const LIMIT: f64 = 5.5;
/// The default `SLIP`: |θ̂̇2 − θ̇2*| beyond which the recovery begins (rad/s).
const SLIP: f64 = 0.3;
/// max |x̂ − x_rest| below which the receding horizon stops.
const SETTLED: f64 = 0.003;

fn deviation(x: &[f64], from: &State) -> Vector4<f64> {
    Vector4::new(x[0] - from[0], x[1] - from[1], x[2] - from[2], x[3] - from[3])
}

fn main() {
    let arg = |i: usize, default: f64| {
        std::env::args()
            .nth(i)
            .map_or(default, |s| s.parse().expect("a number"))
    };
    let (c, catch_s, horizon, every) = (arg(1, 0.0038), arg(2, 2.0), arg(3, 6.0), arg(4, 0.0));
    let stride = arg(13, 1.0) as usize;
    let recovery_tuning = PlanTuning {
        iterations: arg(5, 100.0) as usize,
        q_flat: arg(6, 10.0),
        stride: arg(14, stride as f64) as usize,
        substeps: arg(21, f64::from(PlanTuning::default().substeps)) as u32,
        stride_substeps: arg(22, f64::from(PlanTuning::default().stride_substeps)) as u32,
        tolerance: arg(23, PlanTuning::default().tolerance),
        ..PlanTuning::default()
    };
    let q_push = arg(7, 0.0);
    let starts_mode = arg(16, 0.0);
    let both_starts = starts_mode == 1.0;
    let first_accepted = starts_mode == 2.0;
    let screening = starts_mode >= 3.0;
    let screen_iterations = arg(25, 5.0) as usize;
    let catch_on_refusal = arg(26, 0.0) > 0.0;
    let planner_busy = arg(28, 0.0) > 0.0;
    let rejoin = arg(17, 0.0) > 0.0;
    let max_defect = Some(arg(19, 0.0)).filter(|&d| d > 0.0);
    let latency = (arg(20, 0.0) / TS).round().max(1.0) as u64;
    let push_decay = Some(arg(15, 0.0)).filter(|&t| t > 0.0).unwrap_or(f64::INFINITY);
    let q_rate2 = arg(8, PreviewTuning::default().q[3]);
    let slip = arg(9, SLIP);
    let plant_c = arg(10, c);
    let (probe_guess, probe_slide) = (arg(11, 0.0), arg(12, 0.025));
    let every = (every / TS).round() as u64;
    let catch = (catch_s / TS).round() as u64;
    let params = adrc::PhysicalParams::default();
    let schedule = adrc::Schedule::paper(&params.betas());
    let smooth = Friction {
        coulomb_velocity: 0.01,
        ..Friction::default()
    };
    let plant = Pendubot::new(
        &params,
        Friction {
            coulomb: [0.0, plant_c],
            ..smooth
        },
    );
    // Told nothing: the probe on the plant up to the takeover, and ĉ from it.
    let probe_cut = Some(arg(18, 0.0))
        .filter(|&t| t > 0.0)
        .map(|t| (t / TS).round() as u64);
    let probed = (probe_guess > 0.0).then(|| probe(&params, &plant, probe_guess, probe_slide, probe_cut));
    let c = probed.as_ref().map_or(c, |p| p.c_hat);
    let friction = Friction {
        coulomb: [0.0, c],
        ..smooth
    };
    let (told, frictionless) = (Pendubot::new(&params, friction), Pendubot::new(&params, smooth));
    // The planners' model: the told one, its trigonometry by the sum identities
    // with `SUM_IDENTITIES` > 0.
    let planned_on = told.with_trigonometry(if arg(24, 0.0) > 0.0 {
        Trigonometry::SumIdentities
    } else {
        Trigonometry::Exact
    });
    let c_f1 = adrc::Linearization::new(&params)
        .unwrap()
        .flat_theta1_coefficient();
    let tuning = PreviewTuning::default();
    let mut tracker_tuning = tuning;
    tracker_tuning.q[3] = q_rate2;
    let spec = TrackerSpec {
        model: &params,
        friction,
        schedule: &schedule,
        sample_time: TS,
        horizon: 25.0,
        torque_limit: Some(LIMIT),
        tuning: &tuning,
    };
    let guess = stable_inversion(&params, smooth, &schedule, TS, 25.0).unwrap();
    let mut schedule_planner = Planner::new(&planned_on, c_f1, TS, Some(LIMIT));
    schedule_planner.tuning.stride = stride;
    schedule_planner.tuning.tolerance = arg(27, PlanTuning::default().tolerance);
    // A plan of coarse steps whose rollout diverges: the plan of every sample.
    let schedule_planning = std::time::Instant::now();
    let schedule_plan = schedule_planner.plan(&guess).unwrap_or_else(|e| {
        println!("the schedule's plan at stride {stride}: {e}; planned at stride 1");
        schedule_planner.tuning.stride = 1;
        schedule_planner.plan(&guess).unwrap()
    });
    if std::env::var_os("ALL_PLANS").is_some() {
        println!(
            "the schedule's plan: {} iterations taken, defect {:.1e}, {:.0} ms",
            schedule_plan.accepted,
            schedule_plan.max_defect,
            schedule_planning.elapsed().as_secs_f64() * 1e3
        );
    }
    let r = &schedule_plan.reference;
    // f* of the schedule, against which e_f is measured whatever the tracker follows.
    let schedule_flat = r.flat.clone();
    let (rest, rest_tau, rest_flat) = (
        *r.states.last().unwrap(),
        *r.torques.last().unwrap(),
        *r.flat.last().unwrap(),
    );
    let mut tracker = PreviewLqr::along(
        &TrackerSpec {
            tuning: &tracker_tuning,
            ..spec
        },
        schedule_plan,
    )
    .unwrap();
    let schedule_tracker = tracker.clone();
    let schedule_ref = schedule_tracker.reference();
    let mut origin = 0u64;

    // The catch law and the estimator's gain on [x; d1; d2] (d2 a torque on joint
    // 2, a push, each a random walk; with Q_PUSH = 0 the estimate of d2 stays 0),
    // from the frictionless rest: the replanning controller's.
    let RestGains {
        catch: catch_gain,
        estimator: estimator_gain,
    } = RestGains::new(&frictionless, &rest, rest_tau, q_push, c_f1, TS).unwrap();
    let catch_law =
        |x: &[f64], d1: f64| (rest_tau - (catch_gain * deviation(x, &rest))[0] - d1).clamp(-LIMIT, LIMIT);

    let mut x = guess.states[0];
    let mut estimate = [x[0], x[1], 0.0, 0.0, 0.0, 0.0];
    let mut max_ef = [0.0f64; 3];
    let mut first = 0u64;
    if let Some(p) = &probed {
        (x, first, max_ef[0]) = (p.state, p.sample, p.max_flat_error);
        estimate = [
            p.estimate[0],
            p.estimate[1],
            p.estimate[2],
            p.estimate[3],
            p.estimate[4],
            0.0,
        ];
    }
    // The sample the recovery began at, and the plan it follows (None: catching).
    let mut recovery: Option<(u64, Option<Reference>)> = None;
    let mut replans = 0;
    // A replan decided and not yet handed over: its handover sample, and what it
    // hands over. No replan is decided while one is pending.
    let mut pending: Option<(u64, Handover)> = None;
    let mut planning = Vec::new();
    let mut building_trackers = 0.0;
    for k in first..50_000u64 {
        let t = k as f64 * TS;
        let innovation = [x[0] - estimate[0], x[1] - estimate[1]];
        for (i, e) in estimate.iter_mut().enumerate() {
            *e += estimator_gain[(i, 0)] * innovation[0] + estimator_gain[(i, 1)] * innovation[1];
        }
        let kk = k - origin;
        let mut tau = tracked_torque(&tracker, kk, &estimate, estimate[4]).unwrap();
        let reference = tracker.reference();
        let rate2_off = estimate[3] - reference.states[reference.index(kk)][3];
        if recovery.is_none() && rate2_off.abs() > slip {
            recovery = Some((k, None));
            println!("{t:.3} s: slip");
        }
        if let Some((since, last)) = recovery.take() {
            let elapsed = k - since;
            // Until the first plan of the recovery, the catch law.
            if last.is_none() {
                tau = catch_law(&estimate, estimate[4]);
            }
            let due = elapsed >= catch && (last.is_none() || (every > 0 && (elapsed - catch) % every == 0));
            recovery = Some((since, last));
            if due && pending.is_none() {
                let planning_began = std::time::Instant::now();
                // The state at the handover, predicted under the current law.
                let handover = k + latency;
                let mut start = [estimate[0], estimate[1], estimate[2], estimate[3]];
                rk4(&told, &mut start, tau + estimate[4], estimate[5], TS, 2);
                let catching = recovery.as_ref().is_some_and(|(_, last)| last.is_none());
                for j in k + 1..handover {
                    let u = if catching {
                        catch_law(&start, estimate[4])
                    } else {
                        tracked_torque(&tracker, j - origin, &start, estimate[4]).unwrap_or(0.0)
                    };
                    rk4(&told, &mut start, u + estimate[4], estimate[5], TS, 2);
                }
                let planner = Planner {
                    joint2_torque: estimate[5],
                    joint2_time_constant: push_decay,
                    tuning: recovery_tuning,
                    ..Planner::new(&planned_on, c_f1, TS, Some(LIMIT))
                };
                let n = (horizon / TS).round() as usize;
                // The rest, or the schedule's plan from the next sample on.
                let target = if rejoin {
                    let at = |i: usize| schedule_ref.index(handover + i as u64);
                    Reference {
                        states: (0..=n).map(|i| schedule_ref.states[at(i)]).collect(),
                        torques: (0..=n).map(|i| schedule_ref.torques[at(i)]).collect(),
                        flat: (0..=n).map(|i| schedule_ref.flat[at(i)]).collect(),
                        residual: 0.0,
                    }
                } else {
                    Reference {
                        states: vec![rest; n + 1],
                        torques: vec![rest_tau; n + 1],
                        flat: vec![rest_flat; n + 1],
                        residual: 0.0,
                    }
                };
                let mut first = Reference {
                    states: vec![start],
                    torques: Vec::with_capacity(n + 1),
                    ..target.clone()
                };
                // A rollout of the catch law.
                let mut cold = first.clone();
                let mut z = start;
                for _ in 0..n {
                    let u = catch_law(&z, 0.0);
                    rk4(&told, &mut z, u, 0.0, TS, 2);
                    cold.states.push(z);
                    cold.torques.push(u);
                }
                cold.torques.push(rest_tau);
                // Warm: the last plan's remainder, its end held.
                let warm = recovery.as_ref().and_then(|(_, last)| last.as_ref()).map(|last| {
                    let j = (handover - origin) as usize;
                    let at = |i: usize| (j + i).min(last.states.len() - 1);
                    first.states.extend((1..=n).map(|i| last.states[at(i)]));
                    first.torques.extend((0..=n).map(|i| last.torques[at(i)]));
                    first
                });
                // Rejoining: also the target itself from the start, its gaps closed
                // by FDDP.
                let onto = rejoin.then(|| {
                    let mut onto = Reference {
                        states: vec![start],
                        ..target.clone()
                    };
                    onto.states.extend_from_slice(&target.states[1..]);
                    onto
                });
                // The first trajectories in the order they are tried.
                let starts: Vec<&Reference> = warm.iter().chain(onto.iter()).chain([&cold]).collect();
                let planned = if screening {
                    // Every start a few iterations, then the best merit to the end;
                    // the next best if its rollout is not finite.
                    screened(&planner, &target, &starts, screen_iterations)
                } else if both_starts {
                    // Every start, and the cheapest plan.
                    starts
                        .iter()
                        .map(|first| planner.plan_from(&target, first))
                        .reduce(|best, next| match (best, next) {
                            (Ok(b), Ok(n)) => Ok(if n.cost < b.cost { n } else { b }),
                            (Ok(b), Err(_)) => Ok(b),
                            (Err(_), n) => n,
                        })
                        .unwrap()
                } else {
                    // The first start whose plan has a finite rollout, and with
                    // BOTH_STARTS = 2 one that MAX_DEFECT would not refuse either.
                    let acceptable = |p: &adrc::preview::Plan| {
                        !first_accepted || max_defect.is_none_or(|limit| p.max_defect <= limit)
                    };
                    let mut planned = planner.plan_from(&target, starts[0]);
                    for first in &starts[1..] {
                        if planned.as_ref().is_ok_and(acceptable) {
                            break;
                        }
                        let next = planner.plan_from(&target, first);
                        // A refused plan is kept only if no later start does better.
                        if next.as_ref().is_ok_and(acceptable) || planned.is_err() {
                            planned = next;
                        }
                    }
                    planned
                };
                replans += 1;
                // A plan FDDP left infeasible by more than MAX_DEFECT is refused.
                let planned = planned
                    .map_err(|e| format!("failed: {e}"))
                    .and_then(|p| match max_defect {
                        Some(limit) if p.max_defect > limit => {
                            Err(format!("refused: FDDP left defects of {:.1e}", p.max_defect))
                        }
                        _ => Ok(p),
                    });
                match planned {
                    Ok(p) => {
                        if std::env::var_os("ALL_PLANS").is_some() {
                            println!(
                                "{t:.3} s: plan {replans} over {horizon} s, cost {:.1}, {} iterations, defect {:.1e}, d̂2 {:.4}, x̂ − x_rest {:.3} {:.3} {:.3} {:.3}",
                                p.cost,
                                p.accepted,
                                p.max_defect,
                                estimate[5],
                                estimate[0] - FRAC_PI_2,
                                estimate[1],
                                estimate[2],
                                estimate[3]
                            );
                        } else if every == 0 || replans % 10 == 1 {
                            println!("{t:.3} s: plan {replans} over {horizon} s, cost {:.1}", p.cost);
                        }
                        let back_at = if rejoin {
                            schedule_ref.states[schedule_ref.index(k)]
                        } else {
                            rest
                        };
                        let settled = deviation(&estimate, &back_at).amax() < SETTLED;
                        let planned = p.reference.clone();
                        let building = std::time::Instant::now();
                        let follower =
                            (!(rejoin && settled)).then(|| Box::new(PreviewLqr::along(&spec, p).unwrap()));
                        building_trackers += building.elapsed().as_secs_f64();
                        pending = Some((handover, Handover::Plan(planned, follower, settled)));
                    }
                    // The current law goes on, or with CATCH_ON_REFUSAL the catch
                    // law; the next replan tries again.
                    Err(why) => {
                        println!("{t:.3} s: plan {replans} {why}");
                        if planner_busy {
                            // A planner beside the loop tells of it at the handover,
                            // and is busy until then.
                            pending = Some((handover, Handover::Refused));
                        } else if catch_on_refusal {
                            recovery = recovery.take().map(|(since, _)| (since, None));
                        }
                    }
                }
                planning.push(planning_began.elapsed().as_secs_f64());
            }
        }
        // What is due at the next sample takes over there.
        match pending.take_if(|(h, _)| *h == k + 1) {
            Some((handover, Handover::Plan(planned, follower, settled))) => {
                let since = recovery.as_ref().map_or(handover, |(since, _)| *since);
                recovery = (every > 0 && !settled).then_some((since, Some(planned)));
                if let Some(follower) = follower {
                    tracker = *follower;
                    origin = handover;
                } else {
                    // Back on the schedule's plan: its tracker takes over again.
                    println!("{t:.3} s: back on the schedule's plan");
                    tracker = schedule_tracker.clone();
                    origin = 0;
                }
            }
            Some((_, Handover::Refused)) if catch_on_refusal => {
                recovery = recovery.take().map(|(since, _)| (since, None));
            }
            _ => {}
        }
        let mut predicted = [estimate[0], estimate[1], estimate[2], estimate[3]];
        rk4(&told, &mut predicted, tau + estimate[4], estimate[5], TS, 2);
        estimate = [
            predicted[0],
            predicted[1],
            predicted[2],
            predicted[3],
            estimate[4],
            estimate[5],
        ];
        let push = if (22.0..22.2).contains(&t) {
            0.05
        } else if (30.0..30.2).contains(&t) {
            -0.05
        } else {
            0.0
        };
        let flat_reference = schedule_flat[(k as usize).min(schedule_flat.len() - 1)];
        let e_f = (c_f1 * (x[0] - FRAC_PI_2) + x[1] - flat_reference).abs();
        let window = usize::from(t >= 22.0);
        max_ef[window] = max_ef[window].max(e_f);
        if t >= 45.0 {
            max_ef[2] = max_ef[2].max(e_f);
        }
        rk4(&plant, &mut x, tau, push, TS, 4);
        if (x[0] - FRAC_PI_2).abs() >= FRAC_PI_2 || x[1].abs() >= FRAC_PI_2 {
            println!("c = {c}: fell at {:.3} s", t + TS);
            return;
        }
    }
    if !planning.is_empty() {
        let mean = planning.iter().sum::<f64>() / planning.len() as f64;
        let max = planning.iter().copied().fold(0.0, f64::max);
        // A planner on a core of its own would have kept the loop waiting at the
        // handover by what a replan took beyond the latency.
        let budget = latency as f64 * TS;
        let late: Vec<f64> = planning
            .iter()
            .map(|&p| p - budget)
            .filter(|&w| w > 0.0)
            .collect();
        println!(
            "planning: {} replans, {:.1} ms each on average, {:.1} ms at most (wall time of this thread, the plan's tracker included: {:.1} ms on average); {} longer than the handover's {:.0} ms, by {:.1} ms in all",
            planning.len(),
            mean * 1e3,
            max * 1e3,
            building_trackers * 1e3 / planning.len() as f64,
            late.len(),
            budget * 1e3,
            late.iter().sum::<f64>() * 1e3
        );
    }
    println!(
        "c = {c}, {replans} plans: max |e_f| before 22 s {:.4}, from 22 s {:.4}, last 5 s {:.4} rad; final angles {:.4}, {:.4} rad, rates {:.4}, {:.4} rad/s",
        max_ef[0],
        max_ef[1],
        max_ef[2],
        x[0] - FRAC_PI_2,
        x[1],
        x[2],
        x[3]
    );
}

/// What a replan hands over at its handover sample.
enum Handover {
    /// The plan's reference, its tracker unless the schedule's takes over again, and
    /// whether the estimate had settled.
    Plan(Reference, Option<Box<PreviewLqr>>, bool),
    /// A replan refused or failed, with `PLANNER_BUSY`: the planner was busy until
    /// then, and with `CATCH_ON_REFUSAL` the catch law takes over.
    Refused,
}

/// What the probe leaves at the takeover (`PROBE` > 0).
struct Probed {
    /// ĉ from the windows in which joint 2 slid, 0 without one (N·m).
    c_hat: f64,
    /// The plant's state at the takeover.
    state: State,
    /// The takeover's sample.
    sample: u64,
    /// The estimate of the takeover's sample, absolute: [θ1, θ2, θ̇1, θ̇2, d1].
    estimate: [f64; 5],
    /// max |e_f| over the probe, against the schedule's f* (its rest, 0).
    max_flat_error: f64,
}

/// The probe guessing a stuck joint of friction `guess` and handing over at a δθ̇2
/// of `slide`, on `plant`, from the upright rest to the takeover (3.2 s); exits if
/// the Pendubot falls.
fn probe(
    params: &adrc::PhysicalParams,
    plant: &Pendubot,
    guess: f64,
    slide: f64,
    cut: Option<u64>,
) -> Probed {
    let velocity = plant.friction().coulomb_velocity;
    let mut probe = GuessedProbe::new(params, guess, slide, velocity, TS, LIMIT).expect("the probe");
    let estimator = CoulombEstimator::new(params.betas(), params.g, TS, velocity);
    let mut sums = CoulombSums::default();
    let takeover = (adrc::preview::Probe::default().takeover / TS).round() as u64;
    let mut x = [FRAC_PI_2, 0.0, 0.0, 0.0];
    let mut max_flat_error = 0.0f64;
    let mut end = takeover;
    for k in 0..takeover {
        if let (Some(handed), Some(cut)) = (probe.handed(), cut) {
            if k >= handed + cut {
                end = k;
                break;
            }
        }
        estimator.update(&mut sums, x[0], x[1]);
        let sample = probe
            .step(adrc::Measurement {
                theta1: x[0],
                theta2: x[1],
            })
            .expect("a sample");
        max_flat_error = max_flat_error.max(sample.flat_output.abs());
        rk4(plant, &mut x, sample.tau1, 0.0, TS, 4);
        if (x[0] - FRAC_PI_2).abs() >= FRAC_PI_2 || x[1].abs() >= FRAC_PI_2 {
            println!("probe: fell at {:.3} s", (k + 1) as f64 * TS);
            std::process::exit(0);
        }
    }
    let c_hat = estimator.estimate(&sums).unwrap_or(0.0).max(0.0);
    let handed = probe
        .handed()
        .map_or("never".to_owned(), |k| format!("at {:.3} s", k as f64 * TS));
    println!(
        "probe: max |e_f| {max_flat_error:.4} rad, free {handed}, ĉ {c_hat:.5} N·m from {} windows",
        sums.windows()
    );
    Probed {
        c_hat,
        state: x,
        sample: end,
        estimate: probe.absolute_estimate(),
        max_flat_error,
    }
}
