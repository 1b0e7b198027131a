//! DFSPH's pair machinery: the pairs i < j with their gradients, kept once per step, and the
//! passes that add each pair's term to both particles in fixed chunks, so that the sums do not
//! depend on the number of threads.

use rayon::prelude::*;

use crate::neighbors::BLOCK;
use crate::vector::Vector;

/// A fluid pair i < j of the solvers: g_ij in the first `DIM` lanes (the rest zero) and the
/// neighbour j in the last, as the bits of a float ([`TAG`]): 16 aligned bytes, so that a pass
/// loads g_ij in one instruction. Each pair is kept once, at its smaller index: g_ji = −g_ij,
/// so a pass over the pairs adds a pair's term to both particles (see [`scatter`]).
#[derive(Debug, Clone, Copy)]
pub(super) struct Pair {
    pub(super) words: glam::Vec4,
}

/// The bit set in a pair's last word, above j (< 2³⁰): it makes the word a normal float,
/// never a subnormal one. The passes multiply the whole record, last lane included, where the
/// dot product does not need it (the compiler drops a mask there), and products of subnormal
/// floats are slow (BENCHMARKS.md, the pair record).
pub(super) const TAG: u32 = 1 << 30;

const _: () = assert!(crate::params::MAX_PARTICLES < TAG as u64, "a pair's j must fit below TAG");

impl Pair {
    /// The pair with neighbour `j` and g_ij = `g`.
    #[inline(always)]
    pub(super) fn new<V: Vector>(j: usize, g: V) -> Self {
        let mut words = [0.0f32; 4];
        for (a, w) in words.iter_mut().enumerate().take(V::DIM) {
            *w = g.get(a);
        }
        debug_assert!(j < TAG as usize);
        words[3] = f32::from_bits(j as u32 | TAG);
        Self { words: glam::Vec4::from_array(words) }
    }

    /// The neighbour j.
    #[inline(always)]
    pub(super) fn j(&self) -> usize {
        (self.words.w.to_bits() & !TAG) as usize
    }

    /// g_ij.
    #[inline(always)]
    pub(super) fn gradient<V: Vector>(&self) -> V {
        V::from_padded(self.words)
    }
}

/// The sums over a particle's fluid pairs that α and the sparse test need: Σ_j g_ij,
/// Σ_j |g_ij|² and the neighbours within h (itself and the walls' included); and, when the
/// pairs come from the grid's scan ahead, the kernel sum Σ_j W_ij (itself included).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Moments<V: Vector> {
    pub(super) sum: V,
    pub(super) squares: f32,
    pub(super) count: u32,
    pub(super) density: f32,
}

impl<V: Vector> Moments<V> {
    /// One pair's terms with the gradient `g` (its kernel sum added apart).
    #[inline(always)]
    pub(super) fn of(g: V) -> Self {
        Self { sum: g, squares: g.length_squared(), count: 1, density: 0.0 }
    }
}

impl<V: Vector> std::ops::AddAssign for Moments<V> {
    fn add_assign(&mut self, other: Self) {
        self.sum += other.sum;
        self.squares += other.squares;
        self.count += other.count;
        self.density += other.density;
    }
}

/// A pair's viscous terms: the viscosity's acceleration and the XSPH velocity correction.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Viscous<V: Vector> {
    pub(super) accel: V,
    pub(super) smooth: V,
}

impl<V: Vector> std::ops::AddAssign for Viscous<V> {
    fn add_assign(&mut self, other: Self) {
        self.accel += other.accel;
        self.smooth += other.smooth;
    }
}

/// The fewest particles in a chunk of the pair passes.
pub(super) const MIN_CHUNK: usize = 4 * BLOCK;

/// How the pair passes split the particles: chunks of `size` particles (a multiple of
/// [`BLOCK`], at least as long as the farthest forward reach of a pair, j − i, so that a
/// chunk's pairs land in it or in the next one) and per chunk the number of particles of the
/// next chunk its pairs reach.
#[derive(Debug, Clone, Default)]
pub(super) struct Layout {
    pub(super) size: usize,
    pub(super) reach: Vec<usize>,
    /// One past the largest j of the pairs (0 without pairs): the passes' gathers u_j are
    /// unchecked once a pass has checked that its field is this long ([`gather`]).
    pub(super) bound: usize,
}

impl Layout {
    /// The chunks for `n` particles whose blocks' pairs reach at most `block_reach[b]` =
    /// (the largest j, the largest j − i): at least as long as the farthest reach, so that a
    /// chunk's pairs land in it or the next.
    pub(super) fn plan(&mut self, n: usize, block_reach: &[(usize, usize)]) {
        let lag = block_reach.iter().map(|r| r.1).max().unwrap_or(0);
        self.bound = block_reach.iter().map(|r| r.0 + 1).max().unwrap_or(0);
        self.size = (lag + 1).max(MIN_CHUNK).div_ceil(BLOCK) * BLOCK;
        let size = self.size;
        self.reach.clear();
        self.reach.extend((0..n.div_ceil(size)).map(|c| {
            let end = ((c + 1) * size).min(n);
            let last = block_reach[c * size / BLOCK..end.div_ceil(BLOCK)].iter().map(|r| r.0).max().unwrap_or(0);
            (last + 1).saturating_sub(end)
        }));
    }
}

