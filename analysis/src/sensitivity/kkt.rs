//! The sensitivity (3.2) of a KKT point of (3.1).

use nalgebra::{DMatrix, DVector};

use super::{ParametricProgram, SensitivityError};

/// A candidate solution `(theta, lambda, mu)` of (3.1) for a parameter `c`.
#[derive(Debug, Clone, PartialEq)]
pub struct KktPoint {
    /// The optimisation variables.
    pub theta: DVector<f64>,
    /// The inequality multipliers (`n_g`).
    pub lambda: DVector<f64>,
    /// The equality multipliers (`n_h`).
    pub mu: DVector<f64>,
}

impl KktPoint {
    /// A point of an unconstrained program.
    pub fn unconstrained(theta: DVector<f64>) -> Self {
        Self {
            theta,
            lambda: DVector::zeros(0),
            mu: DVector::zeros(0),
        }
    }
}

/// The derivatives of the solution tuple with respect to the parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct Sensitivity {
    /// `grad_c theta*(c)` (`n_theta x n_c`).
    pub theta: DMatrix<f64>,
    /// `grad_c lambda*(c)` (`n_g x n_c`).
    pub lambda: DMatrix<f64>,
    /// `grad_c mu*(c)` (`n_h x n_c`).
    pub mu: DMatrix<f64>,
}

/// Tolerances of [`sensitivity`].
const ACTIVE_TOL: f64 = 1e-9;
const RANK_TOL: f64 = 1e-10;
const CURVATURE_TOL: f64 = 1e-10;
const STATIONARITY_TOL: f64 = 1e-6;

/// The sensitivity (3.2) of the solution of (3.1) at a KKT point, after checking LICQ,
/// strict complementarity and the strict second-order conditions of appendix A.1:
///
/// `M [grad_c theta; grad_c lambda; grad_c mu] = -N` with
/// `M = [Hess_L, Dg^T, Dh^T; diag(lambda) Dg, diag(g), 0; Dh, 0, 0]` and
/// `N = [grad^2_theta_c L; diag(lambda) D_c g; D_c h]` (Fiacco 1976, Theorem 3.2.2). The
/// thesis prints (3.2) without the minus sign; the finite-difference tests fix it.
pub fn sensitivity<P: ParametricProgram + ?Sized>(
    program: &P,
    point: &KktPoint,
    c: &DVector<f64>,
) -> Result<Sensitivity, SensitivityError> {
    let (nt, nc, ng, nh) = (
        program.n_theta(),
        program.n_c(),
        program.n_ineq(),
        program.n_eq(),
    );
    let theta = &point.theta;
    let g = program.ineq(theta, c);
    let dg = program.ineq_jacobian(theta, c);
    let dh = program.eq_jacobian(theta, c);
    // Strict complementarity and the active set.
    let mut active = Vec::new();
    for i in 0..ng {
        let (value, multiplier) = (g[i], point.lambda[i]);
        let is_active = value >= -ACTIVE_TOL;
        if multiplier < 0.0
            || (is_active && multiplier <= ACTIVE_TOL)
            || (!is_active && multiplier > ACTIVE_TOL)
        {
            return Err(SensitivityError::Complementarity {
                index: i,
                multiplier,
                value,
            });
        }
        if is_active {
            active.push(i);
        }
    }
    // Stationarity of the Lagrangian.
    let grad_l = program.objective_gradient(theta, c)
        + dg.transpose() * &point.lambda
        + dh.transpose() * &point.mu;
    if grad_l.norm() > STATIONARITY_TOL * (1.0 + program.objective_gradient(theta, c).norm()) {
        return Err(SensitivityError::NotStationary {
            gradient_norm: grad_l.norm(),
        });
    }
    // LICQ: the gradients of the equalities and active inequalities are independent.
    let n_act = nh + active.len();
    let mut tc = DMatrix::zeros(n_act, nt);
    tc.rows_mut(0, nh).copy_from(&dh);
    for (k, &i) in active.iter().enumerate() {
        tc.row_mut(nh + k).copy_from(&dg.row(i));
    }
    let hess = program.lagrangian_hessian(theta, &point.lambda, &point.mu, c);
    let kernel = if n_act > 0 {
        let svd = tc.clone().svd(false, true);
        let scale = svd.singular_values.max().max(1.0);
        let rank = svd
            .singular_values
            .iter()
            .filter(|&&s| s > RANK_TOL * scale)
            .count();
        if rank < n_act {
            return Err(SensitivityError::Licq {
                active: n_act,
                rank,
                singular_values: svd.singular_values.as_slice().to_vec(),
            });
        }
        // The kernel of T_C: the orthogonal complement of its row space.
        let full = {
            let mut m = DMatrix::zeros(nt, nt);
            m.view_mut((0, 0), (n_act, nt)).copy_from(&tc);
            m.svd(false, true)
        };
        let v_t = full.v_t.expect("v_t requested");
        // Singular values of the padded matrix are sorted descending; the last nt - n_act
        // right singular vectors span the kernel.
        v_t.rows(n_act, nt - n_act).transpose()
    } else {
        DMatrix::identity(nt, nt)
    };
    if kernel.ncols() > 0 {
        let reduced = kernel.transpose() * &hess * &kernel;
        let reduced = (&reduced + reduced.transpose()) * 0.5;
        let min_eigenvalue = reduced.symmetric_eigenvalues().min();
        let scale = hess.abs().max().max(1.0);
        if min_eigenvalue <= CURVATURE_TOL * scale {
            return Err(SensitivityError::SecondOrder { min_eigenvalue });
        }
    }
    // The KKT system of (3.2).
    let size = nt + ng + nh;
    let mut m = DMatrix::zeros(size, size);
    m.view_mut((0, 0), (nt, nt)).copy_from(&hess);
    m.view_mut((0, nt), (nt, ng)).copy_from(&dg.transpose());
    m.view_mut((0, nt + ng), (nt, nh))
        .copy_from(&dh.transpose());
    for i in 0..ng {
        for j in 0..nt {
            m[(nt + i, j)] = point.lambda[i] * dg[(i, j)];
        }
        m[(nt + i, nt + i)] = g[i];
    }
    m.view_mut((nt + ng, 0), (nh, nt)).copy_from(&dh);
    let mut rhs = DMatrix::zeros(size, nc);
    rhs.view_mut((0, 0), (nt, nc))
        .copy_from(&program.lagrangian_cross(theta, &point.lambda, &point.mu, c));
    let dgc = program.ineq_jacobian_c(theta, c);
    for i in 0..ng {
        for j in 0..nc {
            rhs[(nt + i, j)] = point.lambda[i] * dgc[(i, j)];
        }
    }
    rhs.view_mut((nt + ng, 0), (nh, nc))
        .copy_from(&program.eq_jacobian_c(theta, c));
    let solution = m
        .lu()
        .solve(&(-rhs))
        .ok_or(SensitivityError::SingularKkt { size })?;
    Ok(Sensitivity {
        theta: solution.rows(0, nt).into_owned(),
        lambda: solution.rows(nt, ng).into_owned(),
        mu: solution.rows(nt + ng, nh).into_owned(),
    })
}
