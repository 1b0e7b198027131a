use super::*;
use crate::Scene;
use crate::StepReport;
use glam::{Vec2, Vec3A};

#[test]
fn thread_ranks_exchange_gather_and_sum() {
    let ranks = ThreadComm::group(3);
    std::thread::scope(|s| {
        for mut comm in ranks {
            s.spawn(move || {
                let me = comm.rank() as u32;
                let send = (0..3).map(|to| vec![me * 10 + to]).collect();
                let got = comm.all_to_all(send).unwrap();
                assert_eq!(got, (0..3).map(|from| vec![from * 10 + me]).collect::<Vec<_>>());
                let all = comm.all_gather(&[me, me]).unwrap();
                assert_eq!(all, vec![vec![0, 0], vec![1, 1], vec![2, 2]]);
                let mut sums = [me, 1];
                comm.all_sum(&mut sums).unwrap();
                assert_eq!(sums, [3, 3]);
                assert_eq!(comm::max_f32(&mut comm, me as f32).unwrap(), 2.0);
                assert!(comm::any(&mut comm, me == 1).unwrap());
                // Neighbours only: each rank sends to the next, and receives from the one before.
                let (next, before) = ((me as usize + 1) % 3, (me as usize + 2) % 3);
                let got = comm.exchange(vec![(next, vec![me; me as usize + 1])], &[before]).unwrap();
                assert_eq!(got, vec![vec![before as u32; before + 1]]);
            });
        }
    });
}

#[test]
fn a_rank_that_leaves_fails_the_others_instead_of_hanging() {
    let mut ranks = ThreadComm::group(2);
    let leaver = ranks.pop().unwrap();
    let mut stayer = ranks.pop().unwrap();
    let waiting = std::thread::spawn(move || stayer.all_gather(&[1]));
    std::thread::sleep(std::time::Duration::from_millis(20));
    drop(leaver);
    let err = waiting.join().unwrap().unwrap_err();
    assert!(err.to_string().contains("rank 1 left the run"), "{err}");
}

/// `body(comm)` on each of `ranks` ranks, each on its own thread: the results in rank order.
fn on_ranks<T: Send>(ranks: usize, body: impl Fn(ThreadComm) -> T + Sync) -> Vec<T> {
    let body = &body;
    std::thread::scope(|s| {
        let handles: Vec<_> = ThreadComm::group(ranks).into_iter().map(|comm| s.spawn(move || body(comm))).collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    })
}

/// The world of `scene` stepped `steps` times in one process, and on each of `ranks` ranks
/// (threads), gathered on rank 0: the same fluid, bit for bit, in the same order. Returns
/// the ranks' exchange statistics.
fn same_as_one_process<V: Vector>(scene: &Scene<V>, steps: usize, ranks: usize) -> Vec<ExchangeStats> {
    same_along(scene, steps, ranks, None)
}

/// [`same_as_one_process`] with the cells cut along `curve` (if given).
fn same_along<V: Vector>(scene: &Scene<V>, steps: usize, ranks: usize, curve: Option<Curve>) -> Vec<ExchangeStats> {
    let mut alone = scene.build().unwrap();
    let alone_last = (0..steps).map(|_| alone.step().unwrap()).last().unwrap();
    let results = on_ranks(ranks, |comm| {
        // Without a curve imposed, each rank adds its own part of the fluid, as the CLI does.
        let mut run = match curve {
            Some(curve) => Distributed::with_curve(scene.build().unwrap(), comm, curve).unwrap(),
            None => Distributed::from_scene(scene.build_without_fluid().unwrap(), scene, comm).unwrap(),
        };
        let mut last = None;
        for _ in 0..steps {
            last = Some(run.step().unwrap());
        }
        let gathered = run.gather(0).unwrap();
        let stepped = run.stepped();
        (gathered, run.stats(), last.unwrap(), run.world.time, run.world.bodies(), run.world.flow(), stepped)
    });
    let (gathered, _, report, time, ..) = &results[0];
    let fluid = gathered.as_ref().expect("rank 0 gathers");
    // Every rank moves every body as one process does, with the whole run's loads, and counts
    // the whole run's created and removed particles.
    for (rank, r) in results.iter().enumerate() {
        assert!(r.4 == alone.bodies(), "{ranks} ranks: rank {rank}'s bodies {:?} against {:?}", r.4, alone.bodies());
        assert_eq!(r.5, alone.flow(), "{ranks} ranks: rank {rank}'s emitters' and sinks' counts");
    }
    assert_eq!(*time, alone.time, "{ranks} ranks: time");
    assert_eq!(report.step, alone.step);
    // The density errors' maximum and 99th percentile are the run's, not a rank's.
    assert_eq!(report.max_density_error, alone_last.max_density_error, "{ranks} ranks");
    assert_eq!(report.p99_density_error, alone_last.p99_density_error, "{ranks} ranks");
    assert_eq!(fluid.id, alone.fluid.id, "{ranks} ranks: the order of the particles");
    let bits = |v: &[V]| v.iter().flat_map(|x| (0..V::DIM).map(move |a| x.get(a).to_bits())).collect::<Vec<_>>();
    assert!(bits(&fluid.position) == bits(&alone.fluid.position), "{ranks} ranks: positions differ");
    assert!(bits(&fluid.velocity) == bits(&alone.fluid.velocity), "{ranks} ranks: velocities differ");
    let scalars = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert!(scalars(&fluid.density) == scalars(&alone.fluid.density), "{ranks} ranks: densities differ");
    assert!(scalars(&fluid.pressure) == scalars(&alone.fluid.pressure), "{ranks} ranks: pressures differ");
    let total: usize = results.iter().map(|r| r.1.owned).sum();
    assert_eq!(total, alone.fluid.len());
    results.into_iter().map(|r| r.1).collect()
}

