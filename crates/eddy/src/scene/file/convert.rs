//! A scene file into a [`Scene`], section by section: types are converted and fields located
//! here; the physical parameters' ranges are [`crate::params`]'s (its errors are mapped back to
//! their fields by [`super::setup_field`]).

use super::errors::{field_error, FieldError};
use super::schema::*;
use super::{setup_field, SceneFile};
use crate::bodies::{Body, BodyMass, Hinge};
use crate::boundary::Shape;
use crate::emitters::{Emitter, Face, Sink};
use crate::kernel::KernelChoice;
use crate::params::Solver;
use crate::params::{
    check_particle_count, DfsphOptions, EosKind, ForceOptions, PressureForce, SoundSpeed, SurfaceTensionModel,
    SurfaceTensionOptions, TimeStep, ViscosityModel, WcsphOptions, MAX_PARTICLES,
};
use crate::scene::{BoundaryModel, Scene};
use crate::vector::Vector;

/// `values` as a point of `V`, or which field is wrong.
/// The keys only a `[[body]]` has.
const BODY_KEYS: [&str; 8] =
    ["density", "mass", "velocity", "angular_velocity", "fixed", "hinge", "hinge_axis", "kinematic"];

impl Region {
    /// A region that is not a body has none of a body's keys.
    fn not_a_body(&self, field: &str) -> Result<(), FieldError> {
        match self.given().into_iter().find(|f| BODY_KEYS.contains(f)) {
            Some(key) => Err(field_error(
                format!("{field}.{key}"),
                format!("`{key}` belongs to a [[body]] (a rigid body the fluid moves), not here"),
            )),
            None => Ok(()),
        }
    }

    /// The rigid body of a `[[body]]` table named `field`.
    fn body<V: Vector>(&self, field: &str) -> Result<Body<V>, FieldError> {
        let shape = self.shape::<V>(field)?;
        let positive = |key: &str, x: f32| {
            if x > 0.0 && x.is_finite() {
                Ok(x)
            } else {
                Err(field_error(format!("{field}.{key}"), format!("{x} is not allowed: a finite value > 0")))
            }
        };
        let mass = match (self.density, self.mass) {
            (Some(rho), None) => BodyMass::Density(positive("density", rho)?),
            (None, Some(m)) => BodyMass::Mass(positive("mass", m)?),
            (Some(_), Some(_)) => {
                return Err(field_error(format!("{field}.mass"), "give `density` or `mass`, not both"));
            }
            // A kinematic body's mass is not used.
            (None, None) if self.kinematic == Some(true) => BodyMass::Density(1.0),
            (None, None) => {
                return Err(field_error(field, "a body needs `density` (kg/m³; kg/m² in 2D) or `mass` (kg)"));
            }
        };
        let mut body = Body::new(shape, 1.0);
        body.mass = mass;
        if let Some(v) = &self.velocity {
            body.velocity = vector(&format!("{field}.velocity"), v)?;
        }
        if let Some(w) = &self.angular_velocity {
            let field = format!("{field}.angular_velocity");
            let needed = if V::DIM == 2 { 1 } else { 3 };
            if w.len() != needed {
                return Err(field_error(
                    field,
                    format!("{} numbers given: {needed} needed (2D: one, about z; 3D: one per axis)", w.len()),
                ));
            }
            if let Some(bad) = w.iter().find(|x| !x.is_finite()) {
                return Err(field_error(field, format!("{bad} is not allowed: finite numbers")));
            }
            body.angular_velocity = if V::DIM == 2 { [0.0, 0.0, w[0]] } else { [w[0], w[1], w[2]] };
        }
        for (k, what) in self.fixed.iter().flatten().enumerate() {
            match what.as_str() {
                "x" => body.fixed_translation[0] = true,
                "y" => body.fixed_translation[1] = true,
                "z" if V::DIM == 3 => body.fixed_translation[2] = true,
                "rotation" => body.fixed_rotation = true,
                other => {
                    let axes = if V::DIM == 2 { "\"x\", \"y\"" } else { "\"x\", \"y\", \"z\"" };
                    return Err(field_error(
                        format!("{field}.fixed[{k}]"),
                        format!("\"{other}\" is not allowed: {axes} (no motion along it) or \"rotation\""),
                    ));
                }
            }
        }
        if let Some(point) = &self.hinge {
            let point = vector(&format!("{field}.hinge"), point)?;
            let axis = match &self.hinge_axis {
                None => [0.0, 0.0, 1.0],
                Some(_) if V::DIM == 2 => {
                    return Err(field_error(
                        format!("{field}.hinge_axis"),
                        "a 2D body turns about z: a hinge axis is for 3D scenes",
                    ));
                }
                Some(a) => {
                    let a: V = vector(&format!("{field}.hinge_axis"), a)?;
                    if a.length() == 0.0 {
                        return Err(field_error(format!("{field}.hinge_axis"), "a direction, not zero"));
                    }
                    a.to_xyz()
                }
            };
            body.hinge = Some(Hinge { point, axis });
        } else if self.hinge_axis.is_some() {
            return Err(field_error(format!("{field}.hinge_axis"), "a hinge axis needs its `hinge` point"));
        }
        if self.kinematic == Some(true) {
            if let Some(key) = [("fixed", self.fixed.is_some()), ("hinge", self.hinge.is_some())]
                .into_iter()
                .find_map(|(key, given)| given.then_some(key))
            {
                return Err(field_error(
                    format!("{field}.{key}"),
                    "a kinematic body moves as its `velocity` and `angular_velocity` say: no `fixed` axes, no `hinge`",
                ));
            }
            body.kinematic = true;
        }
        Ok(body)
    }
}

