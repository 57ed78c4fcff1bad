//! Free regions of the grid inflated by the footprint, for explaining a
//! failed plan: are start and goal in different free regions (no planner
//! could connect them) or in the same one (more samples might)?
//!
//! A cell is free for the footprint when its centre is farther than the
//! footprint radius from every blocked cell and from the map edge (a disc is
//! stamped around each blocked cell that borders free space). 4-connected
//! flood fill from the start cell then tells whether the goal's cell is
//! reachable. This is a diagnostic on a cell lattice, not a proof: a corridor
//! narrower than one cell of slack may be open in one and closed in the other.

use crate::world::World;
use std::collections::VecDeque;

/// Footprint-inflated free mask of the world's grid, row-major, row 0 at the bottom.
pub fn inflated_free(world: &World, radius: f64) -> Vec<bool> {
    let g = &world.grid;
    let (w, h) = (g.width, g.height);
    let res = g.resolution;
    let mut free = vec![true; w * h];
    let blocked = |i: usize, j: usize| world.blocked_cell(i, j);
    // Offsets (di, dj) of cells whose centre is within `radius` of a blocked
    // cell's square at offset 0: distance from a centre to a square.
    let r = (radius / res).ceil() as isize + 1;
    let mut stamp = Vec::new();
    for dj in -r..=r {
        for di in -r..=r {
            let dx = ((di.abs() as f64) - 0.5).max(0.0) * res;
            let dy = ((dj.abs() as f64) - 0.5).max(0.0) * res;
            if dx.hypot(dy) <= radius {
                stamp.push((di, dj));
            }
        }
    }
    for j in 0..h {
        for i in 0..w {
            if !blocked(i, j) {
                continue;
            }
            free[j * w + i] = false;
            let border = [(1isize, 0isize), (-1, 0), (0, 1), (0, -1)]
                .iter()
                .any(|&(a, b)| {
                    let (ni, nj) = (i as isize + a, j as isize + b);
                    ni >= 0
                        && nj >= 0
                        && (ni as usize) < w
                        && (nj as usize) < h
                        && !blocked(ni as usize, nj as usize)
                });
            if !border {
                continue;
            }
            for &(di, dj) in &stamp {
                let (ni, nj) = (i as isize + di, j as isize + dj);
                if ni >= 0 && nj >= 0 && (ni as usize) < w && (nj as usize) < h {
                    free[nj as usize * w + ni as usize] = false;
                }
            }
        }
    }
    // The map edge.
    for j in 0..h {
        for i in 0..w {
            let c = g.cell_center(i, j);
            let b = g.bounds();
            let e = (c[0] - b[0])
                .min(c[1] - b[1])
                .min(b[2] - c[0])
                .min(b[3] - c[1]);
            if e <= radius {
                free[j * w + i] = false;
            }
        }
    }
    free
}

/// Whether `a` and `b` lie in one 4-connected region of the inflated free mask.
/// `None` when either point's cell is not free in the mask.
pub fn same_region(world: &World, radius: f64, a: [f64; 2], b: [f64; 2]) -> Option<bool> {
    let g = &world.grid;
    let free = inflated_free(world, radius);
    let ca = g.world_to_cell(a[0], a[1])?;
    let cb = g.world_to_cell(b[0], b[1])?;
    let w = g.width;
    if !free[ca.1 * w + ca.0] || !free[cb.1 * w + cb.0] {
        return None;
    }
    let mut seen = vec![false; free.len()];
    let mut q = VecDeque::from([ca]);
    seen[ca.1 * w + ca.0] = true;
    while let Some((i, j)) = q.pop_front() {
        if (i, j) == cb {
            return Some(true);
        }
        let mut push = |ni: usize, nj: usize| {
            let k = nj * w + ni;
            if free[k] && !seen[k] {
                seen[k] = true;
                q.push_back((ni, nj));
            }
        };
        if i > 0 {
            push(i - 1, j);
        }
        if i + 1 < w {
            push(i + 1, j);
        }
        if j > 0 {
            push(i, j - 1);
        }
        if j + 1 < g.height {
            push(i, j + 1);
        }
    }
    Some(false)
}
