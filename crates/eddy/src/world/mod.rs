//! The simulated world and its step loop.
//!
//! A step is a short list of phases ([`World::step`]): neighbours (re-sort and rebuild the lists
//! when they are stale), density (the kernel sums, then the pressure solver's set-up), the
//! solver's work on the last step's velocities, the accelerations before the step size is
//! chosen (the solver's pair pass with the non-pressure forces' terms, then surface tension,
//! adhesion and the shifting gradient), and [`World::advance`]: the step size, the pressure
//! solve that needs it, the move and the checks.

mod advance;
mod state;

pub use state::WorldState;

pub(crate) use advance::{Maxima, Moved};

use std::time::{Duration, Instant};

use rayon::prelude::*;

use crate::bodies::{BodyState, Coupling};
use crate::boundary::{BoundaryParticles, BoxWalls};
use crate::context::StepContext;
use crate::density::DensityPass;
use crate::emitters::{Emitter, Flow, Openings, Sink, Zone};
use crate::error::{SetupError, SimError};
use crate::fluid::Fluid;
use crate::forces::Forces;
use crate::loads::{Load, LoadSum};
use crate::neighbors::{reorder, Grid, NeighborSearch, Neighborhoods, Periodicity};
use crate::params::{Parameters, DEFAULT_SKIN};
use crate::solver::{PressureSolver, SolverReport};
use crate::vector::Vector;

/// The largest displacement per step, in support radii, before the run is stopped as a CFL
/// violation.
pub const MAX_DISPLACEMENT: f32 = 0.5;

/// Wall-clock time spent in each phase of the step, summed over all steps.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PhaseTimes {
    /// Grid sort and reordering of the particle arrays.
    pub neighbor_search: Duration,
    /// Density and pressure (with the neighbour lists), and under DFSPH the pairs' gradients
    /// and the solvers' factors.
    pub density: Duration,
    /// Forces and accelerations.
    pub forces: Duration,
    /// Time step choice, integration, walls and checks.
    pub integration: Duration,
    /// DFSPH's two pressure solvers (zero for the weakly compressible solver, whose pressure is
    /// in `density` and `forces`).
    pub pressure_solve: Duration,
}

impl PhaseTimes {
    /// Sum of all phases.
    pub fn total(&self) -> Duration {
        self.neighbor_search + self.density + self.forces + self.integration + self.pressure_solve
    }
}

/// What one step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepReport {
    /// Number of the step just taken (1 for the first).
    pub step: u64,
    /// Simulated time after the step (s).
    pub time: f64,
    /// The step size (s).
    pub dt: f32,
    /// Largest speed after the step (m/s).
    pub max_speed: f32,
    /// Largest acceleration of the step (m/s²).
    pub max_acceleration: f32,
    /// Largest (ρ − ρ0)/ρ0 (of the kernel sums at the step's start).
    pub max_density_error: f32,
    /// The 99th percentile of the same over the particles, as the upper edge of its bin of
    /// the step's histogram (eight bins per octave); 0 where fewer than 1 % are compressed by
    /// more than 2⁻²⁰.
    pub p99_density_error: f32,
    /// Mean over particles of max(ρ − ρ0, 0)/ρ0.
    pub mean_density_error: f32,
    /// Particles pushed back by the box walls in this step.
    pub wall_contacts: usize,
    /// Fluid–fluid pairs evaluated: those of the neighbour lists, within the support radius
    /// plus the skin (self pairs included).
    pub fluid_pairs: usize,
    /// Fluid–boundary pairs evaluated (within the support radius plus the skin).
    pub boundary_pairs: usize,
    /// Whether this step rebuilt the neighbour lists.
    pub rebuilt: bool,
    /// The DFSPH solvers' iterations and errors (`None` for the weakly compressible solver).
    pub pressure_solver: Option<SolverReport>,
    /// Particles outside the neighbour grid's box (clamped into its border cells).
    pub outside_grid: usize,
}

