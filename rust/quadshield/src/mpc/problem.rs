//! The sparse MPC quadratic program in Clarabel's form: its layout, and the per-vehicle data
//! ([`Plant`]) in the fixed sparsity pattern.
//!
//! Decision vector (n = 16 N), stage-interleaved:
//! `z = [ũ_0 (4), δx_1 (12), ũ_1, δx_2, …, ũ_{N−1}, δx_N]`, `ũ_k = u_k − u_hover`, and
//! `δx_k = x̃_k − x̃ʳ_k` the predicted error state (see [`super::linear`]) relative to the stage's
//! target. Writing the states relative to their targets keeps the objective equal to the tracking
//! cost itself (no large constant), so Clarabel's relative gap criterion means what it says.
//!
//! `min ½ zᵀ P z + qᵀ z  s.t.  A z + s = b,  s ∈ {0}^{12N} × R₊^{8N}`, where
//! - P (n×n, upper triangle stored) = 2σ·blkdiag(R, Q, R, Q, …, R, Q_f) and q = −2σ R ũʳ on the
//!   inputs (0 on the states), so that ½zᵀPz + qᵀz is σ times the cost
//!   `Σ_{k=1}^{N−1} ‖x̃_k − x̃ʳ_k‖²_Q + ‖x̃_N − x̃ʳ_N‖²_{Q_f} + Σ_{k=0}^{N−1} ‖ũ_k − ũʳ_k‖²_R`
//!   up to a constant, with σ = [`Weights::cost_scale`]; the Q_f block is a full 12×12 upper
//!   triangle (explicit zeros kept).
//! - The zero-cone rows (12 N) are the dynamics `δx_{k+1} − A_d δx_k − B_d ũ_k = A_d x̃ʳ_k − x̃ʳ_{k+1}`
//!   (`A_d x̃_0 − x̃ʳ_1` for k = 0: δx_0 = 0 and x̃ʳ_0 is the measured state).
//! - The non-negative rows (8 N) are the motor limits, per stage `ũ_k ≤ u_max − u_hover` then
//!   `−ũ_k ≤ u_hover − u_min`.
//!
//! The sparsity of A_d and B_d is the *structural* pattern of the hover model (what is non-zero
//! for generic parameters), so vehicles with other parameters reuse the same pattern: only the
//! values of P and A change (`update_P` / `update_A`), and per step only `q` and `b`.

use clarabel::algebra::CscMatrix;
use nalgebra::SVector;

use super::linear::{dare, hover_linearization, DiscreteModel, MatX, MatXU, VecX, NU, NX};
use super::riccati::LqGains;
use super::settings::{MpcSettings, TerminalCost};
use super::targets::Targets;
use crate::error::{Error, Result};
use crate::params::QuadParams;
use crate::schema::Settings;

/// Variables per stage.
pub(crate) const NZ: usize = NU + NX;
/// Non-negative rows per stage.
pub(crate) const NB: usize = 2 * NU;

/// How the terminal weight of the settings resolves for a plant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Terminal {
    Riccati,
    StageMultiple(f64),
}

/// What the QP needs from the settings (weights are absolute, Q = scale · diag).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Weights {
    pub horizon: usize,
    pub q: VecX,
    pub r: SVector<f64, NU>,
    pub terminal: Terminal,
    pub max_iter: u32,
    pub tolerance: f64,
}

impl Weights {
    /// The weights of the settings.
    pub fn of(s: &MpcSettings) -> Weights {
        Weights {
            horizon: s.horizon,
            q: VecX::from_column_slice(&s.q_diag) * s.q_scale,
            r: SVector::<f64, NU>::from_column_slice(&s.r_diag),
            terminal: match s.terminal {
                TerminalCost::Riccati => Terminal::Riccati,
                TerminalCost::StageMultiple(f) => Terminal::StageMultiple(f),
            },
            max_iter: s.max_iter,
            tolerance: s.tolerance,
        }
    }

    /// The objective handed to Clarabel is the cost times this factor, so that its largest stage
    /// weight is at most [`MAX_WEIGHT`] (the minimiser is unchanged). Measured on the paper circle
    /// and on random far-off states, this keeps the paper's Q = 1e7·I from stalling the interior
    /// point method, and costs the preview weights nothing.
    pub fn cost_scale(&self) -> f64 {
        (MAX_WEIGHT / self.q.max().max(self.r.max())).min(1.0)
    }
}

/// Largest stage weight of the objective handed to Clarabel (see [`Weights::cost_scale`]).
const MAX_WEIGHT: f64 = 100.0;

