//! The run summary: one JSON object (`summary.json`, `--json`) and a short text table.

use eddy::solver::AbovePeak;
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
    /// DFSPH's pressure solvers (0 for the Müller solver).
    #[serde(default)]
    pub pressure_solve: f64,
}

impl Phases {
    /// Sum of the phases.
    pub fn total(&self) -> f64 {
        self.neighbor_search + self.density + self.forces + self.integration + self.output + self.pressure_solve
    }

    /// The phases as (name, seconds); the pressure solve only where there is one.
    pub fn named(&self) -> Vec<(&'static str, f64)> {
        let mut named =
            vec![("neighbour search", self.neighbor_search), ("density", self.density), ("forces", self.forces)];
        if self.pressure_solve > 0.0 {
            named.push(("pressure solve", self.pressure_solve));
        }
        named.extend([("integration", self.integration), ("output", self.output)]);
        named
    }
}

/// What DFSPH's pressure solvers did over a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PressureSolver {
    /// Mean iterations of the constant-density solver per step.
    pub density_iterations: f64,
    /// Mean iterations of the divergence-free solver per step.
    pub divergence_iterations: f64,
    /// Mean over steps of the mean density error it reached (fraction).
    pub density_error: f64,
    /// Mean over steps of the divergence error it reached (fraction).
    pub divergence_error: f64,
    /// Steps whose solvers stopped at the iteration limit without reaching their tolerance.
    pub unconverged_steps: u64,
    /// The largest compression one particle kept after the constant-density solver, over the
    /// run (fraction): what `max_peak_density_error` bounds.
    #[serde(default)]
    pub peak_density_error: f64,
    /// Steps whose constant-density solver stopped at its iteration limit with particles
    /// above the peak tolerance.
    #[serde(default)]
    pub steps_above_peak: u64,
    /// Those particles over the run (particle-steps), by where they were.
    #[serde(default)]
    pub above_peak: AbovePeak,
    /// The solver's tolerances (fractions) and iteration limit, for reading the figures.
    #[serde(default)]
    pub tolerances: Tolerances,
}

/// DFSPH's tolerances and iteration limit.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Tolerances {
    /// The mean density error's (`max_density_error`).
    pub density: f64,
    /// The largest one's (`max_peak_density_error`).
    pub peak_density: f64,
    /// `max_iterations`.
    pub max_iterations: u32,
}

impl PressureSolver {
    /// Adds one step's report (sums; [`PressureSolver::means`] divides).
    pub fn add(&mut self, report: &eddy::solver::SolverReport) {
        self.density_iterations += report.density_iterations as f64;
        self.divergence_iterations += report.divergence_iterations as f64;
        self.density_error += report.density_error as f64;
        self.divergence_error += report.divergence_error as f64;
        self.unconverged_steps += u64::from(!report.converged);
        self.peak_density_error = self.peak_density_error.max(report.peak_density_error as f64);
        if report.above_peak.total() > 0 {
            self.steps_above_peak += 1;
            self.above_peak.add(&report.above_peak);
        }
    }

    /// The sums over `steps` steps as means.
    pub fn means(&self, steps: u64) -> Self {
        let n = steps.max(1) as f64;
        Self {
            density_iterations: self.density_iterations / n,
            divergence_iterations: self.divergence_iterations / n,
            density_error: self.density_error / n,
            divergence_error: self.divergence_error / n,
            ..*self
        }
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
    /// The solver method: `muller2003` or `dfsph`.
    pub solver: String,
    /// DFSPH's solvers: mean iterations and errors per step, unconverged steps.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pressure_solver: Option<PressureSolver>,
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
    /// Fluid particle-steps (Σ over steps of the particle count) / wall time.
    pub particle_steps_per_second: f64,
    /// Neighbour pairs evaluated per second of stepping (fluid and boundary pairs of the lists).
    pub pair_interactions_per_second: f64,
    /// The fluid–boundary pairs' share of them (computed in the same loops as the fluid pairs,
    /// inside the density and forces phases).
    pub boundary_pair_fraction: f64,
    /// Largest (ρ − ρ0)/ρ0 over the run (0.001 = 0.1 %): under WCSPH of the kernel sums;
    /// under DFSPH the compression its density solve left (what its tolerances bound).
    pub max_density_error: f64,
    /// Mean over steps of the mean compression max(ρ − ρ0, 0)/ρ0, of the same.
    pub mean_density_error: f64,
    /// DFSPH: the largest kernel-sum (ρ − ρ0)/ρ0 over the run, before the solves corrected
    /// the velocities (a particle hit hard at a step's start reads high here).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kernel_sum_max_density_error: Option<f64>,
    /// WCSPH: the largest over the steps of each step's 99th percentile of (ρ − ρ0)/ρ0 over
    /// the particles (a histogram bin's upper edge): how far the bulk is from the maximum's few
    /// particles.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p99_density_error: Option<f64>,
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
    /// A run split between ranks: each rank's share.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ranks: Option<Vec<RankSummary>>,
    /// With emitters or sinks: the particles they created and removed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flow: Option<FlowSummary>,
}

/// What the emitters and sinks did over the run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FlowSummary {
    /// Particles created.
    pub created: u64,
    /// Particles removed.
    pub removed: u64,
}

