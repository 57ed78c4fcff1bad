//! Diagnosis: after (and while) the detector sees a fault, tell *what* failed — the floor or
//! the robot, which wheel, which kind — from every signal a real robot has at once: camera
//! poses z_t, encoder speeds, commanded wheel speeds a_t and motor effort (the wheel loop's
//! torque command; motor current on a real robot). Goes past the paper, where diagnosis is
//! out of scope. Never uses ground truth, and does not depend on `filter.input`.
//!
//! **Method: a Bayesian bank of hypotheses** scored by the predictive likelihood of the
//! camera poses and of per-step residual channels ([`signals`]). The camera is scored through
//! a pose track per kinematic model ([`track`]: an extended Kalman filter whose free wheel
//! contacts are states, so a slow departure accumulates over the frames); the axle's
//! acceleration bounds a both-wheel slide; and the wheel-loop torque residual (effort vs what
//! the encoder-measured motion needs under Newton–Euler, Eq. 5–8 in wheel coordinates) is
//! predicted *tightly* (with the calibrated σ) or left *diffuse* ([`score`]):
//!
//! | hypothesis | pose track (body vs encoders) | torque (effort vs load) | file |
//! |---|---|---|---|
//! | nominal | as the encoders say | grip load | [`nominal`] |
//! | slip_{left,right} | that contact free (κ-coupled to the other wheel) | free wheel (μ grid) / the load of driving the body alone | [`slip`] |
//! | slip_both | both contacts and v⊥ free, acceleration ≤ friction's | free wheels (μ grid) | [`slip`] |
//! | actuator_{left,right,both} | as the encoders say | g·effort = grip load (g grid) | [`actuator`] |
//! | encoder_{left,right} | that wheel at encoder / g | grip load at encoder / g (g grid) | [`encoder`] |
//! | external | everything free (a push moved the body) | unknown | [`external`] |
//! | external_wheels | as the encoders say, the tyres skidding a little under full torque (the wheels held the push) | an equal, steady extra load on both | [`external`] |
//!
//! **Onset.** A fault switches on at an unknown step τ (prior probability [`ONSET_PRIOR`] per
//! step); before it the robot is nominal. Each fault hypothesis h (and grid point) is scored
//! by its Bayes factor against *nominal* marginalised over τ, kept by the exact recursion
//! `a_t = logaddexp(a_{t−1}, ln ρ) + ℓ_h(t) − ℓ_nominal(t)` (Shiryaev–Roberts in log form: the
//! change-point posterior of a bank of alternatives). Unknown fault parameters (μ, gains) are
//! marginalised over uniform grids; the posterior is prior × evidence, normalised, with
//! nominal at Bayes factor 1.
//!
//! **After the alarm** ([`Diagnoser::alarm`]) the fault to diagnose is the one that raised
//! it, so two things change in the recursion. No new onsets: a fault starting after the
//! alarm cannot be its cause (without this, every hypothesis that fits a braking robot as
//! well as nominal gains ρ per step, and on weak evidence the verdict drifts to whichever
//! nests nominal best). And the fault may end: with probability [`FAULT_END`] per step the
//! robot is back to nominal, and the evidence gathered while the fault acted is kept
//! (`a_t = a_{t−1} + ln(1−q) + ℓ_h − ℓ_nom`, `e_t = logaddexp(e_{t−1}, a_{t−1} + ln q)`,
//! Bayes factor e^a + e^e; a push ends faster, [`external::END`]) — a push is over in a few tenths of a second, a slide ends when
//! the halt has stopped the robot, and a fault window may close while it stands. A push that
//! is over leaves the body where it put it: its "ended" branch is scored on a grip track
//! mixed from the push's own track as the push may end at each step (not on nominal's track,
//! which still carries the few mm the push moved the body, and which an encoder gain or a
//! free contact would then explain).
//!
//! **Two faults at once.** A floor slide under both wheels (a spill the robot reaches) may
//! come on top of a one-wheel slip or of the robot's own fault, before the alarm or after it:
//! for each such hypothesis h the bank also keeps `c_t = logaddexp(c_{t−1}, a_{t−1} + ln ρ) +
//! ℓ_slide(t) − ℓ_nominal(t)` per μ of the slide (`slide`), counted to h. The slide's step
//! evidence is the same on top of any fault, so what decides between them is the evidence
//! before it; against the slide alone it pays a second onset, ln ρ (as a one-wheel slip
//! spreading to both does: a cheaper spread, 0.1 a step, was tried and split every μ = 0
//! slip under both wheels between `slip_both` and a one-wheel slip spreading a step later). Without it a weak motor
//! or a one-wheel slip that began as a fast robot reached the spill was called `slip/both`:
//! the halt's braking on the spill is the strongest evidence the bank gets.
//!
//! **Settling** (the stopping rule): evidence is gathered for [`SETTLE_STEPS`] informative
//! steps after the alarm (the halt's braking with a slipping, weak or lying wheel is the
//! most telling manoeuvre), or until the robot stands still, whichever comes first; then the
//! diagnosis freezes. Standing still is the wheels held ([`STILL_WHEEL`]) with the camera
//! pose in place for [`STILL_CONFIRM`] steps (`Diagnoser::standstill`): nothing slides at
//! standstill, and the wheels' holding torque is static friction that no hypothesis models;
//! but a body still sliding past held wheels is the clearest slip there is, and is scored.
//! A verdict frozen by standstill counts as settled only when decisive ([`DECISIVE`]);
//! otherwise it stays a best guess for the supervisor (which then does not stop on it).
//! Steps at rest (wheels and body still, no effort) carry no information about any
//! hypothesis and are skipped.
//!
//! The wheel-loop residual of the nominal hypothesis is also handed to the detector
//! ([`DiagStep::loop_nis`]): a weak motor under an encoder-driven filter leaves the camera
//! consistent with the encoders, and only the effort shows it.

