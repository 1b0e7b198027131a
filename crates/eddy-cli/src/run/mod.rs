//! `eddy run` and `eddy resume`: the run loop with its outputs (frames, snapshots, checkpoints,
//! summary) and progress reporting.
//!
//! The output folder holds `scene.toml` (the scene with every override applied), `frames/`
//! (`frame_NNNNN.vtu|ply|csv|png`), `particles.pvd` (the VTK series for ParaView), `final.*`
//! (the last state), `checkpoint.bin` (with `--checkpoint-every`, and always at the end) and
//! `summary.json`. Every file is written to a temporary name and renamed.

use std::collections::BTreeSet;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use eddy::glam::{Vec2, Vec3A};
use eddy::io::checkpoint;
use eddy::io::particles::{write_pvd, ParticleFrame};
use eddy::io::write_atomic;
use eddy::scene::file::{locate_field, setup_field, Format, SceneFile};
use eddy::{Vector, World};
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};

use crate::frames::{geometry_of, make_video, style_of, write_frame};
use crate::summary::{Phases, PressureSolver, Summary, Tolerances};
use crate::{LoadedScene, ReportArgs};

/// The run's bookkeeping, kept in checkpoints so a resumed run continues its outputs and its
/// summary. Every field has a default, so a checkpoint written by the Python package (whose
/// extra data holds the scene instead) resumes too.
mod split;

pub use split::Launch;

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(default)]
struct Book {
    preset: Option<String>,
    scene: Option<String>,
    /// VTK frames written, (time, path relative to the output folder), for the `.pvd`.
    vtk_frames: Vec<(f64, String)>,
    /// The next frame's number.
    frame_index: u64,
    /// The next checkpoint's number.
    checkpoint_index: u64,
    max_density_error: f64,
    /// The largest over the steps of each step's 99th percentile of the density error.
    #[serde(default)]
    p99_density_error: f64,
    density_error_sum: f64,
    pair_sum: f64,
    /// Fluid–boundary pairs among them.
    #[serde(default)]
    boundary_pair_sum: f64,
    /// Σ over steps of the fluid particles stepped (emitters and sinks change the count).
    #[serde(default)]
    particle_steps: f64,
    /// Wall time of earlier sessions (s).
    wall_time: f64,
    /// Time spent stepping in earlier sessions (s).
    step_time: f64,
    phases: Phases,
    /// DFSPH's solver reports, summed.
    #[serde(default)]
    pressure_solver: Option<PressureSolver>,
    /// The rows of `bodies.csv` so far (it is written whole at each frame, and a resumed run
    /// goes on from the checkpoint's rows).
    #[serde(default)]
    body_rows: String,
    /// Files written (relative to the output folder).
    outputs: BTreeSet<String>,
    /// The step the current session started from.
    #[serde(skip)]
    resumed_from_step: u64,
}

/// The name of the checkpoint in the output folder.
const CHECKPOINT: &str = "checkpoint.bin";

impl Book {
    /// A step's report added to the run's totals.
    fn add(&mut self, r: &eddy::StepReport, particles: usize) {
        self.particle_steps += particles as f64;
        self.max_density_error = self.max_density_error.max(r.max_density_error as f64);
        self.p99_density_error = self.p99_density_error.max(r.p99_density_error as f64);
        self.density_error_sum += r.mean_density_error as f64;
        self.pair_sum += (r.fluid_pairs + r.boundary_pairs) as f64;
        self.boundary_pair_sum += r.boundary_pairs as f64;
        if let Some(solver) = &r.pressure_solver {
            self.pressure_solver.get_or_insert_with(PressureSolver::default).add(solver);
        }
    }
}

/// Bytes per particle, measured (peak resident memory over particles) with some margin.
fn bytes_per_particle(dimension: usize) -> u64 {
    if dimension == 2 {
        400
    } else {
        1200
    }
}

/// Memory available to a new process (bytes), where the system says.
fn available_memory() -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

