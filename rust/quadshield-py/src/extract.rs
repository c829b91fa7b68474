//! Reading typed values out of Python settings dictionaries, shared by the env, shield and MPC
//! converters: a value of the wrong type is a `TypeError`, a value of the right type that is out
//! of its range a `ValueError`; both name the key as the user wrote it (`shield.` prefixed for the
//! shield's keys).

use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyString};

/// A `TypeError`: "`key` must be <expected>, got <type name>".
pub fn type_err(key: &str, expected: &str, got: &Bound<'_, PyAny>) -> PyErr {
    let tn = got
        .get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".into());
    PyTypeError::new_err(format!("`{key}` must be {expected}, got {tn}"))
}

/// A real number (an int or a float; not a bool or a string).
pub fn f64_of(key: &str, v: &Bound<'_, PyAny>) -> PyResult<f64> {
    if v.is_instance_of::<PyBool>() || v.is_instance_of::<PyString>() {
        return Err(type_err(key, "a real number", v));
    }
    v.extract::<f64>()
        .map_err(|_| type_err(key, "a real number", v))
}

/// `None` or a real number.
pub fn optional_f64_of(key: &str, v: &Bound<'_, PyAny>) -> PyResult<Option<f64>> {
    if v.is_none() {
        Ok(None)
    } else {
        f64_of(key, v).map(Some)
    }
}

/// An integer of any sign (not a bool).
pub fn i64_of(key: &str, v: &Bound<'_, PyAny>) -> PyResult<i64> {
    if v.is_instance_of::<PyBool>() {
        return Err(type_err(key, "an integer", v));
    }
    v.extract::<i64>()
        .map_err(|_| type_err(key, "an integer", v))
}

/// A non-negative integer.
pub fn usize_of(key: &str, v: &Bound<'_, PyAny>) -> PyResult<usize> {
    let i = i64_of(key, v).map_err(|_| type_err(key, "a non-negative integer", v))?;
    usize::try_from(i).map_err(|_| {
        PyValueError::new_err(format!("`{key}` must be a non-negative integer, got {i}"))
    })
}

/// A bool (`True`, `False` or a NumPy bool; not an int).
pub fn bool_of(key: &str, v: &Bound<'_, PyAny>) -> PyResult<bool> {
    v.extract::<bool>().map_err(|_| type_err(key, "a bool", v))
}

/// A sequence of exactly `N` real numbers.
pub fn vec_of<const N: usize>(key: &str, v: &Bound<'_, PyAny>) -> PyResult<[f64; N]> {
    let expected = format!("a sequence of {N} numbers");
    if v.is_instance_of::<PyString>() {
        return Err(type_err(key, &expected, v));
    }
    let items: Vec<f64> = v.extract().map_err(|_| type_err(key, &expected, v))?;
    items.try_into().map_err(|items: Vec<f64>| {
        PyValueError::new_err(format!(
            "`{key}` must have {N} entries, got {}",
            items.len()
        ))
    })
}

/// One of the strings of `options`.
pub fn choice_of<'a>(key: &str, v: &Bound<'_, PyAny>, options: &[&'a str]) -> PyResult<&'a str> {
    let listed = options
        .iter()
        .map(|o| format!("'{o}'"))
        .collect::<Vec<_>>()
        .join(", ");
    if !v.is_instance_of::<PyString>() {
        return Err(type_err(key, &format!("one of {listed}"), v));
    }
    let s: String = v.extract()?;
    options
        .iter()
        .copied()
        .find(|o| *o == s)
        .ok_or_else(|| PyValueError::new_err(format!("`{key}` must be one of {listed}, got '{s}'")))
}

/// A dict key as a string, or a `TypeError` naming the dict.
pub fn key_of(dict_name: &str, k: &Bound<'_, PyAny>) -> PyResult<String> {
    k.extract::<String>()
        .map_err(|_| type_err(dict_name, "a dict with string keys", k))
}
