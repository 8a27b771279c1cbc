//! Bindings of `imukit_core::calibrate`: the recursive calibration filter.

use imukit_core::calibrate::kalman::{
    History, KalmanConfig, KalmanFilter as CoreFilter, Mode, Prior, Snapshot, Stats, Terms,
    ThermalRows,
};
use imukit_core::CoreError;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::value_error;

/// theta and its covariance, as numpy arrays.
type Pair<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>);

/// The calibration Kalman filter (square-root information form) over
/// theta = [m_i1, m_i2, m_i3, b_i, (terms)] sensor by sensor.
#[pyclass(module = "imukit._core", name = "KalmanFilter")]
pub struct PyKalmanFilter {
    inner: CoreFilter,
}

/// How a run is conducted: gating, NaN rows, history, reporting, layout.
#[pyclass(module = "imukit._core", name = "KalmanOptions", frozen, get_all)]
pub struct PyKalmanOptions {
    /// Reject a sample whose normalised innovation squared exceeds this; None: no gate.
    gate_threshold: Option<f64>,
    /// Skip (and count) rows with NaN/inf; False refuses them.
    skip_nan: bool,
    /// Keep at most this many history records (0: no history).
    history_len: usize,
    /// Initial spacing of the history records, in samples (>= 1).
    history_stride: u64,
    /// Keep the indices of at most this many rejected samples.
    max_reported: usize,
    /// Force a layout ('shared', 'independent', 'joint'); None picks the fastest exact one.
    mode: Option<String>,
    /// Temperature regressors (`z_out = M(T) z_in + b(T)`); None: `[z_in, 1]`.
    thermal: Option<Py<PyKalmanThermal>>,
}

/// The temperature regressors of a filter: T_0 and the degrees of b(T) and M(T).
#[pyclass(module = "imukit._core", name = "KalmanThermal", frozen, get_all)]
pub struct PyKalmanThermal {
    /// T_0, the temperature the polynomials expand about.
    reference: f64,
    /// Degree p of b(T).
    bias_order: usize,
    /// Degree q of M(T).
    scale_order: usize,
}

#[pymethods]
impl PyKalmanThermal {
    #[new]
    #[pyo3(signature = (reference, bias_order=3, scale_order=1))]
    fn new(reference: f64, bias_order: usize, scale_order: usize) -> Self {
        PyKalmanThermal {
            reference,
            bias_order,
            scale_order,
        }
    }
}

#[pymethods]
impl PyKalmanOptions {
    #[new]
    #[pyo3(signature = (*, gate_threshold=None, skip_nan=true, history_len=0, history_stride=1,
                        max_reported=10000, mode=None, thermal=None))]
    fn new(
        gate_threshold: Option<f64>,
        skip_nan: bool,
        history_len: usize,
        history_stride: u64,
        max_reported: usize,
        mode: Option<String>,
        thermal: Option<Py<PyKalmanThermal>>,
    ) -> PyResult<Self> {
        mode_arg(mode.as_deref())?;
        Ok(PyKalmanOptions {
            gate_threshold,
            skip_nan,
            history_len,
            history_stride,
            max_reported,
            mode,
            thermal,
        })
    }
}

/// Counters kept over the whole run.
#[pyclass(module = "imukit._core", name = "KalmanStats", frozen, get_all)]
pub struct PyKalmanStats {
    /// Rows seen (used, rejected and skipped).
    samples: u64,
    /// Rows folded into the estimate.
    used: u64,
    /// Rows rejected by the innovation gate.
    rejected: u64,
    /// Rows skipped for NaN/inf.
    nan_skipped: u64,
    /// Sum of the normalised innovations squared.
    nis_sum: f64,
    /// Number of terms in nis_sum.
    nis_count: u64,
}

/// The decimated record of the estimate and its std.
#[pyclass(module = "imukit._core", name = "KalmanHistory", frozen, get_all)]
pub struct PyKalmanHistory {
    /// (L,) uint64 sample index after which each record was taken.
    index: Py<PyArray1<u64>>,
    /// (L, N p) estimate of theta; NaN while undetermined.
    estimate: Py<PyArray2<f64>>,
    /// (L, N p) standard deviation of theta; inf while undetermined.
    std: Py<PyArray2<f64>>,
}

fn terms_arg(terms: &[String]) -> PyResult<Terms> {
    let mut t = Terms::default();
    for name in terms {
        match name.as_str() {
            "asymmetry" => t.asymmetry = true,
            "k2" => t.k2 = true,
            "k3" => t.k3 = true,
            other => {
                return Err(PyValueError::new_err(format!(
                    "terms must be among 'asymmetry', 'k2', 'k3'; got {other:?}"
                )))
            }
        }
    }
    Ok(t)
}