fn check_memory(scene: &LoadedScene) -> anyhow::Result<()> {
    let file = &scene.file;
    let count = file.estimated_particles().map_err(|e| locate_field(&scene.label, &scene.text, e))?;
    let need = count * bytes_per_particle(file.dimension);
    if let Some(available) = available_memory() {
        if need > available {
            let field = if file.particles.spacing.is_some() { "particles.spacing" } else { "particles.count" };
            let gib = |b: u64| b as f64 / (1u64 << 30) as f64;
            return Err(locate_field(
                &scene.label,
                &scene.text,
                eddy::scene::file::FieldError {
                    field: field.into(),
                    message: format!(
                        "{count} particles need about {:.1} GiB, more than the {:.1} GiB of memory available: use a larger spacing or fewer particles",
                        gib(need),
                        gib(available)
                    ),
                },
            )
            .into());
        }
    }
    Ok(())
}

/// Starts a fresh run of `scene` into `out` (default `out/<name>`).
pub fn start(
    mut scene: LoadedScene,
    out: Option<PathBuf>,
    checkpoint_every: Option<f64>,
    report: &ReportArgs,
) -> anyhow::Result<()> {
    if let Some(every) = checkpoint_every {
        scene.file.output.checkpoint_every = Some(every);
        if !(every > 0.0 && every.is_finite()) {
            bail!("--checkpoint-every {every} is not allowed: a positive number of simulated seconds");
        }
    }
    check_memory(&scene)?;
    let name = match (&scene.preset, &scene.path) {
        (Some(p), _) => p.clone(),
        (None, Some(path)) => path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or("scene".into()),
        (None, None) => "scene".into(),
    };
    let out = out.unwrap_or_else(|| Path::new("out").join(&name));
    let book = Book {
        preset: scene.preset.clone(),
        scene: scene.path.as_ref().map(|p| p.display().to_string()),
        outputs: BTreeSet::from(["scene.toml".to_string()]),
        ..Book::default()
    };
    match scene.file.dimension {
        2 => fresh::<Vec2>(&scene, &out, book, report),
        _ => fresh::<Vec3A>(&scene, &out, book, report),
    }
}

/// Creates the output folder, and removes the outputs of an earlier run in it.
fn prepare_folder(out: &Path) -> anyhow::Result<()> {
    let frames = out.join("frames");
    std::fs::create_dir_all(&frames).with_context(|| format!("creating the output folder {}", frames.display()))?;
    for folder in [out, frames.as_path()] {
        for entry in std::fs::read_dir(folder).with_context(|| format!("reading {}", folder.display()))? {
            let path = entry?.path();
            let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            let ours = name.starts_with("frame_")
                || name.starts_with("final.")
                || matches!(name.as_str(), "particles.pvd" | "summary.json" | CHECKPOINT);
            if ours && path.is_file() {
                std::fs::remove_file(&path).with_context(|| format!("removing the old output {}", path.display()))?;
            }
        }
    }
    Ok(())
}

/// Builds the world (so that every error of the scene comes before any file is touched), then
/// prepares the output folder and runs. A split run's ranks check the scene the same way (its
/// fluid visited, not held) and each builds only its part.
fn fresh<V: Vector>(scene: &LoadedScene, out: &Path, book: Book, report: &ReportArgs) -> anyhow::Result<()> {
    let (label, text) = (scene.label.as_str(), scene.text.as_str());
    let parsed = scene.file.scene::<V>().map_err(|e| locate_field(label, text, e))?;
    let launch = Launch::of(report)?;
    let world = match launch {
        Launch::Alone => Some(parsed.build().map_err(|e| locate_field(label, text, setup_field(e)))?),
        _ => {
            let checked = parsed.build_without_fluid().and_then(|_| parsed.visit_fluid(|_| {}));
            checked.map_err(|e| locate_field(label, text, setup_field(e)))?;
            None
        }
    };
    if launch.writes() {
        prepare_folder(out)?;
        let text = scene.file.to_toml();
        write_atomic(&out.join("scene.toml"), |w| w.write_all(text.as_bytes()))
            .with_context(|| format!("writing {}", out.join("scene.toml").display()))?;
    }
    match (launch, world) {
        (Launch::Alone, Some(world)) => drive(&scene.file, world, book, out, report),
        (split, _) => split::drive(&scene.file, split::Start::Scene(&parsed), book, out, report, split),
    }
}

