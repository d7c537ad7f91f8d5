//! The table and the four box obstacles of the modified reacher (thesis 5.3), as Rapier
//! colliders, and the contact test between the arm and the obstacles.
//!
//! Geometry from the authors' MuJoCo model (shared/NOTES.md, "Reacher with obstacles"):
//! boxes of half-height 0.05 and half-width 0.025 centred at z = 0.45 on a table of
//! half-extents (0.2, 0.4, 0.2) at (1.3, 0.75, 0.2). Obstacles A and B have one end fixed and
//! the context sets their half-lengths; C and D are fixed. Three low walls on the table's
//! near, far and back edges keep the gripper on the table; they block the gripper, they do
//! not end the episode (only obstacle contacts do).

use rapier3d::math::{Pose, Rotation, Vector};
use rapier3d::parry::bounding_volume::BoundingVolume;
use rapier3d::parry::query::{self, ShapeCastOptions};
use rapier3d::prelude::{ColliderBuilder, ColliderHandle, ColliderSet, SharedShape};

use super::arm::{Arm, FINGER_HALF_EXTENTS};

/// Half-width (m) of every obstacle box (MuJoCo half-extent along its local y).
pub const OBSTACLE_HALF_WIDTH: f64 = 0.025;
/// Half-height (m) of every obstacle box.
pub const OBSTACLE_HALF_HEIGHT: f64 = 0.05;
/// Height (m) of the obstacles' centres.
pub const OBSTACLE_Z: f64 = 0.45;
/// Smallest half-length (m) an obstacle is given; a context entry below it (outside the
/// context bounds [0.01, 0.09]) makes an obstacle of this length.
pub const MIN_HALF_LENGTH: f64 = 1.0e-4;

/// Table centre and half-extents (m).
pub const TABLE_CENTRE: [f64; 3] = [1.3, 0.75, 0.2];
/// Table half-extents (m).
pub const TABLE_HALF_EXTENTS: [f64; 3] = [0.2, 0.4, 0.2];

/// A box on the table seen from above: centre (m), half-extents along its own axes (m) and
/// yaw (rad, about z).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    /// Centre in the world xy-plane (m).
    pub centre: [f64; 2],
    /// Half-length along the box's local x and half-width along its local y (m).
    pub half_extents: [f64; 2],
    /// Rotation about the world z axis (rad).
    pub yaw: f64,
}

impl Rect {
    /// The four corners, counter-clockwise, for drawing.
    pub fn corners(&self) -> [[f64; 2]; 4] {
        let (s, c) = self.yaw.sin_cos();
        let [hx, hy] = self.half_extents;
        [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)].map(|(sx, sy)| {
            let (x, y) = (sx * hx, sy * hy);
            [
                self.centre[0] + c * x - s * y,
                self.centre[1] + s * x + c * y,
            ]
        })
    }
}

/// The four obstacles for the context `c` = (half-length of A, half-length of B) (m):
/// A (yaw -0.5) grows from its fixed end at (1.14, 0.92), B (yaw -0.2) from (1.47, 0.65),
/// C (yaw 1.7, half-length 0.08) at (1.16, 0.65) and D (yaw 0.4, half-length 0.11) at
/// (1.23, 0.52) are fixed.
pub fn obstacle_rects(c: [f64; 2]) -> [Rect; 4] {
    let a = c[0].max(MIN_HALF_LENGTH);
    let b = c[1].max(MIN_HALF_LENGTH);
    let rect = |centre, half_length, yaw| Rect {
        centre,
        half_extents: [half_length, OBSTACLE_HALF_WIDTH],
        yaw,
    };
    let (ya, yb) = (-0.5f64, -0.2f64);
    [
        rect([1.14 + ya.cos() * a, 0.92 + ya.sin() * a], a, ya),
        rect([1.47 - yb.cos() * b, 0.65 - yb.sin() * b], b, yb),
        rect([1.16, 0.65], 0.08, 1.7),
        rect([1.23, 0.52], 0.11, 0.4),
    ]
}

/// The table's top-down outline.
pub fn table_rect() -> Rect {
    Rect {
        centre: [TABLE_CENTRE[0], TABLE_CENTRE[1]],
        half_extents: [TABLE_HALF_EXTENTS[0], TABLE_HALF_EXTENTS[1]],
        yaw: 0.0,
    }
}

/// The three boundary walls (near x, far x, back y): centres and half-extents (m), full 3-D.
pub const WALLS: [([f64; 3], [f64; 3]); 3] = [
    ([1.11, 0.75, 0.45], [0.01, 0.4, 0.06]),
    ([1.49, 0.75, 0.45], [0.01, 0.4, 0.06]),
    ([1.3, 1.14, 0.45], [0.2, 0.01, 0.06]),
];

