//! Fluid that comes and goes: emitters, which create particles in whole lattice layers on a
//! face, and sinks, which remove the particles that enter a region or leave through an open
//! face of the domain (SPlisHSPlasH's emitters, PySPH's inlets and outlets).
//!
//! An emitter is a face — a segment in 2D, a rectangle or a disc in 3D — with an inflow
//! velocity u along its normal n = u/|u|. Its particles are the face's lattice points at the
//! spacing dx, created a layer at a time: when the newest layer has travelled dx from the face,
//! the next is created dx behind it (at the distance it has travelled beyond dx, so the layers
//! stay exactly dx apart). The inflow therefore has the lattice's density ρ0 and carries the
//! mass flux ρ0 |u| A, with A the face's lattice area (the points × dx^(d−1)).
//!
//! The particles within ⌈h/dx⌉·dx of the face (the emitter's *held zone*) move at u whatever
//! the forces on them, as PySPH's inlet particles do: the layers behind the fluid that leaves
//! the zone give it its full kernel support at ρ0, so it enters at the rest density, and the
//! zone's particles, which have no fluid behind them, are not pulled back by their own low
//! density. The zone holds while the emitter runs, and until its last layer has left it.
//!
//! A sink removes, at the end of each step, every particle inside its region, or beyond its
//! face of the domain: an open face has no wall (no boundary particles, no box wall), so the
//! fluid flows out through it.
//!
//! Particle ids stay unique and increasing: a created particle takes the next id
//! ([`Flow::next_id`]), a removed one's id is not used again. Creation and removal run
//! serially, in the particles' order, so a run stays bit-identical on any number of threads.

use crate::boundary::Shape;
use crate::vector::Vector;

/// The face of an emitter, centred on [`Emitter::center`] and normal to its velocity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Face {
    /// In 2D a segment `width` long; in 3D a rectangle `width` × `height` (m), `width` along the
    /// first of the two axes other than the normal's main axis, `height` along the second
    /// (normal along x: width along y, height along z; along y: x and z; along z: x and y),
    /// made orthogonal to the normal when it is oblique.
    Rectangle {
        /// The side along the face's first tangent (m).
        width: f32,
        /// The side along its second tangent (m; unused in 2D).
        height: f32,
    },
    /// A disc of `radius` (m): in 2D the segment of its diameter.
    Disc {
        /// Radius (m).
        radius: f32,
    },
}

/// A face that creates fluid particles at a velocity, from `start` to `stop`.
#[derive(Debug, Clone, PartialEq)]
pub struct Emitter<V: Vector> {
    /// Centre of the face (m), where the particles appear.
    pub center: V,
    /// Inflow velocity u (m/s); the face is normal to it.
    pub velocity: V,
    /// The face's shape.
    pub face: Face,
    /// When the first layer is created (s).
    pub start: f64,
    /// When the emitter stops creating layers (s; infinite: never).
    pub stop: f64,
}

impl<V: Vector> Emitter<V> {
    /// An emitter running from the start of the run, with no end.
    pub fn new(center: V, velocity: V, face: Face) -> Self {
        Self { center, velocity, face, start: 0.0, stop: f64::INFINITY }
    }

    /// The unit normal n = u/|u| and two tangents completing an orthonormal basis (the second
    /// is zero in 2D).
    pub fn basis(&self) -> (V, V, V) {
        let n = self.velocity * (1.0 / self.velocity.length());
        if V::DIM == 2 {
            return (n, V::from_fn(|a| [-n.get(1), n.get(0)][a]), V::ZERO);
        }
        // The normal's main axis, and the other two in order.
        let main = (0..3).max_by(|&a, &b| n.get(a).abs().total_cmp(&n.get(b).abs())).unwrap_or(0);
        let others: Vec<usize> = (0..3).filter(|&a| a != main).collect();
        let axis = |a: usize| V::from_fn(|b| f32::from(a == b));
        let orthogonal = |e: V, against: &[V]| {
            let mut t = e;
            for &u in against {
                t = t - u * t.dot(u);
            }
            t * (1.0 / t.length())
        };
        let t1 = orthogonal(axis(others[0]), &[n]);
        let t2 = orthogonal(axis(others[1]), &[n, t1]);
        (n, t1, t2)
    }

