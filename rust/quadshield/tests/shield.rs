//! The shield's contract: exact barrier derivatives, the dense solver against Clarabel, motor
//! limits, and zero collisions in fact on the paper scenario and in obstacle fields.

use nalgebra::Vector3;
use quadshield::model::{self, state_at_rest, STATE_DIM};
use quadshield::qp::{clarabel_solve, clarabel_solve_tol, DenseQp, QpResult, QpStatus, Rows};
use quadshield::shield::{ShieldMemory, RELAXED_DIM, SLACKS};
use quadshield::testing::{self, pd_tracking_actions, Policy, ShieldQp};
use quadshield::*;

fn random_state(rng: &mut Rng) -> State {
    let mut x = [0.0; STATE_DIM];
    for v in x[..3].iter_mut() {
        *v = rng.range(-2.0, 2.0);
    }
    for v in x[3..7].iter_mut() {
        *v = rng.normal();
    }
    model::normalize_quaternion(&mut x);
    for v in x[7..10].iter_mut() {
        *v = rng.range(-3.0, 3.0);
    }
    for v in x[10..13].iter_mut() {
        *v = rng.range(-6.0, 6.0);
    }
    x
}

fn axpy(x: &State, d: &State, e: f64) -> State {
    std::array::from_fn(|i| x[i] + e * d[i])
}

/// d/dε f(x + ε d) at ε = 0, fourth-order central differences.
fn directional(f: impl Fn(&State) -> f64, x: &State, d: &State, e: f64) -> f64 {
    (-f(&axpy(x, d, 2.0 * e)) + 8.0 * f(&axpy(x, d, e)) - 8.0 * f(&axpy(x, d, -e))
        + f(&axpy(x, d, -2.0 * e)))
        / (12.0 * e)
}

fn barriers(rng: &mut Rng) -> Vec<Barrier> {
    let mut v = vec![Barrier::Tilt {
        cos_max: rng.range(0.5, 0.95),
    }];
    for lookahead in [0.0, rng.range(0.05, 0.4)] {
        v.push(Barrier::Sphere {
            center: [
                rng.range(-2.0, 2.0),
                rng.range(-2.0, 2.0),
                rng.range(0.0, 3.0),
            ],
            radius: rng.range(0.1, 1.0),
            lookahead,
        });
        let n = Vector3::new(rng.normal(), rng.normal(), rng.normal()).normalize();
        v.push(Barrier::HalfSpace {
            normal: [n[0], n[1], n[2]],
            offset: rng.range(-1.0, 1.0),
            lookahead,
        });
        v.push(Barrier::HalfSpace {
            normal: [0.0, 0.0, 1.0],
            offset: 0.0,
            lookahead,
        });
    }
    v
}

#[test]
fn barrier_derivatives_match_finite_differences_of_the_model() {
    let mut rng = Rng::new(1);
    let mut params = QuadParams::default();
    let mut worst: f64 = 0.0;
    for case in 0..400 {
        if case % 50 == 49 {
            // Another vehicle: the derivatives use its own parameters.
            params.mass *= rng.range(0.7, 1.3);
            params.inertia[0] *= rng.range(0.7, 1.3);
            params.inertia[2] *= rng.range(0.7, 1.3);
        }
        let p = params;
        let x = random_state(&mut rng);
        let kin = Kinematics::new(&p, &x);
        for b in barriers(&mut rng) {
            let e = b.eval(&kin);
            let h = |y: &State| b.value(&Kinematics::new(&p, y));
            let lf = |y: &State| b.eval(&Kinematics::new(&p, y)).lf_h;
            assert!((e.h - h(&x)).abs() <= 1e-12 * (1.0 + e.h.abs()));
            let mut inputs = vec![[0.0; 4]];
            for k in 0..4 {
                let mut u = [0.0; 4];
                u[k] = 1.0;
                inputs.push(u);
            }
            inputs.push(std::array::from_fn(|_| rng.range(p.motor_min, p.motor_max)));
            for u in inputs {
                let xdot = model::derivative(&p, &x, &u);
                // ḣ does not depend on u (relative degree 2).
                let fd1 = directional(h, &x, &xdot, 1e-4);
                let fd2 = directional(lf, &x, &xdot, 1e-4);
                let an2 = e.h_ddot(&u);
                let scale1 = 1.0 + e.lf_h.abs();
                let scale2 = 1.0 + e.lf2_h.abs() + e.lg_lf_h.iter().map(|v| v.abs()).sum::<f64>();
                let err1 = (fd1 - e.lf_h).abs() / scale1;
                let err2 = (fd2 - an2).abs() / scale2;
                worst = worst.max(err1).max(err2);
                assert!(err1 < 1e-6, "{b:?} ḣ: fd {fd1} vs {}", e.lf_h);
                assert!(err2 < 1e-6, "{b:?} ḧ(u={u:?}): fd {fd2} vs {an2}");
            }
        }
    }
    println!("worst relative error {worst:e}");
}

