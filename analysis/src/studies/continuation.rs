//! `sprl analyze continuation`: figs. 2.1 to 2.3.

use std::path::Path;

use nalgebra::DVector;
use serde_json::json;

use super::StudyReport;
use crate::AnalysisError;
use crate::continuation::{
    Homotopy, NewtonOptions, PredatorPrey, ReversedParameter, ThesisHomotopy, Trace, TraceEnd,
    TraceOptions, naive_continuation, newton_in_x, trace,
};
use crate::figures::{FunctionCurve, HomotopyFigure, PredatorPreyFigure};
use crate::output::{csv, json, write_file};

/// Which system to trace.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ContinuationProblem {
    /// The homotopy `H(x, lambda)` of thesis section 2 (figs. 2.1, 2.2).
    Homotopy,
    /// The predator-prey model (2.6) (fig. 2.3).
    PredatorPrey,
}

/// Algorithm 1 settings of the homotopy study: step `h = 0.1`, `eps_p = 2e-3` (an eighth of
/// the bump height 1/64: with a looser bound a prediction between the two roots, where
/// `0 < H <= 1/64`, is accepted and the corrector can jump to the other root curve),
/// `eps_n = 1e-10`.
pub fn homotopy_trace_options() -> TraceOptions {
    TraceOptions {
        step: 0.1,
        eps_p: 2e-3,
        ..TraceOptions::default()
    }
}

/// Algorithm 1 settings of the predator-prey study: `h = 0.02`, `eps_p = 0.02`, and the box
/// `|x0| <= 1.5`, `-1 <= x1 <= 3` (the branch from `(1, 0)` runs off to `x0 -> -infinity`
/// as the homotopy parameter returns towards 1).
pub fn predator_prey_trace_options() -> TraceOptions {
    TraceOptions {
        step: 0.02,
        eps_p: 0.02,
        x_bounds: Some((vec![-1.5, -1.0], vec![1.5, 3.0])),
        ..TraceOptions::default()
    }
}

/// Runs one continuation study and writes its files into `out`.
pub fn run_continuation(
    problem: ContinuationProblem,
    out: &Path,
) -> Result<StudyReport, AnalysisError> {
    match problem {
        ContinuationProblem::Homotopy => homotopy(out),
        ContinuationProblem::PredatorPrey => predator_prey(out),
    }
}

fn pairs(points: &[DVector<f64>]) -> Vec<(f64, f64)> {
    points.iter().map(|u| (u[0], u[1])).collect()
}

fn trace_rows(t: &Trace) -> Vec<Vec<f64>> {
    t.corrected
        .iter()
        .enumerate()
        .map(|(i, u)| {
            let mut row = vec![i as f64];
            row.extend(u.iter().copied());
            match t.predicted.get(i) {
                Some(p) => row.extend(p.iter().copied()),
                None => row.extend(std::iter::repeat_n(f64::NAN, u.len())),
            }
            row
        })
        .collect()
}

