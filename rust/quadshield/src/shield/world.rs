//! What the shield sees of the world besides the vehicle.

use crate::error::{Error, Result};
use crate::model::State;
use crate::params::QuadParams;
use crate::scenario::{validate_spheres, Obstacles, Sphere};
use crate::schema::{Settings, Value};
use crate::settings::EnvSettings;

/// What the shield sees of the world besides the vehicle: the vehicle's spheres this episode
/// and the environment's settings (vehicle radius, ground, ceiling, walls, control period,
/// sub-steps and divergence threshold).
#[derive(Debug, Clone, Copy)]
pub struct World<'a> {
    /// The spheres to avoid (the vehicle's obstacles this episode).
    pub spheres: &'a [Sphere],
    /// The environment: the arena, the vehicle radius, the control period and its sub-steps.
    pub env: &'a EnvSettings,
}

impl<'a> World<'a> {
    /// The environment settings a world reads, besides the vehicle's parameters.
    pub const KEYS: &'static [&'static str] = &[
        "obstacles",
        "vehicle_radius",
        "ground_height",
        "ceiling",
        "arena_half_width",
        "dt",
        "substeps",
        "max_body_rate",
    ];

    /// The settings of a shield outside any environment: the keys of [`World::KEYS`] and the
    /// vehicle's parameters in the map `v`, applied onto the paper scenario without its sphere
    /// (no obstacles unless given). Another key is an [`Error::UnknownKey`]; random obstacles are
    /// refused (a standalone shield needs its spheres).
    pub fn settings_from_value(v: &Value) -> Result<EnvSettings> {
        let params = QuadParams::keys();
        if let Value::Map(items) = v {
            if let Some((k, _)) = items
                .iter()
                .find(|(k, _)| !Self::KEYS.contains(&k.as_str()) && !params.contains(&k.as_str()))
            {
                return Err(Error::UnknownKey {
                    noun: "setting of the shield's world".into(),
                    name: k.clone(),
                    expected: [Self::KEYS, &params].concat().join(", "),
                });
            }
        }
        let base = EnvSettings {
            obstacles: Obstacles::Fixed(Vec::new()),
            ..EnvSettings::default()
        };
        let s = EnvSettings::from_value_on(base, "", v)?;
        if s.obstacles == Obstacles::Random {
            return Err(Error::invalid(
                "obstacles",
                "the standalone shield needs a list of spheres, not 'random'",
            ));
        }
        Ok(s)
    }

    /// The world of a batch's settings with the given spheres.
    pub fn of(env: &'a EnvSettings, spheres: &'a [Sphere]) -> Self {
        World { spheres, env }
    }

    /// Checks the spheres and the environment; the error names the offending field.
    pub fn validate(&self) -> Result<()> {
        validate_spheres("obstacles", self.spheres)?;
        self.env.validate()
    }

    /// Whether state `x` is one the episode counts as unsafe: inside a sphere (vehicle radius
    /// included), below the ground, out of the arena or diverged (the batch's end conditions).
    #[inline]
    pub fn unsafe_state(&self, x: &State) -> bool {
        let r = [x[0], x[1], x[2]];
        self.env.diverged(x)
            || self.env.out_of_bounds(&r)
            || r[2] < self.env.ground_height
            || self
                .spheres
                .iter()
                .any(|s| s.signed_distance(&r) - self.env.vehicle_radius < 0.0)
    }
}