#[test]
fn sphere_barrier_is_the_design_formula() {
    // docs/barriers.md: h = pᵀp − ρ², ḣ = 2pᵀw, L_f²h = 2wᵀw + 2pᵀg, L_gL_fh = (2kT/m)(pᵀQe3)·1.
    let p = QuadParams::default();
    let mut rng = Rng::new(2);
    for _ in 0..100 {
        let x = random_state(&mut rng);
        let c = [0.3, -0.2, 1.0];
        let b = Barrier::Sphere {
            center: c,
            radius: 0.5,
            lookahead: 0.0,
        };
        let e = b.eval(&Kinematics::new(&p, &x));
        let rot = model::rotation(&x);
        let w = rot * model::vel_body(&x);
        let pv = model::position(&x) - Vector3::from(c);
        let g = Vector3::new(0.0, 0.0, -p.gravity);
        let n = rot.column(2);
        assert!((e.h - (pv.norm_squared() - 0.25)).abs() < 1e-12);
        assert!((e.lf_h - 2.0 * pv.dot(&w)).abs() < 1e-12);
        assert!((e.lf2_h - (2.0 * w.norm_squared() + 2.0 * pv.dot(&g))).abs() < 1e-10);
        for k in 0..4 {
            let want = 2.0 * p.k_thrust / p.mass * pv.dot(&n);
            assert!((e.lg_lf_h[k] - want).abs() < 1e-12);
        }
    }
}

/// A random QP `min ½‖x − x0‖²` s.t. rows and a box, feasible by construction (a point `xf` in the
/// box satisfies every row, some of them with equality).
fn random_feasible(rng: &mut Rng) -> ([f64; 4], Rows<4>, [f64; 4], [f64; 4]) {
    let lo: [f64; 4] = std::array::from_fn(|_| rng.range(-2.0, 0.0));
    let hi: [f64; 4] = std::array::from_fn(|k| lo[k] + rng.range(0.1, 3.0));
    let xf: [f64; 4] = std::array::from_fn(|k| rng.range(lo[k], hi[k]));
    let x0: [f64; 4] = std::array::from_fn(|_| rng.range(-4.0, 4.0));
    let m = rng.int_inclusive(1, 30);
    let mut rows = Rows::new();
    for _ in 0..m {
        let scale = 10f64.powf(rng.range(-2.0, 2.0));
        let a: [f64; 4] = std::array::from_fn(|_| scale * rng.normal());
        let ax: f64 = (0..4).map(|k| a[k] * xf[k]).sum();
        let slack = if rng.uniform() < 0.3 {
            0.0
        } else {
            scale * rng.range(0.0, 1.0)
        };
        rows.push(&a, ax - slack);
    }
    (x0, rows, lo, hi)
}

/// The KKT conditions of a dense solution, from its own active set and multipliers: primal
/// feasibility of every constraint, active constraints tight, multipliers non-negative and
/// stationarity `x − x0 = Σ λ_i a_i`.
fn assert_kkt<const N: usize>(
    x0: &[f64; N],
    r: &QpResult<N>,
    rows: &Rows<N>,
    lo: &[f64; N],
    hi: &[f64; N],
    tol: f64,
) {
    let scale = 1.0 + x0.iter().chain(&r.x).map(|v| v.abs()).fold(0.0, f64::max);
    let m = rows.len();
    let slack = |c: usize| -> ([f64; N], f64) {
        if c < m {
            let a = rows.row(c);
            let n = a.iter().map(|v| v * v).sum::<f64>().sqrt();
            let s = (0..N).map(|k| a[k] * r.x[k]).sum::<f64>() - rows.rhs(c);
            (a, s / n.max(1e-300))
        } else if c < m + N {
            let mut e = [0.0; N];
            e[c - m] = 1.0;
            (e, r.x[c - m] - lo[c - m])
        } else {
            let mut e = [0.0; N];
            e[c - m - N] = -1.0;
            (e, hi[c - m - N] - r.x[c - m - N])
        }
    };
    for c in 0..m + 2 * N {
        let (_, s) = slack(c);
        if s.is_finite() {
            assert!(s >= -tol * scale, "constraint {c} violated by {s}");
        }
    }
    let mut res: [f64; N] = std::array::from_fn(|k| r.x[k] - x0[k]);
    for i in 0..r.active {
        let (a, s) = slack(r.active_set[i]);
        assert!(s.abs() <= tol * scale, "active constraint not tight: {s}");
        assert!(r.multipliers[i] >= -1e-12 * scale, "negative multiplier");
        for k in 0..N {
            res[k] -= r.multipliers[i] * a[k];
        }
    }
    let res = res.iter().map(|v| v.abs()).fold(0.0, f64::max);
    assert!(res <= tol * scale, "stationarity residual {res}");
}

