//! The one-screen summary `slipwatch check` prints for a valid scenario.

use super::budget::{Budget, bytes, num};
use crate::scenario::{
    ConfigError, FaultKind, Incline, OnFault, TimeSpec, UnknownAs, WheelSel, ZoneShape,
};
use crate::world::friction::shape_name;
use std::fmt;
use std::path::PathBuf;

/// What a valid scenario contains, for people.
#[derive(Debug, Clone)]
pub struct Report {
    pub file: PathBuf,
    pub name: String,
    pub seed: u64,
    pub dt: f64,
    pub duration: f64,
    pub physics_hz: u32,
    pub map: MapSummary,
    pub floor_friction: f64,
    pub zones: Vec<ZoneSummary>,
    pub faults: Vec<FaultSummary>,
    pub robot_radius: f64,
    /// What the planner keeps free around the centre: `robot.radius + planner.clearance`.
    pub footprint: f64,
    pub start: PointSummary,
    pub goal: PointSummary,
    /// What one run costs (checked against the limits).
    pub budget: Budget,
    /// Problems that do not stop a run, each with file, key and line.
    pub warnings: Vec<ConfigError>,
    /// The detector that will run, with every parameter (defaults filled in).
    pub detector: String,
    /// `detector.on_fault` in force, and whether the file wrote it (or `halt`).
    pub policy: (OnFault, bool),
    /// Keys the file leaves out, per table, with the default each gets.
    pub defaults: Vec<(String, Vec<(String, String)>)>,
}

#[derive(Debug, Clone)]
pub struct MapSummary {
    /// The YAML (or inline image) the map came from, as shown in messages.
    pub source: PathBuf,
    pub width: usize,
    pub height: usize,
    pub resolution: f64,
    pub origin: [f64; 2],
    pub free: usize,
    pub occupied: usize,
    pub unknown: usize,
    pub unknown_as: UnknownAs,
}

impl MapSummary {
    pub fn cells(&self) -> usize {
        self.width * self.height
    }
    /// Fraction of cells that are free (map_server value 0…99).
    pub fn free_fraction(&self) -> f64 {
        self.free as f64 / self.cells().max(1) as f64
    }
}

#[derive(Debug, Clone)]
pub struct ZoneSummary {
    pub name: String,
    pub shape: ZoneShape,
    /// μ inside; for masks `[black, white]`.
    pub mu: [f64; 2],
    /// m² (masks: cells below the nominal μ).
    pub area: f64,
    pub active: Option<[f64; 2]>,
    pub incline: Option<Incline>,
    /// File and key where it was written.
    pub origin: String,
}

#[derive(Debug, Clone)]
pub struct FaultSummary {
    pub kind: FaultKind,
    pub wheel: WheelSel,
    pub start: TimeSpec,
    pub duration: TimeSpec,
    /// Kind-specific parameters, e.g. `μ 0.02`.
    pub params: String,
}

#[derive(Debug, Clone)]
pub struct PointSummary {
    pub x: f64,
    pub y: f64,
    pub theta: Option<f64>,
    /// Distance to the nearest blocked cell or map edge, m (capped at `clearance_cap`).
    pub clearance: f64,
    pub clearance_cap: f64,
}

fn time(t: TimeSpec) -> String {
    match t {
        TimeSpec::Fixed(v) => format!("{v} s"),
        TimeSpec::Random => "random".into(),
    }
}

impl fmt::Display for FaultSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let window = match (self.start, self.duration) {
            (TimeSpec::Fixed(a), TimeSpec::Fixed(d)) => format!("window [{a}, {}) s", a + d),
            (s, d) => format!("window random (start {}, duration {})", time(s), time(d)),
        };
        write!(
            f,
            "{:<8} wheel {:<5}  {window}",
            self.kind.as_str(),
            self.wheel.as_str()
        )?;
        if !self.params.is_empty() {
            write!(f, "  {}", self.params)?;
        }
        Ok(())
    }
}

impl fmt::Display for ZoneSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mu = if self.shape == ZoneShape::Mask {
            format!("μ {}…{} (black…white)", self.mu[0], self.mu[1])
        } else {
            format!("μ {}", self.mu[0])
        };
        let active = match self.active {
            None => "always".to_string(),
            Some([a, b]) => format!("active [{a}, {b}) s"),
        };
        write!(
            f,
            "{:<18} {:<7}  {mu}  {:.2} m²  {active}",
            format!("\"{}\"", self.name),
            shape_name(self.shape),
            self.area
        )?;
        if let Some(i) = self.incline {
            write!(f, "  incline {} rad toward {} rad", i.angle, i.direction)?;
        }
        write!(f, "  ({})", self.origin)
    }
}

