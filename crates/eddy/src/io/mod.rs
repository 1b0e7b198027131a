//! Files: particle frames for ParaView (VTK XML `.vtu` with a `.pvd` series), Blender, Houdini
//! and splashsurf (binary PLY) and spreadsheets (CSV), and checkpoints. Every file is written to a
//! temporary name in its folder and renamed into place, so a run killed at any moment leaves
//! each earlier file whole.

pub mod checkpoint;
pub mod particles;

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Writes `path` atomically: `write` fills a temporary file beside it, which is then renamed
/// to `path` (a rename within a folder replaces the file in one step).
pub fn write_atomic(path: &Path, write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>) -> std::io::Result<()> {
    let name =
        path.file_name().ok_or_else(|| std::io::Error::other(format!("{} is not a file name", path.display())))?;
    let mut temporary = PathBuf::from(path);
    temporary.set_file_name(format!(".{}.tmp{}", name.to_string_lossy(), std::process::id()));
    let result = (|| {
        let mut out = BufWriter::with_capacity(1 << 20, File::create(&temporary)?);
        write(&mut out)?;
        out.into_inner().map_err(|e| e.into_error())?.sync_data()?;
        std::fs::rename(&temporary, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&temporary);
    }
    result
}
