//! Solids of any shape: a closed polygon (2D) or a closed triangle mesh (3D, read from Wavefront
//! OBJ), as [`crate::boundary::Shape::Mesh`] for obstacles and fluid regions.
//!
//! The signed distance is the distance to the nearest face (segment or triangle), negative
//! inside. Inside is decided by the generalised winding number (Jacobson, Kavan & Sorkine-Hornung
//! 2013, "Robust inside-outside segmentation using generalized winding numbers"): the solid angle
//! the surface subtends at the point over 4π (the angle over 2π in 2D), 1 inside and 0 outside a
//! closed surface whatever its orientation; the point is inside where it exceeds ½. Both are
//! linear in the number of faces per query, and the bounding box answers "outside" first, so
//! sampling a solid costs (lattice points in its box) × (faces).

use glam::Vec3;

/// Why a polygon or a mesh cannot be a solid.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}{}: {message}", line.map(|l| format!(", line {l}")).unwrap_or_default())]
pub struct MeshError {
    /// The file (or the scene field) the surface came from.
    pub file: String,
    /// The 1-based line, where one line is at fault.
    pub line: Option<usize>,
    /// What is wrong and what is allowed.
    pub message: String,
}

/// A closed surface: segments (2D, `dimension` 2, the third corner repeats the second) or
/// triangles (3D).
#[derive(Debug, Clone, PartialEq)]
pub struct SolidMesh {
    /// 2 or 3.
    pub dimension: usize,
    /// The faces' corners.
    pub faces: Vec<[Vec3; 3]>,
    /// Lower corner of the bounding box.
    pub lo: Vec3,
    /// Upper corner of the bounding box.
    pub hi: Vec3,
}

impl SolidMesh {
    /// A closed polygon through `points` (2D; the last point joins the first), named `file` in
    /// messages.
    pub fn polygon(file: &str, points: &[[f32; 2]]) -> Result<Self, MeshError> {
        let error = |message: String| MeshError { file: file.to_string(), line: None, message };
        if points.len() < 3 {
            return Err(error(format!("{} points: a polygon needs at least 3", points.len())));
        }
        if let Some(bad) = points.iter().flatten().find(|x| !x.is_finite()) {
            return Err(error(format!("{bad} is not allowed: finite coordinates")));
        }
        let corners: Vec<Vec3> = points.iter().map(|p| Vec3::new(p[0], p[1], 0.0)).collect();
        let faces: Vec<[Vec3; 3]> = (0..corners.len())
            .map(|k| [corners[k], corners[(k + 1) % corners.len()], corners[(k + 1) % corners.len()]])
            .collect();
        Self::new(2, faces, |m| error(m.into()))
    }

