//! `eddy render DIR` and `eddy mesh DIR`: pictures, video and surfaces from a saved run (its
//! `scene.toml` and `frames/frame_NNNNN.vtu`), frames in parallel.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context};
use eddy::glam::{Vec2, Vec3A};
use eddy::io::particles::{pvtu_pieces, ParticleFrame};
use eddy::io::write_atomic;
use eddy::scene::file::{locate_field, setup_field, ColorName, SceneFile};
use eddy::surface::SurfaceOptions;
use eddy::Vector;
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

fn geometry_and_style<V: Vector>(file: &SceneFile, label: &str, text: &str) -> anyhow::Result<(Geometry, FrameStyle)> {
    let scene = file.scene::<V>().map_err(|e| locate_field(label, text, e))?;
    let world = scene.build().map_err(|e| locate_field(label, text, setup_field(e)))?;
    Ok((geometry_of(&world, file), style_of(&world, file)))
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
    let (geometry, style) = match file.dimension {
        2 => geometry_and_style::<Vec2>(&file, &label, &text)?,
        _ => geometry_and_style::<Vec3A>(&file, &label, &text)?,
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
        let image = eddy_render::render(&frame, &geometry, &style);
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
    let (geometry, style) = match file.dimension {
        2 => geometry_and_style::<Vec2>(&file, &label, &text)?,
        _ => geometry_and_style::<Vec3A>(&file, &label, &text)?,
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
