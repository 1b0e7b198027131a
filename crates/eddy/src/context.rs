//! The inputs every pass of a step reads, borrowed together ([`StepContext`]).

use crate::boundary::BoundaryParticles;
use crate::neighbors::{Grid, Neighborhoods, Periodicity};
use crate::params::Parameters;
use crate::vector::Vector;

/// What the passes of one step read besides the fluid: the derived parameters, the static
/// boundary, this step's neighbour lists, the periodic images, the fluid's grid and the gravity
/// of the step. The fluid travels beside it, since the passes write to it.
#[derive(Debug, Clone, Copy)]
pub struct StepContext<'a, V: Vector> {
    /// The derived parameters (kernel, support radius, rest density, …).
    pub params: &'a Parameters,
    /// The boundary particles, sorted along their grid once.
    pub boundary: &'a BoundaryParticles<V>,
    /// This step's neighbour lists (built by the density pass).
    pub lists: &'a Neighborhoods,
    /// The periodic axes.
    pub images: &'a Periodicity<V>,
    /// The fluid's grid: the fluid was sorted by it and bound to it at the last rebuild (every
    /// step when the skin is 0).
    pub grid: &'a Grid<V>,
    /// Gravity at this step's time (the ramp applied).
    pub gravity: V,
}
