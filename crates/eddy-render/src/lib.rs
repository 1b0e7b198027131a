//! # eddy-render — pictures of eddy simulations without a GPU or a window
//!
//! * [`frame2d`]: 2D frames — particles coloured by speed, pressure or density with the viridis
//!   map and a legend, optionally the filled marching-squares surface, walls, obstacles and
//!   the time;
//! * [`frame3d`]: 3D frames — the marching-cubes surface rendered with a perspective camera
//!   chosen from the domain, shaded, with floor and walls for depth, or the particles as shaded
//!   spheres;
//! * [`video`]: an animated GIF (built in) and an MP4 (H.264, through `ffmpeg` when it is on the
//!   PATH) from the PNG frames.
#![deny(missing_docs)]

pub mod frame2d;
pub mod frame3d;
mod scene;
pub mod video;

pub use scene::{geometry_of, style_for, style_of};

use std::io::Write;

use eddy::io::particles::ParticleFrame;
use font8x8::UnicodeFonts;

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

/// Viridis, a perceptually uniform colour map, at `t` in [0, 1] (RGB 0–255).
pub fn viridis(t: f32) -> [f32; 3] {
    let x = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 } * (VIRIDIS.len() - 1) as f32;
    let i = (x.floor() as usize).min(VIRIDIS.len() - 2);
    let f = x - i as f32;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2])]
}

/// Rounds a colour to bytes.
pub fn to_rgb(color: [f32; 3]) -> [u8; 3] {
    color.map(|c| c.round().clamp(0.0, 255.0) as u8)
}

/// The particle quantity that colours a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ColorBy {
    /// |v| (m/s).
    #[default]
    Speed,
    /// p (Pa).
    Pressure,
    /// ρ (kg/m³).
    Density,
}

impl ColorBy {
    /// The quantity of particle `i`.
    pub fn value(self, frame: &ParticleFrame, i: usize) -> f32 {
        match self {
            ColorBy::Speed => {
                let v = frame.velocity[i];
                (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
            }
            ColorBy::Pressure => frame.pressure[i],
            ColorBy::Density => frame.density[i],
        }
    }

    /// Name and unit, for the legend.
    pub fn label(self) -> &'static str {
        match self {
            ColorBy::Speed => "speed m/s",
            ColorBy::Pressure => "pressure Pa",
            ColorBy::Density => "density kg/m3",
        }
    }
}

/// What a frame shows besides the particles: the domain, the walls and obstacles, and the
/// particle scales that the surface reconstruction needs.
#[derive(Debug, Clone, PartialEq)]
pub struct Geometry {
    /// Lower corner of the domain (m).
    pub lo: [f32; 3],
    /// Upper corner of the domain (m).
    pub hi: [f32; 3],
    /// Particle spacing dx (m).
    pub spacing: f32,
    /// Support radius h (m).
    pub support_radius: f32,
    /// Particle mass (kg), for the particle volumes m/ρ of the surface field.
    pub mass: f32,
    /// Boundary particles of the walls and obstacles, drawn as solid.
    pub solids: Vec<[f32; 3]>,
    /// Boundary particles of the rigid bodies (where they are now), drawn in their own colour.
    pub bodies: Vec<[f32; 3]>,
    /// The emitters' faces: their lattice points a spacing behind the face (upstream), drawn as
    /// the nozzle the fluid comes out of.
    pub emitters: Vec<[f32; 3]>,
    /// The domain's open faces (sinks), per axis (lower, upper): no wall drawn there.
    pub open: [[bool; 2]; 3],
}

/// How a frame is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameStyle {
    /// Width in pixels (the height follows from the domain).
    pub width: u32,
    /// The quantity that colours the particles.
    pub color_by: ColorBy,
    /// The values at the two ends of the colour map.
    pub range: (f32, f32),
    /// Draw the reconstructed surface (2D: filled under the particles; 3D: the shaded mesh
    /// instead of spheres).
    pub surface: bool,
    /// Draw the legend and the time.
    pub legend: bool,
    /// Grid and iso-level of the surface.
    pub surface_options: eddy::surface::SurfaceOptions,
}

/// Draws `frame` (2D or 3D).
pub fn render(frame: &ParticleFrame, geometry: &Geometry, style: &FrameStyle) -> Image {
    if frame.dimension == 2 {
        frame2d::render(frame, geometry, style)
    } else {
        frame3d::render(frame, geometry, style)
    }
}

/// An RGB image, row-major from the top-left corner.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// RGB bytes.
    pub pixels: Vec<u8>,
}

impl Image {
    /// An image filled with `color`.
    pub fn new(width: u32, height: u32, color: [u8; 3]) -> Self {
        let mut pixels = Vec::with_capacity((width * height * 3) as usize);
        for _ in 0..width * height {
            pixels.extend_from_slice(&color);
        }
        Self { width, height, pixels }
    }

    /// Sets pixel (x, y) if it is inside the image.
    #[inline]
    pub fn put(&mut self, x: i64, y: i64, color: [u8; 3]) {
        if x >= 0 && y >= 0 && x < self.width as i64 && y < self.height as i64 {
            let k = 3 * (y as usize * self.width as usize + x as usize);
            self.pixels[k..k + 3].copy_from_slice(&color);
        }
    }

