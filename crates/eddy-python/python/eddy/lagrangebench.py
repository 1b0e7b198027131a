"""Trajectories for learned simulators, in LagrangeBench's dataset layout (Toshev et al. 2023,
"LagrangeBench: A Lagrangian Fluid Mechanics Benchmarking Suite").

A dataset is a folder with ``metadata.json`` and ``train.h5``, ``valid.h5``, ``test.h5``. Each
HDF5 file holds one group per trajectory, ``"00000"``, ``"00001"``, …, each with the datasets
``position`` (T, N, D) float32 — the frames in time order, the fluid's particles in id order,
then the boundary particles — and ``particle_type`` (N,) int64 (0 fluid, 1 solid wall:
LagrangeBench's NodeType). ``metadata.json`` has the keys LagrangeBench reads: ``case``,
``solver``, ``dim``, ``dx``, ``dt`` (the time between frames; ``write_every`` is 1), ``t_end``,
``sequence_length_train``/``_test``, ``num_trajs_train``/``_test``, ``num_particles_max``,
``periodic_boundary_conditions``, ``bounds``, ``default_connectivity_radius`` and the statistics
``vel_mean``, ``vel_std``, ``acc_mean``, ``acc_std`` of the finite-difference velocities
(x_t − x_{t−1}, per frame, minimum image on periodic axes) and accelerations
(v_t − v_{t−1}) of the fluid particles, per axis, over the training set.

``Simulation.run(..., every=dt, record="traj.h5")`` writes one trajectory (metadata.json
beside it); ``export`` writes a whole dataset from a function that makes simulations. Both need
h5py (``pip install h5py``).
"""

import json
import os

import numpy as np

FLUID = 0
SOLID_WALL = 1


def _h5py():
    try:
        import h5py
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError(
            "writing LagrangeBench trajectories needs h5py: pip install h5py "
            "(or pip install './crates/eddy-python[lagrangebench]')"
        ) from e
    return h5py


class _Statistics:
    """Running sums of the finite-difference velocities and accelerations per axis."""

    def __init__(self, dim):
        self.n_vel = 0
        self.n_acc = 0
        self.vel = np.zeros((2, dim))  # sum, sum of squares
        self.acc = np.zeros((2, dim))

    def add(self, vel, acc):
        v = vel.astype(np.float64)
        self.vel += (v.sum(axis=0), (v * v).sum(axis=0))
        self.n_vel += len(v)
        if acc is not None:
            a = acc.astype(np.float64)
            self.acc += (a.sum(axis=0), (a * a).sum(axis=0))
            self.n_acc += len(a)

    def merge(self, other):
        self.n_vel += other.n_vel
        self.n_acc += other.n_acc
        self.vel += other.vel
        self.acc += other.acc

    @staticmethod
    def _mean_std(sums, n):
        if n == 0:
            return [0.0] * sums.shape[1], [1.0] * sums.shape[1]
        mean = sums[0] / n
        std = np.sqrt(np.maximum(sums[1] / n - mean * mean, 0.0))
        return mean.tolist(), std.tolist()

    def metadata(self):
        vel_mean, vel_std = self._mean_std(self.vel, self.n_vel)
        acc_mean, acc_std = self._mean_std(self.acc, self.n_acc)
        return {"vel_mean": vel_mean, "vel_std": vel_std, "acc_mean": acc_mean, "acc_std": acc_std}


class _Trajectory:
    """One simulation's frames, written into group ``key`` of an open HDF5 file as they come."""

    def __init__(self, h5, key, sim, walls):
        self.dim = sim.dimension
        self.fluid = sim.particle_count
        boundary = np.asarray(sim.boundary_positions, dtype=np.float32) if walls else np.zeros((0, self.dim))
        self.boundary = boundary.astype(np.float32)
        n = self.particles = self.fluid + len(self.boundary)
        group = h5.create_group(key)
        types = np.full(n, SOLID_WALL, dtype=np.int64)
        types[: self.fluid] = FLUID
        group.create_dataset("particle_type", data=types)
        self.position = group.create_dataset(
            "position", shape=(0, n, self.dim), maxshape=(None, n, self.dim), dtype=np.float32, chunks=(1, n, self.dim)
        )
        lo, hi = (np.asarray(c, dtype=np.float64) for c in sim.domain)
        self.period = np.where(np.asarray(sim.periodic), hi - lo, 0.0)
        self.stats = _Statistics(self.dim)
        self.last = None
        self.last_vel = None
        self.times = []

    def _min_image(self, d):
        periodic = self.period > 0
        if periodic.any():
            p = self.period[periodic]
            d[:, periodic] -= p * np.round(d[:, periodic] / p)
        return d

    def add(self, sim):
        fluid = np.asarray(sim.positions, dtype=np.float32)
        frame = np.concatenate([fluid, self.boundary]) if len(self.boundary) else fluid
        t = len(self.times)
        self.position.resize(t + 1, axis=0)
        self.position[t] = frame
        self.times.append(sim.time)
        x = fluid.astype(np.float64)
        if self.last is not None:
            vel = self._min_image(x - self.last)
            acc = vel - self.last_vel if self.last_vel is not None else None
            self.stats.add(vel, acc)
            self.last_vel = vel
        self.last = x

    def __len__(self):
        return len(self.times)


