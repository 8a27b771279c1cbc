//! The whole field gyroscope estimate, covariance included, in one call.
//!
//! 1. Bias `b_g` (and g-sensitivity `S_g`) from the rest means ([`rest_fit`]):
//!    `w_k = b + S a_k`, weighted by the samples of each rest.
//! 2. `T = M_g^-1` from the rotations between rests ([`super::gyro`]), started from
//!    the given unit's scale or, without one, from a coarse log search of an
//!    isotropic scale; motions far outside the robust spread of the others are
//!    dropped once; a given unit that does not fit at all is replaced by the
//!    search; with the Earth rate removed, the rests and rotations are redone
//!    once with the fitted `M_g`.
//! 3. The covariance of `vec(M_g)`: the sandwich `(J^T J)^-1 J^T C J (J^T J)^-1`
//!    (consecutive motions share a rest's gravity direction, so their residuals
//!    are correlated through `C`; `C` holds only each motion's own noise, not the
//!    rest fit's share of its `sigma`), plus the accelerometer fit's covariance and
//!    the rest fit's covariance, each propagated through the fit's gain
//!    `-(J^T J)^-1 J^T dr/dp`.

use crate::models::rows::AffineRows;
use nalgebra::{DMatrix, DVector, Matrix3, SMatrix, Vector3};
use ndarray::{Array2, ArrayView1, ArrayView2};

use super::gyro::{fit_gyroscope, rest_parameter_jacobian, GyroFit, Motions};
use super::lm::covariance_scale;
use super::model::AccelModel;
use super::so3::skew;
use crate::CoreError;

#[cfg(test)]
mod delta_method;
mod rest_fit;
#[cfg(test)]
mod tests;
mod white_noise;

pub use rest_fit::{drift_rate, rest_fit, student_t_975, GSensitivityStatus, RestFit, RestNoise};

fn row(a: &ArrayView2<'_, f64>, i: usize) -> Vector3<f64> {
    Vector3::new(a[[i, 0]], a[[i, 1]], a[[i, 2]])
}

/// The rests and the motions between them, as the estimate needs them.
pub struct GyroRests<'a> {
    /// Raw gyroscope mean of each rest (G, 3).
    pub means: ArrayView2<'a, f64>,
    /// Samples in each rest (G,).
    pub counts: ArrayView1<'a, f64>,
    /// Pooled covariance of one raw gyroscope sample at rest (3, 3).
    pub sample_covariance: ArrayView2<'a, f64>,
    /// Raw accelerometer mean of each rest (G, 3).
    pub accel_means: ArrayView2<'a, f64>,
    /// Pooled covariance of one raw accelerometer sample at rest (3, 3).
    pub accel_sample_covariance: ArrayView2<'a, f64>,
    /// Candidate motion between rests g and g + 1 (G - 1, 2): its first and last sample.
    pub spans: &'a [(usize, usize)],
    /// Whether each candidate motion may be used (no gap or saturation inside), (G - 1,).
    pub usable: &'a [bool],
}

/// The accelerometer fit the estimate builds on.
pub struct AccelInput<'a> {
    /// The fitted accelerometer.
    pub model: &'a AccelModel,
    /// Its unscaled inverse Fisher information (9 x 9) over the model's parameters.
    pub fisher_covariance: &'a DMatrix<f64>,
    /// The factor applied to it.
    pub covariance_scale: f64,
    /// The gravity norm it was fitted to, m/s^2.
    pub g: f64,
}

/// Choices of the estimate.
#[derive(Debug, Clone)]
pub struct GyroOptions {
    /// rad/s per raw unit of the given unit, or `None` to find the scale from the data.
    pub unit_scale: Option<f64>,
    /// Estimate S_g when the rests determine it.
    pub g_sensitivity: bool,
    /// `Omega sin(latitude) / g` (rad/s per m/s^2) to remove the vertical Earth rate,
    /// or `None` to leave it.
    pub earth_rate_gain: Option<f64>,
    /// Levenberg-Marquardt iterations per fit.
    pub max_iterations: usize,
    /// Noise terms of the gyroscope in rad/s (an Allan file's), for the rest fit's
    /// covariance; `None` takes it from the scatter of the rests.
    pub noise: Option<RestNoise>,
}

