//! Vector kernels of the duals: dot products and Gram matrices with a fixed summation
//! order (results do not depend on the machine's vector width).

use nalgebra::{DMatrix, DVector};

/// `a . b` with four partial sums, so that the compiler can vectorise the reduction (the
/// summation order is fixed, so results do not depend on the machine's vector width).
pub(super) fn dot4(a: &[f64], b: &[f64]) -> f64 {
    let chunks = a.len() / 4 * 4;
    let mut acc = [0.0f64; 4];
    for (x, y) in a[..chunks].chunks_exact(4).zip(b[..chunks].chunks_exact(4)) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    let tail: f64 = a[chunks..]
        .iter()
        .zip(&b[chunks..])
        .map(|(x, y)| x * y)
        .sum();
    acc[0] + acc[1] + acc[2] + acc[3] + tail
}

/// `Phi^T v` for a column-major `N x F` matrix: one contiguous dot product per column.
pub(super) fn tr_dot(phi: &DMatrix<f64>, v: &DVector<f64>) -> DVector<f64> {
    let v = v.as_slice();
    DVector::from_iterator(
        phi.ncols(),
        phi.column_iter().map(|col| dot4(col.as_slice(), v)),
    )
}

/// The Gram matrix `U^T U` of an `n x m` matrix given row-major, as a sum of outer products
/// of its rows (the upper triangle, four rows at a time, then mirrored): contiguous updates
/// free of reductions, so the compiler vectorises them; the summation order is fixed.
pub(super) fn gram_rows(u: &[f64], m: usize) -> DMatrix<f64> {
    let mut g = vec![0.0; m * m];
    // Four rows per pass over g, to load and store each entry a quarter as often.
    let quads = u.chunks_exact(4 * m);
    let rest = quads.remainder();
    for quad in quads {
        let (r0, r1, r2, r3) = (
            &quad[..m],
            &quad[m..2 * m],
            &quad[2 * m..3 * m],
            &quad[3 * m..],
        );
        for j in 0..m {
            let (a0, a1, a2, a3) = (r0[j], r1[j], r2[j], r3[j]);
            let out = &mut g[j * m + j..(j + 1) * m];
            for ((((o, b0), b1), b2), b3) in out
                .iter_mut()
                .zip(&r0[j..])
                .zip(&r1[j..])
                .zip(&r2[j..])
                .zip(&r3[j..])
            {
                *o += a0 * b0 + a1 * b1 + a2 * b2 + a3 * b3;
            }
        }
    }
    for row in rest.chunks_exact(m) {
        for (j, &uj) in row.iter().enumerate() {
            let out = &mut g[j * m + j..(j + 1) * m];
            for (o, uk) in out.iter_mut().zip(&row[j..]) {
                *o += uj * uk;
            }
        }
    }
    // g holds the upper triangle row by row; as a column-major matrix that is the lower one.
    let mut h = DMatrix::from_vec(m, m, g);
    for j in 0..m {
        for k in j + 1..m {
            h[(j, k)] = h[(k, j)];
        }
    }
    h
}
