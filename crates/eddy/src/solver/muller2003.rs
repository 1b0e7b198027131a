//! Weakly compressible SPH after Müller, Charypar & Gross 2003, "Particle-based fluid
//! simulation for interactive applications" (SCA 2003) — the scheme of the seed talk.
//!
//! The kernels are a [`KernelChoice`]: the paper's poly6 density with the spiky gradient
//! (written W and ∇W_spiky below), or one kernel for both (the cubic spline by default: the
//! paper's pair does not conserve energy, see [`KernelChoice::Muller2003`]).
//!
//! * density ρ_i = Σ_j m W(x_i − x_j) + Σ_b ψ_b W(x_i − x_b)
//! * pressure p_i = k(ρ_i − ρ0) (or Tait, p = B((ρ/ρ0)^γ − 1)), optionally clamped at zero
//! * pressure force, in one of two symmetric (momentum-conserving) forms:
//!   - [`PressureForce::Muller2003`], the paper's f_i^p = −Σ_j m (p_i + p_j)/(2ρ_j) ∇W_spiky;
//!   - [`PressureForce::Symmetric`] (Monaghan 1992, the default),
//!     f_i^p/ρ_i = −Σ_j m (p_i/ρ_i² + p_j/ρ_j²) ∇W_spiky.
//!
//!   On a uniform particle distribution Σ_j (m/ρ_j) ∇W_ij vanishes and Σ_j (m/ρ_j) p_j ∇W_ij
//!   ≈ ∇p, so the paper's average (p_i + p_j)/2 yields **half** the pressure gradient: a tank
//!   at rest settles at twice the hydrostatic pressure. The symmetric form is consistent.
//!   Boundary particles mirror the fluid pressure (p_b = p_i, ρ_b = ρ_i, Akinci 2012), which
//!   gives −Σ_b ψ_b (2p_i/ρ_i²) ∇W for the symmetric form and −Σ_b ψ_b (p_i/ρ_i²) ∇W for the
//!   paper's.
//! * viscosity, one of two forms ([`ViscosityModel`]):
//!   - Müller 2003 (the default): f_i^v = μ Σ_j m (v_j − v_i)/ρ_j ∇²W_visc(r_ij);
//!   - Morris, Fox & Zhu 1997: a_i^v = Σ_j m (μ_i + μ_j)/(ρ_i ρ_j) · (x_ij·∇W_ij)/(r² + 0.01h̃²) · v_ij,
//!     built on the kernel gradient (consistent enough for velocity profiles), with no-slip
//!     walls after Morris: a wall moving at v_w, a boundary particle at depth d_b behind it and
//!     a fluid particle at distance d_i in front see v_ib = β (v_i − v_w), β = min(1.5,
//!     1 + d_b/d_i), as if the boundary particle moved at v_w − (d_b/d_i)(v_i − v_w) (the wall's
//!     velocity on its surface); ρ_b = ρ_i.
//! * a_i = (f_i^p + f_i^v)/ρ_i + g, plus optional Monaghan (1992) artificial viscosity
//!   a_i −= Σ_j m Π_ij ∇W_ij with Π_ij = −α c0 h̃ (v_ij·x_ij)/((|x_ij|² + 0.01h̃²) ρ̄_ij) for
//!   approaching pairs (h̃ = h/2, the smoothing length of a kernel of support h)
//! * optional XSPH (Monaghan 1989): particles move with v_i + ε Σ_j (m/ρ_j)(v_j − v_i) W_ij.

use rayon::prelude::*;

use crate::boundary::BoundaryParticles;
use crate::fluid::Fluid;
use crate::kernel::{KernelChoice, KernelPair, Viscosity};
use crate::neighbors::{distance_squared, Grid, NeighborList, Periodicity};
use crate::params::Parameters;
use crate::vector::Vector;

/// The equation of state p(ρ).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EquationOfState {
    /// Müller 2003: p = k(ρ − ρ0); k = c0² makes c0 the speed of sound.
    Linear {
        /// Gas stiffness k (m²/s²).
        stiffness: f32,
    },
    /// Tait / Cole (Monaghan 1994): p = B((ρ/ρ0)^γ − 1), B = ρ0 c0²/γ.
    Tait {
        /// Pressure constant B (Pa).
        stiffness: f32,
        /// Exponent γ (7 for water).
        gamma: i32,
    },
}