    /// The face's lattice points, relative to the centre: (i + ½)dx along each tangent inside
    /// the face, so that a rectangle w wide holds round(w/dx) points across it.
    pub fn face_points(&self, dx: f32) -> Vec<V> {
        let (_, t1, t2) = self.basis();
        let (half1, half2, radius) = match self.face {
            Face::Rectangle { width, height } => (0.5 * width, 0.5 * height, f32::INFINITY),
            Face::Disc { radius } => (radius, radius, radius),
        };
        let along = |half: f32| {
            let n = (2.0 * half / dx).round().max(1.0) as i64;
            (0..n).map(move |i| (i as f32 + 0.5) * dx - 0.5 * n as f32 * dx)
        };
        let mut out = Vec::new();
        let seconds: Vec<f32> = if V::DIM == 2 { vec![0.0] } else { along(half2).collect() };
        for &b in &seconds {
            for a in along(half1) {
                if a * a + b * b <= radius * radius * (1.0 + 1e-6) {
                    out.push(t1 * a + t2 * b);
                }
            }
        }
        out
    }

    /// The face's half extents along its tangents (m), and its radius for a disc.
    fn extents(&self, dx: f32) -> (f32, f32, f32) {
        let snap = |half: f32| 0.5 * (2.0 * half / dx).round().max(1.0) * dx;
        match self.face {
            Face::Rectangle { width, height } => (snap(0.5 * width), snap(0.5 * height), f32::INFINITY),
            Face::Disc { radius } => (snap(radius), snap(radius), radius),
        }
    }
}

/// Where particles are removed.
#[derive(Debug, Clone, PartialEq)]
pub enum Sink<V: Vector> {
    /// Every particle inside the region.
    Region(Shape<V>),
    /// The domain's face on `axis` (the upper one if `upper`), made open: no wall, and every
    /// particle beyond it is removed.
    Face {
        /// 0, 1 or 2 for x, y, z.
        axis: usize,
        /// The face at the domain's upper corner.
        upper: bool,
    },
}

/// The particles an emitter's held zone moves at its velocity ([`crate::emitters`]).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Zone<V: Vector> {
    center: V,
    normal: V,
    tangents: (V, V),
    /// Half extents along the tangents, and the disc's radius (infinite for a rectangle).
    half: (f32, f32, f32),
    /// The zone's depth along the normal (m).
    depth: f32,
    /// Distance tolerance (m).
    tolerance: f32,
    /// The velocity it holds its particles at.
    pub velocity: V,
}

impl<V: Vector> Zone<V> {
    /// Whether the particle at `x` is held.
    #[inline(always)]
    pub fn holds(&self, x: V) -> bool {
        let d = x - self.center;
        let s = d.dot(self.normal);
        if !(s >= -self.tolerance && s < self.depth) {
            return false;
        }
        let (a, b) = (d.dot(self.tangents.0), d.dot(self.tangents.1));
        let (h1, h2, r) = self.half;
        let t = self.tolerance;
        a.abs() <= h1 + t && b.abs() <= h2 + t && (r.is_infinite() || a * a + b * b <= (r + t) * (r + t))
    }
}

/// An emitter at run time: its basis and lattice, and how far its newest layer has travelled.
#[derive(Debug, Clone)]
struct Running<V: Vector> {
    emitter: Emitter<V>,
    normal: V,
    speed: f32,
    points: Vec<V>,
    zone: Zone<V>,
    /// How far the newest layer has moved from the face (m); `None` before the first.
    travelled: Option<f64>,
}

