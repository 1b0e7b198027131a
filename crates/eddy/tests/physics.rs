//! Physics tests: a hydrostatic tank, the Martin & Moyce dam break, conservation, determinism
//! across thread counts, and failure detection. Run them in release mode
//! (`cargo test --release`): they simulate thousands of steps.

use eddy::boundary::Shape;
use eddy::glam::{Vec2, Vec3A};
use eddy::kernel::KernelChoice;
use eddy::measure::surge_front;
use eddy::params::{PressureForce, Solver, TimeStep, WcsphOptions};
use eddy::{Scene, SimError, Vector, World};

/// Column of width `a` and height 2a (Martin & Moyce n² = 2) in a tank 5a × 3a.
fn martin_moyce_scene(a: f32, columns: f32) -> Scene<Vec2> {
    Scene::new(Vec2::ZERO, Vec2::new(5.0 * a, 3.0 * a), a / columns, (Vec2::ZERO, Vec2::new(a, 2.0 * a)))
}

/// The (T, Z) points of the copied Martin & Moyce table.
fn martin_moyce_table() -> Vec<(f64, f64)> {
    include_str!("data/mm1952_n2-2_table2_surge_front.csv")
        .lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with('T'))
        .map(|l| {
            let mut it = l.split(',').map(|x| x.trim().parse::<f64>().unwrap());
            (it.next().unwrap(), it.next().unwrap())
        })
        .collect()
}

#[test]
fn dam_break_front_follows_martin_moyce() {
    let front = martin_moyce_front(Solver::default());
    assert!(front.mean < 0.10, "mean relative deviation of the surge front {:.3} ≥ 10 %", front.mean);
}

/// DFSPH has no artificial viscosity: its front runs ahead of the experiment as the weakly
/// compressible solver's does without it, as inviscid SPH runs ahead of Martin & Moyce's
/// released column (VALIDATION.md); with the gate-release shift it is within tolerance.
#[test]
fn dam_break_front_follows_martin_moyce_with_dfsph() {
    let front = martin_moyce_front(Solver::Dfsph(Default::default()));
    assert!(front.shifted < 0.10, "gate-shifted mean deviation of the surge front {:.3} ≥ 10 %", front.shifted);
    assert!(front.mean < 0.15, "mean relative deviation of the surge front {:.3} ≥ 15 %", front.mean);
    let wcsph_steps = 4523;
    assert!(front.steps * 10 < wcsph_steps, "DFSPH took {} steps", front.steps);
}

struct Front {
    mean: f64,
    shifted: f64,
    steps: u64,
}

fn martin_moyce_front(solver: Solver) -> Front {
    let a = 1.0;
    let mut scene = martin_moyce_scene(a, 40.0);
    scene.solver = solver;
    let mut world = scene.build().unwrap();
    let (mut steps, mut iterations) = (0u64, 0u64);
    let g = 9.81f64;
    let scale = (2.0 * g / a as f64).sqrt();
    // Lethe's gate-release shift: the experiment at T is compared with the simulation at
    // T − 0.175 (the gate takes time to open).
    const GATE_SHIFT: f64 = 0.175;
    let table: Vec<(f64, f64)> = martin_moyce_table().into_iter().filter(|&(t, _)| t <= 3.0).collect();
    let mut times: Vec<f64> = table.iter().flat_map(|&(t, _)| [t, t - GATE_SHIFT]).collect();
    times.sort_by(f64::total_cmp);
    let mut front = Vec::new();
    for t_star in times {
        while world.time < t_star / scale {
            let report = world.step().unwrap();
            steps += 1;
            iterations += report.pressure_solver.map_or(0, |s| s.density_iterations as u64);
        }
        front.push((t_star, surge_front(&world) as f64 / a as f64));
    }
    let at = |t: f64| front.iter().find(|(s, _)| (s - t).abs() < 1e-9).unwrap().1;
    let mut deviations = Vec::new();
    let mut shifted = Vec::new();
    println!("     T   Z (experiment)   Z (eddy)   Z (eddy at T − {GATE_SHIFT})");
    for &(t_star, z_exp) in &table {
        let (z, z_shifted) = (at(t_star), at(t_star - GATE_SHIFT));
        println!("  {t_star:4.2}   {z_exp:6.3}          {z:6.3}     {z_shifted:6.3}");
        deviations.push((z - z_exp).abs() / z_exp);
        shifted.push((z_shifted - z_exp).abs() / z_exp);
    }
    let mean = deviations.iter().sum::<f64>() / deviations.len() as f64;
    let max = deviations.iter().cloned().fold(0.0, f64::max);
    let mean_shifted = shifted.iter().sum::<f64>() / shifted.len() as f64;
    println!(
        "dam break front: mean relative deviation {:.1} %, max {:.1} %; with the gate shift {:.1} %; {steps} steps, {iterations} density iterations",
        mean * 100.0,
        max * 100.0,
        mean_shifted * 100.0
    );
    assert_eq!(deviations.len(), 13);
    Front { mean, shifted: mean_shifted, steps }
}

