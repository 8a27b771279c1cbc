//! Bindings of `imukit_core::magnetic`: the magnetometer model, its fits and the
//! alignment to the IMU.

use imukit_core::magnetic::align::{align_to_imu, Alignment};
use imukit_core::magnetic::ellipsoid::ellipsoid;
use imukit_core::magnetic::fit::{fit_magnetometer, MagFit, MagFitOptions};
use imukit_core::magnetic::model::MagModel;
use imukit_core::magnetic::planar::{fit_level_turns, scatter_shape, PlanarFit, ScatterShape};
use imukit_core::models::rows::AffineRows;
use imukit_core::CoreError;
use nalgebra::{Matrix3, Vector3};
use ndarray::Array2;
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArrayLike1, PyArrayLike2, PyArrayLike3};
use pyo3::prelude::*;

use crate::affine_model::affine_model_methods;
use crate::arrays::{bools_py, mat3, mat3_py, square_py, vec3, vec_py, Arr1, Arr2, Arr3};
use crate::convert::value_error;

/// The magnetometer model, raw from true: `z = M h + b` (`b` the hard iron, `M` the soft
/// iron with scale and misalignment); 9 parameters of the symmetric (sphere-frame)
/// layout `[m_11, m_22, m_33, m_12, m_13, m_23, b_1, b_2, b_3]`.
#[pyclass(module = "imukit._core", name = "MagnetometerModel", frozen)]
pub struct PyMagModel {
    inner: MagModel,
}

affine_model_methods!(
    PyMagModel,
    MagModel,
    h,
    z,
    "Raw output (n, 3) from the true field `h` (n, 3).",
    "True field (n, 3) from the raw output `z` (n, 3): `M^-1 (z - b)`.",
    "`d forward / d params` (n, 3, 9) at each row of the true field `h` (n, 3).",
    {
        /// The model of a general `M` (3, 3) and `b` (3,).
        #[staticmethod]
        fn from_matrix(
            m: PyArrayLike2<'_, f64, AllowTypeChange>,
            b: PyArrayLike1<'_, f64, AllowTypeChange>,
        ) -> PyResult<Self> {
            let (m, b) = (mat3(m.as_array(), "M")?, vec3(b.as_array(), "b")?);
            let inner = MagModel::new(m, b).map_err(value_error)?;
            Ok(PyMagModel { inner })
        }

        /// The 9 parameters (refused for a model not in the sphere frame).
        #[getter]
        fn params<'py>(&self, py: Python<'py>) -> PyResult<Arr1<'py>> {
            Ok(vec_py(py, &self.inner.params().map_err(value_error)?))
        }

        /// The model in the IMU frame, `M C`, `C` (3, 3) the rotation from the IMU frame.
        fn aligned(&self, c: PyArrayLike2<'_, f64, AllowTypeChange>) -> PyResult<Self> {
            let c = mat3(c.as_array(), "C")?;
            let inner = self.inner.aligned(&c).map_err(value_error)?;
            Ok(PyMagModel { inner })
        }

        fn __repr__(&self) -> String {
            format!(
                "MagnetometerModel(M={:?}, b={:?})",
                self.inner.m(),
                self.inner.b()
            )
        }
    }
);

/// The getters the two fit classes share, over the core's fields of the same names
/// (`theta`, `covariance` of `$p` x `$p`, `sigma`, `residuals`, `flagged`, `chi2`,
/// `dof`), with each class's own getters (`$($own)*`) in the one `#[pymethods]` block.
macro_rules! fit_getters {
    ($ty:ident, $p:expr, $params_doc:literal, $cov_doc:literal, { $($own:tt)* }) => {
        #[pymethods]
        impl $ty {
            #[doc = $params_doc]
            #[getter]
            fn params<'py>(&self, py: Python<'py>) -> Arr1<'py> {
                vec_py(py, &self.fit.theta)
            }
            #[doc = $cov_doc]
            #[getter]
            fn covariance<'py>(&self, py: Python<'py>) -> Option<Arr2<'py>> {
                square_py(py, self.fit.covariance.as_ref(), $p)
            }
            /// Noise std per axis, raw units.
            #[getter]
            fn sigma(&self) -> f64 {
                self.fit.sigma
            }
            /// The norm residual of every sample (n,), NaN where not finite.
            #[getter]
            fn residuals<'py>(&self, py: Python<'py>) -> Arr1<'py> {
                vec_py(py, &self.fit.residuals)
            }
            /// Samples left out (n,): disturbed or not finite.
            #[getter]
            fn flagged<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
                bools_py(py, &self.fit.flagged)
            }
            #[getter]
            fn chi2(&self) -> f64 {
                self.fit.chi2
            }
            #[getter]
            fn dof(&self) -> usize {
                self.fit.dof
            }
            $($own)*
        }
    };
}

