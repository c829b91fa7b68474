//! What the shield sees of the world besides the vehicle.

use crate::error::{Error, Result};
use crate::model::{self, Forcing, Input, State};
use crate::params::QuadParams;
use crate::scenario::{validate_spheres, Obstacles, Sphere};
use crate::schema::{Settings, Value};
use crate::settings::EnvSettings;

/// Another vehicle of a shared airspace, as the shield's pairwise rows see it: its look-ahead
/// point `s = r + λ (n − e3)` and that point's velocity `ṡ` (N, m and m/s), and its reach (m):
/// its radius plus the bound `λ ‖n − e3‖` on how far the point strays from its centre under
/// the tilt limit (see `RowBuilder::neighbour`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Neighbour {
    /// The look-ahead point `s` (m, N).
    pub point: [f64; 3],
    /// Its velocity `ṡ` (m/s, N).
    pub velocity: [f64; 3],
    /// Radius plus look-ahead inflation (m).
    pub reach: f64,
}

/// What the shield sees of the world besides the vehicle: the vehicle's spheres this episode
/// and the environment's settings (vehicle radius, ground, ceiling, walls, control period,
/// sub-steps and divergence threshold); in a shared airspace the nearest other vehicles; under
/// disturbance also the inputs in flight to the motors, and (set by the robust shield) its
/// model's forcing and its margin.
#[derive(Debug, Clone, Copy)]
pub struct World<'a> {
    /// The spheres to avoid (the vehicle's obstacles this episode).
    pub spheres: &'a [Sphere],
    /// The other vehicles of its airspace the QP keeps apart from (one pairwise row each; empty
    /// alone). The airspace-wide verification compares flights instead (`docs/airspace_shield.md`).
    pub neighbours: &'a [Neighbour],
    /// The environment: the arena, the vehicle radius, the control period and its sub-steps.
    pub env: &'a EnvSettings,
    /// The inputs sent but not yet at the motors (a control delay), oldest first.
    pub pending: &'a [Input],
    /// What the shield's model adds to the engine's model (the declared drag, the disturbance
    /// estimate); [`Forcing::NONE`] for the plain shield.
    pub model: Forcing,
    /// Clearance (m) the shield keeps from every constraint besides its own margins (the robust
    /// shield's margin; 0 for the plain shield).
    pub margin: f64,
    /// The motors' state (input units) in the shield's model when its model has a motor lag
    /// (the robust shield tracks it from the inputs it sent); None: the motors start each step
    /// at their command.
    pub motors: Option<Input>,
    /// The robust shield's push: an acceleration (m/s²) toward the nearest constraint that its
    /// rollouts add over their first `push_time` seconds (what its model cannot predict: the
    /// attitude the thrust noise knocks about); 0 for none.
    pub push: f64,
    /// How long (s) the push lasts from the start of each rollout (at `push_speed` and above).
    pub push_time: f64,
    /// The start speed (m/s) at and above which the push lasts `push_time`; below it, the push
    /// lasts in proportion to the speed (0: always `push_time`).
    pub push_speed: f64,
}

/// The motors' lag of a world's model over one control period `dt`: a first-order motor of time
/// constant τ starting at `m₀` delivers on average `(1 − β) u + β m₀` of its command `u`, with
/// `β = (τ/dt)(1 − e^{−dt/τ})`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorLag {
    /// The share of the period's mean input still from the motors' start.
    pub beta: f64,
    /// The motors' state at the start of the period.
    pub motors: Input,
}

impl MotorLag {
    /// The lag of the world's model (None when its motors follow their command).
    pub fn of(world: &World<'_>) -> Option<MotorLag> {
        let tau = world.model.motor_time_constant;
        let motors = world.motors?;
        (tau > 0.0).then(|| {
            let r = world.env.dt / tau;
            MotorLag {
                beta: (1.0 - (-r).exp()) / r,
                motors,
            }
        })
    }

