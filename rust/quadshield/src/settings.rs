//! Settings of an environment batch: what defines its episodes. `Default` is the paper scenario.

use crate::action::ActionSettings;
use crate::disturbance::DisturbanceSettings;
use crate::error::{Error, Result};
use crate::model::{self, State};
use crate::observation::{Layout, MAX_NEIGHBOURS, MAX_OBSERVED_OBSTACLES, MAX_PREVIEW};
use crate::params::QuadParams;
use crate::scenario::{
    CircleReference, GoalSettings, Leg, ObstacleField, Obstacles, Reference, SwapSettings, Task,
};
use crate::schema::{settings, Range, Settings, SettingsCheck, Value};

settings! {
    /// Reward of one control step:
    /// `exp(−‖r − r_ref‖ / tracking_scale) − distance_weight · ‖r − r_ref‖
    ///  − effort_weight · ‖a‖² / 4 − intervention_weight · ‖u − u_nom‖ / (u_max − u_min)` (the
    /// shield's correction, 0 without a shield), minus `crash_penalty` on the step that ends an episode by collision, ground
    /// contact, leaving the arena, divergence or losing track (`max_tracking_error`).
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct RewardSettings: "reward", "setting" {
        /// Length scale (m) of the tracking term exp(−‖r − r_ref‖ / tracking_scale).
        tracking_scale: f64 = 0.5, range = Range::Positive;
        /// Weight (per m) of the tracking error itself: a slope toward the reference however far off (0: none).
        distance_weight: f64 = 0.0, range = Range::NonNegative;
        /// Weight of the squared normalised action ‖a‖²/4 (a ∈ [−1, 1]⁴).
        effort_weight: f64 = 0.01, range = Range::NonNegative;
        /// Subtracted once when an episode terminates (unsafely, or off track).
        crash_penalty: f64 = 10.0, range = Range::NonNegative;
        /// Weight of the shield's correction ‖u − u_nom‖ / (u_max − u_min) (0: not charged).
        intervention_weight: f64 = 0.0, range = Range::NonNegative;
    }
}

impl SettingsCheck for RewardSettings {}

