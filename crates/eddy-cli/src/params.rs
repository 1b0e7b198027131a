//! `eddy params`: the scene's particles and outputs, then every derived parameter with the rule
//! it came from, as [`eddy::params::Parameters::explain`] gives them.

use anyhow::Context;
use eddy::glam::{Vec2, Vec3A};
use eddy::scene::file::{locate_field, setup_field};
use eddy::{Scene, Vector};

use crate::LoadedScene;

/// One row: name, value, unit, where it came from.
struct Row {
    name: String,
    value: String,
    rule: String,
}

/// Prints the parameters of `scene`.
pub fn print(scene: &LoadedScene) -> anyhow::Result<()> {
    let rows = match scene.file.dimension {
        2 => rows::<Vec2>(scene)?,
        _ => rows::<Vec3A>(scene)?,
    };
    println!("{}: {}", scene.label, scene.file.description);
    let width = rows.iter().map(|r| r.name.chars().count()).max().unwrap_or(0);
    let value_width = rows.iter().map(|r| r.value.chars().count()).max().unwrap_or(0);
    for r in rows {
        println!("  {:width$}  {:value_width$}  {}", r.name, r.value, r.rule);
    }
    Ok(())
}

fn rows<V: Vector>(loaded: &LoadedScene) -> anyhow::Result<Vec<Row>> {
    let file = &loaded.file;
    let scene: Scene<V> = file.scene().map_err(|e| locate_field(&loaded.label, &loaded.text, e))?;
    let world = scene
        .build()
        .map_err(|e| locate_field(&loaded.label, &loaded.text, setup_field(e)))
        .context("building the scene")?;
    let params = &world.params;
    let row = |name: &str, value: String, rule: String| Row { name: name.to_string(), value, rule };
    let mut rows = vec![
        row("dimension", format!("{}", V::DIM), String::new()),
        row("duration", format!("{} s", file.duration), "simulated time".into()),
        row(
            "particles",
            format!("{} fluid", world.fluid.len()),
            format!("{} boundary particles; sampled on the lattice domain.min + (i + ½)·dx", world.boundary.len()),
        ),
        row(
            "spacing",
            format!("{:.5} m", params.spacing),
            match file.particles.count {
                Some(count) => format!("dx = (fluid volume / count)^(1/{}) for the target count of {count}", V::DIM),
                None => "given in the scene".into(),
            },
        ),
    ];
    rows.extend(params.explain().into_iter().map(|d| row(d.name, d.to_string(), d.rule)));
    let at_rest = params.step_at_rest() as f64;
    if matches!(params.time_step, eddy::params::TimeStep::Adaptive { .. }) {
        let steps = file.duration / at_rest;
        rows.push(row(
            "  steps",
            format!("≈ {steps:.0}"),
            format!("{:.2e} particle-steps over the duration (at rest)", steps * world.fluid.len() as f64),
        ));
    }
    let interval = file.frame_interval();
    rows.push(row(
        "output",
        format!("every {interval} s"),
        format!(
            "{:.0} frames as {:?}{}",
            (file.duration / interval).floor() + 1.0,
            file.output.formats,
            file.output.checkpoint_every.map(|c| format!(", a checkpoint every {c} s")).unwrap_or_default()
        ),
    ));
    Ok(rows)
}
