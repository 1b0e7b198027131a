"""Trajectories in LagrangeBench's layout: what its H5Dataset reads (groups "00000", …, with
position (T, N, D) and particle_type (N,)) and the metadata keys its case setup reads."""

import json

import numpy as np
import pytest

import eddy

h5py = pytest.importorskip("h5py")

KEYS = {
    "case", "solver", "dim", "dx", "dt", "write_every", "t_end", "sequence_length_train", "num_trajs_train",
    "sequence_length_test", "num_trajs_test", "num_particles_max", "periodic_boundary_conditions", "bounds",
    "default_connectivity_radius", "vel_mean", "vel_std", "acc_mean", "acc_std",
}


def test_run_records_a_trajectory(tmp_path):
    sim = eddy.Simulation.preset("dam-break-2d", {"particles.count": 500})
    frames = []
    sim.run(until=0.1, every=0.01, callback=lambda s: frames.append(s.positions.copy()), record=tmp_path / "traj.h5")
    assert not (tmp_path / "traj.h5.tmp").exists()
    with h5py.File(tmp_path / "traj.h5", "r") as f:
        assert list(f.keys()) == ["00000"]
        position = f["00000/position"][:]
        types = f["00000/particle_type"][:]
    n, m = sim.particle_count, sim.boundary_count
    assert position.shape == (11, n + m, 2) and position.dtype == np.float32
    assert np.array_equal(types, np.r_[np.zeros(n), np.ones(m)].astype(types.dtype))
    # The fluid's rows are the positions at the callback's times, the walls' stay put.
    for k, frame in enumerate(frames):
        assert np.array_equal(position[k, :n], frame)
    assert np.array_equal(position[0, n:], position[-1, n:])
    meta = json.loads((tmp_path / "metadata.json").read_text())
    assert KEYS <= set(meta)
    assert meta["dim"] == 2 and meta["dt"] == 0.01 and meta["write_every"] == 1
    assert meta["num_particles_max"] == n + m
    assert meta["bounds"] == [[0.0, 4.0], [0.0, 3.0]]
    assert meta["periodic_boundary_conditions"] == [False, False]
    # The statistics are those of the fluid's finite differences per frame.
    x = position[:, :n].astype(np.float64)
    vel = x[1:] - x[:-1]
    acc = vel[1:] - vel[:-1]
    assert np.allclose(meta["vel_mean"], vel.reshape(-1, 2).mean(axis=0), atol=1e-9)
    assert np.allclose(meta["vel_std"], vel.reshape(-1, 2).std(axis=0), rtol=1e-6)
    assert np.allclose(meta["acc_std"], acc.reshape(-1, 2).std(axis=0), rtol=1e-6)
    # Falling water: the mean displacement per frame points down.
    assert meta["vel_mean"][1] < 0


def test_export_writes_a_dataset_of_splits(tmp_path):
    def make(split, index):
        sim = eddy.Simulation.preset("dam-break-2d", {"particles.count": 300, "duration": 0.05})
        rng = np.random.default_rng([hash(split) % 1000, index])
        sim.set_velocities(rng.normal(0.0, 0.2, size=(sim.particle_count, 2)))
        return sim

    meta = eddy.export_lagrangebench(tmp_path / "data", make, train=2, valid=1, test=1, every=0.01)
    for split, count in (("train", 2), ("valid", 1), ("test", 1)):
        with h5py.File(tmp_path / "data" / f"{split}.h5", "r") as f:
            assert list(f.keys()) == [f"{i:05d}" for i in range(count)]
            assert f["00000/position"].shape[0] == 6  # t = 0, 0.01, …, 0.05
            if split != "valid":
                assert f["00000/position"].shape[0] == meta[f"sequence_length_{split}"] == 6
    with h5py.File(tmp_path / "data" / "train.h5", "r") as f:
        assert not np.array_equal(f["00000/position"][-1], f["00001/position"][-1])
    on_disk = json.loads((tmp_path / "data" / "metadata.json").read_text())
    assert on_disk == meta and meta["num_trajs_train"] == 2 and meta["num_trajs_test"] == 1


PERIODIC = """
dimension = 2
duration = 1.0

[domain]
min = [0.0, 0.0]
max = [2.0, 1.0]
periodic = ["x"]

[physics]
gravity = [0.0, 0.0]

[particles]
spacing = 0.05

[[fluid]]
min = [0.0, 0.0]
max = [2.0, 0.5]
"""


def test_periodic_axes_take_the_minimum_image(tmp_path):
    """Taylor–Green-like flow across a periodic x axis: a particle that wraps does not count
    as a jump of a whole period in the statistics."""
    sim = eddy.Simulation.from_toml(PERIODIC, name="channel")
    sim.set_velocities(np.tile([2.0, 0.0], (sim.particle_count, 1)))
    sim.run(until=0.5, every=0.05, record=tmp_path / "p.h5")
    meta = json.loads((tmp_path / "metadata.json").read_text())
    assert meta["periodic_boundary_conditions"] == [True, False]
    # 2 m/s for 0.05 s: 0.1 m per frame, with or without wrapping.
    assert abs(meta["vel_mean"][0] - 0.1) < 0.02
    assert meta["vel_std"][0] < 0.05
