//! The fit a level-turn-only session supports (a car, a boat: the autopilots' yaw-only
//! mode).
//!
//! Turning about one axis `n` only, the field seen by the sensor sweeps a cone about
//! `n`: the raw samples lie on an ellipse in a plane perpendicular to `n` (in raw
//! space) and the component along `n` is constant. The ellipse determines the hard
//! iron and the soft iron within the plane (5 parameters: `M2` symmetric 2 x 2 and the
//! centre `c`, `p = M2 q + c`, `|q|` the field across `n`, the horizontal intensity of
//! a level turn); it does not determine the hard iron along `n`, the scale along `n`,
//! nor the soft iron coupling `n` with the plane. [`fit_level_turns`] fits the 5 by
//! maximum likelihood (the same norm-residual likelihood as [`super::fit`], in two
//! dimensions) and says what is not determined; [`scatter_shape`] tells a planar
//! session from one that saw the sphere.

use nalgebra::{DMatrix, DVector, Matrix2, Matrix3, Vector2, Vector3};
use ndarray::ArrayView2;

use super::ellipsoid::conic;
use super::fit::{disturbance_flags, median_abs, rows};
use super::model::MagModel;
use crate::field::lm::{fisher_covariance, levenberg_marquardt};
use crate::CoreError;

/// The spread of the samples: principal axes and the ratio that tells a plane.
#[derive(Debug, Clone)]
pub struct ScatterShape {
    /// Mean of the finite samples (raw units).
    pub centroid: [f64; 3],
    /// Principal axes, largest spread first (unit vectors, raw frame).
    pub axes: [[f64; 3]; 3],
    /// Std of the samples along each axis (raw units).
    pub spread: [f64; 3],
    /// `spread[2] / spread[0]`: near 0 for samples in a plane (turns about one axis).
    pub planarity: f64,
}

/// Principal axes of the finite rows of `z` (n, 3).
pub fn scatter_shape(z: ArrayView2<'_, f64>) -> Result<ScatterShape, CoreError> {
    let (all, finite) = rows(&z)?;
    let kept: Vec<Vector3<f64>> = all
        .iter()
        .zip(&finite)
        .filter(|(_, &k)| k)
        .map(|(v, _)| *v)
        .collect();
    shape_of(&kept)
}

fn shape_of(kept: &[Vector3<f64>]) -> Result<ScatterShape, CoreError> {
    if kept.len() < 3 {
        return Err(CoreError::NotEnoughData(format!(
            "{} finite magnetometer samples; at least 3 needed",
            kept.len()
        )));
    }
    let n = kept.len() as f64;
    let mu = kept.iter().fold(Vector3::zeros(), |a, v| a + v) / n;
    let cov = kept.iter().fold(Matrix3::zeros(), |a, v| {
        let d = v - mu;
        a + d * d.transpose()
    }) / n;
    let eig = cov.symmetric_eigen();
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let axes = idx.map(|i| {
        let c = eig.eigenvectors.column(i);
        [c[0], c[1], c[2]]
    });
    let spread = idx.map(|i| eig.eigenvalues[i].max(0.0).sqrt());
    Ok(ScatterShape {
        centroid: [mu.x, mu.y, mu.z],
        axes,
        spread,
        planarity: if spread[0] > 0.0 {
            spread[2] / spread[0]
        } else {
            0.0
        },
    })
}

/// The level-turn fit.
#[derive(Debug, Clone)]
pub struct PlanarFit {
    /// The plane's axes in the raw frame (unit, the ellipse's coordinates).
    pub plane: [[f64; 3]; 2],
    /// The turn axis `n` (unit, raw frame), normal to the plane.
    pub normal: [f64; 3],
    /// `[m_11, m_22, m_12, c_1, c_2]` of `p = M2 q + c` in the plane's coordinates
    /// (`p` the raw sample's coordinates from `origin`).
    pub theta: [f64; 5],
    /// The plane's origin (the samples' mean, raw units).
    pub origin: [f64; 3],
    /// Covariance of `theta` (5 x 5, row-major), `None` when singular.
    pub covariance: Option<Vec<f64>>,
    /// Noise std per axis (estimated from the residuals), raw units.
    pub sigma: f64,
    /// The radius fitted to: the field across `n` (1 when unknown).
    pub radius: f64,
    /// True when the radius was given.
    pub radius_known: bool,
    /// Norm residual `|q_k| - radius` of every sample (NaN where not finite).
    pub residuals: Vec<f64>,
    /// Disturbance flags (non-finite samples flagged too).
    pub flagged: Vec<bool>,
    /// Chi-square of the kept samples and its degrees of freedom (kept - 5).
    pub chi2: f64,
    /// Degrees of freedom.
    pub dof: usize,
    /// The 3-D model with what is not determined set to its prior: the hard iron along
    /// `n` to 0 and `M` along `n` to `sqrt(det M2) n n^T`.
    pub model_params: [f64; 9],
    /// What the data do not determine, in words naming `n`.
    pub undetermined: Vec<String>,
    /// Covariance (9 x 9, row-major) of `model_params` in the sphere layout, lifted
    /// from `covariance` through the map `A` of the parameters to the ellipse the data
    /// determine (`A^+ C5 A^+'`: rank 5, zero along `null_directions`); `None` when
    /// `covariance` is.
    pub sphere_covariance: Option<Vec<f64>>,
    /// The 4 orthonormal directions of the 9-parameter space the data do not determine,
    /// the kernel of `A` (the hard iron along `n`, `M`'s `n n` entry and its coupling of
    /// `n` with the plane).
    pub null_directions: [[f64; 9]; 4],
}

