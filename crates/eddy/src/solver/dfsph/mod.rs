//! Divergence-Free SPH (Bender & Koschier 2015, "Divergence-Free Smoothed Particle
//! Hydrodynamics", SCA; and the 2017 TVCG version, "Divergence-Free SPH for Incompressible and
//! Viscous Fluids"): incompressibility from two pressure solvers instead of a stiff equation of
//! state, so the time step is limited by the flow speed, not by the speed of sound.
//!
//! Notation: g_ij = m ∇W(x_i − x_j) for a fluid neighbour j, g_ib = ψ_b ∇W(x_i − x_b) for a
//! boundary particle b (Akinci 2012), π_i = p_i/ρ_i² the unknown of both solvers. A pressure
//! field gives the accelerations
//!
//! a_i = −Σ_j (π_i + π_j) g_ij − 2 π_i Σ_b g_ib
//!
//! (the boundary mirrors the particle's own pressure and density, p_b = p_i, ρ_b = ρ_i, as the
//! weakly compressible solver's walls do; with the factor 1 of a single-layer Akinci boundary a
//! fluid particle's own pressure cannot hold it against a thick wall, and the rows next to a
//! floor decouple into two sub-lattices, VALIDATION.md). The density changes at the rate
//! Dρ_i/Dt = Σ_j (v_i − v_j)·g_ij + Σ_b (v_i − v_b)·g_ib, but the rate the solvers hold at zero
//! counts each boundary particle twice, as the mirror image's own constraint would,
//! D̃ρ_i/Dt = Σ_j (v_i − v_j)·g_ij + 2 Σ_b (v_i − v_b)·g_ib: then the wall force is the gradient
//! of the constraint the solvers hold, and it does no work on the fluid (counted once in the
//! rate and twice in the force, a tank at rest gains energy: VALIDATION.md). The walls'
//! pressure also carries its hydrostatic part ([`DfsphOptions::wall_hydrostatic`]).
//!
//! Per step (Bender & Koschier 2017, Algorithm 1, with the density pass of the step first so
//! both solvers share its neighbour lists):
//!
//! 1. densities ρ_i (the summation of [`crate::density`], boundary included), the pair
//!    gradients g (kept for the step: the solvers iterate over them many times; each pair once,
//!    at its smaller index, since g_ji = −g_ij — every pass adds a pair's term to both
//!    particles, [`pairs`]) and the factors α_i = 1 / (|S_i|² + Σ_j |g_ij|²),
//!    S_i = Σ_j g_ij + 2 Σ_b g_ib, the inverse of the diagonal of the pressure system
//!    ([`Dfsph::prepare`]);
//! 2. the **divergence-free solver** on the velocities the last step ended with: find π^v ≥ 0
//!    so that v + Δt a(π^v) has D̃ρ/Dt ≤ 0 everywhere, by Jacobi iteration
//!    π^v_i += α_i max(D̃ρ*_i/Dt, 0)/Δt, until the mean of Δt·max(D̃ρ*/Dt, 0)/ρ0 is below
//!    `max_divergence_error`; particles with few neighbours (fewer than 7 in 2D, 20 in 3D:
//!    splashes) are left out, as in SPlisHSPlasH; an under-dense particle (ρ_i < ρ0) with a
//!    full neighbourhood may compress by up to (ρ0 − ρ_i)/Δt (its source is
//!    D̃ρ_i/Dt − (ρ0 − ρ_i)/Δt), so that fluid the one-sided solvers let expand can come back
//!    to ρ0 (without it the divergence solver holds every expansion for good: a droplet's
//!    interior stays under-dense, VALIDATION.md);
//! 3. the non-pressure accelerations (gravity, viscosity, the walls' hydrostatic push), the
//!    CFL-limited Δt, v* = v + Δt a;
//! 4. the **constant-density solver**: ρ^adv_i = max(ρ_i + Δt D̃ρ_i/Dt(v*), ρ0) (a free surface
//!    is not pulled together), then π_i += α_i max(ρ*_i − ρ0, 0)/Δt² with
//!    ρ*_i = ρ^adv_i + Δt² Σ_j (a_i − a_j)·g_ij + 2 Δt² a_i·Σ_b g_ib, until the mean of
//!    max(ρ* − ρ0, 0)/ρ0 is below `max_density_error` (at least two iterations);
//!    v = v* + Δt a(π);
//! 5. x += Δt v.
//!
//! Two options leave the paper. `negative_pressure` drops the clamps of steps 2 and 4 (π of
//! either sign, both errors two-sided) and aims the density solve at the mean of ρ^adv rather
//! than ρ0: in a closed domain the pressure hardly changes the mean density (its change
//! Σ_i Σ_j (a_i − a_j)·g_ij = 2 Σ_i a_i·Σ_j g_ij is zero on a lattice and small on a disordered
//! set), and a disordered set's kernel sums are biased off ρ0, so with ρ0 as the target the
//! error stalls above the tolerance (the Taylor–Green vortex, VALIDATION.md). `relaxation` ω
//! scales each Jacobi update, π_i += ω α_i e_i ρ0/Δt²: α_i is the exact inverse diagonal, but
//! with wide kernels the system's largest eigenvalue over its diagonal exceeds 2/ω for ω = 1,
//! and the undamped iteration diverges. `continuity_density` replaces the kernel sum of step 1
//! by a density carried from ρ0 with the rate the solver predicts, ρ += Δt Dρ/Dt(v^{n+1}) after
//! step 4: a free-surface particle's kernel sum is short of ρ0, so with it the one-sided solver
//! lets surface rows pack.
//!
//! Warm start (as SPlisHSPlasH does): each solver starts from half the last step's π where
//! the particle is compressed now, and from 0 elsewhere. The density solver's π is carried as
//! it is: the pressure that holds a column's weight does not depend on the step (carried as
//! π Δt², SPlisHSPlasH's κ, a step halved after an unconverged one would start from twice the
//! last pressure: BENCHMARKS.md). The divergence solver's is carried as its impulse π^v Δt. The
//! pressure the outputs show is p_i = π_i ρ_i².
//! Sums over particles are taken in fixed chunks, so the iteration counts and the results do
//! not depend on the number of threads.