fn build<V: Vector>(file: &SceneFile, label: &str, text: &str) -> anyhow::Result<World<V>> {
    let scene = file.scene::<V>().map_err(|e| locate_field(label, text, e))?;
    Ok(scene.build().map_err(|e| locate_field(label, text, setup_field(e)))?)
}

/// Continues the run in `dir` from its checkpoint.
pub fn resume(dir: &Path, report: &ReportArgs) -> anyhow::Result<()> {
    let scene_path = dir.join("scene.toml");
    let text = std::fs::read_to_string(&scene_path).with_context(|| {
        format!("reading {} (is {} the output folder of a run?)", scene_path.display(), dir.display())
    })?;
    let label = scene_path.display().to_string();
    let file = SceneFile::parse(&label, &text, &[])?;
    let bytes = std::fs::read(dir.join(CHECKPOINT)).with_context(|| {
        format!(
            "reading the checkpoint {}: the run wrote none (run it with --checkpoint-every T)",
            dir.join(CHECKPOINT).display()
        )
    })?;
    match file.dimension {
        2 => resume_with::<Vec2>(&file, &label, &text, &bytes, dir, report),
        _ => resume_with::<Vec3A>(&file, &label, &text, &bytes, dir, report),
    }
}

fn resume_with<V: Vector>(
    file: &SceneFile,
    label: &str,
    text: &str,
    bytes: &[u8],
    dir: &Path,
    report: &ReportArgs,
) -> anyhow::Result<()> {
    let path = dir.join(CHECKPOINT);
    let (state, extra) = checkpoint::decode::<V>(bytes).with_context(|| format!("reading {}", path.display()))?;
    let mut book: Book = serde_json::from_slice(&extra)
        .with_context(|| format!("reading the run's bookkeeping in {}", path.display()))?;
    let world = build::<V>(file, label, text)?;
    if state.time >= file.duration {
        bail!(
            "the run in {} has already finished (t = {:.4} s of {} s); start a new one with `eddy run`",
            dir.display(),
            state.time,
            file.duration
        );
    }
    book.resumed_from_step = state.step;
    if book.frame_index == 0 && state.step > 0 {
        // A checkpoint without the CLI's bookkeeping: the next frame and checkpoint are the
        // first multiples of their intervals after the checkpoint's time.
        let after = |every: f64| ((state.time + 1e-9 * every) / every).floor() as u64;
        book.frame_index = after(file.frame_interval()) + 1;
        book.checkpoint_index = file.output.checkpoint_every.map_or(0, after);
    }
    let restored = |mut world: World<V>, state: eddy::WorldState<V>| -> anyhow::Result<World<V>> {
        world.restore(state).with_context(|| format!("the checkpoint {} does not fit the scene", path.display()))?;
        Ok(world)
    };
    match Launch::of(report)? {
        Launch::Alone => drive(file, restored(world, state)?, book, dir, report),
        // Every rank restores the whole checkpoint and keeps its part: any number of ranks
        // continues any run.
        split => {
            drop(world);
            let make = || restored(build::<V>(file, label, text)?, state.clone());
            split::drive(file, split::Start::World(&make), book, dir, report, split)
        }
    }
}

/// Progress on the terminal: a bar on a terminal, plain lines otherwise, nothing when quiet.
enum Progress {
    /// The bar and when it was last updated (ten times a second at most).
    Bar(ProgressBar, Instant),
    Lines {
        next: f64,
        every: f64,
    },
    Quiet,
}

impl Progress {
    fn new(report: &ReportArgs, duration: f64, time: f64) -> Self {
        if report.quiet {
            Progress::Quiet
        } else if std::io::stderr().is_terminal() {
            let bar = ProgressBar::new(10_000);
            bar.set_style(
                ProgressStyle::with_template("{bar:30.cyan/blue} {msg} | ETA {eta}")
                    .expect("a valid template")
                    .progress_chars("█▉▊▋▌▍▎▏ "),
            );
            bar.set_position((time / duration * 10_000.0) as u64);
            bar.reset_eta();
            Progress::Bar(bar, Instant::now())
        } else {
            let every = duration / 10.0;
            Progress::Lines { next: ((time / every).floor() + 1.0) * every, every }
        }
    }

