//! Scene files: a TOML description of a scene ([`SceneFile`]), read with `serde` and
//! `deny_unknown_fields`, with command-line overrides (`--set solver.viscosity=0.01`), checked
//! field by field, and turned into a [`Scene`]. Every error names the file, line and column, the
//! field, and what is allowed ([`SceneError`]).
//!
//! Every physical parameter is optional: absent, it is derived from the spacing (or the target
//! particle count), the rest density, gravity, the fluid height and the viscosity by the rules of
//! [`crate::params`]; given, it overrides the derived one and is range-checked.

use serde::{Deserialize, Serialize};

use crate::boundary::Shape;
use crate::error::SetupError;
use crate::kernel::KernelChoice;
use crate::scene::{BoundaryModel, Scene, SolverChoice, MAX_PARTICLES};
use crate::solver::{DfsphOptions, EquationOfState, Muller2003Options, PressureForce, TimeStep, ViscosityModel};
use crate::vector::Vector;

/// A scene file. Sections: `[domain]`, `[particles]`, `[physics]`, `[[fluid]]`,
/// `[[obstacle]]`, `[solver]`, `[output]`; `dimension` and `duration` at the top.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// One line on what the scene shows.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
    /// 2 or 3.
    pub dimension: usize,
    /// Simulated time (s).
    pub duration: f64,
    /// The container.
    pub domain: Domain,
    /// Resolution.
    #[serde(default)]
    pub particles: Particles,
    /// Physical constants.
    #[serde(default)]
    pub physics: Physics,
    /// Regions filled with fluid.
    #[serde(default)]
    pub fluid: Vec<Region>,
    /// Static obstacles.
    #[serde(default, rename = "obstacle", skip_serializing_if = "Vec::is_empty")]
    pub obstacles: Vec<Region>,
    /// The solver and its options.
    #[serde(default)]
    pub solver: Solver,
    /// What is written, and how often.
    #[serde(default)]
    pub output: Output,
}

/// `[domain]`: the container, a box with walls on every side.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Domain {
    /// Lower corner (m), one number per axis.
    pub min: Vec<f32>,
    /// Upper corner (m).
    pub max: Vec<f32>,
    /// How the walls act: `"particles"` (Akinci 2012 boundary particles, default) or
    /// `"box-walls"` (Müller 2003 push-out only).
    #[serde(default)]
    pub boundary: BoundaryKind,
    /// Restitution of the box walls, 0 to 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub restitution: Option<f32>,
    /// Periodic axes, e.g. `["x"]`: no walls on those faces, and what leaves through one face
    /// comes back through the other. The domain's length along them must be a whole number of
    /// spacings.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub periodic: Vec<AxisName>,
    /// Walls that slide along themselves (`[[domain.moving_wall]]`): a Couette plate, a lid.
    #[serde(default, rename = "moving_wall", skip_serializing_if = "Vec::is_empty")]
    pub moving_walls: Vec<MovingWall>,
}

/// `[[domain.moving_wall]]`: one wall of the container sliding along itself, e.g.
/// `side = "+y"`, `velocity = [0.01, 0.0]` for the top wall moving along x. The wall stays where
/// it is; its boundary particles carry the velocity into the Morris viscosity (no slip at the
/// wall's velocity), so the solver needs `viscosity_model = "morris1997"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MovingWall {
    /// Which wall: `"-x"`, `"+x"`, `"-y"`, `"+y"`, `"-z"`, `"+z"` (`"+y"`: the top, y = max).
    pub side: WallSide,
    /// Its velocity (m/s), one number per axis; zero along the wall's normal axis.
    pub velocity: Vec<f32>,
}

/// A wall of the container.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum WallSide {
    /// x = min.
    #[serde(rename = "-x")]
    MinusX,
    /// x = max.
    #[serde(rename = "+x")]
    PlusX,
    /// y = min (the floor).
    #[serde(rename = "-y")]
    MinusY,
    /// y = max (the top).
    #[serde(rename = "+y")]
    PlusY,
    /// z = min.
    #[serde(rename = "-z")]
    MinusZ,
    /// z = max.
    #[serde(rename = "+z")]
    PlusZ,
}

impl WallSide {
    /// (axis, upper side).
    pub fn axis_and_side(self) -> (usize, bool) {
        match self {
            Self::MinusX => (0, false),
            Self::PlusX => (0, true),
            Self::MinusY => (1, false),
            Self::PlusY => (1, true),
            Self::MinusZ => (2, false),
            Self::PlusZ => (2, true),
        }
    }
}

/// An axis in scene files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AxisName {
    /// x.
    X,
    /// y.
    Y,
    /// z.
    Z,
}

/// Viscosity forms in scene files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ViscosityName {
    /// Müller 2003's Laplacian.
    Muller2003,
    /// Morris, Fox & Zhu 1997, with no-slip walls.
    Morris1997,
}

/// The wall model of a scene file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BoundaryKind {
    /// Boundary particles (and the box walls behind them).
    #[default]
    Particles,
    /// Box walls only.
    BoxWalls,
}

/// `[particles]`: the resolution, by spacing or by a target count.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Particles {
    /// Particle spacing dx (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spacing: Option<f32>,
    /// Target number of fluid particles (the spacing is derived from the fluid volume).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub count: Option<u64>,
    /// Support radius over spacing, h/dx (default 2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub support_ratio: Option<f32>,
}

/// `[physics]`: physical constants.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Physics {
    /// Rest density ρ0 (kg/m³), default 1000 (water).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rest_density: Option<f32>,
    /// Gravity vector (m/s²), default −9.81 along y.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gravity: Option<Vec<f32>>,
    /// Seconds over which gravity is ramped up smoothly (default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gravity_ramp: Option<f64>,
    /// Fluid height H (m) for the speed of sound; default: the highest fluid region's top
    /// above the floor.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fluid_height: Option<f32>,
    /// Surface tension σ (N/m; water 0.0728), default none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub surface_tension: Option<f32>,
    /// The surface-tension model: `csf` (default; σ physical) or `akinci2013`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub surface_tension_model: Option<SurfaceTensionName>,
    /// Akinci 2013 adhesion β towards walls and obstacles, default 0 (none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub adhesion: Option<f32>,
}

/// Surface-tension models in scene files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SurfaceTensionName {
    /// Continuum surface force (Brackbill et al. 1992, Morris 2000).
    Csf,
    /// Akinci, Akinci & Teschner 2013.
    Akinci2013,
}

/// The shape of a region.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ShapeKind {
    /// An axis-aligned box: `min`, `max`.
    #[default]
    Box,
    /// A ball (disc in 2D): `center`, `radius`.
    Sphere,
    /// A closed polygon (2D): `points`.
    Polygon,
    /// A closed triangle mesh (3D) from a Wavefront OBJ file: `file`, optional `scale` and
    /// `offset` (the mesh's coordinates × scale + offset).
    Mesh,
}

/// `[[fluid]]` and `[[obstacle]]`: a box (`min`, `max`), a sphere (`center`, `radius`), a
/// polygon (2D: `points`) or a triangle mesh (3D: `file`, `scale`, `offset`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Region {
    /// `"box"` (default) or `"sphere"`.
    #[serde(default)]
    pub shape: ShapeKind,
    /// Lower corner of a box (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min: Option<Vec<f32>>,
    /// Upper corner of a box (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max: Option<Vec<f32>>,
    /// Centre of a sphere (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub center: Option<Vec<f32>>,
    /// Radius of a sphere (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f32>,
    /// Corners of a polygon (m), in order round it; the last joins the first.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub points: Option<Vec<Vec<f32>>>,
    /// A mesh's OBJ file; a relative path is relative to the scene file's folder (made absolute
    /// when the scene is read, so the run's saved `scene.toml` finds it too).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file: Option<String>,
    /// A mesh's scale factor (default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale: Option<f32>,
    /// A mesh's offset (m), added after the scale (default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offset: Option<Vec<f32>>,
}

