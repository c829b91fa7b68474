//! The plant's effects: what makes the simulated vehicle differ from the model its controllers
//! know (wind and gusts through rotor drag, motor dynamics, thrust errors and noise, mass and
//! inertia errors, observation noise, a control delay). Every effect is off by default: the
//! plant is then the paper's model exactly. The equations are in `docs/model.md`.
//!
//! Each vehicle draws its effects from a stream of its own ([`Plant`]), separate from the one
//! that draws its starts and obstacles: the same seed gives the same episodes with and without
//! disturbance, and the results never depend on the number of threads.

use std::f64::consts::TAU;

use crate::error::{Error, Result};
use crate::model::{self, Forcing, Input, State, INPUT_DIM};
use crate::params::QuadParams;
use crate::rng::Rng;
use crate::schema::{settings, Range, SettingsCheck};

/// The longest control delay (control steps).
pub const MAX_DELAY: usize = 20;

settings! {
    /// The plant's effects (all off by default). `"realistic"` is [`DisturbanceSettings::realistic`].
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct DisturbanceSettings: "disturbance", "disturbance setting" {
        /// Largest mean wind speed (m/s): each episode draws its speed uniformly in [0, wind_speed], in a uniformly random horizontal direction.
        wind_speed: f64 = 0.0, range = Range::NonNegative;
        /// Standard deviation (m/s) of the gusts on each world axis: a stationary Ornstein–Uhlenbeck process added to the mean wind.
        gust_std: f64 = 0.0, range = Range::NonNegative;
        /// Correlation time (s) of the gusts.
        gust_time: f64 = 1.0, range = Range::Positive;
        /// Rotor drag coefficients D (1/s) along the body axes: the aerodynamic acceleration is −D (v − Qᵀ w_air) in B. The wind acts through it.
        drag: [f64; 3] = [0.0; 3], range = Range::NonNegative, broadcast = true;
        /// Time constant τ (s) of first-order motors: ṁ = (u − m)/τ (0: the motors follow the command at once).
        motor_time_constant: f64 = 0.0, range = Range::closed(0.0, 1.0);
        /// Thrust coefficient error: each episode scales each motor's thrust by U[1 − e, 1 + e].
        thrust_error: f64 = 0.0, range = Range::closed_open(0.0, 1.0);
        /// Thrust noise: each motor's thrust is scaled by 1 + σ·n at every control step (n standard normal).
        thrust_noise: f64 = 0.0, range = Range::closed(0.0, 0.5);
        /// Mass error: each episode scales the mass by U[1 − e, 1 + e] (the motors stay the nominal vehicle's).
        mass_error: f64 = 0.0, range = Range::closed_open(0.0, 1.0);
        /// Inertia error: each episode scales each inertia entry by U[1 − e, 1 + e].
        inertia_error: f64 = 0.0, range = Range::closed_open(0.0, 1.0);
        /// Observation noise (m): standard deviation added to each position coordinate.
        noise_position: f64 = 0.0, range = Range::NonNegative;
        /// Observation noise (m/s): standard deviation added to each body velocity entry.
        noise_velocity: f64 = 0.0, range = Range::NonNegative;
        /// Observation noise (rad): standard deviation of a small rotation about each body axis applied to the attitude.
        noise_attitude: f64 = 0.0, range = Range::closed(0.0, 0.5);
        /// Observation noise (rad/s): standard deviation added to each body rate.
        noise_rate: f64 = 0.0, range = Range::NonNegative;
        /// Control delay (control steps): the motors receive the input sent `delay` steps before (hover before the first).
        delay: usize = 0, range = Range::Count { lo: 0, hi: MAX_DELAY };
    }
}

impl SettingsCheck for DisturbanceSettings {
    fn check_fields(&self, prefix: &str) -> Result<()> {
        let windy = self.wind_speed > 0.0 || self.gust_std > 0.0;
        if windy && self.drag.iter().all(|d| *d == 0.0) {
            return Err(Error::invalid(
                format!("{prefix}drag"),
                "must be positive on some axis when there is wind (wind_speed or gust_std > 0): \
                 the wind acts on the vehicle through the drag",
            ));
        }
        Ok(())
    }

