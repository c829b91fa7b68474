//! What the shield keeps safe (manual harness):
//! `cargo bench -p quadshield --bench shield_safety [-- MODE...]`.
//!
//! Modes (default `long`; `disturbed`, `disturbed-quick`, `effects`, `envelope`, `ablation`,
//! `margins` and `pushes` fly the plant effects of `disturbance`, see `docs/disturbance.md`):
//! - `long`: at least 1 000 000 shielded vehicle-steps of a random policy in obstacle fields of 1
//!   to 8 spheres, with the collision and ground-contact counts (and the unshielded counts).
//! - `exp`: the ablation behind the shield's design (`docs/shield.md`): shield variants ×
//!   scenarios (random policy, PD tracking, paper scenario), counting unsafe events.
//! - `adversarial`: the adversarial search of the envelope (`quadshield::testing::adversarial`):
//!   control periods 0.01–0.1 s × arenas × inertias × fields and cages, with saturating,
//!   square-wave, bang-bang, random and tracking nominals from hard starts; contacts, how many
//!   were flagged `unavoidable` first, how many a simple unshielded controller avoids; then the
//!   envelope by approach speed. `adversarial-quick`: the same on fewer vehicles.
//! - `disturbed`: under `disturbance="realistic"`, the robust shield, the plain one and none, with
//!   the MPC, PD tracking and random actions, in fields of 1–8 spheres and on the paper scenario
//!   (`docs/disturbance.md`); `--seed k` flies other vehicles (seeds `i + 100 000 k`, 1 unless
//!   given). `disturbed-quick`: the shielded runs on 1/8 of the vehicles.
//! - `effects`: each effect of the realistic preset alone, behind each shield (`--effects`,
//!   comma-separated parts of the effects' names, runs only some; `--shields` likewise the
//!   shields of every disturbed mode).
//! - `envelope`: the shields by wind speed, by delay, and by delay under the realistic preset
//!   (`--effects` likewise picks its cells, e.g. `delay`).
//! - `ablation`: the robust shield's elements defeated one at a time, under the realistic preset.
//! - `margins`: the robust margin swept, under the realistic preset.
//! - `pushes`: the robust push (its acceleration and its duration) swept, likewise.
//! - `circle`: the MPC on the paper scenario under the realistic preset, with and without its
//!   detour, behind the robust shield and without a shield (and without disturbance): how many
//!   of 100 vehicles (`--circle-n`) go round the circle.

use std::time::Instant;

use quadshield::testing::{self, pd_tracking_actions, BenchModes, Policy, Tally};
use quadshield::*;

/// `n` vehicles (seeds `i + 100 000 · seed`) for `steps` steps; random actions from
/// `Rng::new(seed + 77)`.
fn run(
    s: &EnvSettings,
    shield: Option<ShieldSettings>,
    n: usize,
    steps: usize,
    policy: Policy,
    seed: u64,
) -> Tally {
    let seeds: Vec<u64> = (0..n as u64).map(|i| i + 100_000 * seed).collect();
    testing::run(s, shield, &seeds, steps, policy, seed + 77)
}

/// The paper scenario (one vehicle, 1000 steps, no termination on collision) with PD tracking.
fn paper_run(shield: Option<ShieldSettings>, kp: f64, kd: f64) {
    let s = EnvSettings {
        terminate_on_collision: false,
        ..EnvSettings::default()
    };
    let mut b = Batch::new(s, 1, Autoreset::Disabled, None).unwrap();
    b.set_shield(shield).unwrap();
    let d = b.obs_dim();
    let (mut obs, mut fo) = (vec![0f32; d], vec![0f32; d]);
    let mut rep = vec![StepReport::default(); 1];
    b.reset(Some(&[0]), None, None, &mut obs).unwrap();
    let mut acts = vec![0.0f32; 4];
    let (mut min_d, mut inter, mut relaxed, mut max_err) = (f64::INFINITY, 0, 0, 0.0f64);
    for k in 0..1000 {
        pd_tracking_actions(&b, kp, kd, &mut acts);
        b.step(&acts, &mut obs, &mut rep, &mut fo).unwrap();
        let r = &rep[0];
        min_d = min_d.min(r.min_distance);
        inter += r.shield.intervened as u32;
        relaxed += (r.shield.status == ShieldStatus::Relaxed) as u32;
        if k > 100 {
            max_err = max_err.max(r.tracking_error);
        }
        if r.terminated {
            println!("  paper: terminated at step {k}");
            return;
        }
    }
    let x = b.vehicles()[0].state;
    println!(
        "  {:>11}: min distance {min_d:.4} interventions {inter} relaxed {relaxed} \
         max tracking error {max_err:.3} final position ({:.3}, {:.3}, {:.3})",
        "paper", x[0], x[1], x[2]
    );
}