impl EquationOfState {
    /// The linear law with speed of sound `c0`.
    pub fn linear(sound_speed: f32) -> Self {
        Self::Linear { stiffness: sound_speed * sound_speed }
    }

    /// The Tait law (γ = 7) with speed of sound `c0` at rest density `rho0`.
    pub fn tait(sound_speed: f32, rest_density: f32) -> Self {
        Self::Tait { stiffness: rest_density * sound_speed * sound_speed / 7.0, gamma: 7 }
    }

    /// p(ρ).
    #[inline(always)]
    pub fn pressure(&self, density: f32, rest_density: f32) -> f32 {
        match *self {
            Self::Linear { stiffness } => stiffness * (density - rest_density),
            Self::Tait { stiffness, gamma } => {
                let ratio = density / rest_density;
                // γ = 7 by multiplication (powi calls a library routine).
                let power = if gamma == 7 {
                    let r2 = ratio * ratio;
                    r2 * r2 * r2 * ratio
                } else {
                    ratio.powi(gamma)
                };
                stiffness * (power - 1.0)
            }
        }
    }

    /// The speed of sound at rest density, √(dp/dρ).
    pub fn sound_speed(&self, rest_density: f32) -> f32 {
        match *self {
            Self::Linear { stiffness } => stiffness.sqrt(),
            Self::Tait { stiffness, gamma } => (stiffness * gamma as f32 / rest_density).sqrt(),
        }
    }
}

/// Particles whose density is below this fraction of ρ0 are near a free surface and are not
/// shifted (see [`Muller2003Options::particle_shifting`]).
pub const SHIFT_SURFACE: f32 = 0.95;

/// The discretisation of the pressure force (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PressureForce {
    /// Müller 2003: −Σ_j m (p_i + p_j)/(2ρ_j) ∇W, half the pressure gradient.
    Muller2003,
    /// Monaghan 1992: −ρ_i Σ_j m (p_i/ρ_i² + p_j/ρ_j²) ∇W, consistent.
    Symmetric,
}

/// The discretisation of the physical viscosity (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ViscosityModel {
    /// Müller 2003's Laplacian of the viscosity kernel (fluid–fluid only).
    Muller2003,
    /// Morris, Fox & Zhu 1997 ("Modeling low Reynolds number incompressible flows using SPH",
    /// J. Comput. Phys. 136), with no-slip boundary particles.
    Morris1997,
}

/// The choices of the scheme.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Muller2003Options {
    /// Equation of state.
    pub equation_of_state: EquationOfState,
    /// Discretisation of the pressure force.
    pub pressure_force: PressureForce,
    /// Set negative pressures to zero (stops the tensile instability at the free surface).
    pub clamp_negative_pressure: bool,
    /// Dynamic viscosity μ (Pa·s).
    pub viscosity: f32,
    /// How the viscosity is discretised.
    pub viscosity_model: ViscosityModel,
    /// Monaghan's artificial viscosity α (0 = off).
    pub artificial_viscosity: f32,
    /// XSPH coefficient ε (0 = off).
    pub xsph: f32,
    /// Particle shifting coefficient A (0 = off): each step a particle moves by
    /// −A (h/2) |v|max Δt g (Skillen et al. 2013's diffusion coefficient, h the support radius),
    /// g the gradient of [`Muller2003::shifting_gradient`]; 2 is the literature's value. It keeps
    /// the particles evenly spread in flows that tear the lattice apart (vortices, stagnation
    /// points), where the tensile instability would otherwise clump them. Particles near a free
    /// surface (density below 0.95 ρ0) are not shifted, but those just below them are: meant
    /// for confined flows. The advected quantities are not corrected for the shift.
    pub particle_shifting: f32,
}

impl Muller2003Options {
    /// The robust default: Tait equation of state with the derived speed of sound, the
    /// consistent symmetric pressure force, negative pressures clamped, water's viscosity (10⁻³ Pa·s), a small artificial viscosity
    /// (α = 0.02) and XSPH with ε = 0.5.
    pub fn stable(params: &Parameters) -> Self {
        Self {
            equation_of_state: EquationOfState::tait(params.sound_speed, params.rest_density),
            pressure_force: PressureForce::Symmetric,
            clamp_negative_pressure: true,
            viscosity: 1e-3,
            viscosity_model: ViscosityModel::Muller2003,
            artificial_viscosity: 0.05,
            xsph: 0.5,
            particle_shifting: 0.0,
        }
    }

