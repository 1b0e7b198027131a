//! The choices a scene makes — which pressure solver and with which options, the non-pressure
//! forces, the time-step rule, the speed of sound — as plain data. [`super::Parameters::derive`]
//! checks them and resolves every default; the solvers and force passes read them from there.

/// The pressure solver and its options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Solver {
    /// Weakly compressible SPH after Müller, Charypar & Gross 2003: the pressure from an
    /// equation of state of the density ([`crate::solver::wcsph`]).
    Wcsph(WcsphOptions),
    /// Divergence-free SPH (Bender & Koschier 2015/2017): the pressure from two iterative
    /// solvers, no equation of state ([`crate::solver::dfsph`]).
    Dfsph(DfsphOptions),
}

impl Default for Solver {
    fn default() -> Self {
        Self::Wcsph(WcsphOptions::default())
    }
}

impl Solver {
    /// The name scene files and reports use: `muller2003` or `dfsph`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Wcsph(_) => "muller2003",
            Self::Dfsph(_) => "dfsph",
        }
    }

    /// DFSPH's options, if this is DFSPH.
    pub fn dfsph(&self) -> Option<&DfsphOptions> {
        match self {
            Self::Dfsph(options) => Some(options),
            Self::Wcsph(_) => None,
        }
    }

    /// The weakly compressible solver's options, if this is it.
    pub fn wcsph(&self) -> Option<&WcsphOptions> {
        match self {
            Self::Wcsph(options) => Some(options),
            Self::Dfsph(_) => None,
        }
    }
}

/// The equation of state's form; its stiffness follows from the speed of sound
/// ([`SoundSpeed`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum EosKind {
    /// Tait / Cole (Monaghan 1994): p = B((ρ/ρ0)^7 − 1), B = ρ0 c0²/7.
    #[default]
    Tait,
    /// Müller 2003: p = k(ρ − ρ0), k = c0².
    Linear,
}

/// The discretisation of the pressure force (see [`crate::solver::wcsph`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PressureForce {
    /// Müller 2003: −Σ_j m (p_i + p_j)/(2ρ_j) ∇W, half the pressure gradient.
    Muller2003,
    /// Monaghan 1992: −ρ_i Σ_j m (p_i/ρ_i² + p_j/ρ_j²) ∇W, consistent.
    #[default]
    Symmetric,
}

/// The choices of the weakly compressible (Müller 2003) solver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WcsphOptions {
    /// The equation of state's form.
    pub equation_of_state: EosKind,
    /// Discretisation of the pressure force.
    pub pressure_force: PressureForce,
    /// Set negative pressures to zero (stops the tensile instability at the free surface).
    pub clamp_negative_pressure: bool,
    /// Monaghan's artificial viscosity α (0 = off).
    pub artificial_viscosity: f32,
    /// Apply the artificial viscosity to the fluid–wall pairs too (default true), against the
    /// wall's velocity. Monaghan's term acts only on approaching pairs, so a particle sliding
    /// along a wall meets it from the wall particles ahead of it and not from those behind:
    /// a drag along the wall on top of the physical viscosity's no-slip friction. False
    /// applies it to fluid–fluid pairs only (rigid bodies' particles keep it).
    pub wall_artificial_viscosity: bool,
    /// The walls' pressure with its hydrostatic part (default false): a wall particle b next to fluid particle i has
    /// p_b = p_i + ρ0 g·(x_b − x_i) (Adami, Hu & Adams 2012, eq. 27, for a wall at rest; g along
    /// the axes that are not periodic) instead of the mirrored p_i (Akinci et al. 2012).
    /// Without it a wall carries no share of the fluid's weight, and a resting tank's pressure
    /// reads high by the share of the strip next to the walls. Rigid bodies' particles always
    /// take the extrapolated pressure.
    pub wall_hydrostatic: bool,
}

impl Default for WcsphOptions {
    /// The robust default: Tait's equation of state, the consistent symmetric pressure force,
    /// negative pressures clamped and a small artificial viscosity (α = 0.05).
    fn default() -> Self {
        Self {
            equation_of_state: EosKind::Tait,
            pressure_force: PressureForce::Symmetric,
            clamp_negative_pressure: true,
            artificial_viscosity: 0.05,
            wall_artificial_viscosity: true,
            wall_hydrostatic: false,
        }
    }
}

