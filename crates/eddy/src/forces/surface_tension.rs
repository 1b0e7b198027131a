//! Surface tension and adhesion, in two models.
//!
//! **CSF** (the continuum surface force of Brackbill, Kothe & Zemach 1992 in the SPH form of
//! Morris 2000, for a free surface): a body force σκn̂δ on the particles of the surface,
//! a_i = λ σ κ̄_i n_i / ρ0, with the colour gradient n_i = Σ_j V_j ∇W_ij (V = m/ρ0, boundary
//! particles counted as fluid: it points into the fluid, |n| ≈ δ), the curvature κ = ∇·n̂ of
//! the outward unit normal taken as the surface divergence (the trace of the corrected
//! gradient projected on the tangent plane, tr[(PSP)(PMP)⁻¹] with P = I − n̂n̂ᵀ: the normal
//! direction of M is near singular at a one-row surface; the gradient Σ_j V_j (n̂_j − n̂_i) ⊗ ∇W_ij · [Σ_j V_j (x_j − x_i) ⊗ ∇W_ij]⁻¹ over the
//! neighbours with reliable normals, |n|h ≥ [`RELIABLE_NORMAL`]), smoothed over them (Shepard),
//! and λ the inverse of the colour jump a flat lattice surface samples ([`lattice_profile`]:
//! the particles see only the inner half of the smoothed step). Its σ is the physical surface
//! tension (N/m): a droplet's pressure jump is σ/R (tested). The discrete force does not sum
//! to zero over a closed surface exactly (the continuum one does); the residual is taken back
//! from the surface particles in proportion to |n|, so the momentum is conserved.
//!
//! **Akinci 2013** (Akinci, Akinci & Teschner, "Versatile surface tension and adhesion for SPH
//! fluids"): a pairwise cohesion with the spline C(r), a curvature force from the unnormalised
//! normals n_i = h Σ_j (m/ρ_j) ∇W_ij, both scaled by K_ij = 2ρ0/(ρ_i + ρ_j):
//! a_i = Σ_j K_ij [−γ m C(r_ij) x̂_ij − γ (n_i − n_j)], with
//! C(r) = 32/(π h⁹) · {(h − r)³ r³ for h/2 < r ≤ h; 2(h − r)³ r³ − h⁶/64 for 0 < r ≤ h/2}.
//! γ is set from σ so that a flat lattice interface carries σ (its Kirkwood–Buff stress,
//! [`lattice_tension`]). The cohesion's own bulk stress, far above σ/R, is held by the pressure
//! everywhere inside, which locks the particle lattice: a square droplet at water's σ stays
//! square (VALIDATION.md). It is the graphics model (momentum
//! conserving, no normals to estimate); use CSF where σ must be physical.
//!
//! **Adhesion** (either model, Akinci 2013): a_i −= β Σ_b ψ_b A(r_ib) x̂_ib towards boundary
//! particles, A(r) = 0.007/h^3.25 · (−4r²/h + 6r − 2h)^¼ for h/2 < r ≤ h.
//!
//! Both are explicit forces: the step is held below the capillary-wave limit
//! 0.25·√(ρ0 h̃³/(2πσ)), h̃ = h/2 ([`crate::params::Parameters::capillary_step`]).

use rayon::prelude::*;

pub use crate::params::{SurfaceTensionModel, SurfaceTensionOptions};

use crate::boundary::BoundaryParticles;
use crate::context::StepContext;
use crate::fluid::Fluid;
use crate::kernel::{with_kernel_pair, KernelPair};
use crate::neighbors::{difference, Neighborhoods, Periodicity};
use crate::vector::Vector;

/// Particles per chunk of the net-force correction's sums (a fixed order: the same sums with
/// any number of threads).
const CHUNK: usize = 1024;

/// |n|·h (CSF colour gradient times the support radius) from which a particle's normal is
/// reliable enough for the curvature: a flat lattice's surface row has ≈ 1.2, the row below
/// ≈ 0.3 (support 3 dx; 0.5–0.6 at 4 dx) and the bulk 0, so at 2.5–3 dx the curvature is taken
/// along the surface row.
pub(crate) const RELIABLE_NORMAL: f32 = 0.5;

