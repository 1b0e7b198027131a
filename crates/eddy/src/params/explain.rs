//! Every derived parameter with the rule it came from ([`Parameters::explain`], printed by
//! `eddy params`).

use std::fmt;

use super::{
    EquationOfState, Parameters, PressureForce, Solver, SoundSpeed, SurfaceTensionModel, TimeStep, ViscosityModel,
    DFSPH_BUSY_ITERATIONS, DFSPH_IDLE_ITERATIONS, DFSPH_MAX_STEP,
};

/// A parameter's value.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// A number in the row's unit.
    Number(f64),
    /// A count.
    Count(u64),
    /// A switch.
    Flag(bool),
    /// A choice, by name.
    Name(String),
}

/// One derived parameter, its value and the rule it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct Derivation {
    /// Name of the parameter (indented names belong to the row above).
    pub name: &'static str,
    /// Its value.
    pub value: Value,
    /// Unit of a number ("" for none).
    pub unit: &'static str,
    /// The rule and why.
    pub rule: String,
}

impl Derivation {
    fn number(name: &'static str, value: f64, unit: &'static str, rule: impl Into<String>) -> Self {
        Self { name, value: Value::Number(value), unit, rule: rule.into() }
    }

    fn flag(name: &'static str, value: bool, rule: impl Into<String>) -> Self {
        Self { name, value: Value::Flag(value), unit: "", rule: rule.into() }
    }

    fn name(name: &'static str, value: impl Into<String>, rule: impl Into<String>) -> Self {
        Self { name, value: Value::Name(value.into()), unit: "", rule: rule.into() }
    }
}

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Number(x) if *x == 0.0 => write!(f, "0"),
            Self::Number(x) if (1e-3..1e4).contains(&x.abs()) => write!(f, "{}", round_to(*x, 5)),
            Self::Number(x) => write!(f, "{x:.4e}"),
            Self::Count(n) => write!(f, "{n}"),
            Self::Flag(b) => write!(f, "{b}"),
            Self::Name(s) => write!(f, "{s}"),
        }
    }
}

impl fmt::Display for Derivation {
    /// The value with its unit.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.unit.is_empty() {
            write!(f, "{}", self.value)
        } else {
            write!(f, "{} {}", self.value, self.unit)
        }
    }
}

/// `x` with `digits` significant digits.
fn round_to(x: f64, digits: i32) -> f64 {
    let scale = 10f64.powi(digits - 1 - x.abs().log10().floor() as i32);
    (x * scale).round() / scale
}

impl Parameters {
    /// Every derived parameter with the rule behind it, in the order `eddy params` prints them.
    pub fn explain(&self) -> Vec<Derivation> {
        let mut rows = self.explain_particles();
        match self.solver {
            Solver::Wcsph(_) => rows.extend(self.explain_wcsph()),
            Solver::Dfsph(_) => rows.extend(self.explain_dfsph()),
        }
        rows.extend(self.explain_forces());
        rows.extend(self.explain_time_step());
        rows
    }

    fn explain_particles(&self) -> Vec<Derivation> {
        let d = self.dimension as i32;
        vec![
            Derivation::number("rest_density", self.rest_density as f64, "kg/m³", "ρ0"),
            Derivation::number("gravity", self.inputs.gravity as f64, "m/s²", "|g|"),
            Derivation::number(
                "fluid_height",
                self.inputs.fluid_height as f64,
                "m",
                if self.inputs.inflow_speed > 0.0 && self.reference_speed == self.inputs.inflow_speed {
                    format!("H; the emitters' inflow, {:.4} m/s, is the fastest speed here", self.reference_speed)
                } else if self.inputs.gravity > 0.0 {
                    format!("H, which sets the fastest free-fall speed √(2gH) = {:.4} m/s", self.reference_speed)
                } else {
                    "H (without gravity the reference speed is 1 m/s)".to_string()
                },
            ),
            Derivation::number(
                "support_radius",
                self.support_radius as f64,
                "m",
                format!(
                    "h = {:.2}·dx; a particle of the initial lattice has {} neighbours (self included)",
                    self.support_radius / self.spacing,
                    self.lattice_neighbors
                ),
            ),
            Derivation::name("kernel", format!("{:?}", self.kernel), "density kernel and pressure gradient"),
            Derivation::number(
                "mass",
                self.mass as f64,
                "kg",
                format!(
                    "m = ρ0 / Σ_j W(x_i − x_j) over the full lattice, so the initial fluid sits at ρ0 \
                     (ρ0·dx^{d} would start it at {:+.2} % and jolt it)",
                    (self.naive_mass_density_ratio - 1.0) * 100.0
                ),
            ),
        ]
    }

