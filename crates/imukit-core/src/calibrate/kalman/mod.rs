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

mod config;
mod readout;
#[cfg(test)]
mod tests;

pub use config::{
    Estimate, History, KalmanConfig, Mode, Prior, Snapshot, Stats, Terms, ThermalRows,
};

use ndarray::{Array2, ArrayView1, ArrayView2};

use super::srif::Srif;
use crate::CoreError;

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
        let sig = &cfg.sigma;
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
                    let s0 = filter.cfg.sigma[0];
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
        let sig = &cfg.sigma;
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
        if self.cfg.thermal.is_some() {
            return Err(CoreError::Parameter(
                "this filter has temperature regressors: every sample needs its temperature \
                 (update_with_temperature)"
                    .to_string(),
            ));
        }
        self.run(z_in, z_out, None)
    }

    /// [`KalmanFilter::update`] for a filter with temperature regressors
    /// ([`KalmanConfig::thermal`]): `temperature` (K,) is each row's sensor
    /// temperature, in the unit of the reference. A row whose temperature is
    /// not finite is treated like one holding NaN.
    pub fn update_with_temperature(
        &mut self,
        z_in: ArrayView2<'_, f64>,
        z_out: ArrayView2<'_, f64>,
        temperature: ArrayView1<'_, f64>,
    ) -> Result<(), CoreError> {
        if self.cfg.thermal.is_none() {
            return Err(CoreError::Parameter(
                "this filter has no temperature regressors: update without temperature".to_string(),
            ));
        }
        if temperature.len() != z_in.nrows() {
            return Err(CoreError::Shape(format!(
                "temperature must have one value per row of z_in ({}); got {}",
                z_in.nrows(),
                temperature.len()
            )));
        }
        self.run(z_in, z_out, Some(temperature))
    }

    fn run(
        &mut self,
        z_in: ArrayView2<'_, f64>,
        z_out: ArrayView2<'_, f64>,
        temperature: Option<ArrayView1<'_, f64>>,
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
            z_in.row(k).iter().all(|v| v.is_finite())
                && z_out.row(k).iter().all(|v| v.is_finite())
                && temperature.is_none_or(|t| t[k].is_finite())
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
                let temp = temperature.map_or(0.0, |t| t[k]);
                self.measure(index, &zi, temp, z_out.row(k))?;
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
        temperature: f64,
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
        let sig = &self.cfg.sigma;
        let mut nis = 0.0;
        match self.mode {
            Mode::Shared => {
                match self.cfg.thermal {
                    Some(th) => th.fill(&mut self.h, z, temperature),
                    None => Self::fill_row(&mut self.h, terms, None, z),
                }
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
                    match self.cfg.thermal {
                        Some(th) => th.fill(&mut self.h, z, temperature),
                        None => Self::fill_row(&mut self.h, terms, axis, z),
                    }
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
                    match self.cfg.thermal {
                        Some(th) => th.fill(&mut self.h, z, temperature),
                        None => Self::fill_row(&mut self.h, terms, axis, z),
                    }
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
mod reference_tests;

#[cfg(test)]
mod history_tests;

#[cfg(test)]
mod readout_tests;
