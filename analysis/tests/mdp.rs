//! Checks the Kantorovich distance (3.8), the metrics (3.7) and (3.9), the value bound
//! (3.10), the grid-world symmetry of figs. 3.6 and 3.7, the reward shift of appendix A.2
//! and the context shortest path.

use approx::assert_relative_eq;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sprl_analysis::mdp::*;

fn line(i: usize, j: usize) -> f64 {
    i.abs_diff(j) as f64
}

#[test]
fn kantorovich_of_point_masses_is_the_ground_distance() {
    let d = |i: usize, j: usize| [[0.0, 2.5, 4.0], [2.5, 0.0, 1.0], [4.0, 1.0, 0.0]][i][j];
    for i in 0..3 {
        for j in 0..3 {
            assert_eq!(
                kantorovich(&vec![(i, 1.0)], &vec![(j, 1.0)], d).unwrap(),
                d(i, j)
            );
        }
    }
    // The same through the transport LP itself, with zero-mass entries present.
    let cost = vec![
        vec![0.0, 2.5, 4.0],
        vec![2.5, 0.0, 1.0],
        vec![4.0, 1.0, 0.0],
    ];
    let c = transport_cost(&[0.0, 1.0, 0.0], &[0.0, 0.0, 1.0], &cost).unwrap();
    assert_relative_eq!(c, 1.0, epsilon = 1e-15);
    let c = transport_cost(&[1.0, 0.0, 0.0], &[0.0, 0.0, 1.0], &cost).unwrap();
    assert_relative_eq!(c, 4.0, epsilon = 1e-15);
}

#[test]
fn kantorovich_hand_checked_stochastic_cases() {
    // On the line 0-1-2: move 0.5 from 0 to 2 (cost 2 x 0.5 = 1), or 0.5 from 0 to 1 and
    // 0.5 from 1 to 2 (also 1).
    let p = vec![(0, 0.5), (1, 0.5)];
    let q = vec![(1, 0.5), (2, 0.5)];
    assert_relative_eq!(kantorovich(&p, &q, line).unwrap(), 1.0, epsilon = 1e-12);
    // 0.4 must go from 0 to 1 or 2, 0.2 from 1 to 2 ... the CDF gaps are 0.4 and 0.2.
    let p = vec![(0, 0.6), (1, 0.1), (2, 0.3)];
    let q = vec![(0, 0.2), (1, 0.3), (2, 0.5)];
    assert_relative_eq!(kantorovich(&p, &q, line).unwrap(), 0.6, epsilon = 1e-12);
    // A non-metric cost where the greedy choice is wrong: supplies (0.5, 0.5) at a, b;
    // demands at x, y; cost a->x 1, a->y 2, b->x 1, b->y 10. Greedy a->x leaves b->y (5.5);
    // optimal a->y, b->x costs 0.5 * 2 + 0.5 * 1 = 1.5.
    let cost = vec![vec![1.0, 2.0], vec![1.0, 10.0]];
    assert_relative_eq!(
        transport_cost(&[0.5, 0.5], &[0.5, 0.5], &cost).unwrap(),
        1.5,
        epsilon = 1e-12
    );
    // Unequal masses are refused.
    assert!(matches!(
        transport_cost(&[0.5], &[0.6], &[vec![1.0]]),
        Err(MdpError::MassMismatch(..))
    ));
}

#[test]
fn kantorovich_on_a_line_equals_the_cdf_formula() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..50 {
        let n = 6;
        let mut p: Vec<f64> = (0..n).map(|_| rng.random::<f64>()).collect();
        let mut q: Vec<f64> = (0..n).map(|_| rng.random::<f64>()).collect();
        let (sp, sq): (f64, f64) = (p.iter().sum(), q.iter().sum());
        p.iter_mut().for_each(|x| *x /= sp);
        q.iter_mut().for_each(|x| *x /= sq);
        let mut cdf_gap = 0.0;
        let (mut fp, mut fq) = (0.0, 0.0);
        for i in 0..n - 1 {
            fp += p[i];
            fq += q[i];
            cdf_gap += (fp - fq).abs();
        }
        let pd: Distribution = p.iter().copied().enumerate().collect();
        let qd: Distribution = q.iter().copied().enumerate().collect();
        assert_relative_eq!(
            kantorovich(&pd, &qd, line).unwrap(),
            cdf_gap,
            epsilon = 1e-12
        );
    }
}

