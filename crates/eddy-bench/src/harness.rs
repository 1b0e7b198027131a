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

use eddy::{Scene, SetupError, SimError, Solver, Vector};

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

fn time<V: Vector>(case: &Case) -> Result<Measured, BenchError> {
    let mut scene = Scene::<V>::dam_break(case.particles);
    if case.dfsph {
        scene.solver = Solver::Dfsph(Default::default());
    }
    let mut world = scene.build()?;
    world.run_until(case.from)?;
    for _ in 0..case.warmup {
        world.step()?;
    }
    let (before, rebuilds) = (world.timings, world.rebuilds);
    let (mut pairs, mut simulated, mut steps) = (0usize, 0.0f64, 0usize);
    let mut iterations = [0.0f64; 2];
    let start = Instant::now();
    let end = world.time + case.window;
    while if case.window > 0.0 { world.time < end } else { steps < case.steps } {
        let report = world.step()?;
        pairs += report.fluid_pairs + report.boundary_pairs;
        simulated += report.dt as f64;
        steps += 1;
        if let Some(solver) = report.pressure_solver {
            iterations[0] += solver.density_iterations as f64;
            iterations[1] += solver.divergence_iterations as f64;
        }
    }
    let seconds = start.elapsed().as_secs_f64();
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

/// Times `case` in the current thread pool.
pub fn measure(case: &Case) -> Result<Measured, BenchError> {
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
    match case.scene.as_str() {
        "dam2d" => time::<Vec2>(case),
        "dam3d" => time::<Vec3A>(case),
        other => Err(BenchError::Invalid(format!(
            "there is no bench scene `{other}`: dam2d or dam3d (the peers' dam breaks)"
        ))),
    }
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
