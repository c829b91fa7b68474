//! What the shield keeps safe (manual harness):
//! `cargo bench -p quadshield --bench shield_safety [-- MODE...]`.
//!
//! Modes (default `long`; `disturbed`, `disturbed-quick`, `effects`, `envelope`, `ablation`,
//! `margins` and `pushes` fly the plant effects of `disturbance`, see `docs/disturbance.md`):
//! - `long`: at least 1 000 000 shielded vehicle-steps of a random policy in obstacle fields of 1
//!   to 8 spheres, with the collision and ground-contact counts (and the unshielded counts).
//! - `exp`: the ablation behind the shield's design (`docs/shield.md`): shield variants ×
//!   scenarios (random policy, PD tracking, paper scenario), counting unsafe events.
//! - `adversarial`: the adversarial search of the envelope (`quadshield::testing::adversarial`):
//!   control periods 0.01–0.1 s × arenas × inertias × fields and cages, with saturating,
//!   square-wave, bang-bang, random and tracking nominals from hard starts; contacts, how many
//!   were flagged `unavoidable` first, how many a simple unshielded controller avoids; then the
//!   envelope by approach speed. `adversarial-quick`: the same on fewer vehicles.
//! - `oracle`: the avoidability oracle (`quadshield::testing::oracle`) from every first
//!   `unavoidable` report of approach, ceiling and rest starts (periods 0.02, 0.05, 0.1 s): how
//!   many of those states an open-loop search saves (target 0).
//! - `disturbed`: under `disturbance="realistic"`, the robust shield, the plain one and none, with
//!   the MPC, PD tracking and random actions, in fields of 1–8 spheres and on the paper scenario
//!   (`docs/disturbance.md`); `--seed k` flies other vehicles (seeds `i + 100 000 k`, 1 unless
//!   given). `disturbed-quick`: the shielded runs on 1/8 of the vehicles.
//! - `effects`: each effect of the realistic preset alone, behind each shield (`--effects`,
//!   comma-separated parts of the effects' names, runs only some; `--shields` likewise the
//!   shields of every disturbed mode).
//! - `envelope`: the shields by wind speed, by delay, and by delay under the realistic preset
//!   (`--effects` likewise picks its cells, e.g. `delay`).
//! - `ablation`: the robust shield's elements defeated one at a time, under the realistic preset.
//! - `margins`: the robust margin swept, under the realistic preset.
//! - `pushes`: the robust push (its acceleration and its duration) swept, likewise.
//! - `circle`: the MPC on the paper scenario under the realistic preset, with and without its
//!   detour, behind the robust shield and without a shield (and without disturbance): how many
//!   of 100 vehicles (`--circle-n`) go round the circle (`--shielded-only`: the realistic cases
//!   behind a shield).
//!
//! `--set shield.KEY=VALUE` changes the robust shields of the disturbed modes and of `circle`
//! (`--set shield.robust_margin=0.3`, say); in `circle` any other `--set KEY=VALUE` changes its
//! realistic env.

mod disturbed;
mod nominal;

use quadshield::testing::{self, BenchModes, Policy, Tally};
use quadshield::*;

use disturbed::*;
use nominal::*;

/// `n` vehicles (seeds `i + 100 000 · seed`) for `steps` steps; random actions from
/// `Rng::new(seed + 77)`.
pub(crate) fn run(
    s: &EnvSettings,
    shield: Option<ShieldSettings>,
    n: usize,
    steps: usize,
    policy: Policy,
    seed: u64,
) -> Tally {
    let seeds: Vec<u64> = (0..n as u64).map(|i| i + 100_000 * seed).collect();
    testing::run(s, shield, &seeds, steps, policy, seed + 77)
}

fn main() {
    let modes = BenchModes::from_args("long");
    let want = |m: &str| modes.want(m);
    if want("long") {
        long();
    }
    if want("exp") {
        exp();
    }
    if want("adversarial") {
        adversarial(1300, 250);
    }
    if want("adversarial-quick") {
        adversarial(100, 200);
    }
    if want("oracle") {
        oracle();
    }
    if want("disturbed") {
        disturbed_runs(DisturbanceSettings::realistic(), &disturbed_shields(), 1.0);
    }
    if want("effects") {
        effects();
    }
    if want("envelope") {
        envelope();
    }
    if want("ablation") {
        let d = ShieldSettings::default();
        ablation(&[
            ("robust (default)", d),
            (
                "no motor state/lag model",
                ShieldSettings {
                    model_plant: false,
                    ..d
                },
            ),
            (
                "no acceleration estimate",
                ShieldSettings {
                    estimate_gain: 0.0,
                    ..d
                },
            ),
            (
                "no vehicle estimate",
                ShieldSettings {
                    estimate_vehicle: false,
                    ..d
                },
            ),
            (
                "no mass interval",
                ShieldSettings {
                    mass_interval: false,
                    ..d
                },
            ),
            (
                "no margin",
                ShieldSettings {
                    robust_margin: Some(0.0),
                    ..d
                },
            ),
            (
                "no push",
                ShieldSettings {
                    robust_push: Some(0.0),
                    ..d
                },
            ),
            (
                "no re-verification",
                ShieldSettings {
                    reverify: false,
                    ..d
                },
            ),
            (
                "no attitude bound",
                ShieldSettings {
                    robust_tilt_max: None,
                    robust_rate_max: None,
                    ..d
                },
            ),
            ("plain", ShieldSettings::plain()),
        ]);
    }
    if want("margins") {
        let d = ShieldSettings::default();
        let m = |v: f64| ShieldSettings {
            robust_margin: Some(v),
            ..d
        };
        ablation(&[
            ("derived (0.505 m)", d),
            ("0.3 m", m(0.3)),
            ("0.8 m", m(0.8)),
            ("1.0 m", m(1.0)),
        ]);
    }
    if want("pushes") {
        let d = ShieldSettings::default();
        let m = |v: f64, t: f64| ShieldSettings {
            robust_push: Some(v),
            robust_push_time: t,
            ..d
        };
        ablation(&[
            ("derived (2.94 m/s², 1 s)", d),
            ("none", m(0.0, 1.0)),
            ("1 m/s², 1 s", m(1.0, 1.0)),
            ("2 m/s², 1 s", m(2.0, 1.0)),
            ("4 m/s², 1 s", m(4.0, 1.0)),
            ("2.94 m/s², 0.5 s", m(2.94, 0.5)),
            ("2.94 m/s², 2 s", m(2.94, 2.0)),
        ]);
    }
    if want("circle") {
        circle();
    }
    if want("disturbed-quick") {
        // The shielded runs only, on 1/8 of the vehicles.
        let shielded: Vec<_> = disturbed_shields()
            .into_iter()
            .filter(|(_, s)| s.is_some())
            .collect();
        disturbed_runs(DisturbanceSettings::realistic(), &shielded, 0.125);
    }
}
