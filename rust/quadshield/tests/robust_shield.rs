//! The robust shield under the realistic preset (`docs/disturbance.md`): over more than 100 000
//! vehicle-steps of random actions and PD tracking in fields of 1–8 spheres, it keeps at most a
//! fifth of the unsafe events (collisions, ground contacts, exits from the arena) of the plain
//! shield in the same runs, and the plain shield shows them (so the robust elements matter).

use quadshield::testing::{self, Policy, Tally};
use quadshield::*;

fn unsafe_events(t: &Tally) -> u64 {
    t.collisions + t.ground + t.oob
}

#[test]
fn the_robust_shield_keeps_a_fifth_of_the_plain_shields_unsafe_events() {
    let field = EnvSettings {
        disturbance: DisturbanceSettings::realistic(),
        ..testing::field(1, 8)
    };
    let mut totals = [0u64; 2];
    let mut steps = [0u64; 2];
    for (k, shield) in [ShieldSettings::default(), ShieldSettings::plain()]
        .into_iter()
        .enumerate()
    {
        for (policy, n, len) in [
            (Policy::Random, 256, 250),
            (Policy::Pd(16.0, 8.0), 128, 500),
        ] {
            let seeds: Vec<u64> = (0..n as u64).map(|i| 7_000 + i).collect();
            let t = testing::run(&field, Some(shield), &seeds, len, policy, 11);
            totals[k] += unsafe_events(&t);
            steps[k] += t.steps;
        }
    }
    let [robust, plain] = totals;
    println!("robust {robust} / plain {plain} unsafe events in {steps:?} vehicle-steps");
    assert!(steps[0] >= 100_000 && steps[1] >= 100_000, "{steps:?}");
    assert!(
        plain >= 50,
        "the plain shield should show unsafe events: {plain}"
    );
    assert!(5 * robust <= plain, "robust {robust} against plain {plain}");
}
