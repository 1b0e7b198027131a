//! 2D frames: the domain as it is (x right, y up), walls and obstacles (the boundary
//! particles) in grey, the fluid's particles coloured with viridis, optionally over the filled
//! marching-squares surface, with a legend and the time.

use eddy::io::particles::ParticleFrame;
use eddy::surface::marching_squares::{contour, Contour};
use eddy::surface::{color_field, SurfaceOptions};

use crate::{legend, to_rgb, viridis, FrameStyle, Geometry, Image};

/// The background colour.
pub const BACKGROUND: [u8; 3] = [245, 245, 245];
/// The colour of walls and obstacles.
pub const SOLID: [u8; 3] = [90, 90, 96];
/// The colour of the rigid bodies.
pub const BODY: [u8; 3] = [190, 115, 50];
/// The colour of the emitters' faces.
pub const EMITTER: [u8; 3] = [200, 40, 40];
/// The fill of the reconstructed surface.
pub const SURFACE_FILL: [u8; 3] = [120, 170, 215];

/// Maps metres to pixels.
#[derive(Debug, Clone, Copy)]
pub struct View2d {
    origin: [f32; 2],
    scale: f32,
    height: u32,
}

impl View2d {
    /// The view of `geometry`'s domain (with a margin of 3 %) at `width` pixels.
    pub fn new(geometry: &Geometry, width: u32) -> Self {
        let (lo, hi) = (geometry.lo, geometry.hi);
        let margin = 0.03 * (hi[0] - lo[0]).max(hi[1] - lo[1]);
        let w = hi[0] - lo[0] + 2.0 * margin;
        let h = hi[1] - lo[1] + 2.0 * margin;
        let scale = width as f32 / w;
        Self { origin: [lo[0] - margin, lo[1] - margin], scale, height: ((h * scale).round() as u32).max(1) }
    }

    /// Pixel coordinates (x right, y down) of a point.
    pub fn pixel(&self, p: [f32; 3]) -> (f32, f32) {
        ((p[0] - self.origin[0]) * self.scale, self.height as f32 - (p[1] - self.origin[1]) * self.scale)
    }

    /// Image height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Pixels per metre.
    pub fn scale(&self) -> f32 {
        self.scale
    }
}

/// Fills the inside of `contour` (even-odd rule, so holes stay empty) by scanlines.
pub fn fill_contour(image: &mut Image, view: &View2d, contour: &Contour, color: [u8; 3]) {
    let edges: Vec<((f32, f32), (f32, f32))> = contour
        .polygons
        .iter()
        .flat_map(|p| {
            (0..p.len()).map(move |k| {
                let (a, b) = (p[k], p[(k + 1) % p.len()]);
                (view.pixel([a[0], a[1], 0.0]), view.pixel([b[0], b[1], 0.0]))
            })
        })
        .collect();
    let mut crossings = Vec::new();
    for y in 0..image.height {
        let yc = y as f32 + 0.5;
        crossings.clear();
        for &((x0, y0), (x1, y1)) in &edges {
            if (y0 <= yc) != (y1 <= yc) {
                crossings.push(x0 + (yc - y0) / (y1 - y0) * (x1 - x0));
            }
        }
        crossings.sort_by(f32::total_cmp);
        for pair in crossings.chunks(2) {
            if let [a, b] = *pair {
                let (from, to) = ((a - 0.5).ceil() as i64, (b - 0.5).floor() as i64);
                image.fill_rect(from, y as i64, to + 1, y as i64 + 1, color);
            }
        }
    }
}

/// The fluid's surface in 2D: the colour field's contour at the default iso-level, on a grid of
/// half the particle spacing.
pub fn surface_of(frame: &ParticleFrame, geometry: &Geometry, options: SurfaceOptions) -> Contour {
    let volumes: Vec<f32> = frame.density.iter().map(|&rho| geometry.mass / rho.max(1e-6)).collect();
    let grid =
        color_field(&frame.position, &volumes, 2, geometry.support_radius, options.grid_ratio * geometry.spacing);
    contour(&grid, options.iso)
}

