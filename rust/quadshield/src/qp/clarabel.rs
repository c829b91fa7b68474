//! The small QPs of [`crate::qp`] solved by Clarabel (interior point): the reference the dense
//! solver is tested against, and the shield's `solver = "clarabel"`.

use super::result::{QpResult, QpStatus};
use super::rows::Rows;

/// Solves `min ½‖x − x0‖²` s.t. `rows x ≥ rhs`, `lo ≤ x ≤ hi` with Clarabel (fresh solver,
/// presolve off, gap and feasibility tolerances 1e-10; infinite bounds are left out).
pub fn clarabel_solve<const N: usize>(
    x0: &[f64; N],
    rows: &Rows<N>,
    lo: &[f64; N],
    hi: &[f64; N],
) -> QpResult<N> {
    clarabel_solve_tol(x0, rows, lo, hi, 1e-10)
}

/// [`clarabel_solve`] with the given gap and feasibility tolerance.
pub fn clarabel_solve_tol<const N: usize>(
    x0: &[f64; N],
    rows: &Rows<N>,
    lo: &[f64; N],
    hi: &[f64; N],
    tol: f64,
) -> QpResult<N> {
    use clarabel::algebra::CscMatrix;
    use clarabel::solver::{
        DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
    };
    let mut a: Vec<[f64; N]> = (0..rows.len()).map(|j| rows.row(j)).collect();
    let mut b = rows.rhs_vec();
    for d in 0..N {
        let mut e = [0.0; N];
        if lo[d].is_finite() {
            e[d] = 1.0;
            a.push(e);
            b.push(lo[d]);
        }
        if hi[d].is_finite() {
            e[d] = -1.0;
            a.push(e);
            b.push(-hi[d]);
        }
    }
    let m = a.len();
    let p = CscMatrix::identity(N);
    let q: Vec<f64> = x0.iter().map(|v| -v).collect();
    // Clarabel: A x + s = b, s ≥ 0. Our rows a x ≥ b become (−a) x + s = −b. The pattern is
    // dense (explicit zeros kept).
    let mut colptr = Vec::with_capacity(N + 1);
    let mut rowval = Vec::with_capacity(N * m);
    let mut nzval = Vec::with_capacity(N * m);
    colptr.push(0);
    for c in 0..N {
        for (j, row) in a.iter().enumerate() {
            rowval.push(j);
            nzval.push(-row[c]);
        }
        colptr.push(rowval.len());
    }
    let amat = CscMatrix::new(m, N, colptr, rowval, nzval);
    let bvec: Vec<f64> = b.iter().map(|v| -v).collect();
    let cones = [SupportedConeT::NonnegativeConeT(m)];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .tol_gap_abs(tol)
        .tol_gap_rel(tol)
        .tol_feas(tol)
        .tol_ktratio(tol.max(1e-12))
        .build();
    let fail = QpResult {
        status: QpStatus::MaxIterations,
        x: *x0,
        iterations: 0,
        active: 0,
        active_set: [usize::MAX; N],
        multipliers: [0.0; N],
    };
    let Ok(settings) = settings else {
        return fail;
    };
    let Ok(mut solver) = DefaultSolver::new(&p, &q, &amat, &bvec, &cones, settings) else {
        return fail;
    };
    solver.solve();
    let sol = &solver.solution;
    let status = match sol.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => QpStatus::Solved,
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            QpStatus::Infeasible
        }
        _ => QpStatus::MaxIterations,
    };
    let mut x = *x0;
    if sol.x.len() == N && sol.x.iter().all(|v| v.is_finite()) {
        x.copy_from_slice(&sol.x);
    }
    QpResult {
        status,
        x,
        iterations: sol.iterations as usize,
        active: 0,
        active_set: [usize::MAX; N],
        multipliers: [0.0; N],
    }
}
