//! The simulated world and its step loop.

use std::time::{Duration, Instant};

use rayon::prelude::*;

use crate::boundary::{BoundaryParticles, BoxWalls};
use crate::error::{SimError, BLOW_UP_HINT};
use crate::fluid::Fluid;
use crate::neighbors::{reorder, Grid, Periodicity};
use crate::params::Parameters;
use crate::solver::muller2003::{NeighborSearch, Neighborhoods};
use crate::solver::{Dfsph, Muller2003, SolverReport, StepLimits, TimeStep};
use crate::vector::Vector;

/// A DFSPH density solve that stops above this mean density error (10 % of ρ0) has diverged.
pub const DIVERGED_DENSITY_ERROR: f32 = 0.1;

/// The default Verlet skin of the neighbour lists (fraction of the support radius), chosen by
/// measurement (BENCHMARKS.md).
pub const DEFAULT_SKIN: f32 = 0.1;

/// The largest displacement per step, in support radii, before the run is stopped as a CFL
/// violation.
pub const MAX_DISPLACEMENT: f32 = 0.5;

/// Wall-clock time spent in each phase of the step, summed over all steps.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PhaseTimes {
    /// Grid sort and reordering of the particle arrays.
    pub neighbor_search: Duration,
    /// Density and pressure (with the neighbour lists), and under DFSPH the pairs' gradients
    /// and the solvers' factors ([`Dfsph::prepare`]).
    pub density: Duration,
    /// Forces and accelerations.
    pub forces: Duration,
    /// Time step choice, integration, walls and checks.
    pub integration: Duration,
    /// DFSPH's two pressure solvers (zero for the Müller solver, whose pressure is in
    /// `density` and `forces`).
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
    /// Largest (ρ − ρ0)/ρ0.
    pub max_density_error: f32,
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
    /// The DFSPH solvers' iterations and errors (`None` for the Müller solver).
    pub pressure_solver: Option<SolverReport>,
    /// Particles outside the neighbour grid's box (clamped into its border cells).
    pub outside_grid: usize,
}

/// The state that, with the scene, determines the rest of a run: what a checkpoint holds.
/// Arrays are in the current particle order (the cell order of the last list build).
#[derive(Debug, Clone, PartialEq)]
pub struct WorldState<V: Vector> {
    /// Steps taken.
    pub step: u64,
    /// Simulated time (s).
    pub time: f64,
    /// Steps whose neighbour lists were rebuilt.
    pub rebuilds: u64,
    /// Positions (m).
    pub position: Vec<V>,
    /// Velocities (m/s).
    pub velocity: Vec<V>,
    /// Original index of each particle.
    pub id: Vec<u32>,
    /// Positions at the last neighbour-list build (`None` before the first step).
    pub reference: Option<Vec<V>>,
    /// The solver's own state: empty for the Müller solver; for DFSPH the last step's Δt, the
    /// step cap, then the warm starts (π and π^v Δt per particle, in the current order) and,
    /// with the continuity density, the densities.
    pub solver_state: Vec<f32>,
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
    /// The solver: the Müller 2003 scheme, or its density and non-pressure forces when
    /// [`World::dfsph`] is set.
    pub solver: Muller2003,
    /// DFSPH's pressure solvers (`None`: the Müller 2003 weakly compressible scheme). With
    /// them, `solver` has a zero equation of state and supplies the densities, gravity and
    /// viscosity.
    pub dfsph: Option<Dfsph<V>>,
    /// Surface tension and adhesion, when the scene has them.
    pub surface_tension: Option<crate::solver::SurfaceTension<V>>,
    /// The last step's size (s), for DFSPH's divergence solver; 0 before the first step.
    last_dt: f32,
    /// Time of this step's DFSPH density solve (inside `integrate`), for [`PhaseTimes`].
    density_solve_time: Duration,
    /// Gravity (m/s²).
    pub gravity: V,
    /// Gravity is ramped up smoothly over this many seconds, g(t) = g·½(sin(π(t/T − ½)) + 1)
    /// (as PySPH's hydrostatic tank after Adami et al. 2012), so that a fluid at rest settles
    /// without an acoustic jolt; 0 = full gravity from the start.
    pub gravity_ramp: f64,
    /// Time-step rule.
    pub time_step: TimeStep,
    /// Müller's box walls, if the container has them; `None` means open sides, and a particle
    /// leaving the grid's box stops the run.
    pub walls: Option<BoxWalls<V>>,
    /// Verlet skin of the neighbour lists, as a fraction of the support radius (see
    /// [`World::with_skin`]).
    skin: f32,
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
    /// Periodic axes (see [`World::with_periodic`]).
    periodic: [bool; 3],
    images: Periodicity<V>,
    neighborhoods: Neighborhoods,
    /// Positions at the last list build (in the current particle order); `None` = no lists yet.
    reference: Option<Vec<V>>,
    xsph: Vec<V>,
    shift: Vec<V>,
    scratch_vectors: Vec<V>,
    scratch_ids: Vec<u32>,
}

