//! A scene in code: the domain, fluid blocks, obstacles and physics, turned into a [`World`]
//! by [`Scene::build`]. (Scene files and presets build on this.)

use crate::boundary::{lattice_points, sample_container_walls, sample_solid, BoundaryParticles, BoxWalls, Shape};
use crate::error::SetupError;
use crate::fluid::Fluid;
use crate::kernel::KernelChoice;
use crate::params::{ParameterInputs, Parameters};
use crate::solver::{Dfsph, DfsphOptions, EquationOfState, Muller2003, Muller2003Options, TimeStep};
use crate::vector::Vector;
use crate::world::World;

pub mod file;
pub mod presets;

/// The most particles a scene may have.
pub const MAX_PARTICLES: u64 = 500_000_000;

/// How the container's walls act on the fluid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BoundaryModel {
    /// Akinci 2012 boundary particles on every wall (and Müller's box walls behind them, which
    /// a correct run never touches).
    Particles,
    /// Müller 2003 box walls only.
    BoxWalls,
}

/// Which Müller 2003 configuration to use.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SolverChoice {
    /// [`Muller2003Options::stable`] for the derived parameters.
    Stable,
    /// The seed talk's equations: linear EOS with stiffness `k` (m²/s²), no clamping, dynamic
    /// viscosity `viscosity`, box walls, no artificial viscosity, no XSPH.
    SeedExact {
        /// Gas stiffness k.
        stiffness: f32,
        /// Dynamic viscosity μ (Pa·s).
        viscosity: f32,
    },
    /// Explicit options.
    Custom(Muller2003Options),
}

/// The pressure solver.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Method {
    /// Müller 2003 weakly compressible SPH: pressure from an equation of state.
    #[default]
    Muller2003,
    /// Divergence-free SPH (Bender & Koschier 2015/2017): pressure from two iterative solvers;
    /// the [`SolverChoice`]'s viscosity, XSPH and shifting still apply, its equation of state,
    /// pressure force and artificial viscosity do not.
    Dfsph(DfsphOptions),
}

/// The default CFL number of DFSPH (relative to the support radius, 2 spacings).
pub const DFSPH_CFL: f32 = 0.25;

/// The longest DFSPH step (s) when the step is adaptive (Bender & Koschier's 5 ms).
pub const DFSPH_MAX_STEP: f32 = 0.005;

/// The smallest support ratio CSF surface tension accepts (a square droplet with 2 spacings
/// blew up within 0.6 s; 2.5 and 3 relax: measured).
pub const CSF_MIN_SUPPORT_RATIO: f32 = 2.5;

/// A scene.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene<V: Vector> {
    /// Lower corner of the container.
    pub domain_lo: V,
    /// Upper corner of the container.
    pub domain_hi: V,
    /// Particle spacing dx (m).
    pub spacing: f32,
    /// Regions filled with fluid on the lattice `domain_lo + (i + ½)dx` (boxes or balls); they
    /// may touch but not overlap.
    pub fluid: Vec<Shape<V>>,
    /// Static obstacles, sampled as boundary particles.
    pub obstacles: Vec<Shape<V>>,
    /// Wall model of the container.
    pub boundary: BoundaryModel,
    /// Rest density ρ0 (kg/m³).
    pub rest_density: f32,
    /// Gravity (m/s²).
    pub gravity: V,
    /// Support radius in spacings.
    pub support_ratio: f32,
    /// Speed of sound over √(2gH).
    pub sound_speed_factor: f32,
    /// The kernels.
    pub kernel: KernelChoice,
    /// Solver configuration (for DFSPH: its viscosity, XSPH and shifting).
    pub solver: SolverChoice,
    /// The pressure solver.
    pub method: Method,
    /// Surface tension and adhesion; `None` = none.
    pub surface_tension: Option<crate::solver::SurfaceTensionOptions>,
    /// Time-step rule; `None` = adaptive with CFL number 0.2.
    pub time_step: Option<TimeStep>,
    /// Restitution of the box walls.
    pub restitution: f32,
    /// Seconds over which gravity is ramped up (0 = at once); see [`World::gravity_ramp`].
    pub gravity_ramp: f64,
    /// Verlet skin of the neighbour lists (fraction of the support radius); see
    /// [`World::with_skin`]. `None`: the method's default, [`crate::world::DEFAULT_SKIN`] for
    /// the Müller solver and 0 for DFSPH, whose long steps outrun a skin (the 3D dam break
    /// rebuilt its lists in 51 of its 67 steps with 0.1·h) and which without one takes its
    /// pairs straight from the grid ([`crate::solver::Dfsph::prepare`]; 11 % faster there).
    pub neighbor_skin: Option<f32>,
    /// Periodic axes (x, y, z): no walls on those faces, and what leaves through one face comes
    /// back through the other ([`World::with_periodic`]). The domain's length along a periodic
    /// axis must be a whole number of spacings.
    pub periodic: [bool; 3],
    /// Walls of the container that move along themselves: (axis, upper side, velocity), e.g.
    /// `(1, true, v)` for the wall at the top (y = domain_hi.y) moving at v. They act through the
    /// Morris viscosity (no slip at the wall's velocity).
    pub moving_walls: Vec<(usize, bool, V)>,
}

