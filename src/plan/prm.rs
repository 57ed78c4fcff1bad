//! Probabilistic roadmap construction (PRM and PRM*).
//!
//! Start and goal are nodes 0 and 1. Given seeds (narrow-passage nodes,
//! [`super::passages`]) come first; then `samples` free samples drawn
//! uniformly in the free box of the map (rejection: a
//! sample whose footprint collides is discarded); each new node is connected
//! to its k nearest nodes, found with a k-d tree (kiddo) or — the benchmark
//! baseline — by brute force, when the swept footprint along the edge is free
//! ([`Collider::segment_free`]). For PRM* k grows with the roadmap,
//! k(n) = ⌈e·(1 + 1/d)·ln n⌉ with d = 2 (Karaman & Frazzoli 2011). A
//! union-find tracks components.
//!
//! Growth stops early (batches of [`PrmConfig::batch`]) only when
//! `stop_when_connected` is set. If start and goal are still apart once the
//! budget is used, the roadmap can keep growing, up to
//! [`PrmConfig::max_samples`] (by default [`GROWTH_CAP`] × `samples`; the
//! planner's first build sets it to `samples`, as its last resort is the grid
//! search), with half of the new samples from the bridge test (Hsu et al.
//! 2003: two blocked points a Gaussian step apart whose midpoint is free —
//! such midpoints lie in narrow passages, where uniform samples rarely land).
//!
//! [`Prm`] is the resumable graph state, so a replan can continue growing a
//! copy of the roadmap under extra keep-out zones.

use super::collision::Collider;
use super::unionfind::UnionFind;
use crate::rng::Stream;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};
use std::collections::HashSet;
use std::hash::{BuildHasherDefault, Hasher};
use std::num::NonZero;

/// When start and goal are apart at the budget, growth continues up to this many × `samples`.
pub const GROWTH_CAP: usize = 8;
/// Every n-th sample while growing because start and goal are apart comes from
/// the bridge test. (The budget itself is uniform: a quarter of it from the
/// bridge test made paths longer on depot and planning 5–9× slower on warehouse.)
const GROWTH_BRIDGE_PERIOD: usize = 2;
/// Standard deviation of the bridge test's step, in footprint radii.
const BRIDGE_SIGMA: f64 = 2.5;

/// How the k nearest neighbours are found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NeighborSearch {
    /// kiddo k-d tree, rebuilt once per batch.
    KdTree,
    /// Brute force over all nodes (the baseline).
    BruteForce,
}

/// Roadmap construction settings.
#[derive(Debug, Clone, Copy)]
pub struct PrmConfig {
    /// Use k(n) = ⌈e·(1 + 1/d)·ln n⌉ instead of a fixed k.
    pub star: bool,
    /// Roadmap size: samples drawn (nodes besides start and goal) unless stopped early.
    pub samples: usize,
    /// Fixed k for plain PRM.
    pub k: usize,
    /// Samples added per batch before checking connectivity (with `stop_when_connected`).
    pub batch: usize,
    /// Stop as soon as start and goal share a component.
    pub stop_when_connected: bool,
    /// Cap on the samples while start and goal are still apart after `samples`.
    pub max_samples: usize,
    pub search: NeighborSearch,
}

impl PrmConfig {
    /// Settings for a budget of `samples`: one batch (or tenths of it when
    /// stopping early), growth cap [`GROWTH_CAP`] × `samples`, k-d tree.
    pub fn new(star: bool, samples: usize, k: usize, stop_when_connected: bool) -> PrmConfig {
        PrmConfig {
            star,
            samples,
            k,
            batch: if stop_when_connected {
                Self::default_batch(samples)
            } else {
                samples.max(1)
            },
            stop_when_connected,
            max_samples: samples.saturating_mul(GROWTH_CAP),
            search: NeighborSearch::KdTree,
        }
    }

    /// The batch size when stopping early: a tenth of the budget, at least 25.
    pub fn default_batch(samples: usize) -> usize {
        (samples / 10).max(25)
    }

