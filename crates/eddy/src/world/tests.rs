use super::*;
use crate::density;
use crate::params::{DfsphOptions, EquationOfState, Solver, ViscosityModel, WcsphOptions};
use crate::solver::{Dfsph, Wcsph};

fn is_send_sync<T: Send + Sync>() {}

/// A DFSPH world after `steps` steps, at the start of the next: re-sorted, with fresh lists
/// of both kinds and densities.
fn dfsph_world<V: Vector>(mut scene: crate::Scene<V>, options: DfsphOptions, steps: usize) -> World<V> {
    scene.solver = Solver::Dfsph(options);
    let mut world = scene.build().unwrap();
    for _ in 0..steps {
        world.step().unwrap();
    }
    world.sort_fluid();
    let pass = DensityPass {
        params: &world.params,
        boundary: &world.boundary,
        images: &world.images,
        search: Some(World::search(&world.grid, &world.boundary_grid, &world.params)),
        fluid_pairs: true,
    };
    pass.kernel_sums(&mut world.fluid, &mut world.neighborhoods);
    density::finish(&mut world.fluid, &world.neighborhoods);
    world
}

/// DFSPH's viscous pass over its pairs (each once) gives the weakly compressible force pass's
/// accelerations and XSPH corrections (each pair from both sides, with a zero equation of
/// state) up to rounding, for both viscosity models, on a moving 2D and 3D dam break (with
/// walls): the two solvers visit the pairs differently but share the viscous terms.
#[test]
fn dfsph_pair_forces_match_the_two_sided_force_pass() {
    fn check<V: Vector>(mut scene: crate::Scene<V>, morris: bool) {
        scene.forces.viscosity = 0.05;
        if morris {
            scene.forces.viscosity_model = ViscosityModel::Morris1997;
        }
        // Without the walls' hydrostatic push, which DFSPH's viscous pass adds and the weakly
        // compressible pass folds into its pressure term (zero here); the tank cases check it.
        let options = DfsphOptions { wall_hydrostatic: false, ..Default::default() };
        let mut world = dfsph_world(scene, options, 20);
        assert!(world.params.forces.xsph > 0.0);
        let gravity = world.current_gravity();
        let params = world.params;
        let mut wcsph = Wcsph::new(
            &params,
            WcsphOptions {
                artificial_viscosity: 0.0,
                clamp_negative_pressure: false,
                wall_hydrostatic: false,
                ..Default::default()
            },
        );
        wcsph.equation_of_state = EquationOfState::Linear { stiffness: 0.0 };
        let mut dfsph = Dfsph::<V>::new(&params, options);
        let World { fluid, forces, boundary, neighborhoods, images, grid, .. } = &mut world;
        let ctx = StepContext { params: &params, boundary, lists: neighborhoods, images, grid, gravity };
        dfsph.prepare(&ctx, fluid, false);
        // The densities of the lists' kernel sums, for both (the sums are consumed by `finish`).
        let densities = fluid.density.clone();
        dfsph.volumes = densities.iter().map(|&rho| [rho, fluid.mass / rho]).collect();
        wcsph.factors = densities.iter().map(|&rho| [rho, 0.0, 0.0, fluid.mass / rho]).collect();
        fluid.pressure.fill(0.0);
        wcsph.forces(&ctx, fluid, forces, None);
        let (two_sided, smooth) = (fluid.acceleration.clone(), forces.xsph.clone());
        fluid.acceleration.fill(V::ZERO);
        dfsph.viscous_forces(&ctx, fluid, &forces.viscous, &mut forces.xsph);
        let scale = two_sided.iter().map(|a| (*a - gravity).length()).fold(0.0f32, f32::max);
        let smooth_scale = smooth.iter().map(|a| a.length()).fold(0.0f32, f32::max);
        assert!(scale > 1e-3 && smooth_scale > 1e-4, "{scale} {smooth_scale}");
        // Up to the rounding of the sums and of gravity's share.
        let rounding = 4.0 * f32::EPSILON * gravity.length();
        for (i, (a, b)) in two_sided.iter().zip(&fluid.acceleration).enumerate() {
            assert!(
                (*a - *b).length() <= 1e-4 * scale + rounding,
                "{}D morris {morris}, particle {i}: {a:?} against {b:?}",
                V::DIM
            );
        }
        for (i, (a, b)) in smooth.iter().zip(&forces.xsph).enumerate() {
            assert!((*a - *b).length() <= 1e-4 * smooth_scale, "{}D XSPH, particle {i}: {a:?} against {b:?}", V::DIM);
        }
    }
    for morris in [false, true] {
        check(crate::Scene::<glam::Vec2>::dam_break(1500), morris);
        check(crate::Scene::<glam::Vec3A>::dam_break(3000), morris);
    }
}

