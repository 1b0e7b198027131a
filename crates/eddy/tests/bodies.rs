//! Rigid bodies in the water ([`eddy::bodies`]): Archimedes' draft, contacts, momentum.

use eddy::bodies::Body;
use eddy::boundary::Shape;
use eddy::glam::Vec2;
use eddy::measure::depth_by_volume;
use eddy::{Scene, World};

/// A box `width` × `height` of `ratio` ρ0 floating in a tank 1.2 m wide, spacing `dx`, started
/// at its draft in water 0.5 m deep (the fluid sampled around it): its draft (the depth of water
/// above its bottom between the wall and the box, by volume) averaged over `window` s after
/// `settle` s, the mean of the fluid's vertical load over the box's weight, and the box's
/// largest turn in the window (rad). With `solver`, which pressure solver.
fn floating(ratio: f32, width: f32, height: f32, dx: f32, settle: f64, window: f64) -> (f32, f64, f32) {
    floating_with(eddy::Solver::Wcsph(Default::default()), ratio, width, height, dx, settle, window)
}

fn floating_with(
    solver: eddy::Solver,
    ratio: f32,
    width: f32,
    height: f32,
    dx: f32,
    settle: f64,
    window: f64,
) -> (f32, f64, f32) {
    let (tank, surface) = (1.2, 0.5);
    let bottom = surface - ratio * height;
    let (left, right) = (0.5 * (tank - width), 0.5 * (tank + width));
    let mut scene = Scene::<Vec2>::new(Vec2::ZERO, Vec2::new(tank, 1.0), dx, (Vec2::ZERO, Vec2::new(tank, bottom)));
    scene.fluid.push(Shape::Box { lo: Vec2::new(0.0, bottom), hi: Vec2::new(left, surface) });
    scene.fluid.push(Shape::Box { lo: Vec2::new(right, bottom), hi: Vec2::new(tank, surface) });
    let lo = Vec2::new(left, bottom);
    scene.bodies.push(Body::new(Shape::Box { lo, hi: lo + Vec2::new(width, height) }, ratio * 1000.0));
    scene.gravity_ramp = 0.3;
    scene.solver = solver;
    let mut world = scene.build().unwrap();
    let (mut draft, mut load, mut duration, mut turn) = (0.0f64, 0.0f64, 0.0f64, 0.0f32);
    while world.time < settle + window {
        let dt = world.step().unwrap().dt as f64;
        if world.time > settle {
            let b = world.bodies()[0];
            let d = depth_by_volume(
                &world,
                &[(Vec2::new(0.1, 0.0), Vec2::new(left - 0.1, 0.0))],
                b.center[1] - 0.5 * height,
            );
            draft += dt * d as f64;
            load += dt * b.load.force[1] / (b.mass as f64 * 9.81);
            duration += dt;
            turn = turn.max(2.0 * b.orientation[2].abs().asin());
        }
    }
    ((draft / duration) as f32, load / duration, turn)
}

/// Archimedes: a box twice as wide as high (stable upright at any density) of 0.3, 0.5 and
/// 0.8 ρ0 floats at the draft (ρ_body/ρ0)·height, within a quarter of a spacing (the box's
/// outline is resolved to a fraction of a spacing; VALIDATION.md has the figures at two
/// resolutions), held up by a load equal to its weight, and does not turn over.
#[test]
fn a_floating_box_settles_at_its_draft() {
    let dx = 1.0 / 40.0;
    for ratio in [0.3f32, 0.5, 0.8] {
        let (draft, load, turn) = floating(ratio, 0.4, 0.2, dx, 1.0, 1.5);
        let expected = ratio * 0.2;
        println!(
            "ratio {ratio} dx {dx}: draft {draft:.4} against {expected:.4} ({:+.2} %), load/weight {load:.4}, turn {turn:.4}",
            100.0 * (draft / expected - 1.0)
        );
        assert!((draft - expected).abs() < 0.25 * dx, "ρ/ρ0 = {ratio}: draft {draft}, expected {expected}");
        assert!((load - 1.0).abs() < 0.01, "ρ/ρ0 = {ratio}: the fluid holds {load} of the weight");
        assert!(turn < 0.05, "ρ/ρ0 = {ratio}: turned {turn} rad");
    }
}

