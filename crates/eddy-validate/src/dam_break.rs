//! The dam break with n² = 2: a water column a wide and 2a high collapses onto a dry floor; the
//! surge front Z = z/a against T = t·√(2g/a), compared with Martin & Moyce (1952, Table 2) and
//! Koshizuka & Oka (1996, experiment), both copied into `data/` with their sources. The
//! front is the largest x reached by liquid (a particle at ≥ 60 % of ρ0, so spray droplets
//! ahead of it do not count) plus half a spacing. Lethe's gate-release shift (the experiment's
//! gate takes time to open: compare the experiment at T with the simulation at T − 0.175) is
//! reported beside the plain comparison; the tolerance applies to the plain one.
//!
//! The Müller solver runs a 1 m column (the talk's scene); DFSPH runs the experiment's own
//! column, a = 2.25 in, with water's viscosity on no-slip walls and water's surface tension
//! (each step's share of the deviation: VALIDATION.md).

use eddy::glam::Vec2;
use eddy::io::particles::ParticleFrame;
use eddy::measure::surge_front;
use eddy::params::{Solver, SurfaceTensionModel, SurfaceTensionOptions, ViscosityModel, CSF_MIN_SUPPORT_RATIO};
use eddy::{Scene, Vector};

use crate::plot::{Plot, Series, Style};
use crate::{interpolate, output, read_csv, Figure, Outcome, Settings, ValidateError};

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
    // DFSPH runs the experiment itself: Martin & Moyce's a = 2.25 in with water's viscosity on
    // no-slip walls (Morris) and water's surface tension (CSF, which needs 2.5 spacings); the
    // Müller solver runs the 1 m column of the talk's scene (its sound speed and artificial
    // viscosity would drown a 2.6 Pa capillary pressure).
    let a = if dfsph { EXPERIMENT_A } else { 1.0f32 };
    let columns = if settings.quick { 20.0 } else { 80.0 };
    let mut scene =
        Scene::<Vec2>::new(Vec2::ZERO, Vec2::new(5.0 * a, 3.0 * a), a / columns, (Vec2::ZERO, Vec2::new(a, 2.0 * a)));
    if dfsph {
        scene.solver = Solver::Dfsph(Default::default());
        scene.support_ratio = CSF_MIN_SUPPORT_RATIO;
        scene.forces.surface_tension =
            Some(SurfaceTensionOptions { sigma: WATER_SIGMA, model: SurfaceTensionModel::Csf, adhesion: 0.0 });
        scene.forces.viscosity_model = ViscosityModel::Morris1997;
    }
    let mut world = scene.build()?;
    let n = world.fluid.len();
    let g = world.gravity.length() as f64;
    let scale = (2.0 * g / a as f64).sqrt();
    let mm: Vec<(f64, f64)> = read_csv(MARTIN_MOYCE, (0, 1), |_| true).into_iter().filter(|&(t, _)| t <= 3.0).collect();
    let ko = read_csv(KOSHIZUKA_OKA, (1, 2), |f| f.first() == Some(&"experiment"));
    let end = 3.2;
    let mut simulated = vec![(0.0, surge_front(&world) as f64 / a as f64)];
    let mut frame_written = None;
    let frame_at = 2.0;
    let step = 0.02;
    let mut next = step;
    while next <= end + 1e-9 {
        world.run_until(next / scale)?;
        simulated.push((world.time * scale, surge_front(&world) as f64 / a as f64));
        if frame_written.is_none() && world.time * scale >= frame_at {
            frame_written = Some(ParticleFrame::from_fluid(&world.fluid, world.time));
        }
        next += step;
    }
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
    if let Some(frame) = frame_written {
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
        let image = eddy_render::render(&frame, &geometry, &style);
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