fn mode_arg(mode: Option<&str>) -> PyResult<Option<Mode>> {
    match mode {
        None => Ok(None),
        Some("shared") => Ok(Some(Mode::Shared)),
        Some("independent") => Ok(Some(Mode::Independent)),
        Some("joint") => Ok(Some(Mode::Joint)),
        Some(other) => Err(PyValueError::new_err(format!(
            "mode must be 'shared', 'independent' or 'joint'; got {other:?}"
        ))),
    }
}

fn mode_name(mode: Mode) -> &'static str {
    match mode {
        Mode::Shared => "shared",
        Mode::Independent => "independent",
        Mode::Joint => "joint",
    }
}

fn item<'py>(d: &Bound<'py, PyDict>, key: &str) -> PyResult<Bound<'py, PyAny>> {
    d.get_item(key)?
        .ok_or_else(|| PyValueError::new_err(format!("the saved state lacks {key:?}")))
}

fn f64_vec(d: &Bound<'_, PyDict>, key: &str) -> PyResult<Vec<f64>> {
    let a: PyReadonlyArray1<'_, f64> = item(d, key)?.extract()?;
    Ok(a.as_array().to_vec())
}

fn u64_vec(d: &Bound<'_, PyDict>, key: &str) -> PyResult<Vec<u64>> {
    let a: PyReadonlyArray1<'_, u64> = item(d, key)?.extract()?;
    Ok(a.as_array().to_vec())
}