impl<V: Vector> Scene<V> {
    /// A closed container `lo..hi` with one fluid block, gravity −9.81 along the vertical axis
    /// (y), water's rest density and the stable solver.
    pub fn new(domain_lo: V, domain_hi: V, spacing: f32, block: (V, V)) -> Self {
        let mut gravity = V::ZERO;
        gravity.set(1, -9.81);
        Self {
            domain_lo,
            domain_hi,
            spacing,
            fluid: vec![Shape::Box { lo: block.0, hi: block.1 }],
            obstacles: Vec::new(),
            boundary: BoundaryModel::Particles,
            rest_density: 1000.0,
            gravity,
            support_ratio: 2.0,
            sound_speed_factor: 10.0,
            kernel: KernelChoice::CubicSpline,
            solver: SolverChoice::Stable,
            method: Method::Muller2003,
            surface_tension: None,
            time_step: None,
            restitution: 0.0,
            gravity_ramp: 0.0,
            neighbor_skin: None,
            periodic: [false; 3],
            moving_walls: Vec::new(),
        }
    }

    /// The peers' dam break (`../shared/peers`): tank 4 × 3 m (2D) or 2 × 1.5 × 1 m (3D),
    /// a column 1 × 2 m or 0.5 × 1 × 1 m at the origin, about `particles` fluid particles.
    pub fn dam_break(particles: usize) -> Self {
        if V::DIM == 2 {
            let nx = ((particles as f32 / 2.0).sqrt()).round().max(1.0);
            let dx = 1.0 / nx;
            Self::new(V::ZERO, V::from_fn(|a| [4.0, 3.0][a]), dx, (V::ZERO, V::from_fn(|a| [1.0, 2.0][a])))
        } else {
            let nx = ((particles as f32 / 4.0).cbrt()).round().max(1.0);
            let dx = 0.5 / nx;
            Self::new(V::ZERO, V::from_fn(|a| [2.0, 1.5, 1.0][a]), dx, (V::ZERO, V::from_fn(|a| [0.5, 1.0, 1.0][a])))
        }
    }

    /// Height of the fluid above the container floor (m) (the highest block top).
    pub fn fluid_height(&self) -> f32 {
        self.fluid.iter().map(|s| s.bounds().1.up() - self.domain_lo.up()).fold(0.0, f32::max)
    }

    /// The derived parameters.
    pub fn parameters(&self) -> Result<Parameters, SetupError> {
        let mut inputs = ParameterInputs::new(
            V::DIM,
            self.spacing,
            self.rest_density,
            self.gravity.length(),
            self.fluid_height().max(self.spacing),
        );
        inputs.support_ratio = self.support_ratio;
        inputs.sound_speed_factor = self.sound_speed_factor;
        // The seed's scheme is defined with Müller's kernels.
        inputs.kernel = match self.solver {
            SolverChoice::SeedExact { .. } => KernelChoice::Muller2003,
            _ => self.kernel,
        };
        Parameters::derive(&inputs)
    }

