//! The density phase, shared by every solver: ρ_i = m Σ_j W(x_i − x_j) + Σ_b ψ_b W(x_i − x_b)
//! over the fluid and boundary neighbours (Akinci et al. 2012's boundary particles, ψ_b the
//! mass a boundary particle stands for). At a rebuild the neighbour lists are built in the same
//! candidate scan, with the kernel folded into the hits; between rebuilds the kernel sums run
//! over the stored lists (they hold every pair closer than the search radius they were built
//! with, and the kernel vanishes beyond the support).

use rayon::prelude::*;

use crate::boundary::BoundaryParticles;
use crate::fluid::Fluid;
use crate::kernel::{with_kernel_pair, KernelPair};
use crate::neighbors::{distance_squared, NeighborList, NeighborSearch, Neighborhoods, Periodicity};
use crate::params::Parameters;
use crate::vector::Vector;

/// Where the density pass finds its neighbours and what it keeps.
#[derive(Debug, Clone, Copy)]
pub(crate) struct DensityPass<'a, V: Vector> {
    /// The kernels and the support radius.
    pub params: &'a Parameters,
    /// The boundary particles.
    pub boundary: &'a BoundaryParticles<V>,
    /// The periodic axes.
    pub images: &'a Periodicity<V>,
    /// Rebuild the lists from these grids (`None`: sum over the stored lists).
    pub search: Option<NeighborSearch<'a, V>>,
    /// Keep the fluid's lists and sums; without, a rebuild builds only the boundary's lists
    /// and sums, and the fluid's sums are the caller's (DFSPH's pairs from the grid).
    pub fluid_pairs: bool,
}

impl<V: Vector> DensityPass<'_, V> {
    /// The kernel sums Σ_j W_ij into `fluid.density` and Σ_b ψ_b W_ib into
    /// `lists.boundary_density`, before [`finish`] turns them into densities.
    pub(crate) fn kernel_sums(&self, fluid: &mut Fluid<V>, lists: &mut Neighborhoods) {
        let p = self.params;
        with_kernel_pair!(p.kernel, p.support_radius, p.dimension, |k| self.sums_with(&k, fluid, lists))
    }

    fn sums_with<K: KernelPair>(&self, kernel: &K, fluid: &mut Fluid<V>, lists: &mut Neighborhoods) {
        let n = fluid.len();
        lists.boundary_density.resize(n, 0.0);
        let psi = &self.boundary.psi;
        if let Some(search) = self.search {
            // The kernel is evaluated for the hits of the candidate scan only (the 3^D cells
            // hold several times more candidates than neighbours).
            let r = search.radius;
            if self.fluid_pairs {
                lists.fluid.build(search.fluid, &fluid.position, r, &mut fluid.density, |_, r2| kernel.density(r2));
            } else {
                lists.fluid = NeighborList::new();
            }
            lists.boundary.build(search.boundary, &fluid.position, r, &mut lists.boundary_density, |b, r2| {
                psi[b] * kernel.density(r2)
            });
        } else if self.images.any() {
            // Nearest images across periodic faces, compiled in only when an axis is periodic.
            list_sums::<V, K, true>(kernel, fluid, self.boundary, lists, self.images);
        } else {
            list_sums::<V, K, false>(kernel, fluid, self.boundary, lists, self.images);
        }
    }
}

/// Σ_j W_ij and Σ_b ψ_b W_ib over the stored neighbour lists (into `fluid.density` and the
/// scratch boundary density).
fn list_sums<V: Vector, K: KernelPair, const PERIODIC: bool>(
    kernel: &K,
    fluid: &mut Fluid<V>,
    boundary: &BoundaryParticles<V>,
    lists: &mut Neighborhoods,
    images: &Periodicity<V>,
) {
    let (x, bx, psi) = (&fluid.position, &boundary.position, &boundary.psi);
    let (fluid_lists, boundary_lists) = (&lists.fluid, &lists.boundary);
    let distance_squared = |a: V, b: V| if PERIODIC { images.distance_squared(a, b) } else { distance_squared(a, b) };
    fluid.density.par_iter_mut().zip(lists.boundary_density.par_iter_mut()).enumerate().with_min_len(256).for_each(
        |(i, (rho, rho_b))| {
            let xi = x[i];
            *rho = fluid_lists.of(i).iter().map(|&j| kernel.density(distance_squared(xi, x[j as usize]))).sum();
            *rho_b = boundary_lists
                .of(i)
                .iter()
                .map(|&b| psi[b as usize] * kernel.density(distance_squared(xi, bx[b as usize])))
                .sum();
        },
    );
}

/// ρ = m Σ_j W_ij + Σ_b ψ_b W_ib from a particle's two kernel sums.
#[inline(always)]
pub(crate) fn combine(mass: f32, fluid_sum: f32, boundary_sum: f32) -> f32 {
    mass * fluid_sum + boundary_sum
}

/// The densities from the kernel sums of [`DensityPass::kernel_sums`] (into `fluid.density`).
pub(crate) fn finish<V: Vector>(fluid: &mut Fluid<V>, lists: &Neighborhoods) {
    let mass = fluid.mass;
    fluid
        .density
        .par_iter_mut()
        .zip(lists.boundary_density.par_iter())
        .with_min_len(1024)
        .for_each(|(rho, &rho_b)| *rho = combine(mass, *rho, rho_b));
}
