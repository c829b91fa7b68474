//! The ECBF safety shield (DESIGN.md §3): the QP that filters any policy's motor inputs.
//!
//! For each vehicle at each control step the shield solves
//!
//! ```text
//!     min_u ½‖u − u_nom‖²   s.t.   L_f²h_i + L_gL_fh_i · u ≥ −k1 h_i − k2 ḣ_i   (every barrier i)
//!                                  |ω⁺_j(u)| ≤ ω_max,j                       (rate rows)
//!                                  u_min ≤ u ≤ u_max
//! ```
//!
//! with the exact barriers of [`crate::barrier`]: one per sphere of the vehicle's obstacles
//! (radius + vehicle radius + margin), the ground, the ceiling and the four walls of the arena
//! (half-spaces), and a tilt limit. The QP is solved by the exact dense active-set solver of
//! [`crate::dense_qp`] (default) or by Clarabel ([`ShieldSolver`]); rows that every input within
//! the motor limits satisfies are left out first. When the rows and the motor limits conflict the
//! shield solves a relaxed problem with two slacks (position rows, and the cheaper attitude rows)
//! or applies a declared backup policy, and always reports it ([`ShieldStatus`], slack): the
//! nominal input is never passed through silently.
//!
//! # Why it is safe in fact at 20 Hz: the design and the measurements that chose it
//!
//! The plain method (the paper's, [`ShieldSettings::paper`]) reproduces DESIGN.md §3's finding
//! on the paper scenario: the vehicle enters the sphere by 17.5 mm with one infeasible QP. Each
//! failure mode is defeated by one element of the default, and removing any one of them brings
//! collisions back (`cargo bench -p quadshield --bench shield -- exp`, table below):
//!
//! 1. **Loss of authority** (`L_gL_fh = 0` when the thrust axis is perpendicular to `p`). The
//!    sphere and wall barriers act on the *look-ahead point* `s = r + λ (n − e3)`,
//!    `λ = ½ g T²` with `T = lookahead_time = 0.2 s` (where a vehicle at rest would be after T
//!    holding its attitude at hover thrust). `s̈` contains `λ Q (ω̇ × e3)`, so the roll and pitch
//!    torques enter `L_gL_fh`: the shield tilts the vehicle away and brakes, instead of only
//!    modulating thrust. The radius is inflated by `λ · 2 sin(θ_max/2)` (0.10 m), so that the
//!    look-ahead barrier ≥ 0 implies the plain one ≥ 0 whenever the tilt is within θ_max. The
//!    ground and the ceiling keep the plain barrier: within the tilt limit the collective keeps
//!    its authority over them (`n_z ≥ cos θ_max`), and a look-ahead there let the QP "lower" its
//!    look-ahead point by tilting under the ceiling (measured: more relaxed QPs and leaving the
//!    arena).
//! 2. **Sampling and the gains.** The paper's K = [1.65, 1.65] has complex poles
//!    (`s² + 1.65 s + 1.65`, roots −0.825 ± 0.995i): while the row is active, `h` follows a damped
//!    oscillation and crosses zero, whatever the sampling. The default keeps the paper's
//!    k1 = 1.65 and damps it critically, K = [1.65, 2.57] (double pole at −1.28); with K paper
//!    the stiff tracking controller still collided (table). Margins of 0.05 m (spheres, ground)
//!    and 0.1 m (ceiling, walls) absorb the zero-order-hold error. The attitude is fast against
//!    the 0.05 s hold (149 rad/s² of roll authority: 7.5 rad/s per step), so it gets its own rows:
//!    a tilt limit θ_max = 30° with fast gains [100, 20] (double pole at −10; with the paper's
//!    gains `ḧ ≈ −θ̇²` near level caps the rates at ~0.5 rad/s and the QP is infeasible at once)
//!    and discrete-time rate rows on the predicted rates of the next step,
//!    `ω⁺ = ω + dt J⁻¹(M u − ω × Jω)`, |ω⁺| ≤ 3 rad/s (roll, pitch), 1 rad/s (yaw). Without the
//!    rate rows a random policy spins the vehicle and collides.
//! 3. **Infeasibility.** The relaxed problem `min ½‖u − u_nom‖² + ½ρ_p s_p² + ½ρ_a s_a²` keeps the
//!    motor limits hard, gives the attitude rows the cheaper slack (ρ_a = 1e3 < ρ_p = 1e6) so that
//!    they yield first, and reports both slacks (status [`ShieldStatus::Relaxed`]). The declared
//!    alternative, a level-and-brake backup policy ([`InfeasibleMode::Backup`], also applied on
//!    a solver failure), keeps a random policy upright but lets a tracking controller collide
//!    (braking does not steer around the sphere): it is not the default.
//!
//! Also tried and rejected by measurement: a one-step verification on the engine's own model
//! that switched to the braking backup when the filtered input's predicted next state left the
//! safe set (it made things worse: the backup, not the QP, then drove into the spheres).
//!
//! Measured (`exp` mode; 256 vehicles × 1000 steps per row, fields of 1 to 8 spheres; "random":
//! uniformly random actions from the default start on the ground, "random mid": from (1, 0, 2)
//! with 0.3 m noise amid the spheres; "pd": PD tracking of the circle, soft kp = kd = 4 and stiff
//! kp = 16, kd = 8; collisions + ground contacts out of ~256 000 vehicle-steps each):
//!
//! | shield                         | paper: min dist | random | random mid | pd soft | pd stiff | pd mid |
//! |--------------------------------|-----------------|--------|------------|---------|----------|--------|
//! | none                           | −0.499 m        | 19 216 | 11 521     | 913     | 882      | 914    |
//! | paper ECBF                     | −0.0175 m       | 24 637 | 12 546     | 898     | 879      | 845    |
//! | paper ECBF + envelope          | +0.033 m        | 1 139  | 2 803      | 40      | 94       | 393    |
//! | default, K = [1.65, 1.65]      | +0.075 m        | 0      | 0          | 1       | 4        | 0      |
//! | default, no look-ahead         | +0.050 m        | 3 936  | 3 041      | 22      | 72       | 245    |
//! | default, tilt gains paper      | left the circle | 2 043  | 2 134      | 143     | 110      | 107    |
//! | default, no rate rows          | +0.128 m        | 1 643  | 1 505      | 0       | 0        | 0      |
//! | default, backup on infeasible  | +0.157 m        | 0      | 0          | 63      | 97       | 100    |
//! | **default**                    | **+0.184 m**    | **0**  | **0**      | **0**   | **0**    | **0**  |
//!
//! ("envelope": ground, arena, tilt and rate rows and the margins, without look-ahead or the
//! damped gains.) With the default, a random policy is corrected on 99.8 % of its steps and
//! relaxed on 7.7 % (the tilt limit then yields: the largest tilt seen was 63°); the stiff
//! tracking controller is corrected on 65 % and relaxed on 1.6 %. The tests
//! (`tests/shield.rs`, `tests/test_shield.py`) repeat these checks with the MPC as the nominal.

