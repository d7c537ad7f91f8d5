//! The gate environment drawn as a scene (thesis figs. 2.x, 5.1, 5.3): the wall at the
//! gate height with its gap, the start (black dot) and the goal (red cross).
//! The only gate-specific drawing code of the crate.

use plotters::style::{BLACK, RGBColor};
use sprl_core::env::Point;
use sprl_envs::gate::{GOAL2_Y, START, WALL_Y};

use super::scene::{Scene, SceneDrawer, Shape};

/// The geometry a gate scene needs (defaults: the gate environment's constants, thesis 5.1).
#[derive(Debug, Clone, PartialEq)]
pub struct GateDrawer {
    /// Height of the wall `y` (2.5).
    pub wall_y: f64,
    /// Start position (0, 5).
    pub start: (f64, f64),
    /// Goal position (0, 0).
    pub goal: (f64, f64),
    /// X range drawn ([-6, 6]: the gate positions [-5, 5] plus a margin).
    pub x_range: (f64, f64),
    /// Y range drawn.
    pub y_range: (f64, f64),
}

impl Default for GateDrawer {
    fn default() -> Self {
        GateDrawer {
            wall_y: WALL_Y,
            start: (START[0], START[1]),
            goal: (0.0, GOAL2_Y),
            x_range: (-6.0, 6.0),
            y_range: (-0.5, 5.5),
        }
    }
}

fn project(p: Point) -> (f64, f64) {
    (p[0], p[1])
}

/// The wall's colour.
const WALL: RGBColor = RGBColor(90, 90, 90);
/// The goal's colour (red, as in the thesis).
const GOAL: RGBColor = RGBColor(220, 30, 30);

impl SceneDrawer for GateDrawer {
    /// `context = [gate x, gate half-width]`.
    fn scene(&self, context: &[f64]) -> Scene {
        let x = context.first().copied().unwrap_or(0.0);
        let half = context.get(1).copied().unwrap_or(0.0).max(0.0);
        let (lo, hi) = self.x_range;
        let y = self.wall_y;
        let wall = |a: f64, b: f64| Shape::Line {
            points: vec![(a, y), (b, y)],
            color: WALL,
            width: 5,
        };
        let mut background = Vec::new();
        if x - half > lo {
            background.push(wall(lo, x - half));
        }
        if x + half < hi {
            background.push(wall(x + half, hi));
        }
        Scene {
            x_range: self.x_range,
            y_range: self.y_range,
            x_label: "x".into(),
            y_label: "y".into(),
            background,
            foreground: vec![
                Shape::Dot {
                    at: self.start,
                    color: BLACK,
                    radius: 6,
                },
                Shape::Cross {
                    at: self.goal,
                    color: GOAL,
                    size: 8,
                },
            ],
            project,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_wall_leaves_the_gate_open() {
        let s = GateDrawer::default().scene(&[-4.0, 0.2]);
        let segments: Vec<(f64, f64)> = s
            .background
            .iter()
            .filter_map(|sh| match sh {
                Shape::Line { points, .. } => Some((points[0].0, points[1].0)),
                _ => None,
            })
            .collect();
        assert_eq!(segments.len(), 2);
        assert!((segments[0].1 - (-4.2)).abs() < 1e-12);
        assert!((segments[1].0 - (-3.8)).abs() < 1e-12);
        assert_eq!(s.foreground.len(), 2);
    }
}
