//! Impact pressure on a wall: a dam break's first impact on the far wall against Buchner
//! (2002; 2D) and Lobovský et al. (2014; 3D), and the pressure sensors and first-impact
//! measures the SPHERIC Test 2 case shares ([`crate::spheric2`]).
//!
//! Both experiments release a column 2H long and H high at one end of a tank 5.366 H long
//! (Buchner: 3H high, 2D; Lobovský: H = 0.3 m, H/2 wide and, as PySPH's example of it, 1.5 H
//! high (a lid far above the first impact), the column as wide as
//! the tank) and measure the pressure on the far wall: Buchner at 0.2 H (two independent
//! digitisations, PySPH's and jax-sph's), Lobovský at 3, 30 and 80 mm. Buchner's H is not in
//! the sources; the case runs H = 0.6 m (Colagrossi & Landrini 2003's tank of 3.22 m), the
//! comparison being in t* = t √(g/H) and p* = p/(ρ0 g H), in which an inviscid dam break does
//! not depend on H.
//!
//! A sensor reads [`pressure_at`](eddy::measure::pressure_at) (the Shepard average of the
//! fluid's pressure around its point on the wall's face), averaged over [`SENSOR_INTERVAL`]
//! weighted by the steps' lengths (`spheric2`'s documentation says why). The first impact ([`first_impact`]) arrives
//! where p* first reaches a quarter of the measured first peak and peaks at the largest
//! reading within [`PEAK_WINDOW`] after that; the mean over the window (the impulse over its
//! length) is reported beside them. The full run checks the lowest sensor's (the first the
//! water reaches; the others are reported) arrival within 5 % and peak within 25 % (the
//! issue's aims) against each digitisation, the quick run the arrival within 25 % and the mean
//! within 50 % (as SPHERIC Test 2's quick run); Buchner's quick run takes the run of median
//! arrival among three spacings (`QUICK_PER_HEIGHT`).

use eddy::glam::{Vec2, Vec3A};
use eddy::measure::pressures_at;
use eddy::{Scene, Solver, Vector, World};

use crate::plot::{Plot, Series, Style};
use crate::{interpolate, output, read_csv, Figure, Outcome, Settings, ValidateError};

const BUCHNER_PYSPH: &str = include_str!("../data/buchner_2002_pressure_P1_pysph.csv");
const BUCHNER_JAXSPH: &str = include_str!("../data/buchner_2002_pressure_P1_jaxsph.csv");
const LOBOVSKY: &str = include_str!("../data/lobovsky_2014_H300_pressure.csv");

/// The first impact is looked for within this t* after its arrival.
pub const PEAK_WINDOW: f64 = 0.5;
/// The pressure readings are averaged over 5 ms.
pub const SENSOR_INTERVAL: f64 = 5e-3;

/// Pressure sensors at fixed points: each reading the mean of
/// [`pressure_at`](eddy::measure::pressure_at) over [`SENSOR_INTERVAL`], weighted by the
/// steps' lengths, as (t*, p*); one pass over the fluid a step for all of them.
pub struct Sensors<V: Vector> {
    points: Vec<V>,
    /// The step's readings (Pa).
    readings: Vec<f32>,
    sums: Vec<f64>,
    time: f64,
    end: f64,
    /// √(g/H): t* per second.
    scale: f64,
    /// ρ0 g H.
    rho_g_h: f64,
    /// Per sensor, (t*, p*) every [`SENSOR_INTERVAL`].
    pub series: Vec<Vec<(f64, f64)>>,
}

impl<V: Vector> Sensors<V> {
    /// Sensors at `points` in `world`, scaled by the column's height `height` (m).
    pub fn new(points: Vec<V>, world: &World<V>, height: f64) -> Self {
        let g = world.gravity.length() as f64;
        let n = points.len();
        Self {
            points,
            readings: vec![0.0; n],
            sums: vec![0.0; n],
            time: 0.0,
            end: world.time + SENSOR_INTERVAL,
            scale: (g / height).sqrt(),
            rho_g_h: world.params.rest_density as f64 * g * height,
            series: vec![Vec::new(); n],
        }
    }