    fn preset_names() -> &'static [&'static str] {
        DisturbanceSettings::PRESETS
    }

    fn preset_named(key: &str, name: &str) -> Result<Self> {
        DisturbanceSettings::preset(name).map_err(|_| {
            Error::invalid(
                key,
                format!(
                    "must be a dict of disturbance settings or one of {:?}, got '{name}'",
                    DisturbanceSettings::PRESETS
                ),
            )
        })
    }
}

impl DisturbanceSettings {
    /// The presets, the default first.
    pub const PRESETS: &'static [&'static str] = &["none", "realistic"];

    /// A small quadrotor outdoors: mean wind up to 3 m/s, gusts of 1 m/s, rotor drag
    /// D = (0.4, 0.4, 0.2)/s, motors of τ = 30 ms, ±5 % thrust coefficient per motor, 5 % thrust
    /// noise, observation noise of 1 cm, 2 cm/s, 0.5° and 0.02 rad/s, mass and inertia ±20 %,
    /// no delay.
    pub fn realistic() -> Self {
        DisturbanceSettings {
            wind_speed: 3.0,
            gust_std: 1.0,
            gust_time: 1.0,
            drag: [0.4, 0.4, 0.2],
            motor_time_constant: 0.03,
            thrust_error: 0.05,
            thrust_noise: 0.05,
            mass_error: 0.2,
            inertia_error: 0.2,
            noise_position: 0.01,
            noise_velocity: 0.02,
            noise_attitude: 0.5f64.to_radians(),
            noise_rate: 0.02,
            delay: 0,
        }
    }

    /// The preset `name`: `"none"` or `"realistic"`.
    pub fn preset(name: &str) -> Result<Self> {
        match name {
            "none" => Ok(DisturbanceSettings::default()),
            "realistic" => Ok(DisturbanceSettings::realistic()),
            other => Err(Error::invalid(
                "disturbance",
                format!("unknown disturbance preset '{other}'; expected 'none' or 'realistic'"),
            )),
        }
    }

    /// Whether the plant differs from the model at all.
    pub fn is_active(&self) -> bool {
        *self != DisturbanceSettings::default()
    }

    /// Whether the plant's forces differ from the model's (the forced integrator is needed).
    pub fn forces(&self) -> bool {
        self.drag.iter().any(|d| *d > 0.0)
            || self.motor_time_constant > 0.0
            || self.thrust_error > 0.0
            || self.thrust_noise > 0.0
    }

    /// Whether the observation differs from the state.
    pub fn noisy(&self) -> bool {
        self.noise_position > 0.0
            || self.noise_velocity > 0.0
            || self.noise_attitude > 0.0
            || self.noise_rate > 0.0
    }

    /// What the controllers may know of the plant: the declared drag and motor time constant
    /// (identified on the bench, unlike the wind, the errors and the noise).
    pub fn declared(&self) -> Forcing {
        Forcing {
            drag: self.drag,
            motor_time_constant: self.motor_time_constant,
            ..Forcing::NONE
        }
    }

    /// Checks the delay against the episode length (the rest is checked field by field).
    pub fn check_episode(&self, max_steps: usize) -> Result<()> {
        if self.delay >= max_steps {
            return Err(Error::invalid(
                "disturbance.delay",
                format!(
                    "must be shorter than the episode (max_steps = {max_steps}), got {}",
                    self.delay
                ),
            ));
        }
        Ok(())
    }
}

/// One vehicle's plant: its episode's draws (mean wind, thrust gains) and its processes (gusts,
/// motors, the inputs in flight), with the stream they are drawn from.
#[derive(Debug, Clone)]
pub struct Plant {
    /// The mean wind this episode (m/s, N).
    pub wind_mean: [f64; 3],
    /// The gusts now (m/s, N).
    pub gust: [f64; 3],
    /// Each motor's thrust gain this episode (1 ± thrust_error).
    pub thrust_gain: [f64; INPUT_DIM],
    /// The motors' states (input units).
    pub motors: Input,
    /// The inputs in flight, oldest first (the first `delay` entries).
    pub(crate) queue: [Input; MAX_DELAY],
    /// The stream its effects are drawn from.
    pub(crate) rng: Rng,
}

/// The stream of the plant of the vehicle seeded `seed` (distinct from the vehicle's own).
fn stream(seed: u64) -> Rng {
    Rng::new(seed ^ 0xD1B5_4A32_D192_ED03)
}