/// The maximum-likelihood magnetometer fit.
#[pyclass(module = "imukit._core", name = "MagnetometerFit", frozen)]
pub struct PyMagFit {
    fit: MagFit,
}

fit_getters!(
    PyMagFit,
    9,
    "The 9 parameters.",
    "Their covariance (9, 9), scaled; None when singular.",
    {
        /// The fitted model (sphere frame).
        #[getter]
        fn model(&self) -> PyResult<PyMagModel> {
            Ok(PyMagModel {
                inner: self.fit.model().map_err(value_error)?,
            })
        }
        #[getter]
        fn sigma_estimated(&self) -> bool {
            self.fit.sigma_estimated
        }
        /// The field norm fitted to (1 when unknown).
        #[getter]
        fn field_norm(&self) -> f64 {
            self.fit.field_norm
        }
        /// False when the norm was unknown: M is then known up to a scale.
        #[getter]
        fn norm_known(&self) -> bool {
            self.fit.norm_known
        }
        /// Finite samples (n,).
        #[getter]
        fn finite<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
            bools_py(py, &self.fit.finite)
        }
        #[getter]
        fn iterations(&self) -> usize {
            self.fit.iterations
        }
        #[getter]
        fn rounds(&self) -> usize {
            self.fit.rounds
        }
        #[getter]
        fn covariance_scale(&self) -> f64 {
            self.fit.covariance_scale
        }
        /// Fraction of 128 equal-area cells of the sphere the kept directions fell in.
        #[getter]
        fn coverage(&self) -> f64 {
            self.fit.coverage
        }
        /// The ellipsoid fit the fit started from (9,).
        #[getter]
        fn start<'py>(&self, py: Python<'py>) -> Arr1<'py> {
            vec_py(py, &self.fit.start)
        }
    }
);

/// Maximum-likelihood fit of raw magnetometer samples `z` (n, 3).
#[pyfunction]
#[pyo3(signature = (z, field_norm=None, sigma=None, threshold=5.0, window=32, max_iterations=100))]
fn magnetometer_fit(
    py: Python<'_>,
    z: PyArrayLike2<'_, f64, AllowTypeChange>,
    field_norm: Option<f64>,
    sigma: Option<f64>,
    threshold: f64,
    window: usize,
    max_iterations: usize,
) -> PyResult<PyMagFit> {
    let z = z.as_array();
    let options = MagFitOptions {
        field_norm,
        sigma,
        threshold,
        window,
        max_iterations,
    };
    let fit = py
        .detach(|| fit_magnetometer(z, &options))
        .map_err(value_error)?;
    Ok(PyMagFit { fit })
}

/// The algebraic ellipsoid fit (9 parameters of the symmetric layout) of `z` (n, 3).
#[pyfunction]
fn magnetometer_ellipsoid<'py>(
    py: Python<'py>,
    z: PyArrayLike2<'py, f64, AllowTypeChange>,
    field_norm: f64,
) -> PyResult<Arr1<'py>> {
    let z = z.as_array();
    if z.ncols() != 3 {
        return Err(value_error(CoreError::Shape(format!(
            "z must be (n, 3); got {:?}",
            z.dim()
        ))));
    }
    let rows: Vec<Vector3<f64>> = z
        .outer_iter()
        .map(|r| Vector3::new(r[0], r[1], r[2]))
        .filter(|v| v.iter().all(|c| c.is_finite()))
        .collect();
    let p = py
        .detach(|| ellipsoid(&rows, field_norm))
        .map_err(value_error)?;
    Ok(vec_py(py, &p))
}

