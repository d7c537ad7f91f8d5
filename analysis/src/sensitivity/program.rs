//! The parametric optimisation problem (3.1).

use nalgebra::{DMatrix, DVector};

/// A parametric program (3.1): `min_theta f(theta, c)` s.t. `g(theta, c) <= 0`,
/// `h(theta, c) = 0`, with the derivatives the sensitivity (3.2) needs. Gradients of the
/// constraints are returned as Jacobians, one row per constraint.
pub trait ParametricProgram {
    /// `n_theta`.
    fn n_theta(&self) -> usize;
    /// `n_c`.
    fn n_c(&self) -> usize;
    /// `n_g`, the number of inequalities.
    fn n_ineq(&self) -> usize {
        0
    }
    /// `n_h`, the number of equalities.
    fn n_eq(&self) -> usize {
        0
    }
    /// `f(theta, c)`.
    fn objective(&self, theta: &DVector<f64>, c: &DVector<f64>) -> f64;
    /// `grad_theta f(theta, c)`.
    fn objective_gradient(&self, theta: &DVector<f64>, c: &DVector<f64>) -> DVector<f64>;
    /// `grad^2_theta_theta L(theta, lambda, mu, c)` (`n_theta x n_theta`).
    fn lagrangian_hessian(
        &self,
        theta: &DVector<f64>,
        lambda: &DVector<f64>,
        mu: &DVector<f64>,
        c: &DVector<f64>,
    ) -> DMatrix<f64>;
    /// `grad^2_theta_c L(theta, lambda, mu, c)` (`n_theta x n_c`).
    fn lagrangian_cross(
        &self,
        theta: &DVector<f64>,
        lambda: &DVector<f64>,
        mu: &DVector<f64>,
        c: &DVector<f64>,
    ) -> DMatrix<f64>;
    /// `g(theta, c)`.
    fn ineq(&self, _theta: &DVector<f64>, _c: &DVector<f64>) -> DVector<f64> {
        DVector::zeros(0)
    }
    /// `d g / d theta` (`n_g x n_theta`).
    fn ineq_jacobian(&self, _theta: &DVector<f64>, _c: &DVector<f64>) -> DMatrix<f64> {
        DMatrix::zeros(0, self.n_theta())
    }
    /// `d g / d c` (`n_g x n_c`).
    fn ineq_jacobian_c(&self, _theta: &DVector<f64>, _c: &DVector<f64>) -> DMatrix<f64> {
        DMatrix::zeros(0, self.n_c())
    }
    /// `h(theta, c)`.
    fn eq(&self, _theta: &DVector<f64>, _c: &DVector<f64>) -> DVector<f64> {
        DVector::zeros(0)
    }
    /// `d h / d theta` (`n_h x n_theta`).
    fn eq_jacobian(&self, _theta: &DVector<f64>, _c: &DVector<f64>) -> DMatrix<f64> {
        DMatrix::zeros(0, self.n_theta())
    }
    /// `d h / d c` (`n_h x n_c`).
    fn eq_jacobian_c(&self, _theta: &DVector<f64>, _c: &DVector<f64>) -> DMatrix<f64> {
        DMatrix::zeros(0, self.n_c())
    }
}
