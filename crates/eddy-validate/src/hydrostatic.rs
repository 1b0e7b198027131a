//! The hydrostatic tank: water at rest in a closed tank, gravity ramped up over 0.5 s (as
//! PySPH's hydrostatic tank after Adami et al. 2012), settled, then the pressure averaged over
//! 0.5 s and compared with p = ρ0·g·d at depth d.

use eddy::glam::{Vec2, Vec3A};
use eddy::kernel::KernelPair;
use eddy::{Scene, Vector, World};

use crate::plot::{Plot, Series, Style};
use crate::{output, Figure, Outcome, Settings, ValidateError};

/// The measured pressure profile of a settled tank.
pub struct Profile {
    /// (depth / H, mean pressure / (ρ0 g H)) per layer of one spacing.
    pub layers: Vec<(f64, f64)>,
    /// Mean pressure at mid-depth over ρ0·g·H/2, minus one.
    pub mid_depth_error: f64,
    /// Highest minus lowest free-surface particle (m), over columns of two spacings.
    pub surface_spread: f64,
    /// The force a uniform pressure p exerts across the mid-depth plane through the
    /// particles' pair forces, over p times the plane's area ([`transmission`]), averaged over
    /// the window (sampled every tenth step).
    pub transmission: f64,
    /// Root-mean-square particle speed over the averaging window (m/s): a tank at rest
    /// should have none.
    pub rms_speed: f64,
    /// The standard deviation of the mid-depth error's means over 0.1 s blocks of the window:
    /// how much a tank that is not quite at rest moves the pressure on that scale (the mean
    /// over the window is uncertain by about this over √(window/0.1 s), if the blocks are
    /// independent).
    pub mid_depth_fluctuation: f64,
    /// The averaging window (s).
    pub window: f64,
}

/// How much of a uniform pressure p the pair forces of the arrangement carry across the plane
/// y = `height`: Σ over pairs i above, j below of m² (p/ρ_i² + p/ρ_j²)(−∂W/∂y)(x_i − x_j),
/// over p times the plane's area `area`. It is 1 in the continuum; a lattice and a
/// disordered set fall short of it, and so do the columns next to a side wall, whose partners
/// beyond the wall are wall particles. Where the walls carry no share of the weight (the
/// Müller solver's mirrored wall pressure, p_b = p_i) a fluid at rest then needs a pressure
/// 1/T times its weight per area to hold that weight; DFSPH's walls, with the hydrostatic
/// part of their pressure, carry the wall columns' share.
pub fn transmission<V: Vector>(world: &World<V>, height: f32, area: f64) -> f64 {
    let h = world.params.support_radius;
    let m = world.fluid.mass as f64;
    let (x, rho) = (&world.fluid.position, &world.fluid.density);
    // Only particles within h of the plane have partners across it.
    let (above, below): (Vec<usize>, Vec<usize>) =
        (0..x.len()).filter(|&i| (x[i].up() - height).abs() < h).partition(|&i| x[i].up() > height);
    let mut sum = 0.0f64;
    let k = world.params.kernel.kernel(h, V::DIM);
    for &i in &above {
        for &j in &below {
            let d = x[i] - x[j];
            let r = d.length();
            if r < h {
                let dwdy = d.get(1) * k.gradient_factor(r, 1.0 / r.max(1e-9 * h));
                let (ri, rj) = (rho[i] as f64, rho[j] as f64);
                sum -= m * m * (1.0 / (ri * ri) + 1.0 / (rj * rj)) * dwdy as f64;
            }
        }
    }
    sum / area
}

/// Runs a tank of fluid depth `depth` and horizontal cross-section `area` (m², a width in 2D)
/// to `settle` s, then averages the pressure over 0.5 s.
pub fn profile<V: Vector>(world: &mut World<V>, depth: f32, area: f64, settle: f64) -> Result<Profile, ValidateError> {
    profile_over(world, depth, area, settle, 0.5)
}

