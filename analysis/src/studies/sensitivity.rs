//! `sprl analyze sensitivity`: figs. 3.1 to 3.4.

use std::path::Path;

use nalgebra::{DVector, Vector2};
use serde_json::json;

use super::StudyReport;
use crate::AnalysisError;
use crate::figures::{GoalTrajectory, LqrGoalsFigure, LqrMpcFigure, QuarticFigure};
use crate::output::{csv, json, write_file};
use crate::sensitivity::{Lqr, MinimizeOptions, Quartic, simulate_mpc, trace_quartic};

/// Which problem to analyse.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SensitivityProblem {
    /// The quartic of section 3.1 (figs. 3.1, 3.2).
    Quartic,
    /// The LQR point mass of section 3.1.2 (figs. 3.3, 3.4).
    Lqr,
}

/// The initial state of both LQR figures (fig. 3.4 of the thesis; fig. 3.3 gives none).
pub const LQR_START: [f64; 2] = [-4.0, 3.0];
/// The goal of fig. 3.4.
pub const LQR_MPC_GOAL: [f64; 2] = [-1.0, 0.0];
/// The noise standard deviation per step and state component in fig. 3.4 (chosen).
pub const LQR_SIGMA: f64 = 0.1;
/// The goals generalised to in fig. 3.3 (chosen) besides `c_0 = [0 0]`.
pub const LQR_GOALS: [[f64; 2]; 4] = [[-3.0, 0.0], [2.0, 0.0], [-2.0, 2.0], [1.0, -2.0]];

/// Runs one sensitivity study and writes its files into `out`.
pub fn run_sensitivity(
    problem: SensitivityProblem,
    out: &Path,
) -> Result<StudyReport, AnalysisError> {
    match problem {
        SensitivityProblem::Quartic => quartic(out),
        SensitivityProblem::Lqr => lqr(out),
    }
}

fn quartic(out: &Path) -> Result<StudyReport, AnalysisError> {
    let contexts: Vec<f64> = (0..=50).map(|i| 1.0 - 0.01 * f64::from(i)).collect();
    let options = MinimizeOptions::default();
    let naive = trace_quartic(&contexts, 0.0, false, &options);
    let predictor = trace_quartic(&contexts, 0.0, true, &options);
    let mut files = Vec::new();
    for (name, t) in [("naive", &naive), ("predictor", &predictor)] {
        let rows = t
            .steps
            .iter()
            .map(|&(c, p, o)| vec![c, p, o, Quartic::optimum(c)]);
        files.push(write_file(
            out,
            &format!("quartic_{name}.csv"),
            &csv(
                &["c", "theta_start", "theta_opt", "theta_closed_form"],
                rows,
            ),
        )?);
    }
    let max_err = |t: &crate::sensitivity::ContextTrace| {
        t.steps
            .iter()
            .map(|&(c, _, o)| (o - Quartic::optimum(c)).abs())
            .fold(0.0, f64::max)
    };
    let figure = QuarticFigure {
        naive: naive.steps.clone(),
        naive_failure: naive.failure.as_ref().map(|(c, s, _)| (*c, *s)),
        predictor: predictor.steps.clone(),
    };
    files.extend(sprl_viz::save(&figure, &out.join("quartic"))?);
    let describe = |t: &crate::sensitivity::ContextTrace| {
        json!({
            "solved_contexts": t.steps.len(),
            "last_solved_c": t.steps.last().map(|s| s.0),
            "failed_at_c": t.failure.as_ref().map(|f| f.0),
            "failure_start_theta": t.failure.as_ref().map(|f| f.1),
            "failure": t.failure.as_ref().map(|f| f.2.to_string()),
            "max_error_vs_closed_form": max_err(t),
        })
    };
    let summary = json!({
        "study": "sensitivity/quartic",
        "dc": -0.01,
        "naive": describe(&naive),
        "sensitivity_predictor": describe(&predictor),
        "thesis_reports": {"naive_fails_at_c": 0.61, "predictor_reaches_c": 0.5},
    });
    files.push(write_file(out, "summary.json", &json(&summary))?);
    Ok(StudyReport { files, summary })
}

fn to_pairs(states: &[Vector2<f64>]) -> Vec<(f64, f64)> {
    states.iter().map(|s| (s[0], s[1])).collect()
}

