//! The shield's backup policy: level off and brake.

use crate::controllers::track_acceleration;
use crate::model::{self, Input, State};
use crate::params::QuadParams;

use super::settings::ShieldSettings;
use super::world::World;

/// The backup policy: level off and brake to a hover (`r̈ = −2 w`), climbing away from the ground
/// when below its margin. Within the motor limits.
pub(crate) fn backup_input(
    settings: &ShieldSettings,
    p: &QuadParams,
    world: &World<'_>,
    x: &State,
) -> Input {
    let rot = model::rotation(x);
    let w = rot * model::vel_body(x);
    let mut acc = -2.0 * w;
    if settings.ground {
        let h = x[2] - world.ground_height - settings.ground_margin;
        if h < 0.5 {
            acc[2] = acc[2].max(2.0 * (0.5 - h));
        }
    }
    let tilt = settings.tilt_max.unwrap_or(0.6).min(0.6);
    track_acceleration(p, x, &acc, world.dt, tilt)
}
