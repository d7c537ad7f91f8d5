//! Multivariate Gaussian distributions: the context distributions `mu~_i`, `mu` of SPRL
//! (thesis 4.2) and the building block of the policy.

use nalgebra::{Cholesky, DMatrix, DVector, Dyn};
use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use crate::error::MathError;
use crate::tr_mul::nalgebra_dot;

/// `N(mean, covariance)` with its Cholesky factor kept for sampling and densities.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(try_from = "GaussianRepr", into = "GaussianRepr")]
pub struct Gaussian {
    mean: DVector<f64>,
    cov: DMatrix<f64>,
    chol: Cholesky<f64, Dyn>,
    log_det: f64,
}

/// The serialised form: plain vectors, covariance row by row.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct GaussianRepr {
    mean: Vec<f64>,
    covariance: Vec<Vec<f64>>,
}

impl TryFrom<GaussianRepr> for Gaussian {
    type Error = MathError;
    fn try_from(r: GaussianRepr) -> Result<Self, MathError> {
        let n = r.mean.len();
        if r.covariance.len() != n || r.covariance.iter().any(|row| row.len() != n) {
            return Err(MathError::Shape(format!(
                "covariance must be {n} x {n} for a mean of length {n}"
            )));
        }
        let cov = DMatrix::from_fn(n, n, |i, j| r.covariance[i][j]);
        Gaussian::new(DVector::from_vec(r.mean), cov)
    }
}

impl From<Gaussian> for GaussianRepr {
    fn from(g: Gaussian) -> Self {
        let n = g.dim();
        GaussianRepr {
            mean: g.mean.iter().copied().collect(),
            covariance: (0..n)
                .map(|i| (0..n).map(|j| g.cov[(i, j)]).collect())
                .collect(),
        }
    }
}

impl PartialEq for Gaussian {
    fn eq(&self, other: &Self) -> bool {
        self.mean == other.mean && self.cov == other.cov
    }
}

/// Cholesky factor of a symmetric matrix, or an error naming what was factorised.
pub(crate) fn cholesky(m: &DMatrix<f64>, what: &str) -> Result<Cholesky<f64, Dyn>, MathError> {
    if m.iter().any(|v| !v.is_finite()) {
        return Err(MathError::NotPositiveDefinite(format!(
            "{what} has non-finite entries"
        )));
    }
    let sym = (m + m.transpose()) * 0.5;
    Cholesky::new(sym).ok_or_else(|| {
        let min_diag = m.diagonal().min();
        MathError::NotPositiveDefinite(format!(
            "{what} ({}x{}, smallest diagonal entry {min_diag:e}) is not positive definite",
            m.nrows(),
            m.ncols()
        ))
    })
}

/// `log det` from a Cholesky factor.
pub(crate) fn log_det(chol: &Cholesky<f64, Dyn>) -> f64 {
    2.0 * chol
        .l_dirty()
        .diagonal()
        .iter()
        .map(|d| d.ln())
        .sum::<f64>()
}

/// `D_KL(N(m1, S1) || N(m2, S2)) = 1/2 (tr(S2^-1 S1) + (m2-m1)^T S2^-1 (m2-m1) - d + ln det S2 - ln det S1)`,
/// the closed form used by the KL bounds of (4.3), (4.12) and appendix A.6.
pub(crate) fn kl_parts(
    m1: &DVector<f64>,
    s1: &DMatrix<f64>,
    log_det1: f64,
    m2: &DVector<f64>,
    chol2: &Cholesky<f64, Dyn>,
    log_det2: f64,
) -> f64 {
    let d = m1.len() as f64;
    let trace = chol2.solve(s1).trace();
    let diff = m2 - m1;
    let maha = diff.dot(&chol2.solve(&diff));
    0.5 * (trace + maha - d + log_det2 - log_det1)
}

