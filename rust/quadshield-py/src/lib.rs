//! `quadshield._core`: thin PyO3 bindings of the engine. They convert, release the GIL and map
//! errors; all the math lives in the `quadshield` crate.

use pyo3::prelude::*;

mod batch;
mod convert;
mod errors;
mod extract;
mod model;
mod mpc;
mod shield;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<batch::PyBatch>()?;
    m.add_class::<shield::PyShield>()?;
    m.add_function(wrap_pyfunction!(shield::shield_defaults, m)?)?;
    m.add("SHIELD_SETTING_KEYS", shield::SHIELD_SETTING_KEYS.to_vec())?;
    m.add_class::<mpc::PyMpc>()?;
    m.add("MPC_SETTING_KEYS", mpc::MPC_SETTING_KEYS.to_vec())?;
    m.add_function(wrap_pyfunction!(model::step, m)?)?;
    m.add_function(wrap_pyfunction!(model::derivative, m)?)?;
    m.add_function(wrap_pyfunction!(model::control_affine, m)?)?;
    m.add_function(wrap_pyfunction!(model::resolve_params, m)?)?;
    m.add("STATE_DIM", quadshield::STATE_DIM)?;
    m.add("INPUT_DIM", quadshield::INPUT_DIM)?;
    m.add("SETTING_KEYS", convert::SETTING_KEYS.to_vec())?;
    m.add("PARAM_KEYS", convert::PARAM_KEYS.to_vec())?;
    Ok(())
}
