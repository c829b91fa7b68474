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
            let w0 = (model::rotation(&x0) * model::vel_body(&x0)).norm();
            let n_z = model::rotation(&x0)[(2, 2)];
            let st = (1.0 - n_z * n_z).max(0.0).sqrt();
            let bound = Verifier::tail(w0, st, model::rate_body(&x0).norm());
            for m in Manoeuvre::ALL {
                let mut x = x0;
                let mut plan = Plan::start(m);
                let mut drift = 0.0f64;
                for _ in 0..steps {
                    let (u, next) = v.input(plan, &p, &world, &x);
                    plan = next;
                    x = model::step(&p, &x, &u, s.dt, s.substeps);
                    let d = (0..3).map(|i| (x[i] - x0[i]).powi(2)).sum::<f64>().sqrt();
                    drift = drift.max(d);
                }
                // It came to rest.
                let w = (model::rotation(&x) * model::vel_body(&x)).norm();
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
    // several control periods: every state the filter leads to is safe and saved.
    let mut rng = Rng::new(5);
    let mut flown = 0;
    for dt in [0.02, 0.05, 0.1] {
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
            Some(ShieldSettings::default()),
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
    assert!(flown > 70_000);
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
