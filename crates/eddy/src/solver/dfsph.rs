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
//! Müller solver's walls do; with the factor 1 of a single-layer Akinci boundary a fluid
//! particle's own pressure cannot hold it against a thick wall, and the rows next to a floor
//! decouple into two sub-lattices of which one falls freely — measured). The density changes
//! at the rate Dρ_i/Dt = Σ_j (v_i − v_j)·g_ij + Σ_b (v_i − v_b)·g_ib, but the rate the solvers
//! hold at zero counts each boundary particle twice, as the mirror image's own constraint
//! would, D̃ρ_i/Dt = Σ_j (v_i − v_j)·g_ij + 2 Σ_b (v_i − v_b)·g_ib: then the wall force is the
//! gradient of the constraint the solvers hold, and it does no work on the fluid. With the wall
//! counted once in the rate and twice in the force, a tank at rest gained energy (3D: 306.6 →
//! 323.1 J in 1.5 s without XSPH) and a 2D tank boiled at 0.26 m/s rms (0.09 m/s and falling
//! with the consistent rate, 40 particles deep, no XSPH; measured). The walls' pressure also
//! carries its hydrostatic part (`wall_hydrostatic`, below).
//!
//! Per step (Bender & Koschier 2017, Algorithm 1, with the density pass of the step first so
//! both solvers share its neighbour lists):
//!
//! 1. densities ρ_i (the Müller solver's summation, boundary included), the pair gradients g
//!    (kept for the step: the solvers iterate over them many times; each pair once, at its
//!    smaller index, since g_ji = −g_ij — every pass adds a pair's term to both particles, so
//!    it reads half the pairs, BENCHMARKS.md) and the factors
//!    α_i = 1 / (|S_i|² + Σ_j |g_ij|²), S_i = Σ_j g_ij + 2 Σ_b g_ib, the inverse of the diagonal
//!    of the pressure system;
//! 2. the **divergence-free solver** on the velocities the last step ended with: find π^v ≥ 0
//!    so that v + Δt a(π^v) has D̃ρ/Dt ≤ 0 everywhere, by Jacobi iteration
//!    π^v_i += α_i max(D̃ρ*_i/Dt, 0)/Δt, until the mean of Δt·max(D̃ρ*/Dt, 0)/ρ0 is below
//!    `max_divergence_error`; particles with few neighbours (fewer than 7 in 2D, 20 in 3D:
//!    splashes) are left out, as in SPlisHSPlasH; an under-dense particle (ρ_i < ρ0) with a
//!    full neighbourhood may compress by up to (ρ0 − ρ_i)/Δt (its source is
//!    D̃ρ_i/Dt − (ρ0 − ρ_i)/Δt), so that
//!    fluid the one-sided solvers let expand can come back to ρ0 — leaving this out of the
//!    paper's step held every expansion for good (a 3D droplet's interior at 0.83 ρ0, measured);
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
//! set), and a disordered set's kernel sums are biased off ρ0 — with ρ0 as the target the
//! error stalled above the tolerance (measured on the Taylor–Green vortex). `relaxation` ω scales each Jacobi update, π_i += ω α_i e_i ρ0/Δt²:
//! α_i is the exact inverse diagonal, but with wide kernels the system's largest eigenvalue
//! over its diagonal exceeds 2/ω for ω = 1 (and 0.5: 2D, Wendland C2 over four spacings,
//! measured), and the undamped iteration diverges.
//! `continuity_density` replaces the kernel sum of step 1 by a density carried from ρ0 with
//! the rate the solver predicts, ρ += Δt Dρ/Dt(v^{n+1}) after step 4: a free-surface
//! particle's kernel sum is short of ρ0, so with it the one-sided solver lets surface rows pack
//! (a droplet under surface tension lost 1.7 % of its area, measured).
//!
//! Warm start (as SPlisHSPlasH does): each solver starts from half the last step's π where
//! the particle is compressed now, and from 0 elsewhere. The density solver's π is carried as
//! it is: the pressure that holds a column's weight does not depend on the step. (Carried as
//! π Δt², SPlisHSPlasH's κ, it is multiplied by (Δt_last/Δt)² when the step changes: the
//! step halved after an unconverged one then started from twice the last pressure, and a 2D
//! tank 80 particles deep gained 15× its kinetic energy in that one step — measured.) The
//! divergence solver's is carried as its impulse π^v Δt. The pressure the outputs show is
//! p_i = π_i ρ_i².
//! Sums over particles are taken in fixed chunks, so the iteration counts and the results do
//! not depend on the number of threads.

use rayon::prelude::*;

use crate::boundary::BoundaryParticles;
use crate::fluid::Fluid;
use crate::kernel::{KernelChoice, KernelPair};
use crate::neighbors::{Grid, Periodicity, BLOCK};
use crate::params::Parameters;
use crate::solver::muller2003::{Muller2003, Neighborhoods, ViscosityModel, WallPoint};
use crate::vector::Vector;

