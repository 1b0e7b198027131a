//! Divergence-Free SPH (Bender & Koschier 2015, "Divergence-Free Smoothed Particle
//! Hydrodynamics", SCA; and the 2017 TVCG version): incompressibility by two pressure solvers
//! instead of a stiff equation of state, so the time step is limited by the flow speed, not the
//! speed of sound.
//!
//! Per step (the loop of Bender & Koschier 2017, Algorithm 1, started at the density pass so
//! that it shares the neighbour lists of the step):
//!
//! 1. densities ρ_i (the same summation as the Müller solver, Akinci boundary particles
//!    included) and the factors α_i = ρ_i / (|Σ_j m ∇W_ij + Σ_b ψ_b ∇W_ib|² + Σ_j |m ∇W_ij|²);
//! 2. the **divergence-free solver** on the velocities of the last step: with the density's
//!    rate of change Dρ_i/Dt = Σ_j m (v_i − v_j)·∇W_ij + Σ_b ψ_b (v_i − v_b)·∇W_ib (compression
//!    only: clamped at 0), κ^v_i = α_i (Dρ_i/Dt)/Δt and
//!    v_i −= Δt [Σ_j m (κ^v_i/ρ_i + κ^v_j/ρ_j) ∇W_ij + Σ_b ψ_b (κ^v_i/ρ_i) ∇W_ib],
//!    repeated until the mean of Δt·(Dρ/Dt)/ρ0 is below `max_divergence_error`;
//! 3. the non-pressure accelerations (gravity, viscosity) and the CFL-limited Δt;
//! 4. predicted velocities v* = v + Δt a;
//! 5. the **constant-density solver**: ρ*_i = ρ_i + Δt Σ_j m (v*_i − v*_j)·∇W_ij + boundary
//!    (compression only: at least ρ0), κ_i = α_i (ρ*_i − ρ0)/Δt², the same velocity update,
//!    repeated until the mean of (ρ* − ρ0)/ρ0 is below `max_density_error`;
//! 6. x += Δt v*.
//!
//! Both solvers start from the last step's stiffness (warm start): the accumulated
//! K_i = Δt² Σκ_i (and Δt Σκ^v_i) of the previous step is applied first, rescaled to the new Δt.
//! The pressure of the step, p_i = ρ_i Σκ_i, is what the outputs show. Boundary particles mirror
//! the fluid particle's stiffness (Akinci 2012), so a wall pushes back with its own term only.

use rayon::prelude::*;

use crate::boundary::BoundaryParticles;
use crate::fluid::Fluid;
use crate::kernel::{KernelChoice, KernelPair};
use crate::neighbors::Periodicity;
use crate::params::Parameters;
use crate::solver::muller2003::Neighborhoods;
use crate::vector::Vector;

/// The choices of DFSPH.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DfsphOptions {
    /// Stop the constant-density solver when the mean density error (ρ* − ρ0)/ρ0 is below this
    /// (Bender & Koschier: 0.01–0.1 %; default 0.05 %).
    pub max_density_error: f32,
    /// Stop the divergence-free solver when the mean Δt·(Dρ/Dt)/ρ0 is below this (default
    /// 0.1 %).
    pub max_divergence_error: f32,
    /// The most iterations of either solver per step (default 100); a step that reaches it is
    /// reported as not converged.
    pub max_iterations: u32,
    /// Run the divergence-free solver (default true).
    pub divergence_solver: bool,
    /// Start each solver from the last step's stiffness (default true).
    pub warm_start: bool,
}

impl Default for DfsphOptions {
    fn default() -> Self {
        Self {
            max_density_error: 5e-4,
            max_divergence_error: 1e-3,
            max_iterations: 100,
            divergence_solver: true,
            warm_start: true,
        }
    }
}

/// What the two solvers of one step did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SolverReport {
    /// Iterations of the constant-density solver.
    pub density_iterations: u32,
    /// The mean density error it reached, (ρ* − ρ0)/ρ0.
    pub density_error: f32,
    /// Iterations of the divergence-free solver.
    pub divergence_iterations: u32,
    /// The mean divergence error it reached, Δt·(Dρ/Dt)/ρ0.
    pub divergence_error: f32,
    /// Both reached their tolerances within the iteration limit.
    pub converged: bool,
}

/// The DFSPH pressure solvers with their per-particle state.
#[derive(Debug, Clone)]
pub struct Dfsph {
    /// The options.
    pub options: DfsphOptions,
    kernel: KernelChoice,
    dimension: usize,
    support_radius: f32,
    rest_density: f32,
    /// α_i of the current step.
    alpha: Vec<f32>,
    /// Per-iteration stiffness κ_i (scratch).
    kappa: Vec<f32>,
    /// Warm start: Δt²·Σκ_i of the last density solve, and Δt·Σκ^v_i of the last divergence
    /// solve, per particle in the current order.
    pub(crate) warm: Vec<[f32; 2]>,
    /// Σκ_i of this step (the pressure over ρ_i).
    total: Vec<f32>,
    /// Dρ/Dt or ρ* per particle (scratch).
    source: Vec<f32>,
}

