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
//! Then, each only when its setting asks for it (P = `obs_preview`), starting at `b = 22 + 4K`:
//!
//! | slice             | content                                                                 |
//! |-------------------|-------------------------------------------------------------------------|
//! | `b + 3j ..`       | preview point j = 1..P: `r_ref(t + j·obs_preview_interval) − r` (3, m)  |
//! | next 4            | `obs_previous_action`: the previous step's applied action (the action   |
//! |                   | mode's terms, after the shield; 0 on an episode's first step)           |
//! | next 4            | `obs_shield_correction`: the shield's last correction, applied − own    |
//! |                   | action (the action mode's terms; 0 without a shield or on a first step) |
//! | next 3            | `obs_error_integral` (τ > 0): the leaky integral of the position error  |
//! |                   | `r − r_ref` (m·s, world frame; [`integrate_error`]; 0 after a reset)    |
//! | next 7 per m      | `obs_neighbours` (M): the m-th nearest other vehicle of its airspace    |
//! |                   | (by centre distance, ties by index): its position − r (3, m), its       |
//! |                   | velocity − the vehicle's (3, m/s, world frame), and the distance        |
//! |                   | between their surfaces (m); absent ones (fewer than M, or flying alone) |
//! |                   | zeros and [`FAR_DISTANCE`]. Of the observed states: written by          |
//! |                   | [`crate::airspace`]'s pass over the airspace after every vehicle moved. |

use crate::model::{position, rate_body, rotation, vel_body, State};
use crate::scenario::{Path, Sphere};

/// Largest number of obstacles an observation may list.
pub const MAX_OBSERVED_OBSTACLES: usize = 16;

/// Entries before the obstacle block.
pub const BASE_DIM: usize = 22;
/// Entries per listed obstacle.
pub const OBSTACLE_DIM: usize = 4;
/// Surface distance written for an absent obstacle (m).
pub const FAR_DISTANCE: f32 = 10.0;

/// Largest number of preview points an observation may list.
pub const MAX_PREVIEW: usize = 16;

/// Bound (m·s) on each entry of the position error's integral ([`integrate_error`]).
pub const ERROR_INTEGRAL_LIMIT: f64 = 2.0;

/// One control step of the leaky integral of the position error `error` (m, `r − r_ref`) with
/// time constant `tau` (s) at period `dt` (s): `I ← e^(−dt/τ) I + dt · e`, each entry within
/// ±[`ERROR_INTEGRAL_LIMIT`]; a non-finite error (a diverged vehicle) clears it.
pub fn integrate_error(integral: &mut [f64; 3], error: &[f64; 3], tau: f64, dt: f64) {
    let keep = (-dt / tau).exp();
    for (i, e) in integral.iter_mut().zip(error) {
        let next = keep * *i + dt * e;
        *i = if next.is_finite() {
            next.clamp(-ERROR_INTEGRAL_LIMIT, ERROR_INTEGRAL_LIMIT)
        } else {
            0.0
        };
    }
}

/// Largest number of neighbours an observation may list.
pub const MAX_NEIGHBOURS: usize = 8;
/// Entries per listed neighbour.
pub const NEIGHBOUR_DIM: usize = 7;

/// Which blocks an observation holds after the base (see the module's table).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// K, the nearest obstacles listed.
    pub obstacles: usize,
    /// P, the future reference points listed.
    pub preview: usize,
    /// Whether the previous applied action is listed.
    pub previous_action: bool,
    /// Whether the shield's last correction is listed.
    pub shield_correction: bool,
    /// Whether the leaky integral of the position error is listed.
    pub error_integral: bool,
    /// M, the nearest other vehicles of the airspace listed.
    pub neighbours: usize,
}

