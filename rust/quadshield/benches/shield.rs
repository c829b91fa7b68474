//! Shield benchmark (manual harness): `cargo bench -p quadshield --bench shield [-- MODE]`.
//!
//! Modes (default `qp throughput long`):
//! - `qp`: the shield QPs of a random policy in fields of 8 spheres (with ground, ceiling, walls,
//!   tilt and rate rows) are recorded, then solved by the dense solver and by Clarabel, and the
//!   whole filter (build + solve + relaxation) is timed. Medians of repeated passes.
//! - `throughput`: a batch of vehicles stepped with and without the shield (same policy, same run;
//!   only the step is timed): uniform random actions, hover and PD tracking of the reference.
//! - `long`: at least 1 000 000 shielded vehicle-steps of a random policy in obstacle fields of 1
//!   to 8 spheres, with the collision and ground-contact counts (and the unshielded counts).
//! - `exp`: the measurement matrix behind the shield's design (module docs of `shield.rs`): shield
//!   variants × scenarios (random policy, PD tracking, paper scenario), counting unsafe events.
//!
//! Not in the default set (profiling aids for the shield's speed):
//! - `split`: where the shield's time goes on the states of the `throughput` run (random policy):
//!   the QP build alone, build + dense solve and the whole filter, median and fastest of 40
//!   passes; plus the build cost by barrier kind and the iteration counts of the infeasible and
//!   relaxed solves. `split-hover`: the same with a hover policy.
//! - `batch`: 4096 vehicles on one thread, with and without the shield in alternating blocks,
//!   hover and random policy (fastest block: a lower bound that is steadier than a median on a
//!   shared machine; for the random policy it favours the early, easier steps).
//! - `hot-one`: one QP built, solved and filtered 100 000 times, for instruction counts
//!   (`valgrind --tool=callgrind`).

use std::time::Instant;

use quadshield::rng::Rng;
use quadshield::shield::pd_tracking_actions;
use quadshield::*;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn field(count_min: usize, count_max: usize) -> EnvSettings {
    let mut f = EnvSettings::obstacle_field();
    f.obstacles = Obstacles::Random(ObstacleField {
        count_min,
        count_max,
        ..Default::default()
    });
    f
}

/// Fields of 8 spheres with the start amid them: the states of the speed benchmarks.
fn mid_air_field() -> EnvSettings {
    let mut f = field(8, 8);
    f.start_position = [1.0, 0.0, 2.0];
    f.start_noise = 0.3;
    f
}

/// A batch of `n` vehicles (seeds 0..n) after reset, with its step buffers.
struct Ready {
    b: Batch,
    obs: Vec<f32>,
    final_obs: Vec<f32>,
    reports: Vec<StepReport>,
}

impl Ready {
    fn new(
        f: &EnvSettings,
        n: usize,
        threads: Option<usize>,
        shield: Option<ShieldSettings>,
    ) -> Self {
        let mut b = Batch::new(f.clone(), n, Autoreset::NextStep, threads).unwrap();
        b.set_shield(shield).unwrap();
        let d = b.obs_dim();
        let mut obs = vec![0f32; n * d];
        b.reset(
            Some(&(0..n as u64).collect::<Vec<_>>()),
            None,
            None,
            &mut obs,
        )
        .unwrap();
        Ready {
            b,
            obs,
            final_obs: vec![0f32; n * d],
            reports: vec![StepReport::default(); n],
        }
    }

