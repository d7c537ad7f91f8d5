//! Homotopies `H(u)`, `u = [x lambda]` (2.2), and the thesis' example of section 2.

use nalgebra::{DMatrix, DVector};

/// A homotopy `H: R^(n+1) -> R^n` whose roots form curves (2.2); the last coordinate of
/// `u` is the homotopy parameter `lambda`.
pub trait Homotopy {
    /// The number `n` of equations (and of unknowns besides `lambda`).
    fn dim(&self) -> usize;
    /// `H(u)` in `R^n`.
    fn value(&self, u: &DVector<f64>) -> DVector<f64>;
    /// The Jacobian `H'(u)` in `R^(n x (n+1))`; its last column is `dH / dlambda`.
    fn jacobian(&self, u: &DVector<f64>) -> DMatrix<f64>;
}

/// The homotopy of thesis section 2 between `f = H(., 1)` and `h = H(., 0)`:
///
/// `H(x, lambda) = (x - c)^4 / 10^(-4c) - 2 (x - c)^2 / 10^(-2c) + 1/64` if `|x - c| <= 10^(-c)`,
/// and `-63/64` otherwise, with `c = 4 - 5 lambda`.
///
/// With `z = (x - c) 10^c` the bump is `z^4 - 2 z^2 + 1/64` on `|z| <= 1`; its roots are
/// `z = +-z_r`, `z_r = sqrt(1 - sqrt(63/64))` (see [`ThesisHomotopy::roots`]). Outside the
/// bump `H` is constant, so its gradient vanishes: at `lambda = 0` the bump is `2e-4` wide.
#[derive(Debug, Clone, Copy, Default)]
pub struct ThesisHomotopy;

impl ThesisHomotopy {
    /// `z_r`, the bump coordinate of both roots.
    pub fn root_offset() -> f64 {
        (1.0 - (63.0f64 / 64.0).sqrt()).sqrt()
    }

    /// The centre `c = 4 - 5 lambda` of the bump.
    pub fn centre(lambda: f64) -> f64 {
        4.0 - 5.0 * lambda
    }

    /// The two roots `c -+ z_r 10^(-c)` of `H(., lambda)`, left one first.
    pub fn roots(lambda: f64) -> [f64; 2] {
        let c = Self::centre(lambda);
        let half = Self::root_offset() * 10f64.powf(-c);
        [c - half, c + half]
    }

    /// `H(x, lambda)` for scalars.
    pub fn eval(x: f64, lambda: f64) -> f64 {
        let c = Self::centre(lambda);
        let z = (x - c) * 10f64.powf(c);
        if z.abs() <= 1.0 {
            z.powi(4) - 2.0 * z * z + 1.0 / 64.0
        } else {
            -63.0 / 64.0
        }
    }

    /// `(dH/dx, dH/dlambda)` for scalars.
    pub fn gradient(x: f64, lambda: f64) -> (f64, f64) {
        let c = Self::centre(lambda);
        let scale = 10f64.powf(c);
        let z = (x - c) * scale;
        if z.abs() > 1.0 {
            return (0.0, 0.0);
        }
        let dg = 4.0 * z.powi(3) - 4.0 * z;
        // dz/dc = -10^c + (x - c) ln(10) 10^c, and dc/dlambda = -5.
        let dz_dc = -scale + z * std::f64::consts::LN_10;
        (dg * scale, dg * dz_dc * -5.0)
    }
}

impl Homotopy for ThesisHomotopy {
    fn dim(&self) -> usize {
        1
    }
    fn value(&self, u: &DVector<f64>) -> DVector<f64> {
        DVector::from_element(1, Self::eval(u[0], u[1]))
    }
    fn jacobian(&self, u: &DVector<f64>) -> DMatrix<f64> {
        let (dx, dl) = Self::gradient(u[0], u[1]);
        DMatrix::from_row_slice(1, 2, &[dx, dl])
    }
}

/// The homotopy `G(x, lambda) = H(x, 1 - lambda)`: runs the parameter of `H` backwards, so
/// that Algorithm 1, which always goes from `lambda = 1` to `lambda = 0`, can trace `H` from
/// its `lambda = 0` roots.
#[derive(Debug, Clone)]
pub struct ReversedParameter<H>(pub H);

impl<H: Homotopy> ReversedParameter<H> {
    fn flip(u: &DVector<f64>) -> DVector<f64> {
        let mut v = u.clone();
        let last = v.len() - 1;
        v[last] = 1.0 - v[last];
        v
    }
}

impl<H: Homotopy> Homotopy for ReversedParameter<H> {
    fn dim(&self) -> usize {
        self.0.dim()
    }
    fn value(&self, u: &DVector<f64>) -> DVector<f64> {
        self.0.value(&Self::flip(u))
    }
    fn jacobian(&self, u: &DVector<f64>) -> DMatrix<f64> {
        let mut j = self.0.jacobian(&Self::flip(u));
        let last = j.ncols() - 1;
        j.column_mut(last).neg_mut();
        j
    }
}
