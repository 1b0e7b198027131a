//! Emitters and sinks ([`eddy::emitters`]): a channel with an inflow and an open outflow reaches
//! a steady state at the rest density whose mass flux in equals the flux out, a jet falls on the
//! free-fall parabola, ids stay unique and increasing, and a run that creates and removes
//! particles is bit-identical on any number of threads and across a checkpoint.

use eddy::emitters::{Emitter, Face, Sink};
use eddy::glam::Vec2;
use eddy::io::checkpoint;
use eddy::{Scene, Solver, Vector, World};

/// A 2D channel 0.6 × 0.1 m without gravity, walls above and below, an emitter across its
/// left end at 1 m/s and its right end open.
fn channel(dx: f32) -> Scene<Vec2> {
    let mut scene = Scene::new(Vec2::ZERO, Vec2::new(0.6, 0.1), dx, (Vec2::ZERO, Vec2::new(0.05, 0.1)));
    scene.fluid.clear();
    scene.gravity = Vec2::ZERO;
    scene.emitters.push(Emitter::new(
        Vec2::new(0.5 * dx, 0.05),
        Vec2::new(1.0, 0.0),
        Face::Rectangle { width: 0.1, height: 0.0 },
    ));
    scene.sinks.push(Sink::Face { axis: 0, upper: true });
    scene
}

/// (time, count, created, removed) every `every` seconds until `end`.
fn samples(world: &mut World<Vec2>, end: f64, every: f64) -> Vec<(f64, usize, u64, u64)> {
    let mut out = Vec::new();
    let mut next = every;
    while world.time < end {
        world.step().unwrap();
        if world.time >= next {
            let flow = world.flow().unwrap();
            out.push((world.time, world.fluid.len(), flow.created, flow.removed));
            next += every;
        }
    }
    out
}

fn check_channel(scene: &Scene<Vec2>, end: f64) {
    let dx = scene.spacing;
    let mut world = scene.build().unwrap();
    assert_eq!(world.fluid.len(), 10, "the first layer is there at the start");
    let samples = samples(&mut world, end, 0.05);
    // The channel (0.6 m at 1 m/s) fills in 0.6 s; the last half of the run is steady.
    let last: Vec<_> = samples.iter().filter(|s| s.0 >= 0.5 * end).collect();
    let counts: Vec<f64> = last.iter().map(|s| s.1 as f64).collect();
    let mean = counts.iter().sum::<f64>() / counts.len() as f64;
    let spread = counts.iter().map(|c| (c - mean).abs() / mean).fold(0.0, f64::max);
    assert!(spread < 0.01, "the count varies by {:.2} % over the last half: {counts:?}", 100.0 * spread);
    // Mass flux in and out over the last half (every particle has the same mass).
    let (first, end) = (last[0], last[last.len() - 1]);
    let seconds = end.0 - first.0;
    let (flux_in, flux_out) = ((end.2 - first.2) as f64 / seconds, (end.3 - first.3) as f64 / seconds);
    let relative = (flux_out - flux_in).abs() / flux_in;
    eprintln!("count {mean:.1} ± {:.2} %, flux in {flux_in:.1}/s, out {flux_out:.1}/s", 100.0 * spread);
    assert!(relative < 0.02, "flux in {flux_in:.1} particles/s, out {flux_out:.1}/s: {:.2} %", 100.0 * relative);
    // The inflow's flux is ρ0 |u| A: 10 points across, a layer every dx/|u|.
    let expected = 10.0 / (dx as f64 / 1.0);
    assert!((flux_in - expected).abs() / expected < 0.01, "{flux_in} particles/s, expected {expected}");
    // Between the inlet and the outlet the fluid is at rest density, and the volume flux through
    // the channel's middle, Σ u_k dx² / L over the particles of a slab L long, is the inflow's
    // |u| A = 0.1 m²/s (the walls' friction shapes the profile, not the flux): averaged over
    // 0.1 s, since one particle entering or leaving the slab moves a snapshot by 1/(its count).
    let (mut rho, mut q, mut samples) = (0.0f32, 0.0f32, 0);
    let until = world.time + 0.1;
    while world.time < until {
        world.step().unwrap();
        let f = &world.fluid;
        let (mut density, mut speed, mut count) = (0.0f32, 0.0f32, 0usize);
        for k in (0..f.len()).filter(|&k| (0.2..0.4).contains(&f.position[k].x)) {
            (density, speed, count) = (density + f.density[k], speed + f.velocity[k].x, count + 1);
        }
        rho += density / count as f32;
        q += speed * dx * dx / 0.2;
        samples += 1;
    }
    let (rho, q) = (rho / samples as f32, q / samples as f32);
    eprintln!("middle: ρ = {rho:.2}, volume flux {q:.5} m²/s");
    assert!((rho - 1000.0).abs() < 10.0, "mean density {rho} in the channel's middle");
    assert!((q - 0.1).abs() < 0.002, "volume flux {q} m²/s through the channel's middle, the inflow's is 0.1");
    // Ids are distinct and none is used again.
    let mut ids = world.fluid.id.clone();
    ids.sort_unstable();
    assert!(ids.windows(2).all(|w| w[0] < w[1]));
    assert!(*ids.last().unwrap() < world.flow().unwrap().next_id);
    assert_eq!(world.flow().unwrap().created - world.flow().unwrap().removed, world.fluid.len() as u64);
}

