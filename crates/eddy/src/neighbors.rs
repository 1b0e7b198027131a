//! Neighbour search on a uniform grid with a counting sort.
//!
//! Particles are sorted by cell in linear order (x fastest) every step, and the caller reorders
//! its particle arrays in that order, so that the particles of a cell — and of a run of cells
//! along x — are contiguous in memory (Müller 2003 found 10× from this kind of locality). A
//! particle's neighbours are found by walking 3^(D−1) contiguous x-runs: cells are one support
//! radius along y and z and a quarter of it along x, so a run covers 2¼ radii instead of 3.
//! (Cubic cells of half the radius, with runs trimmed to the ball, scan fewer candidates but
//! were measured 2× slower: BENCHMARKS.md.)
//!
//! The grid is clamped to a fixed box: a particle outside it is put into the nearest border cell.
//! Clamping moves cell coordinates by at most as much as positions, so two particles within the
//! support radius still land in cells the stencil covers and every neighbour is still found; one stray
//! particle only costs time, never memory. [`Grid::outside`] reports how many were clamped.
//!
//! Axes can be periodic ([`Grid::periodic`]): the grid then spans exactly one period along them,
//! the stencil wraps around, and each wrapped run comes with the image offset of its points, so
//! distances are those of the nearest image ([`Periodicity::min_image`]).
//!
//! [`brute_force`] is the all-pairs reference every variant is tested against.

use std::ops::Range;

use rayon::prelude::*;

use crate::vector::Vector;

/// The padding of the coordinate arrays: at least the most candidates tested together in
/// [`NeighborList::build`] (24 in 3D and 12 in 2D, a little more than a typical run of 2¼
/// radii; chosen by counting instructions with callgrind).
const MAX_CHUNK: usize = 32;

/// Cells along x per cell along y and z. Finer cells along the runs trim each run from three
/// support radii to 2 + 1/X_SPLIT, without adding runs (6 % fewer instructions per step in 3D,
/// counted with callgrind).
pub const X_SPLIT: usize = 4;

/// The most cells a grid may have (4 bytes each, twice): 2²⁷ cells is 1 GiB.
pub const MAX_CELLS: usize = 1 << 27;

/// A grid that cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GridError {
    /// The box is too large for the cell size.
    #[error(
        "the neighbour grid would need {cells} cells ({dims:?}) for a box of {extent:?} at a \
         support radius of {cell_size}; at most {MAX_CELLS} are allowed: shrink the domain or use \
         a larger particle spacing"
    )]
    TooManyCells {
        /// Requested cells.
        cells: u128,
        /// Cells per axis.
        dims: [u128; 3],
        /// Size of the box.
        extent: [f32; 3],
        /// Cell size.
        cell_size: f32,
    },
    /// A periodic axis too short for the stencil.
    #[error(
        "a periodic axis of length {length} holds only {cells} cells of the search radius \
         {cell_size}; it needs at least {needed} (make the domain longer along it, or the \
         spacing finer)"
    )]
    PeriodTooShort {
        /// Length of the axis.
        length: f32,
        /// Cells that fit.
        cells: usize,
        /// Cells needed.
        needed: usize,
        /// Cell size.
        cell_size: f32,
    },
    /// A non-positive or non-finite cell size or box.
    #[error("the neighbour grid needs a positive, finite cell size and box (got cell size {cell_size}, box {lo:?} to {hi:?})")]
    InvalidGeometry {
        /// Cell size.
        cell_size: f32,
        /// Lower corner.
        lo: [f32; 3],
        /// Upper corner.
        hi: [f32; 3],
    },
}

/// The periodic axes of a box: the period along each axis, 0 where the axis is not periodic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Periodicity<V: Vector> {
    /// Period per axis (0 = not periodic).
    pub period: V,
    half: V,
    lo: V,
}

impl<V: Vector> Periodicity<V> {
    /// No periodic axis.
    pub fn none() -> Self {
        Self { period: V::ZERO, half: V::ZERO, lo: V::ZERO }
    }

    /// Periodic along the axes marked in `periodic`, with the period of the box `lo..hi`.
    pub fn new(lo: V, hi: V, periodic: [bool; 3]) -> Self {
        let period = V::from_fn(|a| if periodic[a] { hi.get(a) - lo.get(a) } else { 0.0 });
        Self { period, half: period * 0.5, lo }
    }

    /// Whether any axis is periodic.
    pub fn any(&self) -> bool {
        (0..V::DIM).any(|a| self.period.get(a) > 0.0)
    }

    /// Whether axis `a` is periodic.
    pub fn is_periodic(&self, a: usize) -> bool {
        self.period.get(a) > 0.0
    }

    /// The nearest image of a difference of positions (shorter than half a period).
    #[inline(always)]
    pub fn min_image(&self, d: V) -> V {
        d.min_image(self.period, self.half)
    }

