//! Closed-loop and determinism tests of the MPC.

use quadshield::{
    Autoreset, Avoid, Batch, DisturbanceSettings, EnvSettings, Mpc, MpcController, MpcOutput,
    MpcSettings, MpcStatus, Obstacles, StepReport, INPUT_DIM, STATE_DIM,
};

fn batch(n: usize, obstacles: Obstacles, dr: f64) -> Batch {
    let settings = EnvSettings {
        obstacles,
        terminate_on_collision: false,
        disturbance: DisturbanceSettings {
            mass_error: dr,
            inertia_error: dr,
            ..Default::default()
        },
        // With errors, the MPC of these tests reads each vehicle's own parameters (the truth).
        privileged: dr > 0.0,
        ..EnvSettings::default()
    };
    Batch::new(settings, n, Autoreset::Disabled, None).unwrap()
}

struct Run {
    /// Tracking error after each step.
    errors: Vec<f64>,
    min_distance: f64,
    not_solved: u64,
}

fn closed_loop(settings: MpcSettings, obstacles: Obstacles, steps: usize) -> Run {
    let mut b = batch(1, obstacles, 0.0);
    let d = b.obs_dim();
    let mut obs = vec![0.0f32; d];
    b.reset(Some(&[0]), None, None, &mut obs).unwrap();
    let mut mpc = Mpc::new(settings, Some(1)).unwrap();
    let mut out = [MpcOutput::default()];
    let mut reports = [StepReport::default()];
    let mut fin = vec![0.0f32; d];
    let mut errors = Vec::new();
    let mut min_distance = f64::INFINITY;
    for _ in 0..steps {
        mpc.compute(&b, &mut out).unwrap();
        let a = out[0].action(&b.vehicles()[0].params);
        b.step(&a, &mut obs, &mut reports, &mut fin).unwrap();
        assert!(!reports[0].terminated, "terminated: {:?}", reports[0]);
        errors.push(reports[0].tracking_error);
        min_distance = min_distance.min(reports[0].min_distance);
    }
    Run {
        errors,
        min_distance,
        not_solved: mpc.stats().not_solved,
    }
}

/// Root mean square of the tracking error after the first 10 s (200 steps at 20 Hz).
fn rmse_after_10s(errors: &[f64]) -> f64 {
    let tail = &errors[200..];
    (tail.iter().map(|e| e * e).sum::<f64>() / tail.len() as f64).sqrt()
}

#[test]
fn preview_tracks_the_circle_better_than_point_tracking() {
    let preview = closed_loop(MpcSettings::preview(), Obstacles::Fixed(vec![]), 1000);
    let paper = closed_loop(MpcSettings::paper(), Obstacles::Fixed(vec![]), 1000);
    let (rp, rq) = (
        rmse_after_10s(&preview.errors),
        rmse_after_10s(&paper.errors),
    );
    println!("RMSE after 10 s: preview {rp:.3e} m, paper {rq:.5} m");
    assert_eq!(preview.not_solved, 0);
    assert_eq!(paper.not_solved, 0);
    assert!(rp < 0.02, "preview RMSE {rp}");
    assert!(rq > rp, "paper {rq} vs preview {rp}");
}

#[test]
fn unshielded_mpc_flies_through_the_papers_sphere() {
    // Paper Fig. 1: without the shield the tracking MPC enters the sphere (centre (0, 1, 2),
    // radius 0.5), in both modes.
    for settings in [MpcSettings::preview(), MpcSettings::paper()] {
        let mode = settings.mode;
        let run = closed_loop(settings, Obstacles::paper(), 1000);
        let to_centre = run.min_distance + 0.5;
        println!("{mode:?}: smallest distance to the sphere centre {to_centre:.3} m");
        assert!(to_centre < 0.5, "{mode:?}: {to_centre}");
    }
}

/// Random start states around the reference start (positions within ±0.5 m, tilted, moving).
fn random_states(n: usize, seed: u64) -> Vec<f64> {
    let mut s = seed;
    let mut rnd = move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    let mut out = Vec::with_capacity(n * STATE_DIM);
    for _ in 0..n {
        let mut x = [0.0; STATE_DIM];
        x[0] = 1.0 + 0.5 * rnd();
        x[1] = 0.5 * rnd();
        x[2] = 2.0 + 0.5 * rnd();
        x[3] = 1.0;
        for v in &mut x[4..7] {
            *v = 0.1 * rnd();
        }
        for v in &mut x[7..13] {
            *v = 0.5 * rnd();
        }
        out.extend_from_slice(&x);
    }
    out
}

fn run_batch(
    n: usize,
    dr: f64,
    threads: Option<usize>,
    settings: &MpcSettings,
    steps: usize,
) -> Vec<Vec<MpcOutput>> {
    let mut b = batch(n, Obstacles::Fixed(vec![]), dr);
    let d = b.obs_dim();
    let mut obs = vec![0.0f32; n * d];
    let seeds: Vec<u64> = (0..n as u64).collect();
    b.reset(Some(&seeds), Some(&random_states(n, 11)), None, &mut obs)
        .unwrap();
    let mut mpc = Mpc::new(settings.clone(), threads).unwrap();
    let mut out = vec![MpcOutput::default(); n];
    let mut reports = vec![StepReport::default(); n];
    let mut fin = vec![0.0f32; n * d];
    let mut all = Vec::new();
    for _ in 0..steps {
        mpc.compute(&b, &mut out).unwrap();
        let mut actions = Vec::with_capacity(n * INPUT_DIM);
        for (o, v) in out.iter().zip(b.vehicles()) {
            actions.extend_from_slice(&o.action(&v.params));
        }
        b.step(&actions, &mut obs, &mut reports, &mut fin).unwrap();
        all.push(out.clone());
    }
    all
}

