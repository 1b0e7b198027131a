//! The bodies' surfaces, for the `mesh` output: each body's shape as the faces of a
//! [`SolidMesh`] in its frame (a box's 12 triangles or 4 edges, a sphere's latitude–longitude
//! triangles or a 64-gon, a mesh's own faces), mapped by its pose to where it is, and written as
//! Wavefront OBJ (one object per body: triangles in 3D, closed line loops in 2D at z = 0).

use std::io::Write;

use glam::Vec3;

use crate::boundary::Shape;
use crate::solid::SolidMesh;
use crate::vector::Vector;

/// Segments of a disc's outline.
const DISC_SEGMENTS: usize = 64;
/// A sphere's rings from pole to pole, and its meridians.
const SPHERE_RINGS: usize = 16;
const SPHERE_MERIDIANS: usize = 32;

/// The faces of `shape` ([`SolidMesh`]'s convention: 2D segments whose third corner repeats
/// the second, 3D triangles counter-clockwise seen from outside).
pub(crate) fn faces_of<V: Vector>(shape: &Shape<V>) -> Vec<[Vec3; 3]> {
    let xyz = |v: V| Vec3::from_array(v.to_xyz());
    let loop_of = |points: Vec<Vec3>| -> Vec<[Vec3; 3]> {
        (0..points.len()).map(|k| [points[k], points[(k + 1) % points.len()], points[(k + 1) % points.len()]]).collect()
    };
    match shape {
        Shape::Mesh(mesh) => mesh.faces.clone(),
        Shape::Box { lo, hi } if V::DIM == 2 => {
            let (lo, hi) = (xyz(*lo), xyz(*hi));
            loop_of(vec![lo, Vec3::new(hi.x, lo.y, 0.0), hi, Vec3::new(lo.x, hi.y, 0.0)])
        }
        Shape::Box { lo, hi } => {
            let (lo, hi) = (xyz(*lo), xyz(*hi));
            let mut faces = Vec::with_capacity(12);
            for a in 0..3 {
                let (u, v) = ((a + 1) % 3, (a + 2) % 3);
                for high in [false, true] {
                    let corner = |du: bool, dv: bool| {
                        let mut p = if high { hi } else { lo };
                        p[u] = if du { hi[u] } else { lo[u] };
                        p[v] = if dv { hi[v] } else { lo[v] };
                        p
                    };
                    // e_u × e_v = e_a: counter-clockwise in (u, v) faces +a.
                    let mut quad = [corner(false, false), corner(true, false), corner(true, true), corner(false, true)];
                    if !high {
                        quad.reverse();
                    }
                    faces.push([quad[0], quad[1], quad[2]]);
                    faces.push([quad[0], quad[2], quad[3]]);
                }
            }
            faces
        }
        Shape::Sphere { center, radius } if V::DIM == 2 => {
            let c = xyz(*center);
            loop_of(
                (0..DISC_SEGMENTS)
                    .map(|k| {
                        let phi = std::f32::consts::TAU * k as f32 / DISC_SEGMENTS as f32;
                        c + Vec3::new(phi.cos(), phi.sin(), 0.0) * *radius
                    })
                    .collect(),
            )
        }
        Shape::Sphere { center, radius } => {
            let c = xyz(*center);
            let point = |i: usize, j: usize| {
                let theta = std::f32::consts::PI * i as f32 / SPHERE_RINGS as f32;
                let phi = std::f32::consts::TAU * j as f32 / SPHERE_MERIDIANS as f32;
                c + Vec3::new(theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos()) * *radius
            };
            let mut faces = Vec::new();
            for i in 0..SPHERE_RINGS {
                for j in 0..SPHERE_MERIDIANS {
                    // Southwards then eastwards is counter-clockwise seen from outside; the
                    // poles' quads are triangles.
                    let (a, b, c, d) = (point(i, j), point(i + 1, j), point(i + 1, j + 1), point(i, j + 1));
                    if i + 1 < SPHERE_RINGS {
                        faces.push([a, b, c]);
                    }
                    if i > 0 {
                        faces.push([a, c, d]);
                    }
                }
            }
            faces
        }
    }
}