    /// |a − b|² between nearest images, summed over the axes in order as [`distance_squared`].
    #[inline(always)]
    pub fn distance_squared(&self, a: V, b: V) -> f32 {
        let d = self.min_image(a - b);
        let mut sum = d.get(0) * d.get(0) + d.get(1) * d.get(1);
        if V::DIM == 3 {
            sum += d.get(2) * d.get(2);
        }
        sum
    }

    /// `x` moved by whole periods into the box, along the periodic axes.
    #[inline(always)]
    pub fn wrap(&self, x: V) -> V {
        let mut x = x;
        for a in 0..V::DIM {
            let l = self.period.get(a);
            if l > 0.0 {
                let lo = self.lo.get(a);
                let mut c = x.get(a);
                if c < lo {
                    c += l;
                } else if c >= lo + l {
                    c -= l;
                }
                // Rounding can land exactly on the upper face.
                if c >= lo + l {
                    c = lo;
                }
                x.set(a, c);
            }
        }
        x
    }
}

/// The order of the cells, and so of the sorted particles.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CellOrder {
    /// Linear (x fastest), with cells split [`X_SPLIT`]× along x: the 3^(D−1) x-runs of a
    /// stencil are contiguous. The default.
    Linear,
    /// Z-order (Morton) of cubic cells: neighbourhoods are more compact in memory, but each of
    /// the 3^D stencil cells is a range of its own. Kept to measure against (BENCHMARKS.md).
    Morton,
}

/// Interleaves the bits of `c` (`dim` coordinates of at most 10 bits).
fn morton(c: [usize; 3], dim: usize) -> usize {
    let mut key = 0usize;
    for bit in 0..10 {
        for (a, &x) in c.iter().enumerate().take(dim) {
            key |= ((x >> bit) & 1) << (bit * dim + a);
        }
    }
    key
}

/// A uniform grid over a box, rebuilt from the particle positions by [`Grid::sort`].
#[derive(Debug, Clone)]
pub struct Grid<V: Vector> {
    order_kind: CellOrder,
    origin: V,
    cell_size: f32,
    /// Cells per unit length along each axis (x is split into [`X_SPLIT`] finer cells).
    inv_cell: [f32; 3],
    dims: [usize; 3],
    /// `cell_start[c]..cell_start[c + 1]` is the sorted range of cell `c`.
    cell_start: Vec<u32>,
    cursor: Vec<u32>,
    keys: Vec<u32>,
    order: Vec<u32>,
    outside: usize,
    /// Coordinates of the sorted points, one array per axis (see [`Grid::bind`]).
    coordinates: [Vec<f32>; 3],
    periodicity: Periodicity<V>,
}

impl<V: Vector> Grid<V> {
    /// A grid over the box `lo..hi` whose cells are `cell_size` along y and z and
    /// `cell_size / X_SPLIT` along x, in linear order.
    pub fn new(lo: V, hi: V, cell_size: f32) -> Result<Self, GridError> {
        Self::with_order(lo, hi, cell_size, CellOrder::Linear)
    }

    /// A grid with the given cell order (Morton grids have cubic cells of `cell_size` and at
    /// most 1024 cells per axis).
    pub fn with_order(lo: V, hi: V, cell_size: f32, order_kind: CellOrder) -> Result<Self, GridError> {
        let x_split = if order_kind == CellOrder::Linear { X_SPLIT } else { 1 };
        let valid = cell_size > 0.0
            && cell_size.is_finite()
            && lo.is_finite()
            && hi.is_finite()
            && (0..V::DIM).all(|a| hi.get(a) >= lo.get(a));
        if !valid {
            return Err(GridError::InvalidGeometry { cell_size, lo: lo.to_xyz(), hi: hi.to_xyz() });
        }
        let mut dims128 = [1u128; 3];
        for (a, d) in dims128.iter_mut().enumerate().take(V::DIM) {
            let split = if a == 0 { x_split as f32 } else { 1.0 };
            let cells = ((hi.get(a) - lo.get(a)) * split / cell_size).floor() as f64 + 1.0;
            *d = cells.min(1e30) as u128;
        }
        let cells = dims128[0].saturating_mul(dims128[1]).saturating_mul(dims128[2]);
        if cells > MAX_CELLS as u128 {
            return Err(GridError::TooManyCells { cells, dims: dims128, extent: (hi - lo).to_xyz(), cell_size });
        }
        let dims = dims128.map(|d| d as usize);
        let cells = match order_kind {
            CellOrder::Linear => cells as usize,
            CellOrder::Morton => {
                let largest = dims.iter().copied().max().unwrap_or(1);
                if largest > 1024 {
                    return Err(GridError::TooManyCells {
                        cells,
                        dims: dims128,
                        extent: (hi - lo).to_xyz(),
                        cell_size,
                    });
                }
                let bits = largest.next_power_of_two().trailing_zeros() as usize;
                1usize << (bits * V::DIM)
            }
        };
        // A hair larger than asked, so that rounding in (p − origin)/cell can never put two
        // points closer than `cell_size` two cells apart.
        let cell_size = cell_size * (1.0 + 1e-5);
        Ok(Self {
            order_kind,
            origin: lo,
            cell_size,
            inv_cell: [x_split as f32 / cell_size, 1.0 / cell_size, 1.0 / cell_size],
            dims,
            cell_start: vec![0; cells + 1],
            cursor: vec![0; cells + 1],
            keys: Vec::new(),
            order: Vec::new(),
            outside: 0,
            coordinates: Default::default(),
            periodicity: Periodicity::none(),
        })
    }

