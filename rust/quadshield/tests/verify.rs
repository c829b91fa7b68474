//! The verification's assumption, measured over the envelope: from a state in the rest set a
//! backup manoeuvre drifts less than `Verifier::tail`; and the verification's guarantee: flying
//! the filter's inputs, a vehicle that starts saved is never unsafe, whatever the nominal.

use quadshield::model::{self, STATE_DIM};
use quadshield::shield::{Manoeuvre, Plan, ShieldMemory, Verifier};
use quadshield::testing::adversarial::{state, unit};
use quadshield::*;

/// The settings and vehicles of the envelope: control periods, masses and inertias.
fn envelope() -> Vec<(EnvSettings, QuadParams)> {
    let mut out = vec![];
    for dt in [0.01, 0.02, 0.05, 0.08, 0.1] {
        for mass in [0.3, 0.5, 0.8] {
            for inertia_scale in [0.5, 1.0, 3.0] {
                let base = QuadParams::default();
                let p = QuadParams {
                    mass,
                    inertia: base.inertia.map(|j| j * inertia_scale),
                    ..base
                }
                .with_paper_motor_limits();
                let s = EnvSettings {
                    dt,
                    obstacles: Obstacles::Fixed(vec![]),
                    arena_half_width: 50.0,
                    ceiling: 100.0,
                    ground_height: -100.0,
                    params: p,
                    ..EnvSettings::default()
                };
                out.push((s, p));
            }
        }
    }
    out
}

/// A state in the rest set's bounds: speed, tilt and body rate up to the rest thresholds.
fn rest_state(rng: &mut Rng, speed: f64, sin_tilt: f64, rate: f64) -> State {
    let tilt = sin_tilt.asin() * rng.uniform();
    let w = unit(rng) * speed * rng.uniform();
    let om = unit(rng) * rate * rng.uniform();
    state(rng, nalgebra::Vector3::zeros(), w, om, tilt)
}

/// The speed, the sine of the tilt and the drift bound `Verifier::tail` of a start `x0`.
fn tail_of(x0: &State) -> (f64, f64, f64) {
    let w0 = (model::rotation(x0) * model::vel_body(x0)).norm();
    let n_z = model::rotation(x0)[(2, 2)];
    let st = (1.0 - n_z * n_z).max(0.0).sqrt();
    (w0, st, Verifier::tail(w0, st, model::rate_body(x0).norm()))
}

/// Flies manoeuvre `m` from `x0` for `steps` control steps: the farthest it drifts from `x0`
/// (m), the fastest it turns (rad/s) and its speed at the end (m/s).
fn fly_from(
    v: &Verifier,
    m: Manoeuvre,
    p: &QuadParams,
    world: &World<'_>,
    s: &EnvSettings,
    x0: &State,
    steps: usize,
) -> (f64, f64, f64) {
    let (mut x, mut plan, mut drift, mut peak) = (*x0, Plan::start(m), 0.0f64, 0.0f64);
    for _ in 0..steps {
        let (u, next) = v.input(plan, p, world, &x);
        plan = next;
        x = model::step(p, &x, &u, s.dt, s.substeps);
        drift = drift.max((0..3).map(|i| (x[i] - x0[i]).powi(2)).sum::<f64>().sqrt());
        peak = peak.max(model::rate_body(&x).norm());
    }
    (
        drift,
        peak,
        (model::rotation(&x) * model::vel_body(&x)).norm(),
    )
}

#[test]
fn from_rest_the_manoeuvres_drift_less_than_the_tail_bound() {
    let mut rng = Rng::new(17);
    let shield = Shield::new(ShieldSettings::default()).unwrap();
    let v = *shield.verifier().unwrap();
    let (speed, sin_tilt, rate) = Verifier::rest_bounds();
    let mut worst = 0.0f64;
    let mut cases = 0;
    for (s, p) in envelope() {
        let world = World::of(&s, &[]);
        let steps = (20.0 / s.dt) as usize;
        for _ in 0..40 {
            let x0 = rest_state(&mut rng, speed, sin_tilt, rate);
            let (w0, st, bound) = tail_of(&x0);
            // (The nominal plant's manoeuvres: the lean flies under a disturbance only.)
            for m in Manoeuvre::ALL.into_iter().filter(|m| !m.is_robust_only()) {
                let (drift, _, w) = fly_from(&v, m, &p, &world, &s, &x0, steps);
                // It came to rest.
                assert!(w < 1e-3, "{m:?} dt {} did not settle: {w}", s.dt);
                if bound > 1e-6 && drift / bound > worst {
                    worst = drift / bound;
                    println!(
                        "{m:?} dt {} mass {} J×{:.1}: drift {drift:.4} bound {bound:.4} \
                         (speed {w0:.3}, sin tilt {st:.3}, rate {:.3})",
                        s.dt,
                        p.mass,
                        p.inertia[0] / 0.0023,
                        model::rate_body(&x0).norm()
                    );
                }
                cases += 1;
            }
        }
    }
    println!("{cases} flights from rest: worst drift / bound = {worst:.3}");
    assert!(cases > 3000);
    assert!(worst <= 1.0, "the drift exceeds the tail bound: {worst}");
}

