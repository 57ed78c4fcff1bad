//! Validation of scenarios: everything a run needs, checked up front.
//!
//! [`validate`] goes through a parsed scenario, its map (YAML and image) and
//! its slip zones (inline and zone files), and collects **every** problem it
//! can find rather than stopping at the first, each naming the file, the key
//! and its line. A scenario that passes yields the built [`World`] and a
//! [`Report`] (the summary `slipwatch check` prints). Schema-level errors
//! (TOML syntax, unknown keys, wrong types) come from the parser, one per
//! file, with line and column. Nothing here panics on bad input.
//!
//! Besides shapes and ranges, validation estimates what the run will cost
//! ([`Budget`]: steps, substeps, particles, memory) and refuses what cannot
//! run; `run`, `sweep` and `test` call [`validate`] too, so the limits hold for
//! every command. Problems that do not stop a run (ignored map YAML keys, a
//! yaw of float noise, very many frames) are collected as warnings in the
//! [`Report`].

mod budget;
mod map_file;
mod polygon;
mod report;

pub use budget::{Budget, CELL_BYTES, MAX_MEMORY, bytes, num};
pub use report::{FaultSummary, MapSummary, PointSummary, Report, ZoneSummary};

use crate::scenario::{
    ConfigError, FaultKind, FaultSpec, LoadedScenario, MAX_TEXT_BYTES, MapSpec, Source, TimeSpec,
    ZoneFile, ZoneShape, ZoneSpec, parse_toml,
};
use crate::world::friction::{bbox_of, polygon_area, shape_name};
use crate::world::grid::{Cell, OccupancyGrid};
use crate::world::{World, map};
use std::path::{Path, PathBuf};

/// Load a scenario file; the argument `default` (when no such file exists)
/// means the embedded default scenario.
pub fn load(path: &Path) -> Result<LoadedScenario, Vec<ConfigError>> {
    if path == Path::new("default") && !path.exists() {
        return Ok(LoadedScenario::embedded_default());
    }
    LoadedScenario::from_path(path).map_err(|e| vec![e])
}

/// Print errors the way every command does: `error: <file>:<line>: key `x`: message`.
pub fn print_errors(errors: &[ConfigError]) {
    for e in errors {
        eprintln!("error: {e}");
    }
}

/// Print warnings the same way: `warning: <file>:<line>: key `x`: message`.
pub fn print_warnings(warnings: &[ConfigError]) {
    for w in warnings {
        eprintln!("warning: {w}");
    }
}

/// Longest scenario `name`, characters (it names the output folder `out/<name>-sweep/`).
pub const MAX_NAME_CHARS: usize = 100;
/// Longest scenario `name`, bytes of UTF-8 (file names are limited to 255 bytes).
pub const MAX_NAME_BYTES: usize = 200;

/// `slipwatch check`: validate each file, print its summary or its errors;
/// returns the process exit code (1 if any file fails).
pub fn check_command(paths: &[PathBuf]) -> u8 {
    let mut code = 0;
    for (k, path) in paths.iter().enumerate() {
        if k > 0 {
            println!();
        }
        let result = match map_file::kind(path) {
            map_file::Kind::MapYaml => map_file::check_map_yaml(path),
            map_file::Kind::Image(what) => Err(vec![ConfigError::new(
                path,
                None,
                format!(
                    "is {what}, not a scenario; `check` takes scenario or slip-zone TOML files \
                     and map_server YAMLs (give the YAML that names this image)"
                ),
            )]),
            map_file::Kind::Toml if is_zone_file(path) => check_zone_file(path),
            map_file::Kind::Toml => load(path).and_then(|ls| {
                let (world, mut report) = validate(&ls)?;
                // Every grid point is a scenario of its own: validate each, as `sweep` will.
                if !ls.scenario.sweep.grid.is_empty() {
                    crate::sweep::grid::points(&ls, &world)?;
                }
                report.warnings.extend(traction_warning(&ls));
                report.warnings.extend(route_warning(&ls, &world));
                print_warnings(&report.warnings);
                Ok(report.to_string())
            }),
        };
        match result {
            Ok(report) => println!("{report}"),
            Err(errors) => {
                print_errors(&errors);
                eprintln!(
                    "{}: {} error{}",
                    path.display(),
                    errors.len(),
                    if errors.len() == 1 { "" } else { "s" }
                );
                code = 1;
            }
        }
    }
    code
}

/// `check` warns when the floor itself cannot give the robot the acceleration its task
/// asks for: it then slips wherever it drives, yet the fault-onset rule measures slips
/// against this floor (a zone is slippery when its μ is below it), so nothing is a fault
/// and any alarm scores as a false alarm.
fn traction_warning(ls: &LoadedScenario) -> Option<ConfigError> {
    let s = &ls.scenario;
    let grip = s.floor.friction * crate::sim::G;
    (grip < s.task.max_accel).then(|| {
        ls.error(
            "floor.friction",
            format!(
                "{} gives at most {:.3} m/s² of traction, less than task.max_accel = {} m/s²: \
                 the robot slips wherever it drives, and since slips are measured against this \
                 floor an alarm counts as a false alarm; model ice as a zone on a gripping floor",
                num(s.floor.friction),
                grip,
                num(s.task.max_accel)
            ),
        )
    })
}

/// `check` plans the route (as `run` will) and warns when planning fails or when
/// `duration` ends the run before the timed route reaches the goal.
fn route_warning(ls: &LoadedScenario, world: &World) -> Option<ConfigError> {
    let s = &ls.scenario;
    let plan = match crate::plan::plan(s, world) {
        Ok(p) => p,
        Err(e) => {
            // Name the key the failure is about (the planner's message starts with it).
            let text = e.to_string();
            let key = ["task.start", "task.goal"]
                .into_iter()
                .find(|k| text.starts_with(k))
                .unwrap_or("planner");
            return Some(ls.error(key, format!("`run` would fail: {text}")));
        }
    };
    let drive = crate::plan::trajectory::Trajectory::new(&plan.path, s).duration();
    (drive > s.duration).then(|| {
        ls.error(
            "duration",
            format!(
                "{} s ends the run before the goal: the planned route of {:.1} m takes {:.1} s \
                 at task.cruise_speed = {} m/s (turns and accelerations included); raise duration",
                num(s.duration),
                plan.length,
                drive,
                num(s.task.cruise_speed)
            ),
        )
    })
}

