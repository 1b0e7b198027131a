//! Domain decomposition: one run split between ranks (MPI processes, or threads standing for
//! them), each owning the fluid in a range of an order of the neighbour grid's cells
//! ([`Partition`]: a Hilbert curve, whose ranges are compact regions, or the linear order's
//! slabs, whichever leaves the busiest rank less to hold) and holding copies — ghosts — of the
//! other ranks' particles near its region, and the boundary particles near it.
//!
//! **The same result as one process, bit for bit.** A particle's sums run over its neighbour
//! list in the list's order, which is the order of the grid's sorted slots: cells in linear
//! order, and within a cell the order the particles had before the sort (a stable counting
//! sort). Each rank keeps its particles — owned and ghosts — in that global order: every particle
//! carries its key, which compares as its index in the whole run's sorted arrays at the last
//! rebuild. At a rebuild the owned particles are sorted by (cell, key), which is the
//! single-process sort restricted to them, and keyed anew by (cell, place within the cell) — a
//! cell has one owner, so no rank needs another's counts; ghosts arrive with their new keys and
//! are merged by key. The local grid has the run's geometry, so a particle's list holds the same
//! neighbours in the same order as in one process, and every per-particle sum rounds the same.
//! Reductions over the ranks are maxima and minima (exact in any order) and counts; the mean
//! density error's sum is grouped by rank, so the report's mean may differ in its last bits.
//! This holds for the weakly compressible solver, with every force, obstacle and moving wall,
//! with rigid bodies, and with emitters and sinks.
//!
//! **Rigid bodies.** Every rank holds every body particle (a body's particles are few beside
//! the fluid) and runs the same rigid-body engine: the fluid's loads are summed exactly
//! ([`crate::loads`]: fixed-point integers, which add up the same in any grouping), each
//! rank's share added over the ranks, so every rank moves every body as one process does,
//! bit for bit. The boundary is sorted at each list build by (cell, the slot each particle was
//! built in), an order of the positions alone, which each rank finds for its part; a new split
//! sends the static particles to their new holders and each rank keeps its body particles. A
//! split run's checkpoint keeps the engine and the bodies' reference positions, not the
//! boundary's order, which a restore sorts anew.
//! A rank holds the boundary particles of its cells and of the cells whose fluid it holds as
//! ghosts, in the whole boundary's order, so each fluid particle meets its boundary neighbours
//! in the same order too; a new split sends them to their new holders.
//!
//! **Ghosts, two layers deep.** The lists are built at a rebuild and kept until some particle
//! has moved half the skin (the Verlet scheme of [`crate::World`]). A rank's owned particles
//! read their neighbours' densities and pressures; those neighbours' densities read theirs. So
//! a rank holds every particle whose cell lies within two stencils of one of its cells (x ±
//! 2·[`crate::neighbors::X_SPLIT`] cells, y and z ± 2), computes densities for all of them (the
//! outer layer's are incomplete and never read by an owned particle), and after each step only
//! the positions and velocities of the ghosts are exchanged, each rank with its neighbours only
//! (the ranks it sends ghosts to and those it holds ghosts of: [`Communicator::exchange`],
//! non-blocking sends under MPI); surface tension reads its neighbours' normals and takes a
//! third layer. A rebuild's migration and new ghost layers go through an all-to-all, since
//! the new neighbours are not known before it.
//!
//! **Balance.** At each rebuild the ranks compare their particle counts; when the largest
//! exceeds the mean by more than [`REBALANCE`], the cells are split anew by the particles in
//! each ([`Partition::balanced`]), and particles migrate to their new owners, the boundary
//! to its new holders.
//!
//! **Start.** A run from its scene ([`Distributed::from_scene`]) never holds the whole fluid
//! on a rank: each rank visits the scene's lattice twice, counting the particles of each cell,
//! then keeping those of its own cells, with their indices in the whole sampling as ids and
//! keys — the particles it would keep of the whole world ([`Distributed::new`]), in its order.
//!
//! **Checkpoints**: [`Distributed::state`] gathers the single-process [`WorldState`]; a world
//! restored from one (on any number of ranks) is split by the cells of its last list build,
//! and every rank rebuilds its part of those lists from the same positions. One taken right
//! after an emitter or a sink changed the particles has no list build (one process's has none
//! either): it is split by the cells of its positions and rebuilds at its first step, as a fresh
//! world does.
//!
//! **Emitters and sinks.** Every rank runs the same emitters and creates every layer, keeping
//! the particles of the cells it owns; they take the run's next ids, and keys after every
//! cell's in the order of their ids ([`created_key`]) — where one process appends them — so
//! the next rebuild sorts them into the single-process order. A rank's sinks remove its owned
//! particles (its ghosts are replaced at that rebuild), and the removals are summed over the
//! ranks, so every rank's counts are the run's. A run from its scene opens the emitters once
//! each rank holds its fluid, the new ids after the whole sampling's.
//!
//! **Periodic axes**: the ghost layers wrap around them as the stencil does, and ghosts keep
//! their wrapped positions (the passes take the nearest image).
//!
//! **DFSPH.** Both solvers' iterations read π and the pressure accelerations a(π) of each
//! particle's neighbours, and a neighbour's a(π) reads π of its own neighbours: two layers,
//! as above. So the ghosts' π comes from their owners before a solve and after each Jacobi
//! update, from the neighbours only, and the ranks' error sums, peaks and counts are gathered
//! ([`Halo::iteration`]); every rank stops at the same iteration, on the errors of all the
//! run's particles. The predicted velocities v* (whose viscous terms a ghost cannot
//! complete) come from the owners before the density solve, the carried densities when
//! `continuity_density` is on, and the warm starts travel with a particle when it migrates.
//! The pair passes group their sums in chunks of the rank's particles, which are a part of the
//! run's, so DFSPH on several ranks rounds differently from one process and agrees with it
//! within the solver's tolerance (the tests hold it to what the tolerance and rounding allow;
//! on one rank it is bit-identical).

pub mod comm;
mod partition;

pub use comm::{CommError, Communicator, ThreadComm};
pub use partition::{Curve, Partition};

use std::time::{Duration, Instant};

use rayon::prelude::*;

use crate::error::{SetupError, SimError};
use crate::fluid::Fluid;
use crate::io::particles::ParticleFrame;
use crate::loads::LoadSum;
use crate::neighbors::X_SPLIT;
use crate::scene::Scene;
use crate::vector::Vector;
use crate::world::{Halo, Maxima, Moved, StepReport, Totals, World, WorldState};
use comm::{join_u64, split_u64};

/// The imbalance, max/mean − 1 of the ranks' particle counts, above which a rebuild splits the
/// cells anew.
pub const REBALANCE: f64 = 0.05;

/// What the exchanges of a run cost, summed since the start.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ExchangeStats {
    /// Particles this rank owns now.
    pub owned: usize,
    /// Ghosts this rank holds now.
    pub ghosts: usize,
    /// Boundary particles this rank holds now (those near its cells).
    pub boundary: usize,
    /// 32-bit words this rank sent to the others, summed over the steps.
    pub words_sent: u64,
    /// Wall time in the collectives (waiting for the other ranks included).
    pub time: Duration,
    /// Rebuilds that split the cells anew.
    pub rebalances: u64,
    /// Particles that moved to another rank.
    pub migrated: u64,
}

