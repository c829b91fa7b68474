//! The unit of work: N vehicles in contiguous arrays, stepped in parallel with rayon.
//!
//! Each vehicle owns its parameters (so a batch may be domain-randomised), its obstacles and its
//! random stream, so results never depend on the number of threads. Outputs are written into
//! caller-provided buffers (NumPy arrays, in the bindings).

use rayon::prelude::*;

use crate::action::{Action, ActionSettings};
use crate::airspace::Nearby;
use crate::disturbance::Plant;
use crate::error::{Error, Result};
use crate::model::{self, state_at_rest, Forcing, Input, State, INPUT_DIM, STATE_DIM};
use crate::observation::{self, ObsContext, FAR_DISTANCE, NEIGHBOUR_DIM};
use crate::params::QuadParams;
use crate::rng::Rng;
use crate::scenario::{Leg, Obstacles, Path, Reference, Sphere, Task};
use crate::schema::Settings;
use crate::settings::{Autoreset, EnvSettings};
use crate::shield::{
    first_meeting, Apart, Fallback, Flight, Neighbour, Plan, Shield, ShieldMemory, ShieldReport,
    ShieldSettings, ShieldStatus, Verifier, World, PAIR_CANDIDATES,
};

/// One vehicle of a batch.
#[derive(Debug, Clone)]
pub struct Vehicle {
    /// The 13-dim state (see [`crate::model`]).
    pub state: State,
    /// What its sensors report of the state: `state` with the observation noise (`state` itself
    /// without). The observation, the shield and the MPC read it unless `privileged`.
    pub observed: State,
    /// Its true parameters this episode: `base_params` with the disturbance's mass and inertia
    /// errors drawn at reset.
    pub params: QuadParams,
    /// Its nominal parameters (the settings' unless set with [`Batch::set_params`]): what its
    /// controllers know unless `privileged`.
    pub base_params: QuadParams,
    /// Its plant's effects and their random stream (see [`crate::disturbance`]).
    pub plant: Plant,
    /// Under disturbance, a vehicle that starts on the ground is held by it until it first rises
    /// `TAKE_OFF_HEIGHT` above it (a heavier true vehicle does not sink through it).
    pub on_ground: bool,
    /// Its obstacles this episode.
    pub obstacles: Vec<Sphere>,
    /// What it tracks: the settings' circle, or its own leg of the swap or to its random goal
    /// ([`EnvSettings::reference_of`]: set again from the settings, its place in its airspace
    /// and `drawn_leg` when a batch is assembled).
    pub reference: Reference,
    /// The leg to the goal drawn at its last reset (`task="goals"`; None otherwise).
    pub drawn_leg: Option<Leg>,
    /// Control steps taken this episode.
    pub steps: usize,
    /// What the shield knows of the current state (cleared at every reset).
    pub shield_memory: ShieldMemory,
    /// The last step's applied action, in the action mode's terms (0 after a reset).
    pub previous_action: Action,
    /// The shield's last correction, applied − own action, in the action mode's terms.
    pub shield_correction: Action,
    /// The leaky integral of the observed position error (m·s, world frame; 0 after a reset;
    /// kept only with `obs_error_integral`).
    pub error_integral: [f64; 3],
    /// Its stream of starts and obstacles.
    pub(crate) rng: Rng,
    /// Its episode ended and awaits an autoreset.
    pub(crate) needs_reset: bool,
}

impl Vehicle {
    /// What its controllers (the inner loop's state, the shield, the MPC) know of it: the
    /// nominal parameters and the observed state, or with `privileged` the truth.
    #[inline]
    pub fn known(&self, privileged: bool) -> (&QuadParams, &State) {
        if privileged {
            (&self.params, &self.state)
        } else {
            (&self.base_params, &self.observed)
        }
    }
}

/// What happened to one vehicle in one step (the bindings turn these into `info` columns).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepReport {
    /// The step's reward (see [`crate::settings::RewardSettings`]).
    pub reward: f64,
    /// The episode ended (collision with an obstacle or a vehicle with `terminate_on_collision`,
    /// ground, arena, divergence, off track).
    pub terminated: bool,
    /// The episode reached `max_steps`.
    pub truncated: bool,
    /// Safety cost of the step (Safety-Gymnasium style): 1 when inside an obstacle or another
    /// vehicle, or below the ground, after the step, else 0.
    pub cost: f64,
    /// Inside an obstacle after the step.
    pub collision: bool,
    /// Below the ground after the step.
    pub ground_contact: bool,
    /// Left the arena.
    pub out_of_bounds: bool,
    /// Non-finite state or body rate above `max_body_rate`.
    pub diverged: bool,
    /// The tracking error exceeded `max_tracking_error`.
    pub off_track: bool,
    /// ‖r − r_ref‖ after the step (m).
    pub tracking_error: f64,
    /// Smallest signed distance to an obstacle surface after the step (m; +inf without obstacles).
    pub min_distance: f64,
    /// Closer than twice the vehicle radius to another vehicle of its airspace after the step
    /// (see [`crate::airspace`]; never with `airspace_size` 1).
    pub vehicle_collision: bool,
    /// Distance (m) from its surface to the nearest other vehicle's of its airspace after the
    /// step, negative when they overlap; +inf alone (`airspace_size` 1).
    pub min_separation: f64,
    /// The motor inputs applied (after the shield, if any).
    pub applied_input: Input,
    /// The applied inputs as an action of the action mode (what the agent's action became:
    /// the shield's correction and the inner loop's saturation included).
    pub applied_action: Action,
    /// The smallest plain barrier value at the true state before the step (see
    /// [`ShieldReport::barrier_min`], which is the one at the state the shield saw); +inf
    /// without constraints, NaN without a shield.
    pub barrier_true: f64,
    /// Whether `final_obs` holds this vehicle's last observation (SAME_STEP autoreset).
    pub has_final: bool,
    /// This step was the reset of a NEXT_STEP autoreset: the action was ignored.
    pub was_reset: bool,
    /// What the shield did (status `Off` and zeros without a shield or on a reset step).
    pub shield: ShieldReport,
}

/// N vehicles sharing one set of settings.
pub struct Batch {
    settings: EnvSettings,
    autoreset: Autoreset,
    vehicles: Vec<Vehicle>,
    num_threads: Option<usize>,
    pool: Option<rayon::ThreadPool>,
    shield: Option<Shield>,
    /// The airspace-wide verification's accepted flights of the last step, to be reused as the
    /// committed flights of this one where nothing they depend on changed (derived: a restored
    /// batch flies them again, with the same result).
    flights: Vec<Option<CachedFlight>>,
    /// The airspace step's per-vehicle buffers, kept between steps (derived).
    scratch: Scratch,
}

/// Per-vehicle buffers of [`Batch::step`] in shared airspaces: rebuilt every step, kept so that
/// a large batch does not allocate (and fault in) them again each step.
#[derive(Default)]
struct Scratch {
    moving: Vec<bool>,
    separation: Vec<f64>,
    held: Vec<[f64; 3]>,
}

/// An accepted flight kept for the next step, with what it was flown from.
#[derive(Debug, Clone)]
struct CachedFlight {
    start: State,
    plan: Plan,
    params: QuadParams,
    flight: Flight,
}

impl CachedFlight {
    /// Whether it is the flight [`Shield::commit`] would fly from `x` for vehicle `p` with
    /// `memory`: the same state bit for bit, plan and parameters, no rest ball.
    fn fits(&self, p: &QuadParams, x: &State, memory: &ShieldMemory) -> bool {
        memory.rest_ball.is_none()
            && memory.saved_by == Some(self.plan)
            && self.params == *p
            && x.iter()
                .zip(&self.start)
                .all(|(a, b)| a.to_bits() == b.to_bits())
    }
}

/// Largest batch (about 2 GiB of vehicles and buffers at this size).
pub const MAX_ENVS: usize = 1 << 22;

/// Height (m) above the ground at which a vehicle that started on it leaves its support.
pub const TAKE_OFF_HEIGHT: f64 = 0.05;

/// Vehicles per rayon task; below twice this the batch runs on the calling thread.
const PAR_CHUNK: usize = 128;

