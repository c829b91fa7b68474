//! The filter: one vehicle-step of the shield, from a nominal input to the input to apply.

use std::cell::RefCell;

use crate::disturbance::DisturbanceSettings;
use crate::error::{Error, Result};
use crate::model::{self, Forcing, Input, State, INPUT_DIM, STATE_DIM};
use crate::params::QuadParams;
use crate::qp::QpStatus;
use crate::schema::Settings;
use crate::settings::EnvSettings;
use crate::tracking::clip_input;

use super::flight::Flight;
use super::problem::{RowClass, ShieldQp, SLACKS};
use super::report::{ShieldReport, ShieldStatus};
use super::rows::RowBuilder;
use super::search::{self, SearchSettings};
use super::settings::{InfeasibleMode, ShieldSettings};
use super::verify::{Manoeuvre, Plan, Script, ShieldMemory, Verdict, Verifier};
use super::world::{MotorLag, Neighbour, World};

/// The derived push of the robust shield's rollouts, per unit of thrust-noise share of g: each
/// motor's thrust noise is a torque noise that knocks the attitude about, and the tilt it
/// leaves, about this many standard deviations of the collective's noise as an acceleration,
/// is what the model cannot predict (chosen by the sweep in `docs/disturbance.md`: 2.9 m/s² for
/// the realistic preset's 5 %).
pub const PUSH_PER_THRUST_NOISE: f64 = 6.0;

/// The shield: validated settings with their derived constants. Cheap to copy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shield {
    rows: RowBuilder,
    /// The backup manoeuvres: every input is verified with them when `verify` is on, and the
    /// fallback of an unsolvable QP flies one either way.
    backup: Verifier,
}

thread_local! {
    static QP: RefCell<ShieldQp> = RefCell::new(ShieldQp::new());
}

/// `f` with this thread's QP buffer (a fresh one on re-entrant use, not expected).
fn with_qp<R>(f: impl FnOnce(&mut ShieldQp) -> R) -> R {
    QP.with(|cell| match cell.try_borrow_mut() {
        Ok(mut qp) => f(&mut qp),
        Err(_) => f(&mut ShieldQp::new()),
    })
}

impl Shield {
    /// Validates the settings and prepares the shield.
    pub fn new(settings: ShieldSettings) -> Result<Self> {
        settings.validate()?;
        Ok(Shield {
            rows: RowBuilder::new(settings),
            backup: Verifier::new(&settings),
        })
    }

    /// Checks that the environment is inside the envelope the verification's assumption was
    /// measured over ([`Verifier::DT_ENVELOPE`]); without verification every control period is
    /// accepted.
    pub fn check_env(&self, env: &EnvSettings) -> Result<()> {
        let (lo, hi) = Verifier::DT_ENVELOPE;
        if self.settings().verify && !(lo..=hi).contains(&env.dt) {
            return Err(Error::invalid(
                "dt",
                format!(
                    "the verified shield's envelope is {lo} s <= dt <= {hi} s (where its backup \
                     manoeuvres' drift bound is measured), got {}; pass verify=False in the \
                     shield settings to use the unverified barrier QP alone",
                    env.dt
                ),
            ));
        }
        let least = Verifier::MIN_BODY_RATE_LIMIT;
        if self.settings().verify && env.max_body_rate < least {
            return Err(Error::invalid(
                "max_body_rate",
                format!(
                    "the verified shield's envelope needs max_body_rate >= {least} rad/s (its \
                     backup manoeuvres turn at up to 0.75 rad/s from rest), got {}; pass \
                     verify=False in the shield settings to use the unverified barrier QP alone",
                    env.max_body_rate
                ),
            ));
        }
        Ok(())
    }

    /// Checks that the shield can fly the (nominal) vehicle `p`: its backup manoeuvres need it
    /// to hover within the motor limits, `4 kT u_min < m g < 4 kT u_max`; the verified shield
    /// also needs it inside the envelope of [`Verifier::check_vehicle`]. (A vehicle whose true
    /// mass differs is what the robust shield copes with: it does not know the true mass.)
    pub fn check_vehicle(&self, p: &QuadParams) -> Result<()> {
        Self::check_hover(p)?;
        if self.settings().verify {
            Verifier::check_vehicle(p)?;
        }
        Ok(())
    }

