//! The context view: a two-dimensional context box drawn beside the task.

use crate::env::Point;

/// An affine map of the context box `[lower, upper]` onto the square `[x0, x0 + side] x
/// [y0, y0 + side]` at height `z` of the world frame, each axis scaled on its own.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContextView {
    /// Lower corner of the context box.
    pub lower: [f64; 2],
    /// Upper corner of the context box.
    pub upper: [f64; 2],
    /// Lower left corner of the square (world frame).
    pub origin: [f64; 2],
    /// Side of the square.
    pub side: f64,
    /// Height of the square.
    pub z: f64,
}

impl ContextView {
    /// The view of the box `[lower, upper]` on a square as high as `[min, max]` (a scene's
    /// bounding box in the xy-plane), a tenth of its width to its right, at height `z`.
    pub fn beside(lower: [f64; 2], upper: [f64; 2], min: [f64; 2], max: [f64; 2], z: f64) -> Self {
        let side = (max[1] - min[1]).max(f64::MIN_POSITIVE);
        ContextView {
            lower,
            upper,
            origin: [max[0] + 0.1 * (max[0] - min[0]).max(side), min[1]],
            side,
            z,
        }
    }

    /// Where context `c` is drawn.
    pub fn to_world(&self, c: [f64; 2]) -> Point {
        let s = |i: usize| (c[i] - self.lower[i]) / (self.upper[i] - self.lower[i]);
        [
            self.origin[0] + self.side * s(0),
            self.origin[1] + self.side * s(1),
            self.z,
        ]
    }

    /// The context drawn at `p` (the inverse of [`ContextView::to_world`]).
    pub fn to_context(&self, p: Point) -> [f64; 2] {
        let s = |i: usize| (p[i] - self.origin[i]) / self.side;
        [
            self.lower[0] + s(0) * (self.upper[0] - self.lower[0]),
            self.lower[1] + s(1) * (self.upper[1] - self.lower[1]),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_box_maps_onto_the_square_and_back() {
        let v = ContextView::beside([-5.0, 0.1], [5.0, 0.5], [-6.0, 0.0], [6.0, 5.0], 0.0);
        assert_eq!(v.to_world([-5.0, 0.1]), [7.2, 0.0, 0.0]);
        let p = v.to_world([5.0, 0.5]);
        assert!((p[0] - 12.2).abs() < 1e-12 && (p[1] - 5.0).abs() < 1e-12);
        let c = v.to_context(v.to_world([-4.0, 0.2]));
        assert!((c[0] + 4.0).abs() < 1e-12 && (c[1] - 0.2).abs() < 1e-12);
    }
}
