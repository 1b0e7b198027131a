//! Kernels that later solvers prefer over Müller's: the cubic B-spline (Monaghan 1992, in the
//! compact form of SPlisHSPlasH with support radius h) and the Wendland C2 kernel
//! (Wendland 1995; Dehnen & Aly 2012).
//!
//! Both take q = r/h with `h` the support radius and vanish for q ≥ 1.

use std::f32::consts::PI;

use crate::vector::Vector;

/// Cubic spline: W = σ (6(q³ − q²) + 1) for q ≤ ½, W = σ 2(1 − q)³ for ½ < q ≤ 1, with
/// σ = 40/(7π h²) in 2D and 8/(π h³) in 3D.
///
/// Evaluated branch-free as W = σ (2a³ − 8b³) with a = max(1 − q, 0), b = max(½ − q, 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CubicSpline {
    /// Support radius h.
    pub h: f32,
    /// 1/h.
    pub inv_h: f32,
    /// Normalisation σ.
    pub sigma: f32,
}

impl CubicSpline {
    /// The kernel for support radius `h` in `dim` dimensions.
    pub fn new(h: f32, dim: usize) -> Self {
        let sigma = match dim {
            2 => 40.0 / (7.0 * PI * h * h),
            _ => 8.0 / (PI * h.powi(3)),
        };
        Self { h, inv_h: 1.0 / h, sigma }
    }

    /// W(r).
    #[inline(always)]
    pub fn value(&self, r: f32) -> f32 {
        let q = r * self.inv_h;
        let a = (1.0 - q).max(0.0);
        let b = (0.5 - q).max(0.0);
        self.sigma * (2.0 * a * a * a - 8.0 * b * b * b)
    }

    /// dW/dr = σ/h (24b² − 6a²).
    #[inline(always)]
    pub fn derivative(&self, r: f32) -> f32 {
        let q = r * self.inv_h;
        let a = (1.0 - q).max(0.0);
        let b = (0.5 - q).max(0.0);
        self.sigma * self.inv_h * (24.0 * b * b - 6.0 * a * a)
    }

    /// ∇W for the separation `d` of length `r` (zero at r = 0).
    #[inline(always)]
    pub fn gradient<V: Vector>(&self, d: V, r: f32) -> V {
        let scale = if r > 0.0 { self.derivative(r) / r } else { 0.0 };
        d * scale
    }
}

/// Wendland C2: W = σ (1 − q)⁴ (1 + 4q), σ = 7/(π h²) in 2D and 21/(2π h³) in 3D.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WendlandC2 {
    /// Support radius h.
    pub h: f32,
    /// 1/h.
    pub inv_h: f32,
    /// Normalisation σ.
    pub sigma: f32,
}

impl WendlandC2 {
    /// The kernel for support radius `h` in `dim` dimensions.
    pub fn new(h: f32, dim: usize) -> Self {
        let sigma = match dim {
            2 => 7.0 / (PI * h * h),
            _ => 21.0 / (2.0 * PI * h.powi(3)),
        };
        Self { h, inv_h: 1.0 / h, sigma }
    }

    /// W(r).
    #[inline(always)]
    pub fn value(&self, r: f32) -> f32 {
        let q = r * self.inv_h;
        let s = (1.0 - q).max(0.0);
        self.sigma * s * s * s * s * (1.0 + 4.0 * q)
    }

    /// dW/dr = −20 σ q (1 − q)³ / h.
    #[inline(always)]
    pub fn derivative(&self, r: f32) -> f32 {
        let q = r * self.inv_h;
        let s = (1.0 - q).max(0.0);
        -20.0 * self.sigma * q * s * s * s * self.inv_h
    }

    /// ∇W for the separation `d` of length `r` (zero at r = 0).
    #[inline(always)]
    pub fn gradient<V: Vector>(&self, d: V, r: f32) -> V {
        let scale = if r > 0.0 { self.derivative(r) / r } else { 0.0 };
        d * scale
    }
}