/// One rank's part of a domain-decomposed run: its world (owned particles and ghosts) and its
/// exchanges with the other ranks.
#[derive(Debug)]
pub struct Distributed<V: Vector, C: Communicator> {
    /// This rank's world: its particles in the run's order, with the ghosts among them.
    pub world: World<V>,
    halo: Exchange<C>,
    /// The fluid particles the last step moved, over the ranks.
    stepped: usize,
}

#[derive(Debug)]
struct Exchange<C: Communicator> {
    comm: C,
    /// Ghost layers: stencils around an owned cell.
    layers: usize,
    /// The order the cells are cut along, if one is imposed.
    curve: Option<Curve>,
    partition: Option<Partition>,
    /// Per local slot, the particle's index in the run's order at the last rebuild.
    keys: Vec<u64>,
    /// Per boundary particle held, its index in the whole boundary.
    boundary_key: Vec<u32>,
    /// Per rank, the local slots of the owned particles it holds as ghosts, in its order.
    send: Vec<Vec<u32>>,
    /// Per rank, the local slots of the ghosts it owns, in the order it sends them.
    recv: Vec<Vec<u32>>,
    /// The step and time being taken, for errors.
    step: u64,
    time: f64,
    /// Owned particles outside the grid's box at the last rebuild, over the ranks.
    outside: usize,
    stats: ExchangeStats,
}

/// Words of a particle record: key (2), id, position, velocity, and the solver's `carried`
/// words.
fn record_words<V: Vector>(carried: usize) -> usize {
    3 + 2 * V::DIM + carried
}

impl<V: Vector, C: Communicator> Distributed<V, C> {
    /// This rank's part of the run of `world`: every rank passes the same world, as built from
    /// the same scene (checked), and keeps the particles of its cells.
    pub fn new(world: World<V>, comm: C) -> Result<Self, SetupError> {
        Self::split(world, comm, None)
    }

    /// [`Distributed::new`] with the cells always cut along `curve` instead of along whichever
    /// order leaves the busiest rank less to hold: for comparing the two.
    pub fn with_curve(world: World<V>, comm: C, curve: Curve) -> Result<Self, SetupError> {
        Self::split(world, comm, Some(curve))
    }

    /// This rank's part of the run of `scene` from its start, every rank passing the same scene
    /// (checked) and `empty`, the scene's [`Scene::build_without_fluid`]: each rank visits the
    /// fluid's positions twice — counting the particles of each cell, then keeping those of its
    /// own cells — so no rank holds the whole fluid. The same run as
    /// `Distributed::new(scene.build()?, comm)`, particle for particle.
    pub fn from_scene(mut empty: World<V>, scene: &Scene<V>, mut comm: C) -> Result<Self, SetupError> {
        if !empty.fluid.is_empty() || empty.step > 0 {
            return Err(SetupError::Distribution {
                message: "a split run starts from its scene's world without fluid (Scene::build_without_fluid)".into(),
            });
        }
        let images = empty.periodicity();
        let grid = empty.grid();
        let dims = grid.dims();
        let cell = |p: V| {
            let c = grid.cell_of(p).0;
            c[0] + dims[0] * (c[1] + dims[1] * c[2])
        };
        let mut counts = vec![0u32; grid.cell_count()];
        let mut hash = crc32fast::Hasher::new();
        scene.visit_fluid(|p| {
            let p = images.wrap(p);
            hash_position(&mut hash, p);
            counts[cell(p)] += 1;
        })?;
        same_scene(&mut comm, hash, &empty)?;
        let layers = layers_of(&empty);
        let partition = split_cells(&empty, &counts, layers, comm.size(), None);
        drop(counts);
        let me = comm.rank();
        let (mut position, mut id) = (Vec::new(), Vec::new());
        let mut k = 0u32;
        scene.visit_fluid(|p| {
            let p = images.wrap(p);
            if partition.owner(cell(p)) == me {
                position.push(p);
                id.push(k);
            }
            k += 1;
        })?;
        // At rest at ρ0, as `Scene::build` samples them.
        empty.fluid = Fluid { id, ..Fluid::new(position, empty.fluid.mass, empty.params.rest_density) };
        let keys = empty.fluid.id.iter().map(|&k| u64::from(k)).collect();
        empty.ghost = vec![false; empty.fluid.len()];
        let size = comm.size();
        let layout =
            Layout { layers, curve: None, partition, keys, send: vec![Vec::new(); size], recv: vec![Vec::new(); size] };
        let mut run = Self::settle(empty, comm, layout, None)?;
        // The emitters open now, their particles' ids after the whole fluid's, as in one process.
        let domain = (scene.domain_lo, scene.domain_hi);
        run.world
            .open_with(&scene.emitters, &scene.sinks, domain, k, &mut run.halo)
            .map_err(|e| SetupError::Distribution { message: e.to_string() })?;
        Ok(run)
    }

    fn split(mut world: World<V>, mut comm: C, curve: Option<Curve>) -> Result<Self, SetupError> {
        // A checkpoint taken where the lists were to be rebuilt (an emitter or a sink had just
        // changed the particles) resumes as a fresh world does: rebuilding at its first step.
        let restored = world.step > 0 && world.reference().is_some();
        if world.step > 0 && !restored && world.first_body_solid().is_some() {
            return Err(SetupError::Distribution {
                message: "a checkpoint with rigid bodies without the positions of its last list build cannot be \
                          split between ranks; resume it in one process"
                    .into(),
            });
        }
        let mut hash = crc32fast::Hasher::new();
        for &x in &world.fluid.position {
            hash_position(&mut hash, x);
        }
        same_scene(&mut comm, hash, &world)?;
        let layers = layers_of(&world);
        // Every rank holds every particle, in the run's order: split by the cells (those of the
        // last list build for a resumed world), keep this rank's. A fresh world's first step
        // rebuilds and exchanges the ghosts; a resumed one keeps its ghosts from the start,
        // since every rank can tell who holds what.
        let basis = if restored { world.reference().expect("checked").to_vec() } else { world.fluid.position.clone() };
        let cells: Vec<usize> = cells_of(&world, &basis).into_iter().map(|c| c.0).collect();
        let mut counts = vec![0u32; world.grid().cell_count()];
        for &c in &cells {
            counts[c] += 1;
        }
        let (me, size) = (comm.rank(), comm.size());
        let partition = split_cells(&world, &counts, layers, size, curve);
        let owner: Vec<usize> = cells.iter().map(|&c| partition.owner(c)).collect();
        let (mut local, mut ghost) = (Vec::new(), Vec::new());
        let (mut send, mut recv) = (vec![Vec::new(); size], vec![Vec::new(); size]);
        let mut targets = vec![false; size];
        let periodic = periodic_axes(&world);
        for (k, &cell) in cells.iter().enumerate() {
            let slot = local.len() as u32;
            if owner[k] == me {
                local.push(k);
                ghost.push(false);
                if restored {
                    ghost_targets(&partition, periodic, layers, cell, me, &mut targets);
                    for (r, _) in targets.iter().enumerate().filter(|&(_, &t)| t) {
                        send[r].push(slot);
                    }
                }
            } else if restored {
                ghost_targets(&partition, periodic, layers, cell, owner[k], &mut targets);
                if targets[me] {
                    local.push(k);
                    ghost.push(true);
                    recv[owner[k]].push(slot);
                }
            }
        }
        let keys: Vec<u64> = local.iter().map(|&k| k as u64).collect();
        let carried = world.solver.carried();
        let mut rows = Vec::with_capacity(local.len() * carried);
        for &k in &local {
            world.solver.carry(k, &mut rows);
        }
        world.solver.set_carried(rows.chunks_exact(carried.max(1)));
        let fluid = &mut world.fluid;
        fluid.position = local.iter().map(|&k| fluid.position[k]).collect();
        fluid.velocity = local.iter().map(|&k| fluid.velocity[k]).collect();
        fluid.id = local.iter().map(|&k| fluid.id[k]).collect();
        resize_fields(fluid);
        world.ghost = ghost;
        let reference = restored.then(|| local.iter().map(|&k| basis[k]).collect());
        Self::settle(world, comm, Layout { layers, curve, partition, keys, send, recv }, reference)
    }