    fn check(&self) -> Result<(), SetupError> {
        for a in 0..V::DIM {
            let (lo, hi) = (self.domain_lo.get(a), self.domain_hi.get(a));
            if !(hi > lo && lo.is_finite() && hi.is_finite()) {
                return Err(SetupError::InvalidParameter {
                    field: "domain",
                    value: hi - lo,
                    allowed: "a box with upper corner above the lower one on every axis",
                });
            }
        }
        for (field, shape) in
            self.fluid.iter().map(|s| ("fluid", s)).chain(self.obstacles.iter().map(|s| ("obstacles", s)))
        {
            if let Shape::Mesh(surface) = shape {
                if surface.dimension != V::DIM {
                    return Err(SetupError::InvalidParameter {
                        field,
                        value: surface.dimension as f32,
                        allowed: "a surface of the scene's dimension: a polygon in 2D, a triangle mesh in 3D",
                    });
                }
            }
        }
        if !(self.gravity_ramp >= 0.0 && self.gravity_ramp.is_finite()) {
            return Err(SetupError::InvalidParameter {
                field: "gravity_ramp",
                value: self.gravity_ramp as f32,
                allowed: "a duration ≥ 0 in seconds",
            });
        }
        if let Some(tension) = self.surface_tension {
            if !(tension.sigma >= 0.0 && tension.sigma.is_finite()) {
                return Err(SetupError::InvalidParameter {
                    field: "surface_tension",
                    value: tension.sigma,
                    allowed: "a surface tension ≥ 0 in N/m (water: 0.0728)",
                });
            }
            if !(tension.adhesion >= 0.0 && tension.adhesion.is_finite()) {
                return Err(SetupError::InvalidParameter {
                    field: "adhesion",
                    value: tension.adhesion,
                    allowed: "Akinci's adhesion coefficient β ≥ 0",
                });
            }
            if tension.sigma > 0.0
                && tension.model == crate::solver::SurfaceTensionModel::Csf
                && self.support_ratio < CSF_MIN_SUPPORT_RATIO
            {
                return Err(SetupError::InvalidParameter {
                    field: "support_ratio",
                    value: self.support_ratio,
                    allowed: "at least 2.5 spacings (3 recommended) with CSF surface tension: with fewer a surface particle has too few neighbours along the surface and its curvature is too noisy to be stable",
                });
            }
        }
        if !(self.restitution >= 0.0 && self.restitution <= 1.0) {
            return Err(SetupError::InvalidParameter {
                field: "restitution",
                value: self.restitution,
                allowed: "between 0 and 1",
            });
        }
        for a in (0..V::DIM).filter(|&a| self.periodic[a]) {
            let cells = (self.domain_hi.get(a) - self.domain_lo.get(a)) / self.spacing;
            if (cells - cells.round()).abs() > 1e-3 * cells.max(1.0) {
                return Err(SetupError::InvalidParameter {
                    field: "periodic",
                    value: cells,
                    allowed:
                        "a periodic axis whose length is a whole number of particle spacings (so the lattice tiles it)",
                });
            }
        }
        let mut volume = 0.0f64;
        for (index, shape) in self.fluid.iter().enumerate() {
            let (lo, hi) = shape.bounds();
            let inside = (0..V::DIM).all(|a| {
                lo.get(a) >= self.domain_lo.get(a) && hi.get(a) <= self.domain_hi.get(a) && lo.get(a) <= hi.get(a)
            });
            if !inside {
                return Err(SetupError::FluidOutsideDomain {
                    index,
                    lo: lo.to_xyz(),
                    hi: hi.to_xyz(),
                    domain_lo: self.domain_lo.to_xyz(),
                    domain_hi: self.domain_hi.to_xyz(),
                });
            }
            volume += (0..V::DIM).map(|a| (hi.get(a) - lo.get(a)) as f64).product::<f64>();
        }
        let estimate = volume / (self.spacing as f64).powi(V::DIM as i32);
        if estimate > MAX_PARTICLES as f64 {
            return Err(SetupError::TooManyParticles { count: estimate as u64, limit: MAX_PARTICLES });
        }
        Ok(())
    }

