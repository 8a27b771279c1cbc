//! Accelerometer calibration without known orientations.
//!
//! Model, raw from true: `r = M a + b` with `M` lower triangular. The body frame
//! is fixed by convention (x along the accelerometer's x axis, y in the plane of
//! its x and y axes), which removes the three rotations that unknown orientations
//! leave undetermined. Parameters
//! `theta = [m11, m21, m22, m31, m32, m33, b1, b2, b3]`.
//!
//! At rest `|a| = g`, whatever the orientation. To first order in the noise the
//! maximum-likelihood fit with the orientations as nuisance parameters is the fit
//! of the norm residual `e_k = |M^-1 (r_k - b)| - g` weighted by its variance
//! `v^T S_k v`, `v = M^-T u_k`, `u_k = a_k/|a_k|` (noise across the gravity
//! direction is absorbed by the unknown orientation), so the Fisher information
//! of the 9 parameters is `J^T J` of the whitened residuals.

use crate::models::rows::AffineRows;
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use ndarray::{ArrayView2, ArrayView3};

use super::lm::{covariance_scale, fisher_covariance, levenberg_marquardt};
use super::model::AccelModel;
use crate::CoreError;

/// The accelerometer fit.
#[derive(Debug, Clone)]
pub struct AccelFit {
    /// The 9 parameters at the optimum.
    pub theta: Vec<f64>,
    /// Inverse Fisher information (9 x 9, row-major), `None` if singular.
    pub covariance: Option<Vec<f64>>,
    /// Norm residual per rest, `|a_k| - g` (units of `g`).
    pub residuals: Vec<f64>,
    /// Standard deviation of each norm residual from the noise model.
    pub residual_std: Vec<f64>,
    /// Sum of squared whitened residuals.
    pub chi2: f64,
    /// Accepted Levenberg-Marquardt steps.
    pub iterations: usize,
    /// Degrees of freedom of the chi-square, rests - 9.
    pub dof: usize,
    /// The gravity norm fitted to (units of `a`).
    pub g: f64,
    /// Factor to apply to `covariance` ([`covariance_scale`]: 1 unless chi2 is too large).
    pub covariance_scale: f64,
}

impl AccelFit {
    /// The model at the optimum.
    pub fn model(&self) -> Result<AccelModel, CoreError> {
        AccelModel::from_params(&self.theta)
    }
}

/// The norm residuals at one parameter vector.
struct Evaluation {
    /// Whitened residuals (K,).
    whitened: DVector<f64>,
    /// Their Jacobian (K, 9), the weights held fixed (as Gauss-Newton does).
    jacobian: DMatrix<f64>,
    /// Raw norm residuals `|a_k| - g`.
    raw: Vec<f64>,
    /// Their std from the noise model.
    std: Vec<f64>,
}

fn residuals_and_jacobian(
    theta: &DVector<f64>,
    means: &[Vector3<f64>],
    covs: &[Matrix3<f64>],
    g: f64,
) -> Result<Evaluation, CoreError> {
    let Ok(model) = AccelModel::from_params(theta.as_slice()) else {
        return Err(CoreError::Parameter("M became singular".to_string()));
    };
    let minv = model.m_inverse();
    let k = means.len();
    let mut r = DVector::zeros(k);
    let mut j = DMatrix::zeros(k, 9);
    let mut raw = Vec::with_capacity(k);
    let mut std = Vec::with_capacity(k);
    for (row, (mean, cov)) in means.iter().zip(covs).enumerate() {
        let a = model.compensate(mean);
        let n = a.norm();
        let u = a / n;
        let v = minv.transpose() * u;
        let s = (v.transpose() * cov * v)[(0, 0)].max(1e-300).sqrt();
        raw.push(n - g);
        std.push(s);
        r[row] = (n - g) / s;
        for (c, &(i, jj)) in AccelModel::M_ENTRIES.iter().enumerate() {
            j[(row, c)] = -v[i] * a[jj] / s;
        }
        for i in 0..3 {
            j[(row, 6 + i)] = -v[i] / s;
        }
    }
    Ok(Evaluation {
        whitened: r,
        jacobian: j,
        raw,
        std,
    })
}

