//! What a policy's action means: the action modes, and the inner loop that turns an action into
//! the four motor inputs the shield then filters.
//!
//! Every mode takes actions `a ∈ [−1, 1]⁴` (clipped) and ends at the motors, so the shield sits
//! after the inner loop and its guarantee is the same in every mode:
//!
//! - `"motors"`: `a_i` maps linearly onto motor i's range, `u_i = u_min + (a_i + 1)/2 ·
//!   (u_max − u_min)` (the paper's input; `a = 0` is 0.4·mg per motor for the paper's vehicle).
//! - `"ctbr"`: collective thrust and body rates. `a_0` is the collective, piecewise linear with
//!   `a_0 = 0` the hover thrust, −1 the motors' least (4·u_min) and +1 their most (4·u_max);
//!   `a_1..4` are body-rate commands `ω_c = a_{1..3} · ctbr_max_rates` (roll, pitch, yaw, rad/s,
//!   body frame B). A proportional rate loop, evaluated once per control period and held with
//!   the motors (zero-order hold), asks the torque `τ = J k (ω_c − ω) + ω × Jω` (k =
//!   `ctbr_rate_gain`), and the mixer ([`crate::mix`]) turns collective and torque into motor
//!   inputs, roll and pitch first when the motors saturate. Unsaturated, one period leaves the
//!   fraction `1 − k·dt` of a rate error (0.5 at the defaults, 20 Hz); `k·dt ≤ 1` is required.
//!
//! The inner loop uses the vehicle's nominal parameters (a controller knows its vehicle's book
//! values, not a randomised payload). [`ActionSettings::action_of`] is its inverse: the action
//! in this mode that gives a motor input (what the shield applied, in the agent's own terms).

use nalgebra::Vector3;

use crate::error::{Error, Result};
use crate::model::{rate_body, Input, State, INPUT_DIM};
use crate::params::QuadParams;
use crate::schema::{choice, settings, Range, SettingsCheck};
use crate::tracking::mix;

/// An action: four numbers in [−1, 1].
pub type Action = [f64; INPUT_DIM];

choice! {
    /// What the four entries of an action are.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub enum ActionMode {
        /// One normalised thrust per motor (the paper's input).
        Motors = "motors",
        /// Collective thrust (0 = hover) and three body-rate commands, tracked by the engine.
        Ctbr = "ctbr",
    }
}

settings! {
    /// How actions become motor inputs (see [`crate::action`]).
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct ActionSettings: "action", "setting" {
        /// What an action is: "motors" (one thrust per motor) or "ctbr" (collective thrust, 0 = hover, and body rates).
        action_mode: ActionMode = ActionMode::Motors;
        /// Body rates (rad/s, roll, pitch, yaw) commanded by a ctbr action of ±1.
        ctbr_max_rates: [f64; 3] = [2.0, 2.0, 1.0], range = Range::Positive;
        /// Gain k (1/s) of the ctbr rate loop τ = J k (ω_c − ω) + ω × Jω; k·dt must be at most 1.
        ctbr_rate_gain: f64 = 10.0, range = Range::Positive;
    }
}

impl SettingsCheck for ActionSettings {}

impl ActionSettings {
    /// Refuses what the ctbr inner loop cannot do: a rate loop that overshoots at the control
    /// period `dt` (`ctbr_rate_gain · dt > 1`), or a vehicle `p` without yaw authority
    /// (`k_moment = 0`: a yaw-rate command would be dropped silently).
    pub fn check(&self, dt: f64, p: &QuadParams) -> Result<()> {
        if self.action_mode != ActionMode::Ctbr {
            return Ok(());
        }
        if p.k_moment <= 0.0 {
            return Err(Error::invalid(
                "k_moment",
                "must be positive with action_mode='ctbr' (the yaw-rate command needs yaw authority)",
            ));
        }
        if self.ctbr_rate_gain * dt > 1.0 + 1e-12 {
            return Err(Error::invalid(
                "ctbr_rate_gain",
                format!(
                    "times dt must be at most 1 (the rate loop would overshoot); got {} · {} = {}",
                    self.ctbr_rate_gain,
                    dt,
                    self.ctbr_rate_gain * dt
                ),
            ));
        }
        Ok(())
    }

    /// The motor inputs of action `a` (clipped to [−1, 1]) in state `x`, for the vehicle `p`.
    /// Always within the motor limits.
    pub fn input_of(&self, p: &QuadParams, x: &State, a: &Action) -> Input {
        let a = a.map(|v| v.clamp(-1.0, 1.0));
        match self.action_mode {
            ActionMode::Motors => a.map(|v| p.action_to_input(v)),
            ActionMode::Ctbr => {
                let w = rate_body(x);
                let j = Vector3::from(p.inertia);
                let w_cmd = Vector3::new(
                    a[1] * self.ctbr_max_rates[0],
                    a[2] * self.ctbr_max_rates[1],
                    a[3] * self.ctbr_max_rates[2],
                );
                let tau = j.component_mul(&(w_cmd - w)) * self.ctbr_rate_gain
                    + w.cross(&j.component_mul(&w));
                mix(p, collective_of(p, a[0]), &tau)
            }
        }
    }

