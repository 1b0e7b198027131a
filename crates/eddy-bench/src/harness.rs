//! Timing the peers' dam breaks (`eddy bench`, the scaling benchmark): the scenes of
//! `../shared/peers/salva-bench` ([`eddy::Scene::dam_break`]), each case described by one line
//! in the peer harnesses' format so that a script can compare them:
//!
//! `RESULT scene=dam3d method=… n=… nb=… threads=… warmup=… steps=… from=… simulated=… secs=…
//! pps=… pips=… sim_per_wall=… rss_mb=… live_mb=… rebuilds=… neighbor_s=… density_s=…
//! forces_s=… integration_s=… pressure_s=… density_iters=… divergence_iters=…` (one line;
//! `method` is `muller2003` or `dfsph`, the iterations are DFSPH's means per timed step).
//!
//! `secs` is the wall time of the timed steps (after `warmup` untimed steps and after running to
//! `from` simulated seconds; the set-up is not included), `pps` = fluid particles × steps / secs,
//! `pips` = pair interactions evaluated per second (the fluid–fluid and fluid–boundary pairs of
//! the neighbour lists, self pairs included), `rss_mb` the process's peak resident memory so far
//! (VmHWM, as the peers report it), `live_mb` the resident memory at the end with the world
//! alive (VmRSS), and the `*_s` fields the phase times of the timed steps, which add up to
//! `secs` but for the loop's own overhead.

use std::time::Instant;

use eddy::glam::{Vec2, Vec3A};

use eddy::distributed::comm::{join_u64, split_u64};
use eddy::distributed::{Communicator, Distributed};
use eddy::{Scene, SetupError, SimError, Solver, StepReport, Vector, World};

/// Why a case could not be timed.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// A bad argument: what is allowed.
    #[error("{0}")]
    Invalid(String),
    /// The scene could not be built.
    #[error("building the scene: {0}")]
    Setup(#[from] SetupError),
    /// The run stopped.
    #[error(transparent)]
    Sim(#[from] SimError),
}

/// The standard cases of `eddy bench` without `--scene`: (scene, particles, timed steps), each
/// a second or two on a 2-core machine.
pub const STANDARD: [(&str, usize, usize); 4] =
    [("dam2d", 10_000, 200), ("dam2d", 40_000, 60), ("dam3d", 20_000, 60), ("dam3d", 100_000, 15)];

/// One case to time.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// `dam2d` or `dam3d`.
    pub scene: String,
    /// Target fluid particles.
    pub particles: usize,
    /// Timed steps.
    pub steps: usize,
    /// Untimed steps before them.
    pub warmup: usize,
    /// Simulated seconds to run before the warm-up (0: the first steps, as the peers time).
    pub from: f64,
    /// Time DFSPH instead of the Müller solver.
    pub dfsph: bool,
    /// Time the steps that cover this many simulated seconds instead of `steps` steps (0: use
    /// `steps`); with DFSPH the step size varies, so a simulated window is the fair measure.
    pub window: f64,
}

/// What one timed case measured.
#[derive(Debug, Clone, PartialEq)]
pub struct Measured {
    /// The case.
    pub case: Case,
    /// Fluid particles.
    pub particles: usize,
    /// Boundary particles.
    pub boundary: usize,
    /// Worker threads.
    pub threads: usize,
    /// Wall time of the timed steps (s).
    pub seconds: f64,
    /// Pair interactions evaluated in the timed steps.
    pub pairs: usize,
    /// Simulated time of the timed steps (s).
    pub simulated: f64,
    /// Steps among the timed ones that rebuilt the neighbour lists.
    pub rebuilds: u64,
    /// Seconds per phase: neighbour search, density, forces, integration, pressure solve.
    pub phases: [f64; 5],
    /// Timed steps (`case.steps`, or the steps the window took).
    pub steps: usize,
    /// Mean density and divergence iterations per timed step (DFSPH; 0 otherwise).
    pub iterations: [f64; 2],
    /// Peak resident memory of the process (MB), VmHWM.
    pub peak_mb: f64,
    /// Resident memory at the end (MB), VmRSS.
    pub live_mb: f64,
}