#[test]
fn wcsph_2d_dam_break_is_bit_identical_on_one_two_and_three_ranks() {
    let scene = Scene::<Vec2>::dam_break(2000);
    for ranks in 1..=3 {
        let stats = same_as_one_process(&scene, 300, ranks);
        if ranks > 1 {
            assert!(stats.iter().all(|s| s.ghosts > 0 && s.words_sent > 0), "{stats:?}");
            assert!(stats.iter().map(|s| s.migrated).sum::<u64>() > 0, "the collapse moves particles between ranks");
        }
    }
}

#[test]
fn wcsph_3d_dam_break_is_bit_identical_on_two_and_three_ranks() {
    let scene = Scene::<Vec3A>::dam_break(3000);
    let boundary = scene.build().unwrap().boundary.len();
    for ranks in 2..=3 {
        let stats = same_as_one_process(&scene, 120, ranks);
        // The boundary is partitioned: each rank holds the part near its cells, and together
        // they hold all of it (each particle at least by the owner of its cell).
        let held: Vec<usize> = stats.iter().map(|s| s.boundary).collect();
        assert!(held.iter().all(|&b| b < boundary), "{ranks} ranks hold {held:?} of {boundary}");
        assert!(held.iter().sum::<usize>() >= boundary, "{ranks} ranks hold {held:?} of {boundary}");
    }
}

/// A rank that adds its own part of the fluid to the scene's world without fluid holds what it
/// would keep of the whole world: the same particles, boundary and keys, in the same order.
#[test]
fn ranks_built_from_the_scene_hold_what_they_would_keep_of_the_whole_world() {
    let scene = Scene::<Vec2>::dam_break(3000);
    let parts = |from_scene: bool| {
        on_ranks(3, |comm| {
            let run = if from_scene {
                Distributed::from_scene(scene.build_without_fluid().unwrap(), &scene, comm).unwrap()
            } else {
                Distributed::new(scene.build().unwrap(), comm).unwrap()
            };
            let w = &run.world;
            let bits: Vec<u32> = w.fluid.position.iter().flat_map(|x| [x.x.to_bits(), x.y.to_bits()]).collect();
            let boundary: Vec<u32> = w.boundary.position.iter().flat_map(|x| [x.x.to_bits(), x.y.to_bits()]).collect();
            let fields: Vec<u32> = w.fluid.density.iter().chain(&w.fluid.pressure).map(|x| x.to_bits()).collect();
            let velocities: Vec<u32> = w.fluid.velocity.iter().flat_map(|x| [x.x.to_bits(), x.y.to_bits()]).collect();
            let counts = (run.stats().owned, run.stats().boundary, w.fluid.mass.to_bits());
            (w.fluid.id.clone(), bits, velocities, fields, boundary, run.halo.keys.clone(), counts)
        })
    };
    let (split, whole) = (parts(true), parts(false));
    assert!(split.iter().all(|p| p.6 .0 > 0), "every rank owns fluid");
    assert_eq!(split, whole);
    // A world that already holds fluid is refused.
    let err =
        on_ranks(1, |comm| Distributed::from_scene(scene.build().unwrap(), &scene, comm).unwrap_err().to_string());
    assert!(err[0].contains("without fluid"), "{}", err[0]);
}

#[test]
fn ranks_without_fluid_take_part_and_change_nothing() {
    // 50 particles over 40 ranks: whole cells go to a rank, so some get none.
    let scene = Scene::<Vec2>::dam_break(50);
    let stats = same_as_one_process(&scene, 150, 40);
    assert!(stats.iter().any(|s| s.owned == 0), "{stats:?}");
}

/// Both orders of the cells give the single-process result, as the fluid (and with it the
/// split and the boundary each rank holds) moves; an obstacle's boundary too.
#[test]
fn hilbert_ranges_and_slabs_are_both_bit_identical() {
    let scene = Scene::<Vec2>::dam_break(1500);
    for curve in [Curve::Hilbert, Curve::Linear] {
        let stats = same_along(&scene, 400, 4, Some(curve));
        assert!(stats.iter().any(|s| s.rebalances > 0), "{curve:?}: {stats:?}");
    }
    let mut scene = Scene::<Vec3A>::dam_break(3000);
    scene.obstacles.push(crate::boundary::Shape::Sphere { center: Vec3A::new(0.62, 0.0, 0.5), radius: 0.1 });
    same_along(&scene, 100, 3, Some(Curve::Hilbert));
}

