//! `sprl analyze bisimulation`: figs. 3.5 to 3.8.

use std::path::Path;

use serde_json::json;

use super::StudyReport;
use crate::AnalysisError;
use crate::figures::{ContextPanel, ContextPathFigure, GridWorldsFigure, MetricsFigure};
use crate::mdp::{
    ContextGraph, FiniteMdp, GridWorld, MetricOptions, bisimulation_metric, d_mdp,
    lax_bisimulation_metric, policy_distance, shortest_context_path,
};
use crate::output::{csv, json, write_file};

/// Settings of the bisimulation study.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BisimulationSettings {
    /// The discount `gamma`; the metric weights are the thesis' `c_R = gamma`,
    /// `c_T = 1 - gamma`. The default 0.5 is the largest `gamma` for which the value bound
    /// (3.10) is guaranteed with these weights (`c_T >= gamma`).
    pub gamma: f64,
    /// The horizon `N` of the policy measure of section 3.2.6 (default 10).
    pub policy_horizon: usize,
}

impl Default for BisimulationSettings {
    fn default() -> Self {
        Self {
            gamma: 0.5,
            policy_horizon: 10,
        }
    }
}

/// The agent's start `[0 3]`.
pub const START: [usize; 2] = [0, 3];
/// The goal of the metric matrices (figs. 3.6, 3.7): on the diagonal `x + y = 3`.
pub const METRIC_GOAL: [usize; 2] = [2, 1];
/// The contexts of fig. 3.8.
pub const PATH_FROM: [usize; 2] = [1, 2];
/// The contexts of fig. 3.8.
pub const PATH_TO: [usize; 2] = [3, 2];

fn state(p: [usize; 2]) -> usize {
    GridWorld::state(p[0], p[1])
}

fn optimal_policy(mdp: &FiniteMdp, gamma: f64) -> Result<Vec<usize>, AnalysisError> {
    let v = mdp.optimal_values(gamma, 1e-12)?;
    Ok(mdp.greedy_policy(&v, gamma))
}

fn matrix_rows(m: &nalgebra::DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| m.row(i).iter().copied().collect())
        .collect()
}

