//! The run summary: one JSON object (`summary.json`, `--json`) and a short text table.

use serde::{Deserialize, Serialize};

/// Seconds of wall-clock time per phase of the run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Phases {
    /// Grid sort and reordering (at list rebuilds) and the staleness check.
    pub neighbor_search: f64,
    /// Density and pressure, with the neighbour-list scans at rebuilds.
    pub density: f64,
    /// Pressure, viscosity and boundary forces.
    pub forces: f64,
    /// Time step, integration, walls and checks.
    pub integration: f64,
    /// Writing frames, snapshots and checkpoints.
    pub output: f64,
}

impl Phases {
    /// Sum of the phases.
    pub fn total(&self) -> f64 {
        self.neighbor_search + self.density + self.forces + self.integration + self.output
    }

    /// The phases as (name, seconds).
    pub fn named(&self) -> [(&'static str, f64); 5] {
        [
            ("neighbour search", self.neighbor_search),
            ("density", self.density),
            ("forces", self.forces),
            ("integration", self.integration),
            ("output", self.output),
        ]
    }
}

/// What a run did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// The preset's name, for a preset.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub preset: Option<String>,
    /// The scene file's path, for a scene file.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scene: Option<String>,
    /// 2 or 3.
    pub dimension: usize,
    /// The solver method.
    pub solver: String,
    /// Fluid particles.
    pub particles: usize,
    /// Boundary particles.
    pub boundary_particles: usize,
    /// Steps taken (over all sessions of a resumed run).
    pub steps: u64,
    /// Simulated time reached (s).
    pub simulated_time: f64,
    /// Wall-clock time (s), over all sessions of a resumed run.
    pub wall_time: f64,
    /// Of it, the time in the step loop (s): the sum of the phases but output, up to the
    /// timers' own overhead.
    pub step_time: f64,
    /// Fluid particles × steps / wall time.
    pub particle_steps_per_second: f64,
    /// Neighbour pairs evaluated per second of stepping (fluid and boundary pairs of the lists).
    pub pair_interactions_per_second: f64,
    /// The fluid–boundary pairs' share of them (computed in the same loops as the fluid pairs,
    /// inside the density and forces phases).
    pub boundary_pair_fraction: f64,
    /// Largest (ρ − ρ0)/ρ0 over the run (0.001 = 0.1 %).
    pub max_density_error: f64,
    /// Mean over steps of the mean compression max(ρ − ρ0, 0)/ρ0.
    pub mean_density_error: f64,
    /// Steps that rebuilt the neighbour lists.
    pub neighbor_rebuilds: u64,
    /// Seconds per phase.
    pub phases: Phases,
    /// Worker threads.
    pub threads: usize,
    /// The step the last session started from (0 for a fresh run).
    pub resumed_from_step: u64,
    /// Files written, relative to the output folder's parent.
    pub outputs: Vec<String>,
    /// `ok`, or the error that stopped the run.
    pub status: String,
}

impl Summary {
    /// The short text table printed at the end of a run.
    pub fn table(&self, profile: bool) -> String {
        let mut rows: Vec<(String, String)> = vec![
            ("scene".into(), self.preset.clone().or(self.scene.clone()).unwrap_or_default()),
            ("solver".into(), format!("{} ({}D)", self.solver, self.dimension)),
            ("particles".into(), format!("{} fluid, {} boundary", self.particles, self.boundary_particles)),
            ("steps".into(), format!("{} (neighbour lists rebuilt in {})", self.steps, self.neighbor_rebuilds)),
            ("simulated time".into(), format!("{:.3} s", self.simulated_time)),
            ("wall time".into(), format!("{:.2} s on {} threads", self.wall_time, self.threads)),
            ("particle-steps/s".into(), format!("{:.3e}", self.particle_steps_per_second)),
            (
                "density error".into(),
                format!("max {:.3} %, mean {:.3} %", self.max_density_error * 100.0, self.mean_density_error * 100.0),
            ),
        ];
        let total = self.phases.total().max(1e-12);
        let phases: Vec<String> =
            self.phases.named().iter().map(|(name, s)| format!("{name} {:.0} %", 100.0 * s / total)).collect();
        rows.push(("time per phase".into(), phases.join(", ")));
        if profile {
            for (name, seconds) in self.phases.named() {
                rows.push((format!("  {name}"), format!("{seconds:.3} s ({:.1} %)", 100.0 * seconds / total)));
            }
            rows.push((
                "  boundary".into(),
                format!(
                    "inside density and forces: {:.1} % of the pairs are fluid–boundary",
                    100.0 * self.boundary_pair_fraction
                ),
            ));
            rows.push((
                "  other".into(),
                format!(
                    "{:.3} s (set-up, progress; step loop {:.3} s)",
                    (self.wall_time - total).max(0.0),
                    self.step_time
                ),
            ));
            rows.push(("pair interactions/s".into(), format!("{:.3e}", self.pair_interactions_per_second)));
        }
        rows.push(("status".into(), self.status.clone()));
        let width = rows.iter().map(|(k, _)| k.chars().count()).max().unwrap_or(0);
        let mut out = String::from("summary\n");
        for (k, v) in rows {
            out += &format!("  {k:width$}  {v}\n");
        }
        out
    }
}
