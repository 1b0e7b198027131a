//! The scene file's format: the serde types of its sections, with `deny_unknown_fields`
//! (syntax errors, unknown keys and wrong types come back with toml's byte span).

use serde::{Deserialize, Serialize};

/// A scene file. Sections: `[domain]`, `[particles]`, `[physics]`, `[[fluid]]`,
/// `[[obstacle]]`, `[[body]]`, `[[emitter]]`, `[[sink]]`, `[solver]`, `[output]`; `dimension`
/// and `duration` at the top.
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
    /// Rigid bodies moved by the fluid (a region's shape keys plus `density` or `mass`,
    /// `velocity`, `angular_velocity`, `fixed`).
    #[serde(default, rename = "body", skip_serializing_if = "Vec::is_empty")]
    pub bodies: Vec<Region>,
    /// Faces that create fluid ([`crate::emitters`]).
    #[serde(default, rename = "emitter", skip_serializing_if = "Vec::is_empty")]
    pub emitters: Vec<EmitterTable>,
    /// Regions and open faces of the domain that remove fluid.
    #[serde(default, rename = "sink", skip_serializing_if = "Vec::is_empty")]
    pub sinks: Vec<SinkTable>,
    /// The solver and its options.
    #[serde(default)]
    pub solver: SolverSection,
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
/// wall's velocity), so the solver needs `viscosity_model = "morris1997"` (the default).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MovingWall {
    /// Which wall: `"-x"`, `"+x"`, `"-y"`, `"+y"`, `"-z"`, `"+z"` (`"+y"`: the top, y = max).
    pub side: WallSide,
    /// Its velocity (m/s), one number per axis; zero along the wall's normal axis.
    pub velocity: Vec<f32>,
}

/// `[[emitter]]`: a face that creates fluid at `velocity` (normal to the face), from `start` to
/// `stop`: a segment `width` long in 2D, a rectangle `width` × `height` or a disc of `radius`
/// in 3D ([`crate::emitters::Face`] says which tangent each side runs along).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EmitterTable {
    /// Centre of the face (m).
    pub center: Vec<f32>,
    /// Inflow velocity (m/s).
    pub velocity: Vec<f32>,
    /// The face's width (m): the segment in 2D, the rectangle's first side in 3D.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub width: Option<f32>,
    /// The rectangle's second side (m, 3D).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub height: Option<f32>,
    /// A disc's radius (m), instead of `width` and `height`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f32>,
    /// When it starts (s), default 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<f64>,
    /// When it stops (s), default never.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop: Option<f64>,
}

/// `[[sink]]`: where fluid is removed: `face = "+x"` (that face of the domain made open), or a
/// region's shape keys (`shape`, `min`/`max`, `center`/`radius`, `points`, `file`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SinkTable {
    /// An open face of the domain: `"-x"`, `"+x"`, `"-y"`, `"+y"`, `"-z"`, `"+z"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub face: Option<WallSide>,
    /// A region's shape (`"box"` default, `"sphere"`, `"polygon"`, `"mesh"`).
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
    /// Corners of a polygon (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub points: Option<Vec<Vec<f32>>>,
    /// A mesh's OBJ file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file: Option<String>,
    /// A mesh's scale factor.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale: Option<f32>,
    /// A mesh's offset (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offset: Option<Vec<f32>>,
}

