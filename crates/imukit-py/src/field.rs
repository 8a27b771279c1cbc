//! Bindings of `imukit_core::field`: the orientation-free accelerometer fit and
//! the gyroscope fit from rotations.

use imukit_core::field::accel::fit_accelerometer;
use imukit_core::field::gyro::{
    fit_gyroscope, rest_parameter_jacobian, rotations_over as core_rotations_over, Motions,
};
use imukit_core::CoreError;
use ndarray::{Array1, Array2, Array3, ArrayView2};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3,
};
use pyo3::prelude::*;

use crate::convert::value_error;

type Arr1<'py> = Bound<'py, PyArray1<f64>>;
type Arr2<'py> = Bound<'py, PyArray2<f64>>;
type Arr3<'py> = Bound<'py, PyArray3<f64>>;

fn spans_of(s: ArrayView2<'_, i64>) -> Result<Vec<(usize, usize)>, CoreError> {
    if s.ncols() != 2 {
        return Err(CoreError::Shape(format!(
            "spans must be (K, 2); got {:?}",
            s.dim()
        )));
    }
    s.rows()
        .into_iter()
        .map(|r| {
            if r[0] < 0 || r[1] < 0 {
                Err(CoreError::Parameter(
                    "spans must be non-negative sample indices".to_string(),
                ))
            } else {
                Ok((r[0] as usize, r[1] as usize))
            }
        })
        .collect()
}

/// The motions between rests, as views of the caller's arrays (any layout).
fn motions<'a>(
    t: &'a PyReadonlyArray1<'_, f64>,
    y: &'a PyReadonlyArray2<'_, f64>,
    spans: &PyReadonlyArray2<'_, i64>,
    u_from: &'a PyReadonlyArray2<'_, f64>,
    u_to: &'a PyReadonlyArray2<'_, f64>,
    sigma: &'a PyReadonlyArray1<'_, f64>,
) -> PyResult<Motions<'a>> {
    Ok(Motions {
        t: t.as_array(),
        y: y.as_array(),
        spans: spans_of(spans.as_array()).map_err(value_error)?,
        u_from: u_from.as_array(),
        u_to: u_to.as_array(),
        sigma: sigma.as_array(),
    })
}

fn square(v: Option<Vec<f64>>, p: usize) -> Option<Array2<f64>> {
    v.map(|c| Array2::from_shape_vec((p, p), c).expect("p x p covariance"))
}

/// Orientation-free accelerometer fit: returns (theta (9,), covariance (9, 9) or None,
/// residuals (K,), residual_std (K,), chi2, iterations).
#[pyfunction]
#[allow(clippy::type_complexity)]
fn field_fit_accelerometer<'py>(
    py: Python<'py>,
    means: PyReadonlyArray2<'py, f64>,
    mean_cov: PyReadonlyArray3<'py, f64>,
    g: f64,
    theta0: PyReadonlyArray1<'py, f64>,
    max_iterations: usize,
) -> PyResult<(
    Arr1<'py>,
    Option<Arr2<'py>>,
    Arr1<'py>,
    Arr1<'py>,
    f64,
    usize,
)> {
    let (means, mean_cov) = (means.as_array(), mean_cov.as_array());
    let theta0: Vec<f64> = theta0.as_array().to_vec();
    let fit = py
        .detach(|| fit_accelerometer(means, mean_cov, g, &theta0, max_iterations))
        .map_err(value_error)?;
    Ok((
        Array1::from_vec(fit.theta).into_pyarray(py),
        square(fit.covariance, 9).map(|c| c.into_pyarray(py)),
        Array1::from_vec(fit.residuals).into_pyarray(py),
        Array1::from_vec(fit.residual_std).into_pyarray(py),
        fit.chi2,
        fit.iterations,
    ))
}

/// Gyroscope scale and misalignment from rotations between rests: returns
/// (theta = vec(T) (9,), covariance (9, 9) or None, residuals (K, 2) rad,
/// rotations (K, 3, 3), bases (K, 2, 3), whitened jacobian (2K, 9), chi2, iterations).
#[pyfunction]
#[pyo3(signature = (t, y, spans, u_from, u_to, sigma, theta0, max_iterations))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn field_fit_gyroscope<'py>(
    py: Python<'py>,
    t: PyReadonlyArray1<'py, f64>,
    y: PyReadonlyArray2<'py, f64>,
    spans: PyReadonlyArray2<'py, i64>,
    u_from: PyReadonlyArray2<'py, f64>,
    u_to: PyReadonlyArray2<'py, f64>,
    sigma: PyReadonlyArray1<'py, f64>,
    theta0: PyReadonlyArray1<'py, f64>,
    max_iterations: usize,
) -> PyResult<(
    Arr1<'py>,
    Option<Arr2<'py>>,
    Arr2<'py>,
    Arr3<'py>,
    Arr3<'py>,
    Arr2<'py>,
    f64,
    usize,
)> {
    let motions = motions(&t, &y, &spans, &u_from, &u_to, &sigma)?;
    let theta0: Vec<f64> = theta0.as_array().to_vec();
    let fit = py
        .detach(|| fit_gyroscope(&motions, &theta0, max_iterations))
        .map_err(value_error)?;
    let k = fit.residuals.len();
    let res = Array2::from_shape_fn((k, 2), |(i, c)| fit.residuals[i][c]);
    let rots = Array3::from_shape_fn((k, 3, 3), |(i, a, b)| fit.rotations[i][3 * a + b]);
    let bases = Array3::from_shape_fn((k, 2, 3), |(i, a, b)| fit.bases[i][3 * a + b]);
    let jac = Array2::from_shape_vec((2 * k, 9), fit.jacobian).expect("(2K, 9) jacobian");
    Ok((
        Array1::from_vec(fit.theta).into_pyarray(py),
        square(fit.covariance, 9).map(|c| c.into_pyarray(py)),
        res.into_pyarray(py),
        rots.into_pyarray(py),
        bases.into_pyarray(py),
        jac.into_pyarray(py),
        fit.chi2,
        fit.iterations,
    ))
}

