//! What the engine's tests and benchmarks share (the `testing` feature; not part of the API):
//! a batch with its step buffers, the scenarios they fly, the PD tracking policy, one closed-loop
//! run that counts everything the checks need, a flight of the paper circle that tells who goes
//! round it, and the shield's internals they inspect.

pub mod adversarial;
pub mod oracle;

use nalgebra::Vector3;

use crate::batch::{Batch, StepReport};
use crate::model::{self, INPUT_DIM};
use crate::rng::Rng;
use crate::scenario::{ObstacleField, Obstacles};
use crate::settings::{Autoreset, EnvSettings};
use crate::shield::{ShieldSettings, ShieldStatus};
use crate::tracking::track_acceleration;

pub use crate::shield::{RowBuilder, ShieldQp};

/// The command line of a bench or an example (`cargo bench ... -- MODE... [--OPTION VALUE]...`;
/// cargo's own flags left out): the modes (the positional arguments, or the default one), the
/// options that take a value ([`BenchModes::VALUED`]), the flags, and the settings given as
/// `--set key=value`, read by the settings' own declarations ([`BenchModes::apply_sets`]).
#[derive(Debug, Clone, Default)]
pub struct BenchModes {
    modes: Vec<String>,
    options: Vec<(String, String)>,
    flags: Vec<String>,
}

impl BenchModes {
    /// The options that take a value (any other argument starting with `-` is a flag).
    pub const VALUED: &'static [&'static str] = &[
        "--set",
        "--seed",
        "--effects",
        "--shields",
        "--circle-n",
        "--vehicle",
        "--history",
        "--bench-seed",
    ];

    /// The modes of this process's command line; `default` when none is given.
    pub fn from_args(default: &str) -> Self {
        Self::parse(std::env::args().skip(1), default)
    }

    /// This process's command line, parsed once (for the benches' helpers).
    pub fn current() -> &'static BenchModes {
        static ARGS: std::sync::OnceLock<BenchModes> = std::sync::OnceLock::new();
        ARGS.get_or_init(|| Self::from_args(""))
    }

    /// The arguments `args` (without the program's name); `default` when no mode is given.
    pub fn parse(args: impl IntoIterator<Item = String>, default: &str) -> Self {
        let mut out = BenchModes::default();
        let mut args = args.into_iter();
        while let Some(a) = args.next() {
            if Self::VALUED.contains(&a.as_str()) {
                let v = args.next().unwrap_or_else(|| panic!("{a} needs a value"));
                out.options.push((a, v));
            } else if a.starts_with('-') {
                out.flags.push(a);
            } else {
                out.modes.push(a);
            }
        }
        if out.modes.is_empty() && !default.is_empty() {
            out.modes.push(default.to_string());
        }
        out
    }

    /// Whether `mode` was asked for.
    pub fn want(&self, mode: &str) -> bool {
        self.modes.iter().any(|a| a == mode)
    }

    /// The positional arguments, in order.
    pub fn positional(&self) -> &[String] {
        &self.modes
    }

    /// The last value given to option `name` (`--seed`, say).
    pub fn option(&self, name: &str) -> Option<&str> {
        self.options
            .iter()
            .rev()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.as_str())
    }

    /// Option `name` as a number, `default` when it is not given (a value that is not one
    /// stops the bench, naming the option).
    pub fn number<T: std::str::FromStr>(&self, name: &str, default: T) -> T {
        self.option(name).map_or(default, |v| {
            v.parse()
                .unwrap_or_else(|_| panic!("{name} must be a number, got {v:?}"))
        })
    }

    /// Whether flag `name` (`--summary`, say) was given.
    pub fn flag(&self, name: &str) -> bool {
        self.flags.iter().any(|f| f == name)
    }

    /// Applies every `--set key=value` onto `env` and `shield`: `shield.<key>` sets a shield
    /// setting, `<dict>.<key>` a key of a nested dict of the environment (`disturbance.delay`),
    /// anything else an environment setting (`privileged`, `dt`, `mass`); values are numbers,
    /// `true`/`false`, `none` or lists `[a,b,c]`. Read and checked by the same declarations,
    /// with the same errors, as the Python keywords.
    pub fn apply_sets(
        &self,
        env: &mut EnvSettings,
        shield: &mut ShieldSettings,
    ) -> crate::error::Result<()> {
        use crate::schema::{Settings, Value};
        for (k, text) in &self.options {
            if k != "--set" {
                continue;
            }
            let (key, value) = text.split_once('=').ok_or_else(|| {
                crate::error::Error::invalid("--set", format!("expected key=value, got {text:?}"))
            })?;
            let v = parse_value(value);
            let known = match key.split_once('.') {
                Some(("shield", rest)) => shield.set("shield.", rest, &v)?,
                Some((dict, rest)) => {
                    env.set("", dict, &Value::Map(vec![(rest.to_string(), v)]))?
                }
                None => env.set("", key, &v)?,
            };
            if !known {
                let (noun, keys) = if key.starts_with("shield.") {
                    (ShieldSettings::NOUN, ShieldSettings::keys())
                } else {
                    (EnvSettings::NOUN, EnvSettings::keys())
                };
                return Err(crate::error::Error::UnknownKey {
                    noun: noun.to_string(),
                    name: key.to_string(),
                    expected: keys.join(", "),
                });
            }
        }
        env.validate()?;
        shield.validate()
    }
}

