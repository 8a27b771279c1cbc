//! The strapdown scenario and its error dynamics F(t) in closed form.

use nalgebra::{DMatrix, Matrix3, Vector3};
use ndarray::{ArrayView1, ArrayView2};

use crate::CoreError;

/// Skew-symmetric matrix `[v x]`.
pub(crate) fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v[2], v[1], v[2], 0.0, -v[0], -v[1], v[0], 0.0)
}

/// Rotation matrix `exp([a x])` of the axis-angle vector `a` (Rodrigues).
pub fn rotation(a: &Vector3<f64>) -> Matrix3<f64> {
    let angle = a.norm();
    if angle < 1e-300 {
        return Matrix3::identity();
    }
    let k = skew(&(a / angle));
    Matrix3::identity() + k * angle.sin() + (k * k) * (1.0 - angle.cos())
}

/// A constant-rate strapdown scenario and the compensation of both kinds.
#[derive(Debug, Clone)]
pub struct Strapdown {
    /// Body to navigation rotation at t = 0.
    pub c0: Matrix3<f64>,
    /// Constant body rate relative to the navigation frame (rad/s, body axes).
    pub rate_b: Vector3<f64>,
    /// Specific force in the navigation frame (m/s^2).
    pub f_n: Vector3<f64>,
    /// Rate of the navigation frame sensed by the gyroscopes (rad/s, nav axes).
    pub w_in: Vector3<f64>,
    /// Accelerometer compensation `M^+` (3, Na).
    pub pinv_a: DMatrix<f64>,
    /// Gyroscope compensation `M^+` (3, Ng).
    pub pinv_g: DMatrix<f64>,
}

fn vector3(name: &str, v: ArrayView1<'_, f64>) -> Result<Vector3<f64>, CoreError> {
    if v.len() != 3 {
        return Err(CoreError::Shape(format!(
            "{name} must be (3,); got ({},)",
            v.len()
        )));
    }
    Ok(Vector3::new(v[0], v[1], v[2]))
}

pub(crate) fn dmatrix(
    name: &str,
    m: ArrayView2<'_, f64>,
    shape: (Option<usize>, Option<usize>),
) -> Result<DMatrix<f64>, CoreError> {
    let (r, c) = m.dim();
    if shape.0.is_some_and(|x| x != r) || shape.1.is_some_and(|x| x != c) {
        let want = |d: Option<usize>| d.map_or("any".to_string(), |x| x.to_string());
        return Err(CoreError::Shape(format!(
            "{name} must be ({}, {}); got ({r}, {c})",
            want(shape.0),
            want(shape.1)
        )));
    }
    if m.iter().any(|x| !x.is_finite()) {
        return Err(CoreError::Parameter(format!("{name} must be finite")));
    }
    Ok(DMatrix::from_fn(r, c, |i, j| m[[i, j]]))
}

impl Strapdown {
    /// The scenario from arrays: `c0` (3, 3), `rate_b`, `f_n`, `w_in` (3,),
    /// `pinv_a` (3, Na) and `pinv_g` (3, Ng).
    pub fn new(
        c0: ArrayView2<'_, f64>,
        rate_b: ArrayView1<'_, f64>,
        f_n: ArrayView1<'_, f64>,
        w_in: ArrayView1<'_, f64>,
        pinv_a: ArrayView2<'_, f64>,
        pinv_g: ArrayView2<'_, f64>,
    ) -> Result<Self, CoreError> {
        let c = dmatrix("c0", c0, (Some(3), Some(3)))?;
        let vecs = [
            vector3("rate_b", rate_b)?,
            vector3("f_n", f_n)?,
            vector3("w_in", w_in)?,
        ];
        if vecs.iter().any(|v| v.iter().any(|x| !x.is_finite())) {
            return Err(CoreError::Parameter(
                "rate_b, f_n and w_in must be finite".to_string(),
            ));
        }
        Ok(Strapdown {
            c0: Matrix3::from_fn(|i, j| c[(i, j)]),
            rate_b: vecs[0],
            f_n: vecs[1],
            w_in: vecs[2],
            pinv_a: dmatrix("pinv_a", pinv_a, (Some(3), None))?,
            pinv_g: dmatrix("pinv_g", pinv_g, (Some(3), None))?,
        })
    }

    /// Calibration parameters of the accelerometers (4 Na).
    pub fn na(&self) -> usize {
        4 * self.pinv_a.ncols()
    }

    /// Calibration parameters of the gyroscopes (4 Ng).
    pub fn ng(&self) -> usize {
        4 * self.pinv_g.ncols()
    }

    /// Whether the body turns (the scenario, hence F(t), varies with time).
    pub fn rotating(&self) -> bool {
        self.rate_b.iter().any(|&x| x != 0.0)
    }

    /// Body to navigation rotation at time t.
    pub fn c(&self, t: f64) -> Matrix3<f64> {
        self.c0 * rotation(&(self.rate_b * t))
    }

    /// Sensed specific force and rate (body axes) under the rotation `c`.
    fn inputs(&self, c: &Matrix3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        let ct = c.transpose();
        (ct * self.f_n, self.rate_b + ct * self.w_in)
    }

    /// (3, 4N) `d z_hat / d theta` at the true input z (outputs exactly
    /// `M z + b`): sensor i's block is `-M^+[:, i] (z^T, 1)`.
    fn jacobian(pinv: &DMatrix<f64>, z: &Vector3<f64>) -> DMatrix<f64> {
        let zz = [z[0], z[1], z[2], 1.0];
        DMatrix::from_fn(3, 4 * pinv.ncols(), |r, col| {
            -(pinv[(r, col / 4)] * zz[col % 4])
        })
    }

    /// The rotation C(t) and the Jacobians `J_a(f_b(t))` (3, na), `J_g(w_b(t))` (3, ng).
    pub fn jacobians(&self, t: f64) -> (Matrix3<f64>, DMatrix<f64>, DMatrix<f64>) {
        let c = self.c(t);
        let (f_b, w_b) = self.inputs(&c);
        let ja = Self::jacobian(&self.pinv_a, &f_b);
        let jg = Self::jacobian(&self.pinv_g, &w_b);
        (c, ja, jg)
    }

    /// Error dynamics F(t) over `[psi, dv, dp, dtheta_a, dtheta_g]`.
    pub fn error_dynamics(&self, t: f64) -> DMatrix<f64> {
        let (na, ng) = (self.na(), self.ng());
        let (c, ja, jg) = self.jacobians(t);
        let rotate = |j: &DMatrix<f64>| {
            DMatrix::from_fn(3, j.ncols(), |r, col| {
                (0..3).map(|m| c[(r, m)] * j[(m, col)]).sum::<f64>()
            })
        };
        let mut f = DMatrix::zeros(9 + na + ng, 9 + na + ng);
        f.view_mut((0, 9 + na), (3, ng)).copy_from(&(-rotate(&jg)));
        f.view_mut((3, 0), (3, 3)).copy_from(&skew(&self.f_n));
        f.view_mut((3, 9), (3, na)).copy_from(&rotate(&ja));
        f.view_mut((6, 3), (3, 3)).fill_with_identity();
        f
    }
}