    /// The vehicle can hover within its motor limits.
    fn check_hover(p: &QuadParams) -> Result<()> {
        let lo = 4.0 * p.k_thrust * p.motor_min;
        let hi = 4.0 * p.k_thrust * p.motor_max;
        let w = p.mass * p.gravity;
        let (name, what) = if lo >= w {
            ("motor_min", "descend")
        } else if hi <= w {
            ("motor_max", "climb")
        } else {
            return Ok(());
        };
        Err(Error::invalid(
            name,
            format!(
                "the shield needs the vehicle able to hover (4·kT·motor_min < m·g < \
                 4·kT·motor_max): one of weight {w:.4} N could not {what} with motors of \
                 {lo:.4} N to {hi:.4} N in all"
            ),
        ))
    }

    /// The smallest plain barrier value of the rows this shield has (spheres, and the ground,
    /// ceiling and walls where on) at state `x`: what [`ShieldReport::barrier_min`] reports,
    /// at any state (the batch reports it at the true state beside the observed one).
    pub fn barrier_min(&self, world: &World<'_>, x: &State) -> f64 {
        let s = self.settings();
        let e = world.env;
        let r = model::position(x);
        // The same expressions as the rows' (`RowBuilder::build`): bit for bit the same value.
        let mut b = world
            .spheres
            .iter()
            .map(|sp| {
                let rp = sp.radius + e.vehicle_radius;
                let (dx, dy, dz) = (
                    r[0] - sp.center[0],
                    r[1] - sp.center[1],
                    r[2] - sp.center[2],
                );
                dx * dx + dy * dy + dz * dz - rp * rp
            })
            .fold(f64::INFINITY, f64::min);
        if s.ground {
            b = b.min(r[2] - e.ground_height);
        }
        if s.ceiling {
            b = b.min(e.ceiling - r[2]);
        }
        if s.walls {
            let w = e.arena_half_width;
            b = b.min(w - r[0]).min(w + r[0]).min(w - r[1]).min(w + r[1]);
        }
        b
    }

    /// The robust shield's margin (m) under the declared disturbance `d`: `robust_margin`, or
    /// when None, three standard deviations of the position noise, plus the distance three of
    /// the velocity noise's carry a braking manoeuvre (`3 σ_v / k`), plus what an unmodelled
    /// acceleration `a` displaces it by while it brakes (`a / k²`), `a` the gusts through the
    /// drag and the thrust errors (`2 D_max σ_gust + (e_T + σ_T) g`), with `k` the brake rate.
    pub fn robust_margin(&self, d: &DisturbanceSettings) -> f64 {
        let s = self.settings();
        s.robust_margin.unwrap_or_else(|| {
            let k = s.backup_brake_rate;
            let drag = d.drag.iter().fold(0.0f64, |a, b| a.max(*b));
            let a = 2.0 * drag * d.gust_std + (d.thrust_error + d.thrust_noise) * 9.81;
            3.0 * d.noise_position + 3.0 * d.noise_velocity / k + a / (k * k)
        })
    }

    /// The push (m/s²) of the robust shield's rollouts under the declared disturbance `d`: the
    /// setting, or derived, `PUSH_PER_THRUST_NOISE` times the thrust noise's share of g; none
    /// when it lasts no time.
    pub fn robust_push(&self, d: &DisturbanceSettings) -> f64 {
        let s = self.settings();
        if s.robust_push_time <= 0.0 {
            return 0.0;
        }
        s.robust_push
            .unwrap_or(PUSH_PER_THRUST_NOISE * d.thrust_noise * 9.81)
    }

    /// The settings.
    pub fn settings(&self) -> &ShieldSettings {
        &self.rows.settings
    }

    /// The verification of the inputs, if on.
    pub fn verifier(&self) -> Option<&Verifier> {
        self.settings().verify.then_some(&self.backup)
    }

    /// The row builds (for the tests of the rows and the benches of their cost).
    #[cfg(any(test, feature = "testing"))]
    pub fn row_builder(&self) -> &RowBuilder {
        &self.rows
    }

    /// How vehicle `p` in state `x` (radius `radius`) enters its neighbours' pairwise rows (see
    /// [`World::neighbours`]).
    pub fn neighbour(&self, p: &QuadParams, x: &State, radius: f64) -> Neighbour {
        self.rows.neighbour(p, x, radius)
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
        memory: &mut ShieldMemory,
    ) -> (Input, ShieldReport) {
        with_qp(|qp| self.filter_with(p, world, x, u_nom, memory, qp))
    }