mod rows;

use std::cell::RefCell;

use nalgebra::Vector3;

use crate::barrier::{lookahead_length, Barrier};
use crate::batch::Batch;
use crate::dense_qp::{DenseQp, QpResult, QpStatus, Rows};
use crate::error::{finite, non_negative, positive, Error, Result};
use crate::model::{self, Input, State, INPUT_DIM};
use crate::params::QuadParams;
use crate::scenario::Sphere;
use crate::settings::EnvSettings;

/// Which solver the shield uses for its QP.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShieldSolver {
    /// The exact dense active-set solver of [`crate::dense_qp`] (default: fast, no allocation).
    Dense,
    /// Clarabel (interior point), for comparison. Builds a solver per QP (allocates).
    Clarabel,
}

/// What the shield does when the barrier rows and the motor limits admit no input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InfeasibleMode {
    /// Solve the relaxed problem `min ½‖u − u_nom‖² + ½ρ_p s_p² + ½ρ_a s_a²` with one slack for
    /// the position rows and one (cheaper) for the attitude rows; the motor limits stay hard.
    /// The slacks are reported.
    Relax,
    /// Apply the backup policy ([`backup_input`]: level off and brake).
    Backup,
}

/// Gains `K = [k1, k2]` of an exponential CBF: `ḧ ≥ −k1 h − k2 ḣ`. The poles are the roots of
/// `s² + k2 s + k1`; they must be real (`k2² ≥ 4 k1`) for the ECBF to keep `h ≥ 0`.
pub type Gains = [f64; 2];

/// Settings of the shield. `Default` is the project's shield (the module documentation says why
/// each default); [`ShieldSettings::paper`] is the paper's plain ECBF on the spheres alone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShieldSettings {
    /// The QP solver.
    pub solver: ShieldSolver,
    /// ECBF gains of the sphere barriers. Default [1.65, 2.57]: the paper's k1 = 1.65, critically
    /// damped (the paper's [1.65, 1.65] has complex poles, see the module documentation).
    pub sphere_gains: Gains,
    /// Safety margin (m) added to every sphere radius (besides the vehicle radius).
    pub sphere_margin: f64,
    /// Keep above the ground `z ≥ ground_height + ground_margin`.
    pub ground: bool,
    /// ECBF gains of the ground, ceiling and wall half-spaces.
    pub plane_gains: Gains,
    /// Safety margin (m) of the ground.
    pub ground_margin: f64,
    /// Keep below the ceiling `z ≤ ceiling − arena_margin`.
    pub ceiling: bool,
    /// Keep inside the walls `|x|, |y| ≤ arena_half_width − arena_margin`.
    pub walls: bool,
    /// Safety margin (m) of the ceiling and the walls.
    pub arena_margin: f64,
    /// Tilt limit θ_max (rad) between the thrust axis and the vertical; `None` disables it.
    pub tilt_max: Option<f64>,
    /// ECBF gains of the tilt limit (the attitude is fast: its gains are much higher).
    pub tilt_gains: Gains,
    /// Roll and pitch rate limit (rad/s), enforced on the predicted rates at the next step;
    /// `None` disables it.
    pub rate_max: Option<f64>,
    /// Yaw rate limit (rad/s), likewise.
    pub yaw_rate_max: Option<f64>,
    /// Look-ahead time T (s) of the position barriers (look-ahead length `½ g T²`, see
    /// [`crate::barrier`]); 0 gives the plain barriers of DESIGN.md §3.
    pub lookahead_time: f64,
    /// Penalty ρ_p of the slack of the position rows (spheres, ground, ceiling, walls) in the
    /// relaxed problem.
    pub slack_penalty: f64,
    /// Penalty ρ_a of the slack of the attitude rows (tilt and rates) in the relaxed problem:
    /// lower, so that the attitude limits give way before the position barriers do.
    pub attitude_slack_penalty: f64,
    /// What to do when the QP is infeasible.
    pub on_infeasible: InfeasibleMode,
    /// Corrections `‖u − u_nom‖` (input units) at or below this do not count as interventions.
    pub intervention_tol: f64,
}

impl Default for ShieldSettings {
    fn default() -> Self {
        ShieldSettings {
            solver: ShieldSolver::Dense,
            sphere_gains: [1.65, 2.57],
            sphere_margin: 0.05,
            ground: true,
            plane_gains: [1.65, 2.57],
            ground_margin: 0.05,
            ceiling: true,
            walls: true,
            arena_margin: 0.1,
            tilt_max: Some(30f64.to_radians()),
            tilt_gains: [100.0, 20.0],
            rate_max: Some(3.0),
            yaw_rate_max: Some(1.0),
            lookahead_time: 0.2,
            slack_penalty: 1e6,
            attitude_slack_penalty: 1e3,
            on_infeasible: InfeasibleMode::Relax,
            intervention_tol: 1e-9,
        }
    }
}

