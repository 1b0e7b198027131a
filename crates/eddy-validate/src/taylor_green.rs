//! The 2D Taylor–Green vortex in the periodic unit square (PySPH's `taylor_green.py`, jax-sph's
//! validation): L = 1, U = 1, ρ0 = 1, Re = UL/ν = 100, c0 = 10U, started from
//!
//! u = −U cos(2πx) sin(2πy),  v = U sin(2πx) cos(2πy),
//!
//! whose exact solution decays as e^{bt}, b = −8π²/Re, so the kinetic energy decays as
//! e^{2bt}. The measure is the decay rate of the kinetic energy (a least-squares fit of
//! ln E(t) over the run) against the exact 16π²/Re; the velocity field's projection on the
//! vortex mode, its decay rate, and PySPH's L1 velocity error are reported beside it.
//!
//! The scheme: summation density, linear equation of state with c0 = 10, the symmetric
//! pressure force without clamping, the Morris viscosity, Wendland C2 with a support of four
//! spacings, and particle shifting (A = 2). Without the shifting, the flow tears the lattice
//! apart at the stagnation points within 0.1 s (the tensile instability of the negative
//! pressures clumps the particles) and the vortex is gone by t = 0.3 s.

use std::f64::consts::PI;

use eddy::glam::Vec2;
use eddy::kernel::KernelChoice;
use eddy::params::{
    DfsphOptions, EosKind, ForceOptions, PressureForce, Solver, SoundSpeed, TimeStep, ViscosityModel, WcsphOptions,
};
use eddy::Scene;

use crate::plot::{Plot, Series, Style};
use crate::{output, Figure, Outcome, Settings, ValidateError};

/// Reynolds number UL/ν.
const RE: f64 = 100.0;
/// Speed of sound c0 = 10U.
const SOUND_SPEED: f32 = 10.0;
/// The tolerance on the full run: the decay rate within 5 %.
const TOLERANCE: f64 = 0.05;
/// The quick run (50 × 50, PySPH's default resolution).
const QUICK_TOLERANCE: f64 = 0.05;
/// Particle shifting coefficient (Skillen et al. 2013's A).
const SHIFTING: f32 = 2.0;

/// The exact velocity decay rate −b = 8π²/Re.
pub fn exact_rate() -> f64 {
    8.0 * PI * PI / RE
}

/// The initial velocity field (the vortex mode, amplitude U = 1).
pub fn mode(x: Vec2) -> Vec2 {
    let (x, y) = (2.0 * std::f32::consts::PI * x.x, 2.0 * std::f32::consts::PI * x.y);
    Vec2::new(-x.cos() * y.sin(), x.sin() * y.cos())
}

/// One run: per sample time, (t, E/E0, mode amplitude, L1 velocity error).
pub struct Run {
    /// (t, E(t)/E(0)).
    pub energy: Vec<(f64, f64)>,
    /// (t, A(t)): the velocity field's projection on the mode, Σ v·u0 / Σ u0·u0.
    pub amplitude: Vec<(f64, f64)>,
    /// PySPH's l1 error at the end, mean|v − v_exact| / mean|v_exact|.
    pub l1: f64,
    /// Fluid particles.
    pub particles: usize,
    /// Steps taken.
    pub steps: u64,
}

/// The weakly compressible solver of the vortex: the linear equation of state, the symmetric
/// pressure force, no clamp, no artificial viscosity.
pub fn wcsph() -> Solver {
    Solver::Wcsph(WcsphOptions {
        equation_of_state: EosKind::Linear,
        pressure_force: PressureForce::Symmetric,
        clamp_negative_pressure: false,
        artificial_viscosity: 0.0,
        wall_artificial_viscosity: true,
        // No walls.
        wall_hydrostatic: false,
    })
}

/// The vortex's scene: `n` × `n` particles, particle-shifting coefficient `shifting`, pressure
/// solver `solver` (the velocities are set by [`simulate`]).
pub fn scene(n: usize, shifting: f32, solver: Solver) -> Result<Scene<Vec2>, ValidateError> {
    let dx = 1.0 / n as f32;
    let mut scene = Scene::<Vec2>::new(Vec2::ZERO, Vec2::ONE, dx, (Vec2::ZERO, Vec2::ONE));
    scene.periodic = [true, true, false];
    scene.gravity = Vec2::ZERO;
    scene.rest_density = 1.0;
    scene.kernel = KernelChoice::WendlandC2;
    scene.support_ratio = 4.0;
    scene.solver = solver;
    scene.sound_speed = SoundSpeed::Speed(SOUND_SPEED);
    scene.forces = ForceOptions {
        viscosity: (1.0 / RE) as f32,
        viscosity_model: ViscosityModel::Morris1997,
        xsph: 0.0,
        particle_shifting: shifting,
        surface_tension: None,
    };
    let support = scene.parameters()?.support_radius;
    let typical = 0.25 * support / SOUND_SPEED;
    scene.time_step = Some(TimeStep::Adaptive { cfl: 0.25, min: 1e-4 * typical, max: 1.0 });
    Ok(scene)
}

