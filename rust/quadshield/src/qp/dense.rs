//! An exact dense solver for the shield's tiny QP:
//!
//! ```text
//!     min_x ½ ‖x − x0‖²   s.t.   a_jᵀ x ≥ b_j  (j = 0..m),   lo ≤ x ≤ hi
//! ```
//!
//! with `x ∈ R^N` (N = 4 motors, or 6 with the two slacks of the relaxed problem). This is the dual
//! active-set method of Goldfarb and Idnani (1983) specialised to an identity Hessian: it starts
//! from the unconstrained minimiser `x0`, adds the most violated constraint, moves along the
//! projection of its normal on the null space of the active normals and drops a constraint whose
//! multiplier reaches zero. Every iterate is optimal for the constraints in its active set and
//! the objective grows strictly, so it ends in finitely many steps, either at the optimum or with
//! a proof of infeasibility (a violated constraint whose normal is a non-negative combination of
//! the active normals). The active set holds at most N linearly independent constraints and every
//! linear-algebra step is a tiny Gram solve on the stack.
//!
//! For speed the rows are held in blocks of four, coordinate-major (see [`Rows`]), so that the
//! scan for the most violated row is straight-line code over fixed-width lanes (one AVX2 register
//! per coordinate of a block, where the processor has AVX2: detected at run time, no fused
//! multiply-add, bit-identical to the portable build); violations are compared as `v |v| / ‖a‖²`
//! (no square root per row); an `x0` that violates nothing is returned before any division; the
//! bounds are implicit unit rows. The answer is the exact projection of `x0` on the final active
//! constraints, with one step of iterative refinement for badly conditioned problems
//! ([`DenseQp::refined`]). A [`DenseQp`] keeps its buffers between solves: once warm, solving
//! allocates nothing.

// Index loops read best in the linear algebra below.
#![allow(clippy::needless_range_loop)]

use super::result::{QpResult, QpStatus};
use super::rows::{Rows, BLOCK};
use crate::simd::multiversion;

/// Iteration cap (each iteration adds or drops one constraint).
pub const MAX_ITERATIONS: usize = 200;

/// The ℓ1 norm.
#[inline(always)]
fn l1<const N: usize>(v: &[f64; N]) -> f64 {
    v.iter().map(|e| e.abs()).sum()
}

/// The feasibility tolerance: it scales with the ℓ1 norms of `x0` and of the iterate (round-off
/// grows with them; the ℓ1 norm needs no square root).
#[inline(always)]
fn tolerance(x0_norm: f64, x_norm: f64) -> f64 {
    1e-10 * (1.0 + x0_norm.max(x_norm))
}

#[inline(always)]
fn dot<const N: usize>(a: &[f64; N], b: &[f64; N]) -> f64 {
    let mut s = 0.0;
    for i in 0..N {
        s += a[i] * b[i];
    }
    s
}

/// Cholesky factor `L` (lower triangular, `k × k`) of the active set's Gram matrix, with the
/// reciprocals of its diagonal, grown one row at a time.
struct Cholesky<const N: usize> {
    l: [[f64; N]; N],
    inv_diag: [f64; N],
    k: usize,
}

impl<const N: usize> Cholesky<N> {
    fn new() -> Self {
        Cholesky {
            l: [[0.0; N]; N],
            inv_diag: [0.0; N],
            k: 0,
        }
    }

    /// `L⁻¹ c`.
    #[inline(always)]
    fn forward(&self, c: &[f64; N]) -> [f64; N] {
        let mut t = [0.0; N];
        for i in 0..self.k {
            let mut s = c[i];
            for m in 0..i {
                s -= self.l[i][m] * t[m];
            }
            t[i] = s * self.inv_diag[i];
        }
        t
    }

    /// `L⁻ᵀ t`.
    #[inline(always)]
    fn backward(&self, t: &[f64; N]) -> [f64; N] {
        let mut y = [0.0; N];
        for i in (0..self.k).rev() {
            let mut s = t[i];
            for m in i + 1..self.k {
                s -= self.l[m][i] * y[m];
            }
            y[i] = s * self.inv_diag[i];
        }
        y
    }

    /// Appends the row `(t, √d)` (the new constraint's `L⁻¹ N_Wᵀ a` and `‖z‖²`).
    #[inline(always)]
    fn push(&mut self, t: &[f64; N], d: f64) {
        let k = self.k;
        self.l[k][..k].copy_from_slice(&t[..k]);
        let s = d.sqrt();
        self.l[k][k] = s;
        self.inv_diag[k] = 1.0 / s;
        self.k += 1;
    }