pub mod actuator;
pub mod encoder;
pub mod external;
pub mod nominal;
pub mod score;
pub mod signals;
pub mod slip;
pub mod track;

use crate::filter::Observation;
use crate::scenario::Scenario;
use serde::{Deserialize, Serialize};
use signals::{Channels, Extractor, Physics};
use std::collections::BTreeMap;
use track::{Model, Track, TrackStep};

/// Prior probability ρ that a fault starts at any given step.
pub const ONSET_PRIOR: f64 = 1e-3;
/// Steps of evidence gathered after the alarm before the diagnosis freezes (0.8 s at 0.1 s:
/// the halt's braking and the first coasting; short faults end soon after).
pub const SETTLE_STEPS: usize = 8;
/// Probability per step, after the alarm, that the fault has ended (the robot back to
/// nominal): 0.05, a mean of 2 s, about as long as a fault window lasts (1–4 s in the
/// sweeps; a push is shorter). Persistent faults pay ln 0.95 ≈ 0.05 nats per step for it,
/// an ended one ln 0.05 ≈ 3 nats once. (0.2, a mean of 0.5 s, took too much from
/// persistent faults: 5 of 261 encoder faults went to slip in a 1000-run sweep.)
pub const FAULT_END: f64 = 0.05;
/// Conditional posterior at which a verdict frozen by standstill counts as settled.
pub const DECISIVE: f64 = 0.9;
/// Below this conditional posterior the verdict is `unknown`.
pub const MIN_CONFIDENCE: f64 = 0.5;
/// Prior of the catch-all *external* hypothesis relative to each structured fault.
const EXTERNAL_PRIOR: f64 = 0.25;
/// Prior of both motors weak at once (a common cause: the supply, the driver board) relative
/// to one: as rare as a push. It competes with a push along the wheels, which loads both
/// motors alike; when only persistence tells them apart and the evidence does not, the
/// posterior splits and the verdict is `unknown`.
const BOTH_MOTORS_PRIOR: f64 = 0.25;

/// What failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DiagKind {
    Slip,
    Actuator,
    Encoder,
    External,
    Unknown,
}

impl DiagKind {
    pub fn as_str(self) -> &'static str {
        match self {
            DiagKind::Slip => "slip",
            DiagKind::Actuator => "actuator",
            DiagKind::Encoder => "encoder",
            DiagKind::External => "external",
            DiagKind::Unknown => "unknown",
        }
    }
    /// Caused by the environment (planning around the place helps).
    pub fn exogenous(self) -> bool {
        matches!(self, DiagKind::Slip | DiagKind::External)
    }
    /// As `summary.json` states it: `None` for `unknown`, which is neither.
    pub fn exogenous_or_unknown(self) -> Option<bool> {
        (self != DiagKind::Unknown).then(|| self.exogenous())
    }
}