/// One rank's share of a split run, at its end.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RankSummary {
    /// The rank.
    pub rank: usize,
    /// Fluid particles it owns.
    pub particles: usize,
    /// Copies of the other ranks' particles it holds.
    pub ghosts: usize,
    /// Bytes it sent to the other ranks per step, on average.
    pub bytes_sent_per_step: u64,
    /// Seconds in the exchanges (waiting for the other ranks included).
    pub communication_time: f64,
    /// Particles it handed to another rank.
    pub migrated: u64,
    /// Times the cells were split anew.
    pub rebalances: u64,
    /// Boundary particles it holds (those near its cells).
    #[serde(default)]
    pub boundary: usize,
}

/// A step's density error as the summary reports it: DFSPH's the compression its density solve
/// left, WCSPH's the kernel sums' largest.
pub fn step_density_error(r: &eddy::StepReport) -> f32 {
    r.pressure_solver.map_or(r.max_density_error, |s| s.peak_density_error)
}

/// A fraction as a percentage, to four decimals of a percent and no trailing zeros.
fn percent(x: f64) -> String {
    format!("{} %", (x * 1e6).round() / 1e4)
}

impl Summary {
    /// The density error row: WCSPH's kernel sums; DFSPH's solve and, apart, its kernel sums.
    fn density_error_row(&self) -> String {
        let (max, mean) = (self.max_density_error * 100.0, self.mean_density_error * 100.0);
        match (&self.pressure_solver, self.kernel_sum_max_density_error) {
            (Some(p), Some(kernel)) => format!(
                "left by the density solve: max {max:.3} %, mean {mean:.3} % (tolerances {}, {}); \
                 kernel sums before it: max {:.3} %",
                percent(p.tolerances.peak_density),
                percent(p.tolerances.density),
                kernel * 100.0
            ),
            _ => match self.p99_density_error {
                Some(p99) => format!("max {max:.3} %, 99th percentile {:.3} %, mean {mean:.3} %", p99 * 100.0),
                None => format!("max {max:.3} %, mean {mean:.3} %"),
            },
        }
    }

    /// The short text table printed at the end of a run.
    pub fn table(&self, profile: bool) -> String {
        let mut rows: Vec<(String, String)> = vec![
            ("scene".into(), self.preset.clone().or(self.scene.clone()).unwrap_or_default()),
            ("solver".into(), format!("{} ({}D)", self.solver, self.dimension)),
            (
                "particles".into(),
                match self.flow {
                    Some(f) => format!(
                        "{} fluid ({} created, {} removed), {} boundary",
                        self.particles, f.created, f.removed, self.boundary_particles
                    ),
                    None => format!("{} fluid, {} boundary", self.particles, self.boundary_particles),
                },
            ),
            ("steps".into(), format!("{} (neighbour lists rebuilt in {})", self.steps, self.neighbor_rebuilds)),
            ("simulated time".into(), format!("{:.3} s", self.simulated_time)),
            ("wall time".into(), format!("{:.2} s on {} threads", self.wall_time, self.threads)),
            ("particle-steps/s".into(), format!("{:.3e}", self.particle_steps_per_second)),
            ("density error".into(), self.density_error_row()),
        ];
        if let Some(p) = &self.pressure_solver {
            rows.push((
                "pressure solver".into(),
                format!(
                    "{:.1} density iterations/step (error {:.3} %), {:.1} divergence iterations/step (error {:.3} %), {} steps unconverged",
                    p.density_iterations,
                    p.density_error * 100.0,
                    p.divergence_iterations,
                    p.divergence_error * 100.0,
                    p.unconverged_steps
                ),
            ));
            if p.steps_above_peak > 0 {
                let a = &p.above_peak;
                rows.push((
                    "above peak tolerance".into(),
                    format!(
                        "{} steps stopped at the iteration limit ({}) with particles above {}: {} particle-steps \
                         at a free surface, {} in splashes, {} at walls or bodies, {} in the bulk",
                        p.steps_above_peak,
                        p.tolerances.max_iterations,
                        percent(p.tolerances.peak_density),
                        a.free_surface,
                        a.splash,
                        a.wall,
                        a.bulk
                    ),
                ));
            }
        }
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
