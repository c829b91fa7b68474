//! Shared airspaces: consecutive vehicles of a batch, `airspace_size` (K) at a time, fly in one
//! arena and can meet. Two vehicles of one airspace whose centres are closer than twice the
//! vehicle radius collide.
//!
//! Two searches, both over a hashed grid of cells, so that a step costs O(K) per airspace for
//! vehicles spread through it (O(K²) only in the degenerate case of a whole airspace in a few
//! cells):
//! - [`separations`]: each vehicle's distance to the nearest other vehicle's surface, exact (the
//!   same bits as the brute-force minimum: every candidate distance is computed the same way);
//! - [`Starts`]: a start moved off the vehicles already there (a reset does not teleport a
//!   vehicle into another).
//!
//! Positions are world-frame N (m). A vehicle whose position is not finite (diverged) is no one's
//! neighbour and has none.

use rayon::prelude::*;

/// Surface-to-surface gap (m) a reset keeps from every other vehicle of its airspace (small, so
/// that close formations such as the swap of 32 on its 3 m circle start where they are placed).
pub const START_GAP: f64 = 0.1;
/// Square-spiral points tried for a start before it is kept where it was (then the collision is
/// reported at the step after).
pub const START_TRIES: usize = 64;
/// Airspaces at most this large are searched by brute force (faster than a grid there).
const BRUTE_MAX: usize = 32;

#[inline]
fn dist2(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let (x, y, z) = (a[0] - b[0], a[1] - b[1], a[2] - b[2]);
    x * x + y * y + z * z
}

#[inline]
fn finite(p: &[f64; 3]) -> bool {
    p.iter().all(|c| c.is_finite())
}

/// Writes into `out[i]` the distance (m) from vehicle `i`'s surface to the nearest other vehicle's
/// surface of the same airspace, `positions` being one airspace's centres and `radius` the
/// vehicles' radius: `min_j ‖p_i − p_j‖ − 2·radius`, negative when they overlap; +inf without
/// another (finite) vehicle.
pub fn separations(positions: &[[f64; 3]], radius: f64, out: &mut [f64]) {
    debug_assert_eq!(positions.len(), out.len());
    // The square root of the least squared distance: the same bits as the least distance.
    if positions.len() <= BRUTE_MAX {
        for (i, p) in positions.iter().enumerate() {
            out[i] = nearest_brute(positions, i, p).sqrt() - 2.0 * radius;
        }
        return;
    }
    let grid = Grid::new(positions, None);
    // The queries in the grid's order (neighbouring vehicles one after another: their cells are
    // in the cache), then each written to its vehicle; a non-finite position has no neighbour.
    let mut by_cell = BY_CELL.with(|b| b.take());
    by_cell.clear();
    by_cell.resize(grid.order.len(), 0.0);
    let query = |from: usize, out: &mut [f64]| {
        for (k, o) in (from..).zip(out.iter_mut()) {
            *o = grid.nearest(k).sqrt() - 2.0 * radius;
        }
    };
    // A large airspace's queries on every thread (each vehicle's is its own: the same bits).
    if by_cell.len() >= PAR_QUERIES {
        by_cell
            .par_chunks_mut(PAR_QUERIES / 4)
            .enumerate()
            .for_each(|(c, out)| query(c * (PAR_QUERIES / 4), out));
    } else {
        query(0, &mut by_cell);
    }
    out.fill(f64::INFINITY);
    for (&i, &d) in grid.order.iter().zip(&by_cell) {
        out[i] = d;
    }
    BY_CELL.with(|b| b.set(by_cell));
}

/// Airspaces of at least this many vehicles share their nearest-vehicle queries among the
/// threads.
const PAR_QUERIES: usize = 1024;