impl Measured {
    /// Fluid particles × steps per second.
    pub fn particle_steps_per_second(&self) -> f64 {
        (self.particles * self.steps) as f64 / self.seconds
    }

    /// Pair interactions evaluated per second.
    pub fn pair_interactions_per_second(&self) -> f64 {
        self.pairs as f64 / self.seconds
    }

    /// The `RESULT …` line.
    pub fn line(&self) -> String {
        format!(
            "RESULT scene={} method={} n={} nb={} threads={} warmup={} steps={} from={} simulated={:.6} secs={:.6} \
             pps={:.3e} pips={:.3e} sim_per_wall={:.5} rss_mb={:.1} live_mb={:.1} rebuilds={} neighbor_s={:.6} \
             density_s={:.6} forces_s={:.6} integration_s={:.6} pressure_s={:.6} density_iters={:.2} \
             divergence_iters={:.2}",
            self.case.scene,
            if self.case.dfsph { "dfsph" } else { "muller2003" },
            self.particles,
            self.boundary,
            self.threads,
            self.case.warmup,
            self.steps,
            self.case.from,
            self.simulated,
            self.seconds,
            self.particle_steps_per_second(),
            self.pair_interactions_per_second(),
            self.simulated / self.seconds,
            self.peak_mb,
            self.live_mb,
            self.rebuilds,
            self.phases[0],
            self.phases[1],
            self.phases[2],
            self.phases[3],
            self.phases[4],
            self.iterations[0],
            self.iterations[1],
        )
    }
}

/// A field of /proc/self/status in MB (NaN where there is none).
pub fn status_mb(field: &str) -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with(field)).map(str::to_owned))
        .and_then(|l| l.split_whitespace().nth(1).and_then(|kb| kb.parse::<f64>().ok()))
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

/// What the timed loop steps: a whole world, or one rank's part of a split run.
trait Stepper<V: Vector> {
    fn step(&mut self) -> Result<StepReport, SimError>;
    fn world(&self) -> &World<V>;
}

impl<V: Vector> Stepper<V> for World<V> {
    fn step(&mut self) -> Result<StepReport, SimError> {
        World::step(self)
    }
    fn world(&self) -> &World<V> {
        self
    }
}

impl<V: Vector, C: Communicator> Stepper<V> for Distributed<V, C> {
    fn step(&mut self) -> Result<StepReport, SimError> {
        Distributed::step(self)
    }
    fn world(&self) -> &World<V> {
        &self.world
    }
}

/// The case's world, as every rank builds it.
fn world_of<V: Vector>(case: &Case) -> Result<World<V>, BenchError> {
    Ok(scene_of::<V>(case).build()?)
}

/// The peers' dam break with the peers' viscosity: fluid–fluid only, the walls slip (salva's
/// and SPlisHSPlasH's harnesses), so both sides time the same work; eddy's default no-slip
/// walls are timed beside it in BENCHMARKS.md.
fn scene_of<V: Vector>(case: &Case) -> Scene<V> {
    let mut scene = Scene::<V>::dam_break(case.particles);
    scene.forces.viscosity_model = eddy::params::ViscosityModel::Muller2003;
    if case.dfsph {
        scene.solver = Solver::Dfsph(Default::default());
    }
    scene
}

/// Runs `stepper` to the case's start: to `from` simulated seconds, then the warm-up steps.
fn to_start<V: Vector>(case: &Case, stepper: &mut impl Stepper<V>) -> Result<(), BenchError> {
    while stepper.world().time < case.from {
        stepper.step()?;
    }
    for _ in 0..case.warmup {
        stepper.step()?;
    }
    Ok(())
}

