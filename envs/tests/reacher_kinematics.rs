//! Forward and inverse kinematics of the Fetch-like arm (thesis 5.2, 5.3): the reset angles
//! put the grip point where MuJoCo's Fetch has it, the gripper points down, and the IK
//! follows straight Cartesian paths within the joint limits.

use rapier3d::math::Vector;
use sprl_envs::reacher::arm::{Arm, CHAIN, IkSettings};
use sprl_envs::reacher::{OBSTACLE_RESET, REACHER_RESET};

fn ik() -> IkSettings {
    IkSettings {
        damping: 0.1,
        iterations: 10,
        tolerance: 1.0e-4,
    }
}

fn assert_close(actual: Vector, expected: [f32; 3], tol: f32, what: &str) {
    let d = (actual - Vector::from(expected)).length();
    assert!(
        d < tol,
        "{what}: {actual:?} is {d} m from {expected:?} (tolerance {tol})"
    );
}

#[test]
fn reset_angles_give_the_mujoco_start_positions() {
    // FetchReach's initial gripper position (NOTES), to 1 mm.
    let reacher = Arm::new(&REACHER_RESET, ik());
    assert_close(
        reacher.grip(),
        [1.34184, 0.74910, 0.53472],
        1.0e-3,
        "reacher start",
    );
    // The reach-avoid start is only known to the centimetre ("about (1.30, 1.12, 0.48)").
    let obstacle = Arm::new(&OBSTACLE_RESET, ik());
    assert_close(
        obstacle.grip(),
        [1.30, 1.12, 0.48],
        5.0e-3,
        "reach-avoid start",
    );
}

#[test]
fn gripper_points_down_at_both_resets() {
    for q in [REACHER_RESET, OBSTACLE_RESET] {
        let arm = Arm::new(&q, ik());
        let x = arm.grip_rotation() * Vector::X;
        assert_close(x, [0.0, 0.0, -1.0], 2.0e-2, "gripper axis");
    }
}

#[test]
fn set_angles_round_trips() {
    let mut arm = Arm::new(&REACHER_RESET, ik());
    arm.set_angles(&OBSTACLE_RESET);
    for (a, b) in arm.angles().iter().zip(OBSTACLE_RESET) {
        assert!((a - b).abs() < 1.0e-6, "{a} vs {b}");
    }
    assert_close(arm.grip(), [1.30, 1.12, 0.48], 5.0e-3, "after set_angles");
}

/// Walks the grip point in 5 cm steps (one full action) along a straight line and checks
/// every step lands on it with the gripper's orientation kept.
fn follow_line(q0: [f32; 7], direction: [f32; 3], steps: usize) -> f32 {
    let mut arm = Arm::new(&q0, ik());
    let start = arm.grip();
    let dir = Vector::from(direction).normalize();
    let rot0 = arm.grip_rotation();
    let mut worst: f32 = 0.0;
    for k in 1..=steps {
        let target = start + dir * (0.05 * k as f32);
        arm.move_grip_to(target);
        let err = (arm.grip() - target).length();
        worst = worst.max(err);
        let rot = arm.wrist_pose().rotation;
        let angle = (rot * rot0.inverse()).to_scaled_axis().length();
        assert!(
            angle < 1.0e-2,
            "orientation drifted by {angle} rad at step {k}"
        );
    }
    worst
}

#[test]
fn ik_follows_straight_cartesian_paths() {
    // Across the reacher's goal box from its start, and along the table from the
    // reach-avoid start.
    let cases = [
        (REACHER_RESET, [1.0, 0.0, 0.0], 3),
        (REACHER_RESET, [-1.0, 0.0, 0.0], 3),
        (REACHER_RESET, [0.0, 1.0, 0.0], 3),
        (REACHER_RESET, [0.0, -1.0, 0.0], 3),
        (REACHER_RESET, [0.0, 0.0, 1.0], 3),
        (REACHER_RESET, [0.0, 0.0, -1.0], 2),
        (REACHER_RESET, [-1.0, -1.0, 1.0], 3),
        (OBSTACLE_RESET, [0.0, -1.0, 0.0], 14),
        (OBSTACLE_RESET, [0.3, -1.0, 0.0], 10),
    ];
    for (q0, dir, steps) in cases {
        let worst = follow_line(q0, dir, steps);
        assert!(
            worst < 1.0e-3,
            "path {dir:?}: worst deviation {worst} m from the straight line"
        );
    }
}

#[test]
fn joint_limits_hold_when_the_target_is_out_of_reach() {
    let mut arm = Arm::new(&REACHER_RESET, ik());
    for k in 1..=60 {
        // Far behind and below the robot: the IK saturates the limited joints.
        let target = arm.grip() + Vector::new(-0.05, 0.03, -0.05);
        arm.move_grip_to(target);
        for (spec, q) in CHAIN.iter().zip(arm.angles()) {
            if let Some((lo, hi)) = spec.limits {
                assert!(
                    (lo - 1.0e-6..=hi + 1.0e-6).contains(&q),
                    "step {k}: {} = {q} outside [{lo}, {hi}]",
                    spec.name
                );
            }
        }
        assert!(arm.grip().is_finite());
    }
    // The saturation is real: some limited joint ended at one of its limits.
    let at_limit = CHAIN.iter().zip(arm.angles()).any(|(s, q)| {
        s.limits
            .is_some_and(|(lo, hi)| (q - lo).abs() < 1.0e-5 || (q - hi).abs() < 1.0e-5)
    });
    assert!(at_limit, "angles {:?} never reached a limit", arm.angles());
}
