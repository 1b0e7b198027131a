//! The dam break with n² = 2: a water column a wide and 2a high collapses onto a dry floor; the
//! surge front Z = z/a against T = t·√(2g/a), compared with Martin & Moyce (1952, Table 2) and
//! Koshizuka & Oka (1996, experiment), both copied into `data/` with their sources. The
//! front is the largest x reached by liquid (a particle at ≥ 60 % of ρ0, so spray droplets
//! ahead of it do not count) plus half a spacing. Lethe's gate-release shift (the experiment's
//! gate takes time to open: compare the experiment at T with the simulation at T − 0.175) is
//! reported beside the plain comparison; the tolerance applies to the plain one.
//!
//! Both run eddy's defaults (water's viscosity on no-slip walls) and set only what describes
//! the experiment: the Müller solver runs a 1 m column (the talk's scene); DFSPH runs the
//! experiment's own column, a = 2.25 in, with water's surface tension (each step's share of
//! the deviation: VALIDATION.md).
//!
//! The convergence cases run each solver's case at three resolutions: the front's change
//! between successive resolutions is the discretisation's share of the deviation, the rest is
//! the model's (the instant release, the walls, the front's measure).

use eddy::bodies::Body;
use eddy::boundary::Shape;
use eddy::glam::Vec2;
use eddy::io::particles::ParticleFrame;
use eddy::measure::surge_front;
use eddy::params::{Solver, SurfaceTensionModel, SurfaceTensionOptions, ViscosityModel, CSF_MIN_SUPPORT_RATIO};
use eddy::{Scene, Vector};

use crate::plot::{Plot, Series, Style};
use crate::{interpolate, output, read_csv, Figure, Outcome, Settings, ValidateError};

/// The convergence cases' gate's lifting speed, in √(g·a): twice the speed that clears the
/// column's height h0 = 2a in √(2·h0/g), the longest opening that counts as instantaneous by
/// Lauber & Hager's (1998) criterion as it is usually quoted.
pub const GATE_SPEED: f32 = 2.0;

/// The convergence cases' tolerance on the front's mean change between the two finest
/// resolutions (full; quick).
const CONVERGENCE_TOLERANCE: (f64, f64) = (0.02, 0.05);

const MARTIN_MOYCE: &str = include_str!("../data/mm1952_n2-2_table2_surge_front.csv");
const KOSHIZUKA_OKA: &str = include_str!("../data/koshizuka_oka_1996_surge_front.csv");

/// The gate-release shift of Lethe's comparison, in T.
pub const GATE_SHIFT: f64 = 0.175;

const TOLERANCE: f64 = 0.10;

/// Martin & Moyce's column width for n² = 2, 2.25 in (m).
pub const EXPERIMENT_A: f32 = 0.05715;

/// Water's surface tension (N/m).
const WATER_SIGMA: f32 = 0.0728;

/// Mean and maximum relative deviation of `simulated` (a dense (T, Z) series) from the
/// reference points, with the simulation read at T − `shift`.
fn deviations(simulated: &[(f64, f64)], reference: &[(f64, f64)], shift: f64) -> (f64, f64) {
    let d: Vec<f64> = reference
        .iter()
        .filter(|&&(t, _)| t - shift >= 0.0)
        .map(|&(t, z)| (interpolate(simulated, t - shift) - z).abs() / z)
        .collect();
    (d.iter().sum::<f64>() / d.len().max(1) as f64, d.iter().cloned().fold(0.0, f64::max))
}

/// How one dam-break run is set up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setup {
    /// DFSPH on the experiment's column with water's σ, else the Müller solver on a 1 m column.
    pub dfsph: bool,
    /// Particles across the column (a/dx).
    pub columns: f32,
    /// No-slip walls (Morris' viscosity with the walls' velocity, the default), else Müller's
    /// free-slip.
    pub no_slip: bool,
    /// A gate two spacings thick against the column (x = a), lifted from t = 0 at this speed
    /// in units of √(g·a) (a kinematic body); `None` releases the column at once.
    pub gate: Option<f32>,
}

impl Setup {
    /// The validation case's setup: eddy's default no-slip walls, released at once.
    pub fn case(dfsph: bool, columns: f32) -> Self {
        Self { dfsph, columns, no_slip: true, gate: None }
    }

    /// The column width a (m).
    pub fn a(&self) -> f32 {
        if self.dfsph {
            EXPERIMENT_A
        } else {
            1.0
        }
    }
}

/// One run's surge front.
pub struct Front {
    /// Fluid particles.
    pub particles: usize,
    /// (T, Z) every 0.02 in T up to 3.2, the front of liquid ([`surge_front`]).
    pub series: Vec<(f64, f64)>,
    /// The same with the front the largest x of any fluid particle (spray included), plus half
    /// a spacing.
    pub leading: Vec<(f64, f64)>,
    /// The flow at T = 2, drawn, when asked for.
    pub frame: Option<eddy_render::Image>,
}