fn random_mdp(rng: &mut ChaCha8Rng, n: usize, na: usize) -> FiniteMdp {
    let transitions = (0..n)
        .map(|_| {
            (0..na)
                .map(|_| {
                    let w: Vec<f64> = (0..n).map(|_| rng.random::<f64>().powi(3)).collect();
                    let s: f64 = w.iter().sum();
                    w.into_iter().enumerate().map(|(t, x)| (t, x / s)).collect()
                })
                .collect()
        })
        .collect();
    let rewards = (0..n)
        .map(|_| (0..na).map(|_| rng.random::<f64>()).collect())
        .collect();
    FiniteMdp::new(transitions, rewards).unwrap()
}

#[test]
fn value_bound_3_10_holds_on_random_mdps_when_c_t_is_at_least_gamma() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for trial in 0..12 {
        let gamma = [0.3, 0.5][trial % 2];
        let mdp = random_mdp(&mut rng, 4, 2);
        let o = MetricOptions::thesis(gamma);
        let v = mdp.optimal_values(gamma, 1e-12).unwrap();
        let d_b = bisimulation_metric(&mdp, &mdp, &o).unwrap().values;
        let d_lb = lax_bisimulation_metric(&mdp, &mdp, &o).unwrap().values;
        for s1 in 0..4 {
            for s2 in 0..4 {
                let lower = o.c_r * (v[s1] - v[s2]).abs();
                assert!(
                    lower <= d_lb[(s1, s2)] + 1e-8,
                    "trial {trial}: {lower} > d_LB {}",
                    d_lb[(s1, s2)]
                );
                assert!(
                    d_lb[(s1, s2)] <= d_b[(s1, s2)] + 1e-8,
                    "trial {trial}: d_LB > d_B"
                );
            }
            assert!(d_b[(s1, s1)].abs() < 1e-9 && d_lb[(s1, s1)].abs() < 1e-9);
        }
    }
}

#[test]
fn value_bound_3_10_fails_with_the_thesis_weights_for_large_gamma() {
    // s0 -> s2 (reward 1 forever), s1 -> s3 (reward 0 forever), one action. With
    // c_T = 1 - gamma < gamma: d(s2, s3) = c_R / (1 - c_T) = 1 but
    // c_R |V(s2) - V(s3)| = gamma / (1 - gamma) = 9 at gamma = 0.9.
    let mdp = FiniteMdp::new(
        vec![
            vec![vec![(2, 1.0)]],
            vec![vec![(3, 1.0)]],
            vec![vec![(2, 1.0)]],
            vec![vec![(3, 1.0)]],
        ],
        vec![vec![0.0], vec![0.0], vec![1.0], vec![0.0]],
    )
    .unwrap();
    let gamma = 0.9;
    let v = mdp.optimal_values(gamma, 1e-12).unwrap();
    let thesis = MetricOptions::thesis(gamma);
    let d = lax_bisimulation_metric(&mdp, &mdp, &thesis).unwrap().values;
    assert_relative_eq!(d[(2, 3)], 1.0, epsilon = 1e-8);
    assert!(thesis.c_r * (v[2] - v[3]).abs() > d[(2, 3)] + 1.0);
    // With c_T = gamma (Ferns et al.'s condition) the bound holds again.
    let ferns = MetricOptions {
        c_r: 1.0 - gamma,
        c_t: gamma,
        ..thesis
    };
    let d = lax_bisimulation_metric(&mdp, &mdp, &ferns).unwrap().values;
    for (a, b) in [(0, 1), (2, 3), (0, 3)] {
        assert!(ferns.c_r * (v[a] - v[b]).abs() <= d[(a, b)] + 1e-8);
    }
}