impl Dfsph {
    /// The solvers for the derived `params`.
    pub fn new(params: &Parameters, options: DfsphOptions) -> Self {
        Self {
            options,
            kernel: params.kernel,
            dimension: params.dimension,
            support_radius: params.support_radius,
            rest_density: params.rest_density,
            alpha: Vec::new(),
            kappa: Vec::new(),
            warm: Vec::new(),
            total: Vec::new(),
            source: Vec::new(),
        }
    }

    /// The warm-start state, reordered with the fluid (`order[k]` = old index of new slot k).
    pub(crate) fn reorder(&mut self, order: &[u32]) {
        if self.warm.len() == order.len() {
            let old = std::mem::take(&mut self.warm);
            self.warm = order.iter().map(|&k| old[k as usize]).collect();
        }
    }

    /// Computes α_i from the densities (after the density pass) and runs the divergence-free
    /// solver on the current velocities with the last step's Δt (`dt`, 0 on the first step:
    /// skipped). Returns (iterations, error).
    pub fn divergence<V: Vector>(
        &mut self,
        fluid: &mut Fluid<V>,
        boundary: &BoundaryParticles<V>,
        lists: &Neighborhoods,
        images: &Periodicity<V>,
        dt: f32,
    ) -> (u32, f32, bool) {
        crate::with_kernel_pair!(self.kernel, self.support_radius, self.dimension, |k| {
            if images.any() {
                self.factors::<V, _, true>(&k, fluid, boundary, lists, images);
                self.divergence_with::<V, _, true>(&k, fluid, boundary, lists, images, dt)
            } else {
                self.factors::<V, _, false>(&k, fluid, boundary, lists, images);
                self.divergence_with::<V, _, false>(&k, fluid, boundary, lists, images, dt)
            }
        })
    }

    /// The constant-density solver on the predicted velocities (`fluid.velocity` = v*), for a
    /// step of `dt`; sets `fluid.pressure` to ρ_i Σκ_i. Returns (iterations, error, converged).
    pub fn density<V: Vector>(
        &mut self,
        fluid: &mut Fluid<V>,
        boundary: &BoundaryParticles<V>,
        lists: &Neighborhoods,
        images: &Periodicity<V>,
        dt: f32,
    ) -> (u32, f32, bool) {
        crate::with_kernel_pair!(self.kernel, self.support_radius, self.dimension, |k| {
            if images.any() {
                self.density_with::<V, _, true>(&k, fluid, boundary, lists, images, dt)
            } else {
                self.density_with::<V, _, false>(&k, fluid, boundary, lists, images, dt)
            }
        })
    }

    fn factors<V: Vector, K: KernelPair, const PERIODIC: bool>(
        &mut self,
        kernel: &K,
        fluid: &Fluid<V>,
        boundary: &BoundaryParticles<V>,
        lists: &Neighborhoods,
        images: &Periodicity<V>,
    ) {
        let (x, rho, m) = (&fluid.position, &fluid.density, fluid.mass);
        let (bx, psi) = (&boundary.position, &boundary.psi);
        let tiny = 1e-9 * self.support_radius;
        self.alpha.resize(fluid.len(), 0.0);
        self.alpha.par_iter_mut().enumerate().with_min_len(256).for_each(|(i, alpha)| {
            let xi = x[i];
            let mut sum = V::ZERO;
            let mut wall = V::ZERO;
            let mut squares = 0.0f32;
            for &j in lists.fluid.of(i) {
                let d = difference::<V, PERIODIC>(images, xi, x[j as usize]);
                let g = gradient(kernel, d, tiny) * m;
                sum += g;
                squares += g.length_squared();
            }
            for &b in lists.boundary.of(i) {
                let d = difference::<V, PERIODIC>(images, xi, bx[b as usize]);
                let g = gradient(kernel, d, tiny) * psi[b as usize];
                sum += g;
                wall += g;
                if std::env::var("BSQ").is_ok() {
                    squares += g.length_squared();
                }
            }
            // The own velocity change is −Δt κ_i/ρ_i (A + c B) with c the boundary factor.
            let c = if std::env::var("AOLD").is_ok() { 1.0 } else { boundary_factor() };
            let denominator = sum.dot(sum + wall * (c - 1.0)) + squares;
            *alpha = if denominator > 1e-12 { rho[i] / denominator } else { 0.0 };
        });
    }