    /// [`Shield::filter`] of a vehicle among others on the nominal plant, the airspace-wide
    /// verification's pass of the shields (`docs/airspace_shield.md`): the QP's input is accepted only if a
    /// manoeuvre saves the state it leads to with a flight that meets none of the other
    /// vehicles' committed flights (`apart.meets`). On acceptance, `apart.flight` is that flight
    /// and `apart.fallback` what the vehicle flies instead should the next pass refuse the
    /// input ([`Shield::refuse`]); on refusal here, `apart.fallback` is None. Under a
    /// disturbance (the robust shield) it is [`Shield::filter`]: there is no airspace claim.
    #[allow(clippy::too_many_arguments)]
    pub fn filter_apart(
        &self,
        p: &QuadParams,
        world: &World<'_>,
        x: &State,
        u_nom: &Input,
        memory: &mut ShieldMemory,
        apart: &mut Apart<'_>,
    ) -> (Input, ShieldReport) {
        apart.fallback = None;
        if world.env.disturbance.is_active() {
            return self.filter(p, world, x, u_nom, memory);
        }
        let plain = Robustness::plain(p);
        with_qp(|qp| self.filter_plain(p, world, x, u_nom, memory, qp, plain, Some(apart)))
    }

    /// The committed flight of a vehicle on the nominal plant (the airspace-wide verification's
    /// first step, before [`Shield::filter_apart`]): the flight of the manoeuvre that saves `x`,
    /// known from the step before (`memory`) or searched for (and then remembered), recorded into
    /// `flight`; for a vehicle that stayed at rest, its position and the ball its committed
    /// flight came to rest in (`ShieldMemory::rest_ball`); where none saves `x`, the flight of
    /// the one that stays safe the longest, not at rest (`Flight::rest` None). Returns the model
    /// steps flown. Empty for a non-finite state.
    pub fn commit(
        &self,
        p: &QuadParams,
        world: &World<'_>,
        x: &State,
        memory: &mut ShieldMemory,
        flight: &mut Flight,
    ) -> usize {
        flight.clear();
        let v = &self.backup;
        if !model::is_finite(x) {
            return 0;
        }
        let (plan, mut steps) = match memory.saved_by {
            // At rest in the ball its committed flight came to rest in: it stays there, or
            // flies a flight inside that ball (a tighter commitment).
            Some(plan) if memory.rest_ball.is_some() => {
                let b = memory.rest_ball.expect("checked");
                let ball = ([b[0], b[1], b[2]], b[3]);
                let (saved, steps) = v.flight_of(plan, p, world, x, flight);
                if !(saved && flight.inside(&ball)) {
                    flight.resting([x[0], x[1], x[2]], ball);
                }
                return steps;
            }
            Some(plan) => (plan, 0),
            None => match v.saving_apart(p, world, x, None, flight, |_| None) {
                Verdict::Saved { by, steps } => {
                    memory.saved_by = Some(by);
                    return steps;
                }
                Verdict::Unsaved { best, steps } => (best, steps),
            },
        };
        let (saved, s) = v.flight_of(plan, p, world, x, flight);
        steps += s;
        if !saved {
            flight.rest = None;
        }
        steps
    }

    /// Refuses, after all, an input [`Shield::filter_apart`] accepted: the vehicle flies its
    /// fallback instead. Updates its report and memory; returns the input to apply.
    pub fn refuse(
        &self,
        p: &QuadParams,
        u_nom: &Input,
        fallback: &Fallback,
        memory: &mut ShieldMemory,
        report: &mut ShieldReport,
    ) -> Input {
        report.status = fallback.status;
        report.manoeuvre = fallback.manoeuvre;
        report.slacks = [0.0; SLACKS];
        report.correction = dist(&fallback.input, &clip_input(p, u_nom));
        report.intervened = report.correction > self.settings().intervention_tol;
        memory.saved_by = fallback.saved_by;
        fallback.input
    }