/// The `m` nearest other vehicles of each vehicle of one airspace: calls `f(i, list)` for every
/// vehicle `i` with a finite position, `list` its neighbours as (squared distance, index), nearest
/// first, ties by index (at most `m`, fewer when the airspace has fewer finite vehicles). The
/// same lists as comparing every pair.
pub fn nearest_each(positions: &[[f64; 3]], m: usize, mut f: impl FnMut(usize, &[(f64, usize)])) {
    let mut list: Vec<(f64, usize)> = Vec::with_capacity(m + 1);
    let grid = (positions.len() > BRUTE_MAX).then(|| Grid::new(positions, None));
    for (i, p) in positions.iter().enumerate() {
        if !finite(p) || m == 0 {
            continue;
        }
        list.clear();
        let offer = |list: &mut Vec<(f64, usize)>, j: usize| {
            if j == i || !finite(&positions[j]) {
                return;
            }
            let cand = (dist2(p, &positions[j]), j);
            // (A hashed grid may offer a vehicle twice.)
            if list.len() == m && !less(&cand, &list[m - 1]) || list.iter().any(|e| e.1 == j) {
                return;
            }
            let at = list.partition_point(|e| less(e, &cand));
            list.insert(at, cand);
            list.truncate(m);
        };
        match &grid {
            None => (0..positions.len()).for_each(|j| offer(&mut list, j)),
            Some(g) => {
                // Rings until the m-th is nearer than every cell not yet searched (strictly: a
                // tie there may have the lower index).
                let c = g.cell(p);
                for r in 0..=g.reach(&c) {
                    g.ring(&c, r, |cell| {
                        g.members(&cell).iter().for_each(|&j| offer(&mut list, j))
                    });
                    let bound = r as f64 * g.h;
                    if list.len() == m && list[m - 1].0 < bound * bound {
                        break;
                    }
                }
            }
        }
        f(i, &list);
    }
}

/// The order of neighbour lists: by squared distance, then by index.
#[inline]
fn less(a: &(f64, usize), b: &(f64, usize)) -> bool {
    a.0 < b.0 || (a.0 == b.0 && a.1 < b.1)
}

/// The least squared distance from `p` (vehicle `i`) to another finite position.
fn nearest_brute(positions: &[[f64; 3]], i: usize, p: &[f64; 3]) -> f64 {
    if !finite(p) {
        return f64::INFINITY;
    }
    positions
        .iter()
        .enumerate()
        .filter(|(j, q)| *j != i && finite(q))
        .map(|(_, q)| dist2(p, q))
        .fold(f64::INFINITY, f64::min)
}

type Cell = [i64; 3];

/// `v.floor() as i64` (the same value for every `f64`, NaN and infinities included, saturating)
/// without the library call: the cell of a position is asked for every vehicle of every step.
#[inline]
fn floor_i64(v: f64) -> i64 {
    let t = v as i64;
    // (Exact below 2^53, where the truncation can differ from the floor; beyond, `v` is an
    // integer, or out of range and saturated alike.)
    t.saturating_sub(((t as f64) > v) as i64)
}

/// The finite positions of one airspace sorted into cubic cells of side `h` (by default chosen
/// so that K vehicles fill about K cells whatever the dimension they spread in: a line, a plane
/// or a volume), indexed densely over the box they span or, where that box holds too many
/// cells, by a hash of the cell.
struct Grid {
    origin: [f64; 3],
    h: f64,
    /// Cells the box of positions spans along each axis.
    span: [i64; 3],
    /// Dense indexing (else hashed into `mask + 1` buckets).
    dense: bool,
    mask: u64,
    /// Vehicle indices by bucket: `order[start[b]..start[b + 1]]`.
    start: Vec<usize>,
    order: Vec<usize>,
    /// Their positions, in the same order (contiguous for the searches).
    sorted: Vec<[f64; 3]>,
}

/// The buffers of a [`Grid`], kept by each thread for its next grid.
#[derive(Default)]
struct Buffers {
    start: Vec<usize>,
    order: Vec<usize>,
    sorted: Vec<[f64; 3]>,
    /// Scratch of the build: each vehicle's bucket, and the next free place of each bucket.
    keys: Vec<usize>,
    fill: Vec<usize>,
}

thread_local! {
    static SPARE: std::cell::Cell<Option<Buffers>> = const { std::cell::Cell::new(None) };
    /// The queries' results of [`separations`] in the grid's order, kept for the next.
    static BY_CELL: std::cell::Cell<Vec<f64>> = const { std::cell::Cell::new(Vec::new()) };
}

