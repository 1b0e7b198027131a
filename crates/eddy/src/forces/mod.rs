//! The non-pressure forces, which every pressure solver applies from here: viscosity and XSPH
//! ([`viscosity`]: the per-pair terms, which each solver's pair pass evaluates), surface tension
//! and adhesion ([`surface_tension`]) and particle shifting ([`shifting`]), which run as passes
//! of their own after the solver's pair pass.

pub mod shifting;
pub mod surface_tension;
pub mod viscosity;

pub use crate::params::ForceOptions;
pub use surface_tension::SurfaceTension;

use crate::context::StepContext;
use crate::fluid::Fluid;
use crate::params::Parameters;
use crate::vector::Vector;
use shifting::Shift;
use viscosity::ViscousTerms;

/// The non-pressure forces of a world and their per-particle results.
#[derive(Debug, Clone)]
pub struct Forces<V: Vector> {
    /// The particle-shifting coefficient A (0 = off).
    particle_shifting: f32,
    /// The viscous terms' constants.
    pub(crate) viscous: ViscousTerms,
    /// Surface tension and adhesion, when the scene has them.
    pub surface_tension: Option<SurfaceTension<V>>,
    /// XSPH's velocity correction Σ_j V_j (v_j − v_i) W_ij per particle, from the solver's pair
    /// pass (ε not applied).
    pub(crate) xsph: Vec<V>,
    /// The shifting gradient per particle (kept only while shifting is on).
    pub(crate) shift: Vec<V>,
}

impl<V: Vector> Forces<V> {
    /// The forces of `params`.
    pub fn new(params: &Parameters) -> Self {
        let options = params.forces;
        Self {
            particle_shifting: options.particle_shifting,
            viscous: ViscousTerms::new(params),
            surface_tension: options.surface_tension.map(|o| SurfaceTension::new(o, params)),
            xsph: Vec::new(),
            shift: Vec::new(),
        }
    }

    /// Whether a pass needs each particle's fluid neighbour lists (otherwise DFSPH takes its
    /// pairs straight from the grid and builds none).
    pub(crate) fn need_fluid_lists(&self) -> bool {
        self.surface_tension.is_some() || self.particle_shifting > 0.0
    }

    /// The passes after the solver's pair pass: surface tension and adhesion added to the
    /// accelerations, then the shifting gradient for the move.
    pub(crate) fn add(&mut self, ctx: &StepContext<'_, V>, fluid: &mut Fluid<V>) {
        if let Some(tension) = &mut self.surface_tension {
            tension.add(ctx, fluid);
        }
        if self.particle_shifting > 0.0 {
            shifting::gradient(ctx, fluid, &mut self.shift);
        }
    }

    /// The shift of this step for largest speed `max_speed` and step `dt` (`None` while
    /// shifting is off or before its first gradient).
    pub(crate) fn shift(&self, params: &Parameters, max_speed: f32, dt: f32, n: usize) -> Option<Shift> {
        let a = self.particle_shifting;
        (a > 0.0 && self.shift.len() == n).then(|| Shift::new(a, params.support_radius, max_speed, dt, params.spacing))
    }

    /// The shifting gradients of the last step (empty while shifting is off).
    pub fn shifting_gradient(&self) -> &[V] {
        &self.shift
    }

    /// XSPH's velocity corrections of the last step (ε not applied).
    pub fn xsph(&self) -> &[V] {
        &self.xsph
    }
}