/// A `--set` value: a number, `true`/`false`, `none`, a list `[a,b,c]`, else a string.
fn parse_value(text: &str) -> crate::schema::Value {
    use crate::schema::Value;
    let t = text.trim();
    if let Some(inner) = t.strip_prefix('[').and_then(|r| r.strip_suffix(']')) {
        let items = inner.split(',').filter(|s| !s.trim().is_empty());
        return Value::List(items.map(parse_value).collect());
    }
    match t {
        "true" | "True" => Value::Bool(true),
        "false" | "False" => Value::Bool(false),
        "none" | "None" | "null" => Value::Null,
        _ => t
            .parse::<i64>()
            .map(Value::Int)
            .or_else(|_| t.parse::<f64>().map(Value::Float))
            .unwrap_or_else(|_| Value::Str(t.to_string())),
    }
}

/// The median of `v` (the upper one for an even length).
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// Random fields of `count_min` to `count_max` spheres along the circle (ObstacleField-v0's
/// other settings).
pub fn field(count_min: usize, count_max: usize) -> EnvSettings {
    let mut f = EnvSettings::obstacle_field();
    f.obstacles = Obstacles::Random;
    f.obstacle_field = ObstacleField {
        count_min,
        count_max,
        ..Default::default()
    };
    f
}

/// The configuration of the shield's speed target: 8 spheres (the field's), the ground and the
/// tilt limit; the default adds the ceiling, the walls and the rate rows.
pub fn spheres_ground_tilt() -> ShieldSettings {
    ShieldSettings {
        ceiling: false,
        walls: false,
        rate_max: None,
        yaw_rate_max: None,
        ..ShieldSettings::default()
    }
}

/// The default shield without its ground, arena, tilt and rate rows: only the rows of what it is
/// given to avoid (spheres, and in an airspace the other vehicles).
pub fn obstacle_rows_only() -> ShieldSettings {
    ShieldSettings {
        ground: false,
        ceiling: false,
        walls: false,
        tilt_max: None,
        rate_max: None,
        yaw_rate_max: None,
        ..ShieldSettings::default()
    }
}

/// `settings` with the start amid the spheres: (1, 0, 2) with 0.3 m of noise.
pub fn mid_air(mut settings: EnvSettings) -> EnvSettings {
    settings.start_position = [1.0, 0.0, 2.0];
    settings.start_noise = 0.3;
    settings
}

