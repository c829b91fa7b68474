//! The shield in Python: the settings dict converter (used by `_core.Batch(shield=...)`) and
//! `_core.Shield`, which filters given states and actions outside any environment. Converts,
//! releases the GIL and maps errors; the math lives in `quadshield::shield`.

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use quadshield::{
    InfeasibleMode, Shield, ShieldReport, ShieldSettings, ShieldSolver, Sphere, World, INPUT_DIM,
    STATE_DIM,
};

use crate::convert::params_from_dict;
use crate::errors::to_py;
use crate::extract::{bool_of, choice_of, f64_of, key_of, optional_f64_of, vec_of};

/// The keys of a shield settings dict (`quadshield.ShieldSettings.to_dict()`).
pub const SHIELD_SETTING_KEYS: &[&str] = &[
    "solver",
    "sphere_gains",
    "sphere_margin",
    "ground",
    "plane_gains",
    "ground_margin",
    "ceiling",
    "walls",
    "arena_margin",
    "tilt_max",
    "tilt_gains",
    "rate_max",
    "yaw_rate_max",
    "lookahead_time",
    "slack_penalty",
    "attitude_slack_penalty",
    "on_infeasible",
    "intervention_tol",
];

/// The key as the user sees it in messages: `shield.<key>`.
fn qualified(key: &str) -> String {
    format!("shield.{key}")
}

/// Shield settings from a dict: absent keys keep the engine's defaults (`ShieldSettings::default`);
/// a value of the wrong type is a `TypeError`, an unknown key or a value out of range a
/// `ValueError`, naming the key (as `shield.<key>`).
pub fn shield_settings_from_dict(d: &Bound<'_, PyDict>) -> PyResult<ShieldSettings> {
    let mut s = ShieldSettings::default();
    for (k, v) in d.iter() {
        let key = key_of("shield", &k)?;
        let q = qualified(&key);
        match key.as_str() {
            "solver" => {
                s.solver = match choice_of(&q, &v, &["dense", "clarabel"])? {
                    "dense" => ShieldSolver::Dense,
                    _ => ShieldSolver::Clarabel,
                }
            }
            "sphere_gains" => s.sphere_gains = vec_of::<2>(&q, &v)?,
            "sphere_margin" => s.sphere_margin = f64_of(&q, &v)?,
            "ground" => s.ground = bool_of(&q, &v)?,
            "plane_gains" => s.plane_gains = vec_of::<2>(&q, &v)?,
            "ground_margin" => s.ground_margin = f64_of(&q, &v)?,
            "ceiling" => s.ceiling = bool_of(&q, &v)?,
            "walls" => s.walls = bool_of(&q, &v)?,
            "arena_margin" => s.arena_margin = f64_of(&q, &v)?,
            "tilt_max" => s.tilt_max = optional_f64_of(&q, &v)?,
            "tilt_gains" => s.tilt_gains = vec_of::<2>(&q, &v)?,
            "rate_max" => s.rate_max = optional_f64_of(&q, &v)?,
            "yaw_rate_max" => s.yaw_rate_max = optional_f64_of(&q, &v)?,
            "lookahead_time" => s.lookahead_time = f64_of(&q, &v)?,
            "slack_penalty" => s.slack_penalty = f64_of(&q, &v)?,
            "attitude_slack_penalty" => s.attitude_slack_penalty = f64_of(&q, &v)?,
            "on_infeasible" => {
                s.on_infeasible = match choice_of(&q, &v, &["relax", "backup"])? {
                    "relax" => InfeasibleMode::Relax,
                    _ => InfeasibleMode::Backup,
                }
            }
            "intervention_tol" => s.intervention_tol = f64_of(&q, &v)?,
            _ => {
                return Err(PyValueError::new_err(format!(
                    "unknown shield setting `{key}`; expected one of {}",
                    SHIELD_SETTING_KEYS.join(", ")
                )))
            }
        }
    }
    s.validate()
        .map_err(|e| PyValueError::new_err(format!("shield settings: {e}")))?;
    Ok(s)
}

/// The engine's default shield settings as a dict (the source of the Python defaults).
pub fn shield_settings_to_dict<'py>(
    py: Python<'py>,
    s: &ShieldSettings,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item(
        "solver",
        match s.solver {
            ShieldSolver::Dense => "dense",
            ShieldSolver::Clarabel => "clarabel",
        },
    )?;
    d.set_item("sphere_gains", s.sphere_gains.to_vec())?;
    d.set_item("sphere_margin", s.sphere_margin)?;
    d.set_item("ground", s.ground)?;
    d.set_item("plane_gains", s.plane_gains.to_vec())?;
    d.set_item("ground_margin", s.ground_margin)?;
    d.set_item("ceiling", s.ceiling)?;
    d.set_item("walls", s.walls)?;
    d.set_item("arena_margin", s.arena_margin)?;
    d.set_item("tilt_max", s.tilt_max)?;
    d.set_item("tilt_gains", s.tilt_gains.to_vec())?;
    d.set_item("rate_max", s.rate_max)?;
    d.set_item("yaw_rate_max", s.yaw_rate_max)?;
    d.set_item("lookahead_time", s.lookahead_time)?;
    d.set_item("slack_penalty", s.slack_penalty)?;
    d.set_item("attitude_slack_penalty", s.attitude_slack_penalty)?;
    d.set_item(
        "on_infeasible",
        match s.on_infeasible {
            InfeasibleMode::Relax => "relax",
            InfeasibleMode::Backup => "backup",
        },
    )?;
    d.set_item("intervention_tol", s.intervention_tol)?;
    Ok(d)
}

