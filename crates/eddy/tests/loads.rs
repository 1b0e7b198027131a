//! The fluid's loads on the solids ([`eddy::loads`]): Archimedes on a submerged box, the
//! walls holding the fluid's weight, Newton's third law at every step, and sums that do not
//! depend on the thread count.

use eddy::boundary::{Shape, CONTAINER};
use eddy::glam::{Vec2, Vec3A};
use eddy::loads::Load;
use eddy::{Scene, Vector, World};

/// The fluid's vertical momentum (kg·m/s).
fn vertical_momentum<V: Vector>(world: &World<V>) -> f64 {
    world.fluid.velocity.iter().map(|v| v.to_xyz()[1] as f64).sum::<f64>() * world.params.mass as f64
}

/// The time average (each step weighted by its Δt) of the loads over `window` s after `settle` s,
/// and the mean rate of change of the fluid's vertical momentum over that window.
fn mean_loads<V: Vector>(world: &mut World<V>, settle: f64, window: f64) -> (Vec<Load>, f64) {
    world.measure_loads(true).unwrap();
    while world.time < settle {
        world.step().unwrap();
    }
    let (start, momentum) = (world.time, vertical_momentum(world));
    let solids = world.loads().unwrap().len();
    let (mut sum, mut duration) = (vec![Load::default(); solids], 0.0);
    while world.time < settle + window {
        let dt = world.step().unwrap().dt as f64;
        for (s, load) in sum.iter_mut().zip(world.loads().unwrap()) {
            for a in 0..3 {
                s.force[a] += dt * load.force[a];
                s.torque[a] += dt * load.torque[a];
            }
        }
        duration += dt;
    }
    for s in &mut sum {
        s.force = s.force.map(|f| f / duration);
        s.torque = s.torque.map(|t| t / duration);
    }
    (sum, (vertical_momentum(world) - momentum) / (world.time - start))
}

/// What the fluid does to a box held under water in a tank at rest, spacing `dx`.
struct Submerged {
    /// The box's upward load over ρ0 g A, the weight of the water it displaces, minus one.
    buoyancy_error: f64,
    /// The sideways load and the torque about the box's centre, over ρ0 g A (and ρ0 g A · 1 m).
    sideways: f64,
    turn: f64,
    /// What the container and the box hold together over the fluid's weight less the rate at
    /// which its vertical momentum grew (the fluid still settles a little), minus one.
    held_error: f64,
}

fn submerged_box(dx: f32) -> Submerged {
    let mut scene = Scene::<Vec2>::new(Vec2::ZERO, Vec2::new(1.0, 1.4), dx, (Vec2::ZERO, Vec2::new(1.0, 1.0)));
    scene.gravity_ramp = 0.5;
    let (lo, hi) = (Vec2::new(0.3, 0.3), Vec2::new(0.7, 0.6));
    scene.obstacles.push(Shape::Box { lo, hi });
    let mut world = scene.build().unwrap();
    let (loads, settling) = mean_loads(&mut world, 2.0, 0.5);
    assert_eq!(loads.len(), 2, "the container and the box");
    let (rho0, g) = (world.params.rest_density as f64, 9.81f64);
    let buoyancy = rho0 * g * ((hi.x - lo.x) * (hi.y - lo.y)) as f64;
    let weight = world.fluid.total_mass() * g;
    let on_box = loads[1];
    let centre = [0.5 * (lo.x + hi.x) as f64, 0.5 * (lo.y + hi.y) as f64, 0.0];
    let held: f64 = loads.iter().map(|l| l.force[1]).sum();
    let result = Submerged {
        buoyancy_error: on_box.force[1] / buoyancy - 1.0,
        sideways: on_box.force[0] / buoyancy,
        turn: on_box.torque_about(centre)[2] / buoyancy,
        held_error: -held / (weight + settling) - 1.0,
    };
    println!(
        "dx {dx}: buoyancy {:+.2} %, sideways {:+.2} %, torque {:+.4} m, container {:?}, held {:+.3} %",
        100.0 * result.buoyancy_error,
        100.0 * result.sideways,
        result.turn,
        loads[CONTAINER as usize].force,
        100.0 * result.held_error
    );
    result
}

/// Archimedes: the fluid pushes a submerged box up with the weight of the water it displaces,
/// ρ0 g A per metre of depth, and not sideways or round; the container and the box together
/// hold the fluid's weight. The boundary particles sit on the box's surface and the fluid keeps
/// about a spacing from them, so the box the fluid sees is larger by O(dx): the error must
/// shrink as the spacing does (VALIDATION.md has the resolution study).
#[test]
fn a_submerged_box_is_pushed_up_by_the_weight_of_the_water_it_displaces() {
    let (coarse, fine) = (submerged_box(1.0 / 20.0), submerged_box(1.0 / 40.0));
    assert!(fine.buoyancy_error.abs() < 0.06, "buoyancy off by {:.2} %", 100.0 * fine.buoyancy_error);
    assert!(
        fine.buoyancy_error.abs() < coarse.buoyancy_error.abs(),
        "the buoyancy error does not shrink with the spacing: {} then {}",
        coarse.buoyancy_error,
        fine.buoyancy_error
    );
    for s in [&coarse, &fine] {
        assert!(s.held_error.abs() < 1e-3, "the solids hold the fluid's weight off by {}", s.held_error);
    }
    assert!(fine.sideways.abs() < 0.02, "sideways {}", fine.sideways);
    // The torque over the buoyancy is the lever arm of its line of action about the box's
    // centre: within a fifth of a spacing, the still-sloshing fluid's spread (VALIDATION.md
    // "The defaults").
    assert!(fine.turn.abs() < 0.2 * (1.0 / 40.0), "torque {}", fine.turn);
}