/// Which wheel(s): the scenario's own wheel selector (one enum for faults and verdicts,
/// serialised the same: `left`, `right`, `both`).
pub use crate::scenario::WheelSel as WheelSide;

/// The bank's verdict (`detection.diagnosis` in summary.json).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Diagnosis {
    pub kind: DiagKind,
    pub wheel: Option<WheelSide>,
    /// Environment (slip, external) rather than the robot's hardware; `None` (null) for
    /// `unknown`, which is neither.
    pub exogenous: Option<bool>,
    /// Posterior of the diagnosed hypothesis given that there is a fault.
    pub confidence: f64,
    /// Posterior of every hypothesis (nominal included), keys as in the module table.
    pub posterior: BTreeMap<String, f64>,
}

impl Diagnosis {
    /// One line for view frames and text summaries: "diagnosis: " and [`Self::describe`].
    pub fn caption(&self) -> String {
        format!("diagnosis: {}", self.describe())
    }

    /// What failed, in words: kind, wheel, cause and confidence.
    pub fn describe(&self) -> String {
        let wheel = self.wheel.map_or(String::new(), |w| {
            format!(
                " ({} wheel{})",
                w.as_str(),
                if w == WheelSide::Both { "s" } else { "" }
            )
        });
        format!(
            "{}{}, {}, p = {:.2}",
            self.kind.as_str(),
            wheel,
            match self.exogenous {
                Some(true) => "exogenous (floor/environment)",
                Some(false) => "endogenous (robot hardware)",
                None => "cause unknown",
            },
            self.confidence
        )
    }
}

/// What the robot has at one step.
#[derive(Debug, Clone, Copy)]
pub struct DiagInput<'a> {
    /// This step's camera pose (from perception of the pixels), if any.
    pub camera: Option<&'a Observation>,
    /// Encoder readings [left, right], rad/s.
    pub encoders: [f64; 2],
    /// Commanded wheel speeds [left, right], rad/s (the paper's a_t). The current channels
    /// read the command through the effort (the loop's response to command − sensed speed)
    /// and do not use it directly; it is part of the input so a channel on it needs no new
    /// hook.
    pub commands: [f64; 2],
    /// Motor effort [left, right]: torque command / max torque (`SimStep::effort`).
    pub effort: [f64; 2],
}

