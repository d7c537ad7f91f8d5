//! The 1-D quartic of thesis section 3.1 and its traced optimum (fig. 3.2).

use nalgebra::{DMatrix, DVector};

use super::{
    KktPoint, MinimizeOptions, ParametricProgram, SensitivityError, minimize, sensitivity,
};

/// The parametric objective of thesis section 3.1:
///
/// `f(theta, c) = -(theta - w^3)^4 / 10^(-4w) + 2 (theta - w^3)^2 / 10^(-2w)` if
/// `|theta - w^3| <= 10^(-w)`, and 1 otherwise, with `w = 4 - 5c`, `c` in `[0.5, 1]`.
///
/// With `z = (theta - w^3) 10^w` the well is `2 z^2 - z^4` on `|z| <= 1`, so the minimum
/// is `theta*(c) = w^3 = (4 - 5c)^3` ([`Quartic::optimum`]) with value 0, and the well
/// narrows from half-width 10 at `c = 1` to `10^(-1.5)` at `c = 0.5`.
#[derive(Debug, Clone, Copy, Default)]
pub struct Quartic;

impl Quartic {
    /// The closed-form optimum `theta*(c) = (4 - 5c)^3`.
    pub fn optimum(c: f64) -> f64 {
        (4.0 - 5.0 * c).powi(3)
    }

    /// Its derivative `d theta* / dc = -15 (4 - 5c)^2`.
    pub fn optimum_slope(c: f64) -> f64 {
        -15.0 * (4.0 - 5.0 * c).powi(2)
    }

    fn z(theta: f64, c: f64) -> (f64, f64) {
        let w = 4.0 - 5.0 * c;
        ((theta - w.powi(3)) * 10f64.powf(w), w)
    }

    /// `f(theta, c)`.
    pub fn eval(theta: f64, c: f64) -> f64 {
        let (z, _) = Self::z(theta, c);
        if z.abs() <= 1.0 {
            2.0 * z * z - z.powi(4)
        } else {
            1.0
        }
    }

    /// `(df/dtheta, d2f/dtheta2, d2f/dtheta dc)`.
    pub fn derivatives(theta: f64, c: f64) -> (f64, f64, f64) {
        let (z, w) = Self::z(theta, c);
        if z.abs() > 1.0 {
            return (0.0, 0.0, 0.0);
        }
        let s = 10f64.powf(w);
        let ln10 = std::f64::consts::LN_10;
        let dw = -5.0;
        let dz_dc = dw * (-3.0 * w * w * s + z * ln10);
        let grad = (4.0 * z - 4.0 * z.powi(3)) * s;
        let hess = (4.0 - 12.0 * z * z) * s * s;
        let cross = (4.0 - 12.0 * z * z) * s * dz_dc + (4.0 * z - 4.0 * z.powi(3)) * s * ln10 * dw;
        (grad, hess, cross)
    }
}

impl ParametricProgram for Quartic {
    fn n_theta(&self) -> usize {
        1
    }
    fn n_c(&self) -> usize {
        1
    }
    fn objective(&self, theta: &DVector<f64>, c: &DVector<f64>) -> f64 {
        Self::eval(theta[0], c[0])
    }
    fn objective_gradient(&self, theta: &DVector<f64>, c: &DVector<f64>) -> DVector<f64> {
        DVector::from_element(1, Self::derivatives(theta[0], c[0]).0)
    }
    fn lagrangian_hessian(
        &self,
        theta: &DVector<f64>,
        _lambda: &DVector<f64>,
        _mu: &DVector<f64>,
        c: &DVector<f64>,
    ) -> DMatrix<f64> {
        DMatrix::from_element(1, 1, Self::derivatives(theta[0], c[0]).1)
    }
    fn lagrangian_cross(
        &self,
        theta: &DVector<f64>,
        _lambda: &DVector<f64>,
        _mu: &DVector<f64>,
        c: &DVector<f64>,
    ) -> DMatrix<f64> {
        DMatrix::from_element(1, 1, Self::derivatives(theta[0], c[0]).2)
    }
}

/// The points a context trace visited.
#[derive(Debug, Clone, PartialEq)]
pub struct ContextTrace {
    /// `(c, theta_pred, theta*)` per solved context, starting with the first.
    pub steps: Vec<(f64, f64, f64)>,
    /// The context at which the corrector failed, its starting point and why.
    pub failure: Option<(f64, f64, SensitivityError)>,
}

/// Traces the optimum of the quartic over `contexts`: the first is solved from
/// `theta0`, every further one from a prediction, which is the previous optimum (naive,
/// `use_sensitivity = false`) or its first-order extrapolation
/// `theta* + grad_c theta* dc` with the sensitivity (3.2). Stops at the first failure.
pub fn trace_quartic(
    contexts: &[f64],
    theta0: f64,
    use_sensitivity: bool,
    options: &MinimizeOptions,
) -> ContextTrace {
    let mut steps = Vec::new();
    let mut previous: Option<(f64, f64)> = None;
    for &c in contexts {
        let cv = DVector::from_element(1, c);
        let prediction = match previous {
            None => Ok(theta0),
            Some((c_prev, theta_prev)) if use_sensitivity => sensitivity(
                &Quartic,
                &KktPoint::unconstrained(DVector::from_element(1, theta_prev)),
                &DVector::from_element(1, c_prev),
            )
            .map(|s| theta_prev + s.theta[(0, 0)] * (c - c_prev)),
            Some((_, theta_prev)) => Ok(theta_prev),
        };
        let start = match prediction {
            Ok(p) => p,
            Err(e) => {
                return ContextTrace {
                    steps,
                    failure: Some((c, previous.map_or(theta0, |p| p.1), e)),
                };
            }
        };
        let result = minimize(
            |t| Quartic::eval(t[0], c),
            |t| DVector::from_element(1, Quartic::derivatives(t[0], c).0),
            |t| DMatrix::from_element(1, 1, Quartic::derivatives(t[0], c).1),
            &DVector::from_element(1, start),
            &cv,
            options,
        );
        match result {
            Ok(out) => {
                steps.push((c, start, out.theta[0]));
                previous = Some((c, out.theta[0]));
            }
            Err(e) => {
                return ContextTrace {
                    steps,
                    failure: Some((c, start, e)),
                };
            }
        }
    }
    ContextTrace {
        steps,
        failure: None,
    }
}
