//! Marching cubes (3D; Lorensen & Cline 1987): the surface `value = iso` of a [`ScalarGrid`]
//! as an indexed triangle mesh with vertex normals.
//!
//! The case table is not typed in but built at first use, from a rule that makes the mesh
//! watertight: on each cube face the contour segments are those of marching squares with the
//! inside corners kept apart (the face's four values decide, so the two cubes sharing a face
//! agree); the segments of the six faces close into loops around the cube, and each loop is
//! triangulated as a fan. Segments are oriented so that triangles wind counter-clockwise seen
//! from outside (the side with values below `iso`), and vertex normals are −∇value: both point
//! out of the fluid. A vertex lives on a grid edge and is shared by the four cubes around it.

use std::io::Write;
use std::sync::OnceLock;

use rayon::prelude::*;

use super::ScalarGrid;

/// An indexed triangle mesh.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Mesh {
    /// Vertex positions.
    pub positions: Vec<[f32; 3]>,
    /// Unit vertex normals, pointing out of the fluid.
    pub normals: Vec<[f32; 3]>,
    /// Triangles, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
}

fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

impl Mesh {
    /// Enclosed volume, Σ v0·(v1 × v2)/6 (divergence theorem; exact for a closed mesh).
    pub fn volume(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| self.positions[i as usize]);
                dot(a, cross(b, c)) as f64 / 6.0
            })
            .sum()
    }

    /// Area-weighted normal of triangle `t` (twice its area long).
    pub fn face_normal(&self, t: usize) -> [f32; 3] {
        let [a, b, c] = self.triangles[t].map(|i| self.positions[i as usize]);
        cross(sub(b, a), sub(c, a))
    }

    /// Wavefront OBJ with vertex normals.
    pub fn write_obj(&self, out: &mut dyn Write) -> std::io::Result<()> {
        writeln!(out, "# eddy fluid surface: {} vertices, {} triangles", self.positions.len(), self.triangles.len())?;
        for p in &self.positions {
            writeln!(out, "v {} {} {}", p[0], p[1], p[2])?;
        }
        for n in &self.normals {
            writeln!(out, "vn {} {} {}", n[0], n[1], n[2])?;
        }
        for t in &self.triangles {
            let [a, b, c] = t.map(|i| i + 1);
            writeln!(out, "f {a}//{a} {b}//{b} {c}//{c}")?;
        }
        Ok(())
    }

    /// Binary little-endian PLY with vertex normals.
    pub fn write_ply(&self, out: &mut dyn Write) -> std::io::Result<()> {
        writeln!(out, "ply\nformat binary_little_endian 1.0\ncomment eddy fluid surface")?;
        writeln!(out, "element vertex {}", self.positions.len())?;
        for name in ["x", "y", "z", "nx", "ny", "nz"] {
            writeln!(out, "property float {name}")?;
        }
        writeln!(out, "element face {}\nproperty list uchar int vertex_indices\nend_header", self.triangles.len())?;
        for (p, n) in self.positions.iter().zip(&self.normals) {
            for v in p.iter().chain(n) {
                out.write_all(&v.to_le_bytes())?;
            }
        }
        for t in &self.triangles {
            out.write_all(&[3u8])?;
            for &i in t {
                out.write_all(&(i as i32).to_le_bytes())?;
            }
        }
        Ok(())
    }
}

/// Corner c of a cube sits at (c & 1, (c >> 1) & 1, (c >> 2) & 1).
fn corner(c: usize) -> [f32; 3] {
    [(c & 1) as f32, ((c >> 1) & 1) as f32, ((c >> 2) & 1) as f32]
}

/// Edge e = 4·axis + k joins corner `EDGES[e].0` to `EDGES[e].0 + (1 << axis)`.
const EDGES: [(usize, usize); 12] =
    [(0, 1), (2, 3), (4, 5), (6, 7), (0, 2), (1, 3), (4, 6), (5, 7), (0, 4), (1, 5), (2, 6), (3, 7)];

fn edge_between(a: usize, b: usize) -> usize {
    EDGES.iter().position(|&(p, q)| (p, q) == (a.min(b), a.max(b))).expect("corners of one edge")
}