/// One pass over the pairs: `body(lo, out, spill)` runs for each chunk of `layout.size`
/// particles in parallel, with `out` the chunk's part of `out` (particles `lo..`) and `spill`
/// (zeroed) the part of the next chunk its pairs reach; it adds each pair's term to both
/// particles ([`deposit`]). Each spill is then added to the chunk after it. The chunks are
/// fixed by the pairs, not by the threads, and each is summed in order by one thread, so the
/// sums do not depend on the number of threads.
pub(super) fn scatter<T, F>(out: &mut [T], spills: &mut Vec<Vec<T>>, layout: &Layout, body: F)
where
    T: Copy + Default + Send + Sync + std::ops::AddAssign,
    F: Fn(usize, &mut [T], &mut [T]) + Sync,
{
    spread(out, spills, layout, body);
    add_spills(out, spills, layout);
}

/// The second half of [`scatter`]: each chunk's spill added to the chunk after it.
pub(super) fn add_spills<T: Copy + Send + Sync + std::ops::AddAssign>(
    out: &mut [T],
    spills: &[Vec<T>],
    layout: &Layout,
) {
    // (Not `skip(1)`: rayon's skip spawns heap jobs, and the step loop does not allocate.)
    out.par_chunks_mut(layout.size).enumerate().for_each(|(c, out)| add_spill(out, spills, c));
}

/// The first half of [`scatter`]: the chunks' pair terms, with the spills left in `spills`
/// for [`add_spills`].
pub(super) fn spread<T, F>(out: &mut [T], spills: &mut Vec<Vec<T>>, layout: &Layout, body: F)
where
    T: Copy + Default + Send + Sync + std::ops::AddAssign,
    F: Fn(usize, &mut [T], &mut [T]) + Sync,
{
    let size = layout.size;
    spills.resize_with(out.len().div_ceil(size), Vec::new);
    out.par_chunks_mut(size).zip(spills.par_iter_mut()).zip(layout.reach.par_iter()).enumerate().for_each(
        |(c, ((out, spill), &reach))| {
            spill.clear();
            if spill.capacity() < reach {
                // Room for the most a chunk can reach: grown once, not at every rebuild.
                spill.reserve_exact(size);
            }
            spill.resize(reach, T::default());
            body(c * size, out, spill);
        },
    );
}

/// [`add_spills`] for chunk `c` (its part `out`): the previous chunk's spill.
#[inline(always)]
pub(super) fn add_spill<T: Copy + std::ops::AddAssign>(out: &mut [T], spills: &[Vec<T>], c: usize) {
    if c > 0 {
        for (o, &s) in out.iter_mut().zip(&spills[c - 1]) {
            *o += s;
        }
    }
}

/// `out_i` = `own(i)` + Σ_j (u_i − u_j)·g_ij over the pairs: the density rate of a velocity
/// (or acceleration) field u. The pair term is the same for both particles,
/// (u_j − u_i)·g_ji = (u_i − u_j)·g_ij. The first half of a [`scatter`]: the caller adds the
/// spills ([`add_spills`], or [`add_spill`] per chunk with whatever else it does per particle
/// in the same pass).
pub(super) fn pair_divergence<V: Vector>(
    pairs: &[Vec<Pair>],
    spans: &[[u32; 2]],
    layout: &Layout,
    u: &[V],
    own: impl Fn(usize) -> f32 + Sync,
    out: &mut [f32],
    spills: &mut Vec<Vec<f32>>,
) {
    let bound = layout.bound;
    assert!(u.len() >= bound, "the field has a value for every pair's particle");
    spread(out, spills, layout, |lo, out, spill| {
        for (k, o) in out.iter_mut().enumerate() {
            *o = own(lo + k);
        }
        for k in 0..out.len() {
            let i = lo + k;
            let ui = u[i];
            let mut sum = 0.0;
            let [start, end] = spans[i];
            for p in &pairs[i / BLOCK][start as usize..end as usize] {
                let j = p.j();
                let term = (ui - gather(u, bound, j)).dot(p.gradient());
                sum += term;
                deposit(out, spill, lo, j, term);
            }
            out[k] += sum;
        }
    });
}

/// Adds `value` to particle `j` (≥ `lo`) of a chunk's pass: into `out` or, past the chunk's
/// end, into its `spill`.
#[inline(always)]
pub(super) fn deposit<T: std::ops::AddAssign>(out: &mut [T], spill: &mut [T], lo: usize, j: usize, value: T) {
    let k = j - lo;
    if k < out.len() {
        out[k] += value;
    } else {
        spill[k - out.len()] += value;
    }
}