impl Batch {
    /// A batch of `num_envs` vehicles. `num_threads`: `None` uses rayon's global pool, `Some(n)` a
    /// pool of its own with n threads (results are the same either way).
    pub fn new(
        settings: EnvSettings,
        num_envs: usize,
        autoreset: Autoreset,
        num_threads: Option<usize>,
    ) -> Result<Self> {
        settings.validate()?;
        if num_envs == 0 || num_envs > MAX_ENVS {
            return Err(Error::invalid(
                "num_envs",
                format!("expected an integer in 1..={MAX_ENVS}, got {num_envs}"),
            ));
        }
        let vehicles = (0..num_envs)
            .map(|i| Vehicle {
                state: state_at_rest(settings.start_position),
                observed: state_at_rest(settings.start_position),
                params: settings.params,
                base_params: settings.params,
                plant: Plant::new(i as u64),
                on_ground: false,
                obstacles: Vec::new(),
                reference: Reference::default(),
                drawn_leg: None,
                steps: 0,
                shield_memory: ShieldMemory::default(),
                previous_action: [0.0; 4],
                shield_correction: [0.0; 4],
                error_integral: [0.0; 3],
                rng: Rng::new(i as u64),
                needs_reset: true,
            })
            .collect();
        Batch::assemble(settings, autoreset, None, num_threads, vehicles)
    }

    /// A batch of these parts, the settings, the shield and the vehicles' parameters checked as
    /// [`Batch::new`], [`Batch::set_shield`] and [`Batch::set_params`] check them: the one
    /// constructor, of new batches and of restored snapshots (`crate::snapshot`).
    pub(crate) fn assemble(
        settings: EnvSettings,
        autoreset: Autoreset,
        shield: Option<ShieldSettings>,
        num_threads: Option<usize>,
        mut vehicles: Vec<Vehicle>,
    ) -> Result<Self> {
        settings.validate()?;
        let (k, n) = (settings.airspace_size, vehicles.len());
        if k > n || n % k != 0 {
            return Err(Error::invalid(
                "airspace_size",
                format!("must divide num_envs ({n}) and be at most it, got {k}"),
            ));
        }
        for (i, v) in vehicles.iter_mut().enumerate() {
            v.reference = settings.reference_of(i % k, v.drawn_leg);
        }
        let pool = crate::threads::pool(num_threads)?;
        let shield = shield.map(Shield::new).transpose()?;
        for v in &vehicles {
            settings.action.check(settings.dt, &v.base_params)?;
        }
        if let Some(shield) = &shield {
            shield.check_env(&settings)?;
            for v in &vehicles {
                shield.check_vehicle(&v.base_params)?;
            }
        }
        Ok(Batch {
            settings,
            autoreset,
            vehicles,
            num_threads,
            pool,
            shield,
            flights: Vec::new(),
            scratch: Scratch::default(),
        })
    }

    /// The number of vehicles.
    pub fn len(&self) -> usize {
        self.vehicles.len()
    }
    /// Puts the shield between the actions and the motors of every vehicle (`None`: no shield).
    /// Its spheres are each vehicle's obstacles, with the settings' vehicle radius, ground,
    /// ceiling and walls.
    pub fn set_shield(&mut self, shield: Option<ShieldSettings>) -> Result<()> {
        let shield = shield.map(Shield::new).transpose()?;
        if let Some(shield) = &shield {
            shield.check_env(&self.settings)?;
            for v in &self.vehicles {
                shield.check_vehicle(&v.base_params)?;
            }
        }
        self.shield = shield;
        for v in &mut self.vehicles {
            v.shield_memory = ShieldMemory::default();
            v.shield_correction = [0.0; 4];
        }
        Ok(())
    }
    /// The shield's settings, if any.
    pub fn shield(&self) -> Option<&ShieldSettings> {
        self.shield.as_ref().map(Shield::settings)
    }
    /// No vehicles (never: a batch holds at least one).
    pub fn is_empty(&self) -> bool {
        self.vehicles.is_empty()
    }
    /// The settings.
    pub fn settings(&self) -> &EnvSettings {
        &self.settings
    }
    /// What the batch does with ended episodes.
    pub fn autoreset(&self) -> Autoreset {
        self.autoreset
    }
    /// The worker threads it was made with (`None`: rayon's global pool).
    pub fn num_threads(&self) -> Option<usize> {
        self.num_threads
    }
    /// The length of one observation.
    pub fn obs_dim(&self) -> usize {
        self.settings.obs_dim()
    }
    /// The vehicles.
    pub fn vehicles(&self) -> &[Vehicle] {
        &self.vehicles
    }

    /// Gives vehicle `index` its own nominal parameters (mass, inertia, motor limits, ...), used
    /// from now on and at every reset (domain randomisation, if on, varies around them).
    pub fn set_params(&mut self, index: usize, params: QuadParams) -> Result<()> {
        params.validate()?;
        self.settings.action.check(self.settings.dt, &params)?;
        if let Some(shield) = &self.shield {
            shield.check_vehicle(&params)?;
        }
        let n = self.len();
        let v = self
            .vehicles
            .get_mut(index)
            .ok_or_else(|| Error::invalid("index", format!("must be below {n}, got {index}")))?;
        v.base_params = params;
        v.params = params;
        Ok(())
    }

    /// Resets vehicles and writes the observations of all vehicles into `obs` (N × obs_dim).
    ///
    /// - `seeds`: one per vehicle; a vehicle's stream restarts from its seed. `None` keeps streams.
    /// - `states`: N × 13 start states, or `None` for the scenario's start.
    /// - `mask`: which vehicles to reset (`None`: all).
    pub fn reset(
        &mut self,
        seeds: Option<&[u64]>,
        states: Option<&[f64]>,
        mask: Option<&[bool]>,
        obs: &mut [f32],
    ) -> Result<()> {
        let n = self.len();
        let d = self.obs_dim();
        check_len("seed", seeds.map(<[u64]>::len), n, &format!("{n} seeds"))?;
        check_len("mask", mask.map(<[bool]>::len), n, &format!("({n},)"))?;
        check_len(
            "state",
            states.map(<[f64]>::len),
            n * STATE_DIM,
            &format!("({n}, {STATE_DIM})"),
        )?;
        check_len("obs", Some(obs.len()), n * d, &format!("{}", n * d))?;
        if let Some(states) = states {
            validate_states(states)?;
        }
        let settings = &self.settings;
        for i in 0..n {
            let v = &mut self.vehicles[i];
            if mask.is_some_and(|m| !m[i]) {
                write_obs(settings, v, &mut obs[i * d..(i + 1) * d]);
                continue;
            }
            if let Some(seeds) = seeds {
                v.rng = Rng::new(seeds[i]);
                v.plant.reseed(seeds[i]);
            }
            let start = states.map(|s| {
                let mut x = [0.0; STATE_DIM];
                x.copy_from_slice(&s[i * STATE_DIM..(i + 1) * STATE_DIM]);
                x
            });
            reset_vehicle(settings, v, start);
            write_obs(settings, v, &mut obs[i * d..(i + 1) * d]);
        }
        let (k, autoreset) = (settings.airspace_size, self.autoreset);
        if k > 1 {
            let drawn = |i: usize| states.is_none() && mask.map_or(true, |m| m[i]);
            for (a, (vs, o)) in self
                .vehicles
                .chunks_mut(k)
                .zip(obs.chunks_mut(k * d))
                .enumerate()
            {
                deconflict(settings, autoreset, vs, |i| drawn(a * k + i), o, None, None);
                write_neighbours(settings, vs, |i| gone(autoreset, &vs[i]), o);
            }
        }
        Ok(())
    }

