//! 3D frames, drawn offline: a perspective camera chosen from the domain (in front, to the
//! right and above, the whole domain in view), a depth buffer, and Blinn–Phong shading under a
//! fixed light. The floor (checkered) and the two far walls give depth cues; the fluid is the
//! marching-cubes surface of the colour field, or its particles as shaded spheres coloured with
//! viridis; obstacles are their boundary particles in grey.

use eddy::io::particles::ParticleFrame;
use eddy::surface::marching_cubes::{surface, Mesh};
use eddy::surface::{color_field, SurfaceOptions};

use crate::{legend, to_rgb, viridis, FrameStyle, Geometry, Image};

type V3 = [f32; 3];

fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
fn scale(a: V3, s: f32) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}
fn dot(a: V3, b: V3) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: V3, b: V3) -> V3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}
fn normalize(a: V3) -> V3 {
    let l = dot(a, a).sqrt();
    if l > 0.0 {
        scale(a, 1.0 / l)
    } else {
        a
    }
}

/// The background colour.
pub const BACKGROUND: [u8; 3] = [235, 238, 242];
/// The colour of the rigid bodies.
pub const BODY: V3 = [200.0, 125.0, 60.0];
/// The colour of the water surface.
pub const WATER: V3 = [40.0, 115.0, 195.0];

/// A pinhole camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Eye position.
    pub eye: V3,
    forward: V3,
    right: V3,
    up: V3,
    focal: f32,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
}

impl Camera {
    /// Looks at the centre of `lo..hi` from in front (+z), to the right (+x) and above (+y), far
    /// enough for the domain's bounding sphere to fit a 40° field of view; the image is 4:3.
    pub fn for_domain(lo: V3, hi: V3, width: u32) -> Self {
        let center = scale(add(lo, hi), 0.5);
        let radius = 0.5 * dot(sub(hi, lo), sub(hi, lo)).sqrt();
        let fov = 40f32.to_radians();
        let direction = normalize([0.45, 0.55, 1.0]);
        let eye = add(center, scale(direction, 0.95 * radius / (0.5 * fov).sin()));
        Self::looking_at(eye, center, fov, width, (width * 3 / 4).max(1))
    }

    /// A camera at `eye` looking at `target` with vertical field of view `fov` (radians).
    pub fn looking_at(eye: V3, target: V3, fov: f32, width: u32, height: u32) -> Self {
        let forward = normalize(sub(target, eye));
        let right = normalize(cross(forward, [0.0, 1.0, 0.0]));
        let up = cross(right, forward);
        let focal = 0.5 * height as f32 / (0.5 * fov).tan();
        Self { eye, forward, right, up, focal, width, height }
    }

    /// Pixel position and depth (distance along the view direction) of `p`; `None` behind the
    /// camera.
    pub fn project(&self, p: V3) -> Option<(f32, f32, f32)> {
        let d = sub(p, self.eye);
        let z = dot(d, self.forward);
        if z <= 1e-4 {
            return None;
        }
        let x = 0.5 * self.width as f32 + self.focal * dot(d, self.right) / z;
        let y = 0.5 * self.height as f32 - self.focal * dot(d, self.up) / z;
        Some((x, y, z))
    }
}

/// An image with a depth buffer.
struct Canvas {
    image: Image,
    depth: Vec<f32>,
}

/// The fixed light (towards the light) and the shading.
const LIGHT: V3 = [-0.35, 0.85, 0.4];

fn shade(base: V3, normal: V3, view: V3, shininess: f32, specular: f32) -> [u8; 3] {
    let l = normalize(LIGHT);
    let n = normalize(normal);
    let diffuse = dot(n, l).max(0.0);
    let h = normalize(add(l, view));
    let spec = specular * dot(n, h).max(0.0).powf(shininess);
    to_rgb([0, 1, 2].map(|a| base[a] * (0.35 + 0.65 * diffuse) + 255.0 * spec))
}

