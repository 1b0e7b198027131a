//! What a checkpoint holds, and how a world continues from it bit for bit.

use super::{sort_boundary, World};
use crate::bodies::BodiesState;
use crate::density::{self, DensityPass};
use crate::emitters::Flow;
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
    /// The emitters' and sinks' counts and progress (`None` when the scene has neither).
    pub flow: Option<Flow>,
    /// The rigid bodies' engine state and the boundary's order (`None` when the scene has no
    /// bodies).
    pub bodies: Option<BodiesState<V>>,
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
            flow: self.flow(),
            bodies: self.bodies.as_ref().map(|b| b.state()),
        }
    }

    /// Continues from `state` (taken from a world built from the same scene): afterwards the
    /// run is bit-identical to the one the state was taken from. The neighbour lists are rebuilt
    /// from the positions of their last build, so they are the lists that run was using. With
    /// emitters or sinks the state may hold another number of particles than the scene's start;
    /// their ids must be distinct and below the state's next id.
    pub fn restore(&mut self, state: WorldState<V>) -> Result<(), SetupError> {
        match (&self.bodies, &state.bodies) {
            (Some(_), None) if state.step > 0 => {
                return Err(SetupError::InvalidState {
                    quantity: "checkpoint",
                    message: "the scene has rigid bodies and the checkpoint holds none (it was written by \
                              an eddy older than the bodies' checkpoints, or for another scene)"
                        .into(),
                })
            }
            (None, Some(_)) => {
                return Err(SetupError::InvalidState {
                    quantity: "checkpoint",
                    message: "the checkpoint holds rigid bodies and the scene has none".into(),
                })
            }
            _ => {}
        }
        let open = self.openings.is_some();
        let n = if open { state.position.len() } else { self.fluid.len() };
        let mut ids = state.id.clone();
        ids.sort_unstable();
        let ids_consistent = match (&state.flow, open) {
            (Some(flow), true) => ids.windows(2).all(|w| w[0] < w[1]) && ids.last().is_none_or(|&id| id < flow.next_id),
            // A state from before the first step of a run with emitters holds no counts.
            (None, true) => state.step == 0 && ids.iter().enumerate().all(|(i, &id)| id as usize == i),
            (None, false) => ids.iter().enumerate().all(|(i, &id)| id as usize == i),
            (Some(_), false) => false,
        };
        let consistent = state.position.len() == n
            && state.velocity.len() == n
            && state.id.len() == n
            && state.reference.as_ref().is_none_or(|r| r.len() == n)
            && ids_consistent;
        if !consistent {
            return Err(SetupError::InvalidParameter {
                field: "checkpoint",
                value: state.position.len() as f32,
                allowed: "a state of the same particles as the scene's",
            });
        }
        self.solver.restore(&state.solver_state, n)?;
        if let (Some(openings), Some(flow)) = (&mut self.openings, &state.flow) {
            if !openings.restore(flow) {
                return Err(SetupError::InvalidParameter {
                    field: "checkpoint",
                    value: flow.travelled.len() as f32,
                    allowed: "a state of a run with the scene's emitters",
                });
            }
        }
        let fluid = &mut self.fluid;
        fluid.acceleration.resize(n, V::ZERO);
        fluid.density.resize(n, self.params.rest_density);
        fluid.pressure.resize(n, 0.0);
        self.step = state.step;
        self.time = state.time;
        self.rebuilds = state.rebuilds;
        self.fluid.velocity = state.velocity;
        self.fluid.id = state.id;
        self.reference = None;
        self.fluid.position = state.position;
        if let (Some(bodies), Some(saved)) = (&mut self.bodies, state.bodies) {
            // The boundary in the state's order with the bodies where the lists were built, so
            // that sorting it finds the same order and the lists below are the run's. A state
            // without the order (a split run's) is sorted here: by (cell, built slot), as every
            // list build sorts it.
            let sort = saved.boundary_order.is_empty();
            bodies
                .restore(saved, &mut self.boundary)
                .map_err(|message| SetupError::InvalidState { quantity: "checkpoint", message })?;
            if sort {
                sort_boundary(&mut self.boundary, &mut self.boundary_grid);
                bodies.resorted(self.boundary_grid.order());
            }
            self.boundary_grid.sort(&self.boundary.position);
            if self.boundary_grid.order().iter().enumerate().any(|(k, &o)| o as usize != k) {
                return Err(SetupError::InvalidState {
                    quantity: "checkpoint",
                    message: "the checkpoint's boundary is not in its grid's order: it is not of this scene".into(),
                });
            }
            self.boundary_grid.bind(&self.boundary.position);
        }
        if let Some(reference) = state.reference {
            self.rebuild_lists_at(reference);
        }
        if let Some(bodies) = &self.bodies {
            bodies.place(&mut self.boundary);
        }
        Ok(())
    }

    /// The neighbour lists as they were built with the particles sorted and at `reference`:
    /// sorting them again finds the same order (the identity), and the scan the same lists.
    /// Returns false (and keeps no reference: the next step rebuilds) when the order is not
    /// the identity.
    pub(crate) fn rebuild_lists_at(&mut self, mut reference: Vec<V>) -> bool {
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
        self.reference = identity.then_some(reference);
        identity
    }

    /// The positions of the last list build, in the current order (`None` before the first).
    pub(crate) fn reference(&self) -> Option<&[V]> {
        self.reference.as_deref()
    }

    /// Sets the fluid's positions, given in id order (`positions[i]` for the particle with the
    /// i-th smallest id — of id `i` without emitters and sinks — as
    /// [`crate::Fluid::positions_by_id`] returns them). Each must be finite and inside the
    /// grid's box (the domain, widened by the boundary's layers); the neighbour lists are
    /// rebuilt at the next step, and the densities and pressures are those of the last step
    /// until then.
    pub fn set_positions_by_id(&mut self, positions: &[V]) -> Result<(), SetupError> {
        self.check_by_id("positions", positions)?;
        let (lo, hi) = (self.grid_lo, self.grid_hi);
        if let Some((id, x)) = positions
            .iter()
            .enumerate()
            .find(|(_, x)| (0..V::DIM).any(|a| x.get(a) < lo.get(a) || x.get(a) > hi.get(a)))
        {
            return Err(SetupError::InvalidState {
                quantity: "positions",
                message: format!(
                    "particle {id} at {:?} is outside the domain {:?} to {:?}",
                    &x.to_xyz()[..V::DIM],
                    &lo.to_xyz()[..V::DIM],
                    &hi.to_xyz()[..V::DIM]
                ),
            });
        }
        for (i, k) in self.fluid.slots_by_id().into_iter().enumerate() {
            self.fluid.position[k] = positions[i];
        }
        self.reference = None;
        Ok(())
    }

    /// Sets the fluid's velocities, given in id order; each must be finite.
    pub fn set_velocities_by_id(&mut self, velocities: &[V]) -> Result<(), SetupError> {
        self.check_by_id("velocities", velocities)?;
        for (i, k) in self.fluid.slots_by_id().into_iter().enumerate() {
            self.fluid.velocity[k] = velocities[i];
        }
        Ok(())
    }

    /// One value per particle, every one finite.
    fn check_by_id(&self, quantity: &'static str, values: &[V]) -> Result<(), SetupError> {
        let n = self.fluid.len();
        if values.len() != n {
            return Err(SetupError::InvalidState {
                quantity,
                message: format!("{} given for {n} particles: one per particle, in id order", values.len()),
            });
        }
        if let Some(id) = values.iter().position(|x| !x.is_finite()) {
            return Err(SetupError::InvalidState {
                quantity,
                message: format!("particle {id} has a non-finite value: every value must be finite"),
            });
        }
        Ok(())
    }
}
