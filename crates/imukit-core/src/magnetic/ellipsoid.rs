//! The algebraic ellipsoid fit: the usual tool, and the start of the maximum-likelihood
//! fit ([`super::fit`]).
//!
//! On samples centred at their mean and scaled by their spread, the quadric
//! `x^T A x + 2 g^T x = 1` is fitted by linear least squares (9 unknowns; the normal
//! equations of a 9-column design, accumulated sample by sample). Its centre is
//! `c = -A^-1 g`; with `k = 1 + c^T A c` the ellipsoid is `(x - c)^T (A / k) (x - c) = 1`,
//! so `M^-1 = F sqrtm(A / k)` (the symmetric square root) maps it onto the sphere of
//! radius `F`. It minimises an algebraic distance, not the noise's likelihood, and is
//! biased by noise and uneven coverage. [`conic`] is the same in two dimensions.

use nalgebra::{DMatrix, DVector, SMatrix, SVector, Vector2, Vector3};

use crate::CoreError;

/// Normal equations of the design rows `phi` against 1: `(sum phi phi^T, sum phi)`.
fn normal_equations<const P: usize, I: Iterator<Item = [f64; P]>>(
    rows: I,
) -> (SMatrix<f64, P, P>, SVector<f64, P>, usize) {
    let mut a = SMatrix::<f64, P, P>::zeros();
    let mut y = SVector::<f64, P>::zeros();
    let mut n = 0;
    for r in rows {
        for i in 0..P {
            y[i] += r[i];
            for j in i..P {
                a[(i, j)] += r[i] * r[j];
            }
        }
        n += 1;
    }
    for i in 0..P {
        for j in 0..i {
            a[(i, j)] = a[(j, i)];
        }
    }
    (a, y, n)
}

fn solve<const P: usize>(
    a: SMatrix<f64, P, P>,
    y: SVector<f64, P>,
) -> Result<SVector<f64, P>, CoreError> {
    let a = DMatrix::from_fn(P, P, |i, j| a[(i, j)]);
    let svd = a.svd(true, true);
    let smax = svd.singular_values.max();
    if !(smax.is_finite() && svd.singular_values.min() > 1e-12 * smax) {
        return Err(not_determined());
    }
    let y = DVector::from_fn(P, |i, _| y[i]);
    let x = svd.solve(&y, 0.0).map_err(|_| not_determined())?;
    Ok(SVector::<f64, P>::from_fn(|i, _| x[i]))
}

fn not_determined() -> CoreError {
    CoreError::NotEnoughData(
        "the samples do not determine an ellipsoid: they are too few or do not leave a plane; \
         turn the sensor through many directions (or use the level-turn fit)"
            .to_string(),
    )
}

/// Centre, spread and mean of the finite rows of `z`.
fn centre_and_scale<const D: usize>(z: &[SVector<f64, D>]) -> (SVector<f64, D>, f64) {
    let n = z.len().max(1) as f64;
    let mu = z.iter().fold(SVector::<f64, D>::zeros(), |a, v| a + v) / n;
    let s = (z.iter().map(|v| (v - mu).norm_squared()).sum::<f64>() / n).sqrt();
    (mu, if s > 0.0 { s } else { 1.0 })
}

/// The quadric fit [`ellipsoid`] and [`conic`] share, in `D` dimensions with `P`
/// unknowns: `design` is the row of a centred, scaled sample `x`, `quadric` the fitted
/// unknowns as `(A, g)` of `x^T A x + 2 g^T x = 1`. Returns the symmetric `M` (D x D)
/// and the centre `b` of `z = M u + b` with `|u| = radius`.
fn quadric_fit<const D: usize, const P: usize>(
    z: &[SVector<f64, D>],
    radius: f64,
    what: &str,
    design: impl Fn(&SVector<f64, D>) -> [f64; P],
    quadric: impl Fn(&SVector<f64, P>) -> (DMatrix<f64>, DVector<f64>),
) -> Result<(DMatrix<f64>, DVector<f64>), CoreError> {
    if z.len() < P {
        return Err(CoreError::NotEnoughData(format!(
            "the {what} fit needs at least {P} samples; got {}",
            z.len()
        )));
    }
    let (mu, s) = centre_and_scale(z);
    let (a, y, _) = normal_equations(z.iter().map(|v| design(&((v - mu) / s))));
    let (q, g) = quadric(&solve(a, y)?);
    let qinv = q.clone().try_inverse().ok_or_else(not_determined)?;
    let c = -(&qinv * &g);
    let k = 1.0 + c.dot(&(&q * &c));
    let eig = (q / k).symmetric_eigen();
    if !(k > 0.0 && eig.eigenvalues.iter().all(|&l| l > 0.0 && l.is_finite())) {
        return Err(not_determined());
    }
    // M' = (F sqrtm(A/k))^-1 in the scaled coordinates; M = s M', b = s c + mu.
    let d = DMatrix::from_diagonal(&eig.eigenvalues.map(|l| s / (radius * l.sqrt())));
    let m = &eig.eigenvectors * d * eig.eigenvectors.transpose();
    Ok((m, c * s + DVector::from_column_slice(mu.as_slice())))
}

