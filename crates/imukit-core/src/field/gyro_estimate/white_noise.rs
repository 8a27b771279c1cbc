//! What the gyroscope samples' white noise does to each motion's rotation, exactly as
//! the integrator ([`super::super::gyro::integrate_motion`]) sees it.
//!
//! Step j turns by `Exp(phi_j)` with `phi_j = dt/2 (w_j + w_{j+1}) + dt^2/12 w_j x w_{j+1}`
//! and `w = T y`, so a sample's noise `dy_i` enters the two steps around it:
//! `d phi_{i-1} = (dt/2 I + c [w_{i-1}]x) T dy_i` and `d phi_i = (dt/2 I - c [w_{i+1}]x) T dy_i`
//! (`c = dt^2/12`). Step j's perturbation moves the end rotation's right perturbation by
//! `R^T R_j J_r(phi_j) d phi_j` (`R_j` the rotation after step j), so sample i's
//! coefficient `A_i` is the sum of its two terms, and with independent samples of
//! covariance `Q` the end rotation's covariance is `R^T (sum_i A_i Q A_i^T) R`. The
//! trapezoid gives the motion's two end samples half the weight of the others, and the
//! anisotropy of `T Q T^T` is kept: the isotropic `w_var sum dt^2` in each motion's sigma
//! is good enough for a weight, not for the covariance.

use nalgebra::Matrix3;
use ndarray::{ArrayView1, ArrayView2};

use super::super::so3::{exp_and_right_jacobian, skew};
use super::row;

/// Covariance (3 x 3, rad^2) of the right perturbation of the rotation over samples
/// `start..=end` of the rate `T y` (`t` (n,) s, `y` (n, 3) raw, `tm` = T rad/s per raw
/// unit), from independent noise of covariance `q` (3 x 3, raw units^2) on each sample.
pub(super) fn rotation_noise(
    t: &ArrayView1<'_, f64>,
    y: &ArrayView2<'_, f64>,
    tm: &Matrix3<f64>,
    q: &Matrix3<f64>,
    start: usize,
    end: usize,
) -> Matrix3<f64> {
    let qw = tm * q * tm.transpose();
    let mut r = Matrix3::<f64>::identity();
    let mut sum = Matrix3::<f64>::zeros();
    // Sample j's coefficient from the step before it, waiting for the step after it.
    let mut pending: Matrix3<f64> = Matrix3::zeros();
    let mut w0 = tm * row(y, start);
    for j in start..end {
        let w1 = tm * row(y, j + 1);
        let dt = t[j + 1] - t[j];
        let c = dt * dt / 12.0;
        let phi = (w0 + w1) * (0.5 * dt) + w0.cross(&w1) * c;
        let (e, jr) = exp_and_right_jacobian(&phi);
        r *= e;
        let rj = r * jr;
        let half = Matrix3::<f64>::identity() * (0.5 * dt);
        let a: Matrix3<f64> = pending + rj * (half - skew(&w1) * c);
        sum += a * qw * a.transpose();
        pending = rj * (half + skew(&w0) * c);
        w0 = w1;
    }
    sum += pending * qw * pending.transpose();
    r.transpose() * sum * r
}
