//! Vector kernels of the duals: dot products, matrix-vector products and Gram matrices with
//! a fixed summation order (results do not depend on the machine's vector width).
//!
//! The blocked kernels (several columns or a tile of outputs per pass) keep, for every
//! output, exactly the sequence of additions of the one-column kernel (`dot4` per column,
//! nalgebra's column-by-column `gemv`, the row-by-row sums of `gram_rows`): they only
//! interleave independent outputs, so their results are bit-identical to the simple forms
//! (tested in `tests` below).

use super::scratch::Scratch;
use nalgebra::{DMatrix, DVector};
use pulp::{Arch, Simd, WithSimd};
#[cfg(target_arch = "x86_64")]
use pulp::{f64x4, x86::V3};

/// Kernels run under pulp's runtime dispatch: on a machine with AVX2 the body is compiled
/// a second time with those instructions enabled (`with_simd` is inlined into pulp's
/// `#[target_feature]` function, and the `#[inline(always)]` body into it; a closure would
/// not be). The bodies use separate multiplications and additions (Rust never fuses them),
/// so every version computes the same bits.
macro_rules! dispatched {
    ($name:ident { $($field:ident: $ty:ty),* } -> $out:ty = $body:ident) => {
        struct $name<'a> { $($field: $ty),* }

        impl WithSimd for $name<'_> {
            type Output = $out;

            #[inline(always)]
            fn with_simd<S: Simd>(self, _simd: S) -> $out {
                $body($(self.$field),*)
            }
        }
    };
}