impl Drop for Grid {
    fn drop(&mut self) {
        let mut spare = SPARE.with(|s| s.take()).unwrap_or_default();
        spare.start = std::mem::take(&mut self.start);
        spare.order = std::mem::take(&mut self.order);
        spare.sorted = std::mem::take(&mut self.sorted);
        SPARE.with(|s| s.set(Some(spare)));
    }
}

impl Grid {
    fn new(positions: &[[f64; 3]], h: Option<f64>) -> Grid {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        let mut n = 0usize;
        for p in positions.iter().filter(|p| finite(p)) {
            n += 1;
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let n = n.max(1);
        let e: [f64; 3] = std::array::from_fn(|k| (hi[k] - lo[k]).max(0.0));
        let h = h.unwrap_or_else(|| {
            let mut s = e;
            s.sort_by(|a, b| b.total_cmp(a));
            let nf = n as f64;
            [
                s[0] / nf,
                (s[0] * s[1] / nf).sqrt(),
                (s[0] * s[1] * s[2] / nf).cbrt(),
            ]
            .into_iter()
            .fold(0.0f64, f64::max)
        });
        let h = if h > 0.0 && h.is_finite() { h } else { 1.0 };
        let origin = if lo[0].is_finite() { lo } else { [0.0; 3] };
        let spans: [f64; 3] = std::array::from_fn(|k| (e[k] / h).floor() + 1.0);
        let cells = spans[0] * spans[1] * spans[2];
        let dense = cells <= (8 * n + 64) as f64;
        let buckets = if dense {
            cells as usize
        } else {
            (2 * n).next_power_of_two()
        };
        // (The buffers of an earlier grid of this thread, reused: an airspace's grid is built
        // every step, and fresh buffers of a large one cost page faults.)
        let mut spare = SPARE.with(|s| s.take()).unwrap_or_default();
        let mut grid = Grid {
            origin,
            h,
            span: std::array::from_fn(|k| spans[k].min(i64::MAX as f64 / 4.0) as i64),
            dense,
            mask: buckets.next_power_of_two() as u64 - 1,
            start: std::mem::take(&mut spare.start),
            order: std::mem::take(&mut spare.order),
            sorted: std::mem::take(&mut spare.sorted),
        };
        grid.start.clear();
        grid.start.resize(buckets + 1, 0);
        // The bucket of each vehicle (`usize::MAX`: not finite, in no bucket).
        let keys = &mut spare.keys;
        keys.clear();
        keys.extend(positions.iter().map(|p| {
            if finite(p) {
                grid.bucket(&grid.cell(p)).unwrap_or(usize::MAX)
            } else {
                usize::MAX
            }
        }));
        for &b in keys.iter().filter(|&&b| b != usize::MAX) {
            grid.start[b + 1] += 1;
        }
        for b in 0..buckets {
            grid.start[b + 1] += grid.start[b];
        }
        let fill = &mut spare.fill;
        fill.clear();
        fill.extend_from_slice(&grid.start);
        grid.order.clear();
        grid.order.resize(grid.start[buckets], 0);
        for (i, &b) in keys.iter().enumerate() {
            if b != usize::MAX {
                grid.order[fill[b]] = i;
                fill[b] += 1;
            }
        }
        grid.sorted.clear();
        grid.sorted.extend(grid.order.iter().map(|&i| positions[i]));
        SPARE.with(|s| s.set(Some(spare)));
        grid
    }

    #[inline]
    fn cell(&self, p: &[f64; 3]) -> Cell {
        std::array::from_fn(|k| floor_i64((p[k] - self.origin[k]) / self.h))
    }

    /// The bucket of cell `c`; `None` outside the box of positions (no vehicle is there).
    #[inline]
    fn bucket(&self, c: &Cell) -> Option<usize> {
        if (0..3).any(|k| c[k] < 0 || c[k] >= self.span[k]) {
            return None;
        }
        if self.dense {
            return Some(((c[0] * self.span[1] + c[1]) * self.span[2] + c[2]) as usize);
        }
        let h = (c[0] as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ (c[1] as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
            ^ (c[2] as u64).wrapping_mul(0x1656_67B1_9E37_79F9);
        Some(((h ^ (h >> 29)) & self.mask) as usize)
    }

    /// The vehicles of cell `c` (with a hashed grid, maybe those of other cells too).
    #[inline]
    fn members(&self, c: &Cell) -> &[usize] {
        match self.bucket(c) {
            Some(b) => &self.order[self.start[b]..self.start[b + 1]],
            None => &[],
        }
    }

    /// The least squared distance from the `k`-th vehicle in the grid's order to another vehicle:
    /// rings of cells about its own, until the best found is no farther than every cell not yet
    /// searched (a cell `r + 1` rings out is at least `r·h` away), or the rings cover the box.
    fn nearest(&self, k: usize) -> f64 {
        let p = &self.sorted[k];
        let c = self.cell(p);
        let mut best = f64::INFINITY;
        // (Every position here is finite: the least squared distance is the same in any order.)
        let scan = |best: &mut f64, lo: usize, hi: usize| {
            let mut b = *best;
            let (before, after) = if lo <= k && k < hi {
                (lo..k, k + 1..hi)
            } else {
                (lo..hi, hi..hi)
            };
            for q in &self.sorted[before] {
                b = b.min(dist2(p, q));
            }
            for q in &self.sorted[after] {
                b = b.min(dist2(p, q));
            }
            *best = b;
        };
        let mut first = 0;
        if self.dense {
            // Rings 0 and 1 at once: the 3 × 3 columns of cells about `c`, each a run of
            // consecutive buckets along z; where the columns span every z cell (a flat
            // airspace), the three of one x are one run.
            let (z_lo, z_hi) = ((c[2] - 1).max(0), (c[2] + 1).min(self.span[2] - 1));
            let (y_lo, y_hi) = ((c[1] - 1).max(0), (c[1] + 1).min(self.span[1] - 1));
            let whole_z = z_lo == 0 && z_hi == self.span[2] - 1;
            for x in (c[0] - 1).max(0)..=(c[0] + 1).min(self.span[0] - 1) {
                let column = |y: i64| ((x * self.span[1] + y) * self.span[2]) as usize;
                if whole_z {
                    let (lo, hi) = (column(y_lo), column(y_hi) + self.span[2] as usize);
                    scan(&mut best, self.start[lo], self.start[hi]);
                    continue;
                }
                for y in y_lo..=y_hi {
                    let b = column(y);
                    let (lo, hi) = (b + z_lo as usize, b + z_hi as usize + 1);
                    scan(&mut best, self.start[lo], self.start[hi]);
                }
            }
            first = 2;
            if best <= self.h * self.h {
                return best;
            }
        }
        for r in first..=self.reach(&c) {
            self.ring(&c, r, |cell| {
                if let Some(b) = self.bucket(&cell) {
                    scan(&mut best, self.start[b], self.start[b + 1]);
                }
            });
            let bound = r as f64 * self.h;
            if best <= bound * bound {
                break;
            }
        }
        best
    }

    /// The rings about cell `c` that cover the box.
    fn reach(&self, c: &Cell) -> i64 {
        (0..3)
            .map(|k| c[k].max(self.span[k] - 1 - c[k]))
            .max()
            .unwrap_or(0)
            .max(0)
    }

    /// Calls `f` with every cell of the box at Chebyshev distance `r` from `c` (with a hashed
    /// grid a bucket may come twice: its vehicles are then searched twice, which changes no
    /// minimum).
    fn ring(&self, c: &Cell, r: i64, mut f: impl FnMut(Cell)) {
        let range = |k: usize| (c[k] - r).max(0)..=(c[k] + r).min(self.span[k] - 1);
        for x in range(0) {
            for y in range(1) {
                let edge = (x - c[0]).abs() == r || (y - c[1]).abs() == r;
                for z in range(2) {
                    if edge || (z - c[2]).abs() == r {
                        f([x, y, z]);
                    }
                }
            }
        }
    }
}

/// One airspace's vehicles, for finding those within a distance of one of them (by brute force
/// for at most 32, else over a grid of cells).
pub struct Nearby {
    grid: Option<Grid>,
}

impl Nearby {
    /// The finite `positions` of one airspace.
    pub fn new(positions: &[[f64; 3]]) -> Nearby {
        Nearby {
            grid: (positions.len() > BRUTE_MAX).then(|| Grid::new(positions, None)),
        }
    }

    /// Calls `f(j)` for every other vehicle `j` whose position is within `radius` (m) of vehicle
    /// `i`'s (at least those: with a grid, also some farther ones, and some more than once);
    /// nothing for a vehicle whose position is not finite.
    pub fn within(&self, positions: &[[f64; 3]], i: usize, radius: f64, mut f: impl FnMut(usize)) {
        let p = &positions[i];
        if !finite(p) || radius.is_nan() || radius < 0.0 {
            return;
        }
        let r2 = radius * radius;
        let mut offer = |j: usize| {
            if j != i && finite(&positions[j]) && dist2(p, &positions[j]) <= r2 {
                f(j)
            }
        };
        match &self.grid {
            None => (0..positions.len()).for_each(offer),
            Some(g) => {
                let c = g.cell(p);
                // Cells more than `radius / h` rings out are farther than `radius`.
                let rings = if radius.is_finite() {
                    ((radius / g.h).ceil() as i64).min(g.reach(&c))
                } else {
                    g.reach(&c)
                };
                for r in 0..=rings {
                    g.ring(&c, r, |cell| {
                        g.members(&cell).iter().for_each(|&j| offer(j))
                    });
                }
            }
        }
    }
}

/// One airspace's vehicles by cell of side `spacing`, for moving starts off them.
pub struct Starts {
    grid: Grid,
    spacing: f64,
    /// Vehicles moved since the grid was built: searched one by one, and skipped in the grid.
    moved: Vec<usize>,
}

impl Starts {
    /// The finite `positions` of one airspace, each start to keep `spacing` (m, centre to
    /// centre) from them.
    pub fn new(positions: &[[f64; 3]], spacing: f64) -> Starts {
        let spacing = spacing.max(1e-6);
        Starts {
            grid: Grid::new(positions, Some(spacing)),
            spacing,
            moved: Vec::new(),
        }
    }

    /// Whether `p` keeps `spacing` from every vehicle but `i`.
    fn free(&self, positions: &[[f64; 3]], i: usize, p: &[f64; 3]) -> bool {
        let s2 = self.spacing * self.spacing;
        let near = |j: usize| j != i && dist2(p, &positions[j]) < s2;
        if self.moved.iter().any(|&j| near(j)) {
            return false;
        }
        let c = self.grid.cell(p);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let cell = [c[0] + dx, c[1] + dy, c[2] + dz];
                    if self
                        .grid
                        .members(&cell)
                        .iter()
                        .any(|&j| near(j) && !self.moved.contains(&j))
                    {
                        return false;
                    }
                }
            }
        }
        true
    }

