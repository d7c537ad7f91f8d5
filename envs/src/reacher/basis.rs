//! Normalised Gaussian basis functions over time (thesis 5.2):
//!
//! ```text
//! a_i(theta) = theta^T psi(t_i),   psi_j(t_i) = b_j(t_i) / sum_l b_l(t_i),
//! b_j(t)     = exp(-(t - c_j)^2 / (2 w)),   j = 1..L
//! ```
//!
//! Time is normalised, `t_i = i / (N - 1)` for the `N` steps, the `L` centres are spread
//! evenly over `[-o, 1 + o]` and `w` is the kernel variance. The thesis prints the kernel as
//! `exp((t - c)^2 / (0.6 L))` without the sign, the time scale or the offset; the authors'
//! code (`sprl/util/det_promp.py`) uses `o = 0.2` and `w = (1 + o) / (2 L)`, and those are the
//! values of our parameter files (`basis_offset`, `basis_width`).

/// The basis matrix `Psi` (steps x L) of one movement.
#[derive(Debug, Clone, PartialEq)]
pub struct TimeBasis {
    steps: usize,
    functions: usize,
    /// Row-major `steps x functions`; every row sums to one.
    psi: Vec<f64>,
}

impl TimeBasis {
    /// Builds `Psi` for `steps >= 2` time steps and `functions >= 2` basis functions with
    /// centre offset `offset` and kernel variance `width > 0` (the caller validates).
    pub fn new(steps: usize, functions: usize, offset: f64, width: f64) -> TimeBasis {
        let centres: Vec<f64> = (0..functions)
            .map(|j| -offset + (1.0 + 2.0 * offset) * j as f64 / (functions - 1) as f64)
            .collect();
        let mut psi = Vec::with_capacity(steps * functions);
        let mut exponents = vec![0.0; functions];
        for i in 0..steps {
            let t = i as f64 / (steps - 1) as f64;
            for (e, c) in exponents.iter_mut().zip(&centres) {
                *e = -(t - c).powi(2) / (2.0 * width);
            }
            // Shift by the largest exponent: the normalisation is unchanged and nothing
            // underflows to 0 / 0 far from every centre.
            let max = exponents.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let row_start = psi.len();
            psi.extend(exponents.iter().map(|e| (e - max).exp()));
            let sum: f64 = psi[row_start..].iter().sum();
            for v in &mut psi[row_start..] {
                *v /= sum;
            }
        }
        TimeBasis {
            steps,
            functions,
            psi,
        }
    }

    /// Number of time steps `N`.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Number of basis functions `L`.
    pub fn functions(&self) -> usize {
        self.functions
    }

    /// `psi(t_i)`, the activations at step `i`.
    pub fn row(&self, i: usize) -> &[f64] {
        &self.psi[i * self.functions..(i + 1) * self.functions]
    }

    /// The actions `a_i = theta^T psi(t_i)` of every step, with `theta` an `L x D` matrix in
    /// row-major order (`theta[j * D + d]`, the authors' reshape). `theta.len()` must be
    /// `L * D`.
    pub fn actions<const D: usize>(&self, theta: &[f64]) -> Vec<[f64; D]> {
        debug_assert_eq!(theta.len(), self.functions * D);
        (0..self.steps)
            .map(|i| {
                let mut a = [0.0; D];
                for (j, p) in self.row(i).iter().enumerate() {
                    for (d, ad) in a.iter_mut().enumerate() {
                        *ad += p * theta[j * D + d];
                    }
                }
                a
            })
            .collect()
    }
}
