//! Surfaces of the fluid: a smoothed field sampled on a grid from the particles, and its
//! iso-contour — polygons by marching squares in 2D, a triangle mesh by marching cubes in 3D.
//!
//! The field is the SPH colour field c(x) = Σ_j (m_j/ρ_j) W(x − x_j) with the cubic spline of
//! the simulation's support radius: about 1 inside the fluid, 0 outside, ½ at the free surface
//! (a half-space of particles gives exactly ½ on its boundary plane), so the default iso-level
//! is ½. The default grid spacing is half the particle spacing.

pub mod marching_cubes;
pub mod marching_squares;

use rayon::prelude::*;

use crate::kernel::{CubicSpline, KernelPair};

/// Values on a regular grid of nodes: node (i, j, k) sits at origin + (i, j, k)·spacing. In 2D
/// `dims[2]` is 1.
#[derive(Debug, Clone, PartialEq)]
pub struct ScalarGrid {
    /// Position of node (0, 0, 0).
    pub origin: [f32; 3],
    /// Distance between neighbouring nodes.
    pub spacing: f32,
    /// Nodes along each axis.
    pub dims: [usize; 3],
    /// Values, x fastest, then y, then z.
    pub values: Vec<f32>,
}

impl ScalarGrid {
    /// A grid with `values(x)` at every node.
    pub fn from_fn(origin: [f32; 3], spacing: f32, dims: [usize; 3], f: impl Fn([f32; 3]) -> f32 + Sync) -> Self {
        let n = dims[0] * dims[1] * dims[2];
        let values = (0..n)
            .into_par_iter()
            .map(|index| {
                let (i, j, k) = (index % dims[0], (index / dims[0]) % dims[1], index / (dims[0] * dims[1]));
                f([origin[0] + i as f32 * spacing, origin[1] + j as f32 * spacing, origin[2] + k as f32 * spacing])
            })
            .collect();
        Self { origin, spacing, dims, values }
    }

    /// Index of node (i, j, k).
    #[inline]
    pub fn index(&self, i: usize, j: usize, k: usize) -> usize {
        i + self.dims[0] * (j + self.dims[1] * k)
    }

    /// Position of node (i, j, k).
    #[inline]
    pub fn position(&self, i: usize, j: usize, k: usize) -> [f32; 3] {
        [
            self.origin[0] + i as f32 * self.spacing,
            self.origin[1] + j as f32 * self.spacing,
            self.origin[2] + k as f32 * self.spacing,
        ]
    }

    /// The value at node (i, j, k).
    #[inline]
    pub fn at(&self, i: usize, j: usize, k: usize) -> f32 {
        self.values[self.index(i, j, k)]
    }

    /// The field's gradient at node (i, j, k) by central differences (one-sided at the border).
    pub fn gradient(&self, i: usize, j: usize, k: usize) -> [f32; 3] {
        let mut g = [0.0; 3];
        let at = [i, j, k];
        for (axis, slot) in g.iter_mut().enumerate() {
            if self.dims[axis] < 2 {
                continue;
            }
            let mut lo = at;
            let mut hi = at;
            lo[axis] = at[axis].saturating_sub(1);
            hi[axis] = (at[axis] + 1).min(self.dims[axis] - 1);
            let span = (hi[axis] - lo[axis]) as f32 * self.spacing;
            *slot = (self.at(hi[0], hi[1], hi[2]) - self.at(lo[0], lo[1], lo[2])) / span;
        }
        g
    }
}

/// How the surface is reconstructed from particles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceOptions {
    /// Grid spacing as a fraction of the particle spacing (default ½).
    pub grid_ratio: f32,
    /// Iso-level of the colour field (default ½).
    pub iso: f32,
}

impl Default for SurfaceOptions {
    fn default() -> Self {
        Self { grid_ratio: 0.5, iso: 0.5 }
    }
}

