# %% [markdown]
# # The talk's SPH, redone with eddy from Python
#
# The talk built Müller, Charypar & Gross 2003 SPH in numpy (then JAX): density with the poly6
# kernel, pressure p = k(ρ − ρ0), the spiky gradient for the pressure force, the viscosity
# kernel's Laplacian, gravity, a = f/ρ and a symplectic Euler step, on a 2D dam break. Here the
# same scene is set up from Python, run by eddy, drawn with matplotlib with the fluid's surface
# on top, and timed against the talk's numpy version (`bench/python/sph_baselines.py`) on this
# machine.
#
# `talk.ipynb` is this file cell by cell (`python examples/python/notebook.py` rewrites it);
# `python examples/python/talk.py` runs it as a script (`EDDY_TALK_QUICK=1` for the short
# version CI runs) and writes `out/talk/` (or `$EDDY_TALK_OUT`).

# %%
import os
import pathlib
import sys
import time

import numpy as np

import eddy

QUICK = os.environ.get("EDDY_TALK_QUICK") == "1"
PARTICLES = 500 if QUICK else 2000
DURATION = 0.3 if QUICK else 1.5
OUT = pathlib.Path(os.environ.get("EDDY_TALK_OUT", "out/talk"))
OUT.mkdir(parents=True, exist_ok=True)

# %% [markdown]
# ## The scene, from Python
#
# The talk's parameters, exactly: a 1 × 2 m column in a 4 × 3 m box with walls that push
# particles back, poly6 density, the linear equation of state with k = c0², Müller's pressure
# average (p_i + p_j)/2, Müller's viscosity with μ = 80 Pa·s (the talk's scheme survives only
# with a very viscous fluid) and a fixed time step of 0.2 ms. eddy derives the rest (the
# support radius h = 2 dx, the mass that puts the lattice at ρ0, c0 = 10 √(2gH)).

# %%
SCENE = f"""
description = "The talk's 2D dam break"
dimension = 2
duration = {DURATION}

[domain]
min = [0.0, 0.0]
max = [4.0, 3.0]
boundary = "box-walls"

[particles]
count = {PARTICLES}

[[fluid]]
min = [0.0, 0.0]
max = [1.0, 2.0]

[solver]
method = "muller2003"
kernel = "muller2003"
equation_of_state = "linear"
pressure_force = "muller2003"
clamp_negative_pressure = false
viscosity = 80.0
viscosity_model = "muller2003"
artificial_viscosity = 0.0
xsph = 0.0
time_step = 2e-4
"""

sim = eddy.Simulation.from_toml(SCENE, name="talk")
p = sim.parameters
print(sim)
for key in ("spacing", "support_radius", "mass", "sound_speed", "viscosity", "time_step"):
    print(f"  {key:15} {p[key]}")

# %% [markdown]
# ## Run it
#
# `run` steps to the end with the GIL released; the callback keeps a frame (positions, speeds
# and the marching-squares surface) every 0.05 s.

# %%
frames = []


def keep(s):
    speed = np.linalg.norm(s.velocities, axis=1)
    frames.append((s.time, s.positions.copy(), speed, s.surface()))


summary = sim.run(every=0.05, callback=keep)
print(f"{summary['steps']} steps to t = {sim.time:.3f} s in {summary['wall_time']:.2f} s: "
      f"{summary['particle_steps_per_second']:.3g} particle-steps/s, {len(frames)} frames")

# %% [markdown]
# ## Draw it
#
# Four frames, particles coloured by speed, the reconstructed surface outlined.

# %%
import matplotlib  # noqa: E402

if "ipykernel" not in sys.modules:
    matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

picks = [frames[round(i * (len(frames) - 1) / 3)] for i in range(4)]
fig, axes = plt.subplots(1, 4, figsize=(16, 3.8), sharey=True, layout="constrained")
top = max(np.abs(f[2]).max() for f in frames) or 1.0
for ax, (t, x, speed, polygons) in zip(axes, picks):
    points = ax.scatter(x[:, 0], x[:, 1], c=speed, s=4, cmap="viridis", vmin=0.0, vmax=top)
    for polygon in polygons:
        closed = np.vstack([polygon, polygon[:1]])
        ax.plot(closed[:, 0], closed[:, 1], color="tab:red", lw=1.0)
    ax.set_title(f"t = {t:.2f} s")
    ax.set_xlim(0, 4)
    ax.set_ylim(0, 3)
    ax.set_aspect("equal")
fig.colorbar(points, ax=axes, label="speed (m/s)", shrink=0.8)
fig.suptitle(f"The talk's dam break in eddy: {sim.particle_count} particles, surface in red")
fig.savefig(OUT / "talk.png", dpi=100)
print(OUT / "talk.png")

# %% [markdown]
# ## Against the talk's numpy version
#
# The same scheme in numpy (every pair as N × N arrays, what the talk did first), started from
# eddy's initial particles: first the two must agree, then the speed of each on this machine.

# %%
def find_baselines():
    here = pathlib.Path.cwd().resolve()
    for folder in [here, *here.parents]:
        if (folder / "bench" / "python" / "sph_baselines.py").exists():
            return folder / "bench" / "python"
    raise FileNotFoundError("bench/python/sph_baselines.py: run this from the eddy repository")


sys.path.insert(0, str(find_baselines()))
import sph_baselines as sph  # noqa: E402

start = eddy.Simulation.from_toml(SCENE, name="talk")
P = sph.Params(
    mass=p["mass"],
    h=p["support_radius"],
    k=p["sound_speed"] ** 2,
    rho0=p["rest_density"],
    mu=p["viscosity"],
    g=[0.0, -p["gravity"]],
    dt=p["time_step"],
    lo=[0.0, 0.0],
    hi=[4.0, 3.0],
)
numpy_run = sph.numpy_runner(sph.numpy_allpairs_step)
x0, v0 = start.positions.astype(np.float64), start.velocities.astype(np.float64)

steps = 50
check = eddy.Simulation.from_toml(SCENE, name="talk")
for _ in range(steps):
    check.step()
x_numpy, _ = numpy_run(x0, v0, steps, P)
error = np.abs(x_numpy - check.positions).max()
print(f"after {steps} steps: max |x_numpy − x_eddy| = {error:.2e} m")
assert error < 1e-4, "the numpy version and eddy disagree"

timed = 20 if QUICK else 40
t0 = time.perf_counter()
numpy_run(x0, v0, timed, P)
numpy_rate = len(x0) * timed / (time.perf_counter() - t0)
t0 = time.perf_counter()
for _ in range(timed * 10):
    start.step()
eddy_rate = len(x0) * timed * 10 / (time.perf_counter() - t0)
print(f"{len(x0)} particles: numpy (all pairs) {numpy_rate:.3g} particle-steps/s, "
      f"eddy {eddy_rate:.3g} ({start.threads} threads): {eddy_rate / numpy_rate:.0f}× faster")