/// The choices of DFSPH.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DfsphOptions {
    /// Stop the constant-density solver when the mean density error max(ρ* − ρ0, 0)/ρ0 is
    /// below this (Bender & Koschier: 0.01–0.1 %; default 0.05 %).
    pub max_density_error: f32,
    /// And only when no particle's error exceeds this (default 1 %): the mean over all
    /// particles hides a column in free fall, whose compression sits in its bottom rows (with
    /// the mean alone the first steps of a 160-particle-deep dam break fell freely and then
    /// burst — measured).
    pub max_peak_density_error: f32,
    /// Stop the divergence-free solver when the mean Δt·max(Dρ/Dt, 0)/ρ0 is below this
    /// (default 0.1 %; for an under-dense particle the compression beyond what brings it
    /// to ρ0 within the step).
    pub max_divergence_error: f32,
    /// The most iterations of either solver per step (default 300); a step that reaches it is
    /// reported as not converged. A Jacobi sweep carries the pressure about one support radius,
    /// so a deep column at a long step needs many: with a limit of 100 a 2D tank 80 particles
    /// deep stopped short every few dozen steps, and each such step's leftover compression,
    /// removed within the next (halved) step, threw the bottom rows apart (its kinetic energy
    /// rose tenfold in a step; at 76 and 84 particles deep the run blew up — measured).
    pub max_iterations: u32,
    /// Run the divergence-free solver (default true).
    pub divergence_solver: bool,
    /// Start each solver from the last step's pressure (default true).
    pub warm_start: bool,
    /// Let the pressure go negative (default false): both solvers then drive the density
    /// error and the divergence to zero from either side, not only where the fluid is
    /// compressed. For closed domains without a free surface (a periodic box), where the
    /// flow's pressure falls below its mean (a vortex's core) and a one-sided solver cannot
    /// pull; at a free surface it would pull the surface particles together (their density
    /// sums are short of ρ0).
    pub negative_pressure: bool,
    /// The Jacobi relaxation weight ω of both solvers, in (0, 1] (default 1, Bender &
    /// Koschier's): each iteration moves π by ω α_i e_i. Wide kernels (four spacings in 2D)
    /// make the undamped iteration diverge (1 and 0.5, IISPH's weight, diverge there; 0.25
    /// converges: measured).
    pub relaxation: f32,
    /// Carry each particle's density by the continuity equation, ρ += Δt Σ_j (v_i − v_j)·g_ij
    /// (+ the walls' term), from ρ0 at the start, instead of the kernel sum (default false). A
    /// free-surface particle's kernel sum is short of ρ0, so the one-sided solver lets it
    /// compress until the sum reaches ρ0: under surface tension the outer rows of a droplet
    /// pack 2–3 % denser and its area shrinks (−2.8 % at 30 × 30, measured). The continuity
    /// density starts at ρ0 everywhere and resists that compression like the interior's; it
    /// is not corrected back towards the kernel sum, so long runs can drift.
    pub continuity_density: bool,
    /// The walls' pressure with its hydrostatic part (default true): a boundary particle b
    /// next to fluid particle i has p_b = p_i + ρ0 g·(x_b − x_i) instead of the mirrored p_i
    /// (Akinci et al. 2012's mirroring with the hydrostatic term of Band et al. 2018's
    /// extrapolation). The extra term does not depend on the solvers' unknowns: it is the
    /// acceleration −(1/ρ0) Σ_b (g·(x_b − x_i)) g_ib (ρ_b = ρ0), added to gravity before the
    /// constant-density solve, along the axes that are not periodic, for particles that are
    /// not sparse. Without it a wall carries no share of the fluid's weight: next
    /// to a side wall the fluid's pairs alone hold the column, with part of their partners
    /// missing, and a resting tank's pressure reads high by the strip's share (3 % in a
    /// 20-particle-wide 3D tank, measured).
    pub wall_hydrostatic: bool,
}

impl Default for DfsphOptions {
    fn default() -> Self {
        Self {
            max_density_error: 5e-4,
            max_peak_density_error: 1e-2,
            max_divergence_error: 1e-3,
            max_iterations: 300,
            divergence_solver: true,
            warm_start: true,
            negative_pressure: false,
            relaxation: 1.0,
            continuity_density: false,
            wall_hydrostatic: true,
        }
    }
}

/// What the two solvers of one step did.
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
}

/// A mean error at which an iteration is diverging and stops.
const DIVERGING: f32 = 1.0;

/// The step cap of the first step (s): Bender & Koschier's longest step, the scene's
/// [`crate::scene::DFSPH_MAX_STEP`]; [`Dfsph::steer`] shrinks it from there when the solvers
/// work hard. A fluid at rest needs no short steps to start: the density solver builds its
/// hydrostatic pressure in the first steps (a 100k 3D dam break: 45 and 66 iterations in its
/// second and third, then 5–40) and the peak error criterion holds the column while it does.
/// Starting at 0.5 ms and growing by 10 % a step took the 3D dam break 25 steps to reach 5 ms
/// (67 steps in its first 0.2 s against 52; 9 % of its wall time). The 2D DFSPH tank 80
/// particles deep rocks as much either way (rms speed over 2–4 s: 3.9 cm/s from 0.5 ms,
/// 2.0 from 1 ms, 2.9 from 2 ms, 3.3 from 5 ms — its calm is a draw of its rounding
/// history, VALIDATION.md; all measured).
const FIRST_STEP: f32 = crate::scene::DFSPH_MAX_STEP;
/// More solver iterations than this in a step shrink the step cap.
const BUSY: u32 = 60;
/// Fewer than this grow it.
const IDLE: u32 = 30;

/// A fluid pair i < j of the solvers: g_ij in the first `DIM` lanes (the rest zero) and the
/// neighbour j in the last, as the bits of a float ([`TAG`]): 16 aligned bytes, so that a pass
/// loads g_ij in one instruction (it took three and two shuffles with j first and g_ij in the
/// next 12 bytes). Each pair is kept once, at its smaller index: g_ji = −g_ij, so a pass over
/// the pairs adds a pair's term to both particles (see [`scatter`]).
#[derive(Debug, Clone, Copy)]
struct Pair {
    words: glam::Vec4,
}

/// The bit set in a pair's last word, above j (< 2³⁰): it makes the word a normal float,
/// never a subnormal one. The passes multiply the whole record, last lane included, where the
/// dot product does not need it (the compiler drops a mask there): with the bare index in it
/// the subnormal products made the 3D dam break's pressure solve about 50 % slower (measured).
const TAG: u32 = 1 << 30;

const _: () = assert!(crate::scene::MAX_PARTICLES < TAG as u64, "a pair's j must fit below TAG");

impl Pair {
    /// The pair with neighbour `j` and g_ij = `g`.
    #[inline(always)]
    fn new<V: Vector>(j: usize, g: V) -> Self {
        let mut words = [0.0f32; 4];
        for (a, w) in words.iter_mut().enumerate().take(V::DIM) {
            *w = g.get(a);
        }
        debug_assert!(j < TAG as usize);
        words[3] = f32::from_bits(j as u32 | TAG);
        Self { words: glam::Vec4::from_array(words) }
    }

    /// The neighbour j.
    #[inline(always)]
    fn j(&self) -> usize {
        (self.words.w.to_bits() & !TAG) as usize
    }

    /// g_ij.
    #[inline(always)]
    fn gradient<V: Vector>(&self) -> V {
        V::from_padded(self.words)
    }
}

/// The sums over a particle's fluid pairs that α and the sparse test need: Σ_j g_ij,
/// Σ_j |g_ij|² and the neighbours within h (itself and the walls' included); and, when the
/// pairs come from the grid's scan ahead, the kernel sum Σ_j W_ij (itself included).
#[derive(Debug, Clone, Copy, Default)]
struct Moments<V: Vector> {
    sum: V,
    squares: f32,
    count: u32,
    density: f32,
}