/// The column turned upside down between two steps: in horizontal slabs (2D, linear order) the
/// particles at its foot go to the ranks at its top, across the ranks between, in one rebuild —
/// and the run goes on as one process's does with the same turn.
#[test]
fn particles_crossing_several_ranks_in_one_rebuild_arrive_where_one_process_has_them() {
    let scene = Scene::<Vec2>::dam_break(1500);
    let mut alone = scene.build().unwrap();
    let (lo, hi) = alone.fluid.position.iter().fold((f32::MAX, f32::MIN), |(lo, hi), x| (lo.min(x.y), hi.max(x.y)));
    let turn = |world: &mut World<Vec2>| {
        for (x, v) in world.fluid.position.iter_mut().zip(&mut world.fluid.velocity) {
            (x.y, v.y) = (lo + hi - x.y, -v.y);
        }
    };
    let (before, after) = (40, 140);
    let owned = |run: &Distributed<Vec2, ThreadComm>| -> Vec<u32> {
        (run.world.fluid.id.iter().zip(&run.world.ghost)).filter(|&(_, &g)| !g).map(|(&id, _)| id).collect()
    };
    let results = on_ranks(4, |comm| {
        let mut run = Distributed::with_curve(scene.build().unwrap(), comm, Curve::Linear).unwrap();
        for _ in 0..before {
            run.step().unwrap();
        }
        let was = owned(&run);
        turn(&mut run.world);
        run.step().unwrap();
        let is = owned(&run);
        for _ in before + 1..after {
            run.step().unwrap();
        }
        (was, is, run.gather(0).unwrap())
    });
    for step in 0..after {
        if step == before {
            turn(&mut alone);
        }
        alone.step().unwrap();
    }
    // Each particle's rank, from each rank's owned ids.
    let rank_of = |ids: Vec<&Vec<u32>>| {
        let mut rank = vec![0usize; alone.fluid.len()];
        for (r, ids) in ids.into_iter().enumerate() {
            ids.iter().for_each(|&id| rank[id as usize] = r);
        }
        rank
    };
    let was = rank_of(results.iter().map(|r| &r.0).collect());
    let is = rank_of(results.iter().map(|r| &r.1).collect());
    let far = (0..was.len()).filter(|&k| was[k].abs_diff(is[k]) >= 2).count();
    assert!(far > 0, "some particles cross at least one rank's slab: {far}");
    let fluid = results[0].2.as_ref().unwrap();
    assert_eq!(fluid.id, alone.fluid.id);
    let bits = |v: &[Vec2]| v.iter().flat_map(|x| [x.x.to_bits(), x.y.to_bits()]).collect::<Vec<_>>();
    assert!(bits(&fluid.position) == bits(&alone.fluid.position), "positions differ");
    assert!(bits(&fluid.velocity) == bits(&alone.fluid.velocity), "velocities differ");
}

#[test]
fn the_split_follows_the_fluid_as_it_moves() {
    // The collapse carries most of the column across the floor: the cells are split anew.
    let scene = Scene::<Vec2>::dam_break(1500);
    let stats = same_as_one_process(&scene, 600, 4);
    assert!(stats.iter().all(|s| s.rebalances > 0), "{stats:?}");
    let counts: Vec<usize> = stats.iter().map(|s| s.owned).collect();
    let mean = counts.iter().sum::<usize>() as f64 / 4.0;
    assert!(counts.iter().all(|&c| (c as f64) < mean * 1.5), "balanced after the moves: {counts:?}");
}

/// The surge front along x of `fluid` (the liquid's largest x, as [`crate::measure::surge_front`]
/// takes it) and its centre of mass.
fn front_and_centre<V: Vector>(fluid: &Fluid<V>, rest: f32) -> (f32, V) {
    let front = fluid
        .position
        .iter()
        .zip(&fluid.density)
        .filter(|(_, &rho)| rho >= 0.6 * rest)
        .map(|(p, _)| p.get(0))
        .fold(f32::NEG_INFINITY, f32::max);
    let centre = fluid.position.iter().fold(V::ZERO, |acc, &x| acc + x) * (1.0 / fluid.len() as f32);
    (front, centre)
}

/// A world as every rank builds it.
type Make<'a, V> = dyn Fn() -> World<V> + Sync + 'a;

/// The run of `make()` in one process for `steps` steps, its reports, and its positions (by id)
/// after `at` steps; with `nudge`, every seventh particle starts one ulp further along x.
fn one_process<V: Vector>(
    make: &Make<'_, V>,
    steps: usize,
    at: usize,
    nudge: bool,
) -> (World<V>, Vec<StepReport>, Vec<V>) {
    let mut world = make();
    if nudge {
        let mut start = world.fluid.positions_by_id();
        for x in start.iter_mut().step_by(7) {
            x.set(0, f32::from_bits(x.get(0).to_bits() + 1));
        }
        world.set_positions_by_id(&start).unwrap();
    }
    let mut reports = Vec::new();
    let mut early = Vec::new();
    for n in 0..steps {
        reports.push(world.step().unwrap());
        if n + 1 == at {
            early = world.fluid.positions_by_id();
        }
    }
    (world, reports, early)
}

/// The largest distance between the same particles of two position sets (by id).
fn largest_distance<V: Vector>(a: &[V], b: &[V]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (*x - *y).length()).fold(0.0, f32::max)
}

