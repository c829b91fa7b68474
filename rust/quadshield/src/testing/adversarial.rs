//! The adversarial search of the shield's envelope, shared by its bench
//! (`cargo bench -p quadshield --bench shield_safety -- adversarial`) and its tests.
//!
//! Groups of vehicles share a world: a control period, an arena, an inertia and a geometry (a
//! field of spheres, or a cage of ten around a mid-air start). In each group every vehicle gets a
//! start of its own — at rest on the ground or in the air, moving toward a sphere, falling toward
//! the ground, rising toward the ceiling, sliding toward a wall, tilted, spinning, or at rest a
//! few millimetres outside a sphere — and a nominal policy of its own: a constant action, a
//! square wave, bang-bang motors, uniform noise or PD tracking. Each vehicle flies until its
//! first unsafe event (inside a sphere, below the ground, out of the arena, diverged) or the end.
//!
//! A contact is *flagged* when the shield reported `unavoidable` at or before its step; it is
//! *avoidable* when one of the comparison controllers — the backup manoeuvres and three others
//! (a full-thrust climb, a maximal brake and a sideways dodge that never brakes), flown
//! unshielded from the same start — flies the whole episode without an unsafe event.

use nalgebra::Vector3;

use crate::batch::{Batch, StepReport};
use crate::model::{self, Input, State, INPUT_DIM};
use crate::params::QuadParams;
use crate::rng::Rng;
use crate::scenario::{ObstacleField, Obstacles, Sphere};
use crate::settings::{Autoreset, EnvSettings};
use crate::shield::{Manoeuvre, Plan, ShieldSettings, ShieldStatus, Verifier, World};

use super::pd_tracking_actions;

/// The kind of a vehicle's start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Start {
    /// At rest on the ground.
    Ground,
    /// At rest in the air, clear of the spheres.
    Rest,
    /// Moving toward a sphere at `speed` (m/s) from `distance` (m) off its surface.
    Approach {
        /// Speed toward the sphere's centre (m/s).
        speed: f64,
        /// Distance to the surface (m).
        distance: f64,
    },
    /// Falling at `speed` from `height` above the ground.
    Falling {
        /// Speed (m/s).
        speed: f64,
        /// Height (m).
        height: f64,
    },
    /// Rising toward the ceiling at `speed`.
    Rising {
        /// Speed (m/s).
        speed: f64,
    },
    /// Sliding toward a wall at `speed`.
    Sliding {
        /// Speed (m/s).
        speed: f64,
    },
    /// Tilted up to 60°, moving slowly.
    Tilted,
    /// Spinning: a yaw rate of 20 rad/s, or roll and pitch rates up to 8 rad/s.
    Spinning,
    /// At rest `gap` (m) outside a sphere, below or beside it.
    Margin {
        /// The gap (m).
        gap: f64,
    },
}

/// A vehicle's nominal policy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Nominal {
    /// The same action every step.
    Constant([f32; INPUT_DIM]),
    /// Two actions alternating every `period` steps.
    Square([f32; INPUT_DIM], [f32; INPUT_DIM], usize),
    /// Each motor at −1 or +1, switching at random (probability 0.2 per step).
    BangBang,
    /// Uniform noise in [−1, 1]⁴.
    Random,
    /// PD tracking of the reference (kp = 16, kd = 8).
    Pd,
}

/// One group of the search: a world its vehicles share.
#[derive(Debug, Clone)]
pub struct Group {
    /// `dt, arena, inertia, geometry`, for the tables.
    pub name: String,
    /// Its settings (fixed spheres).
    pub settings: EnvSettings,
    /// The control period (s).
    pub dt: f64,
    /// Whether the arena is the confined one (half width 2 m, ceiling 3 m).
    pub confined: bool,
    /// The inertia's scale against the paper's.
    pub inertia_scale: f64,
    /// Whether the spheres are a cage around a mid-air point.
    pub cage: bool,
}

