//! The gate environment (thesis 2.3, 5.1): the theta layout, hand-computed episodes, the
//! controller switch, rewards, determinism of the noise, configuration errors and the shipped
//! parameter files, and the Rapier wall against its closed form.

use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;
use sprl_core::env::{EnvError, Environment};
use sprl_core::seed::StreamRng;
use sprl_envs::gate::{
    BASE_HALF_THICKNESS, ControllerPair, Crossing, Gate, GateConfig, GateWall, Reward, RewardKind,
    START, WALL_Y, analytic_crossing, crossing_x,
};

fn quiet() -> Gate {
    let config = GateConfig {
        noise_std: 0.0,
        ..GateConfig::thesis()
    };
    Gate::new(&config).expect("valid config")
}

fn rng(seed: u64) -> StreamRng {
    StreamRng::seed_from_u64(seed)
}

/// theta from its parts (thesis 5.1 layout).
fn theta(k1: [f64; 4], b1: [f64; 2], x1: f64, k2: [f64; 4], b2: [f64; 2], x2: f64) -> Vec<f64> {
    let mut t = Vec::with_capacity(14);
    t.extend_from_slice(&k1);
    t.extend_from_slice(&b1);
    t.push(x1);
    t.extend_from_slice(&k2);
    t.extend_from_slice(&b2);
    t.push(x2);
    t
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + b.abs())
}

#[test]
fn theta_layout_follows_the_authors_code() {
    let t: Vec<f64> = (0..14).map(f64::from).collect();
    let c = ControllerPair::from_theta(&t).expect("14 entries");
    assert_eq!(c.first.gain, [[0.0, 1.0], [2.0, 3.0]]);
    assert_eq!(c.first.offset, [4.0, 5.0]);
    assert_eq!(c.first.goal, [6.0, 2.5]);
    assert_eq!(c.second.gain, [[7.0, 8.0], [9.0, 10.0]]);
    assert_eq!(c.second.offset, [11.0, 12.0]);
    assert_eq!(c.second.goal, [13.0, 0.0]);
    // a = K (g - s) + k at s = [1, 2]: g - s = [5, 0.5].
    assert_eq!(c.first.action([1.0, 2.0]), [0.5 + 4.0, 10.0 + 1.5 + 5.0]);
}

/// theta = 0, no noise: the drift alone, x += 0.25 and y -= 0.05 per step. At y = 2.5
/// (step 50) x = 12.5, outside the gate [0, 0.1]: crash at [12.5, 2.5], no action cost,
/// reward 100 exp(-sqrt(12.5^2 + 2.5^2)).
#[test]
fn drift_only_crashes_at_the_hand_computed_point() {
    let gate = quiet();
    let mut trace = Vec::new();
    let e = gate
        .simulate(&[0.0, 0.1], &[0.0; 14], &mut rng(0), Some(&mut trace))
        .expect("valid inputs");
    assert!(e.crashed);
    assert!(close(e.final_state[0], 12.5, 1e-9), "{:?}", e.final_state);
    assert_eq!(e.final_state[1], 2.5);
    assert_eq!(e.action_cost, 0.0);
    assert_eq!(e.switch_step, Some(50));
    assert!(e.steps == 50 || e.steps == 51, "{}", e.steps);
    assert_eq!(trace.len(), e.steps + 1);
    assert_eq!(trace[0], [0.0, 5.0, 0.0]);
    assert_eq!(trace[1], [0.25, 4.95, 0.0]);
    assert_eq!(
        *trace.last().expect("non-empty"),
        [e.final_state[0], 2.5, 0.0]
    );
    let d = (12.5f64 * 12.5 + 2.5 * 2.5).sqrt();
    let out = gate
        .rollout(&[0.0, 0.1], &[0.0; 14], &mut rng(0), None)
        .expect("valid inputs");
    assert!(
        close(out.reward, 100.0 * (-d).exp(), 1e-9),
        "{}",
        out.reward
    );
    assert!(!out.success);
}

