//! The filter's configuration, prior, counters and saved state: the plain data
//! that goes in and out of [`super::KalmanFilter`].

use ndarray::{Array1, Array2, ArrayView1, ArrayView2};

use crate::CoreError;

/// Which sensor-level terms are estimated on top of `[M | b]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Terms {
    /// Scale-factor sign asymmetry `a` (regressor `|u|/2`).
    pub asymmetry: bool,
    /// Second-order nonlinearity `k2` (regressor `u^2`).
    pub k2: bool,
    /// Third-order nonlinearity `k3` (regressor `u^3`).
    pub k3: bool,
}

impl Terms {
    /// Number of sensor-level terms per sensor.
    pub fn count(&self) -> usize {
        usize::from(self.asymmetry) + usize::from(self.k2) + usize::from(self.k3)
    }
}

/// Temperature regressors: the rows of `z_out = M(T) z_in + b(T)` with
/// `b(T) = sum_{c=0..p} b_c (T - T_0)^c` and `M(T) = sum_{a=0..q} M_a (T - T_0)^a`.
/// Sensor `i`'s states are then `[b_0, .., b_p, M_0[i, :], .., M_q[i, :]]`
/// (no sensor-level terms), its row `[x^0, .., x^p, x^0 z_in, .., x^q z_in]`
/// with `x = T - T_0`, the same for every sensor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThermalRows {
    /// T_0, the temperature the polynomials expand about.
    pub reference: f64,
    /// p, the degree of the bias polynomial.
    pub bias_order: usize,
    /// q, the degree of the matrix polynomial.
    pub scale_order: usize,
}

impl ThermalRows {
    /// States per sensor, `(p + 1) + 3 (q + 1)`.
    pub fn states(&self) -> usize {
        self.bias_order + 1 + 3 * (self.scale_order + 1)
    }

    /// Fill the regressor row `h` for input `z` at temperature `t`.
    #[inline]
    pub(super) fn fill(&self, h: &mut [f64], z: &[f64; 3], t: f64) {
        let x = t - self.reference;
        let mut pw = 1.0;
        for hc in h.iter_mut().take(self.bias_order + 1) {
            *hc = pw;
            pw *= x;
        }
        let mut pw = 1.0;
        for chunk in h[self.bias_order + 1..].chunks_exact_mut(3) {
            chunk[0] = pw * z[0];
            chunk[1] = pw * z[1];
            chunk[2] = pw * z[2];
            pw *= x;
        }
    }
}

/// How the state is laid out (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// One square root shared by all sensors (same row, proportional noise).
    Shared,
    /// One block of `p` states per sensor.
    Independent,
    /// One block of `N p` states.
    Joint,
}

impl Mode {
    /// Stable integer code (used by saved states).
    pub fn code(self) -> u8 {
        match self {
            Mode::Shared => 0,
            Mode::Independent => 1,
            Mode::Joint => 2,
        }
    }

    /// Inverse of [`Mode::code`].
    pub fn from_code(c: u8) -> Result<Mode, CoreError> {
        match c {
            0 => Ok(Mode::Shared),
            1 => Ok(Mode::Independent),
            2 => Ok(Mode::Joint),
            _ => Err(CoreError::Parameter(format!(
                "state mode must be 0, 1 or 2; got {c}"
            ))),
        }
    }
}

/// Options of the filter that do not change over a run.
#[derive(Debug, Clone, PartialEq)]
pub struct KalmanConfig {
    /// Number of sensors N (outputs per sample).
    pub n_sensors: usize,
    /// Sensor-level terms to estimate.
    pub terms: Terms,
    /// Unit input axis of every sensor, (N) x 3, used for the sensor-level
    /// regressors (`u = a_i . z_in`); may be empty when no term is asked.
    pub axes: Vec<[f64; 3]>,
    /// Measurement-noise std of every sensor (N, output units, > 0).
    pub sigma: Vec<f64>,
    /// Random-walk std per step of every parameter (N p, >= 0), sensor by sensor.
    pub process_std: Vec<f64>,
    /// Reject a sample when its normalised innovation squared (summed over the
    /// sensors, chi-square with N dof under the model) exceeds this.
    pub gate_threshold: Option<f64>,
    /// Skip (and count) samples with a non-finite value; otherwise refuse them.
    pub skip_nan: bool,
    /// Keep at most this many history records (0: no history).
    pub history_len: usize,
    /// Initial spacing of the history records in samples (>= 1); it doubles when
    /// the history is full, so memory stays bounded.
    pub history_stride: u64,
    /// Keep the indices of at most this many rejected samples (all are counted).
    pub max_reported: usize,
    /// Force a layout (tests compare them); `None` picks the fastest exact one.
    pub force_mode: Option<Mode>,
    /// Temperature regressors instead of `[z_in, 1]` (then every sample needs
    /// its temperature, see [`super::KalmanFilter::update_with_temperature`]).
    pub thermal: Option<ThermalRows>,
}

impl KalmanConfig {
    /// A configuration with the defaults: no sensor-level terms, no process
    /// noise, no gating, NaN rows skipped, no history.
    pub fn new(sigma: Vec<f64>) -> Self {
        let n = sigma.len();
        KalmanConfig {
            n_sensors: n,
            terms: Terms::default(),
            axes: Vec::new(),
            sigma,
            process_std: vec![0.0; 4 * n],
            gate_threshold: None,
            skip_nan: true,
            history_len: 0,
            history_stride: 1,
            max_reported: 10_000,
            force_mode: None,
            thermal: None,
        }
    }