    /// A closed triangle mesh from the text of a Wavefront OBJ file named `file`: `v x y z`
    /// vertices and `f` faces (`i`, `i/t`, `i//n` or `i/t/n`, negative indices counting back,
    /// polygons split into triangles); other lines are ignored. Every edge must belong to exactly
    /// two faces (a watertight surface).
    pub fn from_obj(file: &str, text: &str) -> Result<Self, MeshError> {
        let at = |line: usize, message: String| MeshError { file: file.to_string(), line: Some(line), message };
        let mut vertices: Vec<Vec3> = Vec::new();
        let mut faces: Vec<[usize; 3]> = Vec::new();
        let mut face_lines: Vec<usize> = Vec::new();
        for (k, raw) in text.lines().enumerate() {
            let line = k + 1;
            let content = raw.split('#').next().unwrap_or("").trim();
            let mut words = content.split_whitespace();
            match words.next() {
                Some("v") => {
                    let xyz: Vec<&str> = words.collect();
                    if xyz.len() < 3 {
                        return Err(at(
                            line,
                            format!("`{content}` has {} coordinates: a vertex needs x y z", xyz.len()),
                        ));
                    }
                    let mut p = [0.0f32; 3];
                    for (a, w) in xyz.iter().take(3).enumerate() {
                        p[a] = w
                            .parse::<f32>()
                            .ok()
                            .filter(|x| x.is_finite())
                            .ok_or_else(|| at(line, format!("`{w}` is not a finite number (vertex coordinate)")))?;
                    }
                    vertices.push(Vec3::from_array(p));
                }
                Some("f") => {
                    let mut corner = Vec::new();
                    for w in words {
                        let index = w.split('/').next().unwrap_or("");
                        let i: i64 = index
                            .parse()
                            .map_err(|_| at(line, format!("`{w}` is not a vertex index (i, i/t, i//n or i/t/n)")))?;
                        let n = vertices.len() as i64;
                        let resolved = if i > 0 { i - 1 } else { n + i };
                        if i == 0 || resolved < 0 || resolved >= n {
                            return Err(at(
                                line,
                                format!("vertex index {i} is out of range: {n} vertices are defined above this line"),
                            ));
                        }
                        corner.push(resolved as usize);
                    }
                    if corner.len() < 3 {
                        return Err(at(line, format!("a face with {} corners: at least 3", corner.len())));
                    }
                    for k in 1..corner.len() - 1 {
                        faces.push([corner[0], corner[k], corner[k + 1]]);
                        face_lines.push(line);
                    }
                }
                _ => {}
            }
        }
        if faces.is_empty() {
            return Err(MeshError {
                file: file.to_string(),
                line: None,
                message: "no faces (`f` lines): a solid needs a closed triangle mesh".into(),
            });
        }
        // Watertight: every undirected edge in exactly two faces; consistently oriented: the two
        // run along it in opposite directions (the winding number is ±1 inside only then).
        let mut edges: std::collections::HashMap<(usize, usize), (u32, usize)> = std::collections::HashMap::new();
        let mut directed: std::collections::HashMap<(usize, usize), usize> = std::collections::HashMap::new();
        let mut same_way: Option<(usize, usize, usize, usize)> = None;
        for (f, t) in faces.iter().enumerate() {
            for e in 0..3 {
                let (a, b) = (t[e], t[(e + 1) % 3]);
                let entry = edges.entry((a.min(b), a.max(b))).or_insert((0, face_lines[f]));
                entry.0 += 1;
                if let Some(first) = directed.insert((a, b), face_lines[f]) {
                    same_way.get_or_insert((face_lines[f], first, a, b));
                }
            }
        }
        // (first line, vertex, vertex, faces) of each edge not shared by exactly two faces.
        let mut open: Vec<(usize, usize, usize, u32)> =
            edges.iter().filter(|(_, (n, _))| *n != 2).map(|(&(a, b), &(n, line))| (line, a, b, n)).collect();
        if !open.is_empty() {
            open.sort_unstable();
            let (line, a, b, n) = open[0];
            return Err(at(
                line,
                format!(
                    "the mesh is not closed: {} edges belong to other than two faces (the first, between vertices {} and {}, to {n}); a solid needs a watertight surface",
                    open.len(),
                    a + 1,
                    b + 1
                ),
            ));
        }
        if let Some((line, first, a, b)) = same_way {
            return Err(at(
                line,
                format!(
                    "this face and the one on line {first} both run from vertex {} to {}: the faces must be oriented consistently (all counter-clockwise seen from outside, or all clockwise)",
                    a + 1,
                    b + 1
                ),
            ));
        }
        let faces = faces.iter().map(|t| t.map(|i| vertices[i])).collect();
        Self::new(3, faces, |m| MeshError { file: file.to_string(), line: None, message: m.into() })
    }

    fn new(dimension: usize, faces: Vec<[Vec3; 3]>, error: impl Fn(&str) -> MeshError) -> Result<Self, MeshError> {
        let (lo, hi) = bounds(&faces).ok_or_else(|| error("no faces"))?;
        let surface = Self { dimension, faces, lo, hi };
        let size = (hi - lo).max_element() as f64;
        if surface.volume() as f64 <= 1e-6 * size.powi(dimension as i32) {
            return Err(error(if dimension == 2 {
                "the polygon encloses no area: its points must go round a region, without crossing itself"
            } else {
                "the mesh encloses no volume"
            }));
        }
        Ok(surface)
    }

    /// The surface scaled by `scale` (per axis) about the origin, then moved by `offset`.
    pub fn transformed(&self, scale: Vec3, offset: Vec3) -> Self {
        let faces: Vec<[Vec3; 3]> = self.faces.iter().map(|f| f.map(|p| p * scale + offset)).collect();
        let (lo, hi) = bounds(&faces).unwrap_or((self.lo, self.hi));
        Self { dimension: self.dimension, faces, lo, hi }
    }

