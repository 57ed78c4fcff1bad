//! Path planning: a Probabilistic Roadmap (PRM / PRM*) over the occupancy
//! map, an any-angle query on the roadmap, taut-string post-processing and a
//! timed trajectory.
//!
//! The paper plans with a PRM (its Fig. 3); this module reproduces that and
//! explains failures. Pipeline of [`Planner::new`] (and [`plan`]):
//!
//! 0. [`prep`]: the map's preprocessing for the footprint, once per map
//!    ([`MapPrep`], shared by every run of a sweep and every replan through
//!    [`Planner::with_prep`] / [`plan_with`]): the collider, and one exact
//!    distance transform giving the narrow-passage nodes and the cell classes
//!    of the grid search.
//! 1. [`collision`]: the footprint (`robot.radius + planner.clearance`) against
//!    the merged obstacle rectangles as parry2d cuboids; edges are swept
//!    (capsule) checks, so no obstacle can be stepped over.
//! 2. [`prm`]: every passage node of the map ([`passages`]: medial-axis nodes
//!    of gaps up to [`passages::WIDE`] footprint radii wider than the
//!    footprint, spaced by the gap's width, with flank nodes through
//!    doorways; up to [`prm::max_seeds`]) on top of `planner.samples` uniform
//!    samples in free space from `stream(seed, "planner")`, so the roadmap
//!    grows with the map's passage count; k nearest neighbours via a kiddo
//!    k-d tree (k fixed, or PRM*'s k(n) = ⌈e·(1 + 1/d)·ln n⌉; passage nodes
//!    try [`prm::SEED_K_FACTOR`] × k), union-find components. The full budget
//!    is used unless `planner.stop_when_connected`.
//! 3. [`astar::lazy_theta_star`] (any-angle, so the route is chosen by
//!    near-taut lengths) and [`astar::astar`] on the roadmap, each then pulled
//!    taut ([`taut`]: corner cutting and pulling against the inflated
//!    obstacles); the shorter wins; then [`corners`] (sharp corners replaced
//!    by collision-checked arcs). Every segment is a swept check, so the
//!    footprint + clearance of the roadmap edges is kept.
//! 4. When the roadmap leaves start and goal apart, the last resort is
//!    [`gridsearch`]: exact A* over the grid's cells on the same collider. It
//!    finds the path ([`Plan::grid_fallback`]; `roadmap.png` draws it cyan in
//!    a cyan frame and `slipwatch plan` says so), or proves that start and
//!    goal are not connected for the footprint: then [`PlanError::NoPath`]
//!    says that plainly, with no advice to raise the samples.
//! 5. [`trajectory`]: the polyline as a timed reference.
//!
//! [`Planner::replan`] reuses the roadmap after a fault: it drops the nodes and
//! edges that keep-out circles cover, links the robot's position in, re-queries
//! (growing a copy of the roadmap — uniform and bridge-test samples, up to
//! [`prm::GROWTH_CAP`] × `samples` — if the zones cut every route) and, when
//! the robot stands inside a zone, first leaves it by the shortest straight way.

pub mod astar;
pub mod collision;
pub mod corners;
pub mod gridsearch;
pub mod passages;
pub mod prep;
pub mod prm;
pub mod render;
pub mod smooth;
pub mod taut;
pub mod trajectory;
pub mod unionfind;

pub use collision::{Circle, Collider};
pub use prep::MapPrep;
pub use render::render_roadmap;
pub use trajectory::{RefState, Trajectory};