impl Layout {
    /// Start of the preview block.
    pub fn preview_start(&self) -> usize {
        BASE_DIM + OBSTACLE_DIM * self.obstacles
    }
    /// Start of the previous-action block (if listed).
    pub fn previous_action_start(&self) -> usize {
        self.preview_start() + 3 * self.preview
    }
    /// Start of the correction block (if listed).
    pub fn shield_correction_start(&self) -> usize {
        self.previous_action_start() + if self.previous_action { 4 } else { 0 }
    }
    /// Start of the error-integral block (if listed).
    pub fn error_integral_start(&self) -> usize {
        self.shield_correction_start() + if self.shield_correction { 4 } else { 0 }
    }
    /// Start of the neighbour block.
    pub fn neighbours_start(&self) -> usize {
        self.error_integral_start() + if self.error_integral { 3 } else { 0 }
    }
    /// Length of one observation.
    pub fn dim(&self) -> usize {
        self.neighbours_start() + NEIGHBOUR_DIM * self.neighbours
    }
}

/// What the observation needs besides the state.
pub(crate) struct ObsContext<'a> {
    pub layout: Layout,
    pub ref_pos: [f64; 3],
    pub ref_vel: [f64; 3],
    /// The reference, the episode time and the preview's spacing (s), for the preview points.
    pub reference: &'a dyn Path,
    pub time: f64,
    pub preview_interval: f64,
    pub ground_height: f64,
    pub obstacles: &'a [Sphere],
    pub vehicle_radius: f64,
    pub previous_action: &'a [f64; 4],
    pub shield_correction: &'a [f64; 4],
    pub error_integral: &'a [f64; 3],
}

/// Writes the observation of `x` into `out` (length `ctx.layout.dim()`). Non-finite entries become 0:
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

    let layout = &ctx.layout;
    let k_max = layout.obstacles;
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
    let b = layout.preview_start();
    for j in 0..layout.preview {
        let point = ctx
            .reference
            .position(ctx.time + (j + 1) as f64 * ctx.preview_interval);
        for i in 0..3 {
            out[b + 3 * j + i] = (point[i] - r[i]) as f32;
        }
    }
    if layout.previous_action {
        let b = layout.previous_action_start();
        for i in 0..4 {
            out[b + i] = ctx.previous_action[i] as f32;
        }
    }
    if layout.shield_correction {
        let b = layout.shield_correction_start();
        for i in 0..4 {
            out[b + i] = ctx.shield_correction[i] as f32;
        }
    }
    if layout.error_integral {
        let b = layout.error_integral_start();
        for i in 0..3 {
            out[b + i] = ctx.error_integral[i] as f32;
        }
    }
    // Absent until the airspace's pass writes them.
    for m in 0..layout.neighbours {
        let b = layout.neighbours_start() + NEIGHBOUR_DIM * m;
        out[b..b + NEIGHBOUR_DIM - 1].fill(0.0);
        out[b + NEIGHBOUR_DIM - 1] = FAR_DISTANCE;
    }
    if !out.iter().all(|v| v.is_finite()) {
        for v in out.iter_mut().filter(|v| !v.is_finite()) {
            *v = 0.0;
        }
    }
    nearest
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_error_integral_leaks_saturates_and_clears_on_a_non_finite_error() {
        let (tau, dt) = (5.0, 0.05);
        let mut i = [0.0; 3];
        integrate_error(&mut i, &[1.0, -0.1, 0.0], tau, dt);
        assert!((i[0] - 0.05).abs() < 1e-15 && (i[1] + 0.005).abs() < 1e-15 && i[2] == 0.0);
        // A constant error e settles at dt·e / (1 − e^(−dt/τ)) ≈ τ·e: 5 m·s for 1 m, above
        // the bound (held at 2); 0.5 m·s for 0.1 m.
        for _ in 0..2000 {
            integrate_error(&mut i, &[1.0, -0.1, 0.0], tau, dt);
        }
        assert_eq!(i[0], ERROR_INTEGRAL_LIMIT);
        let settled = -0.1 * dt / (1.0 - (-dt / tau).exp());
        assert!(
            (i[1] - settled).abs() < 1e-6 && (settled + 0.5).abs() < 0.01,
            "{}",
            i[1]
        );
        // No error: it forgets with time constant τ.
        let before = i[1];
        for _ in 0..100 {
            integrate_error(&mut i, &[0.0; 3], tau, dt);
        }
        assert!((i[1] - before * (-100.0 * dt / tau).exp()).abs() < 1e-12);
        integrate_error(&mut i, &[f64::NAN, 0.0, 0.0], tau, dt);
        assert_eq!(i[0], 0.0);
    }
}