/// Fit the 9 parameters from rest means.
///
/// `means` (K, 3): mean raw output of each rest; `mean_cov` (K, 3, 3): the
/// covariance of each mean (sample covariance / samples); `g`: the gravity norm
/// in the units `a` is wanted in; `theta0`: initial guess (e.g. an ellipsoid fit).
pub fn fit_accelerometer(
    means: ArrayView2<'_, f64>,
    mean_cov: ArrayView3<'_, f64>,
    g: f64,
    theta0: &[f64],
    max_iterations: usize,
) -> Result<AccelFit, CoreError> {
    let k = means.nrows();
    if means.ncols() != 3 || mean_cov.dim() != (k, 3, 3) || theta0.len() != 9 {
        return Err(CoreError::Shape(format!(
            "means must be (K, 3), mean_cov (K, 3, 3) and theta0 (9,); got {:?}, {:?}, {}",
            means.dim(),
            mean_cov.dim(),
            theta0.len()
        )));
    }
    if k < 9 {
        return Err(CoreError::NotEnoughData(format!(
            "found {k} rests; the 9 accelerometer parameters need at least 9, 15 or more recommended"
        )));
    }
    if !(g.is_finite() && g > 0.0) {
        return Err(CoreError::Parameter(format!("g must be positive; got {g}")));
    }
    let ms: Vec<Vector3<f64>> = (0..k)
        .map(|i| Vector3::new(means[[i, 0]], means[[i, 1]], means[[i, 2]]))
        .collect();
    let cs: Vec<Matrix3<f64>> = (0..k)
        .map(|i| Matrix3::from_fn(|a, b| mean_cov[[i, a, b]]))
        .collect();
    if ms.iter().any(|v| !v.iter().all(|x| x.is_finite()))
        || cs.iter().any(|c| !c.iter().all(|x| x.is_finite()))
    {
        return Err(CoreError::Parameter(
            "rest means and covariances must be finite".to_string(),
        ));
    }
    let res = levenberg_marquardt(DVector::from_column_slice(theta0), max_iterations, |th| {
        residuals_and_jacobian(th, &ms, &cs, g).map(|e| (e.whitened, e.jacobian))
    })?;
    let Evaluation { raw, std, .. } = residuals_and_jacobian(&res.theta, &ms, &cs, g)?;
    let covariance = fisher_covariance(&res.jacobian).map(|c| c.transpose().as_slice().to_vec());
    Ok(AccelFit {
        theta: res.theta.as_slice().to_vec(),
        covariance,
        residuals: raw,
        residual_std: std,
        chi2: res.cost,
        iterations: res.iterations,
        dof: k - 9,
        g,
        covariance_scale: covariance_scale(res.cost, k - 9),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{Array2, Array3};

    fn directions(k: usize) -> Vec<Vector3<f64>> {
        // A Fibonacci sphere: well spread, deterministic.
        let ga = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        (0..k)
            .map(|i| {
                let z = 1.0 - 2.0 * (i as f64 + 0.5) / k as f64;
                let r = (1.0 - z * z).sqrt();
                Vector3::new(r * (ga * i as f64).cos(), r * (ga * i as f64).sin(), z)
            })
            .collect()
    }

    #[test]
    fn recovers_exact_parameters_from_noise_free_rests_in_counts() {
        let truth = [1670.0, 12.0, 1655.0, -8.0, 20.0, 1690.0, 35.0, -60.0, 110.0];
        let model = AccelModel::from_params(&truth).unwrap();
        let g = 9.81;
        let dirs = directions(18);
        let mut means = Array2::zeros((18, 3));
        for (i, d) in dirs.iter().enumerate() {
            let r = model.forward(&(d * g));
            for c in 0..3 {
                means[[i, c]] = r[c];
            }
        }
        let mut cov = Array3::zeros((18, 3, 3));
        for i in 0..18 {
            for c in 0..3 {
                cov[[i, c, c]] = 4.0;
            }
        }
        let theta0 = [1600.0, 0.0, 1600.0, 0.0, 0.0, 1600.0, 0.0, 0.0, 0.0];
        let fit = fit_accelerometer(means.view(), cov.view(), g, &theta0, 200).unwrap();
        for (e, t) in fit.theta.iter().zip(truth) {
            assert!((e - t).abs() < 1e-6 * t.abs().max(1.0), "{e} vs {t}");
        }
        assert!(fit.chi2 < 1e-12);
        assert!(fit.covariance.is_some());
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let theta = DVector::from_vec(vec![1.02, 0.01, 0.98, -0.02, 0.015, 1.01, 0.1, -0.2, 0.05]);
        let ms: Vec<Vector3<f64>> = directions(10).iter().map(|d| d * 9.7).collect();
        let cs = vec![Matrix3::identity() * 1e-4; 10];
        // The analytic Jacobian holds the weights fixed, as Gauss-Newton does.
        let Evaluation {
            jacobian: j, std, ..
        } = residuals_and_jacobian(&theta, &ms, &cs, 9.81).unwrap();
        for p in 0..9 {
            let h = 1e-7;
            let mut tp = theta.clone();
            tp[p] += h;
            let mut tm = theta.clone();
            tm[p] -= h;
            let rp = residuals_and_jacobian(&tp, &ms, &cs, 9.81).unwrap().raw;
            let rm = residuals_and_jacobian(&tm, &ms, &cs, 9.81).unwrap().raw;
            for k in 0..10 {
                let fd = (rp[k] - rm[k]) / (2.0 * h) / std[k];
                assert!(
                    (fd - j[(k, p)]).abs() < 1e-5 * (1.0 + fd.abs()),
                    "{fd} {}",
                    j[(k, p)]
                );
            }
        }
    }

    #[test]
    fn too_few_rests_is_refused_with_the_count() {
        let means = Array2::<f64>::ones((7, 3));
        let cov = Array3::<f64>::ones((7, 3, 3));
        let err = fit_accelerometer(means.view(), cov.view(), 9.81, &[1.0; 9], 10).unwrap_err();
        assert!(err.to_string().contains("found 7 rests"));
    }
}

#[cfg(test)]
mod refusal_tests;
