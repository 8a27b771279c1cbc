//! Bindings of `imukit_core::sim`: sequential stochastic processes.

use imukit_core::sim::gauss_markov as core_gauss_markov;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;

use crate::convert::value_error;

/// First-order Gauss-Markov recursion x_k = phi x_{k-1} + w_k per channel:
/// w (n, channels), phi (channels,), x0 (channels,) -> (n, channels).
#[pyfunction]
fn gauss_markov<'py>(
    py: Python<'py>,
    w: PyReadonlyArray2<'py, f64>,
    phi: PyReadonlyArray1<'py, f64>,
    x0: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (w, phi, x0) = (w.as_array(), phi.as_array(), x0.as_array());
    let out = py
        .detach(|| core_gauss_markov(w, phi, x0))
        .map_err(value_error)?;
    Ok(out.into_pyarray(py))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(gauss_markov, m)?)?;
    Ok(())
}
