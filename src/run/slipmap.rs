//! The slip map: what the robot has learned about the floor, cell by cell.
//!
//! A grid (its own resolution, [`RESOLUTION`] by default) holding, per cell, the
//! log-odds that the floor there is slippery and bounds on its friction μ. It is an
//! occupancy grid in the classic sense (log-odds per cell, evidence added as it comes,
//! cells independent given the evidence) with one addition, a *spatial prior*:
//! slippery floor comes in patches, so a cell next to a cell known to be slippery
//! starts out risky rather than at the floor's base rate [`P0`]. A Gaussian-process
//! slip map (Angelova et al.'s rover slip prediction) would model the same
//! correlation, but it needs continuous slip measurements at many places; what a
//! wheeled robot indoors has is binary and sparse (the floor gripped, or the detector
//! said it did not), which a log-odds grid takes directly, and the prior's kernel plays
//! the part of the GP's covariance ([`CORR_LEN`]).
//!
//! Evidence (all of it from the robot's own estimate, commands and detector, at the
//! wheels' contact points):
//! - **grip**: a step driven normally (the detector's statistic did not rise) says
//!   the cells under the wheels gripped, more strongly the more acceleration the
//!   robot demanded ([`SlipMap::grip`]); a cell where the floor delivered the robot's
//!   full acceleration ([`SlipMap::full_grip_mu`]) is proven grippy and is never
//!   marked slippery: slip evidence located there is taken as mislocated.
//! - **slip**: once a fault is diagnosed as the floor, the steps whose statistic
//!   rose before the alarm and the slide that followed say the cells under the wheels
//!   are slippery, with μ at most the largest acceleration the floor gave over g
//!   ([`SlipMap::slip`]).
//!
//! The risk of a cell ([`SlipMap::risk`]) is its posterior with the spatial prior in
//! place of the base rate: `sigmoid(logit(max(P0, prior)) + evidence)`, where
//! `prior = PRIOR_PEAK · exp(−d² / 2 CORR_LEN²)` of the nearest slippery cell at
//! distance `d` (within [`PRIOR_REACH`]). So a neighbour of slip stays risky until
//! it is driven on (its grip evidence pulls the risk down) — or proven by full grip.
//!
//! Saved as a map_server map ([`SlipMap::to_files`]: `slip_map.yaml` + `slip_map.pgm`,
//! mode `raw`): each pixel is the cell's posterior P(slippery) in percent (0…100),
//! `0` only for proven-grippy cells, `255` for cells with no evidence. In `raw` mode
//! map_server reads the pixel as the occupancy itself, so the file is also a Nav2
//! keep-out mask (100 = lethal). A run starts from one with `[planner] slip_map`.
//! Beside it, `slip_map_mu.yaml` + `slip_map_mu.pgm` (same grid, mode `raw`) hold the
//! upper bound on each cell's μ in thousandths (1…254), 255 where no slip bounds it; a
//! run started from a saved map reads only `slip_map.pgm` (its bounds start afresh).

use crate::plan::collision::Circle;
use crate::sim::G;
use crate::world::OccupancyGrid;
use std::collections::BTreeMap;

/// Cell size of a fresh map, m.
pub const RESOLUTION: f64 = 0.2;
/// Prior P(slippery) of a cell nothing is known about (the floor's base rate).
pub const P0: f64 = 0.02;
/// Log-odds added per wheel per step of confirmed slip: one step marks a cell slippery
/// (the diagnosis has already confirmed the floor), unless much grip says otherwise.
const SLIP_L: f64 = 4.5;
/// Log-odds taken off per wheel per step of normal driving: a base for any step, and
/// up to `GRIP_DEMAND_L` more as the demanded acceleration reaches the robot's full.
const GRIP_BASE_L: f64 = 0.1;
const GRIP_DEMAND_L: f64 = 0.6;
/// Evidence log-odds are kept within ±this (a cell can always change its mind).
const L_CLAMP: f64 = 8.0;
/// The spatial prior: peak P(slippery) next to a slippery cell, correlation length and
/// cut-off distance, m.
pub const PRIOR_PEAK: f64 = 0.9;
pub const CORR_LEN: f64 = 0.6;
pub const PRIOR_REACH: f64 = 1.2;
/// Risk at or above which the planner keeps the footprint out of a cell.
pub const HARD_RISK: f64 = 0.5;
/// Risk at or above which the planner keeps out of a cell when a route exists anyway.
pub const SOFT_RISK: f64 = 0.2;
/// Tiers a replan falls back to when no route keeps out of the cells of risk ≥
/// [`HARD_RISK`], before keeping out of the slippery cells only: rings of the spatial
/// prior ≈ 0.43 m and ≈ 0.2 m wide. Without them a ring closing a narrow passage (a
/// door next to a learned patch) sent the route hugging the learned cells, onto the
/// unlearned rest of the patch.
pub const FALLBACK_RISK: [f64; 2] = [0.7, 0.85];
/// Posterior above which a cell counts as slippery (the map "learned" it).
pub const SLIPPERY: f64 = 0.5;
/// Fraction of the robot's acceleration limit the floor must deliver for full grip.
const FULL_GRIP_FRACTION: f64 = 0.8;
/// Pixel value of a cell with no evidence in the saved image.
pub const PGM_UNKNOWN: u8 = 255;