impl Canvas {
    /// Rasterises a triangle with per-vertex normals and a colour function of the barycentric
    /// position; depth is interpolated as 1/z (perspective-correct).
    fn triangle(&mut self, camera: &Camera, p: [V3; 3], n: [V3; 3], color: &dyn Fn(V3, V3) -> [u8; 3]) {
        let Some(a) = camera.project(p[0]) else { return };
        let Some(b) = camera.project(p[1]) else { return };
        let Some(c) = camera.project(p[2]) else { return };
        let area = (b.0 - a.0) * (c.1 - a.1) - (b.1 - a.1) * (c.0 - a.0);
        if area.abs() < 1e-9 {
            return;
        }
        let (w, h) = (camera.width as i64, camera.height as i64);
        let x0 = (a.0.min(b.0).min(c.0).floor() as i64).max(0);
        let x1 = (a.0.max(b.0).max(c.0).ceil() as i64).min(w - 1);
        let y0 = (a.1.min(b.1).min(c.1).floor() as i64).max(0);
        let y1 = (a.1.max(b.1).max(c.1).ceil() as i64).min(h - 1);
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (px, py) = (x as f32 + 0.5, y as f32 + 0.5);
                let wa = ((b.0 - px) * (c.1 - py) - (b.1 - py) * (c.0 - px)) / area;
                let wb = ((c.0 - px) * (a.1 - py) - (c.1 - py) * (a.0 - px)) / area;
                let wc = 1.0 - wa - wb;
                if wa < 0.0 || wb < 0.0 || wc < 0.0 {
                    continue;
                }
                // Perspective-correct weights.
                let (qa, qb, qc) = (wa / a.2, wb / b.2, wc / c.2);
                let inv = qa + qb + qc;
                let z = 1.0 / inv;
                let k = (y * w + x) as usize;
                if z >= self.depth[k] {
                    continue;
                }
                self.depth[k] = z;
                let (ua, ub, uc) = (qa * z, qb * z, qc * z);
                let position = add(add(scale(p[0], ua), scale(p[1], ub)), scale(p[2], uc));
                let normal = add(add(scale(n[0], ua), scale(n[1], ub)), scale(n[2], uc));
                let c = color(position, normal);
                self.image.pixels[3 * k..3 * k + 3].copy_from_slice(&c);
            }
        }
    }

    /// A shaded sphere of radius `r` (m) at `center`, depth-tested per pixel.
    fn sphere(&mut self, camera: &Camera, center: V3, r: f32, base: V3) {
        let Some((cx, cy, cz)) = camera.project(center) else { return };
        let radius = camera.focal * r / cz;
        let reach = radius.ceil() as i64 + 1;
        let (w, h) = (camera.width as i64, camera.height as i64);
        let (ix, iy) = (cx.floor() as i64, cy.floor() as i64);
        for y in (iy - reach).max(0)..=(iy + reach).min(h - 1) {
            for x in (ix - reach).max(0)..=(ix + reach).min(w - 1) {
                let (dx, dy) = ((x as f32 + 0.5 - cx) / radius.max(0.5), (y as f32 + 0.5 - cy) / radius.max(0.5));
                let d2 = dx * dx + dy * dy;
                if d2 > 1.0 {
                    continue;
                }
                let bulge = (1.0 - d2).sqrt();
                let z = cz - r * bulge;
                let k = (y * w + x) as usize;
                if z >= self.depth[k] {
                    continue;
                }
                self.depth[k] = z;
                let normal = add(add(scale(camera.right, dx), scale(camera.up, -dy)), scale(camera.forward, -bulge));
                let c = shade(base, normal, scale(camera.forward, -1.0), 24.0, 0.25);
                self.image.pixels[3 * k..3 * k + 3].copy_from_slice(&c);
            }
        }
    }
}

/// The fluid's surface in 3D: the colour field's iso-surface on a grid of `options.grid_ratio`
/// particle spacings.
pub fn surface_of(frame: &ParticleFrame, geometry: &Geometry, options: SurfaceOptions) -> Mesh {
    let volumes: Vec<f32> = frame.density.iter().map(|&rho| geometry.mass / rho.max(1e-6)).collect();
    let grid =
        color_field(&frame.position, &volumes, 3, geometry.support_radius, options.grid_ratio * geometry.spacing);
    surface(&grid, options.iso)
}