mod loads;
mod pairs;
mod prepare;
mod viscous;

use rayon::prelude::*;

pub use crate::params::DfsphOptions;

use crate::density::combine;
use crate::error::SimError;
use crate::fluid::Fluid;
use crate::neighbors::{Neighborhoods, BLOCK};
use crate::params::{Parameters, DFSPH_BUSY_ITERATIONS, DFSPH_IDLE_ITERATIONS, DFSPH_MAX_STEP};
use crate::vector::Vector;
use crate::world::{Halo, Peers, Totals};
use pairs::{add_spill, add_spills, deposit, gather, pair_divergence, scatter, Layout, Moments, Pair, Viscous};

/// What the two solvers of one DFSPH step did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SolverReport {
    /// Iterations of the constant-density solver.
    pub density_iterations: u32,
    /// The mean density error it reached, max(ρ* − ρ0, 0)/ρ0.
    pub density_error: f32,
    /// Iterations of the divergence-free solver.
    pub divergence_iterations: u32,
    /// The mean divergence error it reached, Δt·max(Dρ/Dt, 0)/ρ0.
    pub divergence_error: f32,
    /// Both reached their tolerances within the iteration limit.
    pub converged: bool,
    /// The largest compression one particle kept after the constant-density solver,
    /// max(ρ* − ρ0, 0)/ρ0 (two-sided with [`DfsphOptions::negative_pressure`]): what
    /// [`DfsphOptions::max_peak_density_error`] bounds.
    pub peak_density_error: f32,
    /// The particles the constant-density solver left above the peak tolerance (it then
    /// stopped at its iteration limit), by where they were.
    pub above_peak: AbovePeak,
}

/// Where the particles a constant-density solve left above its peak tolerance were, by the
/// neighbourhoods the solver sees: in a splash (too few neighbours for the divergence solver),
/// at a free surface (less than a full neighbourhood: a surface, or fluid pulled apart), next
/// to a wall or body (boundary neighbours), or in the bulk. Counts of particles; a run's
/// summary sums them over its steps.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct AbovePeak {
    /// Too few neighbours for the divergence solver.
    pub splash: u64,
    /// Less than a full neighbourhood: at a free surface (or where the fluid is pulled apart).
    pub free_surface: u64,
    /// A full neighbourhood with boundary neighbours.
    pub wall: u64,
    /// A full fluid neighbourhood.
    pub bulk: u64,
}

impl AbovePeak {
    /// All of them.
    pub fn total(&self) -> u64 {
        self.splash + self.free_surface + self.wall + self.bulk
    }

    /// Adds `other`'s counts.
    pub fn add(&mut self, other: &AbovePeak) {
        self.splash += other.splash;
        self.free_surface += other.free_surface;
        self.wall += other.wall;
        self.bulk += other.bulk;
    }
}

/// What the constant-density solver of one step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct DensitySolve {
    pub iterations: u32,
    /// The mean error it stopped at.
    pub error: f32,
    /// The largest error it stopped at.
    pub peak: f32,
    /// The mean error within its tolerance.
    pub converged: bool,
    pub above_peak: AbovePeak,
}

/// A pair as the tests compare them: (i, j, g_ij).
#[cfg(test)]
pub(crate) type PairRecord = (usize, u32, [f32; 3]);

