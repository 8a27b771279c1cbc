//! Stochastic processes the simulator needs that are sequential by nature.
//!
//! The random numbers come from the caller (numpy's Generator on the Python side),
//! so a seed there makes a whole simulation reproducible.

use ndarray::{Array2, ArrayView1, ArrayView2, Axis};

use crate::CoreError;

/// First-order Gauss-Markov process, per channel:
///
/// ```text
/// x_{-1} = x0_c,   x_k = phi_c x_{k-1} + w_k      (k >= 0)
/// ```
///
/// `w` is (n, channels), the driving white noise already scaled by the caller
/// (for correlation time `T` and steady-state std `sigma` at step `dt`:
/// `phi = exp(-dt/T)` and `w ~ N(0, sigma^2 (1 - phi^2))`); `phi` and `x0` are
/// (channels,), `x0` being the state just before the first sample. Returns
/// (n, channels) with row k equal to `phi x_{k-1} + w_k`.
pub fn gauss_markov(
    w: ArrayView2<'_, f64>,
    phi: ArrayView1<'_, f64>,
    x0: ArrayView1<'_, f64>,
) -> Result<Array2<f64>, CoreError> {
    let ch = w.ncols();
    if phi.len() != ch || x0.len() != ch {
        return Err(CoreError::Shape(format!(
            "phi and x0 must have one value per channel ({ch}); got {} and {}",
            phi.len(),
            x0.len()
        )));
    }
    if phi.iter().any(|p| !p.is_finite() || p.abs() >= 1.0) {
        return Err(CoreError::Parameter(
            "phi must satisfy |phi| < 1 (a stable, stationary process)".to_string(),
        ));
    }
    let mut out = w.to_owned();
    for ((mut lane, &p), &start) in out.lanes_mut(Axis(0)).into_iter().zip(phi).zip(x0) {
        let mut x = start;
        for v in lane.iter_mut() {
            x = p * x + *v;
            *v = x;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{array, Array1};

    #[test]
    fn impulse_response_decays_geometrically() {
        let mut w = Array2::<f64>::zeros((5, 2));
        w[[0, 0]] = 1.0;
        w[[0, 1]] = 2.0;
        let x = gauss_markov(w.view(), array![0.5, -0.5].view(), Array1::zeros(2).view()).unwrap();
        assert_eq!(x.column(0).to_vec(), vec![1.0, 0.5, 0.25, 0.125, 0.0625]);
        assert_eq!(x.column(1).to_vec(), vec![2.0, -1.0, 0.5, -0.25, 0.125]);
    }

    #[test]
    fn unstable_phi_is_refused() {
        let w = Array2::<f64>::zeros((3, 1));
        assert!(gauss_markov(w.view(), array![1.0].view(), array![0.0].view()).is_err());
    }
}