impl PointSummary {
    /// "free" only when the planner can use the point too: a point clear of the body but
    /// not of `planner.clearance` is said to be so, matching the planner's refusal.
    fn free_text(&self, footprint: f64) -> String {
        if self.clearance >= footprint {
            format!("free, {}", self.clearance_text())
        } else {
            format!(
                "clear of the body but not of the planner's footprint: {} < {footprint:.3} m \
                 (robot.radius + planner.clearance)",
                self.clearance_text()
            )
        }
    }

    fn clearance_text(&self) -> String {
        if self.clearance >= self.clearance_cap {
            format!("clearance ≥ {:.2} m", self.clearance_cap)
        } else {
            format!("clearance {:.3} m", self.clearance)
        }
    }
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let m = &self.map;
        writeln!(f, "{}: ok, scenario \"{}\"", self.file.display(), self.name)?;
        writeln!(
            f,
            "  run     seed {}, dt {} s, duration {} s ({} steps), physics {} Hz",
            self.seed,
            num(self.dt),
            num(self.duration),
            num((self.duration / self.dt).round()),
            self.physics_hz
        )?;
        let b = &self.budget;
        writeln!(
            f,
            "  cost    {} substeps, {} particle updates, {} frame files, ~{} of memory",
            num(b.substeps),
            num(b.particle_steps),
            num(b.frames),
            bytes(b.memory_bytes)
        )?;
        writeln!(
            f,
            "  map     {} × {} cells of {} m ({:.2} × {:.2} m), origin ({}, {}), from {}",
            m.width,
            m.height,
            m.resolution,
            m.width as f64 * m.resolution,
            m.height as f64 * m.resolution,
            m.origin[0],
            m.origin[1],
            m.source.display()
        )?;
        let pct = |n: usize| 100.0 * n as f64 / m.cells().max(1) as f64;
        writeln!(
            f,
            "          free {:.1} %, occupied {:.1} %, unknown {:.1} % (unknown counts as {})",
            100.0 * m.free_fraction(),
            pct(m.occupied),
            pct(m.unknown),
            match m.unknown_as {
                UnknownAs::Occupied => "occupied",
                UnknownAs::Free => "free",
            }
        )?;
        writeln!(
            f,
            "  floor   μ {}, {} zone{}",
            self.floor_friction,
            self.zones.len(),
            if self.zones.len() == 1 { "" } else { "s" }
        )?;
        for z in &self.zones {
            writeln!(f, "          {z}")?;
        }
        writeln!(
            f,
            "  faults  {}",
            if self.faults.is_empty() {
                "none".to_string()
            } else {
                self.faults.len().to_string()
            }
        )?;
        for x in &self.faults {
            writeln!(f, "          {x}")?;
        }
        let s = &self.start;
        writeln!(
            f,
            "  start   ({}, {}, {}) {} (robot radius {} m)",
            s.x,
            s.y,
            s.theta.unwrap_or(0.0),
            s.free_text(self.footprint),
            self.robot_radius
        )?;
        let g = &self.goal;
        writeln!(
            f,
            "  goal    ({}, {}) {}",
            g.x,
            g.y,
            g.free_text(self.footprint)
        )?;
        writeln!(f, "  detect  {}", self.detector)?;
        let (policy, written) = self.policy;
        write!(
            f,
            "  policy  on_fault = \"{}\"{}: {}",
            policy.as_str(),
            if written { "" } else { " (default)" },
            match policy {
                OnFault::Halt => "stop for good at the first alarm (the paper)",
                OnFault::Replan =>
                    "brake, diagnose; plan around a slippery floor and drive on, stop for a hardware fault",
                OnFault::Continue => "record the alarm and drive on",
            }
        )?;
        if !self.defaults.is_empty() {
            write!(f, "\n  defaults (keys the file leaves out)")?;
        }
        for (table, keys) in &self.defaults {
            let keys: Vec<String> = keys.iter().map(|(k, v)| format!("{k} = {v}")).collect();
            write!(f, "\n          [{table}] {}", keys.join(", "))?;
        }
        Ok(())
    }
}