fn gains_ok(name: &str, k: &Gains) -> Result<()> {
    non_negative(&format!("{name}[0]"), k[0])?;
    non_negative(&format!("{name}[1]"), k[1])
}

impl ShieldSettings {
    /// The paper's shield: the exact ECBF of DESIGN.md §3 on the spheres only, K = [1.65, 1.65],
    /// no margin, no look-ahead, no ground, arena, tilt or rate rows.
    pub fn paper() -> Self {
        ShieldSettings {
            sphere_gains: [1.65, 1.65],
            sphere_margin: 0.0,
            ground: false,
            ceiling: false,
            walls: false,
            tilt_max: None,
            rate_max: None,
            yaw_rate_max: None,
            lookahead_time: 0.0,
            ..ShieldSettings::default()
        }
    }

    /// Checks every field; the error names the offending field.
    pub fn validate(&self) -> Result<()> {
        gains_ok("sphere_gains", &self.sphere_gains)?;
        gains_ok("plane_gains", &self.plane_gains)?;
        gains_ok("tilt_gains", &self.tilt_gains)?;
        non_negative("sphere_margin", self.sphere_margin)?;
        finite("ground_margin", self.ground_margin)?;
        finite("arena_margin", self.arena_margin)?;
        if let Some(t) = self.tilt_max {
            if !(t.is_finite() && t > 0.0 && t < std::f64::consts::FRAC_PI_2) {
                return Err(Error::invalid(
                    "tilt_max",
                    format!("expected an angle in (0, π/2) rad, got {t}"),
                ));
            }
        }
        if let Some(r) = self.rate_max {
            positive("rate_max", r)?;
        }
        if let Some(r) = self.yaw_rate_max {
            positive("yaw_rate_max", r)?;
        }
        non_negative("lookahead_time", self.lookahead_time)?;
        if self.lookahead_time > 2.0 {
            return Err(Error::invalid(
                "lookahead_time",
                format!("expected at most 2 s, got {}", self.lookahead_time),
            ));
        }
        positive("slack_penalty", self.slack_penalty)?;
        positive("attitude_slack_penalty", self.attitude_slack_penalty)?;
        non_negative("intervention_tol", self.intervention_tol)?;
        Ok(())
    }
}

/// What the shield sees of the world besides the vehicle.
#[derive(Debug, Clone, Copy)]
pub struct World<'a> {
    /// The spheres to avoid (the vehicle's obstacles this episode).
    pub spheres: &'a [Sphere],
    /// Radius of the vehicle (m), added to every sphere.
    pub vehicle_radius: f64,
    /// Height of the ground plane (m).
    pub ground_height: f64,
    /// Height of the ceiling (m).
    pub ceiling: f64,
    /// Half width of the arena walls (m).
    pub arena_half_width: f64,
    /// Control period (s), for the rate rows and the backup policy.
    pub dt: f64,
}

impl<'a> World<'a> {
    /// The world of a batch's settings with the given spheres.
    pub fn of(settings: &EnvSettings, spheres: &'a [Sphere]) -> Self {
        World {
            spheres,
            vehicle_radius: settings.vehicle_radius,
            ground_height: settings.ground_height,
            ceiling: settings.ceiling,
            arena_half_width: settings.arena_half_width,
            dt: settings.dt,
        }
    }

    /// Checks every field; the error names the offending field.
    pub fn validate(&self) -> Result<()> {
        for (i, s) in self.spheres.iter().enumerate() {
            s.validate(&format!("obstacles[{i}]"))?;
        }
        non_negative("vehicle_radius", self.vehicle_radius)?;
        finite("ground_height", self.ground_height)?;
        finite("ceiling", self.ceiling)?;
        positive("arena_half_width", self.arena_half_width)?;
        positive("dt", self.dt)
    }
}

/// What the shield did, as a code (the `shield_status` info column).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum ShieldStatus {
    /// No shield.
    #[default]
    Off = 0,
    /// The nominal input satisfied every row: passed through unchanged.
    Clear = 1,
    /// The QP was solved and changed the input.
    Corrected = 2,
    /// The rows and the motor limits conflicted: the relaxed problem was solved (slack > 0).
    Relaxed = 3,
    /// The rows and the motor limits conflicted and `on_infeasible = Backup`: the backup policy
    /// was applied.
    Backup = 4,
    /// The solver failed (Clarabel error or iteration cap, on the relaxed problem too): the
    /// backup policy was applied.
    SolverFailed = 5,
}

impl ShieldStatus {
    pub fn code(self) -> u8 {
        self as u8
    }
}

/// One vehicle-step of the shield.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ShieldReport {
    pub status: ShieldStatus,
    /// The applied input differs from the nominal by more than `intervention_tol`.
    pub intervened: bool,
    /// `‖u − u_nom‖` (input units, N when kT = 1), with `u_nom` clipped to the motor limits.
    pub correction: f64,
    /// Slack of the position rows in the relaxed problem (0 unless `status` is `Relaxed`), in
    /// the units of the barrier's `ḧ`.
    pub slack: f64,
    /// Slack of the attitude rows (tilt, rates) in the relaxed problem.
    pub attitude_slack: f64,
    /// Smallest plain position barrier value at the filtered state (the state before the step),
    /// without margins or look-ahead: spheres `‖r − c‖² − (ρ + r_v)²` (m²), ground, ceiling and
    /// walls `νᵀr − d` (m); +inf if none. Negative means inside an obstacle or out of the arena.
    pub barrier_min: f64,
}