/// Sparse matrix in compressed-column form (explicit zeros kept).
#[derive(Debug, Clone, PartialEq)]
pub struct SparseCsc {
    /// Rows.
    pub nrows: usize,
    /// Columns.
    pub ncols: usize,
    /// Column pointers (ncols + 1).
    pub colptr: Vec<usize>,
    /// Row index of each stored entry, sorted within a column.
    pub rowval: Vec<usize>,
    /// Value of each stored entry.
    pub nzval: Vec<f64>,
}

impl SparseCsc {
    fn from_triplets(nrows: usize, ncols: usize, mut t: Vec<(usize, usize, f64)>) -> Self {
        t.sort_by_key(|&(r, c, _)| (c, r));
        debug_assert!(t.windows(2).all(|w| (w[0].0, w[0].1) != (w[1].0, w[1].1)));
        let mut colptr = vec![0usize; ncols + 1];
        for &(_, c, _) in &t {
            colptr[c + 1] += 1;
        }
        for c in 0..ncols {
            colptr[c + 1] += colptr[c];
        }
        SparseCsc {
            nrows,
            ncols,
            colptr,
            rowval: t.iter().map(|x| x.0).collect(),
            nzval: t.iter().map(|x| x.2).collect(),
        }
    }

    pub(crate) fn to_clarabel(&self) -> CscMatrix<f64> {
        CscMatrix::new(
            self.nrows,
            self.ncols,
            self.colptr.clone(),
            self.rowval.clone(),
            self.nzval.clone(),
        )
    }

    /// `y += M x` (for residual checks).
    pub fn mul_add(&self, x: &[f64], y: &mut [f64]) {
        for (c, xc) in x.iter().enumerate().take(self.ncols) {
            for k in self.colptr[c]..self.colptr[c + 1] {
                y[self.rowval[k]] += self.nzval[k] * xc;
            }
        }
    }
}

/// Structural pattern of (A_d, B_d): entries that are non-zero for generic parameters.
fn structural_pattern() -> ([[bool; NX]; NX], [[bool; NU]; NX]) {
    let generic = QuadParams {
        mass: 1.0,
        arm_length: 1.0,
        k_thrust: 1.0,
        k_moment: 1.0,
        inertia: [1.0; 3],
        gravity: 1.0,
        motor_min: 0.0,
        motor_max: 1.0,
    };
    let (ac, bc) = hover_linearization(&generic);
    // Pattern of exp(M) for M = [[A_c, B_c], [0, 0]]: of Σ_k |M|^k (no cancellation possible).
    let mut m = nalgebra::SMatrix::<f64, { NX + NU }, { NX + NU }>::zeros();
    m.fixed_view_mut::<NX, NX>(0, 0).copy_from(&ac.abs());
    m.fixed_view_mut::<NX, NU>(0, NX).copy_from(&bc.abs());
    let mut sum = nalgebra::SMatrix::<f64, { NX + NU }, { NX + NU }>::identity();
    let mut pw = sum;
    for _ in 0..(NX + NU) {
        pw *= m;
        sum += pw;
    }
    let mut pa = [[false; NX]; NX];
    let mut pb = [[false; NU]; NX];
    for i in 0..NX {
        for j in 0..NX {
            pa[i][j] = sum[(i, j)] != 0.0;
        }
        for j in 0..NU {
            pb[i][j] = sum[(i, NX + j)] != 0.0;
        }
    }
    (pa, pb)
}

/// Index of ũ_k in z.
#[inline]
pub(crate) fn u_index(k: usize) -> usize {
    NZ * k
}
/// Index of x̃_k (k = 1..=N) in z.
#[inline]
pub(crate) fn x_index(k: usize) -> usize {
    NZ * (k - 1) + NU
}

/// Everything that depends on the vehicle's parameters: the discrete model, the terminal weight
/// and the values of P and A in the fixed pattern.
#[derive(Debug)]
pub(crate) struct Plant {
    pub params: QuadParams,
    pub model: DiscreteModel,
    /// Terminal weight Q_f (12×12, symmetric).
    pub q_terminal: MatX,
    pub p: SparseCsc,
    pub a: SparseCsc,
    /// Hover input m g / (4 kT).
    pub u_hover: f64,
    /// Gains of the unconstrained solution (see `lq.rs`).
    pub lq: LqGains,
}

