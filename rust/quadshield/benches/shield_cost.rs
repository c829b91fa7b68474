//! The cost of the shield's QP layer per vehicle-step (manual harness):
//! `cargo bench -p quadshield --bench shield_cost [-- MODE...]`. Every mode runs the barrier QP
//! without the verification (`verify = false`, [`qp_layer`]); the verification's own cost is
//! `--bench shield_throughput -- verification`.
//!
//! Modes (default `qp`):
//! - `qp`: the shield QPs of a random policy in fields of 8 spheres (with ground, ceiling, walls,
//!   tilt and rate rows) are recorded, then solved by the dense solver and by Clarabel, and the
//!   whole filter (build + solve + relaxation) is timed. Medians of repeated passes.
//! - `split`: where the shield's time goes on the states of a random policy among 8 spheres:
//!   the QP build alone, build + dense solve and the whole filter, median and fastest of 40
//!   passes, for the default settings and for 8 spheres + ground + tilt; plus the build cost by
//!   barrier kind and the iteration counts of the infeasible and relaxed solves. `split-hover`:
//!   the same with a hover policy.
//! - `hot-one`: one QP built, solved and filtered 100 000 times, for instruction counts
//!   (`valgrind --tool=callgrind`).

use std::time::Instant;

use quadshield::qp::{DenseQp, QpStatus};
use quadshield::shield::{ShieldMemory, RELAXED_DIM, SLACKS};
use quadshield::testing::{self, median, BenchModes, Ready, ShieldQp};
use quadshield::*;