#[test]
fn a_saved_vehicle_stays_safe_whatever_the_nominal() {
    // Constant, square-wave and random nominal actions among spheres, in a small arena, at
    // several control periods, without blends and with: every state the filter leads to is
    // safe and saved.
    let mut rng = Rng::new(5);
    let mut flown = 0;
    for (dt, blend) in [0.02, 0.05, 0.1]
        .into_iter()
        .flat_map(|dt| [(dt, 0), (dt, 2)])
    {
        let mut s = testing::mid_air(testing::field(4, 8));
        s.dt = dt;
        s.arena_half_width = 3.0;
        s.ceiling = 4.0;
        let seeds: Vec<u64> = (0..64).collect();
        let mut r = testing::Ready::new(
            &s,
            &seeds,
            Autoreset::NextStep,
            None,
            Some(ShieldSettings {
                blend,
                ..ShieldSettings::default()
            }),
        );
        let mut acts = vec![0f32; 64 * 4];
        let constant: Vec<f32> = (0..64 * 4).map(|_| rng.range(-1.0, 1.0) as f32).collect();
        for step in 0..400 {
            for (i, a) in acts.iter_mut().enumerate() {
                *a = match (i / 4) % 3 {
                    0 => constant[i],
                    1 => {
                        if (step / 10) % 2 == 0 {
                            constant[i]
                        } else {
                            -constant[i]
                        }
                    }
                    _ => rng.range(-1.0, 1.0) as f32,
                };
            }
            r.step(&acts);
            for (rep, v) in r.reports.iter().zip(r.b.vehicles()) {
                if rep.was_reset {
                    continue;
                }
                flown += 1;
                // A vehicle the shield does not report unavoidable is never unsafe.
                let unavoidable = rep.shield.status == ShieldStatus::Unavoidable;
                let unsafe_ = rep.collision || rep.ground_contact || rep.out_of_bounds;
                assert!(
                    !unsafe_ || unavoidable,
                    "unsafe without a warning at dt {dt}: {rep:?}"
                );
                assert!(!unsafe_, "unsafe at dt {dt}: {rep:?} {:?}", v.state);
                assert!(v.shield_memory.saved_by.is_some(), "not saved: {rep:?}");
            }
        }
    }
    assert!(flown > 140_000);
    let _ = (STATE_DIM, ShieldMemory::default());
}

#[test]
fn a_small_adversarial_search_finds_no_avoidable_contact() {
    // The bench's search (`--bench shield_safety -- adversarial`) on fewer vehicles: every
    // contact is flagged `unavoidable` before it, and none is avoided by an unshielded brake,
    // dodge or climb flown from the same start.
    use quadshield::testing::adversarial::{cases, fly, groups, Totals};
    let mut all = Totals::default();
    for (gi, g) in groups(&[0.02, 0.1], 8).iter().enumerate() {
        let mut rng = Rng::new(50 + gi as u64);
        let cs = cases(g, 45, &mut rng);
        for o in fly(g, &cs, 150, ShieldSettings::default(), 9 * gi as u64) {
            all.add(&o);
        }
    }
    assert!(all.steps > 40_000, "{all:?}");
    assert!(all.contacts > 0, "the search has doomed starts: {all:?}");
    assert_eq!(all.flagged, all.contacts, "{all:?}");
    assert_eq!(all.avoidable, 0, "{all:?}");
}

