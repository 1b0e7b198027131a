//! Walls and obstacles.
//!
//! Two models, usable together:
//!
//! * **Box walls** (Müller 2003, §5): a particle that leaves the container box is pushed back
//!   onto its face and the normal component of its velocity is reflected, scaled by a
//!   restitution factor. Cheap, but the fluid next to a wall lacks neighbours and is
//!   under-dense there.
//! * **Boundary particles** (Akinci, Ihmsen, Akinci, Solenthaler & Teschner 2012, "Versatile
//!   rigid-fluid coupling for incompressible SPH"): solids are sampled as static particles that
//!   add ψ_b W(x_i − x_b) to the fluid density and push back through the pressure force
//!   a_i = −Σ_b ψ_b (p_i/ρ_i²) ∇W(x_i − x_b) (the fluid pressure mirrored onto the boundary).
//!   Walls are sampled in layers as thick as the support radius on the fluid's own lattice, so
//!   ψ_b = ρ0·V_b with V_b the lattice cell volume calibrated like the fluid mass: a fluid
//!   particle next to a wall sees exactly the neighbourhood it would see in the bulk and sits at
//!   ρ0 with no density deficit. (Akinci's ψ_b = ρ0 / Σ_k W_bk is meant for a single layer of
//!   samples; on a thick layer it over-weights the layer that faces the fluid.)

use std::sync::Arc;

use glam::Vec3;

pub use crate::solid::SolidMesh;
use crate::vector::Vector;

/// A solid region.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape<V: Vector> {
    /// An axis-aligned box from `lo` to `hi`.
    Box {
        /// Lower corner.
        lo: V,
        /// Upper corner.
        hi: V,
    },
    /// A ball (a disc in 2D).
    Sphere {
        /// Centre.
        center: V,
        /// Radius.
        radius: f32,
    },
    /// A closed polygon (2D) or triangle mesh (3D) ([`SolidMesh`]; its dimension is the
    /// scene's, checked where the shape is made).
    Mesh(Arc<SolidMesh>),
}

impl<V: Vector> Shape<V> {
    /// Signed distance to the surface: negative inside the solid.
    pub fn signed_distance(&self, p: V) -> f32 {
        match *self {
            Shape::Mesh(ref surface) => surface.signed_distance(Vec3::from_array(p.to_xyz())),
            Shape::Box { lo, hi } => {
                let center = (lo + hi) * 0.5;
                let half = (hi - lo) * 0.5;
                let mut outside = 0.0f32;
                let mut inside = f32::NEG_INFINITY;
                for a in 0..V::DIM {
                    let q = (p.get(a) - center.get(a)).abs() - half.get(a);
                    outside += q.max(0.0).powi(2);
                    inside = inside.max(q);
                }
                outside.sqrt() + inside.min(0.0)
            }
            Shape::Sphere { center, radius } => (p - center).length() - radius,
        }
    }

    /// The axis-aligned bounding box (lower, upper corner).
    pub fn bounds(&self) -> (V, V) {
        match *self {
            Shape::Box { lo, hi } => (lo, hi),
            Shape::Sphere { center, radius } => (center - V::splat(radius), center + V::splat(radius)),
            Shape::Mesh(ref surface) => (V::from_fn(|a| surface.lo[a]), V::from_fn(|a| surface.hi[a])),
        }
    }

    /// Whether `p` lies inside the solid: a box or sphere includes its surface (signed distance
    /// ≤ 0); a mesh decides by the bounding box and the winding number (above ½), without the
    /// distance, so a point exactly on its surface may fall either way.
    pub fn contains(&self, p: V) -> bool {
        match self {
            Shape::Mesh(surface) => surface.contains(Vec3::from_array(p.to_xyz())),
            _ => self.signed_distance(p) <= 0.0,
        }
    }

    /// How deep `p` lies inside the solid (−signed distance), or None outside; a mesh runs
    /// its inside test once, then only the distance.
    pub fn depth(&self, p: V) -> Option<f32> {
        match self {
            Shape::Mesh(surface) => {
                let q = Vec3::from_array(p.to_xyz());
                surface.contains(q).then(|| surface.distance(q))
            }
            _ => Some(-self.signed_distance(p)).filter(|&d| d >= 0.0),
        }
    }
}