    /// The rank's part from its particles and `layout`: the boundary near its cells kept, and
    /// for a resumed run the lists rebuilt at the positions of their last build, `reference`.
    fn settle(mut world: World<V>, comm: C, layout: Layout, reference: Option<Vec<V>>) -> Result<Self, SetupError> {
        let Layout { layers, curve, partition, keys, send, recv } = layout;
        let me = comm.rank();
        let owned = world.ghost.iter().filter(|&&g| !g).count();
        let ghosts = world.ghost.len() - owned;
        // The boundary particles near this rank's cells.
        let periodic = periodic_axes(&world);
        let boundary_cells = cells_of(&world, &world.boundary.position);
        let mut targets = vec![false; comm.size()];
        let mut boundary_key = Vec::new();
        let mut holders_of = usize::MAX;
        // Every rank holds every body particle (a body's load is summed over the ranks, and
        // every rank moves every body the same way).
        let point = &world.boundary.point;
        for (b, &(cell, _)) in boundary_cells.iter().enumerate() {
            if cell != holders_of {
                boundary_holders(&partition, periodic, layers, cell, &mut targets);
                holders_of = cell;
            }
            if targets[me] || point[b] != crate::boundary::STATIC {
                boundary_key.push(b as u32);
            }
        }
        let keep: Vec<usize> = boundary_key.iter().map(|&b| b as usize).collect();
        let part = world.boundary.select(&keep);
        let restored_bodies = reference.is_some() && world.first_body_solid().is_some();
        if let Some(bodies) = world.coupling_mut() {
            // The keys are the slots the particles were built in, which every list build sorts by.
            let built = bodies.built_slots();
            boundary_key = keep.iter().map(|&b| built[b]).collect();
            let mut part = part;
            if restored_bodies {
                // The lists below are rebuilt where the checkpoint's were, the bodies' particles
                // with them.
                bodies.at_reference(&mut part);
            }
            world.set_boundary_with_bodies(part, boundary_key.clone());
        } else if !world.set_boundary(part) {
            return Err(SetupError::Distribution { message: "the boundary was not in its grid's order".into() });
        }
        if let Some(reference) = reference {
            if !world.rebuild_lists_at(reference) {
                return Err(SetupError::Distribution {
                    message: "the checkpoint's particles are not in the order of its last list build".into(),
                });
            }
        }
        if restored_bodies {
            world.place_bodies();
        }
        Ok(Self {
            world,
            stepped: 0,
            halo: Exchange {
                comm,
                layers,
                curve,
                partition: Some(partition),
                keys,
                boundary_key,
                send,
                recv,
                step: 0,
                time: 0.0,
                outside: 0,
                stats: ExchangeStats { owned, ghosts, boundary: keep.len(), ..Default::default() },
            },
        })
    }

    /// This rank.
    pub fn rank(&self) -> usize {
        self.halo.comm.rank()
    }

    /// The number of ranks.
    pub fn size(&self) -> usize {
        self.halo.comm.size()
    }

    /// The communicator, for the caller's own collectives between steps.
    pub fn comm(&mut self) -> &mut C {
        &mut self.halo.comm
    }

    /// The communicator back, when the run is done with it.
    pub fn into_comm(self) -> C {
        self.halo.comm
    }

    /// What the exchanges cost so far.
    pub fn stats(&self) -> ExchangeStats {
        self.halo.stats
    }

    /// The current partition of the grid's cells.
    pub fn partition(&self) -> Option<&Partition> {
        self.halo.partition.as_ref()
    }

    /// Advances the run by one step, every rank together; the report is the whole run's.
    pub fn step(&mut self) -> Result<StepReport, SimError> {
        self.halo.step = self.world.step + 1;
        self.halo.time = self.world.time;
        let mut report = self.world.step_with(&mut self.halo)?;
        // Pair counts of the owned particles, over the ranks (before the emitters and sinks
        // change the particles the lists were built for).
        let ghost = &self.world.ghost;
        let lists = self.world.neighborhoods();
        let (mut fluid_pairs, mut boundary_pairs) = (0u64, 0u64);
        for (k, &g) in ghost.iter().enumerate() {
            if !g {
                if !lists.fluid.is_empty() {
                    fluid_pairs += lists.fluid.of(k).len() as u64;
                }
                boundary_pairs += lists.boundary.of(k).len() as u64;
            }
        }
        if let (true, Some(dfsph)) = (lists.fluid.is_empty(), self.world.solver.dfsph()) {
            // DFSPH's pairs straight from the grid, without fluid lists.
            fluid_pairs = dfsph.owned_pair_ends(ghost);
        }
        let start = Instant::now();
        let [a, b] = split_u64(fluid_pairs);
        let [c, d] = split_u64(boundary_pairs);
        let [e, f] = split_u64(self.halo.stats.owned as u64);
        let all = self.halo.comm.all_gather(&[a, b, c, d, e, f]).map_err(|e| self.halo.fail(e))?;
        self.halo.stats.time += start.elapsed();
        report.fluid_pairs = all.iter().map(|w| join_u64(w[0], w[1]) as usize).sum();
        report.boundary_pairs = all.iter().map(|w| join_u64(w[2], w[3]) as usize).sum();
        report.outside_grid = self.halo.outside;
        self.stepped = all.iter().map(|w| join_u64(w[4], w[5]) as usize).sum();
        self.world.end_step(report.dt, &mut self.halo)?;
        Ok(report)
    }

    /// The fluid particles the last step moved, over the ranks (emitters and sinks change the
    /// count between steps).
    pub fn stepped(&self) -> usize {
        self.stepped
    }

    /// Steps until the simulated time reaches `end` (s); returns the last report.
    pub fn run_until(&mut self, end: f64) -> Result<Option<StepReport>, SimError> {
        let mut last = None;
        while self.world.time < end {
            last = Some(self.step()?);
        }
        Ok(last)
    }