impl Plant {
    /// A plant drawing from the stream of `seed` (distinct from the vehicle's own stream).
    pub fn new(seed: u64) -> Self {
        Plant {
            wind_mean: [0.0; 3],
            gust: [0.0; 3],
            thrust_gain: [1.0; INPUT_DIM],
            motors: [0.0; INPUT_DIM],
            queue: [[0.0; INPUT_DIM]; MAX_DELAY],
            rng: stream(seed),
        }
    }

    /// Restarts the stream from `seed`.
    pub fn reseed(&mut self, seed: u64) {
        self.rng = stream(seed);
    }

    /// A new episode of `nominal`: returns the true vehicle (mass and inertia errors) and draws
    /// the wind, the gusts (from their stationary law) and the thrust gains; the motors and the
    /// inputs in flight start at the nominal hover input. Draws nothing when nothing is on.
    pub fn reset(&mut self, s: &DisturbanceSettings, nominal: &QuadParams) -> QuadParams {
        let mut p = *nominal;
        let r = &mut self.rng;
        if s.mass_error > 0.0 {
            p.mass *= r.range(1.0 - s.mass_error, 1.0 + s.mass_error);
        }
        if s.inertia_error > 0.0 {
            for j in &mut p.inertia {
                *j *= r.range(1.0 - s.inertia_error, 1.0 + s.inertia_error);
            }
        }
        self.wind_mean = [0.0; 3];
        if s.wind_speed > 0.0 {
            let (speed, dir) = (r.range(0.0, s.wind_speed), r.range(0.0, TAU));
            self.wind_mean = [speed * dir.cos(), speed * dir.sin(), 0.0];
        }
        self.gust = [0.0; 3];
        if s.gust_std > 0.0 {
            for g in &mut self.gust {
                *g = s.gust_std * r.fast_normal();
            }
        }
        self.thrust_gain = [1.0; INPUT_DIM];
        if s.thrust_error > 0.0 {
            for g in &mut self.thrust_gain {
                *g = r.range(1.0 - s.thrust_error, 1.0 + s.thrust_error);
            }
        }
        let hover = [nominal
            .hover_input()
            .clamp(nominal.motor_min, nominal.motor_max); INPUT_DIM];
        self.motors = hover;
        self.queue = [hover; MAX_DELAY];
        p
    }

    /// Sends `u` into the delay line: returns the input that reaches the motors this step.
    #[inline]
    pub fn send(&mut self, s: &DisturbanceSettings, u: Input) -> Input {
        let d = s.delay;
        if d == 0 {
            return u;
        }
        let out = self.queue[0];
        self.queue.copy_within(1..d, 0);
        self.queue[d - 1] = u;
        out
    }

    /// The inputs sent but not yet at the motors, oldest first (the next to arrive first):
    /// `delay` entries.
    #[inline]
    pub fn in_flight(&self, s: &DisturbanceSettings) -> &[Input] {
        &self.queue[..s.delay]
    }

    /// The forcing of this control step (the gusts as they are now, the thrust noise drawn).
    #[inline]
    pub fn forcing(&mut self, s: &DisturbanceSettings) -> Forcing {
        let mut gain = self.thrust_gain;
        if s.thrust_noise > 0.0 {
            for g in &mut gain {
                *g *= (1.0 + s.thrust_noise * self.rng.fast_normal()).max(0.0);
            }
        }
        Forcing {
            drag: s.drag,
            air: std::array::from_fn(|i| self.wind_mean[i] + self.gust[i]),
            accel: [0.0; 3],
            angular: [0.0; 3],
            motor_time_constant: s.motor_time_constant,
            thrust_gain: gain,
        }
    }

    /// Advances the gusts over one control period `dt` (the exact discretisation of the
    /// Ornstein–Uhlenbeck process).
    #[inline]
    pub fn advance(&mut self, s: &DisturbanceSettings, dt: f64) {
        if s.gust_std > 0.0 {
            let a = (-dt / s.gust_time).exp();
            let b = s.gust_std * (1.0 - a * a).sqrt();
            for g in &mut self.gust {
                *g = a * *g + b * self.rng.fast_normal();
            }
        }
    }