#[test]
fn mirrored_states_are_lax_bisimilar_but_not_bisimilar() {
    let world = GridWorld::flat();
    // The goal [2 1] lies on the diagonal x + y = 3 about which [0 2] and [1 3] are mirrored.
    let mdp = world.mdp([2, 1]).unwrap();
    let o = MetricOptions::thesis(0.5);
    let d_b = bisimulation_metric(&mdp, &mdp, &o).unwrap().values;
    let d_lb = lax_bisimulation_metric(&mdp, &mdp, &o).unwrap().values;
    let (a, b) = (GridWorld::state(0, 2), GridWorld::state(1, 3));
    assert!(d_lb[(a, b)].abs() < 1e-12, "d_LB = {}", d_lb[(a, b)]);
    assert!(d_b[(a, b)] > 1e-3, "d_B = {}", d_b[(a, b)]);
    // Every mirrored pair (x, y) <-> (3 - y, 3 - x) has d_LB = 0.
    for s in 0..16 {
        let [x, y] = GridWorld::position(s);
        let m = GridWorld::state(3 - y, 3 - x);
        assert!(d_lb[(s, m)].abs() < 1e-12);
    }
    // States that are not mirror images, [0 0] and [1 1], keep a positive distance.
    assert!(d_lb[(GridWorld::state(0, 0), GridWorld::state(1, 1))] > 1e-3);
}

#[test]
fn reward_shift_of_appendix_a2_shifts_values_and_keeps_the_policy() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for _ in 0..5 {
        let gamma = 0.8;
        let m1 = random_mdp(&mut rng, 5, 3);
        let (alpha, beta) = (2.5, -0.7);
        let m2 = m1.with_affine_reward(alpha, beta);
        let v1 = m1.optimal_values(gamma, 1e-12).unwrap();
        let v2 = m2.optimal_values(gamma, 1e-12).unwrap();
        for s in 0..5 {
            assert_relative_eq!(v2[s], alpha * v1[s] + beta / (1.0 - gamma), epsilon = 1e-9);
        }
        assert_eq!(m1.greedy_policy(&v1, gamma), m2.greedy_policy(&v2, gamma));
    }
    // In the grid world the policy measure of 3.2.6 sees no difference, d_LB does (>= c_R b).
    let world = GridWorld::hill();
    let gamma = 0.5;
    let m1 = world.mdp([2, 1]).unwrap();
    let m2 = m1.with_affine_reward(1.0, 0.3);
    let p1 = m1.greedy_policy(&m1.optimal_values(gamma, 1e-12).unwrap(), gamma);
    let p2 = m2.greedy_policy(&m2.optimal_values(gamma, 1e-12).unwrap(), gamma);
    let start = GridWorld::state(0, 3);
    assert_eq!(policy_distance(&p1, &p2, &m2, start, 10), 0.0);
    let o = MetricOptions::thesis(gamma);
    assert!(d_mdp(&m1, start, &m2, start, &o).unwrap() >= o.c_r * 0.3 - 1e-9);
}

#[test]
fn dijkstra_finds_the_cheaper_detour() {
    // 0 - 1 - 2 directly costs 5 + 5, the detour 0 - 3 - 4 - 2 costs 1 + 1 + 1.
    let graph = ContextGraph {
        edges: vec![
            vec![(1, 5.0), (3, 1.0)],
            vec![(0, 5.0), (2, 5.0)],
            vec![(1, 5.0), (4, 1.0)],
            vec![(0, 1.0), (4, 1.0)],
            vec![(3, 1.0), (2, 1.0)],
        ],
    };
    let path = shortest_context_path(&graph, 0, 2).unwrap();
    assert_eq!(path.nodes, vec![0, 3, 4, 2]);
    assert_relative_eq!(path.cost, 3.0);
}

#[test]
fn hill_world_moves_respect_heights() {
    let w = GridWorld::hill();
    let top = GridWorld::state(2, 2);
    // The top can only be entered from [2 1].
    for s in 0..16 {
        for a in Action::ALL {
            if w.successor(s, a) == top && s != top {
                assert_eq!(s, GridWorld::state(2, 1));
            }
        }
    }
    assert_eq!(
        w.successor(GridWorld::state(0, 3), Action::Left),
        GridWorld::state(0, 3)
    );
    assert_relative_eq!(w.reward(top, [2, 2]), 1.0);
}
