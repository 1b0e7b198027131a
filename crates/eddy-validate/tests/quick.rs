//! Every validation case in its quick version: within its tolerance, with its plot.

use eddy_validate::{Settings, CASES};

#[test]
fn every_quick_case_passes_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let settings = Settings { quick: true, out: dir.path().to_path_buf() };
    for case in CASES {
        let outcome = (case.run)(&settings).unwrap_or_else(|e| panic!("{}: {e}", case.name));
        println!("{}", outcome.line());
        assert!(outcome.passed, "{}", outcome.line());
        assert!(outcome.measure.is_finite());
        for file in &outcome.files {
            let bytes = std::fs::read(file).unwrap();
            let image = eddy_render::Image::read_png(&bytes).unwrap();
            // A plot is not blank: it has ink (axes, labels, series) and white paper.
            let dark = image.pixels.chunks(3).filter(|p| p.iter().all(|&c| c < 100)).count();
            assert!(dark > 500, "{} looks blank", file.display());
        }
    }
}

#[test]
fn a_plot_has_its_title_text() {
    let plot = eddy_validate::plot::Plot {
        title: "Title".into(),
        x_label: "x".into(),
        y_label: "y".into(),
        series: vec![eddy_validate::plot::Series::new(
            "a",
            vec![(0.0, 0.0), (1.0, 1.0)],
            eddy_validate::plot::Style::Line,
        )],
        log_log: false,
    };
    let image = plot.render(400, 300).unwrap();
    // The title is drawn in the top band, centred: dark pixels there.
    let band = (0..30u32).flat_map(|y| (150..250u32).map(move |x| (x, y)));
    let ink = band.filter(|&(x, y)| image.get(x, y).iter().all(|&c| c < 128)).count();
    assert!(ink > 20, "no title text ({ink} dark pixels): the bundled font did not load");
}

#[test]
fn without_particle_shifting_the_taylor_green_vortex_falls_apart() {
    use eddy_validate::taylor_green::{exact_rate, simulate};
    let end = 0.6;
    let exact = (-2.0 * exact_rate() * end).exp();
    let energy =
        |shifting| simulate(50, end, shifting, eddy_validate::taylor_green::wcsph()).unwrap().energy.last().unwrap().1;
    let (plain, shifted) = (energy(0.0), energy(2.0));
    assert!((shifted / exact - 1.0).abs() < 0.1, "with shifting E/E0 = {shifted}, exact {exact}");
    assert!((plain / exact - 1.0).abs() > 0.4, "without shifting E/E0 = {plain}, exact {exact}");
}

/// The 3D tank of the hydrostatic case, `per_depth` particles over its depth, built, with
/// `solver` (the default without).
fn tank_3d(per_depth: f32, solver: Option<eddy::Solver>) -> eddy::World<eddy::glam::Vec3A> {
    let (mut scene, _, _) = eddy_validate::hydrostatic::tank::<eddy::glam::Vec3A>(per_depth);
    if let Some(solver) = solver {
        scene.solver = solver;
    }
    scene.build().unwrap()
}

#[test]
fn the_initial_lattice_transmits_nearly_all_of_a_uniform_pressure() {
    use eddy_validate::hydrostatic::transmission;
    // A cubic lattice at its rest density: the continuum's 1 up to the lattice sums and the
    // columns next to the side walls, whose partners beyond the wall are wall particles.
    let world = tank_3d(20.0, None);
    let t = transmission(&world, 0.25, 0.25);
    assert!(t > 0.98 && t < 1.0, "T = {t}");
    // It counts the pair forces: twice the density, a quarter of the force per pressure.
    let mut dense = tank_3d(20.0, None);
    dense.fluid.density.iter_mut().for_each(|rho| *rho *= 2.0);
    assert!((transmission(&dense, 0.25, 0.25) / t - 0.25).abs() < 1e-6);
}

#[test]
fn the_walls_hydrostatic_pressure_is_what_the_3d_tanks_lacked() {
    use eddy::{DfsphOptions, Solver, WcsphOptions};
    use eddy_validate::hydrostatic::profile;
    // With the walls' pressure mirrored (p_b = p_i) the walls carry none of the column's weight
    // and the fluid next to them, short of partners, holds it with pairs alone: the settled
    // tank's mid-depth pressure reads high. With p_b = p_i + ρ0 g·(x_b − x_i) the walls carry
    // their share, under either solver (VALIDATION.md has the figures).
    let error = |solver: Solver| profile(&mut tank_3d(20.0, Some(solver)), 0.5, 0.25, 1.5).unwrap().mid_depth_error;
    let dfsph = |wall_hydrostatic| Solver::Dfsph(DfsphOptions { wall_hydrostatic, ..Default::default() });
    let (mirrored, hydrostatic) = (error(dfsph(false)), error(dfsph(true)));
    assert!(mirrored > 0.03, "DFSPH, mirrored walls: mid-depth error {mirrored}");
    assert!(hydrostatic.abs() < 0.02, "DFSPH, hydrostatic walls: mid-depth error {hydrostatic}");
    let wcsph = |wall_hydrostatic| Solver::Wcsph(WcsphOptions { wall_hydrostatic, ..Default::default() });
    let (mirrored, hydrostatic) = (error(wcsph(false)), error(wcsph(true)));
    eprintln!("WCSPH mid-depth error: mirrored walls {mirrored:+.4}, hydrostatic {hydrostatic:+.4}");
    assert!(mirrored - hydrostatic > 0.01, "WCSPH: mirrored walls {mirrored}, hydrostatic {hydrostatic}");
    assert!(hydrostatic.abs() < 0.02, "WCSPH, hydrostatic walls: mid-depth error {hydrostatic}");
}