/// What one cell knows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cell {
    /// Evidence log-odds of "slippery" (the prior not included).
    pub evidence: f64,
    /// Largest μ the floor is known to have delivered here (0: none).
    pub mu_lo: f64,
    /// Smallest upper bound on μ from slip here (∞: none).
    pub mu_hi: f64,
}

impl Default for Cell {
    fn default() -> Self {
        Cell {
            evidence: 0.0,
            mu_lo: 0.0,
            mu_hi: f64::INFINITY,
        }
    }
}

/// The slip map (see the module docs).
#[derive(Debug, Clone)]
pub struct SlipMap {
    origin: [f64; 2],
    res: f64,
    /// μ at or above which a cell is proven grippy.
    full_grip_mu: f64,
    /// Sparse cells, ordered (deterministic iteration).
    cells: BTreeMap<(i64, i64), Cell>,
}

fn logit(p: f64) -> f64 {
    (p / (1.0 - p)).ln()
}

fn sigmoid(l: f64) -> f64 {
    1.0 / (1.0 + (-l).exp())
}

impl SlipMap {
    /// An empty map with cells of `res` m aligned to `origin`, for a robot whose
    /// trajectory accelerates at up to `max_accel` m/s².
    pub fn new(origin: [f64; 2], res: f64, max_accel: f64) -> SlipMap {
        SlipMap {
            origin,
            res,
            full_grip_mu: FULL_GRIP_FRACTION * max_accel / G,
            cells: BTreeMap::new(),
        }
    }

    /// A map started from a saved one (`slip_map.pgm` read as a raw map_server grid:
    /// values 0…100 are P(slippery) in percent, anything else no evidence).
    pub fn from_grid(g: &OccupancyGrid, max_accel: f64) -> SlipMap {
        let mut m = SlipMap::new(g.origin, g.resolution, max_accel);
        for j in 0..g.height {
            for i in 0..g.width {
                let v = g.value(i, j);
                if !(0..=100).contains(&v) {
                    continue;
                }
                let c = g.cell_center(i, j);
                let key = m.key(c);
                let cell = if v == 0 {
                    Cell {
                        evidence: -L_CLAMP,
                        mu_lo: m.full_grip_mu,
                        mu_hi: f64::INFINITY,
                    }
                } else {
                    let p = (f64::from(v) / 100.0).clamp(0.001, 0.999);
                    Cell {
                        evidence: (logit(p) - logit(P0)).clamp(-L_CLAMP, L_CLAMP),
                        ..Cell::default()
                    }
                };
                m.cells.insert(key, cell);
            }
        }
        m
    }

    /// The map a run of `s` on `world` starts from: the saved one `[planner] slip_map`
    /// names, else an empty one aligned with the world's grid.
    pub fn for_run(s: &crate::scenario::Scenario, world: &crate::world::World) -> SlipMap {
        match &world.slip_map {
            Some(g) => SlipMap::from_grid(g, s.task.max_accel),
            None => SlipMap::new(world.grid.origin, RESOLUTION, s.task.max_accel),
        }
    }

    /// Cell size, m.
    pub fn resolution(&self) -> f64 {
        self.res
    }