/// What the emitters and sinks have done so far.
#[derive(Debug, Clone, PartialEq)]
pub struct Flow {
    /// The id the next created particle takes.
    pub next_id: u32,
    /// Particles created since the start of the run.
    pub created: u64,
    /// Particles removed since the start of the run.
    pub removed: u64,
    /// Per emitter, how far its newest layer has travelled from its face (m); NaN before its
    /// first layer.
    pub travelled: Vec<f64>,
}

/// The emitters and sinks of a world, and their counts.
#[derive(Debug, Clone)]
pub(crate) struct Openings<V: Vector> {
    emitters: Vec<Running<V>>,
    sinks: Vec<Sink<V>>,
    /// The domain, whose open faces the face sinks are.
    domain: (V, V),
    spacing: f32,
    rest_density: f32,
    next_id: u32,
    created: u64,
    removed: u64,
}

impl<V: Vector> Openings<V> {
    /// The run-time state of `emitters` and `sinks` for a world of spacing `dx`, support radius
    /// `h`, whose ids so far are below `next_id`.
    pub fn new(
        emitters: &[Emitter<V>],
        sinks: &[Sink<V>],
        domain: (V, V),
        (dx, h, rest_density): (f32, f32, f32),
        next_id: u32,
    ) -> Self {
        let emitters = emitters
            .iter()
            .map(|e| {
                let (normal, t1, t2) = e.basis();
                let zone = Zone {
                    center: e.center,
                    normal,
                    tangents: (t1, t2),
                    half: e.extents(dx),
                    depth: (h / dx).ceil().max(1.0) * dx,
                    tolerance: 1e-3 * dx,
                    velocity: e.velocity,
                };
                Running {
                    emitter: e.clone(),
                    normal,
                    speed: e.velocity.length(),
                    points: e.face_points(dx),
                    zone,
                    travelled: None,
                }
            })
            .collect();
        Self { emitters, sinks: sinks.to_vec(), domain, spacing: dx, rest_density, next_id, created: 0, removed: 0 }
    }

    /// The held zones at time `time` (s): those of the emitters that have started and whose last
    /// layer has not left the zone yet.
    pub fn zones(&self, time: f64, out: &mut Vec<Zone<V>>) {
        out.clear();
        for e in &self.emitters {
            let clear = e.emitter.stop + (e.zone.depth / e.speed) as f64;
            if e.travelled.is_some() && time < clear {
                out.push(e.zone);
            }
        }
    }

    /// Whether the particle at `x` is to be removed.
    #[inline]
    pub fn sinks(&self, x: V) -> bool {
        self.sinks.iter().any(|s| match s {
            Sink::Region(shape) => shape.contains(x),
            Sink::Face { axis, upper } => {
                if *upper {
                    x.get(*axis) > self.domain.1.get(*axis)
                } else {
                    x.get(*axis) < self.domain.0.get(*axis)
                }
            }
        })
    }

    /// The emitters, in the scene's order.
    pub fn emitters(&self) -> Vec<&Emitter<V>> {
        self.emitters.iter().map(|e| &e.emitter).collect()
    }

    /// Whether the domain's face on `axis` (the upper one if `upper`) is an open face sink.
    pub fn is_open(&self, axis: usize, upper: bool) -> bool {
        self.sinks.contains(&Sink::Face { axis, upper })
    }

    /// Whether there are any sinks.
    pub fn has_sinks(&self) -> bool {
        !self.sinks.is_empty()
    }