#[test]
fn dfsph_pairs_from_the_grid_match_the_pairs_from_the_lists() {
    // Without a skin, DFSPH takes its pairs and the fluid's kernel sums from the grid's scan
    // ahead (each pair once, from its smaller slot) instead of the fluid lists: the same pairs
    // in the same order, and the same densities and factors up to rounding.
    fn check<V: Vector>(mut scene: crate::Scene<V>) {
        scene.neighbor_skin = Some(0.0);
        let world = dfsph_world(scene, DfsphOptions::default(), 30);
        assert_eq!(world.params.neighbor_skin, 0.0);
        let gravity = world.current_gravity();
        let options = DfsphOptions::default();
        let mut dfsph = Dfsph::<V>::new(&world.params, options);
        let ctx = StepContext {
            params: &world.params,
            boundary: &world.boundary,
            lists: &world.neighborhoods,
            images: &world.images,
            grid: &world.grid,
            gravity,
        };
        let fluid = &world.fluid;
        let mut listed = fluid.clone();
        dfsph.prepare(&ctx, &mut listed, false);
        let (expected, alpha) = dfsph.pairs_and_alpha();
        // From the grid: the boundary's sums only, then the pairs' pass.
        let mut direct = fluid.clone();
        let mut lists = ctx.lists.clone();
        let pass = DensityPass {
            params: ctx.params,
            boundary: ctx.boundary,
            images: ctx.images,
            search: Some(NeighborSearch {
                fluid: ctx.grid,
                boundary: &world.boundary_grid,
                radius: ctx.params.support_radius,
            }),
            fluid_pairs: false,
        };
        pass.kernel_sums(&mut direct, &mut lists);
        assert!(lists.fluid.is_empty(), "the fast path builds no fluid lists");
        let grid_ctx = StepContext { lists: &lists, ..ctx };
        dfsph.prepare(&grid_ctx, &mut direct, true);
        density::finish(&mut direct, &lists);
        let (pairs, direct_alpha) = dfsph.pairs_and_alpha();
        assert!(expected.len() > 3 * fluid.len(), "{} pairs", expected.len());
        assert_eq!(pairs.len(), expected.len());
        let close = |a: f32, b: f32, scale: f32| (a - b).abs() <= 1e-5 * scale;
        let g_scale = expected.iter().flat_map(|p| p.2).fold(0.0f32, |m, g| m.max(g.abs()));
        for (p, q) in pairs.iter().zip(&expected) {
            assert_eq!((p.0, p.1), (q.0, q.1), "{}D: the pairs' order", V::DIM);
            assert!((0..3).all(|a| close(p.2[a], q.2[a], g_scale)), "{}D pair {p:?} against {q:?}", V::DIM);
        }
        let rest = ctx.params.rest_density;
        for (i, (a, b)) in direct.density.iter().zip(&fluid.density).enumerate() {
            assert!(close(*a, *b, rest), "{}D particle {i}: density {a} against {b}", V::DIM);
        }
        for (i, (a, b)) in direct_alpha.iter().zip(&alpha).enumerate() {
            assert!(close(*a, *b, b.abs()), "{}D particle {i}: α {a} against {b}", V::DIM);
        }
    }
    check(crate::Scene::<glam::Vec2>::dam_break(1500));
    check(crate::Scene::<glam::Vec3A>::dam_break(4000));
}

#[test]
fn world_is_send_and_sync() {
    is_send_sync::<World<glam::Vec2>>();
    is_send_sync::<World<glam::Vec3A>>();
}

#[test]
fn state_set_by_id_lands_on_the_right_particles_and_is_checked() {
    let mut world = crate::Scene::<glam::Vec2>::dam_break(300).build().unwrap();
    for _ in 0..40 {
        world.step().unwrap();
    }
    // Re-sorted by now: the storage order is not the id order.
    assert!(world.fluid.id.iter().enumerate().any(|(k, &id)| id as usize != k));
    let shifted: Vec<glam::Vec2> =
        world.fluid.positions_by_id().iter().map(|x| *x + glam::Vec2::new(0.01, 0.0)).collect();
    world.set_positions_by_id(&shifted).unwrap();
    assert_eq!(world.fluid.positions_by_id(), shifted);
    let velocities: Vec<glam::Vec2> = (0..world.fluid.len()).map(|i| glam::Vec2::new(i as f32 * 1e-3, 0.0)).collect();
    world.set_velocities_by_id(&velocities).unwrap();
    assert_eq!(world.fluid.velocities_by_id(), velocities);
    // The lists are rebuilt for the new positions.
    assert!(world.step().unwrap().rebuilt);

    let n = world.fluid.len();
    let short = vec![glam::Vec2::ZERO; n - 1];
    assert!(matches!(world.set_positions_by_id(&short), Err(SetupError::InvalidState { quantity: "positions", .. })));
    let mut bad = world.fluid.positions_by_id();
    bad[3] = glam::Vec2::new(f32::NAN, 1.0);
    let e = world.set_velocities_by_id(&bad).unwrap_err().to_string();
    assert!(e.contains("particle 3 has a non-finite value"), "{e}");
    bad[3] = glam::Vec2::new(1.0e3, 1.0);
    let e = world.set_positions_by_id(&bad).unwrap_err().to_string();
    assert!(e.contains("particle 3 at [1000.0, 1.0] is outside the domain"), "{e}");
}