    /// States per sensor, `4 + terms` (or those of [`ThermalRows::states`]).
    pub fn states_per_sensor(&self) -> usize {
        match self.thermal {
            Some(th) => th.states(),
            None => 4 + self.terms.count(),
        }
    }

    pub(super) fn validate(&self) -> Result<(), CoreError> {
        let n = self.n_sensors;
        let p = self.states_per_sensor();
        if n == 0 {
            return Err(CoreError::Shape(
                "the filter needs at least one sensor (N >= 1)".to_string(),
            ));
        }
        if self.sigma.len() != n {
            return Err(CoreError::Shape(format!(
                "sigma must have one value per sensor ({n}); got {}",
                self.sigma.len()
            )));
        }
        if let Some(s) = self.sigma.iter().find(|s| !(s.is_finite() && **s > 0.0)) {
            return Err(CoreError::Parameter(format!(
                "sigma must be finite and > 0 for every sensor; got {s}"
            )));
        }
        if self.process_std.len() != n * p {
            return Err(CoreError::Shape(format!(
                "process_std must have one value per parameter ({n} sensors x {p}); got {}",
                self.process_std.len()
            )));
        }
        if let Some(q) = self
            .process_std
            .iter()
            .find(|q| !(q.is_finite() && **q >= 0.0))
        {
            return Err(CoreError::Parameter(format!(
                "process_std must be finite and >= 0 (std of the random walk per step); got {q}"
            )));
        }
        if self.terms.count() > 0 {
            if self.axes.len() != n {
                return Err(CoreError::Shape(format!(
                    "sensor-level terms need one input axis per sensor ({n}); got {}",
                    self.axes.len()
                )));
            }
            if self.axes.iter().flatten().any(|v| !v.is_finite()) {
                return Err(CoreError::Parameter(
                    "sensor axes must be finite".to_string(),
                ));
            }
        }
        if let Some(th) = self.thermal {
            if self.terms.count() > 0 {
                return Err(CoreError::Parameter(
                    "sensor-level terms cannot be combined with temperature regressors; \
                     fit them at one temperature"
                        .to_string(),
                ));
            }
            if !th.reference.is_finite() {
                return Err(CoreError::Parameter(format!(
                    "the reference temperature must be finite; got {}",
                    th.reference
                )));
            }
        }
        if let Some(t) = self.gate_threshold {
            if t.is_nan() || t <= 0.0 {
                return Err(CoreError::Parameter(format!(
                    "the gate threshold must be > 0 (a chi-square quantile); got {t}"
                )));
            }
        }
        if self.history_stride == 0 {
            return Err(CoreError::Parameter(
                "history_stride must be >= 1".to_string(),
            ));
        }
        Ok(())
    }
}

/// Knowledge of theta before the first sample.
#[derive(Debug, Clone, Copy)]
pub enum Prior<'a> {
    /// No knowledge (zero information): the least-squares solution.
    Diffuse,
    /// Gaussian prior, mean (N p,) and covariance (N p, N p), symmetric positive definite.
    Gaussian {
        /// Prior mean of theta.
        mean: ArrayView1<'a, f64>,
        /// Prior covariance of theta.
        cov: ArrayView2<'a, f64>,
    },
}

/// Counts kept over the whole run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Stats {
    /// Rows seen (including skipped and rejected ones).
    pub samples: u64,
    /// Rows folded into the estimate.
    pub used: u64,
    /// Rows rejected by the innovation gate.
    pub rejected: u64,
    /// Rows skipped because a value was not finite.
    pub nan_skipped: u64,
    /// Sum of the normalised innovations squared of the used rows, counted once
    /// every parameter was determined (chi-square with N dof each under the model).
    pub nis_sum: f64,
    /// Number of rows in `nis_sum`.
    pub nis_count: u64,
}

/// Decimated record of the estimate and its std.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct History {
    /// Current spacing of the records, in samples.
    pub stride: u64,
    /// Sample index (0-based over the run) after which each record was taken.
    pub index: Vec<u64>,
    /// Estimates, row-major (records, N p); NaN while a parameter is undetermined.
    pub estimate: Vec<f64>,
    /// Standard deviations, row-major (records, N p); inf while undetermined.
    pub std: Vec<f64>,
}

/// Everything that evolves during a run: with the configuration it restores the
/// filter exactly (stop and resume).
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    /// Layout of the blocks.
    pub mode: Mode,
    /// Square roots `R` of the blocks, each row-major, concatenated.
    pub r: Vec<f64>,
    /// Right-hand sides `y` of the blocks, each row-major (states, columns), concatenated.
    pub y: Vec<f64>,
    /// Counters.
    pub stats: Stats,
    /// Whether every pivot has been positive (all parameters determined).
    pub determined: bool,
    /// Decimated history.
    pub history: History,
    /// Indices of the rejected samples (at most `max_reported`).
    pub rejected_index: Vec<u64>,
}

/// The estimate of theta and its covariance.
#[derive(Debug, Clone)]
pub struct Estimate {
    /// theta, (N p,), sensor by sensor.
    pub theta: Array1<f64>,
    /// Covariance of theta, (N p, N p).
    pub cov: Array2<f64>,
}