/// Archimedes under DFSPH: the bodies' particle velocities enter its divergence and density
/// solves, and their loads come from the solves' pressures.
#[test]
fn a_floating_box_settles_at_its_draft_under_dfsph() {
    let dx = 1.0 / 40.0;
    for ratio in [0.3f32, 0.5, 0.8] {
        let (draft, load, turn) = floating_with(eddy::Solver::Dfsph(Default::default()), ratio, 0.4, 0.2, dx, 1.0, 1.5);
        let expected = ratio * 0.2;
        println!(
            "DFSPH ratio {ratio} dx {dx}: draft {draft:.4} against {expected:.4} ({:+.2} %), load/weight {load:.4}, turn {turn:.4}",
            100.0 * (draft / expected - 1.0)
        );
        assert!((draft - expected).abs() < 0.25 * dx, "ρ/ρ0 = {ratio}: draft {draft}, expected {expected}");
        assert!((load - 1.0).abs() < 0.01, "ρ/ρ0 = {ratio}: the fluid holds {load} of the weight");
        assert!(turn < 0.05, "ρ/ρ0 = {ratio}: turned {turn} rad");
    }
}

/// A body heavier than water sinks and rests on the floor, not through it (the engine's contact
/// with the container's wall stops it there; the fluid caught under it holds it a fraction of a
/// spacing above), and stays there.
#[test]
fn a_heavy_box_sinks_to_the_floor_and_rests_there() {
    let dx = 1.0 / 40.0;
    let mut scene = Scene::<Vec2>::new(Vec2::ZERO, Vec2::new(1.2, 1.0), dx, (Vec2::ZERO, Vec2::new(1.2, 0.3)));
    let lo = Vec2::new(0.5, 0.3 + 0.5 * dx);
    scene.bodies.push(Body::new(Shape::Box { lo, hi: lo + Vec2::new(0.2, 0.1) }, 1500.0));
    let mut world = scene.build().unwrap();
    world.run_until(1.5).unwrap();
    let before = world.bodies()[0].center;
    world.run_until(2.0).unwrap();
    let b = world.bodies()[0];
    // On the floor (its centre half its height up), not through it: the fluid's particles
    // trapped under it hold it up by less than a spacing (a particle keeps half a spacing from
    // each solid surface, so a film of fluid thinner than a spacing is one the box pressed out).
    let gap = b.center[1] - 0.05;
    assert!(gap > -1e-3 * dx && gap < dx, "the box rests at {:?}, {gap} above the floor", b.center);
    // At rest: it rocks on that film with the fluid's pressure noise (a few centimetres per
    // second) and, with nothing but the film under it, drifts along the floor with the tank's
    // residual currents (VALIDATION.md "The defaults"), but it neither rises nor sinks, and
    // goes nowhere.
    let (drift, sink) = ((b.center[0] - before[0]).abs(), (b.center[1] - before[1]).abs());
    assert!(sink < 0.25 * dx, "moved {sink} m up or down in the last 0.5 s, from {before:?} to {:?}", b.center);
    assert!(drift < dx, "drifted {drift} m in the last 0.5 s, from {before:?} to {:?}", b.center);
    let speed = (b.velocity[0].powi(2) + b.velocity[1].powi(2)).sqrt();
    assert!(speed < 0.05, "still moving at {speed} m/s: {:?}", b.velocity);
}

/// Contacts without the fluid (a little water kept in a far corner): a box dropped on the
/// floor and a second dropped on the first come to rest stacked, neither through the floor
/// nor into the other, and stay still (rapier's contact tolerance).
#[test]
fn dropped_boxes_stack_on_the_floor_without_sinking_or_jitter() {
    let dx = 1.0 / 40.0;
    let mut scene = Scene::<Vec2>::new(Vec2::ZERO, Vec2::new(2.0, 1.5), dx, (Vec2::ZERO, Vec2::new(0.1, 0.1)));
    let size = Vec2::new(0.3, 0.1);
    for y in [0.3, 0.6] {
        let lo = Vec2::new(1.0, y);
        scene.bodies.push(Body::new(Shape::Box { lo, hi: lo + size }, 800.0));
    }
    let mut world = scene.build().unwrap();
    world.run_until(1.5).unwrap();
    let before = [world.bodies()[0].center, world.bodies()[1].center];
    world.run_until(2.0).unwrap();
    let (a, b) = (world.bodies()[0], world.bodies()[1]);
    // Resting: the lower box's bottom on the floor, the upper's on the lower's top, within
    // the engine's allowed penetration (a few millimetres at most).
    assert!((a.center[1] - 0.05).abs() < 0.005, "the lower box rests at {:?}", a.center);
    assert!((b.center[1] - a.center[1] - 0.1).abs() < 0.005, "the upper box rests at {:?} on {:?}", b.center, a.center);
    for (k, (body, start)) in [a, b].iter().zip(before).enumerate() {
        let moved = ((body.center[0] - start[0]).powi(2) + (body.center[1] - start[1]).powi(2)).sqrt();
        assert!(moved < 1e-4, "box {k} moved {moved} m in the last 0.5 s");
        let speed = (body.velocity[0].powi(2) + body.velocity[1].powi(2)).sqrt();
        assert!(speed < 1e-3 && body.angular_velocity[2].abs() < 1e-2, "box {k} jitters: {body:?}");
        assert!(body.load.force.iter().all(|f| *f == 0.0), "box {k} has no water on it: {:?}", body.load);
    }
}

