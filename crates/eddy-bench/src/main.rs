//! `eddy-bench`: the benchmarks that answer the talk's questions beyond `eddy bench`.
//!
//! ```sh
//! cargo run --release -p eddy-bench -- neighbors            # grid vs KD-tree vs brute force
//! cargo run --release -p eddy-bench -- scaling              # 3D dam break, 10k to 10M particles
//! cargo run --release -p eddy-bench -- surface FRAME.ply --spacing DX   # colour field + marching cubes
//! ```
//!
//! Each writes a table (stdout and CSV) and a log-log plot (PNG) into `--out` (default
//! `out/bench`).

mod neighbors;
mod scaling;

use std::path::PathBuf;

use anyhow::Context;
use clap::{Parser, Subcommand};

/// eddy's comparison benchmarks.
#[derive(Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Fixed-radius neighbour search: eddy's grid, a KD-tree (kiddo) and brute force, build and
    /// query, 2D and 3D, N from 1,000 to 1,000,000.
    Neighbors {
        /// Largest N.
        #[arg(long, default_value_t = 1_000_000)]
        max: usize,
        /// Brute force up to this N (its time grows as N²).
        #[arg(long, default_value_t = 100_000)]
        brute_max: usize,
        /// Repetitions per N (the median is kept).
        #[arg(long, default_value_t = 3)]
        reps: usize,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Output folder.
        #[arg(long, default_value = "out/bench")]
        out: PathBuf,
    },
    /// The 3D dam break from 10,000 particles up to `--max` (as far as the memory allows):
    /// particle-steps/s, bytes per particle and time per phase, each N in its own process.
    Scaling {
        /// Largest N.
        #[arg(long, default_value_t = 10_000_000)]
        max: usize,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Output folder.
        #[arg(long, default_value = "out/bench")]
        out: PathBuf,
    },
    /// The surface reconstruction of one particle frame (a PLY of `eddy run`): the colour field
    /// on a grid of half the spacing, then marching cubes at iso ½, as `eddy mesh` runs them;
    /// one RESULT line with the median of each phase.
    Surface {
        /// The frame (PLY).
        frame: PathBuf,
        /// The particle spacing of the run (m).
        #[arg(long)]
        spacing: f32,
        /// Repetitions (the median is kept).
        #[arg(long, default_value_t = 3)]
        reps: usize,
        /// Write the mesh here (OBJ).
        #[arg(long)]
        mesh: Option<PathBuf>,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// One timed case in this process (what `scaling` runs per N): one RESULT line.
    #[command(hide = true)]
    Case {
        #[arg(long)]
        scene: String,
        #[arg(long)]
        particles: usize,
        #[arg(long)]
        steps: usize,
        #[arg(long)]
        warmup: usize,
    },
}

/// Writes `text` to `out/name` (atomically) and prints the path.
pub(crate) fn write_csv(out: &std::path::Path, name: &str, text: &str) -> anyhow::Result<()> {
    let path = out.join(name);
    eddy::io::write_atomic(&path, |w| w.write_all(text.as_bytes()))
        .with_context(|| format!("writing {}", path.display()))?;
    println!("\n{}", path.display());
    Ok(())
}

/// Draws `plot` into `out/name` and prints the path.
pub(crate) fn write_plot(out: &std::path::Path, name: &str, plot: &eddy_validate::plot::Plot) -> anyhow::Result<()> {
    let path = out.join(name);
    plot.write_png(&path)?;
    println!("{}", path.display());
    Ok(())
}

fn pool(threads: Option<usize>) -> anyhow::Result<rayon::ThreadPool> {
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(t) = threads {
        anyhow::ensure!(t > 0, "--threads 0 is not allowed: at least 1");
        builder = builder.num_threads(t);
    }
    builder.build().context("starting the thread pool")
}

fn main() -> anyhow::Result<()> {
    match Cli::parse().command {
        Command::Neighbors { max, brute_max, reps, threads, out } => {
            let pool = pool(threads)?;
            pool.install(|| neighbors::report(max, brute_max, reps, &out))
        }
        Command::Scaling { max, threads, out } => scaling::report(max, threads, &out),
        Command::Surface { frame, spacing, reps, mesh, threads } => {
            let pool = pool(threads)?;
            pool.install(|| eddy_bench::surface::report(&frame, spacing, reps, mesh.as_deref()))
        }
        Command::Case { scene, particles, steps, warmup } => {
            let case = eddy_bench::Case { scene, particles, steps, warmup, from: 0.0, dfsph: false, window: 0.0 };
            let measured = eddy_bench::measure(&case)?;
            println!("{}", measured.line());
            Ok(())
        }
    }
}
