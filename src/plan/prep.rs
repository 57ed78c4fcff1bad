//! Map preprocessing for one footprint, done once and shared by every plan
//! and replan on that map.
//!
//! Why: of what a first `plan()` costs on a mid-sized map, most is not the
//! roadmap but the map: merging blocked cells into rectangles and building
//! the parry2d compound ([`Collider`]), and the exact distance transform
//! behind the narrow-passage nodes and the grid search's cell classes
//! ([`super::passages`], [`super::gridsearch`]). The transform's clearance
//! bounds also let the collider accept most roadmap edges in open space
//! without a parry2d query ([`super::collision::ClearanceGrid`]). None of it depends on the
//! seed, the start or the goal, so a sweep of many runs on one map, and every
//! replan of a run, can reuse one [`MapPrep`] ([`super::Planner::with_prep`]).

use super::PlanError;
use super::collision::Collider;
use super::gridsearch::CellMask;
use super::passages;
use crate::world::World;
use std::sync::Arc;

/// Everything the planner derives from a map for one footprint radius.
#[derive(Clone)]
pub struct MapPrep {
    footprint: f64,
    col: Collider,
    passages: Vec<[f64; 2]>,
    mask: CellMask,
    /// Whether the mask knows every obstacle the collider has (no `[planner] avoid` zones).
    mask_complete: bool,
}

impl std::fmt::Debug for MapPrep {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MapPrep")
            .field("footprint", &self.footprint)
            .field("passages", &self.passages.len())
            .field("mask", &(self.mask.w, self.mask.h))
            .field("mask_complete", &self.mask_complete)
            .finish_non_exhaustive()
    }
}

impl MapPrep {
    /// Preprocess `world` for a footprint of radius `footprint` m
    /// (`robot.radius + planner.clearance`).
    pub fn new(world: &World, footprint: f64) -> Result<MapPrep, PlanError> {
        if !(footprint.is_finite() && footprint > 0.0) {
            return Err(PlanError::BadParams(format!(
                "the planner's footprint (robot.radius + planner.clearance) must be finite and \
                 > 0, not {footprint}"
            )));
        }
        let (mut passages, mask, clear) = passages::passages_and_mask(world, footprint, usize::MAX);
        let mut col = Collider::new(world, footprint);
        let mask_complete = world.avoid.is_empty();
        if mask_complete {
            col = col.with_clearance(Arc::new(clear));
        }
        let res = world.grid.resolution;
        passages.retain_mut(|p| match nudge(&col, *p, res) {
            Some(q) => {
                *p = q;
                true
            }
            None => false,
        });
        Ok(MapPrep {
            footprint,
            col,
            passages,
            mask,
            mask_complete,
        })
    }

    /// The footprint radius this was built for, m.
    pub fn footprint(&self) -> f64 {
        self.footprint
    }

    /// The footprint's collision checker on this map.
    pub fn collider(&self) -> &Collider {
        &self.col
    }

    /// All narrow-passage nodes of the map (with their flanks), narrowest
    /// first, each free for the footprint (moved by up to half a cell to be so).
    pub fn passages(&self) -> &[[f64; 2]] {
        &self.passages
    }

    /// The footprint's cell classes for the grid search.
    pub fn mask(&self) -> &CellMask {
        &self.mask
    }

    /// Whether the grid search may trust the mask's safe cells (no zones it lacks).
    pub fn mask_complete(&self) -> bool {
        self.mask_complete
    }
}

/// `p`, or the nearest free point of a few within one cell of it: a passage
/// node is placed at cell precision, and in a gap with less slack than a cell
/// the exact midpoint may be off by that much. `None` when none is free.
fn nudge(col: &Collider, p: [f64; 2], res: f64) -> Option<[f64; 2]> {
    if col.point_free(p) {
        return Some(p);
    }
    const STEPS: [f64; 4] = [0.25, -0.25, 0.5, -0.5];
    let mut tries: Vec<[f64; 2]> = Vec::with_capacity(24);
    for &dy in &[0.0, 0.25, -0.25, 0.5, -0.5] {
        for &dx in &[0.0, STEPS[0], STEPS[1], STEPS[2], STEPS[3]] {
            if dx != 0.0 || dy != 0.0 {
                tries.push([dx, dy]);
            }
        }
    }
    tries.sort_by(|a, b| a[0].hypot(a[1]).total_cmp(&b[0].hypot(b[1])));
    tries
        .into_iter()
        .map(|d| [p[0] + d[0] * res, p[1] + d[1] * res])
        .find(|&q| col.point_free(q))
}