/// PD tracking of the batch's reference through [`track_acceleration`] (tilt within 0.5 rad):
/// the nominal controller of the shield's tests and benchmarks. Writes the normalised actions
/// (N × 4) of every vehicle of `batch` into `out`; it reads what the controllers know
/// ([`crate::Vehicle::known`]: the observed state and the nominal parameters unless privileged).
pub fn pd_tracking_actions(batch: &Batch, kp: f64, kd: f64, out: &mut [f32]) {
    let s = batch.settings();
    for (v, o) in batch.vehicles().iter().zip(out.chunks_mut(INPUT_DIM)) {
        let (p, x) = v.known(s.privileged);
        let t = v.steps as f64 * s.dt;
        let (r, rv) = (s.reference.position(t), s.reference.velocity(t));
        let w = model::rotation(x) * model::vel_body(x);
        let a = Vector3::from_fn(|k, _| kp * (r[k] - x[k]) + kd * (rv[k] - w[k]));
        let u = track_acceleration(p, x, &a, s.dt, 0.5);
        for k in 0..INPUT_DIM {
            o[k] = p.input_to_action(u[k]) as f32;
        }
    }
}

/// A batch after reset, with its step buffers.
pub struct Ready {
    /// The batch.
    pub b: Batch,
    /// Observations (N × obs_dim).
    pub obs: Vec<f32>,
    /// Final observations of SAME_STEP resets.
    pub final_obs: Vec<f32>,
    /// The last step's reports.
    pub reports: Vec<StepReport>,
}

impl Ready {
    /// `seeds.len()` vehicles of `settings`, vehicle i reset with `seeds[i]`.
    pub fn new(
        settings: &EnvSettings,
        seeds: &[u64],
        autoreset: Autoreset,
        threads: Option<usize>,
        shield: Option<ShieldSettings>,
    ) -> Self {
        let n = seeds.len();
        let mut b = Batch::new(settings.clone(), n, autoreset, threads).unwrap();
        b.set_shield(shield).unwrap();
        let d = b.obs_dim();
        let mut obs = vec![0f32; n * d];
        b.reset(Some(seeds), None, None, &mut obs).unwrap();
        Ready {
            b,
            obs,
            final_obs: vec![0f32; n * d],
            reports: vec![StepReport::default(); n],
        }
    }

    /// `n` vehicles of `settings` seeded 0..n, NEXT_STEP autoreset.
    pub fn seeded(
        settings: &EnvSettings,
        n: usize,
        threads: Option<usize>,
        shield: Option<ShieldSettings>,
    ) -> Self {
        let seeds: Vec<u64> = (0..n as u64).collect();
        Ready::new(settings, &seeds, Autoreset::NextStep, threads, shield)
    }

    /// One step of every vehicle.
    pub fn step(&mut self, actions: &[f32]) {
        self.b
            .step(
                actions,
                &mut self.obs,
                &mut self.reports,
                &mut self.final_obs,
            )
            .unwrap();
    }
}

/// The nominal policy of a closed-loop run.
#[derive(Debug, Clone, Copy)]
pub enum Policy {
    /// Uniformly random actions in [−1, 1]⁴.
    Random,
    /// [`pd_tracking_actions`] with gains `kp`, `kd`.
    Pd(f64, f64),
    /// The MPC baseline (preview mode).
    Mpc,
    /// The MPC baseline (preview mode) with its `detour` setting (m).
    MpcDetour(f64),
}

/// What a closed-loop run counted, over the vehicle-steps that flew (NEXT_STEP reset steps left
/// out).
#[derive(Default, Debug, Clone, Copy)]
pub struct Tally {
    /// Vehicle-steps flown.
    pub steps: u64,
    /// Steps ended inside an obstacle.
    pub collisions: u64,
    /// Steps ended below the ground.
    pub ground: u64,
    /// Steps ended outside the arena.
    pub oob: u64,
    /// Steps that diverged.
    pub diverged: u64,
    /// Steps the shield changed the action.
    pub intervened: u64,
    /// Steps the shield solved the relaxed problem.
    pub relaxed: u64,
    /// Steps the shield applied its backup policy.
    pub backup: u64,
    /// Steps the shield's solver failed.
    pub failed: u64,
    /// Steps the shield reported `unavoidable`.
    pub unavoidable: u64,
    /// Steps whose applied input left the motor limits (must stay 0).
    pub outside_limits: u64,
    /// Smallest signed distance to an obstacle surface (m).
    pub min_distance: f64,
    /// Smallest barrier value the shield reported.
    pub min_barrier: f64,
    /// Largest tilt (deg) of the thrust axis.
    pub max_tilt: f64,
    /// Sum of the squared tracking errors (m²).
    pub sum_sq_error: f64,
}

