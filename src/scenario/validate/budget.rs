//! What a scenario costs to run, estimated before it runs, and the limits past
//! which validation refuses it.
//!
//! A scenario that parses can still be unrunnable: `duration = 1e9` asks the
//! step loop to reserve a trace of 10¹⁰ rows (an allocation abort), `1e300`
//! overflows the capacity, `physics_hz = 1e7` or `particles = 1e9` run for
//! hours without a word. The estimate multiplies out what the step loop does
//! — control steps `duration / dt`, physics substeps `duration · physics_hz`,
//! particle updates `particles · steps`, frames `steps / output.every` — and
//! the bytes it keeps (per step, per particle, per map cell, per roadmap
//! node). Every number is computed in f64, so absurd inputs compare instead of
//! overflowing. The limits are generous for real use (the shipped scenarios
//! are 3–4 orders of magnitude below each) and are listed in docs/FORMATS.md.

use crate::scenario::{FramesKind, Scenario};

/// Most control steps (`duration / dt`): 10⁵ s simulated at the paper's dt = 0.1 s.
pub const MAX_STEPS: f64 = 1e6;
/// Most physics substeps per second.
pub const MAX_PHYSICS_HZ: u32 = 100_000;
/// Most physics substeps per control step (`physics_hz · dt`).
pub const MAX_SUBSTEPS_PER_STEP: f64 = 10_000.0;
/// Most physics substeps in a run (`duration · physics_hz`), minutes of CPU.
pub const MAX_SUBSTEPS: f64 = 1e8;
/// Most particles.
pub const MAX_PARTICLES: usize = 1_000_000;
/// Most particle updates in a run (`particles · steps`), minutes of CPU.
pub const MAX_PARTICLE_STEPS: f64 = 1e10;
/// Most roadmap samples.
pub const MAX_SAMPLES: usize = 1_000_000;
/// Largest estimated resident memory of one run, bytes.
pub const MAX_MEMORY: f64 = 4.0 * (1u64 << 30) as f64;
/// Frame files past which `check` warns (not an error: `sweep` and `test` write none).
pub const WARN_FRAMES: f64 = 100_000.0;

/// Bytes kept per control step: trace row and truth record (~260 B), their CSV
/// text (~200 B) and the frame index line. Checked against the real structs in tests.
pub const STEP_BYTES: f64 = 512.0;
/// Bytes per particle: two buffers of 9 f64 (pose, sin/cos, weights, noise scratch).
pub const PARTICLE_BYTES: f64 = 160.0;
/// Bytes per map cell: the grid, the decoded image and the planner's clearance data.
pub const CELL_BYTES: f64 = 8.0;
/// Bytes per step of the detector's window (its ring of scores).
pub const WINDOW_BYTES: f64 = 16.0;
/// Bytes per roadmap node and neighbour (node, edge list, k-d tree).
pub const EDGE_BYTES: f64 = 48.0;

/// The estimate for one run.
#[derive(Debug, Clone, PartialEq)]
pub struct Budget {
    pub steps: f64,
    pub substeps_per_step: f64,
    pub substeps: f64,
    pub particles: usize,
    pub particle_steps: f64,
    /// Frame files written (camera and view counted apart).
    pub frames: f64,
    pub map_cells: f64,
    pub memory_bytes: f64,
}

impl Budget {
    /// Estimate a scenario on a map of `map_cells` cells (0 when the map is unknown).
    pub fn of(s: &Scenario, map_cells: f64) -> Budget {
        let steps = (s.duration / s.dt).round();
        let hz = s.physics_hz as f64;
        let particles = s.filter.particles;
        let kinds = match s.output.frames {
            FramesKind::None => 0.0,
            FramesKind::Camera | FramesKind::View => 1.0,
            FramesKind::Both => 2.0,
        };
        let mut b = Budget {
            steps,
            substeps_per_step: hz * s.dt,
            substeps: hz * s.duration,
            particles,
            particle_steps: particles as f64 * steps,
            frames: kinds * (steps / s.output.every.max(1) as f64).ceil(),
            map_cells,
            memory_bytes: 0.0,
        };
        b.memory_bytes = b.shares(s).iter().map(|(_, v)| v).sum();
        b
    }