/// The colour field of particles at `positions` (z ignored in 2D), each of volume m/ρ
/// (`volumes`), with the cubic spline of support radius `support_radius`, on a grid of spacing
/// `spacing` that covers the particles with a margin of one support radius plus two nodes, so
/// the field vanishes on the grid's border and every contour closes. The grid is offset by a
/// quarter node from the particles' lattice, so that the surface of a block on the lattice
/// (whose field is ½ on a lattice plane) does not run through a layer of nodes.
///
/// Scatter, in parallel over the grid's layers (z in 3D, y in 2D): the particles are bucketed
/// by layer, and each layer adds the kernel of every particle within reach to the nodes of its
/// footprint — about (2h/spacing)^D kernel values per particle, and no two threads write the
/// same node.
pub fn color_field(
    positions: &[[f32; 3]],
    volumes: &[f32],
    dimension: usize,
    support_radius: f32,
    spacing: f32,
) -> ScalarGrid {
    let h = support_radius;
    let d = dimension.clamp(2, 3);
    let layer_axis = d - 1;
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for p in positions {
        for a in 0..d {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    if positions.is_empty() {
        lo = [0.0; 3];
        hi = [0.0; 3];
    }
    let margin = h + 2.0 * spacing;
    let mut origin = [0.0f32; 3];
    let mut dims = [1usize; 3];
    for a in 0..d {
        origin[a] = lo[a] - margin - 0.25 * spacing;
        dims[a] = ((hi[a] + margin - origin[a]) / spacing).ceil() as usize + 1;
    }
    // Bucket the particles by the layer below them.
    let layers = dims[layer_axis];
    let layer_of =
        |p: &[f32; 3]| (((p[layer_axis] - origin[layer_axis]) / spacing).floor().max(0.0) as usize).min(layers - 1);
    let mut start = vec![0usize; layers + 1];
    for p in positions {
        start[layer_of(p) + 1] += 1;
    }
    for k in 0..layers {
        start[k + 1] += start[k];
    }
    let mut fill = start.clone();
    let mut sorted = vec![([0.0f32; 3], 0.0f32); positions.len()];
    for (p, &v) in positions.iter().zip(volumes) {
        let k = layer_of(p);
        sorted[fill[k]] = (*p, v);
        fill[k] += 1;
    }
    let kernel = CubicSpline::new(h, d);
    let h2 = h * h;
    let reach = (h / spacing).ceil() as usize + 1;
    let layer_size = if d == 3 { dims[0] * dims[1] } else { dims[0] };
    let mut values = vec![0.0f32; layer_size * layers];
    // The node range [first, last] within distance `radius` of `x` along axis `a`.
    let span = |a: usize, x: f32, radius: f32| -> (usize, usize) {
        let first = ((x - radius - origin[a]) / spacing).ceil().max(0.0) as usize;
        let last = (((x + radius - origin[a]) / spacing).floor().max(0.0) as usize).min(dims[a] - 1);
        (first, last)
    };
    values.par_chunks_mut(layer_size).enumerate().for_each(|(k, layer)| {
        let z = origin[layer_axis] + k as f32 * spacing;
        let (from, to) = (k.saturating_sub(reach), (k + reach).min(layers - 1));
        for &(p, volume) in &sorted[start[from]..start[to + 1]] {
            let dz = p[layer_axis] - z;
            let rest = h2 - dz * dz;
            if rest <= 0.0 {
                continue;
            }
            let radius = rest.sqrt();
            let (i0, i1) = span(0, p[0], radius);
            if d == 2 {
                for (i, node) in layer.iter_mut().enumerate().take(i1 + 1).skip(i0) {
                    let dx = p[0] - (origin[0] + i as f32 * spacing);
                    let r2 = dx * dx + dz * dz;
                    if r2 < h2 {
                        *node += volume * kernel.density(r2);
                    }
                }
            } else {
                let (j0, j1) = span(1, p[1], radius);
                for j in j0..=j1 {
                    let dy = p[1] - (origin[1] + j as f32 * spacing);
                    let row = &mut layer[j * dims[0]..(j + 1) * dims[0]];
                    let r2_row = dy * dy + dz * dz;
                    for (i, node) in row.iter_mut().enumerate().take(i1 + 1).skip(i0) {
                        let dx = p[0] - (origin[0] + i as f32 * spacing);
                        let r2 = dx * dx + r2_row;
                        if r2 < h2 {
                            *node += volume * kernel.density(r2);
                        }
                    }
                }
            }
        }
    });
    ScalarGrid { origin, spacing, dims, values }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn color_field_is_one_inside_and_half_at_the_surface() {
        // A 2D block of 40 × 40 particles at spacing 0.01 with the calibrated volume.
        let dx = 0.01;
        let h = 2.0 * dx;
        let mut positions = Vec::new();
        for j in 0..40 {
            for i in 0..40 {
                positions.push([(i as f32 + 0.5) * dx, (j as f32 + 0.5) * dx, 0.0]);
            }
        }
        let (sum, _) = crate::params::lattice_kernel_sum(crate::kernel::KernelChoice::CubicSpline, 2, dx, h);
        let volume = (1.0 / sum) as f32;
        let grid = color_field(&positions, &vec![volume; positions.len()], 2, h, 0.5 * dx);
        assert_eq!(grid.dims[2], 1);
        // Linear between the nodes below and above (the grid is offset from the lattice).
        let value_at = |x: f32, y: f32| {
            let i = ((x - grid.origin[0]) / grid.spacing).round() as usize;
            let v = (y - grid.origin[1]) / grid.spacing;
            let (j, t) = (v.floor() as usize, v - v.floor());
            (1.0 - t) * grid.at(i, j, 0) + t * grid.at(i, j + 1, 0)
        };
        assert!((value_at(0.2, 0.2) - 1.0).abs() < 0.01, "{}", value_at(0.2, 0.2));
        assert!((value_at(0.2, 0.4) - 0.5).abs() < 0.06, "{}", value_at(0.2, 0.4));
        assert_eq!(value_at(0.2, 0.42), 0.0);
        // The border of the grid is outside every particle's support.
        assert!(grid.values[..grid.dims[0]].iter().all(|&v| v == 0.0));
    }
}
