//! The 7-joint Fetch-like arm as a Rapier multibody, moved kinematically: each step the
//! gripper follows a commanded Cartesian displacement through Rapier's damped least-squares
//! inverse kinematics, with the joint limits enforced by clamping afterwards.
//!
//! The kinematic chain is the Fetch robot description used by the thesis' MuJoCo model
//! (thesis 5.2; numbers in shared/NOTES.md, "Fetch arm kinematic chain"): all bodies are
//! unrotated at `q = 0`, so each joint is a revolute joint whose anchor is the child's offset
//! in its parent. The gripper is rigidly attached to the last link (wrist roll); its grip
//! point is the "robot0:grip" site of the MuJoCo model.
//!
//! Collision shapes are simple stand-ins for Fetch's meshes (capsules along the links, boxes
//! for palm and closed fingers); only their contacts with obstacles matter (thesis 5.3).

use rapier3d::math::{Pose, Rotation, Vector};
use rapier3d::na::DVector;
use rapier3d::prelude::{
    ColliderBuilder, ColliderHandle, ColliderSet, InverseKinematicsOption, JointAxesMask,
    MassProperties, MultibodyJointHandle, MultibodyJointSet, RevoluteJointBuilder,
    RigidBodyBuilder, RigidBodySet,
};

/// Number of actuated joints.
pub const JOINTS: usize = 7;

/// World position of the robot base (MuJoCo "robot0:base_link" after the reset slides).
pub const BASE: [f32; 3] = [0.6918, 0.7441, 0.0];
/// Offset of the torso lift link in the base, including the torso slide of 0.0013 m.
pub const TORSO_OFFSET: [f32; 3] = [-0.0869, 0.0, 0.3774 + 0.0013];
/// Offset of the gripper link in the wrist roll link (m, along the link's x axis).
pub const GRIPPER_OFFSET: f32 = 0.1664;
/// Offset of the grip point in the gripper link (m, along x).
pub const GRIP_OFFSET: f32 = 0.02;

/// The seven revolute joints: name, offset in parent (m), axis, limits (rad; `None` = free).
pub const CHAIN: [JointSpec; JOINTS] = [
    JointSpec::new(
        "shoulder_pan",
        [0.1195, 0.0, 0.3486],
        Axis::Z,
        Some((-1.6056, 1.6056)),
    ),
    JointSpec::new(
        "shoulder_lift",
        [0.117, 0.0, 0.06],
        Axis::Y,
        Some((-1.221, 1.518)),
    ),
    JointSpec::new("upperarm_roll", [0.219, 0.0, 0.0], Axis::X, None),
    JointSpec::new(
        "elbow_flex",
        [0.133, 0.0, 0.0],
        Axis::Y,
        Some((-2.251, 2.251)),
    ),
    JointSpec::new("forearm_roll", [0.197, 0.0, 0.0], Axis::X, None),
    JointSpec::new(
        "wrist_flex",
        [0.1245, 0.0, 0.0],
        Axis::Y,
        Some((-2.16, 2.16)),
    ),
    JointSpec::new("wrist_roll", [0.1385, 0.0, 0.0], Axis::X, None),
];

/// Link radii of the capsule stand-ins (m), per link (the body a joint moves).
const LINK_RADII: [f32; JOINTS] = [0.06, 0.06, 0.055, 0.055, 0.05, 0.05, 0.045];

/// Half-extents of the two closed fingers together, in the gripper frame (m): MuJoCo's finger
/// boxes are 0.0385 x 0.007 x 0.0135 at y = +-0.0079 when closed (the reach-avoid task blocks
/// the gripper).
pub const FINGER_HALF_EXTENTS: [f32; 3] = [0.0385, 0.0149, 0.0135];
/// Half-extents of the palm box (m) and its centre's offset behind the gripper link origin.
const PALM_HALF_EXTENTS: [f32; 3] = [0.035, 0.06, 0.03];
const PALM_CENTRE: f32 = -0.045;

/// A rotation axis of a joint, in the parent's (unrotated) frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    /// Roll joints.
    X,
    /// Pitch (flex, lift) joints.
    Y,
    /// The shoulder pan.
    Z,
}

impl Axis {
    fn vector(self) -> Vector {
        match self {
            Axis::X => Vector::X,
            Axis::Y => Vector::Y,
            Axis::Z => Vector::Z,
        }
    }
}

/// One revolute joint of [`CHAIN`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointSpec {
    /// Joint name in the Fetch description.
    pub name: &'static str,
    /// Offset of the child's origin in the parent's frame (m).
    pub offset: [f32; 3],
    /// Rotation axis.
    pub axis: Axis,
    /// Lower and upper limit (rad), `None` for continuous roll joints.
    pub limits: Option<(f32, f32)>,
}

impl JointSpec {
    const fn new(
        name: &'static str,
        offset: [f32; 3],
        axis: Axis,
        limits: Option<(f32, f32)>,
    ) -> Self {
        Self {
            name,
            offset,
            axis,
            limits,
        }
    }

