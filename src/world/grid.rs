//! The occupancy grid with ROS map_server semantics.
//!
//! Cells hold map_server occupancy values: 0 (free) … 100 (occupied), −1
//! unknown. Internally row 0 is the *bottom* row (min y), so cell `(i, j)`
//! spans `origin + [i, i+1) × [j, j+1)` cells; the image's row 0 (top) is
//! flipped on load.

use crate::scenario::UnknownAs;

/// What a cell is for physics and planning.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cell {
    Free,
    Occupied,
    Unknown,
}

/// Occupancy value of an unknown cell.
pub const UNKNOWN: i8 = -1;
/// Occupancy value of a certainly occupied cell.
pub const OCCUPIED: i8 = 100;

/// An axis-aligned rectangle of cells, `[i0, i1) × [j0, j1)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CellRect {
    pub i0: usize,
    pub j0: usize,
    pub i1: usize,
    pub j1: usize,
}

#[derive(Debug, Clone, PartialEq)]
pub struct OccupancyGrid {
    pub width: usize,
    pub height: usize,
    /// Metres per cell.
    pub resolution: f64,
    /// World position of the lower-left corner of cell (0, 0).
    pub origin: [f64; 2],
    /// Row-major, row 0 at the bottom.
    pub values: Vec<i8>,
}

impl OccupancyGrid {
    /// A grid of `width × height` cells all set to `value`.
    pub fn filled(
        width: usize,
        height: usize,
        resolution: f64,
        origin: [f64; 2],
        value: i8,
    ) -> Self {
        Self {
            width,
            height,
            resolution,
            origin,
            values: vec![value; width * height],
        }
    }

    pub fn value(&self, i: usize, j: usize) -> i8 {
        self.values[j * self.width + i]
    }

    pub fn set(&mut self, i: usize, j: usize, v: i8) {
        self.values[j * self.width + i] = v;
    }

    pub fn cell(&self, i: usize, j: usize) -> Cell {
        match self.value(i, j) {
            v if v < 0 => Cell::Unknown,
            OCCUPIED => Cell::Occupied,
            _ => Cell::Free,
        }
    }

    /// Whether the cell blocks motion, counting unknown cells as `unknown` says.
    pub fn blocked(&self, i: usize, j: usize, unknown: UnknownAs) -> bool {
        match self.cell(i, j) {
            Cell::Occupied => true,
            Cell::Unknown => unknown == UnknownAs::Occupied,
            Cell::Free => false,
        }
    }

    pub fn width_m(&self) -> f64 {
        self.width as f64 * self.resolution
    }

    pub fn height_m(&self) -> f64 {
        self.height as f64 * self.resolution
    }

    /// World bounds `[min_x, min_y, max_x, max_y]`.
    pub fn bounds(&self) -> [f64; 4] {
        [
            self.origin[0],
            self.origin[1],
            self.origin[0] + self.width_m(),
            self.origin[1] + self.height_m(),
        ]
    }

    pub fn contains(&self, x: f64, y: f64) -> bool {
        let b = self.bounds();
        x >= b[0] && y >= b[1] && x < b[2] && y < b[3]
    }

    /// The cell containing world point (x, y), if inside the map.
    pub fn world_to_cell(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let fi = ((x - self.origin[0]) / self.resolution).floor();
        let fj = ((y - self.origin[1]) / self.resolution).floor();
        (fi >= 0.0 && fj >= 0.0 && fi < self.width as f64 && fj < self.height as f64)
            .then_some((fi as usize, fj as usize))
    }

    /// World position of the centre of cell (i, j).
    pub fn cell_center(&self, i: usize, j: usize) -> [f64; 2] {
        [
            self.origin[0] + (i as f64 + 0.5) * self.resolution,
            self.origin[1] + (j as f64 + 0.5) * self.resolution,
        ]
    }

    /// Counts of (free, occupied, unknown) cells.
    pub fn counts(&self) -> (usize, usize, usize) {
        let mut c = (0, 0, 0);
        for &v in &self.values {
            match v {
                v if v < 0 => c.2 += 1,
                OCCUPIED => c.1 += 1,
                _ => c.0 += 1,
            }
        }
        c
    }

