//! The shield's settings. `Default` is the project's shield (its design and the measurements
//! that chose each default are in `docs/shield.md`); [`ShieldSettings::paper`] is the paper's
//! plain ECBF on the spheres alone.

use crate::error::{Error, Result};
use crate::schema::{choice, settings, Range, Settings, SettingsCheck, Value};

/// The nearest vehicles of the airspace among which the other vehicles that get a pairwise row
/// in a vehicle's QP are chosen: the most urgent [`ShieldSettings::vehicle_rows`] of them (the
/// least `ψ = ḣ + p h`: a vehicle closing fast from afar before a still one beside).
pub const PAIR_CANDIDATES: usize = 24;

choice! {
    /// Which solver the shield uses for its QP.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub enum ShieldSolver {
        /// The exact dense active-set solver of [`crate::qp::DenseQp`] (fast, no allocation).
        Dense = "dense",
        /// Clarabel (interior point), for comparison. Builds a solver per QP (allocates).
        Clarabel = "clarabel",
    }
}

choice! {
    /// What the shield does when the barrier rows and the motor limits admit no input.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub enum InfeasibleMode {
        /// Solve the relaxed problem `min ½‖u − u_nom‖² + Σ_c ½ρ_c s_c²` with one slack per
        /// class of rows (collision, arena, tilt, rates; position before tilt before rates); the
        /// motor limits stay hard. The slacks are reported.
        Relax = "relax",
        /// Apply the backup policy (level off and brake).
        Backup = "backup",
    }
}

/// Gains `K = [k1, k2]` of an exponential CBF: `ḧ ≥ −k1 h − k2 ḣ`. The poles are the roots of
/// `s² + k2 s + k1`; they must be real (`k2² ≥ 4 k1`) for the ECBF to keep `h ≥ 0`.
pub type Gains = [f64; 2];