/// `field[j]` of a pair's neighbour j without the bounds check, in the solvers' pair passes
/// (BENCHMARKS.md, unchecked gathers). `bound` is the layout's [`Layout::bound`], which is more
/// than every pair's j: the pass checks once that `field` is that long.
#[inline(always)]
pub(super) fn gather<T: Copy>(field: &[T], bound: usize, j: usize) -> T {
    debug_assert!(j < bound && bound <= field.len());
    // SAFETY: j < bound (the pairs' largest j, from the same prepare as the pairs) and
    // bound <= field.len(), asserted by the pass before its loop.
    unsafe { *field.get_unchecked(j) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3A;

    /// Pairs i < j reaching up to `lag` ahead, in blocks, with their spans.
    /// Pairs in blocks, their spans and each block's reach.
    type Synthetic = (Vec<Vec<Pair>>, Vec<[u32; 2]>, Vec<(usize, usize)>);

    fn synthetic_pairs(n: usize, lag: usize) -> Synthetic {
        let mut blocks = vec![Vec::new(); n.div_ceil(BLOCK)];
        let mut spans = vec![[0, 0]; n];
        let mut reach = vec![(0, 0); blocks.len()];
        for i in 0..n {
            let block = &mut blocks[i / BLOCK];
            let start = block.len() as u32;
            for m in 1..=6 {
                let j = i + 1 + (i * 7 + m * 131) % lag;
                if j < n {
                    let g = [(i as f32 * 0.37).sin(), (j as f32 * 0.11).cos(), 0.5];
                    block.push(Pair::new(j, Vec3A::from_array(g)));
                    let r = &mut reach[i / BLOCK];
                    *r = (r.0.max(j), r.1.max(j - i));
                }
            }
            spans[i] = [start, block.len() as u32];
        }
        (blocks, spans, reach)
    }

    /// A pair keeps j and g_ij exactly, and its last word is a normal float for every j the
    /// scenes allow (no subnormal products in the passes).
    #[test]
    fn a_pair_keeps_its_neighbour_and_gradient() {
        for j in [0usize, 1, 2, 1 << 23, crate::params::MAX_PARTICLES as usize - 1] {
            let g = Vec3A::new(-1.5e-3, 2.0, 7.25e12);
            let p = Pair::new(j, g);
            assert_eq!(p.j(), j);
            assert_eq!(p.gradient::<Vec3A>(), g);
            assert!(p.words.w.is_normal(), "{j}: {:e}", p.words.w);
            let g2 = glam::Vec2::new(3.0, -4.0);
            let p = Pair::new(j, g2);
            assert_eq!((p.j(), p.gradient::<glam::Vec2>()), (j, g2));
            assert_eq!(p.words.z, 0.0);
        }
    }

    /// The pair passes' scatter adds each pair's term to both particles, also across the
    /// chunks' ends, and its sums are the same with any number of threads.
    #[test]
    fn scatter_adds_each_pair_to_both_particles_whatever_the_threads() {
        let n = 3 * MIN_CHUNK + 37;
        let (pairs, spans, reach) = synthetic_pairs(n, 3 * BLOCK + 5);
        let mut layout = Layout::default();
        layout.plan(n, &reach);
        assert!(layout.size >= 3 * BLOCK + 5 && n.div_ceil(layout.size) >= 2, "{}", layout.size);
        assert!(layout.reach.iter().any(|&r| r > 0), "some pairs cross a chunk's end");
        let term = |i: usize, p: &Pair| p.words.x * (i % 17) as f32 + p.words.y * (p.j() % 13) as f32;
        let mut expected = vec![0.0f64; n];
        for i in 0..n {
            for p in &pairs[i / BLOCK][spans[i][0] as usize..spans[i][1] as usize] {
                expected[i] += term(i, p) as f64;
                expected[p.j()] += term(i, p) as f64;
            }
        }
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let mut out = vec![0.0f32; n];
                let mut spills = Vec::new();
                scatter(&mut out, &mut spills, &layout, |lo, out, spill| {
                    for k in 0..out.len() {
                        let i = lo + k;
                        for p in &pairs[i / BLOCK][spans[i][0] as usize..spans[i][1] as usize] {
                            out[k] += term(i, p);
                            deposit(out, spill, lo, p.j(), term(i, p));
                        }
                    }
                });
                out
            })
        };
        let one = run(1);
        for (i, (&got, &want)) in one.iter().zip(&expected).enumerate() {
            assert!((got as f64 - want).abs() <= 1e-4 * (1.0 + want.abs()), "particle {i}: {got} against {want}");
        }
        assert_eq!(one, run(2));
        assert_eq!(one, run(3));
    }
}
