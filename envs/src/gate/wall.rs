//! The wall at `y = 2.5` with its gate: Rapier colliders ray-cast along each step
//! ([`GateWall`]), and the same rule in closed form ([`analytic_crossing`]).

use rapier3d::math::Pose;
use rapier3d::prelude::{ColliderBuilder, ColliderSet, Ray, RayIntersection, SharedShape};

/// Height of the wall, and the fixed goal height `y~_1` of controller 1 (thesis 2.3).
pub const WALL_Y: f64 = 2.5;

/// What happens at a step that may cross the wall.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Crossing {
    /// The step crosses `y = 2.5` downwards through the gap.
    Pass,
    /// The step crosses `y = 2.5` downwards outside the gap, at this x.
    Crash {
        /// The x coordinate of the crossing (world frame).
        x: f64,
    },
}

/// The crossing x of a step from `from` to `to` that crosses `y = 2.5` downwards
/// (`from.y >= 2.5 > to.y`), by linear interpolation (thesis 2.3, authors' code); `None` for any
/// other step.
pub fn crossing_x(from: [f64; 2], to: [f64; 2]) -> Option<f64> {
    if from[1] >= WALL_Y && WALL_Y > to[1] {
        let alpha = (WALL_Y - from[1]) / (to[1] - from[1]);
        Some(alpha * to[0] + (1.0 - alpha) * from[0])
    } else {
        None
    }
}

/// The wall rule in closed form (thesis 2.3): for a downward crossing, a crash if
/// `|x_cross - gate_x| > half_width`; `None` if the step does not cross downwards.
pub fn analytic_crossing(
    gate_x: f64,
    half_width: f64,
    from: [f64; 2],
    to: [f64; 2],
) -> Option<Crossing> {
    crossing_x(from, to).map(|x| {
        if (x - gate_x).abs() > half_width {
            Crossing::Crash { x }
        } else {
            Crossing::Pass
        }
    })
}

/// Extent of the tiled wall beyond the gap edge, in the gate frame: `1e18` (f32 safe: squared
/// half-extents stay below `f32::MAX`).
const TILE_OUTER_EDGES: [f64; 4] = [1.0, 1e6, 1e12, 1e18];
/// Inner edge (distance beyond the gap edge) of each tile; tiles overlap so that f32 rounding of
/// a tile's edges (at most ~6e-8 of its size) never opens a crack between neighbours.
const TILE_INNER_EDGES: [f64; 4] = [0.0, 0.5, 5e5, 5e11];
/// Half-thickness of the wall boxes for steps of unit size (their top face is the wall line).
/// Thin, so that the f32 offset of a box's centre below the line (`ulp(1e-3)` ~ 1e-10) does not
/// limit the precision of near-horizontal crossings; see [`GateWall::half_thickness_for`].
pub const BASE_HALF_THICKNESS: f64 = 1e-3;
/// Half-depth of the wall boxes along z (the plane of motion is `z = 0`).
const TILE_HALF_DEPTH: f64 = 1.0;
/// Steps whose end points lie farther than this from the gate centre (gate frame, any axis) are
/// resolved by [`analytic_crossing`]: the colliders are f32 and end at `1e18`. Only controllers far
/// outside any sensible range reach this (a step of 1e15 length units).
pub const RAPIER_RANGE: f64 = 1e15;
/// Length of the wall ray in units of the step (see [`GateWall::check`]).
const MAX_TOI: f32 = 2.0;

/// The shapes of the tiles of one side of the wall, for one wall thickness; only their positions
/// depend on the context.
#[derive(Debug, Clone)]
pub(super) struct TileShapes {
    half_thickness: f64,
    shapes: [SharedShape; 4],
}

impl TileShapes {
    pub(super) fn new(half_thickness: f64) -> Self {
        TileShapes {
            half_thickness,
            shapes: std::array::from_fn(|k| {
                let half_width = 0.5 * (TILE_OUTER_EDGES[k] - TILE_INNER_EDGES[k]);
                SharedShape::cuboid(
                    half_width as f32,
                    half_thickness as f32,
                    TILE_HALF_DEPTH as f32,
                )
            }),
        }
    }
}

/// The wall with its gate as Rapier colliders (thesis 2.3, "a wall at height y = 2.5 ... through a
/// gate"), for one context.
///
/// The wall is built in the gate's own frame: origin at `(gate_x, 2.5)`, x to the right, y up,
/// z out of the plane. Each side of the gap `|x| <= half_width` is a row of four overlapping boxes
/// with their top face on `y = 0`, growing from 1 to 1e18 units wide (one huge box would place its
/// inner edge with f32 error of its own size). Steps are expressed in this frame in f64 before the
/// conversion to f32, so f32 precision is relative to distances from the gate, not to the absolute
/// coordinates.
///
/// The thesis' wall is a line; the boxes' thickness is a numerical device. It must be resolvable
/// in f32 at the scale of the step cast against it (a ray from a height of 1e10 cannot see a box
/// 2e-3 thick), so [`GateWall::check`] uses a wall at least as thick as
/// [`GateWall::half_thickness_for`] the step, building a thicker one for large steps.
#[derive(Debug)]
pub struct GateWall {
    gate_x: f64,
    half_width: f64,
    half_thickness: f64,
    /// The boxes: each tile's shape at its pose (gate frame), left side then right side.
    boxes: [(Pose, SharedShape); 8],
}

