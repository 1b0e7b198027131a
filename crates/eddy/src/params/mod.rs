//! Parameters nobody should have to guess ("just gotta grokk it", says the talk): derived from
//! what a user knows — particle spacing, rest density, gravity, fluid height — by rules taken
//! from the SPH literature and public codes (see `wcsph_parameters_from_sources.csv` in the
//! validation data), each with the reason it holds.
//!
//! This module is the one place where a run's parameters are derived and range-checked:
//! [`Parameters::derive`] turns [`ParameterInputs`] (what the scene says, defaults left open)
//! into [`Parameters`] (every value resolved: the support radius, the particle mass, the speed
//! of sound and the equation of state, the time-step rule and its limits, DFSPH's step cap,
//! the neighbour-list skin). Scene files only convert types and locate fields; solvers, the
//! world and `eddy params` ([`Parameters::explain`]) read the results from here.

mod explain;
mod options;

pub use explain::{Derivation, Value};
pub use options::{
    DfsphOptions, EosKind, ForceOptions, PressureForce, Solver, SoundSpeed, StepLimits, SurfaceTensionModel,
    SurfaceTensionOptions, TimeStep, ViscosityModel, WcsphOptions,
};

use crate::error::SetupError;
use crate::kernel::{with_kernel_pair, KernelChoice, KernelPair};

/// The most particles a scene may have (a DFSPH pair record keeps the neighbour's index below
/// 2³⁰).
pub const MAX_PARTICLES: u64 = 500_000_000;

/// The support ratios h/dx allowed.
pub const SUPPORT_RATIOS: std::ops::RangeInclusive<f32> = 1.5..=5.0;

/// The smallest support ratio CSF surface tension accepts: with fewer spacings a surface
/// particle has too few neighbours along the surface and its curvature is too noisy to be
/// stable (VALIDATION.md, square droplet).
pub const CSF_MIN_SUPPORT_RATIO: f32 = 2.5;

/// The default CFL number λ of the weakly compressible solver, dt ≤ λ·h/(c0 + |v|).
pub const WCSPH_CFL: f32 = 0.2;

/// The default CFL number of DFSPH, dt ≤ λ·h/|v| (relative to the support radius, 2 spacings:
/// half a particle spacing per step at the fastest particle, as SPlisHSPlasH's CFL factor 0.5
/// of the particle diameter).
pub const DFSPH_CFL: f32 = 0.25;

/// The longest adaptive step of the weakly compressible solver (s).
pub const WCSPH_MAX_STEP: f32 = 0.01;

/// The longest DFSPH step (s) when the step is adaptive (Bender & Koschier's 5 ms); also the
/// step cap of the first step.
pub const DFSPH_MAX_STEP: f32 = 0.005;

/// More DFSPH iterations than this in a step shrink the step cap by 10 %.
pub const DFSPH_BUSY_ITERATIONS: u32 = 60;

/// Fewer than this grow it by 10 %, up to the longest step.
pub const DFSPH_IDLE_ITERATIONS: u32 = 30;

/// The default Verlet skin of the weakly compressible solver's neighbour lists (fraction of the
/// support radius; BENCHMARKS.md). DFSPH's is 0: its long steps outrun any skin, and without
/// one it takes its pairs straight from the grid.
pub const DEFAULT_SKIN: f32 = 0.1;

/// The equation of state p(ρ).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EquationOfState {
    /// Müller 2003: p = k(ρ − ρ0); k = c0² makes c0 the speed of sound.
    Linear {
        /// Gas stiffness k (m²/s²).
        stiffness: f32,
    },
    /// Tait / Cole (Monaghan 1994): p = B((ρ/ρ0)^γ − 1), B = ρ0 c0²/γ.
    Tait {
        /// Pressure constant B (Pa).
        stiffness: f32,
        /// Exponent γ (7 for water).
        gamma: i32,
    },
}

impl EquationOfState {
    /// The linear law with speed of sound `c0`.
    pub fn linear(sound_speed: f32) -> Self {
        Self::Linear { stiffness: sound_speed * sound_speed }
    }

