//! Probabilistic roadmap construction (PRM and PRM*).
//!
//! Start and goal are nodes 0 and 1. Samples are drawn uniformly in the free
//! box of the map (rejection: a sample whose footprint collides is discarded)
//! in batches; each new node is connected to its k nearest nodes, found with
//! a k-d tree (kiddo) or — the benchmark baseline — by brute force, when the
//! swept footprint along the edge is free ([`Collider::segment_free`]).
//! For PRM* k grows with the roadmap, k(n) = ⌈e·(1 + 1/d)·ln n⌉ with d = 2
//! (Karaman & Frazzoli 2011). A union-find tracks components so growth stops
//! as soon as start and goal are connected (or when `samples` nodes exist).

use super::collision::Collider;
use super::unionfind::UnionFind;
use crate::rng::Stream;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rand::RngExt;
use std::collections::HashSet;
use std::num::NonZero;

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
    /// Maximum number of samples (nodes besides start and goal).
    pub samples: usize,
    /// Fixed k for plain PRM.
    pub k: usize,
    /// Samples added per batch before checking connectivity.
    pub batch: usize,
    /// Stop as soon as start and goal share a component.
    pub stop_when_connected: bool,
    pub search: NeighborSearch,
}

impl PrmConfig {
    /// The batch size used by [`crate::plan::plan`]: a tenth of the budget, at least 25.
    pub fn default_batch(samples: usize) -> usize {
        (samples / 10).max(25)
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

/// Build a roadmap. `start` and `goal` must already be free.
pub fn build(
    col: &Collider,
    start: [f64; 2],
    goal: [f64; 2],
    cfg: &PrmConfig,
    rng: &mut Stream,
) -> Built {
    let b = col.inner_bounds();
    let mut nodes = vec![start, goal];
    let mut edges: Vec<(usize, usize)> = Vec::new();
    let mut seen: HashSet<(usize, usize)> = HashSet::new();
    let mut uf = UnionFind::new(2);
    let mut draws = 0usize;
    // Give up drawing when the free space is (nearly) empty.
    let max_draws = cfg.samples.saturating_mul(200).max(10_000);
    let mut connected = false;

    // Try the direct connection first: open maps need no samples at all.
    if col.segment_free(start, goal) {
        edges.push((0, 1));
        seen.insert((0, 1));
        uf.union(0, 1);
        connected = true;
    }
    let mut first_new = 0usize; // nodes[first_new..] still need connecting
    loop {
        if connected && cfg.stop_when_connected {
            break;
        }
        let sampled = nodes.len() - 2;
        if first_new > 0 && (sampled >= cfg.samples || draws >= max_draws) {
            break;
        }
        let want = cfg.batch.max(1).min(cfg.samples - sampled);
        let mut added = 0;
        while added < want && draws < max_draws {
            draws += 1;
            let p = [rng.random_range(b[0]..=b[2]), rng.random_range(b[1]..=b[3])];
            if col.point_free(p) {
                nodes.push(p);
                uf.push();
                added += 1;
            }
        }
        let k = if cfg.star { k_star(nodes.len()) } else { cfg.k };
        connect(
            col, &nodes, first_new, k, cfg.search, &mut edges, &mut seen, &mut uf,
        );
        first_new = nodes.len();
        connected = uf.connected(0, 1);
        if added == 0 {
            break;
        }
    }
    Built {
        samples: nodes.len() - 2,
        nodes,
        edges,
        draws,
        connected,
    }
}

/// Connect nodes `first_new..` to their k nearest neighbours among all nodes.
#[allow(clippy::too_many_arguments)]
fn connect(
    col: &Collider,
    nodes: &[[f64; 2]],
    first_new: usize,
    k: usize,
    search: NeighborSearch,
    edges: &mut Vec<(usize, usize)>,
    seen: &mut HashSet<(usize, usize)>,
    uf: &mut UnionFind,
) {
    if k == 0 || nodes.len() < 2 {
        return;
    }
    let want = (k + 1).min(nodes.len()); // the node itself comes back too
    let tree = match search {
        NeighborSearch::KdTree => ImmutableKdTree::<f64, 2>::new_from_slice(nodes).ok(),
        NeighborSearch::BruteForce => None,
    };
    let mut nbrs: Vec<(f64, usize)> = Vec::with_capacity(nodes.len());
    for q in first_new..nodes.len() {
        nbrs.clear();
        match &tree {
            Some(t) => {
                let n = NonZero::new(want).expect("want ≥ 1");
                for r in t
                    .query(&nodes[q])
                    .nearest_n::<SquaredEuclidean<f64>>(n)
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
            let key = (p.min(q), p.max(q));
            if !seen.insert(key) {
                continue;
            }
            if col.segment_free(nodes[p], nodes[q]) {
                edges.push(key);
                uf.union(p, q);
            }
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
            star: false,
            samples: 300,
            k: 8,
            batch: 300,
            stop_when_connected: false,
            search,
        };
        let mut r1 = crate::rng::stream(1, "planner");
        let mut r2 = crate::rng::stream(1, "planner");
        let a = build(
            &col,
            [1.0, 1.0],
            [9.0, 1.0],
            &cfg(NeighborSearch::KdTree),
            &mut r1,
        );
        let b = build(
            &col,
            [1.0, 1.0],
            [9.0, 1.0],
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
