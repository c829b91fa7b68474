//! Under `disturbance`: the realistic preset's runs, each effect alone, the envelope, the
//! robust shield's ablation, and the MPC going round the paper circle.

use std::time::Instant;

use quadshield::testing::{self, BenchModes, Policy};
use quadshield::*;

use super::run;

/// The scenarios of the disturbed runs: fields of 1 to 8 spheres and the paper scenario, each
/// under `d`, with the policies flown in each (vehicles, steps).
pub(crate) fn disturbed_cases(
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
pub(crate) fn disturbed_runs(
    d: DisturbanceSettings,
    shields: &[(&str, Option<ShieldSettings>)],
    scale: f64,
) {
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
pub(crate) fn only(option: &str, name: &str) -> bool {
    BenchModes::current()
        .option(option)
        .map_or(true, |v| v.split(',').any(|part| name.contains(part)))
}

/// The shields of the disturbed runs: the robust one (the default), the plain one, none (those
/// named in `--shields` when it is given; `push-off`, the robust one without its push, and
/// `push-by-speed`, the robust one with `robust_push_speed = 1`, and `no-attitude-bound`, the
/// robust one without `robust_tilt_max` and `robust_rate_max`, only when named).
pub(crate) fn disturbed_shields() -> Vec<(&'static str, Option<ShieldSettings>)> {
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
    // (`--set shield.KEY=VALUE` changes every robust one: `--set shield.robust_margin=0.3`.)
    .map(|(n, s)| match s {
        Some(mut s) if n != "plain" => {
            let mut env = EnvSettings::default();
            BenchModes::current()
                .apply_sets(&mut env, &mut s)
                .unwrap_or_else(|e| panic!("{e}"));
            assert!(
                env == EnvSettings::default(),
                "the disturbed modes take only --set shield.KEY=VALUE"
            );
            (n, Some(s))
        }
        s => (n, s),
    })
    .collect()
}

/// Each effect of the realistic preset alone: PD tracking and random actions in fields, behind
/// the robust shield, the plain one and none. `--effects name,...` runs only the effects whose
/// names contain one of the given parts (and `--shields` only those shields).
pub(crate) fn effects() {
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
pub(crate) fn envelope() {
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
pub(crate) fn ablation(variants: &[(&str, ShieldSettings)]) {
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
pub(crate) fn circle() {
    let n: u64 = BenchModes::current().number("--circle-n", 100);
    let seeds: Vec<u64> = (0..n).collect();
    let modes = BenchModes::current();
    let mut realistic = EnvSettings {
        disturbance: DisturbanceSettings::realistic(),
        ..EnvSettings::default()
    };
    let exact = EnvSettings::default();
    // (`--set KEY=VALUE` changes the realistic env and the robust shields: `--set
    // shield.robust_margin=0.3`, say.)
    let mut robust_settings = ShieldSettings::default();
    modes
        .apply_sets(&mut realistic, &mut robust_settings)
        .unwrap_or_else(|e| panic!("{e}"));
    let robust = Some(robust_settings);
    let by_speed = Some(ShieldSettings {
        robust_push_speed: 1.0,
        ..robust_settings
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
    // (`--shielded-only`: the realistic cases behind a shield.)
    let shielded_only = modes.flag("--shielded-only");
    for (name, s, shield, policy) in cases {
        if shielded_only && (shield.is_none() || !s.disturbance.is_active()) {
            continue;
        }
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