fn exp() {
    let d = ShieldSettings::default();
    let variants: Vec<(&str, Option<ShieldSettings>)> = vec![
        ("no shield", None),
        ("paper ECBF", Some(ShieldSettings::paper())),
        (
            "paper + envelope",
            Some(ShieldSettings {
                lookahead_time: 0.0,
                sphere_gains: [1.65, 1.65],
                plane_gains: [1.65, 1.65],
                ..d
            }),
        ),
        (
            "default, K paper",
            Some(ShieldSettings {
                sphere_gains: [1.65, 1.65],
                plane_gains: [1.65, 1.65],
                ..d
            }),
        ),
        (
            "default, no look-ahead",
            Some(ShieldSettings {
                lookahead_time: 0.0,
                ..d
            }),
        ),
        (
            "default, tilt K paper",
            Some(ShieldSettings {
                tilt_gains: [1.65, 1.65],
                ..d
            }),
        ),
        (
            "default, no rate rows",
            Some(ShieldSettings {
                rate_max: None,
                yaw_rate_max: None,
                ..d
            }),
        ),
        (
            "default, backup",
            Some(ShieldSettings {
                on_infeasible: InfeasibleMode::Backup,
                ..d
            }),
        ),
        (
            "default, penalties ×100",
            Some(ShieldSettings {
                slack_penalty: 100.0 * d.slack_penalty,
                arena_slack_penalty: 100.0 * d.arena_slack_penalty,
                tilt_slack_penalty: 100.0 * d.tilt_slack_penalty,
                rate_slack_penalty: 100.0 * d.rate_slack_penalty,
                ..d
            }),
        ),
        (
            "default, tilt 35°",
            Some(ShieldSettings {
                tilt_max: Some(35f64.to_radians()),
                ..d
            }),
        ),
        (
            "default, no verification",
            Some(ShieldSettings { verify: false, ..d }),
        ),
        (
            "paper ECBF, verified",
            Some(ShieldSettings {
                verify: true,
                ..ShieldSettings::paper()
            }),
        ),
        ("default", Some(d)),
    ];
    let f = testing::field(1, 8);
    let mut layer = f.clone();
    layer.start_position = [1.0, 0.0, 2.0];
    layer.start_noise = 0.3;
    for (name, sh) in &variants {
        println!("== {name}");
        paper_run(*sh, 16.0, 8.0);
        run(&f, *sh, 256, 1000, Policy::Random, 1).line("random");
        run(&layer, *sh, 256, 1000, Policy::Random, 3).line("random mid");
        run(&f, *sh, 256, 1000, Policy::Pd(4.0, 4.0), 2).line("pd soft");
        run(&f, *sh, 256, 1000, Policy::Pd(16.0, 8.0), 4).line("pd stiff");
        run(&layer, *sh, 256, 1000, Policy::Pd(16.0, 8.0), 5).line("pd mid");
    }
}

fn long() {
    let f = testing::field(1, 8);
    let t = Instant::now();
    let shielded = run(
        &f,
        Some(ShieldSettings::default()),
        2048,
        500,
        Policy::Random,
        11,
    );
    let secs = t.elapsed().as_secs_f64();
    shielded.line("shielded");
    println!(
        "  ({:.1} s, {:.2} M vehicle-steps/s)",
        secs,
        shielded.steps as f64 / secs * 1e-6
    );
    run(&f, None, 2048, 500, Policy::Random, 11).line("unshielded");
}