settings! {
    /// Everything that defines the episodes of a batch. `Default` is the paper scenario
    /// (`quadshield/CircleTrack-v0`); [`EnvSettings::obstacle_field`] the random fields.
    #[derive(Debug, Clone, PartialEq)]
    pub struct EnvSettings: "env", "setting" {
        /// Control period h (s): inputs are held over it (zero-order hold).
        dt: f64 = 0.05, range = Range::Positive;
        /// RK4 sub-steps per control period.
        substeps: usize = 1, range = Range::Count { lo: 1, hi: 1000 };
        /// Episode length in control steps, then truncation (1000 = 50 s).
        max_steps: usize = 1000, range = Range::at_least(1);
        /// What the vehicles fly: "circle" (the reference circle, from `start_position`), "swap" (the antipodal swap of each airspace, `swap`) or "goals" (a random goal per vehicle and episode, `goals`).
        task: Task = Task::Circle;
        /// The reference circle.
        reference: CircleReference = CircleReference::default();
        /// The swap's circle of starts, its altitude and its duration (`task="swap"`).
        swap: SwapSettings = SwapSettings::default();
        /// The box the random goals are drawn in, the reference's speed and the goals' spacing (`task="goals"`).
        goals: GoalSettings = GoalSettings::default();
        /// Start position in N (m), level and at rest.
        start_position: [f64; 3] = [1.0, 0.0, 0.0], range = Range::Finite;
        /// Standard deviation (m) of a Gaussian offset of each start coordinate (z kept ≥ ground).
        start_noise: f64 = 0.0, range = Range::NonNegative;
        /// Half extents (m) of a uniform offset of the start along x, y and z (after `start_noise`; z kept ≥ ground): starts spread through a box.
        start_spread: [f64; 3] = [0.0, 0.0, 0.0], range = Range::NonNegative;
        /// The spheres to avoid: a list (`[]` for none) or `"random"` (drawn per episode).
        obstacles: Obstacles = Obstacles::paper();
        /// How random fields are drawn; giving it without `obstacles` makes them random.
        obstacle_field: ObstacleField = ObstacleField::default();
        /// How many nearest obstacles the observation lists.
        observed_obstacles: usize = 2, range = Range::Count { lo: 0, hi: MAX_OBSERVED_OBSTACLES };
        /// How many future reference points the observation lists (a preview; 0: none).
        obs_preview: usize = 0, range = Range::Count { lo: 0, hi: MAX_PREVIEW };
        /// Time (s) between the preview's points: point k is r_ref(t + k · obs_preview_interval) − r.
        obs_preview_interval: f64 = 0.5, range = Range::Positive;
        /// The observation ends with the previous step's applied action (after the shield, in the action mode's terms).
        obs_previous_action: bool = false;
        /// The observation ends with the shield's last correction (applied − own action, in the action mode's terms).
        obs_shield_correction: bool = false;
        /// Time constant τ (s) of a leaky integral of the position error that the observation ends with (∫(r − r_ref) dt in the world frame, forgetting as e^(−t/τ), each entry within ±2 m·s; what a policy needs to cancel a steady push, docs/model.md); 0: not listed.
        obs_error_integral: f64 = 0.0, range = Range::NonNegative;
        /// How many nearest other vehicles of its airspace the observation lists (their relative positions and velocities and the surface distance; docs/airspace.md).
        obs_neighbours: usize = 0, range = Range::Count { lo: 0, hi: MAX_NEIGHBOURS };
        /// End the episode when the vehicle enters an obstacle (False: fly on, as in Fig. 1).
        terminate_on_collision: bool = true;
        /// Height of the ground plane (m); below it the episode ends.
        ground_height: f64 = 0.0, range = Range::Finite;
        /// Half width of the arena (m): |x|, |y| beyond it end the episode.
        arena_half_width: f64 = 5.0, range = Range::Positive;
        /// Height of the arena's ceiling (m): above it the episode ends.
        ceiling: f64 = 6.0, range = Range::Finite;
        /// Radius of the vehicle (m), added to every obstacle (the paper's vehicle is a point).
        vehicle_radius: f64 = 0.0, range = Range::NonNegative;
        /// Vehicles per shared arena: consecutive vehicles of the batch, this many at a time, fly in one airspace and collide when closer than twice `vehicle_radius` (1: every vehicle alone).
        airspace_size: usize = 1, range = Range::at_least(1);
        /// Body rate (rad/s) beyond which the vehicle counts as diverged.
        max_body_rate: f64 = 50.0, range = Range::Positive;
        /// Tracking error (m) beyond which the episode ends as lost (`off_track`; None: never).
        max_tracking_error: Option<f64> = None, range = Range::Positive;
        /// Time (s) from an episode's start before `max_tracking_error` applies (the climb from a start off the reference).
        tracking_warmup: f64 = 0.0, range = Range::NonNegative;
        /// The plant's effects (wind, drag, motors, thrust errors, mass and inertia errors, noise, delay): a dict or a preset ("none", "realistic").
        disturbance: DisturbanceSettings = DisturbanceSettings::default();
        /// The shield, the MPC and the inner loop read the true state and the true parameters (an upper bound) rather than the observed state and the nominal parameters.
        privileged: bool = false;
    }
    flatten {
        /// The nominal vehicle (its keys at this level).
        params: QuadParams = QuadParams::default();
        /// The reward's weights (their keys at this level).
        reward: RewardSettings = RewardSettings::default();
        /// What an action is (its keys at this level).
        action: ActionSettings = ActionSettings::default();
    }
}

