//! "More particles!!": the 3D dam break (the peers' dam3d) from 10,000 particles up to 10
//! million, as far as the memory allows. Each N runs in its own process (`eddy-bench case`), so
//! that its peak resident memory is its own; the figures are particle-steps/s, pair
//! interactions/s, bytes per fluid particle (peak RSS over the fluid particles, the boundary
//! particles and the process included) and the time per phase.

use std::collections::HashMap;
use std::path::Path;
use std::process::Command;

use anyhow::Context;

/// Bytes per fluid particle assumed before a run, to skip an N that cannot fit (the measured
/// figure is below this).
const ASSUMED_BYTES: f64 = 1500.0;

/// The N of the scaling run: 10k, 30k, 100k, … up to `max`.
pub fn sizes(max: usize) -> Vec<usize> {
    let mut sizes = Vec::new();
    let mut n = 10_000;
    while n <= max {
        sizes.push(n);
        if 3 * n <= max {
            sizes.push(3 * n);
        }
        n *= 10;
    }
    sizes
}

fn available_bytes() -> Option<f64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    Some(line.split_whitespace().nth(1)?.parse::<f64>().ok()? * 1024.0)
}

/// Runs the scaling series, prints the table, writes `scaling.csv`, `scaling-speed.png` and
/// `scaling-memory.png`.
pub fn report(max: usize, threads: Option<usize>, out: &Path) -> anyhow::Result<()> {
    use eddy_validate::plot::{Plot, Series, Style};
    std::fs::create_dir_all(out)?;
    let exe = std::env::current_exe().context("finding this program to run each case")?;
    println!("# eddy-bench scaling, dam3d, {}", eddy_bench::machine());
    println!("| N fluid | boundary | steps | s/step | pps | pips | peak RSS MB | bytes/fluid particle | neighbour % | density % | forces % | integration % |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut csv = String::from(
        "n,nb,steps,secs,pps,pips,rss_mb,bytes_per_particle,neighbor_s,density_s,forces_s,integration_s\n",
    );
    let mut rows: Vec<HashMap<String, f64>> = Vec::new();
    for n in sizes(max) {
        if let Some(available) = available_bytes() {
            if ASSUMED_BYTES * n as f64 > 0.8 * available {
                println!(
                    "(N = {n} skipped: about {:.1} GB needed, {:.1} GB available)",
                    ASSUMED_BYTES * n as f64 / 1e9,
                    available / 1e9
                );
                continue;
            }
        }
        // About 3·10⁷ particle-steps per case, at least 3 steps.
        let steps = (3e7 / n as f64).round().clamp(3.0, 100.0) as usize;
        let warmup = if n >= 1_000_000 { 2 } else { 10 };
        let mut command = Command::new(&exe);
        command.args([
            "case",
            "--scene",
            "dam3d",
            "--particles",
            &n.to_string(),
            "--steps",
            &steps.to_string(),
            "--warmup",
            &warmup.to_string(),
        ]);
        if let Some(t) = threads {
            command.env("RAYON_NUM_THREADS", t.to_string());
        }
        let output = command.output().with_context(|| format!("running the case N = {n}"))?;
        let stdout = String::from_utf8_lossy(&output.stdout);
        anyhow::ensure!(
            output.status.success(),
            "the case N = {n} failed: {}",
            String::from_utf8_lossy(&output.stderr)
        );
        let line = stdout.lines().find(|l| l.starts_with("RESULT ")).context("no RESULT line")?;
        let f: HashMap<String, f64> = line
            .split_whitespace()
            .skip(1)
            .filter_map(|kv| kv.split_once('=').and_then(|(k, v)| v.parse().ok().map(|v| (k.to_string(), v))))
            .collect();
        let get = |k: &str| f.get(k).copied().unwrap_or(f64::NAN);
        let bytes = get("rss_mb") * 1024.0 * 1024.0 / get("n");
        let phases: f64 = ["neighbor_s", "density_s", "forces_s", "integration_s"].iter().map(|k| get(k)).sum();
        let share = |k: &str| 100.0 * get(k) / phases;
        println!(
            "| {} | {} | {} | {:.3} | {:.2e} | {:.2e} | {:.0} | {:.0} | {:.1} | {:.1} | {:.1} | {:.1} |",
            get("n"),
            get("nb"),
            get("steps"),
            get("secs") / get("steps"),
            get("pps"),
            get("pips"),
            get("rss_mb"),
            bytes,
            share("neighbor_s"),
            share("density_s"),
            share("forces_s"),
            share("integration_s")
        );
        csv += &format!(
            "{},{},{},{},{},{},{},{:.0},{},{},{},{}\n",
            get("n"),
            get("nb"),
            get("steps"),
            get("secs"),
            get("pps"),
            get("pips"),
            get("rss_mb"),
            bytes,
            get("neighbor_s"),
            get("density_s"),
            get("forces_s"),
            get("integration_s")
        );
        let mut row = f.clone();
        row.insert("bytes".into(), bytes);
        rows.push(row);
    }
    crate::write_csv(out, "scaling.csv", &csv)?;
    let series = |k: &str| rows.iter().map(|r| (r["n"], r[k])).collect::<Vec<_>>();
    let plots = [
        (
            "scaling-speed.png",
            "3D dam break: speed against particle count",
            "per second",
            vec![
                Series::new("particle-steps/s", series("pps"), Style::LineMarkers),
                Series::new("pair interactions/s", series("pips"), Style::LineMarkers),
            ],
        ),
        (
            "scaling-memory.png",
            "3D dam break: memory against particle count",
            "bytes per fluid particle (peak RSS / N)",
            vec![Series::new("bytes per fluid particle", series("bytes"), Style::LineMarkers)],
        ),
    ];
    for (name, title, y_label, series) in plots {
        let plot = Plot {
            title: title.into(),
            x_label: "fluid particles N".into(),
            y_label: y_label.into(),
            series,
            log_log: true,
        };
        crate::write_plot(out, name, &plot)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn sizes_run_from_ten_thousand_to_the_maximum() {
        assert_eq!(super::sizes(10_000_000), vec![10_000, 30_000, 100_000, 300_000, 1_000_000, 3_000_000, 10_000_000]);
        assert_eq!(super::sizes(50_000), vec![10_000, 30_000]);
    }
}
