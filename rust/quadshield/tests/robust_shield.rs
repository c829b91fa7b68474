//! The robust shield under the realistic preset (`docs/disturbance.md`): over more than 100 000
//! vehicle-steps of random actions and PD tracking in fields of 1–8 spheres and of PD tracking
//! through the paper's sphere, it has at most a hundredth of the plain shield's contacts
//! (collisions and ground contacts; measured 1 against 387) and at most a fifth of its unsafe
//! events (contacts and exits from the arena; 5 against 711) in the same runs, and the plain
//! shield shows them (so the robust elements matter). Not zero: these runs have one collision
//! in 160 000 vehicle-steps (PD tracking in a field, a vehicle drawn 8 % heavy, after 125
//! steps), where the larger runs of `docs/disturbance.md` have none in 4.35 M; and where
//! earlier shields had contacts in those runs, this one has none (the second test).

use quadshield::testing::{self, Policy};
use quadshield::*;

/// Fields of 1–8 spheres and the paper scenario, both under the realistic preset.
fn realistic_scenarios() -> (EnvSettings, EnvSettings) {
    let realistic = DisturbanceSettings::realistic();
    let field = EnvSettings {
        disturbance: realistic,
        ..testing::field(1, 8)
    };
    let paper = EnvSettings {
        disturbance: realistic,
        ..EnvSettings::default()
    };
    (field, paper)
}

#[test]
fn the_robust_shield_keeps_a_hundredth_of_the_plain_shields_contacts() {
    let (field, paper) = realistic_scenarios();
    // Per shield: contacts (collisions + ground), all unsafe events, vehicle-steps.
    let mut contacts = [0u64; 2];
    let mut totals = [0u64; 2];
    let mut steps = [0u64; 2];
    for (k, shield) in [ShieldSettings::default(), ShieldSettings::plain()]
        .into_iter()
        .enumerate()
    {
        for (s, policy, n, len) in [
            (&field, Policy::Random, 256, 250),
            (&field, Policy::Pd(16.0, 8.0), 128, 500),
            (&paper, Policy::Pd(16.0, 8.0), 32, 1000),
        ] {
            let seeds: Vec<u64> = (0..n as u64).map(|i| 7_000 + i).collect();
            let t = testing::run(s, Some(shield), &seeds, len, policy, 11);
            contacts[k] += t.collisions + t.ground;
            totals[k] += t.collisions + t.ground + t.oob;
            steps[k] += t.steps;
        }
    }
    let [robust, plain] = totals;
    println!(
        "robust {robust} ({} contacts) / plain {plain} ({} contacts) unsafe events in {steps:?} \
         vehicle-steps",
        contacts[0], contacts[1]
    );
    assert!(steps[0] >= 100_000 && steps[1] >= 100_000, "{steps:?}");
    assert!(
        plain >= 50 && contacts[1] >= 100,
        "the plain shield should show unsafe events and contacts: {plain}, {}",
        contacts[1]
    );
    assert!(
        100 * contacts[0] <= contacts[1],
        "robust contacts {} against plain {}",
        contacts[0],
        contacts[1]
    );
    assert!(5 * robust <= plain, "robust {robust} against plain {plain}");
}

/// Where the shield before its attitude bound and its farthest-flight fallback had contacts, in
/// the `disturbed` bench's runs (`docs/disturbance.md`), it has none: PD tracking on the paper
/// scenario of the held-out run (`QS_SEED=2`: a light vehicle, seed 200 249, met the ground
/// after 835 steps) and random actions in fields of the documented run (with the fallback alone,
/// a heavy vehicle, seed 102 000, turned over and met the ground). 768 000 vehicle-steps.
#[test]
fn the_robust_shield_has_no_contact_where_it_had_them() {
    let (field, paper) = realistic_scenarios();
    let shield = Some(ShieldSettings::default());
    // (The bench's vehicles `i + 100 000 k` and action stream `k + 77` of run k.)
    for (s, policy, k, n, len) in [
        (&paper, Policy::Pd(16.0, 8.0), 2, 256, 1000),
        (&field, Policy::Random, 1, 2048, 250),
    ] {
        let seeds: Vec<u64> = (0..n as u64).map(|i| i + 100_000 * k).collect();
        let t = testing::run(s, shield, &seeds, len, policy, k + 77);
        println!(
            "{policy:?}: {} vehicle-steps, {} collisions, {} ground contacts, {} out",
            t.steps, t.collisions, t.ground, t.oob
        );
        assert!(t.steps >= 250_000, "{}", t.steps);
        assert_eq!((t.collisions, t.ground), (0, 0), "{policy:?}");
    }
}

/// The paper scenario under the realistic preset, the MPC behind the robust shield: the margin's
/// sphere covers the circle's centre, so the MPC that knows nothing of the sphere is held off it
/// and mostly slides round inside (not round the circle's centre); with its detour (1 m) it goes
/// round the outside. Measured here: 13 of these 24 vehicles go round with the detour, 5
/// without; the 100 vehicles of the `circle` bench are in `docs/disturbance.md`.
#[test]
fn the_mpc_with_its_detour_goes_round_the_paper_circle_behind_the_robust_shield() {
    let seeds: Vec<u64> = (0..24).map(|i| 9_000 + i).collect();
    let s = EnvSettings {
        disturbance: DisturbanceSettings::realistic(),
        ..EnvSettings::default()
    };
    let shield = Some(ShieldSettings::default());
    let count = |rounds: &[testing::Round]| rounds.iter().filter(|r| r.round).count();
    let with = testing::circle_rounds(&s, shield, &seeds, Policy::MpcDetour(1.0));
    let without = testing::circle_rounds(&s, shield, &seeds, Policy::Mpc);
    let masses: Vec<String> = with
        .iter()
        .map(|r| format!("{:.2}", r.mass_ratio))
        .collect();
    println!(
        "round the circle: with the detour {} of {}, without {}; mass ratios {masses:?}",
        count(&with),
        seeds.len(),
        count(&without)
    );
    assert!(2 * count(&with) >= seeds.len(), "{}", count(&with));
    assert!(count(&with) >= count(&without) + seeds.len() / 4);
}
