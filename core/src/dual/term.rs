//! The log-sum-exp terms the duals are sums of (module docs of [`super`]), evaluated with
//! their derivatives, and the Hessian of a sum of them.

use nalgebra::{DMatrix, DVector};

use super::kernels::{FeatureRows, centered_rows, gram_rows, tr_dot_many};

/// One log-sum-exp term of a dual, evaluated.
#[derive(Debug)]
pub(super) struct Term {
    pub(super) value: f64,
    pub(super) d_t: f64,
    /// The softmax weights `p`.
    pub(super) weights: DVector<f64>,
    /// The exponents `z_i` and their mean under `p`.
    z: Vec<f64>,
    z_bar: f64,
    /// Temperature `t` and sign `s` of the term.
    t: f64,
    s: f64,
}

impl Term {
    /// `d^2 T / dt^2 = Var_p(z) / t`.
    pub(super) fn temperature_curvature(&self) -> f64 {
        let p = self.weights.as_slice();
        p.iter()
            .zip(&self.z)
            .map(|(pi, zi)| pi * (zi - self.z_bar).powi(2))
            .sum::<f64>()
            / self.t
    }
}

/// `T(t, omega)` of the module docs with its derivative in `t`; `values` holds
/// `omega^T phi_i`. The log-sum-exp is shifted by its maximum (thesis 4.4).
pub(super) fn lse_term(b: &[f64], s: f64, values: &DVector<f64>, t: f64) -> Term {
    let n = b.len();
    let z: Vec<f64> = b
        .iter()
        .zip(values.iter())
        .map(|(bi, vi)| (bi + s * vi) / t)
        .collect();
    let z_max = z.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mut p: Vec<f64> = z.iter().map(|zi| (zi - z_max).exp()).collect();
    let sum_shifted: f64 = p.iter().sum();
    for v in &mut p {
        *v /= sum_shifted;
    }
    let lse = sum_shifted.ln() + z_max - (n as f64).ln();
    let z_bar: f64 = p.iter().zip(&z).map(|(pi, zi)| pi * zi).sum();
    Term {
        value: t * lse,
        d_t: lse - z_bar,
        weights: DVector::from_vec(p),
        z,
        z_bar,
        t,
        s,
    }
}

/// The Hessian of a sum of terms `T_j(t_j, omega)` (module docs) over
/// `(t_1, .., t_k, omega)`, each term with its own temperature and all sharing `omega`:
/// `(1/t_j) Cov_{p_j}(u)` per term with `u_i = (z_i, -s_j phi_i)`, `s_j = +-1`.
///
/// The `omega` block `sum_j (1/t_j) Cov_{p_j}(phi)` is computed as one Gram matrix:
/// `sum_i d_i (phi_i - c)(phi_i - c)^T - sum_j (1/t_j) (phi_bar_j - c)(phi_bar_j - c)^T` with
/// `d_i = sum_j p_ji / t_j` and `c` the `d`-weighted mean feature vector, so that the
/// correction terms are small; rows whose weight is negligible (below `1e-18` of the total)
/// are skipped.
pub(super) fn terms_hessian(
    terms: &[&Term],
    phi: &DMatrix<f64>,
    phi_rows: &FeatureRows,
) -> DMatrix<f64> {
    let (n, f, k) = (phi.nrows(), phi.ncols(), terms.len());
    let mut h = DMatrix::zeros(k + f, k + f);
    let mut d = vec![0.0; n];
    for term in terms {
        for (di, pi) in d.iter_mut().zip(term.weights.iter()) {
            *di += pi / term.t;
        }
    }
    let d_sum: f64 = d.iter().sum();
    let rows: Vec<usize> = (0..n).filter(|&i| d[i] > 1e-18 * d_sum).collect();
    // Cov_p(z, -s phi) = -s (sum_i p_i (z_i - z_bar) phi_i - phi_bar sum_i p_i (z_i - z_bar)).
    let pdz: Vec<Vec<f64>> = terms
        .iter()
        .map(|term| {
            term.weights
                .iter()
                .zip(&term.z)
                .map(|(pi, zi)| pi * (zi - term.z_bar))
                .collect()
        })
        .collect();
    // Phi^T of d, then of each term's p and p (z - z_bar), in one pass over Phi.
    let mut vectors: Vec<&[f64]> = vec![&d];
    for (term, pdz) in terms.iter().zip(&pdz) {
        vectors.push(term.weights.as_slice());
        vectors.push(pdz);
    }
    let mut products = tr_dot_many(phi, &vectors).into_iter();
    let c = products.next().expect("Phi^T d") / d_sum;
    let mut omega_block = {
        let u = centered_rows(phi_rows, &rows, &d, c.as_slice());
        gram_rows(&u, f, phi_rows.stride())
    };
    for (j, term) in terms.iter().enumerate() {
        h[(j, j)] = term.temperature_curvature();
        let phi_bar = products.next().expect("Phi^T p");
        let phi_pdz = products.next().expect("Phi^T p (z - z_bar)");
        let pdz_sum: f64 = pdz[j].iter().sum();
        for a in 0..f {
            let cov = phi_pdz[a] - phi_bar[a] * pdz_sum;
            let v = -term.s * cov / term.t;
            h[(j, k + a)] = v;
            h[(k + a, j)] = v;
        }
        let m = phi_bar - &c;
        omega_block.ger(-1.0 / term.t, &m, &m, 1.0);
    }
    h.view_mut((k, k), (f, f)).copy_from(&omega_block);
    h
}
