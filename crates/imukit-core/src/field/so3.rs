//! The rotation group SO(3): exponential map and its right Jacobian, the two
//! pieces exact rate integration and its analytic derivatives need.

use nalgebra::{Matrix3, Vector3};

/// Skew-symmetric matrix with `skew(a) * b == a x b`.
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// Rotation matrix `Exp(phi)` (Rodrigues), and the right Jacobian `J_r(phi)`
/// with `Exp(phi + d) ~= Exp(phi) Exp(J_r(phi) d)` for small `d`.
///
/// Below 1e-4 rad the closed forms lose digits to cancellation, so their Taylor
/// series (exact to rounding there) are used instead.
pub fn exp_and_right_jacobian(phi: &Vector3<f64>) -> (Matrix3<f64>, Matrix3<f64>) {
    let t2 = phi.norm_squared();
    let k = skew(phi);
    let k2 = k * k;
    let (a, b, c) = if t2 < 1e-8 {
        // a = sin t / t, b = (1 - cos t)/t^2, c = (t - sin t)/t^3
        (1.0 - t2 / 6.0, 0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0)
    } else {
        let t = t2.sqrt();
        let (s, co) = t.sin_cos();
        (s / t, (1.0 - co) / t2, (t - s) / (t2 * t))
    };
    let id = Matrix3::identity();
    (id + k * a + k2 * b, id - k * b + k2 * c)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn exp_series(phi: &Vector3<f64>) -> Matrix3<f64> {
        // Matrix exponential by its power series: the independent reference.
        let k = skew(phi);
        let mut term = Matrix3::identity();
        let mut sum = Matrix3::identity();
        for n in 1..40 {
            term = term * k / n as f64;
            sum += term;
        }
        sum
    }

    #[test]
    fn exp_matches_power_series_and_is_orthogonal() {
        for phi in [
            Vector3::new(0.3, -1.2, 2.0),
            Vector3::new(1e-6, 2e-6, -1e-6),
            Vector3::new(0.0, 0.0, 3.1),
        ] {
            let (r, _) = exp_and_right_jacobian(&phi);
            assert!((r - exp_series(&phi)).abs().max() < 1e-13);
            assert!((r.transpose() * r - Matrix3::identity()).abs().max() < 1e-14);
        }
    }

    #[test]
    fn right_jacobian_matches_finite_differences() {
        for phi in [Vector3::new(0.4, -0.7, 1.1), Vector3::new(1e-5, 0.0, 2e-5)] {
            let (r, jr) = exp_and_right_jacobian(&phi);
            for i in 0..3 {
                let h = 1e-7;
                let mut d = Vector3::zeros();
                d[i] = h;
                let (rp, _) = exp_and_right_jacobian(&(phi + d));
                let (rm, _) = exp_and_right_jacobian(&(phi - d));
                // Exp(J d) ~= I + skew(J d): read J d off R^T (R(phi+d) - R(phi-d)) / 2.
                let dm = r.transpose() * (rp - rm) / (2.0 * h);
                let col = Vector3::new(dm[(2, 1)], dm[(0, 2)], dm[(1, 0)]);
                assert!(
                    (col - jr.column(i)).abs().max() < 1e-7,
                    "{col} vs {}",
                    jr.column(i)
                );
            }
        }
    }
}

#[cfg(test)]
mod series_tests;