/// A kinematic body moves as its velocity says, whatever acts on it: a gate at rest holds a
/// water column 0.6 m high against ρ0·g·H²/2 per metre (its load, measured, does not move
/// it), and the same gate lifted at 1 m/s rises at exactly that speed and lets the water out
/// under it.
#[test]
fn a_kinematic_gate_holds_the_column_then_lifts_at_its_speed() {
    let dx = 0.02;
    let (width, height) = (0.3, 0.6);
    let gate = |lift: f32| {
        let mut scene = Scene::<Vec2>::new(Vec2::ZERO, Vec2::new(1.5, 1.0), dx, (Vec2::ZERO, Vec2::new(width, height)));
        let mut body = Body::new(Shape::Box { lo: Vec2::new(width, 0.0), hi: Vec2::new(width + 2.0 * dx, 0.7) }, 1.0);
        body.kinematic = true;
        body.velocity = Vec2::new(0.0, lift);
        scene.bodies.push(body);
        scene.build().unwrap()
    };
    let mut held = gate(0.0);
    let start = held.bodies()[0].center;
    held.run_until(0.4).unwrap();
    let mut push = Vec::new();
    while held.time < 0.6 {
        held.step().unwrap();
        push.push(held.bodies()[0].load.force[0]);
    }
    let b = held.bodies()[0];
    assert_eq!(b.center, start, "a gate at rest stays put");
    let hydrostatic = 1000.0 * 9.81 * height as f64 * height as f64 / 2.0;
    let mean = push.iter().sum::<f64>() / push.len() as f64;
    assert!(
        (mean / hydrostatic - 1.0).abs() < 0.15,
        "the water pushes the gate with {mean} N/m, ρ0·g·H²/2 = {hydrostatic}"
    );
    assert!(held.fluid.position.iter().all(|p| p.x < width), "water got past the gate at rest");

    let mut lifted = gate(1.0);
    lifted.run_until(0.3).unwrap();
    let b = lifted.bodies()[0];
    let risen = b.center[1] - start[1];
    assert!((risen - 1.0 * lifted.time as f32).abs() < 1e-4, "risen {risen} m in {} s at 1 m/s", lifted.time);
    assert_eq!(b.center[0], start[0]);
    let out = lifted.fluid.position.iter().filter(|p| p.x > width + 2.0 * dx).count();
    assert!(out > lifted.fluid.len() / 10, "{out} of {} particles under the lifted gate", lifted.fluid.len());
}

/// Bad bodies are refused with the reason: no mass, overlapping each other or the walls; a
/// body in the fluid displaces it.
#[test]
fn bad_bodies_are_refused() {
    let scene = || Scene::<Vec2>::new(Vec2::ZERO, Vec2::new(1.0, 1.0), 0.05, (Vec2::ZERO, Vec2::new(1.0, 0.3)));
    let square = |x: f32, y: f32| Shape::Box { lo: Vec2::new(x, y), hi: Vec2::new(x + 0.2, y + 0.2) };
    let mut s = scene();
    s.bodies.push(Body::new(square(0.1, 0.5), 0.0));
    assert!(s.build().unwrap_err().to_string().contains("body.density"));
    // A body in the fluid displaces it, as an obstacle does: no fluid is sampled inside.
    let mut s = scene();
    s.bodies.push(Body::new(square(0.1, 0.2), 500.0));
    let world = s.build().unwrap();
    let inside = |p: &Vec2| p.x > 0.1 && p.x < 0.3 && p.y > 0.2 && p.y < 0.4;
    assert!(!world.fluid.position.iter().any(inside));
    assert_eq!(world.fluid.len(), scene().build().unwrap().fluid.len() - 4 * 2, "the body holds 4 × 2 lattice points");
    let mut s = scene();
    s.bodies.push(Body::new(square(0.1, 0.5), 500.0));
    s.bodies.push(Body::new(square(0.2, 0.6), 500.0));
    assert!(s.build().unwrap_err().to_string().contains("body 1 overlaps body 0"));
    let mut s = scene();
    s.bodies.push(Body::new(square(0.9, 0.5), 500.0));
    assert!(s.build().unwrap_err().to_string().contains("the domain's walls"));
}