/// The shield: validated settings with their derived constants. Cheap to copy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shield {
    settings: ShieldSettings,
    /// `cos θ_max` (or −1 without a tilt limit).
    cos_tilt: f64,
    /// `2 sin(θ_max / 2)` (2 without a tilt limit): the largest `‖n − e3‖` under the tilt limit.
    axis_offset_max: f64,
}

/// Capacity of the row buffers before they grow.
const ROWS_HINT: usize = 96;

/// The shield QP of one vehicle-step: `min ½‖u − u_nom‖²` s.t. `rows · u ≥ rhs` and
/// `u_min ≤ u ≤ u_max`. The first `position_rows` rows are the position barriers (spheres, then
/// half-spaces), the rest the attitude rows (tilt, then rates), in the units of their barrier
/// conditions. Rows that every input within the motor limits satisfies are left out. Buffers
/// are reused.
#[derive(Debug, Clone, Default)]
pub struct ShieldQp {
    pub nominal: Input,
    pub rows: Rows<INPUT_DIM>,
    pub lower: Input,
    pub upper: Input,
    pub position_rows: usize,
    /// The first row that no input within the motor limits satisfies, if any: then the hard QP
    /// is infeasible.
    pub unreachable_row: Option<usize>,
    /// Smallest plain barrier value at the state (see [`ShieldReport::barrier_min`]).
    pub barrier_min: f64,
    dense: DenseQp<INPUT_DIM>,
    dense_relaxed: DenseQp<6>,
    relaxed: Rows<6>,
}

thread_local! {
    static QP: RefCell<ShieldQp> = RefCell::new(ShieldQp::new());
}

impl Shield {
    /// Validates the settings and prepares the shield.
    pub fn new(settings: ShieldSettings) -> Result<Self> {
        settings.validate()?;
        let (cos_tilt, axis_offset_max) = match settings.tilt_max {
            Some(t) => (t.cos(), 2.0 * (0.5 * t).sin()),
            None => (-1.0, 2.0),
        };
        Ok(Shield {
            settings,
            cos_tilt,
            axis_offset_max,
        })
    }

    pub fn settings(&self) -> &ShieldSettings {
        &self.settings
    }

    /// Calls `f(plain, used, gains)` for every barrier of `world`: `plain` without margins or
    /// look-ahead (what is reported), `used` as it enters the QP.
    #[inline]
    fn for_each_barrier(
        &self,
        p: &QuadParams,
        world: &World<'_>,
        mut f: impl FnMut(Barrier, Barrier, Gains),
    ) {
        let s = &self.settings;
        let lambda = lookahead_length(p, s.lookahead_time);
        // With the tilt limit, ‖s − r‖ = λ‖n − e3‖ ≤ λ · 2 sin(θ_max/2): inflating by it makes the
        // look-ahead barrier imply the plain one.
        let infl = lambda * self.axis_offset_max;
        for sp in world.spheres {
            let plain = Barrier::Sphere {
                center: sp.center,
                radius: sp.radius + world.vehicle_radius,
                lookahead: 0.0,
            };
            let used = Barrier::Sphere {
                center: sp.center,
                radius: sp.radius + world.vehicle_radius + s.sphere_margin + infl,
                lookahead: lambda,
            };
            f(plain, used, s.sphere_gains);
        }
        // The walls (vertical planes) use the look-ahead point like the spheres; the ground and
        // the ceiling do not: the collective thrust keeps its authority over them within the
        // tilt limit, and a look-ahead would let the QP tilt the vehicle to "lower" its
        // look-ahead point under the ceiling (measured: more relaxed QPs).
        let mut plane = |normal: [f64; 3], offset: f64, margin: f64, lookahead: bool| {
            let plain = Barrier::HalfSpace {
                normal,
                offset,
                lookahead: 0.0,
            };
            let (la, inf) = if lookahead {
                (lambda, infl)
            } else {
                (0.0, 0.0)
            };
            let used = Barrier::HalfSpace {
                normal,
                offset: offset + margin + inf,
                lookahead: la,
            };
            f(plain, used, s.plane_gains);
        };
        if s.ground {
            plane([0.0, 0.0, 1.0], world.ground_height, s.ground_margin, false);
        }
        if s.ceiling {
            plane([0.0, 0.0, -1.0], -world.ceiling, s.arena_margin, false);
        }
        if s.walls {
            let w = world.arena_half_width;
            plane([1.0, 0.0, 0.0], -w, s.arena_margin, true);
            plane([-1.0, 0.0, 0.0], -w, s.arena_margin, true);
            plane([0.0, 1.0, 0.0], -w, s.arena_margin, true);
            plane([0.0, -1.0, 0.0], -w, s.arena_margin, true);
        }
        if s.tilt_max.is_some() {
            let b = Barrier::Tilt {
                cos_max: self.cos_tilt,
            };
            f(b, b, s.tilt_gains);
        }
    }

    /// Filters one nominal input: returns the input to apply (always within the motor limits) and
    /// what the shield did. `u_nom` is in input units (see [`QuadParams::action_to_input`]); it is
    /// clipped to the motor limits first. Uses a per-thread QP buffer: no allocation once warm.
    pub fn filter(
        &self,
        p: &QuadParams,
        world: &World<'_>,
        x: &State,
        u_nom: &Input,
    ) -> (Input, ShieldReport) {
        QP.with(|cell| match cell.try_borrow_mut() {
            Ok(mut qp) => self.filter_with(p, world, x, u_nom, &mut qp),
            // Re-entrant use (not expected): a fresh buffer.
            Err(_) => self.filter_with(p, world, x, u_nom, &mut ShieldQp::new()),
        })
    }