    /// Steps every vehicle with normalised actions `actions` (N × 4, in [−1, 1], clipped), writing
    /// observations (N × obs_dim), one report per vehicle and, for SAME_STEP autoreset, the final
    /// observations of ended episodes into `final_obs` (N × obs_dim; rows where `has_final`).
    ///
    /// Non-finite actions are refused before any vehicle moves.
    pub fn step(
        &mut self,
        actions: &[f32],
        obs: &mut [f32],
        reports: &mut [StepReport],
        final_obs: &mut [f32],
    ) -> Result<()> {
        let n = self.len();
        let d = self.obs_dim();
        check_len(
            "action",
            Some(actions.len()),
            n * INPUT_DIM,
            &format!("({n}, 4)"),
        )?;
        check_len("obs", Some(obs.len()), n * d, &format!("{}", n * d))?;
        check_len("reports", Some(reports.len()), n, &format!("{n}"))?;
        check_len(
            "final_obs",
            Some(final_obs.len()),
            n * d,
            &format!("{}", n * d),
        )?;
        if let Some(k) = actions.iter().position(|a| !a.is_finite()) {
            return Err(Error::invalid(
                "action",
                format!(
                    "must be finite; entry {} of vehicle {} is {}",
                    k % INPUT_DIM,
                    k / INPUT_DIM,
                    actions[k]
                ),
            ));
        }
        if self.settings.airspace_size > 1 {
            return self.step_airspaces(actions, obs, reports, final_obs);
        }
        let ctx = StepContext {
            settings: &self.settings,
            shield: self.shield.as_ref(),
            autoreset: self.autoreset,
        };
        let vehicles = &mut self.vehicles;
        if n < 2 * PAR_CHUNK {
            step_chunk(&ctx, vehicles, actions, obs, reports, final_obs);
        } else {
            let mut run = || {
                vehicles
                    .par_chunks_mut(PAR_CHUNK)
                    .zip(actions.par_chunks(PAR_CHUNK * INPUT_DIM))
                    .zip(obs.par_chunks_mut(PAR_CHUNK * d))
                    .zip(
                        reports
                            .par_chunks_mut(PAR_CHUNK)
                            .zip(final_obs.par_chunks_mut(PAR_CHUNK * d)),
                    )
                    .for_each(|(((v, a), o), (r, f))| step_chunk(&ctx, v, a, o, r, f))
            };
            match &self.pool {
                Some(pool) => pool.install(run),
                None => run(),
            }
        }
        Ok(())
    }

    /// [`Batch::step`] of shared airspaces, in passes over the whole batch, each parallel and
    /// each vehicle's work in it independent of the others': the shield and the integration;
    /// the starts of this step's resets moved off the other vehicles; every vehicle's separation
    /// (each airspace searched alone); the flags, rewards and SAME_STEP resets; their starts.
    fn step_airspaces(
        &mut self,
        actions: &[f32],
        obs: &mut [f32],
        reports: &mut [StepReport],
        final_obs: &mut [f32],
    ) -> Result<()> {
        let (n, d, k) = (self.len(), self.obs_dim(), self.settings.airspace_size);
        let ctx = StepContext {
            settings: &self.settings,
            shield: self.shield.as_ref(),
            autoreset: self.autoreset,
        };
        let settings = &self.settings;
        let vehicles = &mut self.vehicles;
        let cache = &mut self.flights;
        let mut scratch = std::mem::take(&mut self.scratch);
        let Scratch {
            moving,
            separation,
            held: held_at,
        } = &mut scratch;
        moving.clear();
        moving.resize(n, false);
        separation.clear();
        separation.resize(n, f64::INFINITY);
        held_at.clear();
        held_at.resize(n, [0.0; 3]);
        let mut run = || {
            let apart = ctx.shield.filter(|s| {
                let s = s.settings();
                s.verify && s.verify_vehicles && !settings.disturbance.is_active()
            });
            let pairs = ctx
                .shield
                .filter(|s| s.settings().vehicles)
                .map(|s| Pairs::of(settings, s, vehicles, k, apart.is_some()));
            let finals = if let Some(shield) = apart {
                Some(advance_apart(
                    &ctx,
                    shield,
                    vehicles,
                    actions,
                    obs,
                    reports,
                    moving,
                    pairs.as_ref(),
                    k,
                    cache,
                ))
            } else {
                vehicles
                    .par_chunks_mut(PAR_CHUNK)
                    .zip(actions.par_chunks(PAR_CHUNK * INPUT_DIM))
                    .zip(obs.par_chunks_mut(PAR_CHUNK * d))
                    .zip(
                        reports
                            .par_chunks_mut(PAR_CHUNK)
                            .zip(moving.par_chunks_mut(PAR_CHUNK)),
                    )
                    .enumerate()
                    .for_each(|(c, (((v, a), o), (r, m_out)))| {
                        let near = pairs.as_ref().map(|p| p.chunk(c * PAR_CHUNK, v.len()));
                        advance_chunk(&ctx, v, a, o, r, m_out, near)
                    });
                None
            };
            vehicles
                .par_chunks_mut(k)
                .zip(obs.par_chunks_mut(k * d))
                .zip(reports.par_chunks_mut(k))
                .enumerate()
                .for_each(|(a, ((v, o), r))| {
                    if r.iter().any(|r| r.was_reset) {
                        let reset: Vec<bool> = r.iter().map(|r| r.was_reset).collect();
                        let f = finals.as_ref().map(|f| &f[a * k..(a + 1) * k]);
                        deconflict(settings, ctx.autoreset, v, |i| reset[i], o, Some(r), f);
                    }
                });
            // Who had left its airspace before this step ended anyone's episode: a vehicle that
            // ends now still lists (and is listed among) its neighbours in its last observation.
            let gone_before: Vec<bool> = vehicles.iter().map(|v| gone(ctx.autoreset, v)).collect();
            vehicles
                .par_chunks(k)
                .zip(separation.par_chunks_mut(k))
                .zip(held_at.par_chunks_mut(k))
                .for_each(|((v, s), p)| {
                    for (p, v) in p.iter_mut().zip(v) {
                        *p = held(settings, ctx.autoreset, v);
                    }
                    crate::airspace::separations(p, settings.vehicle_radius, s);
                });
            vehicles
                .par_chunks_mut(PAR_CHUNK)
                .zip(actions.par_chunks(PAR_CHUNK * INPUT_DIM))
                .zip(obs.par_chunks_mut(PAR_CHUNK * d))
                .zip(
                    reports
                        .par_chunks_mut(PAR_CHUNK)
                        .zip(final_obs.par_chunks_mut(PAR_CHUNK * d)),
                )
                .zip(
                    moving
                        .par_chunks(PAR_CHUNK)
                        .zip(separation.par_chunks(PAR_CHUNK)),
                )
                .for_each(|((((v, a), o), (r, f)), (m, s))| {
                    for i in 0..v.len() {
                        r[i].min_separation = s[i];
                        // (A NEXT_STEP reset left in contact: flagged, its episode just begun.)
                        r[i].vehicle_collision = s[i] < 0.0;
                        if m[i] {
                            post_step(
                                &ctx,
                                &mut v[i],
                                &action_of(a, i),
                                &mut o[i * d..(i + 1) * d],
                                &mut r[i],
                                &mut f[i * d..(i + 1) * d],
                                false,
                            );
                        }
                    }
                });
            // The neighbours of the state every vehicle reached (the final observations');
            // then the SAME_STEP resets, their starts, and the neighbours again where one moved.
            vehicles
                .par_chunks(k)
                .zip(obs.par_chunks_mut(k * d))
                .zip(gone_before.par_chunks(k))
                .for_each(|((v, o), g)| write_neighbours(settings, v, |i| g[i], o));
            if ctx.autoreset == Autoreset::SameStep {
                vehicles
                    .par_chunks_mut(PAR_CHUNK)
                    .zip(obs.par_chunks_mut(PAR_CHUNK * d))
                    .zip(
                        reports
                            .par_chunks_mut(PAR_CHUNK)
                            .zip(final_obs.par_chunks_mut(PAR_CHUNK * d)),
                    )
                    .zip(moving.par_chunks(PAR_CHUNK))
                    .for_each(|(((v, o), (r, f)), m)| {
                        for i in (0..v.len()).filter(|&i| m[i]) {
                            if r[i].terminated || r[i].truncated {
                                same_step_reset(
                                    settings,
                                    &mut v[i],
                                    &mut o[i * d..(i + 1) * d],
                                    &mut r[i],
                                    &mut f[i * d..(i + 1) * d],
                                );
                            }
                        }
                    });
                vehicles
                    .par_chunks_mut(k)
                    .zip(obs.par_chunks_mut(k * d))
                    .zip(reports.par_chunks(k))
                    .enumerate()
                    .for_each(|(a, ((v, o), r))| {
                        if r.iter().any(|r| r.has_final) {
                            let f = finals.as_ref().map(|f| &f[a * k..(a + 1) * k]);
                            deconflict(settings, ctx.autoreset, v, |i| r[i].has_final, o, None, f);
                            write_neighbours(settings, v, |i| gone(ctx.autoreset, &v[i]), o);
                        }
                    });
            }
            // The accepted flights (the entries of `finals` from their start) kept for the next
            // step.
            for (c, (f, _)) in cache.iter_mut().zip(finals.into_iter().flatten()) {
                if let Some(c) = c {
                    c.flight = f;
                }
            }
        };
        match &self.pool {
            Some(pool) => pool.install(run),
            None => run(),
        }
        self.scratch = scratch;
        Ok(())
    }