/// Müller's box walls: keep particles inside `lo..hi`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxWalls<V: Vector> {
    /// Lower corner of the container.
    pub lo: V,
    /// Upper corner of the container.
    pub hi: V,
    /// Fraction of the normal velocity kept (and reversed) on contact, 0..=1.
    pub restitution: f32,
}

impl<V: Vector> BoxWalls<V> {
    /// Pushes `x` back inside and reflects the normal velocity; returns whether it touched.
    #[inline(always)]
    pub fn collide(&self, x: &mut V, v: &mut V) -> bool {
        let mut touched = false;
        for a in 0..V::DIM {
            let (lo, hi) = (self.lo.get(a), self.hi.get(a));
            let p = x.get(a);
            if p < lo {
                x.set(a, lo);
                if v.get(a) < 0.0 {
                    v.set(a, -self.restitution * v.get(a));
                }
                touched = true;
            } else if p > hi {
                x.set(a, hi);
                if v.get(a) > 0.0 {
                    v.set(a, -self.restitution * v.get(a));
                }
                touched = true;
            }
        }
        touched
    }
}

/// Boundary particles: the container's walls, the obstacles and the rigid bodies' samples.
#[derive(Debug, Clone, Default)]
pub struct BoundaryParticles<V: Vector> {
    /// Positions.
    pub position: Vec<V>,
    /// ψ_b = ρ0 V_b (kg), the mass each boundary particle stands for.
    pub psi: Vec<f32>,
    /// Unit normal of the wall surface nearest each particle, pointing into the fluid.
    pub normal: Vec<V>,
    /// Distance of each particle behind that surface (m, ≥ 0).
    pub depth: Vec<f32>,
    /// Velocity of the wall each particle belongs to (m/s): zero for walls at rest. A wall
    /// moving along itself (a Couette plate, a periodic belt) is the same wall at every
    /// instant; a rigid body's particles move with it ([`crate::bodies`]).
    pub velocity: Vec<V>,
    /// The solid each particle samples: [`CONTAINER`] for the container's walls, `k + 1` for
    /// the scene's obstacle `k`, then the rigid bodies. The fluid's loads are summed per solid
    /// ([`crate::World::loads`]).
    pub solid: Vec<u32>,
    /// For a rigid body's particle, its index among the bodies' samples (where its position
    /// in the body's frame is kept); [`STATIC`] for the others.
    pub point: Vec<u32>,
    /// In a periodic domain, per particle, where its rigid body puts it minus where it is kept
    /// (wrapped into the period along the periodic axes): a whole number of periods per axis,
    /// zero for the others. The arm of its load about the body's centre is taken from
    /// [`BoundaryParticles::lever`]. Empty when no body particle is wrapped.
    pub shift: Vec<V>,
    /// Whether any particle has a velocity (moving walls, bodies): the wall terms then take the
    /// fluid's velocity relative to the wall's.
    pub moving: bool,
}

/// [`BoundaryParticles::point`] of a particle that is not a body's.
pub const STATIC: u32 = u32::MAX;

/// The solid index of the container's walls in [`BoundaryParticles::solid`].
pub const CONTAINER: u32 = 0;

impl<V: Vector> BoundaryParticles<V> {
    /// Number of boundary particles.
    pub fn len(&self) -> usize {
        self.position.len()
    }

    /// True when there are none.
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    /// Where particle `b` stands for its solid's load (the torque's arm): its position, or
    /// for a body particle wrapped into a periodic domain, where its body puts it.
    #[inline(always)]
    pub fn lever(&self, b: usize) -> V {
        if self.shift.is_empty() {
            self.position[b]
        } else {
            self.position[b] + self.shift[b]
        }
    }

    /// Puts every array in the order `order` (`order[k]` = the old index of new slot k).
    pub(crate) fn reorder(&mut self, order: &[u32]) {
        use crate::neighbors::reorder;
        let mut scratch = Vec::new();
        reorder(&mut self.position, &mut scratch, order);
        reorder(&mut self.normal, &mut scratch, order);
        reorder(&mut self.velocity, &mut scratch, order);
        if !self.shift.is_empty() {
            reorder(&mut self.shift, &mut scratch, order);
        }
        let mut scalars = Vec::new();
        reorder(&mut self.psi, &mut scalars, order);
        reorder(&mut self.depth, &mut scalars, order);
        let mut indices = Vec::new();
        reorder(&mut self.solid, &mut indices, order);
        reorder(&mut self.point, &mut indices, order);
    }

