//! The fluid's loads on the solids: the force and torque its pressure and viscosity exert on
//! each solid's boundary particles (the container's walls, each obstacle), the equal and
//! opposite of what those particles exert on the fluid (Newton's third law, as in Akinci et al.
//! 2012's rigid–fluid coupling, §4): for a boundary particle b and fluid particle i of mass m
//! with the wall acceleration a_ib, F_b = −m a_ib, and the solid's load is
//! F = Σ_b F_b, τ = Σ_b x_b × F_b about the origin (about a point c it is τ − c × F).
//!
//! Summed in f64, over the fluid in fixed chunks whose partial sums are added in chunk order,
//! so a load does not depend on the thread count.

use rayon::prelude::*;

use crate::vector::Vector;

/// Fluid particles per chunk of the loads' sums.
const LOAD_CHUNK: usize = 1024;

/// The fluid's force and torque on one solid at a step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Load {
    /// Force (N in 3D; N per metre of depth in 2D), x, y, z.
    pub force: [f64; 3],
    /// Torque about the origin (N·m; in 2D per metre of depth, about the z axis: only z).
    pub torque: [f64; 3],
}

impl Load {
    /// Adds the force `f` acting at `x`.
    #[inline(always)]
    pub(crate) fn add<V: Vector>(&mut self, x: V, f: V) {
        let x = x.to_xyz().map(f64::from);
        let f = f.to_xyz().map(f64::from);
        for (sum, f) in self.force.iter_mut().zip(f) {
            *sum += f;
        }
        self.torque[0] += x[1] * f[2] - x[2] * f[1];
        self.torque[1] += x[2] * f[0] - x[0] * f[2];
        self.torque[2] += x[0] * f[1] - x[1] * f[0];
    }

    /// The sum of two loads.
    pub(crate) fn plus(mut self, other: &Self) -> Self {
        for a in 0..3 {
            self.force[a] += other.force[a];
            self.torque[a] += other.torque[a];
        }
        self
    }

    /// The torque about the point `c` instead of the origin: τ − c × F.
    pub fn torque_about(&self, c: [f64; 3]) -> [f64; 3] {
        let f = self.force;
        [
            self.torque[0] - (c[1] * f[2] - c[2] * f[1]),
            self.torque[1] - (c[2] * f[0] - c[0] * f[2]),
            self.torque[2] - (c[0] * f[1] - c[1] * f[0]),
        ]
    }
}

/// The loads on each of `solids` solids from the `n` fluid particles but those `ghost` marks
/// (empty: none): `particle(i, sums)` adds particle i's forces on the solids to `sums`, one
/// per solid. Summed over fixed chunks of [`LOAD_CHUNK`] particles whose partial sums are added
/// in chunk order, so the loads do not depend on the thread count.
pub(crate) fn sum_over_fluid(
    n: usize,
    ghost: &[bool],
    solids: usize,
    particle: impl Fn(usize, &mut [Load]) + Sync,
) -> Vec<Load> {
    let chunks: Vec<Vec<Load>> = (0..n.div_ceil(LOAD_CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut sums = vec![Load::default(); solids];
            for i in c * LOAD_CHUNK..((c + 1) * LOAD_CHUNK).min(n) {
                if ghost.is_empty() || !ghost[i] {
                    particle(i, &mut sums);
                }
            }
            sums
        })
        .collect();
    chunks
        .iter()
        .fold(vec![Load::default(); solids], |total, chunk| total.iter().zip(chunk).map(|(a, b)| a.plus(b)).collect())
}