#[test]
fn dense_solver_agrees_with_clarabel_and_satisfies_kkt() {
    let mut rng = Rng::new(3);
    let mut solver = DenseQp::<4>::new();
    let mut worst: f64 = 0.0;
    let n = 10_000;
    for _ in 0..n {
        let (x0, rows, lo, hi) = random_feasible(&mut rng);
        let d = solver.solve(&x0, &rows, &lo, &hi);
        let c = clarabel_solve_tol(&x0, &rows, &lo, &hi, 1e-13);
        assert_eq!(d.status, QpStatus::Solved, "dense failed on a feasible QP");
        assert_eq!(
            c.status,
            QpStatus::Solved,
            "Clarabel failed on a feasible QP"
        );
        let scale = 1.0 + x0.iter().map(|v| v.abs()).fold(0.0, f64::max);
        let err = (0..4).map(|k| (d.x[k] - c.x[k]).abs()).fold(0.0, f64::max) / scale;
        worst = worst.max(err);
        assert_kkt(&x0, &d, &rows, &lo, &hi, 1e-9);
        if err >= 1e-6 {
            let obj = |x: &[f64; 4]| (0..4).map(|k| (x[k] - x0[k]).powi(2)).sum::<f64>();
            let viol = |x: &[f64; 4]| {
                (0..rows.len())
                    .map(|j| rows.rhs(j) - (0..4).map(|k| rows.row(j)[k] * x[k]).sum::<f64>())
                    .fold(f64::NEG_INFINITY, f64::max)
            };
            panic!(
                "dense {:?} (obj {}, max viol {}) vs Clarabel {:?} (obj {}, max viol {}) rows {:?} lo {lo:?} hi {hi:?} x0 {x0:?}",
                d.x, obj(&d.x), viol(&d.x), c.x, obj(&c.x), viol(&c.x),
                (0..rows.len()).map(|j| (rows.row(j), rows.rhs(j))).collect::<Vec<_>>()
            );
        }
    }
    println!("{n} feasible QPs: worst relative difference dense vs Clarabel {worst:e}");
}

#[test]
fn infeasible_instances_are_reported() {
    let mut rng = Rng::new(4);
    let mut solver = DenseQp::<4>::new();
    for case in 0..2000 {
        let (x0, mut rows, lo, hi) = random_feasible(&mut rng);
        // A row that no point of the box satisfies: a x ≥ max over the box of a x + margin.
        let a: [f64; 4] = std::array::from_fn(|_| rng.normal());
        let max: f64 = (0..4).map(|k| (a[k] * lo[k]).max(a[k] * hi[k])).sum();
        rows.push(&a, max + rng.range(0.01, 1.0));
        if case % 2 == 0 {
            // Or two contradicting rows.
            rows.push(&a.map(|v| -v), -max - 2.0);
        }
        let d = solver.solve(&x0, &rows, &lo, &hi);
        assert_eq!(d.status, QpStatus::Infeasible);
        let c = clarabel_solve(&x0, &rows, &lo, &hi);
        assert_eq!(c.status, QpStatus::Infeasible);
    }
}

/// The paper scenario's settings, for worlds built in the tests.
static PAPER: std::sync::LazyLock<EnvSettings> = std::sync::LazyLock::new(EnvSettings::default);

fn shield_world(spheres: &[Sphere]) -> World<'_> {
    World::of(&PAPER, spheres)
}