    /// The whole run's state on rank `root` (`None` on the others), as one process would hold
    /// it: what [`World::state`] gives, for a checkpoint that resumes with any number of ranks
    /// or in one process.
    pub fn state(&mut self, root: usize) -> Result<Option<WorldState<V>>, CommError> {
        let d = V::DIM;
        // The lists' positions, unless some rank's are to be rebuilt (its emitters or sinks
        // changed its particles): then the checkpoint has none, as one process's would.
        let unlisted = comm::any(&mut self.halo.comm, self.world.reference().is_none())?;
        let reference = if unlisted { None } else { self.world.reference().map(<[V]>::to_vec) };
        let (fluid, solver) = (&self.world.fluid, &self.world.solver);
        let words = 3 + 3 * d + solver.carried();
        let encode = |k: usize, out: &mut Vec<u32>| {
            let r = reference.as_ref().map_or(fluid.position[k], |r| r[k]);
            for v in [fluid.position[k], fluid.velocity[k], r] {
                out.extend((0..d).map(|a| v.get(a).to_bits()));
            }
            solver.carry(k, out);
        };
        let Some(rows) = owned_rows_on(&self.world, &mut self.halo, root, words, encode)? else { return Ok(None) };
        let vector = |r: &[u32], at: usize| V::from_fn(|a| f32::from_bits(r[at + a]));
        Ok(Some(WorldState {
            step: self.world.step,
            time: self.world.time,
            rebuilds: self.world.rebuilds,
            position: rows.iter().map(|r| vector(r, 3)).collect(),
            velocity: rows.iter().map(|r| vector(r, 3 + d)).collect(),
            id: rows.iter().map(|r| r[2]).collect(),
            reference: reference.map(|_| rows.iter().map(|r| vector(r, 3 + 2 * d)).collect()),
            solver_state: self.world.solver.state_of(rows.iter().map(|r| &r[3 + 3 * d..])),
            flow: self.world.flow(),
            bodies: self.world.split_bodies_state(),
        }))
    }

    /// This rank's particles as a piece of the run's frame, by id, with their ids: what a
    /// rank writes of a parallel VTU frame ([`crate::io::particles::write_pvtu`]).
    pub fn piece(&self) -> (ParticleFrame, Vec<u32>) {
        let ghost = &self.world.ghost;
        ParticleFrame::piece_of(&self.world.fluid, self.world.time, |k| !ghost.get(k).copied().unwrap_or(false))
    }

    /// The whole run's fluid on rank `root`, in the order one process would hold it (`None` on
    /// the other ranks): positions, velocities, ids, densities, pressures and accelerations.
    pub fn gather(&mut self, root: usize) -> Result<Option<Fluid<V>>, CommError> {
        let d = V::DIM;
        let fluid = &self.world.fluid;
        let words = 3 + 3 * d + 2;
        let encode = |k: usize, out: &mut Vec<u32>| {
            for v in [fluid.position[k], fluid.velocity[k], fluid.acceleration[k]] {
                out.extend((0..d).map(|a| v.get(a).to_bits()));
            }
            out.push(fluid.density[k].to_bits());
            out.push(fluid.pressure[k].to_bits());
        };
        let mass = fluid.mass;
        let Some(rows) = owned_rows_on(&self.world, &mut self.halo, root, words, encode)? else { return Ok(None) };
        let vector = |r: &[u32], at: usize| V::from_fn(|a| f32::from_bits(r[at + a]));
        let mut out = Fluid::new(rows.iter().map(|r| vector(r, 3)).collect(), mass, 0.0);
        out.velocity = rows.iter().map(|r| vector(r, 3 + d)).collect();
        out.acceleration = rows.iter().map(|r| vector(r, 3 + 2 * d)).collect();
        out.id = rows.iter().map(|r| r[2]).collect();
        out.density = rows.iter().map(|r| f32::from_bits(r[3 + 3 * d])).collect();
        out.pressure = rows.iter().map(|r| f32::from_bits(r[4 + 3 * d])).collect();
        Ok(Some(out))
    }
}

/// Every rank's owned particles on rank `root` as rows of `words` words — key, id, then
/// what `encode(slot, row)` appends — sorted by key: the order one process holds them in.
/// `None` on the other ranks.
fn owned_rows_on<V: Vector, C: Communicator>(
    world: &World<V>,
    halo: &mut Exchange<C>,
    root: usize,
    words: usize,
    encode: impl Fn(usize, &mut Vec<u32>),
) -> Result<Option<Rows>, CommError> {
    let mut mine = Vec::with_capacity(halo.stats.owned * words);
    for (k, &g) in world.ghost.iter().enumerate() {
        if !g {
            mine.extend_from_slice(&split_u64(halo.keys[k]));
            mine.push(world.fluid.id[k]);
            encode(k, &mut mine);
        }
    }
    let mut send = vec![Vec::new(); halo.comm.size()];
    send[root] = mine;
    let received = halo.comm.all_to_all(send)?;
    if halo.comm.rank() != root {
        return Ok(None);
    }
    let flat = received.concat();
    let mut order: Vec<usize> = (0..flat.len() / words).collect();
    order.sort_unstable_by_key(|&i| join_u64(flat[i * words], flat[i * words + 1]));
    Ok(Some(Rows { flat, order, words }))
}

/// Rows gathered by [`owned_rows_on`], in key order.
struct Rows {
    flat: Vec<u32>,
    order: Vec<usize>,
    words: usize,
}

impl Rows {
    fn iter(&self) -> impl Iterator<Item = &[u32]> + '_ {
        self.order.iter().map(|&i| &self.flat[i * self.words..(i + 1) * self.words])
    }
}

/// How a rank's part is laid out when it starts: the split, the keys of its particles, and who
/// holds whose ghosts.
struct Layout {
    layers: usize,
    curve: Option<Curve>,
    partition: Partition,
    keys: Vec<u64>,
    send: Vec<Vec<u32>>,
    recv: Vec<Vec<u32>>,
}

/// Ghost layers, in stencils: two (densities, then the forces that read them), three with
/// surface tension (whose forces read the neighbours' normals).
fn layers_of<V: Vector>(world: &World<V>) -> usize {
    if world.forces.surface_tension.is_some() {
        3
    } else {
        2
    }
}

fn hash_position<V: Vector>(hash: &mut crc32fast::Hasher, x: V) {
    for a in 0..V::DIM {
        hash.update(&x.get(a).to_le_bytes());
    }
}

/// Checks that every rank runs the same scene: `hash` of its particles' positions, completed
/// with the parameters and the whole boundary's size, is the same on every rank.
fn same_scene<V: Vector, C: Communicator>(
    comm: &mut C,
    mut hash: crc32fast::Hasher,
    world: &World<V>,
) -> Result<(), SetupError> {
    hash.update(format!("{:?}", world.params).as_bytes());
    hash.update(&(world.boundary.position.len() as u64).to_le_bytes());
    let hash = hash.finalize();
    let all = comm.all_gather(&[hash]).map_err(|e| SetupError::Distribution { message: e.to_string() })?;
    match all.iter().position(|h| h[0] != hash) {
        Some(r) => Err(SetupError::Distribution {
            message: format!(
                "rank {} built a different scene than rank {r} (check that every rank reads the same file with the \
                 same --set overrides)",
                comm.rank()
            ),
        }),
        None => Ok(()),
    }
}

/// The linear cell of each position in the world's grid, and whether it lies inside the box.
fn cells_of<V: Vector>(world: &World<V>, positions: &[V]) -> Vec<(usize, bool)> {
    let grid = world.grid();
    let dims = grid.dims();
    positions
        .iter()
        .map(|&p| {
            let (c, inside) = grid.cell_of(p);
            (c[0] + dims[0] * (c[1] + dims[1] * c[2]), inside)
        })
        .collect()
}

