//! Archimedes' floating box: a rigid box of density ρ_b = r·ρ0 (r = 0.3, 0.5, 0.8), 0.4 m wide
//! and 0.2 m high (twice as wide as high: upright is stable at every r), is set on the surface
//! of water 0.5 m deep in a 2D tank 1.2 m wide and let go as gravity ramps up over 2 s (longer
//! than the heave's period, so the box goes down to its draft without plunging past it and
//! taking water over its top). It sinks to the draft at which the water it displaces weighs
//! what it weighs,
//!
//! d = (ρ_b/ρ0)·height,
//!
//! and rocks about it while the waves it made die down. The draft is the depth of water above
//! the box's bottom between the walls and the box, by volume ([`depth_by_volume`]: at rest, the
//! hydrostatic pressure at the box's bottom over ρ0 g), averaged over a window at the end; the
//! fluid's vertical load on the box over its weight is averaged over the same window (the
//! defaults; the two-way coupling of `eddy::bodies`). The free-surface estimate's draft
//! ([`free_surface`] minus the bottom) is reported beside it. The full run (1/80 m; DFSPH's
//! 1/160 m) runs 10 s and averages the last 3 s, the quick one (1/40 m) 6 s and the last 2 s:
//! the heave dies down by about half a period (0.9 s). [`run`] is WCSPH's, [`run_dfsph`]
//! DFSPH's.

use eddy::bodies::Body;
use eddy::boundary::Shape;
use eddy::glam::{Vec2, Vec3A};
use eddy::measure::{depth_by_volume, free_surface};
use eddy::{Scene, Solver, Vector, World};

use crate::plot::{Plot, Series, Style};
use crate::{output, Figure, Outcome, Settings, ValidateError};

const TANK: f32 = 1.2;
const DEPTH: f32 = 0.5;
const WIDTH: f32 = 0.4;
const HEIGHT: f32 = 0.2;

/// The densities tried, as fractions of ρ0.
pub const RATIOS: [f32; 3] = [0.3, 0.5, 0.8];

/// One box's run.
pub struct Floating {
    /// ρ_b/ρ0.
    pub ratio: f32,
    /// (t, draft / expected draft), every 0.01 s.
    pub drafts: Vec<(f64, f64)>,
    /// The draft (by volume) averaged over the window, over the expected draft.
    pub mean_draft: f64,
    /// The free-surface estimate's draft averaged over the window, over the expected draft.
    pub surface_draft: f64,
    /// The fluid's vertical load averaged over the window, over the box's weight.
    pub load_over_weight: f64,
    /// The box's largest turn in the window (rad).
    pub turn: f64,
}

/// How long gravity ramps up (s).
const RAMP: f64 = 2.0;

/// Runs a box of `ratio` ρ0 at spacing `dx` under `solver` for `duration` s and averages over
/// the last `window` s.
pub fn float(solver: Solver, ratio: f32, dx: f32, duration: f64, window: f64) -> Result<Floating, ValidateError> {
    let left = 0.5 * (TANK - WIDTH);
    let right = left + WIDTH;
    let mut scene = Scene::<Vec2>::new(Vec2::ZERO, Vec2::new(TANK, 1.0), dx, (Vec2::ZERO, Vec2::new(TANK, DEPTH)));
    let lo = Vec2::new(left, DEPTH);
    scene.bodies.push(Body::new(Shape::Box { lo, hi: lo + Vec2::new(WIDTH, HEIGHT) }, ratio * 1000.0));
    scene.gravity_ramp = RAMP;
    scene.solver = solver;
    // The surface away from the walls' and the box's menisci.
    let ranges =
        [(Vec2::new(0.1, 0.0), Vec2::new(left - 0.1, 0.0)), (Vec2::new(right + 0.1, 0.0), Vec2::new(TANK - 0.1, 0.0))];
    observe(scene.build()?, ratio, HEIGHT, &ranges, duration, window)
}

/// The 3D box, twice as wide as high (upright is stable at every r), in a square tank.
const TANK_3D: f32 = 0.8;
const DEPTH_3D: f32 = 0.4;
const WIDTH_3D: f32 = 0.32;
const HEIGHT_3D: f32 = 0.16;

