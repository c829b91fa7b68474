//! `_core.Mpc`: the engine's batched MPC on a `_core.Batch`. Converts settings and arrays,
//! releases the GIL, maps errors; the controller itself lives in `quadshield::mpc`.

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use quadshield::{Error, Mpc, MpcOutput, QpExport, SparseCsc, INPUT_DIM, STATE_DIM};

use crate::batch::PyBatch;
use crate::errors::BindResult;
use crate::settings::{mpc_settings, to_dict};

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
    fn new(settings: Option<&Bound<'_, PyDict>>, num_threads: Option<usize>) -> BindResult<Self> {
        let s = mpc_settings(settings.map(|d| d.as_any()))?;
        Ok(PyMpc {
            inner: Mpc::new(s, num_threads)?,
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
    ) -> BindResult<(
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray1<u8>>,
    )> {
        let b = batch.inner();
        let n = b.len();
        self.out.resize(n, MpcOutput::default());
        let (inner, out) = (&mut self.inner, &mut self.out);
        py.detach(|| inner.compute(b, out))?;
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
    ) -> BindResult<Bound<'py, PyDict>> {
        let x = match &state {
            Some(s) => {
                let s = s.as_slice()?;
                let x: [f64; STATE_DIM] = s.try_into().map_err(|_| {
                    Error::shape(
                        "state",
                        format!("({STATE_DIM},)"),
                        format!("({},)", s.len()),
                    )
                })?;
                Some(x)
            }
            None => None,
        };
        let b = batch.inner();
        let inner = &mut self.inner;
        let e = py.detach(|| inner.export_qp(b, index, x.as_ref(), time))?;
        Ok(export_to_dict(py, &e, self.inner.settings().horizon)?)
    }

    /// The resolved settings.
    #[getter]
    fn settings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        to_dict(py, self.inner.settings())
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