/// The adversarial search: `vehicles` per group, `steps` steps each.
fn adversarial(vehicles: usize, steps: usize) {
    use quadshield::testing::adversarial::{cases, fly, groups, Start, Totals};
    let dts = [0.01, 0.02, 0.05, 0.08, 0.1];
    let mut all = Totals::default();
    let mut by_speed = std::collections::BTreeMap::new();
    let mut avoidable = vec![];
    let t = Instant::now();
    println!(
        "| group | vehicles | vehicle-steps | starts saved | contacts | flagged first | avoidable | \
         backup steps | model steps per step |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    for (gi, g) in groups(&dts, 3).iter().enumerate() {
        let mut rng = Rng::new(1000 + gi as u64);
        let cs = cases(g, vehicles, &mut rng);
        let out = fly(g, &cs, steps, ShieldSettings::default(), 77 * gi as u64);
        let mut tot = Totals::default();
        for (o, c) in out.iter().zip(&cs) {
            if let (Some(_), Some(by)) = (o.contact, o.avoided_by) {
                avoidable.push(format!(
                    "{}: {:?}, {:?}, from {:?}: avoided by the {by}",
                    g.name,
                    o.start,
                    o.nominal,
                    &c.1[..]
                ));
            }
        }
        for o in &out {
            tot.add(o);
            all.add(o);
            if let Start::Approach { speed, distance } = o.start {
                let key = (speed.floor() as i64, (2.0 * distance).floor() as i64);
                let e: &mut Totals = by_speed.entry(key).or_default();
                e.add(o);
            }
        }
        println!(
            "| {} | {} | {} | {:.1} % | {} | {} | {} | {:.1} % | {:.1} |",
            g.name,
            tot.vehicles,
            tot.steps,
            100.0 * tot.saved_at_start as f64 / tot.vehicles as f64,
            tot.contacts,
            tot.flagged,
            tot.avoidable,
            100.0 * tot.backup_steps as f64 / tot.steps.max(1) as f64,
            tot.verify_steps as f64 / tot.steps.max(1) as f64
        );
    }
    let secs = t.elapsed().as_secs_f64();
    println!(
        "total: {} vehicles, {} vehicle-steps in {secs:.0} s; {} contacts, {} flagged `unavoidable` \
         first, {} avoidable; starts saved {:.1} %; backup on {:.1} % of steps",
        all.vehicles,
        all.steps,
        all.contacts,
        all.flagged,
        all.avoidable,
        100.0 * all.saved_at_start as f64 / all.vehicles as f64,
        100.0 * all.backup_steps as f64 / all.steps.max(1) as f64
    );
    for line in &avoidable {
        println!("avoidable: {line}");
    }
    println!("\nstarts moving toward a sphere, all groups:\n");
    println!("| speed (m/s) | distance to the surface (m) | starts | saved at the start | contacts | flagged first | avoidable |");
    println!("|---|---|---:|---:|---:|---:|---:|");
    for ((v, d), t) in &by_speed {
        println!(
            "| {}–{} | {:.1}–{:.1} | {} | {:.1} % | {} | {} | {} |",
            v,
            v + 1,
            *d as f64 / 2.0,
            (*d + 1) as f64 / 2.0,
            t.vehicles,
            100.0 * t.saved_at_start as f64 / t.vehicles as f64,
            t.contacts,
            t.flagged,
            t.avoidable
        );
    }
}

/// The scenarios of the disturbed runs: fields of 1 to 8 spheres and the paper scenario, each
/// under `d`, with the policies flown in each (vehicles, steps).
fn disturbed_cases(
    d: DisturbanceSettings,
    scale: f64,
) -> Vec<(String, EnvSettings, Policy, usize, usize)> {
    let field = EnvSettings {
        disturbance: d,
        ..testing::field(1, 8)
    };
    let paper = EnvSettings {
        disturbance: d,
        ..EnvSettings::default()
    };
    let n = |k: usize| ((k as f64 * scale).round() as usize).max(4);
    vec![
        (
            "field/random".into(),
            field.clone(),
            Policy::Random,
            n(2048),
            250,
        ),
        (
            "field/pd".into(),
            field.clone(),
            Policy::Pd(16.0, 8.0),
            n(1024),
            500,
        ),
        ("field/mpc".into(), field, Policy::Mpc, n(256), 500),
        (
            "paper/random".into(),
            paper.clone(),
            Policy::Random,
            n(1024),
            250,
        ),
        (
            "paper/pd".into(),
            paper.clone(),
            Policy::Pd(16.0, 8.0),
            n(512),
            1000,
        ),
        ("paper/mpc".into(), paper, Policy::Mpc, n(256), 1000),
    ]
}

