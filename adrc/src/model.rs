//! The nonlinear Pendubot model (1): M(q)q̈ + C(q, q̇)q̇ + G(q) = τ, with optional
//! joint friction. The plant integrates it; the preview variant of the controller
//! inverts and linearises it (its own model, `[controller.model]`, never the
//! plant's).

use crate::params::{Betas, PhysicalParams};
use nalgebra::{Matrix2, Matrix4, SMatrix, Vector2, Vector4};
use serde::{Deserialize, Serialize};

/// The plant's continuous state [θ1, θ2, θ̇1, θ̇2] (rad, rad/s).
pub type State = [f64; 4];

/// Joint friction: τ_f,i = viscous_i·θ̇_i + coulomb_i·tanh(θ̇_i / coulomb_velocity).
/// Joint 2's friction acts on the relative rate θ̇2. Off by default.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Friction {
    /// Viscous coefficients (N·m·s/rad) of joints 1 and 2.
    pub viscous: [f64; 2],
    /// Coulomb torques (N·m) of joints 1 and 2.
    pub coulomb: [f64; 2],
    /// Rate (rad/s) over which the Coulomb term is smoothed by tanh, so that the
    /// right-hand side stays smooth for the integrator.
    pub coulomb_velocity: f64,
}

impl Default for Friction {
    fn default() -> Self {
        Self {
            viscous: [0.0; 2],
            coulomb: [0.0; 2],
            coulomb_velocity: 1e-3,
        }
    }
}

impl Friction {
    /// The friction torques at joint rates `rates`.
    #[inline]
    pub fn torque(&self, rates: [f64; 2]) -> [f64; 2] {
        let f = |i: usize| {
            let mut t = self.viscous[i] * rates[i];
            if self.coulomb[i] != 0.0 {
                t += self.coulomb[i] * (rates[i] / self.coulomb_velocity).tanh();
            }
            t
        };
        [f(0), f(1)]
    }

    /// The friction torques at joint rates `rates`, as [`Self::torque`] gives them, and
    /// their slopes ∂τ_f,i/∂θ̇_i = viscous_i + (coulomb_i/v)(1 − tanh²(θ̇_i/v)), with
    /// one tanh a joint.
    pub fn torque_and_slope(&self, rates: [f64; 2]) -> ([f64; 2], [f64; 2]) {
        let (mut torque, mut slope) = ([0.0; 2], [0.0; 2]);
        for i in 0..2 {
            torque[i] = self.viscous[i] * rates[i];
            slope[i] = self.viscous[i];
            if self.coulomb[i] != 0.0 {
                let t = (rates[i] / self.coulomb_velocity).tanh();
                torque[i] += self.coulomb[i] * t;
                slope[i] += self.coulomb[i] / self.coulomb_velocity * (1.0 - t * t);
            }
        }
        (torque, slope)
    }

    /// Whether any friction term is on.
    pub fn is_off(&self) -> bool {
        self.viscous == [0.0; 2] && self.coulomb == [0.0; 2]
    }
}