#[pymethods]
impl PyKalmanFilter {
    /// sigma (N,) measurement-noise std, process_std (N p,), terms: names among
    /// 'asymmetry', 'k2', 'k3'; axes (N, 3) or (0, 3): the linear response used by
    /// the sensor-level regressors; prior_mean (N p,) and prior_cov (N p, N p) or
    /// None (diffuse); options: KalmanOptions (default: no gate, NaN rows skipped,
    /// no history).
    #[new]
    #[pyo3(signature = (sigma, process_std, terms, axes, prior_mean=None, prior_cov=None,
                        options=None))]
    fn new(
        sigma: PyReadonlyArray1<'_, f64>,
        process_std: PyReadonlyArray1<'_, f64>,
        terms: Vec<String>,
        axes: PyReadonlyArray2<'_, f64>,
        prior_mean: Option<PyReadonlyArray1<'_, f64>>,
        prior_cov: Option<PyReadonlyArray2<'_, f64>>,
        options: Option<&PyKalmanOptions>,
    ) -> PyResult<Self> {
        let axes = axes.as_array();
        if axes.ncols() != 3 {
            return Err(value_error(CoreError::Shape(format!(
                "axes must be (N, 3); got {:?}",
                axes.dim()
            ))));
        }
        let mut cfg = KalmanConfig::new(sigma.as_array().to_vec());
        cfg.terms = terms_arg(&terms)?;
        cfg.axes = axes
            .rows()
            .into_iter()
            .map(|r| [r[0], r[1], r[2]])
            .collect();
        cfg.process_std = process_std.as_array().to_vec();
        if let Some(o) = options {
            cfg.gate_threshold = o.gate_threshold;
            cfg.skip_nan = o.skip_nan;
            cfg.history_len = o.history_len;
            cfg.history_stride = o.history_stride;
            cfg.max_reported = o.max_reported;
            cfg.force_mode = mode_arg(o.mode.as_deref())?;
            cfg.thermal = o.thermal.as_ref().map(|th| {
                let th = th.get();
                ThermalRows {
                    reference: th.reference,
                    bias_order: th.bias_order,
                    scale_order: th.scale_order,
                }
            });
        }
        let inner = match (&prior_mean, &prior_cov) {
            (Some(m), Some(c)) => CoreFilter::new(
                cfg,
                Prior::Gaussian {
                    mean: m.as_array(),
                    cov: c.as_array(),
                },
            ),
            (None, None) => CoreFilter::new(cfg, Prior::Diffuse),
            _ => {
                return Err(PyValueError::new_err(
                    "give both prior_mean and prior_cov, or neither (diffuse prior)",
                ))
            }
        }
        .map_err(value_error)?;
        Ok(PyKalmanFilter { inner })
    }

    /// Fold in the rows of z_in (K, 3) and z_out (K, N), with temperature (K,)
    /// for a filter with temperature regressors.
    #[pyo3(signature = (z_in, z_out, temperature=None))]
    fn update(
        &mut self,
        py: Python<'_>,
        z_in: PyReadonlyArray2<'_, f64>,
        z_out: PyReadonlyArray2<'_, f64>,
        temperature: Option<PyReadonlyArray1<'_, f64>>,
    ) -> PyResult<()> {
        let (zi, zo) = (z_in.as_array(), z_out.as_array());
        let temp = temperature.as_ref().map(|t| t.as_array());
        let inner = &mut self.inner;
        py.detach(|| match temp {
            Some(t) => inner.update_with_temperature(zi, zo, t),
            None => inner.update(zi, zo),
        })
        .map_err(value_error)
    }

    /// (theta (N p,), covariance (N p, N p)).
    fn estimate<'py>(&self, py: Python<'py>) -> PyResult<Pair<'py>> {
        let e = self.inner.estimate().map_err(value_error)?;
        Ok((e.theta.into_pyarray(py), e.cov.into_pyarray(py)))
    }

    /// Indices of theta not determined by the data so far.
    fn undetermined(&self) -> Vec<usize> {
        self.inner.undetermined()
    }

    /// Information matrix P^-1 (N p, N p).
    fn information<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.inner.information().into_pyarray(py)
    }

    /// Counters of the run so far.
    fn stats(&self) -> PyKalmanStats {
        let s = self.inner.stats();
        PyKalmanStats {
            samples: s.samples,
            used: s.used,
            rejected: s.rejected,
            nan_skipped: s.nan_skipped,
            nis_sum: s.nis_sum,
            nis_count: s.nis_count,
        }
    }

    /// The layout in use: 'shared', 'independent' or 'joint'.
    fn mode(&self) -> &'static str {
        mode_name(self.inner.mode())
    }

    /// The decimated history of the estimate and its std.
    fn history(&self, py: Python<'_>) -> PyResult<PyKalmanHistory> {
        let h = self.inner.history();
        let total = self.inner.config().n_sensors * self.inner.config().states_per_sensor();
        let rows = h.index.len();
        let est = ndarray::Array2::from_shape_vec((rows, total), h.estimate.clone())
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let std = ndarray::Array2::from_shape_vec((rows, total), h.std.clone())
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(PyKalmanHistory {
            index: h.index.clone().into_pyarray(py).unbind(),
            estimate: est.into_pyarray(py).unbind(),
            std: std.into_pyarray(py).unbind(),
        })
    }

    /// Indices (uint64) of the rejected samples, at most max_reported of them.
    fn rejected<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u64>> {
        self.inner.rejected_index().to_vec().into_pyarray(py)
    }

    /// Everything that evolves during the run, as a dict of numbers and arrays.
    fn snapshot<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = self.inner.snapshot();
        let d = PyDict::new(py);
        d.set_item("mode", s.mode.code())?;
        d.set_item("r", s.r.into_pyarray(py))?;
        d.set_item("y", s.y.into_pyarray(py))?;
        d.set_item("samples", s.stats.samples)?;
        d.set_item("used", s.stats.used)?;
        d.set_item("rejected", s.stats.rejected)?;
        d.set_item("nan_skipped", s.stats.nan_skipped)?;
        d.set_item("nis_sum", s.stats.nis_sum)?;
        d.set_item("nis_count", s.stats.nis_count)?;
        d.set_item("determined", s.determined)?;
        d.set_item("history_stride", s.history.stride)?;
        d.set_item("history_index", s.history.index.into_pyarray(py))?;
        d.set_item("history_estimate", s.history.estimate.into_pyarray(py))?;
        d.set_item("history_std", s.history.std.into_pyarray(py))?;
        d.set_item("rejected_index", s.rejected_index.into_pyarray(py))?;
        Ok(d)
    }

    /// Replace the evolving state by a saved one (same configuration).
    fn load_snapshot(&mut self, snap: &Bound<'_, PyDict>) -> PyResult<()> {
        let code: u8 = item(snap, "mode")?.extract()?;
        let s = Snapshot {
            mode: Mode::from_code(code).map_err(value_error)?,
            r: f64_vec(snap, "r")?,
            y: f64_vec(snap, "y")?,
            stats: Stats {
                samples: item(snap, "samples")?.extract()?,
                used: item(snap, "used")?.extract()?,
                rejected: item(snap, "rejected")?.extract()?,
                nan_skipped: item(snap, "nan_skipped")?.extract()?,
                nis_sum: item(snap, "nis_sum")?.extract()?,
                nis_count: item(snap, "nis_count")?.extract()?,
            },
            determined: item(snap, "determined")?.extract()?,
            history: History {
                stride: item(snap, "history_stride")?.extract()?,
                index: u64_vec(snap, "history_index")?,
                estimate: f64_vec(snap, "history_estimate")?,
                std: f64_vec(snap, "history_std")?,
            },
            rejected_index: u64_vec(snap, "rejected_index")?,
        };
        self.inner = CoreFilter::restore(self.inner.config().clone(), s).map_err(value_error)?;
        Ok(())
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyKalmanFilter>()?;
    m.add_class::<PyKalmanOptions>()?;
    m.add_class::<PyKalmanThermal>()?;
    m.add_class::<PyKalmanStats>()?;
    m.add_class::<PyKalmanHistory>()?;
    Ok(())
}