impl Region {
    /// The fields given, for the message when one does not belong to the shape.
    fn given(&self) -> Vec<&'static str> {
        let mut out = Vec::new();
        for (name, set) in [
            ("min", self.min.is_some()),
            ("max", self.max.is_some()),
            ("center", self.center.is_some()),
            ("radius", self.radius.is_some()),
            ("points", self.points.is_some()),
            ("file", self.file.is_some()),
            ("scale", self.scale.is_some()),
            ("offset", self.offset.is_some()),
        ] {
            if set {
                out.push(name);
            }
        }
        out
    }

    /// The polygon through `points`. Missing coordinates read as 0 here; [`SceneFile::scene`]
    /// checks them, with the field, before it asks.
    fn polygon(&self) -> Result<crate::mesh::Surface, String> {
        let points: Vec<[f32; 2]> =
            self.points.iter().flatten().map(|p| [coordinate(p, 0), coordinate(p, 1)]).collect();
        crate::mesh::Surface::polygon("points", &points).map_err(|e| e.message)
    }

    /// The OBJ file's mesh, scaled and moved.
    fn mesh(&self) -> Result<crate::mesh::Surface, String> {
        let path = self.file.as_deref().ok_or("a mesh needs `file` (a Wavefront OBJ file)")?;
        let text = std::fs::read_to_string(path).map_err(|e| format!("reading the mesh file {path}: {e}"))?;
        let surface = crate::mesh::Surface::from_obj(path, &text).map_err(|e| e.to_string())?;
        let offset = self.offset.as_deref().unwrap_or(&[]);
        let offset = glam::Vec3::from_array(std::array::from_fn(|a| coordinate(offset, a)));
        Ok(surface.transformed(glam::Vec3::splat(self.scale.unwrap_or(1.0)), offset))
    }
}

/// Coordinate `a` of a point as written (0 where it is missing).
fn coordinate(p: &[f32], a: usize) -> f32 {
    p.get(a).copied().unwrap_or(0.0)
}

/// The solver method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Weakly compressible SPH after Müller, Charypar & Gross 2003.
    #[default]
    Muller2003,
    /// Divergence-free SPH (Bender & Koschier 2015/2017): incompressible, long steps.
    Dfsph,
}

/// Kernel names in scene files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum KernelName {
    /// Cubic spline for density and gradient.
    CubicSpline,
    /// Poly6 density, spiky gradient (the paper's pair).
    Muller2003,
    /// Wendland C2 for both.
    WendlandC2,
}

/// Equation-of-state names in scene files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EosName {
    /// p = B((ρ/ρ0)^7 − 1).
    Tait,
    /// p = k(ρ − ρ0).
    Linear,
}

/// Pressure-force names in scene files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PressureForceName {
    /// Monaghan 1992 symmetric form.
    Symmetric,
    /// The paper's (p_i + p_j)/2 average.
    Muller2003,
}

/// `[solver]`: the method and its options; every option defaults to the stable configuration
/// ([`Muller2003Options::stable`]).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Solver {
    /// `"muller2003"` (default) or `"dfsph"`. Under DFSPH the equation of state, its sound
    /// speed and stiffness, the pressure-force form, the clamp and the artificial viscosity do
    /// not apply (there is no equation of state) and are ignored.
    #[serde(default)]
    pub method: Method,
    /// DFSPH: stop the density solver at this mean density error (fraction; default 0.0005 =
    /// 0.05 %).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_density_error: Option<f32>,
    /// DFSPH: and only when no particle's error exceeds this (fraction; default 0.01).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_peak_density_error: Option<f32>,
    /// DFSPH: stop the divergence solver at this mean Δt·(Dρ/Dt)/ρ0 (default 0.001).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_divergence_error: Option<f32>,
    /// DFSPH: the most iterations of either solver in a step (default 300).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_iterations: Option<u32>,
    /// DFSPH: run the divergence-free solver (default true).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub divergence_solver: Option<bool>,
    /// DFSPH: start each solve from the last step's pressure (default true).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub warm_start: Option<bool>,
    /// DFSPH: let the pressure go negative (default false; for closed, periodic domains
    /// without a free surface).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub negative_pressure: Option<bool>,
    /// DFSPH: the Jacobi relaxation weight ω in (0, 1] (default 1; 0.25 for wide kernels).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relaxation: Option<f32>,
    /// DFSPH: carry the density by the continuity equation from ρ0 instead of the kernel sum
    /// (default false; keeps free-surface rows from packing under surface tension).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub continuity_density: Option<bool>,
    /// DFSPH: give the walls' mirrored pressure its hydrostatic part, p_b = p_i + ρ0 g·(x_b − x_i)
    /// (default true).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wall_hydrostatic: Option<bool>,
    /// `"cubic-spline"` (default), `"muller2003"` (poly6 + spiky) or `"wendland-c2"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kernel: Option<KernelName>,
    /// `"tait"` (default) or `"linear"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub equation_of_state: Option<EosName>,
    /// Speed of sound c0 (m/s); default 10·√(2gH) (`sound_speed_factor` × √(2gH)).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sound_speed: Option<f32>,
    /// c0 over √(2gH) (default 10).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sound_speed_factor: Option<f32>,
    /// Stiffness: k (m²/s²) of the linear law or B (Pa) of Tait's; default from c0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stiffness: Option<f32>,
    /// `"symmetric"` (default) or `"muller2003"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pressure_force: Option<PressureForceName>,
    /// Clamp negative pressures to zero (default true).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clamp_negative_pressure: Option<bool>,
    /// Dynamic viscosity μ (Pa·s) (default 10⁻³, water).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub viscosity: Option<f32>,
    /// `"muller2003"` (default) or `"morris1997"` (consistent, no-slip walls).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub viscosity_model: Option<ViscosityName>,
    /// Monaghan's artificial viscosity α (default 0.05).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub artificial_viscosity: Option<f32>,
    /// XSPH ε (default 0.5).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub xsph: Option<f32>,
    /// Particle shifting coefficient A (default 0 = off; 2 is the literature's value) for
    /// confined flows that tear the particle lattice (vortices).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub particle_shifting: Option<f32>,
    /// A fixed time step (s); default adaptive.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_step: Option<f32>,
    /// CFL number of the adaptive step (default 0.2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cfl: Option<f32>,
    /// Verlet skin of the neighbour lists, fraction of h (default 0.1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub neighbor_skin: Option<f32>,
}

/// Particle output formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Format {
    /// VTK XML unstructured grid (`.vtu`) with a `.pvd` series (ParaView).
    Vtk,
    /// Binary little-endian PLY (Blender, Houdini, splashsurf).
    Ply,
    /// Comma-separated values.
    Csv,
    /// A PNG frame (the video is made of these).
    Png,
    /// The reconstructed surface: SVG contour in 2D, OBJ and PLY meshes in 3D.
    Mesh,
}

/// The particle quantity that colours the frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ColorName {
    /// |v|.
    Speed,
    /// p.
    Pressure,
    /// ρ.
    Density,
}

/// `[output]`: frames and checkpoints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Output {
    /// Simulated seconds between frames (default: 50 frames over the duration).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub every: Option<f64>,
    /// Formats of each frame.
    #[serde(default = "default_formats")]
    pub formats: Vec<Format>,
    /// Simulated seconds between checkpoints (default: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checkpoint_every: Option<f64>,
    /// Width of PNG frames in pixels (default 800).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub image_width: Option<u32>,
    /// Make a video of the PNG frames at the end: GIF, and MP4 when ffmpeg is on the PATH
    /// (default true).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub video: Option<bool>,
    /// Frames per second of the video (default 20).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fps: Option<f32>,
    /// What colours the particles: `"speed"` (default), `"pressure"`, `"density"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub color_by: Option<ColorName>,
    /// Draw the reconstructed surface in the PNG frames (default: in 3D, not in 2D).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub surface: Option<bool>,
    /// Grid spacing of the surface field in particle spacings (default ½).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub surface_grid_ratio: Option<f32>,
    /// Iso-level of the colour field for the surface (default ½).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub surface_iso: Option<f32>,
}

fn default_formats() -> Vec<Format> {
    vec![Format::Vtk, Format::Png]
}

impl Default for Output {
    fn default() -> Self {
        Self {
            every: None,
            formats: default_formats(),
            checkpoint_every: None,
            image_width: None,
            video: None,
            fps: None,
            color_by: None,
            surface: None,
            surface_grid_ratio: None,
            surface_iso: None,
        }
    }
}

/// A scene file that cannot be used: where, which field, what is wrong and what is allowed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}", self.render())]
pub struct SceneError {
    /// The file's name (or `preset NAME`).
    pub file: String,
    /// 1-based line and column of the offending text, when it is in the file.
    pub location: Option<(u32, u32)>,
    /// The field, as a path (`solver.viscosity`, `fluid[1].max`); empty for syntax errors.
    pub field: String,
    /// What is wrong and what is allowed.
    pub message: String,
    /// The line of the file, for display.
    pub line_text: Option<Box<str>>,
    /// Set on the command line by this override instead of in the file.
    pub from_override: Option<Box<str>>,
}

