//! `eddy params`: every derived parameter of a scene, the rule it came from, and the stability
//! limits of the time step.

use anyhow::Context;
use eddy::glam::{Vec2, Vec3A};
use eddy::solver::{EquationOfState, StepLimits, TimeStep};
use eddy::{Scene, SolverChoice, Vector};

use crate::LoadedScene;

/// One row: name, value, unit, where it came from.
struct Row {
    name: String,
    value: String,
    rule: String,
}

fn row(name: &str, value: String, rule: impl Into<String>) -> Row {
    Row { name: name.to_string(), value, rule: rule.into() }
}

/// Prints the parameters of `scene`.
pub fn print(scene: &LoadedScene) -> anyhow::Result<()> {
    let rows = match scene.file.dimension {
        2 => rows::<Vec2>(scene)?,
        _ => rows::<Vec3A>(scene)?,
    };
    println!("{}: {}", scene.label, scene.file.description);
    let width = rows.iter().map(|r| r.name.chars().count()).max().unwrap_or(0);
    let value_width = rows.iter().map(|r| r.value.chars().count()).max().unwrap_or(0);
    for r in rows {
        println!("  {:width$}  {:value_width$}  {}", r.name, r.value, r.rule);
    }
    Ok(())
}

fn rows<V: Vector>(loaded: &LoadedScene) -> anyhow::Result<Vec<Row>> {
    let file = &loaded.file;
    let scene: Scene<V> = file.scene().map_err(|e| eddy::scene::file::locate_field(&loaded.label, &loaded.text, e))?;
    let world = scene
        .build()
        .map_err(|e| eddy::scene::file::locate_field(&loaded.label, &loaded.text, eddy::scene::file::setup_field(e)))
        .context("building the scene")?;
    let params = world.params;
    let solver = &world.solver;
    let h = params.support_radius;
    let mut rows = vec![
        row("dimension", format!("{}", V::DIM), ""),
        row("duration", format!("{} s", file.duration), "simulated time"),
        row(
            "particles",
            format!("{} fluid", world.fluid.len()),
            format!("{} boundary particles; sampled on the lattice domain.min + (i + ½)·dx", world.boundary.len()),
        ),
        row(
            "spacing",
            format!("{:.5} m", params.spacing),
            if file.particles.spacing.is_some() {
                "given in the scene".to_string()
            } else {
                format!(
                    "dx = (fluid volume / count)^(1/{}) for the target count of {}",
                    V::DIM,
                    file.particles.count.unwrap_or(0)
                )
            },
        ),
        row(
            "rest_density",
            format!("{} kg/m³", params.rest_density),
            if file.physics.rest_density.is_some() { "given in the scene" } else { "default: water" },
        ),
        row(
            "gravity",
            format!("{:.3} m/s²", scene.gravity.length()),
            if scene.gravity_ramp > 0.0 {
                format!("ramped up smoothly over {} s", scene.gravity_ramp)
            } else {
                "full from the start".to_string()
            },
        ),
        row(
            "fluid_height",
            format!("{:.4} m", file.physics.fluid_height.unwrap_or(scene.fluid_height().max(params.spacing))),
            if file.physics.fluid_height.is_some() {
                "given in the scene"
            } else {
                "H: the highest fluid region's top above the floor"
            },
        ),
    ];
    for d in params.explain() {
        if d.name == "linear_stiffness" || d.name == "tait_stiffness" || d.name == "sound_speed" {
            continue;
        }
        rows.push(row(d.name, format!("{:.6e} {}", d.value, d.unit), d.rule));
    }
    let c = solver.sound_speed();
    let options = match scene.solver {
        SolverChoice::Custom(o) => o,
        _ => solver.options,
    };
    if let Some(dfsph) = world.dfsph.as_ref().map(|d| d.options) {
        rows.push(row(
            "method",
            "dfsph".to_string(),
            "divergence-free SPH (Bender & Koschier 2015/2017): pressure from two Jacobi solvers, no equation of state \
             (sound_speed, stiffness, equation_of_state, pressure_force, clamp and artificial_viscosity do not apply)",
        ));
        rows.push(row(
            "max_density_error",
            format!("{} %", dfsph.max_density_error * 100.0),
            "the density solver stops when the mean compression max(ρ* − ρ0, 0)/ρ0 is below this…",
        ));
        rows.push(row(
            "max_peak_density_error",
            format!("{} %", dfsph.max_peak_density_error * 100.0),
            "…and no particle's is above this (the mean alone lets a deep column fall freely at the start)",
        ));
        rows.push(row(
            "max_divergence_error",
            format!("{} %", dfsph.max_divergence_error * 100.0),
            "the divergence solver stops when the mean Δt·max(Dρ/Dt, 0)/ρ0 is below this",
        ));
        rows.push(row(
            "max_iterations",
            format!("{}", dfsph.max_iterations),
            "per solver and step; a step that reaches it is reported as unconverged (summary: unconverged steps)",
        ));
        rows.push(row(
            "divergence_solver",
            format!("{}", dfsph.divergence_solver),
            "make the velocities divergence-free at the start of each step",
        ));
        rows.push(row(
            "warm_start",
            format!("{}", dfsph.warm_start),
            "start each solve from half the last step's pressure where the fluid is compressed",
        ));
        rows.push(row(
            "negative_pressure",
            format!("{}", dfsph.negative_pressure),
            "let the pressure pull as well as push, toward the mean density: for closed (periodic) domains without a \
             free surface, where a one-sided solver cannot hold a vortex's low-pressure core",
        ));
        rows.push(row(
            "relaxation",
            format!("{}", dfsph.relaxation),
            "the Jacobi weight ω: lower it (0.25) where the solve diverges, as with wide kernels (4 spacings in 2D)",
        ));
        rows.push(row(
            "continuity_density",
            format!("{}", dfsph.continuity_density),
            "carry ρ by the continuity equation from ρ0 instead of the kernel sum: surface rows then resist \
             compression (a droplet under surface tension keeps its area; the kernel sum let it shrink 1.7 %)",
        ));
        rows.push(row(
            "wall_hydrostatic",
            format!("{}", dfsph.wall_hydrostatic),
            "the walls' pressure is the particle's plus the hydrostatic difference, p_b = p_i + ρ0 g·(x_b − x_i): the \
             walls carry their share of a resting column (without it a 3D tank's pressure read 4 % high)",
        ));
    } else {
        let reference = (2.0 * scene.gravity.length() * scene.fluid_height().max(params.spacing)).sqrt();
        let c_rule = if file.solver.stiffness.is_some() {
            "from the given stiffness".to_string()
        } else if file.solver.sound_speed.is_some() {
            "given in the scene".to_string()
        } else {
            format!(
                "c0 = {}·√(2gH): the fastest free-fall speed is {:.3} m/s, so the Mach number stays below {:.2} and the density varies by about {:.2} %",
                scene.sound_speed_factor,
                reference,
                reference / c,
                100.0 * (reference / c).powi(2)
            )
        };
        rows.push(row("sound_speed", format!("{c:.4} m/s"), c_rule));
        let (eos, stiffness) = match options.equation_of_state {
            EquationOfState::Linear { stiffness } => ("linear, p = k(ρ − ρ0)", format!("k = {stiffness:.6e} m²/s²")),
            EquationOfState::Tait { stiffness, gamma } => {
                ("Tait", format!("B = {stiffness:.6e} Pa (γ = {gamma}, B = ρ0·c0²/γ)"))
            }
        };
        rows.push(row("equation_of_state", eos.to_string(), stiffness));
    }
    rows.push(row("kernel", format!("{:?}", params.kernel), "density kernel and pressure gradient"));
    if world.dfsph.is_none() {
        rows.push(row("pressure_force", format!("{:?}", options.pressure_force), ""));
        rows.push(row(
            "clamp_negative_pressure",
            format!("{}", options.clamp_negative_pressure),
            "negative pressures set to zero at the free surface",
        ));
    }
    let nu = solver.kinematic_viscosity(V::DIM);
    rows.push(row("viscosity", format!("{:.3e} Pa·s", options.viscosity), {
        let nu = options.viscosity / params.rest_density;
        let speed = (2.0 * scene.gravity.length() * scene.fluid_height().max(params.spacing)).sqrt().max(1e-6);
        format!(
            "dynamic μ of {}; kinematic ν = μ/ρ0 = {nu:.3e} m²/s. It shapes the flow where the cell Reynolds number \
                 U·dx/ν ≲ 10; here U·dx/ν = {:.1e} (U = √(2gH)), so {}",
            if matches!(options.viscosity_model, eddy::solver::ViscosityModel::Morris1997) {
                "Morris's Laplacian (no-slip walls)"
            } else {
                "Müller's Laplacian"
            },
            speed * params.spacing / nu.max(1e-30),
            if speed * params.spacing / nu.max(1e-30) > 10.0 {
                "the numerical smoothing (XSPH, the kernel) dominates and the run is effectively inviscid"
            } else {
                "the physical viscosity is resolved"
            }
        )
    }));
    if world.dfsph.is_none() {
        rows.push(row(
            "artificial_viscosity",
            format!("{}", options.artificial_viscosity),
            format!(
                "Monaghan α; acts like ν ≈ α·c0·(h/2)/(2(D + 2)) = {:.3e} m²/s",
                options.artificial_viscosity * c * 0.5 * h / (2.0 * (V::DIM as f32 + 2.0))
            ),
        ));
    }
    rows.push(row(
        "xsph",
        format!("{}", options.xsph),
        if world.dfsph.is_some() {
            "XSPH velocity smoothing ε, applied to the velocity before the density solve (so the move stays divergence-free)"
        } else {
            "XSPH velocity smoothing ε"
        },
    ));
    rows.push(row(
        "particle_shifting",
        format!("{}", options.particle_shifting),
        if options.particle_shifting > 0.0 {
            format!(
                "shift per step −A·(h/2)·|v|max·Δt·Σ V_j (1 + 0.2 (W/W(dx))⁴) ∇W, at most {:.3e} m (dx/10); not near a free surface",
                0.1 * params.spacing
            )
        } else {
            "off (A = 2 keeps vortices' particles evenly spread)".to_string()
        },
    ));
    let capillary = world.surface_tension.as_ref().map_or(f32::INFINITY, |t| t.step_limit(h, params.rest_density));
    if let Some(tension) = &world.surface_tension {
        let o = tension.options;
        let sigma = o.sigma;
        let (name, rule) = match o.model {
            eddy::solver::SurfaceTensionModel::Csf => (
                "CSF",
                format!(
                    "continuum surface force: a = λ·σ·κ·n/ρ0 on the surface particles (n the colour gradient, κ its curvature at the outline, λ = {:.3} from a flat lattice), physical σ: a drop of radius R holds σ/R more pressure (R = 1 cm: {:.3} Pa). Needs support_ratio ≥ 2.5 (3 used in validation)",
                    tension.lambda,
                    sigma / 0.01
                ),
            ),
            eddy::solver::SurfaceTensionModel::Akinci2013 => (
                "Akinci 2013",
                format!(
                    "pair cohesion C(r) + curvature, γ = {:.4e} so a flat lattice interface carries σ; its bulk stress locks the particle lattice at physical σ (a square droplet stays square): a graphics model, use csf where σ matters",
                    tension.gamma
                ),
            ),
        };
        if sigma > 0.0 {
            rows.push(row("surface_tension", format!("{sigma} N/m ({name})"), rule));
            rows.push(row(
                "  capillary limit",
                format!("{capillary:.3e} s"),
                "0.25·√(ρ0·(h/2)³/(2πσ)): the explicit force's step limit (Brackbill et al. 1992), part of the time-step rule",
            ));
        }
        if o.adhesion > 0.0 {
            rows.push(row(
                "adhesion",
                format!("{}", o.adhesion),
                "Akinci 2013 β: pulls the fluid towards walls and obstacles within h/2 < r < h",
            ));
        }
    }
    rows.push(row("neighbor_skin", format!("{}", world.skin()), "Verlet skin of the neighbour lists, fraction of h (default 0.1; 0 under DFSPH, which then takes its pairs straight from the grid every step)"));
    // Stability limits.
    let cfl_number = match world.time_step {
        TimeStep::Adaptive { cfl, .. } => cfl,
        TimeStep::Fixed(_) => 0.4,
    };
    // At rest, gravity the only acceleration.
    let limits = StepLimits::new(cfl_number, h, c, 0.0, scene.gravity.length(), nu);
    let (cfl_limit, force_limit, viscous_limit) = (limits.cfl, limits.force, limits.viscous);
    match world.time_step {
        TimeStep::Adaptive { cfl, min, max } => {
            rows.push(row(
                "time_step",
                "adaptive".to_string(),
                if world.dfsph.is_some() {
                    format!("dt = min(CFL·h/|v|max, 0.25·√(h/|a|max), 0.125·(h/2)²/ν, the iteration-steered cap), CFL = {cfl}, within [{min:.2e}, {max:.2e}] s; the cap starts at 5 ms, grows 10 % a step while the solvers need < 30 iterations, shrinks above 60, halves when one fails")
                } else {
                    format!("dt = min(CFL·h/(c0 + |v|max), 0.25·√(h/|a|max), 0.125·(h/2)²/ν), CFL = {cfl}, within [{min:.2e}, {max:.2e}] s")
                },
            ));
            rows.push(row(
                "  at rest",
                format!("{:.3e} s", limits.min().min(capillary)),
                format!("CFL {cfl_limit:.3e} s, gravity {force_limit:.3e} s, viscous {viscous_limit:.3e} s"),
            ));
            let steps = file.duration / limits.min().min(capillary) as f64;
            rows.push(row(
                "  steps",
                format!("≈ {steps:.0}"),
                format!("{:.2e} particle-steps over the duration (at rest)", steps * world.fluid.len() as f64),
            ));
        }
        TimeStep::Fixed(dt) => {
            let verdict = |limit: f32| if dt <= limit { "respected" } else { "VIOLATED" };
            rows.push(row("time_step", format!("{dt:.3e} s"), "fixed, given in the scene"));
            rows.push(row(
                "  CFL limit",
                format!("{cfl_limit:.3e} s"),
                format!("0.4·h/c0: {} (the sound crosses 0.4 h per step at most)", verdict(cfl_limit)),
            ));
            rows.push(row(
                "  gravity limit",
                format!("{force_limit:.3e} s"),
                format!("0.25·√(h/g): {}", verdict(force_limit)),
            ));
            rows.push(row(
                "  viscous limit",
                format!("{viscous_limit:.3e} s"),
                format!("0.125·(h/2)²/ν: {}", verdict(viscous_limit)),
            ));
        }
    }
    let interval = file.frame_interval();
    rows.push(row(
        "output",
        format!("every {interval} s"),
        format!(
            "{:.0} frames as {:?}{}",
            (file.duration / interval).floor() + 1.0,
            file.output.formats,
            file.output.checkpoint_every.map(|c| format!(", a checkpoint every {c} s")).unwrap_or_default()
        ),
    ));
    Ok(rows)
}
