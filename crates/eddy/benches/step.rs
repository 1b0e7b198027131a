//! Criterion benchmarks: neighbour-grid rebuild and one full Müller 2003 step on the peers' dam
//! breaks (`../shared/peers/salva-bench/README.md`): 2D 10k and 40k, 3D 20k and 100k fluid
//! particles, with boundary particles. Throughput is reported in fluid particles (elements), so
//! criterion prints particle-steps per second. Run with `cargo bench -p eddy`; set
//! `RAYON_NUM_THREADS=1` for one thread.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use eddy::glam::{Vec2, Vec3A};
use eddy::neighbors::Grid;
use eddy::{Scene, Vector, World};

/// A dam break advanced a few steps, so the particles are no longer on their lattice.
fn warmed<V: Vector>(particles: usize) -> World<V> {
    let mut world = Scene::<V>::dam_break(particles).build().expect("dam break scene");
    for _ in 0..10 {
        world.step().expect("warm-up step");
    }
    world
}

fn bench_scene<V: Vector>(c: &mut Criterion, name: &str, particles: usize) {
    let mut world = warmed::<V>(particles);
    let n = world.fluid.len();
    let mut group = c.benchmark_group(name);
    group.throughput(Throughput::Elements(n as u64));
    group.sample_size(if n > 50_000 { 10 } else { 20 });
    // The world's own grid box: the tank plus a margin of boundary layers and one radius.
    let tank = if V::DIM == 2 { [4.0, 3.0, 0.0] } else { [2.0, 1.5, 1.0] };
    let margin = 3.0 * world.params.support_radius;
    let (lo, hi) = (V::splat(-margin), V::from_fn(|a| tank[a] + margin));
    let mut grid = Grid::new(lo, hi, world.params.support_radius * (1.0 + world.skin())).expect("grid");
    group.bench_function(BenchmarkId::new("grid_sort", n), |b| b.iter(|| grid.sort(&world.fluid.position)));
    group.bench_function(BenchmarkId::new("step", n), |b| b.iter(|| world.step().expect("step")));
    group.finish();
}

fn benches(c: &mut Criterion) {
    bench_scene::<Vec2>(c, "dam2d", 10_000);
    bench_scene::<Vec2>(c, "dam2d", 40_000);
    bench_scene::<Vec3A>(c, "dam3d", 20_000);
    bench_scene::<Vec3A>(c, "dam3d", 100_000);
}

criterion_group!(step, benches);
criterion_main!(step);