/// The number of fluid particles on or beyond a face of the container below `level`.
fn touching_walls_below<V: Vector>(world: &World<V>, level: f32) -> usize {
    let walls = world.walls.expect("the tank has walls");
    world
        .fluid
        .position
        .iter()
        .filter(|p| p.up() < level && (0..V::DIM).any(|a| p.get(a) <= walls.lo.get(a) || p.get(a) >= walls.hi.get(a)))
        .count()
}

/// Runs a tank at rest for `settle` s, then averages the pressure near mid-depth over `window` s.
/// Returns (measured, expected) mid-depth pressure, the free surface's height spread, and how
/// many times a particle below the surface layer touched a wall (a leak through the boundary
/// particles, held back only by the box walls behind them).
fn hydrostatic<V: Vector>(world: &mut World<V>, depth: f32, settle: f64, window: f64) -> (f64, f64, f32, usize) {
    let rho0 = world.params.rest_density as f64;
    let g = world.gravity.length() as f64;
    let dx = world.params.spacing;
    let below_surface = depth - 3.0 * dx;
    let mut leaks = 0;
    while world.time < settle {
        world.step().unwrap();
        leaks += touching_walls_below(world, below_surface);
    }
    // The time average (each step weighted by its Δt) of the band's mean pressure.
    let mut sum = 0.0;
    let mut duration = 0.0;
    while world.time < settle + window {
        let dt = world.step().unwrap().dt as f64;
        leaks += touching_walls_below(world, below_surface);
        let (mut band, mut samples) = (0.0, 0usize);
        for (x, &p) in world.fluid.position.iter().zip(&world.fluid.pressure) {
            if (x.up() - 0.5 * depth).abs() < dx {
                band += p as f64;
                samples += 1;
            }
        }
        sum += dt * band / samples.max(1) as f64;
        duration += dt;
    }
    let measured = sum / duration;
    let expected = rho0 * g * 0.5 * depth as f64;
    // Free surface: the highest particle in each column of width 2 dx.
    let width = world.fluid.position.iter().map(|p| p.get(0)).fold(0.0f32, f32::max);
    let bins = (width / (2.0 * dx)).floor() as usize;
    let mut top = vec![f32::NEG_INFINITY; bins.max(1)];
    for p in &world.fluid.position {
        let b = ((p.get(0) / (2.0 * dx)) as usize).min(top.len() - 1);
        top[b] = top[b].max(p.up());
    }
    let spread =
        top.iter().cloned().fold(f32::NEG_INFINITY, f32::max) - top.iter().cloned().fold(f32::INFINITY, f32::min);
    (measured, expected, spread, leaks)
}

fn check_hydrostatic<V: Vector>(world: &mut World<V>, depth: f32, settle: f64) {
    let n = world.fluid.len();
    let dx = world.params.spacing;
    let (measured, expected, spread, leaks) = hydrostatic(world, depth, settle, 0.5);
    let error = (measured - expected).abs() / expected;
    println!(
        "hydrostatic tank {}D: mid-depth pressure {measured:.1} Pa, ρ0·g·depth/2 = {expected:.1} Pa, error {:.2} %, surface spread {:.2} dx",
        V::DIM,
        error * 100.0,
        spread / dx
    );
    assert!(error < 0.05, "mid-depth pressure off by {:.1} %", error * 100.0);
    assert!(spread < 1.0 * dx, "free surface not flat: spread {} dx", spread / dx);
    assert_eq!(leaks, 0, "particles below the surface layer reached a wall through the boundary particles");
    let walls = world.walls.unwrap();
    assert!(world
        .fluid
        .position
        .iter()
        .all(|p| (0..V::DIM).all(|a| p.get(a) >= walls.lo.get(a) && p.get(a) <= walls.hi.get(a))));
    assert_eq!(world.fluid.len(), n);
}