/// Akinci's cohesion spline C(r) for support radius `h` (the 3D normalisation, used in 2D too:
/// γ absorbs the constant).
#[inline(always)]
pub fn cohesion(r: f32, h: f32) -> f32 {
    let norm = 32.0 / (std::f32::consts::PI * h.powi(9));
    if r > h || r <= 0.0 {
        0.0
    } else {
        let a = (h - r).powi(3) * r.powi(3);
        if 2.0 * r > h {
            norm * a
        } else {
            norm * (2.0 * a - h.powi(6) / 64.0)
        }
    }
}

/// Akinci's adhesion spline A(r) for support radius `h`.
#[inline(always)]
pub fn adhesion(r: f32, h: f32) -> f32 {
    if 2.0 * r > h && r <= h {
        0.007 / h.powf(3.25) * (-4.0 * r * r / h + 6.0 * r - 2.0 * h).max(0.0).powf(0.25)
    } else {
        0.0
    }
}

/// σ₁: the surface tension (N/m) a flat interface of the continuum carries with γ = 1, from the
/// Kirkwood–Buff integral (2D: ρ0²/3 ∫ r³ C dr; 3D: π ρ0²/8 ∫ r⁴ C dr).
#[cfg(test)]
pub(crate) fn continuum_tension(dimension: usize, h: f32, rest_density: f32) -> f64 {
    // Simpson's rule over [0, h] with the kink at h/2 on a node.
    let steps = 2000;
    let dr = h as f64 / steps as f64;
    let power = if dimension == 2 { 3 } else { 4 };
    let mut integral = 0.0f64;
    for k in 0..=steps {
        let r = k as f64 * dr;
        let weight = if k == 0 || k == steps {
            1.0
        } else if k % 2 == 1 {
            4.0
        } else {
            2.0
        };
        integral += weight * r.powi(power) * cohesion(r as f32, h) as f64;
    }
    integral *= dr / 3.0;
    let rho2 = (rest_density as f64).powi(2);
    if dimension == 2 {
        rho2 / 3.0 * integral
    } else {
        std::f64::consts::PI * rho2 / 8.0 * integral
    }
}

/// The squared lateral distances (m²) of a flat lattice's columns within `span` spacings: one
/// row in 2D, a plane in 3D.
fn lateral_offsets(dimension: usize, dx: f32, span: i32) -> Vec<f32> {
    let row = (-span..=span).map(|a| (a as f32 * dx).powi(2));
    if dimension == 2 {
        row.collect()
    } else {
        row.clone().flat_map(|a| row.clone().map(move |b| a + b)).collect()
    }
}

/// σ₁ of the particle lattice itself (spacing `dx`, particle mass `m`): the pair virial summed
/// over the pairs a flat interface cuts, −½ Σ_{i below} Σ_{j above} f(r) (z² − t²/(D − 1))/r per
/// area, with f = −m² C. At small h/dx it exceeds the continuum integral (few distinct pair
/// distances); it converges to it as h/dx grows (tested).
pub(crate) fn lattice_tension(dimension: usize, dx: f32, h: f32, m: f32) -> f64 {
    let span = (h / dx).ceil() as i32 + 1;
    let mut sum = 0.0f64;
    let lateral = lateral_offsets(dimension, dx, span);
    for iz in 0..span {
        let zi = -(iz as f32 + 0.5) * dx;
        for jz in 0..span {
            let z = (jz as f32 + 0.5) * dx - zi;
            for &t2 in &lateral {
                let r = (t2 + z * z).sqrt();
                let f = -(m as f64 * m as f64 * cohesion(r, h) as f64);
                let tangential = (t2 / (dimension as f32 - 1.0)) as f64;
                sum += -0.5 * f * ((z * z) as f64 - tangential) / r as f64;
            }
        }
    }
    sum / (dx as f64).powi(dimension as i32 - 1)
}

/// What the force passes read: the lists, the periodic images, the support radius and ρ0.
#[derive(Clone, Copy)]
struct Pass<'a, V: Vector> {
    lists: &'a Neighborhoods,
    images: &'a Periodicity<V>,
    h: f32,
    rest: f32,
}

