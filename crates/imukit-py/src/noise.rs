//! Bindings of `imukit_core::noise`: Allan-family variances, one-shot and streamed.

use imukit_core::noise::{
    allan_variance as core_allan_variance, modified_recursion as core_modified_recursion,
    second_difference_squares as core_sds, second_difference_sums as core_sd_sums,
    AllanAccumulator, Method,
};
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

/// Allan-family variances at a set of averaging factors.
#[pyclass(module = "imukit._core", name = "AllanVariance", frozen, get_all)]
pub struct PyAllanVariance {
    /// (len(ms), axes) variance per factor and axis (units of x squared).
    avar: Py<PyArray2<f64>>,
    /// (len(ms),) int64 number of terms averaged at each factor.
    n_terms: Py<PyArray1<i64>>,
    /// Rate samples consumed.
    samples: usize,
}

fn output(py: Python<'_>, r: imukit_core::noise::AllanVariance) -> PyAllanVariance {
    let n_terms: Vec<i64> = r.n_terms.iter().map(|&n| n as i64).collect();
    PyAllanVariance {
        avar: r.avar.into_pyarray(py).unbind(),
        n_terms: n_terms.into_pyarray(py).unbind(),
        samples: r.samples,
    }
}

/// Allan-family variance of x (n, axes) at averaging factors ms (increasing):
/// -> AllanVariance.
#[pyfunction]
fn allan_variance<'py>(
    py: Python<'py>,
    x: PyReadonlyArray2<'py, f64>,
    ms: Vec<usize>,
    method_name: &str,
) -> PyResult<PyAllanVariance> {
    let m = method(method_name)?;
    let x = x.as_array();
    let r = py
        .detach(|| core_allan_variance(x, &ms, m))
        .map_err(value_error)?;
    Ok(output(py, r))
}

/// Streaming Allan-family variance: memory set by the largest factor, not by the
/// number of samples; values identical to `allan_variance` on the whole record.
#[pyclass(module = "imukit._core")]
struct AllanAccumulatorCore {
    inner: AllanAccumulator,
    axes: usize,
}

#[pymethods]
impl AllanAccumulatorCore {
    #[new]
    fn new(ms: Vec<usize>, axes: usize, method_name: &str) -> PyResult<Self> {
        let inner = AllanAccumulator::new(&ms, axes, method(method_name)?).map_err(value_error)?;
        Ok(Self { inner, axes })
    }

    /// Feed the next (rows, axes) chunk.
    fn update(&mut self, py: Python<'_>, chunk: PyReadonlyArray2<'_, f64>) -> PyResult<()> {
        let chunk = chunk.as_array();
        let inner = &mut self.inner;
        py.detach(|| inner.update(chunk)).map_err(value_error)
    }

    /// The variances of the samples so far.
    fn result(&mut self, py: Python<'_>) -> PyAllanVariance {
        let inner = &mut self.inner;
        let r = py.detach(|| inner.result());
        output(py, r)
    }

    /// Keep (or stop keeping) a copy of every new cumulative value.
    fn keep_cumulative(&mut self, keep: bool) {
        self.inner.keep_cumulative(keep);
    }

    /// Cumulative values added since the last call: (rows, axes), S_0 = 0 first.
    fn take_cumulative<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let axes = self.axes;
        let flat = self.inner.take_cumulative();
        let rows = flat.len() / axes;
        let arr = ndarray::Array2::from_shape_vec((rows, axes), flat)
            .map_err(|e| value_error(CoreError::Shape(e.to_string())))?;
        Ok(arr.into_pyarray(py))
    }

    /// Rate samples consumed so far.
    #[getter]
    fn samples(&self) -> usize {
        self.inner.samples()
    }
}

/// Per column, sum of (a - 2 b + c)^2 over three (rows, axes) blocks -> (axes,).
#[pyfunction]
fn second_difference_squares<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
    c: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let (a, b, c) = (a.as_array(), b.as_array(), c.as_array());
    let out = py.detach(|| core_sds(a, b, c)).map_err(value_error)?;
    Ok(out.into_pyarray(py))
}

/// Per column, compensated sum of (a - 2 b + c) over three (rows, axes) blocks.
#[pyfunction]
fn second_difference_sums<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
    c: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let (a, b, c) = (a.as_array(), b.as_array(), c.as_array());
    let out = py.detach(|| core_sd_sums(a, b, c)).map_err(value_error)?;
    Ok(out.into_pyarray(py))
}

type Pair<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// Modified-variance recursion over four (rows, axes) blocks from state v (axes,):
/// -> (sum of v^2 per column, v after the last row).
#[pyfunction]
fn modified_recursion<'py>(
    py: Python<'py>,
    s0: PyReadonlyArray2<'py, f64>,
    s1: PyReadonlyArray2<'py, f64>,
    s2: PyReadonlyArray2<'py, f64>,
    s3: PyReadonlyArray2<'py, f64>,
    v: Vec<f64>,
) -> PyResult<Pair<'py>> {
    let (s0, s1, s2, s3) = (s0.as_array(), s1.as_array(), s2.as_array(), s3.as_array());
    let mut v = v;
    let sums = py
        .detach(|| core_modified_recursion(s0, s1, s2, s3, &mut v))
        .map_err(value_error)?;
    Ok((sums.into_pyarray(py), v.into_pyarray(py)))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(allan_variance, m)?)?;
    m.add_function(wrap_pyfunction!(second_difference_squares, m)?)?;
    m.add_function(wrap_pyfunction!(second_difference_sums, m)?)?;
    m.add_function(wrap_pyfunction!(modified_recursion, m)?)?;
    m.add_class::<AllanAccumulatorCore>()?;
    m.add_class::<PyAllanVariance>()?;
    Ok(())
}
