//! Map preprocessing for one footprint, done once and shared by every plan
//! and replan on that map.
//!
//! Why: of what a first `plan()` costs on a mid-sized map, most is not the
//! roadmap but the map: merging blocked cells into rectangles and building
//! the parry2d compound ([`Collider`]), and the exact distance transform
//! behind the narrow-passage nodes and the grid search's cell classes
//! ([`super::passages`], [`super::gridsearch`]). None of it depends on the
//! seed, the start or the goal, so a sweep of many runs on one map, and every
//! replan of a run, can reuse one [`MapPrep`] ([`super::Planner::with_prep`]).

use super::PlanError;
use super::collision::Collider;
use super::gridsearch::CellMask;
use super::passages;
use crate::world::World;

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
        let col = Collider::new(world, footprint);
        let (passages, mask) = passages::passages_and_mask(world, footprint, usize::MAX);
        Ok(MapPrep {
            footprint,
            col,
            passages,
            mask,
            mask_complete: world.avoid.is_empty(),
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

    /// All narrow-passage nodes of the map, narrowest first.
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
