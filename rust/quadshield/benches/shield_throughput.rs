//! Shielded against unshielded throughput of a batch (manual harness):
//! `cargo bench -p quadshield --bench shield_throughput [-- MODE...]`.
//!
//! Modes (default `throughput`):
//! - `throughput`: 4096 vehicles among 8 spheres stepped with and without the shield (same
//!   policy, same run; only the step is timed), on one thread and on all threads, for the
//!   default settings and for 8 spheres + ground + tilt: uniform random actions, hover and PD
//!   tracking of the reference. Median of 3 alternating runs.
//! - `verification`: the verification's cost: unshielded, the barrier QP alone and the verified
//!   default on one thread, random, hover and PD tracking, with the model steps it flew.
//! - `batch`: 4096 vehicles on one thread, with and without the shield in alternating blocks,
//!   hover and random policy (fastest block: a lower bound that is steadier than a median on a
//!   shared machine; for the random policy it favours the early, easier steps).
//! - `robust`: the robust shield's cost under the realistic preset on one thread, random
//!   actions and PD tracking, with where its verification's model steps go (by status and by
//!   the vehicle's drawn mass).

use std::time::Instant;

use quadshield::testing::{self, median, pd_tracking_actions, BenchModes, Ready};
use quadshield::*;

/// Batches of 4096 vehicles on one thread, fastest of 20 blocks of 20 steps (a steadier figure
/// on a shared machine than a median): hover and random policy, with and without the shield.
fn batch_min() {
    let f = testing::mid_air(testing::field(8, 8));
    let n = 4096;
    let hv = QuadParams::default().input_to_action(QuadParams::default().hover_input());
    for hover in [true, false] {
        // Both batches step in alternating blocks, so that both meet the same machine load.
        let mut batches: Vec<_> = [None, Some(ShieldSettings::default())]
            .into_iter()
            .map(|shield| (Ready::seeded(&f, n, Some(1), shield), Rng::new(1)))
            .collect();
        let mut acts = vec![hv as f32; n * 4];
        let mut best = [f64::INFINITY; 2];
        for _ in 0..20 {
            for (k, (r, rng)) in batches.iter_mut().enumerate() {
                let t = Instant::now();
                for _ in 0..10 {
                    if !hover {
                        acts.iter_mut()
                            .for_each(|a| *a = rng.range(-1.0, 1.0) as f32);
                    }
                    r.step(&acts);
                }
                best[k] = best[k].min(t.elapsed().as_nanos() as f64 / (10 * n) as f64);
            }
        }
        println!(
            "batch ({}): unshielded {:.0} ns, shielded {:.0} ns per vehicle-step (1 thread, \
             fastest of 20 interleaved blocks), ratio {:.2}",
            if hover { "hover" } else { "random" },
            best[0],
            best[1],
            best[0] / best[1]
        );
    }
}

/// What the throughput rows fly: a hover command, uniform noise, or PD tracking of the
/// reference (a controller that flies; a learned policy lies between hover and noise).
#[derive(Clone, Copy)]
enum Flight {
    Hover,
    Random,
    Tracking,
}

/// Vehicles per timed batch.
const VEHICLES: usize = 4096;

/// Flies [`VEHICLES`] vehicles of `f` for `steps` steps under `flight` with `shield`, timing only the batch
/// step; returns the seconds per vehicle-step and the batch, after `each` has seen every step's
/// reports.
fn timed(
    f: &EnvSettings,
    threads: Option<usize>,
    shield: Option<ShieldSettings>,
    flight: Flight,
    steps: usize,
    mut each: impl FnMut(&[StepReport]),
) -> f64 {
    let n = VEHICLES;
    let h = QuadParams::default().input_to_action(QuadParams::default().hover_input());
    let mut r = Ready::seeded(f, n, threads, shield);
    let mut rng = Rng::new(1);
    let mut acts = vec![h as f32; n * 4];
    let mut secs = 0.0;
    for _ in 0..steps {
        match flight {
            Flight::Hover => {}
            Flight::Random => acts
                .iter_mut()
                .for_each(|a| *a = rng.range(-1.0, 1.0) as f32),
            Flight::Tracking => pd_tracking_actions(&r.b, 16.0, 8.0, &mut acts),
        }
        let t = Instant::now();
        r.step(&acts);
        secs += t.elapsed().as_secs_f64();
        each(&r.reports);
    }
    secs / (steps * n) as f64
}