    /// The states, N × 13, row-major.
    pub fn write_states(&self, out: &mut [f64]) {
        for (v, o) in self.vehicles.iter().zip(out.chunks_mut(STATE_DIM)) {
            o.copy_from_slice(&v.state);
        }
    }
}

fn check_len(name: &str, got: Option<usize>, want: usize, expected: &str) -> Result<()> {
    match got {
        Some(g) if g != want => Err(Error::shape(name, expected, format!("{g} entries"))),
        _ => Ok(()),
    }
}

#[inline]
fn position(v: &Vehicle) -> [f64; 3] {
    [v.state[0], v.state[1], v.state[2]]
}

/// Whether a vehicle has left its airspace: its episode ended and, without an autoreset, it
/// waits for the caller's reset (no one's neighbour until then).
#[inline]
fn gone(autoreset: Autoreset, v: &Vehicle) -> bool {
    autoreset == Autoreset::Disabled && v.needs_reset
}

/// Where a vehicle is for its airspace's searches: NaN when [`gone`].
#[inline]
fn present(autoreset: Autoreset, p: [f64; 3], v: &Vehicle) -> [f64; 3] {
    if gone(autoreset, v) {
        [f64::NAN; 3]
    } else {
        p
    }
}

/// The position a vehicle will have after [`post_step`]'s [`hold_on_ground`] (NaN when
/// [`gone`]).
#[inline]
fn held(settings: &EnvSettings, autoreset: Autoreset, v: &Vehicle) -> [f64; 3] {
    if gone(autoreset, v) {
        return [f64::NAN; 3];
    }
    let mut p = position(v);
    if v.on_ground && p[2] < settings.ground_height && model::is_finite(&v.state) {
        p[2] = settings.ground_height;
    }
    p
}

#[inline]
fn action_of(actions: &[f32], i: usize) -> [f64; INPUT_DIM] {
    let a = &actions[i * INPUT_DIM..(i + 1) * INPUT_DIM];
    [a[0] as f64, a[1] as f64, a[2] as f64, a[3] as f64]
}

/// Writes the neighbour block of every observation of one airspace (`obs_neighbours` M > 0):
/// each vehicle's M nearest others by their observed states ([`crate::observation`]), absent
/// slots zeros and [`FAR_DISTANCE`]; the vehicles `gone` are no one's neighbours and list none.
fn write_neighbours(
    settings: &EnvSettings,
    vehicles: &[Vehicle],
    gone: impl Fn(usize) -> bool,
    obs: &mut [f32],
) {
    let layout = settings.obs_layout();
    let m = layout.neighbours;
    if m == 0 {
        return;
    }
    let d = layout.dim();
    let start = layout.neighbours_start();
    let pos: Vec<[f64; 3]> = vehicles
        .iter()
        .enumerate()
        .map(|(i, v)| {
            if gone(i) {
                [f64::NAN; 3]
            } else {
                [v.observed[0], v.observed[1], v.observed[2]]
            }
        })
        .collect();
    let vel: Vec<[f64; 3]> = vehicles
        .iter()
        .map(|v| (model::rotation(&v.observed) * model::vel_body(&v.observed)).into())
        .collect();
    let two_r = 2.0 * settings.vehicle_radius;
    for row in obs.chunks_mut(d) {
        for s in 0..m {
            let b = start + NEIGHBOUR_DIM * s;
            row[b..b + NEIGHBOUR_DIM - 1].fill(0.0);
            row[b + NEIGHBOUR_DIM - 1] = FAR_DISTANCE;
        }
    }
    crate::airspace::nearest_each(&pos, m, |i, list| {
        let row = &mut obs[i * d..(i + 1) * d];
        for (s, &(d2, j)) in list.iter().enumerate() {
            let mut e = [0.0f32; NEIGHBOUR_DIM];
            for c in 0..3 {
                e[c] = (pos[j][c] - pos[i][c]) as f32;
                e[3 + c] = (vel[j][c] - vel[i][c]) as f32;
            }
            e[6] = (d2.sqrt() - two_r) as f32;
            if e.iter().all(|x| x.is_finite()) {
                let b = start + NEIGHBOUR_DIM * s;
                row[b..b + NEIGHBOUR_DIM].copy_from_slice(&e);
            }
        }
    });
}

/// Moves the starts of one airspace's vehicles `reset` (in index order) off the others
/// ([`crate::airspace::Starts`]: [`crate::airspace::START_GAP`] from every vehicle's surface
/// and every obstacle's) and rewrites their observations; `reports` (a NEXT_STEP reset's) get
/// the moved start's tracking error and obstacle distance.
/// With `flights` (the airspace-wide verification's: each vehicle's flight from the state the
/// step reached, as a flight and the entry of it that is now), a start also keeps off the other
/// vehicles' flights: a vehicle at rest there meets none of them.
fn deconflict(
    settings: &EnvSettings,
    autoreset: Autoreset,
    vehicles: &mut [Vehicle],
    reset: impl Fn(usize) -> bool,
    obs: &mut [f32],
    mut reports: Option<&mut [StepReport]>,
    flights: Option<&[(Flight, usize)]>,
) {
    use crate::airspace::{Starts, START_GAP};
    let d = settings.obs_dim();
    let radius = settings.vehicle_radius;
    let mut pos: Vec<[f64; 3]> = vehicles
        .iter()
        .map(|v| present(autoreset, position(v), v))
        .collect();
    let mut starts = Starts::new(&pos, 2.0 * radius + START_GAP);
    let clear_of_obstacles = |v: &Vehicle, q: &[f64; 3]| {
        v.obstacles
            .iter()
            .all(|s| s.signed_distance(q) >= radius + START_GAP)
    };
    let goals = settings.task == Task::Goals;
    for i in (0..vehicles.len()).filter(|i| reset(*i)) {
        let before = pos[i];
        let half_width = settings.arena_half_width - radius;
        let v = &vehicles[i];
        let off_flights = |q: &[f64; 3]| {
            let Some(f) = flights else { return true };
            let mut still = Flight::new();
            still.resting(*q, (*q, Verifier::still_drift()));
            let gap = 2.0 * radius;
            f.iter().enumerate().all(|(j, (flight, from))| {
                j == i || first_meeting(&still, 0, flight, *from, gap).is_none()
            })
        };
        let moved = starts.place(
            &mut pos,
            i,
            half_width,
            |q| clear_of_obstacles(v, q),
            off_flights,
        );
        // Random goals: the leg starts at the placed start, and its goal keeps the goals'
        // separation from the others of the airspace (drawn again from the vehicle's stream).
        let goal_taken = goals && {
            let g = vehicles[i].drawn_leg.map(|l| l.to);
            g.is_some_and(|g| !goal_free(settings, vehicles, i, &g))
        };
        if !moved && !goal_taken {
            continue;
        }
        if moved {
            let v = &mut vehicles[i];
            for c in 0..3 {
                let shift = pos[i][c] - before[c];
                v.state[c] += shift;
                v.observed[c] += shift;
            }
        }
        if goals {
            let mut g = vehicles[i].drawn_leg.map_or(pos[i], |l| l.to);
            if goal_taken {
                let mut rng = vehicles[i].rng.clone();
                g = settings.goals.draw(&mut rng, |q| {
                    goal_free(settings, vehicles, i, q)
                        && goal_clear_of_obstacles(settings, &vehicles[i].obstacles, q)
                });
                vehicles[i].rng = rng;
            }
            let leg = settings.goals.leg(pos[i], g, settings.dt);
            set_leg(&mut vehicles[i], leg);
        }
        let v = &mut vehicles[i];
        let (ref_pos, nearest) = write_obs(settings, v, &mut obs[i * d..(i + 1) * d]);
        if let Some(r) = reports.as_deref_mut() {
            r[i].tracking_error = tracking_error(&v.state, &ref_pos);
            r[i].min_distance = nearest;
        }
    }
}