    /// The colour of pixel (x, y).
    pub fn get(&self, x: u32, y: u32) -> [u8; 3] {
        let k = 3 * (y as usize * self.width as usize + x as usize);
        [self.pixels[k], self.pixels[k + 1], self.pixels[k + 2]]
    }

    /// Fills the rectangle [x0, x1) × [y0, y1).
    pub fn fill_rect(&mut self, x0: i64, y0: i64, x1: i64, y1: i64, color: [u8; 3]) {
        for y in y0.max(0)..y1.min(self.height as i64) {
            for x in x0.max(0)..x1.min(self.width as i64) {
                self.put(x, y, color);
            }
        }
    }

    /// Fills a disc of radius `r` pixels around (cx, cy).
    pub fn fill_disc(&mut self, cx: f32, cy: f32, r: f32, color: [u8; 3]) {
        let reach = r.ceil() as i64;
        let (ix, iy) = (cx.floor() as i64, cy.floor() as i64);
        for y in iy - reach..=iy + reach {
            for x in ix - reach..=ix + reach {
                let (dx, dy) = (x as f32 + 0.5 - cx, y as f32 + 0.5 - cy);
                if dx * dx + dy * dy <= r * r {
                    self.put(x, y, color);
                }
            }
        }
    }

    /// Draws `text` with the 8 × 8 font scaled by `scale`, top-left corner at (x, y).
    pub fn text(&mut self, x: i64, y: i64, text: &str, scale: i64, color: [u8; 3]) {
        for (n, c) in text.chars().enumerate() {
            let glyph = font8x8::BASIC_FONTS.get(c).or_else(|| font8x8::BASIC_FONTS.get('?')).unwrap_or([0; 8]);
            for (row, bits) in glyph.iter().enumerate() {
                for col in 0..8 {
                    if bits >> col & 1 == 1 {
                        let (px, py) = (x + (n as i64 * 8 + col) * scale, y + row as i64 * scale);
                        self.fill_rect(px, py, px + scale, py + scale, color);
                    }
                }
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

    /// Reads an 8-bit RGB or RGBA PNG.
    pub fn read_png(bytes: &[u8]) -> std::io::Result<Self> {
        let mut decoder = png::Decoder::new(std::io::Cursor::new(bytes));
        decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
        let mut reader = decoder.read_info().map_err(std::io::Error::other)?;
        let mut buffer = vec![0; reader.output_buffer_size().ok_or_else(|| std::io::Error::other("PNG too large"))?];
        let info = reader.next_frame(&mut buffer).map_err(std::io::Error::other)?;
        let channels = info.color_type.samples();
        let pixels = match channels {
            3 => buffer[..info.buffer_size()].to_vec(),
            4 => buffer[..info.buffer_size()].chunks(4).flat_map(|p| [p[0], p[1], p[2]]).collect(),
            1 => buffer[..info.buffer_size()].iter().flat_map(|&g| [g, g, g]).collect(),
            _ => return Err(std::io::Error::other("unsupported PNG colour type")),
        };
        Ok(Self { width: info.width, height: info.height, pixels })
    }
}

/// A vertical colour bar with its range and label, right-aligned at `x_right`, top at `y`.
pub fn legend(image: &mut Image, x_right: i64, y: i64, range: (f32, f32), label: &str) {
    let scale = if image.width >= 600 { 2 } else { 1 };
    let (bar_w, bar_h) = (12 * scale, 90 * scale);
    let ink = [30, 30, 30];
    let text_w = 8 * scale * 9;
    let x0 = x_right - bar_w - text_w;
    image.text(x0 - 8 * scale * (label.len() as i64 - 9).max(0), y, label, scale, ink);
    let top = y + 12 * scale;
    for row in 0..bar_h {
        let t = 1.0 - row as f32 / (bar_h - 1) as f32;
        let color = to_rgb(viridis(t));
        image.fill_rect(x0, top + row, x0 + bar_w, top + row + 1, color);
    }
    let format =
        |v: f32| if v.abs() >= 1e4 || (v != 0.0 && v.abs() < 1e-2) { format!("{v:.2e}") } else { format!("{v:.2}") };
    image.text(x0 + bar_w + 4 * scale, top, &format(range.1), scale, ink);
    image.text(x0 + bar_w + 4 * scale, top + bar_h - 8 * scale, &format(range.0), scale, ink);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_round_trip_and_text() {
        let mut image = Image::new(64, 16, [255, 255, 255]);
        image.text(0, 0, "t=1", 1, [0, 0, 0]);
        assert!(image.pixels.chunks(3).any(|p| p == [0, 0, 0]));
        let mut bytes = Vec::new();
        image.write_png(&mut bytes).unwrap();
        assert_eq!(Image::read_png(&bytes).unwrap(), image);
    }

    #[test]
    fn viridis_runs_dark_to_bright() {
        let luminance = |c: [f32; 3]| 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
        let samples: Vec<f32> = (0..=20).map(|k| luminance(viridis(k as f32 / 20.0))).collect();
        assert!(samples.windows(2).all(|w| w[1] > w[0]), "{samples:?}");
    }
}