    /// Vehicle `i`'s start, `positions[i]`, moved if it is closer than `spacing` to another
    /// vehicle: to the first point of a square spiral about it in its horizontal plane (points
    /// `spacing` apart, `|x|, |y| ≤ half_width`) that keeps `spacing` from every other vehicle;
    /// kept where it was after [`START_TRIES`] points. A point must also pass `ok` (clear of the
    /// obstacles) and `clear` (off the other vehicles' committed flights; the start itself too,
    /// unlike `ok`). Updates `positions[i]`; returns whether it moved.
    pub fn place(
        &mut self,
        positions: &mut [[f64; 3]],
        i: usize,
        half_width: f64,
        ok: impl Fn(&[f64; 3]) -> bool,
        clear: impl Fn(&[f64; 3]) -> bool,
    ) -> bool {
        let p = positions[i];
        if !finite(&p) || (self.free(positions, i, &p) && clear(&p)) {
            return false;
        }
        let mut tried = 0;
        let mut found = None;
        'rings: for m in 1i64.. {
            for (a, b) in spiral_ring(m) {
                let q = [
                    p[0] + a as f64 * self.spacing,
                    p[1] + b as f64 * self.spacing,
                    p[2],
                ];
                if q[0].abs() > half_width || q[1].abs() > half_width {
                    continue;
                }
                tried += 1;
                if ok(&q) && self.free(positions, i, &q) && clear(&q) {
                    found = Some(q);
                    break 'rings;
                }
                if tried >= START_TRIES {
                    break 'rings;
                }
            }
            if m as f64 * self.spacing > 2.0 * half_width {
                break;
            }
        }
        match found {
            Some(q) => {
                positions[i] = q;
                self.moved.push(i);
                true
            }
            None => false,
        }
    }
}