/// What one [`Diagnoser::observe`] step gives the detector.
#[derive(Debug, Clone, Copy, Default)]
pub struct DiagStep {
    /// Nominal wheel-loop residual, χ²(2) under no fault (see [`nominal::loop_nis`]).
    pub loop_nis: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Member {
    Nominal,
    Slip([bool; 2]),
    /// A weak motor on wheel 0, 1, or (2) both at the same gain.
    Actuator(usize),
    Encoder(usize),
    /// A push or a collision: the body moved (`false`), or held by the wheels (`true`,
    /// along the wheels: only the motors feel it).
    External(bool),
}

impl Member {
    fn name(self) -> &'static str {
        match self {
            Member::Nominal => "nominal",
            Member::Slip([true, false]) => "slip_left",
            Member::Slip([false, true]) => "slip_right",
            Member::Slip(_) => "slip_both",
            Member::Actuator(0) => "actuator_left",
            Member::Actuator(1) => "actuator_right",
            Member::Actuator(_) => "actuator_both",
            Member::Encoder(0) => "encoder_left",
            Member::Encoder(_) => "encoder_right",
            Member::External(false) => "external",
            Member::External(true) => "external_wheels",
        }
    }
    fn grid(self) -> &'static [f64] {
        match self {
            Member::Nominal | Member::External(_) => &[1.0],
            Member::Slip(_) => slip::GRID,
            Member::Actuator(_) => actuator::GRID,
            Member::Encoder(_) => encoder::GRID,
        }
    }
    /// `load`: the push-load track's predictive density of this step ([`external::Load`]).
    fn loglik(self, c: &Channels, ph: &Physics, p: f64, kin: &TrackStep, load: f64) -> f64 {
        match self {
            Member::Nominal => nominal::loglik(c, ph, kin),
            Member::Slip(w) => slip::loglik(c, ph, w, p, kin),
            Member::Actuator(i) => actuator::loglik(c, ph, i, p, kin),
            Member::Encoder(i) => encoder::loglik(c, ph, i, p, kin),
            Member::External(false) => external::loglik(c, ph, kin),
            Member::External(true) => external::loglik_along_the_wheels(c, ph, kin, load),
        }
    }
    /// The kinematic model its pose track follows at grid point `p` ([`track`]).
    fn model(self, ph: &Physics, p: f64) -> Model {
        match self {
            Member::Nominal | Member::Actuator(_) => Model::NOMINAL,
            Member::External(true) => Model {
                skid: external::SKID_SPEED / ph.r,
                ..Model::NOMINAL
            },
            Member::Encoder(i) => {
                let mut gain = [1.0; 2];
                gain[i] = p;
                Model {
                    gain,
                    ..Model::NOMINAL
                }
            }
            Member::Slip(w) => Model {
                gain: [1.0; 2],
                free: [w[0], w[1], w[0] && w[1]],
                accel: ph.max_sliding_accel(p),
                skid: 0.0,
            },
            Member::External(false) => Model {
                gain: [1.0; 2],
                free: [true; 3],
                accel: ph.diffuse_kin * ph.r / ph.dt(),
                skid: 0.0,
            },
        }
    }
    /// Whether the bank holds it with a floor slide under both wheels coming on top (see
    /// [`Diagnoser`]'s `slide`): one-wheel slips and the robot's own faults.
    fn slides_on_top(self) -> bool {
        matches!(
            self,
            Member::Slip([true, false] | [false, true]) | Member::Actuator(_) | Member::Encoder(_)
        )
    }
    fn prior(self) -> f64 {
        match self {
            Member::External(_) => 0.5 * EXTERNAL_PRIOR,
            Member::Actuator(2) => BOTH_MOTORS_PRIOR,
            _ => 1.0,
        }
    }
    /// Probability per step after the alarm that the fault has ended.
    fn end_prob(self) -> f64 {
        match self {
            Member::External(_) => external::END,
            _ => FAULT_END,
        }
    }
    fn verdict(self) -> (DiagKind, Option<WheelSide>) {
        let side = |i: usize| {
            if i == 0 {
                WheelSide::Left
            } else {
                WheelSide::Right
            }
        };
        match self {
            Member::Nominal => (DiagKind::Unknown, None),
            Member::Slip([true, true]) => (DiagKind::Slip, Some(WheelSide::Both)),
            Member::Slip([l, _]) => (DiagKind::Slip, Some(side(if l { 0 } else { 1 }))),
            Member::Actuator(2) => (DiagKind::Actuator, Some(WheelSide::Both)),
            Member::Actuator(i) => (DiagKind::Actuator, Some(side(i))),
            Member::Encoder(i) => (DiagKind::Encoder, Some(side(i))),
            Member::External(_) => (DiagKind::External, None),
        }
    }
}

const MEMBERS: [Member; 11] = [
    Member::Nominal,
    Member::Slip([true, false]),
    Member::Slip([false, true]),
    Member::Slip([true, true]),
    Member::Actuator(0),
    Member::Actuator(1),
    Member::Actuator(2),
    Member::Encoder(0),
    Member::Encoder(1),
    Member::External(false),
    Member::External(true),
];

/// Index of `slip_both` in [`MEMBERS`]: the floor slide of the compound hypotheses.
const SLIDE: usize = 3;

/// Where the wheels were first held still after the alarm, and the steps since then that
/// the body stayed there.
#[derive(Debug, Clone, Copy)]
struct Hold {
    anchor: Option<Observation>,
    steps: usize,
}

/// Steps of held wheels with the body in place after which the halt is over (0.5 s at
/// 0.1 s: a body coasting at a few cm per step leaves a coarse camera's 3 σ within it).
pub const STILL_CONFIRM: usize = 5;

