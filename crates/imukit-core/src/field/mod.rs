//! Field calibration without known orientations (hand-held sessions).
//!
//! - [`accel`]: the accelerometer from rest means alone (gravity norm only), with
//!   the body frame fixed by convention and the Fisher information of the fit;
//! - [`gyro`]: the gyroscope scale and misalignment from the rotations between
//!   rests, by exact integration of the sampled rate with analytic Jacobians;
//! - [`gyro_estimate`]: the whole gyroscope estimate (rests, rotations,
//!   covariance) in one call;
//! - [`model`]: the accelerometer and gyroscope models as types (layout, forward
//!   map, compensation, Jacobian);
//! - [`so3`]: the rotation-group pieces both need; [`lm`]: the small
//!   Levenberg-Marquardt solver they share.
//!
//! Static detection (which samples are rests) is in [`crate::statics`]; choosing
//! units, messages and diagnostics is the Python side's job.

pub mod accel;
pub mod gyro;
pub mod gyro_estimate;
pub mod lm;
pub mod model;
pub mod so3;
