//! The pressure solvers behind one seam, [`PressureSolver`]: the weakly compressible scheme of
//! Müller et al. 2003 ([`wcsph`]) and divergence-free SPH ([`dfsph`]). Each cites its paper and
//! writes its formulas next to the code.
//!
//! A step calls the solver at four points (see [`crate::world::World::step`]):
//!
//! 1. [`PressureSolver::density`], after the density pass's kernel sums: the densities, and the
//!    solver's own per-step set-up (WCSPH: the equation of state's pressures; DFSPH: its pairs
//!    and factors, which it may take straight from the grid);
//! 2. [`PressureSolver::begin`]: work on the last step's velocities (DFSPH's divergence solve);
//! 3. [`PressureSolver::forces`]: the accelerations before the step size is chosen — the
//!    non-pressure forces' pair terms ([`crate::forces::viscosity`]) and gravity for both, the
//!    explicit pressure force for WCSPH (in the same pass over the pairs);
//! 4. [`PressureSolver::correct`], after the step size is chosen: the velocity update with an
//!    implicit pressure (DFSPH's constant-density solve), or nothing.
//!
//! A new solver is a variant here and an arm in each of these methods.

pub mod dfsph;
pub mod wcsph;

pub use dfsph::{AbovePeak, Dfsph, SolverReport};
pub use wcsph::Wcsph;

use rayon::prelude::*;

use crate::context::StepContext;
use crate::error::SimError;
use crate::fluid::Fluid;
use crate::forces::Forces;
use crate::loads::LoadSum;
use crate::neighbors::Neighborhoods;
use crate::params::{Parameters, Solver, TimeStep};
use crate::vector::Vector;
use crate::world::{Halo, Peers};

/// A DFSPH density solve that stops above this mean density error (10 % of ρ0) has diverged.
pub const DIVERGED_DENSITY_ERROR: f32 = 0.1;

/// A world's pressure solver.
#[derive(Debug, Clone)]
pub enum PressureSolver<V: Vector> {
    /// Weakly compressible SPH: pressure from an equation of state.
    Wcsph(Wcsph),
    /// Divergence-free SPH: pressure from two iterative solvers.
    Dfsph(Box<Dfsph<V>>),
}

impl<V: Vector> PressureSolver<V> {
    /// The solver `params` choose.
    pub fn new(params: &Parameters) -> Self {
        match params.solver {
            Solver::Wcsph(options) => Self::Wcsph(Wcsph::new(params, options)),
            Solver::Dfsph(options) => Self::Dfsph(Box::new(Dfsph::new(params, options))),
        }
    }

    /// The DFSPH solver, if this is it.
    pub fn dfsph(&self) -> Option<&Dfsph<V>> {
        match self {
            Self::Dfsph(dfsph) => Some(dfsph),
            Self::Wcsph(_) => None,
        }
    }

    /// The weakly compressible solver, if this is it.
    pub fn wcsph(&self) -> Option<&Wcsph> {
        match self {
            Self::Wcsph(wcsph) => Some(wcsph),
            Self::Dfsph(_) => None,
        }
    }

    /// Whether this step's fluid pairs come straight from the grid, with no fluid lists:
    /// DFSPH without a skin when no force pass needs the lists.
    pub(crate) fn pairs_from_grid(&self, params: &Parameters, forces: &Forces<V>) -> bool {
        matches!(self, Self::Dfsph(_)) && params.neighbor_skin == 0.0 && !forces.need_fluid_lists()
    }

    /// Reorders the solver's per-particle state with the fluid (`order[k]` = old index of new
    /// slot k).
    pub(crate) fn reorder(&mut self, order: &[u32]) {
        if let Self::Dfsph(dfsph) = self {
            dfsph.reorder(order);
        }
    }

