"""SPlisHSPlasH (pySPlisHSPlasH, the project's PyPI wheel) on the peers' 3D dam break.

The scene of ../shared/peers (tank [0,2] x [0,1.5] x [0,1] m, y up, fluid block [0,0.5] x [0,1]
x [0,1], rho0 = 1000, g = 9.81) at about N fluid particles, with SPlisHSPlasH's own DFSPH
settings of its DamBreakModel scene (CFL factor 1, steps up to 5 ms, at least 2 and at most 100
iterations, 0.05 % average density error, 0.1 % divergence error, standard viscosity 0.01), and
Akinci et al. 2012 boundary particles (eddy's boundary model) unless --boundary says otherwise.

Times the steps that cover the first WINDOW simulated seconds (the set-up is not timed) and
prints one line in the format of `eddy bench`:
RESULT peer=splishsplash scene=dam3d method=dfsph n=... threads=... steps=... simulated=...
secs=... pps=... sim_per_wall=... density_iters=... divergence_iters=...
"""

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile

BOUNDARY = {"akinci2012": 0, "koschier2017": 1, "bender2019": 2}


def scene(n, boundary, box, cfl_factor=1.0):
    # eddy's sampling: nx = round(cbrt(n/4)) layers across the block's 0.5 m, spacing 0.5/nx.
    nx = max(1, round((n / 4.0) ** (1.0 / 3.0)))
    d = 0.5 / nx
    radius = d / 2.0
    wall = {
        "geometryFile": box,
        # eddy's first wall layer lies half a spacing outside the tank, a spacing from the fluid;
        # SPlisHSPlasH's Akinci particles lie on the mesh: the box is half a spacing larger.
        "translation": [1.0, 0.75, 0.5],
        "scale": [2.0 + d, 1.5 + d, 1.0 + d],
        "isDynamic": False,
        "isWall": True,
        "color": [0.1, 0.4, 0.6, 1.0],
    }
    if boundary != "akinci2012":
        cells = 2.0 * d  # a map cell every two particle diameters, as in its DamBreakModel scene
        size = wall["scale"]
        wall.update({"mapInvert": True, "mapThickness": 0.0, "mapResolution": [round(x / cells) for x in size]})
    return {
        "Configuration": {
            "particleRadius": radius,
            "simulationMethod": 4,
            "gravitation": [0, -9.81, 0],
            "timeStepSize": 0.005,
            "cflMethod": 1,
            "cflFactor": cfl_factor,
            "cflMaxTimeStepSize": 0.005,
            "boundaryHandlingMethod": BOUNDARY[boundary],
            "DFSPH": {
                "minIterations": 2,
                "maxIterations": 100,
                "maxError": 0.05,
                "maxIterationsV": 100,
                "maxErrorV": 0.1,
                "enableDivergenceSolver": True,
            },
        },
        "Materials": [{"id": "Fluid", "density0": 1000, "viscosityMethod": 1, "Standard viscosity": {"viscosity": 0.01}}],
        "RigidBodies": [wall],
        # SPlisHSPlasH fills a block with particles from one diameter d past its lower corner and
        # leaves a diameter free below the upper one: the block half a spacing larger than
        # eddy's on each side holds eddy's nx x 2nx x 2nx particles at eddy's positions
        # (i + 1/2) d.
        "FluidBlocks": [
            {
                "denseMode": 0,
                "start": [-d / 2, -d / 2, -d / 2],
                "end": [0.5 + d / 2, 1.0 + d / 2, 1.0 + d / 2],
                "translation": [0, 0, 0],
                "scale": [1, 1, 1],
            }
        ],
    }


RUNNER = """
import sys
import pysplishsplash as sph
base = sph.Exec.SimulatorBase()
base.init(sys.argv, "eddy-bench")
base.run()
"""


def number(log, label):
    m = re.search(r"^" + re.escape(label) + r": ([0-9.eE+-]+)", log, re.M)
    if not m:
        sys.exit(f"SPlisHSPlasH's log has no line `{label}: ...`; its output:\n{log[-3000:]}")
    return float(m.group(1))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100000, help="target fluid particles (eddy's sampling)")
    ap.add_argument("--window", type=float, default=0.2, help="simulated seconds to time")
    ap.add_argument("--boundary", choices=sorted(BOUNDARY), default="akinci2012")
    ap.add_argument(
        "--cfl-factor",
        type=float,
        default=1.0,
        help="SPlisHSPlasH's CFL factor: dt = factor * 0.4 d / v_max (1, its DamBreakModel's; eddy's DFSPH step, 0.5 d / v_max, is 1.25)",
    )
    args = ap.parse_args()
    box = os.path.join(os.path.dirname(sys.executable), "data", "models", "UnitBox.obj")
    if not os.path.exists(box):
        sys.exit(f"SPlisHSPlasH's UnitBox.obj is not at {box}: is pysplishsplash installed in this venv?")
    work = tempfile.mkdtemp(prefix="eddy-splishsplash-")
    path = os.path.join(work, "dam3d.json")
    with open(path, "w") as f:
        json.dump(scene(args.n, args.boundary, box, args.cfl_factor), f, indent=1)
    env = dict(os.environ)
    # The wheel bundles its own libGLdispatch; where the system's libGL (glvnd) loads first, the
    # two meet in __glDispatchInit and the import segfaults. Preloading the system's three
    # libraries makes them the ones both use (no GL is drawn without the GUI).
    system = [f"/lib/x86_64-linux-gnu/{lib}" for lib in ("libGLdispatch.so.0", "libGLX.so.0", "libGL.so.1")]
    if all(os.path.exists(lib) for lib in system):
        env["LD_PRELOAD"] = " ".join(system + [env["LD_PRELOAD"]] if env.get("LD_PRELOAD") else system)
    cmd = [sys.executable, "-c", RUNNER, "--no-gui", "--no-cache", "--stopAt", str(args.window), "--output-dir", work, path]
    run = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=work)
    log = run.stdout + run.stderr
    if run.returncode != 0:
        sys.exit(f"SPlisHSPlasH stopped with status {run.returncode}; its output:\n{log[-3000:]}")
    n = int(number(log, "Number of fluid particles"))
    nx = max(1, round((args.n / 4.0) ** (1.0 / 3.0)))
    if n != 4 * nx**3:
        sys.exit(f"SPlisHSPlasH sampled {n} fluid particles, eddy's scene has {4 * nx**3}: its block sampling changed, fix scene()")
    nb = int(number(log, "Number of boundary particles")) if args.boundary == "akinci2012" else 0
    # SPlisHSPlasH's own timer around each step (SimulatorBase::timeStepNoGUI), set-up excluded.
    secs = number(log, "Time sum: SimStep") / 1000.0
    simulated = number(log, "Total number: Time step size")
    steps = round(simulated / number(log, "Average number: Time step size"))
    iters = number(log, "Average number: DFSPH - iterations")
    iters_v = number(log, "Average number: DFSPH - iterationsV")
    threads = os.environ.get("OMP_NUM_THREADS", str(os.cpu_count()))
    print(
        f"RESULT peer=splishsplash scene=dam3d method=dfsph boundary={args.boundary} cfl_factor={args.cfl_factor:g} n={n} nb={nb} threads={threads} "
        f"steps={steps} simulated={simulated:.6f} secs={secs:.6f} pps={n * steps / secs:.3e} "
        f"sim_per_wall={simulated / secs:.5f} density_iters={iters:.2f} divergence_iters={iters_v:.2f}",
        flush=True,
    )


if __name__ == "__main__":
    main()
