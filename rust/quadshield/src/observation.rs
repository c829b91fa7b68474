//! The observation vector (float32) a policy sees, and how it is built from a vehicle.
//!
//! Layout, all in the world frame N unless said otherwise (K = `observed_obstacles`):
//!
//! | slice        | content                                                                    |
//! |--------------|----------------------------------------------------------------------------|
//! | `0..3`       | position error `r − r_ref(t)` (m)                                          |
//! | `3..6`       | reference velocity `ṙ_ref(t)` (m/s)                                        |
//! | `6..15`      | rotation matrix `Q(q)` body→world, row-major                               |
//! | `15..18`     | velocity `Q v` (m/s)                                                       |
//! | `18..21`     | body rates `ω` in B (rad/s)                                                |
//! | `21`         | height above the ground (m)                                                |
//! | `22 + 4k ..` | k-th nearest obstacle: centre − r (3, m) and distance to its surface (m)   |
//!
//! Missing obstacles (fewer than K) are padded with a zero offset and distance [`FAR_DISTANCE`].

use crate::model::{position, rate_body, rotation, vel_body, State};
use crate::scenario::Sphere;

/// Largest number of obstacles an observation may list.
pub const MAX_OBSERVED_OBSTACLES: usize = 16;

/// Entries before the obstacle block.
pub const BASE_DIM: usize = 22;
/// Entries per listed obstacle.
pub const OBSTACLE_DIM: usize = 4;
/// Surface distance written for an absent obstacle (m).
pub const FAR_DISTANCE: f32 = 10.0;

/// Length of an observation that lists `observed_obstacles` obstacles.
pub fn obs_dim(observed_obstacles: usize) -> usize {
    BASE_DIM + OBSTACLE_DIM * observed_obstacles
}

/// What the observation needs besides the state.
pub(crate) struct ObsContext<'a> {
    pub ref_pos: [f64; 3],
    pub ref_vel: [f64; 3],
    pub ground_height: f64,
    pub obstacles: &'a [Sphere],
    pub vehicle_radius: f64,
}

/// Writes the observation of `x` into `out` (length `obs_dim(K)`). Non-finite entries become 0:
/// a diverged vehicle is reported in `info`, never as NaN in the observation.
///
/// Returns the smallest signed distance to an obstacle surface (vehicle radius included; +inf
/// without obstacles or for a non-finite position), which the batch reports as `min_distance`.
pub(crate) fn write(x: &State, ctx: &ObsContext<'_>, out: &mut [f32]) -> f64 {
    let r = position(x);
    let rot = rotation(x);
    let w_world = rot * vel_body(x);
    let rate = rate_body(x);
    for i in 0..3 {
        out[i] = (r[i] - ctx.ref_pos[i]) as f32;
        out[3 + i] = ctx.ref_vel[i] as f32;
        out[15 + i] = w_world[i] as f32;
        out[18 + i] = rate[i] as f32;
    }
    for row in 0..3 {
        for col in 0..3 {
            out[6 + 3 * row + col] = rot[(row, col)] as f32;
        }
    }
    out[21] = (r[2] - ctx.ground_height) as f32;

    let k_max = (out.len() - BASE_DIM) / OBSTACLE_DIM;
    let p = [r[0], r[1], r[2]];
    // Partial selection of the K nearest (K and the obstacle count are small).
    let mut chosen: [usize; MAX_OBSERVED_OBSTACLES] = [usize::MAX; MAX_OBSERVED_OBSTACLES];
    let mut dists = [f64::INFINITY; MAX_OBSERVED_OBSTACLES];
    let mut nearest = f64::INFINITY;
    for (j, s) in ctx.obstacles.iter().enumerate() {
        let d = s.signed_distance(&p) - ctx.vehicle_radius;
        nearest = nearest.min(d);
        let mut slot = k_max;
        while slot > 0 && d < dists[slot - 1] {
            slot -= 1;
        }
        if slot < k_max {
            for m in (slot + 1..k_max).rev() {
                dists[m] = dists[m - 1];
                chosen[m] = chosen[m - 1];
            }
            dists[slot] = d;
            chosen[slot] = j;
        }
    }
    for k in 0..k_max {
        let o = &mut out[BASE_DIM + OBSTACLE_DIM * k..BASE_DIM + OBSTACLE_DIM * (k + 1)];
        match chosen[k] {
            usize::MAX => {
                o[..3].fill(0.0);
                o[3] = FAR_DISTANCE;
            }
            j => {
                let s = &ctx.obstacles[j];
                for i in 0..3 {
                    o[i] = (s.center[i] - p[i]) as f32;
                }
                o[3] = dists[k] as f32;
            }
        }
    }
    if !out.iter().all(|v| v.is_finite()) {
        for v in out.iter_mut().filter(|v| !v.is_finite()) {
            *v = 0.0;
        }
    }
    nearest
}
