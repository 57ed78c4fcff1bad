//! Path planning: a Probabilistic Roadmap (PRM / PRM*) over the occupancy
//! map, A* on the roadmap, shortcut smoothing and a timed trajectory.
//!
//! The paper plans with a PRM (its Fig. 3); this module reproduces that and
//! explains failures. Pipeline of [`plan`]:
//!
//! 1. [`collision`]: the footprint (`robot.radius + planner.clearance`) against
//!    the merged obstacle rectangles as parry2d cuboids; edges are swept
//!    (capsule) checks, so no obstacle can be stepped over.
//! 2. [`prm`]: uniform samples in free space from `stream(seed, "planner")`,
//!    batches, k nearest neighbours via a kiddo k-d tree (k fixed, or PRM*'s
//!    k(n) = ⌈e·(1 + 1/d)·ln n⌉), union-find components; stops as soon as
//!    start and goal are connected or `planner.samples` are used.
//! 3. [`astar`] on the roadmap, then [`smooth`] (collision-checked shortcuts)
//!    and [`corners`] (sharp corners replaced by collision-checked arcs).
//! 4. [`trajectory`]: the smoothed polyline as a timed reference.
//!
//! When there is no path, [`PlanError::NoPath`] says how many samples were
//! tried and — by a flood fill over the footprint-inflated grid
//! ([`regions`]) — whether start and goal are in different free regions.

pub mod astar;
pub mod collision;
pub mod corners;
pub mod prm;
pub mod regions;
pub mod render;
pub mod smooth;
pub mod trajectory;
pub mod unionfind;

pub use collision::Collider;
pub use render::render_roadmap;
pub use trajectory::{RefState, Trajectory};

use crate::scenario::{LoadedScenario, PlannerKind, Scenario};
use crate::world::World;
use std::fmt;
use std::path::Path;
use std::time::Instant;

/// The roadmap graph: node positions and undirected edges (index pairs, low first).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Roadmap {
    pub nodes: Vec<[f64; 2]>,
    pub edges: Vec<(usize, usize)>,
}

/// Result of planning.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub roadmap: Roadmap,
    /// A* path over roadmap nodes, start..goal.
    pub raw_path: Vec<[f64; 2]>,
    /// Smoothed path, start..goal.
    pub path: Vec<[f64; 2]>,
    /// Free samples added to the roadmap (besides start and goal).
    pub samples_tried: usize,
    /// Random draws including rejected (colliding) ones.
    pub draws: usize,
    /// Length of `path`, m.
    pub length: f64,
    /// Footprint radius used for collision checks (radius + clearance), m.
    pub footprint: f64,
}

/// Why planning failed.
#[derive(Debug, Clone, PartialEq)]
pub enum PlanError {
    /// `task.start` or `task.goal` is blocked for the footprint, or outside the map.
    Blocked {
        /// "task.start" or "task.goal".
        key: &'static str,
        at: [f64; 2],
        footprint: f64,
        /// Distance to the nearest obstacle or map edge, m.
        clearance: f64,
    },
    /// Planner settings that cannot work.
    BadParams(String),
    /// The roadmap did not connect start and goal.
    NoPath {
        samples: usize,
        draws: usize,
        nodes: usize,
        edges: usize,
        footprint: f64,
        /// From the inflated-grid flood fill: `Some(false)` = different free regions.
        same_region: Option<bool>,
    },
}

impl fmt::Display for PlanError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PlanError::Blocked {
                key,
                at,
                footprint,
                clearance,
            } => write!(
                f,
                "{key} ({:.3}, {:.3}) is not free for the robot footprint: it needs {:.3} m \
                 (robot.radius + planner.clearance) from obstacles and the map edge, \
                 but the nearest is {:.3} m away",
                at[0], at[1], footprint, clearance
            ),
            PlanError::BadParams(m) => write!(f, "{m}"),
            PlanError::NoPath {
                samples,
                draws,
                nodes,
                edges,
                footprint,
                same_region,
            } => {
                write!(
                    f,
                    "no path from task.start to task.goal after {samples} samples \
                     ({draws} draws; roadmap {nodes} nodes, {edges} edges; footprint {footprint:.3} m): "
                )?;
                match same_region {
                    Some(false) => write!(
                        f,
                        "start and goal are in different free regions of the map inflated by the \
                         footprint — no planner can connect them; move task.start/task.goal or \
                         reduce robot.radius/planner.clearance"
                    ),
                    Some(true) => write!(
                        f,
                        "start and goal are in the same free region of the map inflated by the \
                         footprint, so a path likely exists through a narrow passage; raise \
                         planner.samples (or planner.neighbors)"
                    ),
                    None => write!(
                        f,
                        "start or goal is not free on the inflated grid (too close to an obstacle \
                         at cell resolution)"
                    ),
                }
            }
        }
    }
}

impl std::error::Error for PlanError {}

/// Polyline length, m.
pub fn path_length(p: &[[f64; 2]]) -> f64 {
    p.windows(2)
        .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
        .sum()
}

