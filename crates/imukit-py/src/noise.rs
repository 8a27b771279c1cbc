//! Bindings of `imukit_core::noise`: Allan-family variances, one-shot and streamed.

use imukit_core::noise::{allan_variance as core_allan_variance, AllanAccumulator, Method};
use imukit_core::CoreError;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2};
use pyo3::prelude::*;

use crate::convert::value_error;

fn method(name: &str) -> PyResult<Method> {
    match name {
        "overlapping" => Ok(Method::Overlapping),
        "modified" => Ok(Method::Modified),
        "total" => Ok(Method::Total),
        other => Err(value_error(CoreError::Parameter(format!(
            "method must be 'overlapping', 'modified' or 'total'; got {other:?}"
        )))),
    }
}

type Output<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<i64>>, usize);

fn output<'py>(py: Python<'py>, r: imukit_core::noise::AllanVariance) -> Output<'py> {
    let n_terms: Vec<i64> = r.n_terms.iter().map(|&n| n as i64).collect();
    (r.avar.into_pyarray(py), n_terms.into_pyarray(py), r.samples)
}

/// Allan-family variance of x (n, axes) at averaging factors ms (increasing):
/// -> (avar (len(ms), axes), n_terms (len(ms),), samples).
#[pyfunction]
fn allan_variance<'py>(
    py: Python<'py>,
    x: PyReadonlyArray2<'py, f64>,
    ms: Vec<usize>,
    method_name: &str,
) -> PyResult<Output<'py>> {
    let m = method(method_name)?;
    let x = x.as_array();
    let r = py.detach(|| core_allan_variance(x, &ms, m)).map_err(value_error)?;
    Ok(output(py, r))
}

/// Streaming Allan-family variance: memory set by the largest factor, not by the
/// number of samples; values identical to `allan_variance` on the whole record.
#[pyclass(module = "imukit._core")]
struct AllanAccumulatorCore {
    inner: AllanAccumulator,
}

#[pymethods]
impl AllanAccumulatorCore {
    #[new]
    fn new(ms: Vec<usize>, axes: usize, method_name: &str) -> PyResult<Self> {
        let inner = AllanAccumulator::new(&ms, axes, method(method_name)?).map_err(value_error)?;
        Ok(Self { inner })
    }

    /// Feed the next (rows, axes) chunk.
    fn update(&mut self, py: Python<'_>, chunk: PyReadonlyArray2<'_, f64>) -> PyResult<()> {
        let chunk = chunk.as_array();
        let inner = &mut self.inner;
        py.detach(|| inner.update(chunk)).map_err(value_error)
    }

    /// (avar, n_terms, samples) so far.
    fn result<'py>(&mut self, py: Python<'py>) -> Output<'py> {
        let inner = &mut self.inner;
        let r = py.detach(|| inner.result());
        output(py, r)
    }

    /// Rate samples consumed so far.
    #[getter]
    fn samples(&self) -> usize {
        self.inner.samples()
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(allan_variance, m)?)?;
    m.add_class::<AllanAccumulatorCore>()?;
    Ok(())
}
