//! The two field models as types: each owns its parameter vector layout, its
//! forward map (raw from true), its inverse (compensation, true from raw) and the
//! Jacobian of the forward map with respect to its parameters.
//!
//! - [`AccelModel`]: `raw = M a + b`, `M` lower triangular (the body frame is fixed
//!   by convention: x along the accelerometer's x axis, y in the plane of its x and
//!   y axes), 9 parameters `[m11, m21, m22, m31, m32, m33, b1, b2, b3]`;
//! - [`GyroModel`]: `raw_g = M_g w + S_g a + b_g`, `M_g` full 3 x 3, optional
//!   g-sensitivity `S_g`; parameters `[vec(M_g) row by row (9), b_g (3), vec(S_g)
//!   row by row (9, only when S_g is part of the model)]`.

use nalgebra::{DMatrix, Matrix3, SMatrix, Vector3};
use ndarray::{Array2, Array3, ArrayView2};

use crate::models::rows::{check_rows, map_rows, row, Affine3, AffineRows};
use crate::CoreError;

/// The accelerometer of a field calibration: `raw = M a + b`, `M` lower triangular.
#[derive(Debug, Clone, PartialEq)]
pub struct AccelModel {
    affine: Affine3,
}

impl AccelModel {
    /// Number of parameters.
    pub const PARAMETERS: usize = 9;
    /// Names of the parameters, in vector order.
    pub const PARAMETER_NAMES: [&'static str; 9] = [
        "m_11", "m_21", "m_22", "m_31", "m_32", "m_33", "b_1", "b_2", "b_3",
    ];
    /// (row, column) in `M` of the six free entries, in parameter order.
    pub const M_ENTRIES: [(usize, usize); 6] = [(0, 0), (1, 0), (1, 1), (2, 0), (2, 1), (2, 2)];

    /// The model of the 9 parameters; refused when `M` is singular or not finite.
    pub fn from_params(theta: &[f64]) -> Result<Self, CoreError> {
        if theta.len() != Self::PARAMETERS {
            return Err(CoreError::Shape(format!(
                "the accelerometer model has 9 parameters; got {}",
                theta.len()
            )));
        }
        let mut m = Matrix3::zeros();
        for (k, &(i, j)) in Self::M_ENTRIES.iter().enumerate() {
            m[(i, j)] = theta[k];
        }
        Self::new(m, Vector3::new(theta[6], theta[7], theta[8]))
    }

    /// The model of a lower-triangular `M` and `b`; refused when `M` has an entry
    /// above the diagonal, is singular, or is not finite.
    pub fn new(m: Matrix3<f64>, b: Vector3<f64>) -> Result<Self, CoreError> {
        if m[(0, 1)] != 0.0 || m[(0, 2)] != 0.0 || m[(1, 2)] != 0.0 {
            return Err(CoreError::Parameter(
                "the accelerometer M must be lower triangular (the body frame convention)"
                    .to_string(),
            ));
        }
        if !(m.iter().chain(b.iter()).all(|v| v.is_finite())) {
            return Err(CoreError::Parameter(
                "the accelerometer model must be finite".to_string(),
            ));
        }
        if (0..3).any(|i| m[(i, i)] == 0.0) {
            return Err(CoreError::Parameter(
                "the accelerometer M is singular (a zero scale factor)".to_string(),
            ));
        }
        let minv = m
            .try_inverse()
            .ok_or_else(|| CoreError::Parameter("the accelerometer M is singular".to_string()))?;
        Ok(AccelModel {
            affine: Affine3 { m, b, minv },
        })
    }

    /// The 9 parameters.
    pub fn params(&self) -> [f64; 9] {
        self.affine.params(&Self::M_ENTRIES)
    }
}

impl AffineRows<9> for AccelModel {
    const INPUT: &'static str = "a";
    const OUTPUT: &'static str = "raw";

    /// `M` (lower triangular), `b`, `M^-1`.
    fn affine(&self) -> &Affine3 {
        &self.affine
    }

    /// `d forward(a) / d params` (3 x 9) at the true specific force `a`.
    fn jacobian(&self, a: &Vector3<f64>) -> SMatrix<f64, 3, 9> {
        let mut j = SMatrix::<f64, 3, 9>::zeros();
        for (k, &(i, c)) in Self::M_ENTRIES.iter().enumerate() {
            j[(i, k)] = a[c];
        }
        for i in 0..3 {
            j[(i, 6 + i)] = 1.0;
        }
        j
    }
}

/// The gyroscope of a field calibration: `raw_g = M_g w + S_g a + b_g`.
#[derive(Debug, Clone, PartialEq)]
pub struct GyroModel {
    m: Matrix3<f64>,
    b: Vector3<f64>,
    s: Option<Matrix3<f64>>,
    minv: Matrix3<f64>,
}

