//! Surface tension and adhesion against physics. The square droplet's shape and Laplace
//! pressure are checked by `eddy validate square-droplet` (its quick version runs in the
//! validation crate's tests); here: the 3D cube rounds, momentum is conserved, the result does
//! not depend on the thread count, Akinci's model and adhesion act as they should, and bad
//! settings are refused.

use eddy::glam::{Vec2, Vec3A as Vec3};
use eddy::params::{DfsphOptions, Solver, SurfaceTensionModel, SurfaceTensionOptions, TimeStep};
use eddy::{Scene, SetupError, Vector, World};

fn droplet<V: Vector>(cells: usize, model: SurfaceTensionModel, viscosity: f32) -> Scene<V> {
    let side = 0.05f32;
    let dx = side / cells as f32;
    let mut scene = Scene::<V>::new(V::splat(-side), V::splat(2.0 * side), dx, (V::ZERO, V::splat(side)));
    scene.gravity = V::ZERO;
    scene.support_ratio = 3.0;
    scene.solver = Solver::Dfsph(DfsphOptions::default());
    scene.forces.surface_tension = Some(SurfaceTensionOptions { sigma: 0.0728, model, adhesion: 0.0 });
    scene.forces.viscosity = viscosity;
    scene.forces.xsph = 0.0;
    scene
}

/// Largest over smallest distance of the outermost particles from the centroid, per direction
/// bin (3D: 26 directions of the cube's faces, edges and corners).
fn spread_3d(world: &World<Vec3>) -> f32 {
    let x = &world.fluid.position;
    let c = x.iter().fold(Vec3::ZERO, |a, &p| a + p) / x.len() as f32;
    let mut directions = Vec::new();
    for a in -1i32..=1 {
        for b in -1i32..=1 {
            for d in -1i32..=1 {
                if (a, b, d) != (0, 0, 0) {
                    directions.push(Vec3::new(a as f32, b as f32, d as f32).normalize());
                }
            }
        }
    }
    let reach: Vec<f32> =
        directions.iter().map(|u| x.iter().map(|p| (*p - c).dot(*u)).fold(f32::NEG_INFINITY, f32::max)).collect();
    let (lo, hi) = reach.iter().fold((f32::INFINITY, 0.0f32), |(a, b), &r| (a.min(r), b.max(r)));
    (hi + 0.5 * world.params.spacing) / (lo + 0.5 * world.params.spacing)
}

#[test]
fn a_cube_rounds_to_a_sphere_with_csf() {
    let mut world = droplet::<Vec3>(12, SurfaceTensionModel::Csf, 1.0).build().unwrap();
    let start = spread_3d(&world);
    world.run_until(0.6).unwrap();
    let end = spread_3d(&world);
    println!("cube 12³: extent spread {start:.3} → {end:.3}");
    // A cube's corner direction reaches √3 × its face direction (less half a spacing).
    assert!(start > 1.5, "{start}");
    assert!(end < 1.1, "the cube did not round: spread {end}");
}

/// The cube's interior keeps the rest density while it rounds: the divergence-free solver lets
/// under-dense fluid compress back to ρ0. (Before, it held every expansion for good: the
/// interior of this cube sat at 0.83 ρ0 at 0.3 s, and at 20³ a droplet came apart.)
#[test]
fn a_rounding_cube_keeps_its_interior_at_the_rest_density() {
    let mut world = droplet::<Vec3>(12, SurfaceTensionModel::Csf, 1.0).build().unwrap();
    let radius = (3.0 * 0.05f32.powi(3) / (4.0 * std::f32::consts::PI)).cbrt();
    world.run_until(0.3).unwrap();
    let x = &world.fluid.position;
    let c = x.iter().fold(Vec3::ZERO, |a, &p| a + p) / x.len() as f32;
    let (sum, count) = x
        .iter()
        .zip(&world.fluid.density)
        .filter(|(p, _)| (**p - c).length() < 0.5 * radius)
        .fold((0.0f32, 0usize), |(s, n), (_, &rho)| (s + rho, n + 1));
    let interior = sum / count as f32;
    println!("cube 12³ at 0.3 s: interior density {interior:.1} kg/m³ ({count} particles)");
    assert!(count > 20 && interior > 970.0, "the interior expanded: {interior} kg/m³");
}

/// The square droplet's area after 1 s at 30 × 30 (outline: the hull grown by dx/2), with the
/// kernel-sum density and with the continuity density.
#[test]
fn the_continuity_density_keeps_the_droplets_area() {
    let area = |continuity_density: bool| {
        let mut scene = droplet::<Vec2>(30, SurfaceTensionModel::Csf, 1.0);
        scene.solver = Solver::Dfsph(DfsphOptions { continuity_density, ..Default::default() });
        let mut world = scene.build().unwrap();
        world.run_until(1.0).unwrap();
        let points: Vec<[f64; 2]> = world.fluid.position.iter().map(|p| [p.x as f64, p.y as f64]).collect();
        let outline = eddy::measure::outline_2d(&points, world.params.spacing as f64).unwrap();
        outline.area / 0.05f64.powi(2) - 1.0
    };
    let (summed, carried) = (area(false), area(true));
    println!("area change: kernel sum {:+.2} %, continuity {:+.2} %", summed * 100.0, carried * 100.0);
    // The kernel sum lets the outer rows pack; the carried density keeps the area.
    assert!(summed < -0.015, "{summed}");
    assert!(carried.abs() < 0.005, "{carried}");
}

