//! The series branch of `exp_and_right_jacobian`: below 0.2 rad the
//! coefficients a = sin t / t, b = (1 - cos t) / t^2, c = (t - sin t) / t^3 come
//! from their Taylor series. Compared here with the series one order longer,
//! evaluated in the same arithmetic: the two differ by the next term, at most
//! t^4 / 120 <= 1e-18 times |skew(phi)| <= 1e-4, so anything above rounding is a
//! wrong coefficient. Rounding is judged entry by entry: a few ulps of the
//! identity on the diagonal, a few ulps of the small terms (k a + k^2 b, ~t) off
//! it, where a wrong c (multiplying k^2, entries ~t^2) shows first.

use nalgebra::{Matrix3, Vector3};

use super::*;

fn reference(phi: &Vector3<f64>) -> (Matrix3<f64>, Matrix3<f64>) {
    let t2 = phi.norm_squared();
    let t4 = t2 * t2;
    let a = 1.0 - t2 / 6.0 + t4 / 120.0;
    let b = 0.5 - t2 / 24.0 + t4 / 720.0;
    let c = 1.0 / 6.0 - t2 / 120.0 + t4 / 5040.0;
    let k = skew(phi);
    let k2 = k * k;
    let id = Matrix3::identity();
    (id + k * a + k2 * b, id - k * b + k2 * c)
}

#[test]
fn small_angles_match_the_longer_series_to_rounding() {
    let dir = Vector3::new(0.48, -0.6, 0.64); // unit
    for t in [0.0, 1e-7, 1e-6, 3e-5, 9.9e-5] {
        let phi = dir * t;
        let (r, jr) = exp_and_right_jacobian(&phi);
        let (r_ref, jr_ref) = reference(&phi);
        for (name, m, m_ref) in [("Exp", r, r_ref), ("J_r", jr, jr_ref)] {
            for i in 0..3 {
                for j in 0..3 {
                    let id = if i == j { 1.0 } else { 0.0 };
                    let tol = 8.0 * f64::EPSILON * (id + (m_ref[(i, j)] - id).abs());
                    let err = (m[(i, j)] - m_ref[(i, j)]).abs();
                    assert!(
                        err <= tol,
                        "t {t}: {name}[{i}, {j}] off by {err:e} > {tol:e}"
                    );
                }
            }
        }
    }
}

/// The closed forms, as an independent reference where they are accurate.
fn closed(phi: &Vector3<f64>) -> (Matrix3<f64>, Matrix3<f64>) {
    let t2 = phi.norm_squared();
    let t = t2.sqrt();
    let (s, co) = t.sin_cos();
    let (a, b, c) = (s / t, (1.0 - co) / t2, (t - s) / (t2 * t));
    let k = skew(phi);
    let k2 = k * k;
    let id = Matrix3::identity();
    (id + k * a + k2 * b, id - k * b + k2 * c)
}

#[test]
fn the_series_matches_the_closed_form_over_its_band() {
    // The closed forms lose digits to cancellation at small angles: 1 - cos t carries
    // an absolute error of about eps, so b is off by ~2 eps / t^2 relative, and b
    // multiplies skew(phi) (entries <= t): ~2 eps / t; c's (t - sin t) / t^3 is off by
    // ~eps / t^2 relative and multiplies skew^2 (entries <= t^2). Above the threshold
    // the closed form is what is used: both sides agree to rounding there.
    let dir = Vector3::new(0.0, 0.6, -0.8);
    for t in [1e-3, 1e-2, 0.05, 0.1, 0.15, 0.199_999, 0.2, 0.200_001, 0.3] {
        let phi = dir * t;
        let (r, jr) = exp_and_right_jacobian(&phi);
        let (r_ref, jr_ref) = closed(&phi);
        let tol = 4.0 * f64::EPSILON / t + 4.0 * f64::EPSILON;
        assert!(
            (r - r_ref).abs().max() <= tol,
            "t {t}: {:e}",
            (r - r_ref).abs().max()
        );
        assert!(
            (jr - jr_ref).abs().max() <= tol,
            "t {t}: {:e}",
            (jr - jr_ref).abs().max()
        );
        assert_eq!(exp(&phi), r, "t {t}: exp and exp_and_right_jacobian differ");
    }
}