/// The hypothesis bank (see the module docs).
#[derive(Debug, Clone)]
pub struct Diagnoser {
    extractor: Extractor,
    /// Pose tracks ([`track`]); the first is nominal's, shared by the models it fits.
    tracks: Vec<Track>,
    /// The track of each member at each grid point.
    track_of: Vec<Vec<usize>>,
    /// The load of a push along the wheels.
    load: external::Load,
    /// Log Bayes factor against nominal per member per grid point (nominal: 0), of the
    /// fault still active.
    ll: Vec<Vec<f64>>,
    /// The same for the fault having ended after the alarm (the robot back to nominal).
    ended: Vec<Vec<f64>>,
    /// The same for the fault still active with a floor slide under both wheels come on
    /// top of it (per member, grid point and the slide's μ, [`slip::GRID`]; empty for the
    /// members without, [`Member::slides_on_top`]).
    slide: Vec<Vec<Vec<f64>>>,
    /// Per member, for a push: the pose track of the push being over (grip, from where the
    /// push left the body), mixed in after the alarm as the push may end at each step.
    after: Vec<Option<Track>>,
    /// Steps gathered since the alarm (`None`: no alarm yet).
    since_alarm: Option<usize>,
    /// The robot came to a standstill after the alarm.
    stopped: bool,
    /// The wheels are held still after the alarm (see [`Diagnoser::standstill`]).
    hold: Option<Hold>,
}

impl Diagnoser {
    pub fn new(s: &Scenario) -> Self {
        let fresh = |nominal: f64| -> Vec<Vec<f64>> {
            MEMBERS
                .iter()
                .enumerate()
                .map(|(i, m)| {
                    vec![if i == 0 { nominal } else { f64::NEG_INFINITY }; m.grid().len()]
                })
                .collect()
        };
        let ph = Physics::new(s);
        let mut tracks = vec![Track::new(Model::NOMINAL)];
        let track_of = MEMBERS
            .iter()
            .map(|m| {
                m.grid()
                    .iter()
                    .map(|&p| match m.model(&ph, p) {
                        Model::NOMINAL => 0,
                        model => {
                            tracks.push(Track::new(model));
                            tracks.len() - 1
                        }
                    })
                    .collect()
            })
            .collect();
        Self {
            extractor: Extractor::new(ph),
            tracks,
            track_of,
            load: external::Load::new(&ph),
            ll: fresh(0.0),
            ended: fresh(f64::NEG_INFINITY),
            slide: MEMBERS
                .iter()
                .map(|m| {
                    let n = if m.slides_on_top() {
                        slip::GRID.len()
                    } else {
                        0
                    };
                    vec![vec![f64::NEG_INFINITY; n]; m.grid().len()]
                })
                .collect(),
            after: MEMBERS
                .iter()
                .map(|m| matches!(m, Member::External(_)).then(|| Track::new(Model::NOMINAL)))
                .collect(),

            since_alarm: None,
            stopped: false,
            hold: None,
        }
    }