/// Wavefront OBJ of the bodies' surfaces, one object `body_k` each: `f` triangles in 3D, `l`
/// closed loops of segments in 2D (z = 0).
pub fn write_obj(surfaces: &[SolidMesh], out: &mut dyn Write) -> std::io::Result<()> {
    writeln!(out, "# eddy rigid bodies: {} bodies", surfaces.len())?;
    let mut next = 1usize;
    for (k, surface) in surfaces.iter().enumerate() {
        writeln!(out, "o body_{k}")?;
        let corners = if surface.dimension == 2 { 2 } else { 3 };
        for face in &surface.faces {
            for p in &face[..corners] {
                writeln!(out, "v {} {} {}", p.x, p.y, p.z)?;
            }
        }
        for _ in &surface.faces {
            if corners == 2 {
                writeln!(out, "l {} {}", next, next + 1)?;
            } else {
                writeln!(out, "f {} {} {}", next, next + 1, next + 2)?;
            }
            next += corners;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{Vec2, Vec3A};

    fn mesh(dimension: usize, faces: Vec<[Vec3; 3]>) -> SolidMesh {
        SolidMesh { dimension, faces, lo: Vec3::splat(-10.0), hi: Vec3::splat(10.0) }
    }

    /// Enclosed volume (3D, Σ a·(b × c)/6) or area (2D, the shoelace sum).
    fn content(faces: &[[Vec3; 3]], dimension: usize) -> f32 {
        faces
            .iter()
            .map(|[a, b, c]| if dimension == 2 { 0.5 * (a.x * b.y - b.x * a.y) } else { a.dot(b.cross(*c)) / 6.0 })
            .sum()
    }

    #[test]
    fn the_shapes_surfaces_enclose_their_volume_facing_out() {
        let b3 = Shape::Box { lo: Vec3A::new(1.0, 2.0, 3.0), hi: Vec3A::new(1.5, 2.2, 4.0) };
        assert!((content(&faces_of(&b3), 3) - 0.1).abs() < 1e-5);
        let b2 = Shape::Box { lo: Vec2::new(1.0, 2.0), hi: Vec2::new(1.5, 2.2) };
        assert!((content(&faces_of(&b2), 2) - 0.1).abs() < 1e-5);
        let s3 = Shape::Sphere { center: Vec3A::new(0.5, 0.5, 0.5), radius: 0.5 };
        let v = content(&faces_of(&s3), 3);
        let exact = 4.0 / 3.0 * std::f32::consts::PI * 0.125;
        assert!(v > 0.97 * exact && v < exact, "{v} against {exact}");
        let s2 = Shape::Sphere { center: Vec2::new(1.0, 0.0), radius: 0.5 };
        let a = content(&faces_of(&s2), 2);
        assert!(a > 0.99 * std::f32::consts::PI * 0.25 && a < std::f32::consts::PI * 0.25, "{a}");
    }

    #[test]
    fn the_obj_has_an_object_per_body() {
        let square = faces_of(&Shape::Box { lo: Vec2::ZERO, hi: Vec2::ONE });
        let cube = faces_of(&Shape::Box { lo: Vec3A::ZERO, hi: Vec3A::ONE });
        let mut text = Vec::new();
        write_obj(&[mesh(2, square.clone()), mesh(2, square)], &mut text).unwrap();
        let text = String::from_utf8(text).unwrap();
        assert_eq!(text.matches("\no body_").count(), 2);
        assert_eq!(text.lines().filter(|l| l.starts_with("l ")).count(), 8);
        assert!(text.contains("l 15 16"), "{text}");
        let mut text = Vec::new();
        write_obj(&[mesh(3, cube)], &mut text).unwrap();
        let text = String::from_utf8(text).unwrap();
        assert_eq!(text.lines().filter(|l| l.starts_with("f ")).count(), 12);
        assert_eq!(text.lines().filter(|l| l.starts_with("v ")).count(), 36);
    }
}