impl<V: Vector> Moments<V> {
    /// One pair's terms with the gradient `g` (its kernel sum added apart).
    #[inline(always)]
    fn of(g: V) -> Self {
        Self { sum: g, squares: g.length_squared(), count: 1, density: 0.0 }
    }
}

impl<V: Vector> std::ops::AddAssign for Moments<V> {
    fn add_assign(&mut self, other: Self) {
        self.sum += other.sum;
        self.squares += other.squares;
        self.count += other.count;
        self.density += other.density;
    }
}

/// A pair's viscous terms: the viscosity's acceleration and the XSPH velocity correction.
#[derive(Debug, Clone, Copy, Default)]
struct Viscous<V: Vector> {
    accel: V,
    smooth: V,
}

impl<V: Vector> std::ops::AddAssign for Viscous<V> {
    fn add_assign(&mut self, other: Self) {
        self.accel += other.accel;
        self.smooth += other.smooth;
    }
}

/// The fewest particles in a chunk of the pair passes.
const MIN_CHUNK: usize = 4 * BLOCK;

/// How the pair passes split the particles: chunks of `size` particles (a multiple of
/// [`BLOCK`], at least as long as the farthest forward reach of a pair, j − i, so that a
/// chunk's pairs land in it or in the next one) and per chunk the number of particles of the
/// next chunk its pairs reach.
#[derive(Debug, Clone, Default)]
struct Layout {
    size: usize,
    reach: Vec<usize>,
    /// One past the largest j of the pairs (0 without pairs): the passes' gathers u_j are
    /// unchecked once a pass has checked that its field is this long ([`gather`]).
    bound: usize,
}

impl Layout {
    /// The chunks for `n` particles whose blocks' pairs reach at most `block_reach[b]` =
    /// (the largest j, the largest j − i): at least as long as the farthest reach, so that a
    /// chunk's pairs land in it or the next.
    fn plan(&mut self, n: usize, block_reach: &[(usize, usize)]) {
        let lag = block_reach.iter().map(|r| r.1).max().unwrap_or(0);
        self.bound = block_reach.iter().map(|r| r.0 + 1).max().unwrap_or(0);
        self.size = (lag + 1).max(MIN_CHUNK).div_ceil(BLOCK) * BLOCK;
        let size = self.size;
        self.reach.clear();
        self.reach.extend((0..n.div_ceil(size)).map(|c| {
            let end = ((c + 1) * size).min(n);
            let last = block_reach[c * size / BLOCK..end.div_ceil(BLOCK)].iter().map(|r| r.0).max().unwrap_or(0);
            (last + 1).saturating_sub(end)
        }));
    }
}

/// One pass over the pairs: `body(lo, out, spill)` runs for each chunk of `layout.size`
/// particles in parallel, with `out` the chunk's part of `out` (particles `lo..`) and `spill`
/// (zeroed) the part of the next chunk its pairs reach; it adds each pair's term to both
/// particles ([`deposit`]). Each spill is then added to the chunk after it. The chunks are
/// fixed by the pairs, not by the threads, and each is summed in order by one thread, so the
/// sums do not depend on the number of threads.
fn scatter<T, F>(out: &mut [T], spills: &mut Vec<Vec<T>>, layout: &Layout, body: F)
where
    T: Copy + Default + Send + Sync + std::ops::AddAssign,
    F: Fn(usize, &mut [T], &mut [T]) + Sync,
{
    spread(out, spills, layout, body);
    add_spills(out, spills, layout);
}

/// The second half of [`scatter`]: each chunk's spill added to the chunk after it.
fn add_spills<T: Copy + Send + Sync + std::ops::AddAssign>(out: &mut [T], spills: &[Vec<T>], layout: &Layout) {
    // (Not `skip(1)`: rayon's skip spawns heap jobs, and the step loop does not allocate.)
    out.par_chunks_mut(layout.size).enumerate().for_each(|(c, out)| add_spill(out, spills, c));
}

/// The first half of [`scatter`]: the chunks' pair terms, with the spills left in `spills`
/// for [`add_spills`].
fn spread<T, F>(out: &mut [T], spills: &mut Vec<Vec<T>>, layout: &Layout, body: F)
where
    T: Copy + Default + Send + Sync + std::ops::AddAssign,
    F: Fn(usize, &mut [T], &mut [T]) + Sync,
{
    let size = layout.size;
    spills.resize_with(out.len().div_ceil(size), Vec::new);
    out.par_chunks_mut(size).zip(spills.par_iter_mut()).zip(layout.reach.par_iter()).enumerate().for_each(
        |(c, ((out, spill), &reach))| {
            spill.clear();
            if spill.capacity() < reach {
                // Room for the most a chunk can reach: grown once, not at every rebuild.
                spill.reserve_exact(size);
            }
            spill.resize(reach, T::default());
            body(c * size, out, spill);
        },
    );
}

/// [`add_spills`] for chunk `c` (its part `out`): the previous chunk's spill.
#[inline(always)]
fn add_spill<T: Copy + std::ops::AddAssign>(out: &mut [T], spills: &[Vec<T>], c: usize) {
    if c > 0 {
        for (o, &s) in out.iter_mut().zip(&spills[c - 1]) {
            *o += s;
        }
    }
}

/// `out_i` = `own(i)` + Σ_j (u_i − u_j)·g_ij over the pairs: the density rate of a velocity
/// (or acceleration) field u. The pair term is the same for both particles,
/// (u_j − u_i)·g_ji = (u_i − u_j)·g_ij. The first half of a [`scatter`]: the caller adds the
/// spills ([`add_spills`], or [`add_spill`] per chunk with whatever else it does per particle
/// in the same pass).
fn pair_divergence<V: Vector>(
    pairs: &[Vec<Pair>],
    spans: &[[u32; 2]],
    layout: &Layout,
    u: &[V],
    own: impl Fn(usize) -> f32 + Sync,
    out: &mut [f32],
    spills: &mut Vec<Vec<f32>>,
) {
    let bound = layout.bound;
    assert!(u.len() >= bound, "the field has a value for every pair's particle");
    spread(out, spills, layout, |lo, out, spill| {
        for (k, o) in out.iter_mut().enumerate() {
            *o = own(lo + k);
        }
        for k in 0..out.len() {
            let i = lo + k;
            let ui = u[i];
            let mut sum = 0.0;
            let [start, end] = spans[i];
            for p in &pairs[i / BLOCK][start as usize..end as usize] {
                let j = p.j();
                let term = (ui - gather(u, bound, j)).dot(p.gradient());
                sum += term;
                deposit(out, spill, lo, j, term);
            }
            out[k] += sum;
        }
    });
}

