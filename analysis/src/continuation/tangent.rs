//! The tangent of a root curve (2.3 to 2.5) from a QR factorisation.

use nalgebra::{DMatrix, DVector};

use super::ContinuationError;

/// The unit tangent `t` of the root curve at `u` from the Jacobian `J = H'(u)`
/// (`n x (n+1)`): `H'(u) t = 0` (2.3), `|t| = 1` (2.4), `det([H'(u); t^T]) > 0` (2.5).
///
/// Factorises `[J^T 0] = Q [R 0; 0 0]` (Householder, `Q` square); the last column
/// `q_(n+1)` of `Q` is orthogonal to the rows of `J`, and
/// `det([J; q_(n+1)^T]) = det(Q) det(R)`, so `t = sign(det(Q) det(R)) q_(n+1)`.
pub fn tangent(jacobian: &DMatrix<f64>) -> Result<DVector<f64>, ContinuationError> {
    let (n, cols) = jacobian.shape();
    if cols != n + 1 {
        return Err(ContinuationError::JacobianShape { rows: n, cols });
    }
    let mut square = DMatrix::zeros(n + 1, n + 1);
    square
        .view_mut((0, 0), (n + 1, n))
        .copy_from(&jacobian.transpose());
    let qr = square.qr();
    let q = qr.q();
    let r = qr.r();
    let det_r: f64 = (0..n).map(|i| r[(i, i)]).product();
    let det_q = q.determinant();
    let sign = if det_q * det_r < 0.0 { -1.0 } else { 1.0 };
    Ok(q.column(n) * sign)
}

/// `det([H'(u); t^T])`, the orientation determinant of (2.5), by LU.
pub fn orientation_determinant(jacobian: &DMatrix<f64>, t: &DVector<f64>) -> f64 {
    let n = jacobian.nrows();
    let mut m = DMatrix::zeros(n + 1, n + 1);
    m.view_mut((0, 0), (n, n + 1)).copy_from(jacobian);
    m.row_mut(n).copy_from(&t.transpose());
    m.determinant()
}