impl SettingsCheck for EnvSettings {
    fn check_fields(&self, prefix: &str) -> Result<()> {
        if self.ceiling <= self.ground_height {
            return Err(Error::invalid(
                format!("{prefix}ceiling"),
                "must be above ground_height",
            ));
        }
        if self.task != Task::Circle && self.obstacles == Obstacles::Random {
            return Err(Error::invalid(
                format!("{prefix}task"),
                format!(
                    "task '{}' needs fixed obstacles (a list), not obstacles='random'",
                    self.task.name()
                ),
            ));
        }
        if self.airspace_size > 1 && self.obstacles == Obstacles::Random {
            return Err(Error::invalid(
                format!("{prefix}airspace_size"),
                format!(
                    "a shared airspace needs fixed obstacles (a list, shared by its vehicles), \
                     not obstacles='random'; got airspace_size={}",
                    self.airspace_size
                ),
            ));
        }
        self.disturbance.check_episode(self.max_steps)?;
        self.action.check(self.dt, &self.params)
    }

    fn renamed() -> &'static [(&'static str, &'static str)] {
        &[(
            "domain_randomization",
            "the disturbance's mass and inertia errors: \
             disturbance={'mass_error': d, 'inertia_error': d}",
        )]
    }

    /// Giving `obstacle_field` without `obstacles` makes the obstacles random (the motor limits
    /// follow the mass unless given: [`QuadParams`]'s rule, applied as a flattened member's).
    fn finish_fields(&mut self, _prefix: &str, given: &[&str]) -> Result<()> {
        if given.contains(&"obstacle_field") && !given.contains(&"obstacles") {
            self.obstacles = Obstacles::Random;
        }
        Ok(())
    }
}