/// A mean error at which an iteration is diverging and stops.
const DIVERGING: f32 = 1.0;

/// The share of a lattice's neighbour count within h from which a neighbourhood is full.
const FULL: f32 = 0.8;

/// The boundary's weight in the pressure force: p_b = p_i, ρ_b = ρ_i.
const WALL: f32 = 2.0;

/// The DFSPH pressure solvers with their per-particle state.
#[derive(Debug, Clone)]
pub struct Dfsph<V: Vector> {
    /// The options.
    pub options: DfsphOptions,
    /// The neighbours within h (walls included) of a full neighbourhood: [`FULL`] of a
    /// lattice's count.
    full_count: f32,
    rest_density: f32,
    /// The fluid pairs i < j closer than the support radius with their g_ij, a vector per
    /// block of [`BLOCK`] particles (16 bytes a pair, read twice per iteration). The solvers'
    /// cost is the gathers and adds per pair, not the memory bandwidth (BENCHMARKS.md), so each
    /// pair is kept once and the lists' skin pairs are left out.
    pairs: Vec<Vec<Pair>>,
    /// Where particle i's pairs lie in its block.
    spans: Vec<[u32; 2]>,
    /// W_ij of each pair, laid out as `pairs`, while the j-side sums of a scan ahead are
    /// taken (scratch of `prepare`).
    weights: Vec<Vec<f32>>,
    /// The chunks of the pair passes.
    layout: Layout,
    /// Per block: the largest j of its pairs and the largest j − i (scratch of `prepare`).
    block_reach: Vec<(usize, usize)>,
    /// The pair sums of `prepare` (scratch).
    moments: Vec<Moments<V>>,
    /// The chunks' spills of the pair passes, per kind of value (scratch).
    spill_moments: Vec<Vec<Moments<V>>>,
    spill_vectors: Vec<Vec<V>>,
    spill_scalars: Vec<Vec<f32>>,
    spill_viscous: Vec<Vec<Viscous<V>>>,
    /// Per particle [ρ, m/ρ] of the kernel sums (the viscous pass's; the continuity density,
    /// when on, replaces ρ for the solvers only).
    pub(crate) volumes: Vec<[f32; 2]>,
    /// The pairs' viscous sums (scratch of `viscous_forces`).
    viscous: Vec<Viscous<V>>,
    /// The change the pressure makes to each particle's source (scratch of `solve`).
    change: Vec<f32>,
    /// The next π of an iteration (scratch of `solve`).
    next: Vec<f32>,
    /// Σ_b g_ib per particle.
    wall: Vec<V>,
    /// The walls' hydrostatic push per particle ([`DfsphOptions::wall_hydrostatic`]).
    wall_push: Vec<V>,
    /// Σ_b v_b·g_ib per particle (moving walls).
    wall_flux: Vec<f32>,
    /// α_i.
    alpha: Vec<f32>,
    /// Fewer neighbours than the divergence solver needs.
    sparse: Vec<bool>,
    /// A full neighbourhood (at least [`FULL`] of a lattice's count within h, walls included):
    /// a density short of ρ0 there is an expansion, not a free surface's missing neighbours.
    full: Vec<bool>,
    /// π of the solver at work.
    pi: Vec<f32>,
    /// Pressure accelerations a(π) (scratch).
    accel: Vec<V>,
    /// ρ^adv (density solver) or Dρ^adv/Dt (divergence solver).
    source: Vec<f32>,
    /// Warm start: [π, π^v Δt] of the last step, per particle in the current order.
    warm: Vec<[f32; 2]>,
    /// The other buffer of `warm` when the fluid is re-sorted.
    warm_scratch: Vec<[f32; 2]>,
    /// Per chunk of the pair passes: the sum and the largest of the errors (scratch).
    partials: Vec<(f64, f32)>,
    /// π^v Δt of this step's divergence solve (its impulse, counted into the step's pressure).
    impulse: Vec<f32>,
    /// The last step's size (s), for the divergence solve; 0 before the first step.
    last_dt: f32,
    /// The largest step the iteration counts allow now (s), for adaptive steps
    /// ([`Dfsph::steer`]).
    step_cap: f32,
    /// The velocities the non-pressure pass read, for the loads' no-slip term (empty unless
    /// the loads are measured).
    viscous_velocity: Vec<V>,
    /// The continuity densities (empty unless [`DfsphOptions::continuity_density`]).
    continuity: Vec<f32>,
    /// The other buffer of `continuity` when the fluid is re-sorted.
    continuity_scratch: Vec<f32>,
}

