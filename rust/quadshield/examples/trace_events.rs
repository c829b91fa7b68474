//! Diagnostic: the last steps before each unsafe event of one case of the disturbed benchmark
//! (`benches/shield_safety/`, mode `disturbed`: the realistic preset, the default shield, the
//! same seeds), to see why a vehicle met a sphere, the ground or the edge of the arena.
//!
//! ```text
//! cargo run --release -p quadshield --example trace_events -- CASE [VEHICLES] [STEPS] [EVENTS]
//!     [--bench-seed K] [--vehicle S] [--history K] [--summary] [--set KEY=VALUE]...
//! ```
//!
//! CASE is `field-random`, `field-pd`, `field-mpc`, `paper-random`, `paper-pd` or `paper-mpc`
//! (default `field-pd`, 1024 vehicles, 500 steps, 10 events printed). Each traced step: the true
//! position, world velocity, tilt (deg), thrust over the true weight, the clearance, the
//! shield's status and manoeuvre, the true and observed barriers, the believed and true masses,
//! the acceleration estimate, the applied inputs (shares of the upper limit) and the air's velocity
//! (wind and gusts). `--bench-seed k` traces the bench's run under `--seed k`; `--vehicle s` flies
//! the one vehicle of seed `s` and prints every step (PD and MPC replay it exactly; random
//! actions come from another draw of the stream); `--summary` prints one line per event (kind,
//! height, mass ratio); `--history k` prints the last k steps before each (25 unless given).
//! `--set key=value` changes an environment setting (`--set privileged=true`) or, as
//! `shield.<key>`, a shield setting (`--set shield.robust_margin=0.3`,
//! `--set shield.backup_brake_rate=3`), read and checked by the settings' declarations.
use quadshield::testing::{BenchModes, Pilot, Policy, Ready};
use quadshield::*;
use std::collections::VecDeque;

fn main() {
    let cli = BenchModes::from_args("field-pd");
    let args = cli.positional();
    let case = args[0].as_str();
    let arg = |i: usize, d: usize| args.get(i).and_then(|s| s.parse().ok()).unwrap_or(d);
    let (n, steps, max_events) = (arg(1, 1024), arg(2, 500), arg(3, 10));
    let disturbance = DisturbanceSettings::realistic();
    let mut s = if case.starts_with("field") {
        EnvSettings {
            disturbance,
            ..quadshield::testing::field(1, 8)
        }
    } else {
        EnvSettings {
            disturbance,
            ..EnvSettings::default()
        }
    };
    let mut shield = ShieldSettings::default();
    if let Err(e) = cli.apply_sets(&mut s, &mut shield) {
        eprintln!("trace_events: {e}");
        std::process::exit(2);
    }
    let policy = match case.split('-').nth(1) {
        Some("random") => Policy::Random,
        Some("pd") => Policy::Pd(16.0, 8.0),
        _ => Policy::Mpc,
    };
    // The bench's seeds (`i + 100 000 k`) and action stream (`Rng::new(k + 77)`), k = 1 or
    // `--bench-seed`.
    let k: u64 = cli.number("--bench-seed", 1);
    let seeds: Vec<u64> = match cli.option("--vehicle") {
        Some(_) => vec![cli.number("--vehicle", 0)],
        None => (0..n as u64).map(|i| i + 100_000 * k).collect(),
    };
    let n = seeds.len();
    let mut r = Ready::new(&s, &seeds, Autoreset::NextStep, None, Some(shield));
    let mut acts = vec![0.0f32; n * INPUT_DIM];
    let mut pilot = Pilot::new(policy, n, k + 77);
    let mut hist: Vec<VecDeque<String>> = vec![VecDeque::new(); n];
    let (mut events, mut contacts, mut out) = (0, 0, 0);
    let history: usize = cli.number("--history", 25);
    for k in 0..steps {
        pilot.actions(&r.b, &mut acts);
        r.step(&acts);
        for (i, (rep, v)) in r.reports.iter().zip(r.b.vehicles()).enumerate() {
            if rep.was_reset {
                hist[i].clear();
                continue;
            }
            let line = trace_line(k, rep, v);
            if n == 1 {
                println!("{line}");
            }
            hist[i].push_back(line);
            if hist[i].len() > history {
                hist[i].pop_front();
            }
            let bad = rep.collision || rep.ground_contact || rep.out_of_bounds;
            contacts += (rep.collision || rep.ground_contact) as usize;
            out += rep.out_of_bounds as usize;
            if bad && cli.flag("--summary") {
                let kind = if rep.collision {
                    "collision"
                } else if rep.ground_contact {
                    "ground"
                } else {
                    "out"
                };
                println!(
                    "EVENT {kind} z {:.2} mass ratio {:.3} thrust gain {:.3} episode step {}",
                    v.state[2],
                    v.params.mass / v.base_params.mass,
                    v.plant.thrust_gain.iter().sum::<f64>() / 4.0,
                    v.steps
                );
            }
            if bad && events < max_events && n > 1 {
                events += 1;
                println!(
                    "=== vehicle {i} seed {} step {k}: collision {} ground {} out {} (episode \
                     step {}), spheres {:?}",
                    seeds[i],
                    rep.collision,
                    rep.ground_contact,
                    rep.out_of_bounds,
                    v.steps,
                    v.obstacles
                        .iter()
                        .map(|o| (o.center, o.radius))
                        .collect::<Vec<_>>()
                );
                for l in &hist[i] {
                    println!("{l}");
                }
            }
        }
    }
    println!("collisions+ground {contacts}, out {out}");
}

/// One traced step of vehicle `v`.
fn trace_line(k: usize, rep: &StepReport, v: &Vehicle) -> String {
    let x = &v.state;
    let rot = model::rotation(x);
    let w = rot * model::vel_body(x);
    let tilt = rot[(2, 2)].clamp(-1.0, 1.0).acos().to_degrees();
    let p = &v.params;
    let thrust = rep.applied_input.iter().sum::<f64>() * p.k_thrust / (p.mass * p.gravity);
    let air: [f64; 3] = std::array::from_fn(|j| v.plant.wind_mean[j] + v.plant.gust[j]);
    let u = rep.applied_input.map(|u| u / v.base_params.motor_max);
    format!(
        "k{k:>4} p=({:6.2},{:6.2},{:5.2}) w=({:5.2},{:5.2},{:5.2}) tilt {tilt:4.0} T/mg {thrust:4.2} \
         clearance {:6.3} {:?} {:?} h_true {:7.3} h_obs {:7.3} mass {:.3}/{:.3} estimate \
         ({:5.2},{:5.2},{:5.2}) u=({:.2},{:.2},{:.2},{:.2}) air ({:5.2},{:5.2},{:5.2})",
        x[0],
        x[1],
        x[2],
        w[0],
        w[1],
        w[2],
        rep.min_distance,
        rep.shield.status,
        rep.shield.manoeuvre,
        rep.barrier_true,
        rep.shield.barrier_min,
        rep.shield.mass,
        p.mass,
        rep.shield.estimate[0],
        rep.shield.estimate[1],
        rep.shield.estimate[2],
        u[0],
        u[1],
        u[2],
        u[3],
        air[0],
        air[1],
        air[2],
    )
}