/// The samples' principal axes and planarity.
#[pyclass(module = "imukit._core", name = "ScatterShape", frozen)]
pub struct PyScatterShape {
    s: ScatterShape,
}

#[pymethods]
impl PyScatterShape {
    #[getter]
    fn centroid<'py>(&self, py: Python<'py>) -> Arr1<'py> {
        vec_py(py, &self.s.centroid)
    }
    /// Principal axes (3, 3), one per row, largest spread first.
    #[getter]
    fn axes<'py>(&self, py: Python<'py>) -> Arr2<'py> {
        Array2::from_shape_fn((3, 3), |(i, j)| self.s.axes[i][j]).into_pyarray(py)
    }
    #[getter]
    fn spread<'py>(&self, py: Python<'py>) -> Arr1<'py> {
        vec_py(py, &self.s.spread)
    }
    /// Smallest spread over the largest: near 0 for turns about one axis.
    #[getter]
    fn planarity(&self) -> f64 {
        self.s.planarity
    }
}

/// Principal axes of the finite rows of `z` (n, 3).
#[pyfunction]
fn magnetometer_scatter(z: PyArrayLike2<'_, f64, AllowTypeChange>) -> PyResult<PyScatterShape> {
    Ok(PyScatterShape {
        s: scatter_shape(z.as_array()).map_err(value_error)?,
    })
}

/// The level-turn (yaw-only) fit.
#[pyclass(module = "imukit._core", name = "LevelTurnFit", frozen)]
pub struct PyPlanarFit {
    fit: PlanarFit,
}

fit_getters!(
    PyPlanarFit,
    5,
    "`[m_11, m_22, m_12, c_1, c_2]` in the plane's coordinates.",
    "Their covariance (5, 5); None when singular.",
    {
        /// The 3-D model with what is not determined set to its prior.
        #[getter]
        fn model(&self) -> PyResult<PyMagModel> {
            Ok(PyMagModel {
                inner: MagModel::from_params(&self.fit.model_params).map_err(value_error)?,
            })
        }
        /// The plane's two axes (2, 3), raw frame.
        #[getter]
        fn plane<'py>(&self, py: Python<'py>) -> Arr2<'py> {
            Array2::from_shape_fn((2, 3), |(i, j)| self.fit.plane[i][j]).into_pyarray(py)
        }
        /// The turn axis (3,), raw frame.
        #[getter]
        fn normal<'py>(&self, py: Python<'py>) -> Arr1<'py> {
            vec_py(py, &self.fit.normal)
        }
        #[getter]
        fn origin<'py>(&self, py: Python<'py>) -> Arr1<'py> {
            vec_py(py, &self.fit.origin)
        }
        #[getter]
        fn radius(&self) -> f64 {
            self.fit.radius
        }
        #[getter]
        fn radius_known(&self) -> bool {
            self.fit.radius_known
        }
        /// What the data do not determine, in words.
        #[getter]
        fn undetermined(&self) -> Vec<String> {
            self.fit.undetermined.clone()
        }
        /// Covariance (9, 9) of the 3-D model's parameters lifted from the ellipse (rank 5),
        /// or None.
        #[getter]
        fn sphere_covariance<'py>(&self, py: Python<'py>) -> Option<Arr2<'py>> {
            square_py(py, self.fit.sphere_covariance.as_ref(), 9)
        }
        /// The 4 directions (4, 9) of the parameter space the data do not determine.
        #[getter]
        fn null_directions<'py>(&self, py: Python<'py>) -> Arr2<'py> {
            Array2::from_shape_fn((4, 9), |(i, j)| self.fit.null_directions[i][j]).into_pyarray(py)
        }
    }
);

/// The level-turn fit of `z` (n, 3), `radius` the field across the turn axis.
#[pyfunction]
#[pyo3(signature = (z, radius=None, threshold=5.0, window=32))]
fn magnetometer_level_turns(
    py: Python<'_>,
    z: PyArrayLike2<'_, f64, AllowTypeChange>,
    radius: Option<f64>,
    threshold: f64,
    window: usize,
) -> PyResult<PyPlanarFit> {
    let z = z.as_array();
    let fit = py
        .detach(|| fit_level_turns(z, radius, threshold, window))
        .map_err(value_error)?;
    Ok(PyPlanarFit { fit })
}