/// A slip-zone file rather than a scenario: `[[zone]]` tables and no `name`.
pub fn is_zone_file(path: &Path) -> bool {
    std::fs::read_to_string(path)
        .ok()
        .and_then(|t| t.parse::<toml::Table>().ok())
        .is_some_and(|t| t.contains_key("zone") && !t.contains_key("name"))
}

/// `slipwatch check zones.toml`: a slip-zone file on its own (geometry, μ, windows).
pub fn check_zone_file(path: &Path) -> Result<String, Vec<ConfigError>> {
    let zones = crate::world::load_zone_file(path).map_err(|e| vec![e])?;
    let mut errors = Vec::new();
    let mut out = format!(
        "{}: ok, slip-zone file with {} zone(s)\n",
        path.display(),
        zones.len()
    );
    for (spec, zone, origin) in &zones {
        let bad = |k: &str, m: String| {
            ConfigError::new(&origin.file, Some(&format!("{}.{k}", origin.key)), m)
                .located(&origin.text)
        };
        for (k, v) in [
            ("friction", spec.friction),
            ("friction_black", spec.friction_black),
            ("friction_white", spec.friction_white),
        ] {
            if let Some(v) = v
                && !(v.is_finite() && v >= 0.0)
            {
                errors.push(bad(k, format!("must be a number ≥ 0, got {}", num(v))));
            }
        }
        if let Some(p) = &spec.points
            && let Some(why) = polygon::problem(p)
        {
            errors.push(bad("points", why));
        }
        if let Some(r) = spec.radius
            && !(r.is_finite() && r > 0.0)
        {
            errors.push(bad("radius", format!("must be > 0, got {}", num(r))));
        }
        if let (Some(a), Some(b)) = (spec.min, spec.max)
            && !(a[0] < b[0] && a[1] < b[1])
        {
            errors.push(bad(
                "max",
                format!("must exceed min on both axes, got min {a:?}, max {b:?}"),
            ));
        }
        if let Some([t0, t1]) = spec.active
            && !(t0.is_finite() && t1.is_finite() && t1 >= t0)
        {
            errors.push(bad(
                "active",
                format!(
                    "must be [t0, t1] with t1 ≥ t0, got [{}, {}]",
                    num(t0),
                    num(t1)
                ),
            ));
        }
        out += &format!(
            "  {:<18} {:<8} μ {:<6} {:.2} m²  {}\n",
            format!("{:?}", zone.name),
            shape_name(spec.shape),
            zone.friction,
            zone.area(f64::INFINITY),
            spec.active
                .map_or("always".to_string(), |[a, b]| format!("active {a}–{b} s"))
        );
    }
    if errors.is_empty() {
        Ok(out.trim_end().to_string())
    } else {
        Err(errors)
    }
}

/// Check everything a run needs; on success the world and a printable summary.
pub fn validate(ls: &LoadedScenario) -> Result<(World, Report), Vec<ConfigError>> {
    let mut c = Checker {
        ls,
        errors: Vec::new(),
        warnings: Vec::new(),
    };
    c.scalars();
    for (i, f) in ls.scenario.faults.iter().enumerate() {
        c.fault(i, f);
    }
    let mut zones = c.collect_zones();
    for z in &mut zones {
        if let Some((bbox, slack)) = c.zone(z) {
            z.bbox = Some(bbox);
            z.slack = slack;
        }
    }
    let grid = c.map();
    if let Some(grid) = &grid {
        c.placement(grid, &zones);
    }
    let budget = c.budget(grid.as_ref().map_or(0.0, |g| g.values.len() as f64));
    if !c.errors.is_empty() {
        return Err(c.errors);
    }
    let world = match grid {
        Some(grid) => World::with_grid(ls, grid),
        None => World::build(ls),
    }
    .map_err(|e| vec![e])?;
    // The camera's own limits (frame size, marker resolution), located in this file.
    if let Err(mut e) = crate::camera::Camera::model_for(&ls.scenario, &world) {
        e.file = ls.file.clone();
        return Err(vec![e.located(&ls.text)]);
    }
    let mut report = c.report(&world, &zones);
    report.budget = budget;
    report.warnings = c.warnings;
    Ok((world, report))
}

/// One slip zone as written, with where it was written.
struct ZoneEntry {
    spec: ZoneSpec,
    file: PathBuf,
    key: String,
    /// The file's text, shared by all its zones (a copy per zone was gigabytes for a
    /// file of thousands of small zones).
    text: std::sync::Arc<str>,
    src: Source,
    /// World bounding box, once its geometry checked out.
    bbox: Option<[f64; 4]>,
    /// How far the box may pass the map edge: a mask's own cell size.
    slack: f64,
}

impl ZoneEntry {
    fn err(&self, key: &str, msg: impl Into<String>) -> ConfigError {
        let key = if key.is_empty() {
            self.key.clone()
        } else {
            format!("{}.{key}", self.key)
        };
        ConfigError::new(&self.file, Some(&key), msg).located(&self.text)
    }
}

struct Checker<'a> {
    ls: &'a LoadedScenario,
    errors: Vec<ConfigError>,
    warnings: Vec<ConfigError>,
}

/// Whether `table.key` is written in the scenario text (not filled in by a default).
pub(crate) fn written(text: &str, table: &str, key: &str) -> bool {
    text.parse::<toml::Table>()
        .ok()
        .and_then(|t| t.get(table)?.as_table()?.get(key).cloned())
        .is_some()
}