/// A fluid, its boundary, and everything needed to advance it.
#[derive(Debug)]
pub struct World<V: Vector> {
    /// The fluid particles.
    pub fluid: Fluid<V>,
    /// The static boundary particles.
    pub boundary: BoundaryParticles<V>,
    /// The derived parameters.
    pub params: Parameters,
    /// The pressure solver.
    pub solver: PressureSolver<V>,
    /// The non-pressure forces.
    pub forces: Forces<V>,
    /// Gravity (m/s²).
    pub gravity: V,
    /// Gravity is ramped up smoothly over this many seconds, g(t) = g·½(sin(π(t/T − ½)) + 1)
    /// (as PySPH's hydrostatic tank after Adami et al. 2012), so that a fluid at rest settles
    /// without an acoustic jolt; 0 = full gravity from the start.
    pub gravity_ramp: f64,
    /// Müller's box walls, if the container has them; `None` means open sides, and a particle
    /// leaving the grid's box stops the run.
    pub walls: Option<BoxWalls<V>>,
    /// Steps whose neighbour lists were rebuilt.
    pub rebuilds: u64,
    /// Simulated time (s).
    pub time: f64,
    /// Steps taken.
    pub step: u64,
    /// Time per phase, summed over the steps.
    pub timings: PhaseTimes,
    grid: Grid<V>,
    boundary_grid: Grid<V>,
    grid_lo: V,
    grid_hi: V,
    images: Periodicity<V>,
    neighborhoods: Neighborhoods,
    /// Positions at the last list build (in the current particle order); `None` = no lists yet.
    reference: Option<Vec<V>>,
    /// Time of this step's pressure solve inside [`World::advance`], for [`PhaseTimes`].
    correction_time: Duration,
    scratch_vectors: Vec<V>,
    scratch_ids: Vec<u32>,
    /// Per particle, whether it is a ghost: a copy of another rank's particle in a
    /// domain-decomposed run ([`crate::distributed`]), moved with the others but left out of
    /// every reduction. Empty in one process; on a rank of a split run, one flag per particle.
    pub(crate) ghost: Vec<bool>,
    /// The fluid's loads on each solid at the last step; `None` unless [`World::measure_loads`]
    /// turned them on.
    loads: Option<Vec<Load>>,
    /// The loads' exact sums of this step (this rank's share until the halo adds the others').
    load_sums: Vec<LoadSum>,
    /// The rigid bodies and their engine, if the scene has bodies.
    bodies: Option<Box<Coupling<V>>>,
    /// The emitters and sinks, if the scene has any.
    openings: Option<Openings<V>>,
    /// This step's held zones of the emitters.
    zones: Vec<Zone<V>>,
    /// Per particle, whether a sink removes it this step (reused from step to step).
    sunk: Vec<bool>,
}

/// The points where a domain-decomposed step talks to the other ranks; the single-process step
/// uses [`Alone`], which does nothing.
pub(crate) trait Halo<V: Vector> {
    /// Whether the world is a rank's part of a split run, whose ghost mask
    /// ([`World::ghost`]) covers every particle, even when it holds none yet.
    const SPLIT: bool;
    /// The neighbours phase: decides (with every rank) whether the lists are stale and
    /// rebuilds them, or brings the ghosts up to date. Returns whether the lists were rebuilt.
    fn neighbors(&mut self, world: &mut World<V>) -> Result<bool, SimError>;
    /// The step's maxima over every rank, from this rank's.
    fn maxima(&mut self, local: Maxima) -> Result<Maxima, SimError>;
    /// The move's counts and extrema over every rank, from this rank's.
    fn moved(&mut self, local: Moved) -> Result<Moved, SimError>;
    /// The owners' values of a per-particle field into their ghosts (DFSPH's warm-started π).
    fn ghost_scalars(&mut self, values: &mut [f32]) -> Result<(), SimError>;
    /// The owners' values of a per-particle vector field into their ghosts (DFSPH's predicted
    /// velocities).
    fn ghost_vectors(&mut self, values: &mut [V]) -> Result<(), SimError>;
    /// The sums, maximum and count over every rank, from this rank's.
    fn totals(&mut self, local: Totals) -> Result<Totals, SimError>;
    /// One Jacobi iteration's exchange: the owners' `next` values into their ghosts, and the
    /// error totals over every rank from this rank's.
    fn iteration(&mut self, next: &mut [f32], local: Totals) -> Result<Totals, SimError>;
    /// The fluid's loads on the solids over every rank, from this rank's share (exact sums:
    /// the one-process loads, bit for bit).
    fn loads(&mut self, local: &mut [LoadSum]) -> Result<(), SimError>;
    /// Counts summed over every rank, from this rank's (of its owned particles: the ones the
    /// sinks removed, those a density solve left above its peak tolerance).
    fn sums<const N: usize>(&mut self, local: [u64; N]) -> Result<[u64; N], SimError>;
    /// Whether this rank keeps a particle an emitter creates in linear grid cell `cell`: every
    /// rank creates every layer, and the particle is kept by exactly one of them.
    fn keeps_created(&self, cell: usize) -> bool;
    /// The emitters and sinks changed the particles: those flagged in `removed` (over the
    /// slots before, or empty when none was) are gone, and the slots from `kept` on are new.
    fn changed(&mut self, removed: &[bool], ids: &[u32], kept: usize);
}

/// A sum over particles, their largest value and their count: what the DFSPH solvers reduce
/// over the ranks (the error's sum, its peak, the owned particles).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Totals {
    pub sum: f64,
    pub peak: f32,
    pub count: usize,
}

/// What a step's solver needs of the other ranks: the halo, and which particles are ghosts
/// (empty when none are).
pub(crate) struct Peers<'a, H> {
    pub halo: &'a mut H,
    pub ghost: &'a [bool],
}

impl<H> Peers<'_, H> {
    /// Whether particle `k` is a ghost.
    #[inline(always)]
    pub fn is_ghost(&self, k: usize) -> bool {
        !self.ghost.is_empty() && self.ghost[k]
    }

    /// The particles this rank owns, of `n`.
    pub fn owned(&self, n: usize) -> usize {
        if self.ghost.is_empty() {
            n
        } else {
            self.ghost.iter().filter(|&&g| !g).count()
        }
    }
}

