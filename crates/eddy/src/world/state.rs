//! What a checkpoint holds, and how a world continues from it bit for bit.

use super::World;
use crate::density::{self, DensityPass};
use crate::error::SetupError;
use crate::vector::Vector;

/// The state that, with the scene, determines the rest of a run: what a checkpoint holds.
/// Arrays are in the current particle order (the cell order of the last list build).
#[derive(Debug, Clone, PartialEq)]
pub struct WorldState<V: Vector> {
    /// Steps taken.
    pub step: u64,
    /// Simulated time (s).
    pub time: f64,
    /// Steps whose neighbour lists were rebuilt.
    pub rebuilds: u64,
    /// Positions (m).
    pub position: Vec<V>,
    /// Velocities (m/s).
    pub velocity: Vec<V>,
    /// Original index of each particle.
    pub id: Vec<u32>,
    /// Positions at the last neighbour-list build (`None` before the first step).
    pub reference: Option<Vec<V>>,
    /// The solver's own state: empty for the weakly compressible solver; for DFSPH the last
    /// step's Δt, the step cap, then the warm starts (π and π^v Δt per particle, in the current
    /// order) and, with the continuity density, the densities.
    pub solver_state: Vec<f32>,
}

impl<V: Vector> World<V> {
    /// The state a checkpoint needs to continue the run exactly.
    pub fn state(&self) -> WorldState<V> {
        WorldState {
            step: self.step,
            time: self.time,
            rebuilds: self.rebuilds,
            position: self.fluid.position.clone(),
            velocity: self.fluid.velocity.clone(),
            id: self.fluid.id.clone(),
            reference: self.reference.clone(),
            solver_state: self.solver.state(),
        }
    }

    /// Continues from `state` (taken from a world built from the same scene): afterwards the
    /// run is bit-identical to the one the state was taken from. The neighbour lists are rebuilt
    /// from the positions of their last build, so they are the lists that run was using.
    pub fn restore(&mut self, state: WorldState<V>) -> Result<(), SetupError> {
        let n = self.fluid.len();
        let mut ids = state.id.clone();
        ids.sort_unstable();
        let consistent = state.position.len() == n
            && state.velocity.len() == n
            && state.reference.as_ref().is_none_or(|r| r.len() == n)
            && ids.iter().enumerate().all(|(i, &id)| id as usize == i);
        if !consistent {
            return Err(SetupError::InvalidParameter {
                field: "checkpoint",
                value: state.position.len() as f32,
                allowed: "a state of the same particles as the scene's",
            });
        }
        self.solver.restore(&state.solver_state, n)?;
        self.step = state.step;
        self.time = state.time;
        self.rebuilds = state.rebuilds;
        self.fluid.velocity = state.velocity;
        self.fluid.id = state.id;
        self.reference = None;
        self.fluid.position = state.position;
        if let Some(mut reference) = state.reference {
            // The lists were built with the particles sorted and at `reference`: sorting them
            // again finds the same order (the identity), and the scan the same lists.
            std::mem::swap(&mut self.fluid.position, &mut reference);
            self.grid.sort(&self.fluid.position);
            let identity = self.grid.order().iter().enumerate().all(|(i, &k)| k as usize == i);
            if identity {
                self.grid.bind(&self.fluid.position);
                let pass = DensityPass {
                    params: &self.params,
                    boundary: &self.boundary,
                    images: &self.images,
                    search: Some(Self::search(&self.grid, &self.boundary_grid, &self.params)),
                    fluid_pairs: true,
                };
                pass.kernel_sums(&mut self.fluid, &mut self.neighborhoods);
                density::finish(&mut self.fluid, &self.neighborhoods);
            }
            std::mem::swap(&mut self.fluid.position, &mut reference);
            if identity {
                self.reference = Some(reference);
            }
        }
        Ok(())
    }
}
