//! The geometry of each environment's tasks ([`sprl_core::scene::Scenery`]), for markers and
//! drawings: plain boxes and points in the environment's world frame.

use std::sync::Arc;

use sprl_core::config::{ConfigError, Setting};
use sprl_core::scene::{BoxKind, Scene, SceneBox, Scenery};

use crate::EnvConfig;
use crate::gate::{START, WALL_Y};
use crate::reacher::obstacles::{
    OBSTACLE_HALF_HEIGHT, OBSTACLE_Z, TABLE_CENTRE, TABLE_HALF_EXTENTS, WALLS, obstacle_rects,
};
use crate::reacher::{OBSTACLE_GOAL, obstacles::Rect};

/// Half-thickness of the drawn gate wall (its physics is a line: thesis 2.3).
const GATE_WALL_HALF_THICKNESS: f64 = 0.05;

/// The gate (thesis 2.3): the wall at `y = 2.5` with the opening `[c0 - c1, c0 + c1]`, drawn
/// as two boxes from `x_min` to the opening and from it to `x_max`; the goal at the origin.
#[derive(Debug, Clone, Copy)]
pub struct GateScenery {
    /// The wall's left end.
    pub x_min: f64,
    /// The wall's right end.
    pub x_max: f64,
}

impl Scenery for GateScenery {
    fn scene(&self, c: &[f64]) -> Scene {
        let (left, right) = (c[0] - c[1], c[0] + c[1]);
        let segment = |from: f64, to: f64| {
            let to = to.max(from);
            SceneBox {
                kind: BoxKind::Wall,
                centre: [0.5 * (from + to), WALL_Y, 0.0],
                half_extents: [
                    0.5 * (to - from),
                    GATE_WALL_HALF_THICKNESS,
                    GATE_WALL_HALF_THICKNESS,
                ],
                yaw: 0.0,
            }
        };
        Scene {
            boxes: vec![
                segment(self.x_min, left.min(self.x_max)),
                segment(right.max(self.x_min), self.x_max),
            ],
            goal: [0.0, 0.0, 0.0],
            start: [START[0], START[1], 0.0],
        }
    }
}

/// The free reacher (thesis 5.2): the goal is the context; the table.
#[derive(Debug, Clone, Copy)]
pub struct ReacherScenery {
    /// The grip point's start.
    pub start: [f64; 3],
}

fn table() -> SceneBox {
    SceneBox {
        kind: BoxKind::Surface,
        centre: TABLE_CENTRE,
        half_extents: TABLE_HALF_EXTENTS,
        yaw: 0.0,
    }
}

impl Scenery for ReacherScenery {
    fn scene(&self, c: &[f64]) -> Scene {
        Scene {
            boxes: vec![table()],
            goal: [c[0], c[1], c[2]],
            start: self.start,
        }
    }
}

/// The reacher among obstacles (thesis 5.3): the table, its three walls, obstacles A and B
/// sized by the context and the fixed C and D; the fixed goal.
#[derive(Debug, Clone, Copy)]
pub struct ObstacleScenery {
    /// The grip point's start.
    pub start: [f64; 3],
}

impl Scenery for ObstacleScenery {
    fn scene(&self, c: &[f64]) -> Scene {
        let mut boxes = vec![table()];
        boxes.extend(WALLS.iter().map(|(centre, half)| SceneBox {
            kind: BoxKind::Wall,
            centre: *centre,
            half_extents: *half,
            yaw: 0.0,
        }));
        boxes.extend(
            obstacle_rects([c[0], c[1]])
                .iter()
                .map(|r: &Rect| SceneBox {
                    kind: BoxKind::Obstacle,
                    centre: [r.centre[0], r.centre[1], OBSTACLE_Z],
                    half_extents: [r.half_extents[0], r.half_extents[1], OBSTACLE_HALF_HEIGHT],
                    yaw: r.yaw,
                }),
        );
        Scene {
            boxes,
            goal: OBSTACLE_GOAL,
            start: self.start,
        }
    }
}

/// The scenery of a setting's environment, with errors that name the setting's file.
pub fn build_scenery(setting: &Setting) -> Result<Arc<dyn Scenery>, ConfigError> {
    let config = crate::env_config(setting)?;
    let invalid = |e: crate::BuildError| ConfigError::Invalid {
        source_name: setting.source().to_string(),
        parameter: format!("environment.{}", e.parameter),
        value: e.value,
        reason: e.reason,
    };
    Ok(match &config {
        EnvConfig::Gate(_) => {
            let c = &setting.curriculum().context;
            // The wall reaches a unit beyond the widest opening the context box allows.
            let reach = c.upper.get(1).copied().unwrap_or(0.0) + 1.0;
            Arc::new(GateScenery {
                x_min: c.lower[0] - reach,
                x_max: c.upper[0] + reach,
            })
        }
        EnvConfig::Reacher(r) => Arc::new(ReacherScenery {
            start: crate::reacher::Reacher::new(r).map_err(invalid)?.start(),
        }),
        EnvConfig::ReacherObstacle(r) => Arc::new(ObstacleScenery {
            start: crate::reacher::ReacherObstacle::new(r)
                .map_err(invalid)?
                .start(),
        }),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_gate_opening_is_the_gap_between_the_wall_boxes() {
        let s = GateScenery {
            x_min: -6.5,
            x_max: 6.5,
        }
        .scene(&[-4.0, 0.2]);
        let [l, r] = [s.boxes[0], s.boxes[1]];
        assert!((l.centre[0] + l.half_extents[0] - (-4.2)).abs() < 1e-12);
        assert!((r.centre[0] - r.half_extents[0] - (-3.8)).abs() < 1e-12);
        assert!((l.centre[0] - l.half_extents[0] + 6.5).abs() < 1e-12);
        assert_eq!(l.centre[1], WALL_Y);
    }

    #[test]
    fn obstacles_a_and_b_follow_the_context() {
        let s = ObstacleScenery {
            start: [1.3, 1.1, 0.48],
        };
        let (small, large) = (s.scene(&[0.02, 0.02]), s.scene(&[0.08, 0.08]));
        assert_eq!(small.boxes.len(), 8);
        assert_eq!(small.boxes[4].half_extents[0], 0.02);
        assert_eq!(large.boxes[5].half_extents[0], 0.08);
        assert_eq!(small.boxes[6], large.boxes[6]);
    }
}