    /// The layers to create at the end of a step of `dt` that ends at `time`: each emitter's
    /// newest layer has moved |u| dt; an emitter that is due starts with a layer on its face,
    /// a running one creates a layer for every dx its newest layer has travelled. Appends the
    /// new particles' positions and velocities, and gives them their ids.
    pub fn emit(&mut self, dt: f32, time: f64, positions: &mut Vec<V>, velocities: &mut Vec<V>, ids: &mut Vec<u32>) {
        let dx = self.spacing as f64;
        let before = positions.len();
        for e in &mut self.emitters {
            if let Some(t) = &mut e.travelled {
                *t += e.speed as f64 * dt as f64;
            }
            if time >= e.emitter.stop {
                continue;
            }
            let mut layer = |offset: f64| {
                let base = e.emitter.center + e.normal * offset as f32;
                for &p in &e.points {
                    positions.push(base + p);
                    velocities.push(e.emitter.velocity);
                }
            };
            match &mut e.travelled {
                None if time >= e.emitter.start => {
                    layer(0.0);
                    e.travelled = Some(0.0);
                }
                None => {}
                Some(t) => {
                    while *t >= dx {
                        *t -= dx;
                        layer(*t);
                    }
                }
            }
        }
        let created = positions.len() - before;
        ids.extend(self.next_id..self.next_id + created as u32);
        self.next_id += created as u32;
        self.created += created as u64;
    }

    /// Counts `n` removed particles.
    pub fn count_removed(&mut self, n: usize) {
        self.removed += n as u64;
    }

    /// The rest density new particles start at.
    pub fn rest_density(&self) -> f32 {
        self.rest_density
    }

    /// The counts and the emitters' progress.
    pub fn flow(&self) -> Flow {
        Flow {
            next_id: self.next_id,
            created: self.created,
            removed: self.removed,
            travelled: self.emitters.iter().map(|e| e.travelled.unwrap_or(f64::NAN)).collect(),
        }
    }