    fn explain_wcsph(&self) -> Vec<Derivation> {
        let Solver::Wcsph(options) = self.solver else { return Vec::new() };
        let c = self.sound_speed;
        let mach = self.reference_speed / c;
        let sound = match self.inputs.sound_speed {
            SoundSpeed::Factor(factor)
                if self.inputs.inflow_speed > 0.0 && self.reference_speed == self.inputs.inflow_speed =>
            {
                format!(
                    "c0 = {factor}·|u| of the fastest emitter: the Mach number stays below {mach:.2} and the density \
                     varies by about {:.2} %",
                    100.0 * mach * mach
                )
            }
            SoundSpeed::Factor(factor) => format!(
                "c0 = {factor}·√(2gH): the Mach number stays below {mach:.2} and the density varies by about {:.2} %",
                100.0 * mach * mach
            ),
            SoundSpeed::Speed(_) => format!("given; the Mach number of √(2gH) is {mach:.2}"),
            SoundSpeed::Stiffness(_) => "√(dp/dρ) at ρ0 of the given stiffness".to_string(),
        };
        let (eos, stiffness) = match self.equation_of_state {
            EquationOfState::Linear { stiffness } => {
                ("linear", format!("Müller's p = k(ρ − ρ0), k = c0² = {stiffness:.6e} m²/s²"))
            }
            EquationOfState::Tait { stiffness, gamma } => {
                ("tait", format!("Tait's p = B((ρ/ρ0)^{gamma} − 1), B = ρ0·c0²/{gamma} = {stiffness:.6e} Pa"))
            }
        };
        let artificial = self.artificial_kinematic_viscosity().unwrap_or(0.0);
        vec![
            Derivation::name(
                "method",
                "muller2003",
                "weakly compressible SPH (Müller et al. 2003): the pressure from an equation of state",
            ),
            Derivation::number("sound_speed", c as f64, "m/s", sound),
            Derivation::name("equation_of_state", eos, stiffness),
            Derivation::name(
                "pressure_force",
                match options.pressure_force {
                    PressureForce::Symmetric => "symmetric",
                    PressureForce::Muller2003 => "muller2003",
                },
                match options.pressure_force {
                    PressureForce::Symmetric => "−m Σ_j (p_i/ρ_i² + p_j/ρ_j²) ∇W (Monaghan 1992): consistent",
                    PressureForce::Muller2003 => {
                        "−Σ_j m (p_i + p_j)/(2ρ_j) ∇W (the paper's): half the pressure gradient"
                    }
                },
            ),
            Derivation::flag(
                "clamp_negative_pressure",
                options.clamp_negative_pressure,
                "negative pressures set to zero at the free surface",
            ),
            Derivation::number(
                "artificial_viscosity",
                options.artificial_viscosity as f64,
                "",
                format!("Monaghan α; acts like ν ≈ α·c0·(h/2)/(2(D + 2)) = {artificial:.3e} m²/s"),
            ),
            Derivation::flag(
                "wall_artificial_viscosity",
                options.wall_artificial_viscosity,
                "the artificial viscosity acts on the fluid–wall pairs too, against the wall's velocity",
            ),
            Derivation::flag(
                "wall_hydrostatic",
                options.wall_hydrostatic,
                "the walls' pressure is the particle's plus the hydrostatic difference, p_b = p_i + ρ0 g·(x_b − x_i): \
                 the walls carry their share of a resting column",
            ),
        ]
    }