    /// Filters many states at once, outside any batch: `states` is N × 13 (row-major; quaternions
    /// are normalised), `actions` N × 4 normalised actions in [−1, 1] (clipped, see
    /// [`QuadParams::action_to_input`]). Writes the safe normalised actions into `safe` (N × 4),
    /// the corresponding motor inputs into `inputs` (N × 4) and one report per row. Rows are
    /// independent (parallel for large N, same result), each verified from scratch, without the
    /// escape search.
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
        shape("state", states.len(), STATE_DIM)?;
        shape("action", actions.len(), INPUT_DIM)?;
        shape("safe", safe.len(), INPUT_DIM)?;
        shape("inputs", inputs.len(), INPUT_DIM)?;
        p.validate()?;
        self.check_vehicle(p)?;
        world.validate()?;
        self.check_env(world.env)?;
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
        for (i, x) in states.chunks(STATE_DIM).enumerate() {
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
            let mut state = [0.0; STATE_DIM];
            state.copy_from_slice(x);
            model::normalize_quaternion(&mut state);
            let u_nom: Input = std::array::from_fn(|k| p.action_to_input(a[k]));
            // Each row is a state of its own: nothing is known of it beforehand, and no escape
            // is searched for (one is flown over steps this call does not see).
            let mut memory = ShieldMemory {
                searched: true,
                ..ShieldMemory::default()
            };
            let (u, rep) = self.filter(p, world, &state, &u_nom, &mut memory);
            for k in 0..INPUT_DIM {
                o[k] = p.input_to_action(u[k]).clamp(-1.0, 1.0);
                i[k] = u[k];
            }
            *r = rep;
        };
        const D: usize = STATE_DIM;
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

    /// [`Shield::filter`] with an explicit QP buffer: the plain filter when the plant is the
    /// model, else the robust one around it.
    pub(crate) fn filter_with(
        &self,
        p: &QuadParams,
        world: &World<'_>,
        x: &State,
        u_nom: &Input,
        memory: &mut ShieldMemory,
        qp: &mut ShieldQp,
    ) -> (Input, ShieldReport) {
        let dist = &world.env.disturbance;
        if !dist.is_active() {
            let plain = Robustness::plain(p);
            return self.filter_plain(p, world, x, u_nom, memory, qp, plain, None);
        }
        let s = self.settings();
        let finite = model::is_finite(x);
        // The estimates (`super::estimate`) from the error of the step before's prediction.
        let vehicle = s.estimate_vehicle;
        if s.estimate_gain > 0.0 && finite {
            if let Some(pred) = memory.predicted {
                let (g, max) = (s.estimate_gain, s.estimate_max);
                let dt = world.env.dt;
                memory.estimates.update(p, x, &pred, dt, g, max, vehicle);
            }
        }
        // The vehicle the shield believes in: the nominal one with the estimated mass and
        // inertia.
        let nominal = p;
        let believed = memory.estimates.believed(nominal, vehicle);
        let p = &believed;
        let model = Forcing {
            accel: memory.estimates.accel,
            angular: memory.estimates.angular,
            ..if s.model_plant {
                dist.declared()
            } else {
                Forcing::NONE
            }
        };
        // With a declared motor lag its model tracks the motors from the inputs it sent (they
        // start each episode at the nominal hover input, as the plant's do).
        let motors = (model.motor_time_constant > 0.0).then(|| {
            memory
                .motors
                .unwrap_or_else(|| clip_input(p, &[p.hover_input(); INPUT_DIM]))
        });
        let robust = World {
            model,
            margin: self.robust_margin(dist),
            motors,
            push: self.robust_push(dist),
            push_time: s.robust_push_time,
            push_speed: s.robust_push_speed,
            ..*world
        };
        // Under a delay the input chosen now reaches the motors after those in flight: filter
        // the state (and the motors) they lead to.
        let (mut x_eff, mut at) = (*x, robust);
        if s.delay_compensation && finite {
            for u in world.pending {
                let (y, m) = at.model_step(p, &x_eff, u);
                x_eff = y;
                at = at.at_motors(m);
            }
        }
        // The vehicles the verification must save: the ends of the mass interval, or the
        // believed vehicle.
        let learning = vehicle && s.estimate_gain > 0.0;
        let ends = (s.verify && s.mass_interval)
            .then(|| {
                memory
                    .estimates
                    .mass_interval(nominal, p, dist, world.env.dt, learning)
            })
            .flatten();
        let vehicles = ends.as_ref().map_or(std::slice::from_ref(p), |e| &e[..]);
        let checks = Robustness {
            reverify: s.reverify,
            vehicles,
            attitude: (
                s.robust_tilt_max.map_or(f64::NEG_INFINITY, f64::cos),
                s.robust_rate_max.unwrap_or(f64::INFINITY),
            ),
        };
        let (u, mut report) = self.filter_plain(p, &at, &x_eff, u_nom, memory, qp, checks, None);
        // What reaches the motors this step: the oldest input in flight, or this one.
        let arriving = world.pending.first().unwrap_or(&u);
        let (pred, m) = robust.model_step(p, x, arriving);
        memory.predicted = (s.estimate_gain > 0.0 && finite).then_some(pred);
        memory.motors = motors.map(|_| m);
        // The mean input over the step (the motors' lag included): what the next error says of
        // the mass and the inertia is relative to it.
        let mean = MotorLag::of(&robust).map_or(*arriving, |a| a.mean(arriving));
        memory.estimates.predicted(nominal, p, &mean);
        report.estimate = memory.estimates.accel;
        report.angular = memory.estimates.angular;
        report.mass = p.mass;
        report.margin = robust.margin;
        report.push = robust.push;
        (u, report)
    }