dispatched!(CenteredRows { phi_rows: &'a FeatureRows, rows: &'a [usize], d: &'a [f64], c: &'a [f64] } -> Scratch = centered_rows_body);
dispatched!(MatVec { phi: &'a DMatrix<f64>, w: &'a [f64] } -> DVector<f64> = mat_vec_body);
dispatched!(Gram { u: &'a [f64], m: usize, stride: usize } -> DMatrix<f64> = gram_rows_body);

/// `a . b` with four partial sums, so that the compiler can vectorise the reduction (the
/// summation order is fixed, so results do not depend on the machine's vector width).
#[inline(always)]
fn dot4(a: &[f64], b: &[f64]) -> f64 {
    let chunks = a.len() / 4 * 4;
    let mut acc = [0.0f64; 4];
    for (x, y) in a[..chunks].chunks_exact(4).zip(b[..chunks].chunks_exact(4)) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    acc[0] + acc[1] + acc[2] + acc[3] + tail_dot(&a[chunks..], &b[chunks..])
}

/// The plain sum of products of `dot4`'s tail.
#[inline(always)]
fn tail_dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// [`dot4`] of four columns against one vector in one pass: sixteen independent partial
/// sums instead of four, so the additions' latency overlaps; each column's sum has
/// `dot4`'s order.
#[inline(always)]
fn dot4_x4(c: [&[f64]; 4], b: &[f64]) -> [f64; 4] {
    let (y, b_tail) = b.as_chunks::<4>();
    let chunks = b.len() - b_tail.len();
    // Each column as whole chunks of four, of `b`'s length: the loop below then has no
    // bounds checks and keeps the sixteen sums in registers.
    let x = c.map(|col| col[..chunks].as_chunks::<4>().0);
    let mut acc = [[0.0f64; 4]; 4];
    for ((((y, x0), x1), x2), x3) in y.iter().zip(x[0]).zip(x[1]).zip(x[2]).zip(x[3]) {
        for k in 0..4 {
            acc[0][k] += x0[k] * y[k];
            acc[1][k] += x1[k] * y[k];
            acc[2][k] += x2[k] * y[k];
            acc[3][k] += x3[k] * y[k];
        }
    }
    let mut out = [0.0; 4];
    for (o, (a, col)) in out.iter_mut().zip(acc.iter().zip(c)) {
        *o = a[0] + a[1] + a[2] + a[3] + tail_dot(&col[chunks..], b_tail);
    }
    out
}

/// [`dot4_x4`] with its sixteen partial sums in four AVX registers, one per column (lane
/// `k` of column `j` is `acc[j][k]`): the same multiplications and additions in the same
/// order, so the same bits. Left to itself the compiler vectorises [`dot4_x4`] across the
/// columns, in half-width registers with shuffles, at a third of this speed.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn dot4_x4_avx(simd: V3, c: [&[f64]; 4], b: &[f64]) -> [f64; 4] {
    let (y, b_tail) = b.as_chunks::<4>();
    let chunks = b.len() - b_tail.len();
    let x = c.map(|col| col[..chunks].as_chunks::<4>().0);
    let mut acc = [simd.splat_f64x4(0.0); 4];
    for ((((y, x0), x1), x2), x3) in y.iter().zip(x[0]).zip(x[1]).zip(x[2]).zip(x[3]) {
        let y: f64x4 = pulp::cast(*y);
        for (a, x) in acc.iter_mut().zip([x0, x1, x2, x3]) {
            *a = simd.add_f64x4(*a, simd.mul_f64x4(pulp::cast(*x), y));
        }
    }
    let mut out = [0.0; 4];
    for (o, (a, col)) in out.iter_mut().zip(acc.into_iter().zip(c)) {
        let a: [f64; 4] = pulp::cast(a);
        *o = a[0] + a[1] + a[2] + a[3] + tail_dot(&col[chunks..], b_tail);
    }
    out
}

/// How [`tr_dot_many`] computes four columns' dot products with one vector: [`dot4_x4`]
/// (`Portable`) or [`dot4_x4_avx`] (`V3`), bit for bit the same.
trait QuadDot: Copy {
    fn quad(self, c: [&[f64]; 4], b: &[f64]) -> [f64; 4];
}

/// [`dot4_x4`] as written, for the compiler to vectorise as it can.
#[derive(Clone, Copy)]
struct Portable;

impl QuadDot for Portable {
    #[inline(always)]
    fn quad(self, c: [&[f64]; 4], b: &[f64]) -> [f64; 4] {
        dot4_x4(c, b)
    }
}

#[cfg(target_arch = "x86_64")]
impl QuadDot for V3 {
    #[inline(always)]
    fn quad(self, c: [&[f64]; 4], b: &[f64]) -> [f64; 4] {
        dot4_x4_avx(self, c, b)
    }
}

/// [`tr_dot_many_body`] under pulp's dispatch (see [`dispatched`]) with a given [`QuadDot`].
struct TrDotMany<'a, Q> {
    quad: Q,
    phi: &'a DMatrix<f64>,
    vs: &'a [&'a [f64]],
}

impl<Q: QuadDot> WithSimd for TrDotMany<'_, Q> {
    type Output = Vec<DVector<f64>>;

    #[inline(always)]
    fn with_simd<S: Simd>(self, _simd: S) -> Vec<DVector<f64>> {
        tr_dot_many_body(self.quad, self.phi, self.vs)
    }
}

/// `Phi^T v` for a column-major `N x F` matrix: [`dot4`] per column, four columns per pass.
pub(super) fn tr_dot(phi: &DMatrix<f64>, v: &DVector<f64>) -> DVector<f64> {
    tr_dot_slice(phi, v.as_slice())
}

/// [`tr_dot`] for a vector given as a slice.
pub(super) fn tr_dot_slice(phi: &DMatrix<f64>, v: &[f64]) -> DVector<f64> {
    tr_dot_many(phi, &[v])
        .pop()
        .expect("one product per vector")
}

/// [`tr_dot`] of several vectors in one pass over `Phi`: each quad of columns is read once
/// for all of them (it stays in the L1 cache), with every vector's result bit-identical to
/// its own [`tr_dot`]. With AVX2 the quads run in [`dot4_x4_avx`].
pub(super) fn tr_dot_many(phi: &DMatrix<f64>, vs: &[&[f64]]) -> Vec<DVector<f64>> {
    #[cfg(target_arch = "x86_64")]
    if let Some(simd) = V3::try_new() {
        // the trait's `vectorize` (a `WithSimd` op), not V3's own (a closure)
        return Simd::vectorize(
            simd,
            TrDotMany {
                quad: simd,
                phi,
                vs,
            },
        );
    }
    Arch::new().dispatch(TrDotMany {
        quad: Portable,
        phi,
        vs,
    })
}