/// [`profile`] with the pressure averaged over `window` s.
pub fn profile_over<V: Vector>(
    world: &mut World<V>,
    depth: f32,
    area: f64,
    settle: f64,
    window_length: f64,
) -> Result<Profile, ValidateError> {
    let rho0 = world.params.rest_density as f64;
    let g = world.gravity.length() as f64;
    let dx = world.params.spacing;
    let layers = (depth / dx).round() as usize;
    world.run_until(settle)?;
    let (mut sums, mut counts, mut weights) = (vec![0.0f64; layers], vec![0usize; layers], vec![0.0f64; layers]);
    // Time averages: each step weighted by its Δt (DFSPH's steps vary in length).
    let (mut speed2, mut window) = (0.0f64, 0.0f64);
    let (mut transmitted, mut samples) = (0.0f64, 0usize);
    let mut steps = 0usize;
    // Per 0.1 s block: (Σ Δt p, Σ Δt) at mid-depth.
    let mut blocks: Vec<(f64, f64)> = Vec::new();
    while world.time < settle + window_length {
        let dt = world.step()?.dt as f64;
        let block = ((world.time - settle) / 0.1).floor().max(0.0) as usize;
        if block >= blocks.len() {
            blocks.resize(block + 1, (0.0, 0.0));
        }
        if steps % 10 == 0 {
            transmitted += transmission(world, 0.5 * depth, area);
            samples += 1;
        }
        steps += 1;
        let mut step_speed2 = 0.0f64;
        let fluid = &world.fluid;
        for ((x, &p), v) in fluid.position.iter().zip(&fluid.pressure).zip(&fluid.velocity) {
            step_speed2 += v.length_squared() as f64;
            let d = depth - x.up();
            let k = (d / dx).floor();
            if k >= 0.0 && (k as usize) < layers {
                sums[k as usize] += dt * p as f64;
                counts[k as usize] += 1;
                weights[k as usize] += dt;
            }
            if (x.up() - 0.5 * depth).abs() < dx {
                blocks[block].0 += dt * p as f64;
                blocks[block].1 += dt;
            }
        }
        speed2 += dt * step_speed2 / fluid.len().max(1) as f64;
        window += dt;
    }
    let scale = rho0 * g * depth as f64;
    let layers = (0..layers)
        .filter(|&k| counts[k] > 0)
        .map(|k| (((k as f64 + 0.5) * dx as f64) / depth as f64, sums[k] / weights[k] / scale))
        .collect();
    let (mid_sum, mid_count) = blocks.iter().fold((0.0, 0.0), |(s, w), b| (s + b.0, w + b.1));
    let mid_depth_error = (mid_sum / mid_count.max(1e-30)) / (0.5 * scale) - 1.0;
    // Whole blocks only (the last one may be a sliver).
    let block_errors: Vec<f64> =
        blocks.iter().filter(|b| b.1 > 0.0).map(|b| (b.0 / b.1) / (0.5 * scale) - 1.0).collect();
    let whole = &block_errors[..block_errors.len().min((window_length / 0.1).round() as usize)];
    let mean = whole.iter().sum::<f64>() / whole.len().max(1) as f64;
    let fluctuation =
        (whole.iter().map(|e| (e - mean) * (e - mean)).sum::<f64>() / (whole.len().max(2) - 1) as f64).sqrt();
    let width = world.fluid.position.iter().map(|p| p.get(0)).fold(0.0f32, f32::max);
    let bins = ((width / (2.0 * dx)).floor() as usize).max(1);
    let mut top = vec![f32::NEG_INFINITY; bins];
    for p in &world.fluid.position {
        let b = ((p.get(0) / (2.0 * dx)) as usize).min(bins - 1);
        top[b] = top[b].max(p.up());
    }
    let spread =
        top.iter().cloned().fold(f32::NEG_INFINITY, f32::max) - top.iter().cloned().fold(f32::INFINITY, f32::min);
    Ok(Profile {
        layers,
        mid_depth_error,
        surface_spread: spread as f64,
        transmission: transmitted / samples.max(1) as f64,
        rms_speed: (speed2 / window.max(1e-30)).sqrt(),
        mid_depth_fluctuation: fluctuation,
        window: window_length,
    })
}

