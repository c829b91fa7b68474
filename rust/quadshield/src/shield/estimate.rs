//! The robust shield's estimates: what its model lacks, learnt from its own one-step prediction
//! errors at the observed states.
//!
//! Each step the shield predicts the state it will observe next (its model: the believed
//! vehicle, the declared drag and motor lag, the estimates below). The error of that prediction
//! is folded into three estimates:
//!
//! - the **mass**, from the error of the world acceleration along the thrust axis: a thrust
//!   acceleration `a = T/m` short by `δa` says `1/m` is short by `δa / T` (the mass, and the
//!   common part of the thrust coefficients' errors, which the estimate cannot tell apart);
//! - the **inertia** about each body axis, from the error of the angular acceleration on the
//!   steps whose torque is large enough to tell;
//! - an **acceleration** in the world frame, from the rest of the velocity error (wind, drag the
//!   declaration misses, thrust noise): weight `estimate_gain`, norm at most `estimate_max`.
//!
//! The mass and the inertia are constant over an episode: each is the running mean of its
//! steps' evidence (gain `1/(n + 1)` at its n-th informative step, down to a tenth of
//! `estimate_gain`), within [`RANGE`] times the nominal value either way. All three start from
//! the nominal vehicle and zero at every reset. While the mass estimate is young the shield
//! verifies on both ends of an interval around it ([`Estimates::mass_interval`]).

use nalgebra::Vector3;

use crate::disturbance::DisturbanceSettings;
use crate::model::{self, Input, State};
use crate::params::QuadParams;

/// The mass and inertia estimates stay within this factor of the nominal values (either way).
pub const RANGE: f64 = 1.5;
/// The mass is estimated only from steps whose thrust acceleration is above this share of g
/// (the error along the thrust axis says little of the mass when the motors are nearly off).
const MIN_THRUST: f64 = 0.3;
/// An inertia is estimated only from steps whose angular acceleration from the torque is above
/// this (rad/s²): below it the thrust noise's torque swamps the evidence.
const MIN_ANGULAR_ACCELERATION: f64 = 20.0;

/// Below this half-width (a share of the nominal mass) the mass interval is taken as known.
const MASS_SPREAD_MIN: f64 = 0.01;

/// The largest angular acceleration estimate (rad/s²) per axis.
const MAX_ANGULAR: f64 = 50.0;

/// What the shield has learnt of one vehicle this episode, and what it predicted for the next
/// step's evidence.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Estimates {
    /// The acceleration (m/s², N) the model lacks.
    pub accel: [f64; 3],
    /// The angular acceleration (rad/s², B) the model lacks (the torque of the motors'
    /// unequal thrust coefficients) and its informative steps per axis.
    pub angular: [f64; 3],
    /// Informative steps of each axis of the angular estimate.
    pub angular_steps: [u32; 3],
    /// The mass estimate (kg; None: the nominal mass) and its informative steps.
    pub mass: Option<f64>,
    /// Informative steps of the mass estimate.
    pub mass_steps: u32,
    /// The ratio of the nominal to the estimated inertia about each body axis (None: 1) and
    /// each one's informative steps.
    pub inertia_ratio: Option<[f64; 3]>,
    /// Informative steps of each inertia ratio.
    pub inertia_steps: [u32; 3],
    /// The predicted thrust acceleration (m/s², believed vehicle) of the step in flight.
    pub(crate) thrust_accel: f64,
    /// The predicted angular acceleration from the torque (rad/s², body, nominal inertia) of
    /// the step in flight.
    pub(crate) torque_accel: [f64; 3],
}

impl Estimates {
    /// The vehicle the shield believes in: the nominal one with the estimated mass and inertia
    /// (when `vehicle`; else the nominal one).
    pub fn believed(&self, nominal: &QuadParams, vehicle: bool) -> QuadParams {
        let mut p = *nominal;
        if vehicle {
            if let Some(m) = self.mass {
                p.mass = m;
            }
            if let Some(r) = self.inertia_ratio {
                for ((j, j0), r) in p.inertia.iter_mut().zip(nominal.inertia).zip(r) {
                    *j = j0 / r;
                }
            }
        }
        p
    }