/// A random vehicle and control period inside the verified shield's envelope
/// (`Verifier::check_vehicle`, `Verifier::DT_ENVELOPE`, `MIN_BODY_RATE_LIMIT`): gravity, thrust
/// over weight, roll and pitch authority (through the inertia and the arm), the yaw moment,
/// sub-steps and the body-rate limit, each drawn across its whole range.
fn envelope_draw(rng: &mut Rng) -> (EnvSettings, QuadParams) {
    let log = |rng: &mut Rng, lo: f64, hi: f64| (lo.ln() + rng.uniform() * (hi / lo).ln()).exp();
    let (g_lo, g_hi) = Verifier::GRAVITY_ENVELOPE;
    let (lo_max, hi_min, hi_max) = Verifier::THRUST_ENVELOPE;
    let (a_lo, a_hi) = Verifier::AUTHORITY_ENVELOPE;
    let (dt_lo, dt_hi) = Verifier::DT_ENVELOPE;
    let base = QuadParams::default();
    let mut p = QuadParams {
        mass: log(rng, 0.05, 5.0),
        gravity: rng.range(g_lo, g_hi),
        arm_length: log(rng, 0.05, 0.5),
        k_moment: rng.range(0.0, 0.05),
        ..base
    };
    let w = p.mass * p.gravity / p.k_thrust;
    // Corners of the thrust range a third of the time each.
    let lo = match rng.uniform() {
        u if u < 0.33 => 0.0,
        u if u < 0.66 => lo_max,
        _ => rng.range(0.0, lo_max),
    };
    let hi = match rng.uniform() {
        u if u < 0.33 => hi_min,
        u if u < 0.66 => hi_max,
        _ => rng.range(hi_min, hi_max),
    };
    p.motor_min = lo * w / 4.0;
    p.motor_max = hi * w / 4.0;
    // Inertia for an authority across the envelope (the ends a quarter of the time each), the
    // yaw inertia from the paper's ratio.
    let a = match rng.uniform() {
        u if u < 0.25 => a_lo,
        u if u < 0.5 => a_hi,
        _ => log(rng, a_lo, a_hi),
    };
    let j = p.arm_length * p.k_thrust * (p.motor_max - p.motor_min) / a;
    p.inertia = [j, j, j * base.inertia[2] / base.inertia[0]];
    let dt = [dt_lo, dt_hi, log(rng, dt_lo, dt_hi)][(rng.uniform() * 3.0) as usize % 3];
    let s = EnvSettings {
        dt,
        substeps: 1 + (rng.uniform() * 3.0) as usize,
        max_body_rate: log(rng, Verifier::MIN_BODY_RATE_LIMIT, 50.0),
        params: p,
        ..EnvSettings::default()
    };
    Verifier::check_vehicle(&p).expect("drawn inside the envelope");
    (s, p)
}

#[test]
fn over_the_whole_envelope_the_rest_set_drifts_within_the_tail_bound() {
    // The drift bound and the rate the manoeuvres reach from rest, at random points of every
    // setting's envelope (not only the paper's vehicle): what lets the verified shield accept
    // every vehicle that `Verifier::check_vehicle` accepts.
    let mut rng = Rng::new(23);
    let shield = Shield::new(ShieldSettings::default()).unwrap();
    let v = *shield.verifier().unwrap();
    let (speed, sin_tilt, rate) = Verifier::rest_bounds();
    let (mut worst, mut peak, mut cases) = (0.0f64, 0.0f64, 0);
    for _ in 0..300 {
        let (mut s, p) = envelope_draw(&mut rng);
        s.obstacles = Obstacles::Fixed(vec![]);
        (s.arena_half_width, s.ceiling, s.ground_height) = (50.0, 100.0, -100.0);
        let world = World::of(&s, &[]);
        let steps = (15.0 / s.dt) as usize;
        for _ in 0..6 {
            let x0 = rest_state(&mut rng, speed, sin_tilt, rate);
            let (_, _, bound) = tail_of(&x0);
            for m in Manoeuvre::ALL.into_iter().filter(|m| !m.is_robust_only()) {
                let (drift, turn, w) = fly_from(&v, m, &p, &world, &s, &x0, steps);
                peak = peak.max(turn);
                assert!(w < 1e-3, "{m:?} did not settle ({w}) at {s:?}");
                if bound > 1e-6 {
                    worst = worst.max(drift / bound);
                }
                cases += 1;
            }
        }
    }
    println!(
        "{cases} flights over the envelope: worst drift / bound {worst:.3}, peak rate {peak:.2}"
    );
    assert!(worst <= 1.0, "the drift exceeds the tail bound: {worst}");
    assert!(
        peak < 0.5 * Verifier::MIN_BODY_RATE_LIMIT,
        "peak rate {peak}"
    );
}