    /// The enclosed volume (3D, m³) or area (2D, m²), by the divergence theorem in f64 about
    /// the bounding box's corner, each connected piece taken as a solid of its own (so a piece
    /// wound the other way adds, and a cavity is not subtracted).
    pub fn volume(&self) -> f32 {
        let origin = self.lo.as_dvec3();
        let signed = |[a, b, c]: &[Vec3; 3]| -> f64 {
            let (a, b, c) = (a.as_dvec3() - origin, b.as_dvec3() - origin, c.as_dvec3() - origin);
            if self.dimension == 2 {
                (a.x * b.y - b.x * a.y) / 2.0
            } else {
                a.dot(b.cross(c)) / 6.0
            }
        };
        // Pieces: faces joined through shared corners (union-find on the corner positions).
        let mut corner: std::collections::HashMap<[u32; 3], usize> = std::collections::HashMap::new();
        let mut parent: Vec<usize> = (0..self.faces.len()).collect();
        fn root(parent: &mut [usize], mut i: usize) -> usize {
            while parent[i] != i {
                parent[i] = parent[parent[i]];
                i = parent[i];
            }
            i
        }
        for (f, face) in self.faces.iter().enumerate() {
            for p in face {
                let key = p.to_array().map(f32::to_bits);
                let other = *corner.entry(key).or_insert(f);
                let (x, y) = (root(&mut parent, f), root(&mut parent, other));
                parent[x] = y;
            }
        }
        let mut pieces: std::collections::HashMap<usize, f64> = std::collections::HashMap::new();
        for (f, face) in self.faces.iter().enumerate() {
            *pieces.entry(root(&mut parent, f)).or_insert(0.0) += signed(face);
        }
        pieces.values().map(|v| v.abs()).sum::<f64>() as f32
    }

    /// Whether `p` is inside the solid (the winding number above ½).
    pub fn contains(&self, p: Vec3) -> bool {
        let (lo, hi) = (self.lo, self.hi);
        if (0..self.dimension).any(|a| p[a] < lo[a] || p[a] > hi[a]) {
            return false;
        }
        self.winding_number(p).abs() > 0.5
    }

    /// The generalised winding number at `p`: ±1 inside a closed surface, 0 outside.
    pub fn winding_number(&self, p: Vec3) -> f32 {
        let mut sum = 0.0f64;
        if self.dimension == 2 {
            for [a, b, _] in &self.faces {
                let (u, v) = (*a - p, *b - p);
                sum += ((u.x * v.y - u.y * v.x) as f64).atan2((u.x * v.x + u.y * v.y) as f64);
            }
            (sum / std::f64::consts::TAU) as f32
        } else {
            for [a, b, c] in &self.faces {
                let (u, v, w) = (*a - p, *b - p, *c - p);
                let (lu, lv, lw) = (u.length(), v.length(), w.length());
                let numerator = u.dot(v.cross(w)) as f64;
                let denominator = (lu * lv * lw + u.dot(v) * lw + v.dot(w) * lu + w.dot(u) * lv) as f64;
                sum += 2.0 * numerator.atan2(denominator);
            }
            (sum / (4.0 * std::f64::consts::PI)) as f32
        }
    }

    /// The distance from `p` to the nearest face.
    pub fn distance(&self, p: Vec3) -> f32 {
        let nearest = if self.dimension == 2 {
            self.faces
                .iter()
                .map(|[a, b, _]| (closest_on_segment(p, *a, *b) - p).length_squared())
                .fold(f32::INFINITY, f32::min)
        } else {
            self.faces
                .iter()
                .map(|[a, b, c]| (closest_on_triangle(p, *a, *b, *c) - p).length_squared())
                .fold(f32::INFINITY, f32::min)
        };
        nearest.sqrt()
    }

    /// The signed distance: negative inside.
    pub fn signed_distance(&self, p: Vec3) -> f32 {
        let d = self.distance(p);
        if self.contains(p) {
            -d
        } else {
            d
        }
    }
}

fn bounds(faces: &[[Vec3; 3]]) -> Option<(Vec3, Vec3)> {
    let mut corners = faces.iter().flatten();
    let first = *corners.next()?;
    Some(corners.fold((first, first), |(lo, hi), p| (lo.min(*p), hi.max(*p))))
}

