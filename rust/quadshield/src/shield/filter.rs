//! The filter: one vehicle-step of the shield, from a nominal input to the input to apply.

use std::cell::RefCell;

use crate::controllers::clip_input;
use crate::error::{Error, Result};
use crate::model::{self, Input, State, INPUT_DIM, STATE_DIM};
use crate::params::QuadParams;
use crate::qp::QpStatus;
use crate::schema::Settings;

use super::backup::backup_input;
use super::problem::ShieldQp;
use super::report::{ShieldReport, ShieldStatus};
use super::rows::RowBuilder;
use super::settings::{InfeasibleMode, ShieldSettings};
use super::world::World;

/// The shield: validated settings with their derived constants. Cheap to copy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shield {
    rows: RowBuilder,
}

thread_local! {
    static QP: RefCell<ShieldQp> = RefCell::new(ShieldQp::new());
}

impl Shield {
    /// Validates the settings and prepares the shield.
    pub fn new(settings: ShieldSettings) -> Result<Self> {
        settings.validate()?;
        Ok(Shield {
            rows: RowBuilder::new(settings),
        })
    }

    /// The settings.
    pub fn settings(&self) -> &ShieldSettings {
        &self.rows.settings
    }

    /// The row builds (for the tests of the rows and the benches of their cost).
    #[cfg(any(test, feature = "testing"))]
    pub fn row_builder(&self) -> &RowBuilder {
        &self.rows
    }

    /// Filters one nominal input: returns the input to apply (always within the motor limits) and
    /// what the shield did. `u_nom` is in input units (see [`QuadParams::action_to_input`]); it is
    /// clipped to the motor limits first. Uses a per-thread QP buffer: no allocation once warm.
    pub fn filter(
        &self,
        p: &QuadParams,
        world: &World<'_>,
        x: &State,
        u_nom: &Input,
    ) -> (Input, ShieldReport) {
        QP.with(|cell| match cell.try_borrow_mut() {
            Ok(mut qp) => self.filter_with(p, world, x, u_nom, &mut qp),
            // Re-entrant use (not expected): a fresh buffer.
            Err(_) => self.filter_with(p, world, x, u_nom, &mut ShieldQp::new()),
        })
    }