#[test]
fn hydrostatic_tank_2d() {
    let depth = 1.0;
    let mut scene =
        Scene::<Vec2>::new(Vec2::ZERO, Vec2::new(1.0, 1.4), 1.0 / 40.0, (Vec2::ZERO, Vec2::new(1.0, depth)));
    scene.gravity_ramp = 0.5;
    let mut world = scene.build().unwrap();
    check_hydrostatic(&mut world, depth, 2.0);
}

#[test]
fn hydrostatic_tank_3d() {
    let depth = 0.5;
    let mut scene = Scene::<Vec3A>::new(
        Vec3A::ZERO,
        Vec3A::new(0.5, 0.7, 0.5),
        1.0 / 40.0,
        (Vec3A::ZERO, Vec3A::new(0.5, depth, 0.5)),
    );
    scene.gravity_ramp = 0.5;
    let mut world = scene.build().unwrap();
    check_hydrostatic(&mut world, depth, 1.0);
}

#[test]
fn mass_is_conserved_and_a_tank_at_rest_loses_energy() {
    let mut world =
        Scene::<Vec2>::new(Vec2::ZERO, Vec2::new(1.0, 1.0), 0.025, (Vec2::ZERO, Vec2::new(1.0, 0.5))).build().unwrap();
    let mass = world.fluid.total_mass();
    let count = world.fluid.len();
    let e0 = world.mechanical_energy();
    let mut max_kinetic = 0.0f64;
    let mut max_energy = e0;
    while world.time < 2.0 {
        world.step().unwrap();
        max_kinetic = max_kinetic.max(world.fluid.kinetic_energy());
        max_energy = max_energy.max(world.mechanical_energy());
    }
    assert_eq!(world.fluid.len(), count);
    assert_eq!(world.fluid.total_mass(), mass);
    let kinetic = world.fluid.kinetic_energy();
    println!("tank at rest: E0 {e0:.3} J, max E {max_energy:.3} J, max kinetic {max_kinetic:.3e} J, final kinetic {kinetic:.3e} J");
    // Kinetic plus potential energy never rises more than 0.5 % of E0 above its start (XSPH
    // moves particles with a smoothed velocity, and part of the energy is stored as compression,
    // so it is not exactly conserved) ...
    assert!(max_energy <= e0 + 5e-3 * e0.abs(), "mechanical energy rose from {e0} to {max_energy}");
    // ... it ends below the start, and the settling motion decays.
    assert!(world.mechanical_energy() < e0);
    assert!(kinetic < 0.5 * max_kinetic, "kinetic energy did not decay: {kinetic} vs peak {max_kinetic}");
}

fn run_with_threads<V: Vector>(scene: &Scene<V>, threads: usize, steps: usize) -> (Vec<V>, Vec<V>) {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let mut world = scene.build().unwrap();
        for _ in 0..steps {
            world.step().unwrap();
        }
        (world.fluid.positions_by_id(), world.fluid.velocities_by_id())
    })
}

fn bits<V: Vector>(v: &[V]) -> Vec<u32> {
    v.iter().flat_map(|x| x.to_xyz()).map(f32::to_bits).collect()
}

#[test]
fn results_are_bit_identical_with_one_and_two_threads() {
    let scene2 = Scene::<Vec2>::dam_break(3000);
    let (x1, v1) = run_with_threads(&scene2, 1, 300);
    let (x2, v2) = run_with_threads(&scene2, 2, 300);
    assert_eq!(bits(&x1), bits(&x2));
    assert_eq!(bits(&v1), bits(&v2));
    let scene3 = Scene::<Vec3A>::dam_break(3000);
    let (x1, v1) = run_with_threads(&scene3, 1, 100);
    let (x2, v2) = run_with_threads(&scene3, 2, 100);
    assert_eq!(bits(&x1), bits(&x2));
    assert_eq!(bits(&v1), bits(&v2));
}

#[test]
fn default_3d_dam_break_is_stable_for_seconds() {
    let mut world = Scene::<Vec3A>::dam_break(4000).build().unwrap();
    let mut contacts = 0;
    let mut max_error = 0.0f32;
    while world.time < 2.5 {
        let r = world.step().unwrap();
        contacts += r.wall_contacts;
        max_error = max_error.max(r.mean_density_error);
    }
    let max_speed = world.fluid.velocity.iter().map(|v| v.length()).fold(0.0, f32::max);
    println!("3D dam break after {:.2} s, {} steps: max speed {max_speed:.2} m/s, wall contacts {contacts}, max mean density error {:.2} %", world.time, world.step, max_error * 100.0);
    // Free fall from the column top is √(2·9.81·1) ≈ 4.4 m/s; nothing should be much faster.
    assert!(max_speed < 3.0 * (2.0f32 * 9.81).sqrt());
    assert!(max_error < 0.02);
}