    /// A linear-order grid over `lo..hi`, periodic along the axes marked in `periodic`: along
    /// those the grid spans exactly the box, in whole cells at least `cell_size` long (the box
    /// must hold 3 of them, along x 2·[`X_SPLIT`] + 1 of the finer ones), and the stencil wraps.
    pub fn periodic(lo: V, hi: V, cell_size: f32, periodic: [bool; 3]) -> Result<Self, GridError> {
        let mut grid = Self::new(lo, hi, cell_size)?;
        if !periodic.iter().take(V::DIM).any(|&p| p) {
            return Ok(grid);
        }
        for a in (0..V::DIM).filter(|&a| periodic[a]) {
            let length = hi.get(a) - lo.get(a);
            let split = if a == 0 { X_SPLIT } else { 1 };
            let cells = (length * split as f32 / grid.cell_size).floor() as usize;
            let needed = 2 * split + 1;
            if cells < needed {
                return Err(GridError::PeriodTooShort { length, cells, needed, cell_size });
            }
            grid.dims[a] = cells;
            grid.inv_cell[a] = cells as f32 / length;
        }
        let total = grid.dims[0] * grid.dims[1] * grid.dims[2];
        grid.cell_start = vec![0; total + 1];
        grid.cursor = vec![0; total + 1];
        grid.periodicity = Periodicity::new(lo, hi, periodic);
        Ok(grid)
    }

    /// The periodic axes of the grid.
    pub fn periodicity(&self) -> Periodicity<V> {
        self.periodicity
    }

    /// Cells per axis (1 along z in 2D).
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// The cell size along y and z: the search radius it was built for, a hair larger.
    pub fn cell_size(&self) -> f32 {
        self.cell_size
    }

    /// Number of cells.
    pub fn cell_count(&self) -> usize {
        self.cell_start.len() - 1
    }

    /// Integer cell coordinates of `p`, clamped to the grid, and whether `p` was inside.
    #[inline(always)]
    pub fn cell_of(&self, p: V) -> ([usize; 3], bool) {
        let mut cell = [0usize; 3];
        let mut inside = true;
        for (a, c) in cell.iter_mut().enumerate().take(V::DIM) {
            let x = (p.get(a) - self.origin.get(a)) * self.inv_cell[a];
            let max = (self.dims[a] - 1) as f32;
            // `!(x >= 0)` is also true for NaN.
            if !(x >= 0.0 && x < max + 1.0) {
                inside = false;
            }
            *c = x.clamp(0.0, max) as usize;
        }
        (cell, inside)
    }

    #[inline(always)]
    fn linear(&self, c: [usize; 3]) -> usize {
        c[0] + self.dims[0] * (c[1] + self.dims[1] * c[2])
    }

    /// The sort key of cell `c`.
    #[inline(always)]
    fn key(&self, c: [usize; 3]) -> usize {
        match self.order_kind {
            CellOrder::Linear => self.linear(c),
            CellOrder::Morton => morton(c, V::DIM),
        }
    }

    /// Sorts `positions` by cell with a counting sort. Afterwards [`Grid::order`] maps a sorted
    /// slot to the index in `positions`, and the cell ranges refer to sorted slots: the caller
    /// must reorder its arrays by `order` before querying. No allocation once the buffers have
    /// grown to the particle count.
    pub fn sort(&mut self, positions: &[V]) {
        let n = positions.len();
        self.keys.resize(n, 0);
        self.order.resize(n, 0);
        let mut keys = std::mem::take(&mut self.keys);
        let this = &*self;
        self.outside = keys
            .par_iter_mut()
            .zip(positions.par_iter())
            .with_min_len(1024)
            .map(|(key, &p)| {
                let (cell, inside) = this.cell_of(p);
                *key = this.key(cell) as u32;
                usize::from(!inside)
            })
            .sum();
        self.cell_start.fill(0);
        for &k in &keys {
            self.cell_start[k as usize + 1] += 1;
        }
        for c in 1..self.cell_start.len() {
            self.cell_start[c] += self.cell_start[c - 1];
        }
        self.cursor.copy_from_slice(&self.cell_start);
        for (i, &k) in keys.iter().enumerate() {
            let slot = &mut self.cursor[k as usize];
            self.order[*slot as usize] = i as u32;
            *slot += 1;
        }
        self.keys = keys;
    }

