//! Periodic axes: nearest images and wrapping.

use crate::vector::Vector;

/// The periodic axes of a box: the period along each axis, 0 where the axis is not periodic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Periodicity<V: Vector> {
    /// Period per axis (0 = not periodic).
    pub period: V,
    half: V,
    lo: V,
}

impl<V: Vector> Periodicity<V> {
    /// No periodic axis.
    pub fn none() -> Self {
        Self { period: V::ZERO, half: V::ZERO, lo: V::ZERO }
    }

    /// Periodic along the axes marked in `periodic`, with the period of the box `lo..hi`.
    pub fn new(lo: V, hi: V, periodic: [bool; 3]) -> Self {
        let period = V::from_fn(|a| if periodic[a] { hi.get(a) - lo.get(a) } else { 0.0 });
        Self { period, half: period * 0.5, lo }
    }

    /// The box's lower corner: along a periodic axis its period is `lo..lo + period`.
    pub fn lo(&self) -> V {
        self.lo
    }

    /// Whether any axis is periodic.
    pub fn any(&self) -> bool {
        (0..V::DIM).any(|a| self.period.get(a) > 0.0)
    }

    /// Whether axis `a` is periodic.
    pub fn is_periodic(&self, a: usize) -> bool {
        self.period.get(a) > 0.0
    }

    /// `v` with its components along the periodic axes set to zero: a body force such as
    /// gravity drives a periodic flow but gives no hydrostatic gradient along a periodic axis.
    pub fn along_open_axes(&self, v: V) -> V {
        V::from_fn(|a| if self.is_periodic(a) { 0.0 } else { v.get(a) })
    }

    /// The nearest image of a difference of positions (shorter than half a period).
    #[inline(always)]
    pub fn min_image(&self, d: V) -> V {
        d.min_image(self.period, self.half)
    }

    /// |a − b|² between nearest images, summed over the axes in order as [`super::distance_squared`].
    #[inline(always)]
    pub fn distance_squared(&self, a: V, b: V) -> f32 {
        let d = self.min_image(a - b);
        let mut sum = d.get(0) * d.get(0) + d.get(1) * d.get(1);
        if V::DIM == 3 {
            sum += d.get(2) * d.get(2);
        }
        sum
    }

    /// `x` moved by whole periods into the box, along the periodic axes.
    #[inline(always)]
    pub fn wrap(&self, x: V) -> V {
        let mut x = x;
        for a in 0..V::DIM {
            let l = self.period.get(a);
            if l > 0.0 {
                let lo = self.lo.get(a);
                let mut c = x.get(a);
                if c < lo {
                    c += l;
                } else if c >= lo + l {
                    c -= l;
                }
                // Rounding can land exactly on the upper face.
                if c >= lo + l {
                    c = lo;
                }
                x.set(a, c);
            }
        }
        x
    }
}
