//! Contacts between the arm and the obstacles of the modified reacher (thesis 5.3): a
//! straight push of the gripper collides exactly where the geometry says, the episode
//! freezes there, and a path through free space never reports a contact.

use sprl_core::env::Environment;
use sprl_envs::reacher::arm::FINGER_HALF_EXTENTS;
use sprl_envs::reacher::obstacles::{Rect, grip_region, obstacle_rects};
use sprl_envs::reacher::{ObstacleConfig, ReacherObstacle};

/// Constant action `a` at every step: every basis row sums to one, so theta = a in each row.
fn constant_theta(env: &ReacherObstacle, a: [f64; 2]) -> Vec<f64> {
    (0..env.theta_dim()).map(|i| a[i % 2]).collect()
}

/// Separating-axis test of two rectangles in the plane (independent of parry).
fn rects_overlap(a: &Rect, b: &Rect) -> bool {
    let corners = [a.corners(), b.corners()];
    for r in [a, b] {
        let (s, c) = r.yaw.sin_cos();
        for axis in [[c, s], [-s, c]] {
            let proj = |pts: &[[f64; 2]; 4]| {
                let v: Vec<f64> = pts
                    .iter()
                    .map(|p| p[0] * axis[0] + p[1] * axis[1])
                    .collect();
                (
                    v.iter().copied().fold(f64::INFINITY, f64::min),
                    v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                )
            };
            let (a0, a1) = proj(&corners[0]);
            let (b0, b1) = proj(&corners[1]);
            if a1 < b0 || b1 < a0 {
                return false;
            }
        }
    }
    true
}

/// The fingers' footprint at grip position `(x, y)`: the gripper points down, so the
/// fingers' local z lies along world x and their local y along world y.
fn fingers_at(x: f64, y: f64) -> Rect {
    Rect {
        centre: [x, y],
        half_extents: [FINGER_HALF_EXTENTS[2] as f64, FINGER_HALF_EXTENTS[1] as f64],
        yaw: 0.0,
    }
}

fn run(env: &ReacherObstacle, c: [f64; 2], a: [f64; 2]) -> (Vec<[f64; 3]>, bool, bool) {
    let theta = constant_theta(env, a);
    let mut trace = Vec::new();
    let (outcome, collided) = env
        .rollout_detailed(&c, &theta, Some(&mut trace))
        .expect("valid inputs");
    (trace, collided, outcome.success)
}

#[test]
fn straight_push_collides_where_the_geometry_says() {
    let env = ReacherObstacle::new(&ObstacleConfig::thesis()).unwrap();
    let start = env.start();
    let ([x_min, x_max], _) = grip_region();
    let mut contacts = 0;
    for c in [[0.09, 0.09], [0.05, 0.02], [0.01, 0.01], [0.02, 0.08]] {
        for dir in [[0.0, -1.0], [0.25, -1.0], [-0.3, -1.0], [0.12, -1.0]] {
            let (trace, collided, success) = run(&env, c, dir);
            // The first contact along the line (x held inside the walls), by 0.1 mm steps.
            let rects = obstacle_rects(c);
            let norm = (dir[0] * dir[0] + dir[1] * dir[1]).sqrt();
            let expected = (0..12_000)
                .map(|k| {
                    let s = k as f64 * 1.0e-4;
                    let x = (start[0] + s * dir[0] / norm).clamp(x_min, x_max);
                    [x, start[1] + s * dir[1] / norm]
                })
                .find(|p| {
                    rects
                        .iter()
                        .any(|r| rects_overlap(&fingers_at(p[0], p[1]), r))
                });
            let last = *trace.last().unwrap();
            match expected {
                Some(expected) => {
                    contacts += 1;
                    assert!(collided, "context {c:?}, direction {dir:?}: no contact");
                    assert!(!success);
                    let err =
                        ((last[0] - expected[0]).powi(2) + (last[1] - expected[1]).powi(2)).sqrt();
                    assert!(
                        err < 2.0e-3,
                        "context {c:?}, direction {dir:?}: stopped at {last:?}, \
                         geometry says {expected:?}"
                    );
                    // Frozen: the gripper does not move after the contact.
                    let first_stop = trace.iter().position(|p| p == &last).unwrap();
                    assert!(
                        first_stop < trace.len() - 1,
                        "contact only at the last step"
                    );
                }
                None => assert!(
                    !collided,
                    "context {c:?}, direction {dir:?}: contact at {last:?}, geometry says none"
                ),
            }
        }
    }
    assert!(
        contacts >= 8,
        "only {contacts} of the pushes meet an obstacle"
    );
}

#[test]
fn longer_obstacles_are_hit_earlier() {
    // Obstacle A grows from its fixed end at (1.14, 0.92) towards +x: a push straight down
    // the table at x = 1.30 clears it when short and hits it when long.
    let env = ReacherObstacle::new(&ObstacleConfig::thesis()).unwrap();
    let (short, _, _) = run(&env, [0.01, 0.01], [0.0, -1.0]);
    let (long, _, _) = run(&env, [0.09, 0.01], [0.0, -1.0]);
    let stop = |t: &Vec<[f64; 3]>| t.last().unwrap()[1];
    assert!(
        stop(&long) > stop(&short) + 0.1,
        "long A stops at y = {}, short at y = {}",
        stop(&long),
        stop(&short)
    );
}