/// Plan a path for scenario `s` on `world` (deterministic in `s.seed`).
pub fn plan(s: &Scenario, world: &World) -> Result<Plan, PlanError> {
    let p = &s.planner;
    if p.kind == PlannerKind::Prm && p.neighbors == 0 {
        return Err(PlanError::BadParams(
            "planner.neighbors must be at least 1 for kind = \"prm\"".into(),
        ));
    }
    let finite_ok = p.clearance.is_finite() && s.robot.radius.is_finite();
    if !finite_ok || p.clearance < 0.0 || s.robot.radius <= 0.0 {
        return Err(PlanError::BadParams(
            "robot.radius must be > 0 and planner.clearance ≥ 0".into(),
        ));
    }
    let footprint = s.robot.radius + p.clearance;
    let col = Collider::new(world, footprint);
    let start = [s.task.start[0], s.task.start[1]];
    let goal = s.task.goal;
    for (key, at) in [("task.start", start), ("task.goal", goal)] {
        if !col.point_free(at) {
            return Err(PlanError::Blocked {
                key,
                at,
                footprint,
                clearance: world.clearance(at[0], at[1], footprint * 4.0),
            });
        }
    }
    let cfg = prm::PrmConfig {
        star: p.kind == PlannerKind::PrmStar,
        samples: p.samples,
        k: p.neighbors,
        batch: prm::PrmConfig::default_batch(p.samples),
        stop_when_connected: true,
        search: prm::NeighborSearch::KdTree,
    };
    let mut rng = crate::rng::stream(s.seed, "planner");
    let built = prm::build(&col, start, goal, &cfg, &mut rng);
    let roadmap = Roadmap {
        nodes: built.nodes,
        edges: built.edges,
    };
    let idx = built
        .connected
        .then(|| astar::astar(&roadmap.nodes, &roadmap.edges, 0, 1))
        .flatten();
    let Some(idx) = idx else {
        return Err(PlanError::NoPath {
            samples: built.samples,
            draws: built.draws,
            nodes: roadmap.nodes.len(),
            edges: roadmap.edges.len(),
            footprint,
            same_region: regions::same_region(world, footprint, start, goal),
        });
    };
    let raw_path: Vec<[f64; 2]> = idx.iter().map(|&i| roadmap.nodes[i]).collect();
    let path = corners::round_corners(&col, &smooth::smooth(&col, &raw_path));
    Ok(Plan {
        length: path_length(&path),
        roadmap,
        raw_path,
        path,
        samples_tried: built.samples,
        draws: built.draws,
        footprint,
    })
}

pub use crate::io::write_atomic;

/// Save a PNG atomically (temp name in the same directory + rename).
pub fn write_png_atomic(path: &Path, img: &image::RgbImage) -> std::io::Result<()> {
    crate::io::write_png(path, img)
}

/// `path.csv`: header `x,y`, one row per waypoint.
pub fn path_csv(path: &[[f64; 2]]) -> String {
    let mut s = String::from("x,y\n");
    for p in path {
        s.push_str(&format!("{},{}\n", p[0], p[1]));
    }
    s
}

/// `slipwatch plan`: returns the process exit code.
pub fn plan_command(scenario: &Path, out: Option<&Path>) -> u8 {
    match plan_command_inner(scenario, out) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {e}");
            1
        }
    }
}

fn plan_command_inner(scenario: &Path, out: Option<&Path>) -> Result<(), String> {
    let ls = LoadedScenario::from_path(scenario).map_err(|e| e.to_string())?;
    let world = World::build(&ls).map_err(|e| e.to_string())?;
    let s = &ls.scenario;
    let t0 = Instant::now();
    let plan = plan(s, &world).map_err(|e| format!("{}: {e}", scenario.display()))?;
    let took = t0.elapsed();
    let dir = out
        .map(Path::to_path_buf)
        .unwrap_or_else(|| Path::new("out").join(&s.name));
    std::fs::create_dir_all(&dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let png = dir.join("roadmap.png");
    write_png_atomic(&png, &render_roadmap(&world, &plan, s))
        .map_err(|e| format!("cannot write {}: {e}", png.display()))?;
    let csv = dir.join("path.csv");
    write_atomic(&csv, path_csv(&plan.path).as_bytes())
        .map_err(|e| format!("cannot write {}: {e}", csv.display()))?;
    println!(
        "planned {}: path length {:.2} m ({} waypoints, raw {:.2} m), roadmap {} nodes, {} edges, \
         {} samples ({} draws), {:.1} ms",
        s.name,
        plan.length,
        plan.path.len(),
        path_length(&plan.raw_path),
        plan.roadmap.nodes.len(),
        plan.roadmap.edges.len(),
        plan.samples_tried,
        plan.draws,
        took.as_secs_f64() * 1e3
    );
    println!("wrote {} and {}", png.display(), csv.display());
    Ok(())
}