fn closest_on_segment(p: Vec3, a: Vec3, b: Vec3) -> Vec3 {
    let ab = b - a;
    let len2 = ab.length_squared();
    if len2 == 0.0 {
        return a;
    }
    a + ab * ((p - a).dot(ab) / len2).clamp(0.0, 1.0)
}

/// The point of triangle abc nearest to p (Ericson, "Real-Time Collision Detection", §5.1.5).
fn closest_on_triangle(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> Vec3 {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    if ab.cross(ac).length_squared() == 0.0 {
        // A degenerate (zero-area) triangle: its nearest edge point.
        return [closest_on_segment(p, a, b), closest_on_segment(p, b, c), closest_on_segment(p, c, a)]
            .into_iter()
            .min_by(|x, y| (*x - p).length_squared().total_cmp(&(*y - p).length_squared()))
            .unwrap_or(a);
    }
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denominator = va + vb + vc;
    let (v, w) = (vb / denominator, vc / denominator);
    a + ab * v + ac * w
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The unit cube [0,1]³ as 12 triangles, quads split, as an OBJ file writes it.
    pub(crate) const CUBE_OBJ: &str =
        "# unit cube\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n\
        vn 0 0 1\nf 1//1 4//1 3//1 2//1\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf -1 -5 -8 -4\n";

    fn box_distance(p: Vec3, lo: Vec3, hi: Vec3) -> f32 {
        let q = (p - (lo + hi) * 0.5).abs() - (hi - lo) * 0.5;
        q.max(Vec3::ZERO).length() + q.max_element().min(0.0)
    }

    #[test]
    fn a_cube_from_obj_has_the_box_distance_volume_and_bounds() {
        let cube = SolidMesh::from_obj("cube.obj", CUBE_OBJ).unwrap();
        assert_eq!(cube.faces.len(), 12);
        assert_eq!((cube.lo, cube.hi), (Vec3::ZERO, Vec3::ONE));
        assert!((cube.volume() - 1.0).abs() < 1e-6);
        for p in [Vec3::splat(0.5), Vec3::new(0.1, 0.5, 0.9), Vec3::new(2.0, 0.5, 0.5), Vec3::new(-1.0, -1.0, 2.0)] {
            assert!((cube.signed_distance(p) - box_distance(p, Vec3::ZERO, Vec3::ONE)).abs() < 1e-5, "{p}");
        }
        let moved = cube.transformed(Vec3::new(2.0, 1.0, 0.5), Vec3::new(1.0, 0.0, 0.0));
        assert_eq!((moved.lo, moved.hi), (Vec3::new(1.0, 0.0, 0.0), Vec3::new(3.0, 1.0, 0.5)));
        assert!((moved.volume() - 1.0).abs() < 1e-6);
    }

    proptest! {
        #[test]
        fn the_cube_mesh_agrees_with_the_box_everywhere(x in -0.5f32..1.5, y in -0.5f32..1.5, z in -0.5f32..1.5) {
            let cube = SolidMesh::from_obj("cube.obj", CUBE_OBJ).unwrap();
            let p = Vec3::new(x, y, z);
            prop_assert!((cube.signed_distance(p) - box_distance(p, Vec3::ZERO, Vec3::ONE)).abs() < 1e-5);
        }

        #[test]
        fn a_fine_polygon_circle_is_the_disc(r in 0.0f32..2.0, angle in 0.0f32..std::f32::consts::TAU) {
            let n = 256;
            let points: Vec<[f32; 2]> =
                (0..n).map(|k| { let t = k as f32 / n as f32 * std::f32::consts::TAU; [t.cos(), t.sin()] }).collect();
            let disc = SolidMesh::polygon("disc", &points).unwrap();
            let p = Vec3::new(r * angle.cos(), r * angle.sin(), 0.0);
            // The chords sit up to 1 − cos(π/n) ≈ 7.5e-5 inside the circle.
            prop_assert!((disc.signed_distance(p) - (r - 1.0)).abs() < 1e-4);
        }
    }

    #[test]
    fn the_winding_number_ignores_the_orientation() {
        let square = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        let reversed: Vec<[f32; 2]> = square.iter().rev().copied().collect();
        for points in [&square[..], &reversed[..]] {
            let s = SolidMesh::polygon("square", points).unwrap();
            assert!(s.contains(Vec3::new(0.5, 0.5, 0.0)));
            assert!(!s.contains(Vec3::new(1.5, 0.5, 0.0)));
            assert!((s.volume() - 1.0).abs() < 1e-6);
        }
        // An L shape: the notch is outside.
        let l =
            SolidMesh::polygon("l", &[[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 1.0], [1.0, 2.0], [0.0, 2.0]]).unwrap();
        assert!(l.contains(Vec3::new(0.5, 1.5, 0.0)));
        assert!(!l.contains(Vec3::new(1.5, 1.5, 0.0)));
        assert!((l.signed_distance(Vec3::new(1.5, 1.5, 0.0)) - 0.5).abs() < 1e-6);
        assert!((l.signed_distance(Vec3::new(2.5, 2.5, 0.0)) - 0.5f32.hypot(1.5)).abs() < 1e-6);
    }

    #[test]
    fn bad_files_say_which_line_and_what_is_allowed() {
        let cases = [
            ("v 0 0\nf 1 1 1\n", Some(1), "a vertex needs x y z"),
            ("v 0 0 x\n", Some(1), "`x` is not a finite number"),
            ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", Some(4), "vertex index 4 is out of range: 3 vertices"),
            ("v 0 0 0\nv 1 0 0\nf 1 2\n", Some(3), "at least 3"),
            ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 a 3\n", Some(4), "`a` is not a vertex index"),
            ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", Some(4), "the mesh is not closed: 3 edges"),
            ("v 0 0 0\n", None, "no faces"),
        ];
        for (text, line, message) in cases {
            let e = SolidMesh::from_obj("m.obj", text).unwrap_err();
            assert_eq!(e.line, line, "{text}: {e}");
            assert!(e.message.contains(message), "{text}: {e}");
            assert!(e.to_string().starts_with("m.obj"), "{e}");
        }
        // A cube with one face missing is open.
        let open: String = CUBE_OBJ.lines().filter(|l| !l.starts_with("f 5")).map(|l| format!("{l}\n")).collect();
        let e = SolidMesh::from_obj("open.obj", &open).unwrap_err();
        assert!(e.message.contains("not closed: 4 edges"), "{e}");
        // Two separate cubes, the second inside out: each piece is a solid.
        let second: String = CUBE_OBJ
            .lines()
            .map(|l| match l.split_whitespace().collect::<Vec<_>>()[..] {
                ["v", x, y, z] => format!("v {} {y} {z}\n", x.parse::<f32>().unwrap() + 3.0),
                ["f", ref rest @ ..] => {
                    let ids: Vec<String> = rest
                        .iter()
                        .rev()
                        .map(|w| w.split('/').next().unwrap().parse::<i64>().unwrap())
                        .map(|i| if i > 0 { (i + 8).to_string() } else { i.to_string() })
                        .collect();
                    format!("f {}\n", ids.join(" "))
                }
                _ => String::new(),
            })
            .collect();
        let pair = SolidMesh::from_obj("pair.obj", &format!("{CUBE_OBJ}{second}")).unwrap();
        assert!((pair.volume() - 2.0).abs() < 1e-5, "{}", pair.volume());
        assert!(pair.contains(Vec3::new(3.5, 0.5, 0.5)) && pair.contains(Vec3::splat(0.5)));
        assert!(!pair.contains(Vec3::new(2.0, 0.5, 0.5)));
        // Far from the origin (a file in millimetres) the volume keeps its digits.
        let far = SolidMesh::from_obj("cube.obj", CUBE_OBJ).unwrap().transformed(Vec3::ONE, Vec3::splat(1000.0));
        assert!((far.volume() - 1.0).abs() < 1e-4, "{}", far.volume());
        // One face turned over.
        let flipped = CUBE_OBJ.replace("f 5 6 7 8", "f 8 7 6 5");
        let e = SolidMesh::from_obj("flipped.obj", &flipped).unwrap_err();
        assert!(e.message.contains("oriented consistently"), "{e}");
        assert!(SolidMesh::polygon("p", &[[0.0, 0.0], [1.0, 0.0]]).unwrap_err().message.contains("at least 3"));
        assert!(SolidMesh::polygon("p", &[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
            .unwrap_err()
            .message
            .contains("no area"));
    }
}