use crate::scenario::{PlannerKind, Scenario};
use crate::world::World;
use std::fmt;
use std::path::Path;
use std::sync::Arc;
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
    /// Any-angle search path over roadmap nodes, start..goal (a replan that had to
    /// leave a zone first starts with its `from`).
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
    /// The roadmap left start and goal apart and the path comes from the grid
    /// search ([`gridsearch`]), the last resort; its vertices were added to the roadmap.
    pub grid_fallback: bool,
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
    /// Planner settings (or replan inputs) that cannot work.
    BadParams(String),
    /// A replan's `from` lies in a keep-out zone or too close to an obstacle, and no
    /// straight way out is free even for the bare robot disc.
    NoExit {
        at: [f64; 2],
        /// The bare robot radius the way out was checked with, m.
        radius: f64,
    },
    /// The goal lies inside a keep-out zone given to a replan.
    GoalInZone { goal: [f64; 2], zone: Circle },
    /// No route from a replan's `from` around the keep-out zones.
    NoReplan {
        from: [f64; 2],
        zones: usize,
        samples: usize,
        nodes: usize,
    },
    /// The roadmap did not connect start and goal.
    NoPath {
        samples: usize,
        draws: usize,
        nodes: usize,
        edges: usize,
        footprint: f64,
        /// From the grid search ([`gridsearch`]): `Some(false)` = not connected for
        /// the footprint, `None` = start or goal cannot reach a free cell.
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
            PlanError::NoExit { at, radius } => write!(
                f,
                "replanning from ({:.3}, {:.3}): the robot stands in a keep-out zone or an \
                 obstacle's clearance, and no straight way out is free for the robot disc \
                 (radius {radius:.3} m) within {ESCAPE_MAX} m",
                at[0], at[1]
            ),
            PlanError::GoalInZone { goal, zone } => write!(
                f,
                "replanning: task.goal ({:.3}, {:.3}) lies in the keep-out zone at ({:.3}, {:.3}) \
                 of radius {:.3} m (plus the footprint), so no route can reach it",
                goal[0], goal[1], zone.center[0], zone.center[1], zone.radius
            ),
            PlanError::NoReplan {
                from,
                zones,
                samples,
                nodes,
            } => write!(
                f,
                "replanning: no path from ({:.3}, {:.3}) to task.goal around {zones} keep-out \
                 zone(s), after growing the roadmap by {samples} samples to {nodes} nodes and a \
                 search over every grid cell: the zones close every route for the footprint",
                from[0], from[1]
            ),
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
                        "start and goal are not connected in the map inflated by the footprint \
                         (a search over every grid cell found no way) — no planner can connect \
                         them; move task.start/task.goal or reduce robot.radius/planner.clearance"
                    ),
                    Some(true) => write!(
                        f,
                        "start and goal are in the same free region of the map inflated by the \
                         footprint, yet no route for it was found"
                    ),
                    None => write!(
                        f,
                        "start or goal has no free grid cell within two cells that it can reach \
                         in a straight line (it hugs an obstacle at the map's resolution); move it \
                         away from the wall or reduce robot.radius/planner.clearance"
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
    Planner::new(s, world).map(Planner::into_plan)
}

/// As [`plan`] with the map's preprocessing already done (`prep` must be for
/// `world` and the footprint `robot.radius + planner.clearance`).
pub fn plan_with(s: &Scenario, world: &World, prep: &Arc<MapPrep>) -> Result<Plan, PlanError> {
    Planner::with_prep(s, world, Arc::clone(prep)).map(Planner::into_plan)
}

/// The map's preprocessing for scenario `s` on `world`, to share between runs that plan
/// on the same map and footprint ([`Planner::with_prep`]); `None` when `s`'s planner
/// settings or the map are unusable (planning then reports why).
pub fn prep_for(s: &Scenario, world: &World) -> Option<Arc<MapPrep>> {
    let footprint = check_params(s).ok()?;
    MapPrep::new(world, footprint).ok().map(Arc::new)
}

/// Longest straight way out of a keep-out zone [`Planner::replan`] looks for, m.
pub const ESCAPE_MAX: f64 = 5.0;
/// Directions tried for the way out (besides straight away from each zone's centre).
const ESCAPE_DIRECTIONS: usize = 72;

/// A roadmap built once for a scenario, queried at the start ([`Planner::plan`])
/// and again from wherever the robot is, around keep-out zones ([`Planner::replan`]).
pub struct Planner {
    /// The map's preprocessing: footprint checker (robot.radius + planner.clearance
    /// against the map and `[planner] avoid`), passage nodes, grid cell classes.
    prep: Arc<MapPrep>,
    /// The bare robot radius, for the way out of a zone.
    robot_radius: f64,
    cfg: prm::PrmConfig,
    seed: u64,
    goal: [f64; 2],
    roadmap: Roadmap,
    initial: Plan,
}

/// Check the planner settings of `s`; the footprint radius.
fn check_params(s: &Scenario) -> Result<f64, PlanError> {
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
    Ok(s.robot.radius + p.clearance)
}

