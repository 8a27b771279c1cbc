//! Bindings of `imukit_core::field`: the field models as classes and the
//! orientation-free accelerometer fit; the gyroscope estimate's bindings are in
//! [`gyro`].

use imukit_core::field::accel::{fit_accelerometer, AccelFit};
use imukit_core::field::model::{AccelModel, GyroModel};
use imukit_core::models::rows::AffineRows;
use ndarray::Array1;
use numpy::{
    AllowTypeChange, IntoPyArray, PyArrayLike1, PyArrayLike2, PyReadonlyArray1, PyReadonlyArray2,
    PyReadonlyArray3,
};
use pyo3::prelude::*;

use crate::affine_model::affine_model_methods;
use crate::arrays::{mat3, mat3_py, square_py, vec3, vec_py, Arr1, Arr2, Arr3};
use crate::convert::value_error;

mod gyro;

/// The accelerometer model of a field calibration, raw from true: `raw = M a + b`,
/// `M` lower triangular; 9 parameters `[m_11, m_21, m_22, m_31, m_32, m_33, b_1, b_2, b_3]`.
#[pyclass(module = "imukit._core", name = "AccelerometerModel", frozen)]
pub struct PyAccelModel {
    inner: AccelModel,
}

affine_model_methods!(
    PyAccelModel,
    AccelModel,
    a,
    raw,
    "Raw output (n, 3) from the true specific force `a` (n, 3).",
    "True specific force (n, 3) from the raw output (n, 3): `M^-1 (raw - b)`.",
    "`d forward / d params` (n, 3, 9) at each row of the true specific force `a` (n, 3).",
    {
        /// The model of a lower-triangular `M` (3, 3) and `b` (3,).
        #[staticmethod]
        #[pyo3(name = "from_matrix")]
        fn from_matrix(
            m: PyArrayLike2<'_, f64, AllowTypeChange>,
            b: PyArrayLike1<'_, f64, AllowTypeChange>,
        ) -> PyResult<Self> {
            let m = mat3(m.as_array(), "M")?;
            let b = vec3(b.as_array(), "b")?;
            Ok(PyAccelModel {
                inner: AccelModel::new(m, b).map_err(value_error)?,
            })
        }

        /// (row, column) in `M` of the 6 free entries, in parameter order.
        #[classattr]
        #[pyo3(name = "M_ENTRIES")]
        fn m_entries() -> Vec<(usize, usize)> {
            AccelModel::M_ENTRIES.to_vec()
        }

        #[getter]
        fn params<'py>(&self, py: Python<'py>) -> Arr1<'py> {
            Array1::from_vec(self.inner.params().to_vec()).into_pyarray(py)
        }

        fn __repr__(&self) -> String {
            format!("AccelerometerModel(params={:?})", self.inner.params())
        }
    }
);

/// The gyroscope model of a field calibration, raw from true:
/// `raw_g = M_g w + S_g a + b_g`; parameters `[vec(M_g) (9), b_g (3), vec(S_g) (9, with S_g)]`.
#[pyclass(module = "imukit._core", name = "GyroscopeModel", frozen)]
pub struct PyGyroModel {
    inner: GyroModel,
}

#[pymethods]
impl PyGyroModel {
    #[new]
    #[pyo3(signature = (m, b, s=None))]
    fn new(
        m: PyArrayLike2<'_, f64, AllowTypeChange>,
        b: PyArrayLike1<'_, f64, AllowTypeChange>,
        s: Option<PyArrayLike2<'_, f64, AllowTypeChange>>,
    ) -> PyResult<Self> {
        let s = match s {
            Some(s) => Some(mat3(s.as_array(), "S")?),
            None => None,
        };
        let m = mat3(m.as_array(), "M")?;
        let b = vec3(b.as_array(), "b")?;
        Ok(PyGyroModel {
            inner: GyroModel::new(m, b, s).map_err(value_error)?,
        })
    }