    /// Stores the coordinates of the points in sorted order (the positions given to
    /// [`Grid::sort`], reordered by [`Grid::order`]) as one array per axis, so that
    /// [`NeighborList::build`] can test candidates several at a time.
    pub fn bind(&mut self, sorted: &[V]) {
        for (axis, coordinate) in self.coordinates.iter_mut().enumerate().take(V::DIM) {
            coordinate.clear();
            coordinate.par_extend(sorted.par_iter().map(|p| p.get(axis)));
            // Padding, so that a chunk of candidates can always be read whole.
            coordinate.extend_from_slice(&[0.0; MAX_CHUNK]);
        }
    }

    /// Sorted slot → index into the positions given to the last [`Grid::sort`].
    pub fn order(&self) -> &[u32] {
        &self.order
    }

    /// How many particles of the last sort lay outside the grid's box (and were clamped).
    pub fn outside(&self) -> usize {
        self.outside
    }

    /// Calls `f` with each contiguous range of sorted slots that can hold points closer than
    /// `radius` to `p`: one x-run per row of cells (y, z) that the ball reaches, trimmed to
    /// the x-extent of the ball at that row's distance. Every point within `radius` is in one
    /// of the ranges (clamping is monotone, so this holds for clamped points too).
    ///
    /// `f` also gets the image offset of the run's points: the points of a run that wrapped
    /// around a periodic axis are near `p` as `x + offset` (zero where nothing wrapped).
    #[inline(always)]
    pub fn for_each_run(&self, p: V, mut f: impl FnMut(Range<usize>, V)) {
        let (c, _) = self.cell_of(p);
        if self.order_kind == CellOrder::Morton {
            return self.for_each_morton_cell(c, |range| f(range, V::ZERO));
        }
        let (zs, nz) = self.rows_along(2, c[2]);
        let (ys, ny) = self.rows_along(1, c[1]);
        let (xs, nx) = self.x_segments(c[0]);
        for &(z, dz) in &zs[..nz] {
            for &(y, dy) in &ys[..ny] {
                for &(x0, x1, dx) in &xs[..nx] {
                    let start = self.cell_start[self.linear([x0, y, z])] as usize;
                    let end = self.cell_start[self.linear([x1, y, z]) + 1] as usize;
                    if start < end {
                        let offset = if self.periodicity.any() { V::from_fn(|a| [dx, dy, dz][a]) } else { V::ZERO };
                        f(start..end, offset);
                    }
                }
            }
        }
    }

    /// The rows (cell index, image offset) next to cell `c` along axis `a` (y or z), wrapped on
    /// a periodic axis.
    #[inline(always)]
    fn rows_along(&self, a: usize, c: usize) -> ([(usize, f32); 3], usize) {
        let n = self.dims[a];
        if a >= V::DIM {
            return ([(0, 0.0); 3], 1);
        }
        if self.periodicity.is_periodic(a) {
            let l = self.periodicity.period.get(a);
            let below = if c == 0 { (n - 1, -l) } else { (c - 1, 0.0) };
            let above = if c + 1 == n { (0, l) } else { (c + 1, 0.0) };
            return ([below, (c, 0.0), above], 3);
        }
        let (lo, hi) = (c.saturating_sub(1), (c + 1).min(n - 1));
        let mut rows = [(0, 0.0); 3];
        for (k, r) in (lo..=hi).enumerate() {
            rows[k] = (r, 0.0);
        }
        (rows, hi - lo + 1)
    }

    /// The x-runs (first cell, last cell, image offset) around cell column `c`: one, or two where
    /// the run wraps around a periodic x axis.
    #[inline(always)]
    fn x_segments(&self, c: usize) -> ([(usize, usize, f32); 2], usize) {
        let n = self.dims[0];
        let s = X_SPLIT;
        if self.periodicity.is_periodic(0) {
            let l = self.periodicity.period.get(0);
            if c < s {
                return ([(c + n - s, n - 1, -l), (0, c + s, 0.0)], 2);
            }
            if c + s >= n {
                return ([(c - s, n - 1, 0.0), (0, c + s - n, l)], 2);
            }
        }
        ([(c.saturating_sub(s), (c + s).min(n - 1), 0.0), (0, 0, 0.0)], 1)
    }

    /// The Morton variant of [`Grid::for_each_run`]: one range per stencil cell.
    fn for_each_morton_cell(&self, c: [usize; 3], mut f: impl FnMut(Range<usize>)) {
        let range = |a: usize| c[a].saturating_sub(1)..=(c[a] + 1).min(self.dims[a] - 1);
        for z in range(2) {
            for y in range(1) {
                for x in range(0) {
                    let key = morton([x, y, z], V::DIM);
                    let (start, end) = (self.cell_start[key] as usize, self.cell_start[key + 1] as usize);
                    if start < end {
                        f(start..end);
                    }
                }
            }
        }
    }
}