/// The cells `c − r ..= c + r` along an axis of `n` cells, as at most two ranges: clipped to
/// the grid, or wrapped around it on a periodic axis.
fn axis_ranges(c: usize, r: usize, n: usize, periodic: bool) -> [Option<(usize, usize)>; 2] {
    if !periodic {
        return [Some((c.saturating_sub(r), (c + r).min(n - 1))), None];
    }
    if 2 * r + 1 >= n {
        return [Some((0, n - 1)), None];
    }
    match (c.checked_sub(r), c + r) {
        (None, hi) => [Some((0, hi)), Some((n + c - r, n - 1))],
        (Some(lo), hi) if hi >= n => [Some((lo, n - 1)), Some((0, hi - n))],
        (Some(lo), hi) => [Some((lo, hi)), None],
    }
}

/// The split of `world`'s grid cells, with `counts` particles each, between `ranks` ranks: the
/// ranges of the Hilbert curve or of the linear order, whichever leaves the busiest rank the
/// fewer particles to hold, owned and ghosts (the Hilbert curve on a tie). The slabs of the
/// linear order win for a few ranks across a flat domain; the curve's compact regions as the
/// ranks grow. `curve`, if given, is taken instead.
fn split_cells<V: Vector>(
    world: &World<V>,
    counts: &[u32],
    layers: usize,
    ranks: usize,
    curve: Option<Curve>,
) -> Partition {
    let (dims, periodic) = (world.grid().dims(), periodic_axes(world));
    if let Some(curve) = curve {
        return Partition::balanced(counts, dims, ranks, curve);
    }
    let hilbert = Partition::balanced(counts, dims, ranks, Curve::Hilbert);
    if ranks == 1 {
        return hilbert;
    }
    let linear = Partition::balanced(counts, dims, ranks, Curve::Linear);
    let busiest = |p: &Partition| -> u64 {
        let cells: Vec<usize> = (0..counts.len()).filter(|&c| counts[c] > 0).collect();
        let held = cells
            .par_chunks(4096)
            .map(|chunk| {
                let (mut held, mut targets) = (vec![0u64; ranks], vec![false; ranks]);
                for &cell in chunk {
                    let owner = p.owner(cell);
                    ghost_targets(p, periodic, layers, cell, owner, &mut targets);
                    held[owner] += counts[cell] as u64;
                    for (r, _) in targets.iter().enumerate().filter(|&(_, &t)| t) {
                        held[r] += counts[cell] as u64;
                    }
                }
                held
            })
            .reduce(|| vec![0u64; ranks], |a, b| a.iter().zip(&b).map(|(x, y)| x + y).collect());
        held.into_iter().max().unwrap_or(0)
    };
    if busiest(&linear) < busiest(&hilbert) {
        linear
    } else {
        hilbert
    }
}

/// A particle's key from its cell at a rebuild and its place among the cell's particles: keys
/// compare as the particles' indices in the whole run's sorted arrays (cells in linear order,
/// each in the order the sort keeps).
fn cell_key(cell: usize, place: u64) -> u64 {
    debug_assert!(place < 1 << 32 && (cell as u64) < u64::from(u32::MAX));
    ((cell as u64) << 32) | place
}

/// The key of a particle an emitter created since the last rebuild: after every cell's
/// ([`cell_key`]), in the order of the ids, which is the order one process appends them in.
fn created_key(id: u32) -> u64 {
    (u64::from(u32::MAX) << 32) | u64::from(id)
}

/// Marks in `targets` the ranks other than `owner` that own a cell within `layers` stencils of
/// linear cell `cell` (x ± layers·X_SPLIT cells, y and z ± layers, around periodic axes): those
/// that hold a particle in `cell` as a ghost.
fn ghost_targets(
    partition: &Partition,
    periodic: [bool; 3],
    layers: usize,
    cell: usize,
    owner: usize,
    targets: &mut [bool],
) {
    let dims = partition.dims();
    let (cx, cy, cz) = (cell % dims[0], (cell / dims[0]) % dims[1], cell / (dims[0] * dims[1]));
    let xs = axis_ranges(cx, layers * X_SPLIT, dims[0], periodic[0]);
    let ys = axis_ranges(cy, layers, dims[1], periodic[1]);
    let zs = axis_ranges(cz, layers, dims[2], periodic[2]);
    targets.iter_mut().for_each(|t| *t = false);
    for (z0, z1) in zs.into_iter().flatten() {
        for (y0, y1) in ys.into_iter().flatten() {
            for (x0, x1) in xs.into_iter().flatten() {
                partition.mark_owners([x0, y0, z0], [x1, y1, z1], targets);
            }
        }
    }
    targets[owner] = false;
}

/// Marks in `targets` the ranks that hold the boundary particles of linear cell `cell`: its
/// owner, and the ranks that hold the cell's fluid as ghosts — every rank with an owned cell
/// within `layers` stencils, so every fluid particle whose density a rank completes finds its
/// boundary neighbours there.
fn boundary_holders(partition: &Partition, periodic: [bool; 3], layers: usize, cell: usize, targets: &mut [bool]) {
    let owner = partition.owner(cell);
    ghost_targets(partition, periodic, layers, cell, owner, targets);
    targets[owner] = true;
}

/// The grid's periodic axes.
fn periodic_axes<V: Vector>(world: &World<V>) -> [bool; 3] {
    let images = world.periodicity();
    std::array::from_fn(|a| a < V::DIM && images.is_periodic(a))
}

/// The per-particle fields the step recomputes, sized to the particles.
fn resize_fields<V: Vector>(fluid: &mut Fluid<V>) {
    let n = fluid.position.len();
    fluid.acceleration.resize(n, V::ZERO);
    fluid.density.resize(n, 0.0);
    fluid.pressure.resize(n, 0.0);
}

impl<C: Communicator> Exchange<C> {
    fn fail(&self, e: CommError) -> SimError {
        SimError::Communication { step: self.step, time: self.time, what: e.to_string() }
    }

    /// Sends and receives, counting the words and the time.
    fn exchange(&mut self, send: Vec<Vec<u32>>) -> Result<Vec<Vec<u32>>, SimError> {
        let me = self.comm.rank();
        self.stats.words_sent +=
            send.iter().enumerate().filter(|&(r, _)| r != me).map(|(_, b)| b.len() as u64).sum::<u64>();
        let start = Instant::now();
        let out = self.comm.all_to_all(send).map_err(|e| self.fail(e));
        self.stats.time += start.elapsed();
        out
    }

    fn gather(&mut self, mine: &[u32]) -> Result<Vec<Vec<u32>>, SimError> {
        let start = Instant::now();
        let out = self.comm.all_gather(mine).map_err(|e| self.fail(e));
        self.stats.time += start.elapsed();
        out
    }

    /// Sends each rank that holds ghosts of this rank's particles the `per` words
    /// `encode(slot, out)` appends for each of them, and receives the same from the owners of
    /// this rank's ghosts: neighbours only ([`Communicator::exchange`]). Returns what each rank
    /// sent this one (empty for the others), checked to hold `per` words per ghost.
    fn send_to_ghosts(&mut self, per: usize, encode: impl Fn(usize, &mut Vec<u32>)) -> Result<Vec<Vec<u32>>, SimError> {
        let send: Vec<(usize, Vec<u32>)> = (self.send.iter().enumerate())
            .filter(|(_, slots)| !slots.is_empty())
            .map(|(r, slots)| {
                let mut words = Vec::with_capacity(slots.len() * per);
                for &k in slots {
                    encode(k as usize, &mut words);
                }
                (r, words)
            })
            .collect();
        let from: Vec<usize> = (0..self.recv.len()).filter(|&r| !self.recv[r].is_empty()).collect();
        self.stats.words_sent += send.iter().map(|(_, w)| w.len() as u64).sum::<u64>();
        let start = Instant::now();
        let got = self.comm.exchange(send, &from).map_err(|e| self.fail(e));
        self.stats.time += start.elapsed();
        let mut received = vec![Vec::new(); self.recv.len()];
        for (&r, words) in from.iter().zip(got?) {
            received[r] = words;
        }
        for (slots, words) in self.recv.iter().zip(&received) {
            let expected = slots.len() * per;
            if words.len() != expected {
                let message = format!("expected {expected} words of ghost values, got {}", words.len());
                return Err(self.fail(self.comm.error(message)));
            }
        }
        Ok(received)
    }