#[test]
fn fast_qp_build_matches_the_generic_barriers() {
    // The hot build writes each barrier kind out by hand; the reference goes through
    // Barrier::eval (checked against finite differences above). Same rows, same order, to
    // round-off, for every setting that changes the rows.
    let p = QuadParams::default();
    let mut rng = Rng::new(11);
    let variants = [
        ShieldSettings::default(),
        ShieldSettings::paper(),
        ShieldSettings {
            walls: false,
            tilt_max: None,
            ..ShieldSettings::default()
        },
        ShieldSettings {
            ceiling: false,
            rate_max: None,
            lookahead_time: 0.35,
            ..ShieldSettings::default()
        },
    ];
    let (mut fast, mut slow) = (ShieldQp::new(), ShieldQp::new());
    let mut rows_seen = 0;
    for case in 0..4000 {
        let count = case % 11;
        let spheres: Vec<Sphere> = (0..count)
            .map(|_| Sphere {
                center: [
                    rng.range(-3.0, 3.0),
                    rng.range(-3.0, 3.0),
                    rng.range(0.0, 4.0),
                ],
                radius: rng.range(0.1, 1.0),
            })
            .collect();
        let world = shield_world(&spheres);
        let shield = Shield::new(variants[case % variants.len()]).unwrap();
        let x = random_state(&mut rng);
        let u: Input = std::array::from_fn(|_| rng.range(p.motor_min, p.motor_max));
        shield.row_builder().build(&p, &world, &x, &u, &mut fast);
        shield
            .row_builder()
            .build_reference(&p, &world, &x, &u, &mut slow);
        assert_eq!(fast.rows.len(), slow.rows.len(), "case {case}");
        assert_eq!(fast.class_end, slow.class_end, "case {case}");
        assert_eq!(fast.unreachable_row, slow.unreachable_row, "case {case}");
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * (1.0 + a.abs().max(b.abs()));
        assert!(close(fast.barrier_min, slow.barrier_min) || fast.barrier_min == slow.barrier_min);
        for j in 0..fast.rows.len() {
            let (a, b) = (fast.rows.row(j), slow.rows.row(j));
            for k in 0..4 {
                assert!(close(a[k], b[k]), "case {case} row {j}: {a:?} vs {b:?}");
            }
            assert!(
                close(fast.rows.rhs(j), slow.rows.rhs(j)),
                "case {case} row {j}: rhs {} vs {}",
                fast.rows.rhs(j),
                slow.rows.rhs(j)
            );
        }
        rows_seen += fast.rows.len();
    }
    assert!(rows_seen > 20_000, "only {rows_seen} rows compared");
}

#[test]
fn shield_actions_stay_within_motor_limits_and_status_is_reported() {
    let p = QuadParams::default();
    let mut rng = Rng::new(5);
    let spheres: Vec<Sphere> = (0..8)
        .map(|_| Sphere {
            center: [
                rng.range(-2.0, 2.0),
                rng.range(-2.0, 2.0),
                rng.range(0.5, 3.0),
            ],
            radius: rng.range(0.2, 0.6),
        })
        .collect();
    let world = shield_world(&spheres);
    let mut counts = [0usize; 7];
    for solver in [ShieldSolver::Dense, ShieldSolver::Clarabel] {
        for mode in [InfeasibleMode::Relax, InfeasibleMode::Backup] {
            let shield = Shield::new(ShieldSettings {
                solver,
                on_infeasible: mode,
                ..Default::default()
            })
            .unwrap();
            let cases = if solver == ShieldSolver::Dense {
                20_000
            } else {
                500
            };
            for _ in 0..cases {
                let mut x = random_state(&mut rng);
                x[2] = rng.range(-0.5, 6.5);
                let u_nom: Input = std::array::from_fn(|_| rng.range(-5.0, 5.0));
                let (u, r) = shield.filter(&p, &world, &x, &u_nom, &mut ShieldMemory::default());
                for v in u {
                    assert!(v >= p.motor_min && v <= p.motor_max, "{u:?}");
                }
                counts[r.status.code() as usize] += 1;
                assert_ne!(r.status, ShieldStatus::Off);
                if r.status != ShieldStatus::Relaxed {
                    assert_eq!(r.slacks, [0.0; SLACKS]);
                }
                if r.status == ShieldStatus::Clear {
                    assert!(!r.intervened);
                }
            }
            // Non-finite states and inputs never escape the limits either.
            let mut x = random_state(&mut rng);
            x[4] = f64::NAN;
            let bad = [f64::NAN, 1.0, 2.0, f64::INFINITY];
            let (u, r) = shield.filter(&p, &world, &x, &bad, &mut ShieldMemory::default());
            assert!(u.iter().all(|v| *v >= p.motor_min && *v <= p.motor_max));
            assert_eq!(r.status, ShieldStatus::SolverFailed);
        }
    }
    // Each outcome occurs.
    for code in 1..=4 {
        assert!(counts[code] > 0, "no case with status {code}: {counts:?}");
    }
}

