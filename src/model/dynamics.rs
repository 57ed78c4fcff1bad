//! The Lagrangian dynamic model of the differential-drive robot, paper Eq. 2–8.
//!
//! Generalised coordinates in the paper's order (Eq. 4):
//! `q = [x, y, θ, φ_R, φ_L]`, where (x, y) is the **axle centre**, θ the heading and
//! φ_R, φ_L the wheel angles. (Everywhere else slipwatch writes wheels `[left, right]`;
//! the torque arguments of this module follow that convention and are reordered here.)
//!
//! The model is
//! `M(q) q̈ + V(q, q̇) q̇ = B τ − Λᵀ(q) λ` (Eq. 5, g(q) = 0 on a level floor)
//! with the three non-holonomic constraints `Λ(q) q̇ = 0` (Eq. 2, Eq. 3): no lateral slip
//! at the axle and pure rolling of each wheel. Differentiating the constraint,
//! `Λ q̈ + Λ̇ q̇ = 0`, gives the multipliers
//! `λ = (Λ M⁻¹ Λᵀ)⁻¹ (Λ M⁻¹ (B τ − V q̇) + Λ̇ q̇)` and so q̈.
//!
//! ## Derivation and where it differs from the paper
//!
//! Kinetic energy, with the centre of mass a distance d ahead of the axle,
//! `v_c = (ẋ − d θ̇ sin θ, ẏ + d θ̇ cos θ)`:
//! `T = ½ m (ẋ² + ẏ²) + m d θ̇ (−ẋ sin θ + ẏ cos θ) + ½ (I + m d²) θ̇² + ½ I_w (φ̇_R² + φ̇_L²)`.
//!
//! * **M (Eq. 6)** follows exactly, except that entry (3,3) is `I + m d²`: the scenario's
//!   `robot.inertia` is about the centre of mass, the paper's `I` is about the axle.
//! * **V (Eq. 7)**: Lagrange's equations give the velocity terms
//!   `V q̇ = [−m d θ̇² cos θ, −m d θ̇² sin θ, 0, 0, 0]ᵀ` (the θ equation has none), i.e. the
//!   non-zero entries sit in **column 3** (multiplying θ̇) and carry the factor **d**:
//!   `V₁₃ = −m d θ̇ cos θ`, `V₂₃ = −m d θ̇ sin θ`. The paper prints `−m θ̇ cos θ` and
//!   `−m θ̇ sin θ` in column 2 without d, which would give a velocity force even with the
//!   centre of mass on the axle; we use the derived form. With d = 0, V = 0.
//! * **B (Eq. 8)** is as printed: torque τ_R drives φ_R, τ_L drives φ_L.
//! * **Λ (Eq. 3)** is as printed (3 rows × 5 columns; the paper's λ lists 5 multipliers but
//!   only 3 constraints exist, so λ ∈ ℝ³). Row 2 is the right wheel:
//!   `ẋ cos θ + ẏ sin θ + L θ̇ − R φ̇_R = 0`, consistent with Eq. 1
//!   (right wheel at −L on the body y axis, ω = R/(2L)·(φ̇_R − φ̇_L)).
//! * Sign of λ: Eq. 5 writes `−Λᵀλ`; the λ above follows from that sign.
//!
//! Consequences used by the tests: under equal torques τ on both wheels from rest, the robot
//! drives straight with `a = (2τ/R) / (m + 2 I_w / R²)` (independent of d), and the kinetic
//! energy `½ q̇ᵀ M q̇` equals the work `∫ (τ_R φ̇_R + τ_L φ̇_L) dt` (the constraint forces do no
//! work because Λ q̇ = 0).
//!
//! Integration: classic RK4 on (q, q̇) followed by an M-orthogonal projection of q̇ onto
//! the constraint null space (the constraints are on velocities only, so no position
//! projection is needed); the drift it removes is O(h⁵) per step.

use crate::model::Pose;
use crate::scenario::RobotParams;
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// 5-vector in the paper's order `[x, y, θ, φ_R, φ_L]`.
pub type Vec5 = SVector<f64, 5>;
/// 5×5 matrix.
pub type Mat5 = SMatrix<f64, 5, 5>;
/// The constraint matrix Λ (3×5).
pub type Mat3x5 = SMatrix<f64, 3, 5>;

/// Physical parameters of the dynamic model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DynParams {
    /// m, kg.
    pub mass: f64,
    /// d, m: centre of mass ahead of the axle.
    pub com_offset: f64,
    /// I, kg m², about the centre of mass.
    pub inertia: f64,
    /// I_w, kg m², each wheel about its axle.
    pub wheel_inertia: f64,
    /// R, m.
    pub wheel_radius: f64,
    /// L, m.
    pub half_axle: f64,
}

