//! Measurements of a running world that validation and tests compare with experiments.

use crate::kernel::KernelPair;
use crate::vector::Vector;
use crate::world::World;

/// The surge front of a dam break along x (m): the largest x reached by liquid — a particle at
/// 60 % of the rest density or more, so isolated spray droplets ahead of the front do not count
/// — plus half a spacing (a particle stands for the cell around it).
pub fn surge_front<V: Vector>(world: &World<V>) -> f32 {
    let rho0 = world.params.rest_density;
    let x = world
        .fluid
        .position
        .iter()
        .zip(&world.fluid.density)
        .filter(|(_, &rho)| rho >= 0.6 * rho0)
        .map(|(p, _)| p.get(0))
        .fold(f32::NEG_INFINITY, f32::max);
    x + 0.5 * world.params.spacing
}

/// The free surface's height (m) over the horizontal `ranges` (boxes; their vertical extent is
/// ignored): the mean over the lattice columns (a spacing wide along each horizontal axis,
/// counted from each range's lower corner) of the highest fluid particle in the column, plus
/// half a spacing (a particle stands for the cell around it). Columns without fluid are left
/// out; NaN if every column is empty.
pub fn free_surface<V: Vector>(world: &World<V>, ranges: &[(V, V)]) -> f32 {
    let dx = world.params.spacing;
    let horizontal: Vec<usize> = (0..V::DIM).filter(|&a| a != 1).collect();
    let mut tops = Vec::new();
    for &(lo, hi) in ranges {
        let columns: Vec<usize> = horizontal.iter().map(|&a| ((hi.get(a) - lo.get(a)) / dx) as usize).collect();
        let start = tops.len();
        tops.resize(start + columns.iter().product::<usize>(), f32::MIN);
        'particles: for x in &world.fluid.position {
            let mut index = 0;
            for (&a, &n) in horizontal.iter().zip(&columns) {
                let c = ((x.get(a) - lo.get(a)) / dx).floor();
                if !(c >= 0.0 && (c as usize) < n) {
                    continue 'particles;
                }
                index = index * n + c as usize;
            }
            let top = &mut tops[start + index];
            *top = top.max(x.get(1));
        }
    }
    let filled: Vec<f32> = tops.into_iter().filter(|&t| t > f32::MIN).collect();
    filled.iter().sum::<f32>() / filled.len() as f32 + 0.5 * dx
}

/// The depth of water above the height `level` (m) over the horizontal `ranges` (boxes; their
/// vertical extent is ignored), by volume: the fluid's volume above `level` there over the
/// ranges' horizontal area, each particle standing for the cell of the lattice it was sampled
/// on (dx^d, so the lattice as sampled gives each region's depth exactly) and counted by the
/// part of that cell, a spacing high and centred on it, above `level`. At rest this is the
/// weight of the water above `level` per unit area over ρ0 g: the hydrostatic pressure at
/// `level`, so a floating body's draft is this at its bottom, whatever the free surface's
/// particles do (their kernel sums fall short of ρ0 and the top layers close up, so their mean
/// top reads below the water's level, [`free_surface`]). 0 if no range has any area.
pub fn depth_by_volume<V: Vector>(world: &World<V>, ranges: &[(V, V)], level: f32) -> f32 {
    let dx = world.params.spacing;
    let cell = dx.powi(V::DIM as i32) as f64;
    let horizontal = || (0..V::DIM).filter(|&a| a != 1);
    let (mut volume, mut area) = (0.0f64, 0.0f64);
    for &(lo, hi) in ranges {
        area += horizontal().map(|a| (hi.get(a) - lo.get(a)).max(0.0) as f64).product::<f64>();
        for x in &world.fluid.position {
            if horizontal().all(|a| x.get(a) >= lo.get(a) && x.get(a) < hi.get(a)) {
                let above = ((x.get(1) - level) / dx + 0.5).clamp(0.0, 1.0) as f64;
                volume += above * cell;
            }
        }
    }
    if area > 0.0 {
        (volume / area) as f32
    } else {
        0.0
    }
}

