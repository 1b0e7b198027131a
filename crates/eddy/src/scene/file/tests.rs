use super::errors::{line_column, parse_path};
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
    std::fs::write(dir.join("meshes/cube.obj"), crate::solid::tests::CUBE_OBJ).unwrap();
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
    let (a, b) =
        (mesh.scene::<glam::Vec3A>().unwrap().build().unwrap(), solid.scene::<glam::Vec3A>().unwrap().build().unwrap());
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
        (tank("shape = \"mesh\"\nfile = \"meshes/cube.obj\"\nscale = -1"), "obstacle[0].scale", "a positive factor"),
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
    match file.scene::<glam::Vec2>().unwrap().solver {
        crate::params::Solver::Dfsph(o) => {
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

/// The WCSPH options the tank scene gives with `overrides`.
fn wcsph(overrides: &[String]) -> crate::params::WcsphOptions {
    match SceneFile::parse("t", TANK, overrides).unwrap().scene::<glam::Vec2>() {
        Ok(crate::Scene { solver: crate::params::Solver::Wcsph(o), .. }) => o,
        other => panic!("{other:?}"),
    }
}

#[test]
fn the_walls_hydrostatic_pressure_is_an_option_of_both_solvers() {
    assert!(!wcsph(&[]).wall_hydrostatic, "WCSPH's default mirrors the pressure");
    assert!(wcsph(&["solver.wall_hydrostatic=true".into()]).wall_hydrostatic);
}

#[test]
fn the_walls_artificial_viscosity_is_a_wcsph_option() {
    assert!(wcsph(&[]).wall_artificial_viscosity, "the default applies it to the walls' pairs");
    assert!(!wcsph(&["solver.wall_artificial_viscosity=false".into()]).wall_artificial_viscosity);
    let error = SceneFile::parse("t", TANK, &["solver.wall_artificial_viscosity=2".into()]).unwrap_err().to_string();
    assert!(error.contains("wall_artificial_viscosity"), "{error}");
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
        (
            "viscosity_model = \"morris1997\"",
            "viscosity_model = \"muller2003\"",
            "solver.viscosity_model",
            "morris1997",
        ),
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

#[test]
fn parameter_ranges_are_checked_by_params_and_located_in_the_file() {
    // The ranges are `Parameters::derive`'s; the error still names the file's field and line.
    let cases = [
        (
            "[particles]\nspacing = 0.05",
            "[particles]\nspacing = 0.05\nsupport_ratio = 7.0",
            "particles.support_ratio",
            "between 1.5 and 5",
        ),
        ("[[fluid]]", "[solver]\ncfl = 1.5\n\n[[fluid]]", "solver.cfl", "between 0 and 1"),
        ("[[fluid]]", "[solver]\nxsph = 2.0\n\n[[fluid]]", "solver.xsph", "between 0 and 1"),
        ("[[fluid]]", "[physics]\nrest_density = -1.0\n\n[[fluid]]", "physics.rest_density", "positive density"),
        ("[[fluid]]", "[solver]\nsound_speed_factor = 0.5\n\n[[fluid]]", "solver.sound_speed_factor", "at least 1"),
        (
            "[[fluid]]",
            "[solver]\nmethod = \"dfsph\"\nmax_iterations = 0\n\n[[fluid]]",
            "solver.max_iterations",
            "1 to 10000",
        ),
    ];
    for (from, to, field, says) in cases {
        let text = TANK.replacen(from, to, 1);
        let e = SceneFile::parse("tank.toml", &text, &[]).unwrap_err();
        assert_eq!(e.field, field, "{e}");
        assert!(e.message.contains(says) && e.location.is_some(), "{e}");
        // The message names the value once, beside the field, not as `name = value`.
        assert!(!e.message.contains(" = "), "{e}");
    }
}

#[test]
fn bodies_read_from_the_scene_file_and_bad_ones_are_located() {
    let with = |body: &str| format!("{TANK}\n[[body]]\n{body}\n").replace("max = [1.0, 0.5]", "max = [1.0, 0.3]");
    let file = SceneFile::parse(
        "boat.toml",
        &with(
            "min = [0.4, 0.5]\nmax = [0.6, 0.6]\ndensity = 500\nvelocity = [0.1, 0]\nangular_velocity = [0.5]\nfixed = [\"x\"]\nhinge = [0.5, 0.6]",
        ),
        &[],
    )
    .unwrap();
    let scene = file.scene::<glam::Vec2>().unwrap();
    assert_eq!(scene.bodies.len(), 1);
    let body = &scene.bodies[0];
    assert_eq!(body.mass, crate::bodies::BodyMass::Density(500.0));
    assert_eq!(body.velocity, glam::Vec2::new(0.1, 0.0));
    assert_eq!(body.angular_velocity, [0.0, 0.0, 0.5]);
    assert_eq!(body.fixed_translation, [true, false, false]);
    assert!(!body.fixed_rotation);
    assert_eq!(body.hinge, Some(crate::bodies::Hinge { point: glam::Vec2::new(0.5, 0.6), axis: [0.0, 0.0, 1.0] }));
    assert_eq!(file, SceneFile::parse("t", &file.to_toml(), &[]).unwrap(), "round trip");
    let world = scene.build().unwrap();
    assert_eq!(world.bodies().len(), 1);
    assert!(world.bodies()[0].mass > 0.0);
    // A kinematic body needs no mass.
    let gate =
        SceneFile::parse("gate.toml", &with("min = [0.4, 0.5]\nmax = [0.6, 0.6]\nkinematic = true"), &[]).unwrap();
    let gate = gate.scene::<glam::Vec2>().unwrap();
    assert!(gate.bodies[0].kinematic);

    let error = |text: String| match SceneFile::parse("boat.toml", &text, &[]) {
        Err(e) => e,
        Ok(file) => match file.scene::<glam::Vec2>() {
            Err(e) => locate_field("boat.toml", &text, e),
            Ok(scene) => locate_field("boat.toml", &text, setup_field(scene.build().map(|_| ()).unwrap_err())),
        },
    };
    let box_at = "min = [0.4, 0.5]\nmax = [0.6, 0.6]\n";
    let cases = [
        (with(&format!("{box_at}density = -1")), "body[0].density", "finite value > 0"),
        (with(&format!("{box_at}density = 1\nmass = 2")), "body[0].mass", "not both"),
        (with(box_at), "body[0]", "needs `density`"),
        (with(&format!("{box_at}mass = 1\nangular_velocity = [1, 2]")), "body[0].angular_velocity", "one, about z"),
        (with(&format!("{box_at}mass = 1\nfixed = [\"z\"]")), "body[0].fixed[0]", "\"rotation\""),
        (with("min = [0.4, -0.1]\nmax = [0.6, 0.2]\nmass = 1"), "body[0]", "walls"),
        (with(&format!("{box_at}mass = 1\nhinge = [0.5, 0.6]\nhinge_axis = [0, 0, 1]")), "body[0].hinge_axis", "3D"),
        (with(&format!("{box_at}mass = 1\nhinge_axis = [0, 0, 1]")), "body[0].hinge_axis", "`hinge` point"),
        (with(&format!("{box_at}mass = 1\nhinge = [0.5]")), "body[0].hinge", "a point needs 2"),
        (with(&format!("{box_at}kinematic = true\nfixed = [\"x\"]")), "body[0].fixed", "no `hinge`"),
        (
            TANK.to_string() + "[[obstacle]]\nmin = [0.4, 0.6]\nmax = [0.6, 0.7]\ndensity = 1\n",
            "obstacle[0].density",
            "[[body]]",
        ),
        (
            TANK.to_string() + "[[fluid]]\nmin = [0.0, 0.8]\nmax = [0.2, 0.9]\nvelocity = [1, 0]\n",
            "fluid[1].velocity",
            "[[body]]",
        ),
    ];
    for (text, field, message) in cases {
        let e = error(text.clone());
        assert_eq!(e.field, field, "{text}: {e}");
        assert!(e.to_string().contains(message), "{text}: {e}");
        assert!(e.location.is_some(), "{text}: no line in {e}");
    }
}

#[test]
fn emitters_and_sinks_read_from_the_scene_file_and_bad_ones_are_located() {
    let with = |tables: &str| format!("{TANK}\n{tables}\n");
    let text = with(
        "[[emitter]]\ncenter = [0.2, 0.8]\nvelocity = [1.0, 0.0]\nwidth = 0.1\nstart = 0.1\nstop = 0.5\n\
         [[sink]]\nface = \"+x\"\n[[sink]]\nshape = \"sphere\"\ncenter = [0.5, 0.1]\nradius = 0.1\n",
    );
    let file = SceneFile::parse("fountain.toml", &text, &[]).unwrap();
    let scene = file.scene::<glam::Vec2>().unwrap();
    assert_eq!(scene.emitters.len(), 1);
    let e = &scene.emitters[0];
    assert_eq!((e.center, e.velocity, e.start, e.stop), (glam::Vec2::new(0.2, 0.8), glam::Vec2::X, 0.1, 0.5));
    assert_eq!(e.face, crate::emitters::Face::Rectangle { width: 0.1, height: 0.0 });
    assert_eq!(scene.sinks[0], crate::emitters::Sink::Face { axis: 0, upper: true });
    assert!(matches!(scene.sinks[1], crate::emitters::Sink::Region(crate::boundary::Shape::Sphere { .. })));
    assert_eq!(file, SceneFile::parse("t", &file.to_toml(), &[]).unwrap(), "round trip");
    let world = scene.build().unwrap();
    assert_eq!(world.flow().unwrap().created, 0, "the emitter starts at 0.1 s");
    // No [[fluid]] is needed when an emitter brings it.
    let empty = text.replace("[[fluid]]\nmin = [0.0, 0.0]\nmax = [1.0, 0.5]\n", "");
    let scene = SceneFile::parse("fountain.toml", &empty, &[]).unwrap().scene::<glam::Vec2>().unwrap();
    assert!(scene.fluid.is_empty());
    let mut world = scene.build().unwrap();
    assert_eq!(world.fluid.len(), 0);
    // An empty world steps until its emitter starts.
    while world.time < 0.2 {
        world.step().unwrap();
    }
    assert!(world.fluid.len() >= 2 * 2, "two layers of the face's two points at least: {}", world.fluid.len());

    let error = |text: String| match SceneFile::parse("fountain.toml", &text, &[]) {
        Err(e) => e,
        Ok(file) => match file.scene::<glam::Vec2>() {
            Err(e) => locate_field("fountain.toml", &text, e),
            Ok(_) => panic!("accepted: {text}"),
        },
    };
    let emitter = |keys: &str| with(&format!("[[emitter]]\ncenter = [0.2, 0.8]\nvelocity = [1.0, 0.0]\n{keys}"));
    let cases = [
        (emitter("width = 0.1\nradius = 0.1"), "emitter[0].radius", "not both"),
        (emitter(""), "emitter[0]", "needs `width`"),
        (emitter("width = -0.1"), "emitter[0].width", "length > 0"),
        (emitter("width = 0.01"), "emitter[0].width", "at least one particle spacing"),
        (emitter("width = 0.1\nheight = 0.1"), "emitter[0].height", "segment"),
        (emitter("width = 0.1\nstop = -1"), "emitter[0].stop", "after the start"),
        (emitter("width = 2.0"), "emitter[0].center", "outside the domain"),
        (
            with("[[emitter]]\ncenter = [0.2, 0.8]\nvelocity = [0.0, 0.0]\nwidth = 0.1"),
            "emitter[0].velocity",
            "non-zero",
        ),
        (with("[[sink]]\nface = \"+z\""), "sink[0].face", "not a face of a 2D domain"),
        (with("[[sink]]\nface = \"+x\"\nradius = 1"), "sink[0].radius", "not both"),
        (with("[[sink]]\nface = \"+x\"\n[[sink]]\nface = \"+x\""), "sink[1].face", "already open"),
        (with("[[sink]]\nshape = \"sphere\"\ncenter = [0.5, 0.1]"), "sink[0]", "`center` and `radius`"),
    ];
    for (text, field, message) in cases {
        let e = error(text.clone());
        assert_eq!(e.field, field, "{text}: {e}");
        assert!(e.to_string().contains(message), "{text}: {e}");
        assert!(e.location.is_some(), "{text}: no line in {e}");
    }
}