impl DynParams {
    pub fn from_robot(r: &RobotParams) -> Self {
        Self {
            mass: r.mass,
            com_offset: r.com_offset,
            inertia: r.inertia,
            wheel_inertia: r.wheel_inertia,
            wheel_radius: r.wheel_radius,
            half_axle: r.half_axle,
        }
    }

    /// Straight-line acceleration under equal torques `tau` on both wheels:
    /// `(2τ/R) / (m + 2 I_w / R²)`.
    pub fn straight_acceleration(&self, tau: f64) -> f64 {
        let r = self.wheel_radius;
        (2.0 * tau / r) / (self.mass + 2.0 * self.wheel_inertia / (r * r))
    }
}

/// State of the dynamic model: q and q̇ in the paper's order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DynState {
    pub q: Vec5,
    pub qd: Vec5,
}

impl DynState {
    /// At rest at `pose`, wheel angles zero.
    pub fn at_rest(pose: Pose) -> Self {
        Self {
            q: Vec5::new(pose.x, pose.y, pose.theta, 0.0, 0.0),
            qd: Vec5::zeros(),
        }
    }

    /// Axle-centre pose (θ not wrapped).
    pub fn pose(&self) -> Pose {
        Pose::new(self.q[0], self.q[1], self.q[2])
    }

    /// Wheel spin rates `[left, right]`, rad/s.
    pub fn wheel_speeds(&self) -> [f64; 2] {
        [self.qd[4], self.qd[3]]
    }

    /// Wheel angles `[left, right]`, rad.
    pub fn wheel_angles(&self) -> [f64; 2] {
        [self.q[4], self.q[3]]
    }
}

/// The Lagrangian model, Eq. 5–8.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dynamics {
    pub p: DynParams,
}

impl Dynamics {
    pub fn new(p: DynParams) -> Self {
        Self { p }
    }

    /// M(q), Eq. 6 (entry (3,3) = I + m d², see the module docs).
    pub fn mass_matrix(&self, q: &Vec5) -> Mat5 {
        let p = &self.p;
        let (s, c) = libm::sincos(q[2]);
        let md = p.mass * p.com_offset;
        let mut m = Mat5::zeros();
        m[(0, 0)] = p.mass;
        m[(1, 1)] = p.mass;
        m[(0, 2)] = -md * s;
        m[(2, 0)] = -md * s;
        m[(1, 2)] = md * c;
        m[(2, 1)] = md * c;
        m[(2, 2)] = p.inertia + md * p.com_offset;
        m[(3, 3)] = p.wheel_inertia;
        m[(4, 4)] = p.wheel_inertia;
        m
    }

    /// V(q, q̇), Eq. 7 as derived (column 3, factor d; see the module docs).
    pub fn coriolis(&self, q: &Vec5, qd: &Vec5) -> Mat5 {
        let (s, c) = libm::sincos(q[2]);
        let md = self.p.mass * self.p.com_offset;
        let mut v = Mat5::zeros();
        v[(0, 2)] = -md * qd[2] * c;
        v[(1, 2)] = -md * qd[2] * s;
        v
    }

    /// B τ, Eq. 8, for torques `[left, right]`.
    pub fn input(&self, tau: [f64; 2]) -> Vec5 {
        Vec5::new(0.0, 0.0, 0.0, tau[1], tau[0])
    }

    /// Λ(q), Eq. 3.
    pub fn constraints(&self, q: &Vec5) -> Mat3x5 {
        let (s, c) = libm::sincos(q[2]);
        let (r, l) = (self.p.wheel_radius, self.p.half_axle);
        Mat3x5::from_row_slice(&[
            -s, c, 0.0, 0.0, 0.0, //
            c, s, l, -r, 0.0, //
            c, s, -l, 0.0, -r,
        ])
    }

    /// Λ̇(q, q̇).
    pub fn constraints_dot(&self, q: &Vec5, qd: &Vec5) -> Mat3x5 {
        let (s, c) = libm::sincos(q[2]);
        let w = qd[2];
        Mat3x5::from_row_slice(&[
            -c * w,
            -s * w,
            0.0,
            0.0,
            0.0,
            -s * w,
            c * w,
            0.0,
            0.0,
            0.0,
            -s * w,
            c * w,
            0.0,
            0.0,
            0.0,
        ])
    }

    /// The constraint residual Λ(q) q̇ (Eq. 2): zero on the constraint manifold.
    pub fn constraint_residual(&self, s: &DynState) -> Vector3<f64> {
        self.constraints(&s.q) * s.qd
    }