    /// The mean input over the period under the command `u`.
    #[inline]
    pub fn mean(&self, u: &Input) -> Input {
        std::array::from_fn(|k| (1.0 - self.beta) * u[k] + self.beta * self.motors[k])
    }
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
        World {
            spheres,
            neighbours: &[],
            env,
            pending: &[],
            model: Forcing::NONE,
            margin: 0.0,
            motors: None,
            push: 0.0,
            push_time: 0.0,
            push_speed: 0.0,
        }
    }

    /// How long (s) the push lasts in a rollout from `x0`: `push_time`, in proportion to the
    /// start's speed below `push_speed` (a vehicle at rest is not pushed).
    #[inline]
    pub fn push_duration(&self, x0: &State) -> f64 {
        if self.push_speed <= 0.0 {
            return self.push_time;
        }
        let speed = (model::rotation(x0) * model::vel_body(x0)).norm();
        self.push_time * (speed / self.push_speed).min(1.0)
    }

    /// This world with the inputs in flight to the motors.
    pub fn with_pending(self, pending: &'a [Input]) -> Self {
        World { pending, ..self }
    }

    /// This world with the other vehicles of the airspace the QP keeps apart from.
    pub fn with_neighbours(self, neighbours: &'a [Neighbour]) -> Self {
        World { neighbours, ..self }
    }

    /// One control period of the shield's model from motors in state `motors`: the engine's
    /// model, plus the world's forcing when it has one. Returns the state and the motors.
    #[inline(always)]
    pub fn model_step_motors(
        &self,
        p: &QuadParams,
        x: &State,
        motors: &Input,
        u: &Input,
    ) -> (State, Input) {
        let e = self.env;
        if self.model == Forcing::NONE {
            (model::step(p, x, u, e.dt, e.substeps), *u)
        } else {
            model::step_forced(p, x, motors, u, &self.model, e.dt, e.substeps)
        }
    }

    /// One control period of the shield's model from the world's motor state: the engine's
    /// model, plus the world's forcing when it has one (the motors start at `u` when the world
    /// has no motor state). Returns the state and the motors after it.
    #[inline]
    pub fn model_step(&self, p: &QuadParams, x: &State, u: &Input) -> (State, Input) {
        self.model_step_motors(p, x, self.motors.as_ref().unwrap_or(u), u)
    }

    /// This world with the motors in state `motors` (kept as None when the world has no motor
    /// state: its model has no lag).
    #[inline]
    pub fn at_motors(self, motors: Input) -> Self {
        World {
            motors: self.motors.map(|_| motors),
            ..self
        }
    }

    /// Checks the spheres and the environment; the error names the offending field.
    pub fn validate(&self) -> Result<()> {
        validate_spheres("obstacles", self.spheres)?;
        self.env.validate()
    }

    /// The least clearance (m) of `x` to the constraints [`World::unsafe_state`] tests: the
    /// spheres (vehicle radius included), the ceiling and the walls less the margin, the ground
    /// without it; negative where the state is unsafe (for a state that has not diverged: a
    /// finite one).
    #[inline(always)]
    pub fn clearance(&self, x: &State) -> f64 {
        let m = self.margin;
        let e = self.env;
        let w = e.arena_half_width - m;
        let r = [x[0], x[1], x[2]];
        let planes = (w - r[0].abs())
            .min(w - r[1].abs())
            .min(e.ceiling - m - r[2])
            .min(r[2] - e.ground_height);
        self.spheres.iter().fold(planes, |c, s| {
            c.min(s.signed_distance(&r) - e.vehicle_radius - m)
        })
    }

    /// Whether state `x` is one the episode counts as unsafe: inside a sphere (vehicle radius
    /// included), below the ground, out of the arena or diverged (the batch's end conditions),
    /// the spheres, ceiling and walls moved in by the world's `margin` (not the ground: a
    /// vehicle resting on it is safe; the rest set keeps the margin from it).
    #[inline]
    pub fn unsafe_state(&self, x: &State) -> bool {
        self.env.diverged(x) || self.clearance(x) < 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// β is the share of the motors' start in their mean over the period: the mean of the exact
    /// solution `u + (m₀ − u) e^{−t/τ}`, integrated numerically.
    #[test]
    fn the_lag_is_the_motors_mean_over_the_period() {
        let env = EnvSettings::default();
        let world = World {
            model: Forcing {
                motor_time_constant: 0.03,
                ..Forcing::NONE
            },
            motors: Some([1.0, 2.0, 1.5, 0.5]),
            ..World::of(&env, &[])
        };
        let lag = MotorLag::of(&world).expect("a lag");
        let u = [2.0, 1.0, 1.5, 2.5];
        let mean = lag.mean(&u);
        let n = 20_000;
        for k in 0..4 {
            let m0 = world.motors.unwrap()[k];
            let avg: f64 = (0..n)
                .map(|i| {
                    let t = env.dt * (i as f64 + 0.5) / n as f64;
                    u[k] + (m0 - u[k]) * (-t / 0.03).exp()
                })
                .sum::<f64>()
                / n as f64;
            assert!(
                (mean[k] - avg).abs() < 1e-8,
                "{k}: {} against {avg}",
                mean[k]
            );
        }
        // No motor state, or no lag: none.
        assert!(MotorLag::of(&World::of(&env, &[])).is_none());
        let instant = World {
            motors: Some([1.0; 4]),
            ..World::of(&env, &[])
        };
        assert!(MotorLag::of(&instant).is_none());
    }
}
