//! `_core.Batch`: the engine's batch with NumPy in and out. Converts, releases the GIL, maps errors.

use numpy::{
    PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList, PyTuple, PyType};

use quadshield::{Autoreset, Batch, Error, Path, StepReport, INPUT_DIM, STATE_DIM};

use crate::errors::BindResult;
use crate::settings::{env_settings, params as params_of, shield_settings};
use crate::shield::shield_info;

fn autoreset_of(name: &str) -> BindResult<Autoreset> {
    match name {
        "next_step" => Ok(Autoreset::NextStep),
        "same_step" => Ok(Autoreset::SameStep),
        "disabled" => Ok(Autoreset::Disabled),
        other => Err(Error::invalid(
            "autoreset_mode",
            format!("expected 'next_step', 'same_step' or 'disabled', got '{other}'"),
        )
        .into()),
    }
}

/// N vehicles stepped in parallel. See `quadshield._core.pyi` for the documented surface.
#[pyclass(module = "quadshield._core", name = "Batch")]
pub struct PyBatch {
    inner: Batch,
    reports: Vec<StepReport>,
    /// Scratch for the final observations of SAME_STEP autoreset (copied out only when used).
    final_obs: Vec<f32>,
}

/// A fresh 1-D array filled from the reports.
fn column<'py, T: numpy::Element + Copy>(
    py: Python<'py>,
    reports: &[StepReport],
    f: impl Fn(&StepReport) -> T,
) -> Bound<'py, PyArray1<T>> {
    PyArray1::from_iter(py, reports.iter().map(f))
}

/// A fresh (N, 4) array filled from the reports.
fn rows<'py>(
    py: Python<'py>,
    reports: &[StepReport],
    f: impl Fn(&StepReport) -> &[f64; INPUT_DIM],
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    // SAFETY: every entry is written below before the array is returned.
    let out = unsafe { PyArray2::<f64>::new(py, [reports.len(), INPUT_DIM], false) };
    {
        let mut a = out.readwrite();
        for (row, rep) in a.as_slice_mut()?.chunks_mut(INPUT_DIM).zip(reports) {
            row.copy_from_slice(f(rep));
        }
    }
    Ok(out)
}

impl PyBatch {
    /// The engine batch, for other bindings (the MPC reads states, parameters and times from it).
    pub fn inner(&self) -> &Batch {
        &self.inner
    }

    /// Wraps an engine batch (its step scratch made afresh: nothing in it outlives a step).
    fn wrap(inner: Batch) -> Self {
        let n = inner.len();
        let final_obs = vec![0.0; n * inner.obs_dim()];
        PyBatch {
            inner,
            reports: vec![StepReport::default(); n],
            final_obs,
        }
    }
}

impl PyBatch {
    /// Vehicle `index`, or the error of an index past the last one.
    fn vehicle(&self, index: usize) -> BindResult<&quadshield::Vehicle> {
        let len = self.inner.len();
        self.inner.vehicles().get(index).ok_or_else(|| {
            Error::invalid(
                "index",
                format!("expected an index below {len}, got {index}"),
            )
            .into()
        })
    }
}

#[pymethods]
impl PyBatch {
    #[new]
    #[pyo3(signature = (num_envs, scenario, settings, autoreset_mode="next_step", num_threads=None, shield=None))]
    fn new(
        num_envs: usize,
        scenario: &str,
        settings: &Bound<'_, PyDict>,
        autoreset_mode: &str,
        num_threads: Option<usize>,
        shield: Option<&Bound<'_, PyDict>>,
    ) -> BindResult<Self> {
        let s = env_settings(scenario, Some(settings.as_any()))?;
        let mut inner = Batch::new(s, num_envs, autoreset_of(autoreset_mode)?, num_threads)?;
        if let Some(d) = shield {
            inner.set_shield(Some(shield_settings(Some(d.as_any()))?))?;
        }
        Ok(PyBatch::wrap(inner))
    }