    /// The seed talk's equations exactly: p = k(ρ − ρ0) unclamped, Müller's viscosity with
    /// dynamic viscosity `viscosity`, nothing else. Fragile: it needs μ ≈ 50–100 to survive a
    /// dam break.
    pub fn seed_exact(stiffness: f32, viscosity: f32) -> Self {
        Self {
            equation_of_state: EquationOfState::Linear { stiffness },
            pressure_force: PressureForce::Muller2003,
            clamp_negative_pressure: false,
            viscosity,
            viscosity_model: ViscosityModel::Muller2003,
            artificial_viscosity: 0.0,
            xsph: 0.0,
            particle_shifting: 0.0,
        }
    }
}

/// Where to search for neighbours when the lists are rebuilt.
#[derive(Debug, Clone, Copy)]
pub struct NeighborSearch<'a, V: Vector> {
    /// The fluid's grid (fluid sorted by it and bound to it).
    pub fluid: &'a Grid<V>,
    /// The boundary's grid (boundary bound to it).
    pub boundary: &'a Grid<V>,
    /// The search radius: the support radius plus the skin.
    pub radius: f32,
}

/// The scratch space of the density and force passes, kept between steps.
#[derive(Debug, Clone, Default)]
pub struct Neighborhoods {
    /// Fluid neighbours of every fluid particle.
    pub fluid: NeighborList,
    /// Boundary neighbours of every fluid particle.
    pub boundary: NeighborList,
    boundary_density: Vec<f32>,
    /// Per fluid particle [ρ, p, p/ρ², m/ρ], packed so the force pass loads them at once.
    pub(crate) factors: Vec<[f32; 4]>,
}