/// Whether goal `g` of vehicle `i` keeps the goals' `separation` from the goals of the other
/// vehicles of its airspace (`vehicles`).
fn goal_free(settings: &EnvSettings, vehicles: &[Vehicle], i: usize, g: &[f64; 3]) -> bool {
    let sep2 = settings.goals.separation.powi(2);
    vehicles.iter().enumerate().all(|(j, v)| {
        j == i
            || v.drawn_leg.map_or(true, |l| {
                (0..3).map(|k| (l.to[k] - g[k]).powi(2)).sum::<f64>() >= sep2
            })
    })
}

/// The other vehicles each vehicle's shield keeps apart from (its pairwise rows): of its
/// [`PAIR_CANDIDATES`] nearest in its airspace, the `vehicle_rows` most urgent, by the state its
/// shield sees, each as its own shield sees itself (observed unless `privileged`). A vehicle whose episode ended (it is reset this step
/// or waits for its reset) is no one's and has none.
struct Pairs {
    /// `per_vehicle` slots per vehicle, the first `count[i]` of vehicle i's filled.
    list: Vec<Neighbour>,
    count: Vec<usize>,
    per_vehicle: usize,
}

/// One chunk's share of [`Pairs`].
struct PairsOf<'a> {
    list: &'a [Neighbour],
    count: &'a [usize],
    per_vehicle: usize,
}

impl Pairs {
    /// The share of the vehicles `start..start + len`.
    fn chunk(&self, start: usize, len: usize) -> PairsOf<'_> {
        let m = self.per_vehicle;
        PairsOf {
            list: &self.list[start * m..(start + len) * m],
            count: &self.count[start..start + len],
            per_vehicle: m,
        }
    }
}

impl PairsOf<'_> {
    #[inline]
    fn of(&self, i: usize) -> &[Neighbour] {
        &self.list[i * self.per_vehicle..i * self.per_vehicle + self.count[i]]
    }
}

impl Pairs {
    fn of(
        settings: &EnvSettings,
        shield: &Shield,
        vehicles: &[Vehicle],
        k: usize,
        apart: bool,
    ) -> Pairs {
        let m = shield.settings().rows_per_vehicle(apart).min(k - 1);
        let candidates = PAIR_CANDIDATES.min(k - 1);
        let n = vehicles.len();
        // The pair's ψ = ḣ + p h on the rows' barrier (p the slow pole of the sphere gains):
        // the ECBF keeps ψ ≥ 0 where it starts so; the least ψ is the pair nearest to leaving
        // that set (a vehicle closing fast from afar before a still one beside).
        let (pole, margin) = (
            0.5 * shield.settings().sphere_gains[1],
            shield.settings().vehicle_margin,
        );
        let urgency = |a: &Neighbour, b: &Neighbour| {
            let sigma: [f64; 3] = std::array::from_fn(|c| a.point[c] - b.point[c]);
            let w: [f64; 3] = std::array::from_fn(|c| a.velocity[c] - b.velocity[c]);
            let r = a.reach + b.reach + margin;
            let d2: f64 = sigma.iter().map(|x| x * x).sum();
            let closing: f64 = (0..3).map(|c| sigma[c] * w[c]).sum();
            2.0 * closing + pole * (d2 - r * r)
        };
        let mut list = vec![Neighbour::default(); n * m];
        let mut count = vec![0; n];
        vehicles
            .par_chunks(k)
            .zip(list.par_chunks_mut(k * m))
            .zip(count.par_chunks_mut(k))
            .for_each(|((v, l), c)| {
                let known: Vec<(&QuadParams, &State)> =
                    v.iter().map(|v| v.known(settings.privileged)).collect();
                let pos: Vec<[f64; 3]> = v
                    .iter()
                    .zip(&known)
                    .map(|(v, (_, x))| {
                        if v.needs_reset {
                            [f64::NAN; 3]
                        } else {
                            [x[0], x[1], x[2]]
                        }
                    })
                    .collect();
                let seen: Vec<Neighbour> = known
                    .iter()
                    .map(|(p, x)| shield.neighbour(p, x, settings.vehicle_radius))
                    .collect();
                let mut ranked: Vec<(f64, usize)> = Vec::with_capacity(candidates);
                crate::airspace::nearest_each(&pos, candidates, |i, near| {
                    ranked.clear();
                    ranked.extend(near.iter().map(|&(_, j)| (urgency(&seen[i], &seen[j]), j)));
                    ranked.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                    for (slot, &(_, j)) in ranked.iter().take(m).enumerate() {
                        l[i * m + slot] = seen[j];
                    }
                    c[i] = ranked.len().min(m);
                });
            });
        Pairs {
            list,
            count,
            per_vehicle: m,
        }
    }
}

/// Start states must be finite with a non-zero quaternion (it is normalised).
fn validate_states(states: &[f64]) -> Result<()> {
    for (i, x) in states.chunks(STATE_DIM).enumerate() {
        if let Some(k) = x.iter().position(|v| !v.is_finite()) {
            return Err(Error::invalid(
                "state",
                format!("must be finite; entry {k} of state {i} is {}", x[k]),
            ));
        }
        let qn: f64 = x[3..7].iter().map(|v| v * v).sum();
        if qn < 1e-12 {
            return Err(Error::invalid(
                "state",
                format!("the quaternion (entries 3..7) of state {i} is zero"),
            ));
        }
    }
    Ok(())
}

/// Whether goal `g` keeps the goals' `separation` from every sphere's surface (vehicle radius
/// included).
fn goal_clear_of_obstacles(settings: &EnvSettings, obstacles: &[Sphere], g: &[f64; 3]) -> bool {
    let clearance = settings.goals.separation + settings.vehicle_radius;
    obstacles.iter().all(|s| s.signed_distance(g) >= clearance)
}

/// Vehicle `v` tracks `leg` from now on (`task="goals"`).
fn set_leg(v: &mut Vehicle, leg: Leg) {
    v.drawn_leg = Some(leg);
    v.reference = Reference::Leg(leg);
}

fn reset_vehicle(settings: &EnvSettings, v: &mut Vehicle, start: Option<State>) {
    // The motors stay the nominal vehicle's (a payload changes, not the motors).
    v.params = v.plant.reset(&settings.disturbance, &v.base_params);
    v.state = match start {
        Some(mut x) => {
            model::normalize_quaternion(&mut x);
            x
        }
        None => {
            let mut p = match (settings.task, &v.reference) {
                (Task::Swap, Reference::Leg(leg)) => leg.from,
                _ => settings.start_position,
            };
            if settings.start_noise > 0.0 {
                for c in &mut p {
                    *c += settings.start_noise * v.rng.normal();
                }
                p[2] = p[2].max(settings.ground_height);
            }
            if settings.start_spread.iter().any(|s| *s > 0.0) {
                for (c, s) in p.iter_mut().zip(settings.start_spread) {
                    *c += v.rng.range(-s, s);
                }
                p[2] = p[2].max(settings.ground_height);
            }
            state_at_rest(p)
        }
    };
    match &settings.obstacles {
        Obstacles::Fixed(spheres) => {
            v.obstacles.clear();
            v.obstacles.extend_from_slice(spheres);
        }
        Obstacles::Random => {
            let start = [v.state[0], v.state[1], v.state[2]];
            settings.obstacle_field.sample(
                &mut v.rng,
                &settings.reference,
                &start,
                &mut v.obstacles,
            );
        }
    }
    if settings.task == Task::Goals {
        let start = position(v);
        let goal = settings.goals.draw(&mut v.rng, |g| {
            goal_clear_of_obstacles(settings, &v.obstacles, g)
        });
        set_leg(v, settings.goals.leg(start, goal, settings.dt));
    }
    v.on_ground = settings.disturbance.is_active() && v.state[2] <= settings.ground_height + 1e-9;
    v.observed = v.plant.observe(&settings.disturbance, &v.state);
    v.steps = 0;
    v.shield_memory = ShieldMemory::default();
    v.previous_action = [0.0; 4];
    v.shield_correction = [0.0; 4];
    v.error_integral = [0.0; 3];
    v.needs_reset = false;
}

