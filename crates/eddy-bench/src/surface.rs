//! Times the surface reconstruction of one particle frame (a PLY written by `eddy run` with
//! the "ply" format): the colour field on a grid of half the particle spacing, then marching
//! cubes at iso ½ — the settings of `eddy mesh`.

use std::path::Path;
use std::time::Instant;

use anyhow::Context;
use eddy::io::particles::ParticleFrame;
use eddy::kernel::KernelChoice;
use eddy::params::lattice_kernel_sum;
use eddy::surface::{color_field, marching_cubes};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Reconstructs the surface of `frame` (spacing `dx`, water at 1000 kg/m³ on the cubic spline
/// of support 2·dx) `reps` times and prints one RESULT line with the median of each phase;
/// writes the mesh to `out` as OBJ when given.
pub fn report(frame: &Path, dx: f32, reps: usize, out: Option<&Path>) -> anyhow::Result<()> {
    anyhow::ensure!(dx > 0.0 && dx.is_finite(), "--spacing {dx} is not allowed: a positive length in metres");
    anyhow::ensure!(reps > 0, "--reps 0 is not allowed: at least 1");
    let bytes = std::fs::read(frame).with_context(|| format!("reading {}", frame.display()))?;
    let frame = ParticleFrame::read_ply(&bytes).map_err(|e| anyhow::anyhow!("reading {}: {e}", frame.display()))?;
    let h = 2.0 * dx;
    let (sum, _) = lattice_kernel_sum(KernelChoice::CubicSpline, 3, dx, h);
    let mass = (1000.0 / sum) as f32;
    let volumes: Vec<f32> = frame.density.iter().map(|&rho| mass / rho.max(1e-6)).collect();
    let (mut field_times, mut mc_times) = (Vec::new(), Vec::new());
    let mut mesh = Default::default();
    for _ in 0..reps {
        let t0 = Instant::now();
        let grid = color_field(&frame.position, &volumes, 3, h, 0.5 * dx);
        let t1 = Instant::now();
        mesh = marching_cubes::surface(&grid, 0.5);
        let t2 = Instant::now();
        field_times.push((t1 - t0).as_secs_f64());
        mc_times.push((t2 - t1).as_secs_f64());
    }
    let (field, mc) = (median(field_times), median(mc_times));
    println!(
        "RESULT tool=eddy particles={} threads={} field_secs={field:.3} mc_secs={mc:.3} secs={:.3} triangles={} vertices={}",
        frame.len(),
        rayon::current_num_threads(),
        field + mc,
        mesh.triangles.len(),
        mesh.positions.len()
    );
    if let Some(out) = out {
        eddy::io::write_atomic(out, |w| mesh.write_obj(w)).with_context(|| format!("writing {}", out.display()))?;
    }
    Ok(())
}