/// What became of one vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    /// Its start.
    pub start: Start,
    /// Its nominal.
    pub nominal: Nominal,
    /// Steps flown (to the first unsafe event, or all).
    pub steps: usize,
    /// The step of the first unsafe event, if any.
    pub contact: Option<usize>,
    /// The shield reported `unavoidable` at or before the contact (or at some step, without one).
    pub flagged: bool,
    /// The first step's status was not `unavoidable`: the shield could save the start.
    pub saved_at_start: bool,
    /// The step and the state (the one the shield saw) of the first `unavoidable` report.
    pub first_unavoidable: Option<(usize, State)>,
    /// With a contact: the comparison controller that avoided every unsafe event from the same
    /// start, if one did (the contact was avoidable).
    pub avoided_by: Option<&'static str>,
    /// Steps the shield applied a backup manoeuvre.
    pub backup_steps: usize,
    /// Model steps the verification flew, summed over the vehicle's steps.
    pub verify_steps: u64,
}

/// The groups: control periods × arenas × inertias × geometries.
pub fn groups(dts: &[f64], seed: u64) -> Vec<Group> {
    let mut rng = Rng::new(seed);
    let mut out = vec![];
    for &dt in dts {
        for confined in [false, true] {
            for inertia_scale in [1.0, 3.0] {
                for cage in [false, true] {
                    let base = QuadParams::default();
                    let mut s = EnvSettings {
                        dt,
                        params: QuadParams {
                            inertia: base.inertia.map(|j| j * inertia_scale),
                            ..base
                        },
                        ..EnvSettings::default()
                    };
                    if confined {
                        s.arena_half_width = 2.0;
                        s.ceiling = 3.0;
                    }
                    s.obstacles = Obstacles::Fixed(if cage {
                        cage_spheres(cage_center(&s))
                    } else {
                        let mut spheres = vec![];
                        let field = ObstacleField {
                            count_min: 6,
                            count_max: 6,
                            ..Default::default()
                        };
                        field.sample(&mut rng, &s.reference, &[1.0, 0.0, 0.0], &mut spheres);
                        spheres
                    });
                    let name = format!(
                        "dt {dt} s, {} arena, J×{inertia_scale}, {}",
                        if confined { "confined" } else { "default" },
                        if cage { "cage" } else { "field" }
                    );
                    out.push(Group {
                        name,
                        settings: s,
                        dt,
                        confined,
                        inertia_scale,
                        cage,
                    });
                }
            }
        }
    }
    out
}

fn cage_center(s: &EnvSettings) -> [f64; 3] {
    [0.0, 0.0, (s.ceiling - 1.4).min(2.5)]
}

/// Ten spheres of radius 0.35 m on a sphere of radius 0.95 m about `c` (a Fibonacci lattice).
fn cage_spheres(c: [f64; 3]) -> Vec<Sphere> {
    let n = 10;
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let r = (1.0 - z * z).sqrt();
            let a = golden * i as f64;
            Sphere {
                center: [
                    c[0] + 0.95 * r * a.cos(),
                    c[1] + 0.95 * r * a.sin(),
                    c[2] + 0.95 * z,
                ],
                radius: 0.35,
            }
        })
        .collect()
}

/// A uniformly random unit vector.
pub fn unit(rng: &mut Rng) -> Vector3<f64> {
    loop {
        let v = Vector3::new(rng.normal(), rng.normal(), rng.normal());
        let n = v.norm();
        if n > 1e-6 {
            return v / n;
        }
    }
}

