//! Typed errors of the library: bad set-ups and simulations that fail.

use crate::neighbors::GridError;

/// A scene that cannot be turned into a simulation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SetupError {
    /// A parameter outside its allowed range.
    #[error("{field} = {value} is not allowed: {allowed}")]
    InvalidParameter {
        /// The parameter's name.
        field: &'static str,
        /// The value given.
        value: f32,
        /// What is allowed.
        allowed: &'static str,
    },
    /// No fluid particle could be placed.
    #[error("the scene has no fluid particles: every fluid block is empty, outside the domain or inside an obstacle (spacing {spacing})")]
    NoFluid {
        /// Particle spacing.
        spacing: f32,
    },
    /// A fluid block reaches outside the domain.
    #[error("fluid block {index} ({lo:?} to {hi:?}) reaches outside the domain ({domain_lo:?} to {domain_hi:?})")]
    FluidOutsideDomain {
        /// Index of the block.
        index: usize,
        /// Lower corner of the block.
        lo: [f32; 3],
        /// Upper corner of the block.
        hi: [f32; 3],
        /// Lower corner of the domain.
        domain_lo: [f32; 3],
        /// Upper corner of the domain.
        domain_hi: [f32; 3],
    },
    /// Two fluid regions share particles.
    #[error("fluid regions {first} and {second} overlap: regions may touch but not overlap")]
    OverlappingFluid {
        /// Index of the earlier region.
        first: usize,
        /// Index of the later region.
        second: usize,
    },
    /// A rigid body that starts inside something else.
    #[error("body {body} overlaps {other}: a body must start inside the domain, clear of the obstacles and the other bodies (the fluid is not sampled inside it)")]
    BodyOverlap {
        /// Index of the body.
        body: usize,
        /// What it overlaps ("the domain's walls", "obstacle 0", "body 2").
        other: String,
    },
    /// An emitter or a sink that cannot work as given.
    #[error("{what} {index}: {message}")]
    Opening {
        /// `"emitter"` or `"sink"`.
        what: &'static str,
        /// Its index.
        index: usize,
        /// The key at fault (`"velocity"`, `"width"`, `"center"`, …).
        key: &'static str,
        /// What is wrong and what is allowed.
        message: String,
    },
    /// More particles than the safety limit.
    #[error("the scene would have {count} particles, more than the limit of {limit}: use a larger spacing")]
    TooManyParticles {
        /// Requested particles.
        count: u64,
        /// The limit.
        limit: u64,
    },
    /// The neighbour grid cannot be built.
    #[error(transparent)]
    Grid(#[from] GridError),
    /// Per-particle values given from outside (positions, velocities) that do not fit the
    /// fluid: a wrong count, a non-finite value, a position outside the domain.
    #[error("{quantity}: {message}")]
    InvalidState {
        /// What was given ("positions", "velocities").
        quantity: &'static str,
        /// What is wrong and what is allowed.
        message: String,
    },
    /// A run that cannot be split between ranks (a domain-decomposed run).
    #[error("the run cannot be split between ranks: {message}")]
    Distribution {
        /// What stands in the way, and what to do.
        message: String,
    },
}