/// Adds `value` to particle `j` (≥ `lo`) of a chunk's pass: into `out` or, past the chunk's
/// end, into its `spill`.
#[inline(always)]
fn deposit<T: std::ops::AddAssign>(out: &mut [T], spill: &mut [T], lo: usize, j: usize, value: T) {
    let k = j - lo;
    if k < out.len() {
        out[k] += value;
    } else {
        spill[k - out.len()] += value;
    }
}

/// `field[j]` of a pair's neighbour j without the bounds check, in the solvers' pair passes
/// (a one-thread microbenchmark of 1.2M pairs: the divergence pass 1.59 ns a pair with the
/// check, 1.41 without). `bound` is the layout's [`Layout::bound`], which is more than every
/// pair's j: the pass checks once that `field` is that long.
#[inline(always)]
fn gather<T: Copy>(field: &[T], bound: usize, j: usize) -> T {
    debug_assert!(j < bound && bound <= field.len());
    // SAFETY: j < bound (the pairs' largest j, from the same prepare as the pairs) and
    // bound <= field.len(), asserted by the pass before its loop.
    unsafe { *field.get_unchecked(j) }
}

/// Particles per chunk of the deterministic sums.
pub(crate) const CHUNK: usize = 1024;

/// The share of a lattice's neighbour count within h from which a neighbourhood is full.
const FULL: f32 = 0.8;

/// The boundary's weight in the pressure force: p_b = p_i, ρ_b = ρ_i.
const WALL: f32 = 2.0;

/// The DFSPH pressure solvers with their per-particle state.
#[derive(Debug, Clone)]
pub struct Dfsph<V: Vector> {
    /// The options.
    pub options: DfsphOptions,
    kernel: KernelChoice,
    dimension: usize,
    support_radius: f32,
    /// The neighbours within h (walls included) of a full neighbourhood: [`FULL`] of a
    /// lattice's count.
    full_count: f32,
    rest_density: f32,
    /// The fluid pairs i < j closer than the support radius with their g_ij, a vector per
    /// block of [`BLOCK`] particles (16 bytes a pair, read twice per iteration). The solvers'
    /// cost is the gathers and adds per pair, not the memory bandwidth (the same per pair from
    /// 25k to 200k particles, BENCHMARKS.md), so each pair is kept once and the lists' skin
    /// pairs, a quarter in 3D, are left out.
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
    pub(crate) warm: Vec<[f32; 2]>,
    /// The other buffer of `warm` when the fluid is re-sorted.
    warm_scratch: Vec<[f32; 2]>,
    /// Per chunk of the pair passes: the sum and the largest of the errors (scratch).
    partials: Vec<(f64, f32)>,
    /// π^v Δt of this step's divergence solve (its impulse, counted into the step's pressure).
    impulse: Vec<f32>,
    /// The largest step the iteration counts allow now (s), for adaptive steps
    /// ([`Dfsph::steer`]).
    pub(crate) step_cap: f32,
    /// The continuity densities (empty unless [`DfsphOptions::continuity_density`]).
    pub(crate) continuity: Vec<f32>,
    /// The other buffer of `continuity` when the fluid is re-sorted.
    continuity_scratch: Vec<f32>,
}

impl<V: Vector> Dfsph<V> {
    /// The solvers for the derived `params`.
    pub fn new(params: &Parameters, options: DfsphOptions) -> Self {
        Self {
            options,
            kernel: params.kernel,
            dimension: params.dimension,
            support_radius: params.support_radius,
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
            step_cap: FIRST_STEP,
            continuity: Vec::new(),
            continuity_scratch: Vec::new(),
        }
    }