/// theta = 0 through a gate placed where the drift crosses: 100 steps, final [25, 0].
#[test]
fn drift_only_through_the_gate_ends_after_all_steps() {
    let gate = quiet();
    let mut trace = Vec::new();
    let e = gate
        .simulate(&[12.5, 0.1], &[0.0; 14], &mut rng(0), Some(&mut trace))
        .expect("valid inputs");
    assert!(!e.crashed);
    assert_eq!(e.steps, 100);
    assert_eq!(trace.len(), 101);
    assert!(close(e.final_state[0], 25.0, 1e-12));
    assert!(e.final_state[1].abs() < 1e-12, "{:?}", e.final_state);
    let out = gate
        .rollout(&[12.5, 0.1], &[0.0; 14], &mut rng(0), None)
        .expect("valid inputs");
    assert!(close(out.reward, 100.0 * (-25.0f64).exp(), 1e-9));
}

/// K_1 = 2 I, k_1 = -drift, x~_1 = 0; K_2 = 5 I, k_2 = -drift, x~_2 = 0. Then x stays 0;
/// under PD_1 the height error e_n = y_n - 2.5 = 2.5 * 0.9^n, so PD_2 takes over at the first
/// n with e_n < 0.01: n = 53 (e_52 = 0.0104, e_53 = 0.0094). Under PD_2, y_{53+m} = y_53 0.75^m.
/// The first PD_2 step crosses y = 2.5 at x = 0: through the gate [0, 0.1], into the wall for
/// the gate [1, 0.1]. Action costs are geometric sums.
fn two_stage() -> Vec<f64> {
    theta(
        [2.0, 0.0, 0.0, 2.0],
        [-5.0, 1.0],
        0.0,
        [5.0, 0.0, 0.0, 5.0],
        [-5.0, 1.0],
        0.0,
    )
}

#[test]
fn two_stage_controller_passes_a_wide_gate_and_reaches_the_origin() {
    let gate = quiet();
    let e = gate
        .simulate(&[0.0, 0.1], &two_stage(), &mut rng(0), None)
        .expect("valid inputs");
    assert_eq!(e.switch_step, Some(53));
    assert!(!e.crashed);
    assert_eq!(e.steps, 100);
    let q = 0.9f64;
    let y53 = 2.5 + 2.5 * q.powi(53);
    let y_final = y53 * 0.75f64.powi(47);
    assert_eq!(e.final_state[0], 0.0);
    assert!(
        close(e.final_state[1], y_final, 1e-9),
        "{:?}",
        e.final_state
    );
    // Phase 1: a = [-5, 1 - 2 e_n], n = 0..52.
    let phase1 = 53.0 * 25.0 + 53.0 - 4.0 * 2.5 * (1.0 - q.powi(53)) / (1.0 - q)
        + 4.0 * 6.25 * (1.0 - (q * q).powi(53)) / (1.0 - q * q);
    // Phase 2: a = [-5, 1 - 5 y_m], y_m = y53 0.75^m, m = 0..46.
    let r = 0.75f64;
    let phase2 = 47.0 * 25.0 + 47.0 - 10.0 * y53 * (1.0 - r.powi(47)) / (1.0 - r)
        + 25.0 * y53 * y53 * (1.0 - (r * r).powi(47)) / (1.0 - r * r);
    assert!(
        close(e.action_cost, phase1 + phase2, 1e-9),
        "{}",
        e.action_cost
    );
    let out = gate
        .rollout(&[0.0, 0.1], &two_stage(), &mut rng(0), None)
        .expect("valid inputs");
    assert!(out.success);
    let expected = 100.0 * (-y_final).exp() - 1e-4 * (phase1 + phase2);
    assert!(
        close(out.reward, expected, 1e-9),
        "{} vs {expected}",
        out.reward
    );
}

#[test]
fn two_stage_controller_crashes_into_a_gate_beside_its_path() {
    let gate = quiet();
    let mut trace = Vec::new();
    let e = gate
        .simulate(&[1.0, 0.1], &two_stage(), &mut rng(0), Some(&mut trace))
        .expect("valid inputs");
    assert!(e.crashed);
    assert_eq!(e.steps, 54);
    assert_eq!(e.final_state, [0.0, 2.5]);
    assert_eq!(trace.len(), 55);
    let out = gate
        .rollout(&[1.0, 0.1], &two_stage(), &mut rng(0), None)
        .expect("valid inputs");
    assert!(!out.success);
    let y53 = 2.5 + 2.5 * 0.9f64.powi(53);
    let phase1 = 53.0 * 25.0 + 53.0 - 4.0 * 2.5 * (1.0 - 0.9f64.powi(53)) / 0.1
        + 4.0 * 6.25 * (1.0 - 0.81f64.powi(53)) / 0.19;
    let last = 25.0 + (1.0 - 5.0 * y53).powi(2);
    let expected = 100.0 * (-2.5f64).exp() - 1e-4 * (phase1 + last);
    assert!(
        close(out.reward, expected, 1e-9),
        "{} vs {expected}",
        out.reward
    );
}

