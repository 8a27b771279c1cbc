//! Linear covariance analysis of the strapdown error model.

use nalgebra::{DMatrix, Matrix3, SMatrix};
use ndarray::{Array3, ArrayView2};

use super::model::{dmatrix, skew, Strapdown};
use crate::CoreError;

type Matrix9 = SMatrix<f64, 9, 9>;

/// The independent error sources, in the order of [`CovarianceBudget`]'s first axis.
pub const SOURCES: [&str; 4] = [
    "accelerometer calibration",
    "gyroscope calibration",
    "accelerometer noise",
    "gyroscope noise",
];

/// Navigation error variances per independent source.
#[derive(Debug, Clone)]
pub struct CovarianceBudget {
    /// (4, steps + 1, 9) variance of `[psi, dv, dp]` per source and time step.
    pub variance: Array3<f64>,
    /// (4, 9, 9) covariance of `[psi, dv, dp]` per source at the final time.
    pub covariance: Array3<f64>,
}

/// Exact discretisation `Q_d = int_0^dt Phi(s) Q Phi(s)^T ds` of white noise of
/// intensity `q` through the navigation block `f` of F. That block is nilpotent
/// (psi -> dv -> dp, `f^3 = 0`), so `Phi(s) = I + f s + f^2 s^2 / 2` and the
/// integral is a finite sum: `sum_ij f^i q f^jT dt^(i+j+1) / (i! j! (i+j+1))`.
/// It equals Van Loan's matrix exponential, without the exponential.
fn discrete_noise(powers: &[Matrix9; 3], q: &Matrix9, dt: f64) -> Matrix9 {
    const FACT: [f64; 3] = [1.0, 1.0, 2.0];
    let mut out = Matrix9::zeros();
    for (i, fi) in powers.iter().enumerate() {
        let left = fi * q;
        for (j, fj) in powers.iter().enumerate() {
            let p = (i + j + 1) as i32;
            let coef = dt.powi(p) / (FACT[i] * FACT[j] * f64::from(p));
            out += (left * fj.transpose()) * coef;
        }
    }
    (out + out.transpose()) * 0.5
}

/// Noise intensity of one kind on its navigation block, rotated to the nav frame.
fn noise_intensity(c: &Matrix3<f64>, psd: &Matrix3<f64>, at: usize) -> Matrix9 {
    let mut q = Matrix9::zeros();
    q.fixed_view_mut::<3, 3>(at, at)
        .copy_from(&(c * psd * c.transpose()));
    q
}

/// What one step does to each source: the transitions of the two calibration
/// sub-states and of the navigation states, and the discretised noise of each kind.
struct Step {
    phi_acc: DMatrix<f64>,
    phi_gyr: DMatrix<f64>,
    phi9: Matrix9,
    qa: Matrix9,
    qg: Matrix9,
}

/// Transition over one step: `exp(F dt)`, a cubic since F^4 = 0
/// (dtheta -> psi -> dv -> dp).
fn transition(f: &DMatrix<f64>, dt: f64) -> DMatrix<f64> {
    let n = f.nrows();
    let fdt = f * dt;
    let f2 = &fdt * &fdt;
    let f3 = &f2 * &fdt;
    DMatrix::identity(n, n) + &fdt + f2 / 2.0 + f3 / 6.0
}

/// The error sources of a budget: calibration covariances and white-noise PSDs.
#[derive(Debug, Clone, Copy)]
pub struct ErrorSources<'a> {
    /// (na, na) covariance of the accelerometer calibration error (na = 4 Na).
    pub cov_a: ArrayView2<'a, f64>,
    /// (ng, ng) covariance of the gyroscope calibration error.
    pub cov_g: ArrayView2<'a, f64>,
    /// (3, 3) PSD of the accelerometer white noise, body frame ((m/s^2)^2/Hz).
    pub psd_a: ArrayView2<'a, f64>,
    /// (3, 3) PSD of the gyroscope white noise, body frame ((rad/s)^2/Hz).
    pub psd_g: ArrayView2<'a, f64>,
}