impl<V: Vector> Dfsph<V> {
    /// The solvers for the derived `params` with `options`.
    pub fn new(params: &Parameters, options: DfsphOptions) -> Self {
        Self {
            options,
            full_count: {
                let ratio = params.support_radius / params.spacing;
                let lattice = if params.dimension == 2 {
                    std::f32::consts::PI * ratio * ratio
                } else {
                    4.0 / 3.0 * std::f32::consts::PI * ratio.powi(3)
                };
                FULL * lattice
            },
            rest_density: params.rest_density,
            pairs: Vec::new(),
            spans: Vec::new(),
            weights: Vec::new(),
            layout: Layout::default(),
            block_reach: Vec::new(),
            moments: Vec::new(),
            spill_moments: Vec::new(),
            spill_vectors: Vec::new(),
            spill_scalars: Vec::new(),
            spill_viscous: Vec::new(),
            volumes: Vec::new(),
            viscous: Vec::new(),
            change: Vec::new(),
            next: Vec::new(),
            wall: Vec::new(),
            wall_push: Vec::new(),
            wall_flux: Vec::new(),
            alpha: Vec::new(),
            sparse: Vec::new(),
            full: Vec::new(),
            pi: Vec::new(),
            accel: Vec::new(),
            source: Vec::new(),
            warm: Vec::new(),
            warm_scratch: Vec::new(),
            partials: Vec::new(),
            impulse: Vec::new(),
            last_dt: 0.0,
            step_cap: DFSPH_MAX_STEP,
            viscous_velocity: Vec::new(),
            continuity: Vec::new(),
            continuity_scratch: Vec::new(),
        }
    }

    /// The largest step the solvers' iteration counts allow now (s).
    pub fn step_cap(&self) -> f32 {
        self.step_cap
    }

    /// Ends a step of `dt`: the next divergence solve works on its velocities.
    pub(crate) fn end_step(&mut self, dt: f32) {
        self.last_dt = dt;
    }

    /// The densities from the density pass's kernel sums, and the [ρ, m/ρ] the viscous pass
    /// reads.
    pub(crate) fn finish_density(&mut self, fluid: &mut Fluid<V>, lists: &Neighborhoods) {
        let mass = fluid.mass;
        self.volumes.resize(fluid.len(), [0.0; 2]);
        fluid
            .density
            .par_iter_mut()
            .zip(lists.boundary_density.par_iter())
            .zip(self.volumes.par_iter_mut())
            .with_min_len(1024)
            .for_each(|((rho, &rho_b), volume)| {
                *rho = combine(mass, *rho, rho_b);
                *volume = [*rho, mass / *rho];
            });
    }

    /// The state a checkpoint keeps: [last Δt, the step cap, the warm starts (π and π^v Δt per
    /// particle, in the current order), then, with the continuity density, the densities].
    pub(crate) fn state(&self) -> Vec<f32> {
        let mut state = vec![self.last_dt, self.step_cap];
        state.extend(self.warm.iter().flatten());
        state.extend(&self.continuity);
        state
    }

    /// Continues from `values` of [`Dfsph::state`] for `n` particles (empty: start cold).
    pub(crate) fn restore(&mut self, values: &[f32], n: usize) -> Result<(), crate::error::SetupError> {
        let per_particle = if self.options.continuity_density { 3 } else { 2 };
        if values.len() == 2 + per_particle * n {
            self.last_dt = values[0];
            self.step_cap = values[1];
            let (warm, continuity) = values[2..].split_at(2 * n);
            self.warm = warm.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
            self.continuity = continuity.to_vec();
            Ok(())
        } else if !values.is_empty() {
            Err(crate::error::SetupError::InvalidParameter {
                field: "checkpoint",
                value: values.len() as f32,
                allowed: "the DFSPH state of the same particles (2 + 2 per particle values, 3 with the \
                          continuity density)",
            })
        } else {
            self.continuity.clear();
            Ok(())
        }
    }

    /// Words per particle that travel with it between ranks: the warm starts [π, π^v Δt], and
    /// the continuity density when on.
    pub(crate) fn carried(&self) -> usize {
        2 + usize::from(self.options.continuity_density)
    }

    /// Appends particle `k`'s carried words: a cold start and ρ0 before the first step.
    pub(crate) fn carry(&self, k: usize, out: &mut Vec<u32>) {
        let warm = self.warm.get(k).copied().unwrap_or([0.0; 2]);
        out.extend(warm.map(f32::to_bits));
        if self.options.continuity_density {
            out.push(self.continuity.get(k).copied().unwrap_or(self.rest_density).to_bits());
        }
    }

