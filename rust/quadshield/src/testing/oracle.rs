//! The avoidability oracle: is a state the shield reports `unavoidable` in fact avoidable?
//!
//! From a state `x0`, a cross-entropy search over open-loop motor-input sequences on the same
//! model the shield verifies on (the batch's RK4 step, control period, sub-steps and vehicle)
//! looks for a sequence that meets no unsafe state and reaches, at one of its knots, a state the
//! verifier saves. Such a sequence proves `x0` avoidable: flying it and then the saving
//! manoeuvre never meets an unsafe state, so an `unavoidable` report at `x0` was the shield's
//! incompleteness, not the physics. Finding none proves nothing (the search is a sampler), which
//! is why the search is wide: the bench and the tests count the states where it succeeds, with
//! the target 0.
//!
//! A sequence is `knots` inputs, each held for `knot_steps` control steps, each input a point of
//! the motor box `[motor_min, motor_max]⁴`. The search keeps a mean and a spread per knot and
//! motor (in the box's normalised coordinates `[−1, 1]`), draws `samples` sequences from them per
//! iteration (a quarter of them bang-bang: each motor at one end of the box), scores every
//! sequence (a verified knot wins; else how long it stays safe, then how clear it keeps, then how
//! slow it ends) and refits to the best `elites`. Deterministic for a given seed.

use nalgebra::Vector3;

use crate::model::{self, Input, State, INPUT_DIM};
use crate::params::QuadParams;
use crate::rng::Rng;
use crate::scenario::Obstacles;
use crate::settings::EnvSettings;
use crate::shield::{ShieldSettings, Verdict, Verifier, World};

use super::adversarial::{self, Group, Start};

/// How wide the search is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OracleSettings {
    /// Knots of a sequence.
    pub knots: usize,
    /// Control steps each knot's input is held.
    pub knot_steps: usize,
    /// Sequences drawn per iteration.
    pub samples: usize,
    /// Best sequences the distribution is refitted to.
    pub elites: usize,
    /// Iterations.
    pub iterations: usize,
    /// The search's random stream.
    pub seed: u64,
}

impl Default for OracleSettings {
    /// 12 knots of 2 steps (1.2 s at the paper's 0.05 s), 96 sequences, 12 elites, 10 iterations.
    fn default() -> Self {
        OracleSettings {
            knots: 12,
            knot_steps: 2,
            samples: 96,
            elites: 12,
            iterations: 10,
            seed: 0,
        }
    }
}

/// A sequence that avoids every unsafe state and ends saved.
#[derive(Debug, Clone, PartialEq)]
pub struct Escape {
    /// The inputs, one per control step, up to the saved state.
    pub inputs: Vec<Input>,
    /// The state they reach, which the verifier saves.
    pub end: State,
    /// The least clearance (m) to the world's constraints on the way.
    pub closest: f64,
}

/// How a sequence that no knot's state saves fared.
#[derive(Debug, Clone, Copy)]
struct Score {
    /// Control steps flown without an unsafe state.
    safe_steps: usize,
    /// The least clearance on the way (m).
    closest: f64,
    /// The speed at the last state flown (m/s).
    end_speed: f64,
}

impl Score {
    /// Larger is better.
    fn value(&self) -> f64 {
        1e3 * self.safe_steps as f64 + 10.0 * self.closest.min(1.0) - self.end_speed
    }
}

/// Searches for an [`Escape`] from `x0` for vehicle `p` in `world` (of settings `env`); `None`
/// when the search finds none.
pub fn avoid(
    env: &EnvSettings,
    p: &QuadParams,
    verifier: &Verifier,
    world: &World<'_>,
    x0: &State,
    o: &OracleSettings,
) -> Option<Escape> {
    let (k, n) = (o.knots, o.samples);
    let mut rng = Rng::new(o.seed);
    let mut mean = vec![[0.0f64; INPUT_DIM]; k];
    let mut spread = vec![[1.0f64; INPUT_DIM]; k];
    let to_input = |a: &[f64; INPUT_DIM]| -> Input {
        std::array::from_fn(|j| {
            let t = 0.5 * (a[j].clamp(-1.0, 1.0) + 1.0);
            p.motor_min + t * (p.motor_max - p.motor_min)
        })
    };
    for _ in 0..o.iterations {
        let mut scored: Vec<(f64, Vec<[f64; INPUT_DIM]>)> = Vec::with_capacity(n);
        for s in 0..n {
            let bang = s % 4 == 3;
            let seq: Vec<[f64; INPUT_DIM]> = (0..k)
                .map(|i| {
                    std::array::from_fn(|j| {
                        let a = mean[i][j] + spread[i][j] * rng.normal();
                        if bang {
                            a.signum()
                        } else {
                            a.clamp(-1.0, 1.0)
                        }
                    })
                })
                .collect();
            let inputs: Vec<Input> = seq.iter().map(to_input).collect();
            let (score, escape) = fly(env, p, verifier, world, x0, &inputs, o.knot_steps);
            if let Some(e) = escape {
                return Some(e);
            }
            scored.push((score.value(), seq));
        }
        scored.sort_by(|a, b| b.0.total_cmp(&a.0));
        let elites = &scored[..o.elites.clamp(1, n)];
        let m = elites.len() as f64;
        for i in 0..k {
            for j in 0..INPUT_DIM {
                let mu = elites.iter().map(|e| e.1[i][j]).sum::<f64>() / m;
                let var = elites.iter().map(|e| (e.1[i][j] - mu).powi(2)).sum::<f64>() / m;
                mean[i][j] = mu;
                // A floor keeps the search from collapsing onto one sequence too early.
                spread[i][j] = var.sqrt().max(0.05);
            }
        }
    }
    None
}