#[test]
fn default_2d_dam_break_is_stable_for_seconds() {
    let mut world = Scene::<Vec2>::dam_break(2000).build().unwrap();
    let mut max_error = 0.0f32;
    while world.time < 4.0 {
        max_error = max_error.max(world.step().unwrap().mean_density_error);
    }
    let max_speed = world.fluid.velocity.iter().map(|v| v.length()).fold(0.0, f32::max);
    println!(
        "2D dam break after {:.2} s: max speed {max_speed:.2} m/s, max mean density error {:.2} %",
        world.time,
        max_error * 100.0
    );
    assert!(max_speed < 3.0 * (2.0f32 * 9.81 * 2.0).sqrt());
    assert!(max_error < 0.02);
}

#[test]
fn seed_exact_scheme_with_low_viscosity_blows_up_and_says_so() {
    let scene = Scene::<Vec2>::dam_break(2000);
    let params = scene.parameters().unwrap();
    let mut scene = scene.with_seed_scheme(params.sound_speed.powi(2), 0.1);
    scene.boundary = eddy::BoundaryModel::BoxWalls;
    scene.time_step = Some(TimeStep::Fixed(2e-4));
    let mut world = scene.build().unwrap();
    let error = loop {
        match world.step() {
            Ok(_) if world.time < 2.0 => continue,
            Ok(_) => panic!("the seed's scheme with μ = 0.1 survived 2 s"),
            Err(e) => break e,
        }
    };
    println!("{error}");
    assert!(matches!(error, SimError::CflViolation { .. } | SimError::NonFinite { .. }), "{error:?}");
    let message = error.to_string();
    assert!(message.contains("step ") && message.contains("viscosity"), "{message}");
}

#[test]
fn seed_exact_scheme_with_high_viscosity_survives() {
    let scene = Scene::<Vec2>::dam_break(2000);
    let params = scene.parameters().unwrap();
    let mut scene = scene.with_seed_scheme(params.sound_speed.powi(2), 80.0);
    scene.boundary = eddy::BoundaryModel::BoxWalls;
    let mut world = scene.build().unwrap();
    world.run_until(1.0).unwrap();
    assert!(world.fluid.position.iter().all(|p| p.is_finite()));
}

/// The deepest a fluid particle has gone into `shape` (negative signed distance), in spacings.
fn deepest_penetration<V: Vector>(world: &World<V>, shape: &Shape<V>) -> f32 {
    let deepest = world.fluid.position.iter().map(|&p| shape.signed_distance(p)).fold(f32::INFINITY, f32::min);
    -deepest.min(0.0) / world.params.spacing
}

#[test]
fn obstacles_hold_the_fluid_back() {
    // 2D: a disc submerged in a tank at rest.
    let disc = Shape::Sphere { center: Vec2::new(0.5, 0.3), radius: 0.15 };
    let mut scene = Scene::<Vec2>::new(Vec2::ZERO, Vec2::new(1.0, 1.2), 0.02, (Vec2::ZERO, Vec2::new(1.0, 0.8)));
    scene.obstacles.push(disc.clone());
    scene.gravity_ramp = 0.3;
    let mut world = scene.build().unwrap();
    assert!(!world.boundary.is_empty());
    assert_eq!(deepest_penetration(&world, &disc), 0.0, "fluid was placed inside the disc");
    let mut worst = 0.0f32;
    while world.time < 1.0 {
        world.step().unwrap();
        worst = worst.max(deepest_penetration(&world, &disc));
    }
    println!("2D disc in a tank: deepest penetration {worst:.2} dx");
    assert!(worst < 0.25, "fluid went {worst} spacings into the disc");

    // 3D: a dam break hitting a box on the floor (the SPHERIC test 2 idea, coarse).
    let block = Shape::Box { lo: Vec3A::new(1.2, 0.0, 0.3), hi: Vec3A::new(1.4, 0.3, 0.7) };
    let mut scene = Scene::<Vec3A>::dam_break(4000);
    scene.obstacles.push(block.clone());
    let mut world = scene.build().unwrap();
    let mut worst = 0.0f32;
    while world.time < 1.0 {
        world.step().unwrap();
        worst = worst.max(deepest_penetration(&world, &block));
    }
    println!("3D dam break on a box: deepest penetration {worst:.2} dx");
    assert!(worst < 0.5, "fluid went {worst} spacings into the box");
}