impl WcsphOptions {
    /// The seed talk's scheme: p = k(ρ − ρ0) unclamped, the paper's pressure average, no
    /// artificial viscosity (with [`ForceOptions::seed_exact`] and Müller's kernels).
    pub fn seed_exact() -> Self {
        Self {
            equation_of_state: EosKind::Linear,
            pressure_force: PressureForce::Muller2003,
            clamp_negative_pressure: false,
            artificial_viscosity: 0.0,
            wall_artificial_viscosity: true,
            wall_hydrostatic: false,
        }
    }
}

/// The choices of DFSPH.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DfsphOptions {
    /// Stop the constant-density solver when the mean density error max(ρ* − ρ0, 0)/ρ0 is
    /// below this (Bender & Koschier: 0.01–0.1 %; default 0.05 %).
    pub max_density_error: f32,
    /// And only when no particle's error exceeds this (default 1 %): the mean over all
    /// particles hides a column in free fall, whose compression sits in its bottom rows.
    pub max_peak_density_error: f32,
    /// Stop the divergence-free solver when the mean Δt·max(Dρ/Dt, 0)/ρ0 is below this
    /// (default 0.1 %; for an under-dense particle the compression beyond what brings it
    /// to ρ0 within the step).
    pub max_divergence_error: f32,
    /// The most iterations of either solver per step (default 300); a step that reaches it is
    /// reported as not converged. A Jacobi sweep carries the pressure about one support
    /// radius, so a deep column at a long step needs many.
    pub max_iterations: u32,
    /// Run the divergence-free solver (default true).
    pub divergence_solver: bool,
    /// Start each solver from the last step's pressure (default true).
    pub warm_start: bool,
    /// Let the pressure go negative (default false): both solvers then drive the density
    /// error and the divergence to zero from either side, not only where the fluid is
    /// compressed. For closed domains without a free surface (a periodic box), where the
    /// flow's pressure falls below its mean (a vortex's core) and a one-sided solver cannot
    /// pull; at a free surface it would pull the surface particles together (their density
    /// sums are short of ρ0).
    pub negative_pressure: bool,
    /// The Jacobi relaxation weight ω of both solvers, in (0, 1] (default 1, Bender &
    /// Koschier's): each iteration moves π by ω α_i e_i. Wide kernels (four spacings in 2D)
    /// make the undamped iteration diverge; 0.25 converges there.
    pub relaxation: f32,
    /// Carry each particle's density by the continuity equation, ρ += Δt Σ_j (v_i − v_j)·g_ij
    /// (+ the walls' term), from ρ0 at the start, instead of the kernel sum (default false). A
    /// free-surface particle's kernel sum is short of ρ0, so the one-sided solver lets it
    /// compress until the sum reaches ρ0: under surface tension the outer rows of a droplet
    /// pack denser and its area shrinks. The continuity density starts at ρ0 everywhere and
    /// resists that compression like the interior's; it is not corrected back towards the
    /// kernel sum, so long runs can drift.
    pub continuity_density: bool,
    /// The walls' pressure with its hydrostatic part (default true): a boundary particle b
    /// next to fluid particle i has p_b = p_i + ρ0 g·(x_b − x_i) instead of the mirrored p_i
    /// (Akinci et al. 2012's mirroring with the hydrostatic term of Band et al. 2018's
    /// extrapolation). The extra term does not depend on the solvers' unknowns: it is the
    /// acceleration −(1/ρ0) Σ_b (g·(x_b − x_i)) g_ib (ρ_b = ρ0), added to gravity before the
    /// constant-density solve, along the axes that are not periodic, for particles that are
    /// not sparse. Without it a wall carries no share of the fluid's weight, and a resting
    /// tank's pressure next to a side wall reads high by the strip's share.
    pub wall_hydrostatic: bool,
}

impl Default for DfsphOptions {
    fn default() -> Self {
        Self {
            max_density_error: 5e-4,
            max_peak_density_error: 1e-2,
            max_divergence_error: 1e-3,
            max_iterations: 300,
            divergence_solver: true,
            warm_start: true,
            negative_pressure: false,
            relaxation: 1.0,
            continuity_density: false,
            wall_hydrostatic: true,
        }
    }
}