    /// Adds the readings after a step of `dt` s.
    pub fn record(&mut self, world: &World<V>, dt: f64) {
        pressures_at(world, &self.points, &mut self.readings);
        for (sum, &p) in self.sums.iter_mut().zip(&self.readings) {
            *sum += dt * p as f64;
        }
        self.time += dt;
        if world.time >= self.end {
            let mid = world.time - 0.5 * self.time;
            for (series, sum) in self.series.iter_mut().zip(&mut self.sums) {
                series.push((mid * self.scale, *sum / self.time / self.rho_g_h));
                *sum = 0.0;
            }
            self.time = 0.0;
            self.end += SENSOR_INTERVAL;
        }
    }
}

/// The first impact of a (t*, p*) series.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Impact {
    /// Where p* first reaches the arrival level (interpolated).
    pub arrival: f64,
    /// The largest p* within [`PEAK_WINDOW`] after the arrival.
    pub peak: f64,
    /// The mean p* over that window (the impact's impulse over the window's length), the
    /// series read as a polyline.
    pub mean: f64,
}

/// The first impact of a (t*, p*) series sorted by time, arriving where p* first reaches
/// `level`; `None` if it never does.
pub fn first_impact(series: &[(f64, f64)], level: f64) -> Option<Impact> {
    let k = series.iter().position(|p| p.1 >= level)?;
    let arrival = match k {
        0 => series[0].0,
        _ => {
            let ((t0, p0), (t1, p1)) = (series[k - 1], series[k]);
            t0 + (t1 - t0) * (level - p0) / (p1 - p0)
        }
    };
    let end = arrival + PEAK_WINDOW;
    let peak = series.iter().filter(|p| p.0 >= arrival && p.0 <= end).map(|p| p.1).fold(level, f64::max);
    // The trapezoid rule on the polyline, at the series' own points and the window's ends.
    let mut points: Vec<(f64, f64)> = vec![(arrival, interpolate(series, arrival))];
    points.extend(series.iter().filter(|p| p.0 > arrival && p.0 < end));
    points.push((end, interpolate(series, end)));
    let integral: f64 = points.windows(2).map(|w| 0.5 * (w[0].1 + w[1].1) * (w[1].0 - w[0].0)).sum();
    Some(Impact { arrival, peak, mean: integral / PEAK_WINDOW })
}

/// A quarter of a measured series' first peak: the largest p* within [`PEAK_WINDOW`] after it
/// first reaches 0.2, above what the sensors read before the water arrives (PySPH's Buchner
/// digitisation has points up to 0.16 then).
pub fn arrival_level(measured: &[(f64, f64)]) -> f64 {
    0.25 * first_impact(measured, 0.2).map_or(f64::NAN, |i| i.peak)
}

/// A measured (t*, p*) series from `text`'s (t*, p*) columns, the rows `keep` keeps, sorted by
/// time (digitised points are not all in order).
pub(crate) fn measured(text: &str, columns: (usize, usize), keep: impl Fn(&[&str]) -> bool) -> Vec<(f64, f64)> {
    let mut points = read_csv(text, columns, keep);
    points.sort_by(|a, b| a.0.total_cmp(&b.0));
    points
}

/// Buchner's sensor: PySPH's and jax-sph's digitisations.
pub fn buchner_measured() -> [Vec<(f64, f64)>; 2] {
    [measured(BUCHNER_PYSPH, (0, 1), |_| true), measured(BUCHNER_JAXSPH, (0, 1), |_| true)]
}

/// Lobovský's sensors at 3, 30 and 80 mm.
pub fn lobovsky_measured() -> [Vec<(f64, f64)>; 3] {
    ["P1_", "P3_", "P4_"].map(|name| measured(LOBOVSKY, (1, 2), |f| f.first().is_some_and(|s| s.starts_with(name))))
}

