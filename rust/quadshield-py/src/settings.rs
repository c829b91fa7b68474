//! Settings across the boundary: Python dicts in, engine settings out (read and checked by the
//! engine's declarations), and the declarations themselves for the Python side (schemas, key
//! lists and defaults dicts), so that nothing about a setting is written twice.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use quadshield::{
    EnvSettings, FieldSpec, MpcMode, MpcSettings, QuadParams, Settings, ShieldSettings, Value,
};

use crate::errors::to_py;
use crate::value::{to_object, value_of};

/// The dict as a value (`None`: an empty dict).
fn map_value(d: Option<&Bound<'_, PyAny>>) -> PyResult<Value> {
    match d {
        Some(d) if !d.is_none() => value_of(d),
        _ => Ok(Value::Map(Vec::new())),
    }
}

/// Engine settings of `scenario` ("paper" or "obstacle_field") from a dict of keywords.
pub fn env_settings(scenario: &str, d: Option<&Bound<'_, PyAny>>) -> PyResult<EnvSettings> {
    EnvSettings::from_value(scenario, &map_value(d)?).map_err(to_py)
}

/// Shield settings from a dict; errors name the keys as `shield.<key>`.
pub fn shield_settings(d: Option<&Bound<'_, PyAny>>) -> PyResult<ShieldSettings> {
    ShieldSettings::from_value("shield.", &map_value(d)?).map_err(to_py)
}

/// MPC settings from a dict (the preset of its `mode`, then its keys).
pub fn mpc_settings(d: Option<&Bound<'_, PyAny>>) -> PyResult<MpcSettings> {
    MpcSettings::from_value(&map_value(d)?).map_err(to_py)
}

/// A vehicle's parameters from a dict (the paper's vehicle, then its keys; the motor limits
/// follow the mass unless given).
pub fn params(d: Option<&Bound<'_, PyAny>>) -> PyResult<QuadParams> {
    QuadParams::from_value_on(QuadParams::default(), "", &map_value(d)?).map_err(to_py)
}

/// A settings struct as a dict.
pub fn to_dict<'py, S: Settings>(py: Python<'py>, s: &S) -> PyResult<Bound<'py, PyDict>> {
    Ok(to_object(py, &s.to_map())?.cast_into::<PyDict>()?)
}

fn spec_dict<'py>(py: Python<'py>, f: &FieldSpec) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("key", f.key)?;
    d.set_item("type", &f.py_type)?;
    d.set_item("default", to_object(py, &f.default)?)?;
    d.set_item("range", &f.range)?;
    d.set_item("doc", &f.doc)?;
    match &f.nested {
        Some((name, fields)) => {
            d.set_item("dict", *name)?;
            d.set_item("fields", specs_list(py, fields)?)?;
        }
        None => {
            d.set_item("dict", py.None())?;
            d.set_item("fields", py.None())?;
        }
    }
    Ok(d)
}

fn specs_list<'py>(py: Python<'py>, fields: &[FieldSpec]) -> PyResult<Bound<'py, PyList>> {
    let out = PyList::empty(py);
    for f in fields {
        out.append(spec_dict(py, f)?)?;
    }
    Ok(out)
}

/// The names of the declared settings and their presets (the first is the default).
pub const SCHEMAS: &[(&str, &[&str])] = &[
    ("env", &["paper", "obstacle_field"]),
    ("params", &["paper"]),
    ("shield", &["default", "paper"]),
    ("mpc", &["preview", "paper"]),
];

fn unknown(what: &str, got: &str, options: &[&str]) -> PyErr {
    let listed: Vec<String> = options.iter().map(|o| format!("'{o}'")).collect();
    PyValueError::new_err(format!(
        "`{what}` must be one of {}, got '{got}'",
        listed.join(", ")
    ))
}

fn presets(name: &str) -> PyResult<&'static [&'static str]> {
    SCHEMAS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, p)| *p)
        .ok_or_else(|| {
            let names: Vec<&str> = SCHEMAS.iter().map(|(n, _)| *n).collect();
            unknown("name", name, &names)
        })
}

