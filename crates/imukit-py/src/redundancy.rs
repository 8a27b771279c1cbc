//! Bindings of `imukit_core::redundancy`: the parity basis, the CUSUM
//! threshold and the streaming parity monitor.

use imukit_core::redundancy::monitor::{MonitorDesign, MonitorOutput, ParityMonitor};
use imukit_core::redundancy::parity_basis as core_parity_basis;
use imukit_core::redundancy::{cusum_arl0 as core_arl0, cusum_threshold as core_threshold};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;

use crate::convert::value_error;

/// Orthonormal rows V ((N - 3), N) of the left null space of M (N, 3): V M = 0.
#[pyfunction]
fn parity_basis<'py>(
    py: Python<'py>,
    m: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let v = core_parity_basis(m.as_array()).map_err(value_error)?;
    Ok(v.into_pyarray(py))
}

/// Threshold h of a one-sided CUSUM (reference k, noise std) for a run length
/// `arl0` samples to a false alarm (Siegmund's approximation).
#[pyfunction]
fn cusum_threshold(k: f64, arl0: f64) -> PyResult<f64> {
    core_threshold(k, arl0).map_err(value_error)
}

/// Siegmund's run length to a false alarm of a one-sided CUSUM (k, h in noise std).
#[pyfunction]
fn cusum_arl0(k: f64, h: f64) -> f64 {
    core_arl0(k, h)
}

/// One chunk's results, sample by sample (see `MonitorOutput` in the core).
#[pyclass(module = "imukit._core", frozen)]
pub struct MonitorChunk {
    #[pyo3(get)]
    statistic: Py<PyArray1<f64>>,
    #[pyo3(get)]
    tested: Py<PyArray1<bool>>,
    #[pyo3(get)]
    valid: Py<PyArray1<bool>>,
    #[pyo3(get)]
    abrupt: Py<PyArray1<bool>>,
    #[pyo3(get)]
    drift_statistic: Py<PyArray1<f64>>,
    #[pyo3(get)]
    drift: Py<PyArray1<bool>>,
    #[pyo3(get)]
    isolated: Py<PyArray1<i64>>,
    #[pyo3(get)]
    fault_size: Py<PyArray1<f64>>,
    #[pyo3(get)]
    start: u64,
}

impl MonitorChunk {
    fn new(py: Python<'_>, o: MonitorOutput, start: u64) -> Self {
        Self {
            statistic: o.statistic.into_pyarray(py).unbind(),
            tested: o.tested.into_pyarray(py).unbind(),
            valid: o.valid.into_pyarray(py).unbind(),
            abrupt: o.abrupt.into_pyarray(py).unbind(),
            drift_statistic: o.drift_statistic.into_pyarray(py).unbind(),
            drift: o.drift.into_pyarray(py).unbind(),
            isolated: o.isolated.into_pyarray(py).unbind(),
            fault_size: o.fault_size.into_pyarray(py).unbind(),
            start,
        }
    }
}

/// The fixed part of a monitor (see `MonitorDesign` in the core): the
/// whitening map, the chi-square threshold, isolability, the CUSUM bank.
#[pyclass(module = "imukit._core", name = "MonitorDesign", frozen)]
pub struct PyMonitorDesign {
    inner: MonitorDesign,
}

#[pymethods]
impl PyMonitorDesign {
    #[new]
    #[pyo3(signature = (*, a, c, window, threshold, isolable, cusum_k, cusum_h))]
    fn new(
        a: PyReadonlyArray2<'_, f64>,
        c: PyReadonlyArray1<'_, f64>,
        window: usize,
        threshold: f64,
        isolable: Vec<bool>,
        cusum_k: Vec<f64>,
        cusum_h: Vec<f64>,
    ) -> PyResult<Self> {
        let inner = MonitorDesign {
            a: a.as_array().to_owned(),
            c: c.as_array().to_owned(),
            window,
            threshold,
            isolable,
            cusum_k,
            cusum_h,
        };
        // Refuse a bad design here, where its arguments are named.
        ParityMonitor::new(inner.clone()).map_err(value_error)?;
        Ok(Self { inner })
    }

    /// Samples per chi-square test.
    #[getter]
    fn window(&self) -> usize {
        self.inner.window
    }

    /// Chi-square threshold.
    #[getter]
    fn threshold(&self) -> f64 {
        self.inner.threshold
    }
}

/// The streaming parity monitor; state survives between `update` calls.
#[pyclass(module = "imukit._core", name = "ParityMonitorCore")]
pub struct PyParityMonitor {
    inner: ParityMonitor,
}

#[pymethods]
impl PyParityMonitor {
    #[new]
    fn new(design: &Bound<'_, PyMonitorDesign>) -> PyResult<Self> {
        Ok(Self {
            inner: ParityMonitor::new(design.get().inner.clone()).map_err(value_error)?,
        })
    }

    /// Run the tests over a (K, N) chunk of outputs (any layout).
    fn update(
        &mut self,
        py: Python<'_>,
        chunk: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<MonitorChunk> {
        let start = self.inner.samples();
        let chunk = chunk.as_array();
        let inner = &mut self.inner;
        let out = py.detach(|| inner.update(chunk)).map_err(value_error)?;
        Ok(MonitorChunk::new(py, out, start))
    }

    /// Forget the stream.
    fn reset(&mut self) {
        self.inner.reset();
    }

    /// Samples seen so far.
    #[getter]
    fn samples(&self) -> u64 {
        self.inner.samples()
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(parity_basis, m)?)?;
    m.add_function(wrap_pyfunction!(cusum_threshold, m)?)?;
    m.add_function(wrap_pyfunction!(cusum_arl0, m)?)?;
    m.add_class::<MonitorChunk>()?;
    m.add_class::<PyMonitorDesign>()?;
    m.add_class::<PyParityMonitor>()?;
    Ok(())
}