    /// The model of a parameter vector (12 entries, or 21 with S_g).
    #[staticmethod]
    fn from_params(params: PyArrayLike1<'_, f64, AllowTypeChange>) -> PyResult<Self> {
        let p: Vec<f64> = params.as_array().to_vec();
        Ok(PyGyroModel {
            inner: GyroModel::from_params(&p).map_err(value_error)?,
        })
    }

    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> Arr1<'py> {
        Array1::from_vec(self.inner.params()).into_pyarray(py)
    }

    #[getter]
    fn parameter_names(&self) -> Vec<String> {
        self.inner.parameter_names()
    }

    #[getter(M)]
    fn m<'py>(&self, py: Python<'py>) -> Arr2<'py> {
        mat3_py(py, self.inner.m())
    }

    #[getter]
    fn b<'py>(&self, py: Python<'py>) -> Arr1<'py> {
        vec_py(py, self.inner.b().as_slice())
    }

    #[getter(S)]
    fn s<'py>(&self, py: Python<'py>) -> Option<Arr2<'py>> {
        self.inner.s().map(|s| mat3_py(py, s))
    }

    /// Raw output (n, 3) from the true rate `w` (n, 3) rad/s and, with S_g, the
    /// specific force `a` (n, 3) m/s^2.
    #[pyo3(signature = (w, a=None))]
    fn forward<'py>(
        &self,
        py: Python<'py>,
        w: PyArrayLike2<'py, f64, AllowTypeChange>,
        a: Option<PyArrayLike2<'py, f64, AllowTypeChange>>,
    ) -> PyResult<Arr2<'py>> {
        let w = w.as_array();
        let a = a.as_ref().map(|a| a.as_array());
        let out = py
            .detach(|| self.inner.forward_rows(w, a))
            .map_err(value_error)?;
        Ok(out.into_pyarray(py))
    }

    /// True rate (n, 3) from the raw output (n, 3): `M_g^-1 (raw - S_g a - b_g)`.
    #[pyo3(signature = (raw, a=None))]
    fn compensate<'py>(
        &self,
        py: Python<'py>,
        raw: PyArrayLike2<'py, f64, AllowTypeChange>,
        a: Option<PyArrayLike2<'py, f64, AllowTypeChange>>,
    ) -> PyResult<Arr2<'py>> {
        let raw = raw.as_array();
        let a = a.as_ref().map(|a| a.as_array());
        let out = py
            .detach(|| self.inner.compensate_rows(raw, a))
            .map_err(value_error)?;
        Ok(out.into_pyarray(py))
    }

    /// `d forward / d params` (n, 3, P) at each row of `w` (and `a`).
    #[pyo3(signature = (w, a=None))]
    fn jacobian<'py>(
        &self,
        py: Python<'py>,
        w: PyArrayLike2<'py, f64, AllowTypeChange>,
        a: Option<PyArrayLike2<'py, f64, AllowTypeChange>>,
    ) -> PyResult<Arr3<'py>> {
        let w = w.as_array();
        let a = a.as_ref().map(|a| a.as_array());
        let out = py
            .detach(|| self.inner.jacobian_rows(w, a))
            .map_err(value_error)?;
        Ok(out.into_pyarray(py))
    }

    fn __repr__(&self) -> String {
        format!("GyroscopeModel(params={:?})", self.inner.params())
    }
}

/// The orientation-free accelerometer fit.
#[pyclass(module = "imukit._core", name = "AccelerometerFit", frozen)]
pub struct PyAccelFit {
    fit: AccelFit,
    model: AccelModel,
}

#[pymethods]
impl PyAccelFit {
    /// The fitted model.
    #[getter]
    fn model(&self) -> PyAccelModel {
        PyAccelModel {
            inner: self.model.clone(),
        }
    }

    /// The 9 parameters at the optimum.
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> Arr1<'py> {
        Array1::from_vec(self.fit.theta.clone()).into_pyarray(py)
    }

    /// Unscaled inverse Fisher information (9, 9), None when singular.
    #[getter]
    fn fisher_covariance<'py>(&self, py: Python<'py>) -> Option<Arr2<'py>> {
        square_py(py, self.fit.covariance.as_ref(), 9)
    }

    /// `|a_k| - g` per rest (K,), units of g.
    #[getter]
    fn residuals<'py>(&self, py: Python<'py>) -> Arr1<'py> {
        Array1::from_vec(self.fit.residuals.clone()).into_pyarray(py)
    }

    /// Standard deviation of each norm residual from the noise model (K,).
    #[getter]
    fn residual_std<'py>(&self, py: Python<'py>) -> Arr1<'py> {
        Array1::from_vec(self.fit.residual_std.clone()).into_pyarray(py)
    }

    #[getter]
    fn chi2(&self) -> f64 {
        self.fit.chi2
    }

    #[getter]
    fn dof(&self) -> usize {
        self.fit.dof
    }

    /// Factor for the Fisher covariance (1 unless chi2 is beyond its 99 % quantile).
    #[getter]
    fn covariance_scale(&self) -> f64 {
        self.fit.covariance_scale
    }

    #[getter]
    fn iterations(&self) -> usize {
        self.fit.iterations
    }

    /// The gravity norm fitted to (units of the specific force).
    #[getter]
    fn g(&self) -> f64 {
        self.fit.g
    }
}

/// Orientation-free accelerometer fit of rest means (K, 3) with their covariance (K, 3, 3).
#[pyfunction]
fn field_fit_accelerometer(
    py: Python<'_>,
    means: PyReadonlyArray2<'_, f64>,
    mean_cov: PyReadonlyArray3<'_, f64>,
    g: f64,
    theta0: PyReadonlyArray1<'_, f64>,
    max_iterations: usize,
) -> PyResult<PyAccelFit> {
    let (means, mean_cov) = (means.as_array(), mean_cov.as_array());
    let theta0: Vec<f64> = theta0.as_array().to_vec();
    let fit = py
        .detach(|| fit_accelerometer(means, mean_cov, g, &theta0, max_iterations))
        .map_err(value_error)?;
    let model = fit.model().map_err(value_error)?;
    Ok(PyAccelFit { fit, model })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(field_fit_accelerometer, m)?)?;
    m.add_class::<PyAccelModel>()?;
    m.add_class::<PyGyroModel>()?;
    m.add_class::<PyAccelFit>()?;
    gyro::register(m)?;
    Ok(())
}