    /// Feed one step's signals.
    pub fn observe(&mut self, x: &DiagInput) -> DiagStep {
        let c = self.extractor.push(x.camera, x.encoders, x.effort);
        let ph = *self.extractor.physics();
        let out = DiagStep {
            loop_nis: nominal::loop_nis(&c, &ph),
        };
        if self.settled() || self.stopped {
            return out;
        }
        let (kin, after) = self.step_tracks(x);
        if at_rest(&c, x) {
            return out;
        }
        if self.since_alarm.is_some() && self.standstill(x) {
            // Wheels held and the body not provably moving: uninformative (the wheels'
            // holding torque is static friction, which no hypothesis models); after
            // STILL_CONFIRM such steps the halt is over.
            return out;
        }
        let nominal = nominal::loglik(&c, &ph, &kin[0]);
        let load = self.load.step(&c, &ph);
        let alarmed = self.since_alarm.is_some();
        let ln_rho = libm::log(ONSET_PRIOR);
        // The floor slide's step evidence per μ: the same whatever fault it comes on top of
        // (a weak motor on a wheel that slides needs little torque either way), so it
        // cannot decide between them; the evidence before the slide does.
        let slide_lr: Vec<f64> = slip::GRID
            .iter()
            .zip(&self.track_of[SLIDE])
            .map(|(&mu, &k)| slip::loglik(&c, &ph, [true; 2], mu, &kin[k]) - nominal)
            .collect();
        for (((((m, ll), ended), slide), tracks), after) in MEMBERS
            .iter()
            .zip(&mut self.ll)
            .zip(&mut self.ended)
            .zip(&mut self.slide)
            .zip(&self.track_of)
            .zip(&after)
            .skip(1)
        {
            // The fault over: nominal, or for a push nominal from where it left the body.
            let lr_end = after.map_or(0.0, |a| nominal::loglik(&c, &ph, &a) - nominal);
            let (ln_end, ln_stay) = (libm::log(m.end_prob()), libm::log(1.0 - m.end_prob()));
            for ((((v, e), s), &p), &k) in ll
                .iter_mut()
                .zip(ended.iter_mut())
                .zip(slide.iter_mut())
                .zip(m.grid())
                .zip(tracks)
            {
                let lr = m.loglik(&c, &ph, p, &kin[k], load) - nominal;
                if !s.is_empty() {
                    // A slide may start at any step, before the alarm or after it (it is
                    // not what raised it); from then on the floor scores the step.
                    let stay = if alarmed { ln_stay } else { 0.0 };
                    for (c, l) in s.iter_mut().zip(&slide_lr) {
                        *c = log_add(*c, *v + ln_rho) + l + stay;
                    }
                }
                if alarmed {
                    // No new onsets (a fault starting now cannot be what raised the alarm);
                    // the active fault may end, and the evidence it left is kept.
                    *e = log_add(*e, *v + ln_end) + lr_end;
                    *v += ln_stay + lr;
                } else {
                    *v = log_add(*v, ln_rho) + lr;
                }
            }
        }
        if let Some(n) = &mut self.since_alarm {
            *n += 1;
        }
        out
    }

    /// Mix each fault's track with nominal's as likely as the fault starting now is against
    /// its having been active (before the alarm: [`track`], interacting multiple models),
    /// then step every track on this step's camera pose and encoders.
    /// A push's track of being over ([`Diagnoser`]'s `after`) is mixed after the alarm from
    /// the push's own, as likely as its ending now is against its having ended before.
    fn step_tracks(&mut self, x: &DiagInput) -> (Vec<TrackStep>, Vec<Option<TrackStep>>) {
        let ph = *self.extractor.physics();
        if self.since_alarm.is_some() {
            for (i, m) in MEMBERS.iter().enumerate() {
                if let Some(after) = &mut self.after[i] {
                    let now = self.ll[i][0] + libm::log(m.end_prob());
                    let total = log_add(self.ended[i][0], now);
                    if total.is_finite() {
                        after.mix(
                            &self.tracks[self.track_of[i][0]],
                            &ph,
                            libm::exp(now - total),
                        );
                    }
                }
            }
        }
        if self.since_alarm.is_none() {
            let ln_rho = libm::log(ONSET_PRIOR);
            let (nominal, faults) = self.tracks.split_at_mut(1);
            let w_new = |a: f64| 1.0 / (1.0 + libm::exp(a - ln_rho));
            for ((m, ll), tracks) in MEMBERS.iter().zip(&self.ll).zip(&self.track_of).skip(1) {
                for (&a, &k) in ll.iter().zip(tracks) {
                    if k > 0 {
                        faults[k - 1].mix(&nominal[0], &ph, w_new(a));
                    }
                    if *m == Member::External(true) {
                        self.load.mix(&ph, w_new(a));
                    }
                }
            }
        }
        let kin = self
            .tracks
            .iter_mut()
            .map(|t| t.step(x.camera, x.encoders, x.effort, &ph))
            .collect();
        let after = self
            .after
            .iter_mut()
            .map(|a| {
                a.as_mut()
                    .map(|t| t.step(x.camera, x.encoders, x.effort, &ph))
            })
            .collect();
        (kin, after)
    }

