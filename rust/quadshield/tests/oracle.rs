//! The escape search and the avoidability oracle (`quadshield::testing::oracle`), checked both
//! ways: from a state a manoeuvre saves it finds an escape that replays safely to a saved state,
//! and from a state no input can save it finds none; the shield flies the escape its own search
//! finds where its manoeuvres give up. The counts of the states the shield gives up on that the
//! oracle saves are the bench's (`cargo bench -p quadshield --bench shield_safety -- oracle`)
//! and the last test's below.

use quadshield::model;
use quadshield::shield::{ShieldSettings, ShieldStatus, Verdict, Verifier};
use quadshield::testing::adversarial::{self, Start};
use quadshield::testing::oracle::{self, avoid, OracleSettings};
use quadshield::*;

fn open_arena() -> EnvSettings {
    EnvSettings {
        obstacles: Obstacles::Fixed(vec![]),
        ..EnvSettings::default()
    }
}

/// Level and rising at `speed` (m/s), `below` (m) under the ceiling.
fn rising(s: &EnvSettings, below: f64, speed: f64) -> State {
    let mut x = model::state_at_rest([0.0, 0.0, s.ceiling - below]);
    x[9] = speed;
    x
}

/// An escape the oracle returns is one: replayed on the model it meets no unsafe state and ends
/// at a state the verifier saves.
#[test]
fn an_escape_replays_to_a_saved_state() {
    let s = open_arena();
    let p = s.params;
    let v = Verifier::new(&ShieldSettings::default());
    let world = World::of(&s, &[]);
    // 2 m below the ceiling at 2 m/s: the brake alone saves it, the search finds a way too.
    let x0 = rising(&s, 2.0, 2.0);
    let e = avoid(&p, &v, &world, &x0, &OracleSettings::default(), &mut 0).expect("an escape");
    let mut x = x0;
    for u in &e.inputs {
        x = model::step(&p, &x, u, s.dt, s.substeps);
        assert!(!world.unsafe_state(&x), "unsafe on the replay at {x:?}");
    }
    assert_eq!(x, e.end);
    assert!(matches!(
        v.saving(&p, &world, &x, None),
        Verdict::Saved { .. }
    ));
}

/// Where physics leaves no way (5 cm under the ceiling, rising at 5 m/s: stopping needs
/// 250 m/s²), the search finds none.
#[test]
fn where_no_input_saves_the_oracle_finds_nothing() {
    let s = open_arena();
    let p = s.params;
    let v = Verifier::new(&ShieldSettings::default());
    let world = World::of(&s, &[]);
    let x0 = rising(&s, 0.05, 5.0);
    assert!(avoid(&p, &v, &world, &x0, &OracleSettings::default(), &mut 0).is_none());
}

/// Level, rising at 3 m/s, 0.9 m under the ceiling: the paper's motors cannot shed that speed
/// level (their least thrust is 0.8 of the weight), a vehicle that rolls away from level can.
/// The oracle finds the way, and the shield saves the start.
#[test]
fn below_the_ceiling_a_tilted_brake_saves_what_level_braking_cannot() {
    let s = open_arena();
    let p = s.params;
    let v = Verifier::new(&ShieldSettings::default());
    let world = World::of(&s, &[]);
    let x0 = rising(&s, 0.9, 3.0);
    let e = avoid(&p, &v, &world, &x0, &OracleSettings::default(), &mut 0);
    println!(
        "oracle: {:?}",
        e.as_ref().map(|e| (e.inputs.len(), e.closest))
    );
    assert!(e.is_some(), "the oracle finds no escape");
    let verdict = v.saving(&p, &world, &x0, None);
    println!("verdict: {verdict:?}");
    assert!(matches!(verdict, Verdict::Saved { .. }), "{verdict:?}");
}

/// One vehicle of group settings `env` flown from `x0` under the hover action behind `shield` for
/// `steps` steps (or to its first unsafe event); its reports, and the batch at the step `keep`.
fn fly_from(
    env: &EnvSettings,
    x0: &State,
    shield: ShieldSettings,
    steps: usize,
    keep: usize,
) -> (Vec<StepReport>, Option<Vec<u8>>) {
    let mut b = Batch::new(env.clone(), 1, Autoreset::Disabled, Some(1)).unwrap();
    b.set_shield(Some(shield)).unwrap();
    let d = b.obs_dim();
    let (mut obs, mut fo) = (vec![0f32; d], vec![0f32; d]);
    b.reset(Some(&[0]), Some(x0.as_slice()), None, &mut obs)
        .unwrap();
    let hover = env.params.input_to_action(env.params.hover_input()) as f32;
    let mut out = vec![];
    let mut kept = None;
    for k in 0..steps {
        if k == keep {
            kept = Some(b.to_bytes());
        }
        let mut r = [StepReport::default()];
        b.step(&[hover; 4], &mut obs, &mut r, &mut fo).unwrap();
        out.push(r[0]);
        if r[0].terminated {
            break;
        }
    }
    (out, kept)
}