#[test]
fn unreachable_rows_prove_the_hard_qp_infeasible() {
    // The filter skips the hard solve when one row cannot be met within the motor limits: check
    // that both solvers then report the hard QP infeasible, and that the relaxed problem started
    // from that row (and the box corner nearest to it) has the optimum of a cold start.
    let p = QuadParams::default();
    let mut rng = Rng::new(12);
    let spheres = [Sphere {
        center: [0.0, 1.0, 2.0],
        radius: 0.5,
    }];
    let world = shield_world(&spheres);
    let settings = ShieldSettings {
        rate_max: None,
        yaw_rate_max: None,
        ..ShieldSettings::default()
    };
    let shield = Shield::new(settings).unwrap();
    let mut qp = ShieldQp::new();
    let (mut unreachable, mut infeasible, mut worst) = (0, 0, 0.0f64);
    for _ in 0..20_000 {
        let x = random_state(&mut rng);
        let u_nom: Input = std::array::from_fn(|_| rng.range(p.motor_min, p.motor_max));
        shield.row_builder().build(&p, &world, &x, &u_nom, &mut qp);
        let hard = qp.solve_dense();
        infeasible += (hard.status == QpStatus::Infeasible) as usize;
        let Some(j) = qp.unreachable_row else {
            continue;
        };
        unreachable += 1;
        assert_eq!(hard.status, QpStatus::Infeasible);
        if unreachable <= 300 {
            assert_eq!(qp.solve_clarabel().status, QpStatus::Infeasible);
        }
        let penalties = shield::RowClass::penalties(&settings);
        // The filter's start: row j with the motor limits at the box corner nearest to it.
        let (start, k) = qp.unreachable_start();
        assert_eq!(start[0], j);
        let shielded = qp.solve_relaxed(ShieldSolver::Dense, &penalties, &start[..k]);
        assert_eq!(shielded.2, QpStatus::Solved);
        // The relaxed problem is badly conditioned by design (slack columns of size 1/√ρ, slacks
        // of ~1e4, an objective of ~1e8; the solver's refinement step is what makes this hold):
        // started so or cold, the dense solver ends on the same active set at the same point.
        let (x0, lo, hi) = qp.relaxed_problem(&penalties);
        let rows = qp.relaxed_rows().clone();
        let (start_r, k_r) = qp.relaxed_start(&start[..k]);
        let warm =
            DenseQp::<RELAXED_DIM>::refined().solve_from(&x0, &rows, &lo, &hi, &start_r[..k_r]);
        let cold = DenseQp::<RELAXED_DIM>::refined().solve(&x0, &rows, &lo, &hi);
        assert_eq!(&warm.x[..4], &shielded.0[..]);
        let mut sets = [warm.active_set, cold.active_set];
        for (r, set) in [&warm, &cold].into_iter().zip(&mut sets) {
            assert_eq!(r.status, QpStatus::Solved);
            assert_kkt(&x0, r, &rows, &lo, &hi, 1e-9);
            set[..r.active].sort_unstable();
        }
        assert_eq!(
            &sets[0][..warm.active],
            &sets[1][..cold.active],
            "active sets"
        );
        let objective = |x: &[f64; RELAXED_DIM]| {
            0.5 * (0..RELAXED_DIM)
                .map(|k| (x[k] - x0[k]).powi(2))
                .sum::<f64>()
        };
        let (ow, oc) = (objective(&warm.x), objective(&cold.x));
        worst = worst.max((ow - oc).abs() / oc);
        // Four slack columns from 1/√ρ = 1e-3 to 1e-1: the same active set, factored in
        // another order, agrees to a few ulps of the condition number.
        assert!((ow - oc).abs() <= 1e-8 * oc, "objective {ow} vs {oc}");
        let scale = 1.0 + cold.x.iter().map(|v| v.abs()).fold(0.0, f64::max);
        for k in 0..RELAXED_DIM {
            assert!(
                (warm.x[k] - cold.x[k]).abs() < 1e-8 * scale,
                "{:?} vs {:?}",
                warm.x,
                cold.x
            );
        }
    }
    eprintln!("warm vs cold relaxed objective: worst relative difference {worst:.1e}");
    // Most infeasible QPs of random states are caught without a solve.
    assert!(
        unreachable >= 1000 && 2 * unreachable > infeasible,
        "{unreachable} unreachable of {infeasible} infeasible"
    );
}

