//! The rest fit: bias `b_g` (and g-sensitivity `S_g`) of the gyroscope from
//! its rest means, `w_k = b + S a_k`, weighted by the samples of each rest, with
//! the covariance of both.

use nalgebra::{DMatrix, Matrix3, Vector3};
use ndarray::{Array2, ArrayView1, ArrayView2};

use super::row;
use crate::CoreError;

/// Whether, and why not, the g-sensitivity was estimated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GSensitivityStatus {
    /// Estimated from the rests.
    Estimated,
    /// Asked for, but the rests do not span enough gravity directions (or are fewer than 6).
    Undetermined,
    /// Not asked for.
    Off,
}

impl GSensitivityStatus {
    /// One word: `estimated`, `undetermined` or `off`.
    pub fn name(&self) -> &'static str {
        match self {
            GSensitivityStatus::Estimated => "estimated",
            GSensitivityStatus::Undetermined => "undetermined",
            GSensitivityStatus::Off => "off",
        }
    }
}

/// Bias (and S_g) of the gyroscope from its rest means.
#[derive(Debug, Clone)]
pub struct RestFit {
    /// `b_g` (raw units).
    pub b: Vector3<f64>,
    /// Covariance of `b_g` (3 x 3).
    pub b_covariance: Matrix3<f64>,
    /// `S_g` (raw units per m/s^2), when estimated.
    pub s: Option<Matrix3<f64>>,
    /// Covariance of `vec(S_g)` row by row (9 x 9), when estimated.
    pub s_covariance: Option<DMatrix<f64>>,
    /// Residual of each rest mean (G, 3), raw units.
    pub residuals: Array2<f64>,
    /// Joint covariance (12 x 12) of `[b (3), vec(S) (9)]` (S rows zero when not fitted).
    pub joint_covariance: DMatrix<f64>,
    /// Whether S_g was estimated.
    pub status: GSensitivityStatus,
}

/// Bias (and S_g) from the rest means `means` (G, 3) with `counts` (G,) samples and
/// specific force `accel_means` (G, 3) m/s^2: `w_k = b + S a_k`, weighted by samples.
///
/// The variance of one sample-weight is estimated from the residuals (so bias
/// drift and the horizontal Earth rate, which scatter the rests beyond the white
/// noise, are in the uncertainty). S_g is estimated when asked for and the rests
/// determine it (6 or more, spanning the gravity directions).
pub fn rest_fit(
    means: ArrayView2<'_, f64>,
    counts: ArrayView1<'_, f64>,
    accel_means: ArrayView2<'_, f64>,
    estimate_s: bool,
) -> Result<RestFit, CoreError> {
    let k = means.nrows();
    if means.ncols() != 3 || accel_means.dim() != (k, 3) || counts.len() != k {
        return Err(CoreError::Shape(format!(
            "means and accel_means must be (G, 3), counts (G,); got {:?}, {:?}, {}",
            means.dim(),
            accel_means.dim(),
            counts.len()
        )));
    }
    if k == 0 || counts.iter().any(|&c| !(c.is_finite() && c > 0.0)) {
        return Err(CoreError::Parameter(
            "the rest fit needs at least one rest, each with a positive sample count".to_string(),
        ));
    }
    let mut joint = DMatrix::zeros(12, 12);
    let status = if estimate_s {
        GSensitivityStatus::Undetermined
    } else {
        GSensitivityStatus::Off
    };
    if estimate_s && k >= 6 {
        let scaled = DMatrix::from_fn(k, 4, |i, c| {
            let d = if c < 3 { accel_means[[i, c]] } else { 1.0 };
            d * counts[i].sqrt()
        });
        let norms: Vec<f64> = (0..4).map(|c| scaled.column(c).norm()).collect();
        let unit = DMatrix::from_fn(k, 4, |i, c| scaled[(i, c)] / norms[c]);
        let sv = unit.svd(false, false).singular_values;
        if sv.min() > 1e-3 * sv.max() {
            let rhs = DMatrix::from_fn(k, 3, |i, c| means[[i, c]] * counts[i].sqrt());
            let svd = scaled.clone().svd(true, true);
            let coef = svd
                .solve(&rhs, 0.0)
                .map_err(|e| CoreError::Parameter(format!("rest fit: {e}")))?; // (4, 3)
            let mut res = Array2::zeros((k, 3));
            let mut s2 = Vector3::zeros();
            for i in 0..k {
                for c in 0..3 {
                    let pred = (0..3)
                        .map(|j| accel_means[[i, j]] * coef[(j, c)])
                        .sum::<f64>()
                        + coef[(3, c)];
                    let r = means[[i, c]] - pred;
                    res[[i, c]] = r;
                    s2[c] += counts[i] * r * r;
                }
            }
            s2 /= (k - 4) as f64;
            let inv = (scaled.transpose() * &scaled)
                .try_inverse()
                .ok_or_else(|| CoreError::Parameter("rest fit: singular design".to_string()))?;
            let mut cov_s = DMatrix::zeros(9, 9);
            for i in 0..3 {
                let idx = [3 + 3 * i, 4 + 3 * i, 5 + 3 * i, i];
                for a in 0..4 {
                    for b in 0..4 {
                        joint[(idx[a], idx[b])] = s2[i] * inv[(a, b)];
                        if a < 3 && b < 3 {
                            cov_s[(3 * i + a, 3 * i + b)] = s2[i] * inv[(a, b)];
                        }
                    }
                }
            }
            let b = Vector3::new(coef[(3, 0)], coef[(3, 1)], coef[(3, 2)]);
            let s = Matrix3::from_fn(|i, j| coef[(j, i)]);
            return Ok(RestFit {
                b,
                b_covariance: Matrix3::from_diagonal(&(s2 * inv[(3, 3)])),
                s: Some(s),
                s_covariance: Some(cov_s),
                residuals: res,
                joint_covariance: joint,
                status: GSensitivityStatus::Estimated,
            });
        }
    }
    let total: f64 = counts.sum();
    let mut b = Vector3::zeros();
    for i in 0..k {
        b += row(&means, i) * counts[i];
    }
    b /= total;
    let mut res = Array2::zeros((k, 3));
    let mut s2 = Vector3::zeros();
    for i in 0..k {
        for c in 0..3 {
            let r = means[[i, c]] - b[c];
            res[[i, c]] = r;
            s2[c] += counts[i] * r * r;
        }
    }
    s2 /= (k.max(2) - 1) as f64;
    let cov_b = Matrix3::from_diagonal(&(s2 / total));
    joint.view_mut((0, 0), (3, 3)).copy_from(&cov_b);
    Ok(RestFit {
        b,
        b_covariance: cov_b,
        s: None,
        s_covariance: None,
        residuals: res,
        joint_covariance: joint,
        status,
    })
}
