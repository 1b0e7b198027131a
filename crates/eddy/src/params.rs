//! Parameters nobody should have to guess ("just gotta grokk it", says the talk): derived from
//! what a user knows — particle spacing, rest density, gravity, fluid height — by rules taken
//! from the SPH literature and public codes (see `wcsph_parameters_from_sources.csv` in the
//! validation data), each with the reason it holds.

use crate::error::SetupError;
use crate::kernel::{KernelChoice, KernelPair};

/// What the user knows about the fluid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParameterInputs {
    /// Dimension, 2 or 3.
    pub dimension: usize,
    /// Initial particle spacing dx (m).
    pub spacing: f32,
    /// Rest density ρ0 (kg/m³).
    pub rest_density: f32,
    /// Magnitude of gravity |g| (m/s²).
    pub gravity: f32,
    /// Height H of the fluid column (m) (sets the speed of sound).
    pub fluid_height: f32,
    /// Support radius in spacings, h/dx.
    pub support_ratio: f32,
    /// Speed of sound as a multiple of the largest expected flow speed √(2gH).
    pub sound_speed_factor: f32,
    /// The kernels (the mass is calibrated with the density kernel).
    pub kernel: KernelChoice,
}

impl ParameterInputs {
    /// Defaults: support radius 2·dx, speed of sound 10·√(2gH) (PySPH's dam breaks), so that
    /// density varies about 1 % (Mach 0.1, δρ/ρ ≈ M²).
    pub fn new(dimension: usize, spacing: f32, rest_density: f32, gravity: f32, fluid_height: f32) -> Self {
        Self {
            dimension,
            spacing,
            rest_density,
            gravity,
            fluid_height,
            support_ratio: 2.0,
            sound_speed_factor: 10.0,
            kernel: KernelChoice::Muller2003,
        }
    }
}

/// Parameters derived from [`ParameterInputs`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Parameters {
    /// Dimension, 2 or 3.
    pub dimension: usize,
    /// Initial particle spacing dx (m).
    pub spacing: f32,
    /// Support radius h (m).
    pub support_radius: f32,
    /// The kernels.
    pub kernel: KernelChoice,
    /// Rest density ρ0 (kg/m³).
    pub rest_density: f32,
    /// Particle mass m (kg): the initial lattice sits exactly at ρ0.
    pub mass: f32,
    /// Numerical speed of sound c0 (m/s).
    pub sound_speed: f32,
    /// Neighbours (self included) of a particle in the full initial lattice.
    pub lattice_neighbors: usize,
    /// The density the naive mass ρ0·dx^D would give on the lattice, as a fraction of ρ0.
    pub naive_mass_density_ratio: f32,
}

/// One derived parameter, its value and the rule it came from (for `eddy params`).
#[derive(Debug, Clone, PartialEq)]
pub struct Derivation {
    /// Name of the parameter.
    pub name: &'static str,
    /// Its value.
    pub value: f64,
    /// Unit.
    pub unit: &'static str,
    /// The rule and why.
    pub rule: String,
}

/// Σ_j W(x_i − x_j) of the density kernel of `kernel` over a full lattice of spacing `dx`
/// (self included) and the number of lattice points inside the support.
pub fn lattice_kernel_sum(kernel: KernelChoice, dimension: usize, dx: f32, support_radius: f32) -> (f64, usize) {
    crate::with_kernel_pair!(kernel, support_radius, dimension, |k| lattice_sum_with(&k, dimension, dx, support_radius))
}

fn lattice_sum_with(kernel: &impl KernelPair, dimension: usize, dx: f32, support_radius: f32) -> (f64, usize) {
    let reach = (support_radius / dx).ceil() as i64 + 1;
    let zs = if dimension == 3 { -reach..=reach } else { 0..=0 };
    let mut sum = 0.0f64;
    let mut count = 0;
    for k in zs {
        for j in -reach..=reach {
            for i in -reach..=reach {
                let r2 = ((i * i + j * j + k * k) as f64 * (dx as f64).powi(2)) as f32;
                if r2 < support_radius * support_radius {
                    count += 1;
                    sum += kernel.density(r2) as f64;
                }
            }
        }
    }
    (sum, count)
}

fn check(field: &'static str, value: f32, allowed: &'static str, ok: bool) -> Result<(), SetupError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(SetupError::InvalidParameter { field, value, allowed })
    }
}

