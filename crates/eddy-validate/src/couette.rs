//! Couette flow started from rest (Morris, Fox & Zhu 1997, section 4.2): fluid between plates
//! at y = 0 (at rest) and y = L, the top plate moving at V0 along x from t = 0, periodic along
//! x. The series solution (their eq. 22):
//!
//! u(y, t) = V0 y/L + Σ_{n≥1} (2V0/(nπ)) (−1)ⁿ sin(nπy/L) e^{−ν n²π² t/L²}
//!
//! with L = 1 mm, ν = 10⁻⁶ m²/s, V0 = 2.5·10⁻⁵ m/s (Re = 0.0125); the same solver settings as
//! the Poiseuille case. The moving plate is its boundary particles with a velocity: the wall
//! moves along itself, so its particles need not move.

use crate::plot::{Plot, Series, Style};
use crate::poiseuille::{simulate_channel, worst, Channel, L, NU};
use crate::{output, Figure, Outcome, Settings, ValidateError};

const V0: f64 = 2.5e-5;

/// The series solution u(y, t) (200 terms).
pub fn exact(y: f64, t: f64) -> f64 {
    let pi = std::f64::consts::PI;
    let transient: f64 = (1..=200)
        .map(|n| {
            let k = n as f64;
            let sign = if n % 2 == 0 { 1.0 } else { -1.0 };
            2.0 * V0 / (k * pi) * sign * (k * pi * y / L).sin() * (-NU * k * k * pi * pi * t / (L * L)).exp()
        })
        .sum();
    V0 * y / L + transient
}

const TOLERANCE: f64 = 0.02;
const QUICK_TOLERANCE: f64 = 0.05;

/// Runs the case.
pub fn run(settings: &Settings) -> Result<Outcome, ValidateError> {
    let across = if settings.quick { 20 } else { 80 };
    let result = simulate_channel(across, Channel { force: 0.0, top_velocity: V0, exact, scale: V0 })?;
    let path = output(settings, "couette.png")?;
    let mut series = Vec::new();
    for (t, profile) in &result.profiles {
        series.push(Series::new(format!("eddy, t = {t:.4} s"), profile.clone(), Style::Markers));
        let curve = (0..=50).map(|k| k as f64 / 50.0).map(|s| (s, exact(s * L, *t) / V0)).collect();
        series.push(Series::new(format!("series, t = {t:.4} s"), curve, Style::Line));
    }
    Plot {
        title: format!("Couette flow from rest (Morris et al. 1997), {across} particles across"),
        x_label: "y / L".into(),
        y_label: "u / V0".into(),
        series,
        log_log: false,
    }
    .write_png(&path)?;
    let measure = worst(&result);
    let tolerance = if settings.quick { QUICK_TOLERANCE } else { TOLERANCE };
    Ok(Outcome {
        case: "couette",
        solver: "muller2003",
        measure_name: "worst RMS error / plate velocity".into(),
        measure,
        tolerance,
        figures: vec![
            Figure { name: "particles".into(), value: result.particles.to_string() },
            Figure {
                name: "RMS error / V0".into(),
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
