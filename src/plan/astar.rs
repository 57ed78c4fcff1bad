//! A* search on the roadmap graph, Euclidean edge costs and heuristic
//! (admissible and consistent, so the first time the goal is popped its
//! path is shortest on the roadmap).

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
    let mut adj: Vec<Vec<usize>> = vec![Vec::new(); n];
    for &(a, b) in edges {
        adj[a].push(b);
        adj[b].push(a);
    }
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
}
