//! The sound layer of the shield: every input is verified on the engine's own model before it is
//! applied.
//!
//! A *backup manoeuvre* is a state feedback law that brings the vehicle to rest
//! ([`Manoeuvre`]). A state is *saved* by a manoeuvre when flying that manoeuvre from it, on the
//! engine's model (the same RK4 step, control period and sub-steps as the batch), never meets an
//! unsafe state (inside a sphere, below the ground, out of the arena, diverged) and reaches the
//! *rest set*: slow, nearly level and nearly still, farther from every constraint than the
//! manoeuvre can drift from there ([`Verifier::at_rest`]). The set S of saved states is invariant
//! under the manoeuvre that saves it: one step of it from a saved state lands on the next state of
//! the same verified flight, which is saved too.
//!
//! The filter keeps every vehicle in S: it applies the QP's input only if the state it leads to
//! is saved by some manoeuvre, and otherwise the first input of the manoeuvre that saves the
//! current state (known from the step before: [`ShieldMemory`]). As long as the batch flies the
//! engine's model (it does: the plant *is* the model), a vehicle that starts in S never meets an
//! unsafe state, whatever the nominal actions. A state that no manoeuvre saves is reported as
//! `unavoidable`, and the manoeuvre that stays safe the longest (of those that meet no constraint
//! within the horizon, the one that keeps farthest from them) is flown.
//!
//! What rests on measurement rather than on the argument: that from the rest set a manoeuvre
//! drifts less than [`Verifier::tail`] (tested over the settings' envelope in
//! `rust/quadshield/tests/verify.rs`), and that the manoeuvres save the states other brake,
//! dodge or climb controllers save (measured by the adversarial search,
//! `cargo bench -p quadshield --bench shield_safety -- adversarial`); how many of the states
//! reported `unavoidable` an open-loop search still saves is counted by the avoidability oracle
//! (`crate::testing::oracle`, `... -- oracle`).

use nalgebra::{Matrix3, Vector3};

use crate::error::Error;
use crate::model::{self, Input, State};
use crate::params::QuadParams;
use crate::simd::multiversion;
use crate::tracking::{
    mix, specific_thrust, specific_thrust_within, torques_for, track_axis, track_thrust,
    AttitudeLoop,
};

use super::estimate::Estimates;
use super::flight::Flight;
use super::settings::ShieldSettings;
use super::world::World;

/// A backup manoeuvre: a state feedback that asks an acceleration of the world velocity w
/// (`r̈ = −K (w − w*)`, or a dodge) with no yaw rate, through the engine's acceleration tracker.
/// `K` is `k = backup_brake_rate` horizontally and `4k` vertically in every stage (the
/// collective acts without the attitude loop's lag).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Manoeuvre {
    /// Brake to rest where it is: `w* = 0`, tilt up to `backup_tilt_max`.
    Brake = 0,
    /// Move away from every constraint closer than `escape_distance` at `escape_speed`, then
    /// brake to rest.
    Escape = 1,
    /// Brake four times as hard, with up to 1.2 rad of tilt, until the speed first falls below
    /// `HARD_SPEED` (0.25 m/s); then settle as the brake does.
    HardBrake = 2,
    /// While moving toward a sphere closer than `DODGE_DISTANCE` (1 m), accelerate sideways away
    /// from it (and brake along the velocity) with up to 1.2 rad of tilt, else brake hard, until
    /// the speed first falls below `HARD_SPEED` (0.25 m/s); then settle as the brake does.
    Dodge = 3,
    /// The dodge begun earlier: from a sphere closer than `FAR_DODGE_DISTANCE` (3 m).
    FarDodge = 4,
    /// While rising at `HARD_SPEED` (0.25 m/s) or faster: turn the thrust axis over,
    /// `ROLL_OVER_ANGLE` (150°) from the vertical, at the least collective, so that the thrust
    /// sheds the climb (level, the paper's least thrust still lifts 0.8 of the weight); once
    /// the vehicle first rises slower, settle as the brake does.
    RollOver = 5,
    /// The far dodge without its braking, at full thrust (or, with no sphere ahead, the hard
    /// brake), turned to by a near time-optimal attitude law instead of the tracker's, until
    /// the speed first falls below `HARD_SPEED` (0.25 m/s); then settle as the brake does.
    Snap = 6,
    /// While rising at `HARD_SPEED` (0.25 m/s) or faster: lean the thrust axis `LEAN_ANGLE`
    /// from the vertical, over the side it leans to (or the most open side), at the least
    /// collective, through the engine's attitude loop, so that a vehicle whose least thrust
    /// lifts about its weight sheds the climb; once it first rises slower, settle as the brake
    /// does. Under a disturbance only (a vehicle drawn light); see [`Manoeuvre::is_robust_only`].
    Lean = 7,
}

impl Manoeuvre {
    /// Every manoeuvre, in the order they are tried.
    pub const ALL: [Manoeuvre; 8] = [
        Manoeuvre::Brake,
        Manoeuvre::Escape,
        Manoeuvre::HardBrake,
        Manoeuvre::Dodge,
        Manoeuvre::FarDodge,
        Manoeuvre::RollOver,
        Manoeuvre::Snap,
        Manoeuvre::Lean,
    ];

    /// The manoeuvre's code (the `shield_manoeuvre` info column).
    pub fn code(self) -> u8 {
        self as u8
    }

    /// The manoeuvre's name (snake case).
    pub fn name(self) -> &'static str {
        match self {
            Manoeuvre::Brake => "brake",
            Manoeuvre::Escape => "escape",
            Manoeuvre::HardBrake => "hard_brake",
            Manoeuvre::Dodge => "dodge",
            Manoeuvre::FarDodge => "far_dodge",
            Manoeuvre::RollOver => "roll_over",
            Manoeuvre::Snap => "snap",
            Manoeuvre::Lean => "lean",
        }
    }

    /// Whether it turns faster than the engine's attitude loop (the far dodge's full-thrust
    /// reach included): tried on the nominal plant only. Under a disturbance (the robust
    /// shield) the four manoeuvres before them fly, and the lean: these turns are the ones its
    /// model predicts worst (measured in `tests/robust_shield.rs`: with them, contacts under the
    /// realistic preset rose above a hundredth of the plain shield's).
    pub fn is_aggressive(self) -> bool {
        matches!(
            self,
            Manoeuvre::FarDodge | Manoeuvre::RollOver | Manoeuvre::Snap
        )
    }

    /// Whether it is tried under a disturbance only, and there only in worlds without the robust
    /// shield's push (the graceful fallback's searches, when none saves under the push): the
    /// lean, for a vehicle whose least thrust may lift more than its weight (a true mass below
    /// the nominal one), which the envelope of the nominal plant rules out (least thrust ≤ 0.85
    /// of the weight). A last resort: a vehicle that is not light flies it hard (tried under the
    /// push too, it held more MPC vehicles back from the paper circle, `docs/disturbance.md`).
    pub fn is_robust_only(self) -> bool {
        self == Manoeuvre::Lean
    }

    /// Whether it has a hard stage before it settles.
    fn is_hard(self) -> bool {
        matches!(
            self,
            Manoeuvre::HardBrake
                | Manoeuvre::Dodge
                | Manoeuvre::FarDodge
                | Manoeuvre::RollOver
                | Manoeuvre::Snap
                | Manoeuvre::Lean
        )
    }

    /// Whether its hard stage sheds a climb: it ends when the vehicle first rises slower than
    /// `HARD_SPEED`, not when its speed first falls below it.
    fn sheds_climb(self) -> bool {
        matches!(self, Manoeuvre::RollOver | Manoeuvre::Lean)
    }
}