    /// Clamps an angle into this joint's limits.
    pub fn clamp(&self, q: f32) -> f32 {
        match self.limits {
            Some((lo, hi)) => q.clamp(lo, hi),
            None => q,
        }
    }
}

/// Settings of the per-step inverse kinematics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkSettings {
    /// Damping of the damped least-squares step (NOTES: about 0.1).
    pub damping: f32,
    /// Maximum solver iterations per step.
    pub iterations: usize,
    /// Stop when the linear error is below this (m) and the angular error below 10x this (rad).
    pub tolerance: f32,
}

/// A built arm: the multibody, its link bodies and their collision shapes.
///
/// It is a template: an episode clones it ([`Arm::clone`] copies a few small sets, much
/// cheaper than building), so the template itself is shared read-only between threads.
#[derive(Debug, Clone)]
pub struct Arm {
    bodies: RigidBodySet,
    joints: MultibodyJointSet,
    /// Collision shapes of the links and the obstacles of the scene (the latter added by the
    /// scene, see `obstacles`).
    pub colliders: ColliderSet,
    /// Colliders attached to the arm links, in chain order (fingers and palm last).
    pub link_colliders: Vec<ColliderHandle>,
    /// The fingers' collider: the part that touches obstacles on the table.
    pub finger_collider: ColliderHandle,
    /// Handle of the last joint (wrist roll), whose link carries the gripper.
    last: MultibodyJointHandle,
    /// Orientation the gripper is held at (its orientation at the reset angles).
    grip_rotation: Rotation,
    ik: IkSettings,
    displacement: DVector<f32>,
}

impl Arm {
    /// Builds the arm at the joint angles `q0` (rad) and holds the gripper at the orientation
    /// it has there.
    pub fn new(q0: &[f32; JOINTS], ik: IkSettings) -> Arm {
        let mut bodies = RigidBodySet::new();
        let mut joints = MultibodyJointSet::new();
        let mut colliders = ColliderSet::new();
        let torso = Vector::from(BASE) + Vector::from(TORSO_OFFSET);
        let mut parent = bodies.insert(RigidBodyBuilder::fixed().translation(torso));
        let mut link_colliders = Vec::with_capacity(JOINTS + 2);
        let mut last = None;
        for (i, spec) in CHAIN.iter().enumerate() {
            // The link's mass sits at its origin, so Rapier's body Jacobian (taken at the
            // centre of mass) is the Jacobian of the link frame the IK compares to its target.
            let link = bodies.insert(RigidBodyBuilder::dynamic().additional_mass_properties(
                MassProperties::new(Vector::ZERO, 1.0, Vector::splat(1.0e-2)),
            ));
            let joint = RevoluteJointBuilder::new(spec.axis.vector())
                .local_anchor1(Vector::from(spec.offset))
                .local_anchor2(Vector::ZERO)
                .contacts_enabled(false);
            last = joints.insert(parent, link, joint, false);
            // Capsule from this link's origin to its child's origin (or the gripper).
            let end = match CHAIN.get(i + 1) {
                Some(next) => Vector::from(next.offset),
                None => Vector::new(GRIPPER_OFFSET - PALM_HALF_EXTENTS[0], 0.0, 0.0),
            };
            let shape = ColliderBuilder::capsule_from_endpoints(Vector::ZERO, end, LINK_RADII[i])
                .density(0.0)
                .sensor(true);
            link_colliders.push(colliders.insert_with_parent(shape, link, &mut bodies));
            parent = link;
        }
        let palm = ColliderBuilder::cuboid(
            PALM_HALF_EXTENTS[0],
            PALM_HALF_EXTENTS[1],
            PALM_HALF_EXTENTS[2],
        )
        .translation(Vector::new(GRIPPER_OFFSET + PALM_CENTRE, 0.0, 0.0))
        .density(0.0)
        .sensor(true);
        link_colliders.push(colliders.insert_with_parent(palm, parent, &mut bodies));
        let fingers = ColliderBuilder::cuboid(
            FINGER_HALF_EXTENTS[0],
            FINGER_HALF_EXTENTS[1],
            FINGER_HALF_EXTENTS[2],
        )
        .translation(Vector::new(GRIPPER_OFFSET, 0.0, 0.0))
        .density(0.0)
        .sensor(true);
        let finger_collider = colliders.insert_with_parent(fingers, parent, &mut bodies);
        link_colliders.push(finger_collider);

        let last = last.expect("the chain has joints and a fixed root");
        let mut arm = Arm {
            bodies,
            joints,
            colliders,
            link_colliders,
            finger_collider,
            last,
            grip_rotation: Rotation::IDENTITY,
            ik,
            displacement: DVector::zeros(0),
        };
        {
            let (mb, _) = arm.multibody_mut();
            mb.set_self_contacts_enabled(false);
        }
        let bodies = &arm.bodies;
        if let Some((mb, _)) = arm.joints.get_mut(arm.last) {
            // Right after insertion the root is a free joint: collapse it onto the fixed base.
            mb.forward_kinematics(bodies, true);
        }
        arm.displacement = DVector::zeros(arm.multibody().0.ndofs());
        arm.set_angles(q0);
        arm.grip_rotation = arm.wrist_pose().rotation;
        arm.sync_colliders();
        arm
    }