/// Buchner's H (m; see the module's documentation).
pub const BUCHNER_H: f32 = 0.6;
/// Lobovský's H (m).
pub const LOBOVSKY_H: f32 = 0.3;
/// The tank's length over H, both experiments.
const TANK: f32 = 5.366;
/// Lobovský's sensors' heights (m).
pub const LOBOVSKY_SENSORS: [f32; 3] = [0.003, 0.03, 0.08];
/// Both runs end at this t* (the data's span).
const END: f64 = 7.0;

/// Each sensor's (t*, p*) series, and the run's fluid particles.
pub type Readings = (Vec<Vec<(f64, f64)>>, usize);

/// Runs a dam break `scene` (column height `height`) until t* = [`END`], reading `sensors`.
fn simulate<V: Vector>(scene: Scene<V>, height: f32, sensors: Vec<V>) -> Result<Readings, ValidateError> {
    let mut world = scene.build()?;
    let mut s = Sensors::new(sensors, &world, height as f64);
    let end = END / s.scale;
    while world.time < end {
        let dt = world.step()?.dt as f64;
        s.record(&world, dt);
    }
    Ok((s.series, world.fluid.len()))
}

/// Buchner's 2D dam break at `per_height` spacings over H under `solver`: the sensor's series.
pub fn buchner(solver: Solver, per_height: f32) -> Result<Readings, ValidateError> {
    let h = BUCHNER_H;
    let mut scene = Scene::<Vec2>::new(
        Vec2::ZERO,
        Vec2::new(TANK * h, 3.0 * h),
        h / per_height,
        (Vec2::ZERO, Vec2::new(2.0 * h, h)),
    );
    scene.solver = solver;
    simulate(scene, h, vec![Vec2::new(TANK * h, 0.2 * h)])
}

/// Lobovský's 3D dam break at `per_height` spacings over H under `solver`: the sensors'
/// series, on the far wall's middle line.
pub fn lobovsky(solver: Solver, per_height: f32) -> Result<Readings, ValidateError> {
    let h = LOBOVSKY_H;
    let mut scene = Scene::<Vec3A>::new(
        Vec3A::ZERO,
        Vec3A::new(TANK * h, 1.5 * h, 0.5 * h),
        h / per_height,
        (Vec3A::ZERO, Vec3A::new(2.0 * h, h, 0.5 * h)),
    );
    scene.solver = solver;
    let sensors = LOBOVSKY_SENSORS.iter().map(|&y| Vec3A::new(TANK * h, y, 0.25 * h)).collect();
    simulate(scene, h, sensors)
}

/// The full run's tolerances: arrival, peak (the aims).
const FULL: (f64, f64) = (0.05, 0.25);
/// The quick run's: arrival, mean over the window.
const QUICK: (f64, f64) = (0.25, 0.5);

/// Runs `buchner` under WCSPH.
pub fn run_buchner(settings: &Settings) -> Result<Outcome, ValidateError> {
    buchner_case(settings, "buchner", Solver::Wcsph(Default::default()))
}

/// Runs `buchner` under DFSPH.
pub fn run_buchner_dfsph(settings: &Settings) -> Result<Outcome, ValidateError> {
    buchner_case(settings, "buchner-dfsph", Solver::Dfsph(Default::default()))
}

/// Runs `lobovsky` under WCSPH.
pub fn run_lobovsky(settings: &Settings) -> Result<Outcome, ValidateError> {
    lobovsky_case(settings, "lobovsky", Solver::Wcsph(Default::default()))
}

/// Runs `lobovsky` under DFSPH.
pub fn run_lobovsky_dfsph(settings: &Settings) -> Result<Outcome, ValidateError> {
    lobovsky_case(settings, "lobovsky-dfsph", Solver::Dfsph(Default::default()))
}