/// The lattice points at Chebyshev distance `m` from the origin, in a fixed order.
fn spiral_ring(m: i64) -> impl Iterator<Item = (i64, i64)> {
    (-m..=m).flat_map(move |a| {
        (-m..=m)
            .filter(move |b| a.abs() == m || b.abs() == m)
            .map(move |b| (a, b))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    fn brute(positions: &[[f64; 3]], radius: f64) -> Vec<f64> {
        (0..positions.len())
            .map(|i| nearest_brute(positions, i, &positions[i]).sqrt() - 2.0 * radius)
            .collect()
    }

    /// `n` positions: in a volume (shape 0), a plane (1, `stretch` times longer in x), a line
    /// (2), two tight clusters 3·stretch² m apart (3: 3 m at 1, 300 m at 10, a hashed grid) or
    /// a slab two or three cells thick (4, `stretch` times longer in x and y).
    fn shaped(rng: &mut Rng, n: usize, shape: u8, stretch: f64) -> Vec<[f64; 3]> {
        let (long, gap) = (5.0 * stretch, 3.0 * stretch * stretch);
        (0..n)
            .map(|_| match shape {
                0 => [
                    rng.range(-5.0, 5.0),
                    rng.range(-5.0, 5.0),
                    rng.range(0.0, 6.0),
                ],
                1 => [rng.range(-long, long), rng.range(-5.0, 5.0), 2.0],
                2 => [rng.range(-5.0, 5.0), 1.0, 2.0],
                4 => [
                    rng.range(-long, long),
                    rng.range(-long, long),
                    rng.range(1.5, 4.5),
                ],
                _ => [
                    rng.range(-0.01, 0.01) + gap * (rng.range(0.0, 1.0) > 0.5) as u8 as f64,
                    0.0,
                    0.0,
                ],
            })
            .collect()
    }

    #[test]
    fn the_grid_finds_the_brute_force_minimum_bit_for_bit() {
        let mut rng = Rng::new(3);
        for (n, shape, stretch) in [
            (33, 0, 1.0),
            (200, 0, 1.0),
            (500, 1, 1.0),
            (300, 2, 1.0),
            (400, 3, 1.0),
            (1000, 4, 6.0),
            (2000, 4, 2.0),
        ] {
            let mut pos = shaped(&mut rng, n, shape, stretch);
            pos[7] = [f64::NAN, 0.0, 0.0];
            let mut out = vec![0.0; n];
            separations(&pos, 0.1, &mut out);
            let want = brute(&pos, 0.1);
            for i in 0..n {
                assert_eq!(
                    out[i].to_bits(),
                    want[i].to_bits(),
                    "shape {shape}, vehicle {i}"
                );
            }
            assert!(out[7].is_infinite());
        }
    }

    /// The airspace-wide verification is as complete as this search: every vehicle within the
    /// radius is offered (over dense and hashed grids, in a volume, a plane, a line and two
    /// clusters, radii from inside a cell to past the box), and no vehicle beyond it.
    #[test]
    fn within_offers_every_vehicle_within_the_radius() {
        let mut rng = Rng::new(5);
        for (n, shape) in [(20, 0), (200, 0), (500, 1), (300, 2), (400, 3), (3000, 0)] {
            let mut pos = shaped(&mut rng, n, shape, 10.0);
            pos[7] = [f64::NAN, 0.0, 0.0];
            let near = Nearby::new(&pos);
            for i in (0..n).step_by(7) {
                for radius in [0.05, 0.7, 3.0, 1e3] {
                    let mut got = vec![false; n];
                    near.within(&pos, i, radius, |j| got[j] = true);
                    for j in 0..n {
                        let d2 = dist2(&pos[i], &pos[j]);
                        let want =
                            i != j && finite(&pos[i]) && d2.is_finite() && d2 <= radius * radius;
                        assert_eq!(got[j], want, "shape {shape}, {i} and {j}, radius {radius}");
                    }
                }
            }
        }
    }

    #[test]
    fn the_nearest_lists_are_those_of_every_pair() {
        let mut rng = Rng::new(4);
        for n in [5, 40, 300] {
            let mut pos: Vec<[f64; 3]> = (0..n)
                .map(|_| [rng.range(-5.0, 5.0), rng.range(-5.0, 5.0), 2.0])
                .collect();
            pos[3] = pos[1]; // a tie
            pos[4] = [f64::INFINITY, 0.0, 0.0];
            let mut seen = 0;
            nearest_each(&pos, 4, |i, list| {
                seen += 1;
                let mut all: Vec<(f64, usize)> = (0..n)
                    .filter(|&j| j != i && finite(&pos[j]))
                    .map(|j| (dist2(&pos[i], &pos[j]), j))
                    .collect();
                all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                all.truncate(4);
                assert_eq!(list, &all[..], "n {n}, vehicle {i}");
            });
            assert_eq!(seen, n - 1);
        }
    }

    #[test]
    fn the_fast_floor_is_the_floor() {
        let mut rng = Rng::new(8);
        let special = [
            0.0,
            -0.0,
            0.5,
            -0.5,
            -1.0,
            1.0 - f64::EPSILON,
            -(2f64.powi(53)) - 0.5,
            2f64.powi(53) + 2.0,
            -(2f64.powi(63)),
            2f64.powi(63),
            1e300,
            -1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
        ];
        let random = (0..100_000).map(|k| rng.range(-1e3, 1e3) * 10f64.powi(k % 12 - 4));
        for v in special.into_iter().chain(random) {
            assert_eq!(floor_i64(v), v.floor() as i64, "{v}");
        }
    }

    #[test]
    fn a_lone_vehicle_has_no_neighbour() {
        let mut out = [0.0];
        separations(&[[0.0, 0.0, 1.0]], 0.1, &mut out);
        assert!(out[0].is_infinite() && out[0] > 0.0);
        let mut out = [0.0; 2];
        separations(&[[0.0, 0.0, 1.0], [0.0, 0.3, 1.0]], 0.1, &mut out);
        assert!((out[0] - 0.1).abs() < 1e-12 && out[0] == out[1]);
    }

    #[test]
    fn starts_are_moved_off_the_vehicles_already_there() {
        let mut pos = vec![[1.0, 0.0, 0.0]; 40];
        let mut starts = Starts::new(&pos, 0.7);
        for i in 1..pos.len() {
            assert!(starts.place(&mut pos, i, 5.0, |_| true, |_| true));
        }
        for i in 0..pos.len() {
            for j in 0..i {
                assert!(dist2(&pos[i], &pos[j]).sqrt() >= 0.7 - 1e-12, "{i} {j}");
            }
            assert!(pos[i][0].abs() <= 5.0 && pos[i][1].abs() <= 5.0 && pos[i][2] == 0.0);
        }
        // Vehicle 0 was never in the way of itself.
        assert_eq!(pos[0], [1.0, 0.0, 0.0]);
        // Spread wide with a small spacing the cells are hashed: the same guarantee.
        let mut rng = Rng::new(8);
        let mut pos: Vec<[f64; 3]> = (0..100)
            .map(|_| [rng.range(-50.0, 50.0), rng.range(-50.0, 50.0), 1.0])
            .chain(std::iter::repeat([0.0, 0.0, 1.0]).take(20))
            .collect();
        let mut starts = Starts::new(&pos, 0.65);
        assert!(!starts.grid.dense);
        for i in 100..120 {
            starts.place(&mut pos, i, 60.0, |_| true, |_| true);
        }
        for i in 0..pos.len() {
            for j in 0..i {
                assert!(dist2(&pos[i], &pos[j]).sqrt() >= 0.65 - 1e-12 || (i < 100 && j < 100));
            }
        }
    }
}