/// Draws the floor (checkered) and the far walls.
fn room(canvas: &mut Canvas, camera: &Camera, lo: V3, hi: V3) {
    let size = sub(hi, lo);
    let tile = 0.1 * size[0].max(size[2]).max(size[1]);
    let floor = |p: V3, _n: V3| {
        let (i, k) = (((p[0] - lo[0]) / tile).floor() as i64, ((p[2] - lo[2]) / tile).floor() as i64);
        let base = if (i + k) % 2 == 0 { [205.0, 205.0, 210.0] } else { [175.0, 175.0, 182.0] };
        shade(base, [0.0, 1.0, 0.0], [0.0, 1.0, 0.0], 1.0, 0.0)
    };
    // Walls face away from the light; lit from the camera side instead, they stay light.
    let wall = |_p: V3, n: V3| shade([215.0, 212.0, 205.0], add(n, [0.0, 1.2, 0.0]), n, 1.0, 0.0);
    let quad = |canvas: &mut Canvas, c: [V3; 4], n: V3, color: &dyn Fn(V3, V3) -> [u8; 3]| {
        // Split into small pieces so that the perspective stays right near the camera.
        let pieces = 8;
        for u in 0..pieces {
            for v in 0..pieces {
                let at = |s: f32, t: f32| {
                    let bottom = add(c[0], scale(sub(c[1], c[0]), s));
                    let top = add(c[3], scale(sub(c[2], c[3]), s));
                    add(bottom, scale(sub(top, bottom), t))
                };
                let (s0, s1) = (u as f32 / pieces as f32, (u + 1) as f32 / pieces as f32);
                let (t0, t1) = (v as f32 / pieces as f32, (v + 1) as f32 / pieces as f32);
                let (a, b, cc, d) = (at(s0, t0), at(s1, t0), at(s1, t1), at(s0, t1));
                canvas.triangle(camera, [a, b, cc], [n; 3], color);
                canvas.triangle(camera, [a, cc, d], [n; 3], color);
            }
        }
    };
    quad(
        canvas,
        [[lo[0], lo[1], lo[2]], [hi[0], lo[1], lo[2]], [hi[0], lo[1], hi[2]], [lo[0], lo[1], hi[2]]],
        [0.0, 1.0, 0.0],
        &floor,
    );
    quad(
        canvas,
        [[lo[0], lo[1], lo[2]], [hi[0], lo[1], lo[2]], [hi[0], hi[1], lo[2]], [lo[0], hi[1], lo[2]]],
        [0.0, 0.0, 1.0],
        &wall,
    );
    quad(
        canvas,
        [[lo[0], lo[1], lo[2]], [lo[0], lo[1], hi[2]], [lo[0], hi[1], hi[2]], [lo[0], hi[1], lo[2]]],
        [1.0, 0.0, 0.0],
        &wall,
    );
}

