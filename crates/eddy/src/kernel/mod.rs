//! Smoothing kernels with their exact 2D and 3D normalisations.
//!
//! Every kernel takes the **support radius** `h` (it vanishes for r ≥ h) and the dimension.
//! Constants are precomputed in the constructor.

mod muller2003;
mod pair;
mod spline;

pub use muller2003::{Poly6, Spiky, Viscosity};
pub(crate) use pair::with_kernel_pair;
pub use pair::{AnyKernel, KernelChoice, KernelPair, MullerPair};
pub use spline::{CubicSpline, WendlandC2};

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vector::Vector;
    use glam::{Vec2, Vec3A};
    use std::f64::consts::PI;

    /// Midpoint-rule integral of `w` over the cube [−h, h]^D, on `n` cells per axis.
    fn integrate<V: Vector>(h: f32, n: usize, w: impl Fn(V) -> f32) -> f64 {
        let step = 2.0 * h as f64 / n as f64;
        let coord = |k: usize| (-(h as f64) + (k as f64 + 0.5) * step) as f32;
        let mut sum = 0.0f64;
        let nz = if V::DIM == 3 { n } else { 1 };
        for k in 0..nz {
            for j in 0..n {
                for i in 0..n {
                    let p = V::from_fn(|a| match a {
                        0 => coord(i),
                        1 => coord(j),
                        _ => coord(k),
                    });
                    sum += w(p) as f64;
                }
            }
        }
        sum * step.powi(V::DIM as i32)
    }

    /// Radial integral ∫₀ʰ w(r) S_D(r) dr (S = 2πr or 4πr²) with the midpoint rule, for kernels
    /// that are singular at r = 0.
    fn integrate_radial(dim: usize, h: f32, n: usize, w: impl Fn(f32) -> f32) -> f64 {
        let dr = h as f64 / n as f64;
        (0..n)
            .map(|k| {
                let r = (k as f64 + 0.5) * dr;
                let shell = if dim == 2 { 2.0 * PI * r } else { 4.0 * PI * r * r };
                w(r as f32) as f64 * shell * dr
            })
            .sum()
    }

    fn check_unit_integral<V: Vector>(h: f32) {
        let n = if V::DIM == 2 { 400 } else { 120 };
        let d = V::DIM;
        let poly6 = Poly6::new(h, d);
        let spiky = Spiky::new(h, d);
        let cubic = CubicSpline::new(h, d);
        let wendland = WendlandC2::new(h, d);
        let viscosity = Viscosity::new(h, d);
        let cases: [(&str, f64); 5] = [
            ("poly6", integrate::<V>(h, n, |p| poly6.value_r2(p.length_squared()))),
            ("spiky", integrate::<V>(h, n, |p| spiky.value(p.length()))),
            ("cubic", integrate::<V>(h, n, |p| cubic.value(p.length()))),
            ("wendland", integrate::<V>(h, n, |p| wendland.value(p.length()))),
            ("viscosity", integrate_radial(d, h, 200_000, |r| viscosity.value(r))),
        ];
        for (name, integral) in cases {
            assert!((integral - 1.0).abs() < 1e-3, "{name} in {d}D with h = {h} integrates to {integral}, not 1");
        }
    }

    #[test]
    fn kernels_integrate_to_one() {
        for h in [1.0, 0.05] {
            check_unit_integral::<Vec2>(h);
            check_unit_integral::<Vec3A>(h);
        }
    }

    #[test]
    fn normalisation_constants_match_the_paper() {
        let pi = std::f32::consts::PI;
        let close = |a: f32, b: f32| (a - b).abs() <= 1e-6 * b.abs();
        assert!(close(Poly6::new(1.0, 3).coefficient, 315.0 / (64.0 * pi)));
        assert!(close(Poly6::new(1.0, 2).coefficient, 4.0 / pi));
        assert!(close(Spiky::new(1.0, 3).derivative(0.0), -45.0 / pi));
        assert!(close(Spiky::new(1.0, 2).derivative(0.0), -30.0 / pi));
        assert!(close(Viscosity::new(1.0, 3).laplacian(0.0), 45.0 / pi));
        assert!(close(Viscosity::new(1.0, 2).laplacian(0.0), 40.0 / pi));
        // Scaling with h: poly6 ~ h^-9 (3D), h^-8 (2D).
        assert!(close(Poly6::new(0.5, 3).coefficient, 315.0 / (64.0 * pi) * 512.0));
        assert!(close(Poly6::new(0.5, 2).coefficient, 4.0 / pi * 256.0));
    }

    /// Sample points strictly inside the support, away from r = 0 and r = h.
    fn sample_points<V: Vector>(h: f32) -> Vec<V> {
        let mut points = Vec::new();
        for k in 0..40 {
            let t = k as f32;
            let dir = V::from_fn(|a| ((t + 1.0) * (a as f32 + 1.3) * 0.77).sin());
            let dir = dir / dir.length();
            let r = h * (0.15 + 0.8 * (k as f32 / 40.0));
            points.push(dir * r);
        }
        points
    }

    fn unit<V: Vector>(axis: usize) -> V {
        V::from_fn(|a| if a == axis { 1.0 } else { 0.0 })
    }

    fn check_gradients<V: Vector>(h: f32) {
        let d = V::DIM;
        let poly6 = Poly6::new(h, d);
        let spiky = Spiky::new(h, d);
        let cubic = CubicSpline::new(h, d);
        let wendland = WendlandC2::new(h, d);
        let eps = 1e-3 * h;
        type Pair<'a, V> = (&'a str, Box<dyn Fn(V) -> f32 + 'a>, Box<dyn Fn(V) -> V + 'a>);
        let kernels: Vec<Pair<V>> = vec![
            ("poly6", Box::new(|p: V| poly6.value_r2(p.length_squared())), Box::new(|p: V| poly6.gradient(p))),
            ("spiky", Box::new(|p: V| spiky.value(p.length())), Box::new(|p: V| spiky.gradient(p, p.length()))),
            ("cubic", Box::new(|p: V| cubic.value(p.length())), Box::new(|p: V| cubic.gradient(p, p.length()))),
            (
                "wendland",
                Box::new(|p: V| wendland.value(p.length())),
                Box::new(|p: V| wendland.gradient(p, p.length())),
            ),
        ];
        for (name, value, gradient) in &kernels {
            let scale =
                (0..200).map(|k| gradient(unit::<V>(0) * (h * k as f32 / 200.0)).length()).fold(0.0f32, f32::max);
            for p in sample_points::<V>(h) {
                let g = gradient(p);
                for axis in 0..d {
                    let e = unit::<V>(axis) * eps;
                    let fd = (value(p + e) - value(p - e)) / (2.0 * eps);
                    assert!(
                        (fd - g.get(axis)).abs() < 2e-3 * scale,
                        "{name} {d}D gradient at {p:?} axis {axis}: analytic {} vs FD {fd}",
                        g.get(axis)
                    );
                }
            }
            assert_eq!(gradient(V::ZERO), V::ZERO, "{name} {d}D gradient at r = 0");
            for r in [h, 1.01 * h, 2.0 * h] {
                let p = unit::<V>(d - 1) * r;
                assert_eq!(value(p), 0.0, "{name} {d}D value at r = {r}");
                assert_eq!(gradient(p), V::ZERO, "{name} {d}D gradient at r = {r}");
            }
        }
    }

    #[test]
    fn kernel_pairs_agree_with_their_kernels() {
        for dim in [2, 3] {
            let h = 0.3;
            for choice in [KernelChoice::Muller2003, KernelChoice::CubicSpline, KernelChoice::WendlandC2] {
                with_kernel_pair!(choice, h, dim, |k| {
                    for step in 1..30 {
                        let r = h * step as f32 / 30.0;
                        let e = 1e-3 * h;
                        let fd = (k.density((r + e) * (r + e)) - k.density((r - e) * (r - e))) / (2.0 * e);
                        let g = k.gradient_factor(r, 1.0 / r) * r;
                        let scale = k.density(0.0) / h;
                        if choice == KernelChoice::Muller2003 {
                            // Spiky, not the poly6 derivative: only the sign agrees.
                            assert!(g <= 0.0 && fd <= 1e-3 * scale);
                        } else {
                            assert!((fd - g).abs() < 5e-3 * scale, "{choice:?} {dim}D r = {r}: {fd} vs {g}");
                        }
                    }
                    assert!(k.gradient_factor(0.0, 1e9).is_finite());
                    assert!((k.value(0.5 * h) - k.density(0.25 * h * h)).abs() <= 1e-6 * k.density(0.0));
                    assert_eq!(k.density(h * h * 1.0001), 0.0);
                });
            }
        }
    }

    #[test]
    fn gradients_match_finite_differences() {
        for h in [1.0, 0.1] {
            check_gradients::<Vec2>(h);
            check_gradients::<Vec3A>(h);
        }
    }

    fn check_viscosity_laplacian<V: Vector>(h: f32) {
        let kernel = Viscosity::new(h, V::DIM);
        let w = |p: V| kernel.value(p.length()) as f64;
        let eps = 1e-2 * h;
        for p in sample_points::<V>(h) {
            if p.length() < 0.3 * h {
                continue;
            }
            let mut fd = 0.0;
            for axis in 0..V::DIM {
                let e = unit::<V>(axis) * eps;
                fd += (w(p + e) - 2.0 * w(p) + w(p - e)) / (eps as f64).powi(2);
            }
            let analytic = kernel.laplacian(p.length()) as f64;
            let scale = kernel.laplacian(0.0) as f64;
            assert!(
                (fd - analytic).abs() < 1e-2 * scale,
                "viscosity {}D Laplacian at r = {}: analytic {analytic} vs FD {fd}",
                V::DIM,
                p.length()
            );
        }
        for r in [h, 1.5 * h] {
            assert_eq!(kernel.laplacian(r), 0.0);
            assert_eq!(kernel.value(r), 0.0);
        }
    }

    #[test]
    fn viscosity_laplacian_matches_finite_differences() {
        for h in [1.0, 0.2] {
            check_viscosity_laplacian::<Vec2>(h);
            check_viscosity_laplacian::<Vec3A>(h);
        }
    }
}