fn vector<V: Vector>(field: &str, values: &[f32]) -> Result<V, FieldError> {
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
}

impl Region {
    /// The shape this region describes (`field` names it in errors).
    fn shape<V: Vector>(&self, field: &str) -> Result<Shape<V>, FieldError> {
        let only = |allowed: &[&str], what: &str| match self
            .given()
            .into_iter()
            .filter(|f| !BODY_KEYS.contains(f))
            .find(|f| !allowed.contains(f))
        {
            Some(other) => Err(field_error(field, format!("{what}, not `{other}`"))),
            None => Ok(()),
        };
        match self.shape {
            ShapeKind::Box => {
                only(&["min", "max"], "a box has `min` and `max`")?;
                let (Some(a), Some(b)) = (&self.min, &self.max) else {
                    return Err(field_error(field, "a box needs `min` and `max` (its corners)"));
                };
                let a: V = vector(&format!("{field}.min"), a)?;
                let b: V = vector(&format!("{field}.max"), b)?;
                if (0..V::DIM).any(|k| b.get(k) <= a.get(k)) {
                    return Err(field_error(
                        format!("{field}.max"),
                        "the upper corner must be above the lower corner on every axis",
                    ));
                }
                Ok(Shape::Box { lo: a, hi: b })
            }
            ShapeKind::Sphere => {
                only(&["center", "radius"], "a sphere has `center` and `radius`")?;
                let (Some(c), Some(radius)) = (&self.center, self.radius) else {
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
                only(&["points"], "a polygon has `points`")?;
                let Some(points) = &self.points else {
                    return Err(field_error(
                        field,
                        "a polygon needs `points`: its corners in order, e.g. [[0, 0], [1, 0], [0, 1]]",
                    ));
                };
                for (k, p) in points.iter().enumerate() {
                    vector::<V>(&format!("{field}.points[{k}]"), p)?;
                }
                let surface = self.polygon().map_err(|m| field_error(format!("{field}.points"), m))?;
                Ok(Shape::Mesh(std::sync::Arc::new(surface)))
            }
            ShapeKind::Mesh => {
                if V::DIM != 3 {
                    return Err(field_error(
                        format!("{field}.shape"),
                        "a mesh is a 3D shape: in 2D use \"polygon\" (its `points`)",
                    ));
                }
                only(&["file", "scale", "offset"], "a mesh has `file`, `scale` and `offset`")?;
                if let Some(scale) = self.scale {
                    if !(scale > 0.0 && scale.is_finite()) {
                        return Err(field_error(
                            format!("{field}.scale"),
                            format!("{scale} is not allowed: a positive factor"),
                        ));
                    }
                }
                if let Some(offset) = &self.offset {
                    vector::<V>(&format!("{field}.offset"), offset)?;
                }
                let surface = self.mesh().map_err(|m| field_error(format!("{field}.file"), m))?;
                Ok(Shape::Mesh(std::sync::Arc::new(surface)))
            }
        }
    }
}

impl SceneFile {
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
        let lo: V = vector("domain.min", &self.domain.min)?;
        let hi: V = vector("domain.max", &self.domain.max)?;
        if (0..V::DIM).any(|a| hi.get(a) <= lo.get(a)) {
            return Err(field_error("domain.max", "the upper corner must be above the lower corner on every axis"));
        }
        let spacing = self.checked_spacing(lo, hi)?;
        let mut scene = Scene::new(lo, hi, spacing, (lo, hi));
        self.regions(&mut scene)?;
        self.openings(&mut scene)?;
        self.walls(&mut scene)?;
        self.physics(&mut scene)?;
        self.solver_choices(&mut scene)?;
        self.check_output()?;
        let params = scene.parameters().map_err(setup_field)?;
        scene.check().map_err(setup_field)?;
        scene.check_openings(&params).map_err(setup_field)?;
        Ok(scene)
    }