settings! {
    /// Settings of the shield. `Default` is the project's shield; [`ShieldSettings::paper`] the
    /// paper's plain ECBF.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct ShieldSettings: "shield", "setting" {
        /// The QP solver: "dense" (exact active set, the default) or "clarabel" (comparison).
        solver: ShieldSolver = ShieldSolver::Dense;
        /// ECBF gains [k1, k2] of the sphere barriers: the paper's k1, critically damped.
        sphere_gains: Gains = [1.65, 2.57], range = Range::NonNegative;
        /// Margin (m) added to every sphere radius (besides the vehicle radius).
        sphere_margin: f64 = 0.05, range = Range::NonNegative;
        /// Keep above the ground: z ≥ ground_height + ground_margin.
        ground: bool = true;
        /// ECBF gains of the ground, ceiling and wall half-spaces.
        plane_gains: Gains = [1.65, 2.57], range = Range::NonNegative;
        /// Margin (m) of the ground.
        ground_margin: f64 = 0.05, range = Range::Finite;
        /// Keep below the ceiling: z ≤ ceiling − arena_margin.
        ceiling: bool = true;
        /// Keep inside the walls: |x|, |y| ≤ arena_half_width − arena_margin.
        walls: bool = true;
        /// Margin (m) of the ceiling and the walls.
        arena_margin: f64 = 0.1, range = Range::Finite;
        /// In a shared airspace (`airspace_size` > 1): a pairwise barrier row for each of the `vehicle_rows` most urgent of the 24 nearest other vehicles, each vehicle taking half of each pair's condition.
        vehicles: bool = true;
        /// Margin (m) kept between two vehicles' surfaces by the pairwise rows.
        vehicle_margin: f64 = 0.05, range = Range::NonNegative;
        /// The pairwise rows per vehicle: its most urgent neighbours (of the 24 nearest) that get one. None: 1 behind the airspace-wide verification (which keeps the vehicles apart; more rows jam a crowd), 8 without it (the robust shield, `verify_vehicles=False`: the rows are then all that steers them apart); `docs/airspace_shield.md`.
        vehicle_rows: Option<usize> = None, range = Range::Count { lo: 1, hi: PAIR_CANDIDATES };
        /// In a shared airspace on the nominal plant, with `verify`: an input is accepted only if its saving flight meets none of the other vehicles' committed flights, and of two accepted inputs whose flights meet the later vehicle's is refused (the airspace-wide verification, `docs/shield.md`); off: each vehicle is verified against its world alone.
        verify_vehicles: bool = true;
        /// Tilt limit θ_max (rad) of the thrust axis from the vertical; None disables it.
        tilt_max: Option<f64> = Some(30f64.to_radians()),
            range = Range::open(0.0, std::f64::consts::FRAC_PI_2);
        /// ECBF gains of the tilt limit (the attitude is fast: much higher gains).
        tilt_gains: Gains = [100.0, 20.0], range = Range::NonNegative;
        /// Roll and pitch rate limit (rad/s) on the predicted rates of the next step; None: off.
        rate_max: Option<f64> = Some(3.0), range = Range::Positive;
        /// Yaw rate limit (rad/s) on the predicted rate of the next step; None: off.
        yaw_rate_max: Option<f64> = Some(1.0), range = Range::Positive;
        /// Look-ahead time T (s) of the sphere and wall barriers (length ½gT²); 0: plain barriers.
        lookahead_time: f64 = 0.2, range = Range::closed(0.0, 2.0);
        /// Penalty of the slack of the collision rows (spheres, ground) in the relaxed problem.
        slack_penalty: f64 = 1e6, range = Range::Positive;
        /// Penalty of the slack of the arena rows (ceiling, walls): leaving the arena ends the
        /// episode as a contact does, so as high as the collision rows' by default.
        arena_slack_penalty: f64 = 1e6, range = Range::Positive;
        /// Penalty of the slack of the tilt row (lower: it gives way before the position rows).
        tilt_slack_penalty: f64 = 1e3, range = Range::Positive;
        /// Penalty of the slack of the rate rows (lowest: they give way first).
        rate_slack_penalty: f64 = 1e2, range = Range::Positive;
        /// When the QP is infeasible: "relax" (slack, reported) or "backup" (braking policy).
        on_infeasible: InfeasibleMode = InfeasibleMode::Relax;
        /// Corrections ‖u − u_nom‖ (input units) at or below this are not interventions.
        intervention_tol: f64 = 1e-9, range = Range::NonNegative;
        /// Verify every input on the engine's model with the backup manoeuvres (the sound layer).
        verify: bool = true;
        /// Longest flight (s) of a backup manoeuvre when verifying.
        backup_horizon: f64 = 5.0, range = Range::open_closed(0.0, 60.0);
        /// Braking rate k (1/s) of the backup manoeuvres: they ask r̈ = −k (w − w*) horizontally
        /// and four times that vertically.
        backup_brake_rate: f64 = 2.0, range = Range::Positive;
        /// Tilt limit (rad) of the brake and the escape (the hard brake and the dodge take up to
        /// 1.2 rad).
        backup_tilt_max: f64 = 0.6, range = Range::open(0.0, std::f64::consts::FRAC_PI_2);
        /// Clearance (m) below which the escape manoeuvre moves away from a constraint.
        escape_distance: f64 = 0.5, range = Range::NonNegative;
        /// Speed (m/s) of the escape manoeuvre away from close constraints.
        escape_speed: f64 = 1.0, range = Range::NonNegative;
        /// When the verification refuses the QP's input, the inputs 1/2, 1/4, … of the way from the backup's input toward it are tried first (`blend` of them) and the first whose successor is saved flies (status `backup`), so that a vehicle held at a margin makes what progress a verified input allows; 0: the backup's input (measured in crowds, not adopted: `docs/airspace_shield.md`).
        blend: usize = 0, range = Range::Count { lo: 0, hi: 8 };
        /// With `verify`, on the nominal plant, `airspace_size` 1: before reporting `unavoidable`, search for an open-loop input sequence that meets no unsafe state and ends in a state a manoeuvre saves (the escape search: once per stretch of unsaved states, at most about 0.1 s of one thread), and fly it (status `backup`) if one is found (`docs/oracle.md`).
        escape_search: bool = true;
        /// Robust shield (under disturbance only): weight of each step's prediction error in the disturbance estimate, an acceleration its model adds (0: no estimate).
        estimate_gain: f64 = 0.2, range = Range::closed(0.0, 1.0);
        /// Robust shield: largest norm (m/s²) of the disturbance estimate.
        estimate_max: f64 = 5.0, range = Range::Positive;
        /// Robust shield: the prediction errors also estimate the vehicle's mass (along the thrust axis) and its inertia (the body rates), within 1/1.5 to 1.5 times the nominal values.
        estimate_vehicle: bool = true;
        /// Robust shield: every input is verified on the lightest and the heaviest vehicle of the mass interval the declared mass and thrust errors leave around the estimate (the lag and the noise aside, the vertical authority of a light vehicle on the nominal motors is what runs out first).
        mass_interval: bool = true;
        /// Robust shield: clearance (m) kept from every constraint besides the margins above; None: derived from the declared disturbance.
        robust_margin: Option<f64> = None, range = Range::NonNegative;
        /// Robust shield: an acceleration (m/s²) toward the nearest constraint that the verification's rollouts add over their first `robust_push_time` seconds (what its model cannot predict: the attitude that the motors' thrust noise knocks about); None: derived from the declared disturbance.
        robust_push: Option<f64> = None, range = Range::NonNegative;
        /// Robust shield: how long (s) the push lasts from the start of each rollout, when the rollout starts at `robust_push_speed` or faster.
        robust_push_time: f64 = 1.0, range = Range::NonNegative;
        /// Robust shield: 0 (the default): the push lasts its whole time from any start; a speed (m/s): the push lasts its whole time from starts at this speed or faster, in proportion to the speed from slower ones, and not at all from rest (less room asked of slow vehicles, so more of them pass obstacles, at a measured cost in contacts: `docs/disturbance.md`).
        robust_push_speed: f64 = 0.0, range = Range::NonNegative;
        /// Robust shield: the most tilt (rad) of a state the QP's input may lead to, else the input is refused and a backup manoeuvre flies (beyond it what the model cannot predict, the torques of the motors' thrust noise, lag and inertia error, grows faster than the margin and the push cover); None: no bound.
        robust_tilt_max: Option<f64> = Some(1.2), range = Range::open(0.0, std::f64::consts::PI);
        /// Robust shield: the most body rate (rad/s) of a state the QP's input may lead to, as `robust_tilt_max`; None: no bound.
        robust_rate_max: Option<f64> = Some(6.0), range = Range::Positive;
        /// Robust shield: under a control delay, filter the state predicted after the inputs in flight.
        delay_compensation: bool = true;
        /// Robust shield: its model includes the declared rotor drag (against still air) and motor time constant, and its manoeuvres' attitude loop is slowed for the motors' lag.
        model_plant: bool = true;
        /// Robust shield: when the input is refused, check that the remembered manoeuvre still saves the observed state (else look for another, or report it unavoidable).
        reverify: bool = true;
    }
}

