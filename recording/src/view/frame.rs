//! The frame the views are drawn in and the geometry they share.

use swarm_runtime::scenario::Point;

/// The frame every view is drawn in: the scenario's own coordinates (m).
pub const FRAME_ID: &str = "arena";

/// The direction (rad) from `from` to `to`.
pub(super) fn heading(to: Point, from: Point) -> f64 {
    (to[1] - from[1]).atan2(to[0] - from[0])
}