    /// The per-particle state anew from one row of [`Dfsph::carried`] words per particle.
    pub(crate) fn set_carried<'a>(&mut self, rows: impl Iterator<Item = &'a [u32]>) {
        self.warm.clear();
        self.continuity.clear();
        for r in rows {
            self.warm.push([f32::from_bits(r[0]), f32::from_bits(r[1])]);
            if self.options.continuity_density {
                self.continuity.push(f32::from_bits(r[2]));
            }
        }
    }

    /// [`Dfsph::state`] for the particles whose carried rows are `rows`, in order.
    pub(crate) fn state_of<'a>(&self, rows: impl Iterator<Item = &'a [u32]>) -> Vec<f32> {
        let mut state = vec![self.last_dt, self.step_cap];
        let mut continuity = Vec::new();
        for r in rows {
            state.extend([f32::from_bits(r[0]), f32::from_bits(r[1])]);
            if self.options.continuity_density {
                continuity.push(f32::from_bits(r[2]));
            }
        }
        state.extend(continuity);
        state
    }

    /// Steers the step cap by the solvers' work (SPlisHSPlasH's "CFL with iterations" rule in
    /// spirit): a step that did not converge halves it, one that needed more than
    /// [`DFSPH_BUSY_ITERATIONS`] iterations shrinks it by 10 %, one that needed fewer than
    /// [`DFSPH_IDLE_ITERATIONS`] grows it by 10 %, up to `max`. The pressure information of a
    /// Jacobi sweep travels about one support radius, so a deep column at a long step needs more
    /// iterations than the limit, and without the cap its bottom compresses and bursts; a faster
    /// growth made the 2D DFSPH tank blow up (BENCHMARKS.md).
    pub(crate) fn steer(&mut self, report: &SolverReport, dt: f32, max: f32) {
        let busiest = report.density_iterations.max(report.divergence_iterations);
        // Shrink from the step actually taken when the CFL rule held it below the cap (but by
        // no more than half the cap at once), so that a shrink takes effect.
        let cap = self.step_cap.min(dt.max(self.step_cap * 0.5));
        self.step_cap = if !report.converged {
            0.5 * cap
        } else if busiest > DFSPH_BUSY_ITERATIONS {
            0.9 * cap
        } else if busiest < DFSPH_IDLE_ITERATIONS {
            (1.1 * self.step_cap).min(max)
        } else {
            self.step_cap
        };
    }

    /// The warm-start state, reordered with the fluid (`order[k]` = old index of new slot k).
    pub(crate) fn reorder(&mut self, order: &[u32]) {
        if self.warm.len() == order.len() {
            crate::neighbors::reorder(&mut self.warm, &mut self.warm_scratch, order);
        }
        if self.continuity.len() == order.len() {
            crate::neighbors::reorder(&mut self.continuity, &mut self.continuity_scratch, order);
        }
    }

    /// The number of fluid pairs i < j closer than h of this step.
    pub fn pair_count(&self) -> usize {
        self.pairs.iter().map(Vec::len).sum()
    }

    /// The ends of this step's pairs that are not ghosts (`ghost` marks them), plus the
    /// particles that are not (their self pairs): a rank's share of the pairs a step
    /// evaluates, 2·pairs + n over the ranks.
    pub(crate) fn owned_pair_ends(&self, ghost: &[bool]) -> u64 {
        let own = |k: usize| u64::from(!ghost.get(k).copied().unwrap_or(false));
        self.spans
            .par_iter()
            .enumerate()
            .with_min_len(4096)
            .map(|(i, &[start, end])| {
                let pairs = &self.pairs[i / BLOCK][start as usize..end as usize];
                own(i) * (1 + pairs.len() as u64) + pairs.iter().map(|p| own(p.j())).sum::<u64>()
            })
            .sum()
    }

    /// This step's pairs (i, j, g_ij) in order, and α.
    #[cfg(test)]
    pub(crate) fn pairs_and_alpha(&self) -> (Vec<PairRecord>, Vec<f32>) {
        let mut out = Vec::new();
        for (i, &[start, end]) in self.spans.iter().enumerate() {
            for p in &self.pairs[i / BLOCK][start as usize..end as usize] {
                out.push((i, p.j() as u32, p.gradient::<V>().to_xyz()));
            }
        }
        (out, self.alpha.clone())
    }

    /// After [`Dfsph::prepare`] and the densities: the divergence-free solver on the current
    /// velocities with the last step's Δt (0 on the first step, which skips it).
    /// Returns (iterations, error, converged).
    pub(crate) fn divergence<H: Halo<V>>(
        &mut self,
        fluid: &mut Fluid<V>,
        peers: &mut Peers<'_, H>,
    ) -> Result<(u32, f32, bool), SimError> {
        let n = fluid.len();
        let dt = self.last_dt;
        if self.warm.len() != n {
            self.warm.clear();
            self.warm.resize(n, [0.0; 2]);
        }
        if self.options.continuity_density {
            // The step's density is the carried one (ρ0 at the start), for the solvers and for
            // every force after this.
            if self.continuity.len() != n {
                self.continuity.clear();
                self.continuity.resize(n, self.rest_density);
            }
            fluid.density.copy_from_slice(&self.continuity);
            peers.halo.ghost_scalars(&mut fluid.density)?;
        }
        self.impulse.clear();
        self.impulse.resize(n, 0.0);
        if !self.options.divergence_solver || dt <= 0.0 {
            for w in &mut self.warm {
                w[1] = 0.0;
            }
            return Ok((0, 0.0, true));
        }
        let rest = self.rest_density;
        // Dρ/Dt of the current velocities, compression only, none for sparse particles, less
        // the compression an under-dense particle may take to reach ρ0 within the step.
        self.rate(fluid, WALL);
        let warm_start = self.options.warm_start;
        let two_sided = self.options.negative_pressure;
        let floor = if two_sided { f32::NEG_INFINITY } else { 0.0 };
        self.pi.resize(n, 0.0);
        let full = &self.full;
        self.source
            .par_iter_mut()
            .zip(&mut self.pi)
            .zip(&self.sparse)
            .zip(&self.warm)
            .zip(&fluid.density)
            .zip(full)
            .for_each(|(((((s, pi), &sparse), w), &rho), &full)| {
                *s = if sparse { 0.0 } else { s.max(floor) };
                if !two_sided && full {
                    // The one-sided density solver lets fluid expand; without this allowance the
                    // divergence solver would hold every expansion for good (it stops any
                    // compression; VALIDATION.md, the cube droplet). Only with a full
                    // neighbourhood: at a free surface the short density is the missing
                    // neighbours', and the allowance would let a block drawn onto a wall by
                    // adhesion run into it.
                    *s -= (rest - rho).max(0.0) / dt;
                }
                *pi = if warm_start && (two_sided || *s > 0.0) { 0.5 * w[1] / dt } else { 0.0 };
            });
        let tolerance = self.options.max_divergence_error;
        let stop = Stop { tolerance, peak_tolerance: f32::INFINITY, min_iterations: 1 };
        let (iterations, error, _) =
            self.solve(fluid, dt, dt, |change, rate| (rate + change).max(floor) * dt / rest, stop, peers)?;
        self.apply(fluid, dt);
        for ((w, &pi), impulse) in self.warm.iter_mut().zip(&self.pi).zip(&mut self.impulse) {
            w[1] = if warm_start { pi * dt } else { 0.0 };
            *impulse = pi * dt;
        }
        Ok((iterations, error, error <= tolerance))
    }

    /// The constant-density solver on the predicted velocities (`fluid.velocity` = v*) for a
    /// step of `dt`; sets `fluid.pressure` to π_i ρ_i².
    pub(crate) fn density<H: Halo<V>>(
        &mut self,
        fluid: &mut Fluid<V>,
        dt: f32,
        peers: &mut Peers<'_, H>,
    ) -> Result<DensitySolve, SimError> {
        let n = fluid.len();
        let rest = self.rest_density;
        self.rate(fluid, WALL);
        let warm_start = self.options.warm_start;
        let two_sided = self.options.negative_pressure;
        self.pi.resize(n, 0.0);
        self.source.par_iter_mut().zip(&mut self.pi).zip(&fluid.density).zip(&self.warm).for_each(
            |(((s, pi), &rho), w)| {
                let advected = rho + dt * *s;
                *pi = if warm_start && (two_sided || advected > rest) { 0.5 * w[0] } else { 0.0 };
                *s = advected;
            },
        );
        let tolerance = self.options.max_density_error;
        let dt2 = dt * dt;
        let (floor, target) = if two_sided {
            // A closed domain's volume is fixed and the pressure hardly changes its mean density
            // (the change 2 Σ_i a_i·Σ_j g_ij is zero on a lattice): the solvable part of the
            // error is the deviation from the mean, which differs from ρ0 by the kernel sum's
            // bias on a disordered set (with ρ0 as the target the error stalls).
            let sum = self.source.iter().enumerate().filter(|&(k, _)| !peers.is_ghost(k)).map(|(_, &s)| s as f64).sum();
            let local = Totals { sum, peak: 0.0, count: peers.owned(n) };
            let all = peers.halo.totals(local)?;
            let mean = all.sum / all.count.max(1) as f64;
            (f32::NEG_INFINITY, mean as f32)
        } else {
            (0.0, rest)
        };
        let peak_tolerance = self.options.max_peak_density_error;
        let stop = Stop { tolerance, peak_tolerance, min_iterations: 2 };
        let error = |change: f32, adv: f32| (adv + change - target).max(floor) / rest;
        let (iterations, mean, peak) = self.solve(fluid, dt, dt2, error, stop, peers)?;
        // Every rank sees the same peak, so all of them count (a collective) or none.
        let mut above_peak = AbovePeak::default();
        if peak > peak_tolerance {
            let (change, source, wall, sparse, full) =
                (&self.change, &self.source, &self.wall, &self.sparse, &self.full);
            let ghost = peers.ghost;
            let local = (0..n)
                .into_par_iter()
                .with_min_len(1024)
                .filter(|&i| {
                    (ghost.is_empty() || !ghost[i]) && error(dt2 * change[i], source[i]).abs() > peak_tolerance
                })
                .fold(AbovePeak::default, |mut a, i| {
                    match (sparse[i], full[i], wall[i] != V::ZERO) {
                        (true, ..) => a.splash += 1,
                        (false, false, _) => a.free_surface += 1,
                        (false, true, true) => a.wall += 1,
                        (false, true, false) => a.bulk += 1,
                    }
                    a
                })
                .reduce(AbovePeak::default, |mut a, b| {
                    a.add(&b);
                    a
                });
            let [splash, free_surface, wall, bulk] =
                peers.halo.sums([local.splash, local.free_surface, local.wall, local.bulk])?;
            above_peak = AbovePeak { splash, free_surface, wall, bulk };
        }
        self.apply(fluid, dt);
        for (w, &pi) in self.warm.iter_mut().zip(&self.pi) {
            w[0] = if warm_start { pi } else { 0.0 };
        }
        if self.options.continuity_density {
            // ρ^{n+1} = ρ^n + Δt Dρ/Dt(v^{n+1}) at these positions: what the solve predicted.
            self.rate(fluid, 1.0);
            self.continuity.par_iter_mut().zip(&self.source).for_each(|(rho, &rate)| *rho += dt * rate);
        }
        // The step's pressure: the density solve's and the divergence solve's impulse spread
        // over the step, p = ρ² (π + π^v Δt_last/Δt).
        fluid
            .pressure
            .par_iter_mut()
            .zip(&fluid.density)
            .zip(&self.pi)
            .zip(&self.impulse)
            .for_each(|(((p, &rho), &pi), &impulse)| *p = (pi + impulse / dt) * rho * rho);
        Ok(DensitySolve { iterations, error: mean, peak, converged: mean <= tolerance, above_peak })
    }

    /// Dρ/Dt of the current velocities into `source`, the walls' term weighted by `walls`
    /// (the solvers' [`WALL`]; 1 for the density's true rate).
    fn rate(&mut self, fluid: &Fluid<V>, walls: f32) {
        let v = &fluid.velocity;
        let (pairs, spans, wall, flux) = (&self.pairs, &self.spans, &self.wall, &self.wall_flux);
        self.source.resize(fluid.len(), 0.0);
        let own = |i: usize| (v[i].dot(wall[i]) - flux[i]) * walls;
        pair_divergence(pairs, spans, &self.layout, v, own, &mut self.source, &mut self.spill_scalars);
        add_spills(&mut self.source, &self.spill_scalars, &self.layout);
    }

    /// a(π) into `accel`.
    fn accelerations(&mut self) {
        let (pairs, spans, wall, pi) = (&self.pairs, &self.spans, &self.wall, &self.pi);
        self.accel.resize(pi.len(), V::ZERO);
        let bound = self.layout.bound;
        assert!(pi.len() >= bound, "π has a value for every pair's particle");
        scatter(&mut self.accel, &mut self.spill_vectors, &self.layout, |lo, out, spill| {
            for (k, a) in out.iter_mut().enumerate() {
                let i = lo + k;
                *a = wall[i] * (-WALL * pi[i]);
            }
            for k in 0..out.len() {
                let i = lo + k;
                let own = pi[i];
                let mut sum = V::ZERO;
                let [start, end] = spans[i];
                for p in &pairs[i / BLOCK][start as usize..end as usize] {
                    // −(π_j + π_i) g_ji = +(π_i + π_j) g_ij on j.
                    let j = p.j();
                    let force = p.gradient::<V>() * (own + gather(pi, bound, j));
                    sum += force;
                    deposit(out, spill, lo, j, force);
                }
                out[k] -= sum;
            }
        });
    }

    /// Jacobi iterations on π: each computes a(π), the change it makes to the source over the
    /// step, c_i = `scale`·(Σ_j (a_i − a_j)·g_ij + a_i·Σ_b g_ib) (`scale` = Δt for the
    /// divergence solver, Δt² for the density solver) and the dimensionless error
    /// e_i = `error`(c_i, source_i); it stops when the mean error is below `tolerance` and the
    /// largest below `peak_tolerance`, after at least `min_iterations`, and otherwise moves
    /// π_i += α_i e_i ρ0/Δt². So the π it ends with is the one whose error was measured, and
    /// `accel` holds its a(π) for [`Dfsph::apply`] (no pass to recompute it). One more,
    /// unmeasured update at the end would push every compressed particle a little further each
    /// step (the one-sided error only raises π) and rock a tank at rest (VALIDATION.md). With
    /// the continuity density the final update stays (and a(π) is recomputed): without it the
    /// carried density drifts (VALIDATION.md, the square droplet).
    /// Returns (iterations, mean error, largest error).
    fn solve<H: Halo<V>>(
        &mut self,
        fluid: &Fluid<V>,
        dt: f32,
        scale: f32,
        error: impl Fn(f32, f32) -> f32 + Sync,
        stop: Stop,
        peers: &mut Peers<'_, H>,
    ) -> Result<(u32, f32, f32), SimError> {
        let Stop { tolerance, peak_tolerance, min_iterations } = stop;
        let n = fluid.len();
        let owned = peers.owned(n);
        let rest = self.rest_density;
        let gain = self.options.relaxation * rest / (dt * dt);
        let mut iterations = 0;
        // The ghosts' starting π (their warm start) from their owners.
        peers.halo.ghost_scalars(&mut self.pi)?;
        let ghost = peers.ghost;
        loop {
            self.accelerations();
            // c_i/scale = Σ_j (a_i − a_j)·g_ij + 2 a_i·Σ_b g_ib, the same pair term for both.
            let (pairs, spans, wall, accel) = (&self.pairs, &self.spans, &self.wall, &self.accel);
            self.change.resize(n, 0.0);
            let own = |i: usize| accel[i].dot(wall[i]) * WALL;
            pair_divergence(pairs, spans, &self.layout, accel, own, &mut self.change, &mut self.spill_scalars);
            // The same pass adds the spills, takes the errors and the next π (into `next`:
            // the π it stops with is the one whose error was measured), and the error sums
            // per chunk of the pair passes (a fixed summation order).
            let (alpha, source, pi, spills) = (&self.alpha, &self.source, &self.pi, &self.spill_scalars);
            let size = self.layout.size;
            self.partials.resize(n.div_ceil(size), (0.0, 0.0));
            self.next.resize(n, 0.0);
            self.change
                .par_chunks_mut(size)
                .zip(self.next.par_chunks_mut(size))
                .zip(self.partials.par_iter_mut())
                .enumerate()
                .for_each(|(c, ((change, next), partial))| {
                    add_spill(change, spills, c);
                    let mut sum = 0.0f64;
                    let mut peak = 0.0f32;
                    for (k, (&change, next)) in change.iter().zip(next).enumerate() {
                        let i = c * size + k;
                        let e = error(scale * change, source[i]);
                        *next = pi[i] + alpha[i] * e * gain;
                        // A ghost's error is its owner's to count.
                        let e = if ghost.is_empty() || !ghost[i] { e.abs() } else { 0.0 };
                        sum += e as f64;
                        peak = peak.max(e);
                    }
                    *partial = (sum, peak);
                });
            let local = Totals {
                sum: self.partials.iter().map(|s| s.0).sum::<f64>(),
                peak: self.partials.iter().map(|s| s.1).fold(0.0f32, f32::max),
                count: owned,
            };
            // The totals over the ranks, and the ghosts' next π from their owners.
            let all = peers.halo.iteration(&mut self.next, local)?;
            let mean = (all.sum / all.count.max(1) as f64) as f32;
            let peak = all.peak;
            iterations += 1;
            // A mean error of 100 % is a diverging iteration (a converging one starts below a
            // few percent): stop while π is finite, so that the caller can say so.
            let stop = (mean <= tolerance && peak <= peak_tolerance && iterations >= min_iterations)
                || iterations >= self.options.max_iterations
                || mean >= DIVERGING
                || mean.is_nan();
            if stop && !self.options.continuity_density {
                return Ok((iterations, mean, peak));
            }
            std::mem::swap(&mut self.pi, &mut self.next);
            if stop {
                // The continuity density keeps the last update (see the doc above).
                self.accelerations();
                return Ok((iterations, mean, peak));
            }
        }
    }

    /// v += Δt a(π), with the a(π) of the solve's last iteration.
    fn apply(&mut self, fluid: &mut Fluid<V>, dt: f32) {
        fluid.velocity.par_iter_mut().zip(&self.accel).for_each(|(v, &a)| *v += a * dt);
    }
}

/// When a solve stops: a mean error at most `tolerance`, no particle's above `peak_tolerance`,
/// after at least `min_iterations`.
#[derive(Debug, Clone, Copy)]
struct Stop {
    tolerance: f32,
    peak_tolerance: f32,
    min_iterations: u32,
}
