//! The square droplet (2D, no gravity, DFSPH): a square of water, side L = 5 cm, relaxes under
//! surface tension σ = 0.0728 N/m (water's, CSF) to a circle of the same area. Checked after
//! the run: the outline's radius spread (largest over smallest distance of the outline from
//! the centroid; the outline is the particles' convex hull grown by half a spacing) below 5 %,
//! the outline's area within 1 % of L², and the interior pressure (particles within R0/2 of
//! the centroid, R0 the radius of the square's area, Δt-weighted over the last 40 % of the run) against the Laplace jump σ/R with R
//! the radius of the outline's area: within 10 %.
//!
//! The density is carried by the continuity equation (`solver.continuity_density`): with the
//! kernel sum a surface particle's density is short of ρ0, the one-sided solver lets the outer
//! rows pack denser under the surface tension, and the area shrinks (VALIDATION.md).
//!
//! The viscosity is μ = 1 Pa·s (1000× water's, Ohnesorge number μ/√(ρσR) ≈ 0.7): it damps
//! the capillary oscillation within the run; the equilibrium (a circle, Δp = σ/R) does not
//! depend on it. It acts through Müller's Laplacian, not the default Morris form: the droplet
//! touches no wall, and Müller's damps the cube's slow drift away from the sphere better
//! (VALIDATION.md). The support radius is 3 spacings: with 2 a surface particle has too few
//! neighbours along the surface and the curvature estimate is too noisy to be stable (the
//! run blows up: VALIDATION.md). Only DFSPH applies: the
//! Laplace jump (2.6 Pa) is far below a weakly compressible solver's pressure noise, and with
//! no gravity its sound speed rule has no height to scale with.

use eddy::glam::{Vec2, Vec3A};
use eddy::io::particles::ParticleFrame;
use eddy::measure::outline_2d;
use eddy::params::{DfsphOptions, Solver, SurfaceTensionModel, SurfaceTensionOptions, ViscosityModel};
use eddy::{Scene, Vector};

use crate::plot::{Plot, Series, Style};
use crate::{output, Figure, Outcome, Settings, ValidateError};

/// Water's surface tension (N/m).
pub const SIGMA: f32 = 0.0728;
/// The square's side (m).
pub const SIDE: f32 = 0.05;
/// Tolerances of the issue: radius spread, area, pressure jump.
pub const SPREAD_TOLERANCE: f64 = 0.05;
/// Area within 1 %.
pub const AREA_TOLERANCE: f64 = 0.01;
/// The pressure jump within 10 % of σ/R.
pub const JUMP_TOLERANCE: f64 = 0.1;

/// One run of the droplet.
pub struct Run {
    /// (t, radius spread − 1).
    pub spread: Vec<(f64, f64)>,
    /// (t, outline area / L² − 1).
    pub area: Vec<(f64, f64)>,
    /// The final outline's radius spread − 1 and area / L² − 1.
    pub last: (f64, f64),
    /// The interior pressure over σ/R at the end.
    pub jump: f64,
    /// The interior pressure (Pa) and σ/R (Pa).
    pub pressure: (f64, f64),
    /// The outline's radius at the end (m).
    pub radius: f64,
    /// The last frame.
    pub frame: ParticleFrame,
    /// The outline radius against the angle (degrees, r/R) at the start and at the end.
    pub profiles: [Vec<(f64, f64)>; 2],
    /// Fluid particles.
    pub particles: usize,
    /// Support radius and spacing (m).
    pub scale: (f32, f32),
}

/// The scene: a `cells` × `cells` square of side [`SIDE`] in a box three times as wide.
pub fn scene(cells: usize, viscosity: f32) -> Result<Scene<Vec2>, ValidateError> {
    droplet_scene(cells, viscosity, true)
}

/// A square (2D) or cube (3D) of `cells` particles a side, side [`SIDE`], in a box three
/// times as wide, without gravity, under CSF surface tension with DFSPH.
fn droplet_scene<V: Vector>(cells: usize, viscosity: f32, continuity_density: bool) -> Result<Scene<V>, ValidateError> {
    let dx = SIDE / cells as f32;
    let mut scene = Scene::<V>::new(V::splat(-SIDE), V::splat(2.0 * SIDE), dx, (V::ZERO, V::splat(SIDE)));
    scene.gravity = V::ZERO;
    scene.support_ratio = 3.0;
    scene.solver = Solver::Dfsph(DfsphOptions { continuity_density, ..DfsphOptions::default() });
    scene.forces.surface_tension =
        Some(SurfaceTensionOptions { sigma: SIGMA, model: SurfaceTensionModel::Csf, adhesion: 0.0 });
    scene.forces.viscosity = viscosity;
    scene.forces.viscosity_model = ViscosityModel::Muller2003;
    scene.forces.xsph = 0.0;
    Ok(scene)
}