/// The 3D box of `ratio` ρ0, started at its draft in water 0.4 m deep (the fluid sampled
/// around it) as gravity ramps up over 0.3 s, at spacing `dx` under `solver` for `duration` s,
/// averaged over the last `window` s. The draft is by volume between the box and the walls,
/// 0.06 m from each (the fluid keeps its distance from the walls' particles as from the box's).
pub fn float_3d(solver: Solver, ratio: f32, dx: f32, duration: f64, window: f64) -> Result<Floating, ValidateError> {
    let (tank, depth) = (TANK_3D, DEPTH_3D);
    let mut scene =
        Scene::<Vec3A>::new(Vec3A::ZERO, Vec3A::new(tank, 0.7, tank), dx, (Vec3A::ZERO, Vec3A::new(tank, depth, tank)));
    let side = 0.5 * (tank - WIDTH_3D);
    let lo = Vec3A::new(side, depth - ratio * HEIGHT_3D, side);
    let size = Vec3A::new(WIDTH_3D, HEIGHT_3D, WIDTH_3D);
    scene.bodies.push(Body::new(Shape::Box { lo, hi: lo + size }, ratio * 1000.0));
    scene.gravity_ramp = 0.3;
    scene.solver = solver;
    let margin = 0.06;
    let ranges = [
        (Vec3A::new(margin, 0.0, margin), Vec3A::new(side - margin, 0.0, tank - margin)),
        (Vec3A::new(tank - side + margin, 0.0, margin), Vec3A::new(tank - margin, 0.0, tank - margin)),
    ];
    observe(scene.build()?, ratio, HEIGHT_3D, &ranges, duration, window)
}