    fn update(&mut self, time: f64, duration: f64, line: impl FnOnce() -> String) {
        match self {
            Progress::Bar(bar, last) => {
                if last.elapsed() >= Duration::from_millis(100) || time >= duration {
                    *last = Instant::now();
                    bar.set_position((time / duration * 10_000.0).min(10_000.0) as u64);
                    bar.set_message(line());
                }
            }
            Progress::Lines { next, every } => {
                if time + 1e-12 >= *next {
                    eprintln!("  {}", line());
                    while *next <= time + 1e-12 {
                        *next += *every;
                    }
                }
            }
            Progress::Quiet => {}
        }
    }

    fn finish(&self) {
        if let Progress::Bar(bar, _) = self {
            bar.finish_and_clear();
        }
    }
}

fn drive<V: Vector>(
    file: &SceneFile,
    world: World<V>,
    book: Book,
    out: &Path,
    report: &ReportArgs,
) -> anyhow::Result<()> {
    // The whole loop in one pool: waking the threads for every parallel loop of a short step
    // would cost a good part of it.
    let pool = crate::thread_pool(report.threads)?;
    let threads = pool.current_num_threads();
    pool.install(|| drive_in_pool(file, world, book, out, report, threads))
}

/// The rigid bodies' particles of one frame, with their `body` field, as `{stem}.vtu` and
/// `{stem}.ply` (for the VTK and PLY formats among `formats`); the paths written (none without
/// bodies).
pub(super) fn write_bodies<V: Vector>(
    world: &World<V>,
    formats: &[Format],
    out: &Path,
    stem: &str,
) -> anyhow::Result<Vec<String>> {
    if world.first_body_solid().is_none() {
        return Ok(Vec::new());
    }
    let (frame, body) = world.body_particles();
    let mut written = Vec::new();
    for format in formats {
        let name = match format {
            Format::Vtk => format!("{stem}.vtu"),
            Format::Ply => format!("{stem}.ply"),
            // The bodies' surfaces where they are, beside the fluid's.
            Format::Mesh => format!("{stem}.obj"),
            _ => continue,
        };
        let path = out.join(&name);
        let result = match format {
            Format::Vtk => write_atomic(&path, |w| frame.write_vtu_with_field("body", &body, w)),
            Format::Ply => write_atomic(&path, |w| frame.write_ply_with_field("body", &body, w)),
            _ => write_atomic(&path, |w| eddy::bodies::surface::write_obj(&world.body_surfaces(), w)),
        };
        result.with_context(|| format!("writing {}", path.display()))?;
        written.push(name);
    }
    Ok(written)
}

/// The bodies' rows of this frame added to `bodies.csv` (written whole: the rows travel in the
/// book, across a resume); nothing without bodies.
fn write_body_rows<V: Vector>(world: &World<V>, book: &mut Book, out: &Path) -> anyhow::Result<()> {
    if world.first_body_solid().is_none() {
        return Ok(());
    }
    book.body_rows.push_str(&body_rows(world));
    let path = out.join("bodies.csv");
    let rows = &book.body_rows;
    write_atomic(&path, |w| w.write_all(BODIES_HEADER.as_bytes()).and_then(|()| w.write_all(rows.as_bytes())))
        .with_context(|| format!("writing {}", path.display()))?;
    book.outputs.insert("bodies.csv".into());
    Ok(())
}

/// `bodies.pvd`: the bodies' VTK frames (`frames/bodies_NNNNN.vtu`) beside the fluid's in
/// the book, frame for frame; nothing without bodies or VTK frames.
fn write_bodies_series<V: Vector>(world: &World<V>, book: &mut Book, out: &Path) -> anyhow::Result<()> {
    if world.first_body_solid().is_none() || book.vtk_frames.is_empty() {
        return Ok(());
    }
    let bodies: Vec<(f64, String)> = book
        .vtk_frames
        .iter()
        .map(|(t, name)| {
            let stem = name.trim_end_matches(".pvtu").trim_end_matches(".vtu");
            (*t, format!("{}.vtu", stem.replace("frames/frame_", "frames/bodies_")))
        })
        .collect();
    write_atomic(&out.join("bodies.pvd"), |w| write_pvd(w, &bodies))
        .with_context(|| format!("writing {}", out.join("bodies.pvd").display()))?;
    book.outputs.insert("bodies.pvd".into());
    Ok(())
}