impl Plant {
    pub fn new(params: &QuadParams, dt: f64, w: &Weights) -> Result<Self> {
        params.validate()?;
        let model = DiscreteModel::new(params, dt);
        let q_terminal = match w.terminal {
            Terminal::StageMultiple(f) => MatX::from_diagonal(&(w.q * f)),
            Terminal::Riccati => dare(&model, &w.q, &w.r).ok_or_else(|| {
                Error::invalid(
                    "terminal",
                    "the discrete Riccati equation did not converge for these weights",
                )
            })?,
        };
        let (p, a) = assemble(w, &model, &q_terminal);
        let lq = LqGains::new(&model, &w.q, &w.r, &q_terminal, w.horizon)
            .ok_or_else(|| Error::invalid("r_diag", "R + Bᵀ S B is not positive definite"))?;
        Ok(Plant {
            lq,
            params: *params,
            model,
            q_terminal,
            p,
            a,
            u_hover: params.hover_input(),
        })
    }
}

/// P (upper triangle) and A with the fixed pattern (values from `model` and `q_terminal`).
fn assemble(w: &Weights, model: &DiscreteModel, q_terminal: &MatX) -> (SparseCsc, SparseCsc) {
    let n_h = w.horizon;
    let n = NZ * n_h;
    let m = (NX + NB) * n_h;
    let (pa, pb) = structural_pattern();

    let mut pt = Vec::with_capacity(n_h * NZ + NX * (NX + 1) / 2);
    for k in 0..n_h {
        for j in 0..NU {
            pt.push((
                u_index(k) + j,
                u_index(k) + j,
                2.0 * w.cost_scale() * w.r[j],
            ));
        }
        let xi = x_index(k + 1);
        if k + 1 < n_h {
            for i in 0..NX {
                pt.push((xi + i, xi + i, 2.0 * w.cost_scale() * w.q[i]));
            }
        } else {
            for j in 0..NX {
                for i in 0..=j {
                    pt.push((xi + i, xi + j, 2.0 * w.cost_scale() * q_terminal[(i, j)]));
                }
            }
        }
    }

    let mut at = Vec::new();
    let (ad, bd): (&MatX, &MatXU) = (&model.a, &model.b);
    for k in 0..n_h {
        let row0 = NX * k;
        let xn = x_index(k + 1);
        for i in 0..NX {
            at.push((row0 + i, xn + i, 1.0));
            for j in 0..NU {
                if pb[i][j] {
                    at.push((row0 + i, u_index(k) + j, -bd[(i, j)]));
                }
            }
        }
        if k >= 1 {
            let xk = x_index(k);
            for i in 0..NX {
                for j in 0..NX {
                    if pa[i][j] {
                        at.push((row0 + i, xk + j, -ad[(i, j)]));
                    }
                }
            }
        }
        let brow = NX * n_h + NB * k;
        for j in 0..NU {
            at.push((brow + j, u_index(k) + j, 1.0));
            at.push((brow + NU + j, u_index(k) + j, -1.0));
        }
    }
    debug_assert!((0..NX).all(|i| (0..NX).all(|j| pa[i][j] || ad[(i, j)] == 0.0)));
    debug_assert!((0..NX).all(|i| (0..NU).all(|j| pb[i][j] || bd[(i, j)] == 0.0)));
    (
        SparseCsc::from_triplets(n, n, pt),
        SparseCsc::from_triplets(m, n, at),
    )
}

/// Fills q (n) and b (m) for a plant, an initial error state and targets.
pub(crate) fn fill_vectors(
    w: &Weights,
    plant: &Plant,
    x0: &VecX,
    targets: &Targets,
    q: &mut [f64],
    b: &mut [f64],
) {
    let n_h = w.horizon;
    q.iter_mut().for_each(|v| *v = 0.0);
    for k in 0..n_h {
        let ui = u_index(k);
        for j in 0..NU {
            q[ui + j] = -2.0 * w.cost_scale() * w.r[j] * targets.u[k][j];
        }
    }
    // Dynamics in deviations from the targets: δx_{k+1} − A δx_k − B ũ_k = A x̃ʳ_k − x̃ʳ_{k+1}
    // (with x̃ʳ_0 replaced by the measured x̃_0 and δx_0 = 0).
    let ad = &plant.model.a;
    for k in 0..n_h {
        let from = if k == 0 { x0 } else { &targets.x[k] };
        let c = ad * from - targets.x[k + 1];
        b[NX * k..NX * (k + 1)].copy_from_slice(c.as_slice());
    }
    let p = &plant.params;
    for k in 0..n_h {
        let brow = NX * n_h + NB * k;
        for j in 0..NU {
            b[brow + j] = p.motor_max - plant.u_hover;
            b[brow + NU + j] = plant.u_hover - p.motor_min;
        }
    }
}