    /// Filters many states at once, outside any batch: `states` is N × 13 (row-major; quaternions
    /// are normalised), `actions` N × 4 normalised actions in [−1, 1] (clipped, see
    /// [`QuadParams::action_to_input`]). Writes the safe normalised actions into `safe` (N × 4),
    /// the corresponding motor inputs into `inputs` (N × 4) and one report per row. Rows are
    /// independent (parallel for large N, same result).
    #[allow(clippy::too_many_arguments)]
    pub fn filter_actions(
        &self,
        p: &QuadParams,
        world: &World<'_>,
        states: &[f64],
        actions: &[f64],
        safe: &mut [f64],
        inputs: &mut [f64],
        reports: &mut [ShieldReport],
    ) -> Result<()> {
        use rayon::prelude::*;
        let n = reports.len();
        let shape = |name: &str, got: usize, cols: usize| {
            if got != n * cols {
                Err(Error::shape(
                    name,
                    format!("({n}, {cols})"),
                    format!("{got} entries"),
                ))
            } else {
                Ok(())
            }
        };
        shape("state", states.len(), crate::model::STATE_DIM)?;
        shape("action", actions.len(), INPUT_DIM)?;
        shape("safe", safe.len(), INPUT_DIM)?;
        shape("inputs", inputs.len(), INPUT_DIM)?;
        p.validate()?;
        world.validate()?;
        if let Some(k) = actions.iter().position(|a| !a.is_finite()) {
            return Err(Error::invalid(
                "action",
                format!(
                    "must be finite; entry {} of row {} is {}",
                    k % INPUT_DIM,
                    k / INPUT_DIM,
                    actions[k]
                ),
            ));
        }
        for (i, x) in states.chunks(crate::model::STATE_DIM).enumerate() {
            let qn: f64 = x[3..7].iter().map(|v| v * v).sum();
            if qn <= 1e-12 && x.iter().all(|v| v.is_finite()) {
                return Err(Error::invalid(
                    "state",
                    format!("the quaternion (entries 3..7) of row {i} is zero"),
                ));
            }
        }
        type Row<'a> = (
            (&'a [f64], &'a [f64]),
            ((&'a mut [f64], &'a mut [f64]), &'a mut ShieldReport),
        );
        let work = |((x, a), ((o, i), r)): Row<'_>| {
            let mut state = [0.0; crate::model::STATE_DIM];
            state.copy_from_slice(x);
            model::normalize_quaternion(&mut state);
            let u_nom: Input = std::array::from_fn(|k| p.action_to_input(a[k]));
            let (u, rep) = self.filter(p, world, &state, &u_nom);
            for k in 0..INPUT_DIM {
                o[k] = p.input_to_action(u[k]).clamp(-1.0, 1.0);
                i[k] = u[k];
            }
            *r = rep;
        };
        const D: usize = crate::model::STATE_DIM;
        if n >= 256 {
            states
                .par_chunks(D)
                .zip(actions.par_chunks(INPUT_DIM))
                .zip(
                    safe.par_chunks_mut(INPUT_DIM)
                        .zip(inputs.par_chunks_mut(INPUT_DIM))
                        .zip(reports.par_iter_mut()),
                )
                .with_min_len(128)
                .for_each(work);
        } else {
            states
                .chunks(D)
                .zip(actions.chunks(INPUT_DIM))
                .zip(
                    safe.chunks_mut(INPUT_DIM)
                        .zip(inputs.chunks_mut(INPUT_DIM))
                        .zip(reports.iter_mut()),
                )
                .for_each(work);
        }
        Ok(())
    }

    /// [`Shield::filter`] with an explicit QP buffer.
    pub fn filter_with(
        &self,
        p: &QuadParams,
        world: &World<'_>,
        x: &State,
        u_nom: &Input,
        qp: &mut ShieldQp,
    ) -> (Input, ShieldReport) {
        let s = &self.settings;
        let u_nom = clip_input(p, u_nom);
        let mut report = ShieldReport::default();
        let finish = |u: Input, mut report: ShieldReport| {
            report.correction = dist(&u, &u_nom);
            report.intervened = report.correction > s.intervention_tol;
            if report.status == ShieldStatus::Corrected && !report.intervened {
                report.status = ShieldStatus::Clear;
            }
            (u, report)
        };
        if !model::is_finite(x) {
            // Nothing meaningful to filter (the batch reports the divergence): hover thrust.
            report.status = ShieldStatus::SolverFailed;
            report.barrier_min = f64::NAN;
            return finish(clip_input(p, &[p.hover_input(); INPUT_DIM]), report);
        }
        self.build_qp(p, world, x, &u_nom, qp);
        report.barrier_min = qp.barrier_min;
        // A row no input within the motor limits satisfies proves the hard QP infeasible: no
        // hard solve then (it could only fail), and the relaxed problem starts from that row
        // and the corner of the motor box nearest to meeting it.
        let hard = match qp.unreachable_row {
            Some(_) => None,
            None => Some(qp.solve(s.solver)),
        };
        let u = match hard {
            Some(h) if h.status == QpStatus::Solved => {
                report.status = ShieldStatus::Corrected;
                h.x
            }
            _ => match s.on_infeasible {
                InfeasibleMode::Relax => {
                    let corner;
                    let start = match &hard {
                        Some(h) => &h.active_set[..h.active],
                        None => {
                            corner = qp.unreachable_start();
                            &corner.0[..corner.1]
                        }
                    };
                    let (u, sp, sa, st) = qp.solve_relaxed(
                        s.solver,
                        s.slack_penalty,
                        s.attitude_slack_penalty,
                        start,
                    );
                    if st == QpStatus::Solved {
                        report.status = ShieldStatus::Relaxed;
                        report.slack = sp;
                        report.attitude_slack = sa;
                        u
                    } else {
                        report.status = ShieldStatus::SolverFailed;
                        backup_input(s, p, world, x)
                    }
                }
                InfeasibleMode::Backup => {
                    report.status = match hard {
                        Some(h) if h.status != QpStatus::Infeasible => ShieldStatus::SolverFailed,
                        _ => ShieldStatus::Backup,
                    };
                    backup_input(s, p, world, x)
                }
            },
        };
        finish(clip_input(p, &u), report)
    }
}

