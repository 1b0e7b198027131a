//! `eddy render DIR` and `eddy mesh DIR`: pictures, video and surfaces from a saved run (its
//! `scene.toml` and `frames/frame_NNNNN.vtu`), frames in parallel; a run's rigid bodies drawn,
//! and their surfaces written, where its `bodies.csv` puts them at each frame's time.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context};
use eddy::bodies::BodyState;
use eddy::glam::{Vec2, Vec3A};
use eddy::io::particles::{pvtu_pieces, ParticleFrame};
use eddy::io::write_atomic;
use eddy::scene::file::{locate_field, setup_field, ColorName, SceneFile};
use eddy::surface::SurfaceOptions;
use eddy::{Vector, World};
use eddy_render::{FrameStyle, Geometry};
use rayon::prelude::*;

use crate::frames::{frame_files, geometry_of, make_video, style_of, write_surface};

/// The saved run in `dir`: its scene (with changes applied by `edit`) and frames.
fn load(dir: &Path, edit: impl FnOnce(&mut SceneFile)) -> anyhow::Result<(SceneFile, String, String)> {
    let path = dir.join("scene.toml");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("reading {} (is {} the output folder of a run?)", path.display(), dir.display()))?;
    let label = path.display().to_string();
    let mut file = SceneFile::parse(&label, &text, &[])?;
    edit(&mut file);
    file.check().map_err(|e| locate_field(&label, &text, e))?;
    Ok((file, label, text))
}

/// The run's drawing (its walls and obstacles), its frames' style, and where its rigid bodies
/// were at each saved frame (none without bodies).
fn geometry_and_style<V: Vector>(
    dir: &Path,
    file: &SceneFile,
    label: &str,
    text: &str,
) -> anyhow::Result<(Geometry, FrameStyle, BodyFrames)> {
    let scene = file.scene::<V>().map_err(|e| locate_field(label, text, e))?;
    let world = scene.build().map_err(|e| locate_field(label, text, setup_field(e)))?;
    Ok((geometry_of(&world, file), style_of(&world, file), body_frames(&world, dir)?))
}

/// Where a saved run's rigid bodies were at each row group of its `bodies.csv`: the time,
/// their particles and their surfaces.
#[derive(Default)]
struct BodyFrames {
    frames: Vec<BodyFrame>,
}

/// The bodies at one time: the time, their particles, their surfaces.
type BodyFrame = (f64, Vec<[f32; 3]>, Vec<eddy::solid::SolidMesh>);

impl BodyFrames {
    /// The bodies at `time` (a frame's), if `bodies.csv` has a row group then.
    fn at(&self, time: f64) -> Option<&BodyFrame> {
        self.frames.iter().find(|(t, _, _)| (t - time).abs() <= 1e-9 * time.abs().max(1.0))
    }
}

/// The bodies of `world` (the run's scene at its start) where `dir/bodies.csv` puts them at
/// each of its times (centre of mass and orientation of each body); none without bodies. A
/// malformed file is an error with its line.
fn body_frames<V: Vector>(world: &World<V>, dir: &Path) -> anyhow::Result<BodyFrames> {
    let count = world.bodies().len();
    let path = dir.join("bodies.csv");
    if count == 0 || !path.is_file() {
        return Ok(BodyFrames::default());
    }
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let mut groups: Vec<(f64, Vec<BodyState>)> = Vec::new();
    for (n, line) in text.lines().enumerate().skip(1).filter(|(_, l)| !l.trim().is_empty()) {
        let bad = || {
            anyhow::anyhow!(
                "{}:{}: not a row of bodies.csv (time, body, x, y, z, qx, qy, qz, qw, …)",
                path.display(),
                n + 1
            )
        };
        let fields: Vec<f64> =
            line.split(',').map(|f| f.trim().parse::<f64>()).collect::<Result<_, _>>().map_err(|_| bad())?;
        if fields.len() < 15 {
            return Err(bad());
        }
        let v3 = |at: usize| [fields[at] as f32, fields[at + 1] as f32, fields[at + 2] as f32];
        let state = BodyState {
            center: v3(2),
            orientation: [fields[5] as f32, fields[6] as f32, fields[7] as f32, fields[8] as f32],
            velocity: v3(9),
            angular_velocity: v3(12),
            mass: 0.0,
            load: Default::default(),
        };
        match groups.last_mut() {
            Some((t, states)) if *t == fields[0] => states.push(state),
            _ => groups.push((fields[0], vec![state])),
        }
    }
    let frames = groups
        .into_iter()
        .filter(|(_, states)| states.len() == count)
        .map(|(t, states)| {
            let (points, surfaces) = world.bodies_at(&states);
            (t, points.into_iter().map(|p| p.to_xyz()).collect(), surfaces)
        })
        .collect();
    Ok(BodyFrames { frames })
}