    /// Steers the step cap by the solvers' work (SPlisHSPlasH's "CFL with iterations" rule in
    /// spirit): a step that did not converge halves it, one that needed more than
    /// [`BUSY`] iterations shrinks it by 10 %, one that needed fewer than [`IDLE`] grows it by
    /// 10 %, up to `max`. The pressure information of a Jacobi sweep travels about one support
    /// radius, so a deep column at a long step needs more iterations than the limit: without
    /// this the bottom of a 160-particle column compressed by 40 % in its first ten 5 ms steps
    /// (measured) and burst. Growing faster while the solvers are idle (by half below 10
    /// iterations) saved a 3D dam break 11 of its 68 steps (6 % of its wall time), but the full
    /// 2D DFSPH tank then blew up at t = 1.47 s (measured): the growth stays at 10 %.
    pub(crate) fn steer(&mut self, report: &SolverReport, dt: f32, max: f32) {
        let busiest = report.density_iterations.max(report.divergence_iterations);
        // Shrink from the step actually taken when the CFL rule held it below the cap (but by
        // no more than half the cap at once), so that a shrink takes effect.
        let cap = self.step_cap.min(dt.max(self.step_cap * 0.5));
        self.step_cap = if !report.converged {
            0.5 * cap
        } else if busiest > BUSY {
            0.9 * cap
        } else if busiest < IDLE {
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

    /// The pair gradients, Σ_b g_ib, Σ_b v_b·g_ib, α_i and the sparse and full flags of this
    /// step, from the boundary lists and either the fluid lists (`grid` = `None`) or, with the
    /// fluid's `grid` (the fluid sorted by it and bound to it this step), straight from the
    /// grid's candidate scan: then the pairs within h are found, used and kept in one pass,
    /// and the same pass sets `fluid.density` to the fluid's kernel sums Σ_j W_ij for
    /// [`Muller2003::finish_density`] (no fluid lists are built: the solvers need only their
    /// pairs). Before [`Dfsph::divergence`].
    #[allow(clippy::too_many_arguments)]
    pub fn prepare(
        &mut self,
        fluid: &mut Fluid<V>,
        boundary: &BoundaryParticles<V>,
        lists: &Neighborhoods,
        grid: Option<&Grid<V>>,
        images: &Periodicity<V>,
        gravity: V,
    ) {
        crate::with_kernel_pair!(self.kernel, self.support_radius, self.dimension, |k| {
            if images.any() {
                self.prepare_with::<_, true>(&k, fluid, boundary, lists, grid, images, gravity);
            } else {
                self.prepare_with::<_, false>(&k, fluid, boundary, lists, grid, images, gravity);
            }
        });
    }

    /// The number of fluid pairs i < j closer than h of this step.
    pub fn pair_count(&self) -> usize {
        self.pairs.iter().map(Vec::len).sum()
    }

    /// This step's pairs (i, j, g_ij) in order, and α.
    #[cfg(test)]
    pub(crate) fn pairs_and_alpha(&self) -> (Vec<(usize, u32, [f32; 3])>, Vec<f32>) {
        let mut out = Vec::new();
        for (i, &[start, end]) in self.spans.iter().enumerate() {
            for p in &self.pairs[i / BLOCK][start as usize..end as usize] {
                out.push((i, p.j() as u32, p.gradient::<V>().to_xyz()));
            }
        }
        (out, self.alpha.clone())
    }

    /// After [`Dfsph::prepare`] and the densities: the divergence-free solver on the current
    /// velocities with the last step's Δt (`dt`; 0 on the first step, which skips it).
    /// Returns (iterations, error, converged).
    pub fn divergence(&mut self, fluid: &mut Fluid<V>, dt: f32) -> (u32, f32, bool) {
        let n = fluid.len();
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
        }
        self.impulse.clear();
        self.impulse.resize(n, 0.0);
        if !self.options.divergence_solver || dt <= 0.0 {
            for w in &mut self.warm {
                w[1] = 0.0;
            }
            return (0, 0.0, true);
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
                    // divergence solver then held every expansion for good (it stops any
                    // compression): a 3D droplet under surface tension went on expanding
                    // inside (0.83 ρ0 at 12³) and at 20³ came apart (VALIDATION.md). Only
                    // with a full neighbourhood: at a free surface the short density is the
                    // missing neighbours', and the allowance let a block drawn onto a wall
                    // by adhesion run into it (measured).
                    *s -= (rest - rho).max(0.0) / dt;
                }
                *pi = if warm_start && (two_sided || *s > 0.0) { 0.5 * w[1] / dt } else { 0.0 };
            });
        let tolerance = self.options.max_divergence_error;
        let (iterations, error) = self.solve(
            fluid,
            dt,
            dt,
            |change, rate| (rate + change).max(floor) * dt / rest,
            tolerance,
            f32::INFINITY,
            1,
        );
        self.apply(fluid, dt);
        for ((w, &pi), impulse) in self.warm.iter_mut().zip(&self.pi).zip(&mut self.impulse) {
            w[1] = if warm_start { pi * dt } else { 0.0 };
            *impulse = pi * dt;
        }
        (iterations, error, error <= tolerance)
    }

    /// The constant-density solver on the predicted velocities (`fluid.velocity` = v*) for a
    /// step of `dt`; sets `fluid.pressure` to π_i ρ_i². Returns (iterations, error, converged).
    pub fn density(&mut self, fluid: &mut Fluid<V>, dt: f32) -> (u32, f32, bool) {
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
            // bias on a disordered set (with ρ0 as the target the error stalled, measured).
            let mean = self.source.iter().map(|&s| s as f64).sum::<f64>() / n.max(1) as f64;
            (f32::NEG_INFINITY, mean as f32)
        } else {
            (0.0, rest)
        };
        let (iterations, error) = self.solve(
            fluid,
            dt,
            dt2,
            |change, adv| (adv + change - target).max(floor) / rest,
            tolerance,
            self.options.max_peak_density_error,
            2,
        );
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
        (iterations, error, error <= tolerance)
    }

    #[allow(clippy::too_many_arguments)]
    fn prepare_with<K: KernelPair, const PERIODIC: bool>(
        &mut self,
        kernel: &K,
        fluid: &mut Fluid<V>,
        boundary: &BoundaryParticles<V>,
        lists: &Neighborhoods,
        grid: Option<&Grid<V>>,
        images: &Periodicity<V>,
        gravity: V,
    ) {
        let n = fluid.len();
        let (x, m) = (&fluid.position, fluid.mass);
        fluid.density.resize(n, 0.0);
        let density = &mut fluid.density;
        let (bx, psi, bv) = (&boundary.position, &boundary.psi, &boundary.velocity);
        let h2 = self.support_radius * self.support_radius;
        let tiny = 1e-9 * self.support_radius;
        let needed = if self.dimension == 2 { 7 } else { 20 };
        let blocks = n.div_ceil(BLOCK);
        self.pairs.resize_with(blocks, Vec::new);
        self.pairs.truncate(blocks);
        // The grid's scan ahead finds each pair once, from i < j: half the candidates of a
        // full scan; the j-side kernel sums then go with the pairs' other j-side terms.
        let ahead = grid.is_some_and(|g| g.scans_ahead());
        self.weights.resize_with(blocks, Vec::new);
        self.weights.truncate(blocks);
        self.block_reach.resize(blocks, (0, 0));
        self.spans.resize(n, [0, 0]);
        self.moments.resize(n, Moments::default());
        self.wall.resize(n, V::ZERO);
        self.wall_push.resize(n, V::ZERO);
        self.wall_flux.resize(n, 0.0);
        let hydrostatic = self.options.wall_hydrostatic;
        // A periodic axis has no hydrostatic pressure gradient (the pressure is periodic: a
        // body force along it, as in a driven channel, is held by the walls' friction).
        let gravity = V::from_fn(|a| if images.is_periodic(a) { 0.0 } else { gravity.get(a) });
        let rest = self.rest_density;
        self.alpha.resize(n, 0.0);
        self.sparse.resize(n, false);
        self.full.resize(n, false);
        let full_count = self.full_count;
        // The pairs i < j with their i-side sums, and the walls' terms.
        self.pairs
            .par_iter_mut()
            .zip(self.block_reach.par_iter_mut())
            .zip(self.spans.par_chunks_mut(BLOCK))
            .zip(self.moments.par_chunks_mut(BLOCK))
            .zip(self.wall.par_chunks_mut(BLOCK))
            .zip(self.wall_push.par_chunks_mut(BLOCK))
            .zip(self.wall_flux.par_chunks_mut(BLOCK))
            .zip(density.par_chunks_mut(BLOCK))
            .zip(self.weights.par_iter_mut())
            .enumerate()
            .for_each(|(block, ((((((((pairs, reach), spans), moments), wall), push), flux), density), weights))| {
                // With lists, the list block bounds the pairs (about half of it lies within h
                // ahead of i), and it changes only at rebuilds: with room for all of it and
                // half again, as the lists keep (the untouched part is never paged in), steps
                // between rebuilds do not allocate. From the grid, room for the last step's
                // pairs and half again.
                let candidates = if grid.is_some() { pairs.len() } else { lists.fluid.block(block).len() };
                pairs.clear();
                if pairs.capacity() < candidates {
                    pairs.reserve(candidates + candidates / 2);
                }
                weights.clear();
                if ahead && weights.capacity() < candidates {
                    weights.reserve(candidates + candidates / 2);
                }
                let (mut last, mut lag) = (0usize, 0usize);
                for k in 0..wall.len() {
                    let i = block * BLOCK + k;
                    let xi = x[i];
                    // Itself is one of its neighbours within h.
                    let mut sums = Moments { sum: V::ZERO, squares: 0.0, count: 1, density: 0.0 };
                    let start = pairs.len() as u32;
                    let mut pair = |j: usize| {
                        // The reach of the candidates (with lists, the list's, not the pairs'
                        // within h: the chunks and their buffers then change only at rebuilds).
                        last = last.max(j);
                        lag = lag.max(j - i);
                        let d = difference::<V, PERIODIC>(images, xi, x[j]);
                        if d.length_squared() >= h2 {
                            return;
                        }
                        let g = gradient(kernel, d, tiny) * m;
                        sums += Moments::of(g);
                        pairs.push(Pair::new(j, g));
                    };
                    match grid {
                        Some(grid) if ahead => {
                            // One root per pair, for W and ∇W both.
                            let mut total = kernel.value(0.0);
                            grid.for_each_hit_ahead(i, xi, h2, |j, r2| {
                                let r = r2.sqrt();
                                let w = kernel.value(r);
                                total += w;
                                last = last.max(j);
                                lag = lag.max(j - i);
                                let d = xi - x[j];
                                let g = d * (kernel.gradient_factor(r, 1.0 / r.max(tiny)) * m);
                                sums += Moments::of(g);
                                pairs.push(Pair::new(j, g));
                                weights.push(w);
                            });
                            sums.density = total;
                        }
                        Some(grid) => {
                            // Every hit within h for the density (itself included), the ones
                            // ahead of i for the pairs.
                            let mut total = 0.0f32;
                            grid.for_each_hit(xi, h2, |j, r2| {
                                total += kernel.density(r2);
                                if j > i {
                                    pair(j);
                                }
                            });
                            density[k] = total;
                        }
                        None => {
                            for &j in lists.fluid.of(i) {
                                if j as usize > i {
                                    pair(j as usize);
                                }
                            }
                        }
                    }
                    spans[k] = [start, pairs.len() as u32];
                    let mut wall_sum = V::ZERO;
                    let mut wall_flux = 0.0f32;
                    let mut head = V::ZERO;
                    for &b in lists.boundary.of(i) {
                        let b = b as usize;
                        let d = difference::<V, PERIODIC>(images, xi, bx[b]);
                        sums.count += u32::from(d.length_squared() < h2);
                        let g = gradient(kernel, d, tiny) * psi[b];
                        wall_sum += g;
                        wall_flux += bv[b].dot(g);
                        // g·(x_b − x_i), d = x_i − x_b.
                        head -= g * gravity.dot(d);
                    }
                    moments[k] = sums;
                    wall[k] = wall_sum;
                    // Over ρ0, not ρ_i: a splash particle's kernel sum is short of ρ0 and 1/ρ_i
                    // would push it off the wall faster than gravity pulls (a 2D tank's
                    // surface blew up, measured).
                    push[k] = if hydrostatic { head * (-1.0 / rest) } else { V::ZERO };
                    flux[k] = wall_flux;
                }
                *reach = (last, lag);
            });
        self.layout.plan(n, &self.block_reach);
        // The j-side sums: g_ji = −g_ij, W_ji = W_ij.
        let (pairs, spans, weights) = (&self.pairs, &self.spans, &self.weights);
        scatter(&mut self.moments, &mut self.spill_moments, &self.layout, |lo, out, spill| {
            for i in lo..lo + out.len() {
                let [start, end] = spans[i];
                let (start, end) = (start as usize, end as usize);
                let pairs = &pairs[i / BLOCK][start..end];
                let term = |p: &Pair, density: f32| Moments { density, ..Moments::of(-p.gradient::<V>()) };
                if ahead {
                    for (p, &w) in pairs.iter().zip(&weights[i / BLOCK][start..end]) {
                        deposit(out, spill, lo, p.j(), term(p, w));
                    }
                } else {
                    for p in pairs {
                        deposit(out, spill, lo, p.j(), term(p, 0.0));
                    }
                }
            }
        });
        if ahead {
            fluid.density.par_iter_mut().zip(&self.moments).for_each(|(rho, sums)| *rho = sums.density);
        }
        let wall = &self.wall;
        self.alpha
            .par_iter_mut()
            .zip(self.sparse.par_iter_mut())
            .zip(self.full.par_iter_mut())
            .zip(self.wall_push.par_iter_mut())
            .zip(self.moments.par_iter())
            .zip(wall.par_iter())
            .with_min_len(1024)
            .for_each(|(((((alpha, sparse), full), push), sums), &wall)| {
                let total = sums.sum + wall * WALL;
                let denominator = total.dot(total) + sums.squares;
                *alpha = if denominator > 1e-30 { 1.0 / denominator } else { 0.0 };
                *sparse = (sums.count as usize) < needed;
                *full = sums.count as f32 >= full_count;
                // A sparse particle is not part of a column.
                if *sparse {
                    *push = V::ZERO;
                }
            });
    }

    /// The non-pressure accelerations (viscosity and gravity) and the XSPH velocity
    /// corrections of the Müller solver's force pass ([`Muller2003::forces`]: its pressure,
    /// its equation of state's, is zero under DFSPH, and so is its artificial viscosity),
    /// over this step's pairs (after [`Dfsph::divergence`], at the same positions): each pair
    /// once, its terms added to both particles. Per pair, with V_j = m/ρ_j and r = |x_i − x_j|:
    /// the viscosity μ (V_j/ρ_i) L(r) (v_j − v_i) on i and its opposite on j (L the viscosity
    /// kernel's Laplacian, or Morris's −2 (x_ij·∇W)/(r² + η²)), and XSPH's V_j W (v_j − v_i)
    /// on i, V_i W (v_i − v_j) on j; the walls' no-slip term (Morris only) and their
    /// hydrostatic push ([`DfsphOptions::wall_hydrostatic`]) per particle.
    /// The same sums as the two-sided lists' (a fluid pair farther than h adds nothing),
    /// in another order.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn viscous_forces(
        &mut self,
        muller: &Muller2003,
        fluid: &mut Fluid<V>,
        boundary: &BoundaryParticles<V>,
        lists: &Neighborhoods,
        images: &Periodicity<V>,
        gravity: V,
        xsph: &mut Vec<V>,
    ) {
        let morris = muller.options.viscosity_model == ViscosityModel::Morris1997;
        let smooth = muller.options.xsph != 0.0;
        macro_rules! dispatch {
            ($k:expr, $($p:literal, $m:literal, $s:literal;)*) => {
                match (images.any(), morris, smooth) {
                    $(($p, $m, $s) => self.viscous_with::<_, $p, $m, $s>($k, muller, fluid, boundary, lists, images, gravity, xsph),)*
                }
            };
        }
        crate::with_kernel_pair!(self.kernel, self.support_radius, self.dimension, |k| {
            dispatch!(&k,
                false, false, false; false, false, true; false, true, false; false, true, true;
                true, false, false; true, false, true; true, true, false; true, true, true;
            )
        });
    }

    #[allow(clippy::too_many_arguments)]
    fn viscous_with<K: KernelPair, const PERIODIC: bool, const MORRIS: bool, const SMOOTH: bool>(
        &mut self,
        kernel: &K,
        muller: &Muller2003,
        fluid: &mut Fluid<V>,
        boundary: &BoundaryParticles<V>,
        lists: &Neighborhoods,
        images: &Periodicity<V>,
        gravity: V,
        xsph: &mut Vec<V>,
    ) {
        let n = fluid.len();
        let (x, v, m) = (&fluid.position, &fluid.velocity, fluid.mass);
        // [ρ, p, p/ρ², m/ρ] of the density pass: the Müller pass's densities.
        let factors = &lists.factors;
        let no_slip = muller.no_slip();
        let mu = no_slip.mu;
        let laplacian = muller.viscosity_kernel();
        let inv_m = 1.0 / m;
        let (pairs, spans) = (&self.pairs, &self.spans);
        self.viscous.resize(n, Viscous::default());
        scatter(&mut self.viscous, &mut self.spill_viscous, &self.layout, |lo, out, spill| {
            out.fill(Viscous::default());
            for k in 0..out.len() {
                let i = lo + k;
                let (xi, vi) = (x[i], v[i]);
                let [rho_i, _, _, volume_i] = factors[i];
                let inv_rho_i = 1.0 / rho_i;
                let mut sum = Viscous::default();
                let [start, end] = spans[i];
                for p in &pairs[i / BLOCK][start as usize..end as usize] {
                    let j = p.j();
                    let d = difference::<V, PERIODIC>(images, xi, x[j]);
                    let r2 = d.length_squared();
                    let r = r2.sqrt();
                    let dv = v[j] - vi;
                    let [_, _, _, volume_j] = factors[j];
                    // L(r); Morris: −2 F r²/(r² + η²) with g_ij = m F (x_i − x_j).
                    let weight = if MORRIS {
                        -2.0 * p.gradient::<V>().dot(d) * inv_m / (r2 + no_slip.eta2)
                    } else {
                        laplacian.laplacian(r)
                    };
                    // μ V_j L/ρ_i = μ m L/(ρ_i ρ_j): the same for both particles.
                    let accel = dv * (mu * inv_rho_i * volume_j * weight);
                    let w = if SMOOTH { kernel.value(r) } else { 0.0 };
                    sum += Viscous { accel, smooth: dv * (volume_j * w) };
                    deposit(out, spill, lo, j, Viscous { accel: -accel, smooth: dv * -(volume_i * w) });
                }
                out[k] += sum;
            }
        });
        xsph.resize(n, V::ZERO);
        let (bx, psi) = (&boundary.position, &boundary.psi);
        let (normal, depth, wall_velocity) = (&boundary.normal, &boundary.depth, &boundary.velocity);
        let tiny = 1e-9 * self.support_radius;
        let (viscous, push, hydrostatic) = (&self.viscous, &self.wall_push, self.options.wall_hydrostatic);
        fluid.acceleration.par_iter_mut().zip(xsph.par_iter_mut()).enumerate().with_min_len(256).for_each(
            |(i, (acc, smooth))| {
                let mut wall = V::ZERO;
                if MORRIS {
                    let (xi, vi) = (x[i], v[i]);
                    let inv_rho = 1.0 / factors[i][0];
                    for &b in lists.boundary.of(i) {
                        let b = b as usize;
                        let d = difference::<V, PERIODIC>(images, xi, bx[b]);
                        let r2 = d.length_squared();
                        let r = r2.sqrt();
                        let factor = kernel.gradient_factor(r, 1.0 / r.max(tiny));
                        let point =
                            WallPoint { normal: normal[b], depth: depth[b], velocity: wall_velocity[b], psi: psi[b] };
                        wall += no_slip.wall(d, r2, factor, point, vi, inv_rho);
                    }
                }
                *acc = viscous[i].accel + wall + gravity;
                // The walls' hydrostatic push belongs with gravity, before the density solve.
                if hydrostatic {
                    *acc += push[i];
                }
                *smooth = viscous[i].smooth;
            },
        );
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
    /// `accel` holds its a(π) for [`Dfsph::apply`] (no pass to recompute it). Applying one
    /// more, unmeasured update at the end, as this solver did before, pushed every compressed
    /// particle a little further each step (the one-sided error only raises π): the 2D tank 80
    /// particles deep then rocked at 3.6 cm/s rms, its mid-depth pressure's 0.1 s means
    /// spreading by 3.3 %; without it 1.2 cm/s and 0.4 % (measured). With the continuity
    /// density the final update stays (and a(π) is recomputed): without it the carried
    /// density drifted and the square droplet blew apart within 8 s (measured, not understood).
    /// Returns (iterations, mean error).
    #[allow(clippy::too_many_arguments)]
    fn solve(
        &mut self,
        fluid: &Fluid<V>,
        dt: f32,
        scale: f32,
        error: impl Fn(f32, f32) -> f32 + Sync,
        tolerance: f32,
        peak_tolerance: f32,
        min_iterations: u32,
    ) -> (u32, f32) {
        let n = fluid.len();
        let rest = self.rest_density;
        let gain = self.options.relaxation * rest / (dt * dt);
        let mut iterations = 0;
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
                        let e = e.abs();
                        sum += e as f64;
                        peak = peak.max(e);
                    }
                    *partial = (sum, peak);
                });
            let mean = (self.partials.iter().map(|s| s.0).sum::<f64>() / n.max(1) as f64) as f32;
            let peak = self.partials.iter().map(|s| s.1).fold(0.0f32, f32::max);
            iterations += 1;
            // A mean error of 100 % is a diverging iteration (a converging one starts below a
            // few percent): stop while π is finite, so that the caller can say so (a diverging
            // 2D block overflowed to NaN within 300 iterations, measured).
            let stop = (mean <= tolerance && peak <= peak_tolerance && iterations >= min_iterations)
                || iterations >= self.options.max_iterations
                || mean >= DIVERGING
                || mean.is_nan();
            if stop && !self.options.continuity_density {
                return (iterations, mean);
            }
            std::mem::swap(&mut self.pi, &mut self.next);
            if stop {
                // The continuity density keeps the last update (see the doc above).
                self.accelerations();
                return (iterations, mean);
            }
        }
    }

    /// v += Δt a(π), with the a(π) of the solve's last iteration.
    fn apply(&mut self, fluid: &mut Fluid<V>, dt: f32) {
        fluid.velocity.par_iter_mut().zip(&self.accel).for_each(|(v, &a)| *v += a * dt);
    }
}