/// A body in a periodic domain (all axes periodic, no walls, no gravity): a disc shot spinning
/// through the fluid crosses the periodic faces — its particles wrapped into the period, the
/// engine moving it back by a period — and the system's momentum stays what it was; its
/// spin is the fluid's doing only (a particle's lever arm taken where its body puts it, not
/// where it is wrapped to: a period's error in the arm would spin it up).
#[test]
fn a_body_crosses_the_periodic_faces() {
    for solver in [eddy::Solver::Wcsph(Default::default()), eddy::Solver::Dfsph(Default::default())] {
        let dx = 1.0 / 40.0;
        let (lo, hi) = (Vec2::ZERO, Vec2::new(1.2, 0.8));
        let mut scene = Scene::<Vec2>::new(lo, hi, dx, (lo, hi));
        scene.periodic = [true, true, false];
        scene.gravity = Vec2::ZERO;
        scene.sound_speed = eddy::params::SoundSpeed::Speed(20.0);
        let dfsph = matches!(solver, eddy::Solver::Dfsph(_));
        if dfsph {
            scene.forces.xsph = 0.0;
            scene.time_step = Some(eddy::params::TimeStep::Fixed(4.5e-4));
        }
        scene.solver = solver;
        let radius = 0.15;
        let mut disc = Body::new(Shape::Sphere { center: Vec2::new(1.045, 0.645), radius }, 3000.0);
        disc.velocity = Vec2::new(1.5, 1.5);
        disc.angular_velocity = [0.0, 0.0, 1.0];
        scene.bodies.push(disc);
        let mut world = scene.build().unwrap();
        let momentum = |world: &World<Vec2>| {
            let m = world.fluid.mass as f64;
            let mut p = [0.0f64; 2];
            for v in &world.fluid.velocity {
                p[0] += m * v.x as f64;
                p[1] += m * v.y as f64;
            }
            let b = world.bodies()[0];
            [p[0] + b.mass as f64 * b.velocity[0] as f64, p[1] + b.mass as f64 * b.velocity[1] as f64]
        };
        let p0 = momentum(&world);
        let scale = world.bodies()[0].mass as f64 * 1.5;
        let mut wrapped = [false; 2];
        let mut last = world.bodies()[0].center;
        for step in 0..1000 {
            world.step().unwrap();
            let b = world.bodies()[0];
            for (a, w) in wrapped.iter_mut().enumerate() {
                // Moved back by a period when its centre left the box.
                *w |= (b.center[a] - last[a]).abs() > 0.5 * hi[a];
                assert!(b.center[a] >= 0.0 && b.center[a] < hi[a], "step {step}: the disc's centre at {:?}", b.center);
            }
            last = b.center;
            let p = momentum(&world);
            assert!(
                (p[0] - p0[0]).abs() < 1e-4 * scale && (p[1] - p0[1]).abs() < 1e-4 * scale,
                "step {step}: momentum {p:?}, at the start {p0:?}"
            );
            let inside = world.boundary.position.iter().all(|x| x.x >= 0.0 && x.x < hi.x && x.y >= 0.0 && x.y < hi.y);
            assert!(inside, "step {step}: a body particle outside the period");
            // The fluid's drag slows the spin; a lever arm a period off would give its particles
            // across a face a torque of a period times their share of the drag.
            assert!(b.angular_velocity[2].abs() < 1.5, "step {step}: the disc spins at {:?}", b.angular_velocity);
        }
        let b = world.bodies()[0];
        assert!(wrapped[0] && wrapped[1], "the disc did not cross both periodic faces: {wrapped:?}, at {:?}", b.center);
        assert!(b.velocity[0] < 1.4, "the disc was not slowed by the fluid: {:?}", b.velocity);
        println!(
            "{}: at {} s the disc is at {:?} moving at {:?}, spinning at {}",
            solver_name(&world),
            world.time,
            b.center,
            b.velocity,
            b.angular_velocity[2]
        );
    }
}

/// A box floating in a channel periodic along x, carried across the periodic face by its
/// initial velocity, stays upright at its draft: it pitches as the same box pushed through a
/// tank twice as long without periodic faces does (0.06 rad), where a lever arm a period off
/// for its particles across the face would turn it over.
#[test]
fn a_floating_box_crosses_a_periodic_face_upright() {
    let dx = 1.0 / 40.0;
    let (tank, surface, ratio, width, height) = (1.2f32, 0.5f32, 0.5f32, 0.4f32, 0.2f32);
    let bottom = surface - ratio * height;
    let (left, right) = (0.7, 0.7 + width);
    let mut scene = Scene::<Vec2>::new(Vec2::ZERO, Vec2::new(tank, 1.0), dx, (Vec2::ZERO, Vec2::new(tank, bottom)));
    scene.periodic = [true, false, false];
    scene.fluid.push(Shape::Box { lo: Vec2::new(0.0, bottom), hi: Vec2::new(left, surface) });
    scene.fluid.push(Shape::Box { lo: Vec2::new(right, bottom), hi: Vec2::new(tank, surface) });
    let lo = Vec2::new(left, bottom);
    let mut body = Body::new(Shape::Box { lo, hi: lo + Vec2::new(width, height) }, ratio * 1000.0);
    body.velocity = Vec2::new(0.5, 0.0);
    scene.bodies.push(body);
    scene.gravity_ramp = 0.3;
    let mut world = scene.build().unwrap();
    let (mut turn, mut travel) = (0.0f32, 0.0f64);
    let (mut depth, mut duration) = (0.0f64, 0.0f64);
    while world.time < 2.0 {
        let dt = world.step().unwrap().dt as f64;
        let b = world.bodies()[0];
        travel += dt * b.velocity[0] as f64;
        turn = turn.max(2.0 * b.orientation[2].abs().asin());
        if world.time > 1.0 {
            depth += dt * (surface - (b.center[1] - 0.5 * height)) as f64;
            duration += dt;
        }
    }
    let b = world.bodies()[0];
    let draft = (depth / duration) as f32;
    println!("periodic: travelled {travel:.3} m, draft {draft:.4} (expected {}), turn {turn:.4}", ratio * height);
    // Its front across the face by four spacings at least, its particles there wrapped.
    assert!(right as f64 + travel > (tank + 4.0 * dx) as f64, "the box travelled {travel} m, to {:?}", b.center);
    assert!(world.boundary.position.iter().all(|x| x.x >= 0.0 && x.x < tank), "a body particle outside the period");
    assert!(turn < 0.1, "turned {turn} rad");
    assert!((draft - ratio * height).abs() < 0.5 * dx, "draft {draft}");
}