    /// The action in this mode whose inner loop asks the motor inputs `u` in state `x` (before
    /// the mixer's saturation; clipped to [−1, 1]): the inverse of [`Self::input_of`] wherever
    /// that does not saturate.
    pub fn action_of(&self, p: &QuadParams, x: &State, u: &Input) -> Action {
        let a = match self.action_mode {
            ActionMode::Motors => u.map(|v| p.input_to_action(v)),
            ActionMode::Ctbr => {
                let lk = p.arm_length * p.k_thrust;
                let tau = Vector3::new(
                    lk * (u[1] - u[3]),
                    lk * (u[2] - u[0]),
                    p.k_moment * (u[0] - u[1] + u[2] - u[3]),
                );
                let w = rate_body(x);
                let j = Vector3::from(p.inertia);
                let w_cmd = w
                    + (tau - w.cross(&j.component_mul(&w))).component_div(&j) / self.ctbr_rate_gain;
                [
                    action_of_collective(p, u.iter().sum()),
                    w_cmd[0] / self.ctbr_max_rates[0],
                    w_cmd[1] / self.ctbr_max_rates[1],
                    w_cmd[2] / self.ctbr_max_rates[2],
                ]
            }
        };
        a.map(|v| {
            if v.is_finite() {
                v.clamp(-1.0, 1.0)
            } else {
                0.0
            }
        })
    }
}

/// The collective (sum of the inputs) of a ctbr thrust action: hover at 0, 4·u_min at −1, 4·u_max
/// at +1, linear in between on each side.
fn collective_of(p: &QuadParams, a: f64) -> f64 {
    let (lo, hi) = (4.0 * p.motor_min, 4.0 * p.motor_max);
    let hover = (4.0 * p.hover_input()).clamp(lo, hi);
    if a >= 0.0 {
        hover + a * (hi - hover)
    } else {
        hover + a * (hover - lo)
    }
}

/// Inverse of [`collective_of`].
fn action_of_collective(p: &QuadParams, sum_u: f64) -> f64 {
    let (lo, hi) = (4.0 * p.motor_min, 4.0 * p.motor_max);
    let hover = (4.0 * p.hover_input()).clamp(lo, hi);
    if sum_u >= hover {
        (sum_u - hover) / (hi - hover).max(f64::MIN_POSITIVE)
    } else {
        (sum_u - hover) / (hover - lo).max(f64::MIN_POSITIVE)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{state_at_rest, step};

    fn ctbr() -> ActionSettings {
        ActionSettings {
            action_mode: ActionMode::Ctbr,
            ..ActionSettings::default()
        }
    }

    #[test]
    fn zero_ctbr_action_hovers_and_extremes_are_the_motor_limits() {
        let p = QuadParams::default();
        let x = state_at_rest([0.0, 0.0, 2.0]);
        let s = ctbr();
        let u = s.input_of(&p, &x, &[0.0; 4]);
        for ui in u {
            assert!((ui - p.hover_input()).abs() < 1e-12);
        }
        let x1 = step(&p, &x, &u, 0.05, 1);
        assert!((x1[2] - 2.0).abs() < 1e-12 && x1[10..13].iter().all(|w| w.abs() < 1e-12));
        let up = s.input_of(&p, &x, &[1.0, 0.0, 0.0, 0.0]);
        assert!(up.iter().all(|ui| (ui - p.motor_max).abs() < 1e-12));
        let down = s.input_of(&p, &x, &[-5.0, 0.0, 0.0, 0.0]);
        assert!(down.iter().all(|ui| (ui - p.motor_min).abs() < 1e-12));
    }

    #[test]
    fn the_rate_loop_leaves_one_minus_k_dt_of_a_rate_error() {
        let p = QuadParams::default();
        let s = ctbr();
        let dt = 0.05;
        for (axis, limit) in [(1, 2.0), (2, 2.0), (3, 1.0)] {
            let mut x = state_at_rest([0.0, 0.0, 2.0]);
            let mut a = [0.0; 4];
            a[axis] = 0.5;
            let target = 0.5 * limit;
            let mut errors = Vec::new();
            for _ in 0..8 {
                let u = s.input_of(&p, &x, &a);
                x = step(&p, &x, &u, dt, 1);
                errors.push(target - x[9 + axis]);
            }
            // Each period leaves about 1 − k·dt = 0.5 of the error (the torque is held, so the
            // rate follows a straight line; the gyroscopic term is exact).
            for pair in errors.windows(2).skip(1) {
                let ratio = pair[1] / pair[0];
                assert!((ratio - 0.5).abs() < 0.05, "axis {axis}: ratio {ratio}");
            }
            assert!(errors[7].abs() < 0.01 * target, "axis {axis}: {errors:?}");
        }
    }

    #[test]
    fn action_of_inverts_input_of_where_nothing_saturates() {
        let p = QuadParams::default();
        let mut x = state_at_rest([0.0, 0.0, 2.0]);
        x[10] = 0.3;
        x[11] = -0.2;
        x[12] = 0.1;
        for s in [ActionSettings::default(), ctbr()] {
            for a in [
                [0.1, 0.2, -0.1, 0.05],
                [-0.3, 0.0, 0.1, -0.2],
                [0.0, -0.15, 0.15, 0.0],
            ] {
                let u = s.input_of(&p, &x, &a);
                let back = s.action_of(&p, &x, &u);
                for k in 0..4 {
                    assert!(
                        (back[k] - a[k]).abs() < 1e-9,
                        "{:?}: {a:?} -> {back:?}",
                        s.action_mode
                    );
                }
            }
        }
    }

    #[test]
    fn a_rate_gain_above_one_over_dt_or_no_yaw_authority_is_refused() {
        let s = ctbr();
        let p = QuadParams::default();
        assert!(s.check(0.1, &p).is_ok());
        let e = s.check(0.2, &p).unwrap_err();
        assert!(matches!(e, Error::InvalidArgument { ref name, .. } if name == "ctbr_rate_gain"));
        assert!(ActionSettings::default().check(0.2, &p).is_ok());
        let no_yaw = QuadParams { k_moment: 0.0, ..p };
        let e = s.check(0.05, &no_yaw).unwrap_err();
        assert!(matches!(e, Error::InvalidArgument { ref name, .. } if name == "k_moment"));
        assert!(ActionSettings::default().check(0.05, &no_yaw).is_ok());
    }
}
