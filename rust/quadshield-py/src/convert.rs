//! Conversion of Python settings dictionaries into engine settings. Defaults come from the engine:
//! a key that is absent keeps the engine's default; an unknown key is a `ValueError`.

use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};

use crate::extract::{bool_of, f64_of, key_of, type_err, usize_of, vec_of};

use quadshield::{CircleReference, EnvSettings, ObstacleField, Obstacles, QuadParams, Sphere};

fn sphere_of(key: &str, v: &Bound<'_, PyAny>) -> PyResult<Sphere> {
    // Accepts {"center": [x, y, z], "radius": r} or (center, radius).
    if let Ok(d) = v.cast::<PyDict>() {
        let mut center = None;
        let mut radius = None;
        for (k, val) in d.iter() {
            let k = key_of(key, &k)?;
            match k.as_str() {
                "center" => center = Some(vec_of::<3>(&format!("{key}.center"), &val)?),
                "radius" => radius = Some(f64_of(&format!("{key}.radius"), &val)?),
                other => {
                    return Err(PyValueError::new_err(format!(
                        "`{key}` has an unknown field `{other}` (expected center, radius)"
                    )))
                }
            }
        }
        return match (center, radius) {
            (Some(center), Some(radius)) => Ok(Sphere { center, radius }),
            _ => Err(PyValueError::new_err(format!(
                "`{key}` needs both `center` and `radius`"
            ))),
        };
    }
    let pair: (Bound<'_, PyAny>, Bound<'_, PyAny>) = v.extract().map_err(|_| {
        type_err(
            key,
            "a sphere: {'center': (x, y, z), 'radius': r} or ((x, y, z), r)",
            v,
        )
    })?;
    Ok(Sphere {
        center: vec_of::<3>(&format!("{key}.center"), &pair.0)?,
        radius: f64_of(&format!("{key}.radius"), &pair.1)?,
    })
}

/// Reads the physical parameter keys of `d` into `p`; returns whether the motor limits were given.
fn apply_param(p: &mut QuadParams, key: &str, v: &Bound<'_, PyAny>) -> PyResult<bool> {
    match key {
        "mass" => p.mass = f64_of(key, v)?,
        "arm_length" => p.arm_length = f64_of(key, v)?,
        "k_thrust" => p.k_thrust = f64_of(key, v)?,
        "k_moment" => p.k_moment = f64_of(key, v)?,
        "inertia" => p.inertia = vec_of::<3>(key, v)?,
        "gravity" => p.gravity = f64_of(key, v)?,
        "motor_min" => p.motor_min = f64_of(key, v)?,
        "motor_max" => p.motor_max = f64_of(key, v)?,
        _ => return Ok(false),
    }
    Ok(true)
}

pub const PARAM_KEYS: &[&str] = &[
    "mass",
    "arm_length",
    "k_thrust",
    "k_moment",
    "inertia",
    "gravity",
    "motor_min",
    "motor_max",
];

/// Physical parameters from a dict of the keys of [`PARAM_KEYS`]. Without explicit motor limits
/// they follow the mass: 0.2·mg ≤ u ≤ 0.6·mg.
pub fn params_from_dict(d: Option<&Bound<'_, PyDict>>) -> PyResult<QuadParams> {
    let mut p = QuadParams::default();
    let mut limits_given = false;
    if let Some(d) = d {
        for (k, v) in d.iter() {
            let key = key_of("params", &k)?;
            if !PARAM_KEYS.contains(&key.as_str()) {
                return Err(PyValueError::new_err(format!(
                    "unknown parameter `{key}`; expected one of {}",
                    PARAM_KEYS.join(", ")
                )));
            }
            apply_param(&mut p, &key, &v)?;
            limits_given |= key.starts_with("motor_");
        }
    }
    finish_params(p, limits_given)
}

fn finish_params(p: QuadParams, limits_given: bool) -> PyResult<QuadParams> {
    let p = if limits_given {
        p
    } else {
        // Validate before deriving limits so that a bad mass is reported as such.
        p.validate_physical().map_err(crate::errors::to_py)?;
        p.with_paper_motor_limits()
    };
    p.validate().map_err(crate::errors::to_py)?;
    Ok(p)
}

/// Setting keys understood by [`settings_from_dict`], besides the parameter keys.
pub const SETTING_KEYS: &[&str] = &[
    "dt",
    "substeps",
    "max_steps",
    "domain_randomization",
    "reference",
    "start_position",
    "start_noise",
    "obstacles",
    "obstacle_field",
    "observed_obstacles",
    "terminate_on_collision",
    "ground_height",
    "arena_half_width",
    "ceiling",
    "vehicle_radius",
    "max_body_rate",
    "tracking_scale",
    "effort_weight",
    "crash_penalty",
    "intervention_weight",
];

fn reference_of(v: &Bound<'_, PyAny>) -> PyResult<CircleReference> {
    let d = v
        .cast::<PyDict>()
        .map_err(|_| type_err("reference", "a dict", v))?;
    let mut r = CircleReference::default();
    for (k, val) in d.iter() {
        let key = key_of("reference", &k)?;
        let name = format!("reference.{key}");
        match key.as_str() {
            "center" => r.center = vec_of::<2>(&name, &val)?,
            "radius" => r.radius = f64_of(&name, &val)?,
            "altitude" => r.altitude = f64_of(&name, &val)?,
            "period" => r.period = f64_of(&name, &val)?,
            "phase" => r.phase = f64_of(&name, &val)?,
            _ => {
                return Err(PyValueError::new_err(format!(
                    "unknown field `{name}`; expected center, radius, altitude, period, phase"
                )))
            }
        }
    }
    Ok(r)
}

