//! Settings of an environment batch: plain structs with documented defaults and `validate()`.

use crate::error::{finite, non_negative, positive, Error, Result};
use crate::params::QuadParams;
use crate::scenario::{CircleReference, ObstacleField, Obstacles};

/// Reward of one control step:
/// `exp(−‖r − r_ref‖ / tracking_scale) − effort_weight · ‖a‖² / 4
///  − intervention_weight · ‖u − u_nom‖ / (u_max − u_min)` (the shield's correction, 0 without a
/// shield), minus `crash_penalty` on the
/// step that ends an episode by collision, ground contact, leaving the arena or divergence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RewardSettings {
    /// Length scale (m) of the tracking term.
    pub tracking_scale: f64,
    /// Weight of the squared normalised action (a ∈ [−1, 1]^4).
    pub effort_weight: f64,
    /// Subtracted once when an episode terminates unsafely.
    pub crash_penalty: f64,
    /// Weight of the shield's correction, normalised by the motor range: lets a policy trained
    /// behind the shield feel the interventions it causes. 0 by default.
    pub intervention_weight: f64,
}

impl Default for RewardSettings {
    fn default() -> Self {
        RewardSettings {
            tracking_scale: 0.5,
            effort_weight: 0.01,
            crash_penalty: 10.0,
            intervention_weight: 0.0,
        }
    }
}

/// Everything that defines the episodes of a batch. `Default` is the paper scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvSettings {
    /// Control period h (s): inputs are held over it (zero-order hold). Paper: 0.05.
    pub dt: f64,
    /// RK4 sub-steps per control period. Paper: 1.
    pub substeps: usize,
    /// Episode length in control steps, then truncation. Paper: 1000 (50 s).
    pub max_steps: usize,
    /// Nominal vehicle.
    pub params: QuadParams,
    /// Domain randomisation: at each reset, mass and each inertia entry are scaled by an independent
    /// factor uniform in `[1 − d, 1 + d]` drawn from the vehicle's stream. 0 disables it.
    pub domain_randomization: f64,
    /// The reference trajectory.
    pub reference: CircleReference,
    /// Start position in N (m), level and at rest. Paper: (1, 0, 0).
    pub start_position: [f64; 3],
    /// Standard deviation (m) of a Gaussian offset added to each start coordinate (z kept ≥ ground).
    pub start_noise: f64,
    /// The obstacles.
    pub obstacles: Obstacles,
    /// How many nearest obstacles the observation lists.
    pub observed_obstacles: usize,
    /// End the episode when the vehicle enters an obstacle.
    pub terminate_on_collision: bool,
    /// Height of the ground plane (m); below it the episode ends.
    pub ground_height: f64,
    /// The arena: |x|, |y| ≤ arena_half_width and z ≤ ceiling, else the episode ends.
    pub arena_half_width: f64,
    pub ceiling: f64,
    /// Radius of the vehicle (m), added to every obstacle for collision checks. Paper: 0 (a point).
    pub vehicle_radius: f64,
    /// Body rate (rad/s) beyond which the vehicle counts as diverged (RK4 no longer resolves it).
    pub max_body_rate: f64,
    pub reward: RewardSettings,
}

impl Default for EnvSettings {
    fn default() -> Self {
        EnvSettings {
            dt: 0.05,
            substeps: 1,
            max_steps: 1000,
            params: QuadParams::default(),
            domain_randomization: 0.0,
            reference: CircleReference::default(),
            start_position: [1.0, 0.0, 0.0],
            start_noise: 0.0,
            obstacles: Obstacles::paper(),
            observed_obstacles: 2,
            terminate_on_collision: true,
            ground_height: 0.0,
            arena_half_width: 5.0,
            ceiling: 6.0,
            vehicle_radius: 0.0,
            max_body_rate: 50.0,
            reward: RewardSettings::default(),
        }
    }
}

/// Largest number of obstacles an observation may list.
pub const MAX_OBSERVED_OBSTACLES: usize = 16;

impl EnvSettings {
    /// The random obstacle field scenario (`quadshield/ObstacleField-v0`).
    pub fn obstacle_field() -> Self {
        EnvSettings {
            obstacles: Obstacles::Random(ObstacleField::default()),
            observed_obstacles: 3,
            ..EnvSettings::default()
        }
    }

    pub fn validate(&self) -> Result<()> {
        positive("dt", self.dt)?;
        if self.substeps == 0 || self.substeps > 1000 {
            return Err(Error::invalid(
                "substeps",
                format!("expected an integer in 1..=1000, got {}", self.substeps),
            ));
        }
        if self.max_steps == 0 {
            return Err(Error::invalid(
                "max_steps",
                "expected an integer >= 1, got 0",
            ));
        }
        self.params.validate()?;
        non_negative("domain_randomization", self.domain_randomization)?;
        if self.domain_randomization >= 1.0 {
            return Err(Error::invalid(
                "domain_randomization",
                format!(
                    "expected a value in [0, 1), got {}",
                    self.domain_randomization
                ),
            ));
        }
        self.reference.validate()?;
        for (i, c) in self.start_position.iter().enumerate() {
            finite(&format!("start_position[{i}]"), *c)?;
        }
        non_negative("start_noise", self.start_noise)?;
        self.obstacles.validate()?;
        if self.observed_obstacles > MAX_OBSERVED_OBSTACLES {
            return Err(Error::invalid(
                "observed_obstacles",
                format!(
                    "at most {MAX_OBSERVED_OBSTACLES}, got {}",
                    self.observed_obstacles
                ),
            ));
        }
        finite("ground_height", self.ground_height)?;
        positive("arena_half_width", self.arena_half_width)?;
        finite("ceiling", self.ceiling)?;
        if self.ceiling <= self.ground_height {
            return Err(Error::invalid("ceiling", "must be above ground_height"));
        }
        non_negative("vehicle_radius", self.vehicle_radius)?;
        positive("max_body_rate", self.max_body_rate)?;
        positive("reward.tracking_scale", self.reward.tracking_scale)?;
        non_negative("reward.effort_weight", self.reward.effort_weight)?;
        non_negative("reward.crash_penalty", self.reward.crash_penalty)?;
        non_negative(
            "reward.intervention_weight",
            self.reward.intervention_weight,
        )?;
        Ok(())
    }

    /// Length of one observation vector (see [`crate::observation`]).
    pub fn obs_dim(&self) -> usize {
        crate::observation::obs_dim(self.observed_obstacles)
    }
}

/// What a batch does with a vehicle whose episode ended (Gymnasium's `AutoresetMode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Autoreset {
    /// The step after the end resets the vehicle (its action is ignored, reward 0).
    NextStep,
    /// The ending step resets at once; the final observation is returned beside the new one.
    SameStep,
    /// Never: the caller resets vehicles explicitly (a masked reset).
    Disabled,
}
