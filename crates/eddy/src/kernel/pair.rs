//! The kernel pair a solver uses: one function for density sums, one for the pressure
//! gradient. Chosen once at the top ([`KernelChoice`]) and dispatched statically, so inner
//! loops stay monomorphic.

use super::{CubicSpline, Poly6, Spiky, WendlandC2};

/// Which kernels a solver uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KernelChoice {
    /// Müller 2003: poly6 for density, the spiky gradient for pressure. The two do not belong to
    /// one function, so the pressure force is not the gradient of an energy: with low viscosity
    /// the scheme can feed energy into the fluid (a tank at rest starts to boil: README).
    Muller2003,
    /// The cubic spline for both (Monaghan 1992).
    CubicSpline,
    /// Wendland C2 for both (Wendland 1995; Dehnen & Aly 2012): no pairing instability.
    WendlandC2,
}

/// A density kernel W and the gradient factor (dW/dr)/r used for forces.
pub trait KernelPair: Copy + Send + Sync {
    /// W at squared distance r² (zero outside the support).
    fn density(&self, r2: f32) -> f32;
    /// W at distance r, for sums that already have r.
    fn value(&self, r: f32) -> f32;
    /// (dW/dr)/r at distance r, given `inv_r` = 1/r (finite: the caller passes 1/max(r, ε)),
    /// so that ∇W = factor·(x_i − x_j).
    fn gradient_factor(&self, r: f32, inv_r: f32) -> f32;
}

/// Poly6 density with the spiky gradient.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MullerPair {
    /// Density kernel.
    pub poly6: Poly6,
    /// Gradient kernel.
    pub spiky: Spiky,
}

impl KernelPair for MullerPair {
    #[inline(always)]
    fn density(&self, r2: f32) -> f32 {
        self.poly6.value_r2(r2)
    }
    #[inline(always)]
    fn value(&self, r: f32) -> f32 {
        self.poly6.value_r2(r * r)
    }
    #[inline(always)]
    fn gradient_factor(&self, r: f32, inv_r: f32) -> f32 {
        self.spiky.derivative(r) * inv_r
    }
}

impl KernelPair for CubicSpline {
    #[inline(always)]
    fn density(&self, r2: f32) -> f32 {
        self.value(r2.sqrt())
    }
    #[inline(always)]
    fn value(&self, r: f32) -> f32 {
        CubicSpline::value(self, r)
    }
    #[inline(always)]
    fn gradient_factor(&self, r: f32, inv_r: f32) -> f32 {
        self.derivative(r) * inv_r
    }
}

impl KernelPair for WendlandC2 {
    #[inline(always)]
    fn density(&self, r2: f32) -> f32 {
        self.value(r2.sqrt())
    }
    #[inline(always)]
    fn value(&self, r: f32) -> f32 {
        WendlandC2::value(self, r)
    }
    #[inline(always)]
    fn gradient_factor(&self, r: f32, _inv_r: f32) -> f32 {
        // dW/dr / r = −20σ(1 − q)³/h², finite at r = 0.
        let s = (1.0 - r * self.inv_h).max(0.0);
        -20.0 * self.sigma * s * s * s * self.inv_h * self.inv_h
    }
}

/// Calls `f` with the kernel pair `choice` for support radius `h` in `dim` dimensions: the one
/// place a [`KernelChoice`] turns into a concrete kernel type, so that the passes inside are
/// monomorphic.
macro_rules! with_kernel_pair {
    ($choice:expr, $h:expr, $dim:expr, |$k:ident| $body:expr) => {
        match $choice {
            $crate::kernel::KernelChoice::Muller2003 => {
                let $k = $crate::kernel::MullerPair {
                    poly6: $crate::kernel::Poly6::new($h, $dim),
                    spiky: $crate::kernel::Spiky::new($h, $dim),
                };
                $body
            }
            $crate::kernel::KernelChoice::CubicSpline => {
                let $k = $crate::kernel::CubicSpline::new($h, $dim);
                $body
            }
            $crate::kernel::KernelChoice::WendlandC2 => {
                let $k = $crate::kernel::WendlandC2::new($h, $dim);
                $body
            }
        }
    };
}

pub(crate) use with_kernel_pair;

/// A kernel pair chosen at run time, for code outside the hot loops (analysis, validation): each
/// call matches on the choice. The passes use [`with_kernel_pair`] instead, which makes them
/// monomorphic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AnyKernel {
    /// Poly6 density with the spiky gradient.
    Muller2003(MullerPair),
    /// The cubic spline.
    CubicSpline(CubicSpline),
    /// Wendland C2.
    WendlandC2(WendlandC2),
}

impl KernelChoice {
    /// The kernel pair for support radius `h` in `dimension` dimensions.
    pub fn kernel(self, h: f32, dimension: usize) -> AnyKernel {
        match self {
            Self::Muller2003 => {
                AnyKernel::Muller2003(MullerPair { poly6: Poly6::new(h, dimension), spiky: Spiky::new(h, dimension) })
            }
            Self::CubicSpline => AnyKernel::CubicSpline(CubicSpline::new(h, dimension)),
            Self::WendlandC2 => AnyKernel::WendlandC2(WendlandC2::new(h, dimension)),
        }
    }
}

impl KernelPair for AnyKernel {
    fn density(&self, r2: f32) -> f32 {
        match self {
            Self::Muller2003(k) => k.density(r2),
            Self::CubicSpline(k) => KernelPair::density(k, r2),
            Self::WendlandC2(k) => KernelPair::density(k, r2),
        }
    }
    fn value(&self, r: f32) -> f32 {
        match self {
            Self::Muller2003(k) => k.value(r),
            Self::CubicSpline(k) => KernelPair::value(k, r),
            Self::WendlandC2(k) => KernelPair::value(k, r),
        }
    }
    fn gradient_factor(&self, r: f32, inv_r: f32) -> f32 {
        match self {
            Self::Muller2003(k) => k.gradient_factor(r, inv_r),
            Self::CubicSpline(k) => k.gradient_factor(r, inv_r),
            Self::WendlandC2(k) => k.gradient_factor(r, inv_r),
        }
    }
}
