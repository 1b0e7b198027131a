//! Weakly compressible SPH after Müller, Charypar & Gross 2003, "Particle-based fluid
//! simulation for interactive applications" (SCA 2003) — the scheme of the seed talk.
//!
//! The kernels are a [`crate::kernel::KernelChoice`]: the paper's poly6 density with the spiky
//! gradient (written W and ∇W_spiky below), or one kernel for both (the cubic spline by default:
//! the paper's pair does not conserve energy, see [`crate::kernel::KernelChoice::Muller2003`]).
//!
//! * density ρ_i = Σ_j m W(x_i − x_j) + Σ_b ψ_b W(x_i − x_b) ([`crate::density`])
//! * pressure p_i = k(ρ_i − ρ0) (or Tait, p = B((ρ/ρ0)^γ − 1)), optionally clamped at zero
//!   ([`EquationOfState`], derived in [`crate::params`])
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
//!   paper's; with [`WcsphOptions::wall_hydrostatic`] (and always for rigid bodies' particles)
//!   they take p_b = p_i + ρ0 g·(x_b − x_i) instead (Adami 2012's extrapolation), and p_i + p_b
//!   replaces 2p_i.
//! * the viscosity and XSPH terms of [`crate::forces::viscosity`], evaluated in the same pass
//!   over the pairs as the pressure force (one pass over the lists, not two);
//! * a_i = (f_i^p + f_i^v)/ρ_i + g, plus optional Monaghan (1992) artificial viscosity
//!   a_i −= Σ_j m Π_ij ∇W_ij with Π_ij = −α c0 h̃ (v_ij·x_ij)/((|x_ij|² + 0.01h̃²) ρ̄_ij) for
//!   approaching pairs (h̃ = h/2, the smoothing length of a kernel of support h).

use rayon::prelude::*;

pub use crate::params::{EquationOfState, PressureForce, WcsphOptions};

use crate::boundary::STATIC;
use crate::context::StepContext;
use crate::density::combine;
use crate::fluid::Fluid;
use crate::forces::viscosity::{ViscousTerms, WallPoint};
use crate::forces::Forces;
use crate::kernel::{with_kernel_pair, KernelPair};
use crate::loads::{sum_over_fluid, LoadSum};
use crate::neighbors::Neighborhoods;
use crate::params::Parameters;
use crate::vector::Vector;

/// The weakly compressible solver with its equation of state and per-step factors.
#[derive(Debug, Clone)]
pub struct Wcsph {
    /// The options.
    pub options: WcsphOptions,
    /// The equation of state (from the derived speed of sound).
    pub equation_of_state: EquationOfState,
    rest_density: f32,
    /// Per fluid particle [ρ, p, p/ρ², m/ρ], packed so the force pass loads them at once.
    pub(crate) factors: Vec<[f32; 4]>,
}

impl Wcsph {
    /// The solver for the derived `params` with `options`.
    pub fn new(params: &Parameters, options: WcsphOptions) -> Self {
        Self {
            options,
            equation_of_state: params.equation_of_state,
            rest_density: params.rest_density,
            factors: Vec::new(),
        }
    }

    /// The speed of sound of the equation of state, √(dp/dρ) at ρ0.
    pub fn sound_speed(&self) -> f32 {
        self.equation_of_state.sound_speed(self.rest_density)
    }

    /// Densities ρ_i = m Σ_j W_ij + Σ_b ψ_b W_ib from the density pass's kernel sums, the
    /// equation of state's pressures and the force pass's per-particle factors.
    pub(crate) fn density<V: Vector>(&mut self, fluid: &mut Fluid<V>, lists: &Neighborhoods) {
        let n = fluid.len();
        let mass = fluid.mass;
        let rest = self.rest_density;
        let eos = self.equation_of_state;
        let clamp = self.options.clamp_negative_pressure;
        self.factors.resize(n, [0.0; 4]);
        fluid
            .density
            .par_iter_mut()
            .zip(fluid.pressure.par_iter_mut())
            .zip(lists.boundary_density.par_iter())
            .zip(self.factors.par_iter_mut())
            .with_min_len(1024)
            .for_each(|(((rho, p), &rho_b), factors)| {
                *rho = combine(mass, *rho, rho_b);
                let pressure = eos.pressure(*rho, rest);
                *p = if clamp { pressure.max(0.0) } else { pressure };
                *factors = [*rho, *p, *p / (*rho * *rho), mass / *rho];
            });
    }

