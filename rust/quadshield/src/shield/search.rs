//! The escape search: from a state no backup manoeuvre saves, a cross-entropy search over
//! open-loop motor-input sequences on the model the shield verifies on (the batch's RK4 step,
//! control period, sub-steps and vehicle) for a sequence that meets no unsafe state and reaches,
//! at one of its knots, a state the verifier saves. Such a sequence proves the state avoidable:
//! flying it and then the saving manoeuvre never meets an unsafe state. Finding none proves
//! nothing (the search is a sampler).
//!
//! Two users: the shield, as its last resort before `unavoidable` on the nominal plant
//! ([`SearchSettings::shield`]; the vehicle then flies the sequence, a [`Script`]), and the
//! avoidability oracle of the tests and benches (`testing::oracle`: the same width on its own
//! random stream, without a budget), which counts the states the shield still gives up on that a
//! search saves.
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
use crate::settings::EnvSettings;

use super::verify::{Plan, Script, Verdict, Verifier, SCRIPT_KNOTS};
use super::world::World;

/// How wide the search is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchSettings {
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
    /// Model steps (the sequences' and the verifier's) after which the search stops, having
    /// found nothing; `usize::MAX`: none.
    pub budget: usize,
}

/// How long (s) each knot of the shield's searches holds its input (2 steps at the paper's
/// 0.05 s, as the oracle's knots).
pub const SHIELD_KNOT_TIME: f64 = 0.1;

/// Model steps a search of the shield flies at most (about 50 ms of one thread here): a state
/// far from rest at a short control period costs the verifier thousands at every knot.
pub const SHIELD_BUDGET: usize = 200_000;

impl SearchSettings {
    /// The shield's own searches at control period `dt` (s), tried in turn: the oracle's width
    /// on two other random streams, each knot [`SHIELD_KNOT_TIME`] long whatever the period (so
    /// an escape spans 1.2 s), each stopped after [`SHIELD_BUDGET`] model steps.
    pub fn shield(dt: f64) -> [SearchSettings; 2] {
        let knot_steps = ((SHIELD_KNOT_TIME / dt).round() as usize).max(1);
        [1, 2].map(|seed| SearchSettings {
            knots: SCRIPT_KNOTS,
            knot_steps,
            samples: 96,
            elites: 12,
            iterations: 10,
            seed,
            budget: SHIELD_BUDGET,
        })
    }
}

impl Default for SearchSettings {
    /// 12 knots of 2 steps (1.2 s at the paper's 0.05 s), 96 sequences, 12 elites, 10 iterations,
    /// no budget.
    fn default() -> Self {
        SearchSettings {
            knots: 12,
            knot_steps: 2,
            samples: 96,
            elites: 12,
            iterations: 10,
            seed: 0,
            budget: usize::MAX,
        }
    }
}

/// A sequence that avoids every unsafe state and ends saved.
#[derive(Debug, Clone, PartialEq)]
pub struct Escape {
    /// The inputs, one per control step, up to the saved state.
    pub inputs: Vec<Input>,
    /// Control steps each knot's input is held (the search's).
    pub knot_steps: usize,
    /// The state they reach, which the verifier saves.
    pub end: State,
    /// The least clearance (m) to the world's constraints on the way.
    pub closest: f64,
    /// The manoeuvre that saves `end`.
    pub saved_by: Plan,
}

impl Escape {
    /// The escape as a [`Script`] not yet flown; None when it is longer than [`SCRIPT_KNOTS`]
    /// knots.
    pub fn script(&self) -> Option<Script> {
        let k = self.knot_steps.max(1);
        if self.inputs.is_empty() || self.inputs.len() > SCRIPT_KNOTS * k {
            return None;
        }
        let mut knots = [[0.0; INPUT_DIM]; SCRIPT_KNOTS];
        for (i, u) in self.inputs.iter().step_by(k).enumerate() {
            knots[i] = *u;
        }
        Some(Script {
            knots,
            knot_steps: k,
            steps: self.inputs.len(),
            flown: 0,
            then: self.saved_by,
        })
    }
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

/// Searches for an [`Escape`] from `x0` for vehicle `p` in `world` (on its settings' model);
/// `None` when the search finds none. Adds to `steps` the model steps it flew (the sequences'
/// and the verifier's).
pub fn avoid(
    p: &QuadParams,
    verifier: &Verifier,
    world: &World<'_>,
    x0: &State,
    o: &SearchSettings,
    steps: &mut usize,
) -> Option<Escape> {
    let env = world.env;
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
    let start = *steps;
    for _ in 0..o.iterations {
        let mut scored: Vec<(f64, Vec<[f64; INPUT_DIM]>)> = Vec::with_capacity(n);
        for s in 0..n {
            if *steps - start >= o.budget {
                return None;
            }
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
            let (score, escape) = fly(env, p, verifier, world, x0, &inputs, o.knot_steps, steps);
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
#[allow(clippy::too_many_arguments)]
fn fly(
    env: &EnvSettings,
    p: &QuadParams,
    verifier: &Verifier,
    world: &World<'_>,
    x0: &State,
    knots: &[Input],
    knot_steps: usize,
    steps: &mut usize,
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
            *steps += 1;
            flown.push(*u);
            if world.unsafe_state(&x) {
                score.closest = closest;
                score.end_speed = speed(&x);
                return (score, None);
            }
            closest = closest.min(world.clearance(&x));
            score.safe_steps += 1;
        }
        let verdict = verifier.saving(p, world, &x, None);
        *steps += verdict.steps();
        if let Verdict::Saved { by, .. } = verdict {
            return (
                score,
                Some(Escape {
                    inputs: flown,
                    knot_steps,
                    end: x,
                    closest,
                    saved_by: by,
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
