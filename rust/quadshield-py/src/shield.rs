//! The shield in Python: `_core.Shield`, which filters given states and actions outside any
//! environment, and the shield's `info` columns (shared with `_core.Batch`). Converts, releases
//! the GIL and maps errors; the math lives in `quadshield::shield`.

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use quadshield::{
    EnvSettings, Error, Obstacles, Shield, ShieldReport, ShieldStatus, Sphere, World, INPUT_DIM,
    STATE_DIM,
};

use quadshield::shield::{Manoeuvre, SLACKS};

use crate::errors::BindResult;
use crate::settings::{map_value, shield_settings, to_dict};

/// The info keys of the relaxed problem's slacks, in `quadshield::shield::RowClass` order.
const SLACK_KEYS: [&str; SLACKS] = [
    "shield_slack",
    "shield_arena_slack",
    "shield_tilt_slack",
    "shield_rate_slack",
];

/// Every info key [`shield_info`] writes (`_core.SHIELD_INFO_KEYS`).
pub const INFO_KEYS: [&str; 15] = [
    "shield_intervened",
    "shield_correction",
    SLACK_KEYS[0],
    SLACK_KEYS[1],
    SLACK_KEYS[2],
    SLACK_KEYS[3],
    "shield_status",
    "barrier_min",
    "shield_manoeuvre",
    "shield_verify_steps",
    "shield_estimate",
    "shield_angular",
    "shield_mass",
    "shield_margin",
    "shield_push",
];

/// `{code: name}` of the shield's statuses (`_core.STATUS_NAMES`).
pub fn status_names(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    for s in ShieldStatus::ALL {
        d.set_item(s.code(), s.name())?;
    }
    Ok(d)
}

/// `{code: name}` of the backup manoeuvres (`_core.MANOEUVRE_NAMES`).
pub fn manoeuvre_names(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    for m in Manoeuvre::ALL {
        d.set_item(m.code(), m.name())?;
    }
    Ok(d)
}

/// Writes the shield columns of `items` into `info` (the names the envs use): one entry per item,
/// `report` picks its shield report.
pub fn shield_info<T>(
    py: Python<'_>,
    info: &Bound<'_, PyDict>,
    items: &[T],
    report: impl Fn(&T) -> &ShieldReport,
) -> PyResult<()> {
    let col = |f: &dyn Fn(&ShieldReport) -> f64| {
        PyArray1::from_iter(py, items.iter().map(|t| f(report(t))))
    };
    info.set_item(
        "shield_intervened",
        PyArray1::from_iter(py, items.iter().map(|t| report(t).intervened)),
    )?;
    info.set_item("shield_correction", col(&|r| r.correction))?;
    for (class, key) in SLACK_KEYS.iter().enumerate() {
        info.set_item(*key, col(&|r| r.slacks[class]))?;
    }
    info.set_item(
        "shield_status",
        PyArray1::from_iter(py, items.iter().map(|t| report(t).status.code())),
    )?;
    info.set_item("barrier_min", col(&|r| r.barrier_min))?;
    info.set_item("shield_margin", col(&|r| r.margin))?;
    info.set_item("shield_push", col(&|r| r.push))?;
    info.set_item("shield_mass", col(&|r| r.mass))?;
    let est: Vec<f64> = items.iter().flat_map(|t| report(t).estimate).collect();
    info.set_item(
        "shield_estimate",
        PyArray1::from_vec(py, est).reshape([items.len(), 3])?,
    )?;
    let ang: Vec<f64> = items.iter().flat_map(|t| report(t).angular).collect();
    info.set_item(
        "shield_angular",
        PyArray1::from_vec(py, ang).reshape([items.len(), 3])?,
    )?;
    info.set_item(
        "shield_manoeuvre",
        PyArray1::from_iter(
            py,
            items
                .iter()
                .map(|t| report(t).manoeuvre.map_or(-1i8, |m| m.code() as i8)),
        ),
    )?;
    info.set_item(
        "shield_verify_steps",
        PyArray1::from_iter(py, items.iter().map(|t| report(t).verify_steps)),
    )?;
    Ok(())
}

/// `_core.Shield`: the shield for given states and actions, outside any environment.
#[pyclass(module = "quadshield._core", name = "Shield")]
pub struct PyShield {
    shield: Shield,
    /// The world and the vehicle (`World::settings_from_value`); its obstacles are a list.
    env: EnvSettings,
}

impl PyShield {
    fn spheres(&self) -> &[Sphere] {
        match &self.env.obstacles {
            Obstacles::Fixed(spheres) => spheres,
            Obstacles::Random => &[],
        }
    }

    fn world(&self) -> World<'_> {
        World::of(&self.env, self.spheres())
    }
}

#[pymethods]
impl PyShield {
    /// `settings`: shield settings (a dict; the defaults when absent). `env`: the world and the
    /// vehicle (`obstacles`, `dt`, `ground_height`, `ceiling`, `arena_half_width`,
    /// `vehicle_radius` and the vehicle's parameters; the environments' defaults, no obstacles).
    #[new]
    #[pyo3(signature = (settings=None, env=None))]
    fn new(
        settings: Option<&Bound<'_, PyAny>>,
        env: Option<&Bound<'_, PyAny>>,
    ) -> BindResult<Self> {
        let shield = Shield::new(shield_settings(settings)?)?;
        let env = World::settings_from_value(&map_value(env)?)?;
        Ok(PyShield { shield, env })
    }

    /// Filters `actions` (N × 4, normalised) at `states` (N × 13): `(safe_actions, info)`.
    fn filter<'py>(
        &self,
        py: Python<'py>,
        states: PyReadonlyArray2<'py, f64>,
        actions: PyReadonlyArray2<'py, f64>,
    ) -> BindResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyDict>)> {
        let n = states.shape()[0];
        let shape = |a: &[usize]| format!("{a:?}");
        if states.shape()[1] != STATE_DIM {
            let got = shape(states.shape());
            return Err(Error::shape("state", format!("(N, {STATE_DIM})"), got).into());
        }
        if actions.shape() != [n, INPUT_DIM] {
            let got = shape(actions.shape());
            return Err(Error::shape("action", format!("({n}, {INPUT_DIM})"), got).into());
        }
        let safe = PyArray2::<f64>::zeros(py, [n, INPUT_DIM], false);
        let inputs = PyArray2::<f64>::zeros(py, [n, INPUT_DIM], false);
        let mut reports = vec![ShieldReport::default(); n];
        {
            let st = states.as_slice()?;
            let ac = actions.as_slice()?;
            let mut rw = safe.readwrite();
            let out = rw.as_slice_mut()?;
            let mut iw = inputs.readwrite();
            let inp = iw.as_slice_mut()?;
            let (shield, params, world) = (&self.shield, &self.env.params, self.world());
            let reports = &mut reports;
            py.detach(|| shield.filter_actions(params, &world, st, ac, out, inp, reports))?;
        }
        let info = PyDict::new(py);
        shield_info(py, &info, &reports, |r| r)?;
        info.set_item("applied_input", inputs)?;
        Ok((safe, info))
    }

    /// The settings as a dict.
    #[getter]
    fn settings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        to_dict(py, self.shield.settings())
    }

    /// The spheres: a list of `(center, radius)`.
    #[getter]
    fn obstacles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        PyList::new(
            py,
            self.spheres()
                .iter()
                .map(|s| ((s.center[0], s.center[1], s.center[2]), s.radius)),
        )
    }
}