    /// Σ_j m (v_i − v_j)·∇W_ij + Σ_b ψ_b (v_i − v_b)·∇W_ib for every particle, into `source`.
    fn rate<V: Vector, K: KernelPair, const PERIODIC: bool>(
        &mut self,
        kernel: &K,
        fluid: &Fluid<V>,
        boundary: &BoundaryParticles<V>,
        lists: &Neighborhoods,
        images: &Periodicity<V>,
    ) {
        let (x, v, m) = (&fluid.position, &fluid.velocity, fluid.mass);
        let (bx, psi, bv) = (&boundary.position, &boundary.psi, &boundary.velocity);
        let tiny = 1e-9 * self.support_radius;
        self.source.resize(fluid.len(), 0.0);
        self.source.par_iter_mut().enumerate().with_min_len(256).for_each(|(i, rate)| {
            let (xi, vi) = (x[i], v[i]);
            let mut sum = 0.0f32;
            for &j in lists.fluid.of(i) {
                let j = j as usize;
                let d = difference::<V, PERIODIC>(images, xi, x[j]);
                sum += m * (vi - v[j]).dot(gradient(kernel, d, tiny));
            }
            for &b in lists.boundary.of(i) {
                let b = b as usize;
                let d = difference::<V, PERIODIC>(images, xi, bx[b]);
                sum += psi[b] * (vi - bv[b]).dot(gradient(kernel, d, tiny));
            }
            *rate = sum;
        });
    }

    /// v_i −= Σ_j m (k_i/ρ_i + k_j/ρ_j) ∇W_ij + Σ_b ψ_b (k_i/ρ_i) ∇W_ib with k = `scale`·κ.
    #[allow(clippy::too_many_arguments)]
    fn apply<V: Vector, K: KernelPair, const PERIODIC: bool>(
        kernel: &K,
        kappa: &[f32],
        scale: f32,
        fluid: &mut Fluid<V>,
        boundary: &BoundaryParticles<V>,
        lists: &Neighborhoods,
        images: &Periodicity<V>,
        tiny: f32,
    ) {
        let (x, rho, m) = (&fluid.position, &fluid.density, fluid.mass);
        let (bx, psi) = (&boundary.position, &boundary.psi);
        fluid.velocity.par_iter_mut().enumerate().with_min_len(256).for_each(|(i, vi)| {
            let xi = x[i];
            let own = kappa[i] / rho[i];
            let mut change = V::ZERO;
            for &j in lists.fluid.of(i) {
                let j = j as usize;
                let d = difference::<V, PERIODIC>(images, xi, x[j]);
                change += gradient(kernel, d, tiny) * (m * (own + kappa[j] / rho[j]));
            }
            for &b in lists.boundary.of(i) {
                let b = b as usize;
                let d = difference::<V, PERIODIC>(images, xi, bx[b]);
                change += gradient(kernel, d, tiny) * (psi[b] * own * boundary_factor());
            }
            *vi -= change * scale;
        });
    }

    #[allow(clippy::too_many_arguments)]
    fn divergence_with<V: Vector, K: KernelPair, const PERIODIC: bool>(
        &mut self,
        kernel: &K,
        fluid: &mut Fluid<V>,
        boundary: &BoundaryParticles<V>,
        lists: &Neighborhoods,
        images: &Periodicity<V>,
        dt: f32,
    ) -> (u32, f32, bool) {
        let n = fluid.len();
        let tiny = 1e-9 * self.support_radius;
        if self.warm.len() != n {
            self.warm.clear();
            self.warm.resize(n, [0.0; 2]);
        }
        if !self.options.divergence_solver || dt <= 0.0 {
            return (0, 0.0, true);
        }
        let rest = self.rest_density;
        self.kappa.resize(n, 0.0);
        self.total.clear();
        self.total.resize(n, 0.0);
        if self.options.warm_start {
            // Σκ^v of the last step.
            for ((k, w), t) in self.kappa.iter_mut().zip(&self.warm).zip(&mut self.total) {
                *k = warm_factor() * w[1];
                *t = *k;
            }
            Self::apply::<V, K, PERIODIC>(kernel, &self.kappa, dt, fluid, boundary, lists, images, tiny);
        }
        let mut iterations = 0;
        let mut error;
        loop {
            self.rate::<V, K, PERIODIC>(kernel, fluid, boundary, lists, images);
            // The error counts compression only.
            let sum: f64 = self.source.par_iter().map(|&r| r.max(0.0) as f64).sum();
            error = (sum / n as f64) as f32 * dt / rest;
            if (error <= self.options.max_divergence_error && iterations >= 1) || iterations >= self.options.max_iterations {
                break;
            }
            let alpha = &self.alpha;
            self.kappa.par_iter_mut().zip(&self.source).zip(alpha).zip(&mut self.total).for_each(|(((k, &rate), &a), t)| {
                // The accumulated stiffness stays ≥ 0 (no suction), an increment may be negative.
                let next = *t + relax() * a * rate.max(0.0) / dt;
                *k = next - *t;
                *t = next;
            });
            Self::apply::<V, K, PERIODIC>(kernel, &self.kappa, dt, fluid, boundary, lists, images, tiny);
            iterations += 1;
        }
        let warm_start = self.options.warm_start;
        for (w, &t) in self.warm.iter_mut().zip(&self.total) {
            w[1] = if warm_start { t } else { 0.0 };
        }
        (iterations, error, error <= self.options.max_divergence_error)
    }