/// A manoeuvre in flight: the manoeuvre and its stage (the hard ones fly their hard stage until
/// the speed first falls below `HARD_SPEED` (0.25 m/s), the roll-over until the vehicle first
/// rises slower than that; then they settle for good).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Plan {
    /// The manoeuvre.
    pub manoeuvre: Manoeuvre,
    /// Whether it settles (the brake's law) rather than flying its hard stage.
    pub settling: bool,
}

impl Plan {
    /// Manoeuvre `m` from its start.
    pub fn start(m: Manoeuvre) -> Plan {
        Plan {
            manoeuvre: m,
            settling: !m.is_hard(),
        }
    }

    /// The plan at a state of world velocity `w` (m/s): the hard stage ends for good below
    /// `HARD_SPEED` (0.25 m/s), the roll-over's and the lean's when it rises slower than that.
    #[inline]
    fn at(self, w: &Vector3<f64>) -> Plan {
        let done = if self.manoeuvre.sheds_climb() {
            w[2] < HARD_SPEED
        } else {
            w.norm() < HARD_SPEED
        };
        Plan {
            settling: self.settling || done,
            ..self
        }
    }
}

/// Knots of a [`Script`] at most (those of the shield's escape searches, `super::search`).
pub const SCRIPT_KNOTS: usize = 12;

/// An escape the shield is flying (in its memory of the vehicle): `steps` control steps, knot
/// `i`'s input held for `knot_steps` of them, `flown` of them flown; then the manoeuvre `then`
/// saves the state they reach.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Script {
    /// The inputs, one per knot (the first `steps / knot_steps`).
    pub knots: [Input; SCRIPT_KNOTS],
    /// Control steps each knot's input is held.
    pub knot_steps: usize,
    /// Control steps of the whole escape.
    pub steps: usize,
    /// Control steps flown so far.
    pub flown: usize,
    /// The manoeuvre that saves the escape's end.
    pub then: Plan,
}

impl Script {
    /// The input of the next step, and the script after it (None once the escape is flown:
    /// `then` saves the state reached).
    pub fn next(mut self) -> (Input, Option<Script>) {
        let u = self.knots[(self.flown / self.knot_steps.max(1)).min(SCRIPT_KNOTS - 1)];
        self.flown += 1;
        (u, (self.flown < self.steps).then_some(self))
    }
}

/// What the shield remembers of one vehicle between its steps: the manoeuvre (in flight) or the
/// escape known to save the current state, if any; for the robust shield its estimates, its
/// prediction of the state it will see next and its model's motor state. Cleared at every reset.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ShieldMemory {
    /// The plan that saves the vehicle's current state, as verified at the step before.
    pub saved_by: Option<Plan>,
    /// The state the shield's model predicted for this step (robust shield with an estimate).
    pub predicted: Option<State>,
    /// The motors' state its model predicts for this step (robust shield, declared motor lag):
    /// tracked from the inputs it sent.
    pub motors: Option<Input>,
    /// The robust shield's estimates of what its model lacks.
    pub estimates: Estimates,
    /// In a shared airspace, a vehicle whose committed flight is at rest: the ball it came to
    /// rest in (centre and radius, m), which its committed flight keeps while it stays there
    /// (`super::flight`).
    pub rest_ball: Option<[f64; 4]>,
    /// The escape being flown, found by the escape search where no manoeuvre saved the state
    /// (`ShieldSettings::escape_search`): it saves the current state.
    pub script: Option<Script>,
    /// The escape search found none since the vehicle was last saved (it is not searched again
    /// until then).
    pub searched: bool,
}

/// A state's rotation (body to world) and world velocity (m/s): what a rollout's rest test and
/// its manoeuvre's inputs both read, computed once per step.
#[derive(Clone, Copy)]
struct Motion {
    rot: Matrix3<f64>,
    w: Vector3<f64>,
}

impl Motion {
    #[inline]
    fn of(x: &State) -> Self {
        let rot = model::rotation(x);
        Motion {
            w: rot * model::vel_body(x),
            rot,
        }
    }
}

/// How a rollout of a manoeuvre ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Rollout {
    /// It reached the rest set without meeting an unsafe state: the start is saved.
    pub saved: bool,
    /// Steps flown (until rest, the first unsafe state, or the horizon).
    pub steps: usize,
    /// The first unsafe state's step, if one was met.
    pub unsafe_at: Option<usize>,
    /// The least clearance (m) to the world's constraints over the states flown
    /// ([`World::clearance`]): how close the flight came.
    pub closest: f64,
}

/// Whether a state is saved, by which manoeuvre, and the rollout steps it took to tell.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Verdict {
    /// A manoeuvre saves it.
    Saved {
        /// The manoeuvre in flight (its stage at the state).
        by: Plan,
        /// Rollout steps flown to tell.
        steps: usize,
    },
    /// No manoeuvre saves it.
    Unsaved {
        /// The manoeuvre that stays safe the longest (of those that meet no constraint within the
        /// horizon, the one that keeps farthest from them).
        best: Plan,
        /// Rollout steps flown to tell.
        steps: usize,
    },
}

impl Verdict {
    /// Rollout steps flown to tell.
    pub fn steps(&self) -> usize {
        match *self {
            Verdict::Saved { steps, .. } | Verdict::Unsaved { steps, .. } => steps,
        }
    }

    /// `Ok` with the plan that saves the state, or `Err` with the one that stays safe longest.
    pub fn plan(self) -> Result<Plan, Plan> {
        match self {
            Verdict::Saved { by, .. } => Ok(by),
            Verdict::Unsaved { best, .. } => Err(best),
        }
    }
}

