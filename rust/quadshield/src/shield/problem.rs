//! The shield QP of one vehicle-step, its relaxed twin and the solves of both.
//!
//! The hard problem is `min ½‖u − u_nom‖²` s.t. the barrier rows and the motor box; the relaxed
//! one adds two slacks, one for the position rows and one for the attitude rows, with large
//! penalties ([`ShieldQp::solve_relaxed`]).

use crate::model::{Input, INPUT_DIM};
use crate::params::QuadParams;
use crate::qp::{clarabel_solve, DenseQp, QpResult, QpStatus, Rows};

use super::settings::ShieldSolver;

/// Capacity of the row buffers before they grow.
const ROWS_HINT: usize = 96;

/// The shield QP of one vehicle-step: `min ½‖u − u_nom‖²` s.t. `rows · u ≥ rhs` and
/// `u_min ≤ u ≤ u_max`. The first `position_rows` rows are the position barriers (spheres, then
/// half-spaces), the rest the attitude rows (tilt, then rates), in the units of their barrier
/// conditions. Rows that every input within the motor limits satisfies are left out. Buffers
/// are reused.
#[derive(Debug, Clone, Default)]
pub struct ShieldQp {
    /// The nominal input (clipped to the motor limits).
    pub nominal: Input,
    /// The barrier rows `a · u ≥ b`.
    pub rows: Rows<INPUT_DIM>,
    /// The lower motor limits.
    pub lower: Input,
    /// The upper motor limits.
    pub upper: Input,
    /// How many of the rows are position rows (the first ones).
    pub position_rows: usize,
    /// The first row that no input within the motor limits satisfies, if any: then the hard QP
    /// is infeasible.
    pub unreachable_row: Option<usize>,
    /// Smallest plain barrier value at the state (see `ShieldReport::barrier_min`).
    pub barrier_min: f64,
    dense: DenseQp<INPUT_DIM>,
    dense_relaxed: DenseQp<6>,
    relaxed: Rows<6>,
}

impl ShieldQp {
    /// Empty buffers (they grow on the first vehicle-steps).
    pub fn new() -> Self {
        ShieldQp {
            rows: Rows::with_capacity(ROWS_HINT),
            relaxed: Rows::with_capacity(ROWS_HINT),
            dense_relaxed: DenseQp::refined(),
            ..Default::default()
        }
    }

    /// Starts the QP of a vehicle-step: no rows yet, the nominal input and the motor box.
    #[inline(always)]
    pub(crate) fn start(&mut self, p: &QuadParams, u_nom: &Input) {
        self.rows.clear();
        self.unreachable_row = None;
        self.nominal = *u_nom;
        self.lower = [p.motor_min; INPUT_DIM];
        self.upper = [p.motor_max; INPUT_DIM];
    }

    /// Solves the hard QP with the given solver.
    pub fn solve(&mut self, solver: ShieldSolver) -> QpResult<INPUT_DIM> {
        match solver {
            ShieldSolver::Dense => self.solve_dense(),
            ShieldSolver::Clarabel => self.solve_clarabel(),
        }
    }

    /// Solves the hard QP with the dense solver.
    pub fn solve_dense(&mut self) -> QpResult<INPUT_DIM> {
        self.dense
            .solve(&self.nominal, &self.rows, &self.lower, &self.upper)
    }

    /// Solves the hard QP with Clarabel.
    pub fn solve_clarabel(&self) -> QpResult<INPUT_DIM> {
        clarabel_solve(&self.nominal, &self.rows, &self.lower, &self.upper)
    }

    /// The rows of the hard QP with the motor limits as rows (for checks and other solvers).
    #[cfg(any(test, feature = "testing"))]
    pub fn all_rows(&self) -> (Vec<[f64; INPUT_DIM]>, Vec<f64>) {
        let mut a: Vec<[f64; INPUT_DIM]> = (0..self.rows.len()).map(|j| self.rows.row(j)).collect();
        let mut b = self.rows.rhs_vec();
        for k in 0..INPUT_DIM {
            let mut e = [0.0; INPUT_DIM];
            e[k] = 1.0;
            a.push(e);
            b.push(self.lower[k]);
            e[k] = -1.0;
            a.push(e);
            b.push(-self.upper[k]);
        }
        (a, b)
    }