    fn multibody(&self) -> (&rapier3d::prelude::Multibody, usize) {
        self.joints
            .get(self.last)
            .expect("the arm's multibody exists")
    }

    fn multibody_mut(&mut self) -> (&mut rapier3d::prelude::Multibody, usize) {
        self.joints
            .get_mut(self.last)
            .expect("the arm's multibody exists")
    }

    /// The current joint angles (rad), in chain order.
    pub fn angles(&self) -> [f32; JOINTS] {
        let (mb, _) = self.multibody();
        let mut q = [0.0; JOINTS];
        // Link 0 is the fixed torso root; links 1..=7 carry the joints.
        for (qi, link) in q.iter_mut().zip(mb.links().skip(1)) {
            *qi = link.joint().coords()[3];
        }
        q
    }

    /// Sets the joint angles (rad) and updates the link poses.
    pub fn set_angles(&mut self, q: &[f32; JOINTS]) {
        let current = self.angles();
        let n = self.displacement.len();
        let mut disp = DVector::zeros(n);
        {
            let (mb, _) = self.multibody();
            for (i, link) in mb.links().skip(1).enumerate() {
                disp[link.assembly_id()] = q[i] - current[i];
            }
        }
        let bodies = &self.bodies;
        let (mb, _) = self
            .joints
            .get_mut(self.last)
            .expect("the arm's multibody exists");
        mb.apply_displacements(disp.as_slice());
        mb.forward_kinematics(bodies, false);
    }

    /// Pose of the wrist roll link (which carries the gripper).
    pub fn wrist_pose(&self) -> Pose {
        let (mb, link) = self.multibody();
        *mb.link(link)
            .expect("the last link exists")
            .local_to_world()
    }

    /// World position of the grip point (m).
    pub fn grip(&self) -> Vector {
        self.wrist_pose()
            .transform_point(Vector::new(GRIPPER_OFFSET + GRIP_OFFSET, 0.0, 0.0))
    }

    /// The orientation the gripper is held at.
    pub fn grip_rotation(&self) -> Rotation {
        self.grip_rotation
    }

    /// Moves the grip point towards `target` (m) with the gripper held at its reset
    /// orientation: damped least-squares IK from the current angles, then each limited joint
    /// clamped into its range (Rapier's IK ignores limits). Updates the link poses and the
    /// link colliders.
    pub fn move_grip_to(&mut self, target: Vector) {
        let wrist_target =
            target - self.grip_rotation * Vector::new(GRIPPER_OFFSET + GRIP_OFFSET, 0.0, 0.0);
        let options = InverseKinematicsOption {
            damping: self.ik.damping,
            max_iters: self.ik.iterations,
            constrained_axes: JointAxesMask::all(),
            epsilon_linear: self.ik.tolerance,
            epsilon_angular: self.ik.tolerance * 10.0,
        };
        let pose = Pose::from_parts(wrist_target, self.grip_rotation);
        self.displacement.fill(0.0);
        let bodies = &self.bodies;
        let (mb, link) = self
            .joints
            .get_mut(self.last)
            .expect("the arm's multibody exists");
        mb.inverse_kinematics(
            bodies,
            link,
            &options,
            &pose,
            |_| true,
            &mut self.displacement,
        );
        mb.apply_displacements(self.displacement.as_slice());
        // Clamp the limited joints.
        let mut clamp = DVector::zeros(self.displacement.len());
        let mut clamped = false;
        for (spec, l) in CHAIN.iter().zip(mb.links().skip(1)) {
            let q = l.joint().coords()[3];
            let qc = spec.clamp(q);
            if qc != q {
                clamp[l.assembly_id()] = qc - q;
                clamped = true;
            }
        }
        if clamped {
            mb.apply_displacements(clamp.as_slice());
        }
        mb.forward_kinematics(bodies, false);
        self.sync_colliders();
    }

    /// World poses of the arm's links, root (torso) first.
    pub fn link_poses(&self) -> Vec<Pose> {
        let (mb, _) = self.multibody();
        mb.links().map(|l| *l.local_to_world()).collect()
    }

    /// Moves every link collider to its link's current pose (Rapier's colliders do not follow
    /// multibody links outside of a physics step).
    fn sync_colliders(&mut self) {
        let (mb, _) = self
            .joints
            .get(self.last)
            .expect("the arm's multibody exists");
        for link in mb.links().skip(1) {
            let handle = link.rigid_body_handle();
            let pose = *link.local_to_world();
            if let Some(body) = self.bodies.get(handle) {
                for &c in body.colliders() {
                    if let Some(collider) = self.colliders.get_mut(c) {
                        let local = collider
                            .position_wrt_parent()
                            .copied()
                            .unwrap_or(Pose::IDENTITY);
                        collider.set_position(pose * local);
                    }
                }
            }
        }
    }
}
