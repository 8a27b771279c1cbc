//! Monte Carlo integration of the strapdown error model, run by run.

use nalgebra::{DMatrix, Matrix3, Vector3};
use ndarray::{Array2, ArrayView2, ArrayView4};

use super::model::{dmatrix, skew, Strapdown};
use crate::CoreError;

/// One block of Monte Carlo steps.
#[derive(Debug, Clone)]
pub struct MonteCarloBlock {
    /// (steps, 9) sample std (over the runs, divisor `runs`) of `[psi, dv, dp]`
    /// after each step of the block.
    pub std: Array2<f64>,
    /// (runs, 9) `[psi, dv, dp]` of every run at the end of the block.
    pub state: Array2<f64>,
}

/// Per-run rates of the calibration errors at one time: `d psi/dt` and the
/// specific-force error in the nav frame, `-C (J_g dtheta_g)` and `C (J_a dtheta_a)`.
struct Rates {
    c: Matrix3<f64>,
    ja: DMatrix<f64>,
    jg: DMatrix<f64>,
}

impl Rates {
    fn at(model: &Strapdown, t: f64) -> Self {
        let (c, ja, jg) = model.jacobians(t);
        Rates { c, ja, jg }
    }

    fn apply(&self, ta: &[f64], tg: &[f64]) -> (Vector3<f64>, Vector3<f64>) {
        let prod = |j: &DMatrix<f64>, th: &[f64]| {
            Vector3::from_fn(|m, _| (0..th.len()).map(|k| j[(m, k)] * th[k]).sum::<f64>())
        };
        (-(self.c * prod(&self.jg, tg)), self.c * prod(&self.ja, ta))
    }
}

fn rows(
    name: &str,
    a: ArrayView2<'_, f64>,
    runs: usize,
    width: usize,
) -> Result<Vec<f64>, CoreError> {
    let m = dmatrix(name, a, (Some(runs), Some(width)))?;
    Ok((0..runs)
        .flat_map(|r| (0..width).map(move |c| (r, c)))
        .map(|(r, c)| m[(r, c)])
        .collect())
}

/// What stays fixed over the runs of a Monte Carlo: the sampled calibration
/// errors and the roots of the noise PSDs.
#[derive(Debug, Clone, Copy)]
pub struct Ensemble<'a> {
    /// (runs, na) sampled accelerometer calibration errors.
    pub theta_a: ArrayView2<'a, f64>,
    /// (runs, ng) sampled gyroscope calibration errors.
    pub theta_g: ArrayView2<'a, f64>,
    /// (3, 3) root of the accelerometer noise PSD, body frame (`Q = R R^T`).
    pub root_a: ArrayView2<'a, f64>,
    /// (3, 3) root of the gyroscope noise PSD.
    pub root_g: ArrayView2<'a, f64>,
}

/// A block of time steps: `steps` steps of `dt` s starting at step `first`.
#[derive(Debug, Clone, Copy)]
pub struct Block {
    /// Step length, s.
    pub dt: f64,
    /// Index of the first step of the block.
    pub first: usize,
    /// Number of steps in the block.
    pub steps: usize,
}

