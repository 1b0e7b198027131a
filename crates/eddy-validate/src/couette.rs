//! Couette flow started from rest (Morris, Fox & Zhu 1997, section 4.2): fluid between plates
//! at y = 0 (at rest) and y = L, the top plate moving at V0 along x from t = 0, periodic along
//! x. The series solution (their eq. 22):
//!
//! u(y, t) = V0 y/L + Σ_{n≥1} (2V0/(nπ)) (−1)ⁿ sin(nπy/L) e^{−ν n²π² t/L²}
//!
//! with L = 1 mm, ν = 10⁻⁶ m²/s, V0 = 2.5·10⁻⁵ m/s (Re = 0.0125); the same solver settings as
//! the Poiseuille case. The moving plate is its boundary particles with a velocity: the wall
//! moves along itself, so its particles need not move.

use crate::poiseuille::{profile_case, Channel, L, NU};
use crate::{Outcome, Settings, ValidateError};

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

const COUETTE: Channel = Channel { force: 0.0, top_velocity: V0, exact, scale: V0 };

/// Runs the case.
pub fn run(settings: &Settings) -> Result<Outcome, ValidateError> {
    profile_case(settings, "couette", "Couette flow from rest", "V0", COUETTE, false)
}

/// The case with DFSPH (water's viscosity as the explicit Morris Laplacian).
pub fn run_dfsph(settings: &Settings) -> Result<Outcome, ValidateError> {
    profile_case(settings, "couette-dfsph", "Couette flow from rest", "V0", COUETTE, true)
}