/// PD_2 pushes the mass back up (dy = +0.1 per step): PD_1 must not take over again.
#[test]
fn controller_two_acts_for_good_after_the_switch() {
    let gate = quiet();
    let t = theta([0.0; 4], [-5.0, 0.0], 0.0, [0.0; 4], [-5.0, 3.0], 0.0);
    let mut trace = Vec::new();
    let e = gate
        .simulate(&[0.0, 0.1], &t, &mut rng(0), Some(&mut trace))
        .expect("valid inputs");
    assert_eq!(e.switch_step, Some(50));
    assert!(!e.crashed);
    assert!(
        close(e.final_state[1], 2.5 + 50.0 * 0.1, 1e-9),
        "{:?}",
        e.final_state
    );
    // Strictly increasing after the switch.
    assert!(trace[51..].windows(2).all(|w| w[1][1] > w[0][1]));
    // An upward step through the wall line is never checked: no crash even far from the gate.
    let e = gate
        .simulate(&[-4.0, 0.1], &t, &mut rng(0), None)
        .expect("valid inputs");
    assert!(!e.crashed);
}

#[test]
fn rewards_match_hand_values() {
    let thesis = Reward {
        kind: RewardKind::Thesis,
        kappa: 100.0,
        nu: 1e-4,
    };
    assert_eq!(thesis.evaluate(0.0, 0.0), 100.0);
    assert!(close(
        thesis.evaluate(1.0, 1e4),
        100.0 / std::f64::consts::E - 1.0,
        1e-12
    ));
    assert_eq!(thesis.evaluate(2.0, 2e6), -100.0); // 13.5 - 200 clipped
    assert!(close(
        thesis.evaluate(0.5, 1.5e6),
        100.0 * (-0.5f64).exp() - 150.0,
        1e-12
    ));
    assert_eq!(thesis.evaluate(f64::INFINITY, f64::INFINITY), -100.0);
    let authors = Reward {
        kind: RewardKind::Authors,
        kappa: 10.0,
        nu: 1e-4,
    };
    assert_eq!(authors.evaluate(0.0, 0.0), 110.0);
    assert!(close(
        authors.evaluate(1.0, 1e4),
        100.0 + 10.0 / std::f64::consts::E - 1.0,
        1e-12
    ));
    assert_eq!(authors.evaluate(0.0, 1e7), 0.0);
    assert_eq!(authors.evaluate(1e3, 0.0), 100.0 + 10.0 * (-300.0f64).exp());
    assert!(thesis.evaluate(f64::NAN, 0.0).is_nan());
    assert!(authors.evaluate(f64::NAN, 0.0).is_nan());
}

#[test]
fn config_variants_pick_their_reward() {
    let thesis = Gate::new(&GateConfig::thesis()).expect("valid");
    assert_eq!(thesis.reward().kappa, 100.0);
    assert_eq!(thesis.theta_dim(), 14);
    let authors = Gate::new(&GateConfig::authors()).expect("valid");
    assert_eq!(authors.reward().kind, RewardKind::Authors);
    assert_eq!(authors.reward().kappa, 10.0);
    assert_eq!(authors.theta_dim(), 16);
    let custom = Gate::new(&GateConfig {
        kappa: Some(10.0),
        nu: Some(1e-3),
        ..GateConfig::thesis()
    })
    .expect("valid");
    assert_eq!(custom.reward().kappa, 10.0);
    assert_eq!(custom.reward().nu, 1e-3);
    // The authors' layout ignores theta[14..16].
    let mut t = two_stage();
    t.extend_from_slice(&[7.0, -7.0]);
    let quiet_authors = Gate::new(&GateConfig {
        noise_std: 0.0,
        ..GateConfig::authors()
    })
    .expect("valid");
    let a = quiet_authors
        .simulate(&[0.0, 0.1], &t, &mut rng(0), None)
        .expect("ok");
    let b = quiet()
        .simulate(&[0.0, 0.1], &two_stage(), &mut rng(0), None)
        .expect("ok");
    assert_eq!(a, b);
}