/// Integrate `steps` steps of `dt` seconds, from step index `first` (time
/// `first dt`), of every run of the error model (module docs).
///
/// `runs.theta_a` (runs, na) and `runs.theta_g` (runs, ng) are the sampled calibration
/// errors, `state` (runs, 9) the `[psi, dv, dp]` at the block start. The
/// deterministic parts advance by the trapezoidal rule, the white noise by
/// Euler-Maruyama: `noise` (steps, 2, runs, 3) holds standard normal draws,
/// `[k, 0]` for the gyroscopes and `[k, 1]` for the accelerometers at step k,
/// scaled by the PSD roots `root_g`, `root_a` (3, 3, body frame; `Q = R R^T`),
/// rotated by C at mid-step and multiplied by `sqrt(dt)`. `noise = None` means
/// no noise. Calling this block by block gives exactly the result of one call.
pub fn monte_carlo_steps(
    model: &Strapdown,
    runs: &Ensemble<'_>,
    block: Block,
    noise: Option<ArrayView4<'_, f64>>,
    state: ArrayView2<'_, f64>,
) -> Result<MonteCarloBlock, CoreError> {
    let Ensemble {
        theta_a,
        theta_g,
        root_a,
        root_g,
    } = *runs;
    let Block { dt, first, steps } = block;
    let (na, ng) = (model.na(), model.ng());
    let runs = state.nrows();
    if runs == 0 || state.ncols() != 9 {
        return Err(CoreError::Shape(format!(
            "state must be (runs, 9) with runs >= 1; got {:?}",
            state.dim()
        )));
    }
    if !(dt.is_finite() && dt > 0.0) {
        return Err(CoreError::Parameter(format!(
            "dt must be finite and > 0 s; got {dt}"
        )));
    }
    let ta = rows("theta_a", theta_a, runs, na)?;
    let tg = rows("theta_g", theta_g, runs, ng)?;
    let root_a = dmatrix("root_a", root_a, (Some(3), Some(3)))?;
    let root_g = dmatrix("root_g", root_g, (Some(3), Some(3)))?;
    let root_a = Matrix3::from_fn(|i, j| root_a[(i, j)]);
    let root_g = Matrix3::from_fn(|i, j| root_g[(i, j)]);
    if let Some(w) = &noise {
        if w.dim() != (steps, 2, runs, 3) {
            return Err(CoreError::Shape(format!(
                "noise must be (steps, 2, runs, 3) = ({steps}, 2, {runs}, 3); got {:?}",
                w.dim()
            )));
        }
    }
    let mut x: Vec<[f64; 9]> = (0..runs)
        .map(|r| std::array::from_fn(|j| state[[r, j]]))
        .collect();
    if x.iter().flatten().any(|v| !v.is_finite()) {
        return Err(CoreError::Parameter("state must be finite".to_string()));
    }
    let fx = skew(&model.f_n);
    let sq = dt.sqrt();
    let rotating = model.rotating();
    let run_rates = |rates: &Rates| -> Vec<(Vector3<f64>, Vector3<f64>)> {
        (0..runs)
            .map(|r| rates.apply(&ta[r * na..(r + 1) * na], &tg[r * ng..(r + 1) * ng]))
            .collect()
    };
    let mut d0 = run_rates(&Rates::at(model, first as f64 * dt));
    let mut d1 = d0.clone();
    let mut out = Array2::zeros((steps, 9));
    for k in 0..steps {
        let t1 = (first + k + 1) as f64 * dt;
        if rotating {
            let rates = Rates::at(model, t1);
            for (r, d) in d1.iter_mut().enumerate() {
                *d = rates.apply(&ta[r * na..(r + 1) * na], &tg[r * ng..(r + 1) * ng]);
            }
        }
        let c = model.c(t1 - 0.5 * dt);
        for (r, xr) in x.iter_mut().enumerate() {
            let (wg, wa) = match &noise {
                Some(w) => {
                    let draw = |s: usize, root: &Matrix3<f64>| {
                        let n = Vector3::new(w[[k, s, r, 0]], w[[k, s, r, 1]], w[[k, s, r, 2]]);
                        (c * (root * n)) * sq
                    };
                    (draw(0, &root_g), draw(1, &root_a))
                }
                None => (Vector3::zeros(), Vector3::zeros()),
            };
            let (dpsi0, dfa0) = d0[r];
            let (dpsi1, dfa1) = d1[r];
            let psi = Vector3::new(xr[0], xr[1], xr[2]);
            let dv = Vector3::new(xr[3], xr[4], xr[5]);
            let dp = Vector3::new(xr[6], xr[7], xr[8]);
            let psi_new = psi + (dpsi0 + dpsi1) * 0.5 * dt - wg;
            let dv_new = dv + ((fx * (psi + psi_new)) + dfa0 + dfa1) * 0.5 * dt + wa;
            let dp_new = dp + (dv + dv_new) * 0.5 * dt;
            for j in 0..3 {
                xr[j] = psi_new[j];
                xr[3 + j] = dv_new[j];
                xr[6 + j] = dp_new[j];
            }
        }
        if rotating {
            std::mem::swap(&mut d0, &mut d1);
        }
        // Two-pass sample std (divisor runs), as numpy's std.
        let n = runs as f64;
        for j in 0..9 {
            let mean = x.iter().map(|xr| xr[j]).sum::<f64>() / n;
            let var = x.iter().map(|xr| (xr[j] - mean).powi(2)).sum::<f64>() / n;
            out[[k, j]] = var.sqrt();
        }
    }
    let state = Array2::from_shape_fn((runs, 9), |(r, j)| x[r][j]);
    Ok(MonteCarloBlock { std: out, state })
}