impl Tally {
    /// Root mean square tracking error (m) over the steps flown.
    pub fn rmse(&self) -> f64 {
        (self.sum_sq_error / self.steps.max(1) as f64).sqrt()
    }

    /// Prints the tally on one line, under `name`.
    pub fn line(&self, name: &str) {
        println!(
            "  {name:>11}: steps {:>8} collisions {:>4} ground {:>4} out {:>4} diverged {:>3} | \
             intervened {:>5.1}% relaxed {:>5.2}% backup {:>5} failed {:>3} unavoidable {:>3} | \
             min distance {:.3} max tilt {:.0}°",
            self.steps,
            self.collisions,
            self.ground,
            self.oob,
            self.diverged,
            100.0 * self.intervened as f64 / self.steps.max(1) as f64,
            100.0 * self.relaxed as f64 / self.steps.max(1) as f64,
            self.backup,
            self.failed,
            self.unavoidable,
            self.min_distance,
            self.max_tilt
        );
    }
}

/// A [`Policy`] flying a batch: its action stream and, for the MPC, the controller.
pub struct Pilot {
    policy: Policy,
    rng: Rng,
    mpc: Option<crate::mpc::Mpc>,
    mpc_out: Vec<crate::mpc::MpcOutput>,
}

impl Pilot {
    /// `policy` for `n` vehicles, random actions drawn from `Rng::new(action_seed)`.
    pub fn new(policy: Policy, n: usize, action_seed: u64) -> Self {
        Pilot {
            policy,
            rng: Rng::new(action_seed),
            mpc: match policy {
                Policy::Mpc => Some(crate::mpc::MpcSettings::preview()),
                Policy::MpcDetour(c) => Some(crate::mpc::MpcSettings {
                    detour: Some(c),
                    ..crate::mpc::MpcSettings::preview()
                }),
                _ => None,
            }
            .map(|s| crate::mpc::Mpc::new(s, None).unwrap()),
            mpc_out: vec![crate::mpc::MpcOutput::default(); n],
        }
    }

    /// The next normalised actions of every vehicle of `b` (N × 4) into `acts`.
    pub fn actions(&mut self, b: &Batch, acts: &mut [f32]) {
        match self.policy {
            Policy::Random => acts
                .iter_mut()
                .for_each(|a| *a = self.rng.range(-1.0, 1.0) as f32),
            Policy::Pd(kp, kd) => pd_tracking_actions(b, kp, kd, acts),
            Policy::Mpc | Policy::MpcDetour(_) => {
                let m = self.mpc.as_mut().expect("made for the MPC policies");
                m.compute(b, &mut self.mpc_out).unwrap();
                for ((o, v), a) in self
                    .mpc_out
                    .iter()
                    .zip(b.vehicles())
                    .zip(acts.chunks_mut(INPUT_DIM))
                {
                    a.copy_from_slice(&o.action(&v.base_params));
                }
            }
        }
    }
}

/// Flies `seeds.len()` vehicles of `settings` (vehicle i reset with `seeds[i]`, NEXT_STEP
/// autoreset) for `steps` steps under `policy` (random actions drawn from `Rng::new(action_seed)`)
/// with or without a shield, and counts.
pub fn run(
    settings: &EnvSettings,
    shield: Option<ShieldSettings>,
    seeds: &[u64],
    steps: usize,
    policy: Policy,
    action_seed: u64,
) -> Tally {
    let mut r = Ready::new(settings, seeds, Autoreset::NextStep, None, shield);
    let mut acts = vec![0.0f32; seeds.len() * INPUT_DIM];
    let mut pilot = Pilot::new(policy, seeds.len(), action_seed);
    let mut t = Tally {
        min_distance: f64::INFINITY,
        min_barrier: f64::INFINITY,
        ..Default::default()
    };
    for _ in 0..steps {
        pilot.actions(&r.b, &mut acts);
        r.step(&acts);
        for (rep, v) in r.reports.iter().zip(r.b.vehicles()) {
            if rep.was_reset {
                continue;
            }
            let nz = model::rotation(&v.state)[(2, 2)];
            if nz.is_finite() {
                t.max_tilt = t.max_tilt.max(nz.clamp(-1.0, 1.0).acos().to_degrees());
            }
            t.steps += 1;
            t.collisions += rep.collision as u64;
            t.ground += rep.ground_contact as u64;
            t.oob += rep.out_of_bounds as u64;
            t.diverged += rep.diverged as u64;
            t.intervened += rep.shield.intervened as u64;
            t.relaxed += (rep.shield.status == ShieldStatus::Relaxed) as u64;
            t.backup += (rep.shield.status == ShieldStatus::Backup) as u64;
            t.failed += (rep.shield.status == ShieldStatus::SolverFailed) as u64;
            t.unavoidable += (rep.shield.status == ShieldStatus::Unavoidable) as u64;
            t.min_distance = t.min_distance.min(rep.min_distance);
            t.sum_sq_error += rep.tracking_error * rep.tracking_error;
            if shield.is_some() {
                let p = &v.params;
                t.outside_limits +=
                    rep.applied_input
                        .iter()
                        .any(|u| *u < p.motor_min || *u > p.motor_max) as u64;
                t.min_barrier = t.min_barrier.min(rep.shield.barrier_min);
            }
        }
    }
    t
}