/// Newton's third law through the coupling: a disc shot into a block of fluid without gravity
/// exchanges momentum with the fluid and the sum, less what the container's walls gave, stays
/// what it was, under
/// both solvers (DFSPH's loads are its pressure solves'; without XSPH, whose velocity
/// smoothing V_j W (v_j − v_i) exchanges momentum between particles of different densities
/// unevenly, under DFSPH on the velocities themselves).
#[test]
fn the_coupled_system_conserves_momentum() {
    momentum_2d(eddy::Solver::Wcsph(Default::default()));
    momentum_2d(eddy::Solver::Dfsph(Default::default()));
}

fn momentum_2d(solver: eddy::Solver) {
    let dx = 1.0 / 40.0;
    let mut scene = Scene::<Vec2>::new(Vec2::ZERO, Vec2::splat(3.0), dx, (Vec2::splat(1.0), Vec2::splat(2.0)));
    scene.gravity = Vec2::ZERO;
    scene.sound_speed = eddy::params::SoundSpeed::Speed(20.0);
    if matches!(solver, eddy::Solver::Dfsph(_)) {
        scene.forces.xsph = 0.0;
        // About the weakly compressible run's span (its steps are the speed of sound's), so
        // that a splash the disc throws does not reach the walls' backstop.
        scene.time_step = Some(eddy::params::TimeStep::Fixed(4.5e-4));
    }
    scene.solver = solver;
    let mut disc = Body::new(Shape::Sphere { center: Vec2::new(0.8, 1.45), radius: 0.15 }, 700.0);
    disc.velocity = Vec2::new(1.5, 0.0);
    disc.angular_velocity = [0.0, 0.0, 2.0];
    scene.bodies.push(disc);
    let mut world = scene.build().unwrap();
    let momentum = |world: &World<Vec2>| {
        let m = world.fluid.mass as f64;
        let (mut p, mut l) = ([0.0f64; 2], 0.0f64);
        for (x, v) in world.fluid.position.iter().zip(&world.fluid.velocity) {
            p[0] += m * v.x as f64;
            p[1] += m * v.y as f64;
            l += m * (x.x as f64 * v.y as f64 - x.y as f64 * v.x as f64);
        }
        let b = world.bodies()[0];
        let (c, v, mb) = (b.center.map(f64::from), b.velocity.map(f64::from), b.mass as f64);
        p[0] += mb * v[0];
        p[1] += mb * v[1];
        // The disc's spin: I ω with I = m r²/2.
        l += mb * (c[0] * v[1] - c[1] * v[0]) + 0.5 * mb * 0.15f64.powi(2) * b.angular_velocity[2] as f64;
        (p, l)
    };
    let (p0, l0) = momentum(&world);
    let scale = world.bodies()[0].mass as f64 * 1.5;
    // What the container's walls gave the fluid (a splash the spinning disc throws may reach
    // them): the opposite of the fluid's load on them, over each step.
    let (mut walls, mut wall_spin) = ([0.0f64; 2], 0.0f64);
    for step in 0..1000 {
        let report = world.step().unwrap();
        let dt = report.dt as f64;
        assert_eq!(report.wall_contacts, 0, "step {step}: a particle reached the walls' backstop");
        let container = world.loads().unwrap()[eddy::boundary::CONTAINER as usize];
        walls[0] -= dt * container.force[0];
        walls[1] -= dt * container.force[1];
        wall_spin -= dt * container.torque[2];
        let (p, l) = momentum(&world);
        let (p, l) = ([p[0] - walls[0], p[1] - walls[1]], l - wall_spin);
        assert!(
            (p[0] - p0[0]).abs() < 1e-4 * scale && (p[1] - p0[1]).abs() < 1e-4 * scale,
            "step {step}: momentum {p:?}, at the start {p0:?}"
        );
        assert!((l - l0).abs() < 1e-4 * scale * 1.5, "step {step}: angular momentum {l}, at the start {l0}");
    }
    let b = world.bodies()[0];
    assert!(b.velocity[0] < 1.4, "the disc was not slowed by the fluid: {:?}", b.velocity);
    println!("{}: at {} s the disc is at {:?} moving at {:?}", solver_name(&world), world.time, b.center, b.velocity);
}