    /// The Tait law (γ = 7) with speed of sound `c0` at rest density `rho0`.
    pub fn tait(sound_speed: f32, rest_density: f32) -> Self {
        Self::Tait { stiffness: rest_density * sound_speed * sound_speed / 7.0, gamma: 7 }
    }

    /// The law of form `kind` for speed of sound `c0`.
    pub fn of_kind(kind: EosKind, sound_speed: f32, rest_density: f32) -> Self {
        match kind {
            EosKind::Tait => Self::tait(sound_speed, rest_density),
            EosKind::Linear => Self::linear(sound_speed),
        }
    }

    /// p(ρ).
    #[inline(always)]
    pub fn pressure(&self, density: f32, rest_density: f32) -> f32 {
        match *self {
            Self::Linear { stiffness } => stiffness * (density - rest_density),
            Self::Tait { stiffness, gamma } => {
                let ratio = density / rest_density;
                // γ = 7 by multiplication (powi calls a library routine).
                let power = if gamma == 7 {
                    let r2 = ratio * ratio;
                    r2 * r2 * r2 * ratio
                } else {
                    ratio.powi(gamma)
                };
                stiffness * (power - 1.0)
            }
        }
    }

    /// The speed of sound at rest density, √(dp/dρ).
    pub fn sound_speed(&self, rest_density: f32) -> f32 {
        match *self {
            Self::Linear { stiffness } => stiffness.sqrt(),
            Self::Tait { stiffness, gamma } => (stiffness * gamma as f32 / rest_density).sqrt(),
        }
    }
}

/// What the user knows about the fluid, and the choices of the scene; `None` leaves a value to
/// be derived.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParameterInputs {
    /// Dimension, 2 or 3.
    pub dimension: usize,
    /// Initial particle spacing dx (m).
    pub spacing: f32,
    /// Rest density ρ0 (kg/m³).
    pub rest_density: f32,
    /// Magnitude of gravity |g| (m/s²).
    pub gravity: f32,
    /// Height H of the fluid column (m) (sets the speed of sound).
    pub fluid_height: f32,
    /// Support radius in spacings, h/dx.
    pub support_ratio: f32,
    /// The speed of sound c0: a multiple of √(2gH), a speed, or the stiffness.
    pub sound_speed: SoundSpeed,
    /// The kernels (the mass is calibrated with the density kernel).
    pub kernel: KernelChoice,
    /// The pressure solver and its options.
    pub solver: Solver,
    /// The non-pressure forces.
    pub forces: ForceOptions,
    /// An explicit time-step rule (`None`: adaptive, derived).
    pub time_step: Option<TimeStep>,
    /// The CFL number of the derived adaptive rule (`None`: the solver's default).
    pub cfl: Option<f32>,
    /// The Verlet skin of the neighbour lists, a fraction of h (`None`: the solver's default).
    pub neighbor_skin: Option<f32>,
    /// The fastest prescribed inflow (m/s): the emitters' speeds ([`crate::emitters`]), 0 if none.
    /// The reference speed of the speed of sound is at least this.
    pub inflow_speed: f32,
}

impl ParameterInputs {
    /// Defaults: support radius 2·dx, speed of sound 10·√(2gH) (PySPH's dam breaks), so that
    /// density varies about 1 % (Mach 0.1, δρ/ρ ≈ M²), Müller's kernels, the weakly compressible
    /// solver with its defaults, water's viscosity, an adaptive step.
    pub fn new(dimension: usize, spacing: f32, rest_density: f32, gravity: f32, fluid_height: f32) -> Self {
        Self {
            dimension,
            spacing,
            rest_density,
            gravity,
            fluid_height,
            support_ratio: 2.0,
            sound_speed: SoundSpeed::default(),
            kernel: KernelChoice::Muller2003,
            solver: Solver::default(),
            forces: ForceOptions::default(),
            time_step: None,
            inflow_speed: 0.0,
            cfl: None,
            neighbor_skin: None,
        }
    }
}

