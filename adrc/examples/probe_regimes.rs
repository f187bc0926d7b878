//! The preview's probe of the flat output (`adrc::preview::Probe`: 0.03 rad out and
//! back in the first rest) on Pendubots with joint-2 Coulomb friction c from 0 to
//! 0.076 N·m (smoothed at 0.01 rad/s, as in the suite), tracked on a guess of joint 2
//! (`adrc::preview::guessed`: free with `C_GUESS` = 0, stuck at friction `C_GUESS`
//! otherwise, and with `SLIDE` > 0 stuck first and free once the estimated δθ̇2
//! exceeds `SLIDE` rad/s), with exact angles and no push, until the probe's decision
//! at 2.8 s and the takeover at 3.2 s.
//!
//! For each plant it prints max |e_f| over the probe (against the probe's own f*),
//! max |θ̇2|, when the Pendubot falls by the suite's rule (|θ1 − π/2| or |θ2|
//! reaches π/2) if it does before 3.3 s, and two estimates from the probe's windows
//! up to the decision: b̂ of the preview's `ViscousEstimator` (joint 2 viscous), and
//! ĉ of a Coulomb regressor on the same windows (joint 2 Coulomb). The modulating
//! functions' left side n_i is the same; the regressor is e_i = ∫φ tanh(θ̇2/v) with
//! θ̇2 the backward difference of the measured θ2, and ĉ = −Σ n_i e_i / Σ e_i². Last,
//! ĉ of `CoulombEstimator`, from the short windows in which joint 2 slides, and how
//! many there were. docs/FRICTION.md ("Which side to guess") has the results.
//!
//! ```text
//! cargo run --release -p adrc --example probe_regimes -- C_GUESS [SLIDE]
//! cargo run --release -p adrc --example probe_regimes -- 0          # the preview's probe
//! cargo run --release -p adrc --example probe_regimes -- 0.019      # a stuck guess
//! cargo run --release -p adrc --example probe_regimes -- 0.019 0.1  # stuck, then free
//! ```

use std::f64::consts::FRAC_PI_2;

use adrc::model::{rk4, Friction, Pendubot};
use adrc::preview::GuessedProbe;
use adrc::preview::{CoulombEstimator, CoulombSums, Probe, ViscousEstimator};
use adrc::Measurement;

/// The plants' joint-2 Coulomb friction (N·m).
const PLANTS: [f64; 10] = [
    0.0, 0.0038, 0.0076, 0.0152, 0.0228, 0.0304, 0.038, 0.0494, 0.057, 0.076,
];
const TS: f64 = 1e-3;
const LIMIT: f64 = 5.5;
/// The probe starts at rest, upright.
const START: [f64; 4] = [FRAC_PI_2, 0.0, 0.0, 0.0];
/// The Coulomb smoothing rate of the plants and of the regressor (rad/s).
const COULOMB_VELOCITY: f64 = 0.01;

fn main() {
    let arg = |i: usize| {
        std::env::args()
            .nth(i)
            .map_or(0.0, |s| s.parse::<f64>().expect("a number"))
    };
    let (c_guess, slide) = (arg(1), arg(2));
    let params = adrc::PhysicalParams::default();
    let probe = Probe::default();
    let smooth = Friction {
        coulomb_velocity: COULOMB_VELOCITY,
        ..Friction::default()
    };
    let guessed = GuessedProbe::new(&params, c_guess, slide, COULOMB_VELOCITY, TS, LIMIT).expect("the probe");
    for c in PLANTS {
        let plant = Pendubot::new(
            &params,
            Friction {
                coulomb: [0.0, c],
                ..smooth
            },
        );
        let mut guess = guessed.clone();
        let mut x = START;
        let (mut flat, mut rate, mut fell) = (0.0f64, 0.0f64, None);
        let estimator = ViscousEstimator::new(params.betas(), params.g, TS, &probe);
        let mut sums = [[0.0; 2]; 2];
        let mut coulomb_terms = [0.0; 2];
        let mut last_theta2 = START[1];
        let coulomb = CoulombEstimator::new(params.betas(), params.g, TS, COULOMB_VELOCITY);
        let mut slides = CoulombSums::default();
        for k in 0..3300u32 {
            // The reference's rates at this sample, as the preview feeds its estimator.
            let rates = guess.reference_rates();
            let sample = guess
                .step(Measurement {
                    theta1: x[0],
                    theta2: x[1],
                })
                .expect("a sample");
            flat = flat.max(sample.tracking_error.abs());
            let t = f64::from(k) * TS;
            let difference = (x[1] - last_theta2) / TS;
            last_theta2 = x[1];
            if t <= probe.decision {
                coulomb.update(&mut slides, x[0], x[1]);
                estimator.update(&mut sums, t, x[0], x[1], rates);
                for (i, &(t0, t1)) in probe.windows.iter().enumerate() {
                    if (t0..=t1).contains(&t) {
                        let phi = (std::f64::consts::PI * (t - t0) / (t1 - t0)).sin().powi(2);
                        coulomb_terms[i] += phi * (difference / COULOMB_VELOCITY).tanh() * TS;
                    }
                }
            }
            rate = rate.max(x[3].abs());
            rk4(&plant, &mut x, sample.tau1, 0.0, TS, 4);
            if (x[0] - FRAC_PI_2).abs() >= FRAC_PI_2 || x[1].abs() >= FRAC_PI_2 {
                fell = Some(f64::from(k + 1) * TS);
                break;
            }
        }
        let outcome = fell.map_or("stands".to_owned(), |t| format!("falls at {t:.3} s"));
        let handover = guess
            .handed()
            .map_or(String::new(), |k| format!(", free from {:.3} s", k as f64 * TS));
        let b_hat = estimator.estimate(&sums).unwrap_or(f64::NAN);
        let (ne, ee) = (0..2).fold((0.0, 0.0), |(ne, ee), i| {
            (
                ne + sums[i][0] * coulomb_terms[i],
                ee + coulomb_terms[i] * coulomb_terms[i],
            )
        });
        let c_hat = -ne / ee;
        let c_slides = coulomb.estimate(&slides).unwrap_or(f64::NAN);
        let windows = slides.windows();
        let handover = format!(
            "{handover}; b̂ {b_hat:.4}, ĉ {c_hat:.4}, ĉ of the slides {c_slides:.5} ({windows} windows)"
        );
        println!(
            "guess {c_guess} N·m, plant {c} N·m: max |e_f| {flat:.4} rad, max |θ̇2| {rate:.3} rad/s, {outcome}{handover}"
        );
    }
}