impl GyroModel {
    /// The model; refused when `M_g` is singular or anything is not finite.
    pub fn new(
        m: Matrix3<f64>,
        b: Vector3<f64>,
        s: Option<Matrix3<f64>>,
    ) -> Result<Self, CoreError> {
        let finite = m.iter().chain(b.iter()).all(|v| v.is_finite())
            && s.is_none_or(|s| s.iter().all(|v| v.is_finite()));
        if !finite {
            return Err(CoreError::Parameter(
                "the gyroscope model must be finite".to_string(),
            ));
        }
        let minv = m
            .try_inverse()
            .filter(|inv| inv.iter().all(|v| v.is_finite()))
            .ok_or_else(|| CoreError::Parameter("the gyroscope M_g is singular".to_string()))?;
        Ok(GyroModel { m, b, s, minv })
    }

    /// The model of a parameter vector (12 entries without S_g, 21 with).
    pub fn from_params(theta: &[f64]) -> Result<Self, CoreError> {
        let s = match theta.len() {
            12 => None,
            21 => Some(Matrix3::from_row_slice(&theta[12..21])),
            n => {
                return Err(CoreError::Shape(format!(
                    "the gyroscope model has 12 parameters (21 with S_g); got {n}"
                )))
            }
        };
        Self::new(
            Matrix3::from_row_slice(&theta[..9]),
            Vector3::new(theta[9], theta[10], theta[11]),
            s,
        )
    }

    /// Number of parameters: 12, or 21 with S_g.
    pub fn parameter_count(&self) -> usize {
        if self.s.is_some() {
            21
        } else {
            12
        }
    }

    /// Names of the parameters, in vector order.
    pub fn parameter_names(&self) -> Vec<String> {
        let mut out = Vec::with_capacity(self.parameter_count());
        for i in 1..=3 {
            for j in 1..=3 {
                out.push(format!("m_{i}{j}"));
            }
        }
        for i in 1..=3 {
            out.push(format!("b_{i}"));
        }
        if self.s.is_some() {
            for i in 1..=3 {
                for j in 1..=3 {
                    out.push(format!("s_{i}{j}"));
                }
            }
        }
        out
    }

