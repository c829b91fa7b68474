//! Model functions for tests and tools: one step, the derivative and the control-affine split.

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use quadshield::{model, State, INPUT_DIM, STATE_DIM};

use crate::settings::{params as params_of, to_dict};

fn state_of(x: &PyReadonlyArray1<'_, f64>) -> PyResult<State> {
    let s = x.as_slice()?;
    s.try_into().map_err(|_| {
        PyValueError::new_err(format!("`state` must have shape (13,), got ({},)", s.len()))
    })
}

fn input_of(u: &PyReadonlyArray1<'_, f64>) -> PyResult<[f64; INPUT_DIM]> {
    let s = u.as_slice()?;
    s.try_into().map_err(|_| {
        PyValueError::new_err(format!("`input` must have shape (4,), got ({},)", s.len()))
    })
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
    if !(dt.is_finite() && dt > 0.0) {
        return Err(PyValueError::new_err(format!("`dt` must be > 0, got {dt}")));
    }
    if !(1..=1000).contains(&substeps) {
        return Err(PyValueError::new_err(format!(
            "`substeps` must be an integer in 1..=1000, got {substeps}"
        )));
    }
    let y = model::step(
        &p,
        &state_of(&state)?,
        &input_of(&input)?,
        dt,
        substeps as usize,
    );
    Ok(PyArray1::from_slice(py, &y))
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
