//! Particle shifting (Lind et al. 2012 with the anti-clumping term of Monaghan 2000 as in Sun
//! et al. 2017, Skillen et al. 2013's diffusion coefficient): a small move from crowded to
//! sparse places each step, which keeps the particles evenly spread in flows that tear the
//! lattice apart (vortices), where the tensile instability would otherwise clump them.
//!
//! g_i = Σ_j V_j (1 + R (W_ij/W(dx))⁴) ∇W_ij over fluid and boundary neighbours, V = m/ρ
//! (ψ/ρ0 for boundary particles), R = 0.2; the move is −D g_i with D = A (h/2) |v|max Δt,
//! at most dx/10.

use rayon::prelude::*;

use crate::context::StepContext;
use crate::fluid::Fluid;
use crate::kernel::{with_kernel_pair, KernelPair};
use crate::neighbors::difference;
use crate::vector::Vector;

/// Particles whose density is below this fraction of ρ0 are near a free surface and are not
/// shifted: the summation density is short of ρ0 where the kernel is cut off by a free surface,
/// and there g points into the fluid (shifting would push the surface out).
pub const SHIFT_SURFACE: f32 = 0.95;

/// The shifting gradient g_i of every fluid particle into `out` (zero below [`SHIFT_SURFACE`]·ρ0).
pub(crate) fn gradient<V: Vector>(ctx: &StepContext<'_, V>, fluid: &Fluid<V>, out: &mut Vec<V>) {
    let p = ctx.params;
    with_kernel_pair!(p.kernel, p.support_radius, p.dimension, |k| {
        if ctx.images.any() {
            gradient_with::<V, _, true>(&k, ctx, fluid, out)
        } else {
            gradient_with::<V, _, false>(&k, ctx, fluid, out)
        }
    })
}

fn gradient_with<V: Vector, K: KernelPair, const PERIODIC: bool>(
    kernel: &K,
    ctx: &StepContext<'_, V>,
    fluid: &Fluid<V>,
    out: &mut Vec<V>,
) {
    out.resize(fluid.len(), V::ZERO);
    let (x, rho, m) = (&fluid.position, &fluid.density, fluid.mass);
    let (bx, psi) = (&ctx.boundary.position, &ctx.boundary.psi);
    let (images, lists) = (ctx.images, ctx.lists);
    let rest = ctx.params.rest_density;
    let inv_w_dx = 1.0 / kernel.value(ctx.params.spacing);
    let tiny = 1e-9 * ctx.params.support_radius;
    let term = |d: V, volume: f32| {
        let r = d.length();
        let q = kernel.value(r) * inv_w_dx;
        let q2 = q * q;
        d * (volume * (1.0 + 0.2 * q2 * q2) * kernel.gradient_factor(r, 1.0 / r.max(tiny)))
    };
    out.par_iter_mut().enumerate().with_min_len(256).for_each(|(i, g)| {
        let xi = x[i];
        if rho[i] < SHIFT_SURFACE * rest {
            *g = V::ZERO;
            return;
        }
        let mut sum = V::ZERO;
        for &j in lists.fluid.of(i) {
            let j = j as usize;
            sum += term(difference::<V, PERIODIC>(images, xi, x[j]), m / rho[j]);
        }
        for &b in lists.boundary.of(i) {
            let b = b as usize;
            sum += term(difference::<V, PERIODIC>(images, xi, bx[b]), psi[b] / rest);
        }
        *g = sum;
    });
}

/// The move of one step: −D g with D = A (h/2) |v|max Δt, at most a tenth of a spacing.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Shift {
    diffusion: f32,
    cap: f32,
}

impl Shift {
    /// The move for coefficient `a`, support radius `h`, largest speed `max_speed`, step `dt`
    /// and spacing `dx`.
    pub(crate) fn new(a: f32, h: f32, max_speed: f32, dt: f32, dx: f32) -> Self {
        Self { diffusion: a * 0.5 * h * max_speed * dt, cap: 0.1 * dx }
    }

    /// The displacement for gradient `g`.
    #[inline(always)]
    pub(crate) fn of<V: Vector>(&self, g: V) -> V {
        let mut shift = g * -self.diffusion;
        let length = shift.length();
        if length > self.cap {
            shift = shift * (self.cap / length);
        }
        shift
    }
}
