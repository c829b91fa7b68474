//! Shared airspaces (`airspace_size` K): vehicles of one airspace meet, the rest of the step is
//! as if each flew alone, resets keep off the others, the shield's pairwise rows are the pair's
//! barrier condition and keep vehicles apart, and the results do not depend on the thread count.

use quadshield::airspace::START_GAP;
use quadshield::model::{self, state_at_rest, STATE_DIM};
use quadshield::shield::World;
use quadshield::testing::{Ready, ShieldQp};
use quadshield::{
    Autoreset, Batch, EnvSettings, Error, Kinematics, QuadParams, Rng, Shield, ShieldSettings,
    StepReport,
};

fn settings(k: usize) -> EnvSettings {
    EnvSettings {
        airspace_size: k,
        obstacles: quadshield::Obstacles::Fixed(vec![]),
        vehicle_radius: 0.15,
        ..EnvSettings::default()
    }
}

/// A batch of `n` vehicles after reset, with its step buffers.
fn ready(s: EnvSettings, n: usize, autoreset: Autoreset, threads: Option<usize>) -> Ready {
    let seeds: Vec<u64> = (0..n as u64).collect();
    Ready::new(&s, &seeds, autoreset, threads, None)
}

/// Resets every vehicle again (seed i for vehicle i), from `states` if given.
fn restart(r: &mut Ready, states: Option<&[f64]>) {
    let seeds: Vec<u64> = (0..r.b.len() as u64).collect();
    r.b.reset(Some(&seeds), states, None, &mut r.obs).unwrap();
}

