//! Part of `pendubot friction-analysis`: where joint-2 friction takes τ1's grip on
//! the Pendubot away, whatever the controller.
//!
//! With a joint-2 viscous coefficient b, the tangent linearisation at a rest with
//! link 2 upright is M s² + diag(0, b) s − G (x = [θ1, θ2], G the gravity stiffness,
//! G12 = G21 = G22 = gβ5). At s0 = √(gβ5 / M12), M12 = β2 + β3 cos θ2, the input τ1
//! reaches θ2 not at all (M12 s0² = G21: the zero of τ1 → θ2). For
//!
//! ```text
//! b0 = β3 cos θ2 · s0
//! ```
//!
//! the passive row of the tangent vanishes at s0 too (β2 s0² + b0 s0 = gβ5), and the
//! motion θ1 ≡ 0, θ2 = e^{s0 t} is a free motion of the plant that exerts no torque
//! on link 1 (M12 s0² − G12 = 0): link 2 falling on a still link 1 at exactly the
//! rate at which its inertial and its gravity torque on joint 1 cancel. That mode is
//! unstable and τ1 does not reach it (the PBH test: [A − s0 I, B] loses rank), so no
//! feedback of any kind stabilises the tangent at b = b0, and near b0 every
//! stabilising gain is large. The Coulomb friction c·tanh(θ̇2/v) has the slope
//! (c/v) sech²(θ̇2/v), which passes through b0 every time joint 2 starts or stops
//! sliding, for every c > b0 v.
//!
//! The second table is the consequence for fixed gains: the `lqr` baseline's
//! weights, designed for b = 0 (joint 2 free) and for the Coulomb slopes at rest
//! (joint 2 as good as stuck), and the range of b over which each gain is stable.
//! With exact rates a static gain u = −K x needs K's θ̇1 entry negative to balance
//! the free Pendubot (the s³ and s¹ coefficients of its characteristic polynomial,
//! k3 β2 − k4 M12 and gβ5 (k4 − k3), are both positive only if k3 < 0, as
//! M12 > β2) and positive to balance the stuck one (M11 s² + k3 s + k1 − G11):
//! no single gain does both.

use adrc::discrete::zero_order_hold;
use adrc::stability::spectral_radius;
use nalgebra::{Complex, DMatrix, DVector};
use plant::{Friction, Pendubot};
use serde_json::{json, Value};

use adrc::riccati::{dare, lqr_gain};

/// The largest joint-2 viscous coefficient the stable ranges are searched to
/// (N·m·s/rad): far beyond the Coulomb slopes of the suite (7.6 at 0.076 N·m).
const SEARCH_MAX: f64 = 100.0;

/// The `lqr` baseline's weights (docs/ROBUSTNESS.md): Q = diag(1, 1, 0.01, 0.01),
/// R = 1, on x = [θ1, θ2, θ̇1, θ̇2] about the rest.
const FAMILY_Q: [f64; 4] = [1.0, 1.0, 0.01, 0.01];

/// The length of a limit-cycle run and the window at its end it is measured over (s).
const LIMIT_CYCLE_RUN: f64 = 30.0;
const LIMIT_CYCLE_WINDOW: f64 = 10.0;

/// `plant`'s tangent linearisation at `x` and `tau1`, as (A, b) for
/// x = [θ1, θ2, θ̇1, θ̇2].
pub fn tangent_at(plant: &Pendubot, x: &plant::State, tau1: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let (a, b) = plant.jacobian(x, tau1);
    (
        DMatrix::from_iterator(4, 4, a.iter().copied()),
        DMatrix::from_iterator(4, 1, b.iter().copied()),
    )
}

/// What the analysis needs of the plant.
pub struct Setting {
    /// The plant's physical parameters.
    pub params: adrc::PhysicalParams,
    /// The plant's Coulomb smoothing rate v (rad/s).
    pub coulomb_velocity: f64,
    /// The sample time of the gains (s).
    pub sample_time: f64,
}

impl Setting {
    /// The plant with joint-2 viscous friction `viscous2` and no Coulomb friction.
    pub fn plant(&self, viscous2: f64) -> Pendubot {
        Pendubot::new(
            &self.params,
            Friction {
                viscous: [0.0, viscous2],
                coulomb: [0.0; 2],
                coulomb_velocity: self.coulomb_velocity,
            },
        )
    }