    fn k_for(&self, n: usize) -> usize {
        if self.star { k_star(n) } else { self.k }
    }
}

/// k of PRM* for a roadmap of `n` nodes in d = 2 dimensions.
pub fn k_star(n: usize) -> usize {
    let d = 2.0;
    let n = n.max(2) as f64;
    (std::f64::consts::E * (1.0 + 1.0 / d) * n.ln()).ceil() as usize
}

/// A built roadmap with its bookkeeping.
#[derive(Debug, Clone)]
pub struct Built {
    pub nodes: Vec<[f64; 2]>,
    pub edges: Vec<(usize, usize)>,
    /// Free samples added (excluding start and goal).
    pub samples: usize,
    /// Random draws, including rejected ones.
    pub draws: usize,
    /// Whether start (0) and goal (1) are connected.
    pub connected: bool,
}

fn d2(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)
}

/// A multiply-rotate hash for node index pairs (as rustc's FxHash): the set of
/// checked pairs needs no protection from chosen keys, and SipHash was 9 % of a
/// warm plan. Only membership is asked, so the roadmap does not depend on it.
#[derive(Debug, Clone, Copy, Default)]
pub struct PairHasher(u64);

impl Hasher for PairHasher {
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(u64::from(b));
        }
    }

    fn write_u64(&mut self, n: u64) {
        self.0 = (self.0.rotate_left(5) ^ n).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }

    fn write_usize(&mut self, n: usize) {
        self.write_u64(n as u64);
    }

    fn finish(&self) -> u64 {
        self.0
    }
}

/// Roadmap under construction: nodes, edges, components.
#[derive(Debug, Clone)]
pub struct Prm {
    pub nodes: Vec<[f64; 2]>,
    pub edges: Vec<(usize, usize)>,
    /// Node pairs already checked (edge or not).
    seen: HashSet<(usize, usize), BuildHasherDefault<PairHasher>>,
    uf: UnionFind,
    /// Random draws so far, including rejected ones.
    pub draws: usize,
    /// `nodes[first_new..]` still need connecting.
    first_new: usize,
    /// `nodes[2..seed_end]` are passage seeds, linked to [`SEED_K_FACTOR`] × k neighbours.
    seed_end: usize,
}

/// Passage seeds try this many times k nearest neighbours: a doorway node's
/// nearest are mostly its own chain and flanks, and the rooms it joins need
/// links too (the door-to-door routes across a room).
pub const SEED_K_FACTOR: usize = 3;

impl Prm {
    /// A roadmap from nodes and (already checked) edges.
    pub fn from_graph(nodes: Vec<[f64; 2]>, edges: Vec<(usize, usize)>) -> Prm {
        let mut uf = UnionFind::new(nodes.len());
        for &(a, b) in &edges {
            uf.union(a, b);
        }
        Prm {
            first_new: nodes.len(),
            seed_end: 0,
            seen: edges.iter().copied().collect(),
            nodes,
            edges,
            uf,
            draws: 0,
        }
    }

    pub fn connected(&mut self, a: usize, b: usize) -> bool {
        self.uf.connected(a, b)
    }

    /// Add a node without edges; returns its index.
    pub fn add_node(&mut self, p: [f64; 2]) -> usize {
        self.nodes.push(p);
        self.uf.push()
    }

    /// Add edge a–b if the swept footprint along it is free; whether it was added.
    pub fn link(&mut self, col: &Collider, a: usize, b: usize) -> bool {
        let key = (a.min(b), a.max(b));
        if a == b || !self.seen.insert(key) || !col.segment_free(self.nodes[a], self.nodes[b]) {
            return false;
        }
        self.edges.push(key);
        self.uf.union(a, b);
        true
    }