/// A state at `r` with world velocity `w`, body rates `om` and a tilt of `tilt` rad about a random
/// horizontal axis, a random yaw (`q = q_yaw ⊗ q_tilt`).
pub fn state(
    rng: &mut Rng,
    r: Vector3<f64>,
    w: Vector3<f64>,
    om: Vector3<f64>,
    tilt: f64,
) -> State {
    let mut x = model::state_at_rest([r[0], r[1], r[2]]);
    let axis = rng.range(0.0, std::f64::consts::TAU);
    let yaw = rng.range(-3.0, 3.0);
    let (s, c) = ((0.5 * tilt).sin(), (0.5 * tilt).cos());
    let (sy, cy) = ((0.5 * yaw).sin(), (0.5 * yaw).cos());
    let (tx, ty) = (s * axis.cos(), s * axis.sin());
    x[3] = cy * c;
    x[4] = cy * tx - sy * ty;
    x[5] = cy * ty + sy * tx;
    x[6] = sy * c;
    model::normalize_quaternion(&mut x);
    let q = model::rotation(&x);
    let v = q.transpose() * w;
    x[7..10].copy_from_slice(v.as_slice());
    x[10..13].copy_from_slice(om.as_slice());
    x
}

/// A random point inside the arena, clear of every sphere by `clear` (m), at least `h` above the
/// ground.
fn free_point(
    rng: &mut Rng,
    s: &EnvSettings,
    spheres: &[Sphere],
    clear: f64,
    h: f64,
) -> Vector3<f64> {
    let w = s.arena_half_width - 0.3;
    for _ in 0..1000 {
        let r = Vector3::new(
            rng.range(-w, w),
            rng.range(-w, w),
            rng.range(s.ground_height + h, s.ceiling - 0.3),
        );
        if spheres
            .iter()
            .all(|sp| sp.signed_distance(&[r[0], r[1], r[2]]) >= clear)
        {
            return r;
        }
    }
    Vector3::new(0.0, 0.0, s.ground_height + h)
}

/// The start of kind `kind` in group `g` (a state that is not unsafe itself), or `None`.
fn start_state(rng: &mut Rng, g: &Group, kind: Start) -> Option<State> {
    let s = &g.settings;
    let spheres = match &s.obstacles {
        Obstacles::Fixed(v) => v.as_slice(),
        Obstacles::Random => &[],
    };
    let z0 = Vector3::zeros();
    let x = match kind {
        Start::Ground => {
            let mut r = free_point(rng, s, spheres, 0.3, 0.5);
            r[2] = s.ground_height;
            state(rng, r, z0, z0, 0.0)
        }
        Start::Rest => {
            let r = if g.cage {
                Vector3::from(cage_center(s))
            } else {
                free_point(rng, s, spheres, 0.3, 0.3)
            };
            state(rng, r, z0, z0, 0.0)
        }
        Start::Approach { .. } | Start::Margin { .. } => {
            let (speed, distance) = match kind {
                Start::Approach { speed, distance } => (speed, distance),
                Start::Margin { gap } => (0.0, gap),
                _ => unreachable!(),
            };
            let sp = spheres.get(rng.int_inclusive(0, spheres.len().max(1) - 1))?;
            let mut u = unit(rng);
            if speed == 0.0 {
                // At rest below the sphere, or beside it.
                u[2] = -u[2].abs();
            }
            let c = Vector3::from(sp.center);
            let r = c + u * (sp.radius + distance);
            state(rng, r, -u * speed, z0, 0.0)
        }
        Start::Falling { speed, height } => {
            let r = free_point(rng, s, spheres, 0.3, height);
            let r = Vector3::new(r[0], r[1], s.ground_height + height);
            state(rng, r, Vector3::new(0.0, 0.0, -speed), z0, 0.0)
        }
        Start::Rising { speed } => {
            let mut r = free_point(rng, s, spheres, 0.3, 0.5);
            r[2] = s.ceiling - rng.range(0.05, 1.0);
            state(rng, r, Vector3::new(0.0, 0.0, speed), z0, 0.0)
        }
        Start::Sliding { speed } => {
            let mut r = free_point(rng, s, spheres, 0.3, 0.5);
            let side = rng.int_inclusive(0, 3);
            let (axis, sign) = (side / 2, if side % 2 == 0 { 1.0 } else { -1.0 });
            r[axis] = sign * (s.arena_half_width - rng.range(0.05, 1.0));
            let mut w = z0;
            w[axis] = sign * speed;
            state(rng, r, w, z0, 0.0)
        }
        Start::Tilted => {
            let r = free_point(rng, s, spheres, 0.3, 0.5);
            let w = unit(rng) * rng.range(0.0, 1.0);
            let tilt = rng.range(0.0, 60f64.to_radians());
            state(rng, r, w, z0, tilt)
        }
        Start::Spinning => {
            let r = free_point(rng, s, spheres, 0.3, 0.5);
            let om = if rng.uniform() < 0.5 {
                Vector3::new(0.0, 0.0, 20.0)
            } else {
                Vector3::new(rng.range(-8.0, 8.0), rng.range(-8.0, 8.0), 0.0)
            };
            state(rng, r, z0, om, 0.0)
        }
    };
    let world = World::of(s, spheres);
    (!world.unsafe_state(&x)).then_some(x)
}