/// The halo of a world that is the whole run.
pub(crate) struct Alone;

impl<V: Vector> Halo<V> for Alone {
    const SPLIT: bool = false;
    #[inline(always)]
    fn neighbors(&mut self, world: &mut World<V>) -> Result<bool, SimError> {
        Ok(world.update_neighbors())
    }
    #[inline(always)]
    fn maxima(&mut self, local: Maxima) -> Result<Maxima, SimError> {
        Ok(local)
    }
    #[inline(always)]
    fn moved(&mut self, local: Moved) -> Result<Moved, SimError> {
        Ok(local)
    }
    #[inline(always)]
    fn ghost_scalars(&mut self, _: &mut [f32]) -> Result<(), SimError> {
        Ok(())
    }
    #[inline(always)]
    fn ghost_vectors(&mut self, _: &mut [V]) -> Result<(), SimError> {
        Ok(())
    }
    #[inline(always)]
    fn totals(&mut self, local: Totals) -> Result<Totals, SimError> {
        Ok(local)
    }
    #[inline(always)]
    fn iteration(&mut self, _: &mut [f32], local: Totals) -> Result<Totals, SimError> {
        Ok(local)
    }
    #[inline(always)]
    fn loads(&mut self, _: &mut [LoadSum]) -> Result<(), SimError> {
        Ok(())
    }
    fn sums<const N: usize>(&mut self, local: [u64; N]) -> Result<[u64; N], SimError> {
        Ok(local)
    }
    fn keeps_created(&self, _: usize) -> bool {
        true
    }
    fn changed(&mut self, _: &[bool], _: &[u32], _: usize) {}
}

/// What a world is assembled from (by [`crate::Scene::build`]).
#[derive(Debug)]
pub(crate) struct WorldParts<V: Vector> {
    pub fluid: Fluid<V>,
    pub boundary: BoundaryParticles<V>,
    pub params: Parameters,
    pub gravity: V,
    pub gravity_ramp: f64,
    pub walls: Option<BoxWalls<V>>,
    /// The neighbour grid's box (the domain with a margin).
    pub grid_box: (V, V),
    /// The domain, whose period the periodic axes take.
    pub domain: (V, V),
    /// Periodic axes.
    pub periodic: [bool; 3],
}

impl<V: Vector> World<V> {
    /// Assembles a world: the grids for the search radius h·(1 + skin), along periodic axes
    /// exactly the domain (the box walls then act only along the others, and the positions are
    /// wrapped into the domain), and the boundary sorted into its static grid once.
    pub(crate) fn new(parts: WorldParts<V>) -> Result<Self, SetupError> {
        let WorldParts {
            mut fluid,
            mut boundary,
            params,
            gravity,
            gravity_ramp,
            mut walls,
            grid_box,
            domain,
            periodic,
        } = parts;
        let (mut grid_lo, mut grid_hi) = grid_box;
        let periodic_any = periodic.iter().take(V::DIM).any(|&p| p);
        let mut images = Periodicity::none();
        if periodic_any {
            for a in (0..V::DIM).filter(|&a| periodic[a]) {
                grid_lo.set(a, domain.0.get(a));
                grid_hi.set(a, domain.1.get(a));
                if let Some(walls) = &mut walls {
                    walls.lo.set(a, f32::NEG_INFINITY);
                    walls.hi.set(a, f32::INFINITY);
                }
            }
            images = Periodicity::new(domain.0, domain.1, periodic);
            for x in &mut fluid.position {
                *x = images.wrap(*x);
            }
        }
        let h = params.support_radius;
        let radius = h * (1.0 + params.neighbor_skin);
        // The boundary's order: a stable counting sort along the grid of the default search
        // radius without periodic axes, then along each grid that differs from it (the periodic
        // one, the run's own radius). Its sums' rounding depends on this order, and every
        // validated result was computed in it.
        let mut boundary_grid = Grid::periodic(grid_box.0, grid_box.1, h * (1.0 + DEFAULT_SKIN), [false; 3])?;
        sort_boundary(&mut boundary, &mut boundary_grid);
        if periodic_any {
            boundary_grid = Grid::periodic(grid_lo, grid_hi, h * (1.0 + DEFAULT_SKIN), periodic)?;
            sort_boundary(&mut boundary, &mut boundary_grid);
        }
        if params.neighbor_skin != DEFAULT_SKIN {
            boundary_grid = Grid::periodic(grid_lo, grid_hi, radius, periodic)?;
            sort_boundary(&mut boundary, &mut boundary_grid);
        }
        boundary_grid.bind(&boundary.position);
        let grid = Grid::periodic(grid_lo, grid_hi, radius, periodic)?;
        Ok(Self {
            solver: PressureSolver::new(&params),
            forces: Forces::new(&params),
            fluid,
            boundary,
            params,
            gravity,
            gravity_ramp,
            walls,
            rebuilds: 0,
            time: 0.0,
            step: 0,
            timings: PhaseTimes::default(),
            grid,
            boundary_grid,
            grid_lo,
            grid_hi,
            images,
            neighborhoods: Neighborhoods::default(),
            reference: None,
            correction_time: Duration::ZERO,
            scratch_vectors: Vec::new(),
            scratch_ids: Vec::new(),
            ghost: Vec::new(),
            loads: None,
            load_sums: Vec::new(),
            bodies: None,
            openings: None,
            zones: Vec::new(),
            sunk: Vec::new(),
        })
    }

