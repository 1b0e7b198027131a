//! The three kernels of Müller, Charypar & Gross 2003, "Particle-based fluid simulation for
//! interactive applications" (SCA 2003), with their exact 2D and 3D normalisations.
//!
//! `h` is the support radius; every kernel is zero for `r >= h`.

use std::f32::consts::PI;

use crate::vector::Vector;

/// W_poly6(r) = C (h² − r²)³, C = 315/(64π h⁹) in 3D and 4/(π h⁸) in 2D. Used for density.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Poly6 {
    /// Support radius squared, h².
    pub h2: f32,
    /// Normalisation C.
    pub coefficient: f32,
}

impl Poly6 {
    /// The kernel for support radius `h` in `dim` dimensions.
    pub fn new(h: f32, dim: usize) -> Self {
        let coefficient = match dim {
            2 => 4.0 / (PI * h.powi(8)),
            _ => 315.0 / (64.0 * PI * h.powi(9)),
        };
        Self { h2: h * h, coefficient }
    }

    /// W(r) from r², branch-free: `(h² − r²)` is clamped at zero.
    #[inline(always)]
    pub fn value_r2(&self, r2: f32) -> f32 {
        let q = (self.h2 - r2).max(0.0);
        self.coefficient * q * q * q
    }

    /// ∇W = −6C (h² − r²)² **r**, for the separation vector `d` = x_i − x_j.
    #[inline(always)]
    pub fn gradient<V: Vector>(&self, d: V) -> V {
        let q = (self.h2 - d.length_squared()).max(0.0);
        d * (-6.0 * self.coefficient * q * q)
    }
}

/// The spiky kernel W(r) = C (h − r)³, C = 15/(π h⁶) in 3D and 10/(π h⁵) in 2D, whose gradient
/// ∇W = −3C (h − r)² r̂ (−45/(π h⁶) and −30/(π h⁵)) does not vanish at small r, so pressure keeps
/// particles apart. Used for the pressure force.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spiky {
    /// Support radius h.
    pub h: f32,
    /// Normalisation C of the value.
    pub coefficient: f32,
}

impl Spiky {
    /// The kernel for support radius `h` in `dim` dimensions.
    pub fn new(h: f32, dim: usize) -> Self {
        let coefficient = match dim {
            2 => 10.0 / (PI * h.powi(5)),
            _ => 15.0 / (PI * h.powi(6)),
        };
        Self { h, coefficient }
    }

    /// W(r).
    #[inline(always)]
    pub fn value(&self, r: f32) -> f32 {
        let q = (self.h - r).max(0.0);
        self.coefficient * q * q * q
    }

    /// dW/dr = −3C (h − r)² (zero outside the support).
    #[inline(always)]
    pub fn derivative(&self, r: f32) -> f32 {
        let q = (self.h - r).max(0.0);
        -3.0 * self.coefficient * q * q
    }

    /// ∇W for the separation `d` = x_i − x_j of length `r`; zero at r = 0 (the direction is
    /// undefined there and the pair exerts no force).
    #[inline(always)]
    pub fn gradient<V: Vector>(&self, d: V, r: f32) -> V {
        let scale = if r > 0.0 { self.derivative(r) / r } else { 0.0 };
        d * scale
    }
}

/// Müller's viscosity kernel, built so that its Laplacian is positive everywhere:
/// ∇²W = C (h − r) with C = 45/(π h⁶) in 3D and 40/(π h⁵) in 2D.
///
/// The value is W = 15/(2π h³) (−r³/(2h³) + r²/h² + h/(2r) − 1) in 3D and
/// W = 40/(π h⁵) (h r²/4 − r³/9 − (h³/6) ln(r/h) − 5h³/36) in 2D (the 2D function whose 2D
/// Laplacian is C(h − r), vanishing with its slope at r = h and normalised to one).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Viscosity {
    /// Support radius h.
    pub h: f32,
    /// Dimension, 2 or 3.
    pub dim: usize,
    /// Normalisation C of the Laplacian.
    pub laplacian_coefficient: f32,
}

impl Viscosity {
    /// The kernel for support radius `h` in `dim` dimensions.
    pub fn new(h: f32, dim: usize) -> Self {
        let laplacian_coefficient = match dim {
            2 => 40.0 / (PI * h.powi(5)),
            _ => 45.0 / (PI * h.powi(6)),
        };
        Self { h, dim, laplacian_coefficient }
    }

    /// ∇²W(r) = C (h − r), zero outside the support.
    #[inline(always)]
    pub fn laplacian(&self, r: f32) -> f32 {
        self.laplacian_coefficient * (self.h - r).max(0.0)
    }

    /// W(r) (singular at r = 0, like the paper's; used only in tests and diagnostics).
    pub fn value(&self, r: f32) -> f32 {
        let h = self.h;
        if r >= h {
            return 0.0;
        }
        match self.dim {
            2 => {
                self.laplacian_coefficient
                    * (h * r * r / 4.0 - r.powi(3) / 9.0 - h.powi(3) / 6.0 * (r / h).ln() - 5.0 * h.powi(3) / 36.0)
            }
            _ => {
                15.0 / (2.0 * PI * h.powi(3)) * (-r.powi(3) / (2.0 * h.powi(3)) + r * r / (h * h) + h / (2.0 * r) - 1.0)
            }
        }
    }
}