#[test]
fn batch_matches_single_solves_for_any_thread_count() {
    for settings in [
        MpcSettings::preview(),
        MpcSettings {
            unconstrained_first: false,
            ..MpcSettings::paper()
        },
    ] {
        let n = 64;
        // Domain randomisation: every vehicle has its own mass and inertia.
        let one = run_batch(n, 0.2, Some(1), &settings, 3);
        let two = run_batch(n, 0.2, Some(2), &settings, 3);
        let global = run_batch(n, 0.2, None, &settings, 3);
        assert_eq!(one, two);
        assert_eq!(one, global);
        assert!(one.iter().flatten().all(|o| o.status == MpcStatus::Solved));
        assert!(one.iter().flatten().any(|o| o.used_clarabel));

        // The same vehicles solved one by one by a single controller.
        let mut b = batch(n, Obstacles::Fixed(vec![]), 0.2);
        let mut obs = vec![0.0f32; n * b.obs_dim()];
        let seeds: Vec<u64> = (0..n as u64).collect();
        b.reset(Some(&seeds), Some(&random_states(n, 11)), None, &mut obs)
            .unwrap();
        let s = b.settings().clone();
        let mut c = MpcController::new(settings.clone(), &s.params, s.dt).unwrap();
        let masses: Vec<f64> = b.vehicles().iter().map(|v| v.params.mass).collect();
        assert!(masses.windows(2).any(|w| w[0] != w[1]));
        for (i, v) in b.vehicles().iter().enumerate() {
            let o = c
                .solve(&v.state, &v.params, 0.0, &s.reference, &Avoid::NONE)
                .unwrap();
            assert_eq!(o, one[0][i], "vehicle {i}");
        }
    }
}

/// The measurements behind the preview defaults (`MpcSettings::preview`): run with
/// `cargo test -p quadshield --release --test mpc -- --ignored --nocapture`.
#[test]
#[ignore]
fn tune_preview() {
    let base = MpcSettings::preview();
    let mut cands: Vec<(&str, MpcSettings)> = vec![("default", base.clone())];
    for q_scale in [1e3, 1e5] {
        cands.push((
            "q_scale",
            MpcSettings {
                q_scale,
                ..base.clone()
            },
        ));
    }
    for horizon in [10usize, 40] {
        cands.push((
            "horizon",
            MpcSettings {
                horizon,
                ..base.clone()
            },
        ));
    }
    let mut q = base.q_diag;
    for v in &mut q[6..9] {
        *v = 1.0;
    }
    cands.push((
        "vel=1",
        MpcSettings {
            q_diag: q,
            ..base.clone()
        },
    ));
    let mut q = base.q_diag;
    for v in &mut q[3..6] {
        *v = 1.0;
    }
    cands.push((
        "att=1",
        MpcSettings {
            q_diag: q,
            ..base.clone()
        },
    ));
    let mut q = base.q_diag;
    for v in &mut q[9..12] {
        *v = 0.1;
    }
    cands.push((
        "rate=.1",
        MpcSettings {
            q_diag: q,
            ..base.clone()
        },
    ));
    for (name, s) in cands {
        let mut b = batch(1, Obstacles::Fixed(vec![]), 0.0);
        let d = b.obs_dim();
        let mut obs = vec![0.0f32; d];
        b.reset(Some(&[0]), None, None, &mut obs).unwrap();
        let mut mpc = Mpc::new(s.clone(), Some(1)).unwrap();
        let mut out = [MpcOutput::default()];
        let mut reports = [StepReport::default()];
        let mut fin = vec![0.0f32; d];
        let (mut tilt, mut rate, mut settle, mut sq, mut clar) = (0.0f64, 0.0f64, None, 0.0, 0);
        for k in 0..1000 {
            mpc.compute(&b, &mut out).unwrap();
            clar += usize::from(out[0].used_clarabel);
            let a = out[0].action(&b.vehicles()[0].params);
            b.step(&a, &mut obs, &mut reports, &mut fin).unwrap();
            let x = b.vehicles()[0].state;
            let r = quadshield::model::rotation(&x);
            tilt = tilt.max(r[(2, 2)].clamp(-1.0, 1.0).acos().to_degrees());
            rate = rate.max((x[10] * x[10] + x[11] * x[11] + x[12] * x[12]).sqrt());
            let e = reports[0].tracking_error;
            sq += e * e;
            if e > 0.02 {
                settle = None;
            } else if settle.is_none() {
                settle = Some(k);
            }
        }
        println!(
            "{name:10} N={:2} qs={:.0e}: rmse(all) {:.3} m, settled at step {:?}, max tilt {tilt:.1} deg, max rate {rate:.2} rad/s, clarabel {clar}/1000, not solved {}",
            s.horizon, s.q_scale, (sq / 1000.0f64).sqrt(), settle, mpc.stats().not_solved
        );
    }
}
