//! The Clarabel solver of the MPC QP, built once with the fixed sparsity pattern and reused.

use std::sync::Arc;

use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::SVector;

use super::linear::{VecX, NU, NX};
use super::problem::{fill_vectors, Plant, Weights, NB, NZ};
use super::targets::Targets;
use crate::error::{Error, Result};

/// Clarabel's settings: no presolve and no dropped zeros (so the data can be updated), one thread,
/// the direct QDLDL solver, and no iterative refinement of the KKT solves: measured on the paper
/// circle it halves the time per iteration for at most two more iterations (convergence is still
/// certified by Clarabel's residual checks on the unrefined iterates).
fn clarabel_settings(w: &Weights) -> DefaultSettings<f64> {
    DefaultSettings {
        verbose: false,
        presolve_enable: false,
        input_sparse_dropzeros: false,
        max_iter: w.max_iter,
        tol_gap_abs: w.tolerance,
        tol_gap_rel: w.tolerance,
        tol_feas: w.tolerance,
        direct_solve_method: "qdldl".to_string(),
        max_threads: 1,
        iterative_refinement_enable: false,
        ..DefaultSettings::default()
    }
}

/// A Clarabel solver with the fixed pattern, reused for every solve.
///
/// It is always built from the same canonical data (the nominal plant, canonical q and b), and its
/// P, A, q and b are always rewritten through the update API before a solve, so its answer depends
/// only on the data of the solve: any instance gives bit-identical results (Clarabel starts every
/// solve from its default initial point; nothing carries over from the previous solve).
pub(crate) struct QpSolver {
    solver: DefaultSolver<f64>,
    loaded: Option<Arc<Plant>>,
    pub q: Vec<f64>,
    pub b: Vec<f64>,
    /// Scratch of the unconstrained solution: N inputs and N + 1 states.
    pub lq_u: Vec<SVector<f64, NU>>,
    pub lq_x: Vec<VecX>,
}

/// What one QP solve returned (the primal in the unscaled problem).
pub(crate) struct RawSolution<'a> {
    pub status: SolverStatus,
    pub iterations: u32,
    pub x: &'a [f64],
}

impl QpSolver {
    pub fn new(w: &Weights, nominal: &Arc<Plant>) -> Result<Self> {
        let n_h = w.horizon;
        let n = NZ * n_h;
        let m = (NX + NB) * n_h;
        // Canonical data: a unit position offset on every stage, at rest.
        let targets = Targets {
            x: (0..=n_h)
                .map(|_| {
                    let mut v = VecX::zeros();
                    v[0] = 1.0;
                    v[1] = 1.0;
                    v[2] = 1.0;
                    v
                })
                .collect(),
            u: vec![SVector::<f64, NU>::zeros(); n_h],
        };
        let mut q = vec![0.0; n];
        let mut b = vec![0.0; m];
        fill_vectors(w, nominal, &VecX::zeros(), &targets, &mut q, &mut b);
        let cones = [
            SupportedConeT::ZeroConeT(NX * n_h),
            SupportedConeT::NonnegativeConeT(NB * n_h),
        ];
        let solver = DefaultSolver::new(
            &nominal.p.to_clarabel(),
            &q,
            &nominal.a.to_clarabel(),
            &b,
            &cones,
            clarabel_settings(w),
        )
        .map_err(|e| Error::invalid("mpc", format!("Clarabel refused the QP: {e}")))?;
        let mut s = QpSolver {
            solver,
            loaded: None,
            q,
            b,
            lq_u: vec![SVector::<f64, NU>::zeros(); n_h],
            lq_x: vec![VecX::zeros(); n_h + 1],
        };
        // Put P and A into their "updated" form now, so that every later solve sees the same bits
        // whichever plants this solver held before.
        s.load(nominal);
        Ok(s)
    }

    /// Makes `plant`'s P and A current (no-op when it already is).
    fn load(&mut self, plant: &Arc<Plant>) {
        if let Some(l) = &self.loaded {
            if Arc::ptr_eq(l, plant) || l.params == plant.params {
                return;
            }
        }
        self.solver
            .update_P(&plant.p.nzval)
            .expect("P has the fixed pattern");
        self.solver
            .update_A(&plant.a.nzval)
            .expect("A has the fixed pattern");
        self.loaded = Some(plant.clone());
    }

    /// The last solution: primal z, dual y, slacks s.
    pub fn solution(&self) -> (&[f64], &[f64], &[f64]) {
        let sol = &self.solver.solution;
        (&sol.x, &sol.z, &sol.s)
    }

    /// Solves with `plant` and the current `self.q`, `self.b`.
    pub fn solve(&mut self, plant: &Arc<Plant>) -> RawSolution<'_> {
        self.load(plant);
        self.solver.update_q(&self.q).expect("q has length n");
        self.solver.update_b(&self.b).expect("b has length m");
        self.solver.solve();
        let sol = &self.solver.solution;
        RawSolution {
            status: sol.status,
            iterations: sol.iterations,
            x: &sol.x,
        }
    }
}