    /// Everything the batch's future depends on, as bytes (the engine's snapshot format).
    fn snapshot<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        let inner = &self.inner;
        let bytes = py.detach(|| inner.to_bytes());
        PyBytes::new(py, &bytes)
    }

    /// The batch of bytes from `snapshot()`; a blob of another format version or layout, or a
    /// damaged one, raises ValueError saying what is wrong.
    #[classmethod]
    fn from_snapshot(
        _cls: &Bound<'_, PyType>,
        py: Python<'_>,
        snapshot: &[u8],
    ) -> BindResult<Self> {
        let inner = py.detach(|| Batch::from_bytes(snapshot))?;
        Ok(PyBatch::wrap(inner))
    }

    /// Pickling: `Batch.from_snapshot(snapshot())`.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let restore = py.get_type::<PyBatch>().getattr("from_snapshot")?;
        let args = PyTuple::new(py, [self.snapshot(py)])?;
        PyTuple::new(py, [restore, args.into_any()])
    }

    /// A copy that continues as the batch would (a batch has nothing to share: a shallow copy
    /// is a full one).
    fn __copy__(&self) -> BindResult<Self> {
        Ok(PyBatch::wrap(Batch::from_snapshot(self.inner.snapshot())?))
    }

    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> BindResult<Self> {
        self.__copy__()
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.inner.len()
    }

    #[getter]
    fn obs_dim(&self) -> usize {
        self.inner.obs_dim()
    }

    #[getter]
    fn dt(&self) -> f64 {
        self.inner.settings().dt
    }

    #[getter]
    fn max_steps(&self) -> usize {
        self.inner.settings().max_steps
    }

    /// Every env setting of the batch, resolved (the preset with the given keys), as a dict.
    #[getter]
    fn settings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        crate::settings::to_dict(py, self.inner.settings())
    }

    /// What an action is: "motors" or "ctbr".
    #[getter]
    fn action_mode(&self) -> &'static str {
        self.inner.settings().action.action_mode.name()
    }

    /// Resets (all, or the vehicles where `mask`), returns the observations of all vehicles.
    #[pyo3(signature = (seeds=None, states=None, mask=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seeds: Option<PyReadonlyArray1<'py, u64>>,
        states: Option<PyReadonlyArray2<'py, f64>>,
        mask: Option<PyReadonlyArray1<'py, bool>>,
    ) -> BindResult<Bound<'py, PyArray2<f32>>> {
        let n = self.inner.len();
        let obs = PyArray2::<f32>::zeros(py, [n, self.inner.obs_dim()], false);
        {
            let mut obs_rw = obs.readwrite();
            let obs_s = obs_rw.as_slice_mut()?;
            let seeds_s = seeds.as_ref().map(|s| s.as_slice()).transpose()?;
            let states_s = states.as_ref().map(|s| s.as_slice()).transpose()?;
            let mask_s = mask.as_ref().map(|s| s.as_slice()).transpose()?;
            let inner = &mut self.inner;
            py.detach(|| inner.reset(seeds_s, states_s, mask_s, obs_s))?;
        }
        Ok(obs)
    }

    /// Steps all vehicles: returns `(obs, reward, terminated, truncated, info)` with fresh arrays.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f32>,
    ) -> BindResult<Bound<'py, PyAny>> {
        let n = self.inner.len();
        let d = self.inner.obs_dim();
        let shape = actions.shape();
        if shape != [n, INPUT_DIM] {
            return Err(Error::shape(
                "action",
                format!("({n}, {INPUT_DIM})"),
                format!("{shape:?}"),
            )
            .into());
        }
        // SAFETY: the engine writes every entry of `obs` before it is returned (and on an error
        // the array is dropped unseen).
        let obs = unsafe { PyArray2::<f32>::new(py, [n, d], false) };
        {
            let act = actions.as_slice()?;
            let mut obs_rw = obs.readwrite();
            let obs_s = obs_rw.as_slice_mut()?;
            let inner = &mut self.inner;
            let reports = &mut self.reports;
            let final_obs = &mut self.final_obs;
            py.detach(|| inner.step(act, obs_s, reports, final_obs))?;
        }
        let r = &self.reports;
        let info = PyDict::new(py);
        info.set_item("cost", column(py, r, |x| x.cost))?;
        info.set_item("collision", column(py, r, |x| x.collision))?;
        info.set_item("ground_contact", column(py, r, |x| x.ground_contact))?;
        info.set_item("out_of_bounds", column(py, r, |x| x.out_of_bounds))?;
        info.set_item("diverged", column(py, r, |x| x.diverged))?;
        info.set_item("off_track", column(py, r, |x| x.off_track))?;
        info.set_item("tracking_error", column(py, r, |x| x.tracking_error))?;
        info.set_item("min_distance", column(py, r, |x| x.min_distance))?;
        info.set_item("was_reset", column(py, r, |x| x.was_reset))?;
        // The airspace columns only when vehicles share one (alone: never a collision, +inf).
        if self.inner.settings().airspace_size > 1 {
            info.set_item("vehicle_collision", column(py, r, |x| x.vehicle_collision))?;
            info.set_item("min_separation", column(py, r, |x| x.min_separation))?;
        }
        // The shield columns only when there is a shield (they would be all zeros otherwise).
        if self.inner.shield().is_some() {
            shield_info(py, &info, r, |x| &x.shield)?;
            info.set_item("barrier_true", column(py, r, |x| x.barrier_true))?;
        }
        info.set_item("applied_input", rows(py, r, |x| &x.applied_input)?)?;
        info.set_item("applied_action", rows(py, r, |x| &x.applied_action)?)?;
        if r.iter().any(|x| x.has_final) {
            // The rows of vehicles without a final observation are zeros (not what an earlier
            // step left there: the outputs depend on this step alone).
            for (row, rep) in self.final_obs.chunks_mut(d).zip(r) {
                if !rep.has_final {
                    row.fill(0.0);
                }
            }
            let fo = PyArray1::from_slice(py, &self.final_obs).reshape([n, d])?;
            info.set_item("final_obs", fo)?;
            info.set_item("has_final", column(py, r, |x| x.has_final))?;
        }
        let out = (
            obs,
            column(py, r, |x| x.reward),
            column(py, r, |x| x.terminated),
            column(py, r, |x| x.truncated),
            info,
        );
        Ok(out.into_pyobject(py)?.into_any())
    }

    /// The states, shape (N, 13), a fresh copy.
    #[getter]
    fn states<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let out = PyArray2::<f64>::zeros(py, [self.inner.len(), STATE_DIM], false);
        self.inner.write_states(out.readwrite().as_slice_mut()?);
        Ok(out)
    }

    /// Control steps taken in the current episode, shape (N,).
    #[getter]
    fn episode_steps<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u64>> {
        PyArray1::from_iter(py, self.inner.vehicles().iter().map(|v| v.steps as u64))
    }

    /// Vehicle `index`'s obstacles this episode: a list of `(center, radius)`.
    fn obstacles<'py>(&self, py: Python<'py>, index: usize) -> BindResult<Bound<'py, PyList>> {
        let v = self.vehicle(index)?;
        Ok(PyList::new(
            py,
            v.obstacles
                .iter()
                .map(|s| ((s.center[0], s.center[1], s.center[2]), s.radius)),
        )?)
    }

    /// Vehicle `index`'s physical parameters as a dict.
    fn params<'py>(&self, py: Python<'py>, index: usize) -> BindResult<Bound<'py, PyDict>> {
        Ok(crate::settings::to_dict(py, &self.vehicle(index)?.params)?)
    }

    /// Gives vehicle `index` its own parameters (a dict as for `params=`; absent keys are the
    /// paper's, motor limits follow the mass unless given). Kept across resets.
    fn set_params(&mut self, index: usize, params: &Bound<'_, PyDict>) -> BindResult<()> {
        let p = params_of(Some(params.as_any()))?;
        Ok(self.inner.set_params(index, p)?)
    }

    /// Vehicle `index`'s reference position and velocity (world frame) at time `t` (s): two
    /// tuples of 3.
    #[pyo3(signature = (t, index = 0))]
    fn reference(&self, t: f64, index: usize) -> BindResult<([f64; 3], [f64; 3])> {
        let r = &self.vehicle(index)?.reference;
        Ok((r.position(t), r.velocity(t)))
    }
}