/// Runs the dam break of `setup` to T = 3.2; draws the flow at T = 2 if `draw`.
pub fn simulate(setup: Setup, draw: bool) -> Result<Front, ValidateError> {
    // DFSPH runs the experiment itself: Martin & Moyce's a = 2.25 in with water's viscosity and
    // water's surface tension (CSF, which needs 2.5 spacings); the Müller solver runs the 1 m
    // column of the talk's scene (its sound speed and artificial viscosity would drown a 2.6 Pa
    // capillary pressure).
    let a = setup.a();
    let dx = a / setup.columns;
    // The tank 5a × 3a; with a gate as much taller as the gate rises by T = 3.2
    // (t = 3.2·√(a/2g): 2.3·c·a at c·√(g·a)).
    let top = 3.0 * a + setup.gate.map_or(0.0, |c| 2.3 * c * a);
    let mut scene = Scene::<Vec2>::new(Vec2::ZERO, Vec2::new(5.0 * a, top), dx, (Vec2::ZERO, Vec2::new(a, 2.0 * a)));
    if let Some(c) = setup.gate {
        let shape = Shape::Box { lo: Vec2::new(a, 0.0), hi: Vec2::new(a + 2.0 * dx, 2.0 * a + 2.0 * dx) };
        let mut gate = Body::new(shape, 1.0);
        gate.kinematic = true;
        gate.velocity = Vec2::new(0.0, c * (scene.gravity.length() * a).sqrt());
        scene.bodies.push(gate);
    }
    if setup.dfsph {
        scene.solver = Solver::Dfsph(Default::default());
        scene.support_ratio = CSF_MIN_SUPPORT_RATIO;
        scene.forces.surface_tension =
            Some(SurfaceTensionOptions { sigma: WATER_SIGMA, model: SurfaceTensionModel::Csf, adhesion: 0.0 });
    }
    scene.forces.viscosity_model = if setup.no_slip { ViscosityModel::Morris1997 } else { ViscosityModel::Muller2003 };
    let mut world = scene.build()?;
    let g = world.gravity.length() as f64;
    let scale = (2.0 * g / a as f64).sqrt();
    let leading_edge = |world: &eddy::World<Vec2>| {
        let x = world.fluid.position.iter().map(|p| p.x).fold(f32::NEG_INFINITY, f32::max);
        (x + 0.5 * world.params.spacing) as f64 / a as f64
    };
    let mut series = vec![(0.0, surge_front(&world) as f64 / a as f64)];
    let mut leading = vec![(0.0, leading_edge(&world))];
    let mut frame = None;
    let frame_at = 2.0;
    let (end, step) = (3.2, 0.02);
    let mut next = step;
    while next <= end + 1e-9 {
        world.run_until(next / scale)?;
        let t = world.time * scale;
        series.push((t, surge_front(&world) as f64 / a as f64));
        leading.push((t, leading_edge(&world)));
        if draw && frame.is_none() && t >= frame_at {
            frame = Some(draw_flow(&world, a, g));
        }
        next += step;
    }
    Ok(Front { particles: world.fluid.len(), series, leading, frame })
}

/// The flow drawn coloured by speed, in the tank 5a × 3a.
fn draw_flow(world: &eddy::World<Vec2>, a: f32, g: f64) -> eddy_render::Image {
    let frame = ParticleFrame::from_fluid(&world.fluid, world.time);
    let geometry = eddy_render::Geometry {
        lo: [0.0; 3],
        hi: [5.0 * a, 3.0 * a, 0.0],
        spacing: world.params.spacing,
        support_radius: world.params.support_radius,
        mass: world.params.mass,
        solids: world.boundary.position.iter().map(|p| p.to_xyz()).collect(),
        bodies: Vec::new(),
        emitters: Vec::new(),
        open: [[false; 2]; 3],
    };
    let style = eddy_render::FrameStyle {
        width: 800,
        color_by: eddy_render::ColorBy::Speed,
        range: (0.0, (2.0 * g * 2.0 * a as f64).sqrt() as f32),
        surface: false,
        legend: true,
        surface_options: eddy::surface::SurfaceOptions::default(),
    };
    eddy_render::render(&frame, &geometry, &style)
}

/// A (T, Z) series.
type FrontSeries = Vec<(f64, f64)>;

