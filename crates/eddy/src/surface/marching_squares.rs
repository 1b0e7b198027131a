//! Marching squares (2D): the contour `value = iso` of a [`ScalarGrid`] as closed polygons.
//!
//! A node is inside when its value is above `iso`. Each cell edge with one node inside and one
//! outside carries one contour vertex, placed by linear interpolation; vertices are shared
//! between the two cells of an edge, so the polygons close. In a saddle cell (two diagonal
//! corners inside) the inside corners are kept apart — the rule marching cubes uses on its faces,
//! so a 2D slice of a 3D surface gives the same contour. Each segment is oriented with the
//! inside on its left: outer boundaries run counter-clockwise (positive signed area), holes
//! clockwise, and the total signed area is the area inside.

use std::io::Write;

use super::ScalarGrid;

/// One closed polygon (the last vertex connects to the first).
pub type Polygon = Vec<[f32; 2]>;

/// The contour of a 2D grid.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Contour {
    /// Closed, oriented polygons.
    pub polygons: Vec<Polygon>,
}

/// Signed area of a closed polygon (shoelace formula): positive counter-clockwise.
pub fn signed_area(polygon: &[[f32; 2]]) -> f64 {
    let n = polygon.len();
    let mut sum = 0.0f64;
    for i in 0..n {
        let (a, b) = (polygon[i], polygon[(i + 1) % n]);
        sum += a[0] as f64 * b[1] as f64 - b[0] as f64 * a[1] as f64;
    }
    0.5 * sum
}

impl Contour {
    /// The area inside: the sum of the polygons' signed areas.
    pub fn area(&self) -> f64 {
        self.polygons.iter().map(|p| signed_area(p)).sum()
    }

    /// Writes the contour as SVG, the region inside filled (even-odd, so holes stay empty),
    /// y up, in a view of `lo..hi` (m) scaled to `width` pixels.
    pub fn write_svg(&self, out: &mut dyn Write, lo: [f32; 2], hi: [f32; 2], width: u32) -> std::io::Result<()> {
        let scale = width as f32 / (hi[0] - lo[0]);
        let height = ((hi[1] - lo[1]) * scale).ceil() as u32;
        writeln!(
            out,
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{width}\" height=\"{height}\" viewBox=\"0 0 {width} {height}\">"
        )?;
        write!(out, "<path fill=\"#2a78b5\" fill-rule=\"evenodd\" stroke=\"#0b3c66\" stroke-width=\"1\" d=\"")?;
        for polygon in &self.polygons {
            for (k, p) in polygon.iter().enumerate() {
                let x = (p[0] - lo[0]) * scale;
                let y = height as f32 - (p[1] - lo[1]) * scale;
                write!(out, "{}{x:.2},{y:.2} ", if k == 0 { "M" } else { "L" })?;
            }
            write!(out, "Z ")?;
        }
        writeln!(out, "\"/>")?;
        writeln!(out, "</svg>")
    }
}

/// Cell corners in counter-clockwise order: (0,0), (1,0), (1,1), (0,1); edge e joins corner e
/// and corner e + 1.
const CORNERS: [[usize; 2]; 4] = [[0, 0], [1, 0], [1, 1], [0, 1]];

/// The segments of a cell with inside-corner mask `mask` (bit c = corner c inside), as pairs of
/// edges (from, to), oriented with the inside on the left.
fn cell_segments(mask: usize) -> ([(usize, usize); 2], usize) {
    let inside = |c: usize| mask >> (c % 4) & 1 == 1;
    let mut crossing = [false; 4];
    for (e, slot) in crossing.iter_mut().enumerate() {
        *slot = inside(e) != inside(e + 1);
    }
    let mut segments = [(0, 0); 2];
    let mut count = 0;
    // Walk around each inside corner run: a segment leaves the cell through the edge after the
    // run and enters through the edge before it. An inside corner c has edges c − 1 (before)
    // and c (after); for a run of inside corners c..=d the segment joins edge d (after the run)
    // to edge c − 1 (before it), which puts the run on the segment's left.
    for c in 0..4 {
        if inside(c) && !inside(c + 3) {
            // c starts a run.
            let mut d = c;
            while inside(d + 1) && (d + 1) % 4 != c {
                d += 1;
            }
            let (after, before) = (d % 4, (c + 3) % 4);
            if crossing[after] && crossing[before] {
                segments[count] = (after, before);
                count += 1;
            }
        }
    }
    (segments, count)
}

