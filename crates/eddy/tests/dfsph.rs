//! DFSPH (Bender & Koschier 2015/2017) against physics: a tank at rest, a box at rest,
//! determinism and restarts. The dam break against Martin & Moyce is in `physics.rs`.

use eddy::glam::{Vec2, Vec3A};
use eddy::params::{DfsphOptions, Solver, TimeStep};
use eddy::{Scene, SimError, Vector, World};

fn dfsph() -> Solver {
    Solver::Dfsph(DfsphOptions::default())
}

/// The 2D tank of `physics.rs`'s `hydrostatic_tank_2d`: 1 m deep, 40 particles across.
fn tank(solver: Solver) -> Scene<Vec2> {
    let mut scene = Scene::<Vec2>::new(Vec2::ZERO, Vec2::new(1.0, 1.4), 1.0 / 40.0, (Vec2::ZERO, Vec2::new(1.0, 1.0)));
    scene.gravity_ramp = 0.5;
    scene.solver = solver;
    scene
}

/// Time average (Δt-weighted) of the mean pressure within a spacing of mid-depth, over
/// `from..to` s.
fn mid_depth_pressure(world: &mut World<Vec2>, from: f64, to: f64, mut each: impl FnMut(&eddy::StepReport)) -> f64 {
    let dx = world.params.spacing;
    let (mut sum, mut duration) = (0.0, 0.0);
    while world.time < to {
        let report = world.step().unwrap();
        each(&report);
        if world.time < from {
            continue;
        }
        let (mut band, mut samples) = (0.0, 0usize);
        for (x, &p) in world.fluid.position.iter().zip(&world.fluid.pressure) {
            if (x.y - 0.5).abs() < dx {
                band += p as f64;
                samples += 1;
            }
        }
        sum += report.dt as f64 * band / samples as f64;
        duration += report.dt as f64;
    }
    sum / duration
}

#[test]
fn hydrostatic_tank_holds_with_steps_twenty_times_longer() {
    let wcsph_dt = tank(Solver::default()).build().unwrap().step().unwrap().dt;
    // The adaptive rule keeps the iterations near 30–60 (steps of ~3 ms here); fixed at 20×
    // the Müller solver's step, the Jacobi iterations must carry the pressure through 40
    // particles of depth and take up to ~150 (with a limit of 100, a tenth of the steps
    // stopped short of the tolerance; the default is 300).
    let options = DfsphOptions::default();
    let mut scene = tank(Solver::Dfsph(options));
    scene.time_step = Some(TimeStep::Fixed(20.0 * wcsph_dt));
    let mut world = scene.build().unwrap();
    let (mut steps, mut unconverged, mut iterations, mut worst, mut sum) = (0usize, 0usize, 0u64, 0.0f32, 0.0f64);
    let mut dts = Vec::new();
    let measured = mid_depth_pressure(&mut world, 2.0, 2.5, |report| {
        let solver = report.pressure_solver.expect("DFSPH reports its solvers");
        steps += 1;
        iterations += solver.density_iterations as u64;
        worst = worst.max(solver.density_error);
        sum += solver.density_error as f64;
        unconverged += usize::from(!solver.converged);
        dts.push(report.dt);
    });
    let expected = 1000.0 * 9.81 * 0.5;
    let error = (measured - expected).abs() / expected;
    dts.sort_by(f32::total_cmp);
    let median_dt = dts[dts.len() / 2];
    println!(
        "DFSPH tank: mid-depth {measured:.1} Pa against {expected:.1} Pa ({:+.2} %), {steps} steps, median Δt {median_dt:.2e} s \
         = {:.1}× the Müller solver's {wcsph_dt:.2e} s, {:.1} density iterations per step, {unconverged} steps unconverged, \
         density error {:.2e} on average, {worst:.2e} at worst",
        100.0 * (measured - expected) / expected,
        median_dt / wcsph_dt,
        iterations as f64 / steps as f64,
        sum / steps as f64
    );
    assert!(error < 0.03, "mid-depth pressure off by {:.2} %", error * 100.0);
    // The average density error stays below the tolerance; the steps that reach the iteration
    // limit (a few, while gravity ramps up) end close to it.
    assert!(sum / steps as f64 <= options.max_density_error as f64);
    assert!(worst <= 2.0 * options.max_density_error, "a step ended at a density error of {worst}");
    assert!(unconverged * 50 <= steps, "{unconverged} of {steps} steps did not converge");
    assert!(median_dt >= 20.0 * wcsph_dt, "median step {median_dt} against the Müller solver's {wcsph_dt}");
    // The fluid stays in the tank and at its height.
    let top = world.fluid.position.iter().map(|p| p.y).fold(0.0f32, f32::max);
    assert!((top - 1.0).abs() < 0.03, "surface at {top}");
}

