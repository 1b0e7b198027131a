//! Solvers. Each one cites its paper and writes its formulas next to the code.

pub mod dfsph;
pub mod muller2003;
pub mod surface_tension;

pub use dfsph::{Dfsph, DfsphOptions, SolverReport};
pub use muller2003::{EquationOfState, Muller2003, Muller2003Options, PressureForce, ViscosityModel};
pub use surface_tension::{SurfaceTension, SurfaceTensionModel, SurfaceTensionOptions};

/// How the time step is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TimeStep {
    /// A fixed step (s) (the seed's scheme).
    Fixed(f32),
    /// dt = min(λ·h/(c + |v|max), 0.25·√(h/|a|max), 0.125·h̃²/ν) ([`StepLimits`]), clamped to `max`; the run
    /// stops when it would fall below `min`.
    Adaptive {
        /// The CFL number λ (relative to the support radius h).
        cfl: f32,
        /// Smallest allowed step (s).
        min: f32,
        /// Largest allowed step (s).
        max: f32,
    },
}

/// The stability limits of an explicit step (s): the CFL condition λ·h/(c + |v|), the force
/// condition 0.25·√(h/|a|) and the viscous one 0.125·h̃²/ν with the smoothing length h̃ = h/2
/// (Morris et al. 1997). A limit that does not apply (|a| = 0, ν = 0) is infinite.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepLimits {
    /// λ·h/(c + |v|).
    pub cfl: f32,
    /// 0.25·√(h/|a|).
    pub force: f32,
    /// 0.125·(h/2)²/ν.
    pub viscous: f32,
}

impl StepLimits {
    /// The limits for CFL number `cfl`, support radius `h`, speed of sound `c`, largest speed
    /// `speed` and acceleration `acceleration`, kinematic viscosity `nu`.
    pub fn new(cfl: f32, h: f32, c: f32, speed: f32, acceleration: f32, nu: f32) -> Self {
        Self {
            cfl: cfl * h / (c + speed),
            force: if acceleration > 0.0 { 0.25 * (h / acceleration).sqrt() } else { f32::INFINITY },
            viscous: if nu > 0.0 { 0.125 * 0.25 * h * h / nu } else { f32::INFINITY },
        }
    }

    /// The smallest of the three.
    pub fn min(&self) -> f32 {
        self.cfl.min(self.force).min(self.viscous)
    }
}
