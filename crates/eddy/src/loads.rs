//! The fluid's loads on the solids: the force and torque its pressure and viscosity exert on
//! each solid's boundary particles (the container's walls, each obstacle), the equal and
//! opposite of what those particles exert on the fluid (Newton's third law, as in Akinci et al.
//! 2012's rigid–fluid coupling, §4): for a boundary particle b and fluid particle i of mass m
//! with the wall acceleration a_ib, F_b = −m a_ib, and the solid's load is
//! F = Σ_b F_b, τ = Σ_b x_b × F_b about the origin (about a point c it is τ − c × F).
//!
//! Each fluid particle's forces on a solid are summed in f64 over its boundary neighbours (in
//! its list's order), rounded to a multiple of 2⁻⁶⁴ N (N·m for the torque) and added to the
//! solid's sum as a 128-bit integer ([`LoadSum`]): integer sums are exact, so a load does not
//! depend on how the fluid is grouped — the thread count, or the ranks of a split run, whose
//! shares add up to the one-process load bit for bit (the fixed-point accumulation of
//! reproducible parallel sums, as GPU molecular dynamics codes accumulate their forces).

use rayon::prelude::*;

use crate::vector::Vector;

/// Fluid particles per task of the loads' sums.
const LOAD_CHUNK: usize = 1024;

/// 2⁶⁴: the fixed-point scale of [`LoadSum`].
const SCALE: f64 = 18_446_744_073_709_551_616.0;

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

/// A load summed exactly: force and torque in units of 2⁻⁶⁴ N (N·m), with wrapping integer
/// additions (associative, so any grouping of the same terms gives the same sum; a total
/// within ±2⁶³ N, 9·10¹⁸, is exact).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct LoadSum {
    force: [i128; 3],
    torque: [i128; 3],
}

/// `x` rounded to the nearest multiple of 2⁻⁶⁴, in those units (saturating; NaN gives 0).
#[inline(always)]
fn fixed(x: f64) -> i128 {
    (x * SCALE).round() as i128
}

impl LoadSum {
    /// Adds `load` (rounded to the fixed point).
    #[inline(always)]
    fn add(&mut self, load: &Load) {
        for a in 0..3 {
            self.force[a] = self.force[a].wrapping_add(fixed(load.force[a]));
            self.torque[a] = self.torque[a].wrapping_add(fixed(load.torque[a]));
        }
    }

    /// The sum of two.
    pub(crate) fn plus(mut self, other: &Self) -> Self {
        for a in 0..3 {
            self.force[a] = self.force[a].wrapping_add(other.force[a]);
            self.torque[a] = self.torque[a].wrapping_add(other.torque[a]);
        }
        self
    }

    /// As a [`Load`] (each component rounded once to f64).
    pub(crate) fn load(&self) -> Load {
        Load { force: self.force.map(|f| f as f64 / SCALE), torque: self.torque.map(|t| t as f64 / SCALE) }
    }

    /// Words of [`LoadSum::push_words`].
    pub(crate) const WORDS: usize = 24;

    /// As 32-bit words (each component little end first), for the ranks' sum.
    pub(crate) fn push_words(&self, out: &mut Vec<u32>) {
        for v in self.force.iter().chain(&self.torque) {
            let v = *v as u128;
            out.extend((0..4).map(|k| (v >> (32 * k)) as u32));
        }
    }

    /// From [`LoadSum::push_words`]'s words.
    pub(crate) fn from_words(w: &[u32]) -> Self {
        let v = |i: usize| (0..4).fold(0u128, |acc, k| acc | (u128::from(w[4 * i + k]) << (32 * k))) as i128;
        Self { force: [v(0), v(1), v(2)], torque: [v(3), v(4), v(5)] }
    }
}

/// The loads on each of `solids` solids from the `n` fluid particles but those `ghost` marks
/// (empty: none): `particle(i, sums)` adds particle i's forces on the solids to `sums`, one
/// per solid, in f64; each particle's sums are then added exactly ([`LoadSum`]), so the loads
/// do not depend on the thread count or on which rank holds which particles.
pub(crate) fn sum_over_fluid(
    n: usize,
    ghost: &[bool],
    solids: usize,
    particle: impl Fn(usize, &mut [Load]) + Sync,
) -> Vec<LoadSum> {
    let chunks: Vec<Vec<LoadSum>> = (0..n.div_ceil(LOAD_CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut sums = vec![LoadSum::default(); solids];
            let mut own = vec![Load::default(); solids];
            for i in c * LOAD_CHUNK..((c + 1) * LOAD_CHUNK).min(n) {
                if ghost.is_empty() || !ghost[i] {
                    particle(i, &mut own);
                    for (sum, load) in sums.iter_mut().zip(&mut own) {
                        if *load != Load::default() {
                            sum.add(load);
                            *load = Load::default();
                        }
                    }
                }
            }
            sums
        })
        .collect();
    chunks.iter().fold(vec![LoadSum::default(); solids], |total, chunk| {
        total.iter().zip(chunk).map(|(a, b)| a.plus(b)).collect()
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec2;

    /// The same forces summed in any grouping give the same load, bit for bit, which f64
    /// sums do not; the words round-trip.
    #[test]
    fn load_sums_do_not_depend_on_the_grouping() {
        let terms: Vec<(Vec2, Vec2)> = (0..1000)
            .map(|k| {
                let t = k as f32;
                (
                    Vec2::new((t * 0.37).sin(), (t * 0.11).cos()),
                    Vec2::new(1e3 * (t * 1.7).sin(), 1e-3 * (t * 0.3).cos()),
                )
            })
            .collect();
        let sum_of = |order: &mut dyn Iterator<Item = usize>, split: usize| {
            let (mut a, mut b) = (LoadSum::default(), LoadSum::default());
            for (j, k) in order.enumerate() {
                let mut one = Load::default();
                one.add(terms[k].0, terms[k].1);
                if j < split {
                    a.add(&one);
                } else {
                    b.add(&one);
                }
            }
            b.plus(&a)
        };
        let forward = sum_of(&mut (0..1000), 300);
        let backward = sum_of(&mut (0..1000).rev(), 700);
        assert_eq!(forward, backward);
        // Where f64 sums depend on the order: 10¹⁶ + 1 − 10¹⁶.
        let big = |f: f32| Load { force: [f64::from(f), 0.0, 0.0], torque: [0.0; 3] };
        let mut sums = [LoadSum::default(), LoadSum::default()];
        for (sum, order) in sums.iter_mut().zip([[1e16f32, 1.0, -1e16], [1e16, -1e16, 1.0]]) {
            for f in order {
                sum.add(&big(f));
            }
        }
        assert_eq!(sums[0], sums[1]);
        assert_eq!(sums[0].load().force[0], 1.0);
        assert_ne!((1e16f64 + 1.0) - 1e16, (1e16f64 - 1e16) + 1.0, "the f64 sums round differently");
        let mut words = Vec::new();
        forward.push_words(&mut words);
        assert_eq!(words.len(), LoadSum::WORDS);
        assert_eq!(LoadSum::from_words(&words), forward);
        let negative = LoadSum { force: [-5, 1 << 100, i128::MIN], torque: [0, -1, 7] };
        let mut words = Vec::new();
        negative.push_words(&mut words);
        assert_eq!(LoadSum::from_words(&words), negative);
    }
}
