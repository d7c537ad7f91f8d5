//! Checks the KKT sensitivity (3.2) and its LICQ / second-order checks (appendix A.1), the
//! quartic's traced optimum against its closed form, and the LQR sensitivities against
//! finite differences of re-solved problems.

use approx::assert_relative_eq;
use nalgebra::{DMatrix, DVector, Vector2};
use sprl_analysis::sensitivity::*;

/// `min (t0 - c)^2 + t1^2` s.t. `k_j * t0 - 1 <= 0` for each `k_j` of `ks`: for `c > 1` the
/// constraint(s) are active at `t0 = 1` with `lambda = 2 (c - 1) / k`, so `dt0/dc = 0`.
struct Box1 {
    ks: Vec<f64>,
    curvature: f64,
}
impl ParametricProgram for Box1 {
    fn n_theta(&self) -> usize {
        2
    }
    fn n_c(&self) -> usize {
        1
    }
    fn n_ineq(&self) -> usize {
        self.ks.len()
    }
    fn objective(&self, t: &DVector<f64>, c: &DVector<f64>) -> f64 {
        (t[0] - c[0]).powi(2) + self.curvature * t[1] * t[1]
    }
    fn objective_gradient(&self, t: &DVector<f64>, c: &DVector<f64>) -> DVector<f64> {
        DVector::from_column_slice(&[2.0 * (t[0] - c[0]), 2.0 * self.curvature * t[1]])
    }
    fn lagrangian_hessian(
        &self,
        _: &DVector<f64>,
        _: &DVector<f64>,
        _: &DVector<f64>,
        _: &DVector<f64>,
    ) -> DMatrix<f64> {
        DMatrix::from_row_slice(2, 2, &[2.0, 0.0, 0.0, 2.0 * self.curvature])
    }
    fn lagrangian_cross(
        &self,
        _: &DVector<f64>,
        _: &DVector<f64>,
        _: &DVector<f64>,
        _: &DVector<f64>,
    ) -> DMatrix<f64> {
        DMatrix::from_row_slice(2, 1, &[-2.0, 0.0])
    }
    fn ineq(&self, t: &DVector<f64>, _: &DVector<f64>) -> DVector<f64> {
        DVector::from_iterator(self.ks.len(), self.ks.iter().map(|k| k * t[0] - k))
    }
    fn ineq_jacobian(&self, _: &DVector<f64>, _: &DVector<f64>) -> DMatrix<f64> {
        DMatrix::from_fn(
            self.ks.len(),
            2,
            |i, j| if j == 0 { self.ks[i] } else { 0.0 },
        )
    }
    fn ineq_jacobian_c(&self, _: &DVector<f64>, _: &DVector<f64>) -> DMatrix<f64> {
        DMatrix::zeros(self.ks.len(), 1)
    }
}

fn box_point(c: f64, ks: &[f64]) -> KktPoint {
    let lambda = if ks.len() == 1 {
        vec![2.0 * (c - 1.0) / ks[0]]
    } else {
        // Any split of the force between dependent constraints satisfies stationarity.
        ks.iter().map(|k| (c - 1.0) / k).collect()
    };
    KktPoint {
        theta: DVector::from_column_slice(&[1.0, 0.0]),
        lambda: DVector::from_vec(lambda),
        mu: DVector::zeros(0),
    }
}

#[test]
fn active_inequality_sensitivity_is_analytic() {
    let p = Box1 {
        ks: vec![1.0],
        curvature: 1.0,
    };
    let c = DVector::from_element(1, 2.0);
    let s = sensitivity(&p, &box_point(2.0, &[1.0]), &c).unwrap();
    assert_relative_eq!(s.theta[(0, 0)], 0.0, epsilon = 1e-12);
    assert_relative_eq!(s.theta[(1, 0)], 0.0, epsilon = 1e-12);
    assert_relative_eq!(s.lambda[(0, 0)], 2.0, epsilon = 1e-12);
    // Inactive (c < 1): the unconstrained optimum t0 = c moves one to one.
    let point = KktPoint {
        theta: DVector::from_column_slice(&[0.5, 0.0]),
        lambda: DVector::from_element(1, 0.0),
        mu: DVector::zeros(0),
    };
    let s = sensitivity(&p, &point, &DVector::from_element(1, 0.5)).unwrap();
    assert_relative_eq!(s.theta[(0, 0)], 1.0, epsilon = 1e-12);
    assert_relative_eq!(s.lambda[(0, 0)], 0.0, epsilon = 1e-12);
}

