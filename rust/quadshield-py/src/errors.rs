//! The one place where engine errors become Python exceptions.

use pyo3::exceptions::PyValueError;
use pyo3::PyErr;

/// Every engine error is a bad argument or setting: `ValueError` naming it.
pub fn to_py(e: quadshield::Error) -> PyErr {
    PyValueError::new_err(e.to_string())
}