/// Runs the bisimulation study and writes its files into `out`.
pub fn run_bisimulation(
    settings: &BisimulationSettings,
    out: &Path,
) -> Result<StudyReport, AnalysisError> {
    let gamma = settings.gamma;
    let options = MetricOptions::thesis(gamma);
    let hill = GridWorld::hill();
    let start = state(START);
    let mut files = Vec::new();

    // Fig. 3.5: optimal paths in the hill world.
    let mut panels = Vec::new();
    let mut paths_json = Vec::new();
    for goal in [[2, 1], [2, 2], [2, 3]] {
        let mdp = hill.mdp(goal)?;
        let policy = optimal_policy(&mdp, gamma)?;
        let path = hill.rollout(&policy, start, 8);
        paths_json.push(json!({"goal": goal, "path": path.iter().map(|&s| GridWorld::position(s)).collect::<Vec<_>>(),
                               "reaches_goal": path.contains(&state(goal))}));
        panels.push((state(goal), start, path));
    }
    files.extend(sprl_viz::save(
        &GridWorldsFigure {
            world: hill.clone(),
            panels,
        },
        &out.join("gridworlds"),
    )?);

    // Figs. 3.6 and 3.7: d_B and d_LB in the flat world.
    let flat = GridWorld::flat().mdp(METRIC_GOAL)?;
    let d_b = bisimulation_metric(&flat, &flat, &options)?;
    let d_lb = lax_bisimulation_metric(&flat, &flat, &options)?;
    files.push(write_file(
        out,
        "d_b.csv",
        &csv(
            &(0..16).map(|s| STATE_NAMES[s]).collect::<Vec<_>>(),
            matrix_rows(&d_b.values),
        ),
    )?);
    files.push(write_file(
        out,
        "d_lb.csv",
        &csv(
            &(0..16).map(|s| STATE_NAMES[s]).collect::<Vec<_>>(),
            matrix_rows(&d_lb.values),
        ),
    )?);
    let (a, b) = (state([0, 2]), state([1, 3]));
    let v = flat.optimal_values(gamma, 1e-12)?;
    let mut worst_lower: f64 = f64::NEG_INFINITY;
    let mut worst_order: f64 = f64::NEG_INFINITY;
    for s1 in 0..16 {
        for s2 in 0..16 {
            worst_lower =
                worst_lower.max(options.c_r * (v[s1] - v[s2]).abs() - d_lb.values[(s1, s2)]);
            worst_order = worst_order.max(d_lb.values[(s1, s2)] - d_b.values[(s1, s2)]);
        }
    }
    let lax_zero_pairs = (0..16)
        .flat_map(|i| (i + 1..16).map(move |j| (i, j)))
        .filter(|&(i, j)| d_lb.values[(i, j)] < 1e-12)
        .map(|(i, j)| [GridWorld::position(i), GridWorld::position(j)])
        .collect::<Vec<_>>();
    files.extend(sprl_viz::save(
        &MetricsFigure {
            metrics: vec![
                (
                    format!("d_B (3.7), goal [2 1], gamma = {gamma}"),
                    matrix_rows(&d_b.values),
                ),
                (
                    format!("d_LB (3.9), goal [2 1], gamma = {gamma}"),
                    matrix_rows(&d_lb.values),
                ),
            ],
            highlight: vec![(a, b)],
        },
        &out.join("metrics"),
    )?);

    // Fig. 3.8: d_MDP between neighbouring contexts and the shortest path.
    let mdps: Vec<FiniteMdp> = (0..16)
        .map(|s| hill.mdp(GridWorld::position(s)))
        .collect::<Result<_, _>>()?;
    let policies: Vec<Vec<usize>> = mdps
        .iter()
        .map(|m| optimal_policy(m, gamma))
        .collect::<Result<_, _>>()?;
    let mut bisim_edges = Vec::new();
    let mut policy_edges = Vec::new();
    let mut edge_rows = Vec::new();
    for i in 0..16 {
        for j in i + 1..16 {
            let ([xi, yi], [xj, yj]) = (GridWorld::position(i), GridWorld::position(j));
            if xi.abs_diff(xj) + yi.abs_diff(yj) != 1 {
                continue;
            }
            let d = d_mdp(&mdps[i], start, &mdps[j], start, &options)?;
            let d_back = d_mdp(&mdps[j], start, &mdps[i], start, &options)?;
            let pij = policy_distance(
                &policies[i],
                &policies[j],
                &mdps[j],
                start,
                settings.policy_horizon,
            );
            let pji = policy_distance(
                &policies[j],
                &policies[i],
                &mdps[i],
                start,
                settings.policy_horizon,
            );
            let p = 0.5 * (pij + pji);
            edge_rows.push(vec![
                xi as f64, yi as f64, xj as f64, yj as f64, d, d_back, pij, pji,
            ]);
            bisim_edges.push((i, j, d));
            policy_edges.push((i, j, p));
        }
    }
    files.push(write_file(
        out,
        "context_edges.csv",
        &csv(
            &[
                "from_x",
                "from_y",
                "to_x",
                "to_y",
                "d_mdp",
                "d_mdp_reverse",
                "policy_from_to",
                "policy_to_from",
            ],
            edge_rows,
        ),
    )?);
    let graph = |edges: &[(usize, usize, f64)]| {
        let mut adj = vec![Vec::new(); 16];
        for &(i, j, w) in edges {
            adj[i].push((j, w));
            adj[j].push((i, w));
        }
        ContextGraph { edges: adj }
    };
    let (from, to) = (state(PATH_FROM), state(PATH_TO));
    let linear = vec![from, state([2, 2]), to];
    let cost_of = |edges: &[(usize, usize, f64)], path: &[usize]| -> f64 {
        path.windows(2)
            .map(|w| {
                edges
                    .iter()
                    .find(|e| (e.0 == w[0] && e.1 == w[1]) || (e.0 == w[1] && e.1 == w[0]))
                    .map_or(f64::NAN, |e| e.2)
            })
            .sum()
    };
    let bisim_path = shortest_context_path(&graph(&bisim_edges), from, to)?;
    let policy_path = shortest_context_path(&graph(&policy_edges), from, to)?;
    files.extend(sprl_viz::save(
        &ContextPathFigure {
            world: hill.clone(),
            start,
            panels: vec![
                ContextPanel {
                    title: format!("d_MDP = d_LB(s0, s0) (3.2.4), cost {:.3}", bisim_path.cost),
                    edges: bisim_edges.clone(),
                    path: bisim_path.nodes.clone(),
                    linear: linear.clone(),
                },
                ContextPanel {
                    title: format!(
                        "policy measure (3.2.6, N = {}), cost {:.1}",
                        settings.policy_horizon, policy_path.cost
                    ),
                    edges: policy_edges.clone(),
                    path: policy_path.nodes.clone(),
                    linear: linear.clone(),
                },
            ],
        },
        &out.join("context_path"),
    )?);

    // Appendix A.2 in the grid world: a shifted reward changes d_MDP but not the policy.
    let base = hill.mdp(METRIC_GOAL)?;
    let shifted = base.with_affine_reward(1.0, 0.3);
    let shift_d = d_mdp(&base, start, &shifted, start, &options)?;
    let shift_p = policy_distance(
        &optimal_policy(&base, gamma)?,
        &optimal_policy(&shifted, gamma)?,
        &shifted,
        start,
        settings.policy_horizon,
    );

    let positions = |p: &[usize]| {
        p.iter()
            .map(|&s| GridWorld::position(s))
            .collect::<Vec<_>>()
    };
    let summary = json!({
        "study": "bisimulation",
        "gamma": gamma, "c_R": options.c_r, "c_T": options.c_t,
        "height_map_rows_top_to_bottom": hill.heights,
        "fig_3_5_paths": paths_json,
        "metrics": {
            "goal": METRIC_GOAL, "iterations_d_B": d_b.iterations, "iterations_d_LB": d_lb.iterations,
            "d_B_02_13": d_b.values[(a, b)], "d_LB_02_13": d_lb.values[(a, b)],
            "pairs_with_d_LB_zero": lax_zero_pairs,
            "max_of_cR_dV_minus_d_LB": worst_lower, "max_of_d_LB_minus_d_B": worst_order,
            "value_bound_3_10_holds": worst_lower <= 1e-9 && worst_order <= 1e-9,
        },
        "context_path": {
            "from": PATH_FROM, "to": PATH_TO,
            "d_mdp_shortest": positions(&bisim_path.nodes), "d_mdp_cost": bisim_path.cost,
            "d_mdp_linear_cost": cost_of(&bisim_edges, &linear),
            "policy_shortest": positions(&policy_path.nodes), "policy_cost": policy_path.cost,
            "policy_linear_cost": cost_of(&policy_edges, &linear),
            "policy_measure_symmetrised": "0.5 (d~(c_i, c_j) + d~(c_j, c_i))",
        },
        "reward_shift_a2": {"goal": METRIC_GOAL, "alpha": 1.0, "beta": 0.3, "d_mdp": shift_d,
                             "c_R_beta": options.c_r * 0.3, "policy_measure": shift_p},
    });
    files.push(write_file(out, "summary.json", &json(&summary))?);
    Ok(StudyReport { files, summary })
}

/// Column names `s_xy` for the metric CSVs.
const STATE_NAMES: [&str; 16] = [
    "s00", "s01", "s02", "s03", "s10", "s11", "s12", "s13", "s20", "s21", "s22", "s23", "s30",
    "s31", "s32", "s33",
];