    #[allow(clippy::too_many_arguments)]
    fn density_with<V: Vector, K: KernelPair, const PERIODIC: bool>(
        &mut self,
        kernel: &K,
        fluid: &mut Fluid<V>,
        boundary: &BoundaryParticles<V>,
        lists: &Neighborhoods,
        images: &Periodicity<V>,
        dt: f32,
    ) -> (u32, f32, bool) {
        let n = fluid.len();
        let tiny = 1e-9 * self.support_radius;
        let rest = self.rest_density;
        let dt2 = dt * dt;
        self.kappa.resize(n, 0.0);
        self.total.clear();
        self.total.resize(n, 0.0);
        if self.options.warm_start {
            // Half the last step's Σκ, where the fluid is compressed now (as SPlisHSPlasH does).
            self.rate::<V, K, PERIODIC>(kernel, fluid, boundary, lists, images);
            let rho = &fluid.density;
            for ((((k, w), t), &r), &d) in self.kappa.iter_mut().zip(&self.warm).zip(&mut self.total).zip(&self.source).zip(rho) {
                *k = if d + dt * r > rest { warm_factor() * w[0] } else { 0.0 };
                *t = *k;
            }
            Self::apply::<V, K, PERIODIC>(kernel, &self.kappa, dt, fluid, boundary, lists, images, tiny);
        }
        let mut iterations = 0;
        let mut error;
        loop {
            self.rate::<V, K, PERIODIC>(kernel, fluid, boundary, lists, images);
            let rho = &fluid.density;
            let sum: f64 = self
                .source
                .par_iter_mut()
                .zip(rho)
                .map(|(r, &rho)| {
                    // The predicted density; the error counts compression only.
                    *r = rho + dt * *r;
                    (*r - rest).max(0.0) as f64
                })
                .sum();
            error = (sum / n as f64) as f32 / rest;
            if std::env::var("DBG").is_ok() { eprintln!("  it {iterations} error {error:.3e} max {:.3e}", self.source.iter().cloned().fold(0.0f32, f32::max) / rest - 1.0); }
            if (error <= self.options.max_density_error && iterations >= 2) || iterations >= self.options.max_iterations {
                break;
            }
            let alpha = &self.alpha;
            self.kappa.par_iter_mut().zip(&self.source).zip(alpha).zip(&mut self.total).for_each(|(((k, &predicted), &a), t)| {
                // The accumulated stiffness (the pressure) stays ≥ 0, an increment may be negative.
                let next = *t + relax() * a * (predicted - rest).max(0.0) / dt2;
                *k = next - *t;
                *t = next;
            });
            Self::apply::<V, K, PERIODIC>(kernel, &self.kappa, dt, fluid, boundary, lists, images, tiny);
            iterations += 1;
        }
        let warm_start = self.options.warm_start;
        for (w, &t) in self.warm.iter_mut().zip(&self.total) {
            w[0] = if warm_start { t } else { 0.0 };
        }
        fluid.pressure.par_iter_mut().zip(&fluid.density).zip(&self.total).for_each(|((p, &rho), &t)| *p = rho * t);
        (iterations, error, error <= self.options.max_density_error)
    }
}

#[inline(always)]
fn difference<V: Vector, const PERIODIC: bool>(images: &Periodicity<V>, a: V, b: V) -> V {
    if PERIODIC {
        images.min_image(a - b)
    } else {
        a - b
    }
}

/// ∇W(d) for the separation d = x_i − x_j (zero at d = 0).
#[inline(always)]
fn gradient<V: Vector, K: KernelPair>(kernel: &K, d: V, tiny: f32) -> V {
    let r = d.length();
    d * kernel.gradient_factor(r, 1.0 / r.max(tiny))
}
fn relax() -> f32 { std::env::var("RELAX").map_or(1.0, |s| s.parse().unwrap()) }
fn boundary_factor() -> f32 { std::env::var("BF").map_or(1.0, |s| s.parse().unwrap()) }
fn warm_factor() -> f32 { std::env::var("WF").map_or(1.0, |s| s.parse().unwrap()) }