/// Clearance (m) below which the dodge moves sideways from a sphere it approaches.
pub const DODGE_DISTANCE: f64 = 1.0;
/// Clearance (m) below which the far dodge does.
pub const FAR_DODGE_DISTANCE: f64 = 3.0;
/// The angle (rad) of the roll-over's thrust axis from the vertical (150°).
const ROLL_OVER_ANGLE: f64 = 150.0 * std::f64::consts::PI / 180.0;
/// The lean (sine of the tilt) below which the roll-over picks the most open side.
const ROLL_OVER_LEAN: f64 = 0.05;
/// The lean's angle (rad) of the thrust axis from the vertical: the hard stages' tilt bound
/// (chosen over 0.6, 0.9 and 1.4 rad by the unsafe events under the realistic preset,
/// `docs/disturbance.md`).
const LEAN_ANGLE: f64 = HARD_TILT;
/// The horizontal specific thrust (m/s²) below which the lean's settling tilts over the open
/// side rather than along what it asks.
const SHED_HORIZONTAL: f64 = 0.5;
/// The share of the roll and pitch authority with which the fast turns (the roll-over's and
/// the snap's) plan to stop at their target.
const SNAP_AUTHORITY: f64 = 0.9;
/// How far (m) along a side the roll-over looks for room.
const ROLL_OVER_REACH: f64 = 1.0;
/// Sideways acceleration (m/s²) of the dodge.
const DODGE_ACCELERATION: f64 = 20.0;
/// The hard manoeuvres' tilt limit (rad).
const HARD_TILT: f64 = 1.2;
/// Speed (m/s) below which a hard manoeuvre settles, for good (four times the brake's gain
/// against the attitude loop's lag would not settle at rest at every control period).
pub const HARD_SPEED: f64 = 0.25;

/// Clearance (m) by which a flight that meets no constraint within the horizon, as an earlier one,
/// must keep farther from the constraints to be the better (near ties keep the order of the
/// manoeuvres: the plan in flight, or the escape, first).
const FARTHER: f64 = 0.05;

/// Speed (m/s) below which a state can be at rest.
const REST_SPEED: f64 = 0.2;
/// Body rate (rad/s) below which a state can be at rest.
const REST_RATE: f64 = 0.3;
/// Sine of the tilt below which a state can be at rest (about 5.7°).
const REST_TILT: f64 = 0.1;
/// Clearance (m) kept at rest besides the drift bound (covers round-off at equilibria).
const REST_CLEARANCE: f64 = 1e-3;
/// Drift bound at rest, per unit speed (s), sine of the tilt (m) and body rate (m·s): the
/// measured drift stays below it over the envelope (`tests/verify.rs` prints the margin).
const TAIL_PER_SPEED: f64 = 1.0;
const TAIL_PER_TILT: f64 = 1.0;
const TAIL_PER_RATE: f64 = 0.5;

/// The verification of the shield's inputs (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Verifier {
    brake_rate: f64,
    tilt_max: f64,
    escape_distance: f64,
    escape_speed: f64,
    horizon: f64,
    /// The tangents of the brake's tilt bound and of the hard stages' (asked at every step of
    /// every rollout).
    tan_tilt_max: f64,
    tan_hard_tilt: f64,
}

impl Verifier {
    /// The control periods (s) over which the drift bound [`Verifier::tail`] is measured
    /// (`tests/verify.rs`): the verified shield refuses others.
    pub const DT_ENVELOPE: (f64, f64) = (0.01, 0.1);
    /// The gravities (m/s²) over which the drift bound is measured (`tests/verify.rs`, at
    /// random points of this whole envelope; the Moon's 1.62 is outside: the manoeuvres'
    /// fixed gains do not settle there).
    pub const GRAVITY_ENVELOPE: (f64, f64) = (8.0, 12.0);
    /// Total thrust over weight: `4 kT motor_min / (m g)` at most the first, `4 kT motor_max /
    /// (m g)` between the second and the third (the paper's vehicle: 0.8 and 2.4; a least
    /// thrust near the weight leaves the mixer no room to tilt without climbing).
    pub const THRUST_ENVELOPE: (f64, f64, f64) = (0.85, 1.5, 4.0);
    /// The roll and pitch authority, the angular acceleration (rad/s²) one motor pair gives from
    /// its least to its most input ([`Verifier::authority`]): the paper's vehicle has 149, three
    /// times its inertia 49.8; thirty times (5) does not settle from the rest set.
    pub const AUTHORITY_ENVELOPE: (f64, f64) = (45.0, 1500.0);
    /// The least `max_body_rate` (rad/s) the verified shield accepts: from the rest set the
    /// manoeuvres turn at up to 0.75 rad/s over the envelope, and a state of the rest set is
    /// saved without a rollout that would see a lower limit.
    pub const MIN_BODY_RATE_LIMIT: f64 = 2.0;

    /// The roll and pitch authority of `p` (rad/s²): the lesser of `arm·kT·(motor_max −
    /// motor_min) / J` about the two horizontal axes.
    pub fn authority(p: &QuadParams) -> f64 {
        let lk = p.arm_length * p.k_thrust * (p.motor_max - p.motor_min);
        (lk / p.inertia[0]).min(lk / p.inertia[1])
    }

    /// Checks that the (nominal) vehicle `p` is inside the envelope the drift bound is measured
    /// over: gravity, thrust over weight and roll and pitch authority. The error names the
    /// setting to change and the envelope.
    pub fn check_vehicle(p: &QuadParams) -> crate::error::Result<()> {
        let off = |name: &str, what: String| {
            Err(Error::invalid(
                name,
                format!(
                    "{what}: outside the verified shield's envelope (where its backup \
                     manoeuvres' drift bound is measured); pass verify=False in the shield \
                     settings to use the unverified barrier QP alone"
                ),
            ))
        };
        // (Relative round-off at the ends: limits computed from the weight land on them.)
        let within = |x: f64, lo: f64, hi: f64| x >= lo * (1.0 - 1e-9) && x <= hi * (1.0 + 1e-9);
        let (g_lo, g_hi) = Self::GRAVITY_ENVELOPE;
        if !within(p.gravity, g_lo, g_hi) {
            return off(
                "gravity",
                format!("needs {g_lo} <= gravity <= {g_hi} m/s², got {}", p.gravity),
            );
        }
        let w = p.mass * p.gravity;
        let (lo, hi) = (
            4.0 * p.k_thrust * p.motor_min / w,
            4.0 * p.k_thrust * p.motor_max / w,
        );
        let (lo_max, hi_min, hi_max) = Self::THRUST_ENVELOPE;
        if !within(lo, 0.0, lo_max) {
            return off(
                "motor_min",
                format!(
                    "needs the least total thrust at most {lo_max} of the weight \
                     (4·kT·motor_min <= {lo_max}·m·g), got {lo:.4}"
                ),
            );
        }
        if !within(hi, hi_min, hi_max) {
            return off(
                "motor_max",
                format!(
                    "needs the most total thrust between {hi_min} and {hi_max} times the weight \
                     (4·kT·motor_max / (m·g)), got {hi:.4}"
                ),
            );
        }
        let (a_lo, a_hi) = Self::AUTHORITY_ENVELOPE;
        let a = Self::authority(p);
        if !within(a, a_lo, a_hi) {
            return off(
                "inertia",
                format!(
                    "needs the roll and pitch authority arm_length·k_thrust·(motor_max − \
                     motor_min) / inertia between {a_lo} and {a_hi} rad/s², got {a:.4} (inertia \
                     {:?})",
                    p.inertia
                ),
            );
        }
        Ok(())
    }

