//! A small Levenberg-Marquardt solver for the field models: a handful of
//! parameters, residuals already whitened (divided by their standard deviation),
//! so that `J^T J` at the optimum is the Fisher information.

use nalgebra::{DMatrix, DVector};

use crate::CoreError;

/// What the solver found.
#[derive(Debug, Clone)]
pub struct LmResult {
    /// Parameters at the optimum.
    pub theta: DVector<f64>,
    /// Whitened residuals at the optimum.
    pub residuals: DVector<f64>,
    /// Their Jacobian at the optimum (rows: residuals, columns: parameters).
    pub jacobian: DMatrix<f64>,
    /// Sum of squared whitened residuals (chi-square).
    pub cost: f64,
    /// Accepted steps.
    pub iterations: usize,
}

/// Minimise `|r(theta)|^2` from `theta0`; `model` returns the whitened residuals and
/// their Jacobian. Columns are scaled by their norm (Marquardt's scaling), so
/// parameters of very different magnitude (counts per m/s^2 and offsets in counts)
/// are handled alike. Stops when a step changes the cost by less than 1e-12
/// relative or every parameter by less than 1e-10 of its scale, or when a step
/// that the linearised model says would gain less than 1e-12 relative fails to
/// lower the cost (rounding decides it, not the data).
pub fn levenberg_marquardt<F>(
    theta0: DVector<f64>,
    max_iterations: usize,
    model: F,
) -> Result<LmResult, CoreError>
where
    F: FnMut(&DVector<f64>) -> Result<(DVector<f64>, DMatrix<f64>), CoreError>,
{
    levenberg_marquardt_lazy(theta0, max_iterations, &mut Joint { model, last: None })
        .map(|(res, ())| res)
}

/// Whitened residuals, their Jacobian and a model's by-products at one point.
pub type Linearised<E> = (DVector<f64>, DMatrix<f64>, E);

/// A least-squares model whose Jacobian costs more than its residuals: the solver
/// asks for the Jacobian only where it accepts a step.
pub trait LazyModel {
    /// By-products of an evaluation with the Jacobian, handed back for the optimum.
    type Extra;
    /// Whitened residuals at `theta`.
    fn residuals(&mut self, theta: &DVector<f64>) -> Result<DVector<f64>, CoreError>;
    /// Whitened residuals (the same numbers as [`LazyModel::residuals`]), their
    /// Jacobian and the by-products at `theta`.
    fn with_jacobian(&mut self, theta: &DVector<f64>)
        -> Result<Linearised<Self::Extra>, CoreError>;
}

/// A model that returns residuals and Jacobian together, as a [`LazyModel`]: the
/// Jacobian of the last trial is kept for the accepted step.
struct Joint<F> {
    model: F,
    last: Option<(DVector<f64>, DVector<f64>, DMatrix<f64>)>,
}

impl<F> LazyModel for Joint<F>
where
    F: FnMut(&DVector<f64>) -> Result<(DVector<f64>, DMatrix<f64>), CoreError>,
{
    type Extra = ();
    fn residuals(&mut self, theta: &DVector<f64>) -> Result<DVector<f64>, CoreError> {
        let (r, j) = (self.model)(theta)?;
        self.last = Some((theta.clone(), r.clone(), j));
        Ok(r)
    }
    fn with_jacobian(&mut self, theta: &DVector<f64>) -> Result<Linearised<()>, CoreError> {
        match self.last.take() {
            Some((th, r, j)) if th == *theta => Ok((r, j, ())),
            _ => (self.model)(theta).map(|(r, j)| (r, j, ())),
        }
    }
}

/// [`levenberg_marquardt`] for a [`LazyModel`]: trial steps are judged on the
/// residuals alone and the Jacobian is evaluated at the accepted ones (the steps
/// taken, and so the result, are those of the joint evaluation). Returns the
/// model's by-products at the optimum beside the result.
pub fn levenberg_marquardt_lazy<M: LazyModel>(
    theta0: DVector<f64>,
    max_iterations: usize,
    model: &mut M,
) -> Result<(LmResult, M::Extra), CoreError> {
    let mut theta = theta0;
    let (mut r, mut j, mut extra) = model.with_jacobian(&theta)?;
    let mut cost = r.norm_squared();
    if !cost.is_finite() {
        return Err(CoreError::Parameter(
            "the initial guess gives non-finite residuals".to_string(),
        ));
    }
    let mut lambda = 1e-3;
    let mut iterations = 0;
    let p = theta.len();
    'iterate: for _ in 0..max_iterations {
        let jtj = j.transpose() * &j;
        let g = j.transpose() * &r;
        let scale: Vec<f64> = (0..p).map(|i| jtj[(i, i)].max(1e-300)).collect();
        let mut accepted = false;
        for _ in 0..30 {
            let mut a = jtj.clone();
            for (i, s) in scale.iter().enumerate() {
                a[(i, i)] += lambda * s;
            }
            let Some(chol) = a.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let step = -chol.solve(&g);
            let trial = &theta + &step;
            let rt = match model.residuals(&trial) {
                Ok(v) => v,
                Err(_) => {
                    lambda *= 10.0;
                    continue;
                }
            };
            let ct = rt.norm_squared();
            if ct.is_finite() && ct <= cost {
                let Ok((_, jt, et)) = model.with_jacobian(&trial) else {
                    lambda *= 10.0;
                    continue;
                };
                let small_step = step
                    .iter()
                    .zip(scale.iter())
                    .all(|(s, d)| (s * d.sqrt()).abs() < 1e-10 * (1.0 + cost.sqrt()));
                let small_change = cost - ct <= 1e-12 * cost.max(1e-300);
                theta = trial;
                r = rt;
                j = jt;
                extra = et;
                cost = ct;
                lambda = (lambda / 10.0).max(1e-12);
                iterations += 1;
                accepted = true;
                if small_step || small_change {
                    break 'iterate;
                }
                break;
            }
            // A step whose predicted gain is within the cost's own rounding cannot be judged
            // by the cost: it rose by rounding, and more damping would only try smaller
            // steps of the same noise. We are at the optimum to the stopping tolerance.
            let predicted = -g.dot(&step) - 0.5 * step.dot(&(&jtj * &step));
            if ct.is_finite() && predicted <= 1e-12 * cost {
                break;
            }
            lambda *= 10.0;
        }
        if !accepted {
            // No downhill step at any damping: we are at the optimum to rounding.
            break;
        }
    }
    Ok((
        LmResult {
            theta,
            residuals: r,
            jacobian: j,
            cost,
            iterations,
        },
        extra,
    ))
}

