//! The maximum-likelihood magnetometer fit, with disturbance flags and coverage.
//!
//! Samples `z_k = M h_k + b + n_k`, `|h_k| = F`, the orientations unknown, white noise
//! of std `sigma` per axis. To first order in the noise the likelihood with the
//! orientations as nuisance parameters is that of the norm residuals
//! `e_k = |M^-1 (z_k - b)| - F` with std `sigma |v_k|`, `v_k = M^-T u_k` (`u_k` the
//! compensated direction), as for the accelerometer's rests (`docs/model.md`
//! section 9). [`super::ellipsoid`] gives the start, Levenberg-Marquardt
//! ([`crate::field::lm`]) the optimum and `J^T J` its Fisher information.
//!
//! Hundreds of thousands of samples and 9 parameters: each evaluation accumulates
//! `J^T J`, `J^T r` and `|r|^2` in one pass and hands the solver the equivalent
//! 10-row problem `[R; 0]`, `[R^-T J^T r; sqrt(|r|^2 - |R^-T J^T r|^2)]`
//! (`J^T J = R^T R`): the same gradient, normal matrix and cost, so the same steps.
//!
//! Disturbances (a steel desk, a motor) bend the field the sensor sees: a sample
//! whose whitened residual leaves `threshold` times its noise, or a block of
//! `window` consecutive samples whose mean residual leaves `threshold` times the
//! noise of a mean, is flagged and left out, and the fit is repeated until the
//! flags settle.

use crate::models::rows::AffineRows;
use nalgebra::{DMatrix, DVector, SMatrix, SVector, Vector3};
use ndarray::ArrayView2;

use super::ellipsoid::ellipsoid;
use super::model::MagModel;
use crate::field::lm::{covariance_scale, fisher_covariance, levenberg_marquardt};
use crate::CoreError;

/// Settings of [`fit_magnetometer`].
#[derive(Debug, Clone)]
pub struct MagFitOptions {
    /// The field's magnitude in the unit `h` is wanted in; `None`: unknown, fitted to
    /// 1 (then `M` is known up to a scale).
    pub field_norm: Option<f64>,
    /// Noise std per axis in raw units; `None`: estimated from the residuals.
    pub sigma: Option<f64>,
    /// Flag samples beyond this many noise stds (per sample and per block mean).
    pub threshold: f64,
    /// Samples per block of the block-mean test (0: no block test).
    pub window: usize,
    /// Levenberg-Marquardt iterations per round.
    pub max_iterations: usize,
}

impl Default for MagFitOptions {
    fn default() -> Self {
        MagFitOptions {
            field_norm: None,
            sigma: None,
            threshold: 5.0,
            window: 32,
            max_iterations: 100,
        }
    }
}

/// The magnetometer fit.
#[derive(Debug, Clone)]
pub struct MagFit {
    /// The 9 parameters of [`MagModel`]'s symmetric layout.
    pub theta: [f64; 9],
    /// Their covariance (9 x 9, row-major, already scaled), `None` when singular.
    pub covariance: Option<Vec<f64>>,
    /// Noise std per axis, raw units (given, or estimated from the kept residuals).
    pub sigma: f64,
    /// True when `sigma` was estimated.
    pub sigma_estimated: bool,
    /// The field norm fitted to (1 when unknown).
    pub field_norm: f64,
    /// True when the field norm was given (otherwise `M` is known up to a scale).
    pub norm_known: bool,
    /// Norm residual `|h_k| - F` of every sample (NaN where the sample is not finite).
    pub residuals: Vec<f64>,
    /// Disturbance flags (true: left out); non-finite samples are flagged too.
    pub flagged: Vec<bool>,
    /// True where the sample is finite.
    pub finite: Vec<bool>,
    /// Chi-square of the kept samples (whitened by `sigma`).
    pub chi2: f64,
    /// Its degrees of freedom, kept samples - 9.
    pub dof: usize,
    /// Accepted Levenberg-Marquardt steps, all rounds.
    pub iterations: usize,
    /// Rounds of fit and flagging.
    pub rounds: usize,
    /// The factor already applied to the covariance.
    pub covariance_scale: f64,
    /// Fraction of 128 equal-area cells of the sphere the kept directions fell in.
    pub coverage: f64,
    /// The ellipsoid fit the maximum-likelihood fit started from.
    pub start: [f64; 9],
}

impl MagFit {
    /// The model at the optimum.
    pub fn model(&self) -> Result<MagModel, CoreError> {
        MagModel::from_params(&self.theta)
    }
}

/// Whitened residual and its Jacobian row at one sample.
#[inline(always)]
fn sample_row(minv_t: &nalgebra::Matrix3<f64>, a: &Vector3<f64>, f: f64) -> (f64, [f64; 9]) {
    let n = a.norm();
    let u = a / n;
    let v = minv_t * u;
    let s = v.norm();
    let r = (n - f) / s;
    let w = -1.0 / s;
    (
        r,
        [
            w * v.x * a.x,
            w * v.y * a.y,
            w * v.z * a.z,
            w * (v.x * a.y + v.y * a.x),
            w * (v.x * a.z + v.z * a.x),
            w * (v.y * a.z + v.z * a.y),
            w * v.x,
            w * v.y,
            w * v.z,
        ],
    )
}