    fn step(&mut self, actions: &[f32]) {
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

#[derive(Default, Debug, Clone, Copy)]
struct Tally {
    steps: u64,
    collisions: u64,
    ground: u64,
    oob: u64,
    diverged: u64,
    intervened: u64,
    relaxed: u64,
    backup: u64,
    failed: u64,
    min_distance: f64,
    /// Largest tilt (deg) of the thrust axis over the run.
    max_tilt: f64,
}

impl Tally {
    fn line(&self, name: &str) {
        println!(
            "  {name:>11}: steps {:>8} collisions {:>4} ground {:>4} out {:>4} diverged {:>3} | \
             intervened {:>5.1}% relaxed {:>5.2}% backup {:>3} failed {:>3} | min distance {:.3} \
             max tilt {:.0}°",
            self.steps,
            self.collisions,
            self.ground,
            self.oob,
            self.diverged,
            100.0 * self.intervened as f64 / self.steps.max(1) as f64,
            100.0 * self.relaxed as f64 / self.steps.max(1) as f64,
            self.backup,
            self.failed,
            self.min_distance,
            self.max_tilt
        );
    }
}

#[derive(Clone, Copy)]
enum Policy {
    Random,
    Pd(f64, f64),
}

fn run(
    s: &EnvSettings,
    shield: Option<ShieldSettings>,
    n: usize,
    steps: usize,
    policy: Policy,
    seed: u64,
) -> Tally {
    let mut b = Batch::new(s.clone(), n, Autoreset::NextStep, None).unwrap();
    b.set_shield(shield).unwrap();
    let d = b.obs_dim();
    let (mut obs, mut fo) = (vec![0f32; n * d], vec![0f32; n * d]);
    let mut rep = vec![StepReport::default(); n];
    let seeds: Vec<u64> = (0..n as u64).map(|i| i + 100_000 * seed).collect();
    b.reset(Some(&seeds), None, None, &mut obs).unwrap();
    let mut acts = vec![0.0f32; n * 4];
    let mut rng = Rng::new(seed + 77);
    let mut t = Tally {
        min_distance: f64::INFINITY,
        ..Default::default()
    };
    for _ in 0..steps {
        match policy {
            Policy::Random => acts
                .iter_mut()
                .for_each(|a| *a = rng.range(-1.0, 1.0) as f32),
            Policy::Pd(kp, kd) => pd_tracking_actions(&b, kp, kd, &mut acts),
        }
        b.step(&acts, &mut obs, &mut rep, &mut fo).unwrap();
        for (r, v) in rep.iter().zip(b.vehicles()) {
            if r.was_reset {
                continue;
            }
            let nz = model::rotation(&v.state)[(2, 2)];
            if nz.is_finite() {
                t.max_tilt = t.max_tilt.max(nz.clamp(-1.0, 1.0).acos().to_degrees());
            }
            t.steps += 1;
            t.collisions += r.collision as u64;
            t.ground += r.ground_contact as u64;
            t.oob += r.out_of_bounds as u64;
            t.diverged += r.diverged as u64;
            t.intervened += r.shield.intervened as u64;
            t.relaxed += (r.shield.status == ShieldStatus::Relaxed) as u64;
            t.backup += (r.shield.status == ShieldStatus::Backup) as u64;
            t.failed += (r.shield.status == ShieldStatus::SolverFailed) as u64;
            t.min_distance = t.min_distance.min(r.min_distance);
        }
    }
    t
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
            "default, penalties 1e8/1e4",
            Some(ShieldSettings {
                slack_penalty: 1e8,
                attitude_slack_penalty: 1e4,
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
        ("default", Some(d)),
    ];
    let f = field(1, 8);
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

/// The QPs a random policy meets in fields of 8 spheres, started amid the spheres.
fn record_qps(shield: &Shield, n: usize, steps: usize) -> (EnvSettings, Vec<ShieldQp>) {
    let f = mid_air_field();
    let mut r = Ready::new(&f, n, Some(1), Some(*shield.settings()));
    let mut rng = Rng::new(5);
    let mut acts = vec![0f32; n * 4];
    let mut qps = Vec::new();
    for step in 0..steps {
        acts.iter_mut()
            .for_each(|a| *a = rng.range(-1.0, 1.0) as f32);
        if step % 5 == 4 {
            for (i, v) in r.b.vehicles().iter().enumerate() {
                let u: Input =
                    std::array::from_fn(|k| v.params.action_to_input(acts[4 * i + k] as f64));
                let mut qp = ShieldQp::new();
                shield.build_qp(
                    &v.params,
                    &World::of(&f, &v.obstacles),
                    &v.state,
                    &u,
                    &mut qp,
                );
                qps.push(qp);
            }
        }
        r.step(&acts);
    }
    (f, qps)
}

fn qp_bench() {
    let shield = Shield::new(ShieldSettings::default()).unwrap();
    let (f, mut qps) = record_qps(&shield, 1024, 100);
    let m = qps.len();
    let feasible = qps
        .iter_mut()
        .map(|q| (q.solve_dense().status == QpStatus::Solved) as usize)
        .sum::<usize>();
    let rows = qps.iter().map(|q| q.rows.len()).sum::<usize>() as f64 / m as f64;
    let mut hist = std::collections::BTreeMap::new();
    let mut total_it = 0;
    for q in qps.iter_mut() {
        let r = q.solve_dense();
        total_it += r.iterations;
        *hist
            .entry((r.status == QpStatus::Solved, r.iterations.min(30)))
            .or_insert(0) += 1;
    }
    println!(
        "qp: {m} shield QPs (8 spheres, ground, ceiling, walls, tilt, rates): {feasible} \
         feasible, {rows:.1} rows on average after presolve; dense iterations \
         (solved?, iterations) -> count: {hist:?}, mean {:.2}",
        total_it as f64 / m as f64
    );
    let (mut dense, mut clar, mut filt) = (vec![], vec![], vec![]);
    let mut acc = 0.0;
    let sub = 3000.min(m);
    for _ in 0..7 {
        let t = Instant::now();
        for q in qps.iter_mut() {
            acc += q.solve_dense().x[0];
        }
        dense.push(t.elapsed().as_nanos() as f64 / m as f64);
        let t = Instant::now();
        for q in &qps[..sub] {
            acc += q.solve_clarabel().x[0];
        }
        clar.push(t.elapsed().as_nanos() as f64 / sub as f64);
    }
    // The whole filter (build + solve + relaxed problem when infeasible) on recorded states.
    let mut b = Batch::new(f.clone(), 1024, Autoreset::NextStep, Some(1)).unwrap();
    b.set_shield(Some(*shield.settings())).unwrap();
    let d = b.obs_dim();
    let mut obs = vec![0f32; 1024 * d];
    b.reset(
        Some(&(0..1024u64).collect::<Vec<_>>()),
        None,
        None,
        &mut obs,
    )
    .unwrap();
    let cases: Vec<(State, QuadParams, Vec<Sphere>)> = b
        .vehicles()
        .iter()
        .map(|v| (v.state, v.params, v.obstacles.clone()))
        .collect();
    let mut rng = Rng::new(9);
    let noms: Vec<Input> = (0..cases.len())
        .map(|_| std::array::from_fn(|_| shield_params().action_to_input(rng.range(-1.0, 1.0))))
        .collect();
    for _ in 0..7 {
        let t = Instant::now();
        for ((x, p, sp), u) in cases.iter().zip(&noms) {
            let (v, r) = shield.filter(p, &World::of(&f, sp), x, u);
            acc += v[0] + r.slack;
        }
        filt.push(t.elapsed().as_nanos() as f64 / cases.len() as f64);
    }
    let (dm, cm) = (median(dense), median(clar));
    println!(
        "qp: dense {dm:.0} ns/QP, Clarabel {cm:.0} ns/QP (same QPs), Clarabel/dense = {:.0}; \
         full filter (build + solve) {:.0} ns/vehicle-step [{acc:.1}]",
        cm / dm,
        median(filt)
    );
}

/// The speed target's configuration: 8 spheres (the field's), the ground and the tilt limit;
/// the default adds the ceiling, the walls and the rate rows.
fn issue_settings() -> ShieldSettings {
    ShieldSettings {
        ceiling: false,
        walls: false,
        rate_max: None,
        yaw_rate_max: None,
        ..ShieldSettings::default()
    }
}

/// Where the shield's time goes on the states of the `throughput` run (1 thread), for the
/// default settings and the issue's: the QP build alone, build + dense solve, the whole filter
/// (with relaxation), and the filter as it was before unreachable rows skipped the hard solve,
/// per vehicle-step; the hot-loop and build-part breakdowns for the default settings.
fn split(hover: bool) {
    for (config, settings) in [
        ("default", ShieldSettings::default()),
        ("spheres + ground + tilt", issue_settings()),
    ] {
        split_config(hover, config, settings, config == "default");
    }
}

fn split_config(hover: bool, config: &str, settings: ShieldSettings, breakdown: bool) {
    let f = mid_air_field();
    let shield = Shield::new(settings).unwrap();
    let n = 4096;
    let mut r = Ready::new(&f, n, Some(1), Some(*shield.settings()));
    let mut rng = Rng::new(1);
    let mut acts = vec![0f32; n * 4];
    let mut cases: Vec<(State, QuadParams, Vec<Sphere>, Input)> = Vec::new();
    for step in 0..200 {
        if hover {
            let h = QuadParams::default().input_to_action(QuadParams::default().hover_input());
            acts.iter_mut().for_each(|a| *a = h as f32);
        } else {
            acts.iter_mut()
                .for_each(|a| *a = rng.range(-1.0, 1.0) as f32);
        }
        if step % 40 == 20 {
            for (i, v) in r.b.vehicles().iter().enumerate() {
                let u: Input =
                    std::array::from_fn(|k| v.params.action_to_input(acts[4 * i + k] as f64));
                cases.push((v.state, v.params, v.obstacles.clone(), u));
            }
        }
        r.step(&acts);
    }
    // Hot loop: the same QP solved again and again (no memory traffic), by iteration count.
    if breakdown {
        let mut qp = ShieldQp::new();
        let mut seen = std::collections::BTreeSet::new();
        for (x, p, sp, u) in &cases {
            shield.build_qp(p, &World::of(&f, sp), x, u, &mut qp);
            let r = qp.solve_dense();
            if r.status != QpStatus::Solved || !seen.insert(r.iterations) || r.iterations > 5 {
                continue;
            }
            let reps = 200_000;
            let t = Instant::now();
            let mut a = 0.0;
            for _ in 0..reps {
                a += qp.solve_dense().x[0];
            }
            let ns = t.elapsed().as_nanos() as f64 / reps as f64;
            let t = Instant::now();
            for _ in 0..reps {
                shield.build_qp(p, &World::of(&f, sp), x, u, &mut qp);
                a += qp.rows.rhs(0);
            }
            let nb = t.elapsed().as_nanos() as f64 / reps as f64;
            println!(
                "hot: {} rows, {} iterations: solve {ns:.0} ns, build {nb:.0} ns [{a:.1}]",
                qp.rows.len(),
                r.iterations
            );
        }
    }
    // Build cost by part (hot, one state): no barriers, then each kind added.
    if breakdown {
        let (x, p, sp, u) = &cases[7];
        let none = ShieldSettings {
            ground: false,
            ceiling: false,
            walls: false,
            tilt_max: None,
            rate_max: None,
            yaw_rate_max: None,
            ..ShieldSettings::default()
        };
        let variants = [
            ("kinematics only", none, 0),
            ("8 spheres", none, 8),
            (
                "+ ground, ceiling",
                ShieldSettings {
                    ground: true,
                    ceiling: true,
                    ..none
                },
                8,
            ),
            (
                "+ walls",
                ShieldSettings {
                    ground: true,
                    ceiling: true,
                    walls: true,
                    ..none
                },
                8,
            ),
            (
                "+ tilt",
                ShieldSettings {
                    rate_max: None,
                    yaw_rate_max: None,
                    ..ShieldSettings::default()
                },
                8,
            ),
            ("default", ShieldSettings::default(), 8),
        ];
        let mut qp = ShieldQp::new();
        for (name, set, k) in variants {
            let sh = Shield::new(set).unwrap();
            let reps = 300_000;
            let mut a = 0.0;
            let w = World::of(&f, &sp[..k]);
            let mut best = f64::INFINITY;
            for _ in 0..5 {
                let t = Instant::now();
                for _ in 0..reps {
                    sh.build_qp(p, &w, x, u, &mut qp);
                    a += qp.barrier_min;
                }
                best = best.min(t.elapsed().as_nanos() as f64 / reps as f64);
            }
            println!(
                "build part: {name}: {best:.0} ns ({} rows) [{a:.1}]",
                qp.rows.len()
            );
        }
    }
    let m = cases.len() as f64;
    let mut qp = ShieldQp::new();
    let (mut tb, mut ts, mut tf, mut to) = (vec![], vec![], vec![], vec![]);
    let (rp, ra) = (settings.slack_penalty, settings.attitude_slack_penalty);
    let mut unreachable = 0usize;
    let mut acc = 0.0;
    let mut stats = [0usize; 4];
    for _ in 0..40 {
        let t = Instant::now();
        for (x, p, sp, u) in &cases {
            shield.build_qp(p, &World::of(&f, sp), x, u, &mut qp);
            acc += qp.rows.len() as f64;
        }
        tb.push(t.elapsed().as_nanos() as f64 / m);
        let t = Instant::now();
        for (x, p, sp, u) in &cases {
            shield.build_qp(p, &World::of(&f, sp), x, u, &mut qp);
            let r = qp.solve_dense();
            acc += r.x[0];
            stats[0] += r.iterations;
            stats[1] += (r.status != QpStatus::Solved) as usize;
        }
        ts.push(t.elapsed().as_nanos() as f64 / m);
        let t = Instant::now();
        for (x, p, sp, u) in &cases {
            let (v, r) = shield.filter(p, &World::of(&f, sp), x, u);
            acc += v[0] + r.slack;
        }
        tf.push(t.elapsed().as_nanos() as f64 / m);
        // The filter's path before the shortcut: the hard solve always, then the relaxed one
        // from its active set (same settings; no clipping or report).
        let t = Instant::now();
        for (x, p, sp, u) in &cases {
            shield.build_qp(p, &World::of(&f, sp), x, u, &mut qp);
            unreachable += qp.unreachable_row.is_some() as usize;
            let h = qp.solve_dense();
            acc += if h.status == QpStatus::Solved {
                h.x[0]
            } else {
                qp.solve_relaxed(ShieldSolver::Dense, rp, ra, &h.active_set[..h.active])
                    .0[0]
            };
        }
        to.push(t.elapsed().as_nanos() as f64 / m);
    }
    let mut comp = std::collections::BTreeMap::new();
    for (x, p, sp, u) in &cases {
        shield.build_qp(p, &World::of(&f, sp), x, u, &mut qp);
        stats[2] += qp.rows.len();
        let r = qp.solve_dense();
        let m = qp.rows.len();
        let nrate = 6.min(m);
        let mut key = [0u8; 4];
        for &c in &r.active_set[..r.active] {
            let cat = if c >= m {
                3
            } else if c >= m - nrate {
                2
            } else if c < qp.position_rows {
                0
            } else {
                1
            };
            key[cat] += 1;
        }
        *comp
            .entry((r.status == QpStatus::Solved, key))
            .or_insert(0usize) += 1;
    }
    // Iterations of the relaxed solves: cold, and started as the filter starts them (from the
    // unreachable row, or from the hard solve's active set); which kind of row is unreachable.
    let (mut hh, mut rh, mut wh) = (
        std::collections::BTreeMap::new(),
        std::collections::BTreeMap::new(),
        std::collections::BTreeMap::new(),
    );
    let mut unreachable_kind = [0usize; 2];
    for (x, p, sp, u) in &cases {
        shield.build_qp(p, &World::of(&f, sp), x, u, &mut qp);
        let h = qp.solve_dense();
        if h.status == QpStatus::Solved {
            continue;
        }
        *hh.entry(h.iterations).or_insert(0usize) += 1;
        let corner = qp.unreachable_start();
        let hard_start = match qp.unreachable_row {
            Some(j) => {
                unreachable_kind[(j >= qp.position_rows) as usize] += 1;
                &corner.0[..corner.1]
            }
            None => &h.active_set[..h.active],
        };
        let (start, k) = qp.relaxed_start(hard_start);
        let (x0, lo, hi) = qp.relaxed_problem(rp, ra);
        let rows = qp.relaxed_rows().clone();
        let r = DenseQp::<6>::refined().solve(&x0, &rows, &lo, &hi);
        *rh.entry((r.status == QpStatus::Solved, r.iterations))
            .or_insert(0usize) += 1;
        let r = DenseQp::<6>::refined().solve_from(&x0, &rows, &lo, &hi, &start[..k]);
        *wh.entry((r.status == QpStatus::Solved, r.iterations))
            .or_insert(0usize) += 1;
    }
    println!(
        "infeasible hard iterations -> count {hh:?}\nrelaxed cold (solved, iterations) -> count \
         {rh:?}\nrelaxed as started by the filter -> count {wh:?}\nunreachable rows: {} position, \
         {} attitude",
        unreachable_kind[0], unreachable_kind[1]
    );
    println!(
        "split ({config}, {} cases, median [fastest] of 40 passes): build {:.0} [{:.0}] ns, \
         build + dense solve {:.0} [{:.0}] ns, whole filter {:.0} [{:.0}] ns, without the \
         unreachable-row shortcut {:.0} [{:.0}] ns per vehicle-step; {:.2} rows, {:.2} \
         iterations, {:.1}% infeasible, {:.1}% with an unreachable row [{acc:.1}]",
        cases.len(),
        median(tb.clone()),
        tb.iter().cloned().fold(f64::INFINITY, f64::min),
        median(ts.clone()),
        ts.iter().cloned().fold(f64::INFINITY, f64::min),
        median(tf.clone()),
        tf.iter().cloned().fold(f64::INFINITY, f64::min),
        median(to.clone()),
        to.iter().cloned().fold(f64::INFINITY, f64::min),
        stats[2] as f64 / m,
        stats[0] as f64 / (40.0 * m),
        100.0 * stats[1] as f64 / (40.0 * m),
        100.0 * unreachable as f64 / (40.0 * m)
    );
}

/// Batches of 4096 vehicles on one thread, fastest of 20 blocks of 20 steps (a steadier figure
/// on a shared machine than a median): hover and random policy, with and without the shield.
fn batch_min() {
    let f = mid_air_field();
    let n = 4096;
    let hv = QuadParams::default().input_to_action(QuadParams::default().hover_input());
    for hover in [true, false] {
        // Both batches step in alternating blocks, so that both meet the same machine load.
        let mut batches: Vec<_> = [None, Some(ShieldSettings::default())]
            .into_iter()
            .map(|shield| (Ready::new(&f, n, Some(1), shield), Rng::new(1)))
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

/// 100 000 builds and solves of one recorded QP (for instruction-count profiling).
fn hot_one() {
    let f = mid_air_field();
    let shield = Shield::new(ShieldSettings::default()).unwrap();
    let r = Ready::new(&f, 64, Some(1), Some(*shield.settings()));
    let b = &r.b;
    let v = &b.vehicles()[3];
    let u = [0.3, 1.9, 0.2, 1.4];
    let mut qp = ShieldQp::new();
    let w = World::of(&f, &v.obstacles);
    let mut a = 0.0;
    for _ in 0..100_000 {
        shield.build_qp(&v.params, &w, &v.state, &u, &mut qp);
        a += qp.solve_dense().x[0];
    }
    let hv = [v.params.hover_input(); 4];
    for _ in 0..100_000 {
        let (u, r) = shield.filter(&v.params, &w, &v.state, &hv);
        a += u[0] + r.correction;
    }
    println!("hot one: {} rows [{a:.1}]", qp.rows.len());
}

fn shield_params() -> QuadParams {
    QuadParams::default()
}

/// What the throughput rows fly: a hover command, uniform noise, or PD tracking of the
/// reference (a controller that flies; a learned policy lies between hover and noise).
#[derive(Clone, Copy)]
enum Flight {
    Hover,
    Random,
    Tracking,
}

fn throughput() {
    let f = mid_air_field();
    let n = 4096;
    let steps = 200;
    let (issue, default) = (issue_settings(), ShieldSettings::default());
    let h = QuadParams::default().input_to_action(QuadParams::default().hover_input());
    let mut rows = vec![];
    for threads in [Some(1), None] {
        for (config, settings) in [("default", default), ("spheres + ground + tilt", issue)] {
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
                let mut r = Ready::new(&f, n, threads, shield);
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
                }
                res[k].push(secs / (steps * n) as f64);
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

fn long() {
    let f = field(1, 8);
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

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .collect();
    let all = args.is_empty();
    let want = |m: &str| all || args.iter().any(|a| a == m);
    if want("qp") {
        qp_bench();
    }
    if args.iter().any(|a| a == "split") {
        split(false);
    }
    if args.iter().any(|a| a == "hot-one") {
        hot_one();
    }
    if args.iter().any(|a| a == "batch") {
        batch_min();
    }
    if args.iter().any(|a| a == "split-hover") {
        split(true);
    }
    if want("throughput") {
        throughput();
    }
    if want("long") {
        long();
    }
    if args.iter().any(|a| a == "exp") {
        exp();
    }
}