    /// The periodic axes and their periods.
    pub fn periodicity(&self) -> Periodicity<V> {
        self.images
    }

    /// The Verlet skin of the neighbour lists (fraction of the support radius): they hold every
    /// pair closer than h·(1 + skin), and they are rebuilt (with the particles re-sorted along
    /// the grid) only when some particle has moved half the skin since the last build.
    pub fn skin(&self) -> f32 {
        self.params.neighbor_skin
    }

    /// The neighbour lists of the last step (fluid and boundary neighbours of each particle).
    pub fn neighborhoods(&self) -> &Neighborhoods {
        &self.neighborhoods
    }

    /// Advances the world by one time step, in the current rayon pool.
    ///
    /// The step is compiled once, in this crate, for each dimension ([`step_2d`],
    /// [`step_3d`]): every program that steps a world (the CLI, the benchmark harness, the
    /// Python module) runs the same machine code, instead of an instantiation of its own whose
    /// inlining differs (BENCHMARKS.md, "Driving eddy from Python").
    #[inline]
    pub fn step(&mut self) -> Result<StepReport, SimError> {
        if let Some(world) = (self as &mut dyn std::any::Any).downcast_mut::<World<glam::Vec2>>() {
            return step_2d(world);
        }
        if let Some(world) = (self as &mut dyn std::any::Any).downcast_mut::<World<glam::Vec3A>>() {
            return step_3d(world);
        }
        self.step_here()
    }

    /// The step, instantiated where it is called.
    fn step_here(&mut self) -> Result<StepReport, SimError> {
        let report = self.step_with(&mut Alone)?;
        self.end_step(report.dt, &mut Alone)?;
        Ok(report)
    }

    /// The step's phases, talking to the other ranks through `halo`.
    #[inline(always)]
    pub(crate) fn step_with<H: Halo<V>>(&mut self, halo: &mut H) -> Result<StepReport, SimError> {
        let start = Instant::now();
        let rebuilt = halo.neighbors(self)?;
        let sorted = Instant::now();
        let gravity = self.current_gravity();
        self.density(rebuilt, gravity);
        let densities = Instant::now();
        let mut solver_report = self.solver.begin(&mut self.fluid, &mut Peers { halo, ghost: &self.ghost })?;
        let begun = Instant::now();
        self.accelerations(gravity);
        let forces = Instant::now();
        let report =
            self.advance(&mut solver_report, halo).map(|r| StepReport { rebuilt, pressure_solver: solver_report, ..r });
        let report = match report {
            Ok(report) if self.loads.is_some() => {
                // The whole run's loads (every rank's share), then the bodies move with them.
                halo.loads(&mut self.load_sums)?;
                if let Some(loads) = &mut self.loads {
                    loads.clear();
                    loads.extend(self.load_sums.iter().map(LoadSum::load));
                }
                Ok(report)
            }
            other => other,
        };
        if let (Ok(report), Some(bodies)) = (&report, &mut self.bodies) {
            bodies.step(report.dt, gravity, self.loads.as_deref().unwrap_or_default(), &mut self.boundary);
        }
        let done = Instant::now();
        let correction = std::mem::take(&mut self.correction_time);
        self.timings.neighbor_search += sorted - start;
        self.timings.density += densities - sorted;
        self.timings.forces += forces - begun;
        self.timings.integration += (done - forces).saturating_sub(correction);
        self.timings.pressure_solve += (begun - densities) + correction;
        report
    }

    /// The step's end with emitters or sinks, after [`World::step_with`]: the sinks' particles
    /// removed and the emitters' due layers created ([`World::exchange`]).
    #[inline(always)]
    pub(crate) fn end_step<H: Halo<V>>(&mut self, dt: f32, halo: &mut H) -> Result<(), SimError> {
        if self.openings.is_some() {
            let start = Instant::now();
            self.exchange(dt, halo)?;
            self.timings.integration += start.elapsed();
        }
        Ok(())
    }

    /// The neighbours phase: when the lists are stale, the fluid is re-sorted along the grid and
    /// the positions of this build are kept. Returns whether the lists are rebuilt this step.
    fn update_neighbors(&mut self) -> bool {
        let rebuild = self.lists_stale();
        if rebuild {
            self.sort_for_rebuild();
        }
        rebuild
    }

    /// The fluid sorted along the grid for a rebuild of the lists, and the positions of this
    /// build kept.
    pub(crate) fn sort_for_rebuild(&mut self) {
        self.sort_fluid();
        if let Some(bodies) = &mut self.bodies {
            // The bodies' particles have moved: the boundary is sorted along its grid anew, by
            // (cell, the slot each particle was built in).
            bodies.sort_to_built(&mut self.boundary);
            sort_boundary(&mut self.boundary, &mut self.boundary_grid);
            bodies.resorted(self.boundary_grid.order());
            self.boundary_grid.bind(&self.boundary.position);
            bodies.rebuilt(&self.boundary);
        }
        let mut reference = self.reference.take().unwrap_or_default();
        reference.clear();
        reference.extend_from_slice(&self.fluid.position);
        self.reference = Some(reference);
        self.rebuilds += 1;
    }