/// Σ_j W_ij and Σ_b ψ_b W_ib over the stored neighbour lists (into `fluid.density` and the
/// scratch boundary density).
fn list_sums<V: Vector, K: KernelPair, const PERIODIC: bool>(
    kernel: &K,
    fluid: &mut Fluid<V>,
    boundary: &BoundaryParticles<V>,
    scratch: &mut Neighborhoods,
    images: &Periodicity<V>,
) {
    let (x, bx, psi) = (&fluid.position, &boundary.position, &boundary.psi);
    let (fluid_lists, boundary_lists) = (&scratch.fluid, &scratch.boundary);
    let distance_squared = |a: V, b: V| if PERIODIC { images.distance_squared(a, b) } else { distance_squared(a, b) };
    fluid.density.par_iter_mut().zip(scratch.boundary_density.par_iter_mut()).enumerate().with_min_len(256).for_each(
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

/// The Müller 2003 solver with its kernels precomputed.
#[derive(Debug, Clone)]
pub struct Muller2003 {
    /// The options.
    pub options: Muller2003Options,
    kernel: KernelChoice,
    dimension: usize,
    viscosity_kernel: Viscosity,
    support_radius: f32,
    rest_density: f32,
}

impl Muller2003 {
    /// The solver for the derived `params`.
    pub fn new(params: &Parameters, options: Muller2003Options) -> Self {
        let h = params.support_radius;
        let d = params.dimension;
        Self {
            options,
            kernel: params.kernel,
            dimension: d,
            viscosity_kernel: Viscosity::new(h, d),
            support_radius: h,
            rest_density: params.rest_density,
        }
    }

    /// The speed of sound of the equation of state.
    pub fn sound_speed(&self) -> f32 {
        self.options.equation_of_state.sound_speed(self.rest_density)
    }

    /// Kinematic viscosity ν = μ/ρ0 plus the artificial one, α·c0·h̃/(2(D+2)), for the
    /// viscous time-step bound.
    pub fn kinematic_viscosity(&self, dimension: usize) -> f32 {
        let artificial = self.options.artificial_viscosity * self.sound_speed() * 0.5 * self.support_radius
            / (2.0 * (dimension as f32 + 2.0));
        self.options.viscosity / self.rest_density + artificial
    }

    /// Density (fluid and boundary) and pressure of every fluid particle. With `search`, the
    /// neighbour lists are rebuilt first (the fluid sorted by and bound to `search.fluid`, the
    /// boundary bound to `search.boundary`) with the density folded into the candidate scan;
    /// without, the stored lists are reused (they hold every pair closer than the search radius
    /// they were built with, and the kernel vanishes beyond the support).
    pub fn density<V: Vector>(
        &self,
        fluid: &mut Fluid<V>,
        boundary: &BoundaryParticles<V>,
        scratch: &mut Neighborhoods,
        search: Option<NeighborSearch<'_, V>>,
        images: &Periodicity<V>,
    ) {
        self.sums(fluid, boundary, scratch, search, images, true);
        self.finish_density(fluid, scratch);
    }

    /// The kernel sums of [`Muller2003::density`], Σ_j W_ij into `fluid.density` and
    /// Σ_b ψ_b W_ib into the scratch, before [`Muller2003::finish_density`] turns them into
    /// densities and pressures. Without `fluid_pairs` (and with `search`) only the boundary's
    /// lists and sums: the fluid's sums are then the caller's (DFSPH's pass that takes its
    /// pairs from the grid, [`crate::solver::Dfsph::prepare`]) and the fluid lists are left
    /// empty.
    pub fn sums<V: Vector>(
        &self,
        fluid: &mut Fluid<V>,
        boundary: &BoundaryParticles<V>,
        scratch: &mut Neighborhoods,
        search: Option<NeighborSearch<'_, V>>,
        images: &Periodicity<V>,
        fluid_pairs: bool,
    ) {
        crate::with_kernel_pair!(self.kernel, self.support_radius, self.dimension, |k| {
            self.sums_with(&k, fluid, boundary, scratch, search, images, fluid_pairs)
        })
    }

    #[allow(clippy::too_many_arguments)]
    fn sums_with<V: Vector, K: KernelPair>(
        &self,
        kernel: &K,
        fluid: &mut Fluid<V>,
        boundary: &BoundaryParticles<V>,
        scratch: &mut Neighborhoods,
        search: Option<NeighborSearch<'_, V>>,
        images: &Periodicity<V>,
        fluid_pairs: bool,
    ) {
        let n = fluid.len();
        scratch.boundary_density.resize(n, 0.0);
        let psi = &boundary.psi;
        if let Some(search) = search {
            // The kernel is evaluated for the hits of the candidate scan only (the 3^D cells
            // hold ~6× more candidates than neighbours in 3D).
            let r = search.radius;
            if fluid_pairs {
                scratch.fluid.build(search.fluid, &fluid.position, r, &mut fluid.density, |_, r2| kernel.density(r2));
            } else {
                scratch.fluid = NeighborList::new();
            }
            scratch.boundary.build(search.boundary, &fluid.position, r, &mut scratch.boundary_density, |b, r2| {
                psi[b] * kernel.density(r2)
            });
        } else {
            // Nearest images across periodic faces, compiled in only when an axis is periodic.
            if images.any() {
                list_sums::<V, K, true>(kernel, fluid, boundary, scratch, images);
            } else {
                list_sums::<V, K, false>(kernel, fluid, boundary, scratch, images);
            }
        }
    }

    /// Densities ρ_i = m Σ_j W_ij + Σ_b ψ_b W_ib from [`Muller2003::sums`], the equation of
    /// state's pressures and the force pass's per-particle factors.
    pub fn finish_density<V: Vector>(&self, fluid: &mut Fluid<V>, scratch: &mut Neighborhoods) {
        let n = fluid.len();
        let mass = fluid.mass;
        let rest = self.rest_density;
        let eos = self.options.equation_of_state;
        let clamp = self.options.clamp_negative_pressure;
        scratch.factors.resize(n, [0.0; 4]);
        fluid
            .density
            .par_iter_mut()
            .zip(fluid.pressure.par_iter_mut())
            .zip(scratch.boundary_density.par_iter())
            .zip(scratch.factors.par_iter_mut())
            .with_min_len(1024)
            .for_each(|(((rho, p), &rho_b), factors)| {
                *rho = mass * *rho + rho_b;
                let pressure = eos.pressure(*rho, rest);
                *p = if clamp { pressure.max(0.0) } else { pressure };
                *factors = [*rho, *p, *p / (*rho * *rho), mass / *rho];
            });
    }

    /// The particle-shifting gradient of every fluid particle (Lind et al. 2012 with the
    /// anti-clumping term of Monaghan 2000 as in Sun et al. 2017):
    /// g_i = Σ_j V_j (1 + R (W_ij/W(dx))⁴) ∇W_ij over fluid and boundary neighbours, V = m/ρ
    /// (ψ/ρ0 for boundary particles), R = 0.2. A shift −D g moves particles from crowded to
    /// sparse places. Zero for particles whose density is below [`SHIFT_SURFACE`]·ρ0: the summation
    /// density is short of ρ0 where the kernel is cut off by a free surface, and there g points
    /// into the fluid (shifting would push the surface out).
    pub fn shifting_gradient<V: Vector>(
        &self,
        fluid: &Fluid<V>,
        boundary: &BoundaryParticles<V>,
        scratch: &Neighborhoods,
        images: &Periodicity<V>,
        spacing: f32,
        out: &mut Vec<V>,
    ) {
        crate::with_kernel_pair!(self.kernel, self.support_radius, self.dimension, |k| {
            if images.any() {
                self.shifting_with::<V, _, true>(&k, fluid, boundary, scratch, images, spacing, out)
            } else {
                self.shifting_with::<V, _, false>(&k, fluid, boundary, scratch, images, spacing, out)
            }
        })
    }

    #[allow(clippy::too_many_arguments)]
    fn shifting_with<V: Vector, K: KernelPair, const PERIODIC: bool>(
        &self,
        kernel: &K,
        fluid: &Fluid<V>,
        boundary: &BoundaryParticles<V>,
        scratch: &Neighborhoods,
        images: &Periodicity<V>,
        spacing: f32,
        out: &mut Vec<V>,
    ) {
        out.resize(fluid.len(), V::ZERO);
        let (x, rho, m) = (&fluid.position, &fluid.density, fluid.mass);
        let (bx, psi) = (&boundary.position, &boundary.psi);
        let rest = self.rest_density;
        let inv_w_dx = 1.0 / kernel.value(spacing);
        let tiny = 1e-9 * self.support_radius;
        let difference = |a: V, b: V| if PERIODIC { images.min_image(a - b) } else { a - b };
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
            for &j in scratch.fluid.of(i) {
                let j = j as usize;
                sum += term(difference(xi, x[j]), m / rho[j]);
            }
            for &b in scratch.boundary.of(i) {
                let b = b as usize;
                sum += term(difference(xi, bx[b]), psi[b] / rest);
            }
            *g = sum;
        });
    }

    /// The no-slip wall term's constants.
    pub(crate) fn no_slip(&self) -> NoSlip {
        let smoothing = 0.5 * self.support_radius;
        NoSlip { mu: self.options.viscosity, near_wall: 0.05 * self.support_radius, eta2: 0.01 * smoothing * smoothing }
    }

    /// The viscosity kernel (its Laplacian is the Müller viscosity's weight).
    pub(crate) fn viscosity_kernel(&self) -> Viscosity {
        self.viscosity_kernel
    }

    /// Accelerations of every fluid particle (and the XSPH correction of its velocity),
    /// from the densities, pressures and neighbour lists of [`Muller2003::density`].
    pub fn forces<V: Vector>(
        &self,
        fluid: &mut Fluid<V>,
        boundary: &BoundaryParticles<V>,
        scratch: &Neighborhoods,
        gravity: V,
        xsph: &mut Vec<V>,
        images: &Periodicity<V>,
    ) {
        // Monomorphic in the kernels, the pressure form, periodicity and the lane count (2D
        // particles have ~10 neighbours, 3D ~30).
        let symmetric = self.options.pressure_force == PressureForce::Symmetric;
        let morris = self.options.viscosity_model == ViscosityModel::Morris1997;
        let f = (fluid, boundary, scratch, gravity, xsph, images);
        macro_rules! dispatch {
            ($k:expr, $($s:literal, $p:literal, $m:literal;)*) => {
                match (symmetric, images.any(), morris, V::DIM == 2) {
                    $(
                        ($s, $p, $m, true) => self.forces_generic::<V, _, $s, $p, $m, 4>($k, f),
                        ($s, $p, $m, false) => self.forces_generic::<V, _, $s, $p, $m, 8>($k, f),
                    )*
                }
            };
        }
        crate::with_kernel_pair!(self.kernel, self.support_radius, self.dimension, |k| {
            dispatch!(&k,
                true, false, false; true, false, true; true, true, false; true, true, true;
                false, false, false; false, false, true; false, true, false; false, true, true;
            )
        })
    }

    /// The force pass, monomorphic in the kernels and the pressure form. Per-particle factors
    /// (volume m/ρ, p/ρ²) come from the density pass. Each particle's fluid neighbours are
    /// processed `LANES` at a time: gathered into lane arrays, then evaluated with loops over
    /// the lanes that the compiler turns into SIMD (padding lanes have zero separation and zero
    /// volume, so they add nothing). The lane order is the list order, so sums do not depend on
    /// the thread count.
    #[allow(clippy::type_complexity)]
    fn forces_generic<
        V: Vector,
        K: KernelPair,
        const SYMMETRIC: bool,
        const PERIODIC: bool,
        const MORRIS: bool,
        const LANES: usize,
    >(
        &self,
        kernel: &K,
        (fluid, boundary, scratch, gravity, xsph, images): (
            &mut Fluid<V>,
            &BoundaryParticles<V>,
            &Neighborhoods,
            V,
            &mut Vec<V>,
            &Periodicity<V>,
        ),
    ) {
        let n = fluid.len();
        xsph.resize(n, V::ZERO);
        let m = fluid.mass;
        let mu = self.options.viscosity;
        let alpha_c0 = self.options.artificial_viscosity * self.sound_speed();
        let smoothing = 0.5 * self.support_radius;
        let no_slip = self.no_slip();
        let eta2 = no_slip.eta2;
        let tiny = 1e-9 * self.support_radius;
        let visc = self.viscosity_kernel;

        let (x, v, rho, p) = (&fluid.position, &fluid.velocity, &fluid.density, &fluid.pressure);
        let factors = &scratch.factors;
        let (bx, psi) = (&boundary.position, &boundary.psi);
        let (normal, depth, wall_velocity) = (&boundary.normal, &boundary.depth, &boundary.velocity);
        fluid.acceleration.par_iter_mut().zip(xsph.par_iter_mut()).enumerate().with_min_len(256).for_each(
            |(i, (acc, smooth))| {
                let (xi, vi, rhoi, pi) = (x[i], v[i], rho[i], p[i]);
                let own = factors[i][2];
                let inv_rho = 1.0 / rhoi;
                // Per lane and axis: Σ c_g ∇-direction terms, Σ c_v (v_j − v_i).
                let mut gradient_sum = [[0.0f32; LANES]; 3];
                let mut velocity_sum = [[0.0f32; LANES]; 3];
                let mut smooth_sum = [[0.0f32; LANES]; 3];
                for chunk in scratch.fluid.of(i).chunks(LANES) {
                    let mut d = [[0.0f32; LANES]; 3];
                    let mut dv = [[0.0f32; LANES]; 3];
                    let mut rho_j = [1.0f32; LANES];
                    let mut p_j = [0.0f32; LANES];
                    let mut pr_j = [0.0f32; LANES];
                    let mut vol_j = [0.0f32; LANES];
                    for (l, &j) in chunk.iter().enumerate() {
                        let j = j as usize;
                        let dj = if PERIODIC { images.min_image(xi - x[j]) } else { xi - x[j] };
                        let dvj = v[j] - vi;
                        for a in 0..V::DIM {
                            d[a][l] = dj.get(a);
                            dv[a][l] = dvj.get(a);
                        }
                        [rho_j[l], p_j[l], pr_j[l], vol_j[l]] = factors[j];
                    }
                    let mut c_gradient = [0.0f32; LANES];
                    let mut c_velocity = [0.0f32; LANES];
                    let mut c_smooth = [0.0f32; LANES];
                    for l in 0..LANES {
                        let mut r2 = 0.0;
                        let mut approach = 0.0;
                        for a in 0..V::DIM {
                            r2 += d[a][l] * d[a][l];
                            approach -= dv[a][l] * d[a][l];
                        }
                        let r = r2.sqrt();
                        let factor = kernel.gradient_factor(r, 1.0 / r.max(tiny));
                        // Symmetric: −m (p_i/ρ_i² + p_j/ρ_j²); Müller: −V_j (p_i + p_j)/(2ρ_i).
                        let pressure =
                            if SYMMETRIC { -m * (own + pr_j[l]) } else { -0.5 * inv_rho * vol_j[l] * (pi + p_j[l]) };
                        // Monaghan's Π_ij, only for approaching pairs (v_ij·x_ij < 0).
                        let mu_ij = smoothing * approach.min(0.0) / ((r2 + eta2) * (rhoi + rho_j[l]));
                        c_gradient[l] = factor * (pressure + 2.0 * m * alpha_c0 * mu_ij);
                        // Morris: −2μ m/(ρ_i ρ_j) (x_ij·∇W)/(r² + η²); Müller: μ V_j ∇²W/ρ_i; both
                        // applied to v_j − v_i.
                        let laplacian = if MORRIS { -2.0 * factor * r2 / (r2 + eta2) } else { visc.laplacian(r) };
                        c_velocity[l] = mu * inv_rho * vol_j[l] * laplacian;
                        c_smooth[l] = vol_j[l] * kernel.value(r);
                    }
                    for a in 0..V::DIM {
                        for l in 0..LANES {
                            gradient_sum[a][l] += d[a][l] * c_gradient[l];
                            velocity_sum[a][l] += dv[a][l] * c_velocity[l];
                            smooth_sum[a][l] += dv[a][l] * c_smooth[l];
                        }
                    }
                }
                // Boundary: p_b = p_i, ρ_b = ρ_i (Akinci 2012).
                let wall_pressure = if SYMMETRIC { -2.0 * own } else { -own };
                let mut wall = V::ZERO;
                for &b in scratch.boundary.of(i) {
                    let b = b as usize;
                    let d = if PERIODIC { images.min_image(xi - bx[b]) } else { xi - bx[b] };
                    let r2 = d.length_squared();
                    let r = r2.sqrt();
                    let factor = kernel.gradient_factor(r, 1.0 / r.max(tiny));
                    let mu_ib = smoothing * vi.dot(d).min(0.0) / (r2 + eta2);
                    wall += d * (factor * psi[b] * (wall_pressure + alpha_c0 * mu_ib * inv_rho));
                    if MORRIS {
                        let point =
                            WallPoint { normal: normal[b], depth: depth[b], velocity: wall_velocity[b], psi: psi[b] };
                        wall += no_slip.wall(d, r2, factor, point, vi, inv_rho);
                    }
                }
                let total = |sum: &[[f32; LANES]; 3]| V::from_fn(|a| sum[a].iter().sum());
                *acc = total(&gradient_sum) + total(&velocity_sum) + wall + gravity;
                *smooth = total(&smooth_sum);
            },
        );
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

/// Morris et al. 1997's no-slip wall viscosity: μ, the nearest distance in front of the wall
/// counted and η².
#[derive(Debug, Clone, Copy)]
pub(crate) struct NoSlip {
    pub mu: f32,
    pub near_wall: f32,
    pub eta2: f32,
}

impl NoSlip {
    /// The viscous acceleration of fluid particle i (velocity `vi`, 1/ρ_i = `inv_rho`) from
    /// boundary particle b at separation d = x_i − x_b (r² = `r2`, the kernel's gradient
    /// factor `factor`): no slip on the wall surface, the wall's velocity extrapolated to
    /// v_ib = β (v_i − v_b) with β = 1 + depth/(distance in front of the wall) ≤ 1.5.
    #[inline(always)]
    pub(crate) fn wall<V: Vector>(&self, d: V, r2: f32, factor: f32, b: WallPoint<V>, vi: V, inv_rho: f32) -> V {
        let in_front = (d.dot(b.normal) - b.depth).max(self.near_wall);
        let beta = (1.0 + b.depth / in_front).min(1.5);
        let relative = vi - b.velocity;
        relative * (beta * 2.0 * self.mu * b.psi * inv_rho * inv_rho * factor * r2 / (r2 + self.eta2))
    }
}