#[test]
fn at_random_settings_of_the_envelope_a_saved_vehicle_is_never_unsafe_unwarned() {
    // The claim as a property: random settings inside the envelope, random starts (saved or
    // not), constant, square-wave and random nominals among spheres in a small arena. Every
    // unsafe event comes after an `unavoidable` report of its episode; a vehicle not reported
    // unavoidable is never unsafe.
    let mut rng = Rng::new(41);
    let (mut flown, mut events, mut warned_events) = (0, 0, 0);
    for draw in 0..16 {
        let (env, _) = envelope_draw(&mut rng);
        let mut s = testing::mid_air(testing::field(3, 6));
        s.arena_half_width = 3.0;
        s.ceiling = 4.0;
        s.start_noise = 1.0;
        let s = EnvSettings {
            dt: env.dt,
            substeps: env.substeps,
            max_body_rate: env.max_body_rate,
            params: env.params,
            ..s
        };
        let n = 24;
        let seeds: Vec<u64> = (0..n as u64).map(|k| 1000 * draw + k).collect();
        let mut r = testing::Ready::new(
            &s,
            &seeds,
            Autoreset::NextStep,
            None,
            Some(ShieldSettings::default()),
        );
        let constant: Vec<f32> = (0..n * 4).map(|_| rng.range(-1.0, 1.0) as f32).collect();
        let mut acts = vec![0f32; n * 4];
        let mut warned = vec![false; n];
        let steps = (8.0 / s.dt) as usize;
        for step in 0..steps {
            for (i, a) in acts.iter_mut().enumerate() {
                *a = match (i / 4) % 3 {
                    0 => constant[i],
                    1 if (step / 10) % 2 == 0 => constant[i],
                    1 => -constant[i],
                    _ => rng.range(-1.0, 1.0) as f32,
                };
            }
            r.step(&acts);
            for (k, rep) in r.reports.iter().enumerate() {
                if rep.was_reset {
                    warned[k] = false;
                    continue;
                }
                flown += 1;
                warned[k] |= rep.shield.status == ShieldStatus::Unavoidable;
                let unsafe_ =
                    rep.collision || rep.ground_contact || rep.out_of_bounds || rep.diverged;
                if unsafe_ {
                    events += 1;
                    warned_events += warned[k] as usize;
                    assert!(
                        warned[k],
                        "unsafe without a warning (draw {draw}): {rep:?} at {s:?}"
                    );
                }
            }
        }
    }
    println!("{flown} vehicle-steps over 16 draws of the envelope: {events} unsafe events, {warned_events} warned");
    assert!(flown > 20_000);
}

/// `blend`: where the verification refuses the QP's input, the input flown is the backup's, as
/// without it, or one of the inputs 1/2, 1/4, 1/8 of the way from the backup's toward the QP's,
/// whose successor is saved; among random nominals near a sphere some refusals fly one.
#[test]
fn a_blend_flies_a_saved_input_between_the_backups_and_the_qps() {
    use nalgebra::Vector3;
    use quadshield::shield::Verdict;
    let s = EnvSettings {
        obstacles: Obstacles::Fixed(vec![]),
        ..EnvSettings::default()
    };
    let spheres = [Sphere {
        center: [0.0, 0.0, 2.5],
        radius: 0.5,
    }];
    let world = World::of(&s, &spheres);
    let p = s.params;
    let shield = |blend, verify| {
        Shield::new(ShieldSettings {
            blend,
            verify,
            ..ShieldSettings::default()
        })
        .unwrap()
    };
    let (plain, blending, qp) = (shield(0, true), shield(3, true), shield(0, false));
    let v = *plain.verifier().unwrap();
    let saved = |x: &State| matches!(v.saving(&p, &world, x, None), Verdict::Saved { .. });
    let mut rng = Rng::new(11);
    let (mut refused, mut blended) = (0, 0);
    for _ in 0..10_000 {
        // A start 1–2.5 m from the sphere's centre, mostly flying at it.
        let dir = unit(&mut rng);
        let centre = Vector3::new(0.0, 0.0, 2.5);
        let r = centre + dir * rng.range(1.0, 2.5);
        let w = -dir * rng.range(0.0, 4.0) + unit(&mut rng) * 0.5;
        let om = unit(&mut rng) * rng.range(0.0, 1.0);
        let tilt = rng.range(0.0, 0.4);
        let x = state(&mut rng, r, w, om, tilt);
        if !saved(&x) {
            continue;
        }
        let u_nom: Input = std::array::from_fn(|_| rng.range(p.motor_min, p.motor_max));
        let (backup, report) = plain.filter(&p, &world, &x, &u_nom, &mut ShieldMemory::default());
        if report.status != ShieldStatus::Backup {
            continue;
        }
        refused += 1;
        let (answer, _) = qp.filter(&p, &world, &x, &u_nom, &mut ShieldMemory::default());
        let mut memory = ShieldMemory::default();
        let (b, report) = blending.filter(&p, &world, &x, &u_nom, &mut memory);
        assert_eq!(report.status, ShieldStatus::Backup);
        assert!(memory.saved_by.is_some());
        if b == backup {
            continue;
        }
        blended += 1;
        let on_segment = [0.5, 0.25, 0.125]
            .into_iter()
            .any(|alpha| (0..4).all(|k| b[k] == backup[k] + alpha * (answer[k] - backup[k])));
        assert!(on_segment, "{b:?} is no blend of {backup:?} and {answer:?}");
        assert!(
            saved(&model::step(&p, &x, &b, s.dt, s.substeps)),
            "{x:?} {b:?}"
        );
    }
    println!("{refused} refusals, {blended} flew a blend");
    assert!(
        refused > 100 && blended > 10,
        "{refused} refusals, {blended} blends"
    );
}