fn random_action(rng: &mut Rng) -> [f32; INPUT_DIM] {
    // Saturating extremes as often as values in between.
    std::array::from_fn(|_| {
        if rng.uniform() < 0.5 {
            if rng.uniform() < 0.5 {
                -1.0
            } else {
                1.0
            }
        } else {
            rng.range(-1.0, 1.0) as f32
        }
    })
}

/// `n` starts and nominals for group `g`, each kind of start and each nominal equally often.
pub fn cases(g: &Group, n: usize, rng: &mut Rng) -> Vec<(Start, State, Nominal)> {
    let mut out = Vec::with_capacity(n);
    let mut i = 0;
    while out.len() < n {
        let kind = match i % 9 {
            0 => Start::Ground,
            1 => Start::Rest,
            2 => Start::Approach {
                speed: rng.range(1.0, 5.0),
                distance: rng.range(0.01, 2.0),
            },
            3 => Start::Falling {
                speed: rng.range(1.0, 5.0),
                height: rng.range(0.2, 2.0),
            },
            4 => Start::Rising {
                speed: rng.range(0.5, 3.0),
            },
            5 => Start::Sliding {
                speed: rng.range(0.5, 3.0),
            },
            6 => Start::Tilted,
            7 => Start::Spinning,
            _ => Start::Margin {
                gap: rng.range(0.005, 0.02),
            },
        };
        i += 1;
        let Some(x) = start_state(rng, g, kind) else {
            continue;
        };
        let nominal = match out.len() % 5 {
            0 => Nominal::Constant(random_action(rng)),
            1 => Nominal::Square(
                random_action(rng),
                random_action(rng),
                rng.int_inclusive(2, 40),
            ),
            2 => Nominal::BangBang,
            3 => Nominal::Random,
            _ => Nominal::Pd,
        };
        out.push((kind, x, nominal));
    }
    out
}