impl SceneError {
    fn render(&self) -> String {
        let mut out = format!("in {}", self.file);
        if let Some((line, column)) = self.location {
            out += &format!(", line {line}, column {column}");
        }
        if !self.field.is_empty() {
            out += &format!(", field `{}`", self.field);
        }
        if let Some(set) = &self.from_override {
            out += &format!(" (from --set {set})");
        }
        out += &format!(": {}", self.message);
        if let (Some(text), Some((line, column))) = (&self.line_text, self.location) {
            let gutter = line.to_string().len();
            let column = column as usize;
            out += &format!("\n {line} | {text}\n {:gutter$} | {:>column$}", "", "^");
        }
        out
    }
}

/// A field error before it is located in the file.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldError {
    /// Path of the field.
    pub field: String,
    /// What is wrong and what is allowed.
    pub message: String,
}

fn field_error(field: impl Into<String>, message: impl Into<String>) -> FieldError {
    FieldError { field: field.into(), message: message.into() }
}

/// One path segment of a field path.
#[derive(Debug, Clone, PartialEq)]
enum Segment {
    Key(String),
    Index(usize),
}

/// Splits `fluid[1].max` or `fluid.1.max` into segments.
fn parse_path(path: &str) -> Vec<Segment> {
    let mut out = Vec::new();
    for part in path.split('.') {
        let mut rest = part;
        if let Some(open) = rest.find('[') {
            let (key, indices) = rest.split_at(open);
            if !key.is_empty() {
                out.push(Segment::Key(key.to_string()));
            }
            rest = indices;
            for index in rest.split('[').filter(|s| !s.is_empty()) {
                match index.trim_end_matches(']').parse() {
                    Ok(i) => out.push(Segment::Index(i)),
                    Err(_) => out.push(Segment::Key(index.to_string())),
                }
            }
        } else if let Ok(i) = rest.parse() {
            out.push(Segment::Index(i));
        } else {
            out.push(Segment::Key(rest.to_string()));
        }
    }
    out
}

/// Byte offset → 1-based (line, column), columns in characters.
fn line_column(text: &str, offset: usize) -> (u32, u32) {
    let offset = offset.min(text.len());
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let start = before.rfind('\n').map_or(0, |i| i + 1);
    (line as u32, before[start..].chars().count() as u32 + 1)
}

/// The text of 1-based line `line`.
fn line_text(text: &str, location: Option<(u32, u32)>) -> Option<Box<str>> {
    location.and_then(|(line, _)| text.lines().nth(line as usize - 1)).map(Box::from)
}

/// The byte span of the value at `path` in the TOML `text` (or of the deepest part of the path
/// that exists).
fn span_of(text: &str, path: &[Segment]) -> Option<std::ops::Range<usize>> {
    use toml::de::{DeTable, DeValue};
    fn child<'a, 'i>(value: &'a DeValue<'i>, segment: &Segment) -> Option<&'a toml::Spanned<DeValue<'i>>> {
        match (segment, value) {
            (Segment::Key(key), DeValue::Table(table)) => {
                table.iter().find(|(k, _)| k.get_ref().as_ref() == key.as_str()).map(|(_, v)| v)
            }
            (Segment::Index(i), DeValue::Array(items)) => items.get(*i),
            _ => None,
        }
    }
    let document = DeTable::parse(text).ok()?;
    let root = DeValue::Table(document.into_inner());
    let (first, rest) = path.split_first()?;
    let mut current = child(&root, first)?;
    for segment in rest {
        match child(current.get_ref(), segment) {
            Some(next) => current = next,
            None => break,
        }
    }
    Some(current.span())
}

/// The path of the innermost field whose value (or key) spans byte `offset` of `text`.
fn path_at(text: &str, offset: usize) -> String {
    use toml::de::{DeTable, DeValue};
    // Table headers do not span their bodies, so every node is visited and the narrowest
    // span that holds the offset wins.
    fn walk(value: &DeValue<'_>, offset: usize, path: &str, best: &mut Option<(usize, String)>) {
        fn consider(best: &mut Option<(usize, String)>, span: std::ops::Range<usize>, offset: usize, name: &str) {
            if span.contains(&offset) && best.as_ref().is_none_or(|(width, _)| span.len() <= *width) {
                *best = Some((span.len(), name.to_string()));
            }
        }
        match value {
            DeValue::Table(table) => {
                for (k, v) in table.iter() {
                    let name =
                        if path.is_empty() { k.get_ref().to_string() } else { format!("{path}.{}", k.get_ref()) };
                    consider(best, k.span(), offset, &name);
                    consider(best, v.span(), offset, &name);
                    walk(v.get_ref(), offset, &name, best);
                }
            }
            DeValue::Array(items) => {
                for (i, v) in items.iter().enumerate() {
                    let name = format!("{path}[{i}]");
                    consider(best, v.span(), offset, &name);
                    walk(v.get_ref(), offset, &name, best);
                }
            }
            _ => {}
        }
    }
    let mut best = None;
    if let Ok(document) = DeTable::parse(text) {
        walk(&DeValue::Table(document.into_inner()), offset, "", &mut best);
    }
    best.map(|(_, path)| path).unwrap_or_default()
}

fn locate(file: &str, text: &str, field: &str, message: String) -> SceneError {
    let span = span_of(text, &parse_path(field));
    let location = span.as_ref().map(|s| line_column(text, s.start));
    let line_text = line_text(text, location);
    SceneError { file: file.to_string(), location, field: field.to_string(), message, line_text, from_override: None }
}

/// serde's type names in words.
fn plain_types(message: &str) -> String {
    message
        .trim()
        .replace("expected f32", "expected a number")
        .replace("expected f64", "expected a number")
        .replace("expected u64", "expected a whole number ≥ 0")
        .replace("expected u32", "expected a whole number ≥ 0")
        .replace("expected usize", "expected a whole number (2 or 3)")
}

/// Turns a TOML error (syntax, unknown key, wrong type) into a [`SceneError`].
fn toml_error(file: &str, text: &str, error: &toml::de::Error) -> SceneError {
    let location = error.span().map(|s| line_column(text, s.start));
    let line_text = line_text(text, location);
    let field = error.span().map(|s| path_at(text, s.start)).unwrap_or_default();
    SceneError {
        file: file.to_string(),
        location,
        field,
        message: plain_types(error.message()),
        line_text,
        from_override: None,
    }
}

/// Sets `path` to `value` in a TOML value, creating tables on the way.
fn set_path(target: &mut toml::Value, path: &[Segment], value: toml::Value) -> Result<(), String> {
    let Some((first, rest)) = path.split_first() else {
        *target = value;
        return Ok(());
    };
    let slot = match (first, target) {
        (Segment::Key(key), toml::Value::Table(table)) => {
            table.entry(key.clone()).or_insert_with(|| toml::Table::new().into())
        }
        (Segment::Index(i), toml::Value::Array(items)) => {
            let len = items.len();
            items.get_mut(*i).ok_or(format!("index {i} is past the end of a list of {len}"))?
        }
        (Segment::Key(key), _) => return Err(format!("`{key}` is inside a value that is not a table")),
        (Segment::Index(i), _) => return Err(format!("[{i}] indexes a value that is not a list")),
    };
    set_path(slot, rest, value)
}

/// Parses the value of an override: TOML syntax (`0.01`, `true`, `[0, 1]`, `"tait"`), or a bare
/// word taken as a string (`solver.method=muller2003`).
fn override_value(text: &str) -> toml::Value {
    let wrapped = format!("value = {text}");
    match wrapped.parse::<toml::Table>() {
        Ok(mut table) => table.remove("value").unwrap_or(toml::Value::String(text.to_string())),
        Err(_) => toml::Value::String(text.to_string()),
    }
}