#[test]
fn free_space_never_collides_and_walls_hold_the_gripper() {
    let env = ReacherObstacle::new(&ObstacleConfig::thesis()).unwrap();
    // Towards the far wall (+x): no obstacle there; the wall stops the gripper.
    let (trace, collided, _) = run(&env, [0.09, 0.09], [1.0, 0.0]);
    assert!(!collided);
    let last = trace.last().unwrap();
    let ([_, x_max], _) = grip_region();
    assert!(
        (last[0] - x_max).abs() < 2.0e-3,
        "stopped at x = {}",
        last[0]
    );
    // The height is held at 0.5.
    assert!((last[2] - 0.5).abs() < 2.0e-3, "height {}", last[2]);
    // No motion at all: no contact, nothing moves.
    let (trace, collided, _) = run(&env, [0.09, 0.09], [0.0, 0.0]);
    assert!(!collided);
    let d = (trace[0][0] - trace.last().unwrap()[0]).abs()
        + (trace[0][1] - trace.last().unwrap()[1]).abs();
    assert!(d < 1.0e-3);
}

/// Drives the arm through `waypoints` (xy, m) in straight segments of at most 3 cm per step,
/// with one basis function per step so theta is the list of per-step actions (a step covers
/// the follow fraction of the commanded 0.05 m per unit action).
fn drive_through(c: [f64; 2], waypoints: &[[f64; 2]]) -> (sprl_core::env::Outcome, bool) {
    let base = ObstacleConfig::thesis();
    let per_unit = base.action_scale * base.follow_fraction;
    let env = ReacherObstacle::new(&base).unwrap();
    let start = env.start();
    let mut pos = [start[0], start[1]];
    let mut steps: Vec<[f64; 2]> = Vec::new();
    for w in waypoints {
        let (dx, dy) = (w[0] - pos[0], w[1] - pos[1]);
        let n = ((dx.abs().max(dy.abs())) / 0.03).ceil() as usize;
        for _ in 0..n {
            steps.push([dx / n as f64, dy / n as f64]);
        }
        pos = *w;
    }
    assert!(steps.len() <= 150);
    // The path itself keeps the fingers off every obstacle.
    let rects = obstacle_rects(c);
    let mut p = [start[0], start[1]];
    for s in &steps {
        p = [p[0] + s[0], p[1] + s[1]];
        assert!(
            !rects
                .iter()
                .any(|r| rects_overlap(&fingers_at(p[0], p[1]), r)),
            "the test path itself touches an obstacle at {p:?}"
        );
    }
    let config = ObstacleConfig {
        steps: steps.len(),
        basis_functions: steps.len(),
        basis_offset: 0.0,
        basis_width: 1.0e-6,
        ..base
    };
    let env = ReacherObstacle::new(&config).unwrap();
    let theta: Vec<f64> = steps
        .iter()
        .flat_map(|s| [s[0] / per_unit, s[1] / per_unit])
        .collect();
    assert!(
        theta.iter().all(|a| a.abs() <= 1.0),
        "actions are not clipped"
    );
    env.rollout_detailed(&c, &theta, None).unwrap()
}

#[test]
fn a_curved_path_around_small_obstacles_reaches_the_goal() {
    // Down the table between B's tip and D's right end, then across to the goal under D.
    let (outcome, collided) =
        drive_through([0.01, 0.01], &[[1.40, 1.05], [1.40, 0.45], [1.30, 0.35]]);
    assert!(!collided);
    assert!(outcome.success, "{outcome:?}");
    assert!(outcome.reward > 0.0);
}

#[test]
fn the_target_tasks_are_solvable() {
    // Target context (0.08, 0.08): right of A, left above B, down between C and B's tip,
    // right above D, down past D's end, to the goal.
    let path = [
        [1.40, 1.05],
        [1.40, 0.77],
        [1.245, 0.77],
        [1.245, 0.605],
        [1.39, 0.605],
        [1.39, 0.45],
        [1.30, 0.35],
    ];
    let (outcome, collided) = drive_through([0.08, 0.08], &path);
    assert!(!collided, "{outcome:?}");
    assert!(outcome.success, "{outcome:?}");
}

#[test]
fn top_down_scene_matches_the_task() {
    let env = ReacherObstacle::new(&ObstacleConfig::thesis()).unwrap();
    let scene = env.top_down([0.08, 0.03]);
    let start = env.start();
    assert_eq!(scene.start, [start[0], start[1]]);
    assert_eq!(scene.goal, [1.30, 0.35]);
    assert_eq!(scene.obstacles, obstacle_rects([0.08, 0.03]));
    // A keeps its fixed end at (1.14, 0.92) and B at (1.47, 0.65) whatever their lengths:
    // the midpoint of the corners' short side is the fixed end.
    let end = |r: &Rect, side: [usize; 2]| {
        let k = r.corners();
        [
            (k[side[0]][0] + k[side[1]][0]) / 2.0,
            (k[side[0]][1] + k[side[1]][1]) / 2.0,
        ]
    };
    for c in [[0.01, 0.09], [0.09, 0.01]] {
        let r = obstacle_rects(c);
        let a = end(&r[0], [0, 3]);
        let b = end(&r[1], [1, 2]);
        assert!(
            (a[0] - 1.14).abs() < 1.0e-12 && (a[1] - 0.92).abs() < 1.0e-12,
            "{a:?}"
        );
        assert!(
            (b[0] - 1.47).abs() < 1.0e-12 && (b[1] - 0.65).abs() < 1.0e-12,
            "{b:?}"
        );
    }
    // The table spans x in [1.1, 1.5], y in [0.35, 1.15].
    let k = scene.table.corners();
    assert_eq!(k[0], [1.1, 0.35]);
    assert!((k[2][0] - 1.5).abs() < 1.0e-12 && (k[2][1] - 1.15).abs() < 1.0e-12);
    // Start and goal lie on the table, between its walls.
    for p in [scene.start, scene.goal] {
        assert!(
            (1.1..=1.5).contains(&p[0]) && (0.35..=1.15).contains(&p[1]),
            "{p:?}"
        );
    }
}
