//! What the shield sees of the world besides the vehicle.

use crate::error::{Error, Result};
use crate::params::QuadParams;
use crate::scenario::{validate_spheres, Obstacles, Sphere};
use crate::schema::{Range, Settings, Value};
use crate::settings::EnvSettings;

/// What the shield sees of the world besides the vehicle.
#[derive(Debug, Clone, Copy)]
pub struct World<'a> {
    /// The spheres to avoid (the vehicle's obstacles this episode).
    pub spheres: &'a [Sphere],
    /// Radius of the vehicle (m), added to every sphere.
    pub vehicle_radius: f64,
    /// Height of the ground plane (m).
    pub ground_height: f64,
    /// Height of the ceiling (m).
    pub ceiling: f64,
    /// Half width of the arena walls (m).
    pub arena_half_width: f64,
    /// Control period (s), for the rate rows and the backup policy.
    pub dt: f64,
}

impl<'a> World<'a> {
    /// The environment settings a world reads ([`World::of`]), besides the vehicle's parameters.
    pub const KEYS: &'static [&'static str] = &[
        "obstacles",
        "vehicle_radius",
        "ground_height",
        "ceiling",
        "arena_half_width",
        "dt",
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
    pub fn of(settings: &EnvSettings, spheres: &'a [Sphere]) -> Self {
        World {
            spheres,
            vehicle_radius: settings.vehicle_radius,
            ground_height: settings.ground_height,
            ceiling: settings.ceiling,
            arena_half_width: settings.arena_half_width,
            dt: settings.dt,
        }
    }

    /// Checks every field; the error names the offending field.
    pub fn validate(&self) -> Result<()> {
        validate_spheres("obstacles", self.spheres)?;
        Range::NonNegative.check_f64("vehicle_radius", self.vehicle_radius)?;
        Range::Finite.check_f64("ground_height", self.ground_height)?;
        Range::Finite.check_f64("ceiling", self.ceiling)?;
        Range::Positive.check_f64("arena_half_width", self.arena_half_width)?;
        Range::Positive.check_f64("dt", self.dt)
    }
}
