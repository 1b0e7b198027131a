"""eddy against the talk's Python versions of the same scheme, on the same 2D scene.

1. Agreement: eddy's `seed-exact-2d` preset with 500 particles and the three Python versions
   start from eddy's initial particles and run the same number of steps; the positions must
   agree to float tolerance, or this exits with status 1 (the check is the test of the
   baselines).
2. Timing: particle-steps per second of each version for N from 500 up to the largest it can
   do in reasonable time (a step under --max-step seconds), eddy with 1 and 2 threads.

Writes out/bench/python/{timings.csv, timings.png} and prints a table. Run it through run.sh,
which makes the virtual environment with the pinned versions.
"""

import argparse
import csv
import json
import os
import re
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import sph_baselines as sph  # noqa: E402

PRESET = "seed-exact-2d"


def overrides(count, dt=None):
    """The `--set` arguments: the particle count and, where given, the time step."""
    sets = ["--set", f"particles.count={count}"]
    if dt is not None:
        sets += ["--set", f"solver.time_step={dt!r}"]
    return sets


def eddy_params(eddy, count, dt=None):
    """The derived parameters of the preset at `count` particles, from `eddy params`."""
    text = subprocess.run(
        [eddy, "params", "--preset", PRESET, *overrides(count, dt)],
        check=True, capture_output=True, text=True,
    ).stdout

    def number(name, pattern=r"([-+0-9.eE]+)"):
        found = re.search(rf"^\s*{name}\s+{pattern}", text, re.M)
        if not found:
            sys.exit(f"`eddy params` printed no {name}:\n{text}")
        return float(found.group(1))

    stiffness = re.search(r"k = ([-+0-9.eE]+) m²/s²", text)
    return sph.Params(
        mass=number("mass"),
        h=number("support_radius"),
        k=float(stiffness.group(1)),
        rho0=number("rest_density"),
        mu=number("viscosity"),
        g=[0.0, -number("gravity")],
        dt=number("time_step"),
        lo=[0.0, 0.0],
        hi=[4.0, 3.0],
    )


def read_csv(path):
    rows = np.loadtxt(path, delimiter=",", skiprows=1)
    rows = rows[np.argsort(rows[:, 0])]
    return rows[:, 1:3], rows[:, 3:5]


def run_eddy(eddy, count, steps, dt, threads, folder):
    """Runs the preset for `steps` fixed steps of `dt`; returns (initial x, v, final x, steps
    taken, particle-steps/s of the step loop)."""
    duration = steps * dt
    command = [
        eddy, "run", "--preset", PRESET, "--out", folder, "--quiet", "--threads", str(threads),
        *overrides(count, dt), "--set", f"duration={duration!r}",
        "--set", f"output.every={duration!r}", "--set", "output.formats=['csv']", "--set", "output.video=false",
    ]
    subprocess.run(command, check=True, capture_output=True, text=True)
    summary = json.load(open(os.path.join(folder, "summary.json")))
    x0, v0 = read_csv(os.path.join(folder, "frames", "frame_00000.csv"))
    x1, _ = read_csv(os.path.join(folder, "final.csv"))
    pps = summary["particles"] * summary["steps"] / summary["step_time"]
    return x0, v0, x1, summary["steps"], pps


def implementations(P):
    runs = {
        "numpy, all pairs": lambda x, v, s: sph.numpy_runner(sph.numpy_allpairs_step)(x, v, s, P),
        "numpy + cKDTree": lambda x, v, s: sph.numpy_runner(sph.numpy_kdtree_step)(x, v, s, P),
    }
    try:
        import jax

        runs["JAX CPU (jit + vmap)"] = sph.make_jax_step(P, jax.devices("cpu")[0])
        gpus = [d for d in jax.devices() if d.platform == "gpu"]
        if gpus:
            runs["JAX GPU (jit + vmap)"] = sph.make_jax_step(P, gpus[0])
    except ImportError:
        print("(JAX is not installed: its rows are missing)")
    return runs