/// Times the case's steps from where `stepper` is (after [`to_start`]); the fluid particles are
/// the world's (this rank's owned ones and ghosts in a split run: the caller counts them).
fn time<V: Vector>(case: &Case, stepper: &mut impl Stepper<V>) -> Result<Measured, BenchError> {
    let (before, rebuilds) = (stepper.world().timings, stepper.world().rebuilds);
    let (mut pairs, mut simulated, mut steps) = (0usize, 0.0f64, 0usize);
    let mut iterations = [0.0f64; 2];
    let start = Instant::now();
    let end = stepper.world().time + case.window;
    while if case.window > 0.0 { stepper.world().time < end } else { steps < case.steps } {
        let report = stepper.step()?;
        pairs += report.fluid_pairs + report.boundary_pairs;
        simulated += report.dt as f64;
        steps += 1;
        if let Some(solver) = report.pressure_solver {
            iterations[0] += solver.density_iterations as f64;
            iterations[1] += solver.divergence_iterations as f64;
        }
    }
    let seconds = start.elapsed().as_secs_f64();
    let world = stepper.world();
    let t = world.timings;
    Ok(Measured {
        case: case.clone(),
        particles: world.fluid.len(),
        boundary: world.boundary.len(),
        threads: rayon::current_num_threads(),
        seconds,
        pairs,
        simulated,
        rebuilds: world.rebuilds - rebuilds,
        phases: [
            (t.neighbor_search - before.neighbor_search).as_secs_f64(),
            (t.density - before.density).as_secs_f64(),
            (t.forces - before.forces).as_secs_f64(),
            (t.integration - before.integration).as_secs_f64(),
            (t.pressure_solve - before.pressure_solve).as_secs_f64(),
        ],
        steps,
        iterations: iterations.map(|i| i / steps.max(1) as f64),
        peak_mb: status_mb("VmHWM:"),
        live_mb: status_mb("VmRSS:"),
    })
}

/// The case in one process.
fn alone<V: Vector>(case: &Case) -> Result<Measured, BenchError> {
    let mut world = world_of::<V>(case)?;
    to_start(case, &mut world)?;
    time(case, &mut world)
}

/// One rank's share of a split case's timed steps.
#[derive(Debug, Clone, PartialEq)]
pub struct RankShare {
    /// The rank.
    pub rank: usize,
    /// Fluid particles it owns at the end.
    pub particles: usize,
    /// Ghosts it holds at the end.
    pub ghosts: usize,
    /// Boundary particles it holds at the end (those near its cells).
    pub boundary: usize,
    /// Bytes it sent per timed step (the ghosts' exchanges, migration, the reductions' words).
    pub bytes_per_step: f64,
    /// Seconds of the timed steps it spent in the exchanges (waiting for the others included).
    pub communication: f64,
    /// Wall time of its timed steps (s).
    pub seconds: f64,
    /// Particles that moved to another rank during the timed steps.
    pub migrated: u64,
    /// Rebuilds that split the cells anew during the timed steps.
    pub rebalances: u64,
    /// Its peak resident memory (MB).
    pub peak_mb: f64,
}

impl RankShare {
    /// Ghosts per owned particle.
    pub fn ghost_fraction(&self) -> f64 {
        self.ghosts as f64 / self.particles.max(1) as f64
    }

    /// The `RANK …` line that follows a split case's `RESULT` line.
    pub fn line(&self) -> String {
        format!(
            "RANK rank={} particles={} ghosts={} ghost_fraction={:.4} boundary={} bytes_per_step={:.0} \
             comm_s={:.6} comm_fraction={:.4} migrated={} rebalances={} rss_mb={:.1}",
            self.rank,
            self.particles,
            self.ghosts,
            self.ghost_fraction(),
            self.boundary,
            self.bytes_per_step,
            self.communication,
            self.communication / self.seconds.max(f64::MIN_POSITIVE),
            self.migrated,
            self.rebalances,
            self.peak_mb,
        )
    }
}

/// A split case's measures and every rank's share.
pub type SplitMeasured = (Measured, Vec<RankShare>);

/// Times `case` split between the ranks of `comm`, every rank calling it together (each in its
/// own thread pool): on rank 0 the whole run's measures (its particles the whole fluid, its
/// phases rank 0's) and every rank's share; `None` on the others. Gives the communicator back.
pub fn measure_split<C: Communicator>(case: &Case, comm: C) -> Result<(Option<SplitMeasured>, C), BenchError> {
    check(case)?;
    match case.scene.as_str() {
        "dam2d" => time_split::<Vec2, C>(case, comm),
        "dam3d" => time_split::<Vec3A, C>(case, comm),
        other => Err(unknown_scene(other)),
    }
}