    fn explain_dfsph(&self) -> Vec<Derivation> {
        let Solver::Dfsph(o) = self.solver else { return Vec::new() };
        let percent = |x: f32| x as f64 * 100.0;
        vec![
            Derivation::name(
                "method",
                "dfsph",
                "divergence-free SPH (Bender & Koschier 2015/2017): pressure from two Jacobi solvers, no equation of \
                 state (sound_speed, stiffness, equation_of_state, pressure_force, clamp and artificial_viscosity do \
                 not apply)",
            ),
            Derivation::number(
                "max_density_error",
                percent(o.max_density_error),
                "%",
                "the density solver stops when the mean compression max(ρ* − ρ0, 0)/ρ0 is below this…",
            ),
            Derivation::number(
                "max_peak_density_error",
                percent(o.max_peak_density_error),
                "%",
                "…and no particle's is above this (the mean alone lets a deep column fall freely at the start)",
            ),
            Derivation::number(
                "max_divergence_error",
                percent(o.max_divergence_error),
                "%",
                "the divergence solver stops when the mean Δt·max(Dρ/Dt, 0)/ρ0 is below this",
            ),
            Derivation {
                name: "max_iterations",
                value: Value::Count(o.max_iterations as u64),
                unit: "",
                rule: "per solver and step; a step that reaches it is reported as unconverged".into(),
            },
            Derivation::flag(
                "divergence_solver",
                o.divergence_solver,
                "make the velocities divergence-free at the start of each step",
            ),
            Derivation::flag(
                "warm_start",
                o.warm_start,
                "start each solve from half the last step's pressure where the fluid is compressed",
            ),
            Derivation::flag(
                "negative_pressure",
                o.negative_pressure,
                "let the pressure pull as well as push, toward the mean density: for closed (periodic) domains \
                 without a free surface, where a one-sided solver cannot hold a vortex's low-pressure core",
            ),
            Derivation::number(
                "relaxation",
                o.relaxation as f64,
                "",
                "the Jacobi weight ω: lower it (0.25) where the solve diverges, as with wide kernels (4 spacings in 2D)",
            ),
            Derivation::flag(
                "continuity_density",
                o.continuity_density,
                "carry ρ by the continuity equation from ρ0 instead of the kernel sum: surface rows then resist \
                 compression (a droplet under surface tension keeps its area)",
            ),
            Derivation::flag(
                "wall_hydrostatic",
                o.wall_hydrostatic,
                "the walls' pressure is the particle's plus the hydrostatic difference, p_b = p_i + ρ0 g·(x_b − x_i): \
                 the walls carry their share of a resting column",
            ),
        ]
    }

    fn explain_forces(&self) -> Vec<Derivation> {
        let f = self.forces;
        let nu = f.viscosity / self.rest_density;
        let reynolds = self.reference_speed.max(1e-6) * self.spacing / nu.max(1e-30);
        let mut rows = vec![
            Derivation::number(
                "viscosity",
                f.viscosity as f64,
                "Pa·s",
                format!(
                    "dynamic μ of {}; kinematic ν = μ/ρ0 = {nu:.3e} m²/s. It shapes the flow where the cell Reynolds \
                     number U·dx/ν ≲ 10; here U·dx/ν = {reynolds:.1e} (U = √(2gH)), so {}",
                    match f.viscosity_model {
                        ViscosityModel::Morris1997 => "Morris's Laplacian (no-slip walls)",
                        ViscosityModel::Muller2003 => "Müller's Laplacian",
                    },
                    if reynolds > 10.0 {
                        "the numerical smoothing (XSPH, the kernel) dominates and the run is effectively inviscid"
                    } else {
                        "the physical viscosity is resolved"
                    }
                ),
            ),
            Derivation::number(
                "xsph",
                f.xsph as f64,
                "",
                match self.solver {
                    Solver::Dfsph(_) => "XSPH velocity smoothing ε, applied to the velocity before the density solve (so the move stays divergence-free)",
                    Solver::Wcsph(_) => "XSPH velocity smoothing ε: particles move with v + ε Σ_j V_j (v_j − v_i) W_ij",
                },
            ),
            Derivation::number(
                "particle_shifting",
                f.particle_shifting as f64,
                "",
                if f.particle_shifting > 0.0 {
                    format!(
                        "shift per step −A·(h/2)·|v|max·Δt·Σ V_j (1 + 0.2 (W/W(dx))⁴) ∇W, at most {:.3e} m (dx/10); not near a free surface",
                        0.1 * self.spacing
                    )
                } else {
                    "off (A = 2 keeps vortices' particles evenly spread)".to_string()
                },
            ),
        ];
        if let Some(tension) = f.surface_tension {
            if tension.sigma > 0.0 {
                let rule = match tension.model {
                    SurfaceTensionModel::Csf => format!(
                        "CSF: a = λ·σ·κ·n/ρ0 on the surface particles (n the colour gradient, κ its curvature at the \
                         outline, λ from a flat lattice), physical σ: a drop of radius R holds σ/R more pressure \
                         (R = 1 cm: {:.3} Pa). Needs support_ratio ≥ 2.5",
                        tension.sigma / 0.01
                    ),
                    SurfaceTensionModel::Akinci2013 => "Akinci 2013: pair cohesion C(r) + curvature, γ set so that a \
                        flat lattice interface carries σ; its bulk stress locks the particle lattice at physical σ: a \
                        graphics model, use csf where σ matters"
                        .to_string(),
                };
                rows.push(Derivation::number("surface_tension", tension.sigma as f64, "N/m", rule));
                rows.push(Derivation::number(
                    "  capillary limit",
                    self.capillary_step() as f64,
                    "s",
                    "0.25·√(ρ0·(h/2)³/(2πσ)): the explicit force's step limit (Brackbill et al. 1992), part of the time-step rule",
                ));
            }
            if tension.adhesion > 0.0 {
                rows.push(Derivation::number(
                    "adhesion",
                    tension.adhesion as f64,
                    "",
                    "Akinci 2013 β: pulls the fluid towards walls and obstacles within h/2 < r < h",
                ));
            }
        }
        rows.push(Derivation::number(
            "neighbor_skin",
            self.neighbor_skin as f64,
            "",
            "Verlet skin of the neighbour lists, a fraction of h: they hold the pairs within h·(1 + skin) and are \
             rebuilt when a particle has moved half of it (default 0.1; 0 under DFSPH, which then takes its pairs \
             straight from the grid every step)",
        ));
        rows
    }

