//! Python objects to and from the engine's dynamic `Value`, without interpreting them: reading
//! and checking a settings dict happens in the engine (`quadshield::schema`).

use pyo3::prelude::*;
use pyo3::types::{
    PyBool, PyDict, PyFloat, PyInt, PyList, PyMapping, PySequence, PyString, PyTuple,
};

use quadshield::Value;

/// The value of a Python object. Dicts (and mappings) become maps, lists, tuples, arrays and
/// other sequences lists, NumPy scalars numbers or bools; anything else is kept by its type name
/// (the engine refuses it with a `TypeError` naming the key).
pub fn value_of(obj: &Bound<'_, PyAny>) -> PyResult<Value> {
    if obj.is_none() {
        return Ok(Value::Null);
    }
    if obj.is_instance_of::<PyBool>() || is_numpy_bool(obj)? {
        return Ok(Value::Bool(obj.extract()?));
    }
    if obj.is_instance_of::<PyString>() {
        return Ok(Value::Str(obj.extract()?));
    }
    if obj.is_instance_of::<PyInt>() {
        return Ok(match obj.extract::<i64>() {
            Ok(i) => Value::Int(i),
            // Too large for 64 bits: only a real number can take it.
            Err(_) => Value::Float(obj.extract::<f64>()?),
        });
    }
    if obj.is_instance_of::<PyFloat>() {
        return Ok(Value::Float(obj.extract()?));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        return map_of(d.items().iter());
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        return list_of(obj);
    }
    if is_numpy(obj)? && obj.hasattr("tolist")? {
        // An array or a NumPy scalar: its Python equivalent.
        return value_of(&obj.call_method0("tolist")?);
    }
    if let Ok(m) = obj.cast::<PyMapping>() {
        return map_of(m.items()?.iter());
    }
    if obj.cast::<PySequence>().is_ok() && !obj.hasattr("decode")? {
        return list_of(obj);
    }
    if obj.hasattr("__index__")? {
        // Another integer type.
        if let Ok(i) = obj.extract::<i64>() {
            return Ok(Value::Int(i));
        }
    }
    if obj.hasattr("__float__")? {
        // Another real number type (Fraction, Decimal, a 0-d tensor).
        if let Ok(f) = obj.extract::<f64>() {
            return Ok(Value::Float(f));
        }
    }
    Ok(Value::Other(type_name(obj)))
}

fn map_of<'py>(items: impl Iterator<Item = Bound<'py, PyAny>>) -> PyResult<Value> {
    let mut out = Vec::new();
    for item in items {
        let (k, v): (Bound<'_, PyAny>, Bound<'_, PyAny>) = item.extract()?;
        match k.extract::<String>() {
            Ok(k) => out.push((k, value_of(&v)?)),
            Err(_) => return Ok(Value::Other(format!("dict with a {} key", type_name(&k)))),
        }
    }
    Ok(Value::Map(out))
}

fn list_of(obj: &Bound<'_, PyAny>) -> PyResult<Value> {
    let mut out = Vec::new();
    for item in obj.try_iter()? {
        out.push(value_of(&item?)?);
    }
    Ok(Value::List(out))
}

fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".into())
}

fn is_numpy(obj: &Bound<'_, PyAny>) -> PyResult<bool> {
    let module = obj.get_type().getattr("__module__")?;
    Ok(module.extract::<String>().is_ok_and(|m| m == "numpy"))
}

fn is_numpy_bool(obj: &Bound<'_, PyAny>) -> PyResult<bool> {
    Ok(is_numpy(obj)? && matches!(type_name(obj).as_str(), "bool" | "bool_"))
}

/// The Python object of a value.
pub fn to_object<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Int(i) => i.into_pyobject(py)?.into_any(),
        Value::Float(f) => f.into_pyobject(py)?.into_any(),
        Value::Str(s) | Value::Other(s) => s.into_pyobject(py)?.into_any(),
        Value::List(items) => {
            let out = PyList::empty(py);
            for it in items {
                out.append(to_object(py, it)?)?;
            }
            out.into_any()
        }
        Value::Map(items) => {
            let out = PyDict::new(py);
            for (k, it) in items {
                out.set_item(k, to_object(py, it)?)?;
            }
            out.into_any()
        }
    })
}