impl SceneFile {
    /// Reads a scene from TOML `text` (named `file` in messages), applies the `overrides`
    /// (`key=value`, keys as paths: `solver.viscosity`, `fluid[0].max`) and checks every field.
    pub fn parse(file: &str, text: &str, overrides: &[String]) -> Result<Self, SceneError> {
        let plain: Self = toml::from_str(text).map_err(|e| toml_error(file, text, &e))?;
        let mut scene = plain;
        let mut overridden: Vec<(String, String)> = Vec::new();
        if !overrides.is_empty() {
            let table: toml::Table = toml::from_str(text).map_err(|e| toml_error(file, text, &e))?;
            let mut table = toml::Value::Table(table);
            for item in overrides {
                let bad = |message: String| SceneError {
                    file: file.to_string(),
                    location: None,
                    field: String::new(),
                    message,
                    line_text: None,
                    from_override: Some(item.as_str().into()),
                };
                let (key, value) = item
                    .split_once('=')
                    .ok_or_else(|| bad("an override is written key=value, e.g. solver.viscosity=0.01".into()))?;
                let key = key.trim();
                set_path(&mut table, &parse_path(key), override_value(value.trim()))
                    .map_err(|m| SceneError { field: key.to_string(), ..bad(format!("cannot set {key}: {m}")) })?;
                overridden.push((key.to_string(), item.clone()));
            }
            scene = Self::deserialize(table).map_err(|e| SceneError {
                file: file.to_string(),
                location: None,
                field: String::new(),
                message: plain_types(e.message()),
                line_text: None,
                from_override: Some(overrides.join(" ").into()),
            })?;
        }
        // A mesh file is found relative to the scene file's folder.
        // (A file in the current folder, a preset or standard input: the current folder.)
        let folder = std::path::Path::new(file)
            .parent()
            .filter(|f| f.is_dir() && !f.as_os_str().is_empty())
            .unwrap_or(std::path::Path::new("."));
        for region in scene.fluid.iter_mut().chain(scene.obstacles.iter_mut()) {
            if let Some(path) = region.file.as_mut() {
                if std::path::Path::new(path.as_str()).is_relative() {
                    let joined = folder.join(path.as_str());
                    let absolute =
                        std::fs::canonicalize(&joined).or_else(|_| std::path::absolute(&joined)).unwrap_or(joined);
                    *path = absolute.display().to_string();
                }
            }
        }
        if let Err(e) = scene.check() {
            let from = overridden
                .iter()
                .rev()
                .find(|(key, _)| {
                    let (a, b) = (parse_path(key), parse_path(&e.field));
                    b.starts_with(&a) || a.starts_with(&b)
                })
                .map(|(_, item)| Box::from(item.as_str()));
            let mut error = locate(file, text, &e.field, e.message);
            if from.is_some() {
                error.location = None;
                error.line_text = None;
                error.from_override = from;
            }
            return Err(error);
        }
        Ok(scene)
    }