    /// Writes what [`Exchange::send_to_ghosts`] received into the ghosts, `per` words each, with
    /// `decode(slot, words)`.
    fn write_ghosts(&self, received: &[Vec<u32>], per: usize, mut decode: impl FnMut(usize, &[u32])) {
        for (slots, words) in self.recv.iter().zip(received) {
            for (&k, w) in slots.iter().zip(words.chunks_exact(per)) {
                decode(k as usize, w);
            }
        }
    }

    /// The boundary after the cells were split anew: the owner of each boundary particle's
    /// cell under the `old` split sends it to its holders under the `new` one, and each rank
    /// keeps what arrives in the whole boundary's order. A boundary particle's cell is that of
    /// its position, clamped into the grid: no farther from any cell inside than the particle.
    fn move_boundary<V: Vector>(
        &mut self,
        world: &mut World<V>,
        old: &Partition,
        new: &Partition,
    ) -> Result<(), SimError> {
        let (me, size, d) = (self.comm.rank(), self.comm.size(), V::DIM);
        let periodic = periodic_axes(world);
        let boundary = &world.boundary;
        let cells = cells_of(world, &boundary.position);
        let mut outgoing = vec![Vec::new(); size];
        let mut targets = vec![false; size];
        let mut holders_of = usize::MAX;
        let keys = world.bodies_built_slots().unwrap_or(&self.boundary_key);
        for (b, &(cell, _)) in cells.iter().enumerate() {
            // A body's particles stay where they are: every rank holds them.
            if old.owner(cell) != me || boundary.point[b] != crate::boundary::STATIC {
                continue;
            }
            if cell != holders_of {
                boundary_holders(new, periodic, self.layers, cell, &mut targets);
                holders_of = cell;
            }
            for (r, _) in targets.iter().enumerate().filter(|&(_, &t)| t) {
                let out = &mut outgoing[r];
                out.push(keys[b]);
                for v in [boundary.position[b], boundary.normal[b], boundary.velocity[b]] {
                    out.extend((0..d).map(|a| v.get(a).to_bits()));
                }
                out.push(boundary.psi[b].to_bits());
                out.push(boundary.depth[b].to_bits());
                out.push(boundary.solid[b]);
            }
        }
        let arrived = self.exchange(outgoing)?.concat();
        let words = 4 + 3 * d;
        let mut records: Vec<&[u32]> = arrived.chunks_exact(words).collect();
        records.sort_unstable_by_key(|r| r[0]);
        let vector = |r: &[u32], at: usize| V::from_fn(|a| f32::from_bits(r[at + a]));
        let part = crate::boundary::BoundaryParticles {
            position: records.iter().map(|r| vector(r, 1)).collect(),
            normal: records.iter().map(|r| vector(r, 1 + d)).collect(),
            velocity: records.iter().map(|r| vector(r, 1 + 2 * d)).collect(),
            psi: records.iter().map(|r| f32::from_bits(r[1 + 3 * d])).collect(),
            depth: records.iter().map(|r| f32::from_bits(r[2 + 3 * d])).collect(),
            solid: records.iter().map(|r| r[3 + 3 * d]).collect(),
            point: vec![crate::boundary::STATIC; records.len()],
            shift: Vec::new(),
            moving: world.boundary.moving,
        };
        self.boundary_key = records.iter().map(|r| r[0]).collect();
        if world.first_body_solid().is_some() {
            // With this rank's body particles, all sorted by (cell, built slot).
            let keys = world.bodies_built_slots().expect("bodies");
            let bodies: Vec<usize> =
                (0..world.boundary.len()).filter(|&b| world.boundary.point[b] != crate::boundary::STATIC).collect();
            self.boundary_key.extend(bodies.iter().map(|&b| keys[b]));
            let mut part = part;
            part.append(&world.boundary.select(&bodies));
            world.set_boundary_with_bodies(part, self.boundary_key.clone());
            self.stats.boundary = self.boundary_key.len();
            return Ok(());
        }
        self.stats.boundary = self.boundary_key.len();
        if !world.set_boundary(part) {
            return Err(
                self.fail(self.comm.error("the boundary was not in its grid's order after the exchange".into()))
            );
        }
        Ok(())
    }

    /// The ghosts' positions and velocities from their owners.
    fn refresh<V: Vector>(&mut self, world: &mut World<V>) -> Result<(), SimError> {
        let d = V::DIM;
        let fluid = &world.fluid;
        let received = self.send_to_ghosts(2 * d, |k, words| {
            let (x, v) = (fluid.position[k], fluid.velocity[k]);
            words.extend((0..d).map(|a| x.get(a).to_bits()));
            words.extend((0..d).map(|a| v.get(a).to_bits()));
        })?;
        let fluid = &mut world.fluid;
        self.write_ghosts(&received, 2 * d, |k, w| {
            fluid.position[k] = V::from_fn(|a| f32::from_bits(w[a]));
            fluid.velocity[k] = V::from_fn(|a| f32::from_bits(w[d + a]));
        });
        Ok(())
    }