/// The columns of `bodies.csv`: one row per body and frame; 2D rows have z = 0 and the
/// orientation a turn about z.
const BODIES_HEADER: &str = "time,body,x,y,z,qx,qy,qz,qw,vx,vy,vz,wx,wy,wz,fx,fy,fz,tx,ty,tz\n";

/// The bodies' rows of `bodies.csv` at the world's time: centre of mass (m), orientation
/// (quaternion), velocity (m/s), angular velocity (rad/s), the fluid's force (N; N/m in 2D)
/// and torque about the centre of mass (N·m; N·m/m in 2D).
fn body_rows<V: Vector>(world: &World<V>) -> String {
    let mut rows = String::new();
    for (k, b) in world.bodies().iter().enumerate() {
        let torque = b.load.torque_about(b.center.map(f64::from));
        let mut fields: Vec<String> = vec![format!("{}", world.time), k.to_string()];
        fields.extend(
            b.center.iter().chain(&b.orientation).chain(&b.velocity).chain(&b.angular_velocity).map(|x| x.to_string()),
        );
        fields.extend(b.load.force.iter().chain(&torque).map(|x| x.to_string()));
        rows.push_str(&fields.join(","));
        rows.push('\n');
    }
    rows
}

fn drive_in_pool<V: Vector>(
    file: &SceneFile,
    mut world: World<V>,
    mut book: Book,
    out: &Path,
    report: &ReportArgs,
    threads: usize,
) -> anyhow::Result<()> {
    let session = Instant::now();
    let duration = file.duration;
    let every = file.frame_interval();
    let geometry = geometry_of(&world, file);
    let style = style_of(&world, file);
    let mut output_time = Duration::ZERO;
    let mut step_time = Duration::ZERO;
    if !report.quiet && !report.json {
        announce(&world, &book, out, duration, threads);
    }
    let write = |world: &World<V>, book: &mut Book, output_time: &mut Duration| -> anyhow::Result<()> {
        let t0 = Instant::now();
        write_body_rows(world, book, out)?;
        let stem = format!("frames/frame_{:05}", book.frame_index);
        let frame = ParticleFrame::from_fluid(&world.fluid, world.time);
        // The bodies' particles move: their frames draw them where they are.
        let moved = world.first_body_solid().map(|_| geometry_of(world, file));
        let written =
            write_frame(&frame, &file.output.formats, out, &stem, moved.as_ref().unwrap_or(&geometry), &style)?;
        let body_stem = format!("frames/bodies_{:05}", book.frame_index);
        book.outputs.extend(write_bodies(world, &file.output.formats, out, &body_stem)?);
        if file.output.formats.contains(&Format::Vtk) {
            book.vtk_frames.push((world.time, format!("{stem}.vtu")));
            let frames = &book.vtk_frames;
            write_atomic(&out.join("particles.pvd"), |w| write_pvd(w, frames))
                .with_context(|| format!("writing {}", out.join("particles.pvd").display()))?;
            book.outputs.insert("particles.pvd".into());
        }
        write_bodies_series(world, book, out)?;
        book.outputs.extend(written);
        book.frame_index += 1;
        *output_time += t0.elapsed();
        Ok(())
    };
    // The checkpoint's bookkeeping: the book with this session's phases and times added.
    let save =
        |world: &World<V>, book: &Book, phases: Phases, extra_wall: f64, extra_step: f64| -> anyhow::Result<()> {
            let mut saved = book.clone();
            saved.phases = phases;
            saved.wall_time += extra_wall;
            saved.step_time += extra_step;
            saved.outputs.insert(CHECKPOINT.into());
            let extra = serde_json::to_vec(&saved).expect("the bookkeeping serialises");
            let bytes = checkpoint::encode(&world.state(), &extra);
            let path = out.join(CHECKPOINT);
            write_atomic(&path, |w| w.write_all(&bytes)).with_context(|| format!("writing {}", path.display()))
        };
    if world.step == 0 && book.frame_index == 0 {
        write(&world, &mut book, &mut output_time)?;
    }
    let checkpoint_every = file.output.checkpoint_every;
    let mut progress = Progress::new(report, duration, world.time);
    let start_step = world.step;
    let start_phases = world.timings;
    let mut status = Ok(());
    while world.time < duration {
        let t0 = Instant::now();
        // The particles this step moves (its emitters and sinks change the count after it).
        let stepped = world.fluid.len();
        let result = world.step();
        step_time += t0.elapsed();
        let r = match result {
            Ok(r) => r,
            Err(e) => {
                status = Err(e);
                break;
            }
        };
        book.add(&r, stepped);
        if world.time + 1e-9 * every >= book.frame_index as f64 * every {
            write(&world, &mut book, &mut output_time)?;
        }
        if let Some(c) = checkpoint_every {
            if world.time + 1e-9 * c >= (book.checkpoint_index + 1) as f64 * c && world.time < duration {
                let t0 = Instant::now();
                book.checkpoint_index += 1;
                book.outputs.insert(CHECKPOINT.into());
                let phases = phases_of(&book, &world, start_phases, output_time);
                save(&world, &book, phases, session.elapsed().as_secs_f64(), step_time.as_secs_f64())?;
                output_time += t0.elapsed();
            }
        }
        let n = world.fluid.len() as f64;
        let steps = (world.step - start_step) as f64;
        let seconds = step_time.as_secs_f64().max(1e-9);
        progress.update(world.time, duration, || {
            format!(
                "t = {:.3}/{duration} s | step {} | {:.0} steps/s | {:.2e} particle-steps/s | max density error {:.2} %",
                world.time,
                world.step,
                steps / seconds,
                n * steps / seconds,
                crate::summary::step_density_error(&r) * 100.0
            )
        });
    }
    progress.finish();
    if status.is_ok() {
        let t0 = Instant::now();
        let frame = ParticleFrame::from_fluid(&world.fluid, world.time);
        let moved = world.first_body_solid().map(|_| geometry_of(&world, file));
        let final_written =
            write_frame(&frame, &file.output.formats, out, "final", moved.as_ref().unwrap_or(&geometry), &style)?;
        book.outputs.extend(final_written);
        book.outputs.extend(write_bodies(&world, &file.output.formats, out, "final_bodies")?);
        if file.output.video.unwrap_or(true) && file.output.formats.contains(&Format::Png) {
            let (written, note) = make_video(out, file.output.fps.unwrap_or(20.0))?;
            book.outputs.extend(written);
            if let (Some(note), false) = (note, report.quiet || report.json) {
                eprintln!("  {note}");
            }
        }
        output_time += t0.elapsed();
        book.outputs.insert(CHECKPOINT.into());
    }
    let wall = book.wall_time + session.elapsed().as_secs_f64();
    let phases = phases_of(&book, &world, start_phases, output_time);
    let stepping = book.step_time + step_time.as_secs_f64();
    if status.is_ok() {
        save(&world, &book, phases, session.elapsed().as_secs_f64(), step_time.as_secs_f64())?;
    }
    let summary = summary_of(&world, &book, out, threads, (wall, stepping, phases), &status);
    let json = serde_json::to_string_pretty(&summary).expect("the summary serialises");
    write_atomic(&out.join("summary.json"), |w| writeln!(w, "{json}"))
        .with_context(|| format!("writing {}", out.join("summary.json").display()))?;
    if report.json {
        println!("{}", serde_json::to_string(&summary).expect("the summary serialises"));
    } else if !report.quiet {
        print!("{}", summary.table(report.profile));
    }
    status.map_err(|e| {
        anyhow::Error::new(e).context(format!(
            "the simulation stopped; the frames written so far are in {} (ParaView: particles.pvd)",
            out.display()
        ))
    })
}

