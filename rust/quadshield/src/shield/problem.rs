//! The shield QP of one vehicle-step, its relaxed twin and the solves of both.
//!
//! The hard problem is `min ½‖u − u_nom‖²` s.t. the barrier rows and the motor box; the relaxed
//! one adds one slack per class of rows ([`RowClass`]: collision, arena, tilt, rates), each with
//! its own penalty ([`ShieldQp::solve_relaxed`]), so that a row no input can meet gives way
//! alone: it does not switch off the rows of the other classes.

use crate::model::{Input, INPUT_DIM};
use crate::params::QuadParams;
use crate::qp::{clarabel_solve, DenseQp, QpResult, QpStatus, Rows};

use super::settings::{ShieldSettings, ShieldSolver};

/// Capacity of the row buffers before they grow.
const ROWS_HINT: usize = 96;

/// The classes of rows, in the order the rows are built; each has a slack of its own in the
/// relaxed problem.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum RowClass {
    /// The spheres and the ground: contact.
    Collision = 0,
    /// The ceiling and the walls: leaving the arena.
    Arena = 1,
    /// The tilt limit.
    Tilt = 2,
    /// The body-rate limits.
    Rate = 3,
}

impl RowClass {
    /// Every class, in row order.
    pub const ALL: [RowClass; SLACKS] = [
        RowClass::Collision,
        RowClass::Arena,
        RowClass::Tilt,
        RowClass::Rate,
    ];

    /// The penalty of the class's slack in the relaxed problem.
    pub fn penalty(self, s: &ShieldSettings) -> f64 {
        match self {
            RowClass::Collision => s.slack_penalty,
            RowClass::Arena => s.arena_slack_penalty,
            RowClass::Tilt => s.tilt_slack_penalty,
            RowClass::Rate => s.rate_slack_penalty,
        }
    }

    /// Every class's penalty, in row order.
    pub fn penalties(s: &ShieldSettings) -> [f64; SLACKS] {
        RowClass::ALL.map(|c| c.penalty(s))
    }
}

/// Slacks of the relaxed problem: one per [`RowClass`].
pub const SLACKS: usize = 4;
/// Variables of the relaxed problem: the inputs, then the scaled slacks.
pub const RELAXED_DIM: usize = INPUT_DIM + SLACKS;

/// The shield QP of one vehicle-step: `min ½‖u − u_nom‖²` s.t. `rows · u ≥ rhs` and
/// `u_min ≤ u ≤ u_max`. The rows come class by class ([`RowClass`]: spheres and ground, ceiling
/// and walls, tilt, rates; [`ShieldQp::class_of`]), each in the units of its barrier condition.
/// Rows that every input within the motor limits satisfies are left out. Buffers are reused.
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
    /// The end (one past the last row) of each class's rows, in [`RowClass`] order.
    pub class_end: [usize; SLACKS],
    /// The first row that no input within the motor limits satisfies, if any: then the hard QP
    /// is infeasible.
    pub unreachable_row: Option<usize>,
    /// Smallest plain barrier value at the state (see `ShieldReport::barrier_min`).
    pub barrier_min: f64,
    dense: DenseQp<INPUT_DIM>,
    dense_relaxed: DenseQp<RELAXED_DIM>,
    relaxed: Rows<RELAXED_DIM>,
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

    /// The class of row `j`.
    #[cfg(any(test, feature = "testing"))]
    pub fn class_of(&self, j: usize) -> RowClass {
        let c = self.class_end.iter().position(|&end| j < end);
        RowClass::ALL[c.unwrap_or(SLACKS - 1)]
    }

    /// Solves the relaxed problem `min ½‖u − u_nom‖² + Σ_c ½ρ_c s_c²` (s ≥ 0; the rows of class
    /// c get `+ s_c`, in the units of their barrier conditions); returns the input, the slacks
    /// (in [`RowClass`] order) and the status. Written in `x = (u, √ρ_c s_c)` so that the
    /// Hessian is the identity. `hard_active` is the active set where the hard solve of these
    /// rows gave up, or another guess (numbered as in [`QpResult::active_set`] of the hard QP;
    /// may be empty): the dense solver starts from it.
    pub fn solve_relaxed(
        &mut self,
        solver: ShieldSolver,
        penalties: &[f64; SLACKS],
        hard_active: &[usize],
    ) -> (Input, [f64; SLACKS], QpStatus) {
        let (x0, lo, hi) = self.relaxed_problem(penalties);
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
        let slacks = std::array::from_fn(|c| (r.x[INPUT_DIM + c] / penalties[c].sqrt()).max(0.0));
        (u, slacks, r.status)
    }

    /// A guess of the active set numbered as in [`QpResult::active_set`] of the hard QP,
    /// renumbered for the relaxed problem's variables: the rows keep their numbers, the motor
    /// bounds move. Returns the guess and its length.
    pub fn relaxed_start(&self, hard_active: &[usize]) -> ([usize; RELAXED_DIM], usize) {
        let m = self.rows.len();
        let start = std::array::from_fn(|i| match hard_active.get(i) {
            Some(&c) if c < m + INPUT_DIM => c,
            Some(&c) if c < m + 2 * INPUT_DIM => c - INPUT_DIM + RELAXED_DIM,
            _ => usize::MAX,
        });
        (start, hard_active.len().min(RELAXED_DIM))
    }

    /// The relaxed solve's start when row [`ShieldQp::unreachable_row`] is set: that row with
    /// the motor limits at the corner of the box that comes nearest to meeting it (numbered as
    /// in [`QpResult::active_set`] of the hard QP). With slack penalties far above the input
    /// cost the relaxed optimum sits at that corner unless other rows bind too; the start is
    /// dual feasible unless the row's multiplier is small against the distance from the nominal
    /// input to the corner (then the solver starts cold).
    pub fn unreachable_start(&self) -> ([usize; RELAXED_DIM], usize) {
        let mut start = [usize::MAX; RELAXED_DIM];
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

    /// Sets up the relaxed problem in `x = (u, √ρ_c s_c)`: returns `x0` and the bounds; the rows
    /// are [`ShieldQp::relaxed_rows`].
    pub fn relaxed_problem(
        &mut self,
        penalties: &[f64; SLACKS],
    ) -> ([f64; RELAXED_DIM], [f64; RELAXED_DIM], [f64; RELAXED_DIM]) {
        self.relaxed.clear();
        let scale: [f64; SLACKS] = std::array::from_fn(|c| 1.0 / penalties[c].sqrt());
        let mut row = [0.0; RELAXED_DIM];
        let mut class = 0;
        for j in 0..self.rows.len() {
            while class + 1 < SLACKS && j >= self.class_end[class] {
                class += 1;
            }
            row[..INPUT_DIM].copy_from_slice(&self.rows.row(j));
            row[INPUT_DIM..].fill(0.0);
            row[INPUT_DIM + class] = scale[class];
            self.relaxed.push(&row, self.rows.rhs(j));
        }
        let mut x0 = [0.0; RELAXED_DIM];
        x0[..INPUT_DIM].copy_from_slice(&self.nominal);
        let mut lo = [0.0; RELAXED_DIM];
        lo[..INPUT_DIM].copy_from_slice(&self.lower);
        let mut hi = [f64::INFINITY; RELAXED_DIM];
        hi[..INPUT_DIM].copy_from_slice(&self.upper);
        (x0, lo, hi)
    }

    /// The rows of the last [`ShieldQp::relaxed_problem`].
    #[cfg(any(test, feature = "testing"))]
    pub fn relaxed_rows(&self) -> &Rows<RELAXED_DIM> {
        &self.relaxed
    }
}