    /// The scene as TOML (with the overrides applied), for the output folder and `resume`.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a scene file always serialises")
    }

    /// Checks every field (for the file's dimension) without sampling particles.
    pub fn check(&self) -> Result<(), FieldError> {
        match self.dimension {
            2 => self.scene::<glam::Vec2>().map(|_| ()),
            3 => self.scene::<glam::Vec3A>().map(|_| ()),
            d => Err(field_error("dimension", format!("{d} is not allowed: 2 or 3"))),
        }
    }

    /// The frame interval (s).
    pub fn frame_interval(&self) -> f64 {
        self.output.every.unwrap_or(self.duration / 50.0)
    }

    /// Volume of the fluid regions (m³, or m² in 2D), before obstacles are cut out.
    fn fluid_volume(&self) -> f64 {
        let d = self.dimension as i32;
        self.fluid
            .iter()
            .map(|r| match r.shape {
                ShapeKind::Box => match (&r.min, &r.max) {
                    (Some(lo), Some(hi)) => lo.iter().zip(hi).map(|(a, b)| (b - a).max(0.0) as f64).product(),
                    _ => 0.0,
                },
                ShapeKind::Sphere => {
                    let r = r.radius.unwrap_or(0.0) as f64;
                    if d == 2 {
                        std::f64::consts::PI * r * r
                    } else {
                        4.0 / 3.0 * std::f64::consts::PI * r.powi(3)
                    }
                }
                // A bad polygon or file is reported where the scene is checked.
                ShapeKind::Polygon => r.polygon().map_or(0.0, |s| s.volume() as f64),
                ShapeKind::Mesh => r.mesh().map_or(0.0, |s| s.volume() as f64),
            })
            .sum()
    }

    /// The particle spacing: given, or from the target count and the fluid volume.
    pub fn spacing(&self) -> Result<f32, FieldError> {
        match (self.particles.spacing, self.particles.count) {
            (Some(_), Some(_)) => Err(field_error(
                "particles",
                "give either `spacing` or `count`, not both (the spacing follows from the count)",
            )),
            (Some(dx), None) => {
                if dx > 0.0 && dx.is_finite() {
                    Ok(dx)
                } else {
                    Err(field_error("particles.spacing", format!("{dx} is not allowed: a positive length in metres")))
                }
            }
            (None, Some(count)) => {
                if count == 0 || count > MAX_PARTICLES {
                    return Err(field_error(
                        "particles.count",
                        format!("{count} is not allowed: between 1 and {MAX_PARTICLES}"),
                    ));
                }
                let volume = self.fluid_volume();
                Ok((volume / count as f64).powf(1.0 / self.dimension as f64) as f32)
            }
            (None, None) => Err(field_error(
                "particles",
                "the resolution is missing: give `spacing` (m) or `count` (target number of fluid particles) in [particles]",
            )),
        }
    }

    /// The estimated number of fluid particles (fluid volume / dx^D).
    pub fn estimated_particles(&self) -> Result<u64, FieldError> {
        let dx = self.spacing()? as f64;
        Ok((self.fluid_volume() / dx.powi(self.dimension as i32)).round() as u64)
    }

    /// Turns the file into a [`Scene`] of dimension `V::DIM`, checking every field.
    pub fn scene<V: Vector>(&self) -> Result<Scene<V>, FieldError> {
        if self.dimension != V::DIM {
            return Err(field_error("dimension", format!("{} is not allowed: 2 or 3", self.dimension)));
        }
        if !(self.duration > 0.0 && self.duration.is_finite()) {
            return Err(field_error(
                "duration",
                format!("{} is not allowed: a positive number of simulated seconds", self.duration),
            ));
        }
        let vector = |field: &str, values: &[f32]| -> Result<V, FieldError> {
            if values.len() != V::DIM {
                return Err(field_error(
                    field,
                    format!("{} numbers given: a point needs {} (one per axis)", values.len(), V::DIM),
                ));
            }
            if let Some(bad) = values.iter().find(|x| !x.is_finite()) {
                return Err(field_error(field, format!("{bad} is not allowed: finite numbers")));
            }
            Ok(V::from_fn(|a| values[a]))
        };
        let lo = vector("domain.min", &self.domain.min)?;
        let hi = vector("domain.max", &self.domain.max)?;
        if (0..V::DIM).any(|a| hi.get(a) <= lo.get(a)) {
            return Err(field_error("domain.max", "the upper corner must be above the lower corner on every axis"));
        }
        if self.fluid.is_empty() {
            return Err(field_error("fluid", "no fluid: add at least one [[fluid]] region (min/max or center/radius)"));
        }
        let region = |field: String, r: &Region| -> Result<Shape<V>, FieldError> {
            match r.shape {
                ShapeKind::Box => {
                    if let Some(other) = r.given().into_iter().find(|f| !["min", "max"].contains(f)) {
                        return Err(field_error(field, format!("a box has `min` and `max`, not `{other}`")));
                    }
                    let (Some(a), Some(b)) = (&r.min, &r.max) else {
                        return Err(field_error(field, "a box needs `min` and `max` (its corners)"));
                    };
                    let a = vector(&format!("{field}.min"), a)?;
                    let b = vector(&format!("{field}.max"), b)?;
                    if (0..V::DIM).any(|k| b.get(k) <= a.get(k)) {
                        return Err(field_error(
                            format!("{field}.max"),
                            "the upper corner must be above the lower corner on every axis",
                        ));
                    }
                    Ok(Shape::Box { lo: a, hi: b })
                }
                ShapeKind::Sphere => {
                    if let Some(other) = r.given().into_iter().find(|f| !["center", "radius"].contains(f)) {
                        return Err(field_error(field, format!("a sphere has `center` and `radius`, not `{other}`")));
                    }
                    let (Some(c), Some(radius)) = (&r.center, r.radius) else {
                        return Err(field_error(field, "a sphere needs `center` and `radius`"));
                    };
                    let center = vector(&format!("{field}.center"), c)?;
                    if !(radius > 0.0 && radius.is_finite()) {
                        return Err(field_error(
                            format!("{field}.radius"),
                            format!("{radius} is not allowed: a positive length in metres"),
                        ));
                    }
                    Ok(Shape::Sphere { center, radius })
                }
                ShapeKind::Polygon => {
                    if V::DIM != 2 {
                        return Err(field_error(
                            format!("{field}.shape"),
                            "a polygon is a 2D shape: in 3D use \"mesh\" (a closed triangle mesh from an OBJ file)",
                        ));
                    }
                    if let Some(other) = r.given().into_iter().find(|f| *f != "points") {
                        return Err(field_error(field, format!("a polygon has `points`, not `{other}`")));
                    }
                    let Some(points) = &r.points else {
                        return Err(field_error(
                            field,
                            "a polygon needs `points`: its corners in order, e.g. [[0, 0], [1, 0], [0, 1]]",
                        ));
                    };
                    for (k, p) in points.iter().enumerate() {
                        vector(&format!("{field}.points[{k}]"), p)?;
                    }
                    let surface = r.polygon().map_err(|m| field_error(format!("{field}.points"), m))?;
                    Ok(Shape::Mesh(std::sync::Arc::new(surface)))
                }
                ShapeKind::Mesh => {
                    if V::DIM != 3 {
                        return Err(field_error(
                            format!("{field}.shape"),
                            "a mesh is a 3D shape: in 2D use \"polygon\" (its `points`)",
                        ));
                    }
                    if let Some(other) = r.given().into_iter().find(|f| !["file", "scale", "offset"].contains(f)) {
                        return Err(field_error(
                            field,
                            format!("a mesh has `file`, `scale` and `offset`, not `{other}`"),
                        ));
                    }
                    if let Some(scale) = r.scale {
                        if !(scale > 0.0 && scale.is_finite()) {
                            return Err(field_error(
                                format!("{field}.scale"),
                                format!("{scale} is not allowed: a positive factor"),
                            ));
                        }
                    }
                    if let Some(offset) = &r.offset {
                        vector(&format!("{field}.offset"), offset)?;
                    }
                    let surface = r.mesh().map_err(|m| field_error(format!("{field}.file"), m))?;
                    Ok(Shape::Mesh(std::sync::Arc::new(surface)))
                }
            }
        };
        let mut fluid = Vec::new();
        for (i, r) in self.fluid.iter().enumerate() {
            let shape = region(format!("fluid[{i}]"), r)?;
            let (a, b) = shape.bounds();
            let tolerance = 1e-6 * (hi - lo).length();
            if (0..V::DIM).any(|k| a.get(k) < lo.get(k) - tolerance || b.get(k) > hi.get(k) + tolerance) {
                return Err(field_error(
                    format!("fluid[{i}]"),
                    format!(
                        "the region reaches outside the domain ({:?} to {:?}): fluid must lie inside it",
                        &self.domain.min, &self.domain.max
                    ),
                ));
            }
            fluid.push(shape);
        }
        let mut obstacles = Vec::new();
        for (i, r) in self.obstacles.iter().enumerate() {
            obstacles.push(region(format!("obstacle[{i}]"), r)?);
        }
        let spacing = self.spacing()?;
        let smallest = (0..V::DIM).map(|a| hi.get(a) - lo.get(a)).fold(f32::INFINITY, f32::min);
        if spacing > 0.5 * smallest {
            return Err(field_error(
                if self.particles.spacing.is_some() { "particles.spacing" } else { "particles.count" },
                format!("a spacing of {spacing} m is too coarse for a domain {smallest} m wide: at most half of it"),
            ));
        }
        let estimate = self.estimated_particles()?;
        if estimate > MAX_PARTICLES {
            return Err(field_error(
                if self.particles.spacing.is_some() { "particles.spacing" } else { "particles.count" },
                format!("{estimate} particles is more than the limit of {MAX_PARTICLES}: use a larger spacing"),
            ));
        }
        let mut scene = Scene::new(lo, hi, spacing, (lo, hi));
        scene.fluid = fluid;
        scene.obstacles = obstacles;
        scene.boundary = match self.domain.boundary {
            BoundaryKind::Particles => BoundaryModel::Particles,
            BoundaryKind::BoxWalls => BoundaryModel::BoxWalls,
        };
        for axis in &self.domain.periodic {
            let a = *axis as usize;
            if a >= V::DIM {
                return Err(field_error("domain.periodic", format!("{axis:?} is not an axis of a {}D scene", V::DIM)));
            }
            scene.periodic[a] = true;
        }
        for (i, wall) in self.domain.moving_walls.iter().enumerate() {
            let field = format!("domain.moving_wall[{i}]");
            let (axis, upper) = wall.side.axis_and_side();
            if axis >= V::DIM {
                return Err(field_error(
                    format!("{field}.side"),
                    format!("{:?} is not a wall of a {}D domain", wall.side, V::DIM),
                ));
            }
            if scene.periodic[axis] {
                return Err(field_error(
                    format!("{field}.side"),
                    "this axis is periodic: it has no walls to move (remove it from domain.periodic)",
                ));
            }
            if self.domain.boundary != BoundaryKind::Particles {
                return Err(field_error(
                    field,
                    "moving walls are boundary particles with a velocity: domain.boundary must be \"particles\"",
                ));
            }
            let velocity = vector(&format!("{field}.velocity"), &wall.velocity)?;
            if velocity.get(axis) != 0.0 {
                return Err(field_error(
                    format!("{field}.velocity"),
                    format!(
                        "{} m/s along the wall's normal is not allowed: a wall moves along itself only (0 on axis {})",
                        velocity.get(axis),
                        ["x", "y", "z"][axis]
                    ),
                ));
            }
            if self.domain.moving_walls[..i].iter().any(|w| w.side == wall.side) {
                return Err(field_error(format!("{field}.side"), "this wall is already given a velocity"));
            }
            scene.moving_walls.push((axis, upper, velocity));
        }
        if let Some(r) = self.domain.restitution {
            if !(0.0..=1.0).contains(&r) {
                return Err(field_error("domain.restitution", format!("{r} is not allowed: between 0 and 1")));
            }
            scene.restitution = r;
        }
        let positive = |field: &str, value: f32, what: &str| -> Result<f32, FieldError> {
            if value > 0.0 && value.is_finite() {
                Ok(value)
            } else {
                Err(field_error(field, format!("{value} is not allowed: {what}")))
            }
        };
        let at_least_zero = |field: &str, value: f32, what: &str| -> Result<f32, FieldError> {
            if value >= 0.0 && value.is_finite() {
                Ok(value)
            } else {
                Err(field_error(field, format!("{value} is not allowed: {what}")))
            }
        };
        let physics = &self.physics;
        if let Some(rho) = physics.rest_density {
            scene.rest_density = positive("physics.rest_density", rho, "a positive density in kg/m³")?;
        }
        if let Some(g) = &physics.gravity {
            scene.gravity = vector("physics.gravity", g)?;
        }
        if let Some(ramp) = physics.gravity_ramp {
            if !(ramp >= 0.0 && ramp.is_finite()) {
                return Err(field_error("physics.gravity_ramp", format!("{ramp} is not allowed: seconds ≥ 0")));
            }
            scene.gravity_ramp = ramp;
        }
        if physics.surface_tension.is_some() || physics.adhesion.is_some() {
            let sigma = at_least_zero(
                "physics.surface_tension",
                physics.surface_tension.unwrap_or(0.0),
                "a surface tension ≥ 0 in N/m (water: 0.0728)",
            )?;
            let adhesion = at_least_zero(
                "physics.adhesion",
                physics.adhesion.unwrap_or(0.0),
                "Akinci's adhesion coefficient β ≥ 0 (0 = none)",
            )?;
            let model = match physics.surface_tension_model {
                None | Some(SurfaceTensionName::Csf) => crate::solver::SurfaceTensionModel::Csf,
                Some(SurfaceTensionName::Akinci2013) => crate::solver::SurfaceTensionModel::Akinci2013,
            };
            scene.surface_tension = Some(crate::solver::SurfaceTensionOptions { sigma, model, adhesion });
        } else if physics.surface_tension_model.is_some() {
            return Err(field_error(
                "physics.surface_tension_model",
                "needs a surface tension: set `physics.surface_tension` (N/m) too, or remove it",
            ));
        }
        if let Some(ratio) = self.particles.support_ratio {
            if !(1.5..=5.0).contains(&ratio) {
                return Err(field_error(
                    "particles.support_ratio",
                    format!("{ratio} is not allowed: between 1.5 and 5 spacings (2 is the default)"),
                ));
            }
            scene.support_ratio = ratio;
        }
        let solver = &self.solver;
        scene.kernel = match solver.kernel {
            None | Some(KernelName::CubicSpline) => KernelChoice::CubicSpline,
            Some(KernelName::Muller2003) => KernelChoice::Muller2003,
            Some(KernelName::WendlandC2) => KernelChoice::WendlandC2,
        };
        let height = match physics.fluid_height {
            Some(h) => positive("physics.fluid_height", h, "a positive height in metres")?,
            None => scene.fluid_height().max(spacing),
        };
        let reference_speed = (2.0 * scene.gravity.length() * height).sqrt();
        let reference_speed = if reference_speed > 0.0 { reference_speed } else { 1.0 };
        if let Some(factor) = solver.sound_speed_factor {
            if !(factor >= 1.0 && factor.is_finite()) {
                return Err(field_error(
                    "solver.sound_speed_factor",
                    format!("{factor} is not allowed: at least 1 (10 keeps the density within about 1 %)"),
                ));
            }
            scene.sound_speed_factor = factor;
        }
        if let Some(c) = solver.sound_speed {
            positive("solver.sound_speed", c, "a positive speed in m/s")?;
            if solver.sound_speed_factor.is_some() {
                return Err(field_error("solver.sound_speed", "give `sound_speed` or `sound_speed_factor`, not both"));
            }
            scene.sound_speed_factor = c / reference_speed;
        }
        let rest_density = scene.rest_density;
        let sound_speed = scene.sound_speed_factor * reference_speed;
        let eos = solver.equation_of_state.unwrap_or(EosName::Tait);
        let equation_of_state = match (eos, solver.stiffness) {
            (EosName::Tait, None) => EquationOfState::tait(sound_speed, rest_density),
            (EosName::Linear, None) => EquationOfState::linear(sound_speed),
            (EosName::Tait, Some(b)) => EquationOfState::Tait {
                stiffness: positive("solver.stiffness", b, "a positive pressure constant B in Pa")?,
                gamma: 7,
            },
            (EosName::Linear, Some(k)) => EquationOfState::Linear {
                stiffness: positive("solver.stiffness", k, "a positive gas stiffness k in m²/s²")?,
            },
        };
        if solver.stiffness.is_some() && (solver.sound_speed.is_some() || solver.sound_speed_factor.is_some()) {
            return Err(field_error(
                "solver.stiffness",
                "give `stiffness` or the speed of sound (`sound_speed`, `sound_speed_factor`), not both: one sets the other",
            ));
        }
        if solver.stiffness.is_some() {
            scene.sound_speed_factor = equation_of_state.sound_speed(rest_density) / reference_speed;
        }
        let options = Muller2003Options {
            equation_of_state,
            pressure_force: match solver.pressure_force {
                None | Some(PressureForceName::Symmetric) => PressureForce::Symmetric,
                Some(PressureForceName::Muller2003) => PressureForce::Muller2003,
            },
            clamp_negative_pressure: solver.clamp_negative_pressure.unwrap_or(true),
            viscosity: at_least_zero(
                "solver.viscosity",
                solver.viscosity.unwrap_or(1e-3),
                "a dynamic viscosity ≥ 0 in Pa·s",
            )?,
            viscosity_model: match solver.viscosity_model {
                None | Some(ViscosityName::Muller2003) => ViscosityModel::Muller2003,
                Some(ViscosityName::Morris1997) => ViscosityModel::Morris1997,
            },
            artificial_viscosity: at_least_zero(
                "solver.artificial_viscosity",
                solver.artificial_viscosity.unwrap_or(0.05),
                "α ≥ 0 (0.01–0.1 is usual)",
            )?,
            xsph: solver.xsph.unwrap_or(0.5),
            particle_shifting: solver.particle_shifting.unwrap_or(0.0),
        };
        if !scene.moving_walls.is_empty() && options.viscosity_model != ViscosityModel::Morris1997 {
            return Err(field_error(
                "solver.viscosity_model",
                "moving walls act through the Morris viscosity's no-slip walls: set viscosity_model = \"morris1997\"",
            ));
        }
        if !(0.0..=10.0).contains(&options.particle_shifting) {
            return Err(field_error(
                "solver.particle_shifting",
                format!(
                    "{} is not allowed: between 0 (off) and 10 (2 is the literature's value)",
                    options.particle_shifting
                ),
            ));
        }
        if !(0.0..=1.0).contains(&options.xsph) {
            return Err(field_error("solver.xsph", format!("{} is not allowed: between 0 and 1", options.xsph)));
        }
        scene.solver = SolverChoice::Custom(options);
        scene.method = self.method()?;
        if solver.time_step.is_some() && solver.cfl.is_some() {
            return Err(field_error("solver.time_step", "give a fixed `time_step` or a `cfl` number, not both"));
        }
        if let Some(dt) = solver.time_step {
            scene.time_step = Some(TimeStep::Fixed(positive("solver.time_step", dt, "a positive time step in s")?));
        }
        if let Some(cfl) = solver.cfl {
            if !(cfl > 0.0 && cfl <= 1.0) {
                return Err(field_error("solver.cfl", format!("{cfl} is not allowed: between 0 and 1 (0.2 default)")));
            }
            let typical = cfl * scene.support_ratio * spacing / sound_speed;
            scene.time_step = Some(TimeStep::Adaptive { cfl, min: 1e-4 * typical, max: 0.01 });
        }
        if let Some(skin) = solver.neighbor_skin {
            if !(0.0..=1.0).contains(&skin) {
                return Err(field_error(
                    "solver.neighbor_skin",
                    format!("{skin} is not allowed: a fraction of the support radius between 0 and 1"),
                ));
            }
            scene.neighbor_skin = Some(skin);
        }
        let output = &self.output;
        let interval = self.frame_interval();
        if !(interval > 0.0 && interval.is_finite()) {
            return Err(field_error(
                "output.every",
                format!("{interval} is not allowed: a positive number of simulated seconds"),
            ));
        }
        if let Some(c) = output.checkpoint_every {
            if !(c > 0.0 && c.is_finite()) {
                return Err(field_error(
                    "output.checkpoint_every",
                    format!("{c} is not allowed: a positive number of simulated seconds"),
                ));
            }
        }
        if let Some(r) = output.surface_grid_ratio {
            if !(0.1..=4.0).contains(&r) {
                return Err(field_error(
                    "output.surface_grid_ratio",
                    format!("{r} is not allowed: 0.1 to 4 particle spacings (½ is the default)"),
                ));
            }
        }
        if let Some(iso) = output.surface_iso {
            if !(iso > 0.0 && iso < 1.0) {
                return Err(field_error(
                    "output.surface_iso",
                    format!("{iso} is not allowed: between 0 and 1 (½ is the free surface)"),
                ));
            }
        }
        if let Some(fps) = output.fps {
            if !(fps > 0.0 && fps <= 100.0) {
                return Err(field_error("output.fps", format!("{fps} is not allowed: 0 to 100 frames per second")));
            }
        }
        if let Some(w) = output.image_width {
            if !(16..=8192).contains(&w) {
                return Err(field_error("output.image_width", format!("{w} is not allowed: 16 to 8192 pixels")));
            }
        }
        scene.parameters().map_err(setup_field)?;
        Ok(scene)
    }
}

