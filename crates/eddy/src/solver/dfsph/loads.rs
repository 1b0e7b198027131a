//! The fluid's loads on the solids under DFSPH ([`crate::loads`]): over a step, fluid particle
//! i of mass m feels from boundary particle b, with g_ib = ψ_b ∇W(x_i − x_b) at the step's
//! positions,
//!
//! - the divergence solve's impulse −WALL π^v_i Δt_last g_ib (π^v Δt_last is kept as the
//!   solve's impulse),
//! - the density solve's −WALL π_i Δt g_ib,
//! - the walls' hydrostatic push (1/ρ0) g_ib (g·(x_i − x_b)) Δt (when on, and not for sparse
//!   particles) and Morris's no-slip term Δt f_ib, both with the velocities the non-pressure
//!   pass read,
//!
//! so the solid's load is F_b = −(m/Δt) Σ_i Δv_ib = m Σ_i [WALL (π_i + π^v_i Δt_last/Δt) g_ib
//! − push_ib − f_ib], the equal and opposite of the fluid's momentum change through its walls
//! (Akinci et al. 2012, §4). Summed in f64 over fixed chunks of the fluid, like the weakly
//! compressible solver's loads.

use super::prepare::gradient;
use super::{Dfsph, WALL};
use crate::context::StepContext;
use crate::fluid::Fluid;
use crate::forces::viscosity::{ViscousTerms, WallPoint};
use crate::kernel::{with_kernel_pair, KernelPair};
use crate::loads::{sum_over_fluid, LoadSum};
use crate::neighbors::difference;
use crate::vector::Vector;

impl<V: Vector> Dfsph<V> {
    /// Keeps the velocities the non-pressure pass reads, for [`Dfsph::loads`]'s no-slip term.
    pub(crate) fn keep_viscous_velocities(&mut self, velocity: &[V]) {
        self.viscous_velocity.clear();
        self.viscous_velocity.extend_from_slice(velocity);
    }

    /// The fluid's loads over the step of `dt` just solved (after [`Dfsph::density`], before the
    /// move) on each of `solids` solids, every owned particle's (`ghost` marks the others).
    pub(crate) fn loads(
        &self,
        ctx: &StepContext<'_, V>,
        fluid: &Fluid<V>,
        viscous: &ViscousTerms,
        ghost: &[bool],
        solids: usize,
        dt: f32,
    ) -> Vec<LoadSum> {
        let morris = viscous.morris() && self.viscous_velocity.len() == fluid.len();
        let p = ctx.params;
        with_kernel_pair!(p.kernel, p.support_radius, p.dimension, |k| {
            match (ctx.images.any(), morris) {
                (false, false) => self.loads_with::<_, false, false>(&k, ctx, fluid, viscous, ghost, solids, dt),
                (false, true) => self.loads_with::<_, false, true>(&k, ctx, fluid, viscous, ghost, solids, dt),
                (true, false) => self.loads_with::<_, true, false>(&k, ctx, fluid, viscous, ghost, solids, dt),
                (true, true) => self.loads_with::<_, true, true>(&k, ctx, fluid, viscous, ghost, solids, dt),
            }
        })
    }

    #[allow(clippy::too_many_arguments)]
    fn loads_with<K: KernelPair, const PERIODIC: bool, const MORRIS: bool>(
        &self,
        kernel: &K,
        ctx: &StepContext<'_, V>,
        fluid: &Fluid<V>,
        viscous: &ViscousTerms,
        ghost: &[bool],
        solids: usize,
        dt: f32,
    ) -> Vec<LoadSum> {
        let (images, boundary, lists) = (ctx.images, ctx.boundary, ctx.lists);
        let (x, m, n) = (&fluid.position, fluid.mass, fluid.len());
        let h = ctx.params.support_radius;
        let tiny = 1e-9 * h;
        // The push's gravity, along the axes that are not periodic (as the pass that made it).
        let gravity = images.along_open_axes(ctx.gravity);
        let push = if self.options.wall_hydrostatic { 1.0 / self.rest_density } else { 0.0 };
        let (pi, impulse, sparse, volumes) = (&self.pi, &self.impulse, &self.sparse, &self.volumes);
        let velocity = &self.viscous_velocity;
        sum_over_fluid(n, ghost, solids, |i, sums| {
            let pressure = WALL * (pi[i] + impulse.get(i).copied().unwrap_or(0.0) / dt);
            let push = if sparse[i] { 0.0 } else { push };
            let inv_rho = 1.0 / volumes[i][0];
            for &b in lists.boundary.of(i) {
                let b = b as usize;
                let d = difference::<V, PERIODIC>(images, x[i], boundary.position[b]);
                let g = gradient(kernel, d, tiny) * boundary.psi[b];
                let mut on_solid = g * (pressure - push * gravity.dot(d));
                if MORRIS {
                    let r2 = d.length_squared();
                    let r = r2.sqrt();
                    let factor = kernel.gradient_factor(r, 1.0 / r.max(tiny));
                    on_solid -= viscous.wall(d, r2, factor, WallPoint::of(boundary, b), velocity[i], inv_rho);
                }
                sums[boundary.solid[b] as usize].add(boundary.lever(b), on_solid * m);
            }
        })
    }
}