#[inline(always)]
fn tr_dot_many_body(quad: impl QuadDot, phi: &DMatrix<f64>, vs: &[&[f64]]) -> Vec<DVector<f64>> {
    let (n, f) = phi.shape();
    if n == 0 {
        return vec![DVector::zeros(f); vs.len()];
    }
    let mut out: Vec<Vec<f64>> = vs.iter().map(|_| Vec::with_capacity(f)).collect();
    let mut quads = phi.as_slice().chunks_exact(4 * n);
    for quad_columns in quads.by_ref() {
        let (c0, rest) = quad_columns.split_at(n);
        let (c1, rest) = rest.split_at(n);
        let (c2, c3) = rest.split_at(n);
        for (o, v) in out.iter_mut().zip(vs) {
            o.extend(quad.quad([c0, c1, c2, c3], v));
        }
    }
    for col in quads.remainder().chunks_exact(n) {
        for (o, v) in out.iter_mut().zip(vs) {
            o.push(dot4(col, v));
        }
    }
    out.into_iter().map(DVector::from_vec).collect()
}

/// `Phi w` for a column-major `N x F` matrix, with nalgebra's order for every entry
/// (`y_i = (((phi_i0 w_0) + phi_i1 w_1) + ..)`, column by column) but four columns per pass
/// over `y`.
pub(super) fn mat_vec(phi: &DMatrix<f64>, w: &[f64]) -> DVector<f64> {
    Arch::new().dispatch(MatVec { phi, w })
}

#[inline(always)]
fn mat_vec_body(phi: &DMatrix<f64>, w: &[f64]) -> DVector<f64> {
    let (n, f) = phi.shape();
    assert_eq!(
        f,
        w.len(),
        "mat_vec: {f} columns against {} weights",
        w.len()
    );
    if f == 0 || n == 0 {
        return DVector::zeros(n);
    }
    let data = phi.as_slice();
    let mut y: Vec<f64> = data[..n].iter().map(|a| a * w[0]).collect();
    let mut j = 1;
    while j + 4 <= f {
        let c = &data[j * n..(j + 4) * n];
        let (c0, rest) = c.split_at(n);
        let (c1, rest) = rest.split_at(n);
        let (c2, c3) = rest.split_at(n);
        let (w0, w1, w2, w3) = (w[j], w[j + 1], w[j + 2], w[j + 3]);
        for ((((yi, a0), a1), a2), a3) in y.iter_mut().zip(c0).zip(c1).zip(c2).zip(c3) {
            *yi = (((*yi + a0 * w0) + a1 * w1) + a2 * w2) + a3 * w3;
        }
        j += 4;
    }
    for (col, wj) in data[j * n..].chunks_exact(n).zip(&w[j..]) {
        for (yi, a) in y.iter_mut().zip(col) {
            *yi += a * wj;
        }
    }
    DVector::from_vec(y)
}

/// The feature matrix row by row (row-major, each row padded with zeros to a multiple of
/// [`TILE`]): the layout [`gram_rows`] reads, made once per dual instead of gathered from
/// the columns at every Hessian.
#[derive(Debug, Clone)]
pub(super) struct FeatureRows {
    data: Scratch,
    stride: usize,
}

impl FeatureRows {
    pub(super) fn new(phi: &DMatrix<f64>) -> Self {
        let (n, f) = phi.shape();
        let stride = f.div_ceil(TILE) * TILE;
        let mut data = Scratch::zeros(n * stride);
        if n > 0 {
            // a block of rows at a time: its rows stay in the cache while the columns are
            // read into them
            const BLOCK: usize = 64;
            for (block, rows) in data.chunks_mut(BLOCK * stride).enumerate() {
                let first = block * BLOCK;
                for (a, col) in phi.as_slice().chunks_exact(n).enumerate() {
                    for (row, v) in rows.chunks_exact_mut(stride).zip(&col[first..]) {
                        row[a] = *v;
                    }
                }
            }
        }
        Self { data, stride }
    }

