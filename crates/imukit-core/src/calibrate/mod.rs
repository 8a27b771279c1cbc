//! Calibration estimators (docs/model.md section 3): the calibration parameters
//! `theta = [M | b]` (and sensor-level terms) from known inputs and measured outputs.
//!
//! - [`kalman`]: the recursive estimator, a square-root information filter over
//!   theta with random-walk process noise, innovation gating and stop/resume;
//! - `srif`: the square-root information form it is built on.

pub mod kalman;
mod srif;