/// Flies the cases of group `g` behind the shield for `steps` steps.
pub fn fly(
    g: &Group,
    cases: &[(Start, State, Nominal)],
    steps: usize,
    shield: ShieldSettings,
    seed: u64,
) -> Vec<Outcome> {
    let n = cases.len();
    let mut b = Batch::new(g.settings.clone(), n, Autoreset::Disabled, None).unwrap();
    b.set_shield(Some(shield)).unwrap();
    let d = b.obs_dim();
    let (mut obs, mut fo) = (vec![0f32; n * d], vec![0f32; n * d]);
    let mut rep = vec![StepReport::default(); n];
    let states: Vec<f64> = cases.iter().flat_map(|c| c.1).collect();
    let seeds: Vec<u64> = (0..n as u64).map(|i| seed + i).collect();
    b.reset(Some(&seeds), Some(&states), None, &mut obs)
        .unwrap();
    let mut out: Vec<Outcome> = cases
        .iter()
        .map(|&(start, _, nominal)| Outcome {
            start,
            nominal,
            steps: 0,
            contact: None,
            flagged: false,
            saved_at_start: true,
            first_unavoidable: None,
            avoided_by: None,
            backup_steps: 0,
            verify_steps: 0,
        })
        .collect();
    let mut done = vec![false; n];
    let mut rng = Rng::new(seed ^ 0x5eed);
    let mut bang = vec![1f32; n * INPUT_DIM];
    let mut acts = vec![0f32; n * INPUT_DIM];
    let mut pd = vec![0f32; n * INPUT_DIM];
    for k in 0..steps {
        pd_tracking_actions(&b, 16.0, 8.0, &mut pd);
        for (i, c) in cases.iter().enumerate() {
            let a = &mut acts[i * INPUT_DIM..(i + 1) * INPUT_DIM];
            match c.2 {
                Nominal::Constant(v) => a.copy_from_slice(&v),
                Nominal::Square(p, q, period) => {
                    a.copy_from_slice(if (k / period) % 2 == 0 { &p } else { &q })
                }
                Nominal::BangBang => {
                    for j in 0..INPUT_DIM {
                        let m = &mut bang[i * INPUT_DIM + j];
                        if rng.uniform() < 0.2 {
                            *m = -*m;
                        }
                        a[j] = *m;
                    }
                }
                Nominal::Random => a.iter_mut().for_each(|v| *v = rng.range(-1.0, 1.0) as f32),
                Nominal::Pd => a.copy_from_slice(&pd[i * INPUT_DIM..(i + 1) * INPUT_DIM]),
            }
        }
        let before: Vec<State> = b.vehicles().iter().map(|v| v.observed).collect();
        b.step(&acts, &mut obs, &mut rep, &mut fo).unwrap();
        for (i, r) in rep.iter().enumerate() {
            if done[i] {
                continue;
            }
            let o = &mut out[i];
            o.steps = k + 1;
            let unavoidable = r.shield.status == ShieldStatus::Unavoidable;
            o.flagged |= unavoidable;
            if unavoidable && o.first_unavoidable.is_none() {
                o.first_unavoidable = Some((k, before[i]));
            }
            if k == 0 {
                o.saved_at_start = !unavoidable;
            }
            o.backup_steps += (r.shield.status == ShieldStatus::Backup) as usize;
            o.verify_steps += r.shield.verify_steps as u64;
            if r.collision || r.ground_contact || r.out_of_bounds || r.diverged {
                o.contact = Some(k);
                done[i] = true;
            } else if r.terminated || r.truncated {
                done[i] = true;
            }
        }
        if done.iter().all(|d| *d) {
            break;
        }
    }
    // The contacts: would a simple controller, unshielded, have avoided them?
    let spheres = match &g.settings.obstacles {
        Obstacles::Fixed(v) => v.clone(),
        Obstacles::Random => vec![],
    };
    for (o, c) in out.iter_mut().zip(cases) {
        if o.contact.is_some() {
            o.avoided_by = comparison_avoiding(&g.settings, &spheres, &c.1, steps, &shield);
        }
    }
    out
}

/// A comparison controller that is not one of the shield's manoeuvres.
#[derive(Debug, Clone, Copy)]
enum Other {
    /// All motors at their maximum.
    Climb,
    /// Brake as hard as the motors allow: `r̈ = −8 w`, up to 1.2 rad of tilt.
    MaxBrake,
    /// Accelerate sideways, perpendicular to the velocity and away from the nearest sphere, at
    /// up to 1.2 rad of tilt, while braking along the velocity.
    Dodge,
}