#[test]
fn a_channel_reaches_a_steady_count_and_its_flux_in_equals_the_flux_out() {
    check_channel(&channel(0.01), 1.6);
}

#[test]
fn the_channel_is_steady_under_dfsph_too() {
    let mut scene = channel(0.01);
    scene.solver = Solver::Dfsph(Default::default());
    check_channel(&scene, 1.6);
}

#[test]
fn a_jet_falls_on_the_free_fall_parabola() {
    let dx = 0.01;
    let mut scene = Scene::new(Vec2::ZERO, Vec2::new(1.0, 1.0), dx, (Vec2::ZERO, Vec2::ONE));
    scene.fluid.clear();
    let u = 1.5;
    // Five rows, the middle one at y = 0.8.
    scene.emitters.push(Emitter::new(
        Vec2::new(0.05, 0.8),
        Vec2::new(u, 0.0),
        Face::Rectangle { width: 5.0 * dx, height: 0.0 },
    ));
    scene.sinks.push(Sink::Face { axis: 1, upper: false });
    let g = 9.81;
    let mut world = scene.build().unwrap();
    // Run until a steady jet has formed, then follow the middle particle of a layer created now.
    while world.time < 0.1 {
        world.step().unwrap();
    }
    let created = world.flow().unwrap().next_id;
    let tracked = loop {
        world.step().unwrap();
        let next = world.flow().unwrap().next_id;
        if next > created {
            // The layer's middle point (its third).
            break created + 2;
        }
    };
    let position = |w: &World<Vec2>| {
        let k = w.fluid.id.iter().position(|&id| id == tracked).expect("the tracked particle");
        (w.fluid.position[k], w.fluid.velocity[k])
    };
    assert!((position(&world).0.y - 0.8).abs() < 1e-5, "the middle row");
    // It leaves the held zone (two spacings deep) at u; from there it falls freely.
    while position(&world).0.x < 0.05 + 2.0 * dx {
        world.step().unwrap();
    }
    let (x0, v0) = position(&world);
    let t0 = world.time;
    assert!((v0.x - u).abs() < 0.05 && v0.y.abs() < 0.05, "it leaves the zone at u: {v0}");
    let mut worst = 0.0f32;
    while position(&world).0.y > 0.5 {
        world.step().unwrap();
        let t = (world.time - t0) as f32;
        let (x, _) = position(&world);
        let expected = Vec2::new(x0.x + v0.x * t, x0.y + v0.y * t - 0.5 * g * t * t);
        worst = worst.max((x - expected).length());
    }
    eprintln!("largest distance from the parabola: {worst:.5} m ({:.2} dx)", worst / dx);
    assert!(worst < 0.5 * dx, "{worst} m from the parabola, more than half a spacing");
}

fn run_with_threads(scene: &Scene<Vec2>, threads: usize, steps: usize) -> Vec<u32> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let mut world = scene.build().unwrap();
        for _ in 0..steps {
            world.step().unwrap();
        }
        let (x, v) = (world.fluid.positions_by_id(), world.fluid.velocities_by_id());
        let mut ids = world.fluid.id.clone();
        ids.sort_unstable();
        x.iter().chain(&v).flat_map(|p| p.to_xyz()).map(f32::to_bits).chain(ids).collect()
    })
}

#[test]
fn creating_and_removing_particles_is_bit_identical_on_any_number_of_threads() {
    // A short channel, so that particles leave within the steps.
    let mut scene = channel(0.01);
    scene.domain_hi.x = 0.1;
    for solver in [Solver::default(), Solver::Dfsph(Default::default())] {
        scene.solver = solver;
        let one = run_with_threads(&scene, 1, 400);
        assert_eq!(one, run_with_threads(&scene, 2, 400));
        assert_eq!(one, run_with_threads(&scene, 3, 400));
    }
}