/// The contour `value = iso` of the 2D grid `grid`.
pub fn contour(grid: &ScalarGrid, iso: f32) -> Contour {
    let [nx, ny, _] = grid.dims;
    if nx < 2 || ny < 2 {
        return Contour::default();
    }
    // Vertex ids by grid edge: horizontal edge (i, j)–(i+1, j) is 2·node, vertical 2·node + 1.
    let edge_id = |i: usize, j: usize, e: usize| -> usize {
        match e {
            0 => 2 * (i + nx * j),           // bottom
            1 => 2 * ((i + 1) + nx * j) + 1, // right
            2 => 2 * (i + nx * (j + 1)),     // top
            _ => 2 * (i + nx * j) + 1,       // left
        }
    };
    let inside = |v: f32| v > iso;
    let mut next = vec![u32::MAX; 2 * nx * ny];
    let mut points = vec![[0.0f32; 2]; 2 * nx * ny];
    let mut starts = Vec::new();
    for j in 0..ny - 1 {
        for i in 0..nx - 1 {
            let values: [f32; 4] = std::array::from_fn(|c| grid.at(i + CORNERS[c][0], j + CORNERS[c][1], 0));
            let mask = (0..4).fold(0, |m, c| m | (usize::from(inside(values[c])) << c));
            if mask == 0 || mask == 15 {
                continue;
            }
            let (segments, count) = cell_segments(mask);
            for &(from, to) in &segments[..count] {
                for e in [from, to] {
                    let (a, b) = (e, (e + 1) % 4);
                    let (va, vb) = (values[a], values[b]);
                    let t = ((iso - va) / (vb - va)).clamp(0.0, 1.0);
                    let pa = grid.position(i + CORNERS[a][0], j + CORNERS[a][1], 0);
                    let pb = grid.position(i + CORNERS[b][0], j + CORNERS[b][1], 0);
                    points[edge_id(i, j, e)] = [pa[0] + t * (pb[0] - pa[0]), pa[1] + t * (pb[1] - pa[1])];
                }
                let (u, v) = (edge_id(i, j, from), edge_id(i, j, to));
                next[u] = v as u32;
                starts.push(u);
            }
        }
    }
    let mut polygons = Vec::new();
    let mut used = vec![false; next.len()];
    for &s in &starts {
        if used[s] {
            continue;
        }
        let mut polygon = Vec::new();
        let mut at = s;
        while !used[at] {
            used[at] = true;
            polygon.push(points[at]);
            let n = next[at];
            if n == u32::MAX {
                break;
            }
            at = n as usize;
        }
        polygons.push(polygon);
    }
    Contour { polygons }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circles(centres: &[([f32; 2], f32)], spacing: f32, size: f32) -> ScalarGrid {
        let n = (size / spacing).round() as usize + 1;
        let centres = centres.to_vec();
        ScalarGrid::from_fn([0.0; 3], spacing, [n, n, 1], move |x| {
            centres
                .iter()
                .map(|&(c, r)| r - ((x[0] - c[0]).powi(2) + (x[1] - c[1]).powi(2)).sqrt())
                .fold(f32::MIN, f32::max)
        })
    }

    fn is_closed_and_oriented(contour: &Contour) {
        for p in &contour.polygons {
            assert!(p.len() >= 3);
            for k in 0..p.len() {
                let (a, b) = (p[k], p[(k + 1) % p.len()]);
                let step = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
                assert!(step < 0.05, "a gap of {step} between consecutive vertices: not closed");
            }
        }
    }

    #[test]
    fn a_circle_has_its_area_and_runs_counter_clockwise() {
        let r = 0.3;
        let c = contour(&circles(&[([0.5, 0.5], r)], 0.01, 1.0), 0.0);
        assert_eq!(c.polygons.len(), 1);
        is_closed_and_oriented(&c);
        let area = c.area();
        let exact = std::f64::consts::PI * (r as f64).powi(2);
        assert!(area > 0.0, "counter-clockwise");
        assert!((area / exact - 1.0).abs() < 0.01, "{area} vs {exact}");
    }

    #[test]
    fn several_bodies_and_a_hole() {
        let grid = circles(&[([0.25, 0.25], 0.15), ([0.7, 0.7], 0.2)], 0.005, 1.0);
        let c = contour(&grid, 0.0);
        assert_eq!(c.polygons.len(), 2);
        is_closed_and_oriented(&c);
        let exact = std::f64::consts::PI * (0.15f64.powi(2) + 0.2f64.powi(2));
        assert!((c.area() / exact - 1.0).abs() < 0.01);
        // A ring: the hole runs clockwise and its area is subtracted.
        let ring = ScalarGrid::from_fn([0.0; 3], 0.005, [201, 201, 1], |x| {
            let r = ((x[0] - 0.5).powi(2) + (x[1] - 0.5).powi(2)).sqrt();
            0.1 - (r - 0.3).abs()
        });
        let c = contour(&ring, 0.0);
        assert_eq!(c.polygons.len(), 2);
        let areas: Vec<f64> = c.polygons.iter().map(|p| signed_area(p)).collect();
        assert!(areas.iter().any(|&a| a > 0.0) && areas.iter().any(|&a| a < 0.0), "{areas:?}");
        let exact = std::f64::consts::PI * (0.4f64.powi(2) - 0.2f64.powi(2));
        assert!((c.area() / exact - 1.0).abs() < 0.01);
    }

    #[test]
    fn saddles_keep_inside_corners_apart_and_every_contour_closes() {
        // A checkerboard: every cell is a saddle.
        let grid = ScalarGrid::from_fn([0.0; 3], 1.0, [9, 9, 1], |x| {
            let (i, j) = (x[0] as i32, x[1] as i32);
            if (i + j) % 2 == 0 && i > 0 && j > 0 && i < 8 && j < 8 {
                1.0
            } else {
                -1.0
            }
        });
        let c = contour(&grid, 0.0);
        // Each inside node is its own diamond of area ½.
        let inside = grid.values.iter().filter(|&&v| v > 0.0).count();
        assert_eq!(c.polygons.len(), inside);
        assert!((c.area() - 0.5 * inside as f64).abs() < 1e-6, "{}", c.area());
        // Random fields: every vertex has exactly one successor, so every polygon closes.
        let mut seed = 12345u32;
        let mut random = move || {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            seed as f32 / u32::MAX as f32 - 0.5
        };
        let values: Vec<f32> = (0..40 * 40).map(|_| random()).collect();
        let mut grid = ScalarGrid { origin: [0.0; 3], spacing: 0.025, dims: [40, 40, 1], values };
        for j in 0..40 {
            for i in 0..40 {
                if i == 0 || j == 0 || i == 39 || j == 39 {
                    let k = grid.index(i, j, 0);
                    grid.values[k] = -1.0;
                }
            }
        }
        let c = contour(&grid, 0.0);
        is_closed_and_oriented(&c);
        assert!(c.polygons.len() > 10);
        assert!(c.area() > 0.0);
    }

    #[test]
    fn svg_has_one_path_with_every_polygon() {
        let c = contour(&circles(&[([0.5, 0.5], 0.3)], 0.05, 1.0), 0.0);
        let mut out = Vec::new();
        c.write_svg(&mut out, [0.0, 0.0], [1.0, 1.0], 100).unwrap();
        let svg = String::from_utf8(out).unwrap();
        assert_eq!(svg.matches('M').count(), 1);
        assert!(svg.contains("evenodd"));
    }
}