/// The discretisation of the physical viscosity (see [`crate::forces::viscosity`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ViscosityModel {
    /// Müller 2003's Laplacian of the viscosity kernel (fluid–fluid only: the walls slip).
    Muller2003,
    /// Morris, Fox & Zhu 1997 ("Modeling low Reynolds number incompressible flows using SPH",
    /// J. Comput. Phys. 136), with no-slip boundary particles: the default, since real walls
    /// do not let water slip.
    #[default]
    Morris1997,
}

/// The surface-tension model (see [`crate::forces::surface_tension`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SurfaceTensionModel {
    /// Continuum surface force with a physical σ (the default).
    #[default]
    Csf,
    /// Akinci et al. 2013 cohesion and curvature.
    Akinci2013,
}

/// Surface tension and adhesion of a scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceTensionOptions {
    /// σ (N/m); 0 = none (adhesion alone).
    pub sigma: f32,
    /// The model.
    pub model: SurfaceTensionModel,
    /// Akinci's adhesion β towards boundary particles; 0 = none.
    pub adhesion: f32,
}

/// The non-pressure forces every solver applies ([`crate::forces`]): viscosity, XSPH, particle
/// shifting, surface tension and adhesion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceOptions {
    /// Dynamic viscosity μ (Pa·s).
    pub viscosity: f32,
    /// How the viscosity is discretised.
    pub viscosity_model: ViscosityModel,
    /// XSPH coefficient ε (0 = off; Monaghan 1989): particles move with
    /// v_i + ε Σ_j (m/ρ_j)(v_j − v_i) W_ij.
    pub xsph: f32,
    /// Particle shifting coefficient A (0 = off): each step a particle moves by
    /// −A (h/2) |v|max Δt g (Skillen et al. 2013's diffusion coefficient, h the support radius),
    /// g the gradient of [`crate::forces::shifting`]; 2 is the literature's value. It keeps the
    /// particles evenly spread in flows that tear the lattice apart (vortices, stagnation
    /// points), where the tensile instability would otherwise clump them. Particles near a free
    /// surface (density below 0.95 ρ0) are not shifted, but those just below them are: meant
    /// for confined flows. The advected quantities are not corrected for the shift.
    pub particle_shifting: f32,
    /// Surface tension and adhesion; `None` = none.
    pub surface_tension: Option<SurfaceTensionOptions>,
}

impl Default for ForceOptions {
    /// Water's viscosity (10⁻³ Pa·s) with Müller's Laplacian and XSPH with ε = 0.5.
    fn default() -> Self {
        Self {
            viscosity: 1e-3,
            viscosity_model: ViscosityModel::Morris1997,
            xsph: 0.5,
            particle_shifting: 0.0,
            surface_tension: None,
        }
    }
}

impl ForceOptions {
    /// The seed talk's forces: Müller's viscosity with dynamic viscosity `viscosity`, nothing
    /// else. Fragile: it needs μ ≈ 50–100 to survive a dam break.
    pub fn seed_exact(viscosity: f32) -> Self {
        Self { viscosity, viscosity_model: ViscosityModel::Muller2003, xsph: 0.0, ..Self::default() }
    }
}

/// How the speed of sound c0 (and with it the equation of state's stiffness) is set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SoundSpeed {
    /// c0 = factor·√(2gH), H the fluid height (default 10: PySPH's dam breaks; the Mach
    /// number stays below 0.1, so the density varies by about 1 %).
    Factor(f32),
    /// c0 given (m/s).
    Speed(f32),
    /// The equation of state's stiffness given: k (m²/s²) of the linear law or B (Pa) of
    /// Tait's; c0 = √(dp/dρ) at ρ0.
    Stiffness(f32),
}

impl Default for SoundSpeed {
    fn default() -> Self {
        Self::Factor(10.0)
    }
}

/// How the time step is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TimeStep {
    /// A fixed step (s) (the seed's scheme).
    Fixed(f32),
    /// dt = min(λ·h/(c + |v|max), 0.25·√(h/|a|max), 0.125·h̃²/ν) ([`StepLimits`]), clamped to
    /// `max`; the run stops when it would fall below `min`.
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