def agreement(eddy, tolerance):
    P = eddy_params(eddy, 500)
    with tempfile.TemporaryDirectory() as folder:
        x0, v0, x1, steps, _ = run_eddy(eddy, 500, 50, P.dt, 1, folder)
    print(f"agreement: {len(x0)} particles, {steps} steps of {P.dt} s from eddy's initial state")
    worst = 0.0
    for name, run in implementations(P).items():
        x, _ = run(x0, v0, steps)
        error = np.abs(x - x1).max()
        worst = max(worst, error)
        print(f"  {name:24} max |x - x_eddy| = {error:.2e} m  ({'ok' if error <= tolerance else 'DISAGREES'})")
    print(f"  tolerance {tolerance:.1e} m (float32 against float64 over {steps} steps)")
    return worst <= tolerance


def timing(eddy, max_step, out):
    sizes = [500, 1000, 2000, 4000, 8000, 16000, 32000, 64000, 128000, 256000]
    limits = {"numpy, all pairs": 8000, "JAX CPU (jit + vmap)": 16000, "JAX GPU (jit + vmap)": 64000}
    rows, done = [], set()
    for n in sizes:
        # The preset's fixed step (2e-4 s) is beyond the CFL limit 0.4 h/c0 from about 30,000
        # particles on; a quarter of h/c0 keeps every N stable for the timed steps.
        coarse = eddy_params(eddy, n)
        dt = float(min(coarse.dt, 0.25 * coarse.h / np.sqrt(coarse.k)))
        P = eddy_params(eddy, n, dt)
        with tempfile.TemporaryDirectory() as folder:
            x0, v0, _, steps, pps1 = run_eddy(eddy, n, 100, P.dt, 1, folder)
        with tempfile.TemporaryDirectory() as folder:
            _, _, _, _, pps2 = run_eddy(eddy, n, 100, P.dt, 2, folder)
        count = len(x0)
        rows.append(("eddy, 1 thread", count, pps1))
        rows.append(("eddy, 2 threads", count, pps2))
        for name, run in implementations(P).items():
            if name in done or count > limits.get(name, 10**9):
                continue
            run(x0, v0, 1)  # warm-up (JAX compiles here)
            start = time.perf_counter()
            run(x0, v0, 1)
            one = time.perf_counter() - start
            if one > max_step:
                done.add(name)
                continue
            k = max(2, min(100, int(1.0 / max(one, 1e-6))))
            start = time.perf_counter()
            run(x0, v0, k)
            rows.append((name, count, count * k / (time.perf_counter() - start)))
        print(f"  N = {count}: " + ", ".join(f"{name} {pps:.2e}" for name, c, pps in rows if c == count), flush=True)
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, "timings.csv"), "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["implementation", "particles", "particle_steps_per_second"])
        writer.writerows(rows)
    return rows


def plot(rows, out):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 5.5))
    for name in dict.fromkeys(r[0] for r in rows):
        points = [(c, p) for n, c, p in rows if n == name]
        ax.loglog(*zip(*points), marker="o", label=name)
    ax.set_xlabel("particles N")
    ax.set_ylabel("particle-steps per second")
    ax.set_title("The talk's scheme (Müller 2003, 2D dam break): eddy and the Python versions")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    path = os.path.join(out, "timings.png")
    fig.savefig(path, dpi=110)
    return path


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--eddy", default="target/release/eddy")
    parser.add_argument("--out", default="out/bench/python")
    parser.add_argument("--max-step", type=float, default=2.0, help="largest seconds per step before a version stops")
    parser.add_argument("--tolerance", type=float, default=1e-5, help="metres")
    parser.add_argument("--check-only", action="store_true")
    args = parser.parse_args()
    ok = agreement(args.eddy, args.tolerance)
    if not ok:
        sys.exit("the Python versions disagree with eddy beyond the tolerance")
    if args.check_only:
        return
    rows = timing(args.eddy, args.max_step, args.out)
    print("\n| implementation | N | particle-steps/s |\n|---|---|---|")
    for name, count, pps in rows:
        print(f"| {name} | {count} | {pps:.3e} |")
    print(os.path.join(args.out, "timings.csv"))
    print(plot(rows, args.out))


if __name__ == "__main__":
    main()