    /// Accelerations of every fluid particle (pressure, viscosity, artificial viscosity,
    /// gravity) and their XSPH corrections, from the densities and pressures of
    /// [`Wcsph::density`] over the fluid lists.
    /// With `loads` (the ghost flags and one load per solid), the fluid's loads on the solids
    /// too ([`crate::loads`]).
    pub(crate) fn forces<V: Vector>(
        &self,
        ctx: &StepContext<'_, V>,
        fluid: &mut Fluid<V>,
        forces: &mut Forces<V>,
        loads: Option<(&[bool], &mut Vec<LoadSum>)>,
    ) {
        // Monomorphic in the kernels, the pressure form, periodicity, the viscosity model and
        // the lane count (2D particles have ~10 neighbours, 3D ~30).
        let symmetric = self.options.pressure_force == PressureForce::Symmetric;
        let morris = forces.viscous.morris();
        let periodic = ctx.images.any();
        // Bodies' particles, and the walls' with `wall_hydrostatic`, take the fluid's pressure
        // extrapolated to them (see `wall_term`).
        let b = ctx.boundary;
        let bodies = b.moving && b.point.iter().any(|&k| k != STATIC);
        let walls = self.options.wall_hydrostatic;
        let extrapolated = (bodies || walls).then(|| Extrapolation {
            rest: self.rest_density,
            clamp: self.options.clamp_negative_pressure,
            walls,
            // A periodic axis has no hydrostatic gradient (its pressure is periodic).
            gravity: ctx.images.along_open_axes(ctx.gravity),
        });
        // Without `wall_artificial_viscosity` the static boundaries' pairs take none.
        let wall_alpha_c0 = if self.options.wall_artificial_viscosity { self.alpha_c0() } else { 0.0 };
        let pass = Pass {
            ctx,
            viscous: forces.viscous,
            factors: &self.factors,
            alpha_c0: self.alpha_c0(),
            wall_alpha_c0,
            extrapolated,
        };
        let xsph = &mut forces.xsph;
        macro_rules! dispatch {
            ($k:expr, $($s:literal, $p:literal, $m:literal;)*) => {{
                match (symmetric, periodic, morris, V::DIM == 2) {
                    $(
                        ($s, $p, $m, true) => pass.run::<_, $s, $p, $m, 4>($k, fluid, xsph),
                        ($s, $p, $m, false) => pass.run::<_, $s, $p, $m, 8>($k, fluid, xsph),
                    )*
                }
                if let Some((ghost, loads)) = loads {
                    let solids = loads.len();
                    *loads = match (symmetric, periodic, morris) {
                        $(($s, $p, $m) => pass.loads::<_, $s, $p, $m>($k, fluid, ghost, solids),)*
                    };
                }
            }};
        }
        let p = ctx.params;
        with_kernel_pair!(p.kernel, p.support_radius, p.dimension, |k| {
            dispatch!(&k,
                true, false, false; true, false, true; true, true, false; true, true, true;
                false, false, false; false, false, true; false, true, false; false, true, true;
            )
        })
    }

    /// α c0 of the artificial viscosity.
    fn alpha_c0(&self) -> f32 {
        self.options.artificial_viscosity * self.sound_speed()
    }
}

/// What the force pass reads.
#[derive(Clone, Copy)]
struct Pass<'a, 'c, V: Vector> {
    ctx: &'a StepContext<'c, V>,
    viscous: ViscousTerms,
    factors: &'a [[f32; 4]],
    alpha_c0: f32,
    /// The same for the static boundaries' pairs (0 without `wall_artificial_viscosity`).
    wall_alpha_c0: f32,
    /// With rigid bodies or `wall_hydrostatic`: how boundary particles' pressure is
    /// extrapolated from the fluid's.
    extrapolated: Option<Extrapolation<V>>,
}

