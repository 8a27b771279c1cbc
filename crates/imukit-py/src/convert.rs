//! Errors and small conversions shared by the binding modules.

use imukit_core::CoreError;
use pyo3::exceptions::PyValueError;
use pyo3::PyErr;

/// A core refusal becomes a `ValueError` carrying the core's message.
pub fn value_error(e: CoreError) -> PyErr {
    PyValueError::new_err(e.to_string())
}