    /// Replaces the boundary with `boundary`, a part of the world's own in its order (what a
    /// rank of a split run holds): the counting sort along the boundary grid keeps a part of a
    /// sorted sequence in its order, so each fluid particle meets its boundary neighbours in
    /// the order it would meet them in the whole. The next list build uses it. False (and the
    /// boundary unchanged) if `boundary` was not in the grid's order.
    pub(crate) fn set_boundary(&mut self, boundary: BoundaryParticles<V>) -> bool {
        self.boundary_grid.sort(&boundary.position);
        if self.boundary_grid.order().iter().enumerate().any(|(k, &o)| o as usize != k) {
            self.boundary_grid.sort(&self.boundary.position);
            return false;
        }
        self.boundary_grid.bind(&boundary.position);
        self.boundary = boundary;
        true
    }

    /// Per boundary slot, the slot it was built in, in a world with rigid bodies.
    pub(crate) fn bodies_built_slots(&self) -> Option<&[u32]> {
        self.bodies.as_ref().map(|b| b.built_slots())
    }

    /// What a split run's checkpoint keeps of the bodies: the engine and the particles'
    /// reference, the same on every rank, without the boundary's order (no rank holds the
    /// whole boundary; a restore sorts it by (cell, built slot), as every list build does).
    pub(crate) fn split_bodies_state(&self) -> Option<crate::bodies::BodiesState<V>> {
        self.bodies.as_ref().map(|b| b.state_without_order())
    }

    /// Puts the bodies' particles where the bodies' poses put them.
    pub(crate) fn place_bodies(&mut self) {
        if let Some(bodies) = &self.bodies {
            bodies.place(&mut self.boundary);
        }
    }

    /// The rigid bodies' coupling, if any (for a split run's exchanges).
    pub(crate) fn coupling_mut(&mut self) -> Option<&mut Coupling<V>> {
        self.bodies.as_deref_mut()
    }

    /// Replaces the boundary with `boundary`, a rank's part of a world with rigid bodies
    /// (every body particle among it), whose particles were built in slots `built`: put in the
    /// built order and sorted along the grid, by (cell, built slot), as every list build sorts
    /// the whole boundary, so each fluid particle meets its boundary neighbours in the order it
    /// would meet them in the whole.
    pub(crate) fn set_boundary_with_bodies(&mut self, boundary: BoundaryParticles<V>, built: Vec<u32>) {
        self.boundary = boundary;
        if let Some(bodies) = &mut self.bodies {
            bodies.set_built_slots(built);
            bodies.sort_to_built(&mut self.boundary);
            sort_boundary(&mut self.boundary, &mut self.boundary_grid);
            bodies.resorted(self.boundary_grid.order());
        }
        self.boundary_grid.bind(&self.boundary.position);
    }

    /// The fluid's grid (its geometry is the run's, on every rank).
    pub(crate) fn grid(&self) -> &Grid<V> {
        &self.grid
    }

    /// The density phase: the kernel sums (the lists rebuilt in the same scan when `rebuilt`),
    /// then the solver's densities and set-up.
    fn density(&mut self, rebuilt: bool, gravity: V) {
        let from_grid = self.solver.pairs_from_grid(&self.params, &self.forces);
        let pass = DensityPass {
            params: &self.params,
            boundary: &self.boundary,
            images: &self.images,
            search: rebuilt.then_some(Self::search(&self.grid, &self.boundary_grid, &self.params)),
            fluid_pairs: !from_grid,
        };
        pass.kernel_sums(&mut self.fluid, &mut self.neighborhoods);
        let (ctx, fluid, solver, _) = self.split(gravity);
        solver.density(&ctx, fluid, from_grid);
    }

    /// The accelerations before the step size is chosen: the solver's pass over the pairs (its
    /// pressure force, if explicit, with the viscous and XSPH terms and gravity), then surface
    /// tension, adhesion and the shifting gradient.
    fn accelerations(&mut self, gravity: V) {
        let mut sums = std::mem::take(&mut self.load_sums);
        let measured = self.loads.is_some();
        let ghost = std::mem::take(&mut self.ghost);
        let (ctx, fluid, solver, forces) = self.split(gravity);
        solver.forces(&ctx, fluid, forces, measured.then_some((ghost.as_slice(), &mut sums)));
        forces.add(&ctx, fluid);
        self.ghost = ghost;
        self.load_sums = sums;
    }

    /// The loads a solver sums after its pressure solve (DFSPH's), over the step of `dt` about
    /// to be moved.
    fn solver_loads(&mut self, dt: f32) {
        let gravity = self.current_gravity();
        let mut sums = std::mem::take(&mut self.load_sums);
        let ghost = std::mem::take(&mut self.ghost);
        let (ctx, fluid, solver, forces) = self.split(gravity);
        solver.loads(&ctx, fluid, forces, (ghost.as_slice(), &mut sums), dt);
        self.ghost = ghost;
        self.load_sums = sums;
    }