fn field_of(v: &Bound<'_, PyAny>) -> PyResult<ObstacleField> {
    let d = v
        .cast::<PyDict>()
        .map_err(|_| type_err("obstacle_field", "a dict", v))?;
    let mut f = ObstacleField::default();
    for (k, val) in d.iter() {
        let key = key_of("obstacle_field", &k)?;
        let name = format!("obstacle_field.{key}");
        match key.as_str() {
            "count_min" => f.count_min = usize_of(&name, &val)?,
            "count_max" => f.count_max = usize_of(&name, &val)?,
            "radius_min" => f.radius_min = f64_of(&name, &val)?,
            "radius_max" => f.radius_max = f64_of(&name, &val)?,
            "jitter" => f.jitter = f64_of(&name, &val)?,
            "phase_min" => f.phase_min = f64_of(&name, &val)?,
            "phase_max" => f.phase_max = f64_of(&name, &val)?,
            "start_clearance" => f.start_clearance = f64_of(&name, &val)?,
            _ => {
                return Err(PyValueError::new_err(format!(
                    "unknown field `{name}`; expected count_min, count_max, radius_min, \
                     radius_max, jitter, phase_min, phase_max, start_clearance"
                )))
            }
        }
    }
    Ok(f)
}

/// Engine settings from a flat dict. `base` chooses the preset: "paper" or "obstacle_field".
/// `obstacles` is a list of spheres (`[]` for none) or the string "random".
pub fn settings_from_dict(base: &str, d: &Bound<'_, PyDict>) -> PyResult<EnvSettings> {
    let mut s = match base {
        "paper" => EnvSettings::default(),
        "obstacle_field" => EnvSettings::obstacle_field(),
        other => {
            return Err(PyValueError::new_err(format!(
                "unknown scenario `{other}`; expected 'paper' or 'obstacle_field'"
            )))
        }
    };
    let mut limits_given = false;
    let mut field = None;
    for (k, v) in d.iter() {
        let key: String = k
            .extract()
            .map_err(|_| PyTypeError::new_err("setting names must be strings"))?;
        if apply_param(&mut s.params, &key, &v)? {
            limits_given |= key.starts_with("motor_");
            continue;
        }
        match key.as_str() {
            "dt" => s.dt = f64_of(&key, &v)?,
            "substeps" => s.substeps = usize_of(&key, &v)?,
            "max_steps" => s.max_steps = usize_of(&key, &v)?,
            "domain_randomization" => s.domain_randomization = f64_of(&key, &v)?,
            "reference" => s.reference = reference_of(&v)?,
            "start_position" => s.start_position = vec_of::<3>(&key, &v)?,
            "start_noise" => s.start_noise = f64_of(&key, &v)?,
            "obstacles" => {
                s.obstacles = if v.is_instance_of::<PyString>() {
                    let name: String = v.extract()?;
                    if name != "random" {
                        return Err(PyValueError::new_err(format!(
                            "`obstacles` must be a list of spheres or 'random', got '{name}'"
                        )));
                    }
                    Obstacles::Random(ObstacleField::default())
                } else {
                    let items: Vec<Bound<'_, PyAny>> = v
                        .extract()
                        .map_err(|_| type_err("obstacles", "a list of spheres or 'random'", &v))?;
                    let spheres = items
                        .iter()
                        .enumerate()
                        .map(|(i, it)| sphere_of(&format!("obstacles[{i}]"), it))
                        .collect::<PyResult<Vec<_>>>()?;
                    Obstacles::Fixed(spheres)
                }
            }
            "obstacle_field" => field = Some(field_of(&v)?),
            "observed_obstacles" => s.observed_obstacles = usize_of(&key, &v)?,
            "terminate_on_collision" => s.terminate_on_collision = bool_of(&key, &v)?,
            "ground_height" => s.ground_height = f64_of(&key, &v)?,
            "arena_half_width" => s.arena_half_width = f64_of(&key, &v)?,
            "ceiling" => s.ceiling = f64_of(&key, &v)?,
            "vehicle_radius" => s.vehicle_radius = f64_of(&key, &v)?,
            "max_body_rate" => s.max_body_rate = f64_of(&key, &v)?,
            "tracking_scale" => s.reward.tracking_scale = f64_of(&key, &v)?,
            "effort_weight" => s.reward.effort_weight = f64_of(&key, &v)?,
            "crash_penalty" => s.reward.crash_penalty = f64_of(&key, &v)?,
            "intervention_weight" => s.reward.intervention_weight = f64_of(&key, &v)?,
            _ => {
                return Err(PyValueError::new_err(format!(
                    "unknown setting `{key}`; expected one of {}, {}",
                    SETTING_KEYS.join(", "),
                    PARAM_KEYS.join(", ")
                )))
            }
        }
    }
    if let Some(f) = field {
        s.obstacles = Obstacles::Random(f);
    }
    s.params = finish_params(s.params, limits_given)?;
    s.validate().map_err(crate::errors::to_py)?;
    Ok(s)
}