    /// The verifier of (validated) settings.
    pub fn new(s: &ShieldSettings) -> Self {
        Verifier {
            brake_rate: s.backup_brake_rate,
            tilt_max: s.backup_tilt_max,
            escape_distance: s.escape_distance,
            escape_speed: s.escape_speed,
            horizon: s.backup_horizon,
            tan_tilt_max: s.backup_tilt_max.tan(),
            tan_hard_tilt: HARD_TILT.max(s.backup_tilt_max).tan(),
        }
    }

    /// The clearances of the position `r` to every constraint (m), each with the unit direction
    /// that increases it: spheres (vehicle radius included), the ground, the ceiling, the walls;
    /// each less the world's margin (the robust shield's).
    #[inline(always)]
    fn clearances(world: &World<'_>, r: &Vector3<f64>, mut f: impl FnMut(f64, Vector3<f64>)) {
        let e = world.env;
        let m = world.margin;
        let mut f = |d: f64, away: Vector3<f64>| f(d - m, away);
        for s in world.spheres {
            let d = r - Vector3::from(s.center);
            let n = d.norm();
            let away = if n > 0.0 { d / n } else { Vector3::z() };
            f(n - s.radius - e.vehicle_radius, away);
        }
        f(r[2] - e.ground_height, Vector3::z());
        f(e.ceiling - r[2], -Vector3::z());
        let w = e.arena_half_width;
        f(w - r[0], -Vector3::x());
        f(w + r[0], Vector3::x());
        f(w - r[1], -Vector3::y());
        f(w + r[1], Vector3::y());
    }

    /// The escape's target velocity `w*` at position `r` (m/s, N); zero for the other
    /// manoeuvres.
    #[inline]
    fn target_velocity(&self, m: Manoeuvre, world: &World<'_>, r: &Vector3<f64>) -> Vector3<f64> {
        if m != Manoeuvre::Escape || self.escape_distance <= 0.0 {
            return Vector3::zeros();
        }
        let mut e = Vector3::zeros();
        Self::clearances(world, r, |d, away| {
            if d < self.escape_distance {
                e += away * (1.0 - d.max(0.0) / self.escape_distance);
            }
        });
        let n = e.norm();
        if n > 1.0 {
            e /= n;
        }
        e * self.escape_speed
    }

    /// The inputs of a manoeuvre in flight at state `x` (within the motor limits), and the plan
    /// after this state (its stage, for the next one).
    pub fn input(&self, plan: Plan, p: &QuadParams, world: &World<'_>, x: &State) -> (Input, Plan) {
        let attitude = AttitudeLoop::new(world.env.dt, world.model.motor_time_constant);
        self.input_by(plan, p, world, x, &Motion::of(x), &attitude)
    }

    /// [`Verifier::input`] with `x`'s motion and the attitude loop of the world's control period
    /// and motor lag given (a rollout's, computed once).
    #[inline(always)]
    fn input_by(
        &self,
        plan: Plan,
        p: &QuadParams,
        world: &World<'_>,
        x: &State,
        motion: &Motion,
        attitude: &AttitudeLoop,
    ) -> (Input, Plan) {
        let Motion { rot, w } = *motion;
        let r = model::position(x);
        let plan = plan.at(&w);
        let angular = Vector3::from(world.model.angular);
        let hard = 4.0 * self.brake_rate;
        match (plan.manoeuvre, plan.settling) {
            (Manoeuvre::RollOver, false) => return (Self::roll_over(p, world, x), plan),
            (Manoeuvre::Lean, false) => {
                let side = Self::open_side(world, x);
                let n_des = side * LEAN_ANGLE.sin() + Vector3::z() * LEAN_ANGLE.cos();
                let least = 4.0 * p.motor_min;
                let u = track_axis(p, x, &rot, &n_des, least, attitude, &angular);
                return (u, plan);
            }
            (Manoeuvre::Snap, false) => {
                let tilt = HARD_TILT.max(self.tilt_max);
                let dodge = Self::dodge(world, &r, &w, FAR_DODGE_DISTANCE, 0.0);
                let acc = dodge.unwrap_or(-hard * w);
                let full = dodge.is_some();
                return (Self::snap(p, world, x, &acc, tilt, full), plan);
            }
            _ => {}
        }
        if plan.manoeuvre == Manoeuvre::Lean {
            // Settling: the brake's law, the thrust axis tilted to shed what the least thrust
            // lifts beyond the vertical acceleration asked.
            let acc = Vector3::new(
                -self.brake_rate * w[0],
                -self.brake_rate * w[1],
                -hard * w[2],
            ) - Vector3::from(world.model.accel);
            return (
                self.shedding(p, world, x, &rot, &acc, attitude, &angular),
                plan,
            );
        }
        // Vertically every stage brakes hard: the collective acts without the attitude loop's
        // lag (and a tilting vehicle on the paper's motors climbs, which a soft vertical gain
        // would let run into the ceiling).
        let brake = |e: Vector3<f64>, k: f64| Vector3::new(-k * e[0], -k * e[1], -hard * e[2]);
        // (The tilt bound by its tangent.)
        let (acc, tilt) = match (plan.manoeuvre, plan.settling) {
            (Manoeuvre::Brake | Manoeuvre::Escape, _) => (
                brake(
                    w - self.target_velocity(plan.manoeuvre, world, &r),
                    self.brake_rate,
                ),
                self.tan_tilt_max,
            ),
            (_, true) => (brake(w, self.brake_rate), self.tan_hard_tilt),
            (Manoeuvre::HardBrake, false) => (-hard * w, self.tan_hard_tilt),
            (Manoeuvre::Dodge, false) => (
                Self::dodge(world, &r, &w, DODGE_DISTANCE, 4.0).unwrap_or(-hard * w),
                self.tan_hard_tilt,
            ),
            (Manoeuvre::FarDodge, false) => (
                Self::dodge(world, &r, &w, FAR_DODGE_DISTANCE, 4.0).unwrap_or(-hard * w),
                self.tan_hard_tilt,
            ),
            (Manoeuvre::RollOver | Manoeuvre::Snap | Manoeuvre::Lean, false) => {
                unreachable!("their hard stages returned above")
            }
        };
        // The robust shield's manoeuvres feed its disturbance estimate forward.
        let acc = if world.model.accel == [0.0; 3] {
            acc
        } else {
            acc - Vector3::from(world.model.accel)
        };
        let f = specific_thrust_within(p, &acc, tilt);
        (track_thrust(p, x, &rot, &f, attitude, &angular), plan)
    }

    /// The roll-over's inputs: the thrust axis turned, at the least collective, toward
    /// `ROLL_OVER_ANGLE` from the vertical over the side it leans to, or when nearly level
    /// (lean below `ROLL_OVER_LEAN`) over the most open side: of eight horizontal directions,
    /// the one whose point `ROLL_OVER_REACH` away is farthest from every constraint.
    fn roll_over(p: &QuadParams, world: &World<'_>, x: &State) -> Input {
        let side = Self::open_side(world, x);
        let n_des = side * ROLL_OVER_ANGLE.sin() + Vector3::z() * ROLL_OVER_ANGLE.cos();
        let tau = Self::snap_torques(p, world, x, &n_des, false);
        // The same roll and pitch torques at the least collective: each opposite pair of motors
        // lowered until its lesser one is at the least input (the mixer keeps the collective
        // near the middle for a full differential).
        let u = mix(p, 4.0 * p.motor_min, &tau);
        let (d13, d24) = (u[0].min(u[2]) - p.motor_min, u[1].min(u[3]) - p.motor_min);
        [u[0] - d13, u[1] - d24, u[2] - d13, u[3] - d24]
    }