    /// Samples the particles and assembles the world.
    pub fn build(&self) -> Result<World<V>, SetupError> {
        let params = self.parameters()?;
        self.check()?;
        let dx = self.spacing;
        let h = params.support_radius;
        let layers = (h / dx).ceil() as usize;
        let thickness = layers as f32 * dx;
        let mut positions = Vec::new();
        // A lattice point on the common face of two touching regions belongs to the first; one
        // inside both (deeper than this) is an overlap.
        let on_face = 1e-3 * dx;
        for (index, shape) in self.fluid.iter().enumerate() {
            let earlier = &self.fluid[..index];
            let (lo, hi) = shape.bounds();
            let mut overlap = None;
            positions.extend(lattice_points(self.domain_lo, dx, lo, hi, |p| {
                if shape.signed_distance(p) > on_face {
                    return false;
                }
                if let Some(other) = earlier.iter().position(|s| s.signed_distance(p) <= on_face) {
                    if earlier[other].signed_distance(p) < -on_face && shape.signed_distance(p) < -on_face {
                        overlap.get_or_insert(other);
                    }
                    return false;
                }
                self.obstacles.iter().all(|s| !s.contains(p))
            }));
            if let Some(other) = overlap {
                return Err(SetupError::OverlappingFluid { first: other, second: index });
            }
        }
        if positions.is_empty() {
            return Err(SetupError::NoFluid { spacing: dx });
        }
        let mut boundary = BoundaryParticles::default();
        if self.boundary == BoundaryModel::Particles {
            // No walls on periodic faces: the shell is cut to the period along those axes.
            let (lo, hi, periodic) = (self.domain_lo, self.domain_hi, self.periodic);
            let walls = sample_container_walls(lo, hi, dx, layers)
                .into_iter()
                .filter(|p| (0..V::DIM).all(|a| !periodic[a] || (p.get(a) >= lo.get(a) && p.get(a) < hi.get(a))));
            // The container's solid is everything outside the box.
            let inside = Shape::Box { lo, hi };
            boundary.extend(walls, params.mass, |p| -inside.signed_distance(p));
            for (k, p) in boundary.position.iter().enumerate() {
                for &(axis, upper, velocity) in &self.moving_walls {
                    let beyond = if upper { p.get(axis) > hi.get(axis) } else { p.get(axis) < lo.get(axis) };
                    if axis < V::DIM && beyond {
                        boundary.velocity[k] = velocity;
                    }
                }
            }
        }
        for shape in &self.obstacles {
            boundary
                .extend(sample_solid(shape, self.domain_lo, dx, thickness), params.mass, |p| shape.signed_distance(p));
        }
        let mut options = match self.solver {
            SolverChoice::Stable => Muller2003Options::stable(&params),
            SolverChoice::SeedExact { stiffness, viscosity } => Muller2003Options::seed_exact(stiffness, viscosity),
            SolverChoice::Custom(options) => options,
        };
        let mut time_step = self.time_step.unwrap_or_else(|| {
            let typical = 0.2 * h / options.equation_of_state.sound_speed(params.rest_density).max(1e-6);
            // DFSPH: half a particle spacing per step at the fastest particle, as SPlisHSPlasH
            // (CFL factor 0.5 of the particle diameter); the Müller solver's 0.2 h/(c + |v|).
            let cfl = if matches!(self.method, Method::Dfsph(_)) { DFSPH_CFL } else { 0.2 };
            TimeStep::Adaptive { cfl, min: 1e-4 * typical, max: 0.01 }
        });
        let dfsph = match self.method {
            Method::Muller2003 => None,
            Method::Dfsph(dfsph_options) => {
                // The Müller solver supplies the densities and the non-pressure forces only.
                options.equation_of_state = EquationOfState::Linear { stiffness: 0.0 };
                options.clamp_negative_pressure = false;
                options.artificial_viscosity = 0.0;
                if let TimeStep::Adaptive { max, .. } = &mut time_step {
                    *max = max.min(DFSPH_MAX_STEP);
                }
                Some(Dfsph::new(&params, dfsph_options))
            }
        };
        let solver = Muller2003::new(&params, options);
        let walls = BoxWalls { lo: self.domain_lo, hi: self.domain_hi, restitution: self.restitution };
        let margin = V::splat(thickness + h);
        let fluid = Fluid::new(positions, params.mass, params.rest_density);
        let mut world = World::new(
            fluid,
            boundary,
            params,
            solver,
            self.gravity,
            time_step,
            Some(walls),
            self.domain_lo - margin,
            self.domain_hi + margin,
        )?;
        world.gravity_ramp = self.gravity_ramp;
        world.dfsph = dfsph;
        if let Some(options) = self.surface_tension {
            let h = params.support_radius;
            let tension = crate::with_kernel_pair!(params.kernel, h, params.dimension, |k| {
                crate::solver::SurfaceTension::new(options, &k, &params)
            });
            // The adaptive rule holds the step below the capillary limit; a fixed one must be.
            if let TimeStep::Fixed(dt) = time_step {
                if dt > tension.step_limit(h, params.rest_density) {
                    return Err(SetupError::InvalidParameter {
                        field: "time_step",
                        value: dt,
                        allowed: "with surface tension at most the capillary limit 0.25·√(ρ0·(h/2)³/(2πσ)) s (`eddy params` prints it), or an adaptive step",
                    });
                }
            }
            world.surface_tension = Some(tension);
        }
        if self.periodic.iter().take(V::DIM).any(|&p| p) {
            world = world.with_periodic(self.periodic, self.domain_lo, self.domain_hi)?;
        }
        let skin = self.neighbor_skin.unwrap_or(match self.method {
            Method::Dfsph(_) => 0.0,
            _ => crate::world::DEFAULT_SKIN,
        });
        if skin != world.skin() {
            world = world.with_skin(skin)?;
        }
        Ok(world)
    }
}
