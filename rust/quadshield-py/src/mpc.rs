//! `_core.Mpc`: the engine's batched MPC on a `_core.Batch`. Converts settings and arrays,
//! releases the GIL, maps errors; the controller itself lives in `quadshield::mpc`.

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyString};

use quadshield::{
    Mpc, MpcMode, MpcOutput, MpcSettings, QpExport, SparseCsc, TerminalCost, INPUT_DIM, STATE_DIM,
};

use crate::batch::PyBatch;
use crate::errors::to_py;
use crate::extract::{bool_of, choice_of, f64_of, i64_of, key_of, type_err, vec_of};

/// Keys understood by [`mpc_settings_from_dict`].
pub const MPC_SETTING_KEYS: &[&str] = &[
    "mode",
    "horizon",
    "q_diag",
    "q_scale",
    "r_diag",
    "terminal",
    "max_iter",
    "tolerance",
    "unconstrained_first",
];

/// A number (broadcast) or a sequence of exactly `N` numbers.
fn reals<const N: usize>(key: &str, v: &Bound<'_, PyAny>) -> PyResult<[f64; N]> {
    if !v.is_instance_of::<PyString>() && !v.is_instance_of::<PyBool>() {
        if let Ok(x) = v.extract::<f64>() {
            return Ok([x; N]);
        }
    }
    vec_of::<N>(key, v).map_err(|e| {
        if e.is_instance_of::<pyo3::exceptions::PyTypeError>(v.py()) {
            type_err(key, &format!("a number or a sequence of {N} numbers"), v)
        } else {
            e
        }
    })
}

fn mode_of(v: &Bound<'_, PyAny>) -> PyResult<MpcMode> {
    match choice_of("mode", v, &["paper", "preview"])? {
        "paper" => Ok(MpcMode::Paper),
        _ => Ok(MpcMode::Preview),
    }
}

fn mode_name(m: MpcMode) -> &'static str {
    match m {
        MpcMode::Paper => "paper",
        MpcMode::Preview => "preview",
    }
}

/// MPC settings from a dict: `mode` chooses the preset (default "preview"), the other keys of
/// [`MPC_SETTING_KEYS`] override it. A value of the wrong type is a `TypeError`, an unknown key or
/// a value out of range a `ValueError`, naming the key.
pub fn mpc_settings_from_dict(d: Option<&Bound<'_, PyDict>>) -> PyResult<MpcSettings> {
    let mode = match d.map(|d| d.get_item("mode")).transpose()?.flatten() {
        Some(v) => mode_of(&v)?,
        None => MpcMode::Preview,
    };
    let mut s = MpcSettings::for_mode(mode);
    if let Some(d) = d {
        for (k, v) in d.iter() {
            let key = key_of("mpc", &k)?;
            let at_least_one = |n: i64| {
                if n >= 1 {
                    Ok(n)
                } else {
                    Err(PyValueError::new_err(format!(
                        "`{key}` must be an integer >= 1, got {n}"
                    )))
                }
            };
            match key.as_str() {
                "mode" => {}
                "horizon" => s.horizon = at_least_one(i64_of(&key, &v)?)? as usize,
                "q_diag" => s.q_diag = reals::<12>(&key, &v)?,
                "q_scale" => s.q_scale = f64_of(&key, &v)?,
                "r_diag" => s.r_diag = reals::<4>(&key, &v)?,
                "terminal" => {
                    s.terminal = if v.is_instance_of::<PyString>() {
                        choice_of(&key, &v, &["riccati"])?;
                        TerminalCost::Riccati
                    } else {
                        TerminalCost::StageMultiple(f64_of(&key, &v).map_err(|_| {
                            type_err(&key, "'riccati' or a multiple of Q (a number)", &v)
                        })?)
                    }
                }
                "max_iter" => {
                    let m = at_least_one(i64_of(&key, &v)?)?;
                    s.max_iter = u32::try_from(m)
                        .map_err(|_| PyValueError::new_err(format!("`{key}` is too large: {m}")))?;
                }
                "tolerance" => s.tolerance = f64_of(&key, &v)?,
                "unconstrained_first" => s.unconstrained_first = bool_of(&key, &v)?,
                _ => {
                    return Err(PyValueError::new_err(format!(
                        "unknown MPC setting `{key}`; expected one of {}",
                        MPC_SETTING_KEYS.join(", ")
                    )))
                }
            }
        }
    }
    s.validate().map_err(to_py)?;
    Ok(s)
}

fn settings_to_dict<'py>(py: Python<'py>, s: &MpcSettings) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("mode", mode_name(s.mode))?;
    d.set_item("horizon", s.horizon)?;
    d.set_item("q_diag", s.q_diag.to_vec())?;
    d.set_item("q_scale", s.q_scale)?;
    d.set_item("r_diag", s.r_diag.to_vec())?;
    match s.terminal {
        TerminalCost::Riccati => d.set_item("terminal", "riccati")?,
        TerminalCost::StageMultiple(f) => d.set_item("terminal", f)?,
    }
    d.set_item("max_iter", s.max_iter)?;
    d.set_item("tolerance", s.tolerance)?;
    d.set_item("unconstrained_first", s.unconstrained_first)?;
    Ok(d)
}

fn put_csc(d: &Bound<'_, PyDict>, name: &str, m: &SparseCsc) -> PyResult<()> {
    let py = d.py();
    d.set_item(format!("{name}_data"), PyArray1::from_slice(py, &m.nzval))?;
    let idx: Vec<i64> = m.rowval.iter().map(|&v| v as i64).collect();
    let ptr: Vec<i64> = m.colptr.iter().map(|&v| v as i64).collect();
    d.set_item(format!("{name}_indices"), PyArray1::from_vec(py, idx))?;
    d.set_item(format!("{name}_indptr"), PyArray1::from_vec(py, ptr))?;
    d.set_item(format!("{name}_shape"), (m.nrows, m.ncols))?;
    Ok(())
}