impl SettingsCheck for ShieldSettings {}

/// The pairwise rows per vehicle where `vehicle_rows` is None, behind the airspace-wide
/// verification and without it (measured: `docs/airspace_shield.md`).
pub const DEFAULT_VEHICLE_ROWS: (usize, usize) = (1, 8);

impl ShieldSettings {
    /// The pairwise rows each vehicle's QP gets (`vehicle_rows`, or its default), `apart`: whether
    /// the airspace-wide verification runs.
    pub fn rows_per_vehicle(&self, apart: bool) -> usize {
        let (verified, alone) = DEFAULT_VEHICLE_ROWS;
        self.vehicle_rows
            .unwrap_or(if apart { verified } else { alone })
    }

    /// The paper's shield: the exact ECBF on the spheres only, K = [1.65, 1.65], no margin, no
    /// look-ahead, no ground, arena, pairwise, tilt or rate rows, no verification.
    pub fn paper() -> Self {
        ShieldSettings {
            sphere_gains: [1.65, 1.65],
            sphere_margin: 0.0,
            ground: false,
            ceiling: false,
            walls: false,
            vehicles: false,
            tilt_max: None,
            rate_max: None,
            yaw_rate_max: None,
            lookahead_time: 0.0,
            verify: false,
            ..ShieldSettings::plain()
        }
    }

    /// The project's shield without its robust elements (no disturbance estimate, no robust
    /// margin or push, no delay compensation, no drag or motor lag in its model, no re-verification): under
    /// disturbance, the shield as it was designed for the exact model.
    pub fn plain() -> Self {
        ShieldSettings {
            estimate_gain: 0.0,
            estimate_vehicle: false,
            mass_interval: false,
            robust_margin: Some(0.0),
            robust_push: Some(0.0),
            robust_tilt_max: None,
            robust_rate_max: None,
            delay_compensation: false,
            model_plant: false,
            reverify: false,
            ..ShieldSettings::default()
        }
    }

    /// The presets of [`ShieldSettings::preset`], the default first.
    pub const PRESETS: &'static [&'static str] = &["default", "plain", "paper"];

    /// The preset of a name: `"default"`, `"plain"` or `"paper"`.
    pub fn preset(name: &str) -> Result<Self> {
        match name {
            "default" => Ok(ShieldSettings::default()),
            "plain" => Ok(ShieldSettings::plain()),
            "paper" => Ok(ShieldSettings::paper()),
            other => Err(Error::invalid(
                "preset",
                format!("unknown shield preset '{other}'; expected 'default', 'plain' or 'paper'"),
            )),
        }
    }

    /// The default settings with the keys of the map `v` applied, validated; errors name the
    /// keys with `prefix` (`shield.` inside an environment's keywords).
    pub fn from_value(prefix: &str, v: &Value) -> Result<Self> {
        Self::from_value_on(ShieldSettings::default(), prefix, v)
    }
}