/// Inverse of the Fisher information `J^T J`, or `None` when it is singular
/// (some parameter combination is not determined by the data).
pub fn fisher_covariance(jacobian: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let jtj = jacobian.transpose() * jacobian;
    let p = jtj.nrows();
    // Scale to unit diagonal so the rank test does not depend on parameter units.
    let d: Vec<f64> = (0..p).map(|i| jtj[(i, i)].sqrt()).collect();
    if d.iter().any(|&v| v <= 0.0 || !v.is_finite()) {
        return None;
    }
    let scaled = DMatrix::from_fn(p, p, |i, k| jtj[(i, k)] / (d[i] * d[k]));
    let svd = scaled.clone().svd(false, false);
    let smax = svd.singular_values.max();
    let smin = svd.singular_values.min();
    if smin <= smax * 1e-12 {
        return None;
    }
    let inv = scaled.try_inverse()?;
    Some(DMatrix::from_fn(p, p, |i, k| inv[(i, k)] / (d[i] * d[k])))
}

/// Factor by which to inflate a Fisher covariance when the residuals are clearly
/// larger than the noise.
///
/// With the noise model right, `chi2 ~ chi-square(dof)` and the Fisher covariance
/// stands. Beyond its 99 % quantile something else scatters the data (hand
/// tremor, non-white noise, nonlinearity), and the covariance is scaled by
/// `chi2 / dof`, the usual estimate of the unmodelled variance.
pub fn covariance_scale(chi2: f64, dof: usize) -> f64 {
    if dof == 0 || !chi2.is_finite() {
        return 1.0;
    }
    if chi2 > chi2_quantile_99(dof) {
        chi2 / dof as f64
    } else {
        1.0
    }
}

/// 99 % quantile of chi-square(dof), Wilson-Hilferty (within 1 % for dof >= 2).
pub fn chi2_quantile_99(dof: usize) -> f64 {
    let d = dof as f64;
    let h = 2.0 / (9.0 * d);
    d * (1.0 - h + 2.326348 * h.sqrt()).powi(3)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fits_an_exponential_decay() {
        // y = a exp(-k t) with a = 2, k = 0.7, exact data: the solver must find them.
        let t: Vec<f64> = (0..20).map(|i| i as f64 * 0.25).collect();
        let y: Vec<f64> = t.iter().map(|&t| 2.0 * (-0.7 * t).exp()).collect();
        let res = levenberg_marquardt(DVector::from_vec(vec![1.0, 0.1]), 100, |th| {
            let r = DVector::from_fn(t.len(), |i, _| th[0] * (-th[1] * t[i]).exp() - y[i]);
            let j = DMatrix::from_fn(t.len(), 2, |i, c| {
                let e = (-th[1] * t[i]).exp();
                if c == 0 {
                    e
                } else {
                    -th[0] * t[i] * e
                }
            });
            Ok((r, j))
        })
        .unwrap();
        assert!((res.theta[0] - 2.0).abs() < 1e-9 && (res.theta[1] - 0.7).abs() < 1e-9);
        assert!(fisher_covariance(&res.jacobian).is_some());
    }

    #[test]
    fn chi2_quantile_is_close_to_the_tabulated_values() {
        // chi-square 99 % quantiles from the tables: dof 2 -> 9.210, 10 -> 23.209, 100 -> 135.807.
        for (dof, q) in [(2, 9.210), (10, 23.209), (100, 135.807)] {
            assert!((chi2_quantile_99(dof) / q - 1.0).abs() < 0.01, "{dof}");
        }
        assert_eq!(covariance_scale(5.0, 10), 1.0);
        assert_eq!(covariance_scale(50.0, 10), 5.0);
        assert_eq!(covariance_scale(50.0, 0), 1.0);
    }
}
