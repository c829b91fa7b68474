//! Manual timing of the MPC (no harness): `cargo bench -p quadshield --bench mpc`.
//!
//! For both modes and horizons 20 and 50 it prints:
//! - the median wall time of one solve (one vehicle, one thread) over a closed loop of 200 steps
//!   on the paper circle from the paper's start (on the ground, 2 m below the reference, with a
//!   0.1 m seeded offset), for the default controller (unconstrained optimum when it satisfies the
//!   limits, else Clarabel) and for Clarabel at every step, with Clarabel's mean iterations;
//! - the throughput of 64 such vehicles, on one thread and on all of rayon's threads;
//! - Clarabel on 300 random far-off states (up to 3 m away, tilted, moving, spinning): mean
//!   iterations, solves that did not end `Solved`, median time.

use std::time::Instant;

use quadshield::{
    Autoreset, Avoid, Batch, CircleReference, EnvSettings, Mpc, MpcController, MpcMode, MpcOutput,
    MpcSettings, Obstacles, QuadParams, StepReport, STATE_DIM,
};

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn env(n: usize) -> Batch {
    let s = EnvSettings {
        obstacles: Obstacles::Fixed(vec![]),
        terminate_on_collision: false,
        start_noise: 0.1,
        ..EnvSettings::default()
    };
    let mut b = Batch::new(s, n, Autoreset::Disabled, Some(1)).unwrap();
    let mut obs = vec![0.0f32; n * b.obs_dim()];
    let seeds: Vec<u64> = (0..n as u64).collect();
    b.reset(Some(&seeds), None, None, &mut obs).unwrap();
    b
}

fn step(b: &mut Batch, out: &[MpcOutput]) {
    let n = b.len();
    let d = b.obs_dim();
    let mut actions = Vec::with_capacity(4 * n);
    for (o, v) in out.iter().zip(b.vehicles()) {
        actions.extend_from_slice(&o.action(&v.params));
    }
    let mut obs = vec![0.0f32; n * d];
    let mut fin = vec![0.0f32; n * d];
    let mut rep = vec![StepReport::default(); n];
    b.step(&actions, &mut obs, &mut rep, &mut fin).unwrap();
}

/// (median s per solve, mean Clarabel iterations over the solves that ran it, share that ran it)
fn single(settings: MpcSettings, steps: usize) -> (f64, f64, f64) {
    let mut b = env(1);
    let s = b.settings().clone();
    let mut c = MpcController::new(settings, &s.params, s.dt).unwrap();
    let mut times = Vec::with_capacity(steps);
    let (mut iters, mut ran) = (0u64, 0u64);
    for _ in 0..steps {
        let v = &b.vehicles()[0];
        let t = v.steps as f64 * s.dt;
        let t0 = Instant::now();
        let o = c
            .solve(&v.state, &v.params, t, &s.reference, &Avoid::NONE)
            .unwrap();
        times.push(t0.elapsed().as_secs_f64());
        iters += o.iterations as u64;
        ran += u64::from(o.used_clarabel);
        step(&mut b, &[o]);
    }
    assert_eq!(c.stats().not_solved, 0);
    (
        median(&mut times),
        iters as f64 / ran.max(1) as f64,
        ran as f64 / steps as f64,
    )
}

/// Vehicle-steps per second over `steps` closed-loop steps of `n` vehicles.
fn batched(settings: MpcSettings, n: usize, threads: Option<usize>, steps: usize) -> f64 {
    let mut b = env(n);
    let mut mpc = Mpc::new(settings, threads).unwrap();
    let mut out = vec![MpcOutput::default(); n];
    mpc.compute(&b, &mut out).unwrap(); // builds the solvers
    let mut total = 0.0;
    for _ in 0..steps {
        let t0 = Instant::now();
        mpc.compute(&b, &mut out).unwrap();
        total += t0.elapsed().as_secs_f64();
        step(&mut b, &out);
    }
    (n * steps) as f64 / total
}

/// (mean iterations, not solved, median s) of Clarabel on random far-off states.
fn far_off(settings: MpcSettings, count: usize) -> (f64, u64, f64) {
    let p = QuadParams::default();
    let r = CircleReference::default();
    let mut c = MpcController::new(settings, &p, 0.05).unwrap();
    let mut seed = 12345u64;
    let mut rnd = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    let (mut iters, mut times) = (0u64, Vec::with_capacity(count));
    for _ in 0..count {
        let mut x = [0.0; STATE_DIM];
        for v in &mut x[0..3] {
            *v = 3.0 * rnd();
        }
        x[2] += 3.0;
        x[3] = 1.0;
        for v in &mut x[4..7] {
            *v = 0.5 * rnd();
        }
        quadshield::model::normalize_quaternion(&mut x);
        for v in &mut x[7..10] {
            *v = 2.0 * rnd();
        }
        for v in &mut x[10..13] {
            *v = 3.0 * rnd();
        }
        let t = 25.0 * (rnd() + 1.0);
        let t0 = Instant::now();
        let o = c.solve(&x, &p, t, &r, &Avoid::NONE).unwrap();
        times.push(t0.elapsed().as_secs_f64());
        iters += o.iterations as u64;
    }
    (
        iters as f64 / count as f64,
        c.stats().not_solved,
        median(&mut times),
    )
}

fn main() {
    let steps = 200;
    println!(
        "MPC bench: closed loop of {steps} steps from the paper's start; {} rayon threads",
        rayon::current_num_threads()
    );
    for mode in [MpcMode::Preview, MpcMode::Paper] {
        for horizon in [20usize, 50] {
            let s = MpcSettings {
                horizon,
                ..MpcSettings::for_mode(mode)
            };
            let c = MpcSettings {
                unconstrained_first: false,
                ..s.clone()
            };
            let (med, _, share) = single(s.clone(), steps);
            let (med_c, it, _) = single(c.clone(), steps);
            println!(
                "{mode:?} N={horizon}: one vehicle, one thread, median per solve: default {:.4} ms \
                 (Clarabel on {:.0}% of steps), Clarabel every step {:.3} ms ({it:.1} iterations)",
                med * 1e3,
                share * 100.0,
                med_c * 1e3
            );
            for (label, settings) in [("default", &s), ("Clarabel every step", &c)] {
                let t1 = batched(settings.clone(), 64, Some(1), steps / 4);
                let tn = batched(settings.clone(), 64, None, steps / 4);
                println!(
                    "    64 vehicles, first {} steps, {label}: {t1:.0} vehicle-steps/s on 1 \
                     thread, {tn:.0} on {} threads",
                    steps / 4,
                    rayon::current_num_threads()
                );
            }
            let (it, bad, med) = far_off(c, 300);
            println!(
                "    300 far-off states, Clarabel: {it:.1} iterations, {bad} not solved, median \
                 {:.3} ms",
                med * 1e3
            );
        }
    }
}