    /// M⁻¹ (block structure: 3×3 body block and the diagonal wheel block).
    fn mass_inverse(&self, q: &Vec5) -> Mat5 {
        let m = self.mass_matrix(q);
        let body: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into_owned();
        let inv = body
            .try_inverse()
            .expect("body mass matrix is positive definite for m > 0, I > 0");
        let mut out = Mat5::zeros();
        out.fixed_view_mut::<3, 3>(0, 0).copy_from(&inv);
        out[(3, 3)] = 1.0 / self.p.wheel_inertia;
        out[(4, 4)] = 1.0 / self.p.wheel_inertia;
        out
    }

    /// Lagrange multipliers λ = (Λ M⁻¹ Λᵀ)⁻¹ (Λ M⁻¹ (B τ − V q̇) + Λ̇ q̇).
    pub fn multipliers(&self, s: &DynState, tau: [f64; 2]) -> Vector3<f64> {
        self.solve(s, tau).1
    }

    /// q̈ from Eq. 5 with the constraint forces.
    pub fn acceleration(&self, s: &DynState, tau: [f64; 2]) -> Vec5 {
        self.solve(s, tau).0
    }

    fn solve(&self, s: &DynState, tau: [f64; 2]) -> (Vec5, Vector3<f64>) {
        let minv = self.mass_inverse(&s.q);
        let lam = self.constraints(&s.q);
        let lam_dot = self.constraints_dot(&s.q, &s.qd);
        let f = self.input(tau) - self.coriolis(&s.q, &s.qd) * s.qd;
        let a = lam * minv * lam.transpose();
        let rhs = lam * minv * f + lam_dot * s.qd;
        let l = a
            .try_inverse()
            .expect("Λ M⁻¹ Λᵀ is positive definite (Λ has full row rank)")
            * rhs;
        let qdd = minv * (f - lam.transpose() * l);
        (qdd, l)
    }

    /// Kinetic energy ½ q̇ᵀ M q̇.
    pub fn kinetic_energy(&self, s: &DynState) -> f64 {
        0.5 * (s.qd.transpose() * self.mass_matrix(&s.q) * s.qd)[(0, 0)]
    }

    /// Input power τ_R φ̇_R + τ_L φ̇_L.
    pub fn power(&self, s: &DynState, tau: [f64; 2]) -> f64 {
        tau[1] * s.qd[3] + tau[0] * s.qd[4]
    }

    /// M-orthogonal projection of q̇ onto {q̇ : Λ(q) q̇ = 0}.
    pub fn project(&self, s: &mut DynState) {
        let minv = self.mass_inverse(&s.q);
        let lam = self.constraints(&s.q);
        let a = lam * minv * lam.transpose();
        if let Some(ai) = a.try_inverse() {
            s.qd -= minv * lam.transpose() * (ai * (lam * s.qd));
        }
    }

    /// State with the wheel speeds `[left, right]` and the body velocity they imply (Eq. 1):
    /// a point on the constraint manifold.
    pub fn with_wheel_speeds(&self, pose: Pose, wheels: [f64; 2]) -> DynState {
        let dd = crate::model::DiffDrive::new(self.p.wheel_radius, self.p.half_axle);
        let v = dd.body_velocity(pose.theta, wheels);
        DynState {
            q: Vec5::new(pose.x, pose.y, pose.theta, 0.0, 0.0),
            qd: Vec5::new(v[0], v[1], v[2], wheels[1], wheels[0]),
        }
    }

    /// One RK4 step of length `h` under constant torques `[left, right]`, then the velocity
    /// projection. Returns the new state and the work the torques did during the step
    /// (integrated with the same RK4 weights).
    pub fn step_rk4(&self, s: &DynState, tau: [f64; 2], h: f64) -> (DynState, f64) {
        let deriv = |st: &DynState| -> (Vec5, Vec5, f64) {
            (st.qd, self.acceleration(st, tau), self.power(st, tau))
        };
        let add = |st: &DynState, k: &(Vec5, Vec5, f64), c: f64| DynState {
            q: st.q + k.0 * c,
            qd: st.qd + k.1 * c,
        };
        let k1 = deriv(s);
        let k2 = deriv(&add(s, &k1, 0.5 * h));
        let k3 = deriv(&add(s, &k2, 0.5 * h));
        let k4 = deriv(&add(s, &k3, h));
        let mut out = DynState {
            q: s.q + (k1.0 + k2.0 * 2.0 + k3.0 * 2.0 + k4.0) * (h / 6.0),
            qd: s.qd + (k1.1 + k2.1 * 2.0 + k3.1 * 2.0 + k4.1) * (h / 6.0),
        };
        let work = (k1.2 + 2.0 * k2.2 + 2.0 * k3.2 + k4.2) * (h / 6.0);
        self.project(&mut out);
        (out, work)
    }
}
