//! Bindings of `imukit_core::navigation`: strapdown error propagation.

use imukit_core::navigation::{covariance_budget, monte_carlo_steps, Strapdown};
use imukit_core::CoreError;
use ndarray::Ix4;
use numpy::{
    IntoPyArray, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArrayDyn,
};
use pyo3::prelude::*;

use crate::convert::value_error;

type Arr2<'py> = Bound<'py, PyArray2<f64>>;
type Arr3<'py> = Bound<'py, PyArray3<f64>>;

/// The scenario arrays: c0 (3, 3), rate_b, f_n, w_in (3,), pinv_a (3, Na), pinv_g (3, Ng).
type ScenarioArgs<'py> = (
    PyReadonlyArray2<'py, f64>,
    PyReadonlyArray1<'py, f64>,
    PyReadonlyArray1<'py, f64>,
    PyReadonlyArray1<'py, f64>,
    PyReadonlyArray2<'py, f64>,
    PyReadonlyArray2<'py, f64>,
);

fn scenario(s: &ScenarioArgs<'_>) -> Result<Strapdown, CoreError> {
    Strapdown::new(
        s.0.as_array(),
        s.1.as_array(),
        s.2.as_array(),
        s.3.as_array(),
        s.4.as_array(),
        s.5.as_array(),
    )
}

/// Linear covariance budget: scenario (c0, rate_b, f_n, w_in, pinv_a, pinv_g), cov_a (na, na),
/// cov_g (ng, ng), psd_a, psd_g (3, 3), dt, steps -> (variance (4, steps + 1, 9),
/// covariance (4, 9, 9)) per source (accelerometer calibration, gyroscope calibration,
/// accelerometer noise, gyroscope noise).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn strapdown_covariance<'py>(
    py: Python<'py>,
    scenario_arrays: ScenarioArgs<'py>,
    cov_a: PyReadonlyArray2<'py, f64>,
    cov_g: PyReadonlyArray2<'py, f64>,
    psd_a: PyReadonlyArray2<'py, f64>,
    psd_g: PyReadonlyArray2<'py, f64>,
    dt: f64,
    steps: usize,
) -> PyResult<(Arr3<'py>, Arr3<'py>)> {
    let model = scenario(&scenario_arrays).map_err(value_error)?;
    let (cov_a, cov_g) = (cov_a.as_array(), cov_g.as_array());
    let (psd_a, psd_g) = (psd_a.as_array(), psd_g.as_array());
    let out = py
        .detach(|| covariance_budget(&model, cov_a, cov_g, psd_a, psd_g, dt, steps))
        .map_err(value_error)?;
    Ok((
        out.variance.into_pyarray(py),
        out.covariance.into_pyarray(py),
    ))
}

/// One block of Monte Carlo steps: scenario, theta_a (runs, na), theta_g (runs, ng),
/// root_a, root_g (3, 3), dt, first, steps, noise (steps, 2, runs, 3) or None,
/// state (runs, 9) -> (std (steps, 9), state (runs, 9)).
#[pyfunction]
#[pyo3(signature = (scenario_arrays, theta_a, theta_g, root_a, root_g, dt, first, steps, noise, state))]
#[allow(clippy::too_many_arguments)]
fn strapdown_monte_carlo<'py>(
    py: Python<'py>,
    scenario_arrays: ScenarioArgs<'py>,
    theta_a: PyReadonlyArray2<'py, f64>,
    theta_g: PyReadonlyArray2<'py, f64>,
    root_a: PyReadonlyArray2<'py, f64>,
    root_g: PyReadonlyArray2<'py, f64>,
    dt: f64,
    first: usize,
    steps: usize,
    noise: Option<PyReadonlyArrayDyn<'py, f64>>,
    state: PyReadonlyArray2<'py, f64>,
) -> PyResult<(Arr2<'py>, Arr2<'py>)> {
    let model = scenario(&scenario_arrays).map_err(value_error)?;
    let noise = match &noise {
        Some(w) => Some(w.as_array().into_dimensionality::<Ix4>().map_err(|_| {
            value_error(CoreError::Shape(format!(
                "noise must be (steps, 2, runs, 3); got {:?}",
                w.as_array().shape()
            )))
        })?),
        None => None,
    };
    let (ta, tg) = (theta_a.as_array(), theta_g.as_array());
    let (ra, rg, x0) = (root_a.as_array(), root_g.as_array(), state.as_array());
    let out = py
        .detach(|| monte_carlo_steps(&model, ta, tg, ra, rg, dt, first, steps, noise, x0))
        .map_err(value_error)?;
    Ok((out.std.into_pyarray(py), out.state.into_pyarray(py)))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(strapdown_covariance, m)?)?;
    m.add_function(wrap_pyfunction!(strapdown_monte_carlo, m)?)?;
    Ok(())
}