/// The phases over all sessions: earlier ones from the book, this one from the world's timers.
fn phases_of<V: Vector>(book: &Book, world: &World<V>, start: eddy::world::PhaseTimes, output: Duration) -> Phases {
    let t = world.timings;
    Phases {
        neighbor_search: book.phases.neighbor_search + (t.neighbor_search - start.neighbor_search).as_secs_f64(),
        density: book.phases.density + (t.density - start.density).as_secs_f64(),
        forces: book.phases.forces + (t.forces - start.forces).as_secs_f64(),
        integration: book.phases.integration + (t.integration - start.integration).as_secs_f64(),
        output: book.phases.output + output.as_secs_f64(),
        pressure_solve: book.phases.pressure_solve + (t.pressure_solve - start.pressure_solve).as_secs_f64(),
    }
}

/// The run's first lines: what runs, where its output goes, and a warning for a fixed step
/// above the CFL limit.
fn announce<V: Vector>(world: &World<V>, book: &Book, out: &Path, duration: f64, threads: usize) {
    let resumed = if book.resumed_from_step > 0 {
        format!(", resuming at step {} (t = {:.4} s)", book.resumed_from_step, world.time)
    } else {
        String::new()
    };
    eprintln!(
        "eddy: {}: {} fluid and {} boundary particles, spacing {:.4} m, {duration} s simulated, {threads} threads{resumed}",
        book.preset.clone().or(book.scene.clone()).unwrap_or_default(),
        world.fluid.len(),
        world.boundary.len(),
        world.params.spacing,
    );
    eprintln!("  output in {}", out.display());
    if let eddy::params::TimeStep::Fixed(dt) = world.params.time_step {
        let limit = world.params.step_limits(0.4, 0.0, 0.0).cfl;
        if dt > limit {
            eprintln!(
                "  warning: the fixed time step {dt:.3e} s is above the CFL limit 0.4·h/c0 = {limit:.3e} s; \
                 expect a blow-up (`eddy params` lists the limits)"
            );
        }
    }
}

