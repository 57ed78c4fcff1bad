//! A driven wheel: motor speed loop, tyre force and spin dynamics.
//!
//! The wheels are not rapier bodies; each is a force generator at ±L on the axle.
//!
//! * **Spin dynamics**: `I_w φ̈ = τ_motor + τ_roll − R F_long` (semi-implicit Euler, the
//!   same substep as rapier).
//! * **Motor**: a wheel-speed PI loop run every substep on the *sensed* speed (the encoder
//!   signal after any encoder fault, so a faulty encoder really changes how the wheel
//!   turns). The loop's feedback is the instantaneous spin rate, not the tick-quantised
//!   per-control-step reading the robot's software sees (a motor driver estimates speed
//!   from tick timing at a high rate; quantising a 2 ms window at 2048 ticks/rev would be
//!   ±1.5 rad/s of noise). Gains kp = 0.4 N m s/rad, ki = 8 N m/rad put the loaded loop
//!   (I_w + m R²/2 ≈ 0.012 kg m²) at ζ ≈ 0.65, ≈ 0.1 s rise. Torque clamped to ±`max_torque` with conditional-integration anti-windup; the torque
//!   fades linearly to zero between `max_wheel_speed` and 1.1·`max_wheel_speed` of the true
//!   spin (a motor's speed limit); actuator faults then map the torque.
//! * **Tyre**: the contact slip velocity `s = (R φ̇ − v_long, −v_lat)` gives the force
//!   `F = μN · tanh(|s⁺|/s₀) · ŝ` — smooth, stiff (slope μN/s₀ near zero) and saturating on
//!   the friction circle |F| ≤ μN. Because s₀ is small the explicit force would be unstable
//!   at a 2 ms step (the wheel's own inertia seen at the rim, I_w/R², is under 1 kg), so the
//!   force is evaluated *implicitly* at the end-of-substep slip `s⁺ = s_pred − h W F`, where
//!   s_pred is the slip the step would reach without this tyre's force and W the (diagonal,
//!   anisotropic) inverse mass seen at the contact; see [`tyre_force`]. The result is
//!   stable at any step (cross-coupling between the two wheels is left explicit; it is
//!   small longitudinally and at most doubles the lateral gain, still < 2).
//! * **Rolling resistance**: a drag torque `−C_rr N R tanh(φ̇ / 0.5)` on the wheel.

/// Wheel, motor and tyre parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelParams {
    /// R, m.
    pub radius: f64,
    /// I_w, kg m².
    pub inertia: f64,
    /// N m.
    pub max_torque: f64,
    /// rad/s.
    pub max_speed: f64,
    /// N = m g / 2, N.
    pub normal_force: f64,
    /// s₀, m/s: slip speed at which the tyre reaches tanh(1) ≈ 76 % of μN.
    pub slip_speed: f64,
    /// C_rr, dimensionless.
    pub rolling_resistance: f64,
    /// PI proportional gain, N m per rad/s.
    pub kp: f64,
    /// PI integral gain, N m per rad.
    pub ki: f64,
}

/// State of one wheel.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Wheel {
    /// φ, rad.
    pub angle: f64,
    /// φ̇, rad/s.
    pub speed: f64,
    /// PI integrator, N m.
    pub integral: f64,
    /// Motor torque applied in the last substep (after faults), N m.
    pub torque: f64,
    /// Tyre force of the last substep on the body, (longitudinal, lateral) in N.
    pub force: [f64; 2],
}

impl Wheel {
    /// PI torque for command `cmd` given the sensed speed `sensed`, before actuator faults.
    pub fn motor_torque(&mut self, p: &WheelParams, cmd: f64, sensed: f64, h: f64) -> f64 {
        let cmd = cmd.clamp(-p.max_speed, p.max_speed);
        let e = cmd - sensed;
        let raw = p.kp * e + self.integral + p.ki * e * h;
        let tau = raw.clamp(-p.max_torque, p.max_torque);
        // Conditional integration: integrate unless saturated and pushing further.
        if raw == tau || (raw > tau) != (e > 0.0) {
            self.integral = (self.integral + p.ki * e * h).clamp(-p.max_torque, p.max_torque);
        }
        speed_limit(p, tau, self.speed)
    }

    /// Advance the spin by `h` under motor torque `tau`, rolling-resistance torque `roll`
    /// ([`rolling_torque`] at the current spin) and the longitudinal tyre force `f_long`
    /// (both already computed for this substep).
    pub fn integrate(&mut self, p: &WheelParams, tau: f64, roll: f64, f_long: f64, h: f64) {
        let acc = (tau + roll - p.radius * f_long) / p.inertia;
        self.speed += h * acc;
        self.angle += h * self.speed;
        self.torque = tau;
    }
}

/// Motor torque after the speed limit: full up to `max_speed`, zero at 1.1·`max_speed`.
pub fn speed_limit(p: &WheelParams, tau: f64, speed: f64) -> f64 {
    if tau * speed <= 0.0 {
        return tau;
    }
    let over = (speed.abs() - p.max_speed) / (0.1 * p.max_speed);
    tau * (1.0 - over).clamp(0.0, 1.0)
}

/// Rolling-resistance torque on the wheel.
pub fn rolling_torque(p: &WheelParams, speed: f64) -> f64 {
    -p.rolling_resistance * p.normal_force * p.radius * libm::tanh(speed / 0.5)
}