fn points(x: &[Vec2]) -> Vec<[f64; 2]> {
    x.iter().map(|p| [p.x as f64, p.y as f64]).collect()
}

/// The outline radius (outermost particle + dx/2) in 72 angular bins around the centroid,
/// over `radius`.
fn profile(x: &[Vec2], dx: f32, radius: f64) -> Vec<(f64, f64)> {
    let c = x.iter().fold(Vec2::ZERO, |a, &p| a + p) / x.len() as f32;
    let bins = 72;
    let mut outer = vec![0.0f64; bins];
    for p in x {
        let d = *p - c;
        let k = (((d.y.atan2(d.x) / std::f32::consts::TAU) + 0.5) * bins as f32) as usize % bins;
        outer[k] = outer[k].max((d.length() + 0.5 * dx) as f64);
    }
    outer.iter().enumerate().map(|(k, r)| ((k as f64 + 0.5) * 360.0 / bins as f64 - 180.0, r / radius)).collect()
}

/// Runs the droplet with `cells` × `cells` particles to `end` seconds.
pub fn simulate(cells: usize, viscosity: f32, end: f64) -> Result<Run, ValidateError> {
    let mut world = scene(cells, viscosity)?.build()?;
    let dx = world.params.spacing;
    let area0 = (SIDE as f64).powi(2);
    let radius0 = (area0 / std::f64::consts::PI).sqrt();
    let first = profile(&world.fluid.position, dx, radius0);
    let (mut spread, mut area) = (Vec::new(), Vec::new());
    let (mut pressure, mut weight) = (0.0f64, 0.0f64);
    let mut next_sample = 0.0;
    while world.time < end {
        let report = world.step()?;
        if world.time >= next_sample {
            if let Some(o) = outline_2d(&points(&world.fluid.position), dx as f64) {
                spread.push((world.time, o.spread - 1.0));
                area.push((world.time, o.area / area0 - 1.0));
            }
            next_sample += end / 150.0;
        }
        if world.time > 0.6 * end {
            let x = &world.fluid.position;
            let c = x.iter().fold(Vec2::ZERO, |a, &p| a + p) / x.len() as f32;
            let (sum, count) = x
                .iter()
                .zip(&world.fluid.pressure)
                .filter(|(p, _)| ((**p - c).length() as f64) < 0.5 * radius0)
                .fold((0.0f64, 0usize), |(s, n), (_, &p)| (s + p as f64, n + 1));
            if count > 0 {
                pressure += report.dt as f64 * sum / count as f64;
                weight += report.dt as f64;
            }
        }
    }
    let o = outline_2d(&points(&world.fluid.position), dx as f64)
        .ok_or_else(|| ValidateError::Io("the droplet has no outline (fewer than three particles?)".into()))?;
    let inside = pressure / weight.max(f64::MIN_POSITIVE);
    let laplace = SIGMA as f64 / o.radius;
    Ok(Run {
        spread,
        area,
        jump: inside / laplace,
        last: (o.spread - 1.0, o.area / area0 - 1.0),
        pressure: (inside, laplace),
        radius: o.radius,
        frame: ParticleFrame::from_fluid(&world.fluid, world.time),
        profiles: [first, profile(&world.fluid.position, dx, o.radius)],
        particles: world.fluid.len(),
        scale: (world.params.support_radius, dx),
    })
}