/// The quick run's spacings: at H/20 the sensor's support holds a particle or two, so the
/// first impact's arrival swings between spacings a few percent apart (VALIDATION.md has the
/// spread), and the quick run judges the run of median arrival among three.
const QUICK_PER_HEIGHT: [f32; 3] = [19.0, 20.0, 21.0];

fn buchner_case(settings: &Settings, case: &'static str, solver: Solver) -> Result<Outcome, ValidateError> {
    let [pysph, jaxsph] = buchner_measured();
    let (per_height, (series, particles)) = if settings.quick {
        let level = arrival_level(&pysph);
        let mut runs = Vec::new();
        for per_height in QUICK_PER_HEIGHT {
            let run = buchner(solver, per_height)?;
            let arrival = first_impact(&run.0[0], level).map_or(f64::INFINITY, |i| i.arrival);
            runs.push((arrival, per_height, run));
        }
        runs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (_, per_height, run) = runs.swap_remove(1);
        (per_height, run)
    } else {
        (80.0, buchner(solver, 80.0)?)
    };
    let sensors = [Sensor {
        name: "wall, 0.2 H",
        checked: true,
        simulated: series.into_iter().next().expect("one sensor"),
        measured: vec![("Buchner 2002 (PySPH's digitisation)", pysph), ("Buchner 2002 (jax-sph's)", jaxsph)],
    }];
    let title = format!("Buchner 2002, 2D dam break, H/dx = {per_height}");
    judge(settings, case, solver, &title, particles, &sensors)
}

fn lobovsky_case(settings: &Settings, case: &'static str, solver: Solver) -> Result<Outcome, ValidateError> {
    let per_height = if settings.quick { 20.0 } else { 40.0 };
    let (series, particles) = lobovsky(solver, per_height)?;
    let measured = lobovsky_measured();
    let sensors: Vec<Sensor> = ["wall, 3 mm", "wall, 30 mm", "wall, 80 mm"]
        .iter()
        .zip(series)
        .zip(measured)
        .enumerate()
        .map(|(k, ((name, simulated), m))| Sensor {
            name,
            checked: k == 0,
            simulated,
            measured: vec![("Lobovský et al. 2014", m)],
        })
        .collect();
    let title = format!("Lobovský et al. 2014, 3D dam break H = 0.3 m, H/dx = {per_height}");
    judge(settings, case, solver, &title, particles, &sensors)
}