/// The QPs a random policy meets in fields of 8 spheres, started amid the spheres.
fn record_qps(shield: &Shield, n: usize, steps: usize) -> (EnvSettings, Vec<ShieldQp>) {
    let f = testing::mid_air(testing::field(8, 8));
    let mut r = Ready::seeded(&f, n, Some(1), Some(*shield.settings()));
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
                shield.row_builder().build(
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

/// The default shield's QP layer alone: `settings` without the verification.
fn qp_layer(settings: ShieldSettings) -> ShieldSettings {
    ShieldSettings {
        verify: false,
        ..settings
    }
}

fn qp_bench() {
    let shield = Shield::new(qp_layer(ShieldSettings::default())).unwrap();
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
        .map(|_| {
            std::array::from_fn(|_| QuadParams::default().action_to_input(rng.range(-1.0, 1.0)))
        })
        .collect();
    for _ in 0..7 {
        let t = Instant::now();
        for ((x, p, sp), u) in cases.iter().zip(&noms) {
            let (v, r) = shield.filter(p, &World::of(&f, sp), x, u, &mut ShieldMemory::default());
            acc += v[0] + r.slacks[0];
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

/// Where the shield's time goes on the states of the `throughput` run (1 thread), for the
/// default settings and 8 spheres + ground + tilt: the QP build alone, build + dense solve, the whole filter
/// (with relaxation), and the filter as it was before unreachable rows skipped the hard solve,
/// per vehicle-step; the hot-loop and build-part breakdowns for the default settings.
fn split(hover: bool) {
    for (config, settings) in [
        ("default", ShieldSettings::default()),
        ("spheres + ground + tilt", testing::spheres_ground_tilt()),
    ] {
        split_config(hover, config, qp_layer(settings), config == "default");
    }
}

fn split_config(hover: bool, config: &str, settings: ShieldSettings, breakdown: bool) {
    let f = testing::mid_air(testing::field(8, 8));
    let shield = Shield::new(settings).unwrap();
    let n = 4096;
    let mut r = Ready::seeded(&f, n, Some(1), Some(*shield.settings()));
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
            shield
                .row_builder()
                .build(p, &World::of(&f, sp), x, u, &mut qp);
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
                shield
                    .row_builder()
                    .build(p, &World::of(&f, sp), x, u, &mut qp);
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
        let none = testing::obstacle_rows_only();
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
                    sh.row_builder().build(p, &w, x, u, &mut qp);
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
    let penalties = shield::RowClass::penalties(&settings);
    let mut unreachable = 0usize;
    let mut acc = 0.0;
    let mut stats = [0usize; 4];
    for _ in 0..40 {
        let t = Instant::now();
        for (x, p, sp, u) in &cases {
            shield
                .row_builder()
                .build(p, &World::of(&f, sp), x, u, &mut qp);
            acc += qp.rows.len() as f64;
        }
        tb.push(t.elapsed().as_nanos() as f64 / m);
        let t = Instant::now();
        for (x, p, sp, u) in &cases {
            shield
                .row_builder()
                .build(p, &World::of(&f, sp), x, u, &mut qp);
            let r = qp.solve_dense();
            acc += r.x[0];
            stats[0] += r.iterations;
            stats[1] += (r.status != QpStatus::Solved) as usize;
        }
        ts.push(t.elapsed().as_nanos() as f64 / m);
        let t = Instant::now();
        for (x, p, sp, u) in &cases {
            let (v, r) = shield.filter(p, &World::of(&f, sp), x, u, &mut ShieldMemory::default());
            acc += v[0] + r.slacks[0];
        }
        tf.push(t.elapsed().as_nanos() as f64 / m);
        // The filter's path before the shortcut: the hard solve always, then the relaxed one
        // from its active set (same settings; no clipping or report).
        let t = Instant::now();
        for (x, p, sp, u) in &cases {
            shield
                .row_builder()
                .build(p, &World::of(&f, sp), x, u, &mut qp);
            unreachable += qp.unreachable_row.is_some() as usize;
            let h = qp.solve_dense();
            acc += if h.status == QpStatus::Solved {
                h.x[0]
            } else {
                qp.solve_relaxed(ShieldSolver::Dense, &penalties, &h.active_set[..h.active])
                    .0[0]
            };
        }
        to.push(t.elapsed().as_nanos() as f64 / m);
    }
    for (x, p, sp, u) in &cases {
        shield
            .row_builder()
            .build(p, &World::of(&f, sp), x, u, &mut qp);
        stats[2] += qp.rows.len();
    }
    // Iterations of the relaxed solves: cold, and started as the filter starts them (from the
    // unreachable row, or from the hard solve's active set); which kind of row is unreachable.
    let (mut hh, mut rh, mut wh) = (
        std::collections::BTreeMap::new(),
        std::collections::BTreeMap::new(),
        std::collections::BTreeMap::new(),
    );
    let mut unreachable_kind = [0usize; SLACKS];
    for (x, p, sp, u) in &cases {
        shield
            .row_builder()
            .build(p, &World::of(&f, sp), x, u, &mut qp);
        let h = qp.solve_dense();
        if h.status == QpStatus::Solved {
            continue;
        }
        *hh.entry(h.iterations).or_insert(0usize) += 1;
        let corner = qp.unreachable_start();
        let hard_start = match qp.unreachable_row {
            Some(j) => {
                unreachable_kind[qp.class_of(j) as usize] += 1;
                &corner.0[..corner.1]
            }
            None => &h.active_set[..h.active],
        };
        let (start, k) = qp.relaxed_start(hard_start);
        let (x0, lo, hi) = qp.relaxed_problem(&penalties);
        let rows = qp.relaxed_rows().clone();
        let r = DenseQp::<RELAXED_DIM>::refined().solve(&x0, &rows, &lo, &hi);
        *rh.entry((r.status == QpStatus::Solved, r.iterations))
            .or_insert(0usize) += 1;
        let r = DenseQp::<RELAXED_DIM>::refined().solve_from(&x0, &rows, &lo, &hi, &start[..k]);
        *wh.entry((r.status == QpStatus::Solved, r.iterations))
            .or_insert(0usize) += 1;
    }
    println!(
        "infeasible hard iterations -> count {hh:?}\nrelaxed cold (solved, iterations) -> count \
         {rh:?}\nrelaxed as started by the filter -> count {wh:?}\nunreachable rows by class (collision, arena, tilt, rate): \
         {unreachable_kind:?}"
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

/// 100 000 builds and solves of one recorded QP (for instruction-count profiling).
fn hot_one() {
    let f = testing::mid_air(testing::field(8, 8));
    let shield = Shield::new(qp_layer(ShieldSettings::default())).unwrap();
    let r = Ready::seeded(&f, 64, Some(1), Some(*shield.settings()));
    let b = &r.b;
    let v = &b.vehicles()[3];
    let u = [0.3, 1.9, 0.2, 1.4];
    let mut qp = ShieldQp::new();
    let w = World::of(&f, &v.obstacles);
    let mut a = 0.0;
    for _ in 0..100_000 {
        shield
            .row_builder()
            .build(&v.params, &w, &v.state, &u, &mut qp);
        a += qp.solve_dense().x[0];
    }
    let hv = [v.params.hover_input(); 4];
    for _ in 0..100_000 {
        let (u, r) = shield.filter(&v.params, &w, &v.state, &hv, &mut ShieldMemory::default());
        a += u[0] + r.correction;
    }
    println!("hot one: {} rows [{a:.1}]", qp.rows.len());
}

fn main() {
    let modes = BenchModes::from_args("qp");
    let want = |m: &str| modes.want(m);
    if want("qp") {
        qp_bench();
    }
    if want("split") {
        split(false);
    }
    if want("split-hover") {
        split(true);
    }
    if want("hot-one") {
        hot_one();
    }
}
