//! The step loop does not allocate once its buffers have grown: a counting global allocator
//! watches 100 steps of a 2D and a 3D dam break after a short run-in. Steps that reuse the
//! neighbour lists allocate nothing; a rebuild may grow a block of the lists now and then
//! (each keeps half again the room it last needed), at most once per block over the window.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use eddy::glam::{Vec2, Vec3A};
use eddy::{Scene, Vector};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// (allocations in steps that reused the lists, in steps that rebuilt them, blocks of the
/// fluid and boundary lists — and of DFSPH's pair records, which grow with them).
fn allocations_during_steps<V: Vector>(particles: usize, dfsph: bool) -> (usize, usize, usize) {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    pool.install(|| {
        let start = ALLOCATIONS.load(Ordering::SeqCst);
        let mut scene = Scene::<V>::dam_break(particles);
        if dfsph {
            scene.solver = eddy::Solver::Dfsph(Default::default());
        }
        let mut world = scene.build().unwrap();
        assert!(ALLOCATIONS.load(Ordering::SeqCst) > start, "the counter sees the set-up's allocations");
        for _ in 0..20 {
            world.step().unwrap();
        }
        let (mut steady, mut rebuilding) = (0, 0);
        for _ in 0..100 {
            let before = ALLOCATIONS.load(Ordering::SeqCst);
            let report = world.step().unwrap();
            let allocated = ALLOCATIONS.load(Ordering::SeqCst) - before;
            if report.rebuilt {
                rebuilding += allocated;
            } else {
                steady += allocated;
            }
        }
        let per_block = if dfsph { 3 } else { 2 };
        (steady, rebuilding, per_block * world.fluid.len().div_ceil(eddy::neighbors::BLOCK))
    })
}

#[test]
fn the_step_loop_does_not_allocate() {
    for dfsph in [false, true] {
        for (dimension, (steady, rebuilding, blocks)) in
            [(2, allocations_during_steps::<Vec2>(5000, dfsph)), (3, allocations_during_steps::<Vec3A>(5000, dfsph))]
        {
            println!("{dimension}D, DFSPH {dfsph}: {steady} allocations in steady steps, {rebuilding} in rebuilds");
            assert_eq!(steady, 0, "{dimension}D (DFSPH {dfsph}) steps that reused the lists allocated");
            assert!(
                rebuilding <= blocks,
                "{dimension}D (DFSPH {dfsph}) rebuilds allocated {rebuilding} times ({blocks} list blocks)"
            );
        }
    }
}