/// Draws a 3D frame.
pub fn render(frame: &ParticleFrame, geometry: &Geometry, style: &FrameStyle) -> Image {
    let camera = Camera::for_domain(geometry.lo, geometry.hi, style.width);
    let mut canvas = Canvas {
        image: Image::new(camera.width, camera.height, BACKGROUND),
        depth: vec![f32::INFINITY; (camera.width * camera.height) as usize],
    };
    room(&mut canvas, &camera, geometry.lo, geometry.hi);
    let inside = |p: &V3| (0..3).all(|a| p[a] >= geometry.lo[a] && p[a] <= geometry.hi[a]);
    for p in geometry.solids.iter().filter(|p| inside(p)) {
        canvas.sphere(&camera, *p, 0.6 * geometry.spacing, [150.0, 150.0, 158.0]);
    }
    for p in geometry.bodies.iter().filter(|p| inside(p)) {
        canvas.sphere(&camera, *p, 0.6 * geometry.spacing, BODY);
    }
    if style.surface {
        let mesh = surface_of(frame, geometry, style.surface_options);
        let eye = camera.eye;
        let color = |p: V3, n: V3| shade(WATER, n, normalize(sub(eye, p)), 48.0, 0.35);
        for t in &mesh.triangles {
            let p = t.map(|i| mesh.positions[i as usize]);
            let n = t.map(|i| mesh.normals[i as usize]);
            canvas.triangle(&camera, p, n, &color);
        }
    } else {
        let (lo, hi) = style.range;
        let span = (hi - lo).max(1e-12);
        for i in 0..frame.len() {
            let base = viridis((style.color_by.value(frame, i) - lo) / span);
            canvas.sphere(&camera, frame.position[i], 0.5 * geometry.spacing, base);
        }
    }
    let mut image = canvas.image;
    if style.legend {
        let text_scale = if style.width >= 600 { 2 } else { 1 };
        if !style.surface {
            legend(
                &mut image,
                style.width as i64 - 8 * text_scale,
                8 * text_scale,
                style.range,
                style.color_by.label(),
            );
        }
        image.text(8 * text_scale, 8 * text_scale, &format!("t = {:.3} s", frame.time), text_scale, [30, 30, 30]);
    }
    image
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ColorBy;

    fn ball() -> (ParticleFrame, Geometry) {
        let dx = 0.02;
        let mut position = Vec::new();
        for k in 0..50 {
            for j in 0..50 {
                for i in 0..50 {
                    let p = [(i as f32 + 0.5) * dx, (j as f32 + 0.5) * dx, (k as f32 + 0.5) * dx];
                    if dot(sub(p, [0.5; 3]), sub(p, [0.5; 3])) < 0.25 * 0.25 {
                        position.push(p);
                    }
                }
            }
        }
        let n = position.len();
        let frame = ParticleFrame {
            dimension: 3,
            time: 0.0,
            position,
            velocity: vec![[0.0; 3]; n],
            density: vec![1000.0; n],
            pressure: vec![0.0; n],
        };
        let (sum, _) = eddy::params::lattice_kernel_sum(eddy::kernel::KernelChoice::CubicSpline, 3, dx, 2.0 * dx);
        let geometry = Geometry {
            lo: [0.0; 3],
            hi: [1.0; 3],
            spacing: dx,
            support_radius: 2.0 * dx,
            mass: (1000.0 / sum) as f32,
            solids: Vec::new(),
            bodies: Vec::new(),
            emitters: Vec::new(),
            open: [[false; 2]; 3],
        };
        (frame, geometry)
    }

    /// Pixels whose colour is bluish (water), counted.
    fn water_pixels(image: &Image) -> usize {
        image.pixels.chunks(3).filter(|p| p[2] as i32 > p[0] as i32 + 40).count()
    }

    #[test]
    fn the_ball_covers_its_projected_disc() {
        let (frame, geometry) = ball();
        let style = FrameStyle {
            width: 320,
            color_by: ColorBy::Speed,
            range: (0.0, 1.0),
            surface: true,
            legend: false,
            surface_options: SurfaceOptions::default(),
        };
        let image = render(&frame, &geometry, &style);
        let camera = Camera::for_domain(geometry.lo, geometry.hi, 320);
        // The projected disc of a ball of radius R at distance d: radius f·R/√(d² − R²).
        let (_, _, d) = camera.project([0.5; 3]).unwrap();
        let r = 0.25;
        let expected = std::f32::consts::PI * (camera.focal * r / (d * d - r * r).sqrt()).powi(2);
        let water = water_pixels(&image) as f32;
        assert!((water / expected - 1.0).abs() < 0.05, "{water} vs {expected}");
        // The image corners show the room or the background, not water.
        assert!(image.get(0, 0)[2] as i32 <= image.get(0, 0)[0] as i32 + 40);
        // Spheres instead of the surface cover about the same disc.
        let spheres = render(&frame, &geometry, &FrameStyle { surface: false, ..style });
        // viridis(0) shaded keeps blue well above green; the room and background are grey.
        let colored = spheres.pixels.chunks(3).filter(|p| p[2] as i32 > p[1] as i32 + 15).count() as f32;
        assert!(colored / expected > 0.9 && colored / expected < 1.1, "{colored} vs {expected}");
    }
}