/// DFSPH on `ranks` ranks against one process, held to what the solver's tolerance η
/// (`max_density_error`) and rounding allow. Both runs stop each solve at a mean density error
/// ≤ η, but their pair sums are grouped by different chunks (a rank's particles are a part of
/// the run's), so they round differently, and a solve may stop at another iteration:
/// - every step converges, and the two mean density errors differ by at most η (each lies in
///   [0, η]);
/// - the density solves' iterations over the run agree within 5 %;
/// - for the first `early` steps no particle is farther from its single-process position than
///   4 times the farthest between two single-process runs that start one ulp apart: the flow
///   itself amplifies a rounding difference (with the iteration counts held fixed too), and
///   the split run may differ from one process by rounding, not more;
/// - after `steps`, as the splash makes the flow chaotic, the surge front agrees within a
///   spacing and the centre of mass within `steps`·η·h (a solve that stops with a residual of
///   η may leave a compression of ηρ0 spread over the support radius h: up to ηh a step).
fn dfsph_agrees<V: Vector>(make: &Make<'_, V>, steps: usize, early: usize, ranks: usize) {
    let world = make();
    let eta = world.solver.dfsph().unwrap().options.max_density_error;
    let (h, spacing, rest) = (world.params.support_radius, world.params.spacing, world.params.rest_density);
    let (alone, alone_reports, alone_early) = one_process(make, steps, early, false);
    let (_, _, nudged_early) = one_process(make, early, early, true);
    let rounding = largest_distance(&alone_early, &nudged_early);
    let (reports, at_early, last) = on_ranks(ranks, |comm| {
        let mut run = Distributed::new(make(), comm).unwrap();
        let mut reports = Vec::new();
        let mut at_early = None;
        for n in 0..steps {
            reports.push(run.step().unwrap());
            if n + 1 == early {
                at_early = run.gather(0).unwrap();
            }
        }
        (reports, at_early, run.gather(0).unwrap())
    })
    .swap_remove(0);
    let solver = |r: &StepReport| r.pressure_solver.unwrap();
    let peak_tolerance = world.solver.dfsph().unwrap().options.max_peak_density_error;
    for (a, b) in alone_reports.iter().zip(&reports) {
        assert!(solver(a).converged && solver(b).converged, "{ranks} ranks: step {} converges", b.step);
        // A peak above its tolerance is counted, over every rank.
        for s in [solver(a), solver(b)] {
            assert_eq!(s.peak_density_error > peak_tolerance, s.above_peak.total() > 0, "{ranks} ranks: {s:?}");
        }
        let (ea, eb) = (solver(a).density_error, solver(b).density_error);
        assert!((ea - eb).abs() <= eta, "{ranks} ranks: step {}: mean density errors {ea} and {eb}", b.step);
    }
    let iterations = |r: &[StepReport]| r.iter().map(|r| solver(r).density_iterations as f64).sum::<f64>();
    let (ia, ib) = (iterations(&alone_reports), iterations(&reports));
    assert!((ia - ib).abs() <= 0.05 * ia, "{ranks} ranks: {ib} density iterations against {ia}");
    let off = largest_distance(&alone_early, &at_early.unwrap().positions_by_id());
    eprintln!("{ranks} ranks: {off:e} m off after {early} steps; one ulp apart: {rounding:e}");
    assert!(off <= 4.0 * rounding, "{ranks} ranks: {off} m off after {early} steps; one ulp apart: {rounding} m");
    let last = last.unwrap();
    let ((front_a, centre_a), (front_b, centre_b)) =
        (front_and_centre(&alone.fluid, rest), front_and_centre(&last, rest));
    eprintln!("front {front_a} {front_b} centre {}", (centre_a - centre_b).length());
    assert!((front_a - front_b).abs() <= spacing, "{ranks} ranks: surge front {front_b} against {front_a}");
    let centre = (centre_a - centre_b).length();
    assert!(centre <= steps as f32 * eta * h, "{ranks} ranks: centre of mass {centre} m off");
}

#[test]
fn dfsph_on_one_rank_is_bit_identical() {
    // One rank holds no ghosts, so its pair chunks are the single process's: the exchanges'
    // plumbing (the solver's state carried through the rebuilds, the reductions) changes no
    // bit.
    let mut scene = Scene::<Vec2>::dam_break(2000);
    scene.solver = crate::Solver::Dfsph(Default::default());
    let mut one = scene.build().unwrap();
    while one.step < 150 {
        one.step().unwrap();
    }
    let (state, split) = split_run(&|| scene.build().unwrap(), 1, 150);
    let alone = &one.fluid;
    let bits = |v: &[Vec2]| v.iter().flat_map(|x| [x.x.to_bits(), x.y.to_bits()]).collect::<Vec<_>>();
    let scalars = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert!(bits(&alone.position) == bits(&split.position), "positions differ");
    assert!(bits(&alone.velocity) == bits(&split.velocity), "velocities differ");
    assert!(scalars(&alone.pressure) == scalars(&split.pressure), "pressures differ");
    // The checkpoint state, the solver's warm starts included, is the single process's.
    assert!(scalars(&state.solver_state) == scalars(&one.state().solver_state), "solver states differ");
}

#[test]
fn dfsph_checkpoint_of_two_ranks_resumes_on_three() {
    let mut scene = Scene::<Vec2>::dam_break(4000);
    scene.solver = crate::Solver::Dfsph(Default::default());
    let (state, _) = split_run(&|| scene.build().unwrap(), 2, 40);
    let restore = restorer(&scene, &state);
    // Resumed on three ranks against resumed in one process.
    dfsph_agrees(&restore, 80, 20, 3);
}

#[test]
fn dfsph_3d_dam_break_agrees_with_one_process_on_two_and_three_ranks() {
    let mut scene = Scene::<Vec3A>::dam_break(3000);
    scene.solver = crate::Solver::Dfsph(Default::default());
    for ranks in [2, 3] {
        dfsph_agrees(&|| scene.build().unwrap(), 150, 40, ranks);
    }
}

#[test]
fn dfsph_2d_dam_break_agrees_with_one_process_on_two_and_three_ranks() {
    let mut scene = Scene::<Vec2>::dam_break(4000);
    scene.solver = crate::Solver::Dfsph(Default::default());
    for ranks in [2, 3] {
        dfsph_agrees(&|| scene.build().unwrap(), 300, 60, ranks);
    }
}