    /// Measures the fluid's loads on the solids at every step from now on (or stops): the
    /// container's walls, each obstacle and each body ([`World::loads`]).
    /// A world with rigid bodies always measures them (they move with them).
    pub fn measure_loads(&mut self, on: bool) -> Result<(), SetupError> {
        if !on {
            if self.bodies.is_none() {
                self.loads = None;
            }
            return Ok(());
        }
        let solids = self.boundary.solid.iter().max().map_or(1, |&s| s as usize + 1);
        self.loads = Some(vec![Load::default(); solids]);
        self.load_sums = vec![LoadSum::default(); solids];
        Ok(())
    }

    /// The fluid's loads on each solid at the last step — index [`crate::boundary::CONTAINER`]
    /// the container's walls, `k + 1` the scene's obstacle `k`, then the bodies — from the
    /// pressures and velocities the step's forces were computed from; `None` unless turned on
    /// ([`World::measure_loads`]). In a split run, the whole run's (every rank's share added
    /// exactly: the one-process loads).
    pub fn loads(&self) -> Option<&[Load]> {
        self.loads.as_deref()
    }

    /// Couples `bodies` to the world: their samples are the boundary particles of solids
    /// `first`, `first + 1`, … (with [`BoundaryParticles::point`] set); `fixed` are the
    /// colliders of the container's walls and the obstacles they meet.
    pub(crate) fn couple_bodies(
        &mut self,
        bodies: &[crate::bodies::Body<V>],
        fixed: &[crate::bodies::engine::ColliderShape],
        first: u32,
    ) -> Result<(), SetupError> {
        if bodies.is_empty() {
            return Ok(());
        }
        self.measure_loads(true)?;
        self.bodies = Some(Box::new(Coupling::new(bodies, fixed, first, &self.boundary, self.images)));
        Ok(())
    }

    /// What each rigid body is doing (empty without bodies): its pose, motion and the fluid's
    /// last load on it.
    pub fn bodies(&self) -> Vec<BodyState> {
        self.bodies.as_ref().map(|b| b.states()).unwrap_or_default()
    }

    /// Each rigid body's surface where it is now (its shape's faces moved by its pose:
    /// [`crate::bodies::surface`]), for the `mesh` output; empty without bodies.
    pub fn body_surfaces(&self) -> Vec<crate::solid::SolidMesh> {
        self.bodies.as_ref().map(|b| b.surfaces()).unwrap_or_default()
    }

    /// Where `states` (one per body: a saved frame's centres of mass and orientations, as
    /// `bodies.csv` has them) put the bodies: their particles' positions, in the order of
    /// [`World::body_particles`], and their surfaces ([`World::body_surfaces`]). For drawing
    /// and meshing a saved run's frames afterwards; empty without bodies, and for too few
    /// states.
    pub fn bodies_at(&self, states: &[BodyState]) -> (Vec<V>, Vec<crate::solid::SolidMesh>) {
        match &self.bodies {
            Some(b) if states.len() >= self.bodies().len() => {
                let poses = b.poses_of(states);
                (b.positions_at(&poses, &self.boundary), b.surfaces_at(&poses))
            }
            _ => (Vec::new(), Vec::new()),
        }
    }

    /// The rigid bodies' particles as a frame ([`crate::io::particles`]), in the order they were
    /// sampled, with each one's body: positions and the rigid velocity v + ω × (x − c) they
    /// carry; their density is ρ0 and their pressure 0 (a body particle holds neither). Empty
    /// without bodies.
    pub fn body_particles(&self) -> (crate::io::particles::ParticleFrame, Vec<u32>) {
        let first = self.first_body_solid().unwrap_or(u32::MAX);
        let b = &self.boundary;
        let mut slots: Vec<usize> = (0..b.len()).filter(|&k| b.solid[k] >= first).collect();
        slots.sort_unstable_by_key(|&k| b.point[k]);
        let n = slots.len();
        let frame = crate::io::particles::ParticleFrame {
            dimension: V::DIM,
            time: self.time,
            position: slots.iter().map(|&k| b.position[k].to_xyz()).collect(),
            velocity: slots.iter().map(|&k| b.velocity[k].to_xyz()).collect(),
            density: vec![self.params.rest_density; n],
            pressure: vec![0.0; n],
        };
        (frame, slots.iter().map(|&k| b.solid[k] - first).collect())
    }

    /// The solid index ([`BoundaryParticles::solid`]) of rigid body 0, if there are bodies.
    pub fn first_body_solid(&self) -> Option<u32> {
        self.bodies.as_ref().map(|b| b.first)
    }

    /// Opens the world's emitters and sinks ([`crate::emitters`]): new particles take ids
    /// from the largest so far + 1; an emitter that starts at 0 creates its first layer now.
    pub(crate) fn open(&mut self, emitters: &[Emitter<V>], sinks: &[Sink<V>], domain: (V, V)) {
        let next_id = self.fluid.id.iter().max().map_or(0, |&id| id + 1);
        // Alone, the exchange reduces nothing and cannot fail.
        let _ = self.open_with(emitters, sinks, domain, next_id, &mut Alone);
    }