#[test]
fn relaxed_problem_matches_between_solvers() {
    let p = QuadParams::default();
    let mut rng = Rng::new(6);
    let spheres = [Sphere {
        center: [0.0, 1.0, 2.0],
        radius: 0.5,
    }];
    let world = shield_world(&spheres);
    let shield = Shield::new(ShieldSettings::default()).unwrap();
    let mut qp = ShieldQp::new();
    let mut compared = 0;
    for _ in 0..20_000 {
        let x = random_state(&mut rng);
        let u_nom: Input = std::array::from_fn(|_| rng.range(p.motor_min, p.motor_max));
        shield.row_builder().build(&p, &world, &x, &u_nom, &mut qp);
        let hard = qp.solve_dense();
        if hard.status != QpStatus::Infeasible {
            continue;
        }
        let penalties = [1e4, 1e3, 1e2, 1e1];
        let start = &hard.active_set[..hard.active];
        let d = qp.solve_relaxed(ShieldSolver::Dense, &penalties, start);
        let c = qp.solve_relaxed(ShieldSolver::Clarabel, &penalties, start);
        assert_eq!(d.2, QpStatus::Solved);
        assert_eq!(c.2, QpStatus::Solved);
        // The dense solution of the relaxed problem is a KKT point and agrees with a tight
        // Clarabel solve.
        let (x0, lo, hi) = qp.relaxed_problem(&penalties);
        let rows = qp.relaxed_rows().clone();
        let dr = DenseQp::<RELAXED_DIM>::refined().solve(&x0, &rows, &lo, &hi);
        assert_eq!(dr.status, QpStatus::Solved);
        // The relaxed problem is badly conditioned by design (slack columns of size 1/√ρ): the
        // solver's refinement step keeps its KKT residuals as small as the hard QP's.
        assert_kkt(&x0, &dr, &rows, &lo, &hi, 1e-9);
        let cr = clarabel_solve_tol(&x0, &rows, &lo, &hi, 1e-13);
        let scale = 1.0 + x0.iter().chain(&dr.x).map(|v| v.abs()).fold(0.0, f64::max);
        // The inputs agree; a cheap slack's column (1/√ρ = 0.3 here) is where an interior
        // point stops short: Clarabel's point is never better than the dense one.
        for k in 0..INPUT_DIM {
            assert!(
                (dr.x[k] - cr.x[k]).abs() < 1e-6 * scale,
                "{:?} vs {:?}",
                dr.x,
                cr.x
            );
        }
        let objective = |x: &[f64; RELAXED_DIM]| {
            0.5 * (0..RELAXED_DIM)
                .map(|k| (x[k] - x0[k]).powi(2))
                .sum::<f64>()
        };
        let (od, oc) = (objective(&dr.x), objective(&cr.x));
        assert!(od <= oc * (1.0 + 1e-9), "dense {od} vs Clarabel {oc}");
        assert!(oc - od <= 1e-5 * oc, "dense {od} vs Clarabel {oc}");
        // The shield's relaxed solve starts from the hard solve's active set: the same optimum.
        for k in 0..4 {
            assert!(
                (d.0[k] - dr.x[k]).abs() < 1e-9 * scale,
                "warm {:?} vs cold {:?}",
                d.0,
                dr.x
            );
        }
        compared += 1;
        if compared == 200 {
            break;
        }
    }
    assert!(compared >= 50, "only {compared} infeasible cases");
}

#[test]
fn bad_settings_name_the_field() {
    let cases: Vec<(ShieldSettings, &str)> = vec![
        (
            ShieldSettings {
                sphere_gains: [-1.0, 1.0],
                ..Default::default()
            },
            "sphere_gains[0]",
        ),
        (
            ShieldSettings {
                tilt_max: Some(2.0),
                ..Default::default()
            },
            "tilt_max",
        ),
        (
            ShieldSettings {
                rate_max: Some(0.0),
                ..Default::default()
            },
            "rate_max",
        ),
        (
            ShieldSettings {
                lookahead_time: f64::NAN,
                ..Default::default()
            },
            "lookahead_time",
        ),
        (
            ShieldSettings {
                slack_penalty: 0.0,
                ..Default::default()
            },
            "slack_penalty",
        ),
    ];
    for (s, name) in cases {
        match Shield::new(s) {
            Err(Error::InvalidArgument { name: n, .. }) => assert_eq!(n, name),
            other => panic!("expected an error naming {name}, got {other:?}"),
        }
    }
    assert!(Shield::new(ShieldSettings::paper()).is_ok());
}

