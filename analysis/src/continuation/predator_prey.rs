//! The predator-prey model (2.6) of thesis section 2.2.

use nalgebra::{DMatrix, DVector};

use super::Homotopy;

/// The equilibria of the predator-prey model (2.6) as roots of
///
/// `F(x, lambda) = [3 x0 (1 - x0) - x0 x1 - lambda (1 - exp(-5 x0)), -x1 + 3 x0 x1]`,
///
/// where `lambda` is the model's hunting pressure on species 0. At `lambda = 0` the roots
/// are `(0, 0)`, `(1, 0)` and `(1/3, 2)` ([`PredatorPrey::roots_at_zero`]).
#[derive(Debug, Clone, Copy, Default)]
pub struct PredatorPrey;

impl PredatorPrey {
    /// The three equilibria of (2.6) at `lambda = 0`, solved by hand: `x1 (3 x0 - 1) = 0`
    /// gives `x1 = 0` (then `3 x0 (1 - x0) = 0`) or `x0 = 1/3` (then `x1 = 3 (1 - x0) = 2`).
    pub fn roots_at_zero() -> [[f64; 2]; 3] {
        [[0.0, 0.0], [1.0, 0.0], [1.0 / 3.0, 2.0]]
    }

    /// The model parameter at which the branch `x1 = 0` through `(1, 0)` meets the branch
    /// `x0 = 1/3`: `lambda = (2/3) / (1 - exp(-5/3))`, about 0.822.
    pub fn crossing_with_third_branch() -> f64 {
        (2.0 / 3.0) / (1.0 - (-5.0f64 / 3.0).exp())
    }

    /// The model parameter at which the branch `x1 = 0` meets the trivial branch `(0, 0)`:
    /// the slope `3 x0` of the logistic term equals the slope `5 lambda x0` of the hunting
    /// term at `x0 = 0`, so `lambda = 3/5`.
    pub fn crossing_with_trivial_branch() -> f64 {
        0.6
    }
}

impl Homotopy for PredatorPrey {
    fn dim(&self) -> usize {
        2
    }

    /// (2.6) at `u = [x0 x1 lambda]`.
    fn value(&self, u: &DVector<f64>) -> DVector<f64> {
        let (x0, x1, l) = (u[0], u[1], u[2]);
        DVector::from_column_slice(&[
            3.0 * x0 * (1.0 - x0) - x0 * x1 - l * (1.0 - (-5.0 * x0).exp()),
            -x1 + 3.0 * x0 * x1,
        ])
    }

    /// The Jacobian of (2.6) with respect to `[x0 x1 lambda]`.
    fn jacobian(&self, u: &DVector<f64>) -> DMatrix<f64> {
        let (x0, x1, l) = (u[0], u[1], u[2]);
        let e = (-5.0 * x0).exp();
        DMatrix::from_row_slice(
            2,
            3,
            &[
                3.0 - 6.0 * x0 - x1 - 5.0 * l * e,
                -x0,
                -(1.0 - e),
                3.0 * x1,
                -1.0 + 3.0 * x0,
                0.0,
            ],
        )
    }
}