fn positions(r: &Ready) -> Vec<[f64; 3]> {
    r.b.vehicles()
        .iter()
        .map(|v| [v.state[0], v.state[1], v.state[2]])
        .collect()
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Starts on a grid 1.2 m apart, so that vehicles flying small random actions for a second
/// neither meet nor leave the arena.
fn spread(n: usize) -> Vec<f64> {
    let c = |k: usize| -3.6 + 1.2 * k as f64;
    (0..n)
        .flat_map(|i| state_at_rest([c(i % 7), c(i / 7 % 7), 2.0 + (i / 49) as f64]))
        .collect()
}

#[test]
fn apart_the_vehicles_fly_as_if_alone() {
    let n = 96;
    let starts = spread(n);
    let mut rng = Rng::new(1);
    let actions: Vec<Vec<f32>> = (0..20)
        .map(|_| (0..4 * n).map(|_| rng.range(-0.3, 0.3) as f32).collect())
        .collect();
    // Collective thrust and body rates: the zero action hovers.
    let ctbr = |k| EnvSettings {
        action: quadshield::ActionSettings {
            action_mode: quadshield::ActionMode::Ctbr,
            ..Default::default()
        },
        ..settings(k)
    };
    let mut alone = ready(ctbr(1), n, Autoreset::SameStep, None);
    let mut shared = ready(ctbr(48), n, Autoreset::SameStep, None);
    restart(&mut alone, Some(&starts));
    restart(&mut shared, Some(&starts));
    for a in &actions {
        alone.step(a);
        shared.step(a);
        assert!(alone.obs == shared.obs);
        let p = positions(&shared);
        for (i, (x, y)) in alone.reports.iter().zip(&shared.reports).enumerate() {
            assert!(x.min_separation.is_infinite() && !x.terminated);
            let (lo, hi) = (i / 48 * 48, i / 48 * 48 + 48);
            let want = (lo..hi)
                .filter(|j| *j != i)
                .map(|j| dist(&p[i], &p[j]))
                .fold(f64::INFINITY, f64::min)
                - 0.3;
            assert_eq!(y.min_separation, want, "vehicle {i}");
            assert!(y.min_separation > 0.0 && !y.vehicle_collision);
            // (barrier_true is NaN without a shield: compared by its bits.)
            assert_eq!(x.barrier_true.to_bits(), y.barrier_true.to_bits());
            let y = StepReport {
                min_separation: x.min_separation,
                barrier_true: 0.0,
                ..*y
            };
            assert_eq!(
                StepReport {
                    barrier_true: 0.0,
                    ..*x
                },
                y
            );
        }
    }
}

#[test]
fn two_vehicles_that_meet_collide_and_end_their_episodes() {
    let s = EnvSettings {
        reward: quadshield::RewardSettings {
            crash_penalty: 10.0,
            ..Default::default()
        },
        ..settings(2)
    };
    let mut run = ready(s, 4, Autoreset::NextStep, None);
    // Vehicles 0 and 1 share an airspace 0.32 m apart; 2 and 3 (the next airspace) sit at the
    // same points and never meet 0 or 1.
    let mut starts = vec![];
    for p in [
        [0.0, 0.0, 2.0],
        [0.0, 0.32, 2.0],
        [0.0, 0.0, 2.0],
        [0.0, 4.0, 2.0],
    ] {
        let mut x = state_at_rest(p);
        x[8] = if p[1] == 0.32 { -1.0 } else { 0.0 }; // vehicle 1 flies at vehicle 0 (body y)
        starts.extend(x);
    }
    restart(&mut run, Some(&starts));
    let hover = vec![0.0f32; 16];
    run.step(&hover);
    let r = &run.reports;
    assert!(
        r[0].vehicle_collision && r[1].vehicle_collision,
        "{:?}",
        r[0]
    );
    assert!(r[0].min_separation < 0.0 && r[0].min_separation == r[1].min_separation);
    assert!(r[0].terminated && r[1].terminated);
    assert_eq!((r[0].cost, r[1].cost), (1.0, 1.0));
    assert!(r[0].reward < -5.0);
    assert!(!r[2].vehicle_collision && !r[2].terminated && r[2].cost == 0.0);
    assert!((r[2].min_separation - (4.0 - 0.3)).abs() < 0.1);
    // The next step resets 0 and 1 to the scenario's start, one of them moved off the other.
    run.step(&hover);
    assert!(run.reports[0].was_reset && run.reports[1].was_reset);
    let p = positions(&run);
    assert!(dist(&p[0], &p[1]) >= 0.3 + START_GAP - 1e-12, "{p:?}");
    assert!(run.reports[1].min_separation >= START_GAP - 1e-12);
}

#[test]
fn resets_keep_off_the_other_vehicles() {
    // Every vehicle's scenario start is the same point: each airspace's resets spread them.
    let n = 64;
    let mut run = ready(settings(32), n, Autoreset::SameStep, None);
    restart(&mut run, None);
    let p = positions(&run);
    for a in 0..2 {
        for i in a * 32..a * 32 + 32 {
            for j in a * 32..i {
                assert!(dist(&p[i], &p[j]) >= 0.3 + START_GAP - 1e-12, "{i} {j}");
            }
        }
    }
    // The airspaces are separate worlds: the second is laid out as the first.
    assert_eq!(p[..32], p[32..]);
    // The observation is of the moved start.
    let d = run.b.obs_dim();
    let mut alone = ready(settings(1), 1, Autoreset::SameStep, None);
    restart(&mut alone, Some(&state_at_rest(p[5])));
    assert_eq!(run.obs[5 * d..6 * d], alone.obs[..]);
}

#[test]
fn airspaces_are_independent_of_the_thread_count() {
    let n = 512;
    let mut outs = vec![];
    for threads in [Some(1), Some(2), None] {
        let mut run = ready(settings(64), n, Autoreset::SameStep, threads);
        restart(&mut run, None);
        let mut rng = Rng::new(5);
        let mut log = vec![];
        for _ in 0..60 {
            let a: Vec<f32> = (0..4 * n).map(|_| rng.range(-1.0, 1.0) as f32).collect();
            run.step(&a);
            log.extend(run.reports.iter().map(|r| {
                (
                    r.min_separation.to_bits(),
                    r.vehicle_collision,
                    r.terminated,
                    r.reward.to_bits(),
                )
            }));
        }
        assert!(
            log.iter().any(|l| l.1),
            "some vehicles meet under random actions"
        );
        outs.push((log, positions(&run), run.obs.clone()));
    }
    assert!(outs.windows(2).all(|w| w[0] == w[1]));
}

#[test]
fn a_bad_airspace_size_names_the_setting() {
    for (k, n) in [(3, 8), (16, 8)] {
        let e = Batch::new(settings(k), n, Autoreset::SameStep, None)
            .err()
            .unwrap();
        assert!(
            matches!(&e, Error::InvalidArgument { name, .. } if name == "airspace_size"),
            "{e}"
        );
    }
    let random = EnvSettings {
        airspace_size: 2,
        ..EnvSettings::obstacle_field()
    };
    let e = Batch::new(random, 4, Autoreset::SameStep, None)
        .err()
        .unwrap();
    assert!(
        matches!(&e, Error::InvalidArgument { name, .. } if name == "airspace_size"),
        "{e}"
    );
}

#[test]
fn the_observation_lists_the_nearest_neighbours() {
    use quadshield::observation::{FAR_DISTANCE, NEIGHBOUR_DIM};
    let s = EnvSettings {
        obs_neighbours: 3,
        ..settings(3)
    };
    let layout = s.obs_layout();
    let mut run = ready(s, 6, Autoreset::SameStep, None);
    let mut starts = vec![];
    for p in [[0.0, 0.0, 2.0], [1.0, 0.0, 2.0], [0.0, 2.0, 2.0]] {
        starts.extend(state_at_rest(p));
    }
    for p in [[3.0, 3.0, 2.0], [3.0, 3.0, 2.0], [3.0, 3.0, 2.0]] {
        starts.extend(state_at_rest(p)); // the second airspace, all at one point (given states are kept)
    }
    restart(&mut run, Some(&starts));
    let d = run.b.obs_dim();
    let b = layout.neighbours_start();
    let block = |obs: &[f32], i: usize, m: usize| {
        obs[i * d + b + NEIGHBOUR_DIM * m..i * d + b + NEIGHBOUR_DIM * (m + 1)].to_vec()
    };
    // Vehicle 0: vehicle 1 (1 m), then 2 (2 m); the third slot is absent (two others only).
    assert_eq!(
        block(&run.obs, 0, 0),
        vec![1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.7]
    );
    assert_eq!(
        block(&run.obs, 0, 1),
        vec![0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 1.7]
    );
    assert_eq!(
        block(&run.obs, 0, 2),
        vec![0.0, 0.0, 0.0, 0.0, 0.0, 0.0, FAR_DISTANCE]
    );
    assert_eq!(block(&run.obs, 2, 0)[..3], [0.0, -2.0, 0.0]);
    // Ties by index: vehicle 4 lists 3 then 5, overlapping (−0.3 m).
    assert_eq!(block(&run.obs, 4, 0)[6], -0.3);
    assert_eq!(block(&run.obs, 4, 1)[6], -0.3);
    // After a step the velocities are relative, in the world frame.
    run.step(&[0.0; 24]);
    let v0 = &run.b.vehicles()[0];
    assert!(v0.state[7..10].iter().all(|x| x.abs() < 1.0));
    assert!(block(&run.obs, 0, 0)[6] > 0.6 && block(&run.obs, 0, 0)[6] < 0.8);
}

#[test]
fn without_an_autoreset_an_ended_vehicle_leaves_its_airspace() {
    let mut run = ready(settings(3), 3, Autoreset::Disabled, None);
    let mut starts = vec![];
    for p in [[0.0, 0.0, 2.0], [0.0, 0.2, 2.0], [0.0, 1.0, 2.0]] {
        starts.extend(state_at_rest(p));
    }
    restart(&mut run, Some(&starts));
    run.step(&[0.0; 12]);
    let r = &run.reports;
    assert!(r[0].vehicle_collision && r[1].vehicle_collision && r[0].terminated);
    assert!(
        (r[2].min_separation - 0.5).abs() < 0.05,
        "{}",
        r[2].min_separation
    );
    // Until they are reset, 0 and 1 are no one's neighbours.
    run.step(&[0.0; 12]);
    assert!(run.reports[2].min_separation.is_infinite());
    let n = run.b.obs_dim();
    let mut obs = vec![0.0; 3 * n];
    run.b
        .reset(None, None, Some(&[true, false, false]), &mut obs)
        .unwrap();
    run.obs = obs;
    run.step(&[0.0; 12]);
    assert!(run.reports[2].min_separation.is_finite());
}

/// A random state near `centre` (within 0.5 m), any attitude, up to 2 m/s and 3 rad/s.
fn state_near(rng: &mut Rng, centre: [f64; 3]) -> [f64; STATE_DIM] {
    let mut x = state_at_rest(std::array::from_fn(|c| centre[c] + rng.range(-0.5, 0.5)));
    for v in x[3..7].iter_mut() {
        *v = rng.normal();
    }
    model::normalize_quaternion(&mut x);
    for v in x[7..10].iter_mut() {
        *v = rng.range(-2.0, 2.0);
    }
    for v in x[10..13].iter_mut() {
        *v = rng.range(-3.0, 3.0);
    }
    x
}

#[test]
fn the_two_rows_of_a_pair_add_up_to_its_barrier_condition() {
    // Each vehicle of a pair takes half of the pair's ECBF condition ḧ + k2 ḣ + k1 h ≥ 0 on
    // h = ‖s_i − s_j‖² − R² (s the look-ahead points): the two rows' slacks a·u − b, each at its
    // own vehicle's input, add up to it whatever the inputs. s̈ by central differences of ṡ
    // along the model.
    let p = QuadParams::default();
    let env = settings(2);
    let only_pairs = quadshield::testing::obstacle_rows_only();
    let shield = Shield::new(only_pairs).unwrap();
    let [k1, k2] = shield.row_builder().gains_at(&p, env.dt)[0];
    let lambda = 0.5 * p.gravity * only_pairs.lookahead_time.powi(2);
    let reach = env.vehicle_radius + 2.0 * lambda; // no tilt limit: ‖n − e3‖ ≤ 2
    let big_r = 2.0 * reach + only_pairs.vehicle_margin;
    let sdot = |x: &[f64; STATE_DIM]| Kinematics::new(&p, x).lookahead(lambda).s_dot;
    let sddot = |x: &[f64; STATE_DIM], u: &[f64; 4]| {
        let f = model::derivative(&p, x, u);
        let e = 1e-6;
        let at = |sgn: f64| {
            let y: [f64; STATE_DIM] = std::array::from_fn(|k| x[k] + sgn * e * f[k]);
            sdot(&y)
        };
        (at(1.0) - at(-1.0)) / (2.0 * e)
    };
    let mut rng = Rng::new(3);
    let (mut qi, mut qj) = (ShieldQp::new(), ShieldQp::new());
    let mut compared = 0;
    for case in 0..2000 {
        let xi = state_near(&mut rng, [0.0, 0.0, 2.0]);
        let xj = state_near(&mut rng, [0.8, 0.0, 2.0]);
        let u = |rng: &mut Rng| -> [f64; 4] {
            std::array::from_fn(|_| rng.range(p.motor_min, p.motor_max))
        };
        let (ui, uj) = (u(&mut rng), u(&mut rng));
        let (ni, nj) = (
            shield.neighbour(&p, &xi, env.vehicle_radius),
            shield.neighbour(&p, &xj, env.vehicle_radius),
        );
        let (wi, wj) = ([nj], [ni]);
        let world_i = World::of(&env, &[]).with_neighbours(&wi);
        let world_j = World::of(&env, &[]).with_neighbours(&wj);
        shield.row_builder().build(&p, &world_i, &xi, &ui, &mut qi);
        shield.row_builder().build(&p, &world_j, &xj, &uj, &mut qj);
        // A row that holds on the whole motor box is left out: compare where both are kept.
        if qi.rows.len() != 1 || qj.rows.len() != 1 {
            continue;
        }
        let slack = |q: &ShieldQp, u: &[f64; 4]| {
            let a = q.rows.row(0);
            (0..4).map(|k| a[k] * u[k]).sum::<f64>() - q.rows.rhs(0)
        };
        let sigma = nalgebra::Vector3::from(ni.point) - nalgebra::Vector3::from(nj.point);
        let w = sdot(&xi) - sdot(&xj);
        let h = sigma.norm_squared() - big_r * big_r;
        let hdot = 2.0 * sigma.dot(&w);
        let hddot = 2.0 * w.norm_squared() + 2.0 * sigma.dot(&(sddot(&xi, &ui) - sddot(&xj, &uj)));
        let want = hddot + k2 * hdot + k1 * h;
        let got = slack(&qi, &ui) + slack(&qj, &uj);
        assert!(
            (got - want).abs() <= 1e-5 * (1.0 + want.abs()),
            "case {case}: rows {got} against the condition {want}"
        );
        compared += 1;
    }
    assert!(compared > 500, "only {compared} pairs compared");
}

/// Two vehicles of one airspace 4 m apart at the same height, flying at each other at 0.8 m/s
/// each with the hover action; returns the least separation over 100 steps (5 s).
fn head_on(shield: Option<ShieldSettings>, threads: Option<usize>) -> (f64, Vec<u64>) {
    let ctbr = EnvSettings {
        action: quadshield::ActionSettings {
            action_mode: quadshield::ActionMode::Ctbr,
            ..Default::default()
        },
        ..settings(2)
    };
    let seeds = [0, 1];
    let mut run = Ready::new(&ctbr, &seeds, Autoreset::Disabled, threads, shield);
    let mut starts = vec![];
    for (x, v) in [(-2.0, 0.8), (2.0, -0.8)] {
        let mut s = state_at_rest([x, 0.0, 2.0]);
        s[7] = v; // body x = world x at rest
        starts.extend(s);
    }
    restart(&mut run, Some(&starts));
    let mut least = f64::INFINITY;
    let mut bits = vec![];
    for _ in 0..100 {
        run.step(&[0.0; 8]);
        least = least.min(run.reports[0].min_separation);
        bits.extend(run.reports.iter().map(|r| r.min_separation.to_bits()));
        if run.reports.iter().any(|r| r.terminated) {
            break;
        }
    }
    (least, bits)
}

#[test]
fn the_pairwise_rows_keep_two_vehicles_flying_at_each_other_apart() {
    let (unshielded, _) = head_on(None, None);
    assert!(unshielded < 0.0, "without a shield they meet: {unshielded}");
    let without_pairs = ShieldSettings {
        vehicles: false,
        ..ShieldSettings::default()
    };
    let blind = ShieldSettings {
        verify_vehicles: false,
        ..without_pairs
    };
    let (blind, _) = head_on(Some(blind), None);
    assert!(
        blind < 0.0,
        "a shield without pairwise rows and verified against each vehicle's world alone lets \
         them meet: {blind}"
    );
    // The airspace-wide verification alone keeps them apart (its manoeuvres brake them).
    let (verified, _) = head_on(Some(without_pairs), None);
    assert!(
        verified >= 0.0,
        "the airspace-wide verification keeps them apart: {verified}"
    );
    let (kept, log) = head_on(Some(ShieldSettings::default()), Some(1));
    assert!(kept > 0.0, "the pairwise rows keep them apart: {kept}");
    // They closed in before braking (from a 3.7 m gap; at the paper's sphere gains a closing
    // speed of 1.6 m/s has to start braking about 2 m out: measured 1.73 m).
    assert!(kept < 2.0, "{kept}");
    assert_eq!(log, head_on(Some(ShieldSettings::default()), Some(2)).1);
}

/// Each vehicle's goal: where its reference holds.
fn goals(b: &Batch) -> Vec<[f64; 3]> {
    use quadshield::Path;
    b.vehicles()
        .iter()
        .map(|v| v.reference.position(1e9))
        .collect()
}

#[test]
fn random_goals_are_apart_the_same_for_any_thread_count_and_kept_in_snapshots() {
    let s = EnvSettings {
        max_steps: 30,
        ..EnvSettings::airspace()
    };
    let n = 64;
    let mut outs = vec![];
    for threads in [Some(1), Some(2)] {
        let mut run = ready(s.clone(), n, Autoreset::NextStep, threads);
        restart(&mut run, None);
        let mut rng = Rng::new(9);
        let mut drawn = vec![goals(&run.b)];
        let mut twin: Option<Ready> = None;
        for step in 0..70 {
            let a: Vec<f32> = (0..4 * n).map(|_| rng.range(-0.2, 0.2) as f32).collect();
            run.step(&a);
            let g = goals(&run.b);
            for (i, gi) in g.iter().enumerate() {
                assert!((0..3).all(|k| (s.goals.low[k]..=s.goals.high[k]).contains(&gi[k])));
                for gj in &g[(i / 16) * 16..i] {
                    assert!(dist(gi, gj) >= s.goals.separation, "goals {gi:?} {gj:?}");
                }
            }
            // A batch restored from a snapshot tracks the same goals and flies on bit for bit,
            // through the resets that draw new ones.
            if let Some(t) = twin.as_mut() {
                t.step(&a);
                assert_eq!(goals(&t.b), g);
                assert_eq!(positions(t), positions(&run));
            }
            if step == 20 {
                let mut t = ready(s.clone(), n, Autoreset::NextStep, threads);
                t.b = Batch::from_bytes(&run.b.to_bytes()).unwrap();
                twin = Some(t);
            }
            drawn.push(g);
        }
        // Every vehicle was reset twice (30-step episodes): new goals each time.
        assert!(drawn[0].iter().zip(&drawn[70]).all(|(a, b)| a != b));
        outs.push((drawn, positions(&run)));
    }
    assert!(outs[0] == outs[1]);
}

/// Random motor actions for `steps` steps in `m` airspaces of `k`, starts drawn in a small box,
/// behind `shield`: (vehicle contacts, contacts where neither vehicle of the pair was reported
/// `unavoidable` earlier in its episode, `unavoidable` reports, the step outputs' bits).
fn crowd(
    shield: ShieldSettings,
    (m, k): (usize, usize),
    steps: usize,
    threads: Option<usize>,
) -> (usize, usize, usize, Vec<u64>) {
    let s = EnvSettings {
        arena_half_width: 3.0,
        start_position: [0.0, 0.0, 2.0],
        start_spread: [2.5, 2.5, 1.0],
        max_steps: 200,
        ..settings(k)
    };
    let n = m * k;
    let seeds: Vec<u64> = (0..n as u64).collect();
    let mut run = Ready::new(&s, &seeds, Autoreset::NextStep, threads, Some(shield));
    let mut rng = Rng::new(7);
    let mut flagged = vec![false; n];
    let (mut contacts, mut unflagged, mut resets, mut unavoidable) = (0, 0, 0, 0);
    let mut bits = vec![];
    let mut twin: Option<Ready> = None;
    let mut fresh: Option<Ready> = None;
    for step in 0..steps {
        let a: Vec<f32> = (0..4 * n).map(|_| rng.range(-1.0, 1.0) as f32).collect();
        run.step(&a);
        // Restored from a snapshot halfway (the shields' memories, rest balls included), a twin
        // flies on bit for bit.
        if let Some(t) = twin.as_mut() {
            t.step(&a);
            assert!(t.reports == run.reports, "step {step}");
        }
        if step == steps / 2 {
            let mut t = Ready::new(&s, &seeds, Autoreset::NextStep, threads, None);
            t.b = Batch::from_bytes(&run.b.to_bytes()).unwrap();
            twin = Some(t);
        }
        // Restored before every step (so its accepted flights are never reused but flown
        // again), a second twin flies the same bits.
        if let Some(t) = fresh.as_mut() {
            t.b = Batch::from_bytes(&t.b.to_bytes()).unwrap();
            t.step(&a);
            assert!(t.reports == run.reports, "step {step}, flights flown again");
        }
        if step == 0 {
            let mut t = Ready::new(&s, &seeds, Autoreset::NextStep, threads, None);
            t.b = Batch::from_bytes(&run.b.to_bytes()).unwrap();
            fresh = Some(t);
        }
        let p = positions(&run);
        for (i, r) in run.reports.iter().enumerate() {
            if r.was_reset {
                flagged[i] = false;
                resets += 1;
            }
            unavoidable += (r.shield.status == quadshield::ShieldStatus::Unavoidable) as usize;
            flagged[i] |= r.shield.status == quadshield::ShieldStatus::Unavoidable;
            bits.extend([r.min_separation.to_bits(), r.applied_input[0].to_bits()]);
        }
        for (i, r) in run.reports.iter().enumerate() {
            if !r.vehicle_collision {
                continue;
            }
            contacts += 1;
            let lo = i / k * k;
            let j = (lo..lo + k)
                .filter(|j| *j != i)
                .min_by(|a, b| dist(&p[i], &p[*a]).total_cmp(&dist(&p[i], &p[*b])))
                .unwrap();
            if !flagged[i] && !flagged[j] {
                unflagged += 1;
            }
        }
    }
    println!("{m} × {k}: {resets} resets, {unavoidable} unavoidable reports");
    (contacts, unflagged, unavoidable, bits)
}

/// The airspace-wide claim: from starts at rest and apart (every vehicle saved, their committed
/// flights apart), no two vehicles meet without one of them reported `unavoidable` first,
/// whatever the actions; against each vehicle's world alone, the same crowd meets unflagged.
/// The same bits on one thread and two (airspaces of 100 over three, across the batch's
/// parallel chunks, searched over grids).
#[test]
fn behind_the_airspace_verification_no_two_saved_vehicles_meet() {
    let (contacts, unflagged, unavoidable, _) =
        crowd(ShieldSettings::default(), (2, 32), 300, Some(1));
    println!("airspace-wide verification: {contacts} contact steps, {unflagged} unflagged");
    assert_eq!(unflagged, 0, "{contacts} contact steps");
    // The invariant held throughout (the resets' starts kept off the flights too): no pair was
    // ever reported.
    assert_eq!(unavoidable, 0);
    let blind = ShieldSettings {
        verify_vehicles: false,
        ..ShieldSettings::default()
    };
    let (c, u, _, _) = crowd(blind, (2, 32), 300, Some(1));
    println!("each vehicle verified alone: {c} contact steps, {u} unflagged");
    assert!(
        u > 0,
        "the crowd is dense enough to meet: {c} contact steps"
    );
    // With blends (a refused input's nearest saved blend toward it) the claim holds too.
    let blending = ShieldSettings {
        blend: 2,
        ..ShieldSettings::default()
    };
    let (c, u, unavoidable, _) = crowd(blending, (2, 32), 300, Some(1));
    println!("with blends: {c} contact steps, {u} unflagged");
    assert_eq!((u, unavoidable), (0, 0), "{c} contact steps");
    let (c, u, _, one) = crowd(ShieldSettings::default(), (3, 100), 60, Some(1));
    println!("airspaces of 100: {c} contact steps, {u} unflagged");
    assert_eq!(u, 0, "{c} contact steps");
    assert_eq!(
        one,
        crowd(ShieldSettings::default(), (3, 100), 60, Some(2)).3
    );
}
