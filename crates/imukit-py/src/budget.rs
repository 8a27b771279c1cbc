//! Bindings of `imukit_core::budget`: the navigation error budget (strapdown
//! error propagation by covariance analysis and by Monte Carlo).

use imukit_core::budget::{
    covariance_budget, monte_carlo_steps, Block, Ensemble, ErrorSources, Strapdown,
};
use imukit_core::CoreError;
use ndarray::{Array2, Ix4};
use numpy::{
    IntoPyArray, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArrayDyn,
};
use pyo3::prelude::*;

use crate::convert::value_error;

/// The scenario of a budget: initial attitude, constant body rate, specific
/// force, sensed frame rate and the two compensations, with the time step.
#[pyclass(module = "imukit._core", name = "Strapdown", frozen)]
pub struct PyStrapdown {
    model: Strapdown,
    dt: f64,
}

/// The error sources: calibration covariances (na, na), (ng, ng) and the white
/// noise PSDs (3, 3) of each kind, body frame.
#[pyclass(module = "imukit._core", name = "ErrorSources", frozen)]
pub struct PyErrorSources {
    cov_a: Array2<f64>,
    cov_g: Array2<f64>,
    psd_a: Array2<f64>,
    psd_g: Array2<f64>,
}

#[pymethods]
impl PyErrorSources {
    #[new]
    fn new(
        cov_a: PyReadonlyArray2<'_, f64>,
        cov_g: PyReadonlyArray2<'_, f64>,
        psd_a: PyReadonlyArray2<'_, f64>,
        psd_g: PyReadonlyArray2<'_, f64>,
    ) -> Self {
        PyErrorSources {
            cov_a: cov_a.as_array().to_owned(),
            cov_g: cov_g.as_array().to_owned(),
            psd_a: psd_a.as_array().to_owned(),
            psd_g: psd_g.as_array().to_owned(),
        }
    }
}

/// What stays fixed over a Monte Carlo: the sampled calibration errors
/// theta_a (runs, na), theta_g (runs, ng) and the PSD roots root_a, root_g (3, 3).
#[pyclass(module = "imukit._core", name = "Ensemble", frozen)]
pub struct PyEnsemble {
    theta_a: Array2<f64>,
    theta_g: Array2<f64>,
    root_a: Array2<f64>,
    root_g: Array2<f64>,
}

#[pymethods]
impl PyEnsemble {
    #[new]
    fn new(
        theta_a: PyReadonlyArray2<'_, f64>,
        theta_g: PyReadonlyArray2<'_, f64>,
        root_a: PyReadonlyArray2<'_, f64>,
        root_g: PyReadonlyArray2<'_, f64>,
    ) -> Self {
        PyEnsemble {
            theta_a: theta_a.as_array().to_owned(),
            theta_g: theta_g.as_array().to_owned(),
            root_a: root_a.as_array().to_owned(),
            root_g: root_g.as_array().to_owned(),
        }
    }
}

/// The linear covariance budget, per source (accelerometer calibration,
/// gyroscope calibration, accelerometer noise, gyroscope noise).
#[pyclass(module = "imukit._core", name = "CovarianceBudget", frozen, get_all)]
pub struct PyCovarianceBudget {
    /// (4, steps + 1, 9) variance of [psi, dv, dp] per source and time step.
    variance: Py<PyArray3<f64>>,
    /// (4, 9, 9) covariance of [psi, dv, dp] per source at the final time.
    covariance: Py<PyArray3<f64>>,
}

/// One block of Monte Carlo steps.
#[pyclass(module = "imukit._core", name = "MonteCarloBlock", frozen, get_all)]
pub struct PyMonteCarloBlock {
    /// (steps, 9) std over the runs of [psi, dv, dp] after each step.
    std: Py<PyArray2<f64>>,
    /// (runs, 9) [psi, dv, dp] of every run at the end of the block.
    state: Py<PyArray2<f64>>,
}

