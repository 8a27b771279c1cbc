//! `imukit._core`: the thin PyO3 face of `imukit-core`.
//!
//! Every function here takes float64 numpy arrays (the Python wrappers convert
//! dtype; any memory layout is read through its strides), releases the GIL while
//! the core works, and turns a `CoreError` into a `ValueError`. No numerics live
//! here.

use pyo3::prelude::*;

mod affine_model;
mod arrays;
mod budget;
mod calibrate;
mod convert;
mod field;
mod magnetic;
mod models;
mod noise;
mod redundancy;
mod sim;
mod statics;
mod text;
mod thermal;
mod thermal_dynamics;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    field::register(m)?;
    magnetic::register(m)?;
    calibrate::register(m)?;
    models::register(m)?;
    budget::register(m)?;
    noise::register(m)?;
    sim::register(m)?;
    statics::register(m)?;
    thermal::register(m)?;
    thermal_dynamics::register(m)?;
    redundancy::register(m)?;
    text::register(m)?;
    Ok(())
}
