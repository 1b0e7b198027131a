//! The split of the neighbour grid's cells between the ranks: contiguous ranges of a Hilbert
//! curve, weighted by the particles in each cell.
//!
//! The curve runs over blocks of cells ([`BLOCK`]: two search radii a side, the depth of the
//! ghost layers), and within a block through its cells in linear order (x fastest). A rank owns
//! the cells of one range of that sequence; whole blocks but for the at most `ranks − 1` where
//! a range ends. Hilbert ranges are compact — a range of n blocks spans about n^(1/d) blocks a
//! side, and consecutive blocks share a face — so a subdomain's ghost shell grows as its
//! surface, n^((d−1)/d), rather than as the fixed-thickness faces of slabs, which thin as the
//! ranks grow (BENCHMARKS.md, the ghosts by subdomain size).
//!
//! The index is Skilling's (J. Skilling, "Programming the Hilbert curve", AIP Conference
//! Proceedings 707, 381–387, 2004): the coordinates' bits transposed into the index's, with the
//! rotations and reflections of each level undone.

use crate::neighbors::X_SPLIT;

/// Cells per block along x, y and z: two search radii a side (x is split into [`X_SPLIT`]
/// cells per radius), so a two-layer stencil around a cell touches at most 3 or 4 blocks per
/// axis.
pub const BLOCK: [usize; 3] = [2 * X_SPLIT, 2, 2];

/// Marks a block whose cells have more than one owner.
const SPLIT: u32 = u32::MAX;

/// The order of the cells a split cuts into ranges.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Curve {
    /// The Hilbert curve over blocks of cells, each block's cells in linear order: compact
    /// subdomains.
    Hilbert,
    /// The grid's linear order (x fastest, then y, then z): slabs across the slowest axis the
    /// ranges span, fewer ghosts than a curve's regions when a few ranks cut a flat domain.
    Linear,
}

/// Rank r owns the cells of the r-th range of the blocks' Hilbert order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Partition {
    /// The grid's cells per axis.
    dims: [usize; 3],
    /// Blocks per axis.
    blocks: [usize; 3],
    /// The owner of each cell, in linear order.
    owner: Vec<u32>,
    /// The owner of each block's cells, or [`SPLIT`].
    block_owner: Vec<u32>,
    /// The cells of each rank.
    owned: Vec<usize>,
}

impl Partition {
    /// The split of a grid of `dims` cells, with `counts` particles per cell (in linear order),
    /// between `ranks` ranks, each holding as close to an equal share of the particles as whole
    /// cells allow: rank r's range starts at the first cell of the curve before which at least
    /// r/ranks of the particles lie.
    pub fn balanced(counts: &[u32], dims: [usize; 3], ranks: usize, curve: Curve) -> Self {
        assert_eq!(counts.len(), dims.iter().product::<usize>(), "one count per cell");
        let ranks = ranks.max(1);
        let blocks: [usize; 3] = std::array::from_fn(|a| dims[a].div_ceil(BLOCK[a]).max(1));
        let total: u64 = counts.iter().map(|&c| c as u64).sum();
        let mut owner = vec![0u32; counts.len()];
        let mut owned = vec![0usize; ranks];
        // The share of the first r + 1 ranks, rounded to the nearest particle.
        let target = |r: usize| (total * (r as u64 + 1) + ranks as u64 / 2) / ranks as u64;
        let (mut rank, mut before) = (0usize, 0u64);
        let order: Box<dyn Iterator<Item = usize>> = match curve {
            Curve::Hilbert => {
                Box::new(curve_order(blocks).into_iter().flat_map(move |b| cells_of_block(b, blocks, dims)))
            }
            Curve::Linear => Box::new(0..counts.len()),
        };
        for cell in order {
            let c = counts[cell] as u64;
            // Move on to the next rank once this one has its share; the cell that crosses the
            // share goes to whichever side holds more of it.
            while rank + 1 < ranks
                && before + c > target(rank)
                && (before >= target(rank) || target(rank) - before <= before + c - target(rank))
            {
                rank += 1;
            }
            before += c;
            owner[cell] = rank as u32;
            owned[rank] += 1;
        }
        let block_owner = (0..blocks.iter().product())
            .map(|block| {
                let mut cells = cells_of_block(block, blocks, dims).map(|c| owner[c]);
                let first = cells.next().unwrap_or(SPLIT);
                if cells.all(|o| o == first) {
                    first
                } else {
                    SPLIT
                }
            })
            .collect();
        Self { dims, blocks, owner, block_owner, owned }
    }