#[pymethods]
impl PyStrapdown {
    /// c0 (3, 3), rate_b, f_n, w_in (3,), pinv_a (3, Na), pinv_g (3, Ng), dt s > 0.
    #[new]
    fn new(
        c0: PyReadonlyArray2<'_, f64>,
        rate_b: PyReadonlyArray1<'_, f64>,
        f_n: PyReadonlyArray1<'_, f64>,
        w_in: PyReadonlyArray1<'_, f64>,
        pinv_a: PyReadonlyArray2<'_, f64>,
        pinv_g: PyReadonlyArray2<'_, f64>,
        dt: f64,
    ) -> PyResult<Self> {
        let model = Strapdown::new(
            c0.as_array(),
            rate_b.as_array(),
            f_n.as_array(),
            w_in.as_array(),
            pinv_a.as_array(),
            pinv_g.as_array(),
        )
        .map_err(value_error)?;
        if !(dt.is_finite() && dt > 0.0) {
            return Err(value_error(CoreError::Parameter(format!(
                "dt must be finite and > 0 s; got {dt}"
            ))));
        }
        Ok(PyStrapdown { model, dt })
    }

    /// The time step, s.
    #[getter]
    fn dt(&self) -> f64 {
        self.dt
    }

    /// Linear covariance budget over `steps` steps, one source at a time.
    fn covariance(
        &self,
        py: Python<'_>,
        sources: &PyErrorSources,
        steps: usize,
    ) -> PyResult<PyCovarianceBudget> {
        let s = ErrorSources {
            cov_a: sources.cov_a.view(),
            cov_g: sources.cov_g.view(),
            psd_a: sources.psd_a.view(),
            psd_g: sources.psd_g.view(),
        };
        let (model, dt) = (&self.model, self.dt);
        let out = py
            .detach(|| covariance_budget(model, &s, dt, steps))
            .map_err(value_error)?;
        Ok(PyCovarianceBudget {
            variance: out.variance.into_pyarray(py).unbind(),
            covariance: out.covariance.into_pyarray(py).unbind(),
        })
    }

    /// `steps` Monte Carlo steps from step `first`: noise (steps, 2, runs, 3)
    /// standard normal draws (gyroscope, accelerometer) or None, state (runs, 9).
    #[pyo3(signature = (ensemble, first, steps, noise, state))]
    fn monte_carlo<'py>(
        &self,
        py: Python<'py>,
        ensemble: &PyEnsemble,
        first: usize,
        steps: usize,
        noise: Option<PyReadonlyArrayDyn<'py, f64>>,
        state: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<PyMonteCarloBlock> {
        let noise = match &noise {
            Some(w) => Some(w.as_array().into_dimensionality::<Ix4>().map_err(|_| {
                value_error(CoreError::Shape(format!(
                    "noise must be (steps, 2, runs, 3); got {:?}",
                    w.as_array().shape()
                )))
            })?),
            None => None,
        };
        let runs = Ensemble {
            theta_a: ensemble.theta_a.view(),
            theta_g: ensemble.theta_g.view(),
            root_a: ensemble.root_a.view(),
            root_g: ensemble.root_g.view(),
        };
        let block = Block {
            dt: self.dt,
            first,
            steps,
        };
        let (model, x0) = (&self.model, state.as_array());
        let out = py
            .detach(|| monte_carlo_steps(model, &runs, block, noise, x0))
            .map_err(value_error)?;
        Ok(PyMonteCarloBlock {
            std: out.std.into_pyarray(py).unbind(),
            state: out.state.into_pyarray(py).unbind(),
        })
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyStrapdown>()?;
    m.add_class::<PyErrorSources>()?;
    m.add_class::<PyEnsemble>()?;
    m.add_class::<PyCovarianceBudget>()?;
    m.add_class::<PyMonteCarloBlock>()?;
    Ok(())
}
