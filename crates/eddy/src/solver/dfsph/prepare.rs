//! The first part of a DFSPH step: the pairs i < j within h with their gradients g_ij, the
//! walls' sums, and the factors α_i, from the lists or straight from the grid.

use rayon::prelude::*;

use super::pairs::{deposit, scatter, Moments, Pair};
use super::{Dfsph, WALL};
use crate::boundary::BoundaryParticles;
use crate::context::StepContext;
use crate::fluid::Fluid;
use crate::kernel::{with_kernel_pair, KernelPair};
use crate::neighbors::{difference, Grid, Neighborhoods, Periodicity, BLOCK};
use crate::vector::Vector;

/// ∇W(d) for the separation d = x_i − x_j (zero at d = 0).
#[inline(always)]
pub(super) fn gradient<V: Vector, K: KernelPair>(kernel: &K, d: V, tiny: f32) -> V {
    let r = d.length();
    d * kernel.gradient_factor(r, 1.0 / r.max(tiny))
}

/// What the pair scan reads.
struct Scan<'a, V: Vector, K: KernelPair> {
    kernel: &'a K,
    x: &'a [V],
    m: f32,
    boundary: &'a BoundaryParticles<V>,
    lists: &'a Neighborhoods,
    /// The fluid's grid, when the pairs come from it (no fluid lists).
    grid: Option<&'a Grid<V>>,
    /// The grid scans only the slots ahead of a particle (each pair found once).
    ahead: bool,
    images: &'a Periodicity<V>,
    /// Gravity along the axes that are not periodic.
    gravity: V,
    h2: f32,
    tiny: f32,
}

/// One block's part of the scan's results.
struct BlockOut<'a, V: Vector> {
    pairs: &'a mut Vec<Pair>,
    weights: &'a mut Vec<f32>,
    spans: &'a mut [[u32; 2]],
    moments: &'a mut [Moments<V>],
    wall: &'a mut [V],
    head: &'a mut [V],
    flux: &'a mut [f32],
    density: &'a mut [f32],
}

impl<V: Vector> Dfsph<V> {
    /// The pair gradients, Σ_b g_ib, Σ_b v_b·g_ib, α_i and the sparse and full flags of this
    /// step, from the boundary lists and either the fluid lists or, with `from_grid`, straight
    /// from the fluid's grid (sorted and bound this step): then the pairs within h are found,
    /// used and kept in one pass, and the same pass sets `fluid.density` to the fluid's kernel
    /// sums Σ_j W_ij (no fluid lists are built: the solvers need only their pairs). Before
    /// [`Dfsph::divergence`].
    pub(crate) fn prepare(&mut self, ctx: &StepContext<'_, V>, fluid: &mut Fluid<V>, from_grid: bool) {
        let p = ctx.params;
        with_kernel_pair!(p.kernel, p.support_radius, p.dimension, |k| {
            if ctx.images.any() {
                self.prepare_with::<_, true>(&k, ctx, fluid, from_grid);
            } else {
                self.prepare_with::<_, false>(&k, ctx, fluid, from_grid);
            }
        });
    }

    fn prepare_with<K: KernelPair, const PERIODIC: bool>(
        &mut self,
        kernel: &K,
        ctx: &StepContext<'_, V>,
        fluid: &mut Fluid<V>,
        from_grid: bool,
    ) {
        let n = fluid.len();
        let h = ctx.params.support_radius;
        let images = ctx.images;
        fluid.density.resize(n, 0.0);
        let grid = from_grid.then_some(ctx.grid);
        let scan = Scan {
            kernel,
            x: &fluid.position,
            m: fluid.mass,
            boundary: ctx.boundary,
            lists: ctx.lists,
            grid,
            // The grid's scan ahead finds each pair once, from i < j: half the candidates of a
            // full scan; the j-side kernel sums then go with the pairs' other j-side terms.
            ahead: grid.is_some_and(|g| g.scans_ahead()),
            images,
            // A periodic axis has no hydrostatic pressure gradient (the pressure is periodic: a
            // body force along it, as in a driven channel, is held by the walls' friction).
            gravity: images.along_open_axes(ctx.gravity),
            h2: h * h,
            tiny: 1e-9 * h,
        };
        let blocks = n.div_ceil(BLOCK);
        self.pairs.resize_with(blocks, Vec::new);
        self.pairs.truncate(blocks);
        self.weights.resize_with(blocks, Vec::new);
        self.weights.truncate(blocks);
        self.block_reach.resize(blocks, (0, 0));
        self.spans.resize(n, [0, 0]);
        self.moments.resize(n, Moments::default());
        self.wall.resize(n, V::ZERO);
        self.wall_push.resize(n, V::ZERO);
        self.wall_flux.resize(n, 0.0);
        // The pairs i < j with their i-side sums, and the walls' terms.
        self.pairs
            .par_iter_mut()
            .zip(self.block_reach.par_iter_mut())
            .zip(self.spans.par_chunks_mut(BLOCK))
            .zip(self.moments.par_chunks_mut(BLOCK))
            .zip(self.wall.par_chunks_mut(BLOCK))
            .zip(self.wall_push.par_chunks_mut(BLOCK))
            .zip(self.wall_flux.par_chunks_mut(BLOCK))
            .zip(fluid.density.par_chunks_mut(BLOCK))
            .zip(self.weights.par_iter_mut())
            .enumerate()
            .for_each(|(block, ((((((((pairs, reach), spans), moments), wall), head), flux), density), weights))| {
                let out = BlockOut { pairs, weights, spans, moments, wall, head, flux, density };
                *reach = scan.block::<PERIODIC>(block, out);
            });
        self.layout.plan(n, &self.block_reach);
        self.add_j_sides(scan.ahead);
        if scan.ahead {
            fluid.density.par_iter_mut().zip(&self.moments).for_each(|(rho, sums)| *rho = sums.density);
        }
        self.factors(ctx.params.dimension);
    }

