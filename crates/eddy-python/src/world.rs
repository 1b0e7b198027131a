//! The world of either dimension, and what the Python class reads from it in id order.

use eddy::glam::{Vec2, Vec3A};
use eddy::io::particles::ParticleFrame;
use eddy::scene::file::{locate_field, setup_field, SceneFile};
use eddy::{SetupError, Vector, World};
use eddy_render::{FrameStyle, Geometry};

/// A world of 2 or 3 dimensions.
pub enum AnyWorld {
    /// A 2D world.
    Two(World<Vec2>),
    /// A 3D world.
    Three(World<Vec3A>),
}

/// Runs `$body` with `$w` bound to the world of either dimension.
macro_rules! with_world {
    ($world:expr, $w:ident => $body:expr) => {
        match $world {
            $crate::world::AnyWorld::Two($w) => $body,
            $crate::world::AnyWorld::Three($w) => $body,
        }
    };
}
pub(crate) use with_world;

/// A scene's text and where it came from, kept to locate errors and to write checkpoints.
#[derive(Debug, Clone)]
pub struct Source {
    /// The checked scene (overrides applied).
    pub file: SceneFile,
    /// `preset NAME`, the file's path or `<string>`: what messages call it.
    pub label: String,
    /// The text the scene was read from (errors found later are located in it).
    pub text: String,
    /// A short name: the preset's or the file's stem.
    pub name: String,
}

/// Why a world could not be built: a scene error located in the source.
pub type BuildError = eddy::scene::file::SceneError;

impl AnyWorld {
    /// Builds the scene's world (sampling the fluid and the boundary).
    pub fn build(source: &Source) -> Result<Self, BuildError> {
        fn build<V: Vector>(source: &Source) -> Result<World<V>, BuildError> {
            let scene = source.file.scene::<V>().map_err(|e| locate_field(&source.label, &source.text, e))?;
            scene.build().map_err(|e| locate_field(&source.label, &source.text, setup_field(e)))
        }
        Ok(match source.file.dimension {
            2 => AnyWorld::Two(build::<Vec2>(source)?),
            _ => AnyWorld::Three(build::<Vec3A>(source)?),
        })
    }

    /// 2 or 3.
    pub fn dimension(&self) -> usize {
        match self {
            AnyWorld::Two(_) => 2,
            AnyWorld::Three(_) => 3,
        }
    }

    /// The fluid's particle count.
    pub fn len(&self) -> usize {
        with_world!(self, w => w.fluid.len())
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        with_world!(self, w => w.time)
    }

    /// Steps taken.
    pub fn step_count(&self) -> u64 {
        with_world!(self, w => w.step)
    }

    /// Positions in id order, `dimension` floats per particle.
    pub fn positions(&self) -> Vec<f32> {
        with_world!(self, w => flat_by_id(&w.fluid.slots_by_id(), &w.fluid.position))
    }

    /// Velocities in id order.
    pub fn velocities(&self) -> Vec<f32> {
        with_world!(self, w => flat_by_id(&w.fluid.slots_by_id(), &w.fluid.velocity))
    }

    /// Densities in id order.
    pub fn densities(&self) -> Vec<f32> {
        with_world!(self, w => scalars_by_id(&w.fluid.slots_by_id(), &w.fluid.density))
    }

    /// Pressures in id order.
    pub fn pressures(&self) -> Vec<f32> {
        with_world!(self, w => scalars_by_id(&w.fluid.slots_by_id(), &w.fluid.pressure))
    }

    /// The particles' ids, ascending: the id of each row of the arrays above.
    pub fn ids(&self) -> Vec<u32> {
        let mut ids = with_world!(self, w => w.fluid.id.clone());
        ids.sort_unstable();
        ids
    }

    /// The boundary particles' positions (static walls and obstacles), `dimension` floats each.
    pub fn boundary_positions(&self) -> Vec<f32> {
        with_world!(self, w => flat(&w.boundary.position))
    }

    /// The boundary particles' count.
    pub fn boundary_len(&self) -> usize {
        with_world!(self, w => w.boundary.len())
    }

    /// Sets the positions from `dimension` floats per particle in id order.
    pub fn set_positions(&mut self, values: &[f32]) -> Result<(), SetupError> {
        with_world!(self, w => w.set_positions_by_id(&vectors(values)))
    }

    /// Sets the velocities from `dimension` floats per particle in id order.
    pub fn set_velocities(&mut self, values: &[f32]) -> Result<(), SetupError> {
        with_world!(self, w => w.set_velocities_by_id(&vectors(values)))
    }

    /// The current state as a frame (by id), as the CLI writes it.
    pub fn frame(&self) -> ParticleFrame {
        with_world!(self, w => ParticleFrame::from_fluid(&w.fluid, w.time))
    }

    /// What a picture of the scene needs, as `eddy run` draws it.
    pub fn look(&self, file: &SceneFile) -> (Geometry, FrameStyle) {
        with_world!(self, w => (eddy_render::geometry_of(w, file), eddy_render::style_of(w, file)))
    }

    /// The derived parameters with their rules.
    pub fn explain(&self) -> Vec<eddy::params::Derivation> {
        with_world!(self, w => w.params.explain())
    }

    /// Whether each axis is periodic.
    pub fn periodic(&self) -> Vec<bool> {
        with_world!(self, w => { let p = w.periodicity(); (0..self.dimension()).map(|a| p.is_periodic(a)).collect() })
    }

    /// Particle spacing and support radius (m).
    pub fn scales(&self) -> (f32, f32) {
        with_world!(self, w => (w.params.spacing, w.params.support_radius))
    }

    /// The solver's name (`muller2003` or `dfsph`).
    pub fn solver_name(&self) -> &'static str {
        with_world!(self, w => w.params.solver.name())
    }
}

fn flat<V: Vector>(values: &[V]) -> Vec<f32> {
    let mut out = Vec::with_capacity(values.len() * V::DIM);
    for v in values {
        out.extend((0..V::DIM).map(|a| v.get(a)));
    }
    out
}

/// `values` (in storage order) gathered into ascending id order (`slots`, from
/// [`eddy::Fluid::slots_by_id`]), `V::DIM` floats each.
fn flat_by_id<V: Vector>(slots: &[usize], values: &[V]) -> Vec<f32> {
    let mut out = Vec::with_capacity(values.len() * V::DIM);
    for &k in slots {
        out.extend((0..V::DIM).map(|a| values[k].get(a)));
    }
    out
}

fn vectors<V: Vector>(values: &[f32]) -> Vec<V> {
    values.chunks_exact(V::DIM).map(|c| V::from_fn(|a| c[a])).collect()
}

fn scalars_by_id(slots: &[usize], values: &[f32]) -> Vec<f32> {
    slots.iter().map(|&k| values[k]).collect()
}