    /// The filter on the world as given (the plain shield, or the robust one's world).
    #[allow(clippy::too_many_arguments)]
    fn filter_plain(
        &self,
        p: &QuadParams,
        world: &World<'_>,
        x: &State,
        u_nom: &Input,
        memory: &mut ShieldMemory,
        qp: &mut ShieldQp,
        checks: Robustness<'_>,
        apart: Option<&mut Apart<'_>>,
    ) -> (Input, ShieldReport) {
        let s = self.settings();
        let u_nom = clip_input(p, u_nom);
        let mut report = ShieldReport::default();
        let u = if model::is_finite(x) {
            let u = clip_input(p, &self.solve_rows(p, world, x, &u_nom, qp, &mut report));
            if s.verify {
                verified(
                    &self.backup,
                    p,
                    world,
                    x,
                    u,
                    memory,
                    &mut report,
                    checks,
                    apart,
                    s.blend,
                    s.escape_search
                        && !world.env.disturbance.is_active()
                        && world.env.airspace_size == 1,
                )
            } else {
                u
            }
        } else {
            // Nothing meaningful to filter (the batch reports the divergence): hover thrust.
            report.status = ShieldStatus::SolverFailed;
            report.barrier_min = f64::NAN;
            memory.saved_by = None;
            clip_input(p, &[p.hover_input(); INPUT_DIM])
        };
        report.correction = dist(&u, &u_nom);
        report.intervened = report.correction > s.intervention_tol;
        if report.status == ShieldStatus::Corrected && !report.intervened {
            report.status = ShieldStatus::Clear;
        }
        (u, report)
    }

    /// The QP's answer for the nominal input (clipped already), with its status, slacks and
    /// smallest barrier in `report`.
    fn solve_rows(
        &self,
        p: &QuadParams,
        world: &World<'_>,
        x: &State,
        u_nom: &Input,
        qp: &mut ShieldQp,
        report: &mut ShieldReport,
    ) -> Input {
        let s = self.settings();
        self.rows.build(p, world, x, u_nom, qp);
        report.barrier_min = qp.barrier_min;
        // A row no input within the motor limits satisfies proves the hard QP infeasible: no
        // hard solve then (it could only fail), and the relaxed problem starts from that row
        // and the corner of the motor box nearest to meeting it.
        let hard = match qp.unreachable_row {
            Some(_) => None,
            None => Some(qp.solve(s.solver)),
        };
        // The declared fallback of a QP that cannot be solved: the escape manoeuvre (brake, and
        // move away from close constraints).
        let fallback = || {
            self.backup
                .input(Plan::start(Manoeuvre::Escape), p, world, x)
                .0
        };
        match hard {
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
                    let (u, slacks, st) =
                        qp.solve_relaxed(s.solver, &RowClass::penalties(s), start);
                    if st == QpStatus::Solved {
                        report.status = ShieldStatus::Relaxed;
                        report.slacks = slacks;
                        u
                    } else {
                        report.status = ShieldStatus::SolverFailed;
                        fallback()
                    }
                }
                InfeasibleMode::Backup => {
                    report.status = match hard {
                        Some(h) if h.status != QpStatus::Infeasible => ShieldStatus::SolverFailed,
                        _ => ShieldStatus::Backup,
                    };
                    fallback()
                }
            },
        }
    }
}