/// The surface-tension and adhesion forces of a world.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceTension<V: Vector> {
    /// The options.
    pub options: SurfaceTensionOptions,
    /// Akinci's γ = σ/σ₁ ([`lattice_tension`]); 0 under CSF.
    pub gamma: f32,
    /// CSF's λ = 1/[`lattice_profile`].
    pub lambda: f32,
    /// CSF: κ̄ per particle (1/m) of the last step (the Shepard average of the reliable
    /// curvatures within h: nonzero on the rows just below the surface too), 0 in the bulk.
    pub curvature: Vec<f32>,
    normals: Vec<V>,
    /// |n_i| (CSF).
    lengths: Vec<f32>,
    /// (colour ρ/ρ0, depth below the outline (m)) of a flat lattice's rows, by colour.
    depths: Vec<(f32, f32)>,
    raw: Vec<f32>,
    force: Vec<V>,
    partials: Vec<(V, f64)>,
}

impl<V: Vector> SurfaceTension<V> {
    /// The forces of `options` for `params`.
    pub fn new(options: SurfaceTensionOptions, params: &crate::params::Parameters) -> Self {
        let h = params.support_radius;
        with_kernel_pair!(params.kernel, h, params.dimension, |k| Self::with_kernel(options, &k, params))
    }

    fn with_kernel<K: KernelPair>(
        options: SurfaceTensionOptions,
        kernel: &K,
        params: &crate::params::Parameters,
    ) -> Self {
        let (dim, dx, h) = (params.dimension, params.spacing, params.support_radius);
        let gamma = match options.model {
            SurfaceTensionModel::Akinci2013 => (options.sigma as f64 / lattice_tension(dim, dx, h, params.mass)) as f32,
            SurfaceTensionModel::Csf => 0.0,
        };
        let lambda = (1.0 / lattice_profile(kernel, dim, dx, h, params.mass / params.rest_density)) as f32;
        Self {
            options,
            gamma,
            lambda,
            curvature: Vec::new(),
            normals: Vec::new(),
            lengths: Vec::new(),
            depths: lattice_depths(kernel, dim, dx, h, params.mass, params.rest_density),
            raw: Vec::new(),
            force: Vec::new(),
            partials: Vec::new(),
        }
    }

    /// Adds the surface-tension and adhesion accelerations to `fluid.acceleration` (after the
    /// density pass: uses its densities and lists).
    pub(crate) fn add(&mut self, ctx: &StepContext<'_, V>, fluid: &mut Fluid<V>) {
        let p = ctx.params;
        with_kernel_pair!(p.kernel, p.support_radius, p.dimension, |k| {
            if ctx.images.any() {
                self.add_with::<_, true>(&k, ctx, fluid);
            } else {
                self.add_with::<_, false>(&k, ctx, fluid);
            }
        });
    }

    fn add_with<K: KernelPair, const PERIODIC: bool>(
        &mut self,
        kernel: &K,
        ctx: &StepContext<'_, V>,
        fluid: &mut Fluid<V>,
    ) {
        let (h, rest) = (ctx.params.support_radius, ctx.params.rest_density);
        let (boundary, lists, images) = (ctx.boundary, ctx.lists, ctx.images);
        let pass = Pass { lists, images, h, rest };
        if self.options.sigma > 0.0 {
            match self.options.model {
                SurfaceTensionModel::Csf => self.csf::<K, PERIODIC>(kernel, fluid, boundary, pass),
                SurfaceTensionModel::Akinci2013 => self.akinci::<K, PERIODIC>(kernel, fluid, pass),
            }
        }
        let beta = self.options.adhesion;
        if beta > 0.0 {
            let x = &fluid.position;
            let (bx, psi) = (&boundary.position, &boundary.psi);
            let tiny = 1e-9 * h;
            fluid.acceleration.par_iter_mut().enumerate().with_min_len(256).for_each(|(i, a)| {
                let mut sum = V::ZERO;
                for &b in lists.boundary.of(i) {
                    let b = b as usize;
                    let d = difference::<V, PERIODIC>(images, x[i], bx[b]);
                    let r = d.length();
                    if r > tiny && r < h {
                        sum -= d * (beta * psi[b] * adhesion(r, h) / r);
                    }
                }
                *a += sum;
            });
        }
    }

