//! The unconstrained optimum of the MPC QP by the Riccati recursion of finite-horizon LQ tracking.
//!
//! The QP of `problem.rs` without its motor-limit rows is an equality-constrained, strictly convex QP;
//! its minimiser is `ũ_k = −K_k x̃_k − d_k` with the time-varying gains `K_k` of the backward
//! Riccati recursion (fixed per plant) and offsets `d_k` of one backward pass over the references.
//! When every `ũ_k` of that minimiser satisfies the motor limits, it is also the minimiser of the
//! full QP (the KKT conditions hold with zero multipliers on the limits), so the interior-point
//! solve can be skipped: the answer is the same QP's exact optimum.

use nalgebra::{SMatrix, SVector};

use super::linear::{DiscreteModel, MatX, VecX, NU, NX};
use super::targets::Targets;

type MatUX = SMatrix<f64, NU, NX>;
type MatUU = SMatrix<f64, NU, NU>;
type VecU = SVector<f64, NU>;

/// Per-stage matrices of the recursion (k = 0..N).
#[derive(Debug)]
pub(crate) struct LqGains {
    /// K_k (4×12).
    k: Vec<MatUX>,
    /// H_k⁻¹ Bᵀ (4×12), H_k = R + Bᵀ S_{k+1} B.
    g: Vec<MatUX>,
    /// H_k⁻¹ R (4×4).
    hr: Vec<MatUU>,
    /// Aᵀ S_{k+1} B (12×4).
    w: Vec<SMatrix<f64, NX, NU>>,
}

impl LqGains {
    /// `None` when some H_k is not invertible (cannot happen for R ≻ 0).
    pub fn new(
        m: &DiscreteModel,
        q: &VecX,
        r: &VecU,
        q_terminal: &MatX,
        horizon: usize,
    ) -> Option<Self> {
        let (a, b) = (&m.a, &m.b);
        let qm = MatX::from_diagonal(q);
        let rm = MatUU::from_diagonal(r);
        let mut s = *q_terminal;
        let mut gains = LqGains {
            k: vec![MatUX::zeros(); horizon],
            g: vec![MatUX::zeros(); horizon],
            hr: vec![MatUU::zeros(); horizon],
            w: vec![SMatrix::<f64, NX, NU>::zeros(); horizon],
        };
        for k in (0..horizon).rev() {
            let sb = s * b;
            let h = rm + b.transpose() * sb;
            let hinv = h.cholesky()?.inverse();
            let kk = hinv * sb.transpose() * a;
            gains.g[k] = hinv * b.transpose();
            gains.hr[k] = hinv * rm;
            gains.w[k] = a.transpose() * sb;
            let next = qm + a.transpose() * s * a - gains.w[k] * kk;
            gains.k[k] = kk;
            s = 0.5 * (next + next.transpose());
        }
        Some(gains)
    }
}

/// The unconstrained minimiser: fills `u` (N inputs ũ_k) and `x` (N + 1 error states, x[0] = x̃_0).
#[allow(clippy::too_many_arguments)]
pub(crate) fn solve(
    gains: &LqGains,
    m: &DiscreteModel,
    q: &VecX,
    q_terminal: &MatX,
    x0: &VecX,
    targets: &Targets,
    u: &mut [VecU],
    x: &mut [VecX],
) {
    let n_h = gains.k.len();
    // Backward pass: s_N = −Q_f x̃ʳ_N, d_k = H⁻¹(Bᵀ s_{k+1} − R ũʳ_k),
    // s_k = −Q x̃ʳ_k + Aᵀ (s_{k+1} − S_{k+1} B d_k).
    let mut s = -(q_terminal * targets.x[n_h]);
    for k in (0..n_h).rev() {
        let d = gains.g[k] * s - gains.hr[k] * targets.u[k];
        u[k] = d;
        if k > 0 {
            s = -q.component_mul(&targets.x[k]) + m.a.transpose() * s - gains.w[k] * d;
        }
    }
    // Forward pass.
    x[0] = *x0;
    for k in 0..n_h {
        let uk = -(gains.k[k] * x[k]) - u[k];
        u[k] = uk;
        x[k + 1] = m.a * x[k] + m.b * uk;
    }
}
