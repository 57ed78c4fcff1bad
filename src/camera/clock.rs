//! The camera in time: when its shutter fires, which frames are lost, and when each
//! frame reaches the robot (world side).
//!
//! The shutter runs at its own `camera.rate`, independent of the control period `dt`:
//! frame `n` (n ≥ 1) is due at `n / rate` and is exposed at the end of the control step in
//! which that time falls (a real camera's exposure is up to one step earlier than the
//! time stamped on it here: the physics is sampled once a step). At the default rate,
//! `1/dt`, every step exposes a frame. A frame is lost to the renderer's independent
//! `drop_rate` or to a burst of losses: a Gilbert–Elliott channel that enters a burst with
//! probability `burst_rate` at a frame and leaves it with probability `1 / burst_length`
//! at each later frame. A kept frame travels for `latency + U·latency_jitter` seconds
//! (U uniform on [0, 1)) and is delivered at the first step ending at or after its
//! arrival, tagged with the step and time it was taken; with jitter wider than the frame
//! period, frames arrive out of order.
//!
//! Draws come from the `camera-timing` stream, and only for a feature in use: the
//! default camera (every step, no delay, no bursts) draws nothing here, so its frames
//! are the ones it always rendered.

use crate::rng::Stream;
use crate::scenario::CameraParams;
use rand::RngExt;

/// A frame as the robot receives it.
#[derive(Clone, Debug)]
pub struct TimedFrame {
    /// The control step that exposed it, 1-based.
    pub taken_step: usize,
    /// The time it was taken, s (the end of `taken_step`).
    pub taken_t: f64,
    pub image: image::RgbImage,
}

/// The camera's shutter, loss channel and delivery queue.
pub struct CameraClock {
    dt: f64,
    /// Frames per second; `None`: one a control step.
    rate: Option<f64>,
    latency: f64,
    jitter: f64,
    burst_rate: f64,
    burst_exit: f64,
    in_burst: bool,
    /// Frames exposed so far.
    shots: u64,
    /// Frames lost (drop or burst).
    lost: usize,
    /// Frames on their way: (arrival time, frame).
    in_flight: Vec<(f64, TimedFrame)>,
    rng: Stream,
}

/// Slack on time comparisons, s (steps are `k·dt` in floating point).
const EPS_T: f64 = 1e-9;

impl CameraClock {
    pub fn new(c: &CameraParams, dt: f64, rng: Stream) -> CameraClock {
        CameraClock {
            dt,
            rate: c.rate,
            latency: c.latency,
            jitter: c.latency_jitter,
            burst_rate: c.burst_rate,
            burst_exit: 1.0 / c.burst_length.max(1.0),
            in_burst: false,
            shots: 0,
            lost: 0,
            in_flight: Vec::new(),
            rng,
        }
    }

    /// Whether step `k` (1-based) exposes a frame.
    pub fn shutter(&mut self, k: usize) -> bool {
        let due = match self.rate {
            None => k as u64,
            Some(r) => (k as f64 * self.dt * r + EPS_T).floor() as u64,
        };
        let fires = due > self.shots;
        self.shots = self.shots.max(due);
        fires
    }

    /// Whether the frame being exposed is lost to a burst (called once per exposure).
    pub fn burst_loss(&mut self) -> bool {
        if self.burst_rate <= 0.0 {
            return false;
        }
        let d: f64 = self.rng.random();
        self.in_burst = if self.in_burst {
            d >= self.burst_exit
        } else {
            d < self.burst_rate
        };
        self.in_burst
    }

    /// Count a lost frame.
    pub fn lose(&mut self) {
        self.lost += 1;
    }

    /// Send a kept frame on its way.
    pub fn send(&mut self, frame: TimedFrame) {
        let delay = if self.jitter > 0.0 {
            self.latency + self.jitter * self.rng.random::<f64>()
        } else {
            self.latency
        };
        self.in_flight.push((frame.taken_t + delay, frame));
    }

    /// The frames that have arrived by the end of the step ending at `t`, oldest exposure first.
    pub fn deliver(&mut self, t: f64) -> Vec<TimedFrame> {
        let mut out = Vec::new();
        let mut i = 0;
        while i < self.in_flight.len() {
            if self.in_flight[i].0 <= t + EPS_T {
                out.push(self.in_flight.swap_remove(i).1);
            } else {
                i += 1;
            }
        }
        out.sort_by_key(|f| f.taken_step);
        out
    }

    /// Frames lost so far (drops and bursts).
    pub fn lost(&self) -> usize {
        self.lost
    }

    /// The longest a frame can take to arrive, in control steps: the robot's fixed lag.
    pub fn max_delay_steps(c: &CameraParams, dt: f64) -> usize {
        (((c.latency + c.latency_jitter) / dt) - EPS_T)
            .ceil()
            .max(0.0) as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(rate: Option<f64>, latency: f64, jitter: f64) -> CameraParams {
        CameraParams {
            rate,
            latency,
            latency_jitter: jitter,
            ..CameraParams::default()
        }
    }

    #[test]
    fn the_shutter_runs_at_its_own_rate() {
        let mut c = CameraClock::new(
            &params(Some(3.0), 0.0, 0.0),
            0.1,
            crate::rng::stream(1, "t"),
        );
        let fired: Vec<usize> = (1..=20).filter(|&k| c.shutter(k)).collect();
        // 3 Hz at dt = 0.1: due at 0.333, 0.667, 1.0, … → steps 4, 7, 10, 14, 17, 20.
        assert_eq!(fired, vec![4, 7, 10, 14, 17, 20]);
        let mut every = CameraClock::new(&params(None, 0.0, 0.0), 0.1, crate::rng::stream(1, "t"));
        assert!((1..=50).all(|k| every.shutter(k)));
    }

    #[test]
    fn frames_arrive_after_their_latency_and_jitter_bounds_it() {
        let p = params(None, 0.25, 0.2);
        let dt = 0.1;
        let mut c = CameraClock::new(&p, dt, crate::rng::stream(3, "t"));
        let lag = CameraClock::max_delay_steps(&p, dt);
        assert_eq!(lag, 5);
        let mut seen = Vec::new();
        for k in 1..=200 {
            c.send(TimedFrame {
                taken_step: k,
                taken_t: k as f64 * dt,
                image: image::RgbImage::new(1, 1),
            });
            for f in c.deliver(k as f64 * dt) {
                let late = k - f.taken_step;
                assert!(
                    (3..=lag).contains(&late),
                    "frame {} came {late} steps late",
                    f.taken_step
                );
                seen.push(late);
            }
        }
        assert!(seen.contains(&3) && seen.contains(&lag), "{seen:?}");
    }

    #[test]
    fn bursts_lose_runs_of_frames_at_the_set_rate_and_length() {
        let p = CameraParams {
            burst_rate: 0.05,
            burst_length: 4.0,
            ..CameraParams::default()
        };
        let mut c = CameraClock::new(&p, 0.1, crate::rng::stream(5, "t"));
        let lost: Vec<bool> = (0..100_000).map(|_| c.burst_loss()).collect();
        let runs = lost.windows(2).filter(|w| !w[0] && w[1]).count();
        let frac = lost.iter().filter(|&&l| l).count() as f64 / lost.len() as f64;
        let mean_len = frac * lost.len() as f64 / runs as f64;
        assert!((mean_len - 4.0).abs() < 0.2, "mean burst {mean_len}");
        // Stationary loss of the two-state chain: p / (p + q) = 0.05 / 0.3.
        assert!((frac - 0.05 / 0.30).abs() < 0.01, "loss {frac}");
    }
}
