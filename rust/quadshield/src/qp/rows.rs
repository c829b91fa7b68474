//! The general rows `a_jᵀ x ≥ b_j` of the small QPs, in the layout the dense solver scans.

// Index loops read best for the coordinate-major blocks.
#![allow(clippy::needless_range_loop)]

/// Rows per block of [`Rows`].
pub(crate) const BLOCK: usize = 4;

/// Four rows, coordinate-major: `a[d][l]` is coordinate `d` of row `l`. Lanes past the end of
/// [`Rows`] hold stale values (the solver masks them).
#[derive(Debug, Clone, Copy)]
pub(crate) struct RowBlock<const N: usize> {
    pub(crate) a: [[f64; BLOCK]; N],
    pub(crate) b: [f64; BLOCK],
}

impl<const N: usize> RowBlock<N> {
    const ZERO: Self = RowBlock {
        a: [[0.0; BLOCK]; N],
        b: [0.0; BLOCK],
    };
}

/// General rows `a_jᵀ x ≥ b_j`, stored in blocks of four rows, coordinate-major: the layout the
/// solver scans with straight-line code over fixed-width lanes.
#[derive(Debug, Clone)]
pub struct Rows<const N: usize> {
    blocks: Vec<RowBlock<N>>,
    len: usize,
}

impl<const N: usize> Default for Rows<N> {
    fn default() -> Self {
        Rows::new()
    }
}

impl<const N: usize> Rows<N> {
    /// No rows.
    pub fn new() -> Self {
        Rows {
            blocks: Vec::new(),
            len: 0,
        }
    }
    /// No rows, with room for `n`.
    pub fn with_capacity(n: usize) -> Self {
        Rows {
            blocks: Vec::with_capacity(n.div_ceil(BLOCK)),
            len: 0,
        }
    }
    /// The number of rows.
    pub fn len(&self) -> usize {
        self.len
    }
    /// No rows.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    /// Removes every row (the storage stays).
    pub fn clear(&mut self) {
        self.len = 0;
    }
    /// Makes room for `n` more rows (then [`Rows::push`] does not grow the storage).
    #[inline]
    pub fn reserve(&mut self, n: usize) {
        let need = (self.len + n).div_ceil(BLOCK);
        if self.blocks.len() < need {
            self.blocks.resize(need, RowBlock::ZERO);
        }
    }
    /// Appends the row `aᵀ x ≥ b`.
    #[inline]
    pub fn push(&mut self, a: &[f64; N], b: f64) {
        let (i, l) = (self.len / BLOCK, self.len % BLOCK);
        if i == self.blocks.len() {
            self.blocks.push(RowBlock::ZERO);
        }
        let blk = &mut self.blocks[i];
        for d in 0..N {
            blk.a[d][l] = a[d];
        }
        blk.b[l] = b;
        self.len += 1;
    }
    /// Row `j`'s normal.
    #[inline(always)]
    pub fn row(&self, j: usize) -> [f64; N] {
        assert!(j < self.len, "row {j} of {}", self.len);
        let blk = &self.blocks[j / BLOCK];
        std::array::from_fn(|d| blk.a[d][j % BLOCK])
    }
    /// Row `j`'s right-hand side.
    #[inline(always)]
    pub fn rhs(&self, j: usize) -> f64 {
        assert!(j < self.len, "row {j} of {}", self.len);
        self.blocks[j / BLOCK].b[j % BLOCK]
    }
    /// Every right-hand side, in order.
    pub fn rhs_vec(&self) -> Vec<f64> {
        (0..self.len).map(|j| self.rhs(j)).collect()
    }
    /// The blocks in use (lanes of the last one past the end are stale).
    #[inline(always)]
    pub(crate) fn blocks(&self) -> &[RowBlock<N>] {
        &self.blocks[..self.len.div_ceil(BLOCK)]
    }
    /// Rows from an array-of-rows description.
    pub fn from_rows(a: &[[f64; N]], b: &[f64]) -> Self {
        let mut r = Rows::with_capacity(a.len());
        for (row, &bj) in a.iter().zip(b) {
            r.push(row, bj);
        }
        r
    }
}