    fn akinci<K: KernelPair, const PERIODIC: bool>(&mut self, kernel: &K, fluid: &mut Fluid<V>, pass: Pass<'_, V>) {
        let Pass { lists, images, h, rest } = pass;
        let (x, rho, m) = (&fluid.position, &fluid.density, fluid.mass);
        let tiny = 1e-9 * h;
        self.normals.resize(fluid.len(), V::ZERO);
        self.normals.par_iter_mut().enumerate().with_min_len(256).for_each(|(i, n)| {
            let mut sum = V::ZERO;
            for &j in lists.fluid.of(i) {
                let j = j as usize;
                let d = difference::<V, PERIODIC>(images, x[i], x[j]);
                let r = d.length();
                if r < h && r > tiny {
                    sum += d * (kernel.gradient_factor(r, 1.0 / r) * m / rho[j]);
                }
            }
            *n = sum * h;
        });
        let normals = &self.normals;
        let gamma = self.gamma;
        fluid.acceleration.par_iter_mut().enumerate().with_min_len(256).for_each(|(i, a)| {
            let mut sum = V::ZERO;
            for &j in lists.fluid.of(i) {
                let j = j as usize;
                let d = difference::<V, PERIODIC>(images, x[i], x[j]);
                let r = d.length();
                if j == i || r >= h {
                    continue;
                }
                let k = 2.0 * rest / (rho[i] + rho[j]);
                let mut f = normals[i] - normals[j];
                if r > tiny {
                    f += d * (m * cohesion(r, h) / r);
                }
                sum -= f * (gamma * k);
            }
            *a += sum;
        });
    }

    fn csf<K: KernelPair, const PERIODIC: bool>(
        &mut self,
        kernel: &K,
        fluid: &mut Fluid<V>,
        boundary: &BoundaryParticles<V>,
        pass: Pass<'_, V>,
    ) {
        let Pass { lists, images, h, rest } = pass;
        let (x, rho) = (&fluid.position, &fluid.density);
        let volume = fluid.mass / rest;
        let depths = &self.depths;
        let tiny = 1e-9 * h;
        let (bx, psi) = (&boundary.position, &boundary.psi);
        let n = fluid.len();
        // The colour gradient (into the fluid; boundary particles count as fluid).
        self.normals.resize(n, V::ZERO);
        self.normals.par_iter_mut().enumerate().with_min_len(256).for_each(|(i, out)| {
            let mut sum = V::ZERO;
            for &j in lists.fluid.of(i) {
                let d = difference::<V, PERIODIC>(images, x[i], x[j as usize]);
                let r = d.length();
                if r < h && r > tiny {
                    sum += d * (kernel.gradient_factor(r, 1.0 / r) * volume);
                }
            }
            for &b in lists.boundary.of(i) {
                let d = difference::<V, PERIODIC>(images, x[i], bx[b as usize]);
                let r = d.length();
                if r < h && r > tiny {
                    sum += d * (kernel.gradient_factor(r, 1.0 / r) * psi[b as usize] / rest);
                }
            }
            *out = sum;
        });
        self.lengths.resize(n, 0.0);
        self.lengths.par_iter_mut().zip(self.normals.par_iter()).with_min_len(1024).for_each(|(l, v)| *l = v.length());
        let threshold = RELIABLE_NORMAL / h;
        let (normals, lengths) = (&self.normals, &self.lengths);
        // κ = ∇·n̂ (outward) at the particles with reliable normals.
        self.raw.resize(n, 0.0);
        self.raw.par_iter_mut().enumerate().with_min_len(256).for_each(|(i, k)| {
            *k = 0.0;
            let li = lengths[i];
            if li < threshold {
                return;
            }
            let ui = normals[i] * (-1.0 / li);
            let mut s = [[0.0f32; 3]; 3];
            let mut mm = [[0.0f32; 3]; 3];
            for &j in lists.fluid.of(i) {
                let j = j as usize;
                let lj = lengths[j];
                if j == i || lj < threshold {
                    continue;
                }
                let d = difference::<V, PERIODIC>(images, x[i], x[j]);
                let r = d.length();
                if r >= h || r <= tiny {
                    continue;
                }
                let g = d * kernel.gradient_factor(r, 1.0 / r);
                add_to(&mut s, outer(normals[j] * (-1.0 / lj) - ui, g), volume);
                add_to(&mut mm, outer(d * -1.0, g), volume);
            }
            let kappa = tangential_trace(&s, &mm, ui, V::DIM);
            // At the interface, a depth δ outside the particle: κ_s = κ/(1 + κδ/(D − 1)).
            let delta = depth(depths, rho[i] / rest);
            let stretch = (1.0 + kappa * delta / (V::DIM as f32 - 1.0)).max(0.5);
            *k = kappa / stretch;
        });
        let (sigma, lambda) = (self.options.sigma, self.lambda);
        let raw = &self.raw;
        // κ̄_i: the Shepard average of the reliable curvatures around i; the force σκ̄n.
        self.curvature.resize(n, 0.0);
        self.force.resize(n, V::ZERO);
        self.force.par_iter_mut().zip(self.curvature.par_iter_mut()).enumerate().with_min_len(256).for_each(
            |(i, (f, kappa))| {
                let (mut num, mut den) = (0.0f32, 0.0f32);
                for &j in lists.fluid.of(i) {
                    let j = j as usize;
                    if lengths[j] < threshold {
                        continue;
                    }
                    let r = difference::<V, PERIODIC>(images, x[i], x[j]).length();
                    if r < h {
                        let w = kernel.value(r);
                        num += w * raw[j];
                        den += w;
                    }
                }
                *kappa = if den > 0.0 { num / den } else { 0.0 };
                *f = normals[i] * (lambda * sigma * *kappa / rest);
            },
        );
        // The residual net force, taken back in proportion to |n| (fixed chunks: the same
        // sums with any thread count).
        let force = &self.force;
        self.partials.resize(n.div_ceil(CHUNK), (V::ZERO, 0.0));
        self.partials.par_iter_mut().enumerate().for_each(|(c, out)| {
            let range = c * CHUNK..((c + 1) * CHUNK).min(n);
            let mut sum = V::ZERO;
            let mut weight = 0.0f64;
            for i in range {
                sum += force[i];
                weight += lengths[i] as f64;
            }
            *out = (sum, weight);
        });
        let (total, weight) = self.partials.iter().fold((V::ZERO, 0.0f64), |(a, w), (s, x)| (a + *s, w + x));
        let correction = if weight > 0.0 { total * (1.0 / weight as f32) } else { V::ZERO };
        fluid.acceleration.par_iter_mut().zip(force.par_iter()).zip(lengths.par_iter()).with_min_len(1024).for_each(
            |((a, f), &l)| {
                *a += *f - correction * l;
            },
        );
    }
}

