//! `eddy`: runs the default scene, a 2D dam break, and prints a summary.

use std::time::Instant;

use anyhow::Context;
use eddy::glam::Vec2;
use eddy::{Scene, Vector, World};

fn front<V: Vector>(world: &World<V>) -> f32 {
    world.fluid.position.iter().map(|p| p.get(0)).fold(0.0, f32::max)
}

fn main() -> anyhow::Result<()> {
    // The whole step loop in one rayon pool: waking the threads for every parallel loop of a
    // 2 ms step would cost a good part of it.
    let pool = rayon::ThreadPoolBuilder::new().build().context("starting the thread pool")?;
    pool.install(run)
}

fn run() -> anyhow::Result<()> {
    let duration = 2.0;
    let scene = Scene::<Vec2>::dam_break(10_000);
    let mut world = scene.build().context("building the default dam break")?;
    let n = world.fluid.len();
    println!(
        "eddy: 2D dam break, {n} fluid and {} boundary particles, spacing {:.4} m, support radius {:.4} m, {duration} s",
        world.boundary.len(),
        world.params.spacing,
        world.params.support_radius
    );
    let start = Instant::now();
    let mut max_density_error = 0.0f32;
    let mut mean_density_error = 0.0f64;
    let mut next_print = 0.0;
    while world.time < duration {
        let report = world.step().context("the simulation stopped")?;
        max_density_error = max_density_error.max(report.max_density_error);
        mean_density_error += report.mean_density_error as f64;
        if world.time >= next_print {
            println!(
                "  t = {:5.2} s  step {:6}  dt = {:.2e} s  front x = {:.3} m  max |v| = {:.2} m/s  max density error {:.2} %",
                world.time,
                report.step,
                report.dt,
                front(&world),
                report.max_speed,
                report.max_density_error * 100.0
            );
            next_print += 0.25;
        }
    }
    let wall = start.elapsed().as_secs_f64();
    let steps = world.step;
    let t = world.timings;
    println!("summary");
    println!("  particles            {n}");
    println!("  steps                {steps} (neighbour lists rebuilt in {})", world.rebuilds);
    println!("  simulated time       {:.3} s", world.time);
    println!("  wall time            {wall:.2} s");
    println!("  particle-steps/s     {:.3e}", n as f64 * steps as f64 / wall);
    println!("  max density error    {:.3} %", max_density_error * 100.0);
    println!("  mean density error   {:.3} %", mean_density_error / steps as f64 * 100.0);
    println!(
        "  phases               neighbours {:.2} s, density {:.2} s, forces {:.2} s, integration {:.2} s",
        t.neighbor_search.as_secs_f64(),
        t.density.as_secs_f64(),
        t.forces.as_secs_f64(),
        t.integration.as_secs_f64()
    );
    Ok(())
}
