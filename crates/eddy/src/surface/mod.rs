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
/// `spacing` that covers the particles with a margin of one support radius plus a node, so the
/// field vanishes on the grid's border and every contour closes.
///
/// Gather, in parallel over z-slices (rows in 2D): the particles are binned into cells of one
/// support radius, and each node sums the 3^D cells around it.
pub fn color_field(
    positions: &[[f32; 3]],
    volumes: &[f32],
    dimension: usize,
    support_radius: f32,
    spacing: f32,
) -> ScalarGrid {
    let h = support_radius;
    let dims_used = dimension.clamp(2, 3);
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for p in positions {
        for a in 0..dims_used {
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
    for a in 0..dims_used {
        origin[a] = lo[a] - margin;
        dims[a] = ((hi[a] + margin - origin[a]) / spacing).ceil() as usize + 1;
    }
    // Bin the particles into cells of size h.
    let mut cells = [1usize; 3];
    for a in 0..dims_used {
        cells[a] = ((dims[a] as f32 * spacing) / h).ceil() as usize + 1;
    }
    let cell_of = |p: &[f32; 3]| -> [usize; 3] {
        let mut c = [0usize; 3];
        for a in 0..dims_used {
            c[a] = (((p[a] - origin[a]) / h).floor().max(0.0) as usize).min(cells[a] - 1);
        }
        c
    };
    let cell_index = |c: [usize; 3]| c[0] + cells[0] * (c[1] + cells[1] * c[2]);
    let cell_count = cells[0] * cells[1] * cells[2];
    let mut start = vec![0u32; cell_count + 1];
    let keys: Vec<usize> = positions.par_iter().map(|p| cell_index(cell_of(p))).collect();
    for &k in &keys {
        start[k + 1] += 1;
    }
    for c in 0..cell_count {
        start[c + 1] += start[c];
    }
    let mut fill = start.clone();
    let mut sorted = vec![([0.0f32; 3], 0.0f32); positions.len()];
    for (i, &k) in keys.iter().enumerate() {
        sorted[fill[k] as usize] = (positions[i], volumes[i]);
        fill[k] += 1;
    }
    let kernel = CubicSpline::new(h, dims_used);
    let h2 = h * h;
    let plane = dims[0] * dims[1];
    let mut values = vec![0.0f32; plane * dims[2]];
    let rows = if dims_used == 3 { plane } else { dims[0] };
    values.par_chunks_mut(rows).enumerate().for_each(|(slab, out)| {
        // In 3D a chunk is one z-slice, in 2D one row.
        let (k_range, j_range) = if dims_used == 3 { (slab..slab + 1, 0..dims[1]) } else { (0..1, slab..slab + 1) };
        for k in k_range {
            for j in j_range.clone() {
                for i in 0..dims[0] {
                    let x = [
                        origin[0] + i as f32 * spacing,
                        origin[1] + j as f32 * spacing,
                        origin[2] + k as f32 * spacing,
                    ];
                    let c = cell_of(&x);
                    let lo_c = |a: usize| if a < dims_used { c[a].saturating_sub(1) } else { 0 };
                    let hi_c = |a: usize| if a < dims_used { (c[a] + 1).min(cells[a] - 1) } else { 0 };
                    let mut sum = 0.0f32;
                    for cz in lo_c(2)..=hi_c(2) {
                        for cy in lo_c(1)..=hi_c(1) {
                            let row = cells[0] * (cy + cells[1] * cz);
                            let (a, b) = (start[row + lo_c(0)] as usize, start[row + hi_c(0) + 1] as usize);
                            for &(p, volume) in &sorted[a..b] {
                                let d = [p[0] - x[0], p[1] - x[1], p[2] - x[2]];
                                let r2 = d[0] * d[0] + d[1] * d[1] + if dims_used == 3 { d[2] * d[2] } else { 0.0 };
                                if r2 < h2 {
                                    sum += volume * kernel.density(r2);
                                }
                            }
                        }
                    }
                    let local = if dims_used == 3 { i + dims[0] * j } else { i };
                    out[local] = sum;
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
        let value_at = |x: f32, y: f32| {
            let i = ((x - grid.origin[0]) / grid.spacing).round() as usize;
            let j = ((y - grid.origin[1]) / grid.spacing).round() as usize;
            grid.at(i, j, 0)
        };
        assert!((value_at(0.2, 0.2) - 1.0).abs() < 0.01, "{}", value_at(0.2, 0.2));
        assert!((value_at(0.2, 0.4) - 0.5).abs() < 0.06, "{}", value_at(0.2, 0.4));
        assert_eq!(value_at(0.2, 0.42), 0.0);
        // The border of the grid is outside every particle's support.
        assert!(grid.values[..grid.dims[0]].iter().all(|&v| v == 0.0));
    }
}