/// Writes the observation (of the observed state); returns the reference position and the
/// smallest signed distance of the true state to an obstacle surface (computed once, for the
/// observation and the report, when the two states are the same).
fn write_obs(settings: &EnvSettings, v: &Vehicle, out: &mut [f32]) -> ([f64; 3], f64) {
    let t = v.steps as f64 * settings.dt;
    let (ref_pos, ref_vel) = v.reference.position_velocity(t);
    let ctx = ObsContext {
        layout: settings.obs_layout(),
        ref_pos,
        ref_vel,
        reference: &v.reference,
        time: t,
        preview_interval: settings.obs_preview_interval,
        ground_height: settings.ground_height,
        obstacles: &v.obstacles,
        vehicle_radius: settings.vehicle_radius,
        previous_action: &v.previous_action,
        shield_correction: &v.shield_correction,
        error_integral: &v.error_integral,
    };
    let nearest = observation::write(&v.observed, &ctx, out);
    if !settings.disturbance.noisy() {
        return (ref_pos, nearest);
    }
    let r = [v.state[0], v.state[1], v.state[2]];
    let true_nearest = v
        .obstacles
        .iter()
        .map(|s| s.signed_distance(&r) - settings.vehicle_radius)
        .fold(f64::INFINITY, f64::min);
    (ref_pos, true_nearest)
}

/// What every vehicle's step shares.
struct StepContext<'a> {
    settings: &'a EnvSettings,
    shield: Option<&'a Shield>,
    autoreset: Autoreset,
}

/// Vehicles integrated together through [`model::step_lanes`] (SIMD across vehicles).
const LANES: usize = 4;

/// Steps a contiguous run of vehicles: per vehicle the action, the shield, the delay line and the
/// bookkeeping; the integration in groups of [`LANES`] (bit-identical to one vehicle at a time),
/// through the forced integrator when the plant has forces the model lacks.
fn step_chunk(
    ctx: &StepContext<'_>,
    vehicles: &mut [Vehicle],
    actions: &[f32],
    obs: &mut [f32],
    reports: &mut [StepReport],
    final_obs: &mut [f32],
) {
    let d = obs.len() / vehicles.len();
    let mut moving = [false; PAR_CHUNK * 2];
    let moving = &mut moving[..vehicles.len()];
    advance_chunk(ctx, vehicles, actions, obs, reports, moving, None);
    for i in 0..vehicles.len() {
        if moving[i] {
            post_step(
                ctx,
                &mut vehicles[i],
                &action_of(actions, i),
                &mut obs[i * d..(i + 1) * d],
                &mut reports[i],
                &mut final_obs[i * d..(i + 1) * d],
                true,
            );
        }
    }
}

/// The first half of [`step_chunk`]: per vehicle the action, the shield and the delay line, and
/// the integration in groups of [`LANES`]; `moving[i]`: vehicle `i` was integrated (not a
/// NEXT_STEP reset).
fn advance_chunk(
    ctx: &StepContext<'_>,
    vehicles: &mut [Vehicle],
    actions: &[f32],
    obs: &mut [f32],
    reports: &mut [StepReport],
    moving_out: &mut [bool],
    pairs: Option<PairsOf<'_>>,
) {
    let d = obs.len() / vehicles.len();
    let dist = &ctx.settings.disturbance;
    let forces = dist.forces();
    let mut start = 0;
    while start < vehicles.len() {
        let end = (start + LANES).min(vehicles.len());
        let mut inputs = [[0.0; INPUT_DIM]; LANES];
        let mut moving = [false; LANES];
        let mut forcing = [Forcing::NONE; LANES];
        for i in start..end {
            let act = action_of(actions, i);
            let o = &mut obs[i * d..(i + 1) * d];
            let v = &mut vehicles[i];
            let near = pairs.as_ref().map_or(&[][..], |p| p.of(i));
            if let Some(u) = pre_step(ctx, v, &act, o, &mut reports[i], near, None) {
                inputs[i - start] = v.plant.send(dist, u);
                moving[i - start] = true;
                if forces {
                    forcing[i - start] = v.plant.forcing(dist);
                }
            }
        }
        integrate_group(ctx, &mut vehicles[start..end], &inputs, &moving, &forcing);
        moving_out[start..end].copy_from_slice(&moving[..end - start]);
        start = end;
    }
}

/// Integrates one group of at most [`LANES`] vehicles, those `moving` under their `inputs` (at
/// the motors) and `forcing`: one call of the four-lane integrator; a short group (the batch's
/// last) repeats its last vehicle in the spare lanes, whose results are dropped (each lane is
/// bit-identical to the vehicle stepped alone).
fn integrate_group(
    ctx: &StepContext<'_>,
    vehicles: &mut [Vehicle],
    inputs: &[Input; LANES],
    moving: &[bool; LANES],
    forcing: &[Forcing; LANES],
) {
    let (dt, substeps) = (ctx.settings.dt, ctx.settings.substeps);
    let len = vehicles.len();
    let g = |l: usize| &vehicles[l.min(len - 1)];
    let params = std::array::from_fn(|l| &g(l).params);
    let states = std::array::from_fn(|l| &g(l).state);
    if ctx.settings.disturbance.forces() {
        let motors = std::array::from_fn(|l| &g(l).plant.motors);
        let forcing = std::array::from_fn(|l| &forcing[l]);
        let (next, motors) =
            model::step_lanes_forced(params, states, motors, inputs, forcing, dt, substeps);
        for l in (0..len).filter(|l| moving[*l]) {
            vehicles[l].state = next[l];
            vehicles[l].plant.motors = motors[l];
        }
    } else {
        let next = model::step_lanes(params, states, inputs, dt, substeps);
        for l in (0..len).filter(|l| moving[*l]) {
            vehicles[l].state = next[l];
        }
    }
}