/// Calls `f` with the preset `preset` of the settings `name` (as a value and its specs).
fn with_preset<T>(
    name: &str,
    preset: Option<&str>,
    f: impl FnOnce(Value, Vec<FieldSpec>) -> PyResult<T>,
) -> PyResult<T> {
    let options = presets(name)?;
    let preset = preset.unwrap_or(options[0]);
    if !options.contains(&preset) {
        return Err(unknown("preset", preset, options));
    }
    match name {
        "env" => {
            let s = EnvSettings::preset(preset).map_err(to_py)?;
            f(s.to_map(), s.specs())
        }
        "params" => {
            let s = QuadParams::default();
            f(s.to_map(), s.specs())
        }
        "shield" => {
            let s = ShieldSettings::preset(preset).map_err(to_py)?;
            f(s.to_map(), s.specs())
        }
        _ => {
            let s = MpcSettings::for_mode(if preset == "paper" {
                MpcMode::Paper
            } else {
                MpcMode::Preview
            });
            f(s.to_map(), s.specs())
        }
    }
}

/// `_core.settings_schema(name, preset=None)`: the declared fields of the settings `name`
/// ("env", "params", "shield", "mpc"), each a dict with `key`, `type`, `default` (the preset's),
/// `range`, `doc`, and for nested dicts `dict` and `fields`.
#[pyfunction]
#[pyo3(signature = (name, preset=None))]
pub fn settings_schema<'py>(
    py: Python<'py>,
    name: &str,
    preset: Option<&str>,
) -> PyResult<Bound<'py, PyList>> {
    with_preset(name, preset, |_, specs| specs_list(py, &specs))
}

/// `_core.settings_defaults(name, preset=None)`: the settings `name` of a preset as a dict.
#[pyfunction]
#[pyo3(signature = (name, preset=None))]
pub fn settings_defaults<'py>(
    py: Python<'py>,
    name: &str,
    preset: Option<&str>,
) -> PyResult<Bound<'py, PyAny>> {
    with_preset(name, preset, |v, _| to_object(py, &v))
}

/// `_core.resolve_settings(name, settings=None, preset=None)`: the settings `name` of a preset
/// with the keys of `settings` applied and checked, as a dict (every key, defaults filled in).
/// Errors follow the engine's rule (`UnknownSettingError`, `TypeError`, `ValueError`).
#[pyfunction]
#[pyo3(signature = (name, settings=None, preset=None))]
pub fn resolve_settings<'py>(
    py: Python<'py>,
    name: &str,
    settings: Option<&Bound<'py, PyAny>>,
    preset: Option<&str>,
) -> PyResult<Bound<'py, PyAny>> {
    let options = presets(name)?;
    let preset = preset.unwrap_or(options[0]);
    if !options.contains(&preset) {
        return Err(unknown("preset", preset, options));
    }
    let v = map_value(settings)?;
    let resolved = match name {
        "env" => EnvSettings::from_value(preset, &v).map(|s| s.to_map()),
        "params" => QuadParams::from_value_on(QuadParams::default(), "", &v).map(|s| s.to_map()),
        "shield" => ShieldSettings::from_value_on(
            ShieldSettings::preset(preset).map_err(to_py)?,
            "shield.",
            &v,
        )
        .map(|s| s.to_map()),
        _ => {
            let mut with_mode = v.clone();
            if let (Value::Map(items), true) = (&mut with_mode, v.get("mode").is_none()) {
                items.push(("mode".into(), Value::Str(preset.into())));
            }
            MpcSettings::from_value(&with_mode).map(|s| s.to_map())
        }
    };
    to_object(py, &resolved.map_err(to_py)?)
}

/// `_core.settings_presets()`: every declared settings name and its presets (default first).
#[pyfunction]
pub fn settings_presets<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, presets) in SCHEMAS {
        d.set_item(name, presets.to_vec())?;
    }
    Ok(d)
}

/// `_core.shield_defaults(preset="default")`: the shield settings of a preset as a dict.
#[pyfunction]
#[pyo3(signature = (preset="default"))]
pub fn shield_defaults<'py>(py: Python<'py>, preset: &str) -> PyResult<Bound<'py, PyAny>> {
    settings_defaults(py, "shield", Some(preset))
}
