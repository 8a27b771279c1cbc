//! Recursive calibration: a Kalman filter over the calibration parameters.
//!
//! For sensor `i` of a cluster the parameters are
//! `theta_i = [m_i1, m_i2, m_i3, b_i, (asymmetry_i), (k2_i), (k3_i)]` (the
//! sensor-level terms only when asked), and each sample is one measurement per
//! sensor,
//!
//! ```text
//! z_out,k,i = h_i(z_in,k)^T theta_i + v_k,i,     v ~ N(0, sigma_i^2)
//! h_i(z) = [z_x, z_y, z_z, 1, |u|/2, u^2, u^3],  u = a_i . z (sensor i's own input)
//! theta_k = theta_{k-1} + w_k,                   w ~ N(0, diag(q^2))  (random walk)
//! ```
//!
//! (the asymmetry regressor is `|u|/2` because the sensor model's gain is
//! `1 + s +- a/2`, so `g(u) u = (1 + s) u + (a/2)|u|`).
//!
//! # Form
//!
//! The filter is kept in square-root information form (SRIF): `R theta = y` with
//! `R` upper triangular and `R^T R = P^-1`. A measurement is one Givens sweep that
//! folds the row `[h^T/sigma | z/sigma]` into `[R | y]`; that is a QR update of the
//! least-squares problem itself, so with no process noise and a diffuse prior
//! (`R = 0`) the filter *is* the QR least-squares solution, and a parameter that
//! the data has not yet determined simply keeps a zero pivot. The covariance is
//! positive definite by construction as long as the pivots are positive and
//! finite; every step checks this and the filter refuses to go on (an error, not
//! garbage) when it fails. The Givens sweep also yields the normalised innovation
//! `nu / sqrt(h^T P h + sigma^2)`, whose square summed over the sensors is the
//! chi-square statistic used to gate outliers. The random-walk time update is an
//! orthogonal triangularisation of `[[Q^-1/2, 0, 0], [-R, R, y]]`.
//!
//! # Structure
//!
//! Independent sensors with block-diagonal prior give independent blocks
//! ([`Mode::Independent`]: N filters of `p` states). When, moreover, every sensor
//! has the same regressor row (no sensor-level terms) and its prior covariance and
//! process noise are the same multiple of its measurement variance, all blocks
//! share one `R` ([`Mode::Shared`]): one Givens sweep per sample for the whole
//! cluster, the N right-hand sides riding along. A prior that correlates sensors
//! needs the full state ([`Mode::Joint`]), with N sequential scalar updates per
//! sample (exact, because the measurement noise is independent between sensors).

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
    pub measurement_std: Vec<f64>,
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
}

impl KalmanConfig {
    /// A configuration with the defaults: no sensor-level terms, no process
    /// noise, no gating, NaN rows skipped, no history.
    pub fn new(measurement_std: Vec<f64>) -> Self {
        let n = measurement_std.len();
        KalmanConfig {
            n_sensors: n,
            terms: Terms::default(),
            axes: Vec::new(),
            measurement_std,
            process_std: vec![0.0; 4 * n],
            gate_threshold: None,
            skip_nan: true,
            history_len: 0,
            history_stride: 1,
            max_reported: 10_000,
            force_mode: None,
        }
    }

    /// States per sensor, `4 + terms`.
    pub fn states_per_sensor(&self) -> usize {
        4 + self.terms.count()
    }

