//! `A^T B` for the refits' tall matrices (a thousand samples by a few features or policy
//! parameters), vectorised, with nalgebra's order of operations for every entry, so that
//! results are the bits of `a.tr_mul(&b)`.
//!
//! nalgebra computes entry `(i, j)` as the dot product of column `i` of `A` and column `j`
//! of `B` (`Matrix::dot`): eight partial sums `acc_k` over rows `8r + k`, then
//! `s = 0 + (acc_0 + acc_4)`, `s += acc_1 + acc_5`, `s += acc_2 + acc_6`,
//! `s += acc_3 + acc_7`, then `s += a_l b_l` for the rows left over. Its generic loop runs a
//! row at a time; here the eight partial sums are two vectors of four, the same additions
//! in the same order (no fused multiply-add), in AVX registers where the machine has AVX2
//! (left to itself the compiler vectorises the eight sums in half-width registers).

use nalgebra::DMatrix;
use pulp::{Arch, Simd, WithSimd};
#[cfg(target_arch = "x86_64")]
use pulp::{f64x4, x86::V3};

/// `a^T b`, bit for bit `a.tr_mul(&b)`.
///
/// # Panics
/// If `a` and `b` have different numbers of rows.
pub fn tr_mul(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    assert_eq!(
        a.nrows(),
        b.nrows(),
        "tr_mul: {} rows against {}",
        a.nrows(),
        b.nrows()
    );
    #[cfg(target_arch = "x86_64")]
    if let Some(simd) = V3::try_new() {
        // the trait's `vectorize` (a `WithSimd` op), not V3's own (a closure)
        return Simd::vectorize(simd, TrMul { dot: simd, a, b });
    }
    Arch::new().dispatch(TrMul {
        dot: Portable,
        a,
        b,
    })
}

/// How [`tr_mul`] computes one entry: [`nalgebra_dot`] (`Portable`) or
/// [`nalgebra_dot_avx`] (`V3`), bit for bit the same.
trait Dot: Copy {
    fn dot(self, x: &[f64], y: &[f64]) -> f64;
}

/// [`nalgebra_dot`] as written, for the compiler to vectorise as it can.
#[derive(Clone, Copy)]
struct Portable;

impl Dot for Portable {
    #[inline(always)]
    fn dot(self, x: &[f64], y: &[f64]) -> f64 {
        nalgebra_dot(x, y)
    }
}

#[cfg(target_arch = "x86_64")]
impl Dot for V3 {
    #[inline(always)]
    fn dot(self, x: &[f64], y: &[f64]) -> f64 {
        nalgebra_dot_avx(self, x, y)
    }
}

struct TrMul<'a, D> {
    dot: D,
    a: &'a DMatrix<f64>,
    b: &'a DMatrix<f64>,
}

impl<D: Dot> WithSimd for TrMul<'_, D> {
    type Output = DMatrix<f64>;

    #[inline(always)]
    fn with_simd<S: Simd>(self, _simd: S) -> DMatrix<f64> {
        let (n, p, q) = (self.a.nrows(), self.a.ncols(), self.b.ncols());
        DMatrix::from_fn(p, q, |i, j| {
            self.dot.dot(
                &self.a.as_slice()[i * n..(i + 1) * n],
                &self.b.as_slice()[j * n..(j + 1) * n],
            )
        })
    }
}

/// The dot product of `Matrix::dot` for vectors of dynamic size (module docs).
#[inline(always)]
pub(crate) fn nalgebra_dot(x: &[f64], y: &[f64]) -> f64 {
    let eights = x.len() / 8 * 8;
    let mut acc = [0.0f64; 8];
    for (xs, ys) in x[..eights].chunks_exact(8).zip(y[..eights].chunks_exact(8)) {
        for k in 0..8 {
            acc[k] += xs[k] * ys[k];
        }
    }
    let mut s = 0.0;
    s += acc[0] + acc[4];
    s += acc[1] + acc[5];
    s += acc[2] + acc[6];
    s += acc[3] + acc[7];
    for (xl, yl) in x[eights..].iter().zip(&y[eights..]) {
        s += xl * yl;
    }
    s
}

/// [`nalgebra_dot`] with its eight partial sums in two AVX registers (rows `8r..8r+4` and
/// `8r+4..8r+8`): the same operations in the same order.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn nalgebra_dot_avx(simd: V3, x: &[f64], y: &[f64]) -> f64 {
    let (xs, x_tail) = x.as_chunks::<8>();
    let ys = y[..x.len() - x_tail.len()].as_chunks::<8>().0;
    let (mut lo, mut hi) = (simd.splat_f64x4(0.0), simd.splat_f64x4(0.0));
    for (xs, ys) in xs.iter().zip(ys) {
        let [x_lo, x_hi]: [f64x4; 2] = pulp::cast(*xs);
        let [y_lo, y_hi]: [f64x4; 2] = pulp::cast(*ys);
        lo = simd.add_f64x4(lo, simd.mul_f64x4(x_lo, y_lo));
        hi = simd.add_f64x4(hi, simd.mul_f64x4(x_hi, y_hi));
    }
    let [lo, hi]: [[f64; 4]; 2] = pulp::cast([lo, hi]);
    let mut s = 0.0;
    s += lo[0] + hi[0];
    s += lo[1] + hi[1];
    s += lo[2] + hi[2];
    s += lo[3] + hi[3];
    for (xl, yl) in x_tail.iter().zip(&y[x.len() - x_tail.len()..]) {
        s += xl * yl;
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn every_entry_has_the_bits_of_nalgebra_tr_mul() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        // row counts around the multiples of eight, and one with none left over
        for n in [0, 1, 7, 8, 9, 15, 16, 17, 1000, 1003] {
            for (p, q) in [(1, 1), (3, 16), (16, 16), (5, 2)] {
                let a = DMatrix::from_fn(n, p, |_, _| rng.random_range(-1e3..1e3));
                let b = DMatrix::from_fn(n, q, |_, _| rng.random::<f64>() * 1e-3);
                let (fast, reference) = (tr_mul(&a, &b), a.tr_mul(&b));
                assert_eq!(fast.shape(), reference.shape());
                // the portable form, compiled for the baseline instruction set
                let portable = TrMul {
                    dot: Portable,
                    a: &a,
                    b: &b,
                }
                .with_simd(pulp::Scalar::new());
                assert_eq!(portable, reference, "n {n}, {p} x {q}, portable");
                for (x, y) in fast.iter().zip(reference.iter()) {
                    assert_eq!(x.to_bits(), y.to_bits(), "n {n}, {p} x {q}: {x} != {y}");
                }
            }
        }
    }
}
