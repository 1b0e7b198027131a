//! A run split between ranks ([`eddy::distributed`]): the processes of `mpirun` (the `mpi`
//! feature) or threads standing for them (the hidden `--ranks N`, which tests the
//! decomposition without MPI). Every rank steps its part. At the frame times each rank writes
//! its piece of the VTK frame (`frames/frame_NNNNN_R.vtu`, listed by rank 0's
//! `frame_NNNNN.pvtu`, which `particles.pvd` lists); the fluid is gathered on rank 0 for the
//! other formats, and rank 0 alone writes the rest of the output folder: those frames,
//! `final.*` (whole), the video, the checkpoint (in the single-process format: any number of
//! ranks resumes it) and `summary.json` — the files a single process writes, from the same
//! state.

use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context};
use eddy::distributed::{Communicator, Distributed, ThreadComm};
use eddy::io::particles::{write_pvd, write_pvtu, ParticleFrame};
use eddy::io::write_atomic;
use eddy::scene::file::{Format, SceneFile};
use eddy::scene::Scene;
use eddy::{Vector, World};

use super::{phases_of, summary_of, write_bodies, write_bodies_series, write_body_rows, Book, Progress};
use crate::frames::{geometry_of, make_video, style_for, write_frame};
use crate::summary::RankSummary;
use crate::ReportArgs;

/// How a run is laid out over processes.
pub enum Launch {
    /// One process, as always.
    Alone,
    /// `n` threads of this process standing for ranks (each with its own pool).
    Threads(usize),
    /// The ranks of `mpirun`.
    #[cfg(feature = "mpi")]
    Mpi(crate::mpi::Mpi),
}

impl Launch {
    /// The launch `report` asks for: threads standing for ranks, MPI's ranks when this is
    /// one of several processes of `mpirun`, or one process.
    pub fn of(report: &ReportArgs) -> anyhow::Result<Self> {
        Self::with_ranks(report.ranks)
    }

    /// The launch for `--ranks` (`ranks`; threads standing for ranks), or else MPI's ranks
    /// under `mpirun`, or one process.
    pub fn with_ranks(ranks: Option<usize>) -> anyhow::Result<Self> {
        if let Some(n) = ranks {
            if n == 0 {
                bail!("--ranks 0 is not allowed: at least one rank");
            }
            return Ok(if n == 1 { Launch::Alone } else { Launch::Threads(n) });
        }
        #[cfg(feature = "mpi")]
        if let Some(world) = crate::mpi::Mpi::world() {
            return Ok(Launch::Mpi(world));
        }
        Ok(Launch::Alone)
    }

    /// Whether this process writes the output folder (rank 0, or the only process).
    pub fn writes(&self) -> bool {
        match self {
            Launch::Alone | Launch::Threads(_) => true,
            #[cfg(feature = "mpi")]
            Launch::Mpi(m) => m.rank() == 0,
        }
    }
}