    /// Appends `other`'s particles.
    pub(crate) fn append(&mut self, other: &Self) {
        if !self.shift.is_empty() || !other.shift.is_empty() {
            self.shift.resize(self.len(), V::ZERO);
            if other.shift.is_empty() {
                self.shift.resize(self.len() + other.len(), V::ZERO);
            } else {
                self.shift.extend_from_slice(&other.shift);
            }
        }
        self.position.extend_from_slice(&other.position);
        self.psi.extend_from_slice(&other.psi);
        self.normal.extend_from_slice(&other.normal);
        self.depth.extend_from_slice(&other.depth);
        self.velocity.extend_from_slice(&other.velocity);
        self.solid.extend_from_slice(&other.solid);
        self.point.extend_from_slice(&other.point);
        self.moving |= other.moving;
    }

    /// The particles `keep` (indices, in the order given).
    pub fn select(&self, keep: &[usize]) -> Self {
        Self {
            position: keep.iter().map(|&b| self.position[b]).collect(),
            psi: keep.iter().map(|&b| self.psi[b]).collect(),
            normal: keep.iter().map(|&b| self.normal[b]).collect(),
            depth: keep.iter().map(|&b| self.depth[b]).collect(),
            velocity: keep.iter().map(|&b| self.velocity[b]).collect(),
            solid: keep.iter().map(|&b| self.solid[b]).collect(),
            point: keep.iter().map(|&b| self.point[b]).collect(),
            shift: if self.shift.is_empty() { Vec::new() } else { keep.iter().map(|&b| self.shift[b]).collect() },
            moving: self.moving,
        }
    }

    /// Adds samples of solid `index` with ψ = `psi` each, behind the surface of the solid whose
    /// signed distance (negative inside the solid) is `solid`: their normals are ∇`solid` (by
    /// central differences) and their depths −`solid`.
    pub fn extend(&mut self, positions: impl IntoIterator<Item = V>, psi: f32, index: u32, solid: impl Fn(V) -> f32) {
        for p in positions {
            let depth = (-solid(p)).max(0.0);
            let eps = 1e-4 * (1.0 + p.length());
            let gradient = V::from_fn(|a| {
                let (mut ahead, mut behind) = (p, p);
                ahead.set(a, p.get(a) + eps);
                behind.set(a, p.get(a) - eps);
                (solid(ahead) - solid(behind)) / (2.0 * eps)
            });
            let length = gradient.length();
            self.position.push(p);
            self.psi.push(psi);
            self.normal.push(if length > 0.0 { gradient / length } else { V::ZERO });
            self.depth.push(depth);
            self.velocity.push(V::ZERO);
            self.solid.push(index);
            self.point.push(STATIC);
            if !self.shift.is_empty() {
                self.shift.push(V::ZERO);
            }
        }
    }
}

/// The lattice coordinates along one axis of a container `lo..hi` with spacing `dx`:
/// the interior points `lo + (i + ½)dx` and `layers` points beyond each face
/// (`lo − (k + ½)dx`, `hi + (k + ½)dx`), with a flag telling which are outside.
fn axis_samples(lo: f32, hi: f32, dx: f32, layers: usize) -> Vec<(f32, bool)> {
    let interior = (((hi - lo) / dx) + 1e-3).floor().max(0.0) as usize;
    let mut out = Vec::with_capacity(interior + 2 * layers);
    for k in (0..layers).rev() {
        out.push((lo - (k as f32 + 0.5) * dx, true));
    }
    out.extend((0..interior).map(|i| (lo + (i as f32 + 0.5) * dx, false)));
    out.extend((0..layers).map(|k| (hi + (k as f32 + 0.5) * dx, true)));
    out
}