/// Runs the case (DFSPH with CSF surface tension).
pub fn run(settings: &Settings) -> Result<Outcome, ValidateError> {
    let (cells, end) = if settings.quick { (40, 1.5) } else { (60, 3.0) };
    let result = simulate(cells, 1.0, end)?;
    let (spread, area) = result.last;
    let jump = (result.jump - 1.0).abs();
    let history = output(settings, "square-droplet.png")?;
    Plot {
        title: format!("Square droplet, σ = {SIGMA} N/m, {cells} × {cells} particles (DFSPH, CSF)"),
        x_label: "t (s)".into(),
        y_label: "relative deviation".into(),
        series: vec![
            Series::new("radius spread − 1", result.spread.clone(), Style::Line),
            Series::new("area / L² − 1", result.area.clone(), Style::Line),
        ],
        log_log: false,
    }
    .write_png(&history)?;
    let shape = output(settings, "square-droplet_outline.png")?;
    Plot {
        title: "Droplet outline: distance from the centroid over R".into(),
        x_label: "angle (degrees)".into(),
        y_label: "r / R".into(),
        series: vec![
            Series::new("start (the square)", result.profiles[0].clone(), Style::Line),
            Series::new(format!("t = {end} s"), result.profiles[1].clone(), Style::Markers),
            Series::new("circle", vec![(-180.0, 1.0), (180.0, 1.0)], Style::Line),
        ],
        log_log: false,
    }
    .write_png(&shape)?;
    let frame = output(settings, "square-droplet_frame.png")?;
    let geometry = eddy_render::Geometry {
        lo: [-0.2 * SIDE, -0.2 * SIDE, 0.0],
        hi: [1.2 * SIDE, 1.2 * SIDE, 0.0],
        spacing: result.scale.1,
        support_radius: result.scale.0,
        mass: 1000.0 * result.scale.1 * result.scale.1,
        solids: Vec::new(),
        bodies: Vec::new(),
        emitters: Vec::new(),
        open: [[false; 2]; 3],
    };
    let style = eddy_render::FrameStyle {
        width: 600,
        color_by: eddy_render::ColorBy::Pressure,
        range: (0.0, 2.0 * result.pressure.1 as f32),
        surface: false,
        legend: true,
        surface_options: eddy::surface::SurfaceOptions::default(),
    };
    let image = eddy_render::render(&result.frame, &geometry, &style);
    eddy::io::write_atomic(&frame, |w| image.write_png(w))
        .map_err(|e| ValidateError::Io(format!("writing {}: {e}", frame.display())))?;
    let pct = |x: f64| format!("{:.2} %", x * 100.0);
    Ok(Outcome {
        case: "square-droplet",
        solver: "dfsph",
        measure_name: "pressure jump error".into(),
        measure: jump,
        tolerance: JUMP_TOLERANCE,
        figures: vec![
            Figure { name: "particles".into(), value: result.particles.to_string() },
            Figure {
                name: "interior pressure".into(),
                value: format!("{:.3} Pa (σ/R = {:.3} Pa)", result.pressure.0, result.pressure.1),
            },
            Figure { name: "radius spread".into(), value: format!("{} (tolerance 5 %)", pct(spread)) },
            Figure { name: "area change".into(), value: format!("{} (tolerance {})", pct(area), pct(AREA_TOLERANCE)) },
            Figure { name: "radius".into(), value: format!("{:.3} mm", result.radius * 1e3) },
        ],
        passed: jump <= JUMP_TOLERANCE && spread <= SPREAD_TOLERANCE && area.abs() <= AREA_TOLERANCE,
        files: vec![history, shape, frame],
    })
}

/// The cube droplet's shape tolerance: the extent spread over 26 directions, averaged over the
/// last 40 % of the run, below 10 % (15 % for the quick run). Not the square's 5 %: the 3D
/// shape still swings (VALIDATION.md).
pub const CUBE_SPREAD_TOLERANCE: f64 = 0.10;
/// The quick run's.
pub const CUBE_SPREAD_TOLERANCE_QUICK: f64 = 0.15;

/// One run of the cube droplet.
pub struct CubeRun {
    /// (t, extent spread − 1) and (t, the interior pressure over 2σ/R0 − 1, averaged since the
    /// last sample).
    pub history: [Vec<(f64, f64)>; 2],
    /// The interior pressure over 2σ/R0, Δt-weighted over the last 40 % of the run.
    pub jump: f64,
    /// The interior pressure (Pa) and 2σ/R0 (Pa).
    pub pressure: (f64, f64),
    /// The extent spread − 1, averaged over the samples of the last 40 %, and the last one.
    pub spread: (f64, f64),
    /// The interior's mean density over the same window (kg/m³).
    pub density: f64,
    /// Fluid particles.
    pub particles: usize,
    /// Steps taken.
    pub steps: u64,
}

/// The 3D scene: a cube of `cells`³ particles, side [`SIDE`], in a box three times as wide;
/// the square's settings otherwise, but with the kernel-sum density (with the continuity
/// density the interior pressure reads short of 2σ/R0: VALIDATION.md).
pub fn cube_scene(cells: usize, viscosity: f32) -> Result<Scene<Vec3A>, ValidateError> {
    droplet_scene(cells, viscosity, false)
}

/// The largest over the smallest extent of `x` from its centroid along the 26 lattice
/// directions, each extent grown by half a spacing.
fn extent_spread(x: &[Vec3A], dx: f32) -> f64 {
    let c = x.iter().fold(Vec3A::ZERO, |a, &p| a + p) / x.len().max(1) as f32;
    let (mut lo, mut hi) = (f32::INFINITY, 0.0f32);
    for a in -1i32..=1 {
        for b in -1i32..=1 {
            for d in -1i32..=1 {
                if (a, b, d) == (0, 0, 0) {
                    continue;
                }
                let u = Vec3A::new(a as f32, b as f32, d as f32).normalize();
                let reach = x.iter().map(|p| (*p - c).dot(u)).fold(f32::NEG_INFINITY, f32::max) + 0.5 * dx;
                lo = lo.min(reach);
                hi = hi.max(reach);
            }
        }
    }
    (hi / lo) as f64
}