/// A periodic box without gravity, at rest: nothing moves, and no pressure builds.
#[test]
fn a_box_at_rest_stays_at_rest() {
    fn check<V: Vector>(cells: usize) {
        let dx = 1.0 / cells as f32;
        let mut scene = Scene::<V>::new(V::ZERO, V::splat(1.0), dx, (V::ZERO, V::splat(1.0)));
        scene.gravity = V::ZERO;
        scene.periodic = [true; 3];
        scene.solver = dfsph();
        let mut world = scene.build().unwrap();
        for _ in 0..20 {
            let report = world.step().unwrap();
            assert!(report.pressure_solver.unwrap().converged, "{:?}", report.pressure_solver);
        }
        let speed = world.fluid.velocity.iter().map(|v| v.length()).fold(0.0f32, f32::max);
        assert!(speed < 1e-4, "{}D box moves at {speed} m/s", V::DIM);
    }
    check::<Vec2>(20);
    check::<Vec3A>(8);
}

/// A periodic box of fluid with four velocity waves along x (compression where the flow
/// converges, expansion where it diverges), stepped at a fixed `dt`.
fn waves(options: DfsphOptions, dt: f32) -> World<Vec2> {
    let mut scene = Scene::<Vec2>::new(Vec2::ZERO, Vec2::ONE, 1.0 / 30.0, (Vec2::ZERO, Vec2::ONE));
    scene.gravity = Vec2::ZERO;
    scene.periodic = [true, true, false];
    scene.solver = Solver::Dfsph(options);
    scene.time_step = Some(TimeStep::Fixed(dt));
    let mut world = scene.build().unwrap();
    for (x, v) in world.fluid.position.iter().zip(world.fluid.velocity.iter_mut()) {
        *v = Vec2::new(-(4.0 * std::f32::consts::TAU * x.x).sin(), 0.0) * 0.2;
    }
    world
}

/// A compressing flow in a periodic box: the density solver removes the compression it
/// predicts within its tolerance, and a step limited to one iteration reports that it did not
/// converge.
#[test]
fn the_density_solver_removes_a_compression_and_reports_when_it_cannot() {
    let build = |options: DfsphOptions| waves(options, 0.001);
    let mut world = build(DfsphOptions::default());
    let report = world.step().unwrap().pressure_solver.unwrap();
    println!("{report:?}");
    assert!(report.converged && report.density_error <= 5e-4 && report.density_iterations >= 2);
    // Its peak is the largest particle's error, within the peak tolerance: none left above it.
    let peak_tolerance = DfsphOptions::default().max_peak_density_error;
    assert!(report.peak_density_error >= report.density_error && report.peak_density_error <= peak_tolerance);
    assert_eq!(report.above_peak.total(), 0);
    // The next step's densities: the compression was removed.
    let next = world.step().unwrap();
    assert!(next.max_density_error < 0.01, "density error {} after the solve", next.max_density_error);
    let options =
        DfsphOptions { max_density_error: 1e-7, max_peak_density_error: 1e-6, max_iterations: 1, ..Default::default() };
    let mut world = build(options);
    let report = world.step().unwrap().pressure_solver.unwrap();
    assert!(!report.converged && report.density_iterations == 1);
    // The particles it left above the peak tolerance are counted, none at a wall or in a splash
    // (a periodic box; a few where the waves pull the fluid apart have less than a full
    // neighbourhood), and the peak is above the tolerance.
    let above = report.above_peak;
    println!("{above:?}, peak {}", report.peak_density_error);
    assert!(report.peak_density_error > 1e-6);
    assert!(above.bulk > 0 && above.wall == 0 && above.splash == 0, "{above:?}");
    assert!(above.total() < world.fluid.len() as u64);
}