/// Samples the walls of the container `lo..hi` (all faces closed) as `layers` layers of
/// particles on the lattice of spacing `dx` that the fluid uses (`lo + (i + ½)dx`), so the
/// first layer sits `dx` from the first fluid row.
pub(crate) fn sample_container_walls<V: Vector>(lo: V, hi: V, dx: f32, layers: usize) -> Vec<V> {
    let axes: Vec<Vec<(f32, bool)>> = (0..V::DIM).map(|a| axis_samples(lo.get(a), hi.get(a), dx, layers)).collect();
    let mut out = Vec::new();
    let nz = if V::DIM == 3 { axes[2].len() } else { 1 };
    for k in 0..nz {
        for (y, y_out) in &axes[1] {
            for (x, x_out) in &axes[0] {
                let z_out = V::DIM == 3 && axes[2][k].1;
                if *x_out || *y_out || z_out {
                    out.push(V::from_fn(|a| match a {
                        0 => *x,
                        1 => *y,
                        _ => axes[2][k].0,
                    }));
                }
            }
        }
    }
    out
}

/// Points of the lattice `origin + (i + ½)dx` inside the box `lo..hi` (closed), for which
/// `keep` is true.
pub(crate) fn lattice_points<V: Vector>(origin: V, dx: f32, lo: V, hi: V, mut keep: impl FnMut(V) -> bool) -> Vec<V> {
    let mut out = Vec::new();
    visit_lattice(origin, dx, lo, hi, |p| {
        if keep(p) {
            out.push(p);
        }
    });
    out
}

/// Calls `visit` with each lattice point `origin + (i + ½)dx` in the box `lo..hi`, x fastest,
/// then y, then z: the order of [`lattice_points`].
pub(crate) fn visit_lattice<V: Vector>(origin: V, dx: f32, lo: V, hi: V, mut visit: impl FnMut(V)) {
    let range = |a: usize| {
        let first = ((lo.get(a) - origin.get(a)) / dx - 0.5 - 1e-4).ceil() as i64;
        let last = ((hi.get(a) - origin.get(a)) / dx - 0.5 + 1e-4).floor() as i64;
        first..=last
    };
    let coord = |a: usize, i: i64| origin.get(a) + (i as f32 + 0.5) * dx;
    let zs = if V::DIM == 3 { range(2) } else { 0..=0 };
    for k in zs {
        for j in range(1) {
            for i in range(0) {
                visit(V::from_fn(|a| match a {
                    0 => coord(0, i),
                    1 => coord(1, j),
                    _ => coord(2, k),
                }));
            }
        }
    }
}

/// Samples the solid `shape` as the lattice points (`origin + (i + ½)dx`) inside it that lie
/// within `thickness` of its surface: a shell the fluid's kernel cannot see through.
pub(crate) fn sample_solid<V: Vector>(shape: &Shape<V>, origin: V, dx: f32, thickness: f32) -> Vec<V> {
    let (lo, hi) = shape.bounds();
    lattice_points(origin, dx, lo, hi, |p| shape.depth(p).is_some_and(|d| d < thickness))
}