/// The rotation from the IMU frame to the magnetometer's sphere frame.
#[pyclass(module = "imukit._core", name = "MagnetometerAlignment", frozen)]
pub struct PyAlignment {
    a: Alignment,
}

#[pymethods]
impl PyAlignment {
    /// `C` (3, 3): `h_sphere = C h_imu`.
    #[getter]
    fn rotation<'py>(&self, py: Python<'py>) -> Arr2<'py> {
        mat3_py(py, &Matrix3::from_row_slice(&self.a.rotation))
    }
    /// Covariance (3, 3) of the rotation error in the IMU frame, rad^2.
    #[getter]
    fn covariance<'py>(&self, py: Python<'py>) -> Option<Arr2<'py>> {
        square_py(py, self.a.covariance.as_ref(), 3)
    }
    /// Inclination (rad), positive when the field points below the horizontal.
    #[getter]
    fn inclination(&self) -> f64 {
        self.a.inclination
    }
    #[getter]
    fn inclination_std(&self) -> f64 {
        self.a.inclination_std
    }
    #[getter]
    fn dip_residuals<'py>(&self, py: Python<'py>) -> Arr1<'py> {
        vec_py(py, &self.a.dip_residuals)
    }
    /// Rests left out (K,): their dip left its noise band.
    #[getter]
    fn flagged<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        bools_py(py, &self.a.flagged)
    }
    #[getter]
    fn motion_residuals<'py>(&self, py: Python<'py>) -> Arr1<'py> {
        vec_py(py, &self.a.motion_residuals)
    }
    #[getter]
    fn chi2(&self) -> f64 {
        self.a.chi2
    }
    #[getter]
    fn dof(&self) -> usize {
        self.a.dof
    }
    #[getter]
    fn covariance_scale(&self) -> f64 {
        self.a.covariance_scale
    }
    #[getter]
    fn improper(&self) -> bool {
        self.a.improper
    }
}

/// Align the magnetometer to the IMU from the rests (see the core's `align_to_imu`); a
/// motion whose rotation holds a NaN has none.
#[pyfunction]
#[pyo3(signature = (up, up_cov, field, field_cov, rotations, proper=true))]
fn magnetometer_align(
    py: Python<'_>,
    up: PyArrayLike2<'_, f64, AllowTypeChange>,
    up_cov: PyArrayLike3<'_, f64, AllowTypeChange>,
    field: PyArrayLike2<'_, f64, AllowTypeChange>,
    field_cov: PyArrayLike3<'_, f64, AllowTypeChange>,
    rotations: PyArrayLike3<'_, f64, AllowTypeChange>,
    proper: bool,
) -> PyResult<PyAlignment> {
    let (up, up_cov, field, field_cov, rotations) = (
        up.as_array(),
        up_cov.as_array(),
        field.as_array(),
        field_cov.as_array(),
        rotations.as_array(),
    );
    let has_rotation: Vec<bool> = rotations
        .outer_iter()
        .map(|r| r.iter().all(|v| v.is_finite()))
        .collect();
    let a = py
        .detach(|| {
            align_to_imu(
                up,
                up_cov,
                field,
                field_cov,
                rotations,
                &has_rotation,
                proper,
            )
        })
        .map_err(value_error)?;
    Ok(PyAlignment { a })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyMagModel>()?;
    m.add_class::<PyMagFit>()?;
    m.add_class::<PyScatterShape>()?;
    m.add_class::<PyPlanarFit>()?;
    m.add_class::<PyAlignment>()?;
    m.add_function(wrap_pyfunction!(magnetometer_fit, m)?)?;
    m.add_function(wrap_pyfunction!(magnetometer_ellipsoid, m)?)?;
    m.add_function(wrap_pyfunction!(magnetometer_scatter, m)?)?;
    m.add_function(wrap_pyfunction!(magnetometer_level_turns, m)?)?;
    m.add_function(wrap_pyfunction!(magnetometer_align, m)?)?;
    Ok(())
}