/// Steps `world` (one box of `ratio` ρ0 and `height`) for `duration` s: the draft by volume over
/// `ranges` every 0.01 s, and the window's means.
fn observe<V: Vector>(
    mut world: World<V>,
    ratio: f32,
    height: f32,
    ranges: &[(V, V)],
    duration: f64,
    window: f64,
) -> Result<Floating, ValidateError> {
    let g = world.gravity.length() as f64;
    let expected = (ratio * height) as f64;
    let (mut drafts, mut next) = (Vec::new(), 0.0);
    let (mut draft, mut surface, mut load, mut time, mut turn) = (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
    while world.time < duration {
        let dt = world.step()?.dt as f64;
        let b = world.bodies()[0];
        let bottom = b.center[1] - 0.5 * height;
        let d = depth_by_volume(&world, ranges, bottom) as f64;
        if world.time >= next {
            drafts.push((world.time, d / expected));
            next += 0.01;
        }
        if world.time > duration - window {
            draft += dt * d;
            surface += dt * (free_surface(&world, ranges) - bottom) as f64;
            load += dt * b.load.force[1] / (b.mass as f64 * g);
            time += dt;
            let q = b.orientation;
            let sine = ((q[0] * q[0] + q[1] * q[1] + q[2] * q[2]) as f64).sqrt().min(1.0);
            turn = turn.max(2.0 * sine.asin());
        }
    }
    Ok(Floating {
        ratio,
        drafts,
        mean_draft: draft / time / expected,
        surface_draft: surface / time / expected,
        load_over_weight: load / time,
        turn,
    })
}

/// The draft's error allowed in the full run, of the draft (the rigid-body issue's).
const TOLERANCE: f64 = 0.03;

/// One variant of the case: the plot is `CASE.png`.
struct Variant {
    case: &'static str,
    solver: Solver,
    /// The box, for the plot's title.
    shape: &'static str,
    /// The box's run.
    float: fn(Solver, f32, f32, f64, f64) -> Result<Floating, ValidateError>,
    /// (spacing, duration, window) of the quick and the full runs.
    quick: (f32, f64, f64),
    full: (f32, f64, f64),
    /// The lightest box's draft (m), and the quick run's tolerance as a fraction of a spacing
    /// of it.
    lightest: f32,
    quick_share: f64,
}

/// Runs the case under WCSPH: the three boxes, the draft against time plotted.
pub fn run(settings: &Settings) -> Result<Outcome, ValidateError> {
    run_variant(settings, two_d("floating", Solver::Wcsph(Default::default()), 1.0 / 80.0))
}

/// The case under DFSPH (the bodies' particle velocities in its divergence and density solves),
/// the full run at half WCSPH's spacing (VALIDATION.md says why).
pub fn run_dfsph(settings: &Settings) -> Result<Outcome, ValidateError> {
    run_variant(settings, two_d("floating-dfsph", Solver::Dfsph(Default::default()), 1.0 / 160.0))
}

/// The 3D boxes ([`float_3d`]) under WCSPH: the full run at 0.02 m for 5 s, averaged over the
/// last 2.5 s.
pub fn run_3d(settings: &Settings) -> Result<Outcome, ValidateError> {
    run_variant(settings, three_d("floating-3d", Solver::Wcsph(Default::default())))
}

/// The 3D boxes under DFSPH.
pub fn run_3d_dfsph(settings: &Settings) -> Result<Outcome, ValidateError> {
    run_variant(settings, three_d("floating-3d-dfsph", Solver::Dfsph(Default::default())))
}

// The quick runs' spacing resolves the box's outline to a fraction of a spacing: in 2D a
// quarter of a spacing of the lightest box's draft, in 3D (half the 2D draft in spacings, the
// box's edges twice its perimeter over its area) half a spacing.
fn two_d(case: &'static str, solver: Solver, full_dx: f32) -> Variant {
    Variant {
        case,
        solver,
        shape: "Floating box 0.4 × 0.2 m",
        float,
        quick: (1.0 / 40.0, 6.0, 2.0),
        full: (full_dx, 10.0, 3.0),
        lightest: RATIOS[0] * HEIGHT,
        quick_share: 0.25,
    }
}

fn three_d(case: &'static str, solver: Solver) -> Variant {
    Variant {
        case,
        solver,
        shape: "Floating box 0.32 × 0.16 × 0.32 m",
        float: float_3d,
        quick: (0.04, 2.0, 1.0),
        full: (0.02, 5.0, 2.5),
        lightest: RATIOS[0] * HEIGHT_3D,
        quick_share: 0.5,
    }
}

fn run_variant(settings: &Settings, v: Variant) -> Result<Outcome, ValidateError> {
    let (dx, duration, window) = if settings.quick { v.quick } else { v.full };
    let runs = RATIOS.iter().map(|&r| (v.float)(v.solver, r, dx, duration, window)).collect::<Result<Vec<_>, _>>()?;
    let (solver_name, solver_label) = crate::solver_names(&v.solver);
    let path = output(settings, &format!("{}.png", v.case))?;
    let mut series: Vec<Series> =
        runs.iter().map(|f| Series::new(format!("ρ/ρ0 = {}", f.ratio), f.drafts.clone(), Style::Line)).collect();
    series.push(Series::new("Archimedes", vec![(0.0, 1.0), (duration, 1.0)], Style::Line));
    Plot {
        title: format!("{}, dx = {dx:.4} m, {solver_label}", v.shape),
        x_label: "t (s)".into(),
        y_label: "draft / (ρ/ρ0 · height)".into(),
        series,
        log_log: false,
    }
    .write_png(&path)?;
    let worst = runs.iter().map(|f| (f.mean_draft - 1.0).abs()).fold(0.0, f64::max);
    let tolerance = if settings.quick { v.quick_share * dx as f64 / v.lightest as f64 } else { TOLERANCE };
    let mut figures = vec![Figure { name: "spacing".into(), value: format!("{dx:.4} m") }];
    figures.push(Figure { name: "window".into(), value: format!("{:.1}–{duration:.0} s", duration - window) });
    for f in &runs {
        figures.push(Figure {
            name: format!("ρ/ρ0 {}", f.ratio),
            value: format!(
                "draft {:+.2} % (surface estimate {:+.2} %), load/weight {:.4}, turn {:.3} rad",
                100.0 * (f.mean_draft - 1.0),
                100.0 * (f.surface_draft - 1.0),
                f.load_over_weight,
                f.turn
            ),
        });
    }
    Ok(Outcome {
        case: v.case,
        solver: solver_name,
        measure_name: "worst draft error".into(),
        measure: worst,
        tolerance,
        figures,
        passed: worst <= tolerance,
        files: vec![path],
    })
}