fn solver_name<V: eddy::Vector>(world: &World<V>) -> &'static str {
    if matches!(world.solver, eddy::solver::PressureSolver::Dfsph(_)) {
        "DFSPH"
    } else {
        "WCSPH"
    }
}

/// The third law in 3D (rapier3d's side): a ball shot spinning into a block of fluid without
/// gravity keeps the system's momentum and angular momentum, and is slowed.
#[test]
fn the_coupled_system_conserves_momentum_in_3d() {
    use eddy::glam::Vec3A as Vec3;
    let dx = 1.0 / 20.0;
    let mut scene = Scene::<Vec3>::new(Vec3::ZERO, Vec3::splat(2.4), dx, (Vec3::splat(0.7), Vec3::splat(1.7)));
    scene.gravity = Vec3::ZERO;
    scene.sound_speed = eddy::params::SoundSpeed::Speed(20.0);
    let radius = 0.2;
    let mut ball = Body::new(Shape::Sphere { center: Vec3::new(0.45, 1.2, 1.15), radius }, 700.0);
    ball.velocity = Vec3::new(1.5, 0.0, 0.0);
    ball.angular_velocity = [0.0, 1.0, 2.0];
    scene.bodies.push(ball);
    let mut world = scene.build().unwrap();
    let momentum = |world: &World<Vec3>| {
        let m = world.fluid.mass as f64;
        let (mut p, mut l) = ([0.0f64; 3], [0.0f64; 3]);
        let mut add = |m: f64, x: [f64; 3], v: [f64; 3]| {
            for a in 0..3 {
                let (b, c) = ((a + 1) % 3, (a + 2) % 3);
                p[a] += m * v[a];
                l[a] += m * (x[b] * v[c] - x[c] * v[b]);
            }
        };
        for (x, v) in world.fluid.position.iter().zip(&world.fluid.velocity) {
            add(m, x.to_array().map(f64::from), v.to_array().map(f64::from));
        }
        let b = world.bodies()[0];
        let mb = b.mass as f64;
        add(mb, b.center.map(f64::from), b.velocity.map(f64::from));
        // The ball's spin: I ω with I = 2 m r²/5.
        for (l, w) in l.iter_mut().zip(b.angular_velocity) {
            *l += 0.4 * mb * (radius as f64).powi(2) * w as f64;
        }
        (p, l)
    };
    let (p0, l0) = momentum(&world);
    let scale = world.bodies()[0].mass as f64 * 1.5;
    for step in 0..400 {
        world.step().unwrap();
        let (p, l) = momentum(&world);
        for a in 0..3 {
            assert!((p[a] - p0[a]).abs() < 1e-4 * scale, "step {step}: momentum {p:?}, at the start {p0:?}");
            assert!(
                (l[a] - l0[a]).abs() < 2e-4 * scale * 1.2,
                "step {step}: angular momentum {l:?}, at the start {l0:?}"
            );
        }
    }
    let b = world.bodies()[0];
    assert!(b.center[0] > 0.8, "the ball did not reach the fluid: {:?}", b.center);
    assert!(b.velocity[0] < 1.4, "the ball was not slowed by the fluid: {:?}", b.velocity);
}