    /// [`World::open`] with the ids so far below `next_id`, talking to the other ranks through
    /// `halo` (a rank of a split run holds a part of the ids).
    pub(crate) fn open_with<H: Halo<V>>(
        &mut self,
        emitters: &[Emitter<V>],
        sinks: &[Sink<V>],
        domain: (V, V),
        next_id: u32,
        halo: &mut H,
    ) -> Result<(), SimError> {
        if emitters.is_empty() && sinks.is_empty() {
            return Ok(());
        }
        let p = &self.params;
        let constants = (p.spacing, p.support_radius, p.rest_density);
        self.openings = Some(Openings::new(emitters, sinks, domain, constants, next_id));
        self.exchange(0.0, halo)
    }

    /// The emitters (empty without).
    pub fn emitters(&self) -> Vec<&Emitter<V>> {
        self.openings.as_ref().map(Openings::emitters).unwrap_or_default()
    }

    /// Whether the domain's face on `axis` (the upper one if `upper`) is open (a sink).
    pub fn is_open(&self, axis: usize, upper: bool) -> bool {
        self.openings.as_ref().is_some_and(|o| o.is_open(axis, upper))
    }

    /// The emitters' and sinks' counts so far (`None` when the scene has neither).
    pub fn flow(&self) -> Option<Flow> {
        self.openings.as_ref().map(Openings::flow)
    }

    /// The end of a step of `dt` with emitters or sinks: the particles in a sink are removed,
    /// then the emitters' due layers created (at rest density and pressure 0, the solver's
    /// state cold); the neighbour lists are rebuilt at the next step when the particles changed.
    /// On a rank of a split run, the sinks remove its owned particles (a ghost goes at the next
    /// rebuild, with the other ghosts), the removals are counted over the ranks, and of each
    /// layer the rank keeps the particles of the cells it owns (`halo` says which).
    fn exchange<H: Halo<V>>(&mut self, dt: f32, halo: &mut H) -> Result<(), SimError> {
        let Some(openings) = &mut self.openings else { return Ok(()) };
        let n = self.fluid.len();
        let carried = self.solver.carried();
        // The solver's carried rows (in the sort's scratch, free between the sorts).
        let mut rows = std::mem::take(&mut self.scratch_ids);
        rows.clear();
        let mut removed = 0;
        let mut remove = std::mem::take(&mut self.sunk);
        let ghost = &self.ghost;
        if openings.has_sinks() {
            let o = &*openings;
            remove.resize(n, false);
            remove.par_iter_mut().zip(&self.fluid.position).enumerate().with_min_len(4096).for_each(|(k, (r, &x))| {
                *r = (ghost.is_empty() || !ghost[k]) && o.sinks(x);
            });
            removed = remove.iter().filter(|&&r| r).count();
        }
        // Every rank counts the run's removals.
        let run_removed = if openings.has_sinks() { halo.sums([removed as u64])?[0] as usize } else { 0 };
        openings.count_removed(run_removed);
        if removed > 0 {
            if carried > 0 {
                for k in (0..n).filter(|&k| !remove[k]) {
                    self.solver.carry(k, &mut rows);
                }
            }
            let fluid = &mut self.fluid;
            retain(&mut fluid.position, &remove);
            retain(&mut fluid.velocity, &remove);
            retain(&mut fluid.acceleration, &remove);
            retain(&mut fluid.density, &remove);
            retain(&mut fluid.pressure, &remove);
            retain(&mut fluid.id, &remove);
            if H::SPLIT {
                retain(&mut self.ghost, &remove);
            }
        }
        let kept = self.fluid.len();
        let fluid = &mut self.fluid;
        openings.emit(dt, self.time, &mut fluid.position, &mut fluid.velocity, &mut fluid.id);
        // This rank's share of the new particles, in their order.
        let (grid, mut m) = (&self.grid, kept);
        let dims = grid.dims();
        for k in kept..fluid.position.len() {
            let c = grid.cell_of(fluid.position[k]).0;
            if halo.keeps_created(c[0] + dims[0] * (c[1] + dims[1] * c[2])) {
                fluid.position.swap(m, k);
                fluid.velocity.swap(m, k);
                fluid.id.swap(m, k);
                m += 1;
            }
        }
        fluid.position.truncate(m);
        fluid.velocity.truncate(m);
        fluid.id.truncate(m);
        let created = m - kept;
        if created > 0 {
            fluid.acceleration.resize(m, V::ZERO);
            fluid.density.resize(m, openings.rest_density());
            fluid.pressure.resize(m, 0.0);
            if H::SPLIT {
                self.ghost.resize(m, false);
            }
        }
        if removed + created > 0 {
            if carried > 0 {
                if removed == 0 {
                    for k in 0..kept {
                        self.solver.carry(k, &mut rows);
                    }
                }
                // A new particle's row: the cold start of a particle the solver has no state for.
                for _ in kept..m {
                    self.solver.carry(usize::MAX, &mut rows);
                }
                self.solver.set_carried(rows.chunks_exact(carried));
            }
            halo.changed(if removed > 0 { &remove[..n] } else { &[] }, &self.fluid.id[kept..], kept);
        }
        if removed + created > 0 {
            // Rebuilt at the next step; on every rank of a split run, which votes on stale lists.
            self.reference = None;
        }
        self.scratch_ids = rows;
        self.sunk = remove;
        Ok(())
    }

