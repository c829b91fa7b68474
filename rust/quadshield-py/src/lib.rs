//! `quadshield._core`: thin PyO3 bindings of the engine. They convert, release the GIL and map
//! errors; all the math and every settings rule live in the `quadshield` crate.

use pyo3::prelude::*;

mod batch;
mod errors;
mod model;
mod mpc;
mod settings;
mod shield;
mod value;

use quadshield::{EnvSettings, MpcSettings, QuadParams, Settings, ShieldSettings};

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    // The one declaration of the version is the workspace's Cargo.toml; maturin gives it to the
    // package metadata and this to `quadshield.__version__`.
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<batch::PyBatch>()?;
    m.add_class::<shield::PyShield>()?;
    m.add_class::<mpc::PyMpc>()?;
    m.add_function(wrap_pyfunction!(model::step, m)?)?;
    m.add_function(wrap_pyfunction!(model::step_forced, m)?)?;
    m.add_function(wrap_pyfunction!(model::derivative, m)?)?;
    m.add_function(wrap_pyfunction!(model::control_affine, m)?)?;
    m.add_function(wrap_pyfunction!(model::resolve_params, m)?)?;
    m.add_function(wrap_pyfunction!(settings::settings_schema, m)?)?;
    m.add_function(wrap_pyfunction!(settings::settings_defaults, m)?)?;
    m.add_function(wrap_pyfunction!(settings::settings_presets, m)?)?;
    m.add_function(wrap_pyfunction!(settings::resolve_settings, m)?)?;
    m.add_function(wrap_pyfunction!(settings::settings_type_name, m)?)?;
    m.add_function(wrap_pyfunction!(settings::shield_defaults, m)?)?;
    m.add("UnknownSettingError", errors::unknown_setting_type(py)?)?;
    m.add("STATE_DIM", quadshield::STATE_DIM)?;
    m.add("INPUT_DIM", quadshield::INPUT_DIM)?;
    m.add("SETTING_KEYS", EnvSettings::keys())?;
    m.add("PARAM_KEYS", QuadParams::keys())?;
    m.add(
        "RENAMED_SETTINGS",
        <EnvSettings as quadshield::schema::SettingsCheck>::renamed().to_vec(),
    )?;
    m.add("SHIELD_SETTING_KEYS", ShieldSettings::keys())?;
    m.add("MPC_SETTING_KEYS", MpcSettings::keys())?;
    m.add("SHIELD_INFO_KEYS", shield::INFO_KEYS.to_vec())?;
    m.add("STATUS_NAMES", shield::status_names(py)?)?;
    m.add("MANOEUVRE_NAMES", shield::manoeuvre_names(py)?)?;
    Ok(())
}