/// A bar hinged at its top swings as a physical pendulum, T = 2π √(I_pivot / (m g d)), with
/// I_pivot = m (L² + w²)/12 + m d² and d = L/2, and its centre stays d from the hinge.
#[test]
fn a_hinged_bar_swings_with_the_physical_pendulums_period() {
    let dx = 1.0 / 40.0;
    let mut scene = Scene::<Vec2>::new(Vec2::ZERO, Vec2::new(1.0, 1.0), dx, (Vec2::ZERO, Vec2::new(0.1, 0.1)));
    let (w, l) = (0.05, 0.4);
    let pivot = Vec2::new(0.5, 0.9);
    let lo = pivot - Vec2::new(0.5 * w, l);
    let mut bar = Body::new(Shape::Box { lo, hi: lo + Vec2::new(w, l) }, 800.0);
    bar.angular_velocity = [0.0, 0.0, 0.4];
    bar.hinge = Some(eddy::bodies::Hinge { point: pivot, axis: [0.0, 0.0, 1.0] });
    scene.bodies.push(bar);
    let mut world = scene.build().unwrap();
    let d = 0.5 * l;
    let expected = 2.0 * std::f64::consts::PI * (((l * l + w * w) / 12.0 + d * d) as f64 / (9.81 * d as f64)).sqrt();
    // The times the angular velocity changes sign (the turning points), over three periods.
    let (mut turns, mut last, mut worst) = (Vec::new(), 0.4f32, 0.0f32);
    while world.time < 3.2 * expected {
        world.step().unwrap();
        let b = world.bodies()[0];
        let omega = b.angular_velocity[2];
        if omega * last < 0.0 {
            turns.push(world.time);
        }
        last = omega;
        let arm = Vec2::new(b.center[0], b.center[1]) - pivot;
        worst = worst.max((arm.length() - d).abs());
    }
    assert!(turns.len() >= 5, "{turns:?}");
    // Turning points are half a period apart.
    let period = 2.0 * (turns[turns.len() - 1] - turns[0]) / (turns.len() - 1) as f64;
    let error = (period - expected) / expected;
    eprintln!("period {period:.4} s, expected {expected:.4} s ({:+.2} %), arm drift {worst:.2e} m", 100.0 * error);
    assert!(error.abs() < 0.01, "period {period} s, the physical pendulum's {expected} s");
    assert!(worst < 1e-3, "the centre strayed {worst} m from the hinge's arm");
}