fn export_to_dict<'py>(
    py: Python<'py>,
    e: &QpExport,
    horizon: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    put_csc(&d, "P", &e.p)?;
    put_csc(&d, "A", &e.a)?;
    d.set_item("q", PyArray1::from_slice(py, &e.q))?;
    d.set_item("b", PyArray1::from_slice(py, &e.b))?;
    d.set_item("zero_rows", e.zero_rows)?;
    d.set_item("nonneg_rows", e.nonneg_rows)?;
    d.set_item("z", PyArray1::from_slice(py, &e.primal))?;
    d.set_item("y", PyArray1::from_slice(py, &e.dual))?;
    d.set_item("s", PyArray1::from_slice(py, &e.slack))?;
    d.set_item("u_hover", e.u_hover)?;
    d.set_item("horizon", horizon)?;
    d.set_item("input", PyArray1::from_slice(py, &e.output.input))?;
    d.set_item("status", e.output.status.code())?;
    d.set_item("iterations", e.output.iterations)?;
    d.set_item("used_clarabel", e.output.used_clarabel)?;
    d.set_item("clarabel_status", e.clarabel_status.code())?;
    d.set_item("clarabel_iterations", e.clarabel_iterations)?;
    Ok(d)
}

/// The batched MPC. See `quadshield._core.pyi` for the documented surface.
#[pyclass(module = "quadshield._core", name = "Mpc")]
pub struct PyMpc {
    inner: Mpc,
    out: Vec<MpcOutput>,
}

#[pymethods]
impl PyMpc {
    #[new]
    #[pyo3(signature = (settings=None, num_threads=None))]
    fn new(settings: Option<&Bound<'_, PyDict>>, num_threads: Option<usize>) -> PyResult<Self> {
        let s = mpc_settings_from_dict(settings)?;
        Ok(PyMpc {
            inner: Mpc::new(s, num_threads).map_err(to_py)?,
            out: Vec::new(),
        })
    }

    /// Solves for every vehicle of `batch`: `(inputs (N, 4) float64, actions (N, 4) float32,
    /// status (N,) uint8)`.
    #[allow(clippy::type_complexity)]
    fn compute<'py>(
        &mut self,
        py: Python<'py>,
        batch: PyRef<'py, PyBatch>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray1<u8>>,
    )> {
        let b = batch.inner();
        let n = b.len();
        self.out.resize(n, MpcOutput::default());
        let (inner, out) = (&mut self.inner, &mut self.out);
        py.detach(|| inner.compute(b, out)).map_err(to_py)?;
        let mut inputs = Vec::with_capacity(n * INPUT_DIM);
        let mut actions = Vec::with_capacity(n * INPUT_DIM);
        for (o, v) in self.out.iter().zip(b.vehicles()) {
            inputs.extend_from_slice(&o.input);
            actions.extend_from_slice(&o.action(&v.params));
        }
        Ok((
            PyArray1::from_vec(py, inputs).reshape([n, INPUT_DIM])?,
            PyArray1::from_vec(py, actions).reshape([n, INPUT_DIM])?,
            PyArray1::from_iter(py, self.out.iter().map(|o| o.status.code())),
        ))
    }

    /// The QP of vehicle `index` (optionally at another `state` (13,) and `time`), as the engine
    /// solves it, with the engine's solution: a dict of arrays (see the `.pyi`).
    #[pyo3(signature = (batch, index=0, state=None, time=None))]
    fn export_qp<'py>(
        &mut self,
        py: Python<'py>,
        batch: PyRef<'py, PyBatch>,
        index: usize,
        state: Option<PyReadonlyArray1<'py, f64>>,
        time: Option<f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let x = match &state {
            Some(s) => {
                let s = s.as_slice()?;
                let x: [f64; STATE_DIM] = s.try_into().map_err(|_| {
                    PyValueError::new_err(format!(
                        "`state` must have shape ({STATE_DIM},), got ({},)",
                        s.len()
                    ))
                })?;
                Some(x)
            }
            None => None,
        };
        let b = batch.inner();
        let inner = &mut self.inner;
        let e = py
            .detach(|| inner.export_qp(b, index, x.as_ref(), time))
            .map_err(to_py)?;
        export_to_dict(py, &e, self.inner.settings().horizon)
    }

    /// The resolved settings.
    #[getter]
    fn settings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        settings_to_dict(py, self.inner.settings())
    }

    /// Solves attempted since creation or `reset_stats()`.
    #[getter]
    fn solves(&self) -> u64 {
        self.inner.stats().solves
    }

    /// Solves that did not end `Solved` (each applied the fallback).
    #[getter]
    fn not_solved(&self) -> u64 {
        self.inner.stats().not_solved
    }

    /// Solves where Clarabel ran (the others were the unconstrained optimum).
    #[getter]
    fn clarabel_solves(&self) -> u64 {
        self.inner.stats().clarabel_solves
    }

    /// Clarabel iterations per vehicle of the last `compute` (0 where it did not run), (N,).
    #[getter]
    fn last_iterations<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u32>> {
        PyArray1::from_iter(py, self.out.iter().map(|o| o.iterations))
    }

    #[getter]
    fn num_threads(&self) -> usize {
        self.inner.num_threads()
    }

    fn reset_stats(&mut self) {
        self.inner.reset_stats();
    }
}