    /// The number of ranks.
    pub fn ranks(&self) -> usize {
        self.owned.len()
    }

    /// The grid's cells per axis.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// The rank owning linear cell `cell`.
    #[inline]
    pub fn owner(&self, cell: usize) -> usize {
        self.owner[cell] as usize
    }

    /// How many cells rank `r` owns.
    pub fn cell_count(&self, r: usize) -> usize {
        self.owned[r]
    }

    /// Sets `marks[r]` for every rank r owning a cell of the box `lo ..= hi` (cell coordinates,
    /// inside the grid).
    pub fn mark_owners(&self, lo: [usize; 3], hi: [usize; 3], marks: &mut [bool]) {
        let [bx, by, bz] = BLOCK;
        let [nbx, nby, _] = self.blocks;
        for zb in lo[2] / bz..=hi[2] / bz {
            for yb in lo[1] / by..=hi[1] / by {
                for xb in lo[0] / bx..=hi[0] / bx {
                    let block = xb + nbx * (yb + nby * zb);
                    match self.block_owner[block] {
                        SPLIT => self.mark_cells(block, lo, hi, marks),
                        r => marks[r as usize] = true,
                    }
                }
            }
        }
    }

    /// [`Partition::mark_owners`] cell by cell, in one block whose cells have several owners.
    fn mark_cells(&self, block: usize, lo: [usize; 3], hi: [usize; 3], marks: &mut [bool]) {
        let [nx, ny, _] = self.dims;
        let b = block_coords(block, self.blocks);
        let range = |a: usize| {
            let start = (b[a] * BLOCK[a]).max(lo[a]);
            let end = ((b[a] + 1) * BLOCK[a]).min(self.dims[a]).min(hi[a] + 1);
            start..end
        };
        for z in range(2) {
            for y in range(1) {
                for x in range(0) {
                    marks[self.owner[x + nx * (y + ny * z)] as usize] = true;
                }
            }
        }
    }
}

/// Block coordinates of linear block `block`.
fn block_coords(block: usize, blocks: [usize; 3]) -> [usize; 3] {
    [block % blocks[0], (block / blocks[0]) % blocks[1], block / (blocks[0] * blocks[1])]
}

/// The linear cells of `block`, in linear order.
fn cells_of_block(block: usize, blocks: [usize; 3], dims: [usize; 3]) -> impl Iterator<Item = usize> {
    let b = block_coords(block, blocks);
    let range = move |a: usize| b[a] * BLOCK[a]..((b[a] + 1) * BLOCK[a]).min(dims[a]);
    range(2).flat_map(move |z| range(1).flat_map(move |y| range(0).map(move |x| x + dims[0] * (y + dims[1] * z))))
}

/// The blocks of a `blocks` grid in Hilbert order: over the axes with more than one block, in
/// the smallest power-of-two cube holding them (a block outside the grid is skipped).
fn curve_order(blocks: [usize; 3]) -> Vec<usize> {
    let axes: Vec<usize> = (0..3).filter(|&a| blocks[a] > 1).collect();
    let largest = blocks.iter().copied().max().unwrap_or(1);
    let bits = (usize::BITS - (largest - 1).leading_zeros()).max(1);
    let count: usize = blocks.iter().product();
    let mut keyed: Vec<(u64, usize)> = (0..count)
        .map(|block| {
            let b = block_coords(block, blocks);
            let mut coords: Vec<u32> = axes.iter().map(|&a| b[a] as u32).collect();
            (hilbert_index(&mut coords, bits), block)
        })
        .collect();
    keyed.sort_unstable();
    keyed.into_iter().map(|(_, block)| block).collect()
}