/// The map `A` (5 x 9) from the symmetric layout's parameters to what a level turn
/// determines, the ellipse: `[e1' M e1, e2' M e2, e1' M e2, e1' b, e2' b]`.
fn plane_map(e1: &Vector3<f64>, e2: &Vector3<f64>) -> DMatrix<f64> {
    let mut a = DMatrix::zeros(5, 9);
    let pairs = [(e1, e1), (e2, e2), (e1, e2)];
    for (row, (u, v)) in pairs.iter().enumerate() {
        for (k, &(i, j)) in MagModel::M_ENTRIES.iter().enumerate() {
            a[(row, k)] = if i == j {
                u[i] * v[i]
            } else {
                u[i] * v[j] + u[j] * v[i]
            };
        }
    }
    for (row, e) in [e1, e2].iter().enumerate() {
        for i in 0..3 {
            a[(3 + row, 6 + i)] = e[i];
        }
    }
    a
}

/// The covariance (9 x 9, row-major) of the parameters lifted from the 5 the fit
/// determined, `A^+ C5 A^+'`, and the 4 orthonormal directions of `A`'s kernel.
fn lift(a: &DMatrix<f64>, c5: Option<&Vec<f64>>) -> (Option<Vec<f64>>, [[f64; 9]; 4]) {
    let eig = (a.transpose() * a).symmetric_eigen();
    let mut idx: Vec<usize> = (0..9).collect();
    idx.sort_by(|&x, &y| eig.eigenvalues[x].total_cmp(&eig.eigenvalues[y]));
    let mut null = [[0.0; 9]; 4];
    for (k, &i) in idx.iter().take(4).enumerate() {
        let c = eig.eigenvectors.column(i);
        // a sign of its own: the largest entry positive
        let big = (0..9)
            .max_by(|&x, &y| c[x].abs().total_cmp(&c[y].abs()))
            .unwrap_or(0);
        let s = if c[big] < 0.0 { -1.0 } else { 1.0 };
        for r in 0..9 {
            null[k][r] = s * c[r];
        }
    }
    let cov = c5.and_then(|c| {
        let pinv = a.clone().pseudo_inverse(1e-12).ok()?;
        let c9 = &pinv * DMatrix::from_row_slice(5, 5, c) * pinv.transpose();
        Some((0..81).map(|k| c9[(k / 9, k % 9)]).collect())
    });
    (cov, null)
}

fn residuals_2d(
    theta: &DVector<f64>,
    p: &[Vector2<f64>],
    radius: f64,
) -> Result<(DVector<f64>, DMatrix<f64>), CoreError> {
    let m = Matrix2::new(theta[0], theta[2], theta[2], theta[1]);
    let minv = m
        .try_inverse()
        .ok_or_else(|| CoreError::Parameter("M2 became singular".to_string()))?;
    let c = Vector2::new(theta[3], theta[4]);
    let mut r = DVector::zeros(p.len());
    let mut j = DMatrix::zeros(p.len(), 5);
    for (k, pk) in p.iter().enumerate() {
        let a = minv * (pk - c);
        let n = a.norm();
        let v = minv.transpose() * (a / n);
        let s = v.norm();
        r[k] = (n - radius) / s;
        let w = -1.0 / s;
        j[(k, 0)] = w * v.x * a.x;
        j[(k, 1)] = w * v.y * a.y;
        j[(k, 2)] = w * (v.x * a.y + v.y * a.x);
        j[(k, 3)] = w * v.x;
        j[(k, 4)] = w * v.y;
    }
    Ok((r, j))
}