/// Parameters derived from [`ParameterInputs`]: every value a run uses, resolved and checked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Parameters {
    /// The inputs they were derived from.
    pub inputs: ParameterInputs,
    /// Dimension, 2 or 3.
    pub dimension: usize,
    /// Initial particle spacing dx (m).
    pub spacing: f32,
    /// Support radius h (m).
    pub support_radius: f32,
    /// The kernels.
    pub kernel: KernelChoice,
    /// Rest density ρ0 (kg/m³).
    pub rest_density: f32,
    /// Particle mass m (kg): the initial lattice sits exactly at ρ0.
    pub mass: f32,
    /// The fastest free-fall speed √(2gH) (m/s; 1 m/s without gravity), or the fastest inflow
    /// when that is faster: the reference of the speed of sound.
    pub reference_speed: f32,
    /// Numerical speed of sound c0 (m/s).
    pub sound_speed: f32,
    /// The weakly compressible solver's equation of state (unused by DFSPH, which has none).
    pub equation_of_state: EquationOfState,
    /// The pressure solver and its options.
    pub solver: Solver,
    /// The non-pressure forces.
    pub forces: ForceOptions,
    /// The time-step rule.
    pub time_step: TimeStep,
    /// Verlet skin of the neighbour lists, as a fraction of the support radius.
    pub neighbor_skin: f32,
    /// Neighbours (self included) of a particle in the full initial lattice.
    pub lattice_neighbors: usize,
    /// The density the naive mass ρ0·dx^D would give on the lattice, as a fraction of ρ0.
    pub naive_mass_density_ratio: f32,
}

/// Σ_j W(x_i − x_j) of the density kernel of `kernel` over a full lattice of spacing `dx`
/// (self included) and the number of lattice points inside the support.
pub fn lattice_kernel_sum(kernel: KernelChoice, dimension: usize, dx: f32, support_radius: f32) -> (f64, usize) {
    with_kernel_pair!(kernel, support_radius, dimension, |k| lattice_sum_with(&k, dimension, dx, support_radius))
}

fn lattice_sum_with(kernel: &impl KernelPair, dimension: usize, dx: f32, support_radius: f32) -> (f64, usize) {
    let reach = (support_radius / dx).ceil() as i64 + 1;
    let zs = if dimension == 3 { -reach..=reach } else { 0..=0 };
    let mut sum = 0.0f64;
    let mut count = 0;
    for k in zs {
        for j in -reach..=reach {
            for i in -reach..=reach {
                let r2 = ((i * i + j * j + k * k) as f64 * (dx as f64).powi(2)) as f32;
                if r2 < support_radius * support_radius {
                    count += 1;
                    sum += kernel.density(r2) as f64;
                }
            }
        }
    }
    (sum, count)
}

/// `Ok` when `ok` holds and `value` is finite, else the parameter's error.
fn check(field: &'static str, value: f32, allowed: &'static str, ok: bool) -> Result<(), SetupError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(SetupError::InvalidParameter { field, value, allowed })
    }
}

/// Checks the estimated number of fluid particles against [`MAX_PARTICLES`].
pub fn check_particle_count(estimate: f64) -> Result<(), SetupError> {
    if estimate > MAX_PARTICLES as f64 {
        return Err(SetupError::TooManyParticles { count: estimate as u64, limit: MAX_PARTICLES });
    }
    Ok(())
}