#[test]
fn bad_inputs_are_errors() {
    let gate = quiet();
    let r = gate.rollout(&[0.0, 0.1], &[0.0; 13], &mut rng(0), None);
    assert_eq!(
        r,
        Err(EnvError::WrongLength {
            what: "theta",
            expected: 14,
            actual: 13
        })
    );
    let r = gate.rollout(&[0.0], &[0.0; 14], &mut rng(0), None);
    assert!(matches!(
        r,
        Err(EnvError::WrongLength {
            what: "context",
            ..
        })
    ));
    let mut t = [0.0; 14];
    t[6] = f64::NAN;
    let r = gate.rollout(&[0.0, 0.1], &t, &mut rng(0), None);
    assert!(matches!(
        r,
        Err(EnvError::NotFinite {
            what: "theta",
            index: 6,
            ..
        })
    ));
    let r = gate.rollout(&[f64::INFINITY, 0.1], &[0.0; 14], &mut rng(0), None);
    assert!(matches!(
        r,
        Err(EnvError::NotFinite {
            what: "context",
            index: 0,
            ..
        })
    ));
    let authors = Gate::new(&GateConfig::authors()).expect("valid");
    assert!(
        authors
            .rollout(&[0.0, 0.1], &[0.0; 14], &mut rng(0), None)
            .is_err()
    );
    assert!(ControllerPair::from_theta(&[0.0; 3]).is_err());
}

/// Overflowing controllers stop with an infinite action cost: the reward is the clip floor.
#[test]
fn diverging_controller_gets_the_floor() {
    let gate = quiet();
    let t = theta(
        [-1e300, 0.0, 0.0, -1e300],
        [0.0; 2],
        0.0,
        [0.0; 4],
        [0.0; 2],
        0.0,
    );
    let e = gate
        .simulate(&[0.0, 0.1], &t, &mut rng(0), None)
        .expect("valid inputs");
    assert!(e.diverged);
    let out = gate
        .rollout(&[0.0, 0.1], &t, &mut rng(0), None)
        .expect("valid inputs");
    assert_eq!(out.reward, -100.0);
    assert!(!out.success);
    let authors = Gate::new(&GateConfig {
        noise_std: 0.0,
        ..GateConfig::authors()
    })
    .expect("valid");
    let mut t16 = t.clone();
    t16.extend_from_slice(&[0.0, 0.0]);
    let out = authors
        .rollout(&[0.0, 0.1], &t16, &mut rng(0), None)
        .expect("valid");
    assert_eq!(out.reward, 0.0);
}

#[test]
fn same_stream_same_episode() {
    let gate = Gate::new(&GateConfig::authors()).expect("valid");
    let mut t = two_stage();
    t.extend_from_slice(&[0.0, 0.0]);
    let run = |seed: u64| {
        let mut trace = Vec::new();
        let mut r = sprl_core::seed::stream(seed, sprl_core::seed::Stream::Episode, 3, 7);
        let out = gate
            .rollout(&[0.0, 0.3], &t, &mut r, Some(&mut trace))
            .expect("valid");
        (out, trace)
    };
    let (a, ta) = run(1);
    let (b, tb) = run(1);
    assert_eq!(a, b);
    assert_eq!(ta, tb);
    let (c, tc) = run(2);
    assert_ne!(ta, tc);
    assert_ne!(a.reward, c.reward);
}

/// The documented draw order: per step, x then y standard normal, scaled by noise_std.
#[test]
fn noise_is_drawn_x_then_y_per_step() {
    let std = 0.05;
    let gate = Gate::new(&GateConfig {
        noise_std: std,
        ..GateConfig::thesis()
    })
    .expect("valid");
    let mut trace = Vec::new();
    gate.simulate(&[12.5, 0.5], &[0.0; 14], &mut rng(9), Some(&mut trace))
        .expect("valid");
    let mut r = rng(9);
    let mut s = START;
    for p in trace.iter().skip(1).take(5) {
        let nx: f64 = r.sample(StandardNormal);
        let ny: f64 = r.sample(StandardNormal);
        s = [
            s[0] + 0.05 * (5.0 + std * nx),
            s[1] + 0.05 * (-1.0 + std * ny),
        ];
        assert_eq!([p[0], p[1]], s);
    }
}