fn throughput() {
    let f = testing::mid_air(testing::field(8, 8));
    let steps = 200;
    let (sgt, default) = (testing::spheres_ground_tilt(), ShieldSettings::default());
    let mut rows = vec![];
    for threads in [Some(1), None] {
        for (config, settings) in [("default", default), ("spheres + ground + tilt", sgt)] {
            for (policy, flight) in [
                ("random", Flight::Random),
                ("hover", Flight::Hover),
                ("PD tracking", Flight::Tracking),
            ] {
                rows.push((config, settings, policy, flight, threads));
            }
        }
    }
    for (config, settings, policy, flight, threads) in rows {
        // Only the batch step is timed (the policy's own time is left out).
        let mut res = [vec![], vec![]];
        for _ in 0..3 {
            for (k, shield) in [None, Some(settings)].into_iter().enumerate() {
                res[k].push(timed(&f, threads, shield, flight, steps, |_| {}));
            }
        }
        let (u, s) = (median(res[0].clone()), median(res[1].clone()));
        let threads = threads.map_or("all threads".to_string(), |t| format!("{t} thread"));
        println!(
            "throughput ({config}, {policy}, {threads}): unshielded {:.2} M vehicle-steps/s, \
             shielded {:.2} M/s, ratio {:.2} (shield {:.0} ns/vehicle-step)",
            1e-6 / u,
            1e-6 / s,
            u / s,
            (s - u) * 1e9
        );
    }
}

/// The verification's cost: 4096 vehicles among 8 spheres on one thread, unshielded, behind the
/// barrier QP alone (`verify = false`, the shield before verification) and behind the verified
/// default, in alternating runs (median of 3; only the step is timed); with the model steps the
/// verification flew per vehicle-step.
fn verification() {
    let f = testing::mid_air(testing::field(8, 8));
    let steps = 100;
    let d = ShieldSettings::default();
    let configs = [
        ("unshielded", None),
        ("QP only", Some(ShieldSettings { verify: false, ..d })),
        ("verified", Some(d)),
    ];
    for (policy, flight) in [
        ("random", Flight::Random),
        ("hover", Flight::Hover),
        ("PD tracking", Flight::Tracking),
    ] {
        let mut res = vec![vec![]; configs.len()];
        let mut model_steps = 0u64;
        let mut backup = 0u64;
        for _ in 0..3 {
            for (k, (_, shield)) in configs.iter().enumerate() {
                res[k].push(timed(&f, Some(1), *shield, flight, steps, |reports| {
                    if k == 2 {
                        for rep in reports {
                            model_steps += rep.shield.verify_steps as u64;
                            backup += (rep.shield.status == ShieldStatus::Backup) as u64;
                        }
                    }
                }));
            }
        }
        let t: Vec<f64> = res.into_iter().map(median).collect();
        let total = (3 * steps * VEHICLES) as f64;
        println!(
            "verification ({policy}, 1 thread): unshielded {:.2} µs, QP only {:.2} µs, verified \
             {:.2} µs per vehicle-step; verified / QP only = {:.1}; {:.1} model steps and {:.1} % \
             backup per vehicle-step",
            t[0] * 1e6,
            t[1] * 1e6,
            t[2] * 1e6,
            t[2] / t[1],
            model_steps as f64 / total,
            100.0 * backup as f64 / total
        );
    }
}