impl Planner {
    /// Build the roadmap for `s` on `world` and plan from `task.start` to `task.goal`.
    pub fn new(s: &Scenario, world: &World) -> Result<Planner, PlanError> {
        let footprint = check_params(s)?;
        Self::with_prep(s, world, Arc::new(MapPrep::new(world, footprint)?))
    }

    /// As [`Planner::new`], reusing the map's preprocessing (built once per map
    /// and footprint with [`MapPrep::new`], shared by every run and replan).
    ///
    /// The roadmap gets every narrow-passage node of the map (up to
    /// [`prm::max_seeds`]) on top of the `planner.samples` uniform samples.
    /// When it leaves start and goal apart, the grid search over the same
    /// collider ([`gridsearch::search`]) is the last resort: it finds the path
    /// ([`Plan::grid_fallback`]; its vertices join the roadmap for replans) or
    /// proves that start and goal are not connected for the footprint.
    pub fn with_prep(
        s: &Scenario,
        world: &World,
        prep: Arc<MapPrep>,
    ) -> Result<Planner, PlanError> {
        let footprint = check_params(s)?;
        let p = &s.planner;
        if prep.footprint() != footprint
            || prep.mask().w != world.grid.width
            || prep.mask().h != world.grid.height
        {
            return Err(PlanError::BadParams(format!(
                "the map preprocessing was built for a footprint of {:.3} m on a {} × {} grid, \
                 not {footprint:.3} m on {} × {}",
                prep.footprint(),
                prep.mask().w,
                prep.mask().h,
                world.grid.width,
                world.grid.height
            )));
        }
        let col = prep.collider();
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
        let cfg = prm::PrmConfig::new(
            p.kind == PlannerKind::PrmStar,
            p.samples,
            p.neighbors,
            p.stop_when_connected,
        );
        let seeds = &prep.passages()[..prep.passages().len().min(prm::max_seeds(p.samples))];
        let mut rng = crate::rng::stream(s.seed, "planner");
        // The initial build does not grow: the grid search is the better last resort.
        let build_cfg = prm::PrmConfig {
            max_samples: cfg.samples,
            ..cfg
        };
        let built = prm::build(col, start, goal, seeds, &build_cfg, &mut rng);
        let mut roadmap = Roadmap {
            nodes: built.nodes,
            edges: built.edges,
        };
        let query = built
            .connected
            .then(|| query(col, &roadmap.nodes, &roadmap.edges, 0, 1))
            .flatten();
        let (raw_path, path, grid_fallback) = match query {
            Some((raw, path)) => (raw, path, false),
            None => {
                let no_path = |same_region| PlanError::NoPath {
                    samples: built.samples,
                    draws: built.draws,
                    nodes: roadmap.nodes.len(),
                    edges: roadmap.edges.len(),
                    footprint,
                    same_region,
                };
                let raw =
                    match gridsearch::search(prep.mask(), col, start, goal, prep.mask_complete()) {
                        gridsearch::GridResult::Path(raw) => raw,
                        gridsearch::GridResult::Disconnected => return Err(no_path(Some(false))),
                        gridsearch::GridResult::Unlinked => return Err(no_path(None)),
                    };
                add_chain(&mut roadmap, &raw);
                let path = finish(col, &raw);
                (raw, path, true)
            }
        };
        let initial = Plan {
            length: path_length(&path),
            roadmap: roadmap.clone(),
            raw_path,
            path,
            samples_tried: built.samples,
            draws: built.draws,
            footprint,
            grid_fallback,
        };
        Ok(Planner {
            prep,
            robot_radius: s.robot.radius,
            cfg,
            seed: s.seed,
            goal,
            roadmap,
            initial,
        })
    }

    /// The plan from `task.start`.
    pub fn plan(&self) -> Plan {
        self.initial.clone()
    }

    /// The plan from `task.start`, consuming the planner.
    pub fn into_plan(self) -> Plan {
        self.initial
    }

    /// The map preprocessing this planner plans on (its collider: the map and the
    /// `[planner] avoid` zones for the footprint).
    pub fn prep(&self) -> &Arc<MapPrep> {
        &self.prep
    }

    /// The roadmap built at the start.
    pub fn roadmap(&self) -> &Roadmap {
        &self.roadmap
    }