    /// After the alarm, with the wheels held still: whether the step is to be skipped as
    /// standstill. The body may still coast — on a slippery floor the braked wheels stop
    /// within a step while the body slides on, the most telling thing a slip does — and one
    /// step's speed cannot tell coasting from rest on a coarse camera (its σ is a few rad/s).
    /// Displacement can: the camera pose is compared with the one where the wheels first
    /// held ([`Hold`]); beyond 3 σ of the two poses' noise the body moves, the step is
    /// scored, and the anchor moves on. [`STILL_CONFIRM`] steps within it end the halt.
    fn standstill(&mut self, x: &DiagInput) -> bool {
        let held = x.encoders.iter().all(|&e| e.abs() < STILL_WHEEL)
            && x.effort.iter().all(|&e| e.abs() < STILL_EFFORT);
        if !held {
            self.hold = None;
            return false;
        }
        let z = x.camera.copied();
        let hold = self.hold.get_or_insert(Hold {
            anchor: z,
            steps: 0,
        });
        let moved = match (hold.anchor, z) {
            (Some(a), Some(b)) => {
                let var = |o: &Observation| o.cov.map_or(0.0, |m| 0.5 * (m[0][0] + m[1][1]));
                let sd = signals::CAMERA_INFLATE * (var(&a) + var(&b)).sqrt();
                (b.pose.x - a.pose.x).hypot(b.pose.y - a.pose.y) > 3.0 * sd.max(1e-6)
            }
            _ => false,
        };
        if moved {
            *hold = Hold {
                anchor: z,
                steps: 0,
            };
            return false;
        }
        hold.anchor = hold.anchor.or(z);
        hold.steps += 1;
        if hold.steps >= STILL_CONFIRM {
            self.stopped = true;
        }
        true
    }

    /// The detector declared a fault: gather [`SETTLE_STEPS`] more steps, then freeze.
    pub fn alarm(&mut self) {
        self.since_alarm.get_or_insert(0);
    }

    /// Start over for the next fault (after a replan resumes driving): evidence and alarm are
    /// cleared; the previous step's signals are kept, so the channels stay continuous.
    pub fn reset(&mut self) {
        for (i, ll) in self.ll.iter_mut().enumerate() {
            ll.fill(if i == 0 { 0.0 } else { f64::NEG_INFINITY });
        }
        for e in &mut self.ended {
            e.fill(f64::NEG_INFINITY);
        }
        for s in self.slide.iter_mut().flatten() {
            s.fill(f64::NEG_INFINITY);
        }
        self.since_alarm = None;
        self.stopped = false;
        self.hold = None;
    }

    /// Whether the diagnosis is frozen.
    /// Settled: [`SETTLE_STEPS`] informative steps after the alarm, or the robot stood still
    /// with a decisive verdict ([`DECISIVE`]). Standing still with an undecided one freezes
    /// the evidence too (no more will come) but leaves it unsettled: it is a best guess, and
    /// the supervisor treats it as one.
    pub fn settled(&self) -> bool {
        self.since_alarm.is_some_and(|n| n >= SETTLE_STEPS)
            || (self.stopped && self.current().confidence >= DECISIVE)
    }

    /// Posterior over the bank, normalised (keys as in the module table).
    pub fn posterior(&self) -> Vec<(&'static str, f64)> {
        let lw: Vec<f64> = MEMBERS
            .iter()
            .zip(self.ll.iter().zip(&self.ended).zip(&self.slide))
            .enumerate()
            .map(|(i, (m, ((ll, ended), slide)))| {
                let both: Vec<f64> = if i == 0 {
                    ll.clone()
                } else {
                    ll.iter()
                        .zip(ended)
                        .zip(slide)
                        .map(|((&a, &b), s)| {
                            let ab = log_add(a, b);
                            if s.is_empty() {
                                ab
                            } else {
                                log_add(ab, score::log_mean_exp(s))
                            }
                        })
                        .collect()
                };
                libm::log(m.prior()) + score::log_mean_exp(&both)
            })
            .collect();
        let mx = lw.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let w: Vec<f64> = lw
            .iter()
            .map(|v| {
                if mx.is_finite() {
                    libm::exp(v - mx)
                } else {
                    1.0
                }
            })
            .collect();
        let total: f64 = w.iter().sum();
        MEMBERS
            .iter()
            .zip(w)
            .map(|(m, v)| (m.name(), v / total))
            .collect()
    }