/// Where no manoeuvre saves the state and an escape exists, the shield flies the escape its
/// search finds (status `backup`) instead of reporting `unavoidable`, and meets no unsafe state;
/// without the search it reports `unavoidable`. A batch restored from a snapshot taken during
/// the escape flies on the same to the last bit, and so do its copies on one thread and on two.
#[test]
fn where_the_manoeuvres_give_up_the_shield_flies_the_escape_it_finds() {
    let off = ShieldSettings {
        escape_search: false,
        ..ShieldSettings::default()
    };
    let v = Verifier::new(&off);
    let mut rng = Rng::new(5);
    // The first report of the adversarial search's family (without the escape search) from
    // which the oracle finds an escape, the hover action behind that shield meets
    // `unavoidable`, and the default shield's own search finds an escape too.
    let (env, x0) = adversarial::groups(&[0.05], 11)
        .into_iter()
        .find_map(|g| {
            let cases: Vec<_> = adversarial::cases(&g, 90, &mut rng)
                .into_iter()
                .filter(|c| matches!(c.0, Start::Approach { .. } | Start::Rising { .. }))
                .collect();
            let spheres = match &g.settings.obstacles {
                Obstacles::Fixed(sp) => sp.clone(),
                Obstacles::Random => vec![],
            };
            let world = World::of(&g.settings, &spheres);
            let o = OracleSettings::default();
            let first = |x: &State, s| {
                fly_from(&g.settings, x, s, 1, usize::MAX).0[0]
                    .shield
                    .status
            };
            let found = adversarial::fly(&g, &cases, 120, off, 3)
                .into_iter()
                .filter_map(|o| o.first_unavoidable.map(|(_, x)| x))
                .filter(|x| avoid(&g.settings.params, &v, &world, x, &o, &mut 0).is_some())
                .find(|x| {
                    first(x, off) == ShieldStatus::Unavoidable
                        && first(x, ShieldSettings::default()) == ShieldStatus::Backup
                });
            found.map(|x| (g.settings.clone(), x))
        })
        .expect("a report the oracle saves");
    let (without, _) = fly_from(&env, &x0, off, 60, usize::MAX);
    assert_eq!(without[0].shield.status, ShieldStatus::Unavoidable);
    let (with, kept) = fly_from(&env, &x0, ShieldSettings::default(), 60, 3);
    assert_eq!(with[0].shield.status, ShieldStatus::Backup);
    assert_eq!(
        with[0].shield.manoeuvre, None,
        "the escape, not a manoeuvre"
    );
    for (k, r) in with.iter().enumerate() {
        let unsafe_ = r.collision || r.ground_contact || r.out_of_bounds || r.diverged;
        assert!(!unsafe_, "unsafe at step {k}: {r:?}");
        assert_ne!(r.shield.status, ShieldStatus::Unavoidable, "step {k}");
    }
    // Restored three steps into the escape, the batch flies on the same.
    let mut b = Batch::from_bytes(&kept.expect("kept")).unwrap();
    let hover = env.params.input_to_action(env.params.hover_input()) as f32;
    let d = b.obs_dim();
    let (mut obs, mut fo) = (vec![0f32; d], vec![0f32; d]);
    for (k, want) in with.iter().enumerate().skip(3) {
        let mut r = [StepReport::default()];
        b.step(&[hover; 4], &mut obs, &mut r, &mut fo).unwrap();
        assert_eq!(r[0], *want, "step {k} after the restore");
    }
    // Copies of it in one batch (each searching on its own), on one thread and on two: the
    // same bits.
    let n = 300;
    let fly_many = |threads: usize| {
        let mut b = Batch::new(env.clone(), n, Autoreset::Disabled, Some(threads)).unwrap();
        b.set_shield(Some(ShieldSettings::default())).unwrap();
        let d = b.obs_dim();
        let (mut obs, mut fo) = (vec![0f32; n * d], vec![0f32; n * d]);
        let states: Vec<f64> = (0..n).flat_map(|_| x0).collect();
        b.reset(Some(&vec![0; n]), Some(&states), None, &mut obs)
            .unwrap();
        let mut r = vec![StepReport::default(); n];
        let mut out = vec![];
        for _ in 0..20 {
            b.step(&vec![hover; 4 * n], &mut obs, &mut r, &mut fo)
                .unwrap();
            out.push(r.clone());
        }
        let mut x = vec![0.0; n * 13];
        b.write_states(&mut x);
        (out, x)
    };
    let (one, two) = (fly_many(1), fly_many(2));
    assert_eq!(one.0[0][0], with[0], "a copy flies as the vehicle alone");
    assert!(one == two, "one thread and two differ");
}

// Of the family below, the first `unavoidable` reports the oracle saves, as measured behind the
// default shield of this build (its manoeuvres, then its escape search): none of 107 (without
// the escape search 39 of 148; with the four manoeuvres before the far dodge, the roll-over and
// the snap 63 of 172). The target, held: a change that loses ground fails.

/// The adversarial search's approach, ceiling and rest starts in the paper's period, both
/// arenas and inertias: from the state of every first `unavoidable` report, the oracle looks
/// for an escape; where it finds one the shield gave up on a state that a manoeuvre saves.
#[test]
fn of_the_starts_the_shield_gives_up_on_the_oracle_saves_none() {
    let (groups, reports) = oracle::family(&[0.05], 180, 120, 11, ShieldSettings::default());
    let found: Vec<&oracle::Report> = reports
        .iter()
        .filter(|r| oracle::avoid_report(&groups, r, &OracleSettings::default()).is_some())
        .collect();
    let kind = |f: &dyn Fn(&Start) -> bool| found.iter().filter(|r| f(&r.start)).count();
    println!(
        "{} first unavoidable reports, the oracle saves {} (approach {}, rising {}, rest {})",
        reports.len(),
        found.len(),
        kind(&|s| matches!(s, Start::Approach { .. })),
        kind(&|s| matches!(s, Start::Rising { .. })),
        kind(&|s| matches!(s, Start::Rest)),
    );
    assert!(
        !reports.is_empty(),
        "the search reached no unavoidable state"
    );
    assert!(found.is_empty(), "{found:?}");
}