fn homotopy(out: &Path) -> Result<StudyReport, AnalysisError> {
    let h = ThesisHomotopy;
    let newton_options = NewtonOptions::default();
    let mut files = Vec::new();
    // Fig. 2.1 and plain Newton from a grid of starting points.
    let starts: Vec<f64> = (0..=1400).map(|k| -2.5 + 0.005 * f64::from(k)).collect();
    let lambdas = [("f", 1.0), ("g", 0.75), ("h", 0.0)];
    let mut functions = Vec::new();
    let mut grid_rows: Vec<Vec<f64>> = starts.iter().map(|&x| vec![x]).collect();
    let mut success = serde_json::Map::new();
    for (name, lambda) in lambdas {
        let c = ThesisHomotopy::centre(lambda);
        let width = 10f64.powf(-c);
        let mut xs: Vec<f64> = (0..=3000)
            .map(|k| -2.5 + 7.0 * f64::from(k) / 3000.0)
            .collect();
        xs.extend((0..=600).map(|k| c - 1.2 * width + 2.4 * width * f64::from(k) / 600.0));
        xs.retain(|x| (-2.5..=4.5).contains(x));
        xs.sort_by(f64::total_cmp);
        let samples: Vec<(f64, f64)> = xs
            .iter()
            .map(|&x| (x, ThesisHomotopy::eval(x, lambda)))
            .collect();
        let mut converged = 0usize;
        for (row, &x0) in grid_rows.iter_mut().zip(&starts) {
            let ok =
                newton_in_x(&h, &DVector::from_element(1, x0), lambda, &newton_options).is_ok();
            converged += usize::from(ok);
            row.push(f64::from(u8::from(ok)));
        }
        let fraction = converged as f64 / starts.len() as f64;
        success.insert(
            name.to_string(),
            json!({"lambda": lambda, "starts": starts.len(), "converged": converged, "fraction": fraction}),
        );
        functions.push(FunctionCurve {
            label: format!("{name} (lambda = {lambda})"),
            samples,
            newton_success: fraction,
        });
    }
    files.push(write_file(
        out,
        "newton_grid.csv",
        &csv(
            &["x0", "converged_f", "converged_g", "converged_h"],
            grid_rows,
        ),
    )?);
    // Algorithm 1 from both roots of f, and the naive scheme.
    let options = homotopy_trace_options();
    let mut traces = Vec::new();
    let mut endpoints = Vec::new();
    for (side, name) in [(0, "left"), (1, "right")] {
        let x0 = ThesisHomotopy::roots(1.0)[side];
        let t = trace(&h, &DVector::from_element(1, x0), &options)?;
        let TraceEnd::Root { x, beta } = &t.end else {
            return Err(AnalysisError::Unexpected(format!(
                "trace from {x0} ended with {:?}",
                t.end
            )));
        };
        let polished = newton_in_x(&h, x, 0.0, &newton_options)?;
        let analytic = ThesisHomotopy::roots(0.0);
        let nearest = if (x[0] - analytic[0]).abs() < (x[0] - analytic[1]).abs() {
            analytic[0]
        } else {
            analytic[1]
        };
        endpoints.push(json!({
            "start_root": name, "x0": x0, "predictor_steps": t.predicted.len(),
            "interpolated_root": x[0], "beta": beta, "H_at_interpolated": ThesisHomotopy::eval(x[0], 0.0),
            "polished_root": polished.x[0], "polish_iterations": polished.iterations,
            "analytic_root": nearest, "interpolation_error": x[0] - nearest,
            "polished_error": polished.x[0] - nearest,
            "min_alpha": t.alphas.iter().copied().fold(1.0, f64::min),
        }));
        files.push(write_file(
            out,
            &format!("predictor_{name}.csv"),
            &csv(
                &["step", "x", "lambda", "x_pred", "lambda_pred"],
                trace_rows(&t),
            ),
        )?);
        traces.push(t);
    }
    let schedule: Vec<f64> = (0..=100).map(|i| 1.0 - 0.01 * f64::from(i)).collect();
    let left = ThesisHomotopy::roots(1.0)[0];
    let naive = naive_continuation(
        &h,
        &DVector::from_element(1, left),
        &schedule,
        &newton_options,
    );
    let naive_rows = naive.corrected.iter().enumerate().map(|(i, u)| {
        let p = naive
            .predicted
            .get(i)
            .map_or([f64::NAN; 2], |p| [p[0], p[1]]);
        vec![i as f64, u[0], u[1], p[0], p[1]]
    });
    files.push(write_file(
        out,
        "naive.csv",
        &csv(
            &["step", "x", "lambda", "x_pred_next", "lambda_next"],
            naive_rows,
        ),
    )?);
    let naive_failure = naive.failure.as_ref().map(|(l, _)| *l);
    let figure = HomotopyFigure {
        functions,
        predictor_corrected: pairs(&traces[0].corrected),
        predictor_predicted: pairs(&traces[0].predicted),
        naive_corrected: pairs(&naive.corrected),
        naive_predicted: pairs(&naive.predicted),
        naive_failure,
    };
    files.extend(sprl_viz::save(&figure, &out.join("homotopy"))?);
    let summary = json!({
        "study": "continuation/homotopy",
        "newton_from_grid": success,
        "algorithm_1": {"step": options.step, "eps_p": options.eps_p, "eps_n": options.newton.tolerance, "traces": endpoints},
        "naive": {"dlambda": 0.01, "failed_at_lambda": naive_failure,
                   "error": naive.failure.as_ref().map(|(_, e)| e.to_string()),
                   "last_root": naive.corrected.last().map(|u| vec![u[0], u[1]])},
    });
    files.push(write_file(out, "summary.json", &json(&summary))?);
    Ok(StudyReport { files, summary })
}