/// A simulation that stopped because its state became invalid. Each variant says what happened,
/// at which step and simulated time, and what to change.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// A position or velocity became NaN or infinite.
    #[error(
        "step {step} (t = {time:.6} s): particle {particle} has a non-finite {quantity}; the \
         simulation blew up. {hint}"
    )]
    NonFinite {
        /// Step number.
        step: u64,
        /// Simulated time (s).
        time: f64,
        /// Id of the first bad particle.
        particle: u32,
        /// "position" or "velocity".
        quantity: &'static str,
        /// What to change.
        hint: &'static str,
    },
    /// DFSPH's constant-density solve ended far from its tolerance: it diverged.
    #[error(
        "step {step} (t = {time:.6} s): the DFSPH density solve diverged: mean density error \
         {error:.3e} after {iterations} iterations (tolerance {tolerance:.1e}). {hint}"
    )]
    PressureSolveDiverged {
        /// Step number.
        step: u64,
        /// Simulated time (s).
        time: f64,
        /// The mean density error reached (a fraction of ρ0; may be NaN).
        error: f32,
        /// Iterations done.
        iterations: u32,
        /// The solver's tolerance.
        tolerance: f32,
        /// What to change.
        hint: &'static str,
    },
    /// Particles moved more than the allowed fraction of the support radius in one step.
    #[error(
        "step {step} (t = {time:.6} s): CFL condition violated, the fastest particle moves \
         {speed:.3} m/s × dt {dt:.3e} s = {fraction:.2} support radii per step (at most \
         {limit} allowed). {hint}"
    )]
    CflViolation {
        /// Step number.
        step: u64,
        /// Simulated time (s).
        time: f64,
        /// Time step (s).
        dt: f32,
        /// Largest speed (m/s).
        speed: f32,
        /// Displacement in support radii.
        fraction: f32,
        /// Allowed displacement.
        limit: f32,
        /// What to change.
        hint: &'static str,
    },
    /// The adaptive step fell below its lower limit.
    #[error(
        "step {step} (t = {time:.6} s): the stable time step {required:.3e} s fell below the \
         minimum of {minimum:.3e} s (max speed {speed:.3} m/s, max acceleration {acceleration:.3e} \
         m/s²); the fluid is blowing up. {hint}"
    )]
    TimeStepTooSmall {
        /// Step number.
        step: u64,
        /// Simulated time (s).
        time: f64,
        /// The stable step (s).
        required: f32,
        /// The allowed minimum (s).
        minimum: f32,
        /// Largest speed (m/s).
        speed: f32,
        /// Largest acceleration (m/s²).
        acceleration: f32,
        /// What to change.
        hint: &'static str,
    },
    /// Particles left the domain (only possible with open walls).
    #[error(
        "step {step} (t = {time:.6} s): {count} particle(s) left the domain, e.g. particle \
         {particle} at {position:?}. Close the domain's walls or enlarge it."
    )]
    Escaped {
        /// Step number.
        step: u64,
        /// Simulated time (s).
        time: f64,
        /// Number of particles outside.
        count: usize,
        /// Id of one of them.
        particle: u32,
        /// Its position.
        position: [f32; 3],
    },
    /// A domain-decomposed run lost a rank, or its ranks disagreed.
    #[error("step {step} (t = {time:.6} s): the ranks of the run could not exchange their particles: {what}")]
    Communication {
        /// Step number.
        step: u64,
        /// Simulated time (s).
        time: f64,
        /// What failed, and on which rank.
        what: String,
    },
}

/// The advice given when a weakly compressible run blows up.
pub(crate) const BLOW_UP_HINT: &str = "Lower the time step (or the CFL number), raise the viscosity, \
     clamp negative pressures, or use the Tait equation of state.";

/// The advice given when a DFSPH run blows up: its pressure is not an equation of state's, and
/// it blows up where its solves stop short of their tolerances (at the iteration limit).
pub(crate) const DFSPH_BLOW_UP_HINT: &str = "Lower the time step (solver.cfl or solver.time_step) or \
     raise solver.max_iterations, so that the density solve converges in every step (the progress \
     line and the summary count the steps that did not).";

/// The advice for a run of `solver` that blew up.
pub(crate) fn blow_up_hint(solver: &crate::params::Solver) -> &'static str {
    match solver {
        crate::params::Solver::Wcsph(_) => BLOW_UP_HINT,
        crate::params::Solver::Dfsph(_) => DFSPH_BLOW_UP_HINT,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Solver;

    /// A DFSPH run that blows up is told DFSPH's remedies, not an equation of state's.
    #[test]
    fn the_blow_up_advice_fits_the_solver() {
        assert!(blow_up_hint(&Solver::Wcsph(Default::default())).contains("Tait"));
        let dfsph = blow_up_hint(&Solver::Dfsph(Default::default()));
        assert!(dfsph.contains("solver.max_iterations") && !dfsph.contains("Tait"), "{dfsph}");
    }
}
