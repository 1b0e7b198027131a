//! Poiseuille flow started from rest (Morris, Fox & Zhu 1997, section 4.1): fluid between two
//! plates at y = 0 and y = L, periodic along x, driven by a body force F along x from t = 0.
//! The series solution (their eq. 21):
//!
//! u(y, t) = F/(2ν) y (L − y) − Σ_n 4FL²/(ν π³ (2n+1)³) sin((2n+1)πy/L) e^{−(2n+1)²π²νt/L²}
//!
//! with Morris's parameters: L = 1 mm, ν = 10⁻⁶ m²/s, ρ0 = 1000 kg/m³, F = 2·10⁻⁴ m/s², so the
//! steady peak is u0 = FL²/(8ν) = 2.5·10⁻⁵ m/s (Re = 0.0125). The Morris viscosity with no-slip
//! boundary particles; no artificial viscosity, no XSPH. The error is the RMS over layers of one
//! spacing of (mean simulated u − exact u), over u0, at several times.

use eddy::glam::Vec2;
use eddy::params::{EosKind, ForceOptions, PressureForce, Solver, SoundSpeed, TimeStep, ViscosityModel, WcsphOptions};
use eddy::Scene;

use crate::plot::{Plot, Series, Style};
use crate::{output, Figure, Outcome, Settings, ValidateError};

pub(crate) const L: f64 = 1e-3;
pub(crate) const NU: f64 = 1e-6;
const F: f64 = 2e-4;
const RHO: f64 = 1000.0;

/// The series solution u(y, t) (100 terms).
pub fn exact(y: f64, t: f64) -> f64 {
    let pi = std::f64::consts::PI;
    let steady = F / (2.0 * NU) * y * (L - y);
    let transient: f64 = (0..100)
        .map(|n| {
            let k = (2 * n + 1) as f64;
            4.0 * F * L * L / (NU * pi.powi(3) * k.powi(3))
                * (k * pi * y / L).sin()
                * (-k * k * pi * pi * NU * t / (L * L)).exp()
        })
        .sum();
    steady - transient
}

/// The tolerance on the full runs of the channel cases: RMS error below 2 % of the
/// velocity scale.
pub(crate) const TOLERANCE: f64 = 0.02;
/// The quick runs have 20 particles across the channel.
pub(crate) const QUICK_TOLERANCE: f64 = 0.05;

/// One run with `across` particles between the plates: the RMS error over u0 at each time of
/// `TIMES`, the profiles (time, (y/L, u/u0) per layer), and the particle count.
pub(crate) struct Run {
    pub errors: Vec<(f64, f64)>,
    pub profiles: Vec<(f64, Vec<(f64, f64)>)>,
    pub particles: usize,
}

const TIMES: [f64; 4] = [0.0225, 0.045, 0.1125, 1.0];

/// A channel flow: body force along x and the top plate's velocity.
#[derive(Clone, Copy)]
pub(crate) struct Channel {
    /// Body force (m/s²).
    pub force: f64,
    /// Velocity of the top plate (m/s).
    pub top_velocity: f64,
    /// The exact u(y, t).
    pub exact: fn(f64, f64) -> f64,
    /// The velocity scale the errors are divided by.
    pub scale: f64,
}

const POISEUILLE: Channel = Channel { force: F, top_velocity: 0.0, exact, scale: F * L * L / (8.0 * NU) };

fn simulate(across: usize) -> Result<Run, ValidateError> {
    simulate_channel(across, POISEUILLE, false)
}

/// Runs `channel` with `across` particles between the plates.
pub(crate) fn simulate_channel(across: usize, channel: Channel, dfsph: bool) -> Result<Run, ValidateError> {
    let dx = (L / across as f64) as f32;
    // A channel 10 spacings long along x (periodic: the stencil needs 9 of its finer cells).
    let length = 10.0 * dx;
    let mut scene =
        Scene::<Vec2>::new(Vec2::ZERO, Vec2::new(length, L as f32), dx, (Vec2::ZERO, Vec2::new(length, L as f32)));
    scene.periodic = [true, false, false];
    scene.gravity = Vec2::new(channel.force as f32, 0.0);
    if channel.top_velocity != 0.0 {
        scene.moving_walls.push((1, true, Vec2::new(channel.top_velocity as f32, 0.0)));
    }
    // The speed of sound of Morris's Poiseuille case: 10·√(2FL) with F = 2·10⁻⁴ m/s² (6.3 mm/s,
    // Mach 0.004 for velocities of 2.5·10⁻⁵ m/s), for both channels.
    let params = scene.parameters()?;
    let sound_speed = (10.0 * (2.0 * F * L).sqrt()) as f32;
    scene.sound_speed = SoundSpeed::Speed(sound_speed);
    scene.solver = Solver::Wcsph(WcsphOptions {
        equation_of_state: EosKind::Tait,
        pressure_force: PressureForce::Symmetric,
        clamp_negative_pressure: false,
        artificial_viscosity: 0.0,
        wall_artificial_viscosity: true,
        // The drive is along the periodic axis, which has no hydrostatic part.
        wall_hydrostatic: false,
    });
    scene.forces = ForceOptions {
        viscosity: (NU * RHO) as f32,
        viscosity_model: ViscosityModel::Morris1997,
        xsph: 0.0,
        particle_shifting: 0.0,
        surface_tension: None,
    };
    let typical = 0.2 * params.support_radius / sound_speed;
    scene.time_step = Some(TimeStep::Adaptive { cfl: 0.2, min: 1e-4 * typical, max: 1.0 });
    if dfsph {
        // The same explicit Morris viscosity as the non-pressure force; DFSPH keeps the fluid
        // incompressible without the equation of state (the viscous limit sets the step here).
        scene.solver = Solver::Dfsph(Default::default());
    }
    let mut world = scene.build()?;
    let u0 = channel.scale;
    let mut run = Run { errors: Vec::new(), profiles: Vec::new(), particles: world.fluid.len() };
    for &t in &TIMES {
        world.run_until(t)?;
        let mut sums = vec![0.0f64; across];
        let mut counts = vec![0usize; across];
        for (x, v) in world.fluid.position.iter().zip(&world.fluid.velocity) {
            let k = ((x.y as f64 / L) * across as f64).floor().clamp(0.0, (across - 1) as f64) as usize;
            sums[k] += v.x as f64;
            counts[k] += 1;
        }
        let mut squared = 0.0;
        let mut profile = Vec::new();
        for k in 0..across {
            let y = (k as f64 + 0.5) * L / across as f64;
            let u = sums[k] / counts[k].max(1) as f64;
            squared += (u - (channel.exact)(y, world.time)).powi(2);
            profile.push((y / L, u / u0));
        }
        run.errors.push((t, (squared / across as f64).sqrt() / u0));
        run.profiles.push((world.time, profile));
    }
    Ok(run)
}