    /// The current verdict: the most probable fault hypothesis given that there is a fault
    /// (the detector says so; its false-alarm rate is far below any posterior here), with its
    /// conditional posterior as confidence; `unknown` when no fault hypothesis reaches
    /// [`MIN_CONFIDENCE`] or the bank has no evidence for any fault at all.
    pub fn current(&self) -> Diagnosis {
        let post = self.posterior();
        let p_nominal = post[0].1;
        let (best, p) = MEMBERS[1..]
            .iter()
            .zip(&post[1..])
            .map(|(m, (_, p))| (*m, *p))
            .fold((Member::External(false), -1.0), |a, b| {
                if b.1 > a.1 { b } else { a }
            });
        let fault_mass = 1.0 - p_nominal;
        let confidence = if fault_mass > 1e-12 {
            (p / fault_mass).min(1.0)
        } else {
            0.0
        };
        let (kind, wheel) = if confidence < MIN_CONFIDENCE {
            (DiagKind::Unknown, None)
        } else {
            best.verdict()
        };
        Diagnosis {
            kind,
            wheel,
            exogenous: kind.exogenous_or_unknown(),
            confidence,
            posterior: post.into_iter().map(|(k, v)| (k.to_string(), v)).collect(),
        }
    }
}

/// Wheel speed below which a wheel counts as still after the alarm, rad/s (5 mm/s at the
/// default wheel radius; the braked wheels creep at a few hundredths).
pub const STILL_WHEEL: f64 = 0.1;
/// Effort below which a still wheel is only held, not driven against something (a stall
/// or a blocked robot is informative and not standstill).
const STILL_EFFORT: f64 = 0.1;

/// log(eᵃ + eᵇ).
fn log_add(a: f64, b: f64) -> f64 {
    let hi = a.max(b);
    if hi == f64::NEG_INFINITY {
        return hi;
    }
    hi + libm::log(libm::exp(a - hi) + libm::exp(b - hi))
}

/// Wheels still, no effort, and the body still within 3 σ of the camera: no hypothesis
/// predicts anything different.
fn at_rest(c: &Channels, x: &DiagInput) -> bool {
    x.encoders.iter().all(|&e| e.abs() < 0.05)
        && x.effort.iter().all(|&e| e.abs() < 0.01)
        && c.kin.is_none_or(|k| {
            (0..2).all(|i| k.body[i].abs() < 3.0 * k.sigma[i]) && k.lat.abs() < 3.0 * k.sigma_lat
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Pose;
    use crate::scenario::LoadedScenario;

    fn at(x: f64) -> Observation {
        let v = 0.004f64.powi(2);
        Observation {
            pose: Pose::new(x, 0.0, 0.0),
            cov: Some([[v, 0.0, 0.0], [0.0, v, 0.0], [0.0, 0.0, 1e-4]]),
        }
    }

    #[test]
    fn a_body_coasting_past_held_wheels_is_scored_and_rest_ends_the_halt() {
        let s = LoadedScenario::embedded_default().scenario;
        let mut d = Diagnoser::new(&s);
        fn held(z: &Observation) -> DiagInput<'_> {
            DiagInput {
                camera: Some(z),
                encoders: [0.01, -0.01],
                commands: [0.0; 2],
                effort: [-0.05, -0.05],
            }
        }
        // The step that raised the alarm: the wheels stopped, the body went on.
        d.observe(&held(&at(-0.03)));
        d.observe(&held(&at(0.0)));
        d.alarm();
        // Wheels held, the body sliding on at 3 cm per step (3 σ of two poses: 2.5 cm):
        // the first step anchors, every later one counts.
        let mut x = 0.0;
        for _ in 0..5 {
            x += 0.03;
            d.observe(&held(&at(x)));
        }
        assert_eq!(d.since_alarm, Some(4));
        assert!(!d.stopped);
        // Then it stops: STILL_CONFIRM steps in place end the halt, and nothing is scored.
        for _ in 0..STILL_CONFIRM {
            d.observe(&held(&at(x)));
        }
        assert!(d.stopped);
        assert_eq!(d.since_alarm, Some(4));
        // Sliding with locked wheels is a slip, not anything that grips.
        let post = d.posterior();
        let slip = post
            .iter()
            .find(|p| p.0 == "slip_both")
            .map_or(0.0, |p| p.1);
        assert!(slip > 0.5, "{post:?}");
    }
}