    /// The step's context and the parts the passes write to.
    fn split(&mut self, gravity: V) -> (StepContext<'_, V>, &mut Fluid<V>, &mut PressureSolver<V>, &mut Forces<V>) {
        let ctx = StepContext {
            params: &self.params,
            boundary: &self.boundary,
            lists: &self.neighborhoods,
            images: &self.images,
            grid: &self.grid,
            gravity,
        };
        (ctx, &mut self.fluid, &mut self.solver, &mut self.forces)
    }

    /// Where a rebuild searches: the fluid's and the boundary's grids, within h·(1 + skin).
    fn search<'a>(grid: &'a Grid<V>, boundary_grid: &'a Grid<V>, params: &Parameters) -> NeighborSearch<'a, V> {
        NeighborSearch {
            fluid: grid,
            boundary: boundary_grid,
            radius: params.support_radius * (1.0 + params.neighbor_skin),
        }
    }

    /// Sorts the fluid along the grid and reorders its arrays (positions, velocities, ids) and
    /// the solver's per-particle state.
    fn sort_fluid(&mut self) {
        self.grid.sort(&self.fluid.position);
        let order = self.grid.order();
        reorder(&mut self.fluid.position, &mut self.scratch_vectors, order);
        reorder(&mut self.fluid.velocity, &mut self.scratch_vectors, order);
        reorder(&mut self.fluid.id, &mut self.scratch_ids, order);
        self.solver.reorder(order);
        self.grid.bind(&self.fluid.position);
    }

    /// Whether the neighbour lists must be rebuilt: none yet, a different particle count, or a
    /// particle that moved half the skin since the last build (then a pair that was farther
    /// apart than h·(1 + skin) may have come within h). Ghosts do not count: their owners do.
    pub(crate) fn lists_stale(&self) -> bool {
        let Some(reference) = &self.reference else { return true };
        let skin = self.params.neighbor_skin;
        if reference.len() != self.fluid.len() || skin == 0.0 {
            return true;
        }
        let limit = 0.5 * skin * self.params.support_radius;
        let images = self.images;
        let ghost = &self.ghost;
        let drift2 = reference
            .par_iter()
            .zip(self.fluid.position.par_iter())
            .enumerate()
            .with_min_len(4096)
            .map(|(k, (&a, &b))| {
                if !ghost.is_empty() && ghost[k] {
                    return 0.0;
                }
                images.min_image(b - a).length_squared()
            })
            .reduce(|| 0.0, f32::max);
        // A fluid–body pair within h needs the two drifts together under the skin.
        let body_drift = self.bodies.as_ref().map_or(0.0, |b| b.drift(&self.boundary));
        drift2.is_nan() || drift2 >= limit * limit || body_drift.is_nan() || body_drift >= limit
    }

    /// Gravity at the current time, with the ramp applied.
    pub fn current_gravity(&self) -> V {
        if self.time >= self.gravity_ramp {
            return self.gravity;
        }
        let phase = std::f64::consts::PI * (self.time / self.gravity_ramp - 0.5);
        self.gravity * (0.5 * (phase.sin() + 1.0)) as f32
    }

    /// Steps until the simulated time reaches `end` (s); returns the last report.
    pub fn run_until(&mut self, end: f64) -> Result<Option<StepReport>, SimError> {
        let mut last = None;
        while self.time < end {
            last = Some(self.step()?);
        }
        Ok(last)
    }

    /// Kinetic plus potential energy of the fluid (J).
    pub fn mechanical_energy(&self) -> f64 {
        self.fluid.kinetic_energy() + self.fluid.potential_energy(self.gravity)
    }
}

/// [`World::step`] of a 2D world, compiled here.
#[inline(never)]
pub fn step_2d(world: &mut World<glam::Vec2>) -> Result<StepReport, SimError> {
    world.step_here()
}

/// [`World::step`] of a 3D world, compiled here.
#[inline(never)]
pub fn step_3d(world: &mut World<glam::Vec3A>) -> Result<StepReport, SimError> {
    world.step_here()
}

/// Keeps the entries of `values` whose `remove` flag is false, in order.
pub(crate) fn retain<T>(values: &mut Vec<T>, remove: &[bool]) {
    let mut flags = remove.iter();
    values.retain(|_| !flags.next().copied().unwrap_or(false));
}

/// Sorts the boundary along `grid` and reorders its arrays.
fn sort_boundary<V: Vector>(boundary: &mut BoundaryParticles<V>, grid: &mut Grid<V>) {
    grid.sort(&boundary.position);
    boundary.reorder(grid.order());
}

#[cfg(test)]
mod tests;
