//! The reacher with obstacles drawn from above (thesis figs. 5.5, 5.7): the table, its
//! walls, the obstacles (cyan; A and B sized by the context), the start (black dot) and the
//! goal (red dot). The geometry comes from `sprl_envs::reacher::ReacherObstacle::top_down`.

use plotters::style::{BLACK, RGBColor};
use sprl_core::env::Point;
use sprl_envs::reacher::obstacles::Rect;
use sprl_envs::reacher::{ObstacleConfig, ReacherObstacle};

use super::scene::{Scene, SceneDrawer, Shape};

/// Draws obstacle tasks.
#[derive(Debug)]
pub struct ObstacleDrawer {
    env: ReacherObstacle,
}

impl ObstacleDrawer {
    /// Builds the environment (for its start position and geometry).
    pub fn new(config: &ObstacleConfig) -> Result<ObstacleDrawer, sprl_envs::BuildError> {
        Ok(ObstacleDrawer {
            env: ReacherObstacle::new(config)?,
        })
    }
}

const TABLE: RGBColor = RGBColor(235, 225, 205);
const WALL: RGBColor = RGBColor(120, 120, 120);
const OBSTACLE: RGBColor = RGBColor(0, 200, 220);
const GOAL: RGBColor = RGBColor(220, 30, 30);

fn polygon(r: &Rect, color: RGBColor) -> Shape {
    Shape::Filled {
        points: r.corners().iter().map(|c| (c[0], c[1])).collect(),
        color,
    }
}

fn project(p: Point) -> (f64, f64) {
    (p[0], p[1])
}

impl SceneDrawer for ObstacleDrawer {
    /// `context = [half-length of A, half-length of B]` (m).
    fn scene(&self, context: &[f64]) -> Scene {
        let c = [
            context.first().copied().unwrap_or(0.05),
            context.get(1).copied().unwrap_or(0.05),
        ];
        let td = self.env.top_down(c);
        let t = &td.table;
        let (x0, x1) = (
            t.centre[0] - t.half_extents[0],
            t.centre[0] + t.half_extents[0],
        );
        let (y0, y1) = (
            t.centre[1] - t.half_extents[1],
            t.centre[1] + t.half_extents[1],
        );
        let mut background = vec![polygon(t, TABLE)];
        background.extend(td.walls.iter().map(|w| polygon(w, WALL)));
        background.extend(td.obstacles.iter().map(|o| polygon(o, OBSTACLE)));
        Scene {
            x_range: (x0 - 0.03, x1 + 0.03),
            y_range: (y0 - 0.03, y1 + 0.03),
            x_label: "x (m)".into(),
            y_label: "y (m)".into(),
            background,
            foreground: vec![
                Shape::Dot {
                    at: (td.start[0], td.start[1]),
                    color: BLACK,
                    radius: 6,
                },
                Shape::Dot {
                    at: (td.goal[0], td.goal[1]),
                    color: GOAL,
                    radius: 6,
                },
            ],
            project,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn area(shape: &Shape) -> f64 {
        let Shape::Filled { points, .. } = shape else {
            return 0.0;
        };
        let n = points.len();
        (0..n)
            .map(|i| {
                let (a, b) = (points[i], points[(i + 1) % n]);
                a.0 * b.1 - b.0 * a.1
            })
            .sum::<f64>()
            .abs()
            / 2.0
    }

    #[test]
    fn table_walls_four_obstacles_start_and_goal() {
        let d = ObstacleDrawer::new(&ObstacleConfig::thesis()).expect("builds");
        let small = d.scene(&[0.02, 0.02]);
        let large = d.scene(&[0.08, 0.08]);
        assert_eq!(small.background.len(), 1 + 3 + 4);
        assert_eq!(small.foreground.len(), 2);
        // Obstacle A (index 4) is 0.05 m wide: area = 4 * half-length * half-width.
        assert!((area(&small.background[4]) - 4.0 * 0.02 * 0.025).abs() < 1e-9);
        assert!((area(&large.background[4]) - 4.0 * 0.08 * 0.025).abs() < 1e-9);
        // The fixed obstacle C does not change.
        assert!((area(&small.background[6]) - area(&large.background[6])).abs() < 1e-12);
        // Start and goal lie on the table.
        for m in &small.foreground {
            let Shape::Dot { at, .. } = m else {
                panic!("markers are dots")
            };
            assert!(at.0 > small.x_range.0 && at.0 < small.x_range.1);
            assert!(at.1 > small.y_range.0 && at.1 < small.y_range.1);
        }
    }
}
