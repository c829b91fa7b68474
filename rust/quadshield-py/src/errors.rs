//! The one place where engine errors become Python exceptions (the rule of `quadshield::schema`):
//! a key the settings do not have is an `UnknownSettingError`, a value of the wrong type a
//! `TypeError`, anything else a `ValueError`; each message names the key as the user typed it.

use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};
use pyo3::PyErr;

use quadshield::Error;

static UNKNOWN_SETTING: PyOnceLock<Py<PyType>> = PyOnceLock::new();

/// `quadshield.UnknownSettingError`: a `TypeError`, as Python raises for an unexpected keyword
/// argument, and a `ValueError`, as earlier releases raised for unknown keys of settings dicts.
pub fn unknown_setting_type(py: Python<'_>) -> PyResult<&Bound<'_, PyType>> {
    let t = UNKNOWN_SETTING.get_or_try_init(py, || -> PyResult<Py<PyType>> {
        let bases = PyTuple::new(
            py,
            [py.get_type::<PyTypeError>(), py.get_type::<PyValueError>()],
        )?;
        let ns = PyDict::new(py);
        ns.set_item("__module__", "quadshield")?;
        ns.set_item(
            "__doc__",
            "A key that the settings do not have (an unknown keyword, or an unknown key of a \
             settings dict). A TypeError, as for an unexpected keyword argument; also a \
             ValueError, as raised before.",
        )?;
        let t =
            py.import("builtins")?
                .getattr("type")?
                .call1(("UnknownSettingError", bases, ns))?;
        Ok(t.cast_into::<PyType>()?.unbind())
    })?;
    Ok(t.bind(py))
}

/// An error of a binding on its way to Python: the engine's, mapped by the rule above, or one
/// Python raised (a failed conversion). `?` turns either into it and it into the `PyErr` pyo3
/// raises, so the bindings propagate both with `?` (`From<quadshield::Error> for PyErr` itself
/// is not ours to write: both types are foreign here).
#[derive(Debug)]
pub enum BindError {
    /// An engine error.
    Engine(Error),
    /// A Python exception.
    Python(PyErr),
}

/// What a binding returns.
pub type BindResult<T> = Result<T, BindError>;

impl From<Error> for BindError {
    fn from(e: Error) -> Self {
        BindError::Engine(e)
    }
}

impl From<PyErr> for BindError {
    fn from(e: PyErr) -> Self {
        BindError::Python(e)
    }
}

impl From<numpy::AsSliceError> for BindError {
    fn from(e: numpy::AsSliceError) -> Self {
        BindError::Python(e.into())
    }
}

impl From<BindError> for PyErr {
    fn from(e: BindError) -> Self {
        match e {
            BindError::Engine(e) => to_py(e),
            BindError::Python(e) => e,
        }
    }
}

/// Maps an engine error to its Python exception.
fn to_py(e: Error) -> PyErr {
    let msg = e.to_string();
    match e {
        Error::Type { .. } => PyTypeError::new_err(msg),
        Error::UnknownKey { .. } => Python::attach(|py| match unknown_setting_type(py) {
            Ok(t) => PyErr::from_type(t.clone(), msg),
            Err(err) => err,
        }),
        Error::InvalidArgument { .. } | Error::Shape { .. } => PyValueError::new_err(msg),
    }
}