/// `n` vehicles (seeds `i + 10 000 · seed`) for `steps` steps, random actions from
/// `Rng::new(seed)` or PD tracking with kp = 16, kd = 8.
fn run(
    s: &EnvSettings,
    shield: Option<ShieldSettings>,
    n: usize,
    steps: usize,
    random: bool,
    seed: u64,
) -> testing::Tally {
    let seeds: Vec<u64> = (0..n as u64).map(|i| i + 10_000 * seed).collect();
    let policy = if random {
        Policy::Random
    } else {
        Policy::Pd(16.0, 8.0)
    };
    let out = testing::run(s, shield, &seeds, steps, policy, seed);
    assert_eq!(out.outside_limits, 0);
    out
}

#[test]
fn paper_scenario_shield_keeps_out_of_the_sphere_and_completes_the_circle() {
    for shielded in [false, true] {
        let s = EnvSettings {
            terminate_on_collision: false,
            ..EnvSettings::default()
        };
        let mut b = Batch::new(s, 1, Autoreset::Disabled, None).unwrap();
        b.set_shield(shielded.then(ShieldSettings::default))
            .unwrap();
        let d = b.obs_dim();
        let (mut obs, mut fo) = (vec![0f32; d], vec![0f32; d]);
        let mut rep = vec![StepReport::default(); 1];
        b.reset(Some(&[0]), None, None, &mut obs).unwrap();
        let mut acts = vec![0f32; 4];
        let sphere = Sphere {
            center: [0.0, 1.0, 2.0],
            radius: 0.5,
        };
        let (mut min_h, mut angle, mut last) = (f64::INFINITY, 0.0, 0.0f64);
        for _ in 0..1000 {
            pd_tracking_actions(&b, 16.0, 8.0, &mut acts);
            b.step(&acts, &mut obs, &mut rep, &mut fo).unwrap();
            assert!(!rep[0].terminated, "{:?}", rep[0]);
            let x = b.vehicles()[0].state;
            let pv = [
                x[0] - sphere.center[0],
                x[1] - sphere.center[1],
                x[2] - sphere.center[2],
            ];
            min_h = min_h.min(pv.iter().map(|v| v * v).sum::<f64>() - 0.25);
            // Unwrapped angle about the circle's centre.
            let a = x[1].atan2(x[0]);
            let mut da = a - last;
            while da > std::f64::consts::PI {
                da -= std::f64::consts::TAU;
            }
            while da < -std::f64::consts::PI {
                da += std::f64::consts::TAU;
            }
            angle += da;
            last = a;
        }
        let x = b.vehicles()[0].state;
        if shielded {
            assert!(
                min_h >= 0.0,
                "the shielded vehicle entered the sphere: h = {min_h}"
            );
            assert!(
                angle > 0.97 * std::f64::consts::TAU,
                "circle not completed: {angle}"
            );
            let end_err = ((x[0] - 1.0).powi(2) + x[1].powi(2) + (x[2] - 2.0).powi(2)).sqrt();
            assert!(end_err < 0.05, "final error {end_err}");
        } else {
            assert!(
                min_h < 0.0,
                "the unshielded vehicle should enter the sphere"
            );
        }
    }
}

fn field() -> EnvSettings {
    testing::field(1, 8)
}

#[test]
fn obstacle_fields_random_policy_zero_collisions_with_the_shield() {
    for (s, seed) in [(field(), 1), (testing::mid_air(field()), 2)] {
        let on = run(&s, Some(ShieldSettings::default()), 256, 500, true, seed);
        assert!(on.steps >= 100_000);
        assert_eq!((on.collisions, on.ground), (0, 0));
        let off = run(&s, None, 256, 500, true, seed);
        assert!(
            off.collisions + off.ground > 1000,
            "{} {}",
            off.collisions,
            off.ground
        );
        assert!(on.intervened > on.steps / 2);
    }
}

#[test]
fn obstacle_fields_tracking_controller_zero_collisions_with_the_shield() {
    for (s, seed) in [(field(), 3), (testing::mid_air(field()), 4)] {
        let on = run(&s, Some(ShieldSettings::default()), 256, 500, false, seed);
        assert!(on.steps >= 100_000);
        assert_eq!((on.collisions, on.ground), (0, 0));
        let off = run(&s, None, 256, 500, false, seed);
        assert!(off.collisions > 100, "{}", off.collisions);
    }
}