    /// μ at or above which a cell is proven grippy.
    pub fn full_grip_mu(&self) -> f64 {
        self.full_grip_mu
    }

    fn key(&self, p: [f64; 2]) -> (i64, i64) {
        (
            ((p[0] - self.origin[0]) / self.res).floor() as i64,
            ((p[1] - self.origin[1]) / self.res).floor() as i64,
        )
    }

    fn center(&self, k: (i64, i64)) -> [f64; 2] {
        [
            self.origin[0] + (k.0 as f64 + 0.5) * self.res,
            self.origin[1] + (k.1 as f64 + 0.5) * self.res,
        ]
    }

    /// The cell at `p`, if anything is known there.
    pub fn cell(&self, p: [f64; 2]) -> Option<&Cell> {
        self.cells.get(&self.key(p))
    }

    /// A step driven normally at contact point `p`, the robot demanding `demand` m/s²:
    /// grip evidence, weighted by the demand against the robot's full acceleration.
    pub fn grip(&mut self, p: [f64; 2], demand: f64) {
        if !(p[0].is_finite() && p[1].is_finite() && demand.is_finite()) {
            return;
        }
        let full = self.full_grip_mu * G;
        let w = GRIP_BASE_L + GRIP_DEMAND_L * (demand / full).clamp(0.0, 1.0);
        let k = self.key(p);
        let c = self.cells.entry(k).or_default();
        c.evidence = (c.evidence - w).max(-L_CLAMP);
        c.mu_lo = c.mu_lo.max(demand / G);
    }

