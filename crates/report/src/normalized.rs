//! The normalized score of a team return: where it sits between uniform random actions (0) and
//! the order-aware planner (1) on the same evaluation episodes, from a run's references.

use crate::references::ReferenceRow;

/// The (random, planner) returns of a table's references, when both are there and the planner is
/// above random: the two ends of the normalized score.
pub fn score_ends(references: &[ReferenceRow]) -> Option<(f64, f64)> {
    let find = |p: &str| references.iter().find(|r| r.policy == p).map(|r| r.mean);
    match (find("random"), find("planner")) {
        (Some(lo), Some(hi)) if hi > lo => Some((lo, hi)),
        _ => None,
    }
}

/// `(r - random) / (planner - random)`: 0 is uniform random actions, 1 the order-aware planner
/// (the ceiling) on the same evaluation episodes.
pub fn normalized_score(r: f64, (random, planner): (f64, f64)) -> f64 {
    (r - random) / (planner - random)
}