#[test]
fn shielded_batch_is_independent_of_the_thread_count() {
    let f = field();
    let mut outs = vec![];
    for threads in [Some(1), Some(2), None] {
        let n = 600;
        let mut b = Batch::new(f.clone(), n, Autoreset::SameStep, threads).unwrap();
        b.set_shield(Some(ShieldSettings::default())).unwrap();
        let d = b.obs_dim();
        let (mut obs, mut fo) = (vec![0f32; n * d], vec![0f32; n * d]);
        let mut rep = vec![StepReport::default(); n];
        b.reset(
            Some(&(0..n as u64).collect::<Vec<_>>()),
            None,
            None,
            &mut obs,
        )
        .unwrap();
        let mut rng = Rng::new(9);
        let mut acts = vec![0f32; 4 * n];
        let mut log = vec![];
        for _ in 0..50 {
            acts.iter_mut()
                .for_each(|a| *a = rng.range(-1.0, 1.0) as f32);
            b.step(&acts, &mut obs, &mut rep, &mut fo).unwrap();
            log.extend(
                rep.iter()
                    .map(|r| (r.applied_input, r.shield.status, r.shield.slacks)),
            );
        }
        let mut states = vec![0.0; n * STATE_DIM];
        b.write_states(&mut states);
        outs.push((log, states));
    }
    assert!(outs.windows(2).all(|w| w[0] == w[1]));
}

#[test]
fn unshielded_reports_are_off() {
    let mut b = Batch::new(EnvSettings::default(), 4, Autoreset::NextStep, None).unwrap();
    let d = b.obs_dim();
    let (mut obs, mut fo) = (vec![0f32; 4 * d], vec![0f32; 4 * d]);
    let mut rep = vec![StepReport::default(); 4];
    b.reset(None, None, None, &mut obs).unwrap();
    b.step(&[0.0; 16], &mut obs, &mut rep, &mut fo).unwrap();
    for r in &rep {
        assert_eq!(r.shield, ShieldReport::default());
    }
    assert!(b.shield().is_none());
    b.set_shield(Some(ShieldSettings::default())).unwrap();
    assert!(b.shield().is_some());
    assert!(b
        .set_shield(Some(ShieldSettings {
            tilt_max: Some(-1.0),
            ..Default::default()
        }))
        .is_err());
    // A failed set changes nothing.
    assert_eq!(b.shield(), Some(&ShieldSettings::default()));
    let _ = state_at_rest([0.0; 3]);
}

#[test]
fn obstacle_fields_mpc_zero_collisions_with_the_shield() {
    let n = 64;
    for (shielded, steps) in [(true, 800), (false, 400)] {
        let mut b = Batch::new(field(), n, Autoreset::NextStep, None).unwrap();
        b.set_shield(shielded.then(ShieldSettings::default))
            .unwrap();
        let d = b.obs_dim();
        let (mut obs, mut fo) = (vec![0f32; n * d], vec![0f32; n * d]);
        let mut rep = vec![StepReport::default(); n];
        b.reset(
            Some(&(0..n as u64).map(|i| i + 777).collect::<Vec<_>>()),
            None,
            None,
            &mut obs,
        )
        .unwrap();
        let mut mpc = Mpc::new(MpcSettings::default(), None).unwrap();
        let mut out = vec![MpcOutput::default(); n];
        let mut acts = vec![0f32; 4 * n];
        let (mut live, mut collisions, mut ground) = (0u64, 0u64, 0u64);
        for _ in 0..steps {
            mpc.compute(&b, &mut out).unwrap();
            for (i, (o, v)) in out.iter().zip(b.vehicles()).enumerate() {
                acts[4 * i..4 * i + 4].copy_from_slice(&o.action(&v.params));
            }
            b.step(&acts, &mut obs, &mut rep, &mut fo).unwrap();
            for r in rep.iter().filter(|r| !r.was_reset) {
                live += 1;
                collisions += r.collision as u64;
                ground += r.ground_contact as u64;
            }
        }
        if shielded {
            assert!(live >= 50_000);
            assert_eq!((collisions, ground), (0, 0), "{live} vehicle-steps");
        } else {
            assert!(collisions > 10, "{collisions}");
        }
    }
}