/// A density solve held to two iterations leaves particles above a tight peak tolerance; the
/// counts are the run's on every rank, summed over them (a collective all ranks enter, since
/// they agree on the peak), and agree with one process's but for rounding.
#[test]
fn the_particles_left_above_the_peak_tolerance_are_counted_over_the_ranks() {
    let mut scene = Scene::<Vec2>::dam_break(2000);
    let options = crate::DfsphOptions {
        max_iterations: 2,
        max_density_error: 1e-5,
        max_peak_density_error: 1e-4,
        ..Default::default()
    };
    scene.solver = crate::Solver::Dfsph(options);
    let steps = 40;
    let (_, alone, _) = one_process(&|| scene.build().unwrap(), steps, steps, false);
    let per_rank = on_ranks(3, |comm| {
        let mut run = Distributed::new(scene.build().unwrap(), comm).unwrap();
        (0..steps).map(|_| run.step().unwrap().pressure_solver.unwrap()).collect::<Vec<_>>()
    });
    let total = |r: &[crate::solver::SolverReport]| r.iter().map(|s| s.above_peak.total()).sum::<u64>();
    let (one, split) =
        (total(&alone.iter().map(|r| r.pressure_solver.unwrap()).collect::<Vec<_>>()), total(&per_rank[0]));
    eprintln!("above the peak tolerance over {steps} steps: one process {one}, three ranks {split}");
    assert!(one > 0);
    assert!(per_rank.iter().all(|r| r == &per_rank[0]), "every rank holds the run's counts");
    assert!((one as f64 - split as f64).abs() <= 0.05 * one as f64, "{split} against {one}");
}

#[test]
fn ranks_with_different_scenes_are_told_so() {
    let errors = on_ranks(2, |comm| {
        let scene = Scene::<Vec2>::dam_break(200 + 100 * comm.rank());
        Distributed::new(scene.build().unwrap(), comm).unwrap_err().to_string()
    });
    for e in &errors {
        assert!(e.contains("different scene") && e.contains("same file"), "{e}");
    }
}

/// The world of `scene` restored from `state` through the checkpoint's bytes, as each rank
/// (or one process) builds it when it resumes.
fn restorer<'a>(scene: &'a Scene<Vec2>, state: &crate::WorldState<Vec2>) -> impl Fn() -> World<Vec2> + Sync + 'a {
    let bytes = crate::io::checkpoint::encode(state, b"{}");
    move || {
        let (decoded, _) = crate::io::checkpoint::decode::<Vec2>(&bytes).unwrap();
        let mut world = scene.build().unwrap();
        world.restore(decoded).unwrap();
        world
    }
}

/// Steps `run` until `steps`, every rank on its own thread; `make` gives each rank its world.
/// Returns rank 0's gathered state and fluid.
fn split_run<V: Vector>(make: &Make<'_, V>, ranks: usize, steps: u64) -> (crate::WorldState<V>, Fluid<V>) {
    let (state, fluid) = on_ranks(ranks, |comm| {
        let mut run = Distributed::new(make(), comm).unwrap();
        while run.world.step < steps {
            run.step().unwrap();
        }
        (run.state(0).unwrap(), run.gather(0).unwrap())
    })
    .swap_remove(0);
    (state.unwrap(), fluid.unwrap())
}

/// `scene` run to `steps` in one process, and checkpointed by 2 ranks at `steps / 2` (in the
/// single-process format, `check` looking at the state) then resumed to `steps` on 3 ranks
/// and in one process: all three end bit for bit alike, bodies included. Returns the
/// uninterrupted world and the resumed one.
fn resumes_bit_identically(
    scene: &Scene<Vec2>,
    steps: u64,
    check: impl Fn(&crate::WorldState<Vec2>),
) -> (World<Vec2>, World<Vec2>) {
    let mut alone = scene.build().unwrap();
    while alone.step < steps {
        alone.step().unwrap();
    }
    let (state, _) = split_run(&|| scene.build().unwrap(), 2, steps / 2);
    check(&state);
    let restore = restorer(scene, &state);
    let (_, three) = split_run(&restore, 3, steps);
    let mut one = restore();
    while one.step < steps {
        one.step().unwrap();
    }
    let bits = |v: &[Vec2]| v.iter().flat_map(|x| [x.x.to_bits(), x.y.to_bits()]).collect::<Vec<_>>();
    assert_eq!(three.id, alone.fluid.id);
    assert!(bits(&three.position) == bits(&alone.fluid.position), "2 → 3 ranks: positions differ");
    assert!(bits(&three.velocity) == bits(&alone.fluid.velocity), "2 → 3 ranks: velocities differ");
    assert!(bits(&one.fluid.position) == bits(&alone.fluid.position), "2 ranks → 1 process: positions differ");
    assert!(
        one.bodies() == alone.bodies(),
        "2 ranks → 1 process: bodies {:?} against {:?}",
        one.bodies(),
        alone.bodies()
    );
    (alone, one)
}

#[test]
fn a_checkpoint_of_two_ranks_resumes_on_three_and_in_one_process_bit_identically() {
    resumes_bit_identically(&Scene::<Vec2>::dam_break(1500), 400, |_| {});
}