    /// Motor inputs that ask the acceleration `acc` (gravity excluded) through the attitude
    /// loop, tilt up to the hard stages' bound; where its specific thrust is less than the least
    /// thrust, the horizontal part grown (along itself, or when below `SHED_HORIZONTAL` over the
    /// open side) until the least thrust's vertical part is what is asked: a vehicle too light
    /// to descend level rocks down.
    #[allow(clippy::too_many_arguments)]
    fn shedding(
        &self,
        p: &QuadParams,
        world: &World<'_>,
        x: &State,
        rot: &nalgebra::Matrix3<f64>,
        acc: &Vector3<f64>,
        attitude: &AttitudeLoop,
        angular: &Vector3<f64>,
    ) -> Input {
        let mut f = specific_thrust_within(p, acc, self.tan_hard_tilt);
        let least = 4.0 * p.k_thrust * p.motor_min / p.mass;
        if f.norm() >= least {
            return track_thrust(p, x, rot, &f, attitude, angular);
        }
        let h = Vector3::new(f[0], f[1], 0.0);
        let dir = if h.norm() >= SHED_HORIZONTAL {
            h.normalize()
        } else {
            Self::open_side(world, x)
        };
        let need = (least * least - f[2] * f[2])
            .max(0.0)
            .sqrt()
            .min(f[2] * self.tan_hard_tilt);
        f[0] = dir[0] * need;
        f[1] = dir[1] * need;
        let n_des = f.normalize();
        let sum_u = 4.0 * p.motor_min;
        track_axis(p, x, rot, &n_des, sum_u, attitude, angular)
    }

    /// The horizontal side (unit, world) a vehicle at `x` turns its thrust axis over: the side
    /// it leans to, or when nearly level (lean below `ROLL_OVER_LEAN`) the most open side: of
    /// eight horizontal directions, the one whose point `ROLL_OVER_REACH` away is farthest from
    /// every constraint.
    fn open_side(world: &World<'_>, x: &State) -> Vector3<f64> {
        let n: Vector3<f64> = model::rotation(x).column(2).into();
        let lean = Vector3::new(n[0], n[1], 0.0);
        if lean.norm() >= ROLL_OVER_LEAN {
            return lean.normalize();
        }
        let r = model::position(x);
        let mut best = (f64::NEG_INFINITY, Vector3::x());
        for k in 0..8 {
            let a = std::f64::consts::FRAC_PI_4 * k as f64;
            let dir = Vector3::new(a.cos(), a.sin(), 0.0);
            let mut probe = *x;
            probe[..3].copy_from_slice((r + dir * ROLL_OVER_REACH).as_slice());
            let c = world.clearance(&probe);
            if c > best.0 {
                best = (c, dir);
            }
        }
        best.1
    }

    /// The body torques of a near time-optimal turn of the thrust axis toward `n_des`: the body
    /// rate that stops at the target under `SNAP_AUTHORITY` of the roll and pitch authority
    /// (with `settle`, no more than half the angle per period), reached within one period; no
    /// yaw rate.
    fn snap_torques(
        p: &QuadParams,
        world: &World<'_>,
        x: &State,
        n_des: &Vector3<f64>,
        settle: bool,
    ) -> Vector3<f64> {
        let angular = Vector3::from(world.model.angular);
        let rot = model::rotation(x);
        let n: Vector3<f64> = rot.column(2).into();
        let cross = n.cross(n_des);
        let (sin, cos) = (cross.norm(), n.dot(n_des));
        let axis_world = if sin > 1e-9 {
            cross / sin
        } else {
            let h: Vector3<f64> = rot.column(0).into();
            h
        };
        let angle = sin.atan2(cos);
        let dt = world.env.dt + world.model.motor_time_constant;
        let a = SNAP_AUTHORITY * Self::authority(p);
        let rate = (2.0 * a * angle).sqrt();
        let rate = if settle {
            rate.min(0.5 * angle / dt)
        } else {
            rate
        };
        let rate_des = rot.transpose() * axis_world * rate;
        let w = model::rate_body(x);
        let alpha = Vector3::new(
            (rate_des[0] - w[0]) / dt,
            (rate_des[1] - w[1]) / dt,
            -w[2] / dt,
        ) - angular;
        torques_for(p, &w, &alpha)
    }

    /// The snap's inputs for the acceleration `acc` (gravity excluded): the tracker's thrust
    /// axis (within `tilt` of the vertical), turned to by [`Self::snap_torques`], and its
    /// collective (with `full`, the most).
    fn snap(
        p: &QuadParams,
        world: &World<'_>,
        x: &State,
        acc: &Vector3<f64>,
        tilt: f64,
        full: bool,
    ) -> Input {
        let n: Vector3<f64> = model::rotation(x).column(2).into();
        let f = specific_thrust(p, acc, tilt);
        let n_des = f.normalize();
        let sum_u = if full {
            4.0 * p.motor_max
        } else {
            p.mass * f.dot(&n).max(0.0) / p.k_thrust
        };
        mix(p, sum_u, &Self::snap_torques(p, world, x, &n_des, true))
    }

    /// The dodge's acceleration when a sphere closer than `distance` (m) is approached:
    /// sideways away from the nearest such sphere, braking along the velocity at `brake` (1/s).
    fn dodge(
        world: &World<'_>,
        r: &Vector3<f64>,
        w: &Vector3<f64>,
        distance: f64,
        brake: f64,
    ) -> Option<Vector3<f64>> {
        let speed = w.norm();
        if speed <= 1e-9 {
            return None;
        }
        let along = w / speed;
        let mut nearest: Option<(f64, Vector3<f64>)> = None;
        for s in world.spheres {
            let to_centre = Vector3::from(s.center) - r;
            let clearance = to_centre.norm() - s.radius - world.env.vehicle_radius;
            if clearance < distance
                && to_centre.dot(w) > 0.0
                && nearest.map_or(true, |(c, _)| clearance < c)
            {
                nearest = Some((clearance, to_centre));
            }
        }
        let (_, to_centre) = nearest?;
        let away = -to_centre;
        let side = away - along * away.dot(&along);
        let side = match side.try_normalize(1e-9) {
            Some(v) => v,
            // Head-on: any horizontal direction perpendicular to the velocity.
            None => along
                .cross(&Vector3::z())
                .try_normalize(1e-9)
                .unwrap_or(Vector3::x()),
        };
        Some(side * DODGE_ACCELERATION - along * (brake * speed))
    }