    /// A step of confirmed slip at contact point `p`, the floor having given at most
    /// `mu_hi` · g. Ignored on a proven-grippy cell (the evidence is mislocated there).
    pub fn slip(&mut self, p: [f64; 2], mu_hi: f64) {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return;
        }
        let full = self.full_grip_mu;
        let k = self.key(p);
        let c = self.cells.entry(k).or_default();
        if c.mu_lo >= full {
            return;
        }
        c.evidence = (c.evidence + SLIP_L).min(L_CLAMP);
        c.mu_hi = c.mu_hi.min(mu_hi);
    }

    /// P(slippery) of the cell at `p` from its own evidence (the base rate as prior).
    pub fn posterior(&self, p: [f64; 2]) -> f64 {
        self.cell(p).map_or(P0, |c| sigmoid(logit(P0) + c.evidence))
    }

    /// Whether the cell has been learned slippery.
    fn slippery(c: &Cell) -> bool {
        sigmoid(logit(P0) + c.evidence) > SLIPPERY
    }

    /// Keys (column, row) of the cells learned slippery, in order.
    pub fn slippery_keys(&self) -> Vec<(i64, i64)> {
        self.cells
            .iter()
            .filter(|(_, c)| Self::slippery(c))
            .map(|(k, _)| *k)
            .collect()
    }

    /// The cell with key `k` (column, row), if anything is known there.
    pub fn cell_at(&self, k: (i64, i64)) -> Option<&Cell> {
        self.cells.get(&k)
    }

    /// The lower-left corner of the cell with key `k`.
    pub fn cell_min(&self, k: (i64, i64)) -> [f64; 2] {
        [
            self.origin[0] + k.0 as f64 * self.res,
            self.origin[1] + k.1 as f64 * self.res,
        ]
    }

    /// Centres of the cells learned slippery.
    pub fn slippery_cells(&self) -> Vec<[f64; 2]> {
        self.cells
            .iter()
            .filter(|(_, c)| Self::slippery(c))
            .map(|(k, _)| self.center(*k))
            .collect()
    }

    /// Every cell whose risk is at least `min`, with its risk (see the module docs).
    pub fn risk(&self, min: f64) -> Vec<([f64; 2], f64)> {
        let reach = (PRIOR_REACH / self.res).ceil() as i64;
        // The spatial prior, pushed out from every slippery cell.
        let mut prior: BTreeMap<(i64, i64), f64> = BTreeMap::new();
        for (k, c) in &self.cells {
            if !Self::slippery(c) {
                continue;
            }
            for dj in -reach..=reach {
                for di in -reach..=reach {
                    let d = (di as f64).hypot(dj as f64) * self.res;
                    if d > PRIOR_REACH {
                        continue;
                    }
                    let p = PRIOR_PEAK * (-d * d / (2.0 * CORR_LEN * CORR_LEN)).exp();
                    let e = prior.entry((k.0 + di, k.1 + dj)).or_insert(0.0);
                    *e = e.max(p);
                }
            }
        }
        let mut keys: Vec<(i64, i64)> = prior.keys().copied().collect();
        keys.extend(self.cells.keys().copied());
        keys.sort_unstable();
        keys.dedup();
        keys.into_iter()
            .filter_map(|k| {
                let c = self.cells.get(&k).copied().unwrap_or_default();
                if c.mu_lo >= self.full_grip_mu {
                    return None;
                }
                let base = prior.get(&k).copied().unwrap_or(0.0).max(P0);
                let r = sigmoid(logit(base) + c.evidence);
                (r >= min).then(|| (self.center(k), r))
            })
            .collect()
    }

    /// What the views draw: every cell of risk at least [`SOFT_RISK`], with its risk
    /// and whether it is learned slippery.
    pub fn risk_view(&self) -> Vec<([f64; 2], f64, bool)> {
        self.risk(SOFT_RISK)
            .into_iter()
            .map(|(c, r)| (c, r, self.posterior(c) > SLIPPERY))
            .collect()
    }

    /// The map over `bounds` as an occupancy grid of map_server values (the pixels
    /// of the saved image: P(slippery) in percent, 0 proven grippy, −1 no evidence),
    /// row 0 at the bottom: the `/slip_map` topic of the Foxglove log.
    pub fn to_grid(&self, bounds: [f64; 4]) -> OccupancyGrid {
        let k0 = self.key([bounds[0], bounds[1]]);
        let k1 = self.key([bounds[2] - 1e-9, bounds[3] - 1e-9]);
        let w = (k1.0 - k0.0 + 1).max(1) as usize;
        let h = (k1.1 - k0.1 + 1).max(1) as usize;
        let mut g = OccupancyGrid::filled(w, h, self.res, self.cell_min(k0), -1);
        for j in 0..h {
            for i in 0..w {
                let k = (k0.0 + i as i64, k0.1 + j as i64);
                let v = self.pixel(self.cells.get(&k));
                g.values[j * w + i] = if v == PGM_UNKNOWN { -1 } else { v as i8 };
            }
        }
        g
    }

    /// The cells of risk at least `min` as planner keep-out circles (each cell's
    /// circumscribed circle): the view of the map the planner takes.
    pub fn keep_out(&self, min: f64) -> Vec<Circle> {
        let radius = self.res * std::f64::consts::FRAC_1_SQRT_2;
        self.risk(min)
            .into_iter()
            .map(|(center, _)| Circle { center, radius })
            .collect()
    }

    /// The nested keep-out tiers a replan plans around, strictest first (the first that
    /// leaves a route wins): risk ≥ [`SOFT_RISK`], ≥ [`HARD_RISK`], ≥ each of
    /// [`FALLBACK_RISK`], then the cells learned slippery (always avoided).
    pub fn tiers(&self) -> Vec<Vec<Circle>> {
        let mut t: Vec<Vec<Circle>> = [SOFT_RISK, HARD_RISK]
            .into_iter()
            .chain(FALLBACK_RISK)
            .map(|r| self.keep_out(r))
            .collect();
        t.push(self.slippery_keep_out());
        t
    }

    /// The cells learned slippery as keep-out circles (the least a route avoids).
    pub fn slippery_keep_out(&self) -> Vec<Circle> {
        let radius = self.res * std::f64::consts::FRAC_1_SQRT_2;
        self.slippery_cells()
            .into_iter()
            .map(|center| Circle { center, radius })
            .collect()
    }

    /// Whether `p` lies within `margin` of a slippery cell.
    pub fn near_slip(&self, p: [f64; 2], margin: f64) -> bool {
        let half = self.res / 2.0;
        self.slippery_cells().iter().any(|c| {
            let dx = ((p[0] - c[0]).abs() - half).max(0.0);
            let dy = ((p[1] - c[1]).abs() - half).max(0.0);
            dx.hypot(dy) <= margin
        })
    }

    /// The smallest μ bound of any slippery cell (∞ when none).
    pub fn min_mu_bound(&self) -> f64 {
        self.cells
            .values()
            .filter(|c| Self::slippery(c))
            .map(|c| c.mu_hi)
            .fold(f64::INFINITY, f64::min)
    }

    /// The pixel of a cell in the saved image (see the module docs).
    fn pixel(&self, c: Option<&Cell>) -> u8 {
        match c {
            None => PGM_UNKNOWN,
            Some(c) if c.mu_lo >= self.full_grip_mu => 0,
            Some(c) => {
                let p = sigmoid(logit(P0) + c.evidence);
                (100.0 * p).round().clamp(1.0, 100.0) as u8
            }
        }
    }

    /// The pixel of a cell in the saved μ image (see the module docs): the upper bound
    /// on μ in thousandths (1…254; 254 also for any bound above 0.254), 255 where no
    /// slip bounds it.
    fn mu_pixel(c: Option<&Cell>) -> u8 {
        match c {
            Some(c) if c.mu_hi.is_finite() => (1000.0 * c.mu_hi).round().clamp(1.0, 254.0) as u8,
            _ => PGM_UNKNOWN,
        }
    }

    /// The map over `bounds` (`[min_x, min_y, max_x, max_y]`, usually the world's) as
    /// `(yaml, pgm)` file contents; the yaml names the image `image_name`.
    pub fn to_files(
        &self,
        bounds: [f64; 4],
        image_name: &str,
    ) -> Result<(String, Vec<u8>), String> {
        self.image_files(bounds, image_name, &|c| self.pixel(c), &[
            "Slip map learned by slipwatch: each pixel is P(slippery) of its cell in percent",
            "(0 = proven grippy, 255 = no evidence). Start a run from it with [planner] slip_map.",
        ])
    }

    /// The μ bounds over `bounds` as `(yaml, pgm)` file contents (`slip_map_mu.*`).
    pub fn to_mu_files(
        &self,
        bounds: [f64; 4],
        image_name: &str,
    ) -> Result<(String, Vec<u8>), String> {
        self.image_files(bounds, image_name, &Self::mu_pixel, &[
            "Friction bounds of the slip map learned by slipwatch: each pixel is the upper bound",
            "on the cell's mu in thousandths (1..254), 255 where no slip bounds it.",
        ])
    }

    fn image_files(
        &self,
        bounds: [f64; 4],
        image_name: &str,
        pixel: &dyn Fn(Option<&Cell>) -> u8,
        header: &[&str],
    ) -> Result<(String, Vec<u8>), String> {
        let k0 = self.key([bounds[0], bounds[1]]);
        let k1 = self.key([bounds[2] - 1e-9, bounds[3] - 1e-9]);
        let w = (k1.0 - k0.0 + 1).max(1) as u32;
        let h = (k1.1 - k0.1 + 1).max(1) as u32;
        let mut img = image::GrayImage::new(w, h);
        for row in 0..h {
            for col in 0..w {
                // Image row 0 is the top of the map (max y).
                let k = (k0.0 + i64::from(col), k0.1 + i64::from(h - 1 - row));
                img.put_pixel(col, row, image::Luma([pixel(self.cells.get(&k))]));
            }
        }
        let pgm = crate::world::map::encode_pgm(&img)?;
        let origin = self.center(k0);
        let yaml = crate::world::map::MapYamlOut {
            image: image_name.to_string(),
            mode: crate::scenario::MapMode::Raw,
            resolution: self.res,
            origin: [origin[0] - self.res / 2.0, origin[1] - self.res / 2.0, 0.0],
            negate: 0,
            occupied_thresh: 0.65,
            free_thresh: 0.25,
        };
        Ok((yaml.to_text(header)?, pgm))
    }

    /// Write `slip_map.yaml`/`.pgm` and the μ bounds `slip_map_mu.yaml`/`.pgm` into
    /// `dir` atomically.
    pub fn write(&self, dir: &std::path::Path, bounds: [f64; 4]) -> std::io::Result<()> {
        let (yaml, pgm) = self
            .to_files(bounds, "slip_map.pgm")
            .map_err(std::io::Error::other)?;
        crate::io::write_atomic(&dir.join("slip_map.pgm"), &pgm)?;
        crate::io::write_atomic(&dir.join("slip_map.yaml"), yaml.as_bytes())?;
        let (yaml, pgm) = self
            .to_mu_files(bounds, "slip_map_mu.pgm")
            .map_err(std::io::Error::other)?;
        crate::io::write_atomic(&dir.join("slip_map_mu.pgm"), &pgm)?;
        crate::io::write_atomic(&dir.join("slip_map_mu.yaml"), yaml.as_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map() -> SlipMap {
        SlipMap::new([0.0, 0.0], 0.2, 0.5)
    }

    #[test]
    fn grip_and_slip_move_the_posterior_and_the_prior_spreads_to_neighbours() {
        let mut m = map();
        assert_eq!(m.posterior([1.0, 1.0]), P0);
        for _ in 0..3 {
            m.slip([1.05, 1.05], 0.02);
        }
        assert!(m.posterior([1.05, 1.05]) > 0.95);
        assert_eq!(m.slippery_cells().len(), 1);
        // A neighbour 0.4 m away is risky, one 2 m away is not.
        let risky: Vec<[f64; 2]> = m.keep_out(HARD_RISK).iter().map(|c| c.center).collect();
        let has = |p: [f64; 2]| {
            risky
                .iter()
                .any(|c| (c[0] - p[0]).hypot(c[1] - p[1]) < 0.11)
        };
        assert!(has([1.5, 1.1]) && !has([3.1, 1.1]), "{risky:?}");
        // Driving on the neighbour, accelerating a little, takes its risk down.
        for _ in 0..4 {
            m.grip([1.5, 1.1], 0.2);
        }
        let risky: Vec<[f64; 2]> = m.keep_out(HARD_RISK).iter().map(|c| c.center).collect();
        assert!(!risky.iter().any(|c| (c[0] - 1.5).hypot(c[1] - 1.1) < 0.11));
    }

    #[test]
    fn a_cell_proven_grippy_is_never_marked_slippery() {
        let mut m = map();
        m.grip([2.0, 2.0], 0.45);
        for _ in 0..20 {
            m.slip([2.0, 2.0], 0.01);
        }
        assert!(m.slippery_cells().is_empty());
        assert!(m.posterior([2.0, 2.0]) < P0);
    }

    #[test]
    fn saved_maps_round_trip_through_map_server_raw_mode() {
        let mut m = map();
        for _ in 0..4 {
            m.slip([1.1, 0.5], 0.02);
        }
        m.grip([0.3, 0.3], 0.45);
        m.grip([0.5, 0.3], 0.0);
        let (yaml, pgm) = m.to_files([0.0, 0.0, 2.0, 1.0], "slip_map.pgm").unwrap();
        assert!(yaml.contains("mode: raw"), "{yaml}");
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("slip_map.yaml"), &yaml).unwrap();
        std::fs::write(dir.path().join("slip_map.pgm"), &pgm).unwrap();
        let src = crate::scenario::Source::Dir(dir.path().to_path_buf());
        let p = crate::world::map::read_yaml(&src, std::path::Path::new("slip_map.yaml")).unwrap();
        let g = crate::world::map::load_grid(&src, &p).unwrap();
        assert_eq!((g.width, g.height), (10, 5));
        let back = SlipMap::from_grid(&g, 0.5);
        assert_eq!(back.slippery_cells(), m.slippery_cells());
        assert!(back.cell([0.3, 0.3]).unwrap().mu_lo >= back.full_grip_mu());
        assert!((back.posterior([0.5, 0.3]) - m.posterior([0.5, 0.3])).abs() < 0.01);
        assert!(back.cell([1.9, 0.9]).is_none());
        // The μ image: the bound where slip gave one (0.02 → 20), 255 elsewhere.
        let (_, mu) = m
            .to_mu_files([0.0, 0.0, 2.0, 1.0], "slip_map_mu.pgm")
            .unwrap();
        let img = image::load_from_memory(&mu).unwrap().to_luma8();
        // Cell (5, 2) is at image row 5 - 1 - 2 = 2.
        assert_eq!(img.get_pixel(5, 2).0[0], 20);
        assert_eq!(img.get_pixel(1, 3).0[0], PGM_UNKNOWN);
    }
}