impl SceneFile {
    /// The pressure solver of `[solver]`, its options checked.
    fn method(&self) -> Result<crate::scene::Method, FieldError> {
        let solver = &self.solver;
        let dfsph_fields = [
            ("max_density_error", solver.max_density_error.is_some()),
            ("max_peak_density_error", solver.max_peak_density_error.is_some()),
            ("max_divergence_error", solver.max_divergence_error.is_some()),
            ("max_iterations", solver.max_iterations.is_some()),
            ("divergence_solver", solver.divergence_solver.is_some()),
            ("warm_start", solver.warm_start.is_some()),
            ("negative_pressure", solver.negative_pressure.is_some()),
            ("relaxation", solver.relaxation.is_some()),
            ("continuity_density", solver.continuity_density.is_some()),
            ("wall_hydrostatic", solver.wall_hydrostatic.is_some()),
        ];
        if solver.method == Method::Muller2003 {
            if let Some((name, _)) = dfsph_fields.iter().find(|(_, set)| *set) {
                return Err(field_error(
                    format!("solver.{name}"),
                    "is an option of DFSPH: set `method = \"dfsph\"` too, or remove it",
                ));
            }
            return Ok(crate::scene::Method::Muller2003);
        }
        let defaults = DfsphOptions::default();
        let fraction = |name: &str, value: Option<f32>, default: f32| -> Result<f32, FieldError> {
            let value = value.unwrap_or(default);
            if !(value > 0.0 && value < 0.1) {
                return Err(field_error(
                    format!("solver.{name}"),
                    format!(
                        "{value} is not allowed: a fraction between 0 and 0.1 (default {default}, i.e. {} %)",
                        default * 100.0
                    ),
                ));
            }
            Ok(value)
        };
        let options = DfsphOptions {
            max_density_error: fraction("max_density_error", solver.max_density_error, defaults.max_density_error)?,
            max_peak_density_error: fraction(
                "max_peak_density_error",
                solver.max_peak_density_error,
                defaults.max_peak_density_error,
            )?,
            max_divergence_error: fraction(
                "max_divergence_error",
                solver.max_divergence_error,
                defaults.max_divergence_error,
            )?,
            max_iterations: solver.max_iterations.unwrap_or(defaults.max_iterations),
            divergence_solver: solver.divergence_solver.unwrap_or(defaults.divergence_solver),
            warm_start: solver.warm_start.unwrap_or(defaults.warm_start),
            negative_pressure: solver.negative_pressure.unwrap_or(defaults.negative_pressure),
            relaxation: solver.relaxation.unwrap_or(defaults.relaxation),
            continuity_density: solver.continuity_density.unwrap_or(defaults.continuity_density),
            wall_hydrostatic: solver.wall_hydrostatic.unwrap_or(defaults.wall_hydrostatic),
        };
        if !(options.relaxation > 0.0 && options.relaxation <= 1.0) {
            return Err(field_error(
                "solver.relaxation",
                format!(
                    "{} is not allowed: a weight above 0 and at most 1 (default 1; 0.5 where the solve diverges)",
                    options.relaxation
                ),
            ));
        }
        if options.max_peak_density_error < options.max_density_error {
            return Err(field_error(
                "solver.max_peak_density_error",
                "is below `max_density_error`: the largest error cannot be below the mean",
            ));
        }
        if !(1..=10_000).contains(&options.max_iterations) {
            return Err(field_error(
                "solver.max_iterations",
                format!("{} is not allowed: 1 to 10000 (default 300)", options.max_iterations),
            ));
        }
        Ok(crate::scene::Method::Dfsph(options))
    }
}