    /// The rest set's bounds: speed (m/s), sine of the tilt, body rate (rad/s).
    pub fn rest_bounds() -> (f64, f64, f64) {
        (REST_SPEED, REST_TILT, REST_RATE)
    }

    /// How far (m) a manoeuvre may still drift from a state at rest: a bound in the speed, the
    /// sine of the tilt and the body rate, zero at exact rest (measured, see the module
    /// documentation).
    #[inline]
    pub fn tail(speed: f64, sin_tilt: f64, rate: f64) -> f64 {
        TAIL_PER_SPEED * speed + TAIL_PER_TILT * sin_tilt + TAIL_PER_RATE * rate
    }

    /// The drift bound (m) of a vehicle exactly at rest, the rest set's clearance included: the
    /// rest ball of a flight that starts still (a reset's).
    pub fn still_drift() -> f64 {
        Self::tail(0.0, 0.0, 0.0) + REST_CLEARANCE
    }

    /// Whether `x` is in the rest set of manoeuvre `m`: slow, nearly level, nearly still, every
    /// clearance above the drift bound, and (for the escape) no constraint within half its
    /// distance.
    /// (A hard manoeuvre settles there: the rest speed is below `HARD_SPEED` (0.25 m/s).)
    pub fn at_rest(&self, m: Manoeuvre, world: &World<'_>, x: &State) -> bool {
        self.rest_reached(m, world, x, &Motion::of(x)).is_some()
    }

    /// [`Verifier::at_rest`] with `x`'s motion given: the drift bound at rest
    /// ([`Verifier::rest_drift`]), or `None` where `x` is not at rest.
    #[inline(always)]
    fn rest_reached(
        &self,
        m: Manoeuvre,
        world: &World<'_>,
        x: &State,
        motion: &Motion,
    ) -> Option<f64> {
        let drift = Self::rest_drift(world, x, motion)?;
        let need = drift + REST_CLEARANCE;
        // The escape moves away until `escape_distance`, approached from below: it rests
        // beyond half of it (at the whole of it, it could approach rest forever).
        let escape = if m == Manoeuvre::Escape {
            0.5 * self.escape_distance
        } else {
            0.0
        };
        let mut clear = true;
        Self::clearances(world, &model::position(x), |d, _| {
            clear &= d >= need && d >= escape;
        });
        clear.then_some(drift)
    }

    /// The drift bound [`Verifier::tail`] (m) of `x`, of motion `motion`, if it is slow, nearly
    /// level and nearly still enough to be at rest (the rest set without its clearances), else
    /// `None`.
    #[inline(always)]
    fn rest_drift(world: &World<'_>, x: &State, motion: &Motion) -> Option<f64> {
        let Motion { rot, w } = motion;
        let speed = w.norm();
        let rate = model::rate_body(x).norm();
        // (Most states of a flight are too fast or turning: told before the tilt.)
        if speed > REST_SPEED || rate > REST_RATE {
            return None;
        }
        // The tilt from the attitude that holds the vehicle still: level, or (under the robust
        // shield's disturbance estimate) leaning into the acceleration it holds against.
        let n: Vector3<f64> = rot.column(2).into();
        let a = world.model.accel;
        let (cos, sin_tilt) = if a == [0.0; 3] {
            (n[2], (1.0 - n[2] * n[2]).max(0.0).sqrt())
        } else {
            let g = world.env.params.gravity;
            let hold = Vector3::new(-a[0], -a[1], g - a[2]).normalize();
            (n.dot(&hold), n.cross(&hold).norm())
        };
        if speed > REST_SPEED || rate > REST_RATE || cos <= 0.0 || sin_tilt > REST_TILT {
            return None;
        }
        Some(Self::tail(speed, sin_tilt, rate))
    }

    /// Flies `plan` from `x0` on the model until rest, the first unsafe state, or the horizon.
    #[cfg(test)]
    pub(crate) fn rollout(
        &self,
        plan: Plan,
        p: &QuadParams,
        world: &World<'_>,
        x0: &State,
    ) -> Rollout {
        self.rollout_recorded(plan, p, world, x0, &mut NoRecord)
    }

    multiversion! {
        /// Flies `plan` from `x0` on the model until rest, the first unsafe state or the
        /// horizon, each position flown (the start's, each step's, the last) and the drift bound
        /// at rest written into `record`. Where the processor has AVX2 the same code, its model
        /// steps and manoeuvre inputs inlined, is compiled for it (bit-identical flights;
        /// [`crate::simd`]).
        fn rollout_recorded / rollout_recorded_avx2 [R: Record] (
            self: &Self,
            plan: Plan,
            p: &QuadParams,
            world: &World<'_>,
            x0: &State,
            record: &mut R,
        ) -> Rollout => rollout_recorded_portable
    }

    #[inline(always)]
    fn rollout_recorded_portable<R: Record>(
        &self,
        plan: Plan,
        p: &QuadParams,
        world: &World<'_>,
        x0: &State,
        record: &mut R,
    ) -> Rollout {
        record.clear();
        let env = world.env;
        let max_steps = ((self.horizon / env.dt).ceil() as usize).max(1);
        let mut x = *x0;
        let mut plan = plan;
        // The motors of the shield's model (when it has a lag) start at the world's motor
        // state, or else at the manoeuvre's first command.
        let mut motors: Option<Input> = world.motors;
        let push_time = world.push_duration(x0);
        let attitude = AttitudeLoop::new(env.dt, world.model.motor_time_constant);
        let mut closest = f64::INFINITY;
        for k in 0..=max_steps {
            // (`World::unsafe_state`, its clearance kept for the ranking of unsaved flights.)
            record.position(&x);
            let clearance = world.clearance(&x);
            closest = closest.min(clearance);
            if env.diverged(&x) || clearance < 0.0 {
                return Rollout {
                    saved: false,
                    steps: k,
                    unsafe_at: Some(k),
                    closest,
                };
            }
            let motion = Motion::of(&x);
            if let Some(drift) = self.rest_reached(plan.manoeuvre, world, &x, &motion) {
                record.rest(drift + REST_CLEARANCE);
                return Rollout {
                    saved: true,
                    steps: k,
                    unsafe_at: None,
                    closest,
                };
            }
            if k == max_steps {
                break;
            }
            let (u, next) = self.input_by(plan, p, world, &x, &motion, &attitude);
            plan = next;
            let pushed;
            let step_world = if world.push > 0.0 && (k as f64) * env.dt < push_time {
                let mut nearest = (f64::INFINITY, Vector3::zeros());
                Self::clearances(world, &model::position(&x), |d, away| {
                    if d < nearest.0 {
                        nearest = (d, away);
                    }
                });
                let mut model = world.model;
                for (a, t) in model.accel.iter_mut().zip(nearest.1.iter()) {
                    *a -= world.push * t;
                }
                pushed = World { model, ..*world };
                &pushed
            } else {
                world
            };
            let (y, m) = step_world.model_step_motors(p, &x, motors.as_ref().unwrap_or(&u), &u);
            x = y;
            motors = Some(m);
        }
        Rollout {
            saved: false,
            steps: max_steps,
            unsafe_at: None,
            closest,
        }
    }