/// The particles within `reach` of the vertical line through `at` (its vertical coordinate
/// ignored): (squared horizontal distance, height, volume), the fluid's at m/ρ0 and the walls'
/// at ψ_b/ρ0 (the volume each stands for, so that their kernel sum is about 1 inside the water
/// and inside a wall).
fn near_line<V: Vector>(world: &World<V>, at: V, reach: f32) -> Vec<(f32, f32, f32)> {
    let rho0 = world.params.rest_density;
    let across = |p: V| -> f32 { (0..V::DIM).filter(|&a| a != 1).map(|a| (p.get(a) - at.get(a)).powi(2)).sum() };
    let fluid = world.fluid.position.iter().map(|&p| (p, world.fluid.mass / rho0));
    let walls = world.boundary.position.iter().zip(&world.boundary.psi).map(|(&p, &psi)| (p, psi / rho0));
    fluid.chain(walls).map(|(p, v)| (across(p), p.get(1), v)).filter(|&(r2, _, _)| r2 < reach * reach).collect()
}

/// The level (m, the height coordinate) of the water's surface on the vertical line through
/// `at` (its vertical coordinate ignored), as a wave probe reads it. Along the line, the kernel
/// sum Σ_j V_j W(x − x_j) of the fluid's and the walls' particles (V_j their volumes, as in
/// [`near_line`]) is the share of the space around a point that liquid or wall fills; the level
/// is where it first falls below one half going up from the lowest point at which it reaches
/// one half (the floor): the top of the water standing on the floor. It is DualSPHysics'
/// MeasureTool height (a threshold of half the liquid's mass on points along the line), with
/// the walls counted so that a dry floor reads its own level (the wall's surface, where its sum
/// is one half) and a layer on it its thickness; water not connected to the floor through
/// the line (spray, a jet passing over an air gap) and a lid above are not counted. Sampled
/// every quarter of a spacing and interpolated linearly between the last sample at or above one
/// half and the first below; NaN if no point of the line is that full.
pub fn surface_level<V: Vector>(world: &World<V>, at: V) -> f32 {
    let h = world.params.support_radius;
    let kernel = world.params.kernel.kernel(h, V::DIM);
    let near = near_line(world, at, h);
    let Some(bottom) = near.iter().map(|p| p.1).reduce(f32::min) else {
        return f32::NAN;
    };
    let top = near.iter().map(|p| p.1).fold(bottom, f32::max) + h;
    let fill = |y: f32| -> f32 { near.iter().map(|&(r2, py, v)| v * kernel.density(r2 + (py - y).powi(2))).sum() };
    let step = 0.25 * world.params.spacing;
    let (mut y, mut below, mut wet) = (bottom - h, 0.0f32, false);
    while y <= top {
        let f = fill(y);
        if f >= 0.5 {
            wet = true;
        } else if wet {
            // Between y − step (at or above one half) and y (below).
            return y - step * (0.5 - f) / (below - f).max(f32::MIN_POSITIVE);
        }
        below = f;
        y += step;
    }
    f32::NAN
}

/// The fluid's pressure (Pa) at the point `at`, as a pressure sensor reads it: the Shepard
/// (kernel-normalised) average Σ_j V_j p_j W_j / Σ_j V_j W_j over the fluid particles within
/// the support of `at`, V_j = m/ρ_j — the interpolation PySPH's SPHERIC test 2 uses for its
/// obstacle's sensors. The normalisation makes it exact for a uniform pressure, and it needs no
/// pressure on the walls' particles, so a sensor on a wall's face reads the liquid against it.
/// 0 (atmospheric) when no fluid particle is within the support: a dry sensor.
pub fn pressure_at<V: Vector>(world: &World<V>, at: V) -> f32 {
    let mut reading = [0.0];
    pressures_at(world, &[at], &mut reading);
    reading[0]
}

/// [`pressure_at`] of each of `points` into `readings` (as long as `points`), in one pass over
/// the fluid.
pub fn pressures_at<V: Vector>(world: &World<V>, points: &[V], readings: &mut [f32]) {
    let h = world.params.support_radius;
    let kernel = world.params.kernel.kernel(h, V::DIM);
    let fluid = &world.fluid;
    let mut sums = vec![(0.0f64, 0.0f64); points.len()];
    for ((p, &rho), &pressure) in fluid.position.iter().zip(&fluid.density).zip(&fluid.pressure) {
        if rho <= 0.0 {
            continue;
        }
        for ((weighted, weight), &at) in sums.iter_mut().zip(points) {
            let r2 = (*p - at).length_squared();
            if r2 < h * h {
                let w = (fluid.mass / rho * kernel.density(r2)) as f64;
                *weighted += w * pressure as f64;
                *weight += w;
            }
        }
    }
    for (reading, (weighted, weight)) in readings.iter_mut().zip(sums) {
        *reading = if weight > 0.0 { (weighted / weight) as f32 } else { 0.0 };
    }
}

