//! `imukit._core`: the thin PyO3 face of `imukit-core`.
//!
//! Every function here takes float64 numpy arrays (the Python wrappers convert
//! dtype; any memory layout is read through its strides), releases the GIL while
//! the core works, and turns a `CoreError` into a `ValueError`. No numerics live
//! here.

use pyo3::prelude::*;

mod calibrate;
mod convert;
mod field;
mod models;
mod navigation;
mod noise;
mod sim;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    field::register(m)?;
    calibrate::register(m)?;
    models::register(m)?;
    navigation::register(m)?;
    noise::register(m)?;
    sim::register(m)?;
    Ok(())
}