/// Fit a level-turn-only session: raw samples `z` (n, 3), `radius` the field across the
/// turn axis (the horizontal intensity for level turns) or `None`.
pub fn fit_level_turns(
    z: ArrayView2<'_, f64>,
    radius: Option<f64>,
    threshold: f64,
    window: usize,
) -> Result<PlanarFit, CoreError> {
    let (all, finite) = rows(&z)?;
    let kept: Vec<Vector3<f64>> = all
        .iter()
        .zip(&finite)
        .filter(|(_, &k)| k)
        .map(|(v, _)| *v)
        .collect();
    if kept.len() < 20 {
        return Err(CoreError::NotEnoughData(format!(
            "{} finite magnetometer samples; the level-turn fit needs at least 20",
            kept.len()
        )));
    }
    let r0 = match radius {
        Some(r) if r.is_finite() && r > 0.0 => r,
        Some(r) => {
            return Err(CoreError::Parameter(format!(
                "the horizontal field must be positive; got {r}"
            )))
        }
        None => 1.0,
    };
    let shape = shape_of(&kept)?;
    let mu = Vector3::from(shape.centroid);
    let e1 = Vector3::from(shape.axes[0]);
    let e2 = Vector3::from(shape.axes[1]);
    let nrm = e1.cross(&e2).normalize();
    let project = |v: &Vector3<f64>| Vector2::new(e1.dot(&(v - mu)), e2.dot(&(v - mu)));
    let all_p: Vec<Vector2<f64>> = all.iter().map(project).collect();
    let mut flagged: Vec<bool> = finite.iter().map(|&k| !k).collect();
    let kept_p: Vec<Vector2<f64>> = kept.iter().map(project).collect();
    let mut theta = DVector::from_column_slice(&conic(&kept_p, r0)?);
    let mut last = None;
    for _ in 0..5 {
        let kp: Vec<Vector2<f64>> = all_p
            .iter()
            .zip(&flagged)
            .filter(|(_, &d)| !d)
            .map(|(v, _)| *v)
            .collect();
        if kp.len() < 20 {
            return Err(CoreError::Parameter(
                "the field is disturbed over most of the session; record away from steel and motors"
                    .to_string(),
            ));
        }
        let res = levenberg_marquardt(theta.clone(), 100, |th| residuals_2d(th, &kp, r0))?;
        theta = res.theta.clone();
        let (w, _) = residuals_2d(&theta, &all_p, r0)?;
        let w: Vec<f64> = w.iter().copied().collect();
        let keep: Vec<bool> = flagged.iter().map(|d| !d).collect();
        let sigma = 1.482_602_218_505_602 * median_abs(&w, &keep);
        let mut nf = disturbance_flags(&w, sigma, threshold, window);
        for (x, &fin) in nf.iter_mut().zip(&finite) {
            *x |= !fin;
        }
        let settled = nf == flagged;
        last = Some((res, kp.len()));
        if settled {
            break;
        }
        flagged = nf;
    }
    let (res, n_kept) = last.expect("one round");
    let dof = n_kept.saturating_sub(5);
    let s2 = res.cost / dof.max(1) as f64;
    let covariance: Option<Vec<f64>> =
        fisher_covariance(&res.jacobian).map(|c| c.iter().map(|v| v * s2).collect());
    let m2 = Matrix2::new(theta[0], theta[2], theta[2], theta[1]);
    let minv = m2.try_inverse().unwrap_or_else(Matrix2::identity);
    let c = Vector2::new(theta[3], theta[4]);
    let residuals = all_p
        .iter()
        .zip(&finite)
        .map(|(p, &k)| {
            if k {
                (minv * (p - c)).norm() - r0
            } else {
                f64::NAN
            }
        })
        .collect();
    let e = nalgebra::Matrix3x2::from_columns(&[e1, e2]);
    let sn = m2.determinant().abs().sqrt();
    let m3 = e * m2 * e.transpose() + nrm * nrm.transpose() * sn;
    let centre = mu + e * c;
    let b3 = centre - nrm * nrm.dot(&centre);
    let model = MagModel::new(m3, b3)?;
    let model_params = model.params()?;
    let nv = format!("[{:.4}, {:.4}, {:.4}]", nrm.x, nrm.y, nrm.z);
    let (sphere_covariance, null_directions) = lift(&plane_map(&e1, &e2), covariance.as_ref());
    Ok(PlanarFit {
        plane: [[e1.x, e1.y, e1.z], [e2.x, e2.y, e2.z]],
        normal: [nrm.x, nrm.y, nrm.z],
        theta: [theta[0], theta[1], theta[2], theta[3], theta[4]],
        origin: shape.centroid,
        covariance,
        sigma: s2.sqrt(),
        radius: r0,
        radius_known: radius.is_some(),
        residuals,
        flagged,
        chi2: res.cost / s2.max(1e-300),
        dof,
        model_params,
        undetermined: vec![
            format!("hard iron along the turn axis n = {nv} (raw frame): set to 0"),
            format!("scale along n = {nv}: set to the plane's mean scale"),
            format!("soft iron coupling n = {nv} with the plane: set to 0"),
        ],
        sphere_covariance,
        null_directions,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::rows::AffineRows;
    use ndarray::Array2;

    #[test]
    fn a_level_turn_gives_the_plane_and_names_the_axis() {
        let m =
            MagModel::from_params(&[1.1, 0.95, 1.02, 0.03, -0.02, 0.05, 12.0, -30.0, 4.5]).unwrap();
        let (h, z0) = (20.0, -44.0);
        let n = 400;
        let mut z = Array2::zeros((n, 3));
        for k in 0..n {
            let a = k as f64 * std::f64::consts::TAU / n as f64 * 2.0;
            let r = m.forward(&Vector3::new(h * a.cos(), h * a.sin(), z0));
            for c in 0..3 {
                z[[k, c]] = r[c];
            }
        }
        let shape = scatter_shape(z.view()).unwrap();
        assert!(shape.planarity < 1e-6, "{}", shape.planarity);
        let fit = fit_level_turns(z.view(), Some(h), 5.0, 0).unwrap();
        // The in-plane residuals vanish and the turn axis is M's image of z.
        assert!(
            fit.residuals.iter().all(|r| r.abs() < 1e-8),
            "{:?}",
            &fit.residuals[..3]
        );
        let axis =
            (m.m() * Vector3::new(1.0, 0.0, 0.0)).cross(&(m.m() * Vector3::new(0.0, 1.0, 0.0)));
        let nn = Vector3::from(fit.normal);
        assert!(axis.normalize().cross(&nn).norm() < 1e-8);
        assert_eq!(fit.undetermined.len(), 3);
    }

    #[test]
    fn the_plane_map_gives_the_ellipse_and_its_kernel_is_the_rest() {
        let (e1, e2) = (Vector3::new(0.8, 0.6, 0.0), Vector3::new(-0.48, 0.64, 0.6));
        let n = e1.cross(&e2).normalize();
        let theta: [f64; 5] = [1.1, 0.93, 0.04, 3.0, -2.0];
        let mu = Vector3::new(1.0, 2.0, -3.0);
        let m2 = Matrix2::new(theta[0], theta[2], theta[2], theta[1]);
        let e = nalgebra::Matrix3x2::from_columns(&[e1, e2]);
        let m3 = e * m2 * e.transpose() + n * n.transpose() * m2.determinant().sqrt();
        let c = mu + e * Vector2::new(theta[3], theta[4]);
        let p = MagModel::new(m3, c - n * n.dot(&c))
            .unwrap()
            .params()
            .unwrap();
        let a = plane_map(&e1, &e2);
        let got = &a * DVector::from_column_slice(&p);
        let want = [
            theta[0],
            theta[1],
            theta[2],
            theta[3] + e1.dot(&mu),
            theta[4] + e2.dot(&mu),
        ];
        for k in 0..5 {
            assert!(
                (got[k] - want[k]).abs() < 1e-12,
                "{k}: {} {}",
                got[k],
                want[k]
            );
        }
        let c5: Vec<f64> = (0..25)
            .map(|k| if k % 6 == 0 { 1.0 + k as f64 } else { 0.0 })
            .collect();
        let (cov, null) = lift(&a, Some(&c5));
        let c9 = DMatrix::from_row_slice(9, 9, &cov.unwrap());
        // the lifted covariance maps back onto the fit's: A C9 A' = C5
        let back = &a * &c9 * a.transpose();
        assert!((back - DMatrix::from_row_slice(5, 5, &c5)).norm() < 1e-9);
        for v in &null {
            let v = DVector::from_column_slice(v);
            assert!((v.norm() - 1.0).abs() < 1e-12);
            assert!((&a * &v).norm() < 1e-12);
            assert!((&c9 * &v).norm() < 1e-9);
        }
        // the hard iron along n is one of them
        let mut bn = DVector::zeros(9);
        for i in 0..3 {
            bn[6 + i] = n[i];
        }
        let along: f64 = null
            .iter()
            .map(|v| DVector::from_column_slice(v).dot(&bn).powi(2))
            .sum();
        assert!((along - 1.0).abs() < 1e-12);
    }
}