    /// Factors the Gram matrix of the first `k` rows anew. False when not positive definite.
    #[inline(always)]
    fn refactor(&mut self, rows: &[[f64; N]; N], k: usize) -> bool {
        self.k = 0;
        for i in 0..k {
            let mut c = [0.0; N];
            for j in 0..i {
                c[j] = dot(&rows[j], &rows[i]);
            }
            let t = self.forward(&c);
            let d = dot(&rows[i], &rows[i]) - dot(&t, &t);
            if d.is_nan() || d <= 1e-300 {
                return false;
            }
            self.push(&t, d);
        }
        true
    }
}

/// Minimises `½‖x − x0‖²` subject to `a[j]ᵀ x ≥ b[j]` for every row `j` (no bounds). A convenience
/// wrapper that allocates; the shield uses [`DenseQp::solve`].
pub fn solve<const N: usize>(x0: &[f64; N], a: &[[f64; N]], b: &[f64]) -> QpResult<N> {
    let rows = Rows::from_rows(a, b);
    DenseQp::<N>::new().solve(x0, &rows, &[f64::NEG_INFINITY; N], &[f64::INFINITY; N])
}

/// The solver's reusable workspace: per block of rows, the squared norms and the mask.
#[derive(Debug, Clone, Default)]
pub struct DenseQp<const N: usize> {
    /// `‖a_j‖²`: violations `v` are compared as `v |v| / ‖a‖²`, the signed square of the
    /// violation along the normal, which orders rows as `v / ‖a‖` does without a square root
    /// per row.
    inv_sq: Vec<[f64; BLOCK]>,
    /// 0 for rows outside the active set, +inf for rows in it, for zero rows and for padding
    /// (added to the key: such a row is never selected).
    mask: Vec<[f64; BLOCK]>,
    /// One step of iterative refinement in the final projection (see [`DenseQp::refined`]).
    refine: bool,
}

/// A constraint of the active set: general row `j < m`, lower bound `m + d`, upper bound
/// `m + N + d`.
#[inline(always)]
fn constraint<const N: usize>(
    rows: &Rows<N>,
    lo: &[f64; N],
    hi: &[f64; N],
    c: usize,
) -> ([f64; N], f64) {
    let m = rows.len();
    if c < m {
        (rows.row(c), rows.rhs(c))
    } else if c < m + N {
        let d = c - m;
        let mut e = [0.0; N];
        e[d] = 1.0;
        (e, lo[d])
    } else {
        let d = c - m - N;
        let mut e = [0.0; N];
        e[d] = -1.0;
        (e, -hi[d])
    }
}

impl<const N: usize> DenseQp<N> {
    /// A solver with empty buffers (they grow on the first solves).
    pub fn new() -> Self {
        DenseQp {
            inv_sq: Vec::new(),
            mask: Vec::new(),
            refine: false,
        }
    }

    /// A solver whose final projection takes one step of iterative refinement: the Gram solve
    /// squares the condition of the active normals, which for badly conditioned problems (the
    /// relaxed shield QP, whose slack columns are `1/√ρ` small) leaves errors in `x` well above
    /// round-off even where the constraint residuals are tiny. Costs one more triangular solve
    /// per solve.
    pub fn refined() -> Self {
        DenseQp {
            refine: true,
            ..Self::new()
        }
    }

    /// Minimises `½‖x − x0‖²` subject to the `rows` and `lo ≤ x ≤ hi` (infinite bounds allowed).
    /// Rows with a zero normal are allowed (they are satisfied or prove infeasibility); rows
    /// need not be normalised.
    pub fn solve(
        &mut self,
        x0: &[f64; N],
        rows: &Rows<N>,
        lo: &[f64; N],
        hi: &[f64; N],
    ) -> QpResult<N> {
        self.solve_from(x0, rows, lo, hi, &[])
    }

    multiversion! {
        /// [`DenseQp::solve`] started from a guess of the active set: the constraints of `start`
        /// (numbered as in [`QpResult::active_set`], at most N) join at once if the projection of
        /// `x0` on them has non-negative multipliers (then it is a valid start of the dual
        /// method); otherwise the guess is ignored. The optimum is the same (up to round-off); a
        /// good guess saves the iterations that would bring its constraints in one by one. Where
        /// the processor has AVX2, a block of four rows is one register (`crate::simd`).
        pub fn solve_from / solve_avx2 [] (
            self: &mut Self,
            x0: &[f64; N],
            rows: &Rows<N>,
            lo: &[f64; N],
            hi: &[f64; N],
            start: &[usize],
        ) -> QpResult<N> => solve_portable
    }