/// Advances `x` by `h` seconds in `substeps` classical RK4 steps of `model`, with
/// the torques `tau1` (joint 1) and `tau2` (joint 2) held (the plant's integrator,
/// and the planner's step).
#[inline]
pub fn rk4(model: &Pendubot, x: &mut State, tau1: f64, tau2: f64, h: f64, substeps: u32) {
    let dt = h / f64::from(substeps);
    for _ in 0..substeps {
        let k1 = model.derivative(x, tau1, tau2);
        let k2 = model.derivative(&axpy(x, 0.5 * dt, &k1), tau1, tau2);
        let k3 = model.derivative(&axpy(x, 0.5 * dt, &k2), tau1, tau2);
        let k4 = model.derivative(&axpy(x, dt, &k3), tau1, tau2);
        for i in 0..4 {
            x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
}

/// The Jacobians (∂x'/∂x, ∂x'/∂τ1) of the step x' of [`rk4`] with the same
/// arguments, exact up to rounding: each RK4 stage's sensitivity is carried through
/// the stage, with [`Pendubot::derivative_jacobian`] at the stage's point. One
/// evaluation of (1) and its Jacobian a stage, where central differences of the
/// step take ten steps.
pub fn rk4_jacobian(
    model: &Pendubot,
    x: &State,
    tau1: f64,
    tau2: f64,
    h: f64,
    substeps: u32,
) -> (Matrix4<f64>, Vector4<f64>) {
    // P = ∂x/∂(x_0, τ1), 4 × 5: the columns of x_0, then τ1's.
    type Sensitivity = SMatrix<f64, 4, 5>;
    let mut p = Sensitivity::identity();
    let mut y = *x;
    let dt = h / f64::from(substeps);
    // dk = A Y + b e_τᵀ: a stage's sensitivity from its point's.
    let stage = |point: &State, sensitivity: &Sensitivity| {
        let (k, a, b) = model.derivative_jacobian(point, tau1, tau2);
        let mut dk = a * sensitivity;
        for i in 0..4 {
            dk[(i, 4)] += b[i];
        }
        (k, dk)
    };
    for _ in 0..substeps {
        let (k1, d1) = stage(&y, &p);
        let (k2, d2) = stage(&axpy(&y, 0.5 * dt, &k1), &(p + d1 * (0.5 * dt)));
        let (k3, d3) = stage(&axpy(&y, 0.5 * dt, &k2), &(p + d2 * (0.5 * dt)));
        let (k4, d4) = stage(&axpy(&y, dt, &k3), &(p + d3 * dt));
        for i in 0..4 {
            y[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        p += (d1 + d2 * 2.0 + d3 * 2.0 + d4) * (dt / 6.0);
    }
    (p.fixed_columns::<4>(0).into_owned(), p.column(4).into_owned())
}

#[inline]
fn axpy(x: &State, a: f64, d: &State) -> State {
    [x[0] + a * d[0], x[1] + a * d[1], x[2] + a * d[2], x[3] + a * d[3]]
}

/// How [`Pendubot::derivative`] and [`Pendubot::derivative_jacobian`] evaluate the
/// sines and cosines of θ1, θ2 and θ1 + θ2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Trigonometry {
    /// The standard library's sin and cos of each angle: the plant's, and every
    /// controller's model (the default).
    #[default]
    Exact,
    /// One sincos of θ1 and one of θ2 (the `libm` crate: one range reduction for
    /// both), and those of θ1 + θ2 from the angle-sum identities,
    /// cos(θ1 + θ2) = c1 c2 − s1 s2 and sin(θ1 + θ2) = s1 c2 + c1 s2. The values
    /// differ from [`Self::Exact`]'s by a few units of the last place; the
    /// planner's model uses it, where (1) is evaluated a few hundred thousand times a
    /// replan and glibc's sin and cos are half of the time (docs/FRICTION.md).
    SumIdentities,
}

/// The Pendubot of (1) with the Coriolis matrix derived from Euler–Lagrange
/// (ERRATA.md).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pendubot {
    betas: Betas,
    g: f64,
    friction: Friction,
    trigonometry: Trigonometry,
}

/// sin θ2, cos θ2, cos θ1 and cos(θ1 + θ2), as [`Pendubot::derivative`] needs them.
#[inline]
fn angles_of_derivative(trigonometry: Trigonometry, t1: f64, t2: f64) -> (f64, f64, f64, f64) {
    match trigonometry {
        Trigonometry::Exact => {
            let (s2, c2) = t2.sin_cos();
            (s2, c2, t1.cos(), (t1 + t2).cos())
        }
        Trigonometry::SumIdentities => {
            let ((s1, c1), (s2, c2)) = (libm::sincos(t1), libm::sincos(t2));
            (s2, c2, c1, c1 * c2 - s1 * s2)
        }
    }
}

/// (sin, cos) of θ1, θ2 and θ1 + θ2, as [`Pendubot::derivative_jacobian`] needs them.
#[inline]
fn angles_of_jacobian(trigonometry: Trigonometry, t1: f64, t2: f64) -> [(f64, f64); 3] {
    match trigonometry {
        Trigonometry::Exact => [t1.sin_cos(), t2.sin_cos(), (t1 + t2).sin_cos()],
        Trigonometry::SumIdentities => {
            let ((s1, c1), (s2, c2)) = (libm::sincos(t1), libm::sincos(t2));
            [(s1, c1), (s2, c2), (s1 * c2 + c1 * s2, c1 * c2 - s1 * s2)]
        }
    }
}

impl Pendubot {
    /// A Pendubot with the given physical parameters and friction.
    pub fn new(params: &PhysicalParams, friction: Friction) -> Self {
        Self::from_betas(params.betas(), params.g, friction)
    }

    /// A Pendubot with the given β1..β5, gravity `g` and friction (a model that
    /// need not come from physical parameters: one β scaled, a rotor added).
    pub fn from_betas(betas: Betas, g: f64, friction: Friction) -> Self {
        Self {
            betas,
            g,
            friction,
            trigonometry: Trigonometry::Exact,
        }
    }

    /// The same model with its sines and cosines evaluated as `trigonometry` says
    /// ([`Trigonometry::Exact`] unless so changed).
    pub fn with_trigonometry(self, trigonometry: Trigonometry) -> Self {
        Self { trigonometry, ..self }
    }

    /// How the model evaluates its sines and cosines.
    pub fn trigonometry(&self) -> Trigonometry {
        self.trigonometry
    }

    /// β1..β5 of the model.
    pub fn betas(&self) -> &Betas {
        &self.betas
    }

    /// The gravitational acceleration g (m/s²).
    pub fn g(&self) -> f64 {
        self.g
    }

    /// The joint friction of the model.
    pub fn friction(&self) -> &Friction {
        &self.friction
    }

    /// M(q) of (1).
    #[inline]
    pub fn mass_matrix(&self, theta2: f64) -> Matrix2<f64> {
        let Betas { b1, b2, b3, .. } = self.betas;
        let c2 = theta2.cos();
        Matrix2::new(b1 + b2 + 2.0 * b3 * c2, b2 + b3 * c2, b2 + b3 * c2, b2)
    }

    /// C(q, q̇) = [[−β3 s2 θ̇2, −β3 s2 (θ̇1+θ̇2)], [β3 s2 θ̇1, 0]] (ERRATA.md: the
    /// printed C does not satisfy the skew-symmetry of Ṁ − 2C).
    #[inline]
    pub fn coriolis_matrix(&self, theta2: f64, rates: [f64; 2]) -> Matrix2<f64> {
        let h = self.betas.b3 * theta2.sin();
        let [w1, w2] = rates;
        Matrix2::new(-h * w2, -h * (w1 + w2), h * w1, 0.0)
    }

    /// G(q) of (1).
    #[inline]
    pub fn gravity(&self, theta1: f64, theta2: f64) -> Vector2<f64> {
        let c12 = (theta1 + theta2).cos();
        let g = self.g;
        Vector2::new(
            self.betas.b4 * g * theta1.cos() + self.betas.b5 * g * c12,
            self.betas.b5 * g * c12,
        )
    }

    /// Total energy: ½ q̇ᵀ M(q) q̇ + g (β4 sin θ1 + β5 sin(θ1 + θ2)) (J).
    pub fn energy(&self, x: &State) -> f64 {
        let [t1, t2, w1, w2] = *x;
        let rates = Vector2::new(w1, w2);
        let kinetic = 0.5 * rates.dot(&(self.mass_matrix(t2) * rates));
        let potential = self.g * (self.betas.b4 * t1.sin() + self.betas.b5 * (t1 + t2).sin());
        kinetic + potential
    }

    /// ẋ for torque `tau1` on joint 1 and `tau2` (a disturbance) on joint 2.
    #[inline]
    pub fn derivative(&self, x: &State, tau1: f64, tau2: f64) -> State {
        let [t1, t2, w1, w2] = *x;
        let Betas { b1, b2, b3, b4, b5 } = self.betas;
        let g = self.g;
        let (s2, c2, c1, c12) = angles_of_derivative(self.trigonometry, t1, t2);
        // M(q) entries.
        let m11 = b1 + b2 + 2.0 * b3 * c2;
        let m12 = b2 + b3 * c2;
        let m22 = b2;
        // C(q, q̇) q̇ with C of ERRATA.md, and G(q).
        let h = b3 * s2;
        let cq1 = -h * w2 * w1 - h * (w1 + w2) * w2;
        let cq2 = h * w1 * w1;
        let g1 = b4 * g * c1 + b5 * g * c12;
        let g2 = b5 * g * c12;
        let mut r1 = tau1 - cq1 - g1;
        let mut r2 = tau2 - cq2 - g2;
        if !self.friction.is_off() {
            let [f1, f2] = self.friction.torque([w1, w2]);
            r1 -= f1;
            r2 -= f2;
        }
        let det = m11 * m22 - m12 * m12;
        let a1 = (m22 * r1 - m12 * r2) / det;
        let a2 = (m11 * r2 - m12 * r1) / det;
        [w1, w2, a1, a2]
    }

    /// ẋ of [`Self::derivative`] and its Jacobians ∂ẋ/∂x and ∂ẋ/∂τ1, by hand: with
    /// r = τ − C(q, q̇)q̇ − G(q) − τ_f(q̇) the right side of (1), q̈ = M⁻¹ r and
    ///
    /// ```text
    /// ∂q̈/∂z = M⁻¹ (∂r/∂z − (∂M/∂z) q̈),   ∂M/∂θ2 = −β3 sin θ2 [[2, 1], [1, 0]],
    /// ```
    ///
    /// M depending on θ2 only, and the friction's slopes from
    /// [`Friction::torque_and_slope`].
    pub fn derivative_jacobian(
        &self,
        x: &State,
        tau1: f64,
        tau2: f64,
    ) -> (State, Matrix4<f64>, Vector4<f64>) {
        let [t1, t2, w1, w2] = *x;
        let Betas { b1, b2, b3, b4, b5 } = self.betas;
        let g = self.g;
        let [(s1, c1), (s2, c2), (s12, c12)] = angles_of_jacobian(self.trigonometry, t1, t2);
        let m11 = b1 + b2 + 2.0 * b3 * c2;
        let m12 = b2 + b3 * c2;
        let m22 = b2;
        let h = b3 * s2;
        // r and its partial derivatives, as [r1, r2].
        let mut r1 = tau1 + h * (2.0 * w1 * w2 + w2 * w2) - (b4 * g * c1 + b5 * g * c12);
        let mut r2 = tau2 - h * w1 * w1 - b5 * g * c12;
        let mut slope = [0.0; 2];
        if !self.friction.is_off() {
            let ([f1, f2], slopes) = self.friction.torque_and_slope([w1, w2]);
            r1 -= f1;
            r2 -= f2;
            slope = slopes;
        }
        let det = m11 * m22 - m12 * m12;
        let solve = |v1: f64, v2: f64| [(m22 * v1 - m12 * v2) / det, (m11 * v2 - m12 * v1) / det];
        let [a1, a2] = solve(r1, r2);
        let dr_theta1 = [g * (b4 * s1 + b5 * s12), g * b5 * s12];
        // ∂r/∂θ2 − (∂M/∂θ2) q̈.
        let dr_theta2 = [
            b3 * c2 * (2.0 * w1 * w2 + w2 * w2) + g * b5 * s12 + b3 * s2 * (2.0 * a1 + a2),
            -b3 * c2 * w1 * w1 + g * b5 * s12 + b3 * s2 * a1,
        ];
        let dr_rate1 = [2.0 * h * w2 - slope[0], -2.0 * h * w1];
        let dr_rate2 = [2.0 * h * (w1 + w2), -slope[1]];
        let mut a = Matrix4::zeros();
        a[(0, 2)] = 1.0;
        a[(1, 3)] = 1.0;
        for (j, dr) in [dr_theta1, dr_theta2, dr_rate1, dr_rate2].into_iter().enumerate() {
            let [da1, da2] = solve(dr[0], dr[1]);
            a[(2, j)] = da1;
            a[(3, j)] = da2;
        }
        let [db1, db2] = solve(1.0, 0.0);
        ([w1, w2, a1, a2], a, Vector4::new(0.0, 0.0, db1, db2))
    }

    /// The tangent linearisation of ẋ = f(x, τ1) at `x` and `tau1`: ∂f/∂x and
    /// ∂f/∂τ1, for x = [θ1, θ2, θ̇1, θ̇2]. Central differences of
    /// [`Self::derivative`] with a step far below the Coulomb smoothing rate, so that
    /// a Coulomb term appears with its slope at zero rate, coulomb_i/coulomb_velocity
    /// (its exact derivative there to within 1e-6 relative).
    pub fn jacobian(&self, x: &State, tau1: f64) -> (Matrix4<f64>, Vector4<f64>) {
        let step = 1e-4 * self.friction.coulomb_velocity.min(1.0);
        let mut a = Matrix4::zeros();
        for j in 0..4 {
            let (mut up, mut down) = (*x, *x);
            up[j] += step;
            down[j] -= step;
            let (fu, fd) = (self.derivative(&up, tau1, 0.0), self.derivative(&down, tau1, 0.0));
            for i in 0..4 {
                a[(i, j)] = (fu[i] - fd[i]) / (2.0 * step);
            }
        }
        // f is affine in τ1: a unit difference is exact.
        let (f1, f0) = (self.derivative(x, tau1 + 1.0, 0.0), self.derivative(x, tau1, 0.0));
        let b = Vector4::from_fn(|i, _| f1[i] - f0[i]);
        (a, b)
    }

    /// The tangent linearisation of link 1's motion with joint 2 locked at `x`'s
    /// θ2 (as a static friction larger than the torque on joint 2 holds it): the
    /// two links turn as one body, M11(θ2) θ̈1 = τ1 − G1(θ1, θ2) − τ_f,1(θ̇1).
    /// ∂f/∂x and ∂f/∂τ1 for x = [θ1, θ̇1], by central differences as in
    /// [`Self::jacobian`].
    pub fn locked_jacobian(&self, x: &State, tau1: f64) -> (Matrix2<f64>, Vector2<f64>) {
        let m11 = self.mass_matrix(x[1])[(0, 0)];
        let accel = |theta1: f64, rate1: f64| {
            let friction = self.friction.torque([rate1, 0.0])[0];
            (tau1 - self.gravity(theta1, x[1])[0] - friction) / m11
        };
        let step = 1e-4 * self.friction.coulomb_velocity.min(1.0);
        let d_theta = (accel(x[0] + step, x[2]) - accel(x[0] - step, x[2])) / (2.0 * step);
        let d_rate = (accel(x[0], x[2] + step) - accel(x[0], x[2] - step)) / (2.0 * step);
        (
            Matrix2::new(0.0, 1.0, d_theta, d_rate),
            Vector2::new(0.0, 1.0 / m11),
        )
    }

    /// A rest configuration of the Pendubot with link 2 upright: θ1 = π/2 + s,
    /// θ2 = −s, at rest, and the torque τ1 that holds it there (G1).
    pub fn upright_rest(&self, s: f64) -> (State, f64) {
        let x = [std::f64::consts::FRAC_PI_2 + s, -s, 0.0, 0.0];
        (x, self.gravity(x[0], x[1])[0])
    }

    /// Where joint-2 friction takes τ1's grip away (docs/FRICTION.md, "τ1 loses
    /// joint 2"): at a rest with link 2 upright and joint angle `theta2`, the
    /// unstable mode s0 = √(gβ5 / (β2 + β3 cos θ2)) (1/s) and the joint-2 viscous
    /// coefficient b0 = β3 cos θ2 · s0 (N·m·s/rad) at which the tangent of (1)
    /// cannot be stabilised by any feedback of τ1. At s0, link 2 falling on a still
    /// link 1 exerts no torque on joint 1 (its inertial torque (β2 + β3 cos θ2) θ̈2
    /// and its gravity torque gβ5 θ2 cancel); with the viscous b0 that fall is a
    /// free motion of the Pendubot, θ1 ≡ 0 and θ2 ∝ e^{s0 t}, and τ1 does not
    /// reach it. The model's own friction plays no part.
    pub fn uncontrollable_mode(&self, theta2: f64) -> (f64, f64) {
        let Betas { b2, b3, b5, .. } = self.betas;
        let c2 = theta2.cos();
        let s0 = (self.g * b5 / (b2 + b3 * c2)).sqrt();
        (s0, b3 * c2 * s0)
    }
}

#[cfg(test)]
mod tests {
    /// Central differences of `f` at `x` and `tau1` (step 1e-6), for the tests of
    /// the Jacobians by hand.
    fn differences(f: impl Fn(&State, f64) -> State, x: &State, tau1: f64) -> (Matrix4<f64>, Vector4<f64>) {
        let e = 1e-6;
        let mut a = Matrix4::zeros();
        for j in 0..4 {
            let (mut up, mut down) = (*x, *x);
            up[j] += e;
            down[j] -= e;
            let (fu, fd) = (f(&up, tau1), f(&down, tau1));
            for i in 0..4 {
                a[(i, j)] = (fu[i] - fd[i]) / (2.0 * e);
            }
        }
        let (fu, fd) = (f(x, tau1 + e), f(x, tau1 - e));
        (a, Vector4::from_fn(|i, _| (fu[i] - fd[i]) / (2.0 * e)))
    }

    /// Points away from every symmetry: tilted, turning, joint 2 sliding and creeping.
    const POINTS: [State; 4] = [
        [1.9, -0.4, 0.7, -1.3],
        [1.2, 0.9, -2.0, 0.004],
        [std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0],
        [2.3, -1.1, 3.0, 0.02],
    ];

    fn with_friction() -> Pendubot {
        Pendubot::new(
            &PhysicalParams::default(),
            Friction {
                viscous: [0.01, 0.003],
                coulomb: [0.02, 0.05],
                coulomb_velocity: 0.01,
            },
        )
    }

    #[test]
    fn the_jacobian_by_hand_is_the_derivatives() {
        for model in [
            Pendubot::new(&PhysicalParams::default(), Friction::default()),
            with_friction(),
        ] {
            for x in POINTS {
                let (f, a, b) = model.derivative_jacobian(&x, 0.7, -0.03);
                assert_eq!(f, model.derivative(&x, 0.7, -0.03), "ẋ at {x:?}");
                let (fa, fb) = differences(|x, u| model.derivative(x, u, -0.03), &x, 0.7);
                let scale = 1.0 + fa.amax();
                assert!((a - fa).amax() < 1e-6 * scale, "∂ẋ/∂x at {x:?}: {a} against {fa}");
                assert!((b - fb).amax() < 1e-6 * scale, "∂ẋ/∂τ1 at {x:?}");
            }
        }
    }

    /// The sum identities give (1) and its Jacobians to rounding, over every
    /// quadrant of θ1, θ2 and their sum, and the exact evaluation stays the default.
    #[test]
    fn the_sum_identities_give_the_model_to_rounding() {
        let exact = with_friction();
        assert_eq!(exact.trigonometry(), Trigonometry::Exact);
        let sums = exact.with_trigonometry(Trigonometry::SumIdentities);
        let mut worst = 0.0f64;
        for i in 0..40 {
            let t1 = -6.0 + 0.31 * f64::from(i);
            for j in 0..40 {
                let x = [t1, 4.0 - 0.23 * f64::from(j), 0.7, -0.013];
                let (f, a, b) = exact.derivative_jacobian(&x, 0.7, -0.03);
                let (fs, as_, bs) = sums.derivative_jacobian(&x, 0.7, -0.03);
                assert_eq!(fs, sums.derivative(&x, 0.7, -0.03), "ẋ at {x:?}");
                let apart = (0..4).map(|k| (f[k] - fs[k]).abs()).fold(0.0, f64::max);
                let scale = 1.0 + a.amax();
                worst = worst
                    .max(apart / scale)
                    .max((a - as_).amax() / scale)
                    .max((b - bs).amax() / scale);
            }
        }
        assert!(worst > 0.0, "the identities are a different evaluation");
        assert!(worst < 1e-13, "{worst}");
    }

    #[test]
    fn the_step_jacobian_is_the_steps_derivatives() {
        let model = with_friction();
        for x in POINTS {
            let step = |x: &State, u: f64| {
                let mut y = *x;
                rk4(&model, &mut y, u, 0.01, 1e-3, 2);
                y
            };
            let (a, b) = rk4_jacobian(&model, &x, 0.7, 0.01, 1e-3, 2);
            let (fa, fb) = differences(step, &x, 0.7);
            assert!((a - fa).amax() < 1e-7, "∂F/∂x at {x:?}: {a} against {fa}");
            assert!((b - fb).amax() < 1e-7, "∂F/∂τ1 at {x:?}");
        }
    }

    use super::*;

    use nalgebra::{DMatrix, SMatrix};

    fn with_viscous2(b: f64) -> Pendubot {
        let friction = Friction {
            viscous: [0.0, b],
            ..Friction::default()
        };
        Pendubot::new(&PhysicalParams::default(), friction)
    }

    /// σ_min / σ_max of [A − s I, B]: zero when s is an eigenvalue of A that B does
    /// not reach (the PBH test).
    fn pbh_residual(a: &Matrix4<f64>, b: &Vector4<f64>, s: f64) -> f64 {
        let m = SMatrix::<f64, 4, 5>::from_fn(|i, j| {
            if j < 4 {
                a[(i, j)] - if i == j { s } else { 0.0 }
            } else {
                b[i]
            }
        });
        let sv = DMatrix::from_iterator(4, 5, m.iter().copied()).singular_values();
        sv.min() / sv.max()
    }

    #[test]
    fn at_b0_the_tangent_has_a_mode_that_tau1_does_not_reach() {
        for s in [0.0, 0.3, std::f64::consts::PI / 5.0] {
            let (s0, b0) = with_viscous2(0.0).uncontrollable_mode(-s);
            let plant = with_viscous2(b0);
            let (x, tau) = plant.upright_rest(s);
            let (a, b) = plant.jacobian(&x, tau);
            assert!(pbh_residual(&a, &b, s0) < 1e-10, "s = {s}");
            // Off b0 the mode moves and τ1 reaches every unstable one.
            for other in [0.0, 0.5 * b0, 2.0 * b0] {
                let plant = with_viscous2(other);
                let (a, b) = plant.jacobian(&x, tau);
                assert!(pbh_residual(&a, &b, s0) > 1e-4, "s = {s}, b = {other}");
            }
        }
        // At upright: 3.749 1/s and 0.048 N·m·s/rad.
        let (s0, b0) = with_viscous2(0.0).uncontrollable_mode(0.0);
        assert!(
            (s0 - 3.7493).abs() < 1e-4 && (b0 - 0.04798).abs() < 1e-5,
            "{s0} {b0}"
        );
    }

    /// The nonlinear model (1): started on the mode at upright with the holding
    /// torque, link 2 leaves at e^{s0 t} and link 1 stays (to second order in the
    /// start); without the viscous b0 the same start moves link 1 too.
    #[test]
    fn at_b0_link_2_falls_without_moving_link_1() {
        let (s0, b0) = with_viscous2(0.0).uncontrollable_mode(0.0);
        let run = |b: f64| {
            let plant = with_viscous2(b);
            let (rest, tau) = plant.upright_rest(0.0);
            let eps = 1e-6;
            let mut x = [rest[0], eps, 0.0, s0 * eps];
            let h = 1e-4;
            for _ in 0..10_000 {
                let add =
                    |a: &State, d: &State, k: f64| -> State { std::array::from_fn(|i| a[i] + k * d[i]) };
                let k1 = plant.derivative(&x, tau, 0.0);
                let k2 = plant.derivative(&add(&x, &k1, h / 2.0), tau, 0.0);
                let k3 = plant.derivative(&add(&x, &k2, h / 2.0), tau, 0.0);
                let k4 = plant.derivative(&add(&x, &k3, h), tau, 0.0);
                x = std::array::from_fn(|i| x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
            }
            (x[0] - rest[0], x[1] / (eps * s0.exp()))
        };
        let (link1, growth) = run(b0);
        assert!((growth - 1.0).abs() < 1e-3, "θ2 / (ε e^(s0 t)) = {growth}");
        assert!(link1.abs() < 1e-9, "θ1 moved by {link1}");
        let (link1, _) = run(0.0);
        assert!(link1.abs() > 1e-6, "without friction θ1 moved by {link1} only");
    }
}