    /// Solves the relaxed problem `min ½‖u − u_nom‖² + ½ρ_p s_p² + ½ρ_a s_a²` (s ≥ 0; position
    /// rows get `+ s_p`, attitude rows `+ s_a`, each in the units of its barrier condition);
    /// returns the input, the two slacks and the status. Written in
    /// `x = (u, √ρ_p s_p, √ρ_a s_a)` so that the Hessian is the identity. `hard_active` is the
    /// active set where the hard solve of these rows gave up, or another guess (numbered as in
    /// [`QpResult::active_set`] of the hard QP, at most six; may be empty): the dense solver
    /// starts from it.
    pub fn solve_relaxed(
        &mut self,
        solver: ShieldSolver,
        rho_p: f64,
        rho_a: f64,
        hard_active: &[usize],
    ) -> (Input, f64, f64, QpStatus) {
        let (x0, lo, hi) = self.relaxed_problem(rho_p, rho_a);
        let r = match solver {
            ShieldSolver::Dense => {
                // Start from where the hard solve gave up: that active set is usually still
                // dual feasible once the slacks are there.
                let (start, k) = self.relaxed_start(hard_active);
                self.dense_relaxed
                    .solve_from(&x0, &self.relaxed, &lo, &hi, &start[..k])
            }
            ShieldSolver::Clarabel => clarabel_solve(&x0, &self.relaxed, &lo, &hi),
        };
        let u = [r.x[0], r.x[1], r.x[2], r.x[3]];
        let sp = (r.x[4] / rho_p.sqrt()).max(0.0);
        let sa = (r.x[5] / rho_a.sqrt()).max(0.0);
        (u, sp, sa, r.status)
    }

    /// A guess of the active set numbered as in [`QpResult::active_set`] of the hard QP (at most
    /// six), renumbered for the relaxed problem's six variables: the rows keep their numbers,
    /// the motor bounds move. Returns the guess and its length.
    pub fn relaxed_start(&self, hard_active: &[usize]) -> ([usize; 6], usize) {
        let m = self.rows.len();
        let start = std::array::from_fn(|i| match hard_active.get(i) {
            Some(&c) if c < m + INPUT_DIM => c,
            Some(&c) if c < m + 2 * INPUT_DIM => c - INPUT_DIM + 6,
            _ => usize::MAX,
        });
        (start, hard_active.len().min(6))
    }

    /// The relaxed solve's start when row [`ShieldQp::unreachable_row`] is set: that row with
    /// the motor limits at the corner of the box that comes nearest to meeting it (numbered as
    /// in [`QpResult::active_set`] of the hard QP). With slack penalties far above the input
    /// cost the relaxed optimum sits at that corner unless other rows bind too; the start is
    /// dual feasible unless the row's multiplier is small against the distance from the nominal
    /// input to the corner (then the solver starts cold).
    pub fn unreachable_start(&self) -> ([usize; 6], usize) {
        let mut start = [usize::MAX; 6];
        let Some(j) = self.unreachable_row else {
            return (start, 0);
        };
        let (a, m) = (self.rows.row(j), self.rows.len());
        start[0] = j;
        let mut k = 1;
        for (d, &ad) in a.iter().enumerate() {
            if ad != 0.0 {
                start[k] = if ad > 0.0 { m + INPUT_DIM + d } else { m + d };
                k += 1;
            }
        }
        (start, k)
    }

    /// Sets up the relaxed problem in `x = (u, √ρ_p s_p, √ρ_a s_a)`: returns `x0` and the bounds;
    /// the rows are [`ShieldQp::relaxed_rows`].
    pub fn relaxed_problem(&mut self, rho_p: f64, rho_a: f64) -> ([f64; 6], [f64; 6], [f64; 6]) {
        self.relaxed.clear();
        let (cp, ca) = (1.0 / rho_p.sqrt(), 1.0 / rho_a.sqrt());
        for j in 0..self.rows.len() {
            let r = self.rows.row(j);
            let (sp, sa) = if j < self.position_rows {
                (cp, 0.0)
            } else {
                (0.0, ca)
            };
            self.relaxed
                .push(&[r[0], r[1], r[2], r[3], sp, sa], self.rows.rhs(j));
        }
        let n = &self.nominal;
        let x0 = [n[0], n[1], n[2], n[3], 0.0, 0.0];
        let (l, h) = (&self.lower, &self.upper);
        let lo = [l[0], l[1], l[2], l[3], 0.0, 0.0];
        let hi = [h[0], h[1], h[2], h[3], f64::INFINITY, f64::INFINITY];
        (x0, lo, hi)
    }

    /// The rows of the last [`ShieldQp::relaxed_problem`].
    #[cfg(any(test, feature = "testing"))]
    pub fn relaxed_rows(&self) -> &Rows<6> {
        &self.relaxed
    }
}
