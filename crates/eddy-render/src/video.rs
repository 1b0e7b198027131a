//! Video from PNG frames: an animated GIF, built in (the `gif` crate's NeuQuant palettes,
//! computed in parallel), and an MP4 (H.264) through `ffmpeg` when it is on the PATH.

use std::path::{Path, PathBuf};
use std::process::Command;

use rayon::prelude::*;

use crate::Image;

/// A video that could not be made.
#[derive(Debug, thiserror::Error)]
pub enum VideoError {
    /// No frames.
    #[error("no frames to make a video of")]
    NoFrames,
    /// A frame could not be read.
    #[error("reading the frame {path}: {source}")]
    Frame {
        /// The frame.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The frames differ in size.
    #[error("the frame {path} is {found:?} pixels, the first one {expected:?}")]
    Size {
        /// The frame.
        path: PathBuf,
        /// Its size.
        found: (u32, u32),
        /// The first frame's size.
        expected: (u32, u32),
    },
    /// Writing failed.
    #[error("writing {path}: {message}")]
    Write {
        /// The video.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// ffmpeg failed.
    #[error("ffmpeg failed ({status}): {stderr}")]
    Ffmpeg {
        /// Exit status.
        status: String,
        /// The end of its error output.
        stderr: String,
    },
}

/// Reads the PNG frames (in the given order).
pub fn read_frames(paths: &[PathBuf]) -> Result<Vec<Image>, VideoError> {
    paths
        .par_iter()
        .map(|path| {
            let bytes = std::fs::read(path).map_err(|source| VideoError::Frame { path: path.clone(), source })?;
            Image::read_png(&bytes).map_err(|source| VideoError::Frame { path: path.clone(), source })
        })
        .collect()
}

/// Writes `frames` as a looping GIF at `fps` frames per second (GIF delays are in hundredths
/// of a second, so the rate is rounded to one of 100/k).
pub fn write_gif(out: &mut dyn std::io::Write, frames: &[Image], fps: f32) -> Result<(), String> {
    let first = frames.first().ok_or("no frames")?;
    let (w, h) = (first.width, first.height);
    if w > u16::MAX as u32 || h > u16::MAX as u32 {
        return Err(format!("{w} × {h} pixels is too large for a GIF"));
    }
    let delay = (100.0 / fps.max(0.01)).round().clamp(1.0, 65535.0) as u16;
    let encoded: Vec<gif::Frame<'static>> = frames
        .par_iter()
        .map(|image| {
            let mut frame = gif::Frame::from_rgb_speed(w as u16, h as u16, &image.pixels, 10);
            frame.delay = delay;
            frame
        })
        .collect();
    let mut encoder = gif::Encoder::new(out, w as u16, h as u16, &[]).map_err(|e| e.to_string())?;
    encoder.set_repeat(gif::Repeat::Infinite).map_err(|e| e.to_string())?;
    for frame in &encoded {
        encoder.write_frame(frame).map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// Checks that every frame has the first frame's size.
pub fn check_sizes(paths: &[PathBuf], frames: &[Image]) -> Result<(), VideoError> {
    let Some(first) = frames.first() else { return Err(VideoError::NoFrames) };
    for (path, image) in paths.iter().zip(frames) {
        if (image.width, image.height) != (first.width, first.height) {
            return Err(VideoError::Size {
                path: path.clone(),
                found: (image.width, image.height),
                expected: (first.width, first.height),
            });
        }
    }
    Ok(())
}

/// Whether `ffmpeg` can be run.
pub fn ffmpeg_available() -> bool {
    Command::new("ffmpeg").arg("-version").output().map(|o| o.status.success()).unwrap_or(false)
}

/// Encodes the PNG frames `pattern` (an ffmpeg pattern such as `frames/frame_%05d.png`) into
/// an H.264 MP4 at `fps`, written to a temporary name beside `out` and renamed.
pub fn write_mp4(pattern: &Path, out: &Path, fps: f32) -> Result<(), VideoError> {
    let temporary = out.with_extension("tmp.mp4");
    let output = Command::new("ffmpeg")
        .args(["-y", "-loglevel", "error", "-framerate"])
        .arg(format!("{fps}"))
        .arg("-i")
        .arg(pattern)
        .args([
            "-c:v",
            "libx264",
            "-pix_fmt",
            "yuv420p",
            "-vf",
            "scale=trunc(iw/2)*2:trunc(ih/2)*2",
            "-movflags",
            "+faststart",
        ])
        .arg(&temporary)
        .output()
        .map_err(|e| VideoError::Ffmpeg { status: "not started".into(), stderr: e.to_string() })?;
    if !output.status.success() {
        let _ = std::fs::remove_file(&temporary);
        let stderr = String::from_utf8_lossy(&output.stderr);
        let tail: String = stderr.chars().rev().take(600).collect::<Vec<_>>().into_iter().rev().collect();
        return Err(VideoError::Ffmpeg { status: output.status.to_string(), stderr: tail });
    }
    std::fs::rename(&temporary, out).map_err(|e| VideoError::Write { path: out.to_path_buf(), message: e.to_string() })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frames(n: usize) -> Vec<Image> {
        (0..n)
            .map(|k| {
                let mut image = Image::new(40, 30, [255, 255, 255]);
                image.fill_rect(k as i64 * 4, 10, k as i64 * 4 + 8, 20, [20, 80, 200]);
                image
            })
            .collect()
    }

    #[test]
    fn the_gif_decodes_to_every_frame() {
        let mut bytes = Vec::new();
        write_gif(&mut bytes, &frames(6), 20.0).unwrap();
        let mut options = gif::DecodeOptions::new();
        options.set_color_output(gif::ColorOutput::RGBA);
        let mut decoder = options.read_info(std::io::Cursor::new(bytes)).unwrap();
        assert_eq!((decoder.width(), decoder.height()), (40, 30));
        let mut count = 0;
        while let Some(frame) = decoder.read_next_frame().unwrap() {
            assert_eq!(frame.delay, 5);
            count += 1;
        }
        assert_eq!(count, 6);
    }

    #[test]
    fn mp4_through_ffmpeg_when_present() {
        if !ffmpeg_available() {
            println!("ffmpeg is not on the PATH: the MP4 test is skipped");
            return;
        }
        let dir = std::env::temp_dir().join(format!("eddy-mp4-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for (k, image) in frames(10).iter().enumerate() {
            let mut bytes = Vec::new();
            image.write_png(&mut bytes).unwrap();
            std::fs::write(dir.join(format!("frame_{k:05}.png")), bytes).unwrap();
        }
        let out = dir.join("video.mp4");
        write_mp4(&dir.join("frame_%05d.png"), &out, 10.0).unwrap();
        let bytes = std::fs::read(&out).unwrap();
        assert!(bytes.len() > 100 && &bytes[4..8] == b"ftyp", "an MP4 starts with an ftyp box");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