/// The scene-file field behind a [`SetupError`] of [`Scene::build`].
pub fn setup_field(error: SetupError) -> FieldError {
    let field = match &error {
        SetupError::InvalidParameter { field, .. } => match *field {
            "spacing" => "particles.spacing".to_string(),
            "support_ratio" => "particles.support_ratio".to_string(),
            "rest_density" => "physics.rest_density".to_string(),
            "gravity" => "physics.gravity".to_string(),
            "fluid_height" => "physics.fluid_height".to_string(),
            "gravity_ramp" => "physics.gravity_ramp".to_string(),
            "surface_tension" => "physics.surface_tension".to_string(),
            "adhesion" => "physics.adhesion".to_string(),
            "restitution" => "domain.restitution".to_string(),
            "periodic" => "domain.periodic".to_string(),
            other => format!("solver.{other}"),
        },
        SetupError::NoFluid { .. } => "fluid".to_string(),
        SetupError::FluidOutsideDomain { index, .. } => format!("fluid[{index}]"),
        SetupError::OverlappingFluid { second, .. } => format!("fluid[{second}]"),
        SetupError::TooManyParticles { .. } => "particles".to_string(),
        SetupError::Grid(_) => "domain".to_string(),
    };
    FieldError { field, message: error.to_string() }
}

/// Locates a [`FieldError`] (for example from building the scene) in the file's text.
pub fn locate_field(file: &str, text: &str, error: FieldError) -> SceneError {
    locate(file, text, &error.field, error.message)
}

#[cfg(test)]
mod tests {
    use super::*;

    const TANK: &str = r#"
dimension = 2
duration = 1.0

[domain]
min = [0.0, 0.0]
max = [1.0, 1.0]

[particles]
spacing = 0.05

[[fluid]]
min = [0.0, 0.0]
max = [1.0, 0.5]
"#;

