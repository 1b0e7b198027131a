//! # eddy — smoothed-particle hydrodynamics in 2D and 3D
//!
//! Müller, Charypar & Gross 2003 SPH (poly6 density, spiky pressure gradient, viscosity
//! Laplacian, symplectic Euler) with exact kernel constants in both dimensions, on a parallel,
//! cache-friendly neighbour grid, with Akinci 2012 boundary particles and adaptive time steps.
//!
//! One code path serves both dimensions: everything is generic over [`Vector`], implemented for
//! `glam::Vec2` and `glam::Vec3A`.
//!
//! ```
//! use eddy::{Scene, glam::Vec2};
//! let mut world = Scene::<Vec2>::dam_break(400).build().unwrap();
//! let report = world.step().unwrap();
//! assert_eq!(report.step, 1);
//! ```
#![deny(missing_docs)]

pub mod bench;
pub mod boundary;
pub mod error;
pub mod fluid;
pub mod io;
pub mod kernel;
pub mod measure;
pub mod mesh;
pub mod neighbors;
pub mod params;
pub mod scene;
pub mod solver;
pub mod surface;
pub mod vector;
pub mod world;

pub use error::{SetupError, SimError};
pub use fluid::Fluid;
pub use glam;
pub use scene::{BoundaryModel, Method, Scene, SolverChoice};
pub use vector::Vector;
pub use world::{StepReport, World, WorldState};