    /// The j-side sums of the pairs: g_ji = −g_ij, W_ji = W_ij (the kernel sums only when the
    /// pairs came from the grid's scan ahead).
    fn add_j_sides(&mut self, ahead: bool) {
        let (pairs, spans, weights) = (&self.pairs, &self.spans, &self.weights);
        scatter(&mut self.moments, &mut self.spill_moments, &self.layout, |lo, out, spill| {
            for i in lo..lo + out.len() {
                let [start, end] = spans[i];
                let (start, end) = (start as usize, end as usize);
                let pairs = &pairs[i / BLOCK][start..end];
                let term = |p: &Pair, density: f32| Moments { density, ..Moments::of(-p.gradient::<V>()) };
                if ahead {
                    for (p, &w) in pairs.iter().zip(&weights[i / BLOCK][start..end]) {
                        deposit(out, spill, lo, p.j(), term(p, w));
                    }
                } else {
                    for p in pairs {
                        deposit(out, spill, lo, p.j(), term(p, 0.0));
                    }
                }
            }
        });
    }

    /// α_i, the sparse and full flags, and the walls' hydrostatic push from the walls' sums
    /// (over ρ0, not ρ_i: a splash particle's kernel sum is short of ρ0, and 1/ρ_i would push it
    /// off the wall faster than gravity pulls; none for sparse particles, which are not part of
    /// a column).
    fn factors(&mut self, dimension: usize) {
        let n = self.moments.len();
        let needed = if dimension == 2 { 7 } else { 20 };
        let full_count = self.full_count;
        let scale = if self.options.wall_hydrostatic { -1.0 / self.rest_density } else { 0.0 };
        let hydrostatic = self.options.wall_hydrostatic;
        self.alpha.resize(n, 0.0);
        self.sparse.resize(n, false);
        self.full.resize(n, false);
        let wall = &self.wall;
        self.alpha
            .par_iter_mut()
            .zip(self.sparse.par_iter_mut())
            .zip(self.full.par_iter_mut())
            .zip(self.wall_push.par_iter_mut())
            .zip(self.moments.par_iter())
            .zip(wall.par_iter())
            .with_min_len(1024)
            .for_each(|(((((alpha, sparse), full), push), sums), &wall)| {
                let total = sums.sum + wall * WALL;
                let denominator = total.dot(total) + sums.squares;
                *alpha = if denominator > 1e-30 { 1.0 / denominator } else { 0.0 };
                *sparse = (sums.count as usize) < needed;
                *full = sums.count as f32 >= full_count;
                // The push was stored as Σ_b g_ib (g·(x_b − x_i)) (its head).
                *push = if hydrostatic && !*sparse { *push * scale } else { V::ZERO };
            });
    }
}