impl Parameters {
    /// Derives every parameter, or says which input is out of range.
    pub fn derive(inputs: &ParameterInputs) -> Result<Self, SetupError> {
        check_physics(inputs)?;
        check_forces(inputs)?;
        check_solver(&inputs.solver)?;
        let ParameterInputs { dimension, spacing, rest_density, gravity, fluid_height, support_ratio, kernel, .. } =
            *inputs;
        let support_radius = support_ratio * spacing;
        let (sum, lattice_neighbors) = lattice_kernel_sum(kernel, dimension, spacing, support_radius);
        let mass = (rest_density as f64 / sum) as f32;
        let naive = rest_density as f64 * (spacing as f64).powi(dimension as i32);
        // With no gravity, a reference speed of 1 m/s; at least the fastest inflow.
        let reference_speed =
            (2.0 * gravity * fluid_height).sqrt().max(if gravity > 0.0 { 0.0 } else { 1.0 }).max(inputs.inflow_speed);
        let kind = inputs.solver.wcsph().map_or(EosKind::Tait, |o| o.equation_of_state);
        let (sound_speed, equation_of_state) = match inputs.sound_speed {
            SoundSpeed::Factor(factor) => {
                let c = factor * reference_speed;
                (c, EquationOfState::of_kind(kind, c, rest_density))
            }
            SoundSpeed::Speed(c) => (c, EquationOfState::of_kind(kind, c, rest_density)),
            SoundSpeed::Stiffness(stiffness) => {
                let eos = match kind {
                    EosKind::Tait => EquationOfState::Tait { stiffness, gamma: 7 },
                    EosKind::Linear => EquationOfState::Linear { stiffness },
                };
                (eos.sound_speed(rest_density), eos)
            }
        };
        let dfsph = inputs.solver.dfsph().is_some();
        let time_step = Self::time_step_rule(inputs, support_radius, equation_of_state.sound_speed(rest_density))?;
        let neighbor_skin = inputs.neighbor_skin.unwrap_or(if dfsph { 0.0 } else { DEFAULT_SKIN });
        check(
            "neighbor_skin",
            neighbor_skin,
            "a fraction of the support radius between 0 and 1",
            (0.0..=1.0).contains(&neighbor_skin),
        )?;
        let params = Self {
            inputs: *inputs,
            dimension,
            spacing,
            support_radius,
            kernel,
            rest_density,
            mass,
            reference_speed,
            sound_speed,
            equation_of_state,
            solver: inputs.solver,
            forces: inputs.forces,
            time_step,
            neighbor_skin,
            lattice_neighbors,
            naive_mass_density_ratio: (naive * sum / rest_density as f64) as f32,
        };
        if let TimeStep::Fixed(dt) = time_step {
            // The adaptive rule holds the step below the capillary limit; a fixed one must be.
            if dt > params.capillary_step() {
                return Err(SetupError::InvalidParameter {
                    field: "time_step",
                    value: dt,
                    allowed: "with surface tension at most the capillary limit 0.25·√(ρ0·(h/2)³/(2πσ)) s (`eddy params` prints it), or an adaptive step",
                });
            }
        }
        Ok(params)
    }

    /// The time-step rule: the explicit one, or adaptive with the CFL number given or the
    /// solver's default, down to 10⁻⁴ of the weakly compressible step at rest (0.2·h/c0), up to
    /// [`WCSPH_MAX_STEP`]; under DFSPH at most [`DFSPH_MAX_STEP`]. `eos_speed` is the equation
    /// of state's √(dp/dρ) at ρ0.
    fn time_step_rule(inputs: &ParameterInputs, h: f32, eos_speed: f32) -> Result<TimeStep, SetupError> {
        let dfsph = inputs.solver.dfsph().is_some();
        let mut rule = match (inputs.time_step, inputs.cfl) {
            (Some(_), Some(cfl)) => {
                return Err(SetupError::InvalidParameter {
                    field: "cfl",
                    value: cfl,
                    allowed: "a CFL number for an adaptive step, not with a time-step rule given too",
                })
            }
            (Some(rule), None) => rule,
            (None, cfl) => {
                let typical = WCSPH_CFL * h / eos_speed.max(1e-6);
                let cfl = cfl.unwrap_or(if dfsph { DFSPH_CFL } else { WCSPH_CFL });
                TimeStep::Adaptive { cfl, min: 1e-4 * typical, max: WCSPH_MAX_STEP }
            }
        };
        match &mut rule {
            TimeStep::Fixed(dt) => check("time_step", *dt, "a positive time step in s", *dt > 0.0)?,
            TimeStep::Adaptive { cfl, min, max } => {
                check("cfl", *cfl, "between 0 and 1 (0.2 default, 0.25 under DFSPH)", *cfl > 0.0 && *cfl <= 1.0)?;
                check("time_step", *min, "an adaptive rule with 0 ≤ min ≤ max", *min >= 0.0 && *min <= *max)?;
                if dfsph {
                    *max = max.min(DFSPH_MAX_STEP);
                }
            }
        }
        Ok(rule)
    }