#[test]
fn a_polygon_wedge_holds_a_dam_break_back() {
    // The default dam break's front runs up a triangular ramp on the floor: no particle may
    // enter it, though its sloping face lies across the lattice.
    let wedge = eddy::boundary::SolidMesh::polygon("wedge", &[[2.0, 0.0], [3.0, 0.0], [3.0, 0.5]]).unwrap();
    let wedge = Shape::Mesh(std::sync::Arc::new(wedge));
    let mut scene = Scene::<Vec2>::dam_break(2000);
    scene.obstacles.push(wedge.clone());
    let mut world = scene.build().unwrap();
    assert!(!world.boundary.is_empty());
    let mut worst = 0.0f32;
    let mut reached = 0.0f32;
    while world.time < 1.2 {
        world.step().unwrap();
        worst = worst.max(deepest_penetration(&world, &wedge));
        reached = world.fluid.position.iter().map(|p| p.x).fold(reached, f32::max);
    }
    println!("2D dam break up a wedge: deepest penetration {worst:.2} dx, front reached x = {reached:.2} m");
    assert!(reached > 2.2, "the front did not reach the wedge ({reached} m)");
    assert!(worst < 0.25, "fluid went {worst} spacings into the wedge");
}

#[test]
fn adaptive_time_step_respects_its_bounds() {
    let mut world = Scene::<Vec2>::dam_break(2000).build().unwrap();
    let h = world.params.support_radius;
    let c = world.params.cfl_sound_speed();
    let mut previous_speed = 0.0f32;
    while world.time < 0.5 {
        let r = world.step().unwrap();
        // The CFL bound uses the speed at the start of the step (the previous step's end).
        assert!(r.dt <= 0.2 * h / (c + previous_speed) * (1.0 + 1e-6), "dt {} above the CFL bound", r.dt);
        if r.max_acceleration > 0.0 {
            assert!(r.dt <= 0.25 * (h / r.max_acceleration).sqrt() * (1.0 + 1e-6));
        }
        previous_speed = r.max_speed;
    }
}

#[test]
fn a_particle_leaving_an_open_domain_stops_the_run() {
    let mut scene = Scene::<Vec2>::dam_break(200);
    scene.boundary = eddy::BoundaryModel::BoxWalls;
    let mut world = scene.build().unwrap();
    world.walls = None;
    world.gravity = Vec2::ZERO;
    world.fluid.velocity[0] = Vec2::new(-5.0, 0.0);
    let error = (0..20_000).find_map(|_| world.step().err()).expect("the particle never left");
    println!("{error}");
    assert!(matches!(error, SimError::Escaped { count: 1, particle: 0, .. }), "{error:?}");
    assert!(error.to_string().contains("left the domain"));
}

#[test]
fn verlet_skin_lists_match_rebuilding_every_step() {
    // Neighbour lists with a skin are rebuilt only when a particle has moved half the skin; the
    // trajectory must match lists rebuilt every step up to summation order. Rounding differences
    // grow chaotically (about 2× per 100 steps here), so the comparison is over the first 200
    // steps, where they stay far below what one missed neighbour would cause.
    let run = |skin: f32| {
        let mut scene = Scene::<Vec2>::dam_break(2000);
        scene.neighbor_skin = Some(skin);
        let mut world = scene.build().unwrap();
        let mut snapshots = Vec::new();
        for step in 1..=1000 {
            world.step().unwrap();
            if [50, 100, 200].contains(&step) {
                snapshots.push(world.fluid.positions_by_id());
            }
        }
        (snapshots, world.rebuilds, world.params.spacing)
    };
    let (every, rebuilds_every, dx) = run(0.0);
    let (skinned, rebuilds_skinned, _) = run(0.1);
    assert_eq!(rebuilds_every, 1000);
    assert!(rebuilds_skinned > 1 && rebuilds_skinned < 500, "{rebuilds_skinned} rebuilds in 1000 steps");
    for (k, (a, b)) in every.iter().zip(&skinned).enumerate() {
        let worst = a.iter().zip(b).map(|(a, b)| (*a - *b).length()).fold(0.0f32, f32::max);
        println!("skin 0.1 vs rebuilt lists, snapshot {k}: largest deviation {:.2e} dx", worst / dx);
        assert!(worst < 1e-3 * dx, "trajectories differ by {} dx", worst / dx);
    }
    println!("skin 0.1: {rebuilds_skinned} rebuilds in 1000 steps");
}