    /// The lightest and the heaviest vehicle of the mass interval around the believed vehicle
    /// `p` (the nominal one `nominal`) under the declared disturbance `d` at control period
    /// `dt`: as wide as the declared mass and thrust errors before the first informative step
    /// (or always, unless `learning`), then three standard errors of the estimate (one step's
    /// error from the declared thrust and velocity noise, shrinking as `1/√n`), within the
    /// declared range. None when narrower than 1 % of the nominal mass.
    pub fn mass_interval(
        &self,
        nominal: &QuadParams,
        p: &QuadParams,
        d: &DisturbanceSettings,
        dt: f64,
        learning: bool,
    ) -> Option<[QuadParams; 2]> {
        let declared = d.mass_error + d.thrust_error;
        let sigma_v = d.noise_velocity / (dt * nominal.gravity);
        let sigma_1 = ((0.5 * d.thrust_noise).powi(2) + 2.0 * sigma_v * sigma_v).sqrt();
        let n = self.mass_steps;
        let half = if learning && n > 0 {
            declared.min(3.0 * sigma_1 / f64::from(n).sqrt())
        } else {
            declared
        } * nominal.mass;
        if half <= MASS_SPREAD_MIN * nominal.mass {
            return None;
        }
        let (lo, hi) = (
            nominal.mass * (1.0 - declared),
            nominal.mass * (1.0 + declared),
        );
        let with = |mass: f64| QuadParams { mass, ..*p };
        Some([with((p.mass - half).max(lo)), with((p.mass + half).min(hi))])
    }

    /// Records what the prediction of the step in flight expects: the mean input `mean` over
    /// it on the believed vehicle `p` (the nominal one `nominal`).
    pub fn predicted(&mut self, nominal: &QuadParams, p: &QuadParams, mean: &Input) {
        self.thrust_accel = p.k_thrust * mean.iter().sum::<f64>() / p.mass;
        let (lx, kt, km) = (p.arm_length, p.k_thrust, p.k_moment);
        let j = nominal.inertia;
        // The engine's mixing: roll ℓkT(u1 − u3), pitch ℓkT(u2 − u0), yaw km(u0 − u1 + u2 − u3).
        self.torque_accel = [
            lx * kt * (mean[1] - mean[3]) / j[0],
            lx * kt * (mean[2] - mean[0]) / j[1],
            km * (mean[0] - mean[1] + mean[2] - mean[3]) / j[2],
        ];
    }