#[test]
fn csf_conserves_momentum_and_does_not_depend_on_the_thread_count() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut world = droplet::<Vec2>(20, SurfaceTensionModel::Csf, 1.0).build().unwrap();
            world.run_until(0.1).unwrap();
            world
        })
    };
    let one = run(1);
    let momentum = one.fluid.velocity.iter().fold(Vec2::ZERO, |a, &v| a + v) * one.fluid.mass;
    let scale = one.fluid.velocity.iter().map(|v| v.length()).fold(0.0f32, f32::max) * one.fluid.mass;
    assert!(momentum.length() < 1e-3 * scale * one.fluid.len() as f32, "net momentum {momentum:?}");
    for threads in [2, 3] {
        let other = run(threads);
        assert_eq!(one.fluid.position, other.fluid.position, "{threads} threads");
        assert_eq!(one.fluid.pressure, other.fluid.pressure, "{threads} threads");
    }
}

#[test]
fn akinci_cohesion_pulls_the_square_together_but_locks_its_lattice() {
    // Measured (VALIDATION.md): the cohesion's bulk stress ≈ 60 σ/R holds the lattice, so the
    // square keeps its corners; its momentum is conserved exactly (pair forces).
    let mut world = droplet::<Vec2>(20, SurfaceTensionModel::Akinci2013, 0.3).build().unwrap();
    let gamma = world.forces.surface_tension.as_ref().unwrap().gamma;
    assert!(gamma > 0.0 && gamma.is_finite());
    world.run_until(0.2).unwrap();
    let momentum = world.fluid.velocity.iter().fold(Vec2::ZERO, |a, &v| a + v);
    let speed: f32 = world.fluid.velocity.iter().map(|v| v.length()).sum();
    assert!(momentum.length() < 1e-4 * speed.max(1e-9), "net momentum {momentum:?} against Σ|v| {speed}");
    // The interior is compressed by the cohesion: a positive bulk pressure.
    let mean_p = world.fluid.pressure.iter().sum::<f32>() / world.fluid.len() as f32;
    assert!(mean_p > 10.0, "mean pressure {mean_p} Pa");
}

#[test]
fn adhesion_pulls_fluid_onto_a_wall() {
    // A block hovering two spacings above the floor, no gravity: adhesion draws it down.
    let dx = 0.002f32;
    let build = |adhesion: f32| {
        let mut scene =
            Scene::<Vec2>::new(Vec2::ZERO, Vec2::new(0.1, 0.1), dx, (Vec2::new(0.03, 2.5 * dx), Vec2::new(0.07, 0.03)));
        scene.gravity = Vec2::ZERO;
        scene.support_ratio = 3.0;
        scene.solver = Solver::Dfsph(DfsphOptions::default());
        scene.forces.surface_tension =
            Some(SurfaceTensionOptions { sigma: 0.0, model: SurfaceTensionModel::Csf, adhesion });
        scene.build().unwrap()
    };
    let lowest = |w: &World<Vec2>| w.fluid.position.iter().map(|p| p.y).fold(f32::INFINITY, f32::min);
    let (mut with, mut without) = (build(0.002), build(0.0));
    let start = lowest(&with);
    with.run_until(0.3).unwrap();
    without.run_until(0.3).unwrap();
    println!("lowest particle: start {start}, with adhesion {}, without {}", lowest(&with), lowest(&without));
    // Drawn onto the floor (boundary particles below y = 0): the wetted row rests about half a
    // spacing above it, not inside it.
    let end = lowest(&with);
    assert!(end < 1.5 * dx && end > 0.2 * dx, "adhesion: lowest particle at {end} m from {start} m");
    assert!((lowest(&without) - start).abs() < 0.05 * dx, "without adhesion it moved: {}", lowest(&without));
}

#[test]
fn bad_surface_tension_settings_are_refused() {
    let mut scene = droplet::<Vec2>(10, SurfaceTensionModel::Csf, 1.0);
    scene.support_ratio = 2.0;
    match scene.build() {
        Err(SetupError::InvalidParameter { field: "support_ratio", .. }) => {}
        other => panic!("support ratio 2 with CSF accepted: {:?}", other.map(|_| ())),
    }
    let mut scene = droplet::<Vec2>(10, SurfaceTensionModel::Csf, 1.0);
    scene.time_step = Some(TimeStep::Fixed(0.01));
    assert!(matches!(scene.build(), Err(SetupError::InvalidParameter { field: "time_step", .. })));
    let mut scene = droplet::<Vec2>(10, SurfaceTensionModel::Csf, 1.0);
    scene.forces.surface_tension.as_mut().unwrap().sigma = -1.0;
    assert!(matches!(scene.build(), Err(SetupError::InvalidParameter { field: "surface_tension", .. })));
}
