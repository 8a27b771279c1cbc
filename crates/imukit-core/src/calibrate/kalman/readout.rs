//! Reading the filter out: the estimate and its standard deviations, which
//! states the data has not determined yet, the information matrix, and the
//! full estimate with its covariance.

use ndarray::{Array1, Array2};

use super::{Estimate, KalmanFilter, Mode};
use crate::calibrate::srif::Srif;
use crate::CoreError;

impl KalmanFilter {
    /// Estimate and std of every state; NaN / inf for the blocks not yet determined.
    pub(super) fn theta_and_std(&self) -> (Vec<f64>, Vec<f64>) {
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
                            std[l * p + j] = self.cfg.sigma[l] * row_norm(&inv, p, j);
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
                    let w = 1.0 / self.cfg.sigma[l].powi(2);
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
                    let s2 = self.cfg.sigma[l].powi(2);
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
}