    /// The first manoeuvre that saves `x`: `prefer` first (the plan in flight, or the manoeuvre
    /// of it from its start), then every manoeuvre from its start. When none does, the one that
    /// stays safe the longest (the latest first unsafe state; a flight that met none but did not
    /// come to rest within the horizon lasts the longest), and of those that meet none, the one
    /// that keeps farthest from the constraints, by more than `FARTHER` (5 cm) (a vehicle that cannot
    /// come to rest, such as one too light to descend level, flies the manoeuvre that stays
    /// clear of them, not the first one tried; flights that fail at the same step keep the
    /// order).
    pub fn saving(
        &self,
        p: &QuadParams,
        world: &World<'_>,
        x: &State,
        prefer: Option<Plan>,
    ) -> Verdict {
        self.saving_all(&[(p, *x)], world, prefer)
    }

    /// [`Verifier::saving`] of several vehicles at once, each from its own state: the first
    /// manoeuvre that saves every one of them (each flying it as its own controller), else the
    /// one whose first failure stays safe the longest. One start: [`Verifier::saving`].
    pub fn saving_all(
        &self,
        starts: &[(&QuadParams, State)],
        world: &World<'_>,
        prefer: Option<Plan>,
    ) -> Verdict {
        self.search(starts, world, prefer, &mut NoRecord, |_| None)
    }

    /// [`Verifier::saving`] of a vehicle among others: a manoeuvre saves `x` only if its flight,
    /// recorded into `flight`, meets none of theirs (`meets`: the first step at which it meets
    /// one, if any). On `Saved`, `flight` is the saving manoeuvre's flight.
    pub fn saving_apart(
        &self,
        p: &QuadParams,
        world: &World<'_>,
        x: &State,
        prefer: Option<Plan>,
        flight: &mut Flight,
        meets: impl FnMut(&Flight) -> Option<usize>,
    ) -> Verdict {
        self.search(&[(p, *x)], world, prefer, flight, meets)
    }

    /// Records into `flight` the flight of `plan` from `x` until rest, the first unsafe state or
    /// the horizon (as every verification flies it); returns whether it saves `x` and the steps
    /// flown.
    pub fn flight_of(
        &self,
        plan: Plan,
        p: &QuadParams,
        world: &World<'_>,
        x: &State,
        flight: &mut Flight,
    ) -> (bool, usize) {
        let r = self.rollout_recorded(plan, p, world, x, flight);
        (r.saved, r.steps)
    }

    /// The search of [`Verifier::saving_all`]; a flight that saves its start is also to meet
    /// nothing of `meets` (the flight of the last start recorded into `record`).
    fn search<R: Record>(
        &self,
        starts: &[(&QuadParams, State)],
        world: &World<'_>,
        prefer: Option<Plan>,
        record: &mut R,
        mut meets: impl FnMut(&R) -> Option<usize>,
    ) -> Verdict {
        let mut steps = 0;
        // (The plan that lasts the longest, the step of its first failure, its least clearance.)
        let mut best = (Plan::start(Manoeuvre::Brake), 0usize, f64::NEG_INFINITY);
        // (A roll-over or a lean from a state that rises slower than `HARD_SPEED` settles at
        // once: the hard brake's law, or the lean's. Asked only when their turn comes: most
        // verifications end at the first manoeuvre.)
        let rising = || {
            starts
                .iter()
                .any(|(_, x)| (model::rotation(x) * model::vel_body(x))[2] >= HARD_SPEED)
        };
        let nominal = !world.env.disturbance.is_active();
        let fresh = Manoeuvre::ALL
            .into_iter()
            .filter(|m| match (nominal, m.is_robust_only()) {
                (true, robust_only) => !robust_only,
                (false, true) => world.push == 0.0,
                (false, false) => !m.is_aggressive(),
            })
            .filter(|m| !m.sheds_climb() || rising())
            .map(Plan::start)
            .filter(|m| Some(*m) != prefer);
        for plan in prefer.into_iter().chain(fresh) {
            let mut failed = None;
            for (p, x) in starts {
                let r = self.rollout_recorded(plan, p, world, x, record);
                steps += r.steps;
                if !r.saved {
                    failed = Some((r.unsafe_at.unwrap_or(usize::MAX), r.closest));
                    break;
                }
                if let Some(k) = meets(record) {
                    failed = Some((k, r.closest));
                    break;
                }
            }
            match failed {
                None => return Verdict::Saved { by: plan, steps },
                Some((lasts, closest))
                    if lasts > best.1
                        || (lasts == usize::MAX
                            && best.1 == lasts
                            && closest > best.2 + FARTHER) =>
                {
                    best = (plan, lasts, closest)
                }
                Some(_) => {}
            }
        }
        Verdict::Unsaved {
            best: best.0,
            steps,
        }
    }
}

/// What a rollout writes down of its flight.
pub(crate) trait Record {
    fn clear(&mut self);
    fn position(&mut self, x: &State);
    fn rest(&mut self, drift: f64);
}

/// Nothing (the single-vehicle verification).
struct NoRecord;

impl Record for NoRecord {
    #[inline(always)]
    fn clear(&mut self) {}
    #[inline(always)]
    fn position(&mut self, _: &State) {}
    #[inline(always)]
    fn rest(&mut self, _: f64) {}
}

