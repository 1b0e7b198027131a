//! Solvers. Each one cites its paper and writes its formulas next to the code.

pub mod muller2003;

pub use muller2003::{EquationOfState, Muller2003, Muller2003Options, PressureForce, ViscosityModel};

/// How the time step is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TimeStep {
    /// A fixed step (s) (the seed's scheme).
    Fixed(f32),
    /// dt = min(λ·h/(c + |v|max), 0.25·√(h/|a|max), 0.125·h²/ν), clamped to `max`; the run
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