/// Sum of squared whitened rotation residuals at `theta` (for a coarse scale search).
#[pyfunction]
#[pyo3(signature = (t, y, spans, u_from, u_to, sigma, theta))]
#[allow(clippy::too_many_arguments)]
fn field_gyro_cost(
    py: Python<'_>,
    t: PyReadonlyArray1<'_, f64>,
    y: PyReadonlyArray2<'_, f64>,
    spans: PyReadonlyArray2<'_, i64>,
    u_from: PyReadonlyArray2<'_, f64>,
    u_to: PyReadonlyArray2<'_, f64>,
    sigma: PyReadonlyArray1<'_, f64>,
    theta: PyReadonlyArray1<'_, f64>,
) -> PyResult<f64> {
    let motions = motions(&t, &y, &spans, &u_from, &u_to, &sigma)?;
    let theta: Vec<f64> = theta.as_array().to_vec();
    if theta.len() != 9 {
        return Err(value_error(CoreError::Shape(
            "theta must be (9,)".to_string(),
        )));
    }
    let (r, _) = py
        .detach(|| motions.residuals_and_jacobian(&theta))
        .map_err(value_error)?;
    Ok(r.norm_squared())
}

/// Whitened Jacobian (2K, 12) of the motion residuals with respect to the rest-fit
/// parameters [b (3), vec(S) (9)], `a` (n, 3) the specific force.
#[pyfunction]
#[pyo3(signature = (t, y, a, spans, u_from, u_to, sigma, theta))]
#[allow(clippy::too_many_arguments)]
fn field_gyro_rest_jacobian<'py>(
    py: Python<'py>,
    t: PyReadonlyArray1<'py, f64>,
    y: PyReadonlyArray2<'py, f64>,
    a: PyReadonlyArray2<'py, f64>,
    spans: PyReadonlyArray2<'py, i64>,
    u_from: PyReadonlyArray2<'py, f64>,
    u_to: PyReadonlyArray2<'py, f64>,
    sigma: PyReadonlyArray1<'py, f64>,
    theta: PyReadonlyArray1<'py, f64>,
) -> PyResult<Arr2<'py>> {
    let motions = motions(&t, &y, &spans, &u_from, &u_to, &sigma)?;
    let a = a.as_array();
    let theta: Vec<f64> = theta.as_array().to_vec();
    let j = py
        .detach(|| rest_parameter_jacobian(&motions, a, &theta))
        .map_err(value_error)?;
    let (r, c) = j.shape();
    Ok(Array2::from_shape_fn((r, c), |(i, k)| j[(i, k)]).into_pyarray(py))
}

/// Rotation (K, 3, 3) over each span of an already calibrated rate `w` (n, 3) in rad/s.
#[pyfunction]
fn rotations_over<'py>(
    py: Python<'py>,
    t: PyReadonlyArray1<'py, f64>,
    w: PyReadonlyArray2<'py, f64>,
    spans: PyReadonlyArray2<'py, i64>,
) -> PyResult<Arr3<'py>> {
    let spans = spans_of(spans.as_array()).map_err(value_error)?;
    let (t, w) = (t.as_array(), w.as_array());
    let rots = py
        .detach(|| core_rotations_over(t, w, &spans))
        .map_err(value_error)?;
    let out = Array3::from_shape_fn((rots.len(), 3, 3), |(i, a, b)| rots[i][(a, b)]);
    Ok(out.into_pyarray(py))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(field_fit_accelerometer, m)?)?;
    m.add_function(wrap_pyfunction!(field_fit_gyroscope, m)?)?;
    m.add_function(wrap_pyfunction!(field_gyro_cost, m)?)?;
    m.add_function(wrap_pyfunction!(rotations_over, m)?)?;
    m.add_function(wrap_pyfunction!(field_gyro_rest_jacobian, m)?)?;
    Ok(())
}
