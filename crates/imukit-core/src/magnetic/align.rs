//! The rotation between the magnetometer's (sphere) frame and the IMU's.
//!
//! At every rest k the accelerometer gives the up direction `u_k` (IMU frame) and the
//! calibrated magnetometer the field direction `v_k` (sphere frame). With `A` the
//! rotation from the sphere frame to the IMU frame, `h_k = A v_k`:
//!
//! - the angle between gravity and the field is the same at every rest (the dip),
//!   `u_k . A v_k = cos(psi)`, one residual per rest;
//! - the gyroscope's rotation `R_k` over the motion from rest k to rest k+1 (body at
//!   the end relative to the start) carries the field as it carries gravity,
//!   `A v_{k+1} = R_k^T A v_k`, three residuals per motion.
//!
//! Unknowns: `A = Exp(phi) A_0` (`phi` in the IMU frame) and `cos(psi)`. The residuals
//! are linear in the rests' direction noise (`e = G n`, the covariance of each rest's
//! direction from the covariance of its mean), and consecutive motions share a rest,
//! so their covariance `G Sigma G^T` is not diagonal: the fit is generalised least
//! squares, whitened by its Cholesky factor, and the covariance of `phi` is the inverse
//! Fisher information (scaled by chi^2/dof past its 99 % quantile). Each motion's
//! residual is the difference projected on the plane across the field (2 numbers).
//! The gyroscope's own error over a motion is neglected. Rests whose dip residual
//! leaves 5 times its noise (a disturbed field there) are flagged and left out. The
//! start is the best of the 24 signed axis permutations of the frame's handedness.

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use ndarray::{ArrayView2, ArrayView3};

use crate::field::gyro::tangent_basis;
use crate::field::lm::{covariance_scale, fisher_covariance, levenberg_marquardt};
use crate::field::so3::{exp, skew};
use crate::CoreError;

/// The alignment estimate.
#[derive(Debug, Clone)]
pub struct Alignment {
    /// `C` (3 x 3, row-major): the rotation from the IMU frame to the sphere frame,
    /// `h_sphere = C h_imu` (so the model in the IMU frame is `M C`).
    pub rotation: [f64; 9],
    /// Covariance (3 x 3, row-major, rad^2) of the rotation error `phi` in the IMU
    /// frame, `C^T = Exp(phi) C_hat^T`; `None` when singular.
    pub covariance: Option<Vec<f64>>,
    /// Inclination (dip below the horizontal, rad): `asin(-cos(psi))`.
    pub inclination: f64,
    /// Its std (rad).
    pub inclination_std: f64,
    /// Dip residual of each rest, `u_k . A v_k - cos(psi)` (NaN for flagged rests).
    pub dip_residuals: Vec<f64>,
    /// Rests left out (a disturbed field: the dip left its noise band).
    pub flagged: Vec<bool>,
    /// Norm of each motion's residual (rad), NaN where a rest at its ends is flagged
    /// or it has no rotation.
    pub motion_residuals: Vec<f64>,
    /// Chi-square of the whitened residuals and its degrees of freedom.
    pub chi2: f64,
    /// See `chi2`.
    pub dof: usize,
    /// The factor applied to the covariance (1 unless the chi-square is too large).
    pub covariance_scale: f64,
    /// True when `C` is improper (a left-handed magnetometer frame).
    pub improper: bool,
}

struct Problem<'a> {
    u: &'a [Vector3<f64>],
    v: &'a [Vector3<f64>],
    su: &'a [Matrix3<f64>],
    sv: &'a [Matrix3<f64>],
    motions: &'a [(usize, Matrix3<f64>)],
    keep: &'a [bool],
    a0: Matrix3<f64>,
}

/// Residuals, Jacobian (columns phi, cos psi) and the noise map `G` (residuals per
/// unit of the rests' direction noise, columns `[du_k, dv_k]` of every rest).
struct Linear {
    r: DVector<f64>,
    j: DMatrix<f64>,
    g: DMatrix<f64>,
    /// Row of each kept rest's dip residual.
    dip_rows: Vec<(usize, usize)>,
}