/// `_core.shield_defaults(preset="default")`: the engine's shield settings ("default" or "paper").
#[pyfunction]
#[pyo3(signature = (preset="default"))]
pub fn shield_defaults<'py>(py: Python<'py>, preset: &str) -> PyResult<Bound<'py, PyDict>> {
    let s = match preset {
        "default" => ShieldSettings::default(),
        "paper" => ShieldSettings::paper(),
        other => {
            return Err(PyValueError::new_err(format!(
                "unknown shield preset '{other}'; expected 'default' or 'paper'"
            )))
        }
    };
    shield_settings_to_dict(py, &s)
}

fn spheres_of(v: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<Sphere>> {
    let Some(v) = v else {
        return Ok(Vec::new());
    };
    if v.is_none() {
        return Ok(Vec::new());
    }
    let items: Vec<Bound<'_, PyAny>> = v.extract().map_err(|_| {
        PyValueError::new_err("`obstacles` must be a list of spheres ((x, y, z), r)")
    })?;
    items
        .iter()
        .enumerate()
        .map(|(i, it)| {
            let err = || {
                PyValueError::new_err(format!(
                    "`obstacles[{i}]` must be a sphere: ((x, y, z), r) or \
                     {{'center': (x, y, z), 'radius': r}}"
                ))
            };
            let (center, radius): ([f64; 3], f64) = if let Ok(d) = it.cast::<PyDict>() {
                let c = d.get_item("center")?.ok_or_else(err)?;
                let r = d.get_item("radius")?.ok_or_else(err)?;
                if d.len() != 2 {
                    return Err(err());
                }
                (
                    c.extract().map_err(|_| err())?,
                    r.extract().map_err(|_| err())?,
                )
            } else {
                it.extract().map_err(|_| err())?
            };
            Ok(Sphere { center, radius })
        })
        .collect()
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
    info.set_item("shield_slack", col(&|r| r.slack))?;
    info.set_item("shield_attitude_slack", col(&|r| r.attitude_slack))?;
    info.set_item(
        "shield_status",
        PyArray1::from_iter(py, items.iter().map(|t| report(t).status.code())),
    )?;
    info.set_item("barrier_min", col(&|r| r.barrier_min))?;
    Ok(())
}

/// `_core.Shield`: the shield for given states and actions, outside any environment.
#[pyclass(module = "quadshield._core", name = "Shield")]
pub struct PyShield {
    shield: Shield,
    spheres: Vec<Sphere>,
    params: quadshield::QuadParams,
    vehicle_radius: f64,
    ground_height: f64,
    ceiling: f64,
    arena_half_width: f64,
    dt: f64,
}

impl PyShield {
    fn world(&self) -> World<'_> {
        World {
            spheres: &self.spheres,
            vehicle_radius: self.vehicle_radius,
            ground_height: self.ground_height,
            ceiling: self.ceiling,
            arena_half_width: self.arena_half_width,
            dt: self.dt,
        }
    }
}

#[pymethods]
impl PyShield {
    #[new]
    #[pyo3(signature = (obstacles=None, settings=None, params=None, dt=0.05, ground_height=0.0,
                        ceiling=6.0, arena_half_width=5.0, vehicle_radius=0.0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        obstacles: Option<&Bound<'_, PyAny>>,
        settings: Option<&Bound<'_, PyDict>>,
        params: Option<&Bound<'_, PyDict>>,
        dt: f64,
        ground_height: f64,
        ceiling: f64,
        arena_half_width: f64,
        vehicle_radius: f64,
    ) -> PyResult<Self> {
        let s = match settings {
            Some(d) => shield_settings_from_dict(d)?,
            None => ShieldSettings::default(),
        };
        let shield = Shield::new(s).map_err(to_py)?;
        let out = PyShield {
            shield,
            spheres: spheres_of(obstacles)?,
            params: params_from_dict(params)?,
            vehicle_radius,
            ground_height,
            ceiling,
            arena_half_width,
            dt,
        };
        out.world().validate().map_err(to_py)?;
        Ok(out)
    }

    /// Filters `actions` (N × 4, normalised) at `states` (N × 13): `(safe_actions, info)`.
    fn filter<'py>(
        &self,
        py: Python<'py>,
        states: PyReadonlyArray2<'py, f64>,
        actions: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyDict>)> {
        let n = states.shape()[0];
        if states.shape()[1] != STATE_DIM {
            return Err(PyValueError::new_err(format!(
                "`state` must have shape (N, {STATE_DIM}), got {:?}",
                states.shape()
            )));
        }
        if actions.shape() != [n, INPUT_DIM] {
            return Err(PyValueError::new_err(format!(
                "`action` must have shape ({n}, {INPUT_DIM}), got {:?}",
                actions.shape()
            )));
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
            let (shield, params, world) = (&self.shield, &self.params, self.world());
            let reports = &mut reports;
            py.detach(|| shield.filter_actions(params, &world, st, ac, out, inp, reports))
                .map_err(to_py)?;
        }
        let info = PyDict::new(py);
        shield_info(py, &info, &reports, |r| r)?;
        info.set_item("applied_input", inputs)?;
        Ok((safe, info))
    }

    /// The settings as a dict.
    #[getter]
    fn settings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        shield_settings_to_dict(py, self.shield.settings())
    }

    /// The spheres: a list of `(center, radius)`.
    #[getter]
    fn obstacles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        PyList::new(
            py,
            self.spheres
                .iter()
                .map(|s| ((s.center[0], s.center[1], s.center[2]), s.radius)),
        )
    }
}
