//! Fault injection: `[[fault]]` tables resolved to concrete time windows.
//!
//! A fault has a kind (slip, actuator, encoder — the paper's physical fault and its two
//! proprioceptive ones; push, an external force on the body), a wheel selection and a window `[start, end)`. `"random"` start and
//! duration are drawn from `rng::stream(seed, "faults")`, in file order, start before
//! duration: start uniform in `sweep.onset_range(duration)`, duration uniform in
//! `sweep.fault_duration`. Faults may overlap; their effects combine (see
//! [`slip_friction`], [`actuate`], [`sense`]).

use crate::rng;
use crate::scenario::{FaultKind, Scenario, TimeSpec, WheelSel};
use rand::RngExt;
use serde::Serialize;

/// A fault with its window fixed and every parameter filled in with its default.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ResolvedFault {
    pub kind: FaultKind,
    pub wheel: WheelSel,
    /// s.
    pub start: f64,
    /// s (exclusive).
    pub end: f64,
    /// slip: μ under the chosen wheels while active (default 0.02).
    pub friction: f64,
    /// actuator: torque multiplier (default 1).
    pub torque_gain: f64,
    /// actuator: added torque, N m (default 0).
    pub torque_bias: f64,
    /// encoder: reading multiplier (default 1).
    pub speed_gain: f64,
    /// encoder: added reading, rad/s (default 0).
    pub speed_bias: f64,
    /// encoder: reading frozen at its value when the fault starts (default false).
    pub stuck: bool,
    /// push: force magnitude on the centre of mass, N (default `DEFAULT_PUSH_FORCE`).
    pub force: f64,
    /// push: force direction in the robot's frame, rad (default π/2: to the left).
    pub direction: f64,
}

impl ResolvedFault {
    /// Whether the fault is active at time `t` (`start ≤ t < end`).
    pub fn active(&self, t: f64) -> bool {
        self.start <= t && t < self.end
    }

    /// Whether the fault is active at `t` on wheel `i` (0 = left, 1 = right).
    pub fn active_on(&self, t: f64, i: usize) -> bool {
        self.wheel.has(i) && self.active(t)
    }

    /// Whether the window `[start, end)` intersects `[t0, t1)`.
    pub fn overlaps(&self, t0: f64, t1: f64) -> bool {
        self.start < t1 && t0 < self.end
    }
}

fn uniform(r: &mut rng::Stream, range: [f64; 2]) -> f64 {
    let u: f64 = r.random();
    range[0] + u * (range[1] - range[0])
}

/// Resolve the scenario's `[[fault]]` tables (random times from `stream(seed, "faults")`).
pub fn resolve_faults(s: &Scenario) -> Vec<ResolvedFault> {
    let mut r = rng::stream(s.seed, "faults");
    let onset = s.sweep.onset_range(s.duration);
    s.faults
        .iter()
        .map(|f| {
            let start = match f.start {
                TimeSpec::Fixed(v) => v,
                TimeSpec::Random => uniform(&mut r, onset),
            };
            let duration = match f.duration {
                TimeSpec::Fixed(v) => v,
                TimeSpec::Random => uniform(&mut r, s.sweep.fault_duration),
            };
            ResolvedFault {
                kind: f.kind,
                wheel: f.wheel,
                start,
                end: start + duration.max(0.0),
                friction: f.friction.unwrap_or(0.02),
                torque_gain: f.torque_gain.unwrap_or(1.0),
                torque_bias: f.torque_bias.unwrap_or(0.0),
                speed_gain: f.speed_gain.unwrap_or(1.0),
                speed_bias: f.speed_bias.unwrap_or(0.0),
                stuck: f.stuck.unwrap_or(false),
                force: f.force.unwrap_or(crate::scenario::DEFAULT_PUSH_FORCE),
                direction: f.direction.unwrap_or(std::f64::consts::FRAC_PI_2),
            }
        })
        .collect()
}

/// μ under wheel `i` at `t`: the lowest friction of the active slip faults on that wheel
/// (an override of the floor), or `floor_mu` when none is active.
pub fn slip_friction(faults: &[ResolvedFault], i: usize, t: f64, floor_mu: f64) -> f64 {
    let mut mu: Option<f64> = None;
    for f in faults {
        if f.kind == FaultKind::Slip && f.active_on(t, i) {
            mu = Some(mu.map_or(f.friction, |m| m.min(f.friction)));
        }
    }
    mu.unwrap_or(floor_mu)
}

/// Motor torque actually delivered on wheel `i` at `t`: each active actuator fault maps
/// τ ↦ gain·τ + bias, in file order.
pub fn actuate(faults: &[ResolvedFault], i: usize, t: f64, tau: f64) -> f64 {
    faults
        .iter()
        .filter(|f| f.kind == FaultKind::Actuator && f.active_on(t, i))
        .fold(tau, |acc, f| f.torque_gain * acc + f.torque_bias)
}

/// The external force on the body at `t` (world frame, N) for heading `theta`: the sum of
/// the active pushes, each fixed in the robot's frame.
pub fn push_force(faults: &[ResolvedFault], t: f64, theta: f64) -> Option<[f64; 2]> {
    let mut f: Option<[f64; 2]> = None;
    for p in faults
        .iter()
        .filter(|p| p.kind == FaultKind::Push && p.active(t))
    {
        let (s, c) = libm::sincos(theta + p.direction);
        let acc = f.get_or_insert([0.0; 2]);
        acc[0] += p.force * c;
        acc[1] += p.force * s;
    }
    f
}

/// A sensed wheel speed under the encoder faults active on wheel `i` at `t`: each maps
/// x ↦ gain·x + bias in file order; if any active one is `stuck`, the reading is frozen at
/// `*hold`, which is set to `last` (the last reading before the stuck fault) when it starts.
pub fn sense(
    faults: &[ResolvedFault],
    i: usize,
    t: f64,
    x: f64,
    last: f64,
    hold: &mut Option<f64>,
) -> f64 {
    let mut y = x;
    let mut stuck = false;
    for f in faults {
        if f.kind == FaultKind::Encoder && f.active_on(t, i) {
            y = f.speed_gain * y + f.speed_bias;
            stuck |= f.stuck;
        }
    }
    if stuck {
        *hold.get_or_insert(last)
    } else {
        *hold = None;
        y
    }
}