impl<V: Vector, K: KernelPair> Scan<'_, V, K> {
    /// The pairs of block `block` and its particles' sums into `out`; returns the block's reach
    /// (the largest j of its candidates, the largest j − i).
    fn block<const PERIODIC: bool>(&self, block: usize, out: BlockOut<'_, V>) -> (usize, usize) {
        let BlockOut { pairs, weights, spans, moments, wall, head, flux, density } = out;
        // With lists, the list block bounds the pairs (about half of it lies within h ahead of
        // i), and it changes only at rebuilds: with room for all of it and half again, as the
        // lists keep (the untouched part is never paged in), steps between rebuilds do not
        // allocate. From the grid, room for the last step's pairs and half again.
        let candidates = if self.grid.is_some() { pairs.len() } else { self.lists.fluid.block(block).len() };
        pairs.clear();
        if pairs.capacity() < candidates {
            pairs.reserve(candidates + candidates / 2);
        }
        weights.clear();
        if self.ahead && weights.capacity() < candidates {
            weights.reserve(candidates + candidates / 2);
        }
        let mut reach = (0usize, 0usize);
        for k in 0..wall.len() {
            let i = block * BLOCK + k;
            // Itself is one of its neighbours within h.
            let mut sums = Moments { sum: V::ZERO, squares: 0.0, count: 1, density: 0.0 };
            let start = pairs.len() as u32;
            self.fluid_pairs::<PERIODIC>(i, &mut sums, pairs, weights, &mut density[k], &mut reach);
            spans[k] = [start, pairs.len() as u32];
            (wall[k], flux[k], head[k]) = self.walls::<PERIODIC>(i, &mut sums);
            moments[k] = sums;
        }
        reach
    }

    /// Particle i's pairs with j > i within h, with their sums; `density` gets the kernel sum
    /// of a full grid scan, `reach` the candidates' reach.
    fn fluid_pairs<const PERIODIC: bool>(
        &self,
        i: usize,
        sums: &mut Moments<V>,
        pairs: &mut Vec<Pair>,
        weights: &mut Vec<f32>,
        density: &mut f32,
        reach: &mut (usize, usize),
    ) {
        let (kernel, x, m, h2, tiny) = (self.kernel, self.x, self.m, self.h2, self.tiny);
        let xi = x[i];
        let (last, lag) = reach;
        let mut pair = |j: usize| {
            // The reach of the candidates (with lists, the list's, not the pairs' within h:
            // the chunks and their buffers then change only at rebuilds).
            *last = (*last).max(j);
            *lag = (*lag).max(j - i);
            let d = difference::<V, PERIODIC>(self.images, xi, x[j]);
            if d.length_squared() >= h2 {
                return;
            }
            let g = gradient(kernel, d, tiny) * m;
            *sums += Moments::of(g);
            pairs.push(Pair::new(j, g));
        };
        match self.grid {
            Some(grid) if self.ahead => {
                // One root per pair, for W and ∇W both.
                let mut total = kernel.value(0.0);
                grid.for_each_hit_ahead(i, xi, h2, |j, r2| {
                    let r = r2.sqrt();
                    let w = kernel.value(r);
                    total += w;
                    *last = (*last).max(j);
                    *lag = (*lag).max(j - i);
                    let d = xi - x[j];
                    let g = d * (kernel.gradient_factor(r, 1.0 / r.max(tiny)) * m);
                    *sums += Moments::of(g);
                    pairs.push(Pair::new(j, g));
                    weights.push(w);
                });
                sums.density = total;
            }
            Some(grid) => {
                // Every hit within h for the density (itself included), the ones ahead of i for
                // the pairs.
                let mut total = 0.0f32;
                grid.for_each_hit(xi, h2, |j, r2| {
                    total += kernel.density(r2);
                    if j > i {
                        pair(j);
                    }
                });
                *density = total;
            }
            None => {
                for &j in self.lists.fluid.of(i) {
                    if j as usize > i {
                        pair(j as usize);
                    }
                }
            }
        }
    }

    /// Particle i's wall sums: Σ_b g_ib, Σ_b v_b·g_ib and Σ_b g_ib (g·(x_b − x_i)); the walls
    /// within h are counted into `sums`.
    fn walls<const PERIODIC: bool>(&self, i: usize, sums: &mut Moments<V>) -> (V, f32, V) {
        let b = self.boundary;
        let (bx, psi, bv) = (&b.position, &b.psi, &b.velocity);
        let xi = self.x[i];
        let mut wall_sum = V::ZERO;
        let mut wall_flux = 0.0f32;
        let mut head = V::ZERO;
        for &b in self.lists.boundary.of(i) {
            let b = b as usize;
            let d = difference::<V, PERIODIC>(self.images, xi, bx[b]);
            sums.count += u32::from(d.length_squared() < self.h2);
            let g = gradient(self.kernel, d, self.tiny) * psi[b];
            wall_sum += g;
            wall_flux += bv[b].dot(g);
            // g·(x_b − x_i), d = x_i − x_b.
            head -= g * self.gravity.dot(d);
        }
        (wall_sum, wall_flux, head)
    }
}
