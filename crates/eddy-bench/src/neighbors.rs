//! The talk's open question: is a KD-tree (or quadtree) neighbour search worth it for SPH?
//! Fixed-radius all-pairs search — every particle's neighbours within the support radius, what
//! an SPH step needs — three ways on the same points:
//!
//! - **eddy's grid**: counting sort into cells of the radius, reorder, then the vectorised
//!   candidate scan of [`NeighborList::build`] (what a step does at a rebuild);
//! - **KD-tree**: kiddo's `ImmutableKdTree` (balanced, built from the slice), then one
//!   `within_unsorted` query per particle, in parallel;
//! - **brute force**: every pair, in parallel (only while it takes reasonable time).
//!
//! The points: a fluid lattice of spacing dx jittered by ±dx/4 (fixed seed) in a unit square or
//! cube, radius 2dx (eddy's default support: ~13 neighbours in 2D, ~34 in 3D). The three must
//! find the same number of pairs, or the run stops.

use std::time::Instant;

use eddy::glam::{Vec2, Vec3A};
use eddy::neighbors::{Grid, NeighborList};
use eddy::Vector;
use kiddo::immutable::float::kdtree::ImmutableKdTree;
use kiddo::SquaredEuclidean;
use rayon::prelude::*;

/// The timings of one N.
#[derive(Debug, Clone, PartialEq)]
pub struct Timing {
    /// Dimension.
    pub dimension: usize,
    /// Points.
    pub points: usize,
    /// Pairs found (self pairs included).
    pub pairs: usize,
    /// Grid: sort + reorder, then the list build (s).
    pub grid: (f64, f64),
    /// KD-tree: build, then the queries (s).
    pub kdtree: (f64, f64),
    /// Brute force (s), when run.
    pub brute: Option<f64>,
}

/// A jittered lattice of about `n` points in the unit box, and the spacing.
pub fn points<V: Vector>(n: usize) -> (Vec<V>, f32) {
    let per_axis = (n as f64).powf(1.0 / V::DIM as f64).round().max(2.0) as usize;
    let dx = 1.0 / per_axis as f32;
    let mut state = 0x2545_f491u32;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 17;
        state ^= state << 5;
        (state >> 8) as f32 / (1u32 << 24) as f32 - 0.5
    };
    let total = per_axis.pow(V::DIM as u32);
    let points = (0..total)
        .map(|k| {
            let mut index = k;
            V::from_fn(|_| {
                let i = index % per_axis;
                index /= per_axis;
                ((i as f32 + 0.5) * dx + 0.5 * dx * next()).clamp(0.0, 1.0)
            })
        })
        .collect();
    (points, dx)
}

fn grid_search<V: Vector>(points: &[V], radius: f32) -> (usize, f64, f64) {
    let start = Instant::now();
    let mut grid = Grid::new(V::ZERO, V::splat(1.0), radius).expect("a valid grid");
    grid.sort(points);
    let sorted: Vec<V> = grid.order().par_iter().map(|&i| points[i as usize]).collect();
    grid.bind(&sorted);
    let sorted_at = Instant::now();
    let mut list = NeighborList::new();
    let mut sums = vec![0.0f32; sorted.len()];
    list.build(&grid, &sorted, radius, &mut sums, |_, _| 0.0);
    let built = Instant::now();
    (list.pair_count(), (sorted_at - start).as_secs_f64(), (built - sorted_at).as_secs_f64())
}

fn kdtree_search<V: Vector, const K: usize>(points: &[V], radius: f32) -> (usize, f64, f64) {
    let start = Instant::now();
    let coordinates: Vec<[f32; K]> = points.iter().map(|p| std::array::from_fn(|a| p.get(a))).collect();
    let tree: ImmutableKdTree<f32, u32, K, 32> = ImmutableKdTree::new_from_slice(&coordinates);
    let built = Instant::now();
    // Strictly closer than the radius, as the grid; kiddo's bound is inclusive.
    let r2 = radius * radius;
    let pairs: usize = coordinates
        .par_iter()
        .map(|q| tree.within_unsorted::<SquaredEuclidean>(q, r2).iter().filter(|n| n.distance < r2).count())
        .sum();
    let queried = Instant::now();
    (pairs, (built - start).as_secs_f64(), (queried - built).as_secs_f64())
}

fn brute_force<V: Vector>(points: &[V], radius: f32) -> (usize, f64) {
    let start = Instant::now();
    let r2 = radius * radius;
    let pairs = points
        .par_iter()
        .map(|&p| points.iter().filter(|&&q| eddy::neighbors::distance_squared(p, q) < r2).count())
        .sum();
    (pairs, start.elapsed().as_secs_f64())
}

fn time_one<V: Vector, const K: usize>(n: usize, brute: bool) -> anyhow::Result<Timing> {
    let (points, dx) = points::<V>(n);
    let radius = 2.0 * dx;
    let (pairs, sort, build) = grid_search(&points, radius);
    let (tree_pairs, tree_build, query) = kdtree_search::<V, K>(&points, radius);
    anyhow::ensure!(
        pairs == tree_pairs,
        "N = {}: the grid found {pairs} pairs, the KD-tree {tree_pairs}",
        points.len()
    );
    let brute = if brute {
        let (brute_pairs, seconds) = brute_force(&points, radius);
        anyhow::ensure!(
            pairs == brute_pairs,
            "N = {}: the grid found {pairs} pairs, brute force {brute_pairs}",
            points.len()
        );
        Some(seconds)
    } else {
        None
    };
    Ok(Timing {
        dimension: V::DIM,
        points: points.len(),
        pairs,
        grid: (sort, build),
        kdtree: (tree_build, query),
        brute,
    })
}

