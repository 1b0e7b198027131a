//! SPHERIC Test 2 (MARIN; Kleefsman et al. 2005; Issa & Violeau 2006): a 3D dam break onto a
//! box obstacle, the `dam-break-obstacle-3d` preset's scene as it ships (tank 3.22 × 1 × 1 m,
//! column 1.228 m long and 0.55 m high against the far wall, the box 0.161 m on a side facing
//! it at x = 0.8245 m), compared with the experiment over its first seconds:
//!
//! - the water heights at the probes H1–H4 (x = 0.496, 0.992, 1.488 and 2.638 m, on the tank's
//!   middle line), read as a wave probe reads them ([`surface_level`]); the measure is the RMS
//!   difference from the experiment over the first 2 s over the column's height, for H2 and
//!   H4 (the issue's), H1 and H3 reported beside them;
//! - the pressures P1 and P3 on the box's face turned to the water (0.021 and 0.101 m above
//!   the floor, on the middle line), read as PySPH reads them for this case: the Shepard
//!   average of the fluid's pressure around the sensor point on the face
//!   ([`pressure_at`](eddy::measure::pressure_at)), which needs no pressure on the walls'
//!   particles (eddy's boundary particles carry none).
//!   The readings are averaged over 5 ms (0.02 t*, t* = t √(g/H)), weighted by the steps'
//!   lengths: a fifth of the measured first peak's width (about 0.1 t*), so the mean resolves
//!   it, and at least three steps of either solver at the full run's spacing. A step's
//!   pressure delivers the impulse that stops the water arriving at the face within that step
//!   (DFSPH's scales as 1/Δt; WCSPH's rings at the sound speed it was given), so a single
//!   step's value is not the sensor's reading; their mean over a window of several steps is.
//!   The first impact's arrival (p first at or above 0.5 ρ0 g H, a quarter of the measured peak)
//!   and its peak (the largest reading within 0.5 t* of the arrival) are checked for P1; the
//!   mean over that window (the impact's impulse) is reported beside them.
//!
//! The tolerances are the aims, set before the case was first run (VALIDATION.md
//! gives their sources): heights within 10 % RMS of the column height, the arrival within 5 %
//! of its time, the peak within 25 %.
//!
//! The scene's frame has y up and z across (z = y_source + 0.5); the experiment's data are
//! copied into `data/` with their sources.

use eddy::glam::Vec3A;
use eddy::measure::surface_level;
use eddy::scene::file::SceneFile;
use eddy::scene::presets::preset;
use eddy::{Scene, Solver, World};

use crate::impact::{first_impact, measured, Impact, Sensors, PEAK_WINDOW};
use crate::plot::{Plot, Series, Style};
use crate::{interpolate, output, read_csv, Figure, Outcome, Settings, ValidateError};

const HEIGHTS: &str = include_str!("../data/kleefsman_2005_marin_water_heights_H1_H4.csv");
const PRESSURES: &str = include_str!("../data/kleefsman_2005_marin_pressure_P1_P3.csv");

/// The column's height H (m).
pub const COLUMN: f64 = 0.55;

/// The probes' names and x (m), on the middle line z = 0.5 m.
pub const PROBES: [(&str, f32); 4] = [("H1", 0.496), ("H2", 0.992), ("H3", 1.488), ("H4", 2.638)];

/// The heights file's column of each probe of [`PROBES`] (its columns named H1–H4 are the
/// probes H3, H2, H1, H4: the data file's header says why).
const HEIGHT_COLUMNS: [usize; 4] = [3, 2, 1, 4];

/// The pressure sensors' names and heights (m) on the box's face x = 0.8245 m, z = 0.5 m.
pub const SENSORS: [(&str, f32); 2] = [("P1", 0.021), ("P3", 0.101)];

/// The face of the box turned to the water (m).
const FACE: f32 = 0.8245;

/// What a run is checked against (fractions); `None`: reported, not checked.
struct Tolerances {
    /// H2's and H4's RMS difference over the first 2 s, of the column's height.
    height: f64,
    /// P1's first impact's arrival, of the measured arrival time.
    arrival: f64,
    /// P1's first impact's peak, of the measured peak.
    peak: Option<f64>,
    /// P1's first impact's mean over the window, of the measured mean.
    mean: Option<f64>,
}