/// Reorders `data` into sorted order, `data[k] = old[order[k]]`, through `scratch` (swapped in).
pub fn reorder<T: Copy + Send + Sync>(data: &mut Vec<T>, scratch: &mut Vec<T>, order: &[u32]) {
    scratch.clear();
    scratch.par_extend(order.par_iter().map(|&i| data[i as usize]));
    std::mem::swap(data, scratch);
}

/// Compact neighbour lists, in blocks of [`BLOCK`] queries: query `i`'s neighbours are
/// `blocks[i / BLOCK][ranges[i].0 .. ranges[i].1]`, so the lists take 4 bytes per pair plus 8
/// per query (a fixed stride sized for the most neighbours took up to 30 times that for the
/// boundary lists, where most particles have none). Each block is filled by one task, so the
/// build needs no second pass and no copy.
#[derive(Debug, Clone, Default)]
pub struct NeighborList {
    ranges: Vec<[u32; 2]>,
    /// Per block of queries, the hits found (kept between builds, so they do not reallocate).
    blocks: Vec<Vec<u32>>,
    /// Σ of the counts, kept from the last build.
    pairs: usize,
}

/// Queries per block of the neighbour lists (a power of two).
pub const BLOCK: usize = 512;

impl NeighborList {
    /// An empty list.
    pub fn new() -> Self {
        Self::default()
    }

    /// The neighbours of query `i` (in sorted order of the searched points).
    #[inline(always)]
    pub fn of(&self, i: usize) -> &[u32] {
        let [start, end] = self.ranges[i];
        &self.blocks[i / BLOCK][start as usize..end as usize]
    }

    /// Number of queries.
    pub fn len(&self) -> usize {
        self.ranges.len()
    }

    /// The hits of block `b` (queries `b·BLOCK ..`), in the order [`NeighborList::span`] indexes.
    pub fn block(&self, b: usize) -> &[u32] {
        &self.blocks[b]
    }

    /// Number of blocks.
    pub fn block_count(&self) -> usize {
        self.ranges.len().div_ceil(BLOCK)
    }

    /// Where query `i`'s neighbours lie in its block (`i / BLOCK`): `start..end`, so that data
    /// kept per pair can be laid out like the lists.
    #[inline(always)]
    pub fn span(&self, i: usize) -> std::ops::Range<usize> {
        let [start, end] = self.ranges[i];
        start as usize..end as usize
    }

    /// True when there are no queries.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Total number of pairs.
    pub fn pair_count(&self) -> usize {
        self.pairs
    }

    /// The most neighbours a query has.
    pub fn max_count(&self) -> usize {
        self.ranges.iter().map(|r| (r[1] - r[0]) as usize).max().unwrap_or(0)
    }

    /// Finds, for every query position, the points bound to `grid` closer than `radius`
    /// (r² < radius², with r² summed over the axes in order as [`distance_squared`] does), in
    /// parallel, and sets `sums[i]` = Σ_j weight(j, r²) over query i's neighbours (a kernel sum,
    /// folded in while the pair's r² is at hand). Candidates are tested in chunks of
    /// coordinates that the compiler vectorises into a bit mask of hits, and only the hits are
    /// appended. Deterministic: the order does not depend on the thread count.
    pub fn build<V: Vector>(
        &mut self,
        grid: &Grid<V>,
        queries: &[V],
        radius: f32,
        sums: &mut [f32],
        weight: impl Fn(usize, f32) -> f32 + Sync,
    ) {
        if V::DIM == 2 {
            self.build_chunked::<V, 12>(grid, queries, radius, sums, weight)
        } else {
            self.build_chunked::<V, 24>(grid, queries, radius, sums, weight)
        }
    }

    fn build_chunked<V: Vector, const CHUNK: usize>(
        &mut self,
        grid: &Grid<V>,
        queries: &[V],
        radius: f32,
        sums: &mut [f32],
        weight: impl Fn(usize, f32) -> f32 + Sync,
    ) {
        let n = queries.len();
        let r2max = radius * radius;
        self.ranges.resize(n, [0, 0]);
        self.blocks.resize_with(n.div_ceil(BLOCK), Vec::new);
        // Each block of queries appends its hits to its own buffer and records each query's
        // range within it.
        self.blocks
            .par_iter_mut()
            .zip(self.ranges.par_chunks_mut(BLOCK))
            .zip(sums.par_chunks_mut(BLOCK))
            .zip(queries.par_chunks(BLOCK))
            .for_each(|(((slots, ends), block_sums), block)| {
                slots.clear();
                for ((range, sum), &q) in ends.iter_mut().zip(block_sums.iter_mut()).zip(block) {
                    let first = slots.len() as u32;
                    let mut total = 0.0f32;
                    grid.hits_chunked::<CHUNK>(q, r2max, None, |j, r2| {
                        slots.push(j as u32);
                        total += weight(j, r2);
                    });
                    *range = [first, slots.len() as u32];
                    *sum = total;
                }
                // Room for an eighth more hits before the next build would reallocate, grown by
                // a half when short: particles moving between blocks rarely make a block
                // reallocate during a run.
                let need = slots.len();
                if slots.capacity() < need + need / 8 + 64 {
                    slots.reserve_exact(need / 2 + 64);
                }
            });
        self.pairs = self.blocks.iter().map(Vec::len).sum();
    }
}