/// Flies every case of [`disturbed_cases`] behind each shield; prints one line per case and the
/// totals per shield.
fn disturbed_runs(d: DisturbanceSettings, shields: &[(&str, Option<ShieldSettings>)], scale: f64) {
    // `--seed k` flies other vehicles than the documented run (a held-out check of it).
    let seed: u64 = BenchModes::current().number("--seed", 1);
    for (name, shield) in shields {
        let (mut steps, mut unsafe_events) = (0u64, 0u64);
        let t0 = Instant::now();
        for (case, s, policy, n, k) in disturbed_cases(d, scale) {
            let t1 = Instant::now();
            let t = run(&s, *shield, n, k, policy, seed);
            let wall = t1.elapsed().as_secs_f64();
            t.line(&format!("{name}:{case}"));
            println!(
                "      rmse {:.3} m, collisions+ground {}, out {}, {:.2} µs per vehicle-step (wall, \
                 all threads, policy included)",
                t.rmse(),
                t.collisions + t.ground,
                t.oob,
                1e6 * wall / t.steps.max(1) as f64
            );
            steps += t.steps;
            unsafe_events += t.collisions + t.ground + t.oob;
        }
        println!(
            "  == {name}: {steps} vehicle-steps, {unsafe_events} unsafe (collisions + ground contacts + out of the arena) ({:.0} s)",
            t0.elapsed().as_secs_f64()
        );
    }
}

/// Whether `name` contains one of the comma-separated parts given to option `option` (all
/// names when it is not given): `--effects` and `--shields` run parts of the benches.
fn only(option: &str, name: &str) -> bool {
    BenchModes::current()
        .option(option)
        .map_or(true, |v| v.split(',').any(|part| name.contains(part)))
}

/// The shields of the disturbed runs: the robust one (the default), the plain one, none (those
/// named in `--shields` when it is given; `push-off`, the robust one without its push, and
/// `push-by-speed`, the robust one with `robust_push_speed = 1`, and `no-attitude-bound`, the
/// robust one without `robust_tilt_max` and `robust_rate_max`, only when named).
fn disturbed_shields() -> Vec<(&'static str, Option<ShieldSettings>)> {
    let push_off = ShieldSettings {
        robust_push: Some(0.0),
        ..ShieldSettings::default()
    };
    let push_by_speed = ShieldSettings {
        robust_push_speed: 1.0,
        ..ShieldSettings::default()
    };
    let no_attitude_bound = ShieldSettings {
        robust_tilt_max: None,
        robust_rate_max: None,
        ..ShieldSettings::default()
    };
    [
        ("robust", Some(ShieldSettings::default())),
        ("plain", Some(ShieldSettings::plain())),
        ("none", None),
        ("push-off", Some(push_off)),
        ("push-by-speed", Some(push_by_speed)),
        ("no-attitude-bound", Some(no_attitude_bound)),
    ]
    .into_iter()
    .filter(|(n, _)| {
        let named_only = matches!(*n, "push-off" | "push-by-speed" | "no-attitude-bound");
        let named = BenchModes::current().option("--shields").is_some();
        only("--shields", n) && (!named_only || named)
    })
    .collect()
}

