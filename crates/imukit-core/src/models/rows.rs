//! Rows of an (n, 3) array as vectors: the shape check, the map and the stacked
//! Jacobians that every 3-axis model's `*_rows` methods share (the field models, the
//! magnetometer model), and [`AffineRows`], the trait that gives an affine 3-axis model
//! (`z = M x + b`) its forward map, inverse and `*_rows` methods from its `M`, `b`,
//! `M^-1` and Jacobian.

use nalgebra::{Matrix3, SMatrix, Vector3};
use ndarray::{Array2, Array3, ArrayView2};

use crate::CoreError;

/// Row `i` of `a` (n, 3) as a vector.
pub fn row(a: &ArrayView2<'_, f64>, i: usize) -> Vector3<f64> {
    Vector3::new(a[[i, 0]], a[[i, 1]], a[[i, 2]])
}

/// Refuse an array that is not (n, 3), naming it.
pub fn check_rows(name: &str, a: &ArrayView2<'_, f64>) -> Result<(), CoreError> {
    if a.ncols() != 3 {
        return Err(CoreError::Shape(format!(
            "{name} must be (n, 3); got {:?}",
            a.dim()
        )));
    }
    Ok(())
}

/// `f(i, row i)` of every row of `x` (n, 3), stacked (n, 3); `x` checked by the caller.
pub fn map_rows<F: Fn(usize, Vector3<f64>) -> Vector3<f64>>(
    x: &ArrayView2<'_, f64>,
    f: F,
) -> Array2<f64> {
    let mut out = Array2::zeros((x.nrows(), 3));
    for i in 0..x.nrows() {
        let v = f(i, row(x, i));
        for c in 0..3 {
            out[[i, c]] = v[c];
        }
    }
    out
}

/// The (3, P) Jacobian `f` at every row of `x` (n, 3), stacked (n, 3, P).
pub fn jacobian_rows<const P: usize, F: Fn(&Vector3<f64>) -> SMatrix<f64, 3, P>>(
    name: &str,
    x: &ArrayView2<'_, f64>,
    f: F,
) -> Result<Array3<f64>, CoreError> {
    check_rows(name, x)?;
    let mut out = Array3::zeros((x.nrows(), 3, P));
    for (k, mut jk) in out.outer_iter_mut().enumerate() {
        let j = f(&row(x, k));
        jk.indexed_iter_mut().for_each(|((i, p), v)| *v = j[(i, p)]);
    }
    Ok(out)
}

/// `M`, `b` and `M^-1` of a 3-axis affine model `z = M x + b`: the inner struct the
/// models ([`crate::field::model::AccelModel`], [`crate::magnetic::model::MagModel`])
/// hold, each checking its own `M` before it makes one.
#[derive(Debug, Clone, PartialEq)]
pub struct Affine3 {
    /// `M`.
    pub m: Matrix3<f64>,
    /// `b`.
    pub b: Vector3<f64>,
    /// `M^-1`.
    pub minv: Matrix3<f64>,
}

impl Affine3 {
    /// The 9 parameters of a layout: the six `entries` (row, column) of `M`, then `b`.
    pub fn params(&self, entries: &[(usize, usize); 6]) -> [f64; 9] {
        let mut out = [0.0; 9];
        for (k, &(i, j)) in entries.iter().enumerate() {
            out[k] = self.m[(i, j)];
        }
        out[6..].copy_from_slice(self.b.as_slice());
        out
    }
}

/// A 3-axis affine model `z = M x + b` with `P` parameters: `M`, `b`, `M^-1`, the
/// forward map, the inverse and their `*_rows` forms come from its [`Affine3`], so the
/// models write only their layout and Jacobian.
pub trait AffineRows<const P: usize> {
    /// Name of the true input in messages (`a`, `h`).
    const INPUT: &'static str;
    /// Name of the raw output in messages (`raw`, `z`).
    const OUTPUT: &'static str;

    /// The model's `M`, `b` and `M^-1`.
    fn affine(&self) -> &Affine3;

    /// `M`.
    fn m(&self) -> &Matrix3<f64> {
        &self.affine().m
    }

    /// `b`.
    fn b(&self) -> &Vector3<f64> {
        &self.affine().b
    }

    /// `M^-1`.
    fn m_inverse(&self) -> &Matrix3<f64> {
        &self.affine().minv
    }

    /// `d forward(x) / d params` (3 x P) at the true input `x`.
    fn jacobian(&self, x: &Vector3<f64>) -> SMatrix<f64, 3, P>;

    /// Raw output from the true input: `M x + b`.
    fn forward(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.m() * x + self.b()
    }

    /// True input from the raw output: `M^-1 (z - b)`.
    fn compensate(&self, z: &Vector3<f64>) -> Vector3<f64> {
        self.m_inverse() * (z - self.b())
    }

    /// `forward` of every row of `x` (n, 3).
    fn forward_rows(&self, x: ArrayView2<'_, f64>) -> Result<Array2<f64>, CoreError> {
        check_rows(Self::INPUT, &x)?;
        Ok(map_rows(&x, |_, v| self.forward(&v)))
    }

    /// `compensate` of every row of `z` (n, 3).
    fn compensate_rows(&self, z: ArrayView2<'_, f64>) -> Result<Array2<f64>, CoreError> {
        check_rows(Self::OUTPUT, &z)?;
        Ok(map_rows(&z, |_, v| self.compensate(&v)))
    }

    /// `jacobian` at every row of the true input `x` (n, 3): (n, 3, P).
    fn jacobian_rows(&self, x: ArrayView2<'_, f64>) -> Result<Array3<f64>, CoreError> {
        jacobian_rows(Self::INPUT, &x, |v| self.jacobian(v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    #[test]
    fn rows_are_mapped_and_stacked_in_order() {
        let x = array![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]];
        let y = map_rows(&x.view(), |i, v| v * (i as f64 + 1.0));
        assert_eq!(y, array![[1.0, 2.0, 3.0], [8.0, 10.0, 12.0]]);
        let j =
            jacobian_rows("x", &x.view(), |v| SMatrix::<f64, 3, 1>::new(v.x, v.y, v.z)).unwrap();
        assert_eq!(j.dim(), (2, 3, 1));
        assert_eq!(j[[1, 2, 0]], 6.0);
        assert!(check_rows("x", &array![[1.0, 2.0]].view()).is_err());
    }
}
