//! Model functions for tests and tools: one step (plain or forced), the derivative and the
//! control-affine split.

use numpy::{AllowTypeChange, PyArray1, PyArray2, PyArrayLike1, PyArrayMethods, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use quadshield::model::Forcing;
use quadshield::{
    model, DisturbanceSettings, EnvSettings, Error, Settings, State, Value, INPUT_DIM, STATE_DIM,
};

use crate::errors::BindResult;

use crate::settings::{params as params_of, to_dict};

fn state_of(x: &PyReadonlyArray1<'_, f64>) -> BindResult<State> {
    let s = x.as_slice()?;
    Ok(s.try_into()
        .map_err(|_| Error::shape("state", "(13,)", format!("({},)", s.len())))?)
}

fn input_of(u: &PyReadonlyArray1<'_, f64>) -> BindResult<[f64; INPUT_DIM]> {
    let s = u.as_slice()?;
    Ok(s.try_into()
        .map_err(|_| Error::shape("input", "(4,)", format!("({},)", s.len())))?)
}

/// The entries of the argument `name`, which must have shape (N,) and finite entries.
fn finite_vector<const N: usize>(name: &str, s: &[f64]) -> BindResult<[f64; N]> {
    let v: [f64; N] = s
        .try_into()
        .map_err(|_| Error::shape(name, format!("({N},)"), format!("({},)", s.len())))?;
    if let Some(bad) = v.iter().find(|e| !e.is_finite()) {
        return Err(Error::invalid(name, format!("expected finite entries, got {bad}")).into());
    }
    Ok(v)
}

/// `dt` and `substeps`, checked by the environment's declarations (as for every batch).
fn period(dt: f64, substeps: i64) -> BindResult<(f64, usize)> {
    let mut s = EnvSettings::default();
    s.set("", "dt", &Value::Float(dt))?;
    s.set("", "substeps", &Value::Int(substeps))?;
    s.validate()?;
    Ok((s.dt, s.substeps))
}

/// The drag and the motors' time constant, checked by the disturbance's declarations.
fn plant(drag: [f64; 3], motor_time_constant: f64) -> BindResult<()> {
    let mut d = DisturbanceSettings::default();
    d.set(
        "",
        "drag",
        &Value::List(drag.iter().map(|x| Value::Float(*x)).collect()),
    )?;
    d.set(
        "",
        "motor_time_constant",
        &Value::Float(motor_time_constant),
    )?;
    Ok(d.validate()?)
}

/// The parameters the engine uses for `params` (defaults filled in, limits derived).
#[pyfunction]
#[pyo3(signature = (params=None))]
pub fn resolve_params<'py>(
    py: Python<'py>,
    params: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    to_dict(py, &params_of(params.map(|d| d.as_any()))?)
}

/// One control period: `substeps` RK4 steps of `dt / substeps` with `input` held.
#[pyfunction]
#[pyo3(signature = (state, input, dt=0.05, substeps=1, params=None))]
pub fn step<'py>(
    py: Python<'py>,
    state: PyReadonlyArray1<'py, f64>,
    input: PyReadonlyArray1<'py, f64>,
    dt: f64,
    substeps: i64,
    params: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let p = params_of(params.map(|d| d.as_any()))?;
    let (dt, substeps) = period(dt, substeps)?;
    let y = model::step(&p, &state_of(&state)?, &input_of(&input)?, dt, substeps);
    Ok(PyArray1::from_slice(py, &y))
}

/// `(state (13,), motors (4,))` after a forced step.
type StateAndMotors<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// One forced control period (`model::step_forced`): the plant's drag against the air, an
/// external acceleration, first-order motors in state `motors` and per-motor thrust gains, with
/// the command `input` held. Returns the state and the motors' state after `dt`.
#[pyfunction]
#[pyo3(signature = (
    state, motors, input, *, drag=None, air=None, accel=None, motor_time_constant=0.0,
    thrust_gain=None, dt=0.05, substeps=1, params=None
))]
#[allow(clippy::too_many_arguments)] // the keywords of the Python function, one per field
pub fn step_forced<'py>(
    py: Python<'py>,
    state: PyReadonlyArray1<'py, f64>,
    motors: PyReadonlyArray1<'py, f64>,
    input: PyReadonlyArray1<'py, f64>,
    drag: Option<PyArrayLike1<'py, f64, AllowTypeChange>>,
    air: Option<PyArrayLike1<'py, f64, AllowTypeChange>>,
    accel: Option<PyArrayLike1<'py, f64, AllowTypeChange>>,
    motor_time_constant: f64,
    thrust_gain: Option<PyArrayLike1<'py, f64, AllowTypeChange>>,
    dt: f64,
    substeps: i64,
    params: Option<&Bound<'py, PyDict>>,
) -> PyResult<StateAndMotors<'py>> {
    let p = params_of(params.map(|d| d.as_any()))?;
    let (dt, substeps) = period(dt, substeps)?;
    let x: State = finite_vector("state", state.as_slice()?)?;
    let m: [f64; INPUT_DIM] = finite_vector("motors", motors.as_slice()?)?;
    let u: [f64; INPUT_DIM] = finite_vector("input", input.as_slice()?)?;
    let mut f = Forcing::NONE;
    for (name, arg, field) in [
        ("drag", &drag, &mut f.drag),
        ("air", &air, &mut f.air),
        ("accel", &accel, &mut f.accel),
    ] {
        if let Some(a) = arg {
            *field = finite_vector(name, a.as_slice()?)?;
        }
    }
    if let Some(a) = &thrust_gain {
        f.thrust_gain = finite_vector("thrust_gain", a.as_slice()?)?;
    }
    plant(f.drag, motor_time_constant)?;
    f.motor_time_constant = motor_time_constant;
    let (y, m) = model::step_forced(&p, &x, &m, &u, &f, dt, substeps);
    Ok((PyArray1::from_slice(py, &y), PyArray1::from_slice(py, &m)))
}

/// The vector field ẋ = f(x) + g(x) u.
#[pyfunction]
#[pyo3(signature = (state, input, params=None))]
pub fn derivative<'py>(
    py: Python<'py>,
    state: PyReadonlyArray1<'py, f64>,
    input: PyReadonlyArray1<'py, f64>,
    params: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let p = params_of(params.map(|d| d.as_any()))?;
    let y = model::derivative(&p, &state_of(&state)?, &input_of(&input)?);
    Ok(PyArray1::from_slice(py, &y))
}

/// `(f (13,), g (13, 4))`.
type DriftAndInput<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>);

/// The control-affine split: `(f (13,), g (13, 4))`.
#[pyfunction]
#[pyo3(signature = (state, params=None))]
pub fn control_affine<'py>(
    py: Python<'py>,
    state: PyReadonlyArray1<'py, f64>,
    params: Option<&Bound<'py, PyDict>>,
) -> PyResult<DriftAndInput<'py>> {
    let p = params_of(params.map(|d| d.as_any()))?;
    let (f, g) = model::control_affine(&p, &state_of(&state)?);
    let ga = PyArray2::<f64>::zeros(py, [STATE_DIM, INPUT_DIM], false);
    {
        let mut w = ga.readwrite();
        for (row, gr) in w.as_slice_mut()?.chunks_mut(INPUT_DIM).zip(g.iter()) {
            row.copy_from_slice(gr);
        }
    }
    Ok((PyArray1::from_slice(py, &f), ga))
}
