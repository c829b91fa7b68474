//! The avoidability oracle (`quadshield::testing::oracle`), checked both ways: from a state a
//! manoeuvre saves it finds an escape that replays safely to a saved state, and from a state
//! no input can save it finds none. The counts of the states the shield gives up on that the
//! oracle saves are the bench's (`cargo bench -p quadshield --bench shield_safety -- oracle`)
//! and the last test's below.

use quadshield::model;
use quadshield::shield::{ShieldSettings, Verdict, Verifier};
use quadshield::testing::adversarial::Start;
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
    let e = avoid(&s, &p, &v, &world, &x0, &OracleSettings::default()).expect("an escape");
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
    assert!(avoid(&s, &p, &v, &world, &x0, &OracleSettings::default()).is_none());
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
    let e = avoid(&s, &p, &v, &world, &x0, &OracleSettings::default());
    println!(
        "oracle: {:?}",
        e.as_ref().map(|e| (e.inputs.len(), e.closest))
    );
    assert!(e.is_some(), "the oracle finds no escape");
    let verdict = v.saving(&p, &world, &x0, None);
    println!("verdict: {verdict:?}");
    assert!(matches!(verdict, Verdict::Saved { .. }), "{verdict:?}");
}

/// The most first `unavoidable` reports of the family below that the oracle saves, as measured
/// with the seven manoeuvres of this build: 39 of 148 (63 of 172 with the four before the far
/// dodge, the roll-over and the snap). The target is 0; this bound keeps a change from losing
/// ground.
const FAMILY_AVOIDABLE_AT_MOST: usize = 39;

/// The adversarial search's approach, ceiling and rest starts in the paper's period, both
/// arenas and inertias: from the state of every first `unavoidable` report, the oracle looks
/// for an escape; where it finds one the shield gave up on a state that a manoeuvre saves.
#[test]
fn of_the_starts_the_shield_gives_up_on_the_oracle_saves_no_more_than_measured() {
    let (groups, reports) = oracle::family(&[0.05], 180, 120, 11);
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
    assert!(found.len() <= FAMILY_AVOIDABLE_AT_MOST, "{found:?}");
}
