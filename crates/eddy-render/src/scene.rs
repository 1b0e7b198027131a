//! The geometry and style of a scene's frames, from its world and scene file: what `eddy run`
//! draws, and what the Python package's `Simulation.image` draws.

use eddy::boundary::STATIC;
use eddy::scene::file::{ColorName, SceneFile};
use eddy::surface::SurfaceOptions;
use eddy::{Vector, World};

use crate::{ColorBy, FrameStyle, Geometry};

/// The geometry the renderer needs, from the world.
pub fn geometry_of<V: Vector>(world: &World<V>, file: &SceneFile) -> Geometry {
    let dx = world.params.spacing;
    let emitters = world
        .emitters()
        .into_iter()
        .flat_map(|e| {
            // A spacing behind the face, so the particles it creates do not hide it.
            let behind = e.center - e.basis().0 * dx;
            e.face_points(dx).into_iter().map(move |p| (behind + p).to_xyz())
        })
        .collect();
    let mut open = [[false; 2]; 3];
    for (a, sides) in open.iter_mut().enumerate().take(V::DIM) {
        for (upper, side) in sides.iter_mut().enumerate() {
            *side = world.is_open(a, upper == 1);
        }
    }
    Geometry {
        lo: V::from_fn(|a| file.domain.min[a]).to_xyz(),
        hi: V::from_fn(|a| file.domain.max[a]).to_xyz(),
        spacing: world.params.spacing,
        support_radius: world.params.support_radius,
        mass: world.params.mass,
        solids: boundary_points(world, false),
        bodies: boundary_points(world, true),
        emitters,
        open,
    }
}

/// The boundary particles of the bodies (`bodies`) or of the walls and obstacles.
fn boundary_points<V: Vector>(world: &World<V>, bodies: bool) -> Vec<[f32; 3]> {
    let b = &world.boundary;
    b.position.iter().zip(&b.point).filter(|(_, &k)| (k != STATIC) == bodies).map(|(p, _)| p.to_xyz()).collect()
}

/// How the frames are drawn: the scene's `[output]` choices, and a colour range fixed for the
/// whole run (so colours compare between frames): speed 0 to √(2gH) (or the fastest emitter's
/// speed, if faster), pressure 0 to ρ0·g·H,
/// density ρ0 ± 2 %; without gravity but with surface tension, the capillary speed and twice
/// the Laplace pressure of a drop of the fluid's volume.
pub fn style_of<V: Vector>(world: &World<V>, file: &SceneFile) -> FrameStyle {
    style_for(world, file, world.fluid.len())
}

/// [`style_of`] for a world that holds a part of the run's `particles` fluid particles (one
/// rank's of a split run): the scales follow the whole fluid's volume.
pub fn style_for<V: Vector>(world: &World<V>, file: &SceneFile, particles: usize) -> FrameStyle {
    let color_by = match file.output.color_by {
        None | Some(ColorName::Speed) => ColorBy::Speed,
        Some(ColorName::Pressure) => ColorBy::Pressure,
        Some(ColorName::Density) => ColorBy::Density,
    };
    // The scene's fluid height, not the current one: a resumed run draws as the first did.
    let scene = file.scene::<V>().ok();
    let height = scene.as_ref().map_or(1.0, |s| s.fluid_top()).max(world.params.spacing);
    let inflow = scene.as_ref().map_or(0.0, |s| s.parameter_inputs().inflow_speed);
    let g = world.gravity.length();
    let rho = world.params.rest_density;
    // Weightless with surface tension: the scales of a drop of the fluid's volume, its
    // capillary speed √(σ/(ρ0 r)) and twice its Laplace pressure (D − 1)σ/r.
    let sigma = world.params.forces.surface_tension.map_or(0.0, |t| t.sigma);
    let dim = V::DIM as i32;
    let volume = particles as f32 * world.params.spacing.powi(dim);
    let r =
        if dim == 2 { (volume / std::f32::consts::PI).sqrt() } else { (0.75 * volume / std::f32::consts::PI).cbrt() };
    let capillary = g == 0.0 && sigma > 0.0 && r > 0.0;
    let range = match color_by {
        ColorBy::Speed if capillary => (0.0, (sigma / (rho * r)).sqrt()),
        ColorBy::Pressure if capillary => (0.0, 2.0 * (dim - 1) as f32 * sigma / r),
        ColorBy::Speed => (0.0, if g > 0.0 { (2.0 * g * height).sqrt() } else { 1.0 }.max(inflow)),
        ColorBy::Pressure => (0.0, if g > 0.0 { rho * g * height } else { rho }),
        ColorBy::Density => (0.98 * rho, 1.02 * rho),
    };
    FrameStyle {
        width: file.output.image_width.unwrap_or(800),
        color_by,
        range,
        surface: file.output.surface.unwrap_or(V::DIM == 3),
        legend: true,
        surface_options: SurfaceOptions {
            grid_ratio: file.output.surface_grid_ratio.unwrap_or(0.5),
            iso: file.output.surface_iso.unwrap_or(0.5),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use eddy::scene::presets::preset;

    #[test]
    fn the_fountain_draws_its_nozzle_and_no_wall_on_its_open_side() {
        let p = preset("fountain-2d").unwrap();
        let file = SceneFile::parse(p.name, p.text, &["particles.spacing=0.02".into()]).unwrap();
        let world = file.scene::<eddy::glam::Vec2>().unwrap().build().unwrap();
        let geometry = geometry_of(&world, &file);
        assert_eq!(geometry.open, [[false, true], [false, false], [false, false]]);
        // The nozzle: its face's two points a spacing behind the face (0.25, 0.3).
        assert_eq!(geometry.emitters.len(), 2);
        for p in &geometry.emitters {
            let d = ((p[0] - 0.25).powi(2) + (p[1] - 0.3).powi(2)).sqrt();
            assert!(d < 0.03, "{p:?}");
        }
        let speed = style_of(&world, &file).range.1;
        assert!((speed - (1.5f32 * 1.5 + 9.0).sqrt()).abs() < 1e-4, "speed colours up to the jet's: {speed}");
    }
}