impl GateWall {
    /// Builds the wall for the gap `|x - gate_x| <= half_width` (context of thesis 2.3), with boxes
    /// of half-thickness `half_thickness` below the line.
    pub fn new(gate_x: f64, half_width: f64, half_thickness: f64) -> Self {
        Self::with_shapes(gate_x, half_width, &TileShapes::new(half_thickness))
    }

    pub(super) fn with_shapes(gate_x: f64, half_width: f64, shapes: &TileShapes) -> Self {
        let boxes = std::array::from_fn(|i| {
            let (side, k) = if i < 4 { (-1.0_f64, i) } else { (1.0, i - 4) };
            let centre = half_width + 0.5 * (TILE_INNER_EDGES[k] + TILE_OUTER_EDGES[k]);
            let translation = rapier3d::math::Vector::new(
                (side * centre) as f32,
                -shapes.half_thickness as f32,
                0.0,
            );
            // The pose a collider built with this translation has (`ColliderBuilder` starts
            // from the identity).
            let mut pose = Pose::IDENTITY;
            pose.translation = translation;
            (pose, shapes.shapes[k].clone())
        });
        GateWall {
            gate_x,
            half_width,
            half_thickness: shapes.half_thickness,
            boxes,
        }
    }

    /// The wall's boxes as Rapier colliders (gate frame, see the type's documentation): the
    /// shapes at the poses [`GateWall::check`] casts against, made on request (a rollout needs
    /// only the shapes and poses, not a collider set).
    pub fn colliders(&self) -> ColliderSet {
        let mut colliders = ColliderSet::with_capacity(self.boxes.len());
        for (pose, shape) in &self.boxes {
            colliders.insert(ColliderBuilder::new(shape.clone()).position(*pose).build());
        }
        colliders
    }

    /// The half-thickness of this wall's boxes.
    pub fn half_thickness(&self) -> f64 {
        self.half_thickness
    }

    /// The smallest box half-thickness that f32 resolves for the step `from -> to` in the gate
    /// frame `o, d`: [`BASE_HALF_THICKNESS`] times `max(1, max(|o|_inf, |d|_inf) / 100)` rounded up
    /// to a power of 10, so the box is always at least ~100 f32 ulps of the step's scale thick.
    /// Steps within 100 units of the gate (all but diverging controllers) use the base thickness.
    pub fn half_thickness_for(gate_x: f64, from: [f64; 2], to: [f64; 2]) -> f64 {
        let scale = [
            from[0] - gate_x,
            from[1] - WALL_Y,
            to[0] - from[0],
            to[1] - from[1],
        ]
        .iter()
        .fold(1.0_f64, |m, v| m.max(v.abs() / 100.0));
        BASE_HALF_THICKNESS * 10f64.powi(scale.log10().ceil() as i32)
    }

    /// The first hit of `ray` (gate frame, up to [`MAX_TOI`]) on any of the wall's boxes.
    ///
    /// Each box's shape is ray-cast at its pose, as Rapier's `QueryPipeline` does for the
    /// leaves its BVH selects; with eight boxes, building that BVH per wall (2.4 us measured) costs
    /// more than casting against all of them (~0.15 us).
    fn first_hit(&self, ray: &Ray) -> Option<RayIntersection> {
        self.boxes
            .iter()
            .filter_map(|(pose, shape)| shape.cast_ray_and_get_normal(pose, ray, MAX_TOI, true))
            .min_by(|a, b| a.time_of_impact.total_cmp(&b.time_of_impact))
    }

    /// Checks the step `from -> to` (world frame) against the wall by a Rapier ray cast along
    /// the step (thesis 2.3 wall rule). `None` if the step does not cross `y = 2.5` downwards
    /// (the wall acts only on downward crossings, as in the authors' code).
    ///
    /// The ray starts at `from` with direction `to - from`; a first hit on a box's top face is a
    /// crash at `x = from.x + toi (to.x - from.x)`. A first hit on a side face means the step went
    /// down through the gap and then sideways into the wall below the line: a pass. Steps beyond
    /// [`RAPIER_RANGE`] fall back to [`analytic_crossing`].
    pub fn check(&self, from: [f64; 2], to: [f64; 2]) -> Option<Crossing> {
        crossing_x(from, to)?;
        let o = [from[0] - self.gate_x, from[1] - WALL_Y];
        let d = [to[0] - from[0], to[1] - from[1]];
        let e = [o[0] + d[0], o[1] + d[1]];
        if [o[0], o[1], e[0], e[1]]
            .iter()
            .any(|v| v.abs() > RAPIER_RANGE)
        {
            return analytic_crossing(self.gate_x, self.half_width, from, to);
        }
        let needed = GateWall::half_thickness_for(self.gate_x, from, to);
        if needed > self.half_thickness {
            return GateWall::new(self.gate_x, self.half_width, needed).check(from, to);
        }
        let ray = Ray::new(
            rapier3d::math::Vector::new(o[0] as f32, o[1] as f32, 0.0),
            rapier3d::math::Vector::new(d[0] as f32, d[1] as f32, 0.0),
        );
        // The step is known (in f64) to cross the line at some toi in [0, 1]; f32 rounding can put
        // the hit a little past 1 when the crossing is near the step's end, so the ray is cast
        // twice as far. Past the step's end the ray is below the line: it cannot meet a top face
        // there, so the longer ray finds no other crossing.
        match self.first_hit(&ray) {
            Some(hit) if hit.normal.y > 0.5 => {
                let toi = f64::from(hit.time_of_impact).clamp(0.0, 1.0);
                Some(Crossing::Crash {
                    x: from[0] + toi * d[0],
                })
            }
            _ => Some(Crossing::Pass),
        }
    }
}
