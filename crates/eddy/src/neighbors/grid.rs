//! The uniform grid: cells, the counting sort, and the candidate scans over x-runs.

use std::ops::Range;

use rayon::prelude::*;

use super::Periodicity;
use crate::vector::Vector;

/// The padding of the coordinate arrays: at least the most candidates tested together in
/// [`super::NeighborList::build`] (24 in 3D and 12 in 2D, a little more than a typical run of
/// 2¼ radii).
const MAX_CHUNK: usize = 32;

/// Cells along x per cell along y and z. Finer cells along the runs trim each run from three
/// support radii to 2 + 1/X_SPLIT without adding runs (BENCHMARKS.md, the grid's geometry).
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

/// A uniform grid over a box, rebuilt from the particle positions by [`Grid::sort`].
#[derive(Debug, Clone)]
pub struct Grid<V: Vector> {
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
    /// `cell_size / X_SPLIT` along x, in linear order (x fastest).
    pub fn new(lo: V, hi: V, cell_size: f32) -> Result<Self, GridError> {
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
            let split = if a == 0 { X_SPLIT as f32 } else { 1.0 };
            let cells = ((hi.get(a) - lo.get(a)) * split / cell_size).floor() as f64 + 1.0;
            *d = cells.min(1e30) as u128;
        }
        let cells = dims128[0].saturating_mul(dims128[1]).saturating_mul(dims128[2]);
        if cells > MAX_CELLS as u128 {
            return Err(GridError::TooManyCells { cells, dims: dims128, extent: (hi - lo).to_xyz(), cell_size });
        }
        let dims = dims128.map(|d| d as usize);
        let cells = cells as usize;
        // A hair larger than asked, so that rounding in (p − origin)/cell can never put two
        // points closer than `cell_size` two cells apart.
        let cell_size = cell_size * (1.0 + 1e-5);
        Ok(Self {
            origin: lo,
            cell_size,
            inv_cell: [X_SPLIT as f32 / cell_size, 1.0 / cell_size, 1.0 / cell_size],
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
                *key = this.linear(cell) as u32;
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
    /// [`super::NeighborList::build`] can test candidates several at a time.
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
}

impl<V: Vector> Grid<V> {
    /// Calls `f(j, r²)` for each point `j` bound to the grid with r² = |q − x_j|² < `r2max`
    /// (nearest image across periodic faces), in the order of [`Grid::for_each_run`]: the
    /// scan [`super::NeighborList::build`] does, for passes that use the pairs at once instead of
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

    /// Whether [`Grid::for_each_hit_ahead`] can be used: without periodic axes, where the stencil's rows ahead of a cell hold only later slots.
    pub fn scans_ahead(&self) -> bool {
        !self.periodicity.any()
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
    pub(super) fn hits_chunked<const CHUNK: usize>(
        &self,
        q: V,
        r2max: f32,
        ahead: Option<usize>,
        mut f: impl FnMut(usize, f32),
    ) {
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