/// Samples a rigid body's `shape` on a lattice of its own: its bounding box cut into
/// n_a = max(1, round(size_a/dx)) equal cells along each axis, the cells' centres inside the
/// shape within `thickness` of its surface. Returns them with the cell's volume over dx^d: a
/// particle stands for that many fluid particles' mass. A box's faces lie half a
/// cell outside its first layer wherever the box stands, as the container's walls lie half a
/// spacing outside theirs; on the fluid's lattice a face lies anywhere from 0 to 1 spacing out,
/// and the fluid, which keeps about a spacing from the first layer, sees the body that much
/// larger or smaller.
pub(crate) fn sample_body<V: Vector>(shape: &Shape<V>, dx: f32, thickness: f32) -> (Vec<V>, f32) {
    let (lo, hi) = shape.bounds();
    let cells = V::from_fn(|a| ((hi.get(a) - lo.get(a)) / dx).round().max(1.0));
    let cell = V::from_fn(|a| (hi.get(a) - lo.get(a)) / cells.get(a));
    let count = |a: usize| if a < V::DIM { cells.get(a) as usize } else { 1 };
    let mut out = Vec::new();
    for k in 0..count(2) {
        for j in 0..count(1) {
            for i in 0..count(0) {
                let index = [i, j, k];
                let p = V::from_fn(|a| lo.get(a) + (index[a] as f32 + 0.5) * cell.get(a));
                if shape.depth(p).is_some_and(|d| d < thickness) {
                    out.push(p);
                }
            }
        }
    }
    (out, (0..V::DIM).map(|a| cell.get(a) / dx).product())
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{Vec2, Vec3A};

    #[test]
    fn signed_distances() {
        let b = Shape::Box { lo: Vec2::ZERO, hi: Vec2::ONE };
        assert!((b.signed_distance(Vec2::splat(0.5)) + 0.5).abs() < 1e-6);
        assert!((b.signed_distance(Vec2::new(2.0, 0.5)) - 1.0).abs() < 1e-6);
        assert!((b.signed_distance(Vec2::new(2.0, 2.0)) - 2f32.sqrt()).abs() < 1e-6);
        let s = Shape::Sphere { center: Vec3A::ZERO, radius: 1.0 };
        assert!((s.signed_distance(Vec3A::new(0.0, 3.0, 0.0)) - 2.0).abs() < 1e-6);
    }

    #[test]
    fn a_cube_mesh_samples_the_same_shell_as_the_box() {
        let cube = SolidMesh::from_obj("cube.obj", crate::solid::tests::CUBE_OBJ).unwrap();
        let (scale, offset) = (Vec3::new(0.3, 0.2, 0.4), Vec3::new(0.5, 0.0, 0.25));
        let mesh = Shape::Mesh(Arc::new(cube.transformed(scale, offset)));
        let lo = Vec3A::from(offset);
        let solid = Shape::Box { lo, hi: lo + Vec3A::from(scale) };
        let (dx, thickness) = (0.05, 0.1);
        let a = sample_solid(&mesh, Vec3A::ZERO, dx, thickness);
        let b = sample_solid(&solid, Vec3A::ZERO, dx, thickness);
        assert!(!b.is_empty());
        assert_eq!(a, b);
        // And a polygon square the square's.
        let square = SolidMesh::polygon("square", &[[0.2, 0.1], [0.6, 0.1], [0.6, 0.4], [0.2, 0.4]]).unwrap();
        let a = sample_solid(&Shape::Mesh(Arc::new(square)), Vec2::ZERO, dx, thickness);
        let b =
            sample_solid(&Shape::Box { lo: Vec2::new(0.2, 0.1), hi: Vec2::new(0.6, 0.4) }, Vec2::ZERO, dx, thickness);
        assert_eq!(a, b);
    }

    #[test]
    fn container_walls_continue_the_fluid_lattice() {
        let dx = 0.1;
        let walls = sample_container_walls(Vec2::ZERO, Vec2::new(1.0, 0.5), dx, 2);
        // (10 + 4) x (5 + 4) lattice minus the 10 x 5 interior.
        assert_eq!(walls.len(), 14 * 9 - 50);
        assert!(walls.iter().all(|p| p.x < 0.0 || p.x > 1.0 || p.y < 0.0 || p.y > 0.5));
        let min = walls.iter().fold(Vec2::splat(9.0), |m, &p| m.min(p));
        assert!((min - Vec2::splat(-0.15)).abs().max_element() < 1e-6);
        let walls3 = sample_container_walls(Vec3A::ZERO, Vec3A::ONE, 0.25, 1);
        assert_eq!(walls3.len(), 6 * 6 * 6 - 4 * 4 * 4);
    }

    #[test]
    fn sphere_shell_is_thick_and_inside() {
        let s = Shape::Sphere { center: Vec3A::splat(0.5), radius: 0.3 };
        let pts = sample_solid(&s, Vec3A::ZERO, 0.02, 0.04);
        assert!(!pts.is_empty());
        for p in &pts {
            let d = s.signed_distance(*p);
            assert!(d <= 0.0 && d > -0.04);
        }
        let grid = lattice_points(Vec2::ZERO, 0.1, Vec2::ZERO, Vec2::ONE, |_| true);
        assert_eq!(grid.len(), 100);
    }

    #[test]
    fn box_walls_reflect() {
        let w = BoxWalls { lo: Vec2::ZERO, hi: Vec2::ONE, restitution: 0.5 };
        let mut x = Vec2::new(-0.1, 0.5);
        let mut v = Vec2::new(-2.0, 1.0);
        assert!(w.collide(&mut x, &mut v));
        assert_eq!(x, Vec2::new(0.0, 0.5));
        assert_eq!(v, Vec2::new(1.0, 1.0));
        let mut y = Vec2::splat(0.5);
        assert!(!w.collide(&mut y, &mut v));
    }
}