/// Runs the vortex with `n` × `n` particles to `end` seconds, with particle-shifting
/// coefficient `shifting`.
pub fn simulate(n: usize, end: f64, shifting: f32, solver: Solver) -> Result<Run, ValidateError> {
    let mut world = scene(n, shifting, solver)?.build()?;
    for (x, v) in world.fluid.position.iter().zip(world.fluid.velocity.iter_mut()) {
        *v = mode(*x);
    }
    let e0 = world.fluid.kinetic_energy();
    let mut run =
        Run { energy: vec![(0.0, 1.0)], amplitude: vec![(0.0, 1.0)], l1: 0.0, particles: world.fluid.len(), steps: 0 };
    let samples = (end / 0.05).round() as usize;
    for k in 1..=samples {
        world.run_until(k as f64 * 0.05)?;
        let (mut along, mut norm, mut error, mut exact) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        let decay = (-exact_rate() * world.time).exp();
        for (x, v) in world.fluid.position.iter().zip(&world.fluid.velocity) {
            let u = mode(*x);
            along += v.dot(u) as f64;
            norm += u.dot(u) as f64;
            error += (*v - u * decay as f32).length() as f64;
            exact += u.length() as f64 * decay;
        }
        run.energy.push((world.time, world.fluid.kinetic_energy() / e0));
        run.amplitude.push((world.time, along / norm));
        run.l1 = error / exact;
    }
    run.steps = world.step;
    Ok(run)
}

/// The least-squares slope of ln y against t.
pub fn log_slope(series: &[(f64, f64)]) -> f64 {
    let n = series.len() as f64;
    let mean_t = series.iter().map(|s| s.0).sum::<f64>() / n;
    let mean_y = series.iter().map(|s| s.1.ln()).sum::<f64>() / n;
    let covariance: f64 = series.iter().map(|s| (s.0 - mean_t) * (s.1.ln() - mean_y)).sum();
    let variance: f64 = series.iter().map(|s| (s.0 - mean_t).powi(2)).sum();
    covariance / variance
}

/// Runs the case with the Müller solver: the kinetic-energy decay against e^{2bt}.
pub fn run(settings: &Settings) -> Result<Outcome, ValidateError> {
    report(settings, wcsph(), "taylor-green")
}

/// The DFSPH options of the vortex: a two-sided pressure (the domain is closed, and the
/// vortex's pressure falls below its mean in the cores) and the Jacobi weight 0.25 (with
/// Wendland C2 over four spacings 1 and 0.5 diverge: VALIDATION.md).
pub fn dfsph_options() -> DfsphOptions {
    DfsphOptions { negative_pressure: true, relaxation: 0.25, ..DfsphOptions::default() }
}

/// Runs the case with DFSPH.
pub fn run_dfsph(settings: &Settings) -> Result<Outcome, ValidateError> {
    report(settings, Solver::Dfsph(dfsph_options()), "taylor-green-dfsph")
}

/// Runs the vortex with `solver` and grades it; the plot is `NAME.png`.
fn report(settings: &Settings, solver: Solver, name: &'static str) -> Result<Outcome, ValidateError> {
    let n = if settings.quick { 50 } else { 100 };
    let end = 2.0;
    let result = simulate(n, end, SHIFTING, solver)?;
    let exact = exact_rate();
    // ln E = 2bt: the velocity decay rate is half the energy's.
    let rate = -0.5 * log_slope(&result.energy);
    let mode_rate = -log_slope(&result.amplitude);
    let error = (rate - exact).abs() / exact;
    let path = output(settings, &format!("{name}.png"))?;
    let curve = (0..=100).map(|k| k as f64 * end / 100.0).map(|t| (t, (-2.0 * exact * t).exp())).collect();
    Plot {
        title: format!("Taylor–Green vortex, Re = 100, {n} × {n} particles, {}", solver.name()),
        x_label: "t (s)".into(),
        y_label: "E / E0".into(),
        series: vec![
            Series::new("eddy (kinetic energy)", result.energy.clone(), Style::Markers),
            Series::new("exact, exp(−16π²t/Re)", curve, Style::Line),
        ],
        log_log: false,
    }
    .write_png(&path)?;
    let tolerance = if settings.quick { QUICK_TOLERANCE } else { TOLERANCE };
    Ok(Outcome {
        case: name,
        solver: solver.name(),
        measure_name: "decay rate error".into(),
        measure: error,
        tolerance,
        figures: vec![
            Figure { name: "particles".into(), value: result.particles.to_string() },
            Figure { name: "velocity decay rate".into(), value: format!("{rate:.4} 1/s (exact {exact:.4})") },
            Figure {
                name: "mode amplitude's rate".into(),
                value: format!("{mode_rate:.4} 1/s ({:+.2} %)", (mode_rate / exact - 1.0) * 100.0),
            },
            Figure { name: "L1 velocity error at t = 2 s".into(), value: format!("{:.2} %", result.l1 * 100.0) },
            Figure { name: "steps".into(), value: result.steps.to_string() },
        ],
        passed: error <= tolerance,
        files: vec![path],
    })
}