impl<V: Vector> Grid<V> {
    /// Calls `f(j, r²)` for each point `j` bound to the grid with r² = |q − x_j|² < `r2max`
    /// (nearest image across periodic faces), in the order of [`Grid::for_each_run`]: the
    /// scan [`NeighborList::build`] does, for passes that use the pairs at once instead of
    /// storing them. Candidates are tested in chunks of coordinates that the compiler
    /// vectorises into a bit mask of hits.
    #[inline(always)]
    pub fn for_each_hit(&self, q: V, r2max: f32, f: impl FnMut(usize, f32)) {
        if V::DIM == 2 {
            self.hits_chunked::<12>(q, r2max, None, f)
        } else {
            self.hits_chunked::<24>(q, r2max, None, f)
        }
    }

    /// Whether [`Grid::for_each_hit_ahead`] can be used: a linear cell order without
    /// periodic axes, where the stencil's rows ahead of a cell hold only later slots.
    pub fn scans_ahead(&self) -> bool {
        self.order_kind == CellOrder::Linear && !self.periodicity.any()
    }

    /// [`Grid::for_each_hit`] for the point in slot `i` (at `q`), over the slots j > i only:
    /// the stencil's rows ahead of i's row (farther along z, or along y in the same z) and
    /// the part of i's own row's run after i. Each pair of points closer than √`r2max` is
    /// found once, from its smaller slot, at half the candidates of the full scan. Only for
    /// grids that [`Grid::scans_ahead`].
    #[inline(always)]
    pub fn for_each_hit_ahead(&self, i: usize, q: V, r2max: f32, f: impl FnMut(usize, f32)) {
        debug_assert!(self.scans_ahead());
        if V::DIM == 2 {
            self.hits_chunked::<12>(q, r2max, Some(i), f)
        } else {
            self.hits_chunked::<24>(q, r2max, Some(i), f)
        }
    }

    /// The runs of [`Grid::for_each_run`] that lie ahead of slot `i` (see
    /// [`Grid::for_each_hit_ahead`]; linear order, no periodic axis).
    #[inline(always)]
    fn for_each_run_ahead(&self, i: usize, p: V, mut f: impl FnMut(Range<usize>)) {
        let (c, _) = self.cell_of(p);
        let (zs, nz) = self.rows_along(2, c[2]);
        let (ys, ny) = self.rows_along(1, c[1]);
        let (xs, _) = self.x_segments(c[0]);
        let (x0, x1, _) = xs[0];
        for &(z, _) in &zs[..nz] {
            if z < c[2] {
                continue;
            }
            for &(y, _) in &ys[..ny] {
                if z == c[2] && y < c[1] {
                    continue;
                }
                let mut start = self.cell_start[self.linear([x0, y, z])] as usize;
                let end = self.cell_start[self.linear([x1, y, z]) + 1] as usize;
                if z == c[2] && y == c[1] {
                    start = start.max(i + 1);
                }
                if start < end {
                    f(start..end);
                }
            }
        }
    }

    #[inline(always)]
    fn hits_chunked<const CHUNK: usize>(&self, q: V, r2max: f32, ahead: Option<usize>, mut f: impl FnMut(usize, f32)) {
        let [xs, ys, zs] = &self.coordinates;
        let (qx, qy, qz) = (q.get(0), q.get(1), if V::DIM == 3 { q.get(2) } else { 0.0 });
        let mut scan = |run: Range<usize>, offset: V| {
            // Distances to the images x + offset: move the query instead.
            let qz = if V::DIM == 3 { qz - offset.get(2) } else { qz };
            let (qx, qy) = (qx - offset.get(0), qy - offset.get(1));
            let mut start = run.start;
            while start < run.end {
                // A whole chunk is read (the arrays are padded) and the lanes past the run are
                // masked off: fixed trip counts vectorise fully.
                let len = (run.end - start).min(CHUNK);
                let mut r2 = [0.0f32; CHUNK];
                let (cx, cy) = (&xs[start..start + CHUNK], &ys[start..start + CHUNK]);
                for t in 0..CHUNK {
                    let (dx, dy) = (qx - cx[t], qy - cy[t]);
                    r2[t] = dx * dx + dy * dy;
                }
                if V::DIM == 3 {
                    let cz = &zs[start..start + CHUNK];
                    for t in 0..CHUNK {
                        let dz = qz - cz[t];
                        r2[t] += dz * dz;
                    }
                }
                // A bit mask of the hits (usually a few of the chunk), then one call per hit.
                let mut mask = 0u32;
                for (t, &d) in r2.iter().enumerate() {
                    mask |= u32::from(d < r2max) << t;
                }
                mask &= u32::MAX >> (u32::BITS as usize - len);
                while mask != 0 {
                    let t = mask.trailing_zeros() as usize;
                    f(start + t, r2[t]);
                    mask &= mask - 1;
                }
                start += len;
            }
        };
        match ahead {
            Some(i) => self.for_each_run_ahead(i, q, |run| scan(run, V::ZERO)),
            None => self.for_each_run(q, scan),
        }
    }
}