/// The full run's: the aims.
const FULL_TOLERANCES: Tolerances = Tolerances { height: 0.10, arrival: 0.05, peak: Some(0.25), mean: None };

/// The quick run's (0.04 m, 14 spacings over the column's height): the heights as the full
/// run's; the arrival within 25 % (its error falls with the spacing, VALIDATION.md); and
/// the impact's momentum, its mean pressure over the window, within 50 % — a coarse run's
/// peak is one step's jolt, not the sensor's reading.
const QUICK_TOLERANCES: Tolerances = Tolerances { height: 0.10, arrival: 0.25, peak: None, mean: Some(0.5) };

/// The first impact's arrival: where p* first reaches this.
const ARRIVAL_LEVEL: f64 = 0.5;
/// The heights are compared over the first 2 s.
const HEIGHT_WINDOW: f64 = 2.0;

/// A run of the case.
pub struct Spheric2 {
    /// Per probe, (t, height) every 10 ms (s, m).
    pub heights: [Vec<(f64, f64)>; 4],
    /// Per sensor, (t*, p*) every 5 ms, each the mean over those 5 ms.
    pub pressures: [Vec<(f64, f64)>; 2],
    /// Fluid particles.
    pub particles: usize,
}

/// The `dam-break-obstacle-3d` preset at spacing `dx` under `solver`.
pub fn scene(solver: Solver, dx: f32) -> Result<Scene<Vec3A>, ValidateError> {
    let preset = preset("dam-break-obstacle-3d").expect("the preset ships with eddy");
    let file = SceneFile::parse(preset.name, preset.text, &[])
        .map_err(|e| ValidateError::Io(format!("reading the preset: {e}")))?;
    let mut scene = file.scene::<Vec3A>().map_err(|e| ValidateError::Io(format!("the preset's scene: {e:?}")))?;
    scene.spacing = dx;
    scene.solver = solver;
    Ok(scene)
}

/// Runs the case at spacing `dx` under `solver` for `duration` s.
pub fn simulate(solver: Solver, dx: f32, duration: f64) -> Result<Spheric2, ValidateError> {
    let mut world = scene(solver, dx)?.build()?;
    let mut heights: [Vec<(f64, f64)>; 4] = Default::default();
    let read_heights = |world: &World<Vec3A>, heights: &mut [Vec<(f64, f64)>; 4]| {
        for (series, &(_, x)) in heights.iter_mut().zip(&PROBES) {
            series.push((world.time, surface_level(world, Vec3A::new(x, 0.0, 0.5)) as f64));
        }
    };
    read_heights(&world, &mut heights);
    let points = SENSORS.iter().map(|&(_, y)| Vec3A::new(FACE, y, 0.5)).collect();
    let mut sensors = Sensors::new(points, &world, COLUMN);
    let mut next_height = 0.01;
    while world.time < duration {
        let dt = world.step()?.dt as f64;
        sensors.record(&world, dt);
        if world.time >= next_height {
            read_heights(&world, &mut heights);
            next_height += 0.01;
        }
    }
    let pressures = sensors.series.try_into().expect("one series per sensor");
    Ok(Spheric2 { heights, pressures, particles: world.fluid.len() })
}

/// The experiment's heights at each probe of [`PROBES`]: (t, height) (s, m).
pub fn measured_heights() -> [Vec<(f64, f64)>; 4] {
    HEIGHT_COLUMNS.map(|c| read_csv(HEIGHTS, (0, c), |_| true))
}

/// The experiment's pressures at each sensor of [`SENSORS`]: (t*, p*), sorted by time.
pub fn measured_pressures() -> [Vec<(f64, f64)>; 2] {
    SENSORS.map(|(name, _)| measured(PRESSURES, (1, 2), |f| f.first().is_some_and(|s| s.starts_with(name))))
}