impl ShieldQp {
    pub fn new() -> Self {
        ShieldQp {
            rows: Rows::with_capacity(ROWS_HINT),
            relaxed: Rows::with_capacity(ROWS_HINT),
            dense_relaxed: DenseQp::refined(),
            ..Default::default()
        }
    }

    /// Solves the hard QP with the given solver.
    pub fn solve(&mut self, solver: ShieldSolver) -> QpResult<INPUT_DIM> {
        match solver {
            ShieldSolver::Dense => self.solve_dense(),
            ShieldSolver::Clarabel => self.solve_clarabel(),
        }
    }

    /// Solves the hard QP with the dense solver.
    pub fn solve_dense(&mut self) -> QpResult<INPUT_DIM> {
        self.dense
            .solve(&self.nominal, &self.rows, &self.lower, &self.upper)
    }

    /// Solves the hard QP with Clarabel.
    pub fn solve_clarabel(&self) -> QpResult<INPUT_DIM> {
        clarabel_solve(&self.nominal, &self.rows, &self.lower, &self.upper)
    }

    /// The rows of the hard QP with the motor limits as rows (for checks and other solvers).
    pub fn all_rows(&self) -> (Vec<[f64; INPUT_DIM]>, Vec<f64>) {
        let mut a: Vec<[f64; INPUT_DIM]> = (0..self.rows.len()).map(|j| self.rows.row(j)).collect();
        let mut b = self.rows.rhs_vec();
        for k in 0..INPUT_DIM {
            let mut e = [0.0; INPUT_DIM];
            e[k] = 1.0;
            a.push(e);
            b.push(self.lower[k]);
            e[k] = -1.0;
            a.push(e);
            b.push(-self.upper[k]);
        }
        (a, b)
    }

    /// Solves the relaxed problem `min ½‖u − u_nom‖² + ½ρ_p s_p² + ½ρ_a s_a²` (s ≥ 0; position
    /// rows get `+ s_p`, attitude rows `+ s_a`, each in the units of its barrier condition);
    /// returns the input, the two slacks and the status. Written in
    /// `x = (u, √ρ_p s_p, √ρ_a s_a)` so that the Hessian is the identity. `hard_active` is the
    /// active set where the hard solve of these rows gave up, or another guess (numbered as in
    /// [`QpResult::active_set`] of the hard QP, at most six; may be empty): the dense solver
    /// starts from it.
    pub fn solve_relaxed(
        &mut self,
        solver: ShieldSolver,
        rho_p: f64,
        rho_a: f64,
        hard_active: &[usize],
    ) -> (Input, f64, f64, QpStatus) {
        let (x0, lo, hi) = self.relaxed_problem(rho_p, rho_a);
        let r = match solver {
            ShieldSolver::Dense => {
                // Start from where the hard solve gave up: that active set is usually still
                // dual feasible once the slacks are there.
                let (start, k) = self.relaxed_start(hard_active);
                self.dense_relaxed
                    .solve_from(&x0, &self.relaxed, &lo, &hi, &start[..k])
            }
            ShieldSolver::Clarabel => clarabel_solve(&x0, &self.relaxed, &lo, &hi),
        };
        let u = [r.x[0], r.x[1], r.x[2], r.x[3]];
        let sp = (r.x[4] / rho_p.sqrt()).max(0.0);
        let sa = (r.x[5] / rho_a.sqrt()).max(0.0);
        (u, sp, sa, r.status)
    }

    /// A guess of the active set numbered as in [`QpResult::active_set`] of the hard QP (at most
    /// six), renumbered for the relaxed problem's six variables: the rows keep their numbers,
    /// the motor bounds move. Returns the guess and its length.
    pub fn relaxed_start(&self, hard_active: &[usize]) -> ([usize; 6], usize) {
        let m = self.rows.len();
        let start = std::array::from_fn(|i| match hard_active.get(i) {
            Some(&c) if c < m + INPUT_DIM => c,
            Some(&c) if c < m + 2 * INPUT_DIM => c - INPUT_DIM + 6,
            _ => usize::MAX,
        });
        (start, hard_active.len().min(6))
    }

    /// The relaxed solve's start when row [`ShieldQp::unreachable_row`] is set: that row with
    /// the motor limits at the corner of the box that comes nearest to meeting it (numbered as
    /// in [`QpResult::active_set`] of the hard QP). With slack penalties far above the input
    /// cost the relaxed optimum sits at that corner unless other rows bind too; the start is
    /// dual feasible unless the row's multiplier is small against the distance from the nominal
    /// input to the corner (then the solver starts cold).
    pub fn unreachable_start(&self) -> ([usize; 6], usize) {
        let mut start = [usize::MAX; 6];
        let Some(j) = self.unreachable_row else {
            return (start, 0);
        };
        let (a, m) = (self.rows.row(j), self.rows.len());
        start[0] = j;
        let mut k = 1;
        for (d, &ad) in a.iter().enumerate() {
            if ad != 0.0 {
                start[k] = if ad > 0.0 { m + INPUT_DIM + d } else { m + d };
                k += 1;
            }
        }
        (start, k)
    }