/// The 10-row problem equivalent to the whitened residuals of `z` at `theta`.
fn compressed(
    theta: &DVector<f64>,
    z: &[Vector3<f64>],
    f: f64,
) -> Result<(DVector<f64>, DMatrix<f64>), CoreError> {
    let model = MagModel::from_params(theta.as_slice())?;
    let minv_t = model.m_inverse().transpose();
    let b = *model.b();
    let mut jtj = SMatrix::<f64, 9, 9>::zeros();
    let mut jtr = SVector::<f64, 9>::zeros();
    let mut cost = 0.0;
    for zk in z {
        let a = model.m_inverse() * (zk - b);
        let (r, j) = sample_row(&minv_t, &a, f);
        cost += r * r;
        for p in 0..9 {
            jtr[p] += j[p] * r;
            for q in p..9 {
                jtj[(p, q)] += j[p] * j[q];
            }
        }
    }
    for p in 0..9 {
        for q in 0..p {
            jtj[(p, q)] = jtj[(q, p)];
        }
    }
    if !cost.is_finite() {
        return Err(CoreError::Parameter("non-finite residuals".to_string()));
    }
    let chol = jtj.cholesky().ok_or_else(|| {
        CoreError::NotEnoughData(
            "the samples do not determine the 9 magnetometer parameters (too little of the \
             sphere seen; a level-turn-only session needs the level-turn fit)"
                .to_string(),
        )
    })?;
    let l = chol.l();
    let y = l
        .solve_lower_triangular(&jtr)
        .unwrap_or_else(SVector::zeros);
    let mut rc = DVector::zeros(10);
    let mut jc = DMatrix::zeros(10, 9);
    for p in 0..9 {
        rc[p] = y[p];
        for q in 0..9 {
            jc[(p, q)] = l[(q, p)];
        }
    }
    rc[9] = (cost - y.norm_squared()).max(0.0).sqrt();
    Ok((rc, jc))
}

/// Whitened residuals (unit noise) and raw norm residuals of every sample.
fn residuals_of(model: &MagModel, z: &[Vector3<f64>], f: f64) -> (Vec<f64>, Vec<f64>) {
    let minv_t = model.m_inverse().transpose();
    z.iter()
        .map(|zk| {
            let a = model.compensate(zk);
            let n = a.norm();
            let s = (minv_t * (a / n)).norm();
            ((n - f) / s, n - f)
        })
        .unzip()
}

/// Median of `|x|` over the kept entries.
pub(crate) fn median_abs(x: &[f64], keep: &[bool]) -> f64 {
    let mut v: Vec<f64> = x
        .iter()
        .zip(keep)
        .filter(|(_, &k)| k)
        .map(|(r, _)| r.abs())
        .collect();
    if v.is_empty() {
        return f64::NAN;
    }
    let mid = v.len() / 2;
    let (_, m, _) = v.select_nth_unstable_by(mid, f64::total_cmp);
    *m
}

/// Disturbance flags of whitened residuals `w` (unit noise) at noise std `sigma`:
/// a sample beyond `threshold sigma`, or a block of `window` samples whose mean is
/// beyond `threshold sigma / sqrt(window)`.
pub(crate) fn disturbance_flags(w: &[f64], sigma: f64, threshold: f64, window: usize) -> Vec<bool> {
    let lim = threshold * sigma;
    let mut out: Vec<bool> = w
        .iter()
        .map(|r| r.abs().is_nan() || r.abs() > lim)
        .collect();
    if window >= 2 {
        // Block means over the finite residuals only (a non-finite sample is flagged on its
        // own and must not take its block's good samples with it).
        for (blk, flags) in w.chunks(window).zip(out.chunks_mut(window)) {
            let (sum, n) = blk
                .iter()
                .filter(|r| r.is_finite())
                .fold((0.0, 0usize), |(s, n), r| (s + r, n + 1));
            if n * 2 < window {
                continue;
            }
            let mean = sum / n as f64;
            if mean.abs() > lim / (n as f64).sqrt() {
                flags.iter_mut().for_each(|f| *f = true);
            }
        }
    }
    out
}

/// Fraction of 128 equal-area cells (8 bands of equal height in z, 16 sectors of
/// azimuth) that the directions of `h` fell in.
pub fn coverage(h: &[Vector3<f64>]) -> f64 {
    let mut hit = [false; 128];
    for v in h {
        let n = v.norm();
        if !(n > 0.0 && n.is_finite()) {
            continue;
        }
        let zb = (((v.z / n + 1.0) * 4.0) as usize).min(7);
        let az = v.y.atan2(v.x) + std::f64::consts::PI;
        let ab = ((az / std::f64::consts::TAU * 16.0) as usize).min(15);
        hit[zb * 16 + ab] = true;
    }
    hit.iter().filter(|&&x| x).count() as f64 / 128.0
}