/// Squared distance, summed over the axes in order (x, then y, then z): the exact value the
/// neighbour search compares with the radius.
#[inline(always)]
pub fn distance_squared<V: Vector>(a: V, b: V) -> f32 {
    let d = a - b;
    let mut sum = d.get(0) * d.get(0) + d.get(1) * d.get(1);
    if V::DIM == 3 {
        sum += d.get(2) * d.get(2);
    }
    sum
}

/// All-pairs reference: the indices `j` with `|p − points[j]|² < radius²`, ascending.
pub fn brute_force<V: Vector>(points: &[V], p: V, radius: f32) -> Vec<usize> {
    let r2max = radius * radius;
    (0..points.len()).filter(|&j| distance_squared(p, points[j]) < r2max).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{Vec2, Vec3A};
    use proptest::prelude::*;

    /// Sorts with the grid, reorders, builds the list, and compares every query's neighbour set
    /// (as original indices) with the brute-force set.
    fn check_against_brute_force<V: Vector>(points: Vec<V>, lo: V, hi: V, radius: f32) {
        for order in [CellOrder::Linear, CellOrder::Morton] {
            check_order(points.clone(), lo, hi, radius, order);
        }
    }

    /// Sorts `points` with `grid`, reorders and binds them, and builds the lists within
    /// `radius`, counting the hits: (the grid's order, the lists, the counts per sorted slot).
    fn lists<V: Vector>(grid: &mut Grid<V>, points: &[V], radius: f32) -> (Vec<u32>, NeighborList, Vec<f32>) {
        grid.sort(points);
        let order = grid.order().to_vec();
        let mut sorted = points.to_vec();
        reorder(&mut sorted, &mut Vec::new(), &order);
        grid.bind(&sorted);
        let mut list = NeighborList::new();
        let mut counted = vec![0.0; sorted.len()];
        list.build(grid, &sorted, radius, &mut counted, |_, _| 1.0);
        (order, list, counted)
    }

    fn check_order<V: Vector>(points: Vec<V>, lo: V, hi: V, radius: f32, order_kind: CellOrder) {
        let mut grid = Grid::with_order(lo, hi, radius, order_kind).unwrap();
        let (order, list, counted) = lists(&mut grid, &points, radius);
        let mut total = 0;
        for (k, &original) in order.iter().enumerate() {
            let mut found: Vec<usize> = list.of(k).iter().map(|&j| order[j as usize] as usize).collect();
            found.sort_unstable();
            let expected = brute_force(&points, points[original as usize], radius);
            assert_eq!(found, expected, "neighbours of particle {original} ({order_kind:?})");
            assert_eq!(counted[k] as usize, expected.len());
            total += expected.len();
        }
        assert_eq!(list.pair_count(), total);
        if grid.scans_ahead() {
            // The scan ahead finds exactly the list's neighbours in later slots, in its order.
            let r2 = radius * radius;
            for (k, &original) in order.iter().enumerate() {
                let mut ahead = Vec::new();
                grid.for_each_hit_ahead(k, points[original as usize], r2, |j, _| ahead.push(j as u32));
                let later: Vec<u32> = list.of(k).iter().copied().filter(|&j| j as usize > k).collect();
                assert_eq!(ahead, later, "neighbours ahead of slot {k}");
            }
        }
    }

    /// Points snapped to multiples of `radius / 4` lie exactly on cell faces and at radius.
    fn points_strategy(dim: usize) -> impl Strategy<Value = (Vec<[f32; 3]>, f32)> {
        (prop::collection::vec((prop::array::uniform3(-0.3f32..1.3), any::<bool>()), 1..300), 0.05f32..0.4).prop_map(
            move |(raw, radius)| {
                let pts = raw
                    .into_iter()
                    .map(|(mut p, snap)| {
                        if snap {
                            for x in &mut p {
                                *x = (*x / (radius * 0.25)).round() * radius * 0.25;
                            }
                        }
                        if dim == 2 {
                            p[2] = 0.0;
                        }
                        p
                    })
                    .collect();
                (pts, radius)
            },
        )
    }

    /// The periodic grid against brute force with nearest-image distances, points wrapped into
    /// the box `[0, 1)^D` (some exactly on its lower faces).
    fn check_periodic<V: Vector>(points: Vec<V>, radius: f32, periodic: [bool; 3]) {
        let (lo, hi) = (V::ZERO, V::splat(1.0));
        let Ok(mut grid) = Grid::periodic(lo, hi, radius, periodic) else { return };
        let images = grid.periodicity();
        let points: Vec<V> = points.into_iter().map(|p| images.wrap(p).max(lo).min(hi)).collect();
        let (order, list, _) = lists(&mut grid, &points, radius);
        for (k, &original) in order.iter().enumerate() {
            let mut found: Vec<usize> = list.of(k).iter().map(|&j| order[j as usize] as usize).collect();
            found.sort_unstable();
            let p = points[original as usize];
            // The grid measures to the image x + L, the reference takes (p − x) ± L: the two
            // round differently, so pairs within a rounding error of the radius may go either way.
            let within = |factor: f32| -> Vec<usize> {
                let r2 = radius * radius * factor;
                (0..points.len()).filter(|&j| images.distance_squared(p, points[j]) < r2).collect()
            };
            let (surely, possibly) = (within(1.0 - 1e-5), within(1.0 + 1e-5));
            assert!(
                surely.iter().all(|j| found.contains(j)) && found.iter().all(|j| possibly.contains(j)),
                "neighbours of particle {original} (periodic {periodic:?}): {found:?} vs {surely:?}"
            );
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn periodic_grid_matches_brute_force(
            (pts, radius) in points_strategy(3),
            px in any::<bool>(), py in any::<bool>(), pz in any::<bool>(),
        ) {
            let radius = radius.min(0.3);
            let points2: Vec<Vec2> = pts.iter().map(|p| Vec2::new(p[0], p[1])).collect();
            check_periodic(points2, radius, [px, py, false]);
            let points3: Vec<Vec3A> = pts.iter().map(|p| Vec3A::from(*p)).collect();
            check_periodic(points3, radius, [px, py, pz]);
        }

        #[test]
        fn grid_matches_brute_force_2d((pts, radius) in points_strategy(2)) {
            let points: Vec<Vec2> = pts.iter().map(|p| Vec2::new(p[0], p[1])).collect();
            check_against_brute_force(points, Vec2::ZERO, Vec2::ONE, radius);
        }

        #[test]
        fn grid_matches_brute_force_3d((pts, radius) in points_strategy(3)) {
            let points: Vec<Vec3A> = pts.iter().map(|p| Vec3A::from(*p)).collect();
            check_against_brute_force(points, Vec3A::ZERO, Vec3A::ONE, radius);
        }
    }

    #[test]
    fn far_away_particle_is_clamped_and_reported() {
        let mut points: Vec<Vec3A> = (0..50).map(|i| Vec3A::splat(i as f32 * 0.02)).collect();
        points.push(Vec3A::new(1e9, -1e9, 3.0));
        points.push(Vec3A::new(1e9 + 0.01, -1e9, 3.0));
        let mut grid = Grid::new(Vec3A::ZERO, Vec3A::ONE, 0.1).unwrap();
        assert_eq!(grid.cell_count(), (10 * X_SPLIT + 1) * 11 * 11);
        grid.sort(&points);
        assert_eq!(grid.outside(), 2);
        check_against_brute_force(points, Vec3A::ZERO, Vec3A::ONE, 0.1);
    }

    #[test]
    fn periodic_axes_too_short_are_refused_and_pairs_across_faces_are_found() {
        let err = Grid::<Vec2>::periodic(Vec2::ZERO, Vec2::new(1.0, 1.0), 0.4, [false, true, false]).unwrap_err();
        assert!(matches!(err, GridError::PeriodTooShort { needed: 3, .. }), "{err}");
        // Two points on opposite faces, 0.1 apart through the face.
        let mut grid = Grid::<Vec2>::periodic(Vec2::ZERO, Vec2::ONE, 0.2, [true, true, false]).unwrap();
        let points = vec![Vec2::new(0.02, 0.5), Vec2::new(0.92, 0.5)];
        let (_, list, _) = lists(&mut grid, &points, 0.2);
        assert_eq!(list.pair_count(), 4, "each point finds itself and the other across the face");
        let d = grid.periodicity().min_image(points[0] - points[1]);
        assert!((d.x - 0.1).abs() < 1e-6, "{d:?}");
    }

    #[test]
    fn huge_domains_are_refused() {
        let err = Grid::new(Vec3A::ZERO, Vec3A::splat(1e4), 0.01).unwrap_err();
        assert!(matches!(err, GridError::TooManyCells { .. }), "{err}");
        assert!(err.to_string().contains("shrink the domain"));
        assert!(Grid::new(Vec2::ZERO, Vec2::ONE, 0.0).is_err());
        assert!(Grid::new(Vec2::ZERO, Vec2::new(f32::NAN, 1.0), 0.1).is_err());
    }

    #[test]
    fn nan_positions_do_not_panic() {
        let points = vec![Vec2::new(f32::NAN, 0.5), Vec2::new(0.5, 0.5)];
        let mut grid = Grid::new(Vec2::ZERO, Vec2::ONE, 0.1).unwrap();
        grid.sort(&points);
        assert_eq!(grid.outside(), 1);
    }
}