/// One sensor of a case: its simulated series and the measured ones (name, series), and
/// whether its first impact is checked (the lowest sensor's, which the water reaches first;
/// the others are reported).
struct Sensor {
    name: &'static str,
    checked: bool,
    simulated: Vec<(f64, f64)>,
    measured: Vec<(&'static str, Vec<(f64, f64)>)>,
}

/// Checks each sensor's first impact against each measured series and plots them.
fn judge(
    settings: &Settings,
    case: &'static str,
    solver: Solver,
    title: &str,
    particles: usize,
    sensors: &[Sensor],
) -> Result<Outcome, ValidateError> {
    let (solver_name, label) = crate::solver_names(&solver);
    let (arrival_tolerance, second_tolerance) = if settings.quick { QUICK } else { FULL };
    let second_name = if settings.quick { "mean" } else { "peak" };
    let (mut worst_arrival, mut worst_second) = (0.0f64, 0.0f64);
    let mut figures = vec![Figure { name: "particles".into(), value: format!("{particles}") }];
    let mut plots = Vec::new();
    for sensor in sensors {
        let mut series = vec![Series::new(format!("eddy, {label}, 5 ms means"), sensor.simulated.clone(), Style::Line)];
        for (source, measured) in &sensor.measured {
            let level = arrival_level(measured);
            let expected = first_impact(measured, level).expect("a measured first peak reaches its quarter");
            let (arrival, second, text) = match first_impact(&sensor.simulated, level) {
                Some(i) => {
                    let (s, e) = if settings.quick { (i.mean, expected.mean) } else { (i.peak, expected.peak) };
                    (
                        (i.arrival / expected.arrival - 1.0).abs(),
                        (s / e - 1.0).abs(),
                        format!(
                            "arrival t* {:.3} ({:+.1} %), peak p* {:.2} ({:+.0} %), mean {:.2} ({:+.0} %)",
                            i.arrival,
                            100.0 * (i.arrival / expected.arrival - 1.0),
                            i.peak,
                            100.0 * (i.peak / expected.peak - 1.0),
                            i.mean,
                            100.0 * (i.mean / expected.mean - 1.0)
                        ),
                    )
                }
                None => (f64::INFINITY, f64::INFINITY, "no impact".into()),
            };
            if sensor.checked {
                worst_arrival = worst_arrival.max(arrival);
                worst_second = worst_second.max(second);
            }
            figures.push(Figure {
                name: format!("{}{} against {source}", sensor.name, if sensor.checked { " (checked)" } else { "" }),
                value: format!(
                    "{text}; experiment t* {:.3}, peak {:.2}, mean {:.2}",
                    expected.arrival, expected.peak, expected.mean
                ),
            });
            series.push(Series::new(*source, measured.clone(), Style::LineMarkers));
        }
        plots.push(Plot {
            title: format!("{title}: sensor on the {}", sensor.name),
            x_label: "t* = t √(g/H)".into(),
            y_label: "p* = p / (ρ0 g H)".into(),
            series,
            log_log: false,
        });
    }
    figures.push(Figure {
        name: format!("worst {second_name} error"),
        value: format!("{:.1} % (tolerance {:.0} %)", 100.0 * worst_second, 100.0 * second_tolerance),
    });
    let path = output(settings, &format!("{case}.png"))?;
    crate::plot::write_grid(&plots, plots.len().min(3), &path)?;
    Ok(Outcome {
        case,
        solver: solver_name,
        measure_name: "first-impact arrival error".into(),
        measure: worst_arrival,
        tolerance: arrival_tolerance,
        figures,
        passed: worst_arrival <= arrival_tolerance && worst_second <= second_tolerance,
        files: vec![path],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The first impact of a ramp from 0 at t* = 1 to 2 at t* = 2, flat after it: arrival
    /// where it reaches 0.5 (t* = 1.25), the largest sample within the window (1.4 at t* = 1.7),
    /// the window's mean by the trapezoid rule ((0.5 + 1.5)/2); a series that stays low has none.
    #[test]
    fn the_first_impact_of_a_ramp() {
        let ramp: Vec<(f64, f64)> =
            (0..=40).map(|k| k as f64 * 0.1).map(|t| (t, (2.0 * (t - 1.0)).clamp(0.0, 2.0))).collect();
        let i = first_impact(&ramp, 0.5).unwrap();
        assert!((i.arrival - 1.25).abs() < 1e-9, "{i:?}");
        assert!((i.peak - 1.4).abs() < 1e-9, "{i:?}");
        assert!((i.mean - 1.0).abs() < 1e-9, "{i:?}");
        assert!(first_impact(&[(0.0, 0.1), (1.0, 0.4)], 0.5).is_none());
    }

    /// The measured first impacts: Buchner's at t* ≈ 2.5–2.6 in both digitisations, peaking
    /// near 0.69 before the larger second impact at t* ≈ 5.8; Lobovský's lowest sensor at
    /// t* ≈ 2.43 peaking at 2.84.
    #[test]
    fn the_measured_first_impacts() {
        for m in buchner_measured() {
            let i = first_impact(&m, arrival_level(&m)).unwrap();
            assert!(i.arrival > 2.4 && i.arrival < 2.65 && i.peak > 0.6 && i.peak < 0.8, "{i:?}");
        }
        let l = lobovsky_measured();
        let i = first_impact(&l[0], arrival_level(&l[0])).unwrap();
        assert!((i.arrival - 2.43).abs() < 0.02 && (i.peak - 2.843).abs() < 1e-9, "{i:?}");
    }
}