/// The Hilbert index of the point `coords` (each below 2^`bits`; `coords.len() · bits` ≤ 64) in
/// its cube of 2^`bits` cells a side (Skilling 2004, `AxesToTranspose`, then the transposed
/// bits read out most significant first). `coords` is overwritten.
fn hilbert_index(coords: &mut [u32], bits: u32) -> u64 {
    let n = coords.len();
    if n == 0 {
        return 0;
    }
    debug_assert!(n as u32 * bits <= 64);
    let m = 1u32 << (bits - 1);
    // Undo the excess work of each level: invert or exchange the low bits.
    let mut q = m;
    while q > 1 {
        let p = q - 1;
        for i in 0..n {
            if coords[i] & q != 0 {
                coords[0] ^= p;
            } else {
                let t = (coords[0] ^ coords[i]) & p;
                coords[0] ^= t;
                coords[i] ^= t;
            }
        }
        q >>= 1;
    }
    // Gray encode.
    for i in 1..n {
        coords[i] ^= coords[i - 1];
    }
    let mut t = 0;
    let mut q = m;
    while q > 1 {
        if coords[n - 1] & q != 0 {
            t ^= q - 1;
        }
        q >>= 1;
    }
    for c in coords.iter_mut() {
        *c ^= t;
    }
    // The transposed index: bit b of axis i is the index's bit b·n + (n − 1 − i).
    let mut index = 0u64;
    for b in (0..bits).rev() {
        for c in coords.iter() {
            index = (index << 1) | ((c >> b) & 1) as u64;
        }
    }
    index
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Consecutive indices are neighbouring cells, and every cell has one index: the curve.
    #[test]
    fn the_hilbert_index_walks_the_cube_one_face_at_a_time() {
        for (dims, bits) in [(2usize, 1u32), (2, 4), (3, 1), (3, 3)] {
            let side = 1usize << bits;
            let cells = side.pow(dims as u32);
            let mut at = vec![None; cells];
            for cell in 0..cells {
                let point: Vec<u32> = (0..dims).map(|a| ((cell / side.pow(a as u32)) % side) as u32).collect();
                let index = hilbert_index(&mut point.clone(), bits) as usize;
                assert!(index < cells && at[index].is_none(), "{dims}D, {bits} bits: index {index} twice");
                at[index] = Some(point);
            }
            let at: Vec<Vec<u32>> = at.into_iter().map(Option::unwrap).collect();
            assert!(at[0].iter().all(|&c| c == 0), "{dims}D: the curve starts at the origin");
            for w in at.windows(2) {
                let steps: u32 = w[0].iter().zip(&w[1]).map(|(a, b)| a.abs_diff(*b)).sum();
                assert_eq!(steps, 1, "{dims}D, {bits} bits: {:?} → {:?}", w[0], w[1]);
            }
        }
    }

    fn shares(p: &Partition, counts: &[u32]) -> Vec<u32> {
        let mut shares = vec![0; p.ranks()];
        for (cell, &c) in counts.iter().enumerate() {
            shares[p.owner(cell)] += c;
        }
        shares
    }

    #[test]
    fn shares_are_balanced_and_every_cell_has_one_owner() {
        let dims = [37, 9, 5];
        let counts: Vec<u32> = (0..dims.iter().product::<usize>()).map(|c| ((c * 7919) % 13) as u32 / 4).collect();
        let total: u32 = counts.iter().sum();
        for (ranks, curve) in (1..=7).flat_map(|r| [(r, Curve::Hilbert), (r, Curve::Linear)]) {
            let p = Partition::balanced(&counts, dims, ranks, curve);
            assert_eq!(p.ranks(), ranks);
            assert_eq!((0..ranks).map(|r| p.cell_count(r)).sum::<usize>(), counts.len());
            let shares = shares(&p, &counts);
            assert_eq!(shares.iter().sum::<u32>(), total);
            if curve == Curve::Linear {
                assert!((1..counts.len()).all(|c| p.owner(c - 1) <= p.owner(c)), "linear ranges");
            }
            // No share is further from the mean than a cell's worth (at most 3) and the rounding.
            for &s in &shares {
                assert!((s as f64 - total as f64 / ranks as f64).abs() <= 4.0, "{ranks} ranks: {shares:?}");
            }
        }
    }

    /// `mark_owners` finds exactly the owners of a box's cells, through whole and split blocks.
    #[test]
    fn the_owners_of_a_box_are_those_of_its_cells() {
        let dims = [45, 11, 7];
        let counts: Vec<u32> = (0..dims.iter().product::<usize>()).map(|c| (c % 5) as u32).collect();
        let mut seed = 12345u64;
        let mut next = |n: usize| {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 33) as usize % n
        };
        for k in 0..600 {
            let p = Partition::balanced(&counts, dims, 5, if k % 2 == 0 { Curve::Hilbert } else { Curve::Linear });
            let lo: [usize; 3] = std::array::from_fn(|a| next(dims[a]));
            let hi: [usize; 3] = std::array::from_fn(|a| lo[a] + next(dims[a] - lo[a]));
            let mut marks = vec![false; 5];
            p.mark_owners(lo, hi, &mut marks);
            let mut expected = vec![false; 5];
            for z in lo[2]..=hi[2] {
                for y in lo[1]..=hi[1] {
                    for x in lo[0]..=hi[0] {
                        expected[p.owner(x + dims[0] * (y + dims[1] * z))] = true;
                    }
                }
            }
            assert_eq!(marks, expected, "box {lo:?} ..= {hi:?}");
        }
    }

    /// A rank's cells are a compact region, not a slab: on a 3D grid 64 × 32 × 32 search radii
    /// split 8 ways, each range is a box (two face-neighbouring octants of octants, 32 × 16 × 16
    /// radii or a turn of it), where linear order would cut slabs 64 × 32 × 4.
    #[test]
    fn ranges_are_compact() {
        let dims = [64 * X_SPLIT, 32, 32];
        let counts = vec![1u32; dims.iter().product()];
        let p = Partition::balanced(&counts, dims, 8, Curve::Hilbert);
        for r in 0..8 {
            let (mut lo, mut hi) = ([usize::MAX; 3], [0usize; 3]);
            for cell in (0..counts.len()).filter(|&c| p.owner(c) == r) {
                let c = [cell % dims[0], (cell / dims[0]) % dims[1], cell / (dims[0] * dims[1])];
                for a in 0..3 {
                    lo[a] = lo[a].min(c[a]);
                    hi[a] = hi[a].max(c[a]);
                }
            }
            let cells: [usize; 3] = std::array::from_fn(|a| hi[a] + 1 - lo[a]);
            assert_eq!(cells.iter().product::<usize>(), p.cell_count(r), "rank {r}: a box");
            assert_eq!(p.cell_count(r), counts.len() / 8, "rank {r}: an equal share");
            let mut radii = [cells[0] / X_SPLIT, cells[1], cells[2]];
            radii.sort_unstable();
            assert_eq!(radii, [16, 16, 32], "rank {r}: {cells:?} cells");
        }
    }

    #[test]
    fn more_ranks_than_particles_leave_some_empty() {
        let dims = [16, 2, 1];
        let mut counts = vec![0u32; 32];
        counts[3] = 7;
        counts[20] = 1;
        let p = Partition::balanced(&counts, dims, 4, Curve::Hilbert);
        let shares = shares(&p, &counts);
        assert_eq!(shares.iter().sum::<u32>(), 8);
        assert!(shares.contains(&0));
        assert_eq!((0..4).map(|r| p.cell_count(r)).sum::<usize>(), 32);
    }
}