/// Runs the cube droplet with `cells`³ particles to `end` seconds.
pub fn simulate_cube(cells: usize, viscosity: f32, end: f64) -> Result<CubeRun, ValidateError> {
    let mut world = cube_scene(cells, viscosity)?.build()?;
    let dx = world.params.spacing;
    let radius0 = (3.0 * (SIDE as f64).powi(3) / (4.0 * std::f64::consts::PI)).cbrt();
    let laplace = 2.0 * SIGMA as f64 / radius0;
    let (mut spreads, mut pressures) = (Vec::new(), Vec::new());
    let (mut pressure, mut density, mut weight) = (0.0f64, 0.0f64, 0.0f64);
    let (mut block, mut block_weight) = (0.0f64, 0.0f64);
    let (mut late_spread, mut late_samples, mut last_spread) = (0.0f64, 0usize, 0.0f64);
    let mut next_sample = 0.0;
    while world.time < end {
        let report = world.step()?;
        let dt = report.dt as f64;
        let x = &world.fluid.position;
        let c = x.iter().fold(Vec3A::ZERO, |a, &p| a + p) / x.len() as f32;
        let (mut sum, mut rho, mut count) = (0.0f64, 0.0f64, 0usize);
        for ((p, &pr), &r) in x.iter().zip(&world.fluid.pressure).zip(&world.fluid.density) {
            if ((*p - c).length() as f64) < 0.5 * radius0 {
                sum += pr as f64;
                rho += r as f64;
                count += 1;
            }
        }
        let late = world.time > 0.6 * end;
        if count > 0 {
            block += dt * sum / count as f64;
            block_weight += dt;
            if late {
                pressure += dt * sum / count as f64;
                density += dt * rho / count as f64;
                weight += dt;
            }
        }
        if world.time >= next_sample {
            last_spread = extent_spread(x, dx) - 1.0;
            spreads.push((world.time, last_spread));
            if block_weight > 0.0 {
                pressures.push((world.time, block / block_weight / laplace - 1.0));
            }
            (block, block_weight) = (0.0, 0.0);
            if late {
                late_spread += last_spread;
                late_samples += 1;
            }
            next_sample += end / 60.0;
        }
    }
    let inside = pressure / weight.max(f64::MIN_POSITIVE);
    Ok(CubeRun {
        history: [spreads, pressures],
        jump: inside / laplace,
        pressure: (inside, laplace),
        spread: (late_spread / late_samples.max(1) as f64, last_spread),
        density: density / weight.max(f64::MIN_POSITIVE),
        particles: world.fluid.len(),
        steps: world.step,
    })
}

/// Runs the 3D case (DFSPH with CSF surface tension): the cube droplet's interior pressure
/// against 2σ/R0 (R0 the radius of the cube's volume) within 10 %, and its extent spread.
pub fn run_cube(settings: &Settings) -> Result<Outcome, ValidateError> {
    let (cells, spread_tolerance) =
        if settings.quick { (16, CUBE_SPREAD_TOLERANCE_QUICK) } else { (20, CUBE_SPREAD_TOLERANCE) };
    let end = 3.0;
    let result = simulate_cube(cells, 1.0, end)?;
    let jump = (result.jump - 1.0).abs();
    let history = output(settings, "cube-droplet.png")?;
    Plot {
        title: format!("Cube droplet, σ = {SIGMA} N/m, {cells}³ particles (DFSPH, CSF)"),
        x_label: "t (s)".into(),
        y_label: "relative deviation".into(),
        series: vec![
            Series::new("extent spread − 1", result.history[0].clone(), Style::Line),
            Series::new("interior pressure / (2σ/R0) − 1", result.history[1].clone(), Style::Line),
        ],
        log_log: false,
    }
    .write_png(&history)?;
    let pct = |x: f64| format!("{:.2} %", x * 100.0);
    Ok(Outcome {
        case: "cube-droplet",
        solver: "dfsph",
        measure_name: "pressure jump error".into(),
        measure: jump,
        tolerance: JUMP_TOLERANCE,
        figures: vec![
            Figure { name: "particles".into(), value: result.particles.to_string() },
            Figure {
                name: "interior pressure".into(),
                value: format!(
                    "{:.3} Pa (2σ/R0 = {:.3} Pa, the last 40 % of {end} s)",
                    result.pressure.0, result.pressure.1
                ),
            },
            Figure {
                name: "extent spread".into(),
                value: format!(
                    "{} averaged, {} last (tolerance {})",
                    pct(result.spread.0),
                    pct(result.spread.1),
                    pct(spread_tolerance)
                ),
            },
            Figure { name: "interior density".into(), value: format!("{:.1} kg/m³", result.density) },
            Figure { name: "steps".into(), value: result.steps.to_string() },
        ],
        passed: jump <= JUMP_TOLERANCE && result.spread.0 <= spread_tolerance,
        files: vec![history],
    })
}