/// A saved frame: a `.vtu`, or a split run's `.pvtu` with its pieces assembled by id.
fn read_frame(path: &Path) -> anyhow::Result<ParticleFrame> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    if path.extension().is_some_and(|e| e == "pvtu") {
        let text = String::from_utf8_lossy(&bytes);
        let folder = path.parent().unwrap_or(Path::new("."));
        let pieces = pvtu_pieces(&text)
            .iter()
            .map(|name| {
                let piece = folder.join(name);
                let bytes = std::fs::read(&piece).with_context(|| format!("reading {}", piece.display()))?;
                match ParticleFrame::read_vtu_piece(&bytes) {
                    Ok((frame, Some(ids))) => Ok((frame, ids)),
                    Ok((_, None)) => bail!("reading {}: a piece without the particles' ids", piece.display()),
                    Err(e) => bail!("reading {}: {e}", piece.display()),
                }
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        return ParticleFrame::assemble(&pieces).map_err(|e| anyhow::anyhow!("reading {}: {e}", path.display()));
    }
    ParticleFrame::read_vtu(&bytes).map_err(|e| anyhow::anyhow!("reading {}: {e}", path.display()))
}

/// The saved VTK frames of a run, in order: `frames/frame_NNNNN.vtu`, and a split run's
/// `frame_NNNNN.pvtu`.
fn vtk_frames(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut frames = frame_files(dir, "vtu")?;
    frames.extend(frame_files(dir, "pvtu")?);
    frames.sort_by_key(|p| p.file_stem().map(|s| s.to_os_string()));
    Ok(frames)
}

/// Options of `eddy render`.
pub struct RenderOptions {
    /// Colour by this quantity.
    pub color_by: Option<ColorName>,
    /// Draw the surface (`Some(true)`), the particles (`Some(false)`), or the scene's choice.
    pub surface: Option<bool>,
    /// Image width.
    pub width: Option<u32>,
    /// Video frame rate.
    pub fps: Option<f32>,
    /// Skip the video.
    pub no_video: bool,
    /// Print nothing but errors.
    pub quiet: bool,
}

/// Re-renders the PNG frames of the run in `dir` and its video.
pub fn render(dir: &Path, options: &RenderOptions) -> anyhow::Result<()> {
    let start = Instant::now();
    let (file, label, text) = load(dir, |f| {
        if options.color_by.is_some() {
            f.output.color_by = options.color_by;
        }
        if options.surface.is_some() {
            f.output.surface = options.surface;
        }
        if options.width.is_some() {
            f.output.image_width = options.width;
        }
        if options.fps.is_some() {
            f.output.fps = options.fps;
        }
    })?;
    let (geometry, style, bodies) = match file.dimension {
        2 => geometry_and_style::<Vec2>(dir, &file, &label, &text)?,
        _ => geometry_and_style::<Vec3A>(dir, &file, &label, &text)?,
    };
    let frames = vtk_frames(dir)?;
    if frames.is_empty() {
        bail!(
            "{} has no frames/frame_NNNNN.vtu (or .pvtu) to render (the run must write the \"vtk\" format)",
            dir.display()
        );
    }
    frames.par_iter().try_for_each(|path| -> anyhow::Result<()> {
        let frame = read_frame(path)?;
        // The bodies where they were at the frame's time (bodies.csv).
        let moved = bodies.at(frame.time).map(|(_, points, _)| Geometry { bodies: points.clone(), ..geometry.clone() });
        let image = eddy_render::render(&frame, moved.as_ref().unwrap_or(&geometry), &style);
        let png = path.with_extension("png");
        write_atomic(&png, |w| image.write_png(w)).with_context(|| format!("writing {}", png.display()))
    })?;
    let mut message = format!("rendered {} frames into {}", frames.len(), dir.join("frames").display());
    if !options.no_video {
        let (written, note) = make_video(dir, file.output.fps.unwrap_or(20.0))?;
        message += &format!("; {}", written.join(", "));
        if let Some(note) = note {
            message += &format!(" ({note})");
        }
    }
    if !options.quiet {
        println!("{message} in {:.1} s", start.elapsed().as_secs_f64());
    }
    Ok(())
}

/// Reconstructs the surface of every saved frame of the run in `dir`: SVG contours in 2D, OBJ
/// and PLY meshes in 3D, beside the frames.
pub fn mesh(dir: &Path, grid_ratio: Option<f32>, iso: Option<f32>, quiet: bool) -> anyhow::Result<()> {
    let start = Instant::now();
    let (file, label, text) = load(dir, |_| {})?;
    let options = SurfaceOptions {
        grid_ratio: grid_ratio.or(file.output.surface_grid_ratio).unwrap_or(0.5),
        iso: iso.or(file.output.surface_iso).unwrap_or(0.5),
    };
    if !(0.1..=4.0).contains(&options.grid_ratio) {
        bail!("--grid-ratio {} is not allowed: 0.1 to 4 particle spacings (½ is the default)", options.grid_ratio);
    }
    if !(options.iso > 0.0 && options.iso < 1.0) {
        bail!("--iso {} is not allowed: a level of the colour field between 0 and 1 (½ is the surface)", options.iso);
    }
    let (geometry, style, bodies) = match file.dimension {
        2 => geometry_and_style::<Vec2>(dir, &file, &label, &text)?,
        _ => geometry_and_style::<Vec3A>(dir, &file, &label, &text)?,
    };
    let frames = vtk_frames(dir)?;
    if frames.is_empty() {
        bail!("{} has no frames/frame_NNNNN.vtu (or .pvtu) to reconstruct", dir.display());
    }
    let triangles: usize = frames
        .par_iter()
        .map(|path| -> anyhow::Result<usize> {
            let frame = read_frame(path)?;
            let name = path.file_stem().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            let style = FrameStyle { surface_options: options, ..style };
            // The bodies' surfaces where they were (bodies.csv), beside the fluid's.
            if let Some((_, _, surfaces)) = bodies.at(frame.time) {
                let obj = dir.join(format!("frames/{}.obj", name.replace("frame_", "bodies_")));
                write_atomic(&obj, |w| eddy::bodies::surface::write_obj(surfaces, w))
                    .with_context(|| format!("writing {}", obj.display()))?;
            }
            Ok(write_surface(&frame, dir, &format!("frames/{name}"), &geometry, &style)?.1)
        })
        .sum::<anyhow::Result<usize>>()?;
    if !quiet {
        let what = if file.dimension == 2 { "polygons (SVG)" } else { "triangles (OBJ and PLY)" };
        println!(
            "reconstructed {} surfaces, {triangles} {what} in all, into {} in {:.1} s",
            frames.len(),
            dir.join("frames").display(),
            start.elapsed().as_secs_f64()
        );
    }
    Ok(())
}
