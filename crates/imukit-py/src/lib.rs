//! `imukit._core`: the thin PyO3 face of `imukit-core`.
//!
//! Every function here takes float64 numpy arrays (the Python wrappers convert
//! dtype; any memory layout is read through its strides), releases the GIL while
//! the core works, and turns a `CoreError` into a `ValueError`. No numerics live
//! here.

use pyo3::prelude::*;

mod convert;
mod models;
mod sim;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    models::register(m)?;
    sim::register(m)?;
    Ok(())
}