fn time_split<V: Vector, C: Communicator>(case: &Case, comm: C) -> Result<(Option<SplitMeasured>, C), BenchError> {
    // Each rank adds its own part of the fluid; the whole boundary counted before a rank keeps
    // the part near its cells.
    let scene = scene_of::<V>(case);
    let empty = scene.build_without_fluid()?;
    let boundary = empty.boundary.len();
    let mut run = Distributed::from_scene(empty, &scene, comm)?;
    to_start(case, &mut run)?;
    // The exchanges of the timed steps only.
    let before = run.stats();
    let mut measured = time(case, &mut run)?;
    let after = run.stats();
    let words = split_u64;
    let mut mine = Vec::new();
    mine.extend(words(after.owned as u64));
    mine.extend(words(after.ghosts as u64));
    mine.extend(words(4 * (after.words_sent - before.words_sent)));
    mine.extend(words((after.time - before.time).as_secs_f64().to_bits()));
    mine.extend(words(measured.seconds.to_bits()));
    mine.extend(words(after.migrated - before.migrated));
    mine.extend(words(after.rebalances - before.rebalances));
    mine.extend(words(measured.peak_mb.to_bits()));
    mine.extend(words(after.boundary as u64));
    let rank = run.rank();
    let all = run.comm().all_gather(&mine).map_err(|e| BenchError::Invalid(e.to_string()))?;
    let comm = run.into_comm();
    if rank != 0 {
        return Ok((None, comm));
    }
    let steps = measured.steps.max(1) as f64;
    let shares: Vec<RankShare> = all
        .iter()
        .enumerate()
        .map(|(r, w)| {
            let at = |k: usize| join_u64(w[2 * k], w[2 * k + 1]);
            RankShare {
                rank: r,
                particles: at(0) as usize,
                ghosts: at(1) as usize,
                bytes_per_step: at(2) as f64 / steps,
                communication: f64::from_bits(at(3)),
                seconds: f64::from_bits(at(4)),
                migrated: at(5),
                rebalances: at(6),
                peak_mb: f64::from_bits(at(7)),
                boundary: at(8) as usize,
            }
        })
        .collect();
    measured.particles = shares.iter().map(|s| s.particles).sum();
    measured.boundary = boundary;
    measured.peak_mb = shares.iter().map(|s| s.peak_mb).fold(0.0, f64::max);
    Ok((Some((measured, shares)), comm))
}

fn unknown_scene(other: &str) -> BenchError {
    BenchError::Invalid(format!("there is no bench scene `{other}`: dam2d or dam3d (the peers' dam breaks)"))
}

/// Times `case` in the current thread pool.
pub fn measure(case: &Case) -> Result<Measured, BenchError> {
    check(case)?;
    match case.scene.as_str() {
        "dam2d" => alone::<Vec2>(case),
        "dam3d" => alone::<Vec3A>(case),
        other => Err(unknown_scene(other)),
    }
}

/// The case's arguments checked: what is allowed.
fn check(case: &Case) -> Result<(), BenchError> {
    let limit = eddy::params::MAX_PARTICLES as usize;
    if !(100..=limit).contains(&case.particles) {
        return Err(BenchError::Invalid(format!(
            "--particles {} is not allowed: between 100 and {limit}",
            case.particles
        )));
    }
    if !(case.window >= 0.0 && case.window.is_finite()) {
        return Err(BenchError::Invalid(format!("--window {} is not allowed: simulated seconds ≥ 0", case.window)));
    }
    if case.steps == 0 && case.window == 0.0 {
        return Err(BenchError::Invalid("--steps 0 is not allowed: at least 1 timed step".into()));
    }
    if !(case.from >= 0.0 && case.from.is_finite()) {
        return Err(BenchError::Invalid(format!("--from {} is not allowed: simulated seconds ≥ 0", case.from)));
    }
    Ok(())
}

/// The machine in one line: cores and CPU model.
pub fn machine() -> String {
    let model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(str::trim)
                .map(str::to_owned)
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    format!("{cores} cores, {model}")
}
