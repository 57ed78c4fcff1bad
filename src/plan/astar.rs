//! Searches on the roadmap graph, Euclidean edge costs and heuristic.
//!
//! [`astar`]: plain A* (admissible and consistent heuristic, so the first
//! time the goal is popped its path is shortest on the roadmap).
//!
//! [`lazy_theta_star`]: Lazy Theta* (Nash, Koenig & Tovey 2010), the planner's
//! query. A node's parent may be any earlier node it sees (checked with the
//! swept footprint), not only a graph neighbour, so path costs are close to
//! true straight-line lengths instead of the roadmap's zig-zag. That matters
//! for *which side* of an obstacle the path takes: A* compares routes by
//! their zig-zag lengths, whose noise (10–30 %) can exceed the difference
//! between two routes; Theta* compares them nearly taut. The line-of-sight
//! check is lazy: assumed when a node is reached, checked once when it is
//! expanded (falling back to the best expanded graph neighbour), so the
//! search costs about one swept check per expanded node.

use super::collision::Collider;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

#[derive(PartialEq)]
struct Open {
    f: f64,
    node: usize,
}
impl Eq for Open {}
impl Ord for Open {
    fn cmp(&self, o: &Self) -> Ordering {
        // Min-heap on f; ties broken by node index for determinism.
        o.f.total_cmp(&self.f).then_with(|| o.node.cmp(&self.node))
    }
}
impl PartialOrd for Open {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// Shortest roadmap path `from → to` as node indices, if one exists.
pub fn astar(
    nodes: &[[f64; 2]],
    edges: &[(usize, usize)],
    from: usize,
    to: usize,
) -> Option<Vec<usize>> {
    let n = nodes.len();
    let adj = adjacency(n, edges);
    let mut g = vec![f64::INFINITY; n];
    let mut prev = vec![usize::MAX; n];
    let mut closed = vec![false; n];
    let mut open = BinaryHeap::new();
    g[from] = 0.0;
    open.push(Open {
        f: dist(nodes[from], nodes[to]),
        node: from,
    });
    while let Some(Open { node, .. }) = open.pop() {
        if closed[node] {
            continue;
        }
        if node == to {
            let mut path = vec![to];
            let mut c = to;
            while c != from {
                c = prev[c];
                path.push(c);
            }
            path.reverse();
            return Some(path);
        }
        closed[node] = true;
        for &m in &adj[node] {
            let ng = g[node] + dist(nodes[node], nodes[m]);
            if ng < g[m] {
                g[m] = ng;
                prev[m] = node;
                open.push(Open {
                    f: ng + dist(nodes[m], nodes[to]),
                    node: m,
                });
            }
        }
    }
    None
}

fn adjacency(n: usize, edges: &[(usize, usize)]) -> Vec<Vec<usize>> {
    let mut adj: Vec<Vec<usize>> = vec![Vec::new(); n];
    for &(a, b) in edges {
        adj[a].push(b);
        adj[b].push(a);
    }
    adj
}

/// Any-angle shortest path `from → to` over the roadmap: node indices where
/// each consecutive pair is a roadmap edge or a segment `col` found free.
pub fn lazy_theta_star(
    nodes: &[[f64; 2]],
    edges: &[(usize, usize)],
    from: usize,
    to: usize,
    col: &Collider,
) -> Option<Vec<usize>> {
    let n = nodes.len();
    let adj = adjacency(n, edges);
    let h = |i: usize| dist(nodes[i], nodes[to]);
    let mut g = vec![f64::INFINITY; n];
    let mut parent = vec![usize::MAX; n];
    let mut closed = vec![false; n];
    let mut open = BinaryHeap::new();
    g[from] = 0.0;
    parent[from] = from;
    open.push(Open {
        f: h(from),
        node: from,
    });
    while let Some(Open { node, .. }) = open.pop() {
        if closed[node] {
            continue;
        }
        // Set the vertex: the assumed line of sight from the parent, or the best
        // expanded neighbour (the one that reached `node` is one of them).
        let p = parent[node];
        if p != node && !col.segment_free(nodes[p], nodes[node]) {
            let best = adj[node]
                .iter()
                .filter(|&&m| closed[m])
                .map(|&m| (g[m] + dist(nodes[m], nodes[node]), m))
                .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            let Some((gb, m)) = best else { continue };
            g[node] = gb;
            parent[node] = m;
        }
        if node == to {
            let mut path = vec![to];
            let mut c = to;
            while c != from {
                c = parent[c];
                path.push(c);
            }
            path.reverse();
            return Some(path);
        }
        closed[node] = true;
        let p = parent[node];
        for &m in &adj[node] {
            if closed[m] {
                continue;
            }
            let ng = g[p] + dist(nodes[p], nodes[m]);
            if ng < g[m] {
                g[m] = ng;
                parent[m] = p;
                open.push(Open {
                    f: ng + h(m),
                    node: m,
                });
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_shorter_of_two_routes() {
        // 0 → 2 → 1 (short) vs 0 → 3 → 1 (long)
        let nodes = [[0.0, 0.0], [2.0, 0.0], [1.0, 0.5], [1.0, 3.0], [9.0, 9.0]];
        let edges = [(0, 2), (2, 1), (0, 3), (3, 1)];
        assert_eq!(astar(&nodes, &edges, 0, 1), Some(vec![0, 2, 1]));
        assert_eq!(astar(&nodes, &edges, 0, 4), None);
    }

    #[test]
    fn theta_star_skips_visible_nodes_and_respects_obstacles() {
        // A zig-zag chain 0 → 2 → 3 → 4 → 1 along y ≈ 0 in open space: Theta* goes straight.
        let open = Collider::from_rects(&[], [-1.0, -5.0, 11.0, 5.0], 0.2);
        let nodes = [[0.0, 0.0], [10.0, 0.0], [2.5, 1.0], [5.0, -1.0], [7.5, 1.0]];
        let edges = [(0, 2), (2, 3), (3, 4), (1, 4)];
        assert_eq!(astar(&nodes, &edges, 0, 1), Some(vec![0, 2, 3, 4, 1]));
        assert_eq!(
            lazy_theta_star(&nodes, &edges, 0, 1, &open),
            Some(vec![0, 1])
        );
        // A wall between x = 4.5 and 5.5 below y = 0.5: the path must pass over (3, 4 here
        // are moved above it) and every hop must be free.
        let wall = Collider::from_rects(&[[4.5, -5.0, 5.5, 0.5]], [-1.0, -5.0, 11.0, 5.0], 0.2);
        let nodes = [[0.0, 0.0], [10.0, 0.0], [3.0, 1.5], [5.0, 1.5], [7.0, 1.5]];
        let edges = [(0, 2), (2, 3), (3, 4), (1, 4)];
        let p = lazy_theta_star(&nodes, &edges, 0, 1, &wall).expect("path");
        assert_eq!((p[0], p[p.len() - 1]), (0, 1));
        for w in p.windows(2) {
            assert!(wall.segment_free(nodes[w[0]], nodes[w[1]]), "{p:?}");
        }
        assert!(p.len() < 5, "{p:?}");
    }
}