impl Problem<'_> {
    fn eval(&self, th: &DVector<f64>) -> Linear {
        let a = exp(&Vector3::new(th[0], th[1], th[2])) * self.a0;
        let k = self.u.len();
        let kept: Vec<usize> = (0..k).filter(|&i| self.keep[i]).collect();
        let ms: Vec<&(usize, Matrix3<f64>)> = self
            .motions
            .iter()
            .filter(|(i, _)| self.keep[*i] && self.keep[i + 1])
            .collect();
        let rows = kept.len() + 2 * ms.len();
        let mut r = DVector::zeros(rows);
        let mut j = DMatrix::zeros(rows, 4);
        let mut g = DMatrix::zeros(rows, 6 * k);
        let mut dip_rows = Vec::with_capacity(kept.len());
        for (row, &i) in kept.iter().enumerate() {
            let w = a * self.v[i];
            r[row] = self.u[i].dot(&w) - th[3];
            let d = w.cross(&self.u[i]);
            let dv = a.transpose() * self.u[i];
            for c in 0..3 {
                j[(row, c)] = d[c];
                g[(row, 6 * i + c)] = w[c];
                g[(row, 6 * i + 3 + c)] = dv[c];
            }
            j[(row, 3)] = -1.0;
            dip_rows.push((i, row));
        }
        for (m, (i, rk)) in ms.iter().enumerate() {
            let w0 = a * self.v[*i];
            let w1 = a * self.v[i + 1];
            let (e1, e2) = tangent_basis(&w1.normalize());
            let res = w1 - rk.transpose() * w0;
            let d = rk.transpose() * skew(&w0) - skew(&w1);
            let n0 = -(rk.transpose() * a);
            for (q, e) in [e1, e2].iter().enumerate() {
                let row = kept.len() + 2 * m + q;
                r[row] = e.dot(&res);
                let de = e.transpose() * d;
                let g1 = e.transpose() * a;
                let g0 = e.transpose() * n0;
                for c in 0..3 {
                    j[(row, c)] = de[c];
                    g[(row, 6 * (i + 1) + 3 + c)] = g1[c];
                    g[(row, 6 * i + 3 + c)] = g0[c];
                }
            }
        }
        Linear { r, j, g, dip_rows }
    }

    /// The lower Cholesky factor of the residuals' covariance `G Sigma G^T`.
    fn noise_factor(&self, g: &DMatrix<f64>) -> Result<DMatrix<f64>, CoreError> {
        let k = self.u.len();
        let mut sig = DMatrix::zeros(6 * k, 6 * k);
        for i in 0..k {
            for a in 0..3 {
                for b in 0..3 {
                    sig[(6 * i + a, 6 * i + b)] = self.su[i][(a, b)];
                    sig[(6 * i + 3 + a, 6 * i + 3 + b)] = self.sv[i][(a, b)];
                }
            }
        }
        let mut c = g * sig * g.transpose();
        let scale = (0..c.nrows())
            .map(|i| c[(i, i)])
            .fold(0.0, f64::max)
            .max(1e-300);
        for i in 0..c.nrows() {
            c[(i, i)] += 1e-12 * scale;
        }
        c.cholesky().map(|ch| ch.l()).ok_or_else(|| {
            CoreError::Parameter("the rests' noise covariance is not positive definite".to_string())
        })
    }
}

fn whiten(l: &DMatrix<f64>, x: &DMatrix<f64>) -> DMatrix<f64> {
    l.solve_lower_triangular(x).unwrap_or_else(|| x.clone())
}

fn signed_permutations(proper: bool) -> Vec<Matrix3<f64>> {
    let perms = [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ];
    let mut out = Vec::with_capacity(24);
    for p in perms {
        for s in 0..8 {
            let mut m = Matrix3::zeros();
            for (i, &c) in p.iter().enumerate() {
                m[(i, c)] = if s >> i & 1 == 1 { -1.0 } else { 1.0 };
            }
            if (m.determinant() > 0.0) == proper {
                out.push(m);
            }
        }
    }
    out
}

/// Unit directions and the covariance of each.
type Directions = (Vec<Vector3<f64>>, Vec<Matrix3<f64>>);