/// The triangles (as cube-edge triples) of every inside-corner mask.
fn table() -> &'static [Vec<[u8; 3]>; 256] {
    static TABLE: OnceLock<[Vec<[u8; 3]>; 256]> = OnceLock::new();
    TABLE.get_or_init(|| std::array::from_fn(case_triangles))
}

fn case_triangles(mask: usize) -> Vec<[u8; 3]> {
    let inside = |c: usize| mask >> c & 1 == 1;
    let mid = |e: usize| {
        let (a, b) = EDGES[e];
        let (pa, pb) = (corner(a), corner(b));
        [(pa[0] + pb[0]) / 2.0, (pa[1] + pb[1]) / 2.0, (pa[2] + pb[2]) / 2.0]
    };
    let mut next = [usize::MAX; 12];
    for axis in 0..3 {
        for side in 0..2 {
            // The face's corners in cyclic order.
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            let base = side << axis;
            let cycle = [base, base | 1 << u, base | 1 << u | 1 << v, base | 1 << v];
            let mut normal = [0.0; 3];
            normal[axis] = if side == 0 { -1.0 } else { 1.0 };
            for start in 0..4 {
                // Runs of inside corners along the cycle, as in marching squares: the segment
                // joins the face edge before the run to the face edge after it.
                if !inside(cycle[start]) || inside(cycle[(start + 3) % 4]) {
                    continue;
                }
                let mut end = start;
                while inside(cycle[(end + 1) % 4]) && (end + 1) % 4 != start {
                    end += 1;
                }
                if (end + 1) % 4 == start {
                    continue;
                }
                let before = edge_between(cycle[(start + 3) % 4], cycle[start]);
                let after = edge_between(cycle[end % 4], cycle[(end + 1) % 4]);
                // Orient with d = m × n: m points from the inside endpoints to the outside ones.
                let ends = [EDGES[before], EDGES[after]];
                let mut m = [0.0f32; 3];
                for (p, q) in ends {
                    let (i, o) = if inside(p) { (p, q) } else { (q, p) };
                    let d = sub(corner(o), corner(i));
                    m = [m[0] + d[0], m[1] + d[1], m[2] + d[2]];
                }
                let d = cross(m, normal);
                let (from, to) =
                    if dot(sub(mid(after), mid(before)), d) > 0.0 { (before, after) } else { (after, before) };
                next[from] = to;
            }
        }
    }
    let mut triangles = Vec::new();
    let mut used = [false; 12];
    for s in 0..12 {
        if next[s] == usize::MAX || used[s] {
            continue;
        }
        let mut cycle = Vec::new();
        let mut at = s;
        while !used[at] {
            used[at] = true;
            cycle.push(at as u8);
            at = next[at];
        }
        triangles.extend(fan(&cycle));
    }
    triangles
}

/// The faces (axis, side) of the cube that contain edge `e`.
fn faces_of(e: u8) -> [(usize, usize); 2] {
    let (a, _) = EDGES[e as usize];
    let axis = e as usize / 4;
    let others = [(axis + 1) % 3, (axis + 2) % 3];
    others.map(|o| (o, a >> o & 1))
}

/// Triangulates a loop of cube edges as a fan from a vertex none of whose diagonals lies in a
/// cube face: such a diagonal could also be made by the neighbouring cube, and the surface
/// would no longer be a manifold. (A loop crosses a face twice only at an ambiguous face.)
fn fan(cycle: &[u8]) -> Vec<[u8; 3]> {
    let n = cycle.len();
    let share_face = |a: u8, b: u8| faces_of(a).iter().any(|f| faces_of(b).contains(f));
    let origin = (0..n)
        .find(|&o| (2..n - 1).all(|k| !share_face(cycle[o], cycle[(o + k) % n])))
        .expect("a loop around a cube has a vertex whose diagonals leave its faces");
    (1..n - 1).map(|k| [cycle[origin], cycle[(origin + k) % n], cycle[(origin + k + 1) % n]]).collect()
}