/// What the verification does about the model's errors (the robust shield's elements).
#[derive(Debug, Clone, Copy)]
struct Robustness<'a> {
    /// Check the remembered manoeuvre again at the observed state before it flies.
    reverify: bool,
    /// The vehicles an input must be saved on (each flying the manoeuvres as its own
    /// controller): the believed one, or the ends of the mass interval.
    vehicles: &'a [QuadParams],
    /// The attitude the QP's input may lead to: the least cosine of the tilt and the most body
    /// rate (rad/s) of the states it leads to (`robust_tilt_max`, `robust_rate_max`).
    attitude: (f64, f64),
}

impl<'a> Robustness<'a> {
    /// The plain shield's: none.
    fn plain(p: &'a QuadParams) -> Self {
        Robustness {
            reverify: false,
            vehicles: std::slice::from_ref(p),
            attitude: (f64::NEG_INFINITY, f64::INFINITY),
        }
    }

    /// Whether the states `next` an input leads to are within [`Robustness::attitude`].
    fn trusts(&self, next: &[State]) -> bool {
        let (cos, rate) = self.attitude;
        next.iter()
            .all(|y| model::rotation(y)[(2, 2)] >= cos && model::rate_body(y).norm() <= rate)
    }
}

/// The verification of the QP's input `u` at state `x` (see [`super::verify`]): `u` if the state
/// it leads to is saved by a backup manoeuvre, else the first input of the manoeuvre that saves
/// `x` (status `Backup`) — or, with `blends`, the first of the inputs 1/2, 1/4, … of the way from
/// it toward `u` whose successor is saved (status `Backup` too) — else, when none saves `x`, of
/// the one that stays safe the longest (status `Unavoidable`). Updates the vehicle's memory. The
/// robust shield's checks: an input that leads beyond the attitude it trusts its model in
/// (`robust_tilt_max`, `robust_rate_max`) is refused unverified; with `reverify` a remembered
/// manoeuvre is checked again at `x` before it flies; every state is to be saved on each of
/// `vehicles` (the ends of the mass interval while the estimate is young); where no manoeuvre
/// saves `x` under the world's push and margin, the first that saves it without the push flies,
/// then one that saves it from the constraints themselves (status `Backup`); when none does, the
/// one that stays safe the longest against the constraints themselves (status `Unavoidable`).
/// With `search` (the plain shield alone in its arena), where no manoeuvre saves `x`, an escape
/// is searched for first ([`super::search`]) and flown (status `Backup`), then the QP's input
/// where it is verified, else the escape's next.
#[allow(clippy::too_many_arguments)]
fn verified(
    v: &Verifier,
    p: &QuadParams,
    world: &World<'_>,
    x: &State,
    u: Input,
    memory: &mut ShieldMemory,
    report: &mut ShieldReport,
    checks: Robustness<'_>,
    mut apart: Option<&mut Apart<'_>>,
    blends: usize,
    search: bool,
) -> Input {
    let mut steps = 0;
    let mut checked_steps = 0;
    let vehicles = checks.vehicles;
    // (One or two vehicles: the believed one, or the ends of the mass interval.)
    let n = vehicles.len().clamp(1, 2);
    let mut saving = |w: &World<'_>, ys: &[State; 2], prefer: Option<Plan>| {
        let starts: [(&QuadParams, State); 2] =
            std::array::from_fn(|i| (&vehicles[i.min(n - 1)], ys[i]));
        let verdict = v.saving_all(&starts[..n], w, prefer);
        steps += verdict.steps();
        verdict
    };
    let here = [*x; 2];
    // Flying an escape the search found (below): the QP's input if its successor is saved, else
    // the escape's next input (the rest of a flight verified to end saved).
    if let Some(script) = memory.script.take() {
        let verdict = successor_verdict(v, p, world, x, &u, None, &checks, None);
        report.verify_steps = u32::try_from(verdict.steps()).unwrap_or(u32::MAX);
        if let Verdict::Saved { by, .. } = verdict {
            memory.saved_by = Some(by);
            memory.searched = false;
            report.manoeuvre = Some(by.manoeuvre);
            return u;
        }
        return fly_escape(script, memory, report);
    }
    // The manoeuvre that saves the current state: known from the step before, or looked for.
    let current = match memory.saved_by {
        Some(m) => Ok(m),
        None => saving(world, &here, None).plan(),
    };
    let verdict = successor_verdict(
        v,
        p,
        world,
        x,
        &u,
        current.ok(),
        &checks,
        apart.as_deref_mut(),
    );
    checked_steps += verdict.steps();
    let (applied, saved_by) = match verdict {
        Verdict::Saved { by, .. } => {
            if let Some(a) = apart {
                a.fallback = Some(plain_refusal(v, p, world, x, current));
            }
            (u, Some(by))
        }
        Verdict::Unsaved { .. } => {
            // The QP's answer is not applied: its slacks say nothing of what is.
            report.slacks = [0.0; SLACKS];
            let current = match current {
                Ok(plan) if checks.reverify => saving(world, &here, Some(plan)).plan(),
                c => c,
            };
            match current {
                Ok(_) => {
                    let f = plain_refusal(v, p, world, x, current);
                    report.status = f.status;
                    // The inputs between the backup's and the QP's, nearest the QP's first.
                    let mut blended = None;
                    let mut alpha = 1.0;
                    for _ in 0..blends {
                        alpha *= 0.5;
                        let b: Input =
                            std::array::from_fn(|k| f.input[k] + alpha * (u[k] - f.input[k]));
                        let verdict = successor_verdict(
                            v,
                            p,
                            world,
                            x,
                            &b,
                            current.ok(),
                            &checks,
                            apart.as_deref_mut(),
                        );
                        checked_steps += verdict.steps();
                        if let Verdict::Saved { by, .. } = verdict {
                            blended = Some((b, by));
                            break;
                        }
                    }
                    match blended {
                        Some((b, by)) => {
                            if let Some(a) = apart {
                                a.fallback = Some(f);
                            }
                            (b, Some(by))
                        }
                        None => (f.input, f.saved_by),
                    }
                }
                // Where no manoeuvre saves the state under the robust shield's push, or keeps
                // its margin, one that saves it from less flies: without the push, then from
                // the constraints themselves (the escape first: it moves away from them).
                Err(best) if world.margin > 0.0 || world.push > 0.0 => {
                    let unpushed = World {
                        push: 0.0,
                        ..*world
                    };
                    let bare = World {
                        margin: 0.0,
                        ..unpushed
                    };
                    let escape = Some(Plan::start(Manoeuvre::Escape));
                    let mut last = best;
                    let mut found = None;
                    let lesser = [
                        (world.push > 0.0).then_some(unpushed),
                        (world.margin > 0.0).then_some(bare),
                    ];
                    for w in lesser.into_iter().flatten() {
                        match saving(&w, &here, escape) {
                            Verdict::Saved { by, .. } => {
                                found = Some((by, w));
                                break;
                            }
                            Verdict::Unsaved { best, .. } => last = best,
                        }
                    }
                    match found {
                        Some((plan, w)) => {
                            report.status = ShieldStatus::Backup;
                            report.manoeuvre = Some(plan.manoeuvre);
                            (v.input(plan, p, &w, x).0, None)
                        }
                        None => {
                            report.status = ShieldStatus::Unavoidable;
                            report.manoeuvre = Some(last.manoeuvre);
                            (v.input(last, p, &bare, x).0, None)
                        }
                    }
                }
                Err(_) => {
                    // The last resort (nominal plant, one vehicle to an arena): an open-loop
                    // escape to a saved state, searched once per stretch of unsaved states.
                    let escape = (search && !memory.searched)
                        .then(|| {
                            SearchSettings::shield(world.env.dt).iter().find_map(|o| {
                                let e = search::avoid(p, v, world, x, o, &mut steps);
                                e.and_then(|e| e.script())
                            })
                        })
                        .flatten();
                    match escape {
                        Some(script) => (fly_escape(script, memory, report), memory.saved_by),
                        None => {
                            memory.searched |= search;
                            let f = plain_refusal(v, p, world, x, current);
                            report.status = f.status;
                            report.manoeuvre = f.manoeuvre;
                            (f.input, f.saved_by)
                        }
                    }
                }
            }
        }
    };
    memory.saved_by = saved_by;
    if saved_by.is_some() {
        memory.searched = false;
    }
    if let Some(plan) = saved_by {
        report.manoeuvre = Some(plan.manoeuvre);
    }
    report.verify_steps = u32::try_from(steps + checked_steps).unwrap_or(u32::MAX);
    applied
}