/// x_a − x_b, the nearest periodic image's when `PERIODIC`.
#[inline(always)]
pub(crate) fn difference<V: Vector, const PERIODIC: bool>(images: &Periodicity<V>, a: V, b: V) -> V {
    if PERIODIC {
        images.min_image(a - b)
    } else {
        a - b
    }
}

/// ∇W(d) for the separation d = x_i − x_j (zero at d = 0).
#[inline(always)]
fn gradient<V: Vector, K: KernelPair>(kernel: &K, d: V, tiny: f32) -> V {
    let r = d.length();
    d * kernel.gradient_factor(r, 1.0 / r.max(tiny))
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3A;

    /// Pairs i < j reaching up to `lag` ahead, in blocks, with their spans.
    fn synthetic_pairs(n: usize, lag: usize) -> (Vec<Vec<Pair>>, Vec<[u32; 2]>, Vec<(usize, usize)>) {
        let mut blocks = vec![Vec::new(); n.div_ceil(BLOCK)];
        let mut spans = vec![[0, 0]; n];
        let mut reach = vec![(0, 0); blocks.len()];
        for i in 0..n {
            let block = &mut blocks[i / BLOCK];
            let start = block.len() as u32;
            for m in 1..=6 {
                let j = i + 1 + (i * 7 + m * 131) % lag;
                if j < n {
                    let g = [(i as f32 * 0.37).sin(), (j as f32 * 0.11).cos(), 0.5];
                    block.push(Pair::new(j, Vec3A::from_array(g)));
                    let r = &mut reach[i / BLOCK];
                    *r = (r.0.max(j), r.1.max(j - i));
                }
            }
            spans[i] = [start, block.len() as u32];
        }
        (blocks, spans, reach)
    }

    /// A pair keeps j and g_ij exactly, and its last word is a normal float for every j the
    /// scenes allow (no subnormal products in the passes).
    #[test]
    fn a_pair_keeps_its_neighbour_and_gradient() {
        for j in [0usize, 1, 2, 1 << 23, crate::scene::MAX_PARTICLES as usize - 1] {
            let g = Vec3A::new(-1.5e-3, 2.0, 7.25e12);
            let p = Pair::new(j, g);
            assert_eq!(p.j(), j);
            assert_eq!(p.gradient::<Vec3A>(), g);
            assert!(p.words.w.is_normal(), "{j}: {:e}", p.words.w);
            let g2 = glam::Vec2::new(3.0, -4.0);
            let p = Pair::new(j, g2);
            assert_eq!((p.j(), p.gradient::<glam::Vec2>()), (j, g2));
            assert_eq!(p.words.z, 0.0);
        }
    }

    /// The pair passes' scatter adds each pair's term to both particles, also across the
    /// chunks' ends, and its sums are the same with any number of threads.
    #[test]
    fn scatter_adds_each_pair_to_both_particles_whatever_the_threads() {
        let n = 3 * MIN_CHUNK + 37;
        let (pairs, spans, reach) = synthetic_pairs(n, 3 * BLOCK + 5);
        let mut layout = Layout::default();
        layout.plan(n, &reach);
        assert!(layout.size >= 3 * BLOCK + 5 && n.div_ceil(layout.size) >= 2, "{}", layout.size);
        assert!(layout.reach.iter().any(|&r| r > 0), "some pairs cross a chunk's end");
        let term = |i: usize, p: &Pair| p.words.x * (i % 17) as f32 + p.words.y * (p.j() % 13) as f32;
        let mut expected = vec![0.0f64; n];
        for i in 0..n {
            for p in &pairs[i / BLOCK][spans[i][0] as usize..spans[i][1] as usize] {
                expected[i] += term(i, p) as f64;
                expected[p.j()] += term(i, p) as f64;
            }
        }
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let mut out = vec![0.0f32; n];
                let mut spills = Vec::new();
                scatter(&mut out, &mut spills, &layout, |lo, out, spill| {
                    for k in 0..out.len() {
                        let i = lo + k;
                        for p in &pairs[i / BLOCK][spans[i][0] as usize..spans[i][1] as usize] {
                            out[k] += term(i, p);
                            deposit(out, spill, lo, p.j(), term(i, p));
                        }
                    }
                });
                out
            })
        };
        let one = run(1);
        for (i, (&got, &want)) in one.iter().zip(&expected).enumerate() {
            assert!((got as f64 - want).abs() <= 1e-4 * (1.0 + want.abs()), "particle {i}: {got} against {want}");
        }
        assert_eq!(one, run(2));
        assert_eq!(one, run(3));
    }
}