    /// After the density pass's kernel sums: the densities and the solver's set-up of the step
    /// (with `from_grid`, DFSPH's pairs and the fluid's kernel sums from the grid's scan).
    pub(crate) fn density(&mut self, ctx: &StepContext<'_, V>, fluid: &mut Fluid<V>, from_grid: bool) {
        match self {
            Self::Wcsph(wcsph) => wcsph.density(fluid, ctx.lists),
            Self::Dfsph(dfsph) => {
                dfsph.prepare(ctx, fluid, from_grid);
                dfsph.finish_density(fluid, ctx.lists);
            }
        }
    }

    /// The work on the last step's velocities at this step's positions: DFSPH's divergence
    /// solve (its report; `None` for WCSPH).
    pub(crate) fn begin<H: Halo<V>>(
        &mut self,
        fluid: &mut Fluid<V>,
        peers: &mut Peers<'_, H>,
    ) -> Result<Option<SolverReport>, SimError> {
        match self {
            Self::Wcsph(_) => Ok(None),
            Self::Dfsph(dfsph) => {
                let (iterations, error, converged) = dfsph.divergence(fluid, peers)?;
                Ok(Some(SolverReport {
                    divergence_iterations: iterations,
                    divergence_error: error,
                    converged,
                    ..SolverReport::default()
                }))
            }
        }
    }

    /// The accelerations before the step size is chosen, and the XSPH corrections.
    pub(crate) fn forces(
        &mut self,
        ctx: &StepContext<'_, V>,
        fluid: &mut Fluid<V>,
        forces: &mut Forces<V>,
        loads: Option<(&[bool], &mut Vec<LoadSum>)>,
    ) {
        match self {
            Self::Wcsph(wcsph) => wcsph.forces(ctx, fluid, forces, loads),
            Self::Dfsph(dfsph) => {
                // The loads are summed after the pressure solve ([`PressureSolver::loads`]).
                if loads.is_some() {
                    dfsph.keep_viscous_velocities(&fluid.velocity);
                }
                dfsph.viscous_forces(ctx, fluid, &forces.viscous, &mut forces.xsph)
            }
        }
    }

    /// After [`PressureSolver::correct`] and before the move: DFSPH's loads on the solids over
    /// the step of `dt` (its pressure solves' and its walls' other terms) into `loads`, one per
    /// solid, every owned particle's (`ghost` marks the others). The weakly compressible
    /// solver's loads come with its forces.
    pub(crate) fn loads(
        &self,
        ctx: &StepContext<'_, V>,
        fluid: &Fluid<V>,
        forces: &Forces<V>,
        (ghost, loads): (&[bool], &mut Vec<LoadSum>),
        dt: f32,
    ) {
        if let Self::Dfsph(dfsph) = self {
            *loads = dfsph.loads(ctx, fluid, &forces.viscous, ghost, loads.len(), dt);
        }
    }

    /// The largest next step the solver allows (s), besides the time-step rule.
    pub(crate) fn step_cap(&self) -> Option<f32> {
        match self {
            Self::Wcsph(_) => None,
            Self::Dfsph(dfsph) => Some(dfsph.step_cap()),
        }
    }

