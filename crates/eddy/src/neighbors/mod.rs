//! Neighbour search on a uniform grid with a counting sort.
//!
//! Particles are sorted by cell in linear order (x fastest) every step, and the caller reorders
//! its particle arrays in that order, so that the particles of a cell — and of a run of cells
//! along x — are contiguous in memory (Müller 2003 found 10× from this kind of locality). A
//! particle's neighbours are found by walking 3^(D−1) contiguous x-runs: cells are one support
//! radius along y and z and a quarter of it along x, so a run covers 2¼ radii instead of 3.
//! (Cubic cells of half the radius, with runs trimmed to the ball, scan fewer candidates but
//! are slower: BENCHMARKS.md.)
//!
//! The grid is clamped to a fixed box: a particle outside it is put into the nearest border cell.
//! Clamping moves cell coordinates by at most as much as positions, so two particles within the
//! support radius still land in cells the stencil covers and every neighbour is still found; one stray
//! particle only costs time, never memory. [`Grid::outside`] reports how many were clamped.
//!
//! Axes can be periodic ([`Grid::periodic`]): the grid then spans exactly one period along them,
//! the stencil wraps around, and each wrapped run comes with the image offset of its points, so
//! distances are those of the nearest image ([`Periodicity::min_image`]).
//!
//! [`brute_force`] is the all-pairs reference every variant is tested against.
//!
//! [`Neighborhoods`] holds a step's lists (each fluid particle's fluid and boundary
//! neighbours), and [`NeighborSearch`] says where to search when they are rebuilt: every
//! solver and force pass reads them from here.

mod grid;
mod list;
mod periodic;

pub use grid::{Grid, GridError, MAX_CELLS, X_SPLIT};
pub use list::{NeighborList, BLOCK};
pub use periodic::Periodicity;

use rayon::prelude::*;

use crate::vector::Vector;

/// Where to search for neighbours when the lists are rebuilt.
#[derive(Debug, Clone, Copy)]
pub(crate) struct NeighborSearch<'a, V: Vector> {
    /// The fluid's grid (fluid sorted by it and bound to it).
    pub fluid: &'a Grid<V>,
    /// The boundary's grid (boundary bound to it).
    pub boundary: &'a Grid<V>,
    /// The search radius: the support radius plus the skin.
    pub radius: f32,
}

/// The neighbour lists of a step and the density pass's scratch, kept between steps.
#[derive(Debug, Clone, Default)]
pub struct Neighborhoods {
    /// Fluid neighbours of every fluid particle (empty when no pass needs them: DFSPH then
    /// takes its pairs straight from the grid).
    pub fluid: NeighborList,
    /// Boundary neighbours of every fluid particle.
    pub boundary: NeighborList,
    /// Σ_b ψ_b W_ib per fluid particle, from the density pass.
    pub(crate) boundary_density: Vec<f32>,
}

/// Reorders `data` into sorted order, `data[k] = old[order[k]]`, through `scratch` (swapped in).
pub fn reorder<T: Copy + Send + Sync>(data: &mut Vec<T>, scratch: &mut Vec<T>, order: &[u32]) {
    scratch.clear();
    scratch.par_extend(order.par_iter().map(|&i| data[i as usize]));
    std::mem::swap(data, scratch);
}

/// Squared distance, summed over the axes in order (x, then y, then z): the exact value the
/// neighbour search compares with the radius.
#[inline(always)]
pub fn distance_squared<V: Vector>(a: V, b: V) -> f32 {
    let d = a - b;
    let mut sum = d.get(0) * d.get(0) + d.get(1) * d.get(1);
    if V::DIM == 3 {
        sum += d.get(2) * d.get(2);
    }
    sum
}

/// All-pairs reference: the indices `j` with `|p − points[j]|² < radius²`, ascending.
pub fn brute_force<V: Vector>(points: &[V], p: V, radius: f32) -> Vec<usize> {
    let r2max = radius * radius;
    (0..points.len()).filter(|&j| distance_squared(p, points[j]) < r2max).collect()
}