impl Record for Flight {
    #[inline]
    fn clear(&mut self) {
        Flight::clear(self);
    }
    #[inline]
    fn position(&mut self, x: &State) {
        self.positions.push([x[0], x[1], x[2]]);
    }
    #[inline]
    fn rest(&mut self, drift: f64) {
        let last = *self.positions.last().expect("a position before the rest");
        self.rest = Some((last, drift));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::settings::EnvSettings;
    use crate::shield::ShieldSettings;

    /// The nearest start (m from the wall, 5 cm steps) from which a vehicle flying at 1.5 m/s
    /// straight at a wall is saved, in `world`.
    fn nearest_saved(v: &Verifier, p: &QuadParams, world: &World<'_>) -> f64 {
        nearest_saved_at(v, p, world, 1.5)
    }

    /// [`nearest_saved`] of a vehicle flying at `speed` (m/s).
    fn nearest_saved_at(v: &Verifier, p: &QuadParams, world: &World<'_>, speed: f64) -> f64 {
        let w = world.env.arena_half_width;
        (1..80)
            .map(|k| 0.05 * k as f64)
            .find(|d| {
                let mut x = model::state_at_rest([w - d, 0.0, 2.0]);
                x[7] = speed;
                matches!(v.saving(p, world, &x, None), Verdict::Saved { .. })
            })
            .expect("saved from 4 m")
    }

    /// The push acts toward the nearest constraint: a vehicle flying at a wall needs more room
    /// to be saved under it, and a longer push more still.
    #[test]
    fn the_push_asks_for_room_toward_the_nearest_constraint() {
        let env = EnvSettings::default();
        let p = env.params;
        let v = Verifier::new(&ShieldSettings::default());
        let plain = World::of(&env, &[]);
        let mut pushed = [plain; 3];
        for (w, t) in pushed.iter_mut().zip([0.5, 1.0, 0.0]) {
            w.push = 3.0;
            w.push_time = t;
        }
        let d0 = nearest_saved(&v, &p, &plain);
        let d1 = nearest_saved(&v, &p, &pushed[0]);
        let d2 = nearest_saved(&v, &p, &pushed[1]);
        println!("nearest saved: {d0:.2} m, pushed 0.5 s {d1:.2} m, 1 s {d2:.2} m");
        assert!(d1 >= d0 + 0.1 && d2 >= d1 + 0.1, "{d0} {d1} {d2}");
        // No time, no push.
        assert_eq!(nearest_saved(&v, &p, &pushed[2]), d0);
    }

    /// Where no manoeuvre saves a state and none meets an unsafe state within the horizon
    /// either, the one that keeps farthest from the constraints is the best, not the first one
    /// tried: a vehicle flying at a wall, a horizon too short to come to rest in.
    #[test]
    fn of_flights_that_meet_no_constraint_the_one_farthest_from_them_is_best() {
        let env = EnvSettings::default();
        let p = env.params;
        let v = Verifier::new(&ShieldSettings {
            backup_horizon: 0.5,
            ..ShieldSettings::default()
        });
        let world = World::of(&env, &[]);
        let mut x = model::state_at_rest([env.arena_half_width - 1.5, 0.0, 2.0]);
        x[7] = 2.0;
        let flights: Vec<(Manoeuvre, Rollout)> = Manoeuvre::ALL
            .into_iter()
            .filter(|m| !m.is_robust_only())
            .map(|m| (m, v.rollout(Plan::start(m), &p, &world, &x)))
            .collect();
        println!("{flights:?}");
        assert!(flights
            .iter()
            .all(|(_, r)| !r.saved && r.unsafe_at.is_none()));
        // (The first of the farthest: a later one that keeps as far is no better.)
        let farthest = flights
            .iter()
            .min_by(|a, b| b.1.closest.total_cmp(&a.1.closest))
            .map(|(m, _)| *m)
            .unwrap();
        // The first one tried is not the farthest here, so the rule is what picks it.
        assert_ne!(farthest, Manoeuvre::ALL[0]);
        match v.saving(&p, &world, &x, None) {
            Verdict::Unsaved { best, .. } => assert_eq!(best.manoeuvre, farthest),
            saved => panic!("{saved:?}"),
        }
    }

    /// The push lasts its whole time from starts at `push_speed` or faster, in proportion to the
    /// speed below it, not at all at rest: a slow vehicle needs less room than under a push of
    /// the whole time, more than without one; a fast one the same room either way.
    #[test]
    fn the_push_of_a_slow_start_is_short() {
        let env = EnvSettings::default();
        let p = env.params;
        let v = Verifier::new(&ShieldSettings::default());
        let unpushed = World::of(&env, &[]);
        let whole = World {
            push: 3.0,
            push_time: 1.0,
            ..unpushed
        };
        let scaled = World {
            push_speed: 1.0,
            ..whole
        };
        let at = |speed: f64| {
            let mut x = model::state_at_rest([0.0, 0.0, 2.0]);
            x[7] = speed;
            x
        };
        assert_eq!(scaled.push_duration(&at(0.0)), 0.0);
        assert!((scaled.push_duration(&at(0.4)) - 0.4).abs() < 1e-12);
        assert_eq!(scaled.push_duration(&at(2.0)), 1.0);
        assert_eq!(whole.push_duration(&at(0.0)), 1.0);
        let d = |w: &World<'_>, speed| nearest_saved_at(&v, &p, w, speed);
        let slow = [d(&unpushed, 0.4), d(&scaled, 0.4), d(&whole, 0.4)];
        println!("nearest saved at 0.4 m/s (unpushed, scaled, whole): {slow:?}");
        assert!(slow[0] < slow[1] && slow[1] < slow[2], "{slow:?}");
        assert_eq!(d(&scaled, 1.5), d(&whole, 1.5));
    }

    /// Every position a rollout writes down and its rest drift, as bits.
    #[derive(Default, PartialEq, Debug)]
    struct Bits(Vec<u64>);

    impl Record for Bits {
        fn clear(&mut self) {
            self.0.clear();
        }
        fn position(&mut self, x: &State) {
            self.0.extend(x.iter().map(|v| v.to_bits()));
        }
        fn rest(&mut self, drift: f64) {
            self.0.push(drift.to_bits());
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_rollouts_avx2_build_flies_the_portable_ones_bits() {
        use crate::model::Forcing;
        use crate::rng::Rng;
        use crate::scenario::Sphere;
        if !crate::simd::has_avx2() {
            return;
        }
        let p = QuadParams::default();
        let env = EnvSettings::default();
        let v = Verifier::new(&ShieldSettings::default());
        let mut rng = Rng::new(11);
        let (mut a, mut b) = (Bits::default(), Bits::default());
        let mut flown = 0;
        for case in 0..600 {
            let spheres = Sphere::draw(&mut rng, case % 6, (0.5, 4.0), (0.2, 0.8));
            let mut world = World::of(&env, &spheres);
            if case % 2 == 1 {
                // The robust shield's model: lagged motors, drag, a disturbance estimate, the
                // push and the margin.
                world.model = Forcing {
                    drag: [0.3, 0.3, 0.1],
                    accel: [
                        rng.range(-1.0, 1.0),
                        rng.range(-1.0, 1.0),
                        rng.range(-1.0, 1.0),
                    ],
                    angular: [rng.range(-2.0, 2.0), rng.range(-2.0, 2.0), 0.0],
                    motor_time_constant: 0.03,
                    ..Forcing::NONE
                };
                world.motors = Some(std::array::from_fn(|_| rng.range(p.motor_min, p.motor_max)));
                world.push = 2.9;
                world.margin = 0.3;
            }
            let mut x = model::state_at_rest([
                rng.range(-3.0, 3.0),
                rng.range(-3.0, 3.0),
                rng.range(0.3, 5.5),
            ]);
            for v in &mut x[3..] {
                *v += rng.range(-1.5, 1.5);
            }
            model::normalize_quaternion(&mut x);
            for m in Manoeuvre::ALL {
                let plan = Plan::start(m);
                let r = v.rollout_recorded_portable(plan, &p, &world, &x, &mut a);
                // SAFETY: AVX2 checked above.
                let s = unsafe { v.rollout_recorded_avx2(plan, &p, &world, &x, &mut b) };
                assert_eq!(
                    (r.saved, r.steps, r.unsafe_at),
                    (s.saved, s.steps, s.unsafe_at)
                );
                assert_eq!(r.closest.to_bits(), s.closest.to_bits());
                assert_eq!(a, b, "case {case}, {m:?}");
                flown += r.steps;
            }
        }
        assert!(
            flown > 20_000,
            "{flown} steps flown: the flights are to be long enough to tell"
        );
    }
}
