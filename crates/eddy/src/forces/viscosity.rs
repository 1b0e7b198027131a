//! Viscosity and XSPH: the per-pair terms every solver's force pass uses, in one place.
//!
//! * Müller 2003 ([`ViscosityModel::Muller2003`]): f_i^v = μ Σ_j m (v_j − v_i)/ρ_j ∇²W_visc(r_ij),
//!   the Laplacian of Müller's viscosity kernel.
//! * Morris, Fox & Zhu 1997 ([`ViscosityModel::Morris1997`]):
//!   a_i^v = Σ_j m (μ_i + μ_j)/(ρ_i ρ_j) · (x_ij·∇W_ij)/(r² + 0.01h̃²) · v_ij, built on the kernel
//!   gradient (consistent enough for velocity profiles), with no-slip walls after Morris: a wall
//!   moving at v_w, a boundary particle at depth d_b behind it and a fluid particle at distance
//!   d_i in front see v_ib = β (v_i − v_w), β = min(1.5, 1 + d_b/d_i), as if the boundary
//!   particle moved at v_w − (d_b/d_i)(v_i − v_w) (the wall's velocity on its surface);
//!   ρ_b = ρ_i. h̃ = h/2 is the smoothing length of a kernel of support h.
//! * XSPH (Monaghan 1989): particles move with v_i + ε Σ_j (m/ρ_j)(v_j − v_i) W_ij.
//!
//! A pair's viscous acceleration on i is (v_j − v_i)·[`ViscousTerms::coefficient`] with the
//! model's weight L: Müller's ∇²W_visc(r), or Morris's [`ViscousTerms::morris_weight`]
//! −2 F r²/(r² + η²) with ∇W = F (x_i − x_j). The solvers differ only in how they visit the
//! pairs (the weakly compressible pass gathers both sides of each pair, DFSPH's visits each
//! pair once and adds its terms to both particles).

pub use crate::params::ViscosityModel;

use crate::kernel::Viscosity;
use crate::params::Parameters;
use crate::vector::Vector;

/// The constants of the viscous terms for one run.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ViscousTerms {
    /// Dynamic viscosity μ (Pa·s).
    pub mu: f32,
    /// The viscosity model.
    pub model: ViscosityModel,
    /// η² = 0.01 h̃², which keeps the weights finite at r → 0.
    pub eta2: f32,
    /// The nearest distance in front of a wall the no-slip term counts, 0.05 h.
    pub near_wall: f32,
    /// Müller's viscosity kernel (its Laplacian is the Müller model's weight).
    pub laplacian: Viscosity,
    /// XSPH's ε.
    pub xsph: f32,
}

impl ViscousTerms {
    /// The terms of `params`' forces.
    pub(crate) fn new(params: &Parameters) -> Self {
        let h = params.support_radius;
        let smoothing = 0.5 * h;
        Self {
            mu: params.forces.viscosity,
            model: params.forces.viscosity_model,
            eta2: 0.01 * smoothing * smoothing,
            near_wall: 0.05 * h,
            laplacian: Viscosity::new(h, params.dimension),
            xsph: params.forces.xsph,
        }
    }

    /// Whether the model is Morris's.
    pub(crate) fn morris(&self) -> bool {
        self.model == ViscosityModel::Morris1997
    }

    /// Morris's weight −2 F r²/(r² + η²) from `f_r2` = F r² (F the kernel's gradient factor,
    /// ∇W = F (x_i − x_j)) at squared distance `r2`.
    #[inline(always)]
    pub(crate) fn morris_weight(&self, f_r2: f32, r2: f32) -> f32 {
        -2.0 * f_r2 / (r2 + self.eta2)
    }

    /// A pair's viscous acceleration on i per unit v_j − v_i: μ V_j L/ρ_i, with 1/ρ_i =
    /// `inv_rho_i`, V_j = m/ρ_j = `volume_j` and the model's weight L = `weight` (the same for
    /// both particles of the pair, μ m L/(ρ_i ρ_j)).
    #[inline(always)]
    pub(crate) fn coefficient(&self, inv_rho_i: f32, volume_j: f32, weight: f32) -> f32 {
        self.mu * inv_rho_i * volume_j * weight
    }

    /// XSPH's weight of a pair on i per unit v_j − v_i: V_j W_ij.
    #[inline(always)]
    pub(crate) fn smoothing(volume_j: f32, w: f32) -> f32 {
        volume_j * w
    }

    /// Morris's no-slip viscous acceleration of fluid particle i (velocity `vi`, 1/ρ_i =
    /// `inv_rho`) from boundary particle b at separation d = x_i − x_b (r² = `r2`, the kernel's
    /// gradient factor `factor`): no slip on the wall surface, the wall's velocity extrapolated
    /// to v_ib = β (v_i − v_b) with β = 1 + depth/(distance in front of the wall) ≤ 1.5.
    #[inline(always)]
    pub(crate) fn wall<V: Vector>(&self, d: V, r2: f32, factor: f32, b: WallPoint<V>, vi: V, inv_rho: f32) -> V {
        let in_front = (d.dot(b.normal) - b.depth).max(self.near_wall);
        let beta = (1.0 + b.depth / in_front).min(1.5);
        let relative = vi - b.velocity;
        relative * (beta * 2.0 * self.mu * b.psi * inv_rho * inv_rho * factor * r2 / (r2 + self.eta2))
    }
}

/// A boundary particle as Morris's no-slip term sees it: its wall normal, its depth behind
/// the wall surface, its velocity and ψ_b.
#[derive(Debug, Clone, Copy)]
pub(crate) struct WallPoint<V: Vector> {
    pub normal: V,
    pub depth: f32,
    pub velocity: V,
    pub psi: f32,
}

impl<V: Vector> WallPoint<V> {
    /// Boundary particle `b` of `boundary`.
    #[inline(always)]
    pub(crate) fn of(boundary: &crate::boundary::BoundaryParticles<V>, b: usize) -> Self {
        Self {
            normal: boundary.normal[b],
            depth: boundary.depth[b],
            velocity: boundary.velocity[b],
            psi: boundary.psi[b],
        }
    }
}
