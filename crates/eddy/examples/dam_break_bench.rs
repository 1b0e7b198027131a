//! Times the peers' dam breaks and prints one line per run in the format of
//! `../shared/peers/salva-bench`, so the two can be compared by a script:
//!
//! ```sh
//! cargo run --release -p eddy --example dam_break_bench -- dam3d 100000 15
//! RAYON_NUM_THREADS=1 cargo run --release -p eddy --example dam_break_bench -- dam2d 10000 500
//! ```
//!
//! Arguments: scene (`dam2d` or `dam3d`), target particle count, timed steps (after 10 warm-up
//! steps), and optionally a simulated time (s) to run to before the warm-up, to time the flow
//! later on (the peers' window is the first steps, where the fluid barely moves and eddy's
//! neighbour lists are never rebuilt). `rebuilds` counts the timed steps that rebuilt them.
//! `pps` = fluid particles × steps / seconds; `pips` = pair interactions evaluated per second
//! (fluid–fluid and fluid–boundary pairs of the neighbour lists, i.e. within the support radius
//! plus the Verlet skin, self included).

use std::time::Instant;

use eddy::glam::{Vec2, Vec3A};
use eddy::{Scene, Vector};

fn peak_rss_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("VmHWM:")).map(str::to_owned))
        .and_then(|l| l.split_whitespace().nth(1).and_then(|kb| kb.parse::<f64>().ok()))
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

fn run<V: Vector>(
    scene: &str,
    particles: usize,
    steps: usize,
    from: f64,
) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
    let mut world = Scene::<V>::dam_break(particles).build()?;
    world.run_until(from)?;
    for _ in 0..10 {
        world.step()?;
    }
    let before = world.timings;
    let rebuilds = world.rebuilds;
    let start = Instant::now();
    let mut pairs = 0usize;
    let mut simulated = 0.0f64;
    for _ in 0..steps {
        let report = world.step()?;
        pairs += report.fluid_pairs + report.boundary_pairs;
        simulated += report.dt as f64;
    }
    let secs = start.elapsed().as_secs_f64();
    let t = world.timings;
    let n = world.fluid.len();
    println!(
        "RESULT scene={scene} n={n} nb={} threads={} from={from} steps={steps} secs={secs:.3} pps={:.3e} \
         pips={:.3e} sim_per_wall={:.5} rss_mb={:.1} rebuilds={} neighbor_s={:.3} density_s={:.3} forces_s={:.3} \
         integration_s={:.3}",
        world.boundary.len(),
        rayon::current_num_threads(),
        (n * steps) as f64 / secs,
        pairs as f64 / secs,
        simulated / secs,
        peak_rss_mb(),
        world.rebuilds - rebuilds,
        (t.neighbor_search - before.neighbor_search).as_secs_f64(),
        (t.density - before.density).as_secs_f64(),
        (t.forces - before.forces).as_secs_f64(),
        (t.integration - before.integration).as_secs_f64(),
    );
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: dam_break_bench dam2d|dam3d PARTICLES STEPS [FROM_SECONDS]";
    let from = match args.get(3) {
        Some(t) => t.parse::<f64>().map_err(|e| format!("FROM_SECONDS: {e}; {usage}"))?,
        None => 0.0,
    };
    let (scene, particles, steps) = match &args[..args.len().min(3)] {
        [s, n, k] => (
            s.as_str(),
            n.parse::<usize>().map_err(|e| format!("PARTICLES: {e}; {usage}"))?,
            k.parse::<usize>().map_err(|e| format!("STEPS: {e}; {usage}"))?,
        ),
        _ => return Err(usage.into()),
    };
    // The whole step loop in one pool: waking threads for every parallel loop is costly.
    let pool = rayon::ThreadPoolBuilder::new().build()?;
    pool.install(|| match scene {
        "dam2d" => run::<Vec2>(scene, particles, steps, from),
        "dam3d" => run::<Vec3A>(scene, particles, steps, from),
        other => Err(format!("unknown scene {other:?}; {usage}").into()),
    })
}