/// At every step of a dam break against an obstacle, the loads on the solids are the opposite
/// of the force the solids exert on the fluid, Σ_i m (a_i − g): the fluid's own pairs cancel.
#[test]
fn the_loads_are_what_the_solids_push_the_fluid_with() {
    fn check<V: Vector>(mut scene: Scene<V>, obstacle: Shape<V>, steps: usize) {
        scene.obstacles.push(obstacle);
        let mut world = scene.build().unwrap();
        world.measure_loads(true).unwrap();
        for step in 0..steps {
            let g = world.current_gravity();
            world.step().unwrap();
            let m = world.fluid.mass as f64;
            let mut on_fluid = [0.0f64; 3];
            for a in &world.fluid.acceleration {
                let f = (*a - g).to_xyz();
                for (sum, f) in on_fluid.iter_mut().zip(f) {
                    *sum += m * f as f64;
                }
            }
            let loads = world.loads().unwrap();
            let scale: f64 = loads.iter().map(|l| l.force.iter().map(|f| f.abs()).sum::<f64>()).sum();
            for (k, on_fluid) in on_fluid.iter().enumerate().take(V::DIM) {
                let total: f64 = loads.iter().map(|l| l.force[k]).sum();
                assert!(
                    (total + on_fluid).abs() <= 1e-4 * scale,
                    "{}D step {step}, axis {k}: loads {total}, on the fluid {}",
                    V::DIM,
                    on_fluid
                );
            }
        }
    }
    check(Scene::<Vec2>::dam_break(2000), Shape::Sphere { center: Vec2::new(2.0, 0.3), radius: 0.3 }, 400);
    check(Scene::<Vec3A>::dam_break(3000), Shape::Sphere { center: Vec3A::new(0.8, 0.2, 0.5), radius: 0.2 }, 60);
}

#[test]
fn loads_do_not_depend_on_the_thread_count() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut scene = Scene::<Vec2>::dam_break(3000);
            scene.obstacles.push(Shape::Sphere { center: Vec2::new(2.0, 0.3), radius: 0.3 });
            let mut world = scene.build().unwrap();
            world.measure_loads(true).unwrap();
            (0..200).map(|_| (world.step().unwrap(), world.loads().unwrap().to_vec())).last().unwrap().1
        })
    };
    assert_eq!(run(1), run(2));
}

/// Under DFSPH the loads are its pressure solves' (the divergence solve's impulse, the density
/// solve's pressure) and its walls' other terms: at every step of a dam break against an
/// obstacle they are the opposite of the solids' push on the fluid, Σ_i m ((v_i' − v_i)/Δt − g)
/// (without XSPH, which DFSPH applies to the velocities and which does not conserve momentum
/// between particles of different densities).
#[test]
fn dfsph_loads_are_what_the_solids_push_the_fluid_with() {
    fn check<V: Vector>(mut scene: Scene<V>, obstacle: Shape<V>, steps: usize) {
        scene.obstacles.push(obstacle);
        scene.solver = eddy::Solver::Dfsph(Default::default());
        scene.forces.xsph = 0.0;
        let mut world = scene.build().unwrap();
        world.measure_loads(true).unwrap();
        let momentum = |world: &World<V>| {
            let m = world.fluid.mass as f64;
            let mut p = [0.0f64; 3];
            for v in &world.fluid.velocity {
                for (sum, v) in p.iter_mut().zip(v.to_xyz()) {
                    *sum += m * v as f64;
                }
            }
            p
        };
        let mut before = momentum(&world);
        for step in 0..steps {
            let g = world.current_gravity().to_xyz();
            let report = world.step().unwrap();
            let dt = report.dt as f64;
            if report.wall_contacts > 0 {
                // The walls' backstop (crate::boundary::BoxWalls) reflected a particle, which
                // no load accounts for: the check ends here.
                assert!(step >= steps / 2, "{}D: a particle reached the backstop at step {step}", V::DIM);
                println!("{}D: the backstop reflected a particle at step {step}", V::DIM);
                return;
            }
            let after = momentum(&world);
            let weight = world.fluid.total_mass();
            let loads = world.loads().unwrap();
            let scale: f64 = loads.iter().map(|l| l.force.iter().map(|f| f.abs()).sum::<f64>()).sum();
            for k in 0..V::DIM {
                let on_fluid = (after[k] - before[k]) / dt - weight * g[k] as f64;
                let total: f64 = loads.iter().map(|l| l.force[k]).sum();
                assert!(
                    (total + on_fluid).abs() <= 1e-3 * scale,
                    "{}D step {step}, axis {k}: loads {total}, on the fluid {on_fluid}",
                    V::DIM
                );
            }
            before = after;
        }
    }
    check(Scene::<Vec2>::dam_break(2000), Shape::Sphere { center: Vec2::new(2.0, 0.3), radius: 0.3 }, 200);
    check(Scene::<Vec3A>::dam_break(3000), Shape::Sphere { center: Vec3A::new(0.8, 0.2, 0.5), radius: 0.2 }, 60);
}
