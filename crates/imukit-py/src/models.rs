//! Bindings of `imukit_core::models`: sensor-level maps and the cluster's affine maps.

use imukit_core::models::cluster::{affine_rows as core_affine_rows, pseudo_inverse};
use imukit_core::models::sensor::{Quantizer, Sensor, SensorParams};
use imukit_core::CoreError;
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArrayDyn, PyReadonlyArray1, PyReadonlyArray2,
    PyReadonlyArrayDyn,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::convert::value_error;

/// The eight sensor parameters in the order of `imukit.SensorModel`:
/// (bias, scale_factor, asymmetry, k2, k3, dead_zone, quantum, saturation).
type Params = (f64, f64, f64, f64, f64, f64, f64, f64);

fn sensor(p: Params) -> PyResult<Sensor> {
    let (bias, scale_factor, asymmetry, k2, k3, dead_zone, quantum, saturation) = p;
    Sensor::new(SensorParams {
        bias,
        scale_factor,
        asymmetry,
        k2,
        k3,
        dead_zone,
        quantum,
        saturation,
    })
    .map_err(value_error)
}

/// Forward map true input -> output of one sensing axis, elementwise over any
/// shape (axis 0 is time for the accumulating quantizer).
#[pyfunction]
fn sensor_output<'py>(
    py: Python<'py>,
    x: PyReadonlyArrayDyn<'py, f64>,
    params: Params,
    quantizer: &str,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let s = sensor(params)?;
    let quantizer: Quantizer = quantizer.parse().map_err(value_error)?;
    let x = x.as_array();
    let out = py.detach(|| s.output(x, quantizer));
    Ok(out.into_pyarray(py))
}

/// Inverse map output -> true input, elementwise over any shape.
#[pyfunction]
fn sensor_input<'py>(
    py: Python<'py>,
    y: PyReadonlyArrayDyn<'py, f64>,
    params: Params,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let s = sensor(params)?;
    let y = y.as_array();
    let out = py.detach(|| s.input(y));
    Ok(out.into_pyarray(py))
}

/// Mask of outputs whose input cannot be recovered, elementwise over any shape.
#[pyfunction]
fn sensor_ambiguous<'py>(
    py: Python<'py>,
    y: PyReadonlyArrayDyn<'py, f64>,
    params: Params,
) -> PyResult<Bound<'py, PyArrayDyn<bool>>> {
    let s = sensor(params)?;
    let y = y.as_array();
    let out = py.detach(|| s.ambiguous(y));
    Ok(out.into_pyarray(py))
}

/// The interval (u_min, u_max) past the dead zone where the nonlinearity is one-to-one.
#[pyfunction]
fn sensor_monotonic_range(params: Params) -> PyResult<(f64, f64)> {
    Ok(sensor(params)?.monotonic_range())
}

/// Pseudo-inverse of an (N, 3) M: returns (pinv (3, N), singular values (3,),
/// condition number). Raises ValueError naming the blind directions when rank < 3.
#[pyfunction]
#[allow(clippy::type_complexity)]
fn cluster_pinv<'py>(
    py: Python<'py>,
    m: PyReadonlyArray2<'py, f64>,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<f64>>, f64)> {
    match pseudo_inverse(m.as_array()) {
        Ok(p) => Ok((
            p.pinv.into_pyarray(py),
            p.singular_values.to_vec().into_pyarray(py),
            p.condition_number,
        )),
        Err(e @ CoreError::RankDeficient { .. }) => Err(PyValueError::new_err(e.to_string())),
        Err(e) => Err(value_error(e)),
    }
}

/// Rows map `out_k = A x_k + c`: x (K, p) any layout, A (m, p), c (m,) -> (K, m).
#[pyfunction]
fn affine_rows<'py>(
    py: Python<'py>,
    x: PyReadonlyArray2<'py, f64>,
    a: PyReadonlyArray2<'py, f64>,
    c: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (x, a, c) = (x.as_array(), a.as_array(), c.as_array());
    let out = py
        .detach(|| core_affine_rows(x, a, c))
        .map_err(value_error)?;
    Ok(out.into_pyarray(py))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(sensor_output, m)?)?;
    m.add_function(wrap_pyfunction!(sensor_input, m)?)?;
    m.add_function(wrap_pyfunction!(sensor_ambiguous, m)?)?;
    m.add_function(wrap_pyfunction!(sensor_monotonic_range, m)?)?;
    m.add_function(wrap_pyfunction!(cluster_pinv, m)?)?;
    m.add_function(wrap_pyfunction!(affine_rows, m)?)?;
    Ok(())
}