    /// (A, B) of the tangent at the rest θ_δ1 = `s` with joint-2 viscous friction.
    pub fn tangent(&self, viscous2: f64, s: f64) -> (DMatrix<f64>, DMatrix<f64>) {
        let plant = self.plant(viscous2);
        let (x, tau) = plant.upright_rest(s);
        tangent_at(&plant, &x, tau)
    }

    /// c_f1 = (β2 + β3)/β2 of the flat output (6).
    fn flat_theta1(&self) -> f64 {
        let b = self.params.betas();
        (b.b2 + b.b3) / b.b2
    }

    /// s0 and b0 of the module docs at the rest θ_δ1 = `s` (θ2 = −s).
    pub fn uncontrollable_mode(&self, s: f64) -> (f64, f64) {
        self.plant(0.0).uncontrollable_mode(-s)
    }

    /// σ_min / σ_max of [A − s0 I, B] for the tangent at `s` with `viscous2`: zero
    /// when the mode s0 is an eigenvalue that τ1 does not reach.
    fn pbh_residual(&self, viscous2: f64, s: f64, s0: f64) -> f64 {
        let (a, b) = self.tangent(viscous2, s);
        let mut m = DMatrix::zeros(4, 5);
        m.view_mut((0, 0), (4, 4))
            .copy_from(&(a - DMatrix::identity(4, 4) * s0));
        m.view_mut((0, 4), (4, 1)).copy_from(&b);
        let sv = m.singular_values();
        sv.min() / sv.max()
    }

    /// The distance from s0 to the nearest eigenvalue of the tangent.
    fn eigenvalue_distance(&self, viscous2: f64, s: f64, s0: f64) -> f64 {
        let (a, _) = self.tangent(viscous2, s);
        distance_to_eigenvalues(&a, s0)
    }

    /// The zero-order hold of the tangent at upright with `viscous2`.
    fn sampled(&self, viscous2: f64) -> (DMatrix<f64>, DMatrix<f64>) {
        let (a, b) = self.tangent(viscous2, 0.0);
        zero_order_hold(&a, &b, self.sample_time).expect("the tangent of a Pendubot has a zero-order hold")
    }

    /// The sampled LQR gain (FAMILY_Q, R = 1) for the plant at upright with
    /// joint-2 viscous friction `design`.
    fn family_gain(&self, design: f64) -> anyhow::Result<DMatrix<f64>> {
        let (phi, psi) = self.sampled(design);
        let q = DMatrix::from_diagonal(&DVector::from_row_slice(&FAMILY_Q));
        let r = DMatrix::identity(1, 1);
        let p = dare(&phi, &psi, &q, &r)?;
        Ok(lqr_gain(&phi, &psi, &r, &p)?)
    }

    /// The distance from `mode` to the nearest eigenvalue of A − B K, the tangent
    /// at upright with `viscous2` under u = −K x: zero at b0 for every K.
    fn closed_loop_mode_distance(&self, k: &DMatrix<f64>, viscous2: f64, mode: f64) -> f64 {
        let (a, b) = self.tangent(viscous2, 0.0);
        distance_to_eigenvalues(&(a - b * k), mode)
    }

    /// The joint-2 port of the loop under u = −K x at upright without friction:
    /// H(jω) = θ̇2/τ2 for a torque τ2 on joint 2, H(s) = [0 0 0 1] (sI − A + BK)⁻¹ e,
    /// e = ∂ẋ/∂τ2. A viscous b closes τ2 = −b θ̇2 around it: 1 + b H(s) = 0.
    fn port(&self, k: &DMatrix<f64>, omega: f64) -> Complex<f64> {
        self.port_response(k, omega)[3]
    }

    /// The response (sI − A + BK)⁻¹ e at s = jω of [`Self::port`], all four states.
    fn port_response(&self, k: &DMatrix<f64>, omega: f64) -> DMatrix<Complex<f64>> {
        let plant = self.plant(0.0);
        let (x, tau) = plant.upright_rest(0.0);
        let (a, b) = self.tangent(0.0, 0.0);
        let (with, without) = (plant.derivative(&x, tau, 1.0), plant.derivative(&x, tau, 0.0));
        let e = DMatrix::from_fn(4, 1, |i, _| Complex::new(with[i] - without[i], 0.0));
        let closed = (a - b * k).map(|v| Complex::new(v, 0.0));
        let m = DMatrix::identity(4, 4) * Complex::new(0.0, omega) - closed;
        m.lu()
            .solve(&e)
            .unwrap_or_else(|| DMatrix::from_element(4, 1, Complex::new(f64::NAN, 0.0)))
    }