/// Variance growth of the navigation errors, source by source.
///
/// The calibration errors `dtheta_a ~ N(0, sources.cov_a)` (na = 4 Na) and
/// `dtheta_g ~ N(0, cov_g)` are constant over the run; the white noise of each
/// kind has the (3, 3) power spectral density `psd_a`, `psd_g` on the
/// compensated input axes (body frame). The navigation errors start at zero.
/// Each of the four sources ([`SOURCES`]) is propagated on its own (they are
/// independent, so their variances add) with F(t) evaluated at mid-step
/// (`(step + 1/2) dt`), over `steps` steps of `dt` seconds.
pub fn covariance_budget(
    model: &Strapdown,
    sources: &ErrorSources<'_>,
    dt: f64,
    steps: usize,
) -> Result<CovarianceBudget, CoreError> {
    let ErrorSources {
        cov_a,
        cov_g,
        psd_a,
        psd_g,
    } = *sources;
    let (na, ng) = (model.na(), model.ng());
    let cov_a = dmatrix("cov_a", cov_a, (Some(na), Some(na)))?;
    let cov_g = dmatrix("cov_g", cov_g, (Some(ng), Some(ng)))?;
    let psd_a = dmatrix("psd_a", psd_a, (Some(3), Some(3)))?;
    let psd_g = dmatrix("psd_g", psd_g, (Some(3), Some(3)))?;
    let psd_a = Matrix3::from_fn(|i, j| psd_a[(i, j)]);
    let psd_g = Matrix3::from_fn(|i, j| psd_g[(i, j)]);
    if !(dt.is_finite() && dt > 0.0) {
        return Err(CoreError::Parameter(format!(
            "dt must be finite and > 0 s; got {dt}"
        )));
    }
    if steps == 0 {
        return Err(CoreError::Parameter("steps must be >= 1".to_string()));
    }
    let size = 9 + na + ng;
    // Each calibration source lives on the navigation states plus its own
    // parameters (the other kind's rows stay zero), the noise sources on the
    // navigation states alone: propagating the sub-blocks is exact.
    let gyr_idx: Vec<usize> = (0..9).chain(9 + na..size).collect();
    let mut p_acc = DMatrix::zeros(9 + na, 9 + na);
    p_acc.view_mut((9, 9), (na, na)).copy_from(&cov_a);
    let mut p_gyr = DMatrix::zeros(9 + ng, 9 + ng);
    p_gyr.view_mut((9, 9), (ng, ng)).copy_from(&cov_g);
    let mut p_noise = [Matrix9::zeros(), Matrix9::zeros()];

    // The navigation block of F is constant: [f_n x] psi -> dv, dv -> dp.
    let mut f9 = Matrix9::zeros();
    f9.fixed_view_mut::<3, 3>(3, 0).copy_from(&skew(&model.f_n));
    f9.fixed_view_mut::<3, 3>(6, 3).fill_with_identity();
    let powers = [Matrix9::identity(), f9, f9 * f9];

    let mut variance = Array3::zeros((4, steps + 1, 9));
    let rotating = model.rotating();
    let mut step_model: Option<Step> = None;
    for step in 0..steps {
        if rotating || step_model.is_none() {
            let tm = (step as f64 + 0.5) * dt;
            let phi = transition(&model.error_dynamics(tm), dt);
            let phi_acc = phi.view((0, 0), (9 + na, 9 + na)).into_owned();
            let phi_gyr = phi.select_rows(&gyr_idx).select_columns(&gyr_idx);
            let phi9 = Matrix9::from_fn(|i, j| phi[(i, j)]);
            let c = model.c(tm);
            let qa = discrete_noise(&powers, &noise_intensity(&c, &psd_a, 3), dt);
            let qg = discrete_noise(&powers, &noise_intensity(&c, &psd_g, 0), dt);
            step_model = Some(Step {
                phi_acc,
                phi_gyr,
                phi9,
                qa,
                qg,
            });
        }
        let Step {
            phi_acc,
            phi_gyr,
            phi9,
            qa,
            qg,
        } = step_model.as_ref().expect("set above");
        p_acc = phi_acc * &p_acc * phi_acc.transpose();
        p_gyr = phi_gyr * &p_gyr * phi_gyr.transpose();
        p_noise[0] = phi9 * p_noise[0] * phi9.transpose() + qa;
        p_noise[1] = phi9 * p_noise[1] * phi9.transpose() + qg;
        for j in 0..9 {
            variance[[0, step + 1, j]] = p_acc[(j, j)];
            variance[[1, step + 1, j]] = p_gyr[(j, j)];
            variance[[2, step + 1, j]] = p_noise[0][(j, j)];
            variance[[3, step + 1, j]] = p_noise[1][(j, j)];
        }
    }
    let mut covariance = Array3::zeros((4, 9, 9));
    for i in 0..9 {
        for j in 0..9 {
            covariance[[0, i, j]] = p_acc[(i, j)];
            covariance[[1, i, j]] = p_gyr[(i, j)];
            covariance[[2, i, j]] = p_noise[0][(i, j)];
            covariance[[3, i, j]] = p_noise[1][(i, j)];
        }
    }
    Ok(CovarianceBudget {
        variance,
        covariance,
    })
}