/// The RMS difference (m) of `simulated` from `measured` at the measured times up to `end`
/// (both (t, height), the simulation's interpolated).
pub fn rms_difference(simulated: &[(f64, f64)], measured: &[(f64, f64)], end: f64) -> f64 {
    let d: Vec<f64> = measured.iter().filter(|p| p.0 <= end).map(|&(t, h)| interpolate(simulated, t) - h).collect();
    (d.iter().map(|d| d * d).sum::<f64>() / d.len().max(1) as f64).sqrt()
}

/// Runs the case under WCSPH.
pub fn run(settings: &Settings) -> Result<Outcome, ValidateError> {
    run_with(settings, "spheric-2", Solver::Wcsph(Default::default()))
}

/// Runs the case under DFSPH.
pub fn run_dfsph(settings: &Settings) -> Result<Outcome, ValidateError> {
    run_with(settings, "spheric-2-dfsph", Solver::Dfsph(Default::default()))
}

/// (spacing, duration) of the quick and the full runs.
const QUICK: (f32, f64) = (0.04, 3.0);
const FULL: (f32, f64) = (0.02, 6.0);

fn run_with(settings: &Settings, case: &'static str, solver: Solver) -> Result<Outcome, ValidateError> {
    let (dx, duration) = if settings.quick { QUICK } else { FULL };
    let (solver_name, label) = crate::solver_names(&solver);
    let run = simulate(solver, dx, duration)?;
    let measured = measured_heights();
    let measured_p = measured_pressures();
    let rms: Vec<f64> = run
        .heights
        .iter()
        .zip(&measured)
        .map(|(s, m)| rms_difference(s, m, HEIGHT_WINDOW.min(duration)) / COLUMN)
        .collect();
    // NaN (a probe that read nothing) is a miss, not a value `max` would drop.
    let worst_height = if rms[1].is_nan() || rms[3].is_nan() { f64::NAN } else { rms[1].max(rms[3]) };
    let impacts: Vec<Option<Impact>> = run.pressures.iter().map(|s| first_impact(s, ARRIVAL_LEVEL)).collect();
    let expected: Vec<Impact> = measured_p
        .iter()
        .map(|m| first_impact(m, ARRIVAL_LEVEL).expect("the experiment's sensors see the impact"))
        .collect();
    let tolerances = if settings.quick { QUICK_TOLERANCES } else { FULL_TOLERANCES };
    let error =
        |f: fn(&Impact) -> f64| impacts[0].as_ref().map_or(f64::INFINITY, |i| (f(i) / f(&expected[0]) - 1.0).abs());
    let (arrival_error, peak_error, mean_error) = (error(|i| i.arrival), error(|i| i.peak), error(|i| i.mean));
    let within = |error: f64, tolerance: Option<f64>| tolerance.is_none_or(|t| error <= t);
    let passed = worst_height <= tolerances.height
        && arrival_error <= tolerances.arrival
        && within(peak_error, tolerances.peak)
        && within(mean_error, tolerances.mean);

    // The experiment's pressures are plotted over the run's span in t*.
    let end_star = run.pressures[0].last().map_or(0.0, |p| p.0);
    let mut plots: Vec<Plot> = PROBES
        .iter()
        .zip(&run.heights)
        .zip(&measured)
        .zip(&rms)
        .map(|((((name, x), s), m), rms)| Plot {
            title: format!("{name} (x = {x} m): water height, RMS {:.1} % of H", 100.0 * rms),
            x_label: "t (s)".into(),
            y_label: "height (m)".into(),
            series: vec![
                Series::new(format!("eddy, {label}"), s.clone(), Style::Line),
                Series::new(
                    "Kleefsman et al. 2005",
                    m.iter().filter(|p| p.0 <= duration).cloned().collect(),
                    Style::Line,
                ),
            ],
            log_log: false,
        })
        .collect();
    for ((((name, y), s), m), impact) in SENSORS.iter().zip(&run.pressures).zip(&measured_p).zip(&impacts) {
        let first =
            impact.map_or("no impact".into(), |i| format!("first impact t* {:.3}, peak p* {:.2}", i.arrival, i.peak));
        plots.push(Plot {
            title: format!("{name} (y = {y} m on the box's face): {first}"),
            x_label: "t* = t √(g/H)".into(),
            y_label: "p* = p / (ρ0 g H)".into(),
            series: vec![
                Series::new(format!("eddy, {label}, 5 ms means"), s.clone(), Style::Line),
                Series::new(
                    "Kleefsman et al. 2005",
                    m.iter().filter(|p| p.0 <= end_star).cloned().collect(),
                    Style::LineMarkers,
                ),
            ],
            log_log: false,
        });
    }
    let path = output(settings, &format!("{case}.png"))?;
    crate::plot::write_grid(&plots, 2, &path)?;

    let mut figures = vec![
        Figure { name: "spacing".into(), value: format!("{dx} m ({} particles, {duration} s)", run.particles) },
        Figure {
            name: "height RMS / H".into(),
            value: PROBES
                .iter()
                .zip(&rms)
                .map(|((n, _), r)| format!("{n} {:.1} %", 100.0 * r))
                .collect::<Vec<_>>()
                .join(", "),
        },
    ];
    for (((name, _), impact), e) in SENSORS.iter().zip(&impacts).zip(&expected) {
        figures.push(Figure {
            name: format!("{name} first impact"),
            value: match impact {
                Some(i) => format!(
                    "t* {:.3} (experiment {:.3}, {:+.1} %), peak p* {:.2} (experiment {:.2}, {:+.0} %), \
                     mean p* over {PEAK_WINDOW} t* {:.2} (experiment {:.2}, {:+.0} %)",
                    i.arrival,
                    e.arrival,
                    100.0 * (i.arrival / e.arrival - 1.0),
                    i.peak,
                    e.peak,
                    100.0 * (i.peak / e.peak - 1.0),
                    i.mean,
                    e.mean,
                    100.0 * (i.mean / e.mean - 1.0)
                ),
                None => "none".into(),
            },
        });
    }
    let checked = |name: &str, error: f64, tolerance: Option<f64>| match tolerance {
        Some(t) => format!("{name} {:.1} % (tolerance {:.0} %)", 100.0 * error, 100.0 * t),
        None => format!("{name} {:.1} % (not checked)", 100.0 * error),
    };
    figures.push(Figure {
        name: "P1 checks".into(),
        value: [
            checked("arrival", arrival_error, Some(tolerances.arrival)),
            checked("peak", peak_error, tolerances.peak),
            checked("mean", mean_error, tolerances.mean),
        ]
        .join(", "),
    });
    Ok(Outcome {
        case,
        solver: solver_name,
        measure_name: "worst of H2, H4 height RMS / H".into(),
        measure: worst_height,
        tolerance: tolerances.height,
        figures,
        passed,
        files: vec![path],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The experiment's files read as the probes and sensors they are: H4 starts inside the
    /// reservoir, H3 (nearest the column) wets first and H1 last; P1's first impact arrives at
    /// t* ≈ 1.67 with its measured peak of about 2.
    #[test]
    fn the_experiment_reads_probe_by_probe() {
        let h = measured_heights();
        let wets = |s: &[(f64, f64)]| s.iter().find(|p| p.1 > 0.02).unwrap().0;
        assert!((h[3][0].1 - 0.547).abs() < 0.01, "H4 starts at {}", h[3][0].1);
        assert!(
            wets(&h[2]) < wets(&h[1]) && wets(&h[1]) < wets(&h[0]),
            "{} {} {}",
            wets(&h[2]),
            wets(&h[1]),
            wets(&h[0])
        );
        assert!((wets(&h[2]) - 0.2).abs() < 0.03, "H3 wets at {}", wets(&h[2]));
        let p = measured_pressures();
        assert!(p.iter().all(|s| s.windows(2).all(|w| w[0].0 <= w[1].0)));
        let i = first_impact(&p[0], ARRIVAL_LEVEL).unwrap();
        assert!((i.arrival - 1.673).abs() < 0.005 && (i.peak - 2.022).abs() < 1e-9, "{i:?}");
    }

    /// The heights' RMS difference at the measured times up to the end.
    #[test]
    fn the_rms_difference_of_heights() {
        let measured = [(0.5, 0.0), (1.0, 2.0), (3.0, 5.0)];
        assert!((rms_difference(&[(0.0, 1.0), (2.0, 1.0)], &measured, 2.0) - 1.0).abs() < 1e-12);
    }
}