/// Each effect of the realistic preset alone: PD tracking and random actions in fields, behind
/// the robust shield, the plain one and none. `--effects name,...` runs only the effects whose
/// names contain one of the given parts (and `--shields` only those shields).
fn effects() {
    let r = DisturbanceSettings::realistic();
    let none = DisturbanceSettings::default();
    let cases: Vec<(&str, DisturbanceSettings)> = vec![
        (
            "wind+gusts",
            DisturbanceSettings {
                wind_speed: r.wind_speed,
                gust_std: r.gust_std,
                drag: r.drag,
                ..none
            },
        ),
        (
            "drag",
            DisturbanceSettings {
                drag: r.drag,
                ..none
            },
        ),
        (
            "motor lag",
            DisturbanceSettings {
                motor_time_constant: r.motor_time_constant,
                ..none
            },
        ),
        (
            "thrust err+noise",
            DisturbanceSettings {
                thrust_error: r.thrust_error,
                thrust_noise: r.thrust_noise,
                ..none
            },
        ),
        (
            "mass+inertia",
            DisturbanceSettings {
                mass_error: r.mass_error,
                inertia_error: r.inertia_error,
                ..none
            },
        ),
        (
            "mass alone",
            DisturbanceSettings {
                mass_error: r.mass_error,
                ..none
            },
        ),
        (
            "inertia alone",
            DisturbanceSettings {
                inertia_error: r.inertia_error,
                ..none
            },
        ),
        (
            "obs noise",
            DisturbanceSettings {
                noise_position: r.noise_position,
                noise_velocity: r.noise_velocity,
                noise_attitude: r.noise_attitude,
                noise_rate: r.noise_rate,
                ..none
            },
        ),
        ("delay 1", DisturbanceSettings { delay: 1, ..none }),
        ("realistic", r),
        (
            "realistic without lag",
            DisturbanceSettings {
                motor_time_constant: 0.0,
                ..r
            },
        ),
        (
            "realistic without lag, mass",
            DisturbanceSettings {
                motor_time_constant: 0.0,
                mass_error: 0.0,
                inertia_error: 0.0,
                ..r
            },
        ),
    ];
    for (name, d) in cases.into_iter().filter(|(n, _)| only("--effects", n)) {
        let field = EnvSettings {
            disturbance: d,
            ..testing::field(1, 8)
        };
        for (sname, shield) in disturbed_shields() {
            for (pname, policy, n, k) in [
                ("random", Policy::Random, 512, 250),
                ("pd", Policy::Pd(16.0, 8.0), 256, 500),
            ] {
                let t = run(&field, shield, n, k, policy, 1);
                t.line(&format!("{name}:{sname}:{pname}"));
            }
        }
    }
}

/// Where the shields stop being safe: wind alone (gusts a third of the mean, realistic drag) by
/// speed, the delay alone by steps, and the delay on top of the realistic preset; random actions
/// and PD tracking in fields of 1–8 spheres.
fn envelope() {
    let r = DisturbanceSettings::realistic();
    let none = DisturbanceSettings::default();
    let mut cases: Vec<(String, DisturbanceSettings)> = [1.5, 3.0, 6.0, 9.0, 12.0]
        .into_iter()
        .map(|w| {
            let d = DisturbanceSettings {
                wind_speed: w,
                gust_std: w / 3.0,
                drag: r.drag,
                ..none
            };
            (format!("wind {w} m/s"), d)
        })
        .collect();
    cases.extend([1, 2, 3, 4, 5, 8, 12, 20].into_iter().map(|k| {
        (
            format!("delay {k}"),
            DisturbanceSettings { delay: k, ..none },
        )
    }));
    // The delay on top of the realistic preset (which has none).
    cases.extend([1, 2, 4, 8].into_iter().map(|k| {
        (
            format!("realistic + delay {k}"),
            DisturbanceSettings { delay: k, ..r },
        )
    }));
    for (name, d) in cases.into_iter().filter(|(n, _)| only("--effects", n)) {
        let field = EnvSettings {
            disturbance: d,
            ..testing::field(1, 8)
        };
        for (sname, shield) in disturbed_shields().iter().filter(|(_, s)| s.is_some()) {
            let mut unsafe_events = [0u64; 2];
            let mut steps = 0;
            for (k, policy, n, len) in [
                (0, Policy::Random, 512, 250),
                (1, Policy::Pd(16.0, 8.0), 256, 500),
            ] {
                let t = run(&field, *shield, n, len, policy, 1);
                unsafe_events[k] = t.collisions + t.ground + t.oob;
                steps += t.steps;
            }
            println!(
                "  {name:>22} {sname:>6}: unsafe (collisions + ground + out) random {:>5}, pd {:>5} ({steps} vehicle-steps)",
                unsafe_events[0], unsafe_events[1]
            );
        }
    }
}