/// Draws a 2D frame.
pub fn render(frame: &ParticleFrame, geometry: &Geometry, style: &FrameStyle) -> Image {
    let view = View2d::new(geometry, style.width);
    let mut image = Image::new(style.width, view.height, BACKGROUND);
    let scale = view.scale;
    // The container's outline, so box walls show even without boundary particles.
    let (l, b) = view.pixel(geometry.lo);
    let (r, t) = view.pixel(geometry.hi);
    let thick = (0.5 * geometry.spacing * scale).max(2.0);
    let (l, r, b, t) = (l.round() as i64, r.round() as i64, b.round() as i64, t.round() as i64);
    let th = thick.round() as i64;
    let open = geometry.open;
    if !open[0][0] {
        image.fill_rect(l - th, t, l, b + th, SOLID);
    }
    if !open[0][1] {
        image.fill_rect(r, t, r + th, b + th, SOLID);
    }
    if !open[1][0] {
        image.fill_rect(l - th, b, r + th, b + th, SOLID);
    }
    if !open[1][1] {
        image.fill_rect(l - th, t - th, r + th, t, SOLID);
    }
    // Discs of radius dx/√2 cover the lattice without gaps.
    let radius = (std::f32::consts::FRAC_1_SQRT_2 * geometry.spacing * scale).max(0.5);
    for (points, color) in [(&geometry.solids, SOLID), (&geometry.bodies, BODY), (&geometry.emitters, EMITTER)] {
        for &p in points {
            let (x, y) = view.pixel(p);
            image.fill_disc(x, y, radius, color);
        }
    }
    let particle_radius = if style.surface {
        fill_contour(&mut image, &view, &surface_of(frame, geometry, style.surface_options), SURFACE_FILL);
        (0.3 * geometry.spacing * scale).max(0.5)
    } else {
        radius
    };
    let (lo, hi) = style.range;
    let span = (hi - lo).max(1e-12);
    for i in 0..frame.len() {
        let value = style.color_by.value(frame, i);
        let (x, y) = view.pixel(frame.position[i]);
        image.fill_disc(x, y, particle_radius, to_rgb(viridis((value - lo) / span)));
    }
    let text_scale = if style.width >= 600 { 2 } else { 1 };
    if style.legend {
        // Inside the container, below its top wall.
        let top = t + 6 * text_scale;
        legend(&mut image, r - 6 * text_scale, top, style.range, style.color_by.label());
        image.text(l + 6 * text_scale, top, &format!("t = {:.3} s", frame.time), text_scale, [30, 30, 30]);
    }
    image
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ColorBy;

    fn block() -> (ParticleFrame, Geometry) {
        // A 1 × 0.5 block of particles at spacing 0.01 in a 1 × 1 domain.
        let dx = 0.01;
        let mut position = Vec::new();
        for j in 0..50 {
            for i in 0..100 {
                position.push([(i as f32 + 0.5) * dx, (j as f32 + 0.5) * dx, 0.0]);
            }
        }
        let n = position.len();
        let frame = ParticleFrame {
            dimension: 2,
            time: 0.0,
            position,
            velocity: vec![[0.0; 3]; n],
            density: vec![1000.0; n],
            pressure: vec![0.0; n],
        };
        let (sum, _) = eddy::params::lattice_kernel_sum(eddy::kernel::KernelChoice::CubicSpline, 2, dx, 2.0 * dx);
        let geometry = Geometry {
            lo: [0.0; 3],
            hi: [1.0, 1.0, 0.0],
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

    fn style(surface: bool) -> FrameStyle {
        FrameStyle {
            width: 400,
            color_by: ColorBy::Speed,
            range: (0.0, 1.0),
            surface,
            legend: false,
            surface_options: SurfaceOptions::default(),
        }
    }

    #[test]
    fn fluid_pixels_cover_the_fluid_area_and_nothing_else() {
        let (frame, geometry) = block();
        let image = render(&frame, &geometry, &style(false));
        let slow = to_rgb(viridis(0.0));
        let fluid = image.pixels.chunks(3).filter(|p| *p == slow).count() as f64;
        let per_metre = 400.0 / 1.06;
        let expected = 0.5 * per_metre * per_metre;
        assert!((fluid / expected - 1.0).abs() < 0.03, "{fluid} vs {expected}");
        // Above the fluid: background.
        assert_eq!(image.get(200, 40), BACKGROUND);
        assert_eq!(image.get(200, (image.height as f32 * 0.25) as u32), BACKGROUND);
    }

    #[test]
    fn the_filled_surface_has_the_fluid_area() {
        let (frame, geometry) = block();
        let contour = surface_of(&frame, &geometry, SurfaceOptions::default());
        assert!((contour.area() / 0.5 - 1.0).abs() < 0.02, "{}", contour.area());
        let image = render(&frame, &geometry, &style(true));
        let covered = image.pixels.chunks(3).filter(|p| *p != BACKGROUND && *p != SOLID).count() as f64;
        let per_metre = 400.0 / 1.06;
        assert!((covered / (0.5 * per_metre * per_metre) - 1.0).abs() < 0.03, "{covered}");
    }
}