    /// The spacing, at most half the domain's smallest side, and the particle count it gives
    /// within the limit.
    fn checked_spacing<V: Vector>(&self, lo: V, hi: V) -> Result<f32, FieldError> {
        let spacing = self.spacing()?;
        let field = if self.particles.spacing.is_some() { "particles.spacing" } else { "particles.count" };
        let smallest = (0..V::DIM).map(|a| hi.get(a) - lo.get(a)).fold(f32::INFINITY, f32::min);
        if spacing > 0.5 * smallest {
            return Err(field_error(
                field,
                format!("a spacing of {spacing} m is too coarse for a domain {smallest} m wide: at most half of it"),
            ));
        }
        let estimate = self.estimated_particles()?;
        check_particle_count(estimate as f64).map_err(|_| {
            field_error(
                field,
                format!("{estimate} particles is more than the limit of {MAX_PARTICLES}: use a larger spacing"),
            )
        })?;
        Ok(spacing)
    }

    /// `[[emitter]]` and `[[sink]]`.
    fn openings<V: Vector>(&self, scene: &mut Scene<V>) -> Result<(), FieldError> {
        scene.emitters.clear();
        for (i, e) in self.emitters.iter().enumerate() {
            let field = format!("emitter[{i}]");
            let center: V = vector(&format!("{field}.center"), &e.center)?;
            let velocity: V = vector(&format!("{field}.velocity"), &e.velocity)?;
            let length = |key: &str, x: Option<f32>| match x {
                Some(x) if x > 0.0 && x.is_finite() => Ok(Some(x)),
                Some(x) => {
                    Err(field_error(format!("{field}.{key}"), format!("{x} is not allowed: a length > 0 in metres")))
                }
                None => Ok(None),
            };
            let (width, height, radius) =
                (length("width", e.width)?, length("height", e.height)?, length("radius", e.radius)?);
            let face = match (width, height, radius) {
                (None, None, Some(radius)) => Face::Disc { radius },
                (Some(_), _, Some(_)) | (_, Some(_), Some(_)) => {
                    return Err(field_error(
                        format!("{field}.radius"),
                        "give a disc's `radius` or a rectangle's `width` (and `height` in 3D), not both",
                    ));
                }
                (Some(width), None, None) if V::DIM == 2 => Face::Rectangle { width, height: 0.0 },
                (_, Some(_), None) if V::DIM == 2 => {
                    return Err(field_error(
                        format!("{field}.height"),
                        "a 2D emitter's face is a segment: `width` only",
                    ));
                }
                (Some(width), Some(height), None) => Face::Rectangle { width, height },
                _ => {
                    let needs = if V::DIM == 2 { "`width` (its length)" } else { "`width` and `height`, or `radius`" };
                    return Err(field_error(field, format!("an emitter's face needs {needs}")));
                }
            };
            let mut emitter = Emitter::new(center, velocity, face);
            emitter.start = e.start.unwrap_or(0.0);
            emitter.stop = e.stop.unwrap_or(f64::INFINITY);
            scene.emitters.push(emitter);
        }
        scene.sinks.clear();
        for (i, s) in self.sinks.iter().enumerate() {
            let field = format!("sink[{i}]");
            let region = s.region();
            let sink = match s.face {
                Some(side) => {
                    if let Some(key) = region.given().first() {
                        return Err(field_error(
                            format!("{field}.{key}"),
                            "a sink is an open `face` or a region (shape keys), not both",
                        ));
                    }
                    let (axis, upper) = side.axis_and_side();
                    if axis >= V::DIM {
                        return Err(field_error(
                            format!("{field}.face"),
                            format!("{side:?} is not a face of a {}D domain", V::DIM),
                        ));
                    }
                    Sink::Face { axis, upper }
                }
                None => Sink::Region(region.shape::<V>(&field)?),
            };
            scene.sinks.push(sink);
        }
        Ok(())
    }