/// Unit directions of the rows of `x` and the covariance of each direction from the
/// covariance `cov` of the row: `P cov P^T / |x|^2`, `P = I - x x^T / |x|^2`.
fn directions(x: &ArrayView2<'_, f64>, cov: &ArrayView3<'_, f64>) -> Result<Directions, CoreError> {
    let mut d = Vec::with_capacity(x.nrows());
    let mut s = Vec::with_capacity(x.nrows());
    for i in 0..x.nrows() {
        let v = Vector3::new(x[[i, 0]], x[[i, 1]], x[[i, 2]]);
        let n = v.norm();
        let c = Matrix3::from_fn(|a, b| cov[[i, a, b]]);
        if !(n > 0.0 && v.iter().chain(c.iter()).all(|q| q.is_finite())) {
            return Err(CoreError::Parameter(
                "the rest means and their covariances must be finite and non-zero".to_string(),
            ));
        }
        let u = v / n;
        let p = Matrix3::identity() - u * u.transpose();
        d.push(u);
        s.push(p * c * p.transpose() / (n * n));
    }
    Ok((d, s))
}

/// Estimate the rotation from the IMU frame to the magnetometer's sphere frame.
///
/// `up` (K, 3): the accelerometer's mean specific force at each rest (IMU frame) with
/// `up_cov` (K, 3, 3) the covariance of each mean; `field` (K, 3), `field_cov`: the
/// calibrated magnetometer mean at each rest (sphere frame, any unit) and its
/// covariance; `rotations` (K-1, 3, 3): the gyroscope's rotation over each motion
/// between consecutive rests, with `has_rotation` (K-1,) false where there is none.
/// `proper`: the magnetometer frame is right-handed (the usual case; the sign of the
/// field cannot tell a rotation from its mirror).
pub fn align_to_imu(
    up: ArrayView2<'_, f64>,
    up_cov: ArrayView3<'_, f64>,
    field: ArrayView2<'_, f64>,
    field_cov: ArrayView3<'_, f64>,
    rotations: ArrayView3<'_, f64>,
    has_rotation: &[bool],
    proper: bool,
) -> Result<Alignment, CoreError> {
    let k = up.nrows();
    if up.ncols() != 3
        || field.dim() != (k, 3)
        || up_cov.dim() != (k, 3, 3)
        || field_cov.dim() != (k, 3, 3)
    {
        return Err(CoreError::Shape(format!(
            "up and field must be (K, 3) and their covariances (K, 3, 3); got {:?}, {:?}, {:?}, {:?}",
            up.dim(),
            field.dim(),
            up_cov.dim(),
            field_cov.dim()
        )));
    }
    let nm = k.saturating_sub(1);
    if rotations.dim() != (nm, 3, 3) || has_rotation.len() != nm {
        return Err(CoreError::Shape(format!(
            "rotations must be (K-1, 3, 3) = ({nm}, 3, 3) with K-1 flags; got {:?} and {}",
            rotations.dim(),
            has_rotation.len()
        )));
    }
    if k < 4 {
        return Err(CoreError::NotEnoughData(format!(
            "{k} rests; the alignment needs at least 4 in different orientations, 10 or more recommended"
        )));
    }
    let (u, su) = directions(&up, &up_cov)?;
    let (v, sv) = directions(&field, &field_cov)?;
    let motions: Vec<(usize, Matrix3<f64>)> = (0..nm)
        .filter(|&i| has_rotation[i])
        .map(|i| (i, Matrix3::from_fn(|a, b| rotations[[i, a, b]])))
        .collect();
    let every = vec![true; k];
    let mut keep = every.clone();
    // the rests and motions of every problem below; each takes its own keep and a0
    let all = Problem {
        u: &u,
        v: &v,
        su: &su,
        sv: &sv,
        motions: &motions,
        keep: &every,
        a0: Matrix3::identity(),
    };
    let start =
        |a0: Matrix3<f64>| u.iter().zip(&v).map(|(x, y)| x.dot(&(a0 * y))).sum::<f64>() / k as f64;
    let mut best: Option<(f64, Matrix3<f64>)> = None;
    for a0 in signed_permutations(proper) {
        let p = Problem { a0, ..all };
        let th0 = DVector::from_vec(vec![0.0, 0.0, 0.0, start(a0)]);
        let Ok(res) = levenberg_marquardt(th0, 50, |th| {
            let l = p.eval(th);
            Ok((l.r, l.j))
        }) else {
            continue;
        };
        let a = exp(&Vector3::new(res.theta[0], res.theta[1], res.theta[2])) * a0;
        if best.as_ref().is_none_or(|(c, _)| res.cost < *c) {
            best = Some((res.cost, a));
        }
    }
    let (_, mut a0) = best.ok_or_else(|| {
        CoreError::Parameter("the alignment fit failed from every start".to_string())
    })?;
    let mut last = None;
    for _ in 0..4 {
        let p = Problem {
            keep: &keep,
            a0,
            ..all
        };
        let th0 = DVector::from_vec(vec![0.0, 0.0, 0.0, start(a0)]);
        let lin0 = p.eval(&th0);
        let l = p.noise_factor(&lin0.g)?;
        let res = levenberg_marquardt(th0, 100, |th| {
            let lin = p.eval(th);
            let r = whiten(
                &l,
                &DMatrix::from_column_slice(lin.r.len(), 1, lin.r.as_slice()),
            );
            Ok((DVector::from_column_slice(r.as_slice()), whiten(&l, &lin.j)))
        })?;
        a0 = exp(&Vector3::new(res.theta[0], res.theta[1], res.theta[2])) * a0;
        let p = Problem { a0, ..p };
        let th = DVector::from_vec(vec![0.0, 0.0, 0.0, res.theta[3]]);
        let lin = p.eval(&th);
        let l = p.noise_factor(&lin.g)?;
        // Dip residual of every rest against its own noise (G Sigma G^T's diagonal).
        let gs = &lin.g;
        let mut new_keep = keep.clone();
        for i in 0..k {
            let w = a0 * v[i];
            let d = u[i].dot(&w) - res.theta[3];
            let var = (w.transpose() * su[i] * w)[(0, 0)]
                + ((a0.transpose() * u[i]).transpose() * sv[i] * (a0.transpose() * u[i]))[(0, 0)];
            new_keep[i] = d.abs() <= 5.0 * var.max(1e-300).sqrt();
        }
        let _ = gs;
        let settled = new_keep == keep || new_keep.iter().filter(|&&x| x).count() < 4;
        last = Some((res.theta[3], lin, l, res.cost));
        if settled {
            break;
        }
        keep = new_keep;
    }
    let (cpsi_hat, lin, l, chi2) = last.expect("one round");
    let jw = whiten(&l, &lin.j);
    let dof = lin.r.len().saturating_sub(4);
    let scale = covariance_scale(chi2, dof);
    let cov = fisher_covariance(&jw).map(|c| c * scale);
    let cpsi = cpsi_hat.clamp(-1.0, 1.0);
    let var_c = cov.as_ref().map_or(f64::NAN, |c| c[(3, 3)]);
    let c = a0.transpose();
    let mut dip = vec![f64::NAN; k];
    for &(i, row) in &lin.dip_rows {
        dip[i] = lin.r[row];
    }
    let motion_residuals = (0..nm)
        .map(|i| match motions.iter().find(|(j, _)| *j == i) {
            Some((_, r)) if keep[i] && keep[i + 1] => {
                (a0 * v[i + 1] - r.transpose() * a0 * v[i]).norm()
            }
            _ => f64::NAN,
        })
        .collect();
    Ok(Alignment {
        rotation: [
            c[(0, 0)],
            c[(0, 1)],
            c[(0, 2)],
            c[(1, 0)],
            c[(1, 1)],
            c[(1, 2)],
            c[(2, 0)],
            c[(2, 1)],
            c[(2, 2)],
        ],
        covariance: cov.map(|c| {
            let mut out = Vec::with_capacity(9);
            for a in 0..3 {
                for b in 0..3 {
                    out.push(c[(a, b)]);
                }
            }
            out
        }),
        inclination: (-cpsi).asin(),
        inclination_std: var_c.sqrt() / (1.0 - cpsi * cpsi).max(1e-300).sqrt(),
        dip_residuals: dip,
        flagged: keep.iter().map(|q| !q).collect(),
        motion_residuals,
        chi2,
        dof,
        covariance_scale: scale,
        improper: a0.determinant() < 0.0,
    })
}

#[cfg(test)]
mod tests;
