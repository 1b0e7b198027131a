//! `eddy bench`: the standard cases or one, timed by [`eddy_bench::harness`], each printed as its
//! `RESULT …` line, then a table.

use anyhow::Context;
use eddy_bench::{machine, measure, Case, Measured};

/// Runs `cases` in a pool of `threads` (all cores by default), printing each RESULT line as it
/// is measured and a table at the end.
pub fn run(cases: &[Case], threads: Option<usize>) -> anyhow::Result<Vec<Measured>> {
    // The whole step loop in one pool: waking threads for every parallel loop is costly.
    let pool = crate::thread_pool(threads)?;
    println!("# eddy {} bench, {}", env!("CARGO_PKG_VERSION"), machine());
    let mut results = Vec::new();
    for case in cases {
        let measured =
            pool.install(|| measure(case)).with_context(|| format!("bench case {} {}", case.scene, case.particles))?;
        println!("{}", measured.line());
        results.push(measured);
    }
    println!(
        "\n{:<7} {:>9} {:>7} {:>6} {:>11} {:>11} {:>9}",
        "scene", "particles", "threads", "steps", "pps", "pips", "rss MB"
    );
    for m in &results {
        println!(
            "{:<7} {:>9} {:>7} {:>6} {:>11.3e} {:>11.3e} {:>9.1}",
            m.case.scene,
            m.particles,
            m.threads,
            m.steps,
            m.particle_steps_per_second(),
            m.pair_interactions_per_second(),
            m.peak_mb
        );
    }
    Ok(results)
}