/// Rows of `z` (n, 3) as vectors, with their finiteness.
pub(crate) fn rows(z: &ArrayView2<'_, f64>) -> Result<(Vec<Vector3<f64>>, Vec<bool>), CoreError> {
    if z.ncols() != 3 {
        return Err(CoreError::Shape(format!(
            "the magnetometer samples must be (n, 3); got {:?}",
            z.dim()
        )));
    }
    let v: Vec<Vector3<f64>> = z
        .outer_iter()
        .map(|r| Vector3::new(r[0], r[1], r[2]))
        .collect();
    let finite = v.iter().map(|x| x.iter().all(|c| c.is_finite())).collect();
    Ok((v, finite))
}

/// Fit `z = M h + b` (`M` symmetric) to raw samples `z` (n, 3) taken through many
/// orientations, leaving out the disturbed ones.
pub fn fit_magnetometer(
    z: ArrayView2<'_, f64>,
    options: &MagFitOptions,
) -> Result<MagFit, CoreError> {
    let (all, finite) = rows(&z)?;
    let f = match options.field_norm {
        Some(f) if f.is_finite() && f > 0.0 => f,
        Some(f) => {
            return Err(CoreError::Parameter(format!(
                "the field norm must be positive; got {f}"
            )))
        }
        None => 1.0,
    };
    if let Some(s) = options.sigma {
        if !(s.is_finite() && s > 0.0) {
            return Err(CoreError::Parameter(format!(
                "the noise std must be positive; got {s}"
            )));
        }
    }
    let n_finite = finite.iter().filter(|&&x| x).count();
    if n_finite < 30 {
        return Err(CoreError::NotEnoughData(format!(
            "{n_finite} finite magnetometer samples; the fit needs at least 30, thousands \
             through many orientations recommended"
        )));
    }
    let start_z: Vec<Vector3<f64>> = all
        .iter()
        .zip(&finite)
        .filter(|(_, &k)| k)
        .map(|(v, _)| *v)
        .collect();
    let start = ellipsoid(&start_z, f)?;
    let mut theta = start;
    let mut flagged: Vec<bool> = finite.iter().map(|&k| !k).collect();
    let mut iterations = 0;
    let mut rounds = 0;
    let mut last = None;
    for _ in 0..5 {
        rounds += 1;
        let kept: Vec<Vector3<f64>> = all
            .iter()
            .zip(&flagged)
            .filter(|(_, &d)| !d)
            .map(|(v, _)| *v)
            .collect();
        if kept.len() < 30 {
            return Err(CoreError::Parameter(format!(
                "{} of {n_finite} samples left after leaving out the disturbed ones: the field \
                 is disturbed over most of the session; record away from steel and motors",
                kept.len()
            )));
        }
        let res = levenberg_marquardt(
            DVector::from_column_slice(&theta),
            options.max_iterations,
            |th| compressed(th, &kept, f),
        )?;
        iterations += res.iterations;
        theta.copy_from_slice(res.theta.as_slice());
        let model = MagModel::from_params(&theta)?;
        let (w, _) = residuals_of(&model, &all, f);
        let keep: Vec<bool> = flagged.iter().map(|d| !d).collect();
        let sigma = options
            .sigma
            .unwrap_or_else(|| 1.482_602_218_505_602 * median_abs(&w, &keep));
        let mut new_flags = disturbance_flags(&w, sigma, options.threshold, options.window);
        for (nf, &fin) in new_flags.iter_mut().zip(&finite) {
            *nf |= !fin;
        }
        let settled = new_flags == flagged;
        last = Some((res, kept.len()));
        if settled {
            break;
        }
        flagged = new_flags;
    }
    let (res, n_kept) = last.expect("at least one round");
    let model = MagModel::from_params(&theta)?;
    let (_, raw) = residuals_of(&model, &all, f);
    let dof = n_kept.saturating_sub(9);
    let (sigma, sigma_estimated, scale) = match options.sigma {
        Some(s) => {
            let k = covariance_scale(res.cost / (s * s), dof);
            (s, false, k)
        }
        None => ((res.cost / dof.max(1) as f64).sqrt(), true, 1.0),
    };
    let covariance = fisher_covariance(&res.jacobian)
        .map(|c| c.iter().map(|v| v * sigma * sigma * scale).collect());
    let kept_h: Vec<Vector3<f64>> = all
        .iter()
        .zip(&flagged)
        .filter(|(_, &d)| !d)
        .map(|(v, _)| model.compensate(v))
        .collect();
    Ok(MagFit {
        theta,
        covariance,
        sigma,
        sigma_estimated,
        field_norm: f,
        norm_known: options.field_norm.is_some(),
        residuals: raw
            .iter()
            .zip(&finite)
            .map(|(r, &k)| if k { *r } else { f64::NAN })
            .collect(),
        flagged,
        finite,
        chi2: res.cost / (sigma * sigma),
        dof,
        iterations,
        rounds,
        covariance_scale: scale,
        coverage: coverage(&kept_h),
        start,
    })
}

#[cfg(test)]
mod tests;
