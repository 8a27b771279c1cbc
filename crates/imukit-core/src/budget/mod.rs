//! The navigation error budget: how calibration errors and sensor noise grow
//! into attitude, velocity and position errors of a strapdown system.
//!
//! Short-term error model in the local-level ENU frame (no Schuler loop, no
//! Earth-rate coupling in the error dynamics), over the state
//! `x = [psi, dv, dp, dtheta_a, dtheta_g]`:
//!
//! ```text
//! d psi / dt = -C(t) J_g(w_b(t)) dtheta_g - C(t) n_g
//! d dv  / dt = [f_n x] psi + C(t) J_a(f_b(t)) dtheta_a + C(t) n_a
//! d dp  / dt = dv
//! ```
//!
//! with `C(t) = C0 exp([w t x])` for a constant body rate `w`, `f_b = C^T f_n`,
//! `w_b = w + C^T w_ie` and `J(z) = -[M^+_i (z^T, 1)]` sensor by sensor. The
//! scenario (`C0`, `w`, `f_n`, `w_ie`, `M^+`) comes from the caller; F(t) and the
//! noise intensity are evaluated here in closed form at every step.
//!
//! - [`covariance_budget`]: linear covariance analysis, one independent source
//!   at a time (calibration of each kind, noise of each kind);
//! - [`monte_carlo_steps`]: the same model integrated run by run from sampled
//!   calibration errors and caller-drawn white noise, a block of steps at a time.

mod covariance;
mod model;
mod monte_carlo;

pub use covariance::{covariance_budget, CovarianceBudget, ErrorSources, SOURCES};
pub use model::{rotation, Strapdown};
pub use monte_carlo::{monte_carlo_steps, Block, Ensemble, MonteCarloBlock};

#[cfg(test)]
mod tests;