impl Gaussian {
    /// A Gaussian from its mean and covariance; the covariance is symmetrised and must be
    /// positive definite.
    pub fn new(mean: DVector<f64>, cov: DMatrix<f64>) -> Result<Self, MathError> {
        let n = mean.len();
        if cov.nrows() != n || cov.ncols() != n {
            return Err(MathError::Shape(format!(
                "covariance is {}x{}, the mean has length {n}",
                cov.nrows(),
                cov.ncols()
            )));
        }
        if let Some(v) = mean.iter().find(|v| !v.is_finite()) {
            return Err(MathError::Shape(format!("mean has a non-finite entry {v}")));
        }
        let cov = (&cov + cov.transpose()) * 0.5;
        let chol = cholesky(&cov, "covariance")?;
        let log_det = log_det(&chol);
        Ok(Self {
            mean,
            cov,
            chol,
            log_det,
        })
    }

    /// Dimension.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Mean vector.
    pub fn mean(&self) -> &DVector<f64> {
        &self.mean
    }

    /// Covariance matrix.
    pub fn covariance(&self) -> &DMatrix<f64> {
        &self.cov
    }

    /// One unbounded draw `mean + L z`, `z ~ N(0, I)`.
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> DVector<f64> {
        let z = DVector::from_fn(self.dim(), |_, _| rng.sample::<f64, _>(StandardNormal));
        &self.mean + self.chol.l_dirty().lower_triangle() * z
    }

    /// A draw within `[lower, upper]` as the authors sample: redraw up to `retries` times,
    /// then clip the last draw into the box.
    pub fn sample_within<R: Rng + ?Sized>(
        &self,
        rng: &mut R,
        lower: &[f64],
        upper: &[f64],
        retries: usize,
    ) -> DVector<f64> {
        sample_within(rng, retries, lower, upper, |r| self.sample(r))
    }

    /// `log N(x | mean, covariance)`.
    pub fn log_pdf(&self, x: &[f64]) -> f64 {
        let diff = DVector::from_column_slice(x) - &self.mean;
        let maha = diff.dot(&self.chol.solve(&diff));
        -0.5 * (maha + self.log_det + self.dim() as f64 * (2.0 * std::f64::consts::PI).ln())
    }

    /// [`Gaussian::log_pdf`] of each of `xs`, with two buffers for all of them instead of two
    /// allocations per point, and the triangular solves written out on slices
    /// (the private `solve_in_place`): the same operations in the same order, so the same bits.
    pub fn log_pdf_many<'a>(&self, xs: impl IntoIterator<Item = &'a [f64]>) -> Vec<f64> {
        let d = self.dim();
        let log_2pi = d as f64 * (2.0 * std::f64::consts::PI).ln();
        let l = self.chol.l_dirty();
        let mean = self.mean.as_slice();
        let mut diff = vec![0.0; d];
        let mut solved = vec![0.0; d];
        xs.into_iter()
            .map(|x| {
                for ((di, xi), mi) in diff.iter_mut().zip(x).zip(mean) {
                    *di = xi - mi;
                }
                solved.copy_from_slice(&diff);
                solve_in_place(l, &mut solved);
                -0.5 * (dot(&diff, &solved) + self.log_det + log_2pi)
            })
            .collect()
    }

    /// Differential entropy `1/2 ln det(2 pi e S)`.
    pub fn entropy(&self) -> f64 {
        0.5 * (self.log_det
            + self.dim() as f64 * (2.0 * std::f64::consts::PI * std::f64::consts::E).ln())
    }

    /// `D_KL(self || other)` in closed form (the divergence of the KL bounds, (4.3), (4.12)).
    pub fn kl(&self, other: &Gaussian) -> f64 {
        kl_parts(
            &self.mean,
            &self.cov,
            self.log_det,
            &other.mean,
            &other.chol,
            other.log_det,
        )
    }
}