    /// The parameter vector.
    pub fn params(&self) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.parameter_count());
        for i in 0..3 {
            for j in 0..3 {
                out.push(self.m[(i, j)]);
            }
        }
        out.extend(self.b.iter());
        if let Some(s) = &self.s {
            for i in 0..3 {
                for j in 0..3 {
                    out.push(s[(i, j)]);
                }
            }
        }
        out
    }

    /// `M_g`.
    pub fn m(&self) -> &Matrix3<f64> {
        &self.m
    }

    /// `b_g`.
    pub fn b(&self) -> &Vector3<f64> {
        &self.b
    }

    /// `S_g`, when part of the model.
    pub fn s(&self) -> Option<&Matrix3<f64>> {
        self.s.as_ref()
    }

    fn require_force(&self, given: bool) -> Result<(), CoreError> {
        if self.s.is_some() && !given {
            return Err(CoreError::Parameter(
                "this gyroscope model has a g-sensitivity S_g: give the specific force a (m/s^2)"
                    .to_string(),
            ));
        }
        Ok(())
    }

    fn offset(&self, a: Option<&Vector3<f64>>) -> Result<Vector3<f64>, CoreError> {
        self.require_force(a.is_some())?;
        Ok(match (&self.s, a) {
            (Some(s), Some(a)) => self.b + s * a,
            _ => self.b,
        })
    }

    /// Raw output from the true rate `w` (and specific force `a`, needed with S_g).
    pub fn forward(
        &self,
        w: &Vector3<f64>,
        a: Option<&Vector3<f64>>,
    ) -> Result<Vector3<f64>, CoreError> {
        Ok(self.m * w + self.offset(a)?)
    }

    /// True rate from the raw output: `M_g^-1 (raw - S_g a - b_g)`.
    pub fn compensate(
        &self,
        raw: &Vector3<f64>,
        a: Option<&Vector3<f64>>,
    ) -> Result<Vector3<f64>, CoreError> {
        Ok(self.minv * (raw - self.offset(a)?))
    }

    /// `d forward(w, a) / d params` (3 x 12, or 3 x 21 with S_g).
    pub fn jacobian(
        &self,
        w: &Vector3<f64>,
        a: Option<&Vector3<f64>>,
    ) -> Result<DMatrix<f64>, CoreError> {
        self.offset(a)?;
        let mut j = DMatrix::zeros(3, self.parameter_count());
        for i in 0..3 {
            for c in 0..3 {
                j[(i, 3 * i + c)] = w[c];
            }
            j[(i, 9 + i)] = 1.0;
            if let (Some(_), Some(a)) = (&self.s, a) {
                for c in 0..3 {
                    j[(i, 12 + 3 * i + c)] = a[c];
                }
            }
        }
        Ok(j)
    }

    fn paired(
        &self,
        x: &ArrayView2<'_, f64>,
        a: &Option<ArrayView2<'_, f64>>,
    ) -> Result<(), CoreError> {
        check_rows("the rate", x)?;
        if let Some(a) = a {
            if a.dim() != x.dim() {
                return Err(CoreError::Shape(format!(
                    "the specific force must be (n, 3) like the rate {:?}; got {:?}",
                    x.dim(),
                    a.dim()
                )));
            }
        }
        Ok(())
    }

    /// `forward` of every row of `w` (n, 3), with `a` (n, 3) when the model has S_g.
    pub fn forward_rows(
        &self,
        w: ArrayView2<'_, f64>,
        a: Option<ArrayView2<'_, f64>>,
    ) -> Result<Array2<f64>, CoreError> {
        self.paired(&w, &a)?;
        self.require_force(a.is_some())?;
        Ok(map_rows(&w, |i, v| {
            let ai = a.as_ref().map(|a| row(a, i));
            self.forward(&v, ai.as_ref()).expect("checked above")
        }))
    }

    /// `compensate` of every row of `raw` (n, 3), with `a` (n, 3) when the model has S_g.
    pub fn compensate_rows(
        &self,
        raw: ArrayView2<'_, f64>,
        a: Option<ArrayView2<'_, f64>>,
    ) -> Result<Array2<f64>, CoreError> {
        self.paired(&raw, &a)?;
        self.require_force(a.is_some())?;
        Ok(map_rows(&raw, |i, v| {
            let ai = a.as_ref().map(|a| row(a, i));
            self.compensate(&v, ai.as_ref()).expect("checked above")
        }))
    }

    /// `jacobian` at every row of `w` (n, 3), with `a` (n, 3) when the model has
    /// S_g: (n, 3, P).
    pub fn jacobian_rows(
        &self,
        w: ArrayView2<'_, f64>,
        a: Option<ArrayView2<'_, f64>>,
    ) -> Result<Array3<f64>, CoreError> {
        self.paired(&w, &a)?;
        self.require_force(a.is_some())?;
        let mut out = Array3::zeros((w.nrows(), 3, self.parameter_count()));
        for (k, mut jk) in out.outer_iter_mut().enumerate() {
            let ak = a.as_ref().map(|a| row(a, k));
            let j = self.jacobian(&row(&w, k), ak.as_ref())?;
            jk.indexed_iter_mut().for_each(|((i, p), v)| *v = j[(i, p)]);
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn accel() -> AccelModel {
        AccelModel::from_params(&[1.02, 0.011, 0.985, -0.013, 0.007, 1.03, 0.12, -0.31, 0.05])
            .unwrap()
    }

    fn gyro(with_s: bool) -> GyroModel {
        let m = Matrix3::new(1.02, 0.01, -0.015, -0.008, 0.97, 0.02, 0.012, -0.01, 1.04);
        let s = Matrix3::new(1e-3, -2e-4, 5e-4, 3e-4, -8e-4, 1e-4, -6e-4, 2e-4, 9e-4);
        GyroModel::new(m, Vector3::new(0.01, -0.02, 0.005), with_s.then_some(s)).unwrap()
    }

    fn vectors() -> Vec<Vector3<f64>> {
        (0..20)
            .map(|i| {
                let x = i as f64;
                Vector3::new((1.3 * x).sin() * 9.0, (0.7 * x).cos() * 4.0, 2.0 - 0.3 * x)
            })
            .collect()
    }

    #[test]
    fn accel_params_round_trip_and_layout_is_lower_triangular() {
        let m = accel();
        let back = AccelModel::from_params(&m.params()).unwrap();
        assert_eq!(back, m);
        assert_eq!(m.m()[(0, 1)], 0.0);
        assert_eq!(m.m()[(2, 1)], 0.007);
        assert!(AccelModel::new(
            Matrix3::identity() + Matrix3::from_fn(|i, j| if (i, j) == (0, 2) { 0.1 } else { 0.0 }),
            Vector3::zeros()
        )
        .is_err());
    }

    #[test]
    fn accel_compensate_inverts_forward() {
        let m = accel();
        for a in vectors() {
            let back = m.compensate(&m.forward(&a));
            assert!(
                (back - a).norm() < 1e-13 * (1.0 + a.norm()),
                "{back} vs {a}"
            );
        }
    }

    #[test]
    fn accel_jacobian_matches_finite_differences() {
        let m = accel();
        let p = m.params();
        for a in vectors() {
            let j = m.jacobian(&a);
            for k in 0..9 {
                let h = 1e-6;
                let (mut pp, mut pm) = (p, p);
                pp[k] += h;
                pm[k] -= h;
                let fd = (AccelModel::from_params(&pp).unwrap().forward(&a)
                    - AccelModel::from_params(&pm).unwrap().forward(&a))
                    / (2.0 * h);
                assert!((fd - j.column(k)).norm() < 1e-8 * (1.0 + a.norm()), "{k}");
            }
        }
    }

    #[test]
    fn gyro_compensate_inverts_forward_with_and_without_s() {
        for with_s in [false, true] {
            let m = gyro(with_s);
            let accels = vectors();
            for (w, a) in vectors().iter().zip(accels.iter().rev()) {
                let w = w * 0.1;
                let raw = m.forward(&w, Some(a)).unwrap();
                let back = m.compensate(&raw, Some(a)).unwrap();
                assert!((back - w).norm() < 1e-14 * (1.0 + w.norm()));
            }
        }
        // S_g present: the specific force is required.
        assert!(gyro(true).compensate(&Vector3::zeros(), None).is_err());
        assert!(gyro(false).compensate(&Vector3::zeros(), None).is_ok());
    }

    #[test]
    fn gyro_jacobian_matches_finite_differences() {
        for with_s in [false, true] {
            let m = gyro(with_s);
            let p = m.params();
            let a = Vector3::new(0.3, -9.7, 1.2);
            for w in vectors() {
                let j = m.jacobian(&w, Some(&a)).unwrap();
                assert_eq!(j.ncols(), p.len());
                for k in 0..p.len() {
                    let h = 1e-6;
                    let (mut pp, mut pm) = (p.clone(), p.clone());
                    pp[k] += h;
                    pm[k] -= h;
                    let fp = GyroModel::from_params(&pp)
                        .unwrap()
                        .forward(&w, Some(&a))
                        .unwrap();
                    let fm = GyroModel::from_params(&pm)
                        .unwrap()
                        .forward(&w, Some(&a))
                        .unwrap();
                    let fd = (fp - fm) / (2.0 * h);
                    assert!((fd - j.column(k)).norm() < 1e-7 * (1.0 + w.norm()), "{k}");
                }
            }
        }
    }

    #[test]
    fn gyro_params_round_trip() {
        for with_s in [false, true] {
            let m = gyro(with_s);
            assert_eq!(GyroModel::from_params(&m.params()).unwrap(), m);
            assert_eq!(m.parameter_names().len(), m.parameter_count());
        }
        assert!(GyroModel::new(Matrix3::zeros(), Vector3::zeros(), None).is_err());
    }

    #[test]
    fn jacobian_rows_are_the_jacobians_of_each_row() {
        let w = Array2::from_shape_fn((4, 3), |(i, c)| (i * 3 + c) as f64 * 0.1 - 0.5);
        let a = Array2::from_shape_fn((4, 3), |(i, c)| 9.0 - (i + 2 * c) as f64);
        let acc = accel();
        let ja = acc.jacobian_rows(a.view()).unwrap();
        assert_eq!(ja.dim(), (4, 3, 9));
        for with_s in [false, true] {
            let g = gyro(with_s);
            let force = with_s.then(|| a.view());
            let jg = g.jacobian_rows(w.view(), force).unwrap();
            assert_eq!(jg.dim(), (4, 3, g.parameter_count()));
            for k in 0..4 {
                let ak = row(&a.view(), k);
                let want = g
                    .jacobian(&row(&w.view(), k), with_s.then_some(&ak))
                    .unwrap();
                let wa = acc.jacobian(&ak);
                for i in 0..3 {
                    for p in 0..g.parameter_count() {
                        assert_eq!(jg[[k, i, p]], want[(i, p)]);
                    }
                    for p in 0..9 {
                        assert_eq!(ja[[k, i, p]], wa[(i, p)]);
                    }
                }
            }
        }
        assert!(gyro(true).jacobian_rows(w.view(), None).is_err());
        assert!(acc.jacobian_rows(w.slice(ndarray::s![.., ..2])).is_err());
    }

    #[test]
    fn row_maps_match_the_vector_maps() {
        let m = gyro(true);
        let w = Array2::from_shape_fn((5, 3), |(i, c)| (i * 3 + c) as f64 * 0.1);
        let a = Array2::from_shape_fn((5, 3), |(i, c)| 9.0 - (i + c) as f64);
        let raw = m.forward_rows(w.view(), Some(a.view())).unwrap();
        let back = m.compensate_rows(raw.view(), Some(a.view())).unwrap();
        assert!((back - &w).iter().all(|d| d.abs() < 1e-13));
        assert!(m.compensate_rows(raw.view(), None).is_err());
    }
}
