//! The one generic axis of the crate: the dimension.
//!
//! Every algorithm is written once over [`Vector`], which is implemented for
//! [`glam::Vec2`] (2D) and [`glam::Vec3A`] (3D, 16-byte aligned SIMD). Constants that depend on
//! the dimension (kernel normalisation, lattice volume) are chosen from [`Vector::DIM`].

use std::fmt::Debug;
use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub, SubAssign};

use glam::{Vec2, Vec3A};

/// A 2D or 3D vector of `f32`.
pub trait Vector:
    Copy
    + Debug
    + Default
    + PartialEq
    + Send
    + Sync
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<f32, Output = Self>
    + Div<f32, Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + 'static
{
    /// Number of spatial dimensions, 2 or 3.
    const DIM: usize;
    /// The zero vector.
    const ZERO: Self;

    /// A vector with every component equal to `value`.
    fn splat(value: f32) -> Self;
    /// Builds a vector from its components, `f(0)`, `f(1)` (and `f(2)`).
    fn from_fn(f: impl FnMut(usize) -> f32) -> Self;
    /// The vector of the first `DIM` components of `words` (the others are ignored).
    fn from_padded(words: glam::Vec4) -> Self;
    /// Component `axis` (0 = x, 1 = y, 2 = z).
    fn get(self, axis: usize) -> f32;
    /// Sets component `axis`.
    fn set(&mut self, axis: usize, value: f32);
    /// Dot product.
    fn dot(self, other: Self) -> f32;
    /// Squared Euclidean length.
    #[inline(always)]
    fn length_squared(self) -> f32 {
        self.dot(self)
    }
    /// Euclidean length.
    #[inline(always)]
    fn length(self) -> f32 {
        self.length_squared().sqrt()
    }
    /// Component-wise minimum.
    fn min(self, other: Self) -> Self;
    /// Component-wise maximum.
    fn max(self, other: Self) -> Self;
    /// True when every component is finite.
    fn is_finite(self) -> bool;
    /// The components padded to three with zeros (for output formats).
    fn to_xyz(self) -> [f32; 3];
    /// The nearest periodic image of the difference `self`: `period` is added where a component
    /// is below −`half` and subtracted where it is above `half` (components with period and
    /// half 0 are unchanged). Branch-free.
    fn min_image(self, period: Self, half: Self) -> Self;
    /// The last component: the vertical axis ("up") of scenes (y in 2D, y in 3D).
    #[inline(always)]
    fn up(self) -> f32 {
        self.get(1)
    }
}

impl Vector for Vec2 {
    const DIM: usize = 2;
    const ZERO: Self = Vec2::ZERO;

    #[inline(always)]
    fn splat(value: f32) -> Self {
        Vec2::splat(value)
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f32) -> Self {
        Vec2::new(f(0), f(1))
    }
    #[inline(always)]
    fn from_padded(words: glam::Vec4) -> Self {
        words.truncate().truncate()
    }
    #[inline(always)]
    fn get(self, axis: usize) -> f32 {
        self[axis]
    }
    #[inline(always)]
    fn set(&mut self, axis: usize, value: f32) {
        self[axis] = value;
    }
    #[inline(always)]
    fn dot(self, other: Self) -> f32 {
        Vec2::dot(self, other)
    }
    #[inline(always)]
    fn min(self, other: Self) -> Self {
        Vec2::min(self, other)
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        Vec2::max(self, other)
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        Vec2::is_finite(self)
    }
    #[inline(always)]
    fn to_xyz(self) -> [f32; 3] {
        [self.x, self.y, 0.0]
    }
    #[inline(always)]
    fn min_image(self, period: Self, half: Self) -> Self {
        self - Vec2::select(self.cmpgt(half), period, Vec2::ZERO) + Vec2::select(self.cmplt(-half), period, Vec2::ZERO)
    }
}

impl Vector for Vec3A {
    const DIM: usize = 3;
    const ZERO: Self = Vec3A::ZERO;

    #[inline(always)]
    fn splat(value: f32) -> Self {
        Vec3A::splat(value)
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f32) -> Self {
        Vec3A::new(f(0), f(1), f(2))
    }
    #[inline(always)]
    fn from_padded(words: glam::Vec4) -> Self {
        // The fourth lane cleared, whatever its bits (one `and`).
        Vec3A::from_vec4(glam::Vec4::select(glam::BVec4A::new(true, true, true, false), words, glam::Vec4::ZERO))
    }
    #[inline(always)]
    fn get(self, axis: usize) -> f32 {
        self[axis]
    }
    #[inline(always)]
    fn set(&mut self, axis: usize, value: f32) {
        self[axis] = value;
    }
    #[inline(always)]
    fn dot(self, other: Self) -> f32 {
        Vec3A::dot(self, other)
    }
    #[inline(always)]
    fn min(self, other: Self) -> Self {
        Vec3A::min(self, other)
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        Vec3A::max(self, other)
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        Vec3A::is_finite(self)
    }
    #[inline(always)]
    fn to_xyz(self) -> [f32; 3] {
        [self.x, self.y, self.z]
    }
    #[inline(always)]
    fn min_image(self, period: Self, half: Self) -> Self {
        self - Vec3A::select(self.cmpgt(half), period, Vec3A::ZERO)
            + Vec3A::select(self.cmplt(-half), period, Vec3A::ZERO)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn roundtrip<V: Vector>() {
        let v = V::from_fn(|a| a as f32 + 1.0);
        for a in 0..V::DIM {
            assert_eq!(v.get(a), a as f32 + 1.0);
        }
        let mut w = v;
        w.set(0, -5.0);
        assert_eq!(w.get(0), -5.0);
        assert_eq!(v.dot(V::splat(1.0)), (1..=V::DIM).sum::<usize>() as f32);
        assert_eq!(v.to_xyz()[V::DIM - 1], V::DIM as f32);
        // The lanes past DIM are ignored, even NaN ones.
        let padded = V::from_padded(glam::Vec4::new(1.0, 2.0, if V::DIM == 3 { 3.0 } else { f32::NAN }, f32::NAN));
        assert_eq!(padded, v);
        assert_eq!(padded.dot(V::splat(1.0)), v.dot(V::splat(1.0)));
    }

    #[test]
    fn components_2d_and_3d() {
        roundtrip::<Vec2>();
        roundtrip::<Vec3A>();
    }
}