    /// A rebuild: rebalance if needed, migrate the owned particles to their owners, sort them
    /// into the run's order, number them, and exchange the ghost layers anew.
    fn rebuild<V: Vector>(&mut self, world: &mut World<V>) -> Result<(), SimError> {
        let (me, size) = (self.comm.rank(), self.comm.size());
        let carried = world.solver.carried();
        let words = record_words::<V>(carried);
        // This rank's owned particles as records, with their cells.
        let owned: Vec<usize> = (0..world.fluid.len()).filter(|&k| !world.ghost[k]).collect();
        let positions: Vec<V> = owned.iter().map(|&k| world.fluid.position[k]).collect();
        let cells = cells_of(world, &positions);
        // Rebalance when the counts drift apart.
        let counts = self.gather(&split_u64(owned.len() as u64))?;
        let counts: Vec<u64> = counts.iter().map(|w| join_u64(w[0], w[1])).collect();
        let total: u64 = counts.iter().sum();
        let mean = total as f64 / size as f64;
        let largest = counts.iter().copied().max().unwrap_or(0) as f64;
        if self.partition.is_none() || (mean > 0.0 && largest / mean - 1.0 > REBALANCE) {
            let mut histogram = vec![0u32; world.grid().cell_count()];
            for &(c, _) in &cells {
                histogram[c] += 1;
            }
            let start = Instant::now();
            self.comm.all_sum(&mut histogram).map_err(|e| self.fail(e))?;
            self.stats.time += start.elapsed();
            let partition = split_cells(world, &histogram, self.layers, size, self.curve);
            if let Some(old) = self.partition.replace(partition.clone()).filter(|old| *old != partition) {
                self.stats.rebalances += 1;
                self.move_boundary(world, &old, &partition)?;
            }
        }
        let partition = self.partition.clone().expect("set above");
        // Migration: every owned particle to the owner of its cell.
        let mut outgoing = vec![Vec::new(); size];
        let fluid = &world.fluid;
        let mut outside = 0u64;
        for (o, &k) in owned.iter().enumerate() {
            let (cell, inside) = cells[o];
            outside += u64::from(!inside);
            let buffer = &mut outgoing[partition.owner(cell)];
            encode_record(buffer, self.keys[k], fluid.id[k], fluid.position[k], fluid.velocity[k]);
            world.solver.carry(k, buffer);
        }
        self.stats.migrated +=
            outgoing.iter().enumerate().filter(|&(r, _)| r != me).map(|(_, b)| (b.len() / words) as u64).sum::<u64>();
        let arrived = self.exchange(outgoing)?;
        let mut mine = Records::<V>::decode(&arrived, carried);
        // The run's order among this rank's particles: by cell, then by the old order.
        let mine_cells = cells_of(world, &mine.position);
        let mut order: Vec<usize> = (0..mine.len()).collect();
        order.sort_unstable_by_key(|&i| (mine_cells[i].0, mine.key[i]));
        mine.permute(&order);
        let mine_cells: Vec<usize> = order.iter().map(|&i| mine_cells[i].0).collect();
        // New keys: (cell, place within the cell), the order of the run's sorted arrays. A cell
        // has one owner, so the places are this rank's to count.
        let mut place = 0u64;
        for (i, key) in mine.key.iter_mut().enumerate() {
            place = if i > 0 && mine_cells[i] == mine_cells[i - 1] { place + 1 } else { 0 };
            *key = cell_key(mine_cells[i], place);
        }
        // Ghosts: each owned particle to every other rank owning a cell within the layers.
        let periodic = periodic_axes(world);
        let mut ghosts_out = vec![Vec::new(); size];
        let mut send_owned: Vec<Vec<u32>> = vec![Vec::new(); size];
        let mut targets = vec![false; size];
        // The particles are sorted by cell: the targets change only with the cell.
        let mut targets_of = usize::MAX;
        for (i, &cell) in mine_cells.iter().enumerate() {
            if cell != targets_of {
                ghost_targets(&partition, periodic, self.layers, cell, me, &mut targets);
                targets_of = cell;
            }
            for (r, _) in targets.iter().enumerate().filter(|&(_, &t)| t) {
                mine.encode_into(i, &mut ghosts_out[r]);
                send_owned[r].push(i as u32);
            }
        }
        let ghost_in = self.exchange(ghosts_out)?;
        let ghosts = Records::<V>::decode(&ghost_in, carried);
        // Which rank sent each ghost, in its order.
        let mut source = Vec::with_capacity(ghosts.len());
        for (r, w) in ghost_in.iter().enumerate() {
            source.extend(std::iter::repeat_n(r as u32, w.len() / words));
        }
        // Merge owned and ghosts by key: the run's order.
        let n = mine.len() + ghosts.len();
        let mut slots: Vec<(u64, bool, u32)> = Vec::with_capacity(n);
        slots.extend(mine.key.iter().enumerate().map(|(i, &k)| (k, false, i as u32)));
        slots.extend(ghosts.key.iter().enumerate().map(|(i, &k)| (k, true, i as u32)));
        slots.sort_unstable_by_key(|s| s.0);
        let mut owned_slot = vec![0u32; mine.len()];
        let mut ghost_slot = vec![0u32; ghosts.len()];
        let fluid = &mut world.fluid;
        fluid.position.clear();
        fluid.velocity.clear();
        fluid.id.clear();
        self.keys.clear();
        world.ghost.clear();
        let from = |is_ghost: bool| if is_ghost { &ghosts } else { &mine };
        world.solver.set_carried(slots.iter().map(|&(_, g, i)| from(g).extra(i as usize)));
        for (slot, &(key, is_ghost, i)) in slots.iter().enumerate() {
            let (from, i) = (from(is_ghost), i as usize);
            fluid.position.push(from.position[i]);
            fluid.velocity.push(from.velocity[i]);
            fluid.id.push(from.id[i]);
            self.keys.push(key);
            world.ghost.push(is_ghost);
            if is_ghost {
                ghost_slot[i] = slot as u32;
            } else {
                owned_slot[i] = slot as u32;
            }
        }
        resize_fields(fluid);
        self.send = send_owned.into_iter().map(|s| s.into_iter().map(|i| owned_slot[i as usize]).collect()).collect();
        self.recv = vec![Vec::new(); size];
        for (g, &r) in source.iter().enumerate() {
            self.recv[r as usize].push(ghost_slot[g]);
        }
        // The grid's sort of particles already in its order keeps them where they are.
        world.sort_for_rebuild();
        let order = world.grid().order();
        if order.iter().enumerate().any(|(k, &o)| o as usize != k) {
            return Err(
                self.fail(self.comm.error("the particles were not in the grid's order after the exchange".into()))
            );
        }
        let outside = self.gather(&split_u64(outside))?;
        self.outside = outside.iter().map(|w| join_u64(w[0], w[1]) as usize).sum();
        self.stats.owned = mine.len();
        self.stats.ghosts = ghosts.len();
        Ok(())
    }
}

impl<V: Vector, C: Communicator> Halo<V> for Exchange<C> {
    const SPLIT: bool = true;

    fn neighbors(&mut self, world: &mut World<V>) -> Result<bool, SimError> {
        let stale = world.lists_stale();
        let start = Instant::now();
        let stale = comm::any(&mut self.comm, stale).map_err(|e| self.fail(e))?;
        self.stats.time += start.elapsed();
        if stale {
            self.rebuild(world)?;
        } else {
            self.refresh(world)?;
        }
        Ok(stale)
    }

    fn maxima(&mut self, local: Maxima) -> Result<Maxima, SimError> {
        let excess = split_u64(local.excess.to_bits());
        let count = split_u64(local.count as u64);
        let mut mine = vec![
            local.speed.to_bits(),
            local.acceleration.to_bits(),
            local.density.to_bits(),
            excess[0],
            excess[1],
            count[0],
            count[1],
        ];
        mine.extend_from_slice(&local.errors.0);
        let all = self.gather(&mine)?;
        let mut out = Maxima {
            speed: 0.0,
            acceleration: 0.0,
            density: f32::NEG_INFINITY,
            excess: 0.0,
            count: 0,
            errors: Default::default(),
        };
        for w in &all {
            out.speed = out.speed.max(f32::from_bits(w[0]));
            out.acceleration = out.acceleration.max(f32::from_bits(w[1]));
            out.density = out.density.max(f32::from_bits(w[2]));
            out.excess += f64::from_bits(join_u64(w[3], w[4]));
            out.count += join_u64(w[5], w[6]) as usize;
            for (sum, &c) in out.errors.0.iter_mut().zip(&w[7..]) {
                *sum += c;
            }
        }
        Ok(out)
    }