    /// Draw up to `want` free samples, every `bridge_period`-th from the bridge test
    /// (0: none); returns how many.
    fn sample(
        &mut self,
        col: &Collider,
        want: usize,
        bridge_period: usize,
        max_draws: usize,
        rng: &mut Stream,
    ) -> usize {
        let b = col.inner_bounds();
        let sigma = BRIDGE_SIGMA * col.radius();
        let mut added = 0;
        while added < want && self.draws < max_draws {
            self.draws += 1;
            let p = [rng.random_range(b[0]..=b[2]), rng.random_range(b[1]..=b[3])];
            let q = if bridge_period > 0 && added % bridge_period == bridge_period - 1 {
                // Bridge test: p blocked, a Gaussian step away blocked, midpoint free.
                if col.point_free(p) {
                    continue;
                }
                let (zx, zy): (f64, f64) = (StandardNormal.sample(rng), StandardNormal.sample(rng));
                let p2 = [p[0] + sigma * zx, p[1] + sigma * zy];
                if col.point_free(p2) {
                    continue;
                }
                [0.5 * (p[0] + p2[0]), 0.5 * (p[1] + p2[1])]
            } else {
                p
            };
            if col.point_free(q) {
                self.add_node(q);
                added += 1;
            }
        }
        added
    }

    /// Connect the nodes added since the last call to their k nearest neighbours.
    fn connect_new(&mut self, col: &Collider, cfg: &PrmConfig) {
        let k = cfg.k_for(self.nodes.len());
        connect(self, col, self.first_new, k, cfg.search);
        self.first_new = self.nodes.len();
    }

    /// Grow (uniform + bridge samples, batches of `samples / 2`) until nodes `a`
    /// and `b` are connected or `cfg.max_samples` samples exist beyond `base`.
    pub fn grow_until_connected(
        &mut self,
        col: &Collider,
        (a, b): (usize, usize),
        base: usize,
        cfg: &PrmConfig,
        rng: &mut Stream,
    ) {
        let max_draws = max_draws(cfg);
        let batch = (cfg.samples / 2).max(25);
        while !self.connected(a, b) && self.draws < max_draws {
            let sampled = self.nodes.len() - base;
            if sampled >= cfg.max_samples {
                break;
            }
            let want = batch.min(cfg.max_samples - sampled);
            let added = self.sample(col, want, GROWTH_BRIDGE_PERIOD, max_draws, rng);
            self.connect_new(col, cfg);
            if added == 0 {
                break;
            }
        }
    }
}

/// Give up drawing when the free space is (nearly) empty.
fn max_draws(cfg: &PrmConfig) -> usize {
    cfg.max_samples
        .max(cfg.samples)
        .saturating_mul(200)
        .max(10_000)
}

/// Most narrow-passage seeds the planner gives [`build`] for a budget of
/// `samples`: [`SEEDS_PER_SAMPLE`] × `samples`, at least [`MIN_SEED_CAP`].
/// They come on top of the uniform samples, so the roadmap grows with the
/// map's passage count; the cap only bounds the build time on huge maps
/// (where the grid search still guarantees a path).
pub fn max_seeds(samples: usize) -> usize {
    samples.saturating_mul(SEEDS_PER_SAMPLE).max(MIN_SEED_CAP)
}

/// Passage seeds per uniform sample, at most (see [`max_seeds`]).
pub const SEEDS_PER_SAMPLE: usize = 4;
/// Passage seeds allowed whatever the budget (see [`max_seeds`]).
pub const MIN_SEED_CAP: usize = 500;