    /// What a sensor reports of the true state `x`: the state with the observation noise (the
    /// attitude turned by a small random rotation about the body axes).
    #[inline]
    pub fn observe(&mut self, s: &DisturbanceSettings, x: &State) -> State {
        let mut y = *x;
        if !s.noisy() {
            return y;
        }
        let r = &mut self.rng;
        for (range, sd) in [
            (0..3, s.noise_position),
            (7..10, s.noise_velocity),
            (10..13, s.noise_rate),
        ] {
            if sd > 0.0 {
                for v in &mut y[range] {
                    *v += sd * r.fast_normal();
                }
            }
        }
        if s.noise_attitude > 0.0 {
            let e: [f64; 3] = std::array::from_fn(|_| 0.5 * s.noise_attitude * r.fast_normal());
            // q ⊗ (1, e): a body-frame rotation by the angles 2e (small), then normalised.
            let (qs, qa, qb, qc) = (x[3], x[4], x[5], x[6]);
            y[3] = qs - qa * e[0] - qb * e[1] - qc * e[2];
            y[4] = qa + qs * e[0] + qb * e[2] - qc * e[1];
            y[5] = qb + qs * e[1] + qc * e[0] - qa * e[2];
            y[6] = qc + qs * e[2] + qa * e[1] - qb * e[0];
            model::normalize_quaternion(&mut y);
        }
        y
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::schema::{Settings, Value};

    #[test]
    fn presets_and_checks() {
        assert!(!DisturbanceSettings::default().is_active());
        let r = DisturbanceSettings::realistic();
        assert!(r.is_active() && r.forces() && r.noisy());
        assert!(r.validate().is_ok());
        let windy = DisturbanceSettings {
            wind_speed: 2.0,
            ..Default::default()
        };
        let e = windy.validate().unwrap_err();
        assert!(matches!(e, Error::InvalidArgument { ref name, .. } if name == "drag"));
        let e = DisturbanceSettings::from_value_on(
            Default::default(),
            "",
            &Value::map(&[("motor_time_constant", Value::Float(-0.1))]),
        )
        .unwrap_err();
        assert!(
            matches!(e, Error::InvalidArgument { ref name, .. } if name == "motor_time_constant")
        );
        assert!(r.check_episode(1000).is_ok());
        assert!(DisturbanceSettings { delay: 5, ..r }
            .check_episode(5)
            .is_err());
    }

    /// The delay line hands the inputs over `delay` steps late, hover first.
    #[test]
    fn delay_line_is_first_in_first_out() {
        let s = DisturbanceSettings {
            delay: 3,
            ..Default::default()
        };
        let p = QuadParams::default();
        let mut plant = Plant::new(1);
        plant.reset(&s, &p);
        let h = p.hover_input();
        let mut got = Vec::new();
        for k in 0..6 {
            let inflight: Vec<f64> = plant.in_flight(&s).iter().map(|u| u[0]).collect();
            assert_eq!(inflight.len(), 3);
            let out = plant.send(&s, [k as f64; 4]);
            assert_eq!(out[0], inflight[0]);
            got.push(out[0]);
        }
        assert_eq!(got, vec![h, h, h, 0.0, 1.0, 2.0]);
    }

    /// The gusts keep their stationary standard deviation and correlation time.
    #[test]
    fn gusts_are_stationary() {
        let s = DisturbanceSettings {
            gust_std: 1.5,
            gust_time: 0.5,
            drag: [0.3; 3],
            ..Default::default()
        };
        let mut plant = Plant::new(4);
        plant.reset(&s, &QuadParams::default());
        let (dt, n) = (0.05, 400_000);
        let (mut m2, mut lag) = (0.0, 0.0);
        let mut prev = plant.gust[0];
        for _ in 0..n {
            plant.advance(&s, dt);
            let g = plant.gust[0];
            m2 += g * g;
            lag += g * prev;
            prev = g;
        }
        let var = m2 / n as f64;
        assert!((var.sqrt() - 1.5).abs() < 0.05, "std {}", var.sqrt());
        let rho = lag / n as f64 / var;
        assert!(
            (rho - (-dt / 0.5f64).exp()).abs() < 0.01,
            "lag-1 correlation {rho}"
        );
    }
}