/// The robust shield's cost under the realistic preset: 1024 vehicles of fields of 1–8 spheres
/// (started as the env starts them) on one thread, unshielded and behind the default shield, in
/// alternating runs (median of 3; steps 10–60 timed, the batch step only); with the model steps
/// its verification flew per vehicle-step, by status and by the vehicle's drawn mass.
fn robust() {
    let f = EnvSettings {
        disturbance: DisturbanceSettings::realistic(),
        ..testing::field(1, 8)
    };
    let (n, steps, skip) = (1024, 60, 10);
    for (policy, flight) in [
        ("random", Flight::Random),
        ("PD tracking", Flight::Tracking),
    ] {
        let mut secs = [vec![], vec![]];
        // (Steps and model steps by status code, and steps, unavoidable steps and model steps
        // by drawn mass over the nominal one, in 5 % bins from 0.8.)
        let mut by_status = [(0u64, 0u64); 7];
        let mut by_mass = [(0u64, 0u64, 0u64); 8];
        for run in 0..3 {
            for (k, shield) in [None, Some(ShieldSettings::default())]
                .into_iter()
                .enumerate()
            {
                let mut r = Ready::seeded(&f, n, Some(1), shield);
                let mut rng = Rng::new(1);
                let mut acts = vec![0f32; n * 4];
                let mut t = 0.0;
                for step in 0..steps {
                    match flight {
                        Flight::Random => acts
                            .iter_mut()
                            .for_each(|a| *a = rng.range(-1.0, 1.0) as f32),
                        _ => pd_tracking_actions(&r.b, 16.0, 8.0, &mut acts),
                    }
                    let t0 = Instant::now();
                    r.step(&acts);
                    if step < skip {
                        continue;
                    }
                    t += t0.elapsed().as_secs_f64();
                    if k == 1 && run == 0 {
                        for (rep, v) in r.reports.iter().zip(r.b.vehicles()) {
                            let (st, m) = (rep.shield.status as usize, rep.shield.verify_steps);
                            by_status[st].0 += 1;
                            by_status[st].1 += u64::from(m);
                            let ratio = v.params.mass / v.base_params.mass;
                            let bin = ((ratio - 0.8) / 0.05).floor().clamp(0.0, 7.0) as usize;
                            by_mass[bin].0 += 1;
                            by_mass[bin].1 +=
                                u64::from(rep.shield.status == ShieldStatus::Unavoidable);
                            by_mass[bin].2 += u64::from(m);
                        }
                    }
                }
                secs[k].push(t / ((steps - skip) * n) as f64);
            }
        }
        let (u, s) = (median(secs[0].clone()), median(secs[1].clone()));
        let total: u64 = by_status.iter().map(|b| b.0).sum();
        let model_steps: u64 = by_status.iter().map(|b| b.1).sum();
        println!(
            "robust (realistic, {policy}, 1 thread): unshielded {:.2} µs, robust shield {:.2} µs \
             per vehicle-step, ratio {:.0}; {:.1} model steps per vehicle-step",
            u * 1e6,
            s * 1e6,
            s / u,
            model_steps as f64 / total.max(1) as f64
        );
        for (status, (c, m)) in ShieldStatus::ALL.iter().zip(by_status) {
            if c > 0 {
                println!(
                    "  {:>11}: {:5.1} % of the steps, {:5.1} % of the model steps ({:.0} per step)",
                    status.name(),
                    100.0 * c as f64 / total as f64,
                    100.0 * m as f64 / model_steps as f64,
                    m as f64 / c as f64
                );
            }
        }
        for (i, (c, unav, m)) in by_mass.iter().enumerate() {
            if *c > 0 {
                println!(
                    "  mass ×{:.2}–{:.2}: {:5.1} % of the steps, {:5.1} % of them unavoidable, {:.0} model steps per step",
                    0.8 + 0.05 * i as f64,
                    0.85 + 0.05 * i as f64,
                    100.0 * *c as f64 / total as f64,
                    100.0 * *unav as f64 / *c as f64,
                    *m as f64 / *c as f64
                );
            }
        }
    }
}

fn main() {
    let modes = BenchModes::from_args("throughput");
    let want = |m: &str| modes.want(m);
    if want("throughput") {
        throughput();
    }
    if want("batch") {
        batch_min();
    }
    if want("verification") {
        verification();
    }
    if want("robust") {
        robust();
    }
}