#[test]
fn licq_failure_is_reported_with_the_rank() {
    let p = Box1 {
        ks: vec![1.0, 2.0],
        curvature: 1.0,
    };
    let err = sensitivity(
        &p,
        &box_point(2.0, &[1.0, 2.0]),
        &DVector::from_element(1, 2.0),
    )
    .unwrap_err();
    assert!(
        matches!(
            err,
            SensitivityError::Licq {
                active: 2,
                rank: 1,
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn second_order_failure_is_reported() {
    // No curvature in t1, which the active constraint leaves free.
    let p = Box1 {
        ks: vec![1.0],
        curvature: 0.0,
    };
    let err = sensitivity(&p, &box_point(2.0, &[1.0]), &DVector::from_element(1, 2.0)).unwrap_err();
    assert!(matches!(err, SensitivityError::SecondOrder { .. }), "{err}");
    // A degenerate active constraint (zero multiplier at c = 1) is refused too.
    let p = Box1 {
        ks: vec![1.0],
        curvature: 1.0,
    };
    let err = sensitivity(&p, &box_point(1.0, &[1.0]), &DVector::from_element(1, 1.0)).unwrap_err();
    assert!(
        matches!(err, SensitivityError::Complementarity { .. }),
        "{err}"
    );
}

#[test]
fn quartic_derivatives_match_finite_differences() {
    for &(t, c) in &[(-1.2, 1.0), (0.1, 0.8), (0.75, 0.62)] {
        let (g, h, x) = Quartic::derivatives(t, c);
        let e = 1e-6;
        let fg = (Quartic::eval(t + e, c) - Quartic::eval(t - e, c)) / (2.0 * e);
        let fh = (Quartic::derivatives(t + e, c).0 - Quartic::derivatives(t - e, c).0) / (2.0 * e);
        let fx = (Quartic::derivatives(t, c + e).0 - Quartic::derivatives(t, c - e).0) / (2.0 * e);
        assert_relative_eq!(g, fg, max_relative = 1e-5, epsilon = 1e-6);
        assert_relative_eq!(h, fh, max_relative = 1e-5, epsilon = 1e-6);
        assert_relative_eq!(x, fx, max_relative = 1e-5, epsilon = 1e-6);
    }
}

#[test]
fn quartic_sensitivity_trace_follows_the_closed_form_to_one_half() {
    let contexts: Vec<f64> = (0..=50).map(|i| 1.0 - f64::from(i) * 0.01).collect();
    let trace = trace_quartic(&contexts, 0.0, true, &Default::default());
    assert!(trace.failure.is_none(), "{:?}", trace.failure);
    assert_eq!(trace.steps.len(), contexts.len());
    for &(c, _, theta) in &trace.steps {
        assert_relative_eq!(theta, Quartic::optimum(c), epsilon = 1e-9);
        // (3.2) at the optimum equals the derivative of the closed form.
        let s = sensitivity(
            &Quartic,
            &KktPoint::unconstrained(DVector::from_element(1, theta)),
            &DVector::from_element(1, c),
        )
        .unwrap();
        assert_relative_eq!(
            s.theta[(0, 0)],
            Quartic::optimum_slope(c),
            max_relative = 1e-9
        );
    }
}

#[test]
fn quartic_naive_trace_fails_at_0_61() {
    let contexts: Vec<f64> = (0..=50).map(|i| 1.0 - f64::from(i) * 0.01).collect();
    let trace = trace_quartic(&contexts, 0.0, false, &Default::default());
    let (c, start, err) = trace.failure.expect("naive warm start fails");
    assert_relative_eq!(c, 0.61, epsilon = 1e-12);
    assert_relative_eq!(start, Quartic::optimum(0.62), epsilon = 1e-9);
    assert!(
        matches!(err, SensitivityError::MinimizationFailed { gradient_norm, .. } if gradient_norm == 0.0)
    );
}

fn context(s0: [f64; 2], g: [f64; 2]) -> DVector<f64> {
    DVector::from_column_slice(&[s0[0], s0[1], g[0], g[1]])
}

#[test]
fn lqr_solution_satisfies_dynamics_and_rollout() {
    let lqr = Lqr::thesis_like();
    let c = context([-4.0, 3.0], [-1.0, 0.0]);
    let sol = lqr.solve(&c).unwrap();
    let h = ParametricProgram::eq(&lqr, &sol.point.theta, &c);
    assert!(h.norm() < 1e-9);
    let states = lqr.rollout(
        &Vector2::new(-4.0, 3.0),
        sol.actions(lqr.horizon).as_slice(),
    );
    let end = states.last().unwrap();
    assert!(
        (end - Vector2::new(-1.0, 0.0)).norm() < 0.2,
        "ends at {end}"
    );
}

#[test]
fn lqr_sensitivities_match_finite_differences_and_are_exact() {
    let lqr = Lqr::thesis_like();
    let c0 = context([-4.0, 3.0], [0.0, 0.0]);
    let sol = lqr.solve(&c0).unwrap();
    let sens = lqr.sensitivity(&sol).unwrap();
    let n = lqr.horizon;
    for j in 0..4 {
        let e = 1e-4;
        let mut cp = c0.clone();
        cp[j] += e;
        let mut cm = c0.clone();
        cm[j] -= e;
        let fd =
            (lqr.solve(&cp).unwrap().actions(n) - lqr.solve(&cm).unwrap().actions(n)) / (2.0 * e);
        let an = sens.theta.view((0, j), (n, 1)).into_owned();
        assert!(
            (&fd - &an).norm() <= 1e-6 * (1.0 + an.norm()),
            "column {j}: {}",
            (fd - an).norm()
        );
    }
    // Linear-quadratic: the first-order prediction is exact for a far-away context.
    let c1 = context([1.0, -2.0], [3.0, 1.0]);
    let predicted = sol.point.theta.clone() + &sens.theta * (&c1 - &c0);
    let exact = lqr.solve(&c1).unwrap().point.theta;
    assert!((predicted - exact).norm() < 1e-8);
}

#[test]
fn mpc_beats_the_open_loop_plan_under_noise() {
    let lqr = Lqr::thesis_like();
    let goal = Vector2::new(-1.0, 0.0);
    let mut mpc_better = 0;
    for seed in 0..10 {
        let run = simulate_mpc(
            &lqr,
            &Vector2::new(-4.0, 3.0),
            &goal,
            0.05,
            lqr.horizon,
            seed,
        )
        .unwrap();
        let err = |s: &[Vector2<f64>]| (s.last().unwrap() - goal).norm();
        if err(&run.mpc) < err(&run.open_loop) {
            mpc_better += 1;
        }
    }
    assert!(mpc_better >= 9, "MPC better in {mpc_better} of 10 runs");
    // Without noise the first step is the plan's; the receding horizon then re-plans a full
    // horizon from each state, so later steps differ from the shrinking open-loop plan.
    let run = simulate_mpc(&lqr, &Vector2::new(-4.0, 3.0), &goal, 0.0, lqr.horizon, 0).unwrap();
    assert!((run.mpc[1] - run.open_loop[1]).norm() < 1e-12);
    assert!((run.mpc.last().unwrap() - goal).norm() < 0.2);
}
