"""The cost of driving eddy from Python: the same run through `eddy run` and through the
Python package, paired and alternated, medians of the ratios.

Three ways over the same scene (the default 2D dam break, --particles, --duration):
  cli        `eddy run` with no frames but the first and the last (CSV), its summary's
             stepping time and wall time;
  run        `sim.run()` from Python (one call; the GIL released in slices of 50 ms);
  step loop  `sim.step()` in a Python loop with `sim.positions` read after every step (one
             gather into id order per step).
Every way takes the same steps (the test suite checks the positions are byte-identical). The
Python ways are timed from the first step to the last, the CLI by its summary's step time (the
loop without the frames) — the same span.

Then, because a loaded machine moves whole runs by tens of per cent, the three Python ways
again within one process, interleaved in slices of 0.01 simulated seconds (each way advances
its own simulation through the same slice in turn), so that they share the machine's load;
the ratios to `sim.run()` are per repeat, and their medians are printed. Needs the package installed (pip install
./crates/eddy-python) and a release build of the CLI.

    python bench/python/api_overhead.py --particles 10000 --duration 0.5 --repeats 5
"""

import argparse
import json
import statistics
import subprocess
import tempfile
import time

import eddy


def cli(binary, particles, duration, threads):
    with tempfile.TemporaryDirectory() as out:
        command = [
            binary, "run", "--preset", "dam-break-2d", "--out", out, "--quiet", "--threads", str(threads),
            "--set", f"particles.count={particles}", "--set", f"duration={duration}",
            "--set", f"output.every={duration}", "--set", "output.formats=['csv']", "--set", "output.video=false",
        ]
        subprocess.run(command, check=True, capture_output=True)
        summary = json.load(open(f"{out}/summary.json"))
    return summary["step_time"], summary["steps"], summary["particles"]


def scene(particles, duration, threads):
    return eddy.Simulation.preset(
        "dam-break-2d", {"particles.count": particles, "duration": duration}, threads=threads
    )


def python_run(particles, duration, threads):
    sim = scene(particles, duration, threads)
    start = time.perf_counter()
    sim.run()
    return time.perf_counter() - start, sim.steps


def python_steps(particles, duration, threads):
    sim = scene(particles, duration, threads)
    start = time.perf_counter()
    total = 0.0
    while sim.time < duration:
        sim.step()
        total += float(sim.positions[0, 0])
    return time.perf_counter() - start, sim.steps


def interleaved(particles, duration, threads, slice_=0.01):
    """Seconds of run(), of the step loop and of the step loop reading positions, advanced
    slice by slice in turn."""
    sims = [scene(particles, duration, threads) for _ in range(3)]
    times = [0.0, 0.0, 0.0]
    t = 0.0
    while t < duration - 1e-12:
        t = min(t + slice_, duration)
        start = time.perf_counter()
        sims[0].run(until=t)
        times[0] += time.perf_counter() - start
        start = time.perf_counter()
        while sims[1].time < t:
            sims[1].step()
        times[1] += time.perf_counter() - start
        start = time.perf_counter()
        while sims[2].time < t:
            sims[2].step()
            sims[2].positions
        times[2] += time.perf_counter() - start
    assert sims[0].steps == sims[1].steps == sims[2].steps
    return times


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--eddy", default="target/release/eddy")
    parser.add_argument("--particles", type=int, default=10000)
    parser.add_argument("--duration", type=float, default=0.5)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    a = (args.particles, args.duration, args.threads)
    rows = {"cli": [], "run": [], "step loop": []}
    for r in range(args.repeats):
        cli_time, steps, n = cli(args.eddy, *a)
        run_time, run_steps = python_run(*a)
        loop_time, loop_steps = python_steps(*a)
        assert steps == run_steps == loop_steps, (steps, run_steps, loop_steps)
        rows["cli"].append(cli_time)
        rows["run"].append(run_time)
        rows["step loop"].append(loop_time)
        print(f"  pair {r + 1}: cli {cli_time:.3f} s, run {run_time:.3f} s ({run_time / cli_time:.4f}), "
              f"step loop {loop_time:.3f} s ({loop_time / cli_time:.4f})", flush=True)
    print(f"\n{n} particles, {steps} steps, {args.threads} threads, {args.repeats} pairs (medians):")
    print("| way | stepping time (s) | particle-steps/s | ratio to the CLI (median of pairs) |")
    print("|---|---|---|---|")
    for name, times in rows.items():
        ratios = [t / c for t, c in zip(times, rows["cli"])]
        median = statistics.median(times)
        print(f"| {name} | {median:.3f} | {n * steps / median:.3e} | {statistics.median(ratios):.4f} |")
    print("\nInterleaved in one process (ratios to sim.run() per repeat):")
    ratios = {"step loop": [], "step loop + positions": []}
    for r in range(args.repeats):
        run_time, loop_time, read_time = interleaved(*a)
        ratios["step loop"].append(loop_time / run_time)
        ratios["step loop + positions"].append(read_time / run_time)
        print(f"  repeat {r + 1}: run {run_time:.3f} s, step loop {loop_time / run_time:.4f}, "
              f"+ positions {read_time / run_time:.4f}", flush=True)
    for name, values in ratios.items():
        print(f"| {name} | median ratio to sim.run() {statistics.median(values):.4f} |")


if __name__ == "__main__":
    main()