/// What every rank starts from: the same on every rank.
#[derive(Clone, Copy)]
pub enum Start<'a, V: Vector> {
    /// The scene's beginning: each rank adds the fluid of its own cells to the scene's world
    /// without fluid, so none holds the whole fluid ([`Distributed::from_scene`]).
    Scene(&'a Scene<V>),
    /// A whole world (a restored checkpoint) that each rank builds and keeps its part of.
    World(&'a (dyn Fn() -> anyhow::Result<World<V>> + Sync)),
}

/// Runs the run `start` begins split as `launch` says (not [`Launch::Alone`]).
pub fn drive<V: Vector>(
    file: &SceneFile,
    start: Start<'_, V>,
    book: Book,
    out: &Path,
    report: &ReportArgs,
    launch: Launch,
) -> anyhow::Result<()> {
    match launch {
        Launch::Alone => unreachable!("a single process runs the ordinary loop"),
        Launch::Threads(n) => {
            // Each thread builds its part, as each process would.
            let comms = ThreadComm::group(n);
            let results: Vec<anyhow::Result<()>> = std::thread::scope(|s| {
                let handles: Vec<_> = comms
                    .into_iter()
                    .map(|comm| {
                        let book = book.clone();
                        s.spawn(move || in_pool(file, start, book, out, report, comm))
                    })
                    .collect();
                handles.into_iter().map(|h| h.join().unwrap_or_else(|_| Err(anyhow!("a rank panicked")))).collect()
            });
            results.into_iter().next().unwrap_or(Ok(()))
        }
        #[cfg(feature = "mpi")]
        Launch::Mpi(comm) => in_pool(file, start, book, out, report, comm),
    }
}

/// One rank's run, in a pool of `--threads` threads.
fn in_pool<V: Vector, C: Communicator + Send>(
    file: &SceneFile,
    start: Start<'_, V>,
    book: Book,
    out: &Path,
    report: &ReportArgs,
    comm: C,
) -> anyhow::Result<()> {
    let pool = crate::thread_pool(report.threads)?;
    let threads = pool.current_num_threads();
    pool.install(|| rank_loop(file, start, book, out, report, threads, comm))
}

fn rank_loop<V: Vector, C: Communicator>(
    file: &SceneFile,
    start: Start<'_, V>,
    mut book: Book,
    out: &Path,
    report: &ReportArgs,
    threads: usize,
    comm: C,
) -> anyhow::Result<()> {
    let session = Instant::now();
    // Drawn on rank 0 from the whole boundary, before a rank keeps only the part near its cells.
    let root = comm.rank() == 0;
    let whole = match start {
        Start::Scene(scene) => scene.build_without_fluid()?,
        Start::World(make) => make()?,
    };
    let geometry = root.then(|| geometry_of(&whole, file));
    let boundary_particles = whole.boundary.len();
    let mut run = match start {
        Start::Scene(scene) => Distributed::from_scene(whole, scene, comm),
        Start::World(_) => Distributed::new(whole, comm),
    }
    .map_err(anyhow::Error::new)?;
    let (ranks, duration, every) = (run.size(), file.duration, file.frame_interval());
    let mut output_time = Duration::ZERO;
    let mut step_time = Duration::ZERO;
    let particles = total_particles(&mut run)?;
    let style = style_for(&run.world, file, particles);
    if root && !report.quiet && !report.json {
        eprintln!(
            "eddy: {}: {particles} fluid particles split between {ranks} ranks × {threads} threads, {duration} s simulated",
            book.preset.clone().or(book.scene.clone()).unwrap_or_default(),
        );
        eprintln!("  output in {}", out.display());
    }
    // Frame k at t ≥ k·every. Its VTK file is parallel: each rank writes its piece
    // (`frame_NNNNN_R.vtu`, its particles by id with their ids), then rank 0 the `.pvtu` that
    // lists them, in the `.pvd` series. The other formats (and `final.*`, whole) are gathered
    // on rank 0, which writes them. Every rank learns whether every rank could.
    let write =
        |run: &mut Distributed<V, C>, book: &mut Book, stem: &str, output_time: &mut Duration| -> anyhow::Result<()> {
            let t0 = Instant::now();
            let parallel = stem != "final" && file.output.formats.contains(&Format::Vtk);
            let pieces: Vec<String> = (0..ranks).map(|r| format!("{stem}_{r}.vtu")).collect();
            if parallel {
                let (piece, ids) = run.piece();
                let path = out.join(&pieces[run.rank()]);
                let written = write_atomic(&path, |w| piece.write_vtu_piece(&ids, w))
                    .with_context(|| format!("writing {}", path.display()));
                let all = run.comm().all_gather(&[u32::from(written.is_ok())])?;
                written?;
                if let Some(r) = all.iter().position(|w| w[0] == 0) {
                    bail!("rank {r} could not write its piece of {stem} in {} (its message says why)", out.display());
                }
            }
            let rest: Vec<Format> = if stem == "final" {
                file.output.formats.clone()
            } else {
                file.output.formats.iter().copied().filter(|&f| f != Format::Vtk).collect()
            };
            let gathered = if rest.is_empty() { None } else { run.gather(0)? };
            let written = root.then(|| -> anyhow::Result<Vec<String>> {
                let mut written = Vec::new();
                let world = &run.world;
                let bodies = world.first_body_solid().is_some();
                if let Some(fluid) = gathered {
                    let frame = ParticleFrame::from_fluid(&fluid, world.time);
                    let mut geometry = geometry.clone().expect("rank 0 draws");
                    if bodies {
                        // Every rank holds every body particle: drawn where they are now.
                        geometry.bodies = geometry_of(world, file).bodies;
                    }
                    written = write_frame(&frame, &rest, out, stem, &geometry, &style)?;
                }
                if bodies {
                    let body_stem = if stem == "final" {
                        "final_bodies".to_string()
                    } else {
                        write_body_rows(world, book, out)?;
                        stem.replace("frames/frame_", "frames/bodies_")
                    };
                    written.extend(write_bodies(world, &file.output.formats, out, &body_stem)?);
                }
                if parallel {
                    let pvtu = format!("{stem}.pvtu");
                    let names: Vec<String> = pieces
                        .iter()
                        .map(|p| Path::new(p).file_name().expect("a file").to_string_lossy().into_owned())
                        .collect();
                    let (time, dimension) = (run.world.time, V::DIM);
                    write_atomic(&out.join(&pvtu), |w| write_pvtu(w, time, dimension, &names))
                        .with_context(|| format!("writing {}", out.join(&pvtu).display()))?;
                    written.extend(pieces.iter().cloned());
                    written.push(pvtu.clone());
                    book.vtk_frames.push((run.world.time, pvtu));
                    let frames = &book.vtk_frames;
                    write_atomic(&out.join("particles.pvd"), |w| write_pvd(w, frames))
                        .with_context(|| format!("writing {}", out.join("particles.pvd").display()))?;
                    written.push("particles.pvd".into());
                    write_bodies_series(&run.world, book, out)?;
                }
                Ok(written)
            });
            let ok = written.as_ref().is_none_or(|w| w.is_ok());
            let all = run.comm().all_gather(&[u32::from(ok)])?;
            if let Some(w) = written {
                book.outputs.extend(w?);
            }
            if all.iter().any(|w| w[0] == 0) {
                bail!("rank 0 could not write the output in {} (its message says why)", out.display());
            }
            *output_time += t0.elapsed();
            Ok(())
        };
    if run.world.step == 0 && book.frame_index == 0 {
        write(&mut run, &mut book, "frames/frame_00000", &mut output_time)?;
        book.frame_index = 1;
    }
    // The checkpoint, in the single-process format, with this session's times added to the
    // book's: gathered on rank 0, which writes it.
    let save = |run: &mut Distributed<V, C>, book: &Book, phases, wall: f64, stepping: f64| -> anyhow::Result<()> {
        let state = run.state(0)?;
        let written = state.map(|state| {
            let mut saved = book.clone();
            saved.phases = phases;
            saved.wall_time += wall;
            saved.step_time += stepping;
            saved.outputs.insert(super::CHECKPOINT.into());
            let extra = serde_json::to_vec(&saved).expect("the bookkeeping serialises");
            let bytes = eddy::io::checkpoint::encode(&state, &extra);
            let path = out.join(super::CHECKPOINT);
            write_atomic(&path, |w| w.write_all(&bytes)).with_context(|| format!("writing {}", path.display()))
        });
        let ok = written.as_ref().is_none_or(|w| w.is_ok());
        let all = run.comm().all_gather(&[u32::from(ok)])?;
        if let Some(w) = written {
            w?;
        }
        if all.iter().any(|w| w[0] == 0) {
            bail!("rank 0 could not write the checkpoint in {} (its message says why)", out.display());
        }
        Ok(())
    };
    let mut progress = if root { Progress::new(report, duration, run.world.time) } else { Progress::Quiet };
    let start_phases = run.world.timings;
    let mut status = Ok(());
    while run.world.time < duration {
        let t0 = Instant::now();
        let result = run.step();
        step_time += t0.elapsed();
        let r = match result {
            Ok(r) => r,
            Err(e) => {
                status = Err(e);
                break;
            }
        };
        book.add(&r, run.stepped());
        if run.world.time + 1e-9 * every >= book.frame_index as f64 * every {
            let stem = format!("frames/frame_{:05}", book.frame_index);
            write(&mut run, &mut book, &stem, &mut output_time)?;
            book.frame_index += 1;
        }
        if let Some(c) = file.output.checkpoint_every {
            if run.world.time + 1e-9 * c >= (book.checkpoint_index + 1) as f64 * c && run.world.time < duration {
                let t0 = Instant::now();
                book.checkpoint_index += 1;
                book.outputs.insert(super::CHECKPOINT.into());
                let phases = phases_of(&book, &run.world, start_phases, output_time);
                let (wall, stepping) = (session.elapsed().as_secs_f64(), step_time.as_secs_f64());
                save(&mut run, &book, phases, wall, stepping)?;
                output_time += t0.elapsed();
            }
        }
        let seconds = step_time.as_secs_f64().max(1e-9);
        let steps = run.world.step as f64;
        progress.update(run.world.time, duration, || {
            format!(
                "t = {:.3}/{duration} s | step {} | {:.0} steps/s | max density error {:.2} %",
                run.world.time,
                run.world.step,
                steps / seconds,
                crate::summary::step_density_error(&r) * 100.0
            )
        });
    }
    progress.finish();
    if status.is_ok() {
        write(&mut run, &mut book, "final", &mut output_time)?;
        if root && file.output.video.unwrap_or(true) && file.output.formats.contains(&Format::Png) {
            let t0 = Instant::now();
            let (written, note) = make_video(out, file.output.fps.unwrap_or(20.0))?;
            book.outputs.extend(written);
            if let (Some(note), false) = (note, report.quiet || report.json) {
                eprintln!("  {note}");
            }
            output_time += t0.elapsed();
        }
        book.outputs.insert(super::CHECKPOINT.into());
        let phases = phases_of(&book, &run.world, start_phases, output_time);
        save(&mut run, &book, phases, session.elapsed().as_secs_f64(), step_time.as_secs_f64())?;
    }
    // The ranks' shares, gathered for the summary.
    let stats = run.stats();
    let mine = [
        stats.owned as u32,
        stats.ghosts as u32,
        (stats.words_sent * 4 / run.world.step.max(1)) as u32,
        stats.time.as_secs_f64().to_bits() as u32,
        (stats.time.as_secs_f64().to_bits() >> 32) as u32,
        stats.migrated as u32,
        stats.rebalances as u32,
        stats.boundary as u32,
    ];
    let all = run.comm().all_gather(&mine)?;
    let now = all.iter().map(|w| w[0] as usize).sum();
    if root {
        let wall = book.wall_time + session.elapsed().as_secs_f64();
        let phases = phases_of(&book, &run.world, start_phases, output_time);
        let stepping = book.step_time + step_time.as_secs_f64();
        let mut summary = summary_of(&run.world, &book, out, threads, (wall, stepping, phases), &status);
        summary.particles = now;
        summary.boundary_particles = boundary_particles;
        // The particles each step moved, summed (emitters and sinks change the count); a book
        // from before the sum was kept: the particles now, for every step.
        let particle_steps =
            if book.particle_steps > 0.0 { book.particle_steps } else { (now as u64 * run.world.step) as f64 };
        summary.particle_steps_per_second = particle_steps / wall.max(1e-9);
        summary.ranks = Some(
            all.iter()
                .enumerate()
                .map(|(rank, w)| RankSummary {
                    rank,
                    particles: w[0] as usize,
                    ghosts: w[1] as usize,
                    bytes_sent_per_step: w[2] as u64,
                    communication_time: f64::from_bits(w[3] as u64 | (w[4] as u64) << 32),
                    migrated: w[5] as u64,
                    boundary: w[7] as usize,
                    rebalances: w[6] as u64,
                })
                .collect(),
        );
        let json = serde_json::to_string_pretty(&summary).expect("the summary serialises");
        write_atomic(&out.join("summary.json"), |w| writeln!(w, "{json}"))
            .with_context(|| format!("writing {}", out.join("summary.json").display()))?;
        if report.json {
            println!("{}", serde_json::to_string(&summary).expect("the summary serialises"));
        } else if !report.quiet {
            print!("{}", summary.table(report.profile));
        }
    }
    status.map_err(|e| {
        anyhow::Error::new(e).context(format!(
            "the simulation stopped (rank {} of {ranks}); the frames written so far are in {} (ParaView: particles.pvd)",
            run.rank(),
            out.display()
        ))
    })
}

/// The fluid particles of every rank.
fn total_particles<V: Vector, C: Communicator>(run: &mut Distributed<V, C>) -> anyhow::Result<usize> {
    let owned = run.stats().owned as u32;
    Ok(run.comm().all_gather(&[owned])?.iter().map(|w| w[0] as usize).sum())
}