/// Linear interpolation of `x0` along a trace that is monotone in lambda.
fn x0_at(trace: &[[f64; 3]], lambda: f64) -> Option<f64> {
    trace.windows(2).find_map(|w| {
        let (a, b) = (w[0], w[1]);
        let (lo, hi) = if a[2] <= b[2] { (a, b) } else { (b, a) };
        (lo[2] <= lambda && lambda <= hi[2] && hi[2] > lo[2])
            .then(|| lo[0] + (hi[0] - lo[0]) * (lambda - lo[2]) / (hi[2] - lo[2]))
    })
}

fn predator_prey(out: &Path) -> Result<StudyReport, AnalysisError> {
    let h = ReversedParameter(PredatorPrey);
    let options = predator_prey_trace_options();
    let mut files = Vec::new();
    let mut curves = Vec::new();
    let mut crossings = Vec::new();
    let mut traces_json = Vec::new();
    for root in PredatorPrey::roots_at_zero() {
        let t = trace(&h, &DVector::from_column_slice(&root), &options)?;
        let points: Vec<[f64; 3]> = t.corrected.iter().map(|u| [u[0], u[1], u[2]]).collect();
        let name = format!("({:.3}, {:.0})", root[0], root[1]);
        for b in &t.bifurcations {
            let e = b.estimate();
            // Two branches meeting report the same point: keep one marker per point.
            let seen = crossings.iter().any(|c: &[f64; 3]| {
                (c[0] - e[0]).abs() + (c[1] - e[1]).abs() + (c[2] - e[2]).abs() < 0.05
            });
            if !seen {
                crossings.push([e[0], e[1], e[2]]);
            }
        }
        let residual = t
            .corrected
            .iter()
            .map(|u| h.value(u).norm())
            .fold(0.0, f64::max);
        traces_json.push(json!({
            "start": root, "points": points.len(), "end": format!("{:?}", t.end),
            "max_residual": residual,
            "detected_crossings_homotopy_lambda": t.bifurcations.iter().map(|b| b.estimate()[2]).collect::<Vec<_>>(),
            "detected_crossings_model_lambda": t.bifurcations.iter().map(|b| 1.0 - b.estimate()[2]).collect::<Vec<_>>(),
            "min_homotopy_lambda": points.iter().map(|p| p[2]).fold(f64::INFINITY, f64::min),
        }));
        let stem = format!("trace_from_{:.2}_{:.0}", root[0], root[1]);
        files.push(write_file(
            out,
            &format!("{stem}.csv"),
            &csv(
                &["x0", "x1", "homotopy_lambda"],
                points.iter().map(|p| p.to_vec()),
            ),
        )?);
        curves.push((name, points));
    }
    // Where the curve from (1, 0) crosses the projections of the other two in (lambda, x0).
    let mut projected = Vec::new();
    let branch = &curves[1].1;
    for other in [&curves[0].1, &curves[2].1] {
        for w in branch.windows(2) {
            if let (Some(oa), Some(ob)) = (x0_at(other, w[0][2]), x0_at(other, w[1][2])) {
                let (da, db) = (w[0][0] - oa, w[1][0] - ob);
                if da * db < 0.0 {
                    let f = da / (da - db);
                    projected.push(w[0][2] + f * (w[1][2] - w[0][2]));
                }
            }
        }
    }
    let figure = PredatorPreyFigure { curves, crossings };
    files.extend(sprl_viz::save(&figure, &out.join("predator_prey"))?);
    let analytic_model = [
        PredatorPrey::crossing_with_third_branch(),
        PredatorPrey::crossing_with_trivial_branch(),
    ];
    let summary = json!({
        "study": "continuation/predator-prey",
        "parameterisation": "Algorithm 1 runs its parameter from 1 to 0; model lambda of (2.6) = 1 - homotopy lambda",
        "algorithm_1": {"step": options.step, "eps_p": options.eps_p, "eps_n": options.newton.tolerance},
        "traces": traces_json,
        "crossings_of_branch_from_1_0_in_lambda_x0_projection_homotopy_lambda": projected,
        "analytic_crossings_model_lambda": analytic_model,
        "analytic_crossings_homotopy_lambda": analytic_model.map(|l| 1.0 - l),
        "thesis_reports_homotopy_lambda": [0.18, 0.4],
    });
    files.push(write_file(out, "summary.json", &json(&summary))?);
    Ok(StudyReport { files, summary })
}