/// The experiments: Martin & Moyce's Table 2 (T ≤ 3) and Koshizuka & Oka's.
fn experiments() -> (FrontSeries, FrontSeries) {
    let mm = read_csv(MARTIN_MOYCE, (0, 1), |_| true).into_iter().filter(|&(t, _)| t <= 3.0).collect();
    let ko = read_csv(KOSHIZUKA_OKA, (1, 2), |f| f.first() == Some(&"experiment"));
    (mm, ko)
}

/// The mean deviation from Martin & Moyce before T = 1.5, where the release shows.
fn early_mean(front: &[(f64, f64)]) -> f64 {
    let (mm, _) = experiments();
    let early: Vec<(f64, f64)> = mm.into_iter().filter(|&(t, _)| t < 1.5).collect();
    deviations(front, &early, 0.0).0
}

/// The worse of the two experiments' mean deviations of `front`, read at T − `shift`.
fn worse_mean(front: &[(f64, f64)], shift: f64) -> f64 {
    let (mm, ko) = experiments();
    deviations(front, &mm, shift).0.max(deviations(front, &ko, shift).0)
}

/// Runs the case with the Müller solver.
pub fn run(settings: &Settings) -> Result<Outcome, ValidateError> {
    run_with(settings, false)
}

/// Runs the case with DFSPH.
pub fn run_dfsph(settings: &Settings) -> Result<Outcome, ValidateError> {
    run_with(settings, true)
}

fn run_with(settings: &Settings, dfsph: bool) -> Result<Outcome, ValidateError> {
    let name = if dfsph { "dam-break-dfsph" } else { "dam-break" };
    let columns = if settings.quick { 20.0 } else { 80.0 };
    let run = simulate(Setup::case(dfsph, columns), true)?;
    let (n, simulated) = (run.particles, run.series);
    let (mm, ko) = experiments();
    let (mm_mean, mm_max) = deviations(&simulated, &mm, 0.0);
    let (mm_shifted, _) = deviations(&simulated, &mm, GATE_SHIFT);
    let (ko_mean, ko_max) = deviations(&simulated, &ko, 0.0);
    let (ko_shifted, _) = deviations(&simulated, &ko, GATE_SHIFT);
    let shifted: Vec<(f64, f64)> = simulated.iter().map(|&(t, z)| (t + GATE_SHIFT, z)).collect();
    let plot_path = output(settings, &format!("{name}.png"))?;
    Plot {
        title: format!(
            "Dam break n² = 2{}: surge front ({n} particles, a/dx = {columns})",
            if dfsph { ", DFSPH" } else { "" }
        ),
        x_label: "T = t √(2g/a)".into(),
        y_label: "Z = z / a".into(),
        series: vec![
            Series::new("eddy", simulated.clone(), Style::Line),
            Series::new(format!("eddy, shifted by {GATE_SHIFT} (gate release)"), shifted, Style::Line),
            Series::new("Martin & Moyce 1952, Table 2", mm.clone(), Style::Markers),
            Series::new("Koshizuka & Oka 1996, experiment", ko.clone(), Style::LineMarkers),
        ],
        log_log: false,
    }
    .write_png(&plot_path)?;
    let mut files = vec![plot_path];
    if let Some(image) = run.frame {
        let path = output(settings, &format!("{name}_frame.png"))?;
        eddy::io::write_atomic(&path, |w| image.write_png(w))
            .map_err(|e| ValidateError::Io(format!("writing {}: {e}", path.display())))?;
        files.push(path);
    }
    let measure = mm_mean.max(ko_mean);
    Ok(Outcome {
        case: name,
        solver: if dfsph { "dfsph" } else { "muller2003" },
        measure_name: "front mean deviation (worse of MM, K&O)".into(),
        measure,
        tolerance: TOLERANCE,
        figures: vec![
            Figure { name: "particles".into(), value: n.to_string() },
            Figure {
                name: "Martin & Moyce mean/max".into(),
                value: format!("{:.1} % / {:.1} %", mm_mean * 100.0, mm_max * 100.0),
            },
            Figure {
                name: "Koshizuka & Oka mean/max".into(),
                value: format!("{:.1} % / {:.1} %", ko_mean * 100.0, ko_max * 100.0),
            },
            Figure {
                name: format!("with the {GATE_SHIFT} gate shift: MM/K&O mean"),
                value: format!("{:.1} % / {:.1} %", mm_shifted * 100.0, ko_shifted * 100.0),
            },
        ],
        passed: measure <= TOLERANCE,
        files,
    })
}

/// The mean over Martin & Moyce's times of |Z_fine − Z_coarse| / Z_fine: how much the front
/// moved from one resolution to the next.
pub fn change(coarse: &[(f64, f64)], fine: &[(f64, f64)]) -> f64 {
    let (mm, _) = experiments();
    let d: Vec<f64> = mm
        .iter()
        .map(|&(t, _)| {
            let z = interpolate(fine, t);
            (z - interpolate(coarse, t)).abs() / z
        })
        .collect();
    d.iter().sum::<f64>() / d.len().max(1) as f64
}