    /// The speed of sound in the CFL condition: the equation of state's √(dp/dρ) at ρ0 for the
    /// weakly compressible solver, 0 for DFSPH (its condition is λ·h/|v|).
    pub fn cfl_sound_speed(&self) -> f32 {
        match self.solver {
            Solver::Wcsph(_) => self.equation_of_state.sound_speed(self.rest_density),
            Solver::Dfsph(_) => 0.0,
        }
    }

    /// The kinematic viscosity of the viscous step limit: ν = μ/ρ0, plus under the weakly
    /// compressible solver the artificial viscosity's α·c0·h̃/(2(D+2)) (h̃ = h/2).
    pub fn kinematic_viscosity(&self) -> f32 {
        let physical = self.forces.viscosity / self.rest_density;
        match self.artificial_kinematic_viscosity() {
            Some(artificial) => physical + artificial,
            None => physical,
        }
    }

    /// The kinematic viscosity Monaghan's artificial viscosity acts like, α·c0·h̃/(2(D+2))
    /// (h̃ = h/2); `None` under DFSPH, which has none.
    pub fn artificial_kinematic_viscosity(&self) -> Option<f32> {
        let Solver::Wcsph(options) = self.solver else { return None };
        Some(
            options.artificial_viscosity * self.cfl_sound_speed() * 0.5 * self.support_radius
                / (2.0 * (self.dimension as f32 + 2.0)),
        )
    }

    /// The capillary-wave step limit 0.25·√(ρ0 h̃³/(2πσ)) with h̃ = h/2 (Brackbill et al. 1992;
    /// Morris 2000); infinite without surface tension.
    pub fn capillary_step(&self) -> f32 {
        match self.forces.surface_tension {
            Some(tension) if tension.sigma > 0.0 => {
                let h = self.support_radius;
                0.25 * (self.rest_density * (0.5 * h).powi(3) / (std::f32::consts::TAU * tension.sigma)).sqrt()
            }
            _ => f32::INFINITY,
        }
    }

    /// The stability limits of a step at largest speed `speed` and acceleration
    /// `acceleration` with CFL number `cfl`.
    pub fn step_limits(&self, cfl: f32, speed: f32, acceleration: f32) -> StepLimits {
        StepLimits::new(
            cfl,
            self.support_radius,
            self.cfl_sound_speed(),
            speed,
            acceleration,
            self.kinematic_viscosity(),
        )
    }

    /// The stable step of the fluid at rest (gravity the only acceleration), the capillary
    /// limit included (s).
    pub fn step_at_rest(&self) -> f32 {
        let cfl = match self.time_step {
            TimeStep::Adaptive { cfl, .. } => cfl,
            TimeStep::Fixed(_) => 0.4,
        };
        self.step_limits(cfl, 0.0, self.inputs.gravity).min().min(self.capillary_step())
    }
}

