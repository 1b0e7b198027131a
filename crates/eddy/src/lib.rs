//! # eddy — smoothed-particle hydrodynamics in 2D and 3D
//!
//! Müller, Charypar & Gross 2003 SPH (poly6 density, spiky pressure gradient, viscosity
//! Laplacian, symplectic Euler) with exact kernel constants in both dimensions, divergence-free
//! SPH (Bender & Koschier 2015/2017), on a parallel, cache-friendly neighbour grid, with Akinci
//! 2012 boundary particles and adaptive time steps.
//!
//! One code path serves both dimensions: everything is generic over [`Vector`], implemented for
//! `glam::Vec2` and `glam::Vec3A`.
//!
//! The entry points:
//!
//! * a [`Scene`] in code, built into a [`World`] that steps:
//!
//!   ```
//!   use eddy::{Scene, glam::Vec2};
//!   let mut world = Scene::<Vec2>::dam_break(400).build().unwrap();
//!   let report = world.step().unwrap();
//!   assert_eq!(report.step, 1);
//!   ```
//!
//! * a scene file (TOML, with `--set`-style overrides), read by
//!   [`scene::file::SceneFile::parse`] with errors located by file, line and field:
//!
//!   ```
//!   use eddy::scene::{file::SceneFile, presets::preset};
//!   let dam = preset("dam-break-2d").unwrap();
//!   let file = SceneFile::parse(dam.name, dam.text, &["particles.count=300".into()]).unwrap();
//!   let world = file.scene::<eddy::glam::Vec2>().unwrap().build().unwrap();
//!   assert!(world.fluid.len() > 250);
//!   ```
//!
//! * the derived parameters and their rules ([`params::Parameters::explain`]):
//!
//!   ```
//!   let params = eddy::Scene::<eddy::glam::Vec3A>::dam_break(1000).parameters().unwrap();
//!   assert!(params.explain().iter().any(|d| d.name == "mass"));
//!   ```
//!
//! * outputs: particle frames ([`io::particles`]), checkpoints ([`io::checkpoint`]) and the
//!   fluid's surface ([`surface`]).
#![deny(missing_docs)]

pub mod bodies;
pub mod boundary;
mod context;
mod density;
pub mod distributed;
pub mod emitters;
pub mod error;
pub mod fluid;
pub mod forces;
pub mod io;
pub mod kernel;
pub mod loads;
pub mod measure;
pub mod neighbors;
pub mod params;
pub mod scene;
pub mod solid;
pub mod solver;
pub mod surface;
pub mod vector;
pub mod world;

pub use error::{SetupError, SimError};
pub use fluid::Fluid;
pub use glam;
pub use params::{DfsphOptions, ForceOptions, Parameters, Solver, WcsphOptions};
pub use scene::{BoundaryModel, Scene};
pub use vector::Vector;
pub use world::{StepReport, World, WorldState};