#[test]
fn bad_config_names_the_parameter() {
    let cases: Vec<(GateConfig, &str, &str)> = vec![
        (
            GateConfig {
                dt: 0.0,
                ..GateConfig::thesis()
            },
            "dt",
            "0",
        ),
        (
            GateConfig {
                dt: -0.05,
                ..GateConfig::thesis()
            },
            "dt",
            "-0.05",
        ),
        (
            GateConfig {
                dt: f64::NAN,
                ..GateConfig::thesis()
            },
            "dt",
            "NaN",
        ),
        (
            GateConfig {
                steps: 0,
                ..GateConfig::thesis()
            },
            "steps",
            "0",
        ),
        (
            GateConfig {
                noise_std: -1.0,
                ..GateConfig::thesis()
            },
            "noise_std",
            "-1",
        ),
        (
            GateConfig {
                noise_std: f64::INFINITY,
                ..GateConfig::thesis()
            },
            "noise_std",
            "inf",
        ),
        (
            GateConfig {
                theta_dim: 15,
                ..GateConfig::thesis()
            },
            "theta_dim",
            "15",
        ),
        (
            GateConfig {
                kappa: Some(f64::NAN),
                ..GateConfig::thesis()
            },
            "kappa",
            "NaN",
        ),
        (
            GateConfig {
                nu: Some(-1e-4),
                ..GateConfig::thesis()
            },
            "nu",
            "-0.0001",
        ),
    ];
    for (config, parameter, value) in cases {
        let err = Gate::new(&config).expect_err(parameter);
        assert_eq!(err.parameter, parameter);
        assert_eq!(err.value, value);
        assert!(err.to_string().contains(parameter));
    }
}

#[test]
fn config_parses_from_the_setting_files() {
    for (file, expected) in [
        ("gate-precision.yaml", GateConfig::thesis()),
        ("gate-precision-authors.yaml", GateConfig::authors()),
    ] {
        let path = format!(
            "{}/../launch_scripts/params/{file}",
            env!("CARGO_MANIFEST_DIR")
        );
        let Ok(text) = std::fs::read_to_string(&path) else {
            // Settings are written by another part of the project; only test those present.
            assert_ne!(file, "gate-precision.yaml", "{path} is missing");
            continue;
        };
        let doc: serde_yaml_ng::Value = serde_yaml_ng::from_str(&text).expect("valid YAML");
        let mut section = doc["environment"]["ros__parameters"].clone();
        let map = section.as_mapping_mut().expect("a mapping");
        assert_eq!(map.remove("env"), Some("gate".into()));
        let config: GateConfig = serde_yaml_ng::from_value(section).expect("a gate config");
        assert_eq!(config.reward, expected.reward);
        assert!(close(config.noise_std, expected.noise_std, 1e-12));
        assert_eq!((config.steps, config.dt), (expected.steps, expected.dt));
        Gate::new(&config).expect("valid");
    }
    let unknown = "{reward: thesis, noise_std: 0.0, steps: 100, dt: 0.05, dtt: 1.0}";
    let err = serde_yaml_ng::from_str::<GateConfig>(unknown).expect_err("unknown field");
    assert!(err.to_string().contains("dtt"), "{err}");
    let bad_kind = "{reward: paper, noise_std: 0.0, steps: 100, dt: 0.05}";
    assert!(serde_yaml_ng::from_str::<GateConfig>(bad_kind).is_err());
    let minimal: GateConfig =
        serde_yaml_ng::from_str("{reward: authors, noise_std: 0.05, steps: 100, dt: 0.05}")
            .expect("defaults");
    assert_eq!(minimal.theta_dim, 14);
    assert_eq!(minimal.kappa, None);
}