def _metadata(sim, particles, dt, sequence_lengths, counts, stats, case, description, connectivity_radius):
    lo, hi = sim.domain
    dx = float(sim.spacing)
    return {
        "case": case,
        "solver": f"eddy {sim.solver}",
        "dim": sim.dimension,
        "dx": dx,
        "dt": float(dt),
        "write_every": 1,
        "t_end": float(dt) * (max(sequence_lengths.values()) - 1),
        "sequence_length_train": sequence_lengths.get("train", 0),
        "num_trajs_train": counts.get("train", 0),
        "sequence_length_test": sequence_lengths.get("test", sequence_lengths.get("train", 0)),
        "num_trajs_test": counts.get("test", 0),
        "num_trajs_valid": counts.get("valid", 0),
        "num_particles_max": int(particles),
        "periodic_boundary_conditions": [bool(p) for p in sim.periodic],
        "bounds": [[float(a), float(b)] for a, b in zip(lo, hi)],
        "default_connectivity_radius": float(connectivity_radius if connectivity_radius is not None else 1.5 * dx),
        **stats.metadata(),
        "description": description,
        "eddy": {"scene": sim.scene, "support_radius": float(sim.support_radius)},
    }


def _write_json(path, data):
    tmp = f"{path}.tmp"
    with open(tmp, "w") as f:
        json.dump(data, f, indent=2)
        f.write("\n")
    os.replace(tmp, path)


class Recorder:
    """What ``Simulation.run(record=path, every=dt)`` uses: one trajectory into ``path``
    (group ``"00000"``) and ``metadata.json`` beside it, both written to temporary names and
    renamed when the run ends."""

    def __init__(self, path, sim, every, walls=True, case=None, description=None, connectivity_radius=None):
        h5py = _h5py()
        self.path = os.fspath(path)
        folder = os.path.dirname(os.path.abspath(self.path))
        os.makedirs(folder, exist_ok=True)
        self.metadata_path = os.path.join(folder, "metadata.json")
        self.tmp = f"{self.path}.tmp"
        self.h5 = h5py.File(self.tmp, "w")
        self.trajectory = _Trajectory(self.h5, "00000", sim, walls)
        self.sim, self.every = sim, every
        self.case = case or sim.name.upper()
        self.description = description or f"eddy {sim.name}: one trajectory, a frame every {every} s"
        self.connectivity_radius = connectivity_radius

    def add(self, sim):
        self.trajectory.add(sim)

    def close(self):
        if self.h5 is None:
            return
        self.h5.close()
        self.h5 = None
        os.replace(self.tmp, self.path)
        t = len(self.trajectory)
        meta = _metadata(
            self.sim, self.trajectory.particles, self.every, {"train": t, "test": t}, {"train": 1, "test": 1}, self.trajectory.stats,
            self.case, self.description, self.connectivity_radius,
        )
        _write_json(self.metadata_path, meta)


def export(
    folder,
    make_simulation,
    *,
    train=1,
    valid=1,
    test=1,
    every,
    until=None,
    walls=True,
    case=None,
    description=None,
    connectivity_radius=None,
):
    """Writes a LagrangeBench dataset into ``folder``: ``train``, ``valid`` and ``test``
    trajectories (groups "00000", … of train.h5, valid.h5, test.h5) and metadata.json, whose
    statistics are the training set's.

    ``make_simulation(split, index)`` returns a fresh ``eddy.Simulation`` for trajectory
    ``index`` of ``split`` ("train", "valid" or "test") — vary the scene with overrides, or
    perturb its velocities with ``set_velocities``, so the trajectories differ. Each is run to
    ``until`` (default: its scene's duration) with a frame every ``every`` seconds. Every
    trajectory must have the same particles and dimension. ``connectivity_radius`` (m) is the
    graph radius a model will use (default 1.5·dx). Returns the metadata."""
    h5py = _h5py()
    os.makedirs(folder, exist_ok=True)
    counts = {"train": train, "valid": valid, "test": test}
    lengths = {}
    stats = None
    first = None
    for split, count in counts.items():
        path = os.path.join(folder, f"{split}.h5")
        tmp = f"{path}.tmp"
        with h5py.File(tmp, "w") as h5:
            for index in range(count):
                sim = make_simulation(split, index)
                if first is None:
                    first = sim
                    stats = _Statistics(sim.dimension)
                elif (sim.dimension, sim.particle_count) != (first.dimension, first.particle_count):
                    raise ValueError(
                        f"{split} trajectory {index} has {sim.particle_count} particles in {sim.dimension}D, "
                        f"the first had {first.particle_count} in {first.dimension}D: every trajectory needs the same"
                    )
                trajectory = _Trajectory(h5, f"{index:05d}", sim, walls)
                particles = trajectory.particles
                sim.run(until=until, every=every, callback=trajectory.add)
                lengths[split] = min(lengths.get(split, len(trajectory)), len(trajectory))
                if split == "train":
                    stats.merge(trajectory.stats)
        os.replace(tmp, path)
    if first is None:
        raise ValueError("no trajectories: train, valid and test are all 0")
    meta = _metadata(
        first, particles, every, lengths, counts, stats, case or first.name.upper(),
        description or f"eddy {first.name}: {train}/{valid}/{test} trajectories, a frame every {every} s",
        connectivity_radius,
    )
    _write_json(os.path.join(folder, "metadata.json"), meta)
    return meta