/// Build a roadmap. `start` and `goal` must already be free. `seeds` (e.g.
/// [`super::passages::passage_nodes`]) become nodes first where free; the
/// `cfg.samples` uniform samples come on top of them.
pub fn build(
    col: &Collider,
    start: [f64; 2],
    goal: [f64; 2],
    seeds: &[[f64; 2]],
    cfg: &PrmConfig,
    rng: &mut Stream,
) -> Built {
    let mut prm = Prm::from_graph(vec![start, goal], Vec::new());
    // Try the direct connection first: open maps need no samples for connectivity.
    prm.link(col, 0, 1);
    for &p in seeds {
        if col.point_free(p) {
            prm.add_node(p);
        }
    }
    let seeded = prm.nodes.len();
    prm.seed_end = seeded;
    let max_draws = max_draws(cfg);
    // The budget: `samples` uniform samples (batches only matter for the early stop).
    loop {
        if cfg.stop_when_connected && prm.connected(0, 1) {
            break;
        }
        let sampled = prm.nodes.len() - seeded;
        if sampled >= cfg.samples || prm.draws >= max_draws {
            break;
        }
        let want = cfg.batch.max(1).min(cfg.samples - sampled);
        let added = prm.sample(col, want, 0, max_draws, rng);
        prm.connect_new(col, cfg);
        if added == 0 {
            break;
        }
    }
    // Still apart: keep growing, into narrow passages too.
    prm.grow_until_connected(col, (0, 1), seeded, cfg, rng);
    let connected = prm.connected(0, 1);
    Built {
        samples: prm.nodes.len() - 2,
        draws: prm.draws,
        nodes: prm.nodes,
        edges: prm.edges,
        connected,
    }
}

/// Connect nodes `first_new..` to their k nearest neighbours among all nodes.
fn connect(prm: &mut Prm, col: &Collider, first_new: usize, k: usize, search: NeighborSearch) {
    let n = prm.nodes.len();
    if k == 0 || n < 2 || first_new >= n {
        return;
    }
    let want = (k + 1).min(n); // the node itself comes back too
    let want_seed = (SEED_K_FACTOR * k + 1).min(n);
    let tree = match search {
        NeighborSearch::KdTree => ImmutableKdTree::<f64, 2>::new_from_slice(&prm.nodes).ok(),
        NeighborSearch::BruteForce => None,
    };
    let mut nbrs: Vec<(f64, usize)> = Vec::with_capacity(n);
    for q in first_new..n {
        nbrs.clear();
        let want = if (2..prm.seed_end).contains(&q) {
            want_seed
        } else {
            want
        };
        let nodes = &prm.nodes;
        match &tree {
            Some(t) => {
                let m = NonZero::new(want).expect("want ≥ 1");
                for r in t
                    .query(&nodes[q])
                    .nearest_n::<SquaredEuclidean<f64>>(m)
                    .execute()
                {
                    nbrs.push((r.distance, r.item as usize));
                }
            }
            None => {
                nbrs.extend(nodes.iter().enumerate().map(|(i, &p)| (d2(p, nodes[q]), i)));
                if want < nbrs.len() {
                    nbrs.select_nth_unstable_by(want - 1, |a, b| {
                        a.0.total_cmp(&b.0).then(a.1.cmp(&b.1))
                    });
                    nbrs.truncate(want);
                }
                nbrs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            }
        }
        for &(dist2, p) in nbrs.iter() {
            if p == q || dist2 == 0.0 {
                continue;
            }
            prm.link(col, p, q);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn k_star_grows_logarithmically() {
        // e·1.5·ln 500 = 25.34 → 26
        assert_eq!(k_star(500), 26);
        assert!(k_star(4000) > k_star(500));
    }

    #[test]
    fn kd_tree_and_brute_force_agree_on_an_open_map() {
        let col = Collider::from_rects(&[[4.0, 0.0, 5.0, 8.0]], [0.0, 0.0, 10.0, 10.0], 0.2);
        let cfg = |search| PrmConfig {
            search,
            ..PrmConfig::new(false, 300, 8, false)
        };
        let mut r1 = crate::rng::stream(1, "planner");
        let mut r2 = crate::rng::stream(1, "planner");
        let a = build(
            &col,
            [1.0, 1.0],
            [9.0, 1.0],
            &[],
            &cfg(NeighborSearch::KdTree),
            &mut r1,
        );
        let b = build(
            &col,
            [1.0, 1.0],
            [9.0, 1.0],
            &[],
            &cfg(NeighborSearch::BruteForce),
            &mut r2,
        );
        assert_eq!(a.nodes, b.nodes);
        let (mut ea, mut eb) = (a.edges.clone(), b.edges.clone());
        ea.sort();
        eb.sort();
        assert_eq!(ea, eb);
        assert!(a.connected);
    }
}