/// The field gyroscope estimate.
#[derive(Debug, Clone)]
pub struct GyroEstimate {
    /// `M_g` (raw units per rad/s).
    pub m: Matrix3<f64>,
    /// Covariance of `vec(M_g)` row by row (9 x 9), NaN when undetermined.
    pub m_covariance: DMatrix<f64>,
    /// The rest fit (b_g, S_g and their covariance) at the final `M_g`.
    pub rest: RestFit,
    /// Which candidate motions were used (G - 1,).
    pub used: Vec<bool>,
    /// Residual of each used motion (K, 2), rad.
    pub motion_residuals: Array2<f64>,
    /// Standard deviation of each residual component (K,), rad.
    pub motion_sigma: Vec<f64>,
    /// Angle between the gravity directions at the two ends of each used motion (K,), rad.
    pub motion_angles: Vec<f64>,
    /// Total rotation about each body axis over the used motions, rad.
    pub turned: Vector3<f64>,
    /// Sum of squared whitened motion residuals.
    pub chi2: f64,
    /// Degrees of freedom, 2K - 9.
    pub dof: usize,
    /// Factor applied to the Fisher part of the covariance.
    pub covariance_scale: f64,
    /// Condition number of the whitened motion Jacobian (infinite when not finite).
    pub condition_number: f64,
    /// With a given unit that does not fit the rotations: the scale the search found (rad/s per raw unit).
    pub unit_mismatch_scale: Option<f64>,
    /// The pieces of the covariance, for checking it: see [`CovarianceParts`].
    pub parts: CovarianceParts,
}

/// What the covariance of `vec(M_g)` is assembled from, at the final fit.
#[derive(Debug, Clone)]
pub struct CovarianceParts {
    /// Unscaled inverse Fisher information `(J^T J)^-1` of `vec(T)`, `None` if singular.
    pub fisher_covariance: Option<DMatrix<f64>>,
    /// Whitened motion Jacobian `J` (2K, 9) with respect to `vec(T)`.
    pub jacobian: DMatrix<f64>,
    /// Whitened motion Jacobian (2K, 12) with respect to the rest fit's `[b, vec(S)]`.
    pub rest_jacobian: DMatrix<f64>,
    /// Rotation of each used motion, body at the end relative to the start.
    pub rotations: Vec<Matrix3<f64>>,
    /// Tangent basis (rows e1, e2) of each motion's residual.
    pub bases: Vec<SMatrix<f64, 2, 3>>,
    /// Covariance (rad^2) of each used motion's rotation from the gyroscope samples' white
    /// noise (right perturbation, end frame), as the sandwich's `C` uses it.
    pub rotation_noise: Vec<Matrix3<f64>>,
    /// Covariance of `vec(T)` (9 x 9) before the change to `vec(M_g)`.
    pub t_covariance: DMatrix<f64>,
}

struct Prepared {
    rest: RestFit,
    y: Array2<f64>,
    sigma: DVector<f64>,
}

/// The used motions: gravity direction at each end, sample span.
struct UsedMotions {
    u_from: Array2<f64>,
    u_to: Array2<f64>,
    spans: Vec<(usize, usize)>,
}

struct Problem<'a> {
    t: ArrayView1<'a, f64>,
    gyro: ArrayView2<'a, f64>,
    /// Calibrated specific force (n, 3), m/s^2.
    accel: Array2<f64>,
    rests: &'a GyroRests<'a>,
    opts: &'a GyroOptions,
    /// Calibrated specific force of each rest (G, 3), m/s^2.
    accel_means: Array2<f64>,
    /// Gravity direction of each rest (unit, body frame).
    u_rest: Vec<Vector3<f64>>,
    /// Variance of each rest's gravity direction per tangent axis (G,), rad^2.
    direction_variance: Vec<f64>,
}