    /// Sets up the relaxed problem in `x = (u, √ρ_p s_p, √ρ_a s_a)`: returns `x0` and the bounds;
    /// the rows are [`ShieldQp::relaxed_rows`].
    pub fn relaxed_problem(&mut self, rho_p: f64, rho_a: f64) -> ([f64; 6], [f64; 6], [f64; 6]) {
        self.relaxed.clear();
        let (cp, ca) = (1.0 / rho_p.sqrt(), 1.0 / rho_a.sqrt());
        for j in 0..self.rows.len() {
            let r = self.rows.row(j);
            let (sp, sa) = if j < self.position_rows {
                (cp, 0.0)
            } else {
                (0.0, ca)
            };
            self.relaxed
                .push(&[r[0], r[1], r[2], r[3], sp, sa], self.rows.rhs(j));
        }
        let n = &self.nominal;
        let x0 = [n[0], n[1], n[2], n[3], 0.0, 0.0];
        let (l, h) = (&self.lower, &self.upper);
        let lo = [l[0], l[1], l[2], l[3], 0.0, 0.0];
        let hi = [h[0], h[1], h[2], h[3], f64::INFINITY, f64::INFINITY];
        (x0, lo, hi)
    }

    /// The rows of the last [`ShieldQp::relaxed_problem`].
    pub fn relaxed_rows(&self) -> &Rows<6> {
        &self.relaxed
    }
}

/// Solves `min ½‖x − x0‖²` s.t. `rows x ≥ rhs`, `lo ≤ x ≤ hi` with Clarabel (fresh solver,
/// presolve off, gap and feasibility tolerances 1e-10; infinite bounds are left out).
pub fn clarabel_solve<const N: usize>(
    x0: &[f64; N],
    rows: &Rows<N>,
    lo: &[f64; N],
    hi: &[f64; N],
) -> QpResult<N> {
    clarabel_solve_tol(x0, rows, lo, hi, 1e-10)
}

/// [`clarabel_solve`] with the given gap and feasibility tolerance.
pub fn clarabel_solve_tol<const N: usize>(
    x0: &[f64; N],
    rows: &Rows<N>,
    lo: &[f64; N],
    hi: &[f64; N],
    tol: f64,
) -> QpResult<N> {
    use clarabel::algebra::CscMatrix;
    use clarabel::solver::{
        DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
    };
    let mut a: Vec<[f64; N]> = (0..rows.len()).map(|j| rows.row(j)).collect();
    let mut b = rows.rhs_vec();
    for d in 0..N {
        let mut e = [0.0; N];
        if lo[d].is_finite() {
            e[d] = 1.0;
            a.push(e);
            b.push(lo[d]);
        }
        if hi[d].is_finite() {
            e[d] = -1.0;
            a.push(e);
            b.push(-hi[d]);
        }
    }
    let m = a.len();
    let p = CscMatrix::identity(N);
    let q: Vec<f64> = x0.iter().map(|v| -v).collect();
    // Clarabel: A x + s = b, s ≥ 0. Our rows a x ≥ b become (−a) x + s = −b. The pattern is
    // dense (explicit zeros kept).
    let mut colptr = Vec::with_capacity(N + 1);
    let mut rowval = Vec::with_capacity(N * m);
    let mut nzval = Vec::with_capacity(N * m);
    colptr.push(0);
    for c in 0..N {
        for (j, row) in a.iter().enumerate() {
            rowval.push(j);
            nzval.push(-row[c]);
        }
        colptr.push(rowval.len());
    }
    let amat = CscMatrix::new(m, N, colptr, rowval, nzval);
    let bvec: Vec<f64> = b.iter().map(|v| -v).collect();
    let cones = [SupportedConeT::NonnegativeConeT(m)];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .tol_gap_abs(tol)
        .tol_gap_rel(tol)
        .tol_feas(tol)
        .tol_ktratio(tol.max(1e-12))
        .build();
    let fail = QpResult {
        status: QpStatus::MaxIterations,
        x: *x0,
        iterations: 0,
        active: 0,
        active_set: [usize::MAX; N],
        multipliers: [0.0; N],
    };
    let Ok(settings) = settings else {
        return fail;
    };
    let Ok(mut solver) = DefaultSolver::new(&p, &q, &amat, &bvec, &cones, settings) else {
        return fail;
    };
    solver.solve();
    let sol = &solver.solution;
    let status = match sol.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => QpStatus::Solved,
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            QpStatus::Infeasible
        }
        _ => QpStatus::MaxIterations,
    };
    let mut x = *x0;
    if sol.x.len() == N && sol.x.iter().all(|v| v.is_finite()) {
        x.copy_from_slice(&sol.x);
    }
    QpResult {
        status,
        x,
        iterations: sol.iterations as usize,
        active: 0,
        active_set: [usize::MAX; N],
        multipliers: [0.0; N],
    }
}

/// Clips every motor into its limits.
#[inline]
fn clip_input(p: &QuadParams, u: &Input) -> Input {
    u.map(|v| {
        if v.is_finite() {
            v.clamp(p.motor_min, p.motor_max)
        } else {
            p.motor_min
        }
    })
}

