//! Bindings of `imukit_core::statics`: the rests of a recording.

use imukit_core::statics::{static_intervals as core_static_intervals, StaticOptions};
use ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;

use crate::convert::value_error;

/// Settings of the static detector (times in s, the merge angle in rad).
#[pyclass(module = "imukit._core", name = "StaticOptions", frozen)]
pub struct PyStaticOptions {
    inner: StaticOptions,
}

#[pymethods]
impl PyStaticOptions {
    #[new]
    #[pyo3(signature = (*, window=0.5, threshold_factor=10.0, min_rest=1.0, min_gap=1.0,
                        initial_rest=1.0, merge_angle=0.02))]
    fn new(
        window: f64,
        threshold_factor: f64,
        min_rest: f64,
        min_gap: f64,
        initial_rest: f64,
        merge_angle: f64,
    ) -> Self {
        PyStaticOptions {
            inner: StaticOptions {
                window,
                threshold_factor,
                min_rest,
                min_gap,
                initial_rest,
                merge_angle,
            },
        }
    }

    /// Window length of the moving variance, s.
    #[getter]
    fn window(&self) -> f64 {
        self.inner.window
    }
    /// Threshold on the normalised statistic (multiples of the rest level).
    #[getter]
    fn threshold_factor(&self) -> f64 {
        self.inner.threshold_factor
    }
    /// Shortest rest kept, s.
    #[getter]
    fn min_rest(&self) -> f64 {
        self.inner.min_rest
    }
    /// Gaps shorter than this (s) between rests in one pose join them in a group.
    #[getter]
    fn min_gap(&self) -> f64 {
        self.inner.min_gap
    }
    /// Shortest initial rest that sets the noise level, s.
    #[getter]
    fn initial_rest(&self) -> f64 {
        self.inner.initial_rest
    }
    /// Largest angle between the mean accelerations of two parts of one rest, rad.
    #[getter]
    fn merge_angle(&self) -> f64 {
        self.inner.merge_angle
    }
}

/// What static detection found.
#[pyclass(module = "imukit._core", name = "StaticDetection", frozen, get_all)]
pub struct PyStaticDetection {
    /// (K, 2) int64 half-open sample ranges `[start, end)`, in time order.
    intervals: Py<PyArray2<i64>>,
    /// (K,) int64 group of each interval (parts of one rest share a group).
    groups: Py<PyArray1<i64>>,
    /// (n,) normalised statistic per sample (inf where a sample is invalid).
    statistic: Py<PyArray1<f64>>,
    /// The threshold applied to the statistic.
    threshold: f64,
    /// (start, end) of the initial rest, or None.
    initial_rest: Option<(usize, usize)>,
    /// Accelerometer noise level of the initial rest.
    accel_level: f64,
    /// Gyroscope noise level of the initial rest, or None without a gyroscope.
    gyro_level: Option<f64>,
}

/// Rests of a recording: t (n,) s, accel (n, 3), gyro (n, 3) or None, valid (n,)
/// bool, any layout.
#[pyfunction]
fn static_intervals<'py>(
    py: Python<'py>,
    t: PyReadonlyArray1<'py, f64>,
    accel: PyReadonlyArray2<'py, f64>,
    gyro: Option<PyReadonlyArray2<'py, f64>>,
    valid: PyReadonlyArray1<'py, bool>,
    options: &PyStaticOptions,
) -> PyResult<PyStaticDetection> {
    let (t, accel, valid) = (t.as_array(), accel.as_array(), valid.as_array());
    let gyro = gyro.as_ref().map(|g| g.as_array());
    let opts = &options.inner;
    let r = py
        .detach(|| core_static_intervals(t, accel, gyro, valid, opts))
        .map_err(value_error)?;
    let k = r.intervals.len();
    let iv = Array2::from_shape_fn((k, 2), |(i, c)| {
        let (s, e) = r.intervals[i];
        (if c == 0 { s } else { e }) as i64
    });
    let groups = Array1::from_iter(r.groups.iter().map(|&g| g as i64));
    Ok(PyStaticDetection {
        intervals: iv.into_pyarray(py).unbind(),
        groups: groups.into_pyarray(py).unbind(),
        statistic: Array1::from_vec(r.statistic).into_pyarray(py).unbind(),
        threshold: r.threshold,
        initial_rest: r.initial_rest,
        accel_level: r.accel_level,
        gyro_level: r.gyro_level,
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyStaticOptions>()?;
    m.add_class::<PyStaticDetection>()?;
    m.add_function(wrap_pyfunction!(static_intervals, m)?)?;
    Ok(())
}
