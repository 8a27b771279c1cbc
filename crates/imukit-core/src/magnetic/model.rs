//! [`MagModel`]: `z_out = M z_in + b` with its parameter layout, forward map, inverse
//! and Jacobian.
//!
//! The fitted layout is `M` symmetric (the sphere frame: orientations unknown leave
//! a rotation undetermined, and the symmetric factor is the one with no rotation),
//! 9 parameters `[m_11, m_22, m_33, m_12, m_13, m_23, b_1, b_2, b_3]`. A model in the
//! IMU's frame is `M C` with `C` the rotation from the IMU frame to the sphere frame
//! ([`MagModel::aligned`]); it has a general `M`.

use nalgebra::{Matrix3, SMatrix, Vector3};

use crate::models::rows::{Affine3, AffineRows};
use crate::CoreError;

/// The magnetometer model `z_out = M z_in + b`.
#[derive(Debug, Clone, PartialEq)]
pub struct MagModel {
    affine: Affine3,
}

impl MagModel {
    /// Number of parameters of the symmetric layout.
    pub const PARAMETERS: usize = 9;
    /// Names of the parameters, in vector order.
    pub const PARAMETER_NAMES: [&'static str; 9] = [
        "m_11", "m_22", "m_33", "m_12", "m_13", "m_23", "b_1", "b_2", "b_3",
    ];
    /// (row, column) in `M` of the six free entries of the symmetric layout (the
    /// entry below the diagonal equals the one above).
    pub const M_ENTRIES: [(usize, usize); 6] = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)];

    /// The model of a general `M` and `b`; refused when singular or not finite.
    pub fn new(m: Matrix3<f64>, b: Vector3<f64>) -> Result<Self, CoreError> {
        if !m.iter().chain(b.iter()).all(|v| v.is_finite()) {
            return Err(CoreError::Parameter(
                "the magnetometer model must be finite".to_string(),
            ));
        }
        let minv = m
            .try_inverse()
            .filter(|inv| inv.iter().all(|v| v.is_finite()))
            .ok_or_else(|| {
                CoreError::Parameter("the magnetometer soft-iron matrix M is singular".to_string())
            })?;
        Ok(MagModel {
            affine: Affine3 { m, b, minv },
        })
    }

    /// The model of the 9 parameters of the symmetric layout.
    pub fn from_params(theta: &[f64]) -> Result<Self, CoreError> {
        if theta.len() != Self::PARAMETERS {
            return Err(CoreError::Shape(format!(
                "the magnetometer model has 9 parameters; got {}",
                theta.len()
            )));
        }
        let mut m = Matrix3::zeros();
        for (k, &(i, j)) in Self::M_ENTRIES.iter().enumerate() {
            m[(i, j)] = theta[k];
            m[(j, i)] = theta[k];
        }
        Self::new(m, Vector3::new(theta[6], theta[7], theta[8]))
    }

    /// True when `M` is symmetric (the sphere frame's layout).
    pub fn is_symmetric(&self) -> bool {
        let m = self.m();
        let s = m.abs().max().max(1e-300);
        (m - m.transpose()).abs().max() <= 1e-12 * s
    }

    /// The 9 parameters of the symmetric layout; refused for a model in another frame.
    pub fn params(&self) -> Result<[f64; 9], CoreError> {
        if !self.is_symmetric() {
            return Err(CoreError::Parameter(
                "this magnetometer model is not in the sphere frame (M is not symmetric)"
                    .to_string(),
            ));
        }
        Ok(self.affine.params(&Self::M_ENTRIES))
    }

    /// The model in the IMU frame, `M C`, with `C` the rotation from the IMU frame to
    /// this model's frame (`h_model = C h_imu`).
    pub fn aligned(&self, c: &Matrix3<f64>) -> Result<Self, CoreError> {
        Self::new(self.m() * c, *self.b())
    }
}

impl AffineRows<9> for MagModel {
    const INPUT: &'static str = "h";
    const OUTPUT: &'static str = "z";

    fn affine(&self) -> &Affine3 {
        &self.affine
    }

    /// `d forward(h) / d params` (3 x 9) of the symmetric layout at the true field `h`.
    fn jacobian(&self, h: &Vector3<f64>) -> SMatrix<f64, 3, 9> {
        let mut j = SMatrix::<f64, 3, 9>::zeros();
        for (k, &(i, c)) in Self::M_ENTRIES.iter().enumerate() {
            j[(i, k)] = h[c];
            if i != c {
                j[(c, k)] = h[i];
            }
        }
        for i in 0..3 {
            j[(i, 6 + i)] = 1.0;
        }
        j
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> MagModel {
        MagModel::from_params(&[1.1, 0.95, 1.02, 0.03, -0.02, 0.05, 12.0, -30.0, 4.5]).unwrap()
    }

    #[test]
    fn compensate_inverts_forward() {
        let m = model();
        let h = Vector3::new(20.0, -15.0, 40.0);
        assert!((m.compensate(&m.forward(&h)) - h).norm() < 1e-12 * h.norm());
        let p = m.params().unwrap();
        assert_eq!(MagModel::from_params(&p).unwrap(), m);
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let m = model();
        let h = Vector3::new(20.0, -15.0, 40.0);
        let j = m.jacobian(&h);
        let p = m.params().unwrap();
        for k in 0..9 {
            let mut pp = p;
            pp[k] += 1e-6;
            let d = (MagModel::from_params(&pp).unwrap().forward(&h) - m.forward(&h)) / 1e-6;
            for i in 0..3 {
                assert!((d[i] - j[(i, k)]).abs() < 1e-6, "{k} {i}");
            }
        }
    }

    #[test]
    fn aligned_model_is_not_in_the_sphere_layout() {
        let c = crate::field::so3::exp(&Vector3::new(0.01, -0.02, 0.3));
        let a = model().aligned(&c).unwrap();
        assert!(a.params().is_err());
        let h = Vector3::new(1.0, 2.0, 3.0);
        assert!((a.forward(&h) - model().forward(&(c * h))).norm() < 1e-12);
    }
}
