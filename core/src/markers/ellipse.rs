//! Sigma contours of a two-dimensional Gaussian.

use nalgebra::Matrix2;

/// Segments of a drawn ellipse (the polyline has one point more: it is closed).
pub const ELLIPSE_SEGMENTS: usize = 64;

/// The `k`-sigma contour of the Gaussian with `mean` and covariance `cov` (row-major 2 x 2,
/// symmetric positive definite): the points `x` with `(x - mean)^T cov^-1 (x - mean) = k^2`,
/// `mean + k L (cos t, sin t)` with `L L^T = cov` (Cholesky) at `ELLIPSE_SEGMENTS + 1`
/// angles from 0 to 2 pi (first and last point equal). `None` if `cov` is not positive
/// definite.
pub fn sigma_ellipse(mean: [f64; 2], cov: [f64; 4], k: f64) -> Option<Vec<[f64; 2]>> {
    let l = Matrix2::new(cov[0], cov[1], cov[2], cov[3]).cholesky()?.l();
    Some(
        (0..=ELLIPSE_SEGMENTS)
            .map(|s| {
                let t =
                    std::f64::consts::TAU * (s % ELLIPSE_SEGMENTS) as f64 / ELLIPSE_SEGMENTS as f64;
                let (u, v) = (k * t.cos(), k * t.sin());
                [
                    mean[0] + l[(0, 0)] * u,
                    mean[1] + l[(1, 0)] * u + l[(1, 1)] * v,
                ]
            })
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_lie_on_the_contour() {
        let (mean, cov) = ([-4.0, 0.2], [0.1, 0.004, 0.004, 0.001]);
        let inv = Matrix2::new(cov[0], cov[1], cov[2], cov[3])
            .try_inverse()
            .unwrap();
        for k in [1.0, 2.0] {
            let e = sigma_ellipse(mean, cov, k).unwrap();
            assert_eq!(e.len(), ELLIPSE_SEGMENTS + 1);
            assert_eq!(e[0], e[ELLIPSE_SEGMENTS]);
            for p in &e {
                let d = nalgebra::Vector2::new(p[0] - mean[0], p[1] - mean[1]);
                let m = (d.transpose() * inv * d)[(0, 0)];
                assert!((m - k * k).abs() < 1e-9 * k * k, "{m} vs {}", k * k);
            }
        }
    }

    #[test]
    fn a_singular_covariance_has_no_ellipse() {
        assert!(sigma_ellipse([0.0, 0.0], [1.0, 1.0, 1.0, 1.0], 1.0).is_none());
    }
}
