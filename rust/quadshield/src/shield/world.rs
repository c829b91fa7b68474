//! What the shield sees of the world besides the vehicle.

use crate::error::Result;
use crate::scenario::Sphere;
use crate::schema::Range;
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
        for (i, s) in self.spheres.iter().enumerate() {
            s.validate(&format!("obstacles[{i}]"))?;
        }
        Range::NonNegative.check_f64("vehicle_radius", self.vehicle_radius)?;
        Range::Finite.check_f64("ground_height", self.ground_height)?;
        Range::Finite.check_f64("ceiling", self.ceiling)?;
        Range::Positive.check_f64("arena_half_width", self.arena_half_width)?;
        Range::Positive.check_f64("dt", self.dt)
    }
}
