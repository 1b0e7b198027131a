//! DFSPH's non-pressure pass: the viscous and XSPH terms of [`crate::forces::viscosity`] over
//! the step's pairs, gravity, and the walls' hydrostatic push.

use rayon::prelude::*;

use super::pairs::{deposit, scatter, Viscous};
use super::Dfsph;
use crate::context::StepContext;
use crate::fluid::Fluid;
use crate::forces::viscosity::{ViscousTerms, WallPoint};
use crate::kernel::{with_kernel_pair, KernelPair};
use crate::neighbors::{difference, BLOCK};
use crate::vector::Vector;

impl<V: Vector> Dfsph<V> {
    /// The non-pressure accelerations (viscosity and gravity) and the XSPH velocity corrections
    /// over this step's pairs (after [`Dfsph::divergence`], at the same positions): each pair
    /// once, its terms added to both particles. Per pair, with V_j = m/ρ_j and r = |x_i − x_j|:
    /// the viscosity μ (V_j/ρ_i) L (v_j − v_i) on i and its opposite on j (L the model's weight,
    /// [`ViscousTerms`]), and XSPH's V_j W (v_j − v_i) on i, V_i W (v_i − v_j) on j; the walls'
    /// no-slip term (Morris only) and their hydrostatic push
    /// ([`super::DfsphOptions::wall_hydrostatic`]) per particle. The same sums as the weakly
    /// compressible pass over the two-sided lists (a fluid pair farther than h adds nothing),
    /// in another order. ρ is the density pass's kernel sum.
    pub(crate) fn viscous_forces(
        &mut self,
        ctx: &StepContext<'_, V>,
        fluid: &mut Fluid<V>,
        viscous: &ViscousTerms,
        xsph: &mut Vec<V>,
    ) {
        let morris = viscous.morris();
        let smooth = viscous.xsph != 0.0;
        macro_rules! dispatch {
            ($k:expr, $($p:literal, $m:literal, $s:literal;)*) => {
                match (ctx.images.any(), morris, smooth) {
                    $(($p, $m, $s) => self.viscous_with::<_, $p, $m, $s>($k, ctx, fluid, viscous, xsph),)*
                }
            };
        }
        let p = ctx.params;
        with_kernel_pair!(p.kernel, p.support_radius, p.dimension, |k| {
            dispatch!(&k,
                false, false, false; false, false, true; false, true, false; false, true, true;
                true, false, false; true, false, true; true, true, false; true, true, true;
            )
        });
    }

    fn viscous_with<K: KernelPair, const PERIODIC: bool, const MORRIS: bool, const SMOOTH: bool>(
        &mut self,
        kernel: &K,
        ctx: &StepContext<'_, V>,
        fluid: &mut Fluid<V>,
        viscous: &ViscousTerms,
        xsph: &mut Vec<V>,
    ) {
        let n = fluid.len();
        let (x, v, m) = (&fluid.position, &fluid.velocity, fluid.mass);
        let (images, boundary, lists, gravity) = (ctx.images, ctx.boundary, ctx.lists, ctx.gravity);
        // [ρ, m/ρ] of the density pass.
        let volumes = &self.volumes;
        let inv_m = 1.0 / m;
        let (pairs, spans) = (&self.pairs, &self.spans);
        self.viscous.resize(n, Viscous::default());
        scatter(&mut self.viscous, &mut self.spill_viscous, &self.layout, |lo, out, spill| {
            out.fill(Viscous::default());
            for k in 0..out.len() {
                let i = lo + k;
                let (xi, vi) = (x[i], v[i]);
                let [rho_i, volume_i] = volumes[i];
                let inv_rho_i = 1.0 / rho_i;
                let mut sum = Viscous::default();
                let [start, end] = spans[i];
                for p in &pairs[i / BLOCK][start as usize..end as usize] {
                    let j = p.j();
                    let d = difference::<V, PERIODIC>(images, xi, x[j]);
                    let r2 = d.length_squared();
                    let r = r2.sqrt();
                    let dv = v[j] - vi;
                    let [_, volume_j] = volumes[j];
                    // g_ij = m F (x_i − x_j), so F r² = g_ij·d/m.
                    let weight = if MORRIS {
                        viscous.morris_weight(p.gradient::<V>().dot(d) * inv_m, r2)
                    } else {
                        viscous.laplacian.laplacian(r)
                    };
                    // μ V_j L/ρ_i = μ m L/(ρ_i ρ_j): the same for both particles.
                    let accel = dv * viscous.coefficient(inv_rho_i, volume_j, weight);
                    let w = if SMOOTH { kernel.value(r) } else { 0.0 };
                    sum += Viscous { accel, smooth: dv * ViscousTerms::smoothing(volume_j, w) };
                    deposit(
                        out,
                        spill,
                        lo,
                        j,
                        Viscous { accel: -accel, smooth: dv * -ViscousTerms::smoothing(volume_i, w) },
                    );
                }
                out[k] += sum;
            }
        });
        xsph.resize(n, V::ZERO);
        let bx = &boundary.position;
        let tiny = 1e-9 * ctx.params.support_radius;
        let (sums, push, hydrostatic) = (&self.viscous, &self.wall_push, self.options.wall_hydrostatic);
        fluid.acceleration.par_iter_mut().zip(xsph.par_iter_mut()).enumerate().with_min_len(256).for_each(
            |(i, (acc, smooth))| {
                let mut wall = V::ZERO;
                if MORRIS {
                    let (xi, vi) = (x[i], v[i]);
                    let inv_rho = 1.0 / volumes[i][0];
                    for &b in lists.boundary.of(i) {
                        let b = b as usize;
                        let d = difference::<V, PERIODIC>(images, xi, bx[b]);
                        let r2 = d.length_squared();
                        let r = r2.sqrt();
                        let factor = kernel.gradient_factor(r, 1.0 / r.max(tiny));
                        wall += viscous.wall(d, r2, factor, WallPoint::of(boundary, b), vi, inv_rho);
                    }
                }
                *acc = sums[i].accel + wall + gravity;
                // The walls' hydrostatic push belongs with gravity, before the density solve.
                if hydrostatic {
                    *acc += push[i];
                }
                *smooth = sums[i].smooth;
            },
        );
    }
}