#[test]
fn a_checkpoint_taken_while_particles_are_created_resumes_bit_identically() {
    let mut scene = channel(0.01);
    scene.domain_hi.x = 0.1;
    for solver in [Solver::default(), Solver::Dfsph(Default::default())] {
        scene.solver = solver;
        let mut world = scene.build().unwrap();
        while world.time < 0.15 {
            world.step().unwrap();
        }
        assert!(world.flow().unwrap().removed > 0, "particles have left");
        let bytes = checkpoint::encode(&world.state(), b"");
        for _ in 0..150 {
            world.step().unwrap();
        }
        let (state, _) = checkpoint::decode::<Vec2>(&bytes).unwrap();
        let mut resumed = scene.build().unwrap();
        resumed.restore(state).unwrap();
        for _ in 0..150 {
            resumed.step().unwrap();
        }
        assert_eq!(resumed.fluid.id, world.fluid.id);
        assert_eq!(resumed.fluid.position, world.fluid.position);
        assert_eq!(resumed.fluid.velocity, world.fluid.velocity);
        assert_eq!(resumed.flow(), world.flow());
    }
}

#[test]
fn a_region_sink_removes_what_enters_it_and_bad_openings_are_refused() {
    let mut scene = channel(0.01);
    scene.sinks = vec![Sink::Region(eddy::boundary::Shape::Box { lo: Vec2::new(0.3, 0.0), hi: Vec2::new(0.6, 0.1) })];
    let mut world = scene.build().unwrap();
    while world.time < 0.5 {
        world.step().unwrap();
    }
    assert!(world.flow().unwrap().removed > 0);
    assert!(world.fluid.position.iter().all(|x| x.x <= 0.3 + 0.02), "nothing beyond the sink");

    let refused = |edit: &dyn Fn(&mut Scene<Vec2>)| {
        let mut s = channel(0.01);
        edit(&mut s);
        s.build().unwrap_err().to_string()
    };
    let e = refused(&|s| s.emitters[0].velocity = Vec2::ZERO);
    assert!(e.contains("emitter 0") && e.contains("non-zero"), "{e}");
    let e = refused(&|s| s.emitters[0].face = Face::Rectangle { width: 0.001, height: 0.0 });
    assert!(e.contains("spacing"), "{e}");
    let e = refused(&|s| s.emitters[0].center.x = -0.05);
    assert!(e.contains("outside"), "{e}");
    let e = refused(&|s| s.emitters[0].stop = -1.0);
    assert!(e.contains("after the start"), "{e}");
    let e = refused(&|s| {
        s.periodic[0] = true;
        s.domain_hi.x = 0.6;
    });
    assert!(e.contains("periodic"), "{e}");
}

#[test]
fn an_open_face_has_no_wall() {
    let closed = {
        let mut s = channel(0.01);
        s.sinks.clear();
        s.build().unwrap()
    };
    let open = channel(0.01).build().unwrap();
    assert!(open.boundary.len() < closed.boundary.len());
    assert!(open.boundary.position.iter().all(|p| p.x <= 0.6));
    assert!(closed.boundary.position.iter().any(|p| p.x > 0.6));
}

#[test]
fn a_disc_emitter_in_3d_creates_its_layers_at_the_inflow_rate() {
    use eddy::glam::Vec3A as Vec3;
    let dx = 0.02;
    let mut scene = Scene::new(Vec3::ZERO, Vec3::splat(0.4), dx, (Vec3::ZERO, Vec3::splat(0.4)));
    scene.fluid.clear();
    let face = Face::Disc { radius: 0.05 };
    let u = Vec3::new(0.0, -1.0, 0.0);
    scene.emitters.push(Emitter::new(Vec3::new(0.2, 0.35, 0.2), u, face));
    scene.sinks.push(Sink::Face { axis: 1, upper: false });
    let points = scene.emitters[0].face_points(dx).len();
    // The lattice points of a disc five spacings across: about π r²/dx².
    assert!((points as f32 - std::f32::consts::PI * 6.25).abs() < 4.0, "{points}");
    let mut world = scene.build().unwrap();
    assert_eq!(world.fluid.len(), points);
    while world.time < 0.1 {
        world.step().unwrap();
    }
    // A layer every dx/|u| = 20 ms, and the first at the start: 6 layers by 0.1 s.
    let flow = world.flow().unwrap();
    let layers = (world.time / 0.02).floor() as usize + 1;
    assert_eq!(flow.created as usize, layers * points, "{flow:?} at t = {}", world.time);
    assert_eq!(world.fluid.len(), layers * points);
    // The held zone (two spacings) moves at u; beyond it (by more than the step that took a
    // particle out) the jet falls faster.
    for (x, v) in world.fluid.position.iter().zip(&world.fluid.velocity) {
        if x.y > 0.35 - 2.0 * dx + 1e-4 {
            assert_eq!(*v, u, "a particle in the held zone at {x}");
        } else if x.y < 0.35 - 2.25 * dx {
            assert!(v.y < -1.0, "a particle below the zone at {x} moves at {v}");
        }
    }
}