/// A 1 × 0.5 m tank at rest with the given solver options and kernels.
fn tank_with(options: impl Fn(&mut WcsphOptions), kernel: KernelChoice) -> World<Vec2> {
    let mut scene = Scene::<Vec2>::new(Vec2::ZERO, Vec2::new(1.0, 1.0), 0.025, (Vec2::ZERO, Vec2::new(1.0, 0.5)));
    scene.kernel = kernel;
    let mut o = WcsphOptions::default();
    options(&mut o);
    scene.solver = Solver::Wcsph(o);
    scene.gravity_ramp = 0.3;
    scene.build().unwrap()
}

#[test]
fn mullers_pressure_average_doubles_the_hydrostatic_pressure() {
    // README finding 1: −Σ m (p_i + p_j)/(2ρ_j)∇W is half the pressure gradient, so the tank
    // settles at about twice ρ0·g·depth; the symmetric form (the default) does not.
    let mut world = tank_with(|o| o.pressure_force = PressureForce::Muller2003, KernelChoice::CubicSpline);
    let (measured, expected, _, _) = hydrostatic(&mut world, 0.5, 1.5, 0.5);
    let ratio = measured / expected;
    println!("Müller's pressure average: mid-depth pressure {ratio:.2} × ρ0·g·depth");
    assert!((1.6..2.4).contains(&ratio), "ratio {ratio}");
}

#[test]
fn mullers_kernel_pair_feeds_energy_into_a_tank_at_rest() {
    // README finding 2: poly6 density with the spiky gradient is not the gradient of an energy;
    // at low viscosity a tank at rest gains energy. One kernel for both (the default) loses it.
    let run = |kernel: KernelChoice| {
        let mut world = tank_with(|o| o.artificial_viscosity = 0.02, kernel);
        let e0 = world.mechanical_energy();
        let mut peak = e0;
        while world.time < 2.0 {
            world.step().unwrap();
            peak = peak.max(world.mechanical_energy());
        }
        (peak - e0) / e0.abs()
    };
    let muller = run(KernelChoice::Muller2003);
    let cubic = run(KernelChoice::CubicSpline);
    println!("energy gained in 2 s: Müller pair {:.1} % of E0, cubic spline {:.2} %", muller * 100.0, cubic * 100.0);
    assert!(muller > 0.5, "Müller's pair gained only {muller} of E0");
    assert!(cubic < 0.01, "the cubic spline gained {cubic} of E0");
}

#[test]
fn restoring_a_state_continues_bit_identically() {
    fn check<V: Vector>(particles: usize) {
        let scene = Scene::<V>::dam_break(particles);
        let mut straight = scene.build().unwrap();
        let mut first = scene.build().unwrap();
        let mut split_at_rebuild = false;
        for k in 0..60 {
            let report = first.step().unwrap();
            straight.step().unwrap();
            // Stop between two list rebuilds, the hard case: the lists must be rebuilt as they were.
            if k > 20 && !report.rebuilt {
                split_at_rebuild = true;
                break;
            }
        }
        assert!(split_at_rebuild);
        let mut resumed = scene.build().unwrap();
        resumed.restore(first.state()).unwrap();
        for _ in 0..40 {
            let a = straight.step().unwrap();
            let b = resumed.step().unwrap();
            assert_eq!(a, b);
        }
        assert_eq!(straight.state(), resumed.state());
    }
    check::<Vec2>(2000);
    check::<Vec3A>(4000);
}

/// A box of fluid periodic along every axis, without gravity.
fn periodic_box<V: Vector>(cells: usize) -> World<V> {
    let dx = 1.0 / cells as f32;
    let mut scene = Scene::<V>::new(V::ZERO, V::splat(1.0), dx, (V::ZERO, V::splat(1.0)));
    scene.gravity = V::ZERO;
    scene.periodic = [true; 3];
    scene.build().unwrap()
}

