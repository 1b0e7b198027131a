//! Measurements of a running world that validation and tests compare with experiments.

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