/// The Müller solver's case at three resolutions.
pub fn convergence(settings: &Settings) -> Result<Outcome, ValidateError> {
    convergence_with(settings, false)
}

/// DFSPH's case at three resolutions.
pub fn convergence_dfsph(settings: &Settings) -> Result<Outcome, ValidateError> {
    convergence_with(settings, true)
}

fn convergence_with(settings: &Settings, dfsph: bool) -> Result<Outcome, ValidateError> {
    let name = if dfsph { "dam-break-dfsph-convergence" } else { "dam-break-convergence" };
    let resolutions: [f32; 3] = if settings.quick { [10.0, 20.0, 40.0] } else { [40.0, 80.0, 160.0] };
    let runs: Vec<Front> =
        resolutions.iter().map(|&c| simulate(Setup::case(dfsph, c), false)).collect::<Result<_, _>>()?;
    // The walls' share: the middle resolution with the other slip condition.
    let middle = Setup::case(dfsph, resolutions[1]);
    let other_slip = simulate(Setup { no_slip: !middle.no_slip, ..middle }, false)?;
    // The release's share: the column held by a gate lifted at GATE_SPEED.
    let gated = simulate(Setup { gate: Some(GATE_SPEED), ..middle }, false)?;
    let changes = [change(&runs[0].series, &runs[1].series), change(&runs[1].series, &runs[2].series)];
    let order = (changes[0] / changes[1]).log2();
    let finest = &runs[2];
    let (mm, ko) = experiments();
    let plot_path = output(settings, &format!("{name}.png"))?;
    let mut series: Vec<Series> = runs
        .iter()
        .zip(resolutions)
        .map(|(r, c)| {
            Series::new(format!("eddy, a/dx = {c} ({} particles)", r.particles), r.series.clone(), Style::Line)
        })
        .collect();
    series.push(Series::new(
        format!("eddy, a/dx = {}, a gate lifted at {GATE_SPEED}·√(g·a)", resolutions[1]),
        gated.series.clone(),
        Style::Line,
    ));
    series.push(Series::new("Martin & Moyce 1952, Table 2", mm, Style::Markers));
    series.push(Series::new("Koshizuka & Oka 1996, experiment", ko, Style::LineMarkers));
    Plot {
        title: format!("Dam break n² = 2{}: the surge front at three resolutions", if dfsph { ", DFSPH" } else { "" }),
        x_label: "T = t √(2g/a)".into(),
        y_label: "Z = z / a".into(),
        series,
        log_log: false,
    }
    .write_png(&plot_path)?;
    let tolerance = if settings.quick { CONVERGENCE_TOLERANCE.1 } else { CONVERGENCE_TOLERANCE.0 };
    let percent = |x: f64| format!("{:.1} %", x * 100.0);
    Ok(Outcome {
        case: name,
        solver: if dfsph { "dfsph" } else { "muller2003" },
        measure_name: "front's mean change between the two finest".into(),
        measure: changes[1],
        tolerance,
        figures: vec![
            Figure {
                name: "deviation (worse of MM, K&O)".into(),
                value: runs
                    .iter()
                    .zip(resolutions)
                    .map(|(r, c)| format!("{} at a/dx = {c}", percent(worse_mean(&r.series, 0.0))))
                    .collect::<Vec<_>>()
                    .join(", "),
            },
            Figure {
                name: "changes".into(),
                value: format!("{}, {} (order {order:.2})", percent(changes[0]), percent(changes[1])),
            },
            Figure {
                name: format!("finest with the {GATE_SHIFT} gate shift"),
                value: percent(worse_mean(&finest.series, GATE_SHIFT)),
            },
            Figure { name: "finest, front of any particle".into(), value: percent(worse_mean(&finest.leading, 0.0)) },
            Figure {
                name: format!(
                    "a/dx = {}, {} walls",
                    resolutions[1],
                    if middle.no_slip { "free-slip" } else { "no-slip" }
                ),
                value: format!(
                    "{} (the case's {})",
                    percent(worse_mean(&other_slip.series, 0.0)),
                    percent(worse_mean(&runs[1].series, 0.0))
                ),
            },
            Figure {
                name: format!("a/dx = {}, a gate lifted at {GATE_SPEED}·√(g·a)", resolutions[1]),
                value: format!(
                    "{} ({} before T = 1.5, the case's {})",
                    percent(worse_mean(&gated.series, 0.0)),
                    percent(early_mean(&gated.series)),
                    percent(early_mean(&runs[1].series))
                ),
            },
        ],
        passed: changes[1] <= tolerance,
        files: vec![plot_path],
    })
}