/// The robust shield's elements defeated one at a time (and the margin swept), under the
/// realistic preset: random actions and PD tracking in fields of 1–8 spheres.
fn ablation(variants: &[(&str, ShieldSettings)]) {
    let field = EnvSettings {
        disturbance: DisturbanceSettings::realistic(),
        ..testing::field(1, 8)
    };
    for (name, shield) in variants {
        let mut line = String::new();
        let mut total = 0;
        let t0 = Instant::now();
        let mut steps = 0;
        for (pname, policy, n, len) in [
            ("random", Policy::Random, 512, 250),
            ("pd", Policy::Pd(16.0, 8.0), 256, 500),
        ] {
            let t = run(&field, Some(*shield), n, len, policy, 1);
            let u = t.collisions + t.ground + t.oob;
            total += u;
            steps += t.steps;
            line += &format!(
                " {pname}: {} coll {} ground {} out {} unavoidable {};",
                u, t.collisions, t.ground, t.oob, t.unavoidable
            );
        }
        println!(
            "  {name:>22}: unsafe {total:>4} in {steps} vehicle-steps |{line} {:.1} µs per vehicle-step (wall)",
            1e6 * t0.elapsed().as_secs_f64() / steps.max(1) as f64
        );
    }
}

/// The MPC on the paper scenario (`--circle-n` vehicles, 100 unless given, seeds 0..N, one
/// period), with and without its detour of 1 m, behind the robust shield (and the one whose push
/// lasts in proportion to the start speed below 1 m/s), without a shield, and without
/// disturbance (one vehicle: without it they are all the same): how many go round the circle
/// (0.9 of a turn about its centre, the whole episode flown), how many of the vehicles drawn no
/// lighter than 0.85 of the nominal mass, how many episodes a contact or an exit ended, how many
/// touched the sphere, and the median tracking RMSE after 10 s.
fn circle() {
    let n: u64 = BenchModes::current().number("--circle-n", 100);
    let seeds: Vec<u64> = (0..n).collect();
    let realistic = EnvSettings {
        disturbance: DisturbanceSettings::realistic(),
        ..EnvSettings::default()
    };
    let exact = EnvSettings::default();
    let robust = Some(ShieldSettings::default());
    let by_speed = Some(ShieldSettings {
        robust_push_speed: 1.0,
        ..ShieldSettings::default()
    });
    let detour = Policy::MpcDetour(1.0);
    let cases: [(&str, &EnvSettings, Option<ShieldSettings>, Policy); 7] = [
        (
            "realistic, robust shield, MPC",
            &realistic,
            robust,
            Policy::Mpc,
        ),
        (
            "realistic, robust shield, MPC + detour",
            &realistic,
            robust,
            detour,
        ),
        (
            "realistic, robust (push by speed), MPC + detour",
            &realistic,
            by_speed,
            detour,
        ),
        ("realistic, no shield, MPC", &realistic, None, Policy::Mpc),
        (
            "realistic, no shield, MPC + detour",
            &realistic,
            None,
            detour,
        ),
        ("no disturbance, shield, MPC", &exact, robust, Policy::Mpc),
        (
            "no disturbance, shield, MPC + detour",
            &exact,
            robust,
            detour,
        ),
    ];
    for (name, s, shield, policy) in cases {
        let t0 = Instant::now();
        // Without disturbance every vehicle is the same: one flies for all.
        let seeds = if s.disturbance.is_active() {
            &seeds[..]
        } else {
            &seeds[..1]
        };
        let n = seeds.len();
        let rounds = testing::circle_rounds(s, shield, seeds, policy);
        let count = |f: &dyn Fn(&testing::Round) -> bool| rounds.iter().filter(|r| f(r)).count();
        let median = |f: &dyn Fn(&testing::Round) -> bool| {
            let v: Vec<f64> = rounds.iter().filter(|r| f(r)).map(|r| r.rmse).collect();
            if v.is_empty() {
                f64::NAN
            } else {
                testing::median(v)
            }
        };
        println!(
            "  {name:>50}: round {:>3} of {n} ({:>3} of the {:>3} of mass >= 0.85) | ended early {:>3} \
             | touched the sphere {:>3} | RMSE median {:.3} m (of those round {:.3} m) ({:.0} s)",
            count(&|r| r.round),
            count(&|r| r.round && r.mass_ratio >= 0.85),
            count(&|r| r.mass_ratio >= 0.85),
            count(&|r| r.ended),
            count(&|r| r.collided),
            median(&|r| !r.ended),
            median(&|r| r.round),
            t0.elapsed().as_secs_f64()
        );
    }
}