    #[inline(always)]
    fn solve_portable(
        &mut self,
        x0: &[f64; N],
        rows: &Rows<N>,
        lo: &[f64; N],
        hi: &[f64; N],
        start: &[usize],
    ) -> QpResult<N> {
        let m = rows.len();
        // An answer at x0 itself (no iteration).
        let at_x0 = |status| QpResult {
            status,
            x: *x0,
            iterations: 0,
            active: 0,
            active_set: [usize::MAX; N],
            multipliers: [0.0; N],
        };
        for d in 0..N {
            if lo[d] > hi[d] {
                return at_x0(QpStatus::Infeasible);
            }
        }
        // Squared norms per block (vectorisable), and whether x0 violates any constraint beyond
        // the tolerance of `run` (`v / ‖a‖ < −tol`, i.e. `v < 0` and `v² > tol² ‖a‖²`): if not,
        // x0 is the solution and no division is spent.
        let x0_norm = l1(x0);
        let tol = tolerance(x0_norm, x0_norm);
        let mut violated = (0..N).any(|d| x0[d] - lo[d] < -tol || hi[d] - x0[d] < -tol);
        let blocks = rows.blocks();
        self.inv_sq.resize(blocks.len(), [0.0; BLOCK]);
        self.mask.resize(blocks.len(), [0.0; BLOCK]);
        let tol2 = tol * tol;
        for (i, blk) in blocks.iter().enumerate() {
            let mut sq = [0.0; BLOCK];
            let mut v = [0.0; BLOCK];
            for l in 0..BLOCK {
                v[l] = -blk.b[l];
            }
            for d in 0..N {
                for l in 0..BLOCK {
                    sq[l] += blk.a[d][l] * blk.a[d][l];
                    v[l] += blk.a[d][l] * x0[d];
                }
            }
            for l in 0..BLOCK {
                let live = BLOCK * i + l < m;
                violated |= live && v[l] < 0.0 && v[l] * v[l] > tol2 * sq[l];
            }
            self.inv_sq[i] = sq;
        }
        if !violated {
            return at_x0(QpStatus::Solved);
        }
        // Reciprocal norms and masks; zero rows are checked once.
        for (i, blk) in blocks.iter().enumerate() {
            for l in 0..BLOCK {
                let sq = self.inv_sq[i][l];
                let zero = sq.is_nan() || sq <= 0.0;
                let past = BLOCK * i + l >= m;
                self.inv_sq[i][l] = if zero { 0.0 } else { 1.0 / sq };
                self.mask[i][l] = if zero || past { f64::INFINITY } else { 0.0 };
                if zero && !past && blk.b[l] > 1e-12 {
                    // 0 ≥ b_j with b_j > 0: no point at all.
                    return at_x0(QpStatus::Infeasible);
                }
            }
        }
        // Two copies of the loop, so that the hard QP's carries no trace of the refinement.
        if self.refine {
            self.run(x0, x0_norm, rows, lo, hi, start, true)
        } else {
            self.run(x0, x0_norm, rows, lo, hi, start, false)
        }
    }

    /// The most violated constraint at `x` beyond the tolerance, among those outside the active
    /// set (`bound_active` flags the bounds in it). Violations are measured along the normal.
    #[inline(always)]
    fn most_violated(
        &mut self,
        rows: &Rows<N>,
        lo: &[f64; N],
        hi: &[f64; N],
        x: &[f64; N],
        bound_active: &[bool; N],
        tol: f64,
    ) -> Option<usize> {
        let m = rows.len();
        // Four independent lanes (no loop-carried dependency), merged at the end.
        let floor = -tol * tol;
        let mut lane_v = [floor; BLOCK];
        let mut lane_j = [usize::MAX; BLOCK];
        for (i, ((blk, inv), mask)) in rows
            .blocks()
            .iter()
            .zip(&self.inv_sq)
            .zip(&self.mask)
            .enumerate()
        {
            let mut v = [0.0; BLOCK];
            for l in 0..BLOCK {
                v[l] = -blk.b[l];
            }
            for d in 0..N {
                let xd = x[d];
                for l in 0..BLOCK {
                    v[l] += blk.a[d][l] * xd;
                }
            }
            for l in 0..BLOCK {
                let key = v[l] * v[l].abs() * inv[l] + mask[l];
                let better = key < lane_v[l];
                lane_v[l] = if better { key } else { lane_v[l] };
                lane_j[l] = if better { BLOCK * i + l } else { lane_j[l] };
            }
        }
        let mut best = usize::MAX;
        let mut worst = floor;
        for l in 0..4 {
            if lane_v[l] < worst || (lane_v[l] == worst && lane_j[l] < best) {
                worst = lane_v[l];
                best = lane_j[l];
            }
        }
        for d in 0..N {
            if bound_active[d] {
                continue;
            }
            let vl = x[d] - lo[d];
            let vl = vl * vl.abs();
            if vl < worst {
                worst = vl;
                best = m + d;
            }
            let vh = hi[d] - x[d];
            let vh = vh * vh.abs();
            if vh < worst {
                worst = vh;
                best = m + N + d;
            }
        }
        (best != usize::MAX).then_some(best)
    }