/// The depth below the outline of a particle of colour `c` = ρ/ρ0, interpolated in the flat
/// lattice's rows (`rows`: increasing colour); linear to zero depth at zero colour above the
/// surface row, the last row's depth below it.
fn depth(rows: &[(f32, f32)], c: f32) -> f32 {
    let Some(&(c0, d0)) = rows.first() else { return 0.0 };
    if c <= c0 {
        return d0 * (c / c0).max(0.0);
    }
    for w in rows.windows(2) {
        let ((ca, da), (cb, db)) = (w[0], w[1]);
        if c <= cb {
            return da + (db - da) * (c - ca) / (cb - ca).max(1e-12);
        }
    }
    rows.last().map_or(0.0, |r| r.1)
}

/// (colour ρ/ρ0, depth) of the rows of a flat lattice surface whose colour is below the
/// bulk's (the rows within a support of the surface): row k, k = 0 at the surface, lies
/// (k + ½) dx below the outline.
pub(crate) fn lattice_depths<K: KernelPair>(
    kernel: &K,
    dimension: usize,
    dx: f32,
    h: f32,
    m: f32,
    rest: f32,
) -> Vec<(f32, f32)> {
    let span = (h / dx).ceil() as i32 + 1;
    let lateral = lateral_offsets(dimension, dx, span);
    let sum_row = |layer: i32| {
        let mut c = 0.0f64;
        for row in 0..=(layer + span) {
            let z = (row - layer) as f32 * dx;
            for &t2 in &lateral {
                c += (m * kernel.value((t2 + z * z).sqrt())) as f64;
            }
        }
        (c / rest as f64) as f32
    };
    let mut rows: Vec<(f32, f32)> = Vec::new();
    for layer in 0..span {
        let c = sum_row(layer);
        if rows.last().is_some_and(|r| c <= r.0) {
            break;
        }
        rows.push((c, (layer as f32 + 0.5) * dx));
    }
    rows
}