fn finite_all(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl Checker<'_> {
    fn fail(&mut self, key: &str, msg: impl Into<String>) {
        let e = self.ls.error(key, msg);
        self.errors.push(e);
    }

    fn positive(&mut self, key: &str, v: f64, unit: &str) -> bool {
        let ok = v.is_finite() && v > 0.0;
        if !ok {
            self.fail(key, format!("must be > 0{unit}, got {}", num(v)));
        }
        ok
    }

    fn non_negative(&mut self, key: &str, v: f64, unit: &str) {
        if !(v.is_finite() && v >= 0.0) {
            self.fail(key, format!("must be ≥ 0{unit}, got {}", num(v)));
        }
    }

    /// The run's cost against the limits of [`budget`]; warns about very many frames.
    fn budget(&mut self, map_cells: f64) -> Budget {
        let s = &self.ls.scenario;
        let b = Budget::of(s, map_cells);
        let timing_ok =
            s.dt.is_finite() && s.dt > 0.0 && s.duration.is_finite() && s.duration > 0.0;
        if timing_ok {
            for (key, msg) in b.problems(s) {
                self.fail(key, msg);
            }
        }
        if timing_ok && b.frames > budget::WARN_FRAMES {
            let w = self.ls.error(
                "output.every",
                format!(
                    "`run` would write {} frame files; raise output.every or set output.frames = \"none\"",
                    num(b.frames)
                ),
            );
            self.warnings.push(w);
        }
        b
    }

    fn finite(&mut self, key: &str, v: &[f64]) {
        if !finite_all(v) {
            self.fail(key, "must be finite numbers");
        }
    }

    fn interval(&mut self, key: &str, v: [f64; 2], lo: f64, hi: f64) {
        if !(finite_all(&v) && v[0] <= v[1] && v[0] >= lo && v[1] <= hi) {
            // No upper bound is shown as none (not as the largest double).
            let top = if hi < f64::MAX {
                format!(" ≤ {}", num(hi))
            } else {
                String::new()
            };
            self.fail(
                key,
                format!(
                    "must be [low, high] with {} ≤ low ≤ high{top}, got [{}, {}]",
                    num(lo),
                    num(v[0]),
                    num(v[1])
                ),
            );
        }
    }

    /// Numbers of the scenario file itself.
    fn scalars(&mut self) {
        let s = &self.ls.scenario;
        if let Err(why) = crate::scenario::schema::check_format_version(s.format_version) {
            self.fail("format_version", why);
        }
        if let Some(c) = s.name.chars().find(|c| c.is_control()) {
            self.fail(
                "name",
                format!(
                    "must not contain control characters (it names the output folder), found {:?}",
                    c
                ),
            );
        } else if s.name.chars().count() > MAX_NAME_CHARS || s.name.len() > MAX_NAME_BYTES {
            self.fail(
                "name",
                format!(
                    "is {} characters ({} bytes) long; at most {MAX_NAME_CHARS} characters and \
                     {MAX_NAME_BYTES} bytes (it names the output folder)",
                    s.name.chars().count(),
                    s.name.len()
                ),
            );
        } else if s.name.trim().is_empty() {
            self.fail("name", "must not be empty (it names the output folder)");
        } else if s.name.contains(['/', '\\']) || s.name == "." || s.name == ".." {
            self.fail(
                "name",
                format!("must be a plain folder name, got {:?}", s.name),
            );
        }
        let dt_ok = self.positive("dt", s.dt, " s");
        if self.positive("duration", s.duration, " s") && dt_ok && s.duration < s.dt {
            self.fail(
                "duration",
                format!("is shorter than one step (dt = {} s)", num(s.dt)),
            );
        }
        if s.physics_hz == 0 {
            self.fail("physics_hz", "must be > 0 substeps per second, got 0");
        } else if dt_ok && (s.physics_hz as f64 * s.dt) < 1.0 - 1e-9 {
            self.fail(
                "physics_hz",
                format!(
                    "gives {} substeps per control step of dt = {} s; need at least 1",
                    num(s.physics_hz as f64 * s.dt),
                    num(s.dt)
                ),
            );
        }

        let r = &s.robot;
        self.positive("robot.wheel_radius", r.wheel_radius, " m");
        self.positive("robot.half_axle", r.half_axle, " m");
        self.finite("robot.com_offset", &[r.com_offset]);
        self.positive("robot.mass", r.mass, " kg");
        self.positive("robot.inertia", r.inertia, " kg m²");
        self.positive("robot.wheel_inertia", r.wheel_inertia, " kg m²");
        self.positive("robot.radius", r.radius, " m");
        self.positive("robot.max_wheel_speed", r.max_wheel_speed, " rad/s");
        self.positive("robot.max_torque", r.max_torque, " N m");
        self.non_negative("robot.encoder_noise", r.encoder_noise, " rad/s");

        let t = &s.task;
        self.finite("task.start", &t.start);
        self.finite("task.goal", &t.goal);
        self.positive("task.cruise_speed", t.cruise_speed, " m/s");
        if t.cruise_speed.is_finite()
            && r.wheel_radius.is_finite()
            && t.cruise_speed > r.max_wheel_speed * r.wheel_radius
        {
            self.fail(
                "task.cruise_speed",
                format!(
                    "{} m/s is faster than the wheels can go (robot.max_wheel_speed × robot.wheel_radius = {} m/s)",
                    num(t.cruise_speed),
                    num(r.max_wheel_speed * r.wheel_radius)
                ),
            );
        }
        self.positive("task.max_accel", t.max_accel, " m/s²");
        self.positive("task.goal_tolerance", t.goal_tolerance, " m");

        let p = &s.planner;
        if p.samples == 0 {
            self.fail("planner.samples", "must be > 0");
        }
        if p.neighbors == 0 {
            self.fail("planner.neighbors", "must be > 0");
        }
        self.non_negative("planner.clearance", p.clearance, " m");

        self.non_negative("floor.friction", s.floor.friction, "");

        let c = &s.camera;
        self.positive("camera.meters_per_pixel", c.meters_per_pixel, " m");
        self.non_negative("camera.noise", c.noise, "");
        if !(c.drop_rate.is_finite() && (0.0..=1.0).contains(&c.drop_rate)) {
            self.fail(
                "camera.drop_rate",
                format!("must be a probability in [0, 1], got {}", num(c.drop_rate)),
            );
        }
        self.non_negative("camera.blur", c.blur, " pixels");
        if let Some(rate) = c.rate
            && !(rate.is_finite() && rate > 0.0 && rate * s.dt <= 1.0 + 1e-9)
        {
            self.fail(
                "camera.rate",
                format!(
                    "must be in (0, 1/dt] Hz (at most one frame a control step: 1/dt = {} Hz), got {}",
                    num(1.0 / s.dt),
                    num(rate)
                ),
            );
        }
        self.non_negative("camera.latency", c.latency, " s");
        self.non_negative("camera.latency_jitter", c.latency_jitter, " s");
        if !(c.burst_rate.is_finite() && (0.0..=1.0).contains(&c.burst_rate)) {
            self.fail(
                "camera.burst_rate",
                format!("must be a probability in [0, 1], got {}", num(c.burst_rate)),
            );
        }
        if !(c.burst_length.is_finite() && c.burst_length >= 1.0) {
            self.fail(
                "camera.burst_length",
                format!("must be ≥ 1 frame, got {}", num(c.burst_length)),
            );
        }
        if let Some(w) = c.window
            && !(finite_all(&w) && w[0] < w[2] && w[1] < w[3])
        {
            self.fail(
                "camera.window",
                format!(
                    "must be [min_x, min_y, max_x, max_y] with min < max, got {:?}",
                    w
                ),
            );
        }

        let fl = &s.filter;
        if fl.particles == 0 {
            self.fail("filter.particles", "must be > 0");
        }
        let rt = fl.resample_threshold;
        if !(rt.is_finite() && rt > 0.0 && rt <= 1.0) {
            self.fail(
                "filter.resample_threshold",
                format!("must be a fraction of N in (0, 1], got {}", num(rt)),
            );
        }
        self.non_negative("filter.wheel_speed_noise", fl.wheel_speed_noise, " rad/s");
        if !fl.camera_sigma.iter().all(|v| v.is_finite() && *v > 0.0) {
            self.fail(
                "filter.camera_sigma",
                format!("every σ must be > 0, got {:?}", fl.camera_sigma),
            );
        }
        if !fl.prior_sigma.iter().all(|v| v.is_finite() && *v >= 0.0) {
            self.fail(
                "filter.prior_sigma",
                format!("every σ must be ≥ 0, got {:?}", fl.prior_sigma),
            );
        }

        self.detector();

        if s.output.every == 0 {
            self.fail("output.every", "must be ≥ 1 (write every n-th frame)");
        }
        if !(1..=100).contains(&s.output.mcap_jpeg_quality) {
            self.fail(
                "output.mcap_jpeg_quality",
                format!("must be 1 to 100, got {}", s.output.mcap_jpeg_quality),
            );
        }

        let sw = &s.sweep;
        if let Some(o) = sw.onset {
            self.interval("sweep.onset", o, 0.0, f64::MAX);
        }
        self.interval("sweep.fault_duration", sw.fault_duration, 0.0, f64::MAX);
        if sw.fault_duration[1] <= 0.0 {
            self.fail("sweep.fault_duration", "must allow a duration > 0 s");
        }
        self.interval("sweep.friction", sw.friction, 0.0, f64::MAX);
        if !(0.0..=1.0).contains(&sw.fault_free_fraction) {
            self.fail(
                "sweep.fault_free_fraction",
                format!("must be in [0, 1], got {}", num(sw.fault_free_fraction)),
            );
        }
        if let Some(z) = &sw.zones {
            if z.count[0] > z.count[1] || z.count[1] > 100 {
                self.fail(
                    "sweep.zones.count",
                    format!(
                        "must be [low, high] with low ≤ high ≤ 100, got [{}, {}]",
                        z.count[0], z.count[1]
                    ),
                );
            }
            self.interval("sweep.zones.radius", z.radius, 1e-3, 1e3);
            self.interval("sweep.zones.friction", z.friction, 0.0, f64::MAX);
        }
        if sw.kinds.is_empty() && sw.fault_free_fraction < 1.0 {
            self.fail("sweep.kinds", "must name at least one fault kind");
        }

        if let Some(e) = &s.expect {
            if let Some(v) = e.max_nominal_error {
                self.non_negative("expect.max_nominal_error", v, " m");
            }
            if e.max_latency_steps.is_some_and(|v| v < 0) {
                self.fail("expect.max_latency_steps", "must be ≥ 0 steps");
            }
        }
    }

    fn detector(&mut self) {
        use crate::scenario::DetectorKind::*;
        let d = &self.ls.scenario.detector;
        let kind = d.kind;
        // A bound means metres to `threshold`, a χ² value to `nis` and h to `cusum`:
        // without the kind written beside it, a file from the paper (`threshold = 2.0`)
        // would silently become a CUSUM with h = 2.
        if !written(&self.ls.text, "detector", "kind") {
            for (key, given) in [
                ("threshold", d.threshold.is_some()),
                ("window", d.window.is_some()),
                ("drift", d.drift.is_some()),
                ("false_alarm", d.false_alarm.is_some()),
                ("command", !d.command.is_empty()),
                ("frames", d.frames != crate::scenario::ExternalFrames::None),
                ("step_timeout", d.step_timeout.is_some()),
            ] {
                if given {
                    self.fail(
                        &format!("detector.{key}"),
                        "depends on the detector kind, and `detector.kind` is not given: \
                         write kind = \"cusum\" (the default; threshold is the CUSUM bound h), \
                         \"nis\" (threshold is a χ² bound), \"threshold\" (the paper: \
                         threshold in metres, e.g. 2.0) or \"external\" (your own detector: \
                         command, frames, step_timeout)",
                    );
                }
            }
        }
        if let Some(t) = d.threshold {
            self.positive("detector.threshold", t, "");
        }
        let foreign = |only: &str| {
            format!(
                "applies to kind = \"{only}\" only, not kind = \"{}\"",
                kind.as_str()
            )
        };
        if let Some(w) = d.window {
            if kind != Nis {
                let m = foreign("nis");
                self.fail("detector.window", m);
            } else if w == 0 {
                self.fail("detector.window", "must be ≥ 1 step");
            }
        }
        if let Some(v) = d.false_alarm {
            if kind != Nis {
                let m = foreign("nis");
                self.fail("detector.false_alarm", m);
            } else if !(v > 0.0 && v < 1.0) {
                self.fail(
                    "detector.false_alarm",
                    format!("must be a probability in (0, 1), got {}", num(v)),
                );
            }
        }
        if let Some(v) = d.drift {
            if kind != Cusum {
                let m = foreign("cusum");
                self.fail("detector.drift", m);
            } else {
                self.non_negative("detector.drift", v, "");
            }
        }
        self.external_detector();
    }

    /// `kind = "external"`: a program to run and a positive `step_timeout`. Its keys beside a
    /// built-in kind are only warned about, so a grid over `detector.kind` can compare both.
    fn external_detector(&mut self) {
        let d = &self.ls.scenario.detector;
        if d.kind != crate::scenario::DetectorKind::External {
            let given = [
                ("command", !d.command.is_empty()),
                ("frames", d.frames != crate::scenario::ExternalFrames::None),
                ("step_timeout", d.step_timeout.is_some()),
            ];
            for (key, set) in given {
                if set {
                    let w = self.ls.error(
                        &format!("detector.{key}"),
                        format!(
                            "applies to kind = \"external\" only; ignored with kind = \"{}\" \
                             (set kind = \"external\" to run a detector of your own)",
                            d.kind.as_str()
                        ),
                    );
                    self.warnings.push(w);
                }
            }
            return;
        }
        if let Some(t) = d.step_timeout {
            self.positive("detector.step_timeout", t, " s");
        }
        if let Err(m) = crate::detect::external::check_command(&d.command, d.dir.as_deref()) {
            self.fail("detector.command", m);
        }
    }

    fn fault(&mut self, i: usize, f: &FaultSpec) {
        let key = |k: &str| format!("fault[{i}].{k}");
        let params: [(&str, bool, FaultKind); 8] = [
            ("friction", f.friction.is_some(), FaultKind::Slip),
            ("torque_gain", f.torque_gain.is_some(), FaultKind::Actuator),
            ("torque_bias", f.torque_bias.is_some(), FaultKind::Actuator),
            ("speed_gain", f.speed_gain.is_some(), FaultKind::Encoder),
            ("speed_bias", f.speed_bias.is_some(), FaultKind::Encoder),
            ("stuck", f.stuck.is_some(), FaultKind::Encoder),
            ("force", f.force.is_some(), FaultKind::Push),
            ("direction", f.direction.is_some(), FaultKind::Push),
        ];
        for (name, set, owner) in params {
            if set && owner != f.kind {
                self.fail(
                    &key(name),
                    format!(
                        "is a parameter of {} faults; it does not apply to kind = \"{}\"",
                        owner.as_str(),
                        f.kind.as_str()
                    ),
                );
            }
        }
        if let Some(mu) = f.friction {
            self.non_negative(&key("friction"), mu, "");
        }
        if let Some(v) = f.force {
            self.non_negative(&key("force"), v, " N");
        }
        if let Some(v) = f.direction {
            self.finite(&key("direction"), &[v]);
        }
        if f.kind == FaultKind::Push && f.wheel != crate::scenario::WheelSel::Both {
            self.fail(
                &key("wheel"),
                "a push acts on the body, not on a wheel: leave `wheel` out".to_string(),
            );
        }
        for (name, v) in [
            ("torque_gain", f.torque_gain),
            ("torque_bias", f.torque_bias),
            ("speed_gain", f.speed_gain),
            ("speed_bias", f.speed_bias),
        ] {
            if let Some(v) = v {
                self.finite(&key(name), &[v]);
            }
        }
        if let TimeSpec::Fixed(t) = f.start {
            self.non_negative(&key("start"), t, " s (or \"random\")");
            let run = self.ls.scenario.duration;
            if t.is_finite() && run.is_finite() && t >= run {
                self.fail(
                    &key("start"),
                    format!(
                        "{} s is not before the end of the run (duration = {} s)",
                        num(t),
                        num(run)
                    ),
                );
            }
        }
        if let TimeSpec::Fixed(d) = f.duration {
            self.positive(&key("duration"), d, " s (or \"random\")");
        }
    }

    /// Inline zones and zones of the zone files, reporting unreadable or invalid files.
    fn collect_zones(&mut self) -> Vec<ZoneEntry> {
        let ls = self.ls;
        let mut out = Vec::new();
        let scenario_text: std::sync::Arc<str> = ls.text.as_str().into();
        for (k, z) in ls.scenario.floor.zone.iter().enumerate() {
            out.push(ZoneEntry {
                spec: z.clone(),
                file: ls.file.clone(),
                key: format!("floor.zone[{k}]"),
                text: scenario_text.clone(),
                src: ls.source.clone(),
                bbox: None,
                slack: 0.0,
            });
        }
        for (k, rel) in ls.scenario.floor.zones.iter().enumerate() {
            let shown = ls.source.display(rel);
            let text = match ls.source.read_text(rel) {
                Ok(t) => t,
                Err(e) => {
                    let wrapped = ls
                        .error(
                            &format!("floor.zones[{k}]"),
                            format!("zone file {}: {}", shown.display(), e.message),
                        )
                        .caused_by(&e);
                    self.errors.push(wrapped);
                    continue;
                }
            };
            let zf: ZoneFile = match parse_toml(&shown, &text) {
                Ok(z) => z,
                Err(e) => {
                    self.errors.push(e);
                    continue;
                }
            };
            let src = ls.source.join(rel);
            let text: std::sync::Arc<str> = text.into();
            for (i, z) in zf.zone.into_iter().enumerate() {
                out.push(ZoneEntry {
                    spec: z,
                    file: shown.clone(),
                    key: format!("zone[{i}]"),
                    text: text.clone(),
                    src: src.clone(),
                    bbox: None,
                    slack: 0.0,
                });
            }
        }
        out
    }

    /// Check one zone; its bounding box (and how far it may pass the map edge) when
    /// the geometry is valid.
    fn zone(&mut self, z: &ZoneEntry) -> Option<([f64; 4], f64)> {
        let s = &z.spec;
        let shape = s.shape;
        let before = self.errors.len();
        let geometry_keys: [(&str, bool, &[ZoneShape]); 9] = [
            (
                "friction",
                s.friction.is_some(),
                &[ZoneShape::Polygon, ZoneShape::Circle, ZoneShape::Rect],
            ),
            ("points", s.points.is_some(), &[ZoneShape::Polygon]),
            ("center", s.center.is_some(), &[ZoneShape::Circle]),
            ("radius", s.radius.is_some(), &[ZoneShape::Circle]),
            ("min", s.min.is_some(), &[ZoneShape::Rect]),
            ("max", s.max.is_some(), &[ZoneShape::Rect]),
            ("yaml", s.yaml.is_some(), &[ZoneShape::Mask]),
            (
                "friction_black",
                s.friction_black.is_some(),
                &[ZoneShape::Mask],
            ),
            (
                "friction_white",
                s.friction_white.is_some(),
                &[ZoneShape::Mask],
            ),
        ];
        let takes = |sh: ZoneShape| -> String {
            geometry_keys
                .iter()
                .filter(|(_, _, owners)| owners.contains(&sh))
                .map(|(k, _, _)| *k)
                .collect::<Vec<_>>()
                .join(", ")
        };
        for (k, set, owners) in geometry_keys {
            // A mask zone's μ keys depend on its `filter` (checked below).
            if shape == ZoneShape::Mask
                && matches!(k, "friction" | "friction_black" | "friction_white")
            {
                continue;
            }
            if set && !owners.contains(&shape) {
                let e = z.err(
                    k,
                    format!(
                        "does not belong to shape = \"{}\" (it takes {})",
                        shape_name(shape),
                        takes(shape)
                    ),
                );
                self.errors.push(e);
            } else if !set && owners.contains(&shape) {
                let e = z.err(
                    k,
                    format!("is required for shape = \"{}\"", shape_name(shape)),
                );
                self.errors.push(e);
            }
        }
        let mu = |k: &str, v: Option<f64>, errors: &mut Vec<ConfigError>| {
            if let Some(v) = v
                && !(v.is_finite() && v >= 0.0)
            {
                errors.push(z.err(k, format!("friction must be ≥ 0, got {}", num(v))));
            }
        };
        for (k, msg) in crate::world::nav2_mask::key_problems(s) {
            self.errors.push(z.err(k, msg));
        }
        mu("friction", s.friction, &mut self.errors);
        mu("friction_black", s.friction_black, &mut self.errors);
        mu("friction_white", s.friction_white, &mut self.errors);
        if let Some([t0, t1]) = s.active
            && !(t0.is_finite() && t1.is_finite() && t1 > t0)
        {
            let e = z.err(
                "active",
                format!(
                    "window [t0, t1] must have t1 > t0, got [{}, {}]",
                    num(t0),
                    num(t1)
                ),
            );
            self.errors.push(e);
        }
        if let Some(inc) = s.incline
            && !(inc.direction.is_finite()
                && inc.angle.is_finite()
                && (0.0..std::f64::consts::FRAC_PI_2).contains(&inc.angle))
        {
            let e = z.err(
                "incline",
                format!(
                    "needs a finite direction and 0 ≤ angle < π/2 rad, got direction {}, angle {}",
                    num(inc.direction),
                    num(inc.angle)
                ),
            );
            self.errors.push(e);
        }
        if s.name.as_ref().is_some_and(|n| n.trim().is_empty()) {
            self.errors.push(z.err("name", "must not be empty"));
        } else if let Some(c) = s
            .name
            .as_ref()
            .and_then(|n| n.chars().find(|c| c.is_control()))
        {
            let e = z.err(
                "name",
                format!("must not contain control characters, found {c:?}"),
            );
            self.errors.push(e);
        }
        let bbox = match shape {
            ZoneShape::Polygon => s.points.as_ref().and_then(|p| match polygon::problem(p) {
                Some(msg) => {
                    self.errors.push(z.err("points", format!("polygon {msg}")));
                    None
                }
                None => Some((bbox_of(p), 0.0)),
            }),
            ZoneShape::Circle => match (s.center, s.radius) {
                (Some(c), Some(r)) => {
                    let mut ok = true;
                    if !finite_all(&c) {
                        self.errors.push(z.err("center", "must be finite numbers"));
                        ok = false;
                    }
                    if !(r.is_finite() && r > 0.0) {
                        self.errors
                            .push(z.err("radius", format!("must be > 0 m, got {}", num(r))));
                        ok = false;
                    }
                    ok.then(|| ([c[0] - r, c[1] - r, c[0] + r, c[1] + r], 0.0))
                }
                _ => None,
            },
            ZoneShape::Rect => match (s.min, s.max) {
                (Some(a), Some(b)) => {
                    if finite_all(&a) && finite_all(&b) && a[0] < b[0] && a[1] < b[1] {
                        Some(([a[0], a[1], b[0], b[1]], 0.0))
                    } else {
                        self.errors.push(z.err(
                            "max",
                            format!("rect needs min < max in x and y, got min {a:?}, max {b:?}"),
                        ));
                        None
                    }
                }
                _ => None,
            },
            ZoneShape::Mask => s.yaml.as_ref().and_then(|y| self.mask(z, y)),
        };
        (self.errors.len() == before).then_some(bbox).flatten()
    }

    /// Load a mask zone's YAML and image; its bounding box and cell size.
    fn mask(&mut self, z: &ZoneEntry, yaml: &Path) -> Option<([f64; 4], f64)> {
        if let Err(e) = z.src.read(yaml, MAX_TEXT_BYTES) {
            let shown = z.src.display(yaml);
            let wrapped = z
                .err(
                    "yaml",
                    format!("mask YAML {}: {}", shown.display(), e.message),
                )
                .caused_by(&e);
            self.errors.push(wrapped);
            return None;
        }
        let p = match map::read_yaml_warn(&z.src, yaml) {
            Ok((p, warnings)) => {
                self.warnings.extend(warnings);
                p
            }
            Err(e) => {
                self.errors.push(e);
                return None;
            }
        };
        let img = self.image(&z.src, &p.image, &z.src.display(yaml))?;
        let bbox = [
            p.origin[0],
            p.origin[1],
            p.origin[0] + img.width() as f64 * p.resolution,
            p.origin[1] + img.height() as f64 * p.resolution,
        ];
        Some((bbox, p.resolution))
    }

    /// Decode an image named by key `image` of `named_by`, with context on failure.
    fn image(&mut self, src: &Source, rel: &Path, named_by: &Path) -> Option<image::DynamicImage> {
        match map::decode_image(src, rel) {
            Ok(img) => Some(img),
            Err(mut e) => {
                e.message = format!(
                    "{} (the image named by key `image` of {})",
                    e.message,
                    named_by.display()
                );
                self.errors.push(e);
                None
            }
        }
    }

    /// Load the map; errors for the YAML, the inline keys and the image.
    fn map(&mut self) -> Option<OccupancyGrid> {
        let ls = self.ls;
        let spec: &MapSpec = &ls.scenario.map;
        if let (Some(y), None) = (&spec.yaml, &spec.image)
            && let Err(e) = ls.source.read(y, MAX_TEXT_BYTES)
        {
            let shown = ls.source.display(y);
            let wrapped = ls
                .error(
                    "map.yaml",
                    format!("map YAML {}: {}", shown.display(), e.message),
                )
                .caused_by(&e);
            self.errors.push(wrapped);
            return None;
        }
        let p = match map::map_params_warn(spec, &ls.source, &ls.file) {
            Ok((p, warnings)) => {
                let here = |w: ConfigError| {
                    if w.file == ls.file {
                        w.located(&ls.text)
                    } else {
                        w
                    }
                };
                self.warnings.extend(warnings.into_iter().map(here));
                p
            }
            Err(e) => {
                let e = if e.file == ls.file {
                    e.located(&ls.text)
                } else {
                    e
                };
                self.errors.push(e);
                return None;
            }
        };
        let img = if spec.yaml.is_none() {
            match map::decode_image(&ls.source, &p.image) {
                Ok(img) => img,
                Err(e) => {
                    self.fail("map.image", e.to_string());
                    return None;
                }
            }
        } else {
            let named_by = ls
                .source
                .display(spec.yaml.as_deref().unwrap_or(Path::new("")));
            self.image(&ls.source, &p.image, &named_by)?
        };
        Some(map::grid_from_image(&img, &p))
    }

    /// Zones, start and goal against the map. One rule for every shape: a zone may
    /// pass the map edge by at most a cell (the map's, or a mask's own if coarser).
    fn placement(&mut self, grid: &OccupancyGrid, zones: &[ZoneEntry]) {
        let b = grid.bounds();
        let bounds = format!(
            "[{}, {}] × [{}, {}] m",
            num(b[0]),
            num(b[2]),
            num(b[1]),
            num(b[3])
        );
        for z in zones {
            let Some(bb) = z.bbox else { continue };
            let key = match z.spec.shape {
                ZoneShape::Polygon => "points",
                ZoneShape::Circle => "center",
                ZoneShape::Rect => "min",
                ZoneShape::Mask => "yaml",
            };
            let tol = grid.resolution.max(z.slack) * (1.0 + 1e-9);
            let disjoint = bb[2] <= b[0] || bb[0] >= b[2] || bb[3] <= b[1] || bb[1] >= b[3];
            let sticks_out = bb[0] < b[0] - tol
                || bb[1] < b[1] - tol
                || bb[2] > b[2] + tol
                || bb[3] > b[3] + tol;
            if disjoint || sticks_out {
                let what = if disjoint { "lies" } else { "extends" };
                let e = z.err(
                    key,
                    format!(
                        "zone {what} outside the map {bounds} (zone spans [{}, {}] × [{}, {}] m)",
                        num(bb[0]),
                        num(bb[2]),
                        num(bb[1]),
                        num(bb[3])
                    ),
                );
                self.errors.push(e);
            }
        }
        let s = &self.ls.scenario;
        let radius = s.robot.radius;
        let unknown = s.map.unknown;
        let points = [
            ("task.start", s.task.start[0], s.task.start[1]),
            ("task.goal", s.task.goal[0], s.task.goal[1]),
        ];
        for (key, x, y) in points {
            if !(x.is_finite() && y.is_finite()) {
                continue;
            }
            let Some((i, j)) = grid.world_to_cell(x, y) else {
                self.fail(
                    key,
                    format!("({}, {}) is outside the map {bounds}", num(x), num(y)),
                );
                continue;
            };
            if grid.blocked(i, j, unknown) {
                let what = match grid.cell(i, j) {
                    Cell::Occupied => "an occupied cell",
                    _ => "an unknown cell (map.unknown = \"occupied\")",
                };
                self.fail(
                    key,
                    format!("({x}, {y}) is inside an obstacle: {what}, cell ({i}, {j})"),
                );
                continue;
            }
            if radius.is_finite() && radius > 0.0 {
                // Capped at the map's diagonal: the search grows with its radius.
                let d = grid.obstacle_distance(x, y, radius.min(diagonal(grid)), unknown);
                if d < radius {
                    self.fail(
                        key,
                        format!(
                            "({x}, {y}) is {d:.3} m from the nearest obstacle or map edge, \
                             closer than robot.radius = {radius} m"
                        ),
                    );
                }
            }
        }
    }

    fn report(&self, world: &World, zones: &[ZoneEntry]) -> Report {
        let s = &self.ls.scenario;
        let g = &world.grid;
        let (free, occupied, unknown) = g.counts();
        let map_source = match (&s.map.yaml, &s.map.image) {
            (Some(y), _) => self.ls.source.display(y),
            (None, Some(i)) => self.ls.source.display(i),
            (None, None) => PathBuf::new(),
        };
        let zone_summaries = world
            .friction
            .zones
            .iter()
            .zip(zones)
            .map(|(z, e)| ZoneSummary {
                name: z.name.clone(),
                shape: e.spec.shape,
                mu: match e.spec.shape {
                    ZoneShape::Mask if e.spec.friction_black.is_some() => [
                        e.spec.friction_black.unwrap_or(f64::NAN),
                        e.spec.friction_white.unwrap_or(f64::NAN),
                    ],
                    _ => [z.friction, z.friction],
                },
                area: match &z.geometry {
                    crate::world::ZoneGeometry::Polygon(p) => polygon_area(p).abs(),
                    _ => z.area(s.floor.friction),
                },
                active: z.active,
                incline: z.incline,
                origin: format!("{} {}", e.file.display(), e.key),
            })
            .collect();
        let faults = s
            .faults
            .iter()
            .map(|f| FaultSummary {
                kind: f.kind,
                wheel: f.wheel,
                start: f.start,
                duration: f.duration,
                params: fault_params(f),
            })
            .collect();
        let cap = (4.0 * s.robot.radius).max(1.0).min(diagonal(g));
        let point = |x: f64, y: f64, theta: Option<f64>| PointSummary {
            x,
            y,
            theta,
            clearance: world.clearance(x, y, cap),
            clearance_cap: cap,
        };
        let policy_written = written(&self.ls.text, "detector", "on_fault")
            || written(&self.ls.text, "detector", "halt");
        Report {
            budget: Budget::of(s, g.values.len() as f64),
            warnings: Vec::new(),
            detector: crate::detect::Detector::new(&s.detector).describe(),
            policy: (s.detector.policy(), policy_written),
            defaults: filled_defaults(&self.ls.text, s),
            file: self.ls.file.clone(),
            name: s.name.clone(),
            seed: s.seed,
            dt: s.dt,
            duration: s.duration,
            physics_hz: s.physics_hz,
            map: MapSummary {
                source: map_source,
                width: g.width,
                height: g.height,
                resolution: g.resolution,
                origin: g.origin,
                free,
                occupied,
                unknown,
                unknown_as: world.unknown,
            },
            floor_friction: s.floor.friction,
            zones: zone_summaries,
            faults,
            robot_radius: s.robot.radius,
            footprint: s.robot.radius + s.planner.clearance,
            start: point(s.task.start[0], s.task.start[1], Some(s.task.start[2])),
            goal: point(s.task.goal[0], s.task.goal[1], None),
        }
    }
}