fn main() {
    let modes = BenchModes::from_args("long");
    let want = |m: &str| modes.want(m);
    if want("long") {
        long();
    }
    if want("exp") {
        exp();
    }
    if want("adversarial") {
        adversarial(1300, 250);
    }
    if want("adversarial-quick") {
        adversarial(100, 200);
    }
    if want("disturbed") {
        disturbed_runs(DisturbanceSettings::realistic(), &disturbed_shields(), 1.0);
    }
    if want("effects") {
        effects();
    }
    if want("envelope") {
        envelope();
    }
    if want("ablation") {
        let d = ShieldSettings::default();
        ablation(&[
            ("robust (default)", d),
            (
                "no motor state/lag model",
                ShieldSettings {
                    model_plant: false,
                    ..d
                },
            ),
            (
                "no acceleration estimate",
                ShieldSettings {
                    estimate_gain: 0.0,
                    ..d
                },
            ),
            (
                "no vehicle estimate",
                ShieldSettings {
                    estimate_vehicle: false,
                    ..d
                },
            ),
            (
                "no mass interval",
                ShieldSettings {
                    mass_interval: false,
                    ..d
                },
            ),
            (
                "no margin",
                ShieldSettings {
                    robust_margin: Some(0.0),
                    ..d
                },
            ),
            (
                "no push",
                ShieldSettings {
                    robust_push: Some(0.0),
                    ..d
                },
            ),
            (
                "no re-verification",
                ShieldSettings {
                    reverify: false,
                    ..d
                },
            ),
            (
                "no attitude bound",
                ShieldSettings {
                    robust_tilt_max: None,
                    robust_rate_max: None,
                    ..d
                },
            ),
            ("plain", ShieldSettings::plain()),
        ]);
    }
    if want("margins") {
        let d = ShieldSettings::default();
        let m = |v: f64| ShieldSettings {
            robust_margin: Some(v),
            ..d
        };
        ablation(&[
            ("derived (0.505 m)", d),
            ("0.3 m", m(0.3)),
            ("0.8 m", m(0.8)),
            ("1.0 m", m(1.0)),
        ]);
    }
    if want("pushes") {
        let d = ShieldSettings::default();
        let m = |v: f64, t: f64| ShieldSettings {
            robust_push: Some(v),
            robust_push_time: t,
            ..d
        };
        ablation(&[
            ("derived (2.94 m/s², 1 s)", d),
            ("none", m(0.0, 1.0)),
            ("1 m/s², 1 s", m(1.0, 1.0)),
            ("2 m/s², 1 s", m(2.0, 1.0)),
            ("4 m/s², 1 s", m(4.0, 1.0)),
            ("2.94 m/s², 0.5 s", m(2.94, 0.5)),
            ("2.94 m/s², 2 s", m(2.94, 2.0)),
        ]);
    }
    if want("circle") {
        circle();
    }
    if want("disturbed-quick") {
        // The shielded runs only, on 1/8 of the vehicles.
        let shielded: Vec<_> = disturbed_shields()
            .into_iter()
            .filter(|(_, s)| s.is_some())
            .collect();
        disturbed_runs(DisturbanceSettings::realistic(), &shielded, 0.125);
    }
}