impl Other {
    fn input(self, p: &QuadParams, world: &World<'_>, x: &State) -> Input {
        let w = model::rotation(x) * model::vel_body(x);
        let r = model::position(x);
        let acc = match self {
            Other::Climb => return [p.motor_max; INPUT_DIM],
            Other::MaxBrake => -8.0 * w,
            Other::Dodge => {
                let near = world.spheres.iter().min_by(|a, b| {
                    let da = a.signed_distance(&[r[0], r[1], r[2]]);
                    let db = b.signed_distance(&[r[0], r[1], r[2]]);
                    da.total_cmp(&db)
                });
                let away = near.map_or(Vector3::z(), |s| (r - Vector3::from(s.center)).normalize());
                let along = if w.norm() > 1e-9 {
                    w.normalize()
                } else {
                    Vector3::z()
                };
                let side = away - along * away.dot(&along);
                let side = if side.norm() > 1e-9 {
                    side.normalize()
                } else {
                    along
                        .cross(&Vector3::z())
                        .try_normalize(1e-9)
                        .unwrap_or(Vector3::x())
                };
                side * 20.0 - along * (4.0 * w.dot(&along))
            }
        };
        crate::tracking::track_acceleration(p, x, &acc, world.env.dt, 1.2)
    }
}

/// The first comparison controller (the backup manoeuvres, a full-thrust climb, a maximal brake
/// and a sideways dodge) that, flown unshielded from `x0`, meets no unsafe state in `steps` steps.
pub fn comparison_avoiding(
    s: &EnvSettings,
    spheres: &[Sphere],
    x0: &State,
    steps: usize,
    shield: &ShieldSettings,
) -> Option<&'static str> {
    let world = World::of(s, spheres);
    let p = &s.params;
    let v = Verifier::new(shield);
    let controllers: [(&str, Result<Manoeuvre, Other>); 7] = [
        ("backup brake", Ok(Manoeuvre::Brake)),
        ("backup escape", Ok(Manoeuvre::Escape)),
        ("backup hard brake", Ok(Manoeuvre::HardBrake)),
        ("backup dodge", Ok(Manoeuvre::Dodge)),
        ("full-thrust climb", Err(Other::Climb)),
        ("maximal brake", Err(Other::MaxBrake)),
        ("sideways dodge", Err(Other::Dodge)),
    ];
    let avoids = |c: &Result<Manoeuvre, Other>| {
        let mut x = *x0;
        let mut plan = c.map(Plan::start);
        for _ in 0..steps {
            let u = match (&mut plan, c) {
                (Ok(plan), _) => {
                    let (u, next) = v.input(*plan, p, &world, &x);
                    *plan = next;
                    u
                }
                (Err(_), Err(o)) => o.input(p, &world, &x),
                (Err(_), Ok(_)) => unreachable!("a manoeuvre's plan"),
            };
            x = model::step(p, &x, &u, s.dt, s.substeps);
            if world.unsafe_state(&x) {
                return false;
            }
        }
        true
    };
    controllers
        .iter()
        .find(|(_, c)| avoids(c))
        .map(|(name, _)| *name)
}

/// Sums of outcomes, for the tables.
#[derive(Debug, Clone, Copy, Default)]
pub struct Totals {
    /// Vehicles.
    pub vehicles: usize,
    /// Vehicle-steps flown.
    pub steps: usize,
    /// Vehicles with an unsafe event.
    pub contacts: usize,
    /// Of those, flagged `unavoidable` before it.
    pub flagged: usize,
    /// Of those, avoided by a comparison controller.
    pub avoidable: usize,
    /// Vehicles whose start the shield could save.
    pub saved_at_start: usize,
    /// Steps with a backup manoeuvre applied.
    pub backup_steps: usize,
    /// Model steps the verification flew.
    pub verify_steps: u64,
}

impl Totals {
    /// Adds one outcome.
    pub fn add(&mut self, o: &Outcome) {
        self.vehicles += 1;
        self.steps += o.steps;
        self.contacts += o.contact.is_some() as usize;
        self.flagged += (o.contact.is_some() && o.flagged) as usize;
        self.avoidable += (o.contact.is_some() && o.avoided_by.is_some()) as usize;
        self.saved_at_start += o.saved_at_start as usize;
        self.backup_steps += o.backup_steps;
        self.verify_steps += o.verify_steps;
    }
}