    // The refinement flag is an argument so that each caller's constant gets its own copy.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn run(
        &mut self,
        x0: &[f64; N],
        x0_norm: f64,
        rows: &Rows<N>,
        lo: &[f64; N],
        hi: &[f64; N],
        start: &[usize],
        refine: bool,
    ) -> QpResult<N> {
        let m = rows.len();
        let mut tol = tolerance(x0_norm, x0_norm);
        let mut x = *x0;
        // Active set: constraint indices, their normals, their multipliers and the Cholesky
        // factor L (lower, with reciprocal diagonal) of their Gram matrix N_Wᵀ N_W.
        let mut act = [usize::MAX; N];
        let mut act_rows = [[0.0f64; N]; N];
        let mut act_rhs = [0.0f64; N];
        let mut lam = [0.0f64; N];
        let mut chol = Cholesky::<N>::new();
        let mut bound_active = [false; N];
        let mut iterations = 0usize;
        macro_rules! done {
            ($status:expr, $k:expr) => {{
                let k = $k;
                let mut active_set = [usize::MAX; N];
                let mut multipliers = [0.0; N];
                active_set[..k].copy_from_slice(&act[..k]);
                for i in 0..k {
                    // The solver works with unit rows: back to the rows as given.
                    let c = act[i];
                    multipliers[i] = if c < m {
                        lam[i] * self.inv_sq(c).sqrt()
                    } else {
                        lam[i]
                    };
                }
                return QpResult {
                    status: $status,
                    x,
                    iterations,
                    active: k,
                    active_set,
                    multipliers,
                };
            }};
        }

        // The guess: projected on at once when that is dual feasible.
        let guess = &start[..start.len().min(N)];
        if !guess.is_empty() && guess.iter().all(|&c| c < m + 2 * N) {
            for (i, &c) in guess.iter().enumerate() {
                let (mut a, mut b) = constraint(rows, lo, hi, c);
                if c < m {
                    let s = self.inv_sq(c).sqrt();
                    a = a.map(|v| v * s);
                    b *= s;
                }
                act[i] = c;
                act_rows[i] = a;
                act_rhs[i] = b;
            }
            let k = guess.len();
            let mut ok = chol.refactor(&act_rows, k);
            if ok {
                let mut c = [0.0; N];
                for i in 0..k {
                    c[i] = act_rhs[i] - dot(&act_rows[i], x0);
                }
                let l = chol.backward(&chol.forward(&c));
                ok = (0..k).all(|i| l[i] >= 0.0);
                if ok {
                    for i in 0..k {
                        for d in 0..N {
                            x[d] += l[i] * act_rows[i][d];
                        }
                        lam[i] = l[i];
                        self.set_active(m, act[i], &mut bound_active, true);
                    }
                    tol = tolerance(x0_norm, l1(&x));
                }
            }
            if !ok {
                chol.k = 0;
            }
        }
        let mut polished = 0;
        loop {
            // Step 1: the most violated constraint.
            while let Some(p) = self.most_violated(rows, lo, hi, &x, &bound_active, tol) {
                let (mut ap, mut bp) = constraint(rows, lo, hi, p);
                if p < m {
                    // Unit rows keep the Gram matrices well scaled.
                    let s = self.inv_sq(p).sqrt();
                    ap = ap.map(|v| v * s);
                    bp *= s;
                }
                let aa = dot(&ap, &ap);
                let mut lam_p = 0.0;
                // Step 2: move until p is satisfied, dropping blocking multipliers.
                loop {
                    iterations += 1;
                    if iterations > MAX_ITERATIONS {
                        done!(QpStatus::MaxIterations, chol.k);
                    }
                    let k = chol.k;
                    // c = N_Wᵀ a_p, t = L⁻¹ c, r = L⁻ᵀ t = G⁻¹ c, z = a_p − N_W r, ‖z‖² = aa − ‖t‖².
                    let mut c = [0.0; N];
                    for i in 0..k {
                        c[i] = dot(&act_rows[i], &ap);
                    }
                    let t = chol.forward(&c);
                    let r = chol.backward(&t);
                    let mut z = ap;
                    for i in 0..k {
                        for d in 0..N {
                            z[d] -= r[i] * act_rows[i][d];
                        }
                    }
                    let zz = dot(&z, &z);
                    let dependent = zz <= 1e-14 * aa;
                    let sp = dot(&ap, &x) - bp;
                    // Partial step: largest step keeping the active multipliers non-negative.
                    let mut t1 = f64::INFINITY;
                    let mut l = usize::MAX;
                    for i in 0..k {
                        if r[i] > 1e-14 * (1.0 + r[i].abs()) && lam[i] < t1 * r[i] {
                            t1 = lam[i] / r[i];
                            l = i;
                        }
                    }
                    let t2 = if dependent { f64::INFINITY } else { -sp / zz };
                    let step = t1.min(t2);
                    if !step.is_finite() {
                        done!(QpStatus::Infeasible, k);
                    }
                    if !dependent {
                        for d in 0..N {
                            x[d] += step * z[d];
                        }
                    }
                    for i in 0..k {
                        lam[i] -= step * r[i];
                    }
                    lam_p += step;
                    if t2 <= t1 {
                        // Full step: p joins the active set; its Cholesky row is (t, √‖z‖²).
                        if k == N {
                            // Cannot happen for independent rows; guard against round-off.
                            done!(QpStatus::MaxIterations, k);
                        }
                        act[k] = p;
                        act_rows[k] = ap;
                        act_rhs[k] = bp;
                        lam[k] = lam_p;
                        chol.push(&t, zz);
                        self.set_active(m, p, &mut bound_active, true);
                        // Round-off grows with the iterate.
                        tol = tolerance(x0_norm, l1(&x));
                        break;
                    }
                    // Partial step: drop the blocking constraint l and refactor.
                    self.set_active(m, act[l], &mut bound_active, false);
                    for i in l..k - 1 {
                        act[i] = act[i + 1];
                        lam[i] = lam[i + 1];
                        act_rows[i] = act_rows[i + 1];
                        act_rhs[i] = act_rhs[i + 1];
                    }
                    if !chol.refactor(&act_rows, k - 1) {
                        done!(QpStatus::MaxIterations, k - 1);
                    }
                }
            }
            // Polish: the exact projection of x0 on the active constraints removes the drift that
            // round-off leaves along their normals; then check again (rarely needed).
            let k = chol.k;
            if k == 0 || polished == 2 {
                done!(QpStatus::Solved, k);
            }
            polished += 1;
            let mut c = [0.0; N];
            for i in 0..k {
                c[i] = act_rhs[i] - dot(&act_rows[i], x0);
            }
            let mut lp = chol.backward(&chol.forward(&c));
            if (0..k).all(|i| lp[i] >= -1e-12 * (1.0 + lam[i].abs())) {
                let mut xp = *x0;
                for i in 0..k {
                    for d in 0..N {
                        xp[d] += lp[i] * act_rows[i][d];
                    }
                }
                if refine {
                    // Project the residual once more (see `DenseQp::refined`).
                    for i in 0..k {
                        c[i] = act_rhs[i] - dot(&act_rows[i], &xp);
                    }
                    let dl = chol.backward(&chol.forward(&c));
                    for i in 0..k {
                        lp[i] += dl[i];
                        for d in 0..N {
                            xp[d] += dl[i] * act_rows[i][d];
                        }
                    }
                }
                let moved: f64 = (0..N).map(|d| (xp[d] - x[d]).abs()).sum();
                x = xp;
                lam[..k].copy_from_slice(&lp[..k]);
                if moved <= tol {
                    // Too small a move to change any other constraint beyond the tolerance.
                    done!(QpStatus::Solved, k);
                }
            }
            if self
                .most_violated(rows, lo, hi, &x, &bound_active, tol)
                .is_none()
            {
                done!(QpStatus::Solved, k);
            }
        }
    }

    #[inline(always)]
    fn inv_sq(&self, j: usize) -> f64 {
        self.inv_sq[j / BLOCK][j % BLOCK]
    }

    #[inline(always)]
    fn set_active(&mut self, m: usize, c: usize, bound_active: &mut [bool; N], on: bool) {
        if c < m {
            self.mask[c / BLOCK][c % BLOCK] = if on { f64::INFINITY } else { 0.0 };
        } else {
            // A variable cannot have both bounds active (they are parallel), so one flag does.
            bound_active[(c - m) % N] = on;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_build_is_bit_identical_to_the_portable_one() {
        if !crate::simd::has_avx2() {
            return;
        }
        let mut rng = crate::rng::Rng::new(4);
        let (mut a, mut b) = (DenseQp::<4>::new(), DenseQp::<4>::new());
        let mut solved = 0;
        for _ in 0..5000 {
            let m = rng.int_inclusive(0, 25);
            let rows: Vec<[f64; 4]> = (0..m)
                .map(|_| std::array::from_fn(|_| rng.normal()))
                .collect();
            let rhs: Vec<f64> = (0..m).map(|_| rng.range(-3.0, 0.5)).collect();
            let rows = Rows::from_rows(&rows, &rhs);
            let x0: [f64; 4] = std::array::from_fn(|_| rng.range(-2.0, 2.0));
            let (lo, hi) = ([-1.5; 4], [1.5; 4]);
            let p = a.solve_portable(&x0, &rows, &lo, &hi, &[]);
            // SAFETY: AVX2 checked above.
            let q = unsafe { b.solve_avx2(&x0, &rows, &lo, &hi, &[]) };
            assert_eq!(p.status, q.status);
            assert_eq!(p.iterations, q.iterations);
            assert_eq!(p.x.map(f64::to_bits), q.x.map(f64::to_bits));
            assert_eq!(
                p.multipliers.map(f64::to_bits),
                q.multipliers.map(f64::to_bits)
            );
            solved += (p.status == QpStatus::Solved) as usize;
        }
        assert!(solved > 1000);
    }

    #[test]
    fn unconstrained_and_single_row() {
        let x0 = [1.0, 2.0, 3.0, 4.0];
        let r = solve(&x0, &[], &[]);
        assert_eq!(r.status, QpStatus::Solved);
        assert_eq!(r.x, x0);
        // x0 + x1 ≥ 5 → projection onto the plane.
        let r = solve(&x0, &[[1.0, 1.0, 0.0, 0.0]], &[5.0]);
        assert_eq!(r.status, QpStatus::Solved);
        assert!((r.x[0] - 2.0).abs() < 1e-12 && (r.x[1] - 3.0).abs() < 1e-12);
    }

    #[test]
    fn box_and_conflict() {
        let x0 = [0.0; 4];
        let a = [
            [1.0, 0.0, 0.0, 0.0],
            [-1.0, 0.0, 0.0, 0.0],
            [1.0, 1.0, 1.0, 1.0],
        ];
        // x0 ≥ 1, x0 ≤ 2, sum ≥ 10 → x = (2, 8/3, 8/3, 8/3).
        let r = solve(&x0, &a, &[1.0, -2.0, 10.0]);
        assert_eq!(r.status, QpStatus::Solved);
        assert!((r.x[0] - 2.0).abs() < 1e-12);
        assert!((r.x[1] - 8.0 / 3.0).abs() < 1e-12);
        // The same with the bounds given as bounds.
        let rows = Rows::from_rows(&a[2..], &[10.0]);
        let inf = f64::INFINITY;
        let r = DenseQp::new().solve(&x0, &rows, &[1.0, -inf, -inf, -inf], &[2.0, inf, inf, inf]);
        assert_eq!(r.status, QpStatus::Solved);
        assert!((r.x[0] - 2.0).abs() < 1e-12);
        assert!((r.x[1] - 8.0 / 3.0).abs() < 1e-12);
        // x0 ≥ 3 and x0 ≤ 2: infeasible.
        let r = solve(&x0, &a[..2], &[3.0, -2.0]);
        assert_eq!(r.status, QpStatus::Infeasible);
        // A zero row asking for 1 ≤ 0.
        let r = solve(&x0, &[[0.0; 4]], &[1.0]);
        assert_eq!(r.status, QpStatus::Infeasible);
        // Bounds against a row: sum ≥ 10 with x ≤ 2.
        let r = DenseQp::new().solve(&x0, &rows, &[-inf; 4], &[2.0; 4]);
        assert_eq!(r.status, QpStatus::Infeasible);
    }
}