    /// Estimated bytes by the key that drives them.
    fn shares(&self, s: &Scenario) -> [(&'static str, f64); 5] {
        let p = &s.planner;
        [
            (
                "detector.window",
                s.detector.window.unwrap_or(1) as f64 * WINDOW_BYTES,
            ),
            ("duration", self.steps * STEP_BYTES),
            ("filter.particles", self.particles as f64 * PARTICLE_BYTES),
            ("map", self.map_cells * CELL_BYTES),
            (
                "planner.neighbors",
                p.samples as f64 * (p.neighbors as f64 + 1.0) * EDGE_BYTES,
            ),
        ]
    }

    /// Problems as (key, message); empty when the run fits every limit.
    /// Only meaningful for finite, positive `dt` and `duration` (checked first).
    pub fn problems(&self, s: &Scenario) -> Vec<(&'static str, String)> {
        let mut out = Vec::new();
        if self.steps > MAX_STEPS {
            out.push((
                "duration",
                format!(
                    "gives {} control steps (duration / dt = {} / {}), over the limit of {}",
                    num(self.steps),
                    num(s.duration),
                    num(s.dt),
                    num(MAX_STEPS)
                ),
            ));
        }
        if s.physics_hz > MAX_PHYSICS_HZ {
            out.push((
                "physics_hz",
                format!(
                    "{} substeps per second is over the limit of {MAX_PHYSICS_HZ}",
                    s.physics_hz
                ),
            ));
        }
        let hz_ok = s.physics_hz <= MAX_PHYSICS_HZ;
        if hz_ok && self.substeps_per_step > MAX_SUBSTEPS_PER_STEP {
            out.push((
                "dt",
                format!(
                    "gives {} physics substeps per control step (physics_hz × dt), over the limit of {}",
                    num(self.substeps_per_step),
                    num(MAX_SUBSTEPS_PER_STEP)
                ),
            ));
        }
        // Products of two keys are reported only when neither factor is itself over.
        if hz_ok && self.steps <= MAX_STEPS && self.substeps > MAX_SUBSTEPS {
            out.push((
                "physics_hz",
                format!(
                    "gives {} physics substeps in the run (duration × physics_hz), over the limit of {}",
                    num(self.substeps),
                    num(MAX_SUBSTEPS)
                ),
            ));
        }
        if self.particles > MAX_PARTICLES {
            out.push((
                "filter.particles",
                format!(
                    "{} particles is over the limit of {}",
                    num(self.particles as f64),
                    num(MAX_PARTICLES as f64)
                ),
            ));
        } else if self.particle_steps > MAX_PARTICLE_STEPS && self.steps <= MAX_STEPS {
            out.push((
                "filter.particles",
                format!(
                    "gives {} particle updates (particles × steps), over the limit of {}",
                    num(self.particle_steps),
                    num(MAX_PARTICLE_STEPS)
                ),
            ));
        }
        // A window longer than any run (`detector.window = 1e11`) only allocates.
        if let Some(w) = s.detector.window
            && w as f64 > MAX_STEPS
        {
            out.push((
                "detector.window",
                format!(
                    "{} steps is over the limit of {} (the most control steps of a run)",
                    num(w as f64),
                    num(MAX_STEPS)
                ),
            ));
        }
        if s.planner.samples > MAX_SAMPLES {
            out.push((
                "planner.samples",
                format!(
                    "{} roadmap samples is over the limit of {}",
                    num(s.planner.samples as f64),
                    num(MAX_SAMPLES as f64)
                ),
            ));
        }
        if out.is_empty() && self.memory_bytes > MAX_MEMORY {
            // Name the key of the largest share.
            let key = self
                .shares(s)
                .into_iter()
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .map_or("duration", |(k, _)| k);
            out.push((
                key,
                format!(
                    "the run would need about {} of memory (steps, particles, map, roadmap), over the limit of {}",
                    bytes(self.memory_bytes),
                    bytes(MAX_MEMORY)
                ),
            ));
        }
        out
    }
}

/// A number for a message: plain when short, scientific when huge or tiny
/// (`1e300`, not three hundred digits).
pub fn num(v: f64) -> String {
    let a = v.abs();
    if v.is_finite() && a != 0.0 && !(1e-4..1e9).contains(&a) {
        format!("{v:e}")
    } else if v.is_finite() && a != 0.0 {
        // 12 significant digits: a product such as 12 × 0.05 reads 0.6, not
        // 0.6000000000000001, while any value a user typed keeps its digits.
        let decimals = (11 - a.log10().floor() as i32).max(0) as usize;
        let text = format!("{v:.decimals$}");
        let text = if text.contains('.') {
            text.trim_end_matches('0').trim_end_matches('.')
        } else {
            &text
        };
        text.to_string()
    } else {
        format!("{v}")
    }
}

/// Bytes for people: `12.3 MB`.
pub fn bytes(b: f64) -> String {
    const UNITS: [&str; 5] = ["B", "kB", "MB", "GB", "TB"];
    let mut v = b;
    let mut u = 0;
    while v >= 1000.0 && u < UNITS.len() - 1 {
        v /= 1000.0;
        u += 1;
    }
    if u == UNITS.len() - 1 && v >= 1000.0 {
        return format!("{} B", num(b));
    }
    format!("{v:.1} {}", UNITS[u])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::LoadedScenario;

    #[test]
    fn per_step_bytes_cover_the_real_records() {
        let kept = std::mem::size_of::<crate::run::trace::TraceRow>()
            + std::mem::size_of::<crate::run::timing::TruthStep>();
        assert!(kept as f64 + 200.0 <= STEP_BYTES, "{kept} B per step");
    }

    #[test]
    fn default_scenario_is_far_below_every_limit() {
        let s = LoadedScenario::embedded_default().scenario;
        let b = Budget::of(&s, 400.0 * 240.0);
        assert_eq!(b.steps, (s.duration / s.dt).round());
        assert_eq!(b.substeps, s.duration * s.physics_hz as f64);
        assert!(b.problems(&s).is_empty());
        assert!(b.memory_bytes < 1e8, "{}", bytes(b.memory_bytes));
    }

    #[test]
    fn absurd_sizes_are_refused_by_key() {
        let base = LoadedScenario::embedded_default().scenario;
        let keys = |f: &dyn Fn(&mut Scenario)| {
            let mut s = base.clone();
            f(&mut s);
            Budget::of(&s, 0.0)
                .problems(&s)
                .into_iter()
                .map(|(k, _)| k)
                .collect::<Vec<_>>()
        };
        assert_eq!(keys(&|s| s.duration = 1e9), ["duration"]);
        assert_eq!(keys(&|s| s.duration = 1e300), ["duration"]);
        assert_eq!(
            keys(&|s| s.filter.particles = 1_000_000_000),
            ["filter.particles"]
        );
        assert_eq!(keys(&|s| s.physics_hz = 10_000_000), ["physics_hz"]);
        assert!(keys(&|s| s.physics_hz = 100_000).is_empty()); // 6e6 substeps: fine
        let long_fine = |s: &mut Scenario| {
            s.physics_hz = 100_000;
            s.duration = 5000.0;
        };
        assert_eq!(keys(&long_fine), ["physics_hz"]); // 5e8 substeps
        assert_eq!(keys(&|s| s.dt = 1e20), ["dt"]);
        assert_eq!(
            keys(&|s| s.detector.window = Some(100_000_000_000)),
            ["detector.window"]
        );
        assert!(keys(&|s| s.detector.window = Some(1000)).is_empty());
        assert_eq!(
            keys(&|s| s.planner.neighbors = 1 << 20),
            ["planner.neighbors"]
        );
        assert_eq!(
            keys(&|s| s.planner.samples = usize::MAX),
            ["planner.samples"]
        );
    }

    #[test]
    fn numbers_in_messages_stay_short() {
        assert_eq!(num(12.0 * 0.05), "0.6");
        assert_eq!(num(0.1000001), "0.1000001");
        assert_eq!(num(-2.5), "-2.5");
        assert_eq!(num(500.0), "500");
        assert_eq!(num(0.0), "0");
        assert_eq!(num(1e300), "1e300");
        assert_eq!(num(0.25), "0.25");
        assert_eq!(num(600.0), "600");
        assert_eq!(num(-2.5e-7), "-2.5e-7");
        assert_eq!(num(f64::NAN), "NaN");
        assert_eq!(bytes(12_345_678.0), "12.3 MB");
        assert!(bytes(1e300).contains("1e300"));
    }
}