/// The ranges of the physical inputs.
fn check_physics(inputs: &ParameterInputs) -> Result<(), SetupError> {
    let i = inputs;
    check("dimension", i.dimension as f32, "2 or 3", i.dimension == 2 || i.dimension == 3)?;
    check("spacing", i.spacing, "a positive length in metres", i.spacing > 0.0)?;
    check("rest_density", i.rest_density, "a positive density in kg/m³", i.rest_density > 0.0)?;
    check("gravity", i.gravity, "a magnitude ≥ 0 in m/s²", i.gravity >= 0.0)?;
    check("fluid_height", i.fluid_height, "a positive height in metres", i.fluid_height > 0.0)?;
    check(
        "support_ratio",
        i.support_ratio,
        "between 1.5 and 5 spacings (2 is the default)",
        SUPPORT_RATIOS.contains(&i.support_ratio),
    )?;
    match i.sound_speed {
        SoundSpeed::Factor(f) => {
            check("sound_speed_factor", f, "at least 1 (10 keeps the density within about 1 %)", f >= 1.0)
        }
        SoundSpeed::Speed(c) => check("sound_speed", c, "a positive speed in m/s", c > 0.0),
        SoundSpeed::Stiffness(s) => {
            check("stiffness", s, "a positive stiffness: k in m²/s² (linear) or B in Pa (Tait)", s > 0.0)
        }
    }
}

/// The ranges of the non-pressure forces.
fn check_forces(inputs: &ParameterInputs) -> Result<(), SetupError> {
    let f = &inputs.forces;
    check("viscosity", f.viscosity, "a dynamic viscosity ≥ 0 in Pa·s", f.viscosity >= 0.0)?;
    check("xsph", f.xsph, "between 0 and 1", (0.0..=1.0).contains(&f.xsph))?;
    check(
        "particle_shifting",
        f.particle_shifting,
        "between 0 (off) and 10 (2 is the literature's value)",
        (0.0..=10.0).contains(&f.particle_shifting),
    )?;
    if let Some(tension) = f.surface_tension {
        check("surface_tension", tension.sigma, "a surface tension ≥ 0 in N/m (water: 0.0728)", tension.sigma >= 0.0)?;
        check("adhesion", tension.adhesion, "Akinci's adhesion coefficient β ≥ 0 (0 = none)", tension.adhesion >= 0.0)?;
        if tension.sigma > 0.0 && tension.model == SurfaceTensionModel::Csf {
            check(
                "support_ratio",
                inputs.support_ratio,
                "at least 2.5 spacings (3 recommended) with CSF surface tension: with fewer a surface particle has too few neighbours along the surface and its curvature is too noisy to be stable",
                inputs.support_ratio >= CSF_MIN_SUPPORT_RATIO,
            )?;
        }
    }
    Ok(())
}