/// Archimedes in 3D: a box 0.32 × 0.16 × 0.32 m of 0.5 ρ0, started at its draft in water 0.4 m
/// deep (spacing 0.04 m), floats at (ρ_body/ρ0)·height within half a spacing (its draft by
/// volume), held up by a load equal to its weight, upright. (`eddy validate floating-3d` has
/// the three densities at 0.02 m, VALIDATION.md.)
#[test]
fn a_floating_box_settles_at_its_draft_in_3d() {
    use eddy::glam::Vec3A as Vec3;
    let dx = 0.04;
    let (tank, depth, ratio) = (0.8f32, 0.4f32, 0.5f32);
    let (width, height) = (0.32f32, 0.16f32);
    let mut scene =
        Scene::<Vec3>::new(Vec3::ZERO, Vec3::new(tank, 0.7, tank), dx, (Vec3::ZERO, Vec3::new(tank, depth, tank)));
    let lo = Vec3::new(0.5 * (tank - width), depth - ratio * height, 0.5 * (tank - width));
    scene.bodies.push(Body::new(Shape::Box { lo, hi: lo + Vec3::new(width, height, width) }, ratio * 1000.0));
    scene.gravity_ramp = 0.3;
    let mut world = scene.build().unwrap();
    // The water between the walls and the box, a spacing and a half from the walls (whose
    // particles the fluid keeps its distance from, as from the box's).
    let region = [(Vec3::new(0.06, 0.0, 0.06), Vec3::new(0.18, 0.0, tank - 0.06))];
    let (settle, window) = (1.0, 1.0);
    let (mut draft, mut load, mut duration, mut turn) = (0.0f64, 0.0f64, 0.0f64, 0.0f32);
    while world.time < settle + window {
        let dt = world.step().unwrap().dt as f64;
        if world.time > settle {
            let b = world.bodies()[0];
            draft += dt * depth_by_volume(&world, &region, b.center[1] - 0.5 * height) as f64;
            load += dt * b.load.force[1] / (b.mass as f64 * 9.81);
            duration += dt;
            let q = b.orientation;
            turn = turn.max(2.0 * (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt().asin());
        }
    }
    let (draft, load) = ((draft / duration) as f32, load / duration);
    let expected = ratio * height;
    println!(
        "3D ratio {ratio} dx {dx}: draft {draft:.4} against {expected:.4} ({:+.2} %, {:+.2} dx), load/weight {load:.4}, turn {turn:.4}",
        100.0 * (draft / expected - 1.0),
        (draft - expected) / dx
    );
    assert!((draft - expected).abs() < 0.5 * dx, "draft {draft}, expected {expected}");
    assert!((load - 1.0).abs() < 0.01, "the fluid holds {load} of the weight");
    assert!(turn < 0.05, "turned {turn} rad");
}

/// A checkpoint of a run with bodies (rapier's state with its contacts, the boundary's order,
/// where the lists were built) resumes bit for bit, under both solvers, in 2D and 3D: a light
/// box floating and a heavy one resting on the floor (its contacts' warm starts carried).
#[test]
fn a_run_with_bodies_resumes_bit_identically() {
    use eddy::io::checkpoint::{decode, encode};
    fn check<V: eddy::Vector>(scene: Scene<V>, settle: f64, steps: usize) {
        let dx = scene.spacing;
        let mut first = scene.build().unwrap();
        first.run_until(settle).unwrap();
        let (state, _) = decode::<V>(&encode(&first.state(), b"")).unwrap();
        let mut resumed = scene.build().unwrap();
        resumed.restore(state).unwrap();
        for step in 0..steps {
            first.step().unwrap();
            resumed.step().unwrap();
            assert_eq!(first.fluid.position, resumed.fluid.position, "{}D step {step}: positions", V::DIM);
            assert_eq!(first.fluid.velocity, resumed.fluid.velocity, "{}D step {step}: velocities", V::DIM);
            assert_eq!(first.bodies(), resumed.bodies(), "{}D step {step}: the bodies", V::DIM);
        }
        // The heavy box is on the floor (the fluid's particles under its edges hold it up to a
        // fraction of a spacing; in 2D the engine's contact holds it).
        let heavy = first.bodies()[1];
        let gap = heavy.center[1] - 0.05;
        println!("{}D at {:.3} s: the heavy box {gap:.5} m above the floor", V::DIM, first.time);
        assert!(gap < 0.5 * dx, "{}D: the heavy box is not on the floor: {:?}", V::DIM, heavy.center);
    }
    for dfsph in [false, true] {
        let solver =
            if dfsph { eddy::Solver::Dfsph(Default::default()) } else { eddy::Solver::Wcsph(Default::default()) };
        let dx = 1.0 / 40.0;
        let mut scene = Scene::<Vec2>::new(Vec2::ZERO, Vec2::new(1.2, 0.8), dx, (Vec2::ZERO, Vec2::new(1.2, 0.3)));
        let lo = Vec2::new(0.2, 0.32);
        scene.bodies.push(Body::new(Shape::Box { lo, hi: lo + Vec2::new(0.2, 0.1) }, 500.0));
        let lo = Vec2::new(0.7, 0.5 * dx);
        scene.bodies.push(Body::new(Shape::Box { lo, hi: lo + Vec2::new(0.2, 0.1) }, 1500.0));
        scene.solver = solver;
        check(scene, 0.4, 60);
        use eddy::glam::Vec3A as Vec3;
        let dx = 0.05;
        let mut scene =
            Scene::<Vec3>::new(Vec3::ZERO, Vec3::new(0.8, 0.6, 0.4), dx, (Vec3::ZERO, Vec3::new(0.8, 0.2, 0.4)));
        let lo = Vec3::new(0.1, 0.22, 0.1);
        scene.bodies.push(Body::new(Shape::Box { lo, hi: lo + Vec3::new(0.2, 0.1, 0.2) }, 500.0));
        let lo = Vec3::new(0.5, 0.5 * dx, 0.1);
        scene.bodies.push(Body::new(Shape::Box { lo, hi: lo + Vec3::new(0.2, 0.1, 0.2) }, 1500.0));
        scene.solver = solver;
        check(scene, 0.3, 30);
    }
}

/// A saved frame's body states (centre of mass and orientation, as `bodies.csv` has them) put
/// the bodies' particles and surfaces where the run had them: what `eddy render` and `eddy
/// mesh` draw afterwards.
#[test]
fn saved_body_states_put_the_bodies_back_where_they_were() {
    let dx = 1.0 / 40.0;
    let mut scene = Scene::<Vec2>::new(Vec2::ZERO, Vec2::new(1.2, 1.0), dx, (Vec2::ZERO, Vec2::new(1.2, 0.3)));
    let mut body = Body::new(Shape::Box { lo: Vec2::new(0.5, 0.5), hi: Vec2::new(0.7, 0.6) }, 500.0);
    body.angular_velocity = [0.0, 0.0, 3.0];
    scene.bodies.push(body);
    let mut world = scene.build().unwrap();
    world.run_until(0.4).unwrap();
    let (frame, _) = world.body_particles();
    let (points, surfaces) = world.bodies_at(&world.bodies());
    assert_eq!(points.len(), frame.position.len());
    let worst =
        points.iter().zip(&frame.position).map(|(a, b)| (a.x - b[0]).abs().max((a.y - b[1]).abs())).fold(0.0, f32::max);
    assert!(worst < 1e-5, "the particles are {worst} m off");
    let now = world.body_surfaces();
    let corners = |m: &[eddy::solid::SolidMesh]| m[0].faces.iter().flatten().copied().collect::<Vec<_>>();
    let worst =
        corners(&surfaces).iter().zip(corners(&now)).map(|(a, b)| (*a - b).abs().max_element()).fold(0.0, f32::max);
    assert!(worst < 1e-5, "the surface is {worst} m off");
    let turned = world.bodies()[0].orientation[2];
    assert!(turned.abs() > 0.1 && world.bodies()[0].center[1] < 0.5, "it fell and turned: {:?}", world.bodies()[0]);
}