impl EnvSettings {
    /// The presets of [`EnvSettings::preset`], the default first.
    pub const PRESETS: &'static [&'static str] = &["paper", "obstacle_field", "swap", "airspace"];

    /// The random obstacle field scenario (`quadshield/ObstacleField-v0`).
    pub fn obstacle_field() -> Self {
        EnvSettings {
            obstacles: Obstacles::Random,
            observed_obstacles: 3,
            ..EnvSettings::default()
        }
    }

    /// The antipodal swap (`quadshield/Swap-v0`): airspaces of 8 vehicles of radius 0.15 m on a
    /// circle of 3 m, each flying to the opposite point in 10 s; no spheres; 20 s episodes.
    pub fn swap() -> Self {
        EnvSettings {
            task: Task::Swap,
            airspace_size: 8,
            vehicle_radius: 0.15,
            obstacles: Obstacles::Fixed(Vec::new()),
            observed_obstacles: 0,
            max_steps: 400,
            ..EnvSettings::default()
        }
    }

    /// Random goals in a shared arena (`quadshield/Airspace-v0`): airspaces of 16 vehicles of
    /// radius 0.15 m, each starting at rest in the box 4 × 4 × 1 m about (0, 0, 2) and flying to a
    /// goal of its own in the box (−4, −4, 1)–(4, 4, 3) at 1 m/s; no spheres; 30 s episodes.
    pub fn airspace() -> Self {
        EnvSettings {
            task: Task::Goals,
            airspace_size: 16,
            vehicle_radius: 0.15,
            obstacles: Obstacles::Fixed(Vec::new()),
            observed_obstacles: 0,
            start_position: [0.0, 0.0, 2.0],
            start_spread: [4.0, 4.0, 1.0],
            max_steps: 600,
            ..EnvSettings::default()
        }
    }

    /// The preset of a scenario: `"paper"`, `"obstacle_field"`, `"swap"` or `"airspace"`.
    pub fn preset(scenario: &str) -> Result<Self> {
        match scenario {
            "paper" => Ok(EnvSettings::default()),
            "obstacle_field" => Ok(EnvSettings::obstacle_field()),
            "swap" => Ok(EnvSettings::swap()),
            "airspace" => Ok(EnvSettings::airspace()),
            other => Err(Error::invalid(
                "scenario",
                format!(
                    "unknown scenario '{other}'; expected 'paper', 'obstacle_field', 'swap' or \
                     'airspace'"
                ),
            )),
        }
    }

    /// The preset of `scenario` with the keys of the map `v` applied, validated.
    pub fn from_value(scenario: &str, v: &Value) -> Result<Self> {
        Self::from_value_on(Self::preset(scenario)?, "", v)
    }

    /// What vehicle `slot` of an airspace tracks (the circle, or its leg of the swap); with
    /// random goals, the leg drawn at its last reset (`drawn`; before any, a leg held at the
    /// start position).
    pub fn reference_of(&self, slot: usize, drawn: Option<Leg>) -> Reference {
        match self.task {
            Task::Circle => Reference::Circle(self.reference),
            Task::Swap => Reference::Leg(self.swap.leg(slot, self.airspace_size)),
            Task::Goals => Reference::Leg(drawn.unwrap_or(Leg {
                from: self.start_position,
                to: self.start_position,
                duration: self.dt,
            })),
        }
    }

    /// Out of the arena: |x| or |y| beyond `arena_half_width`, or z above `ceiling`.
    #[inline]
    pub fn out_of_bounds(&self, r: &[f64; 3]) -> bool {
        r[0].abs() > self.arena_half_width
            || r[1].abs() > self.arena_half_width
            || r[2] > self.ceiling
    }

    /// Diverged: a non-finite state or a body rate above `max_body_rate`.
    #[inline]
    pub fn diverged(&self, x: &State) -> bool {
        let rate2 = x[10] * x[10] + x[11] * x[11] + x[12] * x[12];
        !model::is_finite(x) || rate2 > self.max_body_rate * self.max_body_rate
    }

    /// What the observation lists (see [`crate::observation`]).
    pub fn obs_layout(&self) -> Layout {
        Layout {
            obstacles: self.observed_obstacles,
            preview: self.obs_preview,
            previous_action: self.obs_previous_action,
            shield_correction: self.obs_shield_correction,
            error_integral: self.obs_error_integral > 0.0,
            neighbours: self.obs_neighbours,
        }
    }

    /// Length of one observation vector (see [`crate::observation`]).
    pub fn obs_dim(&self) -> usize {
        self.obs_layout().dim()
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flattened_keys_and_derived_limits() {
        let s =
            EnvSettings::from_value("paper", &Value::map(&[("mass", Value::Float(1.0))])).unwrap();
        assert_eq!(s.params.mass, 1.0);
        assert_eq!(
            s.params,
            QuadParams {
                mass: 1.0,
                ..QuadParams::default()
            }
            .with_paper_motor_limits()
        );
        let s = EnvSettings::from_value(
            "paper",
            &Value::map(&[
                ("mass", Value::Float(1.0)),
                ("motor_max", Value::Float(4.0)),
            ]),
        )
        .unwrap();
        assert_eq!(s.params.motor_min, QuadParams::default().motor_min);
        let e = EnvSettings::from_value(
            "paper",
            &Value::map(&[("tracking_scale", Value::Float(0.0))]),
        );
        assert!(
            matches!(e, Err(Error::InvalidArgument { ref name, .. }) if name == "tracking_scale")
        );
        let s =
            EnvSettings::from_value("paper", &Value::map(&[("obstacle_field", Value::map(&[]))]))
                .unwrap();
        assert_eq!(s.obstacles, Obstacles::Random);
        assert_eq!(
            EnvSettings::from_value("obstacle_field", &Value::map(&[])).unwrap(),
            EnvSettings::obstacle_field()
        );
        let keys = EnvSettings::keys();
        for k in [
            "dt",
            "mass",
            "motor_max",
            "tracking_scale",
            "intervention_weight",
            "obstacles",
        ] {
            assert!(keys.contains(&k), "{k}");
        }
    }
}