/// Region of the grip point the walls allow (m): `[x_min, x_max]`, `y_max`: the walls' inner
/// faces less the closed fingers' footprint (the gripper points down, so the fingers' local
/// z runs along world x and their local y along world y).
pub fn grip_region() -> ([f64; 2], f64) {
    let fx = FINGER_HALF_EXTENTS[2] as f64;
    let fy = FINGER_HALF_EXTENTS[1] as f64;
    let x_min = WALLS[0].0[0] + WALLS[0].1[0] + fx;
    let x_max = WALLS[1].0[0] - WALLS[1].1[0] - fx;
    let y_max = WALLS[2].0[1] - WALLS[2].1[1] - fy;
    ([x_min, x_max], y_max)
}

/// The obstacle colliders installed in an arm's collider set.
#[derive(Debug, Clone)]
pub struct Obstacles {
    handles: [ColliderHandle; 4],
}

fn obstacle_pose(r: &Rect) -> Pose {
    Pose::from_parts(
        Vector::new(r.centre[0] as f32, r.centre[1] as f32, OBSTACLE_Z as f32),
        Rotation::from_rotation_z(r.yaw as f32),
    )
}

fn obstacle_shape(r: &Rect) -> SharedShape {
    SharedShape::cuboid(
        r.half_extents[0] as f32,
        r.half_extents[1] as f32,
        OBSTACLE_HALF_HEIGHT as f32,
    )
}

impl Obstacles {
    /// Adds the table, its walls and the four obstacles (at context `c`) to `colliders`.
    pub fn install(colliders: &mut ColliderSet, c: [f64; 2]) -> Obstacles {
        let cuboid = |centre: [f64; 3], half: [f64; 3]| {
            ColliderBuilder::cuboid(half[0] as f32, half[1] as f32, half[2] as f32)
                .translation(Vector::new(
                    centre[0] as f32,
                    centre[1] as f32,
                    centre[2] as f32,
                ))
                .sensor(true)
        };
        colliders.insert(cuboid(TABLE_CENTRE, TABLE_HALF_EXTENTS));
        for (centre, half) in WALLS {
            colliders.insert(cuboid(centre, half));
        }
        let handles = obstacle_rects(c).map(|r| {
            colliders.insert(
                ColliderBuilder::new(obstacle_shape(&r))
                    .position(obstacle_pose(&r))
                    .sensor(true),
            )
        });
        Obstacles { handles }
    }

    /// Resizes and moves the obstacles to context `c`.
    pub fn set_context(&self, colliders: &mut ColliderSet, c: [f64; 2]) {
        for (h, r) in self.handles.iter().zip(obstacle_rects(c)) {
            if let Some(collider) = colliders.get_mut(*h) {
                collider.set_shape(obstacle_shape(&r));
                collider.set_position(obstacle_pose(&r));
            }
        }
    }

    /// Whether any arm link touches any obstacle at the arm's current pose, or the fingers
    /// touched one while translating from `fingers_before` to their current pose.
    ///
    /// Returns the fraction of the fingers' motion at which the first contact happened (1.0
    /// when only the end pose touches), `None` without contact. The sweep catches the
    /// fingers passing through a 5 cm obstacle within one 5 cm step, which a test of the end
    /// pose alone would miss; the other links move far above the obstacles.
    pub fn contact(&self, arm: &Arm, fingers_before: &Pose) -> Option<f32> {
        let colliders = &arm.colliders;
        let fingers = &colliders[arm.finger_collider];
        let motion = fingers.position().translation - fingers_before.translation;
        let mut first: Option<f32> = None;
        for &h in &self.handles {
            let obstacle = &colliders[h];
            let aabb = obstacle.compute_aabb();
            for &l in &arm.link_colliders {
                let link = &colliders[l];
                if !link.compute_aabb().intersects(&aabb) {
                    continue;
                }
                // Cuboid/capsule pairs are always supported by parry's dispatcher.
                if query::intersection_test(
                    link.position(),
                    link.shape(),
                    obstacle.position(),
                    obstacle.shape(),
                )
                .is_ok_and(|i| i.intersecting)
                {
                    first = Some(first.map_or(1.0, |t| t.min(1.0)));
                }
            }
            let options = ShapeCastOptions {
                max_time_of_impact: 1.0,
                stop_at_penetration: true,
                ..ShapeCastOptions::default()
            };
            if let Ok(Some(hit)) = query::cast_shapes(
                fingers_before,
                motion,
                fingers.shape(),
                obstacle.position(),
                Vector::ZERO,
                obstacle.shape(),
                options,
            ) {
                let t = hit.time_of_impact;
                first = Some(first.map_or(t, |f| f.min(t)));
            }
        }
        first
    }
}
