//! The duals' tests' check of a gradient and Hessian against central finite differences.

use approx::assert_relative_eq;
use nalgebra::DVector;

use crate::optim::Evaluation;

/// Checks `eval`'s gradient and Hessian at `x` against central differences of its value and
/// gradient (step `1e-6 max(1, |x_i|)`).
pub(super) fn finite_difference_check(
    eval: impl Fn(&DVector<f64>, bool) -> Evaluation,
    x: DVector<f64>,
) {
    let e = eval(&x, true);
    let h = e.hess.expect("hessian");
    for i in 0..x.len() {
        let step = 1e-6 * x[i].abs().max(1.0);
        let mut xp = x.clone();
        let mut xm = x.clone();
        xp[i] += step;
        xm[i] -= step;
        let (ep, em) = (eval(&xp, false), eval(&xm, false));
        let fd = (ep.value - em.value) / (2.0 * step);
        assert_relative_eq!(e.grad[i], fd, epsilon = 1e-6, max_relative = 1e-5);
        let fd_grad = (&ep.grad - &em.grad) / (2.0 * step);
        for j in 0..x.len() {
            assert_relative_eq!(h[(j, i)], fd_grad[j], epsilon = 1e-5, max_relative = 1e-4);
        }
    }
}