/// The colour-gradient profile of a flat lattice surface: Σ over the layers of V |n|, per area
/// (the fraction of the colour jump the particles themselves sample), with the particle volume
/// `volume` = m/ρ0 the run uses (the mass is calibrated to the lattice: within 1 % of dx^D).
pub(crate) fn lattice_profile<K: KernelPair>(kernel: &K, dimension: usize, dx: f32, h: f32, volume: f32) -> f64 {
    let span = (h / dx).ceil() as i32 + 1;
    let volume = volume as f64;
    let lateral = lateral_offsets(dimension, dx, span);
    let mut total = 0.0f64;
    for layer in 0..span {
        // Particle at height −layer·dx below the surface row 0; neighbours at rows ≤ 0.
        let mut nz = 0.0f64;
        for row in 0..=(layer + span) {
            let z = (row - layer) as f32 * dx; // x_i − x_j along z: i at −layer, j at −row
            for &t2 in &lateral {
                let r = (t2 + z * z).sqrt();
                if r > 0.0 && r < h {
                    nz += volume * (kernel.gradient_factor(r, 1.0 / r) * z) as f64;
                }
            }
        }
        total += volume * nz.abs();
    }
    total / (dx as f64).powi(dimension as i32 - 1)
}

fn outer<V: Vector>(a: V, b: V) -> [[f32; 3]; 3] {
    let mut m = [[0.0; 3]; 3];
    for (r, row) in m.iter_mut().enumerate().take(V::DIM) {
        for (c, cell) in row.iter_mut().enumerate().take(V::DIM) {
            *cell = a.get(r) * b.get(c);
        }
    }
    m
}

fn add_to(m: &mut [[f32; 3]; 3], o: [[f32; 3]; 3], w: f32) {
    for r in 0..3 {
        for c in 0..3 {
            m[r][c] += w * o[r][c];
        }
    }
}

/// The surface divergence tr_T(S M⁻¹) in the tangent space of the unit normal `u`: the
/// divergence of a unit-normal field has no normal part, and a one-particle-thick surface
/// samples only its tangent directions.
fn tangential_trace<V: Vector>(s: &[[f32; 3]; 3], m: &[[f32; 3]; 3], u: V, dim: usize) -> f32 {
    let q = |a: [f32; 3], mat: &[[f32; 3]; 3], b: [f32; 3]| {
        let mut t = 0.0;
        for r in 0..3 {
            for c in 0..3 {
                t += a[r] * mat[r][c] * b[c];
            }
        }
        t
    };
    let u = u.to_xyz();
    if dim == 2 {
        let t = [-u[1], u[0], 0.0];
        let den = q(t, m, t);
        if den > 1e-6 {
            q(t, s, t) / den
        } else {
            0.0
        }
    } else {
        // An orthonormal tangent pair.
        let helper = if u[0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
        let cross = |a: [f32; 3], b: [f32; 3]| {
            [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
        };
        let t1 = cross(u, helper);
        let l = (t1[0] * t1[0] + t1[1] * t1[1] + t1[2] * t1[2]).sqrt();
        let t1 = [t1[0] / l, t1[1] / l, t1[2] / l];
        let t2 = cross(u, t1);
        let (b11, b12, b21, b22) = (q(t1, m, t1), q(t1, m, t2), q(t2, m, t1), q(t2, m, t2));
        let (a11, a12, a21, a22) = (q(t1, s, t1), q(t1, s, t2), q(t2, s, t1), q(t2, s, t2));
        let det = b11 * b22 - b12 * b21;
        let scale = (b11 + b22).powi(2);
        if det.abs() > 0.05 * scale && scale > 0.0 {
            // tr(A B⁻¹), B⁻¹ = [[b22, −b12], [−b21, b11]]/det
            (a11 * b22 - a12 * b21 - a21 * b12 + a22 * b11) / det
        } else if b11 + b22 > 1e-6 {
            2.0 * (a11 + a22) / (b11 + b22)
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The lattice's flat-interface tension converges to the Kirkwood–Buff integral as the
    /// support covers more spacings (the integral is the continuum limit of the same sum).
    #[test]
    fn the_lattice_tension_converges_to_the_integral() {
        for dimension in [2usize, 3] {
            let (h, rho0) = (0.02f32, 1000.0f32);
            let integral = continuum_tension(dimension, h, rho0);
            let mut previous = f64::INFINITY;
            for ratio in [2.0f32, 4.0, 8.0] {
                let dx = h / ratio;
                let m = rho0 * dx.powi(dimension as i32);
                let lattice = lattice_tension(dimension, dx, h, m);
                let off = (lattice / integral - 1.0).abs();
                println!("{dimension}D h = {ratio} dx: lattice/integral = {:.4}", lattice / integral);
                assert!(off < previous, "{dimension}D: no convergence at h = {ratio} dx");
                previous = off;
            }
            assert!(previous < 0.02, "{dimension}D: {previous}");
        }
    }
}