/// The tank of `V`'s dimension: 2D 1 × 1.4 m with 1 m of water, 3D 0.5 × 0.7 × 0.5 m with 0.5 m.
/// Returns the scene, the depth and the horizontal cross-section (m², a width in 2D).
pub fn tank<V: Vector>(per_depth: f32) -> (Scene<V>, f32, f64) {
    let (size, depth) = if V::DIM == 2 { ([1.0, 1.4, 0.0], 1.0) } else { ([0.5, 0.7, 0.5], 0.5) };
    let area = (0..V::DIM).filter(|&a| a != 1).map(|a| size[a] as f64).product();
    let hi = V::from_fn(|a| size[a]);
    let mut fluid = hi;
    fluid.set(1, depth);
    let mut scene = Scene::new(V::ZERO, hi, depth / per_depth, (V::ZERO, fluid));
    scene.gravity_ramp = 0.5;
    (scene, depth, area)
}

/// The tolerance on the full runs: mid-depth pressure within 2 %.
const TOLERANCE: f64 = 0.02;
/// The averaging window of the full 2D DFSPH tank (s).
const DFSPH_2D_WINDOW: f64 = 2.0;
/// The DFSPH issue's: within 3 %.
const DFSPH_TOLERANCE: f64 = 0.03;
/// The quick runs are coarse (20 particles over the depth): 5 %, the engine test's bound, which
/// still catches a wrong pressure force (Müller's average gives +100 %).
const QUICK_TOLERANCE: f64 = 0.05;

fn tolerance(settings: &Settings) -> f64 {
    if settings.quick {
        QUICK_TOLERANCE
    } else {
        TOLERANCE
    }
}

fn tank_case<V: Vector>(settings: &Settings, name: &'static str, dfsph: bool) -> Result<Outcome, ValidateError> {
    let per_depth = match (V::DIM, settings.quick) {
        (2, true) => 20.0,
        (2, false) => 80.0,
        (_, true) => 20.0,
        (_, false) => 30.0,
    };
    let (mut scene, depth, area) = tank::<V>(per_depth);
    if dfsph {
        scene.solver = eddy::Solver::Dfsph(Default::default());
    }
    let mut world = scene.build()?;
    let n = world.fluid.len();
    let settle = if V::DIM == 2 { 2.0 } else { 1.5 };
    // DFSPH's 2D tank is not at rest: its mid-depth pressure's 0.1 s means swing, and a 0.5 s
    // mean moves with the summation order alone (VALIDATION.md): its full run averages over
    // 2 s.
    let window = if dfsph && V::DIM == 2 && !settings.quick { DFSPH_2D_WINDOW } else { 0.5 };
    let profile = profile_over(&mut world, depth, area, settle, window)?;
    let tank_tolerance = if dfsph && !settings.quick { DFSPH_TOLERANCE } else { tolerance(settings) };
    let path = output(settings, &format!("{name}.png"))?;
    Plot {
        title: format!(
            "Hydrostatic tank {}D{}, {} particles (H/dx = {per_depth})",
            V::DIM,
            if dfsph { ", DFSPH" } else { "" },
            n
        ),
        x_label: "depth / H".into(),
        y_label: "p / (ρ0 g H)".into(),
        series: vec![
            Series::new("ρ0 g d (exact)", vec![(0.0, 0.0), (1.0, 1.0)], Style::Line),
            Series::new(format!("eddy, mean over {} s", profile.window), profile.layers.clone(), Style::Markers),
        ],
        log_log: false,
    }
    .write_png(&path)?;
    Ok(Outcome {
        case: name,
        solver: if dfsph { "dfsph" } else { "muller2003" },
        measure_name: "mid-depth pressure error".into(),
        measure: profile.mid_depth_error.abs(),
        tolerance: tank_tolerance,
        figures: vec![
            Figure { name: "particles".into(), value: n.to_string() },
            Figure {
                name: "mid-depth error (signed)".into(),
                value: format!("{:+.2} %", profile.mid_depth_error * 100.0),
            },
            Figure {
                name: "free-surface spread".into(),
                value: format!("{:.2} spacings", profile.surface_spread / world.params.spacing as f64),
            },
            Figure { name: "mid-plane transmission T".into(), value: format!("{:.4}", profile.transmission) },
        ]
        .into_iter()
        // With walls that carry no weight the fluid's pairs hold it all: p·T is the weight.
        .chain((!dfsph).then(|| Figure {
            name: "error × T (the gradient's consistency taken out)".into(),
            value: format!("{:+.2} %", ((1.0 + profile.mid_depth_error) * profile.transmission - 1.0) * 100.0),
        }))
        .chain([
            Figure { name: "rms speed".into(), value: format!("{:.2e} m/s", profile.rms_speed) },
            Figure { name: "averaged over".into(), value: format!("{} s", profile.window) },
            Figure {
                name: "std of its 0.1 s means".into(),
                value: format!("{:.2} %", profile.mid_depth_fluctuation * 100.0),
            },
        ])
        .collect(),
        passed: profile.mid_depth_error.abs() <= tank_tolerance,
        files: vec![path],
    })
}