impl SinkTable {
    /// The region its shape keys describe.
    pub(super) fn region(&self) -> Region {
        Region {
            shape: self.shape,
            min: self.min.clone(),
            max: self.max.clone(),
            center: self.center.clone(),
            radius: self.radius,
            points: self.points.clone(),
            file: self.file.clone(),
            scale: self.scale,
            offset: self.offset.clone(),
            ..Region::default()
        }
    }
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

/// `[[fluid]]`, `[[obstacle]]` and `[[body]]`: a box (`min`, `max`), a sphere (`center`,
/// `radius`), a polygon (2D: `points`) or a triangle mesh (3D: `file`, `scale`, `offset`); a
/// body's keys besides (`density` or `mass`, `velocity`, `angular_velocity`, `fixed`, `hinge`,
/// `hinge_axis`, `kinematic`).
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
    /// A mesh's OBJ file (or `eddy:NAME`, a mesh shipped with eddy:
    /// [`crate::scene::presets::MESHES`]); a relative path is relative to the scene file's folder (made absolute
    /// when the scene is read, so the run's saved `scene.toml` finds it too).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file: Option<String>,
    /// A mesh's scale factor (default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale: Option<f32>,
    /// A mesh's offset (m), added after the scale (default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offset: Option<Vec<f32>>,
    /// A body's density (kg/m³; kg/m² in 2D).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub density: Option<f32>,
    /// A body's mass (kg; kg per metre of depth in 2D), instead of `density`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass: Option<f32>,
    /// A body's initial velocity (m/s), default at rest.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity: Option<Vec<f32>>,
    /// A body's initial angular velocity (rad/s): one number in 2D (about z), three in 3D.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angular_velocity: Option<Vec<f32>>,
    /// What a body may not do: `"x"`, `"y"`, `"z"` (move along that axis), `"rotation"` (turn).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fixed: Option<Vec<String>>,
    /// A body's hinge (m): the point of the scene it turns about, and is held at.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hinge: Option<Vec<f32>>,
    /// The hinge's axis (3D, default z).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hinge_axis: Option<Vec<f32>>,
    /// A kinematic body: it moves at its `velocity` and `angular_velocity` whatever acts on it
    /// (a gate, a paddle); `density` and `mass` are then optional (not used).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kinematic: Option<bool>,
}

impl Region {
    /// The fields given, for the message when one does not belong to the shape.
    pub(super) fn given(&self) -> Vec<&'static str> {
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
            ("density", self.density.is_some()),
            ("mass", self.mass.is_some()),
            ("velocity", self.velocity.is_some()),
            ("angular_velocity", self.angular_velocity.is_some()),
            ("fixed", self.fixed.is_some()),
            ("hinge", self.hinge.is_some()),
            ("hinge_axis", self.hinge_axis.is_some()),
            ("kinematic", self.kinematic.is_some()),
        ] {
            if set {
                out.push(name);
            }
        }
        out
    }

    /// The polygon through `points`. Missing coordinates read as 0 here; [`super::SceneFile::scene`]
    /// checks them, with the field, before it asks.
    pub(super) fn polygon(&self) -> Result<crate::solid::SolidMesh, String> {
        let points: Vec<[f32; 2]> =
            self.points.iter().flatten().map(|p| [coordinate(p, 0), coordinate(p, 1)]).collect();
        crate::solid::SolidMesh::polygon("points", &points).map_err(|e| e.message)
    }

    /// The OBJ file's mesh, scaled and moved.
    pub(super) fn mesh(&self) -> Result<crate::solid::SolidMesh, String> {
        let path = self.file.as_deref().ok_or("a mesh needs `file` (a Wavefront OBJ file)")?;
        let text = match crate::scene::presets::shipped_mesh(path) {
            Some(shipped) => shipped?.to_string(),
            None => std::fs::read_to_string(path).map_err(|e| format!("reading the mesh file {path}: {e}"))?,
        };
        let surface = crate::solid::SolidMesh::from_obj(path, &text).map_err(|e| e.to_string())?;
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

/// `[solver]`: the method and its options; every option left out takes its default
/// ([`crate::params::WcsphOptions::default`], [`crate::params::DfsphOptions::default`],
/// [`crate::params::ForceOptions::default`]).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverSection {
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
    /// Both solvers: give the walls' mirrored pressure its hydrostatic part,
    /// p_b = p_i + ρ0 g·(x_b − x_i) (default true under DFSPH, false under WCSPH).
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
    /// `"morris1997"` (default: consistent, no-slip walls) or `"muller2003"` (the seed's
    /// Laplacian, fluid–fluid only: the walls slip).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub viscosity_model: Option<ViscosityName>,
    /// Monaghan's artificial viscosity α (default 0.05).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub artificial_viscosity: Option<f32>,
    /// WCSPH: apply it to the fluid–wall pairs too (default true; false: fluid pairs only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wall_artificial_viscosity: Option<bool>,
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
    /// CFL number of the adaptive step (default 0.2; 0.25 under DFSPH).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cfl: Option<f32>,
    /// Verlet skin of the neighbour lists, fraction of h (default 0.1; 0 under DFSPH).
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

pub(super) fn default_formats() -> Vec<Format> {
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