/// The outline of a convex 2D body of particles: their convex hull grown by half a spacing
/// (each particle stands for the cell around it), measured from the particles' centroid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outline {
    /// Largest over smallest distance of the outline from the centroid (1 for a circle,
    /// √2·(1 + …) for a square).
    pub spread: f64,
    /// Enclosed area (m²): the hull's area + its perimeter × dx/2 + π(dx/2)².
    pub area: f64,
    /// The radius of the circle with that area (m).
    pub radius: f64,
}

/// [`Outline`] of the 2D points `x` (at least three, not all on a line) of spacing `dx`.
pub fn outline_2d(x: &[[f64; 2]], dx: f64) -> Option<Outline> {
    let mut p: Vec<[f64; 2]> = x.to_vec();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return None;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
    // Andrew's monotone chain: the lower then the upper hull, counter-clockwise.
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let points: Box<dyn Iterator<Item = &[f64; 2]>> =
            if pass == 0 { Box::new(p.iter()) } else { Box::new(p.iter().rev()) };
        for &q in points {
            while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0 {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    if hull.len() < 3 {
        return None;
    }
    let n = x.len() as f64;
    let c = x.iter().fold([0.0, 0.0], |s, q| [s[0] + q[0] / n, s[1] + q[1] / n]);
    let (mut area, mut perimeter) = (0.0, 0.0);
    let (mut far, mut near) = (0.0f64, f64::INFINITY);
    for k in 0..hull.len() {
        let (a, b) = (hull[k], hull[(k + 1) % hull.len()]);
        area += 0.5 * cross(c, a, b);
        let length = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        perimeter += length;
        far = far.max(((a[0] - c[0]).powi(2) + (a[1] - c[1]).powi(2)).sqrt());
        // The distance of the edge's line from the centroid (inside: the hull is convex).
        if length > 0.0 {
            near = near.min(cross(a, b, c).abs() / length);
        }
    }
    let half = 0.5 * dx;
    let area = area + perimeter * half + std::f64::consts::PI * half * half;
    Some(Outline { spread: (far + half) / (near + half), area, radius: (area / std::f64::consts::PI).sqrt() })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_outline_of_a_square_lattice_and_of_a_ring() {
        // 30 × 30 cells of spacing 1: area 900, spread (14.5·√2 + 0.5)/15.
        let square: Vec<[f64; 2]> = (0..900).map(|k| [(k % 30) as f64 + 0.5, (k / 30) as f64 + 0.5]).collect();
        let o = outline_2d(&square, 1.0).unwrap();
        assert!((o.area - 900.0).abs() < 1.0, "{o:?}");
        assert!((o.spread - (14.5 * 2f64.sqrt() + 0.5) / 15.0).abs() < 1e-9, "{o:?}");
        // A disc of radius 10 sampled on 400 points of its rim, spacing 0.
        let ring: Vec<[f64; 2]> = (0..400)
            .map(|k| {
                let t = k as f64 * std::f64::consts::TAU / 400.0;
                [10.0 * t.cos(), 10.0 * t.sin()]
            })
            .collect();
        let o = outline_2d(&ring, 0.0).unwrap();
        assert!((o.spread - 1.0).abs() < 1e-3 && (o.radius - 10.0).abs() < 1e-3, "{o:?}");
        assert!(outline_2d(&[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]], 1.0).is_none());
    }

    /// The lattice as sampled: the depth above any level in the water is the fill's height
    /// minus the level, on the lattice's planes and between them, in 2D and 3D; the surface
    /// estimate reads the fill's height too.
    #[test]
    fn the_depth_by_volume_of_a_tank_as_sampled() {
        use glam::{Vec2, Vec3A};
        let dx = 0.05;
        let world = crate::Scene::<Vec2>::new(Vec2::ZERO, Vec2::new(1.0, 1.0), dx, (Vec2::ZERO, Vec2::new(1.0, 0.5)))
            .build()
            .unwrap();
        let ranges = [(Vec2::new(0.2, 0.0), Vec2::new(0.8, 0.0))];
        for level in [0.0, 0.1, 0.2137, 0.45, 0.49] {
            let depth = depth_by_volume(&world, &ranges, level);
            assert!((depth - (0.5 - level)).abs() < 1e-5, "at {level}: {depth}");
        }
        assert_eq!(depth_by_volume(&world, &ranges, 0.6), 0.0);
        assert!((free_surface(&world, &ranges) - 0.5).abs() < 1e-5);
        let world = crate::Scene::<Vec3A>::new(Vec3A::ZERO, Vec3A::ONE, 0.1, (Vec3A::ZERO, Vec3A::new(1.0, 0.4, 1.0)))
            .build()
            .unwrap();
        let ranges = [(Vec3A::new(0.2, 0.0, 0.1), Vec3A::new(0.5, 0.0, 0.9))];
        let depth = depth_by_volume(&world, &ranges, 0.17);
        assert!((depth - 0.23).abs() < 1e-5, "{depth}");
    }

    /// A wave probe in a tank as sampled reads the fill's level within a fraction of a
    /// spacing, a dry floor its own level, and neither a lone particle nor a slab of water
    /// above the dry floor; with nothing near it, it reads NaN.
    #[test]
    fn a_wave_probe_reads_the_fill_level_and_a_dry_floor() {
        use glam::{Vec2, Vec3A};
        let dx = 0.05;
        // 3D: water 0.4 m deep over half of a 1 m tank's floor.
        let mut world =
            crate::Scene::<Vec3A>::new(Vec3A::ZERO, Vec3A::ONE, dx, (Vec3A::ZERO, Vec3A::new(0.5, 0.4, 1.0)))
                .build()
                .unwrap();
        let level = surface_level(&world, Vec3A::new(0.25, 0.9, 0.5));
        assert!((level - 0.4).abs() < 0.25 * dx, "wet: {level}");
        let dry = surface_level(&world, Vec3A::new(0.8, 0.0, 0.5));
        assert!(dry.abs() < 0.25 * dx, "dry: {dry}");
        // A lone particle 0.3 m above the dry floor is spray, not water.
        world.fluid.position[0] = Vec3A::new(0.8, 0.3, 0.5);
        assert!(surface_level(&world, Vec3A::new(0.8, 0.0, 0.5)).abs() < 0.25 * dx);
        assert!(surface_level(&world, Vec3A::new(3.0, 0.0, 0.5)).is_nan());
        // 2D: the same in a 1 × 1 m tank, and a slab of water four layers thick held 0.2 m above
        // the dry half's floor (a jet passing over an air gap) is not counted; the highest
        // half-full point there is the slab's top, 0.6 m.
        let mut scene = crate::Scene::<Vec2>::new(Vec2::ZERO, Vec2::ONE, dx, (Vec2::ZERO, Vec2::new(0.5, 0.3)));
        scene.fluid.push(crate::boundary::Shape::Box { lo: Vec2::new(0.6, 0.4), hi: Vec2::new(0.95, 0.6) });
        let world = scene.build().unwrap();
        assert_eq!(world.fluid.position.iter().filter(|x| x.x > 0.6 && x.y > 0.4).count(), 28);
        assert!((surface_level(&world, Vec2::new(0.2, 0.0)) - 0.3).abs() < 0.25 * dx);
        let under = surface_level(&world, Vec2::new(0.8, 0.0));
        assert!(under.abs() < 0.25 * dx, "under the slab: {under}");
    }

    /// A pressure sensor reads a uniform pressure exactly (on a wall's face too, where its
    /// support holds fluid on one side only), a linear one inside the water to within its
    /// gradient over a quarter of a spacing, and 0 where it is dry.
    #[test]
    fn a_pressure_sensor_reads_the_fluid_around_it() {
        use glam::Vec3A;
        let dx = 0.05;
        let mut world =
            crate::Scene::<Vec3A>::new(Vec3A::ZERO, Vec3A::ONE, dx, (Vec3A::ZERO, Vec3A::new(0.5, 0.4, 1.0)))
                .build()
                .unwrap();
        world.fluid.pressure.iter_mut().for_each(|p| *p = 1234.5);
        for at in [Vec3A::new(0.25, 0.2, 0.5), Vec3A::new(0.0, 0.1, 0.5), Vec3A::new(0.25, 0.0, 0.5)] {
            assert!((pressure_at(&world, at) - 1234.5).abs() < 1e-2, "{at}");
        }
        assert_eq!(pressure_at(&world, Vec3A::new(0.8, 0.1, 0.5)), 0.0);
        // p = ρ0 g (0.4 − y), read inside the water off the lattice's points and planes of
        // symmetry: within ρ0 g · dx/4.
        let g = 9.81 * 1000.0;
        for (p, x) in world.fluid.pressure.iter_mut().zip(&world.fluid.position) {
            *p = g * (0.4 - x.y);
        }
        for at in [Vec3A::new(0.262, 0.213, 0.531), Vec3A::new(0.2, 0.161, 0.47)] {
            let p = pressure_at(&world, at);
            assert!((p - g * (0.4 - at.y)).abs() < g * 0.25 * dx, "{at}: {p}");
        }
    }
}