/// One step of an escape in flight (status `backup`): its next input; the vehicle's memory then
/// holds the rest of it, or once it is flown the manoeuvre that saves its end.
fn fly_escape(script: Script, memory: &mut ShieldMemory, report: &mut ShieldReport) -> Input {
    report.slacks = [0.0; SLACKS];
    report.status = ShieldStatus::Backup;
    let (input, rest) = script.next();
    memory.script = rest;
    memory.saved_by = rest.is_none().then_some(script.then);
    report.manoeuvre = memory.saved_by.map(|plan| plan.manoeuvre);
    input
}

/// Whether input `u` at `x` leads to a saved state (the verification's check of an input): on
/// the nominal plant among other vehicles (`apart`), saved by a flight that meets none of their
/// committed flights (recorded into `apart.flight`); else saved on each of the robust checks'
/// vehicles, an input leading beyond the attitude they trust refused unverified. `prefer`: the
/// manoeuvre tried first.
#[allow(clippy::too_many_arguments)]
fn successor_verdict(
    v: &Verifier,
    p: &QuadParams,
    world: &World<'_>,
    x: &State,
    u: &Input,
    prefer: Option<Plan>,
    checks: &Robustness<'_>,
    apart: Option<&mut Apart<'_>>,
) -> Verdict {
    let vehicles = checks.vehicles;
    // (One or two vehicles: the believed one, or the ends of the mass interval.)
    let n = vehicles.len().clamp(1, 2);
    // The states (and the motors of the shield's model) the input leads to.
    let mut next = [*x; 2];
    let mut motors = *u;
    for (y, q) in next.iter_mut().zip(vehicles) {
        (*y, motors) = world.model_step(q, x, u);
    }
    if let Some(a) = apart {
        // (The plain shield: one vehicle, no motor state.)
        v.saving_apart(p, world, &next[0], prefer, a.flight, &mut *a.meets)
    } else if checks.trusts(&next[..n]) {
        let starts: [(&QuadParams, State); 2] =
            std::array::from_fn(|i| (&vehicles[i.min(n - 1)], next[i]));
        v.saving_all(&starts[..n], &world.at_motors(motors), prefer)
    } else {
        Verdict::Unsaved {
            best: Plan::start(Manoeuvre::Brake),
            steps: 0,
        }
    }
}