/// The surface `value = iso` of `grid` (nodes above `iso` are inside).
pub fn surface(grid: &ScalarGrid, iso: f32) -> Mesh {
    let [nx, ny, nz] = grid.dims;
    if nx < 2 || ny < 2 || nz < 2 {
        return Mesh::default();
    }
    let plane = nx * ny;
    let inside = |v: f32| v > iso;
    // Pass 1: the vertices on the grid edges of each z-slice, in parallel.
    struct Slice {
        keys: Vec<(u8, u32)>,
        positions: Vec<[f32; 3]>,
        normals: Vec<[f32; 3]>,
    }
    let slices: Vec<Slice> = (0..nz)
        .into_par_iter()
        .map(|k| {
            let mut slice = Slice { keys: Vec::new(), positions: Vec::new(), normals: Vec::new() };
            for j in 0..ny {
                for i in 0..nx {
                    let va = grid.at(i, j, k);
                    for axis in 0..3 {
                        let (b, ok) = match axis {
                            0 => ((i + 1, j, k), i + 1 < nx),
                            1 => ((i, j + 1, k), j + 1 < ny),
                            _ => ((i, j, k + 1), k + 1 < nz),
                        };
                        if !ok {
                            continue;
                        }
                        let vb = grid.at(b.0, b.1, b.2);
                        if inside(va) == inside(vb) {
                            continue;
                        }
                        // Kept off the nodes, so no triangle collapses to a line.
                        let t = ((iso - va) / (vb - va)).clamp(1e-3, 1.0 - 1e-3);
                        let (pa, pb) = (grid.position(i, j, k), grid.position(b.0, b.1, b.2));
                        let position = [0, 1, 2].map(|a| pa[a] + t * (pb[a] - pa[a]));
                        let (ga, gb) = (grid.gradient(i, j, k), grid.gradient(b.0, b.1, b.2));
                        let g = [0, 1, 2].map(|a| -(ga[a] + t * (gb[a] - ga[a])));
                        let length = dot(g, g).sqrt();
                        let normal = if length > 0.0 { g.map(|x| x / length) } else { [0.0, 0.0, 1.0] };
                        slice.keys.push((axis as u8, (i + nx * j) as u32));
                        slice.positions.push(position);
                        slice.normals.push(normal);
                    }
                }
            }
            slice
        })
        .collect();
    let mut ids = vec![u32::MAX; 3 * plane * nz];
    let mut mesh = Mesh::default();
    for (k, slice) in slices.into_iter().enumerate() {
        let base = mesh.positions.len() as u32;
        for (n, &(axis, node)) in slice.keys.iter().enumerate() {
            ids[3 * (node as usize + plane * k) + axis as usize] = base + n as u32;
        }
        mesh.positions.extend_from_slice(&slice.positions);
        mesh.normals.extend_from_slice(&slice.normals);
    }
    // Pass 2: the triangles of each slice of cubes, in parallel.
    let table = table();
    let triangles: Vec<Vec<[u32; 3]>> = (0..nz - 1)
        .into_par_iter()
        .map(|k| {
            let mut out = Vec::new();
            for j in 0..ny - 1 {
                for i in 0..nx - 1 {
                    let mut mask = 0;
                    for c in 0..8 {
                        let v = grid.at(i + (c & 1), j + (c >> 1 & 1), k + (c >> 2 & 1));
                        mask |= usize::from(inside(v)) << c;
                    }
                    if mask == 0 || mask == 255 {
                        continue;
                    }
                    let vertex = |e: u8| {
                        let (a, _) = EDGES[e as usize];
                        let axis = e as usize / 4;
                        let node = (i + (a & 1)) + nx * (j + (a >> 1 & 1)) + plane * (k + (a >> 2 & 1));
                        ids[3 * node + axis]
                    };
                    for t in &table[mask] {
                        out.push(t.map(vertex));
                    }
                }
            }
            out
        })
        .collect();
    mesh.triangles = triangles.concat();
    mesh
}

#[cfg(test)]
mod tests {
    use std::collections::HashMap;

    use super::*;

    fn balls(centres: &[([f32; 3], f32)], spacing: f32) -> ScalarGrid {
        let n = (1.0 / spacing).round() as usize + 1;
        let centres = centres.to_vec();
        ScalarGrid::from_fn([0.0; 3], spacing, [n, n, n], move |x| {
            centres.iter().map(|&(c, r)| r - dot(sub(x, c), sub(x, c)).sqrt()).fold(f32::MIN, f32::max)
        })
    }