/// Tables whose left-out keys `check` lists with the defaults they get (the rest —
/// `map`, `task` positions, faults, zones, expectations, sweep ranges — have no
/// default a user needs to see, or are printed on lines of their own).
const DEFAULTED_TABLES: [&str; 8] = [
    "", "robot", "task", "planner", "floor", "camera", "filter", "output",
];

/// The keys of [`DEFAULTED_TABLES`] the scenario text leaves out, with their values
/// in the effective scenario. Top-level keys are listed under `run`.
fn filled_defaults(
    text: &str,
    s: &crate::scenario::Scenario,
) -> Vec<(String, Vec<(String, String)>)> {
    let (Ok(given), Ok(toml::Value::Table(full))) =
        (text.parse::<toml::Table>(), toml::Value::try_from(s))
    else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for table in DEFAULTED_TABLES {
        let (eff, written) = if table.is_empty() {
            (Some(&full), Some(&given))
        } else {
            (
                full.get(table).and_then(|v| v.as_table()),
                given.get(table).and_then(|v| v.as_table()),
            )
        };
        let Some(eff) = eff else { continue };
        let keys: Vec<(String, String)> = eff
            .iter()
            .filter(|(k, v)| {
                let listed_apart = v.is_table()
                    || (table.is_empty() && k.as_str() == "fault")
                    || (table == "floor" && k.as_str() == "zone");
                let given = written.is_some_and(|w| w.contains_key(k.as_str()));
                !listed_apart && !given
            })
            .map(|(k, v)| (k.clone(), v.to_string()))
            .collect();
        if !keys.is_empty() {
            let name = if table.is_empty() { "run" } else { table };
            out.push((name.to_string(), keys));
        }
    }
    out
}

/// Length of the map's diagonal, m.
fn diagonal(g: &OccupancyGrid) -> f64 {
    g.width_m().hypot(g.height_m())
}

fn fault_params(f: &FaultSpec) -> String {
    match f.kind {
        FaultKind::Slip => format!("μ {}", f.friction.unwrap_or(0.02)),
        FaultKind::Actuator => format!(
            "torque × {} + {} N m",
            f.torque_gain.unwrap_or(1.0),
            f.torque_bias.unwrap_or(0.0)
        ),
        FaultKind::Push => format!(
            "{} N at {} rad in the robot frame",
            f.force.unwrap_or(crate::scenario::DEFAULT_PUSH_FORCE),
            f.direction.unwrap_or(std::f64::consts::FRAC_PI_2)
        ),
        FaultKind::Encoder => {
            if f.stuck == Some(true) {
                "reading stuck".into()
            } else {
                format!(
                    "reading × {} + {} rad/s",
                    f.speed_gain.unwrap_or(1.0),
                    f.speed_bias.unwrap_or(0.0)
                )
            }
        }
    }
}