    /// Filters many states at once, outside any batch: `states` is N × 13 (row-major; quaternions
    /// are normalised), `actions` N × 4 normalised actions in [−1, 1] (clipped, see
    /// [`QuadParams::action_to_input`]). Writes the safe normalised actions into `safe` (N × 4),
    /// the corresponding motor inputs into `inputs` (N × 4) and one report per row. Rows are
    /// independent (parallel for large N, same result).
    #[allow(clippy::too_many_arguments)]
    pub fn filter_actions(
        &self,
        p: &QuadParams,
        world: &World<'_>,
        states: &[f64],
        actions: &[f64],
        safe: &mut [f64],
        inputs: &mut [f64],
        reports: &mut [ShieldReport],
    ) -> Result<()> {
        use rayon::prelude::*;
        let n = reports.len();
        let shape = |name: &str, got: usize, cols: usize| {
            if got != n * cols {
                Err(Error::shape(
                    name,
                    format!("({n}, {cols})"),
                    format!("{got} entries"),
                ))
            } else {
                Ok(())
            }
        };
        shape("state", states.len(), STATE_DIM)?;
        shape("action", actions.len(), INPUT_DIM)?;
        shape("safe", safe.len(), INPUT_DIM)?;
        shape("inputs", inputs.len(), INPUT_DIM)?;
        p.validate()?;
        world.validate()?;
        if let Some(k) = actions.iter().position(|a| !a.is_finite()) {
            return Err(Error::invalid(
                "action",
                format!(
                    "must be finite; entry {} of row {} is {}",
                    k % INPUT_DIM,
                    k / INPUT_DIM,
                    actions[k]
                ),
            ));
        }
        for (i, x) in states.chunks(STATE_DIM).enumerate() {
            let qn: f64 = x[3..7].iter().map(|v| v * v).sum();
            if qn <= 1e-12 && x.iter().all(|v| v.is_finite()) {
                return Err(Error::invalid(
                    "state",
                    format!("the quaternion (entries 3..7) of row {i} is zero"),
                ));
            }
        }
        type Row<'a> = (
            (&'a [f64], &'a [f64]),
            ((&'a mut [f64], &'a mut [f64]), &'a mut ShieldReport),
        );
        let work = |((x, a), ((o, i), r)): Row<'_>| {
            let mut state = [0.0; STATE_DIM];
            state.copy_from_slice(x);
            model::normalize_quaternion(&mut state);
            let u_nom: Input = std::array::from_fn(|k| p.action_to_input(a[k]));
            let (u, rep) = self.filter(p, world, &state, &u_nom);
            for k in 0..INPUT_DIM {
                o[k] = p.input_to_action(u[k]).clamp(-1.0, 1.0);
                i[k] = u[k];
            }
            *r = rep;
        };
        const D: usize = STATE_DIM;
        if n >= 256 {
            states
                .par_chunks(D)
                .zip(actions.par_chunks(INPUT_DIM))
                .zip(
                    safe.par_chunks_mut(INPUT_DIM)
                        .zip(inputs.par_chunks_mut(INPUT_DIM))
                        .zip(reports.par_iter_mut()),
                )
                .with_min_len(128)
                .for_each(work);
        } else {
            states
                .chunks(D)
                .zip(actions.chunks(INPUT_DIM))
                .zip(
                    safe.chunks_mut(INPUT_DIM)
                        .zip(inputs.chunks_mut(INPUT_DIM))
                        .zip(reports.iter_mut()),
                )
                .for_each(work);
        }
        Ok(())
    }

    /// [`Shield::filter`] with an explicit QP buffer.
    pub(crate) fn filter_with(
        &self,
        p: &QuadParams,
        world: &World<'_>,
        x: &State,
        u_nom: &Input,
        qp: &mut ShieldQp,
    ) -> (Input, ShieldReport) {
        let s = self.settings();
        let u_nom = clip_input(p, u_nom);
        let mut report = ShieldReport::default();
        let finish = |u: Input, mut report: ShieldReport| {
            report.correction = dist(&u, &u_nom);
            report.intervened = report.correction > s.intervention_tol;
            if report.status == ShieldStatus::Corrected && !report.intervened {
                report.status = ShieldStatus::Clear;
            }
            (u, report)
        };
        if !model::is_finite(x) {
            // Nothing meaningful to filter (the batch reports the divergence): hover thrust.
            report.status = ShieldStatus::SolverFailed;
            report.barrier_min = f64::NAN;
            return finish(clip_input(p, &[p.hover_input(); INPUT_DIM]), report);
        }
        self.rows.build(p, world, x, &u_nom, qp);
        report.barrier_min = qp.barrier_min;
        // A row no input within the motor limits satisfies proves the hard QP infeasible: no
        // hard solve then (it could only fail), and the relaxed problem starts from that row
        // and the corner of the motor box nearest to meeting it.
        let hard = match qp.unreachable_row {
            Some(_) => None,
            None => Some(qp.solve(s.solver)),
        };
        let u = match hard {
            Some(h) if h.status == QpStatus::Solved => {
                report.status = ShieldStatus::Corrected;
                h.x
            }
            _ => match s.on_infeasible {
                InfeasibleMode::Relax => {
                    let corner;
                    let start = match &hard {
                        Some(h) => &h.active_set[..h.active],
                        None => {
                            corner = qp.unreachable_start();
                            &corner.0[..corner.1]
                        }
                    };
                    let (u, sp, sa, st) = qp.solve_relaxed(
                        s.solver,
                        s.slack_penalty,
                        s.attitude_slack_penalty,
                        start,
                    );
                    if st == QpStatus::Solved {
                        report.status = ShieldStatus::Relaxed;
                        report.slack = sp;
                        report.attitude_slack = sa;
                        u
                    } else {
                        report.status = ShieldStatus::SolverFailed;
                        backup_input(s, p, world, x)
                    }
                }
                InfeasibleMode::Backup => {
                    report.status = match hard {
                        Some(h) if h.status != QpStatus::Infeasible => ShieldStatus::SolverFailed,
                        _ => ShieldStatus::Backup,
                    };
                    backup_input(s, p, world, x)
                }
            },
        };
        finish(clip_input(p, &u), report)
    }
}

#[inline]
fn dist(a: &Input, b: &Input) -> f64 {
    (0..INPUT_DIM)
        .map(|k| (a[k] - b[k]).powi(2))
        .sum::<f64>()
        .sqrt()
}