    /// `[[fluid]]` (inside the domain) and `[[obstacle]]`.
    fn regions<V: Vector>(&self, scene: &mut Scene<V>) -> Result<(), FieldError> {
        if self.fluid.is_empty() && self.emitters.is_empty() {
            return Err(field_error("fluid", "no fluid: add at least one [[fluid]] region (min/max or center/radius)"));
        }
        let (lo, hi) = (scene.domain_lo, scene.domain_hi);
        scene.fluid.clear();
        for (i, r) in self.fluid.iter().enumerate() {
            let shape = r.shape::<V>(&format!("fluid[{i}]"))?;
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
            scene.fluid.push(shape);
        }
        for (i, r) in self.fluid.iter().enumerate() {
            r.not_a_body(&format!("fluid[{i}]"))?;
        }
        for (i, r) in self.obstacles.iter().enumerate() {
            r.not_a_body(&format!("obstacle[{i}]"))?;
            scene.obstacles.push(r.shape(&format!("obstacle[{i}]"))?);
        }
        scene.bodies.clear();
        for (i, r) in self.bodies.iter().enumerate() {
            scene.bodies.push(r.body(&format!("body[{i}]"))?);
        }
        Ok(())
    }

    /// `[domain]`'s walls: the boundary model, periodic axes, moving walls, restitution.
    fn walls<V: Vector>(&self, scene: &mut Scene<V>) -> Result<(), FieldError> {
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
            let velocity: V = vector(&format!("{field}.velocity"), &wall.velocity)?;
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
            scene.restitution = r;
        }
        Ok(())
    }

    /// `[physics]` and `[particles] support_ratio`.
    fn physics<V: Vector>(&self, scene: &mut Scene<V>) -> Result<(), FieldError> {
        let physics = &self.physics;
        if let Some(rho) = physics.rest_density {
            scene.rest_density = rho;
        }
        if let Some(g) = &physics.gravity {
            scene.gravity = vector("physics.gravity", g)?;
        }
        if let Some(ramp) = physics.gravity_ramp {
            scene.gravity_ramp = ramp;
        }
        scene.fluid_height = physics.fluid_height;
        if physics.surface_tension.is_some() || physics.adhesion.is_some() {
            let model = match physics.surface_tension_model {
                None | Some(SurfaceTensionName::Csf) => SurfaceTensionModel::Csf,
                Some(SurfaceTensionName::Akinci2013) => SurfaceTensionModel::Akinci2013,
            };
            scene.forces.surface_tension = Some(SurfaceTensionOptions {
                sigma: physics.surface_tension.unwrap_or(0.0),
                model,
                adhesion: physics.adhesion.unwrap_or(0.0),
            });
        } else if physics.surface_tension_model.is_some() {
            return Err(field_error(
                "physics.surface_tension_model",
                "needs a surface tension: set `physics.surface_tension` (N/m) too, or remove it",
            ));
        }
        if let Some(ratio) = self.particles.support_ratio {
            scene.support_ratio = ratio;
        }
        Ok(())
    }

    /// `[solver]`: the kernel, the speed of sound, the pressure solver and its options, the
    /// non-pressure forces, the time step and the skin.
    fn solver_choices<V: Vector>(&self, scene: &mut Scene<V>) -> Result<(), FieldError> {
        let solver = &self.solver;
        scene.kernel = match solver.kernel {
            None | Some(KernelName::CubicSpline) => KernelChoice::CubicSpline,
            Some(KernelName::Muller2003) => KernelChoice::Muller2003,
            Some(KernelName::WendlandC2) => KernelChoice::WendlandC2,
        };
        scene.sound_speed = match (solver.sound_speed_factor, solver.sound_speed, solver.stiffness) {
            (Some(_), Some(_), _) => {
                return Err(field_error("solver.sound_speed", "give `sound_speed` or `sound_speed_factor`, not both"))
            }
            (Some(_), _, Some(_)) | (_, Some(_), Some(_)) => {
                return Err(field_error(
                    "solver.stiffness",
                    "give `stiffness` or the speed of sound (`sound_speed`, `sound_speed_factor`), not both: one sets the other",
                ))
            }
            (Some(factor), None, None) => SoundSpeed::Factor(factor),
            (None, Some(c), None) => SoundSpeed::Speed(c),
            (None, None, Some(stiffness)) => SoundSpeed::Stiffness(stiffness),
            (None, None, None) => SoundSpeed::default(),
        };
        let w = WcsphOptions::default();
        let wcsph = WcsphOptions {
            equation_of_state: match solver.equation_of_state {
                None => w.equation_of_state,
                Some(EosName::Tait) => EosKind::Tait,
                Some(EosName::Linear) => EosKind::Linear,
            },
            pressure_force: match solver.pressure_force {
                None => w.pressure_force,
                Some(PressureForceName::Symmetric) => PressureForce::Symmetric,
                Some(PressureForceName::Muller2003) => PressureForce::Muller2003,
            },
            clamp_negative_pressure: solver.clamp_negative_pressure.unwrap_or(w.clamp_negative_pressure),
            artificial_viscosity: solver.artificial_viscosity.unwrap_or(w.artificial_viscosity),
            wall_artificial_viscosity: solver.wall_artificial_viscosity.unwrap_or(w.wall_artificial_viscosity),
            wall_hydrostatic: solver.wall_hydrostatic.unwrap_or(w.wall_hydrostatic),
        };
        let defaults = ForceOptions::default();
        scene.forces = ForceOptions {
            viscosity: solver.viscosity.unwrap_or(defaults.viscosity),
            viscosity_model: match solver.viscosity_model {
                None => defaults.viscosity_model,
                Some(ViscosityName::Muller2003) => ViscosityModel::Muller2003,
                Some(ViscosityName::Morris1997) => ViscosityModel::Morris1997,
            },
            xsph: solver.xsph.unwrap_or(defaults.xsph),
            particle_shifting: solver.particle_shifting.unwrap_or(defaults.particle_shifting),
            surface_tension: scene.forces.surface_tension,
        };
        if !scene.moving_walls.is_empty() && scene.forces.viscosity_model != ViscosityModel::Morris1997 {
            return Err(field_error(
                "solver.viscosity_model",
                "moving walls act through the Morris viscosity's no-slip walls: set viscosity_model = \"morris1997\"",
            ));
        }
        scene.solver = self.method(wcsph)?;
        if solver.time_step.is_some() && solver.cfl.is_some() {
            return Err(field_error("solver.time_step", "give a fixed `time_step` or a `cfl` number, not both"));
        }
        scene.time_step = solver.time_step.map(TimeStep::Fixed);
        scene.cfl = solver.cfl;
        scene.neighbor_skin = solver.neighbor_skin;
        Ok(())
    }

    /// The pressure solver of `[solver]` (`wcsph`: the weakly compressible solver's options).
    /// DFSPH's options are refused under the weakly compressible solver.
    fn method(&self, wcsph: WcsphOptions) -> Result<Solver, FieldError> {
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
        ];
        if solver.method == Method::Muller2003 {
            if let Some((name, _)) = dfsph_fields.iter().find(|(_, set)| *set) {
                return Err(field_error(
                    format!("solver.{name}"),
                    "is an option of DFSPH: set `method = \"dfsph\"` too, or remove it",
                ));
            }
            return Ok(Solver::Wcsph(wcsph));
        }
        let d = DfsphOptions::default();
        Ok(Solver::Dfsph(DfsphOptions {
            max_density_error: solver.max_density_error.unwrap_or(d.max_density_error),
            max_peak_density_error: solver.max_peak_density_error.unwrap_or(d.max_peak_density_error),
            max_divergence_error: solver.max_divergence_error.unwrap_or(d.max_divergence_error),
            max_iterations: solver.max_iterations.unwrap_or(d.max_iterations),
            divergence_solver: solver.divergence_solver.unwrap_or(d.divergence_solver),
            warm_start: solver.warm_start.unwrap_or(d.warm_start),
            negative_pressure: solver.negative_pressure.unwrap_or(d.negative_pressure),
            relaxation: solver.relaxation.unwrap_or(d.relaxation),
            continuity_density: solver.continuity_density.unwrap_or(d.continuity_density),
            wall_hydrostatic: solver.wall_hydrostatic.unwrap_or(d.wall_hydrostatic),
        }))
    }

    /// `[output]`'s ranges.
    fn check_output(&self) -> Result<(), FieldError> {
        let output = &self.output;
        let positive_seconds = |field: &str, t: f64| {
            if t > 0.0 && t.is_finite() {
                Ok(())
            } else {
                Err(field_error(field, format!("{t} is not allowed: a positive number of simulated seconds")))
            }
        };
        positive_seconds("output.every", self.frame_interval())?;
        if let Some(c) = output.checkpoint_every {
            positive_seconds("output.checkpoint_every", c)?;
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
        Ok(())
    }
}