/// One vehicle's flight of the paper episode in [`circle_rounds`].
#[derive(Debug, Clone, Copy)]
pub struct Round {
    /// It flew the whole episode (no contact or exit ended it) and went round the reference
    /// circle's centre at least 0.9 of a turn (its winding angle, counted as it flew).
    pub round: bool,
    /// Its winding angle about the circle's centre (turns), to the end or to its episode's end.
    pub turns: f64,
    /// Its episode ended early (a contact, an exit, a divergence).
    pub ended: bool,
    /// It touched an obstacle (a collision) before its episode's end.
    pub collided: bool,
    /// Its true mass over the nominal one.
    pub mass_ratio: f64,
    /// Its position RMSE (m) against the reference after the first 10 s.
    pub rmse: f64,
}

/// Flies `seeds.len()` vehicles of `settings` (vehicle i reset with `seeds[i]`) for one
/// reference period (rounded to control steps) under `policy`, with or without a shield, and
/// tells of each whether it went round the reference circle.
pub fn circle_rounds(
    settings: &EnvSettings,
    shield: Option<ShieldSettings>,
    seeds: &[u64],
    policy: Policy,
) -> Vec<Round> {
    let n = seeds.len();
    let steps = (settings.reference.period / settings.dt).round() as usize;
    let skip = (10.0 / settings.dt).round() as usize;
    let mut r = Ready::new(settings, seeds, Autoreset::NextStep, None, shield);
    let mut pilot = Pilot::new(policy, n, 11);
    let mut acts = vec![0.0f32; n * INPUT_DIM];
    let c = settings.reference.center;
    let angle = |x: &model::State| (x[1] - c[1]).atan2(x[0] - c[0]);
    let mut last: Vec<f64> = r.b.vehicles().iter().map(|v| angle(&v.state)).collect();
    let mut rounds: Vec<Round> =
        r.b.vehicles()
            .iter()
            .map(|v| Round {
                round: false,
                turns: 0.0,
                ended: false,
                collided: false,
                mass_ratio: v.params.mass / v.base_params.mass,
                rmse: 0.0,
            })
            .collect();
    let mut sq = vec![0.0f64; n];
    for k in 0..steps {
        pilot.actions(&r.b, &mut acts);
        r.step(&acts);
        for (i, (rep, v)) in r.reports.iter().zip(r.b.vehicles()).enumerate() {
            let o = &mut rounds[i];
            if o.ended {
                continue;
            }
            o.ended |= rep.terminated;
            o.collided |= rep.collision;
            let a = angle(&v.state);
            let d = (a - last[i] + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            o.turns += d / std::f64::consts::TAU;
            last[i] = a;
            if k >= skip {
                sq[i] += rep.tracking_error * rep.tracking_error;
            }
        }
    }
    for (o, s) in rounds.iter_mut().zip(sq) {
        o.round = !o.ended && o.turns >= 0.9;
        o.rmse = (s / steps.saturating_sub(skip).max(1) as f64).sqrt();
    }
    rounds
}