pub(crate) fn worst(run: &Run) -> f64 {
    run.errors.iter().map(|e| e.1).fold(0.0, f64::max)
}

/// A channel case: the profiles of `channel` at the four times against its exact solution,
/// plotted as `name.png`, the worst RMS error over `channel.scale` checked.
pub(crate) fn profile_case(
    settings: &Settings,
    case: &'static str,
    title: &str,
    scale_name: &str,
    channel: Channel,
    dfsph: bool,
) -> Result<Outcome, ValidateError> {
    let across = if settings.quick { 20 } else { 80 };
    let result = simulate_channel(across, channel, dfsph)?;
    let path = output(settings, &format!("{case}.png"))?;
    let mut series = Vec::new();
    for (t, profile) in &result.profiles {
        series.push(Series::new(format!("eddy, t = {t:.4} s"), profile.clone(), Style::Markers));
        let curve =
            (0..=50).map(|k| k as f64 / 50.0).map(|s| (s, (channel.exact)(s * L, *t) / channel.scale)).collect();
        series.push(Series::new(format!("series, t = {t:.4} s"), curve, Style::Line));
    }
    Plot {
        title: format!("{title} (Morris et al. 1997){}, {across} particles across", if dfsph { ", DFSPH" } else { "" }),
        x_label: "y / L".into(),
        y_label: format!("u / {scale_name}"),
        series,
        log_log: false,
    }
    .write_png(&path)?;
    let measure = worst(&result);
    let tolerance = if settings.quick { QUICK_TOLERANCE } else { TOLERANCE };
    Ok(Outcome {
        case,
        solver: if dfsph { "dfsph" } else { "muller2003" },
        measure_name: format!("worst RMS error / {scale_name}"),
        measure,
        tolerance,
        figures: vec![
            Figure { name: "particles".into(), value: result.particles.to_string() },
            Figure {
                name: format!("RMS error / {scale_name}"),
                value: result
                    .errors
                    .iter()
                    .map(|(t, e)| format!("{:.2} % at t = {t} s", e * 100.0))
                    .collect::<Vec<_>>()
                    .join(", "),
            },
        ],
        passed: measure <= tolerance,
        files: vec![path],
    })
}

/// Runs the case: profiles at four times against the series.
pub fn run(settings: &Settings) -> Result<Outcome, ValidateError> {
    profile_case(settings, "poiseuille", "Poiseuille flow from rest", "u0", POISEUILLE, false)
}

/// The case with DFSPH: water's viscosity (ν = 10⁻⁶ m²/s) as the explicit Morris Laplacian of
/// an incompressible solver.
pub fn run_dfsph(settings: &Settings) -> Result<Outcome, ValidateError> {
    profile_case(settings, "poiseuille-dfsph", "Poiseuille flow from rest", "u0", POISEUILLE, true)
}

/// The channel at three resolutions: the worst RMS error against the spacing, and the order.
pub fn convergence(settings: &Settings) -> Result<Outcome, ValidateError> {
    let resolutions: &[usize] = if settings.quick { &[10, 20, 40] } else { &[20, 40, 80] };
    let mut errors = Vec::new();
    for &across in resolutions {
        errors.push((L / across as f64, worst(&simulate(across)?)));
    }
    let orders = crate::plot::observed_orders(&errors);
    let (first, last) = (orders[0], orders[1]);
    let path = output(settings, "poiseuille-convergence.png")?;
    crate::plot::convergence_plot("Poiseuille flow: worst RMS error against spacing", "RMS error / u0", &errors)
        .write_png(&path)?;
    let finest = errors[2].1;
    let tolerance = if settings.quick { QUICK_TOLERANCE } else { TOLERANCE };
    Ok(Outcome {
        case: "poiseuille-convergence",
        solver: "muller2003",
        measure_name: "finest worst RMS error".into(),
        measure: finest,
        tolerance,
        figures: vec![
            Figure {
                name: "errors".into(),
                value: errors
                    .iter()
                    .map(|(dx, e)| format!("{:.2} % at dx = {dx:.1e}", e * 100.0))
                    .collect::<Vec<_>>()
                    .join(", "),
            },
            Figure { name: "observed order".into(), value: format!("{first:.2} then {last:.2}") },
        ],
        passed: finest <= tolerance,
        files: vec![path],
    })
}