#[test]
fn a_periodic_box_is_uniform_and_carries_a_uniform_flow_across_its_faces() {
    fn check<V: Vector>(cells: usize) {
        let mut world = periodic_box::<V>(cells);
        assert_eq!(world.boundary.len(), 0, "no walls on periodic faces");
        let n = world.fluid.len();
        assert_eq!(n, cells.pow(V::DIM as u32));
        // A uniform flow at 45°: every particle crosses faces, and nothing else may change.
        let u = V::from_fn(|a| if a < 2 { 0.3 } else { 0.1 });
        world.fluid.velocity.iter_mut().for_each(|v| *v = u);
        let report = world.step().unwrap();
        assert!(report.max_density_error.abs() < 1e-5, "the lattice sits at ρ0 across the faces: {report:?}");
        world.run_until(1.0).unwrap();
        assert!(world.rebuilds > 1, "the lists were rebuilt as particles moved");
        for (x, v) in world.fluid.position.iter().zip(&world.fluid.velocity) {
            assert!((*v - u).length() < 1e-4 * u.length(), "velocity {v:?}");
            assert!((0..V::DIM).all(|a| x.get(a) >= 0.0 && x.get(a) < 1.0), "position {x:?} not wrapped");
        }
        let rho0 = world.params.rest_density;
        let spread = world.fluid.density.iter().map(|&r| (r - rho0).abs() / rho0).fold(0.0, f32::max);
        assert!(spread < 1e-4, "density spread {spread}");
    }
    check::<Vec2>(30);
    check::<Vec3A>(12);
}

#[test]
fn momentum_is_conserved_across_periodic_faces() {
    let mut world = periodic_box::<Vec2>(30);
    // A shear wave: pairs across the faces carry the viscous and pressure forces.
    for (x, v) in world.fluid.position.iter().zip(world.fluid.velocity.iter_mut()) {
        *v = Vec2::new(0.2 * (2.0 * std::f32::consts::PI * x.y).sin(), 0.05 * (2.0 * std::f32::consts::PI * x.x).cos());
    }
    let momentum = |w: &World<Vec2>| w.fluid.velocity.iter().fold(Vec2::ZERO, |s, &v| s + v) * w.fluid.mass;
    let (p0, e0) = (momentum(&world), world.fluid.kinetic_energy());
    world.run_until(0.5).unwrap();
    let p1 = momentum(&world);
    let scale = world.fluid.mass * world.fluid.len() as f32 * 0.2;
    assert!((p1 - p0).length() < 1e-4 * scale, "momentum {p0:?} → {p1:?}");
    // The wave decays by viscosity; it does not gain energy.
    assert!(world.fluid.kinetic_energy() < e0);
}

#[test]
fn periodic_axes_need_a_whole_number_of_spacings() {
    let mut scene = Scene::<Vec2>::new(Vec2::ZERO, Vec2::new(1.0, 1.0), 0.03, (Vec2::ZERO, Vec2::new(1.0, 0.5)));
    scene.periodic = [true, false, false];
    let err = scene.build().unwrap_err();
    assert!(err.to_string().contains("whole number of particle spacings"), "{err}");
}

/// A 2D periodic box whose lattice is jittered by up to ±`jitter`·dx (a fixed pseudo-random
/// sequence), moving uniformly, with particle-shifting coefficient `shifting`.
fn jittered_box(jitter: f32, shifting: f32) -> World<Vec2> {
    let cells = 30;
    let dx = 1.0 / cells as f32;
    let mut scene = Scene::<Vec2>::new(Vec2::ZERO, Vec2::ONE, dx, (Vec2::ZERO, Vec2::ONE));
    scene.gravity = Vec2::ZERO;
    scene.periodic = [true, true, false];
    scene.forces.particle_shifting = shifting;
    let mut world = scene.build().unwrap();
    let mut state = 12345u32;
    let mut next = move || {
        state = state.wrapping_mul(1664525).wrapping_add(1013904223);
        (state >> 8) as f32 / (1u32 << 24) as f32 * 2.0 - 1.0
    };
    let images = world.periodicity();
    for (x, v) in world.fluid.position.iter_mut().zip(world.fluid.velocity.iter_mut()) {
        *x = images.wrap(*x + Vec2::new(next(), next()) * jitter * dx);
        *v = Vec2::new(0.3, 0.1);
    }
    world
}

fn rms_density_error(world: &World<Vec2>) -> f32 {
    let rho0 = world.params.rest_density;
    let sum: f32 = world.fluid.density.iter().map(|&r| ((r - rho0) / rho0).powi(2)).sum();
    (sum / world.fluid.len() as f32).sqrt()
}