/// The run's summary: `totals` are (wall time, stepping time, phases), `status` how it ended.
fn summary_of<V: Vector>(
    world: &World<V>,
    book: &Book,
    out: &Path,
    threads: usize,
    totals: (f64, f64, Phases),
    status: &Result<(), eddy::SimError>,
) -> Summary {
    let (wall, stepping, phases) = totals;
    let steps = world.step;
    let n = world.fluid.len();
    let mut outputs: Vec<String> = book.outputs.iter().map(|p| out.join(p).display().to_string()).collect();
    outputs.push(out.join("summary.json").display().to_string());
    let pressure_solver = book.pressure_solver.map(|p| {
        let o = world.solver.dfsph().map(|d| d.options).unwrap_or_default();
        let tolerances = Tolerances {
            density: o.max_density_error as f64,
            peak_density: o.max_peak_density_error as f64,
            max_iterations: o.max_iterations,
        };
        PressureSolver { tolerances, ..p.means(steps) }
    });
    // DFSPH's density error is the compression its solve left; its kernel sums apart.
    let (max_density_error, mean_density_error) = match pressure_solver {
        Some(p) => (p.peak_density_error, p.density_error),
        None => (book.max_density_error, book.density_error_sum / steps.max(1) as f64),
    };
    Summary {
        preset: book.preset.clone(),
        scene: book.scene.clone(),
        dimension: V::DIM,
        solver: world.params.solver.name().into(),
        pressure_solver,
        particles: n,
        boundary_particles: world.boundary.len(),
        steps,
        simulated_time: world.time,
        wall_time: wall,
        step_time: stepping,
        // A book from before the sum was kept: the particles now, for every step.
        particle_steps_per_second: if book.particle_steps > 0.0 {
            book.particle_steps
        } else {
            (n as u64 * steps) as f64
        } / wall.max(1e-9),
        pair_interactions_per_second: book.pair_sum / stepping.max(1e-9),
        boundary_pair_fraction: book.boundary_pair_sum / book.pair_sum.max(1.0),
        max_density_error,
        mean_density_error,
        kernel_sum_max_density_error: pressure_solver.map(|_| book.max_density_error),
        p99_density_error: pressure_solver.is_none().then_some(book.p99_density_error),
        neighbor_rebuilds: world.rebuilds,
        phases,
        threads,
        resumed_from_step: book.resumed_from_step,
        outputs,
        status: match status {
            Ok(()) => "ok".into(),
            Err(e) => e.to_string(),
        },
        ranks: None,
        flow: world.flow().map(|f| crate::summary::FlowSummary { created: f.created, removed: f.removed }),
    }
}