/// The ranges of the solver's options.
fn check_solver(solver: &Solver) -> Result<(), SetupError> {
    match solver {
        Solver::Wcsph(o) => check(
            "artificial_viscosity",
            o.artificial_viscosity,
            "α ≥ 0 (0.01–0.1 is usual)",
            o.artificial_viscosity >= 0.0,
        ),
        Solver::Dfsph(o) => {
            let fraction = |v: f32| v > 0.0 && v < 0.1;
            check(
                "max_density_error",
                o.max_density_error,
                "a fraction between 0 and 0.1 (default 0.0005, i.e. 0.05 %)",
                fraction(o.max_density_error),
            )?;
            check(
                "max_peak_density_error",
                o.max_peak_density_error,
                "a fraction between 0 and 0.1 (default 0.01, i.e. 1 %)",
                fraction(o.max_peak_density_error),
            )?;
            check(
                "max_divergence_error",
                o.max_divergence_error,
                "a fraction between 0 and 0.1 (default 0.001, i.e. 0.1 %)",
                fraction(o.max_divergence_error),
            )?;
            check(
                "relaxation",
                o.relaxation,
                "a weight above 0 and at most 1 (default 1; 0.25 where the solve diverges)",
                o.relaxation > 0.0 && o.relaxation <= 1.0,
            )?;
            check(
                "max_peak_density_error",
                o.max_peak_density_error,
                "at least `max_density_error`: the largest error is not below the mean (it is below it now)",
                o.max_peak_density_error >= o.max_density_error,
            )?;
            check(
                "max_iterations",
                o.max_iterations as f32,
                "1 to 10000 (default 300)",
                (1..=10_000).contains(&o.max_iterations),
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mass_puts_the_lattice_at_rest_density() {
        for dim in [2, 3] {
            let p = Parameters::derive(&ParameterInputs::new(dim, 0.01, 1000.0, 9.81, 1.0)).unwrap();
            let (sum, _) = lattice_kernel_sum(p.kernel, dim, 0.01, p.support_radius);
            assert!((p.mass as f64 * sum / 1000.0 - 1.0).abs() < 1e-5);
            // The naive mass is off by a percent or more: the reason for calibrating.
            assert!((p.naive_mass_density_ratio - 1.0).abs() > 0.005, "{}", p.naive_mass_density_ratio);
            assert!((p.sound_speed - 10.0 * (2.0f32 * 9.81).sqrt()).abs() < 1e-3);
        }
        let p2 = Parameters::derive(&ParameterInputs::new(2, 0.1, 1000.0, 9.81, 1.0)).unwrap();
        assert_eq!(p2.lattice_neighbors, 9);
        let p3 = Parameters::derive(&ParameterInputs::new(3, 0.1, 1000.0, 9.81, 1.0)).unwrap();
        assert_eq!(p3.lattice_neighbors, 27);
    }

    #[test]
    fn bad_inputs_are_named() {
        let mut inputs = ParameterInputs::new(2, -0.1, 1000.0, 9.81, 1.0);
        let err = Parameters::derive(&inputs).unwrap_err();
        assert!(err.to_string().contains("spacing = -0.1"), "{err}");
        inputs.spacing = 0.1;
        inputs.rest_density = f32::NAN;
        assert!(Parameters::derive(&inputs).unwrap_err().to_string().contains("rest_density"));
        inputs.rest_density = 1000.0;
        inputs.support_ratio = 6.0;
        assert!(Parameters::derive(&inputs).unwrap_err().to_string().contains("between 1.5 and 5"));
        inputs.support_ratio = 2.0;
        inputs.solver = Solver::Dfsph(DfsphOptions { max_iterations: 0, ..Default::default() });
        assert!(Parameters::derive(&inputs).unwrap_err().to_string().contains("1 to 10000"));
        inputs.solver = Solver::default();
        inputs.cfl = Some(1.5);
        assert!(Parameters::derive(&inputs).unwrap_err().to_string().contains("cfl = 1.5"));
    }

    #[test]
    fn the_speed_of_sound_sets_the_equation_of_state_and_the_steps() {
        let mut inputs = ParameterInputs::new(2, 0.01, 1000.0, 9.81, 0.5);
        let p = Parameters::derive(&inputs).unwrap();
        let c0 = 10.0 * (2.0f32 * 9.81 * 0.5).sqrt();
        assert_eq!(p.sound_speed, c0);
        assert_eq!(p.equation_of_state, EquationOfState::tait(c0, 1000.0));
        assert!(
            matches!(p.time_step, TimeStep::Adaptive { cfl, max, .. } if cfl == WCSPH_CFL && max == WCSPH_MAX_STEP)
        );
        assert_eq!(p.neighbor_skin, DEFAULT_SKIN);
        inputs.solver = Solver::Wcsph(WcsphOptions { equation_of_state: EosKind::Linear, ..Default::default() });
        inputs.sound_speed = SoundSpeed::Stiffness(400.0);
        let p = Parameters::derive(&inputs).unwrap();
        assert_eq!((p.sound_speed, p.equation_of_state), (20.0, EquationOfState::Linear { stiffness: 400.0 }));
        inputs.solver = Solver::Dfsph(DfsphOptions::default());
        let p = Parameters::derive(&inputs).unwrap();
        assert!(
            matches!(p.time_step, TimeStep::Adaptive { cfl, max, .. } if cfl == DFSPH_CFL && max == DFSPH_MAX_STEP)
        );
        assert_eq!((p.neighbor_skin, p.cfl_sound_speed()), (0.0, 0.0));
        assert_eq!(p.kinematic_viscosity(), 1e-3 / 1000.0);
    }
}