/// What a vehicle flies when its input is refused (on the world as given, without the robust
/// shield's lesser worlds): one step of the manoeuvre that saves `x` (`current`), which lands
/// on its own verified flight (status `Backup`), or where none does, of the one that stays safe
/// the longest (`Unavoidable`).
fn plain_refusal(
    v: &Verifier,
    p: &QuadParams,
    world: &World<'_>,
    x: &State,
    current: std::result::Result<Plan, Plan>,
) -> Fallback {
    match current {
        Ok(plan) => {
            let (input, plan) = v.input(plan, p, world, x);
            Fallback {
                input,
                saved_by: Some(plan),
                status: ShieldStatus::Backup,
                manoeuvre: Some(plan.manoeuvre),
            }
        }
        Err(best) => Fallback {
            input: v.input(best, p, world, x).0,
            saved_by: None,
            status: ShieldStatus::Unavoidable,
            manoeuvre: Some(best.manoeuvre),
        },
    }
}

/// What [`Shield::filter_apart`] reads of the other vehicles and writes for the airspace's
/// pass that compares the accepted flights.
pub struct Apart<'a> {
    /// The first step (from the successor) at which a flight meets another vehicle's committed
    /// flight, if any.
    pub meets: &'a mut dyn FnMut(&Flight) -> Option<usize>,
    /// The accepted input's saving flight (written).
    pub flight: &'a mut Flight,
    /// What the vehicle flies should the accepted input be refused after all (written; None
    /// when the input was refused here).
    pub fallback: Option<Fallback>,
}

/// What a vehicle flies instead of an input refused after all (see [`Shield::refuse`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fallback {
    /// The input to apply.
    pub input: Input,
    /// The plan that saves the state it leads to (None: unavoidable).
    pub saved_by: Option<Plan>,
    /// `Backup` or `Unavoidable`.
    pub status: ShieldStatus,
    /// The manoeuvre flown.
    pub manoeuvre: Option<Manoeuvre>,
}

#[inline]
fn dist(a: &Input, b: &Input) -> f64 {
    (0..INPUT_DIM)
        .map(|k| (a[k] - b[k]).powi(2))
        .sum::<f64>()
        .sqrt()
}