    /// Continues from `flow` (of a run of the same scene); false if it has another number of
    /// emitters.
    pub fn restore(&mut self, flow: &Flow) -> bool {
        if flow.travelled.len() != self.emitters.len() {
            return false;
        }
        self.next_id = flow.next_id;
        self.created = flow.created;
        self.removed = flow.removed;
        for (e, &t) in self.emitters.iter_mut().zip(&flow.travelled) {
            e.travelled = (!t.is_nan()).then_some(t);
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{Vec2, Vec3A};

    #[test]
    fn faces_hold_whole_lattice_rows() {
        let e = Emitter::new(Vec2::new(0.0, 1.0), Vec2::new(2.0, 0.0), Face::Rectangle { width: 0.1, height: 0.0 });
        let points = e.face_points(0.02);
        assert_eq!(points.len(), 5);
        // Along y, (i + ½)dx about the centre: ±0.04, ±0.02, 0.
        let mut ys: Vec<f32> = points.iter().map(|p| p.y).collect();
        ys.sort_by(f32::total_cmp);
        for (y, want) in ys.iter().zip([-0.04, -0.02, 0.0, 0.02, 0.04]) {
            assert!((y - want).abs() < 1e-6, "{ys:?}");
        }
        let rect = Emitter::new(Vec3A::ZERO, Vec3A::new(0.0, -1.0, 0.0), Face::Rectangle { width: 0.1, height: 0.04 });
        let (n, t1, t2) = rect.basis();
        assert_eq!((n, t1.abs(), t2.abs()), (Vec3A::new(0.0, -1.0, 0.0), Vec3A::X, Vec3A::Z));
        assert_eq!(rect.face_points(0.02).len(), 5 * 2);
        let disc = Emitter::new(Vec3A::ZERO, Vec3A::new(0.0, 0.0, 3.0), Face::Disc { radius: 0.05 });
        let points = disc.face_points(0.01);
        // The lattice points of a disc of 5 spacings' radius: close to π r²/dx².
        assert!((points.len() as f32 - std::f32::consts::PI * 25.0).abs() < 8.0, "{}", points.len());
        assert!(points.iter().all(|p| p.length() <= 0.05 + 1e-6 && p.z == 0.0));
    }

    #[test]
    fn oblique_normals_get_an_orthonormal_basis() {
        let e = Emitter::new(Vec3A::ZERO, Vec3A::new(1.0, 2.0, -0.5), Face::Disc { radius: 0.1 });
        let (n, t1, t2) = e.basis();
        for (a, b) in [(n, t1), (n, t2), (t1, t2)] {
            assert!(a.dot(b).abs() < 1e-6);
        }
        for v in [n, t1, t2] {
            assert!((v.length() - 1.0).abs() < 1e-6);
        }
    }

    #[test]
    fn layers_are_created_a_spacing_apart() {
        let e = Emitter::new(Vec2::ZERO, Vec2::new(1.0, 0.0), Face::Rectangle { width: 0.04, height: 0.0 });
        let mut o = Openings::new(&[e], &[], (Vec2::splat(-1.0), Vec2::splat(1.0)), (0.01, 0.02, 1000.0), 7);
        let (mut x, mut v, mut id) = (Vec::new(), Vec::new(), Vec::new());
        o.emit(0.0, 0.0, &mut x, &mut v, &mut id);
        assert_eq!((x.len(), id.clone()), (4, vec![7, 8, 9, 10]));
        // The held particles move with the layer: 0.003 m per step.
        let mut time = 0.0;
        for _ in 0..10 {
            for p in &mut x {
                *p += Vec2::new(0.003, 0.0);
            }
            time += 0.003;
            o.emit(0.003, time, &mut x, &mut v, &mut id);
        }
        // 0.03 m travelled: three more layers, every layer a spacing behind the one before.
        assert_eq!(x.len(), 16);
        let mut columns: Vec<f32> = x.iter().map(|p| p.x).collect();
        columns.sort_by(f32::total_cmp);
        columns.dedup_by(|a, b| (*a - *b).abs() < 1e-6);
        for pair in columns.windows(2) {
            assert!((pair[1] - pair[0] - 0.01).abs() < 1e-5, "{columns:?}");
        }
        assert_eq!(o.flow().created, 16);
        assert_eq!(*id.last().unwrap(), 22);
        assert!(v.iter().all(|&u| u == Vec2::new(1.0, 0.0)));
    }

    #[test]
    fn zones_hold_the_face_and_its_depth_only_while_running() {
        let mut e = Emitter::new(Vec2::ZERO, Vec2::new(0.0, -2.0), Face::Rectangle { width: 0.1, height: 0.0 });
        e.stop = 1.0;
        let mut o = Openings::new(&[e], &[], (Vec2::splat(-1.0), Vec2::splat(1.0)), (0.01, 0.02, 1000.0), 0);
        let mut zones = Vec::new();
        o.zones(0.0, &mut zones);
        assert!(zones.is_empty(), "not started");
        o.emit(0.0, 0.0, &mut Vec::new(), &mut Vec::new(), &mut Vec::new());
        o.zones(0.5, &mut zones);
        let z = zones[0];
        assert!(z.holds(Vec2::new(0.0, 0.0)) && z.holds(Vec2::new(0.045, -0.019)));
        assert!(!z.holds(Vec2::new(0.0, -0.021)) && !z.holds(Vec2::new(0.06, -0.01)) && !z.holds(Vec2::new(0.0, 0.01)));
        // The last layer leaves the zone 0.02/2 s after the stop.
        o.zones(1.009, &mut zones);
        assert_eq!(zones.len(), 1);
        o.zones(1.011, &mut zones);
        assert!(zones.is_empty());
    }

    #[test]
    fn sinks_take_regions_and_what_is_beyond_an_open_face() {
        let sinks = [
            Sink::Region(Shape::Sphere { center: Vec2::new(0.5, 0.5), radius: 0.1 }),
            Sink::Face { axis: 0, upper: true },
        ];
        let o = Openings::new(&[], &sinks, (Vec2::ZERO, Vec2::ONE), (0.01, 0.02, 1000.0), 0);
        assert!(o.sinks(Vec2::new(0.55, 0.5)) && o.sinks(Vec2::new(1.001, 0.2)));
        assert!(!o.sinks(Vec2::new(0.3, 0.5)) && !o.sinks(Vec2::new(-0.1, 0.2)));
    }
}