/// The reduction of the integration pass.
#[derive(Clone, Copy)]
struct Integrated {
    contacts: usize,
    max_speed2: f32,
    bad_id: u32,
    escaped: usize,
    escaped_id: u32,
}

impl Integrated {
    const EMPTY: Self = Self { contacts: 0, max_speed2: 0.0, bad_id: u32::MAX, escaped: 0, escaped_id: u32::MAX };
    fn merge(a: Self, b: Self) -> Self {
        Self {
            contacts: a.contacts + b.contacts,
            max_speed2: a.max_speed2.max(b.max_speed2),
            bad_id: a.bad_id.min(b.bad_id),
            escaped: a.escaped + b.escaped,
            escaped_id: a.escaped_id.min(b.escaped_id),
        }
    }
}

impl<V: Vector> World<V> {
    /// Assembles a world; the boundary is sorted into its (static) grid once here. The grid
    /// covers `grid_lo..grid_hi` with cells of half the support radius.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        fluid: Fluid<V>,
        boundary: BoundaryParticles<V>,
        params: Parameters,
        solver: Muller2003,
        gravity: V,
        time_step: TimeStep,
        walls: Option<BoxWalls<V>>,
        grid_lo: V,
        grid_hi: V,
    ) -> Result<Self, crate::error::SetupError> {
        let skin = DEFAULT_SKIN;
        let mut boundary = boundary;
        let radius = params.support_radius * (1.0 + skin);
        let (grid, boundary_grid) = Self::grids(grid_lo, grid_hi, radius, [false; 3], &mut boundary)?;
        Ok(Self {
            fluid,
            boundary,
            params,
            solver,
            dfsph: None,
            surface_tension: None,
            last_dt: 0.0,
            density_solve_time: Duration::ZERO,
            gravity,
            gravity_ramp: 0.0,
            time_step,
            walls,
            skin,
            rebuilds: 0,
            time: 0.0,
            step: 0,
            timings: PhaseTimes::default(),
            grid,
            boundary_grid,
            grid_lo,
            grid_hi,
            periodic: [false; 3],
            images: Periodicity::none(),
            neighborhoods: Neighborhoods::default(),
            reference: None,
            xsph: Vec::new(),
            shift: Vec::new(),
            scratch_vectors: Vec::new(),
            scratch_ids: Vec::new(),
        })
    }

    /// Grids whose cells fit the search radius `radius`; the boundary is sorted and bound once.
    fn grids(
        lo: V,
        hi: V,
        radius: f32,
        periodic: [bool; 3],
        boundary: &mut BoundaryParticles<V>,
    ) -> Result<(Grid<V>, Grid<V>), crate::error::SetupError> {
        let grid = Grid::periodic(lo, hi, radius, periodic)?;
        let mut boundary_grid = Grid::periodic(lo, hi, radius, periodic)?;
        boundary_grid.sort(&boundary.position);
        let order = boundary_grid.order().to_vec();
        let mut scratch = Vec::new();
        reorder(&mut boundary.position, &mut scratch, &order);
        let mut psi_scratch = Vec::new();
        reorder(&mut boundary.psi, &mut psi_scratch, &order);
        reorder(&mut boundary.depth, &mut psi_scratch, &order);
        reorder(&mut boundary.normal, &mut scratch, &order);
        reorder(&mut boundary.velocity, &mut scratch, &order);
        boundary_grid.bind(&boundary.position);
        Ok((grid, boundary_grid))
    }

    /// Sets the Verlet skin of the neighbour lists, as a fraction of the support radius h: the
    /// lists hold every pair closer than h·(1 + skin), and they are rebuilt (with the particles
    /// re-sorted along the grid) only when some particle has moved half the skin since the last
    /// build. 0 rebuilds every step. Larger skins rebuild less often but evaluate more pairs
    /// (BENCHMARKS.md). The grids are rebuilt for the new search radius.
    pub fn with_skin(mut self, skin: f32) -> Result<Self, crate::error::SetupError> {
        if !(0.0..=1.0).contains(&skin) {
            return Err(crate::error::SetupError::InvalidParameter {
                field: "neighbor_skin",
                value: skin,
                allowed: "a fraction of the support radius between 0 and 1",
            });
        }
        let radius = self.params.support_radius * (1.0 + skin);
        let (grid, boundary_grid) = Self::grids(self.grid_lo, self.grid_hi, radius, self.periodic, &mut self.boundary)?;
        self.grid = grid;
        self.boundary_grid = boundary_grid;
        self.skin = skin;
        self.reference = None;
        Ok(self)
    }

    /// Makes the axes marked in `periodic` periodic with the period of the box `lo..hi` (the
    /// domain): a particle leaving through one face comes back through the opposite one, and
    /// particles near a face interact with those near the opposite face (nearest images). The
    /// grids then span exactly `lo..hi` along those axes, the box walls act only along the
    /// others, and the fluid and the boundary must be sampled to tile the period (the scene does
    /// this). Positions are wrapped into the box at once.
    pub fn with_periodic(mut self, periodic: [bool; 3], lo: V, hi: V) -> Result<Self, crate::error::SetupError> {
        for a in (0..V::DIM).filter(|&a| periodic[a]) {
            self.grid_lo.set(a, lo.get(a));
            self.grid_hi.set(a, hi.get(a));
            if let Some(walls) = &mut self.walls {
                walls.lo.set(a, f32::NEG_INFINITY);
                walls.hi.set(a, f32::INFINITY);
            }
        }
        self.periodic = periodic;
        self.images = Periodicity::new(lo, hi, periodic);
        let images = self.images;
        for x in &mut self.fluid.position {
            *x = images.wrap(*x);
        }
        let radius = self.params.support_radius * (1.0 + self.skin);
        let (grid, boundary_grid) = Self::grids(self.grid_lo, self.grid_hi, radius, periodic, &mut self.boundary)?;
        self.grid = grid;
        self.boundary_grid = boundary_grid;
        self.reference = None;
        Ok(self)
    }

    /// The periodic axes and their periods.
    pub fn periodicity(&self) -> Periodicity<V> {
        self.images
    }

    /// The Verlet skin (fraction of the support radius).
    pub fn skin(&self) -> f32 {
        self.skin
    }

    /// The neighbour lists of the last step (fluid and boundary neighbours of each particle).
    pub fn neighborhoods(&self) -> &Neighborhoods {
        &self.neighborhoods
    }

    /// Sorts the fluid along the grid and reorders its arrays (positions, velocities, ids).
    fn sort_fluid(&mut self) {
        self.grid.sort(&self.fluid.position);
        let order = self.grid.order();
        reorder(&mut self.fluid.position, &mut self.scratch_vectors, order);
        reorder(&mut self.fluid.velocity, &mut self.scratch_vectors, order);
        reorder(&mut self.fluid.id, &mut self.scratch_ids, order);
        if let Some(dfsph) = &mut self.dfsph {
            dfsph.reorder(order);
        }
        self.grid.bind(&self.fluid.position);
    }

    /// Whether the neighbour lists must be rebuilt: none yet, a different particle count, or a
    /// particle that moved half the skin since the last build (then a pair that was farther
    /// apart than h·(1 + skin) may have come within h).
    fn lists_stale(&self) -> bool {
        let Some(reference) = &self.reference else { return true };
        if reference.len() != self.fluid.len() || self.skin == 0.0 {
            return true;
        }
        let limit = 0.5 * self.skin * self.params.support_radius;
        let images = self.images;
        let drift2 = reference
            .par_iter()
            .zip(self.fluid.position.par_iter())
            .with_min_len(4096)
            .map(|(&a, &b)| images.min_image(b - a).length_squared())
            .reduce(|| 0.0, f32::max);
        drift2.is_nan() || drift2 >= limit * limit
    }

    /// The state a checkpoint needs to continue the run exactly.
    pub fn state(&self) -> WorldState<V> {
        WorldState {
            step: self.step,
            time: self.time,
            rebuilds: self.rebuilds,
            position: self.fluid.position.clone(),
            velocity: self.fluid.velocity.clone(),
            id: self.fluid.id.clone(),
            reference: self.reference.clone(),
            solver_state: match &self.dfsph {
                Some(dfsph) => {
                    let mut state = vec![self.last_dt, dfsph.step_cap];
                    state.extend(dfsph.warm.iter().flatten());
                    state.extend(&dfsph.continuity);
                    state
                }
                None => Vec::new(),
            },
        }
    }

    /// Continues from `state` (taken from a world built from the same scene): afterwards the
    /// run is bit-identical to the one the state was taken from. The neighbour lists are rebuilt
    /// from the positions of their last build, so they are the lists that run was using.
    pub fn restore(&mut self, state: WorldState<V>) -> Result<(), crate::error::SetupError> {
        let n = self.fluid.len();
        let mut ids = state.id.clone();
        ids.sort_unstable();
        let consistent = state.position.len() == n
            && state.velocity.len() == n
            && state.reference.as_ref().is_none_or(|r| r.len() == n)
            && ids.iter().enumerate().all(|(i, &id)| id as usize == i);
        if !consistent {
            return Err(crate::error::SetupError::InvalidParameter {
                field: "checkpoint",
                value: state.position.len() as f32,
                allowed: "a state of the same particles as the scene's",
            });
        }
        if let Some(dfsph) = &mut self.dfsph {
            // [last Δt, the step cap, the warm-start pairs per particle, then (with the
            // continuity density) its value per particle]; an empty state starts cold.
            let values = &state.solver_state;
            let per_particle = if dfsph.options.continuity_density { 3 } else { 2 };
            if values.len() == 2 + per_particle * n {
                self.last_dt = values[0];
                dfsph.step_cap = values[1];
                let (warm, continuity) = values[2..].split_at(2 * n);
                dfsph.warm = warm.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
                dfsph.continuity = continuity.to_vec();
            } else if !values.is_empty() {
                return Err(crate::error::SetupError::InvalidParameter {
                    field: "checkpoint",
                    value: values.len() as f32,
                    allowed: "the DFSPH state of the same particles (2 + 2 per particle values, 3 with the \
                              continuity density)",
                });
            } else {
                dfsph.continuity.clear();
            }
        }
        self.step = state.step;
        self.time = state.time;
        self.rebuilds = state.rebuilds;
        self.fluid.velocity = state.velocity;
        self.fluid.id = state.id;
        self.reference = None;
        self.fluid.position = state.position;
        if let Some(mut reference) = state.reference {
            // The lists were built with the particles sorted and at `reference`: sorting them
            // again finds the same order (the identity), and the scan the same lists.
            std::mem::swap(&mut self.fluid.position, &mut reference);
            self.grid.sort(&self.fluid.position);
            let identity = self.grid.order().iter().enumerate().all(|(i, &k)| k as usize == i);
            if identity {
                self.grid.bind(&self.fluid.position);
                let search = NeighborSearch {
                    fluid: &self.grid,
                    boundary: &self.boundary_grid,
                    radius: self.params.support_radius * (1.0 + self.skin),
                };
                self.solver.density(
                    &mut self.fluid,
                    &self.boundary,
                    &mut self.neighborhoods,
                    Some(search),
                    &self.images,
                );
            }
            std::mem::swap(&mut self.fluid.position, &mut reference);
            if identity {
                self.reference = Some(reference);
            }
        }
        Ok(())
    }

    /// Advances the world by one time step, in the current rayon pool.
    pub fn step(&mut self) -> Result<StepReport, SimError> {
        let start = Instant::now();
        let rebuild = self.lists_stale();
        if rebuild {
            self.sort_fluid();
            let mut reference = self.reference.take().unwrap_or_default();
            reference.clear();
            reference.extend_from_slice(&self.fluid.position);
            self.reference = Some(reference);
            self.rebuilds += 1;
        }
        let sorted = Instant::now();
        let search = rebuild.then_some(NeighborSearch {
            fluid: &self.grid,
            boundary: &self.boundary_grid,
            radius: self.params.support_radius * (1.0 + self.skin),
        });
        let gravity = self.current_gravity();
        let (fluid, boundary, lists, images) = (&mut self.fluid, &self.boundary, &mut self.neighborhoods, &self.images);
        match &mut self.dfsph {
            Some(dfsph)
                if self.skin == 0.0
                    && self.surface_tension.is_none()
                    && self.solver.options.particle_shifting <= 0.0 =>
            {
                // Nothing needs the fluid's lists: the solvers' pairs and the fluid's kernel
                // sums come from the grid's scan at once (the lists are rebuilt every step).
                self.solver.sums(fluid, boundary, lists, search, images, false);
                dfsph.prepare(fluid, boundary, lists, Some(&self.grid), images, gravity);
                self.solver.finish_density(fluid, lists);
            }
            Some(dfsph) => {
                self.solver.density(fluid, boundary, lists, search, images);
                dfsph.prepare(fluid, boundary, lists, None, images, gravity);
            }
            None => self.solver.density(fluid, boundary, lists, search, images),
        }
        let mut solver_report = None;
        let solve_start = Instant::now();
        if let Some(dfsph) = &mut self.dfsph {
            // The end of the last step: its velocities made divergence-free at these positions.
            let (iterations, error, converged) = dfsph.divergence(&mut self.fluid, self.last_dt);
            solver_report = Some(SolverReport {
                divergence_iterations: iterations,
                divergence_error: error,
                converged,
                ..SolverReport::default()
            });
        }
        let densities = Instant::now();
        let divergence_time = densities - solve_start;
        if let Some(dfsph) = &mut self.dfsph {
            // The same forces over the solver's pairs (each once), and the walls' push.
            let (fluid, boundary, lists, images) = (&mut self.fluid, &self.boundary, &self.neighborhoods, &self.images);
            dfsph.viscous_forces(&self.solver, fluid, boundary, lists, images, gravity, &mut self.xsph);
        } else {
            self.solver.forces(
                &mut self.fluid,
                &self.boundary,
                &self.neighborhoods,
                gravity,
                &mut self.xsph,
                &self.images,
            );
        }
        if let Some(tension) = &mut self.surface_tension {
            let (h, rest) = (self.params.support_radius, self.params.rest_density);
            let (fluid, boundary, lists, images) = (&mut self.fluid, &self.boundary, &self.neighborhoods, &self.images);
            crate::with_kernel_pair!(self.params.kernel, h, self.params.dimension, |k| {
                if images.any() {
                    tension.add::<_, true>(&k, fluid, boundary, lists, images, h, rest);
                } else {
                    tension.add::<_, false>(&k, fluid, boundary, lists, images, h, rest);
                }
            });
        }
        if self.solver.options.particle_shifting > 0.0 {
            self.solver.shifting_gradient(
                &self.fluid,
                &self.boundary,
                &self.neighborhoods,
                &self.images,
                self.params.spacing,
                &mut self.shift,
            );
        }
        let forces = Instant::now();
        let report = self.integrate(&mut solver_report).map(|r| StepReport {
            rebuilt: rebuild,
            pressure_solver: solver_report,
            ..r
        });
        let done = Instant::now();
        let density_solve = std::mem::take(&mut self.density_solve_time);
        self.timings.neighbor_search += sorted - start;
        self.timings.density += densities - sorted - divergence_time;
        self.timings.forces += forces - densities;
        self.timings.integration += (done - forces).saturating_sub(density_solve);
        self.timings.pressure_solve += divergence_time + density_solve;
        report
    }

    /// Chooses dt, integrates with symplectic Euler (v += a dt, x += (v + ε v_xsph) dt), applies
    /// the walls and checks the new state.
    fn integrate(&mut self, solver_report: &mut Option<SolverReport>) -> Result<StepReport, SimError> {
        let h = self.params.support_radius;
        let rest = self.params.rest_density;
        let (max_speed2, max_accel2, max_rho, sum_excess) = self
            .fluid
            .velocity
            .par_iter()
            .zip(self.fluid.acceleration.par_iter())
            .zip(self.fluid.density.par_iter())
            .with_min_len(1024)
            .map(|((v, a), &rho)| (v.length_squared(), a.length_squared(), rho, (rho - rest).max(0.0) as f64))
            .reduce(
                || (0.0, 0.0, f32::NEG_INFINITY, 0.0),
                |x, y| (x.0.max(y.0), x.1.max(y.1), x.2.max(y.2), x.3 + y.3),
            );
        let max_speed = max_speed2.sqrt();
        let max_acceleration = max_accel2.sqrt();
        let dt = match self.time_step {
            TimeStep::Fixed(dt) => dt,
            TimeStep::Adaptive { cfl, min, max } => {
                let c = self.solver.sound_speed();
                let nu = self.solver.kinematic_viscosity(self.params.dimension);
                let mut bound = StepLimits::new(cfl, h, c, max_speed, max_acceleration, nu).min();
                if let Some(tension) = &self.surface_tension {
                    bound = bound.min(tension.step_limit(h, rest));
                }
                if bound.is_nan() || bound < min {
                    return Err(SimError::TimeStepTooSmall {
                        step: self.step + 1,
                        time: self.time,
                        required: bound,
                        minimum: min,
                        speed: max_speed,
                        acceleration: max_acceleration,
                        hint: BLOW_UP_HINT,
                    });
                }
                match &self.dfsph {
                    // DFSPH: also the cap its solvers' iteration counts steer.
                    Some(dfsph) => bound.min(max).min(dfsph.step_cap.max(min)),
                    None => bound.min(max),
                }
            }
        };
        let eps = self.solver.options.xsph;
        // DFSPH: v* = v + Δt a, then the constant-density solver corrects v* before the move.
        let pressure_solved = if let Some(dfsph) = &mut self.dfsph {
            // XSPH acts on the velocity here, before the solve, so that the move stays
            // divergence-free.
            self.fluid
                .velocity
                .par_iter_mut()
                .zip(self.fluid.acceleration.par_iter())
                .zip(self.xsph.par_iter())
                .for_each(|((v, &a), &smooth)| *v += a * dt + smooth * eps);
            let solve_start = Instant::now();
            let (iterations, error, converged) = dfsph.density(&mut self.fluid, dt);
            self.density_solve_time = solve_start.elapsed();
            // An unconverged solve is reported and the step cap halves; one that ends far
            // from any tolerance has diverged and its velocities are garbage: stop.
            if !converged && (error > DIVERGED_DENSITY_ERROR || error.is_nan()) {
                return Err(SimError::PressureSolveDiverged {
                    step: self.step + 1,
                    time: self.time,
                    error,
                    iterations,
                    tolerance: dfsph.options.max_density_error,
                    hint: "Lower the Jacobi weight solver.relaxation (large neighbourhoods make the \
                           iteration diverge: in 2D at 4 spacings 1 and 0.5 diverge, 0.25 converges, \
                           measured), the support ratio (particles.support_ratio) or the time step \
                           (solver.cfl or solver.time_step), or raise solver.max_iterations.",
                });
            }
            if let Some(report) = solver_report.as_mut() {
                report.density_iterations = iterations;
                report.density_error = error;
                report.converged &= converged;
                if let TimeStep::Adaptive { max, .. } = self.time_step {
                    dfsph.steer(report, dt, max);
                }
            }
            true
        } else {
            false
        };
        self.last_dt = dt;
        // Particle shifting: −D g with D = A (h/2) |v|max Δt, at most a tenth of a spacing.
        let diffusion = self.solver.options.particle_shifting * 0.5 * h * max_speed * dt;
        let cap = 0.1 * self.params.spacing;
        // The gradients exist only while shifting is on (no memory for it otherwise).
        let shifting = self.solver.options.particle_shifting > 0.0 && self.shift.len() == self.fluid.len();
        let gradients = &self.shift;
        let walls = self.walls;
        let (lo, hi) = (self.grid_lo, self.grid_hi);
        let images = self.images;
        let periodic = images.any();
        let fluid = &mut self.fluid;
        let result = fluid
            .position
            .par_iter_mut()
            .zip(fluid.velocity.par_iter_mut())
            .zip(fluid.acceleration.par_iter())
            .zip(self.xsph.par_iter())
            .zip(fluid.id.par_iter())
            .enumerate()
            .with_min_len(1024)
            .map(|(k, ((((x, v), &a), &smooth), &id))| {
                if !pressure_solved {
                    *v += a * dt;
                }
                let mut shift = V::ZERO;
                if shifting {
                    shift = gradients[k] * -diffusion;
                    let length = shift.length();
                    if length > cap {
                        shift = shift * (cap / length);
                    }
                }
                // Under DFSPH the XSPH term is already in v.
                let smooth = if pressure_solved { V::ZERO } else { smooth * eps };
                *x += (*v + smooth) * dt + shift;
                if periodic {
                    *x = images.wrap(*x);
                }
                let mut out = Integrated::EMPTY;
                if let Some(w) = &walls {
                    out.contacts = usize::from(w.collide(x, v));
                } else if (0..V::DIM).any(|k| !(x.get(k) >= lo.get(k) && x.get(k) <= hi.get(k))) {
                    out.escaped = 1;
                    out.escaped_id = id;
                }
                if !(x.is_finite() && v.is_finite()) {
                    out.bad_id = id;
                }
                out.max_speed2 = v.length_squared();
                out
            })
            .reduce(|| Integrated::EMPTY, Integrated::merge);
        self.step += 1;
        self.time += dt as f64;
        if result.bad_id != u32::MAX {
            let k = self.fluid.id.iter().position(|&id| id == result.bad_id).unwrap_or(0);
            let quantity = if self.fluid.position[k].is_finite() { "velocity" } else { "position" };
            return Err(SimError::NonFinite {
                step: self.step,
                time: self.time,
                particle: result.bad_id,
                quantity,
                hint: BLOW_UP_HINT,
            });
        }
        let new_speed = result.max_speed2.sqrt();
        let fraction = new_speed * dt / h;
        if fraction.is_nan() || fraction > MAX_DISPLACEMENT {
            return Err(SimError::CflViolation {
                step: self.step,
                time: self.time,
                dt,
                speed: new_speed,
                fraction,
                limit: MAX_DISPLACEMENT,
                hint: BLOW_UP_HINT,
            });
        }
        if result.escaped > 0 {
            let k = self.fluid.id.iter().position(|&id| id == result.escaped_id).unwrap_or(0);
            return Err(SimError::Escaped {
                step: self.step,
                time: self.time,
                count: result.escaped,
                particle: result.escaped_id,
                position: self.fluid.position[k].to_xyz(),
            });
        }
        let n = self.fluid.len().max(1);
        Ok(StepReport {
            step: self.step,
            time: self.time,
            dt,
            max_speed: new_speed,
            max_acceleration,
            max_density_error: (max_rho - rest) / rest,
            mean_density_error: (sum_excess / n as f64 / rest as f64) as f32,
            wall_contacts: result.contacts,
            fluid_pairs: match &self.dfsph {
                // Without fluid lists: the solvers' pairs within h, both ways, and the self pairs.
                Some(dfsph) if self.neighborhoods.fluid.is_empty() => 2 * dfsph.pair_count() + self.fluid.len(),
                _ => self.neighborhoods.fluid.pair_count(),
            },
            boundary_pairs: self.neighborhoods.boundary.pair_count(),
            outside_grid: self.grid.outside(),
            rebuilt: false,
            pressure_solver: None,
        })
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

#[cfg(test)]
mod tests {
    use super::*;

    fn is_send_sync<T: Send + Sync>() {}

    /// DFSPH's viscous pass over its pairs (each once) gives the Müller force pass's
    /// accelerations and XSPH corrections (each pair from both sides) up to rounding, for both
    /// viscosity models, on a moving 2D and 3D dam break (with walls).
    #[test]
    fn dfsph_pair_forces_match_the_two_sided_force_pass() {
        fn check<V: Vector>(mut scene: crate::Scene<V>, morris: bool) {
            use crate::solver::ViscosityModel;
            // Without the walls' hydrostatic push, which the viscous pass also adds (the
            // Müller pass has none; the tank cases check the push).
            let options = crate::solver::DfsphOptions { wall_hydrostatic: false, ..Default::default() };
            scene.method = crate::Method::Dfsph(options);
            let mut world = scene.build().unwrap();
            world.solver.options.viscosity = 0.05;
            if morris {
                world.solver.options.viscosity_model = ViscosityModel::Morris1997;
            }
            assert!(world.solver.options.xsph > 0.0);
            for _ in 0..20 {
                world.step().unwrap();
            }
            // The first part of a step: fresh lists, densities and the solver's pairs.
            world.sort_fluid();
            let search = NeighborSearch {
                fluid: &world.grid,
                boundary: &world.boundary_grid,
                radius: world.params.support_radius * (1.0 + world.skin),
            };
            world.solver.density(
                &mut world.fluid,
                &world.boundary,
                &mut world.neighborhoods,
                Some(search),
                &world.images,
            );
            let gravity = world.current_gravity();
            let dfsph = world.dfsph.as_mut().unwrap();
            let (fluid, boundary, lists, images) =
                (&mut world.fluid, &world.boundary, &world.neighborhoods, &world.images);
            dfsph.prepare(fluid, boundary, lists, None, images, gravity);
            dfsph.divergence(fluid, world.last_dt);
            world.solver.forces(fluid, boundary, lists, gravity, &mut world.xsph, images);
            let (two_sided, smooth) = (fluid.acceleration.clone(), world.xsph.clone());
            fluid.acceleration.fill(V::ZERO);
            dfsph.viscous_forces(&world.solver, fluid, boundary, lists, images, gravity, &mut world.xsph);
            let scale = two_sided.iter().map(|a| (*a - gravity).length()).fold(0.0f32, f32::max);
            let smooth_scale = smooth.iter().map(|a| a.length()).fold(0.0f32, f32::max);
            assert!(scale > 1e-3 && smooth_scale > 1e-4, "{scale} {smooth_scale}");
            // Up to the rounding of the sums and of gravity's share.
            let rounding = 4.0 * f32::EPSILON * gravity.length();
            for (i, (a, b)) in two_sided.iter().zip(&fluid.acceleration).enumerate() {
                assert!(
                    (*a - *b).length() <= 1e-4 * scale + rounding,
                    "{}D morris {morris}, particle {i}: {a:?} against {b:?}",
                    V::DIM
                );
            }
            for (i, (a, b)) in smooth.iter().zip(&world.xsph).enumerate() {
                assert!(
                    (*a - *b).length() <= 1e-4 * smooth_scale,
                    "{}D XSPH, particle {i}: {a:?} against {b:?}",
                    V::DIM
                );
            }
        }
        for morris in [false, true] {
            check(crate::Scene::<glam::Vec2>::dam_break(1500), morris);
            check(crate::Scene::<glam::Vec3A>::dam_break(3000), morris);
        }
    }

    #[test]
    fn dfsph_pairs_from_the_grid_match_the_pairs_from_the_lists() {
        // Without a skin, DFSPH takes its pairs and the fluid's kernel sums from the grid's
        // scan ahead (each pair once, from its smaller slot) instead of the fluid lists: the
        // same pairs in the same order, and the same densities and factors up to rounding.
        fn check<V: Vector>(mut scene: crate::Scene<V>) {
            scene.method = crate::Method::Dfsph(crate::solver::DfsphOptions::default());
            scene.neighbor_skin = Some(0.0);
            let mut world = scene.build().unwrap();
            for _ in 0..30 {
                world.step().unwrap();
            }
            assert!(world.neighborhoods.fluid.is_empty(), "the fast path builds no fluid lists");
            world.sort_fluid();
            let search = || NeighborSearch {
                fluid: &world.grid,
                boundary: &world.boundary_grid,
                radius: world.params.support_radius,
            };
            let gravity = world.current_gravity();
            let mut lists = Neighborhoods::default();
            let mut fluid = world.fluid.clone();
            world.solver.density(&mut fluid, &world.boundary, &mut lists, Some(search()), &world.images);
            let mut dfsph = world.dfsph.clone().unwrap();
            dfsph.prepare(&mut fluid, &world.boundary, &lists, None, &world.images, gravity);
            let (expected, alpha) = dfsph.pairs_and_alpha();
            let mut direct = world.fluid.clone();
            world.solver.sums(&mut direct, &world.boundary, &mut lists, Some(search()), &world.images, false);
            dfsph.prepare(&mut direct, &world.boundary, &lists, Some(&world.grid), &world.images, gravity);
            world.solver.finish_density(&mut direct, &mut lists);
            let (pairs, direct_alpha) = dfsph.pairs_and_alpha();
            assert!(expected.len() > 3 * world.fluid.len(), "{} pairs", expected.len());
            assert_eq!(pairs.len(), expected.len());
            let close = |a: f32, b: f32, scale: f32| (a - b).abs() <= 1e-5 * scale;
            let g_scale = expected.iter().flat_map(|p| p.2).fold(0.0f32, |m, g| m.max(g.abs()));
            for (p, q) in pairs.iter().zip(&expected) {
                assert_eq!((p.0, p.1), (q.0, q.1), "{}D: the pairs' order", V::DIM);
                assert!((0..3).all(|a| close(p.2[a], q.2[a], g_scale)), "{}D pair {p:?} against {q:?}", V::DIM);
            }
            let rest = world.params.rest_density;
            for (i, (a, b)) in direct.density.iter().zip(&fluid.density).enumerate() {
                assert!(close(*a, *b, rest), "{}D particle {i}: density {a} against {b}", V::DIM);
            }
            for (i, (a, b)) in direct_alpha.iter().zip(&alpha).enumerate() {
                assert!(close(*a, *b, b.abs()), "{}D particle {i}: α {a} against {b}", V::DIM);
            }
        }
        check(crate::Scene::<glam::Vec2>::dam_break(1500));
        check(crate::Scene::<glam::Vec3A>::dam_break(4000));
    }

    #[test]
    fn world_is_send_and_sync() {
        is_send_sync::<World<glam::Vec2>>();
        is_send_sync::<World<glam::Vec3A>>();
    }
}