/// Worst-case f32 error of the crossing x the Rapier cast reports, in length units: the ray
/// is f32 in the gate frame; the time of impact carries the rounding of the origin's height
/// above the box centre (`|o_y| + 1e-3`), amplified by `|d_x / d_y|` for flat steps.
fn f32_tolerance(gate_x: f64, half_width: f64, from: [f64; 2], to: [f64; 2]) -> f64 {
    let o = [from[0] - gate_x, from[1] - WALL_Y];
    let d = [to[0] - from[0], to[1] - from[1]];
    let eps = f64::from(f32::EPSILON);
    let thickness = GateWall::half_thickness_for(gate_x, from, to);
    8.0 * eps
        * ((1.0 + half_width.abs() + o[0].abs() + d[0].abs())
            + d[0].abs() * (thickness + o[1].abs()) / d[1].abs())
}

/// Random downward-crossing steps: Rapier's ray cast agrees with the closed form, except
/// within the f32 tolerance of a gate edge.
#[test]
fn rapier_agrees_with_the_analytic_crossing_on_random_steps() {
    let mut r = rng(42);
    let (mut crashes, mut passes, mut edge) = (0, 0, 0);
    for i in 0..20_000 {
        let gate_x = r.random_range(-5.0..5.0);
        let half_width = r.random_range(0.01..1.0);
        let wall = GateWall::new(gate_x, half_width, BASE_HALF_THICKNESS);
        // Mostly near the gate; some steps very flat, some long.
        let scale = [0.1, 1.0, 10.0, 1e3][i % 4];
        let from = [
            gate_x + scale * r.random_range(-1.0..1.0),
            WALL_Y + scale * r.random_range(0.0..1.0) * r.random_range(0.0..1.0),
        ];
        let flat = if i % 7 == 0 { 1e-6 } else { 1.0 };
        let to = [
            from[0] + scale * r.random_range(-2.0..2.0),
            WALL_Y - flat * scale * r.random_range(1e-9..1.0),
        ];
        let exact = analytic_crossing(gate_x, half_width, from, to).expect("crosses");
        let got = wall.check(from, to).expect("crosses");
        let tol = f32_tolerance(gate_x, half_width, from, to);
        let x = crossing_x(from, to).expect("crosses");
        let margin = ((x - gate_x).abs() - half_width).abs();
        match (exact, got) {
            (Crossing::Crash { x: a }, Crossing::Crash { x: b }) => {
                assert!(
                    (a - b).abs() <= tol,
                    "x {a} vs {b}, tol {tol}: {from:?} -> {to:?}"
                );
                crashes += 1;
            }
            (Crossing::Pass, Crossing::Pass) => passes += 1,
            _ => {
                assert!(
                    margin <= tol,
                    "{exact:?} vs {got:?}, margin {margin}, tol {tol}: {gate_x}, {half_width}, {from:?} -> {to:?}"
                );
                edge += 1;
            }
        }
    }
    eprintln!("{crashes} crashes, {passes} passes, {edge} edge cases");
    assert!(
        crashes > 5_000 && passes > 1_000,
        "{crashes} crashes, {passes} passes"
    );
    assert!(edge < 20, "{edge} edge cases");
}

/// Hand-placed steps: through the gap and then sideways into the wall's side face below the
/// line (a pass), exactly through a tile boundary, upwards through the wall (not checked),
/// and outside the f32 range of the colliders.
#[test]
fn rapier_wall_special_cases() {
    let wall = GateWall::new(0.0, 0.1, BASE_HALF_THICKNESS);
    // Crosses at x = 3 * 0.01 / 0.51 = 0.0588 < 0.1, then hits the right box's side face.
    assert_eq!(wall.check([0.0, 2.51], [3.0, 2.0]), Some(Crossing::Pass));
    assert_eq!(wall.check([5.0, 2.0], [5.0, 3.0]), None);
    assert_eq!(wall.check([5.0, 2.6], [5.0, 2.5]), None);
    // Starting on the line (alpha = 0): crash at the start's x.
    assert_eq!(
        wall.check([3.0, 2.5], [3.5, 2.4]),
        Some(Crossing::Crash { x: 3.0 })
    );
    // Across the boundary between the first and second tiles (gate frame x = 1.1).
    match wall.check([1.1, 2.6], [1.1, 2.4]) {
        Some(Crossing::Crash { x }) => assert!((x - 1.1).abs() < 1e-6),
        other => panic!("{other:?}"),
    }
    // Far out on the last tiles.
    for x0 in [1e5, -3e8, 7e13] {
        match wall.check([x0, 2.6], [x0, 2.4]) {
            Some(Crossing::Crash { x }) => assert!((x - x0).abs() <= 1e-6 * x0.abs()),
            other => panic!("{x0}: {other:?}"),
        }
    }
    // Beyond RAPIER_RANGE the closed form decides.
    assert_eq!(
        wall.check([2e15, 2.6], [2e15, 2.4]),
        Some(Crossing::Crash { x: 2e15 })
    );
    // The colliders: four boxes per side, top faces on the wall line.
    assert_eq!(wall.colliders().len(), 8);
    for (_, co) in wall.colliders().iter() {
        let aabb = co.compute_aabb();
        assert!((aabb.maxs.y).abs() < 1e-7, "{aabb:?}");
        assert!(
            aabb.mins.x >= 0.1 - 1e-6 || aabb.maxs.x <= -0.1 + 1e-6,
            "{aabb:?}"
        );
    }
}