/// Flies the knot inputs from `x0`; at every knot's end asks the verifier whether the state is
/// saved (the escape, if so).
fn fly(
    env: &EnvSettings,
    p: &QuadParams,
    verifier: &Verifier,
    world: &World<'_>,
    x0: &State,
    knots: &[Input],
    knot_steps: usize,
) -> (Score, Option<Escape>) {
    let mut x = *x0;
    let mut closest = world.clearance(&x);
    let mut flown = Vec::with_capacity(knots.len() * knot_steps);
    let mut score = Score {
        safe_steps: 0,
        closest,
        end_speed: 0.0,
    };
    for u in knots {
        for _ in 0..knot_steps {
            x = model::step(p, &x, u, env.dt, env.substeps);
            flown.push(*u);
            if world.unsafe_state(&x) {
                score.closest = closest;
                score.end_speed = speed(&x);
                return (score, None);
            }
            closest = closest.min(world.clearance(&x));
            score.safe_steps += 1;
        }
        if let Verdict::Saved { .. } = verifier.saving(p, world, &x, None) {
            return (
                score,
                Some(Escape {
                    inputs: flown,
                    end: x,
                    closest,
                }),
            );
        }
    }
    score.closest = closest;
    score.end_speed = speed(&x);
    (score, None)
}

fn speed(x: &State) -> f64 {
    let w: Vector3<f64> = model::rotation(x) * model::vel_body(x);
    if w.norm().is_finite() {
        w.norm()
    } else {
        f64::INFINITY
    }
}

/// One first `unavoidable` report of [`family`]: the group, the kind of start, the step and the
/// state the shield saw.
#[derive(Debug, Clone)]
pub struct Report {
    /// Index into the groups.
    pub group: usize,
    /// The kind of the vehicle's start.
    pub start: Start,
    /// The step of the report.
    pub step: usize,
    /// The state the shield saw.
    pub state: State,
}

/// The oracle's family: the adversarial search's groups at the control periods `dts`, of each
/// group's first `per_group` cases the starts approaching a sphere, rising toward the ceiling
/// and at rest, flown `steps` steps behind the default shield; the first `unavoidable` report
/// of every vehicle that has one.
pub fn family(dts: &[f64], per_group: usize, steps: usize, seed: u64) -> (Vec<Group>, Vec<Report>) {
    let groups = adversarial::groups(dts, seed);
    let mut rng = Rng::new(seed ^ 0x0c1e);
    let mut reports = vec![];
    for (gi, g) in groups.iter().enumerate() {
        let cases: Vec<_> = adversarial::cases(g, per_group, &mut rng)
            .into_iter()
            .filter(|c| {
                matches!(
                    c.0,
                    Start::Approach { .. } | Start::Rising { .. } | Start::Rest
                )
            })
            .collect();
        let out = adversarial::fly(
            g,
            &cases,
            steps,
            ShieldSettings::default(),
            seed + gi as u64,
        );
        for o in out {
            if let Some((step, state)) = o.first_unavoidable {
                reports.push(Report {
                    group: gi,
                    start: o.start,
                    step,
                    state,
                });
            }
        }
    }
    (groups, reports)
}

/// [`avoid`] from the state of report `r` of [`family`], with the default shield's verifier.
pub fn avoid_report(groups: &[Group], r: &Report, o: &OracleSettings) -> Option<Escape> {
    let g = &groups[r.group];
    let spheres = match &g.settings.obstacles {
        Obstacles::Fixed(sp) => sp.as_slice(),
        Obstacles::Random => &[],
    };
    let world = World::of(&g.settings, spheres);
    let v = Verifier::new(&ShieldSettings::default());
    avoid(&g.settings, &g.settings.params, &v, &world, &r.state, o)
}