    /// Every directed edge appears once and its reverse once: closed, consistently oriented,
    /// two triangles per edge. Returns the Euler characteristic V − E + F.
    fn check_closed(mesh: &Mesh) -> i64 {
        let mut directed: HashMap<(u32, u32), usize> = HashMap::new();
        for t in &mesh.triangles {
            assert!(t[0] != t[1] && t[1] != t[2] && t[0] != t[2], "a degenerate triangle {t:?}");
            for k in 0..3 {
                *directed.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
            }
        }
        for (&(a, b), &count) in &directed {
            assert_eq!(count, 1, "edge {a}→{b} used {count} times");
            assert_eq!(directed.get(&(b, a)), Some(&1), "edge {a}–{b} has one triangle: a hole");
        }
        for t in 0..mesh.triangles.len() {
            let n = mesh.face_normal(t);
            assert!(dot(n, n).sqrt() > 1e-12, "triangle {t} has no area");
        }
        mesh.positions.len() as i64 - (directed.len() / 2) as i64 + mesh.triangles.len() as i64
    }

    #[test]
    fn a_sphere_is_closed_has_its_volume_and_outward_normals() {
        let (c, r) = ([0.5, 0.5, 0.5], 0.3);
        let mesh = surface(&balls(&[(c, r)], 0.02), 0.0);
        assert_eq!(check_closed(&mesh), 2, "a sphere has Euler characteristic 2");
        let exact = 4.0 / 3.0 * std::f64::consts::PI * (r as f64).powi(3);
        assert!((mesh.volume() / exact - 1.0).abs() < 0.01, "{} vs {exact}", mesh.volume());
        for (p, n) in mesh.positions.iter().zip(&mesh.normals) {
            assert!(dot(*n, sub(*p, c)) > 0.0, "a normal points inwards");
        }
        for t in 0..mesh.triangles.len() {
            let centre = mesh.positions[mesh.triangles[t][0] as usize];
            assert!(dot(mesh.face_normal(t), sub(centre, c)) > 0.0, "triangle {t} winds inwards");
        }
    }

    #[test]
    fn two_bodies_are_two_closed_surfaces() {
        let mesh = surface(&balls(&[([0.3, 0.3, 0.3], 0.15), ([0.7, 0.65, 0.7], 0.2)], 0.01), 0.0);
        assert_eq!(check_closed(&mesh), 4);
        let exact = 4.0 / 3.0 * std::f64::consts::PI * (0.15f64.powi(3) + 0.2f64.powi(3));
        assert!((mesh.volume() / exact - 1.0).abs() < 0.01);
    }

    #[test]
    fn every_case_closes_random_fields_and_saddles() {
        // Random values exercise all 256 cases, the ambiguous faces and cubes included.
        let mut seed = 2463534242u32;
        let mut random = move || {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            seed as f32 / u32::MAX as f32 - 0.5
        };
        let n = 24;
        let mut grid = ScalarGrid { origin: [0.0; 3], spacing: 1.0, dims: [n, n, n], values: vec![0.0; n * n * n] };
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    let border = [i, j, k].iter().any(|&x| x == 0 || x == n - 1);
                    let index = grid.index(i, j, k);
                    grid.values[index] = if border { -1.0 } else { random() };
                }
            }
        }
        let mesh = surface(&grid, 0.0);
        assert!(mesh.triangles.len() > 1000);
        check_closed(&mesh);
        assert!(mesh.volume() > 0.0);
        for mask in 0..256 {
            let edges: usize = table()[mask].len();
            assert_eq!(edges == 0, mask == 0 || mask == 255, "case {mask}");
        }
    }

    #[test]
    fn obj_and_ply_list_every_vertex_and_triangle() {
        let mesh = surface(&balls(&[([0.5; 3], 0.3)], 0.1), 0.0);
        let mut obj = Vec::new();
        mesh.write_obj(&mut obj).unwrap();
        let obj = String::from_utf8(obj).unwrap();
        assert_eq!(obj.lines().filter(|l| l.starts_with("v ")).count(), mesh.positions.len());
        assert_eq!(obj.lines().filter(|l| l.starts_with("f ")).count(), mesh.triangles.len());
        let mut ply = Vec::new();
        mesh.write_ply(&mut ply).unwrap();
        let end = ply.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
        assert_eq!(ply.len() - end, mesh.positions.len() * 24 + mesh.triangles.len() * 13);
    }
}