impl Problem<'_> {
    /// Rest fit with the Earth rate removed through `m_g0`, the corrected rate `y`
    /// and the residual std of each used motion.
    fn prepare(&self, m_g0: &Matrix3<f64>, used: &[bool]) -> Result<Prepared, CoreError> {
        let r = self.rests;
        // Noise terms are input-referred (rad/s): axis i's raw noise is |row i of M_g| times
        // them. Without terms, the white density is the rests' own (raw) and the drift is
        // estimated from the rest means' scatter.
        let raw_noise = self.opts.noise.as_ref().map(|nz| {
            let gain = Vector3::from_fn(|i, _| m_g0.row(i).norm());
            let earth_rate = nz.earth_rate.component_mul(&gain);
            match nz.drift_rate {
                Some(rate) => RestNoise {
                    white_density: nz.white_density.component_mul(&gain),
                    drift_rate: Some(rate.component_mul(&gain.component_mul(&gain))),
                    earth_rate,
                    ..nz.clone()
                },
                None => RestNoise {
                    white_density: Vector3::from_fn(|i, _| {
                        (r.sample_covariance[[i, i]] * nz.dt).sqrt()
                    }),
                    earth_rate,
                    ..nz.clone()
                },
            }
        });
        let rest = match self.opts.earth_rate_gain {
            None => rest_fit(
                r.means,
                r.counts,
                self.accel_means.view(),
                self.opts.g_sensitivity,
                raw_noise.as_ref(),
            )?,
            Some(gain) => {
                let mut m = r.means.to_owned();
                for i in 0..m.nrows() {
                    let ev = m_g0 * (row(&self.accel_means.view(), i) * gain);
                    for c in 0..3 {
                        m[[i, c]] -= ev[c];
                    }
                }
                rest_fit(
                    m.view(),
                    r.counts,
                    self.accel_means.view(),
                    self.opts.g_sensitivity,
                    raw_noise.as_ref(),
                )?
            }
        };
        let n = self.t.len();
        let mut y = Array2::zeros((n, 3));
        let earth = self.opts.earth_rate_gain.filter(|&g| g != 0.0);
        for i in 0..n {
            let a = row(&self.accel.view(), i);
            let mut v = row(&self.gyro, i) - rest.b;
            if let Some(s) = &rest.s {
                v -= s * a;
            }
            if let Some(gain) = earth {
                v -= m_g0 * (a * gain);
            }
            for c in 0..3 {
                y[[i, c]] = v[c];
            }
        }
        let t0 = m_g0
            .try_inverse()
            .ok_or_else(|| CoreError::Parameter("the gyroscope M_g became singular".to_string()))?;
        let sc = Matrix3::from_fn(|a, b| r.sample_covariance[[a, b]]);
        let w_var = (t0 * sc * t0.transpose()).trace() / 3.0;
        let b_var = (t0 * rest.b_covariance * t0.transpose()).trace() / 3.0;
        let mut sigma = Vec::new();
        for (g, (&(s, e), &ok)) in r.spans.iter().zip(used).enumerate() {
            if !ok {
                continue;
            }
            let dur = self.t[e] - self.t[s];
            let dt2: f64 = (s..e).map(|j| (self.t[j + 1] - self.t[j]).powi(2)).sum();
            // A weight and a scale for the chi-square test, not the covariance (the
            // sandwich is right for any weights; its C says what the noise is). The bias
            // term is the rest fit's share: one error shared by all the motions, propagated
            // exactly through the rest term, so it is not in C; without it here, a bias
            // error would push the chi-square up and scale the sandwich for it again.
            sigma.push(
                (self.direction_variance[g]
                    + self.direction_variance[g + 1]
                    + w_var * dt2
                    + b_var * dur * dur)
                    .sqrt(),
            );
        }
        Ok(Prepared {
            rest,
            y,
            sigma: DVector::from_vec(sigma),
        })
    }

    fn directions(&self, used: &[bool]) -> UsedMotions {
        let idx: Vec<usize> = (0..used.len()).filter(|&g| used[g]).collect();
        UsedMotions {
            u_from: Array2::from_shape_fn((idx.len(), 3), |(k, c)| self.u_rest[idx[k]][c]),
            u_to: Array2::from_shape_fn((idx.len(), 3), |(k, c)| self.u_rest[idx[k] + 1][c]),
            spans: idx.iter().map(|&g| self.rests.spans[g]).collect(),
        }
    }

    fn fit(&self, p: &Prepared, used: &[bool], theta0: &[f64]) -> Result<GyroFit, CoreError> {
        let UsedMotions {
            u_from: uf,
            u_to: ut,
            spans,
        } = self.directions(used);
        let sig = ndarray::Array1::from_vec(p.sigma.as_slice().to_vec());
        let m = Motions {
            t: self.t,
            y: p.y.view(),
            spans,
            u_from: uf.view(),
            u_to: ut.view(),
            sigma: sig.view(),
        };
        fit_gyroscope(&m, theta0, self.opts.max_iterations)
    }

    /// The best isotropic scale (rad/s per raw unit) from a coarse log search on the
    /// first ten motions.
    fn scale_search(&self, used: &[bool]) -> Result<f64, CoreError> {
        let p = self.prepare(&Matrix3::identity(), used)?;
        let UsedMotions {
            u_from: uf,
            u_to: ut,
            spans,
        } = self.directions(used);
        let few = spans.len().min(10);
        let sig = ndarray::Array1::from_elem(few, 1e-2);
        let uf = uf.slice(ndarray::s![..few, ..]);
        let ut = ut.slice(ndarray::s![..few, ..]);
        let m = Motions {
            t: self.t,
            y: p.y.view(),
            spans: spans[..few].to_vec(),
            u_from: uf,
            u_to: ut,
            sigma: sig.view(),
        };
        let grid: Vec<f64> = (0..81)
            .map(|i| 10f64.powf(-7.0 + i as f64 * (8.0 / 80.0)))
            .collect();
        let candidates: Vec<[f64; 9]> = grid
            .iter()
            .map(|&s| [s, 0.0, 0.0, 0.0, s, 0.0, 0.0, 0.0, s])
            .collect();
        // The first of equal costs, as numpy's argmin; 1 when no cost is finite.
        Ok(m.first_least_cost(&candidates)?.map_or(1.0, |i| grid[i]))
    }
}