/// Times every method at `n` points in dimension `dimension`, `reps` times, keeping the median
/// of each figure; brute force only while `brute` (its time grows as N²).
pub fn time(dimension: usize, n: usize, brute: bool, reps: usize) -> anyhow::Result<Timing> {
    let mut runs = Vec::new();
    for _ in 0..reps.max(1) {
        runs.push(if dimension == 2 { time_one::<Vec2, 2>(n, brute)? } else { time_one::<Vec3A, 3>(n, brute)? });
    }
    let median = |f: &dyn Fn(&Timing) -> f64| {
        let mut v: Vec<f64> = runs.iter().map(f).collect();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    Ok(Timing {
        grid: (median(&|t| t.grid.0), median(&|t| t.grid.1)),
        kdtree: (median(&|t| t.kdtree.0), median(&|t| t.kdtree.1)),
        brute: runs[0].brute.map(|_| median(&|t| t.brute.unwrap_or(f64::NAN))),
        ..runs[0].clone()
    })
}

/// The N of the comparison: 1, 3, 10, 30, … thousand up to `max`.
pub fn sizes(max: usize) -> Vec<usize> {
    let mut sizes = Vec::new();
    let mut n = 1000;
    while n <= max {
        sizes.push(n);
        sizes.push(3 * n);
        n *= 10;
    }
    sizes.retain(|&s| s <= max);
    sizes
}

/// Runs the comparison, prints the table, writes `neighbors.csv` and `neighbors-{2d,3d}.png`.
pub fn report(max: usize, brute_max: usize, reps: usize, out: &std::path::Path) -> anyhow::Result<()> {
    use eddy_validate::plot::{Plot, Series, Style};
    std::fs::create_dir_all(out)?;
    println!("# eddy-bench neighbors, {}, {} threads", eddy_bench::machine(), rayon::current_num_threads());
    println!("| D | N | pairs/N | grid sort s | grid lists s | KD-tree build s | KD-tree query s | brute force s | KD-tree / grid |");
    println!("|---|---|---|---|---|---|---|---|---|");
    let mut csv =
        String::from("dimension,points,pairs,grid_sort_s,grid_lists_s,kdtree_build_s,kdtree_query_s,brute_s\n");
    let mut timings = Vec::new();
    for dimension in [2, 3] {
        for n in sizes(max) {
            let t = time(dimension, n, n <= brute_max, reps)?;
            let grid = t.grid.0 + t.grid.1;
            let tree = t.kdtree.0 + t.kdtree.1;
            println!(
                "| {} | {} | {:.1} | {:.2e} | {:.2e} | {:.2e} | {:.2e} | {} | {:.1} |",
                t.dimension,
                t.points,
                t.pairs as f64 / t.points as f64,
                t.grid.0,
                t.grid.1,
                t.kdtree.0,
                t.kdtree.1,
                t.brute.map_or("—".into(), |b| format!("{b:.2e}")),
                tree / grid
            );
            csv += &format!(
                "{},{},{},{},{},{},{},{}\n",
                t.dimension,
                t.points,
                t.pairs,
                t.grid.0,
                t.grid.1,
                t.kdtree.0,
                t.kdtree.1,
                t.brute.map_or(String::new(), |b| b.to_string())
            );
            timings.push(t);
        }
    }
    crate::write_csv(out, "neighbors.csv", &csv)?;
    for dimension in [2, 3] {
        let of = |f: &dyn Fn(&Timing) -> Option<f64>| -> Vec<(f64, f64)> {
            timings
                .iter()
                .filter(|t| t.dimension == dimension)
                .filter_map(|t| f(t).map(|s| (t.points as f64, s)))
                .collect()
        };
        let plot = Plot {
            title: format!(
                "Fixed-radius neighbour search, {dimension}D, radius 2dx, {} threads",
                rayon::current_num_threads()
            ),
            x_label: "points N".into(),
            y_label: "seconds (build + all queries)".into(),
            series: vec![
                Series::new("eddy grid (sort + lists)", of(&|t| Some(t.grid.0 + t.grid.1)), Style::LineMarkers),
                Series::new(
                    "KD-tree, kiddo (build + queries)",
                    of(&|t| Some(t.kdtree.0 + t.kdtree.1)),
                    Style::LineMarkers,
                ),
                Series::new("brute force", of(&|t| t.brute), Style::LineMarkers),
            ],
            log_log: true,
        };
        crate::write_plot(out, &format!("neighbors-{dimension}d.png"), &plot)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_three_searches_find_the_same_pairs() {
        for dimension in [2, 3] {
            // `time` stops with an error if the grid, the tree and brute force disagree.
            let t = time(dimension, 2000, true, 1).unwrap();
            let per_point = t.pairs as f64 / t.points as f64;
            // Radius 2dx: about 4π (2D: 12.6) or 32π/3 (3D: 33.5) lattice neighbours, fewer at
            // the box's faces.
            let expected = if dimension == 2 { 12.6 } else { 33.5 };
            assert!(per_point > 0.7 * expected && per_point < 1.05 * expected, "{dimension}D: {per_point}");
            assert!(t.brute.is_some() && t.grid.1 > 0.0 && t.kdtree.1 > 0.0);
        }
    }

    #[test]
    fn sizes_run_from_a_thousand_to_the_maximum() {
        assert_eq!(sizes(1_000_000), vec![1000, 3000, 10_000, 30_000, 100_000, 300_000, 1_000_000]);
        assert_eq!(sizes(5000), vec![1000, 3000]);
    }
}