/// `Cholesky::solve_mut` of one vector `b` with the factor `l` (lower triangle, column-major;
/// the upper triangle is not read): nalgebra's forward substitution (each solved entry
/// subtracted from the entries below it, `y = (-c) l + y`), then its back substitution with
/// `L^T` (each entry less the dot product of the column below the diagonal with the entries
/// solved already, by nalgebra's dot product, [`dot`]), in nalgebra's order.
fn solve_in_place(l: &DMatrix<f64>, b: &mut [f64]) {
    let d = b.len();
    let l = l.as_slice();
    for i in 0..d {
        let coeff = b[i] / l[i * d + i];
        b[i] = coeff;
        for (br, lr) in b[i + 1..].iter_mut().zip(&l[i * d + i + 1..(i + 1) * d]) {
            *br += -coeff * lr;
        }
    }
    for i in (0..d).rev() {
        let dot = dot(&l[i * d + i + 1..(i + 1) * d], &b[i + 1..]);
        b[i] = (b[i] - dot) / l[i * d + i];
    }
}

/// nalgebra's dot product of two slices ([`nalgebra_dot`]); below eight entries its eight
/// partial sums are all zero, so it is the plain sum `((0 + x_0 y_0) + x_1 y_1) + ..`,
/// computed so here without the chunking.
#[inline(always)]
fn dot(x: &[f64], y: &[f64]) -> f64 {
    if x.len() < 8 {
        x.iter().zip(y).fold(0.0, |s, (a, b)| s + a * b)
    } else {
        nalgebra_dot(x, y)
    }
}