    /// The padded row stride.
    pub(super) fn stride(&self) -> usize {
        self.stride
    }

    /// The Gram matrix `Phi^T Phi` of the `f` features ([`gram_rows`]).
    pub(super) fn gram(&self, f: usize) -> DMatrix<f64> {
        gram_rows(&self.data, f, self.stride)
    }

    /// Row `i`, with its padding.
    pub(super) fn row(&self, i: usize) -> &[f64] {
        &self.data[i * self.stride..(i + 1) * self.stride]
    }
}

/// The rows `sqrt(d_i) (phi_i - c)` for the row indices `rows`, row-major with the
/// padded stride of `phi_rows` (the padding is zero times zero, ignored by
/// [`gram_rows`]): the input of the Hessian's Gram matrix.
pub(super) fn centered_rows(
    phi_rows: &FeatureRows,
    rows: &[usize],
    d: &[f64],
    c: &[f64],
) -> Scratch {
    Arch::new().dispatch(CenteredRows {
        phi_rows,
        rows,
        d,
        c,
    })
}

#[inline(always)]
fn centered_rows_body(phi_rows: &FeatureRows, rows: &[usize], d: &[f64], c: &[f64]) -> Scratch {
    let stride = phi_rows.stride;
    let mut c_padded = vec![0.0; stride];
    c_padded[..c.len()].copy_from_slice(c);
    let mut u = Scratch::with_capacity(rows.len() * stride);
    for &i in rows {
        let sd = d[i].sqrt();
        u.extend(
            phi_rows
                .row(i)
                .iter()
                .zip(&c_padded)
                .map(|(p, ca)| sd * (p - ca)),
        );
    }
    u
}

/// Width of the output tiles of [`gram_rows`] (rows and columns of `g` per tile).
pub(super) const TILE: usize = 4;

/// Width of the wide output tiles of [`gram_rows`] (columns of `g` per tile).
const WIDE: usize = 2 * TILE;

/// The Gram matrix `U^T U` of an `n x m` matrix `U` given row-major with row stride
/// `stride` (`stride >= m`, a multiple of [`TILE`]; the padding columns are ignored), as
/// a sum of outer products of its rows: every entry is the plain sum
/// `g = (((u_0j u_0k) + u_1j u_1k) + ..)` over the rows in order. The upper triangle is
/// computed in tiles of `TILE` rows by [`WIDE`] columns of `g` (`TILE` where fewer columns
/// are left) held in registers over all the rows, then mirrored: per row of `U`, `TILE`
/// broadcasts and two vector loads feed `2 TILE` vector products.
pub(super) fn gram_rows(u: &[f64], m: usize, stride: usize) -> DMatrix<f64> {
    Arch::new().dispatch(Gram { u, m, stride })
}

/// One `TILE x W` tile of [`gram_rows`]: rows `j0..` against columns `k0..` of `g`.
#[inline(always)]
fn gram_tile<const W: usize>(u: &[f64], stride: usize, j0: usize, k0: usize) -> [[f64; W]; TILE] {
    let mut acc = [[0.0f64; W]; TILE];
    for row in u.chunks_exact(stride) {
        let a: &[f64; TILE] = row[j0..j0 + TILE].try_into().expect("tile within the row");
        let b: &[f64; W] = row[k0..k0 + W].try_into().expect("tile within the row");
        for jj in 0..TILE {
            for kk in 0..W {
                acc[jj][kk] += a[jj] * b[kk];
            }
        }
    }
    acc
}