    #[test]
    fn mesh_and_polygon_obstacles_read_from_the_scene_file() {
        // 3D: a cube OBJ beside the scene file, scaled and moved, samples as the box would.
        let dir = std::env::temp_dir().join(format!("eddy-mesh-test-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("meshes")).unwrap();
        std::fs::write(dir.join("meshes/cube.obj"), crate::mesh::tests::CUBE_OBJ).unwrap();
        let tank = |obstacle: &str| {
            format!(
                "dimension = 3\nduration = 0.1\n[domain]\nmin = [0, 0, 0]\nmax = [1, 1, 1]\n[particles]\nspacing = 0.05\n\
                 [[fluid]]\nmin = [0, 0, 0]\nmax = [1, 0.5, 1]\n[[obstacle]]\n{obstacle}\n"
            )
        };
        let path = dir.join("scene.toml");
        let label = path.display().to_string();
        let mesh = SceneFile::parse(
            &label,
            &tank("shape = \"mesh\"\nfile = \"meshes/cube.obj\"\nscale = 0.2\noffset = [0.4, 0, 0.4]"),
            &[],
        )
        .unwrap();
        let file = mesh.obstacles[0].file.clone().unwrap();
        assert!(std::path::Path::new(&file).is_absolute(), "{file}");
        let solid = SceneFile::parse(&label, &tank("min = [0.4, 0, 0.4]\nmax = [0.6, 0.2, 0.6]"), &[]).unwrap();
        let (a, b) = (
            mesh.scene::<glam::Vec3A>().unwrap().build().unwrap(),
            solid.scene::<glam::Vec3A>().unwrap().build().unwrap(),
        );
        assert_eq!(a.fluid.len(), b.fluid.len());
        assert_eq!(a.boundary.position, b.boundary.position);
        // The saved scene finds the file from anywhere.
        assert!(SceneFile::parse("elsewhere/scene.toml", &mesh.to_toml(), &[]).is_ok());

        // 2D: a polygon square is the box.
        let poly = TANK.to_string()
            + "[[obstacle]]\nshape = \"polygon\"\npoints = [[0.4, 0.0], [0.6, 0.0], [0.6, 0.2], [0.4, 0.2]]\n";
        let boxed = TANK.to_string() + "[[obstacle]]\nmin = [0.4, 0.0]\nmax = [0.6, 0.2]\n";
        let (a, b) = (
            SceneFile::parse("p.toml", &poly, &[]).unwrap().scene::<glam::Vec2>().unwrap().build().unwrap(),
            SceneFile::parse("b.toml", &boxed, &[]).unwrap().scene::<glam::Vec2>().unwrap().build().unwrap(),
        );
        assert_eq!(a.fluid.len(), b.fluid.len());
        assert_eq!(a.boundary.position, b.boundary.position);

        // A polygon fluid region fills as the box does, and its area sets the spacing from a count.
        let fill = |region: &str| {
            let text = TANK
                .replace("[[fluid]]\nmin = [0.0, 0.0]\nmax = [1.0, 0.5]", region)
                .replace("spacing = 0.05", "count = 200");
            let file = SceneFile::parse("f.toml", &text, &[]).unwrap();
            (file.spacing().unwrap(), file.scene::<glam::Vec2>().unwrap().build().unwrap().fluid.position)
        };
        let square = fill("[[fluid]]\nshape = \"polygon\"\npoints = [[0, 0], [1, 0], [1, 0.5], [0, 0.5]]");
        assert_eq!(square, fill("[[fluid]]\nmin = [0.0, 0.0]\nmax = [1.0, 0.5]"));
        assert!((square.0 - 0.05).abs() < 1e-6, "{}", square.0);
        let triangle = fill("[[fluid]]\nshape = \"polygon\"\npoints = [[0, 0], [1, 0], [0, 1]]");
        assert!(
            triangle.1.iter().all(|p| p.x + p.y <= 1.0 + 1e-5) && triangle.1.len().abs_diff(200) < 20,
            "{}",
            triangle.1.len()
        );

        // Bad input names the field and what is allowed.
        let cases = [
            (tank("shape = \"mesh\"\nfile = \"missing.obj\""), "obstacle[0].file", "reading the mesh file"),
            (
                tank("shape = \"mesh\"\nfile = \"meshes/cube.obj\"\nscale = -1"),
                "obstacle[0].scale",
                "a positive factor",
            ),
            (tank("shape = \"mesh\"\nfile = \"meshes/cube.obj\"\nradius = 1"), "obstacle[0]", "not `radius`"),
            (tank("shape = \"polygon\"\npoints = [[0, 0], [1, 0], [0, 1]]"), "obstacle[0].shape", "in 3D use \"mesh\""),
            (
                TANK.to_string() + "[[obstacle]]\nshape = \"mesh\"\nfile = \"x.obj\"\n",
                "obstacle[0].shape",
                "in 2D use \"polygon\"",
            ),
            (
                TANK.to_string() + "[[obstacle]]\nshape = \"polygon\"\npoints = [[0, 0], [1, 0]]\n",
                "obstacle[0].points",
                "at least 3",
            ),
            (
                TANK.to_string() + "[[obstacle]]\nmin = [0, 0]\nmax = [1, 1]\npoints = [[0, 0]]\n",
                "obstacle[0]",
                "not `points`",
            ),
        ];
        for (text, field, message) in cases {
            let e = SceneFile::parse(&label, &text, &[]).unwrap_err();
            assert_eq!(e.field, field, "{e}");
            assert!(e.message.contains(message), "{e}");
        }
        std::fs::write(dir.join("meshes/open.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
        let e = SceneFile::parse(&label, &tank("shape = \"mesh\"\nfile = \"meshes/open.obj\""), &[]).unwrap_err();
        assert!(e.message.contains("open.obj, line 4: the mesh is not closed"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_minimal_file_builds() {
        let file = SceneFile::parse("tank.toml", TANK, &[]).unwrap();
        let world = file.scene::<glam::Vec2>().unwrap().build().unwrap();
        assert_eq!(world.fluid.len(), 200);
    }

    #[test]
    fn errors_point_at_the_line() {
        let bad = TANK.replace("spacing = 0.05", "spacing = -0.05");
        let e = SceneFile::parse("tank.toml", &bad, &[]).unwrap_err();
        assert_eq!(e.location.map(|l| l.0), Some(10), "{e}");
        assert_eq!(e.field, "particles.spacing");
        let text = e.to_string();
        assert!(text.contains("tank.toml, line 10") && text.contains("positive length"), "{text}");
    }

    #[test]
    fn overrides_set_any_field_and_are_blamed() {
        let file =
            SceneFile::parse("t", TANK, &["solver.viscosity=0.01".into(), "fluid[0].max=[0.5, 0.5]".into()]).unwrap();
        assert_eq!(file.solver.viscosity, Some(0.01));
        assert_eq!(file.fluid[0].max, Some(vec![0.5, 0.5]));
        let e = SceneFile::parse("t", TANK, &["particles.spacing=0".into()]).unwrap_err();
        assert_eq!(e.from_override.as_deref(), Some("particles.spacing=0"), "{e}");
    }

    #[test]
    fn dfsph_is_selected_and_its_options_checked() {
        let file = SceneFile::parse(
            "t",
            TANK,
            &[
                "solver.method=dfsph".into(),
                "solver.max_density_error=0.001".into(),
                "solver.warm_start=false".into(),
                "solver.negative_pressure=true".into(),
                "solver.relaxation=0.25".into(),
                "solver.continuity_density=true".into(),
                "solver.wall_hydrostatic=false".into(),
            ],
        )
        .unwrap();
        match file.scene::<glam::Vec2>().unwrap().method {
            crate::scene::Method::Dfsph(o) => {
                assert_eq!(o.max_density_error, 0.001);
                assert!(!o.warm_start && o.divergence_solver && o.negative_pressure);
                assert_eq!(o.relaxation, 0.25);
                assert!(o.continuity_density);
                assert!(!o.wall_hydrostatic);
            }
            other => panic!("{other:?}"),
        }
        for (set, field, says) in [
            ("solver.max_iterations=5", "solver.max_iterations", "option of DFSPH"),
            ("solver.method=dfsph\nsolver.max_density_error=0.5", "solver.max_density_error", "between 0 and 0.1"),
            ("solver.method=dfsph\nsolver.max_iterations=0", "solver.max_iterations", "1 to 10000"),
            ("solver.method=dfsph\nsolver.relaxation=1.5", "solver.relaxation", "at most 1"),
            ("solver.method=dfsph\nsolver.relaxation=0", "solver.relaxation", "above 0"),
            ("solver.negative_pressure=true", "solver.negative_pressure", "option of DFSPH"),
            ("solver.method=dfsph\nsolver.max_peak_density_error=0.0001", "solver.max_peak_density_error", "below"),
            // A bad name is a syntax error of the override, blamed on it.
            ("solver.method=sph", "", "expected `muller2003` or `dfsph`"),
        ] {
            let overrides: Vec<String> = set.split('\n').map(String::from).collect();
            let e = SceneFile::parse("t", TANK, &overrides).unwrap_err();
            assert_eq!(e.field, field, "{e}");
            assert!(e.to_string().contains(says), "{e}");
        }
    }

    #[test]
    fn every_preset_runs_with_dfsph() {
        for preset in crate::scene::presets::PRESETS {
            let file = SceneFile::parse(preset.name, preset.text, &["solver.method=dfsph".into()])
                .unwrap_or_else(|e| panic!("{e}"));
            fn steps<V: crate::Vector>(file: &SceneFile, name: &str, coarser: f32) {
                let mut scene = file.scene::<V>().unwrap();
                scene.spacing *= coarser;
                let mut world = scene.build().unwrap();
                for _ in 0..3 {
                    let report = world.step().unwrap_or_else(|e| panic!("{name}: {e}"));
                    assert!(report.pressure_solver.is_some(), "{name}");
                }
            }
            if file.dimension == 2 {
                steps::<glam::Vec2>(&file, preset.name, 2.0);
            } else {
                steps::<glam::Vec3A>(&file, preset.name, 3.0);
            }
        }
    }

    #[test]
    fn round_trip_through_toml() {
        let file =
            SceneFile::parse("t", TANK, &["solver.kernel=muller2003".into(), "output.formats=['ply']".into()]).unwrap();
        let again = SceneFile::parse("t", &file.to_toml(), &[]).unwrap();
        assert_eq!(file, again);
    }

    const COUETTE: &str = r#"
dimension = 2
duration = 0.1

[domain]
min = [0.0, 0.0]
max = [0.01, 0.01]
periodic = ["x"]

[[domain.moving_wall]]
side = "+y"
velocity = [0.001, 0.0]

[particles]
spacing = 0.0005

[physics]
gravity = [0.0, 0.0]

[[fluid]]
min = [0.0, 0.0]
max = [0.01, 0.01]

[solver]
viscosity_model = "morris1997"
"#;

    #[test]
    fn a_moving_wall_gives_its_boundary_particles_a_velocity() {
        let file = SceneFile::parse("couette.toml", COUETTE, &[]).unwrap();
        let scene = file.scene::<glam::Vec2>().unwrap();
        assert_eq!(scene.moving_walls, vec![(1, true, glam::Vec2::new(0.001, 0.0))]);
        let world = scene.build().unwrap();
        let moving = world.boundary.velocity.iter().filter(|v| **v == glam::Vec2::new(0.001, 0.0)).count();
        let above = world.boundary.position.iter().filter(|x| x.y > 0.01).count();
        assert!(moving > 0 && moving == above, "{moving} moving, {above} above the top");
        assert_eq!(file, SceneFile::parse("t", &file.to_toml(), &[]).unwrap(), "round trip");
    }

    #[test]
    fn moving_walls_are_checked() {
        let error = |from: &str, to: &str| {
            let text = COUETTE.replace(from, to);
            match SceneFile::parse("couette.toml", &text, &[]) {
                Err(e) => e,
                Ok(file) => {
                    let e = file.scene::<glam::Vec2>().unwrap_err();
                    locate_field("couette.toml", &text, e)
                }
            }
        };
        let cases = [
            (
                "velocity = [0.001, 0.0]",
                "velocity = [0.001, 0.002]",
                "domain.moving_wall[0].velocity",
                "moves along itself",
            ),
            ("side = \"+y\"", "side = \"+x\"", "domain.moving_wall[0].side", "periodic"),
            ("side = \"+y\"", "side = \"+z\"", "domain.moving_wall[0].side", "2D domain"),
            ("side = \"+y\"", "side = \"top\"", "domain.moving_wall", "unknown variant"),
            ("viscosity_model = \"morris1997\"", "", "solver.viscosity_model", "morris1997"),
            ("velocity = [0.001, 0.0]", "velocity = [0.001]", "domain.moving_wall[0].velocity", "needs 2"),
        ];
        for (from, to, field, message) in cases {
            let e = error(from, to);
            assert!(e.field.starts_with(field) && e.to_string().contains(message), "{to}: {e}");
            assert!(e.location.is_some(), "{to}: no line in {e}");
        }
    }

    #[test]
    fn paths_parse_both_ways() {
        assert_eq!(parse_path("fluid[1].max"), parse_path("fluid.1.max"));
        assert_eq!(line_column("a\nbc", 3), (2, 2));
    }
}
