//! Frame files and video, shared by `eddy run` (as it goes) and `eddy render` / `eddy mesh`
//! (from a saved run): particle formats, PNG frames, surfaces, and the GIF/MP4 at the end.

use std::path::{Path, PathBuf};

use anyhow::Context;
use eddy::io::particles::ParticleFrame;
use eddy::io::write_atomic;
use eddy::scene::file::Format;
pub use eddy_render::{geometry_of, style_for, style_of};
use eddy_render::{FrameStyle, Geometry};

/// Writes the files of one frame in `formats` and returns their paths (relative to `out`).
pub fn write_frame(
    frame: &ParticleFrame,
    formats: &[Format],
    out: &Path,
    stem: &str,
    geometry: &Geometry,
    style: &FrameStyle,
) -> anyhow::Result<Vec<String>> {
    let write = |name: String, f: &dyn Fn(&mut dyn std::io::Write) -> std::io::Result<()>| -> anyhow::Result<String> {
        let path = out.join(&name);
        write_atomic(&path, f).with_context(|| format!("writing {}", path.display()))?;
        Ok(name)
    };
    let mut written = Vec::new();
    for format in formats {
        match format {
            Format::Vtk => written.push(write(format!("{stem}.vtu"), &|w| frame.write_vtu(w))?),
            Format::Ply => written.push(write(format!("{stem}.ply"), &|w| frame.write_ply(w))?),
            Format::Csv => written.push(write(format!("{stem}.csv"), &|w| frame.write_csv(w))?),
            Format::Png => {
                let image = eddy_render::render(frame, geometry, style);
                written.push(write(format!("{stem}.png"), &|w| image.write_png(w))?)
            }
            Format::Mesh => written.extend(write_surface(frame, out, stem, geometry, style)?.0),
        }
    }
    Ok(written)
}

/// Reconstructs the surface of one frame with `style.surface_options` and writes it beside the
/// frame: `{stem}_surface.svg` in 2D, `{stem}_surface.obj` and `.ply` in 3D. Returns the paths
/// (relative to `out`) and the number of polygons (2D) or triangles (3D).
pub fn write_surface(
    frame: &ParticleFrame,
    out: &Path,
    stem: &str,
    geometry: &Geometry,
    style: &FrameStyle,
) -> anyhow::Result<(Vec<String>, usize)> {
    let write = |name: String, f: &dyn Fn(&mut dyn std::io::Write) -> std::io::Result<()>| -> anyhow::Result<String> {
        let path = out.join(&name);
        write_atomic(&path, f).with_context(|| format!("writing {}", path.display()))?;
        Ok(name)
    };
    if frame.dimension == 2 {
        let contour = eddy_render::frame2d::surface_of(frame, geometry, style.surface_options);
        let (lo, hi) = ([geometry.lo[0], geometry.lo[1]], [geometry.hi[0], geometry.hi[1]]);
        let svg = write(format!("{stem}_surface.svg"), &|w| contour.write_svg(w, lo, hi, style.width))?;
        Ok((vec![svg], contour.polygons.len()))
    } else {
        let mesh = eddy_render::frame3d::surface_of(frame, geometry, style.surface_options);
        let obj = write(format!("{stem}_surface.obj"), &|w| mesh.write_obj(w))?;
        let ply = write(format!("{stem}_surface.ply"), &|w| mesh.write_ply(w))?;
        Ok((vec![obj, ply], mesh.triangles.len()))
    }
}

/// The files `frames/frame_NNNNN.<extension>` in `out`, in order.
pub fn frame_files(out: &Path, extension: &str) -> anyhow::Result<Vec<PathBuf>> {
    let folder = out.join("frames");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&folder)
        .with_context(|| format!("reading {}", folder.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let name = p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            name.starts_with("frame_")
                && name.ends_with(&format!(".{extension}"))
                && name.len() == 11 + extension.len() + 1
        })
        .collect();
    files.sort();
    Ok(files)
}

/// Makes `video.gif` (and `video.mp4` when ffmpeg is on the PATH) of the PNG frames in `out`;
/// returns the paths written (relative to `out`) and a note when the MP4 was skipped.
pub fn make_video(out: &Path, fps: f32) -> anyhow::Result<(Vec<String>, Option<String>)> {
    let paths = frame_files(out, "png")?;
    if paths.is_empty() {
        return Ok((Vec::new(), Some("no PNG frames, no video".into())));
    }
    let images = eddy_render::video::read_frames(&paths)?;
    eddy_render::video::check_sizes(&paths, &images)?;
    let gif = out.join("video.gif");
    write_atomic(&gif, |w| eddy_render::video::write_gif(w, &images, fps).map_err(std::io::Error::other))
        .with_context(|| format!("writing {}", gif.display()))?;
    let mut written = vec!["video.gif".to_string()];
    let note = if eddy_render::video::ffmpeg_available() {
        eddy_render::video::write_mp4(&out.join("frames/frame_%05d.png"), &out.join("video.mp4"), fps)?;
        written.push("video.mp4".into());
        None
    } else {
        Some("ffmpeg is not on the PATH: video.gif only (install ffmpeg for video.mp4)".into())
    };
    Ok((written, note))
}