    fn moved(&mut self, local: Moved) -> Result<Moved, SimError> {
        let contacts = split_u64(local.contacts as u64);
        let escaped = split_u64(local.escaped as u64);
        let [ex, ey, ez] = local.escaped_at.map(f32::to_bits);
        let mine = [
            contacts[0],
            contacts[1],
            local.max_speed2.to_bits(),
            local.bad_id,
            u32::from(local.bad_position),
            escaped[0],
            escaped[1],
            local.escaped_id,
            ex,
            ey,
            ez,
        ];
        let all = self.gather(&mine)?;
        Ok(all.iter().fold(Moved::EMPTY, |acc, w| {
            let other = Moved {
                contacts: join_u64(w[0], w[1]) as usize,
                max_speed2: f32::from_bits(w[2]),
                bad_id: w[3],
                bad_position: w[4] != 0,
                escaped: join_u64(w[5], w[6]) as usize,
                escaped_id: w[7],
                escaped_at: [f32::from_bits(w[8]), f32::from_bits(w[9]), f32::from_bits(w[10])],
            };
            Moved::merge(acc, other)
        }))
    }

    fn ghost_scalars(&mut self, values: &mut [f32]) -> Result<(), SimError> {
        let received = self.send_to_ghosts(1, |k, words| words.push(values[k].to_bits()))?;
        self.write_ghosts(&received, 1, |k, w| values[k] = f32::from_bits(w[0]));
        Ok(())
    }

    fn ghost_vectors(&mut self, values: &mut [V]) -> Result<(), SimError> {
        let d = V::DIM;
        let received = self.send_to_ghosts(d, |k, words| words.extend((0..d).map(|a| values[k].get(a).to_bits())))?;
        self.write_ghosts(&received, d, |k, w| values[k] = V::from_fn(|a| f32::from_bits(w[a])));
        Ok(())
    }

    fn totals(&mut self, local: Totals) -> Result<Totals, SimError> {
        let all = self.gather(&local.words())?;
        Ok(Totals::sum_of(all.iter().map(|w| &w[..])))
    }

    fn iteration(&mut self, next: &mut [f32], local: Totals) -> Result<Totals, SimError> {
        let received = self.send_to_ghosts(1, |k, words| words.push(next[k].to_bits()))?;
        self.write_ghosts(&received, 1, |k, w| next[k] = f32::from_bits(w[0]));
        <Self as Halo<V>>::totals(self, local)
    }

    fn sums<const N: usize>(&mut self, local: [u64; N]) -> Result<[u64; N], SimError> {
        let mine: Vec<u32> = local.iter().flat_map(|&x| split_u64(x)).collect();
        let all = self.gather(&mine)?;
        Ok(std::array::from_fn(|k| all.iter().map(|w| join_u64(w[2 * k], w[2 * k + 1])).sum()))
    }

    fn keeps_created(&self, cell: usize) -> bool {
        self.partition.as_ref().expect("a rank's part has its split from the start").owner(cell) == self.comm.rank()
    }

    fn changed(&mut self, removed: &[bool], ids: &[u32], kept: usize) {
        let gone = removed.iter().filter(|&&r| r).count();
        crate::world::retain(&mut self.keys, removed);
        debug_assert_eq!(self.keys.len(), kept);
        // After every particle there was: in the order they were created, as one process appends them.
        self.keys.extend(ids.iter().map(|&id| created_key(id)));
        self.stats.owned = self.stats.owned + ids.len() - gone;
    }

    fn loads(&mut self, local: &mut [LoadSum]) -> Result<(), SimError> {
        let mut words = Vec::with_capacity(local.len() * LoadSum::WORDS);
        for sum in local.iter() {
            sum.push_words(&mut words);
        }
        let all = self.gather(&words)?;
        for (k, sum) in local.iter_mut().enumerate() {
            // A rank that holds none of a solid's particles (and counts fewer solids) adds nothing.
            let share = |w: &Vec<u32>| {
                w.get(k * LoadSum::WORDS..(k + 1) * LoadSum::WORDS).map_or_else(LoadSum::default, LoadSum::from_words)
            };
            *sum = all.iter().fold(LoadSum::default(), |total, w| total.plus(&share(w)));
        }
        Ok(())
    }
}

/// A particle record in transit: key, id, position, velocity (the solver's carried words
/// follow).
fn encode_record<V: Vector>(out: &mut Vec<u32>, key: u64, id: u32, x: V, v: V) {
    out.extend_from_slice(&split_u64(key));
    out.push(id);
    out.extend((0..V::DIM).map(|a| x.get(a).to_bits()));
    out.extend((0..V::DIM).map(|a| v.get(a).to_bits()));
}

/// Particle records in transit: key, id, position, velocity, and `per` words of the solver's
/// carried state each.
struct Records<V: Vector> {
    key: Vec<u64>,
    id: Vec<u32>,
    position: Vec<V>,
    velocity: Vec<V>,
    extra: Vec<u32>,
    per: usize,
}

impl<V: Vector> Records<V> {
    /// The records of every buffer, in buffer order, with `per` carried words each.
    fn decode(buffers: &[Vec<u32>], per: usize) -> Self {
        let (d, words) = (V::DIM, record_words::<V>(per));
        let n: usize = buffers.iter().map(|b| b.len() / words).sum();
        let mut out = Records {
            key: Vec::with_capacity(n),
            id: Vec::with_capacity(n),
            position: Vec::with_capacity(n),
            velocity: Vec::with_capacity(n),
            extra: Vec::with_capacity(n * per),
            per,
        };
        for r in buffers.iter().flat_map(|b| b.chunks_exact(words)) {
            out.key.push(join_u64(r[0], r[1]));
            out.id.push(r[2]);
            out.position.push(V::from_fn(|a| f32::from_bits(r[3 + a])));
            out.velocity.push(V::from_fn(|a| f32::from_bits(r[3 + d + a])));
            out.extra.extend_from_slice(&r[3 + 2 * d..]);
        }
        out
    }

    fn len(&self) -> usize {
        self.key.len()
    }

    /// Record `i`'s carried words.
    fn extra(&self, i: usize) -> &[u32] {
        &self.extra[i * self.per..(i + 1) * self.per]
    }

    fn permute(&mut self, order: &[usize]) {
        self.key = order.iter().map(|&i| self.key[i]).collect();
        self.id = order.iter().map(|&i| self.id[i]).collect();
        self.position = order.iter().map(|&i| self.position[i]).collect();
        self.velocity = order.iter().map(|&i| self.velocity[i]).collect();
        self.extra = order.iter().flat_map(|&i| self.extra(i).iter().copied()).collect();
    }

    fn encode_into(&self, i: usize, out: &mut Vec<u32>) {
        encode_record(out, self.key[i], self.id[i], self.position[i], self.velocity[i]);
        out.extend_from_slice(self.extra(i));
    }
}

#[cfg(test)]
mod tests;

impl Totals {
    /// The words of a [`Totals`] in transit.
    fn words(&self) -> [u32; 5] {
        let [a, b] = split_u64(self.sum.to_bits());
        let [c, d] = split_u64(self.count as u64);
        [a, b, self.peak.to_bits(), c, d]
    }

    /// The totals of every rank's words, summed in rank order.
    fn sum_of<'a>(words: impl Iterator<Item = &'a [u32]>) -> Self {
        words.fold(Totals { sum: 0.0, peak: 0.0, count: 0 }, |acc, w| Totals {
            sum: acc.sum + f64::from_bits(join_u64(w[0], w[1])),
            peak: acc.peak.max(f32::from_bits(w[2])),
            count: acc.count + join_u64(w[3], w[4]) as usize,
        })
    }
}