/// The 2D tank.
pub fn tank_2d(settings: &Settings) -> Result<Outcome, ValidateError> {
    tank_case::<Vec2>(settings, "hydrostatic-2d", false)
}

/// The 2D tank with DFSPH (the DFSPH issue's tolerance: 3 %).
pub fn tank_2d_dfsph(settings: &Settings) -> Result<Outcome, ValidateError> {
    tank_case::<Vec2>(settings, "hydrostatic-2d-dfsph", true)
}

/// The 3D tank.
pub fn tank_3d(settings: &Settings) -> Result<Outcome, ValidateError> {
    tank_case::<Vec3A>(settings, "hydrostatic-3d", false)
}

/// The 3D tank with DFSPH.
pub fn tank_3d_dfsph(settings: &Settings) -> Result<Outcome, ValidateError> {
    tank_case::<Vec3A>(settings, "hydrostatic-3d-dfsph", true)
}

/// The 2D tank at three resolutions: the mid-depth error against the spacing, and the order
/// log₂(e(2dx)/e(dx)) between the two finest.
pub fn convergence(settings: &Settings) -> Result<Outcome, ValidateError> {
    let resolutions: &[f32] = if settings.quick { &[10.0, 20.0, 40.0] } else { &[20.0, 40.0, 80.0] };
    let mut errors = Vec::new();
    for &per_depth in resolutions {
        let (scene, depth, area) = tank::<Vec2>(per_depth);
        let mut world = scene.build()?;
        let p = profile(&mut world, depth, area, 2.0)?;
        errors.push(((depth / per_depth) as f64, p.mid_depth_error.abs()));
    }
    let orders = crate::plot::observed_orders(&errors);
    let (first, last) = (orders[0], orders[1]);
    let path = output(settings, "hydrostatic-convergence.png")?;
    crate::plot::convergence_plot(
        "Hydrostatic tank 2D: mid-depth pressure error against spacing",
        "|p / (ρ0 g H/2) − 1|",
        &errors,
    )
    .write_png(&path)?;
    let finest = errors[2].1;
    Ok(Outcome {
        case: "hydrostatic-convergence",
        solver: "muller2003",
        measure_name: "finest mid-depth error".into(),
        measure: finest,
        tolerance: tolerance(settings),
        figures: vec![
            Figure {
                name: "errors".into(),
                value: errors
                    .iter()
                    .map(|(dx, e)| format!("{:.2} % at dx = {dx:.4}", e * 100.0))
                    .collect::<Vec<_>>()
                    .join(", "),
            },
            Figure { name: "observed order".into(), value: format!("{first:.2} then {last:.2}") },
        ],
        passed: finest <= tolerance(settings),
        files: vec![path],
    })
}