/// The same waves with a two-sided pressure: the solver removes the expansions as well as the
/// compressions (the one-sided solver leaves the expanded bands under ρ0).
#[test]
fn a_two_sided_pressure_removes_expansions_too() {
    let spread = |negative_pressure: bool| {
        let mut world = waves(DfsphOptions { negative_pressure, ..Default::default() }, 0.004);
        let report = world.step().unwrap().pressure_solver.unwrap();
        assert!(report.converged, "{report:?}");
        world.step().unwrap();
        let rho = &world.fluid.density;
        let (lo, hi) = rho.iter().fold((f32::MAX, f32::MIN), |(a, b), &r| (a.min(r), b.max(r)));
        (lo / 1000.0 - 1.0, hi / 1000.0 - 1.0)
    };
    let (one_lo, one_hi) = spread(false);
    let (two_lo, two_hi) = spread(true);
    println!("one-sided {one_lo:+.2e} … {one_hi:+.2e}, two-sided {two_lo:+.2e} … {two_hi:+.2e}");
    // Measured: one-sided −1.8e-3 … +7.8e-4, two-sided ±1.3e-5.
    assert!(one_lo < -1e-3, "the one-sided solver left no expansion ({one_lo})");
    assert!(two_lo.abs().max(two_hi.abs()) < 2e-4, "two-sided: {two_lo} … {two_hi}");
}

fn run_with_threads<V: Vector>(scene: &Scene<V>, threads: usize, steps: usize) -> Vec<u32> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let mut world = scene.build().unwrap();
        for _ in 0..steps {
            world.step().unwrap();
        }
        let x = world.fluid.positions_by_id();
        let v = world.fluid.velocities_by_id();
        x.iter().chain(&v).flat_map(|p| p.to_xyz()).map(f32::to_bits).collect()
    })
}

#[test]
fn results_are_bit_identical_across_thread_counts() {
    let mut scene2 = Scene::<Vec2>::dam_break(3000);
    scene2.solver = dfsph();
    let one = run_with_threads(&scene2, 1, 150);
    assert_eq!(one, run_with_threads(&scene2, 2, 150));
    assert_eq!(one, run_with_threads(&scene2, 3, 150));
    let mut scene3 = Scene::<Vec3A>::dam_break(4000);
    scene3.solver = dfsph();
    assert_eq!(run_with_threads(&scene3, 1, 60), run_with_threads(&scene3, 2, 60));
}

#[test]
fn restoring_a_state_continues_bit_identically() {
    restore_continues(DfsphOptions::default());
    // The continuity densities travel in the state too.
    restore_continues(DfsphOptions { continuity_density: true, ..Default::default() });
}

fn restore_continues(options: DfsphOptions) {
    let mut scene = Scene::<Vec2>::dam_break(2000);
    scene.solver = Solver::Dfsph(options);
    let mut straight = scene.build().unwrap();
    let mut first = scene.build().unwrap();
    for _ in 0..40 {
        first.step().unwrap();
        straight.step().unwrap();
    }
    let mut resumed = scene.build().unwrap();
    resumed.restore(first.state()).unwrap();
    for _ in 0..40 {
        let a = straight.step().unwrap();
        let b = resumed.step().unwrap();
        assert_eq!(a, b);
    }
    assert_eq!(straight.state(), resumed.state());
    // A cold start from the same positions and velocities is a different run.
    let mut state = first.state();
    state.solver_state.clear();
    let mut cold = scene.build().unwrap();
    cold.restore(state).unwrap();
    let mut again = scene.build().unwrap();
    again.restore(first.state()).unwrap();
    assert_ne!(cold.step().unwrap(), again.step().unwrap());
}

#[test]
fn a_diverging_density_solve_stops_the_run_with_its_cause() {
    // Measured: a 60 × 60 block at rest without gravity, support 4 spacings (2D): the Jacobi
    // iteration's error grows from step 3 and reaches 6e20 at step 9. Before this check the run
    // went on with garbage velocities.
    let side = 0.05f32;
    let mut scene =
        Scene::<Vec2>::new(Vec2::splat(-side), Vec2::splat(2.0 * side), side / 60.0, (Vec2::ZERO, Vec2::splat(side)));
    scene.gravity = Vec2::ZERO;
    scene.support_ratio = 4.0;
    scene.solver = Solver::Dfsph(DfsphOptions::default());
    let mut world = scene.build().unwrap();
    match world.run_until(0.05) {
        Err(e @ SimError::PressureSolveDiverged { .. }) => {
            let text = e.to_string();
            assert!(text.contains("diverged") && text.contains("solver.relaxation"), "{text}");
        }
        other => panic!("expected a diverged solve, got {:?}", other.map(|_| world.step)),
    }
    // What the error suggests: a Jacobi weight of 0.25 converges on the same block.
    scene.solver = Solver::Dfsph(DfsphOptions { relaxation: 0.25, ..Default::default() });
    let mut world = scene.build().unwrap();
    world.run_until(0.05).unwrap();
    let speed = world.fluid.velocity.iter().map(|v| v.length()).fold(0.0f32, f32::max);
    assert!(speed < 1e-3, "the block at rest moves at {speed} m/s");
}
