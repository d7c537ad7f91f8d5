//! Checks the Newton method (2.1), the tangent (2.3 to 2.5) and Algorithm 1 against functions
//! with known roots and against the predator-prey equilibria (2.6) at lambda = 0.

use approx::assert_relative_eq;
use nalgebra::{DMatrix, DVector};
use sprl_analysis::continuation::*;

/// A circle `x0^2 + x1^2 - 4 = 0` as a 1-equation homotopy in `u = [x0 lambda]`.
struct Circle;
impl Homotopy for Circle {
    fn dim(&self) -> usize {
        1
    }
    fn value(&self, u: &DVector<f64>) -> DVector<f64> {
        DVector::from_element(1, u[0] * u[0] + u[1] * u[1] - 4.0)
    }
    fn jacobian(&self, u: &DVector<f64>) -> DMatrix<f64> {
        DMatrix::from_row_slice(1, 2, &[2.0 * u[0], 2.0 * u[1]])
    }
}

#[test]
fn newton_finds_known_roots_quadratically() {
    // x^3 - 2x - 5 has the real root 2.0945514815423265 (Wallis' example).
    let f = |x: &DVector<f64>| DVector::from_element(1, x[0].powi(3) - 2.0 * x[0] - 5.0);
    let j = |x: &DVector<f64>| DMatrix::from_element(1, 1, 3.0 * x[0] * x[0] - 2.0);
    let out = newton(
        f,
        j,
        &DVector::from_element(1, 2.0),
        &NewtonOptions::default(),
    )
    .unwrap();
    assert_relative_eq!(out.x[0], 2.094_551_481_542_326_5, epsilon = 1e-12);
    assert!(out.iterations <= 6, "{} iterations", out.iterations);

    // A 2-d system with the root (1, 2): x0 + x1 = 3, x0 x1 = 2 (other root (2, 1)).
    let f = |x: &DVector<f64>| DVector::from_column_slice(&[x[0] + x[1] - 3.0, x[0] * x[1] - 2.0]);
    let j = |x: &DVector<f64>| DMatrix::from_row_slice(2, 2, &[1.0, 1.0, x[1], x[0]]);
    let out = newton(
        f,
        j,
        &DVector::from_column_slice(&[0.5, 2.5]),
        &Default::default(),
    )
    .unwrap();
    assert_relative_eq!(out.x[0], 1.0, epsilon = 1e-10);
    assert_relative_eq!(out.x[1], 2.0, epsilon = 1e-10);
}

#[test]
fn underdetermined_newton_lands_on_the_curve_by_the_minimum_norm_step() {
    // One equation, two unknowns: the pseudo-inverse step is along the gradient, so from
    // (3, 0) Newton stays on the x0 axis and converges to (2, 0).
    let h = Circle;
    let out = newton(
        |u| h.value(u),
        |u| h.jacobian(u),
        &DVector::from_column_slice(&[3.0, 0.0]),
        &Default::default(),
    )
    .unwrap();
    assert_relative_eq!(out.x[0], 2.0, epsilon = 1e-10);
    assert_relative_eq!(out.x[1], 0.0, epsilon = 1e-12);
}

#[test]
fn newton_reports_a_singular_jacobian_with_its_numbers() {
    let h = ThesisHomotopy;
    // Far from the bump of h = H(., 0) the gradient is exactly zero.
    let err =
        newton_in_x(&h, &DVector::from_element(1, 1.0), 0.0, &Default::default()).unwrap_err();
    match err {
        ContinuationError::SingularJacobian {
            iteration,
            point,
            singular_values,
        } => {
            assert_eq!(iteration, 0);
            assert_eq!(point, vec![1.0]);
            assert_eq!(singular_values, vec![0.0]);
        }
        other => panic!("expected a singular Jacobian, got {other}"),
    }
}

#[test]
fn tangent_is_orthogonal_unit_and_positively_oriented() {
    let h = Circle;
    for angle in [0.3f64, 1.2, 2.5, -2.0] {
        let u = DVector::from_column_slice(&[2.0 * angle.cos(), 2.0 * angle.sin()]);
        let jac = h.jacobian(&u);
        let t = tangent(&jac).unwrap();
        assert_relative_eq!((&jac * &t)[0], 0.0, epsilon = 1e-12); // (2.3)
        assert_relative_eq!(t.norm(), 1.0, epsilon = 1e-12); // (2.4)
        assert!(orientation_determinant(&jac, &t) > 0.0); // (2.5)
        // det [2x0 2x1; t0 t1] = 2 (x0 t1 - x1 t0) > 0 picks t = (-x1, x0) / 2.
        assert_relative_eq!(t[0], -u[1] / 2.0, epsilon = 1e-12);
        assert_relative_eq!(t[1], u[0] / 2.0, epsilon = 1e-12);
    }
    // And in three dimensions, for the predator-prey Jacobian at a regular point.
    let u = DVector::from_column_slice(&[0.9, 0.0, 0.2]);
    let jac = PredatorPrey.jacobian(&u);
    let t = tangent(&jac).unwrap();
    assert!((&jac * &t).norm() < 1e-12);
    assert_relative_eq!(t.norm(), 1.0, epsilon = 1e-12);
    assert!(orientation_determinant(&jac, &t) > 0.0);
}

