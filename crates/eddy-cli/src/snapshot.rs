//! PNG snapshots of the particles, coloured by speed with the viridis colour map: in 2D the
//! domain seen as it is, in 3D a front view (x right, y up) with nearer particles drawn over
//! farther ones and shaded by depth. Drawn on the CPU, no window or GPU.

use std::io::Write;

use eddy::io::particles::ParticleFrame;

/// Viridis at nine evenly spaced points (matplotlib's table).
const VIRIDIS: [[f32; 3]; 9] = [
    [68.0, 1.0, 84.0],
    [71.0, 44.0, 122.0],
    [59.0, 81.0, 139.0],
    [44.0, 113.0, 142.0],
    [33.0, 144.0, 141.0],
    [39.0, 173.0, 129.0],
    [92.0, 200.0, 99.0],
    [170.0, 220.0, 50.0],
    [253.0, 231.0, 37.0],
];

/// Viridis at `t` in [0, 1].
pub fn viridis(t: f32) -> [f32; 3] {
    let x = t.clamp(0.0, 1.0) * (VIRIDIS.len() - 1) as f32;
    let i = (x.floor() as usize).min(VIRIDIS.len() - 2);
    let f = x - i as f32;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2])]
}

/// What to draw besides the particles.
pub struct View {
    /// Lower corner of the domain (x, y, z).
    pub lo: [f32; 3],
    /// Upper corner of the domain.
    pub hi: [f32; 3],
    /// Particle spacing (m): sets the drawn particle size.
    pub spacing: f32,
    /// Image width in pixels.
    pub width: u32,
    /// Speed at the top of the colour map (m/s).
    pub max_speed: f32,
    /// Boundary particles to draw as solid (walls, obstacles).
    pub solids: Vec<[f32; 3]>,
}

/// An RGB image.
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Row-major RGB bytes.
    pub pixels: Vec<u8>,
}

impl Image {
    fn fill_rect(&mut self, x0: i64, y0: i64, x1: i64, y1: i64, color: [u8; 3]) {
        for y in y0.max(0)..y1.min(self.height as i64) {
            for x in x0.max(0)..x1.min(self.width as i64) {
                let k = 3 * (y as usize * self.width as usize + x as usize);
                self.pixels[k..k + 3].copy_from_slice(&color);
            }
        }
    }

    /// Writes the image as PNG.
    pub fn write_png(&self, out: &mut dyn Write) -> std::io::Result<()> {
        let mut encoder = png::Encoder::new(out, self.width, self.height);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header().map_err(std::io::Error::other)?;
        writer.write_image_data(&self.pixels).map_err(std::io::Error::other)?;
        writer.finish().map_err(std::io::Error::other)
    }
}

/// Draws the frame.
pub fn render(frame: &ParticleFrame, view: &View) -> Image {
    let margin = 0.03 * (view.hi[0] - view.lo[0]).max(view.hi[1] - view.lo[1]);
    let (x0, y0) = (view.lo[0] - margin, view.lo[1] - margin);
    let (w, h) = (view.hi[0] - view.lo[0] + 2.0 * margin, view.hi[1] - view.lo[1] + 2.0 * margin);
    let scale = view.width as f32 / w;
    let height = ((h * scale).round() as u32).max(1);
    let mut image = Image { width: view.width, height, pixels: vec![245; (view.width * height * 3) as usize] };
    let px = |x: f32| ((x - x0) * scale).round() as i64;
    let py = |y: f32| (height as f32 - (y - y0) * scale).round() as i64;
    // The container: a dark frame one margin thick on the sides and the floor.
    let wall = [90, 90, 96];
    let (l, r, b, t) = (px(view.lo[0]), px(view.hi[0]), py(view.lo[1]), py(view.hi[1]));
    let thick = (margin * scale * 0.5).max(1.0) as i64;
    image.fill_rect(l - thick, t, l, b + thick, wall);
    image.fill_rect(r, t, r + thick, b + thick, wall);
    image.fill_rect(l - thick, b, r + thick, b + thick, wall);
    // Discs of radius dx/√2 cover the lattice without gaps.
    let radius = (std::f32::consts::FRAC_1_SQRT_2 * view.spacing * scale).max(0.5);
    let reach = radius.ceil() as i64;
    let disc = |image: &mut Image, p: [f32; 3], color: [u8; 3]| {
        let (cx, cy) = ((p[0] - x0) * scale, height as f32 - (p[1] - y0) * scale);
        for y in (cy as i64 - reach)..=(cy as i64 + reach) {
            for x in (cx as i64 - reach)..=(cx as i64 + reach) {
                let (dx, dy) = (x as f32 + 0.5 - cx, y as f32 + 0.5 - cy);
                if dx * dx + dy * dy <= radius * radius
                    && x >= 0
                    && y >= 0
                    && x < image.width as i64
                    && y < image.height as i64
                {
                    let k = 3 * (y as usize * image.width as usize + x as usize);
                    image.pixels[k..k + 3].copy_from_slice(&color);
                }
            }
        }
    };
    for &p in &view.solids {
        disc(&mut image, p, wall);
    }
    let mut order: Vec<usize> = (0..frame.len()).collect();
    let depth = frame.dimension == 3;
    let (z_lo, z_span) = (view.lo[2], (view.hi[2] - view.lo[2]).max(1e-6));
    if depth {
        // Far (large z) first, so nearer particles cover them.
        order.sort_by(|&a, &b| frame.position[b][2].total_cmp(&frame.position[a][2]));
    }
    for i in order {
        let p = frame.position[i];
        let v = frame.velocity[i];
        let speed = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        let mut color = viridis(speed / view.max_speed.max(1e-6));
        if depth {
            let shade = 1.0 - 0.45 * ((p[2] - z_lo) / z_span).clamp(0.0, 1.0);
            color = color.map(|c| c * shade);
        }
        disc(&mut image, p, color.map(|c| c.round().clamp(0.0, 255.0) as u8));
    }
    image
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fluid_covers_its_area() {
        // A 1 × 0.5 block of particles at spacing 0.01 in a 1 × 1 domain: the fluid-coloured
        // pixels are the block's share of the drawn domain.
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
        let view =
            View { lo: [0.0; 3], hi: [1.0, 1.0, 0.0], spacing: dx, width: 400, max_speed: 1.0, solids: Vec::new() };
        let image = render(&frame, &view);
        let slow = viridis(0.0).map(|c| c.round() as u8);
        let fluid = image.pixels.chunks(3).filter(|p| *p == slow).count() as f64;
        let per_metre = 400.0 / 1.06;
        let expected = 0.5 * per_metre * per_metre;
        assert!((fluid / expected - 1.0).abs() < 0.03, "{fluid} vs {expected}");
        // Above the fluid: background.
        let k = 3 * (40 * 400 + 200);
        assert_eq!(&image.pixels[k..k + 3], &[245, 245, 245]);
    }
}