#[test]
fn periodic_axes_across_rank_borders_are_bit_identical() {
    // The dam break in a tank periodic along x: the column spreads both ways, through the
    // periodic faces, across the ranks' borders.
    let mut scene = Scene::<Vec2>::dam_break(1500);
    scene.periodic = [true, false, false];
    for ranks in [2, 3] {
        same_as_one_process(&scene, 300, ranks);
    }
    // Periodic along y, the axis the ranks' ranges are stacked along: the lowest and the
    // highest rank meet through the periodic faces (the column falls through the floor).
    scene.periodic = [false, true, false];
    same_as_one_process(&scene, 300, 3);
    let mut scene = Scene::<Vec3A>::dam_break(3000);
    scene.periodic = [false, false, true];
    same_as_one_process(&scene, 80, 3);
}

#[test]
fn dfsph_options_agree_with_one_process() {
    let base = crate::DfsphOptions::default();
    let mut skin = Scene::<Vec2>::dam_break(4000);
    skin.solver = crate::Solver::Dfsph(base);
    skin.neighbor_skin = Some(0.1);
    let mut continuity = Scene::<Vec2>::dam_break(4000);
    continuity.solver = crate::Solver::Dfsph(crate::DfsphOptions { continuity_density: true, ..base });
    // Two-sided pressures are for closed domains: a box of fluid, periodic both ways, with a
    // Taylor–Green vortex's velocities and no gravity.
    let mut two_sided = Scene::<Vec2>::new(Vec2::ZERO, Vec2::ONE, 1.0 / 64.0, (Vec2::ZERO, Vec2::ONE));
    two_sided.periodic = [true, true, false];
    two_sided.gravity = Vec2::ZERO;
    two_sided.kernel = crate::kernel::KernelChoice::WendlandC2;
    two_sided.support_ratio = 4.0;
    two_sided.solver = crate::Solver::Dfsph(crate::DfsphOptions { negative_pressure: true, relaxation: 0.25, ..base });
    let vortex = || {
        let mut world = two_sided.build().unwrap();
        let tau = std::f32::consts::TAU;
        for (x, v) in world.fluid.position.iter().zip(&mut world.fluid.velocity) {
            *v = Vec2::new(-(tau * x.x).cos() * (tau * x.y).sin(), (tau * x.x).sin() * (tau * x.y).cos()) * 0.5;
        }
        world
    };
    let mut tension = Scene::<Vec2>::dam_break(4000);
    tension.solver = crate::Solver::Dfsph(base);
    // Slip walls: adhesion on no-slip walls drifts beyond this test's rounding bound (open,
    // VALIDATION.md "The defaults"); the no-slip split is checked by the cases above.
    tension.forces.viscosity_model = crate::params::ViscosityModel::Muller2003;
    tension.forces.surface_tension = Some(crate::params::SurfaceTensionOptions {
        sigma: 0.0728,
        model: crate::params::SurfaceTensionModel::Akinci2013,
        adhesion: 0.5,
    });
    let build = |scene: &Scene<Vec2>| scene.build().unwrap();
    let cases: [(&str, &Make<'_, Vec2>); 4] = [
        ("skin", &|| build(&skin)),
        ("continuity", &|| build(&continuity)),
        ("two-sided", &vortex),
        ("tension", &|| build(&tension)),
    ];
    for (name, make) in cases {
        eprintln!("{name}");
        dfsph_agrees(make, 120, 30, 3);
    }
}

#[test]
fn obstacles_and_moving_walls_are_bit_identical() {
    // A block in the surge's path, and the floor moving along itself (no slip at its speed).
    let mut scene = Scene::<Vec2>::dam_break(1500);
    scene.obstacles.push(crate::boundary::Shape::Box { lo: Vec2::new(1.05, 0.0), hi: Vec2::new(1.25, 0.3) });
    scene.forces.viscosity_model = crate::params::ViscosityModel::Morris1997;
    scene.moving_walls.push((1, false, Vec2::new(0.5, 0.0)));
    for ranks in [2, 3] {
        same_as_one_process(&scene, 300, ranks);
    }
    let mut scene = Scene::<Vec3A>::dam_break(3000);
    scene.obstacles.push(crate::boundary::Shape::Sphere { center: Vec3A::new(0.62, 0.0, 0.5), radius: 0.1 });
    same_as_one_process(&scene, 100, 3);
}

/// A dam break's surge onto rigid bodies (a heavy box on the floor, a light one dropped on
/// the column, a disc falling ahead of it),
/// under WCSPH: every rank holds every body particle, the loads are the whole run's (exact
/// sums of the ranks' shares), and the run is bit-identical to one process, bodies included.
fn bodies_scene<V: Vector>(particles: usize) -> Scene<V> {
    use crate::bodies::Body;
    use crate::boundary::Shape;
    let mut scene = Scene::<V>::dam_break(particles);
    let hi = scene.domain_hi;
    // Fractions of the domain along x and y (z: 0.3 of it), for corners and sizes alike.
    let at = |x: f32, y: f32| {
        V::from_fn(|a| match a {
            0 => x * hi.get(0),
            1 => y * hi.get(1),
            _ => 0.3 * hi.get(a),
        })
    };
    let size = at;
    scene.bodies.push(Body::new(Shape::Box { lo: at(0.27, 0.0), hi: at(0.27, 0.0) + size(0.08, 0.08) }, 1500.0));
    scene.bodies.push(Body::new(Shape::Box { lo: at(0.1, 0.67), hi: at(0.1, 0.67) + size(0.1, 0.05) }, 500.0));
    scene.bodies.push(Body::new(Shape::Sphere { center: at(0.5, 0.3), radius: 0.05 * hi.get(1) }, 800.0));
    scene
}

#[test]
fn rigid_bodies_are_bit_identical_on_two_and_three_ranks() {
    let scene = bodies_scene::<Vec2>(1500);
    // The surge moves them all, and loads every body.
    let mut world = scene.build().unwrap();
    let start = world.bodies();
    for _ in 0..800 {
        world.step().unwrap();
    }
    for (k, (a, b)) in start.iter().zip(world.bodies()).enumerate() {
        let moved = (0..2).map(|i| (a.center[i] - b.center[i]).powi(2)).sum::<f32>().sqrt();
        assert!(moved > 1e-4, "body {k} moved {moved} m: {b:?}");
    }
    assert!(world.bodies()[..2].iter().all(|b| b.load.force[0] != 0.0), "{:?}", world.bodies());
    for ranks in [2, 3] {
        let stats = same_as_one_process(&scene, 800, ranks);
        assert!(stats.iter().map(|s| s.migrated).sum::<u64>() > 0);
        assert!(stats.iter().all(|s| s.rebalances > 0), "the boundary moved between the ranks: {stats:?}");
    }
    let scene = bodies_scene::<Vec3A>(3000);
    same_as_one_process(&scene, 100, 3);
    // Across periodic faces too.
    let mut scene = bodies_scene::<Vec2>(1500);
    scene.periodic = [true, false, false];
    same_as_one_process(&scene, 300, 3);
}

#[test]
fn a_checkpoint_of_two_ranks_with_bodies_resumes_on_three_and_in_one_process_bit_identically() {
    // A split run's checkpoint leaves the boundary's order out: the restore sorts it.
    let split_state = |state: &crate::WorldState<Vec2>| {
        assert!(state.bodies.as_ref().is_some_and(|b| b.boundary_order.is_empty()));
    };
    resumes_bit_identically(&bodies_scene::<Vec2>(1500), 300, split_state);
}

/// DFSPH with rigid bodies in the surge on 3 ranks against one process: every step converges
/// with mean density errors within the tolerance of each other, and after 40 steps the fluid
/// and the bodies are no farther from one process's than 4 times what separates two
/// one-process runs started one ulp apart (the heavy box at the column's foot makes this flow
/// chaotic within a few dozen steps, so the dam breaks' later front and centre checks do not
/// apply).
#[test]
fn dfsph_with_rigid_bodies_agrees_with_one_process() {
    let mut scene = bodies_scene::<Vec2>(3000);
    scene.solver = crate::Solver::Dfsph(Default::default());
    let make = || scene.build().unwrap();
    let eta = make().solver.dfsph().unwrap().options.max_density_error;
    let steps = 40;
    let (alone, alone_reports, alone_x) = one_process(&make, steps, steps, false);
    let (nudged, _, nudged_x) = one_process(&make, steps, steps, true);
    let centres = |a: &World<Vec2>, b: &[crate::bodies::BodyState]| {
        a.bodies()
            .iter()
            .zip(b)
            .map(|(x, y)| (0..2).map(|i| (x.center[i] - y.center[i]).abs()).fold(0.0, f32::max))
            .fold(0.0, f32::max)
    };
    let (rounding, body_rounding) = (largest_distance(&alone_x, &nudged_x), centres(&alone, &nudged.bodies()));
    let (reports, fluid, bodies) = on_ranks(3, |comm| {
        let mut run = Distributed::new(make(), comm).unwrap();
        let reports: Vec<StepReport> = (0..steps).map(|_| run.step().unwrap()).collect();
        (reports, run.gather(0).unwrap(), run.world.bodies())
    })
    .swap_remove(0);
    let solver = |r: &StepReport| r.pressure_solver.unwrap();
    for (a, b) in alone_reports.iter().zip(&reports) {
        assert!(solver(a).converged && solver(b).converged, "step {} converges", b.step);
        let (ea, eb) = (solver(a).density_error, solver(b).density_error);
        assert!((ea - eb).abs() <= eta, "step {}: mean density errors {ea} and {eb}", b.step);
    }
    let off = largest_distance(&alone_x, &fluid.unwrap().positions_by_id());
    let body_off = centres(&alone, &bodies);
    eprintln!(
        "fluid {off:e} m off (one ulp apart: {rounding:e}), bodies {body_off:e} m (one ulp apart: {body_rounding:e})"
    );
    assert!(off <= 4.0 * rounding, "{off} m off after {steps} steps; one ulp apart: {rounding} m");
    assert!(body_off <= 4.0 * body_rounding + 1e-6, "bodies {body_off} m off; one ulp apart: {body_rounding} m");
}

/// A 2D tank 0.4 × 0.3 m whose right face is open (a sink): a block of water against it
/// drains out through it while a jet from an emitter high on the left, 1 m/s downwards, falls
/// into the tank. The emitter's face lies within a row of grid cells, not on its edge, so a new
/// layer often shares its cells with the layer before: the order within a cell of the
/// particles created since the last rebuild is tested.
fn flowing_scene() -> Scene<Vec2> {
    use crate::emitters::{Emitter, Face, Sink};
    let mut scene = Scene::new(Vec2::ZERO, Vec2::new(0.4, 0.3), 0.01, (Vec2::new(0.2, 0.0), Vec2::new(0.4, 0.15)));
    scene.emitters.push(Emitter::new(
        Vec2::new(0.06, 0.245),
        Vec2::new(0.0, -1.0),
        Face::Rectangle { width: 0.06, height: 0.0 },
    ));
    scene.sinks.push(Sink::Face { axis: 0, upper: true });
    scene
}

/// Emitters and sinks split between ranks: each rank removes its own particles in the sinks
/// and keeps the new particles of its cells (keyed after every other, in the order of their
/// ids), and every rank counts the whole run's; the run is bit-identical to one process, from
/// the scene (each rank adding its own fluid, then opening the emitters) and from a whole world.
#[test]
fn emitters_and_sinks_are_bit_identical_on_two_and_three_ranks() {
    let scene = flowing_scene();
    let steps = 400;
    let mut alone = scene.build().unwrap();
    for _ in 0..steps {
        alone.step().unwrap();
    }
    let flow = alone.flow().unwrap();
    assert!(flow.created > 40 && flow.removed > 20, "the run creates and removes particles: {flow:?}");
    for ranks in [2, 3] {
        let stats = same_as_one_process(&scene, steps, ranks);
        assert!(stats.iter().all(|s| s.owned > 0), "{stats:?}");
    }
    same_along(&scene, steps, 3, Some(Curve::Linear));
    // Over 16 ranks, rebalanced as the jet and the drain move the fluid.
    let stats = same_as_one_process(&scene, 150, 16);
    assert!(stats.iter().all(|s| s.rebalances > 0), "{stats:?}");
    // A tank that starts empty: every rank starts without fluid, and the emitter's fill it.
    let mut empty = scene.clone();
    empty.fluid.clear();
    same_as_one_process(&empty, 150, 3);
}

/// A checkpoint of two ranks taken just after an emitter created a layer (the lists to be
/// rebuilt, so without their positions, as one process's would be) resumes on three ranks and
/// in one process bit-identically.
#[test]
fn a_checkpoint_of_two_ranks_taken_as_an_emitter_creates_resumes_bit_identically() {
    let scene = flowing_scene();
    let steps = 300;
    let mut alone = scene.build().unwrap();
    while alone.step < steps {
        alone.step().unwrap();
    }
    // Two ranks stepped until a step that created particles, past the first hundred.
    let state = on_ranks(2, |comm| {
        let mut run = Distributed::from_scene(scene.build_without_fluid().unwrap(), &scene, comm).unwrap();
        loop {
            let before = run.world.flow().unwrap().created;
            run.step().unwrap();
            if run.world.step > 100 && run.world.flow().unwrap().created > before {
                break;
            }
        }
        run.state(0).unwrap()
    })
    .swap_remove(0)
    .unwrap();
    assert!(state.reference.is_none(), "the lists are to be rebuilt after a creation");
    assert!(state.flow.as_ref().is_some_and(|f| f.created > 0), "{:?}", state.flow);
    let restore = restorer(&scene, &state);
    let (end, three) = on_ranks(3, |comm| {
        let mut run = Distributed::new(restore(), comm).unwrap();
        while run.world.step < steps {
            run.step().unwrap();
        }
        (run.world.flow(), run.gather(0).unwrap())
    })
    .swap_remove(0);
    let three = three.unwrap();
    let mut one = restore();
    while one.step < steps {
        one.step().unwrap();
    }
    let bits = |v: &[Vec2]| v.iter().flat_map(|x| [x.x.to_bits(), x.y.to_bits()]).collect::<Vec<_>>();
    assert_eq!(end, alone.flow());
    assert_eq!(three.id, alone.fluid.id);
    assert!(bits(&three.position) == bits(&alone.fluid.position), "2 → 3 ranks: positions differ");
    assert!(bits(&three.velocity) == bits(&alone.fluid.velocity), "2 → 3 ranks: velocities differ");
    assert_eq!(one.fluid.id, alone.fluid.id);
    assert!(bits(&one.fluid.position) == bits(&alone.fluid.position), "2 ranks → 1 process: positions differ");
}

/// DFSPH with an emitter and a sink: bit-identical on one rank; on two and three, every solve
/// converges, and the run creates what one process creates (within the one layer a slightly
/// different step size may move across the end) and removes as many within 5 %.
#[test]
fn dfsph_with_emitters_and_sinks_agrees_with_one_process() {
    let mut scene = flowing_scene();
    scene.solver = crate::Solver::Dfsph(Default::default());
    let steps = 200;
    same_as_one_process(&scene, steps, 1);
    let mut alone = scene.build().unwrap();
    for _ in 0..steps {
        alone.step().unwrap();
    }
    let flow = alone.flow().unwrap();
    assert!(flow.removed > 10, "{flow:?}");
    let layer = alone.emitters()[0].face_points(scene.spacing).len() as u64;
    for ranks in [2, 3] {
        let (reports, split) = on_ranks(ranks, |comm| {
            let mut run = Distributed::from_scene(scene.build_without_fluid().unwrap(), &scene, comm).unwrap();
            let reports: Vec<StepReport> = (0..steps).map(|_| run.step().unwrap()).collect();
            (reports, run.world.flow().unwrap())
        })
        .swap_remove(0);
        assert!(reports.iter().all(|r| r.pressure_solver.unwrap().converged), "{ranks} ranks");
        assert!(split.created.abs_diff(flow.created) <= layer, "{ranks} ranks: {split:?} against {flow:?}");
        let removed = split.removed.abs_diff(flow.removed) as f64 / flow.removed as f64;
        assert!(removed <= 0.05, "{ranks} ranks: {split:?} against {flow:?}");
    }
}
