//! The rotation group SO(3): exponential map and its right Jacobian, the two
//! pieces exact rate integration and its analytic derivatives need.

use nalgebra::{Matrix3, Vector3};

/// Skew-symmetric matrix with `skew(a) * b == a x b`.
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// Below this `t^2` (t < 0.2 rad, every step of a sampled motion in practice) the
/// coefficients come from their Taylor series: no square root, sine, cosine or
/// division in the integration's inner loop, and no cancellation either (the closed
/// form of `b` loses ~eps / t^2 relative to `1 - cos t`).
const SERIES_T2: f64 = 0.04;

/// Taylor coefficients in `-t^2` of `a`, `b` and `c`: `1/(2n+1)!`, `1/(2n+2)!`,
/// `1/(2n+3)!` for n = 0..6; the first term left out is below 1e-21 relative at 0.2 rad.
const A_SERIES: [f64; 7] = [
    1.0,
    1.0 / 6.0,
    1.0 / 120.0,
    1.0 / 5040.0,
    1.0 / 362880.0,
    1.0 / 39916800.0,
    1.0 / 6227020800.0,
];
const B_SERIES: [f64; 7] = [
    1.0 / 2.0,
    1.0 / 24.0,
    1.0 / 720.0,
    1.0 / 40320.0,
    1.0 / 3628800.0,
    1.0 / 479001600.0,
    1.0 / 87178291200.0,
];
const C_SERIES: [f64; 7] = [
    1.0 / 6.0,
    1.0 / 120.0,
    1.0 / 5040.0,
    1.0 / 362880.0,
    1.0 / 39916800.0,
    1.0 / 6227020800.0,
    1.0 / 1307674368000.0,
];

#[inline(always)]
fn alternating(coeffs: &[f64; 7], t2: f64) -> f64 {
    let x = -t2;
    coeffs.iter().rev().fold(0.0, |acc, &k| acc * x + k)
}

/// The coefficients `a = sin t / t`, `b = (1 - cos t)/t^2` of `Exp` at `t2 = t^2`,
/// and `c = (t - sin t)/t^3` of `J_r` when `with_c`.
#[inline(always)]
fn coefficients(t2: f64, with_c: bool) -> (f64, f64, f64) {
    if t2 < SERIES_T2 {
        let c = if with_c {
            alternating(&C_SERIES, t2)
        } else {
            0.0
        };
        (alternating(&A_SERIES, t2), alternating(&B_SERIES, t2), c)
    } else {
        let t = t2.sqrt();
        let (s, co) = t.sin_cos();
        let c = if with_c { (t - s) / (t2 * t) } else { 0.0 };
        (s / t, (1.0 - co) / t2, c)
    }
}

/// `I + p skew(phi) + q skew(phi)^2`, written out: `skew(phi)^2 = phi phi^T - |phi|^2 I`,
/// its diagonal summed from the two other squares (no cancellation), so that the
/// integration's inner loop does not pay two general 3 x 3 products per step.
#[inline(always)]
fn quadratic(phi: &Vector3<f64>, p: f64, q: f64) -> Matrix3<f64> {
    let (x, y, z) = (phi.x, phi.y, phi.z);
    let (xy, xz, yz) = (q * x * y, q * x * z, q * y * z);
    let (px, py, pz) = (p * x, p * y, p * z);
    Matrix3::new(
        1.0 - q * (y * y + z * z),
        xy - pz,
        xz + py,
        xy + pz,
        1.0 - q * (x * x + z * z),
        yz - px,
        xz - py,
        yz + px,
        1.0 - q * (x * x + y * y),
    )
}

/// Rotation matrix `Exp(phi)` (Rodrigues).
#[inline(always)]
pub fn exp(phi: &Vector3<f64>) -> Matrix3<f64> {
    let (a, b, _) = coefficients(phi.norm_squared(), false);
    quadratic(phi, a, b)
}

/// Rotation matrix `Exp(phi)` (Rodrigues), and the right Jacobian `J_r(phi)`
/// with `Exp(phi + d) ~= Exp(phi) Exp(J_r(phi) d)` for small `d`.
///
/// Below 0.2 rad the coefficients come from their Taylor series (exact to rounding
/// there), above from the closed forms.
#[inline(always)]
pub fn exp_and_right_jacobian(phi: &Vector3<f64>) -> (Matrix3<f64>, Matrix3<f64>) {
    let (a, b, c) = coefficients(phi.norm_squared(), true);
    (quadratic(phi, a, b), quadratic(phi, -b, c))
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