#[inline(always)]
fn gram_rows_body(u: &[f64], m: usize, stride: usize) -> DMatrix<f64> {
    assert!(
        stride >= m && stride.is_multiple_of(TILE),
        "gram_rows: stride {stride} for {m} columns"
    );
    assert_eq!(
        u.len() % stride,
        0,
        "gram_rows: {} entries, stride {stride}",
        u.len()
    );
    let mut g = vec![0.0; stride * stride];
    let mut store = |j0: usize, k0: usize, rows: &[&[f64]]| {
        for (jj, acc_row) in rows.iter().enumerate() {
            let at = (j0 + jj) * stride + k0;
            g[at..at + acc_row.len()].copy_from_slice(acc_row);
        }
    };
    for j0 in (0..m).step_by(TILE) {
        let mut k0 = j0;
        while k0 < m {
            if k0 + WIDE <= stride {
                let acc = gram_tile::<WIDE>(u, stride, j0, k0);
                store(j0, k0, &acc.each_ref().map(|r| r.as_slice()));
                k0 += WIDE;
            } else {
                let acc = gram_tile::<TILE>(u, stride, j0, k0);
                store(j0, k0, &acc.each_ref().map(|r| r.as_slice()));
                k0 += TILE;
            }
        }
    }
    // g holds the upper triangle row by row; as a column-major matrix that is the lower one.
    let mut h = DMatrix::from_fn(m, m, |r, c| g[c * stride + r]);
    for j in 0..m {
        for k in j + 1..m {
            h[(j, k)] = h[(k, j)];
        }
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random(n: usize, seed: u64) -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n).map(|_| rng.random_range(-3.0..3.0)).collect()
    }

    /// The one-column forms the blocked kernels must reproduce bit for bit.
    fn gram_reference(u: &[f64], m: usize) -> DMatrix<f64> {
        let mut g = vec![0.0; m * m];
        for row in u.chunks_exact(m) {
            for j in 0..m {
                for k in j..m {
                    g[j * m + k] += row[j] * row[k];
                }
            }
        }
        DMatrix::from_fn(m, m, |r, c| g[r.min(c) * m + r.max(c)])
    }

    #[test]
    fn blocked_kernels_are_bit_identical_to_the_one_column_forms() {
        for (n, f) in [
            (1, 1),
            (3, 2),
            (7, 5),
            (13, 9),
            (1000, 51),
            (401, 65),
            (9, 4),
        ] {
            let phi = DMatrix::from_vec(n, f, random(n * f, (n * 100 + f) as u64));
            let v = random(n, 7);
            let w = random(f, 8);
            let by_column: Vec<f64> = phi.column_iter().map(|c| dot4(c.as_slice(), &v)).collect();
            assert_eq!(
                tr_dot_slice(&phi, &v).as_slice(),
                &by_column[..],
                "tr_dot {n}x{f}"
            );
            let u = random(n, 10);
            let many = tr_dot_many(&phi, &[&v, &u]);
            assert_eq!(many[0].as_slice(), &by_column[..], "tr_dot_many {n}x{f}");
            assert_eq!(many[1], tr_dot_slice(&phi, &u), "tr_dot_many {n}x{f}");
            let nalgebra = &phi * DVector::from_column_slice(&w);
            assert_eq!(mat_vec(&phi, &w), nalgebra, "mat_vec {n}x{f}");
            let stride = f.div_ceil(TILE) * TILE;
            let mut padded = vec![0.0; n * stride];
            let rows = random(n * f, 9);
            for (out, row) in padded.chunks_exact_mut(stride).zip(rows.chunks_exact(f)) {
                out[..f].copy_from_slice(row);
            }
            let gram = gram_rows(&padded, f, stride);
            assert_eq!(gram, gram_reference(&rows, f), "gram {n}x{f}");
            // The bodies called directly are compiled for the baseline instruction set;
            // through the dispatch, on a machine with AVX2, for that: the same bits.
            assert_eq!(gram, gram_rows_body(&padded, f, stride), "gram, baseline");
            assert_eq!(
                tr_dot_slice(&phi, &v).as_slice(),
                tr_dot_many_body(Portable, &phi, &[&v])[0].as_slice(),
                "tr_dot, baseline"
            );
            assert_eq!(
                mat_vec(&phi, &w),
                mat_vec_body(&phi, &w),
                "mat_vec, baseline"
            );
        }
    }
}