/// Whole rollouts, Rapier vs closed form: thousands of random contexts and controllers (near
/// a working controller, and uniform in the authors' theta bounds +-10). The outcomes agree
/// unless a crossing came within the f32 tolerance of a gate edge.
#[test]
fn rapier_rollouts_agree_with_analytic_rollouts() {
    let gate = Gate::new(&GateConfig::thesis()).expect("valid");
    let mut r = rng(7);
    let base = two_stage();
    let (mut crashed, mut passed, mut skipped) = (0, 0, 0);
    for i in 0..6_000 {
        let context = [r.random_range(-5.0..5.0), r.random_range(0.1..0.5)];
        let t: Vec<f64> = if i % 2 == 0 {
            let mut t = base.clone();
            t[6] = context[0] + r.random_range(-1.0..1.0);
            for v in t.iter_mut() {
                *v += r.random_range(-0.5..0.5);
            }
            t
        } else {
            (0..14).map(|_| r.random_range(-10.0..10.0)).collect()
        };
        let mut trace_a = Vec::new();
        let mut trace_r = Vec::new();
        let a = gate
            .simulate_analytic(&context, &t, &mut rng(i), Some(&mut trace_a))
            .expect("valid");
        let b = gate
            .simulate(&context, &t, &mut rng(i), Some(&mut trace_r))
            .expect("valid");
        // The closest approach of any downward crossing to a gate edge, and its tolerance.
        let near_edge = trace_a.windows(2).any(|w| {
            let (from, to) = ([w[0][0], w[0][1]], [w[1][0], w[1][1]]);
            crossing_x(from, to).is_some_and(|x| {
                let margin = ((x - context[0]).abs() - context[1]).abs();
                margin <= f32_tolerance(context[0], context[1], from, to)
            })
        });
        if near_edge {
            skipped += 1;
            continue;
        }
        assert_eq!(
            a.crashed,
            b.crashed,
            "rollout {i}: {context:?} {t:?}\n{:?}\n{:?}",
            &trace_a[trace_a.len().saturating_sub(3)..],
            &trace_r[trace_r.len().saturating_sub(3)..]
        );
        assert_eq!(a.steps, b.steps, "rollout {i}");
        assert_eq!(a.action_cost, b.action_cost, "rollout {i}");
        if a.crashed {
            crashed += 1;
            // The trace holds the crash point, not the step's end: bound the f32 error with
            // the partial step from the last state to the crash point, times a margin.
            let from = [trace_a[trace_a.len() - 2][0], trace_a[trace_a.len() - 2][1]];
            let tol = 4.0 * f32_tolerance(context[0], context[1], from, a.final_state);
            assert!(
                (a.final_state[0] - b.final_state[0]).abs() <= tol,
                "rollout {i}: {:?} vs {:?}",
                a.final_state,
                b.final_state
            );
            assert_eq!(b.final_state[1], WALL_Y);
        } else {
            passed += 1;
            assert_eq!(a.final_state, b.final_state, "rollout {i}");
        }
    }
    eprintln!("{crashed} crashed, {passed} passed, {skipped} near an edge");
    assert!(
        crashed > 1_000 && passed > 500,
        "{crashed} crashed, {passed} passed"
    );
    assert!(skipped < 10, "{skipped} rollouts near an edge");
}