/// x_a − x_b, the nearest periodic image's when `PERIODIC` (a const parameter, so that passes
/// over domains without periodic axes compile without the image selects).
#[inline(always)]
pub(crate) fn difference<V: Vector, const PERIODIC: bool>(images: &Periodicity<V>, a: V, b: V) -> V {
    if PERIODIC {
        images.min_image(a - b)
    } else {
        a - b
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{Vec2, Vec3A};
    use proptest::prelude::*;

    /// Sorts with the grid, reorders, builds the list, and compares every query's neighbour set
    /// (as original indices) with the brute-force set.
    fn check_against_brute_force<V: Vector>(points: Vec<V>, lo: V, hi: V, radius: f32) {
        let mut grid = Grid::new(lo, hi, radius).unwrap();
        let (order, list, counted) = lists(&mut grid, &points, radius);
        let mut total = 0;
        for (k, &original) in order.iter().enumerate() {
            let mut found: Vec<usize> = list.of(k).iter().map(|&j| order[j as usize] as usize).collect();
            found.sort_unstable();
            let expected = brute_force(&points, points[original as usize], radius);
            assert_eq!(found, expected, "neighbours of particle {original}");
            assert_eq!(counted[k] as usize, expected.len());
            total += expected.len();
        }
        assert_eq!(list.pair_count(), total);
        // The scan ahead finds exactly the list's neighbours in later slots, in its order.
        let r2 = radius * radius;
        for (k, &original) in order.iter().enumerate() {
            let mut ahead = Vec::new();
            grid.for_each_hit_ahead(k, points[original as usize], r2, |j, _| ahead.push(j as u32));
            let later: Vec<u32> = list.of(k).iter().copied().filter(|&j| j as usize > k).collect();
            assert_eq!(ahead, later, "neighbours ahead of slot {k}");
        }
    }

    /// Sorts `points` with `grid`, reorders and binds them, and builds the lists within
    /// `radius`, counting the hits: (the grid's order, the lists, the counts per sorted slot).
    fn lists<V: Vector>(grid: &mut Grid<V>, points: &[V], radius: f32) -> (Vec<u32>, NeighborList, Vec<f32>) {
        grid.sort(points);
        let order = grid.order().to_vec();
        let mut sorted = points.to_vec();
        reorder(&mut sorted, &mut Vec::new(), &order);
        grid.bind(&sorted);
        let mut list = NeighborList::new();
        let mut counted = vec![0.0; sorted.len()];
        list.build(grid, &sorted, radius, &mut counted, |_, _| 1.0);
        (order, list, counted)
    }

    /// Points snapped to multiples of `radius / 4` lie exactly on cell faces and at radius.
    fn points_strategy(dim: usize) -> impl Strategy<Value = (Vec<[f32; 3]>, f32)> {
        (prop::collection::vec((prop::array::uniform3(-0.3f32..1.3), any::<bool>()), 1..300), 0.05f32..0.4).prop_map(
            move |(raw, radius)| {
                let pts = raw
                    .into_iter()
                    .map(|(mut p, snap)| {
                        if snap {
                            for x in &mut p {
                                *x = (*x / (radius * 0.25)).round() * radius * 0.25;
                            }
                        }
                        if dim == 2 {
                            p[2] = 0.0;
                        }
                        p
                    })
                    .collect();
                (pts, radius)
            },
        )
    }

    /// The periodic grid against brute force with nearest-image distances, points wrapped into
    /// the box `[0, 1)^D` (some exactly on its lower faces).
    fn check_periodic<V: Vector>(points: Vec<V>, radius: f32, periodic: [bool; 3]) {
        let (lo, hi) = (V::ZERO, V::splat(1.0));
        let Ok(mut grid) = Grid::periodic(lo, hi, radius, periodic) else { return };
        let images = grid.periodicity();
        let points: Vec<V> = points.into_iter().map(|p| images.wrap(p).max(lo).min(hi)).collect();
        let (order, list, _) = lists(&mut grid, &points, radius);
        for (k, &original) in order.iter().enumerate() {
            let mut found: Vec<usize> = list.of(k).iter().map(|&j| order[j as usize] as usize).collect();
            found.sort_unstable();
            let p = points[original as usize];
            // The grid measures to the image x + L, the reference takes (p − x) ± L: the two
            // round differently, so pairs within a rounding error of the radius may go either way.
            let within = |factor: f32| -> Vec<usize> {
                let r2 = radius * radius * factor;
                (0..points.len()).filter(|&j| images.distance_squared(p, points[j]) < r2).collect()
            };
            let (surely, possibly) = (within(1.0 - 1e-5), within(1.0 + 1e-5));
            assert!(
                surely.iter().all(|j| found.contains(j)) && found.iter().all(|j| possibly.contains(j)),
                "neighbours of particle {original} (periodic {periodic:?}): {found:?} vs {surely:?}"
            );
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn periodic_grid_matches_brute_force(
            (pts, radius) in points_strategy(3),
            px in any::<bool>(), py in any::<bool>(), pz in any::<bool>(),
        ) {
            let radius = radius.min(0.3);
            let points2: Vec<Vec2> = pts.iter().map(|p| Vec2::new(p[0], p[1])).collect();
            check_periodic(points2, radius, [px, py, false]);
            let points3: Vec<Vec3A> = pts.iter().map(|p| Vec3A::from(*p)).collect();
            check_periodic(points3, radius, [px, py, pz]);
        }

        #[test]
        fn grid_matches_brute_force_2d((pts, radius) in points_strategy(2)) {
            let points: Vec<Vec2> = pts.iter().map(|p| Vec2::new(p[0], p[1])).collect();
            check_against_brute_force(points, Vec2::ZERO, Vec2::ONE, radius);
        }

        #[test]
        fn grid_matches_brute_force_3d((pts, radius) in points_strategy(3)) {
            let points: Vec<Vec3A> = pts.iter().map(|p| Vec3A::from(*p)).collect();
            check_against_brute_force(points, Vec3A::ZERO, Vec3A::ONE, radius);
        }
    }

    #[test]
    fn far_away_particle_is_clamped_and_reported() {
        let mut points: Vec<Vec3A> = (0..50).map(|i| Vec3A::splat(i as f32 * 0.02)).collect();
        points.push(Vec3A::new(1e9, -1e9, 3.0));
        points.push(Vec3A::new(1e9 + 0.01, -1e9, 3.0));
        let mut grid = Grid::new(Vec3A::ZERO, Vec3A::ONE, 0.1).unwrap();
        assert_eq!(grid.cell_count(), (10 * X_SPLIT + 1) * 11 * 11);
        grid.sort(&points);
        assert_eq!(grid.outside(), 2);
        check_against_brute_force(points, Vec3A::ZERO, Vec3A::ONE, 0.1);
    }

    #[test]
    fn periodic_axes_too_short_are_refused_and_pairs_across_faces_are_found() {
        let err = Grid::<Vec2>::periodic(Vec2::ZERO, Vec2::new(1.0, 1.0), 0.4, [false, true, false]).unwrap_err();
        assert!(matches!(err, GridError::PeriodTooShort { needed: 3, .. }), "{err}");
        // Two points on opposite faces, 0.1 apart through the face.
        let mut grid = Grid::<Vec2>::periodic(Vec2::ZERO, Vec2::ONE, 0.2, [true, true, false]).unwrap();
        let points = vec![Vec2::new(0.02, 0.5), Vec2::new(0.92, 0.5)];
        let (_, list, _) = lists(&mut grid, &points, 0.2);
        assert_eq!(list.pair_count(), 4, "each point finds itself and the other across the face");
        let d = grid.periodicity().min_image(points[0] - points[1]);
        assert!((d.x - 0.1).abs() < 1e-6, "{d:?}");
    }

    #[test]
    fn huge_domains_are_refused() {
        let err = Grid::new(Vec3A::ZERO, Vec3A::splat(1e4), 0.01).unwrap_err();
        assert!(matches!(err, GridError::TooManyCells { .. }), "{err}");
        assert!(err.to_string().contains("shrink the domain"));
        assert!(Grid::new(Vec2::ZERO, Vec2::ONE, 0.0).is_err());
        assert!(Grid::new(Vec2::ZERO, Vec2::new(f32::NAN, 1.0), 0.1).is_err());
    }

    #[test]
    fn nan_positions_do_not_panic() {
        let points = vec![Vec2::new(f32::NAN, 0.5), Vec2::new(0.5, 0.5)];
        let mut grid = Grid::new(Vec2::ZERO, Vec2::ONE, 0.1).unwrap();
        grid.sort(&points);
        assert_eq!(grid.outside(), 1);
    }
}