fn isotropic(s: f64) -> Vec<f64> {
    vec![s, 0.0, 0.0, 0.0, s, 0.0, 0.0, 0.0, s]
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    let n = s.len();
    if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

/// Estimate the field gyroscope: `t` (n,) s, `gyro` (n, 3) raw, `accel` (n, 3) raw
/// accelerometer (compensated here by the fitted model).
pub fn estimate_gyroscope<'a>(
    t: ArrayView1<'a, f64>,
    gyro: ArrayView2<'a, f64>,
    accel: ArrayView2<'a, f64>,
    rests: &'a GyroRests<'a>,
    accel_fit: &AccelInput<'_>,
    opts: &'a GyroOptions,
) -> Result<GyroEstimate, CoreError> {
    let n = t.len();
    let g = rests.means.nrows();
    if gyro.dim() != (n, 3) || accel.dim() != (n, 3) {
        return Err(CoreError::Shape(format!(
            "gyro and accel must be (n, 3) with n = len(t) = {n}; got {:?}, {:?}",
            gyro.dim(),
            accel.dim()
        )));
    }
    if rests.means.ncols() != 3
        || rests.accel_means.dim() != (g, 3)
        || rests.counts.len() != g
        || rests.accel_sample_covariance.dim() != (3, 3)
        || rests.sample_covariance.dim() != (3, 3)
        || rests.spans.len() + 1 != g.max(1)
        || rests.usable.len() != rests.spans.len()
        || accel_fit.fisher_covariance.shape() != (9, 9)
    {
        return Err(CoreError::Shape(
            "rests: means, accel_means (G, 3), counts (G,), sample_covariance and \
             accel_sample_covariance (3, 3), spans (G - 1, 2), usable (G - 1,); fisher (9, 9)"
                .to_string(),
        ));
    }
    if let Some(&(s, e)) = rests.spans.iter().find(|&&(s, e)| e >= n || s > e) {
        return Err(CoreError::Parameter(format!(
            "motion span ({s}, {e}) is not within the {n} samples"
        )));
    }
    if !(accel_fit.g.is_finite() && accel_fit.g > 0.0) {
        return Err(CoreError::Parameter(format!(
            "g must be positive; got {}",
            accel_fit.g
        )));
    }
    let model = accel_fit.model;
    let accel = model.compensate_rows(accel)?;
    let accel_means = model.compensate_rows(rests.accel_means)?;
    let u_rest: Vec<Vector3<f64>> = (0..g)
        .map(|i| row(&accel_means.view(), i).normalize())
        .collect();
    // Noise of each rest's gravity direction: the tangential part of the calibrated
    // sample covariance, per axis, over the samples and g^2.
    let minv = model.m_inverse();
    let sc = Matrix3::from_fn(|a, b| rests.accel_sample_covariance[[a, b]]);
    let acov = minv * sc * minv.transpose();
    let direction_variance = (0..g)
        .map(|i| {
            let u = u_rest[i];
            let tang = (acov.trace() - (u.transpose() * acov * u)[(0, 0)]) / 2.0;
            tang / rests.counts[i] / (accel_fit.g * accel_fit.g)
        })
        .collect();
    let pb = Problem {
        t,
        gyro,
        accel,
        rests,
        opts,
        accel_means,
        u_rest,
        direction_variance,
    };
    let mut used = rests.usable.to_vec();
    let count = |u: &[bool]| u.iter().filter(|&&x| x).count();
    if count(&used) < 5 {
        return Err(CoreError::NotEnoughData(format!(
            "found {} usable motions between rests; the 9 gyroscope parameters need at least 5, \
             15 or more recommended (turn about every axis between rests)",
            count(&used)
        )));
    }
    let scale0 = match opts.unit_scale {
        Some(s) => s,
        None => pb.scale_search(&used)?,
    };
    let mut prep = pb.prepare(&(Matrix3::identity() / scale0), &used)?;
    let mut fit = pb.fit(&prep, &used, &isotropic(scale0))?;
    // One bad motion (a bump, an unflagged clipped peak) must not drag the others: motions
    // far outside the robust spread of the rest are dropped and the fit repeated once.
    let norm2: Vec<f64> = fit
        .residuals
        .iter()
        .zip(prep.sigma.iter())
        .map(|(r, s)| (r[0] / s).powi(2) + (r[1] / s).powi(2))
        .collect();
    let robust = (median(&norm2) / 1.386).max(1e-300); // median of chi-square(2) is 1.386
    let outlier: Vec<bool> = norm2.iter().map(|v| v / robust > 18.4).collect(); // chi-square(2) at 1e-4
    let n_out = count(&outlier);
    if n_out > 0 && outlier.len() - n_out >= 5 && n_out as f64 <= 0.2 * outlier.len() as f64 {
        let idx: Vec<usize> = (0..used.len()).filter(|&i| used[i]).collect();
        for (k, &o) in outlier.iter().enumerate() {
            if o {
                used[idx[k]] = false;
            }
        }
        prep = pb.prepare(&(Matrix3::identity() / scale0), &used)?;
        fit = pb.fit(&prep, &used, &fit.theta)?;
    }
    let mut unit_mismatch_scale = None;
    if opts.unit_scale.is_some() && fit.chi2 > 100.0 * (2 * count(&used)) as f64 {
        // The given unit does not fit the rotations at all: start again from the data.
        let found = pb.scale_search(&used)?;
        prep = pb.prepare(&(Matrix3::identity() / found), &used)?;
        fit = pb.fit(&prep, &used, &isotropic(found))?;
        unit_mismatch_scale = Some(found);
    }
    let inverse = |theta: &[f64]| {
        Matrix3::from_row_slice(theta)
            .try_inverse()
            .ok_or_else(|| CoreError::Parameter("the fitted T = M_g^-1 is singular".to_string()))
    };
    let mut m_g = inverse(&fit.theta)?;
    if opts.earth_rate_gain.is_some() {
        // Earth rate removal used the nominal M_g; redo the rests and the rotations once.
        prep = pb.prepare(&m_g, &used)?;
        fit = pb.fit(&prep, &used, &fit.theta)?;
        m_g = inverse(&fit.theta)?;
    }
    let k = count(&used);
    let dof = 2 * k - 9;
    let scale = covariance_scale(fit.chi2, dof);
    let jac = DMatrix::from_row_slice(2 * k, 9, &fit.jacobian);
    let rots: Vec<Matrix3<f64>> = fit
        .rotations
        .iter()
        .map(|r| Matrix3::from_row_slice(r))
        .collect();
    let bases: Vec<SMatrix<f64, 2, 3>> = fit
        .bases
        .iter()
        .map(|b| SMatrix::<f64, 2, 3>::from_row_slice(b))
        .collect();
    let UsedMotions {
        u_from: uf,
        u_to: ut,
        spans,
    } = pb.directions(&used);
    let sig = ndarray::Array1::from_vec(prep.sigma.as_slice().to_vec());
    let motions = Motions {
        t,
        y: prep.y.view(),
        spans,
        u_from: uf.view(),
        u_to: ut.view(),
        sigma: sig.view(),
    };
    let j_rest = rest_parameter_jacobian(&motions, pb.accel.view(), &fit.theta)?;
    let fisher = fit
        .covariance
        .as_ref()
        .map(|c| DMatrix::from_row_slice(9, 9, c));
    let t_fit = Matrix3::from_row_slice(&fit.theta);
    let q = Matrix3::from_fn(|a, b| rests.sample_covariance[[a, b]]);
    let white: Vec<Matrix3<f64>> = motions
        .spans
        .iter()
        .map(|&(s, e)| white_noise::rotation_noise(&t, &prep.y.view(), &t_fit, &q, s, e))
        .collect();
    let tcov = match &fisher {
        None => DMatrix::from_element(9, 9, f64::NAN),
        Some(tcov) => {
            let idx: Vec<usize> = (0..used.len()).filter(|&i| used[i]).collect();
            // The gravity directions come from the accelerometer fit, whose errors also tilt
            // the body frame itself: d theta_T = -(J^T J)^-1 J^T dr/d theta_a.
            let d_res = direction_jacobian(&pb, accel_fit.model, &idx, &rots, &bases, &prep.sigma);
            let gain = -tcov * jac.transpose() * d_res;
            // The bias and S_g of the rests enter every motion through y.
            let gain_rest = -tcov * jac.transpose() * &j_rest;
            let c = residual_correlation(&pb, &idx, &rots, &bases, &prep.sigma, &white);
            let sandwich = tcov * (jac.transpose() * c * &jac) * tcov;
            sandwich * scale
                + &gain
                    * accel_fit.fisher_covariance
                    * gain.transpose()
                    * accel_fit.covariance_scale
                + &gain_rest * &prep.rest.joint_covariance * gain_rest.transpose()
        }
    };
    // M = T^-1: dM = -M dT M, i.e. d vec(M) = -(M kron M^T) d vec(T) (row-major vec).
    let jm = -m_g.kronecker(&m_g.transpose());
    let jm = DMatrix::from_fn(9, 9, |i, j| jm[(i, j)]);
    let m_covariance = &jm * &tcov * jm.transpose();
    let tm = Matrix3::from_row_slice(&fit.theta);
    let UsedMotions {
        u_from: uf,
        u_to: ut,
        spans,
    } = pb.directions(&used);
    let mut turned = Vector3::zeros();
    for &(s, e) in &spans {
        let mut acc = Vector3::zeros();
        for j in s..e {
            acc += tm * row(&prep.y.view(), j) * (t[j + 1] - t[j]);
        }
        turned += acc.abs();
    }
    let motion_angles = (0..spans.len())
        .map(|i| {
            row(&uf.view(), i)
                .dot(&row(&ut.view(), i))
                .clamp(-1.0, 1.0)
                .acos()
        })
        .collect();
    let condition_number = if jac.iter().all(|v| v.is_finite()) {
        let sv = jac.clone().svd(false, false).singular_values;
        sv.max() / sv.min()
    } else {
        f64::INFINITY
    };
    let motion_residuals = Array2::from_shape_fn((k, 2), |(i, c)| fit.residuals[i][c]);
    Ok(GyroEstimate {
        m: m_g,
        m_covariance,
        rest: prep.rest,
        used,
        motion_residuals,
        motion_sigma: prep.sigma.as_slice().to_vec(),
        motion_angles,
        turned,
        chi2: fit.chi2,
        dof,
        covariance_scale: scale,
        condition_number,
        unit_mismatch_scale,
        parts: CovarianceParts {
            fisher_covariance: fisher,
            jacobian: jac,
            rest_jacobian: j_rest,
            rotations: rots,
            bases,
            rotation_noise: white,
            t_covariance: tcov,
        },
    })
}

