//! What a solve of the small QPs returns (the same for the dense solver and the Clarabel glue).

/// What the solver found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QpStatus {
    /// Optimal: the KKT conditions hold to the solver's tolerance.
    Solved,
    /// The constraints admit no point (certificate found).
    Infeasible,
    /// The iteration cap was reached (degenerate cycling or round-off; not expected).
    MaxIterations,
}

/// The result of a solve.
#[derive(Debug, Clone, Copy)]
pub struct QpResult<const N: usize> {
    /// What the solver found.
    pub status: QpStatus,
    /// The minimiser (the last iterate when not solved).
    pub x: [f64; N],
    /// Iterations (constraint additions and drops).
    pub iterations: usize,
    /// Number of active constraints at the end.
    pub active: usize,
    /// The active constraints (first `active` entries): row `j < m`, lower bound of variable
    /// `d` as `m + d`, upper bound as `m + N + d`.
    pub active_set: [usize; N],
    /// Their multipliers (≥ 0 when solved): `x − x0 = Σ λ_i a_i` over the active normals (a bound
    /// `x_d ≥ lo_d` has normal `e_d`, `x_d ≤ hi_d` has `−e_d`).
    pub multipliers: [f64; N],
}
