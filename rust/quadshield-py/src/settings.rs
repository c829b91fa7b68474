//! Settings across the boundary: Python dicts in, engine settings out (read and checked by the
//! engine's declarations), and the declarations themselves for the Python side (schemas, key
//! lists and defaults dicts), so that nothing about a setting is written twice.

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use quadshield::schema::dict_type_name;
use quadshield::{
    DisturbanceSettings, EnvSettings, Error, FieldSpec, MpcSettings, QuadParams, Settings,
    ShieldSettings, Value,
};

use crate::errors::BindResult;
use crate::value::{to_object, value_of};

/// The dict as a value (`None`: an empty dict).
pub fn map_value(d: Option<&Bound<'_, PyAny>>) -> PyResult<Value> {
    match d {
        Some(d) if !d.is_none() => value_of(d),
        _ => Ok(Value::Map(Vec::new())),
    }
}

/// Engine settings of `scenario` ("paper" or "obstacle_field") from a dict of keywords.
pub fn env_settings(scenario: &str, d: Option<&Bound<'_, PyAny>>) -> BindResult<EnvSettings> {
    Ok(EnvSettings::from_value(scenario, &map_value(d)?)?)
}

/// Shield settings from a dict; errors name the keys as `shield.<key>`.
pub fn shield_settings(d: Option<&Bound<'_, PyAny>>) -> BindResult<ShieldSettings> {
    Ok(ShieldSettings::from_value("shield.", &map_value(d)?)?)
}

/// MPC settings from a dict (the preset of its `mode`, then its keys).
pub fn mpc_settings(d: Option<&Bound<'_, PyAny>>) -> BindResult<MpcSettings> {
    Ok(MpcSettings::from_value(&map_value(d)?)?)
}

/// A vehicle's parameters from a dict (the paper's vehicle, then its keys; the motor limits
/// follow the mass unless given).
pub fn params(d: Option<&Bound<'_, PyAny>>) -> BindResult<QuadParams> {
    Ok(QuadParams::from_value_on(
        QuadParams::default(),
        "",
        &map_value(d)?,
    )?)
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

/// One of the declared settings structs, at one of its presets.
enum Declared {
    Env(Box<EnvSettings>),
    Params(QuadParams),
    Shield(ShieldSettings),
    Mpc(MpcSettings),
    Disturbance(DisturbanceSettings),
}

/// The declared settings by name, with their presets (the default first).
const NAMES: &[(&str, &[&str])] = &[
    ("env", EnvSettings::PRESETS),
    ("params", &["paper"]),
    ("shield", ShieldSettings::PRESETS),
    ("mpc", MpcSettings::PRESETS),
    ("disturbance", DisturbanceSettings::PRESETS),
];

impl Declared {
    /// The settings `name` at `preset` (its default preset when `None`).
    fn of(name: &str, preset: Option<&str>) -> BindResult<Self> {
        let presets = NAMES
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, p)| *p)
            .ok_or_else(|| {
                let names: Vec<&str> = NAMES.iter().map(|(n, _)| *n).collect();
                Error::invalid(
                    "name",
                    format!("expected one of {}, got '{name}'", names.join(", ")),
                )
            })?;
        let preset = preset.unwrap_or(presets[0]);
        if !presets.contains(&preset) {
            return Err(Error::invalid(
                "preset",
                format!(
                    "the presets of {name} are {}, got '{preset}'",
                    presets.join(", ")
                ),
            )
            .into());
        }
        Ok(match name {
            "env" => Declared::Env(Box::new(EnvSettings::preset(preset)?)),
            "params" => Declared::Params(QuadParams::default()),
            "shield" => Declared::Shield(ShieldSettings::preset(preset)?),
            "disturbance" => Declared::Disturbance(DisturbanceSettings::preset(preset)?),
            _ => Declared::Mpc(MpcSettings::preset(preset)?),
        })
    }

    fn specs(&self) -> Vec<FieldSpec> {
        match self {
            Declared::Env(s) => s.specs(),
            Declared::Params(s) => s.specs(),
            Declared::Shield(s) => s.specs(),
            Declared::Mpc(s) => s.specs(),
            Declared::Disturbance(s) => s.specs(),
        }
    }

    fn to_map(&self) -> Value {
        match self {
            Declared::Env(s) => s.to_map(),
            Declared::Params(s) => s.to_map(),
            Declared::Shield(s) => s.to_map(),
            Declared::Mpc(s) => s.to_map(),
            Declared::Disturbance(s) => s.to_map(),
        }
    }

    /// These settings with the keys of the map `v` applied, validated, as a map (an MPC `mode`
    /// in `v` chooses its own preset, as everywhere).
    fn resolve(self, v: &Value) -> quadshield::Result<Value> {
        Ok(match self {
            Declared::Env(s) => EnvSettings::from_value_on(*s, "", v)?.to_map(),
            Declared::Params(s) => QuadParams::from_value_on(s, "", v)?.to_map(),
            Declared::Shield(s) => ShieldSettings::from_value_on(s, "shield.", v)?.to_map(),
            Declared::Mpc(_) if v.get("mode").is_some() => MpcSettings::from_value(v)?.to_map(),
            Declared::Mpc(s) => MpcSettings::from_value_on(s, "", v)?.to_map(),
            Declared::Disturbance(s) => {
                DisturbanceSettings::from_value_on(s, "disturbance.", v)?.to_map()
            }
        })
    }

    /// The stub type of the dict (`_ShieldDict`).
    fn type_name(&self) -> String {
        let name = match self {
            Declared::Env(_) => EnvSettings::NAME,
            Declared::Params(_) => QuadParams::NAME,
            Declared::Shield(_) => ShieldSettings::NAME,
            Declared::Mpc(_) => MpcSettings::NAME,
            Declared::Disturbance(_) => DisturbanceSettings::NAME,
        };
        dict_type_name(name)
    }
}

/// `_core.settings_schema(name, preset=None)`: the declared fields of the settings `name`
/// ("env", "params", "shield", "mpc", "disturbance"), each a dict with `key`, `type`, `default` (the preset's),
/// `range`, `doc`, and for nested dicts `dict` and `fields`.
#[pyfunction]
#[pyo3(signature = (name, preset=None))]
pub fn settings_schema<'py>(
    py: Python<'py>,
    name: &str,
    preset: Option<&str>,
) -> PyResult<Bound<'py, PyList>> {
    specs_list(py, &Declared::of(name, preset)?.specs())
}

/// `_core.settings_defaults(name, preset=None)`: the settings `name` of a preset as a dict.
#[pyfunction]
#[pyo3(signature = (name, preset=None))]
pub fn settings_defaults<'py>(
    py: Python<'py>,
    name: &str,
    preset: Option<&str>,
) -> PyResult<Bound<'py, PyAny>> {
    to_object(py, &Declared::of(name, preset)?.to_map())
}

/// `_core.settings_type_name(name)`: the name of the typed dict of the settings `name` in
/// `_core.pyi` (the nested dicts' names are the `type` of their fields).
#[pyfunction]
pub fn settings_type_name(name: &str) -> PyResult<String> {
    Ok(Declared::of(name, None)?.type_name())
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
) -> BindResult<Bound<'py, PyAny>> {
    let resolved = Declared::of(name, preset)?.resolve(&map_value(settings)?)?;
    Ok(to_object(py, &resolved)?)
}

/// `_core.settings_presets()`: every declared settings name and its presets (default first).
#[pyfunction]
pub fn settings_presets<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, presets) in NAMES {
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