/// Rejection sampling into a box with a final clip (the authors' bounded sampling).
fn sample_within<R: Rng + ?Sized>(
    rng: &mut R,
    retries: usize,
    lower: &[f64],
    upper: &[f64],
    mut draw: impl FnMut(&mut R) -> DVector<f64>,
) -> DVector<f64> {
    let inside = |x: &DVector<f64>| {
        x.iter()
            .zip(lower.iter().zip(upper))
            .all(|(v, (lo, hi))| *v >= *lo && *v <= *hi)
    };
    let mut x = draw(rng);
    let mut count = 0;
    while !inside(&x) {
        if count == retries {
            for (v, (lo, hi)) in x.iter_mut().zip(lower.iter().zip(upper)) {
                *v = v.clamp(*lo, *hi);
            }
            break;
        }
        x = draw(rng);
        count += 1;
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::seed::{Stream, stream};
    use approx::assert_relative_eq;

    fn g(mean: &[f64], cov: &[f64]) -> Gaussian {
        let n = mean.len();
        Gaussian::new(
            DVector::from_column_slice(mean),
            DMatrix::from_row_slice(n, n, cov),
        )
        .expect("valid gaussian")
    }

    #[test]
    fn log_pdf_and_entropy_match_hand_values() {
        let a = g(&[1.0, -1.0], &[2.0, 0.0, 0.0, 0.5]);
        // det = 1, so log N(mean) = -ln(2 pi).
        assert_relative_eq!(
            a.log_pdf(&[1.0, -1.0]),
            -(2.0 * std::f64::consts::PI).ln(),
            epsilon = 1e-14
        );
        // at x = mean + (2, 0): maha = 4 / 2 = 2.
        assert_relative_eq!(
            a.log_pdf(&[3.0, -1.0]),
            -1.0 - (2.0 * std::f64::consts::PI).ln(),
            epsilon = 1e-14
        );
        assert_relative_eq!(
            a.entropy(),
            (2.0 * std::f64::consts::PI * std::f64::consts::E).ln(),
            epsilon = 1e-14
        );
    }

    #[test]
    fn log_pdf_many_gives_the_bits_of_log_pdf() {
        let a = g(
            &[0.3, -1.2, 2.0],
            &[2.0, 0.3, -0.1, 0.3, 0.5, 0.05, -0.1, 0.05, 1.1],
        );
        let xs: Vec<Vec<f64>> = (0..50)
            .map(|k| {
                let t = k as f64 * 0.37;
                vec![t.sin() * 3.0, t.cos() - 1.0, 1e-3 * t * t]
            })
            .collect();
        let many = a.log_pdf_many(xs.iter().map(Vec::as_slice));
        for (x, m) in xs.iter().zip(&many) {
            assert_eq!(a.log_pdf(x).to_bits(), m.to_bits(), "at {x:?}");
        }
        // one, two (the gate's contexts) and eleven dimensions (nalgebra's dot product
        // has eight partial sums from eight entries on)
        for d in [1, 2, 11] {
            let b = DMatrix::from_fn(d, d, |i, j| ((i * 7 + j * 3) as f64 * 0.41).sin());
            let cov = &b * b.transpose() + DMatrix::identity(d, d) * 0.3;
            let mean = DVector::from_fn(d, |i, _| i as f64 * 0.1 - 0.4);
            let gauss = Gaussian::new(mean, cov).expect("positive definite");
            let xs: Vec<Vec<f64>> = (0..40)
                .map(|k| {
                    (0..d)
                        .map(|i| ((k * d + i) as f64 * 0.77).cos() * 2.0)
                        .collect()
                })
                .collect();
            let many = gauss.log_pdf_many(xs.iter().map(Vec::as_slice));
            for (x, m) in xs.iter().zip(&many) {
                assert_eq!(gauss.log_pdf(x).to_bits(), m.to_bits(), "{d}-D at {x:?}");
            }
        }
    }

    #[test]
    fn kl_matches_the_univariate_closed_form() {
        // KL(N(0,1) || N(1,4)) = ln 2 + (1 + 1) / 8 - 1/2
        let a = g(&[0.0], &[1.0]);
        let b = g(&[1.0], &[4.0]);
        assert_relative_eq!(a.kl(&b), 2f64.ln() + 2.0 / 8.0 - 0.5, epsilon = 1e-14);
        assert_relative_eq!(a.kl(&a), 0.0, epsilon = 1e-14);
    }

    #[test]
    fn non_positive_definite_covariance_is_rejected() {
        let err = Gaussian::new(
            DVector::from_column_slice(&[0.0, 0.0]),
            DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]),
        )
        .unwrap_err();
        assert!(err.to_string().contains("not positive definite"), "{err}");
    }

    #[test]
    fn sampling_moments_and_bounds() {
        let a = g(&[1.0, 2.0], &[1.0, 0.5, 0.5, 2.0]);
        let mut rng = stream(7, Stream::Contexts, 0, 0);
        let n = 20_000;
        let xs: Vec<_> = (0..n).map(|_| a.sample(&mut rng)).collect();
        let mean = xs.iter().fold(DVector::zeros(2), |m, x| m + x) / n as f64;
        let cov = xs.iter().fold(DMatrix::zeros(2, 2), |c, x| {
            c + (x - &mean) * (x - &mean).transpose()
        }) / n as f64;
        assert_relative_eq!(mean[0], 1.0, epsilon = 0.05);
        assert_relative_eq!(cov[(0, 1)], 0.5, epsilon = 0.05);
        assert_relative_eq!(cov[(1, 1)], 2.0, epsilon = 0.08);
        let lo = [0.5, 1.5];
        let hi = [1.5, 2.5];
        for _ in 0..1000 {
            let x = a.sample_within(&mut rng, &lo, &hi, 100);
            assert!(x[0] >= 0.5 && x[0] <= 1.5 && x[1] >= 1.5 && x[1] <= 2.5);
        }
    }

    #[test]
    fn serde_round_trip() {
        let a = g(&[1.0, 2.0], &[1.0, 0.5, 0.5, 2.0]);
        let text = serde_json::to_string(&a).expect("serialise");
        let b: Gaussian = serde_json::from_str(&text).expect("deserialise");
        assert_eq!(a, b);
    }
}