/// The boundary pressure p_b = p_i + ρ0 g·(x_b − x_i) ([`Pass::wall_term`]).
#[derive(Clone, Copy)]
struct Extrapolation<V> {
    /// ρ0.
    rest: f32,
    /// Whether pressures are clamped at zero (the extrapolated one too).
    clamp: bool,
    /// For the static walls' particles too, not only the bodies'.
    walls: bool,
    /// g along the axes that are not periodic.
    gravity: V,
}

impl<V: Vector> Pass<'_, '_, V> {
    /// The force pass, monomorphic in the kernels and the pressure form. Per-particle factors
    /// (volume m/ρ, p/ρ²) come from the density pass. Each particle's fluid neighbours are
    /// processed `LANES` at a time: gathered into lane arrays, then evaluated with loops over
    /// the lanes that the compiler turns into SIMD (padding lanes have zero separation and zero
    /// volume, so they add nothing). The lane order is the list order, so sums do not depend on
    /// the thread count.
    fn run<K: KernelPair, const SYMMETRIC: bool, const PERIODIC: bool, const MORRIS: bool, const LANES: usize>(
        self,
        kernel: &K,
        fluid: &mut Fluid<V>,
        xsph: &mut Vec<V>,
    ) {
        let Pass { ctx, viscous, factors, alpha_c0, .. } = self;
        let n = fluid.len();
        xsph.resize(n, V::ZERO);
        let m = fluid.mass;
        let h = ctx.params.support_radius;
        let smoothing = 0.5 * h;
        let eta2 = viscous.eta2;
        let tiny = 1e-9 * h;
        let (images, lists, gravity) = (ctx.images, ctx.lists, ctx.gravity);

        let (x, v, rho, p) = (&fluid.position, &fluid.velocity, &fluid.density, &fluid.pressure);
        fluid.acceleration.par_iter_mut().zip(xsph.par_iter_mut()).enumerate().with_min_len(256).for_each(
            |(i, (acc, smooth))| {
                let (xi, vi, rhoi, pi) = (x[i], v[i], rho[i], p[i]);
                let own = factors[i][2];
                let inv_rho = 1.0 / rhoi;
                // Per lane and axis: Σ c_g ∇-direction terms, Σ c_v (v_j − v_i).
                let mut gradient_sum = [[0.0f32; LANES]; 3];
                let mut velocity_sum = [[0.0f32; LANES]; 3];
                let mut smooth_sum = [[0.0f32; LANES]; 3];
                for chunk in lists.fluid.of(i).chunks(LANES) {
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
                        let weight = if MORRIS {
                            viscous.morris_weight(factor * r2, r2)
                        } else {
                            viscous.laplacian.laplacian(r)
                        };
                        c_velocity[l] = viscous.coefficient(inv_rho, vol_j[l], weight);
                        c_smooth[l] = ViscousTerms::smoothing(vol_j[l], kernel.value(r));
                    }
                    for a in 0..V::DIM {
                        for l in 0..LANES {
                            gradient_sum[a][l] += d[a][l] * c_gradient[l];
                            velocity_sum[a][l] += dv[a][l] * c_velocity[l];
                            smooth_sum[a][l] += dv[a][l] * c_smooth[l];
                        }
                    }
                }
                let mut wall = V::ZERO;
                for &b in lists.boundary.of(i) {
                    let (pressure, viscous) =
                        self.wall_term::<K, SYMMETRIC, PERIODIC, MORRIS>(kernel, b as usize, xi, vi, inv_rho, own);
                    wall += pressure;
                    if MORRIS {
                        wall += viscous;
                    }
                }
                let total = |sum: &[[f32; LANES]; 3]| V::from_fn(|a| sum[a].iter().sum());
                *acc = total(&gradient_sum) + total(&velocity_sum) + wall + gravity;
                *smooth = total(&smooth_sum);
            },
        );
    }

    /// The acceleration boundary particle `b` gives fluid particle i (at `xi`, velocity `vi`,
    /// 1/ρ_i `inv_rho`, p_i/ρ_i² `own`): the boundary particle's pressure (ρ_b = ρ_i, Akinci
    /// 2012) with the artificial viscosity, and (when `MORRIS`) the no-slip viscous term; the
    /// force pass adds them in that order. A rigid body's particle, and with
    /// [`WcsphOptions::wall_hydrostatic`] a wall's, takes the fluid's pressure extrapolated
    /// hydrostatically to it, p_b = p_i + ρ0 g·(x_b − x_i) (Adami, Hu & Adams 2012, eq. 27,
    /// without the wall's acceleration; clamped at zero with the fluid's): the pair then
    /// carries the pressure at the solid's surface, between the two, so a wall carries its
    /// share of a resting column's weight and a body is held up by the weight of the water it
    /// displaces, not that of the water down to the first fluid layer below it. Otherwise the
    /// pressure is mirrored, p_b = p_i.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn wall_term<K: KernelPair, const SYMMETRIC: bool, const PERIODIC: bool, const MORRIS: bool>(
        &self,
        kernel: &K,
        b: usize,
        xi: V,
        vi: V,
        inv_rho: f32,
        own: f32,
    ) -> (V, V) {
        let (ctx, viscous) = (self.ctx, self.viscous);
        let h = ctx.params.support_radius;
        let (smoothing, tiny) = (0.5 * h, 1e-9 * h);
        let boundary = ctx.boundary;
        let bx = boundary.position[b];
        let d = if PERIODIC { ctx.images.min_image(xi - bx) } else { xi - bx };
        let wall_pressure = match self.extrapolated {
            Some(e) if e.walls || boundary.point[b] != STATIC => {
                let extrapolated = own - e.rest * e.gravity.dot(d) * inv_rho * inv_rho;
                let own_b = if e.clamp { extrapolated.max(0.0) } else { extrapolated };
                if SYMMETRIC {
                    -(own + own_b)
                } else {
                    -0.5 * (own + own_b)
                }
            }
            _ if SYMMETRIC => -2.0 * own,
            _ => -own,
        };
        let r2 = d.length_squared();
        let r = r2.sqrt();
        let factor = kernel.gradient_factor(r, 1.0 / r.max(tiny));
        // The artificial viscosity acts on the velocity relative to the wall's.
        let relative = if boundary.moving { vi - boundary.velocity[b] } else { vi };
        let mu_ib = smoothing * relative.dot(d).min(0.0) / (r2 + viscous.eta2);
        // The walls' and obstacles' α c0, or the fluid's for a body's particle (`point` is read
        // only when the two differ).
        let alpha_c0 = if self.wall_alpha_c0 == self.alpha_c0 || boundary.point[b] == STATIC {
            self.wall_alpha_c0
        } else {
            self.alpha_c0
        };
        let pressure = d * (factor * boundary.psi[b] * (wall_pressure + alpha_c0 * mu_ib * inv_rho));
        let friction =
            if MORRIS { viscous.wall(d, r2, factor, WallPoint::of(boundary, b), vi, inv_rho) } else { V::ZERO };
        (pressure, friction)
    }

    /// The fluid's loads on each of `solids` solids ([`crate::loads`]): every owned fluid
    /// particle's wall terms, F_b = −m a_ib, summed per solid in fixed chunks.
    fn loads<K: KernelPair, const SYMMETRIC: bool, const PERIODIC: bool, const MORRIS: bool>(
        self,
        kernel: &K,
        fluid: &Fluid<V>,
        ghost: &[bool],
        solids: usize,
    ) -> Vec<LoadSum> {
        let (lists, boundary) = (self.ctx.lists, self.ctx.boundary);
        let (x, v, m) = (&fluid.position, &fluid.velocity, fluid.mass);
        sum_over_fluid(fluid.len(), ghost, solids, |i, sums| {
            let [_, _, own, _] = self.factors[i];
            let inv_rho = 1.0 / self.factors[i][0];
            for &b in lists.boundary.of(i) {
                let b = b as usize;
                let (pressure, friction) =
                    self.wall_term::<K, SYMMETRIC, PERIODIC, MORRIS>(kernel, b, x[i], v[i], inv_rho, own);
                sums[boundary.solid[b] as usize].add(boundary.lever(b), (pressure + friction) * -m);
            }
        })
    }
}