/// Motor inputs that produce the collective `sum_u` (input units) and the body torques `tau`,
/// giving roll and pitch priority over the collective and the collective over yaw when the
/// motor limits bind. Always within the limits.
pub fn mix(p: &QuadParams, sum_u: f64, tau: &Vector3<f64>) -> Input {
    let lk = p.arm_length * p.k_thrust;
    let (lo, hi) = (p.motor_min, p.motor_max);
    let span = hi - lo;
    // u1 = S/4 − B/2 + C/4, u2 = S/4 + A/2 − C/4, u3 = S/4 + B/2 + C/4, u4 = S/4 − A/2 − C/4,
    // A = τx/(ℓkT), B = τy/(ℓkT), C = τz/km.
    let mut a = tau[0] / lk;
    let mut b = tau[1] / lk;
    let mut c = if p.k_moment > 0.0 {
        tau[2] / p.k_moment
    } else {
        0.0
    };
    // Roll/pitch differences fit the span first, then yaw takes what is left.
    let rp = a.abs().max(b.abs());
    if rp > span {
        a *= span / rp;
        b *= span / rp;
    }
    let rp_used = 0.5 * a.abs().max(b.abs());
    let c_room = (span - 2.0 * rp_used).max(0.0) * 2.0;
    c = c.clamp(-c_room, c_room);
    let d = [
        -0.5 * b + 0.25 * c,
        0.5 * a - 0.25 * c,
        0.5 * b + 0.25 * c,
        -0.5 * a - 0.25 * c,
    ];
    let dmin = d.iter().cloned().fold(f64::INFINITY, f64::min);
    let dmax = d.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let base_lo = lo - dmin;
    let base_hi = hi - dmax;
    let base = if base_lo <= base_hi {
        (0.25 * sum_u).clamp(base_lo, base_hi)
    } else {
        0.5 * (lo + hi)
    };
    clip_input(p, &[base + d[0], base + d[1], base + d[2], base + d[3]])
}

/// Gains of the discrete attitude loop: angular acceleration `α = kθ e − kω ω`, which places both
/// poles of the sampled double integrator (zero-order hold over `dt`) at `pole`.
fn attitude_gains(dt: f64, pole: f64) -> (f64, f64) {
    let q = 1.0 - pole;
    (q * q / (dt * dt), q * (1.5 + 0.5 * pole) / dt)
}

/// Motor inputs that track a desired world acceleration `acc_des` (m/s², gravity excluded, i.e.
/// `r̈ = acc_des` is asked), with the thrust axis kept within `tilt_limit` of the vertical and no
/// yaw rate. A geometric attitude loop tuned for the sampled rate `dt`; always within limits.
pub fn track_acceleration(
    p: &QuadParams,
    x: &State,
    acc_des: &Vector3<f64>,
    dt: f64,
    tilt_limit: f64,
) -> Input {
    let rot = model::rotation(x);
    let n = rot.column(2).into_owned();
    let w = model::rate_body(x);
    let mut f = acc_des + Vector3::new(0.0, 0.0, p.gravity);
    // Keep the requested thrust within the tilt cone (and pointing up).
    f[2] = f[2].max(0.1 * p.gravity);
    let horiz = (f[0] * f[0] + f[1] * f[1]).sqrt();
    let max_h = f[2] * tilt_limit.tan();
    if horiz > max_h {
        f[0] *= max_h / horiz;
        f[1] *= max_h / horiz;
    }
    let fnorm = f.norm();
    let n_des = f / fnorm;
    // Collective: the projection of the requested specific force on the current axis.
    let proj = f.dot(&n).max(0.0);
    let sum_u = p.mass * proj / p.k_thrust;
    // Attitude error as a rotation vector (world), then in the body frame.
    let cross = n.cross(&n_des);
    let sin = cross.norm();
    let cos = n.dot(&n_des);
    let angle = sin.atan2(cos);
    let err_world = if sin > 1e-12 {
        cross * (angle / sin)
    } else if cos < 0.0 {
        // Upside down: rotate about the body x axis.
        rot.column(0) * std::f64::consts::PI
    } else {
        Vector3::zeros()
    };
    let err_body = rot.transpose() * err_world;
    let (k_att, k_rate) = attitude_gains(dt, 0.5);
    let alpha = Vector3::new(
        k_att * err_body[0] - k_rate * w[0],
        k_att * err_body[1] - k_rate * w[1],
        -k_rate * w[2],
    );
    let j = Vector3::new(p.inertia[0], p.inertia[1], p.inertia[2]);
    let tau = j.component_mul(&alpha) + w.cross(&j.component_mul(&w));
    mix(p, sum_u, &tau)
}

/// PD tracking of the batch's reference through [`track_acceleration`] (tilt within 0.5 rad):
/// the nominal controller of the shield's tests and benchmarks. Writes the normalised actions
/// (N × 4) of every vehicle of `batch` into `out`; it reads the true states.
pub fn pd_tracking_actions(batch: &Batch, kp: f64, kd: f64, out: &mut [f32]) {
    let s = batch.settings();
    for (v, o) in batch.vehicles().iter().zip(out.chunks_mut(INPUT_DIM)) {
        let t = v.steps as f64 * s.dt;
        let (r, rv) = (s.reference.position(t), s.reference.velocity(t));
        let w = model::rotation(&v.state) * model::vel_body(&v.state);
        let a = Vector3::from_fn(|k, _| kp * (r[k] - v.state[k]) + kd * (rv[k] - w[k]));
        let u = track_acceleration(&v.params, &v.state, &a, s.dt, 0.5);
        for k in 0..INPUT_DIM {
            o[k] = v.params.input_to_action(u[k]) as f32;
        }
    }
}

/// The backup policy: level off and brake to a hover (`r̈ = −2 w`), climbing away from the ground
/// when below its margin. Within the motor limits.
pub fn backup_input(
    settings: &ShieldSettings,
    p: &QuadParams,
    world: &World<'_>,
    x: &State,
) -> Input {
    let rot = model::rotation(x);
    let w = rot * model::vel_body(x);
    let mut acc = -2.0 * w;
    if settings.ground {
        let h = x[2] - world.ground_height - settings.ground_margin;
        if h < 0.5 {
            acc[2] = acc[2].max(2.0 * (0.5 - h));
        }
    }
    let tilt = settings.tilt_max.unwrap_or(0.6).min(0.6);
    track_acceleration(p, x, &acc, world.dt, tilt)
}

#[inline]
fn dist(a: &Input, b: &Input) -> f64 {
    (0..INPUT_DIM)
        .map(|k| (a[k] - b[k]).powi(2))
        .sum::<f64>()
        .sqrt()
}