#[test]
fn thesis_homotopy_jacobian_matches_finite_differences() {
    for &(x, l) in &[(-1.3, 1.0), (0.2, 0.8), (1.5001, 0.5)] {
        let (dx, dl) = ThesisHomotopy::gradient(x, l);
        let e = 1e-7;
        let fx = (ThesisHomotopy::eval(x + e, l) - ThesisHomotopy::eval(x - e, l)) / (2.0 * e);
        let fl = (ThesisHomotopy::eval(x, l + e) - ThesisHomotopy::eval(x, l - e)) / (2.0 * e);
        assert_relative_eq!(dx, fx, max_relative = 1e-5, epsilon = 1e-6);
        assert_relative_eq!(dl, fl, max_relative = 1e-5, epsilon = 1e-6);
    }
}

#[test]
fn algorithm_1_reaches_the_root_of_h_that_plain_newton_misses() {
    let h = ThesisHomotopy;
    let options = TraceOptions {
        step: 0.1,
        eps_p: 2e-3,
        ..Default::default()
    };
    let [left, right] = ThesisHomotopy::roots(1.0);
    let trace = trace(&h, &DVector::from_element(1, left), &options).unwrap();
    let TraceEnd::Root { x, beta } = trace.end else {
        panic!("trace ended with {:?}", trace.end)
    };
    assert!((0.0..=1.0).contains(&beta));
    let [target, _] = ThesisHomotopy::roots(0.0);
    // The interpolated point lies well inside the 2e-4 wide bump, near the left root.
    assert!((x[0] - target).abs() < 1e-6, "{} vs {target}", x[0]);
    // Every corrected point is on the curve, and lambda decreases monotonically.
    for pair in trace.corrected.windows(2) {
        assert!(pair[1][1] < pair[0][1]);
    }
    for u in &trace.corrected {
        assert!(h.value(u).norm() <= options.newton.tolerance);
    }
    // Plain Newton from the traced point converges; from 3.9 (or 4.001) it cannot start.
    let polished = newton_in_x(&h, &x, 0.0, &Default::default()).unwrap();
    assert_relative_eq!(polished.x[0], target, epsilon = 1e-12);
    assert!(newton_in_x(&h, &DVector::from_element(1, 3.9), 0.0, &Default::default()).is_err());
    assert!(
        newton_in_x(
            &h,
            &DVector::from_element(1, 4.001),
            0.0,
            &Default::default()
        )
        .is_err()
    );
    // The right root is traced too.
    let trace =
        sprl_analysis::continuation::trace(&h, &DVector::from_element(1, right), &options).unwrap();
    let TraceEnd::Root { x, .. } = trace.end else {
        panic!("trace ended with {:?}", trace.end)
    };
    assert!((x[0] - ThesisHomotopy::roots(0.0)[1]).abs() < 1e-6);
}

#[test]
fn naive_scheme_loses_the_root_where_the_bump_outruns_it() {
    let lambdas: Vec<f64> = (0..=100).map(|i| 1.0 - f64::from(i) * 0.01).collect();
    let left = ThesisHomotopy::roots(1.0)[0];
    let naive = naive_continuation(
        &ThesisHomotopy,
        &DVector::from_element(1, left),
        &lambdas,
        &Default::default(),
    );
    let (lambda, err) = naive.failure.expect("the naive scheme fails");
    // The centre moves by 0.05 per step while the bump is 10^(5 lambda - 4) wide: the root
    // falls off the bump once that width is about 0.05, i.e. near lambda = 0.54.
    assert!((0.45..0.65).contains(&lambda), "failed at {lambda}");
    assert!(matches!(err, ContinuationError::SingularJacobian { .. }));
}

#[test]
fn predator_prey_equilibria_at_lambda_zero_are_the_analytic_ones() {
    for root in PredatorPrey::roots_at_zero() {
        let u = DVector::from_column_slice(&[root[0], root[1], 0.0]);
        assert!(PredatorPrey.value(&u).norm() < 1e-15, "{root:?}");
        // Newton from a perturbed guess returns to the same analytic root.
        let guess = DVector::from_column_slice(&[root[0] + 0.05, root[1] - 0.05]);
        let out = newton_in_x(&PredatorPrey, &guess, 0.0, &Default::default()).unwrap();
        assert_relative_eq!(out.x[0], root[0], epsilon = 1e-9);
        assert_relative_eq!(out.x[1], root[1], epsilon = 1e-9);
    }
}

#[test]
fn predator_prey_branch_from_one_zero_crosses_the_others_where_the_analysis_says() {
    // Traced in the reversed parameter (Algorithm 1 goes from 1 to 0): model lambda = 1 - l.
    let h = ReversedParameter(PredatorPrey);
    let options = TraceOptions {
        step: 0.05,
        eps_p: 0.05,
        x_bounds: Some((vec![-1.5, -3.0], vec![1.5, 3.0])),
        ..Default::default()
    };
    let t = trace(&h, &DVector::from_column_slice(&[1.0, 0.0]), &options).unwrap();
    let found: Vec<f64> = t
        .bifurcations
        .iter()
        .map(|b| 1.0 - b.estimate()[2])
        .collect();
    assert_eq!(found.len(), 2, "{found:?}");
    let expected = [
        PredatorPrey::crossing_with_third_branch(),
        PredatorPrey::crossing_with_trivial_branch(),
    ];
    for (f, e) in found.iter().zip(expected) {
        assert!(
            (f - e).abs() < 0.03,
            "crossing at model lambda {f}, expected {e}"
        );
    }
    // In the thesis' parameter (1 - model lambda) these are the reported 0.18 and 0.4.
    assert!((1.0 - expected[0] - 0.18).abs() < 0.01 && (1.0 - expected[1] - 0.4).abs() < 1e-12);
    // Every corrected point solves (2.6).
    for u in &t.corrected {
        assert!(h.value(u).norm() <= 1e-10);
    }
}