/// Implicit smooth-friction tyre force, body frame (longitudinal, lateral), in N.
///
/// `slip_pred` is the slip (R φ̇ − v_long, −v_lat) the substep would end with without this
/// tyre's force, `inv_mass` = (w_long, w_lat) how fast a unit force changes each slip
/// component (1/kg), `mu_n` the friction-circle radius μN.
///
/// With the secant stiffness `K(a) = μN tanh(a/s₀)/a` the force is `F = K(a) s⁺` and the
/// end-of-substep slip `s⁺_j = s_pred_j / (1 + h w_j K(a))` per component (W is
/// anisotropic: the rim of a wheel is ~10× lighter than the chassis sideways), where
/// a = |s⁺| solves g(a) = |s⁺(K(a))| − a = 0 on [0, |s_pred|]. K falls with a, so |s⁺|
/// rises with it and the linear-regime slip |s⁺(K(0))| is a lower bound of the root: the
/// solve starts there (within (a/s₀)²/3 of the root below saturation) and takes
/// bracketed Newton steps, usually one or two, each costing one `tanh`.
pub fn tyre_force(slip_pred: [f64; 2], inv_mass: [f64; 2], mu_n: f64, s0: f64, h: f64) -> [f64; 2] {
    // Slip speeds are far from overflow, so √(x² + y²) (exact IEEE, cheaper than hypot).
    let norm = |v: [f64; 2]| (v[0] * v[0] + v[1] * v[1]).sqrt();
    let mag = norm(slip_pred);
    if mag <= 0.0 || mu_n <= 0.0 {
        return [0.0; 2];
    }
    let c = [h * inv_mass[0], h * inv_mass[1]];
    let end_slip = |k: f64| {
        [
            slip_pred[0] / (1.0 + c[0] * k),
            slip_pred[1] / (1.0 + c[1] * k),
        ]
    };
    // K(a) and dK/da.
    let stiffness = |a: f64| {
        let x = a / s0;
        let k0 = mu_n / s0;
        if x < 1e-4 {
            (k0 * (1.0 - x * x / 3.0), -k0 * 2.0 * x / (3.0 * s0))
        } else {
            let t = libm::tanh(x);
            let k = mu_n * t / a;
            (k, (k0 * (1.0 - t * t) - k) / a)
        }
    };
    // g(a), g'(a), and the stiffness and end slip at a.
    let eval = |a: f64| {
        let (k, dk) = stiffness(a);
        let e = end_slip(k);
        let n = norm(e);
        let dn_dk =
            -(c[0] * e[0] * e[0] / (1.0 + c[0] * k) + c[1] * e[1] * e[1] / (1.0 + c[1] * k)) / n;
        (n - a, dn_dk * dk - 1.0, k, e)
    };
    let (mut lo, mut hi) = (norm(end_slip(mu_n / s0)).min(mag), mag);
    let mut a = lo;
    for _ in 0..40 {
        let (g, dg, k, e) = eval(a);
        if g.abs() <= 1e-9 * mag {
            return [k * e[0], k * e[1]];
        }
        if g > 0.0 {
            lo = a;
        } else {
            hi = a;
        }
        if hi - lo <= 1e-12 * mag {
            break;
        }
        let next = a - g / dg;
        a = if next > lo && next < hi {
            next
        } else {
            0.5 * (lo + hi)
        };
    }
    let (_, _, k, e) = eval(a);
    [k * e[0], k * e[1]]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tyre_force_is_bounded_by_the_friction_circle_and_odd() {
        for s in [1e-4, 1e-2, 0.3, 5.0] {
            let f = tyre_force([s, -0.5 * s], [1.5, 0.125], 10.0, 0.01, 0.002);
            assert!(f[0].hypot(f[1]) <= 10.0 + 1e-12);
            let g = tyre_force([-s, 0.5 * s], [1.5, 0.125], 10.0, 0.01, 0.002);
            assert!((f[0] + g[0]).abs() < 1e-12 && (f[1] + g[1]).abs() < 1e-12);
        }
        // Implicit: the force never overshoots (end slip keeps its sign).
        let s = 0.05;
        let f = tyre_force([s, 0.0], [1.5, 0.125], 30.0, 0.01, 0.002);
        assert!(s - 0.002 * 1.5 * f[0] >= -1e-12);
    }

    /// The force solves the implicit equation: against a 200-step bisection of
    /// g(a) = |s⁺(K(a))| − a, from the linear regime to deep saturation.
    #[test]
    fn tyre_force_matches_a_bisection_of_the_implicit_equation() {
        let (w, mu_n, s0, h) = ([1.5, 0.125], 10.0, 0.01, 0.002);
        let end = |s: [f64; 2], a: f64| {
            let k = if a == 0.0 {
                mu_n / s0
            } else {
                mu_n * (a / s0).tanh() / a
            };
            (
                k,
                [s[0] / (1.0 + h * w[0] * k), s[1] / (1.0 + h * w[1] * k)],
            )
        };
        for m in [1e-7, 1e-5, 1e-3, 5e-3, 0.01, 0.03, 0.1, 1.0, 10.0] {
            for ang in [0.0f64, 0.4, 1.2, std::f64::consts::FRAC_PI_2, 2.5] {
                let s = [m * ang.cos(), m * ang.sin()];
                let (mut lo, mut hi) = (0.0, m);
                for _ in 0..200 {
                    let a = 0.5 * (lo + hi);
                    let e = end(s, a).1;
                    if e[0].hypot(e[1]) > a {
                        lo = a;
                    } else {
                        hi = a;
                    }
                }
                let (k, e) = end(s, 0.5 * (lo + hi));
                let f = tyre_force(s, w, mu_n, s0, h);
                let err = (f[0] - k * e[0]).hypot(f[1] - k * e[1]);
                assert!(
                    err <= 1e-7 * mu_n,
                    "slip {s:?}: {f:?} vs {:?}",
                    [k * e[0], k * e[1]]
                );
            }
        }
    }
}
