//! `eddy bench`: the standard cases or one, timed by [`eddy_bench::harness`], each printed as its
//! `RESULT …` line, then a table. Under `mpirun` (the `mpi` feature), or with the hidden
//! `--ranks N`, each case is split between the ranks, and its `RESULT` line is followed by one
//! `RANK …` line per rank: its particles, ghosts, bytes sent per step and time in the exchanges.

use anyhow::{anyhow, Context};
use eddy::distributed::{Communicator, ThreadComm};
use eddy_bench::{machine, measure, measure_split, Case, Measured};

use crate::run::Launch;

/// Runs `cases` in a pool of `threads` (all cores by default), printing each RESULT line as it
/// is measured and a table at the end; split between ranks as `ranks` or `mpirun` says.
pub fn run(cases: &[Case], threads: Option<usize>, ranks: Option<usize>) -> anyhow::Result<()> {
    match Launch::with_ranks(ranks)? {
        Launch::Alone => alone(cases, threads),
        Launch::Threads(n) => {
            let comms = ThreadComm::group(n);
            let results: Vec<anyhow::Result<()>> = std::thread::scope(|s| {
                let handles: Vec<_> =
                    comms.into_iter().map(|comm| s.spawn(move || split(cases, threads, comm))).collect();
                handles.into_iter().map(|h| h.join().unwrap_or_else(|_| Err(anyhow!("a rank panicked")))).collect()
            });
            results.into_iter().collect()
        }
        #[cfg(feature = "mpi")]
        Launch::Mpi(comm) => split(cases, threads, comm),
    }
}

/// The cases in one process.
fn alone(cases: &[Case], threads: Option<usize>) -> anyhow::Result<()> {
    // The whole step loop in one pool: waking threads for every parallel loop is costly.
    let pool = crate::thread_pool(threads)?;
    println!("# eddy {} bench, {}", env!("CARGO_PKG_VERSION"), machine());
    let mut results = Vec::new();
    for case in cases {
        let measured = pool.install(|| measure(case)).with_context(|| context(case))?;
        println!("{}", measured.line());
        results.push(measured);
    }
    table(&results);
    Ok(())
}

/// This rank's part of every case, in its own pool of `threads`; rank 0 prints.
fn split<C: Communicator + Send>(cases: &[Case], threads: Option<usize>, mut comm: C) -> anyhow::Result<()> {
    let pool = crate::thread_pool(threads)?;
    let (rank, size) = (comm.rank(), comm.size());
    if rank == 0 {
        println!("# eddy {} bench, {}, split between {size} ranks", env!("CARGO_PKG_VERSION"), machine());
    }
    let mut results = Vec::new();
    for case in cases {
        let (measured, back) = pool.install(|| measure_split(case, comm)).with_context(|| context(case))?;
        comm = back;
        if let Some((measured, shares)) = measured {
            println!("{} ranks={size}", measured.line());
            for share in &shares {
                println!("{}", share.line());
            }
            results.push(measured);
        }
    }
    if rank == 0 {
        table(&results);
    }
    Ok(())
}

fn context(case: &Case) -> String {
    format!("bench case {} {}", case.scene, case.particles)
}

/// The table of the cases' rates.
fn table(results: &[Measured]) {
    println!(
        "\n{:<7} {:>9} {:>7} {:>6} {:>11} {:>11} {:>9}",
        "scene", "particles", "threads", "steps", "pps", "pips", "rss MB"
    );
    for m in results {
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
}
