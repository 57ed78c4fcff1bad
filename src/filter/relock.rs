//! When to re-seed the cloud from the camera (sensor resetting, Lenser & Veloso 2000;
//! see [`crate::filter`]).
//!
//! Two tests, both on what the robot has — the filter's innovations and its own
//! detector's verdict:
//! - **Steady** (always on): NIS > [`RELOCK_NIS`] on [`RELOCK_STEPS`] consecutive measured
//!   steps, and the innovation no longer changes beyond noise (the fault is over and only
//!   the cloud is off by a fixed offset).
//! - **Tracking** (after a declared fault, [`Relock::fault_declared`]): while a wheel is
//!   blocked by a wall or still sliding, or the cloud is off in heading so that its offset
//!   grows every step, the innovation keeps changing and the steady test never passes. So
//!   once the detector has declared the fault the filter leans on the camera: it re-seeds
//!   on every measured step of a disagreement beyond noise that has lasted
//!   [`RELOCK_STEPS`] steps, and keeps doing so while it persists. It is off until the
//!   detector has declared the fault, so the disagreement a fault causes — and the lag the
//!   paper's 2 m detector waits for — is never reset away before a detector has seen it.

use super::linalg::{self, Mat3};
use crate::model::wrap_angle;

/// NIS above which a step counts as a disagreement for re-locking: the χ²₃
/// upper quantile at 10⁻⁹.
pub const RELOCK_NIS: f64 = 44.841_275;
/// Consecutive measured steps of disagreement before a re-lock.
pub const RELOCK_STEPS: u32 = 3;
/// Bound on the one-step innovation increment statistic
/// (νₜ − νₜ₋₁)ᵀ(Sₜ + Sₜ₋₁)⁻¹(νₜ − νₜ₋₁) for a steady disagreement: the χ²₃ upper
/// quantile at 10⁻⁴.
pub const STEADY_INCREMENT: f64 = 21.107_513;
/// Bound on the same statistic over [`STEADY_STEPS`] measured steps
/// (νₜ − νₜ₋ₖ): the χ²₃ upper quantile at 10⁻², so an offset that grows by
/// less than the noise per step but steadily (a slip seen by a coarse camera)
/// does not count as steady.
pub const STEADY_WINDOW: f64 = 11.344_867;
/// Measured steps over which the disagreement must be steady before a re-lock.
pub const STEADY_STEPS: usize = 3;

/// What the re-lock test decided for a measured step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Reseed {
    No,
    /// A steady disagreement: the motion model is right again.
    Steady,
    /// A persisting disagreement after a declared fault.
    Track,
}

/// State of the re-lock tests.
#[derive(Clone, Debug)]
pub(super) struct Relock {
    pub enabled: bool,
    /// The detector has declared a fault: track the camera (see the module docs).
    pub fault_declared: bool,
    /// Consecutive measured steps with NIS > [`RELOCK_NIS`].
    bad: u32,
    /// ν and S of the last measured steps, newest last (at most [`STEADY_STEPS`] + 1).
    recent: Vec<([f64; 3], Mat3)>,
    pub count: usize,
}

impl Relock {
    pub fn new() -> Self {
        Relock {
            enabled: true,
            fault_declared: false,
            bad: 0,
            recent: Vec::with_capacity(STEADY_STEPS + 1),
            count: 0,
        }
    }

    /// Record a measured step's ν, S and NIS; what to do.
    pub fn observe(&mut self, nu: [f64; 3], s: Mat3, nis: Option<f64>) -> Reseed {
        let bad = nis.is_none_or(|v| v > RELOCK_NIS);
        self.bad = if bad { self.bad + 1 } else { 0 };
        if self.recent.len() > STEADY_STEPS {
            self.recent.remove(0);
        }
        // q = dᵀ(S + S')⁻¹d of the change since an earlier step.
        let change = |&(nu0, s0): &([f64; 3], Mat3)| {
            let d = [nu[0] - nu0[0], nu[1] - nu0[1], wrap_angle(nu[2] - nu0[2])];
            linalg::inverse_spd(&linalg::add(&s, &s0))
                .map_or(f64::INFINITY, |si| linalg::quad(&si, &d))
        };
        let steady = self.recent.len() == STEADY_STEPS
            && self
                .recent
                .last()
                .is_some_and(|p| change(p) < STEADY_INCREMENT)
            && change(&self.recent[0]) < STEADY_WINDOW;
        self.recent.push((nu, s));
        if !self.enabled || self.bad < RELOCK_STEPS {
            Reseed::No
        } else if self.fault_declared {
            Reseed::Track
        } else if steady {
            Reseed::Steady
        } else {
            Reseed::No
        }
    }

    /// A re-seed happened: a steady one starts afresh; while tracking, the disagreement
    /// counts on (the next step's NIS says whether it persists).
    pub fn reseeded(&mut self, how: Reseed) {
        if how == Reseed::Steady {
            self.reset();
        }
        self.count += 1;
    }

    /// The cloud was re-seeded or re-initialised: its old innovations no longer apply.
    pub fn reset(&mut self) {
        self.bad = 0;
        self.recent.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: Mat3 = [[5e-7, 0.0, 0.0], [0.0, 5e-7, 0.0], [0.0, 0.0, 8e-6]];

    #[test]
    fn steady_needs_an_unchanging_disagreement() {
        let mut rl = Relock::new();
        // An offset growing by 2 cm a step (a cloud off in heading): never steady.
        for i in 0..20 {
            let nu = [0.1 + 0.02 * i as f64, 0.0, 0.3];
            assert_eq!(rl.observe(nu, S, Some(1e5)), Reseed::No);
        }
        // A fixed offset: steady once the window holds it alone.
        let got: Vec<Reseed> = (0..4)
            .map(|_| rl.observe([0.5, 0.2, 0.3], S, Some(1e5)))
            .collect();
        assert_eq!(got[..3], [Reseed::No; 3], "{got:?}");
        assert_eq!(got[3], Reseed::Steady, "{got:?}");
        rl.reseeded(got[3]);
        assert_eq!(rl.count, 1);
    }

    #[test]
    fn tracking_reseeds_while_the_disagreement_persists() {
        let mut rl = Relock::new();
        rl.fault_declared = true;
        // Pinned: the model moves the cloud 5 cm a step, the camera sees no motion.
        let got: Vec<Reseed> = (0..6)
            .map(|_| {
                let r = rl.observe([-0.05, 0.0, 0.0], S, Some(5e3));
                if r != Reseed::No {
                    rl.reseeded(r);
                }
                r
            })
            .collect();
        assert_eq!(got[..2], [Reseed::No; 2]);
        assert!(got[2..].iter().all(|&r| r == Reseed::Track), "{got:?}");
        // Back within noise: nothing.
        assert_eq!(rl.observe([0.0; 3], S, Some(2.0)), Reseed::No);
        // Disabled: nothing.
        rl.enabled = false;
        for _ in 0..4 {
            assert_eq!(rl.observe([-0.05, 0.0, 0.0], S, Some(5e3)), Reseed::No);
        }
    }
}