    /// Blocked cells merged into few rectangles: horizontal runs per row, then
    /// runs with the same span stacked over consecutive rows. Used for rapier
    /// colliders, parry obstacles and rendering instead of one shape per cell.
    pub fn blocked_rects(&self, unknown: UnknownAs) -> Vec<CellRect> {
        let mut done: Vec<CellRect> = Vec::new();
        // Open rectangles keyed by their span, growing upward.
        let mut open: Vec<CellRect> = Vec::new();
        for j in 0..self.height {
            let mut runs = Vec::new();
            let mut i = 0;
            while i < self.width {
                if self.blocked(i, j, unknown) {
                    let s = i;
                    while i < self.width && self.blocked(i, j, unknown) {
                        i += 1;
                    }
                    runs.push((s, i));
                } else {
                    i += 1;
                }
            }
            let mut next_open = Vec::with_capacity(runs.len());
            let mut k = 0;
            for r in open.drain(..) {
                while k < runs.len() && runs[k].0 < r.i0 {
                    next_open.push(CellRect {
                        i0: runs[k].0,
                        j0: j,
                        i1: runs[k].1,
                        j1: j + 1,
                    });
                    k += 1;
                }
                if k < runs.len() && runs[k] == (r.i0, r.i1) {
                    next_open.push(CellRect { j1: j + 1, ..r });
                    k += 1;
                } else {
                    done.push(r);
                }
            }
            for &(s, e) in &runs[k..] {
                next_open.push(CellRect {
                    i0: s,
                    j0: j,
                    i1: e,
                    j1: j + 1,
                });
            }
            next_open.sort_by_key(|r| r.i0);
            open = next_open;
        }
        done.extend(open);
        done
    }

    /// World rectangle `[min_x, min_y, max_x, max_y]` of a cell rectangle.
    pub fn rect_world(&self, r: &CellRect) -> [f64; 4] {
        let res = self.resolution;
        [
            self.origin[0] + r.i0 as f64 * res,
            self.origin[1] + r.j0 as f64 * res,
            self.origin[0] + r.i1 as f64 * res,
            self.origin[1] + r.j1 as f64 * res,
        ]
    }

    /// Distance from (x, y) to the nearest blocked cell (or the map edge),
    /// searching up to `max` metres; `max` when nothing is closer.
    pub fn obstacle_distance(&self, x: f64, y: f64, max: f64, unknown: UnknownAs) -> f64 {
        let b = self.bounds();
        let mut best = max
            .min(x - b[0])
            .min(y - b[1])
            .min(b[2] - x)
            .min(b[3] - y)
            .max(0.0);
        let res = self.resolution;
        let r = (max / res).ceil() as isize + 1;
        let ci = ((x - self.origin[0]) / res).floor() as isize;
        let cj = ((y - self.origin[1]) / res).floor() as isize;
        for j in (cj - r).max(0)..=(cj + r).min(self.height as isize - 1) {
            for i in (ci - r).max(0)..=(ci + r).min(self.width as isize - 1) {
                if self.blocked(i as usize, j as usize, unknown) {
                    let x0 = self.origin[0] + i as f64 * res;
                    let y0 = self.origin[1] + j as f64 * res;
                    let dx = (x0 - x).max(0.0).max(x - (x0 + res));
                    let dy = (y0 - y).max(0.0).max(y - (y0 + res));
                    best = best.min(dx.hypot(dy));
                }
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid_from(rows_top_down: &[&str]) -> OccupancyGrid {
        let h = rows_top_down.len();
        let w = rows_top_down[0].len();
        let mut g = OccupancyGrid::filled(w, h, 1.0, [0.0, 0.0], 0);
        for (r, row) in rows_top_down.iter().enumerate() {
            for (i, c) in row.chars().enumerate() {
                let v = match c {
                    '#' => OCCUPIED,
                    '?' => UNKNOWN,
                    _ => 0,
                };
                g.set(i, h - 1 - r, v);
            }
        }
        g
    }

    #[test]
    fn merged_rects_cover_exactly_the_blocked_cells() {
        let g = grid_from(&["##..#", "##.?#", "..###", "#...."]);
        for unknown in [UnknownAs::Occupied, UnknownAs::Free] {
            let rects = g.blocked_rects(unknown);
            let mut cover = vec![0u8; g.width * g.height];
            for r in &rects {
                for j in r.j0..r.j1 {
                    for i in r.i0..r.i1 {
                        cover[j * g.width + i] += 1;
                    }
                }
            }
            for j in 0..g.height {
                for i in 0..g.width {
                    assert_eq!(
                        cover[j * g.width + i],
                        g.blocked(i, j, unknown) as u8,
                        "cell {i},{j}"
                    );
                }
            }
            assert!(rects.len() < 9, "{} rects", rects.len());
        }
    }

    #[test]
    fn world_cell_round_trip_and_distance() {
        let g = grid_from(&["....", "..#.", "...."]);
        assert_eq!(g.world_to_cell(2.5, 1.5), Some((2, 1)));
        assert_eq!(g.world_to_cell(-0.1, 1.0), None);
        assert_eq!(g.cell_center(2, 1), [2.5, 1.5]);
        let d = g.obstacle_distance(0.5, 1.5, 5.0, UnknownAs::Occupied);
        assert!((d - 0.5).abs() < 1e-12, "{d}"); // map edge at x = 0
        let d = g.obstacle_distance(1.5, 1.5, 5.0, UnknownAs::Occupied);
        assert!((d - 0.5).abs() < 1e-12, "{d}");
    }
}