/// d(whitened motion residuals)/d(accelerometer parameters), (2K, 9).
///
/// `u = a/|a|` with `a = M^-1 (r - b)`: `du = -(I - u u^T)/|a| M^-1 d(forward)/d theta`.
fn direction_jacobian(
    pb: &Problem<'_>,
    model: &AccelModel,
    idx: &[usize],
    rots: &[Matrix3<f64>],
    bases: &[SMatrix<f64, 2, 3>],
    sig: &DVector<f64>,
) -> DMatrix<f64> {
    let du: Vec<SMatrix<f64, 3, 9>> = (0..pb.accel_means.nrows())
        .map(|k| {
            let a = row(&pb.accel_means.view(), k);
            let nrm = a.norm();
            let u = a / nrm;
            let p = -(Matrix3::identity() - u * u.transpose()) / nrm * model.m_inverse();
            p * model.jacobian(&a)
        })
        .collect();
    let mut out = DMatrix::zeros(2 * idx.len(), 9);
    for (r, &kk) in idx.iter().enumerate() {
        let d = rots[r].transpose() * du[kk] - du[kk + 1];
        let blk = bases[r] * d / sig[r];
        out.view_mut((2 * r, 0), (2, 9)).copy_from(&blk);
    }
    out
}

/// (2K, 2K) covariance of the whitened motion residuals from the noise that is not
/// propagated on its own, the sandwich's `C`: each rest's gravity direction and each
/// motion's samples (`white`, the covariance of each motion's rotation from them, end
/// frame).
///
/// It is not the identity, although each residual is whitened by its `sigma`: `sigma^2`
/// also holds the rest fit's share `b_var dur^2`, but that error is one and the same for
/// every motion and enters the covariance exactly through the rest term
/// (`gain_rest joint gain_rest^T`); counting it here as well would count it twice, as if
/// each motion had its own bias error. Motion k's own block is the variance of its two
/// gravity directions, `var_u (I - u u^T)` projected on its residual plane, plus its
/// rotation's, `E [v]x W [v]x^T E^T` (`v = R^T u_from`, `E` the residual basis), over
/// `sigma^2`.
///
/// Motion k ends and motion k + 1 starts at the same rest when both are used and
/// adjacent: the noise of that rest's direction (tangential covariance
/// `var_u (I - u u^T)`) enters the first with a minus sign and the second through
/// `R_{k+1}^T`.
fn residual_correlation(
    pb: &Problem<'_>,
    idx: &[usize],
    rots: &[Matrix3<f64>],
    bases: &[SMatrix<f64, 2, 3>],
    sig: &DVector<f64>,
    white: &[Matrix3<f64>],
) -> DMatrix<f64> {
    let k = idx.len();
    let mut c = DMatrix::zeros(2 * k, 2 * k);
    for r in 0..k {
        let (from, to) = (idx[r], idx[r] + 1);
        let tangential = |j: usize| {
            let u = pb.u_rest[j];
            (Matrix3::identity() - u * u.transpose()) * pb.direction_variance[j]
        };
        // The start direction is carried to the end by R^T, the end direction enters as is.
        let directions = rots[r].transpose() * tangential(from) * rots[r] + tangential(to);
        let d = skew(&(rots[r].transpose() * pb.u_rest[from]));
        let block = bases[r] * (directions + d * white[r] * d.transpose()) * bases[r].transpose()
            / (sig[r] * sig[r]);
        c.view_mut((2 * r, 2 * r), (2, 2)).copy_from(&block);
    }
    for r in 0..k.saturating_sub(1) {
        if idx[r + 1] != idx[r] + 1 {
            continue;
        }
        let j = idx[r] + 1; // the shared rest
        let u = pb.u_rest[j];
        let cov_u = (Matrix3::identity() - u * u.transpose()) * pb.direction_variance[j];
        let block =
            bases[r] * (-cov_u) * rots[r + 1] * bases[r + 1].transpose() / (sig[r] * sig[r + 1]);
        c.view_mut((2 * r, 2 * r + 2), (2, 2)).copy_from(&block);
        c.view_mut((2 * r + 2, 2 * r), (2, 2))
            .copy_from(&block.transpose());
    }
    c
}