    /// Plan again from `from` to `task.goal`, keeping the footprint out of the
    /// `avoid` circles (as obstacles: the footprint may not overlap them). The
    /// roadmap built at the start is reused: nodes and edges the circles cover
    /// are dropped, `from` is linked to its nearest remaining nodes, and only if
    /// that leaves `from` and the goal apart is a copy grown (as in [`prm`], from
    /// `stream(seed, "planner.replan")`), and if that fails too the grid search
    /// around the circles decides ([`Plan::grid_fallback`]). If `from` is not free (inside a
    /// circle, or within the clearance of an obstacle) the path starts with the
    /// shortest straight way out that keeps the footprint's clearance from the walls
    /// (crossing only the circles), or failing any, that the bare robot disc can drive; `Plan.path`
    /// then begins at `from`, and its first segment is the only one that enters
    /// a circle. Deterministic in (scenario, `from`, `avoid`).
    pub fn replan(&self, from: [f64; 2], avoid: &[Circle]) -> Result<Plan, PlanError> {
        let bad = |z: &Circle| {
            !(z.center[0].is_finite() && z.center[1].is_finite() && z.radius.is_finite())
                || z.radius < 0.0
        };
        if let Some(z) = avoid.iter().find(|z| bad(z)) {
            return Err(PlanError::BadParams(format!(
                "replanning: keep-out zone {z:?} needs a finite centre and a radius ≥ 0"
            )));
        }
        if !(from[0].is_finite() && from[1].is_finite()) {
            return Err(PlanError::BadParams(format!(
                "replanning: position {from:?} is not finite"
            )));
        }
        let col = self.prep.collider().with_keep_out(avoid);
        let r = col.radius();
        if let Some(zone) = avoid.iter().find(|z| z.hits_point(self.goal, r)) {
            return Err(PlanError::GoalInZone {
                goal: self.goal,
                zone: *zone,
            });
        }
        let (start, lead) = if col.point_free(from) {
            (from, None)
        } else {
            (
                self.way_out(&col, from, avoid, ExitPrefs::default())?,
                Some(from),
            )
        };
        // The roadmap without what the circles cover.
        let rm = &self.roadmap;
        let covered = |p: [f64; 2]| avoid.iter().any(|z| z.hits_point(p, r));
        let edges: Vec<(usize, usize)> = rm
            .edges
            .iter()
            .copied()
            .filter(|&(a, b)| {
                !avoid
                    .iter()
                    .any(|z| z.hits_segment(rm.nodes[a], rm.nodes[b], r))
            })
            .collect();
        let mut prm = prm::Prm::from_graph(rm.nodes.clone(), edges);
        let s = prm.add_node(start);
        // Link `start` to its k nearest uncovered nodes (among the 3k nearest tried).
        let k = if self.cfg.star {
            prm::k_star(prm.nodes.len())
        } else {
            self.cfg.k
        };
        let mut near: Vec<(f64, usize)> = (0..s)
            .filter(|&i| !covered(rm.nodes[i]))
            .map(|i| {
                (
                    (rm.nodes[i][0] - start[0]).hypot(rm.nodes[i][1] - start[1]),
                    i,
                )
            })
            .collect();
        near.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut linked = 0;
        for &(_, i) in near.iter().take(3 * k) {
            if linked >= k {
                break;
            }
            linked += usize::from(prm.link(&col, i, s));
        }
        let base = prm.nodes.len();
        if !prm.connected(s, 1) {
            let mut rng = crate::rng::stream(self.seed, "planner.replan");
            prm.grow_until_connected(&col, (s, 1), base, &self.cfg, &mut rng);
        }
        let grown = prm.nodes.len() - base;
        let found = prm
            .connected(s, 1)
            .then(|| query(&col, &prm.nodes, &prm.edges, s, 1))
            .flatten();
        // The grid search around the zones is the last resort here too.
        let (found, grid_fallback) = match found {
            Some(f) => (Some(f), false),
            None => {
                let grid = gridsearch::search(
                    self.prep.mask(),
                    &col,
                    start,
                    self.goal,
                    self.prep.mask_complete(),
                );
                match grid {
                    gridsearch::GridResult::Path(raw) => {
                        let path = finish(&col, &raw);
                        (Some((raw, path)), true)
                    }
                    _ => (None, false),
                }
            }
        };
        let Some((mut raw_path, mut path)) = found else {
            return Err(PlanError::NoReplan {
                from,
                zones: avoid.len(),
                samples: grown,
                nodes: prm.nodes.len(),
            });
        };
        if let Some(f) = lead {
            raw_path.insert(0, f);
            path.insert(0, f);
        }
        Ok(Plan {
            length: path_length(&path),
            roadmap: Roadmap {
                nodes: prm.nodes,
                edges: prm.edges,
            },
            raw_path,
            path,
            samples_tried: self.initial.samples_tried + grown,
            draws: self.initial.draws + prm.draws,
            footprint: self.initial.footprint,
            grid_fallback,
        })
    }