    fn validate(&self) -> Result<(), CoreError> {
        let n = self.n_sensors;
        let p = self.states_per_sensor();
        if n == 0 {
            return Err(CoreError::Shape(
                "the filter needs at least one sensor (N >= 1)".to_string(),
            ));
        }
        if self.measurement_std.len() != n {
            return Err(CoreError::Shape(format!(
                "measurement_std must have one value per sensor ({n}); got {}",
                self.measurement_std.len()
            )));
        }
        if let Some(s) = self
            .measurement_std
            .iter()
            .find(|s| !(s.is_finite() && **s > 0.0))
        {
            return Err(CoreError::Parameter(format!(
                "measurement_std must be finite and > 0 for every sensor; got {s}"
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

/// One Gaussian in square-root information form, `R x = y`, `R` (n, n) upper
/// triangular, `y` (n, m): `m` right-hand sides sharing the same `R`.
#[derive(Debug, Clone)]
struct Srif {
    n: usize,
    m: usize,
    r: Vec<f64>,
    y: Vec<f64>,
}

impl Srif {
    fn diffuse(n: usize, m: usize) -> Srif {
        Srif {
            n,
            m,
            r: vec![0.0; n * n],
            y: vec![0.0; n * m],
        }
    }

    /// From a prior covariance `cov` (n, n) and the means of the `m` columns
    /// (`mean[l]`, each n long): `R = S^-1` with `S` the upper-triangular factor
    /// `cov = S S^T`, and `y = R mean`.
    fn from_prior(cov: &Array2<f64>, means: &[Vec<f64>], what: &str) -> Result<Srif, CoreError> {
        let n = cov.nrows();
        // Upper-triangular factor by a Cholesky of the order-reversed matrix.
        let rev = nalgebra::DMatrix::from_fn(n, n, |i, j| cov[[n - 1 - i, n - 1 - j]]);
        let chol = rev.cholesky().ok_or_else(|| {
            CoreError::Parameter(format!(
                "{what} is not positive definite (its Cholesky factorisation fails): \
                 give a symmetric positive-definite covariance, or no prior (diffuse)"
            ))
        })?;
        let l = chol.l();
        let s = nalgebra::DMatrix::from_fn(n, n, |i, j| l[(n - 1 - i, n - 1 - j)]);
        let ident = nalgebra::DMatrix::<f64>::identity(n, n);
        let rinv = s.solve_upper_triangular(&ident).ok_or_else(|| {
            CoreError::Parameter(format!(
                "{what} is singular: give a positive-definite covariance"
            ))
        })?;
        if rinv.iter().any(|v| !v.is_finite()) {
            return Err(CoreError::Parameter(format!(
                "{what} is too close to singular to be inverted"
            )));
        }
        let m = means.len();
        let mut out = Srif::diffuse(n, m);
        for i in 0..n {
            for j in i..n {
                out.r[i * n + j] = rinv[(i, j)];
            }
            for (c, mean) in means.iter().enumerate() {
                out.y[i * m + c] = (i..n).map(|j| rinv[(i, j)] * mean[j]).sum();
            }
        }
        Ok(out)
    }

    /// Fold the row `[a | b]` in (Givens sweep). On return `b` holds the
    /// residuals (normalised innovations in the units of the row) and `a` is zero.
    #[inline]
    fn measure(&mut self, a: &mut [f64], b: &mut [f64]) {
        let (n, m) = (self.n, self.m);
        for j in 0..n {
            let x = a[j];
            if x == 0.0 {
                continue;
            }
            let p = self.r[j * n + j];
            let rho = (p * p + x * x).sqrt();
            let inv = 1.0 / rho;
            let (c, s) = (p * inv, x * inv);
            self.r[j * n + j] = rho;
            let row = &mut self.r[j * n + j + 1..j * n + n];
            for (rk, ak) in row.iter_mut().zip(&mut a[j + 1..n]) {
                let (u, v) = (*rk, *ak);
                *rk = c * u + s * v;
                *ak = c * v - s * u;
            }
            let yrow = &mut self.y[j * m..j * m + m];
            for (yl, bl) in yrow.iter_mut().zip(b.iter_mut()) {
                let (u, v) = (*yl, *bl);
                *yl = c * u + s * v;
                *bl = c * v - s * u;
            }
        }
    }

    /// Random-walk time update `x <- x + w`, `w_j ~ N(0, 1/inv_std_j^2)` on the
    /// states `idx`, one state at a time (the variances add, so the order does
    /// not matter). For state `j` the stacked system is
    /// `[[inv_std, 0 | 0], [-R[:, j], R | y]]`; rotating the top row against
    /// rows `j, j-1, ..., 0` of `R` (bottom up) zeroes the `w` column while `R`
    /// stays upper triangular (row `i` only mixes with rows below it). The top
    /// row, the only one left holding `w`, is then dropped.
    fn time_update(&mut self, idx: &[usize], inv_std: &[f64], top: &mut Vec<f64>) {
        let (n, m) = (self.n, self.m);
        for (&j, &s0) in idx.iter().zip(inv_std) {
            // top = [x part (n) | rhs (m)]; its w entry is `tw`.
            top.clear();
            top.resize(n + m, 0.0);
            let mut tw = s0;
            for i in (0..=j).rev() {
                let a = -self.r[i * n + j];
                if a == 0.0 {
                    continue;
                }
                let rho = (tw * tw + a * a).sqrt();
                let inv = 1.0 / rho;
                let (c, s) = (tw * inv, a * inv);
                tw = rho;
                let (tx, ty) = top.split_at_mut(n);
                for (t, l) in tx[i..].iter_mut().zip(&mut self.r[i * n + i..i * n + n]) {
                    let (u, v) = (*t, *l);
                    *t = c * u + s * v;
                    *l = c * v - s * u;
                }
                for (t, l) in ty.iter_mut().zip(&mut self.y[i * m..i * m + m]) {
                    let (u, v) = (*t, *l);
                    *t = c * u + s * v;
                    *l = c * v - s * u;
                }
            }
        }
    }

    fn pivots_positive(&self) -> bool {
        (0..self.n).all(|j| self.r[j * self.n + j] > 0.0)
    }

    /// The first pivot or right-hand side that is not finite, or a pivot that is
    /// no longer positive once `determined`.
    fn health(&self, determined: bool) -> Option<String> {
        let n = self.n;
        for j in 0..n {
            let d = self.r[j * n + j];
            if !d.is_finite() || (determined && d <= 0.0) {
                return Some(format!("pivot {j} of the information square root is {d}"));
            }
        }
        if self.r.iter().chain(&self.y).any(|v| !v.is_finite()) {
            return Some("the information square root holds a non-finite value".to_string());
        }
        None
    }

    /// States whose pivot is negligible against its column (not determined by
    /// the data so far: zero information, or a combination of earlier states).
    fn weak_pivots(&self) -> Vec<usize> {
        let n = self.n;
        (0..n)
            .filter(|&j| {
                let col: f64 = (0..=j)
                    .map(|i| self.r[i * n + j].powi(2))
                    .sum::<f64>()
                    .sqrt();
                let d = self.r[j * n + j];
                d.is_nan() || d <= 1e-10 * col
            })
            .collect()
    }

    /// `R^-1` (upper triangular, row-major), or None when a pivot is zero.
    fn r_inverse(&self) -> Option<Vec<f64>> {
        let n = self.n;
        if !self.pivots_positive() {
            return None;
        }
        let mut inv = vec![0.0; n * n];
        // Column by column: solve R x = e_c by back substitution.
        for c in 0..n {
            for i in (0..=c).rev() {
                let mut s = if i == c { 1.0 } else { 0.0 };
                for k in i + 1..=c {
                    s -= self.r[i * n + k] * inv[k * n + c];
                }
                inv[i * n + c] = s / self.r[i * n + i];
            }
        }
        Some(inv)
    }

    /// `x = R^-1 y` (n, m) row-major and `R^-1`, or None when a pivot is zero.
    fn solve(&self) -> Option<(Vec<f64>, Vec<f64>)> {
        let (n, m) = (self.n, self.m);
        let inv = self.r_inverse()?;
        let mut x = vec![0.0; n * m];
        for i in 0..n {
            for l in 0..m {
                x[i * m + l] = (i..n).map(|k| inv[i * n + k] * self.y[k * m + l]).sum();
            }
        }
        Some((x, inv))
    }
}

#[derive(Debug, Clone)]
struct Block {
    srif: Srif,
    /// States with process noise (indices into the block).
    proc_idx: Vec<usize>,
    /// Their inverse std, in the units of the block's rows.
    proc_inv: Vec<f64>,
}

/// The recursive calibration filter (see the module documentation).
#[derive(Debug, Clone)]
pub struct KalmanFilter {
    cfg: KalmanConfig,
    p: usize,
    mode: Mode,
    blocks: Vec<Block>,
    stats: Stats,
    determined: bool,
    diverged: Option<String>,
    history: History,
    rejected_index: Vec<u64>,
    h: Vec<f64>,
    a: Vec<f64>,
    b: Vec<f64>,
    work: Vec<f64>,
    backup: Vec<Srif>,
}

const REL_TOL: f64 = 1e-12;

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= REL_TOL * a.abs().max(b.abs())
}

impl KalmanFilter {
    /// A filter with the given options and prior.
    pub fn new(cfg: KalmanConfig, prior: Prior<'_>) -> Result<KalmanFilter, CoreError> {
        cfg.validate()?;
        let n = cfg.n_sensors;
        let p = cfg.states_per_sensor();
        let total = n * p;
        let (mean, cov) = match prior {
            Prior::Diffuse => (None, None),
            Prior::Gaussian { mean, cov } => {
                if mean.len() != total {
                    return Err(CoreError::Shape(format!(
                        "the prior mean must be ({total},) ({n} sensors x {p} parameters); got ({},)",
                        mean.len()
                    )));
                }
                if cov.dim() != (total, total) {
                    return Err(CoreError::Shape(format!(
                        "the prior covariance must be ({total}, {total}); got {:?}",
                        cov.dim()
                    )));
                }
                if mean.iter().chain(cov.iter()).any(|v| !v.is_finite()) {
                    return Err(CoreError::Parameter(
                        "the prior mean and covariance must be finite".to_string(),
                    ));
                }
                for i in 0..total {
                    for j in 0..i {
                        let (u, v) = (cov[[i, j]], cov[[j, i]]);
                        if (u - v).abs()
                            > 1e-12 * (cov[[i, i]] * cov[[j, j]]).sqrt().max(f64::MIN_POSITIVE)
                        {
                            return Err(CoreError::Parameter(format!(
                                "the prior covariance is not symmetric: [{i}, {j}] = {u} but [{j}, {i}] = {v}"
                            )));
                        }
                    }
                }
                (Some(mean), Some(cov))
            }
        };
        let block_diagonal = cov.is_none_or(|c| {
            (0..total).all(|i| (0..total).all(|j| i / p == j / p || c[[i, j]] == 0.0))
        });
        let sig = &cfg.measurement_std;
        let qs = &cfg.process_std;
        let shareable = cfg.terms.count() == 0
            && block_diagonal
            && (1..n).all(|l| {
                (0..p).all(|j| close(qs[l * p + j] / sig[l], qs[j] / sig[0]))
                    && cov.is_none_or(|c| {
                        (0..p).all(|i| {
                            (0..p).all(|j| {
                                close(
                                    c[[l * p + i, l * p + j]] / (sig[l] * sig[l]),
                                    c[[i, j]] / (sig[0] * sig[0]),
                                )
                            })
                        })
                    })
            });
        let mode = match cfg.force_mode {
            Some(Mode::Shared) if !shareable => {
                return Err(CoreError::Parameter(
                    "the shared layout needs a common regressor row and noise proportional \
                     to the measurement variance in every sensor"
                        .to_string(),
                ))
            }
            Some(Mode::Independent) if !block_diagonal => {
                return Err(CoreError::Parameter(
                    "the independent layout needs a prior without cross-sensor covariance"
                        .to_string(),
                ))
            }
            Some(m) => m,
            None if shareable => Mode::Shared,
            None if block_diagonal => Mode::Independent,
            None => Mode::Joint,
        };
        let mut filter = KalmanFilter::layout(cfg, mode);
        if let (Some(mean), Some(cov)) = (mean, cov) {
            let sub = |l: usize, scale: f64| {
                Array2::from_shape_fn((p, p), |(i, j)| cov[[l * p + i, l * p + j]] * scale)
            };
            let mean_of = |l: usize| (0..p).map(|j| mean[l * p + j]).collect::<Vec<_>>();
            match mode {
                Mode::Shared => {
                    let s0 = filter.cfg.measurement_std[0];
                    let means: Vec<Vec<f64>> = (0..n).map(mean_of).collect();
                    filter.blocks[0].srif =
                        Srif::from_prior(&sub(0, 1.0 / (s0 * s0)), &means, "the prior covariance")?;
                }
                Mode::Independent => {
                    for l in 0..n {
                        filter.blocks[l].srif = Srif::from_prior(
                            &sub(l, 1.0),
                            &[mean_of(l)],
                            &format!("the prior covariance of sensor {}", l + 1),
                        )?;
                    }
                }
                Mode::Joint => {
                    filter.blocks[0].srif = Srif::from_prior(
                        &cov.to_owned(),
                        &[mean.to_vec()],
                        "the prior covariance",
                    )?;
                }
            }
            filter.determined = true;
        }
        Ok(filter)
    }

    /// Blocks of the given layout, all diffuse.
    fn layout(cfg: KalmanConfig, mode: Mode) -> KalmanFilter {
        let n = cfg.n_sensors;
        let p = cfg.states_per_sensor();
        let sig = &cfg.measurement_std;
        let qs = &cfg.process_std;
        let noisy = |range: std::ops::Range<usize>, scale: f64| -> (Vec<usize>, Vec<f64>) {
            let start = range.start;
            range
                .filter(|&j| qs[j] > 0.0)
                .map(|j| (j - start, scale / qs[j]))
                .unzip()
        };
        let blocks: Vec<Block> = match mode {
            Mode::Shared => {
                let (proc_idx, proc_inv) = noisy(0..p, sig[0]);
                vec![Block {
                    srif: Srif::diffuse(p, n),
                    proc_idx,
                    proc_inv,
                }]
            }
            Mode::Independent => (0..n)
                .map(|l| {
                    let (proc_idx, proc_inv) = noisy(l * p..(l + 1) * p, 1.0);
                    Block {
                        srif: Srif::diffuse(p, 1),
                        proc_idx,
                        proc_inv,
                    }
                })
                .collect(),
            Mode::Joint => {
                let (proc_idx, proc_inv) = noisy(0..n * p, 1.0);
                vec![Block {
                    srif: Srif::diffuse(n * p, 1),
                    proc_idx,
                    proc_inv,
                }]
            }
        };
        let stride = cfg.history_stride;
        KalmanFilter {
            p,
            mode,
            blocks,
            stats: Stats::default(),
            determined: false,
            diverged: None,
            history: History {
                stride,
                ..History::default()
            },
            rejected_index: Vec::new(),
            h: vec![0.0; p],
            a: vec![0.0; n * p],
            b: vec![0.0; n],
            work: Vec::new(),
            backup: Vec::new(),
            cfg,
        }
    }

    /// The layout in use.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The configuration.
    pub fn config(&self) -> &KalmanConfig {
        &self.cfg
    }

    /// Counters of the run so far.
    pub fn stats(&self) -> Stats {
        self.stats
    }

    /// The decimated history so far.
    pub fn history(&self) -> &History {
        &self.history
    }

    /// Indices of the rejected samples (at most `max_reported` of them).
    pub fn rejected_index(&self) -> &[u64] {
        &self.rejected_index
    }

    /// Process the rows of `z_in` (K, 3) and `z_out` (K, N), in order.
    ///
    /// With `skip_nan = false` a chunk holding a non-finite value is refused
    /// before any row is used (the filter is unchanged). A filter whose square
    /// root stops being finite and positive stops with an error and refuses any
    /// further update.
    pub fn update(
        &mut self,
        z_in: ArrayView2<'_, f64>,
        z_out: ArrayView2<'_, f64>,
    ) -> Result<(), CoreError> {
        let n = self.cfg.n_sensors;
        if z_in.ncols() != 3 {
            return Err(CoreError::Shape(format!(
                "z_in must be (K, 3); got ({}, {})",
                z_in.nrows(),
                z_in.ncols()
            )));
        }
        if z_out.ncols() != n {
            return Err(CoreError::Shape(format!(
                "z_out must be (K, {n}) (one column per sensor); got ({}, {})",
                z_out.nrows(),
                z_out.ncols()
            )));
        }
        if z_out.nrows() != z_in.nrows() {
            return Err(CoreError::Shape(format!(
                "z_out must have as many rows as z_in ({}); got {}",
                z_in.nrows(),
                z_out.nrows()
            )));
        }
        if let Some(why) = &self.diverged {
            return Err(CoreError::Parameter(format!(
                "the filter has diverged earlier ({why}); start a new one"
            )));
        }
        let finite = |k: usize| {
            z_in.row(k).iter().all(|v| v.is_finite()) && z_out.row(k).iter().all(|v| v.is_finite())
        };
        if !self.cfg.skip_nan {
            if let Some(k) = (0..z_in.nrows()).find(|&k| !finite(k)) {
                return Err(CoreError::Parameter(format!(
                    "row {} (sample {} of the run) holds a NaN or inf value; \
                     remove it or skip such rows (nan_policy='skip')",
                    k,
                    self.stats.samples + k as u64
                )));
            }
        }
        let any_process = self.blocks.iter().any(|b| !b.proc_idx.is_empty());
        for k in 0..z_in.nrows() {
            let index = self.stats.samples;
            if index > 0 && any_process {
                for blk in &mut self.blocks {
                    blk.srif
                        .time_update(&blk.proc_idx, &blk.proc_inv, &mut self.work);
                }
                self.check(index, "time update")?;
            }
            self.stats.samples += 1;
            if !finite(k) {
                self.stats.nan_skipped += 1;
            } else {
                let zi = [z_in[[k, 0]], z_in[[k, 1]], z_in[[k, 2]]];
                self.measure(index, &zi, z_out.row(k))?;
            }
            if self.cfg.history_len > 0 && (index + 1) % self.history.stride == 0 {
                self.record(index);
            }
        }
        Ok(())
    }

    fn check(&mut self, index: u64, what: &str) -> Result<(), CoreError> {
        for blk in &self.blocks {
            if let Some(why) = blk.srif.health(self.determined) {
                let msg = format!(
                    "the filter lost positive definiteness at sample {index} ({what}): {why}; \
                     check the noise std, the prior and the scaling of the data"
                );
                self.diverged = Some(msg.clone());
                return Err(CoreError::Parameter(msg));
            }
        }
        Ok(())
    }

    fn fill_row(h: &mut [f64], terms: Terms, axis: Option<&[f64; 3]>, z: &[f64; 3]) {
        h[..3].copy_from_slice(z);
        h[3] = 1.0;
        if let Some(a) = axis {
            let u = a[0] * z[0] + a[1] * z[1] + a[2] * z[2];
            let mut j = 4;
            if terms.asymmetry {
                h[j] = 0.5 * u.abs();
                j += 1;
            }
            if terms.k2 {
                h[j] = u * u;
                j += 1;
            }
            if terms.k3 {
                h[j] = u * u * u;
            }
        }
    }

    fn measure(
        &mut self,
        index: u64,
        z: &[f64; 3],
        out: ArrayView1<'_, f64>,
    ) -> Result<(), CoreError> {
        let n = self.cfg.n_sensors;
        let p = self.p;
        let terms = self.cfg.terms;
        let has_terms = terms.count() > 0;
        let gate = self.cfg.gate_threshold;
        if gate.is_some() {
            self.backup.clear();
            self.backup
                .extend(self.blocks.iter().map(|b| b.srif.clone()));
        }
        let sig = &self.cfg.measurement_std;
        let mut nis = 0.0;
        match self.mode {
            Mode::Shared => {
                Self::fill_row(&mut self.h, terms, None, z);
                let a = &mut self.a[..p];
                a.copy_from_slice(&self.h);
                for (bl, v) in self.b.iter_mut().zip(out.iter()) {
                    *bl = *v;
                }
                self.blocks[0].srif.measure(a, &mut self.b);
                for (bl, s) in self.b.iter().zip(sig) {
                    let e = bl / s;
                    nis += e * e;
                }
            }
            Mode::Independent => {
                for l in 0..n {
                    let axis = if has_terms {
                        Some(&self.cfg.axes[l])
                    } else {
                        None
                    };
                    Self::fill_row(&mut self.h, terms, axis, z);
                    let s = sig[l];
                    let a = &mut self.a[..p];
                    for (aj, hj) in a.iter_mut().zip(&self.h) {
                        *aj = hj / s;
                    }
                    let mut b = [out[l] / s];
                    self.blocks[l].srif.measure(a, &mut b);
                    nis += b[0] * b[0];
                }
            }
            Mode::Joint => {
                for l in 0..n {
                    let axis = if has_terms {
                        Some(&self.cfg.axes[l])
                    } else {
                        None
                    };
                    Self::fill_row(&mut self.h, terms, axis, z);
                    let s = sig[l];
                    self.a.iter_mut().for_each(|v| *v = 0.0);
                    for (aj, hj) in self.a[l * p..(l + 1) * p].iter_mut().zip(&self.h) {
                        *aj = hj / s;
                    }
                    let mut b = [out[l] / s];
                    self.blocks[0].srif.measure(&mut self.a, &mut b);
                    nis += b[0] * b[0];
                }
            }
        }
        if let Some(threshold) = gate {
            if nis.is_nan() || nis > threshold {
                for (blk, saved) in self.blocks.iter_mut().zip(self.backup.drain(..)) {
                    blk.srif = saved;
                }
                self.stats.rejected += 1;
                if self.rejected_index.len() < self.cfg.max_reported {
                    self.rejected_index.push(index);
                }
                return Ok(());
            }
        }
        self.stats.used += 1;
        if self.determined {
            self.stats.nis_sum += nis;
            self.stats.nis_count += 1;
        } else if self.blocks.iter().all(|b| b.srif.pivots_positive()) {
            self.determined = true;
        }
        self.check(index, "measurement update")
    }

    fn record(&mut self, index: u64) {
        if self.history.index.len() >= self.cfg.history_len {
            // Full: keep every other record and double the spacing; the kept
            // records are exactly those at multiples of the new stride.
            let total = self.cfg.n_sensors * self.p;
            let h = &mut self.history;
            let keep: Vec<usize> = (0..h.index.len()).filter(|i| i % 2 == 1).collect();
            h.index = keep.iter().map(|&i| h.index[i]).collect();
            h.estimate = keep
                .iter()
                .flat_map(|&i| h.estimate[i * total..(i + 1) * total].to_vec())
                .collect();
            h.std = keep
                .iter()
                .flat_map(|&i| h.std[i * total..(i + 1) * total].to_vec())
                .collect();
            h.stride *= 2;
            if (index + 1) % h.stride != 0 {
                return;
            }
        }
        let (theta, std) = self.theta_and_std();
        self.history.index.push(index);
        self.history.estimate.extend(theta);
        self.history.std.extend(std);
    }

    /// Estimate and std of every state; NaN / inf for the blocks not yet determined.
    fn theta_and_std(&self) -> (Vec<f64>, Vec<f64>) {
        let n = self.cfg.n_sensors;
        let p = self.p;
        let mut theta = vec![f64::NAN; n * p];
        let mut std = vec![f64::INFINITY; n * p];
        let row_norm = |inv: &[f64], k: usize, i: usize| -> f64 {
            (i..k).map(|c| inv[i * k + c].powi(2)).sum::<f64>().sqrt()
        };
        match self.mode {
            Mode::Shared => {
                if let Some((x, inv)) = self.blocks[0].srif.solve() {
                    for l in 0..n {
                        for j in 0..p {
                            theta[l * p + j] = x[j * n + l];
                            std[l * p + j] = self.cfg.measurement_std[l] * row_norm(&inv, p, j);
                        }
                    }
                }
            }
            Mode::Independent => {
                for (l, blk) in self.blocks.iter().enumerate() {
                    if let Some((x, inv)) = blk.srif.solve() {
                        for j in 0..p {
                            theta[l * p + j] = x[j];
                            std[l * p + j] = row_norm(&inv, p, j);
                        }
                    }
                }
            }
            Mode::Joint => {
                if let Some((x, inv)) = self.blocks[0].srif.solve() {
                    for j in 0..n * p {
                        theta[j] = x[j];
                        std[j] = row_norm(&inv, n * p, j);
                    }
                }
            }
        }
        (theta, std)
    }

    /// States (indices into theta) that the data so far does not determine.
    pub fn undetermined(&self) -> Vec<usize> {
        let n = self.cfg.n_sensors;
        let p = self.p;
        match self.mode {
            Mode::Shared => {
                let weak = self.blocks[0].srif.weak_pivots();
                (0..n)
                    .flat_map(|l| weak.iter().map(move |j| l * p + j))
                    .collect()
            }
            Mode::Independent => self
                .blocks
                .iter()
                .enumerate()
                .flat_map(|(l, b)| b.srif.weak_pivots().into_iter().map(move |j| l * p + j))
                .collect(),
            Mode::Joint => self.blocks[0].srif.weak_pivots(),
        }
    }

    /// The information matrix `P^-1` (N p, N p) accumulated so far (singular
    /// while some parameter is undetermined).
    pub fn information(&self) -> Array2<f64> {
        let n = self.cfg.n_sensors;
        let p = self.p;
        let total = n * p;
        let mut out = Array2::zeros((total, total));
        let rtr = |s: &Srif, i: usize, j: usize| -> f64 {
            (0..=i.min(j))
                .map(|k| s.r[k * s.n + i] * s.r[k * s.n + j])
                .sum()
        };
        match self.mode {
            Mode::Shared => {
                let s = &self.blocks[0].srif;
                for l in 0..n {
                    let w = 1.0 / self.cfg.measurement_std[l].powi(2);
                    for i in 0..p {
                        for j in 0..p {
                            out[[l * p + i, l * p + j]] = w * rtr(s, i, j);
                        }
                    }
                }
            }
            Mode::Independent => {
                for (l, blk) in self.blocks.iter().enumerate() {
                    for i in 0..p {
                        for j in 0..p {
                            out[[l * p + i, l * p + j]] = rtr(&blk.srif, i, j);
                        }
                    }
                }
            }
            Mode::Joint => {
                for i in 0..total {
                    for j in 0..total {
                        out[[i, j]] = rtr(&self.blocks[0].srif, i, j);
                    }
                }
            }
        }
        out
    }

    /// The current estimate and covariance. Refused (naming the states) while
    /// some parameter is not determined by the data.
    pub fn estimate(&self) -> Result<Estimate, CoreError> {
        let weak = self.undetermined();
        if !weak.is_empty() {
            return Err(CoreError::Parameter(format!(
                "the data so far does not determine parameters {weak:?} (indices into theta)"
            )));
        }
        let n = self.cfg.n_sensors;
        let p = self.p;
        let total = n * p;
        let mut theta = Array1::zeros(total);
        let mut cov = Array2::zeros((total, total));
        let fill = |theta: &mut Array1<f64>,
                    cov: &mut Array2<f64>,
                    off: usize,
                    k: usize,
                    x: &[f64],
                    col: usize,
                    m: usize,
                    inv: &[f64],
                    scale: f64| {
            for i in 0..k {
                theta[off + i] = x[i * m + col];
                for j in i..k {
                    let v: f64 =
                        (j..k).map(|c| inv[i * k + c] * inv[j * k + c]).sum::<f64>() * scale;
                    cov[[off + i, off + j]] = v;
                    cov[[off + j, off + i]] = v;
                }
            }
        };
        let fail =
            || CoreError::Parameter("a pivot of the information square root is zero".to_string());
        match self.mode {
            Mode::Shared => {
                let (x, inv) = self.blocks[0].srif.solve().ok_or_else(fail)?;
                for l in 0..n {
                    let s2 = self.cfg.measurement_std[l].powi(2);
                    fill(&mut theta, &mut cov, l * p, p, &x, l, n, &inv, s2);
                }
            }
            Mode::Independent => {
                for (l, blk) in self.blocks.iter().enumerate() {
                    let (x, inv) = blk.srif.solve().ok_or_else(fail)?;
                    fill(&mut theta, &mut cov, l * p, p, &x, 0, 1, &inv, 1.0);
                }
            }
            Mode::Joint => {
                let (x, inv) = self.blocks[0].srif.solve().ok_or_else(fail)?;
                fill(&mut theta, &mut cov, 0, total, &x, 0, 1, &inv, 1.0);
            }
        }
        Ok(Estimate { theta, cov })
    }

    /// Everything that evolves during the run (see [`KalmanFilter::restore`]).
    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            mode: self.mode,
            r: self
                .blocks
                .iter()
                .flat_map(|b| b.srif.r.iter().copied())
                .collect(),
            y: self
                .blocks
                .iter()
                .flat_map(|b| b.srif.y.iter().copied())
                .collect(),
            stats: self.stats,
            determined: self.determined,
            history: self.history.clone(),
            rejected_index: self.rejected_index.clone(),
        }
    }

    /// The filter that [`KalmanFilter::snapshot`] described, under the same
    /// configuration: continuing it gives the same result as never stopping.
    pub fn restore(cfg: KalmanConfig, snap: Snapshot) -> Result<KalmanFilter, CoreError> {
        cfg.validate()?;
        let mut f = KalmanFilter::layout(cfg, snap.mode);
        let rlen: usize = f.blocks.iter().map(|b| b.srif.r.len()).sum();
        let ylen: usize = f.blocks.iter().map(|b| b.srif.y.len()).sum();
        let total = f.cfg.n_sensors * f.p;
        let h = &snap.history;
        if snap.r.len() != rlen
            || snap.y.len() != ylen
            || h.estimate.len() != h.index.len() * total
            || h.std.len() != h.index.len() * total
            || h.stride == 0
        {
            return Err(CoreError::Shape(format!(
                "the saved state does not fit this configuration: expected {rlen} square-root \
                 and {ylen} right-hand-side values for {total} parameters; got {} and {}",
                snap.r.len(),
                snap.y.len()
            )));
        }
        if snap.r.iter().chain(&snap.y).any(|v| !v.is_finite()) {
            return Err(CoreError::Parameter(
                "the saved state holds non-finite values".to_string(),
            ));
        }
        let (mut ro, mut yo) = (0, 0);
        for blk in &mut f.blocks {
            let (rl, yl) = (blk.srif.r.len(), blk.srif.y.len());
            blk.srif.r.copy_from_slice(&snap.r[ro..ro + rl]);
            blk.srif.y.copy_from_slice(&snap.y[yo..yo + yl]);
            ro += rl;
            yo += yl;
        }
        f.stats = snap.stats;
        f.determined = snap.determined;
        f.history = snap.history;
        f.rejected_index = snap.rejected_index;
        Ok(f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array2;

    /// Deterministic pseudo-random numbers (xorshift + Box-Muller), so the tests
    /// need no extra crate.
    struct Rng(u64);
    impl Rng {
        fn uniform(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
        fn normal(&mut self) -> f64 {
            let u = self.uniform().max(1e-300);
            let v = self.uniform();
            (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
        }
    }

    const M: [[f64; 3]; 3] = [
        [1.01, 0.002, -0.003],
        [0.001, 0.995, 0.004],
        [-0.002, 0.003, 1.02],
    ];
    const B: [f64; 3] = [0.05, -0.02, 0.1];

    fn data(k: usize, sigma: &[f64], rng: &mut Rng) -> (Array2<f64>, Array2<f64>) {
        let zin = Array2::from_shape_fn((k, 3), |_| 9.81 * (rng.uniform() * 2.0 - 1.0));
        let mut zout = Array2::zeros((k, 3));
        for r in 0..k {
            for i in 0..3 {
                zout[[r, i]] = (0..3).map(|j| M[i][j] * zin[[r, j]]).sum::<f64>()
                    + B[i]
                    + sigma[i] * rng.normal();
            }
        }
        (zin, zout)
    }

    /// Covariance sigma^2 (Z^T Z)^-1 of every sensor (the Cramer-Rao bound).
    fn lstsq_cov(zin: &Array2<f64>, sigma: &[f64]) -> Vec<Array2<f64>> {
        let k = zin.nrows();
        let z = nalgebra::DMatrix::from_fn(k, 4, |r, j| if j < 3 { zin[[r, j]] } else { 1.0 });
        let inv = (z.transpose() * &z).try_inverse().unwrap();
        sigma
            .iter()
            .map(|s| Array2::from_shape_fn((4, 4), |(a, b)| inv[(a, b)] * s * s))
            .collect()
    }

    fn lsq_via_r(zin: &Array2<f64>, zout: &Array2<f64>) -> Vec<f64> {
        let k = zin.nrows();
        let z = nalgebra::DMatrix::from_fn(k, 4, |r, j| if j < 3 { zin[[r, j]] } else { 1.0 });
        let qr = z.qr();
        let (q, r) = (qr.q(), qr.r());
        let mut out = Vec::new();
        for i in 0..zout.ncols() {
            let y = nalgebra::DVector::from_fn(k, |row, _| zout[[row, i]]);
            let qty = q.transpose() * y;
            out.extend(r.solve_upper_triangular(&qty).unwrap().iter());
        }
        out
    }

    #[test]
    fn diffuse_filter_equals_least_squares_in_every_layout() {
        let sigma = [0.01, 0.02, 0.015];
        let mut rng = Rng(42);
        let (zin, zout) = data(500, &sigma, &mut rng);
        let reference = lsq_via_r(&zin, &zout);
        let covs = lstsq_cov(&zin, &sigma);
        for mode in [Mode::Shared, Mode::Independent, Mode::Joint] {
            let mut cfg = KalmanConfig::new(sigma.to_vec());
            cfg.force_mode = Some(mode);
            let mut f = KalmanFilter::new(cfg, Prior::Diffuse).unwrap();
            assert_eq!(f.mode(), mode);
            f.update(zin.view(), zout.view()).unwrap();
            let est = f.estimate().unwrap();
            for (a, b) in est.theta.iter().zip(&reference) {
                assert!(
                    (a - b).abs() <= 1e-10 * b.abs().max(1e-3),
                    "{mode:?}: {a} vs {b}"
                );
            }
            for (l, c) in covs.iter().enumerate() {
                for i in 0..4 {
                    for j in 0..4 {
                        let (u, v) = (est.cov[[l * 4 + i, l * 4 + j]], c[[i, j]]);
                        let scale = (c[[i, i]] * c[[j, j]]).sqrt();
                        assert!((u - v).abs() <= 1e-9 * scale, "{mode:?} cov {u} vs {v}");
                    }
                }
            }
        }
    }

    fn covariance_of(s: &Srif) -> (Vec<f64>, Vec<f64>) {
        let (x, inv) = s.solve().unwrap();
        let n = s.n;
        let mut p = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                p[i * n + j] = (0..n).map(|c| inv[i * n + c] * inv[j * n + c]).sum();
            }
        }
        (x, p)
    }

    #[test]
    fn time_update_adds_the_process_variance_and_keeps_the_mean() {
        let mut rng = Rng(5);
        let mut s = Srif::diffuse(5, 2);
        for _ in 0..40 {
            let mut a: Vec<f64> = (0..5).map(|_| rng.normal()).collect();
            let mut b = vec![rng.normal(), rng.normal()];
            s.measure(&mut a, &mut b);
        }
        let (x0, p0) = covariance_of(&s);
        let idx = [1usize, 3, 4];
        let q = [0.3, 0.05, 1.7];
        let inv: Vec<f64> = q.iter().map(|v| 1.0 / v).collect();
        let mut top = Vec::new();
        s.time_update(&idx, &inv, &mut top);
        for i in 0..5 {
            for j in 0..i {
                assert_eq!(s.r[i * 5 + j], 0.0, "R must stay upper triangular");
            }
        }
        let (x1, p1) = covariance_of(&s);
        for (a, b) in x0.iter().zip(&x1) {
            assert!((a - b).abs() < 1e-12 * (1.0 + a.abs()));
        }
        for i in 0..5 {
            for j in 0..5 {
                let mut want = p0[i * 5 + j];
                if i == j {
                    if let Some(k) = idx.iter().position(|&v| v == i) {
                        want += q[k] * q[k];
                    }
                }
                assert!(
                    (p1[i * 5 + j] - want).abs() < 1e-12 * (1.0 + want.abs()),
                    "P[{i},{j}]"
                );
            }
        }
    }

    #[test]
    fn chunks_and_resume_equal_one_call() {
        let sigma = [0.01, 0.01, 0.01];
        let mut rng = Rng(7);
        let (zin, zout) = data(300, &sigma, &mut rng);
        let mut cfg = KalmanConfig::new(sigma.to_vec());
        cfg.process_std = vec![1e-5; 12];
        cfg.history_len = 16;
        let mut one = KalmanFilter::new(cfg.clone(), Prior::Diffuse).unwrap();
        one.update(zin.view(), zout.view()).unwrap();
        let mut part = KalmanFilter::new(cfg.clone(), Prior::Diffuse).unwrap();
        part.update(
            zin.slice(ndarray::s![..123, ..]),
            zout.slice(ndarray::s![..123, ..]),
        )
        .unwrap();
        let mut resumed = KalmanFilter::restore(cfg, part.snapshot()).unwrap();
        resumed
            .update(
                zin.slice(ndarray::s![123.., ..]),
                zout.slice(ndarray::s![123.., ..]),
            )
            .unwrap();
        assert_eq!(one.snapshot(), resumed.snapshot());
        assert!(one.history().index.len() <= 16 && one.history().index.len() >= 8);
    }

    #[test]
    fn gate_rejects_outliers_and_nan_rows_are_skipped() {
        let sigma = [0.01, 0.01, 0.01];
        let mut rng = Rng(3);
        let (zin, mut zout) = data(400, &sigma, &mut rng);
        zout[[200, 1]] += 1.0;
        zout[[300, 0]] -= 0.5;
        zout[[250, 2]] = f64::NAN;
        let mut cfg = KalmanConfig::new(sigma.to_vec());
        cfg.gate_threshold = Some(30.0);
        let mut f = KalmanFilter::new(cfg.clone(), Prior::Diffuse).unwrap();
        f.update(zin.view(), zout.view()).unwrap();
        assert_eq!(f.rejected_index(), &[200, 300]);
        let s = f.stats();
        assert_eq!(
            (s.samples, s.used, s.rejected, s.nan_skipped),
            (400, 397, 2, 1)
        );
        cfg.skip_nan = false;
        let mut g = KalmanFilter::new(cfg, Prior::Diffuse).unwrap();
        let err = g.update(zin.view(), zout.view()).unwrap_err();
        assert!(err.to_string().contains("row 250"), "{err}");
        assert_eq!(g.stats().samples, 0);
    }

    #[test]
    fn undetermined_until_the_inputs_tilt_every_axis() {
        let mut cfg = KalmanConfig::new(vec![0.01; 3]);
        cfg.force_mode = None;
        let mut f = KalmanFilter::new(cfg, Prior::Diffuse).unwrap();
        // Only z up and x up: the y column and the bias are not separable.
        let zin = ndarray::array![[0.0, 0.0, 9.81], [9.81, 0.0, 0.0], [0.0, 0.0, -9.81]];
        let zout = zin.clone();
        f.update(zin.view(), zout.view()).unwrap();
        assert!(!f.undetermined().is_empty());
        assert!(f.estimate().is_err());
    }

    #[test]
    fn bad_prior_and_noise_are_refused() {
        let cfg = KalmanConfig::new(vec![0.01; 3]);
        let mean = Array1::zeros(12);
        let mut cov = Array2::eye(12);
        cov[[0, 0]] = -1.0;
        let err = KalmanFilter::new(
            cfg.clone(),
            Prior::Gaussian {
                mean: mean.view(),
                cov: cov.view(),
            },
        )
        .unwrap_err();
        assert!(err.to_string().contains("positive definite"));
        assert!(KalmanFilter::new(KalmanConfig::new(vec![0.01, 0.0]), Prior::Diffuse).is_err());
    }

    #[test]
    fn prior_is_respected_and_cross_correlation_uses_the_joint_layout() {
        let sigma = [0.01, 0.01, 0.01];
        let mut rng = Rng(11);
        let (zin, zout) = data(50, &sigma, &mut rng);
        let mean = Array1::from_shape_fn(12, |i| if i % 4 == i / 4 { 1.0 } else { 0.0 });
        let mut cov = Array2::eye(12) * 1e-2;
        let plain = {
            let mut f = KalmanFilter::new(
                KalmanConfig::new(sigma.to_vec()),
                Prior::Gaussian {
                    mean: mean.view(),
                    cov: cov.view(),
                },
            )
            .unwrap();
            assert_eq!(f.mode(), Mode::Shared);
            f.update(zin.view(), zout.view()).unwrap();
            f.estimate().unwrap()
        };
        let mut cfg = KalmanConfig::new(sigma.to_vec());
        cfg.force_mode = Some(Mode::Joint);
        let mut joint = KalmanFilter::new(
            cfg,
            Prior::Gaussian {
                mean: mean.view(),
                cov: cov.view(),
            },
        )
        .unwrap();
        joint.update(zin.view(), zout.view()).unwrap();
        let je = joint.estimate().unwrap();
        for (a, b) in plain.theta.iter().zip(je.theta.iter()) {
            assert!((a - b).abs() < 1e-11);
        }
        cov[[0, 4]] = 1e-3;
        cov[[4, 0]] = 1e-3;
        let f = KalmanFilter::new(
            KalmanConfig::new(sigma.to_vec()),
            Prior::Gaussian {
                mean: mean.view(),
                cov: cov.view(),
            },
        )
        .unwrap();
        assert_eq!(f.mode(), Mode::Joint);
    }

    #[test]
    fn random_walk_bias_is_tracked_within_its_std() {
        // One sensor, a bias random walk; the filter's error stays within a few std.
        let mut rng = Rng(99);
        let q = 1e-3;
        let sigma = 0.01;
        let mut cfg = KalmanConfig::new(vec![sigma]);
        cfg.process_std = vec![0.0, 0.0, 0.0, q];
        let mut f = KalmanFilter::new(cfg, Prior::Diffuse).unwrap();
        let mut bias = 0.0;
        let mut worst: f64 = 0.0;
        for k in 0..20_000 {
            bias += q * rng.normal();
            let z = [
                rng.uniform() * 2.0 - 1.0,
                rng.uniform() * 2.0 - 1.0,
                rng.uniform() * 2.0 - 1.0,
            ];
            let out = z[0] + bias + sigma * rng.normal();
            let zin = Array2::from_shape_vec((1, 3), z.to_vec()).unwrap();
            let zout = Array2::from_shape_vec((1, 1), vec![out]).unwrap();
            f.update(zin.view(), zout.view()).unwrap();
            if k > 100 && k % 100 == 0 {
                let e = f.estimate().unwrap();
                let err = (e.theta[3] - bias) / e.cov[[3, 3]].sqrt();
                worst = worst.max(err.abs());
            }
        }
        assert!(worst < 4.5, "worst normalised bias error {worst}");
    }
}