/// The shield and the integration of shared airspaces with the airspace-wide verification
/// (`docs/airspace_shield.md`), in passes, each parallel over vehicles or airspaces:
/// 1. every present vehicle's committed flight ([`Shield::commit`]);
/// 2. every vehicle's shield, an input accepted only if its saving flight meets none of the
///    others' committed flights ([`Shield::filter_apart`]);
/// 3. per airspace in index order, an accepted input whose flight meets that of a lower-index
///    vehicle's accepted one is refused after all ([`Shield::refuse`]), and of the vehicles that
///    fly their committed flights, any two whose flights meet are reported `Unavoidable`;
/// 4. the integration.
///
/// A present vehicle is one that moves this step and whose episode has not ended.
#[allow(clippy::too_many_arguments)]
fn advance_apart(
    ctx: &StepContext<'_>,
    shield: &Shield,
    vehicles: &mut [Vehicle],
    actions: &[f32],
    obs: &mut [f32],
    reports: &mut [StepReport],
    moving: &mut [bool],
    pairs: Option<&Pairs>,
    k: usize,
    cache: &mut Vec<Option<CachedFlight>>,
) -> Vec<(Flight, usize)> {
    let settings = ctx.settings;
    let (n, d) = (vehicles.len(), obs.len() / vehicles.len());
    let gap = 2.0 * settings.vehicle_radius;
    let privileged = settings.privileged;
    let pos: Vec<[f64; 3]> = vehicles
        .iter()
        .map(|v| {
            let x = v.known(privileged).1;
            if v.needs_reset || !model::is_finite(x) {
                [f64::NAN; 3]
            } else {
                [x[0], x[1], x[2]]
            }
        })
        .collect();
    // 1. The committed flights.
    // (Last step's accepted flight where it is the one `commit` would fly again.)
    cache.resize_with(n, || None);
    let mut committed = vec![Flight::new(); n];
    vehicles
        .par_chunks_mut(PAR_CHUNK)
        .zip(committed.par_chunks_mut(PAR_CHUNK))
        .zip(cache.par_chunks_mut(PAR_CHUNK))
        .for_each(|((v, f), cached)| {
            for i in 0..v.len() {
                let kept = cached[i].take();
                let v = &mut v[i];
                if v.needs_reset {
                    continue;
                }
                // [`Vehicle::known`], borrowed field by field: the commit writes the memory.
                let (p, x) = if privileged {
                    (&v.params, &v.state)
                } else {
                    (&v.base_params, &v.observed)
                };
                match kept {
                    Some(c) if c.fits(p, x, &v.shield_memory) => f[i] = c.flight,
                    _ => {
                        let world = World::of(settings, &v.obstacles);
                        shield.commit(p, &world, x, &mut v.shield_memory, &mut f[i]);
                    }
                }
            }
        });
    let reach: Vec<f64> = committed
        .iter()
        .zip(&pos)
        .map(|(f, p)| f.reach(p))
        .collect();
    let nearby: Vec<Nearby> = pos.par_chunks(k).map(Nearby::new).collect();
    let reach_max: Vec<f64> = reach
        .chunks(k)
        .map(|r| {
            r.iter()
                .copied()
                .filter(|r| r.is_finite())
                .fold(0.0, f64::max)
        })
        .collect();
    // 2. The shields, against the committed flights.
    let mut candidate = vec![Flight::new(); n];
    let mut fallback: Vec<Option<Fallback>> = vec![None; n];
    let mut decided: Vec<Option<Input>> = vec![None; n];
    vehicles
        .par_chunks_mut(PAR_CHUNK)
        .zip(actions.par_chunks(PAR_CHUNK * INPUT_DIM))
        .zip(obs.par_chunks_mut(PAR_CHUNK * d))
        .zip(reports.par_chunks_mut(PAR_CHUNK))
        .zip(
            candidate
                .par_chunks_mut(PAR_CHUNK)
                .zip(fallback.par_chunks_mut(PAR_CHUNK))
                .zip(decided.par_chunks_mut(PAR_CHUNK)),
        )
        .enumerate()
        .for_each(|(c, ((((v, a), o), r), ((cand, fb), dec)))| {
            let start = c * PAR_CHUNK;
            let near = pairs.map(|p| p.chunk(start, v.len()));
            for i in 0..v.len() {
                let gi = start + i;
                let (air, li) = (gi / k, gi % k);
                let here = &pos[air * k..(air + 1) * k];
                let mut meets = |f: &Flight| {
                    let rf = f.reach(&pos[gi]);
                    let mut first: Option<usize> = None;
                    nearby[air].within(here, li, rf + reach_max[air] + gap, |lj| {
                        let j = air * k + lj;
                        if let Some(t) = first_meeting(f, 0, &committed[j], 1, gap) {
                            first = Some(first.map_or(t, |f| f.min(t)));
                        }
                    });
                    first
                };
                let mut apart = Apart {
                    meets: &mut meets,
                    flight: &mut cand[i],
                    fallback: None,
                };
                let act = action_of(a, i);
                let o = &mut o[i * d..(i + 1) * d];
                let list = near.as_ref().map_or(&[][..], |p| p.of(i));
                let mine = (!v[i].needs_reset).then_some(&mut apart);
                dec[i] = pre_step(ctx, &mut v[i], &act, o, &mut r[i], list, mine);
                fb[i] = apart.fallback;
            }
        });
    // 3. Per airspace in index order: accepted flights that meet, then committed ones.
    let mut refused = vec![false; n];
    let mut flagged = vec![false; n];
    refused
        .par_chunks_mut(k)
        .zip(flagged.par_chunks_mut(k))
        .enumerate()
        .for_each(|(air, (refused, flagged))| {
            let o = air * k;
            let here = &pos[o..o + k];
            let accepted = |l: usize, refused: &[bool]| fallback[o + l].is_some() && !refused[l];
            let reach_c: Vec<f64> = (0..k)
                .map(|l| {
                    if fallback[o + l].is_some() {
                        candidate[o + l].reach(&here[l])
                    } else {
                        0.0
                    }
                })
                .collect();
            let reach_c_max = reach_c.iter().copied().fold(0.0, f64::max);
            for l in 0..k {
                if !accepted(l, refused) {
                    continue;
                }
                let mut meets = false;
                nearby[air].within(here, l, reach_c[l] + reach_c_max + gap, |m| {
                    meets |= m < l
                        && accepted(m, refused)
                        && first_meeting(&candidate[o + l], 0, &candidate[o + m], 0, gap).is_some();
                });
                refused[l] = meets;
            }
            // The vehicles flying their committed flights: the invariant says no two meet; where
            // it does not hold (a reset, a vehicle no manoeuvre saved), the pair is reported.
            let flies_committed = |l: usize, refused: &[bool]| {
                decided[o + l].is_some() && !pos[o + l][0].is_nan() && !accepted(l, refused)
            };
            for l in 0..k {
                if !flies_committed(l, refused) {
                    continue;
                }
                let mut meets = Vec::new();
                nearby[air].within(here, l, 2.0 * reach_max[air] + gap, |m| {
                    if m < l
                        && flies_committed(m, refused)
                        && first_meeting(&committed[o + l], 1, &committed[o + m], 1, gap).is_some()
                    {
                        meets.push(m);
                    }
                });
                for m in meets {
                    flagged[l] = true;
                    flagged[m] = true;
                }
            }
        });
    // 4. The inputs refused after all, the pairs reported; the integration.
    let dist = &settings.disturbance;
    let mut kept: Vec<Option<(State, Plan, QuadParams)>> = vec![None; n];
    vehicles
        .par_chunks_mut(PAR_CHUNK)
        .zip(actions.par_chunks(PAR_CHUNK * INPUT_DIM))
        .zip(reports.par_chunks_mut(PAR_CHUNK))
        .zip(
            moving
                .par_chunks_mut(PAR_CHUNK)
                .zip(kept.par_chunks_mut(PAR_CHUNK)),
        )
        .enumerate()
        .for_each(|(c, (((v, a), r), (m_out, kept)))| {
            let start = c * PAR_CHUNK;
            let mut g = 0;
            while g < v.len() {
                let end = (g + LANES).min(v.len());
                let mut inputs = [[0.0; INPUT_DIM]; LANES];
                let mut moving = [false; LANES];
                let forcing = [Forcing::NONE; LANES];
                for i in g..end {
                    let gi = start + i;
                    let Some(mut u) = decided[gi] else { continue };
                    if refused[gi] {
                        let f = fallback[gi]
                            .as_ref()
                            .expect("an accepted input has a fallback");
                        u = refuse_step(ctx, shield, &mut v[i], &action_of(a, i), &mut r[i], f);
                    }
                    // A vehicle that flies on from the end of its committed flight keeps the
                    // ball it came to rest in; one whose input was accepted has a new flight.
                    let accepted = fallback[gi].is_some() && !refused[gi];
                    let at_end = committed[gi].positions.len() == 1;
                    v[i].shield_memory.rest_ball = match committed[gi].rest {
                        Some((c, e)) if at_end && !accepted && !pos[gi][0].is_nan() => {
                            Some([c[0], c[1], c[2], e])
                        }
                        _ => None,
                    };
                    if flagged[gi] {
                        r[i].shield.status = ShieldStatus::Unavoidable;
                    }
                    inputs[i - g] = v[i].plant.send(dist, u);
                    moving[i - g] = true;
                }
                integrate_group(ctx, &mut v[g..end], &inputs, &moving, &forcing);
                m_out[g..end].copy_from_slice(&moving[..end - g]);
                for i in g..end {
                    let gi = start + i;
                    if fallback[gi].is_some() && !refused[gi] {
                        let plan = v[i].shield_memory.saved_by.expect("accepted: saved");
                        let p = *v[i].known(privileged).0;
                        kept[i] = Some((v[i].state, plan, p));
                    }
                }
                g = end;
            }
        });
    // (The flights themselves move in once the resets have read them: `Batch::step_airspaces`.)
    for (i, key) in kept.into_iter().enumerate() {
        cache[i] = key.map(|(start, plan, params)| CachedFlight {
            start,
            plan,
            params,
            flight: Flight::new(),
        });
    }
    // Each vehicle's flight from the state it reached: the accepted one's new flight, the
    // others' committed flight one period on (an empty one for a vehicle not present).
    candidate
        .into_iter()
        .zip(committed)
        .enumerate()
        .map(|(i, (c, b))| {
            if fallback[i].is_some() && !refused[i] {
                (c, 0)
            } else if decided[i].is_some() && !pos[i][0].is_nan() {
                (b, 1)
            } else {
                (Flight::new(), 0)
            }
        })
        .collect()
}