    /// Where H(jω) of [`Self::port`] crosses the negative real axis (ω from 10⁻²
    /// to 10³ rad/s, 400 points a decade, each crossing refined by bisection on
    /// Im H): (ω, H) pairs. There a relay of amplitude c (Coulomb friction while
    /// joint 2 slides) closes a limit cycle by the describing function
    /// 4c / (π A) = −1/H: the joint-2 rate's amplitude A = 4c |H| / π.
    fn negative_real_crossings(&self, k: &DMatrix<f64>) -> Vec<(f64, f64)> {
        let points = 5 * 400;
        let omega = |i: usize| 10f64.powf(-2.0 + 5.0 * i as f64 / points as f64);
        let mut out = Vec::new();
        let mut previous = self.port(k, omega(0));
        for i in 1..=points {
            let here = self.port(k, omega(i));
            if previous.im.signum() != here.im.signum() && (previous.re < 0.0 || here.re < 0.0) {
                let (mut lo, mut hi) = (omega(i - 1), omega(i));
                let sign = previous.im.signum();
                for _ in 0..60 {
                    let mid = (lo * hi).sqrt();
                    if self.port(k, mid).im.signum() == sign {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                let w = (lo * hi).sqrt();
                let h = self.port(k, w);
                if h.re < 0.0 {
                    out.push((w, h.re));
                }
            }
            previous = here;
        }
        out
    }

    /// The nonlinear plant at upright with Coulomb friction `coulomb` on joint 2 (the
    /// analysed smoothing), under u = τ_rest − K (x − x_rest) from the exact state
    /// at the sample time, started 0.01 rad off in θ2 and run for
    /// [`LIMIT_CYCLE_RUN`] s: the largest |θ̇2| and |f − f*| over its last
    /// [`LIMIT_CYCLE_WINDOW`] s, or `None` if it falls (|θ2| > π/2).
    fn limit_cycle(&self, k: &DMatrix<f64>, coulomb: f64) -> Option<(f64, f64)> {
        let config = plant::PlantConfig {
            params: self.params,
            friction: Friction {
                viscous: [0.0; 2],
                coulomb: [0.0, coulomb],
                coulomb_velocity: self.coulomb_velocity,
            },
            substeps: 10,
            ..plant::PlantConfig::default()
        };
        let (rest, tau) = self.plant(0.0).upright_rest(0.0);
        let mut p = plant::Plant::new(config).ok()?;
        p.set_state([rest[0], 0.01, 0.0, 0.0]);
        let flat_theta1 = self.flat_theta1();
        let h = self.sample_time;
        let samples = (LIMIT_CYCLE_RUN / h).round() as usize;
        let window = samples - (LIMIT_CYCLE_WINDOW / h).round() as usize;
        let (mut rate, mut flat) = (0.0f64, 0.0f64);
        for i in 0..samples {
            let x = *p.state();
            if x[1].abs() > std::f64::consts::FRAC_PI_2 || !x.iter().all(|v| v.is_finite()) {
                return None;
            }
            if i >= window {
                rate = rate.max(x[3].abs());
                flat = flat.max((flat_theta1 * (x[0] - rest[0]) + x[1]).abs());
            }
            let u = tau - (0..4).map(|j| k[(0, j)] * (x[j] - rest[j])).sum::<f64>();
            p.advance(u, 0.0, h);
        }
        Some((rate, flat))
    }

    /// How fast u = −K x diverges from upright on the sampled plant with `viscous2`:
    /// the largest ln|λ| / T_s over the loop's eigenvalues (1/s; negative: it
    /// converges).
    fn growth_rate(&self, k: &DMatrix<f64>, viscous2: f64) -> f64 {
        let (phi, psi) = self.sampled(viscous2);
        spectral_radius(&(phi - psi * k)).map_or(f64::INFINITY, |r| r.ln() / self.sample_time)
    }

    /// Whether u = −K x stabilises the sampled plant at upright with `viscous2`.
    fn stable_with(&self, k: &DMatrix<f64>, viscous2: f64) -> bool {
        self.growth_rate(k, viscous2) < 0.0
    }

    /// The interval of joint-2 viscous coefficients around `design` over which K is
    /// stable: a logarithmic scan (48 points a decade) from `design` outwards to
    /// the first unstable value, then bisection (relative 1e-6) between it and the
    /// last stable one. `None` for an end that reaches 0 or [`SEARCH_MAX`].
    fn stable_range(&self, k: &DMatrix<f64>, design: f64) -> (Option<f64>, Option<f64>) {
        let edge = |mut inside: f64, mut outside: f64| {
            while (outside - inside).abs() > 1e-6 * inside.abs().max(outside.abs()) {
                let mid = 0.5 * (inside + outside);
                if self.stable_with(k, mid) {
                    inside = mid;
                } else {
                    outside = mid;
                }
            }
            0.5 * (inside + outside)
        };
        let ratio = 10f64.powf(1.0 / 48.0);
        let smallest = 1e-5;
        let mut upper = None;
        let mut b = design.max(smallest);
        let mut last = design;
        while b <= SEARCH_MAX {
            if !self.stable_with(k, b) {
                upper = Some(edge(last, b));
                break;
            }
            last = b;
            b *= ratio;
        }
        let mut lower = None;
        if design > 0.0 {
            let mut b = design / ratio;
            let mut last = design;
            loop {
                let probe = if b < smallest { 0.0 } else { b };
                if !self.stable_with(k, probe) {
                    lower = Some(edge(last, probe));
                    break;
                }
                if probe == 0.0 {
                    break;
                }
                last = b;
                b /= ratio;
            }
        }
        (lower, upper)
    }
}

/// The distance from the real `mode` to the nearest eigenvalue of `m`.
fn distance_to_eigenvalues(m: &DMatrix<f64>, mode: f64) -> f64 {
    adrc::stability::eigenvalues(m)
        .unwrap_or_default()
        .iter()
        .map(|z| (z - Complex::new(mode, 0.0)).norm())
        .fold(f64::INFINITY, f64::min)
}

/// The analysis as JSON (key `controllability` of `pendubot friction-analysis
/// --json`): the uncontrollable mode at each rest configuration, the rate at which
/// each Coulomb value's slope passes through b0 at upright, and the gain families.
pub fn analyse(setting: &Setting, tilts: &[f64], coulomb: &[f64]) -> anyhow::Result<Value> {
    let flat_theta1 = setting.flat_theta1();
    let rests: Vec<Value> = tilts
        .iter()
        .map(|&s| {
            let (s0, b0) = setting.uncontrollable_mode(s);
            json!({
                "theta_delta1": s,
                "unstable_mode": s0,
                "viscous": b0,
                "eigenvalue_distance": setting.eigenvalue_distance(b0, s, s0),
                "pbh_residual": setting.pbh_residual(b0, s, s0),
                "pbh_residual_without_friction": setting.pbh_residual(0.0, s, s0),
            })
        })
        .collect();
    let (s0, b0) = setting.uncontrollable_mode(0.0);
    let v = setting.coulomb_velocity;
    let rates: Vec<Value> = coulomb
        .iter()
        .filter(|&&c| c > b0 * v)
        .map(|&c| {
            // (c/v) sech²(ω/v) = b0.
            json!({"coulomb": c, "rate": v * (c / (v * b0)).sqrt().acosh()})
        })
        .collect();
    let mut designs = vec![0.0];
    designs.extend(coulomb.iter().filter(|&&c| c > 0.0).map(|c| c / v).take(1));
    designs.extend(coulomb.last().map(|c| c / v));
    // Each law on both sides of b0: the free joint and the stiffest stuck one.
    let sides = [0.0, designs.last().copied().unwrap_or(0.0)];
    let mut families = Vec::new();
    for design in designs.iter().copied() {
        let k = setting.family_gain(design)?;
        let (from, to) = setting.stable_range(&k, design);
        families.push(json!({
            "design_viscous": design,
            "gain": k.iter().copied().collect::<Vec<_>>(),
            "stable_from": from,
            "stable_to": to,
            "growth_rates": sides
                .iter()
                .map(|&b| json!({"viscous": b, "rate": setting.growth_rate(&k, b)}))
                .collect::<Vec<_>>(),
            "mode_distance_at_b0": setting.closed_loop_mode_distance(&k, b0, s0),
            "limit_cycles": coulomb
                .iter()
                .filter(|&&c| c > 0.0)
                .take(2)
                .map(|&c| {
                    let cycle = setting.limit_cycle(&k, c);
                    json!({
                        "coulomb": c,
                        "max_abs_rate2": cycle.map(|c| c.0),
                        "max_abs_flat_error": cycle.map(|c| c.1),
                    })
                })
                .collect::<Vec<_>>(),
            "port_crossings": setting
                .negative_real_crossings(&k)
                .iter()
                .map(|&(w, h)| {
                    // The flat output's amplitude per unit amplitude of θ̇2 there
                    // (f = c_f1 θ_δ1 + θ_δ2 of (6)).
                    let x = setting.port_response(&k, w);
                    let flat = x[0] * flat_theta1 + x[1];
                    json!({"omega": w, "port": h, "flat_per_rate": flat.norm() / x[3].norm()})
                })
                .collect::<Vec<_>>(),
        }));
    }
    Ok(json!({
        "rest_configurations": rests,
        "coulomb_rate": rates,
        "gain_families": families,
        "search_max": SEARCH_MAX,
        "port_at_b0": -1.0 / b0,
    }))
}

/// The tables of [`analyse`]'s result.
pub fn print(r: &Value) {
    let num = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
    println!("\nwhere τ1 loses joint 2: the tangent's uncontrollable mode s0 at the joint-2 viscous b0:");
    for row in r["rest_configurations"].as_array().into_iter().flatten() {
        println!(
            "  θ_δ1 = {:.3} rad: s0 = {:.4} 1/s at b0 = {:.5} N·m·s/rad (an eigenvalue to {:.1e}; PBH residual {:.1e}, {:.1e} without friction)",
            num(&row["theta_delta1"]),
            num(&row["unstable_mode"]),
            num(&row["viscous"]),
            num(&row["eigenvalue_distance"]),
            num(&row["pbh_residual"]),
            num(&row["pbh_residual_without_friction"]),
        );
    }
    let rates = r["coulomb_rate"].as_array().cloned().unwrap_or_default();
    if let (Some(first), Some(last)) = (rates.first(), rates.last()) {
        println!(
            "  the Coulomb slope passes b0 (upright) at |θ̇2| = {:.4} rad/s for c = {:.4} N·m, {:.4} rad/s for c = {:.4} N·m",
            num(&first["rate"]),
            num(&first["coulomb"]),
            num(&last["rate"]),
            num(&last["coulomb"]),
        );
    }
    println!("\nfixed gains (the lqr baseline's weights) and the joint-2 viscous range each one is stable for (N·m·s/rad):");
    for row in r["gain_families"].as_array().into_iter().flatten() {
        let gain: Vec<String> = row["gain"]
            .as_array()
            .into_iter()
            .flatten()
            .map(|g| format!("{:.2}", num(g)))
            .collect();
        let end = |key: &str, open: &str| row[key].as_f64().map_or(open.to_owned(), |v| format!("{v:.4}"));
        println!(
            "  designed for b = {:.4}: K = [{}], stable for b in ({}, {}); at b0, s0 is an eigenvalue of its loop to {:.1e}",
            num(&row["design_viscous"]),
            gain.join(", "),
            end("stable_from", "0"),
            end("stable_to", "beyond"),
            num(&row["mode_distance_at_b0"]),
        );
        for g in row["growth_rates"].as_array().into_iter().flatten() {
            println!(
                "    at b = {:.4}: max ln|λ|/T_s of its loop {:+.2} 1/s",
                num(&g["viscous"]),
                num(&g["rate"]),
            );
        }
        // Stable without friction: the relay's cycle is stable (a smaller one
        // grows to it, a larger one decays); stable only with friction: unstable.
        let kind = if row["stable_from"].is_null() {
            "a stable"
        } else {
            "an unstable"
        };
        for x in row["port_crossings"].as_array().into_iter().flatten() {
            let h = num(&x["port"]);
            println!(
                "    its joint-2 port H(jω) = θ̇2/τ2 crosses the negative real axis at ω = {:.3} rad/s, H = {:.2} (1/b = {:.4}); with a sliding c, {kind} cycle of |θ̇2| = {:.1}·c rad/s, |f − f*| = {:.1}·c rad",
                num(&x["omega"]),
                h,
                -1.0 / h,
                4.0 * h.abs() / std::f64::consts::PI,
                4.0 * h.abs() / std::f64::consts::PI * num(&x["flat_per_rate"]),
            );
        }
        for cycle in row["limit_cycles"].as_array().into_iter().flatten() {
            match cycle["max_abs_rate2"].as_f64() {
                Some(rate) => println!(
                    "    the nonlinear plant, exact state, c = {:.4} N·m: over the last {} s max |θ̇2| {:.3} rad/s, max |f − f*| {:.4} rad",
                    num(&cycle["coulomb"]),
                    LIMIT_CYCLE_WINDOW,
                    rate,
                    num(&cycle["max_abs_flat_error"]),
                ),
                None => println!(
                    "    the nonlinear plant, exact state, c = {:.4} N·m: falls from θ2 = 0.01 rad",
                    num(&cycle["coulomb"]),
                ),
            }
        }
    }
}