    /// The nearest point where the footprint is free of obstacles and zones, reached
    /// from `from` by a straight segment the footprint drives clear of the walls, or
    /// failing any such direction, one the bare robot disc can drive.
    ///
    /// `prefs` ranks the ways out within a rank by their length plus the turn to face
    /// them, and adds a direction to try (the defaults rank by length alone).
    fn way_out(
        &self,
        col: &Collider,
        from: [f64; 2],
        avoid: &[Circle],
        prefs: ExitPrefs,
    ) -> Result<[f64; 2], PlanError> {
        let bare = self.prep.collider().with_radius(self.robot_radius);
        let no_exit = PlanError::NoExit {
            at: from,
            radius: self.robot_radius,
        };
        if !bare.point_free(from) {
            return Err(no_exit);
        }
        let r = col.radius();
        // Straight away from each zone's centre (the shortest way out of one disc), then a fan.
        let mut dirs: Vec<f64> = avoid
            .iter()
            .filter(|z| z.hits_point(from, r))
            .filter(|z| (from[0] - z.center[0]).hypot(from[1] - z.center[1]) > 1e-9)
            .map(|z| libm::atan2(from[1] - z.center[1], from[0] - z.center[0]))
            .collect();
        if let Some(t) = prefs.toward {
            dirs.insert(0, libm::atan2(t[1] - from[1], t[0] - from[0]));
        }
        let turn = |h: f64| {
            prefs.heading.map_or(0.0, |th| {
                prefs.turn_cost * crate::model::wrap_angle(h - th).abs()
            })
        };
        dirs.extend(
            (0..ESCAPE_DIRECTIONS)
                .map(|i| i as f64 * std::f64::consts::TAU / ESCAPE_DIRECTIONS as f64),
        );
        const STEP: f64 = 0.02;
        // A way out the footprint drives with its clearance from the walls (only the
        // zones are crossed) beats any the bare disc needs: the bare-disc lead ran
        // 6 mm past walls on depot and the TurtleBot3 sandbox. Rank 0: clear of the
        // walls for the footprint, 1: for the bare disc only.
        let walls = self.prep.collider();
        let mut best: Option<(u8, f64, [f64; 2])> = None;
        for h in dirs {
            let u = [libm::cos(h), libm::sin(h)];
            let at = |t: f64| [from[0] + t * u[0], from[1] + t * u[1]];
            let extra = turn(h);
            let limit = best.map_or(
                ESCAPE_MAX,
                |b| {
                    if b.0 == 0 { b.1 - extra } else { ESCAPE_MAX }
                },
            );
            // First free step along the ray, then bisect down to 1 mm.
            let mut t = STEP;
            while t <= limit && !col.point_free(at(t)) {
                t += STEP;
            }
            if t > limit {
                continue;
            }
            let (mut lo, mut hi) = (t - STEP, t);
            while hi - lo > 1e-3 {
                let mid = 0.5 * (lo + hi);
                if col.point_free(at(mid)) {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            let exit = at(hi);
            if col.point_free(exit) && bare.segment_free(from, exit) {
                let rank = u8::from(!walls.segment_free(from, exit));
                if best.is_none_or(|b| (rank, hi + extra) < (b.0, b.1)) {
                    best = Some((rank, hi + extra, exit));
                }
            }
        }
        best.map(|b| b.2).ok_or(no_exit)
    }

    /// The straight way out of the keep-out zones `avoid` for a robot at `from`: the
    /// end of the segment, or `None` when the footprint there is already clear of them
    /// (and of the walls). The one way out used by [`Planner::replan`] and by the
    /// supervisor's replan (`run::replan`), ranked as `prefs` says.
    pub fn way_out_of(
        &self,
        from: [f64; 2],
        avoid: &[Circle],
        prefs: ExitPrefs,
    ) -> Result<Option<[f64; 2]>, PlanError> {
        let col = self.prep.collider().with_keep_out(avoid);
        if col.point_free(from) {
            return Ok(None);
        }
        self.way_out(&col, from, avoid, prefs).map(Some)
    }
}

/// How [`Planner::way_out_of`] ranks the ways out of a zone (the default: the shortest).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ExitPrefs {
    /// The robot's heading: a way out costs its length plus `turn_cost` per radian of
    /// turn to face it (turning in place on a slick floor is slow and slips).
    pub heading: Option<f64>,
    /// Metres per radian of turn, with `heading`.
    pub turn_cost: f64,
    /// Also try straight towards this point (where the floor last gripped), first.
    pub toward: Option<[f64; 2]>,
}

type Polyline = Vec<[f64; 2]>;

/// A free polyline pulled taut, its sharp corners rounded.
fn finish(col: &Collider, raw: &[[f64; 2]]) -> Polyline {
    corners::round_corners(col, &taut::pull_taut(col, raw))
}

/// Add the grid search's free polyline (start = node 0 … goal = node 1) to the
/// roadmap as a chain of nodes and edges, so replans can use it.
fn add_chain(rm: &mut Roadmap, raw: &[[f64; 2]]) {
    let n = raw.len();
    let mut prev = 0;
    for (k, &p) in raw.iter().enumerate().skip(1) {
        let id = if k == n - 1 {
            1
        } else {
            rm.nodes.push(p);
            rm.nodes.len() - 1
        };
        rm.edges.push((prev.min(id), prev.max(id)));
        prev = id;
    }
}

/// Query `from → to` on a roadmap, post-processed: (raw node path, final path).
///
/// Two candidates, each pulled taut: the any-angle route (Lazy Theta*, which
/// compares routes by near-taut lengths but, as it never reopens a node whose
/// assumed line of sight failed, can settle for a worse one) and the exact
/// shortest roadmap route (A*). The shorter final path wins.
fn query(
    col: &Collider,
    nodes: &[[f64; 2]],
    edges: &[(usize, usize)],
    from: usize,
    to: usize,
) -> Option<(Polyline, Polyline)> {
    let finish = |idx: Vec<usize>| {
        let raw: Vec<[f64; 2]> = idx.iter().map(|&i| nodes[i]).collect();
        let path = finish(col, &raw);
        (raw, path)
    };
    let theta = astar::lazy_theta_star(nodes, edges, from, to, col).map(finish);
    let graph = astar::astar(nodes, edges, from, to).map(finish);
    match (theta, graph) {
        (Some(a), Some(b)) => Some(if path_length(&b.1) < path_length(&a.1) {
            b
        } else {
            a
        }),
        (a, b) => a.or(b),
    }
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
    use crate::scenario::validate;
    let joined = |errors: Vec<crate::scenario::ConfigError>| {
        errors
            .iter()
            .map(|e| e.to_string())
            .collect::<Vec<_>>()
            .join("\nerror: ")
    };
    // What `check` refuses (a name that is no folder name, a budget over the limits)
    // is refused here too, before anything is written.
    let ls = validate::load(scenario).map_err(joined)?;
    let (world, report) = validate::validate(&ls).map_err(joined)?;
    validate::print_warnings(&report.warnings);
    let s = &ls.scenario;
    let t0 = Instant::now();
    let plan = plan(s, &world).map_err(|e| format!("{}: {e}", scenario.display()))?;
    let took = t0.elapsed();
    let dir = out
        .map(Path::to_path_buf)
        .unwrap_or_else(|| Path::new("out").join(&s.name));
    let keep: Vec<std::path::PathBuf> = crate::scenario::inputs_read().into_keys().collect();
    let owned = crate::io::folder::take(
        &dir,
        &crate::io::Claim {
            kind: crate::io::Kind::Run,
            command: "plan",
            outputs: &["roadmap.png", "path.csv"],
            keep: &keep,
        },
    )?;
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
    if plan.grid_fallback {
        println!(
            "the roadmap left start and goal apart: the path comes from the grid search \
             (last resort; cyan in roadmap.png)"
        );
    }
    owned.settle()?;
    println!("wrote {} and {}", png.display(), csv.display());
    Ok(())
}