    /// Folds the error of the prediction `pred` at the observed state `x` (period `dt`) into the
    /// estimates: the mass and the inertia when `vehicle`, the acceleration with weight `gain`
    /// (norm at most `max`).
    #[allow(clippy::too_many_arguments)]
    pub fn update(
        &mut self,
        nominal: &QuadParams,
        x: &State,
        pred: &State,
        dt: f64,
        gain: f64,
        max: f64,
        vehicle: bool,
    ) {
        let rot = model::rotation(x);
        let w = rot * model::vel_body(x);
        let wp = model::rotation(pred) * model::vel_body(pred);
        let mut err = (w - wp) / dt;
        let slow = 0.1 * gain;
        if vehicle && self.thrust_accel > MIN_THRUST * nominal.gravity {
            let n: Vector3<f64> = rot.column(2).into();
            let along = err.dot(&n);
            let m_hat = self.mass.unwrap_or(nominal.mass);
            let k = (1.0 / f64::from(self.mass_steps + 1)).max(slow);
            let inv = (1.0 / m_hat + k * along / (self.thrust_accel * m_hat))
                .clamp(1.0 / (nominal.mass * RANGE), RANGE / nominal.mass);
            let m = 1.0 / inv;
            if m.is_finite() {
                self.mass = Some(m);
                self.mass_steps = self.mass_steps.saturating_add(1);
            }
            err -= n * along;
        }
        if vehicle {
            let (o, op) = (model::rate_body(x), model::rate_body(pred));
            let mut ratio = self.inertia_ratio.unwrap_or([1.0; 3]);
            let mut learnt = false;
            for i in 0..3 {
                let a = self.torque_accel[i];
                let e = (o[i] - op[i]) / dt;
                if a.abs() > MIN_ANGULAR_ACCELERATION {
                    // α = r α_nom: an error δα says r is short by δα / α_nom.
                    let k = (1.0 / f64::from(self.inertia_steps[i] + 1)).max(slow);
                    let r = ratio[i] + k * e / a;
                    if r.is_finite() {
                        ratio[i] = r.clamp(1.0 / RANGE, RANGE);
                        self.inertia_steps[i] = self.inertia_steps[i].saturating_add(1);
                        learnt = true;
                    }
                } else {
                    // Little torque asked: the error is the torque nobody asked for.
                    let k = (1.0 / f64::from(self.angular_steps[i] + 1)).max(slow);
                    let b = self.angular[i] + k * e;
                    if b.is_finite() {
                        self.angular[i] = b.clamp(-MAX_ANGULAR, MAX_ANGULAR);
                        self.angular_steps[i] = self.angular_steps[i].saturating_add(1);
                    }
                }
            }
            if learnt {
                self.inertia_ratio = Some(ratio);
            }
        }
        let mut e = Vector3::from(self.accel) + err * gain;
        let n = e.norm();
        if n > max {
            e *= max / n;
        }
        if e.iter().all(|v| v.is_finite()) {
            self.accel = e.into();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{step_forced, Forcing, STATE_DIM};
    use crate::rng::Rng;

    /// A vehicle 20 % lighter than nominal with unequal motors (a torque the model lacks) and a
    /// steady push, flown at the hover input with small random variations: the estimates, fed
    /// the shield's own predictions as the filter feeds them, find the mass, the push and the
    /// torque's angular acceleration.
    #[test]
    fn the_estimates_find_the_mass_the_torque_and_the_push() {
        let nominal = QuadParams::default();
        let truth = QuadParams {
            mass: 0.8 * nominal.mass,
            ..nominal
        };
        let gains = [1.04, 1.0, 0.97, 1.0];
        let plant = Forcing {
            accel: [0.6, -0.3, 0.0],
            thrust_gain: gains,
            ..Forcing::NONE
        };
        // Every step starts level and still at the same place (only the evidence matters).
        let mut x = [0.0; STATE_DIM];
        x[2] = 2.0;
        x[3] = 1.0;
        let mut est = Estimates::default();
        let mut rng = Rng::new(3);
        let dt = 0.05;
        for _ in 0..400 {
            // A level hold: the believed hover input with small random variations.
            let p = est.believed(&nominal, true);
            let hover = p.hover_input();
            let u: Input = std::array::from_fn(|_| hover * (1.0 + 0.05 * rng.range(-1.0, 1.0)));
            let model = Forcing {
                accel: est.accel,
                angular: est.angular,
                ..Forcing::NONE
            };
            let pred = step_forced(&p, &x, &u, &u, &model, dt, 1).0;
            est.predicted(&nominal, &p, &u);
            let next = step_forced(&truth, &x, &u, &u, &plant, dt, 1).0;
            est.update(&nominal, &next, &pred, dt, 0.2, 5.0, true);
        }
        // The mass absorbs the mean thrust gain too: the truth is m / mean(gain).
        let mean_gain: f64 = gains.iter().sum::<f64>() / 4.0;
        let m = est.mass.expect("estimated");
        assert!(
            (m - truth.mass / mean_gain).abs() < 0.01 * truth.mass,
            "mass {m}"
        );
        // The unequal motors' torque at the hover input, as angular accelerations.
        let u = truth.mass * truth.gravity / (4.0 * truth.k_thrust * mean_gain);
        let lk = truth.arm_length * truth.k_thrust;
        let want = [
            lk * u * (gains[1] - gains[3]) / truth.inertia[0],
            lk * u * (gains[2] - gains[0]) / truth.inertia[1],
        ];
        for (got, want) in est.angular.iter().zip(want) {
            assert!(
                (got - want).abs() < 0.15 * want.abs().max(1.0),
                "{got} against {want}"
            );
        }
        assert!((est.accel[0] - 0.6).abs() < 0.1 && (est.accel[1] + 0.3).abs() < 0.1);
    }

    #[test]
    fn the_estimates_stay_within_their_range() {
        let nominal = QuadParams::default();
        let mut est = Estimates::default();
        let mut x = [0.0; STATE_DIM];
        x[3] = 1.0;
        let mut pred = x;
        pred[9] = 10.0; // a wildly wrong prediction, step after step
        est.predicted(&nominal, &nominal, &[nominal.hover_input(); 4]);
        for _ in 0..50 {
            est.update(&nominal, &x, &pred, 0.05, 0.2, 5.0, true);
            est.predicted(
                &nominal,
                &est.believed(&nominal, true),
                &[nominal.hover_input(); 4],
            );
        }
        let m = est.mass.unwrap();
        assert!(m <= nominal.mass * RANGE + 1e-12 && m >= nominal.mass / RANGE - 1e-12);
        assert!(Vector3::from(est.accel).norm() <= 5.0 + 1e-12);
    }
}