/// The ellipsoid fit of raw samples `z` to the sphere of radius `field_norm`: the
/// symmetric `M` and `b` of `z = M h + b`, as the 9 parameters of
/// [`super::model::MagModel`]. Refused when the samples do not determine an ellipsoid.
pub fn ellipsoid(z: &[Vector3<f64>], field_norm: f64) -> Result<[f64; 9], CoreError> {
    let (m, b) = quadric_fit(
        z,
        field_norm,
        "ellipsoid",
        |x| {
            [
                x.x * x.x,
                x.y * x.y,
                x.z * x.z,
                2.0 * x.x * x.y,
                2.0 * x.x * x.z,
                2.0 * x.y * x.z,
                2.0 * x.x,
                2.0 * x.y,
                2.0 * x.z,
            ]
        },
        |th| {
            let q = [
                th[0], th[3], th[4], th[3], th[1], th[5], th[4], th[5], th[2],
            ];
            (
                DMatrix::from_row_slice(3, 3, &q),
                DVector::from_column_slice(&[th[6], th[7], th[8]]),
            )
        },
    )?;
    Ok([
        m[(0, 0)],
        m[(1, 1)],
        m[(2, 2)],
        0.5 * (m[(0, 1)] + m[(1, 0)]),
        0.5 * (m[(0, 2)] + m[(2, 0)]),
        0.5 * (m[(1, 2)] + m[(2, 1)]),
        b[0],
        b[1],
        b[2],
    ])
}

/// The conic (ellipse) fit of planar points `p` to the circle of radius `radius`:
/// `[m_11, m_22, m_12, c_1, c_2]` of `p = M2 q + c` with `M2` symmetric.
pub fn conic(p: &[Vector2<f64>], radius: f64) -> Result<[f64; 5], CoreError> {
    let (m, b) = quadric_fit(
        p,
        radius,
        "ellipse",
        |x| [x.x * x.x, x.y * x.y, 2.0 * x.x * x.y, 2.0 * x.x, 2.0 * x.y],
        |th| {
            (
                DMatrix::from_row_slice(2, 2, &[th[0], th[2], th[2], th[1]]),
                DVector::from_column_slice(&[th[3], th[4]]),
            )
        },
    )?;
    Ok([
        m[(0, 0)],
        m[(1, 1)],
        0.5 * (m[(0, 1)] + m[(1, 0)]),
        b[0],
        b[1],
    ])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::magnetic::model::MagModel;
    use crate::models::rows::AffineRows;
    use nalgebra::Matrix2;

    pub(crate) fn sphere(k: usize) -> Vec<Vector3<f64>> {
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
    fn exact_ellipsoid_is_recovered() {
        let truth = [1.1, 0.95, 1.02, 0.03, -0.02, 0.05, 12.0, -30.0, 4.5];
        let m = MagModel::from_params(&truth).unwrap();
        let z: Vec<_> = sphere(200).iter().map(|u| m.forward(&(u * 48.0))).collect();
        let fit = ellipsoid(&z, 48.0).unwrap();
        for (e, t) in fit.iter().zip(truth) {
            assert!((e - t).abs() < 1e-8 * (1.0 + t.abs()), "{e} {t}");
        }
    }

    #[test]
    fn exact_ellipse_is_recovered() {
        let (m, c) = (Matrix2::new(1.2, 0.1, 0.1, 0.9), Vector2::new(3.0, -2.0));
        let p: Vec<_> = (0..50)
            .map(|i| {
                let a = i as f64 * 0.13;
                m * Vector2::new(a.cos(), a.sin()) * 20.0 + c
            })
            .collect();
        let fit = conic(&p, 20.0).unwrap();
        let truth = [1.2, 0.9, 0.1, 3.0, -2.0];
        for (e, t) in fit.iter().zip(truth) {
            assert!((e - t).abs() < 1e-8 * (1.0 + f64::abs(t)), "{e} {t}");
        }
    }

    #[test]
    fn a_plane_of_samples_is_refused() {
        let z: Vec<_> = (0..100)
            .map(|i| {
                let a = i as f64 * 0.1;
                Vector3::new(a.cos(), a.sin(), 0.3) * 40.0
            })
            .collect();
        assert!(ellipsoid(&z, 40.0).is_err());
    }
}