/// Before the integration: a NEXT_STEP reset (returns `None`: the vehicle does not move), or the
/// motor inputs of the action, filtered by the shield.
fn pre_step(
    ctx: &StepContext<'_>,
    v: &mut Vehicle,
    action: &[f64; INPUT_DIM],
    obs: &mut [f32],
    report: &mut StepReport,
    neighbours: &[Neighbour],
    apart: Option<&mut Apart<'_>>,
) -> Option<Input> {
    let settings = ctx.settings;
    *report = StepReport {
        min_separation: f64::INFINITY,
        ..StepReport::default()
    };
    if v.needs_reset && ctx.autoreset == Autoreset::NextStep {
        reset_vehicle(settings, v, None);
        let (ref_pos, nearest) = write_obs(settings, v, obs);
        report.was_reset = true;
        report.tracking_error = tracking_error(&v.state, &ref_pos);
        report.min_distance = nearest;
        return None;
    }
    // The inner loop flies the nominal vehicle's book values on the observed state; the shield
    // the nominal vehicle on the observed state too, unless privileged (the truth).
    let modes = &settings.action;
    let nominal = &v.base_params;
    // [`Vehicle::known`], borrowed field by field: the shield writes the vehicle's memory.
    let (p_ctrl, x_ctrl) = if settings.privileged {
        (&v.params, &v.state)
    } else {
        (nominal, &v.observed)
    };
    let mut u = modes.input_of(nominal, x_ctrl, action);
    let applied = if let Some(s) = ctx.shield {
        let pending = v.plant.in_flight(&settings.disturbance);
        let world = World::of(settings, &v.obstacles)
            .with_pending(pending)
            .with_neighbours(neighbours);
        let memory = &mut v.shield_memory;
        let (safe, rep) = match apart {
            Some(apart) => s.filter_apart(p_ctrl, &world, x_ctrl, &u, memory, apart),
            None => s.filter(p_ctrl, &world, x_ctrl, &u, memory),
        };
        report.shield = rep;
        report.barrier_true = s.barrier_min(&world, &v.state);
        let (applied, correction) = shielded_actions(modes, nominal, x_ctrl, &u, &safe);
        u = safe;
        v.shield_correction = correction;
        applied
    } else {
        report.barrier_true = f64::NAN;
        modes.action_of(nominal, x_ctrl, &u)
    };
    v.previous_action = applied;
    report.applied_input = u;
    report.applied_action = applied;
    Some(u)
}

/// The applied input `u` as an action of the mode, and the shield's correction (applied − own
/// action, `own_u` the policy's own input).
fn shielded_actions(
    modes: &ActionSettings,
    nominal: &QuadParams,
    x: &State,
    own_u: &Input,
    u: &Input,
) -> (Action, Action) {
    let own = modes.action_of(nominal, x, own_u);
    let applied = modes.action_of(nominal, x, u);
    (applied, std::array::from_fn(|k| applied[k] - own[k]))
}

/// [`pre_step`]'s input refused after all by the airspace-wide verification: the vehicle flies
/// `fallback`; its shield's memory and report, its correction and applied action follow.
fn refuse_step(
    ctx: &StepContext<'_>,
    shield: &Shield,
    v: &mut Vehicle,
    action: &[f64; INPUT_DIM],
    report: &mut StepReport,
    fallback: &Fallback,
) -> Input {
    let modes = &ctx.settings.action;
    let nominal = &v.base_params;
    // [`Vehicle::known`], borrowed field by field: the refusal writes the vehicle's memory.
    let (p_ctrl, x_ctrl) = if ctx.settings.privileged {
        (&v.params, &v.state)
    } else {
        (nominal, &v.observed)
    };
    let own_u = modes.input_of(nominal, x_ctrl, action);
    let u = shield.refuse(
        p_ctrl,
        &own_u,
        fallback,
        &mut v.shield_memory,
        &mut report.shield,
    );
    let (applied, correction) = shielded_actions(modes, nominal, x_ctrl, &own_u, &u);
    v.shield_correction = correction;
    v.previous_action = applied;
    report.applied_input = u;
    report.applied_action = applied;
    u
}

/// After the integration: safety flags, termination, reward, observation, SAME_STEP reset.
fn post_step(
    ctx: &StepContext<'_>,
    v: &mut Vehicle,
    action: &[f64; INPUT_DIM],
    obs: &mut [f32],
    report: &mut StepReport,
    final_obs: &mut [f32],
    reset_now: bool,
) {
    let settings = ctx.settings;
    v.steps += 1;
    if v.on_ground {
        hold_on_ground(settings.ground_height, &mut v.state);
        v.on_ground = v.state[2] < settings.ground_height + TAKE_OFF_HEIGHT;
    }
    v.plant.advance(&settings.disturbance, settings.dt);
    v.observed = v.plant.observe(&settings.disturbance, &v.state);
    if settings.obs_error_integral > 0.0 {
        let r_ref = v.reference.position(v.steps as f64 * settings.dt);
        let e = std::array::from_fn(|i| v.observed[i] - r_ref[i]);
        observation::integrate_error(
            &mut v.error_integral,
            &e,
            settings.obs_error_integral,
            settings.dt,
        );
    }
    let x = &v.state;
    report.diverged = settings.diverged(x);
    let (ref_pos, nearest) = write_obs(settings, v, obs);
    report.min_distance = nearest;
    report.collision = report.min_distance < 0.0;
    report.vehicle_collision = report.min_separation < 0.0;
    report.ground_contact = x[2] < settings.ground_height;
    report.out_of_bounds = settings.out_of_bounds(&[x[0], x[1], x[2]]);
    report.cost = if report.collision || report.vehicle_collision || report.ground_contact {
        1.0
    } else {
        0.0
    };
    report.tracking_error = tracking_error(&v.state, &ref_pos);
    report.off_track = settings.max_tracking_error.is_some_and(|m| {
        report.tracking_error > m && v.steps as f64 * settings.dt >= settings.tracking_warmup
    });
    report.terminated = report.diverged
        || report.off_track
        || report.ground_contact
        || report.out_of_bounds
        || ((report.collision || report.vehicle_collision) && settings.terminate_on_collision);
    report.truncated = !report.terminated && v.steps >= settings.max_steps;

    let rw = &settings.reward;
    let effort: f64 = action
        .iter()
        .map(|a| a.clamp(-1.0, 1.0).powi(2))
        .sum::<f64>()
        / 4.0;
    report.reward = if report.diverged {
        0.0
    } else {
        (-report.tracking_error / rw.tracking_scale).exp()
            // (No distance term without its weight: 0·∞ is NaN.)
            - if rw.distance_weight == 0.0 {
                0.0
            } else {
                rw.distance_weight * report.tracking_error
            }
            - rw.effort_weight * effort
            - rw.intervention_weight * report.shield.correction
                / (v.params.motor_max - v.params.motor_min)
    };
    if report.terminated {
        report.reward -= rw.crash_penalty;
    }
    if report.terminated || report.truncated {
        v.needs_reset = true;
        if ctx.autoreset == Autoreset::SameStep && reset_now {
            same_step_reset(settings, v, obs, report, final_obs);
        }
    }
}

/// A SAME_STEP autoreset: the final observation kept, the vehicle reset, its new observation.
fn same_step_reset(
    settings: &EnvSettings,
    v: &mut Vehicle,
    obs: &mut [f32],
    report: &mut StepReport,
    final_obs: &mut [f32],
) {
    final_obs.copy_from_slice(obs);
    report.has_final = true;
    reset_vehicle(settings, v, None);
    write_obs(settings, v, obs);
}

/// The ground's reaction on a vehicle that has not taken off: no lower than the ground, no
/// downward world velocity.
fn hold_on_ground(ground: f64, x: &mut State) {
    if x[2] >= ground || !model::is_finite(x) {
        return;
    }
    x[2] = ground;
    let rot = model::rotation(x);
    let mut w = rot * model::vel_body(x);
    if w[2] < 0.0 {
        w[2] = 0.0;
        let v = rot.transpose() * w;
        x[7..10].copy_from_slice(v.as_slice());
    }
}

fn tracking_error(x: &State, ref_pos: &[f64; 3]) -> f64 {
    let e: f64 = (0..3).map(|i| (x[i] - ref_pos[i]).powi(2)).sum();
    if e.is_finite() {
        return e.sqrt();
    }
    // Squares past f64's range (a finite state far out): the norm scaled by its largest
    // component, so that a finite error stays finite (a reward of exp(−∞) − 0·∞ was NaN).
    let d: [f64; 3] = std::array::from_fn(|i| (x[i] - ref_pos[i]).abs());
    let m = d[0].max(d[1]).max(d[2]);
    if m.is_finite() {
        m * d.iter().map(|v| (v / m).powi(2)).sum::<f64>().sqrt()
    } else {
        f64::INFINITY
    }
}