    fn explain_time_step(&self) -> Vec<Derivation> {
        let capillary = self.capillary_step();
        match self.time_step {
            TimeStep::Adaptive { cfl, min, max } => {
                let rest = self.step_limits(cfl, 0.0, self.inputs.gravity);
                let rule = match self.solver {
                    Solver::Dfsph(_) => format!(
                        "dt = min(CFL·h/|v|max, 0.25·√(h/|a|max), 0.125·(h/2)²/ν, the iteration-steered cap), CFL = \
                         {cfl}, within [{min:.2e}, {max:.2e}] s; the cap starts at {} ms, grows 10 % a step while the \
                         solvers need fewer than {DFSPH_IDLE_ITERATIONS} iterations, shrinks 10 % above \
                         {DFSPH_BUSY_ITERATIONS}, halves when one fails",
                        DFSPH_MAX_STEP * 1e3
                    ),
                    Solver::Wcsph(_) => format!(
                        "dt = min(CFL·h/(c0 + |v|max), 0.25·√(h/|a|max), 0.125·(h/2)²/ν), CFL = {cfl}, within \
                         [{min:.2e}, {max:.2e}] s"
                    ),
                };
                vec![
                    Derivation::name("time_step", "adaptive", rule),
                    Derivation::number(
                        "  at rest",
                        self.step_at_rest() as f64,
                        "s",
                        format!(
                            "CFL {:.3e} s, gravity {:.3e} s, viscous {:.3e} s{}",
                            rest.cfl,
                            rest.force,
                            rest.viscous,
                            if capillary.is_finite() {
                                format!(", capillary {capillary:.3e} s")
                            } else {
                                String::new()
                            }
                        ),
                    ),
                ]
            }
            TimeStep::Fixed(dt) => {
                let limits = self.step_limits(0.4, 0.0, self.inputs.gravity);
                let verdict = |limit: f32| if dt <= limit { "respected" } else { "VIOLATED" };
                vec![
                    Derivation::number("time_step", dt as f64, "s", "fixed"),
                    Derivation::number(
                        "  CFL limit",
                        limits.cfl as f64,
                        "s",
                        format!("0.4·h/c0: {} (the sound crosses 0.4 h per step at most)", verdict(limits.cfl)),
                    ),
                    Derivation::number(
                        "  gravity limit",
                        limits.force as f64,
                        "s",
                        format!("0.25·√(h/g): {}", verdict(limits.force)),
                    ),
                    Derivation::number(
                        "  viscous limit",
                        limits.viscous as f64,
                        "s",
                        format!("0.125·(h/2)²/ν: {}", verdict(limits.viscous)),
                    ),
                ]
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::{DfsphOptions, ParameterInputs};
    use super::*;

    #[test]
    fn every_solver_explains_its_rules() {
        let mut inputs = ParameterInputs::new(2, 0.01, 1000.0, 9.81, 0.5);
        let wcsph = Parameters::derive(&inputs).unwrap().explain();
        let names: Vec<_> = wcsph.iter().map(|d| d.name).collect();
        for name in ["support_radius", "mass", "sound_speed", "equation_of_state", "viscosity", "time_step"] {
            assert!(names.contains(&name), "{name} missing from {names:?}");
        }
        inputs.solver = Solver::Dfsph(DfsphOptions::default());
        let dfsph = Parameters::derive(&inputs).unwrap().explain();
        let rule = &dfsph.iter().find(|d| d.name == "time_step").unwrap().rule;
        assert!(rule.contains(&format!("{DFSPH_BUSY_ITERATIONS}")) && rule.contains("5 ms"), "{rule}");
        assert!(dfsph.iter().all(|d| d.name != "sound_speed"));
        let row = dfsph.iter().find(|d| d.name == "max_density_error").unwrap();
        assert_eq!(row.to_string(), "0.05 %");
        let shifting = dfsph.iter().find(|d| d.name == "particle_shifting").unwrap();
        assert_eq!(shifting.to_string(), "0");
        assert_eq!(Value::Number(1.5e-7).to_string(), "1.5000e-7");
    }
}