#[test]
fn particle_shifting_evens_out_a_disordered_arrangement() {
    // The pressure alone evens the arrangement out too, more slowly; the shifting does it
    // faster.
    let (mut plain, mut shifted) = (jittered_box(0.25, 0.0), jittered_box(0.25, 2.0));
    plain.step().unwrap();
    shifted.step().unwrap();
    let before = rms_density_error(&shifted);
    assert_eq!(before, rms_density_error(&plain), "the same start");
    plain.run_until(0.05).unwrap();
    shifted.run_until(0.05).unwrap();
    let (after_plain, after_shifted) = (rms_density_error(&plain), rms_density_error(&shifted));
    assert!(
        after_shifted < 0.6 * after_plain,
        "shifting spreads the particles evenly: RMS density error {before} at the start, after 0.05 s {after_plain} without, {after_shifted} with"
    );
    // The shift moves particles, not momentum: the uniform flow is untouched by it.
    let mean = shifted.fluid.velocity.iter().fold(Vec2::ZERO, |s, &v| s + v) / shifted.fluid.len() as f32;
    assert!((mean - Vec2::new(0.3, 0.1)).length() < 1e-4, "mean velocity {mean:?}");
}

#[test]
fn particle_shifting_leaves_the_free_surface_alone() {
    // A block at rest in a tank: after one step the densities are known.
    let mut scene = Scene::<Vec2>::new(Vec2::ZERO, Vec2::new(1.0, 1.0), 0.02, (Vec2::ZERO, Vec2::new(1.0, 0.5)));
    scene.forces.particle_shifting = 2.0;
    let mut world = scene.build().unwrap();
    world.step().unwrap();
    // The step's gradients, taken before its move (the positions moved by far less than a
    // spacing since).
    let gradient = world.forces.shifting_gradient().to_vec();
    let h = world.params.support_radius;
    let (mut top, mut deep) = (0, 0);
    for (x, g) in world.fluid.position.iter().zip(&gradient) {
        if x.y > 0.5 - 0.02 {
            // The top layer: its kernel is cut off, and it is not pushed out of the fluid.
            assert_eq!(*g, Vec2::ZERO, "surface particle at {x:?} shifted by {g:?}");
            top += 1;
        } else if x.y > 2.0 * h && x.y < 0.5 - 2.0 * h && x.x > 2.0 * h && x.x < 1.0 - 2.0 * h {
            // Inside, the lattice is even: nothing to shift.
            assert!(g.length() < 1e-3 / h, "interior particle at {x:?}: {g:?}");
            deep += 1;
        }
    }
    assert_eq!(top, 50);
    assert!(deep > 100);
}

#[test]
fn the_walls_artificial_viscosity_is_a_drag_along_them_and_can_be_left_out() {
    // A layer sliding along the plates of a channel periodic along x, without gravity, with a
    // slip viscosity (Müller's, fluid pairs only) of almost nothing and no XSPH: the only
    // force along x is Monaghan's term against the walls. It takes the approaching wall
    // particles (those ahead of a particle), so with it the layer slows; with it left out
    // for the walls its momentum along x stays as it was, to rounding.
    let mean_speed_after = |walls: bool| {
        let (length, height, dx) = (0.2f32, 0.1f32, 0.01f32);
        let mut scene =
            Scene::<Vec2>::new(Vec2::ZERO, Vec2::new(length, height), dx, (Vec2::ZERO, Vec2::new(length, height)));
        scene.periodic = [true, false, false];
        scene.gravity = Vec2::ZERO;
        scene.sound_speed = eddy::params::SoundSpeed::Speed(20.0);
        scene.forces = eddy::ForceOptions::seed_exact(1e-6);
        scene.solver = Solver::Wcsph(WcsphOptions { wall_artificial_viscosity: walls, ..Default::default() });
        let mut world = scene.build().unwrap();
        world.fluid.velocity.fill(Vec2::new(1.0, 0.0));
        for _ in 0..200 {
            world.step().unwrap();
        }
        let n = world.fluid.len() as f32;
        world.fluid.velocity.iter().map(|v| v.x).sum::<f32>() / n
    };
    let (with, without) = (mean_speed_after(true), mean_speed_after(false));
    assert!((without - 1.0).abs() < 1e-3, "without the walls' term: {without}");
    assert!(with < 1.0 - 1e-2, "with it the layer slows: {with}");
}