    /// After the step size `dt` is chosen: DFSPH's v* = v + Δt (a + ε·XSPH) (XSPH on the
    /// velocity, so that the move stays divergence-free) and its constant-density solve, which
    /// corrects v* into the step's velocities (its counts into `report`; the step cap steered
    /// by them under an adaptive `time_step`). Returns whether the velocities are updated.
    /// `step` and `time` are the world's before the step, for the error.
    pub(crate) fn correct<H: Halo<V>>(
        &mut self,
        fluid: &mut Fluid<V>,
        forces: &Forces<V>,
        dt: f32,
        report: &mut Option<SolverReport>,
        (time_step, step, time): (TimeStep, u64, f64),
        peers: &mut Peers<'_, H>,
    ) -> Result<bool, SimError> {
        let Self::Dfsph(dfsph) = self else { return Ok(false) };
        let eps = forces.viscous.xsph;
        fluid
            .velocity
            .par_iter_mut()
            .zip(fluid.acceleration.par_iter())
            .zip(forces.xsph.par_iter())
            .for_each(|((v, &a), &smooth)| *v += a * dt + smooth * eps);
        // A ghost's v* reads the viscous terms of neighbours it may lack: its owner's.
        peers.halo.ghost_vectors(&mut fluid.velocity)?;
        let solve = dfsph.density(fluid, dt, peers)?;
        let (iterations, error, converged) = (solve.iterations, solve.error, solve.converged);
        // An unconverged solve is reported and the step cap halves; one that ends far from any
        // tolerance has diverged and its velocities are garbage: stop.
        if !converged && (error > DIVERGED_DENSITY_ERROR || error.is_nan()) {
            return Err(SimError::PressureSolveDiverged {
                step: step + 1,
                time,
                error,
                iterations,
                tolerance: dfsph.options.max_density_error,
                hint: "Lower the Jacobi weight solver.relaxation (0.25 for wide kernels, such as 4 spacings \
                       in 2D), the support ratio (particles.support_ratio) or the time step (solver.cfl or \
                       solver.time_step), or raise solver.max_iterations.",
            });
        }
        if let Some(report) = report.as_mut() {
            report.density_iterations = iterations;
            report.density_error = error;
            report.peak_density_error = solve.peak;
            report.above_peak = solve.above_peak;
            report.converged &= converged;
            if let TimeStep::Adaptive { max, .. } = time_step {
                dfsph.steer(report, dt, max);
            }
        }
        dfsph.end_step(dt);
        Ok(true)
    }

    /// Fluid–fluid pairs evaluated this step, self pairs included (without fluid lists, the
    /// solver's pairs within h both ways and the self pairs).
    pub(crate) fn fluid_pairs(&self, lists: &Neighborhoods, n: usize) -> usize {
        match self {
            Self::Dfsph(dfsph) if lists.fluid.is_empty() => 2 * dfsph.pair_count() + n,
            _ => lists.fluid.pair_count(),
        }
    }

    /// Words per particle of the solver's state that travels with a particle between ranks
    /// (DFSPH's warm starts, and its continuity density when on; none for WCSPH).
    pub(crate) fn carried(&self) -> usize {
        match self {
            Self::Wcsph(_) => 0,
            Self::Dfsph(dfsph) => dfsph.carried(),
        }
    }

    /// Appends particle `k`'s carried state (as a fresh solver holds it before the first step,
    /// when it holds none yet).
    pub(crate) fn carry(&self, k: usize, out: &mut Vec<u32>) {
        if let Self::Dfsph(dfsph) = self {
            dfsph.carry(k, out);
        }
    }

    /// The per-particle state anew: one row of [`PressureSolver::carried`] words per particle,
    /// in the particles' order.
    pub(crate) fn set_carried<'a>(&mut self, rows: impl Iterator<Item = &'a [u32]>) {
        if let Self::Dfsph(dfsph) = self {
            dfsph.set_carried(rows);
        }
    }

    /// The checkpoint state [`PressureSolver::state`] gives, for the run's particles whose
    /// carried rows are `rows`, in the run's order.
    pub(crate) fn state_of<'a>(&self, rows: impl Iterator<Item = &'a [u32]>) -> Vec<f32> {
        match self {
            Self::Wcsph(_) => Vec::new(),
            Self::Dfsph(dfsph) => dfsph.state_of(rows),
        }
    }

    /// The solver's state for a checkpoint (empty for WCSPH).
    pub(crate) fn state(&self) -> Vec<f32> {
        match self {
            Self::Wcsph(_) => Vec::new(),
            Self::Dfsph(dfsph) => dfsph.state(),
        }
    }

    /// Continues from a checkpoint's solver state for `n` particles.
    pub(crate) fn restore(&mut self, values: &[f32], n: usize) -> Result<(), crate::error::SetupError> {
        match self {
            Self::Wcsph(_) => Ok(()),
            Self::Dfsph(dfsph) => dfsph.restore(values, n),
        }
    }
}