fn lqr(out: &Path) -> Result<StudyReport, AnalysisError> {
    let lqr = Lqr::thesis_like();
    let n = lqr.horizon;
    let s0 = Vector2::new(LQR_START[0], LQR_START[1]);
    let c0 = DVector::from_column_slice(&[s0[0], s0[1], 0.0, 0.0]);
    let sol = lqr.solve(&c0)?;
    let sens = lqr.sensitivity(&sol)?;
    let plan = sol.actions(n);
    let optimal = lqr.rollout(&s0, plan.as_slice());
    let mut files = Vec::new();
    // Fig. 3.3: predictions for other goals, checked against re-solving.
    let mut predicted = Vec::new();
    let mut max_prediction_error: f64 = 0.0;
    let mut rows = Vec::new();
    for g in LQR_GOALS {
        let c = DVector::from_column_slice(&[s0[0], s0[1], g[0], g[1]]);
        let actions = &plan + sens.theta.rows(0, n) * (&c - &c0);
        let exact = lqr.solve(&c)?.actions(n);
        max_prediction_error = max_prediction_error.max((&actions - &exact).amax());
        let states = lqr.rollout(&s0, actions.as_slice());
        for (k, s) in states.iter().enumerate() {
            rows.push(vec![g[0], g[1], k as f64, s[0], s[1]]);
        }
        predicted.push(GoalTrajectory {
            goal: (g[0], g[1]),
            states: to_pairs(&states),
        });
    }
    for (k, s) in optimal.iter().enumerate() {
        rows.push(vec![0.0, 0.0, k as f64, s[0], s[1]]);
    }
    files.push(write_file(
        out,
        "lqr_goals.csv",
        &csv(&["goal_x", "goal_xdot", "step", "x", "xdot"], rows),
    )?);
    // Finite-difference check of all four sensitivity columns.
    let mut max_fd_error: f64 = 0.0;
    for j in 0..4 {
        let e = 1e-4;
        let (mut cp, mut cm) = (c0.clone(), c0.clone());
        cp[j] += e;
        cm[j] -= e;
        let fd = (lqr.solve(&cp)?.actions(n) - lqr.solve(&cm)?.actions(n)) / (2.0 * e);
        max_fd_error = max_fd_error.max((fd - sens.theta.view((0, j), (n, 1))).amax());
    }
    let uncontrolled: Vec<Vec<(f64, f64)>> = [-5.0, -2.5, 0.0, 2.5, 5.0]
        .iter()
        .flat_map(|&x| [-3.0, -1.0, 1.0, 3.0].map(|v| (x, v)))
        .map(|(x, v)| to_pairs(&lqr.rollout(&Vector2::new(x, v), &vec![0.0; n])))
        .collect();
    let figure = LqrGoalsFigure {
        uncontrolled,
        optimal: to_pairs(&optimal),
        predicted,
        max_prediction_error,
    };
    files.extend(sprl_viz::save(&figure, &out.join("lqr_goals"))?);
    // Fig. 3.4 and statistics over seeds.
    let goal = Vector2::new(LQR_MPC_GOAL[0], LQR_MPC_GOAL[1]);
    let run = simulate_mpc(&lqr, &s0, &goal, LQR_SIGMA, n, 0)?;
    let rows = run
        .open_loop
        .iter()
        .zip(&run.mpc)
        .enumerate()
        .map(|(k, (a, b))| vec![k as f64, a[0], a[1], b[0], b[1]]);
    files.push(write_file(
        out,
        "lqr_mpc.csv",
        &csv(&["step", "open_x", "open_xdot", "mpc_x", "mpc_xdot"], rows),
    )?);
    let seeds = 100u64;
    let (mut open_err, mut mpc_err, mut mpc_wins) = (0.0, 0.0, 0u32);
    for seed in 0..seeds {
        let r = simulate_mpc(&lqr, &s0, &goal, LQR_SIGMA, n, seed)?;
        let eo = (r.open_loop.last().expect("non-empty") - goal).norm();
        let em = (r.mpc.last().expect("non-empty") - goal).norm();
        open_err += eo / seeds as f64;
        mpc_err += em / seeds as f64;
        mpc_wins += u32::from(em < eo);
    }
    let figure = LqrMpcFigure {
        open_loop: to_pairs(&run.open_loop),
        mpc: to_pairs(&run.mpc),
        goal: (goal[0], goal[1]),
        sigma: LQR_SIGMA,
    };
    files.extend(sprl_viz::save(&figure, &out.join("lqr_mpc"))?);
    let eig = (nalgebra::Matrix2::identity() + lqr.a).complex_eigenvalues();
    let summary = json!({
        "study": "sensitivity/lqr",
        "system": {"A_rows": [[lqr.a[(0, 0)], lqr.a[(0, 1)]], [lqr.a[(1, 0)], lqr.a[(1, 1)]]], "B": lqr.b.as_slice(),
                    "Q_rows": [[lqr.q[(0, 0)], lqr.q[(0, 1)]], [lqr.q[(1, 0)], lqr.q[(1, 1)]]], "R": lqr.r,
                    "gamma": lqr.gamma, "horizon": n,
                    "eigenvalues_of_I_plus_A": eig.iter().map(|e| e.re).collect::<Vec<_>>()},
        "start": LQR_START,
        "goal_sensitivity": {"goals": LQR_GOALS, "max_abs_action_error_prediction_vs_resolve": max_prediction_error,
                              "max_abs_error_vs_finite_differences": max_fd_error},
        "mpc": {"goal": LQR_MPC_GOAL, "sigma": LQR_SIGMA, "steps": n, "seeds": seeds,
                 "mean_final_distance_open_loop": open_err, "mean_final_distance_mpc": mpc_err,
                 "mpc_closer_in_runs": mpc_wins},
    });
    files.push(write_file(out, "summary.json", &json(&summary))?);
    Ok(StudyReport { files, summary })
}
