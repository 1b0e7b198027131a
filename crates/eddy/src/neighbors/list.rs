//! Neighbour lists built from the grid's candidate scan, in blocks of queries.

use rayon::prelude::*;

use super::Grid;
use crate::vector::Vector;

/// Compact neighbour lists, in blocks of [`BLOCK`] queries: query `i`'s neighbours are
/// `blocks[i / BLOCK][ranges[i].0 .. ranges[i].1]`, so the lists take 4 bytes per pair plus 8
/// per query, whatever the spread of the counts (a fixed stride sized for the most neighbours
/// wastes most of the boundary lists, where most particles have none: ARCHITECTURE.md). Each
/// block is filled by one task, so the build needs no second pass and no copy.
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
    /// (r² < radius², with r² summed over the axes in order as [`super::distance_squared`] does), in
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
