//! The avoidability oracle: is a state the shield reports `unavoidable` in fact avoidable?
//!
//! From the state of each first `unavoidable` report of a family of starts, the escape search
//! of [`crate::shield::search`] at its default width, without a budget, on its own random stream
//! (the shield's last resort uses two others): an escape it returns proves the state avoidable,
//! so the report was the shield's incompleteness, not the physics. Finding none proves nothing
//! (the search is a sampler). The bench and the tests count the states where it succeeds, with
//! the target 0.

use crate::model::State;
use crate::rng::Rng;
use crate::scenario::Obstacles;
use crate::shield::{ShieldSettings, Verifier, World};

pub use crate::shield::search::{avoid, Escape, SearchSettings as OracleSettings};

use super::adversarial::{self, Group, Start};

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
/// and at rest, flown `steps` steps behind `shield`; the first `unavoidable` report of every
/// vehicle that has one.
pub fn family(
    dts: &[f64],
    per_group: usize,
    steps: usize,
    seed: u64,
    shield: ShieldSettings,
) -> (Vec<Group>, Vec<Report>) {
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
        let out = adversarial::fly(g, &cases, steps, shield, seed + gi as u64);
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
    avoid(&g.settings.params, &v, &world, &r.state, o, &mut 0)
}