impl Parameters {
    /// Derives every parameter, or says which input is out of range.
    pub fn derive(inputs: &ParameterInputs) -> Result<Self, SetupError> {
        let ParameterInputs {
            dimension,
            spacing,
            rest_density,
            gravity,
            fluid_height,
            support_ratio,
            sound_speed_factor,
            kernel,
        } = *inputs;
        check("dimension", dimension as f32, "2 or 3", dimension == 2 || dimension == 3)?;
        check("spacing", spacing, "a positive length in metres", spacing > 0.0)?;
        check("rest_density", rest_density, "a positive density in kg/m³", rest_density > 0.0)?;
        check("gravity", gravity, "a magnitude ≥ 0 in m/s²", gravity >= 0.0)?;
        check("fluid_height", fluid_height, "a positive height in metres", fluid_height > 0.0)?;
        check("support_ratio", support_ratio, "between 1.5 and 5 spacings", (1.5..=5.0).contains(&support_ratio))?;
        check(
            "sound_speed_factor",
            sound_speed_factor,
            "at least 1 (10 keeps density within ~1 %)",
            sound_speed_factor >= 1.0,
        )?;
        let support_radius = support_ratio * spacing;
        let (sum, lattice_neighbors) = lattice_kernel_sum(kernel, dimension, spacing, support_radius);
        let mass = (rest_density as f64 / sum) as f32;
        let naive = rest_density as f64 * (spacing as f64).powi(dimension as i32);
        // With no gravity, use a reference speed of 1 m/s.
        let reference_speed = (2.0 * gravity * fluid_height).sqrt().max(if gravity > 0.0 { 0.0 } else { 1.0 });
        Ok(Self {
            dimension,
            spacing,
            support_radius,
            kernel,
            rest_density,
            mass,
            sound_speed: sound_speed_factor * reference_speed,
            lattice_neighbors,
            naive_mass_density_ratio: (naive * sum / rest_density as f64) as f32,
        })
    }

    /// Every derived parameter with the rule behind it.
    pub fn explain(&self) -> Vec<Derivation> {
        let d = self.dimension as i32;
        vec![
            Derivation {
                name: "support_radius",
                value: self.support_radius as f64,
                unit: "m",
                rule: format!(
                    "h = {:.2}·dx; a particle of the initial lattice has {} neighbours (self included)",
                    self.support_radius / self.spacing,
                    self.lattice_neighbors
                ),
            },
            Derivation {
                name: "mass",
                value: self.mass as f64,
                unit: "kg",
                rule: format!(
                    "m = ρ0 / Σ_j W(x_i − x_j) over the full lattice, so the initial fluid sits at ρ0 \
                     (ρ0·dx^{d} would start it at {:+.2} % and jolt it)",
                    (self.naive_mass_density_ratio - 1.0) * 100.0
                ),
            },
            Derivation {
                name: "sound_speed",
                value: self.sound_speed as f64,
                unit: "m/s",
                rule: "c0 = 10·√(2gH): ten times the fastest free-fall speed, so the Mach number \
                       stays below 0.1 and density varies by about 1 %"
                    .to_string(),
            },
            Derivation {
                name: "linear_stiffness",
                value: (self.sound_speed as f64).powi(2),
                unit: "m²/s²",
                rule: "k = c0² for p = k(ρ − ρ0)".to_string(),
            },
            Derivation {
                name: "tait_stiffness",
                value: self.rest_density as f64 * (self.sound_speed as f64).powi(2) / 7.0,
                unit: "Pa",
                rule: "B = ρ0·c0²/7 for p = B((ρ/ρ0)^7 − 1)".to_string(),
            },
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mass_puts_the_lattice_at_rest_density() {
        for dim in [2, 3] {
            let p = Parameters::derive(&ParameterInputs::new(dim, 0.01, 1000.0, 9.81, 1.0)).unwrap();
            let (sum, _) = lattice_kernel_sum(p.kernel, dim, 0.01, p.support_radius);
            assert!((p.mass as f64 * sum / 1000.0 - 1.0).abs() < 1e-5);
            // The naive mass is off by a percent or more: the reason for calibrating.
            assert!((p.naive_mass_density_ratio - 1.0).abs() > 0.005, "{}", p.naive_mass_density_ratio);
            assert!((p.sound_speed - 10.0 * (2.0f32 * 9.81).sqrt()).abs() < 1e-3);
        }
        let p2 = Parameters::derive(&ParameterInputs::new(2, 0.1, 1000.0, 9.81, 1.0)).unwrap();
        assert_eq!(p2.lattice_neighbors, 9);
        let p3 = Parameters::derive(&ParameterInputs::new(3, 0.1, 1000.0, 9.81, 1.0)).unwrap();
        assert_eq!(p3.lattice_neighbors, 27);
    }

    #[test]
    fn bad_inputs_are_named() {
        let mut inputs = ParameterInputs::new(2, -0.1, 1000.0, 9.81, 1.0);
        let err = Parameters::derive(&inputs).unwrap_err();
        assert!(err.to_string().contains("spacing = -0.1"), "{err}");
        inputs.spacing = 0.1;
        inputs.rest_density = f32::NAN;
        assert!(Parameters::derive(&inputs).unwrap_err().to_string().contains("rest_density"));
    }
}
