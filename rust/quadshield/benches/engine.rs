//! Engine throughput without Python: median time of `Batch::step` per vehicle-step.
//! Run: `cargo bench -p quadshield --bench engine`.

use std::time::Instant;

use quadshield::{Autoreset, Batch, DisturbanceSettings, EnvSettings, Obstacles, StepReport};

fn lcg(state: &mut u64) -> f32 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*state >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn main() {
    let rk4 = {
        let p = quadshield::QuadParams::default();
        let mut x = quadshield::model::state_at_rest([0.0, 0.0, 1.0]);
        let u = [1.3, 1.2, 1.25, 1.22];
        let reps = 2_000_000;
        let t = Instant::now();
        for _ in 0..reps {
            x = quadshield::model::step(&p, std::hint::black_box(&x), &u, 0.05, 1);
        }
        std::hint::black_box(x);
        t.elapsed().as_secs_f64() / reps as f64
    };
    println!(
        "one RK4 control step (latency, one chain): {:.1} ns",
        rk4 * 1e9
    );
    {
        let p = quadshield::QuadParams::default();
        let n = 4096;
        let mut xs = vec![quadshield::model::state_at_rest([0.0, 0.0, 1.0]); n];
        let u = [1.3, 1.2, 1.25, 1.22];
        let reps = 300;
        let t = Instant::now();
        for _ in 0..reps {
            for x in xs.iter_mut() {
                *x = quadshield::model::step(&p, std::hint::black_box(x), &u, 0.05, 1);
            }
        }
        let scalar = t.elapsed().as_secs_f64() / (reps * n) as f64;
        let us = [u; 4];
        let t = Instant::now();
        for _ in 0..reps {
            for c in xs.chunks_exact_mut(4) {
                let out = quadshield::model::step_lanes(
                    [&p; 4],
                    [&c[0], &c[1], &c[2], &c[3]],
                    std::hint::black_box(&us),
                    0.05,
                    1,
                );
                c.copy_from_slice(&out);
            }
        }
        let lanes = t.elapsed().as_secs_f64() / (reps * n) as f64;
        println!(
            "RK4 over 4096 vehicles: scalar {:.1} ns, 4 lanes {:.1} ns per vehicle",
            scalar * 1e9,
            lanes * 1e9
        );
    }
    for (threads, n) in [(Some(1), 4096), (None, 4096), (None, 1024), (Some(1), 1)] {
        let settings = EnvSettings {
            obstacles: Obstacles::paper(),
            terminate_on_collision: false,
            ..EnvSettings::default()
        };
        let mut batch = Batch::new(settings, n, Autoreset::NextStep, threads).unwrap();
        let d = batch.obs_dim();
        let mut obs = vec![0.0f32; n * d];
        let mut fin = vec![0.0f32; n * d];
        let mut reports = vec![StepReport::default(); n];
        batch.reset(None, None, None, &mut obs).unwrap();
        let mut s = 1u64;
        let actions: Vec<f32> = (0..n * 4).map(|_| lcg(&mut s)).collect();
        let reps = (4_000_000 / n).max(10);
        let mut samples = Vec::new();
        for _ in 0..15 {
            let t = Instant::now();
            for _ in 0..reps / 15 + 1 {
                batch
                    .step(&actions, &mut obs, &mut reports, &mut fin)
                    .unwrap();
            }
            samples.push(t.elapsed().as_secs_f64() / ((reps / 15 + 1) * n) as f64);
        }
        let m = median(samples);
        println!(
            "N = {n:5}, threads = {:>6}: {:.1} ns per vehicle-step, {:.3e} vehicle-steps/s",
            threads.map_or("global".to_string(), |t| t.to_string()),
            m * 1e9,
            1.0 / m
        );
    }
    // The plant's effects: the realistic preset against the plain engine, interleaved rounds
    // in the same run (N = 4096, no shield).
    for threads in [Some(1), None] {
        let n = 4096;
        let make = |d: DisturbanceSettings| {
            let settings = EnvSettings {
                obstacles: Obstacles::paper(),
                terminate_on_collision: false,
                start_position: [1.0, 0.0, 2.0],
                disturbance: d,
                ..EnvSettings::default()
            };
            let mut b = Batch::new(settings, n, Autoreset::NextStep, threads).unwrap();
            let mut obs = vec![0.0f32; n * b.obs_dim()];
            b.reset(None, None, None, &mut obs).unwrap();
            b
        };
        let mut batches = [
            make(DisturbanceSettings::default()),
            make(DisturbanceSettings::realistic()),
        ];
        let d = batches[0].obs_dim();
        let (mut obs, mut fin) = (vec![0.0f32; n * d], vec![0.0f32; n * d]);
        let mut reports = vec![StepReport::default(); n];
        let mut s = 1u64;
        // Hover-ish actions keep the vehicles flying for the whole measurement.
        let actions: Vec<f32> = (0..n * 4).map(|_| 0.05 * lcg(&mut s) - 0.5).collect();
        let mut samples = [Vec::new(), Vec::new()];
        let reps = 40;
        for _ in 0..15 {
            for (b, out) in batches.iter_mut().zip(samples.iter_mut()) {
                let t = Instant::now();
                for _ in 0..reps {
                    b.step(&actions, &mut obs, &mut reports, &mut fin).unwrap();
                }
                out.push(t.elapsed().as_secs_f64() / (reps * n) as f64);
            }
        }
        let [plain, realistic] = samples.map(median);
        println!(
            "disturbance, N = {n}, threads = {:>6}: plain {:.1} ns, realistic {:.1} ns per \
             vehicle-step: realistic keeps {:.2} of the plain throughput",
            threads.map_or("global".to_string(), |t| t.to_string()),
            plain * 1e9,
            realistic * 1e9,
            plain / realistic
        );
    }
}
